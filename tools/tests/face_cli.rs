//! `shieldpose face-probe` and `face-target` from the command line: an endpoint the face link
//! cannot use stops them with exit code 2 and the reason, before any Zenoh session is opened
//! (the binary built by cargo, no mocks).

use std::process::Command;

/// Zenoh's TLS-over-TCP link is refused with the upstream bug and the replacement; a malformed
/// endpoint and an unknown protocol are named.
#[test]
fn unusable_endpoints_are_refused_with_the_reason() {
    for (endpoint, says) in [
        ("tls/127.0.0.1:7447", "eclipse-zenoh/zenoh#2557"),
        ("tls/127.0.0.1:7447", "use `quic/`"),
        ("quic/127.0.0.1", "expected `<host>:<port>` after `quic/`"),
        ("ws/127.0.0.1:7447", "protocol `ws` is not built in (quic, tcp)"),
    ] {
        let o = Command::new(env!("CARGO_BIN_EXE_shieldpose"))
            .args(["face-probe", "--connect", endpoint, "--face", "f1", "--seconds", "0"])
            .output()
            .expect("run shieldpose");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{endpoint}: {stderr}");
        assert!(stderr.contains("--connect") && stderr.contains(says), "{endpoint}: {stderr}");
    }
}
