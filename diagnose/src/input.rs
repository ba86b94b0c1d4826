//! The CSV input: a header line, columns in any order, extra columns ignored, one row per
//! observed pose. Required columns: `s_front_mm`, `s_rear_mm` (column lengths as the system knows
//! them, group means), `p_front_mpa`, `p_rear_mpa` (rodless-chamber pressures, group means),
//! `h_meas_mm`, `pitch_meas_deg` (independent reference: canopy tip height above the floor, pitch
//! positive head-up). Optional: `support`, `t_s`. Malformed rows are kept as [`SkippedRow`]s with
//! their 1-based line number; blank lines and lines starting with `#` are ignored.

use crate::DiagnoseError;
use serde::Serialize;

/// One observed pose.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Observation {
    /// 1-based line number in the input (0 when not read from a file).
    pub line: usize,
    /// Front column length S1 as the system knows it (mm).
    pub s_front_mm: f64,
    /// Rear column length S2 as the system knows it (mm).
    pub s_rear_mm: f64,
    /// Front columns' rodless-chamber pressure (MPa).
    pub p_front_mpa: f64,
    /// Rear columns' rodless-chamber pressure (MPa).
    pub p_rear_mpa: f64,
    /// Measured support height (mm).
    pub h_meas_mm: f64,
    /// Measured canopy pitch (deg, head-up positive).
    pub pitch_meas_deg: f64,
    /// Support identifier, when given.
    pub support: Option<String>,
    /// Time stamp (s), when given.
    pub t_s: Option<f64>,
}

/// Puts `rows` in time order by `key`, as a survey whose rows follow their load or their height
/// would log them: sorted, `t_s` renumbered 0, 1, ... in that order and each `line` the one a CSV
/// of them would give (the header is line 1). Why both: the diagnosis cuts its withheld blocks in
/// `t_s` order, so sorting the rows alone would leave its blocks as they were.
pub fn order_in_time(rows: &mut [Observation], key: impl Fn(&Observation) -> f64) {
    rows.sort_by(|a, b| key(a).total_cmp(&key(b)));
    for (k, r) in rows.iter_mut().enumerate() {
        (r.line, r.t_s) = (k + 2, Some(k as f64));
    }
}

/// A row that was not used, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SkippedRow {
    /// 1-based line number (0 when not read from a file).
    pub line: usize,
    /// What was wrong with it.
    pub reason: String,
    /// Its support identifier, where the row has a readable `support` field.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub support: Option<String>,
}

/// The parsed input.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Dataset {
    /// Rows that parsed, in file order.
    pub rows: Vec<Observation>,
    /// Rows that did not.
    pub skipped: Vec<SkippedRow>,
}

impl Dataset {
    /// The distinct `support` identifiers of the parsed rows, in order of first appearance
    /// (empty without a `support` column). Why: a face log joined with a survey holds several
    /// supports, each with its own length sensors (so its own offsets) and its own pins.
    pub fn supports(&self) -> Vec<&str> {
        let mut ids: Vec<&str> = Vec::new();
        for id in self.rows.iter().filter_map(|r| r.support.as_deref()) {
            if !ids.contains(&id) {
                ids.push(id);
            }
        }
        ids
    }

    /// The rows of support `id` alone; skipped rows are kept where they are of that support or
    /// their support could not be read (they are still reported).
    ///
    /// # Errors
    /// [`DiagnoseError::UnknownSupport`] when no parsed row is of support `id`.
    pub fn only_support(&self, id: &str) -> Result<Dataset, DiagnoseError> {
        let rows: Vec<Observation> = self.rows.iter().filter(|r| r.support.as_deref() == Some(id)).cloned().collect();
        if rows.is_empty() {
            return Err(DiagnoseError::UnknownSupport {
                id: id.to_string(),
                known: self.supports().into_iter().map(str::to_string).collect(),
            });
        }
        let skipped = self.skipped.iter().filter(|k| k.support.as_deref().is_none_or(|s| s == id)).cloned().collect();
        Ok(Dataset { rows, skipped })
    }
}

const REQUIRED: [&str; 6] = ["s_front_mm", "s_rear_mm", "p_front_mpa", "p_rear_mpa", "h_meas_mm", "pitch_meas_deg"];

/// Parses the CSV text. Fields are comma-separated and may be double-quoted (no embedded
/// commas in numbers are supported; quotes are stripped).
///
/// # Errors
/// [`DiagnoseError::Empty`] without a header, [`DiagnoseError::MissingColumn`] or
/// [`DiagnoseError::DuplicateColumn`] for a bad header. Bad rows are not errors: they land in
/// [`Dataset::skipped`].
pub fn parse_csv(text: &str) -> Result<Dataset, DiagnoseError> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| {
        let t = l.trim();
        !t.is_empty() && !t.starts_with('#')
    });
    let Some((_, header)) = lines.next() else {
        return Err(DiagnoseError::Empty);
    };
    let names: Vec<String> = split(header).map(|s| s.to_ascii_lowercase()).collect();
    for (k, n) in names.iter().enumerate() {
        if names[..k].contains(n) {
            return Err(DiagnoseError::DuplicateColumn { name: n.clone() });
        }
    }
    let find = |n: &str| names.iter().position(|h| h == n);
    let mut idx = [0usize; 6];
    for (slot, name) in idx.iter_mut().zip(REQUIRED) {
        *slot = find(name).ok_or(DiagnoseError::MissingColumn { name })?;
    }
    let support_col = find("support");
    let t_col = find("t_s");
    let mut out = Dataset::default();
    let mut fields: Vec<&str> = Vec::with_capacity(names.len());
    for (k, line) in lines {
        let line_no = k + 1;
        fields.clear();
        fields.extend(split(line));
        let support = support_col.and_then(|c| fields.get(c)).filter(|s| !s.is_empty()).map(|s| s.to_string());
        if fields.len() < names.len() {
            out.skipped.push(SkippedRow {
                line: line_no,
                reason: format!("{} fields, the header has {}", fields.len(), names.len()),
                support,
            });
            continue;
        }
        let mut vals = [0.0f64; 6];
        let mut bad = None;
        for (v, (&col, name)) in vals.iter_mut().zip(idx.iter().zip(REQUIRED)) {
            match fields[col].parse::<f64>() {
                Ok(x) if x.is_finite() => *v = x,
                _ => {
                    bad = Some(format!("`{name}` = {:?} is not a finite number", fields[col]));
                    break;
                }
            }
        }
        if bad.is_none() {
            bad = plausibility(&vals);
        }
        if let Some(reason) = bad {
            out.skipped.push(SkippedRow { line: line_no, reason, support });
            continue;
        }
        let t_s = match t_col.map(|c| fields[c]) {
            None | Some("") => None,
            Some(t) => match t.parse::<f64>() {
                Ok(x) if x.is_finite() => Some(x),
                _ => {
                    out.skipped.push(SkippedRow {
                        line: line_no,
                        reason: format!("`t_s` = {t:?} is not a number"),
                        support,
                    });
                    continue;
                }
            },
        };
        out.rows.push(Observation {
            line: line_no,
            s_front_mm: vals[0],
            s_rear_mm: vals[1],
            p_front_mpa: vals[2],
            p_rear_mpa: vals[3],
            h_meas_mm: vals[4],
            pitch_meas_deg: vals[5],
            support,
            t_s,
        });
    }
    Ok(out)
}

/// Range checks that catch unit mix-ups (bar for MPa, rad for deg) rather than physics.
fn plausibility(v: &[f64; 6]) -> Option<String> {
    for (name, p) in [("p_front_mpa", v[2]), ("p_rear_mpa", v[3])] {
        if !(-1.0..=100.0).contains(&p) {
            return Some(format!("`{name}` = {p} MPa is outside -1..=100 MPa (bar instead of MPa?)"));
        }
    }
    if v[5].abs() > 60.0 {
        return Some(format!("`pitch_meas_deg` = {} is beyond +-60 deg", v[5]));
    }
    None
}

fn split(line: &str) -> impl Iterator<Item = &str> {
    line.split(',').map(|f| f.trim().trim_matches('"').trim())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_column_order_and_extra_columns() {
        let text = "t_s,h_meas_mm,extra,pitch_meas_deg,s_rear_mm,s_front_mm,p_rear_mpa,p_front_mpa,support\n\
                    1.5,2467.2,foo,-0.35,2100,2100,20,21,S12\n";
        let d = parse_csv(text).unwrap();
        assert_eq!(d.rows.len(), 1);
        let r = &d.rows[0];
        assert_eq!((r.s_front_mm, r.s_rear_mm, r.p_front_mpa, r.p_rear_mpa), (2100.0, 2100.0, 21.0, 20.0));
        assert_eq!((r.h_meas_mm, r.pitch_meas_deg, r.t_s), (2467.2, -0.35, Some(1.5)));
        assert_eq!(r.support.as_deref(), Some("S12"));
        assert_eq!(r.line, 2);
    }

    #[test]
    fn malformed_rows_are_skipped_with_line_numbers() {
        let text = "s_front_mm,s_rear_mm,p_front_mpa,p_rear_mpa,h_meas_mm,pitch_meas_deg\n\
                    2100,2100,20,20,2467,-0.3\n\
                    2100,abc,20,20,2467,-0.3\n\
                    \n\
                    2100,2100,20\n\
                    2100,2100,250,20,2467,-0.3\n\
                    2100,2100,20,20,NaN,-0.3\n";
        let d = parse_csv(text).unwrap();
        assert_eq!(d.rows.len(), 1);
        let lines: Vec<usize> = d.skipped.iter().map(|s| s.line).collect();
        assert_eq!(lines, vec![3, 5, 6, 7]);
        assert!(d.skipped[0].reason.contains("s_rear_mm"));
    }

    /// A face log holds several supports: they are listed in order of first appearance, one
    /// is picked with its skipped rows (and those whose support is unreadable), and an unknown
    /// one is a clear error that lists the known ones.
    #[test]
    fn rows_of_one_support_are_picked_out() {
        let text = "support,s_front_mm,s_rear_mm,p_front_mpa,p_rear_mpa,h_meas_mm,pitch_meas_deg\n\
                    7,2100,2100,20,20,2467,-0.3\n\
                    3,2100,2100,20,20,2467,-0.3\n\
                    7,2110,2100,20,20,2470,-0.3\n\
                    3,2100,x,20,20,2467,-0.3\n\
                    7,2100,x,20,20,2467,-0.3\n\
                    \n";
        let d = parse_csv(text).unwrap();
        assert_eq!(d.supports(), vec!["7", "3"]);
        let seven = d.only_support("7").unwrap();
        assert_eq!(seven.rows.iter().map(|r| r.line).collect::<Vec<_>>(), vec![2, 4]);
        assert_eq!(seven.skipped.iter().map(|k| k.line).collect::<Vec<_>>(), vec![6]);
        assert_eq!(seven.supports(), vec!["7"]);
        let e = d.only_support("12").unwrap_err();
        assert_eq!(e, DiagnoseError::UnknownSupport { id: "12".into(), known: vec!["7".into(), "3".into()] });
        assert!(e.to_string().contains("7, 3"), "{e}");
        let none = parse_csv(
            "s_front_mm,s_rear_mm,p_front_mpa,p_rear_mpa,h_meas_mm,pitch_meas_deg\n2100,2100,20,20,2467,-0.3\n",
        );
        let none = none.unwrap();
        assert!(none.supports().is_empty());
        assert!(none.only_support("1").unwrap_err().to_string().contains("no `support` column"));
    }

    #[test]
    fn header_errors() {
        assert_eq!(parse_csv(""), Err(DiagnoseError::Empty));
        assert_eq!(
            parse_csv("s_front_mm,s_rear_mm,p_front_mpa,p_rear_mpa,h_meas_mm\n"),
            Err(DiagnoseError::MissingColumn { name: "pitch_meas_deg" })
        );
        assert!(matches!(parse_csv("a,a\n"), Err(DiagnoseError::DuplicateColumn { .. })));
    }
}
