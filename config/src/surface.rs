//! The surface service's configuration file (`surface.toml`, for `shieldpose face` in the control
//! room): the face's name and stale time, the web listener, the history database and the
//! `[zenoh]` section ([`crate::zenoh`], router by default).
//!
//! Every key but `face.name` and the Zenoh endpoints and certificates has a default, documented
//! in `config/examples/surface.toml`. Relative paths are relative to the file's own directory.

use crate::ConfigError;
use crate::zenoh::{RawZenoh, ZenohMode, ZenohSection, check_name};
use serde::Deserialize;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Default `[face] stale_ms`.
pub const DEFAULT_STALE_MS: u64 = 3000;
/// Default `[web] listen`.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8080";
/// Default `[store] path`.
pub const DEFAULT_STORE_PATH: &str = "/var/lib/shieldpose/face-history.sqlite";
/// Default `[store] history_interval_s`.
pub const DEFAULT_HISTORY_INTERVAL_S: f64 = 10.0;
/// Default `[store] retention_h`.
pub const DEFAULT_RETENTION_H: f64 = 72.0;

/// The surface service's whole configuration, loaded and validated.
#[derive(Debug, Clone, PartialEq)]
pub struct SurfaceConfig {
    /// The file it came from.
    pub origin: String,
    /// The face's name (the `<face>` of `shieldpose/<face>/**`, as in every bridge's
    /// `bridge.face`).
    pub face: String,
    /// A PC without an attitude for longer than this shows its supports as stale.
    pub stale: Duration,
    /// Address of the web server (page, SSE, JSON API).
    pub listen: SocketAddr,
    /// The SQLite history database (created if missing; its directory must exist).
    pub store_path: PathBuf,
    /// Attitude rows are stored per support at most this often.
    pub history_interval: Duration,
    /// History older than this is deleted.
    pub retention: Duration,
    /// The Zenoh session (router by default: the support PCs' bridges connect to it).
    pub zenoh: ZenohSection,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSurfaceFile {
    face: RawFace,
    #[serde(default)]
    web: RawWeb,
    #[serde(default)]
    store: RawStore,
    zenoh: RawZenoh,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawFace {
    name: String,
    stale_ms: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawWeb {
    listen: String,
}

impl Default for RawWeb {
    fn default() -> Self {
        RawWeb { listen: DEFAULT_LISTEN.into() }
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawStore {
    path: PathBuf,
    history_interval_s: f64,
    retention_h: f64,
}

impl Default for RawStore {
    fn default() -> Self {
        RawStore {
            path: PathBuf::from(DEFAULT_STORE_PATH),
            history_interval_s: DEFAULT_HISTORY_INTERVAL_S,
            retention_h: DEFAULT_RETENTION_H,
        }
    }
}

impl SurfaceConfig {
    /// Loads and validates a surface config file.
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
    /// As [`SurfaceConfig::load`].
    pub fn from_toml_str(text: &str, origin: &str, base_dir: Option<&Path>) -> Result<Self, ConfigError> {
        let raw: RawSurfaceFile =
            toml::from_str(text).map_err(|e| ConfigError::Parse { origin: origin.into(), message: e.to_string() })?;
        let invalid =
            |key: &str, reason: String| ConfigError::Invalid { origin: origin.into(), key: key.into(), reason };
        check_name(&raw.face.name).map_err(|r| invalid("face.name", r))?;
        let stale_ms = raw.face.stale_ms.unwrap_or(DEFAULT_STALE_MS as f64);
        if !(stale_ms.is_finite() && (100.0..=3_600_000.0).contains(&stale_ms)) {
            return Err(invalid("face.stale_ms", format!("{stale_ms}: expected 100..=3600000 ms")));
        }
        let listen: SocketAddr = raw.web.listen.parse().map_err(|_| {
            invalid(
                "web.listen",
                format!(
                    "`{}`: expected an IP address and port, e.g. \"127.0.0.1:8080\" or \"0.0.0.0:8080\"",
                    raw.web.listen
                ),
            )
        })?;
        if raw.store.path.as_os_str().is_empty() {
            return Err(invalid("store.path", "must not be empty".into()));
        }
        let interval = raw.store.history_interval_s;
        if !(interval.is_finite() && (0.1..=3600.0).contains(&interval)) {
            return Err(invalid("store.history_interval_s", format!("{interval}: expected 0.1..=3600 s")));
        }
        let retention = raw.store.retention_h;
        if !(retention.is_finite() && (0.01..=8760.0).contains(&retention)) {
            return Err(invalid("store.retention_h", format!("{retention}: expected 0.01..=8760 h (one year)")));
        }
        if retention * 3600.0 < interval {
            return Err(invalid(
                "store.retention_h",
                format!("{retention} h keeps less than one history interval ({interval} s)"),
            ));
        }
        let store_path = match base_dir {
            Some(dir) if raw.store.path.is_relative() => dir.join(&raw.store.path),
            _ => raw.store.path,
        };
        let zenoh = ZenohSection::from_raw(raw.zenoh, ZenohMode::Router, origin, base_dir)?;
        Ok(SurfaceConfig {
            origin: origin.into(),
            face: raw.face.name,
            stale: Duration::from_secs_f64(stale_ms / 1000.0),
            listen,
            store_path,
            history_interval: Duration::from_secs_f64(interval),
            retention: Duration::from_secs_f64(retention * 3600.0),
            zenoh,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ZENOH: &str = "[zenoh]\nlisten = [\"tcp/127.0.0.1:7447\"]\ninsecure = true\n";

    fn parse(text: &str) -> Result<SurfaceConfig, ConfigError> {
        SurfaceConfig::from_toml_str(text, "t", Some(Path::new("/etc/x")))
    }

    #[test]
    fn defaults() {
        let cfg = parse(&format!("[face]\nname = \"panel1\"\n{ZENOH}")).unwrap();
        assert_eq!(cfg.face, "panel1");
        assert_eq!(cfg.stale, Duration::from_millis(DEFAULT_STALE_MS));
        assert_eq!(cfg.listen, DEFAULT_LISTEN.parse().unwrap());
        assert_eq!(cfg.store_path, PathBuf::from(DEFAULT_STORE_PATH));
        assert_eq!(cfg.history_interval, Duration::from_secs(10));
        assert_eq!(cfg.retention, Duration::from_secs(72 * 3600));
        assert_eq!(cfg.zenoh.mode, ZenohMode::Router);
        assert_eq!(cfg.zenoh.lease_ms, 1000);
    }

    #[test]
    fn example_file_documents_the_defaults() {
        // The example names TLS files that do not exist on a build machine: replace its
        // [zenoh] section (tested in crate::zenoh) and check everything else.
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/surface.toml");
        let text = std::fs::read_to_string(&path).unwrap();
        let head = &text[..text.find("[zenoh]").expect("example has [zenoh]")];
        let cfg = SurfaceConfig::from_toml_str(&format!("{head}{ZENOH}"), "example", None).unwrap();
        let defaults = parse(&format!("[face]\nname = \"{}\"\n{ZENOH}", cfg.face)).unwrap();
        assert_eq!(cfg, SurfaceConfig { origin: "example".into(), ..defaults });
        for key in [
            "name",
            "stale_ms",
            "listen",
            "path",
            "history_interval_s",
            "retention_h",
            "lease_ms",
            "[zenoh.tls]",
            "[zenoh.access]",
        ] {
            assert!(text.contains(key), "example lacks {key}");
        }
    }

    #[test]
    fn values_and_relative_paths() {
        let text = format!(
            "[face]\nname = \"f-2\"\nstale_ms = 1500\n[web]\nlisten = \"0.0.0.0:9000\"\n\
             [store]\npath = \"db/h.sqlite\"\nhistory_interval_s = 1\nretention_h = 0.5\n{ZENOH}"
        );
        let cfg = parse(&text).unwrap();
        assert_eq!(cfg.stale, Duration::from_millis(1500));
        assert_eq!(cfg.listen, "0.0.0.0:9000".parse().unwrap());
        assert_eq!(cfg.store_path, PathBuf::from("/etc/x/db/h.sqlite"));
        assert_eq!((cfg.history_interval, cfg.retention), (Duration::from_secs(1), Duration::from_secs(1800)));
    }

    #[test]
    fn bad_values_name_their_key() {
        for (body, key) in [
            ("[face]\nname = \"a/b\"", "face.name"),
            ("[face]\nname = \"\"", "face.name"),
            ("[face]\nname = \"f\"\nstale_ms = 10", "face.stale_ms"),
            ("[face]\nname = \"f\"\n[web]\nlisten = \"localhost\"", "web.listen"),
            ("[face]\nname = \"f\"\n[store]\npath = \"\"", "store.path"),
            ("[face]\nname = \"f\"\n[store]\nhistory_interval_s = 0", "store.history_interval_s"),
            ("[face]\nname = \"f\"\n[store]\nretention_h = -1", "store.retention_h"),
            ("[face]\nname = \"f\"\n[store]\nretention_h = 0.01\nhistory_interval_s = 3600", "store.retention_h"),
        ] {
            match parse(&format!("{body}\n{ZENOH}")) {
                Err(ConfigError::Invalid { key: k, .. }) => assert_eq!(k, key, "{body}"),
                other => panic!("{body}: {other:?}"),
            }
        }
        // The [zenoh] section is checked by its own module, with its keys.
        match parse("[face]\nname = \"f\"\n[zenoh]\nlisten = [\"tcp/0.0.0.0:1\"]") {
            Err(ConfigError::Invalid { key, .. }) => assert_eq!(key, "zenoh.listen"),
            other => panic!("{other:?}"),
        }
        for text in ["[face]\nname = \"f\"", "[face]\nname = \"f\"\ncolour = 1\n[zenoh]\ninsecure = true", ZENOH] {
            assert!(matches!(parse(text), Err(ConfigError::Parse { .. })), "{text}");
        }
    }
}
