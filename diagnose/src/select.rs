//! The whole diagnosis: baseline, noise floor, where the residual lies, the fits of every subset
//! of effects on training rows, their scores on withheld contiguous blocks, the selection, the
//! identifiability checks and the shrink of the withheld error.
//!
//! # Selection rule ([`SelectionRule`])
//!
//! Let `chi2_i(S)` be row i's withheld weighted squared residual under subset S (weights: the
//! noise floor), and `B` the eligible subset with the smallest total. A subset S is *as good as
//! the best* when `D = sum_i (chi2_i(S) - chi2_i(B)) <= max(z SE, f sum_i chi2_i(B))`, where `SE`
//! is the standard error of that paired sum (`sqrt(n) sd(chi2_i(S) - chi2_i(B))`, z = 2) and
//! `f` (0.5 %) a materiality margin: an effect is not named for shaving a sliver off the error
//! that model mismatch could also explain. Among the subsets as good as the best the verdict is
//! the one with the fewest effects, then the lowest withheld error. So an
//! effect is named only when leaving it out costs more than noise on rows the fit never saw.
//!
//! Why 0.5 %, not the 2 % it was until 2026-12-15: at the field noise over 1200 rows, 2 % of the
//! withheld chi^2 (about 48) is up to three times what twice the standard error asks (16-19 on
//! the datasets checked), so elastic parts the withheld rows showed beyond noise were left out:
//! in one of the twin's 120 field datasets and seven of the diagnosis's own generator's 120
//! (field seeds 1-3 each). The cost, on the
//! twin with masses 30 % off the file's at the field noise: one dataset of 40 names a sensor
//! offset of -0.4 mm that the mass error's pattern explains (34 of 2386 withheld chi^2, where
//! 2 % would have kept it out); no other verdict of the twin's blind runs (precise and field
//! seeds 1-3, wide effect sizes seeds 1-2, and the stress cases) changed.
//!
//! Eligible subsets are physical in their fit on all rows: compliance ratio (1/beta_e) positive
//! and not confidently stiffer than any column's fluid ([`MAX_BULK_MODULUS_MPA`]), clearance
//! positive, at least one elastic compliance positive (the fit itself holds the elastic
//! compliances at zero rather than let them go negative, [`crate::fit::fit`]).
//!
//! # Noise floor
//!
//! The full model (all four effects) is fitted to all rows and the per-channel residual scatter
//! is the noise floor, as a variance that may grow with the row's roof load R (MN):
//! `sigma_i^2 = sigma^2 + (g R_i)^2`, fitted by maximum likelihood to the squared residuals
//! (scaled by `n / (n - 3)`, 3 = half the parameters per channel). The constant part is the
//! reference's noise; the growing part is the effects' own model error, above all the canopy's
//! bending under a roof load whose spread over the canopy no sensor measures (two pressures give
//! its resultant and line of action, not its shape), which scales with the load. Without it the
//! heavily loaded rows' scatter would pass for signal: an extra effect that shaves a little off
//! it would be named. The weights are iterated three times from the rigid residual's scatter.
//! Between the passes the second-order correction and the pin forces at the perturbed pose
//! ([`crate::model::second_order`]) are updated from the subset with the smallest BIC on all rows.
//! Model mismatch the full model cannot absorb shows up here as a higher floor, which makes the
//! selection more conservative.

use crate::DiagnoseError;
use crate::fit::{FitResult, Weights, difference_step, fit};
use crate::input::{Dataset, SkippedRow};
use crate::model::{
    Effect, RowModel, Sensitivity, Theta, clearance_dg_per_mm, combine, possible_sides, predict, prepare, second_order,
};
use serde::Serialize;
use shieldpose_kinematics::{ColumnSpec, Geometry};
use std::collections::BTreeMap;

/// Smallest height noise floor (mm): no reference resolves better, and a floor of zero would
/// turn round-off into "effects".
pub const MIN_SIGMA_H_MM: f64 = 0.02;
/// Smallest pitch noise floor (deg).
pub const MIN_SIGMA_PITCH_DEG: f64 = 0.002;

/// How far (in standard deviations of its row, the noise floor's scale re-estimated robustly
/// from the median absolute residual) a reference reading may lie off the model of all four
/// effects before it is left out as a misread ([`Diagnosis::misread_lines`]). Why so far: a
/// Gaussian reading gets there about once in 10^23; the model's own misfit (the load's spread
/// over the canopy, a link carrying nearly nothing) reached 6.3 at most on 132 of the twin's
/// blind datasets (seeds 1 and 3 precise, seed 1 field, and a contact changing per row by up to
/// 300 mm), while a survey's blunder (a wrong prism, a slipped digit) of 10-30 mm under a
/// 0.3 mm reference is 16 to 90 of them.
pub const MISREAD_SIGMAS: f64 = 10.0;
/// Largest share of the rows the misread screen may leave out (5 %, at least one row): beyond
/// that the far rows are not misreads but something the model lacks, and they are kept.
pub const MISREAD_MAX_SHARE: f64 = 0.05;

/// Thresholds of the selection.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SelectionRule {
    /// Multiple of the paired standard error an improvement must exceed (2).
    pub se_factor: f64,
    /// Fraction of the best withheld chi^2 an improvement must exceed (0.005).
    pub material_fraction: f64,
    /// Parameter correlation above which two effects are reported as confounded (0.95).
    pub correlation_limit: f64,
}

impl SelectionRule {
    /// The summed paired difference `D = sum_i diffs_i` of two models' withheld chi^2 (one minus
    /// the other, row by row) and the tolerance it is compared with, `max(z SE, f total)` of the
    /// module's rule, `total` the reference model's withheld chi^2 on those rows.
    pub fn paired_excess(&self, diffs: &[f64], total: f64) -> (f64, f64) {
        let n = diffs.len() as f64;
        let d: f64 = diffs.iter().sum();
        let md = d / n;
        let sd = (diffs.iter().map(|x| (x - md).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
        (d, (self.se_factor * sd * n.sqrt()).max(self.material_fraction * total))
    }
}

impl Default for SelectionRule {
    fn default() -> Self {
        SelectionRule { se_factor: 2.0, material_fraction: 0.005, correlation_limit: 0.95 }
    }
}

/// Options of [`diagnose`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Options {
    /// Number of contiguous withheld blocks (5).
    pub folds: usize,
    /// Fewest usable rows (30).
    pub min_rows: usize,
    /// The selection thresholds.
    pub rule: SelectionRule,
    /// Take the geometry file's shield weight as it is (a weighed shield): do not try the
    /// weights of [`SHIELD_WEIGHT_FACTORS`] ([`ShieldWeight`]). Off by default.
    pub keep_masses: bool,
}

impl Default for Options {
    fn default() -> Self {
        Options { folds: 5, min_rows: 30, rule: SelectionRule::default(), keep_masses: false }
    }
}

/// The shield weights the diagnosis tries beside the geometry file's, as factors of it: half and
/// twice ([`ShieldWeight`]). Why the shield's: the links' axial forces, and so which side of its
/// hole each pin sits on, follow the column forces, the shield's weight and its centre of gravity
/// and nothing else (the canopy's weight changes only the roof load the statics infer). At 3-4
/// MN of roof load the links carry a few hundred kN, of which a shield twice as heavy moves
/// 50-300 kN: where they are small the clearance's sign flips. The geometry file's masses are
/// plausible values, not weighed ones, and no pressure measures the shield's: a support lowered
/// from the roof shows its canopy's and shield's weights mixed (tried on 2026-12-15: reading
/// them from such rows moved the link forces further from the truth). Why these two: they span
/// a drawing's shield without or with its tail beam, plate, hoses and the links' share of their
/// own weight, and each weight tried costs a whole diagnosis. The diagnosis does not read the
/// weight (the withheld rows pin it no better than that); it checks whether the file's is far
/// enough off to change which side the pins take.
pub const SHIELD_WEIGHT_FACTORS: [f64; 2] = [0.5, 2.0];

/// The shield weight the diagnosis used, and how the others it tried fared.
///
/// Each weight of [`SHIELD_WEIGHT_FACTORS`] gets the whole diagnosis (fits, withheld blocks,
/// selection). Two diagnoses are compared on the rows both used by their verdicts' withheld
/// residuals, every row weighed by the uncertainty the first states for it (its noise floor at
/// the row's roof load, its pin-side spread), so both share one scale, and by the selection's
/// rule ([`SelectionRule`]: the paired difference must exceed twice its standard error and 0.5 %
/// of the total). Another weight is used only where its verdict has a clearance (the only effect
/// the shield's weight decides; the elastic links' share of it is a fraction of their
/// compliance's) and fits the withheld rows better than the file's by that rule on both
/// diagnoses' scales (each states other uncertainties for the rows whose pins it finds
/// unsure), the best of those if several. A weight under which the verdict gains or loses the
/// clearance and that fits the withheld rows as well ([`ShieldWeightTrial::as_good`]) is an
/// ambiguity the summary states: the verdict hangs on a weight no input measures, and weighing
/// the shield settles it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShieldWeight {
    /// The geometry file's shield weight (kN).
    pub configured_kn: f64,
    /// The shield weight the diagnosis used (kN).
    pub used_kn: f64,
    /// The used weight's withheld chi^2 less the file's, on the file's scale (0 where the file's
    /// is used).
    pub excess_chi2: f64,
    /// What an improvement over the file's weight must exceed.
    pub tolerance_chi2: f64,
    /// Every weight tried besides the one used (the file's among them where another is used).
    pub tried: Vec<ShieldWeightTrial>,
}

/// One shield weight tried ([`ShieldWeight`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShieldWeightTrial {
    /// Factor of the geometry file's weight.
    pub factor: f64,
    /// The weight (kN).
    pub shield_kn: f64,
    /// The verdict the diagnosis reached with it.
    pub verdict: Vec<&'static str>,
    /// Its withheld chi^2 less the used weight's, on the used weight's scale (negative: better).
    pub excess_chi2: f64,
    /// What a difference must exceed to count (positive).
    pub tolerance_chi2: f64,
    /// Whether its verdict has a clearance where the one used has none, or none where it has
    /// one, and it fits the withheld rows as well (`excess_chi2` below `tolerance_chi2`).
    pub as_good: bool,
}

/// The rigid model's residuals on all usable rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Baseline {
    /// RMS of measured minus rigid height (mm).
    pub rms_h_mm: f64,
    /// RMS of measured minus rigid pitch (deg).
    pub rms_pitch_deg: f64,
    /// Mean height residual (mm).
    pub mean_h_mm: f64,
    /// Mean pitch residual (deg).
    pub mean_pitch_deg: f64,
    /// Largest height residual magnitude (mm).
    pub max_abs_h_mm: f64,
    /// Largest pitch residual magnitude (deg).
    pub max_abs_pitch_deg: f64,
}

/// The noise floor estimated from the data: per row `sqrt(sigma^2 + (g R)^2)` with R the row's
/// roof load in MN ([`Weights`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NoiseFloor {
    /// Height, constant part (mm).
    pub sigma_h_mm: f64,
    /// Pitch, constant part (deg).
    pub sigma_pitch_deg: f64,
    /// Height, growth with the roof load (mm per MN).
    pub h_mm_per_mn: f64,
    /// Pitch, growth with the roof load (deg per MN).
    pub pitch_deg_per_mn: f64,
    /// How it was estimated.
    pub method: &'static str,
}

/// One step of adding the selected effects.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ShrinkStep {
    /// The effects in the model after this step.
    pub model: String,
    /// Withheld height RMS (mm).
    pub heldout_rms_h_mm: f64,
    /// Withheld pitch RMS (deg).
    pub heldout_rms_pitch_deg: f64,
}

/// Withheld error before and after the verdict's effects.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Shrink {
    /// Rigid model, withheld rows (mm).
    pub heldout_rms_h_mm_before: f64,
    /// With the verdict's effects, withheld rows (mm); on a row whose pins have more than one
    /// side in equilibrium, with the pins in the state the reference shows
    /// ([`crate::model::pin_states`]).
    pub heldout_rms_h_mm_after: f64,
    /// Rigid model, withheld rows (deg).
    pub heldout_rms_pitch_deg_before: f64,
    /// With the verdict's effects, withheld rows (deg), pin states as in `heldout_rms_h_mm_after`.
    pub heldout_rms_pitch_deg_after: f64,
    /// Adding the selected effects one at a time, best first.
    pub steps: Vec<ShrinkStep>,
    /// With the verdict's effects, over the withheld rows whose pins have exactly one side in
    /// equilibrium (height mm, pitch deg; [`crate::model::pin_equilibria`]): what is left where the
    /// inputs determine the pose. `None` when that is every row.
    pub heldout_rms_after_one_pin_equilibrium: Option<[f64; 2]>,
    /// With the verdict's effects over all withheld rows, every row's pins where the statics
    /// expect them ([`crate::model::expected_sign`]; height mm, pitch deg): the prediction from
    /// the inputs alone, on which the selection is scored. `None` where no row's pin state was
    /// read from the reference (then it is `heldout_rms_*_after`).
    pub heldout_rms_after_from_inputs: Option<[f64; 2]>,
}

/// One candidate effect in the result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EffectReport {
    /// `compression`, `clearance`, `elastic` or `sensor_offset`.
    pub name: &'static str,
    /// Whether it is in the verdict.
    pub selected: bool,
    /// Fitted physical parameters (from the verdict's fit if selected, else from the verdict's
    /// effects plus this one), by name with its unit suffix.
    pub params: BTreeMap<&'static str, f64>,
    /// 95 % confidence intervals of `params` (`null` bounds where unbounded).
    pub ci95: BTreeMap<&'static str, [Option<f64>; 2]>,
    /// Whether this data determines the effect apart from the others (no free parameter
    /// correlating above the limit with another effect's, and a well-conditioned fit, or every
    /// parameter held at its physical bound: the data rule the effect out).
    pub identifiable: bool,
    /// Whether its fit is physical: signs, and a bulk modulus no stiffer than a column's fluid
    /// could be ([`MAX_BULK_MODULUS_MPA`]).
    pub physical: bool,
    /// Names in `params` held at their physical bound of zero: left free, the fit would have
    /// made them negative (see [`crate::fit::fit`]); they have no interval.
    pub at_bound: Vec<&'static str>,
    /// Withheld height RMS with this effect alone (mm).
    pub heldout_rms_h_mm: f64,
    /// Withheld pitch RMS with this effect alone (deg).
    pub heldout_rms_pitch_deg: f64,
    /// Effects whose parameters correlate with this one's above the limit.
    pub confounded_with: Vec<&'static str>,
    /// `sensor_offset` of an input with several supports: each support's own offsets (then
    /// `params` holds their means). Empty otherwise, and left out of the JSON.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub by_support: Vec<SupportOffsets>,
}

/// One support's sensor offsets, fitted with the physical parameters that all supports share.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupportOffsets {
    /// The support's identifier (`-` for the rows without one).
    pub support: String,
    /// Front length sensor's offset (mm, reading minus true length).
    pub front_offset_mm: f64,
    /// Rear length sensor's offset (mm, reading minus true length).
    pub rear_offset_mm: f64,
    /// 95 % interval of `front_offset_mm` (`null` bounds without a covariance).
    pub front_ci95: [Option<f64>; 2],
    /// 95 % interval of `rear_offset_mm`.
    pub rear_ci95: [Option<f64>; 2],
}

/// Score of one subset on the withheld blocks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelScore {
    /// Effects, `+`-joined (`rigid` for none).
    pub model: String,
    /// Number of fitted parameters.
    pub n_params: usize,
    /// Total withheld weighted squared residual over the rows the selection weighs (all rows
    /// but those of the blocks left out of it, [`BlindBlock`]).
    pub heldout_chi2: f64,
    /// Withheld height RMS (mm), all rows.
    pub heldout_rms_h_mm: f64,
    /// Withheld pitch RMS (deg), all rows.
    pub heldout_rms_pitch_deg: f64,
    /// Excess withheld chi^2 over the best eligible subset (the rows of `heldout_chi2`).
    pub excess_chi2: f64,
    /// The tolerance it was compared with.
    pub tolerance_chi2: f64,
    /// Physical signs in its fit on all rows.
    pub eligible: bool,
    /// Condition number of its fit on all rows.
    pub condition: f64,
}

/// Two effects this data cannot tell apart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Ambiguity {
    /// The two effects.
    pub effects: [&'static str; 2],
    /// Why (correlation or equal withheld error).
    pub reason: String,
    /// What data would separate them.
    pub separate_by: &'static str,
}

/// An effect these rows cannot show at a typical size ([`unseen_effects`]): its signature, beyond
/// what constant sensor offsets explain, is below what the selection needs to name an effect.
/// Not naming it then says nothing about whether the support has it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Unseen {
    /// The effect.
    pub effect: &'static str,
    /// The typical size it was tried at, in words ([`TYPICAL_SIZES`]).
    pub typical: &'static str,
    /// Chi^2 (over all rows, in units of their noise floor) that the effect at that size adds
    /// beyond the best constant sensor offsets of each support.
    pub chi2_beyond_offsets: f64,
    /// The chi^2 an effect must add to be named ([`needed_chi2`]).
    pub needed_chi2: f64,
    /// Which rows would show it.
    pub shown_by: &'static str,
}

/// A withheld block whose rows lie beyond what the rows it was predicted from pin down: the
/// verdict's model, or the verdict with one more effect, fitted without the block, predicts the
/// block's rows with an uncertainty (from that fit's covariance) larger than their noise. Why:
/// the selection reads each model's error on rows it was not fitted to; on such a block that
/// error measures how far the models extrapolate, not how well they fit, and can name an effect
/// too many or too few. It happens where the rows are ordered by what shows an effect: a survey
/// that loads the support up over time puts every row off the roof into its first block, and the
/// fits of the others, all under load, can hardly tell a clearance from sensor offsets.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlindBlock {
    /// The block, 1 to `folds`, in the order of `block_order`.
    pub block: usize,
    /// Its rows.
    pub rows: usize,
    /// The first and last input line among its rows.
    pub lines: [usize; 2],
    /// The earliest and latest `t_s` among its rows, where all have one.
    pub t_s: Option<[f64; 2]>,
    /// The model of the largest prediction uncertainty there: the verdict's, or the verdict
    /// with one more effect (the models the selection weighs against it). A block left out of
    /// the selection by the first reading's verdict may read below 1 under the final one.
    pub model: String,
    /// RMS over the block's rows and both channels of that model's prediction uncertainty
    /// (one standard deviation, from its fit without the block) over the rows' noise floor;
    /// infinite where that fit's covariance does not exist.
    pub spread_over_noise: f64,
    /// Whether the block's rows were left out of the selection: done once, for the blocks beyond
    /// the verdict read on all blocks, where the others are at least half; the verdict is then
    /// the one the other blocks' withheld rows give.
    pub left_out_of_selection: bool,
}

/// An effect the verdict leaves out that the withheld rows do not rule out, and on which the
/// verdict's parameters hang: the verdict with it explains the withheld rows as well as the
/// verdict does (within the selection's tolerance), so the fewest-effects rule leaves it out, but
/// its fit reads some of the verdict's parameters outside their 95 % intervals, by more than
/// [`MATERIAL_SHIFT`] of their values (0.1 mm for an offset). Those intervals
/// assume the verdict's model; the data fix such a parameter only to the span between the two
/// readings. Where the effect is small and its signature near another's (a small elastic part
/// beside a small clearance under a 2 mm reference), leaving it out biases the other effect's
/// parameter, and this says by how much.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct NotRuledOut {
    /// The effect left out.
    pub effect: &'static str,
    /// The verdict with it (`clearance+elastic`).
    pub model: String,
    /// Its withheld chi^2.
    pub heldout_chi2: f64,
    /// The verdict's withheld chi^2.
    pub verdict_heldout_chi2: f64,
    /// How much lower than the verdict's the best withheld chi^2 would have to be to displace it
    /// (the verdict's [`ModelScore::tolerance_chi2`]).
    pub tolerance_chi2: f64,
    /// The verdict's parameters it reads outside their intervals.
    pub shifts: Vec<ParamShift>,
}

/// One parameter of the verdict as the verdict's fit and a not-ruled-out model's fit read it
/// ([`NotRuledOut`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ParamShift {
    /// The parameter's name in [`EffectReport::params`].
    pub name: &'static str,
    /// The verdict's value.
    pub verdict: f64,
    /// The verdict's 95 % interval.
    pub ci95: [f64; 2],
    /// The value with the left-out effect.
    pub with_effect: f64,
}

/// Least change of a parameter that [`Diagnosis::not_ruled_out`] reports beside leaving its
/// interval: 5 % of its value, 0.1 mm of a sensor offset (a fifth of the 0.5 mm that matters for
/// correcting a sensor). Smaller shifts change no reading an engineer acts on: on precise data
/// a bulk modulus known to 0.1 % moves out of its interval by 0.4-1.8 % under another model
/// that fits as well, where the shift worth saying was a clearance read 23 % high.
pub const MATERIAL_SHIFT: f64 = 0.05;
/// Least change (mm) of a sensor offset that [`Diagnosis::not_ruled_out`] reports.
pub const MATERIAL_OFFSET_SHIFT_MM: f64 = 0.1;

/// Whether the change of parameter `name` from `verdict` to `with_effect` is material
/// ([`MATERIAL_SHIFT`], [`MATERIAL_OFFSET_SHIFT_MM`]).
fn material_shift(name: &str, verdict: f64, with_effect: f64) -> bool {
    let change = (with_effect - verdict).abs();
    if name.ends_with("_offset_mm") {
        change > MATERIAL_OFFSET_SHIFT_MM
    } else {
        change > MATERIAL_SHIFT * verdict.abs()
    }
}

/// [`Diagnosis::not_ruled_out`]: for each effect outside `chosen` whose addition is among the
/// subsets `as_good` as the best, the chosen effects' parameters that its fit on all rows reads
/// outside their 95 % intervals in the chosen fit and by a material amount ([`material_shift`];
/// an alternative that moves none is not listed).
fn not_ruled_out(
    cols: &ColumnSpec,
    chosen: u8,
    as_good: &[u8],
    full_fits: &[FitResult],
    models: &[ModelScore],
) -> Vec<NotRuledOut> {
    // The verdict's own parameters and intervals, read once for every alternative.
    let verdict_params: Vec<(Effect, Params)> =
        Effect::in_mask(chosen).map(|e| (e, physical_params(cols, e, &full_fits[chosen as usize]))).collect();
    let mut out = Vec::new();
    for extra in Effect::ALL.into_iter().filter(|e| chosen & e.bit() == 0) {
        let alt = chosen | extra.bit();
        if !as_good.contains(&alt) {
            continue;
        }
        let mut shifts = Vec::new();
        for (e, (v0, ci)) in &verdict_params {
            let (v1, _) = physical_params(cols, *e, &full_fits[alt as usize]);
            for (name, &verdict) in v0 {
                let (Some([Some(lo), Some(hi)]), Some(&with_effect)) = (ci.get(name), v1.get(name)) else { continue };
                if with_effect.is_finite()
                    && !(*lo..=*hi).contains(&with_effect)
                    && material_shift(name, verdict, with_effect)
                {
                    shifts.push(ParamShift { name, verdict, ci95: [*lo, *hi], with_effect });
                }
            }
        }
        if !shifts.is_empty() {
            out.push(NotRuledOut {
                effect: extra.name(),
                model: Effect::mask_label(alt),
                heldout_chi2: models[alt as usize].heldout_chi2,
                verdict_heldout_chi2: models[chosen as usize].heldout_chi2,
                tolerance_chi2: models[chosen as usize].tolerance_chi2,
                shifts,
            });
        }
    }
    out
}

/// Residual statistics of a group of rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroupStats {
    /// Rows in it.
    pub n: usize,
    /// Mean rigid height residual (mm).
    pub mean_h_mm: f64,
    /// RMS rigid height residual (mm).
    pub rms_h_mm: f64,
    /// Mean rigid pitch residual (deg).
    pub mean_pitch_deg: f64,
    /// RMS rigid pitch residual (deg).
    pub rms_pitch_deg: f64,
    /// RMS withheld height residual with the verdict (mm).
    pub after_rms_h_mm: f64,
    /// RMS withheld pitch residual with the verdict (deg).
    pub after_rms_pitch_deg: f64,
}

impl GroupStats {
    fn of<'a>(rows: impl Iterator<Item = &'a RowPoint> + Clone) -> Self {
        let n = rows.clone().count();
        let m = n.max(1) as f64;
        let f = |g: &dyn Fn(&RowPoint) -> f64| rows.clone().map(g).sum::<f64>() / m;
        GroupStats {
            n,
            mean_h_mm: f(&|p| p.before[0]),
            rms_h_mm: f(&|p| p.before[0].powi(2)).sqrt(),
            mean_pitch_deg: f(&|p| p.before[1]),
            rms_pitch_deg: f(&|p| p.before[1].powi(2)).sqrt(),
            after_rms_h_mm: f(&|p| p.after[0].powi(2)).sqrt(),
            after_rms_pitch_deg: f(&|p| p.after[1].powi(2)).sqrt(),
        }
    }
}

/// Residual statistics in one band of the workspace.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Band {
    /// Lower edge of the band.
    pub lo: f64,
    /// Upper edge.
    pub hi: f64,
    /// The band's rows.
    #[serde(flatten)]
    pub rows: GroupStats,
}

/// Residual statistics of one support's rows.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupportStats {
    /// The support's identifier (the input's `support` column).
    pub support: String,
    /// Its rows.
    #[serde(flatten)]
    pub rows: GroupStats,
}

/// Where the rigid model fails: by channel, by band of height, load and load position, and by
/// support.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Where {
    /// Overall statistics by channel (height mm, pitch deg): mean, RMS, share of the
    /// weighted squared residual.
    pub channels: BTreeMap<&'static str, ChannelStats>,
    /// Quartile bands of the rigid height (mm).
    pub height_mm: Vec<Band>,
    /// Quartile bands of the roof load (kN) from the statics.
    pub roof_load_kn: Vec<Band>,
    /// Quartile bands of where the roof load acts, from the canopy tip (mm), over the rows whose
    /// load the statics place ([`RowPoint::load_from_tip_mm`]).
    pub load_from_tip_mm: Vec<Band>,
    /// The rows whose load the statics do not place: off the roof, or loaded too lightly for its
    /// position to mean anything (`n` = 0 where there are none).
    pub load_not_placed: GroupStats,
    /// Each support's rows, where the input has more than one support (in order of first
    /// appearance): one whose sensors or pins differ from the others' stands out after the
    /// correction.
    pub by_support: Vec<SupportStats>,
}

/// One channel's residual.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelStats {
    /// Mean residual.
    pub mean: f64,
    /// RMS residual.
    pub rms: f64,
    /// RMS in units of the noise floor.
    pub rms_over_noise: f64,
}

/// Per-row data for the plots.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RowPoint {
    /// Input line.
    pub line: usize,
    /// The row's support identifier, when the input has one.
    pub support: Option<String>,
    /// Rigid height (mm).
    pub height_mm: f64,
    /// Roof load (kN).
    pub roof_load_kn: f64,
    /// Load position from the tip (mm), where the statics place the load well
    /// ([`crate::model::RowModel::placed_load_from_tip_mm`]; `None` off the roof).
    pub load_from_tip_mm: Option<f64>,
    /// Link axial forces (rear A-C, front B-D; kN, compression positive) at the pose the fits
    /// use, and their expected signs ([`crate::model::expected_sign`]): which way the links' pins
    /// sit in their clearance, unsure where a force is within its uncertainty of zero.
    pub link_kn: [f64; 2],
    /// See `link_kn`.
    pub link_sign: [f64; 2],
    /// How many sides of their holes the links' pins have in equilibrium under the verdict's
    /// clearance ([`crate::model::pin_equilibria`]; 1 without clearance).
    pub pin_equilibria: u8,
    /// Half the spread of (height mm, pitch deg) over the poses of those sides under the
    /// verdict ([`crate::model::pin_side_spread`]): how uncertain this row's pose is whatever the
    /// model's parameters; zero where one side is the equilibrium.
    pub pin_spread: [f64; 2],
    /// Rigid residual (mm, deg).
    pub before: [f64; 2],
    /// Withheld residual with the verdict (mm, deg), the pins in the state the reference shows
    /// where more than one side is in equilibrium ([`crate::model::pin_states`]).
    pub after: [f64; 2],
    /// The same with the pins where the statics expect them: the prediction from the inputs
    /// alone ([`Shrink::heldout_rms_after_from_inputs`]). Equal to `after` where one side is the
    /// equilibrium.
    pub after_from_inputs: [f64; 2],
    /// Withheld residual with each effect alone, in [`Effect::ALL`] order.
    pub per_effect: [[f64; 2]; 4],
}

/// The diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    /// Selected effects (empty: the rigid model fits within noise).
    pub verdict: Vec<&'static str>,
    /// Rows used.
    pub rows_used: usize,
    /// The `support` identifiers of the input's rows, in order of first appearance (empty
    /// without a `support` column). More than one: the rows of several supports were diagnosed
    /// together as one type of support, with one value of each physical parameter and each
    /// support's own sensor offsets ([`EffectReport::by_support`]) and roof contact, which the
    /// summary says;
    /// [`crate::Dataset::only_support`] picks one.
    pub supports: Vec<String>,
    /// Rows skipped, with line numbers and reasons.
    pub skipped: Vec<SkippedRow>,
    /// Rigid residuals.
    pub baseline: Baseline,
    /// Estimated noise floor.
    pub noise: NoiseFloor,
    /// Withheld error before and after.
    pub shrink: Shrink,
    /// Every candidate effect.
    pub effects: Vec<EffectReport>,
    /// Every subset's withheld score.
    pub models: Vec<ModelScore>,
    /// Effects this data cannot tell apart.
    pub ambiguities: Vec<Ambiguity>,
    /// Effects left out of the verdict that the withheld rows do not rule out and that would read
    /// the verdict's parameters outside their intervals ([`NotRuledOut`]).
    pub not_ruled_out: Vec<NotRuledOut>,
    /// Effects these rows cannot show at a typical size, whatever the support has ([`Unseen`]).
    pub unseen: Vec<Unseen>,
    /// Withheld blocks predicted by extrapolation ([`BlindBlock`]).
    pub blind_blocks: Vec<BlindBlock>,
    /// Where the residual lies.
    #[serde(rename = "where")]
    pub where_: Where,
    /// Number of withheld blocks.
    pub folds: usize,
    /// The order the blocks were cut in (`blocks`): `"t_s"` where every row of every support
    /// has a time, `"file"` where none has, `"t_s where a support's rows all have it, else file"`
    /// between.
    pub block_order: &'static str,
    /// Thresholds used.
    pub rule: SelectionRule,
    /// Input lines of the rows whose links carry so little that their pins have more than one
    /// side in equilibrium under the verdict's clearance, or none ([`crate::model::pin_equilibria`]):
    /// their heights are uncertain by the jump between those poses, whatever the model. Empty
    /// without clearance.
    pub indeterminate_pin_lines: Vec<usize>,
    /// Those of `indeterminate_pin_lines` whose reference puts the pins on a side other than
    /// the one the statics expect ([`crate::model::pin_states`]): where the support's loading
    /// history, or masses other than the geometry file's, put them.
    pub pin_sides_against_statics_lines: Vec<usize>,
    /// Input lines left out as misreads of the reference: more than [`MISREAD_SIGMAS`] off the
    /// model of all four effects fitted to all rows (their reasons are in `skipped`); a row of
    /// `indeterminate_pin_lines`' kind from the nearest of the poses its pins allow. None when
    /// more than [`MISREAD_MAX_SHARE`] of the rows are that far off.
    pub misread_lines: Vec<usize>,
    /// The shield weight used and the others tried ([`ShieldWeight`]); `None` with
    /// [`Options::keep_masses`].
    pub shield_weight: Option<ShieldWeight>,
    /// Per-row data for the plots (not in the JSON).
    #[serde(skip)]
    pub points: Vec<RowPoint>,
}

/// Runs the diagnosis of `data` against the rigid model of `g`. Rows whose reference reading
/// lies far off every model (see [`MISREAD_SIGMAS`]) are left out as misreads, and the diagnosis
/// is made again without them.
///
/// # Errors
/// [`DiagnoseError::TooFewRows`] when fewer than `opts.min_rows` rows parse and solve;
/// [`DiagnoseError::Sensitivity`] when the geometry cannot be perturbed.
pub fn diagnose(g: &Geometry, data: &Dataset, opts: &Options) -> Result<Diagnosis, DiagnoseError> {
    if opts.keep_masses {
        return diagnose_masses(g, data, opts);
    }
    let scaled = |f: f64| {
        let mut p = *g.params();
        p.masses.shield_kg *= f;
        Geometry::new(p).ok()
    };
    // The other weights on threads beside the file's (each diagnosis is single-threaded).
    let (base, others) = std::thread::scope(|s| {
        let handles: Vec<_> = SHIELD_WEIGHT_FACTORS
            .iter()
            .map(|&f| s.spawn(move || (f, scaled(f).and_then(|gf| diagnose_masses(&gf, data, opts).ok()))))
            .collect();
        let base = diagnose_masses(g, data, opts);
        // A weight whose diagnosis panicked (its message is on stderr) is one not tried.
        let others: Vec<(f64, Option<Diagnosis>)> =
            handles.into_iter().zip(SHIELD_WEIGHT_FACTORS).map(|(h, f)| h.join().unwrap_or((f, None))).collect();
        (base, others)
    });
    let base = base?;
    let m = &g.params().masses;
    let configured_kn = m.shield_kg * m.gravity_mps2 * 1e-3;
    // The weight used: the file's, unless another's verdict has a clearance and fits the
    // withheld rows better than the file's by the selection's rule (the best such).
    let mut runs: Vec<(f64, Diagnosis)> = vec![(1.0, base)];
    runs.extend(others.into_iter().filter_map(|(f, d)| d.map(|d| (f, d))));
    let (mut chosen, mut excess_chi2, mut tolerance_chi2) = (0, 0.0, 0.0);
    for k in 1..runs.len() {
        let d = &runs[k].1;
        let (excess, tol) = withheld_excess(&runs[0].1, d, &opts.rule);
        if has_clearance(&d.verdict) && excess < -tol && excess < excess_chi2 {
            // Better on the file's weight's scale and, the other way round, on its own.
            let (back, back_tol) = withheld_excess(d, &runs[0].1, &opts.rule);
            if back > back_tol {
                (chosen, excess_chi2, tolerance_chi2) = (k, excess, tol);
            }
        }
    }
    let (factor, mut d) = runs.remove(chosen);
    let tried = runs
        .iter()
        .map(|(f, o)| {
            let (excess, tol) = withheld_excess(&d, o, &opts.rule);
            ShieldWeightTrial {
                factor: *f,
                shield_kn: f * configured_kn,
                verdict: o.verdict.clone(),
                excess_chi2: excess,
                tolerance_chi2: tol,
                as_good: has_clearance(&o.verdict) != has_clearance(&d.verdict) && excess < tol,
            }
        })
        .collect();
    d.shield_weight =
        Some(ShieldWeight { configured_kn, used_kn: factor * configured_kn, excess_chi2, tolerance_chi2, tried });
    Ok(d)
}

/// Whether `verdict` names the clearance.
fn has_clearance(verdict: &[&'static str]) -> bool {
    verdict.contains(&Effect::Clearance.name())
}

/// The withheld chi^2 of `other`'s verdict minus `base`'s over the rows both used, each row
/// weighed by `base`'s noise floor at its roof load and its pin-side spread, and the tolerance
/// an improvement must exceed under `rule` ([`ShieldWeight`]).
fn withheld_excess(base: &Diagnosis, other: &Diagnosis, rule: &SelectionRule) -> (f64, f64) {
    let at: BTreeMap<usize, &RowPoint> = other.points.iter().map(|p| (p.line, p)).collect();
    let nf = &base.noise;
    let w = Weights {
        sigma_h_mm: nf.sigma_h_mm,
        sigma_pitch_deg: nf.sigma_pitch_deg,
        h_mm_per_mn: nf.h_mm_per_mn,
        pitch_deg_per_mn: nf.pitch_deg_per_mn,
    };
    let mut diffs = Vec::with_capacity(base.points.len());
    let mut total = 0.0;
    for p in &base.points {
        let Some(q) = at.get(&p.line) else { continue };
        let [sh, sp] = w.sigma_at(p.roof_load_kn.max(0.0) * 1e-3, p.pin_spread);
        let chi2 = |a: [f64; 2]| (a[0] / sh).powi(2) + (a[1] / sp).powi(2);
        let c = chi2(p.after_from_inputs);
        total += c;
        diffs.push(chi2(q.after_from_inputs) - c);
    }
    if diffs.len() < 2 {
        return (0.0, f64::INFINITY);
    }
    rule.paired_excess(&diffs, total)
}

/// The pin side the reference shows on a row whose pins have more than one side in
/// equilibrium under the verdict's fit ([`crate::model::pin_equilibria`]). Which of those sides
/// the pins took depends on how the support was loaded, which no input records: the prediction
/// from the inputs alone puts them where the statics expect them
/// ([`crate::model::expected_sign`]), and its error on such a row is up to the jump between the
/// sides' poses, 3-8 mm on the paper's support, whatever the model. The row's reference tells
/// the sides apart where that jump is well above its noise, so the verdict's residual is also
/// taken with the pins in the state it shows: the most probable of the states the pins could be
/// in ([`crate::model::pin_states`]: the four sides, and a slack link's pins at rest between
/// them) given the reading, each state's prior from the statics, its likelihood the reference's
/// noise at the row's load about that state's pose under the withheld block's own fit. One of
/// at most eight discrete states per row, and only where the statics leave it open: not a fit
/// to the row. The selection never sees it; it scores every model on the inputs alone.
#[derive(Debug, Clone, Copy, PartialEq)]
struct PinSideRead {
    /// Withheld residual (mm, deg) with the pins on the side read.
    residual: [f64; 2],
    /// Whether a link's pins sit on the side opposite the one the statics expect (a slack
    /// link's pins, between the sides, do not count).
    against_statics: bool,
}

/// [`PinSideRead`] of row `r` under the withheld block's fit `th`, from its withheld residual
/// `resid` with the pins where the statics expect them. `None` without clearance in `th` or
/// where the pose with the pins where the statics expect them does not assemble.
fn read_pin_side(g: &Geometry, r: &RowModel, th: &Theta, resid: [f64; 2], w: Weights) -> Option<PinSideRead> {
    let sides = crate::model::pin_states(g, r, th);
    if sides.is_empty() {
        return None;
    }
    let expected = crate::model::exact_delta(g, r, th)?;
    let [sh, sp] = w.sigma_at(r.roof_load_n.max(0.0) * 1e-6, [0.0; 2]);
    let statics_side = r.link_sign.map(|s| if s >= 0.0 { 1.0 } else { -1.0 });
    sides
        .iter()
        .map(|(side, prior)| {
            let res = [resid[0] + expected[0] - side.delta[0], resid[1] + expected[1] - side.delta[1]];
            let score = (res[0] / sh).powi(2) + (res[1] / sp).powi(2) - 2.0 * prior.max(1e-12).ln();
            (score, PinSideRead { residual: res, against_statics: (0..2).any(|k| side.sign[k] == -statics_side[k]) })
        })
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, read)| read)
}

/// [`diagnose`] with the masses of `g` as they are.
fn diagnose_masses(g: &Geometry, data: &Dataset, opts: &Options) -> Result<Diagnosis, DiagnoseError> {
    match diagnose_once(g, data, opts, true)? {
        Pass::Done(d) => Ok(*d),
        Pass::Misreads(misreads) => {
            let lines: Vec<usize> = misreads.iter().map(|m| m.line).collect();
            let mut rest = Dataset {
                rows: data.rows.iter().filter(|r| !lines.contains(&r.line)).cloned().collect(),
                skipped: data.skipped.clone(),
            };
            rest.skipped.extend(misreads);
            let Pass::Done(mut d) = diagnose_once(g, &rest, opts, false)? else {
                unreachable!("the second pass does not screen")
            };
            d.misread_lines = lines;
            Ok(*d)
        }
    }
}

/// The outcome of [`diagnose_once`]: the diagnosis, or the rows to leave out as misreads first.
enum Pass {
    Done(Box<Diagnosis>),
    Misreads(Vec<SkippedRow>),
}

/// Rows of `rows` more than [`MISREAD_SIGMAS`] off the full model `th` (weights `w`), as skipped
/// rows with their reasons: empty when there are more than [`MISREAD_MAX_SHARE`] of them. A row
/// whose pins have more than one side in equilibrium ([`crate::model::pin_equilibria`]; all four
/// where none closes) is measured from the nearest of the poses those sides give: the jump
/// between them is the clearance's, not a misread. Without clearance in `th` every side is the
/// same pose.
fn misreads(g: &Geometry, data: &Dataset, rows: &[RowModel], th: &Theta, w: Weights) -> Vec<SkippedRow> {
    let cols = g.columns();
    // Each row's residuals (height, pitch) from each pose the model allows it.
    let off: Vec<Vec<[f64; 2]>> = rows
        .iter()
        .map(|r| {
            let at = |q: &RowModel| {
                let d = predict(cols, q, th);
                [r.resid[0] - d[0], r.resid[1] - d[1]]
            };
            // The other sides the pins could sit on, where the statics fix none.
            let sides: Vec<[f64; 2]> = match possible_sides(g, r, th) {
                (1, _) => Vec::new(),
                (_, sides) => sides.into_iter().map(|p| p.sign).filter(|s| *s != r.link_sign).collect(),
            };
            std::iter::once(at(r)).chain(sides.into_iter().map(|s| at(&RowModel { link_sign: s, ..*r }))).collect()
        })
        .collect();
    let sigma: Vec<[f64; 2]> = rows.iter().map(|r| w.sigma(r)).collect();
    // The noise floor's scale, robustly: the median |z| of a normal sample is 0.6745 (from the
    // model's own pose of each row).
    let scale = |k: usize| {
        let mut a: Vec<f64> = off.iter().zip(&sigma).map(|(e, s)| (e[0][k] / s[k]).abs()).collect();
        a.sort_by(f64::total_cmp);
        (a[a.len() / 2] / 0.674_49).max(f64::MIN_POSITIVE)
    };
    let sc = [scale(0), scale(1)];
    let z = |e: &[f64; 2], s: &[f64; 2]| (e[0] / (s[0] * sc[0])).abs().max((e[1] / (s[1] * sc[1])).abs());
    let mut out = Vec::new();
    for ((r, e), s) in rows.iter().zip(&off).zip(&sigma) {
        let Some(near) = e.iter().min_by(|a, b| z(a, s).total_cmp(&z(b, s))) else { continue };
        let zn = z(near, s);
        if zn > MISREAD_SIGMAS {
            let o = &data.rows[r.index];
            out.push(SkippedRow {
                line: o.line,
                reason: format!(
                    "the reference reads {:+.2} mm, {:+.3} deg off the model of all four effects ({zn:.0} sigma): left out as a misread",
                    near[0], near[1]
                ),
                support: o.support.clone(),
            });
        }
    }
    let cap = ((MISREAD_MAX_SHARE * rows.len() as f64).floor() as usize).max(1);
    if out.len() > cap {
        out.clear();
    }
    out
}

fn diagnose_once(g: &Geometry, data: &Dataset, opts: &Options, screen: bool) -> Result<Pass, DiagnoseError> {
    let sens = Sensitivity::new(g)?;
    let (mut rows, bad) = prepare(g, &sens, &data.rows);
    let mut skipped = data.skipped.clone();
    for (i, why) in bad {
        skipped.push(SkippedRow { line: data.rows[i].line, reason: why, support: data.rows[i].support.clone() });
    }
    skipped.sort_by_key(|s| s.line);
    let needed = opts.min_rows.max(2 * opts.folds.max(2));
    if rows.len() < needed {
        return Err(DiagnoseError::TooFewRows { usable: rows.len(), needed, skipped: skipped.len() });
    }
    let cols = *g.columns();
    let n = rows.len();
    let group_labels = support_groups(data, &mut rows);
    let groups = group_labels.len();

    // Baseline.
    let rms = |f: &dyn Fn(&RowModel) -> f64| (rows.iter().map(|r| f(r).powi(2)).sum::<f64>() / n as f64).sqrt();
    let mean = |f: &dyn Fn(&RowModel) -> f64| rows.iter().map(f).sum::<f64>() / n as f64;
    let baseline = Baseline {
        rms_h_mm: rms(&|r| r.resid_rigid[0]),
        rms_pitch_deg: rms(&|r| r.resid_rigid[1]),
        mean_h_mm: mean(&|r| r.resid_rigid[0]),
        mean_pitch_deg: mean(&|r| r.resid_rigid[1]),
        max_abs_h_mm: rows.iter().map(|r| r.resid_rigid[0].abs()).fold(0.0, f64::max),
        max_abs_pitch_deg: rows.iter().map(|r| r.resid_rigid[1].abs()).fold(0.0, f64::max),
    };

    // Noise floor: scatter of the full model on all rows, weights iterated.
    let mut w = Weights::uniform(baseline.rms_h_mm.max(1e-4), baseline.rms_pitch_deg.max(1e-5));
    const FULL: u8 = 0b1111;
    for pass in 0..3 {
        let all: Vec<&RowModel> = rows.iter().collect();
        // The last pass needs the full model only; the others pick the second order's base too.
        let masks = if pass < 2 { 0..16u8 } else { FULL..FULL + 1 };
        let fits: Vec<FitResult> = masks.map(|m| fit(&cols, &all, m, w, groups)).collect();
        let full = fits.iter().find(|f| f.mask == FULL).expect("the full model is fitted in every pass");
        // The reference's noise from the rows whose pins have one side to sit on (a row with more
        // carries the uncertainty of its side besides, `RowModel::pin_spread`), unless those
        // are fewer than half.
        let one_side = |r: &&RowModel| r.pin_spread == [0.0; 2];
        let use_all = 2 * rows.iter().filter(one_side).count() < n;
        let scored: Vec<&RowModel> = rows.iter().filter(|r| use_all || one_side(r)).collect();
        let load2: Vec<f64> = scored.iter().map(|r| (r.roof_load_n.max(0.0) * 1e-6).powi(2)).collect();
        let mut e2 = [Vec::with_capacity(n), Vec::with_capacity(n)];
        for r in &scored {
            let d = predict(&cols, r, &full.theta);
            e2[0].push((r.resid[0] - d[0]).powi(2));
            e2[1].push((r.resid[1] - d[1]).powi(2));
        }
        // Degrees of freedom: half the full model's parameters per channel.
        let m = scored.len() as f64;
        let dof_scale = m / (m - 0.5 * full.theta.len() as f64).max(1.0);
        let (sh, gh) = variance_model(&e2[0], &load2, dof_scale, MIN_SIGMA_H_MM);
        let (sp, gp) = variance_model(&e2[1], &load2, dof_scale, MIN_SIGMA_PITCH_DEG);
        w = Weights { sigma_h_mm: sh, sigma_pitch_deg: sp, h_mm_per_mn: gh, pitch_deg_per_mn: gp };
        if pass < 2 {
            // Second-order correction and self-consistent forces from a well-determined model:
            // the eligible, well-conditioned subset with the smallest BIC on all rows (the full
            // model may be degenerate on this data, with huge cancelling parameters).
            let m = (2 * n) as f64;
            let bic = |f: &FitResult| f.sse + f.active.len() as f64 * m.ln();
            let base = fits
                .iter()
                .filter(|f| physical(&cols, f) && f.condition < 1e8)
                .min_by(|a, b| bic(a).total_cmp(&bic(b)))
                .map_or_else(|| Theta::zeros(groups), |f| f.theta.clone());
            second_order(g, &mut rows, &base);
        }
    }
    let noise = NoiseFloor {
        sigma_h_mm: w.sigma_h_mm,
        sigma_pitch_deg: w.sigma_pitch_deg,
        h_mm_per_mn: w.h_mm_per_mn,
        pitch_deg_per_mn: w.pitch_deg_per_mn,
        method: "residual scatter of all four effects fitted to all rows, constant plus a part growing with the roof load",
    };

    let all: Vec<&RowModel> = rows.iter().collect();
    // Fits of every subset on all rows (eligibility, parameters, correlations).
    let full_fits: Vec<FitResult> = (0..16u8).map(|m| fit(&cols, &all, m, w, groups)).collect();
    if screen {
        let m = misreads(g, data, &rows, &full_fits[FULL as usize].theta, w);
        if !m.is_empty() {
            return Ok(Pass::Misreads(m));
        }
    }

    // Withheld blocks.
    let k = opts.folds.max(2);
    let (fold, block_order) = blocks(data, &rows, groups, k);
    // Each block's rows.
    let members: Vec<Vec<usize>> = (0..k).map(|b| (0..n).filter(|&i| fold[i] == b).collect()).collect();
    let mut heldout = vec![vec![[0.0f64; 2]; n]; 16];
    let mut fold_fits: Vec<Vec<FitResult>> = Vec::with_capacity(k);
    for (block, inside) in members.iter().enumerate() {
        let train: Vec<&RowModel> = rows.iter().zip(&fold).filter(|(_, b)| **b != block).map(|(r, _)| r).collect();
        let mut fits = Vec::with_capacity(16);
        for (m, out) in heldout.iter_mut().enumerate() {
            let f = fit(&cols, &train, m as u8, w, groups);
            for &i in inside {
                // The rigid model's residual is the raw one; the others carry the correction.
                out[i] = if m == 0 {
                    rows[i].resid_rigid
                } else {
                    let d = predict(&cols, &rows[i], &f.theta);
                    [rows[i].resid[0] - d[0], rows[i].resid[1] - d[1]]
                };
            }
            fits.push(f);
        }
        fold_fits.push(fits);
    }
    let sigmas: Vec<[f64; 2]> = rows.iter().map(|r| w.sigma(r)).collect();
    let chi2 = |m: usize, i: usize| {
        let r = heldout[m][i];
        (r[0] / sigmas[i][0]).powi(2) + (r[1] / sigmas[i][1]).powi(2)
    };
    let eligible: Vec<bool> = full_fits.iter().map(|f| physical(&cols, f)).collect();
    // The selection over the withheld rows `scored`: each model's chi^2 on them, its excess over
    // the best's with the tolerance, and the chosen subset.
    let select = |scored: &[usize]| {
        let total: Vec<f64> = (0..16).map(|m| scored.iter().map(|&i| chi2(m, i)).sum()).collect();
        let best = (0..16).filter(|&m| eligible[m]).min_by(|&a, &b| total[a].total_cmp(&total[b])).unwrap_or(0);
        let mut models = Vec::with_capacity(16);
        let mut as_good = Vec::new();
        for m in 0..16 {
            let diffs: Vec<f64> = scored.iter().map(|&i| chi2(m, i) - chi2(best, i)).collect();
            let (d, tol) = opts.rule.paired_excess(&diffs, total[best]);
            if eligible[m] && d <= tol {
                as_good.push(m as u8);
            }
            let (rh, rp) = heldout_rms(&heldout[m]);
            models.push(ModelScore {
                model: Effect::mask_label(m as u8),
                n_params: crate::fit::active_indices(m as u8, groups).len(),
                heldout_chi2: total[m],
                heldout_rms_h_mm: rh,
                heldout_rms_pitch_deg: rp,
                excess_chi2: d,
                tolerance_chi2: tol,
                eligible: eligible[m],
                condition: full_fits[m].condition,
            });
        }
        // Fewest effects first; among those the lowest withheld error, not the fewest parameters:
        // tried on 2026-12-15, that read 3 more of 40 precise twin datasets without unloaded rows
        // right (a clearance an offset explains as well) but 4 of 120 field datasets of the
        // diagnosis's own generator wrong (elastic, four parameters, lost its ties to clearance).
        let chosen = as_good
            .iter()
            .copied()
            .min_by(|a, b| a.count_ones().cmp(&b.count_ones()).then(total[*a as usize].total_cmp(&total[*b as usize])))
            .unwrap_or(0);
        (total, models, as_good, chosen)
    };
    let every_row: Vec<usize> = (0..n).collect();
    let (mut total, mut models, mut as_good, mut chosen) = select(&every_row);
    // Blocks that the chosen model, or it with one more effect, could only extrapolate to
    // (`BlindBlock`) are left out of the selection once, where the others are at least half
    // the blocks: their withheld errors measure the extrapolation, not the fit. Each block's
    // largest prediction spread among those models: (block, model, spread).
    let spreads = |chosen: u8| -> Vec<(usize, u8, f64)> {
        let candidates: Vec<u8> = std::iter::once(chosen)
            .chain(Effect::ALL.into_iter().map(|e| chosen | e.bit()).filter(|&m| m != chosen && eligible[m as usize]))
            .collect();
        (0..k)
            .filter_map(|b| {
                candidates
                    .iter()
                    .map(|&m| (b, m, prediction_spread(&cols, &fold_fits[b][m as usize], &rows, &sigmas, &members[b])))
                    .max_by(|x, y| x.2.total_cmp(&y.2))
            })
            .collect()
    };
    let mut blind = spreads(chosen);
    let beyond: Vec<usize> = blind.iter().filter(|x| x.2 > 1.0).map(|x| x.0).collect();
    let left_out: Vec<usize> = if !beyond.is_empty() && 2 * (k - beyond.len()) >= k { beyond } else { Vec::new() };
    if !left_out.is_empty() {
        let scored: Vec<usize> = (0..n).filter(|&i| !left_out.contains(&fold[i])).collect();
        (total, models, as_good, chosen) = select(&scored);
        blind = spreads(chosen);
    }
    // Reported: the blocks left out and those beyond the final verdict's models, with the
    // spreads of those models.
    blind.retain(|x| x.2 > 1.0 || left_out.contains(&x.0));
    let blind_blocks: Vec<BlindBlock> = blind
        .into_iter()
        .map(|(b, m, spread)| {
            let inside = &members[b];
            let obs = |i: usize| &data.rows[rows[i].index];
            let lines = inside.iter().map(|&i| obs(i).line);
            let times: Vec<f64> = inside.iter().filter_map(|&i| obs(i).t_s).collect();
            BlindBlock {
                block: b + 1,
                rows: inside.len(),
                lines: [lines.clone().min().unwrap_or(0), lines.max().unwrap_or(0)],
                t_s: (times.len() == inside.len() && !times.is_empty()).then(|| {
                    [
                        times.iter().copied().fold(f64::INFINITY, f64::min),
                        times.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                    ]
                }),
                model: Effect::mask_label(m),
                spread_over_noise: spread,
                left_out_of_selection: left_out.contains(&b),
            }
        })
        .collect();

    // Ambiguities: equally good alternatives of the same size, and correlated pairs.
    let mut ambiguities = Vec::new();
    for &alt in &as_good {
        if alt != chosen && alt.count_ones() == chosen.count_ones() {
            let only_chosen = chosen & !alt;
            let only_alt = alt & !chosen;
            if only_chosen.count_ones() == 1 && only_alt.count_ones() == 1 {
                let a = Effect::in_mask(only_chosen).next().unwrap_or(Effect::Compression);
                let b = Effect::in_mask(only_alt).next().unwrap_or(Effect::Compression);
                ambiguities.push(Ambiguity {
                    effects: [a.name(), b.name()],
                    reason: format!(
                        "{} and {} explain the withheld rows equally well (excess chi^2 {:.1} within tolerance {:.1})",
                        Effect::mask_label(chosen),
                        Effect::mask_label(alt),
                        models[alt as usize].excess_chi2 - models[chosen as usize].excess_chi2,
                        models[alt as usize].tolerance_chi2
                    ),
                    separate_by: separate_by(a, b),
                });
            }
        }
    }
    // A pair is confounded when its parameters correlate above the limit in the pair's joint fit
    // of all rows, unless the data still pins both down: each effect's parameters lie more than
    // `SIGNIFICANT` standard deviations from zero in that joint fit (then the unique part of its
    // signature is above the noise even though the two look alike).
    const SIGNIFICANT: f64 = 4.0;
    let mut confounded: BTreeMap<Effect, Vec<&'static str>> = BTreeMap::new();
    for (ia, a) in Effect::ALL.into_iter().enumerate() {
        for b in Effect::ALL.into_iter().skip(ia + 1) {
            let f = &full_fits[(a.bit() | b.bit()) as usize];
            // Only the free parameters can trade off: one held at its physical bound is where the
            // data push it, not a direction along which the two effects swap.
            let free = |e: Effect| e.indices(groups).into_iter().filter(|i| f.active.contains(i)).collect::<Vec<_>>();
            let mut worst = 0.0f64;
            for &i in &free(a) {
                for &j in &free(b) {
                    worst = worst.max(f.correlation(i, j).map_or(1.0, f64::abs));
                }
            }
            let pinned = |e: Effect| {
                e.indices(groups).into_iter().any(|i| f.sigma(i).is_some_and(|s| f.theta[i].abs() > SIGNIFICANT * s))
            };
            if worst > opts.rule.correlation_limit && !(pinned(a) && pinned(b)) {
                confounded.entry(a).or_default().push(b.name());
                confounded.entry(b).or_default().push(a.name());
                let involved = chosen & (a.bit() | b.bit()) != 0;
                let known = ambiguities.iter().any(|x| x.effects.contains(&a.name()) && x.effects.contains(&b.name()));
                if involved && !known {
                    ambiguities.push(Ambiguity {
                        effects: [a.name(), b.name()],
                        reason: format!(
                            "their parameters correlate at {worst:.3} in a joint fit of all rows and the data does not pin both down"
                        ),
                        separate_by: separate_by(a, b),
                    });
                }
            }
        }
    }

    let not_ruled_out = not_ruled_out(&cols, chosen, &as_good, &full_fits, &models);
    let unseen = unseen_effects(&cols, &rows, &sigmas, groups, &opts.rule);

    // Effect reports.
    let mut effects = Vec::with_capacity(4);
    for e in Effect::ALL {
        let selected = chosen & e.bit() != 0;
        let src = &full_fits[(chosen | e.bit()) as usize];
        let alone = &full_fits[e.bit() as usize];
        let (mut params, ci95) = physical_params(&cols, e, src);
        if e == Effect::Clearance
            && let Some((share, correlation)) = large_pin_weight(&rows, &w)
        {
            params.insert(LARGE_PIN_WEIGHT, share);
            params.insert(PIN_CLASS_CORRELATION, correlation);
        }
        let (rh, rp) = heldout_rms(&heldout[e.bit() as usize]);
        let conf = confounded.get(&e).cloned().unwrap_or_default();
        effects.push(EffectReport {
            name: e.name(),
            selected,
            params,
            ci95,
            // An effect the data hold wholly at its physical bound (compliances that would have to
            // be negative) is determined: ruled out, not unidentifiable.
            identifiable: conf.is_empty()
                && ((alone.active.is_empty() && !alone.at_bound.is_empty())
                    || (alone.covariance.is_some() && alone.condition < 1e10)),
            physical: physical_effect(cols.bulk_modulus_mpa, e, src),
            at_bound: src
                .at_bound
                .iter()
                .filter(|i| e.indices(groups).contains(i))
                .filter_map(|&i| theta_name(i))
                .collect(),
            heldout_rms_h_mm: rh,
            heldout_rms_pitch_deg: rp,
            confounded_with: conf,
            by_support: if e == Effect::SensorOffset { support_offsets(src, &group_labels) } else { Vec::new() },
        });
    }

    // Rows whose pins' side the clearance leaves open.
    let (pin_sides, pin_spread): (Vec<u8>, Vec<[f64; 2]>) = if chosen & Effect::Clearance.bit() != 0 {
        let th = &full_fits[chosen as usize].theta;
        rows.iter().map(|r| crate::model::pin_sides(g, r, th)).unzip()
    } else {
        (vec![1; n], vec![[0.0; 2]; n])
    };
    let verdict_heldout = &heldout[chosen as usize];
    let determinate: Vec<[f64; 2]> = (0..n).filter(|&i| pin_sides[i] == 1).map(|i| verdict_heldout[i]).collect();
    // The verdict's withheld residuals with the pins in the state each row's reference shows.
    let read: Vec<Option<PinSideRead>> = (0..n)
        .map(|i| {
            let th = &fold_fits[fold[i]][chosen as usize].theta;
            (pin_sides[i] != 1).then(|| read_pin_side(g, &rows[i], th, verdict_heldout[i], w)).flatten()
        })
        .collect();
    let after: Vec<[f64; 2]> = (0..n).map(|i| read[i].map_or(verdict_heldout[i], |r| r.residual)).collect();
    let (ah, ap) = heldout_rms(&after);

    // Shrink, greedy order among the chosen effects; the last step is the verdict's `after`.
    let (bh, bp) = heldout_rms(&heldout[0]);
    let mut steps = vec![ShrinkStep { model: "rigid".into(), heldout_rms_h_mm: bh, heldout_rms_pitch_deg: bp }];
    let mut cur = 0u8;
    while cur != chosen {
        let next = Effect::in_mask(chosen & !cur)
            .map(|e| cur | e.bit())
            .min_by(|a, b| total[*a as usize].total_cmp(&total[*b as usize]))
            .unwrap_or(chosen);
        cur = next;
        let (h, p) = if cur == chosen { (ah, ap) } else { heldout_rms(&heldout[cur as usize]) };
        steps.push(ShrinkStep { model: Effect::mask_label(cur), heldout_rms_h_mm: h, heldout_rms_pitch_deg: p });
    }
    let from_inputs = heldout_rms(verdict_heldout);
    let shrink = Shrink {
        heldout_rms_h_mm_before: bh,
        heldout_rms_h_mm_after: ah,
        heldout_rms_pitch_deg_before: bp,
        heldout_rms_pitch_deg_after: ap,
        steps,
        heldout_rms_after_one_pin_equilibrium: (determinate.len() < n && !determinate.is_empty()).then(|| {
            let (h, p) = heldout_rms(&determinate);
            [h, p]
        }),
        heldout_rms_after_from_inputs: read.iter().any(Option::is_some).then_some([from_inputs.0, from_inputs.1]),
    };

    // Where, and the plot points.
    let points: Vec<RowPoint> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| RowPoint {
            line: data.rows[r.index].line,
            support: data.rows[r.index].support.clone(),
            height_mm: r.rigid[0],
            roof_load_kn: r.roof_load_n / 1e3,
            load_from_tip_mm: r.placed_load_from_tip_mm(),
            link_kn: r.link_n.map(|n| n / 1e3),
            link_sign: r.link_sign,
            pin_equilibria: pin_sides[i],
            pin_spread: pin_spread[i],
            before: r.resid_rigid,
            after: after[i],
            after_from_inputs: verdict_heldout[i],
            per_effect: Effect::ALL.map(|e| heldout[e.bit() as usize][i]),
        })
        .collect();
    let supports: Vec<String> = data.supports().into_iter().map(str::to_string).collect();
    let where_ = breakdown(&points, &supports, &w);

    Ok(Pass::Done(Box::new(Diagnosis {
        verdict: Effect::in_mask(chosen).map(Effect::name).collect(),
        rows_used: n,
        skipped,
        baseline,
        noise,
        shrink,
        effects,
        models,
        ambiguities,
        not_ruled_out,
        unseen,
        blind_blocks,
        where_,
        folds: k,
        block_order,
        rule: opts.rule,
        indeterminate_pin_lines: points.iter().filter(|p| p.pin_equilibria != 1).map(|p| p.line).collect(),
        pin_sides_against_statics_lines: (0..n)
            .filter(|&i| read[i].is_some_and(|r| r.against_statics))
            .map(|i| points[i].line)
            .collect(),
        supports,
        misread_lines: Vec::new(),
        shield_weight: None,
        points,
    })))
}

/// Sets each row's [`RowModel::group`] to its support's place among the input's supports
/// ([`crate::Dataset::supports`]; rows without a `support` value, beside rows with one, are a
/// group of their own, after the others, labelled `-`) and returns the groups' labels: one group
/// for the rows of one support, whose sensor offsets are then one pair.
fn support_groups(data: &Dataset, rows: &mut [RowModel]) -> Vec<String> {
    let mut labels: Vec<String> = data.supports().into_iter().map(str::to_string).collect();
    let unnamed = data.rows.iter().any(|r| r.support.is_none());
    if labels.len() < 2 && (labels.is_empty() || !unnamed) {
        labels.resize(1, "-".into());
        return labels;
    }
    for r in rows.iter_mut() {
        r.group = match data.rows[r.index].support.as_deref() {
            Some(id) => labels.iter().position(|k| k == id).unwrap_or(labels.len()),
            None => labels.len(),
        };
    }
    if unnamed {
        labels.push("-".into());
    }
    labels
}

/// The withheld block (0..k) of every row: each support's rows, in time order, cut into `k`
/// contiguous blocks of (nearly) equal size, so every block holds a stretch of every support and
/// the fit that predicts it has seen each support's sensors, but not that stretch's neighbours.
/// Time order is `t_s` where every row of the support has one (ties in file order), else file
/// order: a file sorted by anything else (height, a merge of two surveys out of order) would
/// otherwise put a row's neighbours in time on both sides of a block's edge. With one support and
/// no `t_s` these are the file's `k` contiguous blocks.
fn blocks(data: &Dataset, rows: &[RowModel], groups: usize, k: usize) -> (Vec<usize>, &'static str) {
    let t = |r: &RowModel| data.rows[r.index].t_s;
    let mut timed = vec![true; groups];
    let mut size = vec![0usize; groups];
    for r in rows {
        size[r.group] += 1;
        timed[r.group] &= t(r).is_some_and(f64::is_finite);
    }
    // Each row's position in its support's order.
    let mut order: Vec<usize> = (0..rows.len()).collect();
    order.sort_by(|&a, &b| {
        let (ra, rb) = (&rows[a], &rows[b]);
        let key = |r: &RowModel| if timed[r.group] { t(r).unwrap_or(0.0) } else { 0.0 };
        ra.group.cmp(&rb.group).then(key(ra).total_cmp(&key(rb))).then(a.cmp(&b))
    });
    let mut pos = vec![0usize; rows.len()];
    let mut seen = vec![0usize; groups];
    for i in order {
        pos[i] = seen[rows[i].group];
        seen[rows[i].group] += 1;
    }
    let fold = rows
        .iter()
        .zip(pos)
        .map(|(r, p)| {
            let len = size[r.group];
            (0..k).find(|&b| p < (b + 1) * len / k).unwrap_or(k - 1)
        })
        .collect();
    let used: Vec<bool> = (0..groups).filter(|&g| size[g] > 0).map(|g| timed[g]).collect();
    let how = if used.iter().all(|&t| t) {
        "t_s"
    } else if used.iter().any(|&t| t) {
        "t_s where a support's rows all have it, else file"
    } else {
        "file"
    };
    (fold, how)
}

/// Fits the variance function `E[e^2] = a + b x` (`x` the squared roof load, MN^2) to squared
/// residuals `e2` by maximum likelihood for Gaussian residuals (iteratively reweighted least
/// squares of `e2` on `(1, x)`, weights `1 / (a + b x)^2`), with `a >= min_sigma^2`, `b >= 0`,
/// both scaled by `dof_scale` for the fitted parameters. Returns `(sqrt(a), sqrt(b))`: the
/// constant noise and its growth per MN of roof load.
fn variance_model(e2: &[f64], x: &[f64], dof_scale: f64, min_sigma: f64) -> (f64, f64) {
    let n = e2.len().max(1) as f64;
    let floor = min_sigma * min_sigma;
    let mut a = (e2.iter().sum::<f64>() / n).max(floor);
    let mut b = 0.0f64;
    for _ in 0..8 {
        let (mut s0, mut s1, mut s2, mut t0, mut t1) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&e, &xi) in e2.iter().zip(x) {
            let v = a + b * xi;
            let wt = 1.0 / (v * v);
            s0 += wt;
            s1 += wt * xi;
            s2 += wt * xi * xi;
            t0 += wt * e;
            t1 += wt * xi * e;
        }
        let det = s0 * s2 - s1 * s1;
        let (na, nb) =
            if det > 1e-12 * s0 * s2 { ((s2 * t0 - s1 * t1) / det, (s0 * t1 - s1 * t0) / det) } else { (t0 / s0, 0.0) };
        let (na, nb) = if nb < 0.0 { (t0 / s0, 0.0) } else { (na, nb) };
        let (na, nb) = if na < floor {
            // Constant part at its floor: the growth alone, weighted.
            (floor, ((t1 - floor * s1) / s2.max(f64::MIN_POSITIVE)).max(0.0))
        } else {
            (na, nb)
        };
        let done = (na - a).abs() <= 1e-9 * a && (nb - b).abs() <= 1e-9 * (b + a);
        a = na;
        b = nb;
        if done {
            break;
        }
    }
    ((a * dof_scale).sqrt().max(min_sigma), (b * dof_scale).sqrt())
}

fn heldout_rms(res: &[[f64; 2]]) -> (f64, f64) {
    let n = res.len().max(1) as f64;
    let (a, b) = res.iter().fold((0.0, 0.0), |(a, b), r| (a + r[0] * r[0], b + r[1] * r[1]));
    ((a / n).sqrt(), (b / n).sqrt())
}

/// Stiffest effective bulk modulus (MPa) the `compression` effect may fit and still be the
/// columns' oil: about twice water's (2.2 GPa at room temperature, 2.4 GPa at 40 MPa), the
/// stiffest fluid a column holds. The paper gives 1.4-2 GPa for hydraulic oil and 1.82 GPa for a
/// 5 % emulsion (Sec. 6); an effective bulk modulus also takes in the give of the cylinder and
/// its hoses and lies lower still. A fit confidently stiffer than this (its whole 95 % interval
/// above it) explains a few percent of the compression real oil would make: not oil compression
/// but a sliver of another load-dependent effect, such as the links' elastic give.
pub const MAX_BULK_MODULUS_MPA: f64 = 5000.0;

/// Whether effect `e`'s parameters in fit `f` are physical: positive compliance ratio
/// (1 / beta_e) whose interval reaches [`MAX_BULK_MODULUS_MPA`] or softer, positive clearance,
/// at least one positive elastic compliance. `bulk_modulus_mpa` is the column file's beta_e,
/// the compliance ratio's reference.
fn physical_effect(bulk_modulus_mpa: f64, e: Effect, f: &FitResult) -> bool {
    let th = &f.theta;
    match e {
        Effect::Compression => {
            let reach = th[0] + f.sigma(0).map_or(0.0, |s| Z95 * s);
            th[0] > 0.0 && reach * MAX_BULK_MODULUS_MPA >= bulk_modulus_mpa
        }
        Effect::Clearance => th[1] > 0.0,
        Effect::Elastic => (2..5).any(|i| th[i] > 0.0),
        Effect::SensorOffset => true,
    }
}

/// Whether every effect of fit `f` is physical ([`physical_effect`]).
fn physical(cols: &ColumnSpec, f: &FitResult) -> bool {
    Effect::in_mask(f.mask).all(|e| physical_effect(cols.bulk_modulus_mpa, e, f))
}

/// Name in [`EffectReport::params`] of the diametral pin clearance (theta 1, mm): hole minus pin,
/// as Table 4 lists it (101/100 and 140/139 mm: 1 mm). Each pin then sits `c / 2` off its
/// hole's centre, toward the force it carries.
pub const DIAMETRAL_CLEARANCE: &str = "clearance_mm";
/// Name in [`EffectReport::params`] of the radial pin clearance (mm): hole radius minus pin
/// radius, half of [`DIAMETRAL_CLEARANCE`] (Table 4's holes: 0.5 mm), the issue's "radial
/// clearance of the pin classes" as the clearance-joint literature defines it.
pub const RADIAL_CLEARANCE: &str = "radial_clearance_mm";
/// Name in [`EffectReport::params`] of the link compliance `lambda` (theta 2, mm/MN).
pub(crate) const LINK_COMPLIANCE: &str = "link_compliance_mm_per_mn";
/// Name in [`EffectReport::params`] of the shield end compliance `kappa` (theta 3, mm/MN).
pub(crate) const SHIELD_COMPLIANCE: &str = "shield_compliance_mm_per_mn";
/// Name in [`EffectReport::params`] of the canopy's flexural compliance `phi` (theta 4,
/// 1 / (GN m^2)).
pub(crate) const CANOPY_COMPLIANCE: &str = "canopy_compliance_per_gn_m2";

/// The name in [`EffectReport::params`] of a bounded parameter (`None`: not reported by itself).
fn theta_name(i: usize) -> Option<&'static str> {
    match i {
        2 => Some(LINK_COMPLIANCE),
        3 => Some(SHIELD_COMPLIANCE),
        4 => Some(CANOPY_COMPLIANCE),
        _ => None,
    }
}

type Params = (BTreeMap<&'static str, f64>, BTreeMap<&'static str, [Option<f64>; 2]>);

/// The two-sided normal quantile of the 95 % intervals.
const Z95: f64 = 1.96;

/// The 95 % interval of a value `v` with standard deviation `s` (open bounds without one).
fn ci95(v: f64, s: Option<f64>) -> [Option<f64>; 2] {
    [s.map(|s| v - Z95 * s), s.map(|s| v + Z95 * s)]
}

/// Physical parameters and 95 % intervals of effect `e` from fit `f`.
fn physical_params(cols: &ColumnSpec, e: Effect, f: &FitResult) -> Params {
    let mut p = BTreeMap::new();
    let mut ci = BTreeMap::new();
    let th = &f.theta;
    let fin = |v: f64| v.is_finite().then_some(v);
    let lin = |name: &'static str, i: usize, p: &mut BTreeMap<_, _>, ci: &mut BTreeMap<_, _>| {
        p.insert(name, th[i]);
        let s = f.sigma(i);
        ci.insert(name, ci95(th[i], s));
    };
    match e {
        Effect::Compression => {
            let b0 = cols.bulk_modulus_mpa;
            let x = th[0];
            p.insert("beta_e_mpa", if x > 0.0 { b0 / x } else { f64::INFINITY });
            p.insert("compliance_ratio", x);
            let s = f.sigma(0);
            ci.insert(
                "beta_e_mpa",
                [
                    s.and_then(|s| fin(b0 / (x + Z95 * s)).filter(|v| *v > 0.0)),
                    s.and_then(|s| fin(b0 / (x - Z95 * s)).filter(|v| *v > 0.0)),
                ],
            );
            ci.insert("compliance_ratio", ci95(x, s));
        }
        Effect::Clearance => {
            // The diametral clearance (hole minus pin, as Table 4 gives it: 101/100 mm is 1 mm)
            // and the radial one (hole radius minus pin radius, half of it), which the issue and
            // the clearance-joint literature name: both, so that neither convention is misread.
            lin(DIAMETRAL_CLEARANCE, 1, &mut p, &mut ci);
            p.insert(RADIAL_CLEARANCE, 0.5 * th[1]);
            let half = ci[DIAMETRAL_CLEARANCE].map(|b| b.map(|v| 0.5 * v));
            ci.insert(RADIAL_CLEARANCE, half);
        }
        Effect::Elastic => {
            // lambda, kappa and the canopy flexural compliance phi = EI_ref / EI; EI in GN m^2
            // (1 GN m^2 = 1e15 N mm^2).
            for i in 2..5 {
                lin(theta_name(i).expect("the compliances are named"), i, &mut p, &mut ci);
            }
            let phi = th[4];
            p.insert("canopy_ei_gn_m2", if phi > 0.0 { 1.0 / phi } else { f64::INFINITY });
            let s = f.sigma(4);
            ci.insert(
                "canopy_ei_gn_m2",
                [
                    s.and_then(|s| fin(1.0 / (phi + Z95 * s)).filter(|v| *v > 0.0)),
                    s.and_then(|s| fin(1.0 / (phi - Z95 * s)).filter(|v| *v > 0.0)),
                ],
            );
            // The roof contact beyond E that psi = phi dL stands for (metres -> mm); information.
            if phi > 0.0 {
                // Of several supports, the mean of their contacts.
                let g = th.groups();
                let psi = (0..g).map(|k| th.psi(k)).sum::<f64>() / g as f64;
                p.insert("roof_contact_beyond_hinge_mm", 1000.0 * psi / phi);
            }
        }
        Effect::SensorOffset => {
            // One support: its two offsets. Several: the mean of each over the supports (each
            // support's own in `by_support`, [`support_offsets`]). An offset is the sensor's
            // reading minus the true length.
            let g = th.groups();
            for (k, name) in ["front_offset_mm", "rear_offset_mm"].into_iter().enumerate() {
                let terms: Vec<(usize, f64)> = (0..g).map(|j| (Theta::own(j, 1 + k), 1.0 / g as f64)).collect();
                let v: f64 = terms.iter().map(|&(i, c)| c * th[i]).sum();
                let s = f.sigma_of(&terms);
                p.insert(name, v);
                ci.insert(name, ci95(v, s));
            }
        }
    }
    // JSON has no infinity: keep finite values only.
    p.retain(|_, v| v.is_finite());
    (p, ci)
}

/// Name in [`EffectReport::params`] of the clearance's [`large_pin_weight`] (no interval).
pub const LARGE_PIN_WEIGHT: &str = "large_pin_weight";
/// Name in [`EffectReport::params`] of the correlation of the two pin classes' signatures
/// ([`large_pin_weight`]; no interval).
pub const PIN_CLASS_CORRELATION: &str = "pin_class_correlation";

/// What the one fitted clearance is made of, on this data: the weight `w` of the 140 mm pins'
/// clearance (A and C, the rear link, Table 4) in it, `1 - w` that of the 101 mm pins (B and D,
/// the front link, and E). The model gives every pin the same clearance `c`; if the two classes
/// differ (`c_140`, `c_101`), the weighted least squares fit of `c` to their signatures is
/// `w c_140 + (1 - w) c_101` with `w = sum (a + b) a / sum (a + b)^2`, `a` and `b` a row's change
/// of height and pitch per mm of the 140 mm and of the 101 mm pins' clearance
/// ([`clearance_dg_per_mm`], first order, at the rows' pin sides), each channel over its standard
/// deviation. The two signatures are nearly
/// proportional over a workspace (their correlation, `sum a b / sqrt(sum a^2 sum b^2)`, the
/// second value), so the data do not separate the classes; this says which mix the interval of
/// `clearance_mm` is for. `None` without rows whose pins carry load.
pub fn large_pin_weight(rows: &[RowModel], w: &Weights) -> Option<(f64, f64)> {
    let (mut num, mut den, mut aa, mut bb, mut ab) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for r in rows {
        let cl = clearance_dg_per_mm(r);
        let a = combine(r, [0.0; 2], [cl[0], 0.0, 0.0, 0.0], [0.0; 2]);
        let b = combine(r, [0.0; 2], [0.0, cl[1], cl[2], cl[3]], [0.0; 2]);
        let sigma = w.sigma(r);
        for k in 0..2 {
            let (ak, bk) = (a[k] / sigma[k], b[k] / sigma[k]);
            num += (ak + bk) * ak;
            den += (ak + bk).powi(2);
            (aa, bb, ab) = (aa + ak * ak, bb + bk * bk, ab + ak * bk);
        }
    }
    (den > 0.0 && aa > 0.0 && bb > 0.0).then(|| (num / den, ab / (aa * bb).sqrt()))
}

/// Each support's sensor offsets in fit `f` with their 95 % intervals, labelled by `labels`
/// (the supports in group order); empty for the fit of one support.
fn support_offsets(f: &FitResult, labels: &[String]) -> Vec<SupportOffsets> {
    if f.theta.groups() < 2 {
        return Vec::new();
    }
    let ci = |i: usize| ci95(f.theta[i], f.sigma(i));
    labels
        .iter()
        .enumerate()
        .map(|(k, id)| {
            let (i, o) = (Theta::own(k, 1), f.theta.offsets(k));
            SupportOffsets {
                support: id.clone(),
                front_offset_mm: o[0],
                rear_offset_mm: o[1],
                front_ci95: ci(i),
                rear_ci95: ci(i + 1),
            }
        })
        .collect()
}

/// The typical sizes at which [`unseen_effects`] tries each load- or pose-dependent effect
/// ([`TypicalSize`]): compression at the configured fluid's bulk modulus (`x = 1`, the paper's 1820
/// MPa for a 5 % emulsion), clearance at Table 4's 1 mm, and the elastic parts at the order of a
/// 5200 kN support's steel: link compliance 0.16 mm/MN (a link of about 1 m, 990 and 1125 mm here,
/// with a section of about 30 000 mm^2, `L / (E A)` at E = 206 GPa), shield end compliance 1.4
/// mm/MN (its 1175 mm C-E as a cantilever of EI about 0.4 GN m^2, `L^3 / (3 EI)`), canopy at the
/// reference EI of 1 GN m^2 (`phi = 1`). Sensor offsets are not tried: a constant shift shows on
/// any rows.
pub const TYPICAL_SIZES: [TypicalSize; 3] = [
    TypicalSize {
        effect: Effect::Compression,
        entries: &[(0, 1.0)],
        words: "the configured bulk modulus, 1820 MPa for the paper's emulsion",
    },
    TypicalSize { effect: Effect::Clearance, entries: &[(1, 1.0)], words: "clearance 1 mm, Table 4" },
    TypicalSize {
        effect: Effect::Elastic,
        entries: &[(2, 0.16), (3, 1.4), (4, 1.0)],
        words: "steel links, shield and canopy of a 5200 kN support",
    },
];

/// One effect at a typical size, for [`unseen_effects`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TypicalSize {
    /// The effect.
    pub effect: Effect,
    /// Its entries of [`Theta`] and their values.
    pub entries: &'static [(usize, f64)],
    /// The size in words, for the summary.
    pub words: &'static str,
}

/// The chi^2 an effect must add to the withheld rows to be named by `rule`: more than
/// `z` standard errors of the paired difference (about `2 sqrt(D)` for a signature of chi^2 `D`
/// on unit-variance residuals, so `D > 4 z^2`) and the materiality margin of a withheld chi^2
/// of about 2 per row (two channels at their noise floor).
pub fn needed_chi2(rule: &SelectionRule, rows: usize) -> f64 {
    (4.0 * rule.se_factor * rule.se_factor).max(rule.material_fraction * 2.0 * rows as f64)
}

/// The effects that these rows cannot show at a typical size ([`TYPICAL_SIZES`]): each effect's
/// predicted (height, pitch) change on every row, weighted by the row's noise floor, less its
/// least-squares projection onto the sensor offsets of each support (a constant shift of the
/// column lengths, which any verdict may add), is below [`needed_chi2`]. Rows all near zero load
/// show neither compression nor elastic deformation; rows all under roof load, whose link forces
/// never reverse, show a clearance only as the constant shift an offset also gives.
pub fn unseen_effects(
    cols: &ColumnSpec,
    rows: &[RowModel],
    sigmas: &[[f64; 2]],
    groups: usize,
    rule: &SelectionRule,
) -> Vec<Unseen> {
    let n = rows.len();
    let weighted = |th: &Theta| -> Vec<f64> {
        rows.iter()
            .zip(sigmas)
            .flat_map(|(r, s)| {
                let d = predict(cols, r, th);
                [d[0] / s[0], d[1] / s[1]]
            })
            .collect()
    };
    let mut columns = Vec::with_capacity(2 * groups);
    for gr in 0..groups.max(1) {
        for k in 1..=2 {
            let mut th = Theta::zeros(groups);
            th[Theta::own(gr, k)] = 1.0;
            columns.push(weighted(&th));
        }
    }
    let a = nalgebra::DMatrix::from_fn(2 * n, columns.len(), |i, j| columns[j][i]);
    let svd = a.clone().svd(true, true);
    let needed = needed_chi2(rule, n);
    let mut out = Vec::new();
    for TypicalSize { effect, entries, words: typical } in TYPICAL_SIZES {
        let mut th = Theta::zeros(groups);
        for &(i, v) in entries {
            th[i] = v;
        }
        let sig = nalgebra::DVector::from_vec(weighted(&th));
        let Ok(coef) = svd.solve(&sig, 1e-12) else { continue };
        let beyond = (&sig - &a * coef).norm_squared();
        if beyond < needed {
            out.push(Unseen {
                effect: effect.name(),
                typical,
                chi2_beyond_offsets: beyond,
                needed_chi2: needed,
                shown_by: shown_by(effect),
            });
        }
    }
    out
}

/// The uncertainty of `f`'s prediction at the rows `at`, over their noise floor `sigmas`: the
/// RMS over those rows and both channels of `sqrt(J C J^T) / sigma`, `C` the covariance of `f`'s
/// active parameters and `J` the prediction's derivatives by them (central differences, the
/// fit's own steps). About `sqrt(p / m)` where the rows are like the `m` rows of the fit (`p`
/// parameters); above 1 where they lie beyond what those rows pin down ([`BlindBlock`]).
/// Zero for a fit without parameters; infinite where its covariance does not exist.
pub fn prediction_spread(
    cols: &ColumnSpec,
    f: &FitResult,
    rows: &[RowModel],
    sigmas: &[[f64; 2]],
    at: &[usize],
) -> f64 {
    if f.active.is_empty() || at.is_empty() {
        return 0.0;
    }
    let Some(cov) = &f.covariance else { return f64::INFINITY };
    let p = f.active.len();
    let mut sum = 0.0;
    let mut jac = vec![[0.0f64; 2]; p];
    for &i in at {
        for (c, &t) in f.active.iter().enumerate() {
            let h = difference_step(t);
            let mut th = f.theta.clone();
            th[t] += h;
            let up = predict(cols, &rows[i], &th);
            th[t] -= 2.0 * h;
            let down = predict(cols, &rows[i], &th);
            jac[c] = [(up[0] - down[0]) / (2.0 * h), (up[1] - down[1]) / (2.0 * h)];
        }
        for ch in 0..2 {
            let var: f64 = (0..p)
                .flat_map(|a| (0..p).map(move |b| (a, b)))
                .map(|(a, b)| jac[a][ch] * cov[(a, b)] * jac[b][ch])
                .sum();
            sum += var.max(0.0) / sigmas[i][ch].powi(2);
        }
    }
    (sum / (2 * at.len()) as f64).sqrt()
}

/// Which rows would show `e` where [`unseen_effects`] finds these cannot.
fn shown_by(e: Effect) -> &'static str {
    match e {
        Effect::Compression | Effect::Elastic => {
            "rows under roof load over a wide range of column pressures (set against the roof and loaded), beside rows near zero load"
        }
        Effect::Clearance => {
            "rows with the support lowered from the roof (self-weight only) beside rows under roof load: the link forces reverse and the pins change sides, which no offset does"
        }
        Effect::SensorOffset => "any rows",
    }
}

/// What data separates two effects.
pub fn separate_by(a: Effect, b: Effect) -> &'static str {
    use Effect::*;
    let pair = if (a as u8) < (b as u8) { (a, b) } else { (b, a) };
    match pair {
        (Compression, SensorOffset) => {
            "vary the load (column pressure) at fixed height: compression follows the load, a sensor offset does not"
        }
        (Compression, Elastic) => {
            "rows at several heights under the same loads: column stiffness (Eq. 17) and link forces change differently with height"
        }
        (Compression, Clearance) | (Clearance, Elastic) => {
            "vary the load over a wide range at fixed height, down to nearly unloaded: clearance is taken up at once and then stays, deformation grows with the load"
        }
        (Clearance, SensorOffset) => {
            "rows with the support lowered from the roof (self-weight only) beside rows under roof load, and with the load moved along the canopy (tip to heel): the pin forces turn or reverse, clearance follows them, an offset does not"
        }
        (Elastic, SensorOffset) => {
            "vary the load at fixed height: deformation follows the load, a sensor offset does not"
        }
        _ => "rows at several heights and loads",
    }
}

fn breakdown(points: &[RowPoint], supports: &[String], w: &Weights) -> Where {
    let n = points.len().max(1) as f64;
    let mut channels = BTreeMap::new();
    for (k, (name, sigma)) in [("height_mm", w.sigma_h_mm), ("pitch_deg", w.sigma_pitch_deg)].into_iter().enumerate() {
        let mean = points.iter().map(|p| p.before[k]).sum::<f64>() / n;
        let rms = (points.iter().map(|p| p.before[k].powi(2)).sum::<f64>() / n).sqrt();
        channels.insert(name, ChannelStats { mean, rms, rms_over_noise: rms / sigma });
    }
    Where {
        channels,
        height_mm: bands(points, |p| Some(p.height_mm)),
        roof_load_kn: bands(points, |p| Some(p.roof_load_kn)),
        load_from_tip_mm: bands(points, |p| p.load_from_tip_mm),
        load_not_placed: GroupStats::of(points.iter().filter(|p| p.load_from_tip_mm.is_none())),
        by_support: if supports.len() > 1 {
            supports
                .iter()
                .map(|id| SupportStats {
                    support: id.clone(),
                    rows: GroupStats::of(points.iter().filter(|p| p.support.as_deref() == Some(id.as_str()))),
                })
                .collect()
        } else {
            Vec::new()
        },
    }
}

/// Quartile bands of the key.
fn bands(points: &[RowPoint], key: impl Fn(&RowPoint) -> Option<f64>) -> Vec<Band> {
    let mut v: Vec<(f64, &RowPoint)> = points.iter().filter_map(|p| key(p).map(|k| (k, p))).collect();
    if v.len() < 4 {
        return Vec::new();
    }
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let q = 4;
    (0..q)
        .map(|b| {
            let s = &v[b * v.len() / q..(b + 1) * v.len() / q];
            Band {
                lo: s.first().map_or(0.0, |x| x.0),
                hi: s.last().map_or(0.0, |x| x.0),
                rows: GroupStats::of(s.iter().map(|(_, p)| *p)),
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    //! End-to-end checks on data from the diagnosis's own generator ([`crate::synth`]), kept
    //! apart from the fitting code: exact nonlinear effects, noise, and deliberate mismatch
    //! (other masses and load positions, two clearance classes, unequal link compliances, rows
    //! sorted by height so the withheld blocks extrapolate).
    use super::*;
    use crate::input::Observation;
    use crate::synth::{Noise, Rng, RowDesign, Truth, generate};
    use shieldpose_kinematics::MassParams;

    /// The variance function recovers a constant noise and its growth with the load, and finds
    /// no growth in constant noise.
    #[test]
    fn variance_model_recovers_the_load_growth() {
        let mut rng = Rng::new(11);
        let x: Vec<f64> = (0..4000).map(|_| (6.0 * rng.uniform()).powi(2)).collect();
        let e2: Vec<f64> = x.iter().map(|xi| (0.3f64.powi(2) + 0.4f64.powi(2) * xi) * rng.normal().powi(2)).collect();
        let (s, g) = variance_model(&e2, &x, 1.0, 0.02);
        assert!((s / 0.3 - 1.0).abs() < 0.15 && (g / 0.4 - 1.0).abs() < 0.1, "{s} {g}");
        let flat: Vec<f64> = x.iter().map(|_| 0.3f64.powi(2) * rng.normal().powi(2)).collect();
        let (s, g) = variance_model(&flat, &x, 1.0, 0.02);
        assert!((s / 0.3 - 1.0).abs() < 0.1 && g < 0.03, "{s} {g}");
    }

    /// A compression fit is physical only where its bulk modulus could be a column's fluid: the
    /// column file's 1.82 GPa and the twin's stiffest 3.5 GPa are, 44 GPa (the compliance ratio
    /// 0.04 one of the diagnosis's own elastic + sensor-offset datasets fitted at the field
    /// noise, where compression then read as well as elastic) is not, unless its interval reaches
    /// back to 5 GPa; a negative compliance never is.
    #[test]
    fn a_compression_stiffer_than_any_fluid_is_not_physical() {
        let b0 = ColumnSpec::paper().bulk_modulus_mpa;
        let fit_at = |ratio: f64, sigma: f64| {
            let mut theta = Theta::zeros(1);
            theta[0] = ratio;
            FitResult {
                mask: Effect::Compression.bit(),
                theta,
                active: vec![0],
                at_bound: Vec::new(),
                covariance: Some(nalgebra::DMatrix::from_element(1, 1, sigma * sigma)),
                condition: 1.0,
                sse: 0.0,
                converged: true,
            }
        };
        let ok = |ratio: f64, sigma: f64| physical_effect(b0, Effect::Compression, &fit_at(ratio, sigma));
        assert!(ok(1.0, 0.01), "1.82 GPa");
        assert!(ok(b0 / 3500.0, 0.01), "3.5 GPa");
        assert!(!ok(0.0415, 0.01), "44 GPa");
        assert!(ok(0.2, 0.1), "9 GPa whose interval reaches 4.6 GPa");
        assert!(!ok(-0.1, 0.5), "negative compliance");
    }

    /// Rows all at a light load (100-250 kN, a support barely set) cannot show the elastic
    /// deformation of steel sections of its size (chi^2 about 7 beyond the offsets, where 16 is
    /// needed): the diagnosis says so, instead of letting "not named" read as "not there". Rows
    /// over the whole load range show every effect at its typical size.
    #[test]
    fn effects_the_rows_cannot_show_are_named() {
        let truth = Truth { elastic_mm_per_mn: Some([0.16, 0.16, 1.4]), ..Truth::NONE };
        let unloaded = RowDesign { roof_load_kn: (100.0, 250.0), ..RowDesign::default() };
        let d = run(&truth, &unloaded, Noise::PRECISE, 300, 5);
        let names: Vec<&str> = d.unseen.iter().map(|u| u.effect).collect();
        assert!(names.contains(&"elastic"), "{:?}", d.unseen);
        let u = d.unseen.iter().find(|u| u.effect == "elastic").unwrap();
        assert!(u.chi2_beyond_offsets < u.needed_chi2 && u.needed_chi2 >= 16.0, "{u:?}");
        let text = crate::report::summary_text(&d);
        assert!(text.contains("these rows cannot show elastic"), "{text}");
        assert!(text.contains("rows under roof load"), "{text}");

        let d = run(&truth, &RowDesign::default(), Noise::PRECISE, 300, 5);
        assert!(d.unseen.is_empty(), "{:?}", d.unseen);
        assert_eq!(needed_chi2(&SelectionRule::default(), 400), 16.0);
        assert_eq!(needed_chi2(&SelectionRule::default(), 4000), 40.0);
    }

    /// A small clearance with a small elastic part under a 2 mm reference: the withheld rows do
    /// not rule the elastic part out, so the verdict is clearance alone, whose interval then misses
    /// the truth (the clearance takes up the elastic part). The diagnosis says so: elastic is not
    /// ruled out, and with it the clearance reads within 0.05 mm of the truth.
    #[test]
    fn an_effect_not_ruled_out_that_moves_the_parameters_is_named() {
        let truth = Truth { clearance_mm: Some([0.53, 0.53]), elastic_mm_per_mn: Some([0.7, 0.7, 1.8]), ..Truth::NONE };
        let d = run(&truth, &RowDesign::default(), Noise::FIELD, 1200, 1);
        assert_eq!(d.verdict, vec!["clearance"]);
        let c = d.effects.iter().find(|e| e.name == "clearance").unwrap();
        let [lo, hi] = c.ci95["clearance_mm"];
        assert!(!(lo.unwrap()..=hi.unwrap()).contains(&0.53), "{:?}", c.ci95);
        let [x] = d.not_ruled_out.as_slice() else { panic!("{:?}", d.not_ruled_out) };
        assert_eq!((x.effect, x.model.as_str()), ("elastic", "clearance+elastic"));
        let shift = x.shifts.iter().find(|p| p.name == "clearance_mm").unwrap();
        assert!((shift.with_effect - 0.53).abs() < 0.05, "{shift:?}");
        assert!(
            x.heldout_chi2 < x.verdict_heldout_chi2 && x.verdict_heldout_chi2 - x.heldout_chi2 < x.tolerance_chi2,
            "{x:?}"
        );
        assert!(crate::report::summary_text(&d).contains("elastic is not ruled out"));
    }

    fn run(truth: &Truth, design: &RowDesign, noise: Noise, rows: usize, seed: u64) -> Diagnosis {
        let g = Geometry::paper();
        let mut rng = Rng::new(seed);
        let obs = generate(&g, design, truth, noise, rows, &mut rng).unwrap();
        diagnose(&g, &Dataset { rows: obs, skipped: Vec::new() }, &Options::default()).unwrap()
    }

    fn param(d: &Diagnosis, effect: &str, name: &str) -> f64 {
        d.effects.iter().find(|e| e.name == effect).and_then(|e| e.params.get(name).copied()).unwrap_or(f64::NAN)
    }

    /// Other masses and centres of gravity than the diagnosis assumes (canopy +30 %, its centre
    /// of gravity 250 mm further forward; shield -25 %), loads placed over a narrower band.
    fn mismatched_design() -> RowDesign {
        let m = MassParams::paper_defaults();
        RowDesign {
            masses: Some(MassParams {
                canopy_kg: 1.3 * m.canopy_kg,
                canopy_cg_mm: [m.canopy_cg_mm[0] + 250.0, 40.0],
                shield_kg: 0.75 * m.shield_kg,
                ..m
            }),
            load_from_tip_mm: (2300.0, 3100.0),
            ..RowDesign::default()
        }
    }

    /// A shield twice as heavy as the geometry file says, with a clearance: where the link forces
    /// are small their signs, and so the pins' sides, come out wrong from the file's weight. The
    /// diagnosis tries the shield at twice that weight, finds the withheld rows fit it better and
    /// uses it; the verdict and the clearance come out right. With the weight taken as it is
    /// (`keep_masses`) nothing is tried, and the verdict is wrong. A support of the file's masses
    /// keeps the file's weight.
    #[test]
    fn a_heavier_shield_is_tried_and_used() {
        let m = MassParams::paper_defaults();
        let heavy =
            RowDesign { masses: Some(MassParams { shield_kg: 2.0 * m.shield_kg, ..m }), ..RowDesign::default() };
        let truth = Truth { clearance_mm: Some([1.5, 1.5]), ..Truth::NONE };
        let d = run(&truth, &heavy, Noise::PRECISE, 400, 11);
        let text = crate::report::summary_text(&d);
        let w = d.shield_weight.as_ref().expect("weights are tried by default");
        assert!((w.used_kn / w.configured_kn - 2.0).abs() < 1e-9, "{w:?}\n{text}");
        assert!(w.excess_chi2 < -w.tolerance_chi2 && w.tried.len() == SHIELD_WEIGHT_FACTORS.len(), "{w:?}");
        assert_eq!(d.verdict, vec!["clearance"], "{text}");
        let c = param(&d, "clearance", "clearance_mm");
        assert!((c / 1.5 - 1.0).abs() < 0.1, "clearance {c}");
        assert!(text.contains("the shield weighs 78 kN here, 2.00 x the geometry file's 39 kN"), "{text}");

        let g = Geometry::paper();
        let obs = generate(&g, &heavy, &truth, Noise::PRECISE, 400, &mut Rng::new(11)).unwrap();
        let data = Dataset { rows: obs, skipped: Vec::new() };
        let kept = diagnose(&g, &data, &Options { keep_masses: true, ..Options::default() }).unwrap();
        assert!(kept.shield_weight.is_none());
        // The file's weight reads the clearance with a sensor offset and an elastic part beside it
        // and leaves four times the noise (measured: 1.21 mm against 0.3).
        assert_ne!(kept.verdict, d.verdict);
        assert!(kept.shrink.heldout_rms_h_mm_after > 2.0 * d.shrink.heldout_rms_h_mm_after, "{:?}", kept.shrink);

        let d = run(&truth, &RowDesign::default(), Noise::PRECISE, 400, 11);
        let w = d.shield_weight.as_ref().unwrap();
        assert_eq!((w.used_kn, w.excess_chi2), (w.configured_kn, 0.0), "{w:?}");
        assert_eq!(d.verdict, vec!["clearance"]);
    }

    #[test]
    fn null_datasets_name_nothing() {
        for (seed, noise) in [(1, Noise::PRECISE), (2, Noise::FIELD)] {
            let d = run(&Truth::NONE, &RowDesign::default(), noise, 200, seed);
            assert!(d.verdict.is_empty(), "seed {seed}: {:?}", d.verdict);
            assert!((d.noise.sigma_h_mm / noise.sigma_h_mm - 1.0).abs() < 0.2, "{:?}", d.noise);
        }
        // Other masses than assumed do not make a rigid support look deformed.
        let d = run(&Truth::NONE, &mismatched_design(), Noise::PRECISE, 200, 3);
        assert!(d.verdict.is_empty(), "{:?}", d.verdict);
    }

    #[test]
    fn compression_with_offsets_is_found_and_recovered() {
        let truth = Truth { beta_e_mpa: Some(1500.0), offsets_mm: Some([2.0, -3.0]), ..Truth::NONE };
        let d = run(&truth, &RowDesign::default(), Noise::PRECISE, 200, 4);
        assert_eq!(d.verdict, vec!["compression", "sensor_offset"]);
        let beta = param(&d, "compression", "beta_e_mpa");
        assert!((beta / 1500.0 - 1.0).abs() < 0.03, "beta {beta}");
        assert!((param(&d, "sensor_offset", "front_offset_mm") - 2.0).abs() < 0.2);
        assert!((param(&d, "sensor_offset", "rear_offset_mm") + 3.0).abs() < 0.2);
        assert!(d.shrink.heldout_rms_h_mm_after < 1.3 * 0.3, "{:?}", d.shrink);
        assert!(d.shrink.heldout_rms_h_mm_before > 5.0);
    }

    /// Clearance of two different classes and elasticity with unequal links, generated with
    /// other masses than the diagnosis assumes: still named, clearance close to the mean.
    #[test]
    fn mismatched_clearance_and_elastic() {
        let truth = Truth { clearance_mm: Some([0.8, 1.2]), elastic_mm_per_mn: Some([1.5, 0.9, 1.2]), ..Truth::NONE };
        let d = run(&truth, &mismatched_design(), Noise::PRECISE, 300, 5);
        assert_eq!(d.verdict, vec!["clearance", "elastic"], "{}", crate::report::summary_text(&d));
        let c = param(&d, "clearance", "clearance_mm");
        assert!((c / 1.0 - 1.0).abs() < 0.35, "clearance {c}");
        assert!(d.shrink.heldout_rms_h_mm_after < 1.5 * 0.3, "{:?}", d.shrink);
    }

    /// Clearance of two classes 0.6 mm apart (101 mm pins 0.8 mm, 140 mm pins 1.4 mm): the one
    /// fitted clearance is the mix `large_pin_weight` states, inside its interval, and the text
    /// says what the mix is and how alike the classes' signatures are.
    #[test]
    fn the_fitted_clearance_is_the_stated_mix_of_the_pin_classes() {
        let (c100, c139) = (0.8, 1.4);
        let truth = Truth { clearance_mm: Some([c100, c139]), ..Truth::NONE };
        let d = run(&truth, &RowDesign::default(), Noise::PRECISE, 400, 8);
        assert_eq!(d.verdict, vec!["clearance"], "{}", crate::report::summary_text(&d));
        let e = d.effects.iter().find(|e| e.name == "clearance").expect("every candidate is reported");
        let w = e.params[LARGE_PIN_WEIGHT];
        assert!((0.05..0.95).contains(&w), "weight {w}");
        assert!(e.params[PIN_CLASS_CORRELATION] > 0.9, "{:?}", e.params);
        let [lo, hi] = e.ci95["clearance_mm"].map(|b| b.expect("a bounded interval"));
        let mix = w * c139 + (1.0 - w) * c100;
        assert!(lo <= mix && mix <= hi, "mix {mix} outside {lo} .. {hi}");
        let text = crate::report::summary_text(&d);
        assert!(text.contains(&format!("the 140 mm pins A, C weigh {w:.2}")), "{text}");
        // The radial clearance is half the diametral one, its interval too.
        assert_eq!(e.params[RADIAL_CLEARANCE], 0.5 * e.params[DIAMETRAL_CLEARANCE]);
        assert_eq!(e.ci95[RADIAL_CLEARANCE], [Some(0.5 * lo), Some(0.5 * hi)]);
        assert!(text.contains("diametral: hole minus pin; radial_clearance_mm"), "{text}");
    }

    /// Clearance alone: the elastic compliances, pushed negative by the fit, sit at their bound
    /// in every fit with elastic, and a parameter held at its bound cannot trade off against
    /// another effect's: nothing is called confounded or unidentifiable on account of it.
    #[test]
    fn a_compliance_at_its_bound_confounds_nothing() {
        let truth = Truth { clearance_mm: Some([1.2, 1.2]), ..Truth::NONE };
        let d = run(&truth, &RowDesign::default(), Noise::PRECISE, 300, 8);
        assert_eq!(d.verdict, vec!["clearance"], "{}", crate::report::summary_text(&d));
        let elastic = d.effects.iter().find(|e| e.name == "elastic").expect("every candidate is reported");
        assert!(!elastic.at_bound.is_empty(), "{}", crate::report::summary_text(&d));
        assert!(d.ambiguities.is_empty(), "{:?}", d.ambiguities);
        assert!(d.effects.iter().all(|e| e.identifiable && e.confounded_with.is_empty()), "{:?}", d.effects);
    }

    /// Clearance of 2 mm leaves some rows with more than one pin side in equilibrium: they are
    /// named, and the withheld error over the others is reported beside the one over all rows.
    #[test]
    fn rows_with_one_pin_equilibrium_are_scored_apart() {
        let truth = Truth { clearance_mm: Some([2.0, 2.0]), ..Truth::NONE };
        let d = run(&truth, &RowDesign::default(), Noise::PRECISE, 400, 10);
        assert_eq!(d.verdict, vec!["clearance"], "{}", crate::report::summary_text(&d));
        assert!(!d.indeterminate_pin_lines.is_empty());
        let one: Vec<[f64; 2]> = d.points.iter().filter(|p| p.pin_equilibria == 1).map(|p| p.after).collect();
        assert_eq!(one.len(), d.rows_used - d.indeterminate_pin_lines.len());
        let (h, p) = heldout_rms(&one);
        assert_eq!(d.shrink.heldout_rms_after_one_pin_equilibrium, Some([h, p]));
        let text = crate::report::summary_text(&d);
        assert!(text.contains(&format!("{} rows with one pin equilibrium", one.len())), "{text}");
        // Those rows, and only those, carry the spread of their sides' poses, named in the text.
        assert!(d.points.iter().all(|p| (p.pin_equilibria == 1) == (p.pin_spread == [0.0; 2])));
        let widest = d.points.iter().map(|p| 2.0 * p.pin_spread[0]).fold(0.0, f64::max);
        assert!(widest > 0.0 && text.contains(&format!("up to {widest:.1} mm between sides")), "{text}");
        // Without clearance there is nothing to score apart.
        let d = run(&Truth { beta_e_mpa: Some(1500.0), ..Truth::NONE }, &RowDesign::default(), Noise::PRECISE, 200, 10);
        assert!(d.indeterminate_pin_lines.is_empty());
        assert_eq!(d.shrink.heldout_rms_after_one_pin_equilibrium, None);
    }

    /// Rows sorted by height: each withheld block is a height band the fit never saw.
    #[test]
    fn extrapolating_blocks_with_field_noise() {
        let truth = Truth { beta_e_mpa: Some(2000.0), ..Truth::NONE };
        let design = RowDesign { sorted_by_height: true, ..mismatched_design() };
        let d = run(&truth, &design, Noise::FIELD, 300, 6);
        assert_eq!(d.verdict, vec!["compression"], "{}", crate::report::summary_text(&d));
        let beta = param(&d, "compression", "beta_e_mpa");
        assert!((beta / 2000.0 - 1.0).abs() < 0.1, "beta {beta}");
    }

    /// One load for every row: compression looks like a sensor offset (the column stiffness
    /// still varies a little with height); the diagnosis must say so or tell them apart, never
    /// silently name both.
    #[test]
    fn constant_load_confounds_compression_and_offset() {
        let truth = Truth { beta_e_mpa: Some(1820.0), ..Truth::NONE };
        let design =
            RowDesign { roof_load_kn: (3000.0, 3001.0), load_from_tip_mm: (2700.0, 2701.0), ..RowDesign::default() };
        let d = run(&truth, &design, Noise::FIELD, 200, 7);
        let flagged =
            d.ambiguities.iter().any(|a| a.effects.contains(&"compression") && a.effects.contains(&"sensor_offset"));
        assert!(d.verdict.len() == 1, "{}", crate::report::summary_text(&d));
        assert!(flagged || d.verdict == vec!["compression"], "{}", crate::report::summary_text(&d));
        if flagged {
            let a = d.ambiguities.iter().find(|a| a.effects.contains(&"compression")).unwrap();
            assert!(a.separate_by.contains("vary the load"));
        }
    }

    #[test]
    fn too_few_rows_is_a_clear_error() {
        let g = Geometry::paper();
        let mut rng = Rng::new(8);
        let obs = generate(&g, &RowDesign::default(), &Truth::NONE, Noise::PRECISE, 12, &mut rng).unwrap();
        let e = diagnose(&g, &Dataset { rows: obs, skipped: Vec::new() }, &Options::default()).unwrap_err();
        assert!(matches!(e, DiagnoseError::TooFewRows { usable: 12, .. }), "{e}");
        assert!(e.to_string().contains("at least"));
    }

    /// A face log of two supports whose length sensors are off by different amounts: diagnosed
    /// together, each support gets its own offsets (the physics shared) and the summary says so;
    /// each picked out alone gets its own offsets too.
    #[test]
    fn supports_get_their_own_offsets_together_and_alone() {
        let g = Geometry::paper();
        let mut rng = Rng::new(21);
        let mut rows = Vec::new();
        let truth = [("A", [2.0, -1.0]), ("B", [-1.5, 2.5])];
        for (id, o) in truth {
            let truth = Truth { offsets_mm: Some(o), ..Truth::NONE };
            let obs = generate(&g, &RowDesign::default(), &truth, Noise::PRECISE, 150, &mut rng).unwrap();
            rows.extend(obs.into_iter().map(|r| Observation { support: Some(id.into()), ..r }));
        }
        // Interleaved as in a log that writes every support each cycle.
        let (a, b) = rows.split_at(150);
        let rows: Vec<Observation> = a.iter().zip(b).flat_map(|(x, y)| [x.clone(), y.clone()]).collect();
        let data = Dataset { rows, skipped: Vec::new() };
        let both = diagnose(&g, &data, &Options::default()).unwrap();
        assert_eq!(both.supports, vec!["A", "B"]);
        let text = crate::report::summary_text(&both);
        assert!(
            text.contains("rows of 2 supports (A, B): each support's sensor offsets and roof contact fitted"),
            "{text}"
        );
        assert_eq!(both.verdict, vec!["sensor_offset"], "{text}");
        // The issue's recovery target for offsets, 0.5 mm (the fit's 95 % intervals here are
        // +-0.2 mm front and +-0.3 mm rear from 150 rows).
        let e = both.effects.iter().find(|e| e.name == "sensor_offset").unwrap();
        let got: Vec<(&str, [f64; 2])> =
            e.by_support.iter().map(|o| (o.support.as_str(), [o.front_offset_mm, o.rear_offset_mm])).collect();
        assert_eq!(got.iter().map(|g| g.0).collect::<Vec<_>>(), vec!["A", "B"]);
        for ((_, got), (id, want)) in got.iter().zip(truth) {
            assert!((got[0] - want[0]).abs() < 0.5 && (got[1] - want[1]).abs() < 0.5, "{id}: {got:?}\n{text}");
        }
        // Each support's intervals are the linear least-squares bound of its own rows: the
        // information matrix sum J^T W J of the attitude Jacobian (central differences of the
        // kinematics at the known lengths, an offset moving h and pitch by -J) with the
        // generator's noise, W = diag(1/0.3^2, 1/0.03^2). The fit's intervals use the estimated
        // noise; 300 residuals per support put that estimate within a few % of the true one.
        for o in &e.by_support {
            let mut info = nalgebra::Matrix2::<f64>::zeros();
            for r in data.rows.iter().filter(|r| r.support.as_deref() == Some(o.support.as_str())) {
                let at = |s1: f64, s2: f64| {
                    let p = g.forward_cold(s1, s2).pose.unwrap();
                    nalgebra::Vector2::new(p.height_mm / 0.3, p.pitch_deg() / 0.03)
                };
                let step = 0.01;
                let (s1, s2) = (r.s_front_mm, r.s_rear_mm);
                let j = nalgebra::Matrix2::from_columns(&[
                    (at(s1 + step, s2) - at(s1 - step, s2)) / (2.0 * step),
                    (at(s1, s2 + step) - at(s1, s2 - step)) / (2.0 * step),
                ]);
                info += j.transpose() * j;
            }
            let cov = info.try_inverse().unwrap();
            for (ci, var) in [(o.front_ci95, cov[(0, 0)]), (o.rear_ci95, cov[(1, 1)])] {
                let half = 0.5 * (ci[1].unwrap() - ci[0].unwrap());
                let bound = Z95 * var.sqrt();
                assert!((half / bound - 1.0).abs() < 0.1, "support {}: +-{half} against +-{bound}", o.support);
            }
        }
        assert!(text.contains("per support, front / rear offset (mm): [A] +"), "{text}");
        assert!(!text.contains("known only to more than"), "{text}");
        // A support with a handful of rows gets wide intervals, and the summary says so.
        let of = |id: &'static str| data.rows.iter().filter(move |r| r.support.as_deref() == Some(id));
        let few = Dataset { rows: of("A").chain(of("B").take(6)).cloned().collect(), skipped: Vec::new() };
        let d = diagnose(&g, &few, &Options::default()).unwrap();
        let t = crate::report::summary_text(&d);
        assert!(
            t.contains("! 1 of 2 supports' offsets known only to more than +-0.5 mm (95 %): B; the widest [B] +-"),
            "{t}"
        );
        assert!(t.contains(" from 6 rows. More rows of these supports pin them"), "{t}");
        // Where: each support's rows apart, 150 each, both off by their own offsets before and
        // within the noise after.
        let by: Vec<(&str, usize)> = both.where_.by_support.iter().map(|x| (x.support.as_str(), x.rows.n)).collect();
        assert_eq!(by, vec![("A", 150), ("B", 150)]);
        assert!(both.where_.by_support.iter().all(|x| x.rows.rms_h_mm > 1.0 && x.rows.after_rms_h_mm < 0.5), "{text}");
        assert!(text.contains("  support        [A] "), "{text}");
        for (id, o) in truth {
            let d = diagnose(&g, &data.only_support(id).unwrap(), &Options::default()).unwrap();
            assert_eq!(d.verdict, vec!["sensor_offset"], "{id}");
            assert_eq!(d.supports, vec![id]);
            assert!(d.where_.by_support.is_empty());
            assert!(d.effects.iter().all(|e| e.by_support.is_empty()));
            assert!(crate::report::summary_text(&d).contains(&format!("skipped, support {id}\n")));
            assert!((param(&d, "sensor_offset", "front_offset_mm") - o[0]).abs() < 0.5, "{id}");
            assert!((param(&d, "sensor_offset", "rear_offset_mm") - o[1]).abs() < 0.5, "{id}");
        }
    }

    /// Rows without a `support` value beside rows with one are a group of their own, after the
    /// named supports; rows all of one support, or none named, are one group; and the withheld
    /// blocks of each group are its own contiguous fifths, in time order where it is known.
    #[test]
    fn support_groups_and_their_blocks() {
        let g = Geometry::paper();
        let mut rng = Rng::new(5);
        let obs = generate(&g, &RowDesign::default(), &Truth::NONE, Noise::PRECISE, 30, &mut rng).unwrap();
        let sens = Sensitivity::new(&g).unwrap();
        let label = |ids: &[Option<&str>]| {
            let rows: Vec<Observation> = obs
                .iter()
                .zip(ids.iter().cycle())
                .map(|(r, id)| Observation { support: id.map(str::to_string), ..r.clone() })
                .collect();
            let data = Dataset { rows, skipped: Vec::new() };
            let (mut rows, bad) = prepare(&g, &sens, &data.rows);
            assert!(bad.is_empty());
            let labels = support_groups(&data, &mut rows);
            let n = labels.len();
            (labels, rows.iter().map(|r| r.group).collect::<Vec<_>>(), blocks(&data, &rows, n, 5).0)
        };
        let (labels, groups, _) = label(&[Some("B"), None, Some("A")]);
        assert_eq!(labels, vec!["B", "A", "-"]);
        assert_eq!(&groups[..6], &[0, 2, 1, 0, 2, 1]);
        for ids in [&[None][..], &[Some("7")]] {
            let (labels, groups, fold) = label(ids);
            assert_eq!(labels, vec![ids[0].unwrap_or("-")]);
            assert!(groups.iter().all(|&k| k == 0));
            assert_eq!(fold, (0..30).map(|i| i / 6).collect::<Vec<_>>());
        }
        // Two supports interleaved: each one's 15 rows cut in blocks of 3.
        let (labels, _, fold) = label(&[Some("A"), Some("B")]);
        assert_eq!(labels, vec!["A", "B"]);
        assert_eq!(fold, (0..30).map(|i| (i / 2) / 3).collect::<Vec<_>>());
        // Rows written out of time order (here reversed) are cut in `t_s` order, so a block is
        // still a stretch of time; with a row without `t_s`, in file order.
        let cut = |rows: Vec<Observation>| {
            let data = Dataset { rows, skipped: Vec::new() };
            let (mut rows, _) = prepare(&g, &sens, &data.rows);
            let n = support_groups(&data, &mut rows).len();
            blocks(&data, &rows, n, 5)
        };
        assert_eq!(cut(obs.clone()).1, "t_s");
        let reversed: Vec<Observation> = obs.iter().rev().cloned().collect();
        assert_eq!(cut(reversed.clone()).0, (0..30).map(|i| (29 - i) / 6).collect::<Vec<_>>());
        let mut untimed = reversed;
        untimed[7].t_s = None;
        assert_eq!(cut(untimed), ((0..30).map(|i| i / 6).collect::<Vec<_>>(), "file"));
    }

    /// A support's rows written one support after the other (two logs put end to end): the
    /// withheld blocks cut each support's rows, so every block is predicted by a fit that has
    /// seen that support's sensors; and a shared compression is found beside the offsets.
    #[test]
    fn supports_one_after_the_other_share_the_physics() {
        let g = Geometry::paper();
        let mut rng = Rng::new(23);
        let mut rows = Vec::new();
        let offsets = [("7", [1.5, 0.0]), ("8", [-1.0, 1.0]), ("9", [0.0, -2.0])];
        for (id, o) in offsets {
            let truth = Truth { offsets_mm: Some(o), beta_e_mpa: Some(1500.0), ..Truth::NONE };
            let obs = generate(&g, &RowDesign::default(), &truth, Noise::PRECISE, 140, &mut rng).unwrap();
            rows.extend(obs.into_iter().map(|r| Observation { support: Some(id.into()), ..r }));
        }
        for (i, r) in rows.iter_mut().enumerate() {
            r.line = i + 2;
        }
        let d = diagnose(&g, &Dataset { rows, skipped: Vec::new() }, &Options::default()).unwrap();
        let text = crate::report::summary_text(&d);
        assert_eq!(d.verdict, vec!["compression", "sensor_offset"], "{text}");
        assert!((param(&d, "compression", "beta_e_mpa") / 1500.0 - 1.0).abs() < 0.1, "{text}");
        let e = d.effects.iter().find(|e| e.name == "sensor_offset").unwrap();
        assert_eq!(e.by_support.len(), 3, "{text}");
        for (o, (id, want)) in e.by_support.iter().zip(offsets) {
            assert_eq!(o.support, id);
            assert!((o.front_offset_mm - want[0]).abs() < 0.5 && (o.rear_offset_mm - want[1]).abs() < 0.5, "{text}");
        }
        assert!(d.shrink.heldout_rms_h_mm_after < 1.3 * 0.3, "{text}");
    }

    /// Three blunders of the reference (+-25 mm) in a compression dataset are left out as
    /// misreads, with their lines and reasons, and the diagnosis is that of the rows without
    /// them; a clean dataset loses none; and where a tenth of the rows are that far off (more
    /// than [`MISREAD_MAX_SHARE`]), none is left out, as that is no misread.
    #[test]
    fn misreads_of_the_reference_are_left_out() {
        let g = Geometry::paper();
        let truth = Truth { beta_e_mpa: Some(1600.0), ..Truth::NONE };
        let mut rng = Rng::new(31);
        let clean = generate(&g, &RowDesign::default(), &truth, Noise::PRECISE, 200, &mut rng).unwrap();
        let lines: Vec<usize> = clean.iter().map(|r| r.line).collect();
        let with_blunders = |every: usize| {
            let rows: Vec<Observation> = clean
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let bad = i % every == every / 2;
                    let dh = if bad { if i % 2 == 0 { 25.0 } else { -25.0 } } else { 0.0 };
                    Observation { h_meas_mm: r.h_meas_mm + dh, ..r.clone() }
                })
                .collect();
            Dataset { rows, skipped: Vec::new() }
        };
        let base = diagnose(&g, &Dataset { rows: clean.clone(), skipped: Vec::new() }, &Options::default()).unwrap();
        assert!(base.misread_lines.is_empty(), "{:?}", base.misread_lines);
        assert_eq!(base.verdict, vec!["compression"]);

        let d = diagnose(&g, &with_blunders(70), &Options::default()).unwrap();
        let expected: Vec<usize> = (0..200).filter(|i| i % 70 == 35).map(|i| lines[i]).collect();
        assert_eq!(d.misread_lines, expected);
        assert_eq!(d.rows_used, 197);
        assert!(d.skipped.iter().filter(|k| k.reason.contains("misread")).count() == 3, "{:?}", d.skipped);
        let text = crate::report::summary_text(&d);
        let named = format!(
            "3 of them left out as misreads of the reference (lines {}, {}, {})",
            expected[0], expected[1], expected[2]
        );
        assert!(text.contains(&named), "{text}");
        assert_eq!(d.verdict, base.verdict);
        let beta = param(&d, "compression", "beta_e_mpa");
        assert!((beta / 1600.0 - 1.0).abs() < 0.03, "beta {beta}");
        assert!(d.shrink.heldout_rms_h_mm_after < 1.3 * 0.3, "{:?}", d.shrink);

        let many = diagnose(&g, &with_blunders(10), &Options::default()).unwrap();
        assert!(many.misread_lines.is_empty() && many.rows_used == 200, "{:?}", many.misread_lines);
    }

    #[test]
    fn json_has_the_issue_keys() {
        let d =
            run(&Truth { offsets_mm: Some([1.5, 1.0]), ..Truth::NONE }, &RowDesign::default(), Noise::PRECISE, 100, 9);
        let v = serde_json::to_value(&d).unwrap();
        for k in ["verdict", "baseline", "shrink", "effects", "where"] {
            assert!(v.get(k).is_some(), "missing {k}");
        }
        for k in ["rms_h_mm", "rms_pitch_deg"] {
            assert!(v["baseline"][k].is_number());
        }
        for k in [
            "heldout_rms_h_mm_before",
            "heldout_rms_h_mm_after",
            "heldout_rms_pitch_deg_before",
            "heldout_rms_pitch_deg_after",
        ] {
            assert!(v["shrink"][k].is_number(), "{k}");
        }
        assert!(v["shrink"].get("heldout_rms_after_one_pin_equilibrium").is_some());
        assert!(v["shrink"].get("heldout_rms_after_from_inputs").is_some());
        assert!(v["pin_sides_against_statics_lines"].is_array());
        let e = &v["effects"][0];
        for k in ["name", "selected", "params", "identifiable", "heldout_rms_h_mm"] {
            assert!(e.get(k).is_some(), "effects[0].{k}");
        }
        assert_eq!(v["verdict"], serde_json::json!(["sensor_offset"]));
        // The generator's rows carry `t_s`: the blocks follow it.
        assert_eq!(v["block_order"], "t_s");
        // The shield weights tried: the file's used (its masses are the generator's), the two
        // others with their verdicts and scores.
        let w = &v["shield_weight"];
        assert_eq!(w["used_kn"], w["configured_kn"]);
        assert_eq!(w["tried"].as_array().map(Vec::len), Some(SHIELD_WEIGHT_FACTORS.len()));
        for k in ["factor", "shield_kn", "verdict", "excess_chi2", "tolerance_chi2", "as_good"] {
            assert!(w["tried"][0].get(k).is_some(), "shield_weight.tried[0].{k}");
        }
    }

    /// The report: the Markdown, its ten plots (residual of each channel against height, load
    /// and load position; each effect alone) and the per-row residuals, one CSV line per used row
    /// with the row's input line and the diagnosis's numbers.
    #[test]
    fn report_has_the_plots_and_the_residuals() {
        let d =
            run(&Truth { offsets_mm: Some([1.5, 1.0]), ..Truth::NONE }, &RowDesign::default(), Noise::PRECISE, 100, 9);
        let files = crate::report::report_files(&d);
        let names: Vec<&str> = files.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names[0], "report.md");
        assert_eq!(names.iter().filter(|n| n.ends_with(".svg")).count(), 10, "{names:?}");
        let (_, csv) = files.iter().find(|(n, _)| n == "residuals.csv").expect("residuals.csv");
        let mut lines = csv.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header.len(), 25, "{header:?}");
        let col = |name: &str| header.iter().position(|h| *h == name).unwrap_or_else(|| panic!("no {name}"));
        let body: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
        assert_eq!(body.len(), d.rows_used);
        for (row, p) in body.iter().zip(&d.points) {
            assert_eq!(row.len(), header.len());
            assert_eq!(row[col("line")].parse::<usize>().unwrap(), p.line);
            let before: f64 = row[col("before_h_mm")].parse().unwrap();
            let after: f64 = row[col("after_h_mm")].parse().unwrap();
            assert!((before - p.before[0]).abs() < 1e-4 && (after - p.after[0]).abs() < 1e-4);
            let from_inputs: f64 = row[col("after_from_inputs_h_mm")].parse().unwrap();
            assert!((from_inputs - p.after_from_inputs[0]).abs() < 1e-4);
            assert!(row[col("sensor_offset_pitch_deg")].parse::<f64>().is_ok());
            let spread: f64 = row[col("pin_spread_h_mm")].parse().unwrap();
            assert!((spread - p.pin_spread[0]).abs() < 1e-4);
        }
    }
}
