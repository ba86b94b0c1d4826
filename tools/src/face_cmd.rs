//! `shieldpose face` (the surface service), `shieldpose face-target` (send a target to a support
//! PC through the surface) and `shieldpose face-probe` (what a given identity can see and do on
//! the face network). See tools/FACE.md.

use crate::Failure;
use crate::subscribe_cmd::init_tracing;
use anyhow::{Context as _, anyhow};
use shieldpose_bridge::keys::{self, Stream};
use shieldpose_bridge::wire::{self, Stamp};
use shieldpose_config::surface::SurfaceConfig;
use shieldpose_config::zenoh::{TlsFiles, ZenohMode, ZenohSection, check_endpoint};
use shieldpose_shm_types::{LAYOUT_VERSION, TargetCommand, TargetSource};
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::{Duration, Instant};
use zenoh::Wait as _;
use zenoh::qos::{CongestionControl, Priority};

/// Arguments of `shieldpose face`.
#[derive(Debug, clap::Args)]
pub struct FaceArgs {
    /// Surface config (TOML, see config/examples/surface.toml): face name, web listener, history
    /// database, Zenoh router with certificates and access control.
    #[arg(long, value_name = "FILE.toml")]
    config: PathBuf,
    /// Print the Zenoh configuration generated from the file (JSON, access control included) and exit.
    #[arg(long)]
    print_zenoh_config: bool,
    /// Log filter (tracing env-filter syntax).
    #[arg(long, default_value = "info")]
    log: String,
}

/// `shieldpose face`: serves until SIGTERM/SIGINT.
pub fn run_face(a: FaceArgs) -> Result<(), Failure> {
    init_tracing(&a.log);
    let cfg = SurfaceConfig::load(&a.config)?;
    if a.print_zenoh_config {
        let json = shieldpose_bridge::zconf::config_json(&cfg.zenoh, &cfg.face);
        println!("{}", serde_json::to_string_pretty(&json).map_err(anyhow::Error::from)?);
        return Ok(());
    }
    shieldpose_face::run(&cfg).map_err(|e| Failure::Usage(e.into()))
}

/// Arguments of `shieldpose face-target`.
#[derive(Debug, clap::Args)]
pub struct FaceTargetArgs {
    /// The surface's config: its face name, certificate (the commanding identity) and router
    /// endpoint are used.
    #[arg(long, value_name = "FILE.toml")]
    config: PathBuf,
    /// Router endpoint to connect to (default: the config's first listen endpoint, with an
    /// unspecified address such as 0.0.0.0 replaced by localhost).
    #[arg(long, value_name = "quic/HOST:PORT")]
    connect: Option<String>,
    /// The support PC that runs the support's control loop.
    #[arg(long, value_name = "NAME")]
    pc: String,
    /// Support id (CAN node, 1..=255).
    #[arg(long)]
    support: u16,
    /// Wanted support height, mm.
    #[arg(long, required_unless_present = "clear")]
    height: Option<f64>,
    /// Wanted canopy pitch, degrees (positive head-up).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pitch: f64,
    /// Remove the support's target (its valves hold) instead of setting one.
    #[arg(long, conflicts_with = "height")]
    clear: bool,
    /// Mark the target as coming from a face planner instead of an operator.
    #[arg(long)]
    planner: bool,
    /// Seconds to wait for the PC's liveliness token before giving up.
    #[arg(long, default_value_t = 3.0)]
    wait: f64,
}

/// Endpoint to reach the surface's own router from the surface host.
fn local_endpoint(cfg: &SurfaceConfig) -> anyhow::Result<String> {
    let listen = cfg.zenoh.listen.first().ok_or_else(|| anyhow!("{}: zenoh.listen is empty", cfg.origin))?;
    let (proto, addr) = listen.split_once('/').ok_or_else(|| anyhow!("{listen}: not an endpoint"))?;
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| anyhow!("{listen}: no port"))?;
    let host = if matches!(host, "0.0.0.0" | "[::]" | "::") { "localhost" } else { host };
    Ok(format!("{proto}/{host}:{port}"))
}

/// A client section with the surface's own certificate (`None` only in an insecure demo config).
fn client_section(endpoint: String, tls: Option<TlsFiles>) -> ZenohSection {
    ZenohSection { mode: ZenohMode::Client, connect: vec![endpoint], listen: vec![], lease_ms: 1000, tls, access: None }
}

fn open(section: &ZenohSection, face: &str) -> anyhow::Result<zenoh::Session> {
    let config = shieldpose_bridge::zconf::zenoh_config(section, face).map_err(|e| anyhow!(e))?;
    zenoh::open(config).wait().map_err(|e| anyhow!("cannot connect to {:?}: {e}", section.connect))
}

/// Whether `pc`'s liveliness token is present within `wait`.
fn pc_alive(session: &zenoh::Session, face: &str, pc: &str, wait: Duration) -> anyhow::Result<bool> {
    let start = Instant::now();
    loop {
        let replies = session
            .liveliness()
            .get(keys::key(face, pc, Stream::Alive))
            .timeout(Duration::from_millis(500))
            .wait()
            .map_err(|e| anyhow!("liveliness query: {e}"))?;
        if replies.recv().is_ok() {
            return Ok(true);
        }
        if start.elapsed() >= wait {
            return Ok(false);
        }
        std::thread::sleep(Duration::from_millis(200));
    }
}

/// `shieldpose face-target`: exit 0 when sent, 1 when the PC is offline, 2 on bad arguments.
pub fn run_face_target(a: FaceTargetArgs) -> Result<(), Failure> {
    init_tracing("warn");
    let cfg = SurfaceConfig::load(&a.config)?;
    keys::validate_name(&a.pc).map_err(|e| anyhow!("--pc {e}"))?;
    if !(1..=255).contains(&a.support) {
        return Err(anyhow!("--support {}: expected 1..=255", a.support).into());
    }
    let height = a.height.unwrap_or(f64::NAN);
    let valid = height.is_finite() && height > 0.0 && a.pitch.is_finite() && a.pitch.abs() < 45.0;
    if !a.clear && !valid {
        return Err(
            anyhow!("--height {height} --pitch {}: expected a positive height and |pitch| < 45", a.pitch).into()
        );
    }
    let endpoint = match a.connect {
        Some(e) => e,
        None => local_endpoint(&cfg)?,
    };
    let tls = cfg.zenoh.tls.is_some();
    check_endpoint(&endpoint, tls, !tls).map_err(|e| anyhow!("--connect {e}"))?;
    let section = client_section(endpoint, cfg.zenoh.tls.clone());
    let session = open(&section, &cfg.face)?;
    let wait = Duration::from_secs_f64(a.wait.clamp(0.0, 600.0));
    if !pc_alive(&session, &cfg.face, &a.pc, wait)? {
        eprintln!(
            "shieldpose face-target: {} is offline (no liveliness token within {:.1} s); target not sent",
            a.pc, a.wait
        );
        let _ = session.close().wait();
        return Err(Failure::Reported);
    }
    let now = shieldpose_bridge::run::wall_ns();
    let target = TargetCommand {
        sequence: now,
        wall_clock_ns: now,
        height_mm: height,
        pitch_deg: a.pitch,
        support_id: a.support,
        source: if a.planner { TargetSource::Planner } else { TargetSource::Operator }.code(),
        flags: if a.clear { TargetCommand::CLEAR } else { 0 },
        layout_version: LAYOUT_VERSION,
    };
    let mut bytes = Vec::new();
    wire::encode_target(Stamp { sequence: 0, session_id: now, sent_wall_ns: now }, &target, &mut bytes);
    session
        .put(keys::key(&cfg.face, &a.pc, Stream::Target), bytes)
        .congestion_control(CongestionControl::Block)
        .priority(Priority::RealTime)
        .express(true)
        .wait()
        .map_err(|e| anyhow!("sending the target: {e}"))?;
    // Closing flushes what is queued.
    session.close().wait().map_err(|e| anyhow!("closing the session: {e}"))?;
    if a.clear {
        println!("target of {} support {} cleared", a.pc, a.support);
    } else {
        println!("target for {} support {} sent: {height} mm, {} deg", a.pc, a.support, a.pitch);
    }
    Ok(())
}

/// Arguments of `shieldpose face-probe`.
#[derive(Debug, clap::Args)]
pub struct FaceProbeArgs {
    /// Router endpoint.
    #[arg(long, value_name = "quic/HOST:PORT")]
    connect: String,
    /// Face name.
    #[arg(long)]
    face: String,
    /// The face's CA certificate (PEM).
    #[arg(long, value_name = "FILE.pem")]
    ca: Option<PathBuf>,
    /// This identity's certificate (PEM); without it the probe connects with no client certificate.
    #[arg(long, value_name = "FILE.pem", requires = "key")]
    cert: Option<PathBuf>,
    /// The certificate's key (PEM).
    #[arg(long, value_name = "FILE.key", requires = "cert")]
    key: Option<PathBuf>,
    /// Seconds to listen on `shieldpose/<face>/**`.
    #[arg(long, default_value_t = 3.0)]
    seconds: f64,
    /// Also try to send a target: PC:SUPPORT:HEIGHT_MM (pitch 0).
    #[arg(long, value_name = "PC:SUPPORT:HEIGHT")]
    send_target: Option<String>,
}

/// `shieldpose face-probe`: prints one JSON line (connected, error, samples per key, target
/// sent); exit 0 when it connected and received something, 1 otherwise.
pub fn run_face_probe(a: FaceProbeArgs) -> Result<(), Failure> {
    init_tracing("error");
    keys::validate_name(&a.face).map_err(|e| anyhow!("--face {e}"))?;
    // A probe may connect without any certificate (that is what it tests), over any built-in link.
    check_endpoint(&a.connect, true, true).map_err(|e| anyhow!("--connect {e}"))?;
    let target = match &a.send_target {
        None => None,
        Some(spec) => {
            let parts: Vec<&str> = spec.split(':').collect();
            let [pc, support, height] = parts[..] else {
                return Err(anyhow!("--send-target {spec}: expected PC:SUPPORT:HEIGHT").into());
            };
            keys::validate_name(pc).map_err(|e| anyhow!("--send-target {e}"))?;
            let support: u16 = support.parse().with_context(|| format!("--send-target support `{support}`"))?;
            let height: f64 = height.parse().with_context(|| format!("--send-target height `{height}`"))?;
            Some((pc.to_string(), support, height))
        }
    };
    let mut tls = serde_json::json!({ "verify_name_on_connect": true });
    if let Some(ca) = &a.ca {
        tls["root_ca_certificate"] = serde_json::json!(ca);
    }
    if let (Some(cert), Some(key)) = (&a.cert, &a.key) {
        tls["connect_certificate"] = serde_json::json!(cert);
        tls["connect_private_key"] = serde_json::json!(key);
        tls["enable_mtls"] = serde_json::json!(true);
    }
    let json = serde_json::json!({
        "mode": "client",
        "connect": { "endpoints": [a.connect], "timeout_ms": 0, "exit_on_failure": false },
        "scouting": { "multicast": { "enabled": false } },
        "transport": { "link": { "tls": tls } },
    });
    let config = zenoh::Config::from_json5(&json.to_string()).map_err(|e| anyhow!("zenoh configuration: {e}"))?;
    let session = match zenoh::open(config).wait() {
        Ok(s) => s,
        Err(e) => {
            println!(
                "{}",
                serde_json::json!({ "connected": false, "error": e.to_string(), "received": {}, "target_sent": false })
            );
            return Err(Failure::Reported);
        }
    };
    let sub =
        session.declare_subscriber(keys::face_selector(&a.face)).wait().map_err(|e| anyhow!("subscribing: {e}"))?;
    let mut target_sent = false;
    if let Some((pc, support, height)) = target {
        let now = shieldpose_bridge::run::wall_ns();
        let t = TargetCommand {
            sequence: now,
            wall_clock_ns: now,
            height_mm: height,
            pitch_deg: 0.0,
            support_id: support,
            source: TargetSource::Operator.code(),
            flags: 0,
            layout_version: LAYOUT_VERSION,
        };
        let mut bytes = Vec::new();
        wire::encode_target(Stamp { sequence: 0, session_id: now, sent_wall_ns: now }, &t, &mut bytes);
        target_sent = session.put(keys::key(&a.face, &pc, Stream::Target), bytes).wait().is_ok();
    }
    let mut received: BTreeMap<String, u64> = BTreeMap::new();
    let end = Instant::now() + Duration::from_secs_f64(a.seconds.clamp(0.0, 3600.0));
    while Instant::now() < end {
        while let Ok(Some(s)) = sub.try_recv() {
            *received.entry(s.key_expr().to_string()).or_default() += 1;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = session.close().wait();
    let any = !received.is_empty();
    println!(
        "{}",
        serde_json::json!({ "connected": true, "error": null, "received": received, "target_sent": target_sent })
    );
    if any { Ok(()) } else { Err(Failure::Reported) }
}
