//! The undamped free response against the continuum's exact modal series
//! ([`free_tip_series`]): from the paper's shape alpha(z, 0) = z^2 / 2 at
//! rest, with no damping, load or torque, the tip deflection of the PDE is
//! sum_n a_n cos(w_n t) phi_n(L) over its natural modes. The series is
//! checked on its own (it rebuilds the initial shape, its modes are
//! orthogonal, it has converged in the number of modes), then the
//! simulation is held to it: on the default grid and step, on the paper
//! presets' step, and under refinement of the grid. The error measure is the
//! RMS over the paper's 10 s of the tip's difference, relative to max |tip|.

mod common;

use common::exact::{composite_rule, exact_frequencies, free_tip_series, Mode};
use common::fit::{max_abs, rms_rel};
use common::sim::{paper_defaults, plant, Load, Run, HERMITE};
use fm_core::disturbance::DisturbanceConfig;
use fm_core::{FmResult, Plant, Scheme, SimConfig, Simulation};

/// Modes in the reference series. The terms a_n phi_n(L) fall off like
/// n^-3 (the shape does not meet the free end's conditions), so the tail
/// beyond 60 modes is about 1e-5 of the tip (`series_has_converged`).
const MODES: usize = 60;

/// The fidelity the defaults promise (docs/user_guide/model.md, "How it is
/// computed, and how accurately").
const DEFAULTS_RMS: f64 = 5e-3;

fn undamped() -> Plant {
    plant(|p| p.c = 0.0)
}

fn shape(z: f64) -> f64 {
    0.5 * z * z
}

/// The RMS tip error of a run against the series at its recorded times.
fn error_of(c: &SimConfig) -> FmResult<f64> {
    let o = Simulation::new(c)?.run(&|| false)?;
    let exact = free_tip_series(&c.plant, shape, MODES, &o.t);
    Ok(rms_rel(&o.tip, &exact))
}

/// `config` with the undamped plant, no load and the whole run recorded
/// every millisecond or every step.
fn free(mut c: SimConfig) -> SimConfig {
    c.plant = undamped();
    c.disturbance = DisturbanceConfig::None(Default::default());
    c.stride = ((1e-3 / c.dt).round() as usize).max(1);
    c
}

#[test]
fn series_rebuilds_the_initial_shape() {
    let p = undamped();
    let tip0 = 0.5 * p.length * p.length;
    // The tail after n modes is about (n / 20)^-2 * 3e-4 of the tip: 2e-5
    // at 80 modes (measured 2.0e-5); each doubling divides it by about 4.
    let at = |n| free_tip_series(&p, shape, n, &[0.0])[0];
    let (e40, e80) = ((at(40) - tip0).abs() / tip0, (at(80) - tip0).abs() / tip0);
    assert!(e80 < 5e-5, "80 modes: tip(0) off by {e80:e}");
    assert!(
        e40 / e80 > 3.0,
        "the series' tail shrinks like n^-2: {e40:e} at 40, {e80:e} at 80"
    );
}

#[test]
fn exact_modes_are_orthogonal() {
    let p = undamped();
    let rule = composite_rule(p.length, 64);
    let modes: Vec<Mode> = exact_frequencies(&p, 12, false)
        .into_iter()
        .map(|w| Mode::at(w, &p))
        .collect();
    let dot = |f: &dyn Fn(f64) -> f64, g: &dyn Fn(f64) -> f64, hub: f64| -> f64 {
        rule.iter()
            .map(|&(z, w)| w * p.rho * f(z) * g(z))
            .sum::<f64>()
            + p.hub_inertia * hub
    };
    let l = p.length;
    let norm: Vec<f64> = modes
        .iter()
        .map(|m| {
            dot(
                &|z| m.absolute(z, l),
                &|z| m.absolute(z, l),
                m.hub() * m.hub(),
            )
            .sqrt()
        })
        .collect();
    for (i, a) in modes.iter().enumerate() {
        // The rigid rotation (K = z, Th = 1): each mode carries no angular
        // momentum.
        let rigid = dot(&|z| a.absolute(z, l), &|z| z, a.hub());
        let rigid_norm = dot(&|z| z, &|z| z, 1.0).sqrt();
        assert!(
            (rigid / (norm[i] * rigid_norm)).abs() < 1e-9,
            "mode {i} and the rigid rotation: cosine {:e}",
            rigid / (norm[i] * rigid_norm)
        );
        for (j, b) in modes.iter().enumerate().skip(i + 1) {
            let cos = dot(
                &|z| a.absolute(z, l),
                &|z| b.absolute(z, l),
                a.hub() * b.hub(),
            ) / (norm[i] * norm[j]);
            assert!(cos.abs() < 1e-9, "modes {i} and {j}: cosine {cos:e}");
        }
    }
}

#[test]
fn series_has_converged() {
    let p = undamped();
    let t: Vec<f64> = (0..=2000).map(|k| k as f64 * 5e-3).collect();
    let a = free_tip_series(&p, shape, MODES, &t);
    let b = free_tip_series(&p, shape, 2 * MODES, &t);
    // Its truncation is 100 times below the tolerance the tests hold the
    // simulation to.
    let e = rms_rel(&a, &b);
    assert!(e < DEFAULTS_RMS / 100.0, "60 against 120 modes: {e:e}");
    assert!(max_abs(&a) > 0.08, "the tip starts near 0.088 m");
}

/// The defaults as `SimConfig` ships them (16 Hermite elements, exponential
/// scheme, dt = 1e-4 s): 0.485% (the trapezoidal rule at the same step gave
/// 0.83%, its phase error on the upper modes adding to the grid's).
#[test]
fn defaults_meet_their_fidelity() -> FmResult<()> {
    let e = error_of(&free(paper_defaults()))?;
    assert!(e <= DEFAULTS_RMS, "defaults: {:.4}%", 100.0 * e);
    Ok(())
}

/// The paper presets' grid and step (16 elements, exponential, 2 ms): the
/// step is exact for the free plant, so they are the grid's error alone,
/// the same as the defaults'.
#[test]
fn presets_step_meets_the_same_fidelity() -> FmResult<()> {
    let preset = fm_core::presets::paper(fm_core::presets::Method::None);
    let mut c = free(paper_defaults());
    (c.n_nodes, c.scheme, c.dt) = (preset.n_nodes, preset.scheme, preset.dt);
    c.stride = 1;
    let e = error_of(&c)?;
    assert!(
        e <= DEFAULTS_RMS,
        "presets' grid and step: {:.4}%",
        100.0 * e
    );
    let d = error_of(&free(paper_defaults()))?;
    assert!(
        (e - d).abs() <= 1e-3 * d,
        "the exact step at 2 ms ({e:e}) and at 0.1 ms ({d:e}) differ"
    );
    Ok(())
}

/// Refining the grid (exponential scheme, so only the grid errs) converges
/// to the series: 0.48%, 0.16%, 0.053% at 16, 32, 64 elements (order about
/// 1.6: the shape's content in the modes a grid cannot carry falls off
/// slowly, since it does not meet the free end's conditions).
#[test]
fn grid_refinement_converges_to_the_series() -> FmResult<()> {
    let mut errors = Vec::new();
    for n in [16, 32, 64] {
        let mut r = Run::new(HERMITE, n);
        r.plant = undamped();
        r.load = Load::None;
        r.scheme = Scheme::Exponential;
        r.dt = 1e-3;
        r.stride = 1;
        errors.push(error_of(&r.config())?);
    }
    for k in 0..2 {
        let order = (errors[k] / errors[k + 1]).log2();
        assert!(
            order > 1.4,
            "observed order {order:.2} between {} and {} elements ({errors:?})",
            16 << k,
            32 << k
        );
    }
    assert!(errors[2] < 1e-3, "64 elements: {:e}", errors[2]);
    Ok(())
}
