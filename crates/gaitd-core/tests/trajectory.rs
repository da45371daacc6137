//! Reference trajectories sampled from published orbits: sample grids
//! (uniform, exact clock, loops), periodicity, SI scaling, contacts,
//! agreement with direct integration, accelerations against finite
//! differences, the events table, CSV/JSON output, input validation and
//! the gait timing summary.

mod common;

use gaitd_core::integrate::{Dop853, Stats, StepMemory};
use gaitd_core::model::{state, Contact, Model, STATE_DIM};
use gaitd_core::orbit::layout::{self, OrbitVector};
use gaitd_core::orbit::stride::{run_stride, simulate, EventKind, StrideError};
use gaitd_core::robot::Scaling;
use gaitd_core::trajectory::{
    events, sample, sample_with, timing_summary, Grid, Sample, Sampling, Trajectory, TrajectoryError, COLUMN_COUNT,
};

const LEGS: [&str; 4] = ["BL", "FL", "BR", "FR"];

/// A bounding (BG) orbit from the middle of the published branch.
fn bg_orbit() -> Option<OrbitVector> {
    let dir = common::reference_dir()?;
    let branch = common::load(&dir, "BG");
    Some(branch.orbits[branch.orbits.len() / 2])
}

/// A half-bounding (HG) orbit: its hind legs land apart.
fn hg_orbit() -> Option<OrbitVector> {
    let dir = common::reference_dir()?;
    let branch = common::load(&dir, "HG");
    Some(branch.orbits[branch.orbits.len() / 2])
}

fn pf_orbit() -> Option<OrbitVector> {
    let dir = common::reference_dir()?;
    let branch = common::load(&dir, "PF");
    Some(branch.orbits[branch.orbits.len() / 2])
}

fn robot() -> Scaling {
    Scaling::new(12.0, 0.3, 9.81).unwrap()
}

fn col(traj: &Trajectory, name: &str) -> usize {
    traj.column_index(name).unwrap_or_else(|| panic!("no column {name}"))
}

/// Columns that repeat every stride without a shift.
fn is_periodic(name: &str) -> bool {
    name != "t" && name != "x" && name != "stride" && !name.starts_with("foot_x")
}

/// Columns shifted forward by the stride displacement every stride.
fn is_shifted(name: &str) -> bool {
    name == "x" || name.starts_with("foot_x")
}

/// The convention: `floor(strides * T * rate) + 1` samples, uniformly
/// spaced from t = 0 to t = strides * T inclusive.
#[test]
fn sample_count_and_grid_follow_the_convention() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    let period = orbit.period();
    let ts = (0.3f64 / 9.81).sqrt();
    let cases: [(f64, usize, Option<Scaling>, f64); 5] = [
        (100.0, 1, None, period),
        (100.0, 3, None, period),
        (37.0, 2, None, period),
        (1000.0, 1, Some(robot()), period * ts),
        (500.0, 5, Some(robot()), period * ts),
    ];
    for (rate, strides, scaling, t_out) in cases {
        let product = strides as f64 * t_out * rate;
        assert!(
            (product - product.round()).abs() > 1e-6,
            "pick a rate off the integer grid"
        );
        let expected = product.floor() as usize + 1;
        let traj = sample(&model, &orbit, rate, strides, scaling.as_ref()).unwrap();
        assert_eq!(traj.samples.len(), expected, "rate {rate}, strides {strides}");
        assert_eq!(traj.strides, strides);
        assert_eq!(traj.rate_hz, rate);
        assert_eq!(traj.scaled, scaling.is_some());
        assert!((traj.period - t_out).abs() < 1e-14 * t_out);
        let end = strides as f64 * t_out;
        assert_eq!(traj.samples[0].time, 0.0);
        let last = traj.samples.last().unwrap().time;
        assert!((last - end).abs() < 1e-13 * end, "last sample at {last}, end {end}");
        // Uniform spacing, never faster than the requested rate.
        let dt = traj.sample_interval;
        assert!(dt >= 1.0 / rate && dt < 1.0 / rate * (1.0 + 1.0 / (expected as f64 - 2.0)));
        assert!((dt - end / (expected - 1) as f64).abs() < 1e-15);
        for (j, pair) in traj.samples.windows(2).enumerate() {
            let step = pair[1].time - pair[0].time;
            assert!((step - dt).abs() < 1e-12 * end, "spacing at sample {j}: {step} vs {dt}");
        }
    }
}

/// The last sample (end of the last stride, from the integrator) equals the
/// first one with x shifted by strides * x(T).
#[test]
fn end_sample_equals_start_sample_shifted() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    let record = simulate(&model, &Dop853::default(), orbit.as_array()).unwrap();
    let displacement = record.final_state[state::X];
    assert!(displacement > 0.0);
    for strides in [1, 3] {
        let traj = sample(&model, &orbit, 200.0, strides, None).unwrap();
        assert!((traj.stride_displacement - displacement).abs() < 1e-15);
        let first = traj.samples[0].values();
        let last = traj.samples.last().unwrap().values();
        for (i, c) in traj.columns.iter().enumerate() {
            if is_periodic(&c.name) {
                assert!(
                    (last[i] - first[i]).abs() < 1e-8,
                    "{}: start {} end {}",
                    c.name,
                    first[i],
                    last[i]
                );
            } else if is_shifted(&c.name) {
                let shift = strides as f64 * displacement;
                assert!(
                    (last[i] - first[i] - shift).abs() < 1e-8,
                    "{} not shifted by {shift}",
                    c.name
                );
            }
        }
        // The start state is the orbit's apex state.
        assert_eq!(first[col(&traj, "x")], 0.0);
        assert!((first[col(&traj, "y")] - orbit.0[layout::Y]).abs() < 1e-14);
        assert!((first[col(&traj, "dx")] - orbit.0[layout::DX]).abs() < 1e-14);
        assert!((first[col(&traj, "dalpha_FR")] - orbit.0[layout::dalpha(3)]).abs() < 1e-14);
    }
}

/// Later strides repeat the first one with x shifted by x(T).
#[test]
fn later_strides_repeat_the_first_shifted() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    let strides = 3;
    // Find a rate whose interval count is a multiple of the stride count,
    // so that samples j and j + m are exactly one period apart.
    let mut rate = 150.0;
    let traj = loop {
        let traj = sample(&model, &orbit, rate, strides, None).unwrap();
        if (traj.samples.len() - 1) % strides == 0 {
            break traj;
        }
        rate += 0.37;
    };
    let m = (traj.samples.len() - 1) / strides;
    let d = traj.stride_displacement;
    for j in 0..m {
        for k in 1..strides {
            let a = traj.samples[j].values();
            let b = traj.samples[j + k * m].values();
            for (i, c) in traj.columns.iter().enumerate() {
                if c.name == "t" {
                    assert!((b[i] - a[i] - k as f64 * traj.period).abs() < 1e-12);
                } else if c.name == "stride" {
                    assert_eq!(b[i] - a[i], k as f64);
                } else if is_shifted(&c.name) {
                    assert!((b[i] - a[i] - k as f64 * d).abs() < 1e-10, "{} at sample {j}", c.name);
                } else {
                    assert!(
                        (b[i] - a[i]).abs() < 1e-9,
                        "{} at sample {j}: {} vs {}",
                        c.name,
                        a[i],
                        b[i]
                    );
                }
            }
        }
    }
}

/// A 12 kg robot with 0.3 m legs: time by sqrt(l/g), lengths by l, speeds
/// by sqrt(g l), angular rates by sqrt(g/l), forces by m g, angles as is.
#[test]
fn si_scaling_of_a_12_kg_robot() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    let (m, l, g) = (12.0_f64, 0.3_f64, 9.81_f64);
    let ts = (l / g).sqrt();
    let vs = (g * l).sqrt();
    let fs = m * g;
    let rate = 100.0;
    let plain = sample(&model, &orbit, rate, 2, None).unwrap();
    let si = sample(&model, &orbit, rate / ts, 2, Some(&robot())).unwrap();
    assert_eq!(plain.samples.len(), si.samples.len());
    assert!((si.period - orbit.period() * ts).abs() < 1e-14);
    assert!((plain.period - orbit.period()).abs() < 1e-15);
    assert!((si.stride_displacement - plain.stride_displacement * l).abs() < 1e-14);
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());
    for (p, s) in plain.samples.iter().zip(&si.samples) {
        let (pv, sv) = (p.values(), s.values());
        for (i, c) in plain.columns.iter().enumerate() {
            let factor = match si.columns[i].unit.as_str() {
                "s" => ts,
                "m" => l,
                "m/s" => vs,
                "rad/s" => 1.0 / ts,
                "m/s^2" => g,
                "rad/s^2" => 1.0 / (ts * ts),
                "N" => fs,
                "rad" | "1" => 1.0,
                other => panic!("unexpected SI unit {other} of {}", c.name),
            };
            assert!(
                close(sv[i], pv[i] * factor),
                "{}: {} vs {} * {factor}",
                c.name,
                sv[i],
                pv[i]
            );
        }
    }
    // Spot checks through the typed fields.
    let mid = si.samples.len() / 2;
    assert!(close(si.samples[mid].torso.dx, plain.samples[mid].torso.dx * vs));
    assert!(close(si.samples[mid].torso.dphi, plain.samples[mid].torso.dphi / ts));
    let peak_plain = plain.samples.iter().map(|s| s.legs[0].grf_y).fold(0.0, f64::max);
    let peak_si = si.samples.iter().map(|s| s.legs[0].grf_y).fold(0.0, f64::max);
    assert!(peak_plain > 0.5, "a stance leg carries load");
    assert!(close(peak_si, peak_plain * fs));
}

/// Contact flags follow the orbit's stance intervals; stance feet are on
/// the ground and pushed, swing legs have rest length and no force.
#[test]
fn contacts_match_stance_intervals() {
    let model = Model::default();
    for orbit in [bg_orbit(), pf_orbit()].into_iter().flatten() {
        let period = orbit.period();
        let traj = sample(&model, &orbit, 500.0, 3, None).unwrap();
        let mut stance_samples = [0usize; 4];
        for s in &traj.samples {
            let tau = s.time - (s.time / period).floor() * period;
            for leg in 0..4 {
                let (td, lo) = orbit.stance_times(leg);
                if [td, lo, td + period, lo + period, td - period, lo - period]
                    .iter()
                    .any(|e| (tau - e).abs() < 1e-9)
                {
                    continue;
                }
                let expected = if td <= lo {
                    td <= tau && tau < lo
                } else {
                    tau >= td || tau < lo
                };
                let ls = &s.legs[leg];
                assert_eq!(ls.contact, expected, "leg {} at t = {}", LEGS[leg], s.time);
                if ls.contact {
                    stance_samples[leg] += 1;
                    assert!(ls.foot_y.abs() < 1e-9, "stance foot off the ground: {}", ls.foot_y);
                    assert!(ls.length < model.params.leg_length + 1e-9);
                    assert!(ls.grf_y >= -1e-9);
                    let f = model.stiffness[leg] * (model.params.leg_length - ls.length);
                    assert!((ls.grf_x + f * ls.theta.sin()).abs() < 1e-12);
                    assert!((ls.grf_y - f * ls.theta.cos()).abs() < 1e-12);
                } else {
                    assert_eq!(ls.length, model.params.leg_length);
                    assert_eq!((ls.grf_x, ls.grf_y), (0.0, 0.0));
                }
                assert!((ls.theta - ls.alpha - s.torso.phi).abs() < 1e-15);
            }
        }
        assert!(stance_samples.iter().all(|&n| n > 10), "{stance_samples:?}");
    }
}

/// A stance foot does not move (fixed-foot kinematics in the samples).
#[test]
fn stance_feet_stay_put() {
    let Some(orbit) = bg_orbit() else { return };
    let traj = sample(&Model::default(), &orbit, 1000.0, 1, None).unwrap();
    for (leg, name) in LEGS.iter().enumerate() {
        let feet: Vec<f64> = traj
            .samples
            .iter()
            .filter(|s| s.legs[leg].contact)
            .map(|s| s.legs[leg].foot_x)
            .collect();
        assert!(feet.len() > 50);
        let (lo, hi) = feet
            .iter()
            .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
        assert!(hi - lo < 1e-8, "leg {name} foot slides by {}", hi - lo);
    }
}

/// The state at `t` in [0, T] by integrating the stride from the apex
/// without dense output (each piece end to end, the one holding `t` cut at
/// `t`).
fn integrate_to(model: &Model, orbit: &OrbitVector, t: f64) -> [f64; STATE_DIM] {
    let solver = Dop853::default();
    let mut found = None;
    let mut stats = Stats::default();
    run_stride(model, orbit.as_array(), |contact, t0, duration, y0| {
        let field = model.phase(contact);
        if found.is_none() && t0 <= t && t < t0 + duration {
            let mut memory = StepMemory::default();
            found = Some(solver.integrate(&field, y0, t - t0, &mut memory, &mut stats)?);
        }
        let mut memory = StepMemory::default();
        Ok::<_, StrideError>(solver.integrate(&field, y0, duration, &mut memory, &mut stats)?)
    })
    .unwrap();
    found.expect("t inside the stride")
}

/// Dense samples agree with direct integration and with
/// `StrideRecord::state_at`, in every stride.
#[test]
fn dense_samples_agree_with_direct_integration() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    let period = orbit.period();
    let record = simulate(&model, &Dop853::default(), orbit.as_array()).unwrap();
    let strides = 2;
    let traj = sample(&model, &orbit, 97.0, strides, None).unwrap();
    let n = traj.samples.len();
    let mut checked = 0;
    let mut worst = 0.0_f64;
    for j in [
        1,
        n / 7,
        n / 4,
        n / 3,
        (n - 1) / 4,
        n / 2 - 1,
        n / 2 + 3,
        2 * n / 3,
        3 * n / 4,
        n - 2,
    ] {
        let s = &traj.samples[j];
        let k = (s.time / period).floor();
        let tau = s.time - k * period;
        let direct = integrate_to(&model, &orbit, tau);
        let (dense, contact) = record.state_at(tau);
        let shift = k * traj.stride_displacement;
        let got = [
            (s.torso.x - shift, state::X),
            (s.torso.y, state::Y),
            (s.torso.phi, state::PHI),
            (s.torso.dx, state::DX),
            (s.torso.dy, state::DY),
            (s.torso.dphi, state::DPHI),
        ];
        for (value, index) in got {
            assert!(
                (value - dense[index]).abs() < 1e-12,
                "sample {j} state {index} vs state_at"
            );
            worst = worst.max((value - direct[index]).abs());
        }
        for leg in 0..4 {
            assert_eq!(s.legs[leg].contact, contact.contains(leg));
            assert!((s.legs[leg].alpha - dense[state::alpha(leg)]).abs() < 1e-12);
            worst = worst.max((s.legs[leg].alpha - direct[state::alpha(leg)]).abs());
            worst = worst.max((s.legs[leg].dalpha - direct[state::dalpha(leg)]).abs());
        }
        checked += 1;
    }
    assert_eq!(checked, 10);
    assert!(worst < 1e-8, "dense output vs direct integration: {worst:e}");
    eprintln!("dense vs direct integration: worst {worst:e}");
}

#[test]
fn csv_has_a_header_with_units_and_one_line_per_sample() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    let si = sample(&model, &orbit, 300.0, 1, Some(&robot())).unwrap();
    let csv = si.to_csv();
    let mut streamed = Vec::new();
    si.write_csv(&mut streamed).unwrap();
    assert_eq!(streamed, csv.as_bytes());
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), si.samples.len() + 1);
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(header.len(), COLUMN_COUNT);
    assert_eq!(
        &header[..7],
        [
            "t [s]",
            "x [m]",
            "y [m]",
            "phi [rad]",
            "dx [m/s]",
            "dy [m/s]",
            "dphi [rad/s]"
        ]
    );
    for needed in [
        "alpha_BL [rad]",
        "dalpha_FL [rad/s]",
        "theta_BR [rad]",
        "length_FR [m]",
        "foot_x_BL [m]",
        "foot_y_BL [m]",
        "grf_x_FR [N]",
        "grf_y_FR [N]",
        "contact_BL [1]",
    ] {
        assert!(header.contains(&needed), "missing {needed}");
    }
    for (line, s) in lines[1..].iter().zip(&si.samples) {
        let values: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        assert_eq!(values, s.values().to_vec());
    }
    let contact = col(&si, "contact_BL");
    assert!(lines[1..]
        .iter()
        .all(|l| matches!(l.split(',').nth(contact), Some("0" | "1"))));

    let plain = sample(&model, &orbit, 50.0, 1, None).unwrap().to_csv();
    let header = plain.lines().next().unwrap();
    for needed in [
        "t [sqrt(l0/g)]",
        "x [l0]",
        "dx [sqrt(g*l0)]",
        "dphi [rad/sqrt(l0/g)]",
        "grf_y_BL [M*g]",
        "phi [rad]",
    ] {
        assert!(header.contains(needed), "missing {needed} in {header}");
    }
}

#[test]
fn json_has_columns_rows_and_metadata() {
    let Some(orbit) = bg_orbit() else { return };
    let traj = sample(&Model::default(), &orbit, 40.0, 2, Some(&robot())).unwrap();
    let v = serde_json::to_value(&traj).unwrap();
    assert_eq!(v["columns"].as_array().unwrap().len(), COLUMN_COUNT);
    assert_eq!(v["columns"][3]["name"], "phi");
    assert_eq!(v["columns"][3]["unit"], "rad");
    let rows = v["rows"].as_array().unwrap();
    assert_eq!(rows.len(), traj.samples.len());
    assert!(rows.iter().all(|r| r.as_array().unwrap().len() == COLUMN_COUNT));
    assert_eq!(rows[5][col(&traj, "y")].as_f64().unwrap(), traj.samples[5].torso.y);
    assert_eq!(v["scaled"], true);
    assert_eq!(v["strides"], 2);
    assert_eq!(v["rate_hz"].as_f64().unwrap(), 40.0);
    assert_eq!(v["period"].as_f64().unwrap(), traj.period);
}

fn expect_error(result: Result<Trajectory, TrajectoryError>, words: &[&str]) {
    let err = result.expect_err("must be rejected");
    let text = err.to_string();
    for w in words {
        assert!(text.contains(w), "error `{text}` does not mention `{w}`");
    }
}

#[test]
fn invalid_requests_are_rejected_with_the_field_named() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    for rate in [0.0, -1.0, f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 10_000.5, 1e300] {
        expect_error(sample(&model, &orbit, rate, 1, None), &["rate_hz", "(0, 10000]"]);
    }
    for strides in [0, 101, usize::MAX] {
        expect_error(sample(&model, &orbit, 100.0, strides, None), &["strides", "1..=100"]);
    }
    // Limits themselves are accepted.
    assert!(sample(&model, &orbit, 10_000.0, 1, None).is_ok());
    assert_eq!(sample(&model, &orbit, 1.0, 100, None).unwrap().strides, 100);
    // 100 strides at 10 kHz: about 1.3 million samples.
    expect_error(
        sample(&model, &orbit, 10_000.0, 100, None),
        &["rate_hz", "strides", "1000000"],
    );
    // Less than one interval over the trajectory.
    expect_error(sample(&model, &orbit, 0.5, 1, None), &["rate_hz", "at least"]);
    // Bad scalings.
    for (s, field) in [
        (
            Scaling {
                mass_kg: 0.0,
                leg_length_m: 0.3,
                gravity: 9.81,
            },
            "mass_kg",
        ),
        (
            Scaling {
                mass_kg: f64::NAN,
                leg_length_m: 0.3,
                gravity: 9.81,
            },
            "mass_kg",
        ),
        (
            Scaling {
                mass_kg: 12.0,
                leg_length_m: -0.3,
                gravity: 9.81,
            },
            "leg_length_m",
        ),
        (
            Scaling {
                mass_kg: 12.0,
                leg_length_m: 1e3,
                gravity: 9.81,
            },
            "leg_length_m",
        ),
        (
            Scaling {
                mass_kg: 12.0,
                leg_length_m: 0.3,
                gravity: 0.0,
            },
            "gravity",
        ),
        (
            Scaling {
                mass_kg: 12.0,
                leg_length_m: 0.3,
                gravity: 1e3,
            },
            "gravity",
        ),
    ] {
        expect_error(sample(&model, &orbit, 100.0, 1, Some(&s)), &[field, "must be"]);
        let err = timing_summary(&model, &orbit, Some(&s)).unwrap_err();
        assert!(err.to_string().contains(field));
    }
    // Bad orbits give errors, not panics.
    let mut bad = orbit;
    bad.0[layout::PERIOD] = -1.0;
    expect_error(sample(&model, &bad, 100.0, 1, None), &["period"]);
    assert!(timing_summary(&model, &bad, None).is_err());
    let mut bad = orbit;
    bad.0[layout::Y] = f64::NAN;
    assert!(sample(&model, &bad, 100.0, 1, None).is_err());
    let mut bad = orbit;
    bad.0[layout::Y] = -2.0;
    assert!(sample(&model, &bad, 100.0, 1, None).is_err());
    let mut bad = orbit;
    bad.0[layout::touchdown(0)] = 50.0;
    assert!(sample(&model, &bad, 100.0, 1, None).is_err());
}

#[test]
fn timing_summary_matches_the_orbit() {
    let Some(dir) = common::reference_dir() else { return };
    let model = Model::default();
    let ts = (0.3f64 / 9.81).sqrt();
    let vs = (9.81f64 * 0.3).sqrt();
    for name in ["BG", "PF", "BE", "HG"] {
        let branch = common::load(&dir, name);
        for orbit in branch.orbits.iter().step_by(25) {
            let period = orbit.period();
            let timing = timing_summary(&model, orbit, None).unwrap();
            assert!(!timing.scaled);
            assert_eq!(timing.period, period);
            assert!((timing.frequency - 1.0 / period).abs() < 1e-15);
            assert_eq!(timing.apex_speed, orbit.speed());
            let record = simulate(&model, &Dop853::default(), orbit.as_array()).unwrap();
            let mean = record.final_state[state::X] / period;
            assert!((timing.mean_speed - mean).abs() < 1e-14);
            assert!((timing.froude - mean * mean).abs() < 1e-12);
            for (leg, lt) in timing.legs.iter().enumerate() {
                assert_eq!(lt.leg.index(), leg);
                let (td, lo) = (orbit.0[layout::touchdown(leg)], orbit.0[layout::liftoff(leg)]);
                assert!((lt.touchdown_phase - td / period).abs() < 1e-14, "{name} {}", LEGS[leg]);
                assert!((lt.liftoff_phase - lo / period).abs() < 1e-14);
                assert!(lt.duty_factor > 0.0 && lt.duty_factor < 1.0, "duty {}", lt.duty_factor);
                assert!((lt.duty_factor - (lo - td) / period).abs() < 1e-14);
                assert!((0.0..1.0).contains(&lt.touchdown_phase) && (0.0..1.0).contains(&lt.liftoff_phase));
            }
            // Bounding and pronking: left and right legs in phase.
            if name != "HG" {
                for (a, b) in [(0, 2), (1, 3)] {
                    assert!((timing.legs[a].touchdown_phase - timing.legs[b].touchdown_phase).abs() < 1e-8);
                }
            }

            let si = timing_summary(&model, orbit, Some(&robot())).unwrap();
            assert!(si.scaled);
            assert_eq!(si.units.time, "s");
            assert!((si.period - period * ts).abs() < 1e-14);
            assert!((si.frequency - 1.0 / (period * ts)).abs() < 1e-12);
            assert!((si.apex_speed - orbit.speed() * vs).abs() < 1e-12);
            assert!((si.mean_speed - mean * vs).abs() < 1e-12);
            assert!((si.stride_length - mean * period * 0.3).abs() < 1e-12);
            assert_eq!(si.froude, timing.froude);
            assert_eq!(si.legs, timing.legs);
        }
    }
    let Some(orbit) = bg_orbit() else { return };
    let v = serde_json::to_value(timing_summary(&model, &orbit, Some(&robot())).unwrap()).unwrap();
    assert_eq!(v["legs"][0]["leg"], "BL");
    assert!(v["legs"][3]["duty_factor"].as_f64().unwrap() > 0.0);
    assert_eq!(v["units"]["frequency"], "Hz");
    assert!(v["froude"].as_f64().is_some());
}

/// The 14 states of a dimensionless sample (x as sampled, shifted by its
/// stride).
fn state_of(s: &Sample) -> [f64; STATE_DIM] {
    let t = &s.torso;
    let mut y = [0.0; STATE_DIM];
    y[..6].copy_from_slice(&[t.x, t.dx, t.y, t.dy, t.phi, t.dphi]);
    for (leg, l) in s.legs.iter().enumerate() {
        y[state::alpha(leg)] = l.alpha;
        y[state::dalpha(leg)] = l.dalpha;
    }
    y
}

fn contact_of(s: &Sample) -> Contact {
    let mut c = Contact::default();
    for (leg, l) in s.legs.iter().enumerate() {
        if l.contact {
            c.toggle(leg);
        }
    }
    c
}

/// Integrates the model from the state of sample `s` for `duration`
/// (dimensionless), in its contact set, without dense output: what the
/// next sample must be, found independently of the sampler.
fn step_from(model: &Model, s: &Sample, duration: f64) -> [f64; STATE_DIM] {
    let solver = Dop853::default();
    solver
        .integrate(
            &model.phase(contact_of(s)),
            state_of(s),
            duration,
            &mut StepMemory::default(),
            &mut Stats::default(),
        )
        .unwrap()
}

fn assert_states_close(got: &[f64; STATE_DIM], want: &[f64; STATE_DIM], tolerance: f64, what: &str) {
    for i in 0..STATE_DIM {
        assert!(
            (got[i] - want[i]).abs() < tolerance,
            "{what}: state {i}: {} vs {} (difference {:e})",
            got[i],
            want[i],
            got[i] - want[i]
        );
    }
}

fn exact(rate_hz: f64, strides: usize) -> Sampling {
    Sampling {
        grid: Grid::Exact,
        ..Sampling::uniform(rate_hz, strides)
    }
}

fn looped(sampling: Sampling) -> Sampling {
    Sampling {
        looped: true,
        ..sampling
    }
}

/// `grid=exact`: samples at exactly k / rate (bit for bit, in s for a
/// robot), the last one strictly before the end; stride and phase columns;
/// across each stride boundary the next sample is what integrating the
/// model for 1 / rate from the one before gives.
#[test]
fn the_exact_grid_is_k_over_rate_and_crosses_strides_seamlessly() {
    let Some(orbit) = bg_orbit() else { return };
    let model = Model::default();
    let period = orbit.period();
    for (rate, strides, scaling) in [
        (97.0, 3, None),
        (333.3, 2, None),
        (500.0, 3, Some(robot())),
        (10_000.0, 1, Some(robot())),
    ] {
        let traj = sample_with(&model, &orbit, &exact(rate, strides), scaling.as_ref()).unwrap();
        assert_eq!(traj.grid, Grid::Exact);
        assert!(!traj.looped && traj.wrap_interval.is_none());
        assert_eq!(traj.sample_interval, 1.0 / rate);
        let end = strides as f64 * traj.period;
        let n = traj.samples.len();
        for (k, s) in traj.samples.iter().enumerate() {
            assert_eq!(s.time, k as f64 / rate, "sample {k} at {rate}");
            let cycles = s.time / traj.period;
            assert_eq!(s.stride, cycles.floor() as usize, "sample {k}");
            assert!((0.0..1.0).contains(&s.phase));
            assert!((s.phase - (cycles - cycles.floor())).abs() < 1e-12);
        }
        assert!(
            traj.samples[n - 1].time < end && n as f64 / rate >= end,
            "{rate}: {n} samples"
        );
        assert_eq!(traj.samples[n - 1].stride, strides - 1);
    }
    // Independent continuation: integrate from the last sample of each
    // stride across the apex to the first sample of the next.
    let rate = 97.0;
    let traj = sample_with(&model, &orbit, &exact(rate, 3), None).unwrap();
    let mut crossings = 0;
    for pair in traj.samples.windows(2) {
        if pair[1].stride == pair[0].stride {
            continue;
        }
        assert!(pair[0].legs.iter().all(|l| !l.contact), "flight around the apex");
        let next = step_from(&model, &pair[0], 1.0 / rate);
        assert_states_close(&next, &state_of(&pair[1]), 1e-8, "across a stride boundary");
        crossings += 1;
    }
    assert_eq!(crossings, 2);
    // Interior samples too (a check of the check): one step from sample
    // 10 to 11 in the second stride.
    let j = traj.samples.iter().position(|s| s.stride == 1).unwrap() + 10;
    let next = step_from(&model, &traj.samples[j], 1.0 / rate);
    assert_states_close(&next, &state_of(&traj.samples[j + 1]), 1e-9, "inside a stride");
    assert!(period * 3.0 * rate > 3.0);
}

/// `loop=true`: one stride without its endpoint. Integrating from the last
/// sample for the wrap interval gives the first sample again, x moved on
/// by one stride; on the exact grid, integrating 1 / rate from it gives
/// the next stride's first sample on the clock (sample n of two strides).
#[test]
fn loops_repeat_seamlessly() {
    let model = Model::default();
    for orbit in [bg_orbit(), hg_orbit()].into_iter().flatten() {
        let period = orbit.period();
        // The uniform loop: spacing T / n across the seam too.
        let rate = 97.0;
        let traj = sample_with(&model, &orbit, &looped(Sampling::uniform(rate, 1)), None).unwrap();
        let n = traj.samples.len();
        assert_eq!(n, (period * rate).floor() as usize);
        assert!(traj.looped);
        assert_eq!(traj.wrap_interval, Some(traj.sample_interval));
        assert!((traj.sample_interval - period / n as f64).abs() < 1e-15);
        assert!(traj.sample_interval >= 1.0 / rate);
        for (j, s) in traj.samples.iter().enumerate() {
            assert!((s.time - j as f64 * period / n as f64).abs() < 1e-14);
            assert_eq!(s.stride, 0);
        }
        let last = &traj.samples[n - 1];
        assert!(last.time < period);
        let mut first = state_of(&traj.samples[0]);
        first[state::X] += traj.stride_displacement;
        let wrapped = step_from(&model, last, traj.wrap_interval.unwrap());
        assert_states_close(&wrapped, &first, 1e-8, "uniform loop seam");

        // The exact loop: k / rate, the seam gap T - t_last.
        let rate = 23.7;
        let traj = sample_with(&model, &orbit, &looped(exact(rate, 1)), None).unwrap();
        let n = traj.samples.len();
        assert!(traj.samples.iter().enumerate().all(|(k, s)| s.time == k as f64 / rate));
        let last = &traj.samples[n - 1];
        let gap = traj.wrap_interval.unwrap();
        assert_eq!(gap, period - last.time);
        assert!(gap > 0.0 && gap <= 1.0 / rate);
        let wrapped = step_from(&model, last, gap);
        assert_states_close(&wrapped, &first, 1e-8, "exact loop seam");
        let two = sample_with(&model, &orbit, &exact(rate, 2), None).unwrap();
        assert_eq!(two.samples[..n], traj.samples[..]);
        let on = step_from(&model, last, 1.0 / rate);
        assert_states_close(&on, &state_of(&two.samples[n]), 1e-8, "exact loop to the next stride");
        assert_eq!((two.samples[n].stride, two.samples[n].time), (1, n as f64 / rate));
    }
    // Loops are one stride.
    let Some(orbit) = bg_orbit() else { return };
    let err = sample_with(&model, &orbit, &looped(exact(100.0, 2)), None).unwrap_err();
    assert_eq!(err, TrajectoryError::LoopOfOneStride { strides: 2 });
    assert!(err.to_string().contains("strides") && err.to_string().contains("loop"));
}

/// Accelerations and rates are the equations of motion and kinematics at
/// the sampled state: they agree with finite differences of the sampled
/// positions and velocities (here, and only here, finite differences:
/// 5-point central differences at 10 kHz, away from events) to 1e-6
/// relative, in dimensionless and in SI units.
#[test]
fn accelerations_and_rates_agree_with_finite_differences() {
    let model = Model::default();
    let mut pairs: Vec<(String, String)> = [
        ("x", "dx"),
        ("y", "dy"),
        ("phi", "dphi"),
        ("dx", "ddx"),
        ("dy", "ddy"),
        ("dphi", "ddphi"),
    ]
    .iter()
    .map(|(a, b)| (a.to_string(), b.to_string()))
    .collect();
    for leg in LEGS {
        for (a, b) in [
            ("theta", "dtheta"),
            ("dalpha", "ddalpha"),
            ("dtheta", "ddtheta"),
            ("length", "dlength"),
            ("dlength", "ddlength"),
            ("foot_x", "foot_dx"),
            ("foot_y", "foot_dy"),
        ] {
            pairs.push((format!("{a}_{leg}"), format!("{b}_{leg}")));
        }
    }
    for orbit in [bg_orbit(), hg_orbit()].into_iter().flatten() {
        for scaling in [None, Some(robot())] {
            let traj = sample(&model, &orbit, 10_000.0, 1, scaling.as_ref()).unwrap();
            let h = traj.sample_interval;
            let samples = &traj.samples;
            let columns: Vec<Vec<f64>> = (0..COLUMN_COUNT)
                .map(|i| samples.iter().map(|s| s.values()[i]).collect())
                .collect();
            // Samples whose neighbours are in the same contact set.
            let smooth: Vec<usize> = (2..samples.len() - 2)
                .filter(|&j| (j - 2..=j + 2).all(|i| contact_of(&samples[i]) == contact_of(&samples[j])))
                .collect();
            assert!(smooth.len() > samples.len() * 9 / 10);
            for (value, rate) in &pairs {
                let v = &columns[col(&traj, value)];
                let a = &columns[col(&traj, rate)];
                let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                let mut worst = 0.0f64;
                for &j in &smooth {
                    let fd = (v[j - 2] - 8.0 * v[j - 1] + 8.0 * v[j + 1] - v[j + 2]) / (12.0 * h);
                    // Relative to the value, or to a thousandth of the
                    // column's largest where it crosses zero.
                    let error = (fd - a[j]).abs() / a[j].abs().max(1e-3 * scale).max(1e-300);
                    worst = worst.max(error);
                    if !(error <= 1e-6) {
                        panic!(
                            "d/dt {value} at t = {}: finite difference {fd} vs {rate} = {} (relative {error:e}, scaled {})",
                            samples[j].time,
                            a[j],
                            scaling.is_some()
                        );
                    }
                }
                if scale > 0.0 {
                    eprintln!("{rate}: worst relative {worst:e} (scale {scale:.3e})");
                }
            }
            // In stance the foot is fixed, the rates say so; in flight the
            // leg keeps its rest length.
            for s in samples {
                for l in &s.legs {
                    if l.contact {
                        assert_eq!((l.foot_dx, l.foot_dy), (0.0, 0.0));
                    } else {
                        assert_eq!((l.dlength, l.ddlength), (0.0, 0.0));
                    }
                    assert!((l.dtheta - l.dalpha - s.torso.dphi).abs() < 1e-12 * (1.0 + l.dtheta.abs()));
                    assert!((l.ddtheta - l.ddalpha - s.torso.ddphi).abs() < 1e-12 * (1.0 + l.ddtheta.abs()));
                }
            }
        }
    }
}

/// The events table: every touchdown and liftoff of every sampled stride
/// at the orbit's event times (the integrated pieces end there, and the
/// sampled contact flags switch there), as times and phases.
#[test]
fn the_events_table_holds_the_orbit_event_times() {
    let model = Model::default();
    let ts = (0.3f64 / 9.81).sqrt();
    for orbit in [bg_orbit(), hg_orbit(), pf_orbit()].into_iter().flatten() {
        let period = orbit.period();
        let record = simulate(&model, &Dop853::default(), orbit.as_array()).unwrap();
        // The integrated pieces end at the events, in time order, then at T.
        let piece_ends: Vec<f64> = record.pieces.iter().map(|p| p.t1).collect();
        assert_eq!(piece_ends.len(), 9);
        let traj = sample(&model, &orbit, 1000.0, 2, None).unwrap();
        let table = &traj.events;
        assert_eq!(table.len(), 16);
        assert!(table.windows(2).all(|p| p[0].time <= p[1].time));
        for (i, e) in table.iter().enumerate() {
            assert_eq!(e.stride, i / 8);
            let index = match e.kind {
                EventKind::Touchdown => layout::touchdown(e.leg.index()),
                EventKind::Liftoff => layout::liftoff(e.leg.index()),
            };
            let t = orbit.0[index];
            assert!(t > 0.0 && t < period);
            assert_eq!(e.phase, t / period);
            assert!((e.time - (e.stride as f64 * period + t)).abs() < 1e-14);
            assert!(
                (piece_ends[i % 8] - t).abs() < 1e-14,
                "piece {} ends at {}",
                i % 8,
                piece_ends[i % 8]
            );
            // The sampled contact flag switches there.
            let before = traj.samples.iter().rev().find(|s| s.time < e.time - 1e-9).unwrap();
            let after = traj.samples.iter().find(|s| s.time > e.time + 1e-9).unwrap();
            let leg = e.leg.index();
            let touchdown = e.kind == EventKind::Touchdown;
            assert_eq!(
                (before.legs[leg].contact, after.legs[leg].contact),
                (!touchdown, touchdown),
                "{:?} {:?} at {}",
                e.leg,
                e.kind,
                e.time
            );
        }
        // Each leg touches down and lifts off once a stride.
        for leg in 0..4 {
            for kind in [EventKind::Touchdown, EventKind::Liftoff] {
                assert_eq!(
                    table.iter().filter(|e| e.leg.index() == leg && e.kind == kind).count(),
                    2
                );
            }
        }
        // In SI, times in s; a loop has one stride's; the same without
        // sampling.
        let si = sample_with(&model, &orbit, &looped(exact(500.0, 1)), Some(&robot())).unwrap();
        assert_eq!(si.events.len(), 8);
        for (e, plain) in si.events.iter().zip(table) {
            assert!((e.time - plain.time * ts).abs() < 1e-14);
            assert_eq!(e.phase, plain.phase);
        }
        let alone = events(&model, &orbit, &looped(exact(500.0, 1)), Some(&robot())).unwrap();
        assert_eq!(alone, si.events);
        let csv = si.events_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], "leg,kind,stride,time [s],phase [1]");
        assert_eq!(lines.len(), 9);
        for (line, e) in lines[1..].iter().zip(&si.events) {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields[0], e.leg.name());
            assert!(fields[1] == "touchdown" || fields[1] == "liftoff");
            assert_eq!(fields[2], "0");
            assert_eq!(fields[3].parse::<f64>().unwrap(), e.time);
            assert_eq!(fields[4].parse::<f64>().unwrap(), e.phase);
        }
        let json = serde_json::to_value(&si).unwrap();
        assert_eq!(json["events"].as_array().unwrap().len(), 8);
        assert_eq!(json["events"][0]["leg"], si.events[0].leg.name());
        assert!(matches!(
            json["events"][0]["kind"].as_str(),
            Some("touchdown" | "liftoff")
        ));
        assert_eq!(json["time_unit"], "s");
        assert_eq!(json["grid"], "exact");
        assert_eq!(json["loop"], true);
    }
}
