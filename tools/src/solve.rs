//! `shieldpose solve`: forward, inverse and batch solves.

use crate::output::{CSV_HEADER, SolveRecord, csv_row};
use crate::{Common, Failure};
use anyhow::{Context, anyhow};
use shieldpose_config::SupportConfig;
use shieldpose_kinematics::{Geometry, Solution, Status, WarmStart};
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;

/// Arguments of `shieldpose solve`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("mode").required(true).args(["front", "height", "batch"])))]
pub struct SolveArgs {
    /// Front column length S1 (mm); with --rear: forward solve.
    #[arg(long, value_name = "MM", requires = "rear", allow_negative_numbers = true)]
    front: Option<f64>,
    /// Rear column length S2 (mm).
    #[arg(long, value_name = "MM", requires = "front", allow_negative_numbers = true)]
    rear: Option<f64>,
    /// Support height (mm, canopy tip above the floor); with --pitch: inverse solve.
    #[arg(long, value_name = "MM", requires = "pitch", allow_negative_numbers = true)]
    height: Option<f64>,
    /// Canopy pitch (deg, positive head-up).
    #[arg(long, value_name = "DEG", requires = "height", allow_negative_numbers = true)]
    pitch: Option<f64>,
    /// CSV with header `front_mm,rear_mm` (forward) or `height_mm,pitch_deg` (inverse); writes one
    /// CSV row per input row to stdout, a status per row (`-` reads stdin).
    #[arg(long, value_name = "FILE.csv")]
    batch: Option<PathBuf>,
    #[command(flatten)]
    common: Common,
}

/// Runs the command.
pub fn run(args: SolveArgs) -> Result<(), Failure> {
    let cfg = SupportConfig::load_or_default(args.common.geometry.as_deref())?;
    let g = cfg.geometry;
    if let Some(path) = &args.batch {
        return batch(&g, path);
    }
    let sol = match (args.front, args.rear, args.height, args.pitch) {
        (Some(f), Some(r), None, None) => g.forward_cold(f, r),
        (None, None, Some(h), Some(p)) => g.inverse(h, p.to_radians()),
        _ => return Err(anyhow!("give either --front and --rear, or --height and --pitch").into()),
    };
    let rec = SolveRecord::new(&g, &sol, cfg.sensors.length_sigma_mm);
    if args.common.json {
        println!("{}", serde_json::to_string_pretty(&rec).map_err(anyhow::Error::from)?);
    } else {
        print_text(&rec);
    }
    if sol.status.is_good() { Ok(()) } else { Err(Failure::Reported) }
}

fn print_text(r: &SolveRecord) {
    println!("status        {}", r.status);
    let (Some(f), Some(rr), Some(h), Some(p), Some(t)) = (r.front_mm, r.rear_mm, r.height_mm, r.pitch_deg, r.theta_rad)
    else {
        println!("(no pose: the mechanism does not close for this input)");
        return;
    };
    println!("front column  {f:.4} mm");
    println!("rear column   {rr:.4} mm");
    println!("height        {h:.4} mm");
    println!("canopy pitch  {p:.4} deg (positive head-up)");
    if let (Some(sh), Some(sp)) = (r.sigma_height_mm, r.sigma_pitch_deg) {
        println!("uncertainty   height +-{sh:.4} mm, pitch +-{sp:.5} deg (1 sigma from the length sensors)");
    }
    let deg: Vec<String> = t.iter().map(|v| format!("{:.4}", v.to_degrees())).collect();
    println!("theta1..8     {} deg", deg.join(" "));
    println!("iterations    {}, residual {:.1e} mm", r.iterations, r.residual_mm);
}

enum Mode {
    Forward { front: usize, rear: usize },
    Inverse { height: usize, pitch: usize },
}

fn batch(g: &Geometry, path: &std::path::Path) -> Result<(), Failure> {
    let reader: Box<dyn BufRead> = if path.as_os_str() == "-" {
        Box::new(BufReader::new(std::io::stdin()))
    } else {
        let f = std::fs::File::open(path).with_context(|| format!("{}: cannot open", path.display()))?;
        Box::new(BufReader::new(f))
    };
    let mut lines = reader.lines();
    let header = lines
        .next()
        .ok_or_else(|| anyhow!("{}: empty file (want a header row)", path.display()))?
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let cols: Vec<String> = header.split(',').map(|c| c.trim().to_ascii_lowercase()).collect();
    let find = |name: &str| cols.iter().position(|c| c == name);
    let mode = match (find("front_mm"), find("rear_mm"), find("height_mm"), find("pitch_deg")) {
        (Some(front), Some(rear), _, _) => Mode::Forward { front, rear },
        (_, _, Some(height), Some(pitch)) => Mode::Inverse { height, pitch },
        _ => {
            return Err(anyhow!(
                "{}: header `{header}` has neither front_mm,rear_mm nor height_mm,pitch_deg",
                path.display()
            )
            .into());
        }
    };
    let stdout = std::io::stdout();
    let mut out = std::io::BufWriter::new(stdout.lock());
    let io = |e: std::io::Error| Failure::Usage(anyhow!("writing output: {e}"));
    writeln!(out, "{CSV_HEADER}").map_err(io)?;
    let mut warm = WarmStart::default();
    let mut row = String::new();
    let mut bad = 0usize;
    for (n, line) in lines.enumerate() {
        let line_no = n + 2;
        let line = line.with_context(|| format!("{}: line {line_no}: cannot read", path.display()))?;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').map(str::trim).collect();
        let num = |i: usize| fields.get(i).and_then(|s| s.parse::<f64>().ok());
        let sol: Option<Solution> = match mode {
            Mode::Forward { front, rear } => num(front).zip(num(rear)).map(|(f, r)| g.forward(f, r, &mut warm)),
            Mode::Inverse { height, pitch } => num(height).zip(num(pitch)).map(|(h, p)| g.inverse(h, p.to_radians())),
        };
        match &sol {
            Some(s) => {
                if s.status != Status::Converged {
                    bad += 1;
                }
                csv_row(&mut row, s.status.as_str(), Some(s));
            }
            None => {
                bad += 1;
                eprintln!(
                    "shieldpose: {}: line {line_no}: not two numbers in the named columns: `{line}`",
                    path.display()
                );
                csv_row(&mut row, "parse_error", None);
            }
        }
        writeln!(out, "{row}").map_err(io)?;
    }
    out.flush().map_err(io)?;
    if bad > 0 {
        eprintln!("shieldpose: {bad} row(s) not converged or not parsed (see the status column)");
    }
    Ok(())
}
