//! The surface service with simulated support PCs, on one machine, without a daemon or a CAN bus:
//! for trying the page and the API.
//!
//! ```sh
//! cargo run --release -p shieldpose-face --example face_demo -- [--web 127.0.0.1:8080]
//!     [--zenoh-port 7447] [--pcs 2] [--supports 12] [--db /tmp/face-demo.sqlite]
//!     [--hold] [--expect published.json] [--role all|surface|pc] [--pc N]
//! ```
//!
//! Every simulated PC is a Zenoh client over plain TCP on localhost (insecure: a demo only) that
//! declares its liveliness token and publishes, like `shieldpose bridge`, an attitude at 10 Hz
//! (heights and pitches drifting slowly, or constant with `--hold`), daemon statistics at 1 Hz
//! and one alarm (`pitch_head_up` on its second support). `--expect FILE` writes what is
//! published in the format of `tests/face/browser/check.mjs --expect`, so that the page can be
//! checked with the browser test:
//!
//! ```sh
//! node tests/face/browser/check.mjs --url http://127.0.0.1:8080 --expect published.json \
//!     --out /tmp --support-page pc1/2
//! ```
//!
//! `--role surface` runs only the service, `--role pc --pc N` only the N-th simulated PC (from 1),
//! so that a PC can be killed and restarted on its own (the browser test's `--offline-pc`).
//!
//! Ctrl-C stops it.

use std::collections::BTreeMap;
use std::time::Duration;

use shieldpose_bridge::keys::{self, Stream};
use shieldpose_bridge::wire::{self, Stamp};
use shieldpose_config::surface::SurfaceConfig;
use shieldpose_face::wall_clock_ns;
use shieldpose_shm_types::{
    AlarmRecord, AlarmRule, AlarmTransition, DaemonStats, FaceAttitude, NO_CYCLE, SolverOutcome, SupportAttitude,
    SupportStatus,
};

struct Args {
    web: String,
    zenoh_port: u16,
    pcs: u16,
    supports: u16,
    db: String,
    hold: bool,
    expect: Option<String>,
    role: String,
    pc: u16,
}

fn parse_args() -> Result<Args, String> {
    let mut args = Args {
        web: "127.0.0.1:8080".into(),
        zenoh_port: 7447,
        pcs: 2,
        supports: 12,
        db: std::env::temp_dir().join("face-demo.sqlite").display().to_string(),
        hold: false,
        expect: None,
        role: "all".into(),
        pc: 1,
    };
    let mut it = std::env::args().skip(1);
    while let Some(flag) = it.next() {
        let mut value = || it.next().ok_or_else(|| format!("{flag} needs a value"));
        match flag.as_str() {
            "--web" => args.web = value()?,
            "--zenoh-port" => args.zenoh_port = value()?.parse().map_err(|e| format!("--zenoh-port: {e}"))?,
            "--pcs" => args.pcs = value()?.parse().map_err(|e| format!("--pcs: {e}"))?,
            "--supports" => args.supports = value()?.parse().map_err(|e| format!("--supports: {e}"))?,
            "--db" => args.db = value()?,
            "--hold" => args.hold = true,
            "--expect" => args.expect = Some(value()?),
            "--role" => args.role = value()?,
            "--pc" => args.pc = value()?.parse().map_err(|e| format!("--pc: {e}"))?,
            other => return Err(format!("unknown argument {other} (see the example's documentation)")),
        }
    }
    if !(1..=20).contains(&args.pcs) || !(1..=100).contains(&args.supports) {
        return Err("--pcs 1..=20, --supports 1..=100 per PC".into());
    }
    if !["all", "surface", "pc"].contains(&args.role.as_str()) || !(1..=args.pcs).contains(&args.pc) {
        return Err("--role all|surface|pc, --pc 1..=--pcs".into());
    }
    Ok(args)
}

/// Height and pitch of support `id` at time `t` s: spread along the face, 0.03 mm / 0.003 deg
/// away from a display rounding boundary (as the browser test's logs are).
fn pose(id: u16, t: f64, hold: bool) -> (f64, f64) {
    let drift = if hold { 0.0 } else { (t / 20.0 + f64::from(id)).sin() };
    let height = 2100.0 + 17.0 * f64::from(id % 9) + 0.02 + 40.0 * drift;
    let pitch = -1.5 + 0.25 * f64::from(id % 11) + 0.002 + 0.5 * drift;
    (height, pitch)
}

fn alarm_record(sequence: u64, support_id: u16, value: f64) -> AlarmRecord {
    AlarmRecord {
        sequence,
        wall_clock_ns: wall_clock_ns(),
        cycle: NO_CYCLE,
        value,
        limit: 0.5,
        rule: AlarmRule::PitchHeadUp.code(),
        support_id,
        transition: AlarmTransition::Raise.code(),
        reserved0: 0,
        reserved1: 0,
        active_alarms: 1,
        layout_version: shieldpose_shm_types::LAYOUT_VERSION,
    }
}

async fn simulate_pc(face: String, pc: String, ids: Vec<u16>, port: u16, hold: bool) -> Result<(), String> {
    println!("face_demo: simulated {pc} publishing supports {ids:?}");
    let mut config = zenoh::Config::default();
    let set = |c: &mut zenoh::Config, k: &str, v: &str| c.insert_json5(k, v).map_err(|e| format!("{k}: {e}"));
    set(&mut config, "mode", "\"client\"")?;
    set(&mut config, "connect/endpoints", &format!("[\"tcp/127.0.0.1:{port}\"]"))?;
    set(&mut config, "scouting/multicast/enabled", "false")?;
    let session = zenoh::open(config).await.map_err(|e| format!("{pc}: {e}"))?;
    let _token = session
        .liveliness()
        .declare_token(keys::key(&face, &pc, Stream::Alive))
        .await
        .map_err(|e| format!("{pc}: {e}"))?;
    let session_id = wall_clock_ns();
    let start = std::time::Instant::now();
    let mut face_sample = Box::new(FaceAttitude::ZEROED);
    let mut buf = Vec::new();
    let mut tick = tokio::time::interval(Duration::from_millis(100));
    let mut alarm_sent = false;
    for cycle in 0_u64.. {
        tick.tick().await;
        let t = start.elapsed().as_secs_f64();
        face_sample.cycle = cycle;
        face_sample.wall_clock_ns = wall_clock_ns();
        face_sample.supports_in_use = ids.len() as u32;
        for (slot, &id) in ids.iter().enumerate() {
            let (height, pitch) = pose(id, t, hold);
            let mut s = SupportAttitude::unsolved(id);
            s.status = SupportStatus::HELD;
            s.solver_outcome = SolverOutcome::Converged.code();
            s.height_mm = height;
            s.pitch_deg = pitch;
            s.front_column_mm = 1800.0 + 0.3 * (height - 2100.0);
            s.rear_column_mm = 1750.0 + 0.3 * (height - 2100.0);
            s.front_pressure_mpa = 31.5;
            s.rear_pressure_mpa = 30.2;
            s.roof_load_kn = 8200.0;
            face_sample.supports[slot] = s;
        }
        let stamp = Stamp { sequence: cycle, session_id, sent_wall_ns: wall_clock_ns() };
        wire::encode_attitude(stamp, &face_sample, &mut buf);
        session.put(keys::key(&face, &pc, Stream::Attitude), buf.clone()).await.map_err(|e| e.to_string())?;
        if cycle % 10 == 0 {
            let stats = DaemonStats {
                sequence: cycle / 10,
                wall_clock_ns: wall_clock_ns(),
                supports_in_use: ids.len() as u32,
                cycles_total: cycle * 10,
                frames_per_s: 100.0 * 3.0 * ids.len() as f64,
                ..DaemonStats::ZEROED
            };
            wire::encode_stats(Stamp { sequence: cycle / 10, ..stamp }, &stats, &mut buf);
            session.put(keys::key(&face, &pc, Stream::Stats), buf.clone()).await.map_err(|e| e.to_string())?;
        }
        if !alarm_sent && cycle >= 5 && ids.len() > 1 {
            let record = alarm_record(0, ids[1], pose(ids[1], t, hold).1);
            wire::encode_alarm(Stamp { sequence: 0, ..stamp }, &record, &mut buf);
            session.put(keys::key(&face, &pc, Stream::Alarm), buf.clone()).await.map_err(|e| e.to_string())?;
            alarm_sent = true;
        }
    }
    Ok(())
}

fn write_expect(path: &str, args: &Args, layout: &[(String, Vec<u16>)]) -> Result<(), String> {
    let mut supports = BTreeMap::new();
    let mut alarms = Vec::new();
    for (pc, ids) in layout {
        for (i, &id) in ids.iter().enumerate() {
            let (height_mm, pitch_deg) = pose(id, 0.0, true);
            let alarm = (i == 1).then_some("pitch_head_up");
            if let Some(rule) = alarm {
                alarms.push(serde_json::json!({ "rule": rule, "support": id.to_string(), "pc": pc }));
            }
            supports.insert(
                id.to_string(),
                serde_json::json!({ "pc": pc, "height_mm": height_mm, "pitch_deg": pitch_deg, "alarm": alarm }),
            );
        }
    }
    let doc = serde_json::json!({
        "supports": supports,
        "pcs": layout.iter().map(|(pc, _)| pc.clone()).collect::<Vec<_>>(),
        "alarms": alarms,
        "hold": args.hold,
    });
    std::fs::write(path, serde_json::to_string_pretty(&doc).map_err(|e| e.to_string())?)
        .map_err(|e| format!("{path}: {e}"))
}

fn main() -> std::process::ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("face_demo: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let face = "demo";
    let text = format!(
        "[face]\nname = \"{face}\"\n[web]\nlisten = \"{}\"\n[store]\npath = \"{}\"\nhistory_interval_s = 1\n\
         [zenoh]\nlisten = [\"tcp/127.0.0.1:{}\"]\ninsecure = true\n",
        args.web, args.db, args.zenoh_port
    );
    let config = match SurfaceConfig::from_toml_str(&text, "face_demo", None) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("face_demo: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let layout: Vec<(String, Vec<u16>)> = (0..args.pcs)
        .map(|p| (format!("pc{}", p + 1), (1..=args.supports).map(|i| p * args.supports + i).collect()))
        .collect();
    if let Some(path) = &args.expect
        && let Err(e) = write_expect(path, &args, &layout)
    {
        eprintln!("face_demo: {e}");
        return std::process::ExitCode::from(2);
    }
    let runtime = match tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build() {
        Ok(r) => r,
        Err(e) => {
            eprintln!("face_demo: {e}");
            return std::process::ExitCode::FAILURE;
        }
    };
    let (run_surface, run_pcs) = match args.role.as_str() {
        "surface" => (true, layout.len()..layout.len()),
        "pc" => (false, usize::from(args.pc - 1)..usize::from(args.pc)),
        _ => (true, 0..layout.len()),
    };
    if run_surface {
        println!("face_demo: http://{}/ (Ctrl-C stops)", args.web);
    }
    let result = runtime.block_on(async {
        let service = run_surface.then(|| {
            tokio::spawn(async move {
                shieldpose_face::serve(&config, async {
                    let _ = tokio::signal::ctrl_c().await;
                })
                .await
            })
        });
        if run_surface {
            // Give the router a moment to listen before the clients connect (they retry anyway).
            tokio::time::sleep(Duration::from_millis(500)).await;
        }
        let mut pcs = Vec::new();
        for (pc, ids) in layout[run_pcs].iter().cloned() {
            let face = face.to_string();
            let (port, hold) = (args.zenoh_port, args.hold);
            pcs.push(tokio::spawn(async move { simulate_pc(face, pc, ids, port, hold).await }));
        }
        match service {
            Some(service) => service.await.map_err(|e| e.to_string())?.map_err(|e| e.to_string()),
            None => {
                for pc in pcs {
                    pc.await.map_err(|e| e.to_string())??;
                }
                Ok(())
            }
        }
    });
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("face_demo: {e}");
            std::process::ExitCode::FAILURE
        }
    }
}
