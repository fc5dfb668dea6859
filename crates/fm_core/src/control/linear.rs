//! A linear state-space law on named measured signals:
//!
//! ```text
//! u_d = c x + d y,    x' = A x + B y    (continuous),
//!                     x_{k+1} = A x_k + B y_k    (discrete, period T),
//! ```
//!
//! y the signals named by `inputs` (any of the measurement table, or
//! `theta_d`), x the law's own state. The command is a pure function of the
//! measurement and the state ([`Controller::command`]), so the
//! continuous-time loop closes it implicitly like the built-in laws; the
//! state advances after each control instant with y held over the period,
//! exactly for a continuous law (zero-order hold: the matrix exponential of
//! Van Loan's block [[A, B], [0, 0]] T, computed once per period), and is the
//! law's own step for a discrete one, whose period must be the loop's `ts`.
//! A law without states (`a`, `b`, `c` empty) is a static gain u_d = d y.

use nalgebra::DMatrix;

use super::{check_ts, Controller, Measurement, RunContext, MEASURED};
use crate::error::{FmError, FmResult, Num};
use crate::params;
use crate::schema::{join, Rule};

/// The names a linear law reads besides the measurement table.
const EXTRA_INPUTS: &[&str] = &["theta_d"];

/// Relative tolerance between a discrete law's period and the loop's `ts`
/// (both are written in decimal; `ts` is already a multiple of `dt` to 1e-9).
const PERIOD_RTOL: f64 = 1e-9;

params! {
    /// A linear state-space law u_d = c x + d y, x' = a x + b y (or
    /// x_{k+1} = a x_k + b y_k with `period`), on the measured signals y
    /// named by `inputs`; a static gain u_d = d y when `a`, `b`, `c` are
    /// empty. Closed implicitly like the built-in laws in continuous time,
    /// its state advanced exactly under zero-order hold.
    pub struct LinearParams {
        /// The signals y the law reads, in order: names of the measurement
        /// table (flexquant.MEASURED) or theta_d.
        pub inputs: Vec<String> = Vec::new(), Rule::Any;
        /// State matrix A, n rows of n (rows of numbers; empty for a static gain).
        pub a: Vec<Vec<f64>> = Vec::new(), Rule::Finite;
        /// Input matrix B, n rows of one value per input.
        pub b: Vec<Vec<f64>> = Vec::new(), Rule::Finite;
        /// Output row c, n values.
        pub c: Vec<f64> = Vec::new(), Rule::Finite;
        /// Feedthrough row d, one value per input [N m per unit of the signal].
        pub d: Vec<f64> = Vec::new(), Rule::Finite;
        /// Initial state x(0), n values; empty: zero.
        pub x0: Vec<f64> = Vec::new(), Rule::Finite;
        /// Sample period [s] of a discrete law (it must equal the loop's ts);
        /// absent: a continuous law.
        pub period: Option<f64> = None, Rule::Positive;
    }
    check(p, path) {
        p.check_shapes(path)
    }
}

impl LinearParams {
    /// The law's number of states.
    pub fn order(&self) -> usize {
        self.a.len()
    }

    fn check_shapes(&self, path: &str) -> FmResult<()> {
        for (i, name) in self.inputs.iter().enumerate() {
            if !MEASURED.iter().any(|s| s.name == name) && !EXTRA_INPUTS.contains(&name.as_str()) {
                let known: Vec<&str> = MEASURED
                    .iter()
                    .map(|s| s.name)
                    .chain(EXTRA_INPUTS.iter().copied())
                    .collect();
                return Err(FmError::invalid(
                    join(path, &format!("inputs.{}", i + 1)),
                    format!("{name:?}"),
                    format!(
                        "is not a measured signal; must be one of {}",
                        known.join(", ")
                    ),
                ));
            }
        }
        let rows = [(("c", self.c.as_slice()), ("d", self.d.as_slice()))];
        check_state_space(path, &self.inputs, &self.a, &self.b, &rows, &self.x0)
    }

    /// A discrete law runs only in a sampled loop of its own period: checked
    /// against the run's `ts` before the run (errors name `{path}.period`).
    fn check_period(&self, ts: Option<f64>, path: &str) -> FmResult<()> {
        check_period(self.period, ts, path)
    }
}

/// A discrete law's `period` (None: a continuous law) against the loop's
/// `ts` (None: continuous time): a discrete law runs only in a sampled loop
/// of its own period. Errors name `{path}.period`.
pub(crate) fn check_period(period: Option<f64>, ts: Option<f64>, path: &str) -> FmResult<()> {
    let Some(period) = period else {
        return Ok(());
    };
    let name = join(path, "period");
    match ts {
        None => Err(FmError::invalid(
            &name,
            Num(period),
            format!(
                "a discrete law runs in a sampled loop: set ts = {} s, or drop period \
                 for a continuous law",
                Num(period)
            ),
        )),
        Some(ts) if (ts - period).abs() > PERIOD_RTOL * period => Err(FmError::invalid(
            &name,
            Num(period),
            format!("must equal the control period ts = {} s", Num(ts)),
        )),
        Some(_) => Ok(()),
    }
}

impl super::ControllerKind for LinearParams {
    fn build(&self) -> Box<dyn Controller> {
        Box::new(LinearController::new(self))
    }

    /// A discrete law's period is the loop's; with sensors, every input is
    /// one they give.
    fn check_run(&self, run: &RunContext, path: &str) -> FmResult<()> {
        self.check_period(run.ts, path)?;
        for (k, name) in self.inputs.iter().enumerate() {
            run.check_sensed(&join(path, &format!("inputs.{}", k + 1)), name)?;
        }
        Ok(())
    }
}

/// One output of a state-space law as its checks see it: its `c` row and
/// its `d` row, each with the field that names it in errors.
pub(crate) type OutputRows<'a> = ((&'a str, &'a [f64]), (&'a str, &'a [f64]));

/// Checks the shapes of a state-space law on the signals `inputs` (p of
/// them): `a` n x n (n its rows), `b` n x p, each output's `c` row n values
/// and `d` row p values (each named in errors by its field), `x0` n values
/// or none. Errors name `{path}.{field}`.
pub(crate) fn check_state_space(
    path: &str,
    inputs: &[String],
    a: &[Vec<f64>],
    b: &[Vec<f64>],
    outputs: &[OutputRows<'_>],
    x0: &[f64],
) -> FmResult<()> {
    let (n, p) = (a.len(), inputs.len());
    let shape = |field: &str, rows: usize, cols: usize, what: &str| -> FmResult<()> {
        Err(FmError::invalid(
            join(path, field),
            format!("{rows} x {cols}"),
            what.to_string(),
        ))
    };
    if let Some(r) = a.iter().position(|row| row.len() != n) {
        return shape(
            &format!("a.{}", r + 1),
            1,
            a[r].len(),
            &format!("must hold n = {n} values (A is n x n, n the number of its rows)"),
        );
    }
    if b.len() != n {
        return shape(
            "b",
            b.len(),
            p,
            &format!("must have n = {n} rows (the rows of a), one value per input"),
        );
    }
    if let Some(r) = b.iter().position(|row| row.len() != p) {
        return shape(
            &format!("b.{}", r + 1),
            1,
            b[r].len(),
            &format!("must hold one value per input ({p}: {inputs:?})"),
        );
    }
    for ((c_field, c), (d_field, d)) in outputs {
        if c.len() != n {
            return shape(
                c_field,
                1,
                c.len(),
                &format!("must hold n = {n} values (the rows of a)"),
            );
        }
        if d.len() != p {
            return shape(
                d_field,
                1,
                d.len(),
                &format!("must hold one value per input ({p}: {inputs:?})"),
            );
        }
    }
    if !x0.is_empty() && x0.len() != n {
        return shape(
            "x0",
            1,
            x0.len(),
            &format!("must hold n = {n} values (the rows of a), or be empty for zero"),
        );
    }
    Ok(())
}

/// Where an input is read from.
#[derive(Debug, Clone, Copy)]
enum Input {
    /// `MEASURED[i]`.
    Measured(usize),
    ThetaD,
}

impl Input {
    fn read(self, m: &Measurement) -> f64 {
        match self {
            Input::Measured(i) => m.signal(i),
            Input::ThetaD => m.theta_d,
        }
    }
}

/// The step of the state over one period: x <- phi x + gamma y.
#[derive(Debug, Clone)]
struct Step {
    ts: f64,
    /// n x n and n x p, row-major.
    phi: Vec<f64>,
    gamma: Vec<f64>,
}

/// The state of a linear law x' = A x + B y (or x_{k+1} = A x_k + B y_k
/// with a `period`) and its exact step under zero-order hold, whatever the
/// law's outputs: the single link's law and the arm's law across its joints
/// read it.
#[derive(Debug, Clone)]
pub(crate) struct StateSpace {
    n: usize,
    np: usize,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    period: Option<f64>,
    /// Where a discrete law's period is named in errors.
    period_path: String,
    x0: Vec<f64>,
    x: Vec<f64>,
    next: Vec<f64>,
    step: Option<Step>,
}

impl StateSpace {
    /// The law of the rows `a` (n x n) and `b` (n x `np`), from `x0` (empty:
    /// zero); a discrete one's period is `period_path` in errors.
    pub(crate) fn new(
        a: &[Vec<f64>],
        b: &[Vec<f64>],
        np: usize,
        x0: &[f64],
        period: Option<f64>,
        period_path: &str,
    ) -> Self {
        let n = a.len();
        let x0 = if x0.is_empty() {
            vec![0.0; n]
        } else {
            x0.to_vec()
        };
        StateSpace {
            n,
            np,
            a: DMatrix::from_fn(n, n, |i, j| a[i][j]),
            b: DMatrix::from_fn(n, np, |i, j| b[i][j]),
            period,
            period_path: period_path.to_string(),
            x: x0.clone(),
            x0,
            next: vec![0.0; n],
            step: None,
        }
    }

    /// The current state.
    pub(crate) fn x(&self) -> &[f64] {
        &self.x
    }

    /// Back to the initial state.
    pub(crate) fn reset(&mut self) {
        self.x.copy_from_slice(&self.x0);
    }

    /// Sets up the state's step over `ts`, once per period.
    fn ensure_step(&mut self, ts: f64) -> FmResult<()> {
        if !matches!(&self.step, Some(s) if s.ts == ts) {
            let (n, np) = (self.n, self.np);
            let (phi, gamma) = match self.period {
                Some(period) => {
                    if (ts - period).abs() > PERIOD_RTOL * period {
                        return Err(FmError::invalid(
                            "ts",
                            Num(ts),
                            format!(
                                "must equal the discrete law's period {} = {} s",
                                self.period_path,
                                Num(period)
                            ),
                        ));
                    }
                    (self.a.clone(), self.b.clone())
                }
                None => zoh(&self.a, &self.b, ts),
            };
            if phi.iter().chain(gamma.iter()).any(|x| !x.is_finite()) {
                return Err(FmError::invalid(
                    "ts",
                    Num(ts),
                    "the law's matrix exponential over the period overflowed",
                ));
            }
            self.step = Some(Step {
                ts,
                phi: (0..n * n).map(|k| phi[(k / n, k % n)]).collect(),
                gamma: (0..n * np).map(|k| gamma[(k / np, k % np)]).collect(),
            });
        }
        Ok(())
    }

    /// Advances the state over `ts` with the inputs `y` held.
    pub(crate) fn advance(&mut self, y: &[f64], ts: f64) -> FmResult<()> {
        self.ensure_step(ts)?;
        let (n, np) = (self.n, self.np);
        if let Some(step) = &self.step {
            for (r, out) in self.next.iter_mut().enumerate() {
                let px: f64 = step.phi[r * n..(r + 1) * n]
                    .iter()
                    .zip(&self.x)
                    .map(|(a, x)| a * x)
                    .sum();
                let gy: f64 = step.gamma[r * np..(r + 1) * np]
                    .iter()
                    .zip(y)
                    .map(|(g, y)| g * y)
                    .sum();
                *out = px + gy;
            }
        }
        std::mem::swap(&mut self.x, &mut self.next);
        Ok(())
    }

    /// c x + d y of one output row.
    pub(crate) fn output(&self, c: &[f64], d: &[f64], y: impl Iterator<Item = f64>) -> f64 {
        let cx: f64 = c.iter().zip(&self.x).map(|(c, x)| c * x).sum();
        let dy: f64 = d.iter().zip(y).map(|(d, y)| d * y).sum();
        cx + dy
    }
}

#[derive(Debug, Clone)]
pub(crate) struct LinearController {
    inputs: Vec<Input>,
    state: StateSpace,
    c: Vec<f64>,
    d: Vec<f64>,
    /// The inputs of the last update (scratch).
    y: Vec<f64>,
}

impl LinearController {
    pub(crate) fn new(p: &LinearParams) -> Self {
        let np = p.inputs.len();
        let inputs = p
            .inputs
            .iter()
            .map(|name| match MEASURED.iter().position(|s| s.name == name) {
                Some(i) => Input::Measured(i),
                None => Input::ThetaD,
            })
            .collect();
        LinearController {
            inputs,
            state: StateSpace::new(&p.a, &p.b, np, &p.x0, p.period, "controller.period"),
            c: p.c.clone(),
            d: p.d.clone(),
            y: vec![0.0; np],
        }
    }

    fn law(&self, m: &Measurement) -> f64 {
        self.state
            .output(&self.c, &self.d, self.inputs.iter().map(|i| i.read(m)))
    }
}

/// Exact zero-order-hold discretisation over `ts`: e^{A ts} and
/// Int_0^ts e^{A s} ds B, the top blocks of e^Z with Z = [[A, B], [0, 0]] ts.
fn zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, ts: f64) -> (DMatrix<f64>, DMatrix<f64>) {
    let (n, p) = (a.nrows(), b.ncols());
    if n == 0 {
        return (DMatrix::zeros(0, 0), DMatrix::zeros(0, p));
    }
    let mut z = DMatrix::zeros(n + p, n + p);
    z.view_mut((0, 0), (n, n)).copy_from(&(a * ts));
    z.view_mut((0, n), (n, p)).copy_from(&(b * ts));
    let e = z.exp();
    (
        e.view((0, 0), (n, n)).into_owned(),
        e.view((0, n), (n, p)).into_owned(),
    )
}

impl Controller for LinearController {
    fn update(&mut self, m: &Measurement, ts: f64, _out: &mut [f64]) -> FmResult<f64> {
        let ts = check_ts(ts)?;
        let u_d = self.law(m);
        for (y, i) in self.y.iter_mut().zip(&self.inputs) {
            *y = i.read(m);
        }
        self.state.advance(&self.y, ts)?;
        Ok(u_d)
    }

    fn command(&self, m: &Measurement) -> Option<f64> {
        Some(self.law(m))
    }

    fn reset(&mut self) {
        self.state.reset();
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::super::test_util::{assert_rel, expect_invalid, meas, names, update};
    use super::*;
    use crate::schema::Params;

    /// A first-order lag x' = -x/T + y/T, u = x, driven by a held y = 1:
    /// x(t) = 1 - e^{-t/T} at every instant, whatever the period.
    #[test]
    fn a_continuous_state_advances_exactly_under_zero_order_hold() {
        let tc = 0.3;
        let p = LinearParams {
            inputs: names(&["theta"]),
            a: vec![vec![-1.0 / tc]],
            b: vec![vec![1.0 / tc]],
            c: vec![1.0],
            d: vec![0.0],
            ..Default::default()
        };
        p.validate("controller").unwrap();
        let mut ctl = LinearController::new(&p);
        let m = meas(1.0, 0.0, 0.0, 0.0);
        let mut t = 0.0;
        for ts in [0.01, 0.2, 0.05, 1.0] {
            let u = update(&mut ctl, &m, ts).unwrap().u_d;
            assert_rel(u, 1.0 - (-t / tc).exp(), 1e-14, "u at the instant");
            t += ts;
        }
        assert_rel(
            ctl.command(&m).unwrap(),
            1.0 - (-t / tc).exp(),
            1e-14,
            "command",
        );
        ctl.reset();
        assert_eq!(ctl.command(&m).unwrap(), 0.0);
    }

    /// A double integrator with B on the second state: the exact ZOH step
    /// is [[1, T], [0, 1]], [T^2/2, T].
    #[test]
    fn van_loan_gives_the_double_integrator_step() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let (phi, gamma) = zoh(&a, &b, 0.5);
        let expect_phi = [1.0, 0.5, 0.0, 1.0];
        for (k, e) in expect_phi.iter().enumerate() {
            assert!((phi[(k / 2, k % 2)] - e).abs() < 1e-15);
        }
        assert!((gamma[(0, 0)] - 0.125).abs() < 1e-15);
        assert!((gamma[(1, 0)] - 0.5).abs() < 1e-15);
    }

    #[test]
    fn a_static_gain_reads_the_named_signals() {
        let p = LinearParams {
            inputs: names(&["theta", "theta_d", "theta_dot", "tip"]),
            d: vec![-20.0, 20.0, -5.0, 3.0],
            ..Default::default()
        };
        p.validate("controller").unwrap();
        let mut ctl = LinearController::new(&p);
        let m = meas(0.25, 0.5, 0.1, 1.0);
        let expect = -20.0 * 0.25 + 20.0 - 5.0 * 0.5 + 3.0 * 0.1;
        assert_rel(ctl.command(&m).unwrap(), expect, 1e-15, "command");
        assert_rel(
            update(&mut ctl, &m, 1e-3).unwrap().u_d,
            expect,
            1e-15,
            "update",
        );
    }

    /// x_{k+1} = 0.5 x_k + y_k, u = x: 0, 1, 1.5, 1.75 for y = 1.
    #[test]
    fn a_discrete_law_takes_its_own_step_at_its_own_period() {
        let p = LinearParams {
            inputs: names(&["tip"]),
            a: vec![vec![0.5]],
            b: vec![vec![1.0]],
            c: vec![1.0],
            d: vec![0.0],
            period: Some(0.01),
            ..Default::default()
        };
        let mut ctl = LinearController::new(&p);
        let m = meas(0.0, 0.0, 1.0, 0.0);
        for expect in [0.0, 1.0, 1.5, 1.75] {
            assert_eq!(update(&mut ctl, &m, 0.01).unwrap().u_d, expect);
        }
        expect_invalid(update(&mut ctl, &m, 0.02), "ts");
        p.check_period(Some(0.01), "controller").unwrap();
        expect_invalid(
            p.check_period(Some(0.001), "controller"),
            "controller.period",
        );
        expect_invalid(p.check_period(None, "controller"), "controller.period");
        LinearParams::default()
            .check_period(None, "controller")
            .unwrap();
    }

    #[test]
    fn shapes_and_names_are_checked() {
        let base = LinearParams {
            inputs: names(&["theta", "tip"]),
            a: vec![vec![0.0, 1.0], vec![-1.0, 0.0]],
            b: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            c: vec![1.0, 0.0],
            d: vec![0.0, 0.0],
            ..Default::default()
        };
        base.validate("controller").unwrap();
        let bad = |f: &dyn Fn(&mut LinearParams), name: &str| {
            let mut p = base.clone();
            f(&mut p);
            expect_invalid(p.validate("controller"), name);
        };
        bad(&|p| p.inputs[1] = "nope".into(), "controller.inputs.2");
        bad(&|p| p.inputs[0] = "t".into(), "controller.inputs.1");
        bad(&|p| p.a[1].push(0.0), "controller.a.2");
        bad(&|p| p.b.pop().map(|_| ()).unwrap(), "controller.b");
        bad(&|p| p.b[0].push(1.0), "controller.b.1");
        bad(&|p| p.c.push(1.0), "controller.c");
        bad(&|p| p.d.pop().map(|_| ()).unwrap(), "controller.d");
        bad(&|p| p.x0 = vec![1.0], "controller.x0");
        bad(&|p| p.a[0][0] = f64::NAN, "controller.a.1.1");
        bad(&|p| p.period = Some(0.0), "controller.period");
        LinearParams::default().validate("controller").unwrap();
    }
}
