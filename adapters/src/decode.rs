//! The frame map: CAN id -> signal decoders, built once at start-up and then
//! used for every frame without allocating.
//!
//! A [`FrameMapBuilder`] collects [`FrameSpec`]s and [`SignalSpec`]s (from
//! code, a TOML layout or a DBC file), validates them (bit ranges inside the
//! frame, units matching the quantity, no measurement defined twice) and
//! compiles them into a [`FrameMap`]: a sorted id table with each frame's
//! decoders stored contiguously. [`FrameMap::decode`] binary-searches the id
//! and writes the signals into a caller-owned [`SignalBuffer`].
//!
//! # Bit numbering
//!
//! As in DBC files: for [`ByteOrder::LittleEndian`] (Intel, `@1`) the start
//! bit is the signal's least significant bit, numbered `byte * 8 + bit`
//! with bit 0 the byte's LSB, and the signal runs towards higher bits. For
//! [`ByteOrder::BigEndian`] (Motorola, `@0`) the start bit is the signal's
//! *most* significant bit in the same numbering, and the signal runs towards
//! the LSB of that byte and then into the next byte.
//!
//! # Scaling and range
//!
//! `physical = raw * factor + offset` in the definition's unit; a value is
//! good when `min <= physical <= max` (within a millionth of one raw step,
//! to absorb the rounding of `raw * factor`) and is then converted to the
//! quantity's canonical unit (mm, MPa). Anything else is delivered as
//! [`Reading::OutOfRange`], never as a value.

use std::collections::BTreeMap;
use std::fmt;

use crate::Error;
use crate::frame::{CanFrame, CanId, FD_MAX_LEN, FrameKind, is_valid_fd_len};
use crate::signal::{Quantity, Reading, Signal, SignalKey, SupportId, Unit};

/// Most signals one frame may carry (the capacity of [`SignalBuffer`]).
/// 64 covers a 64-byte CAN FD frame of byte-wide signals.
pub const MAX_SIGNALS_PER_FRAME: usize = 64;

/// Bit order of a signal in the frame (see the module docs for numbering).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ByteOrder {
    /// Intel (DBC `@1`): start bit is the LSB.
    LittleEndian,
    /// Motorola (DBC `@0`): start bit is the MSB.
    BigEndian,
}

/// How a signal's raw bits are interpreted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ValueType {
    /// Unsigned integer.
    Unsigned,
    /// Two's complement signed integer.
    Signed,
    /// IEEE 754 single precision (bit length must be 32).
    Float32,
    /// IEEE 754 double precision (bit length must be 64).
    Float64,
}

/// Where a signal sits in its frame and how raw bits become a physical value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalLayout {
    /// Start bit (see the module docs for its meaning per byte order).
    pub start_bit: u16,
    /// Width in bits, 1..=64.
    pub bit_length: u8,
    /// Bit order.
    pub byte_order: ByteOrder,
    /// Raw value interpretation.
    pub value_type: ValueType,
    /// Scale: `physical = raw * factor + offset`. Must be finite and non-zero.
    pub factor: f64,
    /// Offset, finite.
    pub offset: f64,
    /// Smallest good physical value (in `unit`); `-inf` for no bound.
    pub min: f64,
    /// Largest good physical value (in `unit`); `+inf` for no bound.
    pub max: f64,
    /// Unit of the physical value.
    pub unit: Unit,
}

/// One signal of one frame: which measurement, and its layout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalSpec {
    /// The measurement.
    pub key: SignalKey,
    /// Bits and scaling.
    pub layout: SignalLayout,
}

/// One frame of the map.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct FrameSpec {
    /// The frame's id.
    pub id: CanId,
    /// `true` when the frame is sent as CAN FD; a classic frame with this id
    /// is then rejected ([`DecodeErrorKind::FdMismatch`]), and vice versa.
    pub fd: bool,
    /// Required data length in bytes; any other length is rejected
    /// ([`DecodeErrorKind::WrongLength`]).
    pub length: u8,
}

/// Why a frame yielded no (or not only good) signals. Codes match
/// `shieldpose_shm_types::DecodeErrorCode`, so counters index the shared
/// statistics array directly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum DecodeErrorKind {
    /// The id is not in the frame map.
    UnknownId = 0,
    /// The data length differs from the map's required length.
    WrongLength = 1,
    /// At least one signal was outside its range; that signal is delivered
    /// as [`Reading::OutOfRange`] (the others are good).
    OutOfRange = 2,
    /// A classic frame for an FD id, or an FD frame for a classic id.
    FdMismatch = 3,
    /// An error frame (bus error report).
    ErrorFrame = 4,
    /// A remote transmission request (carries no data).
    RemoteFrame = 5,
}

impl DecodeErrorKind {
    /// Number of kinds (the length of [`DecodeCounters::rejected`]).
    pub const COUNT: usize = 6;

    /// Every kind in code order.
    pub const ALL: [Self; Self::COUNT] =
        [Self::UnknownId, Self::WrongLength, Self::OutOfRange, Self::FdMismatch, Self::ErrorFrame, Self::RemoteFrame];

    /// The integer code (shared with `shieldpose_shm_types::DecodeErrorCode`).
    pub const fn code(self) -> u8 {
        self as u8
    }

    /// A short stable name (the same as the shm code's name).
    pub const fn name(self) -> &'static str {
        match self {
            Self::UnknownId => "unknown_id",
            Self::WrongLength => "wrong_length",
            Self::OutOfRange => "out_of_range",
            Self::FdMismatch => "fd_mismatch",
            Self::ErrorFrame => "error_frame",
            Self::RemoteFrame => "remote_frame",
        }
    }
}

impl fmt::Display for DecodeErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::UnknownId => "frame id not in the frame map",
            Self::WrongLength => "frame length differs from the frame map",
            Self::OutOfRange => "signal value outside its declared range",
            Self::FdMismatch => "CAN FD / classic frame type differs from the frame map",
            Self::ErrorFrame => "CAN error frame",
            Self::RemoteFrame => "remote transmission request frame",
        })
    }
}

/// Fixed-capacity output of [`FrameMap::decode`]; allocate once, reuse for
/// every frame.
#[derive(Debug, Clone)]
pub struct SignalBuffer {
    signals: [Signal; MAX_SIGNALS_PER_FRAME],
    len: usize,
}

impl SignalBuffer {
    /// An empty buffer.
    pub const fn new() -> Self {
        Self { signals: [Signal::EMPTY; MAX_SIGNALS_PER_FRAME], len: 0 }
    }

    /// The signals of the last decoded frame.
    pub fn as_slice(&self) -> &[Signal] {
        &self.signals[..self.len]
    }
}

impl Default for SignalBuffer {
    fn default() -> Self {
        Self::new()
    }
}

/// The signals of one accepted frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decoded<'a> {
    /// Every signal the map defines for the frame (good or out of range).
    pub signals: &'a [Signal],
    /// How many of them are [`Reading::OutOfRange`].
    pub out_of_range: usize,
}

impl Decoded<'_> {
    /// `Err(OutOfRange)` when any signal was out of range, else `Ok`.
    pub const fn status(&self) -> Result<(), DecodeErrorKind> {
        if self.out_of_range == 0 { Ok(()) } else { Err(DecodeErrorKind::OutOfRange) }
    }
}

/// Frame counters by outcome. Each frame counts once: as good, or under the
/// first kind that applies (a frame with out-of-range signals counts once as
/// [`DecodeErrorKind::OutOfRange`], however many signals were bad).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DecodeCounters {
    /// Frames whose every signal was good.
    pub good_frames: u64,
    /// Rejected or degraded frames, indexed by [`DecodeErrorKind::code`].
    pub rejected: [u64; DecodeErrorKind::COUNT],
    /// The id of the most recent frame with an unknown id.
    pub last_unknown_id: Option<CanId>,
}

impl DecodeCounters {
    /// Counts one frame's outcome. Inline: it runs once per frame, from other crates too.
    #[inline]
    pub fn record(&mut self, id: CanId, outcome: Result<(), DecodeErrorKind>) {
        match outcome {
            Ok(()) => self.good_frames += 1,
            Err(kind) => {
                self.rejected[usize::from(kind.code())] += 1;
                if kind == DecodeErrorKind::UnknownId {
                    self.last_unknown_id = Some(id);
                }
            }
        }
    }

    /// Frames counted under `kind`.
    pub const fn count(&self, kind: DecodeErrorKind) -> u64 {
        self.rejected[kind as usize]
    }

    /// Frames counted under any error kind.
    pub fn total_rejected(&self) -> u64 {
        self.rejected.iter().sum()
    }
}

/// Bytes and shift of a signal's bits inside the data.
#[derive(Debug, Clone, Copy)]
struct BitSpan {
    first_byte: usize,
    last_byte: usize,
    shift: u32,
}

impl SignalLayout {
    /// Where the bits are; `None` if a bit would lie beyond `frame_len`
    /// bytes (or before bit 0 for a big-endian signal).
    fn span(&self, frame_len: usize) -> Option<BitSpan> {
        let start = usize::from(self.start_bit);
        let length = usize::from(self.bit_length);
        if length == 0 {
            return None;
        }
        let span = match self.byte_order {
            ByteOrder::LittleEndian => {
                let end = start + length - 1;
                BitSpan {
                    first_byte: start / 8,
                    last_byte: end / 8,
                    // `start % 8` is below 8.
                    shift: (start % 8) as u32,
                }
            }
            ByteOrder::BigEndian => {
                // Linear big-endian numbering: bit 0 is byte 0's MSB.
                let msb = (start / 8) * 8 + (7 - start % 8);
                let lsb = msb + length - 1;
                BitSpan {
                    first_byte: msb / 8,
                    last_byte: lsb / 8,
                    // Below 8 as well: distance from `lsb` to its byte's end.
                    shift: ((lsb / 8 + 1) * 8 - 1 - lsb) as u32,
                }
            }
        };
        (span.last_byte < frame_len).then_some(span)
    }

    /// Mask of `bit_length` low bits.
    fn mask(&self) -> u128 {
        (1_u128 << self.bit_length) - 1
    }

    /// Checks the layout against its frame's length; the reason on failure.
    fn validate(&self, frame_len: usize) -> Result<(), String> {
        if !(1..=64).contains(&self.bit_length) {
            return Err(format!("bit length {} is not 1..=64", self.bit_length));
        }
        match (self.value_type, self.bit_length) {
            (ValueType::Float32, 32) | (ValueType::Float64, 64) => {}
            (ValueType::Float32 | ValueType::Float64, bits) => {
                return Err(format!("an IEEE float signal needs 32 or 64 bits, not {bits}"));
            }
            _ => {}
        }
        if !self.factor.is_finite() || self.factor == 0.0 {
            return Err(format!("factor {} must be finite and non-zero", self.factor));
        }
        if !self.offset.is_finite() {
            return Err(format!("offset {} must be finite", self.offset));
        }
        if self.min.is_nan() || self.max.is_nan() || self.min > self.max {
            return Err(format!("range {}..={} is empty or not a number", self.min, self.max));
        }
        if self.span(frame_len).is_none() {
            return Err(format!(
                "bits (start {}, length {}, {:?}) do not fit in {frame_len} bytes",
                self.start_bit, self.bit_length, self.byte_order
            ));
        }
        Ok(())
    }

    /// The raw bits of the signal in `data` (unsigned, right-aligned).
    ///
    /// `data` must be long enough (validated at build time; shorter data
    /// reads as zero bits rather than panicking).
    pub fn raw_bits(&self, data: &[u8]) -> u64 {
        let Some(span) = self.span(data.len()) else {
            return 0;
        };
        let bytes = &data[span.first_byte..=span.last_byte];
        // At most 9 bytes (64 bits starting mid-byte), so a u128 holds them: copy them into a
        // zeroed 16-byte word, low-aligned for Intel and high-aligned for Motorola order.
        let mut word = [0_u8; 16];
        let window = match self.byte_order {
            ByteOrder::LittleEndian => {
                word[..bytes.len()].copy_from_slice(bytes);
                u128::from_le_bytes(word)
            }
            ByteOrder::BigEndian => {
                word[16 - bytes.len()..].copy_from_slice(bytes);
                u128::from_be_bytes(word)
            }
        };
        // The mask keeps at most 64 bits, so the cast is lossless.
        ((window >> span.shift) & self.mask()) as u64
    }

    /// The physical value (in [`Self::unit`], unchecked against the range).
    pub fn physical(&self, data: &[u8]) -> f64 {
        self.physical_from_raw(self.raw_bits(data))
    }

    /// The physical value of the raw bits `raw` (right-aligned, [`Self::raw_bits`]).
    #[inline]
    pub fn physical_from_raw(&self, raw: u64) -> f64 {
        let value = match self.value_type {
            // Below 64 bits the raw value fits an i64, whose conversion is one instruction on
            // x86-64 (u64 -> f64 is a branchy sequence); both round the same integer alike.
            ValueType::Unsigned if self.bit_length < 64 => raw as i64 as f64,
            ValueType::Unsigned => raw as f64,
            ValueType::Signed => {
                let unused = 64 - u32::from(self.bit_length);
                // Sign-extend: move the sign bit to bit 63, shift back arithmetically.
                (((raw << unused) as i64) >> unused) as f64
            }
            // `raw` holds exactly 32 bits for Float32 (validated).
            ValueType::Float32 => f64::from(f32::from_bits(raw as u32)),
            ValueType::Float64 => f64::from_bits(raw),
        };
        value * self.factor + self.offset
    }

    /// `true` when `physical` lies in `min..=max` (see the module docs for
    /// the tolerance); `false` for NaN.
    pub fn in_range(&self, physical: f64) -> bool {
        let (low, high) = self.good_bounds();
        physical >= low && physical <= high
    }

    /// The bounds [`Self::in_range`] compares with: `min` and `max` widened by the tolerance.
    fn good_bounds(&self) -> (f64, f64) {
        let tolerance = match self.value_type {
            ValueType::Unsigned | ValueType::Signed => self.factor.abs() * 1e-6,
            ValueType::Float32 | ValueType::Float64 => 0.0,
        };
        (self.min - tolerance, self.max + tolerance)
    }

    /// Writes `physical` (in [`Self::unit`]) into `data`, rounding to the
    /// nearest raw step; other bits of `data` are kept. For simulators,
    /// tests and sinks; errors when the value does not fit the bit width or
    /// `data` is too short.
    pub fn encode(&self, physical: f64, data: &mut [u8]) -> Result<(), Error> {
        let span = self
            .span(data.len())
            .ok_or(Error::EncodeValue { value: physical, reason: "the frame is too short for the signal" })?;
        let scaled = (physical - self.offset) / self.factor;
        let bits = u32::from(self.bit_length);
        let raw: u64 = match self.value_type {
            ValueType::Unsigned => {
                let rounded = scaled.round();
                let max = if bits == 64 { u64::MAX as f64 } else { ((1_u64 << bits) - 1) as f64 };
                if !(0.0..=max).contains(&rounded) {
                    return Err(Error::EncodeValue {
                        value: physical,
                        reason: "the raw value does not fit the unsigned bit width",
                    });
                }
                rounded as u64
            }
            ValueType::Signed => {
                let rounded = scaled.round();
                let half = 2_f64.powi(bits as i32 - 1);
                if !(rounded >= -half && rounded < half) {
                    return Err(Error::EncodeValue {
                        value: physical,
                        reason: "the raw value does not fit the signed bit width",
                    });
                }
                // Two's complement, truncated to the signal's width below.
                (rounded as i64) as u64
            }
            ValueType::Float32 => u64::from((scaled as f32).to_bits()),
            ValueType::Float64 => scaled.to_bits(),
        };
        let mask = self.mask();
        let field = (u128::from(raw) & mask) << span.shift;
        let bytes = &mut data[span.first_byte..=span.last_byte];
        let count = bytes.len();
        for (index, byte) in bytes.iter_mut().enumerate() {
            // Byte significance within the window, 0 = least significant.
            let significance = match self.byte_order {
                ByteOrder::LittleEndian => index,
                ByteOrder::BigEndian => count - 1 - index,
            };
            let shift = significance * 8;
            let byte_mask = ((mask << span.shift) >> shift) as u8;
            let byte_bits = (field >> shift) as u8;
            *byte = (*byte & !byte_mask) | (byte_bits & byte_mask);
        }
        Ok(())
    }
}

/// A compiled signal's layout (for the map's queries and encoding); how it is decoded is its
/// [`Decoder`], at the same index of `FrameMap::decoders`.
#[derive(Debug, Clone, Copy)]
struct CompiledSignal {
    key: SignalKey,
    layout: SignalLayout,
}

/// What decoding one signal reads and delivers, worked out once at build time and kept apart from
/// the layout so the per-frame loop walks a dense array of only these.
#[derive(Debug, Clone, Copy)]
struct Decoder {
    /// The signal's measurement.
    key: SignalKey,
    /// The unit of its output value.
    output_unit: Unit,
    /// Where the signal's bits sit in the frame's zero-padded 64-byte data.
    window: Window,
    /// How the raw bits become a number.
    conversion: Conversion,
    /// `layout.mask()` as a u64 (the bit length is at most 64).
    mask: u64,
    /// For [`Conversion::Integer`]: the sign bit of a signed signal (`1 << (bits - 1)`), 0 for an
    /// unsigned one; `(raw ^ sign) - sign` sign-extends the right-aligned raw bits.
    sign: u64,
    /// `layout.factor` and `layout.offset`.
    factor: f64,
    offset: f64,
    /// `layout.good_bounds()`: the per-frame range check is two comparisons.
    good_min: f64,
    good_max: f64,
    /// Factor from the layout's unit to the output unit.
    to_output: f64,
}

impl Decoder {
    /// The unscaled number of the signal in `data`: [`SignalLayout::physical_from_raw`] before
    /// `* factor + offset`, for any window and conversion.
    #[inline]
    fn number(&self, data: &[u8; FD_MAX_LEN]) -> f64 {
        let raw = self.window.read(data, self.mask);
        match self.conversion {
            Conversion::Integer => integer(raw, self.sign),
            Conversion::Unsigned64 => raw as f64,
            // `raw` holds exactly 32 bits for Float32 (validated).
            Conversion::Float32 => f64::from(f32::from_bits(raw as u32)),
            Conversion::Float64 => f64::from_bits(raw),
        }
    }

    /// [`Self::number`] for a signal of a [`Plan::Narrow`] frame (an 8-byte window, an
    /// [`Conversion::Integer`]), whose byte order is `BIG_ENDIAN`: the same read and conversion
    /// without deciding them per signal.
    #[inline]
    fn narrow_integer<const BIG_ENDIAN: bool>(&self, data: &[u8; FD_MAX_LEN]) -> f64 {
        let start = usize::from(self.window.start);
        let mut word = [0_u8; 8];
        word.copy_from_slice(&data[start..start + 8]);
        let value = if BIG_ENDIAN { u64::from_be_bytes(word) } else { u64::from_le_bytes(word) };
        // A narrow window: `shift + bit length <= 64`, so the shift is below 64.
        integer((value >> self.window.shift) & self.mask, self.sign)
    }

    /// `number * factor + offset`, range-checked and converted to the output unit: the reading
    /// of the signal (the operations of `physical_from_raw`, `in_range` and the unit
    /// conversion, in that order, so the values are the same to the bit).
    #[inline]
    fn reading(&self, number: f64) -> Reading {
        let physical = number * self.factor + self.offset;
        if physical >= self.good_min && physical <= self.good_max {
            Reading::Value(physical * self.to_output)
        } else {
            Reading::OutOfRange { physical }
        }
    }
}

/// The value of right-aligned raw integer bits with sign bit `sign` (0 for unsigned, which
/// then has at most 63 bits): sign-extended to an i64 (`(raw ^ sign) - sign`), converted to f64.
/// The i64 conversion is one instruction on x86-64, a u64 one a branchy sequence; for raw values
/// below 2^63 both give the same correctly rounded f64.
#[inline]
fn integer(raw: u64, sign: u64) -> f64 {
    (raw ^ sign).wrapping_sub(sign) as i64 as f64
}

/// [`SignalLayout::physical_from_raw`]'s raw-to-number step with its choice made at build time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Conversion {
    /// A signed integer of any width, or an unsigned one below 64 bits ([`integer`] with
    /// [`Decoder::sign`]).
    Integer,
    /// A 64-bit unsigned integer (may exceed `i64::MAX`).
    Unsigned64,
    /// IEEE single precision.
    Float32,
    /// IEEE double precision.
    Float64,
}

impl Conversion {
    /// The conversion of `layout` and its sign bit for [`integer`] (validated: 1..=64 bits,
    /// floats 32 or 64 bits).
    fn of(layout: &SignalLayout) -> (Self, u64) {
        match layout.value_type {
            ValueType::Unsigned if layout.bit_length == 64 => (Self::Unsigned64, 0),
            ValueType::Unsigned => (Self::Integer, 0),
            ValueType::Signed => (Self::Integer, 1 << (layout.bit_length - 1)),
            ValueType::Float32 => (Self::Float32, 0),
            ValueType::Float64 => (Self::Float64, 0),
        }
    }
}

/// A signal's bits as a fixed 8- or 16-byte read of the zero-padded frame data (no per-frame span
/// arithmetic or variable-length copy): bytes `start..start + 8` as a u64 when the signal and its
/// shift fit in 64 bits (every classic-frame signal does), else bytes `start..start + 16` as a
/// u128, in the layout's byte order, shifted right by `shift`.
#[derive(Debug, Clone, Copy)]
struct Window {
    start: u8,
    big_endian: bool,
    /// The 8-byte read suffices.
    narrow: bool,
    shift: u32,
}

impl Window {
    /// The window of `layout` (validated against its frame, so its span lies in 64 bytes).
    fn of(layout: &SignalLayout) -> Self {
        // The span ignoring the frame length (validated at build).
        let span = layout.span(FD_MAX_LEN).unwrap_or(BitSpan { first_byte: 0, last_byte: 0, shift: 0 });
        let bits = u32::from(layout.bit_length);
        let place = |width: usize| match layout.byte_order {
            ByteOrder::LittleEndian => {
                // Start at the first byte; bytes after the span are masked off. Near the end of
                // the 64 bytes the window starts earlier and the shift grows accordingly.
                let start = span.first_byte.min(FD_MAX_LEN - width);
                (start, span.shift + 8 * (span.first_byte - start) as u32)
            }
            ByteOrder::BigEndian => {
                // End at the last byte (its bits are the low ones); near the start the window
                // ends later and the bytes after the span are shifted out.
                let end = span.last_byte.max(width - 1);
                (end + 1 - width, span.shift + 8 * (end - span.last_byte) as u32)
            }
        };
        let big_endian = layout.byte_order == ByteOrder::BigEndian;
        let (start, shift) = place(8);
        if shift + bits <= 64 {
            return Window { start: start as u8, big_endian, narrow: true, shift };
        }
        let (start, shift) = place(16);
        Window { start: start as u8, big_endian, narrow: false, shift }
    }

    /// The signal's bits in `data`, right-aligned and masked with `mask` (the bit length's).
    #[inline]
    fn read(&self, data: &[u8; FD_MAX_LEN], mask: u64) -> u64 {
        let start = usize::from(self.start);
        if self.narrow {
            let mut word = [0_u8; 8];
            word.copy_from_slice(&data[start..start + 8]);
            let value = if self.big_endian { u64::from_be_bytes(word) } else { u64::from_le_bytes(word) };
            // `shift + bit length <= 64`, so the shift is below 64.
            (value >> self.shift) & mask
        } else {
            let mut word = [0_u8; 16];
            word.copy_from_slice(&data[start..start + 16]);
            let value = if self.big_endian { u128::from_be_bytes(word) } else { u128::from_le_bytes(word) };
            // The mask keeps at most 64 bits, so the truncation loses only bits it clears.
            ((value >> self.shift) as u64) & mask
        }
    }
}

/// A compiled frame: its spec and its signals' slice in `FrameMap::signals` (and `decoders`).
#[derive(Debug, Clone, Copy)]
struct FrameEntry {
    spec: FrameSpec,
    /// The kind a frame with this id must have ([`FrameKind::Fd`] or [`FrameKind::Classic`]), so
    /// the accepted case is one comparison of kind and one of length.
    kind: FrameKind,
    /// How the frame's signals are decoded.
    plan: Plan,
    first_signal: usize,
    signal_count: usize,
}

/// How a frame's signals are decoded, chosen at build time from its signals' decoders.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Plan {
    /// Every signal is an integer (signed, or unsigned below 64 bits) in an 8-byte window of this
    /// byte order (`true`: big-endian), as most CAN signals are: decoded by
    /// [`Decoder::narrow_integer`], with no per-signal choice of read or conversion.
    Narrow { big_endian: bool },
    /// Anything else (floats, 64-bit unsigned, wide windows, mixed byte orders): decoded by
    /// [`Decoder::number`].
    General,
}

impl Plan {
    /// The plan of a frame whose signals have `decoders`.
    fn of(decoders: &[Decoder]) -> Self {
        let narrow_integer = |d: &Decoder| d.window.narrow && d.conversion == Conversion::Integer;
        match decoders.first() {
            Some(first)
                if decoders.iter().all(|d| narrow_integer(d) && d.window.big_endian == first.window.big_endian) =>
            {
                Plan::Narrow { big_endian: first.window.big_endian }
            }
            _ => Plan::General,
        }
    }
}

/// Collects frame and signal definitions and compiles them into a [`FrameMap`].
#[derive(Debug, Clone, Default)]
pub struct FrameMapBuilder {
    frames: BTreeMap<CanId, (FrameSpec, Vec<SignalSpec>)>,
}

impl FrameMapBuilder {
    /// An empty builder.
    pub fn new() -> Self {
        Self::default()
    }

    /// Declares a frame. Errors if the id is already declared or the length
    /// is impossible for the frame type.
    pub fn frame(&mut self, spec: FrameSpec) -> Result<(), Error> {
        let length = usize::from(spec.length);
        let possible = if spec.fd { is_valid_fd_len(length) } else { length <= 8 };
        if !possible {
            return Err(Error::InvalidFrameLength { id: spec.id, length: spec.length, fd: spec.fd });
        }
        if self.frames.contains_key(&spec.id) {
            return Err(Error::DuplicateFrame { id: spec.id });
        }
        self.frames.insert(spec.id, (spec, Vec::new()));
        Ok(())
    }

    /// Adds a signal to the declared frame `id`, validating its layout
    /// against the frame's length and its unit against its quantity.
    pub fn signal(&mut self, id: CanId, spec: SignalSpec) -> Result<(), Error> {
        let (frame, signals) = self.frames.get_mut(&id).ok_or(Error::UndeclaredFrame { id })?;
        spec.layout.validate(usize::from(frame.length)).map_err(|reason| Error::InvalidSignal {
            id,
            key: spec.key,
            reason,
        })?;
        if let Some(canonical) = spec.key.quantity.canonical_unit()
            && spec.layout.unit.factor_to(canonical).is_none()
        {
            return Err(Error::UnitMismatch { key: spec.key, unit: spec.layout.unit, expected: canonical });
        }
        if signals.len() == MAX_SIGNALS_PER_FRAME {
            return Err(Error::TooManySignals { id, max: MAX_SIGNALS_PER_FRAME });
        }
        signals.push(spec);
        Ok(())
    }

    /// Number of frames declared so far.
    pub fn frame_count(&self) -> usize {
        self.frames.len()
    }

    /// Compiles the map. Errors if one measurement is defined twice.
    pub fn build(self) -> Result<FrameMap, Error> {
        let mut seen: BTreeMap<SignalKey, CanId> = BTreeMap::new();
        let mut entries = Vec::with_capacity(self.frames.len());
        let mut ids = Vec::with_capacity(self.frames.len());
        let mut compiled = Vec::new();
        let mut decoders = Vec::new();
        // BTreeMap iteration is in id order, which the lookup's binary search needs.
        for (id, (spec, signals)) in self.frames {
            let first_signal = compiled.len();
            for signal in &signals {
                if let Some(first) = seen.insert(signal.key, id) {
                    return Err(Error::DuplicateSignal { key: signal.key, first, second: id });
                }
                let layout = signal.layout;
                let output_unit = signal.key.quantity.canonical_unit().unwrap_or(layout.unit);
                compiled.push(CompiledSignal { key: signal.key, layout });
                let (good_min, good_max) = layout.good_bounds();
                let (conversion, sign) = Conversion::of(&layout);
                decoders.push(Decoder {
                    key: signal.key,
                    output_unit,
                    window: Window::of(&layout),
                    conversion,
                    // Validated: 1..=64 bits, so the mask fits in a u64.
                    mask: layout.mask() as u64,
                    sign,
                    factor: layout.factor,
                    offset: layout.offset,
                    good_min,
                    good_max,
                    // Checked in `signal()`: the units share a dimension.
                    to_output: layout.unit.factor_to(output_unit).unwrap_or(1.0),
                });
            }
            ids.push(id);
            let kind = if spec.fd { FrameKind::Fd } else { FrameKind::Classic };
            let plan = Plan::of(&decoders[first_signal..]);
            entries.push(FrameEntry { spec, kind, plan, first_signal, signal_count: signals.len() });
        }
        let mut standard = Box::new([0_u16; STANDARD_IDS]);
        for (index, id) in ids.iter().enumerate() {
            if !id.is_extended() {
                // At most 2048 standard ids exist, so the index fits a u16.
                standard[id.number() as usize] = (index + 1) as u16;
            }
        }
        Ok(FrameMap { ids, entries, signals: compiled, decoders, standard })
    }
}

/// The compiled decode table. Immutable; [`Self::decode`] allocates nothing.
#[derive(Debug, Clone)]
pub struct FrameMap {
    /// Sorted ids, parallel to `entries` (kept apart so the search touches
    /// only 4 bytes per frame).
    ids: Vec<CanId>,
    entries: Vec<FrameEntry>,
    signals: Vec<CompiledSignal>,
    /// Parallel to `signals`: what the per-frame decode reads.
    decoders: Vec<Decoder>,
    /// Direct index (entry + 1, 0 = unmapped) of every 11-bit id: standard frames, the common
    /// case on a face, are found without a search.
    standard: Box<[u16; STANDARD_IDS]>,
}

/// Number of 11-bit ids (the length of [`FrameMap`]'s direct index).
const STANDARD_IDS: usize = 2048;

impl FrameMap {
    /// Decodes one frame into `out` (cleared first).
    ///
    /// `Err` when the frame yields no signals: an error or remote frame, an
    /// unknown id, an FD/classic mismatch or a wrong length. `Ok` otherwise,
    /// with every signal of the frame; out-of-range ones carry
    /// [`Reading::OutOfRange`] and are counted in [`Decoded::out_of_range`].
    pub fn decode<'a>(&self, frame: &CanFrame, out: &'a mut SignalBuffer) -> Result<Decoded<'a>, DecodeErrorKind> {
        out.len = 0;
        let mut len = 0;
        let out_of_range = self.decode_each(frame, |signal| {
            // `signal()` caps a frame at the buffer's capacity, so every signal finds a place.
            if let Some(place) = out.signals.get_mut(len) {
                *place = signal;
                len += 1;
            }
        })?;
        out.len = len;
        Ok(Decoded { signals: &out.signals[..out.len], out_of_range })
    }

    /// [`Self::decode`] without the buffer: hands each signal of the frame, in definition order,
    /// to `each` as it is decoded, and returns how many were [`Reading::OutOfRange`]. The same
    /// rejections as [`Self::decode`] (and then `each` is not called).
    ///
    /// Why: a consumer that acts on each signal at once (the daemon's engine) saves writing the
    /// signals into a buffer and reading them back, for every frame.
    #[inline]
    pub fn decode_each(&self, frame: &CanFrame, mut each: impl FnMut(Signal)) -> Result<usize, DecodeErrorKind> {
        self.decode_indexed(frame, |_, signal| each(signal))
    }

    /// [`Self::decode_each`], handing `each` also the signal's index: its position in
    /// [`Self::signals`] (0..[`Self::signal_count`], fixed when the map is built).
    ///
    /// Why: a consumer can work out per signal index, once, where the signal's value goes (the
    /// daemon's engine: which support's which input), and then store each decoded signal with an
    /// indexed write instead of looking its key up for every frame.
    #[inline]
    pub fn decode_indexed(
        &self,
        frame: &CanFrame,
        mut each: impl FnMut(usize, Signal),
    ) -> Result<usize, DecodeErrorKind> {
        let Some(entry) = self.entry(frame.id()) else { return Err(Self::unmapped(frame)) };
        // One comparison each for the accepted case; `rejection` tells the reasons apart.
        if frame.kind() != entry.kind || frame.len() != usize::from(entry.spec.length) {
            return Err(Self::rejection(frame, entry));
        }
        let data = frame.padded_data();
        let first = entry.first_signal;
        let signals = (first..).zip(&self.decoders[first..first + entry.signal_count]);
        // The length matched the spec, against which every layout was validated: each window
        // lies in the data, and the padding after the frame's bytes is zero.
        let mut out_of_range = 0;
        let mut deliver = |index: usize, decoder: &Decoder, number: f64| {
            let reading = decoder.reading(number);
            out_of_range += usize::from(matches!(reading, Reading::OutOfRange { .. }));
            each(index, Signal { key: decoder.key, unit: decoder.output_unit, reading });
        };
        match entry.plan {
            Plan::Narrow { big_endian: false } => {
                for (index, decoder) in signals {
                    deliver(index, decoder, decoder.narrow_integer::<false>(data));
                }
            }
            Plan::Narrow { big_endian: true } => {
                for (index, decoder) in signals {
                    deliver(index, decoder, decoder.narrow_integer::<true>(data));
                }
            }
            Plan::General => {
                for (index, decoder) in signals {
                    deliver(index, decoder, decoder.number(data));
                }
            }
        }
        Ok(out_of_range)
    }

    /// Why a frame whose id is not in the map yields nothing: an error or remote frame is
    /// reported as such whatever its id, any other as an unknown id.
    #[cold]
    fn unmapped(frame: &CanFrame) -> DecodeErrorKind {
        match frame.kind() {
            FrameKind::Error => DecodeErrorKind::ErrorFrame,
            FrameKind::Remote => DecodeErrorKind::RemoteFrame,
            FrameKind::Classic | FrameKind::Fd => DecodeErrorKind::UnknownId,
        }
    }

    /// Why a frame with a mapped id but the wrong kind or length is rejected, in the order the
    /// reasons are checked: error frame, remote frame, FD/classic mismatch, wrong length.
    #[cold]
    fn rejection(frame: &CanFrame, entry: &FrameEntry) -> DecodeErrorKind {
        match frame.kind() {
            FrameKind::Error => DecodeErrorKind::ErrorFrame,
            FrameKind::Remote => DecodeErrorKind::RemoteFrame,
            kind if kind != entry.kind => DecodeErrorKind::FdMismatch,
            _ => DecodeErrorKind::WrongLength,
        }
    }

    /// [`Self::decode`], and counts the outcome in `counters`.
    pub fn decode_counted<'a>(
        &self,
        frame: &CanFrame,
        out: &'a mut SignalBuffer,
        counters: &mut DecodeCounters,
    ) -> Result<Decoded<'a>, DecodeErrorKind> {
        let outcome = self.decode(frame, out);
        let status = match &outcome {
            Ok(decoded) => decoded.status(),
            Err(kind) => Err(*kind),
        };
        counters.record(frame.id(), status);
        outcome
    }

    /// The entry of `id`. Inline: it runs once per frame, and out of line its call and
    /// return cost about as much as the direct-table lookup of a standard id.
    #[inline]
    fn entry(&self, id: CanId) -> Option<&FrameEntry> {
        if !id.is_extended() {
            // A standard id's number is below 2048: the mask only lets the compiler see that.
            let slot = self.standard[id.number() as usize & (STANDARD_IDS - 1)];
            return (slot != 0).then(|| &self.entries[usize::from(slot - 1)]);
        }
        self.ids.binary_search(&id).ok().and_then(|index| self.entries.get(index))
    }

    /// The spec of frame `id`, if mapped.
    pub fn frame(&self, id: CanId) -> Option<FrameSpec> {
        self.entry(id).map(|entry| entry.spec)
    }

    /// Number of frames.
    pub fn frame_count(&self) -> usize {
        self.entries.len()
    }

    /// Number of signals over all frames.
    pub fn signal_count(&self) -> usize {
        self.signals.len()
    }

    /// Every frame spec, in id order.
    pub fn frames(&self) -> impl Iterator<Item = FrameSpec> + '_ {
        self.entries.iter().map(|entry| entry.spec)
    }

    /// The signals of frame `id` (empty if unmapped), in definition order.
    pub fn signals_of(&self, id: CanId) -> impl Iterator<Item = SignalSpec> + '_ {
        let range = self.entry(id).map_or(0..0, |entry| entry.first_signal..entry.first_signal + entry.signal_count);
        self.signals[range].iter().map(|signal| SignalSpec { key: signal.key, layout: signal.layout })
    }

    /// Every (frame id, signal), in id order; the n-th is the signal of index n in
    /// [`Self::decode_indexed`].
    pub fn signals(&self) -> impl Iterator<Item = (CanId, SignalSpec)> + '_ {
        self.entries.iter().flat_map(move |entry| {
            self.signals[entry.first_signal..entry.first_signal + entry.signal_count]
                .iter()
                .map(move |signal| (entry.spec.id, SignalSpec { key: signal.key, layout: signal.layout }))
        })
    }

    /// The frame and layout that carry `key` (linear search; for start-up).
    pub fn find_signal(&self, key: SignalKey) -> Option<(CanId, SignalSpec)> {
        self.signals().find(|(_, spec)| spec.key == key)
    }

    /// The supports any signal belongs to, ascending, without repeats.
    pub fn supports(&self) -> Vec<SupportId> {
        let mut supports: Vec<SupportId> = self.signals.iter().map(|s| s.key.support).collect();
        supports.sort_unstable();
        supports.dedup();
        supports
    }

    /// The quantities mapped for `support`, in frame id order.
    pub fn quantities_of(&self, support: SupportId) -> Vec<Quantity> {
        self.signals.iter().filter(|signal| signal.key.support == support).map(|signal| signal.key.quantity).collect()
    }

    /// Builds frame `id` from physical values (in each signal's definition
    /// unit) given by `value_of`; for simulators and tests. Errors if the id
    /// is unmapped, a value is missing or does not fit.
    pub fn encode_frame(
        &self,
        id: CanId,
        mut value_of: impl FnMut(SignalKey) -> Option<f64>,
    ) -> Result<CanFrame, Error> {
        let entry = self.entry(id).ok_or(Error::UndeclaredFrame { id })?;
        let mut data = [0_u8; FD_MAX_LEN];
        let length = usize::from(entry.spec.length);
        for signal in &self.signals[entry.first_signal..entry.first_signal + entry.signal_count] {
            let value = value_of(signal.key).ok_or(Error::MissingValue { key: signal.key })?;
            signal.layout.encode(value, &mut data[..length])?;
        }
        let frame =
            if entry.spec.fd { CanFrame::fd(id, &data[..length], 0) } else { CanFrame::classic(id, &data[..length]) };
        // The length was validated for the frame type in `FrameMapBuilder::frame`.
        frame.ok_or(Error::InvalidFrameLength { id, length: entry.spec.length, fd: entry.spec.fd })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::signal::Column;

    fn key(support: u8, quantity: Quantity) -> SignalKey {
        SignalKey { support: SupportId::new(support).unwrap(), quantity }
    }

    fn layout(start_bit: u16, bit_length: u8, byte_order: ByteOrder) -> SignalLayout {
        SignalLayout {
            start_bit,
            bit_length,
            byte_order,
            value_type: ValueType::Unsigned,
            factor: 1.0,
            offset: 0.0,
            min: f64::NEG_INFINITY,
            max: f64::INFINITY,
            unit: Unit::None,
        }
    }

    #[test]
    fn little_endian_extraction() {
        let data = [0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88];
        assert_eq!(layout(0, 32, ByteOrder::LittleEndian).raw_bits(&data), 0x4433_2211);
        assert_eq!(layout(32, 32, ByteOrder::LittleEndian).raw_bits(&data), 0x8877_6655);
        assert_eq!(layout(4, 8, ByteOrder::LittleEndian).raw_bits(&data), 0x21);
        assert_eq!(layout(0, 64, ByteOrder::LittleEndian).raw_bits(&data), 0x8877_6655_4433_2211);
        assert_eq!(layout(63, 1, ByteOrder::LittleEndian).raw_bits(&data), 1);
    }

    #[test]
    fn big_endian_extraction() {
        let data = [0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77, 0x88];
        // Motorola start bit 7 = MSB of byte 0.
        assert_eq!(layout(7, 16, ByteOrder::BigEndian).raw_bits(&data), 0x1122);
        assert_eq!(layout(7, 8, ByteOrder::BigEndian).raw_bits(&data), 0x11);
        // Low nibble of byte 0: MSB is bit 3.
        assert_eq!(layout(3, 4, ByteOrder::BigEndian).raw_bits(&data), 0x1);
        // Starts at bit 3 of byte 0, 12 bits: 0x1 then 0x22.
        assert_eq!(layout(3, 12, ByteOrder::BigEndian).raw_bits(&data), 0x122);
        assert_eq!(layout(7, 64, ByteOrder::BigEndian).raw_bits(&data), 0x1122_3344_5566_7788);
        // Motorola bit 0 of byte 0 as MSB, 9 bits: bit 0 of 0x11 then 0x22.
        assert_eq!(layout(0, 9, ByteOrder::BigEndian).raw_bits(&data), 0x122);
        // Motorola start 63 is byte 7's MSB: two bits fit; from bit 56
        // (byte 7's LSB) they would run past the end.
        assert_eq!(layout(63, 2, ByteOrder::BigEndian).raw_bits(&data), 0b10);
        assert!(layout(56, 2, ByteOrder::BigEndian).span(8).is_none());
    }

    #[test]
    fn signed_and_float_values() {
        let mut signed = layout(0, 12, ByteOrder::LittleEndian);
        signed.value_type = ValueType::Signed;
        signed.factor = 0.5;
        assert_eq!(signed.physical(&[0xFF, 0x0F]), -0.5);
        assert_eq!(signed.physical(&[0xFF, 0x07]), 1023.5);
        let mut float = layout(0, 32, ByteOrder::LittleEndian);
        float.value_type = ValueType::Float32;
        assert_eq!(float.physical(&1.5_f32.to_le_bytes()), 1.5);
        float.value_type = ValueType::Float64;
        float.bit_length = 64;
        assert_eq!(float.physical(&(-2.25_f64).to_le_bytes()), -2.25);
    }

    #[test]
    fn encode_round_trips_both_orders() {
        for order in [ByteOrder::LittleEndian, ByteOrder::BigEndian] {
            for (start, length) in [(7_u16, 13_u8), (12, 20), (39, 32), (0, 1), (56, 8)] {
                let mut spec = layout(start, length, order);
                if spec.span(8).is_none() {
                    continue;
                }
                let value = if length >= 3 {
                    spec.value_type = ValueType::Signed;
                    -3.0
                } else {
                    1.0
                };
                let mut data = [0xA5_u8; 8];
                spec.encode(value, &mut data).unwrap();
                assert_eq!(spec.physical(&data), value, "{order:?} {start} {length}");
                // Bits outside the signal are kept: clearing the signal gives
                // the same bytes whatever value it held.
                let mut cleared = data;
                spec.encode(0.0, &mut cleared).unwrap();
                let mut reference = [0xA5_u8; 8];
                spec.encode(0.0, &mut reference).unwrap();
                assert_eq!(cleared, reference);
                assert_eq!(spec.raw_bits(&cleared), 0);
            }
        }
    }

    fn pressure_map() -> FrameMap {
        let id = CanId::standard(0x381).unwrap();
        let mut builder = FrameMapBuilder::new();
        builder.frame(FrameSpec { id, fd: false, length: 4 }).unwrap();
        for (index, column) in [Column::FrontLeft, Column::FrontRight].into_iter().enumerate() {
            builder
                .signal(
                    id,
                    SignalSpec {
                        key: key(1, Quantity::ColumnPressure(column)),
                        layout: SignalLayout {
                            factor: 0.1,
                            min: 0.0,
                            max: 500.0,
                            unit: Unit::Bar,
                            ..layout(16 * index as u16, 16, ByteOrder::LittleEndian)
                        },
                    },
                )
                .unwrap();
        }
        builder.build().unwrap()
    }

    #[test]
    fn decode_converts_units_and_flags_out_of_range() {
        let map = pressure_map();
        let id = CanId::standard(0x381).unwrap();
        let mut out = SignalBuffer::new();
        // 3000 * 0.1 bar = 300 bar = 30 MPa; 0xFFFF * 0.1 = 6553.5 bar: out of range.
        let frame = CanFrame::classic(id, &[0xB8, 0x0B, 0xFF, 0xFF]).unwrap();
        let mut counters = DecodeCounters::default();
        let decoded = map.decode_counted(&frame, &mut out, &mut counters).unwrap();
        assert_eq!(decoded.out_of_range, 1);
        assert_eq!(decoded.signals[0].unit, Unit::MegaPascal);
        let front_left = decoded.signals[0].value().unwrap();
        assert!((front_left - 30.0).abs() < 1e-12, "{front_left}");
        assert_eq!(decoded.signals[1].value(), None);
        assert_eq!(decoded.signals[1].reading, Reading::OutOfRange { physical: 6553.5 });
        assert_eq!(counters.count(DecodeErrorKind::OutOfRange), 1);
        assert_eq!(counters.good_frames, 0);
        // Exactly the maximum is good.
        let frame = CanFrame::classic(id, &[0x88, 0x13, 0, 0]).unwrap();
        let decoded = map.decode_counted(&frame, &mut out, &mut counters).unwrap();
        assert_eq!(decoded.out_of_range, 0);
        assert_eq!(counters.good_frames, 1);
    }

    #[test]
    fn decode_rejects_frames_by_kind() {
        let map = pressure_map();
        let id = CanId::standard(0x381).unwrap();
        let mut out = SignalBuffer::new();
        let cases = [
            (CanFrame::classic(id, &[0; 3]).unwrap(), DecodeErrorKind::WrongLength),
            (CanFrame::classic(id, &[0; 8]).unwrap(), DecodeErrorKind::WrongLength),
            (CanFrame::fd(id, &[0; 4], 0).unwrap(), DecodeErrorKind::FdMismatch),
            (CanFrame::classic(CanId::extended(0x381).unwrap(), &[0; 4]).unwrap(), DecodeErrorKind::UnknownId),
            (CanFrame::remote(id, 4).unwrap(), DecodeErrorKind::RemoteFrame),
            (CanFrame::error(0x04, &[0; 8]).unwrap(), DecodeErrorKind::ErrorFrame),
        ];
        let mut counters = DecodeCounters::default();
        for (frame, kind) in cases {
            assert_eq!(map.decode_counted(&frame, &mut out, &mut counters), Err(kind));
            assert!(out.as_slice().is_empty());
        }
        assert_eq!(counters.count(DecodeErrorKind::WrongLength), 2);
        assert_eq!(counters.total_rejected(), 6);
        assert_eq!(counters.last_unknown_id, CanId::extended(0x381));
    }

    #[test]
    fn builder_rejects_bad_definitions() {
        let id = CanId::standard(0x100).unwrap();
        let mut builder = FrameMapBuilder::new();
        let spec = FrameSpec { id, fd: false, length: 8 };
        builder.frame(spec).unwrap();
        assert!(matches!(builder.frame(spec), Err(Error::DuplicateFrame { .. })));
        assert!(matches!(builder.frame(FrameSpec { length: 9, ..spec }), Err(Error::InvalidFrameLength { .. })));
        let length_key = key(2, Quantity::ColumnLength(Column::RearLeft));
        let bad = |layout| SignalSpec { key: length_key, layout };
        let good = SignalLayout { unit: Unit::Millimetre, ..layout(0, 32, ByteOrder::LittleEndian) };
        for invalid in [
            SignalLayout { start_bit: 33, ..good },
            SignalLayout { bit_length: 0, ..good },
            SignalLayout { bit_length: 65, ..good },
            SignalLayout { factor: 0.0, ..good },
            SignalLayout { min: 2.0, max: 1.0, ..good },
            SignalLayout { value_type: ValueType::Float64, ..good },
        ] {
            assert!(matches!(builder.signal(id, bad(invalid)), Err(Error::InvalidSignal { .. })), "{invalid:?}");
        }
        assert!(matches!(
            builder.signal(id, bad(SignalLayout { unit: Unit::Bar, ..good })),
            Err(Error::UnitMismatch { .. })
        ));
        assert!(matches!(
            builder.signal(CanId::standard(0x101).unwrap(), bad(good)),
            Err(Error::UndeclaredFrame { .. })
        ));
        builder.signal(id, bad(good)).unwrap();
        builder.signal(id, bad(SignalLayout { start_bit: 32, ..good })).unwrap();
        assert!(matches!(builder.build(), Err(Error::DuplicateSignal { .. })));
    }

    #[test]
    fn encode_frame_round_trips() {
        let map = pressure_map();
        let id = CanId::standard(0x381).unwrap();
        let frame = map.encode_frame(id, |_| Some(250.0)).unwrap();
        let mut out = SignalBuffer::new();
        let decoded = map.decode(&frame, &mut out).unwrap();
        assert!(decoded.signals.iter().all(|s| s.value() == Some(25.0)));
        assert!(matches!(map.encode_frame(id, |_| None), Err(Error::MissingValue { .. })));
        assert!(map.encode_frame(id, |_| Some(-1.0)).is_err());
        assert_eq!(map.supports(), [SupportId::new(1).unwrap()]);
        assert_eq!(map.quantities_of(SupportId::new(1).unwrap()).len(), 2);
        assert_eq!(map.signals_of(id).count(), 2);
    }

    /// Every plan a frame can get decodes as the layouts themselves do: little- and big-endian
    /// narrow integers, and the general path for a float, a 64-bit unsigned, a wide window and a
    /// frame mixing byte orders.
    #[test]
    fn each_plan_decodes_as_the_layouts() {
        let signed = |start, bits, order| SignalLayout { value_type: ValueType::Signed, ..layout(start, bits, order) };
        let frames: [(&[SignalLayout], Plan, usize); 5] = [
            (
                &[layout(0, 16, ByteOrder::LittleEndian), signed(19, 13, ByteOrder::LittleEndian)],
                Plan::Narrow { big_endian: false },
                8,
            ),
            (
                &[layout(7, 16, ByteOrder::BigEndian), signed(27, 13, ByteOrder::BigEndian)],
                Plan::Narrow { big_endian: true },
                8,
            ),
            (&[layout(7, 16, ByteOrder::BigEndian), signed(19, 13, ByteOrder::LittleEndian)], Plan::General, 8),
            (
                &[
                    SignalLayout { value_type: ValueType::Float32, ..layout(0, 32, ByteOrder::LittleEndian) },
                    layout(32, 64, ByteOrder::LittleEndian),
                ],
                Plan::General,
                12,
            ),
            (&[signed(4, 64, ByteOrder::LittleEndian)], Plan::General, 12),
        ];
        let data: Vec<u8> = (0..12_u8).map(|b| b.wrapping_mul(0x9D) ^ 0xA5).collect();
        for (index, (layouts, plan, length)) in frames.into_iter().enumerate() {
            let id = CanId::standard(0x100 + index as u16).unwrap();
            let fd = length > 8;
            let mut builder = FrameMapBuilder::new();
            builder.frame(FrameSpec { id, fd, length: length as u8 }).unwrap();
            for (n, layout) in layouts.iter().enumerate() {
                let key = key(1, Quantity::Custom(n as u16));
                builder.signal(id, SignalSpec { key, layout: *layout }).unwrap();
            }
            let map = builder.build().unwrap();
            assert_eq!(map.entry(id).unwrap().plan, plan, "{layouts:?}");
            let frame = if fd { CanFrame::fd(id, &data[..length], 0) } else { CanFrame::classic(id, &data[..length]) };
            let frame = frame.unwrap();
            let mut seen = Vec::new();
            map.decode_indexed(&frame, |index, signal| seen.push((index, signal.value().unwrap()))).unwrap();
            let expected: Vec<(usize, f64)> =
                layouts.iter().enumerate().map(|(n, layout)| (n, layout.physical(frame.data()))).collect();
            assert_eq!(seen.len(), expected.len());
            for ((index, got), (n, want)) in seen.into_iter().zip(expected) {
                assert_eq!(index, n);
                assert_eq!(got.to_bits(), want.to_bits(), "{plan:?} signal {n}");
            }
        }
    }

    /// The reasons a frame is rejected keep their order when the id is looked up first: an error
    /// or remote frame is reported as such even with a mapped or unknown id, then FD mismatch,
    /// then length.
    #[test]
    fn rejections_keep_their_order() {
        let map = pressure_map();
        let id = CanId::standard(0x381).unwrap();
        let unknown = CanId::standard(0x382).unwrap();
        let cases = [
            (CanFrame::remote(unknown, 4).unwrap(), DecodeErrorKind::RemoteFrame),
            (CanFrame::remote(id, 3).unwrap(), DecodeErrorKind::RemoteFrame),
            (CanFrame::fd(id, &[0; 8], 0).unwrap(), DecodeErrorKind::FdMismatch),
            (CanFrame::classic(unknown, &[0; 4]).unwrap(), DecodeErrorKind::UnknownId),
        ];
        for (frame, kind) in cases {
            assert_eq!(map.decode_indexed(&frame, |_, _| panic!("no signal expected")), Err(kind), "{frame:?}");
        }
        let mut builder = FrameMapBuilder::new();
        // An extended id equal to the error frame's class bits is still an error frame.
        let class = CanId::extended(0x04).unwrap();
        builder.frame(FrameSpec { id: class, fd: false, length: 8 }).unwrap();
        let map = builder.build().unwrap();
        assert_eq!(
            map.decode(&CanFrame::error(0x04, &[0; 8]).unwrap(), &mut SignalBuffer::new()),
            Err(DecodeErrorKind::ErrorFrame)
        );
    }

    mod properties {
        use proptest::prelude::*;

        use super::*;
        use crate::frame::FD_FLAG_BRS;
        use crate::layout::default_map;

        fn any_frame() -> impl Strategy<Value = CanFrame> {
            let standard = (0_u16..=0x7FF).prop_map(|id| CanId::standard(id).unwrap());
            let extended = (0_u32..=0x1FFF_FFFF).prop_map(|id| CanId::extended(id).unwrap());
            let id = prop_oneof![4 => standard, 1 => extended];
            (id, proptest::collection::vec(any::<u8>(), 0..=64), 0_u8..4, any::<u32>()).prop_map(
                |(id, bytes, kind, class)| match kind {
                    0 => CanFrame::classic(id, &bytes[..bytes.len().min(8)]).unwrap(),
                    1 => {
                        let mut len = bytes.len();
                        while !is_valid_fd_len(len) {
                            len -= 1;
                        }
                        CanFrame::fd(id, &bytes[..len], FD_FLAG_BRS).unwrap()
                    }
                    2 => CanFrame::remote(id, (bytes.len() % 9) as u8).unwrap(),
                    _ => CanFrame::error(class, &bytes[..bytes.len().min(8)]).unwrap(),
                },
            )
        }

        fn any_layout() -> impl Strategy<Value = SignalLayout> {
            (0_u16..512, 1_u8..=64, any::<bool>(), 0_u8..4, -1e3_f64..1e3, -1e3_f64..1e3).prop_map(
                |(start_bit, bit_length, big, kind, factor, offset)| {
                    let value_type = match kind {
                        0 => ValueType::Unsigned,
                        1 => ValueType::Signed,
                        2 => ValueType::Float32,
                        _ => ValueType::Float64,
                    };
                    let bit_length = match value_type {
                        ValueType::Float32 => 32,
                        ValueType::Float64 => 64,
                        _ => bit_length,
                    };
                    SignalLayout {
                        start_bit,
                        bit_length,
                        byte_order: if big { ByteOrder::BigEndian } else { ByteOrder::LittleEndian },
                        value_type,
                        factor: if factor == 0.0 { 1.0 } else { factor },
                        offset,
                        min: -1e6,
                        max: 1e6,
                        unit: Unit::None,
                    }
                },
            )
        }

        proptest! {
            // Some random lengths run past the frame and are rejected; allow for them at any
            // PROPTEST_CASES.
            #![proptest_config(ProptestConfig { max_global_rejects: u32::MAX, ..ProptestConfig::default() })]

            /// The decoder's fixed windows over the padded data read exactly what the layout's
            /// own span arithmetic reads from the frame's bytes, for any valid layout, classic
            /// or FD, at any position (the 16-byte window slides inward at both ends).
            #[test]
            fn decode_windows_agree_with_the_layout(
                layout in any_layout(),
                data in proptest::collection::vec(any::<u8>(), 0..=64),
                fd in any::<bool>(),
            ) {
                let mut len = if fd { data.len() } else { data.len().min(8) };
                while fd && !is_valid_fd_len(len) {
                    len -= 1;
                }
                // Start inside the frame (most random starts of 0..512 are not, and would exhaust
                // proptest's rejects); lengths that run past its end are still rejected.
                let layout = SignalLayout { start_bit: layout.start_bit % (8 * len.max(1)) as u16, ..layout };
                prop_assume!(layout.validate(len).is_ok());
                let id = CanId::standard(0x123).unwrap();
                let frame = if fd {
                    CanFrame::fd(id, &data[..len], 0).unwrap()
                } else {
                    CanFrame::classic(id, &data[..len]).unwrap()
                };
                let layout = SignalLayout { min: f64::NEG_INFINITY, max: f64::INFINITY, ..layout };
                let mut builder = FrameMapBuilder::new();
                builder.frame(FrameSpec { id, length: len as u8, fd }).unwrap();
                let key = SignalKey {
                    support: SupportId::new(1).unwrap(),
                    quantity: Quantity::ColumnPressure(crate::signal::Column::FrontLeft),
                };
                let layout = SignalLayout { unit: Unit::MegaPascal, ..layout };
                builder.signal(id, SignalSpec { key, layout }).unwrap();
                let map = builder.build().unwrap();
                let mut out = SignalBuffer::new();
                let decoded = map.decode(&frame, &mut out).unwrap();
                let expected = layout.physical(frame.data());
                let got = match decoded.signals[0].reading {
                    Reading::Value(v) | Reading::OutOfRange { physical: v } => v,
                };
                prop_assert!(got.to_bits() == expected.to_bits() || (got.is_nan() && expected.is_nan()), "{got} vs {expected}");
            }
        }

        proptest! {
            #[test]
            fn random_frames_never_panic_and_never_yield_out_of_range_values(frame in any_frame()) {
                let map = default_map();
                let mut out = SignalBuffer::new();
                let mut counters = DecodeCounters::default();
                if let Ok(decoded) = map.decode_counted(&frame, &mut out, &mut counters) {
                    for signal in decoded.signals {
                        if let Some(value) = signal.value() {
                            let max = match signal.key.quantity {
                                Quantity::ColumnLength(_) => crate::layout::COLUMN_LENGTH_MAX_MM,
                                _ => crate::layout::COLUMN_PRESSURE_MAX_MPA,
                            };
                            prop_assert!((0.0..=max + 1e-9).contains(&value), "{signal:?}");
                        }
                    }
                }
                prop_assert_eq!(counters.good_frames + counters.total_rejected(), 1);
            }

            /// The build-time integer conversion gives what `physical_from_raw` did before it
            /// converted through i64: `raw as f64` unsigned, the shift sign extension signed.
            #[test]
            fn integer_conversion_matches_the_u64_and_shift_formulas(raw in any::<u64>(), bits in 1_u8..=64, signed in any::<bool>()) {
                let layout = SignalLayout {
                    bit_length: bits,
                    value_type: if signed { ValueType::Signed } else { ValueType::Unsigned },
                    ..super::layout(0, bits, ByteOrder::LittleEndian)
                };
                let raw = raw & layout.mask() as u64;
                let unused = 64 - u32::from(bits);
                let reference = if signed { (((raw << unused) as i64) >> unused) as f64 } else { raw as f64 };
                let (conversion, sign) = Conversion::of(&layout);
                let got = match conversion {
                    Conversion::Integer => integer(raw, sign),
                    Conversion::Unsigned64 => raw as f64,
                    other => panic!("{other:?} for an integer"),
                };
                prop_assert_eq!(got.to_bits(), reference.to_bits());
                prop_assert_eq!(layout.physical_from_raw(raw).to_bits(), reference.to_bits());
            }

            #[test]
            fn random_layouts_never_panic_on_random_data(
                layout in any_layout(),
                data in proptest::collection::vec(any::<u8>(), 0..=64),
            ) {
                let _ = layout.validate(data.len());
                let physical = layout.physical(&data);
                let _ = layout.in_range(physical);
                let mut copy = data.clone();
                let _ = layout.encode(physical, &mut copy);
            }

            #[test]
            fn integer_raw_values_round_trip_through_encode(
                layout in any_layout(),
                raw in any::<u64>(),
                fill in any::<u8>(),
            ) {
                let layout = SignalLayout {
                    value_type: ValueType::Unsigned,
                    factor: 1.0,
                    offset: 0.0,
                    bit_length: layout.bit_length.min(52),
                    ..layout
                };
                prop_assume!(layout.validate(64).is_ok());
                let raw = raw & ((1_u64 << layout.bit_length) - 1);
                let mut data = [fill; 64];
                layout.encode(raw as f64, &mut data).unwrap();
                prop_assert_eq!(layout.raw_bits(&data), raw);
                // Only the signal's own bits changed.
                let mut cleared = data;
                layout.encode(0.0, &mut cleared).unwrap();
                let mut reference = [fill; 64];
                layout.encode(0.0, &mut reference).unwrap();
                prop_assert_eq!(cleared, reference);
            }
        }
    }
}
