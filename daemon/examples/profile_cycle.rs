//! The whole daemon cycle (drain, decode, solve, write the loaned sample, publish, notify) for
//! `SUPPORTS` supports all changing every cycle, fed as in `shieldposed-bench`: a profiling aid
//! for instruction counts per cycle, which (unlike times) do not drift with the machine.
//!
//! `valgrind --tool=callgrind --dump-instr=no --collect-atstart=no
//! --toggle-collect='*profile_cycle*measured*' target/release/examples/profile_cycle [SUPPORTS
//! [CYCLES [memory|candump]]]`: only the measured cycles are counted (the warm-up with its cold
//! solves is not), so the total divided by CYCLES is the instruction count of one cycle.
use shieldpose_adapters::candump::parse_line;
use shieldpose_adapters::{CanFrame, CandumpOptions, CandumpSource, Pace, ReceivedFrame, Source};
use shieldpose_config::DaemonConfig;
use shieldposed::run::{Daemon, SourceOpener};

fn wall_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// The bench's looping log: every support's lengths and pressures change every 10 ms.
fn log_for(supports: u32, steps: u32) -> &'static str {
    let mut s = String::new();
    let hex = |b: &[u8]| b.iter().map(|x| format!("{x:02X}")).collect::<String>();
    for k in 0..steps {
        let t = 1_700_000_000.0 + f64::from(k) * 0.01;
        for n in 1..=supports {
            let len = 1700.0 + 0.5 * f64::from(k) + f64::from(n % 50);
            let um = |v: f64| ((v * 1000.0) as u32).to_le_bytes();
            let front: Vec<u8> = um(len).iter().chain(um(len - 1.0).iter()).copied().collect();
            let rear: Vec<u8> = um(len - 4.0).iter().chain(um(len - 5.0).iter()).copied().collect();
            let p = (2000 + k % 500) as u16;
            let pres: Vec<u8> = [p, p + 3, p - 20, p - 17].iter().flat_map(|v| v.to_le_bytes()).collect();
            s.push_str(&format!("({t:.6}) can0 {:03X}#{}\n", 0x180 + n, hex(&front)));
            s.push_str(&format!("({t:.6}) can0 {:03X}#{}\n", 0x280 + n, hex(&rear)));
            s.push_str(&format!("({t:.6}) can0 {:03X}#{}\n", 0x380 + n, hex(&pres)));
        }
    }
    Box::leak(s.into_boxed_str())
}

/// Binary frames handed over from memory with a fresh receive timestamp (the bench's memory feed).
struct MemoryFrames {
    frames: Vec<CanFrame>,
    next: usize,
}

impl Source for MemoryFrames {
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, shieldpose_adapters::Error> {
        let now = wall_ns();
        for slot in out.iter_mut() {
            *slot = ReceivedFrame { timestamp_ns: now, frame: self.frames[self.next] };
            self.next = (self.next + 1) % self.frames.len();
        }
        Ok(out.len())
    }

    fn name(&self) -> &str {
        "memory"
    }
}

#[inline(never)]
fn measured(d: &mut Daemon, cycles: u64) -> u64 {
    let mut solved = 0;
    for _ in 0..cycles {
        solved += u64::from(d.cycle().expect("cycle").solved);
    }
    solved
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let supports: u32 = args.get(1).and_then(|v| v.parse().ok()).unwrap_or(255);
    let cycles: u64 = args.get(2).and_then(|v| v.parse().ok()).unwrap_or(200);
    let candump = args.get(3).is_some_and(|v| v == "candump");
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    let text = format!(
        "[face]\nsupports = \"1-{supports}\"\n[source]\nkind = \"socketcan\"\ninterface = \"unused0\"\n\
         [cycle]\nmax_frames_per_cycle = {}\n",
        3 * supports
    );
    let cfg = DaemonConfig::from_toml_str(&text, "profile", None).expect("profile config");
    let log = log_for(supports, 200);
    let opener: SourceOpener = if candump {
        Box::new(move || {
            let opts = CandumpOptions { pace: Pace::AsFastAsPossible, looping: true, ..CandumpOptions::default() };
            Ok(Box::new(CandumpSource::from_reader(std::io::Cursor::new(log.as_bytes()), "profile", opts))
                as Box<dyn Source>)
        })
    } else {
        let frames: Vec<_> = log.lines().map(|l| parse_line(l.as_bytes()).expect("log line").frame).collect();
        Box::new(move || Ok(Box::new(MemoryFrames { frames: frames.clone(), next: 0 }) as Box<dyn Source>))
    };
    let mut d = Daemon::new(&cfg, opener, Some(&format!("pc{}", std::process::id()))).expect("daemon");
    for _ in 0..20 {
        d.cycle().expect("warm-up cycle");
    }
    let solved = measured(&mut d, cycles);
    println!("{cycles} cycles, {solved} solves ({} per cycle)", solved / cycles.max(1));
}
