//! Zenoh key expressions of a face: `shieldpose/<face>/<pc>/<stream>`.
//!
//! One face (a longwall panel's support line) has several support PCs; each PC's bridge publishes
//! its own streams under its own name and subscribes to its own targets, so a key names exactly one
//! sender (which is what the surface's access control keys its rules on). Face and PC names are
//! single key chunks of `[A-Za-z0-9_-]`, 1 to 32 characters: no `/`, no wildcards, no `$`, so a
//! name can never widen a key expression.

use core::fmt;

/// First chunk of every shieldpose key expression.
pub const ROOT: &str = "shieldpose";

/// The per-PC streams on Zenoh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stream {
    /// The PC's [`shieldpose_shm_types::FaceAttitude`], decimated to the configured rate.
    Attitude,
    /// Every [`shieldpose_shm_types::AlarmRecord`] (raise and clear), never dropped.
    Alarm,
    /// The daemon's [`shieldpose_shm_types::DaemonStats`].
    Stats,
    /// [`shieldpose_shm_types::TargetCommand`]s from the surface to this PC's control loop.
    Target,
    /// The PC's liveliness token (no payload): present while its bridge is up.
    Alive,
}

impl Stream {
    /// Every stream, in key order.
    pub const ALL: [Stream; 5] = [Stream::Attitude, Stream::Alarm, Stream::Stats, Stream::Target, Stream::Alive];

    /// The last key chunk.
    pub const fn as_str(self) -> &'static str {
        match self {
            Stream::Attitude => "attitude",
            Stream::Alarm => "alarm",
            Stream::Stats => "stats",
            Stream::Target => "target",
            Stream::Alive => "alive",
        }
    }

    /// The stream for a last key chunk.
    pub fn from_chunk(chunk: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.as_str() == chunk)
    }
}

impl fmt::Display for Stream {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// Checks that `name` can be a face or PC name: 1..=32 characters of `[A-Za-z0-9_-]` (the
/// config loader's own check, so a name the configs accept is always a valid key chunk).
///
/// # Errors
/// A sentence saying what is wrong with the name.
pub fn validate_name(name: &str) -> Result<(), String> {
    shieldpose_config::zenoh::check_name(name)
}

/// `shieldpose/<face>/<pc>/<stream>`. The names must have passed [`validate_name`].
pub fn key(face: &str, pc: &str, stream: Stream) -> String {
    format!("{ROOT}/{face}/{pc}/{stream}")
}

/// `shieldpose/<face>/**`: everything of one face (the surface subscribes to it).
pub fn face_selector(face: &str) -> String {
    format!("{ROOT}/{face}/**")
}

/// `shieldpose/<face>/*/alive`: the liveliness tokens of every PC of one face.
pub fn alive_selector(face: &str) -> String {
    format!("{ROOT}/{face}/*/{}", Stream::Alive)
}

/// A key expression of this scheme, taken apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ParsedKey<'a> {
    /// The face name.
    pub face: &'a str,
    /// The support PC's name.
    pub pc: &'a str,
    /// The stream.
    pub stream: Stream,
}

/// Takes `shieldpose/<face>/<pc>/<stream>` apart; `None` for any other key (other roots, other
/// depths, invalid names, unknown streams), which a receiver ignores and counts.
pub fn parse(key: &str) -> Option<ParsedKey<'_>> {
    let mut parts = key.split('/');
    let (root, face, pc, stream) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    if parts.next().is_some() || root != ROOT || validate_name(face).is_err() || validate_name(pc).is_err() {
        return None;
    }
    Some(ParsedKey { face, pc, stream: Stream::from_chunk(stream)? })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_through_parse() {
        for stream in Stream::ALL {
            let k = key("panel-12", "pc_1", stream);
            assert_eq!(parse(&k), Some(ParsedKey { face: "panel-12", pc: "pc_1", stream }));
        }
        assert_eq!(key("f", "pc1", Stream::Attitude), "shieldpose/f/pc1/attitude");
        assert_eq!(face_selector("f"), "shieldpose/f/**");
        assert_eq!(alive_selector("f"), "shieldpose/f/*/alive");
    }

    #[test]
    fn foreign_or_malformed_keys_do_not_parse() {
        for k in [
            "",
            "shieldpose",
            "shieldpose/f/pc1",
            "shieldpose/f/pc1/attitude/extra",
            "other/f/pc1/attitude",
            "shieldpose/f/pc1/unknown",
            "shieldpose/f/*/attitude",
            "shieldpose/f/**/attitude",
            "shieldpose//pc1/attitude",
        ] {
            assert_eq!(parse(k), None, "{k}");
        }
    }

    #[test]
    fn names_that_could_widen_a_key_are_refused() {
        for bad in ["", "a/b", "*", "**", "$*", "pc 1", "pc1?", &"x".repeat(33)] {
            assert!(validate_name(bad).is_err(), "{bad}");
        }
        for good in ["pc1", "PC-2", "face_A", &"x".repeat(32)] {
            assert!(validate_name(good).is_ok(), "{good}");
        }
    }
}
