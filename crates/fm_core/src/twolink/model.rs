//! The two-link arm's equations (docs/background/two_link.md): the
//! configuration-dependent mass matrix of the truncated Lagrangian, built on
//! each link's own Hermite operators ([`Beam`]), its damping, loads and
//! energy, and the implicit midpoint rule on (Q, P).
//!
//! Q = (theta_1, theta_2, q_1, q_2): the joint angles (theta_2 relative to
//! link 1's tip section) and the two links' Hermite unknowns.

use nalgebra::{DMatrix, DVector};

use crate::beam::{Beam, Discretization};
use crate::error::{FmError, FmResult};
use crate::plant::Plant;

/// The bodies of the arm besides the two links.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bodies {
    /// Elbow (joint 2's motor) mass at link 1's tip \[kg\].
    pub elbow_mass: f64,
    /// Elbow housing inertia, turning with link 1's tip section \[kg m^2\].
    pub elbow_inertia: f64,
    /// Payload mass at link 2's tip \[kg\].
    pub payload_mass: f64,
    /// Payload inertia, turning with link 2's tip section \[kg m^2\].
    pub payload_inertia: f64,
}

/// What a step of the arm is driven by, held over the step.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepInput<'a> {
    /// Joint torques \[N m\] (the drives' efforts).
    pub tau: [f64; 2],
    /// The drives' damping on each joint's rate \[N m s\] (a motor's
    /// back-EMF), taken implicitly with the links' own damping.
    pub joint_damping: [f64; 2],
    /// Each link's distributed load F at its nodes at the step's middle;
    /// `None`: unloaded.
    pub loads: [Option<&'a [f64]>; 2],
}

/// The two-link arm's operators. Each link's `Plant::hub_inertia` is its
/// hub's (hub 2 turns with link 2's base).
#[derive(Debug, Clone)]
pub struct TwoLink {
    pub links: [Beam; 2],
    pub bodies: Bodies,
    /// Constant part of the mass matrix.
    m0: DMatrix<f64>,
    /// The parts of M linear in cos/sin of theta_2 and the deflections
    /// (see [`TwoLink::mass`]).
    forms: [DMatrix<f64>; 3],
    /// The rate forms (rows over Q_dot): theta_1, V, phi_dot, U-bar.
    u: DVector<f64>,
    v_v: DVector<f64>,
    v_phi: DVector<f64>,
    v_u: DVector<f64>,
    /// c_2 = Int N d mu_2 (link 2's zeroth moment, payload included).
    c2: DVector<f64>,
    /// The rows over Q of link 1's tip deflection a_1 and slope s_1.
    r_a1: DVector<f64>,
    r_s1: DVector<f64>,
    /// Stiffness of Q (the joints' rows zero).
    k: DMatrix<f64>,
    /// The links' damping (constant in Q).
    c: DMatrix<f64>,
    /// With the links' deflections reduced to modes ([`TwoLink::reduced`]):
    /// the full unknowns of Q (`basis` * Q) and Q of full unknowns
    /// (`left` * full, exact on the basis).
    basis: Option<(DMatrix<f64>, DMatrix<f64>)>,
}

/// sum_ij block_ij r_i r_j^T: a block written on the rates `rows` (each a
/// form over Q_dot) as a matrix over Q_dot.
fn embed(block: &DMatrix<f64>, rows: &[DVector<f64>]) -> DMatrix<f64> {
    let dim = rows[0].len();
    let mut r = DMatrix::zeros(rows.len(), dim);
    for (i, row) in rows.iter().enumerate() {
        r.row_mut(i).copy_from(&row.transpose());
    }
    r.transpose() * block * r
}

impl TwoLink {
    /// The arm of two links discretised with `n` Hermite elements each.
    /// Errors name `link_1.*`, `link_2.*` and the bodies' fields.
    pub fn new(link1: &Plant, link2: &Plant, bodies: Bodies, n: usize) -> FmResult<Self> {
        for (i, p) in [link1, link2].into_iter().enumerate() {
            p.validate(&format!("joints.{}.link", i + 1))?;
        }
        let b1 = Beam::new(link1, n, Discretization::Hermite)?;
        let b2 = Beam::new(link2, n, Discretization::Hermite)?;
        for (name, v) in [
            ("elbow_mass", bodies.elbow_mass),
            ("elbow_inertia", bodies.elbow_inertia),
            ("payload_mass", bodies.payload_mass),
            ("payload_inertia", bodies.payload_inertia),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(FmError::invalid(name, crate::error::Num(v), "must be >= 0"));
            }
        }
        let (n1, n2) = (b1.ndof, b2.ndof);
        let dim = 2 + n1 + n2;
        let (q1, q2) = (2, 2 + n1);
        // Hermite tip unknowns: deflection, then slope, of the last node.
        let (a1, s1) = (q1 + n1 - 2, q1 + n1 - 1);
        let (a2, s2) = (q2 + n2 - 2, q2 + n2 - 1);
        let (l1, l2) = (link1.length, link2.length);
        let mp = bodies.payload_mass;

        // Link 2's moments over d mu_2 = rho_2 dx + m_p delta(x - L_2).
        let mut ones = vec![0.0; n2];
        b2.load(&vec![1.0; n + 1], &mut ones);
        let mut c2 = DVector::zeros(dim);
        for j in 0..n2 {
            c2[q2 + j] = link2.rho * ones[j];
        }
        c2[a2] += mp;
        let m2 = link2.rho * l2 + mp;
        let s2_moment = link2.rho * l2 * l2 / 2.0 + mp * l2;

        let unit = |i: usize| {
            let mut e = DVector::zeros(dim);
            e[i] = 1.0;
            e
        };
        let u = unit(0);
        let v_v = &u * l1 + unit(a1);
        let v_phi = unit(0) + unit(1) + unit(s1);
        let v_h = unit(0) + unit(s1);
        let v_p = &v_phi + unit(s2);
        let v_u = &v_phi * s2_moment + &c2;
        // Each link's rates in its own frame: its unknowns, then its hub's.
        let frame = |base: usize, count: usize, hub: &DVector<f64>| {
            let mut rows: Vec<_> = (0..count).map(|j| unit(base + j)).collect();
            rows.push(hub.clone());
            rows
        };
        let rows1 = frame(q1, n1, &u);
        let rows2 = frame(q2, n2, &v_phi);

        let outer = |a: &DVector<f64>, b: &DVector<f64>| a * b.transpose();
        // Hub 1 and link 1 in hub 1's frame: the single link's block.
        let (mb1, kb1) = b1.dense_mass_stiffness();
        let mut m0 = embed(&mb1, &rows1);
        // The elbow: its translation with V, its housing with link 1's tip.
        m0 += outer(&v_v, &v_v) * (bodies.elbow_mass + m2);
        m0 += outer(&v_h, &v_h) * bodies.elbow_inertia;
        // Hub 2 and link 2 in hub 2's frame, turning at phi_dot, with the
        // payload's translation in its moments and its rotation apart.
        let (mb2, kb2) = b2.dense_mass_stiffness();
        let mut block2 = mb2.clone();
        let ia2 = n2 - 2;
        block2[(n2, n2)] += mp * l2 * l2;
        block2[(ia2, n2)] += mp * l2;
        block2[(n2, ia2)] += mp * l2;
        block2[(ia2, ia2)] += mp;
        m0 += embed(&block2, &rows2);
        m0 += outer(&v_p, &v_p) * bodies.payload_inertia;

        let k = embed(&kb1, &rows1) + embed(&kb2, &rows2);
        let c = embed(&b1.dense_damping(&mb1), &rows1) + embed(&b2.dense_damping(&mb2), &rows2);
        let sym = |a: &DVector<f64>, b: &DVector<f64>| outer(a, b) + outer(b, a);
        let forms = [sym(&v_v, &v_u), sym(&v_v, &v_phi), sym(&u, &v_u)];
        Ok(TwoLink {
            links: [b1, b2],
            bodies,
            m0,
            forms,
            u,
            v_v,
            v_phi,
            v_u,
            c2,
            r_a1: unit(a1),
            r_s1: unit(s1),
            k,
            c,
            basis: None,
        })
    }

    /// The arm with each link's deflection reduced to its first `modes`
    /// modes: each link's own, clamped at its hub with the bodies it
    /// carries and the other link and both joints held (the eigenvectors
    /// of its blocks of K and of the constant part of M), mass-normalised.
    /// Q becomes (theta_1, theta_2, eta_1, eta_2); every operator is
    /// projected on that basis (a Ritz reduction of the same Lagrangian).
    pub fn reduced(&self, modes: usize) -> FmResult<TwoLink> {
        if self.basis.is_some() {
            return Err(FmError::invalid(
                "modes",
                modes,
                "the arm is reduced already",
            ));
        }
        let full = self.dim();
        let per_link = self.links[0].ndof.min(self.links[1].ndof);
        if !(1..=per_link).contains(&modes) {
            return Err(FmError::invalid(
                "modes",
                modes,
                format!("must lie in 1..={per_link} (the unknowns of each link: 2 n_nodes)"),
            ));
        }
        let dim = 2 + 2 * modes;
        let mut t = DMatrix::zeros(full, dim);
        let mut left = DMatrix::zeros(dim, full);
        for j in 0..2 {
            t[(j, j)] = 1.0;
            left[(j, j)] = 1.0;
        }
        for i in 0..2 {
            let (off, nd) = (self.offset(i), self.links[i].ndof);
            let m = self.m0.view((off, off), (nd, nd)).into_owned();
            let k = self.k.view((off, off), (nd, nd)).into_owned();
            let singular = || {
                FmError::invalid(
                    format!("joints.{}.link", i + 1),
                    "(its mass)",
                    "the link's mass matrix is singular: it has no modes",
                )
            };
            let l = m.clone().cholesky().ok_or_else(singular)?.l();
            let li = l.clone().try_inverse().ok_or_else(singular)?;
            let a = &li * k * li.transpose();
            let eig = nalgebra::SymmetricEigen::new((&a + a.transpose()) * 0.5);
            let mut order: Vec<usize> = (0..nd).collect();
            order.sort_by(|&x, &y| eig.eigenvalues[x].total_cmp(&eig.eigenvalues[y]));
            for (col, &e) in order.iter().take(modes).enumerate() {
                // phi = L^-T w: phi^T M phi = 1.
                let phi = li.transpose() * eig.eigenvectors.column(e);
                let at = 2 + i * modes + col;
                t.view_mut((off, at), (nd, 1)).copy_from(&phi);
                left.view_mut((at, off), (1, nd))
                    .copy_from(&(phi.transpose() * &m));
            }
        }
        let tt = t.transpose();
        let sandwich = |a: &DMatrix<f64>| &tt * a * &t;
        let row = |v: &DVector<f64>| &tt * v;
        Ok(TwoLink {
            links: self.links.clone(),
            bodies: self.bodies,
            m0: sandwich(&self.m0),
            forms: [
                sandwich(&self.forms[0]),
                sandwich(&self.forms[1]),
                sandwich(&self.forms[2]),
            ],
            u: row(&self.u),
            v_v: row(&self.v_v),
            v_phi: row(&self.v_phi),
            v_u: row(&self.v_u),
            c2: row(&self.c2),
            r_a1: row(&self.r_a1),
            r_s1: row(&self.r_s1),
            k: sandwich(&self.k),
            c: sandwich(&self.c),
            basis: Some((t, left)),
        })
    }

    /// The full unknowns (the links' Hermite unknowns, where [`TwoLink::offset`]
    /// places them) of coordinates or rates `x` over Q.
    pub fn expand(&self, x: &DVector<f64>) -> DVector<f64> {
        match &self.basis {
            Some((t, _)) => t * x,
            None => x.clone(),
        }
    }

    /// Coordinates or rates over Q of the full unknowns `x`: on a reduced
    /// arm each link's deflection's mass-weighted projection on its modes.
    pub fn project(&self, x: &DVector<f64>) -> DVector<f64> {
        match &self.basis {
            Some((_, left)) => left * x,
            None => x.clone(),
        }
    }

    /// Number of the full unknowns ([`TwoLink::expand`]).
    pub fn full_dim(&self) -> usize {
        2 + self.links[0].ndof + self.links[1].ndof
    }

    /// Unknowns of Q.
    pub fn dim(&self) -> usize {
        self.m0.nrows()
    }

    /// Where link `i`'s (0 or 1) unknowns start in the full unknowns (in Q
    /// when the arm is not reduced).
    pub fn offset(&self, i: usize) -> usize {
        2 + i * self.links[0].ndof
    }

    /// The mass matrix M(Q) of the truncated kinetic energy:
    /// M_0 + A (cos - s_1 sin) - B sin (c_2 . q_2) + C sin a_1, with
    /// A = v_V v_U^T + v_U v_V^T, B = v_V v_phi^T + v_phi v_V^T,
    /// C = u v_U^T + v_U u^T (the page's cross terms).
    pub fn mass(&self, q: &DVector<f64>) -> DMatrix<f64> {
        let (sin, cos) = q[1].sin_cos();
        let (a1, s1, g) = (self.r_a1.dot(q), self.r_s1.dot(q), self.c2.dot(q));
        let [a, b, c] = &self.forms;
        let (ka, kb, kc) = (cos - s1 * sin, -sin * g, sin * a1);
        let mut m = self.m0.clone();
        for (((m, a), b), c) in m.iter_mut().zip(a.iter()).zip(b.iter()).zip(c.iter()) {
            *m += a * ka + b * kb + c * kc;
        }
        m
    }

    /// 1/2 Q_dot^T dM/dQ_k Q_dot for every k (the generalised force of the
    /// configuration dependence, in the canonical equations).
    pub fn quadratic_force(&self, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let (sin, cos) = q[1].sin_cos();
        let (a1, s1, g) = (self.r_a1.dot(q), self.r_s1.dot(q), self.c2.dot(q));
        let (vv, vu, vphi, w1) = (self.v_v.dot(v), self.v_u.dot(v), self.v_phi.dot(v), v[0]);
        let mut f = &self.c2 * (-sin * vv * vphi);
        f[1] += (-sin - s1 * cos) * vv * vu - cos * g * vv * vphi + cos * a1 * w1 * vu;
        f.axpy(-sin * vv * vu, &self.r_s1, 1.0);
        f.axpy(sin * w1 * vu, &self.r_a1, 1.0);
        f
    }

    /// The generalised forces of the links' distributed loads (nodal F of
    /// each link in its own frame) at the configuration `q`: link 1's as
    /// the single link's; link 2's through its points' virtual
    /// displacement along its normal, (cos theta_2 - s_1 sin theta_2)
    /// delta V + sin theta_2 a_1 delta theta_1 + x delta phi + delta alpha_2,
    /// truncated as M is.
    pub fn load_force(&self, q: &DVector<f64>, loads: [Option<&[f64]>; 2]) -> DVector<f64> {
        let mut f = DVector::zeros(self.dim());
        // The links' own rows, on the full unknowns, projected below.
        let mut own = DVector::zeros(self.full_dim());
        let (sin, cos) = q[1].sin_cos();
        for (i, load) in loads.into_iter().enumerate() {
            let Some(nodal) = load else { continue };
            let beam = &self.links[i];
            let off = self.offset(i);
            let mut g = vec![0.0; beam.ndof];
            let moment = beam.load(nodal, &mut g);
            own.rows_mut(off, beam.ndof)
                .copy_from(&DVector::from_vec(g));
            if i == 0 {
                f[0] += moment;
            } else {
                // Int F dx of F linear on each element.
                let total: f64 =
                    nodal.windows(2).map(|w| 0.5 * (w[0] + w[1])).sum::<f64>() * beam.h;
                f += &self.v_phi * moment;
                f += &self.v_v * (total * (cos - self.r_s1.dot(q) * sin));
                f += &self.u * (total * sin * self.r_a1.dot(q));
            }
        }
        match &self.basis {
            Some((t, _)) => f += t.tr_mul(&own),
            None => f += own,
        }
        f
    }

    /// Total energy 1/2 v^T M v + 1/2 Q^T K Q.
    pub fn energy(&self, q: &DVector<f64>, v: &DVector<f64>) -> f64 {
        0.5 * (v.dot(&(self.mass(q) * v)) + q.dot(&(&self.k * q)))
    }

    /// The rates Q_dot = M(Q)^-1 P of the state Y = (Q, P).
    pub fn velocities(&self, y: &DVector<f64>) -> FmResult<DVector<f64>> {
        let n = self.dim();
        let q = y.rows(0, n).into_owned();
        Ok(self.mass_factor(&q)?.solve(&y.rows(n, n).into_owned()))
    }

    fn mass_factor(&self, q: &DVector<f64>) -> FmResult<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
        self.mass(q).cholesky().ok_or_else(|| {
            FmError::invalid(
                "state",
                "(deflections)",
                "the mass matrix is not positive definite there: the deflections are \
                 beyond the model's small-deflection range",
            )
        })
    }

    /// One step of the implicit midpoint rule from Y = (Q, P) with the
    /// input held: Y_1 = Y + h f((Y + Y_1) / 2). Its unknown is the
    /// midpoint rate V (Q_1 = Q + h V, P_1 = 2 M(Q_m) V - P), the root of
    /// M(Q + h V / 2) V = P + h/2 F(Q + h V / 2, V), found by Newton's
    /// method on the step's linear part, M(Q) + h/2 C + h^2/4 K, factored
    /// once (the configuration dependence, of the order of h times the
    /// rates, is left to the iteration), from the linear step's V, to a
    /// relative 1e-12.
    pub fn step(&self, y: &DVector<f64>, h: f64, input: &StepInput<'_>) -> FmResult<DVector<f64>> {
        let n = self.dim();
        let (q0, p0) = (y.rows(0, n).into_owned(), y.rows(n, n).into_owned());
        let mut c = self.c.clone();
        c[(0, 0)] += input.joint_damping[0];
        c[(1, 1)] += input.joint_damping[1];
        let newton = (self.mass(&q0) + &c * (0.5 * h) + &self.k * (0.25 * h * h))
            .cholesky()
            .ok_or_else(|| {
                FmError::invalid(
                    "dt",
                    h,
                    "the implicit midpoint's Newton matrix is not positive definite",
                )
            })?;
        // F without its rate terms at Q: the held input and the elastic force.
        let loaded = input.loads.iter().any(Option::is_some);
        let applied = |q: &DVector<f64>| {
            let mut f = -(&self.k * q);
            if loaded {
                f += self.load_force(q, input.loads);
            }
            f[0] += input.tau[0];
            f[1] += input.tau[1];
            f
        };
        let mut v = newton.solve(&(&p0 + applied(&q0) * (0.5 * h)));
        let mut last = f64::INFINITY;
        for _ in 0..MAX_NEWTON {
            let qm = &q0 + &v * (0.5 * h);
            let mm = self.mass(&qm);
            let force = applied(&qm) + self.quadratic_force(&qm, &v) - &c * &v;
            let r = &mm * &v - &p0 - force * (0.5 * h);
            let dv = newton.solve(&r);
            v -= &dv;
            if !dv.iter().all(|x| x.is_finite()) {
                break;
            }
            // Converged: the update below 1e-12 of the rates or what it moves
            // the configuration by (h dv) below 1e-14 of it (at rest, the
            // rates are rounding), or either below 1e-9 and no longer
            // shrinking (rounding in the stiff rows).
            let size =
                (dv.amax() / v.amax().max(1e-300)).min(h * dv.amax() / q0.amax().max(1e-300) * 1e2);
            let stalled = size > 0.5 * last;
            last = size;
            if size <= 1e-12 || (stalled && size <= 1e-9) {
                let qm = &q0 + &v * (0.5 * h);
                let mut out = DVector::zeros(2 * n);
                out.rows_mut(0, n).copy_from(&(&q0 + &v * h));
                out.rows_mut(n, n)
                    .copy_from(&(self.mass(&qm) * &v * 2.0 - &p0));
                return Ok(out);
            }
        }
        Err(FmError::invalid(
            "dt",
            h,
            "the implicit midpoint's Newton iteration did not converge (a smaller dt, or \
             deflections beyond the model's small-deflection range)",
        ))
    }

    /// (Q, P) of the configuration q at rates v.
    pub fn canonical(&self, q: &DVector<f64>, v: &DVector<f64>) -> DVector<f64> {
        let n = self.dim();
        let mut y = DVector::zeros(2 * n);
        y.rows_mut(0, n).copy_from(q);
        y.rows_mut(n, n).copy_from(&(self.mass(q) * v));
        y
    }

    /// The energy of (Q, P).
    pub fn energy_of(&self, y: &DVector<f64>) -> FmResult<f64> {
        let n = self.dim();
        let q = y.rows(0, n).into_owned();
        Ok(self.energy(&q, &self.velocities(y)?))
    }

    /// The linear model about the arm at rest, straight, with the elbow at
    /// `theta_2`: M, C and K of M x'' + C x' + K x = B tau (theta_1 does
    /// not enter; the rate terms vanish at rest).
    pub fn linear_at(&self, theta_2: f64) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let mut q = DVector::zeros(self.dim());
        q[1] = theta_2;
        (self.mass(&q), self.c.clone(), self.k.clone())
    }

    /// The undamped natural frequencies \[rad/s\] about the straight arm at
    /// `theta_2`, ascending: with `locked` the joints held (their rows
    /// removed), else free (two zero frequencies, the rigid motions).
    pub fn frequencies(&self, theta_2: f64, locked: bool) -> FmResult<Vec<f64>> {
        // Any finite angle is in the model's range (M is periodic in it).
        if !theta_2.is_finite() {
            return Err(FmError::invalid(
                "theta_2",
                crate::error::Num(theta_2),
                "must be a finite angle [rad]",
            ));
        }
        let (m, _, k) = self.linear_at(theta_2);
        let skip = if locked { 2 } else { 0 };
        let n = self.dim() - skip;
        let m = m.view((skip, skip), (n, n)).into_owned();
        let k = k.view((skip, skip), (n, n)).into_owned();
        // Shift-invert, well conditioned for the low modes whatever the
        // stiffest: the eigenvalues of (K + sigma M)^-1 M are
        // 1 / (omega^2 + sigma); sigma = 1 rad^2/s^2 makes the free joints'
        // rigid motions (omega = 0) regular.
        let sigma = if locked { 0.0 } else { 1.0 };
        let singular =
            || FmError::invalid("theta_2", theta_2, "the linearised arm is singular there");
        let l = (&k + &m * sigma).cholesky().ok_or_else(singular)?.l();
        let li = l.try_inverse().ok_or_else(singular)?;
        let a = &li * m * li.transpose();
        let a = (&a + a.transpose()) * 0.5;
        let mut w: Vec<f64> = a
            .symmetric_eigenvalues()
            .iter()
            .map(|mu| (1.0 / mu - sigma).max(0.0).sqrt())
            .collect();
        w.sort_by(f64::total_cmp);
        Ok(w)
    }
}

/// Newton iterations of a step before it is given up.
const MAX_NEWTON: usize = 40;

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    fn arm(n: usize, ei: f64) -> TwoLink {
        let link = Plant {
            ei,
            tension: 0.0,
            c: 0.0,
            ..Plant::paper()
        };
        let bodies = Bodies {
            elbow_mass: 0.05,
            elbow_inertia: 1e-4,
            payload_mass: 0.02,
            payload_inertia: 2e-5,
        };
        TwoLink::new(&link, &link, bodies, n).unwrap()
    }

    /// A loaded arm at its static equilibrium, held by its torques: the
    /// step keeps it there (its rates are rounding, which the convergence
    /// test must not take as the scale).
    #[test]
    fn a_loaded_arm_at_rest_stays_at_rest() {
        let t = arm(6, 0.157);
        let n = t.dim();
        let nodes = t.links[0].n + 1;
        let load = vec![0.3; nodes];
        let mut q = DVector::zeros(n);
        q[1] = 0.4;
        let g = t.load_force(&q, [Some(&load), None]);
        // Deflect link 1 to K^-1 g on its own block; the joints take g's rows.
        let off = t.offset(0);
        let nd = t.links[0].ndof;
        let kb = t.k.view((off, off), (nd, nd)).into_owned();
        let w = kb.lu().solve(&g.rows(off, nd).into_owned()).unwrap();
        q.rows_mut(off, nd).copy_from(&w);
        let g = t.load_force(&q, [Some(&load), None]);
        let input = StepInput {
            tau: [-g[0], -g[1]],
            loads: [Some(&load), None],
            ..Default::default()
        };
        let y0 = t.canonical(&q, &DVector::zeros(n));
        for h in [1e-3, 1e-4] {
            let y = t.step(&y0, h, &input).unwrap();
            let moved = (&y - &y0).amax();
            assert!(moved < 1e-9, "{h}: moved {moved:e}");
        }
    }

    /// Every mode kept, the reduction is a change of coordinates: the
    /// steps of both links loaded, bent and turning agree with the full
    /// arm's to rounding (below 1e-12 of the state over 200 steps);
    /// the modes are mass-normalised, so the reduced constant mass of each
    /// link is the identity; a count outside 1..=2n is refused by name.
    #[test]
    fn with_every_mode_the_reduced_arm_is_the_full_arm() {
        let t = arm(6, 0.157);
        let all = t.links[0].ndof;
        let r = t.reduced(all).unwrap();
        assert_eq!(r.dim(), t.dim());
        for i in 0..2 {
            let at = 2 + i * all;
            let block = r.m0.view((at, at), (all, all)).into_owned();
            let gap = (block - DMatrix::identity(all, all)).amax();
            assert!(gap < 1e-10, "link {i}: {gap:e}");
        }
        let nodes = t.links[0].n + 1;
        let (load1, load2) = (vec![0.3; nodes], vec![-0.2; nodes]);
        let input = StepInput {
            tau: [0.05, -0.02],
            loads: [Some(&load1), Some(&load2)],
            ..Default::default()
        };
        let n = t.dim();
        let mut q = DVector::zeros(n);
        let mut v = DVector::zeros(n);
        (q[1], v[0], v[1]) = (0.4, 0.5, -0.3);
        for (k, x) in q.iter_mut().enumerate().skip(2) {
            *x = 1e-3 * ((k as f64) * 0.7).sin();
        }
        let (mut y, mut yr) = (
            t.canonical(&q, &v),
            r.canonical(&r.project(&q), &r.project(&v)),
        );
        for _ in 0..200 {
            y = t.step(&y, 1e-3, &input).unwrap();
            yr = r.step(&yr, 1e-3, &input).unwrap();
        }
        let back = r.expand(&yr.rows(0, n).into_owned());
        let gap = (&back - y.rows(0, n)).amax() / y.rows(0, n).amax();
        assert!(gap < 1e-12, "{gap:e}");
        for bad in [0, all + 1] {
            match t.reduced(bad) {
                Err(FmError::InvalidParameter { name, .. }) => assert_eq!(name, "modes"),
                other => panic!("{bad}: {:?}", other.map(|_| ())),
            }
        }
    }

    /// At zero deflection the joints see the classic rigid two-link arm's
    /// M(theta_2) (docs/background/two_link.md, "The checks").
    #[test]
    fn the_rigid_limit_is_the_classic_two_link_mass_matrix() {
        let t = arm(8, 0.157);
        let p = Plant::paper();
        let (l, rho) = (p.length, p.rho);
        let b = t.bodies;
        let m2 = rho * l + b.payload_mass;
        let s2 = rho * l * l / 2.0 + b.payload_mass * l;
        let j = rho * l.powi(3) / 3.0;
        let i1 = p.hub_inertia + j + b.elbow_inertia;
        let i2 = p.hub_inertia + j + b.payload_mass * l * l + b.payload_inertia;
        for th2 in [0.0, 0.7, 2.0, -1.3] {
            let mut q = DVector::zeros(t.dim());
            q[1] = th2;
            let m = t.mass(&q);
            let c = th2.cos();
            let want = [
                [
                    i1 + i2 + (b.elbow_mass + m2) * l * l + 2.0 * l * s2 * c,
                    i2 + l * s2 * c,
                ],
                [i2 + l * s2 * c, i2],
            ];
            for r in 0..2 {
                for k in 0..2 {
                    let got = m[(r, k)];
                    assert!(
                        (got - want[r][k]).abs() <= 1e-12 * want[0][0],
                        "{th2}: M[{r}{k}] {got} vs {}",
                        want[r][k]
                    );
                }
            }
        }
    }

    /// The force term is the gradient of the kinetic energy at fixed rates.
    #[test]
    fn the_quadratic_force_is_the_kinetic_energys_gradient() {
        let t = arm(4, 0.157);
        let n = t.dim();
        let q = DVector::from_fn(n, |i, _| {
            0.01 * ((i as f64) * 0.7).sin() + if i == 1 { 0.9 } else { 0.0 }
        });
        let v = DVector::from_fn(n, |i, _| ((i as f64) * 1.3).cos());
        let f = t.quadratic_force(&q, &v);
        for k in 0..n {
            let d = 1e-6;
            let (mut a, mut b) = (q.clone(), q.clone());
            a[k] += d;
            b[k] -= d;
            let fd = 0.5 * (v.dot(&(t.mass(&a) * &v)) - v.dot(&(t.mass(&b) * &v))) / (2.0 * d);
            assert!(
                (f[k] - fd).abs() <= 1e-6 * (1.0 + fd.abs()),
                "{k}: {} vs {fd}",
                f[k]
            );
        }
    }

    /// Undamped and unforced from a bent state: the implicit midpoint keeps
    /// the energy to O(h^2) without drift; halving h divides the error by 4.
    #[test]
    fn the_energy_is_kept_to_second_order() {
        let t = arm(4, 0.157);
        let n = t.dim();
        let mut q = DVector::zeros(n);
        q[1] = 0.8;
        // Both links bent smoothly, w = A (z / L)^2 (deflection and slope
        // at each node), so that the state is resolved by the grid.
        let (l, elements) = (t.links[0].plant.length, t.links[0].n);
        for (link, amp) in [(2, 0.02), (2 + t.links[0].ndof, -0.01)] {
            for i in 1..=elements {
                let z = i as f64 * l / elements as f64;
                q[link + 2 * (i - 1)] = amp * (z / l).powi(2);
                q[link + 2 * (i - 1) + 1] = 2.0 * amp * z / (l * l);
            }
        }
        let mut v = DVector::zeros(n);
        v[0] = 1.0;
        v[1] = -0.5;
        let y0 = t.canonical(&q, &v);
        let e0 = t.energy_of(&y0).unwrap();
        let drift = |h: f64, t_end: f64| {
            let mut y = y0.clone();
            let mut worst: f64 = 0.0;
            for _ in 0..(t_end / h).round() as usize {
                y = t.step(&y, h, &StepInput::default()).unwrap();
                worst = worst.max((t.energy_of(&y).unwrap() - e0).abs() / e0);
            }
            worst
        };
        // Over 10 s (measured once, 1 min): 2.1e-6 and 5.2e-7, order 2.04.
        let (a, b) = (drift(1e-3, 1.0), drift(5e-4, 1.0));
        assert!(a < 1e-3, "relative energy error {a}");
        let order = (a / b).log2();
        assert!((order - 2.0).abs() < 0.3, "order {order} ({a} -> {b})");
    }

    /// With stiff links the joints follow the classic rigid two-link arm
    /// M(q) q'' + C(q, q') q' = tau, integrated here on its own with RK4;
    /// the gap closes like 1 / EI (measured: 2.0e-4 of the motion at 1e4
    /// times the paper's EI, 1.4e-6 at 1e6 times).
    #[test]
    fn stiff_links_move_as_the_rigid_two_link_arm() {
        let gap = |scale: f64| -> f64 {
            let t = arm(4, 0.157 * scale);
            let p = Plant::paper();
            let b = t.bodies;
            let l = p.length;
            let (m2, s2) = (
                p.rho * l + b.payload_mass,
                p.rho * l * l / 2.0 + b.payload_mass * l,
            );
            let j = p.rho * l.powi(3) / 3.0;
            let i1 = p.hub_inertia + j + b.elbow_inertia;
            let i2 = p.hub_inertia + j + b.payload_mass * l * l + b.payload_inertia;
            let (a, bb, c) = (i1 + i2 + (b.elbow_mass + m2) * l * l, l * s2, i2);
            let tau = [0.05, 0.02];
            let rigid = |x: [f64; 4]| {
                let (th2, w1, w2) = (x[1], x[2], x[3]);
                let (sn, cs) = th2.sin_cos();
                let m = [[a + 2.0 * bb * cs, c + bb * cs], [c + bb * cs, c]];
                let r = [
                    tau[0] + bb * sn * (2.0 * w1 * w2 + w2 * w2),
                    tau[1] - bb * sn * w1 * w1,
                ];
                let det = m[0][0] * m[1][1] - m[0][1] * m[1][0];
                [
                    w1,
                    w2,
                    (m[1][1] * r[0] - m[0][1] * r[1]) / det,
                    (m[0][0] * r[1] - m[1][0] * r[0]) / det,
                ]
            };
            let (t_end, hr): (f64, f64) = (0.3, 1e-5);
            let mut x = [0.0, 0.4, 0.0, 0.0];
            for _ in 0..(t_end / hr).round() as usize {
                let add = |x: [f64; 4], k: [f64; 4], s: f64| {
                    std::array::from_fn::<f64, 4, _>(|i| x[i] + s * k[i])
                };
                let k1 = rigid(x);
                let k2 = rigid(add(x, k1, hr / 2.0));
                let k3 = rigid(add(x, k2, hr / 2.0));
                let k4 = rigid(add(x, k3, hr));
                x = std::array::from_fn(|i| {
                    x[i] + hr / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
                });
            }
            let n = t.dim();
            let mut q = DVector::zeros(n);
            q[1] = 0.4;
            let mut y = t.canonical(&q, &DVector::zeros(n));
            let h = 1e-3;
            for _ in 0..(t_end / h).round() as usize {
                y = t
                    .step(
                        &y,
                        h,
                        &StepInput {
                            tau,
                            ..Default::default()
                        },
                    )
                    .unwrap();
            }
            ((y[0] - x[0]).abs() / x[0].abs()).max((y[1] - x[1]).abs() / (x[1] - 0.4).abs())
        };
        let (soft, stiff) = (gap(1e4), gap(1e6));
        assert!(stiff < 1e-5, "{stiff:e}");
        assert!(
            soft / stiff > 50.0,
            "{soft:e} -> {stiff:e}: not like 1 / EI"
        );
    }
}
