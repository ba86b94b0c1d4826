//! `shieldpose`: the command-line tool of shieldpose.
//!
//! Thin over the libraries: each subcommand parses its arguments, loads the configuration and
//! calls into `shieldpose-kinematics` (and later the other crates).
//!
//! Exit codes: 0 success; 1 the command ran but found a problem it reports (e.g. a pose that is
//! not converged, or a batch with bad rows); 2 usage or configuration error.

mod bench;
mod bridge_cmd;
mod control_cmd;
mod diagnose_cmd;
mod face_cmd;
mod output;
mod solve;
mod statics_cmd;
mod subscribe_cmd;
mod twin;

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

/// Attitude of longwall roof supports from their column lengths.
#[derive(Debug, Parser)]
#[command(name = "shieldpose", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

/// Options every kinematics command takes.
#[derive(Debug, clap::Args)]
pub struct Common {
    /// Support geometry (TOML); default: the paper's support (config/examples/paper-support.toml).
    #[arg(long, value_name = "FILE.toml", global = true)]
    geometry: Option<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long, global = true)]
    json: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Forward (--front/--rear), inverse (--height/--pitch) or batch (--batch) attitude solve.
    Solve(solve::SolveArgs),
    /// Roof-load resultant, link and pin forces from column lengths and pressures.
    Statics(statics_cmd::StaticsArgs),
    /// Time the solvers on an input file (used by bench/peer_fsolve.py).
    Bench(bench::BenchArgs),
    /// Which unmodelled effect explains the rigid model's residuals against a reference (CSV).
    Diagnose(diagnose_cmd::DiagnoseArgs),
    /// Digital twin: simulated supports sending sensor frames (CAN or candump) and a truth log.
    Twin(twin::TwinArgs),
    /// Log the published attitudes (and alarms) to rotated CSV or JSON Lines files.
    Log(subscribe_cmd::LogArgs),
    /// Evaluate the alarm rules on the published attitudes; publish and log raise/clear records.
    Alarm(subscribe_cmd::AlarmArgs),
    /// Live view of all supports, the daemon's statistics and the active alarms.
    Status(subscribe_cmd::StatusArgs),
    /// Column control loop: targets -> set lengths -> raise/lower/hold valve commands.
    Control(control_cmd::ControlArgs),
    /// Set (or clear) a support's target for a running control loop.
    Target(control_cmd::TargetArgs),
    /// Support PC to surface: carry attitudes, alarms and statistics over Zenoh; targets back.
    Bridge(bridge_cmd::BridgeArgs),
    /// Surface service: every PC's attitudes over Zenoh, history in SQLite, the live face web page.
    Face(face_cmd::FaceArgs),
    /// Send (or clear) a support's target through the surface to its support PC's control loop.
    FaceTarget(face_cmd::FaceTargetArgs),
    /// What an identity can see and do on the face network (connection, samples, a target).
    FaceProbe(face_cmd::FaceProbeArgs),
}

/// A failure that decides the exit code.
#[derive(Debug)]
pub enum Failure {
    /// Usage or configuration problem (exit 2).
    Usage(anyhow::Error),
    /// The command ran and reported a problem in its output (exit 1).
    Reported,
}

impl From<anyhow::Error> for Failure {
    fn from(e: anyhow::Error) -> Self {
        Failure::Usage(e)
    }
}

impl From<shieldpose_config::ConfigError> for Failure {
    fn from(e: shieldpose_config::ConfigError) -> Self {
        Failure::Usage(e.into())
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Solve(a) => solve::run(a),
        Command::Statics(a) => statics_cmd::run(a),
        Command::Bench(a) => bench::run(a),
        Command::Twin(a) => twin::run_cmd(a),
        Command::Diagnose(a) => diagnose_cmd::run(a),
        Command::Log(a) => subscribe_cmd::run_log(a),
        Command::Alarm(a) => subscribe_cmd::run_alarm(a),
        Command::Status(a) => subscribe_cmd::run_status(a),
        Command::Control(a) => control_cmd::run_control(a),
        Command::Target(a) => control_cmd::run_target(a),
        Command::Bridge(a) => bridge_cmd::run_bridge(a),
        Command::Face(a) => face_cmd::run_face(a),
        Command::FaceTarget(a) => face_cmd::run_face_target(a),
        Command::FaceProbe(a) => face_cmd::run_face_probe(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Reported) => ExitCode::from(1),
        Err(Failure::Usage(e)) => {
            eprintln!("shieldpose: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
