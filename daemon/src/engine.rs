//! The daemon's pure core: frames in, one [`FaceAttitude`] out per cycle. No IPC, no clock, no
//! allocation after [`Engine::new`]; the cycle loop ([`crate::run`]) feeds it and publishes.
//!
//! Per support the engine keeps the latest value and receive time of each of the four column
//! lengths and pressures, and a warm start of the forward solver. Each cycle it re-solves only the
//! supports whose inputs changed, re-evaluates every support's freshness, and writes all of them.

use core::mem::MaybeUninit;

use shieldpose_adapters::{CanId, DecodeCounters, DecodeErrorKind, FrameMap, Quantity, Reading, ReceivedFrame};
use shieldpose_config::daemon::CheckConfig;
use shieldpose_kinematics::{
    AttitudeSigma, FORWARD_BATCH, Geometry, Pose, RoofLoad, Solution, Status, WarmStart, propagate_sigma_batch,
};
use shieldpose_shm_types::{FaceAttitude, MAX_SUPPORTS, SolverOutcome, SupportAttitude, SupportStatus};

/// Distinct extended unknown ids tracked (standard ids are tracked in a full bitset).
const EXTENDED_UNKNOWN_SLOTS: usize = 64;

/// Flags of a solve that did not give a good pose (counted as solver failures).
const SOLVE_FAILURE: SupportStatus = SupportStatus::CANNOT_CLOSE
    .union(SupportStatus::NOT_CONVERGED)
    .union(SupportStatus::TOGGLE)
    .union(SupportStatus::OUT_OF_STROKE)
    .union(SupportStatus::PITCH_LIMIT);

/// One measured input: the latest good value and when it arrived.
#[derive(Debug, Clone, Copy, Default)]
struct Input {
    value: f64,
    at_ns: u64,
    seen: bool,
    /// The latest frame for this input carried an out-of-range value (discarded).
    rejected: bool,
}

/// Index of the column lengths in [`Slot::inputs`].
const LENGTH: usize = 0;
/// Index of the column pressures in [`Slot::inputs`].
const PRESSURE: usize = 1;

/// Where one signal of the frame map goes, worked out once in [`Engine::new`] for each signal
/// index of [`FrameMap::decode_indexed`]: ingest then stores a value with an indexed write instead
/// of looking up its support and matching its quantity for every frame.
#[derive(Debug, Clone, Copy)]
struct Destination {
    /// Index in `Engine::slots`, or [`NO_SLOT`] for a signal the engine does not store (a
    /// support it does not solve, or a quantity it does not use): the slot lookup's bounds
    /// check is also the test for that.
    slot: u16,
    /// Index in the slot's flattened [`Slot::inputs`]: the column index, plus 4 for a pressure.
    input: u8,
    /// For a signal not stored: `true` when its support is not solved here (counted in
    /// [`EngineCounters::foreign_signals`]), `false` for an unused quantity of a solved support
    /// (ram stroke, custom signals).
    foreign: bool,
}

/// [`Destination::slot`] of a signal not stored (above any slot index: at most 256 slots).
const NO_SLOT: u16 = u16::MAX;

/// Engine state of one support.
#[derive(Debug, Clone)]
struct Slot {
    id: u8,
    /// `[LENGTH]` and `[PRESSURE]`, each by [`shieldpose_adapters::Column::index`].
    inputs: [[Input; 4]; 2],
    /// Inputs changed since the last solve.
    dirty: bool,
    newest_ns: u64,
    /// The last solved attitude (flags from the solve only; freshness is re-evaluated per cycle).
    last: SupportAttitude,
}

/// Counters the engine keeps since start.
#[derive(Debug, Clone, Default)]
pub struct EngineCounters {
    /// Frames ingested.
    pub frames: u64,
    /// Decode outcomes by kind.
    pub decode: DecodeCounters,
    /// Distinct unknown ids seen (saturates at the tracking capacity for extended ids).
    pub distinct_unknown_ids: u32,
    /// Signals decoded for supports this daemon does not solve (another PC's, or not configured).
    pub foreign_signals: u64,
    /// Support solves that ended other than converged.
    pub solver_failures: u64,
    /// Support solves run.
    pub solves: u64,
}

/// What one cycle's [`Engine::write_face`] found, for the statistics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CycleSummary {
    /// Supports solved this cycle (inputs changed).
    pub solved: u32,
    /// Of those, not converged or outside the workspace.
    pub failures: u32,
    /// Length/pressure inputs older than `stale_ms`.
    pub stale_sensors: u32,
    /// Inputs never received.
    pub missing_sensors: u32,
    /// Supports flagged STALE.
    pub stale_supports: u32,
    /// Supports flagged MISSING.
    pub missing_supports: u32,
}

/// The daemon's core state machine.
pub struct Engine {
    geometry: Geometry,
    sigma_mm: f64,
    checks: CheckConfig,
    stale_ns: u64,
    map: FrameMap,
    /// Per signal index of `map`.
    destinations: Box<[Destination]>,
    slots: Vec<Slot>,
    /// The forward solver's warm start of each slot (by slot index). Apart from the slots:
    /// [`FORWARD_BATCH`] consecutive ones are the batched solver's `&mut [WarmStart;
    /// FORWARD_BATCH]` in place, not copied in and out (about 200 bytes each way per support).
    warm: Vec<WarmStart>,
    unknown_std: [u64; 32],
    unknown_ext: [u32; EXTENDED_UNKNOWN_SLOTS],
    unknown_ext_len: usize,
    newest_frame_ns: u64,
    counters: EngineCounters,
}

impl Engine {
    /// An engine for `supports` (ascending ids, at most 256). All memory is allocated here.
    pub fn new(
        geometry: Geometry,
        sigma_mm: f64,
        checks: CheckConfig,
        stale_ns: u64,
        map: FrameMap,
        supports: &[u8],
    ) -> Self {
        let mut slot_of = [0u16; 256];
        let slots: Vec<Slot> = supports
            .iter()
            .take(MAX_SUPPORTS)
            .enumerate()
            .map(|(k, &id)| {
                slot_of[usize::from(id)] = (k + 1) as u16;
                Slot {
                    id,
                    inputs: [[Input::default(); 4]; 2],
                    dirty: true,
                    newest_ns: 0,
                    last: SupportAttitude::unsolved(u16::from(id)),
                }
            })
            .collect();
        let destinations = map
            .signals()
            .map(|(_, spec)| {
                let k = slot_of[usize::from(spec.key.support.get())];
                if k == 0 {
                    return Destination { slot: NO_SLOT, input: 0, foreign: true };
                }
                let (group, column) = match spec.key.quantity {
                    Quantity::ColumnLength(c) => (LENGTH, c.index()),
                    Quantity::ColumnPressure(c) => (PRESSURE, c.index()),
                    Quantity::AdvanceRamStroke | Quantity::Custom(_) => {
                        return Destination { slot: NO_SLOT, input: 0, foreign: false };
                    }
                };
                // `k` is at most MAX_SUPPORTS, `group * 4 + column` below 8.
                Destination { slot: k - 1, input: (group * 4 + column) as u8, foreign: false }
            })
            .collect();
        let warm = vec![WarmStart::default(); slots.len()];
        Engine {
            geometry,
            sigma_mm,
            checks,
            stale_ns,
            map,
            destinations,
            slots,
            warm,
            unknown_std: [0; 32],
            unknown_ext: [0; EXTENDED_UNKNOWN_SLOTS],
            unknown_ext_len: 0,
            newest_frame_ns: 0,
            counters: EngineCounters::default(),
        }
    }

    /// Counters since start.
    pub fn counters(&self) -> &EngineCounters {
        &self.counters
    }

    /// Number of supports solved.
    pub fn supports(&self) -> usize {
        self.slots.len()
    }

    /// Receive time of the newest frame ingested since the last [`Engine::take_newest_frame_ns`].
    pub fn take_newest_frame_ns(&mut self) -> u64 {
        core::mem::take(&mut self.newest_frame_ns)
    }

    /// Out of line: only frames with unknown ids get here.
    #[cold]
    fn note_unknown(&mut self, id: CanId) {
        if id.is_extended() {
            let raw = id.number();
            if !self.unknown_ext[..self.unknown_ext_len].contains(&raw) && self.unknown_ext_len < EXTENDED_UNKNOWN_SLOTS
            {
                self.unknown_ext[self.unknown_ext_len] = raw;
                self.unknown_ext_len += 1;
                self.counters.distinct_unknown_ids += 1;
            }
        } else {
            let n = id.number() as usize & 0x7ff;
            let (word, bit) = (n / 64, 1u64 << (n % 64));
            if self.unknown_std[word] & bit == 0 {
                self.unknown_std[word] |= bit;
                self.counters.distinct_unknown_ids += 1;
            }
        }
    }

    /// Takes one received frame: decodes it and updates the inputs it carries. Rejected frames
    /// (unknown id, wrong length, out-of-range value, error and remote frames) are counted by
    /// kind and never reach the solver.
    ///
    /// Inline: the cycle calls it in a loop over each batch of received frames.
    #[inline]
    pub fn ingest(&mut self, rx: &ReceivedFrame) {
        self.counters.frames += 1;
        let id = rx.frame.id();
        let ts = rx.timestamp_ns;
        let mut used = false;
        let Engine { map, destinations, slots, counters, .. } = self;
        // Each signal goes straight to its input as it is decoded (no buffer in between).
        let outcome = map.decode_indexed(&rx.frame, |index, sig| {
            let destination = destinations[index];
            let Some(slot) = slots.get_mut(usize::from(destination.slot)) else {
                counters.foreign_signals += u64::from(destination.foreign);
                return;
            };
            // Below 8 by construction; the mask lets the compiler see it.
            let input = &mut slot.inputs.as_flattened_mut()[usize::from(destination.input) & 7];
            match sig.reading {
                Reading::Value(v) => {
                    if !input.seen || input.value != v || input.rejected {
                        slot.dirty = true;
                    }
                    *input = Input { value: v, at_ns: ts, seen: true, rejected: false };
                }
                Reading::OutOfRange { .. } => {
                    input.rejected = true;
                    slot.dirty = true;
                }
            }
            slot.newest_ns = slot.newest_ns.max(ts);
            used = true;
        });
        match outcome {
            Ok(out_of_range) => {
                let status = if out_of_range == 0 { Ok(()) } else { Err(DecodeErrorKind::OutOfRange) };
                self.counters.decode.record(id, status);
            }
            Err(kind) => {
                self.counters.decode.record(id, Err(kind));
                if kind == DecodeErrorKind::UnknownId {
                    self.note_unknown(id);
                }
                return;
            }
        }
        if used {
            self.newest_frame_ns = self.newest_frame_ns.max(ts);
        }
    }

    /// Writes the whole face into `slot` (a loaned sample: every byte is written, see
    /// [`FaceAttitude::write_in_place`]) for a cycle at wall-clock time `now_ns` (the clock of the
    /// frames' timestamps), solving the supports whose inputs changed, and returns it with what
    /// the cycle found. `clock` measures solve times. The header's times and cycle number are
    /// left zero for the caller.
    pub fn write_face<'f>(
        &mut self,
        now_ns: u64,
        slot: &'f mut MaybeUninit<FaceAttitude>,
        clock: &impl Fn() -> u64,
    ) -> (&'f mut FaceAttitude, CycleSummary) {
        let mut sum = CycleSummary::default();
        let Engine { geometry, sigma_mm, checks, stale_ns, slots, warm, counters, .. } = self;
        let (geometry, sigma_mm, checks, stale_ns) = (&*geometry, *sigma_mm, &*checks, *stale_ns);
        solve_dirty(geometry, sigma_mm, checks, slots, warm, clock);
        let fresh_from = fresh_from_ns(now_ns, stale_ns);
        let face = FaceAttitude::write_in_place(slot, slots.len(), |k, entry| {
            let slot = &mut slots[k];
            let solved = slot.dirty;
            if solved {
                slot.dirty = false;
                counters.solves += 1;
                sum.solved += 1;
                if slot.last.status.intersects(SOLVE_FAILURE) {
                    sum.failures += 1;
                    counters.solver_failures += 1;
                }
            }
            // The one copy of the support's attitude: from the engine's state into the sample.
            let out = entry.write(slot.last);
            if !solved {
                out.status.insert(SupportStatus::HELD);
                out.solver_iterations = 0;
                out.solve_time_ns = 0;
            }
            // Freshness, every cycle.
            let (stale_len, missing_len, stale_count_len) = freshness(&slot.inputs[LENGTH], fresh_from);
            let (stale_p, missing_p, stale_count_p) = freshness(&slot.inputs[PRESSURE], fresh_from);
            sum.missing_sensors += missing_len + missing_p;
            sum.stale_sensors += stale_count_len + stale_count_p;
            if stale_len {
                out.status.insert(SupportStatus::STALE);
                sum.stale_supports += 1;
            }
            if stale_p {
                out.status.insert(SupportStatus::PRESSURE_STALE);
            }
            if out.status.contains(SupportStatus::MISSING) {
                sum.missing_supports += 1;
            }
            out
        });
        (face, sum)
    }
}

/// The oldest receive time of a fresh input at `now_ns`: an input is older than `stale_ns`
/// (`now_ns.saturating_sub(at_ns) > stale_ns`) exactly when `at_ns` is below this, so a cycle
/// computes it once instead of a subtraction per input. (`now - at > stale` over the integers is
/// `at < now - stale`; where `now_ns < stale_ns` no input is stale, and none is below 0.)
fn fresh_from_ns(now_ns: u64, stale_ns: u64) -> u64 {
    now_ns.saturating_sub(stale_ns)
}

/// Of four inputs: whether any seen one arrived before `fresh_from_ns` ([`fresh_from_ns`]: it is
/// stale), how many were never seen, how many are stale.
fn freshness(inputs: &[Input; 4], fresh_from_ns: u64) -> (bool, u32, u32) {
    let mut missing = 0;
    let mut stale = 0;
    for i in inputs {
        missing += u32::from(!i.seen);
        // `&`, not `&&`: no branch per input.
        stale += u32::from(i.seen & (i.at_ns < fresh_from_ns));
    }
    (stale > 0, missing, stale)
}

fn mean(a: &Input, b: &Input) -> f64 {
    if a.seen && b.seen { 0.5 * (a.value + b.value) } else { f64::NAN }
}

fn value(i: &Input) -> f64 {
    if i.seen { i.value } else { f64::NAN }
}

/// Solves the supports whose inputs changed (`dirty`, left set for the write pass) into their
/// `last` attitude, [`FORWARD_BATCH`] at a time through [`Geometry::forward_batch`],
/// [`Geometry::roof_load_batch`] and [`propagate_sigma_batch`] (the dependency chains overlap
/// across supports; the results are bit for bit those of one-by-one solves); the last group,
/// when fewer are left, is padded with lanes that have no input. A support's solve time is its
/// share of its group's (from the first one's inputs to the last one's outputs); a support with a
/// length missing is not solved (time 0). `warm` holds each slot's warm start.
fn solve_dirty(
    g: &Geometry,
    sigma_mm: f64,
    checks: &CheckConfig,
    slots: &mut [Slot],
    warm: &mut [WarmStart],
    clock: &impl Fn() -> u64,
) {
    let mut group = Group {
        slot: [0; FORWARD_BATCH],
        front: [f64::NAN; FORWARD_BATCH],
        rear: [f64::NAN; FORWARD_BATCH],
        sols: [Solution::default(); FORWARD_BATCH],
    };
    let (mut n, mut t0) = (0, 0);
    for k in 0..slots.len() {
        if !slots[k].dirty {
            continue;
        }
        if n == 0 {
            t0 = clock();
        }
        // Not solved (a length missing): its attitude, solve time 0 included, is final.
        let Some((f, r)) = prepare_slot(checks, &mut slots[k], &mut warm[k]) else { continue };
        (group.slot[n], group.front[n], group.rear[n]) = (k, f, r);
        n += 1;
        if n == FORWARD_BATCH {
            solve_group(g, sigma_mm, checks, slots, warm, &mut group, n);
            share_time(slots, &group.slot, clock().saturating_sub(t0));
            n = 0;
        }
    }
    if n > 0 {
        // The lanes past `n` get no input (NaN lengths): the batch solves them alone, at once, as
        // invalid, and their results are dropped.
        group.front[n..].fill(f64::NAN);
        group.rear[n..].fill(f64::NAN);
        solve_group(g, sigma_mm, checks, slots, warm, &mut group, n);
        share_time(slots, &group.slot[..n], clock().saturating_sub(t0));
    }
}

/// The supports of one [`FORWARD_BATCH`] group: slot indices (ascending) and column lengths, and
/// the batch's solutions.
struct Group {
    slot: [usize; FORWARD_BATCH],
    front: [f64; FORWARD_BATCH],
    rear: [f64; FORWARD_BATCH],
    /// Written whole by every [`Geometry::forward_batch`]; kept from group to group of a cycle
    /// because a lane whose pose is already `Some` is overwritten in place, where a `None` one is
    /// first filled with a placeholder pose (300 bytes built and copied: 4.4 % of a 255-support
    /// cycle's instructions when every group started from `None`).
    sols: [Solution; FORWARD_BATCH],
}

/// Solves the first `n` supports of `group` (the lanes past `n` have NaN lengths and no slot) and
/// finishes their attitudes: forward solve, roof load and sensor noise, each in lanes.
fn solve_group(
    g: &Geometry,
    sigma_mm: f64,
    checks: &CheckConfig,
    slots: &mut [Slot],
    warm: &mut [WarmStart],
    group: &mut Group,
    n: usize,
) {
    let Group { slot, front, rear, sols } = group;
    let first = slot[0];
    // Ascending slot indices: consecutive exactly when the last is the first plus FORWARD_BATCH - 1.
    match warm[first..].first_chunk_mut::<FORWARD_BATCH>() {
        Some(w) if n == FORWARD_BATCH && slot[FORWARD_BATCH - 1] == first + FORWARD_BATCH - 1 => {
            g.forward_batch(front, rear, w, sols);
        }
        _ => {
            let mut w = [WarmStart::default(); FORWARD_BATCH];
            for (j, &k) in slot[..n].iter().enumerate() {
                w[j] = warm[k];
            }
            g.forward_batch(front, rear, &mut w, sols);
            for (j, &k) in slot[..n].iter().enumerate() {
                warm[k] = w[j];
            }
        }
    }
    // The column group forces of the supports with a pose and every pressure.
    let mut poses: [Option<&Pose>; FORWARD_BATCH] = [None; FORWARD_BATCH];
    let (mut f1, mut f2) = ([f64::NAN; FORWARD_BATCH], [f64::NAN; FORWARD_BATCH]);
    for (j, &k) in slot[..n].iter().enumerate() {
        if let Some((a, b)) = group_forces(g, &slots[k].last) {
            (f1[j], f2[j]) = (a, b);
            poses[j] = sols[j].pose.as_ref();
        }
    }
    let loads = g.roof_load_batch(poses, &f1, &f2);
    let mut solved: [Option<&Pose>; FORWARD_BATCH] = [None; FORWARD_BATCH];
    for j in 0..n {
        solved[j] = sols[j].pose.as_ref();
    }
    let sigmas = propagate_sigma_batch(solved, sigma_mm, sigma_mm);
    for (j, &k) in slot[..n].iter().enumerate() {
        let load = loads[j].map(|l| placed_load(l, checks.roof_contact_min_kn));
        finish_slot(&mut slots[k], &mut warm[k], &sols[j], sigmas[j], (f1[j], f2[j]), load);
    }
}

/// `load` with its position dropped where the roof load is under `min_kn`
/// ([`CheckConfig::roof_contact_min_kn`]): [`finish_slot`] then sets NO_ROOF_LOAD.
fn placed_load(load: RoofLoad, min_kn: f64) -> RoofLoad {
    RoofLoad { load_from_tip_mm: load.load_from_tip_mm.filter(|_| load.roof_load_n >= min_kn * 1e3), ..load }
}

/// The front and rear column group forces (N) from a prepared attitude's group pressures; `None`
/// when a pressure is missing ([`prepare_slot`] flagged [`SupportStatus::PRESSURE_MISSING`]).
fn group_forces(g: &Geometry, a: &SupportAttitude) -> Option<(f64, f64)> {
    (!a.status.contains(SupportStatus::PRESSURE_MISSING))
        .then(|| (g.group_force_n(a.front_pressure_mpa), g.group_force_n(a.rear_pressure_mpa)))
}

/// Each support of `group` took an equal share of `elapsed_ns`.
fn share_time(slots: &mut [Slot], group: &[usize], elapsed_ns: u64) {
    let share = elapsed_ns / group.len() as u64;
    for &k in group {
        slots[k].last.solve_time_ns = share;
    }
}

/// The inputs of one support into `slot.last` (flags from the checks), and the front and rear
/// column lengths to solve for; `None` where a length is missing (the attitude is then final:
/// not solved). The caller adds freshness flags and the solve time.
fn prepare_slot(checks: &CheckConfig, slot: &mut Slot, warm: &mut WarmStart) -> Option<(f64, f64)> {
    // Built where it is kept (no copy of the 256-byte attitude on the way).
    let a = &mut slot.last;
    *a = SupportAttitude::unsolved(u16::from(slot.id));
    a.status = SupportStatus::EMPTY;
    a.newest_input_ns = slot.newest_ns;
    let [fl, fr, rl, rr] = slot.inputs[LENGTH];
    a.column_fl_mm = value(&fl);
    a.column_fr_mm = value(&fr);
    a.column_rl_mm = value(&rl);
    a.column_rr_mm = value(&rr);
    a.front_column_mm = mean(&fl, &fr);
    a.rear_column_mm = mean(&rl, &rr);
    a.front_lr_difference_mm = a.column_fl_mm - a.column_fr_mm;
    a.rear_lr_difference_mm = a.column_rl_mm - a.column_rr_mm;
    // Left higher than right on average over both groups: the canopy rolls by the mean
    // left-right difference over the column spacing.
    a.canopy_roll_deg =
        (0.5 * (a.front_lr_difference_mm + a.rear_lr_difference_mm) / checks.column_spacing_mm).atan().to_degrees();
    if a.front_lr_difference_mm.abs() > checks.lr_mismatch_mm || a.rear_lr_difference_mm.abs() > checks.lr_mismatch_mm {
        a.status.insert(SupportStatus::LR_MISMATCH);
    }
    let [pfl, pfr, prl, prr] = slot.inputs[PRESSURE];
    a.pressure_fl_mpa = value(&pfl);
    a.pressure_fr_mpa = value(&pfr);
    a.pressure_rl_mpa = value(&prl);
    a.pressure_rr_mpa = value(&prr);
    a.front_pressure_mpa = mean(&pfl, &pfr);
    a.rear_pressure_mpa = mean(&prl, &prr);
    // The checks below fold with `&` and `|` (no branch per input).
    let pressures_seen = slot.inputs[PRESSURE].iter().fold(true, |all, i| all & i.seen);
    if !pressures_seen {
        a.status.insert(SupportStatus::PRESSURE_MISSING);
    }
    let (lo, hi) = (checks.pressure_min_mpa, checks.pressure_max_mpa);
    if slot.inputs[PRESSURE].iter().fold(false, |any, p| any | (p.seen & !(p.value >= lo && p.value <= hi))) {
        a.status.insert(SupportStatus::PRESSURE_RANGE);
    }
    if slot.inputs.as_flattened().iter().fold(false, |any, i| any | i.rejected) {
        a.status.insert(SupportStatus::DECODE_ERROR);
    }
    if !slot.inputs[LENGTH].iter().fold(true, |all, i| all & i.seen) {
        a.status.insert(SupportStatus::MISSING);
        a.solver_outcome = SolverOutcome::NotRun.code();
        warm.reset();
        return None;
    }
    Some((a.front_column_mm, a.rear_column_mm))
}

/// The solution `sol` of one support, prepared by [`prepare_slot`], into `slot.last` (flags from
/// the solve, pose, uncertainty, forces and statics). `sigma` is the column-length noise propagated
/// to height and pitch at the pose ([`propagate_sigma_batch`]; `None` without a pose, or at a singular
/// one). `forces` are its column group forces (N) when every pressure was seen ([`group_forces`];
/// else unused), `load` the statics' roof load at the pose under them ([`Geometry::roof_load`];
/// `None` without a pose or a pressure, and where the statics have no solution).
fn finish_slot(
    slot: &mut Slot,
    warm: &mut WarmStart,
    sol: &Solution,
    sigma: Option<AttitudeSigma>,
    forces: (f64, f64),
    load: Option<RoofLoad>,
) {
    let a = &mut slot.last;
    let pressures_seen = !a.status.contains(SupportStatus::PRESSURE_MISSING);
    a.solver_iterations = sol.iterations;
    let (flag, outcome) = match sol.status {
        Status::Converged => (SupportStatus::EMPTY, SolverOutcome::Converged),
        Status::OutOfStroke => (SupportStatus::OUT_OF_STROKE, SolverOutcome::Converged),
        Status::PitchLimit => (SupportStatus::PITCH_LIMIT, SolverOutcome::Converged),
        Status::Toggle => (SupportStatus::TOGGLE, SolverOutcome::NearSingular),
        Status::NotConverged => (SupportStatus::NOT_CONVERGED, SolverOutcome::IterationLimit),
        Status::CannotClose | Status::InvalidInput => (SupportStatus::CANNOT_CLOSE, SolverOutcome::NoSolution),
    };
    a.status.insert(flag);
    a.solver_outcome = outcome.code();
    if pressures_seen {
        a.front_force_kn = forces.0 / 1e3;
        a.rear_force_kn = forces.1 / 1e3;
    }
    if let Some(pose) = &sol.pose {
        let deg = |r: f64| r.to_degrees();
        a.height_mm = pose.height_mm;
        a.pitch_deg = pose.pitch_deg();
        a.rear_link_angle_deg = deg(pose.theta_rad[0]);
        a.front_link_angle_deg = deg(pose.theta_rad[1]);
        a.shield_angle_deg = deg(pose.theta_rad[3]);
        a.rear_column_inclination_deg = deg(pose.theta_rad[6]);
        a.front_column_inclination_deg = deg(pose.theta_rad[7]);
        if let Some(s) = sigma {
            a.sigma_height_mm = s.height_mm;
            a.sigma_pitch_deg = s.pitch_rad.to_degrees();
        }
        if pressures_seen {
            match load {
                Some(st) => {
                    a.roof_load_kn = st.roof_load_n / 1e3;
                    match st.load_from_tip_mm {
                        Some(t) => a.roof_load_from_tip_mm = t,
                        None => a.status.insert(SupportStatus::NO_ROOF_LOAD),
                    }
                }
                None => a.status.insert(SupportStatus::NO_ROOF_LOAD),
            }
        }
    } else {
        warm.reset();
    }
}
