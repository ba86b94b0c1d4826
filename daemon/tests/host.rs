//! Host integration tests of `shieldposed` with the candump source and a real iceoryx2
//! subscriber in another process (this test process): published attitudes against the solver,
//! flags and counters for stale, missing and malformed inputs, SIGTERM, restart after kill -9.

mod common;

use common::*;
use shieldpose_kinematics::Geometry;
use shieldpose_shm_types::{DecodeErrorCode, SupportStatus};
use std::time::{Duration, Instant};

/// Every support of every published sample equals the solver on the group means of the lengths
/// the log carried, to 1e-9 mm / 1e-9 deg (the daemon warm-starts; the reference is cold).
#[test]
fn published_attitudes_equal_the_solver() {
    let dir = Scratch::new("equal");
    let mut log = Log::default();
    let mut sent = Vec::new();
    let t0 = 1_700_000_000.0;
    for k in 0..150 {
        let t = t0 + k as f64 * 0.01;
        for n in 1..=3u8 {
            let s = 1700.0 + 2.0 * k as f64 + 40.0 * f64::from(n);
            let (fl, fr, rl, rr) = (s + 1.0, s - 1.0, s - 5.0 + 0.3 * k as f64, s - 6.0 + 0.3 * k as f64);
            log.lengths(t, n, fl, fr, rl, rr);
            log.pressures(t, n, [20.0, 20.5, 19.0, 19.5]);
            sent.push((n, 0.5 * (as_decoded(fl) + as_decoded(fr)), 0.5 * (as_decoded(rl) + as_decoded(rr))));
        }
    }
    let lp = dir.path("a.log");
    log.write(&lp);
    let cfg = config(&dir, "1-3", &lp, "");
    let inst = instance("equal");
    let mut child = spawn_daemon(&cfg, &inst, &["--exit-at-end"]);
    let sub = Sub::connect(&inst, Duration::from_secs(10));
    let (mut faces, mut stats) = (Vec::new(), Vec::new());
    let st = sub.drain_until_exit(&mut child, Duration::from_secs(20), &mut faces, &mut stats);
    assert!(faces.len() > 100, "only {} samples received", faces.len());
    let g = Geometry::paper();
    let mut checked = 0;
    let mut last_cycle = None;
    for f in &faces {
        if let Some(c) = last_cycle {
            assert_eq!(f.cycle, c + 1, "a sample was lost");
        }
        last_cycle = Some(f.cycle);
        assert_eq!(f.supports_in_use, 3);
        for a in f.in_use() {
            if a.status.contains(SupportStatus::MISSING) {
                continue;
            }
            assert!(
                sent.iter().any(|&(n, fr, re)| u16::from(n) == a.support_id
                    && fr == a.front_column_mm
                    && re == a.rear_column_mm),
                "support {} published lengths ({}, {}) that no frame carried",
                a.support_id,
                a.front_column_mm,
                a.rear_column_mm
            );
            let pose = g.forward_cold(a.front_column_mm, a.rear_column_mm).pose.unwrap();
            assert!((pose.height_mm - a.height_mm).abs() < 1e-9, "height {} vs {}", a.height_mm, pose.height_mm);
            assert!((pose.pitch_deg() - a.pitch_deg).abs() < 1e-9);
            assert!((pose.theta_rad[0].to_degrees() - a.rear_link_angle_deg).abs() < 1e-9);
            assert!((pose.theta_rad[7].to_degrees() - a.front_column_inclination_deg).abs() < 1e-9);
            let st =
                g.statics(&pose, g.group_force_n(a.front_pressure_mpa), g.group_force_n(a.rear_pressure_mpa)).unwrap();
            assert!((st.roof_load_n / 1e3 - a.roof_load_kn).abs() < 1e-6);
            checked += 1;
        }
    }
    assert!(checked > 300, "only {checked} support attitudes checked");
    // The last sample carries the last frames.
    let last = faces.last().unwrap();
    for n in 1..=3u8 {
        let want = sent.iter().rev().find(|s| s.0 == n).unwrap();
        let a = last.support(u16::from(n)).unwrap();
        assert_eq!((a.front_column_mm, a.rear_column_mm), (want.1, want.2));
    }
    assert!(st.success());
}

/// Stale, missing and malformed inputs get their flags, and the counters count them by kind.
#[test]
fn flags_and_counters() {
    let dir = Scratch::new("flags");
    let mut log = Log::default();
    let t0 = 1_700_000_000.0;
    for k in 0..100 {
        let t = t0 + k as f64 * 0.01;
        // 1: complete and fresh.
        log.lengths(t, 1, 2000.0, 2000.0, 2000.0, 2000.0);
        log.pressures(t, 1, [25.0; 4]);
        // 2: lengths only: pressure missing.
        log.lengths(t, 2, 1900.0, 1900.0, 1900.0, 1900.0);
        // 4: stops after 0.2 s: stale (stale_ms = 100).
        if k < 20 {
            log.lengths(t, 4, 1800.0, 1800.0, 1800.0, 1800.0);
            log.pressures(t, 4, [10.0; 4]);
        }
        // 5: a twisted canopy (left-right 40 mm) and a pressure above the plausible range.
        log.lengths(t, 5, 2020.0, 1980.0, 2000.0, 2000.0);
        log.pressures(t, 5, [25.0, 25.0, 70.0, 25.0]);
        // 6: good lengths, then an out-of-range length (a sensor fault code).
        if k < 50 {
            log.lengths(t, 6, 2000.0, 2000.0, 2000.0, 2000.0);
        } else {
            log.raw(t, "186", &[0xFF, 0xFF, 0xFF, 0xFF, 0x80, 0x84, 0x1E, 0x00]);
        }
        log.pressures(t, 6, [25.0; 4]);
        // 7: lowered from the roof, its columns carrying the canopy's weight and 8 kN more
        // (0.05 MPa of reading error on each group): a roof load, but no position.
        log.lengths(t, 7, 1800.0, 1800.0, 1810.0, 1810.0);
        log.pressures(t, 7, [0.5; 4]);
        if k % 10 == 0 {
            log.raw(t, "181", &[1, 2, 3, 4]); // wrong length
            log.raw(t, "7FF", &[0; 8]); // unknown id
            log.raw(t, "12345678", &[0; 8]); // unknown extended id
            log.line(&format!("({t:.6}) can0 181#R")); // remote frame
            log.line("this is not a candump line");
        }
    }
    let lp = dir.path("f.log");
    log.write(&lp);
    let cfg = config(&dir, "1-7", &lp, "[cycle]\nstale_ms = 100\n[checks]\nlr_mismatch_mm = 25\n");
    let inst = instance("flags");
    let mut child = spawn_daemon(&cfg, &inst, &["--exit-at-end"]);
    let sub = Sub::connect(&inst, Duration::from_secs(10));
    let (mut faces, mut stats) = (Vec::new(), Vec::new());
    let st = sub.drain_until_exit(&mut child, Duration::from_secs(20), &mut faces, &mut stats);
    assert!(st.success());
    let last = faces.last().expect("samples");
    let flags = |n: u16| last.support(n).unwrap().status;
    assert!(!flags(1).intersects(SupportStatus::GEOMETRY_INVALID.union(SupportStatus::STALE)), "{:?}", flags(1));
    assert!(flags(2).contains(SupportStatus::PRESSURE_MISSING) && last.support(2).unwrap().roof_load_kn.is_nan());
    assert!(flags(3).contains(SupportStatus::MISSING) && last.support(3).unwrap().height_mm.is_nan());
    assert!(flags(4).contains(SupportStatus::STALE) && flags(4).contains(SupportStatus::PRESSURE_STALE));
    assert!(last.support(4).unwrap().height_mm.is_finite(), "stale supports keep their last solution");
    assert!(flags(5).contains(SupportStatus::LR_MISMATCH) && flags(5).contains(SupportStatus::PRESSURE_RANGE));
    assert!(flags(6).contains(SupportStatus::DECODE_ERROR));
    // Support 6's rejected FL never reached the solver: it still shows the last good value.
    assert_eq!(last.support(6).unwrap().column_fl_mm, 2000.0);
    // Support 1, set at 25 MPa, has its roof load placed; support 7, lowered, has its roof load
    // published but under checks.roof_contact_min_kn (100 kN), so no position.
    let (set, lowered) = (last.support(1).unwrap(), last.support(7).unwrap());
    assert!(!set.status.contains(SupportStatus::NO_ROOF_LOAD) && set.roof_load_from_tip_mm.is_finite());
    assert!(lowered.status.contains(SupportStatus::NO_ROOF_LOAD), "{:?}", lowered.status);
    assert!(lowered.roof_load_from_tip_mm.is_nan() && (1.0..100.0).contains(&lowered.roof_load_kn), "{lowered:?}");
    let s = stats.last().expect("a stats sample");
    assert_eq!(s.decode_errors(DecodeErrorCode::WrongLength), 10);
    assert_eq!(s.decode_errors(DecodeErrorCode::UnknownId), 20);
    assert_eq!(s.decode_errors(DecodeErrorCode::RemoteFrame), 10);
    assert_eq!(s.decode_errors(DecodeErrorCode::OutOfRange), 50);
    assert_eq!(s.distinct_unknown_ids, 2);
    assert!(s.source_errors_total == 0, "candump malformed lines are counted by the source");
    assert_eq!(s.missing_supports, 1);
    assert!(s.stale_supports >= 1);
}

/// SIGTERM stops the daemon within one cycle (plus process start-up noise), exit code 0.
#[test]
fn sigterm_shuts_down_cleanly() {
    let dir = Scratch::new("term");
    let mut log = Log::default();
    for k in 0..2000 {
        log.lengths(1_700_000_000.0 + k as f64 * 0.01, 1, 2000.0, 2000.0, 2000.0, 2000.0);
    }
    let lp = dir.path("t.log");
    log.write(&lp);
    let cfg = config(&dir, "1", &lp, "");
    let inst = instance("term");
    let mut child = spawn_daemon(&cfg, &inst, &[]);
    let sub = Sub::connect(&inst, Duration::from_secs(10));
    let (mut faces, mut stats) = (Vec::new(), Vec::new());
    let start = Instant::now();
    while faces.len() < 20 {
        sub.drain(&mut faces, &mut stats);
        assert!(start.elapsed() < Duration::from_secs(10));
        std::thread::sleep(Duration::from_millis(2));
    }
    let t = Instant::now();
    // SAFETY: plain kill(2) on our child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let st = wait_exit(&mut child, Duration::from_secs(5));
    let took = t.elapsed();
    assert!(st.success(), "exit status {st:?}");
    assert!(took < Duration::from_millis(200), "shutdown took {took:?}");
}

/// After `kill -9` a new instance starts on the same services, and the existing subscriber
/// receives from it: nothing stale blocks it.
#[test]
fn restart_after_kill_9() {
    let dir = Scratch::new("kill");
    let mut log = Log::default();
    for k in 0..3000 {
        log.lengths(1_700_000_000.0 + k as f64 * 0.01, 1, 2000.0, 2000.0, 2000.0, 2000.0);
    }
    let lp = dir.path("k.log");
    log.write(&lp);
    let cfg = config(&dir, "1", &lp, "");
    let inst = instance("kill");
    let mut first = spawn_daemon(&cfg, &inst, &[]);
    let sub = Sub::connect(&inst, Duration::from_secs(10));
    let (mut faces, mut stats) = (Vec::new(), Vec::new());
    let wait_for = |faces: &mut Vec<Box<_>>, stats: &mut Vec<_>, n: usize| {
        let start = Instant::now();
        while faces.len() < n {
            sub.drain(faces, stats);
            assert!(start.elapsed() < Duration::from_secs(10), "no samples after restart");
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    wait_for(&mut faces, &mut stats, 10);
    first.kill().unwrap(); // SIGKILL
    first.wait().unwrap();
    faces.clear();
    let mut second = spawn_daemon(&cfg, &inst, &[]);
    wait_for(&mut faces, &mut stats, 10);
    // The new instance counts cycles from 0 again.
    assert!(faces.iter().any(|f| f.cycle < 20), "samples come from the new instance");
    unsafe { libc::kill(second.id() as i32, libc::SIGTERM) };
    let st = wait_exit(&mut second, Duration::from_secs(5));
    assert!(st.success());
    let err = std::io::read_to_string(second.stderr.take().unwrap()).unwrap();
    assert!(!err.contains("ERROR"), "{err}");
}
