//! Two-parameter view: point A followed over the COM position lb.

use gaitd_core::atlas::{compute, AtlasOptions};
use gaitd_core::locus::{follow, LocusError, LocusRequest, Parameter};
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::Silent;
use gaitd_core::orbit::stride::{max_abs, residual};

#[test]
fn a_over_lb_is_a_continuous_curve_through_4_43_at_lb_0_5() {
    let model = Model::default();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    let request = LocusRequest {
        label: "A".into(),
        parameter: Parameter::ComFromHindHip,
        from: 0.45,
        to: 0.55,
        step: Some(0.005),
    };
    let loci = follow(&model, &atlas, &request, &Silent).unwrap();
    // A is followed as the two left/right pitchforks that meet there.
    assert_eq!(loci.len(), 2);
    for locus in &loci {
        let at_half = locus
            .points
            .iter()
            .find(|p| p.value == 0.5)
            .expect("the locus holds A itself");
        assert!((at_half.speed - 4.434).abs() < 5e-3, "A at speed {}", at_half.speed);
        for p in &locus.points {
            assert!((0.45..=0.55).contains(&p.value) && (0.0..=10.0).contains(&p.speed));
            let m = ModelParams {
                com_from_hind_hip: p.value,
                ..model.params
            }
            .build()
            .unwrap();
            assert!(
                max_abs(&residual(&m, p.orbit.as_array()).unwrap()) <= 1e-9,
                "not periodic at lb = {}",
                p.value
            );
            assert!((p.speed - p.orbit.speed()).abs() < 1e-12);
        }
        // Continuous along the curve: neighbouring points are close in lb,
        // in speed (steps switch from lb to speed where the slope passes
        // 0.05 / 0.005 per step) and as orbits.
        for w in locus.points.windows(2) {
            let (a, b) = (&w[0], &w[1]);
            assert!(
                (b.value - a.value).abs() <= 0.005 + 1e-12,
                "lb jumps from {} to {}",
                a.value,
                b.value
            );
            assert!(
                (b.speed - a.speed).abs() <= 0.15,
                "speed jumps from {} to {} at lb {}",
                a.speed,
                b.speed,
                a.value
            );
            let distance = (b.orbit.0 - a.orbit.0).norm();
            assert!(distance <= 0.5, "orbit jumps by {distance} at lb {}", a.value);
        }
        let lbs = locus.points.iter().map(|p| p.value);
        let (lo, hi) = (
            lbs.clone().fold(f64::INFINITY, f64::min),
            lbs.fold(f64::NEG_INFINITY, f64::max),
        );
        eprintln!(
            "{:?}: {} points over lb [{lo:.4}, {hi:.4}]; ends: {:?}",
            locus.breaking,
            locus.points.len(),
            locus.ends
        );
    }
    // Each pitchfork leaves A in two arms on one side of lb = 0.5 (the
    // front pair's below it, the hind pair's above): the curve covers the
    // interval from its lower end to past 0.54, where it turns back.
    let covers = |pred: &dyn Fn(f64) -> bool| loci.iter().any(|l| l.points.iter().any(|p| pred(p.value)));
    assert!(
        covers(&|v| v < 0.455) && covers(&|v| v > 0.54),
        "the curve does not reach lb 0.455 and 0.54"
    );
    // The front-pair pitchfork that leaves A towards larger lb turns back
    // and crosses lb = 0.5 again at E (BE into FE, 4.834 in the atlas).
    let e = atlas.bifurcations.iter().find(|b| b.label == "E").unwrap().speed;
    let crossings: Vec<f64> = loci
        .iter()
        .flat_map(|l| {
            l.points
                .windows(2)
                .filter(|w| (w[0].value - 0.5) * (w[1].value - 0.5) < 0.0)
                .map(|w| {
                    let t = (0.5 - w[0].value) / (w[1].value - w[0].value);
                    w[0].speed + t * (w[1].speed - w[0].speed)
                })
        })
        .collect();
    assert!(
        crossings.iter().any(|v| (v - e).abs() < 0.02),
        "crossings of lb = 0.5 at {crossings:?}, E at {e}"
    );
}

#[test]
fn bad_locus_requests_name_what_is_wrong() {
    let model = Model::default();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    let request = |label: &str, from: f64, to: f64| LocusRequest {
        label: label.into(),
        parameter: Parameter::ComFromHindHip,
        from,
        to,
        step: None,
    };
    match follow(&model, &atlas, &request("Q", 0.45, 0.55), &Silent) {
        Err(LocusError::UnknownLabel { available, .. }) => assert!(available.contains('A') && available.contains('G')),
        other => panic!("{other:?}"),
    }
    let e = follow(&model, &atlas, &request("A", 0.55, 0.6), &Silent).unwrap_err();
    assert!(
        e.to_string()
            .contains("must contain the model's com_from_hind_hip = 0.5"),
        "{e}"
    );
    let e = follow(&model, &atlas, &request("A", 0.4, 1.2), &Silent).unwrap_err();
    assert!(e.to_string().contains("com_from_hind_hip"), "{e}");
    let e = follow(&model, &atlas, &request("A", 0.5, f64::NAN), &Silent).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    assert!("q".parse::<Parameter>().unwrap_err().contains("com_from_hind_hip (lb)"));
    assert_eq!("lb".parse::<Parameter>().unwrap(), Parameter::ComFromHindHip);
}

#[test]
fn a_over_a_parameter_that_keeps_pronking_is_one_branch_point_of_pronking() {
    let model = Model::default();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    let request = LocusRequest {
        label: "A".into(),
        parameter: "ks".parse().unwrap(),
        from: 19.0,
        to: 21.0,
        step: Some(0.5),
    };
    let loci = follow(&model, &atlas, &request, &Silent).unwrap();
    assert_eq!(loci.len(), 1);
    let locus = &loci[0];
    assert_eq!(locus.breaking.from, gaitd_core::gait::Subspace::Pronking);
    let values: Vec<f64> = locus.points.iter().map(|p| p.value).collect();
    assert_eq!(
        (values.first().copied(), values.last().copied()),
        (Some(19.0), Some(21.0)),
        "{values:?}"
    );
    for w in locus.points.windows(2) {
        assert!(w[0].value < w[1].value && (w[1].speed - w[0].speed).abs() < 0.1);
    }
    for p in &locus.points {
        let m = ModelParams {
            swing_stiffness: p.value,
            ..model.params
        }
        .build()
        .unwrap();
        assert!(max_abs(&residual(&m, p.orbit.as_array()).unwrap()) <= 1e-9);
        // Still pronking: no pitch, all legs together.
        assert_eq!(gaitd_core::gait::classify(&p.orbit), gaitd_core::gait::Gait::PF);
    }
    // Stiffer swing springs move A to higher speed.
    assert!(locus.points.last().unwrap().speed > locus.points[0].speed);
}
