//! The existence map (`gaitd_core::map`, issue #16): a map over pitch
//! inertia around the reference model has, at every sample, exactly the
//! intervals of an atlas computed directly for that sample's model, with
//! the ends `sensitivity::interval_ends` locates; its exact derivative of
//! the fold that starts bounding agrees with the difference of the
//! neighbouring samples; a robot's map is the model's in SI; progress runs
//! to 1 and cancelling stops it; bad requests are refused naming the field.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use gaitd_core::atlas::{compute, AtlasOptions, DEFAULT_MAX_SPEED};
use gaitd_core::gait::Gait;
use gaitd_core::locus::Parameter;
use gaitd_core::map::{
    axes_for_model, axes_for_robot, check, map, Axis, Base, ExistenceMap, MapEnd, MapEndKind, MapError, MapRequest,
};
use gaitd_core::model::ModelParams;
use gaitd_core::observe::{Observer, Progress, Silent};
use gaitd_core::robot::Robot;
use gaitd_core::sensitivity::interval_ends;

fn pitch_inertia(min: f64, max: f64, samples: usize) -> Axis {
    Axis {
        parameter: Parameter::PitchInertia,
        min,
        max,
        samples,
    }
}

fn request(axes: Vec<Axis>) -> MapRequest {
    MapRequest {
        base: Base::Model(ModelParams::default()),
        axes,
        max_speed: DEFAULT_MAX_SPEED,
        gait: None,
    }
}

/// The BG interval's lower end at each point of `m` (the fold below A).
fn bg_lower(m: &ExistenceMap, point: usize) -> &MapEnd {
    let bg = m.points[point]
        .gaits
        .iter()
        .find(|g| g.gait == Gait::BG)
        .unwrap_or_else(|| panic!("no BG at point {point}: {:?}", m.points[point]));
    &bg.intervals[0].lower
}

#[derive(Default)]
struct Record(Mutex<Vec<f64>>);
impl Observer for Record {
    fn progress(&self, p: &Progress) {
        self.0.lock().unwrap().push(p.fraction);
    }
}

#[test]
fn every_sample_has_the_intervals_of_its_own_atlas_and_the_fold_moves_as_its_neighbours_say() {
    let record = Record::default();
    let m = map(&request(vec![pitch_inertia(1.9, 2.1, 3)]), &record).expect("map");
    assert_eq!(m.points.len(), 3);
    assert_eq!(m.axes[0].name, "pitch_inertia");
    let values = &m.axes[0].values;
    assert_eq!((values.len(), values[0], values[2]), (3, 1.9, 2.1));
    assert!((values[1] - 2.0).abs() <= 1e-15, "{values:?}");
    // Progress: never backwards, ending at 1.
    let seen = record.0.lock().unwrap().clone();
    assert!(seen.windows(2).all(|w| w[0] <= w[1] + 1e-12), "{seen:?}");
    assert_eq!(seen.last(), Some(&1.0));

    for point in &m.points {
        assert!(point.error.is_none(), "{point:?}");
        let params = Parameter::PitchInertia.set(&ModelParams::default(), point.values[0]);
        assert_eq!(point.params, Some(params));
        let atlas = compute(&params.build().unwrap(), &AtlasOptions::default(), &Silent).expect("atlas");
        for gait in Gait::ALL {
            let direct = atlas.intervals(gait);
            let mapped: Vec<(f64, f64)> = point
                .gaits
                .iter()
                .filter(|g| g.gait == gait)
                .flat_map(|g| {
                    g.intervals
                        .iter()
                        .map(|i| (i.lower.interval_speed, i.upper.interval_speed))
                })
                .collect();
            assert_eq!(mapped, direct, "{gait:?} at J = {}", point.values[0]);
            // Each end as interval_ends locates it, or the atlas window's.
            let ends = interval_ends(&atlas, gait);
            for i in point.gaits.iter().filter(|g| g.gait == gait).flat_map(|g| &g.intervals) {
                for (end, lower) in [(&i.lower, true), (&i.upper, false)] {
                    match ends
                        .iter()
                        .find(|e| e.lower == lower && e.interval_speed == end.interval_speed)
                    {
                        Some(e) => {
                            assert_eq!(end.speed, e.speed, "{gait:?}");
                            assert_eq!(end.kind, MapEndKind::from(&e.kind), "{gait:?}");
                            let d = e
                                .derivatives
                                .iter()
                                .find(|(p, _)| *p == Parameter::PitchInertia)
                                .unwrap()
                                .1;
                            assert_eq!(end.derivatives["pitch_inertia"], d, "{gait:?}");
                        }
                        None => {
                            assert!(
                                matches!(end.kind, MapEndKind::SpeedWindow | MapEndKind::Unclassified),
                                "{gait:?}: {end:?}"
                            );
                            assert_eq!(end.speed, end.interval_speed);
                        }
                    }
                }
            }
        }
        // Bounding starts at a fold, and runs to the top of the window.
        let bg = point.gaits.iter().find(|g| g.gait == Gait::BG).expect("BG");
        assert_eq!(bg.intervals[0].lower.kind, MapEndKind::Fold);
        assert!(bg.intervals.last().unwrap().upper.interval_speed >= DEFAULT_MAX_SPEED);
    }

    // The fold's exact derivative at the middle sample against the
    // difference of its neighbours: the same sign, within 30 %.
    let exact = bg_lower(&m, 1).derivatives["pitch_inertia"].expect("a fold is differentiated");
    let (below, above) = (bg_lower(&m, 0), bg_lower(&m, 2));
    assert_eq!((&below.kind, &above.kind), (&MapEndKind::Fold, &MapEndKind::Fold));
    let difference = (above.speed - below.speed) / (m.axes[0].values[2] - m.axes[0].values[0]);
    assert!(exact > 0.0, "pitch inertia raises the fold: {exact}");
    assert!(
        (exact - difference).abs() <= 0.3 * difference.abs(),
        "exact {exact} vs difference {difference}"
    );
    // The fold moves: the map is not the same model three times.
    assert!(above.speed > bg_lower(&m, 1).speed && bg_lower(&m, 1).speed > below.speed);

    // The CSV: a header, then one row per (sample, gait, interval).
    let csv = m.to_csv();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "pitch_inertia,gait,lower_speed,lower_kind,upper_speed,upper_kind,d_lower_d_pitch_inertia,d_upper_d_pitch_inertia,error"
    );
    let rows: usize = m.points.iter().flat_map(|p| &p.gaits).map(|g| g.intervals.len()).sum();
    assert_eq!(lines.len(), 1 + rows);
    assert!(lines[1..].iter().all(|l| l.split(',').count() == 9), "{csv}");
    let cells: Vec<&str> = lines
        .iter()
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|c| c[0].parse::<f64>().ok() == Some(values[1]) && c[1] == "BG")
        .expect("a BG row at the middle sample");
    assert_eq!(cells[2].parse::<f64>().unwrap(), bg_lower(&m, 1).speed, "round trip");
    assert_eq!(cells[3], "fold");
    assert_eq!(cells[6].parse::<f64>().unwrap(), exact);
}

#[test]
fn a_robot_s_map_is_its_model_s_in_si_units() {
    // The reference model as a 12 kg robot with 0.3 m legs: J = I / (12 * 0.3^2).
    let robot = Robot::from_params(&ModelParams::default(), 12.0, 0.3, 9.81);
    let over = serde_json::json!({ "pitch_inertia_kg_m2": [2.052, 2.268, 2] });
    let axes = axes_for_robot(over.as_object().unwrap()).unwrap();
    let robot_map = map(
        &MapRequest {
            base: Base::Robot(robot),
            axes,
            max_speed: DEFAULT_MAX_SPEED,
            gait: Some(Gait::BG),
        },
        &Silent,
    )
    .expect("robot map");
    let model_map = map(
        &MapRequest {
            gait: Some(Gait::BG),
            ..request(vec![pitch_inertia(1.9, 2.1, 2)])
        },
        &Silent,
    )
    .expect("model map");
    assert_eq!(robot_map.speed_unit, "m/s");
    assert_eq!(robot_map.axes[0].name, "pitch_inertia_kg_m2");
    let unit = (9.81_f64 * 0.3).sqrt();
    for (r, m) in robot_map.points.iter().zip(&model_map.points) {
        assert_eq!(r.params, m.params, "the same models");
        assert_eq!(r.gaits.len(), 1);
        let (re, me) = (&r.gaits[0].intervals[0].lower, &m.gaits[0].intervals[0].lower);
        assert_eq!(re.kind, MapEndKind::Fold);
        assert!((re.speed - me.speed * unit).abs() <= 1e-12 * re.speed, "{re:?} {me:?}");
        let (dr, dm) = (
            re.derivatives["pitch_inertia_kg_m2"].unwrap(),
            me.derivatives["pitch_inertia"].unwrap(),
        );
        // d v / d I = d v / d J * (1 / (M L^2)) * sqrt(g L).
        assert!((dr - dm / 1.08 * unit).abs() <= 1e-9 * dr.abs(), "{dr} vs {dm}");
    }
}

#[test]
fn cancelling_stops_the_map() {
    struct Cancel(AtomicBool);
    impl Observer for Cancel {
        fn progress(&self, _: &Progress) {
            self.0.store(true, Ordering::SeqCst);
        }
        fn cancelled(&self) -> bool {
            self.0.load(Ordering::SeqCst)
        }
    }
    // At once, and after the first progress report (inside an atlas).
    for start in [true, false] {
        let observer = Cancel(AtomicBool::new(start));
        let e = map(&request(vec![pitch_inertia(1.9, 2.1, 3)]), &observer).unwrap_err();
        assert_eq!(e, MapError::Cancelled);
    }
}

#[test]
fn bad_requests_are_refused_naming_the_field() {
    let field_of = |r: &MapRequest| match check(r) {
        Err(MapError::Request { field, problem }) => format!("{field}: {problem}"),
        other => panic!("not refused: {other:?}"),
    };
    let e = field_of(&request(vec![pitch_inertia(1.0, 2.0, 1)]));
    assert!(
        e.starts_with("axes.pitch_inertia.samples:") && e.contains("[2, 64]"),
        "{e}"
    );
    let e = field_of(&request(vec![pitch_inertia(1.0, 2.0, 65)]));
    assert!(e.starts_with("axes.pitch_inertia.samples:"), "{e}");
    for (min, max) in [(2.0, 1.0), (2.0, 2.0), (f64::NAN, 2.0), (1.0, f64::INFINITY)] {
        let e = field_of(&request(vec![pitch_inertia(min, max, 3)]));
        assert!(e.starts_with("axes.pitch_inertia:") && e.contains("min < max"), "{e}");
    }
    // A bound outside the parameter's own range: the model's rule.
    let e = field_of(&request(vec![pitch_inertia(-1.0, 2.0, 3)]));
    assert!(
        e.starts_with("axes.pitch_inertia:") && e.contains("`pitch_inertia`"),
        "{e}"
    );
    assert_eq!(field_of(&request(vec![])).split(':').next(), Some("axes"));
    let three = vec![pitch_inertia(1.0, 2.0, 2); 3];
    assert_eq!(field_of(&request(three)).split(':').next(), Some("axes"));
    let e = field_of(&request(vec![pitch_inertia(1.0, 2.0, 2), pitch_inertia(1.5, 2.5, 2)]));
    assert!(e.starts_with("axes.pitch_inertia:") && e.contains("twice"), "{e}");
    let k = Axis {
        parameter: Parameter::LegStiffness,
        min: 5.0,
        max: 15.0,
        samples: 64,
    };
    let e = field_of(&request(vec![pitch_inertia(1.0, 2.0, 64), k]));
    assert!(e.starts_with("axes:") && e.contains("4096") && e.contains("256"), "{e}");
    for max_speed in [0.0, 25.0, f64::NAN] {
        let e = field_of(&MapRequest {
            max_speed,
            ..request(vec![pitch_inertia(1.0, 2.0, 2)])
        });
        assert!(e.starts_with("max_speed:"), "{e}");
    }
    let e = field_of(&MapRequest {
        base: Base::Model(ModelParams {
            leg_stiffness: -1.0,
            ..ModelParams::default()
        }),
        ..request(vec![pitch_inertia(1.0, 2.0, 2)])
    });
    assert!(e.starts_with("model.leg_stiffness:"), "{e}");
    // Axes from JSON: unknown names and malformed triples.
    let json = |v: serde_json::Value| v.as_object().unwrap().clone();
    let bad = [
        json(serde_json::json!({"mass": [1, 2, 3]})),
        json(serde_json::json!({"J": [1, 2]})),
        json(serde_json::json!({"J": [1, 2, 2.5]})),
        json(serde_json::json!({"J": "wide"})),
    ];
    for over in &bad {
        let name = over.keys().next().unwrap();
        match axes_for_model(over) {
            Err(MapError::Request { field, .. }) => assert_eq!(field, format!("axes.{name}")),
            other => panic!("{other:?}"),
        }
    }
    let by_symbol = axes_for_model(&json(serde_json::json!({"J": [1.5, 2.5, 4]}))).unwrap();
    assert_eq!(by_symbol, [pitch_inertia(1.5, 2.5, 4)]);
    match axes_for_robot(&json(serde_json::json!({"mass_kg": [1, 2, 3]}))) {
        Err(MapError::Request { field, problem }) => {
            assert_eq!(field, "axes.mass_kg");
            assert!(problem.contains("pitch_inertia_kg_m2"), "{problem}");
        }
        other => panic!("{other:?}"),
    }
}
