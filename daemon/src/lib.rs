//! `shieldposed`, the support-PC daemon: reads column length and pressure frames from SocketCAN
//! (or a candump replay), solves every support's attitude each cycle within a deadline, and
//! publishes one [`shieldpose_shm_types::FaceAttitude`] per cycle (plus
//! [`shieldpose_shm_types::DaemonStats`] once a second) over iceoryx2 shared memory, waking
//! subscribers through an event service.
//!
//! # Layout
//! - [`engine`]: the pure core: frames -> per-support inputs -> solved attitudes and flags.
//! - [`run`]: the cycle loop with the source, the iceoryx2 ports, timing and statistics.
//! - [`histogram`]: fixed-size latency histograms.
//! - [`rt`]: optional mlockall / SCHED_FIFO / CPU affinity, and the monotonic clock of the cycle.
//! - [`witness`]: the optional stall witness that tells platform stalls from overrunning work.
//! - [`notify`]: allocation-free systemd notification.
//! - [`view`]: the one-screen live view (a subscriber), for the demo and `shieldpose status`.
//! - [`demo`]: the built-in demo (shipped candump log and configuration).
//! - [`bench_feed`]: synthetic frame feeds of the benchmark and the cycle profile.
#![deny(missing_docs)]

pub mod bench_feed;
pub mod demo;
pub mod engine;
pub mod histogram;
pub mod notify;
pub mod rt;
pub mod run;
pub mod view;
pub mod witness;

pub use engine::Engine;
pub use run::{Daemon, DaemonError, RunLimits, RunSummary};
