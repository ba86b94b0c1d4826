//! The versioned encoding of shieldpose samples on Zenoh.
//!
//! Every Zenoh payload is a 48-byte header followed by the sample's bytes exactly as they lie in
//! iceoryx2 shared memory (the shm-types structs are `#[repr(C)]`, padding-free and valid for any
//! bit pattern, so a copy is the whole encoding and costs a `memcpy`). The header says what the
//! bytes are and which layout wrote them, so that a receiver built from another layout refuses the
//! payload with a specific error instead of misreading it:
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 4 | magic `SPZW` |
//! | 4 | 2 | [`WIRE_VERSION`] (this header's format) |
//! | 6 | 1 | [`Kind`] code |
//! | 7 | 1 | flags: bit 0 set = little-endian sender (always; big-endian payloads are refused) |
//! | 8 | 4 | [`LAYOUT_VERSION`] of the sender's shm-types |
//! | 12 | 4 | layout id: FNV-1a of the payload type's name, size and alignment ([`layout_id`]) |
//! | 16 | 8 | sequence number of this stream, from 0 at the bridge's start |
//! | 24 | 8 | session id: the bridge's start time (unix ns), so a restart is not counted as loss |
//! | 32 | 8 | `CLOCK_REALTIME` when the bridge sent it (unix ns) |
//! | 40 | 4 | payload length in bytes |
//! | 44 | 4 | count: supports in an attitude payload, 1 otherwise |
//!
//! All integers little-endian. An attitude payload carries the 40-byte head of
//! [`FaceAttitude`] and then only its `supports_in_use` entries (128 supports: 32 808 bytes
//! instead of 65 576).

use core::mem::{MaybeUninit, align_of, offset_of, size_of};
use shieldpose_shm_types::{
    AlarmRecord, DaemonStats, FaceAttitude, LAYOUT_VERSION, MAX_SUPPORTS, SupportAttitude, TargetCommand,
};

/// First four bytes of every payload.
pub const MAGIC: [u8; 4] = *b"SPZW";

/// Version of the header format above. A receiver refuses any other.
pub const WIRE_VERSION: u16 = 1;

/// Size of the header.
pub const HEADER_LEN: usize = 48;

/// Bytes of [`FaceAttitude`] before its `supports` array (sent whole in an attitude payload).
pub const FACE_HEAD_LEN: usize = offset_of!(FaceAttitude, supports);

/// Header flag: the sender is little-endian.
const FLAG_LITTLE_ENDIAN: u8 = 1;

/// What a payload carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// A [`FaceAttitude`] (its head and the supports in use).
    Attitude = 1,
    /// One [`AlarmRecord`].
    Alarm = 2,
    /// One [`DaemonStats`].
    Stats = 3,
    /// One [`TargetCommand`].
    Target = 4,
}

impl Kind {
    /// The kind for a header code.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            1 => Some(Kind::Attitude),
            2 => Some(Kind::Alarm),
            3 => Some(Kind::Stats),
            4 => Some(Kind::Target),
            _ => None,
        }
    }

    /// The payload type's name (its iceoryx2 `type_name`).
    pub const fn type_name(self) -> &'static str {
        match self {
            Kind::Attitude => "shieldpose::v1::FaceAttitude",
            Kind::Alarm => "shieldpose::v1::AlarmRecord",
            Kind::Stats => "shieldpose::v1::DaemonStats",
            Kind::Target => "shieldpose::v1::TargetCommand",
        }
    }

    /// `(size, align)` of the payload type (for an attitude: of [`SupportAttitude`], the repeated
    /// part, whose layout is what a mismatch would garble).
    const fn size_align(self) -> (usize, usize) {
        match self {
            Kind::Attitude => (size_of::<SupportAttitude>(), align_of::<SupportAttitude>()),
            Kind::Alarm => (size_of::<AlarmRecord>(), align_of::<AlarmRecord>()),
            Kind::Stats => (size_of::<DaemonStats>(), align_of::<DaemonStats>()),
            Kind::Target => (size_of::<TargetCommand>(), align_of::<TargetCommand>()),
        }
    }
}

/// FNV-1a (32 bit) of `kind`'s type name, size, alignment and, for attitudes, the head length:
/// two builds agree on it only if they agree on the payload's layout (as far as a name, a size
/// and an alignment tell; field order changes bump [`LAYOUT_VERSION`] and the `v1` in the name).
pub const fn layout_id(kind: Kind) -> u32 {
    const fn fnv(mut h: u32, bytes: &[u8]) -> u32 {
        let mut i = 0;
        while i < bytes.len() {
            h ^= bytes[i] as u32;
            h = h.wrapping_mul(0x0100_0193);
            i += 1;
        }
        h
    }
    let (size, align) = kind.size_align();
    let mut h = fnv(0x811c_9dc5, kind.type_name().as_bytes());
    h = fnv(h, &(size as u64).to_le_bytes());
    h = fnv(h, &(align as u64).to_le_bytes());
    if let Kind::Attitude = kind {
        h = fnv(h, &(FACE_HEAD_LEN as u64).to_le_bytes());
    }
    h
}

/// The header of a decoded payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct WireHeader {
    /// What the payload carries.
    pub kind: Kind,
    /// Sequence number of this stream from this bridge session, from 0: a gap is a lost sample.
    pub sequence: u64,
    /// The sending bridge's session (its start time, unix ns): a new one restarts the sequence.
    pub session_id: u64,
    /// `CLOCK_REALTIME` when the bridge sent the payload (unix ns).
    pub sent_wall_ns: u64,
}

/// A decoded payload.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// A face attitude (supports beyond `supports_in_use` are zero).
    Attitude {
        /// The header.
        header: WireHeader,
        /// The attitude, boxed (64 KiB).
        face: Box<FaceAttitude>,
    },
    /// An alarm transition.
    Alarm {
        /// The header.
        header: WireHeader,
        /// The record.
        record: AlarmRecord,
    },
    /// Daemon statistics.
    Stats {
        /// The header.
        header: WireHeader,
        /// The statistics, boxed (256 bytes, kept off the stack of async tasks).
        stats: Box<DaemonStats>,
    },
    /// A target for the control loop.
    Target {
        /// The header.
        header: WireHeader,
        /// The command.
        target: TargetCommand,
    },
}

impl Message {
    /// The header of any message.
    pub const fn header(&self) -> &WireHeader {
        match self {
            Message::Attitude { header, .. }
            | Message::Alarm { header, .. }
            | Message::Stats { header, .. }
            | Message::Target { header, .. } => header,
        }
    }
}

/// Why a payload was refused. Each variant names the specific mismatch, so a log line says
/// whether the sender runs another version, a truncated payload arrived, or something else
/// published on a shieldpose key.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Shorter than the header.
    #[error("payload of {0} bytes is shorter than the {HEADER_LEN}-byte header")]
    Short(usize),
    /// Not a shieldpose payload.
    #[error("not a shieldpose payload (magic {0:02x?}, expected \"SPZW\")")]
    Magic([u8; 4]),
    /// Another header format.
    #[error("wire version {0}, this build reads version {WIRE_VERSION}")]
    WireVersion(u16),
    /// An unknown kind code.
    #[error("unknown payload kind {0}")]
    Kind(u8),
    /// A big-endian sender.
    #[error("payload from a big-endian sender; only little-endian is supported")]
    Endianness,
    /// Another shm-types layout version.
    #[error("{kind:?} written with layout version {found}, this build reads version {LAYOUT_VERSION}")]
    LayoutVersion {
        /// The payload kind.
        kind: Kind,
        /// The sender's version.
        found: u32,
    },
    /// Same version number, other layout (a build that changed a struct without bumping it).
    #[error(
        "{kind:?} layout id {found:#010x} differs from this build's {expected:#010x}: the sender's struct layout differs"
    )]
    LayoutId {
        /// The payload kind.
        kind: Kind,
        /// The sender's id.
        found: u32,
        /// This build's id.
        expected: u32,
    },
    /// The length field disagrees with the bytes received or with the kind.
    #[error("{kind:?}: {reason}")]
    Length {
        /// The payload kind.
        kind: Kind,
        /// What does not add up.
        reason: String,
    },
    /// A payload of another kind arrived on a stream (e.g. an attitude on the target key).
    #[error("{found:?} payload where {expected:?} was expected")]
    WrongKind {
        /// What arrived.
        found: Kind,
        /// What the key promised.
        expected: Kind,
    },
}

/// Bytes of a padding-free `#[repr(C)]` value.
fn bytes_of<T: Copy>(value: &T) -> &[u8] {
    // SAFETY: the shm-types payloads are `#[repr(C)]` without implicit padding (their layout
    // tests pin every field's offset and "reserved" fields fill the gaps), so all
    // `size_of::<T>()` bytes are initialised; the slice borrows `value`.
    unsafe { core::slice::from_raw_parts((value as *const T).cast::<u8>(), size_of::<T>()) }
}

fn put_header(
    out: &mut Vec<u8>,
    kind: Kind,
    sequence: u64,
    session_id: u64,
    sent_wall_ns: u64,
    len: usize,
    count: u32,
) {
    out.clear();
    out.reserve(HEADER_LEN + len);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&WIRE_VERSION.to_le_bytes());
    out.push(kind as u8);
    out.push(if cfg!(target_endian = "little") { FLAG_LITTLE_ENDIAN } else { 0 });
    out.extend_from_slice(&LAYOUT_VERSION.to_le_bytes());
    out.extend_from_slice(&layout_id(kind).to_le_bytes());
    out.extend_from_slice(&sequence.to_le_bytes());
    out.extend_from_slice(&session_id.to_le_bytes());
    out.extend_from_slice(&sent_wall_ns.to_le_bytes());
    out.extend_from_slice(&(len as u32).to_le_bytes());
    out.extend_from_slice(&count.to_le_bytes());
}

/// Where a sample sits in its stream, for the header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// Sequence number within the stream and session.
    pub sequence: u64,
    /// The bridge session (start time, unix ns).
    pub session_id: u64,
    /// Send time (unix ns).
    pub sent_wall_ns: u64,
}

/// Encodes `face` (its head and its first `supports_in_use` supports, clamped to
/// [`MAX_SUPPORTS`]) into `out`, replacing its contents.
pub fn encode_attitude(stamp: Stamp, face: &FaceAttitude, out: &mut Vec<u8>) {
    let n = (face.supports_in_use as usize).min(MAX_SUPPORTS);
    let len = FACE_HEAD_LEN + n * size_of::<SupportAttitude>();
    put_header(out, Kind::Attitude, stamp.sequence, stamp.session_id, stamp.sent_wall_ns, len, n as u32);
    out.extend_from_slice(&bytes_of(face)[..len]);
}

/// Encodes one alarm record into `out`.
pub fn encode_alarm(stamp: Stamp, record: &AlarmRecord, out: &mut Vec<u8>) {
    encode_one(Kind::Alarm, stamp, record, out);
}

/// Encodes daemon statistics into `out`.
pub fn encode_stats(stamp: Stamp, stats: &DaemonStats, out: &mut Vec<u8>) {
    encode_one(Kind::Stats, stamp, stats, out);
}

/// Encodes a target command into `out`.
pub fn encode_target(stamp: Stamp, target: &TargetCommand, out: &mut Vec<u8>) {
    encode_one(Kind::Target, stamp, target, out);
}

fn encode_one<T: Copy>(kind: Kind, stamp: Stamp, value: &T, out: &mut Vec<u8>) {
    put_header(out, kind, stamp.sequence, stamp.session_id, stamp.sent_wall_ns, size_of::<T>(), 1);
    out.extend_from_slice(bytes_of(value));
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}
fn u64_at(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

/// Copies `src` over the first bytes of `dst`.
///
/// # Safety
/// `T` must be valid for any bit pattern (true of every shm-types payload: integers, `f64` and
/// `u32` flag wrappers) and `src.len() <= size_of::<T>()`.
unsafe fn overwrite<T>(dst: &mut T, src: &[u8]) {
    debug_assert!(src.len() <= size_of::<T>());
    // SAFETY: per the caller, the length fits and any bytes are a valid `T`.
    unsafe { core::ptr::copy_nonoverlapping(src.as_ptr(), (dst as *mut T).cast::<u8>(), src.len()) }
}

fn decode_one<T: Copy>(kind: Kind, body: &[u8], count: u32) -> Result<T, WireError> {
    if body.len() != size_of::<T>() || count != 1 {
        return Err(WireError::Length {
            kind,
            reason: format!("{} bytes x {count}, expected {} bytes x 1", body.len(), size_of::<T>()),
        });
    }
    let mut value = MaybeUninit::<T>::zeroed();
    // SAFETY: all-zero is a valid `T` for these payloads (see `overwrite`), and the length matches.
    unsafe {
        let v = value.assume_init_mut();
        overwrite(v, body);
        Ok(value.assume_init())
    }
}

/// Decodes one payload, checking magic, versions, layout id, kind and lengths.
///
/// # Errors
/// The specific [`WireError`]; nothing of a refused payload is returned.
pub fn decode(bytes: &[u8]) -> Result<Message, WireError> {
    if bytes.len() < HEADER_LEN {
        return Err(WireError::Short(bytes.len()));
    }
    let magic: [u8; 4] = bytes[0..4].try_into().expect("4 bytes");
    if magic != MAGIC {
        return Err(WireError::Magic(magic));
    }
    let wire_version = u16_at(bytes, 4);
    if wire_version != WIRE_VERSION {
        return Err(WireError::WireVersion(wire_version));
    }
    let kind = Kind::from_code(bytes[6]).ok_or(WireError::Kind(bytes[6]))?;
    if bytes[7] & FLAG_LITTLE_ENDIAN == 0 {
        return Err(WireError::Endianness);
    }
    let found = u32_at(bytes, 8);
    if found != LAYOUT_VERSION {
        return Err(WireError::LayoutVersion { kind, found });
    }
    let (found, expected) = (u32_at(bytes, 12), layout_id(kind));
    if found != expected {
        return Err(WireError::LayoutId { kind, found, expected });
    }
    let header = WireHeader {
        kind,
        sequence: u64_at(bytes, 16),
        session_id: u64_at(bytes, 24),
        sent_wall_ns: u64_at(bytes, 32),
    };
    let len = u32_at(bytes, 40) as usize;
    let count = u32_at(bytes, 44);
    let body = &bytes[HEADER_LEN..];
    if body.len() != len {
        return Err(WireError::Length { kind, reason: format!("header says {len} bytes, {} arrived", body.len()) });
    }
    Ok(match kind {
        Kind::Attitude => {
            let n = count as usize;
            if n > MAX_SUPPORTS || len != FACE_HEAD_LEN + n * size_of::<SupportAttitude>() {
                return Err(WireError::Length {
                    kind,
                    reason: format!(
                        "{len} bytes for {n} supports, expected {FACE_HEAD_LEN} + {n} x {} (at most {MAX_SUPPORTS})",
                        size_of::<SupportAttitude>()
                    ),
                });
            }
            let mut slot = Box::<FaceAttitude>::new_uninit();
            FaceAttitude::init_in_place(&mut slot);
            // SAFETY: `init_in_place` initialised the whole value.
            let mut face = unsafe { slot.assume_init() };
            // SAFETY: `len` <= size_of::<FaceAttitude>() (n <= MAX_SUPPORTS) and any bytes are valid.
            unsafe { overwrite(&mut *face, body) };
            if face.supports_in_use as usize != n {
                return Err(WireError::Length {
                    kind,
                    reason: format!("supports_in_use {} but {n} supports sent", face.supports_in_use),
                });
            }
            Message::Attitude { header, face }
        }
        Kind::Alarm => Message::Alarm { header, record: decode_one(kind, body, count)? },
        Kind::Stats => Message::Stats { header, stats: Box::new(decode_one(kind, body, count)?) },
        Kind::Target => Message::Target { header, target: decode_one(kind, body, count)? },
    })
}

/// Decodes a payload that must be of `expected` kind (what the key it arrived on promises).
///
/// # Errors
/// As [`decode`], and [`WireError::WrongKind`].
pub fn decode_expecting(bytes: &[u8], expected: Kind) -> Result<Message, WireError> {
    let message = decode(bytes)?;
    let found = message.header().kind;
    if found != expected {
        return Err(WireError::WrongKind { found, expected });
    }
    Ok(message)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_shm_types::{SupportStatus, TargetSource};

    const STAMP: Stamp = Stamp { sequence: 41, session_id: 1_700_000_000_000_000_000, sent_wall_ns: 1_700_000_000_500 };

    fn face(n: usize) -> Box<FaceAttitude> {
        let mut slot = Box::<FaceAttitude>::new_uninit();
        FaceAttitude::init_in_place(&mut slot);
        let mut face = unsafe { slot.assume_init() };
        face.cycle = 99;
        face.wall_clock_ns = 1_700_000_000_000_000_123;
        face.supports_in_use = n as u32;
        for i in 0..n {
            let s = &mut face.supports[i];
            *s = SupportAttitude::unsolved(i as u16 + 1);
            s.height_mm = 2000.0 + i as f64 * 0.25;
            s.pitch_deg = -1.5 + i as f64 * 0.01;
            s.status = SupportStatus::STALE;
        }
        face
    }

    #[test]
    fn attitude_round_trips_and_sends_only_the_supports_in_use() {
        for n in [0, 1, 128, MAX_SUPPORTS] {
            let f = face(n);
            let mut out = Vec::new();
            encode_attitude(STAMP, &f, &mut out);
            assert_eq!(out.len(), HEADER_LEN + FACE_HEAD_LEN + n * 256);
            let Message::Attitude { header, face: back } = decode(&out).unwrap() else { panic!("kind") };
            assert_eq!(
                header,
                WireHeader {
                    kind: Kind::Attitude,
                    sequence: 41,
                    session_id: STAMP.session_id,
                    sent_wall_ns: STAMP.sent_wall_ns
                }
            );
            // Compared as bytes: unsolved supports carry NaN, which is never == itself.
            assert_eq!(bytes_of(&*back), bytes_of(&*f));
        }
        assert_eq!(FACE_HEAD_LEN, 40);
    }

    #[test]
    fn records_round_trip() {
        let target = TargetCommand {
            sequence: 3,
            wall_clock_ns: 5,
            height_mm: 2300.0,
            pitch_deg: 0.5,
            support_id: 7,
            source: TargetSource::Operator.code(),
            flags: 0,
            layout_version: LAYOUT_VERSION,
        };
        let mut out = Vec::new();
        encode_target(STAMP, &target, &mut out);
        assert_eq!(
            decode_expecting(&out, Kind::Target).unwrap(),
            Message::Target {
                header: WireHeader {
                    kind: Kind::Target,
                    sequence: 41,
                    session_id: STAMP.session_id,
                    sent_wall_ns: STAMP.sent_wall_ns
                },
                target
            }
        );
        assert_eq!(
            decode_expecting(&out, Kind::Attitude),
            Err(WireError::WrongKind { found: Kind::Target, expected: Kind::Attitude })
        );
        let stats = DaemonStats::ZEROED;
        encode_stats(STAMP, &stats, &mut out);
        assert!(matches!(decode(&out).unwrap(), Message::Stats { stats: s, .. } if *s == stats));
    }

    #[test]
    fn layout_changes_and_damage_are_refused_with_the_reason() {
        let mut good = Vec::new();
        encode_attitude(STAMP, &face(3), &mut good);
        let damaged = |at: usize, byte: u8| {
            let mut b = good.clone();
            b[at] = byte;
            decode(&b)
        };
        assert_eq!(decode(&good[..10]), Err(WireError::Short(10)));
        assert!(matches!(damaged(0, b'X'), Err(WireError::Magic(_))));
        assert_eq!(damaged(4, 2), Err(WireError::WireVersion(2)));
        assert_eq!(damaged(6, 9), Err(WireError::Kind(9)));
        assert_eq!(damaged(7, 0), Err(WireError::Endianness));
        assert_eq!(damaged(8, 2), Err(WireError::LayoutVersion { kind: Kind::Attitude, found: 2 }));
        assert!(matches!(damaged(12, 0), Err(WireError::LayoutId { kind: Kind::Attitude, .. })));
        assert!(matches!(decode(&good[..good.len() - 1]), Err(WireError::Length { .. })));
        assert!(matches!(damaged(44, 4), Err(WireError::Length { .. })), "count disagrees with length");
        // supports_in_use inside the payload disagrees with the header's count.
        let mut b = good.clone();
        b[HEADER_LEN + offset_of!(FaceAttitude, supports_in_use)] = 2;
        assert!(matches!(decode(&b), Err(WireError::Length { .. })));
        // Every truncation of every kind is refused, never a panic.
        for cut in 0..good.len() {
            assert!(decode(&good[..cut]).is_err());
        }
    }

    #[test]
    fn layout_ids_differ_between_kinds() {
        let ids = [Kind::Attitude, Kind::Alarm, Kind::Stats, Kind::Target].map(layout_id);
        for i in 0..ids.len() {
            for j in i + 1..ids.len() {
                assert_ne!(ids[i], ids[j]);
            }
        }
    }
}
