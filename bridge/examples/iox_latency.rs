//! Latency receiver for the face benchmark (bench/face/run.sh): subscribes to one or more
//! `FaceAttitude` services in the local iceoryx2 system (on the surface: the services a tunnel
//! re-publishes there) and, for a fixed window, records per received sample
//! `CLOCK_REALTIME now - FaceAttitude.wall_clock_ns` (the daemon's publish time; the benchmark's
//! namespaces share the host clock) and counts gaps in `FaceAttitude.cycle` as lost samples.
//! Optionally samples the CPU time (utime + stime, /proc/<pid>/stat) of given processes over the
//! same window, as % of one core. Prints one JSON line on stdout:
//!
//! ```text
//! {"window_s":60.00,"poll_us":200,"services":[{"service":"shieldpose/v1/pc1/attitude",
//!   "count":600,"lost":0,"reordered":0,"p50_us":..,"p99_us":..,"max_us":..,"min_us":..,
//!   "mean_us":..}],"cpu_pct":{"pc1":8.1}}
//! ```
//!
//! ```text
//! cargo build --release -p shieldpose-bridge --example iox_latency
//! target/release/examples/iox_latency --service shieldpose/v1/pc1/attitude \
//!     --service shieldpose/v1/pc2/attitude --seconds 60 --cpu pc1=1234 --cpu pc2=1240
//! ```
//!
//! `--provide NAME` instead creates the `FaceAttitude` service NAME with a second publisher slot
//! (`--max-publishers`, default 2) and the daemon's other settings (`--max-subscribers 8`,
//! `--buffer 128` = subscriber_max_buffer, `--history 1`), logs `ready` on stderr and holds it
//! until SIGTERM. shieldposed creates its attitude service with one publisher slot, which it
//! takes itself; the iceoryx2 link tunnel needs a publisher of its own on every service it
//! bridges, so the benchmark lets this create the service first and the daemon opens it.
//!
//! `--series FILE.csv` also writes every measured sample (service, cycle, receive time in unix
//! ns, latency in us), to see when outliers happened.
//!
//! iceoryx2 subscribers cannot block, so the receiver polls every `--poll-us` microseconds
//! (default 200): a latency reads late by at most that, by half of it on average. A benchmark
//! tool, not a service: no histogram crate, the latencies are kept and sorted.

use std::collections::BTreeMap;
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shieldpose_shm_types::FaceAttitude;

/// /proc/<pid>/stat counts in USER_HZ, which Linux fixes at 100 for user space.
const USER_HZ: f64 = 100.0;

struct Args {
    services: Vec<String>,
    seconds: f64,
    wait_s: f64,
    poll_us: u64,
    buffer: usize,
    cpu: Vec<(String, u32)>,
    provide: Option<String>,
    max_publishers: usize,
    max_subscribers: usize,
    history: usize,
    series: Option<String>,
}

fn usage() -> ! {
    eprintln!(
        "usage: iox_latency --service NAME [--service NAME ..] [--seconds 60] [--wait 60] \
         [--poll-us 200] [--buffer 128] [--cpu LABEL=PID ..] [--series FILE.csv]\n       \
         iox_latency --provide NAME [--max-publishers 2] [--max-subscribers 8] [--buffer 128] \
         [--history 1]"
    );
    std::process::exit(2);
}

fn parse() -> Args {
    let mut a = Args {
        services: vec![],
        seconds: 60.0,
        wait_s: 60.0,
        poll_us: 200,
        buffer: 128,
        cpu: vec![],
        provide: None,
        max_publishers: 2,
        max_subscribers: 8,
        history: 1,
        series: None,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut v = || it.next().unwrap_or_else(|| usage());
        match k.as_str() {
            "--service" => a.services.push(v()),
            "--seconds" => a.seconds = v().parse().unwrap_or_else(|_| usage()),
            "--wait" => a.wait_s = v().parse().unwrap_or_else(|_| usage()),
            "--poll-us" => a.poll_us = v().parse().unwrap_or_else(|_| usage()),
            "--buffer" => a.buffer = v().parse().unwrap_or_else(|_| usage()),
            "--provide" => a.provide = Some(v()),
            "--max-publishers" => a.max_publishers = v().parse().unwrap_or_else(|_| usage()),
            "--max-subscribers" => a.max_subscribers = v().parse().unwrap_or_else(|_| usage()),
            "--history" => a.history = v().parse().unwrap_or_else(|_| usage()),
            "--series" => a.series = Some(v()),
            "--cpu" => {
                let s = v();
                let (l, p) = s.split_once('=').unwrap_or_else(|| usage());
                a.cpu.push((l.to_string(), p.parse().unwrap_or_else(|_| usage())));
            }
            _ => usage(),
        }
    }
    if a.services.is_empty() == a.provide.is_none() {
        usage();
    }
    a
}

fn now_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// utime + stime of `pid` in clock ticks (fields 14 and 15 of /proc/<pid>/stat).
fn cpu_ticks(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) may hold spaces: count from its closing parenthesis; what
    // follows starts at field 3, so utime (14) is index 11 and stime (15) index 12.
    let rest = s.get(s.rfind(')')? + 2..)?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    Some(f.get(11)?.parse::<u64>().ok()? + f.get(12)?.parse::<u64>().ok()?)
}

struct Track {
    name: String,
    sub: Subscriber<ipc::Service, FaceAttitude, ()>,
    lat_us: Vec<f64>,
    series: Vec<(u64, u64, f64)>,
    last_cycle: Option<u64>,
    lost: u64,
    reordered: u64,
}

/// Nearest-rank percentile of sorted values.
fn pct(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let i = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[i.clamp(1, sorted.len()) - 1]
}

fn num(x: f64) -> String {
    if x.is_finite() { format!("{x:.1}") } else { "null".into() }
}

/// `--provide`: create the service, hold it until a termination signal.
fn provide(node: &Node<ipc::Service>, name: &str, args: &Args) -> ExitCode {
    let svc = name.try_into().map_err(|e| format!("{e:?}")).and_then(|sname: ServiceName| {
        node.service_builder(&sname)
            .publish_subscribe::<FaceAttitude>()
            .max_publishers(args.max_publishers)
            .max_subscribers(args.max_subscribers)
            .subscriber_max_buffer_size(args.buffer)
            .history_size(args.history)
            .create()
            .map_err(|e| format!("{e:?}"))
    });
    let _svc = match svc {
        Ok(s) => s,
        Err(e) => {
            eprintln!("iox_latency: creating {name}: {e}");
            return ExitCode::FAILURE;
        }
    };
    eprintln!("iox_latency: ready, holding {name} (max_publishers {})", args.max_publishers);
    while node.wait(Duration::from_millis(500)).is_ok() {}
    ExitCode::SUCCESS
}

fn main() -> ExitCode {
    let args = parse();
    let node = match NodeBuilder::new()
        .name(&"iox-latency".try_into().expect("a valid node name"))
        .signal_handling_mode(SignalHandlingMode::HandleTerminationRequests)
        .create::<ipc::Service>()
    {
        Ok(n) => n,
        Err(e) => {
            eprintln!("iox_latency: node: {e:?}");
            return ExitCode::FAILURE;
        }
    };

    if let Some(name) = &args.provide {
        return provide(&node, name, &args);
    }

    // Wait until every service exists (a tunnel mirrors a service once it has discovered it).
    let deadline = Instant::now() + Duration::from_secs_f64(args.wait_s);
    let mut tracks = Vec::new();
    for name in &args.services {
        let sname: ServiceName = match name.as_str().try_into() {
            Ok(n) => n,
            Err(e) => {
                eprintln!("iox_latency: service name {name}: {e:?}");
                return ExitCode::FAILURE;
            }
        };
        let svc = loop {
            match node.service_builder(&sname).publish_subscribe::<FaceAttitude>().open() {
                Ok(s) => break s,
                Err(e) if Instant::now() >= deadline => {
                    eprintln!("iox_latency: {name} did not appear within {} s: {e:?}", args.wait_s);
                    return ExitCode::FAILURE;
                }
                Err(_) => {
                    if node.wait(Duration::from_millis(50)).is_err() {
                        return ExitCode::FAILURE;
                    }
                }
            }
        };
        let buffer = args.buffer.clamp(1, svc.static_config().subscriber_max_buffer_size().max(1));
        let sub = match svc.subscriber_builder().buffer_size(buffer).create() {
            Ok(s) => s,
            Err(e) => {
                eprintln!("iox_latency: subscriber of {name}: {e:?}");
                return ExitCode::FAILURE;
            }
        };
        eprintln!("iox_latency: subscribed to {name} (buffer {buffer})");
        tracks.push(Track {
            name: name.clone(),
            sub,
            lat_us: Vec::new(),
            series: Vec::new(),
            last_cycle: None,
            lost: 0,
            reordered: 0,
        });
    }

    // Wait for a first sample on every service; it and everything before the window (the
    // history sample of a late subscriber) is not measured.
    loop {
        let mut all = true;
        for t in &mut tracks {
            while let Ok(Some(s)) = t.sub.receive() {
                t.last_cycle = Some(s.payload().cycle);
            }
            all &= t.last_cycle.is_some();
        }
        if all {
            break;
        }
        if Instant::now() >= deadline {
            for t in tracks.iter().filter(|t| t.last_cycle.is_none()) {
                eprintln!("iox_latency: no sample on {} within {} s", t.name, args.wait_s);
            }
            return ExitCode::FAILURE;
        }
        if node.wait(Duration::from_micros(args.poll_us)).is_err() {
            return ExitCode::FAILURE;
        }
    }
    eprintln!("iox_latency: every service delivers, measuring {} s", args.seconds);

    let cpu0: Vec<Option<u64>> = args.cpu.iter().map(|(_, p)| cpu_ticks(*p)).collect();
    let start = Instant::now();
    let window = Duration::from_secs_f64(args.seconds);
    let poll = Duration::from_micros(args.poll_us);
    while start.elapsed() < window {
        for t in &mut tracks {
            while let Ok(Some(s)) = t.sub.receive() {
                let now = now_ns();
                let f = s.payload();
                let lat = (now as i64 - f.wall_clock_ns as i64) as f64 / 1000.0;
                t.lat_us.push(lat);
                if args.series.is_some() {
                    t.series.push((f.cycle, now, lat));
                }
                match t.last_cycle {
                    Some(prev) if f.cycle > prev => t.lost += f.cycle - prev - 1,
                    Some(_) => t.reordered += 1,
                    None => {}
                }
                t.last_cycle = Some(t.last_cycle.map_or(f.cycle, |p| p.max(f.cycle)));
            }
        }
        if node.wait(poll).is_err() {
            break;
        }
    }
    let elapsed = start.elapsed().as_secs_f64();
    let cpu1: Vec<Option<u64>> = args.cpu.iter().map(|(_, p)| cpu_ticks(*p)).collect();
    if let Some(path) = &args.series {
        let mut csv = String::from("service,cycle,recv_unix_ns,latency_us\n");
        for t in &tracks {
            for (cycle, now, lat) in &t.series {
                csv += &format!("{},{cycle},{now},{lat:.1}\n", t.name);
            }
        }
        if let Err(e) = std::fs::write(path, csv) {
            eprintln!("iox_latency: {path}: {e}");
        }
    }

    let mut out = format!("{{\"window_s\":{elapsed:.2},\"poll_us\":{},\"services\":[", args.poll_us);
    for (i, t) in tracks.iter_mut().enumerate() {
        t.lat_us.sort_by(f64::total_cmp);
        let n = t.lat_us.len();
        let mean = if n > 0 { t.lat_us.iter().sum::<f64>() / n as f64 } else { f64::NAN };
        if i > 0 {
            out.push(',');
        }
        out += &format!(
            "{{\"service\":{},\"count\":{n},\"lost\":{},\"reordered\":{},\"p50_us\":{},\"p99_us\":{},\
             \"max_us\":{},\"min_us\":{},\"mean_us\":{}}}",
            serde_json::Value::String(t.name.clone()),
            t.lost,
            t.reordered,
            num(pct(&t.lat_us, 50.0)),
            num(pct(&t.lat_us, 99.0)),
            num(t.lat_us.last().copied().unwrap_or(f64::NAN)),
            num(t.lat_us.first().copied().unwrap_or(f64::NAN)),
            num(mean),
        );
    }
    let mut cpu = BTreeMap::new();
    for (i, (label, _)) in args.cpu.iter().enumerate() {
        let v = match (cpu0[i], cpu1[i]) {
            (Some(a), Some(b)) => num(b.saturating_sub(a) as f64 / USER_HZ / elapsed * 100.0),
            _ => "null".into(),
        };
        cpu.insert(label.clone(), v);
    }
    let cpu: Vec<String> = cpu.iter().map(|(k, v)| format!("{}:{v}", serde_json::Value::String(k.clone()))).collect();
    out += &format!("],\"cpu_pct\":{{{}}}}}", cpu.join(","));
    println!("{out}");
    ExitCode::SUCCESS
}
