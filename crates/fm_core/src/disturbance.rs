//! Distributed disturbance F(z, t), evaluated at the grid nodes z_0..z_N
//! inside the step loop (no callback into the caller per step).

use serde::{Deserialize, Serialize};

use crate::error::{check, FmError, FmResult, Num};

/// How F(z, t) is given. Dict form: {"kind": "sine_series", ...}.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceConfig {
    /// F = 0.
    None,
    /// F(z,t) = scale * z * (offset + sum_k a_k sin(k omega z t)), k = 1..K.
    /// The paper's F is offset 0.6, a = [1, 1, 1], omega = pi, scale = 1/100.
    SineSeries {
        offset: f64,
        amplitudes: Vec<f64>,
        omega: f64,
        scale: f64,
    },
    /// F(z_i, t) = profile_i * s(t): nodal profile (N+1 values, node 0 first)
    /// times a series sampled every `dt`, linearly interpolated.
    Separable {
        profile: Vec<f64>,
        dt: f64,
        series: Vec<f64>,
    },
    /// Tabulated field: `values` holds rows of N+1 nodal values, one row every
    /// `dt` from t = 0, linearly interpolated in time.
    Field { dt: f64, values: Vec<f64> },
}

impl DisturbanceConfig {
    pub fn paper() -> Self {
        DisturbanceConfig::SineSeries {
            offset: 0.6,
            amplitudes: vec![1.0, 1.0, 1.0],
            omega: std::f64::consts::PI,
            scale: 0.01,
        }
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
        let nodes = n + 1;
        let kind = match cfg {
            DisturbanceConfig::None => Kind::Zero,
            DisturbanceConfig::SineSeries {
                offset,
                amplitudes,
                omega,
                scale,
            } => {
                check::finite("disturbance.offset", *offset)?;
                check::all_finite("disturbance.amplitudes", amplitudes)?;
                check::finite("disturbance.omega", *omega)?;
                check::finite("disturbance.scale", *scale)?;
                if amplitudes.len() > 64 {
                    return Err(FmError::invalid(
                        "disturbance.amplitudes",
                        amplitudes.len(),
                        "at most 64 harmonics",
                    ));
                }
                Kind::Sines {
                    offset: *offset,
                    amps: amplitudes.clone(),
                    omega: *omega,
                    scale: *scale,
                }
            }
            DisturbanceConfig::Separable {
                profile,
                dt,
                series,
            } => {
                if profile.len() != nodes {
                    return Err(FmError::invalid(
                        "disturbance.profile",
                        format!("{} values", profile.len()),
                        format!("must have n_nodes + 1 = {nodes} nodal values"),
                    ));
                }
                check::all_finite("disturbance.profile", profile)?;
                check::positive("disturbance.dt", *dt)?;
                if series.is_empty() {
                    return Err(FmError::invalid(
                        "disturbance.series",
                        "[]",
                        "must not be empty",
                    ));
                }
                check::all_finite("disturbance.series", series)?;
                covers("disturbance.series", series.len(), *dt, t_end)?;
                Kind::Separable {
                    profile: profile.clone(),
                    dt: *dt,
                    series: series.clone(),
                }
            }
            DisturbanceConfig::Field { dt, values } => {
                check::positive("disturbance.dt", *dt)?;
                if values.is_empty() || values.len() % nodes != 0 {
                    return Err(FmError::invalid(
                        "disturbance.values",
                        format!("{} values", values.len()),
                        format!("must hold whole rows of n_nodes + 1 = {nodes} nodal values"),
                    ));
                }
                check::all_finite("disturbance.values", values)?;
                let rows = values.len() / nodes;
                covers("disturbance.values", rows, *dt, t_end)?;
                Kind::Field {
                    dt: *dt,
                    rows,
                    values: values.clone(),
                }
            }
        };
        Ok(Disturbance { kind, n, h })
    }

    pub fn is_zero(&self) -> bool {
        matches!(self.kind, Kind::Zero)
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
            &DisturbanceConfig::Separable {
                profile: profile.clone(),
                dt: 0.5,
                series: vec![0.0, 1.0, 3.0],
            },
            n,
            h,
            1.0,
        )
        .unwrap();
        let mut f = vec![0.0; n + 1];
        d.eval(0.75, &mut f);
        assert_eq!(f, vec![0.0, 2.0, 4.0, 6.0, 8.0]);
        let values: Vec<f64> = (0..2)
            .flat_map(|r| (0..5).map(move |i| (r * 10 + i) as f64))
            .collect();
        let d = Disturbance::new(&DisturbanceConfig::Field { dt: 1.0, values }, n, h, 1.0).unwrap();
        d.eval(0.5, &mut f);
        assert_eq!(f, vec![5.0, 6.0, 7.0, 8.0, 9.0]);
    }

    #[test]
    fn short_or_mis_sized_data_is_refused() {
        let e = Disturbance::new(
            &DisturbanceConfig::Separable {
                profile: vec![0.0; 5],
                dt: 0.1,
                series: vec![1.0; 5],
            },
            4,
            0.25,
            1.0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("disturbance.series"));
        let e = Disturbance::new(
            &DisturbanceConfig::Field {
                dt: 0.1,
                values: vec![0.0; 7],
            },
            4,
            0.25,
            0.0,
        )
        .unwrap_err();
        assert!(e.to_string().contains("disturbance.values"));
    }
}
