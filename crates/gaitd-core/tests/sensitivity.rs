//! The exact sensitivities of the ends of gaits' speed intervals
//! (`gaitd_core::sensitivity`, issue #16) against finite differences: of
//! the residual in each parameter, and of the located interval ends of
//! atlases computed on models a small step either side; the residual's
//! mixed second derivative against differences of its Jacobian.

use gaitd_core::atlas::{compute, Atlas, AtlasOptions};
use gaitd_core::gait::Gait;
use gaitd_core::integrate::Dop853;
use gaitd_core::locus::Parameter;
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::Silent;
use gaitd_core::orbit::jacobian::parameter_derivative;
use gaitd_core::orbit::residual;
use gaitd_core::sensitivity::{direction, interval_ends, EndKind, IntervalEnd};

fn atlas(params: ModelParams) -> Atlas {
    compute(&params.build().expect("valid"), &AtlasOptions::default(), &Silent).expect("atlas")
}

fn end_of(atlas: &Atlas, gait: Gait, lower: bool, kind: impl Fn(&EndKind) -> bool) -> IntervalEnd {
    interval_ends(atlas, gait)
        .into_iter()
        .find(|e| e.lower == lower && kind(&e.kind))
        .unwrap_or_else(|| panic!("{gait:?}: no such end in {:?}", interval_ends(atlas, gait)))
}

#[test]
fn the_residual_s_parameter_derivative_matches_central_differences() {
    // A bounding orbit of the reference model and of an off-centre one,
    // and a gallop: every parameter, including lb and kr, which move the
    // hips and split the leg stiffnesses.
    let reference = atlas(ModelParams::default());
    let gallop = reference.branches.iter().find(|b| b.gait == Gait::GG).expect("GG");
    let bounding = reference.branches.iter().find(|b| b.gait == Gait::BG).expect("BG");
    let solver = Dop853::default();
    for orbit in [
        &bounding.orbits[bounding.orbits.len() / 2].orbit,
        &gallop.orbits[gallop.orbits.len() / 2].orbit,
    ] {
        for params in [
            ModelParams::default(),
            ModelParams {
                com_from_hind_hip: 0.43,
                stiffness_ratio: 1.2,
                ..ModelParams::default()
            },
        ] {
            let model = params.build().unwrap();
            for parameter in Parameter::ALL {
                let exact = parameter_derivative(&model, &solver, orbit.as_array(), &direction(parameter)).unwrap();
                let h = 1e-6 * parameter.get(&params).abs().max(1.0);
                let r = |v: f64| -> Vec<f64> {
                    let m: Model = parameter.set(&params, v).build().unwrap();
                    residual(&m, orbit.as_array()).unwrap().to_vec()
                };
                let (plus, minus) = (r(parameter.get(&params) + h), r(parameter.get(&params) - h));
                let scale = exact.amax().max(1.0);
                for i in 0..exact.len() {
                    let fd = (plus[i] - minus[i]) / (2.0 * h);
                    assert!(
                        (exact[i] - fd).abs() <= 1e-5 * scale,
                        "{parameter:?} row {i}: exact {} vs central difference {fd}",
                        exact[i]
                    );
                }
                assert!(exact.amax() > 0.0, "{parameter:?}: the residual must depend on it");
            }
        }
    }
}

/// `(v(p + h) - v(p - h)) / 2h` of the end picked by `pick`, on atlases of
/// `base` with `parameter` moved by `h` (relative 1e-3).
fn central_difference(base: ModelParams, parameter: Parameter, pick: &dyn Fn(&Atlas) -> IntervalEnd) -> f64 {
    let h = 1e-3 * parameter.get(&base);
    let v = |d: f64| pick(&atlas(parameter.set(&base, parameter.get(&base) + d))).speed;
    (v(h) - v(-h)) / (2.0 * h)
}

fn derivative(end: &IntervalEnd, parameter: Parameter) -> f64 {
    end.derivatives
        .iter()
        .find(|(p, _)| *p == parameter)
        .and_then(|(_, d)| *d)
        .unwrap_or_else(|| panic!("no derivative in {parameter:?} at {end:?}"))
}

#[test]
fn the_fold_that_starts_bounding_moves_as_finite_differences_of_atlases_say() {
    // BG on the reference model starts at a fold of its branch (below
    // point A), the end the README's robot misses 2 m/s by.
    let pick = |a: &Atlas| end_of(a, Gait::BG, true, |k| *k == EndKind::Fold);
    let reference = atlas(ModelParams::default());
    let fold = pick(&reference);
    // The slowest sampled BG orbit is at 4.1985: the located fold is
    // below it, and no orbit of the branch is slower.
    assert!(fold.speed < 4.1985 && fold.speed > 4.15, "BG's fold at {}", fold.speed);
    assert!(fold.orbit.speed() == fold.speed);
    for parameter in [
        Parameter::PitchInertia,
        Parameter::SwingStiffness,
        Parameter::LegStiffness,
        Parameter::LegLength,
    ] {
        let exact = derivative(&fold, parameter);
        let fd = central_difference(ModelParams::default(), parameter, &pick);
        assert!(
            (exact - fd).abs() <= 1e-4 * exact.abs(),
            "{parameter:?}: exact {exact} vs central difference {fd}"
        );
    }
    // Pitch inertia lowers it: what the README's robot needs.
    assert!(derivative(&fold, Parameter::PitchInertia) > 0.0);
}

#[test]
fn the_gait_switch_that_ends_bounding_off_centre_moves_as_finite_differences_of_atlases_say() {
    // With the COM at 0.6 of the torso from the hind hips, BG turns into BE
    // at a located gait switch near 2.32 (tests/asymmetric.rs).
    let base = ModelParams {
        com_from_hind_hip: 0.6,
        ..ModelParams::default()
    };
    let pick = |a: &Atlas| end_of(a, Gait::BG, false, |k| matches!(k, EndKind::GaitSwitch(Gait::BE)));
    let switch = pick(&atlas(base));
    assert!(switch.orbit.pitch_rate().abs() <= 1e-10);
    assert!((switch.speed - 2.32).abs() < 0.02, "BG ends at {}", switch.speed);
    for parameter in [
        Parameter::PitchInertia,
        Parameter::SwingStiffness,
        Parameter::ComFromHindHip,
    ] {
        let exact = derivative(&switch, parameter);
        let fd = central_difference(base, parameter, &pick);
        assert!(
            (exact - fd).abs() <= 1e-4 * exact.abs(),
            "{parameter:?}: exact {exact} vs central difference {fd}"
        );
    }
}

#[test]
fn the_gallop_switch_at_a_crossing_is_not_differentiated() {
    // The reference gallop loop turns GG into GE where it crosses the
    // pacing family (dphi = 0 throughout, tests/common/switches.rs): the
    // bordered system of a switch is singular there, and its least-norm
    // solution gave +0.029 per unit of leg stiffness where atlases either
    // side move the switch by -0.063. No derivative is reported instead.
    // (GE starts at the switch; GG goes on a little below it, to the
    // loop's fold at 4.93934.)
    let reference = atlas(ModelParams::default());
    let switch = end_of(&reference, Gait::GE, true, |k| {
        matches!(k, EndKind::GaitSwitch(Gait::GG))
    });
    assert!((switch.speed - 4.93974).abs() < 1e-5, "GE starts at {}", switch.speed);
    let fold = end_of(&reference, Gait::GG, true, |k| *k == EndKind::Fold);
    assert!((fold.speed - 4.93934).abs() < 1e-5, "GG starts at {}", fold.speed);
    assert!(!switch.derivatives.is_empty());
    assert!(
        switch.derivatives.iter().all(|(_, d)| d.is_none()),
        "{:?}",
        switch.derivatives
    );
}

#[test]
fn the_residual_s_mixed_second_derivative_matches_central_differences_of_its_jacobian() {
    // D²F[a, b] + D_p DF[dp, b] on hyper-dual numbers against
    // (J(u + h a; p + h dp) - J(u - h a; p - h dp)) b / 2h, on a bounding
    // orbit of the reference model and of an off-centre one, with and
    // without a parameter direction.
    use gaitd_core::orbit::jacobian::{linearize, mixed_second_derivative};
    let reference = atlas(ModelParams::default());
    let bounding = reference.branches.iter().find(|b| b.gait == Gait::BG).expect("BG");
    let u = bounding.orbits[bounding.orbits.len() / 2].orbit;
    let solver = Dop853::default();
    // `a` inside the bounding subspace: a bounding orbit's paired legs
    // touch down together, and off the subspace their order flips with
    // the side of a step, so the flow (C^1: the leg force starts from
    // zero) has one-sided second derivatives across it. A bifurcation
    // point's sensitivity moves the orbit inside its subspace only.
    let e = gaitd_core::gait::Subspace::Bounding.basis();
    let raw = nalgebra::DVector::from_fn(22, |i, _| ((i as f64) * 0.37).sin() * 0.5);
    let inside = &e * (e.transpose() * raw);
    let a: [f64; 22] = std::array::from_fn(|i| inside[i]);
    let b: [f64; 22] = std::array::from_fn(|i| ((i as f64) * 0.91 + 0.3).cos());
    for params in [
        ModelParams::default(),
        ModelParams {
            com_from_hind_hip: 0.43,
            ..ModelParams::default()
        },
    ] {
        let model = params.build().unwrap();
        for parameter in [None, Some(Parameter::PitchInertia), Some(Parameter::ComFromHindHip)] {
            let dp = parameter.map(direction);
            let exact = mixed_second_derivative(&model, &solver, u.as_array(), &a, dp.as_ref(), &b).unwrap();
            let h = 1e-5;
            let jb = |sign: f64| {
                let m = match parameter {
                    Some(p) => p.set(&params, p.get(&params) + sign * h).build().unwrap(),
                    None => model,
                };
                let moved: [f64; 22] = std::array::from_fn(|i| u.0[i] + sign * h * a[i]);
                let j = linearize(&m, &solver, &moved).unwrap().jacobian;
                j * nalgebra::DVector::from_row_slice(&b)
            };
            let fd = (jb(1.0) - jb(-1.0)) / (2.0 * h);
            let scale = exact.amax().max(1.0);
            assert!(
                exact.amax() > 1e-3,
                "{parameter:?}: a second derivative that vanishes tests nothing"
            );
            for i in 0..22 {
                assert!(
                    (exact[i] - fd[i]).abs() <= 1e-5 * scale,
                    "{parameter:?} row {i}: exact {} vs central difference {}",
                    exact[i],
                    fd[i]
                );
            }
        }
    }
}

#[test]
fn the_bifurcation_points_that_end_half_bounds_and_gallops_move_as_finite_differences_of_atlases_say() {
    // Every pitchfork by a leg swap of the reference tree (B-G), located on
    // atlases a small step either side; an end at one of them (HG at B,
    // FE at E, GG at F, GE at G) carries its derivatives.
    use gaitd_core::sensitivity::bifurcation_speed_derivative;
    let base = ModelParams::default();
    let reference = atlas(base);
    let ends: Vec<(Gait, bool, &str)> = vec![
        (Gait::HG, false, "B"),
        (Gait::FE, false, "E"),
        (Gait::GG, false, "F"),
        (Gait::GE, false, "G"),
    ];
    for (gait, lower, label) in &ends {
        let end = end_of(&reference, *gait, *lower, |k| matches!(k, EndKind::BifurcationPoint(_)));
        assert_eq!(end.kind, EndKind::BifurcationPoint(label.to_string()), "{gait:?}");
        let point = reference.bifurcations.iter().find(|b| b.label == *label).unwrap();
        assert_eq!(end.speed, point.speed, "{gait:?} ends at {label}'s located speed");
        assert!(
            end.derivatives.iter().all(|(_, d)| d.is_some()),
            "{gait:?}: {:?}",
            end.derivatives
        );
    }
    // The point of `label` on `atlas`: the one into the same subspace
    // nearest in speed (off centre the letters are given in another order).
    let located = |atlas: &Atlas, like: &gaitd_core::atlas::Bifurcation| -> f64 {
        atlas
            .bifurcations
            .iter()
            .filter(|b| b.into == like.into)
            .min_by(|x, y| (x.speed - like.speed).abs().total_cmp(&(y.speed - like.speed).abs()))
            .map(|b| b.speed)
            .unwrap()
    };
    let cases: Vec<(Parameter, Vec<&str>)> = vec![
        (Parameter::PitchInertia, vec!["B", "C", "D", "E", "F", "G"]),
        (Parameter::SwingStiffness, vec!["B", "C", "D", "E", "F", "G"]),
        (Parameter::LegStiffness, vec!["B", "C", "D", "E", "F", "G"]),
        (Parameter::ComFromHindHip, vec!["B", "F"]),
        (Parameter::StiffnessRatio, vec!["B", "D"]),
    ];
    for (parameter, labels) in cases {
        let h = 1e-3 * parameter.get(&base);
        let plus = atlas(parameter.set(&base, parameter.get(&base) + h));
        let minus = atlas(parameter.set(&base, parameter.get(&base) - h));
        for label in labels {
            let point = reference.bifurcations.iter().find(|b| b.label == label).unwrap();
            let from = reference.branches[point.on_branch].subspace;
            let exact = bifurcation_speed_derivative(&reference.model, from, point.into, &point.orbit, parameter)
                .unwrap_or_else(|| panic!("{label}: no derivative in {parameter:?}"));
            let fd = (located(&plus, point) - located(&minus, point)) / (2.0 * h);
            let tolerance = if matches!(parameter, Parameter::ComFromHindHip | Parameter::StiffnessRatio) {
                // Off centre the points are located on other branches of a
                // tree grown by homotopy: 1e-4 as well, of a larger rate.
                1e-4
            } else {
                2e-5
            };
            assert!(
                (exact - fd).abs() <= tolerance * exact.abs(),
                "{label}, {parameter:?}: exact {exact} vs central difference {fd}"
            );
        }
    }
}

#[test]
fn point_a_and_the_half_bounds_that_return_to_it_move_as_finite_differences_of_atlases_say() {
    // A (pronking into bounding) is not a leg swap's pitchfork: the
    // Jacobian in the bounding subspace gains a second null vector there.
    // The half-bound loops HE and FG of the reference model return into
    // bounding at A, so their lower ends are A and move with it.
    use gaitd_core::sensitivity::bifurcation_speed_derivative;
    let base = ModelParams::default();
    let reference = atlas(base);
    let a = reference.bifurcations.iter().find(|b| b.label == "A").unwrap().clone();
    let from = reference.branches[a.on_branch].subspace;
    for gait in [Gait::HE, Gait::FG] {
        let end = end_of(&reference, gait, true, |k| matches!(k, EndKind::BifurcationPoint(_)));
        assert_eq!(end.kind, EndKind::BifurcationPoint("A".into()), "{gait:?}");
        assert_eq!(end.speed, a.speed);
        // The branches end on A itself (atlas/ends.rs).
        assert_eq!(end.interval_speed, a.speed);
    }
    let speed_of_a = |atlas: &Atlas| atlas.bifurcations.iter().find(|b| b.label == "A").unwrap().speed;
    for parameter in [Parameter::SwingStiffness, Parameter::LegStiffness, Parameter::LegLength] {
        let exact = bifurcation_speed_derivative(&reference.model, from, a.into, &a.orbit, parameter).unwrap();
        let h = 1e-3 * parameter.get(&base);
        let plus = speed_of_a(&atlas(parameter.set(&base, parameter.get(&base) + h)));
        let minus = speed_of_a(&atlas(parameter.set(&base, parameter.get(&base) - h)));
        let fd = (plus - minus) / (2.0 * h);
        assert!(
            (exact - fd).abs() <= 1e-5 * exact.abs(),
            "A, {parameter:?}: exact {exact} vs central difference {fd}"
        );
        let he = end_of(&reference, Gait::HE, true, |k| {
            matches!(k, EndKind::BifurcationPoint(_))
        });
        assert_eq!(derivative(&he, parameter), exact);
    }
    // A pronking orbit does not pitch: J does not move A.
    let dj = bifurcation_speed_derivative(&reference.model, from, a.into, &a.orbit, Parameter::PitchInertia).unwrap();
    assert!(dj.abs() < 1e-8, "{dj}");
    // lb breaks pronking's symmetry: no derivative.
    assert_eq!(
        bifurcation_speed_derivative(&reference.model, from, a.into, &a.orbit, Parameter::ComFromHindHip),
        None
    );
}

#[test]
fn a_condition_s_margin_on_dual_numbers_is_assess_s_and_its_derivatives_are_central_differences() {
    // margin_of, the margin of a condition at its leg and event or time,
    // on f64 equals assess's worst case; on dual numbers its derivatives
    // in the orbit's numbers match central differences of it.
    use gaitd_core::orbit::admissible::{evaluate, margin_of, Condition};
    use gaitd_core::scalar::Dual;
    let reference = atlas(ModelParams::default());
    let solver = Dop853::default();
    let bounding = reference.branches.iter().find(|b| b.gait == Gait::BG).expect("BG");
    let gallop = reference.branches.iter().find(|b| b.gait == Gait::GG).expect("GG");
    let model = reference.model;
    for orbit in [
        &bounding.orbits[bounding.orbits.len() / 3].orbit,
        &gallop.orbits[gallop.orbits.len() / 2].orbit,
    ] {
        let (_, admissibility) = evaluate(&model, orbit.as_array()).unwrap();
        for condition in Condition::ALL {
            let check = admissibility.check(condition);
            let plain = margin_of(&model, &solver, orbit.as_array(), &check).unwrap().unwrap();
            assert!(
                (plain - check.margin).abs() <= 1e-8,
                "{condition:?}: {plain} vs assess {}",
                check.margin
            );
            // Derivatives: a lowest stance length or hip height is
            // differentiated at its fixed time, which must lie inside a
            // stance (at a touchdown the leg is at rest length, and its
            // length has one-sided derivatives in the event times there):
            // the leg's mid-stance.
            let check = match condition {
                Condition::CompressedStance | Condition::TorsoAboveGround => {
                    let leg = check.leg.unwrap().index();
                    let (td, lo) = orbit.stance_times(leg);
                    let period = orbit.period();
                    let mid = if td <= lo {
                        0.5 * (td + lo)
                    } else {
                        (0.5 * (td + lo + period)) % period
                    };
                    gaitd_core::orbit::Check { time: mid, ..check }
                }
                _ => check,
            };
            let plain = margin_of(&model, &solver, orbit.as_array(), &check).unwrap().unwrap();
            let seeded: [Dual<22>; 22] = std::array::from_fn(|i| Dual::variable(orbit.0[i], i));
            let exact = margin_of(&model, &solver, &seeded, &check).unwrap().unwrap();
            assert!(
                (exact.re - plain).abs() <= 1e-12,
                "{condition:?}: {} vs {plain}",
                exact.re
            );
            for i in 0..22 {
                let h = 1e-6;
                let at = |d: f64| {
                    let mut u = *orbit.as_array();
                    u[i] += d;
                    margin_of(&model, &solver, &u, &check).unwrap().unwrap()
                };
                let fd = (at(h) - at(-h)) / (2.0 * h);
                assert!(
                    (exact.eps[i] - fd).abs() <= 1e-5 * exact.eps.iter().fold(1.0_f64, |m, e| m.max(e.abs())),
                    "{condition:?}, number {i}: exact {} vs central difference {fd}",
                    exact.eps[i]
                );
            }
        }
    }
}

#[test]
fn admissibility_boundaries_that_end_bounding_off_centre_move_as_finite_differences_of_atlases_say() {
    // On lb = 0.4 BG starts where a front leg's stance reaches the apex
    // section (flight apex); on lb = 0.6 BE ends where a front touchdown
    // stops coming down. Both are located boundary orbits, differentiated
    // through their condition's margin.
    use gaitd_core::orbit::Condition;
    let targeted = |params: ModelParams, gait: Gait| {
        let options = AtlasOptions {
            scope: gaitd_core::scope_of(gait),
            ..AtlasOptions::default()
        };
        compute(&params.build().expect("valid"), &options, &Silent).expect("atlas")
    };
    let cases = [
        (0.4, Gait::BG, true, Condition::FlightApex),
        (0.6, Gait::BE, false, Condition::DownwardTouchdown),
    ];
    for (lb, gait, lower, condition) in cases {
        let base = ModelParams {
            com_from_hind_hip: lb,
            ..ModelParams::default()
        };
        let pick = move |a: &Atlas| {
            end_of(
                a,
                gait,
                lower,
                |k| matches!(k, EndKind::BranchEnd(gaitd_core::continuation::StopReason::Inadmissible(c)) if c.condition == condition),
            )
        };
        let end = pick(&targeted(base, gait));
        for parameter in [
            Parameter::PitchInertia,
            Parameter::SwingStiffness,
            Parameter::ComFromHindHip,
        ] {
            let exact = derivative(&end, parameter);
            let h = 1e-3 * parameter.get(&base);
            let v = |d: f64| pick(&targeted(parameter.set(&base, parameter.get(&base) + d), gait)).speed;
            let fd = (v(h) - v(-h)) / (2.0 * h);
            assert!(
                (exact - fd).abs() <= 1e-4 * exact.abs(),
                "lb = {lb} {gait:?} {condition:?}, {parameter:?}: exact {exact} vs central difference {fd}"
            );
        }
    }
}
