//! The alarm tool's configuration file (`alarm.toml`, for `shieldpose alarm`): the rules, their
//! raise and clear thresholds (hysteresis) and their debounce times.
//!
//! Every rule has its own section `[rules.<name>]` with `enabled`, a raise and a clear threshold
//! (the key names carry the unit, e.g. `raise_below_mm` / `clear_above_mm`) and optional
//! `raise_after_ms` / `clear_after_ms` overriding `[debounce]`. An alarm is raised once its
//! raise condition held for `raise_after_ms` and cleared once its clear condition held for
//! `clear_after_ms`; between the two thresholds nothing changes, so a value hovering at a limit
//! does not chatter. Defaults are the values documented in `config/examples/alarm.toml`.

use crate::{ConfigError, SupportConfig};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// How long a condition must hold before the state changes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Debounce {
    /// The raise condition must hold this long before the alarm is raised.
    pub raise_after: Duration,
    /// The clear condition must hold this long before the alarm is cleared.
    pub clear_after: Duration,
}

/// Which way a threshold rule's value is bad.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// Raise when the value is at or below `raise`, clear when it is at or above `clear`
    /// (`clear` >= `raise`).
    Below,
    /// Raise when the value is at or above `raise`, clear when it is at or below `clear`
    /// (`clear` <= `raise`).
    Above,
}

/// A rule that compares one value with a raise and a separate clear threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThresholdRule {
    /// Whether the rule is evaluated at all.
    pub enabled: bool,
    /// Which side of the thresholds is bad.
    pub direction: Direction,
    /// Raise threshold (the rule's unit).
    pub raise: f64,
    /// Clear threshold (the rule's unit); on the good side of `raise` (hysteresis).
    pub clear: f64,
    /// Debounce times.
    pub debounce: Debounce,
}

/// A rule on status flags: raised while any of its flags is set, cleared while none is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlagRule {
    /// Whether the rule is evaluated at all.
    pub enabled: bool,
    /// Debounce times.
    pub debounce: Debounce,
}

/// The "daemon gone" rule.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonGoneRule {
    /// Whether the rule is evaluated at all.
    pub enabled: bool,
    /// No attitude sample for this long raises at once (no further debounce): `timeout_cycles`
    /// times `period_ms` of the file. iceoryx2's dead-notifier event raises immediately too.
    pub timeout: Duration,
    /// Samples must flow again this long before the alarm clears.
    pub clear_after: Duration,
}

/// The alarm tool's whole configuration, loaded and validated.
#[derive(Debug, Clone, PartialEq)]
pub struct AlarmConfig {
    /// The file it came from (or `default`).
    pub origin: String,
    /// An iceoryx2 config file to load explicitly (under systemd: always).
    pub iceoryx2_config: Option<PathBuf>,
    /// Daemon instance (`--instance` of `shieldposed`); `None`: the default services.
    pub instance: Option<String>,
    /// Alarm records a late subscriber (e.g. `shieldpose status`) receives on connect.
    pub history: usize,
    /// Support height below a limit (mm).
    pub height_low: ThresholdRule,
    /// Support height above a limit (mm).
    pub height_high: ThresholdRule,
    /// Canopy pitch above the head-up limit (deg, positive head-up).
    pub pitch_head_up: ThresholdRule,
    /// Canopy pitch below the low-head limit (deg, negative).
    pub pitch_low_head: ThresholdRule,
    /// Largest left-right column length difference, front or rear, absolute (mm).
    pub twist: ThresholdRule,
    /// Lower of the two column group pressures below the setting pressure (MPa).
    pub not_set: ThresholdRule,
    /// Higher of the two column group pressures at or above the rated pressure (MPa).
    pub yielding: ThresholdRule,
    /// Roof-load resultant closer to the canopy tip than a distance (mm from the tip).
    pub tip_loading: ThresholdRule,
    /// Roof-load resultant behind the rear column (mm from the tip; default from the geometry:
    /// `tip_along_mm + fg_mm`, 3287 mm for the paper's support).
    pub heel_loading: ThresholdRule,
    /// A length or pressure sensor stale or missing.
    pub stale_sensor: FlagRule,
    /// The solver failed: cannot close, not converged, beyond the pitch limit.
    pub solver_failure: FlagRule,
    /// Deadline misses per daemon statistics interval (count).
    pub deadline_miss: ThresholdRule,
    /// No samples, or the daemon's notifier died.
    pub daemon_gone: DaemonGoneRule,
}

impl Default for AlarmConfig {
    fn default() -> Self {
        // The built-in defaults are tested to load (`defaults_load`); an error here would be a
        // build defect, and the fallback keeps `Default` panic-free anyway.
        Self::from_toml_str("", "default", None).unwrap_or_else(|_| Self::fallback())
    }
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawAlarm {
    #[serde(default)]
    ipc: RawIpc,
    #[serde(default)]
    support: RawSupport,
    #[serde(default)]
    debounce: RawDebounce,
    #[serde(default)]
    rules: BTreeMap<String, BTreeMap<String, toml::Value>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawIpc {
    iceoryx2_config: Option<PathBuf>,
    instance: String,
    history: i64,
}

impl Default for RawIpc {
    fn default() -> Self {
        RawIpc { iceoryx2_config: None, instance: String::new(), history: 64 }
    }
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSupport {
    geometry: Option<PathBuf>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawDebounce {
    raise_after_ms: f64,
    clear_after_ms: f64,
}

impl Default for RawDebounce {
    fn default() -> Self {
        RawDebounce { raise_after_ms: 500.0, clear_after_ms: 2000.0 }
    }
}

/// Static description of one threshold rule's keys and defaults.
struct ThresholdSpec {
    name: &'static str,
    direction: Direction,
    raise_key: &'static str,
    clear_key: &'static str,
    raise: f64,
    clear: f64,
}

const fn spec(
    name: &'static str,
    direction: Direction,
    keys: (&'static str, &'static str),
    raise: f64,
    clear: f64,
) -> ThresholdSpec {
    ThresholdSpec { name, direction, raise_key: keys.0, clear_key: keys.1, raise, clear }
}

const BELOW_MM: (&str, &str) = ("raise_below_mm", "clear_above_mm");
const ABOVE_MM: (&str, &str) = ("raise_above_mm", "clear_below_mm");

/// Rules every section name may be; anything else under `[rules]` is an error.
const RULE_NAMES: [&str; 13] = [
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

struct Parser<'a> {
    origin: &'a str,
    rules: BTreeMap<String, BTreeMap<String, toml::Value>>,
    debounce: Debounce,
}

impl Parser<'_> {
    fn invalid(&self, key: String, reason: String) -> ConfigError {
        ConfigError::Invalid { origin: self.origin.into(), key, reason }
    }

    /// Takes a number (integer or float) from a rule section, `default` when absent.
    fn number(&mut self, rule: &str, key: &str, default: f64) -> Result<f64, ConfigError> {
        let value = self.rules.get_mut(rule).and_then(|section| section.remove(key));
        match value {
            None => Ok(default),
            Some(toml::Value::Float(v)) if v.is_finite() => Ok(v),
            Some(toml::Value::Integer(v)) => Ok(v as f64),
            Some(other) => Err(self.invalid(format!("rules.{rule}.{key}"), format!("{other}: expected a number"))),
        }
    }

    fn boolean(&mut self, rule: &str, key: &str, default: bool) -> Result<bool, ConfigError> {
        match self.rules.get_mut(rule).and_then(|section| section.remove(key)) {
            None => Ok(default),
            Some(toml::Value::Boolean(v)) => Ok(v),
            Some(other) => Err(self.invalid(format!("rules.{rule}.{key}"), format!("{other}: expected true or false"))),
        }
    }

    fn millis(&mut self, rule: &str, key: &str, default: Duration) -> Result<Duration, ConfigError> {
        let ms = self.number(rule, key, default.as_secs_f64() * 1000.0)?;
        if !(0.0..=3_600_000.0).contains(&ms) {
            return Err(self.invalid(format!("rules.{rule}.{key}"), format!("{ms}: expected 0..=3600000 ms")));
        }
        Ok(Duration::from_secs_f64(ms / 1000.0))
    }

    fn debounce(&mut self, rule: &str, default: Debounce) -> Result<Debounce, ConfigError> {
        Ok(Debounce {
            raise_after: self.millis(rule, "raise_after_ms", default.raise_after)?,
            clear_after: self.millis(rule, "clear_after_ms", default.clear_after)?,
        })
    }

    fn threshold(&mut self, s: &ThresholdSpec) -> Result<ThresholdRule, ConfigError> {
        let enabled = self.boolean(s.name, "enabled", true)?;
        let raise = self.number(s.name, s.raise_key, s.raise)?;
        let clear = self.number(s.name, s.clear_key, s.clear)?;
        let ok = match s.direction {
            Direction::Below => clear >= raise,
            Direction::Above => clear <= raise,
        };
        if !ok {
            return Err(self.invalid(
                format!("rules.{}.{}", s.name, s.clear_key),
                format!("{clear} lies on the alarm side of {} = {raise}: hysteresis needs it beyond", s.raise_key),
            ));
        }
        let debounce = self.debounce(s.name, self.debounce)?;
        Ok(ThresholdRule { enabled, direction: s.direction, raise, clear, debounce })
    }

    fn flags(&mut self, name: &str, default: Debounce) -> Result<FlagRule, ConfigError> {
        Ok(FlagRule { enabled: self.boolean(name, "enabled", true)?, debounce: self.debounce(name, default)? })
    }

    /// Fails on any key no rule took.
    fn leftovers(&self) -> Result<(), ConfigError> {
        for (rule, section) in &self.rules {
            if let Some(key) = section.keys().next() {
                return Err(self.invalid(format!("rules.{rule}.{key}"), "unknown key".into()));
            }
        }
        Ok(())
    }
}

impl AlarmConfig {
    /// Loads and validates an alarm config file.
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
    /// As [`AlarmConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let raw: RawAlarm =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        let invalid =
            |key: &str, reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        let resolve = |p: PathBuf| match base_dir {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p,
        };
        if let Some(name) = raw.rules.keys().find(|k| !RULE_NAMES.contains(&k.as_str())) {
            return Err(invalid(&format!("rules.{name}"), format!("unknown rule; known: {}", RULE_NAMES.join(", "))));
        }
        if !(0..=1024).contains(&raw.ipc.history) {
            return Err(invalid("ipc.history", format!("{}: expected 0..=1024 records", raw.ipc.history)));
        }
        let ms = |key: &str, v: f64| {
            if (0.0..=3_600_000.0).contains(&v) {
                Ok(Duration::from_secs_f64(v / 1000.0))
            } else {
                Err(invalid(key, format!("{v}: expected 0..=3600000 ms")))
            }
        };
        let debounce = Debounce {
            raise_after: ms("debounce.raise_after_ms", raw.debounce.raise_after_ms)?,
            clear_after: ms("debounce.clear_after_ms", raw.debounce.clear_after_ms)?,
        };
        let support = match raw.support.geometry {
            Some(p) => SupportConfig::load(&resolve(p))?,
            None => SupportConfig::paper(),
        };
        let params = support.geometry.params();
        let rear_column_from_tip_mm = params.tip_along_mm + params.canopy_fg_mm;
        let mut p = Parser { origin, rules: raw.rules, debounce };
        use Direction::{Above, Below};
        let height_low = p.threshold(&spec("height_low", Below, BELOW_MM, 1600.0, 1650.0))?;
        let height_high = p.threshold(&spec("height_high", Above, ABOVE_MM, 3400.0, 3350.0))?;
        let pitch_head_up =
            p.threshold(&spec("pitch_head_up", Above, ("raise_above_deg", "clear_below_deg"), 5.0, 4.0))?;
        let pitch_low_head =
            p.threshold(&spec("pitch_low_head", Below, ("raise_below_deg", "clear_above_deg"), -5.0, -4.0))?;
        let twist = p.threshold(&spec("twist", Above, ABOVE_MM, 30.0, 20.0))?;
        let not_set = p.threshold(&spec("not_set", Below, ("raise_below_mpa", "clear_above_mpa"), 20.0, 22.0))?;
        let yielding = p.threshold(&spec("yield", Above, ("raise_above_mpa", "clear_below_mpa"), 31.29, 30.0))?;
        let tip_loading = p.threshold(&spec("tip_loading", Below, BELOW_MM, 300.0, 400.0))?;
        let heel_loading = p.threshold(&spec(
            "heel_loading",
            Above,
            ABOVE_MM,
            rear_column_from_tip_mm,
            rear_column_from_tip_mm - 100.0,
        ))?;
        let flag_default = Debounce { raise_after: Duration::from_millis(1000), clear_after: debounce.clear_after };
        let stale_sensor = p.flags("stale_sensor", flag_default)?;
        let solver_failure =
            p.flags("solver_failure", Debounce { raise_after: Duration::from_millis(200), ..flag_default })?;
        // Deadline misses come once a second with the statistics: raise on the first bad interval,
        // clear after 10 s of clean ones, unless the file says otherwise.
        let given = |key: &str| p.rules.get("deadline_miss").is_some_and(|s| s.contains_key(key));
        let (raise_given, clear_given) = (given("raise_after_ms"), given("clear_after_ms"));
        let mut deadline_miss = p.threshold(&spec(
            "deadline_miss",
            Above,
            ("raise_at_misses_per_interval", "clear_at_misses_per_interval"),
            1.0,
            0.0,
        ))?;
        if !raise_given {
            deadline_miss.debounce.raise_after = Duration::ZERO;
        }
        if !clear_given {
            deadline_miss.debounce.clear_after = Duration::from_secs(10);
        }
        let enabled = p.boolean("daemon_gone", "enabled", true)?;
        let cycles = p.number("daemon_gone", "timeout_cycles", 50.0)?;
        let period_ms = p.number("daemon_gone", "period_ms", 10.0)?;
        if !(cycles >= 1.0 && period_ms > 0.0 && cycles * period_ms <= 3_600_000.0) {
            return Err(invalid(
                "rules.daemon_gone.timeout_cycles",
                "timeout_cycles >= 1 and period_ms > 0, at most an hour in all".into(),
            ));
        }
        let clear_after = p.millis("daemon_gone", "clear_after_ms", Duration::from_millis(1000))?;
        let daemon_gone =
            DaemonGoneRule { enabled, timeout: Duration::from_secs_f64(cycles * period_ms / 1000.0), clear_after };
        p.leftovers()?;
        Ok(AlarmConfig {
            origin: origin.into(),
            iceoryx2_config: raw.ipc.iceoryx2_config.map(resolve),
            instance: Some(raw.ipc.instance).filter(|i| !i.is_empty()),
            history: raw.ipc.history as usize,
            height_low,
            height_high,
            pitch_head_up,
            pitch_low_head,
            twist,
            not_set,
            yielding,
            tip_loading,
            heel_loading,
            stale_sensor,
            solver_failure,
            deadline_miss,
            daemon_gone,
        })
    }

    /// Every rule disabled (used only if the built-in defaults failed to load).
    fn fallback() -> Self {
        let off = ThresholdRule {
            enabled: false,
            direction: Direction::Above,
            raise: f64::INFINITY,
            clear: f64::INFINITY,
            debounce: Debounce { raise_after: Duration::ZERO, clear_after: Duration::ZERO },
        };
        let flags = FlagRule { enabled: false, debounce: off.debounce };
        AlarmConfig {
            origin: "fallback".into(),
            iceoryx2_config: None,
            instance: None,
            history: 0,
            height_low: off,
            height_high: off,
            pitch_head_up: off,
            pitch_low_head: off,
            twist: off,
            not_set: off,
            yielding: off,
            tip_loading: off,
            heel_loading: off,
            stale_sensor: flags,
            solver_failure: flags,
            deadline_miss: off,
            daemon_gone: DaemonGoneRule { enabled: false, timeout: Duration::MAX, clear_after: Duration::ZERO },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_load() {
        let cfg = AlarmConfig::default();
        assert_eq!(cfg.origin, "default");
        assert_eq!(cfg.height_low.raise, 1600.0);
        assert_eq!(cfg.height_low.direction, Direction::Below);
        assert_eq!(cfg.heel_loading.raise, 2207.0 + 1080.0);
        assert_eq!(cfg.yielding.raise, 31.29);
        assert_eq!(cfg.not_set.debounce.raise_after, Duration::from_millis(500));
        assert_eq!(cfg.deadline_miss.debounce.clear_after, Duration::from_secs(10));
        assert_eq!(cfg.daemon_gone.timeout, Duration::from_millis(500));
        assert_eq!(cfg.history, 64);
    }

    #[test]
    fn example_file_loads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/alarm.toml");
        let cfg = AlarmConfig::load(&path).unwrap();
        assert!(cfg.twist.enabled);
    }

    #[test]
    fn overrides_and_debounce() {
        let text = "[debounce]\nraise_after_ms = 100\n[rules.twist]\nraise_above_mm = 40\nclear_below_mm = 35\n\
                    clear_after_ms = 50\n[rules.stale_sensor]\nenabled = false\n[rules.daemon_gone]\ntimeout_cycles = 20\n";
        let cfg = AlarmConfig::from_toml_str(text, "t", None).unwrap();
        assert_eq!((cfg.twist.raise, cfg.twist.clear), (40.0, 35.0));
        assert_eq!(cfg.twist.debounce.raise_after, Duration::from_millis(100));
        assert_eq!(cfg.twist.debounce.clear_after, Duration::from_millis(50));
        assert_eq!(cfg.height_low.debounce.raise_after, Duration::from_millis(100));
        assert!(!cfg.stale_sensor.enabled);
        assert_eq!(cfg.daemon_gone.timeout, Duration::from_millis(200));
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("[rules.twist]\nraise_above_mm = 20\nclear_below_mm = 30", "rules.twist.clear_below_mm"),
            ("[rules.height_low]\nraise_below_mm = 2000\nclear_above_mm = 1900", "rules.height_low.clear_above_mm"),
            ("[rules.twist]\nraise_above = 20", "rules.twist.raise_above"),
            ("[rules.twistt]\nenabled = true", "rules.twistt"),
            ("[rules.yield]\nenabled = 1", "rules.yield.enabled"),
            ("[rules.yield]\nraise_after_ms = -1", "rules.yield.raise_after_ms"),
            ("[debounce]\nclear_after_ms = -5", "debounce.clear_after_ms"),
            ("[rules.daemon_gone]\ntimeout_cycles = 0", "rules.daemon_gone.timeout_cycles"),
        ] {
            match AlarmConfig::from_toml_str(text, "t", None) {
                Err(ConfigError::Invalid { key: k, .. }) => assert_eq!(k, key, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
    }
}
