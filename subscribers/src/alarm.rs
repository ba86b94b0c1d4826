//! `shieldpose alarm`: the [`RuleEngine`] on the live services. Publishes every raise and clear
//! as an [`AlarmRecord`] on the alarm service, notifies [`PublishEvent::Alarm`] on the daemon's
//! event service, and logs it through tracing (warn on raise, info on clear; journald under
//! systemd via stderr).
//!
//! It never exits for lack of a daemon: it creates its own services at start, raises "daemon
//! gone" when no sample came within the timeout (also before the daemon first appears), keeps
//! trying to subscribe, and raises at once on iceoryx2's dead-notifier event (the event id the
//! event service was created with: `notifier-dead-event = 255` in `systemd/iceoryx2.toml`;
//! iceoryx2 sends it to the listeners when it cleans up a dead node's notifier).

use crate::conn::{self, SubscriberError};
use crate::rules::{AlarmEvent, RuleEngine};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections as _;
use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use shieldpose_config::alarm::AlarmConfig;
use shieldpose_shm_types::{
    AlarmRecord, AlarmTransition, DaemonStats, FaceAttitude, LAYOUT_VERSION, PublishEvent, ServiceNames,
};
use std::time::{Duration, Instant, SystemTime};
use tracing::{info, warn};

/// What an alarm run did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct AlarmSummary {
    /// Attitude samples evaluated.
    pub samples: u64,
    /// Alarms raised.
    pub raised: u64,
    /// Alarms cleared.
    pub cleared: u64,
    /// Alarms active at the end.
    pub active: u32,
}

struct Inputs {
    attitude: Subscriber<ipc::Service, FaceAttitude, ()>,
    stats: Option<Subscriber<ipc::Service, DaemonStats, ()>>,
}

fn subscribe(node: &Node<ipc::Service>, names: &ServiceNames) -> Option<Inputs> {
    let att = conn::service_name(&names.attitude).ok()?;
    let svc = node.service_builder(&att).publish_subscribe::<FaceAttitude>().open().ok()?;
    let max = svc.static_config().subscriber_max_buffer_size();
    let attitude = svc.subscriber_builder().buffer_size(max).create().ok()?;
    let stats = conn::service_name(&names.stats).ok().and_then(|st| {
        let svc = node.service_builder(&st).publish_subscribe::<DaemonStats>().open().ok()?;
        svc.subscriber_builder().create().ok()
    });
    info!(service = %names.attitude, "subscribed to the daemon");
    Some(Inputs { attitude, stats })
}

/// Publishes alarm records and logs them.
struct Outlet {
    publisher: Publisher<ipc::Service, AlarmRecord, ()>,
    notifier: Notifier<ipc::Service>,
    sequence: u64,
    summary: AlarmSummary,
}

impl Outlet {
    fn send(&mut self, e: &AlarmEvent, active: u32) -> Result<(), SubscriberError> {
        let wall = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
        let record = AlarmRecord {
            sequence: self.sequence,
            wall_clock_ns: wall,
            cycle: e.cycle,
            value: e.value,
            limit: e.limit,
            rule: e.rule.code(),
            support_id: e.support_id,
            transition: e.transition.code(),
            reserved0: 0,
            reserved1: 0,
            active_alarms: active,
            layout_version: LAYOUT_VERSION,
        };
        self.sequence += 1;
        match e.transition {
            AlarmTransition::Raise => {
                self.summary.raised += 1;
                warn!(
                    rule = e.rule.name(),
                    support = e.support_id,
                    value = e.value,
                    limit = e.limit,
                    active,
                    "ALARM raised"
                );
            }
            AlarmTransition::Clear => {
                self.summary.cleared += 1;
                info!(
                    rule = e.rule.name(),
                    support = e.support_id,
                    value = e.value,
                    limit = e.limit,
                    active,
                    "alarm cleared"
                );
            }
        }
        let sample = self.publisher.loan_uninit().map_err(conn::ipc("loaning an alarm record"))?;
        sample.write_payload(record).send().map_err(conn::ipc("sending an alarm record"))?;
        self.notifier
            .notify_with_custom_event_id(EventId::new(PublishEvent::Alarm.event_id()))
            .map_err(conn::ipc("notifying an alarm"))?;
        Ok(())
    }
}

/// Runs the alarm tool until SIGTERM/SIGINT.
///
/// # Errors
/// [`SubscriberError`] when iceoryx2 fails.
pub fn run(cfg: &AlarmConfig) -> Result<AlarmSummary, SubscriberError> {
    conn::load_iceoryx2_config(cfg.iceoryx2_config.as_deref())?;
    let names = ServiceNames::for_instance(cfg.instance.as_deref());
    let node = conn::node("shieldpose-alarm")?;
    let alarm_svc = node
        .service_builder(&conn::service_name(&names.alarm)?)
        .publish_subscribe::<AlarmRecord>()
        .history_size(cfg.history)
        .subscriber_max_buffer_size(cfg.history.max(64))
        .max_publishers(1)
        .open_or_create()
        .map_err(conn::ipc(&names.alarm))?;
    let publisher = alarm_svc.publisher_builder().create().map_err(conn::ipc("alarm publisher"))?;
    // The daemon's event service: the daemon creates it with `open_or_create` and the same
    // defaults, so whichever starts first creates it.
    let event = node
        .service_builder(&conn::service_name(&names.event)?)
        .event()
        .open_or_create()
        .map_err(conn::ipc(&names.event))?;
    let dead_event = event.static_config().notifier_dead_event();
    let notifier = event.notifier_builder().create().map_err(conn::ipc("event notifier"))?;
    let listener = event.listener_builder().create().map_err(conn::ipc("event listener"))?;
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
        .map_err(conn::ipc("creating the WaitSet"))?;
    let _guard = waitset.attach_notification(&listener).map_err(conn::ipc("attaching the listener"))?;
    info!(service = %names.alarm, dead_event = ?dead_event.map(|e| e.as_value()), "alarm rules running");

    let start = Instant::now();
    let now = || start.elapsed().as_nanos() as u64;
    let mut engine = RuleEngine::new(cfg, now());
    let mut outlet = Outlet { publisher, notifier, sequence: 0, summary: AlarmSummary::default() };
    let mut inputs = subscribe(&node, &names);
    let tick = (cfg.daemon_gone.timeout / 4).clamp(Duration::from_millis(5), Duration::from_millis(250));
    let mut last_retry = Instant::now();
    let mut events = Vec::with_capacity(64);
    loop {
        let result = waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, tick)
            .map_err(conn::ipc("waiting"))?;
        if matches!(result, WaitSetRunResult::TerminationRequest | WaitSetRunResult::Interrupt) {
            info!("termination requested");
            break;
        }
        let mut dead = false;
        let _ = listener.try_wait(|activation| dead |= Some(activation.id) == dead_event);
        if dead {
            warn!("iceoryx2 reported a dead notifier on the daemon's event service");
            engine.on_notifier_dead(now(), &mut events);
        }
        if let Some(inp) = &inputs {
            while let Some(sample) = inp.attitude.receive().map_err(conn::ipc("receiving an attitude sample"))? {
                outlet.summary.samples += 1;
                engine.on_face(now(), &sample, &mut events);
            }
            if let Some(stats) = &inp.stats {
                while let Some(sample) = stats.receive().map_err(conn::ipc("receiving stats"))? {
                    engine.on_stats(now(), &sample, &mut events);
                }
            }
        } else if last_retry.elapsed() >= Duration::from_millis(100) {
            inputs = subscribe(&node, &names);
            last_retry = Instant::now();
        }
        engine.on_tick(now(), &mut events);
        // iceoryx2 0.10 hands the service's history to a subscriber that joined late only when
        // the publisher updates its connections (otherwise at its next send): do it each tick, so
        // a bridge, status view or logger started after a raise sees the active alarms at once.
        outlet.publisher.update_connections().map_err(conn::ipc("connecting late alarm subscribers"))?;
        // The engine's count is after the whole batch; step it back to give each record the
        // count after its own transition.
        let batch: i64 = events.iter().map(|e| if e.transition == AlarmTransition::Raise { 1 } else { -1 }).sum();
        let mut active = i64::from(engine.active()) - batch;
        for e in events.drain(..) {
            active += if e.transition == AlarmTransition::Raise { 1 } else { -1 };
            outlet.send(&e, active.max(0) as u32)?;
        }
    }
    let summary = AlarmSummary { active: engine.active(), ..outlet.summary };
    info!(
        samples = summary.samples,
        raised = summary.raised,
        cleared = summary.cleared,
        active = summary.active,
        "alarm tool stopped"
    );
    Ok(summary)
}
