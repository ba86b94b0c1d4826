//! `shieldposed`: the support-PC daemon (see the crate docs).
//!
//! Without `--config` it runs the built-in demo: the shipped candump log of six supports at its
//! recorded pace, with a live one-screen view of what it publishes, and exits when the log ends.
//!
//! Exit codes: 0 clean shutdown (SIGTERM/SIGINT, or the end of a bounded run); 1 a runtime
//! failure (iceoryx2, an unrecoverable source); 2 a usage or configuration error.

use clap::Parser;
use shieldpose_config::DaemonConfig;
use shieldposed::run::{Daemon, RunLimits, opener_for};
use shieldposed::{demo, rt, view};
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// shieldpose's support-PC daemon: CAN column frames in, every support's attitude out over
/// iceoryx2, each cycle within a deadline.
#[derive(Debug, Parser)]
#[command(name = "shieldposed", version, about)]
struct Args {
    /// Daemon configuration (TOML, see config/examples/shieldposed.toml). Without it: the
    /// built-in demo (shipped candump log, live view, bounded).
    #[arg(long, value_name = "FILE.toml")]
    config: Option<PathBuf>,
    /// Scope the iceoryx2 service names: shieldpose/v1/<INSTANCE>/... (default: shieldpose/v1/...).
    #[arg(long, value_name = "NAME")]
    instance: Option<String>,
    /// Stop after this many cycles.
    #[arg(long, value_name = "N")]
    cycles: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long, value_name = "SECONDS")]
    duration: Option<f64>,
    /// Stop when a replayed log has been delivered completely (default for the demo).
    #[arg(long)]
    exit_at_end: bool,
    /// Show the live view (default for the demo).
    #[arg(long, overrides_with = "no_view")]
    view: bool,
    /// Do not show the live view.
    #[arg(long)]
    no_view: bool,
    /// Demo: replay the built-in log as fast as possible instead of at its recorded pace.
    #[arg(long)]
    fast: bool,
    /// Log filter (tracing's env-filter syntax), e.g. `info`, `shieldposed=debug`.
    #[arg(long, default_value = "info", value_name = "FILTER")]
    log: String,
}

fn main() -> ExitCode {
    let args = Args::parse();
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::try_new(&args.log).unwrap_or_else(|_| "info".into()))
        .with_writer(std::io::stderr)
        .with_target(false)
        .init();
    // iceoryx2 logs through its own logger; keep it to errors unless IOX2_LOG_LEVEL says otherwise
    // (its one warning without a config file is expected for the demo and for tests).
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let is_demo = args.config.is_none();
    let cfg = match &args.config {
        Some(p) => match DaemonConfig::load(p) {
            Ok(c) => c,
            Err(e) => {
                eprintln!("shieldposed: configuration error: {e}");
                return ExitCode::from(2);
            }
        },
        None => demo::config(),
    };
    let mut demo_source = is_demo.then(|| demo::source(!args.fast));
    let opener = if is_demo {
        Box::new(move || {
            demo_source.take().ok_or_else(|| shieldpose_adapters::Error::CandumpOpen {
                path: "built-in demo log".into(),
                source: std::io::Error::other("already replayed"),
            })
        }) as shieldposed::run::SourceOpener
    } else {
        opener_for(&cfg.source)
    };
    let rt_report = rt::apply(&cfg.realtime);
    let mut daemon = match Daemon::new(&cfg, opener, args.instance.as_deref()) {
        Ok(d) => d,
        Err(e) => {
            eprintln!("shieldposed: {e}");
            return ExitCode::from(1);
        }
    };
    if let Some(period) = cfg.realtime.stall_witness {
        match shieldposed::witness::StallWitness::start(period, rt_report.fifo_priority, &rt_report.cpus) {
            Ok(w) => {
                tracing::info!(period_us = period.as_micros() as u64, "stall witness running");
                daemon.attach_witness(w);
            }
            Err(e) => tracing::warn!("realtime.stall_witness_us: not started: {e}"),
        }
    }
    tracing::info!(
        config = %cfg.origin,
        supports = cfg.supports.len(),
        period_ms = cfg.cycle.period.as_secs_f64() * 1e3,
        deadline_us = cfg.cycle.deadline.as_secs_f64() * 1e6,
        realtime = ?rt_report,
        "shieldposed running"
    );
    daemon.notify_ready();
    let show_view = (is_demo || args.view) && !args.no_view;
    let stop = Arc::new(AtomicBool::new(false));
    let viewer = show_view.then(|| {
        let stop = stop.clone();
        let instance = args.instance.clone();
        std::thread::spawn(move || match view::Viewer::new(instance.as_deref()) {
            Ok(v) => v.run(Duration::from_millis(200), None, false, &|| stop.load(Ordering::Relaxed)),
            Err(e) => eprintln!("shieldposed: view: {e}"),
        })
    });
    let limits = RunLimits {
        max_cycles: args.cycles,
        duration: args.duration.map(Duration::from_secs_f64),
        stop_at_source_end: args.exit_at_end || is_demo,
        no_sleep: false,
    };
    let result = daemon.run(limits);
    stop.store(true, Ordering::Relaxed);
    if let Some(v) = viewer {
        let _ = v.join();
    }
    match result {
        Ok(s) => {
            eprintln!(
                "shieldposed: {} cycles, {} frames ({} rejected: unknown id {}, wrong length {}, out of range {}, \
                 fd mismatch {}, error {}, remote {}), cycle work p50 {:.1} us p99 {:.1} us max {:.1} us, \
                 input-to-publish p50 {:.2} ms p99 {:.2} ms, {} deadline misses{}, {} solver failures",
                s.cycles,
                s.frames,
                s.rejected_frames,
                s.rejected_by_kind[0],
                s.rejected_by_kind[1],
                s.rejected_by_kind[2],
                s.rejected_by_kind[3],
                s.rejected_by_kind[4],
                s.rejected_by_kind[5],
                s.work.p50_ns as f64 / 1e3,
                s.work.p99_ns as f64 / 1e3,
                s.work.max_ns as f64 / 1e3,
                s.latency.p50_ns as f64 / 1e6,
                s.latency.p99_ns as f64 / 1e6,
                s.deadline_misses,
                miss_split(&s),
                s.solver_failures
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("shieldposed: {e}");
            ExitCode::from(1)
        }
    }
}

/// How the exit summary splits the deadline misses ([`shieldposed::run::MissCause`]): the
/// platform's (with a stall witness) and the connection upkeep's (always), with the longest
/// upkeep of one cycle.
fn miss_split(s: &shieldposed::run::RunSummary) -> String {
    let stalls = if s.witnessed {
        format!("{} in platform stalls, {:.1} ms stalled, ", s.stalled_misses, s.stalled_ns as f64 / 1e6)
    } else {
        String::new()
    };
    format!(" ({stalls}{} in connection upkeep, longest {:.1} us)", s.connection_misses, s.upkeep_max_ns as f64 / 1e3)
}
