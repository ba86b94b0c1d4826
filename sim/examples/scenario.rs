//! Runs built-in copies of the setting and lowering scenarios and prints the solver counters.
use shieldpose_kinematics::Geometry;
use shieldpose_sim::*;

fn valves(t: f64, c: ValveCommand) -> Event {
    Event { t_s: t, target: Target::All, action: Action::Valves { front: Some(c), rear: Some(c) } }
}

fn main() {
    let g = Geometry::paper();
    let mut setting = Scenario::new([2050.0, 2045.0]);
    setting.supports = 3;
    setting.roof.height_mm = Some(2480.0);
    setting.roof.step_per_support_mm = 5.0;
    setting.duration_s = 15.0;
    setting.events = vec![valves(0.0, ValveCommand::Raise), valves(8.0, ValveCommand::Hold)];
    let mut lowering = Scenario::new([2100.0, 2094.0]);
    lowering.roof.height_mm = Some(2480.0);
    lowering.duration_s = 20.0;
    lowering.events = vec![
        valves(0.0, ValveCommand::Raise),
        valves(4.0, ValveCommand::Hold),
        valves(6.0, ValveCommand::Lower),
        valves(16.0, ValveCommand::Hold),
    ];
    for (name, sc) in [("setting", setting), ("lowering", lowering)] {
        let t = std::time::Instant::now();
        let mut twin = Twin::new(sc, &g).expect("scenario");
        let s = run::<std::io::Error>(&mut twin, None, |_| Ok(()), |_| Ok(()), |_| Ok(())).expect("run");
        println!("{name}: {s:?} {:?} {:?}", twin.stats(), t.elapsed());
    }
}
