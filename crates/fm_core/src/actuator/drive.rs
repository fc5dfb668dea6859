//! The drive: the last stage of the actuator chain, from the dead zone's
//! output to the torque on the hub.
//!
//! A drive stage is memoryless, continuous and non-decreasing in its input,
//! so that the implicitly closed loop (`coupling.rs`) keeps its bracket and
//! the chain's flat intervals stay those of the quantizer and the dead zone.
//! Its torque may fall with the hub rate (a motor's back-EMF): a plant step's
//! hub rate is affine in the torque held over it, w = w0 + w1 tau with
//! w1 >= 0, so the torque of a step with input x solves
//! tau = torque(x, w0 + w1 tau), which [`DriveStage::closed`] returns. For a
//! fixed step that is again a memoryless non-decreasing map of x, and the
//! loop's solve is unchanged.

use crate::schema::Rule;
use crate::{kinds, params};

/// The hub rate over a plant step as a function of the step's torque tau:
/// it starts at `start` and ends at `end0 + unit tau` (unit >= 0). At an
/// instant, `StepRate::at(w)`: the rate is w whatever the torque.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRate {
    pub start: f64,
    pub end0: f64,
    pub unit: f64,
}

impl StepRate {
    /// The rate w at an instant.
    pub fn at(w: f64) -> Self {
        StepRate {
            start: w,
            end0: w,
            unit: 0.0,
        }
    }

    /// The step's mean rate w0 + w1 tau as (w0, w1) (the trapezoid's, which
    /// a back-EMF sees to second order in the step).
    pub fn mean(&self) -> (f64, f64) {
        (0.5 * (self.start + self.end0), 0.5 * self.unit)
    }
}

/// What every drive stage does: turn the dead zone's output into hub torque.
pub trait DriveStage {
    /// Hub torque [N m] for the dead zone's output `x` at hub rate `w` [rad/s].
    fn torque(&self, x: f64, w: f64) -> f64;

    /// Whether the torque depends on the hub rate.
    fn rate_dependent(&self) -> bool {
        false
    }

    /// The torque tau with tau = torque(x, w0 + w1 tau), (w0, w1) the
    /// step's mean rate ([`StepRate::mean`]; the hub rate a step's torque
    /// produces). Stages whose torque does not depend on the rate return
    /// torque(x, w0).
    fn closed(&self, x: f64, rate: StepRate) -> f64 {
        self.torque(x, rate.mean().0)
    }

    /// The damping b of the drive's affine part: where the drive is affine
    /// in the hub rate, its torque is e - b w for an effort e that depends
    /// on the input alone ([`DriveStage::affine`]). A plant step may take b
    /// into the hub's own damping and the effort as its input, which is
    /// then exact over a whole hold. 0 for a drive that ignores the rate.
    fn affine_damping(&self) -> f64 {
        0.0
    }

    /// The effort e with torque(x, w) = e - b w for every hub rate w in
    /// `[lo, hi]` (b = [`DriveStage::affine_damping`]), or None where the
    /// drive is not affine over that range (a limit reached or a friction
    /// changing side within it). By default the torque for a drive whose
    /// torque does not depend on the rate, and None for one whose does (it
    /// says where it is affine by its own implementation).
    fn affine(&self, x: f64, lo: f64, hi: f64) -> Option<f64> {
        let _ = (lo, hi);
        (!self.rate_dependent()).then(|| self.torque(x, 0.0))
    }

    /// Unit of the stage's input, and so of the chain's commands.
    fn input_unit(&self) -> &'static str {
        "N m"
    }

    /// d tau / dx and d tau / dw at rest, for a linear model: central
    /// differences of [`DriveStage::torque`] by default (the stages are
    /// affine below their limits, so these are their slopes to rounding;
    /// the step, 1e-6 of the input's unit and rad/s, lies far inside every
    /// limit).
    fn linearised(&self) -> (f64, f64) {
        let h = 1e-6;
        (
            (self.torque(h, 0.0) - self.torque(-h, 0.0)) / (2.0 * h),
            (self.torque(0.0, h) - self.torque(0.0, -h)) / (2.0 * h),
        )
    }
}

kinds! {
    /// The drive stage; at `drive` in a scenario, e.g. `{kind = "direct"}`.
    pub enum DriveConfig: Copy => dyn DriveStage {
        Direct(DirectDrive) = "direct",
        Gain(GainDrive) = "gain",
        Motor(MotorDrive) = "motor",
    }
}

impl Default for DriveConfig {
    /// The paper's chain: the dead zone's output is the hub torque.
    fn default() -> Self {
        DriveConfig::Direct(DirectDrive {})
    }
}

params! {
    /// The dead zone's output is the hub torque [N m], as in the paper.
    pub struct DirectDrive: Copy {}
}

impl DriveStage for DirectDrive {
    fn torque(&self, x: f64, _w: f64) -> f64 {
        x
    }
}

params! {
    /// A linear drive: the hub torque is k times the dead zone's output
    /// (an amplifier and motor torque constant lumped into one gain).
    pub struct GainDrive: Copy {
        /// Gain k from the dead zone's output to the hub torque, > 0.
        pub k: f64 = 1.0, Rule::Positive;
    }
}

impl DriveStage for GainDrive {
    fn torque(&self, x: f64, _w: f64) -> f64 {
        self.k * x
    }
}

params! {
    /// A voltage amplifier driving a DC motor through a gearbox: the
    /// amplifier's output V = clamp(amp_gain x, +-v_max), the armature current
    /// i = clamp((V - kg km w) / rm, +-i_max) (back-EMF; the inductance is
    /// neglected, its time constant being far below a control period), and
    /// the hub torque tau = eta_g kg eta_m kt i - beq w. The defaults are the
    /// Quanser SRV02 in high gear with a gain-1, 24 V / 4 A amplifier (the
    /// SRV02 user manual's motor and gearbox tables, Quanser's VoltPAQ
    /// amplifier ratings): tau = 0.1284 V - 0.0840 w (N m, V, rad/s) below
    /// the current limit.
    pub struct MotorDrive: Copy {
        /// Armature resistance rm [ohm], > 0.
        pub rm: f64 = 2.6, Rule::Positive;
        /// Motor torque constant kt [N m/A], > 0.
        pub kt: f64 = 7.68e-3, Rule::Positive;
        /// Motor back-EMF constant km [V s/rad], >= 0.
        pub km: f64 = 7.68e-3, Rule::NonNegative;
        /// Gear ratio kg (motor turns per hub turn), > 0.
        pub kg: f64 = 70.0, Rule::Positive;
        /// Gearbox efficiency eta_g, in (0, 1].
        pub eta_g: f64 = 0.9, Rule::AboveUpTo { lo: 0.0, hi: 1.0, hi_text: "1", why: " (an efficiency)" };
        /// Motor efficiency eta_m, in (0, 1].
        pub eta_m: f64 = 0.69, Rule::AboveUpTo { lo: 0.0, hi: 1.0, hi_text: "1", why: " (an efficiency)" };
        /// Viscous damping at the hub beq [N m s/rad], >= 0.
        pub beq: f64 = 0.015, Rule::NonNegative;
        /// Amplifier voltage gain, > 0.
        pub amp_gain: f64 = 1.0, Rule::Positive;
        /// Amplifier output voltage limit v_max [V], > 0.
        pub v_max: f64 = 24.0, Rule::Positive;
        /// Amplifier current limit i_max [A], > 0.
        pub i_max: f64 = 4.0, Rule::Positive;
        /// Coulomb friction at the hub tau_c [N m], >= 0: a torque of
        /// magnitude tau_c against the hub's rate, and at rest whatever
        /// torque up to tau_c holds the hub still.
        pub tau_c: f64 = 0.0, Rule::NonNegative;
    }
}

impl MotorDrive {
    /// Hub torque per armature ampere, eta_g kg eta_m kt [N m/A].
    fn torque_per_amp(&self) -> f64 {
        self.eta_g * self.kg * self.eta_m * self.kt
    }

    /// The amplifier's output for the input x [V].
    fn amplified(&self, x: f64) -> f64 {
        (self.amp_gain * x).clamp(-self.v_max, self.v_max)
    }

    /// The hub torque per volt at the amplifier's input below every limit,
    /// at rest [N m/V] (the factor that carries a law in N m to volts).
    pub fn torque_per_volt(&self) -> f64 {
        self.torque_per_amp() * self.amp_gain / self.rm
    }

    /// The hub's viscous damping below the current limit, back-EMF and beq
    /// [N m s/rad].
    pub fn damping(&self) -> f64 {
        self.torque_per_amp() * self.kg * self.km / self.rm + self.beq
    }

    /// The motor's torque without friction at hub rate w.
    fn motor(&self, x: f64, w: f64) -> f64 {
        let i =
            ((self.amplified(x) - self.kg * self.km * w) / self.rm).clamp(-self.i_max, self.i_max);
        self.torque_per_amp() * i - self.beq * w
    }

    /// The torque tau = motor(x, w0 + w1 tau) + f for a constant f (the
    /// friction on one side of rest). Below the current limit the motor is
    /// c V / rm - b w, linear in tau once w = w0 + w1 tau is substituted.
    /// The right-hand side falls as tau grows, so if that solution draws
    /// more than the limit, the solution lies further on, on the limited
    /// branch tau = c i_lim - beq w + f.
    fn closed_with(&self, x: f64, w0: f64, w1: f64, f: f64) -> f64 {
        let c = self.torque_per_amp();
        let v = self.amplified(x);
        let b = self.damping();
        let num = c * v / self.rm - b * w0;
        // f = 0 leaves the sum out, so that a drive without friction keeps
        // its bits (the sign of a zero torque included).
        let num = if f == 0.0 { num } else { num + f };
        let tau = num / (1.0 + w1 * b);
        let i = (v - self.kg * self.km * (w0 + w1 * tau)) / self.rm;
        if i.abs() <= self.i_max {
            return tau;
        }
        let i = self.i_max.copysign(i);
        let num = c * i - self.beq * w0;
        let num = if f == 0.0 { num } else { num + f };
        num / (1.0 + w1 * self.beq)
    }
}

impl DriveStage for MotorDrive {
    /// The motor's torque less the friction: tau_c against a nonzero rate;
    /// at rest the friction takes up to tau_c of the motor's torque (the
    /// rest of the arm's reaction is not known to a stage).
    fn torque(&self, x: f64, w: f64) -> f64 {
        let m = self.motor(x, w);
        if self.tau_c == 0.0 {
            m
        } else if w > 0.0 {
            m - self.tau_c
        } else if w < 0.0 {
            m + self.tau_c
        } else {
            m - m.clamp(-self.tau_c, self.tau_c)
        }
    }

    fn rate_dependent(&self) -> bool {
        true
    }

    /// The motor's torque at the step's mean rate w = w0 + w1 tau in closed
    /// form (`MotorDrive::closed_with`). The friction acts against the
    /// rate at the step's end, end0 + unit tau. Then
    /// tau - motor(w0 + w1 tau) - friction rises strictly in tau (both fall
    /// with the rate), so the solution is unique: the torque that brings
    /// the hub to rest at the step's end, tau_0 = -end0 / unit, when the
    /// motor's torque there lies within tau_c of it (the hub sticks, and a
    /// hub at rest stays at rest), else the solution on the side of rest
    /// where it lies, with the friction of that side. At an instant
    /// (unit = 0) the rate decides the side.
    fn closed(&self, x: f64, rate: StepRate) -> f64 {
        let (w0, w1) = rate.mean();
        if self.tau_c == 0.0 {
            return self.closed_with(x, w0, w1, 0.0);
        }
        if rate.unit == 0.0 {
            return self.torque(x, rate.end0);
        }
        let stop = -rate.end0 / rate.unit;
        let held = stop - self.motor(x, w0 + w1 * stop);
        if held < -self.tau_c {
            // The motor gives more than the stopping torque and the
            // friction: the hub moves forward at the step's end.
            self.closed_with(x, w0, w1, -self.tau_c)
        } else if held > self.tau_c {
            self.closed_with(x, w0, w1, self.tau_c)
        } else {
            stop
        }
    }

    fn affine_damping(&self) -> f64 {
        self.damping()
    }

    /// Below the current limit at both ends of the range (the current is
    /// affine in the rate, so then within it), and with the friction on
    /// one side of rest throughout: e = eta_g kg eta_m kt V / rm -+ tau_c.
    fn affine(&self, x: f64, lo: f64, hi: f64) -> Option<f64> {
        let v = self.amplified(x);
        let within = |w: f64| ((v - self.kg * self.km * w) / self.rm).abs() <= self.i_max;
        if !(lo <= hi && within(lo) && within(hi)) {
            return None;
        }
        let e = self.torque_per_amp() * v / self.rm;
        if self.tau_c == 0.0 {
            Some(e)
        } else if lo > 0.0 {
            Some(e - self.tau_c)
        } else if hi < 0.0 {
            Some(e + self.tau_c)
        } else {
            None
        }
    }

    fn linearised(&self) -> (f64, f64) {
        // The slopes without friction: at rest it has none.
        (self.torque_per_volt(), -self.damping())
    }

    fn input_unit(&self) -> &'static str {
        "V"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FmError;

    #[test]
    fn gain_scales_the_torque_and_names_its_parameter() {
        let d = DriveConfig::Gain(GainDrive { k: 2.5 });
        assert_eq!(d.as_dyn().torque(0.4, 9.0), 1.0);
        assert_eq!(d.as_dyn().torque(-2.0, 0.0), -5.0);
        for k in [0.0, -1.0, f64::NAN] {
            let bad = DriveConfig::Gain(GainDrive { k });
            assert!(matches!(
                bad.validate("drive"),
                Err(FmError::InvalidParameter { name, .. }) if name == "drive.k"
            ));
        }
    }

    #[test]
    fn motor_matches_the_rig_arithmetic() {
        let m = MotorDrive::default();
        // docs/user_guide/rig.md: tau = 0.1284 V - (0.0690 + beq) w below the current limit.
        assert!((m.torque_per_volt() - 0.12840).abs() < 5e-5);
        assert!((m.damping() - (0.0690 + 0.015)).abs() < 5e-5);
        // Stall at 10 V: 3.85 A, below the 4 A limit, 1.284 N m.
        assert!((m.torque(10.0, 0.0) - 1.2840).abs() < 5e-4);
        // No-load speed at 10 V: torque 0 at w = 0.1284 * 10 / 0.0840.
        let w_free = 10.0 * m.torque_per_volt() / m.damping();
        assert!(m.torque(10.0, w_free).abs() < 1e-12);
        assert!((w_free - 15.3).abs() < 0.05);
        // The current limit caps the stall torque of 24 V: 4 A.
        let cap = 0.9 * 70.0 * 0.69 * 7.68e-3 * 4.0;
        assert!((m.torque(24.0, 0.0) - cap).abs() < 1e-12);
    }

    #[test]
    fn motor_closed_torque_solves_its_equation_on_both_branches() {
        let m = MotorDrive::default();
        for x in [-30.0, -10.0, -0.3, 0.0, 0.7, 10.0, 24.0, 100.0] {
            for w0 in [-40.0, -3.0, 0.0, 2.0, 25.0] {
                for w1 in [0.0, 0.1, 5.0, 300.0] {
                    let rate = StepRate {
                        start: w0,
                        end0: w0,
                        unit: 2.0 * w1,
                    };
                    let tau = m.closed(x, rate);
                    let r = m.torque(x, w0 + w1 * tau);
                    assert!((tau - r).abs() <= 1e-12 * r.abs().max(1.0), "{x} {w0} {w1}");
                }
            }
        }
    }

    /// Where the motor says it is affine over a range of rates, its torque
    /// is e - b w at every rate of the range; where it says not, some rate
    /// of the range has the current limited or the friction on the other
    /// side (or at rest).
    #[test]
    fn motor_is_affine_exactly_where_it_says() {
        for tau_c in [0.0, 0.05] {
            let m = MotorDrive {
                tau_c,
                ..MotorDrive::default()
            };
            let b = m.affine_damping();
            for x in [-30.0, -10.0, -0.3, 0.0, 0.7, 10.0, 24.0] {
                for (lo, hi) in [
                    (-40.0, -30.0),
                    (-3.0, -0.5),
                    (-0.5, 0.5),
                    (0.2, 2.0),
                    (1.0, 25.0),
                ] {
                    let ws = (0..=20).map(|i| lo + (hi - lo) * f64::from(i) / 20.0);
                    let fits = |e: f64, w: f64| {
                        let tau = m.torque(x, w);
                        (tau - (e - b * w)).abs() <= 1e-12 * (1.0 + tau.abs())
                    };
                    match m.affine(x, lo, hi) {
                        Some(e) => assert!(ws.clone().all(|w| fits(e, w)), "{x} {lo} {hi}"),
                        None => {
                            let limited = ws.clone().any(|w| {
                                ((m.amplified(x) - m.kg * m.km * w) / m.rm).abs() > m.i_max
                            });
                            assert!(limited || (tau_c > 0.0 && lo <= 0.0 && hi >= 0.0));
                        }
                    }
                }
            }
        }
        let d = GainDrive { k: 2.0 };
        assert_eq!(
            (d.affine(0.3, -1e9, 1e9), d.affine_damping()),
            (Some(0.6), 0.0)
        );
    }

    /// With Coulomb friction the step's torque solves its equation with the
    /// friction against the end rate's sign, or holds the hub at rest at
    /// the step's end with a friction within tau_c; at rest and at an
    /// instant the friction takes up to tau_c of the motor's torque.
    #[test]
    fn motor_with_friction_slides_or_sticks_as_its_equation_says() {
        let m = MotorDrive {
            tau_c: 0.05,
            ..MotorDrive::default()
        };
        let (mut slid, mut stuck) = (0, 0);
        for x in [-30.0, -10.0, -0.3, 0.0, 0.2, 0.7, 10.0] {
            for start in [-3.0, -0.01, 0.0, 0.02, 2.0] {
                for end0 in [-3.0, -0.4, -1e-3, 0.0, 1e-3, 0.5, 3.0] {
                    for unit in [0.1, 5.0, 300.0] {
                        let rate = StepRate { start, end0, unit };
                        let tau = m.closed(x, rate);
                        let (w0, w1) = rate.mean();
                        let motor = m.motor(x, w0 + w1 * tau);
                        let end = end0 + unit * tau;
                        let tol = 1e-12 * motor.abs().max(1.0);
                        if end.abs() > 1e-12 * end0.abs().max(1.0) {
                            slid += 1;
                            let want = motor - 0.05 * end.signum();
                            assert!((tau - want).abs() <= tol, "{x} {rate:?}: {tau} vs {want}");
                        } else {
                            stuck += 1;
                            assert!((tau - motor).abs() <= 0.05 + tol, "{x} {rate:?}");
                        }
                    }
                }
            }
        }
        assert!(slid > 100 && stuck > 20, "{slid} slid, {stuck} stuck");
        // At rest, at an instant: a small voltage is held by the friction.
        assert_eq!(m.closed(0.2, StepRate::at(0.0)), 0.0);
        assert!((m.closed(1.0, StepRate::at(0.0)) - (0.1284 - 0.05)).abs() < 1e-3);
        assert!((m.closed(1.0, StepRate::at(1.0)) - (m.motor(1.0, 1.0) - 0.05)).abs() < 1e-15);
        // The linear model has no friction: the slopes of the motor alone.
        let (g, r) = m.linearised();
        assert!((g - m.torque_per_volt()).abs() < 1e-15 && (r + m.damping()).abs() < 1e-15);
    }

    #[test]
    fn motor_parameters_are_named_when_out_of_range() {
        let bad = |f: fn(&mut MotorDrive), field: &str| {
            let mut m = MotorDrive::default();
            f(&mut m);
            let r = DriveConfig::Motor(m).validate("drive");
            assert!(
                matches!(&r, Err(FmError::InvalidParameter { name, .. }) if name == &format!("drive.{field}")),
                "{field}: {r:?}"
            );
        };
        bad(|m| m.rm = -2.6, "rm");
        bad(|m| m.i_max = 0.0, "i_max");
        bad(|m| m.eta_g = 1.5, "eta_g");
        bad(|m| m.km = -1.0, "km");
    }
}
