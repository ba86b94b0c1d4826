//! End-to-end tests of `shieldpose log` and `shieldpose alarm`: the real daemon (the
//! `shieldposed` library's cycle loop, in a thread of this test process, replaying a generated
//! candump log at its recorded pace on a private `--instance`), the tool as a child process,
//! and a reference subscriber in this process.
//!
//! - `logger_loses_nothing_1000_cycles`: 1 000 cycles at 100 Hz, 255 supports (every CAN node
//!   id; ids are 1..=255, so 255 is the most a face can have), ~10 s.
//! - `logger_loses_nothing_10000_cycles` (`#[ignore]`, ~100 s): the 10 000 cycles.
//!   `cargo test --release -p shieldpose-tools --test subscribers -- --ignored`.

use iceoryx2::prelude::*;
use shieldpose_config::DaemonConfig;
use shieldpose_shm_types::{AlarmRecord, AlarmRule, AlarmTransition, FaceAttitude, ServiceNames};
use shieldpose_subscribers::record::{FLOAT_COLUMNS, INT_COLUMNS};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

struct Scratch(PathBuf);

impl Scratch {
    fn new(name: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("shieldpose-subs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Candump lines for support `n` at `t`: lengths (um) and pressures (10 kPa), default layout.
fn frames(out: &mut String, t: f64, n: u8, len_mm: [f64; 4], p_mpa: [f64; 4]) {
    let um = |v: f64| ((v * 1000.0).round() as u32).to_le_bytes();
    let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02X}")).collect::<String>();
    let front: Vec<u8> = um(len_mm[0]).into_iter().chain(um(len_mm[1])).collect();
    let rear: Vec<u8> = um(len_mm[2]).into_iter().chain(um(len_mm[3])).collect();
    let p: Vec<u8> = p_mpa.iter().flat_map(|v| ((v * 100.0).round() as u16).to_le_bytes()).collect();
    let _ = writeln!(out, "({t:.6}) can0 {:03X}#{}", 0x180 + u32::from(n), hex(&front));
    let _ = writeln!(out, "({t:.6}) can0 {:03X}#{}", 0x280 + u32::from(n), hex(&rear));
    let _ = writeln!(out, "({t:.6}) can0 {:03X}#{}", 0x380 + u32::from(n), hex(&p));
}

fn daemon_config(dir: &Path, supports: &str, log: &Path, looping: bool, extra: &str) -> DaemonConfig {
    let text = format!(
        "[face]\nsupports = \"{supports}\"\n[source]\nkind = \"candump\"\npath = \"{}\"\npace = \"recorded\"\nloop = {looping}\n{extra}\n",
        log.display()
    );
    DaemonConfig::from_toml_str(&text, "test", Some(dir)).unwrap()
}

/// Runs the daemon in a thread: creates it (services exist when `ready` fires), waits for
/// `go`, runs `cycles` cycles, returns the cycles run.
fn daemon_thread(
    cfg: DaemonConfig,
    instance: String,
    cycles: u64,
) -> (mpsc::Receiver<()>, mpsc::Sender<()>, std::thread::JoinHandle<u64>) {
    let (ready_tx, ready_rx) = mpsc::channel();
    let (go_tx, go_rx) = mpsc::channel::<()>();
    let handle = std::thread::spawn(move || {
        let opener = shieldposed::run::opener_for(&cfg.source);
        let mut daemon = shieldposed::Daemon::new(&cfg, opener, Some(&instance)).unwrap();
        ready_tx.send(()).unwrap();
        go_rx.recv().unwrap();
        let limits = shieldposed::RunLimits { max_cycles: Some(cycles), ..Default::default() };
        daemon.run(limits).unwrap().cycles
    });
    (ready_rx, go_tx, handle)
}

fn spawn_tool(args: &[&str]) -> Child {
    Command::new(env!("CARGO_BIN_EXE_shieldpose"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn shieldpose")
}

fn sigterm_and_wait(child: Child, timeout: Duration) -> (std::process::ExitStatus, String, String) {
    // SAFETY: kill(2) on our own child's pid; no memory is touched.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let start = Instant::now();
    let mut child = child;
    loop {
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if start.elapsed() > timeout {
            let _ = child.kill();
            panic!("the tool did not exit within {timeout:?} of SIGTERM");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = child.wait_with_output().unwrap();
    (out.status, String::from_utf8_lossy(&out.stdout).into_owned(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// Waits until the attitude service of `instance` has `n` subscribers.
fn wait_for_subscribers(node: &Node<ipc::Service>, instance: &str, n: usize) {
    let names = ServiceNames::for_instance(Some(instance));
    let name: ServiceName = names.attitude.as_str().try_into().unwrap();
    let svc = node.service_builder(&name).publish_subscribe::<FaceAttitude>().open().unwrap();
    let start = Instant::now();
    while svc.dynamic_config().number_of_subscribers() < n {
        assert!(start.elapsed() < Duration::from_secs(30), "subscribers did not connect");
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn canonical_bits(v: f64) -> u64 {
    if v.is_nan() { f64::NAN.to_bits() } else { v.to_bits() }
}

/// FNV-1a over a row's values: integers and float bit patterns (NaN canonical).
fn digest(acc: &mut u64, v: u64) {
    for b in v.to_le_bytes() {
        *acc ^= u64::from(b);
        *acc = acc.wrapping_mul(0x100_0000_01b3);
    }
}

const FNV: u64 = 0xcbf2_9ce4_8422_2325;

/// Digest of one published face: per support t_s ns, cycle, id, status, outcome, iterations,
/// times, then every float column.
fn face_digest(face: &FaceAttitude) -> u64 {
    let mut h = FNV;
    for a in face.in_use() {
        for v in [
            face.wall_clock_ns,
            face.cycle,
            u64::from(a.support_id),
            u64::from(a.status.bits),
            u64::from(a.solver_outcome),
            u64::from(a.solver_iterations),
            a.solve_time_ns,
            a.newest_input_ns,
        ] {
            digest(&mut h, v);
        }
        for (_, get) in FLOAT_COLUMNS {
            digest(&mut h, canonical_bits(get(a)));
        }
    }
    h
}

/// Reads every CSV file of `dir` back: per cycle its digest (same order as `face_digest`) and
/// row count.
fn file_digests(dir: &Path) -> (BTreeMap<u64, (u64, usize)>, usize) {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).collect();
    files.retain(|p| p.extension().is_some_and(|e| e == "csv") && !p.to_string_lossy().contains("-alarms-"));
    files.sort();
    let mut per_cycle: BTreeMap<u64, (u64, usize)> = BTreeMap::new();
    let header_want: Vec<&str> = INT_COLUMNS.iter().copied().chain(FLOAT_COLUMNS.iter().map(|c| c.0)).collect();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let mut lines = text.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(header, header_want, "{f:?}");
        for line in lines {
            let cols: Vec<&str> = line.split(',').collect();
            assert_eq!(cols.len(), header.len(), "{line}");
            let (secs, frac) = cols[0].split_once('.').unwrap();
            assert_eq!(frac.len(), 9);
            let t_ns = secs.parse::<u64>().unwrap() * 1_000_000_000 + frac.parse::<u64>().unwrap();
            let cycle: u64 = cols[1].parse().unwrap();
            let entry = per_cycle.entry(cycle).or_insert((FNV, 0));
            digest(&mut entry.0, t_ns);
            digest(&mut entry.0, cycle);
            for c in [2, 3, 5, 6, 7, 8] {
                digest(&mut entry.0, cols[c].parse::<u64>().unwrap());
            }
            for c in &cols[INT_COLUMNS.len()..] {
                let v = if c.is_empty() { f64::NAN } else { c.parse::<f64>().unwrap() };
                digest(&mut entry.0, canonical_bits(v));
            }
            entry.1 += 1;
        }
    }
    (per_cycle, files.len())
}

fn logger_loses_nothing(cycles: u64, name: &str) {
    const SUPPORTS: u8 = 255;
    let dir = Scratch::new(name);
    // A 2 s log, looped: every support's columns move every cycle (so nothing is HELD).
    let mut log = String::new();
    let t0 = 1_700_000_000.0;
    for k in 0..200 {
        let t = t0 + f64::from(k) * 0.01;
        for n in 1..=SUPPORTS {
            let s = 1800.0 + f64::from(n) + f64::from(k);
            frames(&mut log, t, n, [s + 0.5, s - 0.5, s - 3.0, s - 3.2], [25.0, 25.1, 24.0, 24.2]);
        }
    }
    let log_path = dir.0.join("face.log");
    std::fs::write(&log_path, log).unwrap();
    let cfg = daemon_config(&dir.0, &format!("1-{SUPPORTS}"), &log_path, true, "[cycle]\nperiod_ms = 10.0\n");
    let instance = format!("t{}{name}", std::process::id());
    let out = dir.0.join("out");
    let (ready, go, daemon) = daemon_thread(cfg, instance.clone(), cycles);
    ready.recv().unwrap();
    let logger = spawn_tool(&["log", "--out", out.to_str().unwrap(), "--instance", &instance, "--format", "csv"]);
    // The reference subscriber: what was published.
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    let names = ServiceNames::for_instance(Some(&instance));
    let att: ServiceName = names.attitude.as_str().try_into().unwrap();
    let reference = node
        .service_builder(&att)
        .publish_subscribe::<FaceAttitude>()
        .open()
        .unwrap()
        .subscriber_builder()
        .buffer_size(128)
        .create()
        .unwrap();
    wait_for_subscribers(&node, &instance, 2);
    go.send(()).unwrap();
    let mut published: BTreeMap<u64, (u64, usize)> = BTreeMap::new();
    let drain = |published: &mut BTreeMap<u64, (u64, usize)>| {
        while let Some(s) = reference.receive().unwrap() {
            published.insert(s.cycle, (face_digest(&s), s.in_use().len()));
        }
    };
    while !daemon.is_finished() {
        drain(&mut published);
        std::thread::sleep(Duration::from_millis(2));
    }
    let ran = daemon.join().unwrap();
    drain(&mut published);
    assert_eq!(ran, cycles);
    assert_eq!(published.len() as u64, cycles, "the reference subscriber lost samples");
    // Every sample is in the logger's buffer once `send` returned; SIGTERM: drain, flush, exit 0.
    let (status, stdout, stderr) = sigterm_and_wait(logger, Duration::from_secs(20));
    assert!(status.success(), "logger exit {status:?}\n{stderr}");
    let summary = stdout.lines().last().unwrap_or_default().to_string();
    eprintln!("logger: {summary}");
    assert!(summary.contains(" lost 0 "), "{summary}\n{stderr}");
    assert!(!stderr.contains("lost attitude samples"), "{stderr}");
    let (written, files) = file_digests(&out);
    let rows: usize = written.values().map(|v| v.1).sum();
    eprintln!("cycles {cycles}, rows {rows}, files {files}");
    assert_eq!(rows as u64, cycles * u64::from(SUPPORTS));
    assert_eq!(written.len(), published.len());
    for (cycle, want) in &published {
        assert_eq!(written.get(cycle), Some(want), "cycle {cycle} differs from what was published");
    }
}

#[test]
fn logger_loses_nothing_1000_cycles() {
    logger_loses_nothing(1000, "log1k");
}

#[test]
#[ignore = "100 s: the issue's 10 000 cycles at 100 Hz; run with --ignored"]
fn logger_loses_nothing_10000_cycles() {
    logger_loses_nothing(10_000, "log10k");
}

/// A pressure drop on support 2 and a silenced CAN node (support 3) raise and clear their
/// alarms; the daemon stopping raises "daemon gone", a daemon coming back clears it. Support 1
/// stays healthy and raises nothing.
#[test]
fn alarm_end_to_end_pressure_drop_silenced_node_daemon_gone() {
    let dir = Scratch::new("alarm");
    let mut log = String::new();
    let t0 = 1_700_000_000.0;
    for k in 0..400 {
        let t = t0 + f64::from(k) * 0.01;
        let drop = (100..200).contains(&k);
        for n in 1..=3u8 {
            if n == 3 && drop {
                continue; // node 3 silent for 1 s
            }
            let p = if n == 2 && drop { 12.0 } else { 25.0 };
            frames(&mut log, t, n, [2000.0, 2000.0, 2000.0, 2000.0], [p, p, p, p]);
        }
    }
    let log_path = dir.0.join("face.log");
    std::fs::write(&log_path, log).unwrap();
    let cfg = daemon_config(&dir.0, "1-3", &log_path, false, "[cycle]\nstale_ms = 100.0\n");
    let mut rules = String::from("[debounce]\nraise_after_ms = 200\nclear_after_ms = 300\n");
    for off in [
        "height_low",
        "height_high",
        "pitch_head_up",
        "pitch_low_head",
        "twist",
        "yield",
        "tip_loading",
        "heel_loading",
        "solver_failure",
        "deadline_miss",
    ] {
        let _ = writeln!(rules, "[rules.{off}]\nenabled = false");
    }
    rules.push_str("[rules.stale_sensor]\nraise_after_ms = 200\nclear_after_ms = 300\n");
    rules.push_str("[rules.daemon_gone]\ntimeout_cycles = 30\nclear_after_ms = 300\n");
    let alarm_toml = dir.0.join("alarm.toml");
    std::fs::write(&alarm_toml, rules).unwrap();
    let instance = format!("t{}alarm", std::process::id());

    let (ready, go, daemon) = daemon_thread(cfg.clone(), instance.clone(), 400);
    ready.recv().unwrap();
    let tool = spawn_tool(&["alarm", "--config", alarm_toml.to_str().unwrap(), "--instance", &instance]);
    let node = NodeBuilder::new().signal_handling_mode(SignalHandlingMode::Disabled).create::<ipc::Service>().unwrap();
    wait_for_subscribers(&node, &instance, 1);
    let names = ServiceNames::for_instance(Some(&instance));
    let alarm_name: ServiceName = names.alarm.as_str().try_into().unwrap();
    let start = Instant::now();
    let records = loop {
        if let Ok(svc) = node.service_builder(&alarm_name).publish_subscribe::<AlarmRecord>().open() {
            break svc.subscriber_builder().buffer_size(64).create().unwrap();
        }
        assert!(start.elapsed() < Duration::from_secs(20), "no alarm service");
        std::thread::sleep(Duration::from_millis(10));
    };
    go.send(()).unwrap();
    let mut got: Vec<AlarmRecord> = Vec::new();
    let collect = |got: &mut Vec<AlarmRecord>| {
        while let Some(r) = records.receive().unwrap() {
            got.push(*r);
        }
    };
    while !daemon.is_finished() {
        collect(&mut got);
        std::thread::sleep(Duration::from_millis(5));
    }
    assert_eq!(daemon.join().unwrap(), 400);
    // Daemon gone: within 0.3 s (30 cycles) plus a tick.
    let has = |got: &[AlarmRecord], rule: AlarmRule, support: u16, t: AlarmTransition| {
        got.iter().any(|r| r.rule() == Some(rule) && r.support_id == support && r.transition() == Some(t))
    };
    let start = Instant::now();
    while !has(&got, AlarmRule::DaemonGone, 0, AlarmTransition::Raise) {
        assert!(start.elapsed() < Duration::from_secs(5), "daemon gone not raised: {got:?}");
        collect(&mut got);
        std::thread::sleep(Duration::from_millis(5));
    }
    // The daemon comes back (same instance): cleared after 0.3 s of samples.
    let log2 = dir.0.join("face2.log");
    let mut text = String::new();
    for k in 0..100 {
        for n in 1..=3u8 {
            frames(&mut text, t0 + f64::from(k) * 0.01, n, [2000.0; 4], [25.0; 4]);
        }
    }
    std::fs::write(&log2, text).unwrap();
    let cfg2 = daemon_config(&dir.0, "1-3", &log2, false, "[cycle]\nstale_ms = 100.0\n");
    let (ready, go, daemon) = daemon_thread(cfg2, instance.clone(), 100);
    ready.recv().unwrap();
    go.send(()).unwrap();
    assert_eq!(daemon.join().unwrap(), 100);
    let start = Instant::now();
    while !has(&got, AlarmRule::DaemonGone, 0, AlarmTransition::Clear) {
        assert!(start.elapsed() < Duration::from_secs(5), "daemon gone not cleared: {got:?}");
        collect(&mut got);
        std::thread::sleep(Duration::from_millis(5));
    }
    let (status, stdout, stderr) = sigterm_and_wait(tool, Duration::from_secs(10));
    assert!(status.success(), "{status:?}\n{stderr}");
    eprintln!("alarm: {}", stdout.trim());
    for r in &got {
        eprintln!(
            "record {} {:?} support {} {:?} value {} limit {} active {}",
            r.sequence,
            r.rule(),
            r.support_id,
            r.transition(),
            r.value,
            r.limit,
            r.active_alarms
        );
    }
    for (rule, support) in [(AlarmRule::NotSet, 2), (AlarmRule::StaleSensor, 3), (AlarmRule::DaemonGone, 0)] {
        let seq: Vec<AlarmTransition> = got
            .iter()
            .filter(|r| r.rule() == Some(rule) && r.support_id == support)
            .filter_map(AlarmRecord::transition)
            .collect();
        assert_eq!(seq, [AlarmTransition::Raise, AlarmTransition::Clear], "{rule:?} support {support}: {got:?}");
    }
    assert!(got.iter().all(|r| r.support_id != 1), "healthy support 1 raised: {got:?}");
    assert!(stderr.contains("ALARM raised"), "tracing output missing: {stderr}");
    let not_set = got.iter().find(|r| r.rule() == Some(AlarmRule::NotSet)).unwrap();
    assert_eq!((not_set.value, not_set.limit), (12.0, 20.0));
}
