//! The whole daemon cycle (drain, decode, solve, write the loaned sample, publish, notify) for
//! `SUPPORTS` supports all changing every cycle, fed as in `shieldposed-bench`: a profiling aid
//! for instruction counts per cycle, which (unlike times) do not drift with the machine.
//!
//! `valgrind --tool=callgrind --dump-instr=no --collect-atstart=no
//! --toggle-collect='*profile_cycle*measured*' target/release/examples/profile_cycle [SUPPORTS
//! [CYCLES [memory|candump]]]`: only the measured cycles are counted (the warm-up with its cold
//! solves is not), so the total divided by CYCLES is the instruction count of one cycle.
use shieldpose_adapters::{CandumpOptions, CandumpSource, Pace, Source};
use shieldpose_config::DaemonConfig;
use shieldposed::bench_feed::{MemoryFrames, log_for};
use shieldposed::run::{Daemon, SourceOpener};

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
        let frames = MemoryFrames::from_log(log);
        Box::new(move || Ok(Box::new(frames.clone()) as Box<dyn Source>))
    };
    let mut d = Daemon::new(&cfg, opener, Some(&format!("pc{}", std::process::id()))).expect("daemon");
    for _ in 0..20 {
        d.cycle().expect("warm-up cycle");
    }
    let solved = measured(&mut d, cycles);
    println!("{cycles} cycles, {solved} solves ({} per cycle)", solved / cycles.max(1));
}
