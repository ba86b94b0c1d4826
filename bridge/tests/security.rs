//! The face network's security, with real Zenoh sessions over loopback QUIC (TLS 1.3, mutual
//! certificates): the surface's router (the configuration `shieldpose face` uses, from `zconf`),
//! a support PC's client, the surface's commanding identity, and three intruders: no
//! certificate, a certificate of another CA, and a genuine PC certificate used against another
//! PC.
//!
//! What must hold: the PC's data reaches the surface and the surface's target reaches the PC;
//! no intruder reads anything or commands anything (the PC receives no target from them and they
//! receive no attitude). Certificates are made by `security/gen-certs.sh` (needs openssl).

use shieldpose_bridge::keys::{self, Stream};
use shieldpose_bridge::wire::{self, Kind, Message, Stamp};
use shieldpose_bridge::zconf;
use shieldpose_config::zenoh::{Access, TlsFiles, ZenohMode, ZenohSection};
use shieldpose_shm_types::{LAYOUT_VERSION, TargetCommand, TargetSource};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};
use zenoh::Wait as _;

const FACE: &str = "panel1";

fn certs(dir: &Path, extra: &[&str]) {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../security/gen-certs.sh");
    let mut cmd = Command::new("bash");
    cmd.arg(&script).arg(dir).args(["--surface-san", "DNS:localhost,IP:127.0.0.1", "--pcs", "pc1 pc2"]);
    for e in extra {
        cmd.args(["--extra", e]);
    }
    let status = cmd.status().expect("bash runs");
    assert!(status.success(), "gen-certs.sh failed");
}

/// A UDP port free now on loopback (QUIC's transport).
fn free_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn tls(dir: &Path, name: &str) -> Option<TlsFiles> {
    Some(TlsFiles {
        ca: dir.join("ca.pem"),
        cert: dir.join(format!("{name}.pem")),
        key: dir.join(format!("{name}.key")),
    })
}

fn client(endpoint: &str, tls: Option<TlsFiles>) -> zenoh::Session {
    try_client(endpoint, tls).expect("a genuine identity connects")
}

/// A client whose TLS files are given raw (the intruder without a client certificate cannot be
/// written as a `ZenohSection`, which always has one). A client session that cannot connect
/// fails to open: that is the refusal.
fn client_without_cert(endpoint: &str, ca: &Path) -> zenoh::Result<zenoh::Session> {
    let json = serde_json::json!({
        "mode": "client",
        "connect": { "endpoints": [endpoint], "timeout_ms": 0, "exit_on_failure": false },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "link": { "tls": { "root_ca_certificate": ca, "verify_name_on_connect": true } } },
    });
    zenoh::open(zenoh::Config::from_json5(&json.to_string()).unwrap()).wait()
}

/// A client with `tls`, as `shieldpose bridge` and `shieldpose face-target` open theirs.
fn try_client(endpoint: &str, tls: Option<TlsFiles>) -> zenoh::Result<zenoh::Session> {
    let section = ZenohSection {
        mode: ZenohMode::Client,
        connect: vec![endpoint.into()],
        listen: vec![],
        lease_ms: 1000,
        tls,
        access: None,
    };
    zenoh::open(zconf::zenoh_config(&section, FACE).unwrap()).wait()
}

fn target(support_id: u16, height_mm: f64) -> Vec<u8> {
    let t = TargetCommand {
        sequence: 0,
        wall_clock_ns: 1,
        height_mm,
        pitch_deg: 0.0,
        support_id,
        source: TargetSource::Operator.code(),
        flags: 0,
        layout_version: LAYOUT_VERSION,
    };
    let mut out = Vec::new();
    wire::encode_target(Stamp { sequence: 0, session_id: 0, sent_wall_ns: 0 }, &t, &mut out);
    out
}

type Sub = zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>;

/// Everything `sub` receives within `within`.
fn received(sub: &Sub, within: Duration) -> Vec<zenoh::sample::Sample> {
    let end = Instant::now() + within;
    let mut out = Vec::new();
    while Instant::now() < end {
        while let Ok(Some(s)) = sub.try_recv() {
            out.push(s);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    out
}

#[test]
fn only_the_surface_commands_and_only_the_face_reads() {
    zenoh::init_log_from_env_or("error");
    let dir: PathBuf = std::env::temp_dir().join(format!("shieldpose-sec-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    certs(&dir, &[]);
    let other_ca = dir.join("other");
    certs(&other_ca, &[]);
    let port = free_port();
    let endpoint = format!("quic/127.0.0.1:{port}");
    let endpoint_localhost = format!("quic/localhost:{port}");

    let router = ZenohSection {
        mode: ZenohMode::Router,
        connect: vec![],
        listen: vec![endpoint.clone()],
        lease_ms: 1000,
        tls: tls(&dir, "surface"),
        access: Some(Access { commanders: vec!["surface".into()], pcs: vec!["pc1".into(), "pc2".into()] }),
    };
    let router = zenoh::open(zconf::zenoh_config(&router, FACE).unwrap()).wait().unwrap();
    let face_sub = router.declare_subscriber(keys::face_selector(FACE)).wait().unwrap();

    // The genuine PC: publishes attitude-like payloads, subscribes to its targets.
    let pc1 = client(&endpoint_localhost, tls(&dir, "pc1"));
    let pc1_targets = pc1.declare_subscriber(keys::key(FACE, "pc1", Stream::Target)).wait().unwrap();
    let _alive = pc1.liveliness().declare_token(keys::key(FACE, "pc1", Stream::Alive)).wait().unwrap();
    let pc1_attitude = pc1.declare_publisher(keys::key(FACE, "pc1", Stream::Attitude)).wait().unwrap();

    // The surface's commanding identity (as `shieldpose face-target` connects).
    let commander = client(&endpoint_localhost, tls(&dir, "surface"));
    let watch = commander.declare_subscriber(keys::key(FACE, "pc1", Stream::Attitude)).wait().unwrap();

    // Intruders without a certificate of the face's CA do not get past the TLS handshake.
    let no_cert = client_without_cert(&endpoint_localhost, &dir.join("ca.pem"));
    let e = no_cert.expect_err("a client without a certificate must be refused").to_string();
    println!("no certificate: refused: {e}");
    let foreign = try_client(&endpoint_localhost, tls(&other_ca, "surface"));
    let e = foreign.expect_err("a certificate of another CA must be refused").to_string();
    println!("foreign CA: refused: {e}");
    // A genuine PC certificate connects but may touch only its own keys.
    // (Two sessions: a session's own puts reach its own subscribers locally, which is no leak.)
    let pc2 = client(&endpoint_localhost, tls(&dir, "pc2"));
    let pc2_spy = client(&endpoint_localhost, tls(&dir, "pc2"));
    let spy = pc2_spy.declare_subscriber(keys::face_selector(FACE)).wait().unwrap();
    let spy_pc1 = pc2_spy.declare_subscriber(keys::key(FACE, "pc1", Stream::Attitude)).wait().unwrap();

    // Wait until the PC is connected (the router sees its liveliness token) and the commander's
    // subscription is in place: the commander's own liveliness query travels the same link after
    // its subscriber declaration, so its answer means the router has that declaration too.
    let start = Instant::now();
    for (who, session) in [("router", &router), ("commander", &commander)] {
        loop {
            let tokens = session.liveliness().get(keys::alive_selector(FACE)).wait().unwrap();
            if tokens.recv_timeout(Duration::from_millis(500)).ok().flatten().is_some() {
                break;
            }
            assert!(start.elapsed() < Duration::from_secs(10), "{who} never saw pc1's token over QUIC");
        }
    }
    std::thread::sleep(Duration::from_millis(500));

    // pc2 tries to command pc1 and to pass off data as pc1's.
    let pc1_target_key = keys::key(FACE, "pc1", Stream::Target);
    pc2.put(&pc1_target_key, target(7, 1111.0)).wait().unwrap();
    pc2.put(keys::key(FACE, "pc1", Stream::Attitude), b"spoofed".to_vec()).wait().unwrap();
    std::thread::sleep(Duration::from_millis(300));

    // The genuine traffic.
    pc1_attitude.put(b"attitude-from-pc1".to_vec()).wait().unwrap();
    commander.put(&pc1_target_key, target(7, 2300.0)).wait().unwrap();

    let targets = received(&pc1_targets, Duration::from_secs(2));
    let heights: Vec<f64> = targets
        .iter()
        .map(|s| match wire::decode_expecting(&s.payload().to_bytes(), Kind::Target).unwrap() {
            Message::Target { target, .. } => target.height_mm,
            _ => unreachable!(),
        })
        .collect();
    assert_eq!(heights, [2300.0], "pc1 must get the surface's target and no intruder's");

    let at_surface: Vec<Vec<u8>> = received(&face_sub, Duration::from_millis(500))
        .iter()
        .filter(|s| s.key_expr().as_str().ends_with("/attitude"))
        .map(|s| s.payload().to_bytes().into_owned())
        .collect();
    assert_eq!(at_surface, [b"attitude-from-pc1".to_vec()], "the surface gets pc1's data, not pc2's spoof");
    let watched = received(&watch, Duration::from_millis(300));
    assert_eq!(watched.len(), 1, "the commander reads pc1's attitude");

    for (who, sub) in [("pc2 on shieldpose/panel1/**", &spy), ("pc2 on pc1's attitude", &spy_pc1)] {
        let got = received(sub, Duration::from_millis(300));
        let keys: Vec<String> = got.iter().map(|s| s.key_expr().to_string()).collect();
        assert!(got.is_empty(), "{who} read {} samples: {keys:?}", got.len());
    }
    let _ = std::fs::remove_dir_all(&dir);
}
