//! What a controller measures: the time, the set point, the signals of the
//! plant's state and the torque held before the step, declared once in
//! [`measured!`].
//!
//! Every signal of the state is a linear function of the plant's state (its
//! unknowns and rates), so the end of a step taken with torque tau measures
//! `base + tau * unit`, with `base` and `unit` the measurements of the step
//! taken with torque 0 and of the unit torque response. That is what lets
//! the implicitly closed loop (`coupling.rs`) evaluate a law at any trial
//! torque without stepping the plant again. The held signals (the torque
//! applied before the step) are given by the loop and do not change with
//! the trial torque: [`Measurement::shifted`] keeps them.
//!
//! A new signal is one line of the table: its name (the field, and the name
//! expression laws, linear controllers and Python laws read it by), its unit,
//! its doc and how it is read off the state (or `held` for one the loop
//! gives).
//!
//! The root and tip derivatives are read off the nodal unknowns: with
//! Hermite elements, the quintic that holds the clamp (alpha = alpha_z = 0
//! at z = 0) and the values and slopes of nodes 1 and 2 (the tip slope is an
//! unknown); with finite differences, the scheme's own curvatures (ghost node alpha_-1 = alpha_1) at nodes 0-2
//! and their one-sided second-order difference at the root, and the
//! backward quadratic at the tip. A static deflection under a polynomial
//! load (nodally exact for the elements) is read exactly by the first, to
//! O(h^2) by the second (`tests` below).

use crate::beam::{Beam, Discretization};
use crate::integrate::State;

/// One measured signal: its name, unit and doc (the table Python reads),
/// and whether the loop holds it over the step instead of reading it off
/// the state (then it is not shifted with the trial torque).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub struct MeasuredInfo {
    pub name: &'static str,
    pub unit: &'static str,
    pub doc: &'static str,
    pub held: bool,
}

/// The values the loop holds over a step (see [`Measurement::of_state`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HeldSignals {
    /// The hub torque applied over the last step (or control period)
    /// before this instant's [N m].
    pub tau: f64,
}

/// A set of the signals of [`MEASURED`] (bit i: `MEASURED[i]`): what a
/// controller reads ([`crate::control::Controller::reads`]), so that an
/// engine may leave the others out of its measurement.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Signals(u64);

impl Signals {
    /// Every signal.
    pub const ALL: Signals = Signals(u64::MAX >> (64 - MEASURED.len()));

    /// What the engines read whatever the controller: the records (theta
    /// and the tip) and the divergence check (theta, theta_dot, the tip).
    pub const RUN: Signals = Signals::of(&["theta", "theta_dot", "tip"]);

    /// The signals named. A name not in [`MEASURED`] panics, which in a
    /// constant is an error at compile time.
    pub const fn of(names: &[&str]) -> Signals {
        let mut bits = 0;
        let mut k = 0;
        while k < names.len() {
            let mut i = 0;
            while i < MEASURED.len() && !same(MEASURED[i].name, names[k]) {
                i += 1;
            }
            assert!(i < MEASURED.len(), "not a measured signal");
            bits |= 1 << i;
            k += 1;
        }
        Signals(bits)
    }

    /// The signals `MEASURED[i]` for which `f(i)` holds.
    pub fn matching(f: impl Fn(usize) -> bool) -> Signals {
        Signals(
            (0..MEASURED.len())
                .filter(|&i| f(i))
                .fold(0, |b, i| b | 1 << i),
        )
    }

    /// Whether `MEASURED[i]` is in the set.
    pub const fn contains(self, i: usize) -> bool {
        i < MEASURED.len() && self.0 & (1 << i) != 0
    }

    /// Whether the two sets share a signal.
    pub const fn intersects(self, other: Signals) -> bool {
        self.0 & other.0 != 0
    }

    /// The signals in either set.
    pub const fn union(self, other: Signals) -> Signals {
        Signals(self.0 | other.0)
    }
}

const fn same(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    let mut i = 0;
    while i < a.len() {
        if a[i] != b[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// Declares [`Measurement`]: `t` and `theta_d`, then one field per signal
/// read off the state and one per held signal, with [`MEASURED`],
/// [`Measurement::of_state`], [`Measurement::shifted`] and
/// [`Measurement::get`] from the same list.
macro_rules! measured {
    (
        $(
            $(#[doc = $doc:literal])+
            $name:ident [$unit:literal] = |$beam:ident, $s:ident| $read:expr;
        )*
        held {
            $(
                $(#[doc = $hdoc:literal])+
                $hname:ident [$hunit:literal] = |$h:ident| $hread:expr;
            )*
        }
    ) => {
        /// What the controller measures at a control instant. Without
        /// sensors the signals are exact; with sensors (a sampled loop), the
        /// measured and estimated values replace them.
        // The fields' docs end in their units in brackets, which are text,
        // not links: the same text is the signal table's, unescaped.
        #[allow(rustdoc::broken_intra_doc_links)]
        #[derive(Debug, Clone, Copy, PartialEq)]
        pub struct Measurement {
            /// Time of the control instant \[s\].
            pub t: f64,
            /// Desired hub angle theta_d \[rad\].
            pub theta_d: f64,
            $( $(#[doc = $doc])+ pub $name: f64, )*
            $( $(#[doc = $hdoc])+ pub $hname: f64, )*
        }

        /// The signals a controller reads, in [`Measurement`]'s order (after
        /// `t` and `theta_d`): those of the state, then the held ones.
        pub const MEASURED: &[MeasuredInfo] = &[
            $( MeasuredInfo {
                name: stringify!($name),
                unit: $unit,
                doc: concat!($($doc),+),
                held: false,
            }, )*
            $( MeasuredInfo {
                name: stringify!($hname),
                unit: $hunit,
                doc: concat!($($hdoc),+),
                held: true,
            }, )*
        ];

        /// Number of values of a [`Measurement`]: `t`, `theta_d` and [`MEASURED`].
        pub const N_MEASURED: usize = 2 + MEASURED.len();

        impl Measurement {
            /// Every value 0.
            pub const ZERO: Measurement = Measurement {
                t: 0.0,
                theta_d: 0.0,
                $( $name: 0.0, )*
                $( $hname: 0.0, )*
            };

            /// The exact measurement of state `s` at time `t`, with the
            /// values `held` over the step.
            pub fn of_state(beam: &Beam, s: &State, t: f64, theta_d: f64, held: HeldSignals) -> Self {
                Measurement {
                    t,
                    theta_d,
                    $( $name: (|$beam: &Beam, $s: &State| $read)(beam, s), )*
                    $( $hname: (|$h: HeldSignals| $hread)(held), )*
                }
            }

            /// This measurement with the held signals of `held`.
            pub fn with_held(&self, held: HeldSignals) -> Self {
                Measurement {
                    $( $hname: (|$h: HeldSignals| $hread)(held), )*
                    ..*self
                }
            }

            /// `self + tau * unit` for every signal of the state (`t`,
            /// `theta_d` and the held signals are kept): the end of a step
            /// taken with torque tau.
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
                    $( stringify!($hname) => Some(self.$hname), )*
                    _ => None,
                }
            }

            /// The value of the signal `MEASURED[i]` (NaN beyond the
            /// table): a name resolved once, read without comparing strings.
            pub fn signal(&self, i: usize) -> f64 {
                self.values().get(i + 2).copied().unwrap_or(f64::NAN)
            }

            /// The values in [`MEASURED`]'s order, after `t` and `theta_d`.
            pub fn values(&self) -> [f64; N_MEASURED] {
                [self.t, self.theta_d, $( self.$name, )* $( self.$hname, )*]
            }

            /// A measurement from [`Measurement::values`]'s order.
            pub fn from_values(v: &[f64; N_MEASURED]) -> Self {
                let mut it = v.iter().copied();
                let mut next = || it.next().unwrap_or(f64::NAN);
                Measurement {
                    t: next(),
                    theta_d: next(),
                    $( $name: next(), )*
                    $( $hname: next(), )*
                }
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
    /// Tip deflection rate alpha_t(L, t) [m/s].
    tip_dot ["m/s"] = |b, s| b.tip(&s.alpha_dot);
    /// Tip slope alpha_z(L, t) [rad].
    tip_slope ["rad"] = |b, s| tip_slope(b, &s.alpha);
    /// Root curvature alpha_zz(0, t) [1/m]: the strain a gauge at the root
    /// reads, over its distance from the neutral axis.
    root_curvature ["1/m"] = |b, s| root_derivatives(b, &s.alpha)[0];
    /// Root shear EI alpha_zzz(0, t) [N].
    root_shear ["N"] = |b, s| b.plant.ei * root_derivatives(b, &s.alpha)[1];
    held {
        /// Hub torque applied over the step (or control period) before this
        /// instant [N m]: one step behind, so it does not move with the
        /// torque a step is solved for; 0 at t = 0.
        tau_last ["N m"] = |h| h.tau;
    }
}

/// alpha_z(L) of the unknowns `q`.
fn tip_slope(b: &Beam, q: &[f64]) -> f64 {
    let n = b.n;
    match b.kind {
        Discretization::Hermite => q[2 * (n - 1) + 1],
        // Nodes N, N-1, N-2 are unknowns N-1, N-2, N-3 (n >= 4).
        Discretization::FiniteDifference => {
            (3.0 * q[n - 1] - 4.0 * q[n - 2] + q[n - 3]) / (2.0 * b.h)
        }
    }
}

/// [alpha_zz(0), alpha_zzz(0)] of the unknowns `q` (see the module docs).
fn root_derivatives(b: &Beam, q: &[f64]) -> [f64; 2] {
    let h = b.h;
    match b.kind {
        Discretization::Hermite => {
            let (a1, s1, a2, s2) = (q[0], h * q[1], q[2], h * q[3]);
            [
                (8.0 * a1 + 3.5 * a2 - 8.0 * s1 - s2) / (h * h),
                (-24.0 * a1 - 25.5 * a2 + 48.0 * s1 + 7.5 * s2) / (h * h * h),
            ]
        }
        Discretization::FiniteDifference => {
            // The curvatures of the difference scheme at nodes 0-2 (the ghost
            // node alpha_-1 = alpha_1 at the clamp), and their one-sided
            // second-order derivative at the root.
            let (f1, f2, f3) = (q[0], q[1], q[2]);
            let k0 = 2.0 * f1 / (h * h);
            let k1 = (f2 - 2.0 * f1) / (h * h);
            let k2 = (f3 - 2.0 * f2 + f1) / (h * h);
            [k0, (-3.0 * k0 + 4.0 * k1 - k2) / (2.0 * h)]
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::plant::Plant;

    fn sample(k: f64) -> Measurement {
        let mut v = [0.0; N_MEASURED];
        for (i, x) in v.iter_mut().enumerate() {
            *x = k * (i as f64 + 1.0);
        }
        Measurement::from_values(&v)
    }

    #[test]
    fn the_table_the_fields_and_get_agree() {
        let m = sample(1.0);
        let names: Vec<_> = MEASURED.iter().map(|s| s.name).collect();
        assert_eq!(
            names,
            [
                "theta",
                "theta_dot",
                "tip",
                "tip_dot",
                "tip_slope",
                "root_curvature",
                "root_shear",
                "tau_last"
            ]
        );
        assert_eq!(m.values(), Measurement::from_values(&m.values()).values());
        for (i, s) in MEASURED.iter().enumerate() {
            assert_eq!(m.get(s.name), Some(m.values()[i + 2]), "{}", s.name);
            assert_eq!(s.held, s.name == "tau_last");
        }
        assert_eq!(m.get("tip"), Some(m.tip));
        assert_eq!(m.get("t"), Some(1.0));
        assert_eq!(m.get("theta_d"), Some(2.0));
        assert_eq!(m.get("nope"), None);
        for (i, info) in MEASURED.iter().enumerate() {
            assert_eq!(Some(m.signal(i)), m.get(info.name));
        }
        assert!(m.signal(MEASURED.len()).is_nan());
        // Shifting moves the signals of the state only.
        let unit = sample(-0.5);
        let s = m.shifted(&unit, 2.0);
        for (i, info) in MEASURED.iter().enumerate() {
            let (a, u) = (m.values()[i + 2], unit.values()[i + 2]);
            let want = if info.held { a } else { a + 2.0 * u };
            assert_eq!(s.values()[i + 2], want, "{}", info.name);
        }
        assert_eq!((s.t, s.theta_d), (m.t, m.theta_d));
    }

    fn beam(kind: Discretization, n: usize) -> Beam {
        let mut p = Plant::paper();
        p.tension = 0.0;
        Beam::new(&p, n, kind).unwrap()
    }

    /// A state with deflections `alpha`, rates `alpha_dot` and the hub's
    /// angle and rate.
    fn state(alpha: Vec<f64>, alpha_dot: Vec<f64>) -> State {
        State {
            alpha,
            theta: 0.3,
            alpha_dot,
            theta_dot: -0.2,
        }
    }

    /// The static deflection with T = 0 (K_b q = g) under the load
    /// F = q0 (uniform) or F = q0 z / L (linear), measured, and the exact
    /// [alpha_z(L), alpha_zz(0), EI alpha_zzz(0)] of the cantilever: uniform
    /// alpha = q0 z^2 (6 L^2 - 4 L z + z^2) / (24 EI); linear, from the
    /// shear q0 (L^2 - z^2) / (2 L) and the moment it integrates to.
    fn static_signals(kind: Discretization, n: usize, linear: bool) -> ([f64; 3], [f64; 3]) {
        let b = beam(kind, n);
        let q0 = 0.1;
        let (l, ei) = (b.plant.length, b.plant.ei);
        let f: Vec<f64> = b
            .nodes()
            .iter()
            .map(|z| if linear { q0 * z / l } else { q0 })
            .collect();
        let mut g = vec![0.0; b.ndof];
        b.load(&f, &mut g);
        b.k.factor().unwrap().solve_in_place(&mut g);
        let m = Measurement::of_state(
            &b,
            &state(g, vec![0.0; b.ndof]),
            0.0,
            0.0,
            HeldSignals::default(),
        );
        let exact = if linear {
            [
                q0 * l.powi(3) / (8.0 * ei),
                q0 * l * l / (3.0 * ei),
                -q0 * l / 2.0,
            ]
        } else {
            [
                q0 * l.powi(3) / (6.0 * ei),
                q0 * l * l / (2.0 * ei),
                -q0 * l,
            ]
        };
        ([m.tip_slope, m.root_curvature, m.root_shear], exact)
    }

    /// Relative errors of the three signals.
    fn errors(kind: Discretization, n: usize, linear: bool) -> [f64; 3] {
        let (got, exact) = static_signals(kind, n, linear);
        [0, 1, 2].map(|i| ((got[i] - exact[i]) / exact[i]).abs())
    }

    #[test]
    fn hermite_reads_a_static_deflection_exactly() {
        // The elements are nodally exact for polynomial loads, and the
        // quintic fit holds the quartic (uniform) and quintic (linear load)
        // deflections: the signals are exact to the rounding of the solve,
        // which grows like cond(K_b) ~ N^4: 1e-14 N^4 allows 10x that.
        for linear in [false, true] {
            for n in [4, 16, 64] {
                let e = errors(Discretization::Hermite, n, linear);
                let tol = 1e-14 * (n as f64).powi(4);
                assert!(
                    e.iter().all(|&x| x <= tol),
                    "n = {n}, linear {linear}: {e:?}"
                );
            }
        }
    }

    #[test]
    fn finite_differences_read_a_static_deflection_at_second_order() {
        // Observed order from N = 32, 64, 128: 2 +- 0.2 for every signal
        // under the linear load and for the tip slope under the uniform
        // one; the scheme's curvatures are exact for the uniform load's
        // quadratic moment, so root curvature and shear are then exact to
        // the solve's rounding (bound as for the elements).
        let fd = Discretization::FiniteDifference;
        let ns = [32, 64, 128];
        for linear in [false, true] {
            let errs: Vec<[f64; 3]> = ns.iter().map(|&n| errors(fd, n, linear)).collect();
            for i in 0..3 {
                if linear || i == 0 {
                    for w in errs.windows(2) {
                        let order = (w[0][i] / w[1][i]).log2();
                        assert!((order - 2.0).abs() <= 0.2, "{i}, {linear}: {errs:?}");
                    }
                    assert!(errs[2][i] < 1e-3, "{i}, {linear}: {errs:?}");
                } else {
                    for (e, n) in errs.iter().zip(ns) {
                        assert!(e[i] <= 1e-14 * (n as f64).powi(4), "{i}: {errs:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn every_state_signal_is_linear_in_the_state() {
        // What the implicit loop relies on: of_state(s + tau u) is
        // of_state(s) shifted by of_state(u), for arbitrary s and u.
        for kind in [Discretization::Hermite, Discretization::FiniteDifference] {
            let b = beam(kind, 8);
            let wave = |k: f64| {
                (0..b.ndof)
                    .map(|i| (k * i as f64).sin())
                    .collect::<Vec<_>>()
            };
            let s = state(wave(0.7), wave(1.3));
            let u = state(wave(2.1), wave(0.4));
            let tau = 0.37;
            let mut moved = s.clone();
            moved.add_scaled(tau, &u);
            let held = HeldSignals { tau: 1.5 };
            let direct = Measurement::of_state(&b, &moved, 0.1, 0.2, held);
            let shifted = Measurement::of_state(&b, &s, 0.1, 0.2, held).shifted(
                &Measurement::of_state(&b, &u, 0.0, 0.0, HeldSignals::default()),
                tau,
            );
            for (x, y) in direct.values().iter().zip(shifted.values()) {
                assert!(
                    (x - y).abs() <= 1e-12 * x.abs().max(1.0),
                    "{kind:?}: {x} vs {y}"
                );
            }
            assert_eq!(shifted.tau_last, 1.5);
        }
    }
}
