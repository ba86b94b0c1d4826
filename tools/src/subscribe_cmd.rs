//! `shieldpose log`, `shieldpose alarm`, `shieldpose status`: thin wrappers over
//! `shieldpose-subscribers` (arguments, config, tracing to stderr, exit codes). See
//! `tools/SUBSCRIBERS.md`.

use crate::Failure;
use shieldpose_config::alarm::AlarmConfig;
use shieldpose_config::log::{LogConfig, LogFormat};
use shieldpose_subscribers::status::StatusOptions;
use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::time::Duration;

/// Arguments of `shieldpose log`.
#[derive(Debug, clap::Args)]
pub struct LogArgs {
    /// Logger config (TOML, see config/examples/log.toml); default: built-in defaults.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Output directory (overrides `output.dir`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// File format (overrides `output.format`).
    #[arg(long, value_parser = ["csv", "jsonl"])]
    format: Option<String>,
    /// Log every N-th cycle (overrides `output.every`).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u64).range(1..))]
    every: Option<u64>,
    /// Daemon instance (overrides `ipc.instance`).
    #[arg(long, value_name = "NAME")]
    instance: Option<String>,
    /// Log filter for the tool's own messages (tracing env-filter syntax).
    #[arg(long, default_value = "info")]
    log: String,
}

/// Arguments of `shieldpose alarm`.
#[derive(Debug, clap::Args)]
pub struct AlarmArgs {
    /// Alarm rules (TOML, see config/examples/alarm.toml); default: built-in defaults.
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Daemon instance (overrides `ipc.instance`).
    #[arg(long, value_name = "NAME")]
    instance: Option<String>,
    /// Log filter (tracing env-filter syntax).
    #[arg(long, default_value = "info")]
    log: String,
}

/// Arguments of `shieldpose status`.
#[derive(Debug, clap::Args)]
pub struct StatusArgs {
    /// Print one snapshot and exit (exit 1 if no sample arrived within --timeout).
    #[arg(long)]
    once: bool,
    /// Daemon instance.
    #[arg(long, value_name = "NAME")]
    instance: Option<String>,
    /// iceoryx2 config to load (as the daemon's `ipc.iceoryx2_config`).
    #[arg(long, value_name = "FILE.toml")]
    iceoryx2_config: Option<PathBuf>,
    /// Screen refresh interval (ms).
    #[arg(long, default_value_t = 500)]
    refresh_ms: u64,
    /// With --once: seconds to wait for the daemon and a sample.
    #[arg(long, default_value_t = 5.0)]
    timeout: f64,
}

pub(crate) fn init_tracing(filter: &str) {
    let _ = tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_new(filter).unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        // No colour codes in journald (stderr is a pipe under systemd).
        .with_ansi(std::io::stderr().is_terminal())
        .try_init();
}

/// `shieldpose log`.
pub fn run_log(a: LogArgs) -> Result<(), Failure> {
    init_tracing(&a.log);
    let mut cfg = match &a.config {
        Some(p) => LogConfig::load(p)?,
        None => LogConfig::default(),
    };
    if let Some(dir) = a.out {
        cfg.dir = dir;
    }
    if let Some(f) = a.format {
        cfg.format = LogFormat::parse(&f).map_err(|e| anyhow::anyhow!("--format {e}"))?;
    }
    if let Some(n) = a.every {
        cfg.every = n;
    }
    if let Some(i) = a.instance {
        cfg.instance = Some(i).filter(|i| !i.is_empty());
    }
    let summary = shieldpose_subscribers::logger::run(&cfg).map_err(|e| Failure::Usage(e.into()))?;
    // The summary on stdout (the tool's result); the per-gap warnings went to stderr.
    println!(
        "samples {} rows {} lost {} gaps {} restarts {} alarms {} files {}",
        summary.samples, summary.rows, summary.lost, summary.gaps, summary.restarts, summary.alarms, summary.files
    );
    Ok(())
}

/// `shieldpose alarm`.
pub fn run_alarm(a: AlarmArgs) -> Result<(), Failure> {
    init_tracing(&a.log);
    let mut cfg = match &a.config {
        Some(p) => AlarmConfig::load(p)?,
        None => AlarmConfig::default(),
    };
    if let Some(i) = a.instance {
        cfg.instance = Some(i).filter(|i| !i.is_empty());
    }
    let summary = shieldpose_subscribers::alarm::run(&cfg).map_err(|e| Failure::Usage(e.into()))?;
    println!(
        "samples {} raised {} cleared {} active {}",
        summary.samples, summary.raised, summary.cleared, summary.active
    );
    Ok(())
}

/// `shieldpose status`.
pub fn run_status(a: StatusArgs) -> Result<(), Failure> {
    init_tracing("warn");
    if !(a.timeout.is_finite() && a.timeout > 0.0 && a.timeout <= 3600.0) {
        return Err(Failure::Usage(anyhow::anyhow!("--timeout: expected 0 < seconds <= 3600")));
    }
    let opts = StatusOptions {
        instance: a.instance.filter(|i| !i.is_empty()),
        iceoryx2_config: a.iceoryx2_config,
        once: a.once,
        refresh: Duration::from_millis(a.refresh_ms.clamp(20, 60_000)),
        timeout: Duration::from_secs_f64(a.timeout),
    };
    match shieldpose_subscribers::status::run(&opts) {
        Ok(true) => Ok(()),
        Ok(false) => {
            eprintln!("shieldpose: no attitude sample within {:.1} s (is shieldposed running?)", a.timeout);
            Err(Failure::Reported)
        }
        Err(e) => Err(Failure::Usage(e.into())),
    }
}
