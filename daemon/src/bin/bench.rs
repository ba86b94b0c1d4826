//! `shieldposed-bench`: the daemon's benchmark figures, printed (not a test: timings vary with
//! the machine; the tests check behaviour).
//!
//! 1. Cycle work time (drain, decode, solve, statics, publish, notify) for 1, 64 and 255 supports
//!    with every support's inputs changing every cycle (the worst case), p50/p99/max, twice: with
//!    binary frames handed over from memory (the engine's work for what a SocketCAN read loop
//!    delivers; the reads themselves are not in it, this host has no CAN) and with the candump
//!    text log replayed (every line parsed each cycle, as `cargo run` and the replay tests do).
//!    Beside each, a same-run control: a fixed register-only computation about as long as the
//!    cycle's median, run after every cycle; its spread is the platform's (on a VM, the
//!    hypervisor's), which bounds what any cycle of that length can reach at p99.
//! 2. Frame-to-subscriber latency with replay as fast as possible, measured in a subscriber
//!    process woken by the event service, side by side in the same run with a bare iceoryx2
//!    publish-to-subscribe of the same 64 KiB payload: the ratio is the daemon's overhead. Also
//!    against the bare figure plus the daemon's own work in those cycles (timed around the same
//!    calls), the form of the target (within 2x of bare iceoryx2 plus the solve).
//! 3. A paced run at 100 Hz with 256 supports changing every cycle: deadline misses, CPU use of
//!    the cycle thread, and the frame rate that fits in 5 % of one core; peak RSS. With `--fifo` and
//!    `--cpu`, a stall witness beside it tells the platform's misses from the work's; a fixed
//!    control timed after each cycle shows whether the processor ran slowly after a missed one.
//!
//! `cargo run --release -p shieldposed --bin shieldposed-bench -- [--paced-cycles N] [--fifo PRIO]
//! [--cpu N [--witness-us N]] [--cycle-only | --latency-only | --paced-only] [--supports 1|64|255]
//! [--feed memory|candump]`
//! (`--cpu N` with `--fifo`: pinned to CPU N; `--cycle-only`: the cycle work figures of 1 only;
//! `--latency-only`: the latency figures of 2 only; `--paced-only`: the paced run of 3 only;
//! `--supports`, `--feed`: only those of 1, and `--feed` the paced run's feed (default candump);
//! `--witness-us`: the paced run's stall-witness period, default 500). The daemon's warnings go
//! to stderr: each deadline miss with its phases, at most one line a second.

use iceoryx2::prelude::*;
use shieldpose_adapters::{CandumpOptions, CandumpSource, Clock, Pace, Source, SystemClock};
use shieldpose_config::DaemonConfig;
use shieldpose_shm_types::{FaceAttitude, PublishEvent, ServiceNames};
use shieldposed::bench_feed::{MemoryFrames, log_for};
use shieldposed::histogram::Histogram;
use shieldposed::run::{Daemon, SourceOpener};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn wall_ns() -> u64 {
    SystemClock.now_ns()
}

/// Where the bench daemon's frames come from.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Feed {
    /// The candump text log, replayed as fast as possible (parsing every line each cycle).
    Candump,
    /// The same frames parsed once at start and handed over from memory with a fresh receive
    /// timestamp: binary frames, as a SocketCAN read loop hands them to the engine. The reads
    /// themselves (`recvmmsg` batches) are not in this figure; there is no CAN on the host.
    Memory,
}

fn daemon(supports: u32, period_ms: f64, instance: &str) -> Daemon {
    daemon_fed(supports, period_ms, instance, Feed::Candump)
}

fn daemon_fed(supports: u32, period_ms: f64, instance: &str, feed: Feed) -> Daemon {
    let text = format!(
        "[face]\nsupports = \"1-{supports}\"\n[source]\nkind = \"socketcan\"\ninterface = \"unused0\"\n\
         [cycle]\nperiod_ms = {period_ms}\ndeadline_us = {}\nmax_frames_per_cycle = {}\n",
        (period_ms * 1000.0 * 0.2).min(2000.0),
        3 * supports
    );
    let cfg = DaemonConfig::from_toml_str(&text, "bench", None).expect("bench config");
    let log = log_for(supports, 200);
    let opener: SourceOpener = match feed {
        Feed::Candump => Box::new(move || {
            let opts = CandumpOptions { pace: Pace::AsFastAsPossible, looping: true, ..CandumpOptions::default() };
            Ok(Box::new(CandumpSource::from_reader(std::io::Cursor::new(log.as_bytes()), "bench", opts))
                as Box<dyn Source>)
        }),
        Feed::Memory => {
            let frames = MemoryFrames::from_log(log);
            Box::new(move || Ok(Box::new(frames.clone()) as Box<dyn Source>))
        }
    };
    Daemon::new(&cfg, opener, Some(instance)).expect("daemon")
}

fn us(ns: u64) -> f64 {
    ns as f64 / 1e3
}

/// p50, p99 and max of a set of durations (ns), exact.
struct Percentiles {
    p50_ns: u64,
    p99_ns: u64,
    max_ns: u64,
}

impl Percentiles {
    fn of(times: &mut [u64]) -> Self {
        times.sort_unstable();
        let at = |q: f64| times.get(((times.len() as f64 * q).ceil() as usize).saturating_sub(1)).copied();
        Percentiles { p50_ns: at(0.5).unwrap_or(0), p99_ns: at(0.99).unwrap_or(0), max_ns: at(1.0).unwrap_or(0) }
    }
}

/// A fixed register-only computation (a dependent chain of `rounds` multiply-adds, no memory
/// traffic, no system call): the same-run control for the cycle's tail. Every run of it is the
/// same work, so whatever spreads its times (interrupts, the hypervisor taking the vCPU, frequency
/// changes) is the platform's, not the daemon's.
#[inline(never)]
fn control_work(rounds: u64) -> f64 {
    let (a, b) = (std::hint::black_box(0.999_999_9), std::hint::black_box(1e-7));
    let mut x = std::hint::black_box(1.0_f64);
    for _ in 0..rounds {
        x = x * a + b;
    }
    x
}

/// Rounds of [`control_work`] that take about `target_ns` here, from one timed probe.
fn control_rounds(target_ns: u64) -> u64 {
    let probe = 100_000;
    let t = Instant::now();
    std::hint::black_box(control_work(probe));
    (probe as f64 * target_ns as f64 / t.elapsed().as_nanos().max(1) as f64) as u64
}

/// The value after `--name` on the command line, if given.
fn flag<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter().position(|a| a == name).and_then(|i| args.get(i + 1)).map(String::as_str)
}

fn cycle_work(supports: u32, feed: Feed) {
    let mut d = daemon_fed(supports, 10.0, &format!("bw{}x{supports}", std::process::id()), feed);
    // Exact percentiles (sorted samples), not the daemon's histogram: its 10 us buckets above
    // 100 us are too coarse to tell a 5 % change at 255 supports. Reserved before the cycles run.
    let mut times: Vec<u64> = Vec::with_capacity(10_000);
    let mut control: Vec<u64> = Vec::with_capacity(10_000);
    let mut warm: Vec<u64> = Vec::with_capacity(300);
    for _ in 0..300 {
        let t = Instant::now();
        d.cycle().unwrap();
        warm.push(t.elapsed().as_nanos() as u64);
    }
    // The control takes about as long as a cycle's median: calibrated on the warm-up's.
    let rounds = control_rounds(Percentiles::of(&mut warm).p50_ns.max(1_000));
    for _ in 0..10_000 {
        let t = Instant::now();
        let s = d.cycle().unwrap();
        times.push(t.elapsed().as_nanos() as u64);
        assert_eq!(s.solved, supports, "every support changes every cycle");
        // Interleaved with the cycles, so both see the same minutes of the machine.
        let t = Instant::now();
        std::hint::black_box(control_work(rounds));
        control.push(t.elapsed().as_nanos() as u64);
    }
    let s = Percentiles::of(&mut times);
    let c = Percentiles::of(&mut control);
    let fed = match feed {
        Feed::Candump => "candump text",
        Feed::Memory => "binary frames",
    };
    println!(
        "cycle work, {supports:>3} supports, {fed:>13} (all changing, 10 000 cycles): p50 {:7.1} us  p99 {:7.1} us  max {:7.1} us  ({:.2} us per support at p50)",
        us(s.p50_ns),
        us(s.p99_ns),
        us(s.max_ns),
        us(s.p50_ns) / f64::from(supports)
    );
    println!(
        "  control, fixed register-only work interleaved:        p50 {:7.1} us  p99 {:7.1} us  max {:7.1} us  (p99/p50 {:.2} vs the cycle's {:.2})",
        us(c.p50_ns),
        us(c.p99_ns),
        us(c.max_ns),
        c.p99_ns as f64 / c.p50_ns.max(1) as f64,
        s.p99_ns as f64 / s.p50_ns.max(1) as f64
    );
}

/// The subscriber side (a child process): waits on the event service, receives, records
/// `receive time - stamp`, where the stamp is the newest frame's receive time (daemon) or the
/// publisher's timestamp (bare), and prints p50/p99 in ns.
fn subscriber(instance: &str, count: usize, bare: bool) {
    let names = ServiceNames::for_instance(Some(instance));
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let start = Instant::now();
    let (svc, event) = loop {
        let a = node
            .service_builder(&names.attitude.as_str().try_into().unwrap())
            .publish_subscribe::<FaceAttitude>()
            .open();
        let e = node.service_builder(&names.event.as_str().try_into().unwrap()).event().open();
        if let (Ok(a), Ok(e)) = (a, e) {
            break (a, e);
        }
        assert!(start.elapsed() < Duration::from_secs(10), "no publisher");
        std::thread::sleep(Duration::from_millis(2));
    };
    let sub = svc.subscriber_builder().buffer_size(16).create().unwrap();
    let listener = event.listener_builder().create().unwrap();
    println!("ready");
    let mut h = Histogram::new();
    while (h.samples() as usize) < count {
        let _ = listener.timed_wait(|_| {}, Duration::from_secs(5)).unwrap();
        while let Ok(Some(s)) = sub.receive() {
            let now = wall_ns();
            let stamp = if bare { s.wall_clock_ns } else { s.newest_frame_ns };
            if stamp > 0 && now >= stamp {
                h.record(now - stamp);
            }
        }
    }
    let s = h.summary();
    println!("{} {}", s.p50_ns, s.p99_ns);
}

fn spawn_subscriber(instance: &str, count: usize, bare: bool) -> std::process::Child {
    let mut c = Command::new(std::env::current_exe().unwrap());
    c.arg("--subscribe").arg(instance).arg(count.to_string());
    if bare {
        c.arg("--bare");
    }
    c.stdout(Stdio::piped()).spawn().unwrap()
}

fn read_result(child: std::process::Child) -> (u64, u64) {
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().last().unwrap_or("0 0");
    let mut it = line.split_whitespace().map(|v| v.parse::<u64>().unwrap_or(0));
    (it.next().unwrap_or(0), it.next().unwrap_or(0))
}

fn latency(supports: u32) {
    let count = 3000;
    // The daemon: 1 ms cycles, replay as fast as possible (frames stamped at poll time).
    let inst = format!("bl{}", std::process::id());
    let mut d = daemon(supports, 1.0, &inst);
    let child = spawn_subscriber(&inst, count, false);
    std::thread::sleep(Duration::from_millis(300));
    let mut next = Instant::now();
    // The cycles' own work, timed around the same calls whose samples the subscriber measures:
    // the target is the bare publish-to-subscribe plus this (the solve, decode and write).
    let mut work: Vec<u64> = Vec::with_capacity(count + 500);
    for _ in 0..count + 500 {
        let t = Instant::now();
        d.cycle().unwrap();
        work.push(t.elapsed().as_nanos() as u64);
        next += Duration::from_millis(1);
        if let Some(w) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
    }
    let ours = read_result(child);
    drop(d);
    // Bare iceoryx2: the same payload, stamped, sent and notified at the same rate.
    let inst = format!("bb{}", std::process::id());
    let names = ServiceNames::for_instance(Some(&inst));
    let node = NodeBuilder::new().create::<ipc::Service>().unwrap();
    let svc = node
        .service_builder(&names.attitude.as_str().try_into().unwrap())
        .publish_subscribe::<FaceAttitude>()
        .subscriber_max_buffer_size(16)
        .open_or_create()
        .unwrap();
    let event = node.service_builder(&names.event.as_str().try_into().unwrap()).event().open_or_create().unwrap();
    let publisher = svc.publisher_builder().create().unwrap();
    let notifier = event.notifier_builder().create().unwrap();
    let child = spawn_subscriber(&inst, count, true);
    std::thread::sleep(Duration::from_millis(300));
    let mut next = Instant::now();
    for k in 0..count + 500 {
        let mut sample = publisher.loan_uninit().unwrap();
        let face = FaceAttitude::init_in_place(sample.payload_mut());
        face.cycle = k as u64;
        face.supports_in_use = supports;
        face.wall_clock_ns = wall_ns();
        // SAFETY: initialised by init_in_place.
        unsafe { sample.assume_init() }.send().unwrap();
        notifier.notify_with_custom_event_id(EventId::new(PublishEvent::Attitude.event_id())).unwrap();
        next += Duration::from_millis(1);
        if let Some(w) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
    }
    let bare = read_result(child);
    let w = Percentiles::of(&mut work);
    println!(
        "frame-to-subscriber latency, {supports} supports, 1 kHz: shieldposed p50 {:.1} us p99 {:.1} us | bare iceoryx2 \
         publish-to-subscribe p50 {:.1} us p99 {:.1} us | ratio p50 {:.2} p99 {:.2}",
        us(ours.0),
        us(ours.1),
        us(bare.0),
        us(bare.1),
        ours.0 as f64 / bare.0.max(1) as f64,
        ours.1 as f64 / bare.1.max(1) as f64
    );
    println!(
        "  against bare + the same cycles' work (p50 {:.1} us, p99 {:.1} us): p50 {:.2}x, p99 {:.2}x (target: within 2x)",
        us(w.p50_ns),
        us(w.p99_ns),
        ours.0 as f64 / (bare.0 + w.p50_ns).max(1) as f64,
        ours.1 as f64 / (bare.1 + w.p99_ns).max(1) as f64
    );
}

/// CPU time of the calling thread (the cycle's): the stall witness's wake-ups, when it runs, are
/// not the daemon's work and stay out of the CPU share.
fn cpu_ns() -> u64 {
    // SAFETY: getrusage writes into the struct it is given.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
    let t = |tv: libc::timeval| tv.tv_sec as u64 * 1_000_000_000 + tv.tv_usec as u64 * 1000;
    t(ru.ru_utime) + t(ru.ru_stime)
}

fn peak_rss_kib() -> u64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("VmHWM:")).map(|l| l.to_string()))
        .and_then(|l| l.split_whitespace().nth(1).and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// The paced run. With `rt` (the SCHED_FIFO priority and the one CPU the bench is pinned to) a
/// stall witness runs beside it (as `realtime.stall_witness_us` does in the daemon), and the
/// misses are split into the platform's (the witnessed stall accounts for the overrun) and the
/// work's. A short fixed control after each cycle shows, for each missed one, whether the
/// processor itself was running slowly then.
fn paced(supports: u32, cycles: u64, rt: Option<(u8, usize)>, witness_us: u64, feed: Feed) {
    let mut d = daemon_fed(supports, 10.0, &format!("bp{}", std::process::id()), feed);
    let witnessed = rt.is_some_and(|(prio, cpu)| {
        match shieldposed::witness::StallWitness::start(Duration::from_micros(witness_us), Some(prio), &[cpu]) {
            Ok(w) => {
                d.attach_witness(w);
                true
            }
            Err(e) => {
                println!("stall witness not started: {e}");
                false
            }
        }
    });
    d.cycle().unwrap();
    // A fixed control right after each cycle (register-only, about 20 us): after a missed cycle,
    // the control running as slow as the cycle points at the platform (the vCPU running slowly,
    // in slices too short for the witness), the control at its usual speed at the work.
    let rounds = control_rounds(20_000);
    let mut control: Vec<u64> = Vec::with_capacity(cycles as usize);
    let mut missed: Vec<(u64, u64)> = Vec::with_capacity(64);
    let mut control_ns = 0;
    let before = d.summary();
    let cpu0 = cpu_ns();
    let t0 = Instant::now();
    let frames0 = d.engine().counters().frames;
    let mut next = Instant::now();
    let mut misses = 0;
    let mut h = Histogram::new();
    for _ in 0..cycles {
        let t = Instant::now();
        d.cycle().unwrap();
        let w = t.elapsed();
        h.record(w.as_nanos() as u64);
        let t = Instant::now();
        std::hint::black_box(control_work(rounds));
        let c = t.elapsed().as_nanos() as u64;
        control.push(c);
        control_ns += c;
        if w > Duration::from_millis(2) {
            misses += 1;
            if missed.len() < missed.capacity() {
                missed.push((w.as_nanos() as u64, c));
            }
        }
        next += Duration::from_millis(10);
        if let Some(w) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(w);
        }
    }
    let wall = t0.elapsed().as_secs_f64();
    // The cycle thread's own share: the controls' time taken out.
    let cpu = (cpu_ns() - cpu0).saturating_sub(control_ns) as f64 / 1e9;
    let frames = (d.engine().counters().frames - frames0) as f64;
    let share = cpu / wall;
    let s = h.summary();
    println!(
        "paced 100 Hz, {supports} supports all changing, {}, {cycles} cycles ({wall:.1} s): {misses} deadline misses (2 ms), \
         work p99 {:.1} us max {:.1} us; {:.0} frames/s at {:.1} % of one core (the cycle thread) -> {:.0} frames/s fit in 5 %; peak RSS {} KiB",
        if feed == Feed::Memory { "binary frames" } else { "candump text" },
        us(s.p99_ns),
        us(s.max_ns),
        frames / wall,
        100.0 * share,
        frames / wall * 0.05 / share.max(1e-9),
        peak_rss_kib()
    );
    let c = Percentiles::of(&mut control);
    let after: Vec<String> = missed
        .iter()
        .map(|&(w, c_ns)| format!("{:.2} ms: x{:.1}", w as f64 / 1e6, c_ns as f64 / c.p50_ns.max(1) as f64))
        .collect();
    println!(
        "  control (fixed register-only work right after each cycle): p50 {:.1} us p99 {:.1} us; after each missed cycle, over its p50: [{}]",
        us(c.p50_ns),
        us(c.p99_ns),
        after.join(", ")
    );
    if witnessed {
        let after = d.summary();
        println!(
            "  stall witness ({witness_us} us, one priority above, same CPU): the daemon counted {} misses, {} of them the \
             platform's (held off {:.1} ms in all during the run)",
            after.deadline_misses - before.deadline_misses,
            after.stalled_misses - before.stalled_misses,
            (after.stalled_ns - before.stalled_ns) as f64 / 1e6
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    // Also in the subscriber children (else each warns that it runs without a config file).
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    // The daemon's own warnings on stderr: each deadline miss of the paced run with its phases
    // (connection upkeep, drain, loan, solve), rate-limited to one a second.
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::new("warn"))
        .with_writer(std::io::stderr)
        .without_time()
        .init();
    if args.get(1).map(String::as_str) == Some("--subscribe") {
        subscriber(&args[2], args[3].parse().unwrap(), args.iter().any(|a| a == "--bare"));
        return;
    }
    let paced_cycles = flag(&args, "--paced-cycles").and_then(|v| v.parse().ok()).unwrap_or(1000);
    // `--witness-us N`: the paced run's stall-witness period (with `--fifo` and `--cpu`).
    let witness_us: u64 = flag(&args, "--witness-us").and_then(|v| v.parse().ok()).unwrap_or(500);
    // Node ids are 1..=255 in the CAN layout, so 255 is the largest face one bus carries.
    // `--fifo PRIO`: run the measurements under SCHED_FIFO with locked memory (as the daemon's
    // [realtime] section does), so other load on the machine cannot preempt the cycle.
    let mut pinned: Option<(u8, usize)> = None;
    if let Some(prio) = flag(&args, "--fifo").and_then(|v| v.parse::<u8>().ok()) {
        // `--cpu N`: also pin the process to CPU N (as `[realtime] cpu_affinity` does).
        let cpus = flag(&args, "--cpu").and_then(|v| v.parse().ok()).map_or_else(Vec::new, |c: usize| vec![c]);
        let r = shieldposed::rt::apply(&shieldpose_config::daemon::RealtimeConfig {
            mlockall: true,
            fifo_priority: Some(prio),
            cpu_affinity: cpus,
            stall_witness: None,
        });
        println!("real-time set-up: {r:?}");
        if let (Some(p), [cpu]) = (r.fifo_priority, r.cpus.as_slice()) {
            pinned = Some((p, *cpu));
        }
    }
    // `--supports N`: only that face size; `--feed memory|candump`: only that feed (for A/B runs
    // of two builds alternating quickly, as this machine's speed drifts within minutes).
    let only_supports: Option<u32> = flag(&args, "--supports").and_then(|v| v.parse().ok());
    let only_feed = flag(&args, "--feed");
    if args.iter().any(|a| a == "--latency-only") {
        latency(64);
        return;
    }
    // The paced run replays the candump text log unless `--feed memory` asks for binary frames.
    let paced_feed = if only_feed == Some("memory") { Feed::Memory } else { Feed::Candump };
    if args.iter().any(|a| a == "--paced-only") {
        paced(255, paced_cycles, pinned, witness_us, paced_feed);
        return;
    }
    for n in [1, 64, 255].into_iter().filter(|n| only_supports.is_none_or(|o| o == *n)) {
        if only_feed.is_none_or(|f| f == "memory") {
            cycle_work(n, Feed::Memory);
        }
        if only_feed.is_none_or(|f| f == "candump") {
            cycle_work(n, Feed::Candump);
        }
    }
    if args.iter().any(|a| a == "--cycle-only") {
        return;
    }
    latency(64);
    paced(255, paced_cycles, pinned, witness_us, paced_feed);
}
