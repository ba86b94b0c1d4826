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
use crate::forward::Pose;
use crate::geometry::Geometry;
use crate::{Matrix6, Vec2, Vector6};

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

struct Frame {
    e1: Vec2,
    e2: Vec2,
    uac: Vec2,
    ubd: Vec2,
    /// u(theta6), the canopy's direction F->G.
    u6: Vec2,
    wc: f64,
    ws: f64,
    gc: Vec2,
    gs: Vec2,
}

impl Geometry {
    fn frame(&self, pose: &Pose) -> Frame {
        let pt = &pose.points;
        let m = &self.p.masses;
        // u(theta6) and u(theta4) from the pins (F = G - L_FG u6, E = C + L_CE u4): no trigonometry.
        let u6 = (pt.g - pt.f) / self.p.canopy_fg_mm;
        let u4 = (pt.e - pt.c) / self.p.shield_ce_mm;
        Frame {
            e1: (pt.g - pt.i) / pose.front_mm,
            e2: (pt.f - pt.h) / pose.rear_mm,
            uac: (pt.c - pt.a) / self.p.rear_link_mm,
            ubd: (pt.d - pt.b) / self.p.front_link_mm,
            u6,
            wc: m.canopy_kg * m.gravity_mps2,
            ws: m.shield_kg * m.gravity_mps2,
            gc: pt.g + u6 * m.canopy_cg_mm[0] - perp(u6) * m.canopy_cg_mm[1],
            gs: pt.c + u4 * m.shield_cg_mm[0] + perp(u4) * m.shield_cg_mm[1],
        }
    }

    /// Column group force from its rodless-chamber pressure, F = n p A1 (N).
    pub fn group_force_n(&self, pressure_mpa: f64) -> f64 {
        self.p.columns.group_force_n(pressure_mpa)
    }

    /// Roof-load resultant, link forces and pin forces from the column group forces (N) at a
    /// rigid `pose`. `None` if the equilibrium equations are singular at this pose.
    pub fn statics(&self, pose: &Pose, front_column_n: f64, rear_column_n: f64) -> Option<Statics> {
        let fr = self.frame(pose);
        let pt = &pose.points;
        let (e, c) = (pt.e, pt.c);
        // Unknowns (Ex, Ey, N_AC, N_BD, R, M) with M = R (x_R - E_x); the six equations are
        // Canopy: F1 e1 + F2 e2 + (Ex,Ey) + (0,-Wc) + (0,-R) = 0;
        //         (G-E)x F1 e1 + (F-E)x F2 e2 + (Gc-E)x(0,-Wc) - M = 0.
        // Shield: -(Ex,Ey) + N_AC uac + N_BD ubd + (0,-Ws) = 0;
        //         (E-C)x(-(Ex,Ey)) + (D-C)x N_BD ubd + (Gs-C)x(0,-Ws) = 0 (C-moment; N_AC through C).
        // They are block-triangular: the canopy's x-force and moment give Ex and M at once, the
        // shield's three equations then give (Ey, N_AC, N_BD), and the canopy's y-force gives R.
        let col = fr.e1 * front_column_n + fr.e2 * rear_column_n;
        let m_col = cross(pt.g - e, fr.e1 * front_column_n) + cross(pt.f - e, fr.e2 * rear_column_n);
        let m_wc = -(fr.gc.x - e.x) * fr.wc;
        let m_ws = -(fr.gs.x - c.x) * fr.ws;
        let ex = -col.x;
        let m = m_col + m_wc;
        // Shield moment about C gives N_BD in terms of Ey: ec.y Ex - ec.x Ey + k_bd N_BD = -m_ws.
        let ec = e - c;
        let k_bd = cross(pt.d - c, fr.ubd);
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
        if det == 0.0 {
            return None;
        }
        let inv = 1.0 / det;
        let n_ac = (ex * a22 - b.x * r2) * inv;
        let n_bd = (u.x * r2 + (ec.x * u.y) * ex) * inv;
        let ey = u.y * n_ac + b.y * n_bd - fr.ws;
        // Canopy y-force: col.y + Ey - Wc - R = 0.
        let roof = col.y + ey - fr.wc;
        if !(roof.is_finite() && n_ac.is_finite() && n_bd.is_finite()) {
            return None;
        }
        let load_x = (roof >= MIN_ROOF_LOAD_N).then(|| e.x + m / roof);
        Some(Self::assemble(pose, &fr, [front_column_n, rear_column_n], roof, -m, load_x, [ex, ey, n_ac, n_bd]))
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
