//! Natural frequencies: the exact continuum frequencies (derived
//! characteristic equation, `common::exact`) against an independent
//! Rayleigh-Ritz model and closed-form limits, then the frequencies of both
//! discretisations against them (accuracy and observed order in h).

mod common;

use common::exact::{
    characteristic_matrix, exact_frequencies, rel_errors, ritz_frequencies, singularity,
    CANTILEVER_BETA_L,
};
use common::fit::sci;
use common::sim::{paper_defaults, plant, FD, HERMITE};
use fm_core::beam::Discretization;
use fm_core::modes::natural_frequencies;
use fm_core::{FmResult, Plant};

fn assert_rel_all(got: &[f64], want: &[f64], rtol: f64, what: &str) {
    let e = rel_errors(got, want);
    assert!(
        e.iter().all(|&x| x <= rtol),
        "{what}: relative errors {} above {rtol:e} (got {got:?}, want {want:?})",
        sci(&e)
    );
}

/// Relative errors of the first `count` grid frequencies against the exact ones.
fn mode_errors(kind: Discretization, n: usize, clamped: bool, count: usize) -> FmResult<Vec<f64>> {
    let p = Plant::paper();
    let w = natural_frequencies(&p, n, kind, count, clamped)?;
    Ok(rel_errors(&w, &exact_frequencies(&p, count, clamped)))
}

/// log2 of the error ratios of consecutive grids (halved h), per mode.
fn observed_orders(e: &[Vec<f64>]) -> Vec<f64> {
    e.windows(2)
        .flat_map(|p| p[0].iter().zip(&p[1]).map(|(a, b)| (a / b).log2()))
        .collect()
}

// ------------------------------------------------ the reference itself

#[test]
fn exact_frequencies_match_ritz() {
    for clamped in [false, true] {
        let p = Plant::paper();
        let exact = exact_frequencies(&p, 5, clamped);
        let ritz = ritz_frequencies(&p, 5, clamped, 24);
        // 24-function Ritz is accurate to ~1e-10 (its round-off floor ~1e-9);
        // 1e-6 is the required agreement.
        assert_rel_all(&ritz, &exact, 1e-6, &format!("clamped = {clamped}"));
        assert!(exact[0] > 0.0, "{exact:?}");
        assert!(exact.windows(2).all(|w| w[1] > w[0]), "{exact:?}");
    }
}

#[test]
fn ritz_is_converged() {
    let p = Plant::paper();
    let a = ritz_frequencies(&p, 5, false, 20);
    let b = ritz_frequencies(&p, 5, false, 28);
    // Converged to the ~1e-9 round-off floor of the ill-conditioned Legendre
    // mass matrix.
    assert_rel_all(&a, &b, 1e-8, "Ritz n = 20 vs 28");
}

#[test]
fn exact_roots_are_singular() {
    let p = Plant::paper();
    for clamped in [false, true] {
        for w in exact_frequencies(&p, 5, clamped) {
            let s = singularity(&characteristic_matrix(w, &p, clamped));
            // Equilibrated matrix of O(1) entries: a true root is singular to
            // round-off.
            assert!(
                s < 1e-10,
                "clamped = {clamped}, w = {w}: sigma_min/sigma_max = {s:e}"
            );
        }
    }
}

#[test]
fn cantilever_without_tension() {
    let p = plant(|p| p.tension = 0.0);
    let w = exact_frequencies(&p, 5, true);
    let want: Vec<f64> = CANTILEVER_BETA_L
        .iter()
        .map(|b| (b / p.length).powi(2) * (p.ei / p.rho).sqrt())
        .collect();
    // Tabulated beta_n L carry 7 digits (relative rounding <= 3e-7, doubled in w).
    assert_rel_all(&w, &want, 1e-6, "clamped-free beam, T = 0");
}

#[test]
fn heavy_hub_tends_to_clamped() {
    let free = exact_frequencies(&plant(|p| p.hub_inertia = 1e6), 5, false);
    let clamped = exact_frequencies(&Plant::paper(), 5, true);
    // The shift scales like beam inertia / I ~ 1e-8, so 1e-6 is a safe bound.
    assert_rel_all(&free, &clamped, 1e-6, "I = 1e6 vs clamped hub");
}

#[test]
fn free_hub_is_stiffer_than_clamped() {
    let free = exact_frequencies(&Plant::paper(), 5, false);
    let clamped = exact_frequencies(&Plant::paper(), 5, true);
    // Strict inequality; the gap is O(1) relative, so no tolerance is needed.
    assert!(
        free.iter().zip(&clamped).all(|(f, c)| f > c),
        "{free:?} vs {clamped:?}"
    );
}

// ------------------------------------------------ finite differences

#[test]
fn fd_five_modes_at_100_nodes() -> FmResult<()> {
    for clamped in [false, true] {
        let e = mode_errors(FD, 100, clamped, 5)?;
        // 0.3% is the required bound for modes 1-5 at N = 100 (mode 5, the
        // worst, is ~0.24% for an h^2 stencil).
        assert!(
            e.iter().all(|&x| x <= 3e-3),
            "clamped = {clamped}: relative errors {}",
            sci(&e)
        );
    }
    Ok(())
}

#[test]
fn fd_frequencies_converge_at_second_order() -> FmResult<()> {
    for clamped in [false, true] {
        let e = [25, 50, 100]
            .map(|n| mode_errors(FD, n, clamped, 3))
            .into_iter()
            .collect::<FmResult<Vec<_>>>()?;
        let orders = observed_orders(&e);
        // The stencil is second order: observed orders (N = 25/50 and 50/100,
        // modes 1-3) must lie in [1.8, 2.2].
        assert!(
            orders.iter().all(|o| (o - 2.0).abs() <= 0.2),
            "clamped = {clamped}: observed orders {orders:.3?}"
        );
    }
    Ok(())
}

// ------------------------------------------------ Hermite elements

#[test]
fn hermite_five_modes_on_sixteen_elements() -> FmResult<()> {
    for clamped in [false, true] {
        let e = mode_errors(HERMITE, 16, clamped, 5)?;
        // Measured 1.3e-7 (mode 1) to 4.1e-4 (mode 5) with a free hub; the
        // FD grid needs N = 100 for 2.4e-3 on mode 5.
        assert!(
            e[0] < 1e-6 && e.iter().all(|&x| x < 1e-3),
            "clamped = {clamped}: {}",
            sci(&e)
        );
    }
    Ok(())
}

#[test]
fn hermite_frequencies_converge_at_fourth_order() -> FmResult<()> {
    for clamped in [false, true] {
        let e = [8, 16, 32]
            .map(|n| mode_errors(HERMITE, n, clamped, 3))
            .into_iter()
            .collect::<FmResult<Vec<_>>>()?;
        let orders = observed_orders(&e);
        // Cubic elements: eigenvalue errors O(h^4), so orders in [3.7, 4.3].
        assert!(
            orders.iter().all(|o| (o - 4.0).abs() <= 0.3),
            "clamped = {clamped}: observed orders {orders:.3?}"
        );
    }
    Ok(())
}

/// The default grid (as `SimConfig::paper` ships it) resolves mode 1.
#[test]
fn first_mode_on_the_default_grid() -> FmResult<()> {
    let c = paper_defaults();
    let w = natural_frequencies(&c.plant, c.n_nodes, c.discretization, 1, false)?;
    let e = rel_errors(&w, &exact_frequencies(&c.plant, 1, false));
    // The defaults (16 Hermite elements) give 1.3e-7; 1e-6 leaves room for
    // round-off in the characteristic-equation root (FD at N = 64: 1.8e-4).
    assert!(
        e[0] <= 1e-6,
        "{} {:?}: relative error {:e}",
        c.n_nodes,
        c.discretization,
        e[0]
    );
    Ok(())
}
