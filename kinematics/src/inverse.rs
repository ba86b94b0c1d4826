//! Inverse kinematics: support height and canopy pitch to column lengths (Eq. (5), (7)).
//!
//! With the pitch given, theta6 = pi - pitch fixes the canopy's orientation, so the tip's height
//! fixes the height of the shield-canopy pin E: `E_y = h - (L_EG u(theta5) + 2207 u(theta6) +
//! 213 u(theta6 - pi/2))_y`. E moves on the four-bar's coupler curve, whose height rises
//! monotonically with the rear-link angle theta1 from the lower toggle up to its highest point
//! (located once per geometry), so theta1 follows from a bracketed, safeguarded Newton iteration
//! in one unknown with the analytic derivative dE_y/dtheta1. The column lengths are then the
//! distances S1 = |G - I| and S2 = |F - H|.

use crate::fmath::{cross, perp, rotate, unit};
use crate::forward::{Solution, Status};
use crate::geometry::{COLD_SAMPLES, Geometry};
use core::f64::consts::PI;

impl Geometry {
    /// Column lengths (and the whole pose) for support height `height_mm` and canopy pitch
    /// `pitch_rad` (positive head-up).
    ///
    /// The status says whether the attitude is reachable: [`Status::CannotClose`] when no
    /// assembly has it, [`Status::OutOfStroke`] when it needs a column length outside the stroke
    /// (the pose is still returned, so the caller sees which length), [`Status::Toggle`] near a
    /// singular position. No allocation, bounded iterations.
    pub fn inverse(&self, height_mm: f64, pitch_rad: f64) -> Solution {
        if !(height_mm.is_finite() && pitch_rad.is_finite()) {
            return Solution::failed(Status::InvalidInput, 0);
        }
        if pitch_rad.abs() >= 0.5 * PI {
            return Solution::failed(Status::CannotClose, 0);
        }
        let p = &self.p;
        let theta6 = PI - pitch_rad;
        let u6 = unit(theta6);
        let u5 = rotate(u6, self.rot5.0, self.rot5.1);
        let e_to_tip = u5 * p.canopy_eg_mm + u6 * p.tip_along_mm - perp(u6) * p.tip_up_mm;
        let target = height_mm - e_to_tip.y;

        // Bracket on the monotonic branch [arc start, highest E].
        let (mut lo, mut hi) = (self.arc.0, self.ey_peak_theta1);
        let ey_lo = self.samples[0].e.y;
        let Some(peak) = self.shield(hi) else {
            return Solution::failed(Status::NotConverged, 0);
        };
        if target < ey_lo || target > peak.e.y {
            return Solution::failed(Status::CannotClose, 0);
        }
        // Start from the tabulated samples: linear interpolation in the segment that holds the
        // target; the bracket's midpoint if none does (the Newton iteration below is bracketed).
        let mut t = 0.5 * (lo + hi);
        for k in 1..COLD_SAMPLES {
            let (s0, s1) = (self.samples[k - 1], self.samples[k]);
            if s1.theta1 > hi {
                break;
            }
            if s0.e.y <= target && target <= s1.e.y {
                lo = s0.theta1;
                hi = s1.theta1;
                let w = if s1.e.y > s0.e.y { (target - s0.e.y) / (s1.e.y - s0.e.y) } else { 0.5 };
                t = s0.theta1 + w * (s1.theta1 - s0.theta1);
                break;
            }
        }
        let tol = p.solver.tolerance_mm;
        let mut it = 0u32;
        let mut converged = false;
        let mut st = self.shield(t);
        while it < p.solver.max_iterations + 60 {
            it += 1;
            let Some(s) = st else {
                t = 0.5 * (lo + hi);
                st = self.shield(t);
                continue;
            };
            let r = s.e.y - target;
            if r.abs() <= tol {
                converged = true;
                break;
            }
            if r < 0.0 {
                lo = t;
            } else {
                hi = t;
            }
            let mut tn = if s.de.y > 0.0 { t - r / s.de.y } else { f64::NAN };
            if !(tn > lo && tn < hi) {
                tn = 0.5 * (lo + hi);
            }
            if tn == t {
                converged = r.abs() <= 1e3 * tol;
                break;
            }
            t = tn;
            st = self.shield(t);
        }
        let Some(s) = st.filter(|_| converged) else {
            return Solution::failed(Status::NotConverged, it);
        };
        let g = s.e + u5 * p.canopy_eg_mm;
        if cross(self.i - s.e, g - s.e) * p.canopy_branch <= 0.0 {
            // The canopy would sit on the other side of the front column: another machine.
            return Solution::failed(Status::CannotClose, it);
        }
        let Some(ls) = self.loop_state(t, theta6) else {
            return Solution::failed(Status::NotConverged, it);
        };
        let q = [crate::fmath::Angle::new(t), crate::fmath::Angle::new(theta6)];
        let (mut sol, _, _) = self.finish(q, &ls, None, ls.lg, ls.lf, it);
        sol.residual_mm = (s.e.y - target).abs();
        sol
    }
}
