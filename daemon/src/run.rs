//! The cycle loop: drain the frame source, let the [`Engine`] write the face into a loaned
//! iceoryx2 sample, publish, wake subscribers, measure, and sleep to the next period.
//!
//! Nothing in [`Daemon::cycle`] allocates after start-up (a test counts allocations over many
//! cycles) or blocks: the source is non-blocking, samples are loaned from shared memory, the
//! statistics are fixed-size histograms, the systemd watchdog ping is a constant datagram.
//! Logging happens only on state changes and deadline misses, rate-limited to one line a second.

use crate::engine::{CycleSummary, Engine};
use crate::histogram::Histogram;
use crate::notify::Notifier as SdNotifier;
use crate::rt::monotonic_ns;
use crate::witness::StallWitness;
use iceoryx2::node::NodeView;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use shieldpose_adapters::source::Clock;
use shieldpose_adapters::{
    CandumpOptions, CandumpSource, Pace, ReceivedFrame, SocketCanOptions, SocketCanSource, Source, SystemClock,
};
use shieldpose_config::DaemonConfig;
use shieldpose_config::daemon::SourceConfig;
use shieldpose_shm_types::{
    DECODE_ERROR_SLOTS, DaemonStats, FaceAttitude, IpcError, NO_CAN_ID, PublishEvent, ServiceNames, TimingSummary, ipc,
};
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// Frames taken from the source per poll call.
const FRAME_BUFFER: usize = 1024;

/// Everything that stops the daemon.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// iceoryx2 could not set up or use a port.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The frame source cannot be opened and retrying will not help (e.g. a log file missing).
    #[error("frame source: {0}")]
    Source(#[from] shieldpose_adapters::Error),
}

/// How a source is (re)opened: once at start, and again with back-off after a retryable failure.
pub type SourceOpener = Box<dyn FnMut() -> Result<Box<dyn Source>, shieldpose_adapters::Error>>;

/// A source opener for the configured source.
pub fn opener_for(cfg: &SourceConfig) -> SourceOpener {
    match cfg.clone() {
        SourceConfig::SocketCan { interface, fd } => Box::new(move || {
            let opts = SocketCanOptions { fd, ..SocketCanOptions::default() };
            Ok(Box::new(SocketCanSource::open(&interface, opts)?) as Box<dyn Source>)
        }),
        SourceConfig::Candump { path, recorded_pace, looping } => Box::new(move || {
            let opts = CandumpOptions {
                pace: if recorded_pace { Pace::Recorded } else { Pace::AsFastAsPossible },
                looping,
                ..CandumpOptions::default()
            };
            Ok(Box::new(CandumpSource::open(&path, opts)?) as Box<dyn Source>)
        }),
    }
}

/// Limits of a run (the demo and tests run bounded; a service runs until SIGTERM).
#[derive(Debug, Clone, Copy, Default)]
pub struct RunLimits {
    /// Stop after this many cycles.
    pub max_cycles: Option<u64>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Stop once a finite source (a replay without loop) has delivered everything, after one
    /// more cycle so the last frames are published.
    pub stop_at_source_end: bool,
    /// Run cycles back to back without sleeping (benchmarks: replay as fast as possible).
    pub no_sleep: bool,
}

/// What a run did, printed at exit.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunSummary {
    /// Cycles run.
    pub cycles: u64,
    /// Frames received.
    pub frames: u64,
    /// Deadline misses.
    pub deadline_misses: u64,
    /// Of those, misses the stall witness accounts for: the cycle's wall time minus the time the
    /// platform held the CPU from the witness was within the deadline (0 without a witness).
    pub stalled_misses: u64,
    /// Time the witness was held off, in total (0 without a witness).
    pub stalled_ns: u64,
    /// A stall witness ran (the two fields above mean something).
    pub witnessed: bool,
    /// Of the misses not the platform's, those the cycle's connection upkeep accounts for
    /// ([`MissCause::ConnectionUpkeep`]): the cycle's wall time minus the time it spent bringing
    /// the connections to subscribers and listeners up to date was within the deadline.
    pub connection_misses: u64,
    /// The longest connection upkeep of one cycle (microseconds when nothing changed).
    pub upkeep_max_ns: u64,
    /// Cycle work time over the whole run.
    pub work: TimingSummary,
    /// Input-to-publish latency over the whole run.
    pub latency: TimingSummary,
    /// Solver failures (solves not converged or outside the workspace).
    pub solver_failures: u64,
    /// Rejected frames (all kinds).
    pub rejected_frames: u64,
    /// Rejected frames by kind: unknown id, wrong length, out of range, FD/classic mismatch,
    /// error frame, remote frame (the `DecodeErrorCode` order).
    pub rejected_by_kind: [u64; 6],
}

/// What a deadline miss is put down to (each is still a miss).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MissCause {
    /// The stall witness was held off long enough that the rest of the cycle was within the
    /// deadline: the platform took the CPU.
    Platform,
    /// Not the platform's, but the cycle's connection upkeep (subscribers or listeners that came
    /// or went, see [`Daemon::cycle`]) took long enough that the rest was within the deadline.
    ConnectionUpkeep,
    /// Neither accounts for it: the cycle's own work overran.
    Work,
}

impl MissCause {
    /// Classifies a cycle of `work_ns` wall time, of which the witness saw `stalled_ns` stalled
    /// and the connection upkeep took `upkeep_ns`, against `deadline_ns`. Each explanation must
    /// account for the overrun alone (they may overlap in time, so they are not added).
    pub fn of(work_ns: u64, stalled_ns: u64, upkeep_ns: u64, deadline_ns: u64) -> Self {
        if stalled_ns > 0 && work_ns.saturating_sub(stalled_ns) <= deadline_ns {
            Self::Platform
        } else if upkeep_ns > 0 && work_ns.saturating_sub(upkeep_ns) <= deadline_ns {
            Self::ConnectionUpkeep
        } else {
            Self::Work
        }
    }
}

struct SourceSlot {
    current: Option<Box<dyn Source>>,
    opener: SourceOpener,
    retry_at: Instant,
    backoff: Duration,
    errors: u64,
    last_error_log: Option<Instant>,
}

/// Watches a network interface's operational state (`/sys/class/net/IF/operstate`) from its own
/// thread, so the cycle learns of a link going down or up without doing I/O itself. The thread
/// ends with the process.
pub struct LinkWatch {
    interface: String,
    /// 0 unknown, 1 up, 2 down (or absent).
    state: std::sync::Arc<std::sync::atomic::AtomicU8>,
    reported: u8,
    changes: u64,
}

impl LinkWatch {
    /// Starts watching `interface` every 200 ms.
    pub fn start(interface: &str) -> Self {
        let state = std::sync::Arc::new(std::sync::atomic::AtomicU8::new(0));
        let path = format!("/sys/class/net/{interface}/operstate");
        let shared = state.clone();
        let _ = std::thread::Builder::new().name("link-watch".into()).spawn(move || {
            loop {
                let s = match std::fs::read_to_string(&path) {
                    // vcan reports "unknown" when up (it has no carrier); "down" when down.
                    Ok(text) if text.trim() == "down" => 2,
                    Ok(_) => 1,
                    Err(_) => 2,
                };
                shared.store(s, std::sync::atomic::Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(200));
            }
        });
        LinkWatch { interface: interface.to_string(), state, reported: 0, changes: 0 }
    }

    /// Logs a change of state since the last call (an atomic load: no I/O in the cycle).
    fn poll(&mut self) {
        let s = self.state.load(std::sync::atomic::Ordering::Relaxed);
        if s != 0 && s != self.reported {
            if s == 2 {
                warn!(interface = %self.interface, "CAN link is down (or gone): supports will go STALE until it returns");
            } else if self.reported == 2 {
                info!(interface = %self.interface, "CAN link is up again");
            }
            if self.reported != 0 {
                self.changes += 1;
            }
            self.reported = s;
        }
    }
}

/// A running daemon: its engine, source and iceoryx2 ports.
pub struct Daemon {
    engine: Engine,
    source: SourceSlot,
    frames: Vec<ReceivedFrame>,
    max_frames: usize,
    period: Duration,
    deadline: Duration,
    stats_interval: Duration,
    node: Node<ipc::Service>,
    attitude: Publisher<ipc::Service, FaceAttitude, ()>,
    stats: Publisher<ipc::Service, DaemonStats, ()>,
    event: Notifier<ipc::Service>,
    sd: SdNotifier,
    /// [`crate::rt::monotonic_ns`] at start: the published `monotonic_ns` and solve times count from it.
    mono_base_ns: u64,
    cycle: u64,
    work_hist: Histogram,
    lat_hist: Histogram,
    work_total: Histogram,
    lat_total: Histogram,
    deadline_misses: u64,
    stalled_misses: u64,
    connection_misses: u64,
    upkeep_max_ns: u64,
    witness: Option<StallWitness>,
    interval_misses: u64,
    interval_cycles: u64,
    misses_since_log: u64,
    last_miss_log: Option<Instant>,
    stats_seq: u64,
    interval_start: Instant,
    frames_at_interval: u64,
    last_summary: CycleSummary,
    last_ping: Instant,
    source_finished_cycles: u32,
    link: Option<LinkWatch>,
}

fn wall_ns() -> u64 {
    SystemClock.now_ns()
}

/// Removes the iceoryx2 resources of dead nodes (a `kill -9`ed earlier instance), so that a
/// restart just works. Returns how many were cleaned.
pub fn clean_dead_nodes(config: &Config) -> usize {
    let mut cleaned = 0;
    let _ = Node::<ipc::Service>::list(config, |state| {
        if let NodeState::Dead(view) = state {
            let id = *view.id();
            match view.try_remove_stale_resources() {
                Ok(()) => {
                    cleaned += 1;
                    info!(node = ?id, "removed the stale iceoryx2 resources of a dead node");
                }
                Err(e) => warn!(node = ?id, "could not remove a dead node's resources: {e:?}"),
            }
        }
        CallbackProgression::Continue
    });
    cleaned
}

impl Daemon {
    /// Sets up everything: the engine, the source (retried later if it is not there yet), the
    /// iceoryx2 services. `instance` scopes the service names (see [`ServiceNames`]).
    pub fn new(cfg: &DaemonConfig, mut opener: SourceOpener, instance: Option<&str>) -> Result<Self, DaemonError> {
        if let Some(path) = &cfg.ipc.iceoryx2_config {
            let fp = FilePath::new(path.as_os_str().as_encoded_bytes()).map_err(ipc("iceoryx2 config path"))?;
            Config::setup_global_config_from_file(&fp).map_err(ipc("loading the iceoryx2 config"))?;
            info!(path = %path.display(), "iceoryx2 config loaded");
        }
        let cleaned = clean_dead_nodes(Config::global_config());
        if cleaned > 0 {
            info!(cleaned, "cleaned up after a crashed earlier instance");
        }
        let names = ServiceNames::for_instance(instance);
        let node = NodeBuilder::new()
            .name(&"shieldposed".try_into().map_err(ipc("node name"))?)
            .create::<ipc::Service>()
            .map_err(ipc("creating the node"))?;
        let svc = node
            .service_builder(&names.attitude.as_str().try_into().map_err(ipc("attitude service name"))?)
            .publish_subscribe::<FaceAttitude>()
            .max_subscribers(cfg.ipc.max_subscribers)
            .subscriber_max_buffer_size(cfg.ipc.subscriber_max_buffer)
            .history_size(cfg.ipc.history)
            .max_publishers(1)
            .open_or_create()
            .map_err(ipc("attitude service"))?;
        let attitude = svc.publisher_builder().create().map_err(ipc("attitude publisher"))?;
        let ssvc = node
            .service_builder(&names.stats.as_str().try_into().map_err(ipc("stats service name"))?)
            .publish_subscribe::<DaemonStats>()
            .max_subscribers(cfg.ipc.max_subscribers)
            .subscriber_max_buffer_size(cfg.ipc.subscriber_max_buffer.min(64))
            .history_size(1)
            .max_publishers(1)
            .open_or_create()
            .map_err(ipc("stats service"))?;
        let stats = ssvc.publisher_builder().create().map_err(ipc("stats publisher"))?;
        let esvc = node
            .service_builder(&names.event.as_str().try_into().map_err(ipc("event service name"))?)
            .event()
            .open_or_create()
            .map_err(ipc("event service"))?;
        let event = esvc.notifier_builder().create().map_err(ipc("event notifier"))?;
        let current = match opener() {
            Ok(s) => {
                info!(source = s.name(), "frame source open");
                Some(s)
            }
            Err(e) if e.is_retryable() => {
                warn!("frame source not available yet ({e}); publishing flagged data and retrying");
                None
            }
            Err(e) => return Err(e.into()),
        };
        let g = cfg.support.geometry;
        let engine = Engine::new(
            g,
            cfg.support.sensors.length_sigma_mm,
            cfg.checks,
            cfg.cycle.stale.as_nanos() as u64,
            cfg.layout.map.clone(),
            &cfg.supports,
        );
        let now = Instant::now();
        Ok(Daemon {
            engine,
            source: SourceSlot {
                current,
                opener,
                retry_at: now,
                backoff: Duration::from_millis(500),
                errors: 0,
                last_error_log: None,
            },
            frames: vec![ReceivedFrame::EMPTY; FRAME_BUFFER],
            max_frames: cfg.cycle.max_frames_per_cycle,
            period: cfg.cycle.period,
            deadline: cfg.cycle.deadline,
            stats_interval: cfg.cycle.stats_interval,
            node,
            attitude,
            stats,
            event,
            sd: SdNotifier::from_env(),
            mono_base_ns: monotonic_ns(),
            cycle: 0,
            work_hist: Histogram::new(),
            lat_hist: Histogram::new(),
            work_total: Histogram::new(),
            lat_total: Histogram::new(),
            deadline_misses: 0,
            stalled_misses: 0,
            connection_misses: 0,
            upkeep_max_ns: 0,
            witness: None,
            interval_misses: 0,
            interval_cycles: 0,
            misses_since_log: 0,
            last_miss_log: None,
            stats_seq: 0,
            interval_start: now,
            frames_at_interval: 0,
            last_summary: CycleSummary::default(),
            last_ping: now,
            source_finished_cycles: 0,
            link: match &cfg.source {
                SourceConfig::SocketCan { interface, .. } => Some(LinkWatch::start(interface)),
                SourceConfig::Candump { .. } => None,
            },
        })
    }

    /// Tells systemd the daemon is ready (after the services exist).
    pub fn notify_ready(&self) {
        self.sd.send("READY=1");
        self.sd.send(&format!("STATUS=publishing {} supports every {:?}", self.engine.supports(), self.period));
    }

    /// The engine (counters, for tests and the summary).
    pub fn engine(&self) -> &Engine {
        &self.engine
    }

    /// Drains the source (opening it when due); returns the frames taken.
    fn poll_source(&mut self) -> usize {
        let slot = &mut self.source;
        if slot.current.is_none() {
            if Instant::now() < slot.retry_at {
                return 0;
            }
            match (slot.opener)() {
                Ok(s) => {
                    tracing::debug!(source = s.name(), "frame source open");
                    slot.current = Some(s);
                }
                Err(e) => {
                    slot.errors += 1;
                    let now = Instant::now();
                    if slot.last_error_log.is_none_or(|t| now - t >= Duration::from_secs(10)) {
                        warn!("frame source still unavailable ({e}); retrying every {:?}", slot.backoff);
                        slot.last_error_log = Some(now);
                    }
                    slot.retry_at = now + slot.backoff;
                    slot.backoff = (slot.backoff * 2).min(Duration::from_secs(10));
                    return 0;
                }
            }
        }
        let Some(src) = slot.current.as_mut() else { return 0 };
        let mut taken = 0usize;
        while taken < self.max_frames {
            let room = (self.max_frames - taken).min(self.frames.len());
            match src.poll(&mut self.frames[..room]) {
                Ok(0) => break,
                Ok(n) => {
                    for f in &self.frames[..n] {
                        self.engine.ingest(f);
                    }
                    taken += n;
                    // Frames flow: the source is healthy again, so the next failure retries fast.
                    slot.backoff = Duration::from_millis(500);
                }
                Err(e) => {
                    slot.errors += 1;
                    let now = Instant::now();
                    // A link that is down lets the socket open but fails the first read (ENETDOWN):
                    // keep backing off across such open-then-fail rounds, and say so once in 10 s.
                    if slot.last_error_log.is_none_or(|t| now - t >= Duration::from_secs(10)) {
                        warn!(source = src.name(), "frame source failed ({e}); reopening every {:?}", slot.backoff);
                        slot.last_error_log = Some(now);
                    }
                    slot.current = None;
                    slot.retry_at = now + slot.backoff;
                    slot.backoff = (slot.backoff * 2).min(Duration::from_secs(10));
                    return taken;
                }
            }
        }
        taken
    }

    /// Statistics samples published so far.
    pub fn stats_samples(&self) -> u64 {
        self.stats_seq
    }

    /// Whether a finite source has delivered everything.
    pub fn source_finished(&self) -> bool {
        self.source.current.as_ref().is_some_and(|s| s.is_finished())
    }

    /// Link changes seen (down or up) since start.
    pub fn link_changes(&self) -> u64 {
        self.link.as_ref().map_or(0, |l| l.changes)
    }

    /// Attaches a stall witness (see [`crate::witness`]): from then on each deadline miss is
    /// also classified as the platform's or the work's.
    pub fn attach_witness(&mut self, witness: StallWitness) {
        self.witness = Some(witness);
    }

    /// One cycle: connection upkeep, drain, solve, publish, notify, measure.
    ///
    /// The upkeep first brings the ports' connections up to date with the subscribers and
    /// listeners that came or went, timed, so a miss it accounts for is counted apart
    /// ([`MissCause`]); iceoryx2 would otherwise do the same inside the send.
    pub fn cycle(&mut self) -> Result<CycleSummary, DaemonError> {
        let stalled0 = self.witness.as_ref().map_or(0, StallWitness::stalled_ns);
        let t0 = Instant::now();
        let upkeep_ns = self.update_connections()?;
        if let Some(link) = &mut self.link {
            // Logs a transition; the supports' STALE flags carry the outage in the samples.
            link.poll();
        }
        let frames = self.poll_source();
        let t_drained = Instant::now();
        let now_ns = wall_ns();
        let newest = self.engine.take_newest_frame_ns();
        let mut sample = self.attitude.loan_uninit().map_err(ipc("loaning an attitude sample"))?;
        let t_loaned = Instant::now();
        let base_ns = self.mono_base_ns;
        let clock = move || monotonic_ns().saturating_sub(base_ns);
        let (face, summary) = self.engine.write_face(now_ns, sample.payload_mut(), &clock);
        let t_solved = Instant::now();
        face.cycle = self.cycle;
        face.newest_frame_ns = newest;
        face.monotonic_ns = clock();
        let publish_wall = wall_ns();
        face.wall_clock_ns = publish_wall;
        // SAFETY: `Engine::write_face` (through `FaceAttitude::write_in_place`) initialised every
        // byte of the payload.
        let sample = unsafe { sample.assume_init() };
        sample.send().map_err(ipc("sending the attitude sample"))?;
        self.event
            .notify_with_custom_event_id(EventId::new(PublishEvent::Attitude.event_id()))
            .map_err(ipc("notifying subscribers"))?;
        let work = t0.elapsed();
        let work_ns = work.as_nanos() as u64;
        self.work_hist.record(work_ns);
        if newest > 0 && publish_wall >= newest {
            self.lat_hist.record(publish_wall - newest);
        }
        self.cycle += 1;
        self.interval_cycles += 1;
        if work > self.deadline {
            self.deadline_misses += 1;
            self.interval_misses += 1;
            self.misses_since_log += 1;
            // The witness runs above this thread: whatever held it off, held this cycle off too,
            // and it has recorded that before this thread got the CPU back.
            let stalled_ns = self.witness.as_ref().map_or(0, |w| w.stalled_ns() - stalled0);
            match MissCause::of(work_ns, stalled_ns, upkeep_ns, self.deadline.as_nanos() as u64) {
                MissCause::Platform => self.stalled_misses += 1,
                MissCause::ConnectionUpkeep => self.connection_misses += 1,
                MissCause::Work => {}
            }
            let now = Instant::now();
            if self.last_miss_log.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                warn!(
                    cycle = self.cycle - 1,
                    work_us = work_ns / 1000,
                    platform_stall_us = stalled_ns / 1000,
                    connection_upkeep_us = upkeep_ns / 1000,
                    drain_us = ((t_drained - t0).as_nanos() as u64).saturating_sub(upkeep_ns) / 1000,
                    frames,
                    loan_us = (t_loaned - t_drained).as_micros() as u64,
                    solve_us = (t_solved - t_loaned).as_micros() as u64,
                    deadline_us = self.deadline.as_micros() as u64,
                    misses = self.misses_since_log,
                    "deadline missed"
                );
                self.misses_since_log = 0;
                self.last_miss_log = Some(now);
            }
        }
        self.last_summary = summary;
        if self.interval_start.elapsed() >= self.stats_interval {
            self.publish_stats()?;
        }
        if let Some(wd) = self.sd.watchdog()
            && self.last_ping.elapsed() >= wd / 2
        {
            self.sd.ping();
            self.last_ping = Instant::now();
        }
        Ok(summary)
    }

    /// Brings the ports' connections up to date with the subscribers and listeners that came or
    /// went, and returns how long that took. iceoryx2 does this inside the next `send` or
    /// `notify` anyway (opening each newcomer's shared-memory connection file, mapping it,
    /// delivering history; closing and unlinking a leaver's): up to 0.26 ms natively for a
    /// `shieldpose status --once` joining or leaving, 3-6 ms in the emulated VM, against 2-3 us
    /// logged in slow cycles when nothing changed. Doing it first, timed, lets a cycle that
    /// overran because a subscriber came or went be told from one that overran through its own
    /// work; it is still counted as a miss.
    fn update_connections(&mut self) -> Result<u64, DaemonError> {
        let t = Instant::now();
        self.attitude.update_connections().map_err(ipc("updating the attitude subscribers' connections"))?;
        self.stats.update_connections().map_err(ipc("updating the statistics subscribers' connections"))?;
        self.event.update_connections().map_err(ipc("updating the listeners' connections"))?;
        let ns = t.elapsed().as_nanos() as u64;
        self.upkeep_max_ns = self.upkeep_max_ns.max(ns);
        Ok(ns)
    }

    fn publish_stats(&mut self) -> Result<(), DaemonError> {
        let interval = self.interval_start.elapsed();
        let c = self.engine.counters();
        let mut s = DaemonStats::ZEROED;
        s.supports_in_use = self.engine.supports() as u32;
        s.sequence = self.stats_seq;
        s.monotonic_ns = monotonic_ns().saturating_sub(self.mono_base_ns);
        s.wall_clock_ns = wall_ns();
        s.interval_ns = interval.as_nanos() as u64;
        s.cycles_total = self.cycle;
        s.frames_total = c.frames;
        s.frames_per_s = (c.frames - self.frames_at_interval) as f64 / interval.as_secs_f64().max(1e-9);
        for (k, v) in c.decode.rejected.iter().enumerate().take(DECODE_ERROR_SLOTS) {
            s.decode_errors_total[k] = *v;
        }
        s.last_unknown_id = c.decode.last_unknown_id.map_or(NO_CAN_ID, |id| id.to_canid_t());
        s.distinct_unknown_ids = c.distinct_unknown_ids;
        s.source_errors_total = self.source.errors;
        s.stale_sensors = self.last_summary.stale_sensors;
        s.missing_sensors = self.last_summary.missing_sensors;
        s.stale_supports = self.last_summary.stale_supports;
        s.missing_supports = self.last_summary.missing_supports;
        s.cycle_work = self.work_hist.summary();
        s.input_to_publish = self.lat_hist.summary();
        s.deadline_misses_total = self.deadline_misses;
        s.solver_failures_total = c.solver_failures;
        s.interval_cycles = self.interval_cycles;
        s.interval_deadline_misses = self.interval_misses;
        let frames_now = c.frames;
        let sample = self.stats.loan_uninit().map_err(ipc("loaning a stats sample"))?;
        sample.write_payload(s).send().map_err(ipc("sending stats"))?;
        self.event
            .notify_with_custom_event_id(EventId::new(PublishEvent::Stats.event_id()))
            .map_err(ipc("notifying subscribers"))?;
        self.work_total.merge(&self.work_hist);
        self.lat_total.merge(&self.lat_hist);
        self.work_hist.clear();
        self.lat_hist.clear();
        self.interval_misses = 0;
        self.interval_cycles = 0;
        self.frames_at_interval = frames_now;
        self.interval_start = Instant::now();
        self.stats_seq += 1;
        Ok(())
    }

    /// Runs cycles every period until SIGTERM/SIGINT or a limit. SIGTERM is seen at the next
    /// cycle boundary (within one period).
    pub fn run(&mut self, limits: RunLimits) -> Result<RunSummary, DaemonError> {
        let start = Instant::now();
        let mut next = Instant::now();
        loop {
            self.cycle()?;
            if limits.max_cycles.is_some_and(|m| self.cycle >= m)
                || limits.duration.is_some_and(|d| start.elapsed() >= d)
            {
                break;
            }
            if limits.stop_at_source_end && self.source_finished() {
                self.source_finished_cycles += 1;
                if self.source_finished_cycles > 1 {
                    break;
                }
            }
            if limits.no_sleep {
                if self.node.wait(Duration::ZERO).is_err() {
                    break;
                }
                continue;
            }
            next += self.period;
            let now = Instant::now();
            if next < now {
                // Overran a whole period: do not try to catch up with a burst of cycles.
                next = now;
            }
            if self.node.wait(next - now).is_err() {
                info!("termination requested");
                break;
            }
        }
        self.sd.send("STOPPING=1");
        self.publish_stats()?;
        Ok(self.summary())
    }

    /// Totals so far.
    pub fn summary(&self) -> RunSummary {
        let mut work = self.work_total.clone();
        work.merge(&self.work_hist);
        let mut lat = self.lat_total.clone();
        lat.merge(&self.lat_hist);
        let c = self.engine.counters();
        RunSummary {
            cycles: self.cycle,
            frames: c.frames,
            deadline_misses: self.deadline_misses,
            stalled_misses: self.stalled_misses,
            connection_misses: self.connection_misses,
            upkeep_max_ns: self.upkeep_max_ns,
            stalled_ns: self.witness.as_ref().map_or(0, StallWitness::stalled_ns),
            witnessed: self.witness.is_some(),
            work: work.summary(),
            latency: lat.summary(),
            solver_failures: c.solver_failures,
            rejected_frames: c.decode.rejected.iter().sum(),
            rejected_by_kind: core::array::from_fn(|k| c.decode.rejected.get(k).copied().unwrap_or(0)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::MissCause;

    #[test]
    fn a_miss_is_put_down_to_what_alone_accounts_for_it() {
        const D: u64 = 2_000_000;
        // 3 ms cycle: a 1.5 ms witnessed stall accounts for it, whatever the upkeep.
        assert_eq!(MissCause::of(3_000_000, 1_500_000, 0, D), MissCause::Platform);
        assert_eq!(MissCause::of(3_000_000, 1_500_000, 2_000_000, D), MissCause::Platform);
        // No stall; 1 ms upkeep (a subscriber joined) leaves 2 ms: the upkeep's.
        assert_eq!(MissCause::of(3_000_000, 0, 1_000_000, D), MissCause::ConnectionUpkeep);
        // A stall and an upkeep that each fall short are not added (they may overlap): work.
        assert_eq!(MissCause::of(3_000_000, 600_000, 600_000, D), MissCause::Work);
        // Neither: the work's.
        assert_eq!(MissCause::of(3_000_000, 0, 300, D), MissCause::Work);
        assert_eq!(MissCause::of(2_000_001, 0, 0, D), MissCause::Work);
    }
}
