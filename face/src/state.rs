//! The latest state of every support of every support PC on the face, as the surface sees it.
//!
//! [`FaceState`] is plain data without locks or clocks: the ingest path applies decoded messages
//! to it (`apply_*`, [`FaceState::set_online`]) with the receipt time, the web side takes
//! serialisable views of it ([`FaceState::snapshot`], [`FaceState::metrics`]) with the current
//! time. The service wraps it in one mutex; every method is short and allocation-free on the
//! per-sample path (an attitude sample overwrites the PC's support rows in place), so the lock is
//! never held for long.
//!
//! What is tracked per PC (by name, the `<pc>` chunk of the key expression):
//! - online flag from the PC's Zenoh liveliness token, and since when;
//! - the latest attitude of each of its supports and when it was received; a PC without an
//!   attitude for longer than the stale time shows its supports as [`SupportState::Stale`];
//! - its active alarms (from `shieldpose alarm`'s raise/clear records);
//! - a summary of its daemon's latest [`DaemonStats`];
//! - link metrics per stream (attitude, alarm, stats, target): messages received, samples lost (gaps in the wire
//!   sequence within one bridge session; a new session id resets the count without counting a
//!   loss), duplicates/out-of-order messages (not applied), and a bounded latency histogram of
//!   receipt time minus the daemon's sample time.
//!
//! Supports are ordered along the face by support id. Ids are unique across the face; if two PCs
//! report the same id both are kept and flagged as a conflict.

use std::collections::{BTreeMap, HashMap, HashSet};

use serde::Serialize;
use shieldpose_bridge::wire::WireHeader;
use shieldpose_shm_types::{
    AlarmRecord, AlarmRule, AlarmTransition, DaemonStats, FaceAttitude, SolverOutcome, SupportStatus, TimingSummary,
};

/// Most support PCs tracked. Names come from the network, so the map is bounded; messages of
/// further PCs are counted in [`FaceSnapshot::rejected_pcs`] and otherwise ignored.
pub const MAX_PCS: usize = 256;

/// Most active alarms kept per PC (13 rules on 255 supports need 3315). Raises beyond it are
/// rejected, so a misbehaving publisher cannot grow the map without bound.
pub const MAX_ALARMS_PER_PC: usize = 4096;

/// Longest decode error message kept per PC (the text of the last error, for display).
const MAX_ERROR_TEXT: usize = 240;

/// Length of one latency window; the reported percentiles cover the last one to two windows.
pub const LATENCY_WINDOW_NS: u64 = 60_000_000_000;

/// Display state of one support, in order of precedence.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SupportState {
    /// Fresh data, no active alarm of this support.
    Ok,
    /// At least one alarm of this support (on its PC) is active.
    Alarm,
    /// The PC's last attitude is older than the stale time: the values are the last known ones.
    Stale,
    /// The PC's liveliness token is gone (or was never seen): its bridge is not on the network.
    Offline,
}

impl SupportState {
    /// The name used in JSON and in the page's `data-state` attribute.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Ok => "ok",
            Self::Alarm => "alarm",
            Self::Stale => "stale",
            Self::Offline => "offline",
        }
    }
}

/// Name of a solver outcome code (`unknown` for a code this version does not know).
pub const fn solver_outcome_name(code: u8) -> &'static str {
    match SolverOutcome::from_code(code) {
        Some(SolverOutcome::NotRun) => "not_run",
        Some(SolverOutcome::Converged) => "converged",
        Some(SolverOutcome::IterationLimit) => "iteration_limit",
        Some(SolverOutcome::NearSingular) => "near_singular",
        Some(SolverOutcome::NoSolution) => "no_solution",
        None => "unknown",
    }
}

/// Name of an alarm rule code: the rule's stable name, or `rule_<code>` for a code this version
/// does not know (such records are rejected by [`FaceState::apply_alarm`], but stored history may
/// hold them).
pub fn rule_name(code: u16) -> String {
    AlarmRule::from_code(code).map_or_else(|| format!("rule_{code}"), |rule| rule.name().to_string())
}

// ---------------------------------------------------------------------------------------------
// Link metrics
// ---------------------------------------------------------------------------------------------

/// Sequence bookkeeping and counters of one stream of one PC.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct StreamMetrics {
    /// Messages received (decoded), including duplicates.
    pub received: u64,
    /// Messages missing between two received ones of the same bridge session.
    pub lost: u64,
    /// Messages whose sequence was not above the last one of their session (duplicate or
    /// reordered); counted and not applied.
    pub out_of_order: u64,
    /// Bridge sessions seen (1 after the first message; each new session id adds one).
    pub sessions: u64,
    /// The current bridge session id.
    pub session_id: Option<u64>,
    /// The last accepted sequence number of the current session.
    pub last_sequence: u64,
    /// Receipt time (unix ns) of the last message.
    pub last_received_ns: Option<u64>,
}

impl StreamMetrics {
    /// Counts a message; returns `true` when it is newer than everything seen of its session (or
    /// opens a new session) and should be applied.
    pub fn accept(&mut self, session_id: u64, sequence: u64, recv_ns: u64) -> bool {
        self.received += 1;
        self.last_received_ns = Some(recv_ns);
        match self.session_id {
            Some(current) if current == session_id => {
                if sequence > self.last_sequence {
                    self.lost = self.lost.saturating_add(sequence - self.last_sequence - 1);
                    self.last_sequence = sequence;
                    true
                } else {
                    self.out_of_order += 1;
                    false
                }
            }
            _ => {
                self.sessions += 1;
                self.session_id = Some(session_id);
                self.last_sequence = sequence;
                true
            }
        }
    }
}

/// Sub-buckets per octave of [`LatencyHistogram`] (bucket width ~9 %).
const SUB_BUCKETS: u32 = 8;
/// Octaves covered above 1 us: up to 2^28 us (~4.5 min); larger values land in the last bucket.
const OCTAVES: u32 = 28;
/// Buckets: one for 0 us, then `SUB_BUCKETS` per octave.
const BUCKETS: usize = (SUB_BUCKETS * OCTAVES + 1) as usize;

/// A fixed-size histogram of latencies in microseconds with log-spaced buckets (8 per octave,
/// 1 us to ~4.5 min): constant memory whatever the rate, ~9 % resolution, exact maximum.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LatencyHistogram {
    counts: [u64; BUCKETS],
    samples: u64,
    max_us: u64,
}

impl Default for LatencyHistogram {
    fn default() -> Self {
        Self { counts: [0; BUCKETS], samples: 0, max_us: 0 }
    }
}

impl LatencyHistogram {
    fn bucket(us: u64) -> usize {
        if us == 0 {
            0
        } else {
            let index = ((us as f64).log2() * f64::from(SUB_BUCKETS)).floor() as usize + 1;
            index.min(BUCKETS - 1)
        }
    }

    /// Upper edge of bucket `index` in microseconds.
    fn upper_us(index: usize) -> f64 {
        if index == 0 { 0.0 } else { (index as f64 / f64::from(SUB_BUCKETS)).exp2() }
    }

    /// Adds one latency.
    pub fn record(&mut self, us: u64) {
        self.counts[Self::bucket(us)] += 1;
        self.samples += 1;
        self.max_us = self.max_us.max(us);
    }

    /// Empties the histogram.
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Number of latencies recorded.
    pub const fn samples(&self) -> u64 {
        self.samples
    }

    /// Percentiles over `self` and `other` together (`q` in 0..=1 each).
    fn merged_quantiles(&self, other: &Self, qs: [f64; 2]) -> [f64; 2] {
        let total = self.samples + other.samples;
        let max = self.max_us.max(other.max_us) as f64;
        let mut out = [0.0; 2];
        if total == 0 {
            return out;
        }
        for (slot, q) in out.iter_mut().zip(qs) {
            let rank = ((q * total as f64).ceil() as u64).clamp(1, total);
            let mut seen = 0;
            for index in 0..BUCKETS {
                seen += self.counts[index] + other.counts[index];
                if seen >= rank {
                    *slot = Self::upper_us(index).min(max);
                    break;
                }
            }
        }
        out
    }

    /// Summary of this histogram alone.
    pub fn summary(&self) -> LatencySummary {
        let [p50, p99] = self.merged_quantiles(&Self::default(), [0.5, 0.99]);
        LatencySummary { samples: self.samples, p50_us: p50, p99_us: p99, max_us: self.max_us as f64, negative: 0 }
    }
}

/// p50/p99/max of a latency, in microseconds (all 0 without samples).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct LatencySummary {
    /// Latencies in the summary.
    pub samples: u64,
    /// Median (upper edge of its bucket, at most the maximum).
    pub p50_us: f64,
    /// 99th percentile (upper edge of its bucket, at most the maximum).
    pub p99_us: f64,
    /// Largest latency.
    pub max_us: f64,
    /// Samples whose daemon time was after the receipt time (the PC's clock is ahead of the
    /// surface's); they count as 0 us in the histogram.
    pub negative: u64,
}

/// Latency over a sliding window: two [`LatencyHistogram`]s, the current and the previous
/// [`LATENCY_WINDOW_NS`], so the figures follow changes within a minute or two.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LatencyWindow {
    current: LatencyHistogram,
    previous: LatencyHistogram,
    window_start_ns: Option<u64>,
    negative_current: u64,
    negative_previous: u64,
}

impl LatencyWindow {
    fn rotate(&mut self, now_ns: u64) {
        match self.window_start_ns {
            None => self.window_start_ns = Some(now_ns),
            Some(start) if now_ns.saturating_sub(start) >= 2 * LATENCY_WINDOW_NS => {
                self.previous.clear();
                self.current.clear();
                self.negative_previous = 0;
                self.negative_current = 0;
                self.window_start_ns = Some(now_ns);
            }
            Some(start) if now_ns.saturating_sub(start) >= LATENCY_WINDOW_NS => {
                std::mem::swap(&mut self.previous, &mut self.current);
                self.current.clear();
                self.negative_previous = self.negative_current;
                self.negative_current = 0;
                self.window_start_ns = Some(start + LATENCY_WINDOW_NS);
            }
            Some(_) => {}
        }
    }

    /// Records `recv_ns - sample_ns` at receipt time `recv_ns`.
    pub fn record(&mut self, recv_ns: u64, sample_ns: u64) {
        self.rotate(recv_ns);
        if sample_ns > recv_ns {
            self.negative_current += 1;
            self.current.record(0);
        } else {
            self.current.record((recv_ns - sample_ns) / 1000);
        }
    }

    /// p50/p99/max over the current and the previous window, as of `now_ns`.
    pub fn summary(&self, now_ns: u64) -> LatencySummary {
        let empty = LatencyHistogram::default();
        let (current, previous, negative) = match self.window_start_ns {
            Some(start) if now_ns.saturating_sub(start) >= 2 * LATENCY_WINDOW_NS => (&empty, &empty, 0),
            Some(start) if now_ns.saturating_sub(start) >= LATENCY_WINDOW_NS => {
                (&empty, &self.current, self.negative_current)
            }
            _ => (&self.current, &self.previous, self.negative_current + self.negative_previous),
        };
        let [p50, p99] = current.merged_quantiles(previous, [0.5, 0.99]);
        LatencySummary {
            samples: current.samples + previous.samples,
            p50_us: p50,
            p99_us: p99,
            max_us: current.max_us.max(previous.max_us) as f64,
            negative,
        }
    }
}

/// Link metrics of one PC.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LinkMetrics {
    /// Attitude stream.
    pub attitude: StreamMetrics,
    /// Alarm stream.
    pub alarm: StreamMetrics,
    /// Stats stream.
    pub stats: StreamMetrics,
    /// Target stream.
    pub target: StreamMetrics,
    /// Receipt time minus [`FaceAttitude::wall_clock_ns`] of the attitude samples.
    pub latency: LatencyWindow,
    /// Payloads that failed to decode (never applied).
    pub decode_errors: u64,
    /// The last decode error's text.
    pub last_decode_error: Option<String>,
    /// When it happened (unix ns).
    pub last_decode_error_ns: Option<u64>,
    /// Records that decoded but were rejected (unknown alarm rule or transition code, full
    /// alarm table).
    pub rejected: u64,
}

// ---------------------------------------------------------------------------------------------
// Per-PC state
// ---------------------------------------------------------------------------------------------

/// The latest values of one support, as received.
#[derive(Debug, Clone, Copy, PartialEq)]
struct SupportLatest {
    support_id: u16,
    solver_outcome: u8,
    status: u32,
    height_mm: f64,
    pitch_deg: f64,
    front_column_mm: f64,
    rear_column_mm: f64,
    front_pressure_mpa: f64,
    rear_pressure_mpa: f64,
    roof_load_kn: f64,
}

/// An active alarm.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ActiveAlarm {
    raised_ns: u64,
    received_ns: u64,
    value: f64,
    limit: f64,
    cycle: u64,
}

#[derive(Debug, Clone, Default)]
struct PcState {
    online: bool,
    since_ns: Option<u64>,
    last_attitude_ns: Option<u64>,
    cycle: u64,
    sample_wall_ns: u64,
    supports: Vec<SupportLatest>,
    stats: Option<StatsSummary>,
    link: LinkMetrics,
    /// Stale flag as of the last [`FaceState::tick`].
    stale_mark: bool,
}

impl PcState {
    fn is_stale(&self, now_ns: u64, stale_ns: u64) -> bool {
        self.last_attitude_ns.is_none_or(|t| now_ns.saturating_sub(t) > stale_ns)
    }
}

/// Summary of a PC's latest [`DaemonStats`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StatsSummary {
    /// When the surface received it (unix ns).
    pub received_ns: u64,
    /// End of the daemon's statistics interval (the daemon's clock, unix ns).
    pub wall_clock_ns: u64,
    /// Statistics sample number.
    pub sequence: u64,
    /// Supports the daemon serves.
    pub supports_in_use: u32,
    /// Cycles since daemon start.
    pub cycles_total: u64,
    /// CAN frames since daemon start.
    pub frames_total: u64,
    /// CAN frames per second over the interval.
    pub frames_per_s: f64,
    /// Rejected CAN frames of every kind since start.
    pub decode_errors_total: u64,
    /// Frame source errors since start.
    pub source_errors_total: u64,
    /// Signals older than the daemon's stale time.
    pub stale_sensors: u32,
    /// Signals never received.
    pub missing_sensors: u32,
    /// Supports flagged stale.
    pub stale_supports: u32,
    /// Supports flagged missing.
    pub missing_supports: u32,
    /// Cycle work time over the interval.
    pub cycle_work_us: TimingUs,
    /// Frame receipt to publish over the interval.
    pub input_to_publish_us: TimingUs,
    /// Cycle deadline misses since start.
    pub deadline_misses_total: u64,
    /// Deadline misses in the interval.
    pub interval_deadline_misses: u64,
    /// Solves that did not converge since start.
    pub solver_failures_total: u64,
}

/// A [`TimingSummary`] in microseconds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TimingUs {
    /// Measurements in the interval.
    pub samples: u64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl From<TimingSummary> for TimingUs {
    fn from(t: TimingSummary) -> Self {
        Self { samples: t.samples, p50: t.p50_ns as f64 / 1e3, p99: t.p99_ns as f64 / 1e3, max: t.max_ns as f64 / 1e3 }
    }
}

impl StatsSummary {
    fn new(stats: &DaemonStats, received_ns: u64) -> Self {
        Self {
            received_ns,
            wall_clock_ns: stats.wall_clock_ns,
            sequence: stats.sequence,
            supports_in_use: stats.supports_in_use,
            cycles_total: stats.cycles_total,
            frames_total: stats.frames_total,
            frames_per_s: stats.frames_per_s,
            decode_errors_total: stats.decode_errors_total.iter().fold(0_u64, |a, &b| a.saturating_add(b)),
            source_errors_total: stats.source_errors_total,
            stale_sensors: stats.stale_sensors,
            missing_sensors: stats.missing_sensors,
            stale_supports: stats.stale_supports,
            missing_supports: stats.missing_supports,
            cycle_work_us: stats.cycle_work.into(),
            input_to_publish_us: stats.input_to_publish.into(),
            deadline_misses_total: stats.deadline_misses_total,
            interval_deadline_misses: stats.interval_deadline_misses,
            solver_failures_total: stats.solver_failures_total,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Outcomes of applying messages
// ---------------------------------------------------------------------------------------------

/// What [`FaceState::apply_attitude`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AttitudeOutcome {
    /// The PC's supports were replaced by the sample's.
    Applied,
    /// Not applied: its sequence is not newer than the last one of its session.
    OutOfOrder,
    /// Not applied: the PC table is full ([`MAX_PCS`]).
    TooManyPcs,
}

/// What [`FaceState::apply_alarm`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlarmOutcome {
    /// A new active alarm.
    Raised,
    /// A raise of an alarm that was already active (its values were updated).
    Refreshed,
    /// An active alarm cleared.
    Cleared,
    /// A clear of an alarm that was not active here (raised before the surface started).
    ClearedUnknown,
    /// Not applied; the reason.
    Rejected(&'static str),
}

impl AlarmOutcome {
    /// `true` when the record is a genuine transition worth storing in the history.
    pub const fn is_transition(self) -> bool {
        !matches!(self, Self::Rejected(_))
    }
}

// ---------------------------------------------------------------------------------------------
// Views (what the JSON API and the page show)
// ---------------------------------------------------------------------------------------------

/// One support as shown.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SupportView {
    /// Support id (position along the face).
    pub support_id: u16,
    /// The PC that reports it.
    pub pc: String,
    /// Display state: `ok`, `alarm`, `stale` or `offline`.
    pub state: &'static str,
    /// Support height (NaN, shown as `null`, without geometry).
    pub height_mm: f64,
    /// Canopy pitch, positive head-up.
    pub pitch_deg: f64,
    /// Front column group length.
    pub front_column_mm: f64,
    /// Rear column group length.
    pub rear_column_mm: f64,
    /// Front column group pressure.
    pub front_pressure_mpa: f64,
    /// Rear column group pressure.
    pub rear_pressure_mpa: f64,
    /// Roof-load resultant.
    pub roof_load_kn: f64,
    /// Names of the daemon's status flags that are set ([`SupportStatus::names`]).
    pub status: Vec<&'static str>,
    /// The raw status bits (kept so that flags unknown to this version are not lost).
    pub status_bits: u32,
    /// The solver outcome's name.
    pub solver_outcome: &'static str,
    /// Daemon cycle of the sample.
    pub cycle: u64,
    /// The daemon's publish time of the sample (its clock, unix ns).
    pub wall_clock_ns: u64,
    /// When the surface received the sample (unix ns).
    pub received_ns: u64,
    /// Rules of this support's active alarms.
    pub alarms: Vec<&'static str>,
    /// Another PC reports the same support id.
    pub conflict: bool,
}

/// One active alarm as shown.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlarmView {
    /// The PC whose alarm service raised it.
    pub pc: String,
    /// Rule name.
    pub rule: &'static str,
    /// Rule code.
    pub rule_code: u16,
    /// Support id, 0 for a face-wide alarm of the PC.
    pub support_id: u16,
    /// Measured value at the raise (rule's unit; NaN, shown as `null`, when none).
    pub value: f64,
    /// Raise limit it was compared with.
    pub limit: f64,
    /// Attitude cycle of the raise (`u64::MAX` when not tied to a sample).
    pub cycle: u64,
    /// When it was raised (the alarm tool's clock, unix ns).
    pub raised_ns: u64,
    /// When the surface received the raise (unix ns).
    pub received_ns: u64,
}

/// One stream's metrics as shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct StreamView {
    /// Messages received.
    pub received: u64,
    /// Messages lost (sequence gaps within a session).
    pub lost: u64,
    /// Duplicates or reordered messages (not applied).
    pub out_of_order: u64,
    /// Bridge sessions seen.
    pub sessions: u64,
    /// Current bridge session id.
    pub session_id: Option<u64>,
    /// Last accepted sequence.
    pub last_sequence: u64,
    /// Receipt time of the last message (unix ns).
    pub last_received_ns: Option<u64>,
}

impl From<&StreamMetrics> for StreamView {
    fn from(m: &StreamMetrics) -> Self {
        Self {
            received: m.received,
            lost: m.lost,
            out_of_order: m.out_of_order,
            sessions: m.sessions,
            session_id: m.session_id,
            last_sequence: m.last_sequence,
            last_received_ns: m.last_received_ns,
        }
    }
}

/// The four streams of a PC.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct StreamsView {
    /// Attitude samples.
    pub attitude: StreamView,
    /// Alarm records.
    pub alarm: StreamView,
    /// Daemon stats.
    pub stats: StreamView,
    /// Target commands.
    pub target: StreamView,
}

/// Link metrics of a PC as shown (also the `/api/metrics` rows).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LinkView {
    /// The PC.
    pub pc: String,
    /// Its liveliness state.
    pub online: bool,
    /// Messages received on all streams.
    pub received: u64,
    /// Messages lost on all streams.
    pub lost: u64,
    /// Duplicates or reordered messages on all streams.
    pub out_of_order: u64,
    /// Attitude latency (receipt time minus the daemon's sample time) over the last 1-2 minutes.
    pub latency_us: LatencySummary,
    /// Payloads that failed to decode.
    pub decode_errors: u64,
    /// The last decode error.
    pub last_decode_error: Option<String>,
    /// When it happened (unix ns).
    pub last_decode_error_ns: Option<u64>,
    /// Records rejected after decoding.
    pub rejected: u64,
    /// Per stream.
    pub streams: StreamsView,
}

/// One PC as shown.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PcView {
    /// Name (the `<pc>` chunk of its key expressions).
    pub pc: String,
    /// Liveliness token present.
    pub online: bool,
    /// When the online flag last changed (unix ns; `null` when never seen).
    pub since_ns: Option<u64>,
    /// Last attitude received (unix ns).
    pub last_attitude_ns: Option<u64>,
    /// Age of the last attitude in ms at snapshot time (`null` when none).
    pub attitude_age_ms: Option<f64>,
    /// No attitude for longer than the stale time (or never).
    pub stale: bool,
    /// Last daemon cycle received.
    pub cycle: u64,
    /// Support ids it reports, along the face.
    pub support_ids: Vec<u16>,
    /// Its active alarms.
    pub active_alarms: usize,
    /// Its daemon's latest statistics.
    pub stats: Option<StatsSummary>,
    /// Its link metrics.
    pub link: LinkView,
}

/// A support id reported by more than one PC.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ConflictView {
    /// The id.
    pub support_id: u16,
    /// The PCs that report it.
    pub pcs: Vec<String>,
}

/// Counts of supports by display state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct StateCounts {
    /// All supports.
    pub total: usize,
    /// In state ok.
    pub ok: usize,
    /// In state alarm.
    pub alarm: usize,
    /// In state stale.
    pub stale: usize,
    /// In state offline.
    pub offline: usize,
}

/// Everything the face page shows, at one instant.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FaceSnapshot {
    /// The face name (`[face] name`).
    pub face: String,
    /// Time of the snapshot (surface clock, unix ns).
    pub now_ns: u64,
    /// Change counter of the state (increases with every applied change).
    pub version: u64,
    /// Stale time in ms.
    pub stale_ms: u64,
    /// Support PCs, ordered by their first support id (PCs without supports last, by name).
    pub pcs: Vec<PcView>,
    /// Supports along the face, by support id (then PC for conflicting ids).
    pub supports: Vec<SupportView>,
    /// Active alarms, newest raise first.
    pub alarms: Vec<AlarmView>,
    /// Support ids reported by more than one PC.
    pub conflicts: Vec<ConflictView>,
    /// Supports per display state.
    pub counts: StateCounts,
    /// Messages from PCs beyond [`MAX_PCS`], ignored.
    pub rejected_pcs: u64,
}

// ---------------------------------------------------------------------------------------------
// The state
// ---------------------------------------------------------------------------------------------

/// Key of an active alarm: (PC, rule code, support id).
type AlarmKey = (String, u16, u16);

/// The latest state of the whole face (see the module documentation).
#[derive(Debug, Clone)]
pub struct FaceState {
    face: String,
    stale_ns: u64,
    pcs: BTreeMap<String, PcState>,
    alarms: BTreeMap<AlarmKey, ActiveAlarm>,
    version: u64,
    rejected_pcs: u64,
}

impl FaceState {
    /// An empty face named `face`; a PC without an attitude for longer than `stale_ms` shows its
    /// supports as stale.
    pub fn new(face: impl Into<String>, stale_ms: u64) -> Self {
        Self {
            face: face.into(),
            stale_ns: stale_ms.saturating_mul(1_000_000),
            pcs: BTreeMap::new(),
            alarms: BTreeMap::new(),
            version: 0,
            rejected_pcs: 0,
        }
    }

    /// The face name.
    pub fn face(&self) -> &str {
        &self.face
    }

    /// Change counter: increases with every change a snapshot would show (applied message,
    /// online change, stale change seen by [`Self::tick`]).
    pub const fn version(&self) -> u64 {
        self.version
    }

    /// Number of PCs known.
    pub fn pc_count(&self) -> usize {
        self.pcs.len()
    }

    /// The PC's entry, created if new and the table has room.
    fn pc_mut(&mut self, pc: &str) -> Option<&mut PcState> {
        if !self.pcs.contains_key(pc) {
            if self.pcs.len() >= MAX_PCS {
                self.rejected_pcs += 1;
                return None;
            }
            self.pcs.insert(pc.to_string(), PcState::default());
        }
        self.pcs.get_mut(pc)
    }

    /// Applies an attitude sample of `pc` received at `recv_wall_ns` (surface clock, unix ns):
    /// counts it, records its latency, and replaces the PC's supports by the sample's (unless
    /// it is older than the last one of its bridge session).
    pub fn apply_attitude(
        &mut self,
        pc: &str,
        header: &WireHeader,
        face: &FaceAttitude,
        recv_wall_ns: u64,
    ) -> AttitudeOutcome {
        let Some(state) = self.pc_mut(pc) else { return AttitudeOutcome::TooManyPcs };
        if !state.link.attitude.accept(header.session_id, header.sequence, recv_wall_ns) {
            return AttitudeOutcome::OutOfOrder;
        }
        state.link.latency.record(recv_wall_ns, face.wall_clock_ns);
        state.last_attitude_ns = Some(recv_wall_ns);
        state.cycle = face.cycle;
        state.sample_wall_ns = face.wall_clock_ns;
        state.supports.clear();
        state.supports.extend(face.in_use().iter().filter(|s| s.support_id != 0).map(|s| SupportLatest {
            support_id: s.support_id,
            solver_outcome: s.solver_outcome,
            status: s.status.bits,
            height_mm: s.height_mm,
            pitch_deg: s.pitch_deg,
            front_column_mm: s.front_column_mm,
            rear_column_mm: s.rear_column_mm,
            front_pressure_mpa: s.front_pressure_mpa,
            rear_pressure_mpa: s.rear_pressure_mpa,
            roof_load_kn: s.roof_load_kn,
        }));
        // The daemon sends its supports sorted and unique; a sample that is not is repaired
        // (first entry of an id wins) rather than trusted.
        if !state.supports.is_sorted_by(|a, b| a.support_id < b.support_id) {
            state.supports.sort_by_key(|s| s.support_id);
            state.supports.dedup_by_key(|s| s.support_id);
        }
        state.stale_mark = false;
        self.version += 1;
        AttitudeOutcome::Applied
    }

    /// Applies an alarm raise or clear of `pc`'s alarm service received at `recv_wall_ns`.
    /// Active alarms are keyed by (pc, rule, support id). A record that leaves no alarm active
    /// on its PC (`active_alarms == 0`) also clears any alarm of that PC still listed here
    /// (a clear lost in transit).
    pub fn apply_alarm(
        &mut self,
        pc: &str,
        header: &WireHeader,
        record: &AlarmRecord,
        recv_wall_ns: u64,
    ) -> AlarmOutcome {
        let Some(state) = self.pc_mut(pc) else { return AlarmOutcome::Rejected("too many PCs") };
        if !state.link.alarm.accept(header.session_id, header.sequence, recv_wall_ns) {
            return AlarmOutcome::Rejected("duplicate or out-of-order sequence");
        }
        let (Some(_rule), Some(transition)) = (record.rule(), record.transition()) else {
            state.link.rejected += 1;
            return AlarmOutcome::Rejected("unknown rule or transition code");
        };
        let key = (pc.to_string(), record.rule, record.support_id);
        let outcome = match transition {
            AlarmTransition::Raise => {
                let alarm = ActiveAlarm {
                    raised_ns: record.wall_clock_ns,
                    received_ns: recv_wall_ns,
                    value: record.value,
                    limit: record.limit,
                    cycle: record.cycle,
                };
                if let Some(active) = self.alarms.get_mut(&key) {
                    *active = alarm;
                    AlarmOutcome::Refreshed
                } else if self.alarms.range(pc_range(pc)).count() >= MAX_ALARMS_PER_PC {
                    if let Some(state) = self.pcs.get_mut(pc) {
                        state.link.rejected += 1;
                    }
                    return AlarmOutcome::Rejected("alarm table of the PC is full");
                } else {
                    self.alarms.insert(key, alarm);
                    AlarmOutcome::Raised
                }
            }
            AlarmTransition::Clear => {
                if self.alarms.remove(&key).is_some() {
                    AlarmOutcome::Cleared
                } else {
                    AlarmOutcome::ClearedUnknown
                }
            }
        };
        if record.active_alarms == 0 {
            let stale: Vec<AlarmKey> = self.alarms.range(pc_range(pc)).map(|(k, _)| k.clone()).collect();
            for key in stale {
                self.alarms.remove(&key);
            }
        }
        self.version += 1;
        outcome
    }

    /// Applies `pc`'s daemon statistics received at `recv_wall_ns`. Returns `false` when not
    /// applied (out of order, PC table full).
    pub fn apply_stats(&mut self, pc: &str, header: &WireHeader, stats: &DaemonStats, recv_wall_ns: u64) -> bool {
        let Some(state) = self.pc_mut(pc) else { return false };
        if !state.link.stats.accept(header.session_id, header.sequence, recv_wall_ns) {
            return false;
        }
        state.stats = Some(StatsSummary::new(stats, recv_wall_ns));
        self.version += 1;
        true
    }

    /// Counts a target command seen on `pc`'s key space (the surface does not act on them).
    pub fn note_target(&mut self, pc: &str, header: &WireHeader, recv_wall_ns: u64) {
        if let Some(state) = self.pc_mut(pc) {
            state.link.target.accept(header.session_id, header.sequence, recv_wall_ns);
            self.version += 1;
        }
    }

    /// Counts a payload of `pc` that failed to decode, keeping the error text for display.
    pub fn note_decode_error(&mut self, pc: &str, error: &str, recv_wall_ns: u64) {
        if let Some(state) = self.pc_mut(pc) {
            state.link.decode_errors += 1;
            let mut text = error.to_string();
            if text.len() > MAX_ERROR_TEXT {
                let mut cut = MAX_ERROR_TEXT;
                while !text.is_char_boundary(cut) {
                    cut -= 1;
                }
                text.truncate(cut);
            }
            state.link.last_decode_error = Some(text);
            state.link.last_decode_error_ns = Some(recv_wall_ns);
            self.version += 1;
        }
    }

    /// Sets `pc`'s liveliness state at `now_ns`; returns `true` when it changed (the caller then
    /// records the event). An unknown PC is created, also when it goes offline.
    pub fn set_online(&mut self, pc: &str, online: bool, now_ns: u64) -> bool {
        let Some(state) = self.pc_mut(pc) else { return false };
        let changed = state.since_ns.is_none() || state.online != online;
        if changed {
            state.online = online;
            state.since_ns = Some(now_ns);
            self.version += 1;
        }
        changed
    }

    /// Re-evaluates which PCs are stale at `now_ns`; returns `true` (and bumps the version) when
    /// any changed since the last call. Called periodically by the snapshot publisher, so that
    /// a PC going quiet is pushed to the page.
    pub fn tick(&mut self, now_ns: u64) -> bool {
        let mut changed = false;
        for state in self.pcs.values_mut() {
            let stale = state.is_stale(now_ns, self.stale_ns);
            if stale != state.stale_mark {
                state.stale_mark = stale;
                changed = true;
            }
        }
        if changed {
            self.version += 1;
        }
        changed
    }

    /// Rule names of the active alarms of every (pc, support id), in rule order (face-wide
    /// alarms, support id 0, colour no support and are left out).
    fn alarm_rules(&self) -> HashMap<(&str, u16), Vec<&'static str>> {
        let mut rules: HashMap<(&str, u16), Vec<&'static str>> = HashMap::new();
        for (pc, rule, support_id) in self.alarms.keys() {
            if *support_id != 0
                && let Some(rule) = AlarmRule::from_code(*rule)
            {
                rules.entry((pc.as_str(), *support_id)).or_default().push(rule.name());
            }
        }
        rules
    }

    fn support_state(&self, state: &PcState, has_alarm: bool, now_ns: u64) -> SupportState {
        if !state.online {
            SupportState::Offline
        } else if state.is_stale(now_ns, self.stale_ns) {
            SupportState::Stale
        } else if has_alarm {
            SupportState::Alarm
        } else {
            SupportState::Ok
        }
    }

    fn support_view(
        &self,
        pc: &str,
        state: &PcState,
        s: &SupportLatest,
        alarms: &[&'static str],
        now_ns: u64,
    ) -> SupportView {
        SupportView {
            support_id: s.support_id,
            pc: pc.to_string(),
            state: self.support_state(state, !alarms.is_empty(), now_ns).name(),
            height_mm: s.height_mm,
            pitch_deg: s.pitch_deg,
            front_column_mm: s.front_column_mm,
            rear_column_mm: s.rear_column_mm,
            front_pressure_mpa: s.front_pressure_mpa,
            rear_pressure_mpa: s.rear_pressure_mpa,
            roof_load_kn: s.roof_load_kn,
            status: SupportStatus::from_bits(s.status).names().collect(),
            status_bits: s.status,
            solver_outcome: solver_outcome_name(s.solver_outcome),
            cycle: state.cycle,
            wall_clock_ns: state.sample_wall_ns,
            received_ns: state.last_attitude_ns.unwrap_or(0),
            alarms: alarms.to_vec(),
            conflict: false,
        }
    }

    /// The latest view of one support, `None` when `pc` does not report `support_id`.
    pub fn support(&self, pc: &str, support_id: u16, now_ns: u64) -> Option<SupportView> {
        let state = self.pcs.get(pc)?;
        let index = state.supports.binary_search_by_key(&support_id, |s| s.support_id).ok()?;
        let rules = self.alarm_rules();
        let alarms = rules.get(&(pc, support_id)).map_or(&[][..], Vec::as_slice);
        let mut view = self.support_view(pc, state, &state.supports[index], alarms, now_ns);
        view.conflict = self
            .pcs
            .iter()
            .any(|(other, s)| other != pc && s.supports.binary_search_by_key(&support_id, |x| x.support_id).is_ok());
        Some(view)
    }

    fn link_view(pc: &str, state: &PcState, now_ns: u64) -> LinkView {
        let link = &state.link;
        let streams = [&link.attitude, &link.alarm, &link.stats, &link.target];
        LinkView {
            pc: pc.to_string(),
            online: state.online,
            received: streams.iter().map(|s| s.received).sum(),
            lost: streams.iter().fold(0_u64, |a, s| a.saturating_add(s.lost)),
            out_of_order: streams.iter().map(|s| s.out_of_order).sum(),
            latency_us: link.latency.summary(now_ns),
            decode_errors: link.decode_errors,
            last_decode_error: link.last_decode_error.clone(),
            last_decode_error_ns: link.last_decode_error_ns,
            rejected: link.rejected,
            streams: StreamsView {
                attitude: (&link.attitude).into(),
                alarm: (&link.alarm).into(),
                stats: (&link.stats).into(),
                target: (&link.target).into(),
            },
        }
    }

    /// Link metrics of every PC, by name.
    pub fn metrics(&self, now_ns: u64) -> Vec<LinkView> {
        self.pcs.iter().map(|(pc, state)| Self::link_view(pc, state, now_ns)).collect()
    }

    /// Active alarms, newest raise first.
    pub fn active_alarms(&self) -> Vec<AlarmView> {
        let mut alarms: Vec<AlarmView> = self
            .alarms
            .iter()
            .map(|((pc, rule, support_id), a)| AlarmView {
                pc: pc.clone(),
                rule: AlarmRule::from_code(*rule).map_or("unknown", AlarmRule::name),
                rule_code: *rule,
                support_id: *support_id,
                value: a.value,
                limit: a.limit,
                cycle: a.cycle,
                raised_ns: a.raised_ns,
                received_ns: a.received_ns,
            })
            .collect();
        alarms.sort_by(|a, b| b.raised_ns.cmp(&a.raised_ns).then(a.support_id.cmp(&b.support_id)));
        alarms
    }

    /// Everything the page shows, as of `now_ns`.
    pub fn snapshot(&self, now_ns: u64) -> FaceSnapshot {
        let rules = self.alarm_rules();
        let mut supports: Vec<SupportView> = Vec::with_capacity(self.pcs.values().map(|s| s.supports.len()).sum());
        for (pc, state) in &self.pcs {
            supports.extend(state.supports.iter().map(|s| {
                let alarms = rules.get(&(pc.as_str(), s.support_id)).map_or(&[][..], Vec::as_slice);
                self.support_view(pc, state, s, alarms, now_ns)
            }));
        }
        supports.sort_by(|a, b| a.support_id.cmp(&b.support_id).then_with(|| a.pc.cmp(&b.pc)));
        let mut conflicts: Vec<ConflictView> = Vec::new();
        for index in 1..supports.len() {
            if supports[index].support_id == supports[index - 1].support_id {
                supports[index].conflict = true;
                supports[index - 1].conflict = true;
                let id = supports[index].support_id;
                match conflicts.last_mut() {
                    Some(c) if c.support_id == id => c.pcs.push(supports[index].pc.clone()),
                    _ => conflicts.push(ConflictView {
                        support_id: id,
                        pcs: vec![supports[index - 1].pc.clone(), supports[index].pc.clone()],
                    }),
                }
            }
        }
        let mut counts = StateCounts { total: supports.len(), ..StateCounts::default() };
        for s in &supports {
            match s.state {
                "ok" => counts.ok += 1,
                "alarm" => counts.alarm += 1,
                "stale" => counts.stale += 1,
                _ => counts.offline += 1,
            }
        }
        let mut pcs: Vec<PcView> = self
            .pcs
            .iter()
            .map(|(pc, state)| PcView {
                pc: pc.clone(),
                online: state.online,
                since_ns: state.since_ns,
                last_attitude_ns: state.last_attitude_ns,
                attitude_age_ms: state.last_attitude_ns.map(|t| now_ns.saturating_sub(t) as f64 / 1e6),
                stale: state.is_stale(now_ns, self.stale_ns),
                cycle: state.cycle,
                support_ids: state.supports.iter().map(|s| s.support_id).collect(),
                active_alarms: self.alarms.range(pc_range(pc)).count(),
                stats: state.stats,
                link: Self::link_view(pc, state, now_ns),
            })
            .collect();
        pcs.sort_by(|a, b| {
            let first = |p: &PcView| p.support_ids.first().copied().map_or(u32::MAX, u32::from);
            first(a).cmp(&first(b)).then_with(|| a.pc.cmp(&b.pc))
        });
        FaceSnapshot {
            face: self.face.clone(),
            now_ns,
            version: self.version,
            stale_ms: self.stale_ns / 1_000_000,
            pcs,
            supports,
            alarms: self.active_alarms(),
            conflicts,
            counts,
            rejected_pcs: self.rejected_pcs,
        }
    }

    /// Names of the PCs whose supports would show `state` at `now_ns` (for tests and logs).
    pub fn pcs_in_state(&self, state: SupportState, now_ns: u64) -> HashSet<String> {
        self.pcs
            .iter()
            .filter(|(pc, s)| {
                s.supports.first().is_some_and(|first| {
                    let has_alarm = self.alarms.keys().any(|(p, _, id)| p == *pc && *id == first.support_id);
                    self.support_state(s, has_alarm, now_ns) == state
                })
            })
            .map(|(pc, _)| pc.clone())
            .collect()
    }
}

/// The key range of every alarm of `pc`.
fn pc_range(pc: &str) -> std::ops::RangeInclusive<AlarmKey> {
    (pc.to_string(), 0, 0)..=(pc.to_string(), u16::MAX, u16::MAX)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_bridge::wire::Kind;
    use shieldpose_shm_types::{NO_CYCLE, SupportAttitude};

    const S: u64 = 1_000_000_000;
    const T0: u64 = 1_800_000_000 * S;

    fn header(session_id: u64, sequence: u64) -> WireHeader {
        WireHeader { kind: Kind::Attitude, session_id, sequence, sent_wall_ns: T0 }
    }

    fn face(ids: &[u16], height: f64, wall_ns: u64) -> Box<FaceAttitude> {
        let mut face = Box::new(FaceAttitude::ZEROED);
        for (slot, &id) in ids.iter().enumerate() {
            let mut s = SupportAttitude::unsolved(id);
            s.status = SupportStatus::HELD;
            s.solver_outcome = SolverOutcome::Converged.code();
            s.height_mm = height + f64::from(id);
            s.pitch_deg = 0.25;
            face.supports[slot] = s;
        }
        face.supports_in_use = ids.len() as u32;
        face.wall_clock_ns = wall_ns;
        face.cycle = 42;
        face
    }

    fn alarm(rule: AlarmRule, support_id: u16, transition: AlarmTransition, active: u32) -> AlarmRecord {
        AlarmRecord {
            sequence: 0,
            wall_clock_ns: T0,
            cycle: NO_CYCLE,
            value: 2600.0,
            limit: 2500.0,
            rule: rule.code(),
            support_id,
            transition: transition.code(),
            reserved0: 0,
            reserved1: 0,
            active_alarms: active,
            layout_version: 1,
        }
    }

    fn online_state() -> FaceState {
        let mut state = FaceState::new("f1", 3000);
        assert!(state.set_online("pc1", true, T0));
        state
    }

    #[test]
    fn gaps_in_a_session_count_as_lost() {
        let mut state = online_state();
        let f = face(&[1, 2], 2000.0, T0);
        for seq in [0, 1, 2, 5, 6, 10] {
            assert_eq!(state.apply_attitude("pc1", &header(7, seq), &f, T0 + S), AttitudeOutcome::Applied);
        }
        let m = &state.metrics(T0 + S)[0];
        assert_eq!((m.streams.attitude.received, m.streams.attitude.lost, m.streams.attitude.sessions), (6, 5, 1));
        // A duplicate and an older sample are counted, not applied.
        assert_eq!(state.apply_attitude("pc1", &header(7, 10), &f, T0 + S), AttitudeOutcome::OutOfOrder);
        assert_eq!(state.apply_attitude("pc1", &header(7, 3), &f, T0 + S), AttitudeOutcome::OutOfOrder);
        let m = &state.metrics(T0 + S)[0];
        assert_eq!((m.received, m.lost, m.out_of_order), (8, 5, 2));
    }

    #[test]
    fn a_new_session_resets_without_counting() {
        let mut state = online_state();
        let f = face(&[1], 2000.0, T0);
        state.apply_attitude("pc1", &header(7, 100), &f, T0);
        state.apply_attitude("pc1", &header(7, 101), &f, T0);
        // The bridge restarted: its sequence starts over.
        assert_eq!(state.apply_attitude("pc1", &header(8, 0), &f, T0), AttitudeOutcome::Applied);
        assert_eq!(state.apply_attitude("pc1", &header(8, 1), &f, T0), AttitudeOutcome::Applied);
        let m = &state.metrics(T0)[0].streams.attitude;
        assert_eq!((m.received, m.lost, m.sessions, m.session_id, m.last_sequence), (4, 0, 2, Some(8), 1));
        // Streams are independent.
        state.apply_stats("pc1", &header(8, 50), &DaemonStats::default(), T0);
        assert_eq!(state.metrics(T0)[0].streams.stats.lost, 0);
        assert_eq!(state.metrics(T0)[0].streams.attitude.lost, 0);
    }

    #[test]
    fn latency_percentiles_are_bounded_and_close() {
        let mut state = online_state();
        let f = face(&[1], 2000.0, T0);
        for i in 0..1000_u64 {
            // 1000 us .. 1999 us latency.
            state.apply_attitude("pc1", &header(1, i), &f, T0 + 1_000_000 + i * 1000);
        }
        let lat = state.metrics(T0 + 2 * S)[0].latency_us;
        assert_eq!(lat.samples, 1000);
        assert!((1400.0..1650.0).contains(&lat.p50_us), "{lat:?}");
        assert!((1900.0..=1999.0).contains(&lat.p99_us), "{lat:?}");
        assert_eq!(lat.max_us, 1999.0);
        assert_eq!(lat.negative, 0);
        // A PC clock ahead of the surface counts as negative, not as a huge latency.
        let ahead = face(&[1], 2000.0, T0 + 10 * S);
        state.apply_attitude("pc1", &header(1, 2000), &ahead, T0 + 3 * S);
        assert_eq!(state.metrics(T0 + 3 * S)[0].latency_us.negative, 1);
        // Old windows age out.
        assert_eq!(state.metrics(T0 + 200 * S)[0].latency_us.samples, 0);
        let mut h = LatencyHistogram::default();
        h.record(u64::MAX);
        h.record(0);
        assert_eq!(h.samples(), 2);
        assert_eq!(h.summary().max_us, u64::MAX as f64);
    }

    #[test]
    fn latency_window_rotates() {
        let mut w = LatencyWindow::default();
        w.record(T0, T0 - 5_000_000); // 5 ms
        w.record(T0 + LATENCY_WINDOW_NS + 1, T0 + LATENCY_WINDOW_NS + 1 - 1_000_000); // 1 ms, new window
        let s = w.summary(T0 + LATENCY_WINDOW_NS + 2);
        assert_eq!(s.samples, 2);
        assert_eq!(s.max_us, 5000.0);
        // One window later only the second sample remains.
        let s = w.summary(T0 + 2 * LATENCY_WINDOW_NS + 2);
        assert_eq!((s.samples, s.max_us), (1, 1000.0));
    }

    #[test]
    fn alarms_raise_and_clear() {
        let mut state = online_state();
        state.apply_attitude("pc1", &header(1, 0), &face(&[1, 2, 3], 2000.0, T0), T0);
        let raise = alarm(AlarmRule::HeightHigh, 2, AlarmTransition::Raise, 1);
        assert_eq!(state.apply_alarm("pc1", &header(5, 0), &raise, T0), AlarmOutcome::Raised);
        assert_eq!(state.apply_alarm("pc1", &header(5, 1), &raise, T0), AlarmOutcome::Refreshed);
        let snap = state.snapshot(T0 + S);
        assert_eq!(snap.alarms.len(), 1);
        assert_eq!((snap.alarms[0].rule, snap.alarms[0].support_id), ("height_high", 2));
        let states: Vec<_> = snap.supports.iter().map(|s| s.state).collect();
        assert_eq!(states, ["ok", "alarm", "ok"]);
        assert_eq!(snap.supports[1].alarms, ["height_high"]);
        assert_eq!(snap.counts, StateCounts { total: 3, ok: 2, alarm: 1, stale: 0, offline: 0 });
        // A face-wide alarm (support 0) is listed but colours no support.
        let wide = alarm(AlarmRule::DeadlineMiss, 0, AlarmTransition::Raise, 2);
        assert_eq!(state.apply_alarm("pc1", &header(5, 2), &wide, T0), AlarmOutcome::Raised);
        assert_eq!(state.snapshot(T0 + S).counts.alarm, 1);
        assert_eq!(state.snapshot(T0 + S).pcs[0].active_alarms, 2);
        let clear = alarm(AlarmRule::HeightHigh, 2, AlarmTransition::Clear, 1);
        assert_eq!(state.apply_alarm("pc1", &header(5, 3), &clear, T0), AlarmOutcome::Cleared);
        assert_eq!(state.apply_alarm("pc1", &header(5, 4), &clear, T0), AlarmOutcome::ClearedUnknown);
        let snap = state.snapshot(T0 + S);
        assert_eq!(snap.alarms.len(), 1);
        assert_eq!(snap.counts.alarm, 0);
        // Unknown codes are rejected, and an old sequence is not applied.
        let mut bad = raise;
        bad.rule = 999;
        assert!(matches!(state.apply_alarm("pc1", &header(5, 5), &bad, T0), AlarmOutcome::Rejected(_)));
        assert!(matches!(state.apply_alarm("pc1", &header(5, 4), &raise, T0), AlarmOutcome::Rejected(_)));
        assert_eq!(state.snapshot(T0 + S).alarms.len(), 1);
    }

    #[test]
    fn alarms_are_per_pc_and_reconciled_when_none_remain() {
        let mut state = online_state();
        state.set_online("pc2", true, T0);
        let raise = alarm(AlarmRule::Twist, 4, AlarmTransition::Raise, 1);
        state.apply_alarm("pc1", &header(1, 0), &raise, T0);
        state.apply_alarm("pc2", &header(2, 0), &raise, T0);
        let other = alarm(AlarmRule::Yield, 5, AlarmTransition::Raise, 2);
        state.apply_alarm("pc1", &header(1, 1), &other, T0);
        assert_eq!(state.active_alarms().len(), 3);
        // pc1's alarm tool says nothing is active any more: pc1's leftovers go, pc2's stay.
        let clear = alarm(AlarmRule::Twist, 4, AlarmTransition::Clear, 0);
        assert_eq!(state.apply_alarm("pc1", &header(1, 2), &clear, T0), AlarmOutcome::Cleared);
        let left = state.active_alarms();
        assert_eq!(left.len(), 1);
        assert_eq!(left[0].pc, "pc2");
    }

    #[test]
    fn stale_and_offline() {
        let mut state = online_state();
        state.apply_attitude("pc1", &header(1, 0), &face(&[1, 2], 2000.0, T0), T0);
        assert!(!state.tick(T0 + S));
        assert_eq!(state.snapshot(T0 + S).supports[0].state, "ok");
        // No attitude for longer than 3 s.
        let v = state.version();
        assert!(state.tick(T0 + 4 * S));
        assert!(state.version() > v);
        assert!(!state.tick(T0 + 5 * S));
        let snap = state.snapshot(T0 + 4 * S);
        assert!(snap.supports.iter().all(|s| s.state == "stale"));
        assert!(snap.pcs[0].stale);
        assert_eq!(snap.supports[0].height_mm, 2001.0, "stale values are the last known ones");
        // New data: fresh again.
        state.apply_attitude("pc1", &header(1, 1), &face(&[1, 2], 2100.0, T0), T0 + 5 * S);
        assert_eq!(state.snapshot(T0 + 5 * S).supports[0].state, "ok");
        // Liveliness token gone: offline wins over everything.
        state.apply_alarm("pc1", &header(1, 0), &alarm(AlarmRule::HeightLow, 1, AlarmTransition::Raise, 1), T0);
        assert!(state.set_online("pc1", false, T0 + 6 * S));
        assert!(!state.set_online("pc1", false, T0 + 6 * S));
        let snap = state.snapshot(T0 + 6 * S);
        assert!(snap.supports.iter().all(|s| s.state == "offline"));
        assert!(!snap.pcs[0].online);
        assert_eq!(snap.pcs[0].since_ns, Some(T0 + 6 * S));
        assert_eq!(state.pcs_in_state(SupportState::Offline, T0 + 6 * S).len(), 1);
        // Back online after a while, its alarm still active: stale until data comes.
        state.set_online("pc1", true, T0 + 9 * S);
        let snap = state.snapshot(T0 + 9 * S);
        assert_eq!(snap.supports[0].state, "stale");
        state.apply_attitude("pc1", &header(1, 2), &face(&[1, 2], 2100.0, T0), T0 + 9 * S);
        let snap = state.snapshot(T0 + 9 * S);
        assert_eq!((snap.supports[0].state, snap.supports[1].state), ("alarm", "ok"));
    }

    #[test]
    fn a_pc_seen_only_by_its_data_is_offline_until_its_token_appears() {
        let mut state = FaceState::new("f", 3000);
        state.apply_attitude("pcx", &header(1, 0), &face(&[9], 2000.0, T0), T0);
        assert_eq!(state.snapshot(T0).supports[0].state, "offline");
        assert!(state.set_online("pcx", true, T0));
        assert_eq!(state.snapshot(T0).supports[0].state, "ok");
    }

    #[test]
    fn supports_are_ordered_along_the_face_and_conflicts_reported() {
        let mut state = FaceState::new("f", 3000);
        for pc in ["b", "a", "c"] {
            state.set_online(pc, true, T0);
        }
        state.apply_attitude("b", &header(1, 0), &face(&[4, 5, 6], 2000.0, T0), T0);
        state.apply_attitude("a", &header(1, 0), &face(&[1, 2, 3], 2000.0, T0), T0);
        state.apply_attitude("c", &header(1, 0), &face(&[6, 7], 2000.0, T0), T0);
        let snap = state.snapshot(T0);
        let ids: Vec<(u16, &str)> = snap.supports.iter().map(|s| (s.support_id, s.pc.as_str())).collect();
        assert_eq!(ids, [(1, "a"), (2, "a"), (3, "a"), (4, "b"), (5, "b"), (6, "b"), (6, "c"), (7, "c")]);
        assert_eq!(snap.conflicts, [ConflictView { support_id: 6, pcs: vec!["b".into(), "c".into()] }]);
        assert!(snap.supports[5].conflict && snap.supports[6].conflict && !snap.supports[4].conflict);
        let pcs: Vec<&str> = snap.pcs.iter().map(|p| p.pc.as_str()).collect();
        assert_eq!(pcs, ["a", "b", "c"]);
        assert!(state.support("c", 6, T0).unwrap().conflict);
        assert!(!state.support("c", 7, T0).unwrap().conflict);
        assert!(state.support("c", 1, T0).is_none());
        assert!(state.support("zz", 1, T0).is_none());
    }

    #[test]
    fn support_view_carries_the_sample() {
        let mut state = online_state();
        let mut f = face(&[3], 2000.0, T0 - 2_000_000);
        f.supports[0].status = SupportStatus::STALE | SupportStatus::LR_MISMATCH;
        f.supports[0].front_column_mm = 2100.0;
        f.supports[0].roof_load_kn = 5000.0;
        state.apply_attitude("pc1", &header(1, 0), &f, T0);
        let v = state.support("pc1", 3, T0).unwrap();
        assert_eq!(v.height_mm, 2003.0);
        assert_eq!(v.status, ["STALE", "LR_MISMATCH"]);
        assert_eq!(v.solver_outcome, "converged");
        assert_eq!((v.cycle, v.wall_clock_ns, v.received_ns), (42, T0 - 2_000_000, T0));
        assert_eq!((v.front_column_mm, v.roof_load_kn), (2100.0, 5000.0));
        assert!(v.rear_column_mm.is_nan());
        let json = serde_json::to_value(&v).unwrap();
        assert_eq!(json["rear_column_mm"], serde_json::Value::Null);
        assert_eq!(json["state"], "ok");
    }

    #[test]
    fn bad_samples_never_crash() {
        let mut state = online_state();
        // Unsorted, duplicate and zero ids; a corrupt count.
        let mut f = face(&[5, 3, 3, 0, 9], 2000.0, T0);
        f.supports_in_use = u32::MAX;
        state.apply_attitude("pc1", &header(1, 0), &f, T0);
        let ids: Vec<u16> = state.snapshot(T0).supports.iter().map(|s| s.support_id).collect();
        assert_eq!(ids, [3, 5, 9]);
        // Far more PCs than the table holds.
        for i in 0..MAX_PCS + 10 {
            state.set_online(&format!("p{i}"), true, T0);
        }
        assert_eq!(state.pc_count(), MAX_PCS);
        assert_eq!(state.snapshot(T0).rejected_pcs, 11);
        // Decode errors keep a bounded text.
        state.note_decode_error("pc1", &"x".repeat(10_000), T0);
        let m = state.metrics(T0).into_iter().find(|m| m.pc == "pc1").unwrap();
        assert_eq!(m.decode_errors, 1);
        assert!(m.last_decode_error.unwrap().len() <= MAX_ERROR_TEXT);
        // Sequence at the top of the range.
        state.apply_attitude("pc1", &header(1, u64::MAX), &f, T0);
        state.apply_attitude("pc1", &header(1, 0), &f, T0);
    }

    #[test]
    fn stats_summary() {
        let mut state = online_state();
        let mut stats = DaemonStats {
            frames_per_s: 600.0,
            cycle_work: TimingSummary { samples: 100, p50_ns: 4000, p99_ns: 9000, max_ns: 12000 },
            ..DaemonStats::default()
        };
        stats.decode_errors_total[2] = 3;
        assert!(state.apply_stats("pc1", &header(1, 0), &stats, T0));
        assert!(!state.apply_stats("pc1", &header(1, 0), &stats, T0));
        let s = state.snapshot(T0).pcs[0].stats.unwrap();
        assert_eq!((s.frames_per_s, s.decode_errors_total, s.cycle_work_us.p99), (600.0, 3, 9.0));
    }
}
