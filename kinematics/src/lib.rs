//! Planar kinematics, statics and column stiffness of a four-column top-coal-caving roof support,
//! after *Research on Attitude Analysis of Hydraulic Support Based on Column Length* (the paper;
//! `REFERENCE.md` keeps its checked values and misprints).
//!
//! The front and rear column lengths S1, S2 fix the whole attitude of the support: its height,
//! canopy pitch and the angle of every link (Eq. (2)-(6)); the inverse gives the column lengths
//! for a wanted height and pitch (Eq. (5), (7)).
//!
//! # Layout
//! - [`geometry`]: the support's parameters ([`GeometryParams`]), validated into a [`Geometry`]
//!   that pre-computes what the solvers need.
//! - [`forward`]: S1, S2 -> [`Pose`] (closed-form four-bar + 2-unknown Newton, warm or cold).
//! - [`inverse`]: height, pitch -> S1, S2 and the pose.
//! - [`jacobian`]: d(height, pitch)/d(S1, S2) and sensor-uncertainty propagation.
//! - [`statics`]: roof-load resultant, link and pin forces from the column forces, and back.
//! - [`column`](mod@column): cylinder areas, group force F = n p A1, stiffness k(L0) of Eq. (17)-(18).
//!
//! The crate is pure: no I/O, no clock, no logging and no allocation anywhere; without its
//! default `std` feature it is `no_std`.
//!
//! # Example
//! ```
//! use shieldpose_kinematics::{Geometry, Status, WarmStart};
//! let geometry = Geometry::paper();
//! let mut warm = WarmStart::default();
//! let sol = geometry.forward(2100.0, 2100.0, &mut warm);
//! assert_eq!(sol.status, Status::Converged);
//! let pose = sol.pose.unwrap();
//! assert!((pose.height_mm - 2467.1747).abs() < 1e-3); // Table 1 of the paper
//! let back = geometry.inverse(pose.height_mm, pose.pitch_rad).pose.unwrap();
//! assert!((back.front_mm - 2100.0).abs() < 1e-8);
//! ```
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod column;
mod fmath;
pub mod forward;
pub mod geometry;
pub mod inverse;
pub mod jacobian;
mod lanes;
pub mod statics;

pub use column::ColumnSpec;
pub use forward::{FORWARD_BATCH, PinPoints, Pose, Solution, Status, WarmStart};
pub use geometry::{Geometry, GeometryParams, MassParams, SolverParams};
pub use jacobian::{AttitudeSigma, propagate_sigma, propagate_sigma_batch};
pub use statics::{Imbalance, MIN_ROOF_LOAD_N, RoofLoad, Statics};

/// A point or vector in the support's plane (mm unless said otherwise).
pub type Vec2 = nalgebra::Vector2<f64>;
/// A 2x2 matrix (Jacobians).
pub type Matrix2 = nalgebra::Matrix2<f64>;
/// A 6x6 matrix (the statics' equilibrium system).
pub type Matrix6 = nalgebra::Matrix6<f64>;
/// A 6-vector.
pub type Vector6 = nalgebra::Vector6<f64>;

/// Why a set of [`GeometryParams`] was rejected by [`Geometry::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GeometryError {
    /// A length, modulus or tolerance that must be positive and finite is not.
    NotPositive {
        /// The parameter, by its configuration key.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A coordinate or offset is NaN or infinite.
    NotFinite {
        /// The parameter, by its configuration key.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A value outside its allowed range.
    OutOfRange {
        /// The parameter, by its configuration key.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The allowed range.
        why: &'static str,
    },
    /// An assembly branch sign other than +1 or -1.
    BadBranch {
        /// The parameter, by its configuration key.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// The base-link-shield four-bar cannot close at any rear-link angle with these lengths.
    FourBarNeverCloses,
    /// The mechanism does not assemble at mid-stroke on the configured branches.
    DoesNotAssemble {
        /// Front column length tried (mm).
        front_mm: f64,
        /// Rear column length tried (mm).
        rear_mm: f64,
    },
    /// The parameters contradict each other.
    Inconsistent {
        /// What contradicts what.
        what: &'static str,
    },
}

impl core::fmt::Display for GeometryError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            GeometryError::NotPositive { name, value } => {
                write!(f, "`{name}` must be a positive, finite number (got {value})")
            }
            GeometryError::NotFinite { name, value } => write!(f, "`{name}` must be finite (got {value})"),
            GeometryError::OutOfRange { name, value, why } => write!(f, "`{name}` = {value}: {why}"),
            GeometryError::BadBranch { name, value } => write!(f, "`{name}` must be +1 or -1 (got {value})"),
            GeometryError::FourBarNeverCloses => f.write_str(
                "the base-link-shield four-bar cannot close at any rear-link angle: check rear_link_mm, \
                 front_link_mm, shield_cd_mm and the link base pins A and B",
            ),
            GeometryError::DoesNotAssemble { front_mm, rear_mm } => write!(
                f,
                "the support does not assemble at mid-stroke (S1 = {front_mm} mm, S2 = {rear_mm} mm) on the \
                 configured branches: check the [assembly] signs and the canopy/shield lengths"
            ),
            GeometryError::Inconsistent { what } => write!(f, "inconsistent geometry: {what}"),
        }
    }
}

impl core::error::Error for GeometryError {}
