//! The diagnosis's **own** synthetic data generator, for its tests and for
//! `shieldpose diagnose --blind-check N --blind-check-source synthetic`.
//!
//! It is *not* an independent model: it implements the same physics the diagnosis fits, so a
//! blind check against it shows that the fitting and selection work, not that the effect models
//! are right. It is kept apart from the fitting code (it shares only the kinematics) and differs
//! from the fitted model where a real support would:
//!
//! - **exact, not linearised**: each effect perturbs the geometry (link lengths, the canopy's
//!   hinge hole) and the column lengths, the loop is re-solved with the kinematics' own solver,
//!   and the pin forces are re-evaluated at the perturbed pose (two passes);
//! - **its own masses and load positions** ([`RowDesign::masses`], [`RowDesign::load_from_tip_mm`]):
//!   the pressures come from a roof load placed by the generator's statics, so a diagnosis with
//!   other masses sees slightly different pin forces;
//! - **two pin classes and per-link compliances** ([`Truth::clearance_mm`] has one value per
//!   class of Table 4, [`Truth::elastic_mm_per_mn`] one compliance per link), where the
//!   diagnosis fits one clearance and one link compliance.
//!
//! Rows: height uniform in a band, pitch uniform in +-a few degrees, roof load uniform in a
//! range and placed uniformly along the canopy; column lengths from the inverse solution; the
//! pressures F = n p A1 from the statics of that load. Optional sorting by height makes the
//! withheld blocks extrapolate.

use crate::DiagnoseError;
use crate::input::{Observation, order_in_time};
use crate::model::Effect;
use shieldpose_kinematics::{Geometry, GeometryParams, MassParams, Pose, Status};

/// A small deterministic random generator (SplitMix64), so datasets are reproducible by seed
/// without a dependency.
#[derive(Debug, Clone)]
pub struct Rng {
    state: u64,
}

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Rng { state: seed ^ 0x9E37_79B9_7F4A_7C15 }
    }

    /// Next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal (Box-Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * core::f64::consts::PI * u2).cos()
    }

    /// Uniform index below `n` (n > 0).
    pub fn index(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }
}

/// Measurement noise of the independent reference (one standard deviation).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Noise {
    /// Height (mm).
    pub sigma_h_mm: f64,
    /// Pitch (deg).
    pub sigma_pitch_deg: f64,
}

impl Noise {
    /// A precise reference (laser tracker, test bench): 0.3 mm, 0.03 deg.
    pub const PRECISE: Noise = Noise { sigma_h_mm: 0.3, sigma_pitch_deg: 0.03 };
    /// A field reference (survey, inclinometer): 2 mm, 0.1 deg.
    pub const FIELD: Noise = Noise { sigma_h_mm: 2.0, sigma_pitch_deg: 0.1 };

    /// The Cramer-Rao bound of the front and rear sensor offsets (mm, one standard deviation)
    /// that one row of a reference with this noise gives, for support `g` at height `height_mm`
    /// and level canopy: an offset moves every row's height and pitch by the attitude Jacobian
    /// times it (Eq. (7), the same to 1 % over the stroke), so the rows' Fisher information is
    /// `J' diag(1/sigma_h^2, 1/sigma_pitch^2) J` each, and `n` rows bound the offsets at this over
    /// `sqrt(n)`. No fit does better; fitting other effects alongside only widens it. `None` where
    /// the pose does not close or the Jacobian is singular.
    ///
    /// Why it matters: the height fixes one combination of the offsets (3.05 S1 - 2.04 S2 on the
    /// paper's support), the pitch the other (their difference, 0.053 deg/mm), so the pitch noise
    /// sets how many rows the offsets need.
    pub fn offset_bound_per_row_mm(&self, g: &Geometry, height_mm: f64) -> Option<[f64; 2]> {
        let pose = g.inverse(height_mm, 0.0).pose?;
        let j = g.attitude_jacobian(&pose)?;
        let deg = 180.0 / core::f64::consts::PI;
        let j = nalgebra::Matrix2::new(j.m11, j.m12, j.m21 * deg, j.m22 * deg);
        let w = nalgebra::Matrix2::new(self.sigma_h_mm.powi(-2), 0.0, 0.0, self.sigma_pitch_deg.powi(-2));
        let cov = (j.transpose() * w * j).try_inverse()?;
        Some([cov[(0, 0)].sqrt(), cov[(1, 1)].sqrt()])
    }
}

/// How the rows of a dataset are laid out in the workspace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RowDesign {
    /// Support height band (mm).
    pub height_mm: (f64, f64),
    /// Canopy pitch band (deg).
    pub pitch_deg: (f64, f64),
    /// Roof load band (kN).
    pub roof_load_kn: (f64, f64),
    /// Where the roof-load resultant meets the canopy, from the tip (mm).
    pub load_from_tip_mm: (f64, f64),
    /// The generator's own masses (`None`: those of the geometry it is given).
    pub masses: Option<MassParams>,
    /// Put the rows in time order by height (a survey going up the face,
    /// [`crate::input::order_in_time`]), so each withheld block is a height band.
    pub sorted_by_height: bool,
}

impl Default for RowDesign {
    fn default() -> Self {
        RowDesign {
            height_mm: (1750.0, 2450.0),
            pitch_deg: (-3.0, 3.0),
            roof_load_kn: (300.0, 5200.0),
            // Between the front (2207 mm from the tip) and rear (3287 mm) column sockets: where both
            // column groups push (a load ahead of the front column would need a pulling rear one).
            load_from_tip_mm: (2250.0, 3250.0),
            masses: None,
            sorted_by_height: false,
        }
    }
}

/// The hidden truth of a synthetic dataset: which effects, with which parameters.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Truth {
    /// Effective bulk modulus (MPa), when compression is present.
    pub beta_e_mpa: Option<f64>,
    /// Diametral clearances of the 100 mm class (B, D, E) and the 139 mm class (A, C), mm.
    pub clearance_mm: Option<[f64; 2]>,
    /// Compliances (mm/MN) of the rear link, the front link, and the shield's end compliance
    /// (E across the shield line per MN of transverse end load, `L_CE^3 / (3 EI)`).
    pub elastic_mm_per_mn: Option<[f64; 3]>,
    /// Sensor offsets, reading minus true length (mm), front and rear (of a dataset of several
    /// supports: their mean).
    pub offsets_mm: Option<[f64; 2]>,
    /// Of a dataset of several supports ([`crate::blind::MultiSupport`]) with sensor offsets:
    /// each support's, in the order of the supports `1, 2, ...`. Empty otherwise.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub support_offsets_mm: Vec<[f64; 2]>,
}

impl Truth {
    /// No effect: the rigid model plus noise.
    pub const NONE: Truth = Truth {
        beta_e_mpa: None,
        clearance_mm: None,
        elastic_mm_per_mn: None,
        offsets_mm: None,
        support_offsets_mm: Vec::new(),
    };

    /// The effects present, in canonical order.
    pub fn effects(&self) -> Vec<Effect> {
        let mut v = Vec::new();
        if self.beta_e_mpa.is_some() {
            v.push(Effect::Compression);
        }
        if self.clearance_mm.is_some() {
            v.push(Effect::Clearance);
        }
        if self.elastic_mm_per_mn.is_some() {
            v.push(Effect::Elastic);
        }
        if self.offsets_mm.is_some() {
            v.push(Effect::SensorOffset);
        }
        v
    }

    /// Draws random parameters for the given effects (realistic sizes: beta_e 1200..2400 MPa,
    /// clearance 0.5..2 mm in both classes alike, compliances 0.5..2 mm/MN, offsets 1..5 mm of
    /// either sign).
    pub fn draw(effects: &[Effect], rng: &mut Rng) -> Truth {
        let mut t = Truth::NONE;
        for e in effects {
            match e {
                Effect::Compression => t.beta_e_mpa = Some(rng.range(1200.0, 2400.0)),
                Effect::Clearance => {
                    let c = rng.range(0.5, 2.0);
                    t.clearance_mm = Some([c, c]);
                }
                Effect::Elastic => {
                    let l = rng.range(0.5, 2.0);
                    t.elastic_mm_per_mn = Some([l, l, rng.range(0.5, 2.0)]);
                }
                Effect::SensorOffset => {
                    let mut o = || rng.range(1.0, 5.0) * if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                    t.offsets_mm = Some([o(), o()]);
                }
            }
        }
        t
    }
}

/// Rigid rows (no effect, no noise) laid out by `design`: the measured height and pitch equal
/// the rigid ones, the pressures carry the drawn roof load with the design's masses.
///
/// # Errors
/// [`DiagnoseError::Generator`] when the design's band leaves too few reachable poses.
pub fn design_rows(
    g: &Geometry,
    design: &RowDesign,
    n: usize,
    rng: &mut Rng,
) -> Result<Vec<Observation>, DiagnoseError> {
    let gen_geometry = generator_geometry(g, design)?;
    let mut rows = Vec::with_capacity(n);
    let mut tries = 0usize;
    while rows.len() < n {
        tries += 1;
        if tries > 50 * n + 100 {
            return Err(DiagnoseError::Generator { what: format!("only {} of {n} poses reachable", rows.len()) });
        }
        let h = rng.range(design.height_mm.0, design.height_mm.1);
        let pitch = rng.range(design.pitch_deg.0, design.pitch_deg.1);
        let sol = gen_geometry.inverse(h, pitch.to_radians());
        let Some(pose) = sol.pose.filter(|_| sol.status == Status::Converged) else { continue };
        let load = rng.range(design.roof_load_kn.0, design.roof_load_kn.1) * 1e3;
        let at = rng.range(design.load_from_tip_mm.0, design.load_from_tip_mm.1);
        let Some(st) = gen_geometry.column_forces_for_load(&pose, load, at) else { continue };
        let cols = gen_geometry.columns();
        let (p1, p2) = (cols.group_pressure_mpa(st.front_column_n), cols.group_pressure_mpa(st.rear_column_n));
        // Columns only push: a load the statics can carry only with a pulling column is skipped.
        if !(0.5..45.0).contains(&p1) || !(0.5..45.0).contains(&p2) {
            continue;
        }
        rows.push(Observation {
            line: 0,
            s_front_mm: pose.front_mm,
            s_rear_mm: pose.rear_mm,
            p_front_mpa: p1,
            p_rear_mpa: p2,
            h_meas_mm: pose.height_mm,
            pitch_meas_deg: pose.pitch_deg(),
            support: None,
            t_s: Some(rows.len() as f64),
        });
    }
    if design.sorted_by_height {
        order_in_time(&mut rows, |o| o.h_meas_mm);
    }
    Ok(rows)
}

fn generator_geometry(g: &Geometry, design: &RowDesign) -> Result<Geometry, DiagnoseError> {
    let mut p = *g.params();
    if let Some(m) = design.masses {
        p.masses = m;
    }
    Geometry::new(p).map_err(|e| DiagnoseError::Generator { what: e.to_string() })
}

/// The generator's forward model: the true pose of a support whose system knows lengths
/// `(s1, s2)` and whose columns carry `(f1, f2)`, under the effects of `truth` (exact: perturbed
/// geometry, re-solved loop, forces re-evaluated at the perturbed pose).
pub fn true_pose(g: &Geometry, truth: &Truth, s: [f64; 2], f: [f64; 2]) -> Option<Pose> {
    let cols = *g.columns();
    let o = truth.offsets_mm.unwrap_or([0.0; 2]);
    let mut s_true = [s[0] - o[0], s[1] - o[1]];
    if let Some(beta) = truth.beta_e_mpa {
        let scale = beta / cols.bulk_modulus_mpa;
        let n = f64::from(cols.per_group);
        for i in 0..2 {
            let l_read = s_true[i];
            let mut l = l_read;
            for _ in 0..30 {
                let k = cols.stiffness_n_per_mm(l)? * scale;
                l = l_read - f[i] / (n * k);
            }
            s_true[i] = l;
        }
    }
    let mut pose = g.forward_cold(s_true[0], s_true[1]).pose?;
    if truth.clearance_mm.is_none() && truth.elastic_mm_per_mn.is_none() {
        return Some(pose);
    }
    let mut geom = *g;
    for _pass in 0..2 {
        let st = geom.statics(&pose, f[0], f[1])?;
        let mut p: GeometryParams = *g.params();
        let sgn = |v: f64| if v >= 0.0 { 1.0 } else { -1.0 };
        let mut de = [0.0f64; 2];
        if let Some([c100, c139]) = truth.clearance_mm {
            // Pins A, C (139 class) on the rear link, B, D (100 class) on the front link, each end c/2.
            p.rear_link_mm -= c139 * sgn(st.rear_link_n);
            p.front_link_mm -= c100 * sgn(st.front_link_n);
            let m = st.pin_e.norm();
            if m > 0.0 {
                de[0] -= 0.5 * c100 * st.pin_e.x / m;
                de[1] -= 0.5 * c100 * st.pin_e.y / m;
            }
        }
        if let Some([l_ac, l_bd, kappa]) = truth.elastic_mm_per_mn {
            p.rear_link_mm -= l_ac * 1e-6 * st.rear_link_n;
            p.front_link_mm -= l_bd * 1e-6 * st.front_link_n;
            // The shield, a cantilever from C, bends at E across its line C->E (t = perp(u4))
            // under the canopy's pin force on it (-P_E) and its own weight (as the equivalent
            // end load of a load at its centre of gravity): written out here, independent of
            // the fitting code's helper.
            let (s4, c4) = pose.theta_rad[3].sin_cos();
            let t = [-s4, c4];
            let m = &p.masses;
            let len = p.shield_ce_mm;
            let a = m.shield_cg_mm[0].clamp(0.0, len);
            let weight_t = -m.shield_kg * m.gravity_mps2 * c4 * a * a * (3.0 * len - a) / (2.0 * len.powi(3));
            let load_t = -(st.pin_e.x * t[0] + st.pin_e.y * t[1]) + weight_t;
            de[0] += kappa * 1e-6 * load_t * t[0];
            de[1] += kappa * 1e-6 * load_t * t[1];
        }
        // Hinge hole shift in the canopy frame (u6 = u(theta6), perp(u6)), added to the canopy
        // vector E->G: written out here, independent of the fitting code's helper.
        let (s6, c6) = pose.theta_rad[5].sin_cos();
        let (a, b) = (de[0] * c6 + de[1] * s6, -de[0] * s6 + de[1] * c6);
        let (so, co) = p.canopy_offset_rad.sin_cos();
        let (along, across) = (p.canopy_eg_mm * co + a, p.canopy_eg_mm * so + b);
        p.canopy_eg_mm = along.hypot(across);
        p.canopy_offset_rad = across.atan2(along);
        geom = Geometry::new(p).ok()?;
        pose = geom.forward_cold(s_true[0], s_true[1]).pose?;
    }
    Some(pose)
}

/// A whole synthetic dataset: rows by `design`, effects of `truth` (exact), noise.
///
/// # Errors
/// [`DiagnoseError::Generator`] when too few poses are reachable.
pub fn generate(
    g: &Geometry,
    design: &RowDesign,
    truth: &Truth,
    noise: Noise,
    n: usize,
    rng: &mut Rng,
) -> Result<Vec<Observation>, DiagnoseError> {
    let gen_geometry = generator_geometry(g, design)?;
    let rigid = design_rows(g, design, n, rng)?;
    let mut out = Vec::with_capacity(n);
    for (k, r) in rigid.into_iter().enumerate() {
        let cols = gen_geometry.columns();
        let f = [cols.group_force_n(r.p_front_mpa), cols.group_force_n(r.p_rear_mpa)];
        let Some(pose) = true_pose(&gen_geometry, truth, [r.s_front_mm, r.s_rear_mm], f) else {
            continue;
        };
        out.push(Observation {
            line: k + 2,
            h_meas_mm: pose.height_mm + noise.sigma_h_mm * rng.normal(),
            pitch_meas_deg: pose.pitch_deg() + noise.sigma_pitch_deg * rng.normal(),
            ..r
        });
    }
    Ok(out)
}

/// Writes observations as the diagnosis's CSV input (the header the issue specifies), each number
/// in its shortest form that reads back to the same `f64`: a saved dataset diagnoses exactly as
/// the one in memory did.
pub fn to_csv(rows: &[Observation]) -> String {
    use core::fmt::Write;
    // The `support` column where any row has one (a field holds no comma: ids are written as
    // they are, the reader takes them back).
    let supports = rows.iter().any(|r| r.support.is_some());
    let mut s = String::from(if supports { "support," } else { "" });
    s.push_str("t_s,s_front_mm,s_rear_mm,p_front_mpa,p_rear_mpa,h_meas_mm,pitch_meas_deg\n");
    for r in rows {
        if supports {
            s.push_str(r.support.as_deref().unwrap_or(""));
            s.push(',');
        }
        // Writing into a String cannot fail.
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{}",
            r.t_s.unwrap_or(0.0),
            r.s_front_mm,
            r.s_rear_mm,
            r.p_front_mpa,
            r.p_rear_mpa,
            r.h_meas_mm,
            r.pitch_meas_deg
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The offsets' Cramer-Rao bound of 400 rows at the field reference's noise is what the
    /// blind check's `--blind-rows` help quotes (0.215 mm front, 0.305 mm rear, from the
    /// paper's Jacobian 3.05, -2.04, +-0.053 deg/mm), and the pitch noise, not the height's, sets
    /// the rear one: 0.3 mm / 0.1 deg is nearly as loose as the field's 2 mm / 0.1 deg.
    #[test]
    fn offset_bound_follows_the_attitude_jacobian() {
        let g = Geometry::paper();
        let field = Noise::FIELD.offset_bound_per_row_mm(&g, 2100.0).unwrap().map(|b| b / 20.0);
        assert!((field[0] - 0.215).abs() < 0.01 && (field[1] - 0.305).abs() < 0.01, "{field:?}");
        let mixed = Noise { sigma_h_mm: 0.3, sigma_pitch_deg: 0.1 }.offset_bound_per_row_mm(&g, 2100.0).unwrap();
        let precise = Noise::PRECISE.offset_bound_per_row_mm(&g, 2100.0).unwrap();
        assert!(mixed[1] / 20.0 > 0.9 * field[1] && precise[1] / 20.0 < 0.35 * field[1], "{mixed:?} {precise:?}");
        assert!(Noise::FIELD.offset_bound_per_row_mm(&g, 9000.0).is_none());
    }

    #[test]
    fn rng_is_reproducible_and_normal() {
        let mut a = Rng::new(1);
        let mut b = Rng::new(1);
        assert_eq!(a.next_u64(), b.next_u64());
        let n = 20000;
        let xs: Vec<f64> = (0..n).map(|_| a.normal()).collect();
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.05, "{mean} {var}");
    }

    /// Effect magnitudes are physical: compression ~8 mm per column at the rated load lowers the
    /// canopy by about as much; clearance of 1 mm moves the height by ~1-3 mm (paper: +2.26 mm).
    #[test]
    fn effect_magnitudes() {
        let g = Geometry::paper();
        let mut rng = Rng::new(3);
        let rows = design_rows(&g, &RowDesign::default(), 40, &mut rng).unwrap();
        let cols = g.columns();
        let mut comp = 0.0f64;
        let mut clear = 0.0f64;
        for r in &rows {
            let f = [cols.group_force_n(r.p_front_mpa), cols.group_force_n(r.p_rear_mpa)];
            let s = [r.s_front_mm, r.s_rear_mm];
            let t = Truth { beta_e_mpa: Some(1820.0), ..Truth::NONE };
            comp = comp.max(r.h_meas_mm - true_pose(&g, &t, s, f).unwrap().height_mm);
            let t = Truth { clearance_mm: Some([1.0, 1.0]), ..Truth::NONE };
            clear = clear.max((r.h_meas_mm - true_pose(&g, &t, s, f).unwrap().height_mm).abs());
        }
        // The tip sits 2207 mm ahead of the front column: unequal group compression tilts the canopy.
        assert!((3.0..60.0).contains(&comp), "compression {comp}");
        assert!((0.5..5.0).contains(&clear), "clearance {clear}");
    }
}
