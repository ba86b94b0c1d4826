//! Round-trip properties over the whole workspace (proptest), the cold start on a dense grid of
//! the full stroke range, infeasible inputs, the Jacobian against finite differences, and the
//! statics' equilibrium.

use proptest::prelude::*;
use shieldpose_kinematics::{Geometry, Status, WarmStart, propagate_sigma};

fn stroke() -> std::ops::RangeInclusive<f64> {
    let c = Geometry::paper().params().columns;
    c.min_length_mm..=c.max_length_mm
}

proptest! {
    // About a fifth of the (S1, S2) square does not close or leaves the pitch limit, so the
    // Jacobian test rejects about 1000 draws for its 4000 cases, right at proptest's default
    // limit of 1024 rejects (it failed CI once on a draw of more): allow far more.
    #![proptest_config(ProptestConfig { cases: 4000, max_global_rejects: 20_000, ..ProptestConfig::default() })]

    /// inverse(forward(S)) == S within 1e-8 mm wherever the forward solve closes.
    #[test]
    fn inverse_of_forward(s1 in stroke(), s2 in stroke()) {
        let g = Geometry::paper();
        let sol = g.forward_cold(s1, s2);
        if sol.status == Status::Converged {
            let pose = sol.pose.unwrap();
            let back = g.inverse(pose.height_mm, pose.pitch_rad);
            prop_assert_eq!(back.status, Status::Converged);
            let bp = back.pose.unwrap();
            prop_assert!((bp.front_mm - s1).abs() < 1e-8, "S1 {} -> {}", s1, bp.front_mm);
            prop_assert!((bp.rear_mm - s2).abs() < 1e-8, "S2 {} -> {}", s2, bp.rear_mm);
        } else if sol.pose.is_none() {
            prop_assert_eq!(sol.status, Status::CannotClose);
        }
    }

    /// forward(inverse(h, pitch)) == (h, pitch) within 1e-8 mm / 1e-9 deg.
    #[test]
    fn forward_of_inverse(h in 1500.0f64..2700.0, pitch_deg in -15.0f64..15.0) {
        let g = Geometry::paper();
        let sol = g.inverse(h, pitch_deg.to_radians());
        if sol.status == Status::Converged {
            let pose = sol.pose.unwrap();
            let fwd = g.forward_cold(pose.front_mm, pose.rear_mm).pose.expect("forward closes");
            prop_assert!((fwd.height_mm - h).abs() < 1e-8, "h {} -> {}", h, fwd.height_mm);
            prop_assert!((fwd.pitch_deg() - pitch_deg).abs() < 1e-9, "pitch {} -> {}", pitch_deg, fwd.pitch_deg());
        }
    }

    /// The Jacobian within 1e-6 relative of central finite differences (step 1e-3 mm).
    #[test]
    fn jacobian_matches_finite_differences(s1 in 1250.0f64..2200.0, s2 in 1250.0f64..2200.0) {
        let g = Geometry::paper();
        let sol = g.forward_cold(s1, s2);
        prop_assume!(sol.status == Status::Converged);
        let j = g.attitude_jacobian(&sol.pose.unwrap()).unwrap();
        let step = 1e-3;
        let at = |a: f64, b: f64| {
            let p = g.forward_cold(a, b).pose.unwrap();
            (p.height_mm, p.pitch_rad)
        };
        let (hp, pp) = at(s1 + step, s2);
        let (hm, pm) = at(s1 - step, s2);
        let (hq, pq) = at(s1, s2 + step);
        let (hn, pn) = at(s1, s2 - step);
        let fd = [(hp - hm) / (2.0 * step), (hq - hn) / (2.0 * step), (pp - pm) / (2.0 * step), (pq - pn) / (2.0 * step)];
        let an = [j.m11, j.m12, j.m21, j.m22];
        // Relative to the row's scale (a pitch derivative can pass through zero).
        let scale = [an[0].abs().max(an[1].abs()), an[0].abs().max(an[1].abs()), an[2].abs().max(an[3].abs()), an[2].abs().max(an[3].abs())];
        for k in 0..4 {
            prop_assert!((fd[k] - an[k]).abs() <= 1e-6 * scale[k], "entry {}: fd {} analytic {}", k, fd[k], an[k]);
        }
    }

    /// Statics balance to round-off, and the reverse direction recovers the column forces.
    #[test]
    fn statics_balance(s1 in 1300.0f64..2200.0, s2 in 1300.0f64..2200.0, pf in 0.0f64..40.0, pr in 0.0f64..40.0) {
        let g = Geometry::paper();
        let sol = g.forward_cold(s1, s2);
        prop_assume!(sol.status == Status::Converged);
        let pose = sol.pose.unwrap();
        let (f1, f2) = (g.group_force_n(pf), g.group_force_n(pr));
        let st = g.statics(&pose, f1, f2).unwrap();
        let imb = g.imbalance(&pose, &st);
        let scale = 1.0 + f1 + f2;
        prop_assert!(imb.canopy_force_n.norm() < 1e-9 * scale);
        prop_assert!(imb.shield_force_n.norm() < 1e-9 * scale);
        prop_assert!(imb.canopy_moment_nmm.abs() < 1e-9 * scale * 3000.0);
        prop_assert!(imb.shield_moment_nmm.abs() < 1e-9 * scale * 3000.0);
        if let Some(t) = st.load_from_tip_mm {
            let back = g.column_forces_for_load(&pose, st.roof_load_n, t).unwrap();
            prop_assert!((back.front_column_n - f1).abs() < 1e-6 * scale);
            prop_assert!((back.rear_column_n - f2).abs() < 1e-6 * scale);
            let imb2 = g.imbalance(&pose, &back);
            prop_assert!(imb2.canopy_force_n.norm() < 1e-9 * scale);
            prop_assert!(imb2.canopy_moment_nmm.abs() < 1e-9 * scale * 3000.0);
        }
    }
}

/// Independent brute-force existence test: does any rear-link angle close both loops for (S1, S2)?
/// Scans theta1 finely with its own four-bar and canopy closure (no solver code).
fn brute_force_closes(s1: f64, s2: f64) -> bool {
    use std::f64::consts::PI;
    let i = (0.0f64, 175.0f64);
    let h = (850.0, 175.0);
    let t9 = (360.0f64 / 1680.0).atan();
    let a = (1718.1385 * t9.cos(), 175.0 + 1718.1385 * t9.sin());
    let t10 = PI - (265.0f64 / 478.0).atan();
    let b = (a.0 + 546.5428 * t10.cos(), a.1 + 546.5428 * t10.sin());
    let meet = |p: (f64, f64), rp: f64, q: (f64, f64), rq: f64, sign: f64| -> Option<(f64, f64)> {
        let (dx, dy) = (q.0 - p.0, q.1 - p.1);
        let d = (dx * dx + dy * dy).sqrt();
        let aa = (rp * rp - rq * rq + d * d) / (2.0 * d);
        let hh = rp * rp - aa * aa;
        if hh < 0.0 {
            return None;
        }
        let hh = hh.sqrt();
        Some((p.0 + aa * dx / d - sign * hh * dy / d, p.1 + aa * dy / d + sign * hh * dx / d))
    };
    let mut prev: Option<f64> = None;
    let n = 20000;
    for k in 0..=n {
        let t1 = 0.3 + 1.4 * k as f64 / n as f64;
        let c = (a.0 + 990.0 * t1.cos(), a.1 + 990.0 * t1.sin());
        let f = meet(c, 260.4611, b, 1125.0, -1.0).and_then(|d| {
            let t4 = (d.1 - c.1).atan2(d.0 - c.0) - 0.00122;
            let e = (c.0 + 1175.3931 * t4.cos(), c.1 + 1175.3931 * t4.sin());
            meet(e, 1580.0, i, s1, -1.0).map(|gg| {
                let t6 = (gg.1 - e.1).atan2(gg.0 - e.0) - 0.00314;
                let ff = (gg.0 - 1080.0 * t6.cos(), gg.1 - 1080.0 * t6.sin());
                ((ff.0 - h.0).powi(2) + (ff.1 - h.1).powi(2)).sqrt() - s2
            })
        });
        if let (Some(p), Some(q)) = (prev, f)
            && p * q <= 0.0
        {
            return true;
        }
        prev = f;
    }
    false
}

/// The cold start on a 2 mm grid over both columns' whole stroke: every point either closes
/// (and then to tolerance, and the warm solver along the row agrees) or is reported
/// `cannot_close`, and those agree with an independent brute-force scan.
#[test]
fn cold_start_dense_grid() {
    let g = Geometry::paper();
    let c = g.params().columns;
    let step = 2.0;
    let n = ((c.max_length_mm - c.min_length_mm) / step).round() as usize + 1;
    let mut counts = std::collections::BTreeMap::<&str, usize>::new();
    let mut max_res = 0.0f64;
    let mut max_iter = 0;
    let mut infeasible_checked = 0;
    for a in 0..n {
        let s1 = c.min_length_mm + step * a as f64;
        let mut warm = WarmStart::default();
        for b in 0..n {
            let s2 = c.min_length_mm + step * b as f64;
            let sol = g.forward_cold(s1, s2);
            *counts.entry(sol.status.as_str()).or_default() += 1;
            max_iter = max_iter.max(sol.iterations);
            assert!(sol.status != Status::NotConverged, "S = ({s1}, {s2}) did not converge");
            match sol.pose {
                Some(p) => {
                    max_res = max_res.max(sol.residual_mm);
                    assert!(sol.residual_mm < 1e-9, "S = ({s1}, {s2}) residual {}", sol.residual_mm);
                    let w = g.forward(s1, s2, &mut warm);
                    let wp = w.pose.expect("warm solve closes where cold did");
                    assert!((wp.height_mm - p.height_mm).abs() < 1e-8 && (wp.pitch_rad - p.pitch_rad).abs() < 1e-10);
                }
                None => {
                    assert_eq!(sol.status, Status::CannotClose);
                    if (a + b) % 13 == 0 {
                        assert!(!brute_force_closes(s1, s2), "S = ({s1}, {s2}) closes by brute force");
                        infeasible_checked += 1;
                    }
                }
            }
        }
    }
    let total = n * n;
    let inside = counts.get("converged").copied().unwrap_or(0);
    println!(
        "grid {n} x {n} (step {step} mm, S in [{}, {}] mm): {:?}; converged {:.1} %, max residual {max_res:e} mm, \
         max iterations {max_iter}, {infeasible_checked} infeasible points confirmed by brute force",
        c.min_length_mm,
        c.max_length_mm,
        counts,
        100.0 * inside as f64 / total as f64
    );
    assert!(inside > total / 3);
}

#[test]
fn infeasible_inputs_get_their_status() {
    let g = Geometry::paper();
    assert_eq!(g.forward_cold(f64::NAN, 2000.0).status, Status::InvalidInput);
    assert_eq!(g.forward_cold(2000.0, f64::INFINITY).status, Status::InvalidInput);
    assert_eq!(g.forward_cold(1193.0, 2264.0).status, Status::CannotClose);
    assert_eq!(g.forward_cold(5000.0, 5000.0).status, Status::CannotClose);
    assert_eq!(g.forward_cold(-10.0, 0.0).status, Status::CannotClose);
    // Beyond the stroke but geometrically closed: flagged, pose kept.
    let over = g.forward_cold(2300.0, 2300.0);
    assert_eq!(over.status, Status::OutOfStroke);
    assert!(over.pose.is_some());
    assert_eq!(g.inverse(f64::NAN, 0.0).status, Status::InvalidInput);
    assert_eq!(g.inverse(10_000.0, 0.0).status, Status::CannotClose);
    assert_eq!(g.inverse(100.0, 0.0).status, Status::CannotClose);
    assert_eq!(g.inverse(2000.0, 2.0).status, Status::CannotClose);
    assert_eq!(g.inverse(2700.0, 0.0).status, Status::OutOfStroke);
}

#[test]
fn uncertainty_propagation() {
    let g = Geometry::paper();
    let pose = g.forward_cold(2000.0, 2000.0).pose.unwrap();
    let j = g.attitude_jacobian(&pose).unwrap();
    let s = propagate_sigma(&j, 0.5, 0.5);
    // Height moves about 1:1 with equal column extension; pitch by ~0.5 mm / ~1 m lever.
    assert!(s.height_mm > 0.3 && s.height_mm < 3.0, "{s:?}");
    assert!(s.pitch_rad > 1e-5 && s.pitch_rad < 5e-3, "{s:?}");
    let zero = propagate_sigma(&j, 0.0, 0.0);
    assert_eq!(zero.height_mm, 0.0);
    assert_eq!(zero.correlation, 0.0);
}

/// 200 000 warm solves along a slow trajectory (the daemon's normal path, with the small-step
/// angle tracking and its periodic resynchronisation) agree with cold solves to round-off.
#[test]
fn long_warm_run_matches_cold() {
    let g = Geometry::paper();
    let mut warm = WarmStart::default();
    let n = 200_000;
    let mut worst = (0.0f64, 0.0f64);
    for k in 0..n {
        let t = k as f64 / n as f64 * std::f64::consts::TAU * 3.0;
        let (f, r) = (1750.0 + 330.0 * t.sin(), 1750.0 + 300.0 * (t + 0.4).sin());
        let w = g.forward(f, r, &mut warm).pose.unwrap();
        if k % 97 == 0 {
            let c = g.forward_cold(f, r).pose.unwrap();
            worst.0 = worst.0.max((w.height_mm - c.height_mm).abs());
            for (a, b) in w.theta_rad.iter().zip(c.theta_rad.iter()) {
                worst.1 = worst.1.max((a - b).abs());
            }
        }
    }
    assert!(worst.0 < 1e-9 && worst.1 < 1e-11, "height {:e} mm, angle {:e} rad", worst.0, worst.1);
}
