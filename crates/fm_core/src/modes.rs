//! Natural frequencies of the discretised, undamped link.
//!
//! The generalised problem K x = omega^2 M x (M the bordered mass, K the
//! stiffness; the hub row and column dropped for a clamped hub) is reduced to
//! a standard symmetric one with the Cholesky factor M = R R^T,
//! R^{-1} K R^{-T}, and solved densely (setup cost only, O(N^3)).

use nalgebra::{DMatrix, SymmetricEigen};

use crate::beam::{Beam, Discretization};
use crate::error::{FmError, FmResult};
use crate::plant::Plant;

/// Eigenvalues omega^2 of the grid, ascending. With a free hub the first is
/// the rigid-body mode (0 up to rounding).
fn omega_squared(beam: &Beam, clamped_hub: bool) -> FmResult<Vec<f64>> {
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

/// Largest natural frequency of the grid (rad/s), with the hub free.
pub fn omega_max(beam: &Beam) -> FmResult<f64> {
    check_eigen_size(beam)?;
    let ev = omega_squared(beam, false)?;
    match ev.last() {
        Some(&l) if l > 0.0 && l.is_finite() => Ok(l.sqrt()),
        _ => Err(FmError::invalid(
            "n_nodes",
            beam.n,
            "no positive eigenvalue found",
        )),
    }
}

/// Number of unknowns above which the dense eigen-solve is refused (memory O(N^2), time O(N^3):
/// about 5 s at this size). The explicit scheme needs it for its stability
/// limit, which at such grids is below 1e-9 s anyway.
pub const MAX_EIGEN_NODES: usize = 2000;

fn check_eigen_size(beam: &Beam) -> FmResult<()> {
    let max = MAX_EIGEN_NODES / beam.per_node();
    if beam.n > max {
        return Err(FmError::invalid(
            "n_nodes",
            beam.n,
            format!(
                "must be <= {max} for the dense eigenvalue solve \
                 (natural frequencies, explicit stability limit)"
            ),
        ));
    }
    Ok(())
}

/// The first `count` flexible-mode angular frequencies (rad/s), ascending, of
/// the discretised undamped model with `n` grid intervals. The rigid-body mode
/// of the free hub is excluded.
pub fn natural_frequencies(
    plant: &Plant,
    n: usize,
    kind: Discretization,
    count: usize,
    clamped_hub: bool,
) -> FmResult<Vec<f64>> {
    let beam = Beam::new(plant, n, kind)?;
    check_eigen_size(&beam)?;
    let ev = omega_squared(&beam, clamped_hub)?;
    let flexible = if clamped_hub { &ev[..] } else { &ev[1..] };
    if count == 0 || count > flexible.len() {
        return Err(FmError::invalid(
            "count",
            count,
            format!("must be between 1 and {} for this grid", flexible.len()),
        ));
    }
    Ok(flexible[..count]
        .iter()
        .map(|l| l.max(0.0).sqrt())
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_hub_has_one_rigid_mode() {
        for kind in [Discretization::FiniteDifference, Discretization::Hermite] {
            let beam = Beam::new(&Plant::paper(), 20, kind).unwrap();
            let ev = omega_squared(&beam, false).unwrap();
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
