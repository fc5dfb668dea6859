//! The set-up eigen-solves side by side, in one process: the dense
//! generalised solve through nalgebra (what `fm_core::modes` used for every
//! grid) and through faer (the same reduction R^{-1} K R^{-T}: Cholesky,
//! two triangular solves, self-adjoint eigenvalues), against the banded
//! iterative solves of `fm_core::modes` (omega_max, and the first 5 modes).
//! Finite-difference grids with the hub free; sizes count all unknowns
//! (beam + hub). Prints a Markdown table of the best of `reps` wall times.
//!
//! cargo run --release --manifest-path benches/eigen_faer/Cargo.toml

use std::time::Instant;

use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Mat, Par, Side};
use fm_core::beam::{Beam, Discretization};
use fm_core::modes;
use fm_core::Plant;

fn best<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut t_best = f64::INFINITY;
    let mut out = None;
    for _ in 0..reps {
        let t = Instant::now();
        let r = f();
        t_best = t_best.min(t.elapsed().as_secs_f64());
        out = Some(r);
    }
    (t_best, out.expect("reps > 0"))
}

/// omega^2, ascending, by faer: M = L L^T, B = L^{-1} K L^{-T}, eig(B).
fn faer_dense(beam: &Beam) -> Vec<f64> {
    let (m, k) = beam.dense_mass_stiffness();
    let n = m.nrows();
    let mf = Mat::<f64>::from_fn(n, n, |i, j| m[(i, j)]);
    let mut x = Mat::<f64>::from_fn(n, n, |i, j| k[(i, j)]);
    let llt = mf.llt(Side::Lower).expect("M is positive definite");
    let l = llt.L();
    solve_lower_triangular_in_place(l, x.as_mut(), Par::Seq);
    let mut y = x.transpose().to_owned();
    solve_lower_triangular_in_place(l, y.as_mut(), Par::Seq);
    let b = Mat::<f64>::from_fn(n, n, |i, j| 0.5 * (y[(i, j)] + y[(j, i)]));
    b.self_adjoint_eigenvalues(Side::Lower).expect("converges")
}

fn ms(t: f64) -> String {
    if t < 1e-2 {
        format!("{:.3}", t * 1e3)
    } else {
        format!("{:.1}", t * 1e3)
    }
}

fn main() {
    faer::set_global_parallelism(Par::Seq);
    let plant = Plant::paper();
    let fd = Discretization::FiniteDifference;
    println!("| unknowns | nalgebra dense | faer dense | omega_max, Lanczos + inertia | 5 modes, shift-invert Lanczos | rel. diff. omega_max (faer, iterative) vs nalgebra |");
    println!("|---:|---:|---:|---:|---:|---|");
    for unknowns in [16usize, 32, 64, 128, 512, 1000, 2000] {
        let n = unknowns - 1;
        let beam = Beam::new(&plant, n, fd).expect("valid grid");
        let reps = if unknowns <= 128 { 20 } else { 2 };
        let (t_na, na) = best(reps, || modes::dense_omega_squared(&beam, false).expect("dense"));
        let (t_fa, fa) = best(reps, || faer_dense(&beam));
        let (t_it, (_, hi)) = best(reps, || modes::omega_max_bounds(&beam).expect("bounds"));
        let (t_lo, _) = best(reps, || {
            modes::iterative_frequencies(&beam, 5, false, unknowns).expect("modes")
        });
        let w_na = na[na.len() - 1].sqrt();
        let w_fa = fa[fa.len() - 1].sqrt();
        println!(
            "| {unknowns} | {} ms | {} ms | {} ms | {} ms | {:.1e}, {:.1e} |",
            ms(t_na),
            ms(t_fa),
            ms(t_it),
            ms(t_lo),
            w_fa / w_na - 1.0,
            hi / w_na - 1.0
        );
    }
    // Grids the dense solves cannot reach.
    for (kind, n) in [(fd, 20_000), (fd, 1_000_000), (Discretization::Hermite, 1_000_000)] {
        let beam = Beam::new(&plant, n, kind).expect("valid grid");
        let (t_it, _) = best(1, || modes::omega_max_bounds(&beam).expect("bounds"));
        println!("| {} ({kind:?}, n = {n}) | - | - | {} ms | - | |", beam.ndof + 1, ms(t_it));
    }
}
