//! CAN input (and output) for shieldpose: frames in, typed measurements out.
//!
//! # Layout
//!
//! - [`frame`]: [`CanFrame`], [`CanId`], [`ReceivedFrame`]: fixed-size frames
//!   independent of their origin.
//! - [`signal`]: what a decoded value means: [`SignalKey`] (support and
//!   [`Quantity`]), [`Unit`], [`Reading`] (a value, or out of range).
//! - [`decode`]: the [`FrameMap`], compiled once by a [`FrameMapBuilder`]
//!   and then decoding frames into a [`SignalBuffer`] without allocation;
//!   [`DecodeErrorKind`] and [`DecodeCounters`] for rejected frames.
//! - [`layout`]: the default face layout (ids 0x180/0x280/0x380 + node),
//!   with named constants for its ids and scales.
//! - [`dbc`]: builds frame maps from DBC files (parsed with `can-dbc`).
//! - [`source`]: the [`Source`] trait (drain frames into a caller buffer)
//!   and the [`Clock`] used for timestamps and pacing.
//! - [`candump`]: `candump -l` log parsing and writing, [`CandumpSource`]
//!   (replay) and [`CandumpWriter`] (a [`Sink`]).
//! - [`socket`]: [`SocketCanSource`] and [`SocketCanSink`] on SocketCAN.
//! - [`sink`]: the [`Sink`] trait for frames going out (valve commands).
//!
//! TOML layouts are read by the config crate (`shieldpose_config::face`),
//! which fills a [`FrameMapBuilder`]; this crate parses no TOML.
//!
//! # Example
//!
//! ```
//! use shieldpose_adapters::{CandumpOptions, CandumpSource, Pace, ReceivedFrame, SignalBuffer,
//!     Source, layout};
//!
//! let map = layout::default_map();
//! let log = "(1700000000.000100) can0 181#40420F0080841E00\n";
//! let options = CandumpOptions { pace: Pace::AsFastAsPossible, ..CandumpOptions::default() };
//! let mut source = CandumpSource::from_reader(std::io::Cursor::new(log), "example", options);
//! let mut frames = [ReceivedFrame::EMPTY; 16];
//! let mut signals = SignalBuffer::new();
//! let count = source.poll(&mut frames)?;
//! let decoded = map.decode(&frames[0].frame, &mut signals).expect("a default-layout frame");
//! assert_eq!(count, 1);
//! // 1 000 000 um and 2 000 000 um: front-left 1000 mm, front-right 2000 mm.
//! assert_eq!(decoded.signals[0].value(), Some(1000.0));
//! assert_eq!(decoded.signals[1].value(), Some(2000.0));
//! # Ok::<(), shieldpose_adapters::Error>(())
//! ```
#![deny(missing_docs)]

use std::io;
use std::path::PathBuf;

pub mod candump;
pub mod dbc;
pub mod decode;
pub mod frame;
pub mod layout;
pub mod signal;
pub mod sink;
pub mod socket;
pub mod source;

pub use candump::{CandumpOptions, CandumpSource, CandumpStats, CandumpWriter, Pace, ReplayTimestamps};
pub use dbc::{DbcBinding, DbcReport};
pub use decode::{
    ByteOrder, DecodeCounters, DecodeErrorKind, Decoded, FrameMap, FrameMapBuilder, FrameSpec, MAX_SIGNALS_PER_FRAME,
    SignalBuffer, SignalLayout, SignalSpec, ValueType,
};
pub use frame::{CanFrame, CanId, FrameKind, ReceivedFrame};
pub use signal::{Column, Quantity, Reading, Signal, SignalKey, SupportId, Unit};
pub use sink::Sink;
pub use socket::{SocketCanOptions, SocketCanSink, SocketCanSource, SocketCanStats};
pub use source::{Clock, Source, SystemClock};

/// Everything that can fail in this crate.
///
/// Start-up errors (building a frame map, opening a source) say which
/// definition or interface is at fault. Per-frame problems are not errors
/// but [`DecodeErrorKind`]s, and malformed log lines are counted in
/// [`CandumpStats`], so neither stops the cycle.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A quantity name in a layout is not one this crate knows.
    #[error(
        "unknown quantity `{name}`: expected column-length-{{fl,fr,rl,rr}}, \
         column-pressure-{{fl,fr,rl,rr}}, advance-ram-stroke or custom-<number>"
    )]
    UnknownQuantity {
        /// The name as written.
        name: String,
    },

    /// A frame length impossible for its frame type.
    #[error(
        "frame {id}: length {length} is impossible for a {} frame \
         (classic: 0..=8; FD: 0..=8, 12, 16, 20, 24, 32, 48, 64)",
        if *fd { "CAN FD" } else { "classic CAN" }
    )]
    InvalidFrameLength {
        /// The frame's id.
        id: CanId,
        /// The declared length.
        length: u8,
        /// Whether the frame was declared CAN FD.
        fd: bool,
    },

    /// Two frame definitions share an id.
    #[error("frame {id} is defined twice; each id may appear once in a layout")]
    DuplicateFrame {
        /// The repeated id.
        id: CanId,
    },

    /// A signal refers to a frame that was not declared.
    #[error("frame {id} is not declared in the layout")]
    UndeclaredFrame {
        /// The missing id.
        id: CanId,
    },

    /// A signal's bit layout or scaling is unusable.
    #[error("frame {id}, signal {key}: {reason}")]
    InvalidSignal {
        /// The frame.
        id: CanId,
        /// The signal.
        key: SignalKey,
        /// What is wrong.
        reason: String,
    },

    /// A signal's unit does not fit its quantity (e.g. a length in bar).
    #[error("signal {key}: unit `{unit}` cannot be converted to {expected}")]
    UnitMismatch {
        /// The signal.
        key: SignalKey,
        /// The unit the definition gives.
        unit: Unit,
        /// The quantity's unit.
        expected: Unit,
    },

    /// A frame defines more signals than a [`SignalBuffer`] holds.
    #[error("frame {id} defines more than {max} signals")]
    TooManySignals {
        /// The frame.
        id: CanId,
        /// The limit ([`MAX_SIGNALS_PER_FRAME`]).
        max: usize,
    },

    /// One measurement is defined in two places.
    #[error("signal {key} is defined in frame {first} and again in frame {second}")]
    DuplicateSignal {
        /// The measurement.
        key: SignalKey,
        /// The frame of the first definition.
        first: CanId,
        /// The frame of the second.
        second: CanId,
    },

    /// A value could not be encoded into a frame.
    #[error("cannot encode {value}: {reason}")]
    EncodeValue {
        /// The physical value.
        value: f64,
        /// Why.
        reason: &'static str,
    },

    /// [`FrameMap::encode_frame`] got no value for one of the frame's signals.
    #[error("no value given for signal {key}")]
    MissingValue {
        /// The signal without a value.
        key: SignalKey,
    },

    /// The DBC text does not parse.
    #[error("DBC file does not parse: {source}")]
    DbcParse {
        /// The parser's error (with line and column).
        #[source]
        source: Box<can_dbc::DbcError>,
    },

    /// A DBC signal bound to a quantity has a unit this crate does not know.
    #[error(
        "DBC message {message}, signal {signal}: unknown unit `{unit}` \
         (known: um, mm, m, MPa, kPa, bar, deg)"
    )]
    DbcUnknownUnit {
        /// The message name.
        message: String,
        /// The signal name.
        signal: String,
        /// The unit string.
        unit: String,
    },

    /// A DBC signal matched a binding rule, but no support id could be found.
    #[error(
        "DBC message {message}, signal {signal}: no support id; put {{support}} in the \
         binding pattern or give the message a transmitter whose name ends in the node \
         number (e.g. SC042)"
    )]
    DbcNoSupport {
        /// The message name.
        message: String,
        /// The signal name.
        signal: String,
    },

    /// A DBC signal bound to a quantity is multiplexed, which the frame map
    /// does not support.
    #[error("DBC message {message}, signal {signal}: multiplexed signals are not supported")]
    DbcMultiplexed {
        /// The message name.
        message: String,
        /// The signal name.
        signal: String,
    },

    /// A DBC binding pattern is malformed.
    #[error("DBC binding pattern `{pattern}`: {reason}")]
    DbcBadPattern {
        /// The pattern.
        pattern: String,
        /// Why it is unusable.
        reason: &'static str,
    },

    /// The named CAN interface does not exist (`ENODEV`).
    #[error(
        "CAN interface `{interface}` not found (ENODEV): this kernel has no CAN support, \
         or the interface is not created/up yet (check `ip link show {interface}`); retrying \
         with back-off is appropriate"
    )]
    InterfaceMissing {
        /// The interface name.
        interface: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },

    /// The kernel refuses CAN sockets altogether (`EAFNOSUPPORT`/`EPROTONOSUPPORT`).
    #[error(
        "cannot open a CAN socket on `{interface}`: this kernel has no CAN support \
         (load the can and can_raw modules)"
    )]
    NoCanSupport {
        /// The interface name.
        interface: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },

    /// The interface went down (`ENETDOWN`) while in use.
    #[error("CAN interface `{interface}` is down (ENETDOWN); bring it up or wait for it")]
    InterfaceDown {
        /// The interface name.
        interface: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },

    /// Another socket operation failed.
    #[error("CAN interface `{interface}`: {operation} failed: {source}")]
    Socket {
        /// The interface name.
        interface: String,
        /// What was attempted.
        operation: &'static str,
        /// The OS error.
        #[source]
        source: io::Error,
    },

    /// A candump log could not be opened.
    #[error("cannot open candump log {}: {source}", path.display())]
    CandumpOpen {
        /// The path.
        path: PathBuf,
        /// The OS error.
        #[source]
        source: io::Error,
    },

    /// Reading (or rewinding) a candump log failed.
    #[error("reading candump log {name} failed: {source}")]
    CandumpRead {
        /// The log's name (path or label).
        name: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },

    /// A sink could not write a frame.
    #[error("writing a frame to {target} failed: {source}")]
    SinkWrite {
        /// The sink's target (interface or file).
        target: String,
        /// The OS error.
        #[source]
        source: io::Error,
    },

    /// A frame cannot be sent through this sink (e.g. an FD frame on a
    /// classic socket, an error frame).
    #[error("frame {id} cannot be sent to {target}: {reason}")]
    FrameNotSendable {
        /// The frame's id.
        id: CanId,
        /// The sink's target.
        target: String,
        /// Why.
        reason: &'static str,
    },
}

impl Error {
    /// `true` for errors that may go away by themselves (interface missing
    /// or down, CAN modules not loaded yet): retry with back-off.
    pub fn is_retryable(&self) -> bool {
        matches!(self, Self::InterfaceMissing { .. } | Self::NoCanSupport { .. } | Self::InterfaceDown { .. })
    }
}

impl From<can_dbc::DbcError> for Error {
    fn from(source: can_dbc::DbcError) -> Self {
        Self::DbcParse { source: Box::new(source) }
    }
}

#[cfg(test)]
mod tests {
    use shieldpose_shm_types::{DECODE_ERROR_SLOTS, DecodeErrorCode};

    use super::*;

    #[test]
    fn decode_error_kinds_match_the_shared_codes() {
        assert_eq!(DecodeErrorKind::ALL.len(), DecodeErrorCode::ALL.len());
        const { assert!(DecodeErrorKind::COUNT <= DECODE_ERROR_SLOTS) };
        for kind in DecodeErrorKind::ALL {
            let code = DecodeErrorCode::from_code(kind.code()).expect("a shared code");
            assert_eq!(code.name(), kind.name());
        }
    }

    #[test]
    fn interface_errors_are_retryable_and_name_the_interface() {
        let error =
            Error::InterfaceMissing { interface: "can0".into(), source: io::Error::from_raw_os_error(libc::ENODEV) };
        assert!(error.is_retryable());
        let text = error.to_string();
        assert!(text.contains("can0") && text.contains("ENODEV"), "{text}");
        assert!(!Error::DuplicateFrame { id: CanId::standard(1).unwrap() }.is_retryable());
    }
}
