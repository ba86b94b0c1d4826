//! shieldpose's configuration: TOML files, parsed and validated at load, with errors that say
//! which file, which key and why.
//!
//! Only this crate reads TOML. The support geometry ([`SupportConfig`], shipped as
//! `config/examples/paper-support.toml`, also the built-in default) becomes a validated
//! [`shieldpose_kinematics::Geometry`]; sensor settings ride along.
#![deny(missing_docs)]

pub mod alarm;
pub mod bridge;
pub mod control;
pub mod daemon;
pub mod face;
pub mod log;
pub mod support;
pub mod surface;
pub mod twin;
pub mod zenoh;

pub use daemon::DaemonConfig;
pub use support::{SensorConfig, SupportConfig};

use std::path::PathBuf;

/// A configuration file could not be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: cannot read: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not valid TOML, or a key is missing, unknown or of the wrong type.
    #[error("{origin}: {message}")]
    Parse {
        /// The file (or `built-in` for the embedded default).
        origin: String,
        /// The TOML parser's message, which names the key and the line.
        message: String,
    },
    /// A value is well-formed but not acceptable.
    #[error("{origin}: `{key}`: {reason}")]
    Invalid {
        /// The file.
        origin: String,
        /// The key, as `section.key`.
        key: String,
        /// Why it was rejected and what is expected.
        reason: String,
    },
}
