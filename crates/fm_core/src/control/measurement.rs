//! What a controller measures: the time, the set point and the signals of
//! the plant's state, declared once in [`measured!`].
//!
//! Every measured signal is a linear function of the plant's state (its
//! unknowns and rates), so the end of a step taken with torque tau measures
//! `base + tau * unit`, with `base` and `unit` the measurements of the step
//! taken with torque 0 and of the unit torque response. That is what lets
//! the implicitly closed loop (`coupling.rs`) evaluate a law at any trial
//! torque without stepping the plant again.
//!
//! A new signal is one line of the table: its name (the field, and the name
//! expression laws, linear controllers and Python laws read it by), its unit,
//! its doc and how it is read off the state.

use crate::beam::Beam;
use crate::integrate::State;

/// One measured signal: its name, unit and doc (the table Python reads).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MeasuredInfo {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
}

/// Declares [`Measurement`]: `t` and `theta_d`, then one field per signal
/// read off the state, with [`MEASURED`], [`Measurement::of_state`],
/// [`Measurement::shifted`] and [`Measurement::get`] from the same list.
macro_rules! measured {
    ($(
        $(#[doc = $doc:literal])+
        $name:ident [$unit:literal] = |$beam:ident, $s:ident| $read:expr;
    )*) => {
        /// What the controller measures at a control instant. Without
        /// sensors the signals are exact; with sensors (a sampled loop), the
        /// measured and estimated values replace them.
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct Measurement {
            /// Time of the control instant [s].
            pub t: f64,
            /// Desired hub angle theta_d [rad].
            pub theta_d: f64,
            $( $(#[doc = $doc])+ pub $name: f64, )*
        }

        /// The signals of the state a controller reads, in [`Measurement`]'s
        /// order (after `t` and `theta_d`).
        pub const MEASURED: &[MeasuredInfo] = &[
            $( MeasuredInfo {
                name: stringify!($name),
                unit: $unit,
                doc: concat!($($doc),+),
            }, )*
        ];

        impl Measurement {
            /// The exact measurement of state `s` at time `t`.
            pub fn of_state(beam: &Beam, s: &State, t: f64, theta_d: f64) -> Self {
                Measurement {
                    t,
                    theta_d,
                    $( $name: (|$beam: &Beam, $s: &State| $read)(beam, s), )*
                }
            }

            /// `self + tau * unit` for every signal of the state (`t` and
            /// `theta_d` are kept): the end of a step taken with torque tau.
            pub fn shifted(&self, unit: &Measurement, tau: f64) -> Self {
                Measurement {
                    $( $name: self.$name + tau * unit.$name, )*
                    ..*self
                }
            }

            /// The value of the signal `name` (one of [`MEASURED`], or `t`
            /// or `theta_d`).
            pub fn get(&self, name: &str) -> Option<f64> {
                match name {
                    "t" => Some(self.t),
                    "theta_d" => Some(self.theta_d),
                    $( stringify!($name) => Some(self.$name), )*
                    _ => None,
                }
            }

            /// The value of the signal `MEASURED[i]` (NaN beyond the
            /// table): a name resolved once, read without comparing strings.
            pub fn signal(&self, i: usize) -> f64 {
                [$( self.$name, )*].get(i).copied().unwrap_or(f64::NAN)
            }
        }
    };
}

measured! {
    /// Hub angle theta(t) [rad].
    theta ["rad"] = |_b, s| s.theta;
    /// Hub angular velocity theta_t(t) [rad/s].
    theta_dot ["rad/s"] = |_b, s| s.theta_dot;
    /// Tip deflection alpha(L, t) [m].
    tip ["m"] = |b, s| b.tip(&s.alpha);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_the_fields_and_get_agree() {
        let m = Measurement {
            t: 0.5,
            theta_d: 0.25,
            theta: 1.0,
            theta_dot: 2.0,
            tip: 3.0,
        };
        let names: Vec<_> = MEASURED.iter().map(|s| s.name).collect();
        assert_eq!(names, ["theta", "theta_dot", "tip"]);
        assert_eq!(m.get("tip"), Some(3.0));
        assert_eq!(m.get("t"), Some(0.5));
        assert_eq!(m.get("theta_d"), Some(0.25));
        assert_eq!(m.get("nope"), None);
        for (i, info) in MEASURED.iter().enumerate() {
            assert_eq!(Some(m.signal(i)), m.get(info.name));
        }
        assert!(m.signal(MEASURED.len()).is_nan());
        let unit = Measurement {
            t: 9.0,
            theta_d: 9.0,
            theta: 1.0,
            theta_dot: -1.0,
            tip: 0.5,
        };
        let s = m.shifted(&unit, 2.0);
        assert_eq!((s.t, s.theta_d), (0.5, 0.25));
        assert_eq!((s.theta, s.theta_dot, s.tip), (3.0, 0.0, 4.0));
    }
}
