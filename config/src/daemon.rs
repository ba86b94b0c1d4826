//! The daemon's configuration file (`shieldposed.toml`): where frames come from, which supports
//! to solve, the cycle's period and deadline, plausibility checks, real-time set-up and IPC.
//!
//! Paths in the file are relative to the file's own directory. Every section is optional; the
//! defaults are the documented values in `config/examples/shieldposed.toml`.

use crate::face::FaceLayout;
use crate::{ConfigError, SupportConfig};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Where the daemon reads frames from.
#[derive(Debug, Clone, PartialEq)]
pub enum SourceConfig {
    /// A SocketCAN interface.
    SocketCan {
        /// Interface name (`can0`, `vcan0`).
        interface: String,
        /// Open a CAN FD socket (the interface needs MTU 72).
        fd: bool,
    },
    /// Replay of a `candump -l` log.
    Candump {
        /// The log file.
        path: PathBuf,
        /// Replay at the recorded pace (`true`) or as fast as possible.
        recorded_pace: bool,
        /// Start again at the end.
        looping: bool,
    },
}

/// Cycle timing.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleConfig {
    /// Cycle period (default 10 ms).
    pub period: Duration,
    /// Work budget per cycle (default 2 ms): a cycle whose work takes longer is a deadline miss.
    pub deadline: Duration,
    /// An input older than this is stale (default 500 ms).
    pub stale: Duration,
    /// Frames drained per cycle at most (bounds the work; the rest waits for the next cycle).
    pub max_frames_per_cycle: usize,
    /// Interval of the statistics samples (default 1 s).
    pub stats_interval: Duration,
}

/// Plausibility checks that set status flags.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckConfig {
    /// Left-right column length difference (front or rear) above which LR_MISMATCH is set (mm).
    pub lr_mismatch_mm: f64,
    /// Plausible column pressure range (MPa); outside it PRESSURE_RANGE is set.
    pub pressure_min_mpa: f64,
    /// Upper end of the plausible pressure range (MPa).
    pub pressure_max_mpa: f64,
    /// Lateral distance between the left and right columns (mm), for the canopy roll.
    pub column_spacing_mm: f64,
    /// Least roof load (kN) whose position along the canopy is published (default 100); below
    /// it NO_ROOF_LOAD is set and the position is NaN. Why: a support lowered from the roof
    /// carries its canopy's weight on its columns (about 0.45 MPa on the paper's support), and the
    /// roof load the statics solve for is then the pressure readings' error less the weights'
    /// (17 kN per 0.1 MPa on both groups); its position, a moment over that load, lands metres
    /// beyond the tip or the heel and would trip the tip- and heel-loading alarms. At 100 kN a
    /// 0.1 MPa error moves the position by about 35 mm.
    pub roof_contact_min_kn: f64,
}

/// Optional real-time set-up.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct RealtimeConfig {
    /// Lock all memory (`mlockall(MCL_CURRENT | MCL_FUTURE)`).
    pub mlockall: bool,
    /// SCHED_FIFO priority (1..=99) for the cycle thread; `None` keeps the default scheduler.
    pub fifo_priority: Option<u8>,
    /// CPUs the daemon is pinned to; empty = no pinning.
    pub cpu_affinity: Vec<usize>,
    /// Wake-up period of the stall witness (a thread one priority above the cycle on its CPU
    /// that tells deadline misses the platform caused from those the work caused); `None` = off.
    pub stall_witness: Option<Duration>,
}

/// iceoryx2 settings.
#[derive(Debug, Clone, PartialEq)]
pub struct IpcConfig {
    /// An iceoryx2 config file to load explicitly (under systemd: always).
    pub iceoryx2_config: Option<PathBuf>,
    /// Subscribers the attitude service admits.
    pub max_subscribers: usize,
    /// Largest subscriber buffer (samples) a subscriber may ask for: a logger that must not lose
    /// samples at 100 Hz sizes its buffer from this.
    pub subscriber_max_buffer: usize,
    /// Samples a late subscriber receives on connect.
    pub history: usize,
}

/// The daemon's whole configuration, loaded and validated.
#[derive(Debug, Clone)]
pub struct DaemonConfig {
    /// The file it came from (or `built-in ...`).
    pub origin: String,
    /// Support geometry and sensors.
    pub support: SupportConfig,
    /// The CAN layout.
    pub layout: FaceLayout,
    /// Support ids to solve, ascending (at most 256).
    pub supports: Vec<u8>,
    /// Frame source.
    pub source: SourceConfig,
    /// Cycle timing.
    pub cycle: CycleConfig,
    /// Plausibility checks.
    pub checks: CheckConfig,
    /// Real-time set-up.
    pub realtime: RealtimeConfig,
    /// iceoryx2.
    pub ipc: IpcConfig,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawDaemon {
    #[serde(default)]
    support: RawSupportSection,
    #[serde(default)]
    face: RawFace,
    source: Option<RawSource>,
    #[serde(default)]
    cycle: RawCycle,
    #[serde(default)]
    checks: RawChecks,
    #[serde(default)]
    realtime: RawRealtime,
    #[serde(default)]
    ipc: RawIpc,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSupportSection {
    geometry: Option<PathBuf>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawFace {
    layout: Option<PathBuf>,
    supports: Option<RawSupports>,
}

#[derive(Debug, Deserialize)]
#[serde(untagged)]
enum RawSupports {
    List(Vec<i64>),
    Range(String),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSource {
    kind: String,
    interface: Option<String>,
    fd: Option<bool>,
    path: Option<PathBuf>,
    pace: Option<String>,
    #[serde(rename = "loop")]
    looping: Option<bool>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawCycle {
    period_ms: f64,
    deadline_us: f64,
    stale_ms: f64,
    max_frames_per_cycle: usize,
    stats_interval_ms: f64,
}

impl Default for RawCycle {
    fn default() -> Self {
        RawCycle {
            period_ms: 10.0,
            deadline_us: 2000.0,
            stale_ms: 500.0,
            max_frames_per_cycle: 16384,
            stats_interval_ms: 1000.0,
        }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawChecks {
    lr_mismatch_mm: f64,
    pressure_min_mpa: f64,
    pressure_max_mpa: f64,
    column_spacing_mm: f64,
    roof_contact_min_kn: f64,
}

impl Default for RawChecks {
    fn default() -> Self {
        RawChecks {
            lr_mismatch_mm: 25.0,
            pressure_min_mpa: 0.0,
            pressure_max_mpa: 60.0,
            column_spacing_mm: 1300.0,
            roof_contact_min_kn: 100.0,
        }
    }
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct RawRealtime {
    mlockall: bool,
    fifo_priority: u8,
    cpu_affinity: Vec<usize>,
    stall_witness_us: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawIpc {
    iceoryx2_config: Option<PathBuf>,
    max_subscribers: usize,
    subscriber_max_buffer: usize,
    history: usize,
}

impl Default for RawIpc {
    fn default() -> Self {
        RawIpc { iceoryx2_config: None, max_subscribers: 8, subscriber_max_buffer: 128, history: 1 }
    }
}

/// The documented example configuration, also what `shieldposed` runs without `--config`
/// (its candump path is replaced by the built-in demo log by the daemon).
pub const EXAMPLE_DAEMON_TOML: &str = include_str!("../examples/shieldposed.toml");

/// Parses a support-id list: `"1-8"`, `"1-4,7,9-10"`.
fn parse_supports(raw: &RawSupports) -> Result<Vec<u8>, String> {
    let mut ids: Vec<i64> = Vec::new();
    match raw {
        RawSupports::List(list) => ids.extend(list),
        RawSupports::Range(text) => {
            for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
                let (a, b) = match part.split_once('-') {
                    Some((a, b)) => (a.trim(), b.trim()),
                    None => (part, part),
                };
                let a: i64 = a.parse().map_err(|_| format!("`{part}` is not a number or a range like 1-8"))?;
                let b: i64 = b.parse().map_err(|_| format!("`{part}` is not a number or a range like 1-8"))?;
                if a > b {
                    return Err(format!("range `{part}` runs backwards"));
                }
                ids.extend(a..=b);
            }
        }
    }
    let mut out = Vec::with_capacity(ids.len());
    for id in ids {
        let id =
            u8::try_from(id).ok().filter(|v| *v >= 1).ok_or_else(|| format!("support id {id} is not in 1..=255"))?;
        out.push(id);
    }
    out.sort_unstable();
    let n = out.len();
    out.dedup();
    if out.len() != n {
        return Err("a support id is listed twice".into());
    }
    if out.is_empty() {
        return Err("no support listed".into());
    }
    Ok(out)
}

impl DaemonConfig {
    /// Loads and validates a daemon configuration file.
    ///
    /// # Errors
    /// [`ConfigError`] with the file, the key and the reason (also for the geometry and layout
    /// files it names).
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: path.into(), source })?;
        Self::from_toml_str(&text, &path.display().to_string(), path.parent())
    }

    /// Parses TOML text; `origin` names it in errors, `base_dir` resolves relative paths.
    ///
    /// # Errors
    /// As [`DaemonConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let raw: RawDaemon =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        let invalid =
            |key: &str, reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        let resolve = |p: &Path| match base_dir {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p.to_path_buf(),
        };
        let support = match &raw.support.geometry {
            Some(p) => SupportConfig::load(&resolve(p))?,
            None => SupportConfig::paper(),
        };
        let layout = match &raw.face.layout {
            Some(p) => FaceLayout::load(&resolve(p))?,
            None => FaceLayout::default_layout(),
        };
        let supports = match &raw.face.supports {
            Some(s) => parse_supports(s).map_err(|r| invalid("face.supports", r))?,
            None => {
                return Err(invalid("face.supports", "missing: list the support ids to solve, e.g. \"1-8\"".into()));
            }
        };
        if supports.len() > 256 {
            return Err(invalid("face.supports", "at most 256 supports".into()));
        }
        let source = match &raw.source {
            None => return Err(invalid("source", "missing: give [source] kind = \"socketcan\" or \"candump\"".into())),
            Some(s) => match s.kind.as_str() {
                "socketcan" => {
                    if s.path.is_some() || s.pace.is_some() || s.looping.is_some() {
                        return Err(invalid("source", "path, pace and loop belong to kind = \"candump\"".into()));
                    }
                    let interface = s
                        .interface
                        .clone()
                        .ok_or_else(|| invalid("source.interface", "missing (e.g. \"can0\")".into()))?;
                    if interface.is_empty() || interface.len() > 15 {
                        return Err(invalid(
                            "source.interface",
                            format!("`{interface}` is not an interface name (1..=15 characters)"),
                        ));
                    }
                    SourceConfig::SocketCan { interface, fd: s.fd.unwrap_or(false) }
                }
                "candump" => {
                    if s.interface.is_some() || s.fd.is_some() {
                        return Err(invalid("source", "interface and fd belong to kind = \"socketcan\"".into()));
                    }
                    let path =
                        s.path.as_ref().ok_or_else(|| invalid("source.path", "missing: the candump -l log".into()))?;
                    let recorded_pace = match s.pace.as_deref().unwrap_or("recorded") {
                        "recorded" => true,
                        "fast" => false,
                        other => {
                            return Err(invalid(
                                "source.pace",
                                format!("`{other}`: expected \"recorded\" or \"fast\""),
                            ));
                        }
                    };
                    SourceConfig::Candump { path: resolve(path), recorded_pace, looping: s.looping.unwrap_or(false) }
                }
                other => {
                    return Err(invalid("source.kind", format!("`{other}`: expected \"socketcan\" or \"candump\"")));
                }
            },
        };
        let c = &raw.cycle;
        let ms = |key: &str, v: f64, lo: f64, hi: f64| -> Result<Duration, ConfigError> {
            if v.is_finite() && v >= lo && v <= hi {
                Ok(Duration::from_secs_f64(v / 1e3))
            } else {
                Err(invalid(key, format!("{v} is outside {lo}..={hi}")))
            }
        };
        let period = ms("cycle.period_ms", c.period_ms, 0.1, 10_000.0)?;
        let deadline = ms("cycle.deadline_us", c.deadline_us / 1e3, 0.001, 10_000.0)?;
        if deadline > period {
            return Err(invalid(
                "cycle.deadline_us",
                format!("{} us is longer than the period {} ms", c.deadline_us, c.period_ms),
            ));
        }
        let stale = ms("cycle.stale_ms", c.stale_ms, 1.0, 3_600_000.0)?;
        let stats_interval = ms("cycle.stats_interval_ms", c.stats_interval_ms, 10.0, 60_000.0)?;
        if !(1..=1_000_000).contains(&c.max_frames_per_cycle) {
            return Err(invalid(
                "cycle.max_frames_per_cycle",
                format!("{} is outside 1..=1000000", c.max_frames_per_cycle),
            ));
        }
        let k = &raw.checks;
        for (key, v) in [("checks.lr_mismatch_mm", k.lr_mismatch_mm), ("checks.column_spacing_mm", k.column_spacing_mm)]
        {
            if !(v.is_finite() && v > 0.0) {
                return Err(invalid(key, format!("must be positive (got {v})")));
            }
        }
        if !(k.pressure_min_mpa.is_finite()
            && k.pressure_max_mpa.is_finite()
            && k.pressure_min_mpa < k.pressure_max_mpa)
        {
            return Err(invalid(
                "checks.pressure_max_mpa",
                "the range pressure_min_mpa..pressure_max_mpa is empty".into(),
            ));
        }
        if !(k.roof_contact_min_kn.is_finite() && (1.0..=10_000.0).contains(&k.roof_contact_min_kn)) {
            return Err(invalid(
                "checks.roof_contact_min_kn",
                format!(
                    "{} is outside 1..=10000 kN (the least roof load whose position is published)",
                    k.roof_contact_min_kn
                ),
            ));
        }
        let r = &raw.realtime;
        if r.fifo_priority > 99 {
            return Err(invalid("realtime.fifo_priority", format!("{} is outside 0..=99 (0 = off)", r.fifo_priority)));
        }
        let witness_on = r.stall_witness_us != 0.0;
        if witness_on && !(100.0..=100_000.0).contains(&r.stall_witness_us) {
            return Err(invalid(
                "realtime.stall_witness_us",
                format!("{} is outside 100..=100000 (0 = off)", r.stall_witness_us),
            ));
        }
        if witness_on && !(1..=98).contains(&r.fifo_priority) {
            return Err(invalid(
                "realtime.stall_witness_us",
                "needs realtime.fifo_priority in 1..=98 (the witness runs one priority above the cycle)".into(),
            ));
        }
        let i = &raw.ipc;
        if !(1..=64).contains(&i.max_subscribers) {
            return Err(invalid("ipc.max_subscribers", format!("{} is outside 1..=64", i.max_subscribers)));
        }
        if !(1..=4096).contains(&i.subscriber_max_buffer) {
            return Err(invalid(
                "ipc.subscriber_max_buffer",
                format!("{} is outside 1..=4096", i.subscriber_max_buffer),
            ));
        }
        if i.history > i.subscriber_max_buffer {
            return Err(invalid("ipc.history", "must not exceed subscriber_max_buffer".into()));
        }
        Ok(DaemonConfig {
            origin: origin.into(),
            support,
            layout,
            supports,
            source,
            cycle: CycleConfig {
                period,
                deadline,
                stale,
                max_frames_per_cycle: c.max_frames_per_cycle,
                stats_interval,
            },
            checks: CheckConfig {
                lr_mismatch_mm: k.lr_mismatch_mm,
                pressure_min_mpa: k.pressure_min_mpa,
                pressure_max_mpa: k.pressure_max_mpa,
                column_spacing_mm: k.column_spacing_mm,
                roof_contact_min_kn: k.roof_contact_min_kn,
            },
            realtime: RealtimeConfig {
                mlockall: r.mlockall,
                fifo_priority: (r.fifo_priority > 0).then_some(r.fifo_priority),
                cpu_affinity: r.cpu_affinity.clone(),
                stall_witness: witness_on.then(|| Duration::from_secs_f64(r.stall_witness_us * 1e-6)),
            },
            ipc: IpcConfig {
                iceoryx2_config: i.iceoryx2_config.as_ref().map(|p| resolve(p)),
                max_subscribers: i.max_subscribers,
                subscriber_max_buffer: i.subscriber_max_buffer,
                history: i.history,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
        let cfg = DaemonConfig::from_toml_str(EXAMPLE_DAEMON_TOML, "shieldposed.toml", Some(&dir)).unwrap();
        assert_eq!(cfg.cycle.period, Duration::from_millis(10));
        assert_eq!(cfg.cycle.deadline, Duration::from_micros(2000));
        assert!(!cfg.supports.is_empty());
    }

    #[test]
    fn supports_parse() {
        assert_eq!(parse_supports(&RawSupports::Range("1-3, 7,9-10".into())).unwrap(), vec![1, 2, 3, 7, 9, 10]);
        assert!(parse_supports(&RawSupports::Range("0-3".into())).is_err());
        assert!(parse_supports(&RawSupports::Range("5-3".into())).is_err());
        assert!(parse_supports(&RawSupports::List(vec![1, 1])).is_err());
        assert!(parse_supports(&RawSupports::List(vec![256])).is_err());
    }

    fn err(text: &str) -> String {
        DaemonConfig::from_toml_str(text, "d.toml", None).unwrap_err().to_string()
    }

    #[test]
    fn errors_are_specific() {
        let base = "[face]\nsupports = \"1-2\"\n[source]\nkind = \"socketcan\"\ninterface = \"can0\"\n";
        assert!(DaemonConfig::from_toml_str(base, "d.toml", None).is_ok());
        let e = err("[source]\nkind = \"socketcan\"\ninterface = \"can0\"\n");
        assert!(e.contains("d.toml") && e.contains("face.supports"), "{e}");
        let e = err(&format!("{base}[cycle]\nperiod_ms = 1\ndeadline_us = 5000\n"));
        assert!(e.contains("cycle.deadline_us"), "{e}");
        let e = err(&base.replace("socketcan", "serial"));
        assert!(e.contains("source.kind") && e.contains("serial"), "{e}");
        let e = err(&format!("{base}[realtime]\nfifo_priority = 120\n"));
        assert!(e.contains("realtime.fifo_priority"), "{e}");
        let e = err(&format!("{base}[realtime]\nfifo_priority = 50\nstall_witness_us = 20\n"));
        assert!(e.contains("realtime.stall_witness_us") && e.contains("100..=100000"), "{e}");
        let e = err(&format!("{base}[realtime]\nstall_witness_us = 1000\n"));
        assert!(e.contains("realtime.stall_witness_us") && e.contains("fifo_priority"), "{e}");
        let e = err(&format!("{base}[checks]\nroof_contact_min_kn = 0.0\n"));
        assert!(e.contains("checks.roof_contact_min_kn") && e.contains("1..=10000 kN"), "{e}");
        let e = err(&format!("{base}[cycle]\nperiod = 5\n"));
        assert!(e.contains("period"), "{e}");
        let e = err(&format!("{base}[support]\ngeometry = \"/nonexistent.toml\"\n"));
        assert!(e.contains("/nonexistent.toml"), "{e}");
    }
}
