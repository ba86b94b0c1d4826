//! The control loop on the live services: [`ControlLoop::cycle`] drains targets and alarms,
//! takes the newest attitude sample, runs [`Controller::decide`], publishes the
//! [`ValveCommands`] and sends the changed (and, every `refresh`, all) valve frames.
//! [`ControlLoop::expire`] ends the valve pulses between cycles. [`run`] paces both with the
//! node's wait until SIGTERM/SIGINT.

use crate::controller::Controller;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;
use shieldpose_adapters::layout::{VALVE_COMMAND_ID_BASE, VALVE_HOLD};
use shieldpose_adapters::{CanFrame, CanId, Sink};
use shieldpose_config::control::ControlConfig;
use shieldpose_shm_types::{
    AlarmRecord, FaceAttitude, IpcError, MAX_SUPPORTS, PublishEvent, ServiceNames, TargetCommand, TargetSource,
    ValveCommands, ipc, open_target_service,
};
use std::time::{Duration, Instant, SystemTime};
use tracing::{info, warn};

/// Everything that stops the control loop.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// iceoryx2 could not set up or use a port.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// The valve frame sink failed (interface down, disk full); check the `[sink]` section.
    #[error("valve sink: {0}")]
    Sink(#[from] shieldpose_adapters::Error),
}

/// Counters of a run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ControlSummary {
    /// Control cycles run.
    pub cycles: u64,
    /// Cycles whose work exceeded the deadline.
    pub deadline_misses: u64,
    /// Valve frames sent.
    pub frames_sent: u64,
    /// Targets accepted from the target service.
    pub targets_accepted: u64,
    /// Targets refused (unreachable, bad values).
    pub targets_refused: u64,
    /// Cycles without a new attitude sample.
    pub cycles_without_attitude: u64,
}

/// The valve frame `0x480 + n` of support `support` with the group codes (DLC 2).
pub fn valve_frame(support: u8, front: u8, rear: u8) -> Option<CanFrame> {
    let id = CanId::standard(VALVE_COMMAND_ID_BASE + u16::from(support))?;
    CanFrame::classic(id, &[front, rear])
}

/// The control loop with its ports.
pub struct ControlLoop {
    controller: Controller,
    node: Node<ipc::Service>,
    names: ServiceNames,
    attitude: Option<Subscriber<ipc::Service, FaceAttitude, ()>>,
    alarm: Option<Subscriber<ipc::Service, AlarmRecord, ()>>,
    target: Subscriber<ipc::Service, TargetCommand, ()>,
    valve: Publisher<ipc::Service, ValveCommands, ()>,
    event: Notifier<ipc::Service>,
    sink: Option<Box<dyn Sink>>,
    out: Box<ValveCommands>,
    sent: Box<[[u8; 2]; MAX_SUPPORTS]>,
    last_refresh_ns: u64,
    refresh_ns: u64,
    deadline: Duration,
    summary: ControlSummary,
    last_miss_log: Option<Instant>,
}

impl ControlLoop {
    /// Creates the node (`shieldpose-control`), the target and valve services and the event
    /// notifier; subscribes to the attitude and alarm services when they exist (retried each
    /// cycle otherwise). Refused config targets are logged.
    ///
    /// # Errors
    /// [`ControlError::Ipc`].
    pub fn new(cfg: &ControlConfig, sink: Option<Box<dyn Sink>>) -> Result<Self, ControlError> {
        if let Some(path) = &cfg.iceoryx2_config {
            let fp = FilePath::new(path.as_os_str().as_encoded_bytes()).map_err(ipc("iceoryx2 config path"))?;
            Config::setup_global_config_from_file(&fp).map_err(ipc("loading the iceoryx2 config"))?;
        }
        let names = ServiceNames::for_instance(cfg.instance.as_deref());
        let node = NodeBuilder::new()
            .name(&"shieldpose-control".try_into().map_err(ipc("node name"))?)
            .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
            .create::<ipc::Service>()
            .map_err(ipc("creating the node"))?;
        let tsvc = open_target_service(&node, &names.target.as_str().try_into().map_err(ipc("target service name"))?)
            .map_err(ipc("target service"))?;
        let target = tsvc.subscriber_builder().buffer_size(256).create().map_err(ipc("target subscriber"))?;
        let vsvc = node
            .service_builder(&names.valve.as_str().try_into().map_err(ipc("valve service name"))?)
            .publish_subscribe::<ValveCommands>()
            .history_size(1)
            .max_publishers(1)
            .open_or_create()
            .map_err(ipc("valve service"))?;
        let valve = vsvc.publisher_builder().create().map_err(ipc("valve publisher"))?;
        let esvc = node
            .service_builder(&names.event.as_str().try_into().map_err(ipc("event service name"))?)
            .event()
            .open_or_create()
            .map_err(ipc("event service"))?;
        let event = esvc.notifier_builder().create().map_err(ipc("event notifier"))?;
        let (controller, refused) = Controller::new(cfg);
        for (support, e) in &refused {
            warn!(support, "configured target refused: {e}");
        }
        let mut lp = ControlLoop {
            controller,
            node,
            names,
            attitude: None,
            alarm: None,
            target,
            valve,
            event,
            sink,
            out: Box::new(ValveCommands::ZEROED),
            sent: Box::new([[VALVE_HOLD; 2]; MAX_SUPPORTS]),
            last_refresh_ns: 0,
            refresh_ns: cfg.refresh.as_nanos().min(u128::from(u64::MAX)) as u64,
            deadline: cfg.deadline,
            summary: ControlSummary { targets_refused: refused.len() as u64, ..ControlSummary::default() },
            last_miss_log: None,
        };
        lp.subscribe();
        Ok(lp)
    }

    fn subscribe(&mut self) {
        if self.attitude.is_none()
            && let Ok(name) = ServiceName::new(&self.names.attitude)
            && let Ok(svc) = self.node.service_builder(&name).publish_subscribe::<FaceAttitude>().open()
        {
            self.attitude = svc.subscriber_builder().buffer_size(2).create().ok();
            if self.attitude.is_some() {
                info!(service = %self.names.attitude, "subscribed to the daemon's attitudes");
            }
        }
        if self.alarm.is_none()
            && let Ok(name) = ServiceName::new(&self.names.alarm)
            && let Ok(svc) = self.node.service_builder(&name).publish_subscribe::<AlarmRecord>().open()
        {
            let max = svc.static_config().subscriber_max_buffer_size();
            self.alarm = svc.subscriber_builder().buffer_size(max).create().ok();
        }
    }

    /// The control law (targets, alarm state).
    pub fn controller(&self) -> &Controller {
        &self.controller
    }

    /// The control law, to set targets in-process.
    pub fn controller_mut(&mut self) -> &mut Controller {
        &mut self.controller
    }

    /// The last commands.
    pub fn commands(&self) -> &ValveCommands {
        &self.out
    }

    /// Counters so far.
    pub fn summary(&self) -> ControlSummary {
        self.summary
    }

    /// The node (its `wait` ends on SIGTERM/SIGINT).
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    /// One control cycle at monotonic time `now_ns`.
    ///
    /// # Errors
    /// [`ControlError`] when iceoryx2 or the sink fails.
    pub fn cycle(&mut self, now_ns: u64) -> Result<(), ControlError> {
        let t0 = Instant::now();
        self.subscribe();
        while let Some(t) = self.target.receive().map_err(ipc("receiving a target"))? {
            let t = *t;
            let Ok(support) = u8::try_from(t.support_id) else {
                self.summary.targets_refused += 1;
                continue;
            };
            if t.flags & TargetCommand::CLEAR != 0 {
                self.controller.clear_target(support);
                info!(support, "target cleared");
                continue;
            }
            let source = t.source().unwrap_or(TargetSource::Operator);
            match self.controller.set_target(support, t.height_mm, t.pitch_deg, source) {
                Ok(()) => {
                    self.summary.targets_accepted += 1;
                    info!(support, height_mm = t.height_mm, pitch_deg = t.pitch_deg, "target set");
                }
                Err(e) => {
                    self.summary.targets_refused += 1;
                    warn!(support, "target refused: {e}");
                }
            }
        }
        if let Some(alarm) = &self.alarm {
            while let Some(r) = alarm.receive().map_err(ipc("receiving an alarm"))? {
                self.controller.on_alarm(&r);
            }
        }
        let mut newest = None;
        if let Some(att) = &self.attitude {
            while let Some(s) = att.receive().map_err(ipc("receiving an attitude sample"))? {
                newest = Some(s);
            }
        }
        if newest.is_none() {
            self.summary.cycles_without_attitude += 1;
        }
        self.controller.decide(now_ns, newest.as_deref(), &mut self.out);
        drop(newest);
        let refresh = now_ns.saturating_sub(self.last_refresh_ns) >= self.refresh_ns;
        if refresh {
            self.last_refresh_ns = now_ns;
        }
        self.publish_and_send(refresh)?;
        self.summary.cycles += 1;
        let work = t0.elapsed();
        if work > self.deadline {
            self.summary.deadline_misses += 1;
            let now = Instant::now();
            if self.last_miss_log.is_none_or(|t| now - t >= Duration::from_secs(1)) {
                warn!(
                    work_us = work.as_micros() as u64,
                    misses = self.summary.deadline_misses,
                    "control deadline missed"
                );
                self.last_miss_log = Some(now);
            }
        }
        Ok(())
    }

    /// Ends the pulses due at `now_ns`; publishes and sends when a command changed.
    ///
    /// # Errors
    /// As [`Self::cycle`].
    pub fn expire(&mut self, now_ns: u64) -> Result<(), ControlError> {
        if self.controller.expire(now_ns, &mut self.out) {
            self.publish_and_send(false)?;
        }
        Ok(())
    }

    /// Earliest pulse end (monotonic ns).
    pub fn next_pulse_end_ns(&self) -> Option<u64> {
        self.controller.next_pulse_end_ns()
    }

    fn publish_and_send(&mut self, all: bool) -> Result<(), ControlError> {
        self.out.wall_clock_ns = wall_clock_ns();
        let sample = self.valve.loan_uninit().map_err(ipc("loaning a valve sample"))?;
        sample.write_payload(*self.out).send().map_err(ipc("sending valve commands"))?;
        self.event
            .notify_with_custom_event_id(EventId::new(PublishEvent::Valve.event_id()))
            .map_err(ipc("notifying valve commands"))?;
        if let Some(sink) = self.sink.as_mut() {
            for entry in self.out.in_use() {
                let Ok(support) = u8::try_from(entry.support_id) else { continue };
                let codes = [entry.front, entry.rear];
                let slot = &mut self.sent[usize::from(support)];
                if (all || *slot != codes)
                    && let Some(frame) = valve_frame(support, codes[0], codes[1])
                {
                    sink.send(&frame)?;
                    *slot = codes;
                    self.summary.frames_sent += 1;
                }
            }
            sink.flush()?;
        }
        Ok(())
    }
}

/// Runs the loop every `cfg.period` (pulses end in between) until SIGTERM/SIGINT or `limit`;
/// on exit every support is commanded to hold.
///
/// # Errors
/// [`ControlError`].
pub fn run(
    cfg: &ControlConfig,
    sink: Option<Box<dyn Sink>>,
    limit: Option<Duration>,
) -> Result<ControlSummary, ControlError> {
    let mut lp = ControlLoop::new(cfg, sink)?;
    info!(period_ms = cfg.period.as_millis() as u64, targets = cfg.targets.len(), "control loop running");
    let base = Instant::now();
    let now = || base.elapsed().as_nanos() as u64;
    let period = cfg.period.as_nanos() as u64;
    let mut next = 0u64;
    loop {
        lp.cycle(now())?;
        next += period;
        if next < now() {
            next = now();
        }
        loop {
            let t = now();
            let wake = lp.next_pulse_end_ns().map_or(next, |p| p.min(next));
            if wake > t && lp.node().wait(Duration::from_nanos(wake - t)).is_err() {
                info!("termination requested");
                return finish(&mut lp);
            }
            lp.expire(now())?;
            if now() >= next {
                break;
            }
        }
        if limit.is_some_and(|l| base.elapsed() >= l) {
            return finish(&mut lp);
        }
    }
}

fn finish(lp: &mut ControlLoop) -> Result<ControlSummary, ControlError> {
    for entry in lp.out.supports.iter_mut() {
        entry.front = VALVE_HOLD;
        entry.rear = VALVE_HOLD;
    }
    lp.publish_and_send(true)?;
    Ok(lp.summary)
}

/// What became of a record [`publish_target`] sent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TargetDelivery {
    /// A control loop was subscribed to the target service when the record went out.
    pub subscribed: bool,
    /// The control loop has since run a whole cycle (seen on its valve service), and a cycle
    /// drains the target service first: the record was read, accepted or refused (its log says
    /// which). False when no such cycle came within the wait.
    pub read: bool,
}

/// Least time the publisher stays after sending, also with no wait asked for: a few of a usual
/// control period.
const MIN_LINGER: Duration = Duration::from_millis(300);

/// Publishes one target record on the target service of `instance` (what `shieldpose target`
/// does): waits up to `linger` for a control loop to subscribe, sends, and keeps the publisher
/// until that loop has run a cycle begun after the record was out, or `linger` (at least
/// [`MIN_LINGER`] after sending) is over. Why: the service keeps no history, and a subscriber that
/// has not connected to a publisher by the time it goes away never sees its records, so a
/// control loop slow to start its first cycle (a loaded or emulated machine) would lose the
/// target; a fixed linger only narrows that race.
///
/// # Errors
/// [`ControlError::Ipc`].
pub fn publish_target(
    instance: Option<&str>,
    iceoryx2_config: Option<&std::path::Path>,
    record: TargetCommand,
    linger: Duration,
) -> Result<TargetDelivery, ControlError> {
    if let Some(path) = iceoryx2_config {
        let fp = FilePath::new(path.as_os_str().as_encoded_bytes()).map_err(ipc("iceoryx2 config path"))?;
        Config::setup_global_config_from_file(&fp).map_err(ipc("loading the iceoryx2 config"))?;
    }
    let names = ServiceNames::for_instance(instance);
    let node = NodeBuilder::new()
        .name(&"shieldpose-target".try_into().map_err(ipc("node name"))?)
        .create::<ipc::Service>()
        .map_err(ipc("creating the node"))?;
    let svc = open_target_service(&node, &names.target.as_str().try_into().map_err(ipc("target service name"))?)
        .map_err(ipc("target service"))?;
    let publisher = svc.publisher_builder().create().map_err(ipc("target publisher"))?;
    let start = Instant::now();
    while svc.dynamic_config().number_of_subscribers() == 0 && start.elapsed() < linger {
        if node.wait(Duration::from_millis(10)).is_err() {
            break;
        }
    }
    let subscribed = svc.dynamic_config().number_of_subscribers() > 0;
    publisher.update_connections().map_err(ipc("connecting to the control loop"))?;
    let sent_ns = wall_clock_ns();
    let sample = publisher.loan_uninit().map_err(ipc("loaning a target record"))?;
    sample.write_payload(record).send().map_err(ipc("sending the target"))?;
    let until = (start + linger).max(Instant::now() + MIN_LINGER);
    let read = subscribed && control_cycle_after(&node, &names, sent_ns, until)?;
    Ok(TargetDelivery { subscribed, read })
}

/// Waits until `until` for the control loop of `names` to publish the valve commands of a cycle
/// that began after `sent_ns` (wall clock): the cycle after the first one published later than
/// that. Each cycle starts by draining the target service, so such a cycle has read whatever was
/// sent by then. False at `until`, or on a termination signal.
fn control_cycle_after(
    node: &Node<ipc::Service>,
    names: &ServiceNames,
    sent_ns: u64,
    until: Instant,
) -> Result<bool, ControlError> {
    let name: ServiceName = names.valve.as_str().try_into().map_err(ipc("valve service name"))?;
    let mut valve: Option<Subscriber<ipc::Service, ValveCommands, ()>> = None;
    let mut first_after: Option<u64> = None;
    while Instant::now() < until {
        if valve.is_none()
            && let Ok(svc) = node.service_builder(&name).publish_subscribe::<ValveCommands>().open()
        {
            valve = Some(svc.subscriber_builder().create().map_err(ipc("valve subscriber"))?);
        }
        if let Some(sub) = &valve {
            while let Some(s) = sub.receive().map_err(ipc("receiving valve commands"))? {
                if s.wall_clock_ns <= sent_ns {
                    continue;
                }
                match first_after {
                    Some(c) if s.cycle > c => return Ok(true),
                    Some(_) => {}
                    None => first_after = Some(s.cycle),
                }
            }
        }
        if node.wait(Duration::from_millis(10)).is_err() {
            break;
        }
    }
    Ok(false)
}

/// `CLOCK_REALTIME` now (unix ns), as [`ValveCommands::wall_clock_ns`] carries it.
fn wall_clock_ns() -> u64 {
    SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}
