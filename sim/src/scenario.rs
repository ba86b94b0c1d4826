//! A twin scenario as plain, validated data: the supports, their hydraulics, roof, sensors and a
//! time table of events. `shieldpose_config::twin` fills it from a TOML file; tests build it in
//! code.

use shieldpose_adapters::{Column, SupportId};

use crate::SimError;
use crate::mechanics::{Effects, SolveOptions};
use crate::valve::ValveCommand;

/// Node 1, the default first support.
pub const NODE_1: SupportId = match SupportId::new(1) {
    Some(node) => node,
    // Evaluated at compile time: 1 is non-zero.
    None => panic!("node 1"),
};

/// The hydraulic circuit of every support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hydraulics {
    /// Flow-length rate while raising (mm/s of `L_f`: flow / A1).
    pub raise_rate_mm_s: f64,
    /// Flow-length rate while lowering (mm/s).
    pub lower_rate_mm_s: f64,
    /// Setting pressure (MPa): the pump pressure; raising stalls when the columns reach it.
    pub setting_pressure_mpa: f64,
    /// Yield pressure (MPa): the relief valve opens and the column gives way at this pressure
    /// (rated working resistance 5200 kN over four columns: 31.29 MPa).
    pub yield_pressure_mpa: f64,
}

impl Default for Hydraulics {
    fn default() -> Self {
        Self { raise_rate_mm_s: 20.0, lower_rate_mm_s: 30.0, setting_pressure_mpa: 25.0, yield_pressure_mpa: 31.29 }
    }
}

/// Roof above the face.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoofSpec {
    /// Roof height above the floor at the first support (mm); `None`: no roof in reach.
    pub height_mm: Option<f64>,
    /// Change of roof height from one support to the next (mm), for a face that is not level.
    pub step_per_support_mm: f64,
    /// Total roof contact stiffness over the canopy (N/mm).
    pub stiffness_n_per_mm: f64,
    /// Canopy top length in contact range from the tip (mm).
    pub contact_length_mm: f64,
}

impl Default for RoofSpec {
    fn default() -> Self {
        Self { height_mm: None, step_per_support_mm: 0.0, stiffness_n_per_mm: 2.0e6, contact_length_mm: 3900.0 }
    }
}

/// Sensor imperfections.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSpec {
    /// Column length noise, one standard deviation per column reading (mm).
    pub length_noise_mm: f64,
    /// Pressure noise, one standard deviation per column reading (MPa).
    pub pressure_noise_mpa: f64,
    /// Probability that a frame is lost (each frame independently).
    pub drop_probability: f64,
    /// Left minus right column length of the front and rear groups (mm): the left column reads
    /// `s + d/2`, the right `s - d/2` (a twisted canopy; the planar model sees the mean `s`).
    pub left_right_mm: [f64; 2],
}

/// A sensor that stops following its column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StuckSensor {
    /// The support (node).
    pub support: SupportId,
    /// The column.
    pub column: Column,
    /// From this time on (s).
    pub from_s: f64,
    /// The length it reports (mm); `None`: it freezes at its reading when it sticks.
    pub length_mm: Option<f64>,
    /// Whether the pressure transducer of that column sticks too.
    pub pressure: bool,
}

/// Which supports an event acts on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Target {
    /// Every support.
    All,
    /// One support.
    Support(SupportId),
}

/// What happens at an event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// New valve commands; `None` keeps the group's current one.
    Valves {
        /// Front group.
        front: Option<ValveCommand>,
        /// Rear group.
        rear: Option<ValveCommand>,
    },
    /// The roof starts to converge (descend) at this rate (mm/s; 0 stops it): roof weighting.
    RoofRate {
        /// Descent rate (mm/s, positive down).
        mm_per_s: f64,
    },
    /// The roof jumps to this height (mm), e.g. after the support advanced.
    RoofHeight {
        /// Height above the floor (mm).
        height_mm: f64,
    },
}

/// A timed event.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Event {
    /// Time (s from the start).
    pub t_s: f64,
    /// Supports affected.
    pub target: Target,
    /// What happens.
    pub action: Action,
}

/// A whole twin scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// Node number of the first support.
    pub first_node: SupportId,
    /// Number of supports (nodes `first_node ..`).
    pub supports: u8,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Period of the sensor frames and truth rows (s).
    pub frame_period_s: f64,
    /// Longest physics step (s); each frame period is split into equal steps no longer.
    pub max_step_s: f64,
    /// Seed of every random stream (noise, dropped frames).
    pub seed: u64,
    /// Unix time of t = 0 (ns), the frames' timestamps.
    pub start_time_ns: u64,
    /// The effects of the real supports.
    pub effects: Effects,
    /// Solver settings.
    pub solver: SolveOptions,
    /// Hydraulics.
    pub hydraulics: Hydraulics,
    /// Initial flow lengths of the front and rear groups (mm).
    pub initial_flow_mm: [f64; 2],
    /// Roof.
    pub roof: RoofSpec,
    /// Sensors.
    pub sensors: SensorSpec,
    /// Stuck sensors.
    pub stuck: Vec<StuckSensor>,
    /// Reference instrument noise for the truth log: height (mm) and pitch (deg) sigma.
    pub truth_noise: [f64; 2],
    /// Events, any order (applied in time order).
    pub events: Vec<Event>,
}

impl Scenario {
    /// A minimal scenario: one support at node 1, 10 s at 10 Hz, all effects, no roof.
    pub fn new(initial_flow_mm: [f64; 2]) -> Self {
        Self {
            first_node: NODE_1,
            supports: 1,
            duration_s: 10.0,
            frame_period_s: 0.1,
            max_step_s: 0.1,
            seed: 1,
            start_time_ns: 1_700_000_000_000_000_000,
            effects: Effects::all(),
            solver: SolveOptions::default(),
            hydraulics: Hydraulics::default(),
            initial_flow_mm,
            roof: RoofSpec::default(),
            sensors: SensorSpec::default(),
            stuck: Vec::new(),
            truth_noise: [0.0, 0.0],
            events: Vec::new(),
        }
    }

    /// Node ids of the supports.
    pub fn nodes(&self) -> impl Iterator<Item = SupportId> + '_ {
        (0..self.supports).filter_map(|k| SupportId::new(self.first_node.get().checked_add(k)?))
    }

    /// Checks every value; the twin calls it before it starts.
    ///
    /// # Errors
    /// [`SimError::InvalidParameter`] naming the value.
    pub fn validate(&self) -> Result<(), SimError> {
        let bad = |name, value, why| Err(SimError::InvalidParameter { name, value, why });
        if self.supports == 0 || u16::from(self.first_node.get()) + u16::from(self.supports) - 1 > 255 {
            return bad("supports", f64::from(self.supports), "must be 1 or more, with the last node at most 255");
        }
        let positive: [(&'static str, f64); 8] = [
            ("duration_s", self.duration_s),
            ("frame_period_s", self.frame_period_s),
            ("max_step_s", self.max_step_s),
            ("hydraulics.raise_rate_mm_s", self.hydraulics.raise_rate_mm_s),
            ("hydraulics.lower_rate_mm_s", self.hydraulics.lower_rate_mm_s),
            ("hydraulics.setting_pressure_mpa", self.hydraulics.setting_pressure_mpa),
            ("roof.stiffness_n_per_mm", self.roof.stiffness_n_per_mm),
            ("roof.contact_length_mm", self.roof.contact_length_mm),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, v, "must be positive and finite");
            }
        }
        if !(self.hydraulics.yield_pressure_mpa.is_finite()
            && self.hydraulics.yield_pressure_mpa >= self.hydraulics.setting_pressure_mpa)
        {
            return bad(
                "hydraulics.yield_pressure_mpa",
                self.hydraulics.yield_pressure_mpa,
                "must be finite and at least the setting pressure",
            );
        }
        let nonneg: [(&'static str, f64); 5] = [
            ("sensors.length_noise_mm", self.sensors.length_noise_mm),
            ("sensors.pressure_noise_mpa", self.sensors.pressure_noise_mpa),
            ("truth.height_sigma_mm", self.truth_noise[0]),
            ("truth.pitch_sigma_deg", self.truth_noise[1]),
            ("sensors.drop_probability", self.sensors.drop_probability),
        ];
        for (name, v) in nonneg {
            if !(v.is_finite() && v >= 0.0) {
                return bad(name, v, "must be zero or positive and finite");
            }
        }
        if self.sensors.drop_probability > 1.0 {
            return bad("sensors.drop_probability", self.sensors.drop_probability, "must lie in [0, 1]");
        }
        for (k, v) in self.initial_flow_mm.iter().enumerate() {
            if !v.is_finite() {
                return bad(["initial.front_mm", "initial.rear_mm"][k], *v, "must be finite");
            }
        }
        if let Some(h) = self.roof.height_mm
            && !h.is_finite()
        {
            return bad("roof.height_mm", h, "must be finite");
        }
        for e in &self.events {
            if !(e.t_s.is_finite() && e.t_s >= 0.0) {
                return bad("events.t_s", e.t_s, "must be zero or positive");
            }
            if let Target::Support(s) = e.target
                && !self.nodes().any(|n| n == s)
            {
                return bad("events.support", f64::from(s.get()), "is not one of the scenario's supports");
            }
        }
        for s in &self.stuck {
            if !self.nodes().any(|n| n == s.support) {
                return bad("stuck.support", f64::from(s.support.get()), "is not one of the scenario's supports");
            }
        }
        Ok(())
    }
}
