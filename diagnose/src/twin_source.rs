//! The project's digital twin ([`shieldpose_sim`]) as a blind-check [`DatasetSource`]: the
//! independent model the issue asks the blind check to use (`shieldpose diagnose --blind-check N`,
//! the default source).
//!
//! The twin is a separate physical model (its own crate and code, a nonlinear quasi-static
//! equilibrium of the support with its effects, see `shieldpose_sim::mechanics`); the diagnosis
//! is not told which effects it has. This adapter only drives it and maps parameter meanings; no
//! effect model of the diagnosis is used here.
//!
//! # One dataset
//!
//! Each row is one direct [`Mechanics::solve`] of the twin at a random point of the workspace:
//! - a pose: height uniform in [`TwinDesign::height_mm`], pitch in [`TwinDesign::pitch_deg`]; the
//!   rigid inverse gives the true column lengths the twin holds (`ColumnDrive::Length`, the
//!   paper's ADAMS drive);
//! - a roof against it: a horizontal Winkler roof of random stiffness
//!   ([`TwinDesign::roof_stiffness_n_per_mm`], log-uniform) and contact length (the dataset's,
//!   drawn once in [`TwinDesign::contact_length_mm`], jittered per row by up to
//!   [`TwinDesign::contact_spread_mm`]), placed so that the *rigid* support would carry a roof
//!   load drawn from [`TwinDesign::roof_load_kn`]. The twin then finds its own equilibrium with
//!   its effects, so the real load (and its position along the canopy, which follows from the pitch
//!   and the contact) comes out of the twin, not from the draw;
//! - a share [`TwinDesign::free_share`] of the rows (by quota, spread evenly through the
//!   dataset) is taken with the support lowered from the roof (self-weight only, pressures of a
//!   fraction of a MPa), as a survey that sets, loads and lowers the support at several heights
//!   would log;
//! - roof-loaded rows whose column pressures leave 0.5..45 MPa (a column that would have to pull,
//!   or beyond the relief valve) are redrawn as roof-loaded rows; where the design's bands leave
//!   too few feasible, the dataset is an error that says so (not a dataset of free rows).
//!
//! The twin's own masses differ from the configured ones by up to +-[`TwinDesign::mass_spread`]
//! (canopy and shield, drawn per dataset), as a real support's would, and with
//! [`TwinDesign::cg_spread_mm`] their centres of gravity too.
//!
//! The reported row is what a survey of that support would log: `s_front_mm`, `s_rear_mm` = the
//! lengths the system knows (see the mapping below), `p_front_mpa`, `p_rear_mpa` = the twin's
//! group pressures plus Gaussian sensor noise [`TwinDesign::pressure_noise_mpa`], and
//! `h_meas_mm`, `pitch_meas_deg` = the twin's true tip height and pitch plus the reference noise
//! ([`Noise`]; normal, or a Student t of the same standard deviation with
//! [`TwinDesign::noise_dof`]). Rows are in draw order (no sorting), `t_s` is the row index.
//!
//! # Mapping of the hidden truth to the twin ([`Truth`] is in the diagnosis's meanings)
//!
//! - **compression**, `beta_e_mpa`: the twin's column bulk modulus (`columns.bulk_modulus_mpa`
//!   of the twin's geometry, Eq. (17)) is set to `beta_e` and its compression switched on. The
//!   twin's length sensor measures the true (compressed) length, so the rigid model fed those is
//!   exact for this effect; the diagnosis's `compression` means "the known lengths are set/flow
//!   lengths". The adapter therefore reports the twin's *flow lengths* `L_f = s + F/(n k(s))`
//!   (`Equilibrium::flow_length_mm`) as `s_front_mm`, `s_rear_mm` when compression is true, and
//!   the true lengths otherwise. Recovery: `beta_e` fitted vs the twin's bulk modulus, same unit,
//!   same meaning (1:1).
//! - **clearance**, `clearance_mm = [c100, c139]`: diametral clearance, hole minus pin, of the
//!   101/100 mm class (twin pins B, D, E get `c100`) and of the 140/139 mm class (pins A, C get
//!   `c139`). The two classes are drawn within +-15 % of a common value. The diagnosis fits one
//!   clearance for both classes; its error is taken against the mean `(c100 + c139)/2`, its
//!   interval against the mix it states it stands for (`large_pin_weight`,
//!   [`crate::blind::BlindCase::clearance_in_ci95`]).
//! - **elastic**: the twin's steel sections ([`ElasticParams::steel`]) with every cross-section and
//!   second moment of area divided by a compliance multiplier `m` drawn in
//!   [`TwinDesign::elastic_multiplier`] (0.6..1.6 around the plausible steel sections: already at
//!   `m = 1` the canopy's bending under a 5 MN roof load moves the tip by tens of mm). `elastic_mm_per_mn` records, for reference, the twin's
//!   axial compliances `L / (E A)` of the rear and front links and the shield's cantilever
//!   compliance `L_CE^3 / (3 E I)` (mm/MN). There is **no 1:1 map** to the diagnosis's
//!   parameters: the twin bends the shield and the canopy as beams (the canopy under the column,
//!   pin and distributed roof loads), where the diagnosis has one link compliance `lambda`, one
//!   shield end compliance `kappa` across the shield line at E and one canopy flexural rigidity (its own
//!   beam model, `model::canopy_bending`, derived from the statics, not from the twin). Only the verdict is scored; the
//!   fitted `lambda` is reported next to the twin's link compliance as information.
//! - **sensor_offset**, `offsets_mm = [o1, o2]` (reading minus true length): the twin has no
//!   sensor offsets; the adapter adds `o_i` to the reported `s_front_mm`, `s_rear_mm` (a constant
//!   shift of the reported lengths). 1:1 with the diagnosis's offsets (mm).

use crate::DiagnoseError;
use crate::blind::DatasetSource;
use crate::input::{Dataset, Observation, order_in_time};
use crate::model::Effect;
use crate::synth::{Noise, Rng, Truth};
use shieldpose_kinematics::{Geometry, GeometryParams, Status};
use shieldpose_sim::mechanics::contact;
use shieldpose_sim::{ClearanceParams, ColumnDrive, Effects, ElasticParams, Mechanics, Roof, SolveOptions};

/// Where in the workspace the twin's rows are drawn, and the twin's own deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinDesign {
    /// Support height band (mm).
    pub height_mm: (f64, f64),
    /// Canopy pitch band (deg).
    pub pitch_deg: (f64, f64),
    /// Roof load band (kN) the roof is placed for (on the rigid support).
    pub roof_load_kn: (f64, f64),
    /// Roof stiffness band (N/mm, drawn log-uniform).
    pub roof_stiffness_n_per_mm: (f64, f64),
    /// Band of the dataset's contact length of the canopy top, from the tip (mm): one roof
    /// contact per dataset, as on a test bench's loading beam or one support surveyed under one
    /// roof. Not told to the diagnosis, which fits it.
    pub contact_length_mm: (f64, f64),
    /// Half-width (mm) of a uniform per-row change of the contact length around the dataset's:
    /// a roof that touches each row differently. No measurement reveals it (two pressures give
    /// the load's resultant and line of action, not its spread), so it leaves scatter no model
    /// of these inputs can remove; 0 by default, `--blind-contact-spread` for the stress case.
    pub contact_spread_mm: f64,
    /// Relative spread of the twin's canopy and shield masses around the configured ones.
    pub mass_spread: f64,
    /// Half-width (mm) of a uniform shift of each coordinate of the twin's canopy and shield
    /// centres of gravity (in each body's frame) from the configured ones, drawn per dataset:
    /// the stress case of a support whose centres of gravity are not the ones the diagnosis is
    /// told (`--blind-cg-spread`). 0 by default (no draw, so the datasets stay as without it).
    pub cg_spread_mm: f64,
    /// Pressure sensor noise (MPa, one standard deviation).
    pub pressure_noise_mpa: f64,
    /// Degrees of freedom of a Student t that the reference's height and pitch noise is drawn
    /// from, scaled to the noise's standard deviation (at least [`MIN_NOISE_DOF`], for a finite
    /// variance): heavier tails than a normal's, the stress case of a reference whose sightings
    /// are now and then poor. `None` (the default): normal.
    pub noise_dof: Option<u32>,
    /// Share of rows taken with the support lowered from the roof (self-weight only: the link
    /// and pin forces then point other ways than under a roof load).
    pub free_share: f64,
    /// Band of the elastic compliance multiplier `m` (sections of the steel defaults divided by it).
    pub elastic_multiplier: (f64, f64),
    /// Band of the columns' effective bulk modulus where compression is true (MPa, uniform).
    pub beta_e_mpa: (f64, f64),
    /// Band of the pins' common diametral clearance where clearance is true (mm, uniform; each
    /// class then within +-15 % of it).
    pub clearance_mm: (f64, f64),
    /// Band of each sensor offset's size where sensor_offset is true (mm, uniform, either sign).
    pub offset_mm: (f64, f64),
    /// The order of the rows in time (`t_s`): as drawn, or sorted (`--blind-row-order`).
    pub row_order: RowOrder,
}

/// The order of a twin dataset's rows in time. Why: the diagnosis withholds contiguous blocks in
/// time order, so a survey whose rows follow its load or its height in time has blocks unlike
/// each other ([`crate::select::BlindBlock`]); the twin's own rows are independent draws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RowOrder {
    /// As drawn: independent rows (the default).
    #[default]
    Random,
    /// By the sum of the two pressure readings: a support loaded up over time, every row off the
    /// roof first.
    Load,
    /// By the reference's height: a survey going up the face.
    Height,
}

impl TwinDesign {
    /// This design with the effects drawn from wider bands than the default's, the stress case of
    /// a reference whose effects are sized otherwise (`--blind-effect-sizes wide`): bulk modulus
    /// 800..3500 MPa (emulsion with entrained air to stiff oil), clearance 0.3..3.5 mm (new to
    /// worn pins), offsets 0.3..8 mm, elastic multiplier 0.4..2.5 (sections from 2.5 x stiffer
    /// to 2.5 x softer than the steel defaults).
    pub fn with_wide_effects(self) -> Self {
        TwinDesign {
            beta_e_mpa: (800.0, 3500.0),
            clearance_mm: (0.3, 3.5),
            offset_mm: (0.3, 8.0),
            elastic_multiplier: (0.4, 2.5),
            ..self
        }
    }
}

impl Default for TwinDesign {
    fn default() -> Self {
        TwinDesign {
            height_mm: (1750.0, 2450.0),
            pitch_deg: (-3.0, 3.0),
            roof_load_kn: (300.0, 5200.0),
            roof_stiffness_n_per_mm: (2.0e4, 3.0e5),
            contact_length_mm: (3300.0, 4300.0),
            contact_spread_mm: 0.0,
            mass_spread: 0.10,
            cg_spread_mm: 0.0,
            pressure_noise_mpa: 0.05,
            noise_dof: None,
            elastic_multiplier: (0.6, 1.6),
            free_share: 0.15,
            row_order: RowOrder::Random,
            beta_e_mpa: (1200.0, 2400.0),
            clearance_mm: (0.5, 2.0),
            offset_mm: (1.0, 5.0),
        }
    }
}

/// Fewest degrees of freedom of [`TwinDesign::noise_dof`]: a Student t has a finite variance
/// only above 2.
pub const MIN_NOISE_DOF: u32 = 3;

/// One draw of the reference's noise at unit standard deviation: normal, or with `dof` a Student
/// t, `z / sqrt(chi2_nu / nu)` (the chi-square as the sum of `nu` squared normals) scaled by
/// `sqrt((nu - 2) / nu)`, its standard deviation's inverse.
fn reference_noise(dof: Option<u32>, rng: &mut Rng) -> f64 {
    let z = rng.normal();
    match dof {
        None => z,
        Some(k) => {
            let k = k.max(MIN_NOISE_DOF);
            let nu = f64::from(k);
            let chi2: f64 = (0..k).map(|_| rng.normal().powi(2)).sum();
            z / (chi2 / nu).sqrt() * ((nu - 2.0) / nu).sqrt()
        }
    }
}

/// The digital twin as a [`DatasetSource`] (independent of the diagnosis's effect models).
#[derive(Debug, Clone)]
pub struct TwinSource {
    /// The configured geometry (the twin's base; its masses are perturbed per dataset).
    pub geometry: Geometry,
    /// Row layout and the twin's deviations.
    pub design: TwinDesign,
    /// Rows per dataset.
    pub rows: usize,
}

impl TwinSource {
    /// A twin source for `geometry` with the default design.
    pub fn new(geometry: Geometry, rows: usize) -> Self {
        TwinSource { geometry, design: TwinDesign::default(), rows }
    }

    /// The twin's link and shield compliances (mm/MN) for compliance multiplier `m`: rear link
    /// `L_AC/(E A)`, front link `L_BD/(E A)`, shield cantilever `L_CE^3/(3 E I)`.
    pub fn elastic_compliances_mm_per_mn(&self, m: f64) -> [f64; 3] {
        let p = self.geometry.params();
        let s = ElasticParams::steel();
        let e = s.youngs_modulus_mpa;
        [
            m * 1e6 * p.rear_link_mm / (e * s.rear_link_area_mm2),
            m * 1e6 * p.front_link_mm / (e * s.front_link_area_mm2),
            m * 1e6 * p.shield_ce_mm.powi(3) / (3.0 * e * s.shield_inertia_mm4),
        ]
    }

    /// The twin's effects for `truth` (see the module docs for the mapping).
    fn effects(&self, truth: &Truth) -> Effects {
        let clearance = truth.clearance_mm.map(|[c100, c139]| ClearanceParams {
            a_mm: c139,
            b_mm: c100,
            c_mm: c139,
            d_mm: c100,
            e_mm: c100,
            ..ClearanceParams::paper()
        });
        let elastic = truth.elastic_mm_per_mn.map(|l| {
            let m = l[0] / self.elastic_compliances_mm_per_mn(1.0)[0];
            let s = ElasticParams::steel();
            ElasticParams {
                rear_link_area_mm2: s.rear_link_area_mm2 / m,
                front_link_area_mm2: s.front_link_area_mm2 / m,
                shield_area_mm2: s.shield_area_mm2 / m,
                shield_inertia_mm4: s.shield_inertia_mm4 / m,
                canopy_inertia_mm4: s.canopy_inertia_mm4 / m,
                ..s
            }
        });
        Effects { compression: truth.beta_e_mpa.is_some(), clearance, elastic }
    }
}

fn gen_err(what: impl core::fmt::Display) -> DiagnoseError {
    DiagnoseError::Generator { what: format!("twin: {what}") }
}

impl DatasetSource for TwinSource {
    fn name(&self) -> &str {
        "the digital twin (shieldpose-sim, independent)"
    }

    fn independent(&self) -> bool {
        true
    }

    fn draw_truth(&mut self, effects: &[Effect], rng: &mut Rng) -> Truth {
        let d = self.design;
        let mut t = Truth::NONE;
        for e in effects {
            match e {
                Effect::Compression => t.beta_e_mpa = Some(rng.range(d.beta_e_mpa.0, d.beta_e_mpa.1)),
                Effect::Clearance => {
                    let c = rng.range(d.clearance_mm.0, d.clearance_mm.1);
                    t.clearance_mm = Some([c * rng.range(0.85, 1.15), c * rng.range(0.85, 1.15)]);
                }
                Effect::Elastic => {
                    let (lo, hi) = d.elastic_multiplier;
                    t.elastic_mm_per_mn = Some(self.elastic_compliances_mm_per_mn(rng.range(lo, hi)));
                }
                Effect::SensorOffset => {
                    let mut o =
                        || rng.range(d.offset_mm.0, d.offset_mm.1) * if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                    t.offsets_mm = Some([o(), o()]);
                }
            }
        }
        t
    }

    fn dataset(&mut self, truth: &Truth, noise: Noise, seed: u64) -> Result<Dataset, DiagnoseError> {
        let d = self.design;
        let mut rng = Rng::new(seed);
        let mut p: GeometryParams = *self.geometry.params();
        p.masses.canopy_kg *= 1.0 + d.mass_spread * rng.range(-1.0, 1.0);
        p.masses.shield_kg *= 1.0 + d.mass_spread * rng.range(-1.0, 1.0);
        if d.cg_spread_mm > 0.0 {
            for cg in [&mut p.masses.canopy_cg_mm, &mut p.masses.shield_cg_mm] {
                for x in cg.iter_mut() {
                    *x += d.cg_spread_mm * rng.range(-1.0, 1.0);
                }
            }
        }
        if let Some(beta) = truth.beta_e_mpa {
            p.columns.bulk_modulus_mpa = beta;
        }
        let twin_geometry = Geometry::new(p).map_err(gen_err)?;
        let mech = Mechanics::new(&twin_geometry, self.effects(truth), SolveOptions::default()).map_err(gen_err)?;
        let offsets = truth.offsets_mm.unwrap_or([0.0; 2]);
        let contact_mm = rng.range(d.contact_length_mm.0, d.contact_length_mm.1);
        let mut rows = Vec::with_capacity(self.rows);
        let mut tries = 0usize;
        // Which rows are off the roof is fixed by quota, not drawn per try: a loaded draw the
        // columns cannot carry (one would have to pull, or pass the relief valve) is redrawn as
        // a loaded one, so the dataset holds `free_share` of free rows whatever share of the
        // loaded draws is feasible (drawn per try, four in five rejected loaded draws had made
        // 46 % of the default datasets' rows free, not 15 %).
        let free_rows = (d.free_share.clamp(0.0, 1.0) * self.rows as f64).round() as usize;
        let is_free = |k: usize| free_rows > 0 && (k * free_rows) / self.rows != ((k + 1) * free_rows) / self.rows;
        let mut loaded_tries = 0usize;
        while rows.len() < self.rows {
            tries += 1;
            if tries > 50 * self.rows + 100 {
                let loaded = rows.len() - (0..rows.len()).filter(|&k| is_free(k)).count();
                return Err(gen_err(format!(
                    "only {} of {} rows solved ({loaded} under roof load in {loaded_tries} loaded draws: the design's contact and load bands put the load where a column would have to pull or pass its relief valve)",
                    rows.len(),
                    self.rows
                )));
            }
            let h = rng.range(d.height_mm.0, d.height_mm.1);
            let pitch = rng.range(d.pitch_deg.0, d.pitch_deg.1);
            let sol = twin_geometry.inverse(h, pitch.to_radians());
            let Some(rigid) = sol.pose.filter(|_| sol.status == Status::Converged) else { continue };
            let load = rng.range(d.roof_load_kn.0, d.roof_load_kn.1) * 1e3;
            let (k_lo, k_hi) = d.roof_stiffness_n_per_mm;
            let stiffness = k_lo * (k_hi / k_lo).powf(rng.uniform());
            let contact_length = contact_mm + d.contact_spread_mm * rng.range(-1.0, 1.0);
            let free = is_free(rows.len());
            loaded_tries += usize::from(!free);
            let roof = if free {
                None
            } else {
                let Some(roof) = place_roof(&rigid, load, stiffness, contact_length) else { continue };
                Some(roof)
            };
            let drives =
                [ColumnDrive::Length { length_mm: rigid.front_mm }, ColumnDrive::Length { length_mm: rigid.rear_mm }];
            let Ok(eq) = mech.solve(drives, roof.as_ref(), None) else { continue };
            let band = if free { 0.0..45.0 } else { 0.5..45.0 };
            if !eq.pressure_mpa.iter().all(|p| band.contains(p)) {
                continue;
            }
            let known = if truth.beta_e_mpa.is_some() { eq.flow_length_mm } else { eq.length_mm };
            rows.push(Observation {
                line: rows.len() + 2,
                s_front_mm: known[0] + offsets[0],
                s_rear_mm: known[1] + offsets[1],
                p_front_mpa: eq.pressure_mpa[0] + d.pressure_noise_mpa * rng.normal(),
                p_rear_mpa: eq.pressure_mpa[1] + d.pressure_noise_mpa * rng.normal(),
                h_meas_mm: eq.pose.height_mm + noise.sigma_h_mm * reference_noise(d.noise_dof, &mut rng),
                pitch_meas_deg: eq.pose.pitch_deg() + noise.sigma_pitch_deg * reference_noise(d.noise_dof, &mut rng),
                support: None,
                t_s: Some(rows.len() as f64),
            });
        }
        let order: Option<fn(&Observation) -> f64> = match d.row_order {
            RowOrder::Random => None,
            RowOrder::Load => Some(|o| o.p_front_mpa + o.p_rear_mpa),
            RowOrder::Height => Some(|o| o.h_meas_mm),
        };
        if let Some(key) = order {
            order_in_time(&mut rows, key);
        }
        Ok(Dataset { rows, skipped: Vec::new() })
    }
}

/// The roof height at which the rigid pose carries `load_n` on a roof of this stiffness and
/// contact length (bisection: the load falls as the roof rises).
fn place_roof(pose: &shieldpose_kinematics::Pose, load_n: f64, stiffness: f64, contact_length: f64) -> Option<Roof> {
    let roof_at = |h: f64| Roof { height_mm: h, stiffness_n_per_mm: stiffness, contact_length_mm: contact_length };
    let top = pose.points.tip.y;
    let (mut lo, mut hi) = (top - 3.0 * load_n / stiffness - 500.0, top + 1.0);
    if contact(pose, &roof_at(lo)).0 < load_n {
        return None;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if contact(pose, &roof_at(mid)).0 > load_n {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(roof_at(0.5 * (lo + hi)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blind::{BlindRun, SCENARIOS, blind_check, blind_check_observed};
    use crate::select::{DIAMETRAL_CLEARANCE, Options, diagnose};

    fn verdict_of(src: &mut TwinSource, effects: &[Effect], seed: u64) -> (Truth, crate::Diagnosis) {
        let g = src.geometry;
        let mut rng = Rng::new(seed);
        let truth = src.draw_truth(effects, &mut rng);
        let data = src.dataset(&truth, Noise::PRECISE, rng.next_u64()).expect("twin dataset");
        let d = diagnose(&g, &data, &Options::default()).expect("diagnosis");
        (truth, d)
    }

    /// The hidden effects are drawn from the design's bands: the default's stay inside them, and
    /// `with_wide_effects` reaches past them on both sides (so `--blind-effect-sizes wide` checks
    /// sizes the default never draws).
    #[test]
    fn effect_sizes_come_from_the_design() {
        let all = [Effect::Compression, Effect::Clearance, Effect::Elastic, Effect::SensorOffset];
        let draw = |design: TwinDesign| {
            let mut src = TwinSource::new(Geometry::paper(), 10);
            src.design = design;
            let mut rng = Rng::new(7);
            (0..400).map(|_| src.draw_truth(&all, &mut rng)).collect::<Vec<_>>()
        };
        let d = TwinDesign::default();
        let span = |ts: &[Truth], f: &dyn Fn(&Truth) -> f64| {
            ts.iter().map(f).fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)))
        };
        let beta = |t: &Truth| t.beta_e_mpa.unwrap();
        let clear = |t: &Truth| t.clearance_mm.unwrap()[0];
        let offset = |t: &Truth| t.offsets_mm.unwrap()[0].abs();
        let narrow = draw(d);
        let wide = draw(d.with_wide_effects());
        let (lo, hi) = span(&narrow, &beta);
        assert!(lo >= d.beta_e_mpa.0 && hi <= d.beta_e_mpa.1);
        let (lo, hi) = span(&wide, &beta);
        assert!(lo < d.beta_e_mpa.0 && hi > d.beta_e_mpa.1, "{lo} {hi}");
        let (lo, hi) = span(&narrow, &clear);
        assert!(lo >= 0.85 * d.clearance_mm.0 && hi <= 1.15 * d.clearance_mm.1);
        let (lo, hi) = span(&wide, &clear);
        assert!(lo < 0.85 * d.clearance_mm.0 && hi > 1.15 * d.clearance_mm.1, "{lo} {hi}");
        let (lo, hi) = span(&narrow, &offset);
        assert!(lo >= d.offset_mm.0 && hi <= d.offset_mm.1);
        let (lo, hi) = span(&wide, &offset);
        assert!(lo < d.offset_mm.0 && hi > d.offset_mm.1, "{lo} {hi}");
    }

    /// The share of rows off the roof is the design's, however many loaded draws the columns
    /// cannot carry (drawn per try, it had been 46 % instead of 15 %), and a contact band that
    /// leaves no loaded row feasible is an error, not a dataset of free rows.
    #[test]
    fn the_rows_off_the_roof_are_the_designs_share() {
        let free_rows = |design: TwinDesign| {
            let mut src = TwinSource::new(Geometry::paper(), 200);
            src.design = design;
            let data = src.dataset(&Truth::NONE, Noise::PRECISE, 3).map(|d| d.rows)?;
            // Off the roof: both pressures of self-weight alone (a roof-loaded row carries 300 kN or more).
            Ok::<_, DiagnoseError>(data.iter().filter(|r| r.p_front_mpa < 1.2 && r.p_rear_mpa < 1.2).count())
        };
        let d = TwinDesign { pressure_noise_mpa: 0.0, ..TwinDesign::default() };
        assert_eq!(free_rows(d).unwrap(), 30);
        assert_eq!(free_rows(TwinDesign { free_share: 0.0, ..d }).unwrap(), 0);
        let err = free_rows(TwinDesign { contact_length_mm: (600.0, 700.0), ..d }).unwrap_err().to_string();
        assert!(err.contains("a column would have to pull"), "{err}");
    }

    /// A survey that loads the support up over time: the twin's rows in order of their column
    /// pressures, so the first withheld block holds every row off the roof. The fits without it,
    /// all under load, hardly tell the clearance from the offsets and predict it to several times
    /// the noise: the block is named and left out of the selection, and the verdict is the
    /// truth. In the twin's own (random) order no block is named.
    #[test]
    fn a_block_the_others_cannot_pin_down_is_named_and_left_out() {
        let truth = Truth { clearance_mm: Some([1.3, 1.1]), offsets_mm: Some([2.0, -1.5]), ..Truth::NONE };
        let (random, _) = diagnose_twin(TwinDesign::default(), &truth, 3);
        assert_eq!(random.verdict, vec!["clearance", "sensor_offset"]);
        assert!(random.blind_blocks.is_empty(), "{:?}", random.blind_blocks);
        let (d, text) = diagnose_twin(TwinDesign { row_order: RowOrder::Load, ..TwinDesign::default() }, &truth, 3);
        assert_eq!(d.verdict, vec!["clearance", "sensor_offset"], "{text}");
        let [b] = d.blind_blocks.as_slice() else { panic!("{:?}", d.blind_blocks) };
        assert_eq!((b.block, b.rows, b.t_s), (1, 80, Some([0.0, 79.0])), "{b:?}");
        assert!(b.spread_over_noise > 1.0 && b.left_out_of_selection, "{b:?}");
        assert!(text.contains("withheld block 1 of 5 (80 rows, t_s 0 .. 79)"), "{text}");
        assert!(text.contains("it was left out of the selection"), "{text}");
    }

    /// A twin dataset of 400 precise rows with the hidden `truth`, made from `seed` by a twin of
    /// `design`, and its diagnosis with the summary text (for the assertions' messages).
    fn diagnose_twin(design: TwinDesign, truth: &Truth, seed: u64) -> (crate::Diagnosis, String) {
        let mut src = TwinSource::new(Geometry::paper(), 400);
        src.design = design;
        let data = src.dataset(truth, Noise::PRECISE, seed).expect("twin dataset");
        let d = diagnose(&Geometry::paper(), &data, &Options::default()).expect("diagnosis");
        let text = crate::report::summary_text(&d);
        (d, text)
    }

    /// Clearance with elastic deformation where the roof load often sits near the links' neutral
    /// point (a case of `--blind-effect-sizes wide`, seed 1): 60 of 400 rows have pins with more
    /// than one side in equilibrium, and their jumps of up to 8 mm, fitted as if the model knew
    /// each side, dragged the fit off (link and shield compliances at their bounds, the rows with
    /// one side at 0.56 mm against 0.3 mm of noise, the noise read as 0.51 mm). Weighted by
    /// their side's uncertainty ([`crate::model::RowModel::pin_spread`]), they leave the other
    /// rows at the noise, the noise floor and the clearance right.
    #[test]
    fn rows_of_uncertain_pin_side_do_not_drag_the_fit() {
        let truth = Truth {
            clearance_mm: Some([1.7007431344815163, 1.7134028746398704]),
            elastic_mm_per_mn: Some([0.09617185058251437, 0.13660774230470793, 1.0516492830845654]),
            ..Truth::NONE
        };
        let (d, text) = diagnose_twin(TwinDesign::default(), &truth, 17742911016552802689);
        assert_eq!(d.verdict, vec!["clearance", "elastic"], "{text}");
        assert!(d.indeterminate_pin_lines.len() > 40, "{text}");
        let [h, _] = d.shrink.heldout_rms_after_one_pin_equilibrium.expect("rows with one side");
        assert!(h < 1.1 * Noise::PRECISE.sigma_h_mm, "{h}\n{text}");
        assert!((d.noise.sigma_h_mm / Noise::PRECISE.sigma_h_mm - 1.0).abs() < 0.15, "{text}");
        let c =
            d.effects.iter().find(|e| e.name == "clearance").and_then(|e| e.params.get(DIAMETRAL_CLEARANCE).copied());
        let mean = 0.5 * (1.7007431344815163 + 1.7134028746398704);
        assert!(c.is_some_and(|c| (c / mean - 1.0).abs() < 0.05), "{c:?}\n{text}");
    }

    /// A support whose centres of gravity are not the configured ones (a case of the blind check
    /// with `--blind-cg-spread 200`, seed 1, dataset 33: compression and clearance). The shield's
    /// moves the link forces by some 8 kN per 100 mm, and rows whose links carry a few tens of
    /// kN had their pins on the other side than the configured masses say: with the statics'
    /// link forces taken as exact in the centre of gravity, that read compression + clearance +
    /// elastic, the clearance 20 % low and 0.92 mm (3 x the noise) left over the rows with one
    /// pin side. With the shield's centre of gravity uncertain by
    /// [`crate::model::SHIELD_CG_SIGMA_MM`]: the truth, bulk modulus and clearance within 2 %,
    /// and those rows within 1.1 x the noise.
    #[test]
    fn an_unknown_centre_of_gravity_does_not_mislead_the_pin_sides() {
        let truth = Truth {
            beta_e_mpa: Some(1660.150095625431),
            clearance_mm: Some([1.574000274494147, 1.52907828547288]),
            ..Truth::NONE
        };
        let (d, text) =
            diagnose_twin(TwinDesign { cg_spread_mm: 200.0, ..TwinDesign::default() }, &truth, 17947512400850422218);
        assert_eq!(d.verdict, vec!["compression", "clearance"], "{text}");
        let param = |e: &str, p: &str| d.effects.iter().find(|x| x.name == e).and_then(|x| x.params.get(p).copied());
        let beta = param("compression", "beta_e_mpa").expect("beta");
        assert!((beta / 1660.150095625431 - 1.0).abs() < 0.02, "{beta}\n{text}");
        let c = param("clearance", DIAMETRAL_CLEARANCE).expect("clearance");
        let mean = 0.5 * (1.574000274494147 + 1.52907828547288);
        assert!((c / mean - 1.0).abs() < 0.02, "{c}\n{text}");
        let [h, _] = d.shrink.heldout_rms_after_one_pin_equilibrium.unwrap_or([d.shrink.heldout_rms_h_mm_after, 0.0]);
        assert!(h < 1.1 * Noise::PRECISE.sigma_h_mm, "{h}\n{text}");
    }

    /// The centres of gravity's spread is drawn only when asked for: at 0 the datasets are bit
    /// for bit those of the default design (every other blind run stays reproducible), and with
    /// a spread the twin's self-weight moves, so the same draws give other pressures.
    #[test]
    fn cg_spread_is_drawn_only_when_asked_for() {
        let truth = Truth { clearance_mm: Some([1.5, 1.5]), ..Truth::NONE };
        let mut plain = TwinSource::new(Geometry::paper(), 60);
        let a = plain.dataset(&truth, Noise::PRECISE, 5).expect("twin dataset");
        let mut zero = TwinSource::new(Geometry::paper(), 60);
        zero.design.cg_spread_mm = 0.0;
        assert_eq!(zero.dataset(&truth, Noise::PRECISE, 5).expect("twin dataset").rows, a.rows);
        let mut moved = TwinSource::new(Geometry::paper(), 60);
        moved.design.cg_spread_mm = 200.0;
        let b = moved.dataset(&truth, Noise::PRECISE, 5).expect("twin dataset");
        assert_eq!(b.rows.len(), a.rows.len());
        assert_ne!(b.rows, a.rows);
    }

    /// The heavy-tailed reference noise keeps the noise's standard deviation (dof 5, whose
    /// sample variance converges: 200 000 draws, within 1 %) and has the tails of a t: beyond
    /// 4 sigma about 0.4 % of the draws, against 0.006 % of a normal's.
    #[test]
    fn student_t_noise_keeps_the_standard_deviation_with_heavier_tails() {
        let n = 200_000;
        let mut rng = Rng::new(7);
        let t: Vec<f64> = (0..n).map(|_| reference_noise(Some(5), &mut rng)).collect();
        let sd = (t.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        assert!((sd - 1.0).abs() < 0.01, "{sd}");
        let beyond = |v: &[f64]| v.iter().filter(|x| x.abs() > 4.0).count() as f64 / v.len() as f64;
        assert!((0.002..0.006).contains(&beyond(&t)), "{}", beyond(&t));
        let z: Vec<f64> = (0..n).map(|_| reference_noise(None, &mut rng)).collect();
        assert!(beyond(&z) < 0.0003, "{}", beyond(&z));
    }

    /// The worst blind dataset over all rows (precise seed 3, dataset 0: clearance and elastic,
    /// 1.9 mm of clearance): 70 of its 400 rows have pins with more than one side in
    /// equilibrium, their heights up to 7 mm apart, and the twin's pins sit on sides the inputs do
    /// not fix, so from the inputs alone the withheld height is far above the noise over all
    /// rows. The diagnosis says how uncertain each of those rows is (its pin-side spread): over
    /// all rows that error is within 1.3 x that stated uncertainty, and over the rows with one
    /// side within 1.1 x the noise. With each open row's pins in the state its reference shows,
    /// all rows are within 1.3 x the noise, and some of those sides are not the statics'.
    #[test]
    fn rows_of_uncertain_pin_side_are_off_by_their_stated_spread() {
        let truth = Truth {
            clearance_mm: Some([1.9238457038858034, 1.9237902274678325]),
            elastic_mm_per_mn: Some([0.21416911872899105, 0.30421749819458954, 2.34196179865491]),
            ..Truth::NONE
        };
        let (d, text) = diagnose_twin(TwinDesign::default(), &truth, 16184226688143867045);
        assert_eq!(d.verdict, vec!["clearance", "elastic"], "{text}");
        let sigma = Noise::PRECISE.sigma_h_mm;
        let [from_inputs, _] = d.shrink.heldout_rms_after_from_inputs.expect("rows whose side was read");
        assert!(from_inputs > 3.0 * sigma, "{text}");
        let [h, _] = d.shrink.heldout_rms_after_one_pin_equilibrium.expect("rows with one side");
        assert!(h < 1.1 * sigma, "{h}\n{text}");
        let stated = crate::blind::over_stated(&d, sigma);
        assert!(stated < 1.3, "{stated}\n{text}");
        assert!(d.shrink.heldout_rms_h_mm_after < 1.3 * sigma, "{text}");
        assert!(!d.pin_sides_against_statics_lines.is_empty(), "{text}");
        assert!(d.pin_sides_against_statics_lines.iter().all(|l| d.indeterminate_pin_lines.contains(l)), "{text}");
    }

    /// Four supports of one type with a flexible canopy, each with its own sensor offsets (a case
    /// of the twin's blind check with `--blind-supports 4`, its masses not spread): the joint fit
    /// of 17 parameters, started at `phi = 0` (no canopy bending), ran into a minimum with
    /// a link compliance 20 times the twin's and offsets 2-3 mm off, which per-support fits do not
    /// (`crate::model::Theta::start`). Every support's offsets within the 0.5 mm, and
    /// the withheld height within 1.3 x the noise.
    #[test]
    fn several_flexible_supports_fit_jointly() {
        let mut twin = TwinSource::new(Geometry::paper(), 100);
        twin.design.mass_spread = 0.0;
        let offsets = [
            [-4.119647369918674, 3.111521328804044],
            [-4.5050232007368, 4.809822250558389],
            [-1.8803188417293724, -2.832885652057286],
            [1.261457560066714, 2.53383365208477],
        ];
        let truth = Truth {
            elastic_mm_per_mn: Some([0.22770617302612997, 0.3234462685030255, 2.4899909086328704]),
            offsets_mm: Some([-2.310882963079534, 1.905572894847479]),
            support_offsets_mm: offsets.to_vec(),
            ..Truth::NONE
        };
        let mut multi = crate::blind::MultiSupport::new(&mut twin, 4);
        let data = multi.dataset(&truth, Noise::PRECISE, 15660392326821367601).expect("twin dataset");
        let d = diagnose(&Geometry::paper(), &data, &Options::default()).expect("diagnosis");
        let text = crate::report::summary_text(&d);
        assert_eq!(d.verdict, vec!["elastic", "sensor_offset"], "{text}");
        let e = d.effects.iter().find(|e| e.name == "sensor_offset").expect("sensor_offset");
        assert_eq!(e.by_support.len(), 4, "{text}");
        for (got, want) in e.by_support.iter().zip(offsets) {
            let err = (got.front_offset_mm - want[0]).abs().max((got.rear_offset_mm - want[1]).abs());
            assert!(err < 0.5, "support {}: {err:.3} mm off\n{text}", got.support);
        }
        assert!(d.shrink.heldout_rms_h_mm_after < 1.3 * Noise::PRECISE.sigma_h_mm, "{text}");
    }

    /// The mapping of the hidden truth: a rigid twin reproduces the rigid model exactly, a sensor
    /// offset is a constant shift of the reported lengths, compression reports the flow lengths.
    #[test]
    fn mapping_of_offsets_and_compression() {
        let g = Geometry::paper();
        let mut src = TwinSource::new(g, 12);
        let zero = Noise { sigma_h_mm: 0.0, sigma_pitch_deg: 0.0 };
        let rigid = src.dataset(&Truth::NONE, zero, 3).expect("rigid");
        for r in &rigid.rows {
            let pose = g.forward_cold(r.s_front_mm, r.s_rear_mm).pose.expect("rigid pose");
            assert!((pose.height_mm - r.h_meas_mm).abs() < 1e-6, "{} {}", pose.height_mm, r.h_meas_mm);
        }
        let offsets = Truth { offsets_mm: Some([2.0, -3.0]), ..Truth::NONE };
        let shifted = src.dataset(&offsets, zero, 3).expect("offsets");
        for (a, b) in rigid.rows.iter().zip(&shifted.rows) {
            assert!((b.s_front_mm - a.s_front_mm - 2.0).abs() < 1e-9 && (b.s_rear_mm - a.s_rear_mm + 3.0).abs() < 1e-9);
            assert!((b.h_meas_mm - a.h_meas_mm).abs() < 1e-9);
        }
        let comp = Truth { beta_e_mpa: Some(1820.0), ..Truth::NONE };
        let flow = src.dataset(&comp, zero, 3).expect("compression");
        for (a, b) in rigid.rows.iter().zip(&flow.rows) {
            // Same true pose (lengths held), the reported lengths longer by the compression.
            assert!((b.h_meas_mm - a.h_meas_mm).abs() < 1e-6);
            assert!(b.s_front_mm - a.s_front_mm > 0.0 && b.s_rear_mm - a.s_rear_mm > 0.0);
        }
    }

    /// Fast blind check on the twin: what is robust. A rigid twin gets no effect; compression,
    /// clearance and sensor offsets are named exactly with their parameters recovered; an
    /// elastic twin is at least not called rigid (the twin's canopy bending has no exact
    /// counterpart in the diagnosis's elastic model, see the module docs).
    #[test]
    fn twin_blind_check_fast() {
        let mut src = TwinSource::new(Geometry::paper(), 200);
        let (_, d) = verdict_of(&mut src, &[], 11);
        assert!(d.verdict.is_empty(), "rigid twin: {:?}", d.verdict);
        for (effects, seed) in [
            (&[Effect::Compression][..], 12),
            (&[Effect::Clearance], 13),
            (&[Effect::SensorOffset], 14),
            (&[Effect::Compression, Effect::SensorOffset], 15),
        ] {
            let (truth, d) = verdict_of(&mut src, effects, seed);
            let names: Vec<&str> = effects.iter().map(|e| e.name()).collect();
            assert_eq!(d.verdict, names, "truth {truth:?}");
            let param = |e: &str, p: &str| {
                d.effects.iter().find(|r| r.name == e).and_then(|r| r.params.get(p).copied()).expect("param")
            };
            if let Some(b) = truth.beta_e_mpa {
                assert!((param("compression", "beta_e_mpa") - b).abs() < 0.1 * b, "{truth:?}");
            }
            if let Some([c100, c139]) = truth.clearance_mm {
                let c = 0.5 * (c100 + c139);
                assert!((param("clearance", DIAMETRAL_CLEARANCE) - c).abs() < 0.25 * c, "{truth:?}");
            }
            if let Some([o1, o2]) = truth.offsets_mm {
                assert!((param("sensor_offset", "front_offset_mm") - o1).abs() < 0.5, "{truth:?}");
                assert!((param("sensor_offset", "rear_offset_mm") - o2).abs() < 0.5, "{truth:?}");
            }
        }
        let (truth, d) = verdict_of(&mut src, &[Effect::Elastic], 16);
        assert!(!d.verdict.is_empty(), "elastic twin called rigid: {truth:?}");
        // The driver runs end to end on the twin.
        let mut small = TwinSource::new(Geometry::paper(), 120);
        let r = blind_check(&mut small, &Geometry::paper(), &Options::default(), 2, Noise::FIELD, 3);
        assert!(r.failures.is_empty() && r.independent && r.cases.len() == 2, "{}", r.to_text());
        // The observer sees each dataset as diagnosed: its seed and truth are the case's, and its
        // rows, written as CSV and read back, give the same verdict and withheld RMS, to the bit.
        let mut seen = Vec::new();
        let mut again = TwinSource::new(Geometry::paper(), 120);
        let run = BlindRun { datasets: 2, noise: Noise::FIELD, seed: 3, scenarios: &SCENARIOS };
        let observed = blind_check_observed(&mut again, &Geometry::paper(), &Options::default(), &run, &mut |b| {
            seen.push((b.index, b.seed, b.truth.clone(), crate::synth::to_csv(&b.data.rows)))
        });
        assert_eq!(observed, r);
        assert_eq!(seen.len(), 2);
        for ((k, seed, truth, csv), case) in seen.iter().zip(&r.cases) {
            assert_eq!((seed, truth), (&case.seed, &case.truth), "dataset {k}");
            let d = diagnose(&Geometry::paper(), &crate::parse_csv(csv).unwrap(), &Options::default());
            let d = d.unwrap();
            let verdict = d.verdict.iter().fold(0u8, |m, n| m | Effect::from_name(n).unwrap().bit());
            assert_eq!(Effect::mask_label(verdict), case.verdict_label, "dataset {k}");
            let h_over_noise = d.shrink.heldout_rms_h_mm_after / Noise::FIELD.sigma_h_mm;
            assert_eq!(h_over_noise.to_bits(), case.heldout_h_over_noise.to_bits(), "dataset {k}");
            // The stated uncertainty only adds the pin-side spread to the noise: never above the
            // noise ratio, equal to it where no row has a spread.
            let ratio = case.heldout_h_over_stated / case.heldout_h_over_noise_from_inputs;
            assert!(ratio <= 1.0 + 1e-12, "dataset {k}: {ratio}");
            if d.points.iter().all(|p| p.pin_spread[0] == 0.0) {
                assert!((ratio - 1.0).abs() < 1e-9, "dataset {k}: {ratio}");
            }
        }
        // Interval coverage counts only cases that carry the flag.
        for (k, (inside, n)) in r.ci95_coverage.into_iter().enumerate() {
            let flagged = r
                .cases
                .iter()
                .filter_map(|c| {
                    [c.beta_in_ci95.map(|_| 1), c.clearance_in_ci95.map(|_| 1), c.offsets_in_ci95.map(|o| o.1)][k]
                })
                .sum::<usize>();
            assert!(inside <= n && n == flagged, "{:?}", r.ci95_coverage);
        }
    }
}
