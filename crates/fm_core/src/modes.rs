//! Natural frequencies of the discretised, undamped link.
//!
//! In kappa = alpha + z theta coordinates the mass is diagonal, diag(m_j, I),
//! and the stiffness becomes P^T K P with alpha = kappa - z theta. The
//! generalised problem K x = omega^2 M x is then a standard symmetric one after
//! scaling by M^{-1/2}; it is solved densely (setup cost only, O(N^3)).

use nalgebra::{DMatrix, SymmetricEigen};

use crate::beam::Beam;
use crate::error::{FmError, FmResult};
use crate::plant::Plant;

/// Eigenvalues omega^2 of the grid, ascending. With a free hub the first is
/// the rigid-body mode (0 up to rounding).
fn omega_squared(beam: &Beam, clamped_hub: bool) -> Vec<f64> {
    let n = beam.n;
    let k = beam.k.to_dense();
    let rho = beam.plant.rho;
    let msqrt_inv: Vec<f64> = beam.w.iter().map(|w| 1.0 / (rho * w).sqrt()).collect();
    let b = if clamped_hub {
        DMatrix::from_fn(n, n, |i, j| k[(i, j)] * msqrt_inv[i] * msqrt_inv[j])
    } else {
        // P^T K P = [[K, -K z], [-z^T K, z^T K z]].
        let z = nalgebra::DVector::from_column_slice(&beam.z);
        let kz = &k * &z;
        let zkz = z.dot(&kz);
        let ih = 1.0 / beam.plant.hub_inertia.sqrt();
        DMatrix::from_fn(n + 1, n + 1, |i, j| match (i < n, j < n) {
            (true, true) => k[(i, j)] * msqrt_inv[i] * msqrt_inv[j],
            (true, false) => -kz[i] * msqrt_inv[i] * ih,
            (false, true) => -kz[j] * msqrt_inv[j] * ih,
            (false, false) => zkz * ih * ih,
        })
    };
    let mut ev: Vec<f64> = SymmetricEigen::new(b).eigenvalues.iter().copied().collect();
    ev.sort_by(|a, b| a.total_cmp(b));
    ev
}

/// Largest natural frequency of the grid (rad/s), with the hub free.
pub fn omega_max(beam: &Beam) -> FmResult<f64> {
    check_eigen_size(beam.n)?;
    let ev = omega_squared(beam, false);
    match ev.last() {
        Some(&l) if l > 0.0 && l.is_finite() => Ok(l.sqrt()),
        _ => Err(FmError::invalid(
            "n_nodes",
            beam.n,
            "no positive eigenvalue found",
        )),
    }
}

/// Size above which the dense eigen-solve is refused (memory O(N^2), time O(N^3):
/// about 5 s at this size). The explicit scheme needs it for its stability
/// limit, which at such grids is below 1e-9 s anyway.
pub const MAX_EIGEN_NODES: usize = 2000;

fn check_eigen_size(n: usize) -> FmResult<()> {
    if n > MAX_EIGEN_NODES {
        return Err(FmError::invalid(
            "n_nodes",
            n,
            format!(
                "must be <= {MAX_EIGEN_NODES} for the dense eigenvalue solve \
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
    count: usize,
    clamped_hub: bool,
) -> FmResult<Vec<f64>> {
    check_eigen_size(n)?;
    let beam = Beam::new(plant, n)?;
    let ev = omega_squared(&beam, clamped_hub);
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
        let beam = Beam::new(&Plant::paper(), 20).unwrap();
        let ev = omega_squared(&beam, false);
        // Rigid mode: zero up to rounding relative to the spectrum's scale.
        assert!(ev[0].abs() < 1e-9 * ev[ev.len() - 1]);
        assert!(ev[1] > 100.0);
    }

    #[test]
    fn count_is_validated() {
        let e = natural_frequencies(&Plant::paper(), 10, 0, false).unwrap_err();
        assert!(e.to_string().contains("count"));
        assert!(natural_frequencies(&Plant::paper(), 10, 11, false).is_err());
        assert_eq!(
            natural_frequencies(&Plant::paper(), 10, 10, false)
                .unwrap()
                .len(),
            10
        );
    }
}
