//! The blind check: make N datasets with a hidden random choice of effects (none, each single
//! effect, some pairs), random parameters and noise, diagnose each without telling, and score
//! the verdicts and the parameter recovery.
//!
//! The datasets come from a [`DatasetSource`]; [`SyntheticSource`] is the diagnosis's own
//! generator ([`crate::synth`], *not* independent); [`crate::twin_source::TwinSource`] is the
//! project's digital twin (independent, the default of `shieldpose diagnose --blind-check`).

use crate::DiagnoseError;
use crate::input::{Dataset, Observation};
use crate::model::Effect;
use crate::select::{DIAMETRAL_CLEARANCE, Diagnosis, LARGE_PIN_WEIGHT, LINK_COMPLIANCE, Options, diagnose};
use crate::synth::{Noise, Rng, RowDesign, Truth, generate};
use serde::Serialize;
use shieldpose_kinematics::Geometry;
use std::collections::BTreeMap;

/// Something that makes a dataset for a hidden truth.
pub trait DatasetSource {
    /// Short name for the report.
    fn name(&self) -> &str;
    /// Whether the source is independent of the diagnosis's own effect models.
    fn independent(&self) -> bool;
    /// Draws the hidden parameters of `effects` (in the diagnosis's meanings, see [`Truth`]). The
    /// default is [`Truth::draw`]; a source whose parameters have other meanings or ranges (the
    /// twin's) draws its own.
    fn draw_truth(&mut self, effects: &[Effect], rng: &mut Rng) -> Truth {
        Truth::draw(effects, rng)
    }
    /// One dataset with the effects of `truth`, reference noise `noise`, from `seed`.
    ///
    /// # Errors
    /// Whatever the source cannot make.
    fn dataset(&mut self, truth: &Truth, noise: Noise, seed: u64) -> Result<Dataset, DiagnoseError>;
}

/// The diagnosis's own synthetic generator as a [`DatasetSource`].
#[derive(Debug, Clone)]
pub struct SyntheticSource {
    /// Geometry the generator uses (masses may differ from the diagnosis's via `design`).
    pub geometry: Geometry,
    /// Row layout.
    pub design: RowDesign,
    /// Rows per dataset.
    pub rows: usize,
}

impl DatasetSource for SyntheticSource {
    fn name(&self) -> &str {
        "synthetic (the diagnosis's own generator, not independent)"
    }

    fn independent(&self) -> bool {
        false
    }

    fn dataset(&mut self, truth: &Truth, noise: Noise, seed: u64) -> Result<Dataset, DiagnoseError> {
        let mut rng = Rng::new(seed);
        let rows = generate(&self.geometry, &self.design, truth, noise, self.rows, &mut rng)?;
        Ok(Dataset { rows, skipped: Vec::new() })
    }
}

/// Several supports of one type in each blind dataset, as in a face log: `supports` datasets of
/// `inner`'s for the same hidden physics (with whatever scatter `inner` draws per dataset, such
/// as the twin's masses), interleaved row by row, the supports labelled `1, 2, ...` in the
/// `support` column. Where the truth has sensor offsets, each support's are drawn apart
/// ([`Truth::support_offsets_mm`]): each support has its own sensors. Why: the diagnosis fits
/// each support's offsets with the physics shared, and this checks that on data it did not make.
pub struct MultiSupport<'a> {
    /// Source of each support's rows (its row count is per support).
    pub inner: &'a mut dyn DatasetSource,
    /// Supports per dataset (at least 2).
    pub supports: usize,
    name: String,
}

impl<'a> MultiSupport<'a> {
    /// `supports` supports of `inner`'s per dataset.
    pub fn new(inner: &'a mut dyn DatasetSource, supports: usize) -> Self {
        let name = format!("{}, {supports} supports per dataset", inner.name());
        MultiSupport { inner, supports, name }
    }
}

impl DatasetSource for MultiSupport<'_> {
    fn name(&self) -> &str {
        &self.name
    }

    fn independent(&self) -> bool {
        self.inner.independent()
    }

    fn draw_truth(&mut self, effects: &[Effect], rng: &mut Rng) -> Truth {
        let mut t = self.inner.draw_truth(effects, rng);
        if t.offsets_mm.is_some() {
            t.support_offsets_mm = (0..self.supports)
                .filter_map(|_| self.inner.draw_truth(&[Effect::SensorOffset], rng).offsets_mm)
                .collect();
            let n = t.support_offsets_mm.len().max(1) as f64;
            let mean = |k: usize| t.support_offsets_mm.iter().map(|o| o[k]).sum::<f64>() / n;
            t.offsets_mm = Some([mean(0), mean(1)]);
        }
        t
    }

    fn dataset(&mut self, truth: &Truth, noise: Noise, seed: u64) -> Result<Dataset, DiagnoseError> {
        let mut rng = Rng::new(seed);
        let mut each = Vec::with_capacity(self.supports);
        for k in 0..self.supports {
            let mut tk = truth.clone();
            tk.support_offsets_mm = Vec::new();
            if let Some(o) = truth.support_offsets_mm.get(k) {
                tk.offsets_mm = Some(*o);
            }
            let d = self.inner.dataset(&tk, noise, rng.next_u64())?;
            each.push(d.rows.into_iter().map(move |r| Observation { support: Some((k + 1).to_string()), ..r }));
        }
        let mut rows = Vec::new();
        loop {
            let before = rows.len();
            rows.extend(each.iter_mut().filter_map(Iterator::next));
            if rows.len() == before {
                break;
            }
        }
        // Lines as the CSV of these rows would number them (the header is line 1).
        for (i, r) in rows.iter_mut().enumerate() {
            r.line = i + 2;
        }
        Ok(Dataset { rows, skipped: Vec::new() })
    }
}

/// Every subset of the four effects, none to all (`--blind-scenarios every-subset`): beyond the
/// issue's [`SCENARIOS`], compression with elastic deformation (which the pairs leave out,
/// and which the data confound most, both growing with the load), the triples and all four.
pub const EVERY_SUBSET: [&[Effect]; 16] = [
    &[],
    &[Effect::Compression],
    &[Effect::Clearance],
    &[Effect::Elastic],
    &[Effect::SensorOffset],
    &[Effect::Compression, Effect::Clearance],
    &[Effect::Compression, Effect::Elastic],
    &[Effect::Compression, Effect::SensorOffset],
    &[Effect::Clearance, Effect::Elastic],
    &[Effect::Clearance, Effect::SensorOffset],
    &[Effect::Elastic, Effect::SensorOffset],
    &[Effect::Compression, Effect::Clearance, Effect::Elastic],
    &[Effect::Compression, Effect::Clearance, Effect::SensorOffset],
    &[Effect::Compression, Effect::Elastic, Effect::SensorOffset],
    &[Effect::Clearance, Effect::Elastic, Effect::SensorOffset],
    &[Effect::Compression, Effect::Clearance, Effect::Elastic, Effect::SensorOffset],
];

/// The hidden scenarios of the blind check: none, each single effect, and five pairs
/// (all but compression with elastic), in [`EVERY_SUBSET`]'s order.
pub const SCENARIOS: [&[Effect]; 10] = [
    EVERY_SUBSET[0],
    EVERY_SUBSET[1],
    EVERY_SUBSET[2],
    EVERY_SUBSET[3],
    EVERY_SUBSET[4],
    EVERY_SUBSET[5],
    EVERY_SUBSET[7],
    EVERY_SUBSET[8],
    EVERY_SUBSET[9],
    EVERY_SUBSET[10],
];

/// What a blind check runs: how many datasets, at which reference noise, from which seed, each
/// with a hidden truth drawn uniformly from `scenarios`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BlindRun<'a> {
    /// Number of datasets.
    pub datasets: usize,
    /// The reference's noise.
    pub noise: Noise,
    /// Seed of the run (truths and datasets).
    pub seed: u64,
    /// The hidden scenarios to draw from ([`SCENARIOS`] or [`EVERY_SUBSET`]).
    pub scenarios: &'a [&'a [Effect]],
}

/// One diagnosed dataset.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlindCase {
    /// Seed of the dataset.
    pub seed: u64,
    /// Rows the diagnosis used.
    pub rows: usize,
    /// Hidden truth.
    pub truth: Truth,
    /// Truth label (`rigid` for none).
    pub truth_label: String,
    /// Verdict label.
    pub verdict_label: String,
    /// Whether the verdict equals the truth.
    pub exact: bool,
    /// Withheld height RMS after correction over the true noise, the pins of a row whose side
    /// the statics leave open in the state its reference shows
    /// ([`crate::select::Shrink::heldout_rms_h_mm_after`]).
    pub heldout_h_over_noise: f64,
    /// The same with every row's pins where the statics expect them: the prediction from the
    /// inputs alone ([`crate::select::Shrink::heldout_rms_after_from_inputs`]; information, not
    /// a target).
    pub heldout_h_over_noise_from_inputs: f64,
    /// The same over the rows whose pins have exactly one side in equilibrium (all rows but
    /// [`Diagnosis::indeterminate_pin_lines`]): what is left where the inputs determine the pose.
    pub heldout_h_over_noise_determinate: f64,
    /// Withheld height error after correction over the uncertainty the diagnosis states for each
    /// row, over all rows: the RMS of `after_from_inputs_h / sqrt(noise^2 + spread^2)` (the
    /// prediction from the inputs alone, [`crate::select::RowPoint::after_from_inputs`]), with
    /// the true noise and the row's pin-side spread ([`crate::select::RowPoint::pin_spread`],
    /// from the poses of the sides, not from the residuals). About 1 where the diagnosis knows
    /// how far it can trust each row, rows of uncertain pin side included; above 1 where it
    /// claims more than it knows. Equal to [`Self::heldout_h_over_noise_from_inputs`] where every
    /// row has one pin side. Information, not a target.
    pub heldout_h_over_stated: f64,
    /// Relative error of beta_e when compression is true and named.
    pub beta_rel_error: Option<f64>,
    /// Relative error of the clearance (vs the mean of both classes) when true and named.
    pub clearance_rel_error: Option<f64>,
    /// Largest sensor offset error (mm) when true and named.
    pub offset_abs_error_mm: Option<f64>,
    /// Fitted link compliance over the true mean link compliance, when elastic is true and named
    /// (information only: for the twin the elastic models do not map 1:1).
    pub link_compliance_ratio: Option<f64>,
    /// Whether the true beta_e lies in the fit's 95 % interval (when true and named).
    pub beta_in_ci95: Option<bool>,
    /// Whether the true clearance lies in the fit's 95 % interval, as the mix of the two pin
    /// classes the fitted value stands for on this data: `w c139 + (1 - w) c100`, `w` the
    /// diagnosis's `large_pin_weight`. The interval is the statistical one of that mix; how far
    /// the mix is from the classes' mean is in [`Self::clearance_rel_error`], which the target
    /// judges. Against the mean, the precise reference's intervals (about +-1.5 %) miss a mix
    /// that the draws put a few per cent away (each class within 15 % of a common value), so
    /// coverage would measure the draws, not the interval.
    pub clearance_in_ci95: Option<bool>,
    /// Of the dataset's supports, how many had both true sensor offsets inside their fit's 95 %
    /// intervals, as (inside, supports). Counted per support, not per dataset: with K supports the
    /// chance that all K hold their truth is about 0.95^K even when every interval is right (the
    /// front and rear offsets' errors are nearly one; 4 supports: 0.81).
    pub offsets_in_ci95: Option<(usize, usize)>,
    /// Rows the diagnosis left out as misreads of the reference ([`Diagnosis::misread_lines`]):
    /// a blind source makes no blunders, so with normal noise each is a good row lost (with the
    /// twin's heavy-tailed noise, [`crate::twin_source::TwinDesign::noise_dof`], some rows are
    /// as far off as a blunder).
    pub misreads: usize,
    /// Withheld blocks the diagnosis found it could only extrapolate to and left out of the
    /// selection ([`Diagnosis::blind_blocks`]): none where the source's rows are independent.
    pub blocks_left_out: usize,
    /// The effects the diagnosis named as not ruled out, each moving the verdict's parameters
    /// ([`Diagnosis::not_ruled_out`]). One in the truth is a warning that was due (the verdict
    /// missed it); one that is not is a caution that cost nothing but a line.
    pub not_ruled_out: Vec<&'static str>,
    /// The shield weight the diagnosis used over the geometry file's ([`crate::select::ShieldWeight`]):
    /// 1 where it kept the file's.
    pub shield_weight_factor: f64,
    /// Whether the summary said the verdict hangs on the shield's weight
    /// ([`crate::select::ShieldWeightTrial::as_good`]).
    pub hangs_on_shield_weight: bool,
}

/// Summary of a blind check.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BlindReport {
    /// Source name.
    pub source: String,
    /// Whether the source is independent.
    pub independent: bool,
    /// Reference noise.
    pub noise: Noise,
    /// Every case.
    pub cases: Vec<BlindCase>,
    /// truth label -> verdict label -> count.
    pub confusion: BTreeMap<String, BTreeMap<String, usize>>,
    /// Share of exact verdicts.
    pub exact_share: f64,
    /// Null datasets.
    pub null_datasets: usize,
    /// Share of null datasets with a false effect.
    pub null_false_share: f64,
    /// Largest withheld height RMS after correction over the noise.
    pub max_heldout_h_over_noise: f64,
    /// Largest of [`BlindCase::heldout_h_over_noise_determinate`] (information, not a target).
    pub max_heldout_h_over_noise_determinate: f64,
    /// Largest of [`BlindCase::heldout_h_over_noise_from_inputs`] (information, not a target).
    pub max_heldout_h_over_noise_from_inputs: f64,
    /// Largest of [`BlindCase::heldout_h_over_stated`] (information, not a target).
    pub max_heldout_h_over_stated: f64,
    /// Largest relative beta_e error.
    pub max_beta_rel_error: Option<f64>,
    /// Largest relative clearance error.
    pub max_clearance_rel_error: Option<f64>,
    /// Largest offset error (mm).
    pub max_offset_abs_error_mm: Option<f64>,
    /// Of the cases with the parameter true and named, how many had the truth inside the fit's
    /// 95 % interval, as (inside, cases), for beta_e, clearance and the offsets (these counted
    /// per support, [`BlindCase::offsets_in_ci95`]): whether the errors are what the data's
    /// information allows (about 95 % inside) or a bias the intervals do not cover (model
    /// mismatch).
    pub ci95_coverage: [(usize, usize); 3],
    /// Datasets that could not be made or diagnosed, with the reason.
    pub failures: Vec<String>,
}

/// The targets for a blind check.
pub mod targets {
    /// Smallest share of exact verdicts.
    pub const EXACT_SHARE: f64 = 0.9;
    /// Largest withheld height RMS after correction over the noise.
    pub const HELDOUT_H_OVER_NOISE: f64 = 1.3;
    /// Largest relative error of the effective bulk modulus.
    pub const BETA_REL: f64 = 0.10;
    /// Largest relative error of the clearance.
    pub const CLEARANCE_REL: f64 = 0.25;
    /// Largest sensor offset error (mm).
    pub const OFFSET_MM: f64 = 0.5;
}

/// Runs `n` blind datasets from `source`, diagnosed against `g`.
pub fn blind_check(
    source: &mut dyn DatasetSource,
    g: &Geometry,
    opts: &Options,
    n: usize,
    noise: Noise,
    seed: u64,
) -> BlindReport {
    blind_check_observed(source, g, opts, &BlindRun { datasets: n, noise, seed, scenarios: &SCENARIOS }, &mut |_| {})
}

/// One blind dataset as it is handed to the diagnosis, for [`blind_check_observed`]'s observer.
#[derive(Debug, Clone, Copy)]
pub struct BlindDataset<'a> {
    /// Index of the dataset in the run (0-based).
    pub index: usize,
    /// Seed the source made it from (the [`BlindCase::seed`] of its case).
    pub seed: u64,
    /// The hidden truth.
    pub truth: &'a Truth,
    /// The rows.
    pub data: &'a Dataset,
}

/// [`blind_check`] of `run`'s scenarios, handing every dataset to `observe` before it is
/// diagnosed. Why: a case that misses can then be kept (as CSV with its truth) and diagnosed again
/// on its own, with a report.
pub fn blind_check_observed(
    source: &mut dyn DatasetSource,
    g: &Geometry,
    opts: &Options,
    run: &BlindRun<'_>,
    observe: &mut dyn FnMut(BlindDataset<'_>),
) -> BlindReport {
    let BlindRun { datasets: n, noise, seed, scenarios } = *run;
    let mut rng = Rng::new(seed);
    let mut cases = Vec::with_capacity(n);
    let mut failures = Vec::new();
    for k in 0..n {
        let scenario = scenarios[rng.index(scenarios.len())];
        let truth = source.draw_truth(scenario, &mut rng);
        let ds_seed = rng.next_u64();
        let result = source.dataset(&truth, noise, ds_seed).and_then(|d| {
            observe(BlindDataset { index: k, seed: ds_seed, truth: &truth, data: &d });
            diagnose(g, &d, opts)
        });
        match result {
            Ok(d) => cases.push(score(&truth, &d, noise, ds_seed)),
            Err(e) => failures.push(format!("dataset {k} (seed {ds_seed}): {e}")),
        }
    }
    summarize(source, noise, cases, failures)
}

fn label(effects: &[Effect]) -> String {
    Effect::mask_label(effects.iter().fold(0u8, |m, e| m | e.bit()))
}

fn score(truth: &Truth, d: &Diagnosis, noise: Noise, seed: u64) -> BlindCase {
    let te = truth.effects();
    let truth_label = label(&te);
    let verdict: Vec<Effect> = d.verdict.iter().filter_map(|n| Effect::from_name(n)).collect();
    let verdict_label = label(&verdict);
    let selected = |name: &str| d.effects.iter().find(|e| e.name == name && e.selected);
    let param = |name: &str, p: &str| selected(name).and_then(|e| e.params.get(p).copied());
    // Whether `v` lies in a 95 % interval (an open bound is unbounded), and in that of `p`.
    let in_ci = |[lo, hi]: [Option<f64>; 2], v: f64| lo.is_none_or(|lo| v >= lo) && hi.is_none_or(|hi| v <= hi);
    let inside = |name: &str, p: &str, truth: f64| Some(in_ci(*selected(name)?.ci95.get(p)?, truth));
    let beta_rel_error = truth.beta_e_mpa.and_then(|b| param("compression", "beta_e_mpa").map(|v| (v - b).abs() / b));
    let clearance_rel_error = truth.clearance_mm.and_then(|c| {
        let c = 0.5 * (c[0] + c[1]);
        param("clearance", DIAMETRAL_CLEARANCE).map(|v| (v - c).abs() / c)
    });
    // Of several supports, each one's fitted offsets against its own (the supports are `1, 2, ...`).
    let each_support = |o: &[f64; 2], k: usize| {
        let id = (k + 1).to_string();
        selected("sensor_offset")?.by_support.iter().find(|x| x.support == id).map(|x| (x, *o))
    };
    let offset_abs_error_mm = if truth.support_offsets_mm.is_empty() {
        truth.offsets_mm.and_then(|o| {
            let f = param("sensor_offset", "front_offset_mm")?;
            let r = param("sensor_offset", "rear_offset_mm")?;
            Some((f - o[0]).abs().max((r - o[1]).abs()))
        })
    } else {
        truth.support_offsets_mm.iter().enumerate().try_fold(0.0f64, |worst, (k, o)| {
            let (x, o) = each_support(o, k)?;
            Some(worst.max((x.front_offset_mm - o[0]).abs()).max((x.rear_offset_mm - o[1]).abs()))
        })
    };
    let link_compliance_ratio =
        truth.elastic_mm_per_mn.and_then(|l| param("elastic", LINK_COMPLIANCE).map(|v| v / (0.5 * (l[0] + l[1]))));
    let beta_in_ci95 = truth.beta_e_mpa.and_then(|b| inside("compression", "beta_e_mpa", b));
    let clearance_in_ci95 = truth.clearance_mm.and_then(|[c100, c139]| {
        let w = param("clearance", LARGE_PIN_WEIGHT)?;
        inside("clearance", DIAMETRAL_CLEARANCE, w * c139 + (1.0 - w) * c100)
    });
    let offsets_in_ci95 = if truth.support_offsets_mm.is_empty() {
        truth.offsets_mm.and_then(|o| {
            let both =
                inside("sensor_offset", "front_offset_mm", o[0])? && inside("sensor_offset", "rear_offset_mm", o[1])?;
            Some((usize::from(both), 1))
        })
    } else {
        truth.support_offsets_mm.iter().enumerate().try_fold((0, 0), |(k_in, n), (k, o)| {
            let (x, o) = each_support(o, k)?;
            Some((k_in + usize::from(in_ci(x.front_ci95, o[0]) && in_ci(x.rear_ci95, o[1])), n + 1))
        })
    };
    BlindCase {
        beta_in_ci95,
        clearance_in_ci95,
        offsets_in_ci95,
        link_compliance_ratio,
        seed,
        rows: d.rows_used,
        truth: truth.clone(),
        exact: truth_label == verdict_label,
        truth_label,
        verdict_label,
        heldout_h_over_noise: d.shrink.heldout_rms_h_mm_after / noise.sigma_h_mm,
        heldout_h_over_noise_from_inputs: d
            .shrink
            .heldout_rms_after_from_inputs
            .map_or(d.shrink.heldout_rms_h_mm_after, |[h, _]| h)
            / noise.sigma_h_mm,
        heldout_h_over_noise_determinate: d
            .shrink
            .heldout_rms_after_one_pin_equilibrium
            .map_or(d.shrink.heldout_rms_h_mm_after, |[h, _]| h)
            / noise.sigma_h_mm,
        heldout_h_over_stated: over_stated(d, noise.sigma_h_mm),
        beta_rel_error,
        clearance_rel_error,
        offset_abs_error_mm,
        misreads: d.misread_lines.len(),
        blocks_left_out: d.blind_blocks.iter().filter(|b| b.left_out_of_selection).count(),
        not_ruled_out: d.not_ruled_out.iter().map(|x| x.effect).collect(),
        shield_weight_factor: d.shield_weight.as_ref().map_or(1.0, |w| w.used_kn / w.configured_kn),
        hangs_on_shield_weight: d.shield_weight.as_ref().is_some_and(|w| w.tried.iter().any(|t| t.as_good)),
    }
}

/// [`BlindCase::heldout_h_over_stated`] of `d` against the height noise `sigma_h_mm`.
pub(crate) fn over_stated(d: &Diagnosis, sigma_h_mm: f64) -> f64 {
    let n = d.points.len().max(1) as f64;
    let sum: f64 =
        d.points.iter().map(|p| p.after_from_inputs[0].powi(2) / (sigma_h_mm.powi(2) + p.pin_spread[0].powi(2))).sum();
    (sum / n).sqrt()
}

fn summarize(source: &dyn DatasetSource, noise: Noise, cases: Vec<BlindCase>, failures: Vec<String>) -> BlindReport {
    let mut confusion: BTreeMap<String, BTreeMap<String, usize>> = BTreeMap::new();
    for c in &cases {
        *confusion.entry(c.truth_label.clone()).or_default().entry(c.verdict_label.clone()).or_default() += 1;
    }
    let n = cases.len().max(1) as f64;
    let nulls: Vec<&BlindCase> = cases.iter().filter(|c| c.truth_label == "rigid").collect();
    let max_opt = |f: &dyn Fn(&BlindCase) -> Option<f64>| {
        cases.iter().filter_map(f).fold(None, |a: Option<f64>, v| Some(a.map_or(v, |a| a.max(v))))
    };
    BlindReport {
        source: source.name().to_string(),
        independent: source.independent(),
        noise,
        exact_share: cases.iter().filter(|c| c.exact).count() as f64 / n,
        null_datasets: nulls.len(),
        null_false_share: if nulls.is_empty() {
            0.0
        } else {
            nulls.iter().filter(|c| c.verdict_label != "rigid").count() as f64 / nulls.len() as f64
        },
        max_heldout_h_over_noise: cases.iter().map(|c| c.heldout_h_over_noise).fold(0.0, f64::max),
        max_heldout_h_over_noise_determinate: cases
            .iter()
            .map(|c| c.heldout_h_over_noise_determinate)
            .fold(0.0, f64::max),
        max_heldout_h_over_noise_from_inputs: cases
            .iter()
            .map(|c| c.heldout_h_over_noise_from_inputs)
            .fold(0.0, f64::max),
        max_heldout_h_over_stated: cases.iter().map(|c| c.heldout_h_over_stated).fold(0.0, f64::max),
        max_beta_rel_error: max_opt(&|c| c.beta_rel_error),
        max_clearance_rel_error: max_opt(&|c| c.clearance_rel_error),
        max_offset_abs_error_mm: max_opt(&|c| c.offset_abs_error_mm),
        ci95_coverage: [
            coverage(&cases, |c| c.beta_in_ci95.map(|b| (usize::from(b), 1))),
            coverage(&cases, |c| c.clearance_in_ci95.map(|b| (usize::from(b), 1))),
            coverage(&cases, |c| c.offsets_in_ci95),
        ],
        confusion,
        cases,
        failures,
    }
}

/// Sum of the cases' (inside, counted) interval checks, over the cases that carry one.
fn coverage(cases: &[BlindCase], flag: impl Fn(&BlindCase) -> Option<(usize, usize)>) -> (usize, usize) {
    cases.iter().filter_map(flag).fold((0, 0), |(k, n), (ki, ni)| (k + ki, n + ni))
}

impl BlindReport {
    /// Each target of the issue with whether it is met: (name, met).
    pub fn target_checks(&self) -> Vec<(&'static str, bool)> {
        let within = |v: Option<f64>, t: f64| v.is_none_or(|v| v <= t);
        vec![
            ("exact verdicts >= 90 %", self.exact_share >= targets::EXACT_SHARE),
            ("no false effect on null datasets", self.null_false_share == 0.0),
            ("withheld h RMS after <= 1.3 x noise", self.max_heldout_h_over_noise <= targets::HELDOUT_H_OVER_NOISE),
            ("bulk modulus within 10 %", within(self.max_beta_rel_error, targets::BETA_REL)),
            ("clearance within 25 %", within(self.max_clearance_rel_error, targets::CLEARANCE_REL)),
            ("sensor offsets within 0.5 mm", within(self.max_offset_abs_error_mm, targets::OFFSET_MM)),
            ("every dataset made and diagnosed", self.failures.is_empty()),
        ]
    }

    /// Whether every target of [`BlindReport::target_checks`] is met.
    pub fn meets_targets(&self) -> bool {
        self.target_checks().iter().all(|(_, ok)| *ok)
    }

    /// A plain-text summary: confusion matrix, shares, parameter recovery.
    pub fn to_text(&self) -> String {
        use core::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "blind check: {} datasets of {} rows from {}{}, noise {:.2} mm / {:.3} deg",
            self.cases.len(),
            {
                let lo = self.cases.iter().map(|c| c.rows).min().unwrap_or(0);
                let hi = self.cases.iter().map(|c| c.rows).max().unwrap_or(0);
                if lo == hi { lo.to_string() } else { format!("{lo}-{hi}") }
            },
            self.source,
            if self.independent { "" } else { " [NOT an independent check]" },
            self.noise.sigma_h_mm,
            self.noise.sigma_pitch_deg
        );
        let mut verdicts: Vec<&String> = self.confusion.values().flat_map(|m| m.keys()).collect();
        verdicts.sort();
        verdicts.dedup();
        let _ = writeln!(s, "\nconfusion (rows: truth, columns: verdict)");
        let _ = write!(s, "{:<28}", "truth \\ verdict");
        for v in &verdicts {
            let _ = write!(s, " {:>8}", abbreviate(v));
        }
        let _ = writeln!(s);
        for (t, row) in &self.confusion {
            let _ = write!(s, "{t:<28}");
            for v in &verdicts {
                let _ = write!(s, " {:>8}", row.get(*v).copied().unwrap_or(0));
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s, "(columns abbreviated: C compression, K clearance, E elastic, O sensor_offset, R rigid)");
        let _ = writeln!(s, "\nexact verdicts          {:.1} %", 100.0 * self.exact_share);
        let _ = writeln!(
            s,
            "null datasets with a false effect  {:.1} % of {}",
            100.0 * self.null_false_share,
            self.null_datasets
        );
        let _ = writeln!(
            s,
            "rows left out as misreads          {} in {} of {} datasets (the source makes no blunders: with normal noise each is a good row lost)",
            self.cases.iter().map(|c| c.misreads).sum::<usize>(),
            self.cases.iter().filter(|c| c.misreads > 0).count(),
            self.cases.len()
        );
        let left_out: usize = self.cases.iter().map(|c| c.blocks_left_out).sum();
        if left_out > 0 {
            let _ = writeln!(
                s,
                "withheld blocks left out of the selection  {left_out} in {} of {} datasets (blocks the other rows could only extrapolate to; the withheld figures below count them)",
                self.cases.iter().filter(|c| c.blocks_left_out > 0).count(),
                self.cases.len()
            );
        }
        let within =
            |f: fn(&BlindCase) -> f64| self.cases.iter().filter(|c| f(c) <= targets::HELDOUT_H_OVER_NOISE).count();
        let _ = writeln!(
            s,
            "withheld h RMS after / noise, worst  {:.2}, {} of {} within {} x (the pins in the state the reference shows where the statics leave their side open)",
            self.max_heldout_h_over_noise,
            within(|c| c.heldout_h_over_noise),
            self.cases.len(),
            targets::HELDOUT_H_OVER_NOISE
        );
        let _ = writeln!(
            s,
            "  same, pin sides from the inputs alone  worst {:.2}, {} of {} within (the pins where the statics expect them)",
            self.max_heldout_h_over_noise_from_inputs,
            within(|c| c.heldout_h_over_noise_from_inputs),
            self.cases.len()
        );
        let _ = writeln!(
            s,
            "  same, rows with one pin equilibrium  worst {:.2}, {} of {} within (rows whose pins have no one side to sit on left out)",
            self.max_heldout_h_over_noise_determinate,
            within(|c| c.heldout_h_over_noise_determinate),
            self.cases.len()
        );
        let _ = writeln!(
            s,
            "  all rows over noise and their pin-side spread  worst {:.2}, {} of {} within {} x (information: whether each row's stated uncertainty holds)",
            self.max_heldout_h_over_stated,
            within(|c| c.heldout_h_over_stated),
            self.cases.len(),
            targets::HELDOUT_H_OVER_NOISE
        );
        let pct = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{:.1} %", 100.0 * v));
        let _ = writeln!(s, "bulk modulus error, worst          {}", pct(self.max_beta_rel_error));
        let _ = writeln!(s, "clearance error, worst             {}", pct(self.max_clearance_rel_error));
        let _ = writeln!(
            s,
            "sensor offset error, worst         {}",
            self.max_offset_abs_error_mm.map_or("n/a".to_string(), |v| format!("{v:.3} mm"))
        );
        let cov = |(k, n): (usize, usize)| if n == 0 { "n/a".to_string() } else { format!("{k} of {n}") };
        let [b, k, o] = self.ci95_coverage;
        let _ = writeln!(
            s,
            "truth inside the fit's 95 % interval  bulk modulus {}, clearance {}, offsets (per support) {}",
            cov(b),
            cov(k),
            cov(o)
        );
        let ratios: Vec<f64> = self.cases.iter().filter_map(|c| c.link_compliance_ratio).collect();
        if !ratios.is_empty() {
            let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = ratios.iter().copied().fold(0.0, f64::max);
            let _ = writeln!(s, "link compliance fitted / true      {lo:.2} .. {hi:.2} (information, no 1:1 map)");
        }
        let warned: Vec<&BlindCase> = self.cases.iter().filter(|c| !c.not_ruled_out.is_empty()).collect();
        let due =
            warned.iter().filter(|c| c.not_ruled_out.iter().any(|e| c.truth_label.split('+').any(|t| t == *e))).count();
        let _ = writeln!(
            s,
            "effect not ruled out that moves the verdict's parameters  {} of {} datasets, {due} of them an effect of the truth the verdict missed (information)",
            warned.len(),
            self.cases.len()
        );
        let reweighed: Vec<&BlindCase> = self.cases.iter().filter(|c| c.shield_weight_factor != 1.0).collect();
        let _ = writeln!(
            s,
            "shield weight other than the geometry file's used  {} of {} datasets ({} of them exact); verdict said to hang on it  {} (information)",
            reweighed.len(),
            self.cases.len(),
            reweighed.iter().filter(|c| c.exact).count(),
            self.cases.iter().filter(|c| c.hangs_on_shield_weight).count()
        );
        let _ = writeln!(
            s,
            "\nper case (truth -> verdict, withheld h RMS / noise (pin sides from the inputs alone; rows with one pin equilibrium; all rows from the inputs / noise and pin-side spread), parameter errors)"
        );
        for c in &self.cases {
            let mut e = String::new();
            if let Some(v) = c.beta_rel_error {
                let _ = write!(e, " beta {:.1} %", 100.0 * v);
            }
            if let Some(v) = c.clearance_rel_error {
                let _ = write!(e, " clearance {:.1} %", 100.0 * v);
            }
            if let Some(v) = c.offset_abs_error_mm {
                let _ = write!(e, " offset {v:.3} mm");
            }
            if let Some(v) = c.link_compliance_ratio {
                let _ = write!(e, " lambda ratio {v:.2}");
            }
            if !c.not_ruled_out.is_empty() {
                let _ = write!(e, " ({} not ruled out)", c.not_ruled_out.join(", "));
            }
            if c.shield_weight_factor != 1.0 {
                let _ = write!(e, " (shield {:.1} x the file's)", c.shield_weight_factor);
            }
            if c.hangs_on_shield_weight {
                let _ = write!(e, " (hangs on the shield's weight)");
            }
            let _ = writeln!(
                s,
                "  {} {:<26} -> {:<26} {:5.2} ({:.2}; {:.2}; {:.2}){e}",
                if c.exact { " " } else { "x" },
                c.truth_label,
                c.verdict_label,
                c.heldout_h_over_noise,
                c.heldout_h_over_noise_from_inputs,
                c.heldout_h_over_noise_determinate,
                c.heldout_h_over_stated
            );
        }
        let _ = writeln!(s, "\ntargets");
        for (name, ok) in self.target_checks() {
            let _ = writeln!(s, "  [{}] {name}", if ok { "met" } else { "MISSED" });
        }
        for f in &self.failures {
            let _ = writeln!(s, "failed: {f}");
        }
        s
    }
}

fn abbreviate(label: &str) -> String {
    label
        .split('+')
        .map(|n| match n {
            "compression" => "C",
            "clearance" => "K",
            "elastic" => "E",
            "sensor_offset" => "O",
            _ => "R",
        })
        .collect::<Vec<_>>()
        .join("+")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `EVERY_SUBSET` holds each of the 16 subsets once, and the scenarios are among them.
    #[test]
    fn every_subset_is_every_subset() {
        let mask = |sc: &[Effect]| sc.iter().fold(0u8, |m, e| m | e.bit());
        let mut masks: Vec<u8> = EVERY_SUBSET.iter().map(|sc| mask(sc)).collect();
        masks.sort_unstable();
        assert_eq!(masks, (0..16).collect::<Vec<u8>>());
        assert!(SCENARIOS.iter().all(|sc| masks.contains(&mask(sc))));
    }

    /// Several supports of one type: the rows of each are interleaved as in a face log, numbered
    /// as their CSV would be, and read back from that CSV the same; each support has its own
    /// offsets, and the diagnosis gets every one back with the physics shared and scores them.
    #[test]
    fn several_supports_per_dataset() {
        let g = Geometry::paper();
        let mut inner = SyntheticSource { geometry: g, design: RowDesign::default(), rows: 150 };
        let mut multi = MultiSupport::new(&mut inner, 3);
        assert!(multi.name().ends_with(", 3 supports per dataset") && !multi.independent());
        let mut rng = Rng::new(4);
        let truth = multi.draw_truth(&[Effect::Compression, Effect::SensorOffset], &mut rng);
        assert_eq!(truth.support_offsets_mm.len(), 3);
        let mean = truth.support_offsets_mm.iter().map(|o| o[0]).sum::<f64>() / 3.0;
        assert!((truth.offsets_mm.unwrap()[0] - mean).abs() < 1e-12);
        assert!(multi.draw_truth(&[Effect::Clearance], &mut rng).support_offsets_mm.is_empty());

        let data = multi.dataset(&truth, Noise::PRECISE, 9).unwrap();
        assert_eq!(data.rows.len(), 450);
        let ids: Vec<&str> = data.rows.iter().take(4).filter_map(|r| r.support.as_deref()).collect();
        assert_eq!(ids, vec!["1", "2", "3", "1"]);
        assert!(data.rows.iter().enumerate().all(|(i, r)| r.line == i + 2));
        assert_eq!(crate::parse_csv(&crate::synth::to_csv(&data.rows)).unwrap(), data);

        let d = diagnose(&g, &data, &Options::default()).unwrap();
        let case = score(&truth, &d, Noise::PRECISE, 9);
        assert!(case.exact, "{}", crate::report::summary_text(&d));
        assert!(case.offset_abs_error_mm.is_some_and(|e| e < 0.5), "{case:?}");
        // Each of the 3 supports' offsets is checked against its own interval.
        assert!(case.offsets_in_ci95.is_some_and(|(_, n)| n == 3), "{case:?}");
        assert!(case.beta_rel_error.is_some_and(|e| e < 0.1), "{case:?}");
    }
}
