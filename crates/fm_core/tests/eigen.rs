//! The iterative eigen-solves on the banded operators against the dense
//! solve, on grids where the dense one is cheap: both discretisations, free
//! and clamped hub, with and without tension.

use fm_core::beam::{Beam, Discretization};
use fm_core::integrate::explicit::CentralDifference;
use fm_core::modes::{self, lanczos};
use fm_core::{FmError, Plant};

const FD: Discretization = Discretization::FiniteDifference;
const HERMITE: Discretization = Discretization::Hermite;

fn plants() -> [Plant; 3] {
    let p = Plant::paper();
    [
        p,
        Plant { tension: 0.0, ..p },
        // A light hub and a strong tension: the hub coupling and the tension
        // stiffness both matter.
        Plant {
            tension: 2.0,
            hub_inertia: 2e-4,
            ..p
        },
    ]
}

/// omega_max from the certified bracket against the largest dense eigenvalue.
///
/// Tolerance: the dense eigenvalues are backward stable, so the largest is
/// within a few units of roundoff (relative) of the grid's; 1e-13 covers that.
/// The bracket's width is `LAMBDA_MAX_RTOL` on omega^2, half of it on omega.
#[test]
fn omega_max_brackets_the_dense_largest_frequency() -> Result<(), FmError> {
    let round = 1e-13;
    let width = 0.5 * lanczos::LAMBDA_MAX_RTOL;
    for plant in plants() {
        for (kind, n) in [
            (FD, 4),
            (FD, 9),
            (FD, 40),
            (FD, 64),
            (HERMITE, 4),
            (HERMITE, 20),
            (HERMITE, 30),
        ] {
            let beam = Beam::new(&plant, n, kind)?;
            let dense = modes::dense_omega_squared(&beam, false)?;
            let w = dense[dense.len() - 1].sqrt();
            let (lo, hi) = modes::omega_max_bounds(&beam)?;
            let ctx = format!(
                "{kind:?} n={n} T={} I={}: dense {w}, [{lo}, {hi}]",
                plant.tension, plant.hub_inertia
            );
            assert!(
                lo <= w * (1.0 + round),
                "lower bound above omega_max: {ctx}"
            );
            assert!(
                hi >= w * (1.0 - round),
                "upper bound below omega_max: {ctx}"
            );
            assert!(hi <= w * (1.0 + width + round), "bracket too wide: {ctx}");
            assert_eq!(modes::omega_max(&beam)?, hi);
        }
    }
    Ok(())
}

/// The first modes by shift-invert Lanczos against the dense solve, on grids
/// above the dense cut-off (so the iterative path is the one taken).
///
/// Tolerance, per mode: the Lanczos residual bound (`MODE_RTOL` on omega^2)
/// plus the rounding of the dense solve, whose eigenvalues carry an absolute
/// error of a few units of roundoff times omega_max^2, i.e. a relative error
/// of about eps (omega_max / omega_i)^2 on omega_i^2 (about 1e-9 for the first
/// mode here); 64 eps covers "a few".
#[test]
fn lowest_modes_match_the_dense_solve() -> Result<(), FmError> {
    let count = 8;
    for plant in plants() {
        for (kind, n) in [(FD, 70), (HERMITE, 36)] {
            let beam = Beam::new(&plant, n, kind)?;
            assert!(beam.ndof + 1 > modes::DENSE_MAX_UNKNOWNS);
            for clamped in [false, true] {
                let dense = modes::dense_omega_squared(&beam, clamped)?;
                let lmax = dense[dense.len() - 1];
                let flexible = if clamped { &dense[..] } else { &dense[1..] };
                let w = modes::natural_frequencies(&plant, n, kind, count, clamped)?;
                assert_eq!(w.len(), count);
                for (i, (w, l)) in w.iter().zip(flexible).enumerate() {
                    let tol = lanczos::MODE_RTOL + 64.0 * f64::EPSILON * lmax / l;
                    let err = (w * w / l - 1.0).abs();
                    assert!(
                        err <= tol,
                        "{kind:?} n={n} clamped={clamped} T={} mode {i}: {w} vs {} (err {err:e}, tol {tol:e})",
                        plant.tension,
                        l.sqrt()
                    );
                }
            }
        }
    }
    Ok(())
}

/// Every mode of a small grid from the iterative path (the basis then spans
/// the whole space) equals the dense solve. Shift-invert works with
/// 1/omega^2, whose rounding is relative to the largest, 1/omega_1^2: the
/// top modes carry a relative error of about eps omega_i^2 / omega_1^2, the
/// mirror image of the dense solve's eps omega_max^2 / omega_i^2.
#[test]
fn all_modes_of_a_grid_above_the_dense_cutoff() -> Result<(), FmError> {
    let plant = Plant::paper();
    let n = modes::DENSE_MAX_UNKNOWNS;
    let beam = Beam::new(&plant, n, FD)?;
    let dense = modes::dense_omega_squared(&beam, false)?;
    let lmax = dense[dense.len() - 1];
    let w = modes::natural_frequencies(&plant, n, FD, n, false)?;
    for (w, l) in w.iter().zip(&dense[1..]) {
        let tol = lanczos::MODE_RTOL + 64.0 * f64::EPSILON * (lmax / l + l / dense[1]);
        assert!((w * w / l - 1.0).abs() <= tol, "{w} vs {}", l.sqrt());
    }
    Ok(())
}

/// A fine grid far beyond the old dense cap: omega_max in well under a
/// second in release (timed only there), and the explicit scheme accepts a
/// step just below 2 / omega_max and refuses one just above.
#[test]
fn fine_grid_stability_limit_is_fast() -> Result<(), FmError> {
    // Debug builds are some 30 times slower: a smaller grid there.
    let n = if cfg!(debug_assertions) {
        2_000
    } else {
        20_000
    };
    let beam = Beam::new(&Plant::paper(), n, FD)?;
    // Its time is measured by `cargo bench --bench eigen`, not asserted here.
    let dt_max = CentralDifference::dt_max(&beam)?;
    // The interior stencil's symbol bounds omega_max^2 by 16 EI / (rho h^4)
    // up to the boundary rows; the value is within a few percent of it.
    let p = &beam.plant;
    let symbol = (16.0 * p.ei / (p.rho * beam.h.powi(4))).sqrt();
    assert!(
        (2.0 / dt_max / symbol - 1.0).abs() < 0.05,
        "{} vs {symbol}",
        2.0 / dt_max
    );
    assert!(CentralDifference::new(&beam, 0.999 * dt_max).is_ok());
    assert!(matches!(
        CentralDifference::new(&beam, dt_max),
        Err(FmError::UnstableStep { .. })
    ));
    Ok(())
}

/// The count limit of a large grid names count and n_nodes and the range.
#[test]
fn count_limit_on_a_large_grid_is_explained() {
    let n = 200_000;
    let max_basis = modes::MAX_LANCZOS_VALUES / n;
    let too_many = max_basis / 2 + 1;
    let e = modes::natural_frequencies(&Plant::paper(), n, FD, too_many, false).unwrap_err();
    let msg = e.to_string();
    assert!(msg.contains("`count`"), "{msg}");
    assert!(msg.contains(&format!("<= {}", max_basis / 2)), "{msg}");
    assert!(msg.contains("n_nodes = 200000"), "{msg}");
}
