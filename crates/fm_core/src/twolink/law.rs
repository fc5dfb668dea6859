//! Laws across both joints of the arm, at its `arm_controller`: each reads
//! both joints' measurements (the exact state, or what each joint's sensors
//! give), named by the single link's measured signals with the joint's
//! suffix (`theta_1`, `tip_dot_2`, `tau_last_1`, ...), with `t` and each
//! joint's `theta_d_1`, `theta_d_2`, and commands both joints. Each command
//! then passes its joint's `command_gain` and chain.

use std::collections::BTreeMap;

use crate::control::output_named;
use crate::control::{
    check_period, check_state_space, ExprError, Measurement, Program, Source, StateSpace,
    StateSpec, States, MEASURED, N_MEASURED,
};
use crate::error::{FmError, FmResult};
use crate::schema::{join, Rule};
use crate::signals::Output;
use crate::{kinds, params};

/// The arm's signals a law across both joints reads: the single link's
/// measured signals (`MEASURED`) of joint 1, then of joint 2, each with its
/// joint's suffix (a test keeps the two lists the same).
pub const ARM_READS: [&str; 16] = [
    "theta_1",
    "theta_dot_1",
    "tip_1",
    "tip_dot_1",
    "tip_slope_1",
    "root_curvature_1",
    "root_shear_1",
    "tau_last_1",
    "theta_2",
    "theta_dot_2",
    "tip_2",
    "tip_dot_2",
    "tip_slope_2",
    "root_curvature_2",
    "root_shear_2",
    "tau_last_2",
];

/// The input table of a law across the joints: `t`, then per joint its
/// `theta_d_{j}` and its measured signals `{name}_{j}`; the values are
/// [`inputs`]'s.
static INPUTS: std::sync::LazyLock<Vec<String>> = std::sync::LazyLock::new(|| {
    let mut names = vec!["t".to_string()];
    for j in 1..=2 {
        names.push(format!("theta_d_{j}"));
        names.extend(MEASURED.iter().map(|s| format!("{}_{j}", s.name)));
    }
    names
});

/// Values per joint in the input table: `theta_d` and the measured signals.
const PER_JOINT: usize = N_MEASURED - 1;

/// The input values of both joints' measurements, in the order of
/// [`INPUTS`] (`t` is joint 1's instant; both are measured at once).
fn inputs(m: &[Measurement; 2]) -> [f64; 1 + 2 * PER_JOINT] {
    let mut v = [0.0; 1 + 2 * PER_JOINT];
    v[0] = m[0].t;
    for (j, mj) in m.iter().enumerate() {
        v[1 + j * PER_JOINT..1 + (j + 1) * PER_JOINT].copy_from_slice(&mj.values()[1..]);
    }
    v
}

/// The joint (0 or 1) and the measured signal of an input read by a law
/// across the joints, None for `t` and the `theta_d_{j}`.
fn measured_of(input: usize) -> Option<(usize, &'static str)> {
    let k = input.checked_sub(1)?;
    let (j, within) = (k / PER_JOINT, k % PER_JOINT);
    within.checked_sub(1).map(|i| (j, MEASURED[i].name))
}

/// What every law across the joints knows of itself.
pub trait ArmControllerKind {
    /// The law in its initial state (the params are validated).
    fn build(&self) -> Box<dyn ArmController>;

    /// The measured signals it reads: (joint 0 or 1, the signal's name in
    /// `MEASURED`, the field of the law that reads it first).
    fn reads(&self) -> Vec<(usize, &'static str, String)>;

    /// The checks that need the loop's control period `ts`.
    fn check_ts(&self, _ts: f64) -> FmResult<()> {
        Ok(())
    }
}

/// A law across the joints as the arm's loop runs it.
pub trait ArmController: Send {
    /// Both joints' commands at both joints' measurements `m`; the law's
    /// outputs at the instant go to `out` (one per [`ArmController::outputs`]),
    /// then its states advance over `ts`.
    fn update(&mut self, m: &[Measurement; 2], ts: f64, out: &mut [f64]) -> FmResult<[f64; 2]>;

    /// What the law records at each instant (its states).
    fn outputs(&self) -> Vec<Output>;
}

kinds! {
    /// A law across both joints, at `arm_controller` (the joints' own
    /// controllers then none), e.g. `{kind = "feedback", inputs = [...],
    /// gain = [[...], [...]]}`. It reads both joints' signals `{name}_{j}`.
    pub enum ArmControllerConfig => dyn ArmControllerKind {
        Feedback(ArmFeedback) = "feedback",
        Linear(ArmLinear) = "linear",
        Expression(ArmExpression) = "expression",
    }
}

impl ArmControllerConfig {
    /// The law in its initial state.
    pub fn build(&self) -> Box<dyn ArmController> {
        self.as_dyn().build()
    }
}

params! {
    /// A static feedback across both joints (an LQR for the pair):
    /// u_i = sum_j gain[i][j] e_j for joint i = 1, 2, on the arm's signals
    /// `inputs` (of ARM_READS), each joint's angle read as its error
    /// theta_i - theta_d_i.
    pub struct ArmFeedback {
        /// The signals e the law reads, in order: theta_1, theta_dot_1,
        /// tip_1, tip_dot_1, tip_slope_1, ... and the same of joint 2.
        pub inputs: Vec<String> = Vec::new(), Rule::OneOf { names: &ARM_READS };
        /// Two rows (joint 1, joint 2) of one gain per input [N m per unit].
        pub gain: Vec<Vec<f64>> = Vec::new(), Rule::Finite;
    }
    check(p, path) {
        for (k, name) in p.inputs.iter().enumerate() {
            if !ARM_READS.contains(&name.as_str()) {
                return Err(FmError::invalid(
                    join(path, &format!("inputs.{}", k + 1)),
                    format!("{name:?}"),
                    format!("must be one of {}", ARM_READS.join(", ")),
                ));
            }
        }
        if p.gain.len() != 2 {
            return Err(FmError::invalid(
                join(path, "gain"),
                format!("{} rows", p.gain.len()),
                "must have two rows, one per joint",
            ));
        }
        for (i, row) in p.gain.iter().enumerate() {
            if row.len() != p.inputs.len() {
                return Err(FmError::invalid(
                    join(path, &format!("gain.{}", i + 1)),
                    format!("{} values", row.len()),
                    format!("must have one value per input ({})", p.inputs.len()),
                ));
            }
        }
        Ok(())
    }
}

impl ArmFeedback {
    /// Each input's place in the input table; an angle's with its joint's
    /// theta_d (read as the error).
    fn places(&self) -> Vec<(usize, Option<usize>)> {
        self.inputs
            .iter()
            .map(|name| {
                let k = measured_input(name).unwrap_or(0);
                let angle = measured_of(k).filter(|(_, s)| *s == "theta");
                (k, angle.map(|(j, _)| 1 + j * PER_JOINT))
            })
            .collect()
    }
}

impl ArmControllerKind for ArmFeedback {
    fn build(&self) -> Box<dyn ArmController> {
        Box::new(Feedback {
            places: self.places(),
            gain: self.gain.clone(),
        })
    }

    fn reads(&self) -> Vec<(usize, &'static str, String)> {
        self.places()
            .iter()
            .enumerate()
            .filter_map(|(i, (k, _))| {
                measured_of(*k).map(|(j, s)| (j, s, format!("inputs.{}", i + 1)))
            })
            .collect()
    }
}

/// [`ArmFeedback`] built: each input's place (and its angle's theta_d).
struct Feedback {
    places: Vec<(usize, Option<usize>)>,
    gain: Vec<Vec<f64>>,
}

impl ArmController for Feedback {
    fn update(&mut self, m: &[Measurement; 2], _ts: f64, _out: &mut [f64]) -> FmResult<[f64; 2]> {
        let v = inputs(m);
        let e: Vec<f64> = self
            .places
            .iter()
            .map(|&(k, d)| v[k] - d.map_or(0.0, |d| v[d]))
            .collect();
        Ok(std::array::from_fn(|i| {
            self.gain[i].iter().zip(&e).map(|(g, x)| g * x).sum()
        }))
    }

    fn outputs(&self) -> Vec<Output> {
        Vec::new()
    }
}

params! {
    /// A linear state-space law across both joints: u = C x + D y,
    /// x' = A x + B y (or x_{k+1} = A x_k + B y_k with `period`), y the
    /// arm's signals named by `inputs` (ARM_READS, theta_d_1, theta_d_2),
    /// u = (u_1, u_2); its state advances exactly under zero-order hold, as
    /// the single link's linear law's does, and is recorded as x_1..x_n. A
    /// static gain u = D y when a, b, c are empty (no error read: give the
    /// angle and its theta_d both, or use a feedback).
    pub struct ArmLinear {
        /// The signals y the law reads, in order: theta_1, ..., tau_last_2
        /// (ARM_READS) or theta_d_1, theta_d_2.
        pub inputs: Vec<String> = Vec::new(), Rule::Any;
        /// State matrix A, n rows of n (empty for a static gain).
        pub a: Vec<Vec<f64>> = Vec::new(), Rule::Finite;
        /// Input matrix B, n rows of one value per input.
        pub b: Vec<Vec<f64>> = Vec::new(), Rule::Finite;
        /// Output matrix C, two rows (joint 1, joint 2) of n values.
        pub c: Vec<Vec<f64>> = vec![Vec::new(), Vec::new()], Rule::Finite;
        /// Feedthrough D, two rows of one value per input [N m per unit].
        pub d: Vec<Vec<f64>> = vec![Vec::new(), Vec::new()], Rule::Finite;
        /// Initial state x(0), n values; empty: zero.
        pub x0: Vec<f64> = Vec::new(), Rule::Finite;
        /// Sample period [s] of a discrete law (it must equal the arm's ts);
        /// absent: a continuous law.
        pub period: Option<f64> = None, Rule::Positive;
    }
    check(p, path) {
        for (i, name) in p.inputs.iter().enumerate() {
            if measured_input(name).is_none() {
                let known: Vec<&str> = INPUTS.iter().skip(1).map(String::as_str).collect();
                return Err(FmError::invalid(
                    join(path, &format!("inputs.{}", i + 1)),
                    format!("{name:?}"),
                    format!("is not a signal of the arm; must be one of {}", known.join(", ")),
                ));
            }
        }
        for (field, rows) in [("c", &p.c), ("d", &p.d)] {
            if rows.len() != 2 {
                return Err(FmError::invalid(
                    join(path, field),
                    format!("{} rows", rows.len()),
                    "must have two rows, one per joint",
                ));
            }
        }
        let outputs = [
            (("c.1", p.c[0].as_slice()), ("d.1", p.d[0].as_slice())),
            (("c.2", p.c[1].as_slice()), ("d.2", p.d[1].as_slice())),
        ];
        check_state_space(path, &p.inputs, &p.a, &p.b, &outputs, &p.x0)
    }
}

/// The place in the input table of a signal a law across the joints may
/// read by name (every input but `t`).
fn measured_input(name: &str) -> Option<usize> {
    INPUTS.iter().skip(1).position(|n| n == name).map(|k| k + 1)
}

impl ArmControllerKind for ArmLinear {
    fn build(&self) -> Box<dyn ArmController> {
        Box::new(LinearLaw {
            places: self
                .inputs
                .iter()
                .map(|n| measured_input(n).unwrap_or(0))
                .collect(),
            state: StateSpace::new(
                &self.a,
                &self.b,
                self.inputs.len(),
                &self.x0,
                self.period,
                "arm_controller.period",
            ),
            c: self.c.clone(),
            d: self.d.clone(),
            y: vec![0.0; self.inputs.len()],
        })
    }

    fn reads(&self) -> Vec<(usize, &'static str, String)> {
        self.inputs
            .iter()
            .enumerate()
            .filter_map(|(i, n)| {
                let (j, s) = measured_of(measured_input(n)?)?;
                Some((j, s, format!("inputs.{}", i + 1)))
            })
            .collect()
    }

    fn check_ts(&self, ts: f64) -> FmResult<()> {
        check_period(self.period, Some(ts), "arm_controller")
    }
}

/// [`ArmLinear`] built: each input's place, the state and the output rows.
struct LinearLaw {
    places: Vec<usize>,
    state: StateSpace,
    c: Vec<Vec<f64>>,
    d: Vec<Vec<f64>>,
    /// The inputs of the instant (scratch).
    y: Vec<f64>,
}

impl ArmController for LinearLaw {
    fn update(&mut self, m: &[Measurement; 2], ts: f64, out: &mut [f64]) -> FmResult<[f64; 2]> {
        let v = inputs(m);
        for (y, &k) in self.y.iter_mut().zip(&self.places) {
            *y = v[k];
        }
        let u = std::array::from_fn(|i| {
            self.state
                .output(&self.c[i], &self.d[i], self.y.iter().copied())
        });
        out.copy_from_slice(self.state.x());
        self.state.advance(&self.y, ts)?;
        Ok(u)
    }

    fn outputs(&self) -> Vec<Output> {
        (1..=self.state.x().len())
            .map(|k| {
                Output::new(
                    format!("x_{k}"),
                    "",
                    format!("State {k} of the linear law across the joints."),
                )
            })
            .collect()
    }
}

params! {
    /// A law across both joints written as expressions (as a single link's
    /// expression controller): u_1 = command_1 and u_2 = command_2 over both
    /// joints' signals `{name}_{j}` (ARM_READS), `t`, `theta_d_1`,
    /// `theta_d_2`, its params, defs and states (dx/dt = rate, each recorded
    /// under its name).
    pub struct ArmExpression {
        /// Joint 1's command, an expression.
        pub command_1: String = "0".to_string(), Rule::Any;
        /// Joint 2's command, an expression.
        pub command_2: String = "0".to_string(), Rule::Any;
        /// Named constants the expressions read.
        pub params: BTreeMap<String, f64> = BTreeMap::new(), Rule::Finite;
        /// Named sub-expressions.
        pub defs: BTreeMap<String, String> = BTreeMap::new(), Rule::Any;
        /// The law's states: name -> {rate, initial}, shared by both
        /// commands, each recorded under its name.
        pub states: BTreeMap<String, StateSpec> = BTreeMap::new(), Rule::Any;
    }
    check(p, path) {
        p.compile().map(|_| ()).map_err(|e| e.at(&p.source(), path))
    }
}

impl ArmExpression {
    fn source(&self) -> Source<'_> {
        Source {
            commands: vec![
                ("command_1", &self.command_1),
                ("command_2", &self.command_2),
            ],
            records_u_a: false,
            params: &self.params,
            defs: &self.defs,
            states: &self.states,
        }
    }

    fn compile(&self) -> Result<Program, ExprError> {
        Program::compile_on(&self.source(), &INPUTS, format!("{self:?}"))
    }
}

impl ArmControllerKind for ArmExpression {
    fn build(&self) -> Box<dyn ArmController> {
        // Unreachable after validation, which compiles the law; a command
        // that is NaN stops the run as diverged.
        let law = self.compile().unwrap_or_else(|_| Program::nan(2));
        let states = States::new(law.initial_states().to_vec());
        Box::new(ExpressionLaw { law, states })
    }

    fn reads(&self) -> Vec<(usize, &'static str, String)> {
        let Ok(law) = self.compile() else {
            return Vec::new();
        };
        let src = self.source();
        law.reads_inputs()
            .iter()
            .enumerate()
            .filter(|(_, r)| **r)
            .filter_map(|(k, _)| measured_of(k))
            .map(|(j, s)| (j, s, src.first_reading(&format!("{s}_{}", j + 1))))
            .collect()
    }
}

/// [`ArmExpression`] built: the compiled law and its states.
struct ExpressionLaw {
    law: Program,
    states: States,
}

impl ArmController for ExpressionLaw {
    fn update(&mut self, m: &[Measurement; 2], ts: f64, out: &mut [f64]) -> FmResult<[f64; 2]> {
        let v = inputs(m);
        let mut u = [f64::NAN; 2];
        self.law.commands_at(&v, self.states.x(), &mut u);
        out.copy_from_slice(self.states.x());
        let law = &self.law;
        self.states.advance(ts, |x, rates, slopes| {
            law.rates_at(&v, x, rates, slopes);
            Ok(())
        })?;
        Ok(u)
    }

    fn outputs(&self) -> Vec<Output> {
        self.law
            .names_of_states()
            .iter()
            .map(|n| output_named(n))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[test]
    fn the_arm_reads_each_joints_measured_signals_with_its_suffix() {
        let from_measured: Vec<String> = (1..=2)
            .flat_map(|j| MEASURED.iter().map(move |s| format!("{}_{j}", s.name)))
            .collect();
        assert_eq!(ARM_READS.to_vec(), from_measured);
        // The input table: t, then per joint theta_d_j and the signals.
        assert_eq!(INPUTS.len(), 1 + 2 * PER_JOINT);
        assert_eq!(INPUTS[1 + PER_JOINT], "theta_d_2");
        for (k, name) in INPUTS.iter().enumerate() {
            match measured_of(k) {
                Some((j, s)) => assert_eq!(*name, format!("{s}_{}", j + 1)),
                None => assert!(name == "t" || name.starts_with("theta_d_"), "{name}"),
            }
        }
    }

    #[test]
    fn an_expression_restating_the_feedback_commands_the_same() {
        // Every signal of both joints, each with its own gain, at varied
        // measurements: the places of the input table agree (an angle read
        // as its error), and so do the sums, bitwise.
        let gain: Vec<Vec<f64>> = (0..2)
            .map(|i| {
                (0..16)
                    .map(|k| (k as f64 + 1.0) * if i == 0 { 0.5 } else { -0.25 })
                    .collect()
            })
            .collect();
        let fb = ArmFeedback {
            inputs: ARM_READS.iter().map(|s| s.to_string()).collect(),
            gain: gain.clone(),
        };
        let term = |name: &str| match name.strip_prefix("theta_") {
            Some(j) if !name.contains("dot") => format!("(theta_{j} - theta_d_{j})"),
            _ => name.to_string(),
        };
        let rows: Vec<String> = gain
            .iter()
            .map(|row| {
                row.iter()
                    .zip(ARM_READS)
                    .map(|(g, n)| format!("({g:?})*{}", term(n)))
                    .collect::<Vec<_>>()
                    .join(" + ")
            })
            .collect();
        let ex = ArmExpression {
            command_1: rows[0].clone(),
            command_2: rows[1].clone(),
            ..Default::default()
        };
        let (mut a, mut b) = (fb.build(), ex.build());
        for k in 0..50 {
            let s = k as f64 * 0.37;
            let m = |j: f64| {
                let mut v = [0.0; N_MEASURED];
                for (i, x) in v.iter_mut().enumerate() {
                    *x = (s * (i as f64 + 1.0) + j).sin();
                }
                v[0] = s;
                Measurement::from_values(&v)
            };
            let both = [m(0.0), m(1.0)];
            assert_eq!(
                a.update(&both, 1e-3, &mut []).unwrap(),
                b.update(&both, 1e-3, &mut []).unwrap()
            );
        }
        assert_eq!(fb.reads().len(), 16);
        assert_eq!(ex.reads().len(), 16);
        assert_eq!(ex.reads()[9], (1, "theta_dot", "command_1".to_string()));
    }

    /// A first-order lag per joint, x_i' = (y_i - x_i) / T on each joint's
    /// angle held at 1 and 2: u_i = x_i(t) = y_i (1 - e^{-t/T}) at every
    /// instant, whatever the periods (the exact zero-order-hold step), and
    /// the states are recorded before they advance. A discrete law's
    /// period must be the arm's ts.
    #[test]
    fn a_linear_law_across_the_joints_steps_exactly() {
        let tc = 0.3;
        let p = ArmLinear {
            inputs: vec!["theta_1".into(), "theta_2".into()],
            a: vec![vec![-1.0 / tc, 0.0], vec![0.0, -1.0 / tc]],
            b: vec![vec![1.0 / tc, 0.0], vec![0.0, 1.0 / tc]],
            c: vec![vec![1.0, 0.0], vec![0.0, 1.0]],
            d: vec![vec![0.0, 0.0], vec![0.0, 0.0]],
            ..Default::default()
        };
        crate::schema::Params::validate(&p, "arm_controller").unwrap();
        let mut law = p.build();
        let mut m = [Measurement::ZERO; 2];
        (m[0].theta, m[1].theta) = (1.0, 2.0);
        let (mut t, mut out) = (0.0, [0.0; 2]);
        for ts in [0.01, 0.2, 0.05, 1.0] {
            let u = law.update(&m, ts, &mut out).unwrap();
            let want = 1.0 - (-t / tc).exp();
            assert!(
                (u[0] - want).abs() < 1e-14 && (u[1] - 2.0 * want).abs() < 1e-14,
                "{u:?}"
            );
            assert_eq!(out, u);
            t += ts;
        }
        assert_eq!(law.outputs().len(), 2);
        let discrete = ArmLinear {
            period: Some(2e-3),
            ..p.clone()
        };
        assert!(discrete.check_ts(2e-3).is_ok());
        match discrete.check_ts(1e-3) {
            Err(FmError::InvalidParameter { name, .. }) => {
                assert_eq!(name, "arm_controller.period")
            }
            other => panic!("{other:?}"),
        }
        let mut bad = p;
        bad.d.pop();
        match crate::schema::Params::validate(&bad, "arm_controller") {
            Err(FmError::InvalidParameter { name, .. }) => assert_eq!(name, "arm_controller.d"),
            other => panic!("{other:?}"),
        }
    }
}
