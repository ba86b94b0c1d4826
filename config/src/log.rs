//! The logger's configuration file (`log.toml`, for `shieldpose log`): which daemon instance to
//! follow, where and in which format to write, decimation, rotation and the subscriber buffer.
//!
//! Every section and key is optional; the defaults are the values documented in
//! `config/examples/log.toml`. Relative paths are relative to the file's own directory.

use crate::ConfigError;
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// File format of the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// Comma-separated values with a header line; one row per support per logged cycle.
    Csv,
    /// JSON Lines: one object per support per logged cycle.
    Jsonl,
}

impl LogFormat {
    /// Parses `csv` or `jsonl`.
    ///
    /// # Errors
    /// A message naming the accepted values.
    pub fn parse(text: &str) -> Result<Self, String> {
        match text {
            "csv" => Ok(Self::Csv),
            "jsonl" | "json" => Ok(Self::Jsonl),
            other => Err(format!("`{other}`: expected \"csv\" or \"jsonl\"")),
        }
    }

    /// The file name extension (without the dot).
    pub const fn extension(self) -> &'static str {
        match self {
            Self::Csv => "csv",
            Self::Jsonl => "jsonl",
        }
    }
}

/// The logger's whole configuration, loaded and validated.
#[derive(Debug, Clone, PartialEq)]
pub struct LogConfig {
    /// The file it came from (or `default`).
    pub origin: String,
    /// An iceoryx2 config file to load explicitly (under systemd: always).
    pub iceoryx2_config: Option<PathBuf>,
    /// Daemon instance (`--instance` of `shieldposed`); `None`: the default services.
    pub instance: Option<String>,
    /// Subscriber buffer in samples; clamped at run time to the service's
    /// `subscriber_max_buffer`. At 100 Hz, 256 samples ride out a 2.5 s disk stall.
    pub buffer: usize,
    /// Directory the files are written into (created if missing).
    pub dir: PathBuf,
    /// File name prefix: files are `<prefix>-<UTC start>.<ext>` (and `<prefix>-alarms-...`).
    pub prefix: String,
    /// File format.
    pub format: LogFormat,
    /// Log every N-th cycle (1 = every cycle); lost-sample detection still sees every cycle.
    pub every: u64,
    /// Also subscribe to the alarm service and log its records into a second file.
    pub alarms: bool,
    /// Start a new file when the current one exceeds this many bytes (0: never).
    pub rotate_bytes: u64,
    /// Start a new file when the current one is older than this (`None`: never).
    pub rotate_age: Option<Duration>,
    /// Flush the buffered writer at least this often (data a crash can lose at most).
    pub flush_interval: Duration,
}

impl Default for LogConfig {
    fn default() -> Self {
        Self::from_raw(RawLog::default(), "default", None).unwrap_or_else(|_| unreachable_default())
    }
}

/// The defaults are valid by construction (tested by `defaults_are_valid`).
fn unreachable_default() -> LogConfig {
    LogConfig {
        origin: "default".into(),
        iceoryx2_config: None,
        instance: None,
        buffer: 256,
        dir: PathBuf::from("/var/log/shieldpose"),
        prefix: "attitude".into(),
        format: LogFormat::Csv,
        every: 1,
        alarms: true,
        rotate_bytes: 256 * 1024 * 1024,
        rotate_age: Some(Duration::from_secs(3600)),
        flush_interval: Duration::from_secs(1),
    }
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawLog {
    #[serde(default)]
    ipc: RawIpc,
    #[serde(default)]
    output: RawOutput,
    #[serde(default)]
    rotate: RawRotate,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawIpc {
    iceoryx2_config: Option<PathBuf>,
    instance: String,
    buffer: i64,
}

impl Default for RawIpc {
    fn default() -> Self {
        RawIpc { iceoryx2_config: None, instance: String::new(), buffer: 256 }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawOutput {
    dir: PathBuf,
    prefix: String,
    format: String,
    every: i64,
    alarms: bool,
    flush_interval_ms: f64,
}

impl Default for RawOutput {
    fn default() -> Self {
        RawOutput {
            dir: PathBuf::from("/var/log/shieldpose"),
            prefix: "attitude".into(),
            format: "csv".into(),
            every: 1,
            alarms: true,
            flush_interval_ms: 1000.0,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawRotate {
    max_mb: f64,
    max_age_s: f64,
}

impl Default for RawRotate {
    fn default() -> Self {
        RawRotate { max_mb: 256.0, max_age_s: 3600.0 }
    }
}

impl LogConfig {
    /// Loads and validates a logger config file.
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
    /// As [`LogConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let raw: RawLog =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        Self::from_raw(raw, origin, base_dir)
    }

    fn from_raw(raw: RawLog, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let invalid =
            |key: &str, reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        let resolve = |p: PathBuf| match base_dir {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p,
        };
        if !(1..=65_536).contains(&raw.ipc.buffer) {
            return Err(invalid("ipc.buffer", format!("{}: expected 1..=65536 samples", raw.ipc.buffer)));
        }
        if raw.output.every < 1 {
            return Err(invalid("output.every", format!("{}: expected 1 or more", raw.output.every)));
        }
        let format = LogFormat::parse(&raw.output.format).map_err(|r| invalid("output.format", r))?;
        if raw.output.prefix.is_empty() || raw.output.prefix.contains(['/', '\0']) {
            return Err(invalid("output.prefix", "must be a non-empty file name part without '/'".into()));
        }
        if !(raw.rotate.max_mb.is_finite() && raw.rotate.max_mb >= 0.0) {
            return Err(invalid("rotate.max_mb", "expected 0 (never) or a positive size".into()));
        }
        if !(raw.rotate.max_age_s.is_finite() && raw.rotate.max_age_s >= 0.0) {
            return Err(invalid("rotate.max_age_s", "expected 0 (never) or a positive age".into()));
        }
        let flush = raw.output.flush_interval_ms;
        if !(flush.is_finite() && flush > 0.0 && flush <= 60_000.0) {
            return Err(invalid("output.flush_interval_ms", "expected 0 < ms <= 60000".into()));
        }
        Ok(LogConfig {
            origin: origin.into(),
            iceoryx2_config: raw.ipc.iceoryx2_config.map(resolve),
            instance: Some(raw.ipc.instance).filter(|i| !i.is_empty()),
            buffer: raw.ipc.buffer as usize,
            dir: resolve(raw.output.dir),
            prefix: raw.output.prefix,
            format,
            every: raw.output.every as u64,
            alarms: raw.output.alarms,
            rotate_bytes: (raw.rotate.max_mb * 1024.0 * 1024.0) as u64,
            rotate_age: (raw.rotate.max_age_s > 0.0).then(|| Duration::from_secs_f64(raw.rotate.max_age_s)),
            flush_interval: Duration::from_secs_f64(flush / 1000.0),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid() {
        let cfg = LogConfig::from_toml_str("", "t", None).unwrap();
        assert_eq!(cfg, LogConfig { origin: "t".into(), ..LogConfig::default() });
        assert_eq!(LogConfig::default(), unreachable_default());
        assert_eq!(cfg.format, LogFormat::Csv);
        assert_eq!(cfg.buffer, 256);
        assert_eq!(cfg.rotate_bytes, 256 * 1024 * 1024);
        assert_eq!(cfg.rotate_age, Some(Duration::from_secs(3600)));
        assert_eq!(cfg.dir, PathBuf::from("/var/log/shieldpose"));
    }

    #[test]
    fn example_file_loads() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/log.toml");
        let cfg = LogConfig::load(&path).unwrap();
        assert_eq!(cfg.iceoryx2_config, None);
        assert_eq!(cfg.every, 1);
    }

    #[test]
    fn relative_paths_and_values() {
        let text = "[ipc]\ninstance = \"a\"\nbuffer = 64\niceoryx2_config = \"ix.toml\"\n\
                    [output]\ndir = \"logs\"\nformat = \"jsonl\"\nevery = 10\n[rotate]\nmax_mb = 0\nmax_age_s = 0\n";
        let cfg = LogConfig::from_toml_str(text, "t", Some(Path::new("/etc/x"))).unwrap();
        assert_eq!(cfg.instance.as_deref(), Some("a"));
        assert_eq!(cfg.dir, PathBuf::from("/etc/x/logs"));
        assert_eq!(cfg.iceoryx2_config, Some(PathBuf::from("/etc/x/ix.toml")));
        assert_eq!((cfg.format, cfg.every, cfg.buffer), (LogFormat::Jsonl, 10, 64));
        assert_eq!((cfg.rotate_bytes, cfg.rotate_age), (0, None));
    }

    #[test]
    fn bad_values_name_their_key() {
        for (text, key) in [
            ("[output]\nformat = \"xml\"", "output.format"),
            ("[output]\nevery = 0", "output.every"),
            ("[ipc]\nbuffer = 0", "ipc.buffer"),
            ("[rotate]\nmax_mb = -1", "rotate.max_mb"),
            ("[output]\nprefix = \"a/b\"", "output.prefix"),
        ] {
            match LogConfig::from_toml_str(text, "t", None) {
                Err(ConfigError::Invalid { key: k, .. }) => assert_eq!(k, key, "{text}"),
                other => panic!("{text}: {other:?}"),
            }
        }
        assert!(matches!(LogConfig::from_toml_str("[output]\ncolour = 1", "t", None), Err(ConfigError::Parse { .. })));
    }
}
