//! The `gaitd` command line, driven as a user would: JSON on stdin.

#[path = "../crates/gaitd-core/tests/common/mod.rs"]
mod common;

use std::io::Write;
use std::process::{Command, Stdio};

/// Runs `gaitd` with a cache of its own (a fresh user cache directory):
/// no call sees another's answers.
fn run(args: &[&str], stdin: &str) -> (i32, String, String) {
    let home = tempfile::tempdir().unwrap();
    run_in(home.path(), args, stdin)
}

/// Runs `gaitd` with `home` as the user's cache directory.
fn run_in(home: &std::path::Path, args: &[&str], stdin: &str) -> (i32, String, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gaitd"))
        .args(args)
        .env("XDG_CACHE_HOME", home)
        .env_remove("GAITD_CLI_DB")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // A command that fails before it reads its input (a bad --speed)
    // may have closed stdin already: a flaky broken pipe, not a failure.
    if let Err(e) = child.stdin.take().unwrap().write_all(stdin.as_bytes()) {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "{e}");
    }
    let out = child.wait_with_output().unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8(out.stdout).unwrap(),
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn orbit_json(orbit: &[f64]) -> String {
    serde_json::json!({ "model": {"k": 10.0, "lb": 0.5}, "orbit": orbit }).to_string()
}

#[test]
fn residual_of_a_reference_orbit_is_small() {
    let Some(dir) = common::reference_dir() else { return };
    let orbit = common::load(&dir, "BE").orbits[40];
    let (code, out, err) = run(&["residual"], &orbit_json(orbit.as_array()));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!(v["max_abs_residual"].as_f64().unwrap() < 1e-9);
    assert_eq!(v["residual"].as_array().unwrap().len(), 22);
}

#[test]
fn correct_with_speed_lands_on_the_requested_speed() {
    let Some(dir) = common::reference_dir() else { return };
    let mut orbit = common::load(&dir, "BG").orbits[60];
    for v in orbit.0.iter_mut() {
        *v += 1e-3;
    }
    let (code, out, err) = run(&["correct", "--speed", "5.25"], &orbit_json(orbit.as_array()));
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert!((v["speed"].as_f64().unwrap() - 5.25).abs() <= 1e-9);
    assert!(v["max_abs_residual"].as_f64().unwrap() <= 1e-10);
    assert_eq!(v["orbit"].as_array().unwrap().len(), 22);
    assert!(v["period"].as_f64().unwrap() > 0.0);
}

#[test]
fn bad_input_is_one_line_naming_the_problem() {
    let orbit = vec![1.0; 22];
    let cases: Vec<(Vec<&str>, String, &str)> = vec![
        (vec!["residual"], r#"{"orbit": [1, 2"#.into(), "invalid input JSON"),
        (vec!["residual"], r#"{"orbit": [1, 2, 3]}"#.into(), "22 numbers"),
        (
            vec!["residual"],
            serde_json::json!({"model": {"k": -1}, "orbit": orbit}).to_string(),
            "leg_stiffness",
        ),
        (
            vec!["residual"],
            serde_json::json!({"model": {"lb": 1.5}, "orbit": orbit}).to_string(),
            "(0, 1)",
        ),
        (
            vec!["correct"],
            serde_json::json!({"model": {"J": 0}, "orbit": orbit}).to_string(),
            "pitch_inertia",
        ),
        (
            vec!["correct"],
            serde_json::json!({"model": {"bogus": 1}, "orbit": orbit}).to_string(),
            "bogus",
        ),
        (vec!["correct", "--speed", "1e9"], orbit_json(&orbit), "--speed"),
        (vec!["residual"], "not json".into(), "invalid input JSON"),
        (
            vec!["atlas", "--model", "[10, 20, 2, 1, 0.5, 1]"],
            String::new(),
            "JSON object",
        ),
        (vec!["solve", "--gait", "XX", "--speed", "5"], String::new(), "--gait"),
        (
            vec!["solve", "--gait", "BG", "--speed", "5", "--model", r#"{"lb": 2}"#],
            String::new(),
            "com_from_hind_hip",
        ),
        (vec!["atlas", "--max-speed", "-1"], String::new(), "--max-speed"),
        // The atlas holds forward gaits only: a backward speed is refused
        // up front, with the range, as by the API.
        (
            vec!["solve", "--gait", "BG", "--speed", "-5"],
            String::new(),
            "in [0, 20]",
        ),
    ];
    for (args, input, needle) in cases {
        let (code, _, err) = run(&args, &input);
        assert_ne!(code, 0, "{args:?} {input}");
        assert_eq!(err.trim().lines().count(), 1, "more than one line: {err}");
        assert!(err.contains(needle), "{err:?} should mention {needle}");
        assert!(!err.contains("panicked") && !err.contains("backtrace"), "{err}");
    }
}

#[test]
fn a_guess_far_from_any_orbit_fails_cleanly() {
    let mut orbit = vec![0.0; 22];
    orbit[1] = 1.2;
    orbit[21] = 1.0;
    let (code, _, err) = run(&["correct"], &orbit_json(&orbit));
    assert_ne!(code, 0);
    assert!(err.starts_with("error: "), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}

#[test]
fn a_robot_in_si_units_gets_its_period_and_speed_scaled() {
    // The reference model as a 12 kg robot with 0.3 m legs.
    let params = gaitd_core::model::ModelParams::default();
    let robot = gaitd_core::robot::Robot::from_params(&params, 12.0, 0.3, 9.81);
    let velocity = (9.81_f64 * 0.3).sqrt();
    let speed_si = 5.0 * velocity;
    let robot_json = serde_json::to_string(&robot).unwrap();
    let (code, out, err) = run(
        &[
            "solve",
            "--gait",
            "BG",
            "--speed",
            &speed_si.to_string(),
            "--robot",
            &robot_json,
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let period = v["period"].as_f64().unwrap();
    assert!((v["speed"].as_f64().unwrap() - 5.0).abs() <= 1e-9);
    assert!((v["si"]["period_s"].as_f64().unwrap() - period * (0.3_f64 / 9.81).sqrt()).abs() < 1e-12);
    assert!((v["si"]["speed_m_per_s"].as_f64().unwrap() - speed_si).abs() < 1e-9);
    assert!((v["parameters_used"]["leg_stiffness"].as_f64().unwrap() - 10.0).abs() < 1e-9);
    let (code, _, err) = run(
        &["solve", "--gait", "BG", "--speed", "1", "--robot", r#"{"mass_kg": 12}"#],
        "",
    );
    assert_ne!(code, 0);
    assert!(err.contains("--robot"), "{err}");
}

fn twelve_kg_robot() -> serde_json::Value {
    let robot = gaitd_core::robot::Robot::from_params(&gaitd_core::model::ModelParams::default(), 12.0, 0.3, 9.81);
    serde_json::json!(robot)
}

#[test]
fn a_robot_without_the_gait_at_its_speed_is_told_the_speeds_in_m_per_s() {
    // HG exists on the reference model, but not at apex speed 8.
    let unit = (9.81_f64 * 0.3).sqrt();
    let speed = (8.0 * unit).to_string();
    let robot = twelve_kg_robot().to_string();
    let (code, _, err) = run(&["solve", "--gait", "HG", "--speed", &speed, "--robot", &robot], "");
    assert_ne!(code, 0);
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(
        err.contains(&format!("does not exist at {:.4} m/s (apex speed 8)", 8.0 * unit)),
        "{err}"
    );
    assert!(
        err.contains("] m/s (apex speed ["),
        "the intervals in m/s and in the model's units: {err}"
    );
}

#[test]
fn a_robot_speed_or_field_out_of_range_is_named_in_si_units() {
    let robot = twelve_kg_robot().to_string();
    let (code, _, err) = run(&["solve", "--gait", "BG", "--speed", "40", "--robot", &robot], "");
    assert_ne!(code, 0);
    let top = 20.0 * (9.81_f64 * 0.3).sqrt();
    assert!(
        err.contains(&format!(
            "--speed 40 m/s is out of range for this robot: must be finite and in [0.0000, {top:.4}] m/s"
        )),
        "{err}"
    );
    let mut bad = twelve_kg_robot();
    bad["mass_kg"] = serde_json::json!("NaN");
    let (code, _, err) = run(
        &["solve", "--gait", "BG", "--speed", "5", "--robot", &bad.to_string()],
        "",
    );
    assert_ne!(code, 0);
    assert!(
        err.contains("--robot: robot field `mass_kg` is a string, not a number"),
        "{err}"
    );
    assert!(err.contains("[1e-5, 1e5] kg"), "{err}");
}

#[test]
fn locus_of_a_prints_its_curves_and_bad_requests_name_the_field() {
    let (code, out, err) = run(
        &[
            "locus",
            "--point",
            "A",
            "--parameter",
            "lb",
            "--from",
            "0.495",
            "--to",
            "0.505",
            "--step",
            "0.005",
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["parameters_used"]["com_from_hind_hip"], 0.5);
    let loci = v["loci"].as_array().unwrap();
    assert_eq!(loci.len(), 2);
    for locus in loci {
        let points = locus["points"].as_array().unwrap();
        assert!(points.len() > 3);
        let a = points.iter().find(|p| p["value"] == 0.5).unwrap();
        assert!((a["speed"].as_f64().unwrap() - 4.434).abs() < 5e-3);
        assert!(points.iter().all(|p| p["max_abs_residual"].as_f64().unwrap() <= 1e-9));
    }
    let (code, _, err) = run(
        &[
            "locus",
            "--point",
            "A",
            "--parameter",
            "mass",
            "--from",
            "0.4",
            "--to",
            "0.6",
        ],
        "",
    );
    assert_ne!(code, 0);
    assert!(
        err.contains("--parameter") && err.contains("com_from_hind_hip (lb)"),
        "{err}"
    );
    let (code, _, err) = run(
        &[
            "locus",
            "--point",
            "A",
            "--parameter",
            "lb",
            "--from",
            "0.6",
            "--to",
            "0.7",
        ],
        "",
    );
    assert_ne!(code, 0);
    assert!(
        err.contains("must contain the model's com_from_hind_hip = 0.5"),
        "{err}"
    );
}

#[test]
fn atlas_of_an_off_centre_model_reports_its_homotopy_and_folds() {
    let (code, out, err) = run(&["atlas", "--model", r#"{"lb": 0.45}"#, "--max-speed", "6"], "");
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["seeding"]["homotopy_from"]["com_from_hind_hip"], 0.5);
    let samples = v["seeding"]["samples"].as_array().unwrap();
    assert!(samples.iter().any(|s| s["outcome"] == "arrived"));
    assert!(samples
        .iter()
        .all(|s| ["arrived", "on_branch", "vanished", "not_followed"].contains(&s["outcome"].as_str().unwrap())));
    let branches = v["branches"].as_array().unwrap();
    assert!(branches.iter().all(|b| b["speed_folds"].is_array()));
    // `gaits` summarises the orbits: every orbit's speed lies in an
    // interval of its gait, and every interval ends on orbits of it.
    let gaits = v["gaits"].as_object().unwrap();
    assert!(gaits.contains_key("BG"), "{gaits:?}");
    // No pronking at a forward speed off centre (MODEL.md §4).
    if let Some(pf) = gaits.get("PF") {
        assert!(
            pf.as_array().unwrap().iter().all(|i| i[1].as_f64().unwrap() <= 0.1),
            "{pf}"
        );
    }
    let orbits: Vec<(&str, f64, f64)> = branches
        .iter()
        .flat_map(|b| b["orbits"].as_array().unwrap())
        .map(|o| {
            (
                o["gait"].as_str().unwrap(),
                o["speed"].as_f64().unwrap(),
                o["dphi"].as_f64().unwrap(),
            )
        })
        .collect();
    for (gait, intervals) in gaits {
        let intervals: Vec<(f64, f64)> = intervals
            .as_array()
            .unwrap()
            .iter()
            .map(|i| (i[0].as_f64().unwrap(), i[1].as_f64().unwrap()))
            .collect();
        assert!(intervals.windows(2).all(|w| w[0].1 < w[1].0), "{gait}: {intervals:?}");
        let speeds: Vec<f64> = orbits
            .iter()
            .filter(|(g, _, _)| g == gait)
            .map(|&(_, v, _)| v)
            .collect();
        // A located gait switch (pitch rate zero, classified gathered)
        // ends the intervals of both gaits it separates.
        let switches: Vec<f64> = orbits
            .iter()
            .filter(|&&(_, _, dphi)| dphi.abs() <= gaitd_core::gait::GAIT_SWITCH_PITCH_RATE)
            .map(|&(_, v, _)| v)
            .collect();
        // The intervals are clipped to the forward window (speed >= 0) and
        // leave out runs of zero width to 1e-9 (`Atlas::intervals`), such
        // as one that only touches the window at a gait switch on the
        // in-place hop (lb = 0.45 has one at speed 2.5e-11).
        for &v in speeds.iter().filter(|&&v| v > 1e-9) {
            assert!(
                intervals.iter().any(|&(a, b)| a <= v && v <= b),
                "{gait} at {v} outside {intervals:?}"
            );
        }
        // A junction (an orbit of a more symmetric gait: a bifurcation
        // point, or where the branch returns into its parent) ends the runs
        // beside it too.
        let own: gaitd_core::gait::Gait = gait.parse().unwrap();
        let junctions: Vec<f64> = orbits
            .iter()
            .filter(|(g, _, _)| {
                let at = g.parse::<gaitd_core::gait::Gait>().unwrap().subspace();
                at != own.subspace() && own.subspace().contains(at)
            })
            .map(|&(_, v, _)| v)
            .collect();
        for &(a, b) in &intervals {
            assert!(a >= 0.0 && a < b, "{gait}: [{a}, {b}]");
            let on_end = |v: f64| speeds.contains(&v) || switches.contains(&v) || junctions.contains(&v);
            assert!((a == 0.0 || on_end(a)) && on_end(b), "{gait}: [{a}, {b}]");
        }
    }
}

#[test]
fn solve_on_a_model_never_seen_finds_the_gait_by_homotopy_or_says_it_is_absent() {
    let model = r#"{"lb": 0.45, "kr": 1.1}"#;
    let (code, out, err) = run(&["solve", "--gait", "BG", "--speed", "4", "--model", model], "");
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["gait"], "BG");
    assert!((v["speed"].as_f64().unwrap() - 4.0).abs() <= 1e-9);
    assert!(v["max_abs_residual"].as_f64().unwrap() <= 1e-9);
    assert_eq!(v["parameters_used"]["stiffness_ratio"], 1.1);
    // Pronking does not exist at a forward speed on this model.
    let (code, _, err) = run(&["solve", "--gait", "PF", "--speed", "3", "--model", model], "");
    assert_ne!(code, 0);
    assert!(err.contains("does not exist at apex speed 3"), "{err}");
}

/// The service's database in a checkout is not tracked.
#[test]
fn gaitd_db_is_git_ignored() {
    let ignore = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/.gitignore")).unwrap();
    let lines: Vec<&str> = ignore.lines().map(str::trim).collect();
    assert!(
        lines.iter().any(|l| *l == "/gaitd.db" || *l == "gaitd.db"),
        ".gitignore: {ignore}"
    );
    assert!(lines.contains(&"/gaitd.db-*"), ".gitignore: {ignore}");
}

#[test]
fn the_cache_answers_a_repeated_solve_without_computing_and_atlas_fills_it() {
    let home = tempfile::tempdir().unwrap();
    let solve = ["solve", "--gait", "BG", "--speed", "5"];
    let (code, out, err) = run_in(home.path(), &solve, "");
    assert_eq!(code, 0, "{err}");
    let first: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(first["source"], "computed");
    // The default file, under the user's cache directory.
    let file = home.path().join("gaitd/cli.db");
    assert!(file.is_file(), "no cache at {}", file.display());
    assert_eq!(first["cache"], file.to_str().unwrap());
    assert!(first["orbit_id"].as_i64().is_some(), "{first}");

    // The same request: the cached answer, nothing computed, the same
    // orbit bit for bit.
    let (code, out, err) = run_in(home.path(), &solve, "");
    assert_eq!(code, 0, "{err}");
    let second: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(second["source"], "cached_answer");
    assert!(err.contains("answered from the cache"), "{err}");
    assert_eq!(second["orbit_id"], first["orbit_id"]);
    assert_eq!(second["orbit"], first["orbit"]);
    assert_eq!(
        second["orbits"].as_array().unwrap().len(),
        first["orbits"].as_array().unwrap().len()
    );

    // Without the cache: computed again, nothing kept.
    let (code, out, err) = run_in(home.path(), &[&solve[..], &["--no-cache"]].concat(), "");
    assert_eq!(code, 0, "{err}");
    let uncached: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(uncached["source"], "computed");
    assert!(
        uncached["orbit_id"].is_null() && uncached["cache"].is_null(),
        "{uncached}"
    );
    assert_eq!(uncached["orbit"], first["orbit"]);

    // `gaitd atlas` keeps the whole atlas in another file (--db); every
    // gait at any speed in its window is then solved on it.
    let db = home.path().join("elsewhere.db");
    let db = db.to_str().unwrap();
    let (code, _, err) = run_in(home.path(), &["atlas", "--db", db], "");
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = run_in(home.path(), &["atlas", "--db", db], "");
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("solved on the atlas cached"),
        "the second atlas was computed: {err}"
    );
    let (code, out, err) = run_in(
        home.path(),
        &["solve", "--gait", "HG", "--speed", "4.2", "--db", db],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let on_atlas: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(on_atlas["source"], "cached_atlas");
    assert_eq!(on_atlas["gait"], "HG");
    assert!((on_atlas["speed"].as_f64().unwrap() - 4.2).abs() <= 1e-9);
    assert!(on_atlas["max_abs_residual"].as_f64().unwrap() <= 1e-9);

    // A --db that cannot be opened is an error naming it.
    let (code, _, err) = run_in(
        home.path(),
        &["solve", "--gait", "BG", "--speed", "5", "--db", "/proc/no/such.db"],
        "",
    );
    assert_eq!(code, 1);
    assert!(err.starts_with("error: --db /proc/no/such.db"), "{err}");
}

#[test]
fn trajectory_writes_joint_space_references_in_every_format_for_a_robot() {
    let home = tempfile::tempdir().unwrap();
    let robot = twelve_kg_robot().to_string();
    let velocity = (9.81_f64 * 0.3).sqrt();
    let speed = (5.0 * velocity).to_string();
    let base = [
        "trajectory",
        "--gait",
        "BG",
        "--speed",
        &speed,
        "--robot",
        &robot,
        "--rate-hz",
        "500",
        "--grid",
        "exact",
        "--loop",
        "--thigh",
        "0.16",
        "--shank",
        "0.16",
    ];
    let (code, out, err) = run_in(home.path(), &base, "");
    assert_eq!(code, 0, "{err}");
    let t: serde_json::Value = serde_json::from_str(&out).unwrap();
    let names: Vec<&str> = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    for column in ["t", "phase", "hip_angle_BL", "knee_angle_FR", "joint_foot_y_FL"] {
        assert!(names.contains(&column), "no {column} in {names:?}");
    }
    let rows = t["rows"].as_array().unwrap();
    // The exact 500 Hz clock from the apex, one stride without its end.
    let period_s = t["period"].as_f64().unwrap();
    assert_eq!(rows.len(), (period_s * 500.0).ceil() as usize, "{period_s}");
    for (k, row) in rows.iter().enumerate() {
        assert!((row[0].as_f64().unwrap() - k as f64 / 500.0).abs() <= 1e-12);
    }
    // The second call answers from the cache.
    let npz = home.path().join("bg.npz");
    let amp = home.path().join("bg.json");
    let (code, _, err) = run_in(
        home.path(),
        &[&base[..], &["--format", "npz", "--output", npz.to_str().unwrap()]].concat(),
        "",
    );
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("answered from the cache"), "{err}");
    let bytes = std::fs::read(&npz).unwrap();
    assert_eq!(&bytes[..2], b"PK", "a zip archive");
    let (code, _, err) = run_in(
        home.path(),
        &[&base[..], &["--format", "amp", "-o", amp.to_str().unwrap()]].concat(),
        "",
    );
    assert_eq!(code, 0, "{err}");
    let a: serde_json::Value = serde_json::from_slice(&std::fs::read(&amp).unwrap()).unwrap();
    assert_eq!(a["LoopMode"], "Wrap");
    assert!((a["FrameDuration"].as_f64().unwrap() - 1.0 / 500.0).abs() <= 1e-15);
    assert_eq!(a["Frames"].as_array().unwrap().len(), rows.len());
    for format in ["csv", "events.csv", "ocs2"] {
        let (code, out, err) = run_in(home.path(), &[&base[..], &["--format", format]].concat(), "");
        assert_eq!(code, 0, "{format}: {err}");
        assert!(!out.is_empty(), "{format}");
    }
    // The OCS2 schedule of bounding: the contact modes the events table
    // implies (from the apex, in flight), switching at the events' times.
    let (_, out, _) = run_in(home.path(), &[&base[..7], &["--format", "ocs2"]].concat(), "");
    let ocs2: serde_json::Value = serde_json::from_str(&out).unwrap();
    let (_, out, _) = run_in(home.path(), &[&base[..7], &["--format", "events.csv"]].concat(), "");
    let bit = |leg: &str| match leg {
        "FL" => 8,
        "FR" => 4,
        "BL" => 2,
        "BR" => 1,
        other => panic!("leg {other}"),
    };
    let (mut modes, mut times, mut mode) = (vec![0u64], Vec::<f64>::new(), 0u64);
    for line in out.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let time: f64 = cells[3].parse().unwrap();
        if times.last() != Some(&time) {
            if !times.is_empty() {
                modes.push(mode);
            }
            times.push(time);
        }
        mode = match cells[1] {
            "touchdown" => mode | bit(cells[0]),
            _ => mode & !bit(cells[0]),
        };
    }
    modes.push(mode);
    assert_eq!(mode, 0, "the stride ends in flight");
    assert_eq!(ocs2["modeSequence"], serde_json::json!(modes));
    // Bounding: the hind pair lands first, then the front pair.
    assert_eq!((modes[1], modes[modes.len() - 2]), (3, 12), "{modes:?}");
    let switching: Vec<f64> = ocs2["switchingTimes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(switching[1..switching.len() - 1], times[..]);
    assert_eq!(
        (switching[0], switching[switching.len() - 1]),
        (0.0, ocs2["period"].as_f64().unwrap())
    );
    let (code, out, err) = run_in(home.path(), &[&base[..], &["--format", "csv"]].concat(), "");
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), rows.len() + 1, "a header and one line per sample");

    // Bad options name themselves and what they take.
    for (extra, expected) in [
        (&["--format", "xml"][..], "--format"),
        (&["--grid", "round"][..], "--grid"),
        (
            &["--thigh", "0.2", "--shank", "0.2", "--knee", "sideways"][..],
            "--knee",
        ),
        (&["--rate-hz", "0"][..], "--rate-hz"),
        (&["--rank", "99"][..], "--rank"),
    ] {
        let (code, _, err) = run_in(home.path(), &[&base[..7], extra].concat(), "");
        assert_eq!(code, 1, "{extra:?}: {err}");
        // One error line (after the cache's notice, for --rank).
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error:")).collect();
        assert_eq!(errors.len(), 1, "{err}");
        assert!(errors[0].starts_with(&format!("error: {expected}")), "{extra:?}: {err}");
    }
    let short = [&base[..12], &["--thigh", "0.1", "--shank", "0.1"]].concat();
    let (code, _, err) = run_in(home.path(), &short, "");
    assert_eq!(code, 1);
    assert!(
        err.starts_with("error: --shank") && err.contains("0.3"),
        "the reach, in m: {err}"
    );
    let bad_thigh = [&base[..12], &["--thigh", "-1", "--shank", "0.2"]].concat();
    let (code, _, err) = run_in(home.path(), &bad_thigh, "");
    assert_eq!(code, 1);
    assert!(
        err.starts_with("error: --thigh -1 is out of range") && err.contains(" m"),
        "{err}"
    );
}

#[test]
fn design_gives_the_twelve_kg_robot_bounding_at_2_m_s_or_names_the_bound_that_stops_it() {
    let robot = twelve_kg_robot().to_string();
    // Swing frequency free: a slower swing.
    let (code, out, err) = run(
        &[
            "design",
            "--robot",
            &robot,
            "--gait",
            "BG",
            "--speed",
            "2",
            "--free",
            r#"{"swing_frequency_hz": [0.5, 6]}"#,
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["outcome"], "found", "{j}");
    let f = j["robot"]["swing_frequency_hz"].as_f64().unwrap();
    assert!(f > 0.5 && f < 4.07, "{f}");
    assert_eq!(
        j["robot"]["pitch_inertia_kg_m2"],
        twelve_kg_robot()["pitch_inertia_kg_m2"]
    );
    assert_eq!(j["orbit"].as_array().unwrap().len(), 22);
    assert!(j["parameters_used"]["swing_stiffness"].as_f64().unwrap() < 20.0);
    let interval = j["interval"].as_array().unwrap();
    assert!(interval[0].as_f64().unwrap() <= 2.0 + 1e-9 && interval[1].as_f64().unwrap() >= 2.0);
    // The designed robot solves to BG at 2 m/s.
    let designed = j["robot"].to_string();
    let (code, out, err) = run(&["solve", "--robot", &designed, "--gait", "BG", "--speed", "2"], "");
    assert_eq!(code, 0, "{err}");
    let solved: serde_json::Value = serde_json::from_str(&out).unwrap();
    let (a, b) = (solved["orbit"].as_array().unwrap(), j["orbit"].as_array().unwrap());
    assert!(
        a.iter()
            .zip(b)
            .all(|(x, y)| (x.as_f64().unwrap() - y.as_f64().unwrap()).abs() <= 1e-9),
        "{solved}"
    );

    // Bounds that exclude every design: the answer says so, naming the bound.
    let (code, out, err) = run(
        &[
            "design",
            "--robot",
            &robot,
            "--gait",
            "BG",
            "--speed",
            "2",
            "--free",
            r#"{"pitch_inertia_kg_m2": [1.9, 2.16]}"#,
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["outcome"], "none", "{j}");
    assert!(
        j["reason"]
            .as_str()
            .unwrap()
            .contains("stopped by the bound pitch_inertia_kg_m2 = 1.9"),
        "{j}"
    );
    assert_eq!(j["bounds_reached"], serde_json::json!([["pitch_inertia_kg_m2", 1.9]]));
    assert_eq!(j["robot"]["pitch_inertia_kg_m2"], 1.9);

    // A field a design cannot change is refused, naming it.
    let (code, _, err) = run(
        &[
            "design",
            "--robot",
            &robot,
            "--gait",
            "BG",
            "--speed",
            "2",
            "--free",
            r#"{"mass_kg": [1, 20]}"#,
        ],
        "",
    );
    assert_eq!(code, 1);
    assert!(err.contains("free.mass_kg") && err.lines().count() == 1, "{err}");
}

#[test]
fn map_prints_each_gait_s_intervals_per_sample_as_json_or_csv() {
    // Bounding alone (its targeted atlas), two samples of pitch inertia.
    let args = ["map", "--over", r#"{"J": [1.9, 2.1, 2]}"#, "--gait", "BG"];
    let (code, out, err) = run(&args, "");
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["axes"][0]["name"], "pitch_inertia");
    assert_eq!(j["axes"][0]["values"], serde_json::json!([1.9, 2.1]));
    assert_eq!(j["speed_unit"], "sqrt(g L)");
    let points = j["points"].as_array().unwrap();
    assert_eq!(points.len(), 2);
    for p in points {
        assert!(p["error"].is_null(), "{p}");
        assert_eq!(p["gaits"][0]["gait"], "BG", "{p}");
        let lower = &p["gaits"][0]["intervals"][0]["lower"];
        assert_eq!(lower["kind"]["kind"], "fold", "{p}");
        assert!(lower["speed"].as_f64().unwrap() > 4.0, "{p}");
        assert!(lower["derivatives"]["pitch_inertia"].as_f64().unwrap() > 0.0, "{p}");
    }
    // The fold moves up with the inertia.
    let fold = |i: usize| {
        points[i]["gaits"][0]["intervals"][0]["lower"]["speed"]
            .as_f64()
            .unwrap()
    };
    assert!(fold(1) > fold(0));

    let (code, csv, err) = run(&[&args[..], &["--format", "csv"]].concat(), "");
    assert_eq!(code, 0, "{err}");
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "pitch_inertia,gait,lower_speed,lower_kind,upper_speed,upper_kind,d_lower_d_pitch_inertia,d_upper_d_pitch_inertia,error"
    );
    let rows: usize = points
        .iter()
        .map(|p| p["gaits"][0]["intervals"].as_array().unwrap().len())
        .sum();
    assert_eq!(lines.len(), 1 + rows, "{csv}");
    let first: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(first.len(), 9);
    assert_eq!((first[0], first[1], first[3]), ("1.9", "BG", "fold"));
    assert_eq!(first[2].parse::<f64>().unwrap(), fold(0), "the same digits as the JSON");

    // A robot: its field, speeds in m/s.
    let robot = twelve_kg_robot().to_string();
    let (code, out, err) = run(
        &[
            "map",
            "--robot",
            &robot,
            "--over",
            r#"{"pitch_inertia_kg_m2": [2.052, 2.268, 2]}"#,
            "--gait",
            "BG",
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let r: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(r["speed_unit"], "m/s");
    assert_eq!(r["axes"][0]["name"], "pitch_inertia_kg_m2");
    let unit = (9.81_f64 * 0.3).sqrt();
    let robot_fold = r["points"][0]["gaits"][0]["intervals"][0]["lower"]["speed"]
        .as_f64()
        .unwrap();
    assert!(
        (robot_fold - fold(0) * unit).abs() <= 1e-9,
        "{robot_fold} vs {}",
        fold(0) * unit
    );

    // Bad requests: one line naming the field.
    for (over, field) in [
        (r#"{"J": [2.1, 1.9, 3]}"#, "axes.pitch_inertia"),
        (r#"{"J": [1.9, 2.1, 1]}"#, "axes.pitch_inertia.samples"),
        (r#"{"mass": [1, 2, 3]}"#, "axes.mass"),
        ("[1, 2]", "--over must be a JSON object"),
    ] {
        let (code, _, err) = run(&["map", "--over", over], "");
        assert_eq!(code, 1, "{over}");
        assert!(err.contains(field) && err.lines().count() == 1, "{over}: {err}");
    }
}

#[test]
fn design_objective_asks_for_a_stable_orbit_or_names_the_least_spectral_radius_tried() {
    // BG at 5 on the reference model is unstable (spectral radius ~3.7),
    // and no pitch inertia in [1.8, 2.2] makes it stable.
    let (code, out, err) = run(
        &[
            "design",
            "--model",
            "{}",
            "--gait",
            "BG",
            "--speed",
            "5",
            "--free",
            r#"{"pitch_inertia": [1.8, 2.2]}"#,
            "--objective",
            "stable",
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["outcome"], "none", "{j}");
    assert_eq!(j["objective"], "stable", "{j}");
    assert!(j["best_spectral_radius"].as_f64().unwrap() > 1.0, "{j}");
    assert!(j["reason"].as_str().unwrap().contains("stable BG"), "{j}");
    // An objective that does not exist is refused, naming the flag.
    let (code, _, err) = run(
        &[
            "design",
            "--model",
            "{}",
            "--gait",
            "BG",
            "--speed",
            "5",
            "--free",
            r#"{"pitch_inertia": [1.8, 2.2]}"#,
            "--objective",
            "fastest",
        ],
        "",
    );
    assert_ne!(code, 0);
    assert!(err.contains("--objective"), "{err}");
}

#[test]
fn sweep_tabulates_each_model_s_gaits_as_csv_and_names_the_flag_it_refuses() {
    let (code, out, err) = run(
        &[
            "sweep",
            "--grid",
            r#"{"J": [1.5, 2.0, 2]}"#,
            "--max-speed",
            "6",
            "--format",
            "csv",
        ],
        "",
    );
    assert_eq!(code, 0, "{err}");
    let mut lines = out.lines();
    assert!(lines.next().unwrap().starts_with("point,k,ks,J,l,lb,kr,gait,"));
    let rows: Vec<&str> = lines.collect();
    // Both points, each with pronking and bounding at least.
    for (point, j) in [("0", "1.5"), ("1", "2")] {
        for gait in ["PF", "BG"] {
            assert!(
                rows.iter().any(|r| {
                    let f: Vec<&str> = r.split(',').collect();
                    f[0] == point && f[3] == j && f[7] == gait
                }),
                "point {point} {gait}: {out}"
            );
        }
    }
    let (code, out, err) = run(&["sweep", "--points", r#"[{}, {"J": 1.5}]"#, "--max-speed", "6"], "");
    assert_eq!(code, 0, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["rows"].as_array().unwrap().len(), 2);
    assert_eq!(j["rows"][1]["params"]["pitch_inertia"], 1.5);
    let (code, _, err) = run(&["sweep", "--grid", r#"{"k": [15, 5, 3]}"#], "");
    assert_ne!(code, 0);
    assert!(err.contains("--grid") && err.contains("grid.k"), "{err}");
    let (code, _, err) = run(&["sweep", "--points", r#"[{"zz": 1}]"#], "");
    assert_ne!(code, 0);
    assert!(err.contains("points[0].zz"), "{err}");
}
