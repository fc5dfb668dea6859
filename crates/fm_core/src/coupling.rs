//! Continuous-time control closed implicitly over one plant step.
//!
//! The plant is linear in the torque held over a step, so the state at the
//! end of a step with torque tau is the state of the step with torque 0 plus
//! tau times a fixed unit response ([`crate::integrate::Stepper::unit`]).
//! The controller and the actuator chain, evaluated at that end state, give
//! back a torque Phi(tau). The step closes the loop by solving
//!
//! ```text
//! tau = Phi(tau) = D(Q(u_d(x_{n+1}(tau))))
//! ```
//!
//! instead of holding the torque computed from the state at the start of the
//! step. This is backward Euler for the control: a high-gain law (the
//! proposed law's boundary layer is a gain of about 1e5) stays stable and does
//! not chatter at large steps, where the sampled loop needs a step of about
//! 1e-6 s to converge.
//!
//! With a quantizer Phi is a staircase, and the fixed point may fall on a
//! jump between two adjacent outputs. The solution is then the set-valued
//! one (as in implicit discretisations of sliding-mode control): the command
//! sits on the quantizer's threshold, and the torque is the value between the
//! two outputs that closes the loop, i.e. the step mean of a quantizer that
//! switches between them within the step. The reported quantizer output is
//! the same mixture of the two levels.
//!
//! How the fixed point is found, per step:
//! * **Prediction.** The hub rate at the end of a step is affine in the torque
//!   (its slope is the unit response) and smooth in time along the solution,
//!   also while the law slides; extrapolating it from the last two steps
//!   gives a first torque to O(dt^2).
//! * **With a quantizer** ([`Loop::track`]). The fixed point is an output
//!   level, or a jump where the command sits on a threshold e. From the
//!   previous step's threshold, the staircase is walked (lookups only) to
//!   the edge where its torque passes the predicted torque; Newton steps on
//!   the smooth law (with the controller's closed-form du_d/dtau; secant
//!   steps without it) put u_d(tau) on that threshold; the outputs on the two
//!   sides of e (the chain's `peek`, which also gives the interval of
//!   commands with the same output) tell whether tau lies between them
//!   (done: the set-valued solution), or on which side to look. The walk
//!   then moves threshold by threshold, testing each output level as a fixed
//!   point, and passes thresholds where the torque does not change (levels
//!   inside the dead band, in one lookup: `ActuatorChain::dead_band`). The
//!   previous step's threshold comes with its two flats ([`Edge`]) while the
//!   staircase holds, and the edges walked to are kept by the chain
//!   (`ActuatorChain::next_edge`), so a loop moving between a few
//!   thresholds looks them up. The steps stop on the torque
//!   ([`JUMP_TOL`]), and a Newton step whose predicted error is below that
//!   is taken without evaluating the law at its end (from the first point
//!   on, whose closed-form slope the prediction's evaluation gives).
//!   Evaluations of the law per step in the solve, on the proposed preset:
//!   2.69 with its closed-form slope (3.05 before the first point's slope
//!   entered the error estimate); 4.0 with secant steps (4.7
//!   with the tolerance on the command, 8.0 when the secant also started on
//!   the previous threshold).
//! * **Otherwise, or when that does not settle** ([`Loop::bracketed`]). A
//!   sign change of h(tau) = tau - Phi(tau) is bracketed from the prediction
//!   (h increases for the controllers here: their command falls as the hub
//!   turns faster) and closed by regula falsi (Illinois) where Phi is
//!   continuous, by bisection on a staircase, and by the secant solve of the
//!   threshold crossing once the bracket's ends lie on adjacent flats.

use crate::actuator::{beside, ActuatorChain, Peek};
use crate::control::{Controller, Measurement, Profile};
use crate::error::{FmError, FmResult, Num};

/// Torque of a step and the quantizer output it stands for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Solution {
    pub tau: f64,
    pub v: f64,
    /// On a jump: the threshold the command sits on. The quantizer's state
    /// machine takes exactly this command, so its next state does not hang
    /// on which side of the threshold the solve's last iterate fell.
    pub threshold: Option<f64>,
}

/// One evaluation of the loop at a trial torque.
#[derive(Debug, Clone, Copy)]
struct Point {
    tau: f64,
    /// tau - Phi(tau).
    h: f64,
    /// Phi(tau), the chain's torque.
    phi: f64,
    v: f64,
    u_d: f64,
    /// Commands around u_d with the same torque.
    lo: f64,
    hi: f64,
}

impl Point {
    fn flat(&self) -> bool {
        self.lo < self.hi
    }

    fn done(&self) -> Solution {
        Solution {
            tau: self.phi,
            v: self.v,
            threshold: None,
        }
    }
}

/// What a step hands the next as its starting point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Warm {
    pub tau: f64,
    /// The command at the solution (a threshold when on a jump).
    pub u_d: f64,
    /// du_d/dtau of the law there.
    pub slope: f64,
    /// How far the torque moved (first bracket step of the fallback).
    pub reach: f64,
    /// theta_dot at the ends of the last two steps, older first.
    pub rates: [f64; 2],
    /// On a jump: the threshold and the flats on its two sides, for the
    /// next step's solve to start from while the staircase holds.
    pub edge: Option<Edge>,
}

/// A threshold `e` of the staircase with key `key`
/// ([`ActuatorChain::flat_key`]) and the flats just below and above it,
/// kept only where they are what peeks just beside `e` would give (`e` is
/// an end of both and lies strictly inside neither).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Edge {
    key: (i64, u64),
    e: f64,
    below: Peek,
    above: Peek,
}

impl Edge {
    fn of(key: Option<(i64, u64)>, e: f64, below: Peek, above: Peek) -> Option<Edge> {
        let fits = below.hi == e
            && above.lo == e
            && below.lo < beside(e, -1.0)
            && beside(e, 1.0) < above.hi;
        key.filter(|_| fits).map(|key| Edge {
            key,
            e,
            below,
            above,
        })
    }
}

impl Warm {
    pub(crate) const NONE: Warm = Warm {
        tau: f64::NAN,
        u_d: f64::NAN,
        slope: f64::NAN,
        reach: f64::NAN,
        rates: [f64::NAN; 2],
        edge: None,
    };

    fn at(tau: f64, u_d: f64) -> Warm {
        Warm {
            tau,
            u_d,
            ..Warm::NONE
        }
    }
}

/// Whether `s` is a usable slope of the command in the torque: the
/// controllers here command less as the hub turns faster.
fn falls(s: f64) -> bool {
    s < 0.0 && s.is_finite()
}

/// Most edges the solve moves before its first Newton (or secant) step.
const PRE_WALK: usize = 8;

/// Most trial torques per step; the bracket is far below any tolerance by then.
const MAX_ITER: usize = 200;

/// Relative tolerance on the torque at a jump (on the larger of the two
/// outputs; on the command where both are 0): an error there moves the end
/// state by that torque times the unit response, and the next step's solve
/// starts from the state it produced, so it does not accumulate. The command
/// is steep in the torque (du_d/dtau is about -1.5e4 on the proposed
/// preset), so this stops the secant steps about one evaluation before a
/// tolerance of the same size on the command would.
const JUMP_TOL: f64 = 1e-9;

/// Margin on the predicted error of a Newton step taken without evaluating
/// the law at its end (a factor on the quadratic model's estimate).
const NEWTON_SAFETY: f64 = 4.0;

/// Relative tolerance on tau (and on the threshold crossing) where Phi is
/// continuous: well below anything the state can feel over one step.
const TOL: f64 = 1e-13;

/// One step's loop: the law and the chain, and the end of the step taken
/// with torque 0 with its sensitivity to the torque.
pub(crate) struct Loop<'a> {
    pub controller: &'a dyn Controller,
    pub chain: &'a ActuatorChain,
    /// Measurement at the end of the step taken with torque 0.
    pub base: Measurement,
    /// The measurement's change per unit torque.
    pub unit: Measurement,
    /// The step number, for errors.
    pub step: usize,
    /// For a controller that reads it: the deflection profile at the end
    /// of the step with torque 0, and its change per unit torque.
    pub profile: Option<(&'a [f64], &'a [f64])>,
}

impl Loop<'_> {
    fn command(&self, tau: f64) -> FmResult<f64> {
        self.command_slope(tau, false).map(|(u, _)| u)
    }

    /// The command at `tau` and, when `slope` asks for it and the
    /// controller gives it, du_d/dtau there (NaN otherwise).
    fn command_slope(&self, tau: f64, slope: bool) -> FmResult<(f64, f64)> {
        let m = self.base.shifted(&self.unit, tau);
        let (u, s) = match self.profile {
            Some((base, unit)) => {
                let profile = Profile { base, unit, tau };
                self.controller
                    .command_with(&m, profile)
                    .map(|u| (u, f64::NAN))
            }
            None if slope => self.controller.command_slope(&m, &self.unit),
            None => self.controller.command(&m).map(|u| (u, f64::NAN)),
        }
        .unwrap_or((f64::NAN, f64::NAN));
        if u.is_finite() {
            Ok((u, s))
        } else {
            Err(self.diverged(format!(
                "the controller's command u_d = {} for a trial torque {}",
                Num(u),
                Num(tau)
            )))
        }
    }

    fn eval(&self, tau: f64) -> FmResult<Point> {
        let u_d = self.command(tau)?;
        let p = self.chain.peek(u_d);
        if !p.out.tau.is_finite() {
            return Err(self.diverged(format!(
                "the actuator's torque tau = {} for u_d = {}",
                Num(p.out.tau),
                Num(u_d)
            )));
        }
        Ok(Point {
            tau,
            h: tau - p.out.tau,
            phi: p.out.tau,
            v: p.out.v,
            u_d,
            lo: p.lo,
            hi: p.hi,
        })
    }

    fn diverged(&self, what: String) -> FmError {
        FmError::Diverged {
            t: self.base.t,
            step: self.step,
            what,
        }
    }

    /// Solves tau = Phi(tau) from the previous step's solution `warm` (its
    /// torque, its command and the law's du_d/dtau there; NaN when unknown).
    pub(crate) fn solve(&self, warm: &Warm) -> FmResult<(Solution, Warm)> {
        // The hub rate at the end of a step is affine in the torque and
        // smooth in time along the solution (also while the law slides), so
        // extrapolating it from the last two steps predicts the torque to
        // O(dt^2); the previous torque is the fallback.
        let [r0, r1] = warm.rates;
        let predicted = (2.0 * r1 - r0 - self.base.theta_dot) / self.unit.theta_dot;
        let guess = if predicted.is_finite() {
            predicted
        } else if warm.tau.is_finite() {
            warm.tau
        } else {
            0.0
        };
        if self.chain.quantizer().is_some() {
            if let Some(found) = self.track(guess, warm)? {
                return Ok(found);
            }
        }
        let a = self.eval(guess)?;
        if a.h == 0.0 {
            return Ok((a.done(), Warm::at(a.phi, a.u_d)));
        }
        let floor = 1e-9 * a.tau.abs().max(1.0);
        let first = (warm.reach).max(floor);
        let first = if first.is_finite() { first } else { floor };
        let (lo, hi) = self.expand(a, first)?;
        let sol = self.bracketed(lo, hi)?;
        Ok((sol, Warm::at(sol.tau, self.command(sol.tau)?)))
    }

    /// The fast path with a quantizer. The fixed point is either an output
    /// level (the law's command lands on that level's flat) or a jump, where
    /// the command sits on the threshold e between two flats and the torque
    /// lies between their outputs. Starting from the previous step's
    /// threshold, solve u_d(tau) = e on the smooth law (secant steps), look
    /// at the outputs on both sides of e, and move to the neighbouring
    /// threshold in the direction the fixed point lies. None when that does
    /// not settle within a few thresholds (the bracketing solve takes over).
    fn track(&self, guess: f64, warm: &Warm) -> FmResult<Option<(Solution, Warm)>> {
        let mut t = guess;
        let (mut u, d) = self.command_slope(t, true)?;
        let mut s = if falls(d) { d } else { warm.slope };
        let mut exact = falls(d);
        // The threshold to aim at: the previous solution's command, or the
        // nearest edge of the flat the guess lands on.
        let start = if warm.u_d.is_finite() { warm.u_d } else { u };
        let key = self.chain.flat_key();
        // e and the flats just below and above it: the previous step's,
        // while the staircase is the same and the solve starts on its
        // threshold (they are what the peeks below would give), else from
        // the flats just below and above start. Usually start is the
        // previous threshold, which the quantizer computes afresh at every
        // lookup (an end of a flat); inputs strictly inside flats are
        // answered from its memory.
        let kept = warm.edge.filter(|k| Some(k.key) == key && k.e == start);
        let (mut e, mut below, mut above) = if let Some(k) = kept {
            (k.e, k.below, k.above)
        } else {
            let left = self.chain.peek(beside(start, -1.0));
            let right = self.chain.peek(beside(start, 1.0));
            if !(left.is_flat() && right.is_flat()) {
                return Ok(None);
            }
            if left.hi <= right.lo {
                // Two flats meet at start (or within a rounding of it).
                let e = if start == right.lo { start } else { left.hi };
                (e, left, right)
            } else if (start - right.lo).abs() <= (right.hi - start).abs() {
                (right.lo, self.chain.peek(beside(right.lo, -1.0)), right)
            } else {
                (right.hi, right, self.chain.peek(beside(right.hi, 1.0)))
            }
        };
        // Move to the edge where the staircase's torque passes the guess:
        // the prediction is good to O(dt^2) and the outputs are far apart,
        // so that is the jump the solution sits on, or next to the flat it
        // lies on, unless the guess is poor (the loop below walks on from
        // there). Lookups only, no evaluation of the law; on a coarse
        // staircase, where a few lookups reach it (on a fine one the walk
        // would cost more than the secant steps it saves).
        let pre_walk = if self.chain.coarse() { PRE_WALK } else { 0 };
        for _ in 0..pre_walk {
            let (c_lo, c_hi) = (below.out.tau, above.out.tau);
            let ordered = below.is_flat() && above.is_flat() && c_lo <= c_hi;
            if !ordered || (guess >= c_lo && guess <= c_hi) {
                break;
            }
            let up = guess > c_hi;
            match self.chain.next_edge(if up { above } else { below }, up) {
                Some(next) => (e, below, above) = next,
                None => break,
            }
        }
        for _ in 0..6 {
            let tol_tau = JUMP_TOL * above.out.tau.abs().max(below.out.tau.abs());
            let Some((t1, u1, s1, x1)) = self.hit(e, tol_tau, (t, u, s, exact))? else {
                return Ok(None);
            };
            (t, u, s, exact) = (t1, u1, s1, x1);
            let (c_hi, c_lo) = (above.out.tau, below.out.tau);
            if !(above.is_flat() && below.is_flat() && c_lo <= c_hi) {
                return Ok(None);
            }
            let warm = Warm {
                tau: t,
                u_d: e,
                slope: s,
                ..Warm::NONE
            };
            if t >= c_lo && t <= c_hi {
                // On the jump: the torque between the two outputs.
                let lambda = if c_hi > c_lo {
                    (t - c_lo) / (c_hi - c_lo)
                } else {
                    0.0
                };
                let v = below.out.v + lambda * (above.out.v - below.out.v);
                let sol = Solution {
                    tau: t,
                    v,
                    threshold: Some(e),
                };
                let edge = Edge::of(key, e, below, above);
                return Ok(Some((sol, Warm { edge, ..warm })));
            }
            // Beyond the jump: the fixed point is on the flat above (t > c_hi,
            // a smaller torque, a larger command) or below, or further on.
            let up = t > c_hi;
            let side = if up { above } else { below };
            let c = side.out.tau;
            // Phi(c) = c makes c itself the fixed point (several flats may
            // share one torque, as the dead band does).
            let uc = self.command(c)?;
            let p = self.chain.peek(uc);
            if p.out.tau == c {
                return Ok(Some((
                    Solution {
                        tau: c,
                        v: p.out.v,
                        threshold: None,
                    },
                    Warm {
                        tau: c,
                        u_d: uc,
                        ..warm
                    },
                )));
            }
            match self.chain.next_edge(side, up) {
                Some(next) => (e, below, above) = next,
                None => return Ok(None),
            }
        }
        Ok(None)
    }

    /// Solves u_d(tau) = e from (t, u = u_d(t)) with slope `s` (du_d/dtau,
    /// estimated when not negative), to `tol_tau` on the torque (the next
    /// step's length) or [`JUMP_TOL`] relative on the command. Newton steps
    /// where the controller gives du_d/dtau in closed form, secant steps
    /// otherwise; once the crossing is bracketed, a step that leaves the
    /// bracket is replaced by an Illinois step inside it, and without a
    /// bracket a step that does not halve |g| is doubled (the law is a steep
    /// sigmoid across its boundary layer, flat outside it). `exact`: `s`
    /// is the closed-form du_d/dtau at `t`. Returns (tau, u_d(tau), slope,
    /// whether that slope is the closed form at tau), or None if no
    /// crossing is found.
    fn hit(
        &self,
        e: f64,
        tol_tau: f64,
        (t, u, s, exact): (f64, f64, f64, bool),
    ) -> FmResult<Option<(f64, f64, f64, bool)>> {
        let tol_u = JUMP_TOL * e.abs().max(1e-300);
        let near = |g: f64, slope: f64| g.abs() <= tol_u || (g / slope).abs() <= tol_tau;
        let (mut x0, mut g0) = (t, u - e);
        if near(g0, s) {
            return Ok(Some((t, u, s, exact)));
        }
        // The closed-form slope at x0 where it is known: from the start
        // point's own evaluation, else once x0 is one of this solve's points.
        let mut d0 = if exact { s } else { f64::NAN };
        let mut s = s;
        if !falls(s) {
            let t1 = t + 1e-7 * t.abs().max(1.0);
            s = (self.command(t1)? - u) / (t1 - t);
            if !falls(s) {
                return Ok(None);
            }
        }
        let mut x1 = x0 - g0 / s;
        let (u1, mut d1) = self.command_slope(x1, true)?;
        let mut g1 = u1 - e;
        // The bracket (a, ga) / (b, gb) once g has changed sign, with the
        // Illinois weights of its ends.
        let mut bracket: Option<(f64, f64, f64, f64)> = None;
        let mut kept = 0_i8;
        for _ in 0..MAX_ITER {
            if (g1 < 0.0) != (g0 < 0.0) {
                bracket = Some((x0, g0, x1, g1));
                kept = 0;
            } else if let Some((a, ga, b, gb)) = bracket {
                // x1 replaced the end of its own sign; halve the other's g
                // when that end stays twice in a row (Illinois).
                let side = if (g1 < 0.0) == (ga < 0.0) { 1 } else { -1 };
                bracket = Some(if side == 1 {
                    (x1, g1, b, if kept == 1 { 0.5 * gb } else { gb })
                } else {
                    (a, if kept == -1 { 0.5 * ga } else { ga }, x1, g1)
                });
                kept = side;
            }
            // The Newton step with the closed-form slope, else the secant.
            let (slope, step) = if falls(d1) {
                (d1, x1 - g1 / d1)
            } else {
                let slope = (g1 - g0) / (x1 - x0);
                let secant = x1 - g1 * (x1 - x0) / (g1 - g0);
                (if falls(slope) { slope } else { s }, secant)
            };
            if near(g1, slope) {
                return Ok(Some((x1, g1 + e, slope, falls(d1))));
            }
            let inside = |x: f64| bracket.is_none_or(|(a, _, b, _)| x > a.min(b) && x < a.max(b));
            // Newton's error after the step is about kappa * step^2, kappa =
            // |u_d'' / (2 u_d')| (the change of the slope since the last
            // point); a step whose error is below the tolerance is taken
            // without evaluating the law at its end.
            if falls(d0) && falls(d1) && inside(step) {
                let kappa = (d1 - d0).abs() / (2.0 * d1.abs() * (x1 - x0).abs());
                let delta = step - x1;
                if NEWTON_SAFETY * kappa * delta * delta <= tol_tau {
                    return Ok(Some((step, e, d1, false)));
                }
            }
            let x2 = match bracket {
                Some((a, ga, b, gb)) => {
                    if (b - a).abs() <= JUMP_TOL * a.abs().max(b.abs()).max(1.0) {
                        return Ok(Some((x1, g1 + e, s, false)));
                    }
                    if step.is_finite() && inside(step) {
                        step
                    } else {
                        let falsi = a - ga * (b - a) / (gb - ga);
                        if inside(falsi) {
                            falsi
                        } else {
                            0.5 * (a + b)
                        }
                    }
                }
                None if step.is_finite() && g1.abs() < 0.5 * g0.abs() => step,
                None => x1 + 2.0 * (x1 - x0),
            };
            let (u2, d2) = self.command_slope(x2, true)?;
            (x0, g0, d0, x1, g1, d1) = (x1, g1, d1, x2, u2 - e, d2);
        }
        Ok(None)
    }

    /// Walks from `p` against the sign of h in doubling steps until h
    /// changes sign; returns (h < 0 end, h > 0 end).
    fn expand(&self, mut p: Point, first: f64) -> FmResult<(Point, Point)> {
        let dir = if p.h > 0.0 { -1.0 } else { 1.0 };
        let mut step = first;
        for _ in 0..2100 {
            let q = self.eval(p.tau + dir * step)?;
            if q.h == 0.0 || (q.h < 0.0) != (p.h < 0.0) {
                return Ok(if p.h < 0.0 { (p, q) } else { (q, p) });
            }
            p = q;
            step *= 2.0;
            if !step.is_finite() {
                break;
            }
        }
        Err(self.diverged(format!(
            "no torque closes the loop (tau - Phi(tau) keeps its sign up to tau = {})",
            Num(p.tau)
        )))
    }

    /// Root of h between lo.tau and hi.tau, h(lo) < 0 <= h(hi).
    fn bracketed(&self, mut lo: Point, mut hi: Point) -> FmResult<Solution> {
        if hi.h == 0.0 {
            return Ok(hi.done());
        }
        // Illinois weights (continuous chain) and a bisection after an end
        // is kept twice in a row (staircase).
        let (mut w_lo, mut w_hi) = (1.0, 1.0);
        let mut last_kept = 0_i8;
        let mut bisect = false;
        for _ in 0..MAX_ITER {
            let width = (hi.tau - lo.tau).abs();
            let scale = lo.tau.abs().max(hi.tau.abs()).max(1.0);
            let inside = |x: f64| x > lo.tau.min(hi.tau) && x < lo.tau.max(hi.tau);
            let mid = 0.5 * (lo.tau + hi.tau);
            let staircase = lo.flat() && hi.flat();
            let x = if staircase && lo.phi == hi.phi {
                // One output at both ends: the fixed point is that output,
                // strictly inside since lo.tau < phi < hi.tau.
                lo.phi
            } else if let Some(edge) = shared_edge(&lo, &hi) {
                return self.across(&lo, &hi, edge);
            } else if width <= TOL * scale {
                return Ok(between(&lo, &hi, mid));
            } else if bisect || staircase {
                mid
            } else {
                let falsi = lo.tau - w_lo * lo.h * (hi.tau - lo.tau) / (w_hi * hi.h - w_lo * lo.h);
                if inside(falsi) {
                    falsi
                } else {
                    mid
                }
            };
            let p = self.eval(x)?;
            if p.h == 0.0 || (!p.flat() && p.h.abs() <= TOL * scale) {
                return Ok(p.done_at(x));
            }
            let keep = if p.h < 0.0 { -1 } else { 1 };
            bisect = staircase && !bisect && keep == last_kept;
            if p.h < 0.0 {
                lo = p;
                w_lo = 1.0;
                if last_kept == -1 {
                    w_hi *= 0.5;
                }
            } else {
                hi = p;
                w_hi = 1.0;
                if last_kept == 1 {
                    w_lo *= 0.5;
                }
            }
            last_kept = keep;
        }
        Ok(between(&lo, &hi, 0.5 * (lo.tau + hi.tau)))
    }

    /// The bracket's ends lie on adjacent flats meeting at the command
    /// `edge`: find where the law crosses it, and the torque there.
    fn across(&self, lo: &Point, hi: &Point, edge: f64) -> FmResult<Solution> {
        // Illinois on g(tau) = u_d(tau) - edge, which changes sign in the bracket.
        let (mut a, mut ga) = (lo.tau, lo.u_d - edge);
        let (mut b, mut gb) = (hi.tau, hi.u_d - edge);
        let mut side = 0_i8;
        let scale = edge.abs().max(f64::MIN_POSITIVE);
        for _ in 0..MAX_ITER {
            if (b - a).abs() <= TOL * a.abs().max(b.abs()).max(1.0) {
                break;
            }
            let mut x = a - ga * (b - a) / (gb - ga);
            if !(x > a.min(b) && x < a.max(b)) {
                x = 0.5 * (a + b);
            }
            let gx = self.command(x)? - edge;
            if gx == 0.0 || gx.abs() <= TOL * scale {
                a = x;
                b = x;
                break;
            }
            if (gx < 0.0) == (ga < 0.0) {
                a = x;
                ga = gx;
                if side == 1 {
                    gb *= 0.5;
                }
                side = 1;
            } else {
                b = x;
                gb = gx;
                if side == -1 {
                    ga *= 0.5;
                }
                side = -1;
            }
        }
        let jump = 0.5 * (a + b);
        // h = tau - phi_lo < 0 up to the jump and tau - phi_hi > 0 after it;
        // a fixed point on either flat wins over the jump.
        let (from, to) = (lo.tau.min(hi.tau), lo.tau.max(hi.tau));
        let on = |p: &Point| {
            let (a, b) = if p.tau <= jump {
                (from, jump)
            } else {
                (jump, to)
            };
            p.phi >= a && p.phi <= b
        };
        if on(lo) {
            return Ok(lo.done());
        }
        if on(hi) {
            return Ok(hi.done());
        }
        let lambda = if hi.phi == lo.phi {
            0.0
        } else {
            ((jump - lo.phi) / (hi.phi - lo.phi)).clamp(0.0, 1.0)
        };
        Ok(Solution {
            tau: jump,
            v: lo.v + lambda * (hi.v - lo.v),
            threshold: Some(edge),
        })
    }
}

impl Point {
    /// A root found at trial `x` (h = 0 or within tolerance).
    fn done_at(&self, x: f64) -> Solution {
        Solution {
            tau: x,
            v: self.v,
            threshold: None,
        }
    }
}

/// A torque `tau` inside a bracket that has shrunk below the tolerance
/// without a fixed point being identified: `v` mixes the ends' outputs in
/// the proportion tau takes between their torques (as on a jump).
fn between(lo: &Point, hi: &Point, tau: f64) -> Solution {
    let lambda = if hi.phi == lo.phi {
        0.5
    } else {
        ((tau - lo.phi) / (hi.phi - lo.phi)).clamp(0.0, 1.0)
    };
    Solution {
        tau,
        v: lo.v + lambda * (hi.v - lo.v),
        threshold: None,
    }
}

/// The command where the flats of `p` and `q` meet, if they are adjacent
/// (edges equal to a relative 1e-12: the logarithmic quantizer's band edges
/// are the same number computed two ways).
fn shared_edge(p: &Point, q: &Point) -> Option<f64> {
    if !(p.flat() && q.flat()) || p.phi == q.phi {
        return None;
    }
    let near = |x: f64, y: f64| x.is_finite() && (x - y).abs() <= 1e-12 * x.abs().max(y.abs());
    if near(p.lo, q.hi) {
        Some(0.5 * (p.lo + q.hi))
    } else if near(p.hi, q.lo) {
        Some(0.5 * (p.hi + q.lo))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::actuator::{ActuatorConfig, DeadZoneConfig, QuantizerConfig};
    use crate::control::{ControllerConfig, PidParams};

    /// A step that starts from the previous step's kept edge solves exactly
    /// as one that looks its flats up afresh: a stiff PD law through the
    /// paper's quantizer and dead zone on a rigid hub (inertia I, stepped
    /// exactly), each step solved both ways.
    #[test]
    fn a_kept_edge_solves_as_a_fresh_start() -> FmResult<()> {
        let (inertia, dt, theta_d) = (0.01, 1e-3, 0.5);
        let pd = ControllerConfig::Pid(PidParams {
            kp: 40.0,
            ki: 0.0,
            kd: 3.0,
        });
        let mut controller = pd.build("controller")?;
        let mut chain = ActuatorChain::new(&ActuatorConfig {
            quantizer: Some(QuantizerConfig::default()),
            dead_zone: Some(DeadZoneConfig::SIMULATION),
            ..Default::default()
        })?;
        let unit = Measurement {
            theta: dt * dt / (2.0 * inertia),
            theta_dot: dt / inertia,
            ..Measurement::ZERO
        };
        let at = |t: f64, theta: f64, theta_dot: f64| Measurement {
            t,
            theta_d,
            theta,
            theta_dot,
            ..Measurement::ZERO
        };
        let (mut theta, mut w) = (0.0, 0.0);
        let mut warm = Warm::NONE;
        let (mut kept, mut jumps) = (0, 0);
        for step in 0..3000 {
            let t = (step + 1) as f64 * dt;
            let solve = Loop {
                controller: &*controller,
                chain: &chain,
                base: at(t, theta + w * dt, w),
                unit,
                step,
                profile: None,
            };
            let (sol, next) = solve.solve(&warm)?;
            let (fresh, fresh_next) = solve.solve(&Warm { edge: None, ..warm })?;
            assert_eq!(sol, fresh, "step {step}");
            let bits = |w: &Warm| [w.tau, w.u_d, w.slope].map(f64::to_bits);
            assert_eq!(bits(&next), bits(&fresh_next), "step {step}");
            kept += usize::from(
                warm.edge
                    .is_some_and(|k| chain.flat_key() == Some(k.key) && k.e == warm.u_d),
            );
            jumps += usize::from(sol.threshold.is_some());
            theta += w * dt + sol.tau * unit.theta;
            w += sol.tau * unit.theta_dot;
            let u_d = controller.update(&at(t, theta, w), dt, &mut [f64::NAN])?;
            chain.apply(sol.threshold.unwrap_or(u_d));
            warm = Warm {
                reach: 2.0 * (sol.tau - warm.tau).abs(),
                rates: [warm.rates[1], w],
                ..next
            };
        }
        // Measured: 1406 of the 1407 steps on a jump.
        assert!(
            kept > 1000,
            "{kept} steps of {jumps} on a jump started from a kept edge"
        );
        Ok(())
    }
}
