//! Sensitivity of the attitude to the column lengths, and sensor-uncertainty propagation.
//!
//! The loop residual `r(q) - S = 0` (q = (theta1, theta6), see [`crate::forward`]) gives, by the
//! implicit function theorem, `dq/dS = (dr/dq)^-1`. The tip height and the pitch are functions of
//! q alone, so `d(h, pitch)/dS = d(h, pitch)/dq * (dr/dq)^-1`, exact at the solved pose.

use crate::Matrix2;
use crate::fmath::{perp, sqrt};
use crate::forward::LoopState;
use crate::forward::Pose;
use crate::geometry::Geometry;
use crate::lanes::Real;

/// One standard deviation of height and pitch implied by column-length sensor noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeSigma {
    /// Standard deviation of the support height (mm).
    pub height_mm: f64,
    /// Standard deviation of the canopy pitch (rad).
    pub pitch_rad: f64,
    /// Correlation coefficient between the height and pitch errors.
    pub correlation: f64,
}

impl Geometry {
    /// `d(height_mm, pitch_rad) / d(front_mm, rear_mm)` at `pose`: rows height, pitch; columns
    /// S1, S2. `None` at a singular pose (the loop Jacobian cannot be inverted). Computed with the
    /// pose by the solver, so this is free.
    pub fn attitude_jacobian(&self, pose: &Pose) -> Option<Matrix2> {
        pose.jacobian.iter().all(|v| v.is_finite()).then_some(pose.jacobian)
    }

    /// The attitude Jacobian from a loop state and `m = K^-1 diag(|G - I|, |F - H|)`, the inverse
    /// of its loop Jacobian without the row factor `den` (see [`Geometry::loop_jacobian_scaled`]):
    /// J^-1 = diag(den, 1) m, and den times dE_y/dtheta1 is `de_scaled.y`. NaN where the loop
    /// Jacobian is singular (`regular` false), for every [`Real`].
    #[inline(always)]
    pub(crate) fn attitude_jacobian_at<R: Real>(
        &self,
        s: &LoopState<R>,
        m: &nalgebra::Matrix2<R>,
        regular: R::Mask,
    ) -> nalgebra::Matrix2<R> {
        let p = &self.p;
        let c = R::from;
        R::branch(
            regular,
            #[inline(always)]
            || {
                // tip = E + L_EG u5 + along u6 - up perp(u6);  d/dtheta6 of perp(u) is -u.
                let dtip_dt6 = perp(s.u5) * c(p.canopy_eg_mm) + perp(s.u6) * c(p.tip_along_mm) + s.u6 * c(p.tip_up_mm);
                // (de_scaled.y, dtip_dt6.y; 0, -1) m, term by term as nalgebra's product orders it.
                let (a11, a12, a21, a22) = (s.st.de_scaled.y, dtip_dt6.y, c(0.0), c(-1.0));
                nalgebra::Matrix2::new(
                    a11 * m.m11 + a12 * m.m21,
                    a11 * m.m12 + a12 * m.m22,
                    a21 * m.m11 + a22 * m.m21,
                    a21 * m.m12 + a22 * m.m22,
                )
            },
            #[inline(always)]
            || nalgebra::Matrix2::from_element(c(f64::NAN)),
        )
    }
}

/// Propagates independent column-length sensor errors (one standard deviation, mm) to height and
/// pitch through the attitude Jacobian `j` (first-order, Sigma_out = J diag(s1^2, s2^2) J^T).
pub fn propagate_sigma(j: &Matrix2, sigma_front_mm: f64, sigma_rear_mm: f64) -> AttitudeSigma {
    let (v1, v2) = (sigma_front_mm * sigma_front_mm, sigma_rear_mm * sigma_rear_mm);
    let var_h = j.m11 * j.m11 * v1 + j.m12 * j.m12 * v2;
    let var_p = j.m21 * j.m21 * v1 + j.m22 * j.m22 * v2;
    let cov = j.m11 * j.m21 * v1 + j.m12 * j.m22 * v2;
    let (sh, sp) = (sqrt(var_h), sqrt(var_p));
    let correlation = if sh > 0.0 && sp > 0.0 { cov / (sh * sp) } else { 0.0 };
    AttitudeSigma { height_mm: sh, pitch_rad: sp, correlation }
}
