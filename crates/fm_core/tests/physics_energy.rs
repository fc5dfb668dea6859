//! Energy: conservation without damping and input, the recorded works
//! against the energy (the trapezoid's exact discrete balance; the explicit
//! scheme's O(dt^2) one), and the discrete power balance recomputed here from
//! the recorded trajectory and the paper's F, independently of the core's
//! work terms.

mod common;

use common::fit::{max_abs, sci};
use common::sim::{plant, Drive, Load, Run, Start, FD, HERMITE};
use fm_core::beam::Discretization;
use fm_core::{FmResult, Scheme, SimOutput};
use std::f64::consts::PI;

/// max |E(t) - E(0) - (W_tau - W_damp + W_dist)| / max |E| from the recorded works.
fn balance_residual(o: &SimOutput) -> f64 {
    let worst = (0..o.t.len())
        .map(|k| {
            (o.energy[k]
                - o.energy[0]
                - (o.work_tau[k] - o.work_damping[k] + o.work_disturbance[k]))
                .abs()
        })
        .fold(0.0, f64::max);
    worst / max_abs(&o.energy)
}

/// Largest relative drift max |E - E(0)| / E(0).
fn energy_drift(o: &SimOutput) -> f64 {
    o.energy
        .iter()
        .map(|e| (e - o.energy[0]).abs())
        .fold(0.0, f64::max)
        / o.energy[0]
}

fn conservative(kind: Discretization, n: usize) -> FmResult<f64> {
    let mut r = Run::new(kind, n);
    r.plant = plant(|p| p.c = 0.0);
    r.dt = 5e-4;
    r.t_end = 10.0;
    r.load = Load::None;
    r.store_profile = false;
    Ok(energy_drift(&r.run()?))
}

#[test]
fn fd_energy_is_conserved_without_damping_and_input() -> FmResult<()> {
    let drift = conservative(FD, 64)?;
    // The required bound is 1e-4; the trapezoid conserves E_h exactly, so
    // only round-off of 2e4 steps with a stiffness-dominated solve
    // (cond ~ (w_max dt)^2) may remain: 1e-8.
    assert!(drift < 1e-8, "relative energy drift {drift:.3e}");
    Ok(())
}

#[test]
fn hermite_energy_is_conserved_without_damping_and_input() -> FmResult<()> {
    let drift = conservative(HERMITE, 16)?;
    // The trapezoid conserves the discrete energy exactly: round-off only.
    assert!(drift < 1e-8, "relative energy drift {drift:.3e}");
    Ok(())
}

/// The paper set-up (damping, paper F, paper shape) under a constant torque:
/// the recorded works close the implicit balance to round-off, and none of
/// them is trivially small.
fn implicit_balance(kind: Discretization, n: usize) -> FmResult<()> {
    let mut r = Run::new(kind, n);
    r.dt = 5e-4;
    r.t_end = 10.0;
    r.drive = Drive::Torque(0.05);
    r.energy_balance = true;
    r.store_profile = false;
    let o = r.run()?;
    let res = balance_residual(&o);
    // The identity is exact for the trapezoid with the step-mean velocity:
    // only the round-off of 2e4 steps (the requirement is only < 1e-3).
    assert!(res < 1e-8, "{kind:?}: implicit balance residual {res:.3e}");
    let scale = max_abs(&o.energy);
    for (name, w) in [
        ("work_tau", &o.work_tau),
        ("work_damping", &o.work_damping),
        ("work_disturbance", &o.work_disturbance),
    ] {
        // Each work is a sizeable share of the energy scale (1e-3 of it).
        assert!(
            max_abs(w) > 1e-3 * scale,
            "{kind:?}: {name} = {:e}",
            max_abs(w)
        );
    }
    Ok(())
}

#[test]
fn fd_recorded_works_close_the_implicit_balance() -> FmResult<()> {
    implicit_balance(FD, 64)
}

#[test]
fn hermite_recorded_works_close_the_implicit_balance() -> FmResult<()> {
    implicit_balance(HERMITE, 16)
}

/// Central differences conserve a modified energy, so the balance of E_h
/// with the works holds only to O(dt^2): the residual must shrink like dt^2.
#[test]
fn fd_explicit_energy_balance_converges_under_refinement() -> FmResult<()> {
    for start in [Start::Paper, Start::Rest] {
        let mut r = Run::new(FD, 16);
        let dt_max = r.explicit_dt_max()?;
        r.scheme = Scheme::Explicit;
        r.t_end = 2.0;
        r.start = start;
        r.drive = Drive::Torque(0.05);
        r.energy_balance = true;
        r.stride = 50;
        r.store_profile = false;
        let res = [0.8, 0.4, 0.2]
            .map(|f| {
                let mut r = r.clone();
                r.dt = f * dt_max;
                r.run().map(|o| balance_residual(&o))
            })
            .into_iter()
            .collect::<FmResult<Vec<_>>>()?;
        let ratios: Vec<f64> = res.windows(2).map(|w| w[0] / w[1]).collect();
        let msg = format!(
            "{start:?}: residuals (dt = 0.8, 0.4, 0.2 dt_max) {}, ratios per halving {}",
            sci(&res),
            sci(&ratios)
        );
        // Second order gives 4x per halving; 3x leaves room for the
        // pre-asymptotic regime.
        assert!(ratios.iter().all(|&q| q >= 3.0), "{msg}");
        // And small in absolute terms at the finest step.
        assert!(res[2] < 1e-3, "{msg}");
    }
    Ok(())
}

/// The paper's F(z, t) = [0.6 + sin(pi z t) + sin(2 pi z t) + sin(3 pi z t)] z / 100.
fn paper_force(z: f64, t: f64) -> f64 {
    let a = PI * z * t;
    (0.6 + a.sin() + (2.0 * a).sin() + (3.0 * a).sin()) * z / 100.0
}

/// The trapezoid's own balance, recomputed from the recorded trajectory:
/// with the step-mean velocity vbar = (kappa_{n+1} - kappa_n) / dt at the
/// nodes and the trapezoidal weights w = (0, h, ..., h, h/2),
/// E_{n+1} - E_n = tau dtheta - c dt sum w vbar^2 + dt sum w vbar (F_n + F_{n+1}) / 2
/// exactly.
#[test]
fn fd_discrete_power_balance_is_exact() -> FmResult<()> {
    let (n, dt) = (32, 1e-3);
    let mut r = Run::new(FD, n);
    r.dt = dt;
    r.t_end = 2.0;
    r.drive = Drive::Torque(0.05);
    r.energy_balance = true;
    r.stride = 1;
    let o = r.run()?;
    let p = r.plant;
    let h = p.length / n as f64;
    let z: Vec<f64> = (0..=n).map(|i| i as f64 * h).collect();
    let w: Vec<f64> = (0..=n)
        .map(|i| match i {
            0 => 0.0,
            i if i == n => 0.5 * h,
            _ => h,
        })
        .collect();
    let kappa = |k: usize, i: usize| o.alpha[k * (n + 1) + i] + z[i] * o.theta[k];
    let steps = o.t.len();
    assert_eq!(steps, 2001, "one record per step");
    let mut cum = 0.0;
    let mut worst = 0.0_f64;
    for k in 0..steps - 1 {
        let (t0, t1) = (o.t[k], o.t[k + 1]);
        let mut d_work = o.tau[k] * (o.theta[k + 1] - o.theta[k]);
        for i in 0..=n {
            let vbar = (kappa(k + 1, i) - kappa(k, i)) / dt;
            let f_mean = 0.5 * (paper_force(z[i], t0) + paper_force(z[i], t1));
            d_work += -p.c * dt * w[i] * vbar * vbar + dt * w[i] * vbar * f_mean;
        }
        cum += d_work;
        worst = worst.max((o.energy[k + 1] - o.energy[0] - cum).abs());
    }
    let rel = worst / max_abs(&o.energy);
    // Exact identity of the scheme: only round-off of 2000 steps (~1e-10
    // measured) may remain.
    assert!(rel < 1e-8, "discrete balance residual {rel:.3e}");
    Ok(())
}
