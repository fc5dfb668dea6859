//! Distributed disturbance F(z, t), evaluated at the grid nodes z_0..z_N
//! inside the step loop (no callback into the caller per step).

use crate::error::{FmError, FmResult, Num};
use crate::schema::{join, Rule};
use crate::{kinds, params};

kinds! {
    /// How F(z, t) is given; at `disturbance` in a scenario.
    pub enum DisturbanceConfig {
        None(NoDisturbance) = "none",
        SineSeries(SineSeries) = "sine_series",
        Separable(Separable) = "separable",
        Field(Field) = "field",
    }
}

/// Most harmonics a sine series may have.
pub const MAX_HARMONICS: usize = 64;

params! {
    /// F(z, t) = 0.
    pub struct NoDisturbance {}
}

params! {
    /// F(z, t) = scale z (offset + sum_k a_k sin(k omega z t)), k = 1..K.
    /// The defaults are the paper's F = [0.6 + sin(pi z t) + sin(2 pi z t)
    /// + sin(3 pi z t)] z / 100. Evaluated with one sin/cos pair per step
    /// (node angles by rotation, harmonics by recurrence).
    pub struct SineSeries {
        /// Constant part of the bracket.
        pub offset: f64 = 0.6, Rule::Finite;
        /// Amplitudes a_1..a_K of the harmonics (at most 64).
        pub amplitudes: Vec<f64> = vec![1.0, 1.0, 1.0], Rule::Finite;
        /// Base frequency omega [rad/(m s)].
        pub omega: f64 = std::f64::consts::PI, Rule::Finite;
        /// Overall scale [N/m^2].
        pub scale: f64 = 0.01, Rule::Finite;
    }
    check(p, path) {
        if p.amplitudes.len() > MAX_HARMONICS {
            return Err(FmError::invalid(
                join(path, "amplitudes"),
                format!("{} values", p.amplitudes.len()),
                format!("at most {MAX_HARMONICS} harmonics"),
            ));
        }
        Ok(())
    }
}

params! {
    /// F(z_i, t) = profile_i s(t): a nodal profile (n_nodes + 1 values, node
    /// 0 first) times a series sampled every `dt` from t = 0, linearly
    /// interpolated; the series must cover the run.
    pub struct Separable {
        /// Nodal values of the profile [N/m].
        pub profile: Vec<f64> = Vec::new(), Rule::Nodal;
        /// Sample period of the series [s].
        pub dt: f64 = 1.0, Rule::Positive;
        /// The time factor s(k dt).
        pub series: Vec<f64> = Vec::new(), Rule::Finite;
    }
    check(p, path) {
        if p.series.is_empty() {
            return Err(FmError::invalid(join(path, "series"), "[]", "must not be empty"));
        }
        Ok(())
    }
}

params! {
    /// Tabulated F: `values[k][i]` = F(z_i, k dt), one row of n_nodes + 1
    /// nodal values every `dt` from t = 0, linearly interpolated in time; must
    /// cover the run.
    pub struct Field {
        /// Sample period of the rows [s].
        pub dt: f64 = 1.0, Rule::Positive;
        /// Rows of nodal values [N/m].
        pub values: Vec<Vec<f64>> = Vec::new(), Rule::Finite;
    }
    check(p, path) {
        if p.values.is_empty() {
            return Err(FmError::invalid(join(path, "values"), "[]", "must not be empty"));
        }
        Ok(())
    }
}

impl DisturbanceConfig {
    /// The paper's F(z, t) (Section IV).
    pub fn paper() -> Self {
        DisturbanceConfig::SineSeries(SineSeries::default())
    }
}

/// A validated disturbance bound to a grid.
#[derive(Debug, Clone)]
pub struct Disturbance {
    kind: Kind,
    n: usize,
    h: f64,
}

#[derive(Debug, Clone)]
enum Kind {
    Zero,
    Sines {
        offset: f64,
        amps: Vec<f64>,
        omega: f64,
        scale: f64,
    },
    Separable {
        profile: Vec<f64>,
        dt: f64,
        series: Vec<f64>,
    },
    Field {
        dt: f64,
        rows: usize,
        values: Vec<f64>,
    },
}

fn covers(name: &str, samples: usize, dt: f64, t_end: f64) -> FmResult<()> {
    let span = (samples.saturating_sub(1)) as f64 * dt;
    if span + 1e-12 * dt.max(t_end) < t_end {
        return Err(FmError::invalid(
            name,
            format!("{samples} samples every {} s", Num(dt)),
            format!(
                "must cover the run: spans {} s < t_end = {} s",
                Num(span),
                Num(t_end)
            ),
        ));
    }
    Ok(())
}

/// Linear interpolation position in a uniformly sampled series: (index, weight of index+1).
fn locate(t: f64, dt: f64, samples: usize) -> (usize, f64) {
    let x = (t / dt).max(0.0);
    let last = samples.saturating_sub(1);
    if samples < 2 || x >= last as f64 {
        return (last, 0.0);
    }
    let i = x.floor() as usize;
    (i, x - i as f64)
}

impl Disturbance {
    /// Validates `cfg` for a grid of `n` intervals of width `h` and a run to `t_end`.
    pub fn new(cfg: &DisturbanceConfig, n: usize, h: f64, t_end: f64) -> FmResult<Self> {
        cfg.validate("disturbance")?;
        let nodes = n + 1;
        let kind = match cfg {
            DisturbanceConfig::None(_) => Kind::Zero,
            DisturbanceConfig::SineSeries(p) => Kind::Sines {
                offset: p.offset,
                amps: p.amplitudes.clone(),
                omega: p.omega,
                scale: p.scale,
            },
            DisturbanceConfig::Separable(p) => {
                if p.profile.len() != nodes {
                    return Err(FmError::invalid(
                        "disturbance.profile",
                        format!("{} values", p.profile.len()),
                        format!("must have n_nodes + 1 = {nodes} nodal values"),
                    ));
                }
                covers("disturbance.series", p.series.len(), p.dt, t_end)?;
                Kind::Separable {
                    profile: p.profile.clone(),
                    dt: p.dt,
                    series: p.series.clone(),
                }
            }
            DisturbanceConfig::Field(p) => {
                if let Some(k) = p.values.iter().position(|row| row.len() != nodes) {
                    return Err(FmError::invalid(
                        format!("disturbance.values.{}", k + 1),
                        format!("{} values", p.values[k].len()),
                        format!("each row must have n_nodes + 1 = {nodes} nodal values"),
                    ));
                }
                let rows = p.values.len();
                covers("disturbance.values", rows, p.dt, t_end)?;
                Kind::Field {
                    dt: p.dt,
                    rows,
                    values: p.values.concat(),
                }
            }
        };
        Ok(Disturbance { kind, n, h })
    }

    pub fn is_zero(&self) -> bool {
        matches!(self.kind, Kind::Zero)
    }

    /// The load a step holds: F at the mean of its nodal values `f0` at the
    /// step's start and `f1` at its end, into `out`, as the trapezoidal rule
    /// takes it (second order in dt).
    #[inline(always)]
    pub fn step_mean(f0: &[f64], f1: &[f64], out: &mut [f64]) {
        for ((m, a), b) in out.iter_mut().zip(f0).zip(f1) {
            *m = 0.5 * (a + b);
        }
    }

    /// Writes F(z_j, t) at the nodes j = 0..N into `out` (N + 1 values).
    pub fn eval(&self, t: f64, out: &mut [f64]) {
        debug_assert_eq!(out.len(), self.n + 1);
        match &self.kind {
            Kind::Zero => out.iter_mut().for_each(|f| *f = 0.0),
            Kind::Sines {
                offset,
                amps,
                omega,
                scale,
            } => {
                // sin(k omega z_i t) with z_i = i h: the angle is i*phi, phi = omega h t.
                // One sin_cos per call; the node angles follow by rotation and the
                // harmonics by the Chebyshev recurrence
                // sin((k+1)x) = 2 cos(x) sin(kx) - sin((k-1)x).
                let (s1, c1) = (omega * self.h * t).sin_cos();
                // F vanishes at the hub (the factor z).
                out[0] = 0.0;
                let (mut s, mut c) = (0.0_f64, 1.0_f64);
                for (j, f) in out.iter_mut().enumerate().skip(1) {
                    let (sn, cn) = (s * c1 + c * s1, c * c1 - s * s1);
                    s = sn;
                    c = cn;
                    let mut sum = *offset;
                    let (mut sk_1, mut sk) = (0.0, s);
                    for a in amps {
                        sum += a * sk;
                        let next = 2.0 * c * sk - sk_1;
                        sk_1 = sk;
                        sk = next;
                    }
                    let z = j as f64 * self.h;
                    *f = scale * z * sum;
                }
            }
            Kind::Separable {
                profile,
                dt,
                series,
            } => {
                let (i, a) = locate(t, *dt, series.len());
                let s = if a > 0.0 {
                    series[i] * (1.0 - a) + series[i + 1] * a
                } else {
                    series[i]
                };
                for (f, p) in out.iter_mut().zip(profile) {
                    *f = p * s;
                }
            }
            Kind::Field { dt, rows, values } => {
                let (i, a) = locate(t, *dt, *rows);
                let w = self.n + 1;
                let r0 = &values[i * w..(i + 1) * w];
                if a > 0.0 {
                    let r1 = &values[(i + 1) * w..(i + 2) * w];
                    for ((f, x0), x1) in out.iter_mut().zip(r0).zip(r1) {
                        *f = x0 * (1.0 - a) + x1 * a;
                    }
                } else {
                    out.copy_from_slice(r0);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sine_series_matches_direct_evaluation() {
        let n = 400;
        let h = 0.419 / n as f64;
        let d = Disturbance::new(&DisturbanceConfig::paper(), n, h, 10.0).unwrap();
        let mut f = vec![0.0; n + 1];
        for &t in &[0.0, 0.013, 1.7, 9.99, 123.4] {
            d.eval(t, &mut f);
            for (j, fj) in f.iter().enumerate() {
                let z = j as f64 * h;
                let pi = std::f64::consts::PI;
                let exact = (0.6
                    + (pi * z * t).sin()
                    + (2.0 * pi * z * t).sin()
                    + (3.0 * pi * z * t).sin())
                    * z
                    / 100.0;
                // Rotation recurrence error grows like j * eps * (angle growth).
                assert!((fj - exact).abs() < 1e-12, "t={t} j={j}: {fj} vs {exact}");
            }
        }
    }

    #[test]
    fn separable_and_field_interpolate_linearly() {
        let n = 4;
        let h = 0.25;
        let profile = vec![0.0, 1.0, 2.0, 3.0, 4.0];
        let d = Disturbance::new(
            &DisturbanceConfig::Separable(Separable {
                profile: profile.clone(),
                dt: 0.5,
                series: vec![0.0, 1.0, 3.0],
            }),
            n,
            h,
            1.0,
        )
        .unwrap();
        let mut f = vec![0.0; n + 1];
        d.eval(0.75, &mut f);
        assert_eq!(f, vec![0.0, 2.0, 4.0, 6.0, 8.0]);
        let values: Vec<Vec<f64>> = (0..2)
            .map(|r| (0..5).map(move |i| (r * 10 + i) as f64).collect())
            .collect();
        let d = Disturbance::new(
            &DisturbanceConfig::Field(Field { dt: 1.0, values }),
            n,
            h,
            1.0,
        )
        .unwrap();
        d.eval(0.5, &mut f);
        assert_eq!(f, vec![5.0, 6.0, 7.0, 8.0, 9.0]);
    }

    #[test]
    fn short_or_mis_sized_data_is_refused() {
        let e = Disturbance::new(
            &DisturbanceConfig::Separable(Separable {
                profile: vec![0.0; 5],
                dt: 0.1,
                series: vec![1.0; 5],
            }),
            4,
            0.25,
            1.0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("disturbance.series"));
        let e = Disturbance::new(
            &DisturbanceConfig::Field(Field {
                dt: 0.1,
                values: vec![vec![0.0; 5], vec![0.0; 2]],
            }),
            4,
            0.25,
            0.0,
        )
        .unwrap_err();
        // The short row is named (1-based), not silently reshaped.
        assert!(e.to_string().contains("disturbance.values.2"), "{e}");
    }
}
