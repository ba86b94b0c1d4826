//! `shieldpose control`: the column control loop of shieldpose (issue 4, part 3).
//!
//! Targets (height, pitch) per support come from the control config and, at run time, from the
//! target service (`shieldpose target`). Each control cycle the loop takes the newest attitude
//! the daemon published, turns each target into compression-compensated set lengths of the front
//! and rear column groups, and commands each group raise, lower or hold with a deadband, rate
//! limits and interlocks. The commands are published on the valve service and sent as valve
//! frames `0x480 + n` through an adapters [`shieldpose_adapters::Sink`].
//!
//! # Layout
//! - [`controller`]: the pure control law ([`Controller`]): no I/O, no clock, no allocation in
//!   the cycle; the closed-loop tests drive it through [`ControlLoop`].
//! - [`run`]: [`ControlLoop`], the iceoryx2 ports (attitude, alarm, target in; valve out), the
//!   sink, the cycle with its own deadline, and [`run::run`] for the binary.
#![deny(missing_docs)]

pub mod controller;
pub mod run;

pub use controller::{Controller, TargetError};
pub use run::{ControlError, ControlLoop, ControlSummary, TargetDelivery, publish_target, valve_frame};
