//! The paper's reference values (REFERENCE.md): Table 1, the inverse table at pitch 0, the
//! canopy pitch at S1 = S2 = 2100 mm.

use shieldpose_kinematics::{Geometry, Status, WarmStart};

/// Table 1 (theoretical analysis column), checked by REFERENCE.md: S1 = S2 -> h.
const TABLE1: [(f64, f64); 8] = [
    (2100.0, 2467.1747),
    (2000.0, 2365.7415),
    (1900.0, 2265.1403),
    (1800.0, 2164.7995),
    (1700.0, 2064.3262),
    (1600.0, 1963.4376),
    (1500.0, 1861.9223),
    (1400.0, 1759.6215),
];

/// Inverse solution at pitch 0 (REFERENCE.md): h -> (S1, S2).
const INVERSE: [(f64, f64, f64); 6] = [
    (2500.0, 2119.2279, 2112.7192),
    (2490.0, 2109.2947, 2102.7123),
    (2300.0, 1919.9917, 1912.7910),
    (2100.0, 1720.4192, 1713.0513),
    (1900.0, 1521.3019, 1513.2717),
    (1700.0, 1323.0631, 1313.3377),
];

/// REFERENCE.md prints 4 decimals: the tolerance is the 1e-3 mm.
const TOL_MM: f64 = 1e-3;

#[test]
fn table1_cold() {
    let g = Geometry::paper();
    for (s, h) in TABLE1 {
        let sol = g.forward_cold(s, s);
        assert_eq!(sol.status, Status::Converged, "S = {s}");
        let pose = sol.pose.unwrap();
        assert!((pose.height_mm - h).abs() < TOL_MM, "S = {s}: h = {} want {h}", pose.height_mm);
    }
}

#[test]
fn table1_warm_sequence() {
    let g = Geometry::paper();
    let mut warm = WarmStart::default();
    for (s, h) in TABLE1.iter().chain(TABLE1.iter().rev()) {
        let sol = g.forward(*s, *s, &mut warm);
        assert_eq!(sol.status, Status::Converged);
        assert!((sol.pose.unwrap().height_mm - h).abs() < TOL_MM);
    }
}

#[test]
fn pitch_at_2100() {
    let g = Geometry::paper();
    let pose = g.forward_cold(2100.0, 2100.0).pose.unwrap();
    assert!((pose.pitch_deg() - (-0.3505)).abs() < 1e-4, "pitch {}", pose.pitch_deg());
}

/// The paper's fsolve diverges here from its fixed guess; a cold start must not.
#[test]
fn cold_start_where_fsolve_diverges() {
    let g = Geometry::paper();
    let sol = g.forward_cold(1600.0, 1600.0);
    assert_eq!(sol.status, Status::Converged);
    assert!((sol.pose.unwrap().height_mm - 1963.4376).abs() < TOL_MM);
}

#[test]
fn inverse_table() {
    let g = Geometry::paper();
    for (h, s1, s2) in INVERSE {
        let sol = g.inverse(h, 0.0);
        assert_eq!(sol.status, Status::Converged, "h = {h}");
        let pose = sol.pose.unwrap();
        assert!((pose.front_mm - s1).abs() < TOL_MM, "h = {h}: S1 = {} want {s1}", pose.front_mm);
        assert!((pose.rear_mm - s2).abs() < TOL_MM, "h = {h}: S2 = {} want {s2}", pose.rear_mm);
        assert!((pose.height_mm - h).abs() < 1e-8);
        assert!(pose.pitch_rad.abs() < 1e-12);
    }
}
