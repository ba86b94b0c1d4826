//! Optional real-time set-up (from `[realtime]`): lock memory, SCHED_FIFO, CPU affinity (and the
//! monotonic clock read the cycle and the stall witness share, [`monotonic_ns`]). Each
//! step that the process is not permitted to take is reported with a clear warning and skipped;
//! the daemon runs on without it.

use shieldpose_config::daemon::RealtimeConfig;
use tracing::{info, warn};

/// What the set-up achieved, for the start-up log and the status line.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RealtimeReport {
    /// Memory locked.
    pub locked: bool,
    /// SCHED_FIFO priority in effect.
    pub fifo_priority: Option<u8>,
    /// CPUs pinned to.
    pub cpus: Vec<usize>,
}

fn errno() -> std::io::Error {
    std::io::Error::last_os_error()
}

/// Applies `cfg` to the calling thread (the cycle thread) and the process.
pub fn apply(cfg: &RealtimeConfig) -> RealtimeReport {
    let mut report = RealtimeReport::default();
    if cfg.mlockall {
        // SAFETY: mlockall has no memory-safety preconditions.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc == 0 {
            report.locked = true;
            info!("memory locked (mlockall)");
        } else {
            warn!(
                "realtime.mlockall: not permitted ({}); running with pageable memory. Grant CAP_IPC_LOCK or raise LimitMEMLOCK",
                errno()
            );
        }
    }
    if !cfg.cpu_affinity.is_empty() {
        // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET only write inside it.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        for &cpu in &cfg.cpu_affinity {
            if cpu < libc::CPU_SETSIZE as usize {
                unsafe { libc::CPU_SET(cpu, &mut set) };
            }
        }
        // SAFETY: `set` is a valid cpu_set_t of the size passed.
        let rc = unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) };
        if rc == 0 {
            report.cpus = cfg.cpu_affinity.clone();
            info!(cpus = ?cfg.cpu_affinity, "pinned to CPUs");
        } else {
            warn!("realtime.cpu_affinity {:?}: not applied ({}); running unpinned", cfg.cpu_affinity, errno());
        }
    }
    if let Some(prio) = cfg.fifo_priority {
        let param = libc::sched_param { sched_priority: i32::from(prio) };
        // SAFETY: `param` is a valid sched_param; 0 is the calling thread.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc == 0 {
            report.fifo_priority = Some(prio);
            info!(priority = prio, "SCHED_FIFO");
        } else {
            warn!(
                "realtime.fifo_priority {prio}: SCHED_FIFO not permitted ({}); running with the default scheduler. \
                 Grant CAP_SYS_NICE or LimitRTPRIO",
                errno()
            );
        }
    }
    report
}

/// `CLOCK_MONOTONIC` in ns (the clock of [`std::time::Instant`] on Linux), read directly: the
/// cycle reads it twice per group of supports solved together and the stall witness at every
/// wake-up, and `Instant::elapsed` adds a checked `Timespec` subtraction and a `Duration` to
/// `u128` conversion to each read.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `clock_gettime` writes into the timespec it is given; CLOCK_MONOTONIC always exists
    // on Linux, so it cannot fail (and on failure `ts` stays zero: a bounded wrong time, no UB).
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}
