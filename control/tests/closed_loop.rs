//! Closed loop on the host, in-process and deterministic: the twin (`TwinSource`, paced by a
//! manual clock) feeds a `shieldposed::run::Daemon` on a private iceoryx2 instance, the daemon
//! publishes attitudes, the `ControlLoop` subscribes and decides every 10th daemon cycle (100 ms)
//! and ends pulses at daemon cycles (10 ms), and its valve frames (0x480 + n) go back into the
//! twin through an adapters `Sink`. Simulated time advances 10 ms per daemon cycle.

use shieldpose_adapters::{CanFrame, Clock, ReceivedFrame, Sink, Source, SupportId};
use shieldpose_config::DaemonConfig;
use shieldpose_config::control::{ControlConfig, Feedback};
use shieldpose_control::ControlLoop;
use shieldpose_kinematics::Geometry;
use shieldpose_shm_types::{AlarmRecord, Inhibit, TargetSource, ValveCode};
use shieldpose_sim::{Effects, Scenario, Twin, TwinPace, TwinSource};
use shieldposed::run::Daemon;
use std::cell::{Cell, RefCell};
use std::rc::Rc;

const STEP_NS: u64 = 10_000_000;

#[derive(Clone)]
struct SimClock(Rc<Cell<u64>>);
impl Clock for SimClock {
    fn now_ns(&self) -> u64 {
        self.0.get()
    }
}

#[derive(Clone)]
struct SharedTwin(Rc<RefCell<TwinSource<SimClock>>>, Rc<Cell<bool>>);
impl Source for SharedTwin {
    fn poll(&mut self, out: &mut [ReceivedFrame]) -> Result<usize, shieldpose_adapters::Error> {
        if self.1.get() {
            return Ok(0); // muted: frames lost on the bus
        }
        self.0.borrow_mut().poll(out)
    }
    fn name(&self) -> &str {
        "shared twin"
    }
}

#[derive(Clone, Default)]
struct FrameQueue(Rc<RefCell<Vec<CanFrame>>>);
impl Sink for FrameQueue {
    fn send(&mut self, frame: &CanFrame) -> Result<(), shieldpose_adapters::Error> {
        self.0.borrow_mut().push(*frame);
        Ok(())
    }
}

struct Rig {
    clock: Rc<Cell<u64>>,
    start_ns: u64,
    twin: SharedTwin,
    frames: FrameQueue,
    daemon: Daemon,
    control: ControlLoop,
    step: u64,
    daemon_paused: bool,
}

fn node1() -> SupportId {
    SupportId::new(1).unwrap()
}

impl Rig {
    fn new(name: &str, scenario: Scenario, ccfg: &str) -> Rig {
        let instance = format!("c{}{name}", std::process::id());
        let mut sc = scenario;
        let start_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
        sc.start_time_ns = start_ns;
        sc.frame_period_s = 0.01;
        sc.max_step_s = 0.01;
        sc.duration_s = 1e5;
        let twin = Twin::new(sc, &Geometry::paper()).expect("twin");
        let clock = Rc::new(Cell::new(start_ns));
        let source = TwinSource::new(twin, TwinPace::Clock(SimClock(clock.clone())));
        let shared = SharedTwin(Rc::new(RefCell::new(source)), Rc::new(Cell::new(false)));
        let dcfg = DaemonConfig::from_toml_str(
            "[face]\nsupports = \"1\"\n[source]\nkind = \"candump\"\npath = \"unused.log\"\n",
            "test",
            None,
        )
        .expect("daemon config");
        let s2 = shared.clone();
        let opener: shieldposed::run::SourceOpener = Box::new(move || Ok(Box::new(s2.clone()) as Box<dyn Source>));
        let daemon = Daemon::new(&dcfg, opener, Some(&instance)).expect("daemon");
        let text = format!("[ipc]\ninstance = \"{instance}\"\n{ccfg}");
        let cfg = ControlConfig::from_toml_str(&text, "test", None).expect("control config");
        let frames = FrameQueue::default();
        let control = ControlLoop::new(&cfg, Some(Box::new(frames.clone()))).expect("control loop");
        Rig { clock, start_ns, twin: shared, frames, daemon, control, step: 0, daemon_paused: false }
    }

    /// Advances `seconds` of simulated time.
    fn run(&mut self, seconds: f64) {
        let steps = (seconds / 0.01).round() as u64;
        for _ in 0..steps {
            self.step += 1;
            let t = self.step * STEP_NS;
            self.clock.set(self.start_ns + t);
            if !self.daemon_paused {
                self.daemon.cycle().expect("daemon cycle");
            } else {
                // The twin keeps living while the daemon is gone.
                let mut sink = [ReceivedFrame::EMPTY; 16];
                while self.twin.0.borrow_mut().poll(&mut sink).unwrap() > 0 {}
            }
            if self.step.is_multiple_of(10) {
                self.control.cycle(t).expect("control cycle");
            } else {
                self.control.expire(t).expect("expire");
            }
            for f in self.frames.0.borrow_mut().drain(..) {
                self.twin.0.borrow_mut().accept_frame(&f);
            }
        }
    }

    /// True (height, pitch deg) of the twin's support, and its true group lengths and pressures.
    fn truth(&self) -> (f64, f64, [f64; 2], [f64; 2]) {
        let src = self.twin.0.borrow();
        let st = src.twin().support(node1()).unwrap();
        let eq = &st.equilibrium;
        (eq.pose.height_mm, eq.pose.pitch_deg(), eq.length_mm, eq.pressure_mpa)
    }

    fn valves(&self) -> (u8, u8, Inhibit) {
        let v = self.control.commands().in_use()[0];
        (v.front, v.rear, v.inhibit)
    }

    fn twin_valves(&self) -> shieldpose_sim::ValveCommands {
        self.twin.0.borrow().twin().support(node1()).unwrap().valves
    }
}

fn scenario(flow: [f64; 2]) -> Scenario {
    let mut sc = Scenario::new(flow);
    // Compression on (the sensors see it); clearance and elastic off so that the daemon's rigid
    // model and the twin's true pose agree and the loop's own accuracy is what is measured.
    sc.effects = Effects { compression: true, clearance: None, elastic: None };
    sc
}

#[test]
fn reaches_and_holds_targets_from_several_starts() {
    let cases = [
        ([1400.0, 1400.0], 2300.0, 0.0),
        ([2150.0, 2100.0], 2100.0, 0.5),
        ([1700.0, 1900.0], 2450.0, -0.5),
        ([1900.0, 1850.0], 1900.0, 1.0),
    ];
    for (k, (flow, h, pitch)) in cases.into_iter().enumerate() {
        let mut rig = Rig::new(&format!("reach{k}"), scenario(flow), "");
        rig.control.controller_mut().set_target(1, h, pitch, TargetSource::Operator).expect("reachable");
        let (h0, p0, _, _) = rig.truth();
        let mut reached_at = None;
        for second in 0..90 {
            rig.run(1.0);
            let (hh, pp, _, _) = rig.truth();
            if reached_at.is_none() && (hh - h).abs() < 1.0 && (pp - pitch).abs() < 0.05 {
                reached_at = Some(second + 1);
            }
            if reached_at.is_some_and(|r| second + 1 >= r + 5) {
                break;
            }
        }
        let reached_at = reached_at.unwrap_or_else(|| {
            let (hh, pp, l, _) = rig.truth();
            panic!("case {k}: not reached: h {hh:.3} pitch {pp:.4} lengths {l:?} valves {:?}", rig.valves())
        });
        // Holds: 20 s more, never leaves the band, valves hold.
        let mut worst = (0.0f64, 0.0f64);
        for _ in 0..20 {
            rig.run(1.0);
            let (hh, pp, _, _) = rig.truth();
            worst = (worst.0.max((hh - h).abs()), worst.1.max((pp - pitch).abs()));
        }
        let (hh, pp, _, _) = rig.truth();
        println!(
            "case {k}: start h {h0:.1} pitch {p0:.3} -> target {h} / {pitch}: within band after {reached_at} s; \
             final error h {:+.3} mm pitch {:+.4} deg; worst while holding {:.3} mm {:.4} deg",
            hh - h,
            pp - pitch,
            worst.0,
            worst.1
        );
        assert!(worst.0 < 1.0 && worst.1 < 0.05, "case {k}: left the band while holding: {worst:?}");
        assert_eq!(rig.valves().0, ValveCode::Hold.code());
        assert_eq!(rig.valves().1, ValveCode::Hold.code());
    }
}

/// Steady height error under roof load, flow-based lengths with and without compensation,
/// and with measured lengths.
#[test]
fn steady_error_under_roof_load_with_and_without_compensation() {
    let run = |name: &str, ccfg: &str| {
        let mut sc = scenario([1800.0, 1800.0]);
        // A yielding roof stratum 30 mm below the target's start: the support is raised into it
        // and is loaded on the way to the target (about 2/3 of the setting pressure at the target).
        sc.roof.height_mm = Some(2270.0);
        sc.roof.stiffness_n_per_mm = 3.0e4;
        let mut rig = Rig::new(name, sc, ccfg);
        rig.control.controller_mut().set_target(1, 2300.0, 0.0, TargetSource::Operator).expect("reachable");
        rig.run(60.0);
        let (h, pitch, _, p) = rig.truth();
        (h - 2300.0, pitch, p)
    };
    let measured = run("loadm", "");
    let flow_comp = run("loadfc", "[valves]\nfeedback = \"flow\"\n");
    let flow_raw = run("loadfr", "[valves]\nfeedback = \"flow\"\n[compensation]\nenabled = false\n");
    println!("steady height error under roof load (target 2300 mm, pitch 0):");
    for (label, (e, pitch, p)) in
        [("measured lengths", measured), ("flow + compensation", flow_comp), ("flow, no compensation", flow_raw)]
    {
        println!("  {label:24} height error {e:+.3} mm, pitch {pitch:+.4} deg, pressures {:.2}/{:.2} MPa", p[0], p[1]);
    }
    assert!(measured.2[0] > 5.0, "the support is loaded: {:?}", measured.2);
    assert!(measured.0.abs() < 1.0, "measured-length loop: {measured:?}");
    assert!(flow_comp.0.abs() < 1.0, "compensated flow loop: {flow_comp:?}");
    assert!(flow_raw.0 < -1.0, "uncompensated flow loop stands short by the compression: {flow_raw:?}");
    let _ = Feedback::Measured;
}

#[test]
fn interlocks_stop_the_valves() {
    // Daemon gone: stop the daemon mid-move; after 3 control cycles every support holds.
    let mut rig = Rig::new("gone", scenario([1500.0, 1500.0]), "");
    rig.control.controller_mut().set_target(1, 2400.0, 0.0, TargetSource::Operator).unwrap();
    rig.run(2.0);
    assert_eq!(rig.twin_valves().front, shieldpose_sim::ValveCommand::Raise);
    rig.daemon_paused = true;
    rig.run(0.35);
    let (f, r, inhibit) = rig.valves();
    assert_eq!((f, r), (0, 0));
    assert!(inhibit.intersects(Inhibit::DAEMON_GONE), "{:?}", inhibit.names().collect::<Vec<_>>());
    assert_eq!(rig.twin_valves().front, shieldpose_sim::ValveCommand::Hold);
    let (_, _, l0, _) = rig.truth();
    rig.run(1.0);
    assert_eq!(rig.truth().2, l0, "no movement while the daemon is gone");
    rig.daemon_paused = false;
    rig.run(1.0);
    assert_eq!(rig.twin_valves().front, shieldpose_sim::ValveCommand::Raise, "resumes when the daemon is back");

    // Alarm: an active inhibiting alarm for the support holds it; clearing it resumes.
    let mut record = AlarmRecord {
        sequence: 0,
        wall_clock_ns: 0,
        cycle: 0,
        value: 0.0,
        limit: 0.0,
        rule: shieldpose_shm_types::AlarmRule::Twist.code(),
        support_id: 1,
        transition: shieldpose_shm_types::AlarmTransition::Raise.code(),
        reserved0: 0,
        reserved1: 0,
        active_alarms: 1,
        layout_version: 1,
    };
    rig.control.controller_mut().on_alarm(&record);
    rig.run(0.2);
    assert!(rig.valves().2.intersects(Inhibit::ALARM));
    assert_eq!(rig.twin_valves().front, shieldpose_sim::ValveCommand::Hold);
    record.transition = shieldpose_shm_types::AlarmTransition::Clear.code();
    rig.control.controller_mut().on_alarm(&record);
    // A not_set alarm does not inhibit (an unset support must be allowed to set).
    record.rule = shieldpose_shm_types::AlarmRule::NotSet.code();
    record.transition = shieldpose_shm_types::AlarmTransition::Raise.code();
    rig.control.controller_mut().on_alarm(&record);
    rig.run(0.5);
    assert!(!rig.valves().2.intersects(Inhibit::ALARM));
    assert_eq!(rig.twin_valves().front, shieldpose_sim::ValveCommand::Raise);
}

/// Stale and missing data flags hold the support (the daemon's staleness runs on the wall clock,
/// which the simulated clock outruns, so the flags are set on a face built here).
#[test]
fn stale_or_missing_data_holds() {
    let cfg = ControlConfig::from_toml_str("", "t", None).unwrap();
    let (mut controller, _) = shieldpose_control::Controller::new(&cfg);
    controller.set_target(1, 2300.0, 0.0, TargetSource::Operator).unwrap();
    let mut face = Box::new(shieldpose_shm_types::FaceAttitude::ZEROED);
    let mut att = shieldpose_shm_types::SupportAttitude::unsolved(1);
    att.status = shieldpose_shm_types::SupportStatus::EMPTY;
    att.front_column_mm = 1700.0;
    att.rear_column_mm = 1700.0;
    att.front_pressure_mpa = 1.0;
    att.rear_pressure_mpa = 1.0;
    face.supports[0] = att;
    face.supports_in_use = 1;
    let mut out = Box::new(shieldpose_shm_types::ValveCommands::ZEROED);
    controller.decide(0, Some(&face), &mut out);
    assert_eq!(out.supports[0].front, ValveCode::Raise.code(), "fresh data: raises toward the target");
    for flag in [shieldpose_shm_types::SupportStatus::STALE, shieldpose_shm_types::SupportStatus::MISSING] {
        face.supports[0].status = flag;
        controller.decide(100_000_000, Some(&face), &mut out);
        assert_eq!((out.supports[0].front, out.supports[0].rear), (0, 0), "{flag:?}");
        assert!(out.supports[0].inhibit.intersects(Inhibit::DATA));
    }
    // NaN lengths (a support without geometry) never move a valve either.
    face.supports[0].status = shieldpose_shm_types::SupportStatus::EMPTY;
    face.supports[0].front_column_mm = f64::NAN;
    controller.decide(200_000_000, Some(&face), &mut out);
    assert_eq!(out.supports[0].front, 0);
}

/// The stroke interlock is the backstop behind the target check (a target needing a length
/// within the margins is refused): with flow feedback whose count has drifted, the loop wants to
/// raise a column that the sensor shows at its end, and the interlock holds it.
#[test]
fn stroke_limits_stop_raising_and_lowering() {
    let cfg = ControlConfig::from_toml_str("[valves]\nfeedback = \"flow\"\n", "t", None).unwrap();
    assert_eq!(cfg.feedback, Feedback::Flow);
    let (mut controller, _) = shieldpose_control::Controller::new(&cfg);
    let columns = *Geometry::paper().columns();
    assert!(controller.set_target(1, 3500.0, 0.0, TargetSource::Operator).is_err(), "beyond the stroke: refused");
    controller.set_target(1, 2300.0, 0.0, TargetSource::Operator).unwrap();
    let mut face = Box::new(shieldpose_shm_types::FaceAttitude::ZEROED);
    let mut att = shieldpose_shm_types::SupportAttitude::unsolved(1);
    att.status = shieldpose_shm_types::SupportStatus::EMPTY;
    att.front_column_mm = 1300.0;
    att.rear_column_mm = 1300.0;
    att.front_pressure_mpa = 0.5;
    att.rear_pressure_mpa = 0.5;
    face.supports[0] = att;
    face.supports_in_use = 1;
    let mut out = Box::new(shieldpose_shm_types::ValveCommands::ZEROED);
    controller.decide(0, Some(&face), &mut out); // calibrates the flow count at 1300 mm
    assert_eq!(out.supports[0].front, ValveCode::Raise.code());
    // The sensor now reads the upper stroke end while the flow count still wants to raise.
    face.supports[0].front_column_mm = columns.max_length_mm - 1.0;
    face.supports[0].rear_column_mm = columns.max_length_mm - 1.0;
    controller.decide(100_000_000, Some(&face), &mut out);
    assert_eq!((out.supports[0].front, out.supports[0].rear), (0, 0));
    assert!(out.supports[0].inhibit.intersects(Inhibit::FRONT_STROKE));
    assert!(out.supports[0].inhibit.intersects(Inhibit::REAR_STROKE));
    // Lower end: a target below the current flow count, sensor at the lower end.
    let (mut controller, _) = shieldpose_control::Controller::new(&cfg);
    controller.set_target(1, 1900.0, 0.0, TargetSource::Operator).unwrap();
    face.supports[0].front_column_mm = 2200.0;
    face.supports[0].rear_column_mm = 2200.0;
    controller.decide(0, Some(&face), &mut out);
    assert_eq!(out.supports[0].front, ValveCode::Lower.code());
    face.supports[0].front_column_mm = columns.min_length_mm + 1.0;
    face.supports[0].rear_column_mm = columns.min_length_mm + 1.0;
    controller.decide(100_000_000, Some(&face), &mut out);
    assert_eq!((out.supports[0].front, out.supports[0].rear), (0, 0));
    assert!(out.supports[0].inhibit.intersects(Inhibit::FRONT_STROKE));
}
