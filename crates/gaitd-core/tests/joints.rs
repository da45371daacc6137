//! The joint space of a two-link leg along sampled orbits: stance joint
//! angles reproduce the SLIP feet through forward kinematics, swing feet
//! keep the clearance profile, joint rates agree with finite differences,
//! and a leg that cannot reach is an error naming the time and the leg.

mod common;

use gaitd_core::joints::{
    forward_kinematics, target_height, GeometryField, JointErrorKind, KneeDirection, LegGeometry, RAMP_FRACTION,
};
use gaitd_core::model::{Leg, Model};
use gaitd_core::orbit::layout::OrbitVector;
use gaitd_core::robot::Scaling;
use gaitd_core::seed;
use gaitd_core::trajectory::{
    sample_joint_space, sample_with, Grid, Sampler, Sampling, Trajectory, TrajectoryError, COLUMN_COUNT,
    JOINT_COLUMN_COUNT,
};

const LEGS: [&str; 4] = ["BL", "FL", "BR", "FR"];

fn reference(name: &str) -> Option<OrbitVector> {
    let dir = common::reference_dir()?;
    let branch = common::load(&dir, name);
    Some(branch.orbits[branch.orbits.len() / 2])
}

/// Published orbits (when the reference data is there) and an in-place
/// hop (always).
fn orbits(model: &Model) -> Vec<(String, OrbitVector)> {
    let mut out: Vec<(String, OrbitVector)> = ["BG", "HG", "PF", "BE"]
        .into_iter()
        .filter_map(|n| reference(n).map(|o| (n.to_string(), o)))
        .collect();
    out.push(("hop".to_string(), seed::vertical_hop(model, 1.2)));
    out
}

fn robot() -> Scaling {
    Scaling::new(12.0, 0.3, 9.81).unwrap()
}

/// A 12 kg quadruped's leg in model units: thigh 0.52 l, shank 0.55 l.
fn geometry(knee: KneeDirection) -> LegGeometry {
    LegGeometry::new(0.52, 0.55, knee, 1.0)
}

fn column(traj: &Trajectory, name: &str) -> Vec<f64> {
    traj.column(name).unwrap_or_else(|| panic!("no column {name}"))
}

/// The swing phase of every sample of `leg` (None in stance), from the
/// sample's phase and the orbit's event times.
fn swing_phases(traj: &Trajectory, orbit: &OrbitVector, leg: usize) -> Vec<Option<f64>> {
    let period = orbit.period();
    let (td, lo) = orbit.stance_times(leg);
    let swing = (td - lo).rem_euclid(period);
    traj.samples
        .iter()
        .map(|s| (!s.legs[leg].contact).then(|| ((s.phase * period - lo).rem_euclid(period) / swing).clamp(0.0, 1.0)))
        .collect()
}

/// Stance legs: forward kinematics of the joint angles from the hip puts
/// the foot where the SLIP foot is, to 1e-9; swing legs: at the joint-space
/// foot, on the SLIP leg's line. Dimensionless and in SI units, both knees.
#[test]
fn joint_angles_reproduce_the_slip_feet() {
    let model = Model::default();
    for (name, orbit) in orbits(&model) {
        for scaling in [None, Some(robot())] {
            let length_unit = scaling.map(|s| s.units(&model).length).unwrap_or(1.0);
            for knee in KneeDirection::ALL {
                let g = geometry(knee);
                let sampling = Sampling {
                    grid: Grid::Exact,
                    ..Sampling::uniform(if scaling.is_some() { 500.0 } else { 200.0 }, 2)
                };
                let traj = sample_joint_space(&model, &orbit, &sampling, scaling.as_ref(), g).unwrap();
                assert_eq!(traj.columns.len(), COLUMN_COUNT + JOINT_COLUMN_COUNT);
                let si = LegGeometry {
                    thigh: g.thigh * length_unit,
                    shank: g.shank * length_unit,
                    ..g
                };
                let mut stance = 0;
                for s in &traj.samples {
                    let joints = s.joints.unwrap();
                    for (i, (l, j)) in s.legs.iter().zip(joints.iter()).enumerate() {
                        let d = model.hip_offset[i] * length_unit;
                        let hip = [s.torso.x + d * s.torso.phi.cos(), s.torso.y + d * s.torso.phi.sin()];
                        let (_, foot) = forward_kinematics(&si, s.torso.phi, j.angles.hip, j.angles.knee);
                        let foot = [hip[0] + foot[0], hip[1] + foot[1]];
                        let tolerance = 1e-9 * length_unit;
                        let what = format!("{name} {knee:?} {} at t = {}", LEGS[i], s.time);
                        if l.contact {
                            stance += 1;
                            assert!(
                                (foot[0] - l.foot_x).abs() < tolerance,
                                "{what}: x {} vs {}",
                                foot[0],
                                l.foot_x
                            );
                            assert!(
                                (foot[1] - l.foot_y).abs() < tolerance,
                                "{what}: y {} vs {}",
                                foot[1],
                                l.foot_y
                            );
                            assert!(l.foot_y.abs() < tolerance, "{what}: a stance foot on the ground");
                            assert_eq!((j.length, j.foot_x, j.foot_y), (l.length, l.foot_x, l.foot_y), "{what}");
                        } else {
                            assert!((foot[0] - j.foot_x).abs() < tolerance, "{what}");
                            assert!((foot[1] - j.foot_y).abs() < tolerance, "{what}");
                            // On the SLIP leg's line, no longer than it.
                            let (sin_t, cos_t) = l.theta.sin_cos();
                            assert!((j.foot_x - hip[0] - j.length * sin_t).abs() < tolerance, "{what}");
                            assert!((j.foot_y - hip[1] + j.length * cos_t).abs() < tolerance, "{what}");
                            assert!(j.length <= l.length, "{what}");
                        }
                        // The knee points the way it was asked to.
                        match knee {
                            KneeDirection::Backward => assert!(j.angles.knee > 0.0, "{what}"),
                            KneeDirection::Forward => assert!(j.angles.knee < 0.0, "{what}"),
                        }
                    }
                }
                assert!(stance > traj.samples.len() / 10, "{name}: stance samples");
            }
        }
    }
}

/// Swing feet stay at or above the target height `H(sigma)`, at least the
/// clearance over the middle of the swing, also where the SLIP foot is
/// below the ground; near liftoff and touchdown the leg is the SLIP leg.
#[test]
fn swing_feet_keep_the_clearance() {
    let model = Model::default();
    let mut lifted = 0;
    for (name, orbit) in orbits(&model) {
        for scaling in [None, Some(robot())] {
            let length_unit = scaling.map(|s| s.units(&model).length).unwrap_or(1.0);
            for clearance in [0.0, 0.05, 0.1] {
                let g = LegGeometry {
                    clearance,
                    ..geometry(KneeDirection::Backward)
                };
                let traj = sample_joint_space(
                    &model,
                    &orbit,
                    &Sampling::uniform(if scaling.is_some() { 2000.0 } else { 400.0 }, 1),
                    scaling.as_ref(),
                    g,
                )
                .unwrap();
                for (i, leg) in LEGS.iter().enumerate() {
                    let sigma = swing_phases(&traj, &orbit, i);
                    let foot = column(&traj, &format!("joint_foot_y_{leg}"));
                    let slip_foot = column(&traj, &format!("foot_y_{leg}"));
                    let joint_length = column(&traj, &format!("joint_length_{leg}"));
                    let slip_length = column(&traj, &format!("length_{leg}"));
                    for (k, s) in sigma.iter().enumerate() {
                        let Some(s) = *s else { continue };
                        let what = format!("{name} h = {clearance} {leg} at t = {}", traj.samples[k].time);
                        let target = target_height(&g, s) * length_unit;
                        assert!(foot[k] >= target - 1e-12, "{what}: foot {} below {target}", foot[k]);
                        if (RAMP_FRACTION..=1.0 - RAMP_FRACTION).contains(&s) {
                            assert!(foot[k] >= clearance * length_unit - 1e-12, "{what}: foot {}", foot[k]);
                            if slip_foot[k] < 0.0 {
                                lifted += 1;
                            }
                        }
                        // Near liftoff and touchdown, next to the SLIP leg.
                        let edge = s.min(1.0 - s);
                        if edge < 0.01 {
                            assert!(
                                slip_length[k] - joint_length[k] < 1e-3 * length_unit,
                                "{what}: sigma = {s}"
                            );
                        }
                        assert!(foot[k] >= slip_foot[k] - 1e-12, "{what}: lowered");
                    }
                }
            }
        }
    }
    if common::reference_dir().is_some() {
        // The published orbits have swing feet below the ground.
        assert!(lifted > 100, "{lifted}");
    }
}

/// Joint velocities and accelerations, the joint-space length and foot
/// velocity agree with finite differences of the sampled values, in stance
/// and in swing (away from contact changes).
#[test]
fn joint_rates_agree_with_finite_differences() {
    let model = Model::default();
    let mut pairs = Vec::new();
    for leg in LEGS {
        for (a, b) in [
            ("hip_angle", "dhip_angle"),
            ("knee_angle", "dknee_angle"),
            ("dhip_angle", "ddhip_angle"),
            ("dknee_angle", "ddknee_angle"),
            ("joint_foot_x", "joint_foot_dx"),
            ("joint_foot_y", "joint_foot_dy"),
        ] {
            pairs.push((format!("{a}_{leg}"), format!("{b}_{leg}")));
        }
    }
    for (name, orbit) in orbits(&model) {
        for scaling in [None, Some(robot())] {
            for knee in KneeDirection::ALL {
                let traj = sample_joint_space(
                    &model,
                    &orbit,
                    &Sampling::uniform(10_000.0, 1),
                    scaling.as_ref(),
                    LegGeometry {
                        clearance: 0.08,
                        ..geometry(knee)
                    },
                )
                .unwrap();
                let h = traj.sample_interval;
                let samples = &traj.samples;
                let contacts = |j: usize| samples[j].legs.map(|l| l.contact);
                // Which piece of the retraction's ramp each swing leg is on:
                // the ramp is C2, its third derivative jumps at the joins,
                // where a 5-point stencil is only second order.
                let sigmas: Vec<Vec<Option<f64>>> = (0..4).map(|i| swing_phases(&traj, &orbit, i)).collect();
                let piece = |j: usize| {
                    sigmas
                        .iter()
                        .map(move |s| s[j].map(|s| (s > RAMP_FRACTION) as u8 + (s > 1.0 - RAMP_FRACTION) as u8))
                };
                let smooth: Vec<usize> = (2..samples.len() - 2)
                    .filter(|&j| (j - 2..=j + 2).all(|i| contacts(i) == contacts(j) && piece(i).eq(piece(j))))
                    .collect();
                assert!(smooth.len() > samples.len() * 9 / 10);
                for (value, rate) in &pairs {
                    let v = column(&traj, value);
                    let a = column(&traj, rate);
                    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                    let mut worst = 0.0f64;
                    for &j in &smooth {
                        let fd = (v[j - 2] - 8.0 * v[j - 1] + 8.0 * v[j + 1] - v[j + 2]) / (12.0 * h);
                        let error = (fd - a[j]).abs() / a[j].abs().max(1e-3 * scale).max(1e-6);
                        worst = worst.max(error);
                        assert!(
                            error <= 1e-5,
                            "{name} {knee:?}: d/dt {value} at t = {}: finite difference {fd} vs {rate} = {} \
                             (relative {error:e}, scaled {})",
                            samples[j].time,
                            a[j],
                            scaling.is_some()
                        );
                    }
                    if scale > 0.0 {
                        eprintln!("{name} {rate}: worst relative {worst:e} (scale {scale:.3e})");
                    }
                }
            }
        }
    }
}

/// A leg too short to fold to the length the orbit needs: the error names
/// the first sample (in time, then leg order) where the joint-space leg is
/// not longer than `|thigh - shank|`, and its leg.
#[test]
fn an_unreachable_leg_is_an_error_naming_the_time_and_the_leg() {
    let model = Model::default();
    for (name, orbit) in orbits(&model) {
        for scaling in [None, Some(robot())] {
            let length_unit = scaling.map(|s| s.units(&model).length).unwrap_or(1.0);
            let sampling = Sampling::uniform(300.0, 2);
            let good = geometry(KneeDirection::Backward);
            let traj = sample_joint_space(&model, &orbit, &sampling, scaling.as_ref(), good).unwrap();
            let lengths: Vec<Vec<f64>> = LEGS
                .iter()
                .map(|leg| column(&traj, &format!("joint_length_{leg}")))
                .collect();
            // The shortest joint-space leg, and a difference of links just
            // above its mean and the shortest: the first sample below it fails.
            let shortest = lengths.iter().flatten().fold(f64::INFINITY, |m, &l| m.min(l)) / length_unit;
            let threshold = 0.5 * (shortest + 1.0);
            let expected = (0..traj.samples.len())
                .flat_map(|k| (0..4).map(move |i| (k, i)))
                .find(|&(k, i)| lengths[i][k] / length_unit <= threshold)
                .unwrap();
            let bad = LegGeometry {
                thigh: 1.0 + threshold,
                shank: 1.0,
                ..good
            };
            let err = sample_joint_space(&model, &orbit, &sampling, scaling.as_ref(), bad).unwrap_err();
            let TrajectoryError::Joint(e) = &err else {
                panic!("{name}: {err:?}")
            };
            assert_eq!(e.leg, Leg::ALL[expected.1], "{name}");
            assert_eq!(e.time, traj.samples[expected.0].time, "{name}");
            assert_eq!(e.swing, !traj.samples[expected.0].legs[expected.1].contact);
            let JointErrorKind::Unreachable {
                length,
                shortest,
                longest,
            } = e.kind
            else {
                panic!("{e:?}")
            };
            assert!((shortest - threshold * length_unit).abs() < 1e-12 && length <= shortest);
            assert!((longest - (2.0 + threshold) * length_unit).abs() < 1e-12);
            let text = err.to_string();
            let unit = if scaling.is_some() { " s" } else { " sqrt(l0/g)" };
            for word in [
                format!("leg {}", LEGS[expected.1]),
                format!("t = {}{unit}", e.time),
                "cannot reach".to_string(),
            ] {
                assert!(text.contains(&word), "{text} lacks {word}");
            }
        }
    }
}

/// Bad geometries are rejected before anything is sampled, naming the
/// field and the range; a trajectory without a joint space has the
/// columns it always had.
#[test]
fn geometry_is_validated_and_the_columns_are_appended() {
    let model = Model::default();
    let hop = seed::vertical_hop(&model, 1.2);
    let sampling = Sampling::uniform(100.0, 1);
    let sampler = Sampler::new(&model, &hop, &sampling, None).unwrap();
    for (g, field) in [
        (
            LegGeometry::new(0.5, 0.5, KneeDirection::Forward, 1.0),
            GeometryField::Reach,
        ),
        (
            LegGeometry::new(-0.5, 0.6, KneeDirection::Forward, 1.0),
            GeometryField::Thigh,
        ),
        (
            LegGeometry::new(0.5, f64::INFINITY, KneeDirection::Forward, 1.0),
            GeometryField::Shank,
        ),
        (
            LegGeometry {
                clearance: 0.75,
                ..geometry(KneeDirection::Forward)
            },
            GeometryField::Clearance,
        ),
    ] {
        match sampler.clone().with_joints(g) {
            Err(TrajectoryError::Geometry(e)) => {
                assert_eq!(e.field, field);
                assert!(e.to_string().contains("must be"), "{e}");
            }
            other => panic!("{g:?}: {other:?}"),
        }
    }
    let plain = sample_with(&model, &hop, &sampling, None).unwrap();
    assert_eq!(plain.columns.len(), COLUMN_COUNT);
    assert!(plain.samples.iter().all(|s| s.joints.is_none()));
    let joint = sample_joint_space(&model, &hop, &sampling, None, geometry(KneeDirection::Forward)).unwrap();
    assert_eq!(joint.columns[..COLUMN_COUNT], plain.columns[..]);
    let names: Vec<&str> = joint.columns[COLUMN_COUNT..COLUMN_COUNT + 11]
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(
        names,
        [
            "hip_angle_BL",
            "knee_angle_BL",
            "dhip_angle_BL",
            "dknee_angle_BL",
            "ddhip_angle_BL",
            "ddknee_angle_BL",
            "joint_length_BL",
            "joint_foot_x_BL",
            "joint_foot_y_BL",
            "joint_foot_dx_BL",
            "joint_foot_dy_BL"
        ]
    );
    assert_eq!(joint.columns.last().unwrap().name, "joint_foot_dy_FR");
    // The SLIP columns are unchanged.
    for (a, b) in joint.samples.iter().zip(&plain.samples) {
        assert_eq!(a.values(), b.values());
    }
    // CSV and JSON rows carry every column.
    let csv = joint.to_csv();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next().unwrap().split(',').count(),
        COLUMN_COUNT + JOINT_COLUMN_COUNT
    );
    assert!(lines.all(|l| l.split(',').count() == COLUMN_COUNT + JOINT_COLUMN_COUNT));
    let json: serde_json::Value = serde_json::to_value(&joint).unwrap();
    assert!(json["rows"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r.as_array().unwrap().len() == COLUMN_COUNT + JOINT_COLUMN_COUNT));
    let si = sample_joint_space(
        &model,
        &hop,
        &sampling,
        Some(&robot()),
        geometry(KneeDirection::Forward),
    )
    .unwrap();
    let units: Vec<&str> = si.columns[COLUMN_COUNT..COLUMN_COUNT + 11]
        .iter()
        .map(|c| c.unit.as_str())
        .collect();
    assert_eq!(
        units,
        ["rad", "rad", "rad/s", "rad/s", "rad/s^2", "rad/s^2", "m", "m", "m", "m/s", "m/s"]
    );
}
