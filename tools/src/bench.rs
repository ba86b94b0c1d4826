//! `shieldpose bench`: per-solve timings of the warm and cold forward and the inverse solver on
//! an input file, as JSON for `bench/peer_fsolve.py` (criterion benches live in
//! `kinematics/benches`).
//!
//! Each solve is timed alone with the monotonic clock; the clock's own cost (the median of
//! back-to-back reads, measured first) is subtracted, so the figures are the solver's.
//!
//! `warm_batch_forward_ns` is the per-support time of
//! [`Geometry::forward_batch`](shieldpose_kinematics::Geometry::forward_batch), the daemon's way
//! of solving a face: `FORWARD_BATCH` supports each warm along the same trajectory, started
//! at evenly spread rows (so the lanes hold different poses), one call timed at a time and
//! divided by the number of supports in it.

use crate::{Common, Failure};
use anyhow::{Context, anyhow};
use shieldpose_config::SupportConfig;
use shieldpose_kinematics::{FORWARD_BATCH, Solution, WarmStart};
use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

/// Arguments of `shieldpose bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// CSV with header `front_mm,rear_mm`: a trajectory (rows in order, for the warm solve).
    #[arg(long, value_name = "FILE.csv")]
    input: PathBuf,
    /// Passes over the input.
    #[arg(long, default_value_t = 20)]
    repeat: usize,
    #[command(flatten)]
    common: Common,
}

fn stats(mut v: Vec<f64>) -> serde_json::Value {
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    serde_json::json!({ "median": q(0.5), "p99": q(0.99), "min": v[0], "samples": v.len() })
}

/// Runs the command.
pub fn run(a: BenchArgs) -> Result<(), Failure> {
    let cfg = SupportConfig::load_or_default(a.common.geometry.as_deref())?;
    let g = cfg.geometry;
    let text = std::fs::read_to_string(&a.input).with_context(|| format!("{}: cannot read", a.input.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').map(str::trim).collect();
    let (fi, ri) = header
        .iter()
        .position(|h| *h == "front_mm")
        .zip(header.iter().position(|h| *h == "rear_mm"))
        .ok_or_else(|| anyhow!("{}: header must have front_mm and rear_mm", a.input.display()))?;
    let rows: Vec<(f64, f64)> = lines
        .filter_map(|l| {
            let f: Vec<&str> = l.split(',').map(str::trim).collect();
            Some((f.get(fi)?.parse().ok()?, f.get(ri)?.parse().ok()?))
        })
        .collect();
    if rows.is_empty() {
        return Err(anyhow!("{}: no rows", a.input.display()).into());
    }
    let targets: Vec<(f64, f64)> =
        rows.iter().filter_map(|&(f, r)| g.forward_cold(f, r).pose.map(|p| (p.height_mm, p.pitch_rad))).collect();
    // Clock overhead: median of back-to-back reads.
    let mut over: Vec<f64> = (0..10_000)
        .map(|_| {
            let t = Instant::now();
            black_box(());
            t.elapsed().as_nanos() as f64
        })
        .collect();
    over.sort_by(f64::total_cmp);
    let clock = over[over.len() / 2];
    let (mut warm_ns, mut cold_ns, mut inv_ns) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..a.repeat.max(1) {
        let mut warm = WarmStart::default();
        let _ = g.forward(rows[0].0, rows[0].1, &mut warm);
        for &(f, r) in &rows[1..] {
            let t = Instant::now();
            black_box(g.forward(black_box(f), black_box(r), &mut warm));
            warm_ns.push((t.elapsed().as_nanos() as f64 - clock).max(0.0));
        }
        for &(f, r) in &rows {
            let t = Instant::now();
            black_box(g.forward_cold(black_box(f), black_box(r)));
            cold_ns.push((t.elapsed().as_nanos() as f64 - clock).max(0.0));
        }
        for &(h, p) in &targets {
            let t = Instant::now();
            black_box(g.inverse(black_box(h), black_box(p)));
            inv_ns.push((t.elapsed().as_nanos() as f64 - clock).max(0.0));
        }
    }
    let mut batch_ns = Vec::new();
    let n = rows.len();
    for _ in 0..a.repeat.max(1) {
        let start: [usize; FORWARD_BATCH] = core::array::from_fn(|j| j * n / FORWARD_BATCH);
        let mut warm = [WarmStart::default(); FORWARD_BATCH];
        let mut out = [Solution::default(); FORWARD_BATCH];
        for j in 0..FORWARD_BATCH {
            let _ = g.forward(rows[start[j]].0, rows[start[j]].1, &mut warm[j]);
        }
        for step in 1..n {
            let front = start.map(|s| rows[(s + step) % n].0);
            let rear = start.map(|s| rows[(s + step) % n].1);
            let t = Instant::now();
            g.forward_batch(black_box(&front), black_box(&rear), &mut warm, &mut out);
            black_box(&out);
            batch_ns.push((t.elapsed().as_nanos() as f64 - clock).max(0.0) / FORWARD_BATCH as f64);
        }
    }
    if warm_ns.is_empty() || inv_ns.is_empty() || batch_ns.is_empty() {
        return Err(anyhow!("{}: too few solvable rows to time", a.input.display()).into());
    }
    let out = serde_json::json!({
        "n": rows.len(),
        "repeat": a.repeat,
        "clock_overhead_ns": clock,
        "warm_forward_ns": stats(warm_ns),
        "warm_batch_forward_ns": stats(batch_ns),
        "batch_supports": FORWARD_BATCH,
        "cold_forward_ns": stats(cold_ns),
        "inverse_ns": stats(inv_ns),
    });
    println!(
        "{}",
        if a.common.json { serde_json::to_string(&out) } else { serde_json::to_string_pretty(&out) }
            .map_err(anyhow::Error::from)?
    );
    Ok(())
}
