//! The bridge's configuration file (`bridge.toml`, for `shieldpose bridge` on a support PC): the
//! face and PC names, which local daemon instance to carry, the rates and congestion policy of
//! each stream toward the surface, whether surface targets are handed to the local control loop,
//! and the `[zenoh]` section ([`crate::zenoh`]).
//!
//! Every key but `bridge.face`, `bridge.pc` and the Zenoh endpoints and certificates has a
//! default, documented in `config/examples/bridge.toml`.

use crate::ConfigError;
use crate::zenoh::{RawZenoh, ZenohMode, ZenohSection, check_name};
use serde::Deserialize;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What Zenoh does with a sample when the link to the surface is congested.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Congestion {
    /// Drop it (the next sample supersedes it): right for attitudes and statistics.
    Drop,
    /// Wait for room (bounded by Zenoh's wait time): right for alarms, which must all arrive.
    Block,
}

impl Congestion {
    fn parse(text: &str) -> Result<Self, String> {
        match text {
            "drop" => Ok(Self::Drop),
            "block" => Ok(Self::Block),
            other => Err(format!("`{other}`: expected \"drop\" or \"block\"")),
        }
    }
}

/// One stream's policy toward the surface.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamPolicy {
    /// Least time between two samples sent (`Duration::ZERO`: every sample).
    pub min_interval: Duration,
    /// Congestion control.
    pub congestion: Congestion,
}

/// The bridge's whole configuration, loaded and validated.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeConfig {
    /// The file it came from.
    pub origin: String,
    /// The face's name (first chunk after `shieldpose/` in every key).
    pub face: String,
    /// This support PC's name (and its certificate's common name).
    pub pc: String,
    /// An iceoryx2 config file to load explicitly (under systemd: always).
    pub iceoryx2_config: Option<PathBuf>,
    /// Daemon instance (`--instance` of `shieldposed`); `None`: the default services.
    pub instance: Option<String>,
    /// Attitudes: decimated to a rate (default 10 Hz), dropped under congestion.
    pub attitude: StreamPolicy,
    /// Daemon statistics: every sample (1 Hz from the daemon), dropped under congestion.
    pub stats: StreamPolicy,
    /// Alarms: every record, always `Block` (alarms are never dropped).
    pub alarm: StreamPolicy,
    /// Hand targets from the surface to the local control loop.
    pub accept_targets: bool,
    /// Targets older than this when they arrive are refused (a command delayed in a network
    /// outage must not move a support later); `None`: no age check.
    pub target_max_age: Option<Duration>,
    /// The Zenoh session (client by default).
    pub zenoh: ZenohSection,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBridgeFile {
    bridge: RawBridge,
    #[serde(default)]
    ipc: RawIpc,
    #[serde(default)]
    attitude: RawStream,
    #[serde(default)]
    stats: RawStream,
    #[serde(default)]
    alarm: RawAlarm,
    #[serde(default)]
    targets: RawTargets,
    zenoh: RawZenoh,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawBridge {
    face: String,
    pc: String,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawIpc {
    iceoryx2_config: Option<PathBuf>,
    #[serde(default)]
    instance: String,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawStream {
    rate_hz: Option<f64>,
    congestion: Option<String>,
}

#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawAlarm {
    congestion: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawTargets {
    accept: bool,
    max_age_ms: f64,
}

impl Default for RawTargets {
    fn default() -> Self {
        RawTargets { accept: true, max_age_ms: 5000.0 }
    }
}

impl BridgeConfig {
    /// Loads and validates a bridge config file.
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
    /// As [`BridgeConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let raw: RawBridgeFile =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        let invalid =
            |key: &str, reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        check_name(&raw.bridge.face).map_err(|r| invalid("bridge.face", r))?;
        check_name(&raw.bridge.pc).map_err(|r| invalid("bridge.pc", r))?;
        let stream = |name: &str, raw: &RawStream, default_hz: f64| -> Result<StreamPolicy, ConfigError> {
            let hz = raw.rate_hz.unwrap_or(default_hz);
            if !(hz.is_finite() && (0.0..=1000.0).contains(&hz)) {
                return Err(invalid(&format!("{name}.rate_hz"), format!("{hz}: expected 0 (every sample) to 1000 Hz")));
            }
            let congestion = Congestion::parse(raw.congestion.as_deref().unwrap_or("drop"))
                .map_err(|r| invalid(&format!("{name}.congestion"), r))?;
            let min_interval = if hz == 0.0 { Duration::ZERO } else { Duration::from_secs_f64(1.0 / hz) };
            Ok(StreamPolicy { min_interval, congestion })
        };
        let attitude = stream("attitude", &raw.attitude, 10.0)?;
        let stats = stream("stats", &raw.stats, 0.0)?;
        match raw.alarm.congestion.as_deref().map(Congestion::parse) {
            None | Some(Ok(Congestion::Block)) => {}
            Some(Ok(Congestion::Drop)) => {
                return Err(invalid("alarm.congestion", "alarms are never dropped: only \"block\"".into()));
            }
            Some(Err(r)) => return Err(invalid("alarm.congestion", r)),
        }
        let alarm = StreamPolicy { min_interval: Duration::ZERO, congestion: Congestion::Block };
        let age = raw.targets.max_age_ms;
        if !(age.is_finite() && age >= 0.0) {
            return Err(invalid("targets.max_age_ms", format!("{age}: expected 0 (no check) or a positive age")));
        }
        let resolve = |p: PathBuf| match base_dir {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p,
        };
        let zenoh = ZenohSection::from_raw(raw.zenoh, ZenohMode::Client, origin, base_dir)?;
        if zenoh.mode == ZenohMode::Router {
            return Err(invalid("zenoh.mode", "a bridge is a client (or peer) of the surface's router".into()));
        }
        Ok(BridgeConfig {
            origin: origin.into(),
            face: raw.bridge.face,
            pc: raw.bridge.pc,
            iceoryx2_config: raw.ipc.iceoryx2_config.map(resolve),
            instance: Some(raw.ipc.instance).filter(|i| !i.is_empty()),
            attitude,
            stats,
            alarm,
            accept_targets: raw.targets.accept,
            target_max_age: (age > 0.0).then(|| Duration::from_secs_f64(age / 1000.0)),
            zenoh,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str =
        "[bridge]\nface = \"panel1\"\npc = \"pc1\"\n[zenoh]\nconnect = [\"tcp/127.0.0.1:7447\"]\ninsecure = true\n";

    #[test]
    fn defaults() {
        let c = BridgeConfig::from_toml_str(MINIMAL, "t", None).unwrap();
        assert_eq!(c.attitude, StreamPolicy { min_interval: Duration::from_millis(100), congestion: Congestion::Drop });
        assert_eq!(c.stats.min_interval, Duration::ZERO);
        assert_eq!(c.alarm.congestion, Congestion::Block);
        assert!(c.accept_targets);
        assert_eq!(c.target_max_age, Some(Duration::from_secs(5)));
        assert_eq!(c.instance, None);
    }

    #[test]
    fn the_shipped_example_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
        let text = std::fs::read_to_string(dir.join("bridge.toml")).unwrap();
        // The example's certificate paths point at security/out, which a test cannot assume;
        // everything else must parse: swap the [zenoh] section for an insecure one.
        let head = text.split("[zenoh]").next().unwrap();
        let c = BridgeConfig::from_toml_str(
            &format!("{head}[zenoh]\nconnect = [\"tcp/127.0.0.1:7447\"]\ninsecure = true\n"),
            "bridge.toml",
            Some(&dir),
        )
        .unwrap();
        assert_eq!((c.face.as_str(), c.pc.as_str()), ("panel1", "pc1"));
    }

    #[test]
    fn bad_values_name_their_key() {
        for (patch, key) in [
            ("[bridge]\nface = \"a/b\"\npc = \"pc1\"\n", "bridge.face"),
            ("[bridge]\nface = \"f\"\npc = \"**\"\n", "bridge.pc"),
        ] {
            let text = MINIMAL.replacen("[bridge]\nface = \"panel1\"\npc = \"pc1\"\n", patch, 1);
            let e = BridgeConfig::from_toml_str(&text, "t", None).unwrap_err().to_string();
            assert!(e.contains(key), "{e}");
        }
        for (extra, key) in [
            ("[attitude]\nrate_hz = -1\n", "attitude.rate_hz"),
            ("[attitude]\ncongestion = \"maybe\"\n", "attitude.congestion"),
            ("[alarm]\ncongestion = \"drop\"\n", "alarm.congestion"),
            ("[targets]\nmax_age_ms = -3\n", "targets.max_age_ms"),
        ] {
            let e = BridgeConfig::from_toml_str(&format!("{MINIMAL}{extra}"), "t", None).unwrap_err().to_string();
            assert!(e.contains(key), "{extra}: {e}");
        }
        let e = BridgeConfig::from_toml_str(&format!("{MINIMAL}[surprise]\n"), "t", None).unwrap_err().to_string();
        assert!(e.contains("surprise"), "{e}");
    }
}
