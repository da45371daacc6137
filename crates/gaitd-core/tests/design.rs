//! Design for a gait (`gaitd_core::design`, issue #16) on the README's
//! robot (12 kg, 0.3 m legs, 3924 N/m, 2.16 kg m^2, COM centred, 4.07 Hz
//! swing), whose bounding starts at 7.2 m/s: a design with bounding at
//! 2 m/s, by pitch inertia or by swing frequency, checked by a plain solve
//! and an independent referee, and no more changed than the end of the
//! interval needs; and bounds that exclude every design, named.

mod common;

use gaitd_core::atlas::SolveError;
use gaitd_core::design::{design, free_for_robot, robot_of_design, DesignOutcome, DesignRequest};
use gaitd_core::gait::{counts_as, Gait};
use gaitd_core::locus::Parameter;
use gaitd_core::observe::Silent;
use gaitd_core::robot::{model_speed, Robot};
use gaitd_core::Error;

fn readme_robot() -> Robot {
    Robot {
        mass_kg: 12.0,
        leg_length_m: 0.3,
        torso_length_m: None,
        gravity: 9.81,
        leg_stiffness_n_per_m: 3924.0,
        pitch_inertia_kg_m2: 2.16,
        com_from_hind_hip_m: 0.15,
        swing_frequency_hz: 4.07,
        stiffness_ratio: 1.0,
    }
}

/// Designs the README robot for BG at 2 m/s with `free`; returns the
/// designed robot.
fn bounding_at_2_m_s(free: serde_json::Value) -> Robot {
    let robot = readme_robot();
    let free = free.as_object().expect("object").clone();
    let params = robot.to_params().unwrap();
    let speed = model_speed(2.0, &robot.units(&params));
    let request = DesignRequest {
        params,
        gait: Gait::BG,
        speed,
        free: free_for_robot(&robot, &free).unwrap(),
        min_margin: 0.0,
        objective: Default::default(),
    };
    let outcome = design(&request, &Silent).unwrap();
    let DesignOutcome::Found { design, .. } = outcome else {
        panic!("no design: {outcome:?}");
    };
    // The design the robot is given back is the one found.
    let designed = robot_of_design(&robot, &free, &design.params);
    let used = designed.to_params().unwrap();
    assert_eq!(used, design.params);
    // A plain solve on it gives an admissible, periodic BG orbit at 2 m/s,
    // which an independent RK4 referee accepts.
    let solution = gaitd_core::solve(&used, Gait::BG, speed, &Silent).unwrap();
    let orbit = &solution.orbit;
    assert!(counts_as(orbit.gait, orbit.dphi, Gait::BG));
    assert!((orbit.speed - speed).abs() <= 1e-9 && orbit.max_abs_residual <= 1e-9);
    common::referee::referee(&used.build().unwrap(), &orbit.orbit).unwrap();
    assert!(design.interval.0 <= speed && speed <= design.interval.1);
    // Only the free fields changed.
    let mut same = designed;
    same.pitch_inertia_kg_m2 = robot.pitch_inertia_kg_m2;
    same.swing_frequency_hz = robot.swing_frequency_hz;
    assert_eq!(same, robot);
    designed
}

/// The end of BG's interval on the line of `parameter` from `designed`:
/// moved back toward the README robot by `relative` of its value, BG is
/// absent at 2 m/s (the design changed no more than the end needs).
fn absent_with_less_change(designed: &Robot, parameter: Parameter, relative: f64) {
    let params = designed.to_params().unwrap();
    let value = parameter.get(&params);
    let original = parameter.get(&readme_robot().to_params().unwrap());
    let back = parameter.set(&params, value + relative * value * (original - value).signum());
    let speed = model_speed(2.0, &designed.units(&params));
    match gaitd_core::solve(&back, Gait::BG, speed, &Silent) {
        Err(Error::Solve(SolveError::GaitAbsent { .. })) => {}
        other => panic!(
            "{parameter:?} = {}: BG at 2 m/s should be absent, got {other:?}",
            parameter.get(&back)
        ),
    }
}

#[test]
fn a_smaller_pitch_inertia_gives_the_readme_robot_bounding_at_2_m_s() {
    let designed = bounding_at_2_m_s(serde_json::json!({"pitch_inertia_kg_m2": [0.05, 2.16]}));
    let j = designed.pitch_inertia_kg_m2;
    assert!(j > 0.05 && j < 2.16, "pitch inertia {j}");
    absent_with_less_change(&designed, Parameter::PitchInertia, 1e-4);
}

#[test]
fn a_slower_swing_gives_the_readme_robot_bounding_at_2_m_s() {
    let designed = bounding_at_2_m_s(serde_json::json!({"swing_frequency_hz": [0.5, 6.0]}));
    let f = designed.swing_frequency_hz;
    assert!(f > 0.5 && f < 4.07, "swing frequency {f}");
    absent_with_less_change(&designed, Parameter::SwingStiffness, 1e-4);
}

#[test]
fn bounds_that_exclude_every_design_are_named() {
    let robot = readme_robot();
    let params = robot.to_params().unwrap();
    let speed = model_speed(2.0, &robot.units(&params));
    let free = serde_json::json!({"pitch_inertia_kg_m2": [1.9, 2.16]});
    let bounds = free_for_robot(&robot, free.as_object().unwrap()).unwrap();
    let lowest = bounds[0].min;
    let outcome = design(
        &DesignRequest {
            params,
            gait: Gait::BG,
            speed,
            free: bounds,
            min_margin: 0.0,
            objective: Objective::Nearest,
        },
        &Silent,
    )
    .unwrap();
    let DesignOutcome::None { none, .. } = outcome else {
        panic!("a design inside [1.9, 2.16] kg m^2: {outcome:?}");
    };
    assert_eq!(none.bounds_reached, vec![(Parameter::PitchInertia, lowest)]);
    assert!(none.reason.contains("pitch_inertia"), "{}", none.reason);
    // BG is absent at the bound indeed, and its interval's end moved toward
    // 2 m/s on the way.
    assert!(gaitd_core::solve(&none.best, Gait::BG, speed, &Silent).is_err());
    assert!(none.best_end_speed.is_some_and(|e| e > speed && e < 4.1985));
}

#[test]
fn a_request_is_refused_naming_the_field() {
    let robot = readme_robot();
    for (free, field) in [
        (serde_json::json!({"mass_kg": [1, 2]}), "free.mass_kg"),
        (
            serde_json::json!({"pitch_inertia_kg_m2": [2.5, 3]}),
            "free.pitch_inertia",
        ),
        (
            serde_json::json!({"pitch_inertia_kg_m2": [1]}),
            "free.pitch_inertia_kg_m2",
        ),
        (
            serde_json::json!({"swing_frequency_hz": [5, 1]}),
            "free.swing_frequency_hz",
        ),
    ] {
        let params = robot.to_params().unwrap();
        let e = match free_for_robot(&robot, free.as_object().unwrap()) {
            Err(e) => e.field,
            Ok(bounds) => match design(
                &DesignRequest {
                    params,
                    gait: Gait::BG,
                    speed: 1.0,
                    free: bounds,
                    min_margin: 0.0,
                    objective: Objective::Nearest,
                },
                &Silent,
            ) {
                Err(gaitd_core::design::DesignError::Request(e)) => e.field,
                other => panic!("{free}: {other:?}"),
            },
        };
        assert_eq!(e, field, "{free}");
    }
}

/// A model request with one free parameter and an objective.
fn request_on(
    params: gaitd_core::ModelParams,
    gait: Gait,
    speed: f64,
    free: Vec<gaitd_core::design::Free>,
    objective: Objective,
) -> DesignRequest {
    DesignRequest {
        params,
        gait,
        speed,
        free,
        min_margin: 0.0,
        objective,
    }
}

use gaitd_core::design::{Free, Objective, BOUNDARY_TOLERANCE, MAX_RELATIVE_STEP};

#[test]
fn a_stable_design_is_the_nearest_on_its_line_and_stable_on_a_plain_solve() {
    // PF at apex speed 0.5 on the reference model with a softer swing
    // spring (ks = 10) is unstable (spectral radius about 1.86); with
    // ks = 15 or more it is stable.
    let params = gaitd_core::ModelParams {
        swing_stiffness: 10.0,
        ..Default::default()
    };
    let before = gaitd_core::solve(&params, Gait::PF, 0.5, &Silent).unwrap();
    assert!(!before.orbit.stable, "{:?}", before.orbit.spectral_radius);
    let free = vec![Free {
        parameter: Parameter::SwingStiffness,
        min: 5.0,
        max: 30.0,
    }];
    let outcome = design(&request_on(params, Gait::PF, 0.5, free, Objective::Stable), &Silent).unwrap();
    let DesignOutcome::Stabilised {
        design,
        objective,
        start,
        start_spectral_radius,
        ..
    } = outcome
    else {
        panic!("no stable design: {outcome:?}");
    };
    assert_eq!(objective, Objective::Stable);
    assert_eq!(
        start, params,
        "PF exists at 0.5 already: the search starts at the user's model"
    );
    assert_eq!(start_spectral_radius, before.orbit.spectral_radius);
    let ks = design.params.swing_stiffness;
    assert!(ks > 10.0 && ks <= 15.0, "ks = {ks}");
    // Verified: a plain solve on the design is stable, periodic, at 0.5,
    // and an independent referee accepts its orbit.
    let solution = gaitd_core::solve(&design.params, Gait::PF, 0.5, &Silent).unwrap();
    assert!(solution.orbit.stable && solution.orbit.spectral_radius.unwrap() <= 1.0 + 1e-6);
    assert!((solution.orbit.speed - 0.5).abs() <= 1e-9 && solution.orbit.max_abs_residual <= 1e-9);
    assert_eq!(design.orbit.orbit, solution.orbit.orbit);
    common::referee::referee(&design.params.build().unwrap(), &solution.orbit.orbit).unwrap();
    // Nearest on the line to the bisection's width: a little less change is unstable.
    let closer = ks - 1.5 * BOUNDARY_TOLERANCE * MAX_RELATIVE_STEP * 10.0;
    let less = gaitd_core::ModelParams {
        swing_stiffness: closer,
        ..params
    };
    let there = gaitd_core::solve(&less, Gait::PF, 0.5, &Silent).unwrap();
    assert!(
        !there.orbit.stable,
        "ks = {closer} is stable too ({:?})",
        there.orbit.spectral_radius
    );
}

#[test]
fn no_stable_bounding_within_narrow_bounds_is_an_answer_with_the_least_spectral_radius() {
    // BG at 5 on the reference model has spectral radius about 3.7; no
    // pitch inertia in [1.8, 2.2] makes it stable.
    let params = gaitd_core::ModelParams::default();
    let free = vec![Free {
        parameter: Parameter::PitchInertia,
        min: 1.8,
        max: 2.2,
    }];
    let outcome = design(&request_on(params, Gait::BG, 5.0, free, Objective::Stable), &Silent).unwrap();
    let DesignOutcome::None { none, .. } = outcome else {
        panic!("a stable BG: {outcome:?}");
    };
    assert!(none.reason.contains("stable BG"), "{}", none.reason);
    let least = none
        .best_spectral_radius
        .expect("the designs tried have a spectral radius");
    assert!(least > 1.0 + 1e-6 && least < 10.0, "{least}");
}

#[test]
fn the_smallest_spectral_radius_design_is_a_local_minimum_verified_by_a_plain_solve() {
    // BG at 5 on the reference model: spectral radius 3.70 at ks = 20,
    // about 2.45 at ks = 10 and 4.8 at ks = 5.
    let params = gaitd_core::ModelParams::default();
    let free = vec![Free {
        parameter: Parameter::SwingStiffness,
        min: 5.0,
        max: 20.0,
    }];
    let outcome = design(
        &request_on(params, Gait::BG, 5.0, free, Objective::SmallestSpectralRadius),
        &Silent,
    )
    .unwrap();
    let DesignOutcome::Stabilised {
        design,
        start_spectral_radius,
        ..
    } = outcome
    else {
        panic!("no design: {outcome:?}");
    };
    let rho = design.orbit.spectral_radius.unwrap();
    let start = start_spectral_radius.unwrap();
    assert!(rho < 2.5 && rho < start, "{rho} (from {start})");
    let solution = gaitd_core::solve(&design.params, Gait::BG, 5.0, &Silent).unwrap();
    assert_eq!(solution.orbit.spectral_radius, Some(rho));
    assert!((solution.orbit.speed - 5.0).abs() <= 1e-9 && solution.orbit.max_abs_residual <= 1e-9);
    // A local minimum at the search's last step: neither neighbour is lower.
    let ks = design.params.swing_stiffness;
    let step = BOUNDARY_TOLERANCE * MAX_RELATIVE_STEP * 20.0;
    for k in [ks - step, ks + step] {
        let p = gaitd_core::ModelParams {
            swing_stiffness: k.clamp(5.0, 20.0),
            ..params
        };
        if let Ok(s) = gaitd_core::solve(&p, Gait::BG, 5.0, &Silent) {
            assert!(
                s.orbit.spectral_radius.unwrap() >= rho - 1e-9,
                "ks = {k}: {:?} < {rho}",
                s.orbit.spectral_radius
            );
        }
    }
}

#[test]
fn a_design_stops_soon_after_it_is_cancelled() {
    use gaitd_core::observe::{Observer, Progress};
    use std::sync::atomic::{AtomicUsize, Ordering};
    // Cancelled after its first few progress reports: the design of the
    // README robot by swing frequency, which runs to an answer otherwise
    // (`a_slower_swing_gives_the_readme_robot_bounding_at_2_m_s`).
    struct After {
        reports: AtomicUsize,
        polls_after: AtomicUsize,
    }
    impl Observer for After {
        fn progress(&self, _: &Progress) {
            self.reports.fetch_add(1, Ordering::SeqCst);
        }
        fn cancelled(&self) -> bool {
            let cancelled = self.reports.load(Ordering::SeqCst) >= 3;
            if cancelled {
                self.polls_after.fetch_add(1, Ordering::SeqCst);
            }
            cancelled
        }
    }
    let robot = readme_robot();
    let free = serde_json::json!({"swing_frequency_hz": [0.5, 6.0]});
    let free = free.as_object().expect("object").clone();
    let params = robot.to_params().unwrap();
    let request = DesignRequest {
        params,
        gait: Gait::BG,
        speed: model_speed(2.0, &robot.units(&params)),
        free: free_for_robot(&robot, &free).unwrap(),
        min_margin: 0.0,
        objective: Default::default(),
    };
    let observer = After {
        reports: AtomicUsize::new(0),
        polls_after: AtomicUsize::new(0),
    };
    let outcome = design(&request, &observer);
    assert!(
        matches!(
            outcome,
            Err(gaitd_core::design::DesignError::Atlas(
                gaitd_core::atlas::AtlasError::Cancelled
            ))
        ),
        "{outcome:?}"
    );
    assert!(observer.polls_after.load(Ordering::SeqCst) >= 1);
}
