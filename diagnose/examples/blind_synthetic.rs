//! Runs the blind check against the diagnosis's own synthetic generator (not independent) and
//! prints the summary, at both reference noise levels:
//! `cargo run --release -p shieldpose-diagnose --example blind_synthetic -- N [mismatch]`.
//!
//! With `mismatch` the generator departs from what the diagnosis assumes: canopy 30 % heavier
//! with its centre of gravity 250 mm further forward, shield 25 % lighter, loads over a narrower
//! band, the two pin classes' clearances at 0.8x and 1.2x the drawn value, the links'
//! compliances at 1.3x and 0.7x (the diagnosis fits one clearance and one link compliance).
use shieldpose_diagnose::blind::{DatasetSource, SyntheticSource, blind_check};
use shieldpose_diagnose::synth::{Noise, RowDesign, Truth};
use shieldpose_diagnose::{Dataset, DiagnoseError, Options};
use shieldpose_kinematics::{Geometry, MassParams};

/// Wraps the generator, distorting the truth it is given and using other masses.
struct Mismatched(SyntheticSource);

impl DatasetSource for Mismatched {
    fn name(&self) -> &str {
        "synthetic with mismatched masses, load band, pin classes and link compliances (not independent)"
    }

    fn independent(&self) -> bool {
        false
    }

    fn dataset(&mut self, truth: &Truth, noise: Noise, seed: u64) -> Result<Dataset, DiagnoseError> {
        let mut t = truth.clone();
        t.clearance_mm = t.clearance_mm.map(|c| [0.8 * c[0], 1.2 * c[1]]);
        t.elastic_mm_per_mn = t.elastic_mm_per_mn.map(|e| [1.3 * e[0], 0.7 * e[1], e[2]]);
        self.0.dataset(&t, noise, seed)
    }
}

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(40);
    let mismatch = std::env::args().nth(2).as_deref() == Some("mismatch");
    let g = Geometry::paper();
    let m = MassParams::paper_defaults();
    let design = if mismatch {
        RowDesign {
            masses: Some(MassParams {
                canopy_kg: 1.3 * m.canopy_kg,
                canopy_cg_mm: [m.canopy_cg_mm[0] + 250.0, 40.0],
                shield_kg: 0.75 * m.shield_kg,
                ..m
            }),
            load_from_tip_mm: (2300.0, 3100.0),
            ..RowDesign::default()
        }
    } else {
        RowDesign::default()
    };
    for noise in [Noise::PRECISE, Noise::FIELD] {
        let inner = SyntheticSource { geometry: g, design, rows: 400 };
        let mut src: Box<dyn DatasetSource> = if mismatch { Box::new(Mismatched(inner)) } else { Box::new(inner) };
        let t = std::time::Instant::now();
        let r = blind_check(src.as_mut(), &g, &Options::default(), n, noise, 11);
        println!("{}", r.to_text());
        for c in r.cases.iter().filter(|c| !c.exact) {
            println!("  miss: truth {} verdict {} {:?}", c.truth_label, c.verdict_label, c.truth);
        }
        println!("({:.1} s for {n} datasets, generation included)\n", t.elapsed().as_secs_f64());
    }
}
