//! Planar statics of the rigid pose: canopy and shield in equilibrium under the column group
//! forces, their self-weights, the link forces and the roof load.
//!
//! Free bodies (forces in N, moments in N mm about the frame's +z):
//! - **canopy**: front column group force `F1` along I->G at G, rear group `F2` along H->F at F,
//!   the pin force of the shield at E `(Ex, Ey)`, its weight at its centre of gravity, and the
//!   roof-load resultant `R` pointing down (the roof presses on the canopy; horizontal roof
//!   friction is neglected) acting at x = `x_R`.
//! - **shield**: minus the pin force at E, the rear link's axial force `N_AC` at C along A->C
//!   (positive = compression, the link pushes the shield away from A), the front link's `N_BD`
//!   at D along B->D, and its weight. The links are two-force members (their own weight is
//!   neglected), so the pin forces at A and C, and at B and D, are equal and opposite.
//!
//! Six equations (force x, force y, moment for each body), linear in
//! `(Ex, Ey, N_AC, N_BD, R, R * x_R)` for the forward direction (columns known) and in
//! `(Ex, Ey, N_AC, N_BD, F1, F2)` for the reverse (roof load and position known).

use crate::fmath::{cross, perp};
use crate::forward::{FORWARD_BATCH, Pose};
use crate::geometry::Geometry;
use crate::lanes::{LaneMask, Lanes, Real};
use crate::{Matrix6, Vec2, Vector6};
use nalgebra::Vector2;

/// Below this roof load (N) the resultant's position is not defined (the canopy is not loaded).
pub const MIN_ROOF_LOAD_N: f64 = 1000.0;

/// Forces of a statics solution. Pin force vectors are the forces the named body receives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Statics {
    /// Front column group axial force F1 (N, compression positive).
    pub front_column_n: f64,
    /// Rear column group axial force F2 (N, compression positive).
    pub rear_column_n: f64,
    /// Roof-load resultant R (N, positive pressing down on the canopy).
    pub roof_load_n: f64,
    /// x of the resultant's line of action (mm, frame of [`crate::geometry`]); `None` when
    /// `roof_load_n` < [`MIN_ROOF_LOAD_N`].
    pub load_x_mm: Option<f64>,
    /// Distance from the canopy tip to where the resultant meets the canopy line, measured along
    /// the canopy toward its heel (mm); `None` as for `load_x_mm`.
    pub load_from_tip_mm: Option<f64>,
    /// Moment of the roof load about the shield-canopy pin E (N mm, +z): `-R (x_R - E_x)`;
    /// defined even when the load is too small to place.
    pub roof_moment_about_e_nmm: f64,
    /// Rear link A-C axial force (N, compression positive).
    pub rear_link_n: f64,
    /// Front link B-D axial force (N, compression positive).
    pub front_link_n: f64,
    /// Force on the base at A (from the rear link).
    pub pin_a: Vec2,
    /// Force on the base at B (from the front link).
    pub pin_b: Vec2,
    /// Force on the shield at C (from the rear link).
    pub pin_c: Vec2,
    /// Force on the shield at D (from the front link).
    pub pin_d: Vec2,
    /// Force on the canopy at E (from the shield).
    pub pin_e: Vec2,
}

/// Net force and moment left on each body by a [`Statics`] solution; all zero to round-off.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Imbalance {
    /// Net force on the canopy (N).
    pub canopy_force_n: Vec2,
    /// Net moment on the canopy about E (N mm).
    pub canopy_moment_nmm: f64,
    /// Net force on the shield (N).
    pub shield_force_n: Vec2,
    /// Net moment on the shield about C (N mm).
    pub shield_moment_nmm: f64,
}

/// The directions and weights of the statics' equations at a pose, for one support (`f64`) or for
/// several at once (one per lane).
struct Frame<R = f64> {
    e1: Vector2<R>,
    e2: Vector2<R>,
    uac: Vector2<R>,
    ubd: Vector2<R>,
    /// u(theta6), the canopy's direction F->G.
    u6: Vector2<R>,
    wc: R,
    ws: R,
    gc: Vector2<R>,
    gs: Vector2<R>,
}

/// The unknowns of the forward statics ([`Geometry::statics`]) as its block-triangular solve
/// gives them, with the determinant of its 2x2 step (zero: no statics at this pose; the other
/// values are then meaningless).
struct ForwardSolve<R> {
    ex: R,
    ey: R,
    n_ac: R,
    n_bd: R,
    roof: R,
    /// `M = R (x_R - E_x)`, the roof load's moment about E with its sign in the equations.
    m: R,
    det: R,
}

/// The part of a [`Statics`] solution a live attitude carries: the roof load and where it acts.
///
/// Why: the daemon publishes only these two values every cycle for every support, and
/// [`Geometry::roof_load`] gets them without the link and pin forces [`Geometry::statics`] also
/// packs; both are bit for bit those of [`Geometry::statics`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoofLoad {
    /// As [`Statics::roof_load_n`].
    pub roof_load_n: f64,
    /// As [`Statics::load_from_tip_mm`].
    pub load_from_tip_mm: Option<f64>,
}

/// The inputs of the roof-load equations for one support or for several at once (one per lane):
/// the pins, column lengths and column group forces of [`Geometry::statics`].
struct RoofInputs<R> {
    a: Vector2<R>,
    b: Vector2<R>,
    c: Vector2<R>,
    d: Vector2<R>,
    e: Vector2<R>,
    f: Vector2<R>,
    g: Vector2<R>,
    h: Vector2<R>,
    i: Vector2<R>,
    tip_x: R,
    front_mm: R,
    rear_mm: R,
    front_column_n: R,
    rear_column_n: R,
}

/// [`RoofInputs`] of one support.
#[inline(always)]
fn roof_inputs(pose: &Pose, front_column_n: f64, rear_column_n: f64) -> RoofInputs<f64> {
    let pt = &pose.points;
    RoofInputs {
        a: pt.a,
        b: pt.b,
        c: pt.c,
        d: pt.d,
        e: pt.e,
        f: pt.f,
        g: pt.g,
        h: pt.h,
        i: pt.i,
        tip_x: pt.tip.x,
        front_mm: pose.front_mm,
        rear_mm: pose.rear_mm,
        front_column_n,
        rear_column_n,
    }
}

/// `v / s` (as nalgebra divides a vector by a scalar: each component).
#[inline(always)]
fn div<R: Real>(v: Vector2<R>, s: R) -> Vector2<R> {
    Vector2::new(v.x / s, v.y / s)
}

/// `v * s`, each component.
#[inline(always)]
fn scale<R: Real>(v: Vector2<R>, s: R) -> Vector2<R> {
    Vector2::new(v.x * s, v.y * s)
}

/// `a + b`, each component.
#[inline(always)]
fn add<R: Real>(a: Vector2<R>, b: Vector2<R>) -> Vector2<R> {
    Vector2::new(a.x + b.x, a.y + b.y)
}

/// `a - b`, each component.
#[inline(always)]
fn sub<R: Real>(a: Vector2<R>, b: Vector2<R>) -> Vector2<R> {
    Vector2::new(a.x - b.x, a.y - b.y)
}

impl Geometry {
    fn frame(&self, pose: &Pose) -> Frame {
        self.frame_of(&roof_inputs(pose, 0.0, 0.0))
    }

    /// [`Frame`] of the pins in `q`, for every [`Real`].
    #[inline(always)]
    fn frame_of<R: Real>(&self, q: &RoofInputs<R>) -> Frame<R> {
        let c = R::from;
        let m = &self.p.masses;
        // u(theta6) and u(theta4) from the pins (F = G - L_FG u6, E = C + L_CE u4): no trigonometry.
        let u6 = div(sub(q.g, q.f), c(self.p.canopy_fg_mm));
        let u4 = div(sub(q.e, q.c), c(self.p.shield_ce_mm));
        Frame {
            e1: div(sub(q.g, q.i), q.front_mm),
            e2: div(sub(q.f, q.h), q.rear_mm),
            uac: div(sub(q.c, q.a), c(self.p.rear_link_mm)),
            ubd: div(sub(q.d, q.b), c(self.p.front_link_mm)),
            u6,
            wc: c(m.canopy_kg * m.gravity_mps2),
            ws: c(m.shield_kg * m.gravity_mps2),
            gc: sub(add(q.g, scale(u6, c(m.canopy_cg_mm[0]))), scale(perp(u6), c(m.canopy_cg_mm[1]))),
            gs: add(add(q.c, scale(u4, c(m.shield_cg_mm[0]))), scale(perp(u4), c(m.shield_cg_mm[1]))),
        }
    }

    /// The forward statics' block-triangular solve ([`Geometry::statics`] gives the equations)
    /// with the column group forces of `q` in the frame `fr`, for every [`Real`].
    #[inline(always)]
    fn forward_solve<R: Real>(q: &RoofInputs<R>, fr: &Frame<R>) -> ForwardSolve<R> {
        let (e, cc) = (q.e, q.c);
        let col = add(scale(fr.e1, q.front_column_n), scale(fr.e2, q.rear_column_n));
        let m_col =
            cross(sub(q.g, e), scale(fr.e1, q.front_column_n)) + cross(sub(q.f, e), scale(fr.e2, q.rear_column_n));
        let m_wc = -(fr.gc.x - e.x) * fr.wc;
        let m_ws = -(fr.gs.x - cc.x) * fr.ws;
        let ex = -col.x;
        let m = m_col + m_wc;
        // Shield moment about C gives N_BD in terms of Ey: ec.y Ex - ec.x Ey + k_bd N_BD = -m_ws.
        let ec = sub(e, cc);
        let k_bd = cross(sub(q.d, cc), fr.ubd);
        // Shield forces: N_AC uac + N_BD ubd = (Ex, Ey + Ws). Three equations in (Ey, N_AC, N_BD):
        //   [ 0      uac.x  ubd.x ] [Ey  ]   [ Ex       ]
        //   [ -1     uac.y  ubd.y ] [N_AC] = [ Ws       ]
        //   [ -ec.x  0      k_bd  ] [N_BD]   [ -m_ws - ec.y Ex ]
        // The second row gives Ey = uac.y N_AC + ubd.y N_BD - Ws; put into the third, two equations
        // in (N_AC, N_BD) are left, solved by Cramer's rule (one division; the system is singular,
        // and the pose has no statics, where their determinant is zero):
        //   [ uac.x          ubd.x               ] [N_AC]   [ Ex                     ]
        //   [ -ec.x uac.y    k_bd - ec.x ubd.y   ] [N_BD] = [ -m_ws - ec.y Ex - ec.x Ws ]
        let (u, b) = (fr.uac, fr.ubd);
        let a22 = k_bd - ec.x * b.y;
        let r2 = -m_ws - ec.y * ex - ec.x * fr.ws;
        let det = u.x * a22 + b.x * (ec.x * u.y);
        let inv = R::from(1.0) / det;
        let n_ac = (ex * a22 - b.x * r2) * inv;
        let n_bd = (u.x * r2 + (ec.x * u.y) * ex) * inv;
        let ey = u.y * n_ac + b.y * n_bd - fr.ws;
        // Canopy y-force: col.y + Ey - Wc - R = 0.
        let roof = col.y + ey - fr.wc;
        ForwardSolve { ex, ey, n_ac, n_bd, roof, m, det }
    }

    /// Column group force from its rodless-chamber pressure, F = n p A1 (N).
    pub fn group_force_n(&self, pressure_mpa: f64) -> f64 {
        self.p.columns.group_force_n(pressure_mpa)
    }

    /// Roof-load resultant, link forces and pin forces from the column group forces (N) at a
    /// rigid `pose`. `None` if the equilibrium equations are singular at this pose.
    pub fn statics(&self, pose: &Pose, front_column_n: f64, rear_column_n: f64) -> Option<Statics> {
        // Unknowns (Ex, Ey, N_AC, N_BD, R, M) with M = R (x_R - E_x); the six equations are
        // Canopy: F1 e1 + F2 e2 + (Ex,Ey) + (0,-Wc) + (0,-R) = 0;
        //         (G-E)x F1 e1 + (F-E)x F2 e2 + (Gc-E)x(0,-Wc) - M = 0.
        // Shield: -(Ex,Ey) + N_AC uac + N_BD ubd + (0,-Ws) = 0;
        //         (E-C)x(-(Ex,Ey)) + (D-C)x N_BD ubd + (Gs-C)x(0,-Ws) = 0 (C-moment; N_AC through C).
        // They are block-triangular: the canopy's x-force and moment give Ex and M at once, the
        // shield's three equations then give (Ey, N_AC, N_BD), and the canopy's y-force gives R
        // ([`Geometry::forward_solve`]).
        let q = roof_inputs(pose, front_column_n, rear_column_n);
        let fr = self.frame_of(&q);
        let ForwardSolve { ex, ey, n_ac, n_bd, roof, m, det } = Self::forward_solve(&q, &fr);
        if det == 0.0 || !(roof.is_finite() && n_ac.is_finite() && n_bd.is_finite()) {
            return None;
        }
        let load_x = (roof >= MIN_ROOF_LOAD_N).then(|| pose.points.e.x + m / roof);
        Some(Self::assemble(pose, &fr, [front_column_n, rear_column_n], roof, -m, load_x, [ex, ey, n_ac, n_bd]))
    }

    /// The roof load and its position from the tip, as [`Geometry::statics`] gives them
    /// (`roof_load_n` and `load_from_tip_mm`, bit for bit, and `None` exactly where it is `None`),
    /// without the link and pin forces. The daemon's per-cycle statics: it publishes no more.
    pub fn roof_load(&self, pose: &Pose, front_column_n: f64, rear_column_n: f64) -> Option<RoofLoad> {
        let (roof, load_from_tip, ok, placed) = self.roof_load_lanes(&roof_inputs(pose, front_column_n, rear_column_n));
        ok.then_some(RoofLoad { roof_load_n: roof, load_from_tip_mm: placed.then_some(load_from_tip) })
    }

    /// [`Geometry::roof_load`] for [`FORWARD_BATCH`] supports at once, one per SIMD lane (as
    /// [`Geometry::forward_batch`] solves them): support `k` at `poses[k]` with column group forces
    /// `front_column_n[k]`, `rear_column_n[k]`; `None` where `poses[k]` is `None` or
    /// [`Geometry::roof_load`] gives `None`. Each result is bit for bit that of
    /// [`Geometry::roof_load`]: every lane runs the same IEEE operations in the same order.
    ///
    /// Why: the equilibrium is a short chain of dependent products and two divisions per support;
    /// side by side in lanes the supports' chains overlap and share their instructions.
    #[inline]
    pub fn roof_load_batch(
        &self,
        poses: [Option<&Pose>; FORWARD_BATCH],
        front_column_n: &[f64; FORWARD_BATCH],
        rear_column_n: &[f64; FORWARD_BATCH],
    ) -> [Option<RoofLoad>; FORWARD_BATCH] {
        // A lane without a pose computes on another lane's pose, and its result is dropped.
        let Some(&any) = poses.iter().flatten().next() else { return [None; FORWARD_BATCH] };
        let p = poses.map(|p| p.unwrap_or(any));
        #[cfg(all(feature = "std", target_arch = "x86_64"))]
        {
            if std::is_x86_feature_detected!("avx512f") {
                // SAFETY: the processor has AVX-512F (checked just above).
                return unsafe { self.roof_load_batch_avx512(&p, &poses, front_column_n, rear_column_n) };
            }
            if std::is_x86_feature_detected!("avx2") {
                // SAFETY: the processor has AVX2 (checked just above).
                return unsafe { self.roof_load_batch_avx2(&p, &poses, front_column_n, rear_column_n) };
            }
        }
        self.roof_load_batch_body(&p, &poses, front_column_n, rear_column_n)
    }

    /// [`Geometry::roof_load_batch`] built for AVX-512F (the eight lanes in one 512-bit register;
    /// no FMA, so the lanes stay bit-identical to [`Geometry::roof_load`]).
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx512f")]
    fn roof_load_batch_avx512(
        &self,
        p: &[&Pose; FORWARD_BATCH],
        poses: &[Option<&Pose>; FORWARD_BATCH],
        front_column_n: &[f64; FORWARD_BATCH],
        rear_column_n: &[f64; FORWARD_BATCH],
    ) -> [Option<RoofLoad>; FORWARD_BATCH] {
        self.roof_load_batch_body(p, poses, front_column_n, rear_column_n)
    }

    /// [`Geometry::roof_load_batch`] built for AVX2 (the eight lanes in two 256-bit registers).
    #[cfg(all(feature = "std", target_arch = "x86_64"))]
    #[target_feature(enable = "avx2")]
    fn roof_load_batch_avx2(
        &self,
        p: &[&Pose; FORWARD_BATCH],
        poses: &[Option<&Pose>; FORWARD_BATCH],
        front_column_n: &[f64; FORWARD_BATCH],
        rear_column_n: &[f64; FORWARD_BATCH],
    ) -> [Option<RoofLoad>; FORWARD_BATCH] {
        self.roof_load_batch_body(p, poses, front_column_n, rear_column_n)
    }

    /// The body of [`Geometry::roof_load_batch`], inlined into each instruction-set variant. Lane
    /// loops in every variant (`Lanes<8, false>`, see [`Lanes`]): it also runs in the AVX2 and
    /// baseline builds, and written generic over `Z` (512-bit operations in the AVX-512 build
    /// only), LLVM compiled its AVX2 build into 56 % more instructions (callgrind).
    #[inline(always)]
    fn roof_load_batch_body(
        &self,
        p: &[&Pose; FORWARD_BATCH],
        poses: &[Option<&Pose>; FORWARD_BATCH],
        front_column_n: &[f64; FORWARD_BATCH],
        rear_column_n: &[f64; FORWARD_BATCH],
    ) -> [Option<RoofLoad>; FORWARD_BATCH] {
        // Lane k of each input is support k's value.
        macro_rules! lanes {
            ($($field:tt)+) => {
                Lanes::<FORWARD_BATCH, false>(p.map(|p| p.$($field)+))
            };
        }
        macro_rules! pin {
            ($pin:ident) => {
                Vector2::new(lanes!(points.$pin.x), lanes!(points.$pin.y))
            };
        }
        let inputs = RoofInputs {
            a: pin!(a),
            b: pin!(b),
            c: pin!(c),
            d: pin!(d),
            e: pin!(e),
            f: pin!(f),
            g: pin!(g),
            h: pin!(h),
            i: pin!(i),
            tip_x: lanes!(points.tip.x),
            front_mm: lanes!(front_mm),
            rear_mm: lanes!(rear_mm),
            front_column_n: Lanes(*front_column_n),
            rear_column_n: Lanes(*rear_column_n),
        };
        let (roof, load_from_tip, ok, placed): (_, _, LaneMask<FORWARD_BATCH, false>, LaneMask<FORWARD_BATCH, false>) =
            self.roof_load_lanes(&inputs);
        core::array::from_fn(|k| {
            (poses[k].is_some() && ok.get(k)).then(|| RoofLoad {
                roof_load_n: roof.0[k],
                load_from_tip_mm: placed.get(k).then_some(load_from_tip.0[k]),
            })
        })
    }

    /// The roof load `R` and its position by [`Geometry::statics`]' own frame and solve
    /// ([`Geometry::frame_of`], [`Geometry::forward_solve`]), for every [`Real`]:
    /// `(R, distance from the tip, solved, placed)`, where `solved` is false where
    /// [`Geometry::statics`] gives `None` (the other values are then meaningless) and `placed`
    /// false where it has no position (`R` < [`MIN_ROOF_LOAD_N`]).
    #[inline(always)]
    fn roof_load_lanes<R: Real>(&self, q: &RoofInputs<R>) -> (R, R, R::Mask, R::Mask) {
        let fr = self.frame_of(q);
        let ForwardSolve { n_ac, n_bd, roof, m: mo, det, .. } = Self::forward_solve(q, &fr);
        let (e, u6) = (q.e, fr.u6);
        // All three finite exactly where `x * 0` is zero for each (it is NaN for an infinite or NaN
        // `x`), so where their sum is: one comparison instead of three class tests.
        let ok = det.ne(0.0) & !(roof * 0.0 + n_ac * 0.0 + n_bd * 0.0).ne(0.0);
        let placed = roof.ge(MIN_ROOF_LOAD_N);
        // `Geometry::assemble`: load_x = E_x + M / R, then its distance from the tip along u6.
        let load_x = e.x + mo / roof;
        (roof, (q.tip_x - load_x) / u6.x, ok, placed)
    }

    /// The other direction: column group forces (and link and pin forces) that carry a roof load
    /// `roof_load_n` (N, down) acting at `load_from_tip_mm` from the canopy tip along the canopy.
    /// `None` if the equations are singular at this pose.
    pub fn column_forces_for_load(&self, pose: &Pose, roof_load_n: f64, load_from_tip_mm: f64) -> Option<Statics> {
        let fr = self.frame(pose);
        let pt = &pose.points;
        let (e, c) = (pt.e, pt.c);
        let u6 = crate::fmath::unit(pose.theta_rad[5]);
        let load_x = pt.tip.x - u6.x * load_from_tip_mm;
        // Unknowns x = (Ex, Ey, N_AC, N_BD, F1, F2).
        let ec = e - c;
        let dc = pt.d - c;
        let ge = pt.g - e;
        let fe = pt.f - e;
        let a = Matrix6::from_row_slice(&[
            1.0,
            0.0,
            0.0,
            0.0,
            fr.e1.x,
            fr.e2.x, //
            0.0,
            1.0,
            0.0,
            0.0,
            fr.e1.y,
            fr.e2.y, //
            0.0,
            0.0,
            0.0,
            0.0,
            cross(ge, fr.e1),
            cross(fe, fr.e2), //
            -1.0,
            0.0,
            fr.uac.x,
            fr.ubd.x,
            0.0,
            0.0, //
            0.0,
            -1.0,
            fr.uac.y,
            fr.ubd.y,
            0.0,
            0.0, //
            ec.y,
            -ec.x,
            0.0,
            cross(dc, fr.ubd),
            0.0,
            0.0,
        ]);
        let m_wc = -(fr.gc.x - e.x) * fr.wc;
        let m_r = -(load_x - e.x) * roof_load_n;
        let m_ws = -(fr.gs.x - c.x) * fr.ws;
        let rhs = Vector6::new(0.0, fr.wc + roof_load_n, -(m_wc + m_r), 0.0, fr.ws, -m_ws);
        let x = a.lu().solve(&rhs)?;
        let lx = (roof_load_n >= MIN_ROOF_LOAD_N).then_some(load_x);
        Some(Self::assemble(pose, &fr, [x[4], x[5]], roof_load_n, m_r, lx, [x[0], x[1], x[2], x[3]]))
    }

    /// Packs a solution: `columns` = (F1, F2), `inner` = (Ex, Ey, N_AC, N_BD), with the frame
    /// `fr` the solve used.
    fn assemble(
        pose: &Pose,
        fr: &Frame,
        columns: [f64; 2],
        roof: f64,
        roof_moment: f64,
        load_x: Option<f64>,
        inner: [f64; 4],
    ) -> Statics {
        let [f1, f2] = columns;
        let [ex, ey, n_ac, n_bd] = inner;
        let u6 = fr.u6;
        let tip_x = pose.points.tip.x;
        Statics {
            front_column_n: f1,
            rear_column_n: f2,
            roof_load_n: roof,
            load_x_mm: load_x,
            load_from_tip_mm: load_x.map(|x| (tip_x - x) / u6.x),
            roof_moment_about_e_nmm: roof_moment,
            rear_link_n: n_ac,
            front_link_n: n_bd,
            pin_a: -fr.uac * n_ac,
            pin_b: -fr.ubd * n_bd,
            pin_c: fr.uac * n_ac,
            pin_d: fr.ubd * n_bd,
            pin_e: Vec2::new(ex, ey),
        }
    }

    /// Net force and moment on canopy and shield under `st` at `pose` (the equilibrium check).
    pub fn imbalance(&self, pose: &Pose, st: &Statics) -> Imbalance {
        let fr = self.frame(pose);
        let pt = &pose.points;
        let down = |w: f64| Vec2::new(0.0, -w);
        let f1 = fr.e1 * st.front_column_n;
        let f2 = fr.e2 * st.rear_column_n;
        let canopy_force = f1 + f2 + st.pin_e + down(fr.wc) + down(st.roof_load_n);
        let canopy_moment = cross(pt.g - pt.e, f1)
            + cross(pt.f - pt.e, f2)
            + cross(fr.gc - pt.e, down(fr.wc))
            + st.roof_moment_about_e_nmm;
        let shield_force = -st.pin_e + st.pin_c + st.pin_d + down(fr.ws);
        let shield_moment =
            cross(pt.e - pt.c, -st.pin_e) + cross(pt.d - pt.c, st.pin_d) + cross(fr.gs - pt.c, down(fr.ws));
        Imbalance {
            canopy_force_n: canopy_force,
            canopy_moment_nmm: canopy_moment,
            shield_force_n: shield_force,
            shield_moment_nmm: shield_moment,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{FORWARD_BATCH, Status};

    /// Bits of an optional roof load, for exact comparisons (NaN included).
    fn bits(r: Option<RoofLoad>) -> Option<(u64, Option<u64>)> {
        r.map(|r| (r.roof_load_n.to_bits(), r.load_from_tip_mm.map(f64::to_bits)))
    }

    /// `roof_load` and every lane of `roof_load_batch` give what `statics` gives, bit for bit, over
    /// the stroke and over forces that place the load, leave it unplaced (below
    /// [`MIN_ROOF_LOAD_N`]), are zero, negative, NaN or infinite.
    #[test]
    fn roof_load_is_that_of_statics_bit_for_bit() {
        let g = Geometry::paper();
        let c = g.params().columns;
        let forces = [0.0, 1.0, 500.0, 2e5, 3.3e6, 7.7e6, -4e5, f64::NAN, f64::INFINITY, 1e300];
        let mut poses = Vec::new();
        for a in 0..24 {
            for b in 0..24 {
                let s1 = c.min_length_mm + (c.max_length_mm - c.min_length_mm) * f64::from(a) / 23.0;
                let s2 = c.min_length_mm + (c.max_length_mm - c.min_length_mm) * f64::from(b) / 23.0;
                let sol = g.forward_cold(s1, s2);
                if let Some(p) = sol.pose {
                    poses.push((p, sol.status == Status::Converged));
                }
            }
        }
        assert!(poses.iter().filter(|p| p.1).count() > 100);
        let (mut checked, mut placed, mut none) = (0, 0, 0);
        for (n, chunk) in poses.chunks(FORWARD_BATCH).enumerate() {
            for (k1, &f1) in forces.iter().enumerate() {
                // Each lane another rear force: lanes differ in every input.
                let f1s = [f1; FORWARD_BATCH];
                let f2s: [f64; FORWARD_BATCH] = core::array::from_fn(|j| forces[(k1 + j + n) % forces.len()]);
                let mut lanes: [Option<&Pose>; FORWARD_BATCH] = [None; FORWARD_BATCH];
                for (j, (p, _)) in chunk.iter().enumerate() {
                    // Leave a gap now and then: a lane without a pose.
                    if (n + j + k1) % 7 != 3 {
                        lanes[j] = Some(p);
                    }
                }
                let batch = g.roof_load_batch(lanes, &f1s, &f2s);
                for j in 0..FORWARD_BATCH {
                    let Some(p) = lanes[j] else {
                        assert_eq!(batch[j], None);
                        continue;
                    };
                    let st = g.statics(p, f1s[j], f2s[j]);
                    let want =
                        st.map(|s| RoofLoad { roof_load_n: s.roof_load_n, load_from_tip_mm: s.load_from_tip_mm });
                    assert_eq!(bits(g.roof_load(p, f1s[j], f2s[j])), bits(want), "scalar at {:?}", (f1s[j], f2s[j]));
                    assert_eq!(bits(batch[j]), bits(want), "lane {j} at {:?}", (f1s[j], f2s[j]));
                    checked += 1;
                    placed += usize::from(want.is_some_and(|w| w.load_from_tip_mm.is_some()));
                    none += usize::from(want.is_none());
                }
            }
        }
        assert!(checked > 4000 && placed > 1000 && none > 500, "{checked} {placed} {none}");
        assert_eq!(
            g.roof_load_batch([None; FORWARD_BATCH], &[1.0; FORWARD_BATCH], &[1.0; FORWARD_BATCH]),
            [None; FORWARD_BATCH]
        );
    }
}
