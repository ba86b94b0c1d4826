//! The alarm rule engine: pure (no I/O, no clock), fed with samples and the caller's monotonic
//! time in nanoseconds, so every rule is tested with synthetic sequences.
//!
//! Each alarm, identified by (rule, support), is a [`Debouncer`]: inactive, it raises once the
//! raise condition has held for `raise_after`; active, it clears once the clear condition has
//! held for `clear_after`. Raise and clear thresholds differ (hysteresis), and a value between
//! them, or NaN (no geometry, no roof load), holds the state and restarts any pending timer.
//!
//! Per-support values: height (`height_mm`), pitch (`pitch_deg`), twist (the larger of
//! |front| and |rear| left-right difference), not set (the lower group pressure), yield (the
//! higher group pressure), tip and heel loading (`roof_load_from_tip_mm`), stale sensor (any of
//! STALE, MISSING, PRESSURE_STALE, PRESSURE_MISSING), solver failure (CANNOT_CLOSE,
//! NOT_CONVERGED, PITCH_LIMIT). Face-wide: deadline misses per statistics interval, and daemon
//! gone (no sample within the timeout, or iceoryx2's dead-notifier event). While the daemon is
//! gone the per-support alarms keep their state: there is nothing to evaluate.

use shieldpose_config::alarm::{AlarmConfig, Debounce, Direction, FlagRule, ThresholdRule};
use shieldpose_shm_types::{
    AlarmRule, AlarmTransition, DaemonStats, FaceAttitude, MAX_SUPPORTS, NO_CYCLE, SupportAttitude, SupportStatus,
};

/// Flags of the stale-sensor rule.
pub const STALE_FLAGS: SupportStatus = SupportStatus::from_bits(
    SupportStatus::STALE.bits
        | SupportStatus::MISSING.bits
        | SupportStatus::PRESSURE_STALE.bits
        | SupportStatus::PRESSURE_MISSING.bits,
);

/// Flags of the solver-failure rule.
pub const SOLVER_FLAGS: SupportStatus = SupportStatus::from_bits(
    SupportStatus::CANNOT_CLOSE.bits | SupportStatus::NOT_CONVERGED.bits | SupportStatus::PITCH_LIMIT.bits,
);

/// Per-support rules, in slot order of [`RuleEngine`]'s table.
const SUPPORT_RULES: [AlarmRule; 11] = [
    AlarmRule::HeightLow,
    AlarmRule::HeightHigh,
    AlarmRule::PitchHeadUp,
    AlarmRule::PitchLowHead,
    AlarmRule::Twist,
    AlarmRule::NotSet,
    AlarmRule::Yield,
    AlarmRule::TipLoading,
    AlarmRule::HeelLoading,
    AlarmRule::StaleSensor,
    AlarmRule::SolverFailure,
];

/// What a sample says about one alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Condition {
    /// The raise condition holds.
    Raise,
    /// The clear condition holds.
    Clear,
    /// Neither (between the thresholds, or no value): keep the state, restart the timer.
    Neither,
}

/// One alarm's debounce state.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Debouncer {
    /// Whether the alarm is raised.
    pub active: bool,
    /// Since when the condition that would change the state has held.
    since_ns: Option<u64>,
}

impl Debouncer {
    /// Advances with the condition at `now_ns`; the transition, if one happened.
    pub fn step(&mut self, now_ns: u64, condition: Condition, debounce: Debounce) -> Option<AlarmTransition> {
        let (wanted, hold) = if self.active {
            (Condition::Clear, debounce.clear_after)
        } else {
            (Condition::Raise, debounce.raise_after)
        };
        if condition != wanted {
            self.since_ns = None;
            return None;
        }
        let since = *self.since_ns.get_or_insert(now_ns);
        if now_ns.saturating_sub(since) >= hold.as_nanos() as u64 {
            self.active = !self.active;
            self.since_ns = None;
            Some(if self.active { AlarmTransition::Raise } else { AlarmTransition::Clear })
        } else {
            None
        }
    }
}

/// A transition the engine decided.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AlarmEvent {
    /// The rule.
    pub rule: AlarmRule,
    /// The support, 0 for face-wide rules.
    pub support_id: u16,
    /// Raise or clear.
    pub transition: AlarmTransition,
    /// The value that completed the transition.
    pub value: f64,
    /// The threshold it was compared with.
    pub limit: f64,
    /// The attitude cycle, or [`NO_CYCLE`].
    pub cycle: u64,
}

/// The condition of a threshold rule for `value`.
pub fn threshold_condition(rule: &ThresholdRule, value: f64) -> Condition {
    if value.is_nan() {
        return Condition::Neither;
    }
    match rule.direction {
        Direction::Below if value <= rule.raise => Condition::Raise,
        Direction::Below if value >= rule.clear => Condition::Clear,
        Direction::Above if value >= rule.raise => Condition::Raise,
        Direction::Above if value <= rule.clear => Condition::Clear,
        _ => Condition::Neither,
    }
}

fn max_abs(a: f64, b: f64) -> f64 {
    match (a.is_nan(), b.is_nan()) {
        (true, true) => f64::NAN,
        (true, false) => b.abs(),
        (false, true) => a.abs(),
        (false, false) => a.abs().max(b.abs()),
    }
}

/// The value a per-support rule looks at (flags as 1.0 / 0.0).
pub fn support_value(rule: AlarmRule, a: &SupportAttitude) -> f64 {
    let geometry = |v: f64| if a.has_geometry() { v } else { f64::NAN };
    let flag = |flags: SupportStatus| if a.status.intersects(flags) { 1.0 } else { 0.0 };
    match rule {
        AlarmRule::HeightLow | AlarmRule::HeightHigh => geometry(a.height_mm),
        AlarmRule::PitchHeadUp | AlarmRule::PitchLowHead => geometry(a.pitch_deg),
        AlarmRule::Twist => max_abs(a.front_lr_difference_mm, a.rear_lr_difference_mm),
        // min/max of f64 ignore one NaN, which is what we want: one group's pressure suffices.
        AlarmRule::NotSet => a.front_pressure_mpa.min(a.rear_pressure_mpa),
        AlarmRule::Yield => a.front_pressure_mpa.max(a.rear_pressure_mpa),
        AlarmRule::TipLoading | AlarmRule::HeelLoading => {
            if a.status.contains(SupportStatus::NO_ROOF_LOAD) {
                f64::NAN
            } else {
                a.roof_load_from_tip_mm
            }
        }
        AlarmRule::StaleSensor => flag(STALE_FLAGS),
        AlarmRule::SolverFailure => flag(SOLVER_FLAGS),
        AlarmRule::DeadlineMiss | AlarmRule::DaemonGone => f64::NAN,
    }
}

/// How a rule is judged: thresholds or flags.
#[derive(Debug, Clone, Copy)]
enum Judge {
    Threshold(ThresholdRule),
    Flag(FlagRule),
}

impl Judge {
    fn enabled(&self) -> bool {
        match self {
            Judge::Threshold(t) => t.enabled,
            Judge::Flag(f) => f.enabled,
        }
    }
    fn debounce(&self) -> Debounce {
        match self {
            Judge::Threshold(t) => t.debounce,
            Judge::Flag(f) => f.debounce,
        }
    }
    fn condition(&self, value: f64) -> Condition {
        match self {
            Judge::Threshold(t) => threshold_condition(t, value),
            Judge::Flag(_) if value.is_nan() => Condition::Neither,
            Judge::Flag(_) if value > 0.5 => Condition::Raise,
            Judge::Flag(_) => Condition::Clear,
        }
    }
    fn limit(&self, transition: AlarmTransition) -> f64 {
        match (self, transition) {
            (Judge::Threshold(t), AlarmTransition::Raise) => t.raise,
            (Judge::Threshold(t), AlarmTransition::Clear) => t.clear,
            (Judge::Flag(_), _) => 0.5,
        }
    }
}

/// The engine: every alarm's state.
pub struct RuleEngine {
    judges: [Judge; SUPPORT_RULES.len()],
    deadline_rule: ThresholdRule,
    gone_rule: shieldpose_config::alarm::DaemonGoneRule,
    /// Indexed by support id, then by [`SUPPORT_RULES`] slot.
    support: Box<[[Debouncer; SUPPORT_RULES.len()]; MAX_SUPPORTS]>,
    deadline: Debouncer,
    gone_active: bool,
    gone_clear_since: Option<u64>,
    last_sample_ns: u64,
    active: u32,
}

impl RuleEngine {
    /// An engine for `cfg`, started at `now_ns` (the daemon-gone timeout runs from here until
    /// the first sample).
    pub fn new(cfg: &AlarmConfig, now_ns: u64) -> Self {
        let judges = [
            Judge::Threshold(cfg.height_low),
            Judge::Threshold(cfg.height_high),
            Judge::Threshold(cfg.pitch_head_up),
            Judge::Threshold(cfg.pitch_low_head),
            Judge::Threshold(cfg.twist),
            Judge::Threshold(cfg.not_set),
            Judge::Threshold(cfg.yielding),
            Judge::Threshold(cfg.tip_loading),
            Judge::Threshold(cfg.heel_loading),
            Judge::Flag(cfg.stale_sensor),
            Judge::Flag(cfg.solver_failure),
        ];
        RuleEngine {
            judges,
            deadline_rule: cfg.deadline_miss,
            gone_rule: cfg.daemon_gone,
            support: Box::new([[Debouncer::default(); SUPPORT_RULES.len()]; MAX_SUPPORTS]),
            deadline: Debouncer::default(),
            gone_active: false,
            gone_clear_since: None,
            last_sample_ns: now_ns,
            active: 0,
        }
    }

    /// Alarms active now.
    pub fn active(&self) -> u32 {
        self.active
    }

    /// Whether the alarm (rule, support) is active.
    pub fn is_active(&self, rule: AlarmRule, support_id: u16) -> bool {
        match rule {
            AlarmRule::DaemonGone => self.gone_active,
            AlarmRule::DeadlineMiss => self.deadline.active,
            _ => SUPPORT_RULES
                .iter()
                .position(|r| *r == rule)
                .is_some_and(|slot| self.support[usize::from(support_id) % MAX_SUPPORTS][slot].active),
        }
    }

    fn count(&mut self, transition: AlarmTransition) {
        match transition {
            AlarmTransition::Raise => self.active += 1,
            AlarmTransition::Clear => self.active = self.active.saturating_sub(1),
        }
    }

    /// Evaluates the per-support rules on one attitude sample received at `now_ns`.
    pub fn on_face(&mut self, now_ns: u64, face: &FaceAttitude, out: &mut Vec<AlarmEvent>) {
        self.last_sample_ns = now_ns;
        if self.gone_active {
            let since = *self.gone_clear_since.get_or_insert(now_ns);
            if now_ns.saturating_sub(since) >= self.gone_rule.clear_after.as_nanos() as u64 {
                self.gone_active = false;
                self.gone_clear_since = None;
                self.count(AlarmTransition::Clear);
                out.push(AlarmEvent {
                    rule: AlarmRule::DaemonGone,
                    support_id: 0,
                    transition: AlarmTransition::Clear,
                    value: 0.0,
                    limit: self.gone_rule.clear_after.as_secs_f64() * 1e3,
                    cycle: face.cycle,
                });
            }
        }
        for a in face.in_use() {
            let states = &mut self.support[usize::from(a.support_id) % MAX_SUPPORTS];
            for (slot, (rule, judge)) in SUPPORT_RULES.iter().zip(self.judges.iter()).enumerate() {
                if !judge.enabled() {
                    continue;
                }
                let value = support_value(*rule, a);
                if let Some(transition) = states[slot].step(now_ns, judge.condition(value), judge.debounce()) {
                    out.push(AlarmEvent {
                        rule: *rule,
                        support_id: a.support_id,
                        transition,
                        value,
                        limit: judge.limit(transition),
                        cycle: face.cycle,
                    });
                    match transition {
                        AlarmTransition::Raise => self.active += 1,
                        AlarmTransition::Clear => self.active = self.active.saturating_sub(1),
                    }
                }
            }
        }
    }

    /// Evaluates the deadline-miss rule on a statistics sample.
    pub fn on_stats(&mut self, now_ns: u64, stats: &DaemonStats, out: &mut Vec<AlarmEvent>) {
        let rule = self.deadline_rule;
        if !rule.enabled {
            return;
        }
        let value = stats.interval_deadline_misses as f64;
        if let Some(transition) = self.deadline.step(now_ns, threshold_condition(&rule, value), rule.debounce) {
            self.count(transition);
            let limit = if transition == AlarmTransition::Raise { rule.raise } else { rule.clear };
            out.push(AlarmEvent {
                rule: AlarmRule::DeadlineMiss,
                support_id: 0,
                transition,
                value,
                limit,
                cycle: NO_CYCLE,
            });
        }
    }

    fn raise_gone(&mut self, value: f64, limit: f64, out: &mut Vec<AlarmEvent>) {
        self.gone_clear_since = None;
        if self.gone_rule.enabled && !self.gone_active {
            self.gone_active = true;
            self.count(AlarmTransition::Raise);
            out.push(AlarmEvent {
                rule: AlarmRule::DaemonGone,
                support_id: 0,
                transition: AlarmTransition::Raise,
                value,
                limit,
                cycle: NO_CYCLE,
            });
        }
    }

    /// Time passes without a sample: the daemon-gone timeout (value: the silence in ms).
    pub fn on_tick(&mut self, now_ns: u64, out: &mut Vec<AlarmEvent>) {
        let silence = now_ns.saturating_sub(self.last_sample_ns);
        let timeout = self.gone_rule.timeout.as_nanos().min(u128::from(u64::MAX)) as u64;
        if silence >= timeout {
            self.raise_gone(silence as f64 / 1e6, timeout as f64 / 1e6, out);
        }
    }

    /// iceoryx2 reported a dead notifier on the daemon's event service: raise at once.
    pub fn on_notifier_dead(&mut self, now_ns: u64, out: &mut Vec<AlarmEvent>) {
        let silence = now_ns.saturating_sub(self.last_sample_ns);
        self.raise_gone(silence as f64 / 1e6, f64::NAN, out);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    const MS: u64 = 1_000_000;

    struct Run {
        engine: RuleEngine,
        face: Box<FaceAttitude>,
        now: u64,
        cycle: u64,
        events: Vec<AlarmEvent>,
    }

    fn good_support() -> SupportAttitude {
        let mut a = SupportAttitude::ZEROED;
        a.support_id = 5;
        a.height_mm = 2400.0;
        a.pitch_deg = 0.5;
        a.front_lr_difference_mm = 2.0;
        a.rear_lr_difference_mm = -3.0;
        a.front_pressure_mpa = 25.0;
        a.rear_pressure_mpa = 24.0;
        a.roof_load_from_tip_mm = 1500.0;
        a.solver_outcome = 1;
        a
    }

    impl Run {
        fn new(cfg: &AlarmConfig) -> Self {
            let mut face = Box::new(FaceAttitude::ZEROED);
            face.supports[0] = good_support();
            face.supports_in_use = 1;
            Run { engine: RuleEngine::new(cfg, 0), face, now: 0, cycle: 0, events: Vec::new() }
        }
        /// `n` cycles of 10 ms with support 5 changed by `set`; the events they produced.
        fn cycles(&mut self, n: usize, set: &dyn Fn(&mut SupportAttitude, usize)) -> Vec<AlarmEvent> {
            let mut out = Vec::new();
            for k in 0..n {
                self.now += 10 * MS;
                self.cycle += 1;
                self.face.cycle = self.cycle;
                let mut a = good_support();
                set(&mut a, k);
                self.face.supports[0] = a;
                self.engine.on_face(self.now, &self.face, &mut out);
                self.engine.on_tick(self.now, &mut out);
            }
            self.events.extend_from_slice(&out);
            out
        }
    }

    fn only(events: &[AlarmEvent], rule: AlarmRule, transition: AlarmTransition) {
        assert_eq!(events.len(), 1, "{events:?}");
        assert_eq!((events[0].rule, events[0].transition), (rule, transition), "{events:?}");
    }

    /// One rule through the whole life: good, a short bad spike (no raise), bad until raised
    /// (exactly after raise_after), noise (bad mixed with `noise` values: no clear), a good spell
    /// with one `interrupt` value (no clear), good until cleared (exactly after clear_after).
    /// For thresholds `noise` and `interrupt` lie in the hysteresis band; for flags the noise is
    /// a flapping flag and the interruption the flag set again.
    fn lifecycle(rule: AlarmRule, set: fn(&mut SupportAttitude, f64), bad: f64, noise: f64, interrupt: f64, good: f64) {
        let cfg = AlarmConfig::default();
        let Debounce { raise_after, clear_after } = debounce_of(&cfg, rule);
        let raise_cycles = (raise_after.as_millis() / 10) as usize;
        let clear_cycles = (clear_after.as_millis() / 10) as usize;
        let mut run = Run::new(&cfg);
        assert!(run.cycles(100, &|a, _| set(a, good)).is_empty(), "{rule:?} raised on good values");
        assert!(run.cycles(raise_cycles / 2, &|a, _| set(a, bad)).is_empty(), "{rule:?}: a short spike raised");
        assert!(run.cycles(5, &|a, _| set(a, good)).is_empty());
        // raise_after counts from the first bad sample: raised on sample raise_cycles + 1.
        assert!(run.cycles(raise_cycles, &|a, _| set(a, bad)).is_empty(), "{rule:?} raised early");
        only(&run.cycles(1, &|a, _| set(a, bad)), rule, AlarmTransition::Raise);
        assert!(run.engine.is_active(rule, 5));
        assert_eq!(run.engine.active(), 1);
        let noisy = move |a: &mut SupportAttitude, k: usize| set(a, if k.is_multiple_of(3) { noise } else { bad });
        assert!(run.cycles(3 * clear_cycles, &noisy).is_empty(), "{rule:?} cleared in noise");
        let interrupted = move |a: &mut SupportAttitude, k: usize| {
            set(a, if k == clear_cycles / 2 { interrupt } else { good });
        };
        assert!(run.cycles(clear_cycles, &interrupted).is_empty(), "{rule:?} cleared through an interruption");
        let events = run.cycles(clear_cycles + 1, &|a, _| set(a, good));
        only(&events, rule, AlarmTransition::Clear);
        assert!(!run.engine.is_active(rule, 5));
        assert_eq!(run.engine.active(), 0);
        assert_eq!(run.events.len(), 2);
    }

    fn debounce_of(c: &AlarmConfig, rule: AlarmRule) -> Debounce {
        match rule {
            AlarmRule::HeightLow => c.height_low.debounce,
            AlarmRule::HeightHigh => c.height_high.debounce,
            AlarmRule::PitchHeadUp => c.pitch_head_up.debounce,
            AlarmRule::PitchLowHead => c.pitch_low_head.debounce,
            AlarmRule::Twist => c.twist.debounce,
            AlarmRule::NotSet => c.not_set.debounce,
            AlarmRule::Yield => c.yielding.debounce,
            AlarmRule::TipLoading => c.tip_loading.debounce,
            AlarmRule::HeelLoading => c.heel_loading.debounce,
            AlarmRule::StaleSensor => c.stale_sensor.debounce,
            AlarmRule::SolverFailure => c.solver_failure.debounce,
            AlarmRule::DeadlineMiss => c.deadline_miss.debounce,
            AlarmRule::DaemonGone => {
                Debounce { raise_after: c.daemon_gone.timeout, clear_after: c.daemon_gone.clear_after }
            }
        }
    }

    #[test]
    fn height_low() {
        lifecycle(AlarmRule::HeightLow, |a, v| a.height_mm = v, 1590.0, 1640.0, 1640.0, 1700.0);
    }

    #[test]
    fn height_high() {
        lifecycle(AlarmRule::HeightHigh, |a, v| a.height_mm = v, 3410.0, 3360.0, 3360.0, 3300.0);
    }

    #[test]
    fn pitch_head_up() {
        lifecycle(AlarmRule::PitchHeadUp, |a, v| a.pitch_deg = v, 5.2, 4.5, 4.5, 3.0);
    }

    #[test]
    fn pitch_low_head() {
        lifecycle(AlarmRule::PitchLowHead, |a, v| a.pitch_deg = v, -5.5, -4.5, -4.5, -1.0);
    }

    #[test]
    fn twist_front_or_rear() {
        lifecycle(AlarmRule::Twist, |a, v| a.rear_lr_difference_mm = -v, 35.0, 25.0, 25.0, 5.0);
        lifecycle(AlarmRule::Twist, |a, v| a.front_lr_difference_mm = v, 31.0, 21.0, 21.0, 19.0);
    }

    #[test]
    fn not_set_on_either_group() {
        lifecycle(AlarmRule::NotSet, |a, v| a.front_pressure_mpa = v, 15.0, 21.0, 21.0, 25.0);
        lifecycle(AlarmRule::NotSet, |a, v| a.rear_pressure_mpa = v, 19.9, 21.9, 21.9, 22.5);
    }

    #[test]
    fn yield_at_rated_pressure() {
        lifecycle(AlarmRule::Yield, |a, v| a.rear_pressure_mpa = v, 31.4, 30.5, 30.5, 28.0);
    }

    #[test]
    fn tip_loading() {
        lifecycle(AlarmRule::TipLoading, |a, v| a.roof_load_from_tip_mm = v, 250.0, 350.0, 350.0, 900.0);
    }

    #[test]
    fn heel_loading_behind_the_rear_column() {
        lifecycle(AlarmRule::HeelLoading, |a, v| a.roof_load_from_tip_mm = v, 3300.0, 3250.0, 3250.0, 3000.0);
    }

    #[test]
    fn stale_sensor() {
        // Flags have no band: "noise" is a flapping flag, which must not clear the alarm.
        let set = |a: &mut SupportAttitude, v: f64| {
            if v > 1.5 {
                a.status = SupportStatus::PRESSURE_STALE;
            } else if v > 0.5 {
                a.status = SupportStatus::STALE;
                a.height_mm = f64::NAN;
            }
        };
        lifecycle(AlarmRule::StaleSensor, set, 1.0, 0.0, 2.0, 0.0);
    }

    #[test]
    fn solver_failure() {
        let set = |a: &mut SupportAttitude, v: f64| {
            if v > 1.5 {
                a.status = SupportStatus::CANNOT_CLOSE;
                a.height_mm = f64::NAN;
            } else if v > 0.5 {
                a.status = SupportStatus::NOT_CONVERGED;
            }
        };
        lifecycle(AlarmRule::SolverFailure, set, 1.0, 0.0, 2.0, 0.0);
    }

    #[test]
    fn nan_values_hold_the_state() {
        let cfg = AlarmConfig::default();
        let mut run = Run::new(&cfg);
        run.cycles(60, &|a, _| a.height_mm = 1000.0);
        assert!(run.engine.is_active(AlarmRule::HeightLow, 5));
        // Geometry lost (MISSING): height NaN, the height alarm neither raises nor clears.
        let missing = |a: &mut SupportAttitude, _: usize| {
            a.status = SupportStatus::MISSING;
            a.height_mm = f64::NAN;
        };
        let events = run.cycles(500, &missing);
        assert!(events.iter().all(|e| e.rule == AlarmRule::StaleSensor), "{events:?}");
        assert!(run.engine.is_active(AlarmRule::HeightLow, 5));
        // No roof load: tip/heel rules see NaN.
        let mut a = good_support();
        a.status = SupportStatus::NO_ROOF_LOAD;
        a.roof_load_from_tip_mm = 10.0;
        assert!(support_value(AlarmRule::TipLoading, &a).is_nan());
    }

    #[test]
    fn every_rule_is_judged_separately_per_support() {
        let cfg = AlarmConfig::default();
        let mut engine = RuleEngine::new(&cfg, 0);
        let mut face = Box::new(FaceAttitude::ZEROED);
        for (slot, id) in [1_u16, 2].into_iter().enumerate() {
            face.supports[slot] = SupportAttitude { support_id: id, ..good_support() };
        }
        face.supports[1].height_mm = 1000.0;
        face.supports_in_use = 2;
        let mut out = Vec::new();
        for k in 1..=100 {
            engine.on_face(k * 10 * MS, &face, &mut out);
        }
        assert_eq!(out.len(), 1);
        assert_eq!((out[0].support_id, out[0].value, out[0].limit), (2, 1000.0, 1600.0));
        assert!(engine.is_active(AlarmRule::HeightLow, 2) && !engine.is_active(AlarmRule::HeightLow, 1));
    }

    #[test]
    fn deadline_misses_from_stats() {
        let cfg = AlarmConfig::default();
        let mut engine = RuleEngine::new(&cfg, 0);
        let mut out = Vec::new();
        let mut stats = DaemonStats::ZEROED;
        let s = 1_000 * MS;
        engine.on_stats(s, &stats, &mut out);
        assert!(out.is_empty());
        stats.interval_deadline_misses = 3;
        engine.on_stats(2 * s, &stats, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(
            (out[0].rule, out[0].transition, out[0].value),
            (AlarmRule::DeadlineMiss, AlarmTransition::Raise, 3.0)
        );
        // Alternating clean and bad seconds never clear (clear needs 10 clean seconds in a row).
        for k in 3..30 {
            stats.interval_deadline_misses = u64::from(k % 4 == 0);
            engine.on_stats(k * s, &stats, &mut out);
        }
        assert_eq!(out.len(), 1);
        stats.interval_deadline_misses = 0;
        for k in 30..=40 {
            engine.on_stats(k * s, &stats, &mut out);
        }
        assert_eq!(out.len(), 2);
        assert_eq!(out[1].transition, AlarmTransition::Clear);
    }

    #[test]
    fn daemon_gone_by_silence_and_by_dead_notifier() {
        let cfg = AlarmConfig::default();
        assert_eq!(cfg.daemon_gone.timeout, Duration::from_millis(500));
        let mut run = Run::new(&cfg);
        run.cycles(10, &|_, _| {});
        let mut out = Vec::new();
        // Silence: ticks only. 490 ms: nothing yet; 500 ms: raised.
        let last = run.now;
        run.engine.on_tick(last + 490 * MS, &mut out);
        assert!(out.is_empty());
        run.engine.on_tick(last + 500 * MS, &mut out);
        only(&out, AlarmRule::DaemonGone, AlarmTransition::Raise);
        run.engine.on_tick(last + 900 * MS, &mut out);
        assert_eq!(out.len(), 1, "raised twice");
        // Samples again, but stalling before the clear time: no clear.
        run.now = last + 1000 * MS;
        assert!(run.cycles(50, &|_, _| {}).is_empty());
        let mut out = Vec::new();
        run.engine.on_tick(run.now + 600 * MS, &mut out);
        assert!(out.is_empty(), "already active: no second raise {out:?}");
        run.now += 600 * MS;
        // Flowing for 1 s: cleared.
        let events = run.cycles(101, &|_, _| {});
        only(&events, AlarmRule::DaemonGone, AlarmTransition::Clear);
        // Dead notifier: immediately, even with recent samples.
        let mut out = Vec::new();
        run.engine.on_notifier_dead(run.now + MS, &mut out);
        only(&out, AlarmRule::DaemonGone, AlarmTransition::Raise);
        assert!(run.engine.is_active(AlarmRule::DaemonGone, 0));
    }

    #[test]
    fn no_sample_ever_raises_daemon_gone() {
        let mut engine = RuleEngine::new(&AlarmConfig::default(), 5 * MS);
        let mut out = Vec::new();
        engine.on_tick(505 * MS, &mut out);
        only(&out, AlarmRule::DaemonGone, AlarmTransition::Raise);
    }

    #[test]
    fn disabled_rules_stay_silent() {
        let mut cfg = AlarmConfig::default();
        cfg.height_low.enabled = false;
        cfg.daemon_gone.enabled = false;
        let mut run = Run::new(&cfg);
        assert!(run.cycles(300, &|a, _| a.height_mm = 100.0).is_empty());
        let mut out = Vec::new();
        run.engine.on_tick(run.now + 10_000 * MS, &mut out);
        assert!(out.is_empty());
    }
}
