//! The initial state of the link: polynomials in z, or nodal values, and
//! their values on a grid.

use crate::beam::grid;
use crate::error::{FmError, FmResult, Num};
use crate::schema::{join, Rule};
use crate::{kinds, params};

kinds! {
    /// Initial state of the link; at `initial` in a scenario.
    pub enum InitialConfig {
        Polynomial(PolynomialState) = "polynomial",
        Nodal(NodalState) = "nodal",
    }
}

params! {
    /// Deflection and its rate as polynomials in z, lowest order first
    /// (`alpha = [0, 0, 0.5]` is the paper's alpha(z, 0) = 0.5 z^2). The
    /// clamp alpha(0) = alpha_z(0) = 0 needs the constant and linear
    /// coefficients to be 0. Nodal values and exact slopes follow on any grid.
    pub struct PolynomialState {
        /// Coefficients of alpha(z, 0) [m^(1-k)], lowest order first.
        pub alpha: Vec<f64> = vec![0.0, 0.0, 0.5], Rule::Finite;
        /// Coefficients of alpha_t(z, 0) [m^(1-k)/s], lowest order first.
        pub alpha_dot: Vec<f64> = Vec::new(), Rule::Finite;
        /// Hub angle theta(0) [rad].
        pub theta: f64 = 0.0, Rule::Finite;
        /// Hub rate theta_t(0) [rad/s].
        pub theta_dot: f64 = 0.0, Rule::Finite;
    }
    check(p, path) {
        for (name, c) in [("alpha", &p.alpha), ("alpha_dot", &p.alpha_dot)] {
            for (k, what) in [(0, "constant"), (1, "linear")] {
                if c.get(k).is_some_and(|&x| x != 0.0) {
                    return Err(FmError::invalid(
                        format!("{}.{}", join(path, name), k + 1),
                        Num(c[k]),
                        format!(
                            "the {what} coefficient must be 0: the link is clamped to the hub \
                             (alpha(0) = alpha_z(0) = 0)"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

params! {
    /// Deflection and its rate given at the nodes z_0..z_N (n_nodes + 1
    /// values each; node 0 is the clamp and must be 0). An empty list is a
    /// straight (or resting) link. Hermite elements take the slopes
    /// `alpha_z`, `alpha_dot_z` if given, else estimate them by differences.
    pub struct NodalState {
        /// alpha(z_i, 0) [m].
        pub alpha: Vec<f64> = Vec::new(), Rule::Nodal;
        /// alpha_t(z_i, 0) [m/s].
        pub alpha_dot: Vec<f64> = Vec::new(), Rule::Nodal;
        /// Hub angle theta(0) [rad].
        pub theta: f64 = 0.0, Rule::Finite;
        /// Hub rate theta_t(0) [rad/s].
        pub theta_dot: f64 = 0.0, Rule::Finite;
        /// Nodal slopes alpha_z(z_i, 0), for Hermite elements.
        pub alpha_z: Option<Vec<f64>> = None, Rule::Nodal;
        /// Nodal slopes alpha_zt(z_i, 0), for Hermite elements.
        pub alpha_dot_z: Option<Vec<f64>> = None, Rule::Nodal;
    }
}

impl Default for InitialConfig {
    /// The paper's alpha(z, 0) = 0.5 z^2, at rest, theta = 0.
    fn default() -> Self {
        InitialConfig::Polynomial(PolynomialState::default())
    }
}

impl InitialConfig {
    /// The paper's alpha(z, 0) = 0.5 z^2, at rest, theta = 0.
    pub fn paper() -> Self {
        Self::default()
    }

    /// Straight and at rest.
    pub fn rest() -> Self {
        InitialConfig::Polynomial(PolynomialState {
            alpha: Vec::new(),
            ..Default::default()
        })
    }

    /// The nodal values (and, for polynomials, exact slopes) on the grid of
    /// `n` intervals over a link of length `length`. Errors name
    /// `initial.*` fields; lengths and the clamp are checked.
    pub fn on_grid(&self, n: usize, length: f64) -> FmResult<InitialState> {
        let z = grid(n, length);
        let s = match self {
            InitialConfig::Polynomial(p) => InitialState {
                alpha: horner(&p.alpha, &z),
                alpha_dot: horner(&p.alpha_dot, &z),
                theta: p.theta,
                theta_dot: p.theta_dot,
                alpha_z: Some(horner(&derivative(&p.alpha), &z)),
                alpha_dot_z: Some(horner(&derivative(&p.alpha_dot), &z)),
            },
            InitialConfig::Nodal(p) => {
                let or_zero = |v: &Vec<f64>| {
                    if v.is_empty() {
                        vec![0.0; n + 1]
                    } else {
                        v.clone()
                    }
                };
                InitialState {
                    alpha: or_zero(&p.alpha),
                    alpha_dot: or_zero(&p.alpha_dot),
                    theta: p.theta,
                    theta_dot: p.theta_dot,
                    alpha_z: p.alpha_z.clone(),
                    alpha_dot_z: p.alpha_dot_z.clone(),
                }
            }
        };
        for (name, v) in [
            ("initial.alpha", Some(&s.alpha)),
            ("initial.alpha_dot", Some(&s.alpha_dot)),
            ("initial.alpha_z", s.alpha_z.as_ref()),
            ("initial.alpha_dot_z", s.alpha_dot_z.as_ref()),
        ] {
            if let Some(v) = v {
                check_clamped_nodal(name, v, n)?;
            }
        }
        Ok(s)
    }
}

impl From<InitialState> for InitialConfig {
    fn from(s: InitialState) -> Self {
        InitialConfig::Nodal(NodalState {
            alpha: s.alpha,
            alpha_dot: s.alpha_dot,
            theta: s.theta,
            theta_dot: s.theta_dot,
            alpha_z: s.alpha_z,
            alpha_dot_z: s.alpha_dot_z,
        })
    }
}

/// The polynomial with coefficients `c` (lowest order first) at each z, by
/// Horner's rule from the highest order (numpy's `polyval` order, so that
/// the values are the same to the bit); zeros for no coefficients.
fn horner(c: &[f64], z: &[f64]) -> Vec<f64> {
    z.iter()
        .map(|&x| c.iter().rev().fold(0.0, |y, &ck| y * x + ck))
        .collect()
}

/// Coefficients of the derivative, lowest order first.
fn derivative(c: &[f64]) -> Vec<f64> {
    c.iter()
        .enumerate()
        .skip(1)
        .map(|(k, &ck)| ck * k as f64)
        .collect()
}

/// An initial state on the grid: nodal values at z_0..z_N (node 0 is the clamp).
#[derive(Debug, Clone, PartialEq)]
pub struct InitialState {
    pub alpha: Vec<f64>,
    pub alpha_dot: Vec<f64>,
    pub theta: f64,
    pub theta_dot: f64,
    /// Nodal slopes alpha_z and alpha_z_t (N+1 values each), used by Hermite
    /// elements; estimated from the nodal values by differences when absent.
    pub alpha_z: Option<Vec<f64>>,
    pub alpha_dot_z: Option<Vec<f64>>,
}

impl InitialState {
    /// The paper's alpha(z, 0) = 0.5 z^2 at rest on the grid of `n`
    /// intervals, as [`InitialConfig::paper`] gives it.
    pub fn paper(plant: &crate::Plant, n: usize) -> Self {
        let z = grid(n, plant.length);
        InitialState {
            alpha: z.iter().map(|&x| 0.5 * x * x).collect(),
            alpha_dot: vec![0.0; n + 1],
            theta: 0.0,
            theta_dot: 0.0,
            alpha_z: Some(z.clone()),
            alpha_dot_z: Some(vec![0.0; n + 1]),
        }
    }
}

fn check_clamped_nodal(name: &str, v: &[f64], n: usize) -> FmResult<()> {
    if v.len() != n + 1 {
        return Err(FmError::invalid(
            name,
            format!("{} values", v.len()),
            format!("must have n_nodes + 1 = {} nodal values", n + 1),
        ));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(FmError::invalid(
            format!("{name}.{}", i + 1),
            Num(v[i]),
            "must be a finite number",
        ));
    }
    if v[0] != 0.0 {
        return Err(FmError::invalid(
            format!("{name}.1"),
            Num(v[0]),
            "must be 0: the link is clamped to the hub at z = 0",
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn polynomial_values_and_slopes_are_exact_on_the_grid() {
        let s = InitialConfig::paper().on_grid(4, 2.0).unwrap();
        assert_eq!(s.alpha, vec![0.0, 0.125, 0.5, 1.125, 2.0]);
        assert_eq!(s.alpha_z.unwrap(), vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        assert_eq!(s.alpha_dot, vec![0.0; 5]);
        assert_eq!(s.alpha_dot_z.unwrap(), vec![0.0; 5]);
    }

    #[test]
    fn the_nodal_paper_state_is_the_polynomial_one() {
        let plant = crate::Plant::paper();
        for n in [4, 16, 33] {
            let s = InitialConfig::paper().on_grid(n, plant.length).unwrap();
            assert_eq!(s, InitialState::paper(&plant, n));
        }
    }

    #[test]
    fn clamp_rule_names_the_coefficient() {
        let p = InitialConfig::Polynomial(PolynomialState {
            alpha: vec![0.0, 0.3],
            ..Default::default()
        });
        match p.validate("initial") {
            Err(FmError::InvalidParameter { name, .. }) => assert_eq!(name, "initial.alpha.2"),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn nodal_length_and_clamp_are_checked() {
        for (alpha, name) in [
            (vec![0.0; 3], "initial.alpha"),
            (vec![1.0; 5], "initial.alpha.1"),
        ] {
            let bad = InitialConfig::Nodal(NodalState {
                alpha,
                ..Default::default()
            });
            assert!(matches!(
                bad.on_grid(4, 1.0),
                Err(FmError::InvalidParameter { name: n, .. }) if n == name
            ));
        }
    }
}
