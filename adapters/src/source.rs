//! Where frames come from: the [`Source`] trait, and the [`Clock`] sources
//! use for timestamps and pacing.

use std::os::fd::RawFd;
use std::time::{SystemTime, UNIX_EPOCH};

use crate::Error;
use crate::frame::ReceivedFrame;

/// A producer of received CAN frames (SocketCAN, candump replay, a
/// simulator twin).
///
/// The daemon calls [`Self::poll`] once per cycle with a buffer allocated at
/// start-up; implementations must not block and must not allocate per
/// frame.
pub trait Source {
    /// Moves the frames that are ready now into the front of `out`, oldest
    /// first, and returns how many it wrote (0 when none is ready). Never
    /// blocks. Returns fewer than `out.len()` only when no more are ready;
    /// call again to drain a backlog larger than the buffer.
    ///
    /// Errors are for the source as a whole (interface gone, log unreadable);
    /// a bad individual frame or log line is counted, not returned.
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, Error>;

    /// A file descriptor that becomes readable when frames arrive, for a
    /// `WaitSet` (`FileDescriptorBased`) or `poll(2)`; `None` for sources
    /// that have none (replays are driven by the cycle timer).
    fn raw_fd(&self) -> Option<RawFd> {
        None
    }

    /// `true` once the source can deliver no more frames (a replay that
    /// reached the end of its log without looping). Live sources never end.
    fn is_finished(&self) -> bool {
        false
    }

    /// A short human-readable name for logs (`can0`, a log file name).
    fn name(&self) -> &str;
}

/// Time source for timestamps (nanoseconds since the unix epoch).
///
/// Replays read it to pace frames and to rebase their timestamps; tests pass
/// a manual clock to make pacing deterministic.
pub trait Clock {
    /// Now, in nanoseconds since the unix epoch (`CLOCK_REALTIME`).
    fn now_ns(&self) -> u64;
}

/// The system's real-time clock (`SystemTime::now`), the same clock as
/// kernel socket receive timestamps.
#[derive(Debug, Clone, Copy, Default)]
pub struct SystemClock;

impl Clock for SystemClock {
    fn now_ns(&self) -> u64 {
        // A clock before 1970 reads as 0; past the year 2554 it saturates.
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |since| u64::try_from(since.as_nanos()).unwrap_or(u64::MAX))
    }
}

impl<C: Clock + ?Sized> Clock for &C {
    fn now_ns(&self) -> u64 {
        (**self).now_ns()
    }
}

impl<S: Source + ?Sized> Source for Box<S> {
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, Error> {
        (**self).poll(out)
    }

    fn raw_fd(&self) -> Option<RawFd> {
        (**self).raw_fd()
    }

    fn is_finished(&self) -> bool {
        (**self).is_finished()
    }

    fn name(&self) -> &str {
        (**self).name()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn system_clock_is_after_2023() {
        assert!(SystemClock.now_ns() > 1_700_000_000_000_000_000);
    }
}
