//! Natural frequencies of the discretised, undamped link.
//!
//! Two solvers of the generalised problem K x = omega^2 M x (M the bordered
//! mass, K the stiffness; the hub row and column dropped for a clamped hub):
//!
//! - **Iterative, banded** ([`lanczos`]): the flexible modes are those of the
//!   pencil (K_b, S) on the beam unknowns, S = M_b - m_z m_z^T / J the Schur
//!   complement of the hub (S = M_b for a clamped hub). The largest
//!   eigenvalue comes from Lanczos on S^{-1} K_b, then certified and
//!   narrowed by inertia tests (LDL^T of sigma M - K); the lowest ones from
//!   shift-invert Lanczos on K_b^{-1} S. O(N) memory and work per iteration.
//! - **Dense** ([`dense_omega_squared`]): R^{-1} K R^{-T} with the Cholesky
//!   factor M = R R^T, solved by nalgebra's symmetric eigen-solver, O(N^3).
//!   Faster for the lowest modes on small grids (below
//!   [`DENSE_MAX_UNKNOWNS`]), and the reference the tests compare with.

pub mod lanczos;

use nalgebra::{DMatrix, SymmetricEigen};

use crate::beam::{Beam, Discretization};
use crate::error::{FmError, FmResult};
use crate::plant::Plant;

/// Eigenvalues omega^2 of the grid, ascending, by the dense solve. With a free
/// hub the first is the rigid-body mode (0 up to rounding). O(N^2) memory and
/// O(N^3) time: for tests, benchmarks and small grids.
pub fn dense_omega_squared(beam: &Beam, clamped_hub: bool) -> FmResult<Vec<f64>> {
    let (mut m, mut k) = beam.dense_mass_stiffness();
    if clamped_hub {
        let n = beam.ndof;
        m = m.view((0, 0), (n, n)).into_owned();
        k = k.view((0, 0), (n, n)).into_owned();
    }
    let chol = m.cholesky().ok_or_else(|| {
        FmError::invalid(
            "n_nodes",
            beam.n,
            "the mass matrix is not positive definite",
        )
    })?;
    // R^{-1} K R^{-T} with R the lower Cholesky factor.
    let r = chol.l();
    let x = r
        .solve_lower_triangular(&k)
        .ok_or_else(|| FmError::invalid("n_nodes", beam.n, "singular mass factor"))?;
    let b = r
        .solve_lower_triangular(&x.transpose())
        .ok_or_else(|| FmError::invalid("n_nodes", beam.n, "singular mass factor"))?;
    let b = DMatrix::from_fn(b.nrows(), b.ncols(), |i, j| 0.5 * (b[(i, j)] + b[(j, i)]));
    let mut ev: Vec<f64> = SymmetricEigen::new(b).eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| a.total_cmp(b));
    Ok(ev)
}

/// Bounds `(lo, hi)` on the largest natural frequency omega_max (rad/s) of the
/// grid with the hub free, without a dense matrix (see [`omega_max`]).
///
/// Guarantee: omega_max^2 >= lo^2 because lo^2 is a Lanczos Ritz value (a
/// Rayleigh quotient of the pencil) or a shift at which sigma M - K was found
/// indefinite; omega_max^2 <= hi^2 because the banded LDL^T of
/// hi^2 M - K (hub border eliminated by its Schur complement) has only
/// positive pivots, so by Sylvester's law of inertia no eigenvalue lies above
/// hi^2. hi^2 - lo^2 <= [`lanczos::LAMBDA_MAX_RTOL`] hi^2, so
/// hi / omega_max - 1 <= 5e-11. Both statements hold up to rounding: the
/// LDL^T of a positive definite matrix is backward stable, so the certificate
/// is exact for a matrix within a few (bandwidth + 1) units of roundoff of
/// hi^2 M - K, entry by entry relative to the factors.
pub fn omega_max_bounds(beam: &Beam) -> FmResult<(f64, f64)> {
    let pencil = lanczos::Pencil::new(beam, false)?;
    let (lo, hi) = lanczos::lambda_max(&pencil)?;
    Ok((lo.sqrt(), hi.sqrt()))
}

/// Largest natural frequency of the grid (rad/s), with the hub free: the
/// certified upper bound of [`omega_max_bounds`], never below the true
/// omega_max (up to rounding) and above it by at most 5e-11 relative, so the
/// explicit scheme's limit 2 / omega_max computed from it is conservative.
/// Any grid up to [`crate::beam::MAX_NODES`]: O(N) memory, a few hundred
/// O(N) Lanczos steps and a few dozen banded factorisations.
pub fn omega_max(beam: &Beam) -> FmResult<f64> {
    Ok(omega_max_bounds(beam)?.1)
}

/// Systems with at most this many unknowns (beam unknowns + hub) take the
/// dense path in [`natural_frequencies`]: measured faster there than the
/// shift-invert Lanczos for 5 modes (16 unknowns: 0.015 ms dense, 0.024 ms
/// Lanczos; 32: 0.067 and 0.029 ms; benches/README.md).
pub const DENSE_MAX_UNKNOWNS: usize = 24;

/// Values (vectors times unknowns) the Lanczos basis of
/// [`natural_frequencies`] may hold on a large grid: 2^26 f64, 512 MiB.
/// The basis has at most `MAX_LANCZOS_VALUES / unknowns` vectors, and `count`
/// at most half of that (or every mode, when the basis can hold the whole space).
pub const MAX_LANCZOS_VALUES: usize = 1 << 26;

/// The first `count` flexible-mode angular frequencies (rad/s), ascending, of
/// the discretised undamped model with `n` grid intervals. The rigid-body mode
/// of the free hub is excluded.
///
/// Small systems (at most [`DENSE_MAX_UNKNOWNS`]) are solved densely; larger
/// ones by shift-invert Lanczos on the banded pencil, which stops when every
/// returned omega^2 has a residual bound below
/// [`lanczos::MODE_RTOL`] of itself (an interval that holds an eigenvalue of
/// the grid), and then checks by an inertia count (negative pivots of the
/// banded LDL^T of K - sigma M) that no mode below the last one returned was
/// skipped. Any grid up to [`crate::beam::MAX_NODES`]; on grids whose
/// basis cannot hold every vector (more than 8192 unknowns), `count` is
/// limited by [`MAX_LANCZOS_VALUES`].
///
/// Rounding, whatever the solver: the assembled K_b has a condition that
/// grows like N^4, and floating point fixes omega_i^2 only to about
/// eps omega_max^2 / omega_i^2 relative (the dense solve's error, and the
/// content of the operators themselves): 5e-6 on omega_1 at 1000
/// finite-difference intervals (the dense and iterative solves differ by
/// that much there), 1e-4 at 2000, no digits at 20000. Where K_b's LDL^T
/// meets a non-positive pivot the call fails naming `n_nodes`.
pub fn natural_frequencies(
    plant: &Plant,
    n: usize,
    kind: Discretization,
    count: usize,
    clamped_hub: bool,
) -> FmResult<Vec<f64>> {
    let beam = Beam::new(plant, n, kind)?;
    let modes = beam.ndof;
    if count == 0 || count > modes {
        return Err(FmError::invalid(
            "count",
            count,
            format!("must be between 1 and {modes} for this grid"),
        ));
    }
    if beam.ndof < DENSE_MAX_UNKNOWNS {
        let ev = dense_omega_squared(&beam, clamped_hub)?;
        let flexible = if clamped_hub { &ev[..] } else { &ev[1..] };
        return Ok(flexible[..count]
            .iter()
            .map(|l| l.max(0.0).sqrt())
            .collect());
    }
    let max_basis = (MAX_LANCZOS_VALUES / modes).min(modes);
    let max_count = if max_basis == modes {
        modes
    } else {
        max_basis / 2
    };
    if count > max_count {
        let n_max = MAX_LANCZOS_VALUES / (2 * count * beam.per_node());
        return Err(FmError::invalid(
            "count",
            count,
            format!(
                "must be <= {max_count} on a grid of n_nodes = {n} ({modes} unknowns): \
                 the Lanczos basis holds at most {MAX_LANCZOS_VALUES} values; \
                 for {count} modes use n_nodes <= {n_max}"
            ),
        ));
    }
    iterative_frequencies(&beam, count, clamped_hub, max_basis)
}

/// The first `count` flexible-mode frequencies (rad/s) of a grid by
/// shift-invert Lanczos with at most `max_basis` vectors, whatever the grid's
/// size (the iterative path of [`natural_frequencies`], for benchmarks).
pub fn iterative_frequencies(
    beam: &Beam,
    count: usize,
    clamped_hub: bool,
    max_basis: usize,
) -> FmResult<Vec<f64>> {
    let pencil = lanczos::Pencil::new(beam, clamped_hub)?;
    let ev = lanczos::lowest(&pencil, count, max_basis)?;
    Ok(ev.iter().map(|l| l.max(0.0).sqrt()).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_hub_has_one_rigid_mode() {
        for kind in [Discretization::FiniteDifference, Discretization::Hermite] {
            let beam = Beam::new(&Plant::paper(), 20, kind).unwrap();
            let ev = dense_omega_squared(&beam, false).unwrap();
            // Rigid mode: zero up to rounding relative to the spectrum's scale.
            assert!(ev[0].abs() < 1e-9 * ev[ev.len() - 1]);
            assert!(ev[1] > 100.0);
        }
    }

    #[test]
    fn count_is_validated() {
        let fd = Discretization::FiniteDifference;
        let e = natural_frequencies(&Plant::paper(), 10, fd, 0, false).unwrap_err();
        assert!(e.to_string().contains("count"));
        assert!(natural_frequencies(&Plant::paper(), 10, fd, 11, false).is_err());
        assert_eq!(
            natural_frequencies(&Plant::paper(), 10, fd, 10, false)
                .unwrap()
                .len(),
            10
        );
        let herm = natural_frequencies(&Plant::paper(), 10, Discretization::Hermite, 20, false);
        assert_eq!(herm.unwrap().len(), 20);
    }

    /// Hermite elements converge at fourth order: the first frequency's change
    /// under halving shrinks by about 16 (FD: 4).
    #[test]
    fn hermite_frequencies_converge_at_fourth_order() {
        let p = Plant::paper();
        let w = |n| natural_frequencies(&p, n, Discretization::Hermite, 1, false).unwrap()[0];
        let (a, b, c) = (w(4), w(8), w(16));
        let ratio = (a - b) / (b - c);
        assert!((ratio - 16.0).abs() < 1.0, "ratio {ratio}");
    }
}
