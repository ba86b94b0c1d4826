//! The log formats. One record per support per logged cycle, as a CSV row (header line first) or
//! a JSON Lines object with the same names; alarm records have their own small table.
//!
//! Floats are written in the shortest form that reads back to the same `f64` (so a log equals
//! what was published, bit for bit); NaN is an empty CSV field or JSON `null`. Every writer
//! appends to a caller's `Vec<u8>`, which is cleared and reused, so logging a cycle allocates
//! nothing once the buffer has grown.
//!
//! The CSV columns `s_front_mm, s_rear_mm, p_front_mpa, p_rear_mpa` (and `t_s`, `support`) are
//! the names the diagnosis tool reads, so a log joined with reference measurements
//! (`h_meas_mm`, `pitch_meas_deg`) is a valid `shieldpose diagnose` input.

use shieldpose_shm_types::{AlarmRecord, FaceAttitude, SupportAttitude};

/// A float field of [`SupportAttitude`]: its column name and accessor.
pub type FloatColumn = (&'static str, fn(&SupportAttitude) -> f64);

/// The float columns, in file order, after the integer columns of [`INT_COLUMNS`].
pub const FLOAT_COLUMNS: [FloatColumn; 28] = [
    ("s_front_mm", |a| a.front_column_mm),
    ("s_rear_mm", |a| a.rear_column_mm),
    ("s_fl_mm", |a| a.column_fl_mm),
    ("s_fr_mm", |a| a.column_fr_mm),
    ("s_rl_mm", |a| a.column_rl_mm),
    ("s_rr_mm", |a| a.column_rr_mm),
    ("height_mm", |a| a.height_mm),
    ("pitch_deg", |a| a.pitch_deg),
    ("shield_angle_deg", |a| a.shield_angle_deg),
    ("front_link_angle_deg", |a| a.front_link_angle_deg),
    ("rear_link_angle_deg", |a| a.rear_link_angle_deg),
    ("front_column_angle_deg", |a| a.front_column_inclination_deg),
    ("rear_column_angle_deg", |a| a.rear_column_inclination_deg),
    ("front_lr_diff_mm", |a| a.front_lr_difference_mm),
    ("rear_lr_diff_mm", |a| a.rear_lr_difference_mm),
    ("roll_deg", |a| a.canopy_roll_deg),
    ("p_front_mpa", |a| a.front_pressure_mpa),
    ("p_rear_mpa", |a| a.rear_pressure_mpa),
    ("p_fl_mpa", |a| a.pressure_fl_mpa),
    ("p_fr_mpa", |a| a.pressure_fr_mpa),
    ("p_rl_mpa", |a| a.pressure_rl_mpa),
    ("p_rr_mpa", |a| a.pressure_rr_mpa),
    ("f_front_kn", |a| a.front_force_kn),
    ("f_rear_kn", |a| a.rear_force_kn),
    ("roof_load_kn", |a| a.roof_load_kn),
    ("load_from_tip_mm", |a| a.roof_load_from_tip_mm),
    ("sigma_height_mm", |a| a.sigma_height_mm),
    ("sigma_pitch_deg", |a| a.sigma_pitch_deg),
];

/// The leading columns: time (unix seconds of the cycle's publish, nanosecond digits), cycle,
/// support id, status bits (decimal), status names (`|`-separated), solver outcome code,
/// iterations, solve time, newest input time (unix ns).
pub const INT_COLUMNS: [&str; 9] = [
    "t_s",
    "cycle",
    "support",
    "status",
    "flags",
    "solver_outcome",
    "solver_iterations",
    "solve_time_ns",
    "newest_input_ns",
];

/// Columns of the alarm log.
pub const ALARM_COLUMNS: [&str; 9] =
    ["t_s", "sequence", "cycle", "rule", "support", "transition", "value", "limit", "active_alarms"];

/// Appends the CSV header of the attitude log (with newline).
pub fn csv_header(out: &mut Vec<u8>) {
    let names = INT_COLUMNS.iter().copied().chain(FLOAT_COLUMNS.iter().map(|c| c.0));
    for (i, name) in names.enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(name.as_bytes());
    }
    out.push(b'\n');
}

/// Appends the CSV header of the alarm log.
pub fn alarm_csv_header(out: &mut Vec<u8>) {
    out.extend_from_slice(ALARM_COLUMNS.join(",").as_bytes());
    out.push(b'\n');
}

/// Reusable number formatting buffers.
#[derive(Default)]
pub struct Formatter {
    float: zmij::Buffer,
    int: itoa::Buffer,
}

impl Formatter {
    fn int(&mut self, out: &mut Vec<u8>, v: impl itoa::Integer) {
        out.extend_from_slice(self.int.format(v).as_bytes());
    }

    /// Shortest round-trip form; NaN as `nan_text`; infinities as `inf` / `-inf` (CSV) or
    /// `nan_text` (JSON has no infinity).
    fn float(&mut self, out: &mut Vec<u8>, v: f64, nan_text: &[u8], json: bool) {
        if v.is_finite() {
            out.extend_from_slice(self.float.format_finite(v).as_bytes());
        } else if v.is_nan() || json {
            out.extend_from_slice(nan_text);
        } else if v > 0.0 {
            out.extend_from_slice(b"inf");
        } else {
            out.extend_from_slice(b"-inf");
        }
    }

    fn time(&mut self, out: &mut Vec<u8>, unix_ns: u64) {
        self.int(out, unix_ns / 1_000_000_000);
        out.push(b'.');
        let frac = unix_ns % 1_000_000_000;
        let digits = self.int.format(frac).as_bytes();
        out.extend(std::iter::repeat_n(b'0', 9 - digits.len()));
        out.extend_from_slice(digits);
    }

    fn flags(out: &mut Vec<u8>, a: &SupportAttitude) {
        for (i, name) in a.status.names().enumerate() {
            if i > 0 {
                out.push(b'|');
            }
            out.extend_from_slice(name.as_bytes());
        }
    }

    fn ints(&mut self, out: &mut Vec<u8>, face: &FaceAttitude, a: &SupportAttitude, sep: &[&[u8]; 9]) {
        out.extend_from_slice(sep[0]);
        self.time(out, face.wall_clock_ns);
        out.extend_from_slice(sep[1]);
        self.int(out, face.cycle);
        out.extend_from_slice(sep[2]);
        self.int(out, a.support_id);
        out.extend_from_slice(sep[3]);
        self.int(out, a.status.bits);
        out.extend_from_slice(sep[4]);
        Self::flags(out, a);
        out.extend_from_slice(sep[5]);
        self.int(out, a.solver_outcome);
        out.extend_from_slice(sep[6]);
        self.int(out, a.solver_iterations);
        out.extend_from_slice(sep[7]);
        self.int(out, a.solve_time_ns);
        out.extend_from_slice(sep[8]);
        self.int(out, a.newest_input_ns);
    }

    /// Appends one CSV row per support in use of `face`.
    pub fn csv_rows(&mut self, face: &FaceAttitude, out: &mut Vec<u8>) {
        const SEP: [&[u8]; 9] = [b"", b",", b",", b",", b",", b",", b",", b",", b","];
        for a in face.in_use() {
            self.ints(out, face, a, &SEP);
            for (_, get) in FLOAT_COLUMNS {
                out.push(b',');
                self.float(out, get(a), b"", false);
            }
            out.push(b'\n');
        }
    }

    /// Appends one JSON object (one line) per support in use of `face`, keys as the CSV header.
    pub fn jsonl_rows(&mut self, face: &FaceAttitude, out: &mut Vec<u8>) {
        const SEP: [&[u8]; 9] = [
            b"{\"t_s\":",
            b",\"cycle\":",
            b",\"support\":",
            b",\"status\":",
            b",\"flags\":\"",
            b"\",\"solver_outcome\":",
            b",\"solver_iterations\":",
            b",\"solve_time_ns\":",
            b",\"newest_input_ns\":",
        ];
        for a in face.in_use() {
            self.ints(out, face, a, &SEP);
            for (name, get) in FLOAT_COLUMNS {
                out.extend_from_slice(b",\"");
                out.extend_from_slice(name.as_bytes());
                out.extend_from_slice(b"\":");
                self.float(out, get(a), b"null", true);
            }
            out.extend_from_slice(b"}\n");
        }
    }

    /// Appends one alarm record as a CSV row (`json` false) or a JSON line.
    pub fn alarm_row(&mut self, r: &AlarmRecord, json: bool, out: &mut Vec<u8>) {
        let rule = r.rule().map_or("unknown", |rule| rule.name());
        let transition = match r.transition() {
            Some(shieldpose_shm_types::AlarmTransition::Raise) => "raise",
            Some(shieldpose_shm_types::AlarmTransition::Clear) => "clear",
            None => "unknown",
        };
        let (nan, q): (&[u8], &[u8]) = if json { (b"null", b"\"") } else { (b"", b"") };
        let key = |out: &mut Vec<u8>, i: usize| {
            if json {
                out.extend_from_slice(if i == 0 { b"{\"" } else { b",\"" });
                out.extend_from_slice(ALARM_COLUMNS[i].as_bytes());
                out.extend_from_slice(b"\":");
            } else if i > 0 {
                out.push(b',');
            }
        };
        key(out, 0);
        self.time(out, r.wall_clock_ns);
        key(out, 1);
        self.int(out, r.sequence);
        key(out, 2);
        if r.cycle == shieldpose_shm_types::NO_CYCLE {
            out.extend_from_slice(nan);
        } else {
            self.int(out, r.cycle);
        }
        key(out, 3);
        out.extend_from_slice(q);
        out.extend_from_slice(rule.as_bytes());
        out.extend_from_slice(q);
        key(out, 4);
        self.int(out, r.support_id);
        key(out, 5);
        out.extend_from_slice(q);
        out.extend_from_slice(transition.as_bytes());
        out.extend_from_slice(q);
        key(out, 6);
        self.float(out, r.value, nan, json);
        key(out, 7);
        self.float(out, r.limit, nan, json);
        key(out, 8);
        self.int(out, r.active_alarms);
        if json {
            out.push(b'}');
        }
        out.push(b'\n');
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_shm_types::SupportStatus;

    fn face() -> Box<FaceAttitude> {
        let mut face = Box::new(FaceAttitude::ZEROED);
        face.cycle = 42;
        face.wall_clock_ns = 1_700_000_000_012_345_678;
        face.supports[0] = SupportAttitude::unsolved(3);
        let mut a = SupportAttitude::ZEROED;
        a.support_id = 7;
        a.status = SupportStatus::STALE | SupportStatus::LR_MISMATCH;
        a.front_column_mm = 2012.345;
        a.pitch_deg = -0.1 + 0.2;
        a.roof_load_kn = f64::INFINITY;
        face.supports[1] = a;
        face.supports_in_use = 2;
        face
    }

    #[test]
    fn csv_header_and_rows_line_up() {
        let mut out = Vec::new();
        csv_header(&mut out);
        let f = face();
        Formatter::default().csv_rows(&f, &mut out);
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3);
        let header: Vec<&str> = lines[0].split(',').collect();
        assert_eq!(header.len(), 37);
        for name in ["t_s", "cycle", "support", "status", "s_front_mm", "s_rear_mm", "p_front_mpa", "p_rear_mpa"] {
            assert!(header.contains(&name), "{name}");
        }
        let row: Vec<&str> = lines[2].split(',').collect();
        assert_eq!(row.len(), header.len());
        let col = |name: &str| row[header.iter().position(|h| *h == name).unwrap()];
        assert_eq!(col("t_s"), "1700000000.012345678");
        assert_eq!(col("cycle"), "42");
        assert_eq!(col("support"), "7");
        assert_eq!(col("status"), "65");
        assert_eq!(col("flags"), "STALE|LR_MISMATCH");
        assert_eq!(col("s_front_mm").parse::<f64>().unwrap(), 2012.345);
        assert_eq!(col("pitch_deg").parse::<f64>().unwrap(), -0.1 + 0.2);
        assert_eq!(col("roof_load_kn"), "inf");
        let unsolved: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(unsolved[header.iter().position(|h| *h == "height_mm").unwrap()], "");
    }

    #[test]
    fn jsonl_rows_are_objects_with_the_same_keys() {
        let mut out = Vec::new();
        Formatter::default().jsonl_rows(&face(), &mut out);
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 2);
        assert!(lines[0].starts_with("{\"t_s\":1700000000.012345678,\"cycle\":42,\"support\":3,"));
        assert!(lines[0].contains("\"height_mm\":null"));
        assert!(lines[1].contains("\"flags\":\"STALE|LR_MISMATCH\""));
        assert!(lines[1].contains("\"s_front_mm\":2012.345,"));
        assert!(lines[1].contains("\"roof_load_kn\":null"));
        assert!(lines[1].ends_with('}'));
        assert_eq!(lines[1].matches("\":").count(), INT_COLUMNS.len() + FLOAT_COLUMNS.len());
    }

    #[test]
    fn alarm_rows() {
        let r = AlarmRecord {
            sequence: 5,
            wall_clock_ns: 2_000_000_001,
            cycle: shieldpose_shm_types::NO_CYCLE,
            value: f64::NAN,
            limit: 0.5,
            rule: shieldpose_shm_types::AlarmRule::DaemonGone.code(),
            support_id: 0,
            transition: shieldpose_shm_types::AlarmTransition::Raise.code(),
            reserved0: 0,
            reserved1: 0,
            active_alarms: 1,
            layout_version: 1,
        };
        let mut out = Vec::new();
        let mut fmt = Formatter::default();
        fmt.alarm_row(&r, false, &mut out);
        fmt.alarm_row(&r, true, &mut out);
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "2.000000001,5,,daemon_gone,0,raise,,0.5,1");
        assert_eq!(
            lines[1],
            "{\"t_s\":2.000000001,\"sequence\":5,\"cycle\":null,\"rule\":\"daemon_gone\",\"support\":0,\
             \"transition\":\"raise\",\"value\":null,\"limit\":0.5,\"active_alarms\":1}"
        );
    }
}
