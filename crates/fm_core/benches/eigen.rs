//! The set-up eigen-solves over grid sizes: the explicit scheme's omega_max
//! (Lanczos and inertia bracket), the first 5 modes (shift-invert Lanczos),
//! and the dense solve where it is still cheap, as the baseline to read them
//! against. Finite differences, hub free.
//! Run: `cargo bench -p fm_core --bench eigen`.
#![allow(clippy::expect_used)] // fixed, known-valid inputs

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use fm_core::beam::{Beam, Discretization};
use fm_core::modes;
use fm_core::Plant;
use std::hint::black_box;

const GRIDS: [usize; 4] = [127, 999, 19_999, 199_999];
/// Largest grid of the dense baseline (O(N^3): 0.15 s at 511 intervals).
const DENSE_UP_TO: usize = 511;

fn bench_eigen(c: &mut Criterion) {
    let plant = Plant::paper();
    let fd = Discretization::FiniteDifference;
    let mut group = c.benchmark_group("eigen");
    group.sample_size(10);
    for &n in GRIDS.iter().chain([DENSE_UP_TO].iter()) {
        let beam = Beam::new(&plant, n, fd).expect("valid grid");
        let unknowns = n + 1;
        if n <= DENSE_UP_TO {
            group.bench_with_input(BenchmarkId::new("dense", unknowns), &n, |b, _| {
                b.iter(|| black_box(modes::dense_omega_squared(&beam, false).expect("dense")))
            });
        }
        group.bench_with_input(BenchmarkId::new("omega_max", unknowns), &n, |b, _| {
            b.iter(|| black_box(modes::omega_max_bounds(&beam).expect("omega_max")))
        });
        if n < 100_000 {
            group.bench_with_input(BenchmarkId::new("modes5", unknowns), &n, |b, _| {
                b.iter(|| {
                    black_box(
                        modes::iterative_frequencies(&beam, 5, false, 64).expect("five modes"),
                    )
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_eigen);
criterion_main!(benches);
