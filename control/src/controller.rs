//! The pure control law: no I/O, no clock (the caller passes `now_ns`), no allocation after
//! [`Controller::new`].
//!
//! # Per column group, each control cycle ([`Controller::decide`])
//!
//! 1. **Set length.** Inverse kinematics of the target (height, pitch) gives the group length
//!    `S_ik` ([`shieldpose_kinematics::Geometry::inverse`]); a target outside the workspace or
//!    needing a length within `stroke_margin_mm` of a stroke end is refused
//!    ([`Inhibit::TARGET_UNREACHABLE`]). With the load to come
//!    ([`Compensation::expected_pressure_mpa`]) the set length is
//!    `S_set = S_ik + max(0, dS(p_expected) - dS(p_measured))`, `dS(p) = n p A1 / (n k(L0))`
//!    (Eq. (17)-(18)): the column stands at `S_ik` once the load has come.
//! 2. **Fed-back length.** [`Feedback::Measured`]: the measured group length (mean of left and
//!    right; it contains the compression). [`Feedback::Flow`]: the loop's own flow count
//!    `L_flow` (calibrated once from the measured length, then integrated from its commands at
//!    the configured rates), minus `dS(p_measured)` when [`Compensation::flow_compression`].
//! 3. **Command.** `e = S_set - S_fb`; within `±deadband_mm`: hold. Otherwise raise (`e > 0`)
//!    or lower, as a pulse of `|e| / rate` (at least `min_pulse`) when that is shorter than a
//!    period, else continuously until the next cycle. Pulses end between cycles:
//!    [`Controller::expire`] at [`Controller::next_pulse_end_ns`].
//! 4. **Rate limits.** A reversal waits `reversal_gap` after the last movement ended; a command
//!    running `max_command` without reaching the band stops with [`Inhibit::TIMEOUT`] until a
//!    new target is set.
//! 5. **Interlocks** (hold, flagged in [`SupportValve::inhibit`]): raising at or above
//!    `max_length - stroke_margin` / lowering at or below `min_length + stroke_margin`
//!    ([`Inhibit::FRONT_STROKE`], [`Inhibit::REAR_STROKE`]); a stale, missing or invalid
//!    attitude ([`Inhibit::DATA`]); an active inhibiting alarm for the support or face-wide
//!    ([`Inhibit::ALARM`]); no attitude sample this cycle (hold, no blind moves) and, after
//!    `daemon_gone_cycles` such cycles, [`Inhibit::DAEMON_GONE`] on every support.

use shieldpose_config::control::{ALARM_RULE_NAMES, Compensation, ControlConfig, Feedback};
use shieldpose_kinematics::{ColumnSpec, Geometry, Status};
use shieldpose_shm_types::{
    AlarmRecord, AlarmRule, AlarmTransition, FaceAttitude, Inhibit, LAYOUT_VERSION, MAX_SUPPORTS, NO_CYCLE,
    SupportAttitude, SupportStatus, SupportValve, TargetSource, ValveCode, ValveCommands,
};

/// Status flags after which a support's attitude is not used for control.
pub const DATA_FLAGS: SupportStatus = SupportStatus::from_bits(
    SupportStatus::STALE.bits
        | SupportStatus::MISSING.bits
        | SupportStatus::CANNOT_CLOSE.bits
        | SupportStatus::NOT_CONVERGED.bits,
);

/// Pressure flags that stop the loop when it uses pressures (compensation terms in use).
pub const PRESSURE_FLAGS: SupportStatus =
    SupportStatus::from_bits(SupportStatus::PRESSURE_STALE.bits | SupportStatus::PRESSURE_MISSING.bits);

/// Why a target was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum TargetError {
    /// Support id 0 (ids are 1..=255).
    #[error("support id 0: ids are 1..=255")]
    BadSupport,
    /// Height or pitch not finite, or pitch beyond ±45 deg.
    #[error("height {height_mm} mm / pitch {pitch_deg} deg: not a finite target with |pitch| < 45 deg")]
    BadValue {
        /// Height given.
        height_mm: f64,
        /// Pitch given.
        pitch_deg: f64,
    },
    /// The attitude is outside the workspace or needs lengths within the stroke margins.
    #[error(
        "height {height_mm} mm / pitch {pitch_deg} deg: unreachable (needs front {front_mm:.1} / rear {rear_mm:.1} mm)"
    )]
    Unreachable {
        /// Height given.
        height_mm: f64,
        /// Pitch given.
        pitch_deg: f64,
        /// Front group length it needs (NaN when the linkage cannot close).
        front_mm: f64,
        /// Rear group length it needs.
        rear_mm: f64,
    },
}

#[derive(Debug, Clone, Copy)]
struct Target {
    height_mm: f64,
    pitch_deg: f64,
    lengths_mm: [f64; 2],
    source: TargetSource,
}

#[derive(Debug, Clone, Copy, Default)]
struct GroupState {
    command: ValveCode,
    /// When the current raise/lower started (continuous in one direction).
    since_ns: u64,
    /// When the current pulse ends (`None`: continuous, or holding).
    pulse_end_ns: Option<u64>,
    /// Direction of the last movement and when it ended.
    last_move: ValveCode,
    last_move_end_ns: u64,
    timed_out: bool,
    /// Flow count (mm) at `flow_at_ns`, `None` until calibrated.
    flow_mm: Option<f64>,
    flow_at_ns: u64,
}

#[derive(Debug, Clone, Copy, Default)]
struct SupportState {
    target: Option<Target>,
    groups: [GroupState; 2],
}

/// Rates and limits copied out of the config (plain numbers in the cycle).
#[derive(Debug, Clone, Copy)]
struct Params {
    deadband_mm: f64,
    rate_mm_s: [f64; 2],
    min_pulse_ns: u64,
    period_ns: u64,
    reversal_gap_ns: u64,
    max_command_ns: u64,
    stroke_margin_mm: f64,
    daemon_gone_cycles: u32,
    feedback: Feedback,
    compensation: Compensation,
}

/// The control law of every support on the face.
pub struct Controller {
    geometry: Geometry,
    columns: ColumnSpec,
    p: Params,
    supports: Box<[SupportState; MAX_SUPPORTS]>,
    /// Active alarms per support (index 0: face-wide) and rule code.
    alarms: Box<[[bool; 16]; MAX_SUPPORTS]>,
    inhibiting_rule: [bool; 16],
    cycles_without_face: u32,
    cycle: u64,
}

impl Controller {
    /// A controller for `cfg`, with its configured targets (an unreachable one is left out and
    /// returned in the list of refusals).
    pub fn new(cfg: &ControlConfig) -> (Self, Vec<(u8, TargetError)>) {
        let mut inhibiting_rule = [false; 16];
        for rule in AlarmRule::ALL {
            inhibiting_rule[usize::from(rule.code())] = cfg.inhibit_alarms.iter().any(|n| n == rule.name());
        }
        debug_assert_eq!(ALARM_RULE_NAMES.len(), AlarmRule::ALL.len());
        let ns = |d: std::time::Duration| d.as_nanos().min(u128::from(u64::MAX)) as u64;
        let mut c = Controller {
            geometry: cfg.support.geometry,
            columns: *cfg.support.geometry.columns(),
            p: Params {
                deadband_mm: cfg.deadband_mm,
                rate_mm_s: [cfg.raise_rate_mm_s, cfg.lower_rate_mm_s],
                min_pulse_ns: ns(cfg.min_pulse),
                period_ns: ns(cfg.period),
                reversal_gap_ns: ns(cfg.reversal_gap),
                max_command_ns: ns(cfg.max_command),
                stroke_margin_mm: cfg.stroke_margin_mm,
                daemon_gone_cycles: cfg.daemon_gone_cycles,
                feedback: cfg.feedback,
                compensation: cfg.compensation,
            },
            supports: Box::new([SupportState::default(); MAX_SUPPORTS]),
            alarms: Box::new([[false; 16]; MAX_SUPPORTS]),
            inhibiting_rule,
            cycles_without_face: 0,
            cycle: 0,
        };
        let mut refused = Vec::new();
        for t in &cfg.targets {
            if let Err(e) = c.set_target(t.support, t.height_mm, t.pitch_deg, TargetSource::Config) {
                refused.push((t.support, e));
            }
        }
        (c, refused)
    }

    /// Sets the target of `support`; clears a timeout. The previous target stays on error.
    ///
    /// # Errors
    /// [`TargetError`] when the id, the values or the reachability are wrong.
    pub fn set_target(
        &mut self,
        support: u8,
        height_mm: f64,
        pitch_deg: f64,
        source: TargetSource,
    ) -> Result<(), TargetError> {
        if support == 0 {
            return Err(TargetError::BadSupport);
        }
        if !(height_mm.is_finite() && pitch_deg.is_finite() && pitch_deg.abs() < 45.0) {
            return Err(TargetError::BadValue { height_mm, pitch_deg });
        }
        let sol = self.geometry.inverse(height_mm, pitch_deg.to_radians());
        let (front, rear) = sol.pose.map_or((f64::NAN, f64::NAN), |pose| (pose.front_mm, pose.rear_mm));
        let (lo, hi) = self.stroke_limits();
        let ok = sol.status == Status::Converged && [front, rear].iter().all(|l| l.is_finite() && *l >= lo && *l <= hi);
        if !ok {
            return Err(TargetError::Unreachable { height_mm, pitch_deg, front_mm: front, rear_mm: rear });
        }
        let st = &mut self.supports[usize::from(support)];
        st.target = Some(Target { height_mm, pitch_deg, lengths_mm: [front, rear], source });
        for g in &mut st.groups {
            g.timed_out = false;
        }
        Ok(())
    }

    /// Removes the target of `support` (its valves hold from the next decision).
    pub fn clear_target(&mut self, support: u8) {
        self.supports[usize::from(support)].target = None;
    }

    /// The target of `support`: (height mm, pitch deg, source).
    pub fn target(&self, support: u8) -> Option<(f64, f64, TargetSource)> {
        self.supports[usize::from(support)].target.map(|t| (t.height_mm, t.pitch_deg, t.source))
    }

    /// The inverse-kinematics group lengths (front, rear) of `support`'s target.
    pub fn target_lengths_mm(&self, support: u8) -> Option<[f64; 2]> {
        self.supports[usize::from(support)].target.map(|t| t.lengths_mm)
    }

    /// Takes an alarm raise or clear into account (unknown codes are ignored).
    pub fn on_alarm(&mut self, record: &AlarmRecord) {
        let (Some(rule), Some(tr)) = (record.rule(), record.transition()) else { return };
        let Some(slot) = self.alarms.get_mut(usize::from(record.support_id)) else { return };
        slot[usize::from(rule.code())] = tr == AlarmTransition::Raise;
    }

    /// `true` when an inhibiting alarm is active for `support` or face-wide.
    pub fn alarm_active(&self, support: u16) -> bool {
        let active = |s: usize| self.alarms[s].iter().zip(self.inhibiting_rule).any(|(a, i)| *a && i);
        active(0) || (usize::from(support) < MAX_SUPPORTS && active(usize::from(support)))
    }

    fn stroke_limits(&self) -> (f64, f64) {
        (self.columns.min_length_mm + self.p.stroke_margin_mm, self.columns.max_length_mm - self.p.stroke_margin_mm)
    }

    fn compression_mm(&self, pressure_mpa: f64, length_mm: f64) -> f64 {
        if !pressure_mpa.is_finite() {
            return 0.0;
        }
        self.columns.group_compression_mm(self.columns.group_force_n(pressure_mpa.max(0.0)), length_mm).unwrap_or(0.0)
    }

    fn uses_pressure(&self) -> bool {
        let c = self.p.compensation;
        c.enabled && (c.expected_pressure_mpa.is_some() || (self.p.feedback == Feedback::Flow && c.flow_compression))
    }

    /// Earliest end of a running pulse (monotonic ns), to wake the loop for [`Self::expire`].
    pub fn next_pulse_end_ns(&self) -> Option<u64> {
        self.supports.iter().flat_map(|s| s.groups.iter()).filter_map(|g| g.pulse_end_ns).min()
    }

    /// Ends the pulses due at `now_ns` and updates `out` in place; `true` when a command changed.
    pub fn expire(&mut self, now_ns: u64, out: &mut ValveCommands) -> bool {
        let mut changed = false;
        let count = (out.supports_in_use as usize).min(MAX_SUPPORTS);
        for entry in &mut out.supports[..count] {
            let st = &mut self.supports[usize::from(entry.support_id).min(MAX_SUPPORTS - 1)];
            for (k, g) in st.groups.iter_mut().enumerate() {
                if g.pulse_end_ns.is_some_and(|end| end <= now_ns) {
                    let end = g.pulse_end_ns.unwrap_or(now_ns);
                    stop(g, end, self.p.rate_mm_s);
                    set_code(entry, k, ValveCode::Hold);
                    changed = true;
                }
            }
        }
        changed
    }

    /// One control cycle at `now_ns` (monotonic) with the newest attitude sample (`None`: none
    /// arrived since the last cycle). Writes one [`SupportValve`] per support of the face into
    /// `out` (without a face: the previous supports, all holding).
    pub fn decide(&mut self, now_ns: u64, face: Option<&FaceAttitude>, out: &mut ValveCommands) {
        out.cycle = self.cycle;
        out.layout_version = LAYOUT_VERSION;
        self.cycle += 1;
        let Some(face) = face else {
            self.cycles_without_face = self.cycles_without_face.saturating_add(1);
            let gone = self.cycles_without_face >= self.p.daemon_gone_cycles;
            out.attitude_cycle = NO_CYCLE;
            let count = (out.supports_in_use as usize).min(MAX_SUPPORTS);
            for entry in &mut out.supports[..count] {
                let st = &mut self.supports[usize::from(entry.support_id).min(MAX_SUPPORTS - 1)];
                for (k, g) in st.groups.iter_mut().enumerate() {
                    stop(g, now_ns, self.p.rate_mm_s);
                    set_code(entry, k, ValveCode::Hold);
                }
                if gone {
                    entry.inhibit.insert(Inhibit::DAEMON_GONE);
                }
            }
            return;
        };
        self.cycles_without_face = 0;
        out.attitude_cycle = face.cycle;
        let in_use = face.in_use();
        out.supports_in_use = in_use.len() as u32;
        for (slot, att) in in_use.iter().enumerate() {
            out.supports[slot] = self.decide_support(now_ns, att);
        }
    }

    fn decide_support(&mut self, now_ns: u64, att: &SupportAttitude) -> SupportValve {
        let id = att.support_id;
        let mut entry = SupportValve {
            support_id: id,
            front: 0,
            rear: 0,
            inhibit: Inhibit::EMPTY,
            target_height_mm: f64::NAN,
            target_pitch_deg: f64::NAN,
            set_front_mm: f64::NAN,
            set_rear_mm: f64::NAN,
            error_front_mm: f64::NAN,
            error_rear_mm: f64::NAN,
        };
        let idx = usize::from(id);
        if idx == 0 || idx >= MAX_SUPPORTS {
            entry.inhibit.insert(Inhibit::NOT_IN_FACE);
            return entry;
        }
        let mut support_inhibit = Inhibit::EMPTY;
        let mut data_flags = DATA_FLAGS;
        if self.uses_pressure() {
            data_flags = data_flags.union(PRESSURE_FLAGS);
        }
        if att.status.intersects(data_flags) || !att.has_geometry() {
            support_inhibit.insert(Inhibit::DATA);
        }
        if self.alarm_active(id) {
            support_inhibit.insert(Inhibit::ALARM);
        }
        let p = self.p;
        let (lo, hi) = self.stroke_limits();
        let measured = [att.front_column_mm, att.rear_column_mm];
        let pressure = [att.front_pressure_mpa, att.rear_pressure_mpa];
        let comp = p.compensation;
        // Calibrate the flow counts from the measured lengths the first time they are usable.
        for k in 0..2 {
            if self.supports[idx].groups[k].flow_mm.is_none() && measured[k].is_finite() && support_inhibit.is_empty() {
                let offset = if comp.enabled && comp.flow_compression {
                    self.compression_mm(pressure[k], measured[k])
                } else {
                    0.0
                };
                let g = &mut self.supports[idx].groups[k];
                g.flow_mm = Some(measured[k] + offset);
                g.flow_at_ns = now_ns;
            }
        }
        let Some(target) = self.supports[idx].target else {
            support_inhibit.insert(Inhibit::NO_TARGET);
            for (k, g) in self.supports[idx].groups.iter_mut().enumerate() {
                stop(g, now_ns, p.rate_mm_s);
                set_code(&mut entry, k, ValveCode::Hold);
            }
            entry.inhibit = support_inhibit;
            return entry;
        };
        entry.target_height_mm = target.height_mm;
        entry.target_pitch_deg = target.pitch_deg;
        let mut set = [0.0; 2];
        let mut error = [f64::NAN; 2];
        for k in 0..2 {
            let s_ik = target.lengths_mm[k];
            let mut s_set = s_ik;
            if comp.enabled
                && let Some(pe) = comp.expected_pressure_mpa
            {
                let now_ds = if measured[k].is_finite() { self.compression_mm(pressure[k], measured[k]) } else { 0.0 };
                s_set += (self.compression_mm(pe, s_ik) - now_ds).max(0.0);
            }
            set[k] = s_set.min(hi);
            let fb = match p.feedback {
                Feedback::Measured => measured[k],
                Feedback::Flow => {
                    let g = &self.supports[idx].groups[k];
                    let flow = g.flow_mm.map_or(f64::NAN, |f| f + flow_delta(g, now_ns, p.rate_mm_s));
                    if comp.enabled && comp.flow_compression {
                        flow - self.compression_mm(pressure[k], flow)
                    } else {
                        flow
                    }
                }
            };
            error[k] = set[k] - fb;
        }
        entry.set_front_mm = set[0];
        entry.set_rear_mm = set[1];
        entry.error_front_mm = error[0];
        entry.error_rear_mm = error[1];
        let stroke_flag = [Inhibit::FRONT_STROKE, Inhibit::REAR_STROKE];
        let mut inhibit = support_inhibit;
        for k in 0..2 {
            let g = &mut self.supports[idx].groups[k];
            let e = error[k];
            let want = if !support_inhibit.is_empty() || !e.is_finite() || e.abs() <= p.deadband_mm || g.timed_out {
                ValveCode::Hold
            } else if e > 0.0 {
                ValveCode::Raise
            } else {
                ValveCode::Lower
            };
            if g.timed_out {
                inhibit.insert(Inhibit::TIMEOUT);
            }
            let mut cmd = want;
            // Stroke interlock on the measured length (whatever is fed back).
            let m = measured[k];
            // A NaN length counts as at the limit (`partial_cmp` is `None`).
            let below_hi = m.partial_cmp(&hi) == Some(core::cmp::Ordering::Less);
            let above_lo = m.partial_cmp(&lo) == Some(core::cmp::Ordering::Greater);
            if (cmd == ValveCode::Raise && !below_hi) || (cmd == ValveCode::Lower && !above_lo) {
                inhibit.insert(stroke_flag[k]);
                cmd = ValveCode::Hold;
            }
            // Reversal gap: after a movement in the other direction, hold until it has passed.
            let opposite = |a: ValveCode, b: ValveCode| a != ValveCode::Hold && b != ValveCode::Hold && a != b;
            if g.command == ValveCode::Hold
                && opposite(cmd, g.last_move)
                && now_ns.saturating_sub(g.last_move_end_ns) < p.reversal_gap_ns
            {
                cmd = ValveCode::Hold;
            }
            if opposite(cmd, g.command) {
                // Direct reversal while moving: stop first, reverse after the gap.
                cmd = ValveCode::Hold;
            }
            // Maximum command duration.
            if cmd != ValveCode::Hold && g.command == cmd && now_ns.saturating_sub(g.since_ns) >= p.max_command_ns {
                g.timed_out = true;
                inhibit.insert(Inhibit::TIMEOUT);
                cmd = ValveCode::Hold;
            }
            if cmd == ValveCode::Hold {
                stop(g, now_ns, p.rate_mm_s);
            } else {
                if g.command != cmd {
                    start(g, cmd, now_ns, p.rate_mm_s);
                }
                let rate = if cmd == ValveCode::Raise { p.rate_mm_s[0] } else { p.rate_mm_s[1] };
                let duration_ns = (e.abs() / rate * 1e9) as u64;
                g.pulse_end_ns =
                    (duration_ns < p.period_ns).then(|| now_ns + duration_ns.max(p.min_pulse_ns).min(p.period_ns));
            }
            set_code(&mut entry, k, g.command);
        }
        entry.inhibit = inhibit;
        entry
    }
}

fn rate_of(cmd: ValveCode, rates: [f64; 2]) -> f64 {
    match cmd {
        ValveCode::Hold => 0.0,
        ValveCode::Raise => rates[0],
        ValveCode::Lower => -rates[1],
    }
}

/// Flow change since the group's flow count was last brought up to date.
fn flow_delta(g: &GroupState, now_ns: u64, rates: [f64; 2]) -> f64 {
    rate_of(g.command, rates) * now_ns.saturating_sub(g.flow_at_ns) as f64 * 1e-9
}

fn advance_flow(g: &mut GroupState, now_ns: u64, rates: [f64; 2]) {
    let delta = flow_delta(g, now_ns, rates);
    if let Some(f) = g.flow_mm.as_mut() {
        *f += delta;
    }
    g.flow_at_ns = now_ns;
}

fn start(g: &mut GroupState, cmd: ValveCode, now_ns: u64, rates: [f64; 2]) {
    advance_flow(g, now_ns, rates);
    g.command = cmd;
    g.since_ns = now_ns;
}

fn stop(g: &mut GroupState, now_ns: u64, rates: [f64; 2]) {
    if g.command != ValveCode::Hold {
        advance_flow(g, now_ns, rates);
        g.last_move = g.command;
        g.last_move_end_ns = now_ns;
        g.command = ValveCode::Hold;
    }
    g.pulse_end_ns = None;
}

fn set_code(entry: &mut SupportValve, group: usize, code: ValveCode) {
    if group == 0 {
        entry.front = code.code();
    } else {
        entry.rear = code.code();
    }
}
