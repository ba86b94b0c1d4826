//! Checks against an implementation that shares no code with the solver: the paper's own eight
//! loop-closure equations (the Sec. 1.2 listing, constants verbatim) evaluated at the solver's
//! angles, a generic 8-unknown Newton on them, and the committed high-precision reference
//! (`tests/data/reference_random.csv`, made by `tests/data/gen_reference.py` with mpmath).

// The listing is kept verbatim (`850 * -1`, `850 * 0`) so it can be compared with the paper by eye,
// and the elimination indexes like the textbook it follows.
#![allow(clippy::neg_multiply, clippy::erasing_op, clippy::needless_range_loop)]

use shieldpose_kinematics::{Geometry, Status};
use std::f64::consts::PI;

/// The listing's forward system F(x) = 0 for x = theta1..theta8 (MATLAB x(1)..x(8)).
fn listing_residual(x: &[f64; 8], s1: f64, s2: f64) -> [f64; 8] {
    let t10 = PI - (265.0f64 / 478.0).atan();
    let t9 = (360.0f64 / 1680.0).atan();
    [
        990.0 * x[0].cos() + 260.4611 * x[2].cos() - 546.5428 * t10.cos() - 1125.0 * x[1].cos(),
        990.0 * x[0].sin() + 260.4611 * x[2].sin() - 546.5428 * t10.sin() - 1125.0 * x[1].sin(),
        850.0 * -1.0 + s1 * x[7].cos() - s2 * x[6].cos() - 1080.0 * x[5].cos(),
        850.0 * 0.0 + s1 * x[7].sin() - s2 * x[6].sin() - 1080.0 * x[5].sin(),
        1718.1385 * t9.cos() + 990.0 * x[0].cos() + 1175.3931 * x[3].cos() + 1580.0 * x[4].cos() - s1 * x[7].cos(),
        1718.1385 * t9.sin() + 990.0 * x[0].sin() + 1175.3931 * x[3].sin() + 1580.0 * x[4].sin() - s1 * x[7].sin(),
        0.00314 - x[4] + x[5],
        0.00122 - x[2] + x[3],
    ]
}

/// The listing's height: h = S1 sin(theta8) + 175 + 213 sin(theta6 - pi/2) + 2207 sin(theta6).
fn listing_height(x: &[f64; 8], s1: f64) -> f64 {
    s1 * x[7].sin() + 175.0 + 213.0 * (x[5] - PI / 2.0).sin() + 2207.0 * x[5].sin()
}

/// A plain Newton on the 8x8 listing system with a central-difference Jacobian and Gaussian
/// elimination: deliberately generic, the "peer" the structured solver replaces.
fn generic_newton(mut x: [f64; 8], s1: f64, s2: f64) -> Option<[f64; 8]> {
    for _ in 0..50 {
        let r = listing_residual(&x, s1, s2);
        if r.iter().all(|v| v.abs() < 1e-10) {
            return Some(x);
        }
        let mut a = [[0.0f64; 9]; 8];
        for j in 0..8 {
            let h = 1e-7;
            let (mut xp, mut xm) = (x, x);
            xp[j] += h;
            xm[j] -= h;
            let (rp, rm) = (listing_residual(&xp, s1, s2), listing_residual(&xm, s1, s2));
            for i in 0..8 {
                a[i][j] = (rp[i] - rm[i]) / (2.0 * h);
            }
        }
        for i in 0..8 {
            a[i][8] = -r[i];
        }
        for c in 0..8 {
            let piv = (c..8).max_by(|&p, &q| a[p][c].abs().total_cmp(&a[q][c].abs()))?;
            a.swap(c, piv);
            if a[c][c].abs() < 1e-14 {
                return None;
            }
            for rr in (c + 1)..8 {
                let f = a[rr][c] / a[c][c];
                for k in c..9 {
                    a[rr][k] -= f * a[c][k];
                }
            }
        }
        let mut dx = [0.0; 8];
        for c in (0..8).rev() {
            let s: f64 = ((c + 1)..8).map(|k| a[c][k] * dx[k]).sum();
            dx[c] = (a[c][8] - s) / a[c][c];
        }
        for i in 0..8 {
            x[i] += dx[i];
        }
    }
    None
}

/// Inputs the solver has not seen: a deterministic pseudo-random set over the whole stroke.
fn lcg_inputs(n: usize, seed: u64) -> Vec<(f64, f64)> {
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..n).map(|_| (1193.0 + 1071.0 * next(), 1193.0 + 1071.0 * next())).collect()
}

#[test]
fn solver_angles_satisfy_the_listing_equations() {
    let g = Geometry::paper();
    let mut checked = 0;
    for (s1, s2) in lcg_inputs(4000, 7) {
        let sol = g.forward_cold(s1, s2);
        let Some(pose) = sol.pose else { continue };
        let r = listing_residual(&pose.theta_rad, s1, s2);
        let worst = r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(worst < 1e-9, "S = ({s1}, {s2}): listing residual {worst:e}");
        let h = listing_height(&pose.theta_rad, s1);
        assert!((h - pose.height_mm).abs() < 1e-9, "height {h} vs {}", pose.height_mm);
        checked += 1;
    }
    assert!(checked > 1000, "only {checked} poses closed");
}

/// From a start perturbed by 0.02 rad in every angle, a generic Newton on the listing must come
/// back to the structured solver's answer (so it is a root of the paper's system, and the same
/// root a local solver finds near it).
#[test]
fn generic_newton_agrees() {
    let g = Geometry::paper();
    let mut agreed = 0;
    for (s1, s2) in lcg_inputs(300, 11) {
        let sol = g.forward_cold(s1, s2);
        if sol.status != Status::Converged {
            continue;
        }
        let pose = sol.pose.unwrap();
        let mut x0 = pose.theta_rad;
        for (k, v) in x0.iter_mut().enumerate() {
            *v += if k % 2 == 0 { 0.02 } else { -0.02 };
        }
        let x = generic_newton(x0, s1, s2).expect("generic Newton converges near the solution");
        let h = listing_height(&x, s1);
        assert!((h - pose.height_mm).abs() < 1e-7, "S = ({s1}, {s2}): generic h {h} vs {}", pose.height_mm);
        agreed += 1;
    }
    assert!(agreed > 100);
}

/// The committed mpmath reference (independent code, >= 30 digits), if present.
#[test]
fn matches_high_precision_reference() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/reference_random.csv");
    let Ok(text) = std::fs::read_to_string(path) else {
        panic!("missing {path}: run tests/data/gen_reference.py");
    };
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (ck, cs, cf, cr, ch, cp) =
        (col("kind"), col("status"), col("front_mm"), col("rear_mm"), col("height_mm"), col("pitch_deg"));
    let ct1 = col("theta1_rad");
    let g = Geometry::paper();
    let (mut nf, mut ni, mut nbad) = (0, 0, 0);
    for line in lines.filter(|l| !l.trim().is_empty()) {
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| f[i].parse::<f64>().unwrap();
        match (f[ck], f[cs]) {
            ("forward", "converged") => {
                let sol = g.forward_cold(num(cf), num(cr));
                let pose = sol.pose.unwrap_or_else(|| panic!("{line}: {}", sol.status));
                assert!((pose.height_mm - num(ch)).abs() < 1e-8, "{line}: h = {}", pose.height_mm);
                assert!((pose.pitch_deg() - num(cp)).abs() < 1e-9, "{line}: pitch = {}", pose.pitch_deg());
                for k in 0..8 {
                    let d = (pose.theta_rad[k] - num(ct1 + k)).abs();
                    assert!(d < 1e-10 || (d - 2.0 * PI).abs() < 1e-10, "{line}: theta{}", k + 1);
                }
                nf += 1;
            }
            ("forward", _) => {
                let sol = g.forward_cold(num(cf), num(cr));
                assert!(sol.pose.is_none(), "{line}: solver found a pose {:?}", sol.pose);
                nbad += 1;
            }
            ("inverse", "converged") => {
                let sol = g.inverse(num(ch), num(cp).to_radians());
                let pose = sol.pose.unwrap_or_else(|| panic!("{line}: {}", sol.status));
                assert!((pose.front_mm - num(cf)).abs() < 1e-8, "{line}: S1 = {}", pose.front_mm);
                assert!((pose.rear_mm - num(cr)).abs() < 1e-8, "{line}: S2 = {}", pose.rear_mm);
                ni += 1;
            }
            _ => {}
        }
    }
    assert!(nf > 100 && ni > 100, "reference too small: {nf} forward, {ni} inverse, {nbad} infeasible");
}
