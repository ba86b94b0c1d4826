//! Iteration counts of the warm and cold forward solves along a trajectory (a profiling aid:
//! run it under `valgrind --tool=callgrind` for instruction counts per solve).
use shieldpose_kinematics::{Geometry, WarmStart};
fn main() {
    let g = Geometry::paper();
    let cold = std::env::args().any(|a| a == "--cold");
    let n = 4000;
    let mut warm = WarmStart::default();
    let mut hist = [0usize; 12];
    for k in 0..n {
        let t = k as f64 / n as f64 * std::f64::consts::TAU;
        let (f, r) = (1750.0 + 330.0 * t.sin(), 1750.0 + 330.0 * (t + 0.3).sin());
        let s = if cold { g.forward_cold(f, r) } else { g.forward(f, r, &mut warm) };
        hist[(s.iterations as usize).min(11)] += 1;
    }
    println!("iterations histogram ({}): {hist:?}", if cold { "cold" } else { "warm" });
}
