//! Where frames go: the [`Sink`] trait, for valve commands later.
//!
//! Implementations: [`crate::SocketCanSink`] (a CAN interface) and
//! [`crate::CandumpWriter`] (a `candump -l` log, for tests and dry runs).

use crate::Error;
use crate::frame::CanFrame;

/// A consumer of outgoing CAN frames.
pub trait Sink {
    /// Sends (or records) one frame. Must not block for long: a full
    /// transmit queue is an error the caller can retry, not a wait.
    fn send(&mut self, frame: &CanFrame) -> Result<(), Error>;

    /// Pushes out anything buffered (a no-op for unbuffered sinks).
    fn flush(&mut self) -> Result<(), Error> {
        Ok(())
    }
}

impl<S: Sink + ?Sized> Sink for Box<S> {
    fn send(&mut self, frame: &CanFrame) -> Result<(), Error> {
        (**self).send(frame)
    }

    fn flush(&mut self) -> Result<(), Error> {
        (**self).flush()
    }
}
