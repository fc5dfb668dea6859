//! The two-link arm's sampled-data loop: every control period each joint's
//! controller reads its own joint and link (a [`Measurement`] of the single
//! link's kind, so every law of the single link runs at a joint unchanged)
//! and sets its chain's command; the plant steps by the implicit midpoint
//! rule with the torques held.

use nalgebra::DVector;

#[cfg(test)]
use super::Joint;
use super::{Checked, StepInput, TwoLink, TwoLinkConfig};
use crate::actuator::ActuatorChain;
use crate::control::{scaled, Controller, ControllerConfig, HeldSignals, Measurement, Profile};
use crate::disturbance::Disturbance;
use crate::error::{FmError, FmResult};
use crate::initial::InitialState;
use crate::integrate::State;
#[cfg(test)]
use crate::plant::Plant;
use crate::signals::Output;

/// One signal of the arm: (name, unit, doc). Those of [`JOINT_SIGNALS`] are
/// recorded once per joint as `{name}_1`, `{name}_2`.
pub type SignalDef = (&'static str, &'static str, &'static str);

/// What is recorded of each joint, suffixed `_1` or `_2` by the joint.
pub const JOINT_SIGNALS: &[SignalDef] = &[
    (
        "theta",
        "rad",
        "Joint angle (joint 2's relative to link 1's tip section).",
    ),
    ("theta_dot", "rad/s", "Joint rate."),
    (
        "tip",
        "m",
        "Tip deflection of the joint's link, in its own frame.",
    ),
    ("tip_dot", "m/s", "Tip deflection rate of the joint's link."),
    (
        "tip_slope",
        "rad",
        "Tip slope of the joint's link, in its own frame.",
    ),
    (
        "u_d",
        "(command)",
        "The joint's command, before its actuator chain.",
    ),
    (
        "v",
        "(command)",
        "The command as the stages before the dead zone leave it.",
    ),
    ("tau", "N m", "The joint's torque at the recorded instant."),
];

/// What is recorded of the whole arm.
pub const ARM_SIGNALS: &[SignalDef] = &[
    (
        "x_tip",
        "m",
        "Link 2's tip in the base frame, along joint 1's zero angle.",
    ),
    ("y_tip", "m", "Link 2's tip in the base frame, across it."),
    ("energy", "J", "Kinetic plus elastic energy of the arm."),
];

/// Every signal of the arm's table, joints expanded (without the
/// controllers' declared outputs, which each run adds).
pub fn signals() -> Vec<Output> {
    let mut out = Vec::new();
    for i in 1..=2 {
        for (name, unit, doc) in JOINT_SIGNALS {
            out.push(Output::new(
                format!("{name}_{i}"),
                *unit,
                format!("Joint {i}: {doc}"),
            ));
        }
    }
    for (name, unit, doc) in ARM_SIGNALS {
        out.push(Output::new(*name, *unit, *doc));
    }
    out
}

/// Names a recorded output cannot take besides the table's: the fields and
/// methods of the result the Python layer builds from a run (the profiles
/// and nodes of each link, the scenario, the status).
pub const RESERVED: &[&str] = &[
    "t",
    "scenario",
    "signals",
    "values",
    "alpha_1",
    "alpha_2",
    "z_1",
    "z_2",
    "n_steps",
    "success",
    "message",
    "series",
    "units",
    "to_pandas",
];

/// The arm's record table: [`signals`], then each joint's declared outputs
/// named `{name}_{j}` (per joint: its controller's, then its sensors'),
/// then those of the law across the joints under their own names. A name
/// the table or the result ([`RESERVED`]) already has is refused, naming
/// the component that declares it.
pub(crate) fn table(
    joints: Vec<(Vec<Output>, Vec<Output>)>,
    across: Vec<Output>,
) -> FmResult<Vec<Output>> {
    let mut out = signals();
    let mut declare = |path: String, o: &Output, name: String, doc: String| {
        if RESERVED.contains(&name.as_str()) || out.iter().any(|s| s.name == name) {
            return Err(FmError::invalid(
                path,
                format!("(output {})", o.name),
                format!("records `{name}`, a name the arm's result already has; rename it"),
            ));
        }
        out.push(Output::new(name, o.unit.clone(), doc));
        Ok(())
    };
    for (i, (controller, sensors)) in joints.iter().enumerate() {
        let path = TwoLinkConfig::joint_path(i);
        let each = [("controller", controller), ("sensors", sensors)];
        for (by, outputs) in each {
            for o in outputs {
                let (name, doc) = (
                    format!("{}_{}", o.name, i + 1),
                    format!("Joint {}: {}", i + 1, o.doc),
                );
                declare(format!("{path}.{by}"), o, name, doc)?;
            }
        }
    }
    for o in &across {
        declare("arm_controller".into(), o, o.name.clone(), o.doc.clone())?;
    }
    Ok(out)
}

/// The arm's signal table ([`signals`]), for the glue.
pub static SIGNALS: std::sync::LazyLock<Vec<Output>> = std::sync::LazyLock::new(signals);

/// A run's record: the instants, each signal's values (the arm's table,
/// then the controllers' outputs, `{name}_{joint}`), and both links'
/// profiles.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TwoLinkOutput {
    pub t: Vec<f64>,
    pub signals: Vec<Output>,
    pub values: Vec<Vec<f64>>,
    /// Nodal deflections alpha_i(z_0..z_N) at each instant, row by row
    /// (empty without `store_profile`).
    pub profiles: [Vec<f64>; 2],
    /// Each link's nodes z_0..z_N.
    pub nodes: [Vec<f64>; 2],
    pub n_steps: usize,
    pub dt: f64,
    pub ts: f64,
}

struct JointLoop {
    controller: Box<dyn Controller>,
    sensors: Option<Box<dyn crate::sensors::SensorSet>>,
    /// The sensors' readings at the last control instant.
    readings: Vec<f64>,
    /// The link's deflection profile for a law that reads it, and zeros
    /// (the profile does not move with the held torque).
    profile: Vec<f64>,
    flat: Vec<f64>,
    chain: ActuatorChain,
    load: Option<Disturbance>,
    theta_d: f64,
    outputs: Vec<f64>,
    u_d: f64,
    v: f64,
    tau: f64,
}

/// The arm's initial state (Q, P) from each joint's initial state on the
/// grid.
fn initial_state(arm: &TwoLink, initial: &[InitialState]) -> DVector<f64> {
    let n = arm.full_dim();
    let (mut q, mut v) = (DVector::zeros(n), DVector::zeros(n));
    for (i, s) in initial.iter().enumerate() {
        let beam = &arm.links[i];
        q[i] = s.theta;
        v[i] = s.theta_dot;
        let off = arm.offset(i);
        let a = beam.unknowns(&s.alpha, s.alpha_z.as_deref());
        let ad = beam.unknowns(&s.alpha_dot, s.alpha_dot_z.as_deref());
        q.rows_mut(off, beam.ndof).copy_from_slice(&a);
        v.rows_mut(off, beam.ndof).copy_from_slice(&ad);
    }
    arm.canonical(&arm.project(&q), &arm.project(&v))
}

/// Runs the arm. Returns what was recorded and, if the run stopped early
/// (divergence, a failed controller, `cancel`), why.
pub fn run(cfg: &TwoLinkConfig, cancel: &dyn Fn() -> bool) -> (TwoLinkOutput, Option<FmError>) {
    run_with(cfg, [None, None], cancel)
}

/// Joint laws given as built controllers (a law written in Python, from
/// the glue): `laws[i]`, when set, runs at joint i in place of its
/// configured controller, which must then be none, as must the
/// `arm_controller`.
pub type JointLaws = [Option<Box<dyn Controller>>; 2];

/// [`run`] with the joint laws `laws` ([`JointLaws`]).
pub fn run_with(
    cfg: &TwoLinkConfig,
    laws: JointLaws,
    cancel: &dyn Fn() -> bool,
) -> (TwoLinkOutput, Option<FmError>) {
    let mut out = TwoLinkOutput::default();
    let err = cfg
        .checked()
        .and_then(|parts| run_into(cfg, parts, laws, cancel, &mut out))
        .err();
    (out, err)
}

/// [`run`] from the parts its checks built.
pub(crate) fn run_checked(
    cfg: &TwoLinkConfig,
    parts: Checked,
    cancel: &dyn Fn() -> bool,
) -> (TwoLinkOutput, Option<FmError>) {
    let mut out = TwoLinkOutput::default();
    let err = run_into(cfg, parts, [None, None], cancel, &mut out).err();
    (out, err)
}

fn run_into(
    cfg: &TwoLinkConfig,
    parts: Checked,
    mut laws: JointLaws,
    cancel: &dyn Fn() -> bool,
    out: &mut TwoLinkOutput,
) -> FmResult<()> {
    let Checked {
        steps: n_steps,
        period,
        arm,
        chains,
        loads,
        initial,
        controllers,
        sensors,
        across,
    } = parts;
    let mut joints = Vec::new();
    let mut declared = Vec::new();
    let built = chains
        .into_iter()
        .zip(loads)
        .zip(controllers.into_iter().zip(sensors));
    for ((i, j), ((chain, load), (configured, sensors))) in cfg.joints.iter().enumerate().zip(built)
    {
        let path = TwoLinkConfig::joint_path(i);
        let law = match laws[i].take() {
            Some(_) if cfg.arm_controller.is_some() => {
                return Err(FmError::invalid(
                    format!("{path}.controller"),
                    "(a law of its own)",
                    "must be none with an arm_controller, which commands both joints",
                ))
            }
            Some(_) if !matches!(j.controller, ControllerConfig::None(_)) => {
                return Err(FmError::invalid(
                    format!("{path}.controller"),
                    format!("(kind {})", j.controller.kind()),
                    "must be none where a law of its own is given",
                ))
            }
            Some(law) => law,
            None => configured,
        };
        let controller = scaled(law, j.command_gain);
        let read = sensors.as_ref().map(|s| s.outputs()).unwrap_or_default();
        let n_controller = controller.outputs().len();
        declared.push((controller.outputs(), read));
        joints.push(JointLoop {
            outputs: vec![0.0; n_controller],
            readings: vec![0.0; declared[i].1.len()],
            profile: Vec::new(),
            flat: Vec::new(),
            sensors,
            controller,
            chain,
            load,
            theta_d: j.theta_d,
            u_d: 0.0,
            v: 0.0,
            tau: 0.0,
        });
    }
    let mut across = across;
    let across_outputs = across.as_ref().map(|law| law.outputs()).unwrap_or_default();
    let mut across_out = vec![0.0; across_outputs.len()];
    out.signals = table(declared, across_outputs)?;
    out.values = vec![Vec::new(); out.signals.len()];
    out.nodes = [arm.links[0].nodes(), arm.links[1].nodes()];
    out.n_steps = n_steps;
    out.dt = cfg.dt;
    out.ts = cfg.ts;

    let dim = arm.dim();
    let mut y = initial_state(&arm, &initial);
    let nf = cfg.n_nodes + 1;
    let mut f = [vec![0.0; nf], vec![0.0; nf]];
    let (dt, ts) = (cfg.dt, cfg.ts);
    let mut next_record = 0usize;
    let mut step = 0usize;
    loop {
        let t = step as f64 * dt;
        let v = arm.velocities(&y).map_err(|e| diverged(e, t, step))?;
        let on_stride = step == next_record;
        if on_stride {
            next_record = next_record.saturating_add(cfg.stride);
        }
        let (control, recorded) = (step % period == 0, on_stride || step == n_steps);
        // The configuration and rates on the links' grids, where read.
        let (qf, vf) = if control || recorded {
            (arm.expand(&y.rows(0, dim).into_owned()), arm.expand(&v))
        } else {
            (DVector::zeros(0), DVector::zeros(0))
        };
        if control {
            let mut m = [Measurement::ZERO; 2];
            for (i, jl) in joints.iter_mut().enumerate() {
                let exact = measure(&arm, &qf, &vf, i, t, jl.theta_d, jl.tau);
                m[i] = match jl.sensors.as_deref_mut() {
                    Some(s) => s.read(&exact, &mut jl.readings),
                    None => exact,
                };
            }
            let both = match across.as_deref_mut() {
                Some(law) => Some(law.update(&m, ts, &mut across_out)?),
                None => None,
            };
            for (i, jl) in joints.iter_mut().enumerate() {
                let u = match both {
                    Some(u) => u[i] * cfg.joints[i].command_gain,
                    None if jl.controller.reads_profile() => {
                        let beam = &arm.links[i];
                        let q = qf.rows(arm.offset(i), beam.ndof);
                        jl.profile.clear();
                        beam.push_profile(q.as_slice(), &mut jl.profile);
                        jl.flat.resize(jl.profile.len(), 0.0);
                        let p = Profile {
                            base: &jl.profile,
                            unit: &jl.flat,
                            tau: 0.0,
                        };
                        jl.controller.update_with(&m[i], p, ts, &mut jl.outputs)?
                    }
                    None => jl.controller.update(&m[i], ts, &mut jl.outputs)?,
                };
                let a = jl.chain.apply(u);
                jl.u_d = a.u_d;
                jl.v = a.v;
            }
        }
        // Each joint's torque over the step: a rate-dependent drive's
        // effort and damping where it is affine in the joint's rate (taken
        // implicitly), else its torque at the step's starting rate.
        let mut input = StepInput::default();
        for (i, jl) in joints.iter_mut().enumerate() {
            let w = v[i];
            let span = 0.1 * (1.0 + w.abs());
            if let Some(e) = jl
                .chain
                .rate_dependent()
                .then(|| jl.chain.affine(jl.v, w - span, w + span))
                .flatten()
            {
                input.tau[i] = e;
                input.joint_damping[i] = jl.chain.affine_damping();
            } else {
                jl.chain.set_rate(crate::actuator::StepRate::at(w));
                input.tau[i] = jl.chain.torque(jl.v);
            }
            jl.tau = input.tau[i] - input.joint_damping[i] * w;
        }
        if recorded {
            let energy = arm.energy(&y.rows(0, dim).into_owned(), &v);
            record(&arm, cfg, (t, &qf, &vf, energy), &joints, &across_out, out)?;
        }
        if step == n_steps {
            return Ok(());
        }
        if step % 256 == 0 && cancel() {
            return Err(FmError::Cancelled { t });
        }
        let tm = t + 0.5 * dt;
        for (i, jl) in joints.iter().enumerate() {
            if let Some(d) = &jl.load {
                d.eval(tm, &mut f[i]);
            }
        }
        input.loads = [
            joints[0].load.as_ref().map(|_| f[0].as_slice()),
            joints[1].load.as_ref().map(|_| f[1].as_slice()),
        ];
        let next = arm.step(&y, dt, &input).map_err(|e| diverged(e, t, step))?;
        if !next.iter().all(|x| x.is_finite()) || next.rows(0, 2).amax() > 1e6 {
            return Err(FmError::Diverged {
                t,
                step,
                what: "the arm's state left the finite range".into(),
            });
        }
        debug_assert_eq!(next.len(), 2 * dim);
        y = next;
        step += 1;
    }
}

/// A failure of the state's own solve within a run (a mass matrix no
/// longer positive definite, a step that does not converge): divergence.
fn diverged(e: FmError, t: f64, step: usize) -> FmError {
    match e {
        FmError::InvalidParameter { reason, .. } => FmError::Diverged {
            t,
            step,
            what: reason,
        },
        e => e,
    }
}

/// Joint `i`'s measurement: its angle and rate, its link's deflections.
fn measure(
    arm: &TwoLink,
    y: &DVector<f64>,
    v: &DVector<f64>,
    i: usize,
    t: f64,
    theta_d: f64,
    tau: f64,
) -> Measurement {
    let beam = &arm.links[i];
    let off = arm.offset(i);
    let s = State {
        alpha: y.rows(off, beam.ndof).iter().copied().collect(),
        theta: y[i],
        alpha_dot: v.rows(off, beam.ndof).iter().copied().collect(),
        theta_dot: v[i],
    };
    Measurement::of_state(beam, &s, t, theta_d, HeldSignals { tau })
}

/// Records the instant `t` of the configuration and rates (y, v) on the
/// links' grids, of energy `energy`: the arm's table, then the joints'
/// outputs and readings, then the outputs of the law across them.
fn record(
    arm: &TwoLink,
    cfg: &TwoLinkConfig,
    (t, y, v, energy): (f64, &DVector<f64>, &DVector<f64>, f64),
    joints: &[JointLoop],
    across: &[f64],
    out: &mut TwoLinkOutput,
) -> FmResult<()> {
    out.t.push(t);
    let mut col = 0;
    let mut push = |x: f64, col: &mut usize| {
        out.values[*col].push(x);
        *col += 1;
    };
    let mut tips = [(0.0, 0.0); 2];
    for (i, jl) in joints.iter().enumerate() {
        let beam = &arm.links[i];
        let off = arm.offset(i);
        let q = y.rows(off, beam.ndof);
        let (a, s) = (q[beam.ndof - 2], q[beam.ndof - 1]);
        tips[i] = (a, s);
        for x in [
            y[i],
            v[i],
            a,
            v[off + beam.ndof - 2],
            s,
            jl.u_d,
            jl.v,
            jl.tau,
        ] {
            push(x, &mut col);
        }
    }
    // Link 2's tip: p + e^{i phi} (L_2 + i a_2), p = e^{i theta_1} (L_1 + i a_1).
    let (l1, l2) = (cfg.joints[0].link.length, cfg.joints[1].link.length);
    let (c1, s1) = (y[0].cos(), y[0].sin());
    let phi = y[0] + tips[0].1 + y[1];
    let (cp, sp) = (phi.cos(), phi.sin());
    let (a1, a2) = (tips[0].0, tips[1].0);
    push(c1 * l1 - s1 * a1 + cp * l2 - sp * a2, &mut col);
    push(s1 * l1 + c1 * a1 + sp * l2 + cp * a2, &mut col);
    push(energy, &mut col);
    for jl in joints {
        for x in jl.outputs.iter().chain(&jl.readings) {
            push(*x, &mut col);
        }
    }
    for x in across {
        push(*x, &mut col);
    }
    if cfg.store_profile {
        for i in 0..2 {
            let beam = &arm.links[i];
            let off = arm.offset(i);
            let q: Vec<f64> = y.rows(off, beam.ndof).iter().copied().collect();
            beam.push_profile(&q, &mut out.profiles[i]);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use crate::control::{ControllerConfig, PidParams};
    use crate::integrate::Scheme;
    use crate::presets::two_link_plant;
    use crate::sim::SimConfig;

    fn column<'a>(out: &'a TwoLinkOutput, name: &str) -> &'a [f64] {
        let i = out.signals.iter().position(|s| s.name == name).unwrap();
        &out.values[i]
    }

    /// With link 2 all but gone (1 mm, 1e-6 kg/m, a 1e-9 kg m^2 hub, no
    /// elbow or payload) the arm is the single link: joint 1 under a
    /// sampled PD follows today's single-link run (its implicit scheme, the
    /// same rule as the midpoint's on a linear plant) to 1e-6 of the motion
    /// (measured: 7.5e-10 for theta_1, 5.4e-7 for tip_1, the stub's own
    /// mass and hub at link 1's tip).
    #[test]
    fn a_vanishing_second_link_leaves_the_single_link() {
        let link = two_link_plant();
        let pd = ControllerConfig::Pid(PidParams {
            kp: 1.0,
            ki: 0.0,
            kd: 0.5,
        });
        let (dt, ts, t_end, n) = (1e-3, 1e-3, 2.0, 8);
        let single = SimConfig {
            plant: link,
            n_nodes: n,
            dt,
            ts: Some(ts),
            t_end,
            stride: 1,
            scheme: Scheme::Implicit,
            initial: crate::initial::InitialConfig::rest(),
            disturbance: crate::disturbance::DisturbanceConfig::None(Default::default()),
            controller: pd.clone(),
            theta_d: 0.5,
            ..Default::default()
        };
        let one = crate::sim::simulate(&single, &|| false).unwrap();
        let stub = Plant {
            length: 1e-3,
            rho: 1e-6,
            ei: 1e-3,
            hub_inertia: 1e-9,
            ..link
        };
        let mut arm = TwoLinkConfig {
            n_nodes: n,
            dt,
            ts,
            t_end,
            stride: 1,
            ..Default::default()
        };
        arm.joints[0] = Joint {
            link,
            controller: pd,
            theta_d: 0.5,
            ..Default::default()
        };
        arm.joints[1] = Joint {
            link: stub,
            ..Default::default()
        };
        let (two, err) = run(&arm, &|| false);
        assert!(err.is_none(), "{err:?}");
        let (theta, tip) = (column(&two, "theta_1"), column(&two, "tip_1"));
        assert_eq!(theta.len(), one.theta.len());
        let gap = |a: &[f64], b: &[f64]| {
            let scale = b.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            a.iter()
                .zip(b)
                .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
                / scale
        };
        let (g_theta, g_tip) = (gap(theta, &one.theta), gap(tip, &one.tip));
        assert!(
            g_theta < 1e-6 && g_tip < 1e-6,
            "theta {g_theta:e}, tip {g_tip:e}"
        );
    }
}
