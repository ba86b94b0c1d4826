//! `shieldpose bridge`: carries one support PC's attitudes, alarms and daemon statistics from its
//! local iceoryx2 services to the surface over Zenoh, and the surface's control targets back to
//! the local control loop.
//!
//! - [`keys`]: key expressions `shieldpose/<face>/<pc>/<stream>`.
//! - [`wire`]: the versioned encoding (a layout change is detected, never misread).
//! - [`zconf`]: Zenoh configuration and the router's access control.
//! - [`run`]: the bridge loop.
#![deny(missing_docs)]

pub mod keys;
pub mod run;
pub mod wire;
pub mod zconf;
