//! The exact sensitivities of the ends of gaits' speed intervals
//! (`gaitd_core::sensitivity`, issue #16) against finite differences: of
//! the residual in each parameter, and of the located interval ends of
//! atlases computed on models a small step either side.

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

fn end_of(atlas: &Atlas, gait: Gait, lower: bool, kind: fn(&EndKind) -> bool) -> IntervalEnd {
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
