//! The engine alone (no IPC) for 2 000 cycles of 64 supports all changing: a profiling aid, run
//! under `valgrind --tool=callgrind` for instruction counts per support solve.
use shieldpose_adapters::{CanFrame, CanId, ReceivedFrame};
use shieldpose_config::DaemonConfig;
use shieldpose_shm_types::FaceAttitude;
use shieldposed::Engine;

fn main() {
    let text = "[face]\nsupports = \"1-64\"\n[source]\nkind = \"socketcan\"\ninterface = \"x\"\n";
    let cfg = DaemonConfig::from_toml_str(text, "p", None).unwrap();
    let mut e = Engine::new(cfg.support.geometry, 0.1, cfg.checks, u64::MAX, cfg.layout.map.clone(), &cfg.supports);
    let mut face = Box::new(core::mem::MaybeUninit::<FaceAttitude>::uninit());
    let clock = || 0u64;
    for k in 0..2000u32 {
        for n in 1..=64u32 {
            let len = 1700.0 + 0.5 * f64::from(k % 400) + f64::from(n);
            let um = |v: f64| ((v * 1000.0) as u32).to_le_bytes();
            let b: Vec<u8> = um(len).iter().chain(um(len - 1.0).iter()).copied().collect();
            for base in [0x180u16, 0x280] {
                let f = CanFrame::classic(CanId::standard(base + n as u16).unwrap(), &b).unwrap();
                e.ingest(&ReceivedFrame { timestamp_ns: 1, frame: f });
            }
            let p: Vec<u8> = [2000u16, 2001, 1990, 1991].iter().flat_map(|v| v.to_le_bytes()).collect();
            let f = CanFrame::classic(CanId::standard(0x380 + n as u16).unwrap(), &p).unwrap();
            e.ingest(&ReceivedFrame { timestamp_ns: 1, frame: f });
        }
        e.write_face(2, &mut face, &clock);
    }
    println!("solves {}", e.counters().solves);
}
