use shieldpose_kinematics::Geometry;
use shieldpose_sim::*;
fn main() {
    let g = Geometry::paper();
    let mut sc = Scenario::new([2050.0, 2045.0]);
    sc.roof.height_mm = Some(2480.0);
    sc.duration_s = 60.0;
    sc.frame_period_s = 0.5;
    sc.max_step_s = 0.25;
    let v = |t, f, r| Event { t_s: t, target: Target::All, action: Action::Valves { front: Some(f), rear: Some(r) } };
    sc.events = vec![
        v(0.0, ValveCommand::Raise, ValveCommand::Raise),
        v(8.0, ValveCommand::Hold, ValveCommand::Hold),
        Event { t_s: 10.0, target: Target::All, action: Action::RoofRate { mm_per_s: 1.0 } },
        Event { t_s: 40.0, target: Target::All, action: Action::RoofRate { mm_per_s: 0.0 } },
        v(45.0, ValveCommand::Lower, ValveCommand::Lower),
    ];
    let t = std::time::Instant::now();
    let mut twin = Twin::new(sc, &g).unwrap();
    let mut out = std::io::stdout();
    println!("{}", TruthRow::CSV_HEADER);
    let s = run::<std::io::Error>(&mut twin, None, |_| Ok(()), |r| r.write_csv(&mut out), |_| Ok(())).unwrap();
    eprintln!("{s:?} {:?} {:?}", twin.stats(), t.elapsed());
}
