//! The semi-discrete plant as a linear time-invariant system, for designs
//! on a linear model (pole placement, LQR, loop shaping) and for checking
//! them against the simulator.
//!
//! The operators are the run's own ([`Beam`]: the same discretisation and
//! grid), written in first-order form with the state
//! x = (q, theta, q', theta'):
//!
//! ```text
//! x' = A x + B u,  y = C x,
//! A = [[0, I], [-M^-1 K, -M^-1 C]],  B = [0; M^-1 F],
//! ```
//!
//! with the inputs u = (tau, d): the hub torque, and a disturbance
//! F(z, t) = d(t) f(z) of a given nodal profile f, whose column of F is the
//! work-consistent load of f ([`Beam::load`]). A scenario whose drive stage
//! is not the direct one ([`of_config`]: a gain, the rig's motor) adds the
//! input `command`, the drive's input (volts on the rig): its torque
//! linearised at rest, tau = a x + b theta_t, puts a in the command's column
//! and -b into the hub's damping (the motor's back-EMF), so that `tau` is
//! then a torque at the hub besides the drive's. The outputs are named:
//!
//! - every signal a controller measures off the state ([`MEASURED`] but
//!   the held ones, which the loop gives): each is linear in the state, so
//!   its row is read off the measurement of the unit states;
//! - every state by its name ([`state_names`]);
//! - `NAME_dot` for any output NAME that reads positions only: its rate,
//!   the same row moved onto the velocities (`tip_dot`).
//!
//! Every output row is free of the inputs (D = 0).

use nalgebra::DMatrix;

use crate::actuator::DriveStage;
use crate::beam::{Beam, Discretization};
use crate::control::{HeldSignals, Measurement, MEASURED};
use crate::error::{FmError, FmResult};
use crate::integrate::State;
use crate::sim::SimConfig;

/// A dense matrix of the export.
pub type Matrix = DMatrix<f64>;

/// Most beam unknowns the dense export takes (512 Hermite elements).
pub const MAX_UNKNOWNS: usize = 1024;

/// The input channels, in the order of the columns of B (`command` only
/// with a drive stage that is not the direct one).
pub const INPUTS: &[&str] = &["tau", "disturbance", "command"];

/// A drive stage linearised at rest: tau = gain x + rate theta_t.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinearDrive {
    /// d tau / d x [N m per unit of the drive's input].
    pub gain: f64,
    /// d tau / d theta_t [N m s/rad] (minus the back-EMF's damping).
    pub rate: f64,
}

impl LinearDrive {
    /// The stage's slopes at rest ([`DriveStage::linearised`]; a motor's
    /// Coulomb friction, which has no slope at rest, is left out).
    pub fn at_rest(drive: &dyn DriveStage) -> Self {
        let (gain, rate) = drive.linearised();
        LinearDrive { gain, rate }
    }
}

/// The plant of a scenario: its grid, its disturbance profile `profile`
/// (None: uniform, 1 N/m per unit input) and, unless its drive stage is the
/// direct one, the drive's `command` input (see the module docs).
pub fn of_config(cfg: &SimConfig, profile: Option<&[f64]>, outputs: &[String]) -> FmResult<Lti> {
    cfg.drive.validate("drive")?;
    let beam = Beam::new(&cfg.plant, cfg.n_nodes, cfg.discretization)?;
    let uniform = vec![1.0; beam.n + 1];
    let drive = match cfg.drive {
        crate::actuator::DriveConfig::Direct(_) => None,
        d => Some(LinearDrive::at_rest(d.as_dyn())),
    };
    lti(&beam, profile.unwrap_or(&uniform), outputs, drive)
}

/// The plant as an LTI system (see the module docs). Matrices are dense.
#[derive(Debug, Clone)]
pub struct Lti {
    pub a: DMatrix<f64>,
    pub b: DMatrix<f64>,
    pub c: DMatrix<f64>,
    pub d: DMatrix<f64>,
    /// The second-order form M x'' + C x' + K x = F u on (q, theta).
    pub mass: DMatrix<f64>,
    pub damping: DMatrix<f64>,
    pub stiffness: DMatrix<f64>,
    /// F: the generalised forces of a unit of each input.
    pub forces: DMatrix<f64>,
    pub states: Vec<String>,
    pub inputs: Vec<String>,
    pub outputs: Vec<String>,
}

/// The names of the states, in the order of x: the beam unknowns
/// (`alpha_i`, and `alpha_z_i` the slopes of Hermite elements, nodes
/// i = 1..N), `theta`, then their rates (`alpha_dot_i`, `alpha_z_dot_i`,
/// `theta_dot`).
pub fn state_names(beam: &Beam) -> Vec<String> {
    let positions: Vec<String> = (1..=beam.n)
        .flat_map(|i| match beam.kind {
            Discretization::FiniteDifference => vec![format!("alpha_{i}")],
            Discretization::Hermite => vec![format!("alpha_{i}"), format!("alpha_z_{i}")],
        })
        .chain(std::iter::once("theta".to_string()))
        .collect();
    let rates = positions.iter().map(|p| match p.strip_prefix("alpha_z_") {
        Some(i) => format!("alpha_z_dot_{i}"),
        None => match p.strip_prefix("alpha_") {
            Some(i) => format!("alpha_dot_{i}"),
            None => format!("{p}_dot"),
        },
    });
    let mut all = positions.clone();
    all.extend(rates);
    all
}

/// The state x = (q, theta, q', theta') as a [`State`].
fn state_of(beam: &Beam, x: &[f64]) -> State {
    let n = beam.ndof;
    State {
        alpha: x[..n].to_vec(),
        theta: x[n],
        alpha_dot: x[n + 1..2 * n + 1].to_vec(),
        theta_dot: x[2 * n + 1],
    }
}

/// The rows of every measured signal over x, one per entry of [`MEASURED`]:
/// the measurement of each unit state less that of the zero state (zero
/// rows for the held signals, which are no outputs).
fn measured_rows(beam: &Beam) -> Vec<Vec<f64>> {
    let ns = 2 * (beam.ndof + 1);
    let read = |x: &[f64]| {
        let m = Measurement::of_state(beam, &state_of(beam, x), 0.0, 0.0, HeldSignals::default());
        (0..MEASURED.len()).map(|i| m.signal(i)).collect::<Vec<_>>()
    };
    let mut x = vec![0.0; ns];
    let zero = read(&x);
    let mut rows = vec![vec![0.0; ns]; MEASURED.len()];
    for j in 0..ns {
        x[j] = 1.0;
        for (row, (v, v0)) in rows.iter_mut().zip(read(&x).iter().zip(&zero)) {
            row[j] = v - v0;
        }
        x[j] = 0.0;
    }
    rows
}

/// Resolves output names to rows over x.
struct Outputs {
    n1: usize,
    states: Vec<String>,
    measured: Vec<Vec<f64>>,
}

impl Outputs {
    fn new(beam: &Beam) -> Self {
        Outputs {
            n1: beam.ndof + 1,
            states: state_names(beam),
            measured: measured_rows(beam),
        }
    }

    fn row(&self, name: &str) -> Option<Vec<f64>> {
        if let Some(i) = MEASURED.iter().position(|s| s.name == name) {
            return (!MEASURED[i].held).then(|| self.measured[i].clone());
        }
        if let Some(j) = self.states.iter().position(|s| s == name) {
            let mut row = vec![0.0; 2 * self.n1];
            row[j] = 1.0;
            return Some(row);
        }
        let base = self.row(name.strip_suffix("_dot")?)?;
        if base[self.n1..].iter().any(|&x| x != 0.0) {
            return None;
        }
        let mut row = vec![0.0; 2 * self.n1];
        row[self.n1..].copy_from_slice(&base[..self.n1]);
        Some(row)
    }
}

/// The outputs of an export that names none: every signal measured off
/// the state.
pub fn default_outputs() -> Vec<String> {
    MEASURED
        .iter()
        .filter(|s| !s.held)
        .map(|s| s.name.to_string())
        .collect()
}

/// The allowed output names in words, for errors.
fn outputs_allowed(beam: &Beam) -> String {
    let measured: Vec<&str> = MEASURED
        .iter()
        .filter(|s| !s.held)
        .map(|s| s.name)
        .collect();
    let slopes = match beam.kind {
        Discretization::Hermite => "alpha_z_i, alpha_z_dot_i, ",
        Discretization::FiniteDifference => "",
    };
    format!(
        "must be a measured signal ({}), a state (alpha_i, alpha_dot_i, \
         {slopes}i = 1..{}; theta, theta_dot), or an output of positions followed by _dot \
         (tip_dot)",
        measured.join(", "),
        beam.n
    )
}

/// The plant of `beam` as an LTI system with the disturbance profile
/// `profile` (F at the nodes z_0..z_N per unit of the `disturbance` input),
/// the named `outputs` and, with `drive`, the drive's `command` input (see
/// the module docs).
pub fn lti(
    beam: &Beam,
    profile: &[f64],
    outputs: &[String],
    drive: Option<LinearDrive>,
) -> FmResult<Lti> {
    let n = beam.ndof;
    if n > MAX_UNKNOWNS {
        return Err(FmError::invalid(
            "n_nodes",
            beam.n,
            format!(
                "the dense export takes at most {MAX_UNKNOWNS} beam unknowns; this grid has {n}"
            ),
        ));
    }
    let nf = beam.n + 1;
    if profile.len() != nf {
        return Err(FmError::invalid(
            "profile",
            format!("{} values", profile.len()),
            format!("must hold one value per node z_0..z_N ({nf})"),
        ));
    }
    if let Some(i) = profile.iter().position(|x| !x.is_finite()) {
        return Err(FmError::invalid(
            format!("profile.{}", i + 1),
            crate::error::Num(profile[i]),
            "must be a finite number",
        ));
    }
    if outputs.is_empty() {
        return Err(FmError::invalid(
            "outputs",
            "[]",
            "must name at least one output",
        ));
    }
    let resolve = Outputs::new(beam);
    let n1 = n + 1;
    let ns = 2 * n1;
    let mut c = DMatrix::zeros(outputs.len(), ns);
    for (i, name) in outputs.iter().enumerate() {
        let row = resolve
            .row(name)
            .ok_or_else(|| FmError::invalid("outputs", name, outputs_allowed(beam)))?;
        for (j, x) in row.iter().enumerate() {
            c[(i, j)] = *x;
        }
    }

    let (m, k) = beam.dense_mass_stiffness();
    let mut damping = beam.dense_damping(&m);
    let ni = if drive.is_some() { 3 } else { 2 };
    let mut forces = DMatrix::zeros(n1, ni);
    forces[(n, 0)] = 1.0;
    let load = beam.dense_load() * nalgebra::DVector::from_column_slice(profile);
    forces.column_mut(1).copy_from(&load);
    if let Some(d) = drive {
        forces[(n, 2)] = d.gain;
        damping[(n, n)] -= d.rate;
    }
    let chol = beam.mass_cholesky(&m)?;
    let mut a = DMatrix::zeros(ns, ns);
    for i in 0..n1 {
        a[(i, n1 + i)] = 1.0;
    }
    a.view_mut((n1, 0), (n1, n1)).copy_from(&-chol.solve(&k));
    a.view_mut((n1, n1), (n1, n1))
        .copy_from(&-chol.solve(&damping));
    let mut b = DMatrix::zeros(ns, ni);
    b.view_mut((n1, 0), (n1, ni))
        .copy_from(&chol.solve(&forces));
    Ok(Lti {
        a,
        b,
        d: DMatrix::zeros(outputs.len(), ni),
        c,
        mass: m,
        damping,
        stiffness: k,
        forces,
        states: resolve.states,
        inputs: INPUTS[..ni].iter().map(|s| s.to_string()).collect(),
        outputs: outputs.to_vec(),
    })
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]

    use super::*;
    use crate::control::test_util::names;
    use crate::plant::Plant;

    /// The rows read off a state: y = C x equals what the simulator
    /// measures and records of the same state.
    #[test]
    fn output_rows_read_the_state_as_the_simulator_does() {
        for kind in [Discretization::Hermite, Discretization::FiniteDifference] {
            let beam = Beam::new(&Plant::paper(), 8, kind).unwrap();
            let ns = 2 * (beam.ndof + 1);
            let x: Vec<f64> = (0..ns).map(|i| ((i * 7 + 3) % 11) as f64 - 5.0).collect();
            let s = state_of(&beam, &x);
            let sys = lti(
                &beam,
                &[1.0; 9],
                &names(&[
                    "theta",
                    "theta_dot",
                    "tip",
                    "tip_dot",
                    "alpha_3",
                    "alpha_dot_8",
                ]),
                None,
            )
            .unwrap();
            let y = &sys.c * nalgebra::DVector::from_column_slice(&x);
            let per = beam.per_node();
            let expect = [
                s.theta,
                s.theta_dot,
                beam.tip(&s.alpha),
                beam.tip(&s.alpha_dot),
                s.alpha[2 * per],
                s.alpha_dot[7 * per],
            ];
            for (a, b) in y.iter().zip(expect) {
                assert_eq!(*a, b);
            }
        }
    }

    /// The export's root_curvature row (the measurement table's): on the
    /// cubic alpha = z^3 (exact on Hermite elements) the root curvature is 0
    /// and on alpha = z^2/2 it is 1; finite differences give 1 on z^2/2
    /// (exact on quadratics).
    #[test]
    fn root_curvature_is_exact_on_low_polynomials() {
        let p = Plant::paper();
        let curv = |kind, f: &dyn Fn(f64) -> (f64, f64)| {
            let beam = Beam::new(&p, 6, kind).unwrap();
            let z = beam.nodes();
            let a: Vec<f64> = z.iter().map(|&z| f(z).0).collect();
            let s: Vec<f64> = z.iter().map(|&z| f(z).1).collect();
            let q = beam.unknowns(&a, Some(&s));
            let row = Outputs::new(&beam).row("root_curvature").unwrap();
            row.iter().zip(&q).map(|(r, x)| r * x).sum::<f64>()
        };
        let h = Discretization::Hermite;
        let fd = Discretization::FiniteDifference;
        assert!(curv(h, &|z| (z.powi(3), 3.0 * z * z)).abs() < 1e-10);
        assert!((curv(h, &|z| (0.5 * z * z, z)) - 1.0).abs() < 1e-12);
        assert!((curv(fd, &|z| (0.5 * z * z, z)) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn bad_requests_are_named() {
        let beam = Beam::new(&Plant::paper(), 4, Discretization::Hermite).unwrap();
        let bad = |profile: &[f64], out: &[&str]| match lti(&beam, profile, &names(out), None) {
            Err(FmError::InvalidParameter { name, .. }) => name,
            other => panic!("expected an error, got {other:?}"),
        };
        let ones = [1.0; 5];
        assert_eq!(bad(&ones, &["tip", "nope"]), "outputs");
        assert_eq!(bad(&ones, &["theta_dot_dot"]), "outputs");
        assert_eq!(bad(&ones, &["alpha_5"]), "outputs");
        assert_eq!(bad(&ones, &[]), "outputs");
        assert_eq!(bad(&[1.0; 4], &["tip"]), "profile");
        assert_eq!(bad(&[1.0, 1.0, f64::NAN, 1.0, 1.0], &["tip"]), "profile.3");
        assert!(lti(&beam, &ones, &default_outputs(), None).is_ok());
    }

    /// The motor's slopes below its limits: tau = 0.1284 V - 0.0840 w for
    /// the rig's defaults (`MotorDrive`'s own arithmetic), a gain's k.
    #[test]
    fn drives_linearise_to_their_slopes() {
        use crate::actuator::{GainDrive, MotorDrive};
        let m = MotorDrive::default();
        let d = LinearDrive::at_rest(&m);
        assert!((d.gain - m.torque_per_volt()).abs() < 1e-9 * d.gain);
        assert!((d.rate + m.damping()).abs() < 1e-9 * m.damping());
        let g = LinearDrive::at_rest(&GainDrive { k: 2.5 });
        assert!((g.gain - 2.5).abs() < 1e-9 && g.rate == 0.0);
        let cfg = SimConfig {
            drive: crate::actuator::DriveConfig::Motor(m),
            ..Default::default()
        };
        let sys = of_config(&cfg, None, &names(&["theta"])).unwrap();
        assert_eq!(sys.inputs, ["tau", "disturbance", "command"]);
        let n = beam_unknowns(&cfg);
        assert!((sys.forces[(n, 2)] - d.gain).abs() < 1e-15);
        let plain = of_config(&SimConfig::default(), None, &names(&["theta"])).unwrap();
        assert_eq!(plain.inputs, ["tau", "disturbance"]);
        assert!((sys.damping[(n, n)] - plain.damping[(n, n)] - m.damping()).abs() < 1e-9);
    }

    fn beam_unknowns(cfg: &SimConfig) -> usize {
        Beam::new(&cfg.plant, cfg.n_nodes, cfg.discretization)
            .unwrap()
            .ndof
    }

    #[test]
    fn state_names_follow_the_unknowns() {
        let beam = Beam::new(&Plant::paper(), 4, Discretization::Hermite).unwrap();
        let s = state_names(&beam);
        assert_eq!(s.len(), 2 * (beam.ndof + 1));
        assert_eq!(&s[..3], ["alpha_1", "alpha_z_1", "alpha_2"]);
        assert_eq!(s[beam.ndof], "theta");
        assert_eq!(
            &s[beam.ndof + 1..beam.ndof + 3],
            ["alpha_dot_1", "alpha_z_dot_1"]
        );
        assert_eq!(s.last().unwrap(), "theta_dot");
    }
}
