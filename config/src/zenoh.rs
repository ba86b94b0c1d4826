//! The `[zenoh]` section shared by `shieldpose bridge` (support PC, client) and `shieldpose face`
//! (surface, router): endpoints, link lease, TLS files and, on the router, who may do what.
//!
//! Security is the default: endpoints must be `quic/...` (Zenoh's QUIC link, TLS 1.3) and the CA,
//! certificate and key must be given (mutual TLS: both sides prove their identity with a
//! certificate of the face's CA). `insecure = true` allows plain `tcp/...` without certificates,
//! for a demo on one machine only; access control needs certificates and is then off.
//!
//! `tls/...` (Zenoh's TLS-over-TCP link) is refused with its reason: in zenoh 1.10.2 that link
//! reads and writes one rustls stream from two tasks at once, which the stream does not allow
//! (eclipse-zenoh/zenoh#2557, open); it aborted a test run of ours on a corrupted allocation. QUIC
//! carries the same certificates and keeps each direction on a stream of its own.

use crate::ConfigError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Zenoh's role for this process.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ZenohMode {
    /// Connects to routers (a support PC's bridge).
    Client,
    /// Listens, routes between clients, enforces access control (the surface).
    Router,
    /// Connects and listens without routing for others.
    Peer,
}

impl ZenohMode {
    /// The mode's name in Zenoh's own configuration.
    pub const fn as_str(self) -> &'static str {
        match self {
            ZenohMode::Client => "client",
            ZenohMode::Router => "router",
            ZenohMode::Peer => "peer",
        }
    }
}

/// Certificate files of mutual TLS (PEM).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsFiles {
    /// The face's certificate authority: the only issuer this process trusts.
    pub ca: PathBuf,
    /// This process's certificate (its common name is its identity in access control).
    pub cert: PathBuf,
    /// The certificate's private key.
    pub key: PathBuf,
}

/// Access control on the router, by certificate common name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Access {
    /// Identities that may read everything of the face and publish targets (the surface's own
    /// tools and operator stations).
    pub commanders: Vec<String>,
    /// Support PCs: each name is both the PC's name in key expressions and its certificate's
    /// common name; a PC may publish only its own streams and receive only its own targets.
    pub pcs: Vec<String>,
}

/// The validated `[zenoh]` section.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ZenohSection {
    /// Zenoh mode.
    pub mode: ZenohMode,
    /// Endpoints to connect to (e.g. `quic/surface.face.local:7447`).
    pub connect: Vec<String>,
    /// Endpoints to listen on (e.g. `quic/0.0.0.0:7447`).
    pub listen: Vec<String>,
    /// Link lease in milliseconds: a peer that goes silent (cable cut, host dead) is dropped after
    /// this, and with it its liveliness token (a killed process's socket closes at once).
    pub lease_ms: u64,
    /// Mutual TLS files; `None` only with `insecure = true`.
    pub tls: Option<TlsFiles>,
    /// Access control (router with TLS only).
    pub access: Option<Access>,
}

/// The `[zenoh]` section as written, for embedding in another file's raw form.
#[derive(Debug, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct RawZenoh {
    mode: Option<String>,
    #[serde(default)]
    connect: Vec<String>,
    #[serde(default)]
    listen: Vec<String>,
    lease_ms: Option<i64>,
    #[serde(default)]
    insecure: bool,
    tls: Option<RawTls>,
    access: Option<RawAccess>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTls {
    ca: PathBuf,
    cert: PathBuf,
    key: PathBuf,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawAccess {
    #[serde(default)]
    commanders: Vec<String>,
    #[serde(default)]
    pcs: Vec<String>,
}

/// Checks a face, PC or identity name: 1..=32 characters of `[A-Za-z0-9_-]` (a single Zenoh key
/// chunk without wildcards, and a plain certificate common name).
///
/// # Errors
/// What is wrong with it.
pub fn check_name(name: &str) -> Result<(), String> {
    if name.is_empty() || name.len() > 32 {
        return Err(format!("`{name}`: a name must have 1 to 32 characters"));
    }
    if let Some(c) = name.chars().find(|c| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-')) {
        return Err(format!("`{name}`: `{c}` is not allowed (letters, digits, `_` and `-` only)"));
    }
    Ok(())
}

/// Checks one Zenoh endpoint, `<proto>/<host>:<port>` (a `#metadata` tail allowed): `quic/`
/// where the certificates are given (`with_tls`), plain `tcp/` only where `insecure` is asked
/// for, and Zenoh's `tls/` link never, with its reason (module docs). Used for the config files
/// and for the endpoints the face tools take on their command line.
///
/// # Errors
/// What is wrong with it, naming the endpoint.
pub fn check_endpoint(endpoint: &str, with_tls: bool, insecure: bool) -> Result<(), String> {
    let Some((proto, addr)) = endpoint.split_once('/') else {
        return Err(format!("`{endpoint}`: expected `quic/<host>:<port>`"));
    };
    let addr = addr.split('#').next().unwrap_or(addr);
    if !addr.rsplit_once(':').is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok()) {
        return Err(format!("`{endpoint}`: expected `<host>:<port>` after `{proto}/`"));
    }
    match proto {
        "quic" if with_tls => Ok(()),
        "quic" => Err(format!("`{endpoint}`: QUIC is TLS 1.3 and needs [zenoh.tls] ca, cert and key")),
        "tcp" if insecure => Ok(()),
        "tcp" => Err(format!(
            "`{endpoint}`: plain TCP carries commands unauthenticated; use `quic/` (or set insecure = true for a demo on one machine)"
        )),
        "tls" => Err(format!(
            "`{endpoint}`: Zenoh's TLS-over-TCP link is not built in: in zenoh 1.10.2 it is unsound under concurrent traffic (eclipse-zenoh/zenoh#2557); use `quic/` with the same host, port and certificates (UDP instead of TCP)"
        )),
        other => Err(format!("`{endpoint}`: protocol `{other}` is not built in (quic, tcp)")),
    }
}

impl ZenohSection {
    /// Validates `raw` (from file `origin`, relative paths against `base_dir`); `default_mode` is
    /// the role of the tool that reads it. TLS files must exist and be readable now, so that a
    /// wrong path is reported at start-up and not as a failed handshake later.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] naming `zenoh.<key>`.
    pub fn from_raw(
        raw: RawZenoh,
        default_mode: ZenohMode,
        origin: &str,
        base_dir: Option<&Path>,
    ) -> Result<Self, ConfigError> {
        let invalid = |key: &str, reason: String| ConfigError::Invalid {
            origin: origin.into(),
            key: format!("zenoh.{key}"),
            reason,
        };
        let mode = match raw.mode.as_deref() {
            None => default_mode,
            Some("client") => ZenohMode::Client,
            Some("router") => ZenohMode::Router,
            Some("peer") => ZenohMode::Peer,
            Some(other) => {
                return Err(invalid("mode", format!("`{other}`: expected \"client\", \"router\" or \"peer\"")));
            }
        };
        for (key, list) in [("connect", &raw.connect), ("listen", &raw.listen)] {
            for endpoint in list {
                check_endpoint(endpoint, raw.tls.is_some(), raw.insecure).map_err(|r| invalid(key, r))?;
            }
        }
        match mode {
            ZenohMode::Client if raw.connect.is_empty() => {
                return Err(invalid("connect", "a client needs at least one endpoint to connect to".into()));
            }
            ZenohMode::Router if raw.listen.is_empty() => {
                return Err(invalid("listen", "a router needs at least one endpoint to listen on".into()));
            }
            _ => {}
        }
        let lease_ms = raw.lease_ms.unwrap_or(1000);
        if !(100..=60_000).contains(&lease_ms) {
            return Err(invalid("lease_ms", format!("{lease_ms}: expected 100..=60000 ms")));
        }
        let resolve = |p: PathBuf| match base_dir {
            Some(dir) if p.is_relative() => dir.join(p),
            _ => p,
        };
        let tls = match (raw.tls, raw.insecure) {
            (Some(t), _) => {
                let files = TlsFiles { ca: resolve(t.ca), cert: resolve(t.cert), key: resolve(t.key) };
                for (key, path) in [("tls.ca", &files.ca), ("tls.cert", &files.cert), ("tls.key", &files.key)] {
                    if let Err(e) = std::fs::File::open(path) {
                        return Err(invalid(key, format!("{}: cannot read: {e}", path.display())));
                    }
                }
                Some(files)
            }
            (None, true) => None,
            (None, false) => {
                return Err(invalid(
                    "tls",
                    "missing: [zenoh.tls] ca, cert and key are required (mutual TLS); see security/README.md".into(),
                ));
            }
        };
        let access = match raw.access {
            None => None,
            Some(_) if mode != ZenohMode::Router => {
                return Err(invalid(
                    "access",
                    "access control is enforced by the router; only mode = \"router\" takes it".into(),
                ));
            }
            Some(_) if tls.is_none() => {
                return Err(invalid(
                    "access",
                    "access control identifies peers by certificate: it needs [zenoh.tls]".into(),
                ));
            }
            Some(a) => {
                for name in a.commanders.iter().chain(&a.pcs) {
                    check_name(name).map_err(|r| invalid("access", r))?;
                }
                if let Some(both) = a.commanders.iter().find(|c| a.pcs.contains(c)) {
                    return Err(invalid("access", format!("`{both}` is listed both as commander and as pc")));
                }
                Some(Access { commanders: a.commanders, pcs: a.pcs })
            }
        };
        if mode == ZenohMode::Router && tls.is_some() && access.is_none() {
            return Err(invalid(
                "access",
                "missing: a TLS router must say who may command ([zenoh.access] commanders, pcs)".into(),
            ));
        }
        Ok(ZenohSection { mode, connect: raw.connect, listen: raw.listen, lease_ms: lease_ms as u64, tls, access })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str, mode: ZenohMode) -> Result<ZenohSection, ConfigError> {
        let raw: RawZenoh = toml::from_str(text).unwrap();
        ZenohSection::from_raw(raw, mode, "test.toml", Some(Path::new(env!("CARGO_MANIFEST_DIR"))))
    }

    #[test]
    fn insecure_tcp_is_allowed_only_when_asked_for() {
        let e = parse("connect = [\"tcp/127.0.0.1:7447\"]", ZenohMode::Client).unwrap_err().to_string();
        assert!(e.contains("zenoh.connect") && e.contains("unauthenticated"), "{e}");
        let s = parse("connect = [\"tcp/127.0.0.1:7447\"]\ninsecure = true", ZenohMode::Client).unwrap();
        assert_eq!((s.mode, s.lease_ms, s.tls), (ZenohMode::Client, 1000, None));
    }

    #[test]
    fn tls_files_must_exist_and_routers_must_say_who_commands() {
        let e = parse(
            "connect = [\"quic/s:7447\"]\n[tls]\nca = \"nope.pem\"\ncert = \"x\"\nkey = \"y\"",
            ZenohMode::Client,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("zenoh.tls.ca") && e.contains("nope.pem") && e.contains("cannot read"), "{e}");
        let e = parse("connect = [\"quic/s:7447\"]", ZenohMode::Client).unwrap_err().to_string();
        assert!(e.contains("zenoh.connect") && e.contains("needs [zenoh.tls]"), "{e}");
        let e = parse("connect = [\"tcp/s:7447\"]\ninsecure = false", ZenohMode::Client).unwrap_err().to_string();
        assert!(e.contains("zenoh.connect") && e.contains("use `quic/`"), "{e}");
        // Cargo.toml stands in for readable PEM files here (only readability is checked at load).
        let tls = "[tls]\nca = \"Cargo.toml\"\ncert = \"Cargo.toml\"\nkey = \"Cargo.toml\"";
        let e = parse(&format!("listen = [\"quic/0.0.0.0:7447\"]\n{tls}"), ZenohMode::Router).unwrap_err().to_string();
        assert!(e.contains("zenoh.access"), "{e}");
        let s = parse(
            &format!(
                "listen = [\"quic/0.0.0.0:7447\"]\n{tls}\n[access]\ncommanders = [\"surface\"]\npcs = [\"pc1\", \"pc2\"]"
            ),
            ZenohMode::Router,
        )
        .unwrap();
        assert_eq!(s.access.unwrap().pcs, ["pc1", "pc2"]);
        let e =
            parse(&format!("listen = [\"quic/0.0.0.0:7447\"]\n{tls}\n[access]\npcs = [\"pc/1\"]"), ZenohMode::Router)
                .unwrap_err()
                .to_string();
        assert!(e.contains("not allowed"), "{e}");
    }

    /// Zenoh's TLS-over-TCP link is refused by name, with the upstream bug and the replacement,
    /// even with every certificate given (module docs).
    #[test]
    fn the_tls_link_is_refused_with_its_reason() {
        let tls = "[tls]\nca = \"Cargo.toml\"\ncert = \"Cargo.toml\"\nkey = \"Cargo.toml\"";
        let e = parse(&format!("connect = [\"tls/s:7447\"]\n{tls}"), ZenohMode::Client).unwrap_err().to_string();
        assert!(e.contains("zenoh.connect") && e.contains("zenoh#2557") && e.contains("use `quic/`"), "{e}");
        let s = parse(&format!("connect = [\"quic/s:7447\"]\n{tls}"), ZenohMode::Client).unwrap();
        assert_eq!(s.connect, ["quic/s:7447"]);
    }

    #[test]
    fn malformed_endpoints_and_modes_are_named() {
        for (text, key) in [
            ("connect = [\"tls:7447\"]\ninsecure = true", "zenoh.connect"),
            ("connect = [\"quic/host\"]\ninsecure = true", "zenoh.connect"),
            ("connect = [\"quic/h:1\"]\ninsecure = true", "zenoh.connect"),
            ("connect = [\"ws/h:1\"]\ninsecure = true", "zenoh.connect"),
            ("mode = \"server\"\ninsecure = true", "zenoh.mode"),
            ("insecure = true", "zenoh.connect"),
            ("connect = [\"tcp/h:1\"]\ninsecure = true\nlease_ms = 5", "zenoh.lease_ms"),
        ] {
            let e = parse(text, ZenohMode::Client).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
    }
}
