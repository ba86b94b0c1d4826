//! Forward kinematics: column lengths (S1, S2) to the whole attitude.
//!
//! The paper (Eq. (6), Sec. 1.2) solves eight loop-closure equations in eight angles with a
//! generic solver from a fixed guess. Here the mechanism's structure does most of the work:
//!
//! 1. The base-link-shield four-bar A-B-D-C has one degree of freedom, the rear-link angle
//!    theta1; for each theta1 it closes in closed form (a circle intersection on the assembly
//!    branch of the geometry), which fixes the shield and so the shield-canopy pin E
//!    (`Geometry::shield`).
//! 2. The canopy is one more rigid body hinged at E, placed by its angle theta6. Its two column
//!    sockets must sit at the column lengths from their base sockets:
//!    `r(theta1, theta6) = (|G - I| - S1, |F - H| - S2) = 0`, with
//!    `G = E + L_EG u(theta6 + d5)` and `F = G - L_FG u(theta6)` (Eq. (3), the listing's loops 2-3).
//!    That is a 2-unknown problem solved by Newton's method with its analytic Jacobian
//!    `dr/d(theta1, theta6)` (from `dE/dtheta1` of the four-bar), warm-started from the previous
//!    solution. The step is taken on the squared closure `(|G - I|^2 - S1^2) / 2 = 0` (same roots),
//!    whose Jacobian needs no square root or division (`Geometry::loop_jacobian_scaled`); the
//!    convergence test is on the lengths themselves. On the warm path one step from the
//!    prediction is the usual course and is written out straight.
//! 3. A cold start needs no guess: for fixed S1 the canopy closes in closed form too (G where the
//!    circles about E and I meet), so `f(theta1) = |F - H| - S2` is a function of theta1 alone.
//!    It is sampled on a table of the four-bar's reachable arc made once per geometry, a sign
//!    change brackets the root, Illinois regula falsi narrows it, and the Newton step polishes.
//!
//! [`Geometry::forward_batch`] runs the warm path for [`FORWARD_BATCH`] independent supports at
//! once, one per SIMD lane, with the same code (generic over its number type, see `lanes.rs`) and
//! bit for bit the same results; the supports' latency-bound chains then overlap.
//!
//! Every result carries a [`Status`]; no input produces a NaN or a panic.

use crate::fmath::{Angle, angle_of, circle_intersection, cross, dot, norm, norm2, perp, rotate, unit, wrap_tau};
use crate::geometry::{COLD_SAMPLES, Geometry, NEAR_MAX_STEP_RAD, NEAR_MIN_TRANSMISSION, ShieldState};
use crate::lanes::{Blend, Lane, LaneMask, Lanes, Real, splat2};
use crate::{Matrix2, Vec2};
use core::f64::consts::PI;
use nalgebra::Vector2;

/// Number of supports [`Geometry::forward_batch`] solves at once, one per SIMD lane: with AVX-512
/// all eight in one 512-bit vector per value; with AVX2 (and the baseline build) as two groups of
/// four, one 256-bit vector per value.
pub const FORWARD_BATCH: usize = 8;

/// Outcome of a solve. Anything but [`Status::Converged`] must not be used as good data.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Status {
    /// The pose closes, lies within the columns' stroke and away from toggle positions.
    Converged = 0,
    /// The pose closes but a column length lies outside the cylinder's stroke (for the inverse:
    /// the wanted attitude needs a length the columns cannot reach). The pose is returned.
    OutOfStroke = 1,
    /// No assembly of the mechanism has these column lengths (forward) or this height and pitch
    /// (inverse): the four-bar or the canopy loop cannot close on the support's branch.
    CannotClose = 2,
    /// The pose closes but lies at or near a toggle (singular) position, where the attitude is
    /// ill-conditioned in the column lengths. The pose is returned.
    Toggle = 3,
    /// The iteration did not reach the tolerance within the iteration limit.
    NotConverged = 4,
    /// An input was NaN or infinite.
    InvalidInput = 5,
    /// The pose closes within the stroke, but the canopy pitch exceeds the support's mechanical
    /// limit (`solver.max_pitch_deg`): the columns' stroke alone allows the kinematic model
    /// poses no real canopy reaches. The pose is returned.
    PitchLimit = 6,
}

impl Status {
    /// The status as a stable lower-case name (used in CSV and JSON output).
    pub const fn as_str(self) -> &'static str {
        match self {
            Status::Converged => "converged",
            Status::OutOfStroke => "out_of_stroke",
            Status::CannotClose => "cannot_close",
            Status::Toggle => "toggle",
            Status::NotConverged => "not_converged",
            Status::InvalidInput => "invalid_input",
            Status::PitchLimit => "pitch_limit",
        }
    }

    /// Whether this is good data (only [`Status::Converged`]).
    pub const fn is_good(self) -> bool {
        matches!(self, Status::Converged)
    }
}

impl core::fmt::Display for Status {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Absolute positions of every pin (mm) in the frame of [`crate::geometry`] (`R` as in [`Pose`]).
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct PinPoints<R = f64> {
    /// A: rear link base pin.
    pub a: Vector2<R>,
    /// B: front link base pin.
    pub b: Vector2<R>,
    /// C: rear link - shield pin.
    pub c: Vector2<R>,
    /// D: front link - shield pin.
    pub d: Vector2<R>,
    /// E: shield - canopy pin.
    pub e: Vector2<R>,
    /// F: rear column canopy socket.
    pub f: Vector2<R>,
    /// G: front column canopy socket.
    pub g: Vector2<R>,
    /// H: rear column base socket.
    pub h: Vector2<R>,
    /// I: front column base socket.
    pub i: Vector2<R>,
    /// Canopy tip (its height above the floor is the support height h, Eq. (4)).
    pub tip: Vector2<R>,
}

/// A solved attitude of the support.
///
/// `R` is `f64`; the crate's batched solver ([`Geometry::forward_batch`]) builds the poses of
/// several supports at once in the same type, one support per lane.
#[derive(Debug, Clone, Copy, PartialEq)]
#[repr(C)]
pub struct Pose<R = f64> {
    /// Front column length S1 = |G - I| (mm).
    pub front_mm: R,
    /// Rear column length S2 = |F - H| (mm).
    pub rear_mm: R,
    /// Support height h: the canopy tip above the floor (mm), Eq. (4).
    pub height_mm: R,
    /// Canopy pitch = pi - theta6 (rad), positive head-up (tip higher than the heel).
    pub pitch_rad: R,
    /// theta1..theta8 (rad, `[0, 2*pi)`): rear link A->C, front link B->D, shield C->D, shield
    /// C->E, canopy E->G, canopy F->G, rear column H->F, front column I->G (Fig. 2).
    pub theta_rad: [R; 8],
    /// Every pin.
    pub points: PinPoints<R>,
    /// Smallest transmission sine of the pose: the four-bar's (angle between B->D and C->D), the
    /// canopy's (angle at G between G->E and G->I), the normalised determinant of the loop
    /// Jacobian, and the sine of the climb angle of the shield-canopy pin E (it turns negative
    /// past the top of E's coupler curve, where the attitude folds over). 1 is best; 0 or less is
    /// a toggle position.
    pub min_transmission: R,
    /// d(height_mm, pitch_rad) / d(front_mm, rear_mm) at this pose (see
    /// [`Geometry::attitude_jacobian`]); NaN at a singular pose.
    pub jacobian: nalgebra::Matrix2<R>,
}

impl Pose<f64> {
    /// Canopy pitch in degrees, positive head-up.
    pub fn pitch_deg(&self) -> f64 {
        self.pitch_rad.to_degrees()
    }
}

/// The result of a forward or inverse solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution {
    /// What the solve found; only [`Status::Converged`] is good data.
    pub status: Status,
    /// The pose, when the mechanism closes (also for [`Status::OutOfStroke`],
    /// [`Status::PitchLimit`] and [`Status::Toggle`], flagged by the status); `None` otherwise.
    pub pose: Option<Pose>,
    /// Iterations used (Newton plus bracketing steps).
    pub iterations: u32,
    /// Largest loop-closure residual at the returned pose (mm); 0 when there is no pose.
    pub residual_mm: f64,
}

impl Default for Solution {
    /// A placeholder before any solve (for output arrays such as [`Geometry::forward_batch`]'s):
    /// no pose, status [`Status::NotConverged`], so never mistaken for good data.
    fn default() -> Self {
        Solution::failed(Status::NotConverged, 0)
    }
}

impl Solution {
    pub(crate) const fn failed(status: Status, iterations: u32) -> Self {
        Solution { status, pose: None, iterations, residual_mm: 0.0 }
    }
}

/// Warm-start state of one support's forward solver: the last converged (theta1, theta6).
///
/// A few bytes, `Copy`; keep one per support and pass it to every [`Geometry::forward`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WarmStart {
    q: Option<[Angle; 2]>,
    /// Column lengths of that solution.
    s: [f64; 2],
    /// dq/dS = (dr/dq)^-1 there, row-major: the first-order predictor for the next input.
    dq_ds: [f64; 4],
    /// theta2, theta3, theta7, theta8 of that solution, continued by small steps.
    out: [Angle; 4],
    /// Warm solves since the angles' unit vectors were last recomputed exactly.
    since_exact: u32,
}

impl Default for WarmStart {
    fn default() -> Self {
        let zero = Angle { rad: 0.0, u: Vec2::new(1.0, 0.0) };
        WarmStart { q: None, s: [0.0; 2], dq_ds: [0.0; 4], out: [zero; 4], since_exact: 0 }
    }
}

/// Warm solves between exact recomputations of the tracked unit vectors (bounds the drift of
/// the small-step rotations to round-off).
const RESYNC_EVERY: u32 = 1024;

impl WarmStart {
    /// Forget the previous solution (the next solve is a cold start).
    pub fn reset(&mut self) {
        self.q = None;
    }

    /// The previous solution moved to first order toward the new lengths:
    /// q0 = q + (dr/dq)^-1 (S - S_prev).
    #[inline(always)]
    fn predict(&mut self, s1: f64, s2: f64) -> Option<[Angle; 2]> {
        let mut q = self.q?;
        self.since_exact += 1;
        if self.since_exact >= RESYNC_EVERY {
            self.since_exact = 0;
            q = [q[0].resync(), q[1].resync()];
            for a in &mut self.out {
                *a = a.resync();
            }
        }
        Some(predicted(q, self.s, self.dq_ds, s1, s2))
    }

    /// Whether [`Geometry::forward_batch`] may solve this support in a lane: it is warm and its
    /// next prediction does not resynchronise the angles (every 1024th, done by the scalar path).
    #[inline(always)]
    fn lane_ready(&self) -> bool {
        // `&`, not `&&`: both tests are cheap, and without the short circuit there is no branch.
        self.q.is_some() & (self.since_exact + 1 < RESYNC_EVERY)
    }

    #[inline(always)]
    fn store(&mut self, q: [Angle; 2], out: [Angle; 4], s1: f64, s2: f64, j_inv: Option<&Matrix2>) {
        let dq_ds = match j_inv {
            Some(m) => [m.m11, m.m12, m.m21, m.m22],
            None => [0.0; 4],
        };
        self.set([q[0].normalised(), q[1].normalised()], out, s1, s2, dq_ds);
    }

    /// The fields [`WarmStart::store`] writes, with `q` renormalised and `dq_ds` (row-major, zero
    /// where the Jacobian is singular) already made (by [`Geometry::forward_batch`] for all lanes).
    #[inline(always)]
    fn set(&mut self, q: [Angle; 2], out: [Angle; 4], s1: f64, s2: f64, dq_ds: [f64; 4]) {
        self.q = Some(q);
        self.out = out;
        self.s = [s1, s2];
        self.dq_ds = dq_ds;
    }

    /// Whether there is a previous solution to start from.
    pub fn is_warm(&self) -> bool {
        self.q.is_some()
    }
}

/// The warm predictor of [`WarmStart::predict`], for every [`Real`]: the solution `q` at lengths
/// `s` with `dq/dS = m` (row-major), moved to first order to the lengths `s1`, `s2`.
#[inline(always)]
fn predicted<R: Real>(q: [Angle<R>; 2], s: [R; 2], m: [R; 4], s1: R, s2: R) -> [Angle<R>; 2] {
    let (d1, d2) = (s1 - s[0], s2 - s[1]);
    // `q` was renormalised when it was stored, and one small rotation keeps it unit to an ulp or
    // two (the Newton correction adds one more): the renormalisation is off this chain.
    [q[0].add_unnormalised(m[0] * d1 + m[1] * d2), q[1].add_unnormalised(m[2] * d1 + m[3] * d2)]
}

/// Lanes per vector of the AVX2 build of [`Geometry::forward_batch`] (and of its baseline build):
/// it solves [`FORWARD_BATCH`] supports as consecutive groups of this many. Never eight: eight
/// lanes (`Lanes<8>`) are the AVX-512 variant's, whose operations are 512-bit intrinsics
/// (`lanes::zmm`).
const HALF_BATCH: usize = 4;
const _: () = assert!(HALF_BATCH != 8);

/// Which instruction set [`Geometry::forward_lanes`] is built for: `BASELINE` (any processor),
/// `AVX2` (AVX2 detected; its 4x4 transposes), `AVX512` (AVX-512F detected; its 8x4 transposes).
const BASELINE: u8 = 0;
/// See [`BASELINE`].
const AVX2: u8 = 1;
/// See [`BASELINE`].
const AVX512: u8 = 2;

impl Geometry {
    /// [`Geometry::forward_batch`] built for AVX-512F: all [`FORWARD_BATCH`] (eight) lanes in one
    /// 512-bit vector per value, so each instruction does twice the work of an AVX2 one (measured
    /// against four lanes in 256-bit vectors, alternating rounds: a median 13 % to 23 % less wall
    /// time per support, by how busy the machine was; the eight-lane operations written as 512-bit
    /// intrinsics, `lanes::zmm`, took 16 % more off). Rust never fuses a multiply and an add (FMA
    /// comes with AVX-512F but is not used): the lanes stay bit-identical to the scalar solve.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx512f,avx512vl,avx512dq")]
    fn forward_batch_avx512(
        &self,
        front_mm: &[f64; FORWARD_BATCH],
        rear_mm: &[f64; FORWARD_BATCH],
        warm: &mut [WarmStart; FORWARD_BATCH],
        out: &mut [Solution; FORWARD_BATCH],
    ) {
        self.forward_lanes::<FORWARD_BATCH, AVX512>(front_mm, rear_mm, warm, out)
    }

    /// [`Geometry::forward_batch`] built for AVX2 (four `f64` lanes per instruction), without FMA
    /// (the lanes stay bit-identical to the scalar solve): the supports in groups of
    /// [`HALF_BATCH`], one 256-bit vector per value.
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    fn forward_batch_avx2(
        &self,
        front_mm: &[f64; FORWARD_BATCH],
        rear_mm: &[f64; FORWARD_BATCH],
        warm: &mut [WarmStart; FORWARD_BATCH],
        out: &mut [Solution; FORWARD_BATCH],
    ) {
        let (w, o) = (warm.as_chunks_mut::<HALF_BATCH>().0, out.as_chunks_mut::<HALF_BATCH>().0);
        let (f, r) = (front_mm.as_chunks::<HALF_BATCH>().0, rear_mm.as_chunks::<HALF_BATCH>().0);
        for (((f, r), w), o) in f.iter().zip(r).zip(w).zip(o) {
            self.forward_lanes::<HALF_BATCH, AVX2>(f, r, w, o);
        }
    }

    /// [`Geometry::forward_batch`] for the baseline instruction set: the supports in groups of
    /// [`HALF_BATCH`], as in the AVX2 build.
    fn forward_batch_baseline(
        &self,
        front_mm: &[f64; FORWARD_BATCH],
        rear_mm: &[f64; FORWARD_BATCH],
        warm: &mut [WarmStart; FORWARD_BATCH],
        out: &mut [Solution; FORWARD_BATCH],
    ) {
        let (w, o) = (warm.as_chunks_mut::<HALF_BATCH>().0, out.as_chunks_mut::<HALF_BATCH>().0);
        let (f, r) = (front_mm.as_chunks::<HALF_BATCH>().0, rear_mm.as_chunks::<HALF_BATCH>().0);
        for (((f, r), w), o) in f.iter().zip(r).zip(w).zip(o) {
            self.forward_lanes::<HALF_BATCH, BASELINE>(f, r, w, o);
        }
    }
}

/// A placeholder for the gathers of a warm state that holds no solution (never used: such a support
/// is not solved in a lane).
const ZERO_ANGLES: [Angle; 2] = [Angle { rad: 0.0, u: Vec2::new(1.0, 0.0) }; 2];

/// The inputs of [`Geometry::forward_lanes`], support `src[k]`'s in lane `k`. Aligned to 64 bytes so
/// that with eight lanes each field is one aligned 512-bit vector.
#[repr(align(64))]
struct LaneInputs<const N: usize> {
    s1: Lanes<N>,
    s2: Lanes<N>,
    /// The warm state's fields of the same names.
    q: [Angle<Lanes<N>>; 2],
    s: [Lanes<N>; 2],
    dq_ds: [Lanes<N>; 4],
    out: [Angle<Lanes<N>>; 4],
}

/// The results of [`Geometry::forward_lanes`] for all lanes, for [`scatter_transposed`] (every lane
/// solved, AVX2 or AVX-512) or [`Geometry::scatter_outputs`]. Aligned as [`LaneInputs`].
#[repr(align(64))]
struct LaneOutputs<const N: usize> {
    pose: Pose<Lanes<N>>,
    residual_mm: Lanes<N>,
    /// The warm state's fields of the same names, as [`WarmStart::store`] makes them.
    q: [Angle<Lanes<N>>; 2],
    out: [Angle<Lanes<N>>; 4],
    dq_ds: [Lanes<N>; 4],
    /// Each lane's [`Status`] as its discriminant ([`Geometry::status_lanes`]).
    status: LaneMask<N>,
}

/// The [`Status`] whose discriminant is `code & 7` (the codes [`Geometry::status_lanes`] makes; the
/// unused codes 2, 4, 5 and 7 map to their statuses or to `NotConverged`, never reached).
const STATUS_BY_CODE: [Status; 8] = [
    Status::Converged,
    Status::OutOfStroke,
    Status::CannotClose,
    Status::Toggle,
    Status::NotConverged,
    Status::InvalidInput,
    Status::PitchLimit,
    Status::NotConverged,
];

// The table inverts `Status as i64` (the codes `status_lanes` makes), whatever the discriminants.
const _: () = {
    let all = [
        Status::Converged,
        Status::OutOfStroke,
        Status::CannotClose,
        Status::Toggle,
        Status::NotConverged,
        Status::InvalidInput,
        Status::PitchLimit,
    ];
    let mut i = 0;
    while i < all.len() {
        assert!(STATUS_BY_CODE[all[i] as usize & 7] as u8 == all[i] as u8);
        i += 1;
    }
};

/// Lane `k`'s status from the codes of [`Geometry::status_lanes`].
#[inline(always)]
fn status_lane<const N: usize>(codes: &LaneMask<N>, k: usize) -> Status {
    STATUS_BY_CODE[(codes.0[k] & 7) as usize]
}

/// Gathers [`LaneInputs`] from the supports' own arrays. Out of line on purpose: its results reach
/// the solve through memory, as whole vectors. Inlined (with [`Geometry::scatter_outputs`]), the
/// loads are single `f64`s that LLVM's SLP vectoriser follows lane by lane, and it vectorised the
/// solve only in part, in pairs of lanes and scalars (measured under callgrind on the AVX2 build:
/// 1117 instructions per solve instead of 916).
#[inline(never)]
fn gather_inputs<const N: usize>(
    front_mm: &[f64; N],
    rear_mm: &[f64; N],
    warm: &[WarmStart; N],
    src: &[usize; N],
) -> LaneInputs<N> {
    let w: [&WarmStart; N] = core::array::from_fn(|k| &warm[src[k]]);
    // `lane_ready` checked that each source lane holds a solution (the fallback is never used).
    let q = w.map(|w| w.q.as_ref().unwrap_or(&ZERO_ANGLES));
    // Each field built whole in place (no zeroed array first, no copy out).
    let lanes = |f: &dyn Fn(usize) -> f64| Lanes(core::array::from_fn(f));
    let angle = |f: &dyn Fn(usize) -> Angle| Angle {
        rad: lanes(&|k| f(k).rad),
        u: Vector2::new(lanes(&|k| f(k).u.x), lanes(&|k| f(k).u.y)),
    };
    LaneInputs {
        s1: lanes(&|k| front_mm[src[k]]),
        s2: lanes(&|k| rear_mm[src[k]]),
        q: [angle(&|k| q[k][0]), angle(&|k| q[k][1])],
        s: [lanes(&|k| w[k].s[0]), lanes(&|k| w[k].s[1])],
        dq_ds: [
            lanes(&|k| w[k].dq_ds[0]),
            lanes(&|k| w[k].dq_ds[1]),
            lanes(&|k| w[k].dq_ds[2]),
            lanes(&|k| w[k].dq_ds[3]),
        ],
        out: [angle(&|k| w[k].out[0]), angle(&|k| w[k].out[1]), angle(&|k| w[k].out[2]), angle(&|k| w[k].out[3])],
    }
}

/// `Angle` keeps Rust's layout (`#[repr(C)]` on it cost the scalar solve 7 instructions), so the
/// transposes ([`gather_transposed`], [`gather_transposed8`], [`scatter_transposed`]) rely on this
/// check that its fields lie in the same order in one lane, in four and in eight.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
const _: () = {
    use core::mem::offset_of;
    assert!(offset_of!(Angle<Lanes<4>>, rad) == 4 * offset_of!(Angle, rad));
    assert!(offset_of!(Angle<Lanes<4>>, u) == 4 * offset_of!(Angle, u));
    assert!(offset_of!(Angle<Lanes<8>>, rad) == 8 * offset_of!(Angle, rad));
    assert!(offset_of!(Angle<Lanes<8>>, u) == 8 * offset_of!(Angle, u));
};

/// `t` as the `M` `f64`s it is made of.
///
/// # Safety
/// `T` must consist of `M` `f64`s and nothing else (no padding): `f64`, arrays of such types,
/// structs of them ([`Pose`], [`PinPoints`], [`Angle`], nalgebra's matrices, [`Lanes`]); the caller
/// relies on their order only where it is fixed (`#[repr(C)]`) or checked. The size is checked at
/// compile time.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline(always)]
unsafe fn as_f64s_mut<T, const M: usize>(t: &mut T) -> &mut [f64; M] {
    const { assert!(core::mem::size_of::<T>() == 8 * M) };
    // SAFETY: the caller's contract: `T` is `M` `f64`s (size checked above), aligned as `f64`.
    unsafe { &mut *(t as *mut T).cast::<[f64; M]>() }
}

/// `t`, made of `M` lane vectors of `N` `f64`s, as those vectors (one row per field, one column
/// per lane).
///
/// # Safety
/// As [`as_f64s_mut`], with `[f64; N]` (a `Lanes<N>`) in place of `f64`.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline(always)]
unsafe fn as_f64s<T, const N: usize, const M: usize>(t: &T) -> &[[f64; N]; M] {
    const { assert!(core::mem::size_of::<T>() == 8 * N * M) };
    // SAFETY: the caller's contract: `T` is `M` `[f64; N]`s (size checked above).
    unsafe { &*(t as *const T).cast::<[[f64; N]; M]>() }
}

/// Writes lane `k` of `src` (`M` fields of `N` lanes each) to `dst[k]`, four fields of four lanes
/// at a time by a 4x4 transpose in AVX registers. For `N` a multiple of four (the AVX2 build's
/// `N == 4`); the lanes beyond the last multiple of four are not written.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[inline]
fn transpose4<const M: usize, const N: usize>(src: &[[f64; N]; M], mut dst: [&mut [f64; M]; N]) {
    use core::arch::x86_64::{_mm256_loadu_pd, _mm256_storeu_pd};
    for (b, d) in dst.chunks_exact_mut(4).enumerate() {
        let [d0, d1, d2, d3] = d else { return };
        let l = 4 * b;
        let mut f = 0;
        while f + 4 <= M {
            let r = &src[f..f + 4];
            // SAFETY: `r` holds four rows of `N` `f64`s, lanes `l..l + 4` of which are read
            // (`l + 4 <= N`), and each `dst[k][f..f + 4]` four `f64`s (`f + 4 <= M`); the loads and
            // stores are unaligned ones.
            unsafe {
                let t = transpose_4x4([0, 1, 2, 3].map(|j| _mm256_loadu_pd(r[j][l..l + 4].as_ptr())));
                _mm256_storeu_pd(d0[f..f + 4].as_mut_ptr(), t[0]);
                _mm256_storeu_pd(d1[f..f + 4].as_mut_ptr(), t[1]);
                _mm256_storeu_pd(d2[f..f + 4].as_mut_ptr(), t[2]);
                _mm256_storeu_pd(d3[f..f + 4].as_mut_ptr(), t[3]);
            }
            f += 4;
        }
        while f < M {
            (d0[f], d1[f], d2[f], d3[f]) = (src[f][l], src[f][l + 1], src[f][l + 2], src[f][l + 3]);
            f += 1;
        }
    }
}

/// The lanes' inputs with the lengths (given and at the warm solution) filled in and the angles
/// and `dq_ds` zero: the part of [`gather_transposed`] and [`gather_transposed8`] that needs no
/// transpose.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline(always)]
fn lengths_only<const N: usize>(front_mm: &[f64; N], rear_mm: &[f64; N], warm: &[WarmStart; N]) -> LaneInputs<N> {
    let zero = Lanes::from(0.0);
    let angle = Angle { rad: zero, u: Vector2::new(zero, zero) };
    LaneInputs {
        s1: Lanes(*front_mm),
        s2: Lanes(*rear_mm),
        q: [angle; 2],
        s: [Lanes(core::array::from_fn(|k| warm[k].s[0])), Lanes(core::array::from_fn(|k| warm[k].s[1]))],
        dq_ds: [zero; 4],
        out: [angle; 4],
    }
}

/// [`gather_inputs`] for four supports that are all ready (`src` the identity), the warm states'
/// `q`, `out` and `dq_ds` read by 4x4 transposes ([`transpose_4x4`]). For `N == 4` (the AVX2
/// build); eight lanes have [`gather_transposed8`].
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn gather_transposed<const N: usize>(front_mm: &[f64; N], rear_mm: &[f64; N], warm: &[WarmStart; N]) -> LaneInputs<N> {
    let mut r = lengths_only(front_mm, rear_mm, warm);
    // SAFETY: as in `scatter_transposed`: views of `f64`s in the same order in one lane and in
    // four (`Angle`'s order asserted at compile time after `gather_inputs`), `N` 4.
    unsafe {
        let q = warm.each_ref().map(|w| as_f64s_ref(w.q.as_ref().unwrap_or(&ZERO_ANGLES)));
        gather4::<6, N>(q, as_lanes_mut(&mut r.q));
        gather4::<12, N>(warm.each_ref().map(|w| as_f64s_ref(&w.out)), as_lanes_mut(&mut r.out));
        gather4::<4, N>(warm.each_ref().map(|w| &w.dq_ds), as_lanes_mut(&mut r.dq_ds));
    }
    r
}

/// [`transpose4`] for eight lanes (`N == 8`; any other `N` writes nothing), with AVX-512F: eight
/// fields at a time by [`transpose_8x8`]; then each row of four fields is read as one 512-bit
/// vector per field and its halves (lanes 0-3, 4-7) transposed as there.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx512f")]
#[inline]
fn transpose8<const M: usize, const N: usize>(src: &[[f64; N]; M], mut dst: [&mut [f64; M]; N]) {
    use core::arch::x86_64::{
        _mm256_storeu_pd, _mm512_castpd512_pd256, _mm512_extractf64x4_pd, _mm512_loadu_pd, _mm512_storeu_pd,
    };
    let [d0, d1, d2, d3, d4, d5, d6, d7] = &mut dst[..] else { return };
    let mut f = 0;
    while f + 8 <= M {
        let r = &src[f..f + 8];
        // SAFETY: `r` holds eight rows of eight `f64`s and each `dst[k][f..f + 8]` eight `f64`s
        // (`f + 8 <= M`); the loads and stores are unaligned ones.
        unsafe {
            let t = transpose_8x8(core::array::from_fn(|j| _mm512_loadu_pd(r[j].as_ptr())));
            for (d, t) in
                [&mut *d0, &mut *d1, &mut *d2, &mut *d3, &mut *d4, &mut *d5, &mut *d6, &mut *d7].into_iter().zip(t)
            {
                _mm512_storeu_pd(d[f..f + 8].as_mut_ptr(), t);
            }
        }
        f += 8;
    }
    while f + 4 <= M {
        let r = &src[f..f + 4];
        // SAFETY: `r` holds four rows of eight `f64`s and each `dst[k][f..f + 4]` four `f64`s
        // (`f + 4 <= M`); the loads and stores are unaligned ones.
        unsafe {
            let v = [0, 1, 2, 3].map(|j| _mm512_loadu_pd(r[j].as_ptr()));
            let lo = transpose_4x4(v.map(|x| _mm512_castpd512_pd256(x)));
            let hi = transpose_4x4(v.map(|x| _mm512_extractf64x4_pd::<1>(x)));
            for (d, t) in [&mut *d0, &mut *d1, &mut *d2, &mut *d3].into_iter().zip(lo) {
                _mm256_storeu_pd(d[f..f + 4].as_mut_ptr(), t);
            }
            for (d, t) in [&mut *d4, &mut *d5, &mut *d6, &mut *d7].into_iter().zip(hi) {
                _mm256_storeu_pd(d[f..f + 4].as_mut_ptr(), t);
            }
        }
        f += 4;
    }
    while f < M {
        for (k, d) in
            [&mut *d0, &mut *d1, &mut *d2, &mut *d3, &mut *d4, &mut *d5, &mut *d6, &mut *d7].into_iter().enumerate()
        {
            d[f] = src[f][k];
        }
        f += 1;
    }
}

/// [`gather4`] for eight lanes (`N == 8`; any other `N` writes nothing), with AVX-512F: eight
/// fields at a time by [`transpose_8x8`], then four at a time by the two halves' 4x4 transposes
/// joined into one 512-bit vector per field; stored whole (so that the solve's 512-bit loads of
/// them are forwarded from the stores).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx512f")]
#[inline]
fn gather8<const M: usize, const N: usize>(src: [&[f64; M]; N], dst: &mut [[f64; N]; M]) {
    use core::arch::x86_64::{
        _mm256_loadu_pd, _mm512_castpd256_pd512, _mm512_insertf64x4, _mm512_loadu_pd, _mm512_set_pd, _mm512_storeu_pd,
    };
    let [s0, s1, s2, s3, s4, s5, s6, s7] = &src[..] else { return };
    let mut f = 0;
    while f + 8 <= M {
        let d = &mut dst[f..f + 8];
        // SAFETY: each `src[k][f..f + 8]` holds eight `f64`s (`f + 8 <= M`) and each row of `d`
        // eight; unaligned loads and stores.
        unsafe {
            let rows = [s0, s1, s2, s3, s4, s5, s6, s7].map(|s| _mm512_loadu_pd(s[f..f + 8].as_ptr()));
            for (d, t) in d.iter_mut().zip(transpose_8x8(rows)) {
                _mm512_storeu_pd(d.as_mut_ptr(), t);
            }
        }
        f += 8;
    }
    while f + 4 <= M {
        let d = &mut dst[f..f + 4];
        // SAFETY: each `src[k][f..f + 4]` holds four `f64`s (`f + 4 <= M`) and each row of `d`
        // eight; unaligned loads and stores.
        unsafe {
            let lo = transpose_4x4([s0, s1, s2, s3].map(|s| _mm256_loadu_pd(s[f..f + 4].as_ptr())));
            let hi = transpose_4x4([s4, s5, s6, s7].map(|s| _mm256_loadu_pd(s[f..f + 4].as_ptr())));
            for j in 0..4 {
                let v = _mm512_insertf64x4::<1>(_mm512_castpd256_pd512(lo[j]), hi[j]);
                _mm512_storeu_pd(d[j].as_mut_ptr(), v);
            }
        }
        f += 4;
    }
    while f < M {
        // SAFETY: `dst[f]` holds eight `f64`s; an unaligned store.
        unsafe {
            let v = _mm512_set_pd(s7[f], s6[f], s5[f], s4[f], s3[f], s2[f], s1[f], s0[f]);
            _mm512_storeu_pd(dst[f].as_mut_ptr(), v);
        }
        f += 1;
    }
}

/// [`gather_transposed`] for eight supports, with [`gather8`]'s 8x4 transposes.
///
/// # Safety
/// The processor has AVX-512F.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline(always)]
unsafe fn gather_transposed8<const N: usize>(
    front_mm: &[f64; N],
    rear_mm: &[f64; N],
    warm: &[WarmStart; N],
) -> LaneInputs<N> {
    let mut r = lengths_only(front_mm, rear_mm, warm);
    // SAFETY: as in `gather_transposed`, with eight lanes; the processor has AVX-512F (the
    // caller's contract).
    unsafe {
        let q = warm.each_ref().map(|w| as_f64s_ref(w.q.as_ref().unwrap_or(&ZERO_ANGLES)));
        gather8::<6, N>(q, as_lanes_mut(&mut r.q));
        gather8::<12, N>(warm.each_ref().map(|w| as_f64s_ref(&w.out)), as_lanes_mut(&mut r.out));
        gather8::<4, N>(warm.each_ref().map(|w| &w.dq_ds), as_lanes_mut(&mut r.dq_ds));
    }
    r
}

/// The inverse of [`transpose4`]: field `f` of `src[k]` written to lane `k` of field `f` of `dst`,
/// for `N` a multiple of four as there.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[inline]
fn gather4<const M: usize, const N: usize>(src: [&[f64; M]; N], dst: &mut [[f64; N]; M]) {
    use core::arch::x86_64::{_mm256_loadu_pd, _mm256_storeu_pd};
    for (b, s) in src.chunks_exact(4).enumerate() {
        let [s0, s1, s2, s3] = s else { return };
        let l = 4 * b;
        let mut f = 0;
        while f + 4 <= M {
            let d = &mut dst[f..f + 4];
            // SAFETY: each `src[k][f..f + 4]` holds four `f64`s (`f + 4 <= M`) and each row of `d`
            // `N`, of which lanes `l..l + 4` are written (`l + 4 <= N`); unaligned loads and stores.
            unsafe {
                let r = [s0, s1, s2, s3].map(|s| _mm256_loadu_pd(s[f..f + 4].as_ptr()));
                let t = transpose_4x4(r);
                for j in 0..4 {
                    _mm256_storeu_pd(d[j][l..l + 4].as_mut_ptr(), t[j]);
                }
            }
            f += 4;
        }
        while f < M {
            dst[f][l..l + 4].copy_from_slice(&[s0[f], s1[f], s2[f], s3[f]]);
            f += 1;
        }
    }
}

/// The 4x4 transpose of the rows `r`: row `j` of the result is `(r[0][j], r[1][j], r[2][j], r[3][j])`.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx2")]
#[inline]
fn transpose_4x4(r: [core::arch::x86_64::__m256d; 4]) -> [core::arch::x86_64::__m256d; 4] {
    use core::arch::x86_64::{_mm256_permute2f128_pd, _mm256_unpackhi_pd, _mm256_unpacklo_pd};
    let (t0, t1) = (_mm256_unpacklo_pd(r[0], r[1]), _mm256_unpackhi_pd(r[0], r[1]));
    let (t2, t3) = (_mm256_unpacklo_pd(r[2], r[3]), _mm256_unpackhi_pd(r[2], r[3]));
    [
        _mm256_permute2f128_pd::<0x20>(t0, t2),
        _mm256_permute2f128_pd::<0x20>(t1, t3),
        _mm256_permute2f128_pd::<0x31>(t0, t2),
        _mm256_permute2f128_pd::<0x31>(t1, t3),
    ]
}

/// The 8x8 transpose of `r` (row `i` lane `j` to row `j` lane `i`) in AVX-512F registers: 8
/// unpacks of pairs of rows, then two rounds of 8 shuffles of 128-bit pairs (24 shuffles for 64
/// values; two [`transpose_4x4`]s per four fields of eight lanes take 16 for 32, plus the joins).
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[target_feature(enable = "avx512f")]
#[inline]
fn transpose_8x8(r: [core::arch::x86_64::__m512d; 8]) -> [core::arch::x86_64::__m512d; 8] {
    use core::arch::x86_64::{_mm512_shuffle_f64x2, _mm512_unpackhi_pd, _mm512_unpacklo_pd};
    // t[2k] = (r[2k][0], r[2k+1][0], r[2k][2], r[2k+1][2], ...), t[2k+1] the odd columns.
    let t: [_; 8] = core::array::from_fn(|i| {
        if i % 2 == 0 { _mm512_unpacklo_pd(r[i], r[i + 1]) } else { _mm512_unpackhi_pd(r[i - 1], r[i]) }
    });
    // 128-bit pairs (0, 2, 0, 2) and (1, 3, 1, 3) of two vectors: 0x88 and 0xdd.
    let even = |a, b| _mm512_shuffle_f64x2::<0x88>(a, b);
    let odd = |a, b| _mm512_shuffle_f64x2::<0xdd>(a, b);
    // u: columns (0, 4), (2, 6), (1, 5), (3, 7) of rows 0-3, then of rows 4-7.
    let u = [
        even(t[0], t[2]),
        odd(t[0], t[2]),
        even(t[1], t[3]),
        odd(t[1], t[3]),
        even(t[4], t[6]),
        odd(t[4], t[6]),
        even(t[5], t[7]),
        odd(t[5], t[7]),
    ];
    [
        even(u[0], u[4]),
        even(u[2], u[6]),
        even(u[1], u[5]),
        even(u[3], u[7]),
        odd(u[0], u[4]),
        odd(u[2], u[6]),
        odd(u[1], u[5]),
        odd(u[3], u[7]),
    ]
}

/// [`as_f64s_mut`] for a shared reference.
///
/// # Safety
/// As [`as_f64s_mut`].
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline(always)]
unsafe fn as_f64s_ref<T, const M: usize>(t: &T) -> &[f64; M] {
    const { assert!(core::mem::size_of::<T>() == 8 * M) };
    // SAFETY: the caller's contract: `T` is `M` `f64`s (size checked above), aligned as `f64`.
    unsafe { &*(t as *const T).cast::<[f64; M]>() }
}

/// [`as_f64s`] for a mutable reference.
///
/// # Safety
/// As [`as_f64s`].
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline(always)]
unsafe fn as_lanes_mut<T, const N: usize, const M: usize>(t: &mut T) -> &mut [[f64; N]; M] {
    const { assert!(core::mem::size_of::<T>() == 8 * N * M) };
    // SAFETY: the caller's contract: `T` is `M` `[f64; N]`s (size checked above).
    unsafe { &mut *(t as *mut T).cast::<[[f64; N]; M]>() }
}

/// A placeholder for a solution that holds no pose yet, before the transposes overwrite every
/// field of it. Out of line and cold: it is made only on a solution's first solve.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[cold]
#[inline(never)]
fn placeholder_pose() -> Pose {
    let z = Vec2::zeros();
    Pose {
        front_mm: 0.0,
        rear_mm: 0.0,
        height_mm: 0.0,
        pitch_rad: 0.0,
        theta_rad: [0.0; 8],
        points: PinPoints { a: z, b: z, c: z, d: z, e: z, f: z, g: z, h: z, i: z, tip: z },
        min_transmission: 0.0,
        jacobian: Matrix2::zeros(),
    }
}

/// Writes every lane of `lanes` to support `k`'s solution and warm state (lane `k` to `sols[k]` and
/// `warm[k]`): what [`Geometry::forward`] gives on its usual course, one Newton step from the
/// prediction, for inputs `front_mm`, `rear_mm`. The fields that are `f64`s are written by 4x4
/// transposes ([`transpose4`] for four lanes, [`transpose8`] for eight). A field that is an `Option` is made `Some` first and then
/// overwritten: a solution's pose is `Some` after its first solve, and a solved lane's warm state
/// holds a solution (`WarmStart::lane_ready`). Inlined into the solve, so that the lanes' results
/// go from registers into the transposes instead of through a stack copy of [`LaneOutputs`] (a
/// function with `#[target_feature]` cannot be `#[inline(always)]`, and LLVM kept it out of line).
///
/// # Safety
/// The processor has AVX2, and AVX-512F if `N` is 8.
#[cfg(all(feature = "std", target_arch = "x86_64"))]
#[inline(always)]
unsafe fn scatter_transposed<const N: usize>(
    lanes: &LaneOutputs<N>,
    front_mm: &[f64; N],
    rear_mm: &[f64; N],
    sols: &mut [Solution; N],
    warm: &mut [WarmStart; N],
) {
    // Pose: 4 lengths and angles, 8 thetas, 10 points, the transmission, a 2x2 matrix; the warm
    // state's `q` (two angles of three `f64`s), `out` (four) and `dq_ds`.
    // SAFETY: each view is of a type made of `f64`s only, in the same order in one lane and in four
    // (`Pose`, `PinPoints` and nalgebra's matrices are `#[repr(C)]`, `Angle`'s order is asserted
    // at compile time after `gather_inputs`, `Lanes` is an array), and `N` is 4 or 8 (checked by
    // the caller and by the views' sizes); the processor has AVX2, and AVX-512F for eight lanes
    // (the caller's contract).
    unsafe {
        let pose = sols.each_mut().map(|s| as_f64s_mut(&mut *s.pose.get_or_insert_with(placeholder_pose)));
        let q = warm.each_mut().map(|w| as_f64s_mut(&mut *w.q.get_or_insert(ZERO_ANGLES)));
        if N == 8 {
            transpose8::<37, N>(as_f64s(&lanes.pose), pose);
            transpose8::<6, N>(as_f64s(&lanes.q), q);
            transpose8::<12, N>(as_f64s(&lanes.out), warm.each_mut().map(|w| as_f64s_mut(&mut w.out)));
            transpose8::<4, N>(as_f64s(&lanes.dq_ds), warm.each_mut().map(|w| &mut w.dq_ds));
        } else {
            transpose4::<37, N>(as_f64s(&lanes.pose), pose);
            transpose4::<6, N>(as_f64s(&lanes.q), q);
            transpose4::<12, N>(as_f64s(&lanes.out), warm.each_mut().map(|w| as_f64s_mut(&mut w.out)));
            transpose4::<4, N>(as_f64s(&lanes.dq_ds), warm.each_mut().map(|w| &mut w.dq_ds));
        }
    }
    for k in 0..N {
        let sol = &mut sols[k];
        sol.status = status_lane(&lanes.status, k);
        (sol.iterations, sol.residual_mm) = (1, lanes.residual_mm.lane(k));
        let w = &mut warm[k];
        // What `WarmStart::predict` did on this course, then the store of `forward`.
        w.since_exact += 1;
        w.s = [front_mm[k], rear_mm[k]];
    }
}

/// The largest loop-closure residual (mm) at loop state `s` for lengths `s1`, `s2`.
#[inline(always)]
fn residual<R: Real>(s: &LoopState<R>, s1: R, s2: R) -> R {
    (s.lg - s1).abs().max((s.lf - s2).abs())
}

/// A sign-change bracket narrowed by the Illinois variant of regula falsi: the secant through the
/// ends, with the retained end's value halved when the same end is kept twice in a row (which
/// keeps the convergence superlinear where plain regula falsi stalls).
struct Illinois {
    a: f64,
    fa: f64,
    b: f64,
    fb: f64,
    /// The last update kept `a` as well.
    side: bool,
}

impl Illinois {
    /// The next trial point: the secant root of the bracket.
    fn next(&self) -> f64 {
        (self.a * self.fb - self.b * self.fa) / (self.fb - self.fa)
    }

    /// Takes the trial point `c` with value `fc` as the new `b`.
    fn update(&mut self, c: f64, fc: f64) {
        if fc * self.fb < 0.0 {
            self.a = self.b;
            self.fa = self.fb;
            self.side = false;
        } else {
            if self.side {
                self.fa *= 0.5;
            }
            self.side = true;
        }
        self.b = c;
        self.fb = fc;
    }
}

/// The reduced function at one rear-link angle: `f = |F - H| - S2` and `df/dtheta1`.
#[derive(Debug, Clone, Copy)]
struct Reduced {
    t: f64,
    f: f64,
    df: f64,
}

/// Up to four sign-change brackets `(a, f(a), b, f(b))` of the reduced function, in a fixed array.
#[derive(Default)]
struct Brackets {
    items: [(f64, f64, f64, f64); 4],
    n: usize,
}

impl Brackets {
    fn push(&mut self, a: f64, fa: f64, b: f64, fb: f64) {
        if self.n < self.items.len() {
            self.items[self.n] = (a, fa, b, fb);
            self.n += 1;
        }
    }
}

/// Loop state at one (theta1, theta6).
#[derive(Debug, Clone, Copy)]
pub(crate) struct LoopState<R = f64> {
    pub st: ShieldState<R>,
    pub u5: Vector2<R>,
    pub u6: Vector2<R>,
    pub g: Vector2<R>,
    pub f: Vector2<R>,
    pub gi: Vector2<R>,
    pub fh: Vector2<R>,
    pub lg: R,
    pub lf: R,
}

impl Geometry {
    /// The mechanism at (theta1, theta6): shield from the four-bar, canopy from its angle.
    #[inline(always)]
    pub(crate) fn loop_state(&self, theta1: f64, theta6: f64) -> Option<LoopState> {
        let (s, closes) = self.loop_state_u(unit(theta1), unit(theta6));
        closes.then_some(s)
    }

    /// [`Geometry::loop_state`] at the directions u1 = u(theta1), u6 = u(theta6), for every
    /// [`Real`]: the state and whether the four-bar closes there.
    #[inline(always)]
    pub(crate) fn loop_state_u<R: Real>(&self, u1: Vector2<R>, u6: Vector2<R>) -> (LoopState<R>, R::Mask) {
        let (st, closes) = self.shield_u(u1);
        (self.loop_state_from(st, u6), closes)
    }

    /// [`Geometry::loop_state`] with the shield's state `st` given, canopy at u6 = u(theta6).
    #[inline(always)]
    pub(crate) fn loop_state_from<R: Real>(&self, st: ShieldState<R>, u6: Vector2<R>) -> LoopState<R> {
        let u5 = rotate(u6, R::from(self.rot5.0), R::from(self.rot5.1));
        let g = st.e + u5 * R::from(self.p.canopy_eg_mm);
        let f = g - u6 * R::from(self.p.canopy_fg_mm);
        let gi = g - splat2(self.i);
        let fh = f - splat2(self.h);
        LoopState { st, u5, u6, g, f, gi, fh, lg: norm(gi), lf: norm(fh) }
    }

    /// d(|G - I|^2 / 2, |F - H|^2 / 2) / d(theta1, theta6) with its first column (the theta1
    /// derivatives) times the four-bar's `den` ([`ShieldState::de_scaled`]): the rows of the
    /// loop Jacobian J = d(|G - I|, |F - H|) / d(theta1, theta6) times |G - I| and |F - H|, so
    /// `J = diag(1 / |G - I|, 1 / |F - H|) K diag(1 / den, 1)`. The Newton step runs on the
    /// squared closure `(|G - I|^2 - S1^2) / 2 = 0` (same roots on the support's branch) with this
    /// matrix: no square root or division but the one for its determinant is on its dependency
    /// chain.
    #[inline(always)]
    pub(crate) fn loop_jacobian_scaled<R: Real>(&self, s: &LoopState<R>) -> nalgebra::Matrix2<R> {
        let dg_dt6 = perp(s.u5) * R::from(self.p.canopy_eg_mm);
        let df_dt6 = dg_dt6 - perp(s.u6) * R::from(self.p.canopy_fg_mm);
        // a.de_scaled = den (a.dc) + w3_scaled (a.ce_perp): the dot products do not wait for
        // de_scaled, only the last multiply-add waits for den and w3_scaled.
        let st = &s.st;
        let k11 = st.den * dot(s.gi, st.dc) + st.w3_scaled * dot(s.gi, st.ce_perp);
        let k21 = st.den * dot(s.fh, st.dc) + st.w3_scaled * dot(s.fh, st.ce_perp);
        nalgebra::Matrix2::new(k11, dot(s.gi, dg_dt6), k21, dot(s.fh, df_dt6))
    }

    /// Solves the attitude for front and rear column lengths `front_mm` (S1) and `rear_mm` (S2),
    /// warm-starting from `warm` when it holds a previous solution and falling back to a cold
    /// start when that does not converge. On success `warm` is updated; on failure it is reset.
    ///
    /// No allocation, no I/O; bounded work (at most `max_iterations` Newton steps per attempt, a
    /// fixed-size table scan and a bounded bracketing for the cold start).
    #[inline]
    pub fn forward(&self, front_mm: f64, rear_mm: f64, warm: &mut WarmStart) -> Solution {
        if !(front_mm.is_finite() && rear_mm.is_finite()) {
            warm.reset();
            return Solution::failed(Status::InvalidInput, 0);
        }
        if let Some(q0) = warm.predict(front_mm, rear_mm) {
            let (q, s, settled) = self.newton_one_step(front_mm, rear_mm, q0);
            if settled {
                let (sol, j, out) = self.finish(q, &s, Some(&warm.out), front_mm, rear_mm, 1);
                warm.store(q, out, front_mm, rear_mm, j.as_ref());
                return sol;
            }
            return self.forward_warm_iterated(front_mm, rear_mm, q0, warm);
        }
        self.forward_from_cold(front_mm, rear_mm, warm)
    }

    /// The warm start of [`Geometry::forward`] when one Newton step from the prediction `q0` did
    /// not settle it: the general damped iteration from `q0`, then the cold start if that fails.
    /// Out of line, so that the usual path's state stays in registers.
    #[inline(never)]
    fn forward_warm_iterated(&self, front_mm: f64, rear_mm: f64, q0: [Angle; 2], warm: &mut WarmStart) -> Solution {
        match self.newton(front_mm, rear_mm, q0) {
            Some((q, s, it)) => {
                let (sol, j, out) = self.finish(q, &s, Some(&warm.out), front_mm, rear_mm, it);
                warm.store(q, out, front_mm, rear_mm, j.as_ref());
                sol
            }
            None => self.forward_from_cold(front_mm, rear_mm, warm),
        }
    }

    /// The cold start of [`Geometry::forward`], out of line so that the warm path stays small.
    #[inline(never)]
    fn forward_from_cold(&self, front_mm: f64, rear_mm: f64, warm: &mut WarmStart) -> Solution {
        match self.forward_cold_inner(front_mm, rear_mm) {
            Ok((q, s, it)) => {
                let (sol, j, out) = self.finish(q, &s, None, front_mm, rear_mm, it);
                warm.store(q, out, front_mm, rear_mm, j.as_ref());
                sol
            }
            Err((status, it)) => {
                warm.reset();
                Solution::failed(status, it)
            }
        }
    }

    /// Solves [`FORWARD_BATCH`] independent supports at once: support `k` has column lengths
    /// `front_mm[k]`, `rear_mm[k]` and warm-start state `warm[k]`; its solution is written to
    /// `out[k]`. Each result, and each state afterwards, is bit for bit what
    /// [`Geometry::forward`] gives for that support alone.
    ///
    /// Why: one warm solve is a chain of dependent divisions and square roots, so a processor runs
    /// it at a fraction of its throughput; the supports of a face are independent, and solving them
    /// side by side, one per SIMD lane, overlaps their chains. The supports on the usual warm
    /// course (one Newton step from the prediction) are solved in lanes; any other (cold, invalid
    /// input, a step that does not settle, the periodic resynchronisation) is solved afterwards by
    /// [`Geometry::forward`] itself. The lanes run the scalar solver's own code (generic over its
    /// number type) with the same operations in the same order: no fused multiply-add, so no
    /// rounding differs. With `std` on x86-64 the lanes use AVX-512 (F, VL and DQ; all eight lanes in
    /// 512-bit vectors) or AVX2 (two groups of four lanes in 256-bit vectors) where the processor
    /// has it (detected at run time); elsewhere the same code is built for the baseline instruction
    /// set, in groups of four.
    ///
    /// No allocation, no I/O; the work is bounded as for [`Geometry::forward`].
    #[inline]
    pub fn forward_batch(
        &self,
        front_mm: &[f64; FORWARD_BATCH],
        rear_mm: &[f64; FORWARD_BATCH],
        warm: &mut [WarmStart; FORWARD_BATCH],
        out: &mut [Solution; FORWARD_BATCH],
    ) {
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            if std::is_x86_feature_detected!("avx512f")
                && std::is_x86_feature_detected!("avx512vl")
                && std::is_x86_feature_detected!("avx512dq")
            {
                // SAFETY: the processor has AVX-512F, VL and DQ (checked just above).
                return unsafe { self.forward_batch_avx512(front_mm, rear_mm, warm, out) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (checked just above).
                return unsafe { self.forward_batch_avx2(front_mm, rear_mm, warm, out) };
            }
        }
        self.forward_batch_baseline(front_mm, rear_mm, warm, out)
    }

    /// The body of [`Geometry::forward_batch`] for `N` lanes, inlined into each instruction-set
    /// variant. `ISA` is [`AVX2`] or [`AVX512`] only in the variants built for them (so reached only
    /// on a processor that has them): their inputs are read and their results written out by
    /// transposes in vector registers ([`gather_transposed`] or [`gather_transposed8`],
    /// [`scatter_transposed`]).
    #[inline(always)]
    fn forward_lanes<const N: usize, const ISA: u8>(
        &self,
        front_mm: &[f64; N],
        rear_mm: &[f64; N],
        warm: &mut [WarmStart; N],
        sols: &mut [Solution; N],
    ) {
        // `&`, not `&&`: no branch per lane and test (the tests have no side effects).
        let ready: [bool; N] =
            core::array::from_fn(|k| front_mm[k].is_finite() & rear_mm[k].is_finite() & warm[k].lane_ready());
        // The lanes solved together; the others are solved alone below.
        let mut done = [false; N];
        if let Some(first) = ready.iter().position(|&r| r) {
            // A lane not ready computes the first ready one's solve (and is then solved alone), so
            // that every lane takes the usual course.
            let src = || -> [usize; N] { core::array::from_fn(|k| if ready[k] { k } else { first }) };
            // Each input is read from the gather's result where it is used (the tracked angles
            // `out` only for the pose): read up front, they stay live, and LLVM copied them from
            // this slot to spill slots.
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            let inputs = if ISA == AVX512 && N == 8 && ready.iter().all(|&r| r) {
                // SAFETY: `ISA` is `AVX512` only in `forward_batch_avx512`, reached after detecting
                // AVX-512F.
                unsafe { gather_transposed8(front_mm, rear_mm, warm) }
            } else if ISA != BASELINE && N == 4 && ready.iter().all(|&r| r) {
                // SAFETY: as for `scatter_transposed` below: `ISA` is not `BASELINE` only in
                // the variants reached after detecting AVX2 or AVX-512F.
                unsafe { gather_transposed(front_mm, rear_mm, warm) }
            } else {
                gather_inputs(front_mm, rear_mm, warm, &src())
            };
            #[cfg(not(all(feature = "std", target_arch = "x86_64")))]
            let inputs = gather_inputs(front_mm, rear_mm, warm, &src());
            let q0 = predicted(inputs.q, inputs.s, inputs.dq_ds, inputs.s1, inputs.s2);
            let (q, ls, settled) = self.newton_one_step(inputs.s1, inputs.s2, q0);
            let solved: [bool; N] = core::array::from_fn(|k| ready[k] && settled.get(k));
            if solved.iter().any(|&x| x) {
                let (pose, j_inv, regular, out) = self.pose_at(&ls, q, Some(&inputs.out));
                // What `WarmStart::store` computes, for all lanes at once.
                let zero = Lanes::from(0.0);
                let lanes = LaneOutputs {
                    pose,
                    residual_mm: residual(&ls, inputs.s1, inputs.s2),
                    q: q.map(|a| a.normalised()),
                    out,
                    dq_ds: [j_inv.m11, j_inv.m12, j_inv.m21, j_inv.m22].map(|x| Lanes::select(regular, x, zero)),
                    status: self.status_lanes(pose.pitch_rad, pose.min_transmission, inputs.s1, inputs.s2),
                };
                #[cfg(all(feature = "std", target_arch = "x86_64"))]
                if ISA != BASELINE && (N == 4 || N == 8 && ISA == AVX512) && solved.iter().all(|&x| x) {
                    // The usual case, every lane solved.
                    // SAFETY: `ISA` is not `BASELINE` only in `forward_batch_avx2` and
                    // `forward_batch_avx512`, which `forward_batch` calls only after detecting AVX2,
                    // or AVX-512F (a superset of AVX2, as its own variant's code already assumes);
                    // eight lanes only in the latter.
                    unsafe { scatter_transposed(&lanes, front_mm, rear_mm, sols, warm) };
                    return;
                }
                self.scatter_outputs(&lanes, &solved, front_mm, rear_mm, warm, sols);
                done = solved;
            }
        }
        for k in 0..N {
            if !done[k] {
                sols[k] = self.forward(front_mm[k], rear_mm[k], &mut warm[k]);
            }
        }
    }

    /// Writes lane `k` of `lanes` to support `k`'s solution and warm state where `solved[k]`:
    /// what [`Geometry::forward`] gives on its usual course, one Newton step from the prediction.
    /// Out of line on purpose: `lanes` reaches it through memory, as whole vectors, and each lane
    /// is read from there. Inlined, the lane reads are single `f64`s that LLVM's SLP vectoriser
    /// follows back into the solve, which it then vectorises only in part.
    #[inline(never)]
    fn scatter_outputs<const N: usize>(
        &self,
        lanes: &LaneOutputs<N>,
        solved: &[bool; N],
        front_mm: &[f64; N],
        rear_mm: &[f64; N],
        warm: &mut [WarmStart; N],
        sols: &mut [Solution; N],
    ) {
        for k in 0..N {
            if !solved[k] {
                continue;
            }
            // Written in place (a pose is 300 bytes): what `finish` returns for this support.
            let sol = &mut sols[k];
            let mut pose = lanes.pose.lane(k);
            // The base pins are the geometry's (`pose_at` puts them in every lane): copied whole.
            let pins = &mut pose.points;
            (pins.a, pins.b, pins.h, pins.i) = (self.a, self.b, self.h, self.i);
            sol.pose = Some(pose);
            sol.status = status_lane(&lanes.status, k);
            (sol.iterations, sol.residual_mm) = (1, lanes.residual_mm.lane(k));
            let w = &mut warm[k];
            // What `WarmStart::predict` did on this course, then the store of `forward`.
            w.since_exact += 1;
            w.set(lanes.q.lane(k), lanes.out.lane(k), front_mm[k], rear_mm[k], lanes.dq_ds.lane(k));
        }
    }

    /// Solves without any previous solution (see the module docs for how the guess is found).
    pub fn forward_cold(&self, front_mm: f64, rear_mm: f64) -> Solution {
        let mut warm = WarmStart::default();
        self.forward(front_mm, rear_mm, &mut warm)
    }

    fn forward_cold_inner(&self, s1: f64, s2: f64) -> Result<([Angle; 2], LoopState, u32), (Status, u32)> {
        let mut brackets = Brackets::default();
        // The canopy closes where |E - I| lies in this band (circle(E, L_EG) meets circle(I, S1)).
        let band = ((s1 - self.p.canopy_eg_mm).abs(), s1 + self.p.canopy_eg_mm);
        let inside = |ei: f64| ei > band.0 && ei < band.1;
        let mut prev: Option<(usize, Option<Reduced>)> = None;
        for k in 0..COLD_SAMPLES {
            let smp = self.samples[k];
            let rk = if inside(smp.ei) { self.reduced_from_e(smp.theta1, smp.e, smp.de, s1, s2) } else { None };
            if let Some((kp, rp)) = prev {
                match (rp, rk) {
                    (Some(a), Some(b)) => self.interval_brackets(a, b, s1, s2, &mut brackets),
                    (Some(a), None) => self.edge_brackets(a, kp, k, band, s1, s2, &mut brackets),
                    (None, Some(b)) => self.edge_brackets(b, k, kp, band, s1, s2, &mut brackets),
                    _ => {}
                }
            }
            prev = Some((k, rk));
        }
        if brackets.n == 0 {
            return Err((Status::CannotClose, COLD_SAMPLES as u32));
        }
        let mut last_it = 0;
        for &(a, fa, b, fb) in &brackets.items[..brackets.n] {
            let (t1, it) = self.illinois(a, fa, b, fb, s1, s2);
            last_it = it;
            let Some(t6) = self.reduced_theta6(t1, s1) else { continue };
            if let Some((q, s, itn)) = self.newton(s1, s2, [Angle::new(t1), Angle::new(t6)]) {
                return Ok((q, s, it + itn));
            }
        }
        Err((Status::NotConverged, last_it))
    }

    /// The reduced function `f(theta1) = |F - H| - S2` and its derivative, with the canopy closed
    /// on circle(E, L_EG) and circle(I, S1). With a = G - I and b = G - E, the closure constraints
    /// a.G' = 0 and b.(G' - E') = 0 give G' = (b.E') / cross(a, b) * perp(a).
    #[inline(always)]
    fn reduced_from_e(&self, theta1: f64, e: Vec2, de: Vec2, s1: f64, s2: f64) -> Option<Reduced> {
        let p = &self.p;
        let g = circle_intersection(e, p.canopy_eg_mm, self.i, s1, p.canopy_branch)?;
        let (a, b) = (g - self.i, g - e);
        let u5 = b / p.canopy_eg_mm;
        let u6 = rotate(u5, self.rot5.0, -self.rot5.1);
        let fh = g - u6 * p.canopy_fg_mm - self.h;
        let lf = norm(fh);
        let dg = perp(a) * (b.dot(&de) / cross(a, b));
        let du6 = rotate((dg - de) / p.canopy_eg_mm, self.rot5.0, -self.rot5.1);
        let df = fh.dot(&(dg - du6 * p.canopy_fg_mm)) / lf;
        Some(Reduced { t: theta1, f: lf - s2, df })
    }

    #[inline(always)]
    fn reduced(&self, theta1: f64, s1: f64, s2: f64) -> Option<Reduced> {
        let st = self.shield(theta1)?;
        self.reduced_from_e(theta1, st.e, st.de, s1, s2)
    }

    /// Brackets the roots of `f` between two closing points `a`, `b`: a sign change, or, where
    /// `f'` changes sign toward zero (an extremum of `f` between them), the extremum located by
    /// bisection on `f'` and both sides checked. Away from toggles `f` is monotonic and only the
    /// first test runs; a double root is a fold of the loop, i.e. a toggle position.
    fn interval_brackets(&self, a: Reduced, b: Reduced, s1: f64, s2: f64, out: &mut Brackets) {
        if a.f * b.f <= 0.0 {
            out.push(a.t, a.f, b.t, b.f);
            return;
        }
        // An extremum that turns f back toward zero: f' changes sign, and at `a` f moves toward 0.
        if !(a.df * b.df < 0.0 && a.df * a.f < 0.0) {
            return;
        }
        // While f' runs monotonically to zero at the extremum, f changes by less than
        // |f'(end)| * width from either end; with a factor 2 for curvature, an extremum that
        // cannot reach zero is skipped without a search.
        let width = (b.t - a.t).abs();
        if a.f.abs() > 2.0 * a.df.abs() * width || b.f.abs() > 2.0 * b.df.abs() * width {
            return;
        }
        let (mut lo, mut hi) = (a, b);
        // 30 halvings locate the extremum to 1e-10 of the table step, far below any root spacing
        // that matters at the toggle margin.
        for _ in 0..30 {
            let Some(m) = self.reduced(0.5 * (lo.t + hi.t), s1, s2) else { return };
            if m.f * a.f <= 0.0 {
                out.push(a.t, a.f, m.t, m.f);
                out.push(m.t, m.f, b.t, b.f);
                return;
            }
            if m.df * a.df > 0.0 {
                lo = m;
            } else {
                hi = m;
            }
            if (hi.t - lo.t).abs() < 1e-13 {
                return;
            }
        }
    }

    /// theta6 of the canopy closed at theta1 (see [`Geometry::reduced_from_e`]).
    fn reduced_theta6(&self, theta1: f64, s1: f64) -> Option<f64> {
        let st = self.shield(theta1)?;
        let g = circle_intersection(st.e, self.p.canopy_eg_mm, self.i, s1, self.p.canopy_branch)?;
        Some(angle_of(g - st.e) - self.p.canopy_offset_rad)
    }

    /// Between sample `k_in` (canopy closes there, `r_in`) and its neighbour `k_out` (it does
    /// not), finds the edge of closure, where circle(E, L_EG) touches circle(I, S1), and brackets
    /// the roots of `f` next to it. Near that tangency G moves like the square root of the
    /// distance to the edge, so `f` can turn within one table step; the step is subdivided on a
    /// grid that is quadratically finer toward the edge and each piece checked as in
    /// [`Geometry::interval_brackets`].
    #[allow(clippy::too_many_arguments)]
    fn edge_brackets(
        &self,
        r_in: Reduced,
        k_in: usize,
        k_out: usize,
        band: (f64, f64),
        s1: f64,
        s2: f64,
        out: &mut Brackets,
    ) {
        let ei_out = self.samples[k_out].ei;
        let bound = if ei_out >= band.1 { band.1 } else { band.0 };
        let ei_in = self.samples[k_in].ei;
        let t_in = r_in.t;
        let t_out = self.samples[k_out].theta1;
        // Regula falsi (Illinois) on |E(theta1) - I| - bound, which is smooth across the edge.
        let mut br = Illinois { a: t_in, fa: ei_in - bound, b: t_out, fb: ei_out - bound, side: false };
        for _ in 0..24 {
            let c = br.next();
            let Some(st) = self.shield(c) else { break };
            let fc = norm(st.e - self.i) - bound;
            if fc == 0.0 || (br.b - br.a).abs() < 1e-11 {
                br.a = c;
                br.fa = fc;
                break;
            }
            br.update(c, fc);
        }
        let (a, fa, b) = (br.a, br.fa, br.b);
        // `a` or `b` is the last closing point; take whichever is on the closing side.
        let t_edge = if fa * (ei_in - bound) >= 0.0 { a } else { b };
        let mut prev = r_in;
        const SUB: usize = 6;
        for j in 1..=SUB {
            let x = (SUB - j) as f64 / SUB as f64;
            let w = 1.0 - x * x;
            let Some(r) = self.reduced(t_in + (t_edge - t_in) * w, s1, s2) else { break };
            self.interval_brackets(prev, r, s1, s2, out);
            prev = r;
        }
    }

    /// Narrows a sign-change bracket of `f` with the Illinois variant of regula falsi, down to a
    /// starting point well inside Newton's basin. Returns theta1 and the evaluations used.
    fn illinois(&self, a: f64, fa: f64, b: f64, fb: f64, s1: f64, s2: f64) -> (f64, u32) {
        if fa == 0.0 {
            return (a, 0);
        }
        if fb == 0.0 {
            return (b, 0);
        }
        let mut br = Illinois { a, fa, b, fb, side: false };
        let mut it = 0u32;
        while it < 60 {
            it += 1;
            let mut c = br.next();
            if !(c > br.a.min(br.b) && c < br.a.max(br.b)) {
                c = 0.5 * (br.a + br.b);
            }
            let Some(fc) = self.reduced(c, s1, s2).map(|r| r.f) else {
                // Inside a bracket whose ends both close the canopy does not close: only possible
                // at a cusp of the closure region; fall back to bisection toward the valid end.
                br.b = c;
                continue;
            };
            // Newton converges quadratically from here (the loop is smooth and regular inside a
            // sign-change bracket away from toggles); leave the last digits to it.
            if fc.abs() < 1e-3 || (br.b - br.a).abs() < 1e-9 {
                return (c, it);
            }
            br.update(c, fc);
        }
        (br.b, it)
    }

    /// The Newton step on the squared closure at loop state `s` (see
    /// [`Geometry::loop_jacobian_scaled`]): its residual and Jacobian come straight from G - I and
    /// F - H, so the lengths' square roots, which only feed the convergence test, are off its
    /// dependency chain. `h1`, `h2` are S1^2 / 2, S2^2 / 2. Returns the steps of theta1 and theta6
    /// and the theta1 step divided by the four-bar's `den` (free here, see
    /// [`Geometry::shield_u_near`]), and whether the Jacobian is regular (where it is singular the
    /// steps are meaningless).
    #[inline(always)]
    fn newton_step<R: Real>(&self, s: &LoopState<R>, h1: R, h2: R) -> ((R, R, R), R::Mask) {
        let k = self.loop_jacobian_scaled(s);
        let det = k.m11 * k.m22 - k.m12 * k.m21;
        let regular = det.ne(0.0) & det.is_finite();
        let rs = [R::from(0.5) * norm2(s.gi) - h1, R::from(0.5) * norm2(s.fh) - h2];
        // K^-1 of the unscaled matrix is diag(den, 1) times the scaled one's.
        let inv = R::from(1.0) / det;
        let dq0_over_den = -(k.m22 * rs[0] - k.m12 * rs[1]) * inv;
        ((dq0_over_den * s.st.den, -(-k.m21 * rs[0] + k.m11 * rs[1]) * inv, dq0_over_den), regular)
    }

    /// Whether the canopy at loop state `s` is on the support's assembly branch (the Newton
    /// iteration moves it freely).
    #[inline(always)]
    fn on_canopy_branch<R: Real>(&self, s: &LoopState<R>) -> R::Mask {
        (cross(splat2::<R>(self.i) - s.st.e, s.g - s.st.e) * self.p.canopy_branch).gt(0.0)
    }

    /// The usual course of [`Geometry::newton`] on the warm path, written out straight: from the
    /// predicted `q0` one full Newton step reaches the tolerance on the support's branch. Returns
    /// the solution, its loop state and whether it is that: false for anything else (converged at
    /// `q0` already, a singular Jacobian, a step that does not close or does not reach the
    /// tolerance), where the caller runs [`Geometry::newton`] from `q0`, so every result is exactly
    /// that of the general iteration (which takes the same full step first and accepts it by the
    /// same test). Where the answer is false the rest is meaningless (NaN, say).
    #[inline(always)]
    fn newton_one_step<R: Real>(&self, s1: R, s2: R, q0: [Angle<R>; 2]) -> ([Angle<R>; 2], LoopState<R>, R::Mask) {
        let tol = self.p.solver.tolerance_mm;
        let (s, closes) = self.loop_state_u(q0[0].u, q0[1].u);
        let (h1, h2) = (R::from(0.5) * s1 * s1, R::from(0.5) * s2 * s2);
        // Converged at q0 already (the general iteration then takes no step) needs
        // |lg - s1| <= tol, so |lg^2 - s1^2| / 2 = |lg - s1| (lg + s1) / 2 <= tol (|s1| + tol / 2):
        // tested with a factor 2 of margin (the rounding of the squares is ~1e-9 mm^2, the bound
        // ~1e-7 mm^2) and without the lengths' square roots. The prediction's residual is orders
        // above the tolerance, so this rarely falls back.
        let (rs1, rs2) = (R::from(0.5) * norm2(s.gi) - h1, R::from(0.5) * norm2(s.fh) - h2);
        let at_q0 =
            rs1.abs().le(R::from(2.0 * tol) * (s1.abs() + tol)) & rs2.abs().le(R::from(2.0 * tol) * (s2.abs() + tol));
        let ((dq0, dq1, dq0_over_den), regular) = self.newton_step(&s, h1, h2);
        let q = [q0[0].add_correction(dq0), q0[1].add_correction(dq1)];
        // The usual tiny correction, away from a four-bar toggle: D by one Newton step from its
        // first-order move (no division or square root on the chain); else the closed form.
        let (st, closes_n) = R::branch(
            dq0.abs().lt(NEAR_MAX_STEP_RAD) & s.st.transmission.ge(NEAR_MIN_TRANSMISSION),
            #[inline(always)]
            || self.shield_u_near(q[0].u, &s.st, dq0_over_den, R::from(1.0) / s.st.den),
            #[inline(always)]
            || self.shield_u(q[0].u),
        );
        let sn = self.loop_state_from(st, q[1].u);
        let settled = residual(&sn, s1, s2).le(tol) & self.on_canopy_branch(&sn);
        (q, sn, closes & !at_q0 & regular & closes_n & settled)
    }

    /// Damped Newton on r(theta1, theta6) = 0 from `q0`. `Some` with the solution and iteration
    /// count only when it converged to `tolerance_mm` on the support's canopy branch.
    #[inline(never)]
    pub(crate) fn newton(&self, s1: f64, s2: f64, q0: [Angle; 2]) -> Option<([Angle; 2], LoopState, u32)> {
        let tol = self.p.solver.tolerance_mm;
        let (h1, h2) = (0.5 * s1 * s1, 0.5 * s2 * s2);
        let mut q = q0;
        let (mut s, closes) = self.loop_state_u(q[0].u, q[1].u);
        if !closes {
            return None;
        }
        let mut rn = residual(&s, s1, s2);
        let mut it = 0u32;
        loop {
            if rn <= tol {
                break;
            }
            if it >= self.p.solver.max_iterations {
                return None;
            }
            it += 1;
            let ((dq0, dq1, _), regular) = self.newton_step(&s, h1, h2);
            if !regular {
                return None;
            }
            let mut lambda = 1.0;
            let mut accepted = false;
            for _ in 0..12 {
                let qn = [q[0].add(lambda * dq0), q[1].add(lambda * dq1)];
                if let (sn, true) = self.loop_state_u(qn[0].u, qn[1].u) {
                    let rnn = residual(&sn, s1, s2);
                    if rnn < rn || rnn <= tol {
                        q = qn;
                        s = sn;
                        rn = rnn;
                        accepted = true;
                        break;
                    }
                }
                lambda *= 0.5;
            }
            if !accepted {
                // No step decreases the residual: either converged to round-off or stuck.
                if rn <= 1e3 * tol {
                    break;
                }
                return None;
            }
        }
        self.on_canopy_branch(&s).then_some((q, s, it))
    }

    /// Builds the pose at a converged (theta1, theta6) with loop state `s`, classifies it, and
    /// returns the inverse of the loop Jacobian there (`None` where it is singular).
    #[inline(always)]
    pub(crate) fn finish(
        &self,
        q: [Angle; 2],
        s: &LoopState,
        prev: Option<&[Angle; 4]>,
        s1: f64,
        s2: f64,
        iterations: u32,
    ) -> (Solution, Option<Matrix2>, [Angle; 4]) {
        let (pose, j, regular, out) = self.pose_at(s, q, prev);
        let status = self.status_of(&pose, s1, s2);
        (Solution { status, pose: Some(pose), iterations, residual_mm: residual(s, s1, s2) }, regular.then_some(j), out)
    }

    /// The status of the closed `pose` at lengths `s1`, `s2`.
    #[inline(always)]
    fn status_of(&self, pose: &Pose, s1: f64, s2: f64) -> Status {
        // The stroke is checked on the given lengths: the solved ones agree to the tolerance, and a
        // length exactly at a stroke end must not flip with the last bit of the iteration.
        if !(self.p.columns.in_stroke(s1) && self.p.columns.in_stroke(s2)) {
            Status::OutOfStroke
        } else if pose.pitch_rad.abs() > self.recip.max_pitch_rad {
            Status::PitchLimit
        } else if pose.min_transmission < self.p.solver.toggle_min_sine {
            Status::Toggle
        } else {
            Status::Converged
        }
    }

    /// [`Geometry::status_of`] for every lane at once, from the lanes' pose pitch and smallest
    /// transmission and the given lengths `s1`, `s2`: each lane's [`Status`] as its discriminant.
    /// The same comparisons in the same priority order (stroke, pitch, toggle), as vector
    /// comparisons and selects instead of a scalar classification per lane in the scatter.
    #[inline(always)]
    fn status_lanes<const N: usize>(
        &self,
        pitch: Lanes<N>,
        min_t: Lanes<N>,
        s1: Lanes<N>,
        s2: Lanes<N>,
    ) -> LaneMask<N> {
        let (min, max) = (self.p.columns.min_length_mm, self.p.columns.max_length_mm);
        let code = |s: Status| LaneMask([s as i64; N]);
        let toggle = min_t.lt(self.p.solver.toggle_min_sine);
        let pitch_limit = pitch.abs().gt(self.recip.max_pitch_rad);
        let mut status = Blend::blend(toggle, code(Status::Toggle), code(Status::Converged));
        status = Blend::blend(pitch_limit, code(Status::PitchLimit), status);
        // `ColumnSpec::in_stroke` on each length, `length >= min && length <= max` (false for NaN),
        // one select per comparison: written as ANDs of the four comparisons, LLVM packed and
        // unpacked the masks (7 more instructions per solve under callgrind, AVX2 build).
        for l in [s2, s1] {
            status = Blend::blend(l.le(max), status, code(Status::OutOfStroke));
            status = Blend::blend(l.ge(min), status, code(Status::OutOfStroke));
        }
        status
    }

    /// Every output of a pose from its loop state, for every [`Real`], and the inverse of the loop
    /// Jacobian there with whether it exists (it does not where the Jacobian is singular).
    ///
    /// With `prev` (the warm path) the link angles are continued from the previous solution's by
    /// their small offsets ([`Angle::follow`]) instead of four `atan2` calls.
    #[inline(always)]
    pub(crate) fn pose_at<R: Real>(
        &self,
        s: &LoopState<R>,
        q: [Angle<R>; 2],
        prev: Option<&[Angle<R>; 4]>,
    ) -> (Pose<R>, nalgebra::Matrix2<R>, R::Mask, [Angle<R>; 4]) {
        let p = &self.p;
        let c = R::from;
        let tip = s.g + s.u6 * c(p.tip_along_mm) - perp(s.u6) * c(p.tip_up_mm);
        let (inv_lg, inv_lf) = (c(1.0) / s.lg, c(1.0) / s.lf);
        let dirs = [
            (s.st.d - splat2(self.b)) * c(self.recip.front_link),
            (s.st.d - s.st.c) * c(self.recip.cd),
            s.fh * inv_lf,
            s.gi * inv_lg,
        ];
        let out = match prev {
            Some(pr) => [pr[0].follow(dirs[0]), pr[1].follow(dirs[1]), pr[2].follow(dirs[2]), pr[3].follow(dirs[3])],
            None => dirs.map(|d| Angle { rad: angle_of(d), u: d }),
        };
        let theta6 = wrap_tau(q[1].rad);
        let theta3 = wrap_tau(out[1].rad);
        let theta = [
            wrap_tau(q[0].rad),
            wrap_tau(out[0].rad),
            theta3,
            wrap_tau(theta3 - p.shield_offset_rad),
            wrap_tau(theta6 + p.canopy_offset_rad),
            theta6,
            wrap_tau(out[2].rad),
            wrap_tau(out[3].rad),
        ];
        // The loop Jacobian is J = diag(1 / |G - I|, 1 / |F - H|) K diag(1 / den, 1)
        // ([`Geometry::loop_jacobian_scaled`]), so J^-1 = diag(den, 1) M with
        // M = K^-1 diag(|G - I|, |F - H|): one division, for 1 / det K, and none by den.
        let k = self.loop_jacobian_scaled(s);
        let kdet = k.m11 * k.m22 - k.m12 * k.m21;
        let regular = kdet.ne(0.0) & kdet.is_finite();
        let inv = c(1.0) / kdet;
        let (a, b) = (s.lg * inv, s.lf * inv);
        let m = nalgebra::Matrix2::new(k.m22 * a, -k.m12 * b, -k.m21 * a, k.m11 * b);
        let j_inv = nalgebra::Matrix2::new(m.m11 * s.st.den, m.m12 * s.st.den, m.m21, m.m22);
        // Normalised determinant det J / (|J e1| |J e2|): the column scale 1 / den cancels, and with
        // the squared lengths lg2, lf2 it is det K lg lf / sqrt((lf2 K11^2 + lg2 K21^2)
        // (lf2 K12^2 + lg2 K22^2)), so it waits for no 1 / lg.
        let (lg2, lf2) = (norm2(s.gi), norm2(s.fh));
        let c1 = lf2 * (k.m11 * k.m11) + lg2 * (k.m21 * k.m21);
        let c2 = lf2 * (k.m12 * k.m12) + lg2 * (k.m22 * k.m22);
        let jdet = (kdet * (s.lg * s.lf) / (c1 * c2).sqrt()).abs();
        let canopy_t = (cross(s.g - s.st.e, s.gi) * (inv_lg * self.recip.canopy_eg)).abs();
        // E's direction of motion: the attitude map (S1, S2) -> (h, pitch) is singular where E
        // moves horizontally (the top of the coupler curve) and folds over beyond it. dE/dtheta1
        // is den * dE/dtheta1 / den; the direction needs only den's sign.
        let de = s.st.de_scaled;
        let rise_t = de.y / norm(de) * s.st.den.signum();
        let jacobian = self.attitude_jacobian_at(s, &m, regular);
        let min_t = s.st.transmission.min(canopy_t).min(jdet).min(rise_t);
        let min_t = R::select(min_t.is_finite(), min_t, c(0.0));
        let pose = Pose {
            front_mm: s.lg,
            rear_mm: s.lf,
            height_mm: tip.y,
            pitch_rad: c(PI) - theta6,
            theta_rad: theta,
            points: PinPoints {
                a: splat2(self.a),
                b: splat2(self.b),
                c: s.st.c,
                d: s.st.d,
                e: s.st.e,
                f: s.f,
                g: s.g,
                h: splat2(self.h),
                i: splat2(self.i),
                tip,
            },
            min_transmission: min_t,
            jacobian,
        };
        (pose, j_inv, regular, out)
    }
}

impl<const N: usize> Lane for Angle<Lanes<N>> {
    type One = Angle;
    #[inline(always)]
    fn lane(&self, i: usize) -> Angle {
        Angle { rad: self.rad.lane(i), u: self.u.lane(i) }
    }
}

impl<const N: usize> Lane for Pose<Lanes<N>> {
    type One = Pose;
    #[inline(always)]
    fn lane(&self, i: usize) -> Pose {
        let p = &self.points;
        Pose {
            front_mm: self.front_mm.lane(i),
            rear_mm: self.rear_mm.lane(i),
            height_mm: self.height_mm.lane(i),
            pitch_rad: self.pitch_rad.lane(i),
            theta_rad: self.theta_rad.lane(i),
            points: PinPoints {
                a: p.a.lane(i),
                b: p.b.lane(i),
                c: p.c.lane(i),
                d: p.d.lane(i),
                e: p.e.lane(i),
                f: p.f.lane(i),
                g: p.g.lane(i),
                h: p.h.lane(i),
                i: p.i.lane(i),
                tip: p.tip.lane(i),
            },
            min_transmission: self.min_transmission.lane(i),
            jacobian: self.jacobian.lane(i),
        }
    }
}

#[cfg(test)]
mod batch_tests {
    use super::*;
    use proptest::prelude::*;

    const B: usize = FORWARD_BATCH;
    const _: () = assert!(B == 8, "the strategies below make eight supports");

    /// Every bit of a solution, pose included (angles, pins, Jacobian).
    fn bits(s: &Solution) -> Vec<u64> {
        let mut v = vec![s.status as u64, u64::from(s.iterations), s.residual_mm.to_bits()];
        if let Some(p) = &s.pose {
            let pts = &p.points;
            let pins = [pts.a, pts.b, pts.c, pts.d, pts.e, pts.f, pts.g, pts.h, pts.i, pts.tip];
            v.extend([p.front_mm, p.rear_mm, p.height_mm, p.pitch_rad, p.min_transmission].map(f64::to_bits));
            v.extend(p.theta_rad.map(f64::to_bits));
            v.extend(pins.iter().flat_map(|q| [q.x.to_bits(), q.y.to_bits()]));
            v.extend(p.jacobian.iter().map(|x| x.to_bits()));
        }
        v
    }

    /// The warm state, bit for bit (its fields are all `f64`, `u32` and `Option`).
    fn state_bits(w: &WarmStart) -> Vec<u64> {
        let angle = |a: &Angle| [a.rad.to_bits(), a.u.x.to_bits(), a.u.y.to_bits()];
        let mut v = vec![u64::from(w.q.is_some()), u64::from(w.since_exact)];
        if let Some(q) = &w.q {
            v.extend(q.iter().flat_map(angle));
        }
        v.extend(w.s.map(f64::to_bits));
        v.extend(w.dq_ds.map(f64::to_bits));
        v.extend(w.out.iter().flat_map(angle));
        v
    }

    /// One cycle's input of one support.
    #[derive(Debug, Clone, Copy)]
    enum Step {
        /// Both columns move by these (mm): the usual warm course for small moves.
        Move(f64, f64),
        /// A jump to these lengths (mm): one step does not settle it.
        Jump(f64, f64),
        /// A NaN or infinite reading.
        Invalid(f64),
        /// The support's state is forgotten (the next solve is cold).
        Reset,
    }

    fn step() -> impl Strategy<Value = Step> {
        prop_oneof![
            40 => (-2.0f64..2.0, -2.0f64..2.0).prop_map(|(a, b)| Step::Move(a, b)),
            2 => (1100.0f64..2400.0, 1100.0f64..2400.0).prop_map(|(a, b)| Step::Jump(a, b)),
            1 => prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)].prop_map(Step::Invalid),
            1 => Just(Step::Reset),
        ]
    }

    /// The batch variants checked: as dispatched (AVX-512 or AVX2 where the machine has it), the
    /// AVX2 build where the machine has AVX2, and the build for the baseline instruction set.
    const VARIANTS: [&str; 3] = ["dispatched", "avx2", "baseline"];

    fn run_variant(
        g: &Geometry,
        v: usize,
        front: &[f64; B],
        rear: &[f64; B],
        w: &mut [WarmStart; B],
        o: &mut [Solution; B],
    ) {
        match v {
            0 => g.forward_batch(front, rear, w, o),
            #[cfg(all(feature = "std", target_arch = "x86_64"))]
            // SAFETY: the processor has AVX2 (checked in the guard).
            1 if std::is_x86_feature_detected!("avx2") => unsafe { g.forward_batch_avx2(front, rear, w, o) },
            _ => g.forward_batch_baseline(front, rear, w, o),
        }
    }

    /// Runs `B` supports from `starts` through `steps` with the scalar solver and with each of
    /// [`VARIANTS`] of the batch, and requires them all to agree bit for bit, solutions and warm
    /// states. Returns how many lanes were on the warm one-step course before the solve and how
    /// many were not.
    fn agree(g: &Geometry, starts: [(f64, f64); B], steps: &[[Step; B]]) -> Result<(usize, usize), TestCaseError> {
        let mut at = starts;
        let mut ws = [WarmStart::default(); B];
        let mut wv = [[WarmStart::default(); B]; VARIANTS.len()];
        let mut ov = [[Solution::default(); B]; VARIANTS.len()];
        let (mut laned, mut alone) = (0, 0);
        for (n, row) in steps.iter().enumerate() {
            let mut input = at;
            for k in 0..B {
                match row[k] {
                    Step::Move(a, b) => {
                        at[k] = ((at[k].0 + a).clamp(1100.0, 2400.0), (at[k].1 + b).clamp(1100.0, 2400.0));
                        input[k] = at[k];
                    }
                    Step::Jump(a, b) => {
                        at[k] = (a, b);
                        input[k] = at[k];
                    }
                    Step::Invalid(x) => input[k] = if k % 2 == 0 { (x, at[k].1) } else { (at[k].0, x) },
                    Step::Reset => {
                        ws[k].reset();
                        wv.iter_mut().for_each(|w| w[k].reset());
                    }
                }
                if ws[k].lane_ready() && input[k].0.is_finite() && input[k].1.is_finite() {
                    laned += 1;
                } else {
                    alone += 1;
                }
            }
            let front = input.map(|x| x.0);
            let rear = input.map(|x| x.1);
            for v in 0..VARIANTS.len() {
                run_variant(g, v, &front, &rear, &mut wv[v], &mut ov[v]);
            }
            for k in 0..B {
                let s = g.forward(front[k], rear[k], &mut ws[k]);
                for (v, name) in VARIANTS.iter().enumerate() {
                    let o = &ov[v][k];
                    prop_assert_eq!(bits(o), bits(&s), "{} step {} support {}: {:?} vs {:?}", name, n, k, o, s);
                    prop_assert_eq!(
                        state_bits(&wv[v][k]),
                        state_bits(&ws[k]),
                        "{} warm state, step {} support {}",
                        name,
                        n,
                        k
                    );
                }
            }
        }
        Ok((laned, alone))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        /// Random warm trajectories across the workspace (and past it: lengths out of stroke and
        /// where the support cannot close, near toggles, jumps, invalid readings, resets): every
        /// batched solution and warm state is the scalar solver's, bit for bit.
        #[test]
        fn batch_is_bit_identical_to_scalar(
            starts in proptest::array::uniform8((1150.0f64..2350.0, 1150.0f64..2350.0)),
            steps in proptest::collection::vec(proptest::array::uniform8(step()), 1..60),
        ) {
            agree(&Geometry::paper(), starts, &steps)?;
        }
    }

    /// 3000 cycles of eight supports on smooth trajectories at different speeds (through the
    /// resynchronisation every 1024 warm solves, and with one support's readings missing now and
    /// then): bit for bit the scalar solver, with most lanes on the one-step course.
    #[test]
    fn long_batched_run_matches_scalar() {
        let g = Geometry::paper();
        let steps: Vec<[Step; B]> = (0..3000)
            .map(|n| {
                core::array::from_fn(|k| {
                    let speed = 0.2 + 0.3 * (k % 4) as f64;
                    let t = n as f64 * 1e-3 * speed;
                    if k == 3 && n % 500 == 499 {
                        Step::Invalid(f64::NAN)
                    } else {
                        Step::Move(speed * t.cos(), speed * (1.3 * t + 0.5).sin())
                    }
                })
            })
            .collect();
        let starts = [
            (1750.0, 1750.0),
            (1600.0, 1900.0),
            (2000.0, 1700.0),
            (1400.0, 1450.0),
            (1850.0, 1650.0),
            (1500.0, 1550.0),
            (2100.0, 2050.0),
            (1300.0, 1350.0),
        ];
        let (laned, alone) = agree(&g, starts, &steps).unwrap();
        assert!(laned > 23_800 && alone >= 8, "{laned} solves in lanes, {alone} alone");
    }
}
