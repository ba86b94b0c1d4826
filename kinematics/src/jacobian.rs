//! Sensitivity of the attitude to the column lengths, and sensor-uncertainty propagation.
//!
//! The loop residual `r(q) - S = 0` (q = (theta1, theta6), see [`crate::forward`]) gives, by the
//! implicit function theorem, `dq/dS = (dr/dq)^-1`. The tip height and the pitch are functions of
//! q alone, so `d(h, pitch)/dS = d(h, pitch)/dq * (dr/dq)^-1`, exact at the solved pose.

use crate::Matrix2;
use crate::fmath::{perp, sqrt};
use crate::forward::Pose;
use crate::forward::{FORWARD_BATCH, LoopState};
use crate::geometry::Geometry;
use crate::lanes::{Lanes, Real};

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

/// [`Geometry::attitude_jacobian`] and [`propagate_sigma`] for [`FORWARD_BATCH`] supports at once,
/// one per SIMD lane: support `k`'s result is `poses[k]`'s attitude Jacobian propagated with
/// `sigma_front_mm`, `sigma_rear_mm`, `None` where `poses[k]` is `None` or its Jacobian is not
/// finite (where [`Geometry::attitude_jacobian`] is `None`). Bit for bit the one-support values:
/// every lane runs the same IEEE operations in the same order.
///
/// Why: a live face propagates the sensor noise of every support every cycle; in lanes the
/// supports' products and square roots share their instructions, and the finiteness of all their
/// Jacobians' entries is one comparison.
pub fn propagate_sigma_batch(
    poses: [Option<&Pose>; FORWARD_BATCH],
    sigma_front_mm: f64,
    sigma_rear_mm: f64,
) -> [Option<AttitudeSigma>; FORWARD_BATCH] {
    // A lane without a pose computes on another lane's, and its result is dropped.
    let Some(&any) = poses.iter().flatten().next() else { return [None; FORWARD_BATCH] };
    let p = poses.map(|p| p.unwrap_or(any));
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    {
        if std::is_x86_feature_detected!("avx512f") {
            // SAFETY: the processor has AVX-512F (checked just above).
            return unsafe { sigma_batch_avx512(&p, &poses, sigma_front_mm, sigma_rear_mm) };
        }
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the processor has AVX2 (checked just above).
            return unsafe { sigma_batch_avx2(&p, &poses, sigma_front_mm, sigma_rear_mm) };
        }
    }
    sigma_batch_body(&p, &poses, sigma_front_mm, sigma_rear_mm)
}

/// [`propagate_sigma_batch`] built for AVX-512F (the eight lanes in one 512-bit register; no FMA,
/// so the lanes stay bit-identical to [`propagate_sigma`]).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx512f")]
fn sigma_batch_avx512(
    p: &[&Pose; FORWARD_BATCH],
    poses: &[Option<&Pose>; FORWARD_BATCH],
    sigma_front_mm: f64,
    sigma_rear_mm: f64,
) -> [Option<AttitudeSigma>; FORWARD_BATCH] {
    sigma_batch_body(p, poses, sigma_front_mm, sigma_rear_mm)
}

/// [`propagate_sigma_batch`] built for AVX2 (the eight lanes in two 256-bit registers).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
fn sigma_batch_avx2(
    p: &[&Pose; FORWARD_BATCH],
    poses: &[Option<&Pose>; FORWARD_BATCH],
    sigma_front_mm: f64,
    sigma_rear_mm: f64,
) -> [Option<AttitudeSigma>; FORWARD_BATCH] {
    sigma_batch_body(p, poses, sigma_front_mm, sigma_rear_mm)
}

/// The body of [`propagate_sigma_batch`] on the lanes' poses `p` (a stand-in where `poses` has
/// none), inlined into each instruction-set variant. Lane loops in every variant (`Lanes<8,
/// false>`, see [`Lanes`]): it also runs in the AVX2 and baseline builds.
#[inline(always)]
fn sigma_batch_body(
    p: &[&Pose; FORWARD_BATCH],
    poses: &[Option<&Pose>; FORWARD_BATCH],
    sigma_front_mm: f64,
    sigma_rear_mm: f64,
) -> [Option<AttitudeSigma>; FORWARD_BATCH] {
    let l = |f: fn(&Matrix2) -> f64| Lanes::<FORWARD_BATCH, false>(p.map(|p| f(&p.jacobian)));
    let j = nalgebra::Matrix2::new(l(|j| j.m11), l(|j| j.m12), l(|j| j.m21), l(|j| j.m22));
    // `x * 0` is 0 for a finite `x` and NaN otherwise: the sum is 0 exactly where all four entries are.
    let finite = !(j.m11 * 0.0 + j.m12 * 0.0 + j.m21 * 0.0 + j.m22 * 0.0).ne(0.0);
    let (h, pitch, corr) = sigma_lanes(&j, sigma_front_mm, sigma_rear_mm);
    core::array::from_fn(|k| {
        (poses[k].is_some() && finite.get(k)).then(|| AttitudeSigma {
            height_mm: h.0[k],
            pitch_rad: pitch.0[k],
            correlation: corr.0[k],
        })
    })
}

/// The body of [`propagate_sigma`] for every [`Real`]: (height, pitch, correlation).
#[inline(always)]
fn sigma_lanes<R: Real>(j: &nalgebra::Matrix2<R>, sigma_front_mm: f64, sigma_rear_mm: f64) -> (R, R, R) {
    let (v1, v2) = (R::from(sigma_front_mm * sigma_front_mm), R::from(sigma_rear_mm * sigma_rear_mm));
    let var_h = j.m11 * j.m11 * v1 + j.m12 * j.m12 * v2;
    let var_p = j.m21 * j.m21 * v1 + j.m22 * j.m22 * v2;
    let cov = j.m11 * j.m21 * v1 + j.m12 * j.m22 * v2;
    let (sh, sp) = (var_h.sqrt(), var_p.sqrt());
    let correlated = sh.gt(0.0) & sp.gt(0.0);
    (sh, sp, R::select(correlated, cov / (sh * sp), R::from(0.0)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Status;

    /// Bits of an optional sigma, for exact comparisons.
    fn bits(s: Option<AttitudeSigma>) -> Option<[u64; 3]> {
        s.map(|s| [s.height_mm.to_bits(), s.pitch_rad.to_bits(), s.correlation.to_bits()])
    }

    /// Every lane of `propagate_sigma_batch` is `attitude_jacobian` then `propagate_sigma`, bit
    /// for bit, over the stroke, with lanes missing, a non-finite Jacobian and zero noise.
    #[test]
    fn sigma_batch_is_the_one_support_value_bit_for_bit() {
        let g = Geometry::paper();
        let c = g.params().columns;
        let mut poses = Vec::new();
        for a in 0..30 {
            for b in 0..30 {
                let s1 = c.min_length_mm + (c.max_length_mm - c.min_length_mm) * f64::from(a) / 29.0;
                let s2 = c.min_length_mm + (c.max_length_mm - c.min_length_mm) * f64::from(b) / 29.0;
                let sol = g.forward_cold(s1, s2);
                if let Some(mut p) = sol.pose {
                    if (a + b) % 11 == 0 {
                        p.jacobian.m21 = [f64::NAN, f64::INFINITY, -f64::INFINITY][(a as usize) % 3];
                    }
                    poses.push((p, sol.status == Status::Converged));
                }
            }
        }
        assert!(poses.iter().filter(|p| p.1).count() > 100);
        let mut checked = 0;
        for (sf, sr) in [(0.1, 0.1), (0.0, 0.0), (0.5, 0.0), (2.0, 0.3)] {
            for (n, chunk) in poses.chunks(FORWARD_BATCH).enumerate() {
                let mut lanes: [Option<&Pose>; FORWARD_BATCH] = [None; FORWARD_BATCH];
                for (j, (p, _)) in chunk.iter().enumerate() {
                    if (n + j) % 5 != 2 {
                        lanes[j] = Some(p);
                    }
                }
                let batch = propagate_sigma_batch(lanes, sf, sr);
                for j in 0..FORWARD_BATCH {
                    let want = lanes[j].and_then(|p| g.attitude_jacobian(p)).map(|m| propagate_sigma(&m, sf, sr));
                    assert_eq!(bits(batch[j]), bits(want), "lane {j} of chunk {n}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 2000);
        assert_eq!(propagate_sigma_batch([None; FORWARD_BATCH], 0.1, 0.1), [None; FORWARD_BATCH]);
    }
}
