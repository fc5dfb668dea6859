//! Spatial discretisation of the link: finite differences on z_i = i h,
//! i = 0..N, h = L/N.
//!
//! Unknowns are alpha_1..alpha_N (alpha_0 = 0 is the clamp) and the hub angle
//! theta. The operators are derived from the discrete energy
//!
//! ```text
//! E_h = 1/2 sum_j m_j (alpha_t,j + z_j theta_t)^2 + 1/2 I theta_t^2
//!     + 1/2 EI sum_{i=0}^{N-1} w_i (d2 alpha_i)^2 + 1/2 T sum_{i=0}^{N-1} (alpha_{i+1} - alpha_i)^2 / h
//! ```
//!
//! with d2 the central second difference, the ghost nodes eliminated by the
//! boundary conditions (alpha_{-1} = alpha_1 from alpha_z(0) = 0; d2 alpha_N = 0
//! from alpha_zz(L) = 0) and trapezoidal weights w_0 = h/2, w_i = h, w_N = h/2,
//! m_j = rho w_j. In the interior this is the classical five-point stencil of
//! EI alpha'''' - T alpha''; the modified rows next to the clamp (7, -4, 1) and the
//! tip (5, -2 / 1, -2, 1 with half mass) are the ghost-node rows, and the shear
//! condition T alpha_z(L) = EI alpha_zzz(L) is the natural condition of this
//! energy. Because the stiffness is symmetric and the mass positive, the
//! semi-discrete system conserves E_h exactly when c = 0, F = 0 and tau = 0, and
//! its power balance mirrors the continuum's
//! dE/dt = theta_t tau - c Int kappa_t^2 + Int kappa_t F.
//!
//! The hub equation of the paper, I theta_tt - EI alpha_zz(0) - T alpha(L) = tau,
//! is the theta row of the Lagrangian system minus the z-weighted sum of the beam
//! rows; the Lagrangian form keeps the mass matrix symmetric (a banded block
//! bordered by one dense row and column, the rho z theta_tt coupling).

pub mod banded;

use banded::SymBand5;

use crate::error::{FmError, FmResult};
use crate::plant::Plant;

/// Smallest admissible number of grid intervals.
pub const MIN_NODES: usize = 4;

/// Grid and semi-discrete operators of one link.
#[derive(Debug, Clone, PartialEq)]
pub struct Beam {
    pub plant: Plant,
    /// Number of intervals N; there are N unknown deflections.
    pub n: usize,
    pub h: f64,
    /// z_j of the unknowns (nodes 1..N).
    pub z: Vec<f64>,
    /// Quadrature weights w_j of the unknowns (h, ..., h, h/2).
    pub w: Vec<f64>,
    /// Stiffness of the beam block (the theta column of K is zero).
    pub k: SymBand5,
    /// sum_j w_j z_j and sum_j w_j z_j^2.
    pub wz: f64,
    pub wzz: f64,
}

impl Beam {
    pub fn new(plant: &Plant, n: usize) -> FmResult<Self> {
        plant.validate("plant")?;
        if n < MIN_NODES {
            return Err(FmError::invalid(
                "n_nodes",
                n,
                format!("must be >= {MIN_NODES}"),
            ));
        }
        if n > 1_000_000 {
            return Err(FmError::invalid("n_nodes", n, "must be <= 1000000"));
        }
        let h = plant.length / n as f64;
        let z: Vec<f64> = (1..=n).map(|i| i as f64 * h).collect();
        let mut w = vec![h; n];
        w[n - 1] = 0.5 * h;
        let k = stiffness(plant, n, h);
        let wz = w.iter().zip(&z).map(|(w, z)| w * z).sum();
        let wzz = w.iter().zip(&z).map(|(w, z)| w * z * z).sum();
        Ok(Beam {
            plant: *plant,
            n,
            h,
            z,
            w,
            k,
            wz,
            wzz,
        })
    }

    /// Node coordinates z_0..z_N (including the hub node).
    pub fn nodes(&self) -> Vec<f64> {
        std::iter::once(0.0).chain(self.z.iter().copied()).collect()
    }

    /// Total energy E_h of a state (see the module docs).
    pub fn energy(&self, alpha: &[f64], theta_dot: f64, alpha_dot: &[f64]) -> f64 {
        let p = &self.plant;
        let mut kin = 0.0;
        for j in 0..self.n {
            let kt = alpha_dot[j] + self.z[j] * theta_dot;
            kin += self.w[j] * kt * kt;
        }
        0.5 * p.rho * kin + 0.5 * p.hub_inertia * theta_dot * theta_dot + 0.5 * self.k.quad(alpha)
    }

    /// Dense mass and stiffness of the full system (alpha_1..alpha_N, theta),
    /// for eigenvalue problems and tests.
    pub fn dense_mass_stiffness(&self) -> (nalgebra::DMatrix<f64>, nalgebra::DMatrix<f64>) {
        let n = self.n;
        let rho = self.plant.rho;
        let mut m = nalgebra::DMatrix::zeros(n + 1, n + 1);
        for j in 0..n {
            m[(j, j)] = rho * self.w[j];
            m[(j, n)] = rho * self.w[j] * self.z[j];
            m[(n, j)] = m[(j, n)];
        }
        m[(n, n)] = self.plant.hub_inertia + rho * self.wzz;
        let mut k = nalgebra::DMatrix::zeros(n + 1, n + 1);
        k.view_mut((0, 0), (n, n)).copy_from(&self.k.to_dense());
        (m, k)
    }
}

/// Stiffness K = EI D^T W D + (T/h) G^T G, assembled term by term from the
/// discrete energy so that every boundary row follows from the same rule.
fn stiffness(p: &Plant, n: usize, h: f64) -> SymBand5 {
    let mut k = SymBand5::zeros(n);
    // Unknown index of node i (node 0 is clamped and carries no unknown).
    let idx = |i: usize| i.checked_sub(1);
    let add_square = |k: &mut SymBand5, terms: &[(usize, f64)], weight: f64| {
        for &(a, ca) in terms {
            for &(b, cb) in terms {
                // Each unordered pair is stored once in the symmetric band.
                if let (Some(a), Some(b)) = (idx(a), idx(b)) {
                    if a <= b {
                        k.add(a, b, weight * ca * cb);
                    }
                }
            }
        }
    };
    let ebend = p.ei / h.powi(3); // EI w_i / h^4 with w_i = h
    for i in 0..n {
        // d2 alpha_i h^2 over nodes, ghosts eliminated: alpha_{-1} = alpha_1.
        if i == 0 {
            add_square(&mut k, &[(1, 2.0)], 0.5 * ebend);
        } else {
            add_square(&mut k, &[(i + 1, 1.0), (i, -2.0), (i - 1, 1.0)], ebend);
        }
        // Tension over interval (i, i+1).
        add_square(&mut k, &[(i + 1, 1.0), (i, -1.0)], p.tension / h);
    }
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interior_rows_are_the_five_point_stencil() {
        let p = Plant {
            tension: 0.0,
            ..Plant::paper()
        };
        let b = Beam::new(&p, 10).unwrap();
        let s = p.ei / b.h.powi(3);
        // Row of node 5 (unknown 4): 1 -4 6 -4 1 times EI/h^3 (EI/h^4 times w = h).
        assert!((b.k.d0[4] / s - 6.0).abs() < 1e-12);
        assert!((b.k.d1[4] / s + 4.0).abs() < 1e-12);
        assert!((b.k.d2[4] / s - 1.0).abs() < 1e-12);
        // Clamp row (node 1): 7 -4 1.
        assert!((b.k.d0[0] / s - 7.0).abs() < 1e-12);
        // Tip rows: node N-1 has 5 on the diagonal and -2 to the tip; node N has 1.
        assert!((b.k.d0[8] / s - 5.0).abs() < 1e-12);
        assert!((b.k.d1[8] / s + 2.0).abs() < 1e-12);
        assert!((b.k.d0[9] / s - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_grid_and_plant() {
        let p = Plant::paper();
        let e = Beam::new(&p, 3).unwrap_err();
        assert!(e.to_string().contains("n_nodes"));
        let bad = Plant { ei: -1.0, ..p };
        assert!(Beam::new(&bad, 10)
            .unwrap_err()
            .to_string()
            .contains("plant.EI"));
        let nan = Plant { c: f64::NAN, ..p };
        assert!(Beam::new(&nan, 10)
            .unwrap_err()
            .to_string()
            .contains("plant.c"));
    }
}
