//! The seed of every atlas: the family of in-place vertical hops and the
//! point where pronking leaves it (MODEL.md §4, "The seed").
//!
//! With every leg vertical (alpha = dalpha = 0), no pitching and dx = 0,
//! the model is a 1-D spring-mass hopper with the four legs in parallel
//! (stiffness `K = sum k_i`): from apex height `h`, flight to touchdown at
//! `y = l` lasts `sqrt(2 (h - l))`; the stance is a harmonic half-wave of
//! `y'' = K (l - y) - 1` about `y_e = l - 1/K` with frequency `sqrt(K)`.
//! That gives the whole orbit in closed form for every `h > l`. The hop
//! exists when the stance is torque-free: `lb k_hind = (1 - lb) k_front`.
//!
//! Forward pronking branches off where the Jacobian restricted to the
//! directions that break the fore-aft mirror symmetry within pronking
//! (dx, the common leg angle and its rate) becomes singular.

use std::ops::ControlFlow;

use nalgebra::DMatrix;

use crate::gait::Subspace;
use crate::integrate::Dop853;
use crate::model::Model;
use crate::orbit::jacobian::linearize_in;
use crate::orbit::layout::{self, OrbitVector, ORBIT_DIM};
use crate::orbit::stride::StrideError;

/// The vertical hop with apex height `h` (> l), in closed form.
pub fn vertical_hop(model: &Model, h: f64) -> OrbitVector {
    let l = model.params.leg_length;
    let k_total: f64 = model.stiffness.iter().sum();
    let omega = k_total.sqrt();
    let v_td = (2.0 * (h - l)).sqrt();
    let t_flight = v_td; // time from apex to touchdown under g = 1
                         // Stance: y - y_e = 1/K at touchdown with speed -v_td.
    let offset = 1.0 / k_total;
    let amplitude = (offset * offset + v_td * v_td / k_total).sqrt();
    let half_stance = (-offset / amplitude).acos() / omega;
    let t_stance = 2.0 * half_stance;
    let mut u = [0.0; ORBIT_DIM];
    u[layout::Y] = h;
    for leg in 0..4 {
        u[layout::touchdown(leg)] = t_flight;
        u[layout::liftoff(leg)] = t_flight + t_stance;
    }
    u[layout::PERIOD] = 2.0 * t_flight + t_stance;
    OrbitVector::from(u)
}

/// Whether the model has a torque-free vertical hop.
pub fn has_vertical_hop(model: &Model) -> bool {
    let lb = model.params.com_from_hind_hip;
    let (k_hind, k_front) = (model.stiffness[0], model.stiffness[1]);
    (lb * k_hind - (1.0 - lb) * k_front).abs() <= 1e-12 * (k_hind + k_front)
}

/// The test function on the vertical family: determinant of the residual
/// Jacobian restricted to the mirror-breaking directions within pronking.
fn mirror_test(model: &Model, solver: &Dop853, w: &DMatrix<f64>, h: f64) -> Option<f64> {
    let u = vertical_hop(model, h);
    let lin = linearize_in(model, solver, u.as_array(), w).ok()?;
    Some((w.transpose() * &lin.jacobian).determinant())
}

/// The branch point where forward pronking leaves the vertical family: the
/// hop there and the direction (in the 22-number layout, unit, dx > 0) of
/// the pronking branch.
#[derive(Clone, Debug)]
pub struct Seed {
    /// Apex height `h` of the hop at the branch point, in l0 (1.117 on the reference model,
    /// MODEL.md §4).
    pub apex_height: f64,
    /// The vertical hop at that height ([`vertical_hop`]), where pronking leaves the family.
    pub hop: OrbitVector,
    /// Unit direction of the pronking branch from the hop in the 22-number layout, with
    /// `dx > 0`.
    pub direction: nalgebra::DVector<f64>,
}

/// Why no seed was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SeedError {
    /// The model has no in-place vertical hop: its stance pitches
    /// (`lb k_hind != (1 - lb) k_front`).
    #[error(
        "the vertical hop needs a torque-free stance (lb k_hind = (1 - lb) k_front), but lb = {lb} and k_hind, k_front = {k_hind:.4}, {k_front:.4}"
    )]
    NoVerticalHop {
        /// `com_from_hind_hip`.
        lb: f64,
        /// Stiffness of a hind leg.
        k_hind: f64,
        /// Stiffness of a front leg.
        k_front: f64,
    },
    /// The test function could not be evaluated while a sign change was
    /// refined.
    #[error("stride failed while refining the seed")]
    RefineFailed,
    /// The stride at the branch point could not be linearized.
    #[error("{0}")]
    Linearize(StrideError),
    /// The singular value decomposition at the branch point failed.
    #[error("SVD failed")]
    Svd,
    /// No sign change of the test function on the scanned heights.
    #[error("no branch point of the vertical hop family for apex heights up to 2 l")]
    NoBranchPoint,
    /// The observer asked to stop ([`Observer::cancelled`](crate::Observer::cancelled)).
    #[error("cancelled")]
    Cancelled,
}

/// Finds the branch points above the rest height, scanning apex heights up
/// to `2 l` and refining each by bisection to 1e-12, lowest first.
pub fn find_seeds(model: &Model) -> Result<Vec<Seed>, SeedError> {
    find_seeds_with(model, &crate::observe::Silent)
}

/// [`find_seeds`], stopping with [`SeedError::Cancelled`] within one
/// evaluation of the test function once `observer.cancelled()` (each is
/// one stride Jacobian, bounded by the integrator's step limit).
pub fn find_seeds_with(model: &Model, observer: &dyn crate::observe::Observer) -> Result<Vec<Seed>, SeedError> {
    let mut seeds = Vec::new();
    scan(model, observer, &mut |seed| {
        seeds.push(seed);
        ControlFlow::Continue(())
    })?;
    if seeds.is_empty() {
        return Err(SeedError::NoBranchPoint);
    }
    Ok(seeds)
}

/// The lowest branch point that `accept` takes, found as
/// [`find_seeds_with`] finds them but without scanning the heights above it.
/// The atlas's root, the lowest time-reversible pronking seed, is the second
/// of the reference model's four, at 1.117 l: the scan stops at the 24th of
/// its 200 heights, after 16 ms where the whole scan took 66. `Ok(None)` if
/// branch points were found and `accept` took none of them.
pub fn find_seed_where(
    model: &Model,
    observer: &dyn crate::observe::Observer,
    mut accept: impl FnMut(&Seed) -> bool,
) -> Result<Option<Seed>, SeedError> {
    let mut found = None;
    let mut any = false;
    scan(model, observer, &mut |seed| {
        any = true;
        if accept(&seed) {
            found = Some(seed);
            ControlFlow::Break(())
        } else {
            ControlFlow::Continue(())
        }
    })?;
    if !any {
        return Err(SeedError::NoBranchPoint);
    }
    Ok(found)
}

/// Scans the apex heights upwards, handing each branch point to `on_seed`
/// as it is refined, until `on_seed` breaks or the heights end.
fn scan(
    model: &Model,
    observer: &dyn crate::observe::Observer,
    on_seed: &mut dyn FnMut(Seed) -> ControlFlow<()>,
) -> Result<(), SeedError> {
    if !has_vertical_hop(model) {
        return Err(SeedError::NoVerticalHop {
            lb: model.params.com_from_hind_hip,
            k_hind: model.stiffness[0],
            k_front: model.stiffness[1],
        });
    }
    let solver = Dop853::default();
    let w = Subspace::Vertical.breaking_directions(Subspace::Pronking);
    let l = model.params.leg_length;
    let steps = 200;
    let mut prev: Option<(f64, f64)> = None;
    for i in 1..=steps {
        if observer.cancelled() {
            return Err(SeedError::Cancelled);
        }
        let h = l * (1.0 + 1.0 * i as f64 / steps as f64);
        let Some(tau) = mirror_test(model, &solver, &w, h) else {
            continue;
        };
        if let Some((h0, tau0)) = prev {
            if tau0.signum() != tau.signum() {
                let test = |h| {
                    if observer.cancelled() {
                        return Err(SeedError::Cancelled);
                    }
                    mirror_test(model, &solver, &w, h).ok_or(SeedError::RefineFailed)
                };
                let apex_height = bisect(test, h0, h, tau0)?;
                let hop = vertical_hop(model, apex_height);
                let lin = linearize_in(model, &solver, hop.as_array(), &w).map_err(SeedError::Linearize)?;
                let block = w.transpose() * &lin.jacobian;
                let svd = block.svd(false, true);
                let v_t = svd.v_t.ok_or(SeedError::Svd)?;
                let k = crate::continuation::smallest(&svd.singular_values);
                let mut direction = &w * v_t.row(k).transpose();
                direction /= direction.norm();
                if direction[layout::DX] < 0.0 {
                    direction = -direction;
                }
                if on_seed(Seed {
                    apex_height,
                    hop,
                    direction,
                })
                .is_break()
                {
                    return Ok(());
                }
            }
        }
        prev = Some((h, tau));
    }
    Ok(())
}

/// Bisection on a sign change of `f` in `[a, b]` (60 halvings at most).
fn bisect<F: Fn(f64) -> Result<f64, SeedError>>(f: F, mut a: f64, mut b: f64, mut fa: f64) -> Result<f64, SeedError> {
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        let fm = f(m)?;
        if fm.signum() == fa.signum() {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
        if (b - a).abs() < 1e-13 {
            break;
        }
    }
    Ok(0.5 * (a + b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::orbit::stride::{max_abs, residual};

    #[test]
    fn closed_form_hop_is_periodic() {
        let model = Model::default();
        for h in [1.05, 1.117, 1.4] {
            let r = residual(&model, vertical_hop(&model, h).as_array()).unwrap();
            assert!(max_abs(&r) < 1e-10, "h = {h}: {:e}", max_abs(&r));
        }
    }

    #[test]
    fn the_first_accepted_seed_is_the_one_the_whole_scan_gives() {
        let model = Model::default();
        let all = find_seeds(&model).unwrap();
        assert!(all.len() >= 3, "{} seeds", all.len());
        let lowest = find_seed_where(&model, &crate::observe::Silent, |_| true)
            .unwrap()
            .unwrap();
        assert_eq!(lowest.apex_height, all[0].apex_height);
        // Taking the third: the two below it were handed over and refused.
        let mut offered = 0;
        let third = find_seed_where(&model, &crate::observe::Silent, |_| {
            offered += 1;
            offered == 3
        })
        .unwrap()
        .unwrap();
        assert_eq!(offered, 3);
        assert_eq!(third.apex_height, all[2].apex_height);
        assert_eq!(third.hop, all[2].hop);
        assert_eq!(third.direction, all[2].direction);
        let none = find_seed_where(&model, &crate::observe::Silent, |_| false).unwrap();
        assert!(none.is_none());
    }

    #[test]
    fn pronking_leaves_the_reference_hop_family_near_the_published_height() {
        let seeds = find_seeds(&Model::default()).unwrap();
        let seed = seeds
            .iter()
            .find(|s| (s.apex_height - 1.117).abs() < 2e-3)
            .expect("a seed near 1.117");
        // MODEL.md: y = 1.117, T = 1.564 on the reference model.
        assert!((seed.apex_height - 1.117).abs() < 2e-3, "{}", seed.apex_height);
        assert!((seed.hop.period() - 1.564).abs() < 2e-3);
        assert!(seed.direction[layout::DX] > 0.0);
    }
}
