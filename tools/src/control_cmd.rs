//! `shieldpose control` (the column control loop) and `shieldpose target` (a run-time target
//! for it). See tools/CONTROL.md.

use crate::Failure;
use anyhow::Context as _;
use shieldpose_adapters::{CandumpWriter, Sink, SocketCanSink};
use shieldpose_config::control::{ControlConfig, SinkConfig};
use shieldpose_control::publish_target;
use shieldpose_shm_types::{LAYOUT_VERSION, TargetCommand, TargetSource};
use std::path::PathBuf;
use std::time::{Duration, SystemTime};

/// Arguments of `shieldpose control`.
#[derive(Debug, clap::Args)]
pub struct ControlArgs {
    /// Control config (TOML, see config/examples/control.toml).
    #[arg(long, value_name = "FILE.toml")]
    config: PathBuf,
    /// Daemon instance (overrides `ipc.instance`).
    #[arg(long)]
    instance: Option<String>,
    /// Stop after this many seconds (default: run until SIGTERM/SIGINT).
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Log level (error, warn, info, debug, trace).
    #[arg(long, default_value = "info")]
    log: String,
}

/// Arguments of `shieldpose target`.
#[derive(Debug, clap::Args)]
pub struct TargetArgs {
    /// Support id (1..=255).
    #[arg(long)]
    support: u16,
    /// Target height (mm).
    #[arg(long, required_unless_present = "clear")]
    height: Option<f64>,
    /// Target canopy pitch (deg, head-up positive).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pitch: f64,
    /// Remove the support's target instead (its valves hold).
    #[arg(long)]
    clear: bool,
    /// Daemon instance.
    #[arg(long)]
    instance: Option<String>,
    /// Sent by a planner rather than an operator.
    #[arg(long)]
    planner: bool,
    /// Wait up to this many seconds for a running control loop to subscribe and to read the
    /// target (one control cycle after it was sent).
    #[arg(long, default_value_t = 2.0)]
    wait: f64,
}

fn init_tracing(level: &str) {
    let filter = tracing_subscriber::EnvFilter::try_new(level).unwrap_or_else(|_| "info".into());
    let _ = tracing_subscriber::fmt().with_env_filter(filter).with_writer(std::io::stderr).try_init();
}

/// Runs the control loop until SIGTERM/SIGINT (exit 0), or fails (exit 2 for the config or
/// iceoryx2 set-up, 1 for a failure while running).
pub fn run_control(a: ControlArgs) -> Result<(), Failure> {
    init_tracing(&a.log);
    let mut cfg = ControlConfig::load(&a.config)?;
    if let Some(i) = a.instance {
        cfg.instance = Some(i).filter(|i| !i.is_empty());
    }
    let sink: Option<Box<dyn Sink>> = match &cfg.sink {
        SinkConfig::None => None,
        SinkConfig::SocketCan { interface } => Some(Box::new(
            SocketCanSink::open(interface, false).with_context(|| format!("opening the valve sink {interface}"))?,
        )),
        SinkConfig::Candump { path, interface } => {
            let file = std::fs::File::create(path).with_context(|| format!("creating {}", path.display()))?;
            Some(Box::new(CandumpWriter::new(std::io::BufWriter::new(file), interface.as_str())))
        }
    };
    let limit = match a.duration {
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => return Err(Failure::Usage(anyhow::anyhow!("--duration {s}: expected positive seconds"))),
        None => None,
    };
    match shieldpose_control::run::run(&cfg, sink, limit) {
        Ok(s) => {
            eprintln!(
                "control: {} cycles, {} deadline misses, {} valve frames, targets {} accepted / {} refused, \
                 {} cycles without an attitude sample",
                s.cycles,
                s.deadline_misses,
                s.frames_sent,
                s.targets_accepted,
                s.targets_refused,
                s.cycles_without_attitude
            );
            Ok(())
        }
        Err(e) => {
            eprintln!("shieldpose control: {e}");
            Err(Failure::Reported)
        }
    }
}

/// Publishes one target: exit 0 once the control loop has read it (a cycle of it ran after the
/// record went out; whether it accepted it, its log says), 1 when no control loop was listening
/// or none ran a cycle within `--wait`, 2 on bad arguments.
pub fn run_target(a: TargetArgs) -> Result<(), Failure> {
    if !(1..=255).contains(&a.support) {
        return Err(Failure::Usage(anyhow::anyhow!("--support {}: expected 1..=255", a.support)));
    }
    let height = a.height.unwrap_or(f64::NAN);
    let valid = height.is_finite() && height > 0.0 && a.pitch.is_finite() && a.pitch.abs() < 45.0;
    if !a.clear && !valid {
        return Err(Failure::Usage(anyhow::anyhow!(
            "--height {height} --pitch {}: expected a positive height and |pitch| < 45",
            a.pitch
        )));
    }
    let wall = SystemTime::now().duration_since(SystemTime::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    let record = TargetCommand {
        // The wall clock orders records of successive `shieldpose target` calls.
        sequence: wall,
        wall_clock_ns: wall,
        height_mm: height,
        pitch_deg: a.pitch,
        support_id: a.support,
        source: if a.planner { TargetSource::Planner } else { TargetSource::Operator }.code(),
        flags: if a.clear { TargetCommand::CLEAR } else { 0 },
        layout_version: LAYOUT_VERSION,
    };
    let linger = Duration::from_secs_f64(a.wait.clamp(0.0, 3600.0));
    let d = publish_target(a.instance.as_deref(), None, record, linger).context("publishing the target")?;
    if !d.subscribed {
        eprintln!(
            "shieldpose target: no control loop is subscribed to the target service (is `shieldpose control` running?)"
        );
        Err(Failure::Reported)
    } else if !d.read {
        eprintln!(
            "shieldpose target: a control loop is subscribed but ran no cycle within --wait {} s, so the target may be lost (is it stalled? raise --wait)",
            a.wait
        );
        Err(Failure::Reported)
    } else {
        println!("target for support {} sent", a.support);
        Ok(())
    }
}
