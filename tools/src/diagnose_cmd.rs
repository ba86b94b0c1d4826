//! `shieldpose diagnose`: which unmodelled effect explains the rigid model's residuals against an
//! independent reference (see `shieldpose-diagnose`), or a blind check of the diagnosis itself.
//!
//! Exit codes: 0 the diagnosis ran (whatever it found); 1 a blind check missed its targets;
//! 2 usage, input or configuration error (too few usable rows included).

use crate::{Common, Failure};
use anyhow::{Context, anyhow};
use shieldpose_config::SupportConfig;
use shieldpose_diagnose::blind::{
    BlindDataset, BlindRun, DatasetSource, EVERY_SUBSET, MultiSupport, SCENARIOS, SyntheticSource, blind_check_observed,
};
use shieldpose_diagnose::model::Effect;
use shieldpose_diagnose::synth::{Noise, RowDesign, to_csv};
use shieldpose_diagnose::twin_source::{MIN_NOISE_DOF, RowOrder, TwinDesign, TwinSource};
use shieldpose_diagnose::{Options, diagnose, parse_csv, report};
use std::io::IsTerminal as _;
use std::path::PathBuf;

/// Where blind-check datasets come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BlindSource {
    /// The digital twin (`shieldpose-sim`, an independent model; see
    /// `shieldpose_diagnose::twin_source` for how its parameters map to the diagnosis's).
    Twin,
    /// The diagnosis's own synthetic generator (exact effect models, own masses): NOT an
    /// independent check.
    Synthetic,
}

/// The order of a twin dataset's rows in time (`shieldpose_diagnose::twin_source::RowOrder`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RowOrderArg {
    /// As drawn: independent rows.
    Random,
    /// By the sum of the pressure readings.
    Load,
    /// By the reference's height.
    Height,
}

/// Which hidden truths a blind check draws from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Scenarios {
    /// None, each single effect and five pairs (the issue's "some pairs";
    /// `blind::SCENARIOS`).
    Issue,
    /// Every subset of the four effects: adds compression with elastic deformation, the four
    /// triples and all four (`blind::EVERY_SUBSET`).
    EverySubset,
}

/// How large the twin's hidden effects are drawn in a blind check.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum EffectSizes {
    /// Bulk modulus 1200..2400 MPa, clearance 0.5..2 mm, offsets 1..5 mm, elastic multiplier
    /// 0.6..1.6.
    Default,
    /// Bulk modulus 800..3500 MPa, clearance 0.3..3.5 mm, offsets 0.3..8 mm, elastic multiplier
    /// 0.4..2.5 (`TwinDesign::with_wide_effects`).
    Wide,
}

/// Reference noise of the blind-check datasets: a preset, or the noise of the user's own
/// reference (`--blind-noise 1.0/0.05`), so that the check can be run at the accuracy of the
/// survey or bench a site has.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BlindNoise {
    /// 0.3 mm / 0.03 deg.
    Precise,
    /// 2 mm / 0.1 deg.
    Field,
    /// Both, one run each.
    Both,
    /// Height (mm) and pitch (deg) noise, one standard deviation each.
    Custom(Noise),
}

/// Parses `--blind-noise`: `precise`, `field`, `both` or `H/P` (height mm / pitch deg, each
/// positive and finite; at most 50 mm and 5 deg, beyond which no reference is worth a diagnosis).
fn parse_blind_noise(s: &str) -> Result<BlindNoise, String> {
    match s {
        "precise" => return Ok(BlindNoise::Precise),
        "field" => return Ok(BlindNoise::Field),
        "both" => return Ok(BlindNoise::Both),
        _ => {}
    }
    let usage = "expected precise, field, both or H/P (height noise mm / pitch noise deg, e.g. 1.0/0.05)";
    let (h, p) = s.split_once('/').ok_or_else(|| format!("`{s}`: {usage}"))?;
    let num = |t: &str, what: &str, max: f64| -> Result<f64, String> {
        let v: f64 = t.trim().parse().map_err(|_| format!("`{s}`: {what} `{t}` is not a number; {usage}"))?;
        if v.is_finite() && v > 0.0 && v <= max {
            Ok(v)
        } else {
            Err(format!("`{s}`: {what} {v} is outside (0, {max}]"))
        }
    };
    Ok(BlindNoise::Custom(Noise {
        sigma_h_mm: num(h, "height noise (mm)", 50.0)?,
        sigma_pitch_deg: num(p, "pitch noise (deg)", 5.0)?,
    }))
}

/// Parses a band `LO..HI` of two finite numbers with `LO <= HI`.
fn parse_band(s: &str) -> Result<(f64, f64), String> {
    let (lo, hi) = s.split_once("..").ok_or_else(|| format!("`{s}`: expected LO..HI, e.g. 3300..4300"))?;
    let num = |t: &str| t.trim().parse::<f64>().ok().filter(|v| v.is_finite());
    match (num(lo), num(hi)) {
        (Some(lo), Some(hi)) if lo <= hi => Ok((lo, hi)),
        (Some(lo), Some(hi)) => Err(format!("`{s}`: the band's low end {lo} is above its high end {hi}")),
        _ => Err(format!("`{s}`: expected two numbers LO..HI, e.g. 3300..4300")),
    }
}

/// Default rows per support of a blind dataset at `noise` for support `g`
/// ([`DiagnoseArgs::blind_rows`]): as many as give the sensor offsets the Cramer-Rao bound
/// ([`Noise::offset_bound_per_row_mm`], at the middle of the twin's height band) that
/// [`FIELD_ROWS`] give them at the field reference's noise, and never fewer than
/// [`PRECISE_ROWS`]. That is exactly the presets' 400 and 1200 rows; 0.3 mm / 0.1 deg needs about
/// 1070 (the pitch fixes the offsets' difference), 1 mm / 0.05 deg the 400.
fn default_rows(g: &shieldpose_kinematics::Geometry, noise: Noise) -> usize {
    let mid = TwinDesign::default().height_mm;
    let at = |n: Noise| n.offset_bound_per_row_mm(g, 0.5 * (mid.0 + mid.1));
    let (Some(b), Some(f)) = (at(noise), at(Noise::FIELD)) else { return FIELD_ROWS };
    let ratio = (b[0] / f[0]).max(b[1] / f[1]);
    ((FIELD_ROWS as f64 * ratio * ratio).ceil() as usize).max(PRECISE_ROWS)
}

/// Arguments of `shieldpose diagnose`.
#[derive(Debug, clap::Args)]
pub struct DiagnoseArgs {
    /// Observations (CSV: s_front_mm, s_rear_mm, p_front_mpa, p_rear_mpa, h_meas_mm,
    /// pitch_meas_deg; any order, extra columns ignored).
    #[arg(long, value_name = "FILE.csv", required_unless_present = "blind_check")]
    input: Option<PathBuf>,
    /// Diagnose only the rows whose `support` column is ID (an input with the rows of several
    /// supports, such as a face log joined with a survey, is otherwise diagnosed as one type of
    /// support: the physical parameters shared, each support's sensor offsets and roof contact
    /// its own).
    #[arg(long, value_name = "ID", conflicts_with = "blind_check")]
    support: Option<String>,
    /// Write a Markdown report with SVG plots into this directory.
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// Take the geometry file's shield weight as it is (a weighed shield). Without it the
    /// diagnosis also runs with the shield at half and twice that weight, uses another only where
    /// its verdict has a clearance and fits the withheld rows better by more than the selection
    /// asks of an effect, and says when the verdict hangs on the weight: which side of its hole
    /// each pin sits on follows the link forces, which follow the shield's weight, and no
    /// pressure measures it.
    #[arg(long)]
    keep_masses: bool,
    /// Run N blind datasets instead of diagnosing an input.
    #[arg(long, value_name = "N")]
    blind_check: Option<usize>,
    /// Source of the blind datasets.
    #[arg(long, value_enum, default_value = "twin", requires = "blind_check")]
    blind_check_source: BlindSource,
    /// Reference noise of the blind datasets: `precise` (0.3 mm / 0.03 deg), `field` (2 mm /
    /// 0.1 deg), `both` (one run each), or your reference's own as `H/P`, height noise in mm and
    /// pitch noise in deg, one standard deviation each (e.g. `1.0/0.05`).
    #[arg(long, value_name = "precise|field|both|H/P", value_parser = parse_blind_noise, default_value = "both", requires = "blind_check")]
    blind_noise: BlindNoise,
    /// Rows per blind dataset [default: 400 with the precise reference, 1200 with the field one,
    /// per support: with `--blind-supports K`, K times as many, so that each support's offsets
    /// have the rows a one-support dataset gives them; with `--blind-noise H/P`, the rows that give
    /// the offsets the bound 1200 rows give them at the field noise, at least 400].
    ///
    /// Why more for the field reference: at 2 mm / 0.1 deg no fit determines the two sensor
    /// offsets better than their Cramer-Rao bound, 0.215 mm (front) and 0.305 mm (rear) one
    /// sigma from 400 rows (the attitude Jacobian, dh/dS1 = 3.05, dh/dS2 = -2.04 and
    /// dpitch/dS = +-0.053 deg/mm, the same to 1 % over the whole stroke, weighted by the noise).
    /// Then one offset dataset in eight misses 0.5 mm by chance alone; with 1200 rows (0.124 and
    /// 0.176 mm) one in two hundred. 1200 rows is what a survey against the logged lengths over
    /// a few shifts collects.
    #[arg(long, requires = "blind_check")]
    blind_rows: Option<usize>,
    /// Twin only: half-width (mm) of a per-row change of the roof's contact length on the canopy
    /// (the stress case of a roof that touches every row differently; 0: one contact per
    /// dataset). Its scatter is beyond what the inputs reveal.
    #[arg(long, default_value_t = 0.0, requires = "blind_check")]
    blind_contact_spread: f64,
    /// Twin only: relative spread of the twin's canopy and shield masses around the geometry
    /// file's, drawn per dataset (and per support with `--blind-supports`) [default: 0.1, a
    /// support as built against its drawing]. The stress case of a reference support whose masses
    /// are not the ones the diagnosis is told (0.3: up to 30 % off).
    #[arg(long, requires = "blind_check")]
    blind_mass_spread: Option<f64>,
    /// Twin only: shift each coordinate of the twin's canopy and shield centres of gravity (along
    /// and across each body) by up to this many mm from the geometry file's, drawn per dataset
    /// [default: 0]. The stress case of a reference support whose centres of gravity are not the
    /// ones the diagnosis is told: the shield's moves the link forces by about 8 kN per 100 mm.
    #[arg(long, value_name = "MM", default_value_t = 0.0, requires = "blind_check")]
    blind_cg_spread: f64,
    /// Twin only: share of each dataset's rows taken with the support lowered from the roof
    /// (self-weight only) [default: 0.15, a survey that sets, loads and lowers the support at
    /// several heights]. 0 is the stress case of rows all under roof load: the link forces never
    /// reverse, and a clearance looks much like a pair of sensor offsets.
    #[arg(long, value_name = "F", requires = "blind_check")]
    blind_free_share: Option<f64>,
    /// Twin only: band of each dataset's roof contact length along the canopy from its tip, in mm
    /// as LO..HI [default: 3300..4300; the canopy is 3787 mm from tip to the shield pin]. The
    /// load's resultant lies near the middle of the contact; a band whose load would make a
    /// column pull leaves too few rows under roof load, which is an error.
    #[arg(long, value_name = "LO..HI", value_parser = parse_band, requires = "blind_check")]
    blind_contact: Option<(f64, f64)>,
    /// Twin only: noise of the pressure readings, MPa, one standard deviation [default: 0.05]. A
    /// 60 MPa transducer of 0.5 % accuracy reads to about 0.3 MPa; the diagnosis takes the
    /// readings as good to 0.05 MPa (`model::PRESSURE_SIGMA_MPA`).
    #[arg(long, value_name = "MPA", requires = "blind_check")]
    blind_pressure_noise: Option<f64>,
    /// Twin only: the order of each dataset's rows in time: `random` (independent draws), `load`
    /// (a support loaded up over time, every row off the roof first) or `height` (a survey going
    /// up the face). The diagnosis withholds contiguous blocks in time order, so an ordered
    /// survey's blocks are unlike each other.
    #[arg(long, value_enum, default_value = "random", requires = "blind_check")]
    blind_row_order: RowOrderArg,
    /// Twin only: how large the hidden effects are drawn: `default`, or `wide` for the stress
    /// case of a reference whose effects are sized otherwise (bulk modulus 800..3500 MPa,
    /// clearance 0.3..3.5 mm, offsets 0.3..8 mm, sections 2.5 x stiffer to 2.5 x softer).
    #[arg(long, value_enum, default_value = "default", requires = "blind_check")]
    blind_effect_sizes: EffectSizes,
    /// Twin only: draw the reference's height and pitch noise from a Student t with this many
    /// degrees of freedom (3..=100), scaled to the same standard deviation [default: normal].
    /// The stress case of a reference with heavier tails than a normal's, a survey whose
    /// sightings are now and then poor (beyond 4 sigma: one row in 160 with 3, one in 210 with 4,
    /// where a normal gives one in 16 000).
    #[arg(long, value_name = "NU", requires = "blind_check")]
    blind_noise_dof: Option<u32>,
    /// Hidden truths of the blind datasets: `issue` (none, each effect, five pairs) or
    /// `every-subset` (all 16 subsets of the four effects, up to all four at once).
    #[arg(long, value_enum, default_value = "issue", requires = "blind_check")]
    blind_scenarios: Scenarios,
    /// Supports per blind dataset: K datasets of the same hidden physics, each support with its
    /// own sensor offsets where the truth has them, interleaved as in a face log (the
    /// `support` column 1..K), the rows (K times the default, or `--blind-rows`) split among
    /// them. Checks that each support's offsets are recovered with the physics shared, and that
    /// the extra offsets name no false effect.
    #[arg(long, default_value_t = 1, requires = "blind_check")]
    blind_supports: usize,
    /// Seed of the blind check.
    #[arg(long, default_value_t = 1, requires = "blind_check")]
    seed: u64,
    /// Keep every blind dataset in this directory: `<noise>-<k>.csv` (the rows, diagnosable with
    /// `--input`) and `<noise>-<k>.truth.json` (its hidden effects and seed), k from 0.
    #[arg(long, value_name = "DIR", requires = "blind_check")]
    blind_save: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

/// Rows per blind dataset with the precise reference ([`DiagnoseArgs::blind_rows`]).
const PRECISE_ROWS: usize = 400;
/// Rows per blind dataset with the field reference: its noise needs about three times the rows
/// of [`PRECISE_ROWS`] to pin the sensor offsets to 0.5 mm ([`DiagnoseArgs::blind_rows`]).
const FIELD_ROWS: usize = 1200;

/// Fewest rows per support that `--blind-supports` allows: at the precise reference's noise, 100
/// rows pin a support's two offsets no better than 0.065 mm (front) and 0.092 mm (rear), one
/// sigma (the Cramer-Rao bounds of [`DiagnoseArgs::blind_rows`] scaled to 0.3 mm and 100 rows),
/// and other effects fitted alongside widen that: below 100 rows the 0.5 mm target becomes a
/// matter of chance. The field reference needs several times more.
const MIN_ROWS_PER_SUPPORT: usize = 100;

/// Runs the command.
pub fn run(a: DiagnoseArgs) -> Result<(), Failure> {
    let cfg = SupportConfig::load_or_default(a.common.geometry.as_deref())?;
    let g = cfg.geometry;
    let opts = Options { keep_masses: a.keep_masses, ..Options::default() };
    if let Some(n) = a.blind_check {
        if n == 0 {
            return Err(anyhow!("--blind-check needs at least one dataset").into());
        }
        if a.blind_supports == 0 {
            return Err(anyhow!("--blind-supports needs at least one support").into());
        }
        let contact = a.blind_contact.unwrap_or(TwinDesign::default().contact_length_mm);
        if !(500.0 <= contact.0 && contact.1 <= 6000.0) {
            return Err(anyhow!(
                "--blind-contact {}..{} mm is outside 500..6000 mm (a roof touching the canopy from its tip, which is 3787 mm long to the shield pin on the paper's support)",
                contact.0,
                contact.1
            )
            .into());
        }
        if !(0.0..=1500.0).contains(&a.blind_contact_spread) || a.blind_contact_spread >= contact.0 {
            return Err(anyhow!(
                "--blind-contact-spread {} mm is outside 0..=1500 mm or reaches the contact band's start, {} mm",
                a.blind_contact_spread,
                contact.0
            )
            .into());
        }
        if let Some(share) = a.blind_free_share.filter(|f| !(0.0..=1.0).contains(f)) {
            return Err(anyhow!("--blind-free-share {share} is outside 0..=1 (a share of the rows)").into());
        }
        if let Some(mpa) = a.blind_pressure_noise.filter(|p| !(0.0..=2.0).contains(p)) {
            return Err(anyhow!(
                "--blind-pressure-noise {mpa} MPa is outside 0..=2 MPa (one standard deviation of a pressure reading)"
            )
            .into());
        }
        if !(0.0..=500.0).contains(&a.blind_cg_spread) {
            return Err(anyhow!(
                "--blind-cg-spread {} mm is outside 0..=500 mm (a shift of the centres of gravity within the bodies)",
                a.blind_cg_spread
            )
            .into());
        }
        if let Some(spread) = a.blind_mass_spread.filter(|s| !(0.0..=0.9).contains(s)) {
            return Err(
                anyhow!("--blind-mass-spread {spread} is outside 0..=0.9 (a share of the configured masses)").into()
            );
        }
        if let Some(dof) = a.blind_noise_dof.filter(|k| !(MIN_NOISE_DOF..=100).contains(k)) {
            return Err(anyhow!(
                "--blind-noise-dof {dof} is outside {MIN_NOISE_DOF}..=100 (a Student t has a finite standard deviation only above 2 degrees of freedom; above 100 it is a normal)"
            )
            .into());
        }
        if a.blind_check_source == BlindSource::Synthetic
            && (a.blind_contact_spread != 0.0
                || a.blind_mass_spread.is_some()
                || a.blind_cg_spread != 0.0
                || a.blind_effect_sizes != EffectSizes::Default
                || a.blind_noise_dof.is_some()
                || a.blind_free_share.is_some()
                || a.blind_contact.is_some()
                || a.blind_pressure_noise.is_some()
                || a.blind_row_order != RowOrderArg::Random)
        {
            return Err(anyhow!(
                "--blind-contact, --blind-contact-spread, --blind-free-share, --blind-pressure-noise, --blind-row-order, --blind-mass-spread, --blind-cg-spread, --blind-effect-sizes and --blind-noise-dof change the twin; the synthetic source has none of them"
            )
            .into());
        }
        let noises: Vec<Noise> = match a.blind_noise {
            BlindNoise::Precise => vec![Noise::PRECISE],
            BlindNoise::Field => vec![Noise::FIELD],
            BlindNoise::Both => vec![Noise::PRECISE, Noise::FIELD],
            BlindNoise::Custom(n) => vec![n],
        };
        if let Some(dir) = &a.blind_save {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        let mass_spread = a.blind_mass_spread.unwrap_or(TwinDesign::default().mass_spread);
        // The twin's stress settings, printed with each run so that a saved log says what it ran.
        let stress = match a.blind_check_source {
            BlindSource::Synthetic => String::new(),
            BlindSource::Twin => {
                let mut s = format!(", twin masses up to {:.0} % off the geometry file's", 100.0 * mass_spread);
                if let Some((lo, hi)) = a.blind_contact {
                    s += &format!(", roof contact {lo}..{hi} mm from the tip");
                }
                if let Some(share) = a.blind_free_share {
                    s += &format!(", {:.0} % of the rows off the roof", 100.0 * share);
                }
                if let Some(mpa) = a.blind_pressure_noise {
                    s += &format!(", pressure noise {mpa} MPa");
                }
                match a.blind_row_order {
                    RowOrderArg::Random => {}
                    RowOrderArg::Load => s += ", rows in order of load",
                    RowOrderArg::Height => s += ", rows in order of height",
                }
                if a.blind_contact_spread > 0.0 {
                    s += &format!(", roof contact changing per row by up to +-{} mm", a.blind_contact_spread);
                }
                if a.blind_cg_spread > 0.0 {
                    s += &format!(", centres of gravity up to +-{} mm off", a.blind_cg_spread);
                }
                if let Some(dof) = a.blind_noise_dof {
                    s += &format!(", reference noise a Student t with {dof} degrees of freedom");
                }
                if a.blind_effect_sizes == EffectSizes::Wide {
                    let w = TwinDesign::default().with_wide_effects();
                    s += &format!(
                        ", wide effect sizes (bulk modulus {:.0}..{:.0} MPa, clearance {}..{} mm, offsets {}..{} mm, elastic multiplier {}..{})",
                        w.beta_e_mpa.0,
                        w.beta_e_mpa.1,
                        w.clearance_mm.0,
                        w.clearance_mm.1,
                        w.offset_mm.0,
                        w.offset_mm.1,
                        w.elastic_multiplier.0,
                        w.elastic_multiplier.1
                    );
                }
                s
            }
        };
        let stress = match a.blind_scenarios {
            Scenarios::Issue => stress,
            Scenarios::EverySubset => stress + ", hidden truths from every subset of the four effects",
        };
        let mut reports = Vec::new();
        let mut met = true;
        for noise in noises {
            let t0 = std::time::Instant::now();
            let tag = if noise == Noise::PRECISE {
                "precise"
            } else if noise == Noise::FIELD {
                "field"
            } else {
                "custom"
            };
            let rows = a.blind_rows.unwrap_or(a.blind_supports.saturating_mul(default_rows(&g, noise)));
            let per_support = rows / a.blind_supports;
            if per_support < MIN_ROWS_PER_SUPPORT {
                return Err(anyhow!(
                    "--blind-supports {} leaves {per_support} rows per support of the {rows} of a {tag} dataset: each support's offsets need at least {MIN_ROWS_PER_SUPPORT} rows of their own (raise --blind-rows)",
                    a.blind_supports
                )
                .into());
            }
            // The first write error is kept and reported after the run (the check itself goes on).
            let mut save_error: Option<anyhow::Error> = None;
            // Progress on a terminal (a blind check of 1200-row datasets runs for minutes).
            let progress = std::io::stderr().is_terminal();
            let mut observe = |b: BlindDataset<'_>| {
                if progress {
                    eprint!("\r{tag} reference: diagnosing dataset {} of {n} ...", b.index + 1);
                }
                let Some(dir) = &a.blind_save else { return };
                if save_error.is_some() {
                    return;
                }
                let truth = serde_json::json!({ "index": b.index, "seed": b.seed, "noise": noise, "truth": b.truth });
                let files = [
                    (dir.join(format!("{tag}-{}.csv", b.index)), to_csv(&b.data.rows)),
                    (dir.join(format!("{tag}-{}.truth.json", b.index)), format!("{truth:#}\n")),
                ];
                for (path, body) in files {
                    if let Err(e) = std::fs::write(&path, body) {
                        save_error = Some(anyhow::Error::from(e).context(format!("writing {}", path.display())));
                        return;
                    }
                }
            };
            let mut twin;
            let mut synthetic;
            let mut src: &mut dyn DatasetSource = match a.blind_check_source {
                BlindSource::Twin => {
                    twin = TwinSource::new(g, per_support);
                    twin.design.contact_spread_mm = a.blind_contact_spread;
                    twin.design.contact_length_mm = contact;
                    if let Some(share) = a.blind_free_share {
                        twin.design.free_share = share;
                    }
                    if let Some(mpa) = a.blind_pressure_noise {
                        twin.design.pressure_noise_mpa = mpa;
                    }
                    twin.design.mass_spread = mass_spread;
                    twin.design.cg_spread_mm = a.blind_cg_spread;
                    twin.design.noise_dof = a.blind_noise_dof;
                    if a.blind_effect_sizes == EffectSizes::Wide {
                        twin.design = twin.design.with_wide_effects();
                    }
                    twin.design.row_order = match a.blind_row_order {
                        RowOrderArg::Random => RowOrder::Random,
                        RowOrderArg::Load => RowOrder::Load,
                        RowOrderArg::Height => RowOrder::Height,
                    };
                    &mut twin
                }
                BlindSource::Synthetic => {
                    synthetic = SyntheticSource { geometry: g, design: RowDesign::default(), rows: per_support };
                    &mut synthetic
                }
            };
            let mut multi;
            if a.blind_supports > 1 {
                multi = MultiSupport::new(src, a.blind_supports);
                src = &mut multi;
            }
            let scenarios: &[&[Effect]] = match a.blind_scenarios {
                Scenarios::Issue => &SCENARIOS,
                Scenarios::EverySubset => &EVERY_SUBSET,
            };
            let run = BlindRun { datasets: n, noise, seed: a.seed, scenarios };
            let r = blind_check_observed(src, &g, &opts, &run, &mut observe);
            if progress {
                eprint!("\r\x1b[K");
            }
            if let Some(e) = save_error {
                return Err(e.into());
            }
            met &= r.meets_targets();
            if !a.common.json {
                println!("{}", r.to_text());
                println!("seed {}{stress}; run time {:.1} s\n", a.seed, t0.elapsed().as_secs_f64());
            }
            reports.push(r);
        }
        if a.common.json {
            println!("{}", serde_json::to_string_pretty(&reports).map_err(anyhow::Error::from)?);
        }
        return if met { Ok(()) } else { Err(Failure::Reported) };
    }
    let path = a.input.as_deref().ok_or_else(|| anyhow!("--input FILE.csv is required"))?;
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut data = parse_csv(&text).with_context(|| format!("reading {}", path.display()))?;
    if let Some(id) = &a.support {
        data = data.only_support(id).with_context(|| format!("reading {}", path.display()))?;
    }
    let d = diagnose(&g, &data, &opts).with_context(|| format!("diagnosing {}", path.display()))?;
    if let Some(dir) = &a.report {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        for (name, body) in report::report_files(&d) {
            let p = dir.join(name);
            std::fs::write(&p, body).with_context(|| format!("writing {}", p.display()))?;
        }
    }
    if a.common.json {
        println!("{}", serde_json::to_string_pretty(&d).map_err(anyhow::Error::from)?);
    } else {
        print!("{}", report::summary_text(&d));
        if let Some(dir) = &a.report {
            println!("\nreport written to {}", dir.join("report.md").display());
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--blind-noise` takes the presets or `H/P`, and says what is wrong with anything else.
    #[test]
    fn blind_noise_parses_presets_and_a_reference_of_ones_own() {
        assert_eq!(parse_blind_noise("precise"), Ok(BlindNoise::Precise));
        assert_eq!(parse_blind_noise("both"), Ok(BlindNoise::Both));
        assert_eq!(
            parse_blind_noise("1.0/0.05"),
            Ok(BlindNoise::Custom(Noise { sigma_h_mm: 1.0, sigma_pitch_deg: 0.05 }))
        );
        for (bad, says) in [
            ("fine", "expected precise"),
            ("1.0", "expected precise"),
            ("1.0/x", "`x` is not a number"),
            ("0/0.1", "height noise (mm) 0 is outside"),
            ("1/NaN", "pitch noise (deg) NaN is outside"),
            ("1/9", "pitch noise (deg) 9 is outside"),
        ] {
            let e = parse_blind_noise(bad).unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    /// `--blind-contact` takes `LO..HI` and says what is wrong with anything else.
    #[test]
    fn a_band_parses_low_and_high() {
        assert_eq!(parse_band("3300..4300"), Ok((3300.0, 4300.0)));
        assert_eq!(parse_band(" 4300 .. 4800 "), Ok((4300.0, 4800.0)));
        for (bad, says) in [
            ("4300", "expected LO..HI"),
            ("a..4300", "expected two numbers"),
            ("4800..4300", "low end 4800 is above its high end 4300"),
            ("inf..4300", "expected two numbers"),
        ] {
            let e = parse_band(bad).unwrap_err();
            assert!(e.contains(says), "{bad}: {e}");
        }
    }

    /// The presets keep their 400 and 1200 rows; a reference with the precise height but the
    /// field's pitch needs nearly the field's rows, since the pitch fixes the offsets' difference.
    #[test]
    fn default_rows_follow_the_offsets_bound() {
        let g = shieldpose_kinematics::Geometry::paper();
        assert_eq!(default_rows(&g, Noise::PRECISE), PRECISE_ROWS);
        assert_eq!(default_rows(&g, Noise::FIELD), FIELD_ROWS);
        let mixed = default_rows(&g, Noise { sigma_h_mm: 0.3, sigma_pitch_deg: 0.1 });
        assert!((1000..FIELD_ROWS).contains(&mixed), "{mixed}");
        assert_eq!(default_rows(&g, Noise { sigma_h_mm: 1.0, sigma_pitch_deg: 0.05 }), PRECISE_ROWS);
        assert!(default_rows(&g, Noise { sigma_h_mm: 3.0, sigma_pitch_deg: 0.2 }) > 3 * FIELD_ROWS);
    }
}
