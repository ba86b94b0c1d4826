//! `shieldpose twin`: runs a digital-twin scenario (`shieldpose_sim`), sending the supports'
//! sensor frames to a CAN interface or a candump log, and the true pose to a truth CSV.
//!
//! On an interface the twin also listens for valve command frames (0x480 + node, proposed in
//! `shieldpose_sim::valve`) and applies them at the next frame period.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, anyhow};
use shieldpose_adapters::{
    CandumpWriter, ReceivedFrame, Sink, SocketCanOptions, SocketCanSink, SocketCanSource, Source,
};
use shieldpose_config::SupportConfig;
use shieldpose_sim::{TruthWriter, Twin};

use crate::{Common, Failure};

/// Arguments of `shieldpose twin`.
#[derive(Debug, clap::Args)]
pub struct TwinArgs {
    /// Scenario file (config/examples/twin-*.toml).
    #[arg(long, value_name = "FILE.toml")]
    scenario: PathBuf,
    /// Write the sensor frames as a candump log (default: stdout when no --interface).
    #[arg(long, value_name = "candump.log", conflicts_with = "interface")]
    out: Option<PathBuf>,
    /// Send the sensor frames on this SocketCAN interface (e.g. vcan0) and read valve frames.
    #[arg(long, value_name = "IFACE")]
    interface: Option<String>,
    /// Interface name written into the candump log.
    #[arg(long, value_name = "NAME", default_value = "can0")]
    log_interface: String,
    /// Write the truth log (CSV: t_s, support, s_front_mm, ..., h_meas_mm, pitch_meas_deg, ...).
    #[arg(long, value_name = "truth.csv")]
    truth: Option<PathBuf>,
    /// Simulated duration (s), overriding the scenario's.
    #[arg(long, value_name = "S")]
    duration: Option<f64>,
    /// Pace the frames in real time (default: as fast as possible).
    #[arg(long)]
    realtime: bool,
    #[command(flatten)]
    common: Common,
}

enum Output {
    Log(CandumpWriter<Box<dyn Write>>),
    Can(SocketCanSink, SocketCanSource),
}

/// Runs the command.
pub fn run_cmd(args: TwinArgs) -> Result<(), Failure> {
    let support = SupportConfig::load_or_default(args.common.geometry.as_deref())?;
    let mut scenario = shieldpose_config::twin::load(&args.scenario)?;
    if let Some(d) = args.duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(Failure::Usage(anyhow!("--duration must be positive (got {d})")));
        }
        scenario.duration_s = d;
    }
    let mut twin = Twin::new(scenario, &support.geometry).context("cannot start the twin")?;
    let mut output = match (&args.interface, &args.out) {
        (Some(iface), _) => {
            let sink = SocketCanSink::open(iface, false).with_context(|| format!("cannot send on {iface}"))?;
            let options = SocketCanOptions { error_frames: false, ..SocketCanOptions::default() };
            let source = SocketCanSource::open(iface, options).with_context(|| format!("cannot read {iface}"))?;
            Output::Can(sink, source)
        }
        (None, Some(path)) => {
            let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
            let writer: Box<dyn Write> = Box::new(BufWriter::new(file));
            Output::Log(CandumpWriter::new(writer, args.log_interface.clone()))
        }
        (None, None) => {
            let writer: Box<dyn Write> = Box::new(BufWriter::new(std::io::stdout().lock()));
            Output::Log(CandumpWriter::new(writer, args.log_interface.clone()))
        }
    };
    let mut truth = match &args.truth {
        Some(path) => {
            let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
            Some(TruthWriter::new(BufWriter::new(file)).context("cannot write the truth log")?)
        }
        None => None,
    };
    let start_ns = twin.scenario().start_time_ns;
    let wall_start = Instant::now();
    let mut valve_frames = [ReceivedFrame::EMPTY; 64];
    let (mut frames, mut rows) = (Vec::new(), Vec::new());
    let mut truth_rows = 0_u64;
    while !twin.is_finished() {
        let t_ns = twin.next_frame_ns();
        // Valve commands received so far act from this period on.
        if let Output::Can(_, source) = &mut output {
            loop {
                let n = source.poll(&mut valve_frames).context("reading valve frames")?;
                for f in &valve_frames[..n] {
                    twin.accept_frame(&f.frame);
                }
                if n < valve_frames.len() {
                    break;
                }
            }
        }
        frames.clear();
        rows.clear();
        twin.step_frame(&mut frames, Some(&mut rows));
        if args.realtime {
            let due = wall_start + Duration::from_nanos(t_ns.saturating_sub(start_ns));
            if let Some(wait) = due.checked_duration_since(Instant::now()) {
                std::thread::sleep(wait);
            }
        }
        for frame in &frames {
            match &mut output {
                Output::Log(writer) => writer.write_received(frame).context("writing the candump log")?,
                Output::Can(sink, _) => sink.send(&frame.frame).context("sending a frame")?,
            }
        }
        if let Some(w) = truth.as_mut() {
            for row in &rows {
                w.write(row).context("writing the truth log")?;
            }
        }
        truth_rows += rows.len() as u64;
    }
    if let Output::Log(writer) = &mut output {
        writer.flush().context("cannot flush the candump log")?;
    }
    if let Some(w) = truth {
        w.finish().context("cannot flush the truth log")?;
    }
    let stats = twin.stats();
    eprintln!(
        "shieldpose twin: {} supports, {:.1} s simulated, {} frames sent, {} dropped, {} truth rows, {} solves, {} solve failures",
        twin.scenario().supports,
        twin.time_s(),
        stats.frames_sent,
        stats.frames_dropped,
        truth_rows,
        stats.solves,
        stats.solve_failures
    );
    if stats.solve_failures > 0 { Err(Failure::Reported) } else { Ok(()) }
}
