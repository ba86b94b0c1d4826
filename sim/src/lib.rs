//! Digital twin of longwall roof supports (issue 4, part 5).
#![deny(missing_docs)]

pub mod mechanics;
pub mod rng;
pub mod scenario;
pub mod source;
pub mod twin;
pub mod valve;

pub use mechanics::{ClearanceParams, ColumnDrive, Effects, ElasticParams, Equilibrium, Mechanics, Roof, SolveOptions};
pub use scenario::{Action, Event, Hydraulics, RoofSpec, Scenario, SensorSpec, StuckSensor, Target};
pub use source::{NoClock, RunSummary, TruthWriter, TwinPace, TwinSource, run};
pub use twin::{Limit, SensorReading, SupportState, TruthRow, Twin, TwinStats};
pub use valve::{Group, ValveCommand, ValveCommands, decode_valve_frame, encode_valve_frame, valve_frame_id};

/// Everything that can fail in the twin.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A parameter is out of its range.
    #[error("`{name}` = {value}: {why}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What is allowed.
        why: &'static str,
    },
    /// A deformed geometry was rejected by the kinematics.
    #[error("deformed geometry rejected: {0}")]
    Geometry(shieldpose_kinematics::GeometryError),
    /// A valve command or query named a support the twin does not simulate.
    #[error("support {0} is not simulated by this twin")]
    UnknownSupport(u8),
    /// The quasi-static equilibrium was not found.
    #[error("no equilibrium after {iterations} iterations (residual {residual_mm} mm): {reason}")]
    NoEquilibrium {
        /// Newton iterations done.
        iterations: u32,
        /// Residual left (mm-equivalent).
        residual_mm: f64,
        /// Why it stopped.
        reason: &'static str,
    },
}
