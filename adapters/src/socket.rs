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

use socketcan::id::FdFlags;
use socketcan::{
    CanDataFrame, CanFdFrame, CanFdSocket, CanRemoteFrame, CanSocket, EmbeddedFrame, ExtendedId, Id, Socket,
    SocketOptions, StandardId,
};

use crate::Error;
use crate::frame::{
    CAN_ERR_FLAG, CAN_RTR_FLAG, CLASSIC_MAX_LEN, CanFrame, CanId, FD_FLAG_BRS, FD_FLAG_ESI, FD_MAX_LEN, FrameKind,
    ReceivedFrame, is_valid_fd_len,
};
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
    /// Messages whose size or length fits no CAN frame (dropped; the kernel produces none).
    pub unparsable: u64,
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

/// Size of a classic `struct can_frame` on the wire (`CAN_MTU`).
const CAN_MTU: usize = 16;
/// Size of a `struct canfd_frame` on the wire (`CANFD_MTU`).
const CANFD_MTU: usize = 72;
/// The error class bits of an error frame's `can_id` (`CAN_ERR_MASK`).
const CAN_ERR_MASK: u32 = 0x1FFF_FFFF;

/// Our frame from the bytes the kernel delivered for one message: a `struct can_frame`
/// (16 bytes: `can_id`, `len`, padding, 8 data bytes) or a `struct canfd_frame` (72 bytes:
/// `can_id`, `len`, `flags`, 2 reserved, 64 data bytes), told apart by size as the kernel's
/// `can_is_canfd_skb` does. Error frames carry their eight detail bytes whatever `len` says; an
/// FD length between the valid ones (the kernel lets a sender on vcan write `len` 13) is rounded
/// up to the next valid length with zero padding, as a CAN FD controller's DLC would carry it;
/// both as the `socketcan` crate converts them. `None` for anything else (a size the kernel never
/// hands over, a classic length above 8), so no frame whose length does not fit its kind passes.
fn frame_from_wire(bytes: &[u8]) -> Option<CanFrame> {
    let word = u32::from_ne_bytes(bytes.get(..4)?.try_into().ok()?);
    let len = usize::from(*bytes.get(4)?);
    match bytes.len() {
        CAN_MTU if word & CAN_ERR_FLAG != 0 => CanFrame::error(word & CAN_ERR_MASK, &bytes[8..]),
        CAN_MTU if word & CAN_RTR_FLAG != 0 => {
            if len > CLASSIC_MAX_LEN {
                return None;
            }
            CanFrame::remote(CanId::from_canid_t(word), len as u8)
        }
        CAN_MTU => CanFrame::classic(CanId::from_canid_t(word), bytes[8..].get(..len)?),
        CANFD_MTU => {
            // The valid length the DLC carries, at or above the given one (none above 64).
            let padded = (len..=FD_MAX_LEN).find(|&l| is_valid_fd_len(l))?;
            let mut data = [0; FD_MAX_LEN];
            data[..len].copy_from_slice(&bytes[8..8 + len]);
            let flags = bytes[5] & (FD_FLAG_BRS | FD_FLAG_ESI);
            Some(CanFrame::from_array(CanId::from_canid_t(word), FrameKind::Fd, flags, padded as u8, data))
        }
        _ => None,
    }
}

/// Messages read per `recvmmsg(2)` call: one system call for up to this many frames, where a
/// `recvmsg` per frame made the system calls most of the cost of a flooded bus.
const BATCH: usize = 32;

/// Room for one message's control data: `CMSG_SPACE(sizeof(struct timespec))` is 32 bytes on
/// 64-bit Linux; the rest is headroom (a message whose control data does not fit is flagged
/// `MSG_CTRUNC` and read without a timestamp, never misread).
const CTRL_LEN: usize = 64;

/// One message's control buffer, aligned for `cmsghdr` (`CMSG_FIRSTHDR` and `CMSG_NXTHDR` read it
/// as a sequence of them).
#[derive(Clone, Copy)]
#[repr(C, align(8))]
struct CtrlBuf([u8; CTRL_LEN]);

/// The receive buffers of one `recvmmsg` call, allocated once at open: frame bytes and control
/// data per message. The `iovec`/`mmsghdr` arrays pointing into them are built on the stack per
/// call (they hold raw pointers, and building 32 of them costs nothing beside the system call).
struct RxBuffers {
    frames: Box<[[u8; CANFD_MTU]; BATCH]>,
    ctrl: Box<[CtrlBuf; BATCH]>,
}

impl RxBuffers {
    fn new() -> Self {
        Self { frames: Box::new([[0; CANFD_MTU]; BATCH]), ctrl: Box::new([CtrlBuf([0; CTRL_LEN]); BATCH]) }
    }
}

/// The `SO_TIMESTAMPNS` receive time in a message's control data, in nanoseconds since the unix
/// epoch; `None` when there is none (timestamps off, or the control data was truncated).
///
/// # Safety
/// `msg` must be a header that `recvmmsg` filled in, whose `msg_control` (if not null) points to
/// at least `msg_controllen` readable bytes.
unsafe fn timestamp_ns(msg: &libc::msghdr) -> Option<u64> {
    if msg.msg_control.is_null() || msg.msg_flags & libc::MSG_CTRUNC != 0 {
        return None;
    }
    // SAFETY: `msg_control`/`msg_controllen` describe the buffer the kernel filled (caller's
    // contract); CMSG_FIRSTHDR/CMSG_NXTHDR stay within it and return null at its end.
    let mut cmsg = unsafe { libc::CMSG_FIRSTHDR(msg) };
    // SAFETY: a constant computation on a size.
    let min_len = unsafe { libc::CMSG_LEN(size_of::<libc::timespec>() as u32) } as usize;
    while !cmsg.is_null() {
        // SAFETY: a non-null header from CMSG_FIRSTHDR/CMSG_NXTHDR lies within the buffer.
        let header = unsafe { &*cmsg };
        if header.cmsg_level == libc::SOL_SOCKET
            && header.cmsg_type == libc::SO_TIMESTAMPNS
            && header.cmsg_len as usize >= min_len
        {
            // SAFETY: the header says its data holds a whole timespec; it need not be aligned.
            let at = unsafe { core::ptr::read_unaligned(libc::CMSG_DATA(cmsg).cast::<libc::timespec>()) };
            let secs = u64::try_from(at.tv_sec).ok()?;
            let nanos = u64::try_from(at.tv_nsec).ok()?;
            return secs.checked_mul(1_000_000_000)?.checked_add(nanos);
        }
        // SAFETY: `cmsg` is a header within the buffer `msg` describes.
        cmsg = unsafe { libc::CMSG_NXTHDR(msg, cmsg) };
    }
    None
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
    rx: RxBuffers,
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
            rx: RxBuffers::new(),
        })
    }

    /// The counters so far.
    pub fn stats(&self) -> &SocketCanStats {
        &self.stats
    }
}

impl<C: Clock> Source for SocketCanSource<C> {
    /// Reads with `recvmmsg(2)`, up to `BATCH` frames per system call, each with its kernel
    /// receive time from the same call (`SO_TIMESTAMPNS` control data), non-blocking.
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, Error> {
        let fd = self.socket.as_raw_fd();
        let mut count = 0;
        while count < out.len() {
            let want = (out.len() - count).min(BATCH);
            // SAFETY: all-zero `iovec`/`mmsghdr` are valid (null pointers, zero lengths).
            let mut iov: [libc::iovec; BATCH] = unsafe { core::mem::zeroed() };
            // SAFETY: as above.
            let mut msgs: [libc::mmsghdr; BATCH] = unsafe { core::mem::zeroed() };
            for (k, (iov, msg)) in iov.iter_mut().zip(msgs.iter_mut()).take(want).enumerate() {
                *iov = libc::iovec { iov_base: self.rx.frames[k].as_mut_ptr().cast(), iov_len: CANFD_MTU };
                msg.msg_hdr.msg_iov = iov;
                msg.msg_hdr.msg_iovlen = 1;
                if self.options.kernel_timestamps {
                    msg.msg_hdr.msg_control = self.rx.ctrl[k].0.as_mut_ptr().cast();
                    msg.msg_hdr.msg_controllen = CTRL_LEN as _;
                }
            }
            // SAFETY: `msgs[..want]` point to `want` iovecs and control buffers that stay alive and
            // unaliased for the call (the iovecs on this stack frame, the buffers in `self.rx`);
            // MSG_DONTWAIT makes the call return at once when nothing is queued.
            let n = unsafe {
                libc::recvmmsg(fd, msgs.as_mut_ptr(), want as u32, libc::MSG_DONTWAIT, core::ptr::null_mut())
            };
            if n < 0 {
                let error = io::Error::last_os_error();
                match error.kind() {
                    io::ErrorKind::WouldBlock => break,
                    io::ErrorKind::Interrupted => continue,
                    _ => return Err(classify(&self.interface, "read", error)),
                }
            }
            let n = n as usize;
            for (k, msg) in msgs.iter().enumerate().take(n) {
                let size = (msg.msg_len as usize).min(CANFD_MTU);
                let Some(frame) = frame_from_wire(&self.rx.frames[k][..size]) else {
                    self.stats.unparsable += 1;
                    continue;
                };
                // SAFETY: `recvmmsg` filled in this header; its control pointer is `self.rx.ctrl[k]`
                // (or null) with the length the kernel left.
                let timestamp_ns = match unsafe { timestamp_ns(&msg.msg_hdr) } {
                    Some(ns) => ns,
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
            if n < want {
                // The queue is empty for now: no system call just to hear EAGAIN.
                break;
            }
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

    use proptest::prelude::*;
    use socketcan::{CanAnyFrame, Frame};

    /// The `socketcan` crate's conversion, the peer the wire parser is checked against.
    fn from_socketcan(frame: &CanAnyFrame) -> Option<CanFrame> {
        let id = CanId::from_canid_t(frame.id_word());
        match frame {
            CanAnyFrame::Normal(data) => CanFrame::classic(id, data.data()),
            CanAnyFrame::Remote(remote) => CanFrame::remote(id, u8::try_from(remote.dlc()).ok()?),
            CanAnyFrame::Error(error) => CanFrame::error(error.error_bits(), error.data()),
            CanAnyFrame::Fd(fd) => CanFrame::fd(id, fd.data(), fd.flags().bits() & (FD_FLAG_BRS | FD_FLAG_ESI)),
        }
    }

    /// A `struct can_frame` as the kernel writes it, and the crate's reading of it.
    fn classic_wire(word: u32, len: u8, data: [u8; 8]) -> ([u8; CAN_MTU], CanAnyFrame) {
        let mut bytes = [0; CAN_MTU];
        bytes[..4].copy_from_slice(&word.to_ne_bytes());
        bytes[4] = len;
        bytes[8..].copy_from_slice(&data);
        // SAFETY: `can_frame` is plain data; all-zero is valid.
        let mut raw: libc::can_frame = unsafe { core::mem::zeroed() };
        raw.can_id = word;
        raw.can_dlc = len;
        raw.data = data;
        (bytes, CanAnyFrame::from(socketcan::CanFrame::from(raw)))
    }

    /// A `struct canfd_frame` as the kernel writes it, and the crate's reading of it.
    fn fd_wire(word: u32, len: u8, flags: u8, data: [u8; 64]) -> ([u8; CANFD_MTU], CanAnyFrame) {
        let mut bytes = [0; CANFD_MTU];
        bytes[..4].copy_from_slice(&word.to_ne_bytes());
        bytes[4] = len;
        bytes[5] = flags;
        bytes[8..].copy_from_slice(&data);
        // SAFETY: `canfd_frame` is plain data; all-zero is valid.
        let mut raw: libc::canfd_frame = unsafe { core::mem::zeroed() };
        raw.can_id = word;
        raw.len = len;
        raw.flags = flags;
        raw.data = data;
        (bytes, CanAnyFrame::from(raw))
    }

    proptest! {
        /// Every classic frame the kernel can deliver (any id word with its flags, length 0..=8,
        /// any bytes) reads as the `socketcan` crate reads it.
        #[test]
        fn classic_wire_frames_read_as_socketcan_reads_them(word: u32, len in 0u8..=8, data: [u8; 8]) {
            let (bytes, peer) = classic_wire(word, len, data);
            prop_assert_eq!(frame_from_wire(&bytes), from_socketcan(&peer));
        }

        /// Every FD frame (any id, length 0..=64, valid or not, any flags and bytes) reads as the
        /// crate reads it: the same id, flags and data, the length rounded up to a valid one.
        #[test]
        fn fd_wire_frames_read_as_socketcan_reads_them(
            word in any::<u32>().prop_map(|w| w & !(CAN_ERR_FLAG | CAN_RTR_FLAG)),
            len in 0u8..=64, flags: u8, data in proptest::collection::vec(any::<u8>(), 64),
        ) {
            let (bytes, peer) = fd_wire(word, len, flags, data.try_into().unwrap());
            let ours = frame_from_wire(&bytes);
            prop_assert!(ours.is_some());
            prop_assert_eq!(ours, from_socketcan(&peer));
        }
    }

    #[test]
    fn wire_frames_of_each_kind() {
        let (bytes, _) = classic_wire(0x181, 3, [1, 2, 3, 0, 0, 0, 0, 0]);
        assert_eq!(frame_from_wire(&bytes), CanFrame::classic(CanId::standard(0x181).unwrap(), &[1, 2, 3]));
        let (bytes, _) = classic_wire(0x8000_0181 | CAN_RTR_FLAG, 2, [0; 8]);
        let remote = frame_from_wire(&bytes).unwrap();
        assert_eq!((remote.kind(), remote.id(), remote.len()), (FrameKind::Remote, CanId::extended(0x181).unwrap(), 2));
        let (bytes, _) = classic_wire(CAN_ERR_FLAG | 0x40, 8, [9; 8]);
        assert_eq!(frame_from_wire(&bytes).unwrap().error_class(), Some(0x40));
        let (bytes, _) = fd_wire(0x8000_0000 | 0x1234_5678, 12, FD_FLAG_BRS | 0x04, [7; 64]);
        let fd = frame_from_wire(&bytes).unwrap();
        assert_eq!(fd, CanFrame::fd(CanId::extended(0x1234_5678).unwrap(), &[7; 12], FD_FLAG_BRS).unwrap());
        // An FD length between the valid ones: rounded up, padded with zeros.
        let (bytes, _) = fd_wire(0x181, 13, 0, [5; 64]);
        let fd = frame_from_wire(&bytes).unwrap();
        assert_eq!((fd.len(), &fd.data()[12..16]), (16, &[5, 0, 0, 0][..]));
        // What the kernel never delivers: a classic length above 8, another size.
        let (bytes, _) = classic_wire(0x181, 9, [0; 8]);
        assert_eq!(frame_from_wire(&bytes), None);
        assert_eq!(frame_from_wire(&[0; 20]), None);
        assert_eq!(frame_from_wire(&[]), None);
    }

    #[test]
    fn embedded_ids_keep_their_kind() {
        let id = Id::Standard(StandardId::new(0x181).unwrap());
        assert_eq!(to_embedded_id(CanId::standard(0x181).unwrap()), Some(id));
        assert_eq!(
            to_embedded_id(CanId::extended(0x181).unwrap()),
            Some(Id::Extended(ExtendedId::new(0x181).unwrap()))
        );
    }
}
