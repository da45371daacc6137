//! Two-parameter view: point A followed over the COM position lb.

use gaitd::atlas::{compute, AtlasOptions};
use gaitd::continuation::Silent;
use gaitd::locus::{follow, LocusError, LocusRequest, Parameter};
use gaitd::model::Model;
use gaitd::orbit::stride::{max_abs, residual};

#[test]
fn a_over_lb_is_a_continuous_curve_through_4_43_at_lb_0_5() {
    let model = Model::default();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    let request = LocusRequest { label: "A".into(), parameter: Parameter::ComFromHindHip, from: 0.45, to: 0.55, step: Some(0.005) };
    let loci = follow(&model, &atlas, &request, &Silent).unwrap();
    // A is followed as the two left/right pitchforks that meet there.
    assert_eq!(loci.len(), 2);
    let mut curve = Vec::new();
    for locus in &loci {
        let at_half = locus.points.iter().find(|p| p.value == 0.5).expect("the locus holds A itself");
        assert!((at_half.speed - 4.434).abs() < 5e-3, "A at speed {}", at_half.speed);
        for p in &locus.points {
            let m = gaitd::model::ModelParams { com_from_hind_hip: p.value, ..model.params }.build().unwrap();
            assert!(max_abs(&residual(&m, &p.orbit.0).unwrap()) <= 1e-9, "not periodic at lb = {}", p.value);
            assert!((p.speed - p.orbit.speed()).abs() < 1e-12);
        }
        assert!(locus.points.windows(2).all(|w| w[0].value <= w[1].value), "points in increasing lb");
        // Each side of lb = 0.5 is covered by one of the two.
        if locus.points.len() > 3 {
            curve.extend(locus.points.iter().filter(|p| p.value != 0.5).map(|p| (p.value, p.speed)));
        }
        eprintln!("{:?}: {} points over lb [{:.4}, {:.4}]; ends: {:?}", locus.breaking, locus.points.len(),
            locus.points.first().unwrap().value, locus.points.last().unwrap().value, locus.ends);
    }
    curve.push((0.5, loci[0].points.iter().find(|p| p.value == 0.5).unwrap().speed));
    curve.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (lo, hi) = (curve.first().unwrap().0, curve.last().unwrap().0);
    assert!(lo < 0.48 && hi > 0.52, "the curve covers only lb in [{lo}, {hi}]");
    // Continuous: no jump between neighbouring points (the speed goes
    // like the square root of |lb - 0.5| next to A, so steps there are
    // short).
    for w in curve.windows(2) {
        assert!((w[1].1 - w[0].1).abs() < 0.3, "jump from {:?} to {:?}", w[0], w[1]);
        assert!(w[1].0 - w[0].0 <= 0.005 + 1e-12);
    }
    eprintln!("A over lb: {curve:.4?}");
}

#[test]
fn bad_locus_requests_name_what_is_wrong() {
    let model = Model::default();
    let atlas = compute(&model, &AtlasOptions::default(), &Silent).unwrap();
    let request = |label: &str, from: f64, to: f64| LocusRequest { label: label.into(), parameter: Parameter::ComFromHindHip, from, to, step: None };
    match follow(&model, &atlas, &request("Q", 0.45, 0.55), &Silent) {
        Err(LocusError::UnknownLabel { available, .. }) => assert!(available.contains('A') && available.contains('G')),
        other => panic!("{other:?}"),
    }
    let e = follow(&model, &atlas, &request("A", 0.55, 0.6), &Silent).unwrap_err();
    assert!(e.to_string().contains("must contain the model's com_from_hind_hip = 0.5"), "{e}");
    let e = follow(&model, &atlas, &request("A", 0.4, 1.2), &Silent).unwrap_err();
    assert!(e.to_string().contains("com_from_hind_hip"), "{e}");
    let e = follow(&model, &atlas, &request("A", 0.5, f64::NAN), &Silent).unwrap_err();
    assert!(e.to_string().contains("finite"), "{e}");
    assert!("q".parse::<Parameter>().unwrap_err().contains("com_from_hind_hip (lb)"));
    assert_eq!("lb".parse::<Parameter>().unwrap(), Parameter::ComFromHindHip);
}
