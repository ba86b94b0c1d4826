//! The support's planar geometry: parameters as the paper gives them, validated and pre-processed.
//!
//! ```text
//!   tip ___________ G ______ F ______________ E      canopy (theta6; G->tip along u(theta6))
//!        213 |        \       \             /
//!                 S1   \   S2  \           /  shield C-E (theta4), C-D (theta3)
//!                       \       \     D---/
//!                        \       \   / \  C
//!                         \       \ /BD  \ AC          links B-D (theta2), A-C (theta1)
//!                          \       H   B   A
//!   floor ---- I(0,175) ----------------------------   +x away from the face
//! ```
//!
//! Frame and signs follow `REFERENCE.md`: origin on the floor below the front column's base socket
//! I, +x pointing away from the coal face (the canopy tip is toward -x), +y up, angles measured
//! counter-clockwise from +x, every angle the direction of a vector between two pins, in
//! `[0, 2*pi)`. Lengths in mm, angles in rad, masses in kg, forces in N, pressures in MPa (N/mm^2).

use crate::column::ColumnSpec;
use crate::fmath::{acos, angle_of, circle_intersection_d, cross, dot, norm, norm2, perp, sin_cos, unit};
use crate::lanes::{Blend, Real, splat2};
use crate::{GeometryError, Vec2};
use nalgebra::Vector2;

/// Number of rear-link angles at which the shield's four-bar is tabulated for the cold start.
pub(crate) const COLD_SAMPLES: usize = 32;

/// Smallest four-bar transmission sine at which [`Geometry::shield_u_near`] may replace the closed
/// form (the toggle threshold's default; nearer a toggle D moves too nonlinearly for its bound).
pub(crate) const NEAR_MIN_TRANSMISSION: f64 = 0.05;

/// Largest rear-link step (rad) that [`Geometry::shield_u_near`] takes; warm Newton corrections
/// are about 2e-7 rad at 0.5 mm column steps, larger ones use the closed form.
pub(crate) const NEAR_MAX_STEP_RAD: f64 = 1e-6;

/// Rear-link angles this close to a four-bar toggle (rad) are left out of the tabulated arc.
const ARC_MARGIN_RAD: f64 = 1e-6;

/// The support's geometry as measured or as the paper gives it (Eq. (3)-(7), Sec. 1.2 listing).
///
/// Plain data; [`Geometry::new`] validates it. Points are absolute (mm, the frame of the module
/// docs); the paper's pins I, H, A, B are on the base, C, D, E on the shield, E, F, G on the canopy.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeometryParams {
    /// I: front column base socket (paper: (0, 175)).
    pub front_column_base: [f64; 2],
    /// H: rear column base socket (paper: I + 850 * u(0), the listing's HI = 850 at angle pi).
    pub rear_column_base: [f64; 2],
    /// A: base pin of the rear (lower) link (paper: I + 1718.1385 * u(atan(360/1680))).
    pub rear_link_base: [f64; 2],
    /// B: base pin of the front (upper) link (paper: A + 546.5428 * u(pi - atan(265/478))).
    pub front_link_base: [f64; 2],
    /// L_AC: rear link, A to shield pin C (paper: 990).
    pub rear_link_mm: f64,
    /// L_BD: front link, B to shield pin D (paper: 1125).
    pub front_link_mm: f64,
    /// L_CD: on the shield, C to D (paper: 260.4611), direction theta3.
    pub shield_cd_mm: f64,
    /// L_CE: on the shield, C to the shield-canopy pin E (paper: 1175.3931), direction theta4.
    pub shield_ce_mm: f64,
    /// theta3 - theta4, fixed by the shield's shape (listing: 0.00122; the text's 0.07 is a misprint).
    pub shield_offset_rad: f64,
    /// L_EG: on the canopy, E to the front column's canopy socket G (paper: 1580), direction theta5.
    pub canopy_eg_mm: f64,
    /// L_FG: on the canopy, rear column socket F to G (paper: 1080), direction theta6.
    pub canopy_fg_mm: f64,
    /// theta5 - theta6, fixed by the canopy's shape (listing: 0.00314; the text's 0.18 is a misprint).
    pub canopy_offset_rad: f64,
    /// Canopy tip = G + tip_along * u(theta6) + tip_up * u(theta6 - pi/2): along part (paper: 2207).
    pub tip_along_mm: f64,
    /// Canopy tip offset normal to the canopy line, upward when level (paper: 213), Eq. (4).
    pub tip_up_mm: f64,
    /// Assembly branch of the rear link: sign of cross(A - B, C - A) (paper support: +1).
    pub link_side: f64,
    /// Assembly branch of the shield four-bar: sign of cross(B - C, D - C) (paper support: -1).
    pub shield_branch: f64,
    /// Assembly branch of the canopy: sign of cross(I - E, G - E) (paper support: -1).
    pub canopy_branch: f64,
    /// The column hydraulic cylinders (Sec. 6.1, Table 5).
    pub columns: ColumnSpec,
    /// Self-weight of the canopy and shield, for the statics.
    pub masses: MassParams,
    /// Solver settings.
    pub solver: SolverParams,
}

/// Masses and centres of gravity for the statics. The paper gives none; the defaults of the
/// shipped configuration are documented there as plausible values for a 5200 kN support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MassParams {
    /// Canopy mass (kg).
    pub canopy_kg: f64,
    /// Canopy centre of gravity in the canopy's frame: origin G, first axis u(theta6) (toward the
    /// tip), second axis u(theta6 - pi/2) (up when the canopy is level), mm.
    pub canopy_cg_mm: [f64; 2],
    /// Shield mass (kg), tail beam and anything else it carries included.
    pub shield_kg: f64,
    /// Shield centre of gravity in the shield's frame: origin C, first axis u(theta4) (C toward E),
    /// second axis perp(u(theta4)) (counter-clockwise), mm.
    pub shield_cg_mm: [f64; 2],
    /// Gravitational acceleration (m/s^2).
    pub gravity_mps2: f64,
}

/// Settings of the forward and inverse solvers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolverParams {
    /// Convergence: every loop-closure residual below this (mm).
    pub tolerance_mm: f64,
    /// Newton iterations before a solve is declared not converged.
    pub max_iterations: u32,
    /// A pose whose smallest transmission sine (see [`crate::Pose::min_transmission`]) is below
    /// this is reported as a toggle position: the mechanism is near a singularity there and the
    /// attitude is ill-conditioned in the column lengths.
    pub toggle_min_sine: f64,
    /// Largest canopy pitch magnitude the support reaches (deg); beyond it a pose is reported as
    /// [`crate::Status::PitchLimit`]. The paper gives none; the default, 30, is above any working
    /// attitude of a longwall support and below the 60 degrees the column stroke alone allows.
    pub max_pitch_deg: f64,
}

impl Default for SolverParams {
    fn default() -> Self {
        Self { tolerance_mm: 1e-10, max_iterations: 30, toggle_min_sine: 0.05, max_pitch_deg: 30.0 }
    }
}

/// One tabulated state of the shield four-bar, for the cold start.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ShieldSample {
    pub theta1: f64,
    pub e: Vec2,
    /// |E - I|: the canopy loop closes for front column length S1 iff this lies in
    /// [|S1 - L_EG|, S1 + L_EG].
    pub ei: f64,
    /// dE/dtheta1.
    pub de: Vec2,
}

/// The state of the base-link-shield four-bar A-B-D-C at one rear-link angle theta1, solved in
/// closed form (circle intersection), with its derivative in theta1.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ShieldState<R = f64> {
    pub c: Vector2<R>,
    pub d: Vector2<R>,
    pub e: Vector2<R>,
    /// dE/dtheta1.
    pub de: Vector2<R>,
    /// `den * dE/dtheta1`, with `den = perp(D - B).(D - C)` (nonzero away from a four-bar toggle):
    /// dE/dtheta1 without its division, for the Newton step, where the scale cancels.
    pub de_scaled: Vector2<R>,
    /// `den`, the four-bar's velocity denominator (its sign is fixed on the assembly branch).
    pub den: R,
    /// dC/dtheta1 = L_AC perp(u(theta1)).
    pub dc: Vector2<R>,
    /// `den` times the shield's angular rate dtheta3/dtheta1.
    pub w3_scaled: R,
    /// perp(E - C): `de_scaled = den dc + w3_scaled ce_perp`, kept apart so that a product with
    /// `de_scaled` can be distributed over two independent terms (a shorter dependency chain).
    pub ce_perp: Vector2<R>,
    /// Sine of the angle between B->D and C->D (0 at a four-bar toggle).
    pub transmission: R,
}

impl<R: Real> Blend<R> for ShieldState<R> {
    #[inline(always)]
    fn blend(m: R::Mask, a: Self, b: Self) -> Self {
        let v = |x, y| Blend::blend(m, x, y);
        let r = |x, y| R::select(m, x, y);
        ShieldState {
            c: v(a.c, b.c),
            d: v(a.d, b.d),
            e: v(a.e, b.e),
            de: v(a.de, b.de),
            de_scaled: v(a.de_scaled, b.de_scaled),
            den: r(a.den, b.den),
            dc: v(a.dc, b.dc),
            w3_scaled: r(a.w3_scaled, b.w3_scaled),
            ce_perp: v(a.ce_perp, b.ce_perp),
            transmission: r(a.transmission, b.transmission),
        }
    }
}

/// Pre-computed reciprocals and limits of a [`Geometry`] for the warm solve path.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Recip {
    /// 1 / L_CD (normalises C->D).
    pub cd: f64,
    /// 1 / L_BD.
    pub front_link: f64,
    /// 1 / L_EG.
    pub canopy_eg: f64,
    /// 1 / (L_BD L_CD), the four-bar's transmission-sine scale.
    pub bd_cd: f64,
    /// 1 / L_CD^2.
    pub cd2: f64,
    /// `solver.max_pitch_deg` in radians.
    pub max_pitch_rad: f64,
    /// |B - A|^2 + L_AC^2 and 2 L_AC (B - A): |B - C|^2 = `bc2_base - bc2_dir.u(theta1)`.
    pub bc2_base: f64,
    /// See `bc2_base`.
    pub bc2_dir: Vec2,
}

/// Validated geometry with everything the solvers pre-compute: the four-bar's reachable arc of
/// the rear-link angle, the shield tabulated along it for the cold start, the point of highest E
/// (the end of the monotonic branch the inverse solves on).
///
/// Construct with [`Geometry::new`]; [`Geometry::paper`] is the paper's support. `Copy` and free of
/// heap data (about 1.2 kB), so each thread or solver can hold its own.
#[derive(Debug, Clone, Copy)]
pub struct Geometry {
    pub(crate) p: GeometryParams,
    pub(crate) i: Vec2,
    pub(crate) h: Vec2,
    pub(crate) a: Vec2,
    pub(crate) b: Vec2,
    /// cos/sin of -shield_offset (theta4 = theta3 - offset), times L_CE / L_CD: turns D - C into E - C.
    pub(crate) rot4_ce: (f64, f64),
    /// cos/sin of +canopy_offset (theta5 = theta6 + offset).
    pub(crate) rot5: (f64, f64),
    /// Reciprocals of the lengths the warm path divides by (a multiply is a fraction of a
    /// division's latency on the solver's dependency chain).
    pub(crate) recip: Recip,
    /// Reachable arc of theta1 on the chosen link side.
    pub(crate) arc: (f64, f64),
    /// theta1 where E is highest; E_y increases monotonically on [arc.0, ey_peak_theta1].
    pub(crate) ey_peak_theta1: f64,
    pub(crate) samples: [ShieldSample; COLD_SAMPLES],
}

impl Geometry {
    /// Validates `p` and pre-computes the solver tables.
    ///
    /// # Errors
    /// [`GeometryError`] names the parameter and why: a non-finite or non-positive length, a
    /// branch sign other than +-1, a four-bar that cannot close anywhere, column limits outside
    /// the cylinder, or a geometry in which the mid-stroke pose does not assemble.
    pub fn new(p: GeometryParams) -> Result<Self, GeometryError> {
        validate(&p)?;
        let (s4, c4) = sin_cos(-p.shield_offset_rad);
        let (s5, c5) = sin_cos(p.canopy_offset_rad);
        let mut g = Geometry {
            p,
            i: Vec2::from(p.front_column_base),
            h: Vec2::from(p.rear_column_base),
            a: Vec2::from(p.rear_link_base),
            b: Vec2::from(p.front_link_base),
            rot4_ce: (c4 * (p.shield_ce_mm / p.shield_cd_mm), s4 * (p.shield_ce_mm / p.shield_cd_mm)),
            rot5: (c5, s5),
            recip: Recip {
                cd: 1.0 / p.shield_cd_mm,
                front_link: 1.0 / p.front_link_mm,
                canopy_eg: 1.0 / p.canopy_eg_mm,
                bd_cd: 1.0 / (p.front_link_mm * p.shield_cd_mm),
                cd2: 1.0 / (p.shield_cd_mm * p.shield_cd_mm),
                max_pitch_rad: p.solver.max_pitch_deg.to_radians(),
                bc2_base: (Vec2::from(p.front_link_base) - Vec2::from(p.rear_link_base)).norm_squared()
                    + p.rear_link_mm * p.rear_link_mm,
                bc2_dir: (Vec2::from(p.front_link_base) - Vec2::from(p.rear_link_base)) * (2.0 * p.rear_link_mm),
            },
            arc: (0.0, 0.0),
            ey_peak_theta1: 0.0,
            samples: [ShieldSample::default(); COLD_SAMPLES],
        };
        g.arc = g.four_bar_arc()?;
        let (lo, hi) = g.arc;
        for (k, sample) in g.samples.iter_mut().enumerate() {
            let t = lo + (hi - lo) * (k as f64) / ((COLD_SAMPLES - 1) as f64);
            *sample = ShieldSample { theta1: t, e: Vec2::zeros(), ei: 0.0, de: Vec2::zeros() };
        }
        for k in 0..COLD_SAMPLES {
            let t = g.samples[k].theta1;
            let st = g.shield(t).ok_or(GeometryError::Inconsistent {
                what: "the four-bar does not close inside its own computed arc",
            })?;
            g.samples[k].e = st.e;
            g.samples[k].ei = norm(st.e - g.i);
            g.samples[k].de = st.de;
        }
        g.ey_peak_theta1 = g.find_ey_peak();
        if g.ey_peak_theta1 <= lo + 0.01 * (hi - lo) {
            return Err(GeometryError::Inconsistent {
                what: "the shield-canopy pin E does not rise from the four-bar's lower toggle: check link_side",
            });
        }
        // The mid-stroke pose must assemble, or the branches / lengths describe some other machine.
        let mid = 0.5 * (p.columns.min_length_mm + p.columns.max_length_mm);
        let sol = g.forward_cold(mid, mid);
        if sol.pose.is_none() {
            return Err(GeometryError::DoesNotAssemble { front_mm: mid, rear_mm: mid });
        }
        Ok(g)
    }

    /// The support of the paper (REFERENCE.md), with the default masses and solver settings of
    /// `config/examples/paper-support.toml`.
    pub fn paper() -> Self {
        // The paper's geometry is valid by construction (a unit test builds it); failing here would
        // be a bug in `GeometryParams::paper`, not a user error.
        Self::new(GeometryParams::paper()).expect("the paper's geometry is valid")
    }

    /// The parameters this geometry was built from.
    pub fn params(&self) -> &GeometryParams {
        &self.p
    }

    /// Reachable interval of the rear-link angle theta1 (rad), bounded by the four-bar's toggles.
    pub fn rear_link_arc(&self) -> (f64, f64) {
        self.arc
    }

    /// The column hydraulic cylinders.
    pub fn columns(&self) -> &ColumnSpec {
        &self.p.columns
    }

    /// theta1 interval on the chosen link side where |C - B| lets the coupler C-D close:
    /// |BD - CD| <= |C - B| <= BD + CD, with |C - B|^2 = |A - B|^2 + AC^2 + 2 AC (A - B).u(theta1).
    fn four_bar_arc(&self) -> Result<(f64, f64), GeometryError> {
        let p = &self.p;
        let w = self.a - self.b;
        let r = norm(w);
        let alpha = angle_of(w);
        let ac = p.rear_link_mm;
        let c_of = |dist: f64| (dist * dist - r * r - ac * ac) / (2.0 * ac * r);
        let cmax = c_of(p.front_link_mm + p.shield_cd_mm);
        let cmin = c_of((p.front_link_mm - p.shield_cd_mm).abs());
        if cmin > 1.0 || cmax < -1.0 || cmin > cmax {
            return Err(GeometryError::FourBarNeverCloses);
        }
        let phi_lo = acos(cmax.clamp(-1.0, 1.0));
        let phi_hi = acos(cmin.clamp(-1.0, 1.0));
        let (lo, hi) =
            if p.link_side > 0.0 { (alpha + phi_lo, alpha + phi_hi) } else { (alpha - phi_hi, alpha - phi_lo) };
        Ok((lo + ARC_MARGIN_RAD, hi - ARC_MARGIN_RAD))
    }

    /// The four-bar in closed form at rear-link angle `theta1`: C on the rear link, D where the
    /// circles about C (radius CD) and B (radius BD) meet on the configured branch, then E on the
    /// rigid shield. Velocities from the loop's time derivative (D' = w2 perp(D - B), D' - C' =
    /// w3 perp(D - C)). `None` where the loop cannot close.
    #[inline(always)]
    pub(crate) fn shield(&self, theta1: f64) -> Option<ShieldState> {
        let (st, closes) = self.shield_u(unit(theta1));
        closes.then_some(st)
    }

    /// [`Geometry::shield`] at the rear-link direction `u1` = u(theta1), for every [`Real`]: the
    /// state and whether the four-bar closes (where it does not, the state is meaningless).
    #[inline(always)]
    pub(crate) fn shield_u<R: Real>(&self, u1: Vector2<R>) -> (ShieldState<R>, R::Mask) {
        let p = &self.p;
        let c = splat2::<R>(self.a) + u1 * R::from(p.rear_link_mm);
        // |B - C|^2 = |B - A|^2 + L_AC^2 - 2 L_AC (B - A).u1: one dot product after u1, sooner
        // than through C and B - C.
        let bc2 = R::from(self.recip.bc2_base) - dot(splat2(self.recip.bc2_dir), u1);
        let (d, meet) =
            circle_intersection_d(c, p.shield_cd_mm, splat2::<R>(self.b) - c, bc2, p.front_link_mm, p.shield_branch);
        let (st, ok) = self.shield_at(u1, c, d);
        (st, meet & ok)
    }

    /// [`Geometry::shield_u`] for a rear-link direction `u1` a tiny step `t_over_den * prev.den`
    /// (below [`NEAR_MAX_STEP_RAD`], a Newton correction) from the state `prev`, whose four-bar is
    /// away from its toggle (transmission sine at least [`NEAR_MIN_TRANSMISSION`]); `inv_den` is
    /// `1 / prev.den`. D is found by one Newton step on its two circle constraints
    /// (|D - C| = L_CD, |D - B| = L_BD) from its first-order move `D + D' step` instead of the
    /// closed-form intersection, which saves a division and a square root on the warm solve's
    /// dependency chain.
    ///
    /// Error: with the transmission above its bound the front link turns at most
    /// L_AC / (L_BD sin) ~ 18 times as fast as the rear link on the paper's support, so
    /// |D''| < 1e6 mm/rad^2 and the start is within 5e-7 mm of the intersection (at the largest
    /// step; ~1e-11 mm at the usual 2e-7 rad). The Newton step, with the determinant's reciprocal
    /// refined from `inv_den` to the start (one Newton step of 1/x: relative error below 1e-9),
    /// squares that relative to the four-bar's scale (L_CD sin ~ 13 mm), leaving round-off: the
    /// unit test over the arc finds both circles closed to 2e-13 mm (the closed form: 7e-13 mm)
    /// and D within 4e-12 mm of the closed form's (the two round-offs, along the intersection's
    /// ill-conditioned direction near the transmission bound).
    #[inline(always)]
    pub(crate) fn shield_u_near<R: Real>(
        &self,
        u1: Vector2<R>,
        prev: &ShieldState<R>,
        t_over_den: R,
        inv_den: R,
    ) -> (ShieldState<R>, R::Mask) {
        let p = &self.p;
        let b = splat2::<R>(self.b);
        let c = splat2::<R>(self.a) + u1 * R::from(p.rear_link_mm);
        // den D' = (C'.(D - C)) perp(D - B) (see `shield_at`), so D moves by that times step / den.
        let (cd0, bd0) = (prev.d - prev.c, prev.d - b);
        let dp = prev.d + perp(bd0) * (dot(prev.dc, cd0) * t_over_den);
        let (cd, bd) = (dp - c, dp - b);
        let ra = R::from(0.5) * (norm2(cd) - p.shield_cd_mm * p.shield_cd_mm);
        let rb = R::from(0.5) * (norm2(bd) - p.front_link_mm * p.front_link_mm);
        // Rows D - C, D - B; their determinant is cross(D - C, D - B) = -den at the start, whose
        // reciprocal one Newton step of 1/x takes from `inv_den` (the step changes den by ~1e-5).
        let den = cross(bd, cd);
        let inv = inv_den * (R::from(2.0) - den * inv_den);
        let d = dp + Vector2::new(bd.y * ra - cd.y * rb, cd.x * rb - bd.x * ra) * inv;
        self.shield_at(u1, c, d)
    }

    /// The rest of the four-bar's state once C and D are known, and whether it is regular there
    /// (not at a toggle, where the velocities are undefined).
    #[inline(always)]
    fn shield_at<R: Real>(&self, u1: Vector2<R>, c: Vector2<R>, d: Vector2<R>) -> (ShieldState<R>, R::Mask) {
        let p = &self.p;
        let cd = d - c;
        // E - C = L_CE u(theta3 - offset) = (D - C) turned by -offset and scaled by L_CE / L_CD.
        let ce = crate::fmath::rotate(cd, R::from(self.rot4_ce.0), R::from(self.rot4_ce.1));
        let e = c + ce;
        let dc = perp(u1) * R::from(p.rear_link_mm);
        let bd = d - splat2(self.b);
        // (D' - C') . (D - C) = 0 with D' = w2 perp(D - B)  =>  w2 = C'.(D-C) / (perp(D-B).(D-C)).
        let den = dot(perp(bd), cd);
        let transmission = (cross(bd, cd) * self.recip.bd_cd).abs();
        // With w2 = C'.(D - C) / den and w3 = (D' - C').perp(D - C) / L_CD^2, the velocities
        // scaled by den need no division: den D' = (C'.(D - C)) perp(D - B), so (with
        // perp(a).perp(b) = a.b) den w3 = ((C'.(D - C)) ((D - B).(D - C)) - den C'.perp(D - C)) / L_CD^2,
        // a few independent products, and den E' = den C' + (den w3) perp(E - C).
        let w3_scaled = (dot(dc, cd) * dot(bd, cd) - den * dot(dc, perp(cd))) * self.recip.cd2;
        let ce_perp = perp(ce);
        let de_scaled = dc * den + ce_perp * w3_scaled;
        let de = de_scaled * (R::from(1.0) / den);
        (ShieldState { c, d, e, de, de_scaled, den, dc, w3_scaled, ce_perp, transmission }, den.ne(0.0))
    }

    /// theta1 of the highest E on the arc: a coarse scan then golden-section refinement.
    fn find_ey_peak(&self) -> f64 {
        let mut best = 0;
        for k in 1..COLD_SAMPLES {
            if self.samples[k].e.y > self.samples[best].e.y {
                best = k;
            }
        }
        let lo = self.samples[best.saturating_sub(1)].theta1;
        let hi = self.samples[(best + 1).min(COLD_SAMPLES - 1)].theta1;
        let ey = |t: f64| self.shield(t).map_or(f64::NEG_INFINITY, |s| s.e.y);
        let (mut a, mut b) = (lo, hi);
        let gr = 0.618_033_988_749_894_9;
        for _ in 0..100 {
            let x1 = b - gr * (b - a);
            let x2 = a + gr * (b - a);
            if ey(x1) < ey(x2) {
                a = x1;
            } else {
                b = x2;
            }
        }
        0.5 * (a + b)
    }
}

impl GeometryParams {
    /// The paper's support exactly as the Sec. 1.2 listing gives it (REFERENCE.md), with the
    /// masses and solver settings the shipped `paper-support.toml` documents.
    pub fn paper() -> Self {
        let i = Vec2::new(0.0, 175.0);
        let h = i + Vec2::new(850.0, 0.0);
        let a = i + Vec2::new(1680.0, 360.0).normalize() * 1718.1385;
        let b = a + Vec2::new(-478.0, 265.0).normalize() * 546.5428;
        GeometryParams {
            front_column_base: [i.x, i.y],
            rear_column_base: [h.x, h.y],
            rear_link_base: [a.x, a.y],
            front_link_base: [b.x, b.y],
            rear_link_mm: 990.0,
            front_link_mm: 1125.0,
            shield_cd_mm: 260.4611,
            shield_ce_mm: 1175.3931,
            shield_offset_rad: 0.00122,
            canopy_eg_mm: 1580.0,
            canopy_fg_mm: 1080.0,
            canopy_offset_rad: 0.00314,
            tip_along_mm: 2207.0,
            tip_up_mm: 213.0,
            link_side: 1.0,
            shield_branch: -1.0,
            canopy_branch: -1.0,
            columns: ColumnSpec::paper(),
            masses: MassParams::paper_defaults(),
            solver: SolverParams::default(),
        }
    }
}

impl MassParams {
    /// Plausible self-weights for the paper's 5200 kN top-coal-caving support (the paper gives
    /// none): canopy 5000 kg with its centre of gravity 300 mm ahead of G on the canopy line,
    /// shield with tail beam 4000 kg, centre of gravity 590 mm from C along C->E (mid-shield) and
    /// 150 mm behind the C-E line (the tail beam hangs behind the shield).
    pub fn paper_defaults() -> Self {
        MassParams {
            canopy_kg: 5000.0,
            canopy_cg_mm: [300.0, 0.0],
            shield_kg: 4000.0,
            shield_cg_mm: [590.0, -150.0],
            gravity_mps2: 9.806_65,
        }
    }
}

fn validate(p: &GeometryParams) -> Result<(), GeometryError> {
    let lengths: [(&'static str, f64); 10] = [
        ("rear_link_mm", p.rear_link_mm),
        ("front_link_mm", p.front_link_mm),
        ("shield_cd_mm", p.shield_cd_mm),
        ("shield_ce_mm", p.shield_ce_mm),
        ("canopy_eg_mm", p.canopy_eg_mm),
        ("canopy_fg_mm", p.canopy_fg_mm),
        ("columns.bore_mm", p.columns.bore_mm),
        ("columns.stroke_mm", p.columns.stroke_mm),
        ("columns.bulk_modulus_mpa", p.columns.bulk_modulus_mpa),
        ("solver.tolerance_mm", p.solver.tolerance_mm),
    ];
    for (name, v) in lengths {
        if !(v.is_finite() && v > 0.0) {
            return Err(GeometryError::NotPositive { name, value: v });
        }
    }
    let finite: [(&'static str, f64); 18] = [
        ("front_column_base.x", p.front_column_base[0]),
        ("front_column_base.y", p.front_column_base[1]),
        ("rear_column_base.x", p.rear_column_base[0]),
        ("rear_column_base.y", p.rear_column_base[1]),
        ("rear_link_base.x", p.rear_link_base[0]),
        ("rear_link_base.y", p.rear_link_base[1]),
        ("front_link_base.x", p.front_link_base[0]),
        ("front_link_base.y", p.front_link_base[1]),
        ("shield_offset_rad", p.shield_offset_rad),
        ("canopy_offset_rad", p.canopy_offset_rad),
        ("tip_along_mm", p.tip_along_mm),
        ("tip_up_mm", p.tip_up_mm),
        ("masses.canopy_kg", p.masses.canopy_kg),
        ("masses.shield_kg", p.masses.shield_kg),
        ("masses.canopy_cg_mm", p.masses.canopy_cg_mm[0] + p.masses.canopy_cg_mm[1]),
        ("masses.shield_cg_mm", p.masses.shield_cg_mm[0] + p.masses.shield_cg_mm[1]),
        ("masses.gravity_mps2", p.masses.gravity_mps2),
        ("columns.rod_mm", p.columns.rod_mm),
    ];
    for (name, v) in finite {
        if !v.is_finite() {
            return Err(GeometryError::NotFinite { name, value: v });
        }
    }
    for (name, v) in [("masses.canopy_kg", p.masses.canopy_kg), ("masses.shield_kg", p.masses.shield_kg)] {
        if v < 0.0 {
            return Err(GeometryError::NotPositive { name, value: v });
        }
    }
    for (name, v) in
        [("link_side", p.link_side), ("shield_branch", p.shield_branch), ("canopy_branch", p.canopy_branch)]
    {
        if v != 1.0 && v != -1.0 {
            return Err(GeometryError::BadBranch { name, value: v });
        }
    }
    if !(p.solver.toggle_min_sine >= 0.0 && p.solver.toggle_min_sine < 1.0) {
        return Err(GeometryError::OutOfRange {
            name: "solver.toggle_min_sine",
            value: p.solver.toggle_min_sine,
            why: "must be in [0, 1)",
        });
    }
    if !(p.solver.max_pitch_deg > 0.0 && p.solver.max_pitch_deg < 90.0) {
        return Err(GeometryError::OutOfRange {
            name: "solver.max_pitch_deg",
            value: p.solver.max_pitch_deg,
            why: "must be in (0, 90)",
        });
    }
    if p.solver.max_iterations == 0 {
        return Err(GeometryError::OutOfRange { name: "solver.max_iterations", value: 0.0, why: "must be at least 1" });
    }
    p.columns.validate()?;
    if norm(Vec2::from(p.front_link_base) - Vec2::from(p.rear_link_base)) == 0.0 {
        return Err(GeometryError::Inconsistent { what: "the two link base pins A and B coincide" });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn near_shield_matches_the_closed_form() {
        let g = Geometry::paper();
        let (lo, hi) = g.rear_link_arc();
        let mut checked = 0;
        let mut worst = [0.0f64; 5];
        for k in 0..=400 {
            let t = lo + (hi - lo) * k as f64 / 400.0;
            let Some(prev) = g.shield(t) else { continue };
            if prev.transmission < NEAR_MIN_TRANSMISSION {
                continue;
            }
            for step in [1e-8, -2e-7, 9.9e-7, -9.9e-7] {
                let u1 = unit(t + step);
                let (exact, closes) = g.shield_u(u1);
                let (near, regular) = g.shield_u_near(u1, &prev, step / prev.den, 1.0 / prev.den);
                assert!(closes && regular);
                worst[0] = worst[0].max((near.d - exact.d).norm());
                let closure = |st: &ShieldState| {
                    ((st.d - st.c).norm() - g.p.shield_cd_mm).abs().max(((st.d - g.b).norm() - g.p.front_link_mm).abs())
                };
                worst[3] = worst[3].max(closure(&near));
                worst[4] = worst[4].max(closure(&exact));
                worst[1] = worst[1].max((near.e - exact.e).norm());
                worst[2] = worst[2].max((near.de - exact.de).norm() / exact.de.norm());
                checked += 1;
            }
        }
        println!(
            "worst |dD| {:e} mm, |dE| {:e} mm, dE' relative {:e}, closure near {:e} exact {:e}",
            worst[0], worst[1], worst[2], worst[3], worst[4]
        );
        assert!(checked > 1000);
        assert!(worst[0] < 1e-11 && worst[1] < 5e-11 && worst[2] < 1e-9 && worst[3] < 1e-12, "{worst:?}");
    }
}
