//! SocketCAN input and output on the `socketcan` crate (4.0).
//!
//! [`SocketCanSource`] opens a raw CAN socket on an interface by name,
//! non-blocking, with error frames enabled (the kernel sends none unless
//! asked) and kernel receive timestamps (`SO_TIMESTAMPNS`, read atomically
//! with the frame through `recvmsg`; this needs none of the
//! `socketcan::timestamp::SOF_*` flags, which 4.0 moved out of the crate
//! root). Opening fails with [`Error::InterfaceMissing`] (ENODEV: no such
//! interface, or a kernel without CAN) or [`Error::NoCanSupport`]
//! (EAFNOSUPPORT), both [`Error::is_retryable`], so the daemon can retry
//! with back-off until `can0` appears.

use std::io;
use std::os::fd::{AsRawFd, RawFd};
use std::time::UNIX_EPOCH;

use socketcan::id::FdFlags;
use socketcan::{
    CanAnyFrame, CanDataFrame, CanFdFrame, CanFdSocket, CanRemoteFrame, CanSocket, EmbeddedFrame, ExtendedId, Frame,
    Id, Socket, SocketOptions, StandardId,
};

use crate::Error;
use crate::frame::{CanFrame, CanId, FD_FLAG_BRS, FD_FLAG_ESI, FrameKind, ReceivedFrame};
use crate::sink::Sink;
use crate::source::{Clock, Source, SystemClock};

/// Options of a [`SocketCanSource`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SocketCanOptions {
    /// Open a CAN FD socket (receives classic and FD frames; the interface
    /// needs MTU 72). Otherwise a classic socket, which never sees FD frames.
    pub fd: bool,
    /// Ask the kernel for error frames (bus errors, controller state
    /// changes) so they can be counted. On by default.
    pub error_frames: bool,
    /// Stamp frames with the kernel's receive time (`SO_TIMESTAMPNS`);
    /// otherwise with the time they were read. On by default.
    pub kernel_timestamps: bool,
}

impl Default for SocketCanOptions {
    fn default() -> Self {
        Self { fd: false, error_frames: true, kernel_timestamps: true }
    }
}

/// Counters of a [`SocketCanSource`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct SocketCanStats {
    /// Frames read (error frames included).
    pub frames: u64,
    /// Error frames among them.
    pub error_frames: u64,
    /// Frames that arrived without a kernel timestamp and were stamped with
    /// the read time instead.
    pub missing_timestamps: u64,
}

enum RawSocket {
    Classic(CanSocket),
    Fd(CanFdSocket),
}

impl RawSocket {
    fn as_raw_fd(&self) -> RawFd {
        match self {
            Self::Classic(socket) => socket.as_raw_fd(),
            Self::Fd(socket) => socket.as_raw_fd(),
        }
    }
}

/// Maps an OS error of `operation` on `interface` to the crate error,
/// singling out the conditions worth retrying.
fn classify(interface: &str, operation: &'static str, source: io::Error) -> Error {
    let interface = interface.to_owned();
    match source.raw_os_error() {
        Some(libc::ENODEV | libc::ENXIO) => Error::InterfaceMissing { interface, source },
        Some(libc::EAFNOSUPPORT | libc::EPROTONOSUPPORT) => Error::NoCanSupport { interface, source },
        Some(libc::ENETDOWN) => Error::InterfaceDown { interface, source },
        _ => Error::Socket { interface, operation, source },
    }
}

fn open_socket(interface: &str, options: &SocketCanOptions) -> Result<RawSocket, Error> {
    let socket = if options.fd {
        RawSocket::Fd(CanFdSocket::open(interface).map_err(|e| classify(interface, "open", e))?)
    } else {
        RawSocket::Classic(CanSocket::open(interface).map_err(|e| classify(interface, "open", e))?)
    };
    let configure = |result: io::Result<()>, operation| result.map_err(|error| classify(interface, operation, error));
    match &socket {
        RawSocket::Classic(raw) => {
            configure(raw.set_nonblocking(true), "set_nonblocking")?;
            if options.error_frames {
                configure(raw.set_error_filter_accept_all(), "enable error frames")?;
            }
            if options.kernel_timestamps {
                configure(raw.set_recv_timestamp(true), "enable SO_TIMESTAMPNS")?;
            }
        }
        RawSocket::Fd(raw) => {
            configure(raw.set_nonblocking(true), "set_nonblocking")?;
            if options.error_frames {
                configure(raw.set_error_filter_accept_all(), "enable error frames")?;
            }
            if options.kernel_timestamps {
                configure(raw.set_recv_timestamp(true), "enable SO_TIMESTAMPNS")?;
            }
        }
    }
    Ok(socket)
}

/// Our frame from a socketcan one (`None` for a frame it cannot be, which
/// the kernel does not produce).
fn from_socketcan(frame: &CanAnyFrame) -> Option<CanFrame> {
    let id = CanId::from_canid_t(frame.id_word());
    match frame {
        CanAnyFrame::Normal(data) => CanFrame::classic(id, data.data()),
        CanAnyFrame::Remote(remote) => CanFrame::remote(id, u8::try_from(remote.dlc()).ok()?),
        CanAnyFrame::Error(error) => CanFrame::error(error.error_bits(), error.data()),
        CanAnyFrame::Fd(fd) => CanFrame::fd(id, fd.data(), fd.flags().bits() & (FD_FLAG_BRS | FD_FLAG_ESI)),
    }
}

fn to_embedded_id(id: CanId) -> Option<Id> {
    if id.is_extended() {
        ExtendedId::new(id.number()).map(Id::Extended)
    } else {
        u16::try_from(id.number()).ok().and_then(StandardId::new).map(Id::Standard)
    }
}

/// Live frames from a SocketCAN interface.
pub struct SocketCanSource<C = SystemClock> {
    socket: RawSocket,
    interface: String,
    options: SocketCanOptions,
    clock: C,
    stats: SocketCanStats,
}

impl SocketCanSource<SystemClock> {
    /// Opens `interface` (e.g. `can0`, `vcan0`).
    pub fn open(interface: &str, options: SocketCanOptions) -> Result<Self, Error> {
        Self::open_with_clock(interface, options, SystemClock)
    }
}

impl<C: Clock> SocketCanSource<C> {
    /// As [`SocketCanSource::open`], with `clock` stamping frames that
    /// carry no kernel timestamp.
    pub fn open_with_clock(interface: &str, options: SocketCanOptions, clock: C) -> Result<Self, Error> {
        Ok(Self {
            socket: open_socket(interface, &options)?,
            interface: interface.to_owned(),
            options,
            clock,
            stats: SocketCanStats::default(),
        })
    }

    /// The counters so far.
    pub fn stats(&self) -> &SocketCanStats {
        &self.stats
    }

    /// Reads one frame and its kernel timestamp (if any).
    fn read_one(&self) -> io::Result<(CanAnyFrame, Option<std::time::SystemTime>)> {
        match (&self.socket, self.options.kernel_timestamps) {
            (RawSocket::Classic(socket), true) => {
                socket.read_frame_with_timestamps().map(|(frame, stamps)| (CanAnyFrame::from(frame), stamps.socket))
            }
            (RawSocket::Classic(socket), false) => socket.read_frame().map(|frame| (CanAnyFrame::from(frame), None)),
            (RawSocket::Fd(socket), true) => {
                socket.read_frame_with_timestamps().map(|(frame, stamps)| (frame, stamps.socket))
            }
            (RawSocket::Fd(socket), false) => socket.read_frame().map(|frame| (frame, None)),
        }
    }
}

impl<C: Clock> Source for SocketCanSource<C> {
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, Error> {
        let mut count = 0;
        while count < out.len() {
            let (raw, stamp) = match self.read_one() {
                Ok(read) => read,
                Err(error) if error.kind() == io::ErrorKind::WouldBlock => break,
                Err(error) if error.kind() == io::ErrorKind::Interrupted => continue,
                Err(error) => return Err(classify(&self.interface, "read", error)),
            };
            let Some(frame) = from_socketcan(&raw) else {
                continue;
            };
            let timestamp_ns = match stamp.and_then(|at| at.duration_since(UNIX_EPOCH).ok()) {
                Some(since) => u64::try_from(since.as_nanos()).unwrap_or(u64::MAX),
                None => {
                    if self.options.kernel_timestamps {
                        self.stats.missing_timestamps += 1;
                    }
                    self.clock.now_ns()
                }
            };
            self.stats.frames += 1;
            if frame.kind() == FrameKind::Error {
                self.stats.error_frames += 1;
            }
            out[count] = ReceivedFrame { timestamp_ns, frame };
            count += 1;
        }
        Ok(count)
    }

    fn raw_fd(&self) -> Option<RawFd> {
        Some(self.socket.as_raw_fd())
    }

    fn name(&self) -> &str {
        &self.interface
    }
}

/// Sends frames to a SocketCAN interface (for valve commands). The socket
/// is non-blocking: a full transmit queue is an error, not a stall.
pub struct SocketCanSink {
    socket: RawSocket,
    interface: String,
}

impl SocketCanSink {
    /// Opens `interface` for sending; `fd` for a CAN FD socket.
    pub fn open(interface: &str, fd: bool) -> Result<Self, Error> {
        let options = SocketCanOptions { fd, error_frames: false, kernel_timestamps: false };
        Ok(Self { socket: open_socket(interface, &options)?, interface: interface.to_owned() })
    }

    fn not_sendable(&self, frame: &CanFrame, reason: &'static str) -> Error {
        Error::FrameNotSendable { id: frame.id(), target: self.interface.clone(), reason }
    }
}

impl Sink for SocketCanSink {
    fn send(&mut self, frame: &CanFrame) -> Result<(), Error> {
        let id = to_embedded_id(frame.id()).ok_or_else(|| self.not_sendable(frame, "invalid id"))?;
        let invalid = || self.not_sendable(frame, "the frame's length is invalid for its type");
        let result = match (frame.kind(), &self.socket) {
            (FrameKind::Error, _) => {
                return Err(self.not_sendable(frame, "error frames are generated by the controller"));
            }
            (FrameKind::Fd, RawSocket::Classic(_)) => {
                return Err(self.not_sendable(frame, "a classic socket cannot send CAN FD frames"));
            }
            (FrameKind::Classic, RawSocket::Classic(socket)) => {
                socket.write_frame(&CanDataFrame::new(id, frame.data()).ok_or_else(invalid)?)
            }
            (FrameKind::Remote, RawSocket::Classic(socket)) => {
                socket.write_frame(&CanRemoteFrame::new_remote(id, frame.len()).ok_or_else(invalid)?)
            }
            (FrameKind::Classic, RawSocket::Fd(socket)) => {
                socket.write_frame(&CanDataFrame::new(id, frame.data()).ok_or_else(invalid)?)
            }
            (FrameKind::Remote, RawSocket::Fd(socket)) => {
                socket.write_frame(&CanRemoteFrame::new_remote(id, frame.len()).ok_or_else(invalid)?)
            }
            (FrameKind::Fd, RawSocket::Fd(socket)) => {
                let flags = FdFlags::from_bits_truncate(frame.fd_flags());
                socket.write_frame(&CanFdFrame::with_flags(id, frame.data(), flags).ok_or_else(invalid)?)
            }
        };
        result.map_err(|source| match classify(&self.interface, "write", source) {
            Error::Socket { interface, source, .. } => Error::SinkWrite { target: interface, source },
            retryable => retryable,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_missing_interface_is_a_retryable_enodev_naming_it() {
        let error = SocketCanSource::open("spnocan9", SocketCanOptions::default())
            .err()
            .expect("no interface of that name exists");
        assert!(matches!(&error, Error::InterfaceMissing { interface, .. } if interface == "spnocan9"), "{error:?}");
        assert!(error.is_retryable());
        let text = error.to_string();
        assert!(text.contains("spnocan9") && text.contains("ENODEV"), "{text}");
        assert!(SocketCanSink::open("spnocan9", true).is_err());
    }

    #[test]
    fn a_non_can_interface_is_refused_retryably() {
        // `lo` exists everywhere. Without kernel CAN support the socket
        // itself fails (EAFNOSUPPORT); with it, binding to a non-CAN device
        // fails with ENODEV. Either way the daemon should retry.
        let error = SocketCanSource::open("lo", SocketCanOptions::default()).err().expect("lo is not a CAN interface");
        assert!(error.is_retryable(), "{error:?}");
        assert!(error.to_string().contains("`lo`"), "{error}");
    }

    #[test]
    fn frames_convert_from_socketcan() {
        let id = Id::Standard(StandardId::new(0x181).unwrap());
        let data = CanAnyFrame::Normal(CanDataFrame::new(id, &[1, 2, 3]).unwrap());
        let converted = from_socketcan(&data).unwrap();
        assert_eq!(converted, CanFrame::classic(CanId::standard(0x181).unwrap(), &[1, 2, 3]).unwrap());
        let extended = Id::Extended(ExtendedId::new(0x1234_5678).unwrap());
        let fd = CanAnyFrame::Fd(CanFdFrame::with_flags(extended, &[7; 12], FdFlags::BRS).unwrap());
        let converted = from_socketcan(&fd).unwrap();
        assert_eq!(converted.kind(), FrameKind::Fd);
        assert_eq!(converted.id(), CanId::extended(0x1234_5678).unwrap());
        assert_eq!(converted.fd_flags(), FD_FLAG_BRS);
        let error = CanAnyFrame::Error(socketcan::CanErrorFrame::new_error(0x40, &[0; 8]).unwrap());
        assert_eq!(from_socketcan(&error).unwrap().error_class(), Some(0x40));
        let remote = CanAnyFrame::Remote(CanRemoteFrame::new_remote(id, 2).unwrap());
        assert_eq!(from_socketcan(&remote).unwrap().kind(), FrameKind::Remote);
        assert_eq!(
            to_embedded_id(CanId::extended(0x181).unwrap()),
            Some(Id::Extended(ExtendedId::new(0x181).unwrap()))
        );
    }
}
