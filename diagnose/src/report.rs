//! Human-readable output: the terminal summary for a maintenance engineer and the Markdown
//! report with its SVG plots. The library renders text; the binary writes the files.

use crate::list_ids;
use crate::model::Effect;
use crate::select::{
    Band, CANOPY_COMPLIANCE, DIAMETRAL_CLEARANCE, Diagnosis, GroupStats, LARGE_PIN_WEIGHT, PIN_CLASS_CORRELATION,
    RADIAL_CLEARANCE, SupportOffsets,
};
use crate::svg::{Scatter, Series};
use core::fmt::Write;

fn effect_sentence(name: &str) -> &'static str {
    match name {
        "compression" => {
            "the column oil compresses under load (the real columns are shorter than the set/flow lengths)"
        }
        "clearance" => {
            "the pins sit loose in their holes; the support settles by the clearance in the direction of the pin forces"
        }
        "elastic" => {
            "the canopy bends under the roof load and the links and the shield-canopy hinge deform elastically under the pin forces"
        }
        "sensor_offset" => {
            "the column length sensors read with a constant offset (the reading minus the true length: subtract it to correct)"
        }
        _ => "",
    }
}

/// Parameters the summary shows under another name: the compliance ratio as the bulk modulus,
/// the canopy's flexural compliance as its EI, the radial clearance beside the diametral one.
fn shown_as_another(name: &str) -> bool {
    name == "compliance_ratio" || name == CANOPY_COMPLIANCE || name == RADIAL_CLEARANCE
}

fn fmt_params(d: &Diagnosis, name: &str) -> String {
    let Some(e) = d.effects.iter().find(|e| e.name == name) else { return String::new() };
    let mut s = String::new();
    if !e.by_support.is_empty() {
        let _ = write!(s, "mean of the {} supports: ", e.by_support.len());
    }
    for (k, v) in &e.params {
        if e.at_bound.contains(k) {
            let _ = write!(s, "{k} = 0 (held at its physical bound; the fit would make it negative); ");
            continue;
        }
        // The classes' correlation is told in the large pins' weight's sentence.
        if shown_as_another(k) || *k == PIN_CLASS_CORRELATION {
            continue;
        }
        if *k == LARGE_PIN_WEIGHT {
            let r = e.params.get(PIN_CLASS_CORRELATION).copied().unwrap_or(f64::NAN);
            let _ = write!(
                s,
                "{k} = {v:.2} (clearance_mm is one clearance for all pins: on this data the 140 mm pins A, C weigh {v:.2} in it, the 101 mm pins B, D, E {:.2}, their signatures correlating at {r:.3}); ",
                1.0 - v
            );
            continue;
        }
        let ci = e.ci95.get(k).copied().unwrap_or([None, None]);
        let b = |x: Option<f64>| x.map_or("open".to_string(), |x| format!("{x:.3}"));
        let radial = match e.params.get(RADIAL_CLEARANCE) {
            Some(r) if *k == DIAMETRAL_CLEARANCE => format!(", diametral: hole minus pin; {RADIAL_CLEARANCE} = {r:.3}"),
            _ => String::new(),
        };
        let _ = write!(s, "{k} = {v:.3} (95 % CI {} .. {}{radial}); ", b(ci[0]), b(ci[1]));
    }
    s.trim_end_matches("; ").to_string()
}

/// Half-width (mm) of a support's offset interval above which the summary says its offsets are
/// known only loosely: the issue's recovery target for sensor offsets, 0.5 mm.
const LOOSE_OFFSET_MM: f64 = 0.5;

/// The supports a summary line shows: all of them, or of more than 12 (a whole face does not fit
/// a line) the 8 with the largest `key`, largest first.
fn largest_of_a_face<T>(all: &[T], key: impl Fn(&T) -> f64) -> Vec<&T> {
    let mut shown: Vec<&T> = all.iter().collect();
    if shown.len() > 12 {
        shown.sort_by(|a, b| key(b).total_cmp(&key(a)));
        shown.truncate(8);
    }
    shown
}

/// The summary's lines on the shield weight ([`crate::select::ShieldWeight`]): the weight used
/// where it is not the geometry file's, and every other weight tried whose different verdict the
/// withheld rows fit as well.
fn shield_weight_text(s: &mut String, w: &crate::select::ShieldWeight) {
    let ratio = w.used_kn / w.configured_kn;
    if (ratio - 1.0).abs() > 1e-9 {
        let _ = writeln!(
            s,
            "  * the shield weighs {:.0} kN here, {:.2} x the geometry file's {:.0} kN: with it the withheld rows fit the pins' sides better\n      (chi^2 lower by {:.1}, where an effect is named for more than {:.1}), and the diagnosis uses it. Which side of its hole\n      each pin sits on follows the link forces, which follow the shield's weight, and no pressure measures it: weigh the shield\n      (or take it from the maker's drawing), give it in the geometry file and run again (--keep-masses takes the file's as it is)",
            w.used_kn, ratio, w.configured_kn, -w.excess_chi2, w.tolerance_chi2
        );
    }
    for t in w.tried.iter().filter(|t| t.as_good) {
        let verdict = if t.verdict.is_empty() { "none (the rigid model)".to_string() } else { t.verdict.join("+") };
        let _ = writeln!(
            s,
            "  ? the verdict hangs on the shield's weight: with the shield at {:.0} kN ({:.2} x the geometry file's) it is {verdict},\n      and the withheld rows fit that about as well (chi^2 {:+.1} against this verdict's, a difference counts beyond {:.1}).\n      The pins' sides follow the shield's weight, which no pressure measures: weigh the shield, give it in the geometry file,\n      and run again",
            t.shield_kn, t.factor, t.excess_chi2, t.tolerance_chi2
        );
    }
}

/// The terminal summary.
pub fn summary_text(d: &Diagnosis) -> String {
    let mut s = String::new();
    let b = &d.baseline;
    let _ = writeln!(
        s,
        "shieldpose diagnose: {} rows used, {} skipped{}",
        d.rows_used,
        d.skipped.len(),
        match &d.supports[..] {
            [one] => format!(", support {one}"),
            _ => String::new(),
        }
    );
    if d.supports.len() > 1 {
        let _ = writeln!(
            s,
            "  rows of {} supports ({}): each support's sensor offsets and roof contact fitted apart, every\n    physical parameter shared (one type of support); where the supports may differ in more than that (worn\n    pins, other columns), diagnose each alone (shieldpose diagnose --support ID)",
            d.supports.len(),
            list_ids(&d.supports, 8)
        );
    }
    if !d.misread_lines.is_empty() {
        let lines: Vec<String> = d.misread_lines.iter().map(usize::to_string).collect();
        let _ = writeln!(
            s,
            "  ! {} of them left out as misreads of the reference (lines {}): check those readings",
            d.misread_lines.len(),
            list_ids(&lines, 8)
        );
    }
    for k in d.skipped.iter().take(10) {
        let _ = writeln!(s, "  skipped line {}: {}", k.line, k.reason);
    }
    if d.skipped.len() > 10 {
        let _ = writeln!(s, "  ... and {} more", d.skipped.len() - 10);
    }
    let _ = writeln!(
        s,
        "\nrigid model vs reference: height RMS {:.2} mm (mean {:+.2}), pitch RMS {:.3} deg (mean {:+.3})",
        b.rms_h_mm, b.mean_h_mm, b.rms_pitch_deg, b.mean_pitch_deg
    );
    let _ = writeln!(
        s,
        "noise floor (from the data): height {:.2} mm, pitch {:.3} deg, growing by {:.2} mm and {:.4} deg per MN of roof load",
        d.noise.sigma_h_mm, d.noise.sigma_pitch_deg, d.noise.h_mm_per_mn, d.noise.pitch_deg_per_mn
    );
    let _ = writeln!(s, "\nWHERE the rigid model misses (height residual RMS by band, before -> after):");
    let band_line = |s: &mut String, what: &str, unit: &str, bands: &[Band]| {
        let _ = write!(s, "  {what:<14}");
        for x in bands {
            let _ =
                write!(s, " [{:.0}..{:.0} {unit}] {:.2}->{:.2}", x.lo, x.hi, x.rows.rms_h_mm, x.rows.after_rms_h_mm);
        }
    };
    band_line(&mut s, "height", "mm", &d.where_.height_mm);
    let _ = writeln!(s);
    band_line(&mut s, "roof load", "kN", &d.where_.roof_load_kn);
    let _ = writeln!(s);
    band_line(&mut s, "load from tip", "mm", &d.where_.load_from_tip_mm);
    let off = &d.where_.load_not_placed;
    if off.n > 0 {
        let _ = write!(s, " [not placed: {} rows] {:.2}->{:.2}", off.n, off.rms_h_mm, off.after_rms_h_mm);
    }
    let _ = writeln!(s);
    if off.n > 0 {
        let _ = writeln!(
            s,
            "  (not placed: a roof load under {} x its uncertainty, a support off the roof, has no position that means anything)",
            crate::model::LOAD_PLACED_SIGMAS
        );
    }
    if !d.where_.by_support.is_empty() {
        // A whole face's supports do not fit a line: then the ones the correction leaves worst.
        let shown = largest_of_a_face(&d.where_.by_support, |x| x.rows.after_rms_h_mm);
        let _ = write!(s, "  {:<14}", "support");
        for x in &shown {
            let _ = write!(s, " [{}] {:.2}->{:.2}", x.support, x.rows.rms_h_mm, x.rows.after_rms_h_mm);
        }
        if shown.len() < d.where_.by_support.len() {
            let _ = write!(s, " (the {} worst after, of {})", shown.len(), d.where_.by_support.len());
        }
        let _ = writeln!(s);
    }

    let _ = writeln!(s, "\nWHY:");
    if d.verdict.is_empty() {
        let _ = writeln!(s, "  the rigid model already fits within the noise: no effect is named.");
    }
    for v in &d.verdict {
        let _ = writeln!(s, "  * {v}: {}", effect_sentence(v));
        let _ = writeln!(s, "      {}", fmt_params(d, v));
        if let Some(e) = d.effects.iter().find(|e| e.name == *v && !e.by_support.is_empty()) {
            // A whole face's offsets do not fit a line: then the largest.
            let shown = largest_of_a_face(&e.by_support, |o| o.front_offset_mm.hypot(o.rear_offset_mm));
            let each: Vec<String> = shown
                .iter()
                .map(|o| format!("[{}] {:+.2} / {:+.2}", o.support, o.front_offset_mm, o.rear_offset_mm))
                .collect();
            let more = if shown.len() < e.by_support.len() {
                format!(" (the {} largest, of {})", shown.len(), e.by_support.len())
            } else {
                String::new()
            };
            let _ = writeln!(s, "      per support, front / rear offset (mm): {}{more}", each.join(", "));
            // Supports whose own rows pin their offsets too loosely to correct a sensor by.
            let half = |ci: [Option<f64>; 2]| match ci {
                [Some(lo), Some(hi)] => 0.5 * (hi - lo),
                _ => f64::INFINITY,
            };
            let width = |o: &&SupportOffsets| half(o.front_ci95).max(half(o.rear_ci95));
            let loose: Vec<&SupportOffsets> = e.by_support.iter().filter(|o| width(o) > LOOSE_OFFSET_MM).collect();
            if let Some(widest) = loose.iter().copied().max_by(|a, b| width(a).total_cmp(&width(b))) {
                let n = d.where_.by_support.iter().find(|x| x.support == widest.support).map_or(0, |x| x.rows.n);
                let ids: Vec<&str> = loose.iter().map(|o| o.support.as_str()).collect();
                let _ = writeln!(
                    s,
                    "      ! {} of {} supports' offsets known only to more than +-{LOOSE_OFFSET_MM} mm (95 %): {}; the widest [{}] +-{:.2} / +-{:.2} from {n} rows. More rows of these supports pin them",
                    loose.len(),
                    e.by_support.len(),
                    list_ids(&ids, 8),
                    widest.support,
                    half(widest.front_ci95),
                    half(widest.rear_ci95)
                );
            }
        }
    }
    for a in &d.ambiguities {
        let _ = writeln!(s, "  ! cannot tell {} from {} with this data: {}", a.effects[0], a.effects[1], a.reason);
        let _ = writeln!(s, "      to separate them: {}", a.separate_by);
    }
    for u in &d.unseen {
        let named = d.verdict.contains(&u.effect);
        let _ = writeln!(
            s,
            "  ~ {} {} at a typical size ({}): it would add chi^2 {:.1} beyond constant sensor offsets,\n      where an effect must add about {:.0} to be named{}.\n      Rows that would show it: {}",
            if named { "these rows barely show" } else { "these rows cannot show" },
            u.effect,
            u.typical,
            u.chi2_beyond_offsets,
            u.needed_chi2,
            if named {
                "; it is named because it is larger here or fits better, but an offset explains much the same"
            } else {
                ", so not naming it says nothing about it"
            },
            u.shown_by
        );
    }
    for b in &d.blind_blocks {
        let span = match b.t_s {
            Some([t0, t1]) => format!("t_s {t0} .. {t1}"),
            None => format!("lines {} .. {}", b.lines[0], b.lines[1]),
        };
        let _ = writeln!(
            s,
            "  ! withheld block {} of {} ({} rows, {span}) lies beyond what the other rows pin down: {} fitted without it\n      predicts it to {:.1} x the noise, so its withheld error measures extrapolation, not fit;{}\n      rows ordered in time by their load do this: every stretch of a survey should hold rows off the roof and under load",
            b.block,
            d.folds,
            b.rows,
            b.model,
            b.spread_over_noise,
            if b.left_out_of_selection {
                " it was left out of the selection\n      (the verdict is the other blocks'), and the withheld figures below still count it"
            } else {
                " it is counted in the selection,\n      because the blocks left would be fewer than half"
            }
        );
    }
    for x in &d.not_ruled_out {
        let shifts: Vec<String> = x
            .shifts
            .iter()
            .filter(|p| !shown_as_another(p.name))
            .map(|p| {
                format!(
                    "{} = {:.3} (here {:.3}, 95 % CI {:.3} .. {:.3})",
                    p.name, p.with_effect, p.verdict, p.ci95[0], p.ci95[1]
                )
            })
            .collect();
        if shifts.is_empty() {
            continue;
        }
        let _ = writeln!(
            s,
            "  ? {} is not ruled out: {} explains the withheld rows about as well (chi^2 {:.1} against the verdict's {:.1};\n      an effect is named for more than {:.1}), and reads {}:\n      these parameters are known only to the span between the two readings",
            x.effect,
            x.model,
            x.heldout_chi2,
            x.verdict_heldout_chi2,
            x.tolerance_chi2,
            shifts.join("; ")
        );
    }
    if !d.indeterminate_pin_lines.is_empty() {
        let lines: Vec<String> = d.indeterminate_pin_lines.iter().take(8).map(usize::to_string).collect();
        let widest = d.points.iter().map(|p| 2.0 * p.pin_spread[0]).fold(0.0, f64::max);
        let _ = writeln!(
            s,
            "  ! {} rows (lines {}{}): the links carry so little that their pins have no one side of their holes to sit on;\n      which one depends on how the support was loaded, so these rows' heights are uncertain by the clearance's jump,\n      up to {widest:.1} mm between sides; the fits weight them by it (columns pin_equilibria, pin_spread_h_mm of residuals.csv),\n      and the withheld figures after the verdict take each with its pins as its reference shows them (from the inputs alone beside them).",
            d.indeterminate_pin_lines.len(),
            lines.join(", "),
            if d.indeterminate_pin_lines.len() > 8 { ", ..." } else { "" }
        );
        let against = &d.pin_sides_against_statics_lines;
        if !against.is_empty() {
            let lines: Vec<String> = against.iter().take(8).map(usize::to_string).collect();
            let _ = writeln!(
                s,
                "      On {} of them (lines {}{}) the reference shows the pins on another side than the statics expect:\n      the support's loading history, or masses other than the geometry file's, put them there.",
                against.len(),
                lines.join(", "),
                if against.len() > 8 { ", ..." } else { "" }
            );
        }
    }
    if let Some(w) = &d.shield_weight {
        shield_weight_text(&mut s, w);
    }
    let sh = &d.shrink;
    let _ =
        writeln!(s, "\nHOW FAR it shrinks (withheld rows, {} contiguous blocks in {} order):", d.folds, d.block_order);
    for st in &sh.steps {
        let _ = writeln!(
            s,
            "  {:<40} height {:>7.2} mm   pitch {:>7.3} deg",
            st.model, st.heldout_rms_h_mm, st.heldout_rms_pitch_deg
        );
    }
    if let Some([h, p]) = sh.heldout_rms_after_from_inputs {
        let label = "same, pin sides from the inputs alone";
        let _ = writeln!(s, "  {label:<40} height {h:>7.2} mm   pitch {p:>7.3} deg");
    }
    if let Some([h, p]) = sh.heldout_rms_after_one_pin_equilibrium {
        let label = format!("{} rows with one pin equilibrium", d.rows_used - d.indeterminate_pin_lines.len());
        let _ = writeln!(s, "  {label:<40} height {h:>7.2} mm   pitch {p:>7.3} deg");
    }
    let _ = writeln!(s, "\ncandidates alone (withheld height / pitch RMS):");
    for e in &d.effects {
        let _ = writeln!(
            s,
            "  {:<14} {:>7.2} mm {:>7.3} deg  {}{}",
            e.name,
            e.heldout_rms_h_mm,
            e.heldout_rms_pitch_deg,
            if e.selected { "selected" } else { "not selected" },
            if e.identifiable { "" } else { ", not identifiable apart from the others here" }
        );
    }
    s
}

fn scatter(title: &str, x_label: &str, y_label: &str, series: Vec<Series>) -> Scatter {
    Scatter { title: title.into(), x_label: x_label.into(), y_label: y_label.into(), series }
}

/// Picks a plot's x value from a row (`None`: not plotted).
type XKey = fn(&crate::select::RowPoint) -> Option<f64>;

/// The report files: `report.md`, its SVG plots and `residuals.csv`, as (file name, contents).
pub fn report_files(d: &Diagnosis) -> Vec<(String, String)> {
    let mut files = Vec::new();
    let xs: [(&str, &str, XKey); 3] = [
        ("height", "rigid height (mm)", |p| Some(p.height_mm)),
        ("load", "roof load (kN)", |p| Some(p.roof_load_kn)),
        ("position", "roof load from canopy tip (mm)", |p| p.load_from_tip_mm),
    ];
    let chans = [("h", "height residual (mm)"), ("pitch", "pitch residual (deg)")];
    let verdict = if d.verdict.is_empty() { "rigid".to_string() } else { d.verdict.join("+") };
    let mut plots = Vec::new();
    for (ci, (cn, cl)) in chans.iter().enumerate() {
        for (xn, xl, xf) in &xs {
            let pts = |after: bool| {
                d.points
                    .iter()
                    .filter_map(|p| xf(p).map(|x| (x, if after { p.after[ci] } else { p.before[ci] })))
                    .collect()
            };
            let sc = scatter(
                &format!("{cl} vs {xl}"),
                xl,
                cl,
                vec![
                    Series { label: "rigid model".into(), color: "#999999", points: pts(false) },
                    Series { label: format!("with {verdict} (withheld)"), color: "#1f77b4", points: pts(true) },
                ],
            );
            let name = format!("residual_{cn}_vs_{xn}.svg");
            plots.push((name.clone(), format!("{cl} against {xl}, before and after")));
            files.push((name, sc.to_svg()));
        }
    }
    for (k, e) in Effect::ALL.into_iter().enumerate() {
        let pts = |after: bool| {
            d.points.iter().map(|p| (p.height_mm, if after { p.per_effect[k][0] } else { p.before[0] })).collect()
        };
        let sc = scatter(
            &format!("height residual, rigid vs with {} alone (withheld)", e.name()),
            "rigid height (mm)",
            "height residual (mm)",
            vec![
                Series { label: "rigid model".into(), color: "#999999", points: pts(false) },
                Series { label: format!("with {}", e.name()), color: "#d62728", points: pts(true) },
            ],
        );
        let name = format!("effect_{}.svg", e.name());
        plots.push((name.clone(), format!("effect {} alone", e.name())));
        files.push((name, sc.to_svg()));
    }

    let mut md = String::new();
    let _ = writeln!(md, "# Sim-to-real gap diagnosis\n");
    let _ = writeln!(
        md,
        "Verdict: **{}**\n",
        if d.verdict.is_empty() { "rigid model fits within noise".into() } else { d.verdict.join(", ") }
    );
    let _ = writeln!(md, "```text\n{}```\n", summary_text(d));
    let _ = writeln!(md, "## Models on withheld rows\n");
    let _ = writeln!(
        md,
        "| model | params | withheld chi^2 | excess | tolerance | h RMS (mm) | pitch RMS (deg) | eligible | cond |"
    );
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    let mut models: Vec<_> = d.models.iter().collect();
    models.sort_by(|a, b| a.heldout_chi2.total_cmp(&b.heldout_chi2));
    for m in models {
        let _ = writeln!(
            md,
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.3} | {:.4} | {} | {:.1e} |",
            m.model,
            m.n_params,
            m.heldout_chi2,
            m.excess_chi2,
            m.tolerance_chi2,
            m.heldout_rms_h_mm,
            m.heldout_rms_pitch_deg,
            m.eligible,
            m.condition
        );
    }
    let _ = writeln!(md, "\n## Candidate effects\n");
    for e in &d.effects {
        let _ = writeln!(
            md,
            "- **{}** ({}; {}): {}",
            e.name,
            if e.selected { "selected" } else { "not selected" },
            if e.identifiable { "identifiable" } else { "not identifiable apart from the others" },
            fmt_params(d, e.name)
        );
    }
    if let Some(e) = d.effects.iter().find(|e| !e.by_support.is_empty()) {
        let _ = writeln!(
            md,
            "\n### Sensor offsets per support ({})\n",
            if e.selected { "selected" } else { "not selected: what the fit would give" }
        );
        let _ = writeln!(md, "| support | front offset (mm) | 95 % CI | rear offset (mm) | 95 % CI |");
        let _ = writeln!(md, "|---|---|---|---|---|");
        let b = |x: Option<f64>| x.map_or("open".to_string(), |x| format!("{x:.3}"));
        for o in &e.by_support {
            let _ = writeln!(
                md,
                "| {} | {:+.3} | {} .. {} | {:+.3} | {} .. {} |",
                o.support,
                o.front_offset_mm,
                b(o.front_ci95[0]),
                b(o.front_ci95[1]),
                o.rear_offset_mm,
                b(o.rear_ci95[0]),
                b(o.rear_ci95[1])
            );
        }
    }
    let _ = writeln!(md, "\n## Where\n");
    let groups = |bands: &[Band]| -> Vec<(String, GroupStats)> {
        bands.iter().map(|b| (format!("{:.0} .. {:.0}", b.lo, b.hi), b.rows.clone())).collect()
    };
    let mut by_position = groups(&d.where_.load_from_tip_mm);
    if d.where_.load_not_placed.n > 0 {
        by_position.push(("not placed (off the roof or too light)".into(), d.where_.load_not_placed.clone()));
    }
    let by_support: Vec<(String, GroupStats)> =
        d.where_.by_support.iter().map(|x| (x.support.clone(), x.rows.clone())).collect();
    for (what, rows) in [
        ("height (mm)", groups(&d.where_.height_mm)),
        ("roof load (kN)", groups(&d.where_.roof_load_kn)),
        ("load from tip (mm)", by_position),
        ("support", by_support),
    ] {
        if rows.is_empty() {
            continue;
        }
        let _ =
            writeln!(md, "| {what} | n | mean h | RMS h | mean pitch | RMS pitch | after RMS h | after RMS pitch |");
        let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
        for (label, b) in rows {
            let _ = writeln!(
                md,
                "| {label} | {} | {:+.3} | {:.3} | {:+.4} | {:.4} | {:.3} | {:.4} |",
                b.n,
                b.mean_h_mm,
                b.rms_h_mm,
                b.mean_pitch_deg,
                b.rms_pitch_deg,
                b.after_rms_h_mm,
                b.after_rms_pitch_deg
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "Every row's residuals, before and after (withheld), with the row's input line: [residuals.csv](residuals.csv).\n"
    );
    let _ = writeln!(md, "## Plots\n");
    for (name, caption) in &plots {
        let _ = writeln!(md, "![{caption}]({name})\n");
    }
    files.insert(0, ("report.md".into(), md));
    files.push(("residuals.csv".into(), residuals_csv(d)));
    files
}

/// Every used row's residuals as CSV: its input line, rigid height, roof load and load position
/// (empty where the load has none), the link forces, their expected signs, how many sides of
/// their holes the pins have in equilibrium and how far apart the poses of those sides lie (half
/// their spread), the rigid model's residual, the verdict's withheld residual (the pins in the
/// state the reference shows where more than one side is in equilibrium), the same with the
/// pins where the statics expect them (the inputs alone) and each effect's alone (height mm,
/// pitch deg). For looking at the misses row by row.
pub fn residuals_csv(d: &Diagnosis) -> String {
    let mut s = String::from(
        "line,height_mm,roof_load_kn,load_from_tip_mm,rear_link_kn,front_link_kn,rear_link_sign,front_link_sign,pin_equilibria,pin_spread_h_mm,pin_spread_pitch_deg,before_h_mm,before_pitch_deg,after_h_mm,after_pitch_deg,after_from_inputs_h_mm,after_from_inputs_pitch_deg",
    );
    for e in Effect::ALL {
        let _ = write!(s, ",{0}_h_mm,{0}_pitch_deg", e.name());
    }
    s.push('\n');
    for p in &d.points {
        let pos = p.load_from_tip_mm.map_or(String::new(), |v| format!("{v:.1}"));
        let _ = write!(
            s,
            "{},{:.3},{:.3},{pos},{:.3},{:.3},{:.3},{:.3},{},{:.4},{:.5},{:.4},{:.5},{:.4},{:.5},{:.4},{:.5}",
            p.line,
            p.height_mm,
            p.roof_load_kn,
            p.link_kn[0],
            p.link_kn[1],
            p.link_sign[0],
            p.link_sign[1],
            p.pin_equilibria,
            p.pin_spread[0],
            p.pin_spread[1],
            p.before[0],
            p.before[1],
            p.after[0],
            p.after[1],
            p.after_from_inputs[0],
            p.after_from_inputs[1]
        );
        for r in &p.per_effect {
            let _ = write!(s, ",{:.4},{:.5}", r[0], r[1]);
        }
        s.push('\n');
    }
    s
}
