//! The subscriber side of shieldpose: what the published attitudes are for.
//!
//! # Layout
//! - [`conn`]: shared iceoryx2 plumbing: loading the iceoryx2 config, waiting for the daemon's
//!   services (the tools start before or restart after the daemon and must wait, not exit).
//! - [`record`]: the log formats (CSV columns, JSON Lines), written into a reused buffer.
//! - [`logger`]: `shieldpose log`: a WaitSet-driven subscriber writing rotated files, counting
//!   lost samples from the cycle numbers, flushing on SIGTERM.
//! - [`rules`]: the alarm rule engine: pure, fed with samples and times, debounce and hysteresis.
//! - [`alarm`]: `shieldpose alarm`: the engine on the live services, publishing
//!   [`shieldpose_shm_types::AlarmRecord`]s and logging them through tracing.
//! - [`status`]: `shieldpose status`: the daemon's live view plus the active alarms.
#![deny(missing_docs)]

pub mod alarm;
pub mod conn;
pub mod logger;
pub mod record;
pub mod rules;
pub mod status;

pub use conn::SubscriberError;
