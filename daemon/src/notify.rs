//! systemd notification (`sd_notify`) without allocation in the cycle: the socket named by
//! `NOTIFY_SOCKET` is connected once at start-up, and the watchdog ping is a constant datagram.
//! Without `NOTIFY_SOCKET` (not under systemd) every call does nothing.

use std::os::unix::net::UnixDatagram;
use std::time::Duration;

/// A connection to systemd's notification socket.
pub struct Notifier {
    socket: Option<UnixDatagram>,
    watchdog: Option<Duration>,
}

impl Notifier {
    /// Connects to `$NOTIFY_SOCKET` if set; reads `$WATCHDOG_USEC` (honouring `$WATCHDOG_PID`).
    pub fn from_env() -> Self {
        let socket = std::env::var_os("NOTIFY_SOCKET").and_then(|path| {
            let sock = UnixDatagram::unbound().ok()?;
            let bytes = std::os::unix::ffi::OsStrExt::as_bytes(path.as_os_str());
            let ok = if let Some(name) = bytes.strip_prefix(b"@") {
                use std::os::linux::net::SocketAddrExt;
                let addr = std::os::unix::net::SocketAddr::from_abstract_name(name).ok()?;
                sock.connect_addr(&addr).is_ok()
            } else {
                sock.connect(&path).is_ok()
            };
            ok.then_some(sock)
        });
        let pid_ok = std::env::var("WATCHDOG_PID").map_or(true, |p| p.parse::<u32>().ok() == Some(std::process::id()));
        let watchdog = std::env::var("WATCHDOG_USEC")
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .filter(|us| *us > 0 && pid_ok)
            .map(Duration::from_micros);
        Notifier { socket, watchdog }
    }

    /// The watchdog interval systemd expects pings within, if any.
    pub fn watchdog(&self) -> Option<Duration> {
        self.watchdog
    }

    /// Sends a raw state string (`READY=1`, `STATUS=...`, `STOPPING=1`).
    pub fn send(&self, state: &str) {
        if let Some(s) = &self.socket {
            let _ = s.send(state.as_bytes());
        }
    }

    /// The watchdog keep-alive (no allocation).
    pub fn ping(&self) {
        if let Some(s) = &self.socket {
            let _ = s.send(b"WATCHDOG=1");
        }
    }
}
