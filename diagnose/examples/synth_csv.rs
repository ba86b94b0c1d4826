//! Writes a synthetic dataset (the diagnosis's own generator) as CSV to stdout:
//! `cargo run --release -p shieldpose-diagnose --example synth_csv -- ROWS SEED [precise|field] [EFFECT...]`.
use shieldpose_diagnose::Effect;
use shieldpose_diagnose::synth::{Noise, Rng, RowDesign, Truth, generate, to_csv};
use shieldpose_kinematics::Geometry;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let rows: usize = args.first().and_then(|a| a.parse().ok()).unwrap_or(400);
    let seed: u64 = args.get(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let noise = if args.get(2).map(String::as_str) == Some("field") { Noise::FIELD } else { Noise::PRECISE };
    let effects: Vec<Effect> = args.iter().skip(3).filter_map(|a| Effect::from_name(a)).collect();
    let mut rng = Rng::new(seed);
    let truth = Truth::draw(&effects, &mut rng);
    eprintln!("truth: {truth:?}");
    match generate(&Geometry::paper(), &RowDesign::default(), &truth, noise, rows, &mut rng) {
        Ok(r) => print!("{}", to_csv(&r)),
        Err(e) => eprintln!("error: {e}"),
    }
}
