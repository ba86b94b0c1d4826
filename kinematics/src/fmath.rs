//! Float functions that work with and without `std`.
//!
//! With the default `std` feature these are the platform's (glibc) functions; without it, `libm`'s
//! ports. Both are correctly rounded to within an ulp or two, far below the solver's tolerances.

#[cfg(feature = "std")]
mod imp {
    #[inline(always)]
    pub fn sqrt(x: f64) -> f64 {
        x.sqrt()
    }
    #[inline(always)]
    pub fn sin_cos(x: f64) -> (f64, f64) {
        x.sin_cos()
    }
    #[inline(always)]
    pub fn atan2(y: f64, x: f64) -> f64 {
        y.atan2(x)
    }
    #[inline(always)]
    pub fn acos(x: f64) -> f64 {
        x.acos()
    }
    #[inline(always)]
    pub fn floor(x: f64) -> f64 {
        x.floor()
    }
}

#[cfg(not(feature = "std"))]
mod imp {
    #[inline(always)]
    pub fn sqrt(x: f64) -> f64 {
        libm::sqrt(x)
    }
    #[inline(always)]
    pub fn sin_cos(x: f64) -> (f64, f64) {
        libm::sincos(x)
    }
    #[inline(always)]
    pub fn atan2(y: f64, x: f64) -> f64 {
        libm::atan2(y, x)
    }
    #[inline(always)]
    pub fn acos(x: f64) -> f64 {
        libm::acos(x)
    }
    #[inline(always)]
    pub fn floor(x: f64) -> f64 {
        libm::floor(x)
    }
}

pub use imp::*;

use crate::lanes::{Blend, Real};
use nalgebra::Vector2;

/// Unit vector at angle `a` (rad): `u(a) = (cos a, sin a)`, the paper's direction convention.
#[inline(always)]
pub fn unit<R: Real>(a: R) -> Vector2<R> {
    let (s, c) = a.sin_cos();
    Vector2::new(c, s)
}

/// `v` turned by +90 degrees: `perp(x, y) = (-y, x)`; `d/da u(a) = perp(u(a))`.
#[inline(always)]
pub fn perp<R: Real>(v: Vector2<R>) -> Vector2<R> {
    Vector2::new(-v.y, v.x)
}

/// z-component of the planar cross product `a x b`; positive when `b` is counter-clockwise of `a`.
#[inline(always)]
pub fn cross<R: Real>(a: Vector2<R>, b: Vector2<R>) -> R {
    a.x * b.y - a.y * b.x
}

/// The dot product `a.b` (as nalgebra's `a.dot(&b)`, for every [`Real`]).
#[inline(always)]
pub fn dot<R: Real>(a: Vector2<R>, b: Vector2<R>) -> R {
    a.x * b.x + a.y * b.y
}

/// The squared length `|v|^2` (as nalgebra's `v.norm_squared()`, for every [`Real`]).
#[inline(always)]
pub fn norm2<R: Real>(v: Vector2<R>) -> R {
    v.x * v.x + v.y * v.y
}

/// Euclidean length of `v`.
#[inline(always)]
pub fn norm<R: Real>(v: Vector2<R>) -> R {
    norm2(v).sqrt()
}

/// `a` reduced to `[0, 2*pi)`.
#[inline(always)]
pub fn wrap_tau<R: Real>(a: R) -> R {
    use core::f64::consts::TAU;
    // The solver's angles are within one turn of the range; `%` (a libm fmod call) only otherwise.
    R::branch(
        a.lt(0.0),
        #[inline(always)]
        || {
            R::branch(
                a.ge(-TAU),
                #[inline(always)]
                || a + TAU,
                #[inline(always)]
                || a.rem(TAU) + TAU,
            )
        },
        #[inline(always)]
        || {
            R::branch(
                a.ge(TAU),
                #[inline(always)]
                || {
                    R::branch(
                        a.lt(2.0 * TAU),
                        #[inline(always)]
                        || a - TAU,
                        #[inline(always)]
                        || a.rem(TAU),
                    )
                },
                #[inline(always)]
                || a,
            )
        },
    )
}

/// Direction angle of `v` normalised to `[0, 2*pi)`, the range the paper's angles live in.
#[inline(always)]
pub fn angle_of<R: Real>(v: Vector2<R>) -> R {
    let a = v.y.atan2(v.x);
    R::branch(
        a.lt(0.0),
        #[inline(always)]
        || a + core::f64::consts::TAU,
        #[inline(always)]
        || a,
    )
}

/// `v` rotated by the angle whose cosine and sine are `c`, `s`.
#[inline(always)]
pub fn rotate<R: Real>(v: Vector2<R>, c: R, s: R) -> Vector2<R> {
    Vector2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Intersection of the circle about `p` with radius `rp` and the circle about `q` with radius `rq`.
///
/// `branch` (+1 or -1) picks the solution `x` with `sign(cross(q - p, x - p)) == branch`, i.e. the
/// point left (+1) or right (-1) of the directed line p -> q. Returns `None` when the circles do not
/// meet (the closed-form loop cannot close).
///
/// With `d = q - p`, `x = p + along * d + branch * across * perp(d)`, where `along = a / |d|` and
/// `across = h / |d|` are the chord's foot and half-chord `a`, `h` as fractions of `|d|`. Written
/// with `1 / |d|^2` this takes one division and one square root on the dependency chain (the
/// unscaled form, `a = (rp^2 - rq^2 + |d|^2) / (2 |d|)`, needs a square root for `|d|` first).
#[inline(always)]
pub fn circle_intersection(p: crate::Vec2, rp: f64, q: crate::Vec2, rq: f64, branch: f64) -> Option<crate::Vec2> {
    let d = q - p;
    let (x, meet) = circle_intersection_d(p, rp, d, norm2(d), rq, branch);
    meet.then_some(x)
}

/// [`circle_intersection`] with `d = q - p` and its squared length `dist2` given by the caller
/// (who may have `dist2` sooner than from `d`), for every [`Real`]: the point and whether the
/// circles meet (where they do not, the point is meaningless, NaN or infinite).
#[inline(always)]
pub fn circle_intersection_d<R: Real>(
    p: Vector2<R>,
    rp: f64,
    d: Vector2<R>,
    dist2: R,
    rq: f64,
    branch: f64,
) -> (Vector2<R>, R::Mask) {
    let ok = dist2.gt(0.0) & dist2.is_finite();
    let inv2 = R::from(1.0) / dist2;
    let along = (dist2 + (rp * rp - rq * rq)) * (inv2 * 0.5);
    let across2 = inv2 * (rp * rp) - along * along;
    // `across2 >= 0` is false for NaN as well.
    let x = p + d * along + perp(d) * (across2.sqrt() * branch);
    (x, ok & across2.ge(0.0))
}

/// Steps below this (rad) are taken by rotation with truncated Taylor series (error below 1e-25).
const SMALL_RAD: f64 = 0.02;

/// Steps below this (rad) use the series to two terms (error below 2e-21).
const TINY_RAD: f64 = 1e-3;

/// Newton corrections below this (rad) use the series to one term ([`Angle::add_correction`]).
const MICRO_RAD: f64 = 1e-5;

/// `(sin d, cos d)` for |d| < [`SMALL_RAD`] from their Taylor series, to below 1e-25.
#[inline(always)]
fn small_sin_cos<R: Real>(d: R) -> (R, R) {
    let one = R::from(1.0);
    let d2 = d * d;
    R::branch(
        d2.lt(TINY_RAD * TINY_RAD),
        // Warm Newton steps are mostly this small: two terms each leave errors below
        // d^7/5040 and d^6/720 (< 2e-25 and < 2e-21 at 1e-3 rad), far below an ulp of 1.
        #[inline(always)]
        || (d * (one - d2 * (1.0 / 6.0) * (one - d2 * (1.0 / 20.0))), one - d2 * 0.5 * (one - d2 * (1.0 / 12.0))),
        #[inline(always)]
        || {
            let s = d * (one - d2 / 6.0 * (one - d2 / 20.0 * (one - d2 / 42.0 * (one - d2 / 72.0))));
            let c = one - d2 / 2.0 * (one - d2 / 12.0 * (one - d2 / 30.0 * (one - d2 / 56.0 * (one - d2 / 90.0))));
            (s, c)
        },
    )
}

/// `asin y` for |y| < [`SMALL_RAD`] from its series, to below 1e-22: the angle between two unit
/// vectors whose cross product is `y` (no division, unlike `atan(y / x)`).
#[inline(always)]
fn small_asin<R: Real>(y: R) -> R {
    let c = R::from;
    let y2 = y * y;
    R::branch(
        y2.lt(TINY_RAD * TINY_RAD),
        // Error below 5 y^7 / 112 (< 5e-23 at 1e-3).
        #[inline(always)]
        || y * (c(1.0) + y2 * (c(1.0 / 6.0) + y2 * (3.0 / 40.0))),
        #[inline(always)]
        || {
            y * (c(1.0)
                + y2 * (c(1.0 / 6.0)
                    + y2 * (c(3.0 / 40.0) + y2 * (c(5.0 / 112.0) + y2 * (c(35.0 / 1152.0) + y2 * (63.0 / 2816.0))))))
        },
    )
}

/// An angle together with its unit vector, so that small steps (the warm solver's) need no
/// transcendental function: the vector is turned by the step and the angle of a nearby direction
/// is found from its small offset. Large steps fall back to the exact functions.
///
/// For one support `R` is `f64`; the batched solver keeps one per support in each lane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Angle<R = f64> {
    /// The angle (rad), not reduced to a range.
    pub rad: R,
    /// `u(rad)`.
    pub u: Vector2<R>,
}

impl<R: Real> Blend<R> for Angle<R> {
    #[inline(always)]
    fn blend(m: R::Mask, a: Self, b: Self) -> Self {
        Angle { rad: R::select(m, a.rad, b.rad), u: Blend::blend(m, a.u, b.u) }
    }
}

impl<R: Real> Angle<R> {
    /// The angle `rad` with its unit vector computed exactly.
    #[inline(always)]
    pub fn new(rad: R) -> Self {
        Angle { rad, u: unit(rad) }
    }

    /// `self + d`.
    #[inline(always)]
    pub fn add(self, d: R) -> Self {
        R::branch(
            d.abs().lt(SMALL_RAD),
            #[inline(always)]
            || {
                let (s, c) = small_sin_cos(d);
                // Back to unit length without a square root.
                Angle { rad: self.rad + d, u: rotate(self.u, c, s) }.normalised()
            },
            #[inline(always)]
            || Angle::new(self.rad + d),
        )
    }

    /// `self + d` like [`Angle::add`], but the rotated vector is not brought back to unit length:
    /// for a `self` of unit length to round-off the rotation keeps |u| = 1 to an ulp or two. For
    /// the warm predictor, whose state is renormalised ([`Angle::normalised`]) when it is stored,
    /// so that the renormalisation is off the dependency chain from one solve to the next.
    #[inline(always)]
    pub fn add_unnormalised(self, d: R) -> Self {
        R::branch(
            d.abs().lt(SMALL_RAD),
            #[inline(always)]
            || {
                let (s, c) = small_sin_cos(d);
                Angle { rad: self.rad + d, u: rotate(self.u, c, s) }
            },
            #[inline(always)]
            || Angle::new(self.rad + d),
        )
    }

    /// The same angle with `u` brought back to unit length by one Newton step of 1/sqrt (exact to
    /// round-off for |u| within a few ulps of 1, as small-step rotations leave it).
    #[inline(always)]
    pub fn normalised(self) -> Self {
        let k = R::from(0.5) * (R::from(3.0) - norm2(self.u));
        Angle { rad: self.rad, u: self.u * k }
    }

    /// `self + d` for a Newton correction, which is tiny (about 1e-7 rad on the warm path): below
    /// [`MICRO_RAD`] `sin d = d (1 - d^2 / 6)` and `cos d = 1 - d^2 / 2` leave errors below
    /// `d^5 / 120` and `d^4 / 24` (< 1e-27 and < 5e-22 at 1e-5 rad, below an ulp of `d` and of 1),
    /// larger steps go through [`Angle::add`]. The rotated vector is not brought back to unit
    /// length: an exact rotation keeps |u| = 1 to an ulp or two, and the warm state is
    /// renormalised when it is stored ([`Angle::normalised`]), so the error cannot grow.
    #[inline(always)]
    pub fn add_correction(self, d: R) -> Self {
        R::branch(
            d.abs().lt(MICRO_RAD),
            #[inline(always)]
            || {
                let d2 = d * d;
                let (s, c) = (d - d * d2 * (1.0 / 6.0), R::from(1.0) - R::from(0.5) * d2);
                Angle { rad: self.rad + d, u: rotate(self.u, c, s) }
            },
            #[inline(always)]
            || self.add(d),
        )
    }

    /// The angle of the unit vector `v`, continued from `self` when `v` is close to `self.u`,
    /// else `angle_of(v)`. Both vectors are unit, so their cross product is the sine of the step.
    #[inline(always)]
    pub fn follow(self, v: Vector2<R>) -> Angle<R> {
        let y = cross(self.u, v);
        let x = dot(self.u, v);
        R::branch(
            x.gt(0.0) & y.abs().lt(SMALL_RAD),
            #[inline(always)]
            || Angle { rad: self.rad + small_asin(y), u: v },
            #[inline(always)]
            || Angle { rad: angle_of(v), u: v },
        )
    }
}

impl Angle {
    /// The same direction with `rad` recomputed from `u` (kept within half a turn of the old
    /// value): the geometry is built from `u`, so `rad` is brought back to it, bounding the
    /// rounding that small steps accumulate in `rad`.
    #[inline]
    pub fn resync(self) -> Angle {
        let a = atan2(self.u.y, self.u.x);
        let turns = floor((self.rad - a) / core::f64::consts::TAU + 0.5);
        Angle { rad: a + turns * core::f64::consts::TAU, u: self.u }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_series_match_the_exact_functions() {
        for k in -200..=200 {
            let d = k as f64 * 0.0199 / 200.0;
            let (s, c) = small_sin_cos(d);
            let (se, ce) = sin_cos(d);
            assert!((s - se).abs() < 2e-17 && (c - ce).abs() < 2e-16, "d = {d}");
            assert!((small_asin(d) - d.asin()).abs() < 2e-17, "y = {d}");
        }
    }

    #[test]
    fn newton_corrections_match_the_exact_rotation() {
        let a = Angle::new(2.5);
        for k in -100..=100 {
            let d = k as f64 * 0.999e-5 / 100.0;
            let c = a.add_correction(d);
            let exact = Angle::new(2.5 + d);
            // The exact angle 2.5 + d is itself rounded to an ulp of 2.5 (4.4e-16).
            assert!((c.u - exact.u).norm() < 1e-15 && (c.u.norm() - 1.0).abs() < 4e-16, "d = {d}");
            assert!((c.u - a.add(d).u).norm() < 4e-16, "d = {d}");
        }
        // Larger corrections take the general step.
        assert_eq!(a.add_correction(3e-5), a.add(3e-5));
    }

    #[test]
    fn warm_cycle_keeps_unit_length() {
        // The warm solver's cycle: an unnormalised predictor step, a Newton correction, and the
        // renormalisation when the state is stored; |u| stays 1 to round-off over a resync
        // interval and the pair stays consistent.
        let mut a = Angle::new(0.7);
        for k in 0..1024 {
            let b = a.add_unnormalised(4.9e-4).add_correction(if k % 2 == 0 { 2e-7 } else { -3e-7 });
            assert!((b.u.norm() - 1.0).abs() < 1e-15);
            a = b.normalised();
            assert!((a.u.norm() - 1.0).abs() < 4e-16);
        }
        assert!((Angle::new(a.rad).u - a.u).norm() < 1e-13);
    }

    #[test]
    fn angle_steps_and_follow() {
        let mut a = Angle::new(1.0);
        // Over one resynchronisation interval of the warm solver the pair stays consistent.
        for _ in 0..1024 {
            a = a.add(1.3e-4);
        }
        let exact = Angle::new(a.rad);
        assert!((a.u - exact.u).norm() < 1e-13, "drift {:e}", (a.u - exact.u).norm());
        assert!((a.u.norm() - 1.0).abs() < 1e-15);
        let r = a.resync();
        assert!((r.u - a.u).norm() == 0.0 && (Angle::new(r.rad).u - r.u).norm() < 1e-15);
        let b = Angle::new(2.0);
        let f = b.follow(unit(2.003));
        assert!((f.rad - 2.003).abs() < 1e-15);
        let far = b.follow(unit(-2.5));
        assert!((far.rad - (-2.5 + core::f64::consts::TAU)).abs() < 1e-15);
    }
}
