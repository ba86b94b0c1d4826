//! A stall witness: tells a deadline miss the daemon's own work caused from one the platform
//! caused (interrupt and softirq storms, a non-preemptible kernel section, SMIs, a hypervisor
//! that took the virtual CPU away).
//!
//! A thread on the cycle thread's CPU, one SCHED_FIFO priority above it, sleeps to absolute
//! deadlines every `period` and adds up how late it wakes, counting only wake-ups later than one
//! whole period. Above the cycle thread it preempts the daemon's work the moment its timer fires;
//! if it wakes a period or more late, nothing on that CPU at its priority or below could run
//! either, so that time was the platform's. The cycle reads the running total before and after its
//! work: a cycle over its deadline whose work minus the witnessed stall is within the deadline
//! missed it because of the platform, and is counted apart (it is still a miss).
//!
//! The witness only sees its own CPU: it needs the cycle thread pinned to one CPU
//! (`realtime.cpu_affinity = [n]`) or a one-CPU system, and SCHED_FIFO below 99. Caveat: on a
//! kernel without full preemption, a long system call of the daemon itself also delays the
//! witness (it preempts user code at once, kernel code at the next preemption point); the
//! daemon's system calls are short (a `recvmmsg` of at most 32 frames), far below a period.

use crate::rt::monotonic_ns;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// Why the witness could not start.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WitnessError {
    /// The cycle thread is not SCHED_FIFO, or already at 99: the witness cannot sit above it.
    #[error(
        "the stall witness needs realtime.fifo_priority in 1..=98 in effect (it runs one priority above the cycle)"
    )]
    NoPriority,
    /// More than one CPU and the daemon not pinned to exactly one.
    #[error(
        "the stall witness needs the daemon pinned to one CPU (realtime.cpu_affinity = [n]) on a system with {0} CPUs: \
         it only sees stalls of the CPU it runs on"
    )]
    NotPinned(usize),
    /// The thread could not take its priority or CPU.
    #[error("the stall witness thread could not be set up: {0}")]
    Setup(String),
}

struct Shared {
    stalled_ns: AtomicU64,
    stalls: AtomicU64,
    stop: AtomicBool,
}

/// The running witness thread; stops and joins on drop.
pub struct StallWitness {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    period: Duration,
}

fn sleep_until_ns(at: u64) {
    let ts = libc::timespec { tv_sec: (at / 1_000_000_000) as libc::time_t, tv_nsec: (at % 1_000_000_000) as _ };
    // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME. An EINTR
    // return only makes this wake-up early, which the loop handles like any other.
    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, core::ptr::null_mut()) };
}

fn online_cpus() -> usize {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_NPROCESSORS_ONLN) };
    usize::try_from(n).unwrap_or(1).max(1)
}

impl StallWitness {
    /// Starts the witness for a cycle thread at SCHED_FIFO `cycle_priority` pinned to `cpus`
    /// (what [`crate::rt::apply`] achieved), waking every `period`.
    pub fn start(period: Duration, cycle_priority: Option<u8>, cpus: &[usize]) -> Result<Self, WitnessError> {
        let priority = match cycle_priority {
            Some(p) if (1..=98).contains(&p) => p + 1,
            _ => return Err(WitnessError::NoPriority),
        };
        let cpu = match (cpus, online_cpus()) {
            ([cpu], _) => Some(*cpu),
            (_, 1) => None,
            (_, online) => return Err(WitnessError::NotPinned(online)),
        };
        Self::spawn(period, Some(priority), cpu)
    }

    /// Starts the witness thread at SCHED_FIFO `priority` (or the default scheduler) on `cpu`
    /// (or wherever it runs).
    pub fn spawn(period: Duration, priority: Option<u8>, cpu: Option<usize>) -> Result<Self, WitnessError> {
        let shared =
            Arc::new(Shared { stalled_ns: AtomicU64::new(0), stalls: AtomicU64::new(0), stop: AtomicBool::new(false) });
        let (ready_tx, ready_rx) = std::sync::mpsc::channel::<Result<(), String>>();
        let period_ns = period.as_nanos().max(1) as u64;
        let inner = shared.clone();
        let thread = std::thread::Builder::new()
            .name("stall-witness".into())
            .spawn(move || {
                if let Err(e) = set_up_thread(priority, cpu) {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
                let _ = ready_tx.send(Ok(()));
                let mut next = monotonic_ns() + period_ns;
                while !inner.stop.load(Ordering::Relaxed) {
                    sleep_until_ns(next);
                    let now = monotonic_ns();
                    let late = now.saturating_sub(next);
                    if late > period_ns {
                        inner.stalled_ns.fetch_add(late, Ordering::Release);
                        inner.stalls.fetch_add(1, Ordering::Relaxed);
                    }
                    next += period_ns;
                    if next <= now {
                        next = now + period_ns;
                    }
                }
            })
            .map_err(|e| WitnessError::Setup(e.to_string()))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Self { shared, thread: Some(thread), period }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(WitnessError::Setup(e))
            }
            Err(_) => Err(WitnessError::Setup("the thread ended during set-up".into())),
        }
    }

    /// Nanoseconds the witness was held off beyond a period, summed since start. Monotonic; the
    /// difference over a cycle is the platform's share of that cycle's wall time (to within a
    /// period).
    pub fn stalled_ns(&self) -> u64 {
        self.shared.stalled_ns.load(Ordering::Acquire)
    }

    /// Wake-ups more than a period late, since start.
    pub fn stalls(&self) -> u64 {
        self.shared.stalls.load(Ordering::Relaxed)
    }

    /// The wake-up period.
    pub fn period(&self) -> Duration {
        self.period
    }
}

fn set_up_thread(priority: Option<u8>, cpu: Option<usize>) -> Result<(), String> {
    if let Some(cpu) = cpu {
        // SAFETY: cpu_set_t is plain data; CPU_ZERO/CPU_SET only write inside it.
        let mut set: libc::cpu_set_t = unsafe { std::mem::zeroed() };
        if cpu >= libc::CPU_SETSIZE as usize {
            return Err(format!("CPU {cpu} is beyond CPU_SETSIZE"));
        }
        unsafe { libc::CPU_SET(cpu, &mut set) };
        // SAFETY: `set` is a valid cpu_set_t of the size passed; 0 is the calling thread.
        if unsafe { libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) } != 0 {
            return Err(format!("pinning to CPU {cpu}: {}", std::io::Error::last_os_error()));
        }
    }
    if let Some(prio) = priority {
        let param = libc::sched_param { sched_priority: i32::from(prio) };
        // SAFETY: `param` is a valid sched_param; 0 is the calling thread.
        if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
            return Err(format!("SCHED_FIFO {prio}: {}", std::io::Error::last_os_error()));
        }
    }
    Ok(())
}

impl Drop for StallWitness {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Instant;

    /// Stops the whole process (SIGSTOP from a shell, SIGCONT after `ms`), as a hypervisor that
    /// takes the CPU away would: the witness must account for about that long.
    fn stop_process_for(ms: u64) {
        let pid = std::process::id();
        let status = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!("kill -STOP {pid}; sleep {}; kill -CONT {pid}", ms as f64 / 1000.0))
            .status()
            .expect("sh runs");
        assert!(status.success());
    }

    #[test]
    fn a_stopped_process_is_witnessed_as_a_stall_and_quiet_time_is_not() {
        let w = StallWitness::spawn(Duration::from_millis(1), None, None).expect("an unprivileged witness starts");
        std::thread::sleep(Duration::from_millis(200));
        let quiet = w.stalled_ns();
        let before = w.stalled_ns();
        let t0 = Instant::now();
        stop_process_for(300);
        // The witness records the stall when it next runs; give it a few periods.
        std::thread::sleep(Duration::from_millis(20));
        let stalled = w.stalled_ns() - before;
        let wall = t0.elapsed();
        // At least the stop minus the sleep's own granularity, at most the wall time it spanned.
        assert!(stalled >= 250_000_000, "witnessed {stalled} ns of a 300 ms stop");
        assert!(stalled <= wall.as_nanos() as u64, "witnessed {stalled} ns in {wall:?}");
        // 200 ms of ordinary sleeping on an idle machine: no stall of its size (a loaded test
        // machine may hold a thread off a few ms, never most of that time).
        assert!(quiet < 100_000_000, "{quiet} ns witnessed while nothing stopped the process");
        assert!(w.stalls() >= 1);
    }

    #[test]
    fn start_refuses_what_it_cannot_witness() {
        assert_eq!(StallWitness::start(Duration::from_millis(1), None, &[]).err(), Some(WitnessError::NoPriority));
        assert_eq!(StallWitness::start(Duration::from_millis(1), Some(99), &[0]).err(), Some(WitnessError::NoPriority));
        if online_cpus() > 1 {
            let e = StallWitness::start(Duration::from_millis(1), Some(50), &[0, 1]).err().unwrap();
            assert_eq!(e, WitnessError::NotPinned(online_cpus()));
            assert!(e.to_string().contains("cpu_affinity"), "{e}");
        }
    }
}
