//! Digital twin of longwall roof supports (issue 4, part 5): N supports whose columns move
//! under valve commands, set against a roof that may converge, sending their column length and
//! pressure frames in the default CAN layout, with a truth log of the real pose.
//!
//! The real support differs from the rigid model of the paper (*Research on Attitude Analysis
//! of Hydraulic Support Based on Column Length*) by its three effects: column oil compression
//! (Eq. (17)-(18)), pin clearance (Table 4) and elastic deformation (Sec. 3), each switchable
//! ([`Effects`]), solved as one nonlinear quasi-static equilibrium ([`mechanics`]).
//!
//! # Layout
//! - [`mechanics`]: the equilibrium of one support ([`Mechanics::solve`]) and the effects.
//! - [`scenario`]: a scenario as plain data ([`Scenario`]); `shieldpose_config::twin` reads TOML.
//! - [`twin`]: [`Twin`], time stepping, hydraulics (raise/lower/hold, setting and yield
//!   pressures), sensors (noise, drops, stuck, left/right), frames and [`TruthRow`]s.
//! - [`valve`]: [`ValveCommand`] and the proposed valve frame 0x480 + node.
//! - [`source`]: [`TwinSource`] (an adapters `Source` for in-process host tests), [`run`] and
//!   the truth CSV writer.
//! - [`rng`]: the seeded generator behind every random choice.
//!
//! # Example
//! ```
//! use shieldpose_kinematics::Geometry;
//! use shieldpose_sim::{Action, Event, Scenario, Target, Twin, ValveCommand};
//!
//! let mut scenario = Scenario::new([2050.0, 2045.0]); // flow lengths (mm)
//! scenario.roof.height_mm = Some(2480.0);
//! scenario.duration_s = 4.0;
//! scenario.frame_period_s = 0.5;
//! scenario.max_step_s = 0.5;
//! let raise = Some(ValveCommand::Raise);
//! scenario.events.push(Event { t_s: 0.0, target: Target::All, action: Action::Valves { front: raise, rear: raise } });
//! let mut twin = Twin::new(scenario, &Geometry::paper())?;
//! let (mut frames, mut truth) = (Vec::new(), Vec::new());
//! while !twin.is_finished() {
//!     twin.step_frame(&mut frames, Some(&mut truth));
//! }
//! let last = truth.last().unwrap();
//! assert!((last.p_true_mpa[0] - 25.0).abs() < 1e-6); // set at the setting pressure
//! assert_eq!(frames.len(), 9 * 3); // 9 periods, 3 frames each
//! # Ok::<(), shieldpose_sim::SimError>(())
//! ```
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
