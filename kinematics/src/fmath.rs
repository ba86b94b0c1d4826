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
}

pub use imp::*;

/// Unit vector at angle `a` (rad): `u(a) = (cos a, sin a)`, the paper's direction convention.
#[inline(always)]
pub fn unit(a: f64) -> crate::Vec2 {
    let (s, c) = sin_cos(a);
    crate::Vec2::new(c, s)
}

/// `v` turned by +90 degrees: `perp(x, y) = (-y, x)`; `d/da u(a) = perp(u(a))`.
#[inline(always)]
pub fn perp(v: crate::Vec2) -> crate::Vec2 {
    crate::Vec2::new(-v.y, v.x)
}

/// z-component of the planar cross product `a x b`; positive when `b` is counter-clockwise of `a`.
#[inline(always)]
pub fn cross(a: crate::Vec2, b: crate::Vec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Euclidean length of `v`.
#[inline(always)]
pub fn norm(v: crate::Vec2) -> f64 {
    sqrt(v.x * v.x + v.y * v.y)
}

/// `a` reduced to `[0, 2*pi)`.
#[inline(always)]
pub fn wrap_tau(a: f64) -> f64 {
    let r = a % core::f64::consts::TAU;
    if r < 0.0 { r + core::f64::consts::TAU } else { r }
}

/// Direction angle of `v` normalised to `[0, 2*pi)`, the range the paper's angles live in.
#[inline(always)]
pub fn angle_of(v: crate::Vec2) -> f64 {
    wrap_tau(atan2(v.y, v.x))
}

/// `v` rotated by the angle whose cosine and sine are `c`, `s`.
#[inline(always)]
pub fn rotate(v: crate::Vec2, c: f64, s: f64) -> crate::Vec2 {
    crate::Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// Intersection of the circle about `p` with radius `rp` and the circle about `q` with radius `rq`.
///
/// `branch` (+1 or -1) picks the solution `x` with `sign(cross(q - p, x - p)) == branch`, i.e. the
/// point left (+1) or right (-1) of the directed line p -> q. Returns `None` when the circles do not
/// meet (the closed-form loop cannot close). The second value is `h / rp`, the sine of the angle at
/// `p` between `q - p` and `x - p`: it goes to zero at a tangency (a toggle position).
#[inline(always)]
pub fn circle_intersection(
    p: crate::Vec2,
    rp: f64,
    q: crate::Vec2,
    rq: f64,
    branch: f64,
) -> Option<(crate::Vec2, f64)> {
    let d = q - p;
    let dist2 = d.x * d.x + d.y * d.y;
    if dist2 <= 0.0 || !dist2.is_finite() {
        return None;
    }
    let dist = sqrt(dist2);
    let a = (rp * rp - rq * rq + dist2) / (2.0 * dist);
    let h2 = rp * rp - a * a;
    if h2.is_nan() || h2 < 0.0 {
        return None;
    }
    let h = sqrt(h2);
    let inv = 1.0 / dist;
    let x = p + d * (a * inv) + perp(d) * (branch * h * inv);
    Some((x, h / rp))
}
