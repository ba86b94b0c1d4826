//! `publish_target` (what `shieldpose target` does) against a real control loop on a private
//! iceoryx2 instance: the record must reach a loop that is slow to run its first cycle (as on a
//! loaded or emulated machine, where the vcan closed-loop scenario once lost it to the publisher's
//! fixed 300 ms linger), and with no loop there the sender says so.

use shieldpose_config::control::ControlConfig;
use shieldpose_control::{ControlLoop, TargetDelivery, publish_target};
use shieldpose_shm_types::{LAYOUT_VERSION, TargetCommand, TargetSource};
use std::time::{Duration, Instant};

fn record(support: u16) -> TargetCommand {
    TargetCommand {
        sequence: 1,
        wall_clock_ns: 1,
        height_mm: 2300.0,
        pitch_deg: 0.0,
        support_id: support,
        source: TargetSource::Operator.code(),
        flags: 0,
        layout_version: LAYOUT_VERSION,
    }
}

/// The loop subscribes, then runs its first cycle only 1 s later: the sender stays until a cycle
/// begun after its record has run, and the loop accepts the target.
#[test]
fn a_target_reaches_a_loop_slow_to_start_its_cycles() {
    let instance = format!("td{}", std::process::id());
    let cfg = ControlConfig::from_toml_str(&format!("[ipc]\ninstance = \"{instance}\"\n"), "test", None)
        .expect("control config");
    let mut lp = ControlLoop::new(&cfg, None).expect("control loop");
    let inst = instance.clone();
    let sender = std::thread::spawn(move || {
        publish_target(Some(&inst), None, record(2), Duration::from_secs(10)).expect("publish target")
    });
    std::thread::sleep(Duration::from_secs(1));
    let start = Instant::now();
    let mut now_ns = 0u64;
    // A few cycles in any case: a record lost is not read by later ones either.
    while (!sender.is_finished() || now_ns < 500_000_000) && start.elapsed() < Duration::from_secs(15) {
        now_ns += 100_000_000;
        lp.cycle(now_ns).expect("control cycle");
        std::thread::sleep(Duration::from_millis(50));
    }
    let d = sender.join().expect("sender thread");
    assert_eq!(d, TargetDelivery { subscribed: true, read: true });
    assert_eq!(lp.summary().targets_accepted, 1, "{:?}", lp.summary());
}

/// No control loop on the instance: not subscribed, not read, after the wait.
#[test]
fn with_no_loop_the_sender_says_so() {
    let instance = format!("tn{}", std::process::id());
    let t0 = Instant::now();
    let d = publish_target(Some(&instance), None, record(3), Duration::from_millis(200)).expect("publish target");
    assert_eq!(d, TargetDelivery { subscribed: false, read: false });
    assert!(t0.elapsed() >= Duration::from_millis(200));
}
