//! The JSON and CSV shapes of a solved pose, shared by `solve` and `statics`.

use serde::Serialize;
use shieldpose_kinematics::{Geometry, Pose, Solution, propagate_sigma};

/// One solve as printed by `shieldpose solve --json`: the keys (`height_mm`, `pitch_deg`,
/// `front_mm`, `rear_mm`, `theta_rad`, `status`) plus diagnostics. Numbers are `null` when the
/// mechanism does not close.
#[derive(Debug, Serialize)]
pub struct SolveRecord {
    pub status: &'static str,
    pub front_mm: Option<f64>,
    pub rear_mm: Option<f64>,
    pub height_mm: Option<f64>,
    pub pitch_deg: Option<f64>,
    pub theta_rad: Option<[f64; 8]>,
    pub iterations: u32,
    pub residual_mm: f64,
    pub min_transmission: Option<f64>,
    /// d(height_mm, pitch_deg) / d(front_mm, rear_mm), rows height and pitch.
    pub jacobian: Option<[[f64; 2]; 2]>,
    pub sigma_height_mm: Option<f64>,
    pub sigma_pitch_deg: Option<f64>,
    pub points_mm: Option<Points>,
}

/// Pin coordinates (mm) for JSON.
#[derive(Debug, Serialize)]
pub struct Points {
    pub a: [f64; 2],
    pub b: [f64; 2],
    pub c: [f64; 2],
    pub d: [f64; 2],
    pub e: [f64; 2],
    pub f: [f64; 2],
    pub g: [f64; 2],
    pub h: [f64; 2],
    pub i: [f64; 2],
    pub tip: [f64; 2],
}

impl SolveRecord {
    /// Builds the record; `sigma_mm` is the column-length sensor standard deviation.
    pub fn new(geometry: &Geometry, sol: &Solution, sigma_mm: f64) -> Self {
        let pose = sol.pose.as_ref();
        let jac = pose.and_then(|p| geometry.attitude_jacobian(p));
        let sigma = jac.map(|j| propagate_sigma(&j, sigma_mm, sigma_mm));
        SolveRecord {
            status: sol.status.as_str(),
            front_mm: pose.map(|p| p.front_mm),
            rear_mm: pose.map(|p| p.rear_mm),
            height_mm: pose.map(|p| p.height_mm),
            pitch_deg: pose.map(Pose::pitch_deg),
            theta_rad: pose.map(|p| p.theta_rad),
            iterations: sol.iterations,
            residual_mm: sol.residual_mm,
            min_transmission: pose.map(|p| p.min_transmission),
            jacobian: jac.map(|j| [[j.m11, j.m12], [j.m21.to_degrees(), j.m22.to_degrees()]]),
            sigma_height_mm: sigma.map(|s| s.height_mm),
            sigma_pitch_deg: sigma.map(|s| s.pitch_rad.to_degrees()),
            points_mm: pose.map(|p| {
                let v = |x: shieldpose_kinematics::Vec2| [x.x, x.y];
                let q = &p.points;
                Points {
                    a: v(q.a),
                    b: v(q.b),
                    c: v(q.c),
                    d: v(q.d),
                    e: v(q.e),
                    f: v(q.f),
                    g: v(q.g),
                    h: v(q.h),
                    i: v(q.i),
                    tip: v(q.tip),
                }
            }),
        }
    }
}

/// Header of the batch CSV output.
pub const CSV_HEADER: &str = "status,front_mm,rear_mm,height_mm,pitch_deg,theta1_rad,theta2_rad,theta3_rad,\
theta4_rad,theta5_rad,theta6_rad,theta7_rad,theta8_rad,iterations";

/// One CSV row for a solution (numbers with 12 decimals, empty when there is no pose).
pub fn csv_row(out: &mut String, status: &str, sol: Option<&Solution>) {
    use std::fmt::Write;
    out.clear();
    out.push_str(status);
    match sol.and_then(|s| s.pose.as_ref()) {
        Some(p) => {
            for v in [p.front_mm, p.rear_mm, p.height_mm, p.pitch_deg()].iter().chain(p.theta_rad.iter()) {
                // Writing into a String cannot fail.
                let _ = write!(out, ",{v:.12}");
            }
        }
        None => out.push_str(",,,,,,,,,,,,"),
    }
    let _ = write!(out, ",{}", sol.map_or(0, |s| s.iterations));
}
