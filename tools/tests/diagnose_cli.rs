//! `shieldpose diagnose` from the command line: the blind check's options reach the run, and a
//! wrong one stops with exit code 2 and a message that names it (the binary built by cargo, no
//! mocks).

use std::process::{Command, Output};

fn diagnose(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_shieldpose")).arg("diagnose").args(args).output().expect("run shieldpose")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Each usage error exits with 2 and says what is wrong, before any dataset is made.
#[test]
fn blind_check_usage_errors_name_the_option() {
    for (args, says) in [
        (&["--blind-check", "1", "--blind-noise", "1/0"][..], "pitch noise (deg) 0 is outside"),
        (&["--blind-check", "1", "--blind-noise", "fine"][..], "expected precise, field, both or H/P"),
        (
            &["--blind-check", "1", "--blind-check-source", "synthetic", "--blind-effect-sizes", "wide"][..],
            "change the twin; the synthetic source has none of them",
        ),
        (
            &["--blind-check", "1", "--blind-check-source", "synthetic", "--blind-noise-dof", "4"][..],
            "--blind-noise-dof change the twin",
        ),
        (&["--blind-check", "1", "--blind-noise-dof", "2"][..], "--blind-noise-dof 2 is outside 3..=100"),
        (&["--blind-check", "1", "--blind-cg-spread", "600"][..], "--blind-cg-spread 600 mm is outside 0..=500 mm"),
        (&["--blind-check", "1", "--blind-effect-sizes", "huge"][..], "invalid value 'huge'"),
        (&["--blind-effect-sizes", "wide"][..], "--blind-check"),
    ] {
        let o = diagnose(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains(says), "{args:?}: {}", stderr(&o));
    }
}

/// A reference noise of one's own reaches the datasets: the JSON report carries it, and the
/// closing line names the wide effect sizes, the heavy-tailed noise and the centres of gravity's spread.
#[test]
fn blind_check_runs_at_a_custom_noise() {
    let o = diagnose(&["--blind-check", "1", "--blind-noise", "1.0/0.05", "--blind-rows", "120", "--json"]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let noise = &v[0]["noise"];
    assert_eq!(noise["sigma_h_mm"], 1.0, "{v}");
    assert_eq!(noise["sigma_pitch_deg"], 0.05, "{v}");
    let o = diagnose(&[
        "--blind-check",
        "1",
        "--blind-noise",
        "precise",
        "--blind-rows",
        "120",
        "--blind-effect-sizes",
        "wide",
        "--blind-noise-dof",
        "4",
        "--blind-cg-spread",
        "200",
    ]);
    assert!(matches!(o.status.code(), Some(0 | 1)), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("wide effect sizes (bulk modulus 800..3500 MPa"), "{text}");
    assert!(text.contains("reference noise a Student t with 4 degrees of freedom"), "{text}");
    assert!(text.contains("centres of gravity up to +-200 mm off"), "{text}");
}
