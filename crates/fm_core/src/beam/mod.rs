//! Spatial discretisation of the link on the nodes z_i = i h, i = 0..N,
//! h = L/N, into the semi-discrete system
//!
//! ```text
//! M [q; theta]'' + C [q; theta]' + K [q; theta] = [g(t); tau + g_theta(t)]
//! M = [[M_b, m_z], [m_z^T, I + m_zz]],  K = [[K_b, 0], [0, 0]],
//! C = (c/rho) [[M_b, m_z], [m_z^T, m_zz]],
//! ```
//!
//! derived from the energy of the link,
//!
//! ```text
//! E = 1/2 rho Int (alpha_t + z theta_t)^2 + 1/2 I theta_t^2
//!   + 1/2 EI Int alpha_zz^2 + 1/2 T Int alpha_z^2,
//! ```
//!
//! discretised in one of two ways ([`Discretization`]):
//!
//! - **Finite differences** (`q` = deflections of nodes 1..N): kinetic energy
//!   with trapezoidal weights (h, ..., h, h/2), curvature energy with the
//!   central second difference and ghost nodes eliminated by the boundary
//!   conditions (alpha_{-1} = alpha_1 from alpha_z(0) = 0; zero curvature at the
//!   tip), tension energy on the intervals. In the interior this is the
//!   classical five-point stencil; the modified rows next to the clamp
//!   (7, -4, 1) and the tip (5, -2 / 1, -2, 1 with half mass) are the ghost-node
//!   rows. M_b is diagonal; K_b pentadiagonal. Second order in h.
//! - **Hermite cubic elements** (`q` = deflection and slope of nodes 1..N,
//!   interleaved): the energy evaluated exactly on the C^1 piecewise-cubic
//!   interpolant of the nodal values and slopes, i.e. the standard beam
//!   element stiffness, tension (geometric) stiffness and consistent mass.
//!   M_b and K_b have half-bandwidth 3. Natural frequencies converge at fourth
//!   order in h.
//!
//! In both the clamp (alpha = alpha_z = 0 at z = 0) is imposed by dropping its
//! unknowns, and the tip conditions (zero moment, T alpha_z = EI alpha_zzz) are
//! the natural conditions of the energy. Because K and M are symmetric and M
//! positive definite, the semi-discrete system conserves its energy exactly
//! when c = 0, F = 0 and tau = 0, and its power balance mirrors the
//! continuum's dE/dt = theta_t tau - c Int kappa_t^2 + Int kappa_t F.
//!
//! The hub equation of the paper, I theta_tt - EI alpha_zz(0) - T alpha(L) = tau,
//! is the theta row of the Lagrangian system minus the z-weighted sum of the beam
//! rows; the Lagrangian form keeps the mass matrix symmetric (a banded block
//! bordered by one dense row and column, the rho z theta_tt coupling).
//!
//! The disturbance F is given at the nodes; its generalised forces are the
//! work-consistent loads g_j = Int F N_j (and g_theta = Int z F) of its
//! piecewise-linear interpolant (finite differences: g_j = w_j F_j, the
//! trapezoidal rule).

pub mod banded;

use banded::SymBand;
use serde::{Deserialize, Serialize};

use crate::error::{FmError, FmResult};
use crate::plant::Plant;

/// Smallest admissible number of grid intervals.
pub const MIN_NODES: usize = 4;
/// Largest admissible number of grid intervals.
pub const MAX_NODES: usize = 1_000_000;

/// Whether `n` grid intervals are within [`MIN_NODES`, `MAX_NODES`]: the
/// check that comes before anything of the grid's size is allocated.
pub fn check_nodes(n: usize) -> FmResult<()> {
    if n < MIN_NODES {
        return Err(FmError::invalid(
            "n_nodes",
            n,
            format!("must be >= {MIN_NODES}"),
        ));
    }
    if n > MAX_NODES {
        return Err(FmError::invalid(
            "n_nodes",
            n,
            format!("must be <= {MAX_NODES}"),
        ));
    }
    Ok(())
}

/// Node coordinates z_i = i L / N, i = 0..N, with z_N = L exactly (numpy's
/// `linspace`, to the bit).
pub fn grid(n: usize, length: f64) -> Vec<f64> {
    let h = length / n as f64;
    (0..=n)
        .map(|i| if i == n { length } else { i as f64 * h })
        .collect()
}

/// The names of the discretisations, as configs write them.
pub const DISCRETIZATIONS: &[&str] = &["finite_difference", "hermite"];

impl crate::schema::Checked for Discretization {
    fn check(&self, _: &str, _: &crate::schema::Rule) -> FmResult<()> {
        Ok(())
    }
}

/// How the beam is discretised in space (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Discretization {
    /// Second-order finite differences, one unknown (the deflection) per node.
    FiniteDifference,
    /// Hermite cubic elements, two unknowns (deflection, slope) per node; the
    /// default (fourth order: 16 elements beat 256 finite-difference nodes).
    #[default]
    Hermite,
}

/// See [`Beam::step_key`].
pub type StepKey = ([u64; 7], usize, Discretization, u64);

/// Grid and semi-discrete operators of one link.
#[derive(Debug, Clone, PartialEq)]
pub struct Beam {
    pub plant: Plant,
    pub kind: Discretization,
    /// Number of intervals N.
    pub n: usize,
    pub h: f64,
    /// Number of beam unknowns (N, or 2N for Hermite elements).
    pub ndof: usize,
    /// Stiffness of the beam block K_b (the theta column of K is zero).
    pub k: SymBand,
    /// Mass of the beam block M_b (rho included).
    pub m: SymBand,
    /// Coupling column m_z = rho Int z N_j of the mass.
    pub mz: Vec<f64>,
    /// rho Int z^2 (the rigid arm's inertia about the hub, as discretised).
    pub mzz: f64,
}

impl Beam {
    pub fn new(plant: &Plant, n: usize, kind: Discretization) -> FmResult<Self> {
        plant.validate("plant")?;
        check_nodes(n)?;
        let h = plant.length / n as f64;
        let (k, m, mz, mzz) = match kind {
            Discretization::FiniteDifference => finite_difference(plant, n, h),
            Discretization::Hermite => hermite(plant, n, h),
        };
        Ok(Beam {
            plant: *plant,
            kind,
            n,
            h,
            ndof: mz.len(),
            k,
            m,
            mz,
            mzz,
        })
    }

    /// Unknowns per node (1 or 2); the deflection of node i (1..N) is unknown
    /// `(i - 1) * per_node`.
    pub fn per_node(&self) -> usize {
        match self.kind {
            Discretization::FiniteDifference => 1,
            Discretization::Hermite => 2,
        }
    }

    /// Node coordinates z_0..z_N (including the hub node).
    pub fn nodes(&self) -> Vec<f64> {
        (0..=self.n).map(|i| i as f64 * self.h).collect()
    }

    /// Tip deflection alpha(L) of the unknowns `q`.
    pub fn tip(&self, q: &[f64]) -> f64 {
        q[(self.n - 1) * self.per_node()]
    }

    /// Appends the nodal deflections alpha(z_0..z_N) of `q` to `out`.
    pub fn push_profile(&self, q: &[f64], out: &mut Vec<f64>) {
        out.push(0.0);
        out.extend(q.iter().step_by(self.per_node()));
    }

    /// The unknowns of a nodal deflection field (N+1 values, z_0..z_N) and, for
    /// Hermite elements, its nodal slopes (`slopes`, N+1 values, or estimated
    /// from the deflections by second-order differences when `None`).
    pub fn unknowns(&self, nodal: &[f64], slopes: Option<&[f64]>) -> Vec<f64> {
        match self.kind {
            Discretization::FiniteDifference => nodal[1..].to_vec(),
            Discretization::Hermite => {
                let est;
                let s = match slopes {
                    Some(s) => s,
                    None => {
                        est = difference_slopes(nodal, self.h);
                        &est
                    }
                };
                (1..=self.n).flat_map(|i| [nodal[i], s[i]]).collect()
            }
        }
    }

    /// Total energy of a state (see the module docs).
    pub fn energy(&self, q: &[f64], theta_dot: f64, q_dot: &[f64]) -> f64 {
        0.5 * (self.kappa_quad(q_dot, theta_dot) + self.plant.hub_inertia * theta_dot * theta_dot)
            + 0.5 * self.k.quad(q)
    }

    /// rho Int kappa_t^2 of the velocity (q_dot, theta_dot): the beam part of
    /// the kinetic energy quadratic form, [q_dot; theta_dot]^T [[M_b, m_z],
    /// [m_z^T, m_zz]] [q_dot; theta_dot].
    pub fn kappa_quad(&self, q_dot: &[f64], theta_dot: f64) -> f64 {
        let cross: f64 = self.mz.iter().zip(q_dot).map(|(m, v)| m * v).sum();
        self.m.quad(q_dot) + 2.0 * theta_dot * cross + self.mzz * theta_dot * theta_dot
    }

    /// Generalised forces of a nodal disturbance: writes g (one per unknown)
    /// and returns g_theta = Int z F. `f` holds F at the nodes z_0..z_N.
    pub fn load(&self, f: &[f64], g: &mut [f64]) -> f64 {
        let h = self.h;
        match self.kind {
            Discretization::FiniteDifference => {
                let mut gt = 0.0;
                for j in 0..self.n {
                    let w = if j + 1 == self.n { 0.5 * h } else { h };
                    g[j] = w * f[j + 1];
                    gt += (j + 1) as f64 * h * g[j];
                }
                gt
            }
            Discretization::Hermite => {
                // Element e spans nodes e, e+1; F linear between F_a and F_b.
                // Int N_k (1-xi) and Int N_k xi over the element give the
                // coefficients below (N_1..N_4: w_e, s_e, w_e+1, s_e+1). Element
                // e writes its right node first and adds to its left one.
                let (c7, c3) = (7.0 / 20.0 * h, 3.0 / 20.0 * h);
                let (c20, c30) = (h * h / 20.0, h * h / 30.0);
                let mut gt = 0.0;
                for e in 0..self.n {
                    let (fa, fb) = (f[e], f[e + 1]);
                    let ze = e as f64 * h;
                    let right = &mut g[2 * e..2 * e + 2];
                    right[0] = c3 * fa + c7 * fb;
                    right[1] = -(c30 * fa + c20 * fb);
                    if e > 0 {
                        let left = &mut g[2 * e - 2..2 * e];
                        left[0] += c7 * fa + c3 * fb;
                        left[1] += c20 * fa + c30 * fb;
                    }
                    gt += h * (ze * 0.5 * (fa + fb) + h * (fa / 6.0 + fb / 3.0));
                }
                gt
            }
        }
    }

    /// Dense mass and stiffness of the full system (q, theta), for eigenvalue
    /// problems and tests.
    pub fn dense_mass_stiffness(&self) -> (nalgebra::DMatrix<f64>, nalgebra::DMatrix<f64>) {
        let n = self.ndof;
        let mut m = nalgebra::DMatrix::zeros(n + 1, n + 1);
        m.view_mut((0, 0), (n, n)).copy_from(&self.m.to_dense());
        for j in 0..n {
            m[(j, n)] = self.mz[j];
            m[(n, j)] = self.mz[j];
        }
        m[(n, n)] = self.plant.hub_inertia + self.mzz;
        let mut k = nalgebra::DMatrix::zeros(n + 1, n + 1);
        k.view_mut((0, 0), (n, n)).copy_from(&self.k.to_dense());
        (m, k)
    }

    /// What identifies the operators of a step of `dt` on this beam, bit
    /// for bit: the plant's parameters, the grid and dt (the key of the
    /// caches of stepping operators).
    pub fn step_key(&self, dt: f64) -> StepKey {
        let p = &self.plant;
        (
            [
                p.length,
                p.ei,
                p.tension,
                p.hub_inertia,
                p.c,
                p.rho,
                p.damped_hub(),
            ]
            .map(f64::to_bits),
            self.n,
            self.kind,
            dt.to_bits(),
        )
    }

    /// The Cholesky factor of the dense mass `m`
    /// ([`Beam::dense_mass_stiffness`]); an error naming `n_nodes` if it is
    /// not positive definite.
    pub fn mass_cholesky(
        &self,
        m: &nalgebra::DMatrix<f64>,
    ) -> crate::FmResult<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
        m.clone().cholesky().ok_or_else(|| {
            crate::FmError::invalid(
                "n_nodes",
                self.n,
                "the mass matrix is not positive definite",
            )
        })
    }

    /// Dense damping of the full system (q, theta) given its dense mass `m`
    /// ([`Beam::dense_mass_stiffness`]): C = (c/rho) times the beam part of
    /// M (the hub's own inertia is undamped); with structural damping its
    /// deflection block M_b alone.
    pub fn dense_damping(&self, m: &nalgebra::DMatrix<f64>) -> nalgebra::DMatrix<f64> {
        let p = &self.plant;
        let n = self.ndof;
        let mut c = m.clone() * (p.c / p.rho);
        c[(n, n)] -= p.c / p.rho * p.hub_inertia;
        if p.damping == crate::plant::Damping::Structural {
            c.row_mut(n).fill(0.0);
            c.column_mut(n).fill(0.0);
        }
        c
    }

    /// The load map of the full system: (ndof + 1) x (N + 1), column j the
    /// generalised forces ([`Beam::load`]) of a unit F at node j.
    pub fn dense_load(&self) -> nalgebra::DMatrix<f64> {
        let n = self.ndof;
        let nf = self.n + 1;
        let mut load = nalgebra::DMatrix::zeros(n + 1, nf);
        let mut unit = vec![0.0; nf];
        let mut g = vec![0.0; n];
        for j in 0..nf {
            unit.iter_mut().for_each(|x| *x = 0.0);
            unit[j] = 1.0;
            let gt = self.load(&unit, &mut g);
            for (i, gi) in g.iter().enumerate() {
                load[(i, j)] = *gi;
            }
            load[(n, j)] = gt;
        }
        load
    }
}

/// Second-order difference estimate of alpha_z at the nodes.
fn difference_slopes(a: &[f64], h: f64) -> Vec<f64> {
    let n = a.len() - 1;
    (0..=n)
        .map(|i| {
            if i == 0 {
                (-3.0 * a[0] + 4.0 * a[1] - a[2]) / (2.0 * h)
            } else if i == n {
                (3.0 * a[n] - 4.0 * a[n - 1] + a[n - 2]) / (2.0 * h)
            } else {
                (a[i + 1] - a[i - 1]) / (2.0 * h)
            }
        })
        .collect()
}

type Operators = (SymBand, SymBand, Vec<f64>, f64);

/// K = EI D^T W D + (T/h) G^T G, assembled term by term from the discrete
/// energy so that every boundary row follows from the same rule; lumped mass.
fn finite_difference(p: &Plant, n: usize, h: f64) -> Operators {
    let mut k = SymBand::zeros(n, 2);
    // Unknown index of node i (node 0 is clamped and carries no unknown).
    let idx = |i: usize| i.checked_sub(1);
    let add_square = |k: &mut SymBand, terms: &[(usize, f64)], weight: f64| {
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
    let mut m = SymBand::zeros(n, 0);
    let mut mz = vec![0.0; n];
    let mut mzz = 0.0;
    for j in 0..n {
        let w = if j + 1 == n { 0.5 * h } else { h };
        let z = (j + 1) as f64 * h;
        m.add(j, j, p.rho * w);
        mz[j] = p.rho * w * z;
        mzz += p.rho * w * z * z;
    }
    (k, m, mz, mzz)
}

/// Hermite cubic beam elements: element stiffness EI/h^3 [..], tension
/// stiffness T/(30 h) [..] and consistent mass rho h/420 [..] on the local
/// unknowns (w_a, s_a, w_b, s_b), assembled with the clamp's unknowns dropped.
fn hermite(p: &Plant, n: usize, h: f64) -> Operators {
    let nd = 2 * n;
    let h2 = h * h;
    let kb = [
        [12.0, 6.0 * h, -12.0, 6.0 * h],
        [6.0 * h, 4.0 * h2, -6.0 * h, 2.0 * h2],
        [-12.0, -6.0 * h, 12.0, -6.0 * h],
        [6.0 * h, 2.0 * h2, -6.0 * h, 4.0 * h2],
    ];
    let kt = [
        [36.0, 3.0 * h, -36.0, 3.0 * h],
        [3.0 * h, 4.0 * h2, -3.0 * h, -h2],
        [-36.0, -3.0 * h, 36.0, -3.0 * h],
        [3.0 * h, -h2, -3.0 * h, 4.0 * h2],
    ];
    let me = [
        [156.0, 22.0 * h, 54.0, -13.0 * h],
        [22.0 * h, 4.0 * h2, 13.0 * h, -3.0 * h2],
        [54.0, 13.0 * h, 156.0, -22.0 * h],
        [-13.0 * h, -3.0 * h2, -22.0 * h, 4.0 * h2],
    ];
    // Int N_k dz and Int xi N_k dz over an element (xi = (z - z_e)/h).
    let int_n = [h / 2.0, h2 / 12.0, h / 2.0, -h2 / 12.0];
    let int_xn = [3.0 * h / 20.0, h2 / 30.0, 7.0 * h / 20.0, -h2 / 20.0];
    let (cb, ct, cm) = (p.ei / h.powi(3), p.tension / (30.0 * h), p.rho * h / 420.0);
    let mut k = SymBand::zeros(nd, 3);
    let mut m = SymBand::zeros(nd, 3);
    let mut mz = vec![0.0; nd];
    for e in 0..n {
        // Global unknown of local a: node e (clamped for e = 0), node e + 1.
        let g = |a: usize| (2 * e + a).checked_sub(2);
        let ze = e as f64 * h;
        for a in 0..4 {
            let Some(ga) = g(a) else { continue };
            mz[ga] += p.rho * (ze * int_n[a] + h * int_xn[a]);
            for b in a..4 {
                let Some(gb) = g(b) else { continue };
                k.add(ga, gb, cb * kb[a][b] + ct * kt[a][b]);
                m.add(ga, gb, cm * me[a][b]);
            }
        }
    }
    (k, m, mz, p.rho * p.length.powi(3) / 3.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const FD: Discretization = Discretization::FiniteDifference;

    #[test]
    fn interior_rows_are_the_five_point_stencil() {
        let p = Plant {
            tension: 0.0,
            ..Plant::paper()
        };
        let b = Beam::new(&p, 10, FD).unwrap();
        let s = p.ei / b.h.powi(3);
        // Row of node 5 (unknown 4): 1 -4 6 -4 1 times EI/h^3 (EI/h^4 times w = h).
        assert!((b.k.get(4, 4) / s - 6.0).abs() < 1e-12);
        assert!((b.k.get(4, 5) / s + 4.0).abs() < 1e-12);
        assert!((b.k.get(4, 6) / s - 1.0).abs() < 1e-12);
        // Clamp row (node 1): 7 -4 1.
        assert!((b.k.get(0, 0) / s - 7.0).abs() < 1e-12);
        // Tip rows: node N-1 has 5 on the diagonal and -2 to the tip; node N has 1.
        assert!((b.k.get(8, 8) / s - 5.0).abs() < 1e-12);
        assert!((b.k.get(8, 9) / s + 2.0).abs() < 1e-12);
        assert!((b.k.get(9, 9) / s - 1.0).abs() < 1e-12);
    }

    /// Exact identities of the element matrices: alpha = z^3 satisfies the
    /// clamp and is a cubic, so its Hermite interpolant is itself and every
    /// quadratic form is the exact integral: K gives EI Int 36 z^2 + T Int 9 z^4,
    /// M_b gives rho Int z^6, m_z . q gives rho Int z^4, and m_zz = rho L^3/3.
    #[test]
    fn hermite_operators_are_exact_on_a_cubic() {
        let p = Plant::paper();
        let l = p.length;
        let b = Beam::new(&p, 7, Discretization::Hermite).unwrap();
        let z = b.nodes();
        let a: Vec<f64> = z.iter().map(|z| z.powi(3)).collect();
        let s: Vec<f64> = z.iter().map(|z| 3.0 * z * z).collect();
        let q = b.unknowns(&a, Some(&s));
        let k_exact = p.ei * 12.0 * l.powi(3) + p.tension * 9.0 * l.powi(5) / 5.0;
        assert!((b.k.quad(&q) - k_exact).abs() < 1e-13 * k_exact);
        let m_exact = p.rho * l.powi(7) / 7.0;
        assert!((b.m.quad(&q) - m_exact).abs() < 1e-13 * m_exact);
        let mzq: f64 = b.mz.iter().zip(&q).map(|(a, b)| a * b).sum();
        assert!((mzq - p.rho * l.powi(5) / 5.0).abs() < 1e-13 * p.rho * l.powi(5));
        assert!((b.mzz - p.rho * l.powi(3) / 3.0).abs() < 1e-15);
    }

    /// alpha = z^2 / 2 is a cubic: Hermite interpolation is exact, so the
    /// energies are exact too: EI/2 Int 1 = EI L/2 and T/2 Int z^2 = T L^3/6.
    #[test]
    fn hermite_energy_is_exact_on_a_quadratic() {
        let p = Plant::paper();
        let b = Beam::new(&p, 5, Discretization::Hermite).unwrap();
        let z = b.nodes();
        let a: Vec<f64> = z.iter().map(|z| 0.5 * z * z).collect();
        let q = b.unknowns(&a, Some(&z));
        let exact = p.ei * p.length + p.tension * p.length.powi(3) / 3.0;
        assert!((b.k.quad(&q) - exact).abs() < 1e-13 * exact);
        // The difference-slope estimate is exact for a quadratic, too.
        assert_eq!(b.unknowns(&a, None).len(), q.len());
        for (x, y) in b.unknowns(&a, None).iter().zip(&q) {
            assert!((x - y).abs() < 1e-14);
        }
    }

    /// The load of a linear F = z is exact: Int z N_j, and Int z^2 for theta.
    #[test]
    fn hermite_load_is_exact_for_a_linear_field() {
        let p = Plant::paper();
        let b = Beam::new(&p, 6, Discretization::Hermite).unwrap();
        let z = b.nodes();
        let mut g = vec![0.0; b.ndof];
        let gt = b.load(&z, &mut g);
        for (gj, mzj) in g.iter().zip(&b.mz) {
            assert!((gj - mzj / p.rho).abs() < 1e-15);
        }
        assert!((gt - p.length.powi(3) / 3.0).abs() < 1e-15);
    }

    #[test]
    fn rejects_bad_grid_and_plant() {
        let p = Plant::paper();
        let e = Beam::new(&p, 3, FD).unwrap_err();
        assert!(e.to_string().contains("n_nodes"));
        let bad = Plant { ei: -1.0, ..p };
        assert!(Beam::new(&bad, 10, FD)
            .unwrap_err()
            .to_string()
            .contains("plant.EI"));
        let nan = Plant { c: f64::NAN, ..p };
        assert!(Beam::new(&nan, 10, Discretization::Hermite)
            .unwrap_err()
            .to_string()
            .contains("plant.c"));
    }
}
