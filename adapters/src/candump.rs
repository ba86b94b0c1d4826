//! `candump -l` logs: parsing, writing, replay ([`CandumpSource`]) and
//! recording ([`CandumpWriter`]).
//!
//! One frame per line, as can-utils' `candump -l` writes them:
//!
//! ```text
//! (1700000000.123456) can0 181#0011223344556677      classic, standard id
//! (1700000000.123456) can0 12345678#DEADBEEF         classic, extended id (8 hex digits)
//! (1700000000.123456) can0 123#R                     remote request (optional length digit)
//! (1700000000.123456) can0 181##1001122334455667788  CAN FD: flags nibble (BRS=1, ESI=2), data
//! (1700000000.123456) can0 20000080#0000000000000000 error frame (CAN_ERR_FLAG in the id)
//! ```
//!
//! Data bytes may be separated by `.`; a classic 8-byte frame may carry a
//! raw DLC suffix `_9`..`_F` (ignored); a trailing ` R`/` T` direction
//! marker is accepted. Anything else is a [`MalformedLine`], counted with its
//! line number in [`CandumpStats`] and skipped: a log never stops a replay.

use std::fmt;
use std::fs::File;
use std::io::{self, BufRead, BufReader, Seek, SeekFrom, Write};
use std::path::Path;

use crate::Error;
use crate::frame::{
    CAN_ERR_FLAG, CLASSIC_MAX_LEN, CanFrame, CanId, FD_MAX_LEN, FrameKind, MAX_EXTENDED_ID, ReceivedFrame,
};
use crate::sink::Sink;
use crate::source::{Clock, Source, SystemClock};

/// Default cap on a log line. The longest valid line (CAN FD, 64 bytes of
/// data, long interface name, direction marker) is about 170 bytes.
pub const DEFAULT_MAX_LINE_LEN: usize = 512;

/// Default gap inserted between the last frame of a pass and the first of
/// the next when looping, so that timestamps keep increasing.
pub const DEFAULT_LOOP_GAP_NS: u64 = 10_000_000;

/// Why a log line was not a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum MalformedLine {
    /// The line does not start with `(`seconds`.`fraction`)`.
    MissingTimestamp,
    /// The timestamp is not `digits.digits` (1..=9 fraction digits) or overflows.
    BadTimestamp,
    /// No interface name after the timestamp.
    MissingInterface,
    /// No frame after the interface name.
    MissingFrame,
    /// The id is not 3 hex digits (standard) or 8 hex digits (extended or
    /// error), or is out of range.
    BadId,
    /// The data is not an even number of hex digits (or the FD flags are bad).
    BadData,
    /// Too many data bytes for the frame type, or an impossible CAN FD length.
    BadLength,
    /// Unexpected text after the frame.
    TrailingText,
    /// The line exceeds the configured maximum length.
    TooLong,
}

impl fmt::Display for MalformedLine {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::MissingTimestamp => "no (seconds.fraction) timestamp",
            Self::BadTimestamp => "timestamp is not seconds.fraction",
            Self::MissingInterface => "no interface name",
            Self::MissingFrame => "no frame after the interface name",
            Self::BadId => "id is not 3 or 8 hex digits in range",
            Self::BadData => "data is not hex byte pairs",
            Self::BadLength => "data length impossible for the frame type",
            Self::TrailingText => "unexpected text after the frame",
            Self::TooLong => "line longer than the configured maximum",
        })
    }
}

/// One parsed log line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CandumpRecord<'a> {
    /// The recorded timestamp, nanoseconds since the unix epoch.
    pub timestamp_ns: u64,
    /// The interface name as logged.
    pub interface: &'a str,
    /// The frame.
    pub frame: CanFrame,
}

/// Value of every byte as a hex digit, or [`NOT_HEX`]: one load per digit in the parsers.
const HEX_VALUE: [u8; 256] = {
    let mut table = [NOT_HEX; 256];
    let mut k = 0;
    while k < 10 {
        table[b'0' as usize + k] = k as u8;
        k += 1;
    }
    let mut k = 0;
    while k < 6 {
        table[b'a' as usize + k] = 10 + k as u8;
        table[b'A' as usize + k] = 10 + k as u8;
        k += 1;
    }
    table
};

/// Marks a byte that is not a hex digit in [`HEX_VALUE`].
const NOT_HEX: u8 = 0xff;

#[inline]
fn hex_digit(byte: u8) -> Option<u8> {
    let value = HEX_VALUE[usize::from(byte)];
    (value != NOT_HEX).then_some(value)
}

fn parse_hex_u32(text: &[u8]) -> Option<u32> {
    if text.len() > 8 {
        // More than 8 digits fit only with leading zeros: the checked path decides.
        return parse_hex_u32_checked(text);
    }
    let mut acc = 0_u32;
    for byte in text {
        let value = HEX_VALUE[usize::from(*byte)];
        if value == NOT_HEX {
            return None;
        }
        acc = (acc << 4) | u32::from(value);
    }
    Some(acc)
}

fn parse_hex_u32_checked(text: &[u8]) -> Option<u32> {
    text.iter().try_fold(0_u32, |acc, byte| Some(acc.checked_mul(16)? | u32::from(hex_digit(*byte)?)))
}

fn parse_timestamp(text: &[u8]) -> Result<u64, MalformedLine> {
    let bad = MalformedLine::BadTimestamp;
    let dot = text.iter().position(|byte| *byte == b'.').ok_or(bad)?;
    let (seconds, fraction) = (&text[..dot], &text[dot + 1..]);
    if seconds.is_empty() || fraction.is_empty() || fraction.len() > 9 {
        return Err(bad);
    }
    let seconds = decimal(seconds).ok_or(bad)?;
    let mut nanos = decimal(fraction).ok_or(bad)?;
    for _ in fraction.len()..9 {
        nanos *= 10;
    }
    seconds.checked_mul(1_000_000_000).and_then(|ns| ns.checked_add(nanos)).ok_or(bad)
}

/// The value of a run of decimal digits; `None` for any other byte or on overflow.
#[inline]
fn decimal(digits: &[u8]) -> Option<u64> {
    if digits.len() > 19 {
        return digits.iter().try_fold(0_u64, |acc, byte| {
            byte.is_ascii_digit().then(|| acc.checked_mul(10)?.checked_add(u64::from(byte - b'0'))).flatten()
        });
    }
    // Up to 19 digits: 18 stay below 10^18 < 2^64, so only the 19th step can overflow.
    let mut acc = 0_u64;
    for (k, byte) in digits.iter().enumerate() {
        let digit = byte.wrapping_sub(b'0');
        if digit > 9 {
            return None;
        }
        if k == 18 {
            return acc.checked_mul(10)?.checked_add(u64::from(digit));
        }
        acc = acc * 10 + u64::from(digit);
    }
    Some(acc)
}

/// Parses hex byte pairs (optionally `.`-separated) into `data`; the count.
fn parse_data(text: &[u8], data: &mut [u8; FD_MAX_LEN]) -> Result<usize, MalformedLine> {
    // Fast path, the form candump writes: an even number of digits and no separators.
    if text.len().is_multiple_of(2) && text.len() <= 2 * FD_MAX_LEN {
        let mut ok = true;
        for (slot, pair) in data.iter_mut().zip(text.chunks_exact(2)) {
            let (high, low) = (HEX_VALUE[usize::from(pair[0])], HEX_VALUE[usize::from(pair[1])]);
            ok &= (high | low) < 16;
            *slot = (high << 4) | (low & 0x0f);
        }
        if ok {
            return Ok(text.len() / 2);
        }
        // A separator or a bad digit: the general path below decides, from a clean array.
        *data = [0; FD_MAX_LEN];
    }
    let mut count = 0;
    // The high nibble of a byte whose low nibble is still to come.
    let mut high: Option<u8> = None;
    for byte in text {
        if *byte == b'.' {
            continue;
        }
        let value = HEX_VALUE[usize::from(*byte)];
        if value == NOT_HEX {
            return Err(MalformedLine::BadData);
        }
        match high.take() {
            None => high = Some(value),
            Some(h) => {
                let slot = data.get_mut(count).ok_or(MalformedLine::BadLength)?;
                *slot = (h << 4) | value;
                count += 1;
            }
        }
    }
    if high.is_some() {
        return Err(MalformedLine::BadData);
    }
    Ok(count)
}

/// Parses a frame token such as `181#0011` or `12345678##1AABB`.
pub fn parse_frame(token: &[u8]) -> Result<CanFrame, MalformedLine> {
    let hash = token.iter().position(|byte| *byte == b'#').ok_or(MalformedLine::BadId)?;
    let (id_text, rest) = (&token[..hash], &token[hash + 1..]);
    let id_word = parse_hex_u32(id_text).ok_or(MalformedLine::BadId)?;
    let mut data = [0_u8; FD_MAX_LEN];
    if id_text.len() == 8 && id_word & CAN_ERR_FLAG != 0 {
        if id_word & !(CAN_ERR_FLAG | MAX_EXTENDED_ID) != 0 {
            return Err(MalformedLine::BadId);
        }
        let count = parse_data(rest, &mut data)?;
        return CanFrame::error(id_word & MAX_EXTENDED_ID, &data[..count]).ok_or(MalformedLine::BadLength);
    }
    let id = match id_text.len() {
        3 => u16::try_from(id_word).ok().and_then(CanId::standard),
        8 => CanId::extended(id_word),
        _ => None,
    }
    .ok_or(MalformedLine::BadId)?;
    if let Some(fd) = rest.strip_prefix(b"#") {
        let (flags, payload) = fd.split_first().ok_or(MalformedLine::BadData)?;
        let flags = hex_digit(*flags).ok_or(MalformedLine::BadData)?;
        let count = parse_data(payload, &mut data)?;
        return CanFrame::fd(id, &data[..count], flags).ok_or(MalformedLine::BadLength);
    }
    if let Some(length) = rest.strip_prefix(b"R") {
        let requested = match length {
            [] => 0,
            [digit] => hex_digit(*digit).ok_or(MalformedLine::BadData)?,
            _ => return Err(MalformedLine::BadData),
        };
        return CanFrame::remote(id, requested).ok_or(MalformedLine::BadLength);
    }
    // Classic data, possibly with a raw DLC suffix `_9`..`_F` after 8 bytes.
    let (payload, raw_dlc) = match rest {
        [payload @ .., b'_', dlc] => (payload, Some(*dlc)),
        _ => (rest, None),
    };
    let count = parse_data(payload, &mut data)?;
    if count > CLASSIC_MAX_LEN {
        return Err(MalformedLine::BadLength);
    }
    if let Some(dlc) = raw_dlc {
        let valid = count == CLASSIC_MAX_LEN && hex_digit(dlc).is_some_and(|dlc| dlc > 8);
        if !valid {
            return Err(MalformedLine::BadData);
        }
    }
    // `data` is zero after `count` and `count` <= 8: a valid classic frame as it stands.
    Ok(CanFrame::from_array(id, FrameKind::Classic, 0, count as u8, data))
}

/// Parses one `candump -l` line (without or with its line ending).
pub fn parse_line(line: &[u8]) -> Result<CandumpRecord<'_>, MalformedLine> {
    let mut fields = Fields { line, at: 0 };
    let timestamp = fields
        .next()
        .and_then(|field| field.strip_prefix(b"("))
        .and_then(|field| field.strip_suffix(b")"))
        .ok_or(MalformedLine::MissingTimestamp)?;
    let timestamp_ns = parse_timestamp(timestamp)?;
    let interface = fields.next().ok_or(MalformedLine::MissingInterface)?;
    let interface = std::str::from_utf8(interface).map_err(|_| MalformedLine::MissingInterface)?;
    let frame = parse_frame(fields.next().ok_or(MalformedLine::MissingFrame)?)?;
    match (fields.next(), fields.next()) {
        (None, _) | (Some(b"R" | b"T"), None) => {}
        _ => return Err(MalformedLine::TrailingText),
    }
    Ok(CandumpRecord { timestamp_ns, interface, frame })
}

/// `u8::is_ascii_whitespace` with one compare for the common (printable) byte.
#[inline(always)]
fn is_space(byte: u8) -> bool {
    byte <= b' ' && byte.is_ascii_whitespace()
}

/// The whitespace-separated fields of a line, by index (no per-byte closure calls).
struct Fields<'a> {
    line: &'a [u8],
    at: usize,
}

impl<'a> Iterator for Fields<'a> {
    type Item = &'a [u8];

    #[inline]
    fn next(&mut self) -> Option<&'a [u8]> {
        let line = self.line;
        let mut start = self.at;
        while start < line.len() && is_space(line[start]) {
            start += 1;
        }
        if start == line.len() {
            self.at = start;
            return None;
        }
        let mut end = start + 1;
        while end < line.len() && !is_space(line[end]) {
            end += 1;
        }
        self.at = end;
        Some(&line[start..end])
    }
}

/// Writes `frame` as one `candump -l` line (microsecond timestamp, upper
/// case hex, newline), without allocating.
pub fn write_line(out: &mut impl Write, timestamp_ns: u64, interface: &str, frame: &CanFrame) -> io::Result<()> {
    write!(out, "({}.{:06}) {interface} ", timestamp_ns / 1_000_000_000, (timestamp_ns % 1_000_000_000) / 1_000)?;
    match frame.kind() {
        FrameKind::Error => write!(out, "{:08X}#", frame.id().number() | CAN_ERR_FLAG)?,
        FrameKind::Fd => write!(out, "{}##{:X}", frame.id(), frame.fd_flags())?,
        FrameKind::Classic | FrameKind::Remote => write!(out, "{}#", frame.id())?,
    }
    if frame.kind() == FrameKind::Remote {
        out.write_all(b"R")?;
        if !frame.is_empty() {
            write!(out, "{:X}", frame.len())?;
        }
    }
    for byte in frame.data() {
        write!(out, "{byte:02X}")?;
    }
    out.write_all(b"\n")
}

/// How fast a replay releases frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pace {
    /// At the recorded pace: a frame is released once as much time has
    /// passed since the replay started as had passed in the log since its
    /// first frame.
    #[default]
    Recorded,
    /// Every frame as soon as it is polled (benchmarks, tests).
    AsFastAsPossible,
}

/// Which timestamps replayed frames carry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReplayTimestamps {
    /// Shifted to now: at recorded pace the time the frame became due, as
    /// fast as possible the time it was polled. Latency measurements stay
    /// meaningful.
    #[default]
    Rebased,
    /// As recorded in the log (plus, when looping, the accumulated length of
    /// earlier passes so that time never runs backwards).
    Recorded,
}

/// Options of a [`CandumpSource`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CandumpOptions {
    /// Release pace.
    pub pace: Pace,
    /// Start again from the first line at the end of the log.
    pub looping: bool,
    /// Timestamps of the delivered frames.
    pub timestamps: ReplayTimestamps,
    /// Lines longer than this are skipped as [`MalformedLine::TooLong`]
    /// (the line buffer never grows past it).
    pub max_line_len: usize,
    /// Replay only lines of this interface (others are counted in
    /// [`CandumpStats::other_interface`]); `None` for all.
    pub interface: Option<String>,
    /// Time between the last frame of a pass and the first of the next.
    pub loop_gap_ns: u64,
}

impl Default for CandumpOptions {
    fn default() -> Self {
        Self {
            pace: Pace::default(),
            looping: false,
            timestamps: ReplayTimestamps::default(),
            max_line_len: DEFAULT_MAX_LINE_LEN,
            interface: None,
            loop_gap_ns: DEFAULT_LOOP_GAP_NS,
        }
    }
}

/// A malformed line and where it was.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MalformedAt {
    /// 1-based line number in the log (counting restarts each pass).
    pub line: u64,
    /// What was wrong.
    pub kind: MalformedLine,
}

/// Counters of a [`CandumpSource`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct CandumpStats {
    /// Lines read (all passes, blank lines included).
    pub lines: u64,
    /// Frames delivered.
    pub frames: u64,
    /// Malformed lines skipped.
    pub malformed: u64,
    /// The first malformed line.
    pub first_malformed: Option<MalformedAt>,
    /// The most recent malformed line.
    pub last_malformed: Option<MalformedAt>,
    /// Lines of other interfaces skipped (see [`CandumpOptions::interface`]).
    pub other_interface: u64,
    /// Completed passes over the log.
    pub passes: u64,
}

enum LineRead {
    Eof,
    Line,
    TooLong,
}

/// Replays a `candump -l` log as a [`Source`].
///
/// Reads one line at a time into a buffer of at most
/// [`CandumpOptions::max_line_len`] bytes that is reused for every line;
/// polling allocates nothing. Looping needs `Seek` to rewind.
pub struct CandumpSource<R, C = SystemClock> {
    reader: R,
    name: String,
    options: CandumpOptions,
    clock: C,
    line: Vec<u8>,
    line_number: u64,
    /// A parsed frame (recorded time + loop shift, frame) not yet due.
    pending: Option<(u64, CanFrame)>,
    /// Added to recorded timestamps: passes so far times (span + gap).
    shift_ns: u64,
    /// First and last recorded timestamps of the first pass.
    first_recorded_ns: Option<u64>,
    last_recorded_ns: u64,
    frames_this_pass: u64,
    /// Wall clock and log time of the first release (pacing origin).
    origin: Option<(u64, u64)>,
    finished: bool,
    stats: CandumpStats,
}

impl CandumpSource<BufReader<File>, SystemClock> {
    /// Opens the log at `path` for replay against the system clock.
    pub fn open(path: impl AsRef<Path>, options: CandumpOptions) -> Result<Self, Error> {
        let path = path.as_ref();
        let file = File::open(path).map_err(|source| Error::CandumpOpen { path: path.to_owned(), source })?;
        let name = path.display().to_string();
        Ok(Self::new(BufReader::with_capacity(64 * 1024, file), name, options, SystemClock))
    }
}

impl<R: BufRead + Seek> CandumpSource<R, SystemClock> {
    /// Replays from any reader (e.g. a `Cursor` over literal lines) against
    /// the system clock; `name` labels it in logs and errors.
    pub fn from_reader(reader: R, name: impl Into<String>, options: CandumpOptions) -> Self {
        Self::new(reader, name, options, SystemClock)
    }
}

impl<R: BufRead + Seek, C: Clock> CandumpSource<R, C> {
    /// Replays from `reader` with timestamps and pacing from `clock`.
    pub fn new(reader: R, name: impl Into<String>, options: CandumpOptions, clock: C) -> Self {
        let line = Vec::with_capacity(options.max_line_len);
        Self {
            reader,
            name: name.into(),
            options,
            clock,
            line,
            line_number: 0,
            pending: None,
            shift_ns: 0,
            first_recorded_ns: None,
            last_recorded_ns: 0,
            frames_this_pass: 0,
            origin: None,
            finished: false,
            stats: CandumpStats::default(),
        }
    }

    /// The counters so far.
    pub fn stats(&self) -> &CandumpStats {
        &self.stats
    }

    fn read_error(&self, source: io::Error) -> Error {
        Error::CandumpRead { name: self.name.clone(), source }
    }

    /// Reads the next line into `self.line`, never keeping more than
    /// `max_line_len` bytes.
    fn read_line(&mut self) -> io::Result<LineRead> {
        self.line.clear();
        let mut too_long = false;
        let mut any = false;
        loop {
            let buffer = match self.reader.fill_buf() {
                Ok(buffer) => buffer,
                Err(error) if error.kind() == io::ErrorKind::Interrupted => continue,
                Err(error) => return Err(error),
            };
            if buffer.is_empty() {
                break;
            }
            any = true;
            let (chunk, used, done) = match buffer.iter().position(|byte| *byte == b'\n') {
                Some(end) => (&buffer[..end], end + 1, true),
                None => (buffer, buffer.len(), false),
            };
            if self.line.len() + chunk.len() > self.options.max_line_len {
                too_long = true;
            } else if !too_long {
                self.line.extend_from_slice(chunk);
            }
            self.reader.consume(used);
            if done {
                break;
            }
        }
        Ok(match (any, too_long) {
            (false, _) => LineRead::Eof,
            (true, true) => LineRead::TooLong,
            (true, false) => LineRead::Line,
        })
    }

    fn malformed(&mut self, kind: MalformedLine) {
        let at = MalformedAt { line: self.line_number, kind };
        self.stats.malformed += 1;
        self.stats.first_malformed.get_or_insert(at);
        self.stats.last_malformed = Some(at);
    }

    /// The next frame of the log (recorded time + shift), rewinding at the
    /// end when looping; `None` at the end.
    fn next_frame(&mut self) -> Result<Option<(u64, CanFrame)>, Error> {
        loop {
            let read = self.read_line().map_err(|error| self.read_error(error))?;
            match read {
                LineRead::Eof => {
                    self.stats.passes += 1;
                    if !self.options.looping || self.frames_this_pass == 0 {
                        self.finished = true;
                        return Ok(None);
                    }
                    let span = self.last_recorded_ns.saturating_sub(self.first_recorded_ns.unwrap_or(0));
                    self.shift_ns = self.shift_ns.saturating_add(span).saturating_add(self.options.loop_gap_ns);
                    self.frames_this_pass = 0;
                    self.line_number = 0;
                    self.reader.seek(SeekFrom::Start(0)).map_err(|error| self.read_error(error))?;
                    continue;
                }
                LineRead::TooLong => {
                    self.line_number += 1;
                    self.stats.lines += 1;
                    self.malformed(MalformedLine::TooLong);
                    continue;
                }
                LineRead::Line => {
                    self.line_number += 1;
                    self.stats.lines += 1;
                }
            }
            if self.line.iter().all(u8::is_ascii_whitespace) {
                continue;
            }
            let parsed = parse_line(&self.line).map(|record| {
                let wanted = self.options.interface.as_deref().is_none_or(|wanted| wanted == record.interface);
                (record.timestamp_ns, record.frame, wanted)
            });
            match parsed {
                Err(kind) => self.malformed(kind),
                Ok((_, _, false)) => self.stats.other_interface += 1,
                Ok((recorded_ns, frame, true)) => {
                    if self.stats.passes == 0 {
                        self.first_recorded_ns.get_or_insert(recorded_ns);
                        self.last_recorded_ns = self.last_recorded_ns.max(recorded_ns);
                    }
                    self.frames_this_pass += 1;
                    return Ok(Some((recorded_ns.saturating_add(self.shift_ns), frame)));
                }
            }
        }
    }
}

impl<R: BufRead + Seek, C: Clock> Source for CandumpSource<R, C> {
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, Error> {
        let now = self.clock.now_ns();
        let mut count = 0;
        while count < out.len() {
            let (log_ns, frame) = match self.pending.take() {
                Some(pending) => pending,
                None => match self.next_frame()? {
                    Some(next) => next,
                    None => break,
                },
            };
            let (wall0, log0) = *self.origin.get_or_insert((now, log_ns));
            let due_ns = wall0.saturating_add(log_ns.saturating_sub(log0));
            let timestamp_ns = match self.options.pace {
                Pace::Recorded => {
                    if due_ns > now {
                        self.pending = Some((log_ns, frame));
                        break;
                    }
                    due_ns
                }
                Pace::AsFastAsPossible => now,
            };
            out[count] = ReceivedFrame {
                timestamp_ns: match self.options.timestamps {
                    ReplayTimestamps::Rebased => timestamp_ns,
                    ReplayTimestamps::Recorded => log_ns,
                },
                frame,
            };
            count += 1;
        }
        self.stats.frames += count as u64;
        Ok(count)
    }

    fn is_finished(&self) -> bool {
        self.finished && self.pending.is_none()
    }

    fn name(&self) -> &str {
        &self.name
    }
}

/// Records frames as a `candump -l` log: a [`Sink`] for valve commands
/// during tests, or a recorder of received traffic.
pub struct CandumpWriter<W: Write, C = SystemClock> {
    writer: W,
    interface: String,
    clock: C,
}

impl<W: Write> CandumpWriter<W, SystemClock> {
    /// Writes lines for `interface` to `writer`, stamped with the system clock.
    pub fn new(writer: W, interface: impl Into<String>) -> Self {
        Self::with_clock(writer, interface, SystemClock)
    }
}

impl<W: Write, C: Clock> CandumpWriter<W, C> {
    /// As [`CandumpWriter::new`] with timestamps from `clock`.
    pub fn with_clock(writer: W, interface: impl Into<String>, clock: C) -> Self {
        Self { writer, interface: interface.into(), clock }
    }

    /// Writes a received frame with its own timestamp.
    pub fn write_received(&mut self, received: &ReceivedFrame) -> Result<(), Error> {
        write_line(&mut self.writer, received.timestamp_ns, &self.interface, &received.frame)
            .map_err(|source| Error::SinkWrite { target: self.interface.clone(), source })
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.writer
    }
}

impl<W: Write, C: Clock> Sink for CandumpWriter<W, C> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), Error> {
        let received = ReceivedFrame { timestamp_ns: self.clock.now_ns(), frame: *frame };
        self.write_received(&received)
    }

    fn flush(&mut self) -> Result<(), Error> {
        self.writer.flush().map_err(|source| Error::SinkWrite { target: self.interface.clone(), source })
    }
}

#[cfg(test)]
mod tests {
    use std::cell::Cell;
    use std::io::Cursor;

    use proptest::prelude::*;

    use super::*;
    use crate::frame::{FD_FLAG_BRS, FD_FLAG_ESI};

    /// A clock the test moves by hand.
    struct ManualClock(Cell<u64>);

    impl Clock for ManualClock {
        fn now_ns(&self) -> u64 {
            self.0.get()
        }
    }

    fn record(line: &str) -> CandumpRecord<'_> {
        parse_line(line.as_bytes()).unwrap_or_else(|kind| panic!("{line}: {kind}"))
    }

    #[test]
    fn parses_literal_lines() {
        let classic = record("(1700000000.123456) can0 181#0011223344556677");
        assert_eq!(classic.timestamp_ns, 1_700_000_000_123_456_000);
        assert_eq!(classic.interface, "can0");
        assert_eq!(classic.frame.id(), CanId::standard(0x181).unwrap());
        assert_eq!(classic.frame.kind(), FrameKind::Classic);
        assert_eq!(classic.frame.data(), [0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66, 0x77]);

        let extended = record("(1700000000.000001) vcan1 12345678#DEADbeef\r\n");
        assert_eq!(extended.frame.id(), CanId::extended(0x1234_5678).unwrap());
        assert_eq!(extended.frame.data(), [0xDE, 0xAD, 0xBE, 0xEF]);

        let extended_low = record("(1.5) can0 00000181#");
        assert_eq!(extended_low.frame.id(), CanId::extended(0x181).unwrap());
        assert_eq!(extended_low.timestamp_ns, 1_500_000_000);
        assert!(extended_low.frame.is_empty());

        let fd = record("(1700000000.123456) can0 181##3001122334455667788990011");
        assert_eq!(fd.frame.kind(), FrameKind::Fd);
        assert_eq!(fd.frame.fd_flags(), FD_FLAG_BRS | FD_FLAG_ESI);
        assert_eq!(fd.frame.len(), 12);

        let remote = record("(1700000000.123456) can0 123#R4");
        assert_eq!((remote.frame.kind(), remote.frame.len()), (FrameKind::Remote, 4));
        assert_eq!(record("(0.0) can0 123#R").frame.len(), 0);

        let error = record("(1700000000.123456) can0 20000080#0000000000000000");
        assert_eq!(error.frame.kind(), FrameKind::Error);
        assert_eq!(error.frame.error_class(), Some(0x80));

        let dotted = record("(1.000000) can0 181#00.11.22");
        assert_eq!(dotted.frame.data(), [0x00, 0x11, 0x22]);
        let raw_dlc = record("(1.000000) can0 181#0011223344556677_C");
        assert_eq!(raw_dlc.frame.len(), 8);
        let marked = record("(1.000000) can0 181#00 R");
        assert_eq!(marked.frame.len(), 1);
    }

    #[test]
    fn rejects_malformed_lines_by_kind() {
        let cases = [
            ("", MalformedLine::MissingTimestamp),
            ("can0 181#00", MalformedLine::MissingTimestamp),
            ("(1700000000) can0 181#00", MalformedLine::BadTimestamp),
            ("(17x0.1) can0 181#00", MalformedLine::BadTimestamp),
            ("(1.1234567890) can0 181#00", MalformedLine::BadTimestamp),
            ("(99999999999999999999.1) can0 181#00", MalformedLine::BadTimestamp),
            ("(1.0)", MalformedLine::MissingInterface),
            ("(1.0) can0", MalformedLine::MissingFrame),
            ("(1.0) can0 0181#00", MalformedLine::BadId),
            ("(1.0) can0 800#00", MalformedLine::BadId),
            ("(1.0) can0 G81#00", MalformedLine::BadId),
            ("(1.0) can0 181", MalformedLine::BadId),
            ("(1.0) can0 C0000000#00", MalformedLine::BadId),
            ("(1.0) can0 181#001", MalformedLine::BadData),
            ("(1.0) can0 181#0G", MalformedLine::BadData),
            ("(1.0) can0 181#001122334455667788", MalformedLine::BadLength),
            ("(1.0) can0 181##0001122334455667788", MalformedLine::BadLength),
            ("(1.0) can0 181##", MalformedLine::BadData),
            ("(1.0) can0 181#R9", MalformedLine::BadLength),
            ("(1.0) can0 181#RX", MalformedLine::BadData),
            ("(1.0) can0 181#0011_C", MalformedLine::BadData),
            ("(1.0) can0 181#00 extra", MalformedLine::TrailingText),
            ("(1.0) can0 181#00 R T", MalformedLine::TrailingText),
        ];
        for (line, kind) in cases {
            assert_eq!(parse_line(line.as_bytes()), Err(kind), "{line}");
        }
    }

    #[test]
    fn write_line_round_trips() {
        let id = CanId::standard(0x181).unwrap();
        let frames = [
            CanFrame::classic(id, &[1, 2, 3]).unwrap(),
            CanFrame::classic(CanId::extended(0x1ABC_DEF0).unwrap(), &[]).unwrap(),
            CanFrame::fd(id, &[0xAB; 16], FD_FLAG_BRS).unwrap(),
            CanFrame::remote(id, 3).unwrap(),
            CanFrame::remote(id, 0).unwrap(),
            CanFrame::error(0x0004, &[0, 8, 0, 0, 0, 0, 0, 0]).unwrap(),
        ];
        let mut text = Vec::new();
        for frame in &frames {
            write_line(&mut text, 1_700_000_000_123_456_000, "can0", frame).unwrap();
        }
        let text = String::from_utf8(text).unwrap();
        assert!(text.starts_with("(1700000000.123456) can0 181#010203\n"), "{text}");
        assert!(text.contains(" 181##1ABAB"), "{text}");
        assert!(text.contains(" 20000004#0008"), "{text}");
        for (line, frame) in text.lines().zip(&frames) {
            let parsed = record(line);
            assert_eq!(parsed.frame, *frame, "{line}");
            assert_eq!(parsed.timestamp_ns, 1_700_000_000_123_456_000);
        }
    }

    const LOG: &str = "\
(1000.000000) can0 181#01
(1000.010000) can0 181#02
garbage line
(1000.020000) can1 181#03

(1000.030000) can0 181#04
";

    #[test]
    fn replays_as_fast_as_possible_and_counts_malformed_lines() {
        let options = CandumpOptions {
            pace: Pace::AsFastAsPossible,
            interface: Some("can0".into()),
            ..CandumpOptions::default()
        };
        let clock = ManualClock(Cell::new(5_000));
        let mut source = CandumpSource::new(Cursor::new(LOG), "log", options, &clock);
        let mut out = [ReceivedFrame::EMPTY; 2];
        assert_eq!(source.poll(&mut out).unwrap(), 2);
        assert_eq!(out[1].frame.data(), [2]);
        assert_eq!(out[1].timestamp_ns, 5_000, "rebased to the poll time");
        assert_eq!(source.poll(&mut out).unwrap(), 1);
        assert_eq!(out[0].frame.data(), [4]);
        assert_eq!(source.poll(&mut out).unwrap(), 0);
        assert!(source.is_finished());
        let stats = source.stats();
        assert_eq!((stats.frames, stats.malformed, stats.other_interface), (3, 1, 1));
        assert_eq!(stats.first_malformed, Some(MalformedAt { line: 3, kind: MalformedLine::MissingTimestamp }));
        assert_eq!(stats.lines, 6);
    }

    #[test]
    fn replays_at_recorded_pace() {
        let options = CandumpOptions { interface: Some("can0".into()), ..CandumpOptions::default() };
        let clock = ManualClock(Cell::new(1_000_000_000));
        let mut source = CandumpSource::new(Cursor::new(LOG), "log", options, &clock);
        let mut out = [ReceivedFrame::EMPTY; 8];
        // At the start only the first frame is due.
        assert_eq!(source.poll(&mut out).unwrap(), 1);
        assert_eq!(out[0].timestamp_ns, 1_000_000_000);
        clock.0.set(1_009_000_000);
        assert_eq!(source.poll(&mut out).unwrap(), 0);
        clock.0.set(1_010_000_000);
        assert_eq!(source.poll(&mut out).unwrap(), 1);
        assert_eq!(out[0].timestamp_ns, 1_010_000_000);
        clock.0.set(1_100_000_000);
        assert_eq!(source.poll(&mut out).unwrap(), 1);
        assert_eq!(out[0].timestamp_ns, 1_030_000_000, "rebased to when it became due");
        assert!(source.is_finished());
    }

    #[test]
    fn loops_with_increasing_recorded_timestamps() {
        let options = CandumpOptions {
            pace: Pace::AsFastAsPossible,
            looping: true,
            timestamps: ReplayTimestamps::Recorded,
            interface: Some("can0".into()),
            loop_gap_ns: 5_000_000,
            ..CandumpOptions::default()
        };
        let mut source = CandumpSource::new(Cursor::new(LOG), "log", options, SystemClock);
        let mut out = [ReceivedFrame::EMPTY; 7];
        assert_eq!(source.poll(&mut out).unwrap(), 7);
        let stamps: Vec<u64> = out.iter().map(|frame| frame.timestamp_ns).collect();
        assert!(stamps.windows(2).all(|pair| pair[0] < pair[1]), "{stamps:?}");
        // Second pass starts span (30 ms) + gap (5 ms) later.
        assert_eq!(stamps[3] - stamps[0], 35_000_000);
        assert_eq!(source.stats().passes, 2);
        assert!(!source.is_finished());
    }

    #[test]
    fn a_log_without_frames_ends_even_when_looping() {
        let options = CandumpOptions { looping: true, ..CandumpOptions::default() };
        let mut source = CandumpSource::from_reader(Cursor::new("nonsense\n\n"), "log", options);
        let mut out = [ReceivedFrame::EMPTY; 4];
        assert_eq!(source.poll(&mut out).unwrap(), 0);
        assert!(source.is_finished());
        assert_eq!(source.stats().malformed, 1);
    }

    #[test]
    fn long_lines_are_capped_and_skipped() {
        let long = format!("(1.0) can0 181#{}\n(2.0) can0 181#AA\n", "00".repeat(400));
        let options = CandumpOptions { pace: Pace::AsFastAsPossible, max_line_len: 64, ..CandumpOptions::default() };
        // A tiny BufReader capacity makes the line span many buffer fills.
        let reader = BufReader::with_capacity(7, Cursor::new(long.into_bytes()));
        let mut source = CandumpSource::from_reader(reader, "log", options);
        let mut out = [ReceivedFrame::EMPTY; 4];
        assert_eq!(source.poll(&mut out).unwrap(), 1);
        assert_eq!(out[0].frame.data(), [0xAA]);
        assert_eq!(source.stats().last_malformed, Some(MalformedAt { line: 1, kind: MalformedLine::TooLong }));
        assert!(source.line.capacity() <= 64 + 7, "the line buffer stays capped");
    }

    #[test]
    fn missing_log_file_names_the_path() {
        let error =
            CandumpSource::open("/nonexistent/dir/log.txt", CandumpOptions::default()).err().expect("no such file");
        assert!(error.to_string().contains("/nonexistent/dir/log.txt"), "{error}");
    }

    #[test]
    fn writer_sink_records_lines() {
        let clock = ManualClock(Cell::new(2_000_000_123_000));
        let mut writer = CandumpWriter::with_clock(Vec::new(), "can0", &clock);
        let frame = CanFrame::classic(CanId::standard(0x201).unwrap(), &[0x10]).unwrap();
        writer.send(&frame).unwrap();
        writer.flush().unwrap();
        assert_eq!(writer.into_inner(), b"(2000.000123) can0 201#10\n");
    }

    /// The data parser as first written (filter separators, then pairs): the reference the
    /// fast path of [`parse_data`] must agree with.
    fn reference_parse_data(text: &[u8]) -> Result<Vec<u8>, MalformedLine> {
        let mut out = Vec::new();
        let mut digits = text.iter().filter(|byte| **byte != b'.');
        while let Some(high) = digits.next() {
            let low = digits.next().ok_or(MalformedLine::BadData)?;
            let value = hex_digit(*high).zip(hex_digit(*low)).ok_or(MalformedLine::BadData)?;
            if out.len() == FD_MAX_LEN {
                return Err(MalformedLine::BadLength);
            }
            out.push((value.0 << 4) | value.1);
        }
        Ok(out)
    }

    #[test]
    fn decimal_digits_at_the_overflow_boundary() {
        assert_eq!(decimal(b"18446744073709551615"), Some(u64::MAX));
        assert_eq!(decimal(b"18446744073709551616"), None);
        assert_eq!(decimal(b"9999999999999999999"), Some(9_999_999_999_999_999_999));
        assert_eq!(decimal(b"00000000000000000000001"), Some(1));
        assert_eq!(decimal(b"12a"), None);
        assert_eq!(decimal(b""), Some(0));
    }

    proptest! {
        #[test]
        fn parse_data_agrees_with_the_reference(token in "[0-9A-Fa-fG.]{0,140}") {
            let mut data = [0_u8; FD_MAX_LEN];
            let fast = parse_data(token.as_bytes(), &mut data).map(|n| data[..n].to_vec());
            prop_assert_eq!(&fast, &reference_parse_data(token.as_bytes()));
            if let Ok(bytes) = &fast {
                prop_assert!(data[bytes.len()..].iter().all(|b| *b == 0), "bytes after the data are zero");
            }
        }

        #[test]
        fn random_bytes_never_panic_the_parser(line in proptest::collection::vec(any::<u8>(), 0..200)) {
            let _ = parse_line(&line);
        }

        #[test]
        fn random_frame_tokens_never_panic(token in "[0-9A-Fa-f#R_.]{0,150}") {
            let _ = parse_frame(token.as_bytes());
        }

        #[test]
        fn random_logs_never_panic_the_source(log in proptest::collection::vec(any::<u8>(), 0..2000)) {
            let options = CandumpOptions {
                pace: Pace::AsFastAsPossible,
                looping: true,
                max_line_len: 80,
                ..CandumpOptions::default()
            };
            let mut source = CandumpSource::from_reader(Cursor::new(log), "fuzz", options);
            let mut out = [ReceivedFrame::EMPTY; 16];
            for _ in 0..4 {
                let _ = source.poll(&mut out);
            }
        }

        #[test]
        fn written_lines_parse_back(
            id in 0_u32..=0x7FF,
            data in proptest::collection::vec(any::<u8>(), 0..=8),
            seconds in 0_u64..4_000_000_000,
            micros in 0_u64..1_000_000,
        ) {
            let frame = CanFrame::classic(CanId::standard(id as u16).unwrap(), &data).unwrap();
            let timestamp_ns = seconds * 1_000_000_000 + micros * 1_000;
            let mut text = Vec::new();
            write_line(&mut text, timestamp_ns, "can0", &frame).unwrap();
            let parsed = parse_line(&text).unwrap();
            prop_assert_eq!(parsed.frame, frame);
            prop_assert_eq!(parsed.timestamp_ns, timestamp_ns);
        }
    }
}
