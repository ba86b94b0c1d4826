//! `shieldpose status`: the daemon's live view ([`shieldposed::view::render`]: every support's
//! height, pitch, column lengths, pressures, load position, flags and the daemon's statistics)
//! plus the active alarms when `shieldpose alarm` runs. Plain text with ANSI screen clearing,
//! so it works in any terminal and over ssh; `--once` prints one snapshot without screen control.
//!
//! Active alarms are rebuilt from the alarm records: those that arrive while the view runs plus
//! the alarm service's history (the last `ipc.history` records of `alarm.toml`), so an alarm
//! raised long before the view started and not in the history is not shown.

use crate::conn::{self, SubscriberError};
use shieldpose_shm_types::{AlarmRecord, AlarmTransition, DaemonStats, FaceAttitude, NO_CYCLE, ServiceNames};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::time::{Duration, Instant};

/// Options of the view.
#[derive(Debug, Clone)]
pub struct StatusOptions {
    /// Daemon instance.
    pub instance: Option<String>,
    /// An iceoryx2 config file to load explicitly.
    pub iceoryx2_config: Option<std::path::PathBuf>,
    /// Print one snapshot and return.
    pub once: bool,
    /// Screen refresh interval.
    pub refresh: Duration,
    /// With `once`: give up when no sample arrived within this long.
    pub timeout: Duration,
}

/// Active alarms, keyed by (rule code, support id), from raise/clear records.
#[derive(Debug, Default, Clone)]
pub struct ActiveAlarms {
    active: BTreeMap<(u16, u16), AlarmRecord>,
}

impl ActiveAlarms {
    /// Applies one record: a raise makes (or refreshes) the alarm active, a clear removes it, and
    /// a record saying no alarm is active anymore removes every one.
    pub fn apply(&mut self, r: &AlarmRecord) {
        match r.transition() {
            Some(AlarmTransition::Raise) => {
                self.active.insert((r.rule, r.support_id), *r);
            }
            Some(AlarmTransition::Clear) => {
                self.active.remove(&(r.rule, r.support_id));
            }
            None => {}
        }
        if r.active_alarms == 0 {
            self.active.clear();
        }
    }

    /// The active alarms' (latest) raise records, by rule and support.
    pub fn records(&self) -> impl Iterator<Item = &AlarmRecord> {
        self.active.values()
    }

    /// Number of active alarms.
    pub fn len(&self) -> usize {
        self.active.len()
    }

    /// Whether none is active.
    pub fn is_empty(&self) -> bool {
        self.active.is_empty()
    }

    /// Appends the alarm lines.
    pub fn render(&self, out: &mut String) {
        let _ = writeln!(out, "alarms      {} active", self.active.len());
        for r in self.active.values() {
            let rule = r.rule().map_or("unknown", |rule| rule.name());
            let support = if r.support_id == 0 { "face".to_string() } else { format!("support {}", r.support_id) };
            let cycle = if r.cycle == NO_CYCLE { String::new() } else { format!(" (cycle {})", r.cycle) };
            let _ = writeln!(out, "  ALARM {rule:<15} {support:<12} value {:.2} limit {:.2}{cycle}", r.value, r.limit);
        }
    }
}

/// With `once`: the longest the snapshot waits for statistics and alarm history after the start.
const ONCE_SETTLE: Duration = Duration::from_millis(1500);

/// With `once`: how long after subscribing the alarm history is given to arrive (the alarm tool
/// updates its connections at least every 250 ms).
const ALARM_SETTLE: Duration = Duration::from_millis(300);

/// Runs the view until SIGTERM/SIGINT (or one snapshot with `once`). Returns `false` when
/// `once` found no sample within the timeout.
///
/// # Errors
/// [`SubscriberError`] when iceoryx2 fails.
pub fn run(opts: &StatusOptions) -> Result<bool, SubscriberError> {
    conn::load_iceoryx2_config(opts.iceoryx2_config.as_deref())?;
    let names = ServiceNames::for_instance(opts.instance.as_deref());
    let node = conn::node("shieldpose-status")?;
    let give_up = opts.once.then_some(opts.timeout);
    let start = Instant::now();
    let Some(services) = conn::wait_for_daemon(&node, &names, give_up)? else {
        return Ok(!opts.once);
    };
    let (attitude, _) = conn::attitude_subscriber(&services, 1)?;
    let stats = node
        .service_builder(&conn::service_name(&names.stats)?)
        .publish_subscribe::<DaemonStats>()
        .open()
        .ok()
        .and_then(|s| s.subscriber_builder().create().ok());
    let mut alarms_sub = conn::alarm_subscriber(&node, &names);
    let mut alarms_since = alarms_sub.as_ref().map(|_| Instant::now());
    let mut alarms = ActiveAlarms::default();
    let mut face: Option<Box<FaceAttitude>> = None;
    let mut last_stats: Option<DaemonStats> = None;
    let mut text = String::new();
    let mut last_draw: Option<Instant> = None;
    loop {
        while let Some(s) = attitude.receive().map_err(conn::ipc("receiving an attitude sample"))? {
            match &mut face {
                Some(f) => **f = *s,
                None => face = Some(Box::new(*s)),
            }
        }
        if let Some(st) = &stats {
            while let Some(s) = st.receive().map_err(conn::ipc("receiving stats"))? {
                last_stats = Some(*s);
            }
        }
        if alarms_sub.is_none() {
            alarms_sub = conn::alarm_subscriber(&node, &names);
            alarms_since = alarms_sub.as_ref().map(|_| Instant::now());
        }
        if let Some(sub) = &alarms_sub {
            while let Some(r) = sub.receive().map_err(conn::ipc("receiving an alarm record"))? {
                alarms.apply(&r);
            }
        }
        // A single snapshot waits for what arrives a little after the first attitude: the
        // daemon's statistics (once a second) and the alarm history (the alarm tool hands it to a
        // new subscriber within one of its ticks), at most ONCE_SETTLE (or half the timeout) after the start.
        let settled = !opts.once
            || start.elapsed() >= ONCE_SETTLE.min(opts.timeout / 2)
            || (last_stats.is_some() && alarms_since.is_none_or(|t| t.elapsed() >= ALARM_SETTLE));
        if let Some(f) = &face
            && settled
            && last_draw.is_none_or(|t| t.elapsed() >= opts.refresh)
        {
            text.clear();
            if !opts.once {
                text.push_str("\x1b[H\x1b[2J");
            }
            shieldposed::view::render(f, last_stats.as_ref(), &mut text);
            if alarms_sub.is_some() {
                alarms.render(&mut text);
            } else {
                text.push_str("alarms      (no alarm service: shieldpose alarm is not running)\n");
            }
            let mut o = std::io::stdout().lock();
            let _ = o.write_all(text.as_bytes());
            let _ = o.flush();
            last_draw = Some(Instant::now());
            if opts.once {
                return Ok(true);
            }
        }
        if opts.once && start.elapsed() >= opts.timeout {
            return Ok(false);
        }
        // Sleep on the node: SIGTERM/SIGINT end the wait (and the view).
        if node.wait(opts.refresh.min(Duration::from_millis(100))).is_err() {
            return Ok(true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shieldpose_shm_types::AlarmRule;

    /// A record as `shieldpose alarm` writes it: `active` is the count after this transition.
    fn record(rule: AlarmRule, support_id: u16, transition: AlarmTransition, active: u32) -> AlarmRecord {
        AlarmRecord {
            sequence: 0,
            wall_clock_ns: 0,
            cycle: 7,
            value: 1.0,
            limit: 2.0,
            rule: rule.code(),
            support_id,
            transition: transition.code(),
            reserved0: 0,
            reserved1: 0,
            active_alarms: active,
            layout_version: 1,
        }
    }

    #[test]
    fn active_alarms_follow_raise_and_clear() {
        let mut a = ActiveAlarms::default();
        a.apply(&record(AlarmRule::NotSet, 3, AlarmTransition::Raise, 1));
        a.apply(&record(AlarmRule::DaemonGone, 0, AlarmTransition::Raise, 2));
        a.apply(&record(AlarmRule::NotSet, 4, AlarmTransition::Raise, 3));
        a.apply(&record(AlarmRule::NotSet, 4, AlarmTransition::Clear, 2));
        assert_eq!(a.len(), 2);
        assert_eq!(a.records().map(|r| r.support_id).collect::<Vec<_>>(), [3, 0]);
        let mut text = String::new();
        a.render(&mut text);
        assert!(text.contains("2 active"));
        assert!(text.contains("not_set") && text.contains("support 3") && text.contains("daemon_gone"));
        assert!(!text.contains("support 4"));
        // A record saying no alarm is active anymore ends every leftover (e.g. after a missed clear).
        a.apply(&record(AlarmRule::NotSet, 3, AlarmTransition::Clear, 0));
        assert!(a.is_empty());
    }
}
