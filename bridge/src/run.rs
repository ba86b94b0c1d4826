//! The bridge's loop: local iceoryx2 services to Zenoh and the surface's targets back.
//!
//! One thread. It sleeps in an iceoryx2 WaitSet on the daemon's event service (woken after every
//! attitude, statistics or alarm sample) with a 20 ms tick, so a target from the surface waits at
//! most one tick before it reaches the control loop. Per wake it drains every waiting sample:
//!
//! - attitudes: the newest waiting sample, sent when its own `monotonic_ns` reaches the next due
//!   time of the configured rate (a fixed grid, so 10 Hz from a 100 Hz daemon is exactly every
//!   tenth cycle and does not drift), encoded straight from shared memory ([`crate::wire`]);
//!   older ones waiting beside it are superseded, and the service's history sample, which the
//!   daemon published before the bridge subscribed, is not carried ([`AttitudeGate`]);
//! - statistics: every sample (or decimated the same way);
//! - alarms: every record, with congestion control `Block`, priority real-time and no batching;
//!   the bridge keeps the set of active alarms and sends it again whenever a subscriber appears
//!   on the surface (a surface that starts or reconnects after an alarm was raised still shows
//!   it; the surface takes a repeated raise as a refresh);
//! - targets from Zenoh: checked (wire layout, kind, support id, finite values, age), given this
//!   bridge's own sequence numbers (the control loop orders records per publisher) and published
//!   on the local target service. The control loop keeps all its interlocks: the bridge only
//!   delivers.
//!
//! A liveliness token `shieldpose/<face>/<pc>/alive` exists for as long as the bridge runs; the
//! surface marks the PC offline when it goes (a killed process closes its socket at once; a dead
//! link is noticed within the lease).

use crate::keys::{self, Stream};
use crate::wire::{self, Kind, Message, Stamp};
use crate::zconf;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use shieldpose_config::bridge::{BridgeConfig, Congestion, StreamPolicy};
use shieldpose_shm_types::{
    AlarmRecord, DaemonStats, LAYOUT_VERSION, ServiceNames, TargetCommand, open_target_service,
};
use shieldpose_subscribers::conn;
use shieldpose_subscribers::status::ActiveAlarms;
use std::time::{Duration, Instant, SystemTime};
use tracing::{info, warn};
use zenoh::Wait as _;
use zenoh::qos::{CongestionControl, Priority};

/// WaitSet tick: the longest a surface target waits before it is handed on.
const TICK: Duration = Duration::from_millis(20);

/// How often the bridge logs its counters.
const REPORT_EVERY: Duration = Duration::from_secs(60);

/// Everything that stops the bridge.
#[derive(Debug, thiserror::Error)]
pub enum BridgeError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Ipc(#[from] conn::SubscriberError),
    /// Zenoh refused the configuration or a declaration.
    #[error("zenoh: {what}: {detail}")]
    Zenoh {
        /// What was being done.
        what: &'static str,
        /// Zenoh's error.
        detail: String,
    },
}

impl From<shieldpose_shm_types::IpcError> for BridgeError {
    fn from(e: shieldpose_shm_types::IpcError) -> Self {
        BridgeError::Ipc(e.into())
    }
}

fn zerr<E: core::fmt::Display>(what: &'static str) -> impl FnOnce(E) -> BridgeError {
    move |e| BridgeError::Zenoh { what, detail: e.to_string() }
}

/// What a bridge run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BridgeSummary {
    /// Attitude samples received from the daemon.
    pub attitudes_in: u64,
    /// Attitude samples sent to Zenoh.
    pub attitudes_sent: u64,
    /// Attitude samples not sent because a newer one was waiting beside them (the bridge fell
    /// behind the daemon).
    pub attitudes_superseded: u64,
    /// Attitude samples not sent because the daemon published them before the bridge subscribed
    /// (the service's history: at most one per run).
    pub attitudes_from_history: u64,
    /// Statistics samples sent.
    pub stats_sent: u64,
    /// Alarm records sent (replays of active alarms included).
    pub alarms_sent: u64,
    /// Times the active alarms were sent again because a surface subscriber appeared.
    pub alarm_replays: u64,
    /// Zenoh puts that failed (logged each).
    pub put_errors: u64,
    /// Targets handed to the local control loop.
    pub targets_forwarded: u64,
    /// Targets refused (undecodable, wrong layout, invalid values, too old; logged each).
    pub targets_refused: u64,
}

/// Nanoseconds since the unix epoch now.
pub fn wall_ns() -> u64 {
    SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Decides which samples of a stream go out: a fixed grid of due times in the samples' own
/// clock, so that a 10 Hz rate from a 100 Hz daemon takes exactly every tenth sample.
#[derive(Debug, Clone, Copy)]
pub struct Decimator {
    interval_ns: u64,
    next_due_ns: Option<u64>,
}

impl Decimator {
    /// A decimator for the least interval `min_interval` (zero: every sample).
    pub fn new(min_interval: Duration) -> Self {
        Decimator { interval_ns: min_interval.as_nanos() as u64, next_due_ns: None }
    }

    /// Whether the sample stamped `t_ns` (monotonic) goes out.
    pub fn take(&mut self, t_ns: u64) -> bool {
        if self.interval_ns == 0 {
            return true;
        }
        // A twentieth of the interval absorbs the daemon's cycle jitter (at 10 Hz: 5 ms, less
        // than one 100 Hz cycle, so a sample one cycle early is never taken).
        let slack = self.interval_ns / 20;
        match self.next_due_ns {
            // Stamps far before the grid: the daemon restarted (its monotonic clock started
            // again); fall through to restarting the grid.
            Some(due) if t_ns.saturating_add(2 * self.interval_ns) < due => {
                self.next_due_ns = Some(t_ns + self.interval_ns);
                true
            }
            Some(due) if t_ns + slack < due => false,
            Some(due) if t_ns < due + self.interval_ns => {
                self.next_due_ns = Some(due + self.interval_ns);
                true
            }
            // First sample, or the stream paused (or the daemon restarted): restart the grid.
            _ => {
                self.next_due_ns = Some(t_ns + self.interval_ns);
                true
            }
        }
    }
}

/// Which of the daemon's attitude samples go out: the rate's [`Decimator`], and before it the
/// service's history.
///
/// Why: iceoryx2 hands a new subscriber the daemon's last sample (`ipc.history = 1`), published
/// before the bridge subscribed. Carried at the first wake it would reach the surface up to one
/// daemon period old (101-103 ms at the face benchmark's 10 Hz, `bench/face/README.md`) and, by
/// taking the rate's slot, hold back the fresh sample behind it. So the first sample offered is
/// dropped if it was published before the subscription (both clocks are this host's
/// `CLOCK_REALTIME`); only that one is ever compared, so a clock step later cannot stop the
/// stream. The surface gets its first attitude one period after the bridge subscribes at most.
#[derive(Debug, Clone, Copy)]
pub struct AttitudeGate {
    rate: Decimator,
    subscribed_wall_ns: Option<u64>,
}

/// What [`AttitudeGate::offer`] decided for a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Offer {
    /// Send it.
    Send,
    /// Not due on the rate's grid.
    NotDue,
    /// Published before the bridge subscribed: the service's history.
    History,
}

impl AttitudeGate {
    /// A gate for a subscriber created at `subscribed_wall_ns` (unix ns) that sends at most one
    /// sample per `min_interval` (zero: every sample).
    pub fn new(min_interval: Duration, subscribed_wall_ns: u64) -> Self {
        AttitudeGate { rate: Decimator::new(min_interval), subscribed_wall_ns: Some(subscribed_wall_ns) }
    }

    /// Whether the sample published at `wall_clock_ns` (unix ns) and stamped `monotonic_ns`
    /// goes out. Offer only the newest of the samples waiting at a wake.
    pub fn offer(&mut self, wall_clock_ns: u64, monotonic_ns: u64) -> Offer {
        if self.subscribed_wall_ns.take().is_some_and(|t| wall_clock_ns < t) {
            return Offer::History;
        }
        if self.rate.take(monotonic_ns) { Offer::Send } else { Offer::NotDue }
    }
}

/// One Zenoh stream: its publisher, sequence counter and reused encode buffer.
struct Outbound {
    publisher: zenoh::pubsub::Publisher<'static>,
    sequence: u64,
    buffer: Vec<u8>,
}

impl Outbound {
    fn new(
        session: &zenoh::Session,
        key: String,
        policy: StreamPolicy,
        priority: Priority,
        express: bool,
    ) -> Result<Self, BridgeError> {
        let congestion = match policy.congestion {
            Congestion::Drop => CongestionControl::Drop,
            Congestion::Block => CongestionControl::Block,
        };
        let publisher = session
            .declare_publisher(key)
            .congestion_control(congestion)
            .priority(priority)
            .express(express)
            .wait()
            .map_err(zerr("declaring a publisher"))?;
        Ok(Outbound { publisher, sequence: 0, buffer: Vec::new() })
    }

    fn stamp(&mut self, session_id: u64) -> Stamp {
        let s = Stamp { sequence: self.sequence, session_id, sent_wall_ns: wall_ns() };
        self.sequence += 1;
        s
    }

    /// Puts the encoded buffer; a failure is logged and counted, never fatal (the link may be down).
    fn put(&mut self, errors: &mut u64) {
        let bytes = std::mem::take(&mut self.buffer);
        if let Err(e) = self.publisher.put(bytes).wait() {
            *errors += 1;
            warn!(key = %self.publisher.key_expr(), "put failed: {e}");
        }
    }
}

/// Checks a target from the surface before it may reach the control loop.
///
/// # Errors
/// Why it is refused.
pub fn check_target(t: &TargetCommand, now_ns: u64, max_age: Option<Duration>) -> Result<(), String> {
    if t.layout_version != LAYOUT_VERSION {
        return Err(format!("layout version {} (this build: {LAYOUT_VERSION})", t.layout_version));
    }
    if t.support_id == 0 || t.support_id > 255 {
        return Err(format!("support id {} outside 1..=255", t.support_id));
    }
    if t.flags & !TargetCommand::CLEAR != 0 {
        return Err(format!("unknown flags {:#04x}", t.flags));
    }
    if t.source().is_none() {
        return Err(format!("unknown source code {}", t.source));
    }
    if t.flags & TargetCommand::CLEAR == 0 && !(t.height_mm.is_finite() && t.pitch_deg.is_finite()) {
        return Err(format!("height {} mm / pitch {} deg not finite", t.height_mm, t.pitch_deg));
    }
    if let Some(max) = max_age {
        let age_ns = now_ns as i128 - t.wall_clock_ns as i128;
        let max_ns = max.as_nanos() as i128;
        if age_ns > max_ns || age_ns < -max_ns {
            return Err(format!(
                "set {:.1} s ago, more than the {:.1} s allowed (a delayed command must not move a support; or the clocks disagree)",
                age_ns as f64 / 1e9,
                max.as_secs_f64()
            ));
        }
    }
    Ok(())
}

fn open_alarms(node: &Node<ipc::Service>, names: &ServiceNames) -> Option<Subscriber<ipc::Service, AlarmRecord, ()>> {
    let sub = conn::alarm_subscriber(node, names)?;
    info!(service = %names.alarm, "carrying alarm records");
    Some(sub)
}

fn open_stats(node: &Node<ipc::Service>, names: &ServiceNames) -> Option<Subscriber<ipc::Service, DaemonStats, ()>> {
    let name = conn::service_name(&names.stats).ok()?;
    let svc = node.service_builder(&name).publish_subscribe::<DaemonStats>().open().ok()?;
    let max = svc.static_config().subscriber_max_buffer_size();
    svc.subscriber_builder().buffer_size(max.min(16)).create().ok()
}

/// A publisher on the local target service (its parameters: [`open_target_service`]).
fn target_publisher(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
) -> Result<Publisher<ipc::Service, TargetCommand, ()>, BridgeError> {
    let svc = open_target_service(node, &conn::service_name(&names.target)?).map_err(conn::ipc("target service"))?;
    Ok(svc.publisher_builder().create().map_err(conn::ipc("target publisher"))?)
}

/// Opens the Zenoh session, retrying (0.5 s doubling to 8 s) while no surface endpoint answers
/// or the handshake is refused: a support PC keeps working while the surface or the link is down,
/// and its bridge connects when they come back. Each failure is logged (the first three, then
/// every tenth). `None` when a termination signal came first.
pub fn open_retrying(
    node: &Node<ipc::Service>,
    config: &zenoh::Config,
    endpoints: &[String],
) -> Option<zenoh::Session> {
    let mut delay = Duration::from_millis(500);
    let mut failures = 0u64;
    loop {
        match zenoh::open(config.clone()).wait() {
            Ok(session) => {
                if failures > 0 {
                    info!(failures, "connected to the surface");
                }
                return Some(session);
            }
            Err(e) => {
                failures += 1;
                // Every failure at first, then every tenth: a long outage does not flood the journal.
                if failures <= 3 || failures.is_multiple_of(10) {
                    warn!(?endpoints, failures, retry_in_s = delay.as_secs_f64(), "surface not reachable: {e}");
                }
            }
        }
        if node.wait(delay).is_err() {
            return None;
        }
        delay = (delay * 2).min(Duration::from_secs(8));
    }
}

/// Runs the bridge until SIGTERM/SIGINT.
///
/// # Errors
/// [`BridgeError`] when iceoryx2 or Zenoh cannot be set up (a failing put is only counted).
pub fn run(cfg: &BridgeConfig) -> Result<BridgeSummary, BridgeError> {
    conn::load_iceoryx2_config(cfg.iceoryx2_config.as_deref())?;
    let names = ServiceNames::for_instance(cfg.instance.as_deref());
    let node = conn::node("shieldpose-bridge")?;
    let zconfig = zconf::zenoh_config(&cfg.zenoh, &cfg.face)
        .map_err(|detail| BridgeError::Zenoh { what: "configuration", detail })?;
    let Some(session) = open_retrying(&node, &zconfig, &cfg.zenoh.connect) else {
        info!("termination requested before the surface answered");
        return Ok(BridgeSummary::default());
    };
    let session_id = wall_ns();
    let key = |s: Stream| keys::key(&cfg.face, &cfg.pc, s);
    let _alive = session
        .liveliness()
        .declare_token(key(Stream::Alive))
        .wait()
        .map_err(zerr("declaring the liveliness token"))?;
    let mut attitude_out = Outbound::new(&session, key(Stream::Attitude), cfg.attitude, Priority::DataHigh, false)?;
    let mut stats_out = Outbound::new(&session, key(Stream::Stats), cfg.stats, Priority::Data, false)?;
    let mut alarm_out = Outbound::new(&session, key(Stream::Alarm), cfg.alarm, Priority::RealTime, true)?;
    let targets_in = if cfg.accept_targets {
        Some(session.declare_subscriber(key(Stream::Target)).wait().map_err(zerr("subscribing to targets"))?)
    } else {
        None
    };
    let target_pub = if cfg.accept_targets { Some(target_publisher(&node, &names)?) } else { None };
    info!(face = %cfg.face, pc = %cfg.pc, zid = %session.zid(), endpoints = ?cfg.zenoh.connect, "bridge up, waiting for shieldposed");

    let mut summary = BridgeSummary::default();
    let Some(services) = conn::wait_for_daemon(&node, &names, None)? else {
        info!("termination requested before the daemon appeared");
        return Ok(summary);
    };
    let (attitude, _) = conn::attitude_subscriber(&services, 16)?;
    let mut attitude_gate = AttitudeGate::new(cfg.attitude.min_interval, wall_ns());
    let listener = conn::listener(&services)?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(conn::ipc("creating the WaitSet"))?;
    let _guard = waitset.attach_notification(&listener).map_err(conn::ipc("attaching the listener"))?;
    let mut stats = open_stats(&node, &names);
    let mut alarms = open_alarms(&node, &names);
    let mut stats_rate = Decimator::new(cfg.stats.min_interval);
    let mut target_sequence = 0u64;
    let mut active_alarms = ActiveAlarms::default();
    let mut surface_listening = false;
    let mut last_report = Instant::now();
    let mut last_reopen = Instant::now();
    info!(service = %names.attitude, "carrying");
    loop {
        let result = waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, TICK)
            .map_err(conn::ipc("waiting"))?;
        let _ = listener.try_wait(|_| {});
        // The newest waiting sample only: each is the whole face, so an older one beside it is
        // out of date (assigning releases it to the daemon at once).
        let mut newest = None;
        while let Some(sample) = attitude.receive().map_err(conn::ipc("receiving an attitude sample"))? {
            summary.attitudes_in += 1;
            summary.attitudes_superseded += u64::from(newest.is_some());
            newest = Some(sample);
        }
        if let Some(sample) = newest {
            match attitude_gate.offer(sample.wall_clock_ns, sample.monotonic_ns) {
                Offer::Send => {
                    let stamp = attitude_out.stamp(session_id);
                    wire::encode_attitude(stamp, &sample, &mut attitude_out.buffer);
                    attitude_out.put(&mut summary.put_errors);
                    summary.attitudes_sent += 1;
                }
                Offer::History => summary.attitudes_from_history += 1,
                Offer::NotDue => {}
            }
        }
        if let Some(sub) = &stats {
            while let Some(sample) = sub.receive().map_err(conn::ipc("receiving statistics"))? {
                if stats_rate.take(sample.monotonic_ns) {
                    let stamp = stats_out.stamp(session_id);
                    wire::encode_stats(stamp, &sample, &mut stats_out.buffer);
                    stats_out.put(&mut summary.put_errors);
                    summary.stats_sent += 1;
                }
            }
        }
        if let Some(sub) = &alarms {
            while let Some(record) = sub.receive().map_err(conn::ipc("receiving an alarm record"))? {
                active_alarms.apply(&record);
                let stamp = alarm_out.stamp(session_id);
                wire::encode_alarm(stamp, &record, &mut alarm_out.buffer);
                alarm_out.put(&mut summary.put_errors);
                summary.alarms_sent += 1;
            }
        }
        // A surface subscriber appeared (start, restart, reconnect): it has not seen the alarms
        // raised before; send the active ones again.
        let listening = alarm_out.publisher.matching_status().wait().is_ok_and(|m| m.matching());
        if listening && !surface_listening {
            let replay: Vec<AlarmRecord> = active_alarms.records().copied().collect();
            if !replay.is_empty() {
                info!(alarms = replay.len(), "surface subscribed: sending the active alarms again");
                summary.alarm_replays += 1;
            }
            for record in replay {
                let stamp = alarm_out.stamp(session_id);
                wire::encode_alarm(stamp, &record, &mut alarm_out.buffer);
                alarm_out.put(&mut summary.put_errors);
                summary.alarms_sent += 1;
            }
        }
        surface_listening = listening;
        if let (Some(sub), Some(publisher)) = (&targets_in, &target_pub) {
            while let Ok(Some(sample)) = sub.try_recv() {
                let bytes = sample.payload().to_bytes();
                let checked = match wire::decode_expecting(&bytes, Kind::Target) {
                    Ok(Message::Target { target, .. }) => {
                        check_target(&target, wall_ns(), cfg.target_max_age).map(|()| target)
                    }
                    Ok(_) => unreachable!("decode_expecting returned another kind"),
                    Err(e) => Err(e.to_string()),
                };
                match checked {
                    Ok(mut target) => {
                        target.sequence = target_sequence;
                        target_sequence += 1;
                        publisher.send_copy(target).map_err(conn::ipc("publishing a target"))?;
                        summary.targets_forwarded += 1;
                        info!(
                            support = target.support_id,
                            height_mm = target.height_mm,
                            pitch_deg = target.pitch_deg,
                            clear = target.flags & TargetCommand::CLEAR != 0,
                            "target from the surface handed to the control loop"
                        );
                    }
                    Err(reason) => {
                        summary.targets_refused += 1;
                        warn!(key = %sample.key_expr(), "target refused: {reason}");
                    }
                }
            }
        }
        if matches!(result, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) {
            info!("termination requested");
            break;
        }
        if last_reopen.elapsed() >= Duration::from_secs(1) {
            if alarms.is_none() {
                alarms = open_alarms(&node, &names);
            }
            if stats.is_none() {
                stats = open_stats(&node, &names);
            }
            last_reopen = Instant::now();
        }
        if last_report.elapsed() >= REPORT_EVERY {
            info!(?summary, "bridge counters");
            last_report = Instant::now();
        }
    }
    info!(?summary, "bridge stopped");
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_shm_types::TargetSource;

    #[test]
    fn decimator_takes_every_tenth_sample_of_a_jittery_100_hz_stream() {
        let mut d = Decimator::new(Duration::from_millis(100));
        let mut taken = 0;
        for i in 0..1000u64 {
            // +-3 ms of jitter around a 10 ms grid.
            let jitter = [0i64, 3, -2, 1, -3, 2][i as usize % 6];
            let t = (i * 10_000_000) as i64 + jitter * 1_000_000 + 1_000_000_000;
            if d.take(t as u64) {
                taken += 1;
            }
        }
        assert_eq!(taken, 100);
        let mut every = Decimator::new(Duration::ZERO);
        assert!((0..10).all(|i| every.take(i)));
    }

    /// The first sample offered is the service's history when it was published before the
    /// subscription, and is then not carried; after it the clock is never compared again, so
    /// later samples go out by the rate alone, whatever their wall clock says.
    #[test]
    fn the_history_sample_is_not_carried_and_only_it_is_compared() {
        let subscribed = 1_000_000_000_000u64;
        let mut gate = AttitudeGate::new(Duration::ZERO, subscribed);
        assert_eq!(gate.offer(subscribed - 40_000_000, 5), Offer::History);
        assert_eq!(gate.offer(subscribed + 60_000_000, 6), Offer::Send);
        // A clock stepped back after the subscription does not stop the stream.
        assert_eq!(gate.offer(subscribed - 1_000_000_000, 7), Offer::Send);
        // A first sample published after the subscription goes out, and the rate still applies.
        let mut gate = AttitudeGate::new(Duration::from_millis(100), subscribed);
        assert_eq!(gate.offer(subscribed + 1, 1_000_000_000), Offer::Send);
        assert_eq!(gate.offer(subscribed + 10_000_000, 1_010_000_000), Offer::NotDue);
        assert_eq!(gate.offer(subscribed + 100_000_000, 1_100_000_000), Offer::Send);
    }

    #[test]
    fn decimator_restarts_after_a_pause_or_a_clock_jump_back() {
        let mut d = Decimator::new(Duration::from_millis(100));
        assert!(d.take(1_000_000_000));
        assert!(!d.take(1_010_000_000));
        assert!(d.take(9_000_000_000), "after a pause");
        assert!(d.take(5_000_000), "daemon restarted: its monotonic stamps are earlier");
    }

    fn target() -> TargetCommand {
        TargetCommand {
            sequence: 0,
            wall_clock_ns: 1_000_000_000_000,
            height_mm: 2300.0,
            pitch_deg: 0.0,
            support_id: 5,
            source: TargetSource::Operator.code(),
            flags: 0,
            layout_version: LAYOUT_VERSION,
        }
    }

    #[test]
    fn targets_are_checked_before_they_reach_the_control_loop() {
        let now = 1_000_500_000_000; // 0.5 s later
        let max = Some(Duration::from_secs(5));
        assert_eq!(check_target(&target(), now, max), Ok(()));
        let refused = |t: TargetCommand, now: u64| check_target(&t, now, max).unwrap_err();
        assert!(refused(TargetCommand { support_id: 0, ..target() }, now).contains("support id"));
        assert!(refused(TargetCommand { support_id: 256, ..target() }, now).contains("support id"));
        assert!(refused(TargetCommand { height_mm: f64::NAN, ..target() }, now).contains("finite"));
        assert!(refused(TargetCommand { flags: 0x80, ..target() }, now).contains("flags"));
        assert!(refused(TargetCommand { source: 9, ..target() }, now).contains("source"));
        assert!(refused(TargetCommand { layout_version: 2, ..target() }, now).contains("layout"));
        assert!(refused(target(), now + 10_000_000_000).contains("ago"));
        assert!(refused(target(), 1_000_000_000_000 - 6_000_000_000).contains("clocks"));
        // A clear needs no finite height.
        let clear = TargetCommand { flags: TargetCommand::CLEAR, height_mm: f64::NAN, ..target() };
        assert_eq!(check_target(&clear, now, max), Ok(()));
        assert_eq!(check_target(&target(), u64::MAX / 2, None), Ok(()));
    }
}
