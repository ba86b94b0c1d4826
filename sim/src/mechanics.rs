//! The real support: the paper's rigid mechanism plus its three effects, solved as one nonlinear
//! quasi-static equilibrium.
//!
//! # What differs from the rigid model
//!
//! 1. **Column oil compression** (Sec. 6, Eq. (17)-(18)). Each column group holds a volume of
//!    emulsion; its *flow length* `L_f` is the length the column would have at zero pressure
//!    (what integrating the valve flow gives, the paper's "theoretical flow calculation"). Under
//!    the group force `F` the oil column shortens by `F / (n k(s))`, so the true length is
//!    `s = L_f - F / (n k(s))` with `k` of Eq. (17). **The column length sensor measures `s`**:
//!    it is a displacement transducer between cylinder and piston, so it sees the compression.
//!    The rigid model fed `s` is therefore exact with respect to this effect; fed `L_f` it is
//!    wrong by the compression (about 8 mm per column at the rated 5200 kN, REFERENCE.md), which is
//!    the paper's conclusion that lengths must be measured, not computed from flow.
//! 2. **Pin clearance** (Sec. 5, Table 4). Each of the five pins A, B, C, D, E has a hole larger
//!    than the pin by `c` (1 mm for 101/100 and 140/139 mm). Loaded, the pin lies against the
//!    hole: the body that receives the joint force `F` sits displaced by `-c/2 F/|F|` relative to
//!    the body that exerts it (it gives way in the direction of the force it transmits). On the
//!    two-force links this shortens a compressed link by `(c_A + c_C)/2` (lengthens a link in
//!    tension); at E it moves the canopy's hinge relative to the shield. The sign follows the
//!    load; `|F|` is regularised as `sqrt(|F|^2 + F_0^2)` (`smoothing_n`, default 2 kN, well below
//!    any working force) so that the equilibrium stays differentiable through a load reversal.
//! 3. **Elastic deformation** of links, shield and canopy (Sec. 3): links stretch axially,
//!    `dL = -N L / (E A)`; the shield is a cantilever from its link lugs at C loaded by the
//!    canopy's pin force at E and its own weight; the canopy is an Euler-Bernoulli beam along
//!    its E-F-G line carrying the column forces at G and F, the pin force at E, its weight
//!    (spread uniformly about its centre of gravity) and the roof's contact pressure. The
//!    deflections change the effective distances between the pins of each body.
//!
//! # The equilibrium
//!
//! Forces depend on the pose (statics of [`shieldpose_kinematics::statics`] at the deformed
//! pose, roof contact from the canopy's position) and the pose on the forces (through the three
//! effects). The unknowns are the two true column lengths and the effective body dimensions
//! `q` (link lengths, shield C-E length and angle, canopy E-G length and angle, tip offsets):
//!
//! ```text
//! x = (s1, s2, q)        r(x) = ( column residuals (mm),  q - Q(forces(pose(s, q))) )
//! ```
//!
//! where `pose(s, q)` is the kinematics' forward solution of the geometry with dimensions `q`
//! (Eq. (3)-(6)), `forces` the statics with the roof load, and `Q` the effects above. A column
//! residual is `s + F/(n k(s)) - L_f` for a column driven by its oil volume, `s - L` for a
//! column held at a length (the paper's ADAMS drive of Sec. 3.2 and 5.2), and
//! `(F - F_limit)/(n k(s))` for a column whose relief valve (yield) or pump (setting pressure)
//! limits its force. Newton's method with a finite-difference Jacobian and step halving runs on
//! the whole system until the step and the residual are below [`SolveOptions::tolerance_mm`]
//! (default 1e-9 mm): no linearised signature is used anywhere.
//!
//! # Roof contact
//!
//! The roof is a horizontal plane at `height_mm` above the floor, resting on a Winkler
//! foundation of total stiffness `stiffness_n_per_mm` over the canopy's top (the line through
//! the tip parallel to F-G, `contact_length_mm` long from the tip). The contact pressure is
//! `q(t) = k_w max(0, y_top(t) - height)` at distance `t` from the tip, with
//! `k_w = stiffness / contact_length`; its resultant and position enter the statics
//! ([`Geometry::column_forces_for_load`]). The roof descending (convergence, roof weighting)
//! raises the load.

use nalgebra::{SMatrix, SVector};
use shieldpose_kinematics::{Geometry, GeometryParams, Pose, Statics, Vec2};

use crate::SimError;

/// Number of unknowns: two column lengths and eight effective body dimensions.
const UNKNOWNS: usize = 10;
type Vector = SVector<f64, UNKNOWNS>;
type Matrix = SMatrix<f64, UNKNOWNS, UNKNOWNS>;

/// Grid points of the canopy beam integration.
const BEAM_NODES: usize = 241;

/// Pin clearance parameters (Table 4). Diametral clearances, hole minus pin (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClearanceParams {
    /// Base - rear link pin A (Table 4: 140/139 mm).
    pub a_mm: f64,
    /// Base - front link pin B (101/100 mm).
    pub b_mm: f64,
    /// Rear link - shield pin C (140/139 mm).
    pub c_mm: f64,
    /// Front link - shield pin D (101/100 mm).
    pub d_mm: f64,
    /// Shield - canopy pin E (101/100 mm).
    pub e_mm: f64,
    /// Force (N) below which the pin's offset is smoothed toward the hole's centre,
    /// `offset = c/2 F / sqrt(|F|^2 + F_0^2)`.
    pub smoothing_n: f64,
}

impl ClearanceParams {
    /// Table 4 of the paper: every hole 1 mm larger than its pin.
    pub fn paper() -> Self {
        Self { a_mm: 1.0, b_mm: 1.0, c_mm: 1.0, d_mm: 1.0, e_mm: 1.0, smoothing_n: 2000.0 }
    }
}

/// Elastic properties of links, shield and canopy (Sec. 3).
///
/// The paper gives no sections; the defaults ([`ElasticParams::steel`]) are plausible for a
/// 5200 kN two-leg support, steel `E = 210 GPa` (the paper's printed 21 000 MPa is
/// inconsistent with its own shear modulus of 81 000 MPa and is taken as a misprint):
/// - links: twin forged plates, `A = 30 000 mm^2` (rear, 140 mm pins) and `24 000 mm^2` (front);
/// - shield: welded box about 1400 mm wide, `A = 60 000 mm^2`, `I = 1.5e9 mm^4`;
/// - canopy: welded box about 1500 mm wide and 250-350 mm deep, tapering to the tip,
///   effective `I = 1.2e9 mm^4` (top plate 30 mm, bottom 25 mm, four 20 mm webs at ~280 mm
///   depth give about 2e9 mm^4 at the columns and well under 1e9 mm^4 near the tip).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ElasticParams {
    /// Young's modulus E (MPa).
    pub youngs_modulus_mpa: f64,
    /// Rear link A-C cross-section (mm^2).
    pub rear_link_area_mm2: f64,
    /// Front link B-D cross-section (mm^2).
    pub front_link_area_mm2: f64,
    /// Shield cross-section (mm^2), for its axial stretch C-E.
    pub shield_area_mm2: f64,
    /// Shield second moment of area (mm^4), bending in the support's plane.
    pub shield_inertia_mm4: f64,
    /// Canopy second moment of area (mm^4), bending in the support's plane.
    pub canopy_inertia_mm4: f64,
}

impl ElasticParams {
    /// Steel and the plausible sections listed in the type's docs.
    pub fn steel() -> Self {
        Self {
            youngs_modulus_mpa: 210_000.0,
            rear_link_area_mm2: 30_000.0,
            front_link_area_mm2: 24_000.0,
            shield_area_mm2: 60_000.0,
            shield_inertia_mm4: 1.5e9,
            canopy_inertia_mm4: 1.2e9,
        }
    }
}

/// Which of the paper's three effects the real support has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Effects {
    /// Column oil compression under load (Eq. (17)); off: the columns are rigid, `s = L_f`.
    pub compression: bool,
    /// Pin clearance (Table 4); `None`: ideal revolute joints.
    pub clearance: Option<ClearanceParams>,
    /// Elastic links, shield and canopy; `None`: rigid bodies.
    pub elastic: Option<ElasticParams>,
}

impl Effects {
    /// The rigid model: no effect.
    pub const RIGID: Effects = Effects { compression: false, clearance: None, elastic: None };

    /// All three effects with the paper's clearances and the steel sections.
    pub fn all() -> Self {
        Self { compression: true, clearance: Some(ClearanceParams::paper()), elastic: Some(ElasticParams::steel()) }
    }
}

/// The roof above one support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Roof {
    /// Height of the roof above the floor (mm).
    pub height_mm: f64,
    /// Total stiffness of the roof strata and contact over the whole canopy (N/mm).
    pub stiffness_n_per_mm: f64,
    /// Length of the canopy's top in contact range, from the tip toward the heel (mm).
    pub contact_length_mm: f64,
}

/// How a column group is driven in one equilibrium solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ColumnDrive {
    /// By its oil volume, as the flow length `L_f` (mm): `s = L_f - F / (n k(s))`.
    Oil {
        /// Flow length (mm).
        flow_length_mm: f64,
    },
    /// Held at a true length (mm), as the paper's simulations drive the columns.
    Length {
        /// True column length (mm).
        length_mm: f64,
    },
    /// Force fixed by a relief valve or the pump pressure (N, the group's axial force).
    Force {
        /// Group force (N).
        force_n: f64,
    },
}

/// Solver settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SolveOptions {
    /// Convergence: the Newton step and the residual below this (mm or mm-equivalent).
    pub tolerance_mm: f64,
    /// Newton iterations before giving up.
    pub max_iterations: u32,
    /// Finite-difference step of the Jacobian (mm).
    pub fd_step_mm: f64,
}

impl Default for SolveOptions {
    fn default() -> Self {
        Self { tolerance_mm: 1e-9, max_iterations: 40, fd_step_mm: 1e-6 }
    }
}

/// A solved equilibrium of one support.
#[derive(Debug, Clone, Copy)]
pub struct Equilibrium {
    /// The loaded, deformed, clearance-shifted pose (true column lengths, tip height, pitch, pins).
    pub pose: Pose,
    /// The statics at that pose: column group forces, roof load and position, link and pin forces.
    pub statics: Statics,
    /// True front and rear column group lengths s (mm): what the length sensors measure.
    pub length_mm: [f64; 2],
    /// Flow lengths `L_f = s + F/(n k(s))` (mm): the lengths the oil volumes stand for.
    pub flow_length_mm: [f64; 2],
    /// Rodless-chamber pressures of the front and rear groups, `F / (n A1)` (MPa).
    pub pressure_mpa: [f64; 2],
    /// Roof load resultant (N), 0 out of contact.
    pub roof_load_n: f64,
    /// Effective dimensions found: `[rear link, front link, shield C-E, shield offset (rad),
    /// canopy E-G, canopy offset (rad), tip along, tip up]`.
    pub dimensions: [f64; 8],
    /// Newton iterations used.
    pub iterations: u32,
    /// Largest residual left (mm-equivalent).
    pub residual_mm: f64,
}

/// The real support: base geometry, effects, solver.
#[derive(Debug, Clone, Copy)]
pub struct Mechanics {
    base: GeometryParams,
    rigid: Geometry,
    effects: Effects,
    options: SolveOptions,
}

/// What one evaluation of the residual produced.
struct Evaluation {
    residual: Vector,
    pose: Pose,
    statics: Statics,
    roof_load_n: f64,
}

impl Mechanics {
    /// The support of `geometry` with `effects`.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] for a non-positive or non-finite effect parameter.
    pub fn new(geometry: &Geometry, effects: Effects, options: SolveOptions) -> Result<Self, SimError> {
        if let Some(c) = effects.clearance {
            for (name, v) in [
                ("clearance.a_mm", c.a_mm),
                ("clearance.b_mm", c.b_mm),
                ("clearance.c_mm", c.c_mm),
                ("clearance.d_mm", c.d_mm),
                ("clearance.e_mm", c.e_mm),
            ] {
                check(name, v, v.is_finite() && (0.0..50.0).contains(&v), "must lie in [0, 50) mm")?;
            }
            check("clearance.smoothing_n", c.smoothing_n, c.smoothing_n > 0.0 && c.smoothing_n.is_finite(), POS)?;
        }
        if let Some(e) = effects.elastic {
            for (name, v) in [
                ("elastic.youngs_modulus_mpa", e.youngs_modulus_mpa),
                ("elastic.rear_link_area_mm2", e.rear_link_area_mm2),
                ("elastic.front_link_area_mm2", e.front_link_area_mm2),
                ("elastic.shield_area_mm2", e.shield_area_mm2),
                ("elastic.shield_inertia_mm4", e.shield_inertia_mm4),
                ("elastic.canopy_inertia_mm4", e.canopy_inertia_mm4),
            ] {
                check(name, v, v > 0.0 && v.is_finite(), POS)?;
            }
        }
        check("tolerance_mm", options.tolerance_mm, options.tolerance_mm > 0.0, POS)?;
        check("fd_step_mm", options.fd_step_mm, options.fd_step_mm > 0.0, POS)?;
        Ok(Self { base: *geometry.params(), rigid: *geometry, effects, options })
    }

    /// The rigid geometry (what the monitoring model assumes).
    pub fn rigid(&self) -> &Geometry {
        &self.rigid
    }

    /// The effects this support has.
    pub fn effects(&self) -> &Effects {
        &self.effects
    }

    /// The base dimensions as the unknown vector's `q` part.
    fn base_dimensions(&self) -> [f64; 8] {
        let p = &self.base;
        [
            p.rear_link_mm,
            p.front_link_mm,
            p.shield_ce_mm,
            p.shield_offset_rad,
            p.canopy_eg_mm,
            p.canopy_offset_rad,
            p.tip_along_mm,
            p.tip_up_mm,
        ]
    }

    /// Arms that turn the angle dimensions into mm for the residual and the tolerance.
    fn scales(&self) -> [f64; 8] {
        [1.0, 1.0, 1.0, self.base.shield_ce_mm, 1.0, self.base.canopy_eg_mm, 1.0, 1.0]
    }

    fn geometry_with(&self, dims: &[f64; 8]) -> Result<Geometry, SimError> {
        let mut p = self.base;
        p.rear_link_mm = dims[0];
        p.front_link_mm = dims[1];
        p.shield_ce_mm = dims[2];
        p.shield_offset_rad = dims[3];
        p.canopy_eg_mm = dims[4];
        p.canopy_offset_rad = dims[5];
        p.tip_along_mm = dims[6];
        p.tip_up_mm = dims[7];
        Geometry::new(p).map_err(SimError::Geometry)
    }

    /// Solves the equilibrium for the two column drives under `roof` (`None`: free, self-weight
    /// only), starting from `guess` (a previous [`Equilibrium`] of this support, or `None`).
    ///
    /// # Errors
    /// [`SimError::NoEquilibrium`] when the mechanism cannot assemble at some iterate or Newton
    /// does not converge; [`SimError::InvalidParameter`] for non-finite drives.
    pub fn solve(
        &self,
        drives: [ColumnDrive; 2],
        roof: Option<&Roof>,
        guess: Option<&Equilibrium>,
    ) -> Result<Equilibrium, SimError> {
        for d in drives {
            let v = match d {
                ColumnDrive::Oil { flow_length_mm } => flow_length_mm,
                ColumnDrive::Length { length_mm } => length_mm,
                ColumnDrive::Force { force_n } => force_n,
            };
            check("column drive", v, v.is_finite(), "must be finite")?;
        }
        if let Some(r) = roof {
            check("roof.height_mm", r.height_mm, r.height_mm.is_finite(), "must be finite")?;
            check("roof.stiffness_n_per_mm", r.stiffness_n_per_mm, r.stiffness_n_per_mm > 0.0, POS)?;
            check("roof.contact_length_mm", r.contact_length_mm, r.contact_length_mm > 0.0, POS)?;
        }
        let mut x = Vector::zeros();
        match guess {
            Some(g) => {
                x[0] = g.length_mm[0];
                x[1] = g.length_mm[1];
                x.fixed_rows_mut::<8>(2).copy_from_slice(&g.dimensions);
            }
            None => {
                for (k, d) in drives.iter().enumerate() {
                    x[k] = match *d {
                        ColumnDrive::Oil { flow_length_mm } => flow_length_mm,
                        ColumnDrive::Length { length_mm } => length_mm,
                        ColumnDrive::Force { .. } => {
                            0.5 * (self.base.columns.min_length_mm + self.base.columns.max_length_mm)
                        }
                    };
                }
                x.fixed_rows_mut::<8>(2).copy_from_slice(&self.base_dimensions());
            }
        }
        let scales = self.scales();
        let tol = self.options.tolerance_mm;
        let mut eval = self.evaluate(&x, &drives, roof)?;
        let mut iterations = 0;
        loop {
            let norm = eval.residual.amax();
            if norm <= tol && iterations > 0 || norm <= 0.01 * tol {
                break;
            }
            if iterations >= self.options.max_iterations {
                return Err(SimError::NoEquilibrium { iterations, residual_mm: norm, reason: "iteration limit" });
            }
            iterations += 1;
            // Jacobian by forward differences, unknowns scaled to mm.
            let mut jac = Matrix::zeros();
            for j in 0..UNKNOWNS {
                let scale = if j < 2 { 1.0 } else { scales[j - 2] };
                let h = self.options.fd_step_mm / scale;
                let mut xp = x;
                xp[j] += h;
                let ep = self.evaluate(&xp, &drives, roof)?;
                jac.set_column(j, &((ep.residual - eval.residual) / h));
            }
            let step = jac.lu().solve(&(-eval.residual)).ok_or(SimError::NoEquilibrium {
                iterations,
                residual_mm: norm,
                reason: "singular Jacobian",
            })?;
            // Step halving until the residual decreases (or the step is below the tolerance).
            let mut lambda = 1.0;
            let accepted = loop {
                let xn = x + step * lambda;
                let step_mm = scaled_amax(&(step * lambda), &scales);
                match self.evaluate(&xn, &drives, roof) {
                    Ok(en) if en.residual.amax() < norm || step_mm <= tol => break Some((xn, en, step_mm)),
                    _ if lambda < 1e-4 => break None,
                    _ => lambda *= 0.5,
                }
            };
            let Some((xn, en, step_mm)) = accepted else {
                return Err(SimError::NoEquilibrium { iterations, residual_mm: norm, reason: "line search failed" });
            };
            x = xn;
            eval = en;
            if step_mm <= tol && eval.residual.amax() <= 10.0 * tol.max(1e-12) {
                break;
            }
        }
        let columns = &self.base.columns;
        let s = [x[0], x[1]];
        let force = [eval.statics.front_column_n, eval.statics.rear_column_n];
        let mut flow = s;
        if self.effects.compression {
            for k in 0..2 {
                flow[k] = s[k] + self.compression_mm(force[k], s[k])?;
            }
        }
        let mut dimensions = [0.0; 8];
        dimensions.copy_from_slice(x.fixed_rows::<8>(2).as_slice());
        Ok(Equilibrium {
            pose: eval.pose,
            statics: eval.statics,
            length_mm: s,
            flow_length_mm: flow,
            pressure_mpa: [columns.group_pressure_mpa(force[0]), columns.group_pressure_mpa(force[1])],
            roof_load_n: eval.roof_load_n,
            dimensions,
            iterations,
            residual_mm: eval.residual.amax(),
        })
    }

    /// The rigid model's answer for the same true column lengths: what a monitor fed perfect
    /// length sensors computes. `None` if the rigid forward solve fails.
    pub fn rigid_pose(&self, front_mm: f64, rear_mm: f64) -> Option<Pose> {
        self.rigid.forward_cold(front_mm, rear_mm).pose
    }

    fn compression_mm(&self, force_n: f64, length_mm: f64) -> Result<f64, SimError> {
        self.base.columns.group_compression_mm(force_n, length_mm).ok_or(SimError::NoEquilibrium {
            iterations: 0,
            residual_mm: f64::NAN,
            reason: "column out of its stroke",
        })
    }

    fn evaluate(&self, x: &Vector, drives: &[ColumnDrive; 2], roof: Option<&Roof>) -> Result<Evaluation, SimError> {
        let mut dims = [0.0; 8];
        dims.copy_from_slice(x.fixed_rows::<8>(2).as_slice());
        let fail = |reason| SimError::NoEquilibrium { iterations: 0, residual_mm: f64::NAN, reason };
        let geometry = self.geometry_with(&dims).map_err(|_| fail("the deformed dimensions do not assemble"))?;
        let pose = geometry.forward_cold(x[0], x[1]).pose.ok_or(fail("the mechanism does not close"))?;
        let (roof_load_n, load_from_tip_mm) = roof.map_or((0.0, 0.0), |r| contact(&pose, r));
        let statics =
            geometry.column_forces_for_load(&pose, roof_load_n, load_from_tip_mm).ok_or(fail("singular statics"))?;
        let mut residual = Vector::zeros();
        let force = [statics.front_column_n, statics.rear_column_n];
        for k in 0..2 {
            let s = x[k];
            residual[k] = match drives[k] {
                ColumnDrive::Length { length_mm } => s - length_mm,
                ColumnDrive::Oil { flow_length_mm } if self.effects.compression => {
                    s + self.compression_mm(force[k], s)? - flow_length_mm
                }
                ColumnDrive::Oil { flow_length_mm } => s - flow_length_mm,
                ColumnDrive::Force { force_n } => {
                    let k_group = self.base.columns.stiffness_n_per_mm(s).ok_or(fail("column out of its stroke"))?
                        * f64::from(self.base.columns.per_group);
                    (force[k] - force_n) / k_group
                }
            };
        }
        let target = self.deformed_dimensions(&pose, &statics, roof, roof_load_n);
        let scales = self.scales();
        for j in 0..8 {
            residual[2 + j] = (dims[j] - target[j]) * scales[j];
        }
        Ok(Evaluation { residual, pose, statics, roof_load_n })
    }

    /// `Q`: the body dimensions the forces of `statics` at `pose` deform the support into.
    fn deformed_dimensions(&self, pose: &Pose, st: &Statics, roof: Option<&Roof>, roof_load_n: f64) -> [f64; 8] {
        let mut dims = self.base_dimensions();
        let p = &self.base;
        let pt = &pose.points;
        // Links: two-force members, N > 0 in compression.
        if let Some(e) = &self.effects.elastic {
            dims[0] -= st.rear_link_n * p.rear_link_mm / (e.youngs_modulus_mpa * e.rear_link_area_mm2);
            dims[1] -= st.front_link_n * p.front_link_mm / (e.youngs_modulus_mpa * e.front_link_area_mm2);
        }
        if let Some(c) = &self.effects.clearance {
            let f0 = c.smoothing_n;
            dims[0] -= 0.5 * (c.a_mm + c.c_mm) * st.rear_link_n / (st.rear_link_n.hypot(f0));
            dims[1] -= 0.5 * (c.b_mm + c.d_mm) * st.front_link_n / (st.front_link_n.hypot(f0));
        }
        // Shield: E relative to C in the shield's frame (axis C->D).
        let theta3 = angle(pt.d - pt.c);
        let e0 = pt.c + unit(theta3 - p.shield_offset_rad) * p.shield_ce_mm;
        let u4 = unit(theta3 - p.shield_offset_rad);
        let t4 = perp(u4);
        let mut de = Vec2::zeros();
        if let Some(e) = &self.effects.elastic {
            let m = &p.masses;
            let big_e = e.youngs_modulus_mpa;
            let len = p.shield_ce_mm;
            let on_shield = -st.pin_e;
            // Shield weight at its centre of gravity (shield frame: C, along C->E, perp).
            let gs = pt.c + u4 * m.shield_cg_mm[0] + t4 * m.shield_cg_mm[1];
            let a = (gs - pt.c).dot(&u4).clamp(0.0, len);
            let w = Vec2::new(0.0, -m.shield_kg * m.gravity_mps2);
            let ei = big_e * e.shield_inertia_mm4;
            let bend =
                on_shield.dot(&t4) * len.powi(3) / (3.0 * ei) + w.dot(&t4) * a * a * (3.0 * len - a) / (6.0 * ei);
            let stretch = (on_shield.dot(&u4) * len + w.dot(&u4) * a) / (big_e * e.shield_area_mm2);
            de += t4 * bend + u4 * stretch;
        }
        if let Some(c) = &self.effects.clearance {
            // The canopy (receiving pin_e) sits at -c/2 along pin_e from the shield's pin.
            let f = st.pin_e;
            de -= f * (0.5 * c.e_mm / f.norm().hypot(c.smoothing_n));
        }
        let e1 = e0 + de;
        dims[2] = (e1 - pt.c).norm();
        dims[3] = wrap_pi(theta3 - angle(e1 - pt.c));
        // Canopy beam (gauge: F and G fixed; E and the tip move).
        if let Some(e) = &self.effects.elastic {
            let theta6 = angle(pt.g - pt.f);
            let u6 = unit(theta6);
            let n = -perp(u6); // up for a level canopy, like u(theta6 - pi/2) of Eq. (4)
            let g = pt.g;
            let ee = g - unit(theta6 + p.canopy_offset_rad) * p.canopy_eg_mm;
            let tip0 = g + u6 * p.tip_along_mm + n * p.tip_up_mm;
            let beam = canopy_deflection(
                self,
                pose,
                st,
                roof,
                roof_load_n,
                u6,
                n,
                e.youngs_modulus_mpa * e.canopy_inertia_mm4,
            );
            let e_def = ee + n * beam.w_e;
            let tip_def = tip0 + n * beam.w_tip - u6 * (p.tip_up_mm * beam.slope_tip);
            dims[4] = (g - e_def).norm();
            dims[5] = wrap_pi(angle(g - e_def) - theta6);
            dims[6] = (tip_def - g).dot(&u6);
            dims[7] = (tip_def - g).dot(&n);
        }
        dims
    }
}

/// Deflections of the canopy beam relative to the line through F and G.
struct BeamDeflection {
    /// Transverse deflection of E (mm, along `n`).
    w_e: f64,
    /// Transverse deflection of the tip's station (mm).
    w_tip: f64,
    /// Slope of the beam at the tip's station (rad).
    slope_tip: f64,
}

/// Euler-Bernoulli canopy: transverse loads along the axis `u6` (stations xi from G), bending
/// moment swept from the tip, curvature `M / EI` integrated twice (trapezoid rule), gauge
/// `w(F) = w(G) = 0`.
#[allow(clippy::too_many_arguments)]
fn canopy_deflection(
    mech: &Mechanics,
    pose: &Pose,
    st: &Statics,
    roof: Option<&Roof>,
    roof_load_n: f64,
    u6: Vec2,
    n: Vec2,
    ei: f64,
) -> BeamDeflection {
    let p = &mech.base;
    let m = &p.masses;
    let pt = &pose.points;
    let station = |q: Vec2| (q - pt.g).dot(&u6);
    let xi_e = station(pt.e);
    let xi_f = station(pt.f);
    let xi_tip = p.tip_along_mm;
    // Point loads, transverse components (N, + along n) at their stations.
    let e1 = (pt.g - pt.i) / pose.front_mm;
    let e2 = (pt.f - pt.h) / pose.rear_mm;
    let points =
        [(0.0, (e1 * st.front_column_n).dot(&n)), (xi_f, (e2 * st.rear_column_n).dot(&n)), (xi_e, st.pin_e.dot(&n))];
    // Weight: uniform over [cg - a, cg + a] (centroid at the statics' centre of gravity).
    let cg = m.canopy_cg_mm[0];
    let half = (xi_tip - cg).min(cg - xi_e).max(1.0);
    let weight_n = Vec2::new(0.0, -m.canopy_kg * m.gravity_mps2).dot(&n);
    // Roof: Winkler pressure along the top from the tip.
    let (kw, top_tip_y, slope_y, reach) = match roof {
        Some(r) if roof_load_n > 0.0 => {
            (r.stiffness_n_per_mm / r.contact_length_mm, pt.tip.y - r.height_mm, -u6.y, r.contact_length_mm)
        }
        _ => (0.0, 0.0, 0.0, 0.0),
    };
    let roof_n = Vec2::new(0.0, -1.0).dot(&n);
    let lo = xi_e.min(cg - half).min(xi_tip - reach);
    let dx = (xi_tip - lo) / (BEAM_NODES - 1) as f64;
    let xi = |k: usize| lo + dx * k as f64;
    // Distributed load intensity (N/mm along n) at a station.
    let dist = |x: f64| {
        let mut q = 0.0;
        if (cg - half..=cg + half).contains(&x) {
            q += weight_n / (2.0 * half);
        }
        if kw > 0.0 {
            let t = xi_tip - x;
            if (0.0..=reach).contains(&t) {
                q += roof_n * kw * smooth_penetration(top_tip_y + slope_y * t);
            }
        }
        q
    };
    // Moment from the tip: M(x) = sum over loads beyond x of P (xi_P - x).
    let mut moment = [0.0; BEAM_NODES];
    let (mut shear, mut acc) = (0.0, 0.0);
    for k in (0..BEAM_NODES - 1).rev() {
        let mid = xi(k) + 0.5 * dx;
        let q = dist(mid) * dx;
        // Distributed part: shear of loads beyond the segment plus half of the segment's own.
        acc += (shear + 0.5 * q) * dx;
        shear += q;
        moment[k] = acc;
    }
    for (k, m) in moment.iter_mut().enumerate() {
        let x = xi(k);
        for (xp, pp) in points {
            if xp > x {
                *m += pp * (xp - x);
            }
        }
    }
    // Double integration from the heel end.
    let mut slope = [0.0; BEAM_NODES];
    let mut w = [0.0; BEAM_NODES];
    for k in 1..BEAM_NODES {
        slope[k] = slope[k - 1] + 0.5 * (moment[k - 1] + moment[k]) / ei * dx;
        w[k] = w[k - 1] + 0.5 * (slope[k - 1] + slope[k]) * dx;
    }
    let at = |x: f64, f: &[f64; BEAM_NODES]| {
        let u = ((x - lo) / dx).clamp(0.0, (BEAM_NODES - 1) as f64);
        let k = (u.floor() as usize).min(BEAM_NODES - 2);
        let r = u - k as f64;
        f[k] * (1.0 - r) + f[k + 1] * r
    };
    let (wf, wg) = (at(xi_f, &w), at(0.0, &w));
    let gauge = |x: f64| wg + (wg - wf) / (0.0 - xi_f) * (x - 0.0);
    let gauge_slope = (wg - wf) / (0.0 - xi_f);
    BeamDeflection {
        w_e: at(xi_e, &w) - gauge(xi_e),
        w_tip: at(xi_tip, &w) - gauge(xi_tip),
        slope_tip: at(xi_tip, &slope) - gauge_slope,
    }
}

/// Penetration below which the contact pressure is smoothed (mm): `sp(d) = (d + sqrt(d^2 + e^2))/2`
/// replaces `max(0, d)` so that the equilibrium stays differentiable at first contact. The
/// pressure it leaves out of contact is `k_w e^2 / (4 |d|)`, under 2 N on the whole canopy at
/// 100 mm clearance with the default stiffness.
pub const CONTACT_SMOOTHING_MM: f64 = 0.02;

/// Panels of the contact integration along the canopy top.
const CONTACT_PANELS: usize = 512;

fn smooth_penetration(d: f64) -> f64 {
    0.5 * (d + d.hypot(CONTACT_SMOOTHING_MM))
}

/// Roof contact of the canopy's top line: resultant (N) and its distance from the tip along the
/// canopy (mm). Winkler pressure `k_w sp(y(t) - roof)`, `y(t) = tip_y - t u6_y`, integrated by
/// the midpoint rule over `t` in `[0, contact_length]` (`sp` the smoothed `max(0, .)` of
/// [`CONTACT_SMOOTHING_MM`]).
pub fn contact(pose: &Pose, roof: &Roof) -> (f64, f64) {
    let u6 = unit(pose.theta_rad[5]);
    let kw = roof.stiffness_n_per_mm / roof.contact_length_mm;
    let d0 = pose.points.tip.y - roof.height_mm; // penetration at the tip
    let slope = -u6.y; // d(penetration)/dt toward the heel
    let dt = roof.contact_length_mm / CONTACT_PANELS as f64;
    let (mut i0, mut i1) = (0.0, 0.0);
    for k in 0..CONTACT_PANELS {
        let t = (k as f64 + 0.5) * dt;
        let q = smooth_penetration(d0 + slope * t);
        i0 += q;
        i1 += q * t;
    }
    if i0 <= 0.0 {
        return (0.0, 0.0);
    }
    (kw * i0 * dt, i1 / i0)
}

const POS: &str = "must be positive and finite";

fn check(name: &'static str, value: f64, ok: bool, why: &'static str) -> Result<(), SimError> {
    if ok { Ok(()) } else { Err(SimError::InvalidParameter { name, value, why }) }
}

fn scaled_amax(step: &Vector, scales: &[f64; 8]) -> f64 {
    let mut m = step[0].abs().max(step[1].abs());
    for j in 0..8 {
        m = m.max((step[2 + j] * scales[j]).abs());
    }
    m
}

fn unit(a: f64) -> Vec2 {
    Vec2::new(a.cos(), a.sin())
}

fn perp(v: Vec2) -> Vec2 {
    Vec2::new(-v.y, v.x)
}

fn angle(v: Vec2) -> f64 {
    v.y.atan2(v.x)
}

fn wrap_pi(a: f64) -> f64 {
    let t = core::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > core::f64::consts::PI { r - t } else { r }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at_height(h: f64) -> [ColumnDrive; 2] {
        let pose = Geometry::paper().inverse(h, 0.0).pose.expect("inverse");
        [ColumnDrive::Length { length_mm: pose.front_mm }, ColumnDrive::Length { length_mm: pose.rear_mm }]
    }

    fn solve(effects: Effects, drives: [ColumnDrive; 2], roof: Option<&Roof>) -> Equilibrium {
        let m = Mechanics::new(&Geometry::paper(), effects, SolveOptions::default()).expect("valid");
        m.solve(drives, roof, None).expect("equilibrium")
    }

    /// Without effects the twin is the rigid model: held at the inverse lengths of h = 2490 mm
    /// it stands exactly at 2490 mm, pitch 0.
    #[test]
    fn rigid_support_is_the_kinematic_model() {
        let e = solve(Effects::RIGID, at_height(2490.0), None);
        assert!((e.pose.height_mm - 2490.0).abs() < 1e-8, "{}", e.pose.height_mm);
        assert!(e.pose.pitch_rad.abs() < 1e-10);
        let im = Geometry::paper().imbalance(&e.pose, &e.statics);
        assert!(im.canopy_force_n.norm() < 1e-6 && im.shield_force_n.norm() < 1e-6);
    }

    /// Sec. 3.2 order of magnitude: self-weight, steel sections, lengths held: about -0.2 mm.
    #[test]
    fn elastic_self_weight_is_about_minus_0_2_mm() {
        let elastic = Effects { compression: false, clearance: None, elastic: Some(ElasticParams::steel()) };
        for h in [2490.0, 1700.0] {
            let e = solve(elastic, at_height(h), None);
            let dh = e.pose.height_mm - h;
            assert!((-0.35..-0.12).contains(&dh), "h = {h}: dh = {dh}");
            assert!(e.residual_mm < 1e-9);
        }
    }

    /// Sec. 5.2 order of magnitude: Table 4 clearances, self-weight, h = 2490 mm: about +2 mm,
    /// head-up (pitch > 0).
    #[test]
    fn clearance_self_weight_is_about_plus_2_mm_head_up() {
        let clearance = Effects { compression: false, clearance: Some(ClearanceParams::paper()), elastic: None };
        let e = solve(clearance, at_height(2490.0), None);
        let dh = e.pose.height_mm - 2490.0;
        assert!((1.3..2.8).contains(&dh), "dh = {dh}");
        assert!(e.pose.pitch_rad > 0.0, "head-up");
    }

    /// The clearance offset follows the load: a link in compression is shorter, in tension longer,
    /// by (c_1 + c_2)/2 up to the smoothing.
    #[test]
    fn clearance_sign_follows_link_force() {
        let clearance = Effects { compression: false, clearance: Some(ClearanceParams::paper()), elastic: None };
        let e = solve(clearance, at_height(2490.0), None);
        let base = GeometryParams::paper();
        let (rear, front) = (e.statics.rear_link_n, e.statics.front_link_n);
        assert!(rear > 0.0 && front < 0.0, "self-weight: rear link pushes, front link pulls");
        assert!((e.dimensions[0] - (base.rear_link_mm - 1.0)).abs() < 0.01, "{}", e.dimensions[0]);
        assert!((e.dimensions[1] - (base.front_link_mm + 1.0)).abs() < 0.01, "{}", e.dimensions[1]);
    }

    /// Eq. (17) at the rated load: each column shortens by about 8 mm (REFERENCE.md), the length
    /// the flow length overstates.
    #[test]
    fn compression_at_rated_load_is_about_8_mm() {
        let compression = Effects { compression: true, clearance: None, elastic: None };
        let roof = Roof { height_mm: 2480.0, stiffness_n_per_mm: 2.0e6, contact_length_mm: 3900.0 };
        let columns = *Geometry::paper().columns();
        let rated = columns.group_force_n(5_200_000.0 / (4.0 * columns.a1_mm2()));
        let m = Mechanics::new(&Geometry::paper(), compression, SolveOptions::default()).expect("valid");
        let free = m
            .solve(
                [ColumnDrive::Oil { flow_length_mm: 2090.0 }, ColumnDrive::Oil { flow_length_mm: 2084.0 }],
                Some(&roof),
                None,
            )
            .expect("free");
        let e = m
            .solve(
                [ColumnDrive::Force { force_n: rated }, ColumnDrive::Force { force_n: rated }],
                Some(&roof),
                Some(&free),
            )
            .expect("loaded");
        for k in 0..2 {
            let ds = e.flow_length_mm[k] - e.length_mm[k];
            assert!((7.0..9.0).contains(&ds), "group {k}: {ds}");
            let k_eq = columns.stiffness_n_per_mm(e.length_mm[k]).expect("in stroke");
            assert!((ds - rated / (2.0 * k_eq)).abs() < 1e-9);
            assert!((e.pressure_mpa[k] - 31.29).abs() < 0.01);
        }
        // The rigid model fed the true lengths is exact for this effect.
        let rigid = m.rigid_pose(e.length_mm[0], e.length_mm[1]).expect("rigid");
        assert!((rigid.height_mm - e.pose.height_mm).abs() < 1e-8);
        // Fed the flow lengths it is several mm too high.
        let flow = m.rigid_pose(e.flow_length_mm[0], e.flow_length_mm[1]).expect("rigid");
        assert!(flow.height_mm - e.pose.height_mm > 7.0);
    }

    #[test]
    fn contact_integrates_a_level_canopy_exactly() {
        let mut pose = Geometry::paper().inverse(2490.0, 0.0).pose.expect("inverse");
        pose.points.tip.y = 2491.0;
        let roof = Roof { height_mm: 2490.0, stiffness_n_per_mm: 1.0e6, contact_length_mm: 4000.0 };
        let (r, at) = contact(&pose, &roof);
        // 1 mm everywhere: R = K * 1 mm, plus the smoothing's k_w e^2/(4 d) per mm (100 N here).
        assert!((r - 1.0e6).abs() < 150.0, "{r}");
        assert!((at - 2000.0).abs() < 1e-6, "{at}");
        pose.points.tip.y = 2400.0;
        assert!(contact(&pose, &roof).0 < 5.0);
    }

    #[test]
    fn bad_parameters_are_errors() {
        let mut effects = Effects::all();
        effects.clearance = Some(ClearanceParams { a_mm: f64::NAN, ..ClearanceParams::paper() });
        assert!(Mechanics::new(&Geometry::paper(), effects, SolveOptions::default()).is_err());
        let m = Mechanics::new(&Geometry::paper(), Effects::all(), SolveOptions::default()).expect("valid");
        let nan = [ColumnDrive::Length { length_mm: f64::NAN }, ColumnDrive::Length { length_mm: 2000.0 }];
        assert!(matches!(m.solve(nan, None, None), Err(SimError::InvalidParameter { .. })));
        let far = [ColumnDrive::Length { length_mm: 5000.0 }, ColumnDrive::Length { length_mm: 2000.0 }];
        assert!(m.solve(far, None, None).is_err());
    }
}
