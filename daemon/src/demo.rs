//! The built-in demo: what `cargo run --release` (the daemon without `--config`) runs. Six
//! supports of the paper's type go through setting, roof weighting and lowering, replayed from a
//! candump log generated from the solver (`daemon/demo/gen_demo_log.py`) and embedded in the
//! binary, so the demo needs no file, hardware or configuration.

use shieldpose_adapters::{CandumpOptions, CandumpSource, Pace, Source};
use shieldpose_config::DaemonConfig;

/// The shipped demo log (`daemon/demo/face-demo.log`), 40 s of six supports.
pub const DEMO_LOG: &str = include_str!("../demo/face-demo.log");

/// The demo's configuration: the example `shieldposed.toml` (paper support, default layout,
/// 10 ms cycle) with the six demo supports.
pub fn config() -> DaemonConfig {
    let text = shieldpose_config::daemon::EXAMPLE_DAEMON_TOML.replace("supports = \"1-8\"", "supports = \"1-6\"");
    // The example file is tested to load; failing here is a build defect, not a user error.
    DaemonConfig::from_toml_str(&text, "built-in demo configuration", None).expect("the built-in demo config loads")
}

/// A replay of the embedded log at its recorded pace (or as fast as possible).
pub fn source(recorded_pace: bool) -> Box<dyn Source> {
    let opts = CandumpOptions {
        pace: if recorded_pace { Pace::Recorded } else { Pace::AsFastAsPossible },
        ..CandumpOptions::default()
    };
    Box::new(CandumpSource::from_reader(std::io::Cursor::new(DEMO_LOG.as_bytes()), "built-in demo log", opts))
}
