//! Runs the blind check against the diagnosis's own synthetic generator (not independent) and
//! prints the summary: `cargo run --release -p shieldpose-diagnose --example blind_synthetic -- N`.
use shieldpose_diagnose::Options;
use shieldpose_diagnose::blind::{SyntheticSource, blind_check};
use shieldpose_diagnose::synth::{Noise, RowDesign};
use shieldpose_kinematics::Geometry;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(40);
    let g = Geometry::paper();
    for noise in [Noise::PRECISE, Noise::FIELD] {
        let mut src = SyntheticSource { geometry: g, design: RowDesign::default(), rows: 400 };
        let t = std::time::Instant::now();
        let r = blind_check(&mut src, &g, &Options::default(), n, noise, 11);
        println!("{}", r.to_text());
        for c in r.cases.iter().filter(|c| c.heldout_h_over_noise > 1.2) {
            println!("  high: truth {} ratio {:.2} {:?}", c.truth_label, c.heldout_h_over_noise, c.truth);
        }
        for c in r.cases.iter().filter(|c| !c.exact) {
            println!("  miss: truth {} verdict {} {:?}", c.truth_label, c.verdict_label, c.truth);
        }
        println!("({:.1} s)\n", t.elapsed().as_secs_f64());
    }
}
