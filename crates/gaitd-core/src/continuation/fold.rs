//! Speed folds of a continued branch: where the apex speed turns back
//! along the branch (the speed component of the tangent changes sign), the
//! orbit at the turning point itself, so that a gait's speed interval ends
//! at the fold and not at whichever sample happened to be nearest it.
//!
//! Between two points whose tangents have speed components of opposite
//! signs the branch is parameterised by `s`, the distance along their unit
//! chord `d`: the orbit with `d . (u - a) = s` (a pseudo-arclength
//! correction about `a` in the chord's direction, regular because both
//! tangents lean along the chord). Speed is smooth in `s` and has its
//! extremum inside: first where the cubic Hermite interpolant of speed
//! (the two points' speeds and tangents) turns, then by successive
//! parabolic interpolation on corrected orbits, one correction a step.
//! Where speed is so flat that the parabolas do not settle (their
//! vertices run off on rounding), the turn is the root of the tangent's
//! speed component, by regula falsi in `s` (a linearization a step).

use nalgebra::DVector;

use super::{
    correct_near, distance_to, hermite, lagrange_weights, passes, point, smaller_subspaces, Point, FOLD_TANGENT_SPEED,
    JOINED_WITHIN,
};
use crate::gait::{classify, Subspace};
use crate::model::Model;
use crate::observe::Observer;
use crate::orbit::layout::{DX, ORBIT_DIM};
use crate::orbit::{Constraint, Corrector, OrbitVector};

/// Half-width of the first parabola about the Hermite centre, as a
/// fraction of the chord length.
const FIRST_HALF_WIDTH: f64 = 0.1;

/// The turn is located when successive parabolic interpolation moves it
/// by less than this fraction of the chord (its speed is then off by v''
/// times the square of the next move, far below 1e-12; the fold referee
/// in the tests walks to each turn).
const SETTLED: f64 = 1e-6;

/// Speeds closer than this are one to rounding (apex speeds are at most
/// ~10 in sqrt(g l0)): a step that gains no more has settled.
const SPEED_ROUNDING: f64 = 1e-12;

/// Most parabola steps after the first.
const MAX_PARABOLA_STEPS: usize = 10;

/// Most regula falsi steps for the root of the tangent's speed component.
const MAX_ROOT_STEPS: usize = 40;

/// The least cosine between either point's tangent and the chord: below
/// it the branch is too curved between the two for the chord to
/// parameterise it.
const MIN_TANGENT_CHORD_COSINE: f64 = 0.5;

/// Inserts the located orbit at each speed fold between consecutive
/// points of a branch; a fold that is not located keeps no point between.
pub(super) fn insert_speed_folds(
    model: &Model,
    subspace: Subspace,
    corrector: &Corrector,
    points: &mut Vec<Point>,
    observer: &dyn Observer,
) {
    if points.len() < 2 {
        return;
    }
    let mut out: Vec<Point> = Vec::with_capacity(points.len() + 4);
    for p in points.drain(..) {
        if let Some(last) = out.last() {
            if last.tangent[DX] * p.tangent[DX] < 0.0 && !observer.cancelled() {
                if let Some(q) = locate_speed_fold(model, subspace, corrector, last, &p) {
                    out.push(q);
                }
            }
        }
        out.push(p);
    }
    *points = out;
}

/// The orbit between `a` and `b` (tangents with speed components of
/// opposite signs) where their branch's apex speed is extremal; `None` if
/// the chord does not parameterise the branch there, a correction lands far
/// from its predictor (another family), or the orbit found is not periodic
/// to the corrector's tolerance, not admissible when the corrector
/// requires it, not beyond both ends in speed, or of a more symmetric
/// gait than both ends (a junction with the parent, not a fold).
fn locate_speed_fold(model: &Model, subspace: Subspace, corrector: &Corrector, a: &Point, b: &Point) -> Option<Point> {
    let chord: [f64; ORBIT_DIM] = std::array::from_fn(|i| b.orbit.0[i] - a.orbit.0[i]);
    let length = chord.iter().map(|c| c * c).sum::<f64>().sqrt();
    if !(length > 0.0) {
        return None;
    }
    let d = DVector::from_fn(ORBIT_DIM, |i, _| chord[i] / length);
    let (ca, cb) = (a.tangent.dot(&d), b.tangent.dot(&d));
    if !(ca >= MIN_TANGENT_CHORD_COSINE && cb >= MIN_TANGENT_CHORD_COSINE) {
        return None;
    }
    // du/ds at both ends, and the cubic Hermite predictor in s.
    let (ma, mb) = (&a.tangent / ca, &b.tangent / cb);
    let predict = |s: f64| hermite(&a.orbit, ma.as_slice(), &b.orbit, mb.as_slice(), length, s / length);
    // The guess at `s`: the parabola in `s` through the three corrected
    // orbits nearest it once there are three (the Hermite predictor over
    // a long chord is off by ~1e-4, enough to land on a neighbouring curve
    // of orbits near the reference gallop loop's fastest GG orbit), the
    // Hermite predictor before.
    let guess_at = |s: f64, nodes: &[(f64, OrbitVector)]| -> OrbitVector {
        if nodes.len() < 3 {
            return predict(s);
        }
        let mut near: Vec<&(f64, OrbitVector)> = nodes.iter().collect();
        near.sort_by(|x, y| (x.0 - s).abs().total_cmp(&(y.0 - s).abs()));
        let w = lagrange_weights(&[near[0].0, near[1].0, near[2].0], s);
        OrbitVector::from(std::array::from_fn(|k| (0..3).map(|i| w[i] * near[i].1 .0[k]).sum()))
    };
    let correct = |s: f64, nodes: &[(f64, OrbitVector)]| -> Option<OrbitVector> {
        let constraint = Constraint::Arclength {
            tangent: d.clone(),
            origin: *a.orbit.as_array(),
            step: s,
        };
        correct_near(model, corrector, &guess_at(s, nodes), &constraint, 0.25 * length).map(|c| c.orbit)
    };
    // A daughter's speed is extremal where it returns into its parent (a
    // pitchfork's daughters are even in the symmetry they break); there
    // the chord's hyperplanes also cut the parent, and a correction may
    // land on either, so such a turn is not located here (the branch
    // ends at its parent, [`super::StopReason::JoinedParent`]). A branch
    // whose every orbit is within the classification's tolerance of a
    // smaller subspace (a daughter that never leaves its parent's side)
    // has its folds located as any other's.
    let ends = (classify(&a.orbit), classify(&b.orbit));
    let junction = |u: &OrbitVector| {
        let gait = classify(u);
        gait.subspace() != subspace && gait != ends.0 && gait != ends.1
    };
    // The first centre: where the Hermite cubic of speed has zero slope;
    // then successive parabolic interpolation (the vertex of the parabola
    // through the three orbits nearest the last vertex, one new
    // correction a step).
    let mut centre = hermite_extremum(a.orbit.speed(), ma[DX], b.orbit.speed(), mb[DX], length)?;
    let middle = correct(centre, &[])?;
    if junction(&middle) {
        return None;
    }
    let maximum = a.tangent[DX] > 0.0;
    // How much more extreme speed `v` is than `w` in the fold's direction.
    let beyond = |v: f64, w: f64| if maximum { v - w } else { w - v };
    let h = FIRST_HALF_WIDTH * length;
    let mut nodes = vec![(centre, middle)];
    // Successive parabolic interpolation, as long as it goes (`None` where
    // a correction fails, the vertex runs off, or it does not settle).
    let mut parabola = |nodes: &mut Vec<(f64, OrbitVector)>| -> Option<OrbitVector> {
        for s in [centre - h, centre + h] {
            let orbit = correct(s, &[])?;
            nodes.push((s, orbit));
        }
        for _ in 0..MAX_PARABOLA_STEPS {
            nodes.sort_by(|x, y| (x.0 - centre).abs().total_cmp(&(y.0 - centre).abs()));
            let spread = nodes[..3].iter().map(|n| (n.0 - centre).abs()).fold(0.0, f64::max);
            let vertex = parabola_vertex([
                (nodes[0].0, nodes[0].1.speed()),
                (nodes[1].0, nodes[1].1.speed()),
                (nodes[2].0, nodes[2].1.speed()),
            ])?;
            let shift = vertex - centre;
            if !(shift.abs() <= 2.0 * spread && vertex > 0.0 && vertex < length) {
                return None;
            }
            let best =
                nodes
                    .iter()
                    .map(|n| n.1.speed())
                    .fold(nodes[0].1.speed(), |x, y| if beyond(y, x) > 0.0 { y } else { x });
            centre = vertex;
            let orbit = correct(centre, nodes)?;
            nodes.push((centre, orbit));
            // Settled: moved by next to nothing, or gained no more than
            // rounding (a step may overshoot where the parabola through
            // wide nodes is off; the next one, through nearer nodes, is
            // better).
            let gain = beyond(orbit.speed(), best);
            if shift.abs() <= SETTLED * length || (0.0..=SPEED_ROUNDING).contains(&gain) {
                let extreme =
                    nodes
                        .iter()
                        .map(|n| n.1)
                        .fold(orbit, |x, y| if beyond(y.speed(), x.speed()) > 0.0 { y } else { x });
                return Some(extreme);
            }
        }
        None
    };
    let (fold, root) = match parabola(&mut nodes) {
        Some(fold) => (fold, None),
        // Where speed is too flat over the nodes for parabolas to settle
        // (their vertices are then rounding), the root of the tangent's
        // speed component, which crosses zero there with a slope. Not
        // where the branch returns into a smaller subspace: a daughter's
        // speed is even about its parent, and the root is the junction,
        // where the branch ends ([`JOINED_WITHIN`]).
        None => {
            let root = tangent_speed_root(model, subspace, a, b, length, &mut nodes, correct)?;
            let u = root.orbit.as_array();
            if smaller_subspaces(subspace)
                .iter()
                .any(|&s| distance_to(s, u) <= JOINED_WITHIN)
            {
                return None;
            }
            (root.orbit, Some(root))
        }
    };
    // A fold of neither end's gait would have two gait switches beside
    // it, not located (they are located before the folds).
    let gait = classify(&fold);
    if junction(&fold) || (gait != ends.0 && gait != ends.1) {
        return None;
    }
    let past_both = beyond(fold.speed(), a.orbit.speed()) >= 0.0 && beyond(fold.speed(), b.orbit.speed()) >= 0.0;
    if !past_both || !passes(model, corrector, &fold) {
        return None;
    }
    match root {
        Some(root) => Some(root),
        None => point(model, subspace, fold, &a.tangent).ok(),
    }
}

/// The orbit between `a` and `b` (at `0` and `length` along their chord)
/// where the speed component of the branch's tangent vanishes, by regula
/// falsi (Illinois) in the chord parameter, each trial a correction
/// guessed from the corrected `nodes` nearest it (which it adds to) and
/// its tangent; `None` if a correction fails or it does not converge.
fn tangent_speed_root(
    model: &Model,
    subspace: Subspace,
    a: &Point,
    b: &Point,
    length: f64,
    nodes: &mut Vec<(f64, OrbitVector)>,
    correct: impl Fn(f64, &[(f64, OrbitVector)]) -> Option<OrbitVector>,
) -> Option<Point> {
    let mut lo = (0.0, a.tangent[DX]);
    let mut hi = (length, b.tangent[DX]);
    let mut side = 0;
    for _ in 0..MAX_ROOT_STEPS {
        let secant = (lo.0 * hi.1 - hi.0 * lo.1) / (hi.1 - lo.1);
        let s = if secant.is_finite() && (secant - lo.0) * (secant - hi.0) < 0.0 {
            secant
        } else {
            0.5 * (lo.0 + hi.0)
        };
        let orbit = correct(s, nodes)?;
        nodes.push((s, orbit));
        let p = point(model, subspace, orbit, &a.tangent).ok()?;
        let g = p.tangent[DX];
        if g.abs() <= FOLD_TANGENT_SPEED || (hi.0 - lo.0).abs() <= SETTLED * length {
            return Some(p);
        }
        if (g >= 0.0) == (lo.1 >= 0.0) {
            lo = (s, g);
            if side == -1 {
                hi.1 *= 0.5;
            }
            side = -1;
        } else {
            hi = (s, g);
            if side == 1 {
                lo.1 *= 0.5;
            }
            side = 1;
        }
    }
    None
}

/// The abscissa of the vertex of the parabola through three points;
/// `None` if they are collinear (or not distinct).
fn parabola_vertex(p: [(f64, f64); 3]) -> Option<f64> {
    let [(x0, f0), (x1, f1), (x2, f2)] = p;
    let (d10, d12) = (x1 - x0, x1 - x2);
    let numerator = d10 * d10 * (f1 - f2) - d12 * d12 * (f1 - f0);
    let denominator = d10 * (f1 - f2) - d12 * (f1 - f0);
    let vertex = x1 - 0.5 * numerator / denominator;
    (denominator != 0.0 && vertex.is_finite()).then_some(vertex)
}

/// The `s` in `(0, length)` where the cubic Hermite interpolant with values
/// `va`, `vb` and slopes `sa`, `sb` at `0` and `length` has zero slope (the
/// root between the slopes of opposite signs).
fn hermite_extremum(va: f64, sa: f64, vb: f64, sb: f64, length: f64) -> Option<f64> {
    // In t = s / length the cubic's slope is the quadratic
    // p(t) = A t^2 + B t + C with p(0) = sa L, p(1) = sb L and the mean
    // slope over [0, 1] equal to vb - va.
    let (p0, p1, mean) = (sa * length, sb * length, vb - va);
    // p(t) = p0 + B t + A t^2: p(1) = p0 + B + A, integral = p0 + B/2 + A/3.
    let a = 3.0 * (p0 + p1) - 6.0 * mean;
    let b = p1 - p0 - a;
    let c = p0;
    // p changes sign on [0, 1]; bisection is immune to the cases where the
    // quadratic formula cancels (a ~ 0).
    if !(c * p1 < 0.0) {
        return None;
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        let pm = c + mid * (b + mid * a);
        if (pm < 0.0) == (c < 0.0) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi) * length)
}

#[cfg(test)]
mod tests {
    use super::hermite_extremum;

    #[test]
    fn the_hermite_extremum_of_a_parabola_is_its_vertex() {
        // v(s) = 1 - (s - 0.3)^2 on [0, 1]: slopes 0.6 and -1.4.
        let s = hermite_extremum(1.0 - 0.09, 0.6, 1.0 - 0.49, -1.4, 1.0).expect("inside");
        assert!((s - 0.3).abs() < 1e-12, "{s}");
        // Scaled to a chord of length 2: v(s) = 1 - (s - 0.6)^2.
        let s = hermite_extremum(1.0 - 0.36, 1.2, 1.0 - 1.96, -2.8, 2.0).expect("inside");
        assert!((s - 0.6).abs() < 1e-12, "{s}");
    }

    #[test]
    fn the_vertex_of_three_points_of_a_parabola_is_its_vertex() {
        let f = |x: f64| 2.0 - 3.0 * (x - 0.7) * (x - 0.7);
        let v = super::parabola_vertex([(0.1, f(0.1)), (1.3, f(1.3)), (0.9, f(0.9))]).expect("a parabola");
        assert!((v - 0.7).abs() < 1e-12, "{v}");
        assert!(super::parabola_vertex([(0.0, 1.0), (1.0, 2.0), (2.0, 3.0)]).is_none());
    }

    #[test]
    fn slopes_of_one_sign_have_no_extremum_between() {
        assert!(hermite_extremum(0.0, 1.0, 1.0, 0.5, 1.0).is_none());
    }
}
