//! Criterion benchmarks of the solvers: warm forward along a trajectory (0.5 mm steps, as a
//! sensor stream moves), one support at a time and `FORWARD_BATCH` at once, cold forward,
//! inverse, and the attitude Jacobian.
//!
//! Run: `cargo bench -p shieldpose-kinematics`. The peer (SciPy's fsolve on the paper's 8-equation
//! system) is `bench/peer_fsolve.py`, which also runs `shieldpose bench` in the same run.

use criterion::{Criterion, criterion_group, criterion_main};
use shieldpose_kinematics::{FORWARD_BATCH, Geometry, Solution, WarmStart};
use std::hint::black_box;

/// A smooth trajectory through the working range: both columns move ~0.5 mm per step, out of
/// phase so the canopy pitches as well.
fn trajectory(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|k| {
            let t = k as f64 / n as f64 * std::f64::consts::TAU;
            (1750.0 + 330.0 * t.sin(), 1750.0 + 330.0 * (t + 0.3).sin())
        })
        .collect()
}

fn benches(c: &mut Criterion) {
    let g = Geometry::paper();
    let path = trajectory(4000);
    c.bench_function("forward_warm", |b| {
        let mut warm = WarmStart::default();
        let mut k = 0usize;
        b.iter(|| {
            let (f, r) = path[k % path.len()];
            k += 1;
            black_box(g.forward(black_box(f), black_box(r), &mut warm))
        })
    });
    // FORWARD_BATCH supports, each on the same trajectory a quarter turn (or 1/N) apart: one call
    // solves them all, so the time per support is the reported time over FORWARD_BATCH.
    c.bench_function("forward_warm_batch", |b| {
        let mut warm = [WarmStart::default(); FORWARD_BATCH];
        let mut out = [Solution::default(); FORWARD_BATCH];
        let offset = path.len() / FORWARD_BATCH;
        let mut k = 0usize;
        b.iter(|| {
            let at = |j: usize| path[(k + j * offset) % path.len()];
            let front = std::array::from_fn(|j| at(j).0);
            let rear = std::array::from_fn(|j| at(j).1);
            k += 1;
            g.forward_batch(black_box(&front), black_box(&rear), &mut warm, &mut out);
            black_box(&out);
        })
    });
    c.bench_function("forward_cold", |b| {
        let mut k = 0usize;
        b.iter(|| {
            let (f, r) = path[(k * 37) % path.len()];
            k += 1;
            black_box(g.forward_cold(black_box(f), black_box(r)))
        })
    });
    let targets: Vec<(f64, f64)> =
        path.iter().filter_map(|&(f, r)| g.forward_cold(f, r).pose.map(|p| (p.height_mm, p.pitch_rad))).collect();
    c.bench_function("inverse", |b| {
        let mut k = 0usize;
        b.iter(|| {
            let (h, p) = targets[k % targets.len()];
            k += 1;
            black_box(g.inverse(black_box(h), black_box(p)))
        })
    });
    let pose = g.forward_cold(2000.0, 1990.0).pose.unwrap();
    c.bench_function("attitude_jacobian", |b| b.iter(|| black_box(g.attitude_jacobian(black_box(&pose)))));
}

criterion_group!(solve, benches);
criterion_main!(solve);
