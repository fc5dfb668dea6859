//! Trajectories against solutions whose own error is known: the free
//! vibration's frequency (the grid's mode 1 shifted by the trapezoid's period
//! error) and the hub's angular-momentum invariant, the rigid-body and static
//! limits, the explicit against the implicit scheme, the explicit stability
//! limit, the Hermite elements against fine finite differences, and the
//! Hermite slopes estimated from nodal data.

mod common;

use common::fit::{fft_peak, fit_cosines, interp, linspace, max_abs, polyfit, rms_rel, sci};
use common::sim::{plant, Drive, Load, Run, Start, CLAMP_I, FD, HERMITE};
use fm_core::beam::Discretization;
use fm_core::modes::natural_frequencies;
use fm_core::{FmError, FmResult, Scheme};
use std::f64::consts::PI;

// ------------------------------------------------ free vibration

/// Free vibration from the paper's shape (c = 0, F = 0, tau = 0) on 32 FD
/// intervals: the tip's frequency is the grid's mode 1 shifted by the
/// trapezoid's period error, and with a free hub the angular-momentum
/// invariant is constant.
fn free_vibration(clamped: bool, dt: f64) -> FmResult<()> {
    let n = 32;
    let mut r = Run::new(FD, n);
    r.plant = plant(|p| {
        p.c = 0.0;
        if clamped {
            p.hub_inertia = CLAMP_I;
        }
    });
    let w_grid = natural_frequencies(&r.plant, n, FD, 5, clamped)?;
    let w1 = w_grid[0];
    r.dt = dt;
    r.t_end = 20.0 * 2.0 * PI / w1; // ~20 periods of mode 1
    r.stride = 1;
    r.load = Load::None;
    let o = r.run()?;
    let t_run = o.t[o.t.len() - 1];

    // (w dt)^2 / 12: the trapezoid's relative frequency (period) error.
    let period_err = (w1 * dt).powi(2) / 12.0;
    let w_fft = fft_peak(dt, &o.tip);
    let bin_rel = 2.0 * PI / t_run / w1;
    // Spectrum peak: within the period error plus one unpadded FFT bin
    // (2 pi / T_run) of the grid's mode 1.
    assert!(
        (w_fft / w1 - 1.0).abs() <= period_err + bin_rel,
        "clamped = {clamped}, dt = {dt}: peak {w_fft} vs w1 = {w1} (bin {bin_rel:e})"
    );

    // Cosines only: the trapezoid is time-reversible and the run starts at
    // rest, so every discrete mode is an even function of the step index.
    // Mode 1 starts from the data, modes 2-5 from the grid.
    let mut w0 = w_grid.clone();
    w0[0] = w_fft;
    let (w_fit, misfit) = fit_cosines(&o.t, &o.tip, &w0);
    let shift = 1.0 - w_fit[0] / w1;
    // The exact trapezoid shift 1 - 2/(w dt) atan(w dt / 2), ~(w dt)^2 / 12.
    let trap = 1.0 - 2.0 / (w1 * dt) * (w1 * dt / 2.0).atan();
    let msg = format!(
        "clamped = {clamped}, dt = {dt}: w_fit = {:.10}, w_grid = {w1:.10}, shift = {shift:.4e}, \
         (w dt)^2/12 = {period_err:.4e}, trapezoid shift = {trap:.4e}, misfit = {misfit:.2e}",
        w_fit[0]
    );
    // Fitted: within the period error plus 1e-6 (the fit's own bias is ~1e-8).
    assert!(shift.abs() <= period_err + 1e-6, "{msg}");
    if dt >= 1e-3 {
        // Here the period error (5e-5 .. 9e-5) dominates the fit bias
        // (~1e-7): the measured shift must be the trapezoid's own, to 5%.
        assert!((shift - trap).abs() <= 0.05 * trap.abs(), "{msg}");
    }
    if !clamped {
        // The hub row conserves the angular momentum (zero here), so the
        // linear invariant (I + rho sum w z^2) theta + rho sum w z alpha is
        // constant (trapezoidal weights w = (0, h, ..., h, h/2)); the
        // trapezoid keeps linear invariants exactly: round-off only (1e-10
        // of the invariant, ~1e-12 expected).
        let p = r.plant;
        let h = p.length / n as f64;
        let w = |i: usize| match i {
            0 => 0.0,
            i if i == n => 0.5 * h,
            _ => h,
        };
        let jz2: f64 = (0..=n).map(|i| w(i) * (i as f64 * h).powi(2)).sum();
        let inv: Vec<f64> = (0..o.t.len())
            .map(|k| {
                let row = &o.alpha[k * (n + 1)..(k + 1) * (n + 1)];
                let moment: f64 = (0..=n).map(|i| w(i) * i as f64 * h * row[i]).sum();
                (p.hub_inertia + p.rho * jz2) * o.theta[k] + p.rho * moment
            })
            .collect();
        let drift = inv.iter().map(|v| (v - inv[0]).abs()).fold(0.0, f64::max);
        assert!(
            drift <= 1e-10 * inv[0].abs(),
            "angular-momentum invariant drifts by {drift:e} (of {:e})",
            inv[0]
        );
    }
    Ok(())
}

#[test]
fn free_vibration_frequency_free_hub_fine_step() -> FmResult<()> {
    free_vibration(false, 1e-4)
}

#[test]
fn free_vibration_frequency_free_hub_coarse_step() -> FmResult<()> {
    free_vibration(false, 1e-3)
}

#[test]
fn free_vibration_frequency_clamped_hub_fine_step() -> FmResult<()> {
    free_vibration(true, 1e-4)
}

#[test]
fn free_vibration_frequency_clamped_hub_coarse_step() -> FmResult<()> {
    free_vibration(true, 1e-3)
}

// ------------------------------------------------ rigid-body limit

/// Hub acceleration under a constant torque from rest: 2 c_2 of a quadratic
/// fit of theta(t) against tau / (I + rho L^3 / 3).
fn rigid_acceleration(kind: Discretization, n: usize, ei: f64) -> FmResult<(f64, f64)> {
    let tau0 = 0.01;
    let mut r = Run::new(kind, n);
    // c = 0: damping on kappa_t would brake the rotation.
    r.plant = plant(|p| {
        p.ei = ei;
        p.c = 0.0;
    });
    r.dt = 5e-4;
    r.t_end = 2.0;
    r.stride = 1;
    r.start = Start::Rest;
    r.load = Load::None;
    r.drive = Drive::Torque(tau0);
    r.store_profile = false;
    let o = r.run()?;
    let acc = 2.0 * polyfit(&o.t, &o.theta, 2)[2];
    Ok((acc, tau0 / r.plant.rigid_inertia()))
}

#[test]
fn fd_rigid_body_acceleration() -> FmResult<()> {
    for ei in [1e4, 0.157] {
        let (acc, want) = rigid_acceleration(FD, 32, ei)?;
        // 1%: the elastic oscillation excited by the torque step averages
        // out of the quadratic fit only approximately, and the grid's
        // rho sum w z^2 differs from rho L^3/3 by O(h^2) (~2e-4).
        assert!(
            (acc / want - 1.0).abs() <= 1e-2,
            "EI = {ei}: fitted {acc:.8} vs {want:.8}"
        );
    }
    Ok(())
}

#[test]
fn hermite_rigid_body_acceleration() -> FmResult<()> {
    let (acc, want) = rigid_acceleration(HERMITE, 8, 1e4)?;
    // The elements integrate rho Int z^2 exactly; what remains is the stiff
    // arm's small elastic ripple in the quadratic fit: 1e-3.
    assert!(
        (acc / want - 1.0).abs() <= 1e-3,
        "fitted {acc:.8} vs {want:.8}"
    );
    Ok(())
}

// ------------------------------------------------ static deflection

/// Tip under a uniform load q = 0.1 N/m after 3 s, with T = 0, a clamped hub
/// and c = 5 (every mode damped at c / (2 rho) = 25 1/s, mode 1 critically),
/// from rest; returns (tip, change over the last second, q L^4 / (8 EI)).
fn static_tip(kind: Discretization, n: usize) -> FmResult<(f64, f64, f64)> {
    let q = 0.1;
    let mut r = Run::new(kind, n);
    r.plant = plant(|p| {
        p.tension = 0.0;
        p.hub_inertia = CLAMP_I;
        p.c = 5.0;
    });
    r.dt = 1e-3;
    r.t_end = 3.0;
    r.stride = 100;
    r.start = Start::Rest;
    r.load = Load::Uniform(q);
    let o = r.run()?;
    let k = o.tip.len();
    let exact = q * r.plant.length.powi(4) / (8.0 * r.plant.ei);
    Ok((o.tip[k - 1], (o.tip[k - 1] - o.tip[k - 11]).abs(), exact))
}

#[test]
fn fd_static_tip_under_uniform_load_converges() -> FmResult<()> {
    let mut errs = Vec::new();
    let mut drift = Vec::new();
    let mut last = (0.0, 0.0);
    for n in [16, 32, 64] {
        let (tip, change, exact) = static_tip(FD, n)?;
        errs.push((tip / exact - 1.0).abs());
        drift.push(change / exact);
        last = (tip, exact);
    }
    let msg = format!(
        "relative tip errors (N = 16, 32, 64) {}, last-second change {}",
        sci(&errs),
        sci(&drift)
    );
    // Settled: the transient has decayed like exp(-25 t); 1e-5 is far above
    // its remnant.
    assert!(drift.iter().all(|&d| d < 1e-5), "{msg}");
    // The required bound at N = 64 is 1% (O(h^2) gives ~2.4e-4).
    assert!((last.0 / last.1 - 1.0).abs() <= 1e-2, "{msg}");
    // The error must fall under refinement; an h^2 stencil gives ~4x per
    // halving (>= 3x asked here).
    assert!(errs.windows(2).all(|e| e[0] / e[1] >= 3.0), "{msg}");
    Ok(())
}

/// Cubic elements reproduce the nodal values of a beam under a polynomial
/// load exactly (the Green's function of EI d^4/dz^4 is piecewise cubic), so
/// even four elements give q L^4 / (8 EI) up to the settled transient.
#[test]
fn hermite_static_tip_under_uniform_load_is_exact() -> FmResult<()> {
    for n in [4, 8] {
        let (tip, _, exact) = static_tip(HERMITE, n)?;
        // The FD grid is off by 2.4e-4 at N = 64; here only the exp(-25 t)
        // remnant of the transient remains: 1e-6.
        let e = tip / exact - 1.0;
        assert!(e.abs() < 1e-6, "n = {n}: relative tip error {e:e}");
    }
    Ok(())
}

// ------------------------------------------------ explicit vs implicit

/// The tip of a stride-1 run over [0, 1] s, linearly interpolated on `grid`.
fn tip_on(grid: &[f64], base: &Run, scheme: Scheme, dt: f64) -> FmResult<Vec<f64>> {
    let mut r = base.clone();
    r.scheme = scheme;
    r.dt = dt;
    r.t_end = grid[grid.len() - 1];
    r.stride = 1;
    r.store_profile = false;
    let o = r.run()?;
    Ok(grid.iter().map(|&t| interp(t, &o.t, &o.tip)).collect())
}

/// RMS tip difference / max |tip| of explicit (0.5 and 0.25 dt_max) against
/// implicit (2e-5 and 1e-5 s) runs, no control, paper F.
fn scheme_gaps(kind: Discretization, n: usize, start: Start) -> FmResult<Vec<f64>> {
    let mut base = Run::new(kind, n);
    base.start = start;
    let dt_max = base.explicit_dt_max()?;
    let grid = linspace(0.0, 1.0, 2001);
    let mut gaps = Vec::new();
    for (frac, dt_imp) in [(0.5, 2e-5), (0.25, 1e-5)] {
        let a = tip_on(&grid, &base, Scheme::Explicit, frac * dt_max)?;
        let b = tip_on(&grid, &base, Scheme::Implicit, dt_imp)?;
        gaps.push(rms_rel(&a, &b));
    }
    Ok(gaps)
}

#[test]
fn fd_schemes_agree_on_the_paper_free_response() -> FmResult<()> {
    let gaps = scheme_gaps(FD, 32, Start::Paper)?;
    let msg = format!(
        "RMS tip difference / max|tip| at (0.5 dt_max, 2e-5) and (0.25 dt_max, 1e-5): {}",
        sci(&gaps)
    );
    // The required bound: 1% of the tip amplitude.
    assert!(gaps[0] < 1e-2, "{msg}");
    // It must shrink with dt. The paper shape violates the tip conditions and
    // excites every grid mode, so the unresolved high modes make the observed
    // rate ~1st order (~2x): 1.5x asked.
    assert!(gaps[1] < gaps[0] / 1.5, "{msg}");
    Ok(())
}

/// From rest under the smooth paper F both schemes are second order: ~4x
/// per halving, 3x asked; 1e-5 of the tip amplitude at the coarser pair.
fn schemes_agree_to_second_order(kind: Discretization, n: usize) -> FmResult<()> {
    let gaps = scheme_gaps(kind, n, Start::Rest)?;
    assert!(
        gaps[0] < 1e-5 && gaps[1] < gaps[0] / 3.0,
        "{kind:?}: gaps {}",
        sci(&gaps)
    );
    Ok(())
}

#[test]
fn fd_schemes_agree_to_second_order_for_smooth_motion() -> FmResult<()> {
    schemes_agree_to_second_order(FD, 32)
}

#[test]
fn hermite_schemes_agree_to_second_order_for_smooth_motion() -> FmResult<()> {
    schemes_agree_to_second_order(HERMITE, 8)
}

// ------------------------------------------------ explicit stability limit

#[test]
fn explicit_refuses_a_step_at_or_above_its_limit() -> FmResult<()> {
    let mut r = Run::new(FD, 32);
    let dt_max = r.explicit_dt_max()?;
    r.scheme = Scheme::Explicit;
    r.t_end = 0.01;
    for factor in [1.0, 1.5] {
        r.dt = factor * dt_max;
        match r.run() {
            // The error carries the step and the grid's limit 2 / omega_max,
            // exactly (the same computation on the same grid).
            Err(FmError::UnstableStep { dt, dt_max: limit }) => {
                assert_eq!(dt, factor * dt_max);
                assert_eq!(limit, dt_max);
            }
            other => panic!("factor {factor}: expected UnstableStep, got {other:?}"),
        }
    }
    Ok(())
}

#[test]
fn explicit_runs_just_below_its_limit() -> FmResult<()> {
    let mut r = Run::new(FD, 32);
    r.dt = 0.99 * r.explicit_dt_max()?;
    r.scheme = Scheme::Explicit;
    r.t_end = 0.05;
    let o = r.run()?;
    // Stable: the tip stays within its initial magnitude 0.5 L^2 (plus 1% for
    // the disturbance).
    let bound = 1.01 * 0.5 * r.plant.length.powi(2);
    assert!(
        o.tip.iter().all(|x| x.is_finite()) && max_abs(&o.tip) < bound,
        "max |tip| = {:e} vs {bound:e}",
        max_abs(&o.tip)
    );
    Ok(())
}

// ------------------------------------------------ two discretisations

/// Two independent discretisations converge to the same trajectory: the
/// paper's uncontrolled run (its actuator chain, which passes u = 0 as 0) on
/// 32 Hermite elements against N = 256 finite differences, implicit,
/// dt = 2e-5 s over 10 s.
#[test]
fn hermite_agrees_with_fine_finite_differences() -> FmResult<()> {
    let run = |kind: Discretization, n: usize| {
        let mut r = Run::new(kind, n);
        r.paper_chain = true;
        r.dt = 2e-5;
        r.stride = 50;
        r.store_profile = false;
        r.run()
    };
    let herm = run(HERMITE, 32)?;
    let fd = run(FD, 256)?;
    let rms = rms_rel(&herm.tip, &fd.tip);
    // The FD tip's own error is about 0.4% (its O(h^2) mode drift): 6e-3.
    assert!(rms < 6e-3, "RMS tip difference / max|tip| = {rms:e}");
    // Hub angles within 1e-3 of the largest.
    let atol = 1e-3 * max_abs(&fd.theta);
    let worst = herm
        .theta
        .iter()
        .zip(&fd.theta)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst <= atol, "theta differs by {worst:e} (bound {atol:e})");
    Ok(())
}

// ------------------------------------------------ initial slopes

/// Nodal initial data without slopes: the core estimates them by
/// second-order differences, exact for the paper's quadratic shape, so the
/// trajectory is the one with the exact slopes.
#[test]
fn hermite_slopes_from_differences_match_exact_slopes() -> FmResult<()> {
    let mut r = Run::new(HERMITE, 16);
    r.t_end = 1.0;
    r.store_profile = false;
    let exact = r.run()?;
    r.start = Start::PaperNodalOnly;
    let nodal = r.run()?;
    let worst = exact
        .tip
        .iter()
        .zip(&nodal.tip)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    // Differences of a quadratic are exact up to rounding of O(1e-16) in
    // slopes of O(0.4): 1e-12 absolute on the tip.
    assert!(worst <= 1e-12, "tips differ by {worst:e}");
    Ok(())
}
