//! The control loop's configuration file (`control.toml`, for `shieldpose control`): daemon
//! instance, cycle timing, deadband and rate limits, interlocks, compression compensation,
//! the valve frame sink and the initial targets per support.
//!
//! Every section and key is optional; the defaults are the values documented in
//! `config/examples/control.toml`. Relative paths are relative to the file's own directory.

use crate::{ConfigError, SupportConfig};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Which column length the loop closes on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Feedback {
    /// The measured column lengths (the displacement sensors see the compression): the paper's
    /// recommendation and the default.
    Measured,
    /// Flow lengths integrated from the loop's own valve commands and the configured flow rates
    /// (no length sensor in the loop, as in flow-metered control): the compression must then be
    /// subtracted from the model (see [`Compensation`]).
    Flow,
}

/// Column compression compensation (Eq. (17)-(18): a group shortens by `F / (n k(L0))`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Compensation {
    /// Master switch: `false` turns every term below off (to measure its effect).
    pub enabled: bool,
    /// With [`Feedback::Flow`]: the length fed back is `L_flow - F(p)/(n k(L))` with the measured
    /// group pressure `p`, instead of `L_flow`.
    pub flow_compression: bool,
    /// The load to come: set each group `dS(p_expected) - dS(p_measured)` longer than the
    /// target needs (never shorter), so that when the pressure later rises to
    /// `expected_pressure_mpa` (roof weighting after setting) the column stands at the target.
    /// `None`: no anticipation.
    pub expected_pressure_mpa: Option<f64>,
}

/// Where valve command frames go.
#[derive(Debug, Clone, PartialEq)]
pub enum SinkConfig {
    /// Nowhere: commands are only published on the valve service (dry run).
    None,
    /// A SocketCAN interface.
    SocketCan {
        /// Interface name (`can0`, `vcan0`).
        interface: String,
    },
    /// A `candump -l` log file (created or truncated).
    Candump {
        /// The file.
        path: PathBuf,
        /// Interface name written into each line.
        interface: String,
    },
}

/// An initial target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TargetConfig {
    /// Support id (1..=255).
    pub support: u8,
    /// Height (mm).
    pub height_mm: f64,
    /// Pitch (deg, head-up positive).
    pub pitch_deg: f64,
}

/// The whole control configuration, loaded and validated.
#[derive(Debug, Clone)]
pub struct ControlConfig {
    /// The file it came from (or `default`).
    pub origin: String,
    /// Support geometry (inverse kinematics, stroke, Eq. (17) column data).
    pub support: SupportConfig,
    /// An iceoryx2 config file to load explicitly (under systemd: always).
    pub iceoryx2_config: Option<PathBuf>,
    /// Daemon instance; `None`: the default services.
    pub instance: Option<String>,
    /// Control cycle period (default 100 ms).
    pub period: Duration,
    /// Work budget per control cycle (default 5 ms); longer is a deadline miss.
    pub deadline: Duration,
    /// Length deadband per group (mm): within `±deadband` of the set length the group holds.
    pub deadband_mm: f64,
    /// Expected raise rate of a group's length (mm/s), for pulse timing and flow feedback.
    pub raise_rate_mm_s: f64,
    /// Expected lower rate (mm/s).
    pub lower_rate_mm_s: f64,
    /// Shortest valve pulse (valve response); shorter corrections are not commanded.
    pub min_pulse: Duration,
    /// Shortest time between a raise and a following lower of the same group (or back).
    pub reversal_gap: Duration,
    /// Longest uninterrupted raise or lower; then the group holds with TIMEOUT until a new target.
    pub max_command: Duration,
    /// Distance from either stroke end (mm) at which raising (lowering) stops.
    pub stroke_margin_mm: f64,
    /// Control cycles without a new attitude sample after which the daemon counts as gone.
    pub daemon_gone_cycles: u32,
    /// Hold a support while any alarm in this list is active for it or face-wide
    /// (`shieldpose alarm` rule names; default: every rule but `not_set`).
    pub inhibit_alarms: Vec<String>,
    /// Re-send every support's command at least this often (keep-alive for the valve
    /// controllers); changes are sent at once.
    pub refresh: Duration,
    /// Length fed back.
    pub feedback: Feedback,
    /// Compression compensation.
    pub compensation: Compensation,
    /// Valve frame sink.
    pub sink: SinkConfig,
    /// Initial targets.
    pub targets: Vec<TargetConfig>,
}

/// Alarm rule names of `shieldpose alarm` (shm-types `AlarmRule::name`).
pub const ALARM_RULE_NAMES: [&str; 13] = [
    "height_low",
    "height_high",
    "pitch_head_up",
    "pitch_low_head",
    "twist",
    "not_set",
    "yield",
    "tip_loading",
    "heel_loading",
    "stale_sensor",
    "solver_failure",
    "deadline_miss",
    "daemon_gone",
];

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawControl {
    #[serde(default)]
    support: RawSupport,
    #[serde(default)]
    ipc: RawIpc,
    #[serde(default)]
    cycle: RawCycle,
    #[serde(default)]
    valves: RawValves,
    #[serde(default)]
    interlocks: RawInterlocks,
    #[serde(default)]
    compensation: RawCompensation,
    #[serde(default)]
    sink: RawSink,
    #[serde(default)]
    target: Vec<RawTarget>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSupport {
    geometry: Option<PathBuf>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawIpc {
    iceoryx2_config: Option<PathBuf>,
    #[serde(default)]
    instance: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawCycle {
    period_ms: f64,
    deadline_ms: f64,
    refresh_ms: f64,
}

impl Default for RawCycle {
    fn default() -> Self {
        RawCycle { period_ms: 100.0, deadline_ms: 5.0, refresh_ms: 1000.0 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawValves {
    deadband_mm: f64,
    raise_rate_mm_s: f64,
    lower_rate_mm_s: f64,
    min_pulse_ms: f64,
    reversal_gap_ms: f64,
    max_command_s: f64,
    feedback: String,
}

impl Default for RawValves {
    fn default() -> Self {
        RawValves {
            deadband_mm: 0.25,
            raise_rate_mm_s: 20.0,
            lower_rate_mm_s: 30.0,
            min_pulse_ms: 10.0,
            reversal_gap_ms: 300.0,
            max_command_s: 60.0,
            feedback: "measured".into(),
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawInterlocks {
    stroke_margin_mm: f64,
    daemon_gone_cycles: i64,
    alarms: Option<Vec<String>>,
}

impl Default for RawInterlocks {
    fn default() -> Self {
        RawInterlocks { stroke_margin_mm: 5.0, daemon_gone_cycles: 3, alarms: None }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawCompensation {
    enabled: bool,
    flow_compression: bool,
    expected_pressure_mpa: Option<f64>,
}

impl Default for RawCompensation {
    fn default() -> Self {
        RawCompensation { enabled: true, flow_compression: true, expected_pressure_mpa: None }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawSink {
    kind: String,
    interface: String,
    path: Option<PathBuf>,
}

impl Default for RawSink {
    fn default() -> Self {
        RawSink { kind: "none".into(), interface: "can0".into(), path: None }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTarget {
    support: i64,
    height_mm: f64,
    #[serde(default)]
    pitch_deg: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        // The empty file is valid (tested by `defaults_are_valid`); the fallback repeats it.
        Self::from_toml_str("", "default", None).unwrap_or_else(|_| Self::fallback())
    }
}

impl ControlConfig {
    fn fallback() -> Self {
        ControlConfig {
            origin: "default".into(),
            support: SupportConfig::paper(),
            iceoryx2_config: None,
            instance: None,
            period: Duration::from_millis(100),
            deadline: Duration::from_millis(5),
            deadband_mm: 0.25,
            raise_rate_mm_s: 20.0,
            lower_rate_mm_s: 30.0,
            min_pulse: Duration::from_millis(10),
            reversal_gap: Duration::from_millis(300),
            max_command: Duration::from_secs(60),
            stroke_margin_mm: 5.0,
            daemon_gone_cycles: 3,
            inhibit_alarms: default_alarms(),
            refresh: Duration::from_secs(1),
            feedback: Feedback::Measured,
            compensation: Compensation { enabled: true, flow_compression: true, expected_pressure_mpa: None },
            sink: SinkConfig::None,
            targets: Vec::new(),
        }
    }

    /// Loads and validates a control config file.
    ///
    /// # Errors
    /// [`ConfigError`] with the file, the key and the reason.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::from_toml_str(&text, &path.display().to_string(), path.parent())
    }

    /// Parses TOML text; `origin` names it in errors, `base_dir` resolves relative paths.
    ///
    /// # Errors
    /// As [`ControlConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let raw: RawControl =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        Self::from_raw(raw, origin, base_dir)
    }

    fn from_raw(raw: RawControl, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let invalid =
            |key: &str, reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        let resolve = |p: PathBuf| match base_dir {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p,
        };
        let ms = |key: &str, v: f64, lo: f64, hi: f64| {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(Duration::from_secs_f64(v / 1000.0))
            } else {
                Err(invalid(key, format!("{v}: expected {lo}..={hi} ms")))
            }
        };
        let positive = |key: &str, v: f64, hi: f64| {
            if v.is_finite() && v > 0.0 && v <= hi {
                Ok(v)
            } else {
                Err(invalid(key, format!("{v}: expected 0 < value <= {hi}")))
            }
        };
        let support = SupportConfig::load_or_default(raw.support.geometry.map(resolve).as_deref())?;
        let period = ms("cycle.period_ms", raw.cycle.period_ms, 1.0, 10_000.0)?;
        let deadline = ms("cycle.deadline_ms", raw.cycle.deadline_ms, 0.01, 10_000.0)?;
        let refresh = ms("cycle.refresh_ms", raw.cycle.refresh_ms, 1.0, 600_000.0)?;
        let v = &raw.valves;
        let deadband_mm = positive("valves.deadband_mm", v.deadband_mm, 100.0)?;
        let raise_rate_mm_s = positive("valves.raise_rate_mm_s", v.raise_rate_mm_s, 10_000.0)?;
        let lower_rate_mm_s = positive("valves.lower_rate_mm_s", v.lower_rate_mm_s, 10_000.0)?;
        let min_pulse = ms("valves.min_pulse_ms", v.min_pulse_ms, 0.0, 10_000.0)?;
        let reversal_gap = ms("valves.reversal_gap_ms", v.reversal_gap_ms, 0.0, 600_000.0)?;
        let max_command = Duration::from_secs_f64(positive("valves.max_command_s", v.max_command_s, 86_400.0)?);
        let feedback = match v.feedback.as_str() {
            "measured" => Feedback::Measured,
            "flow" => Feedback::Flow,
            other => return Err(invalid("valves.feedback", format!("`{other}`: expected \"measured\" or \"flow\""))),
        };
        let i = &raw.interlocks;
        let stroke_margin_mm = i.stroke_margin_mm;
        let columns = support.geometry.columns();
        let span = columns.max_length_mm - columns.min_length_mm;
        if !(stroke_margin_mm.is_finite() && stroke_margin_mm >= 0.0 && 2.0 * stroke_margin_mm < span) {
            return Err(invalid(
                "interlocks.stroke_margin_mm",
                format!("{stroke_margin_mm}: expected 0 <= margin < half the stroke ({:.1} mm)", span / 2.0),
            ));
        }
        if !(1..=1_000_000).contains(&i.daemon_gone_cycles) {
            return Err(invalid(
                "interlocks.daemon_gone_cycles",
                format!("{}: expected 1 or more", i.daemon_gone_cycles),
            ));
        }
        let inhibit_alarms = match &i.alarms {
            None => default_alarms(),
            Some(list) => {
                for name in list {
                    if !ALARM_RULE_NAMES.contains(&name.as_str()) {
                        return Err(invalid(
                            "interlocks.alarms",
                            format!("`{name}`: not an alarm rule (expected one of {})", ALARM_RULE_NAMES.join(", ")),
                        ));
                    }
                }
                list.clone()
            }
        };
        let c = &raw.compensation;
        if let Some(p) = c.expected_pressure_mpa
            && !(p.is_finite() && p > 0.0 && p <= 100.0)
        {
            return Err(invalid("compensation.expected_pressure_mpa", format!("{p}: expected 0 < MPa <= 100")));
        }
        let compensation = Compensation {
            enabled: c.enabled,
            flow_compression: c.flow_compression,
            expected_pressure_mpa: c.expected_pressure_mpa,
        };
        let sink = match raw.sink.kind.as_str() {
            "none" => SinkConfig::None,
            "socketcan" => {
                if raw.sink.interface.is_empty() || raw.sink.interface.len() > 15 {
                    return Err(invalid("sink.interface", "expected an interface name of 1..=15 bytes".into()));
                }
                SinkConfig::SocketCan { interface: raw.sink.interface.clone() }
            }
            "candump" => match raw.sink.path.clone() {
                Some(p) => SinkConfig::Candump { path: resolve(p), interface: raw.sink.interface.clone() },
                None => return Err(invalid("sink.path", "missing: the candump log to write".into())),
            },
            other => {
                return Err(invalid(
                    "sink.kind",
                    format!("`{other}`: expected \"none\", \"socketcan\" or \"candump\""),
                ));
            }
        };
        let mut targets = Vec::with_capacity(raw.target.len());
        for (k, t) in raw.target.iter().enumerate() {
            let key = |f: &str| format!("target[{k}].{f}");
            if !(1..=255).contains(&t.support) {
                return Err(invalid(&key("support"), format!("{}: expected 1..=255", t.support)));
            }
            if targets.iter().any(|o: &TargetConfig| i64::from(o.support) == t.support) {
                return Err(invalid(&key("support"), format!("{}: a second target for this support", t.support)));
            }
            if !(t.height_mm.is_finite() && t.height_mm > 0.0) {
                return Err(invalid(&key("height_mm"), format!("{}: expected a positive height", t.height_mm)));
            }
            if !(t.pitch_deg.is_finite() && t.pitch_deg.abs() < 45.0) {
                return Err(invalid(&key("pitch_deg"), format!("{}: expected |pitch| < 45 deg", t.pitch_deg)));
            }
            // 1..=255 checked above.
            targets.push(TargetConfig { support: t.support as u8, height_mm: t.height_mm, pitch_deg: t.pitch_deg });
        }
        Ok(ControlConfig {
            origin: origin.into(),
            support,
            iceoryx2_config: raw.ipc.iceoryx2_config.map(resolve),
            instance: Some(raw.ipc.instance).filter(|i| !i.is_empty()),
            period,
            deadline,
            deadband_mm,
            raise_rate_mm_s,
            lower_rate_mm_s,
            min_pulse,
            reversal_gap,
            max_command,
            stroke_margin_mm,
            daemon_gone_cycles: i.daemon_gone_cycles as u32,
            inhibit_alarms,
            refresh,
            feedback,
            compensation,
            sink,
            targets,
        })
    }
}

fn default_alarms() -> Vec<String> {
    ALARM_RULE_NAMES.iter().filter(|n| **n != "not_set").map(|n| (*n).to_string()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        let cfg = ControlConfig::from_toml_str("", "t", None).unwrap();
        let fb = ControlConfig::fallback();
        assert_eq!((cfg.period, cfg.deadline, cfg.refresh), (fb.period, fb.deadline, fb.refresh));
        assert_eq!((cfg.deadband_mm, cfg.stroke_margin_mm), (fb.deadband_mm, fb.stroke_margin_mm));
        assert_eq!((cfg.min_pulse, cfg.reversal_gap, cfg.max_command), (fb.min_pulse, fb.reversal_gap, fb.max_command));
        assert_eq!(cfg.inhibit_alarms, fb.inhibit_alarms);
        assert_eq!(cfg.compensation, fb.compensation);
        assert_eq!(cfg.feedback, Feedback::Measured);
        assert_eq!(cfg.sink, SinkConfig::None);
        assert!(!cfg.inhibit_alarms.iter().any(|a| a == "not_set"));
    }

    #[test]
    fn example_file_loads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/control.toml");
        let cfg = ControlConfig::load(&path).unwrap();
        assert_eq!(cfg.targets.len(), 2);
        assert_eq!(cfg.period, Duration::from_millis(100));
    }

    #[test]
    fn values_and_paths() {
        let text = "[ipc]\ninstance = \"a\"\n[valves]\nfeedback = \"flow\"\n[compensation]\nenabled = false\n\
                    expected_pressure_mpa = 20\n[sink]\nkind = \"candump\"\npath = \"v.log\"\n\
                    [[target]]\nsupport = 12\nheight_mm = 2300\n";
        let cfg = ControlConfig::from_toml_str(text, "t", Some(Path::new("/etc/x"))).unwrap();
        assert_eq!(cfg.instance.as_deref(), Some("a"));
        assert_eq!(cfg.feedback, Feedback::Flow);
        assert!(!cfg.compensation.enabled);
        assert_eq!(cfg.compensation.expected_pressure_mpa, Some(20.0));
        assert_eq!(cfg.sink, SinkConfig::Candump { path: PathBuf::from("/etc/x/v.log"), interface: "can0".into() });
        assert_eq!(cfg.targets, vec![TargetConfig { support: 12, height_mm: 2300.0, pitch_deg: 0.0 }]);
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("[cycle]\nperiod_ms = 0", "cycle.period_ms"),
            ("[valves]\ndeadband_mm = -1", "valves.deadband_mm"),
            ("[valves]\nfeedback = \"guess\"", "valves.feedback"),
            ("[interlocks]\nstroke_margin_mm = 600", "interlocks.stroke_margin_mm"),
            ("[interlocks]\nalarms = [\"nope\"]", "interlocks.alarms"),
            ("[interlocks]\ndaemon_gone_cycles = 0", "interlocks.daemon_gone_cycles"),
            ("[compensation]\nexpected_pressure_mpa = -3", "compensation.expected_pressure_mpa"),
            ("[sink]\nkind = \"candump\"", "sink.path"),
            ("[sink]\nkind = \"serial\"", "sink.kind"),
            ("[[target]]\nsupport = 0\nheight_mm = 2300", "target[0].support"),
            ("[[target]]\nsupport = 3\nheight_mm = 2300\npitch_deg = 50", "target[0].pitch_deg"),
            (
                "[[target]]\nsupport = 3\nheight_mm = 2300\n[[target]]\nsupport = 3\nheight_mm = 2200",
                "target[1].support",
            ),
        ] {
            match ControlConfig::from_toml_str(text, "t", None) {
                Err(ConfigError::Invalid { key: k, .. }) => assert_eq!(k, key, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        assert!(matches!(
            ControlConfig::from_toml_str("[valves]\ncolour = 1", "t", None),
            Err(ConfigError::Parse { .. })
        ));
    }
}
