//! The twin: N supports stepped in time under valve commands and roof motion, their sensors
//! sampled into default-layout CAN frames, and the true pose written as truth rows.
//!
//! # Time
//!
//! Time advances in frame periods. [`Twin::step_frame`] first advances the physics by one
//! period (split into equal steps no longer than `max_step_s`; the first call does not advance,
//! so frame 0 reports the initial state at t = 0), then samples every support's sensors at the
//! new time. Events take effect at the first physics step at or after their time. Nothing reads
//! the wall clock: a scenario and its seed fix every frame and row.
//!
//! # Hydraulics of one column group
//!
//! The valve moves the flow length `L_f` (oil volume / A1): `+raise_rate` while raising,
//! `-lower_rate` while lowering, nothing while holding; `L_f` stays within the stroke. The true
//! length and pressure follow from the equilibrium ([`crate::mechanics`]). Two limits cap the
//! pressure: while raising, the pump's setting pressure (the column stops gaining force, the
//! support is *set*); always, the yield valve's pressure (the column gives way, `L_f` decreasing
//! at constant pressure, while the roof converges). A limited group is re-solved with its force
//! fixed, and its flow length becomes what the equilibrium then needs.

#[cfg(test)]
use shieldpose_adapters::CanId;
use shieldpose_adapters::layout::{FRONT_LENGTHS_ID_BASE, PRESSURES_ID_BASE, REAR_LENGTHS_ID_BASE, node_frame_id};
use shieldpose_adapters::{CanFrame, Column, FrameMap, Quantity, ReceivedFrame, SupportId};
use shieldpose_kinematics::Geometry;

use crate::SimError;
use crate::mechanics::{ColumnDrive, Equilibrium, Mechanics, Roof};
use crate::rng::SplitMix64;
use crate::scenario::{Action, Event, Scenario, Target};
use crate::valve::{Group, ValveCommand, ValveCommands, ValveFrameError, decode_valve_frame};

/// Frames each support sends per period (front lengths, rear lengths, pressures).
pub const FRAMES_PER_SUPPORT: usize = 3;

/// Why a group's pressure is capped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Limit {
    /// Not capped: the locked (or flowing) oil volume sets the pressure.
    #[default]
    None,
    /// Raising at the setting (pump) pressure: the support is set against the roof.
    Setting,
    /// Yielding at the relief valve's pressure.
    Yield,
}

impl Limit {
    /// Lower-case name for the truth log.
    pub const fn as_str(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Setting => "setting",
            Self::Yield => "yield",
        }
    }
}

/// The physical state of one support.
#[derive(Debug, Clone, Copy)]
pub struct SupportState {
    /// Its node number (and support id).
    pub node: SupportId,
    /// Flow lengths of the front and rear groups (mm).
    pub flow_mm: [f64; 2],
    /// Current valve commands.
    pub valves: ValveCommands,
    /// Roof height above the floor (mm), `None` without a roof.
    pub roof_height_mm: Option<f64>,
    /// Roof descent rate (mm/s).
    pub roof_rate_mm_s: f64,
    /// The last solved equilibrium.
    pub equilibrium: Equilibrium,
    /// Pressure limits active on the front and rear groups.
    pub limits: [Limit; 2],
}

/// Sensor values of one support as sent (after noise, offsets, sticking and quantisation).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorReading {
    /// Column lengths FL, FR, RL, RR (mm, to the micrometre of the frame).
    pub length_mm: [f64; 4],
    /// Column pressures FL, FR, RL, RR (MPa, to the 0.01 MPa of the frame).
    pub pressure_mpa: [f64; 4],
}

/// One row of the truth log: what the sensors sent and what a reference instrument measured.
///
/// The first eight fields are the diagnosis tool's input columns (`t_s, support, s_front_mm,
/// s_rear_mm, p_front_mpa, p_rear_mpa, h_meas_mm, pitch_meas_deg`); the rest document the
/// twin's internal truth.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthRow {
    /// Time (s).
    pub t_s: f64,
    /// Support (node).
    pub support: u8,
    /// Front group length as sent: mean of FL and FR readings (mm).
    pub s_front_mm: f64,
    /// Rear group length as sent: mean of RL and RR (mm).
    pub s_rear_mm: f64,
    /// Front group pressure as sent: mean of FL and FR (MPa).
    pub p_front_mpa: f64,
    /// Rear group pressure as sent (MPa).
    pub p_rear_mpa: f64,
    /// Reference instrument: canopy tip height above the floor (mm), the true pose's.
    pub h_meas_mm: f64,
    /// Reference instrument: canopy pitch (deg, head-up positive), the true pose's.
    pub pitch_meas_deg: f64,
    /// True column group lengths (mm).
    pub s_true_mm: [f64; 2],
    /// Flow lengths (mm): what flow integration would give.
    pub s_flow_mm: [f64; 2],
    /// True group pressures (MPa).
    pub p_true_mpa: [f64; 2],
    /// Rigid-model height and pitch (mm, deg) from the true lengths.
    pub rigid: [f64; 2],
    /// Roof load (kN).
    pub roof_load_kn: f64,
    /// Load position from the tip (mm); NaN out of contact.
    pub load_from_tip_mm: f64,
    /// Valve commands.
    pub valves: ValveCommands,
    /// Pressure limits.
    pub limits: [Limit; 2],
    /// Frames of this support sent this period (of [`FRAMES_PER_SUPPORT`]).
    pub frames_sent: u8,
}

impl TruthRow {
    /// The CSV header matching [`TruthRow::write_csv`].
    pub const CSV_HEADER: &'static str = "t_s,support,s_front_mm,s_rear_mm,p_front_mpa,p_rear_mpa,h_meas_mm,\
pitch_meas_deg,s_front_true_mm,s_rear_true_mm,s_front_flow_mm,s_rear_flow_mm,p_front_true_mpa,p_rear_true_mpa,\
h_rigid_mm,pitch_rigid_deg,roof_load_kn,load_from_tip_mm,valve_front,valve_rear,limit_front,limit_rear,frames_sent";

    /// Writes the row as one CSV line (with newline).
    ///
    /// # Errors
    /// The writer's I/O error.
    pub fn write_csv(&self, out: &mut impl std::io::Write) -> std::io::Result<()> {
        writeln!(
            out,
            "{:.3},{},{:.3},{:.3},{:.2},{:.2},{:.6},{:.6},{:.6},{:.6},{:.6},{:.6},{:.4},{:.4},{:.6},{:.6},{:.3},{:.1},{},{},{},{},{}",
            self.t_s,
            self.support,
            self.s_front_mm,
            self.s_rear_mm,
            self.p_front_mpa,
            self.p_rear_mpa,
            self.h_meas_mm,
            self.pitch_meas_deg,
            self.s_true_mm[0],
            self.s_true_mm[1],
            self.s_flow_mm[0],
            self.s_flow_mm[1],
            self.p_true_mpa[0],
            self.p_true_mpa[1],
            self.rigid[0],
            self.rigid[1],
            self.roof_load_kn,
            self.load_from_tip_mm,
            self.valves.front.as_str(),
            self.valves.rear.as_str(),
            self.limits[0].as_str(),
            self.limits[1].as_str(),
            self.frames_sent,
        )
    }
}

/// Counters of a running twin.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct TwinStats {
    /// Frames produced.
    pub frames_sent: u64,
    /// Frames dropped on purpose (the scenario's drop probability).
    pub frames_dropped: u64,
    /// Equilibrium solves run.
    pub solves: u64,
    /// Physics steps in which a support's equilibrium was not found (it kept its last state).
    pub solve_failures: u64,
    /// Valve frames applied.
    pub valve_frames: u64,
    /// Valve-id frames rejected (bad shape or code).
    pub valve_frames_rejected: u64,
}

struct Sim {
    state: SupportState,
    noise: SplitMix64,
    drop: SplitMix64,
    truth: SplitMix64,
    /// Value each stuck length / pressure sensor reports once stuck.
    stuck_length: [Option<f64>; 4],
    stuck_pressure: [Option<f64>; 4],
    last: SensorReading,
    /// Roof height of the last solved equilibrium (the start of a continuation).
    last_roof_mm: Option<f64>,
    /// Inputs of the last solve, to skip solving an unchanged support.
    last_inputs: Option<([f64; 2], Option<f64>, ValveCommands)>,
}

/// N supports of a face.
pub struct Twin {
    scenario: Scenario,
    mech: Mechanics,
    map: FrameMap,
    sims: Vec<Sim>,
    events: Vec<Event>,
    next_event: usize,
    frame_index: u64,
    substeps: u32,
    stats: TwinStats,
}

impl Twin {
    /// Builds the twin of `scenario` on the support `geometry`, solving each support's initial
    /// equilibrium (flow lengths as given, valves holding).
    ///
    /// # Errors
    /// [`SimError`] for an invalid scenario or an initial state without equilibrium.
    pub fn new(scenario: Scenario, geometry: &Geometry) -> Result<Self, SimError> {
        scenario.validate()?;
        let mech = Mechanics::new(geometry, scenario.effects, scenario.solver)?;
        let mut builder = shieldpose_adapters::FrameMapBuilder::new();
        let map = shieldpose_adapters::layout::add_default_nodes(&mut builder, scenario.nodes())
            .and_then(|()| builder.build())
            .map_err(|_| SimError::InvalidParameter {
                name: "supports",
                value: f64::from(scenario.supports),
                why: "the default frame layout cannot hold these nodes",
            })?;
        // Validated: frame period and step are positive and finite.
        let substeps = (scenario.frame_period_s / scenario.max_step_s).ceil().clamp(1.0, 1e6) as u32;
        let mut events = scenario.events.clone();
        events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let mut twin = Twin {
            mech,
            map,
            sims: Vec::with_capacity(usize::from(scenario.supports)),
            events,
            next_event: 0,
            frame_index: 0,
            substeps,
            stats: TwinStats::default(),
            scenario,
        };
        twin.init_supports()?;
        Ok(twin)
    }

    fn init_supports(&mut self) -> Result<(), SimError> {
        let nodes: Vec<SupportId> = self.scenario.nodes().collect();
        for (k, node) in nodes.into_iter().enumerate() {
            let roof_height =
                self.scenario.roof.height_mm.map(|h| h + self.scenario.roof.step_per_support_mm * k as f64);
            let flow = self.scenario.initial_flow_mm;
            let roof = roof_height.map(|h| self.roof(h));
            let drives = flow.map(|f| ColumnDrive::Oil { flow_length_mm: f });
            let equilibrium = self.mech.solve(drives, roof.as_ref(), None)?;
            self.stats.solves += 1;
            let seed = self.scenario.seed;
            let stream = u64::from(node.get()) * 4;
            self.sims.push(Sim {
                state: SupportState {
                    node,
                    flow_mm: equilibrium.flow_length_mm,
                    valves: ValveCommands::default(),
                    roof_height_mm: roof_height,
                    roof_rate_mm_s: 0.0,
                    equilibrium,
                    limits: [Limit::None; 2],
                },
                noise: SplitMix64::stream(seed, stream),
                drop: SplitMix64::stream(seed, stream + 1),
                truth: SplitMix64::stream(seed, stream + 2),
                stuck_length: [None; 4],
                stuck_pressure: [None; 4],
                last: SensorReading::default(),
                last_roof_mm: roof_height,
                last_inputs: Some((flow, roof_height, ValveCommands::default())),
            });
            // Start from the solved state (flow as given, pressures within limits).
            let sim_index = self.sims.len() - 1;
            self.apply_limits(sim_index);
        }
        Ok(())
    }

    fn roof(&self, height_mm: f64) -> Roof {
        Roof {
            height_mm,
            stiffness_n_per_mm: self.scenario.roof.stiffness_n_per_mm,
            contact_length_mm: self.scenario.roof.contact_length_mm,
        }
    }

    /// The scenario being run.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The real support's mechanics (rigid geometry, effects, solver).
    pub fn mechanics(&self) -> &Mechanics {
        &self.mech
    }

    /// Time of the last sampled frame (s).
    pub fn time_s(&self) -> f64 {
        self.frame_index.saturating_sub(1) as f64 * self.scenario.frame_period_s
    }

    /// Unix timestamp (ns) of the next frame [`Twin::step_frame`] produces.
    pub fn next_frame_ns(&self) -> u64 {
        self.scenario.start_time_ns + (self.frame_index as f64 * self.scenario.frame_period_s * 1e9).round() as u64
    }

    /// `true` once the scenario's duration has been simulated.
    pub fn is_finished(&self) -> bool {
        self.frame_index as f64 * self.scenario.frame_period_s > self.scenario.duration_s + 1e-9
    }

    /// Counters.
    pub fn stats(&self) -> &TwinStats {
        &self.stats
    }

    /// The state of every support, in node order.
    pub fn supports(&self) -> impl Iterator<Item = &SupportState> {
        self.sims.iter().map(|s| &s.state)
    }

    /// The state of support `node`.
    pub fn support(&self, node: SupportId) -> Option<&SupportState> {
        self.sims.iter().map(|s| &s.state).find(|s| s.node == node)
    }

    /// Sets the valve of one group of one support (the control loop's in-process input).
    ///
    /// # Errors
    /// [`SimError::UnknownSupport`] for a node the twin does not simulate.
    pub fn set_valve(&mut self, node: SupportId, group: Group, command: ValveCommand) -> Result<(), SimError> {
        let sim = self.sims.iter_mut().find(|s| s.state.node == node).ok_or(SimError::UnknownSupport(node.get()))?;
        match group {
            Group::Front => sim.state.valves.front = command,
            Group::Rear => sim.state.valves.rear = command,
        }
        Ok(())
    }

    /// Sets both valves of a support.
    ///
    /// # Errors
    /// As [`Twin::set_valve`].
    pub fn set_valves(&mut self, node: SupportId, commands: ValveCommands) -> Result<(), SimError> {
        self.set_valve(node, Group::Front, commands.front)?;
        self.set_valve(node, Group::Rear, commands.rear)
    }

    /// Offers a received CAN frame: a valve command frame (0x480 + node, see [`crate::valve`])
    /// of a simulated support is applied and `true` returned; any other frame returns `false`.
    /// Malformed valve frames and frames for other nodes are counted and ignored.
    pub fn accept_frame(&mut self, frame: &CanFrame) -> bool {
        match decode_valve_frame(frame) {
            Ok((node, commands)) => {
                if self.set_valves(node, commands).is_ok() {
                    self.stats.valve_frames += 1;
                    true
                } else {
                    false
                }
            }
            Err(ValveFrameError::NotAValveFrame) => false,
            Err(_) => {
                self.stats.valve_frames_rejected += 1;
                false
            }
        }
    }

    /// Advances one frame period (not on the first call) and samples every support: pushes its
    /// (not dropped) frames to `frames` and, when given, one truth row per support to `truth`.
    /// After [`Twin::is_finished`] it does nothing.
    pub fn step_frame(&mut self, frames: &mut Vec<ReceivedFrame>, mut truth: Option<&mut Vec<TruthRow>>) {
        if self.is_finished() {
            return;
        }
        let period = self.scenario.frame_period_s;
        let t_frame = self.frame_index as f64 * period;
        if self.frame_index == 0 {
            self.apply_events(0.0);
        } else {
            let dt = period / f64::from(self.substeps);
            let t0 = t_frame - period;
            for k in 0..self.substeps {
                let t = t0 + dt * f64::from(k);
                self.apply_events(t);
                for i in 0..self.sims.len() {
                    self.physics_step(i, dt);
                }
            }
        }
        let base_ns = self.next_frame_ns();
        let count = self.sims.len() * FRAMES_PER_SUPPORT;
        let stagger_ns = ((period * 1e9) / (count as f64 + 1.0)).min(100_000.0) as u64;
        for i in 0..self.sims.len() {
            self.update_stuck(i, t_frame);
            let reading = self.sample(i);
            let node = self.sims[i].state.node;
            let mut sent = 0u8;
            for (j, base) in [FRONT_LENGTHS_ID_BASE, REAR_LENGTHS_ID_BASE, PRESSURES_ID_BASE].into_iter().enumerate() {
                let p = self.scenario.sensors.drop_probability;
                if p > 0.0 && self.sims[i].drop.chance(p) {
                    self.stats.frames_dropped += 1;
                    continue;
                }
                let id = node_frame_id(base, node);
                let value = |key: shieldpose_adapters::SignalKey| match key.quantity {
                    Quantity::ColumnLength(c) => Some(reading.length_mm[c.index()]),
                    Quantity::ColumnPressure(c) => Some(reading.pressure_mpa[c.index()]),
                    _ => None,
                };
                // Every value is clamped into its signal's range in `sample`, so encoding succeeds.
                if let Ok(frame) = self.map.encode_frame(id, value) {
                    let timestamp_ns = base_ns + stagger_ns * (i * FRAMES_PER_SUPPORT + j) as u64;
                    frames.push(ReceivedFrame { timestamp_ns, frame });
                    self.stats.frames_sent += 1;
                    sent += 1;
                }
            }
            if let Some(rows) = truth.as_deref_mut() {
                rows.push(self.truth_row(i, t_frame, &reading, sent));
            }
        }
        self.frame_index += 1;
    }

    fn apply_events(&mut self, t: f64) {
        while let Some(event) = self.events.get(self.next_event).copied() {
            if event.t_s > t + 1e-9 {
                break;
            }
            self.next_event += 1;
            for sim in &mut self.sims {
                if let Target::Support(node) = event.target
                    && node != sim.state.node
                {
                    continue;
                }
                let st = &mut sim.state;
                match event.action {
                    Action::Valves { front, rear } => {
                        st.valves.front = front.unwrap_or(st.valves.front);
                        st.valves.rear = rear.unwrap_or(st.valves.rear);
                    }
                    Action::RoofRate { mm_per_s } => st.roof_rate_mm_s = mm_per_s,
                    Action::RoofHeight { height_mm } => st.roof_height_mm = Some(height_mm),
                }
            }
        }
    }

    fn physics_step(&mut self, i: usize, dt: f64) {
        let h = self.scenario.hydraulics;
        let columns = *self.mech.rigid().columns();
        // One mm inside the stroke, where Eq. (17) stays finite.
        let (lo, hi) = (columns.min_length_mm + 1.0, columns.max_length_mm - 1.0);
        let sim = &mut self.sims[i];
        let st = &mut sim.state;
        if let Some(roof) = st.roof_height_mm.as_mut() {
            *roof -= st.roof_rate_mm_s * dt;
        }
        for (k, cmd) in [st.valves.front, st.valves.rear].into_iter().enumerate() {
            let rate = match cmd {
                ValveCommand::Hold => 0.0,
                ValveCommand::Raise => h.raise_rate_mm_s,
                ValveCommand::Lower => -h.lower_rate_mm_s,
            };
            if rate != 0.0 {
                st.flow_mm[k] = (st.flow_mm[k] + rate * dt).clamp(lo.min(st.flow_mm[k]), hi.max(st.flow_mm[k]));
            }
        }
        let inputs = (st.flow_mm, st.roof_height_mm, st.valves);
        if sim.last_inputs == Some(inputs) {
            return;
        }
        self.apply_limits(i);
        // Keyed on the state the solve left, not on its inputs: a capped group's flow length is
        // moved back to its equilibrium, so with the inputs as the key the next raise step can
        // land on the same flow again, skip the solve and leave the column above its cap (a
        // bit-exact repeat, which only the rounding of the solve used to prevent).
        let sim = &mut self.sims[i];
        let st = &sim.state;
        sim.last_inputs = Some((st.flow_mm, st.roof_height_mm, st.valves));
    }

    /// Solves support `i` at its flow lengths, capping pressures at the setting (raising) and
    /// yield pressures by re-solving capped groups at their limit force.
    fn apply_limits(&mut self, i: usize) {
        let h = self.scenario.hydraulics;
        let columns = *self.mech.rigid().columns();
        let roof = self.sims[i].state.roof_height_mm.map(|r| self.roof(r));
        let sim = &mut self.sims[i];
        let st = &mut sim.state;
        let cap = |cmd: ValveCommand| {
            if cmd == ValveCommand::Raise && h.setting_pressure_mpa < h.yield_pressure_mpa {
                (h.setting_pressure_mpa, Limit::Setting)
            } else {
                (h.yield_pressure_mpa, Limit::Yield)
            }
        };
        let caps = [cap(st.valves.front), cap(st.valves.rear)];
        let mut limits = [Limit::None; 2];
        let mut drives = st.flow_mm.map(|f| ColumnDrive::Oil { flow_length_mm: f });
        let mut result = None;
        // At most three passes: free, one group capped, both capped.
        for _ in 0..3 {
            self.stats.solves += 1;
            match solve_continued(&self.mech, drives, roof.as_ref(), &st.equilibrium, sim.last_roof_mm) {
                Ok(eq) => {
                    let mut again = false;
                    for k in 0..2 {
                        if limits[k] == Limit::None && eq.pressure_mpa[k] > caps[k].0 + 1e-9 {
                            limits[k] = caps[k].1;
                            drives[k] = ColumnDrive::Force { force_n: columns.group_force_n(caps[k].0) };
                            again = true;
                        }
                    }
                    result = Some(eq);
                    if !again {
                        break;
                    }
                }
                Err(e) => {
                    if std::env::var_os("SHIELDPOSE_SIM_DEBUG").is_some() {
                        eprintln!("solve failed: {e} drives {drives:?} roof {roof:?}");
                    }
                    result = None;
                    break;
                }
            }
        }
        match result {
            Some(eq) => {
                sim.last_roof_mm = st.roof_height_mm;
                st.flow_mm = eq.flow_length_mm;
                st.equilibrium = eq;
                st.limits = limits;
            }
            None => {
                self.stats.solve_failures += 1;
                // Keep the last equilibrium; the oil volume is what it was.
                st.flow_mm = st.equilibrium.flow_length_mm;
            }
        }
    }

    fn update_stuck(&mut self, i: usize, t: f64) {
        let sim = &mut self.sims[i];
        for s in &self.scenario.stuck {
            if s.support != sim.state.node || t + 1e-9 < s.from_s {
                continue;
            }
            let c = s.column.index();
            if sim.stuck_length[c].is_none() {
                sim.stuck_length[c] = Some(s.length_mm.unwrap_or(sim.last.length_mm[c]));
            }
            if s.pressure && sim.stuck_pressure[c].is_none() {
                sim.stuck_pressure[c] = Some(sim.last.pressure_mpa[c]);
            }
        }
    }

    fn sample(&mut self, i: usize) -> SensorReading {
        let sens = self.scenario.sensors;
        let sim = &mut self.sims[i];
        let eq = &sim.state.equilibrium;
        let mut reading = SensorReading::default();
        for column in Column::ALL {
            let c = column.index();
            let g = c / 2;
            let side = if c % 2 == 0 { 0.5 } else { -0.5 };
            let length = eq.length_mm[g] + side * sens.left_right_mm[g] + sens.length_noise_mm * sim.noise.normal();
            let pressure = eq.pressure_mpa[g] + sens.pressure_noise_mpa * sim.noise.normal();
            let length = sim.stuck_length[c].unwrap_or(length);
            let pressure = sim.stuck_pressure[c].unwrap_or(pressure);
            // Quantised and clamped as the frame carries them (um, 0.01 MPa).
            reading.length_mm[c] = ((length.clamp(0.0, 9_999.0) * 1000.0).round()) / 1000.0;
            reading.pressure_mpa[c] = ((pressure.clamp(0.0, 99.0) * 100.0).round()) / 100.0;
        }
        sim.last = reading;
        reading
    }

    fn truth_row(&mut self, i: usize, t: f64, r: &SensorReading, frames_sent: u8) -> TruthRow {
        let [sigma_h, sigma_p] = self.scenario.truth_noise;
        let rigid = {
            let eq = &self.sims[i].state.equilibrium;
            self.mech.rigid_pose(eq.length_mm[0], eq.length_mm[1])
        };
        let sim = &mut self.sims[i];
        let st = &sim.state;
        let eq = &st.equilibrium;
        let h_noise = if sigma_h > 0.0 { sigma_h * sim.truth.normal() } else { 0.0 };
        let p_noise = if sigma_p > 0.0 { sigma_p * sim.truth.normal() } else { 0.0 };
        TruthRow {
            t_s: t,
            support: st.node.get(),
            s_front_mm: 0.5 * (r.length_mm[0] + r.length_mm[1]),
            s_rear_mm: 0.5 * (r.length_mm[2] + r.length_mm[3]),
            p_front_mpa: 0.5 * (r.pressure_mpa[0] + r.pressure_mpa[1]),
            p_rear_mpa: 0.5 * (r.pressure_mpa[2] + r.pressure_mpa[3]),
            h_meas_mm: eq.pose.height_mm + h_noise,
            pitch_meas_deg: eq.pose.pitch_deg() + p_noise,
            s_true_mm: eq.length_mm,
            s_flow_mm: eq.flow_length_mm,
            p_true_mpa: eq.pressure_mpa,
            rigid: rigid.map_or([f64::NAN; 2], |p| [p.height_mm, p.pitch_deg()]),
            roof_load_kn: eq.roof_load_n / 1000.0,
            load_from_tip_mm: if eq.roof_load_n > 0.0 {
                eq.statics.load_from_tip_mm.unwrap_or(f64::NAN)
            } else {
                f64::NAN
            },
            valves: st.valves,
            limits: st.limits,
            frames_sent,
        }
    }
}

/// Solves from `prev` toward `drives` and `roof`; when Newton fails on the whole step (a link
/// force reversing across its pin clearance, first roof contact), walks there in 2, 4, then 8
/// equal sub-steps of the oil drives and the roof height, each started from the last.
fn solve_continued(
    mech: &Mechanics,
    drives: [ColumnDrive; 2],
    roof: Option<&Roof>,
    prev: &Equilibrium,
    prev_roof_mm: Option<f64>,
) -> Result<Equilibrium, SimError> {
    let first = mech.solve(drives, roof, Some(prev));
    if first.is_ok() {
        return first;
    }
    let mut last_err = first;
    for pieces in [2_u32, 4, 8] {
        let mut eq = *prev;
        let mut ok = true;
        for k in 1..=pieces {
            let w = f64::from(k) / f64::from(pieces);
            let mut d = drives;
            for (g, drive) in d.iter_mut().enumerate() {
                if let ColumnDrive::Oil { flow_length_mm } = drive {
                    let from = prev.flow_length_mm[g];
                    *flow_length_mm = from + (*flow_length_mm - from) * w;
                }
            }
            let r = roof.map(|r| {
                let from = prev_roof_mm.unwrap_or(r.height_mm);
                Roof { height_mm: from + (r.height_mm - from) * w, ..*r }
            });
            match mech.solve(d, r.as_ref(), Some(&eq)) {
                Ok(next) => eq = next,
                Err(e) => {
                    last_err = Err(e);
                    ok = false;
                    break;
                }
            }
        }
        if ok {
            return Ok(eq);
        }
    }
    last_err
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::NODE_1;
    use crate::valve::encode_valve_frame;

    fn valves(t: f64, c: ValveCommand) -> Event {
        Event { t_s: t, target: Target::All, action: Action::Valves { front: Some(c), rear: Some(c) } }
    }

    fn run_all(twin: &mut Twin) -> (Vec<ReceivedFrame>, Vec<TruthRow>) {
        let (mut frames, mut rows) = (Vec::new(), Vec::new());
        while !twin.is_finished() {
            twin.step_frame(&mut frames, Some(&mut rows));
        }
        (frames, rows)
    }

    /// Raised against the roof, the columns stop at the setting pressure; the roof converging
    /// drives them to the yield pressure, where they give way at constant pressure.
    #[test]
    fn setting_then_roof_weighting_to_yield() {
        let mut sc = Scenario::new([2094.0, 2088.0]);
        sc.roof.height_mm = Some(2480.0);
        sc.duration_s = 12.0;
        sc.frame_period_s = 0.5;
        sc.max_step_s = 0.5;
        sc.events = vec![
            valves(0.0, ValveCommand::Raise),
            valves(3.0, ValveCommand::Hold),
            Event { t_s: 4.0, target: Target::All, action: Action::RoofRate { mm_per_s: 2.0 } },
        ];
        let mut twin = Twin::new(sc, &Geometry::paper()).expect("twin");
        let (_, rows) = run_all(&mut twin);
        let at = |t: f64| rows.iter().find(|r| (r.t_s - t).abs() < 1e-9).expect("row");
        let set = at(3.0);
        assert_eq!(set.limits, [Limit::Setting; 2]);
        assert!((set.p_true_mpa[0] - 25.0).abs() < 1e-6 && (set.p_true_mpa[1] - 25.0).abs() < 1e-6);
        assert!(set.roof_load_kn > 3500.0);
        let held = at(3.5);
        assert_eq!(held.limits, [Limit::None; 2]);
        let end = rows.last().expect("rows");
        assert_eq!(end.limits, [Limit::Yield; 2]);
        assert!((end.p_true_mpa[0] - 31.29).abs() < 1e-6);
        // Yielding: the columns shorten with the roof, the pressure does not rise.
        let before = at(10.0);
        assert!(end.s_true_mm[0] < before.s_true_mm[0] - 2.0);
        assert_eq!(twin.stats().solve_failures, 0);
    }

    /// Lowering a set support: the pressure falls to the self-weight level and the canopy
    /// leaves the roof.
    #[test]
    fn lowering_releases_the_roof() {
        let mut sc = Scenario::new([2100.0, 2094.0]);
        sc.roof.height_mm = Some(2480.0);
        sc.duration_s = 6.0;
        sc.frame_period_s = 0.5;
        sc.max_step_s = 0.5;
        sc.events = vec![valves(0.0, ValveCommand::Raise), valves(2.0, ValveCommand::Lower)];
        let mut twin = Twin::new(sc, &Geometry::paper()).expect("twin");
        let (_, rows) = run_all(&mut twin);
        let set = rows.iter().find(|r| (r.t_s - 2.0).abs() < 1e-9).expect("row");
        assert!(set.p_true_mpa[0] > 20.0);
        let end = rows.last().expect("rows");
        assert!(end.p_true_mpa[0] < 1.0 && end.roof_load_kn < 1.0, "{end:?}");
        assert!(end.h_meas_mm < 2470.0);
    }

    /// Same seed, same frames; valve frames move the columns; dropped and stuck sensors behave.
    #[test]
    fn deterministic_with_faults_and_valve_frames() {
        let mut sc = Scenario::new([2000.0, 1995.0]);
        sc.supports = 2;
        sc.duration_s = 2.0;
        sc.effects = crate::mechanics::Effects::RIGID;
        sc.sensors.length_noise_mm = 0.1;
        sc.sensors.drop_probability = 0.2;
        sc.sensors.left_right_mm = [2.0, 0.0];
        let node2 = SupportId::new(2).expect("node");
        sc.stuck.push(crate::scenario::StuckSensor {
            support: node2,
            column: Column::FrontLeft,
            from_s: 0.5,
            length_mm: Some(1999.0),
            pressure: false,
        });
        let build = || Twin::new(sc.clone(), &Geometry::paper()).expect("twin");
        let (mut a, mut b) = (build(), build());
        let raise = ValveCommands { front: ValveCommand::Raise, rear: ValveCommand::Raise };
        for t in [&mut a, &mut b] {
            assert!(t.accept_frame(&encode_valve_frame(NODE_1, raise)));
            assert!(!t.accept_frame(&CanFrame::classic(CanId::standard(0x181).expect("id"), &[0; 8]).expect("frame")));
        }
        let (fa, ra) = run_all(&mut a);
        let (fb, rb) = run_all(&mut b);
        assert_eq!(fa, fb);
        // Rows hold NaN (no roof load position), so compare their CSV text.
        let csv = |rows: &[TruthRow]| {
            let mut out = Vec::new();
            rows.iter().for_each(|r| r.write_csv(&mut out).expect("write"));
            out
        };
        assert_eq!(csv(&ra), csv(&rb));
        let stats = a.stats();
        assert!(stats.frames_dropped > 0 && stats.frames_sent + stats.frames_dropped == 21 * 2 * 3);
        assert_eq!(stats.valve_frames, 1);
        // Support 1 rose at 20 mm/s for 2 s; support 2 held.
        let last1 = ra.iter().rev().find(|r| r.support == 1).expect("row");
        let last2 = ra.iter().rev().find(|r| r.support == 2).expect("row");
        assert!((last1.s_true_mm[0] - 2040.0).abs() < 1e-6, "{}", last1.s_true_mm[0]);
        assert!((last2.s_true_mm[0] - 2000.0).abs() < 1e-6);
        // Left/right offset and the stuck sensor show in the frames' values.
        let map = shieldpose_adapters::layout::default_map();
        let mut buf = shieldpose_adapters::SignalBuffer::new();
        let front2: Vec<f64> = fa
            .iter()
            .filter(|f| f.frame.id().number() == 0x182)
            .map(|f| map.decode(&f.frame, &mut buf).expect("decodes").signals[0].value().expect("in range"))
            .collect();
        assert!(front2.iter().rev().take(5).all(|v| (*v - 1999.0).abs() < 1e-9));
        assert!(ra.iter().all(|r| r.frames_sent <= 3));
        // Frame timestamps are simulated time, strictly ordered.
        assert!(fa.windows(2).all(|w| w[0].timestamp_ns < w[1].timestamp_ns));
    }

    #[test]
    fn truth_csv_has_the_diagnosis_columns() {
        let head: Vec<&str> = TruthRow::CSV_HEADER.split(',').collect();
        assert_eq!(
            &head[..8],
            ["t_s", "support", "s_front_mm", "s_rear_mm", "p_front_mpa", "p_rear_mpa", "h_meas_mm", "pitch_meas_deg"]
        );
        let mut twin = Twin::new(Scenario::new([2000.0, 1995.0]), &Geometry::paper()).expect("twin");
        let (mut frames, mut rows) = (Vec::new(), Vec::new());
        twin.step_frame(&mut frames, Some(&mut rows));
        let mut out = Vec::new();
        rows[0].write_csv(&mut out).expect("write");
        let line = String::from_utf8(out).expect("utf8");
        assert_eq!(line.trim_end().split(',').count(), head.len());
        assert!(line.starts_with("0.000,1,"));
    }

    #[test]
    fn unknown_support_is_an_error() {
        let mut twin = Twin::new(Scenario::new([2000.0, 1995.0]), &Geometry::paper()).expect("twin");
        let node9 = SupportId::new(9).expect("node");
        assert!(matches!(twin.set_valve(node9, Group::Front, ValveCommand::Raise), Err(SimError::UnknownSupport(9))));
        assert!(!twin.accept_frame(&encode_valve_frame(node9, ValveCommands::default())));
    }
}
