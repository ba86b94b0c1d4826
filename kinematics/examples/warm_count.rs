//! Instruction-count driver for the warm forward solve: `N` warm solves along the criterion
//! bench's trajectory (0.5 mm steps). Run under callgrind twice (e.g. N = 0 and N = 200000) and
//! divide the difference by N for instructions per warm solve, a figure immune to the machine's
//! speed drift: `valgrind --tool=callgrind target/release/examples/warm_count 200000`.
//!
//! `warm_count N batch` makes the same count for `Geometry::forward_batch`: `N` solves in
//! `N / FORWARD_BATCH` calls, each support on the trajectory a `1 / FORWARD_BATCH` turn apart from
//! the next (as the criterion bench `forward_warm_batch`).

use shieldpose_kinematics::{FORWARD_BATCH, Geometry, Solution, WarmStart};
use std::hint::black_box;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(100_000);
    let g = Geometry::paper();
    let steps = 4000;
    let path: Vec<(f64, f64)> = (0..steps)
        .map(|k| {
            let t = k as f64 / steps as f64 * std::f64::consts::TAU;
            (1750.0 + 330.0 * t.sin(), 1750.0 + 330.0 * (t + 0.3).sin())
        })
        .collect();
    if std::env::args().nth(2).as_deref() == Some("batch") {
        let mut warm = [WarmStart::default(); FORWARD_BATCH];
        let offset = steps / FORWARD_BATCH;
        let at = |k: usize, j: usize| path[(k + j * offset) % steps];
        let mut out = [Solution::default(); FORWARD_BATCH];
        let call = |k: usize, warm: &mut [WarmStart; FORWARD_BATCH], out: &mut [Solution; FORWARD_BATCH]| {
            let front = std::array::from_fn(|j| at(k, j).0);
            let rear = std::array::from_fn(|j| at(k, j).1);
            g.forward_batch(black_box(&front), black_box(&rear), warm, out)
        };
        call(0, &mut warm, &mut out);
        let (mut iterations, mut height) = (0u64, 0.0);
        for k in 1..=n / FORWARD_BATCH {
            call(k, &mut warm, &mut out);
            for sol in &out {
                iterations += u64::from(sol.iterations);
                height += sol.pose.map_or(0.0, |p| p.height_mm);
            }
        }
        println!(
            "{n} warm solves in batches of {FORWARD_BATCH}, {iterations} Newton iterations, height sum {height:.6}"
        );
        return;
    }
    let mut warm = WarmStart::default();
    // The first solve is cold; start counting from a warm state.
    black_box(g.forward(path[0].0, path[0].1, &mut warm));
    let mut iterations = 0u64;
    let mut height = 0.0;
    for k in 1..=n {
        let (f, r) = path[k % steps];
        let sol = g.forward(black_box(f), black_box(r), &mut warm);
        iterations += u64::from(sol.iterations);
        height += sol.pose.map_or(0.0, |p| p.height_mm);
    }
    println!("{n} warm solves, {iterations} Newton iterations, height sum {height:.6}");
    // `warm_count N time`: also the best of 15 timed passes over the path (ns per warm solve).
    if std::env::args().nth(2).as_deref() == Some("time") {
        let mut best = f64::INFINITY;
        for _ in 0..15 {
            let t0 = std::time::Instant::now();
            for k in 0..n {
                let (f, r) = path[k % steps];
                black_box(g.forward(black_box(f), black_box(r), &mut warm));
            }
            best = best.min(t0.elapsed().as_nanos() as f64 / n as f64);
        }
        println!("best {best:.1} ns per warm solve");
    }
}
