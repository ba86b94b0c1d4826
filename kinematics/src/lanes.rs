//! The warm solver's arithmetic for one support or for several at once.
//!
//! The solver's math is written once, generic over [`Real`]: for one support it runs on `f64`, for
//! [`Lanes`] supports at once ([`crate::Geometry::forward_batch`]) on `Lanes<N>`, one `f64` per
//! support, whose operations are plain per-lane loops that LLVM turns into SIMD instructions. The
//! supports' dependency chains (divisions and square roots, latency-bound in a single solve) then
//! run side by side.
//!
//! Every lane operation is the IEEE operation of the scalar path on that lane, in the same order
//! (Rust never fuses a multiply and an add), so each lane's result is bit for bit the scalar
//! solve's. Where the scalar code branches, [`Real::branch`] takes the branch when every lane agrees
//! and otherwise computes both sides and keeps, per lane, the side the scalar code would have
//! taken. Where the scalar code gives up (a loop that does not close, a singular Jacobian), the
//! generic code returns a [`Real::Mask`] of the lanes that succeeded instead of `None`; failed
//! lanes are solved again by the scalar path.
//!
//! The forward solve's eight lanes (`Lanes<8, true>`, its AVX-512 build's) run their arithmetic,
//! comparisons, selects and lane tests as 512-bit intrinsics ([`zmm`]), because LLVM's
//! vectoriser, left to itself, did about half of the eight-lane operations as two 256-bit halves.

use crate::fmath;
use core::fmt::Debug;
use core::ops::{Add, AddAssign, BitAnd, BitOr, Div, DivAssign, Mul, MulAssign, Neg, Not, Sub, SubAssign};
use nalgebra::Vector2;

/// Per-lane truth values of a comparison: `bool` for one support, [`LaneMask`] for several.
pub(crate) trait Mask: Copy + BitAnd<Output = Self> + BitOr<Output = Self> + Not<Output = Self> {
    /// Whether every lane is true.
    fn all(self) -> bool;
    /// Whether any lane is true.
    fn any(self) -> bool;
}

impl Mask for bool {
    #[inline(always)]
    fn all(self) -> bool {
        self
    }
    #[inline(always)]
    fn any(self) -> bool {
        self
    }
}

/// A real number of the solver: `f64` (one support) or [`Lanes`] (one `f64` per support). The
/// operations are those of `f64` lane by lane; comparisons give a [`Real::Mask`].
pub(crate) trait Real:
    Copy
    + Debug
    + PartialEq
    + 'static
    + From<f64>
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
    + DivAssign
    + Add<f64, Output = Self>
    + Sub<f64, Output = Self>
    + Mul<f64, Output = Self>
    + Div<f64, Output = Self>
{
    /// The lanes' truth values.
    type Mask: Mask + Blend<Self>;
    /// Square root (correctly rounded, as the platform's or `libm`'s).
    fn sqrt(self) -> Self;
    /// Absolute value.
    fn abs(self) -> Self;
    /// `f64::signum`.
    fn signum(self) -> Self;
    /// `f64::min` (the other operand where one is NaN).
    fn min(self, o: Self) -> Self;
    /// `f64::max` (the other operand where one is NaN).
    fn max(self, o: Self) -> Self;
    /// Sine and cosine ([`fmath::sin_cos`]).
    fn sin_cos(self) -> (Self, Self);
    /// `atan2(self, x)` ([`fmath::atan2`]).
    fn atan2(self, x: Self) -> Self;
    /// The remainder `self % m`.
    fn rem(self, m: f64) -> Self;
    /// `self < o`.
    fn lt(self, o: impl Into<Self>) -> Self::Mask;
    /// `self <= o`.
    fn le(self, o: impl Into<Self>) -> Self::Mask;
    /// `self > o`.
    fn gt(self, o: impl Into<Self>) -> Self::Mask;
    /// `self >= o`.
    fn ge(self, o: impl Into<Self>) -> Self::Mask;
    /// `self != o`.
    fn ne(self, o: impl Into<Self>) -> Self::Mask;
    /// Neither NaN nor infinite.
    fn is_finite(self) -> Self::Mask;
    /// `a` where `m`, else `b`, lane by lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// `if m { a() } else { b() }`, lane by lane: for one support a plain branch; for several, `a`
    /// alone when every lane takes it, `b` alone when none does, else both, blended by `m`.
    fn branch<T: Blend<Self>>(m: Self::Mask, a: impl FnOnce() -> T, b: impl FnOnce() -> T) -> T;
}

/// A value made of [`Real`]s that can be picked lane by lane from two (for [`Real::branch`]).
pub(crate) trait Blend<R: Real>: Sized {
    /// `a` in the lanes where `m` holds, else `b`.
    fn blend(m: R::Mask, a: Self, b: Self) -> Self;
}

impl<R: Real> Blend<R> for R {
    #[inline(always)]
    fn blend(m: R::Mask, a: R, b: R) -> R {
        R::select(m, a, b)
    }
}

impl Blend<f64> for bool {
    #[inline(always)]
    fn blend(m: bool, a: bool, b: bool) -> bool {
        if m { a } else { b }
    }
}

impl<R: Real, A: Blend<R>, B: Blend<R>> Blend<R> for (A, B) {
    #[inline(always)]
    fn blend(m: R::Mask, a: Self, b: Self) -> Self {
        (A::blend(m, a.0, b.0), B::blend(m, a.1, b.1))
    }
}

impl<R: Real> Blend<R> for Vector2<R> {
    #[inline(always)]
    fn blend(m: R::Mask, a: Self, b: Self) -> Self {
        Vector2::new(R::select(m, a.x, b.x), R::select(m, a.y, b.y))
    }
}

impl<R: Real> Blend<R> for nalgebra::Matrix2<R> {
    #[inline(always)]
    fn blend(m: R::Mask, a: Self, b: Self) -> Self {
        a.zip_map(&b, |x, y| R::select(m, x, y))
    }
}

impl Real for f64 {
    type Mask = bool;
    #[inline(always)]
    fn sqrt(self) -> f64 {
        fmath::sqrt(self)
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn signum(self) -> f64 {
        f64::signum(self)
    }
    #[inline(always)]
    fn min(self, o: f64) -> f64 {
        f64::min(self, o)
    }
    #[inline(always)]
    fn max(self, o: f64) -> f64 {
        f64::max(self, o)
    }
    #[inline(always)]
    fn sin_cos(self) -> (f64, f64) {
        fmath::sin_cos(self)
    }
    #[inline(always)]
    fn atan2(self, x: f64) -> f64 {
        fmath::atan2(self, x)
    }
    #[inline(always)]
    fn rem(self, m: f64) -> f64 {
        self % m
    }
    #[inline(always)]
    fn lt(self, o: impl Into<f64>) -> bool {
        self < o.into()
    }
    #[inline(always)]
    fn le(self, o: impl Into<f64>) -> bool {
        self <= o.into()
    }
    #[inline(always)]
    fn gt(self, o: impl Into<f64>) -> bool {
        self > o.into()
    }
    #[inline(always)]
    fn ge(self, o: impl Into<f64>) -> bool {
        self >= o.into()
    }
    #[inline(always)]
    fn ne(self, o: impl Into<f64>) -> bool {
        self != o.into()
    }
    #[inline(always)]
    fn is_finite(self) -> bool {
        f64::is_finite(self)
    }
    #[inline(always)]
    fn select(m: bool, a: f64, b: f64) -> f64 {
        if m { a } else { b }
    }
    #[inline(always)]
    fn branch<T: Blend<f64>>(m: bool, a: impl FnOnce() -> T, b: impl FnOnce() -> T) -> T {
        if m { a() } else { b() }
    }
}

/// `N` independent `f64`s, one per support; every operation is the `f64` one on each lane.
///
/// `Z`: whether eight lanes run their operations as 512-bit intrinsics ([`zmm`]). True (the
/// default) only where the code runs on a processor with AVX-512F and DQ: eight lanes of the
/// forward solve exist only in its AVX-512 variant. The eight-lane roof load and noise
/// propagation, which also run in AVX2 and baseline builds, use `Z = false` (lane loops) in all
/// of them.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct Lanes<const N: usize, const Z: bool = true>(pub [f64; N]);

/// Per-lane truth values of [`Lanes`]: all bits set (-1) for true, 0 for false, as SIMD
/// comparisons give them, so that comparing, selecting and testing stay in vector registers. `Z`
/// as for [`Lanes`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C, align(32))]
pub(crate) struct LaneMask<const N: usize, const Z: bool = true>(pub [i64; N]);

impl<const N: usize, const Z: bool> LaneMask<N, Z> {
    /// Whether lane `i` is true.
    #[inline(always)]
    pub fn get(self, i: usize) -> bool {
        self.0[i] != 0
    }
}

impl<const N: usize, const Z: bool> Lanes<N, Z> {
    #[inline(always)]
    fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut r = self.0;
        for x in &mut r {
            *x = f(*x);
        }
        Lanes(r)
    }

    #[inline(always)]
    fn zip(self, o: Self, f: impl Fn(f64, f64) -> f64) -> Self {
        let mut r = self.0;
        for (x, y) in r.iter_mut().zip(o.0) {
            *x = f(*x, y);
        }
        Lanes(r)
    }

    #[inline(always)]
    fn test(self, o: Self, f: impl Fn(f64, f64) -> bool) -> LaneMask<N, Z> {
        let mut r = [0; N];
        for (i, m) in r.iter_mut().enumerate() {
            *m = -i64::from(f(self.0[i], o.0[i]));
        }
        LaneMask(r)
    }
}

impl<const N: usize, const Z: bool> From<f64> for Lanes<N, Z> {
    #[inline(always)]
    fn from(x: f64) -> Self {
        Lanes([x; N])
    }
}

/// The eight-lane operations in 512-bit vectors (AVX-512F and DQ): each is the IEEE operation of
/// the lane loop it replaces, so results stay bit for bit the scalar solve's (the batch tests
/// compare them). LLVM's SLP vectoriser split about half of the loops' eight-lane operations into
/// two 256-bit halves (perf, AVX-512 build: 822 of the hot path's 1753 sampled instructions were
/// 256-bit); with these, a batched warm solve takes 16 % less time (warm_count, best of five
/// alternating runs: 1.29 s -> 1.11 s for 20 million solves).
///
/// Used only for `Lanes<8, true>` (`Z`, see [`Lanes`]), which exists only in the forward solve's
/// AVX-512 variant (`forward_batch_avx512`, called after detecting AVX-512F, VL and DQ); its AVX2
/// and baseline variants use four lanes, and the roof load and the noise propagation `Z = false`
/// in every variant. That is the safety contract of every `on_eight!` call site. Each function
/// panics unless `N` is 8 (a constant per instantiation, so the test costs nothing), and it is
/// never called for any other `N`: `on_eight!` tests first.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
mod zmm {
    use super::{LaneMask, Lanes};
    use core::arch::x86_64::*;

    /// The lanes of `a` as one vector.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn load<const N: usize, const Z: bool>(a: &Lanes<N, Z>) -> __m512d {
        assert!(N == 8);
        // SAFETY: `a` holds eight `f64`s (just checked); an unaligned load.
        unsafe { _mm512_loadu_pd(a.0.as_ptr()) }
    }

    /// `v` as lanes.
    #[inline]
    #[target_feature(enable = "avx512f")]
    fn store<const N: usize, const Z: bool>(v: __m512d) -> Lanes<N, Z> {
        assert!(N == 8);
        let mut r = Lanes([0.0; N]);
        // SAFETY: `r` holds eight `f64`s (just checked); an unaligned store.
        unsafe { _mm512_storeu_pd(r.0.as_mut_ptr(), v) };
        r
    }

    /// The mask `m` as a bit per lane.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub(super) fn bits<const N: usize, const Z: bool>(m: LaneMask<N, Z>) -> u8 {
        assert!(N == 8);
        // SAFETY: `m` holds eight `i64`s (just checked); an unaligned load.
        _mm512_movepi64_mask(unsafe { _mm512_loadu_epi64(m.0.as_ptr()) })
    }

    macro_rules! binary {
        ($($f:ident $i:ident),*) => {$(
            #[doc = concat!("`", stringify!($i), "`: the lane loop's `", stringify!($f), "`.")]
            #[inline]
            #[target_feature(enable = "avx512f")]
            pub(super) fn $f<const N: usize, const Z: bool>(a: Lanes<N, Z>, b: Lanes<N, Z>) -> Lanes<N, Z> {
                store($i(load(&a), load(&b)))
            }
        )*};
    }
    binary!(add _mm512_add_pd, sub _mm512_sub_pd, mul _mm512_mul_pd, div _mm512_div_pd);

    /// Square root, correctly rounded as `f64::sqrt`.
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(super) fn sqrt<const N: usize, const Z: bool>(a: Lanes<N, Z>) -> Lanes<N, Z> {
        store(_mm512_sqrt_pd(load(&a)))
    }

    /// `f64::abs` (the sign bit cleared).
    #[inline]
    #[target_feature(enable = "avx512f")]
    pub(super) fn abs<const N: usize, const Z: bool>(a: Lanes<N, Z>) -> Lanes<N, Z> {
        store(_mm512_abs_pd(load(&a)))
    }

    /// The comparison `P` (`_CMP_*`), all bits set where it holds: `LT_OQ`, `LE_OQ`, `GT_OQ`,
    /// `GE_OQ` and `EQ_OQ` are false for NaN as `<`, `<=`, `>`, `>=` and `==`, `NEQ_UQ` true as `!=`.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub(super) fn cmp<const P: i32, const N: usize, const Z: bool>(a: Lanes<N, Z>, b: Lanes<N, Z>) -> LaneMask<N, Z> {
        assert!(N == 8);
        let m = _mm512_movm_epi64(_mm512_cmp_pd_mask::<P>(load(&a), load(&b)));
        let mut r = LaneMask([0; N]);
        // SAFETY: `r` holds eight `i64`s (just checked); an unaligned store.
        unsafe { _mm512_storeu_epi64(r.0.as_mut_ptr(), m) };
        r
    }

    /// `a` where `m`, else `b` (a mask lane is all bits set or none, so this is the bitwise select
    /// of the lane loop).
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    pub(super) fn select<const N: usize, const Z: bool>(
        m: LaneMask<N, Z>,
        a: Lanes<N, Z>,
        b: Lanes<N, Z>,
    ) -> Lanes<N, Z> {
        store(_mm512_mask_blend_pd(bits(m), load(&b), load(&a)))
    }
}

/// Returns `$e` (a [`zmm`] call) from the enclosing lane operation when it has eight lanes (`$n`,
/// its lane count) that may use AVX-512 (`$z`, the type's `Z`); otherwise falls through to the lane
/// loop.
macro_rules! on_eight {
    ($z:ident, $n:ident, $e:expr) => {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        if $z && $n == 8 {
            // SAFETY: eight lanes run only on a processor with AVX-512F and DQ (see `zmm`).
            return unsafe { $e };
        }
    };
}

macro_rules! lane_ops {
    ($($op:ident $f:ident $opa:ident $fa:ident),*) => {$(
        impl<const N: usize, const Z: bool> $op for Lanes<N, Z> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                on_eight!(Z, N, zmm::$f(self, o));
                self.zip(o, |a, b| $op::$f(a, b))
            }
        }
        impl<const N: usize, const Z: bool> $op<f64> for Lanes<N, Z> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: f64) -> Self {
                on_eight!(Z, N, zmm::$f(self, Lanes::from(o)));
                self.map(|a| $op::$f(a, o))
            }
        }
        impl<const N: usize, const Z: bool> $opa for Lanes<N, Z> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                *self = $op::$f(*self, o);
            }
        }
    )*};
}
lane_ops!(Add add AddAssign add_assign, Sub sub SubAssign sub_assign, Mul mul MulAssign mul_assign, Div div DivAssign div_assign);

impl<const N: usize, const Z: bool> Neg for Lanes<N, Z> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

macro_rules! mask_ops {
    ($($op:ident $f:ident),*) => {$(
        impl<const N: usize, const Z: bool> $op for LaneMask<N, Z> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self.0;
                for (x, y) in r.iter_mut().zip(o.0) {
                    *x = $op::$f(*x, y);
                }
                LaneMask(r)
            }
        }
    )*};
}
mask_ops!(BitAnd bitand, BitOr bitor);

impl<const N: usize, const Z: bool> Not for LaneMask<N, Z> {
    type Output = Self;
    #[inline(always)]
    fn not(self) -> Self {
        LaneMask(self.0.map(|x| !x))
    }
}

impl<const N: usize, const Z: bool> Mask for LaneMask<N, Z> {
    #[inline(always)]
    fn all(self) -> bool {
        on_eight!(Z, N, zmm::bits(self) == 0xff);
        self.0.iter().fold(-1, |a, &x| a & x) != 0
    }
    #[inline(always)]
    fn any(self) -> bool {
        on_eight!(Z, N, zmm::bits(self) != 0);
        self.0.iter().fold(0, |a, &x| a | x) != 0
    }
}

impl<const N: usize, const Z: bool> Blend<Lanes<N, Z>> for LaneMask<N, Z> {
    #[inline(always)]
    fn blend(m: LaneMask<N, Z>, a: Self, b: Self) -> Self {
        (m & a) | (!m & b)
    }
}

impl<const N: usize, const Z: bool> Real for Lanes<N, Z> {
    type Mask = LaneMask<N, Z>;
    #[inline(always)]
    fn sqrt(self) -> Self {
        on_eight!(Z, N, zmm::sqrt(self));
        self.map(fmath::sqrt)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        on_eight!(Z, N, zmm::abs(self));
        self.map(f64::abs)
    }
    #[inline(always)]
    fn signum(self) -> Self {
        self.map(f64::signum)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        self.zip(o, f64::min)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        self.zip(o, f64::max)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (mut s, mut c) = ([0.0; N], [0.0; N]);
        for i in 0..N {
            (s[i], c[i]) = fmath::sin_cos(self.0[i]);
        }
        (Lanes(s), Lanes(c))
    }
    #[inline(always)]
    fn atan2(self, x: Self) -> Self {
        self.zip(x, fmath::atan2)
    }
    #[inline(always)]
    fn rem(self, m: f64) -> Self {
        self.map(|a| a % m)
    }
    #[inline(always)]
    fn lt(self, o: impl Into<Self>) -> LaneMask<N, Z> {
        let o = o.into();
        on_eight!(Z, N, zmm::cmp::<{ core::arch::x86_64::_CMP_LT_OQ }, N, Z>(self, o));
        self.test(o, |a, b| a < b)
    }
    #[inline(always)]
    fn le(self, o: impl Into<Self>) -> LaneMask<N, Z> {
        let o = o.into();
        on_eight!(Z, N, zmm::cmp::<{ core::arch::x86_64::_CMP_LE_OQ }, N, Z>(self, o));
        self.test(o, |a, b| a <= b)
    }
    #[inline(always)]
    fn gt(self, o: impl Into<Self>) -> LaneMask<N, Z> {
        let o = o.into();
        on_eight!(Z, N, zmm::cmp::<{ core::arch::x86_64::_CMP_GT_OQ }, N, Z>(self, o));
        self.test(o, |a, b| a > b)
    }
    #[inline(always)]
    fn ge(self, o: impl Into<Self>) -> LaneMask<N, Z> {
        let o = o.into();
        on_eight!(Z, N, zmm::cmp::<{ core::arch::x86_64::_CMP_GE_OQ }, N, Z>(self, o));
        self.test(o, |a, b| a >= b)
    }
    #[inline(always)]
    fn ne(self, o: impl Into<Self>) -> LaneMask<N, Z> {
        let o = o.into();
        on_eight!(Z, N, zmm::cmp::<{ core::arch::x86_64::_CMP_NEQ_UQ }, N, Z>(self, o));
        self.test(o, |a, b| a != b)
    }
    #[inline(always)]
    fn is_finite(self) -> LaneMask<N, Z> {
        // `x * 0` is zero for a finite `x` and NaN for an infinite or NaN one: the truth values of
        // `f64::is_finite`, in a form that stays a vector comparison. LLVM merges `is_finite` and
        // a comparison next to it (`x > 0`, `x != 0`) into one floating-point class test, which
        // AVX2 does lane by lane in integer registers (about 15 instructions per lane).
        let (x0, zero) = (self * 0.0, Lanes([0.0; N]));
        on_eight!(Z, N, zmm::cmp::<{ core::arch::x86_64::_CMP_EQ_OQ }, N, Z>(x0, zero));
        x0.test(zero, |a, b| a == b)
    }
    #[inline(always)]
    fn select(m: LaneMask<N, Z>, a: Self, b: Self) -> Self {
        on_eight!(Z, N, zmm::select(m, a, b));
        let mut r = b.0;
        for (i, x) in r.iter_mut().enumerate() {
            *x = f64::from_bits((a.0[i].to_bits() & m.0[i] as u64) | (x.to_bits() & !m.0[i] as u64));
        }
        Lanes(r)
    }
    #[inline(always)]
    fn branch<T: Blend<Self>>(m: LaneMask<N, Z>, a: impl FnOnce() -> T, b: impl FnOnce() -> T) -> T {
        // Each side is inlined at each of its call sites (the callers mark the closures
        // `#[inline(always)]`), so the usual case, every lane agreeing, runs one side straight, with
        // no merge of the two sides' results (measured under callgrind on the AVX2 build: 30 fewer
        // instructions per solve than one call site per side, results merged through `Option`s).
        if m.all() {
            return a();
        }
        if !m.any() {
            return b();
        }
        T::blend(m, a(), b())
    }
}

/// The constant vector `v` in every lane.
#[inline(always)]
pub(crate) fn splat2<R: Real>(v: crate::Vec2) -> Vector2<R> {
    Vector2::new(R::from(v.x), R::from(v.y))
}

/// Lane `i` of a value made of [`Lanes`]: the scalar value of support `i`.
pub(crate) trait Lane {
    /// The one-support value.
    type One;
    /// Lane `i`.
    fn lane(&self, i: usize) -> Self::One;
}

impl<const N: usize, const Z: bool> Lane for Lanes<N, Z> {
    type One = f64;
    #[inline(always)]
    fn lane(&self, i: usize) -> f64 {
        self.0[i]
    }
}

impl<T: Lane, const M: usize> Lane for [T; M] {
    type One = [T::One; M];
    #[inline(always)]
    fn lane(&self, i: usize) -> [T::One; M] {
        self.each_ref().map(|x| x.lane(i))
    }
}

impl<const N: usize, const Z: bool> Lane for Vector2<Lanes<N, Z>> {
    type One = crate::Vec2;
    #[inline(always)]
    fn lane(&self, i: usize) -> crate::Vec2 {
        // By reference: `self.x` would copy the lane vector to index into it.
        let v = &self.data.0[0];
        crate::Vec2::new(v[0].0[i], v[1].0[i])
    }
}

impl<const N: usize, const Z: bool> Lane for nalgebra::Matrix2<Lanes<N, Z>> {
    type One = crate::Matrix2;
    #[inline(always)]
    fn lane(&self, i: usize) -> crate::Matrix2 {
        // By reference: `map` would copy each element's vector to index into it.
        let c = &self.data.0;
        crate::Matrix2::new(c[0][0].0[i], c[1][0].0[i], c[0][1].0[i], c[1][1].0[i])
    }
}
