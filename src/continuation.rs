//! Pseudo-arclength continuation of a branch of orbits (Keller 1977;
//! Allgower & Georg, *Numerical Continuation Methods*, ch. 2), and the
//! observer trait through which progress, new orbits and bifurcations are
//! reported to whoever drives the computation (the CLI's progress bar, the
//! service's job progress).

use serde::{Deserialize, Serialize};

use crate::atlas::BranchOrbit;
use crate::integrate::Dop853;
use crate::model::Model;
use nalgebra::{DMatrix, DVector};

use crate::gait::Subspace;
use crate::orbit::jacobian::{linearize, Linearization};
use crate::orbit::layout::ORBIT_DIM;
use crate::orbit::stride::{max_abs, StrideError};
use crate::orbit::{Constraint, CorrectError, Corrector, OrbitVector};

/// Progress of a long computation.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Progress {
    /// Estimated fraction done, 0..=1.
    pub fraction: f64,
    /// What is being computed now (e.g. "branch 3 (HG)").
    pub current: String,
    /// Orbits computed so far.
    pub orbits: usize,
}

/// Receives progress from continuation and atlas building. All methods
/// have defaults; `cancelled` returning true stops the work.
pub trait Observer: Sync {
    fn progress(&self, _progress: &Progress) {}
    fn cancelled(&self) -> bool {
        false
    }
}

/// An observer that ignores everything.
pub struct Silent;
impl Observer for Silent {}

/// Why a branch ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind", content = "detail")]
pub enum StopReason {
    /// The apex speed left the window.
    SpeedLimit,
    /// The branch closed on itself.
    FoldBackToStart,
    /// A leg's stance crossed the apex section or the event pattern broke.
    EventOrderChanged(String),
    /// A stance leg became longer than its rest length.
    NonPhysical(String),
    /// The step size fell below the minimum.
    StepBelowMinimum(String),
    /// The branch returned into a more symmetric subspace (joined its
    /// parent gait).
    JoinedParent(String),
    /// The point budget of a branch was used up.
    MaxPoints,
    Cancelled,
}

/// Describes a converged orbit: speeds, gait, multipliers.
pub fn describe(model: &Model, orbit: &OrbitVector) -> Result<BranchOrbit, StrideError> {
    let lin = linearize(model, &Dop853::default(), &orbit.0)?;
    Ok(describe_with(orbit, &lin))
}

/// Like [`describe`], from a full linearization already at hand.
pub fn describe_with(orbit: &OrbitVector, lin: &Linearization) -> BranchOrbit {
    let floquet = crate::orbit::floquet::multipliers(&lin.jacobian);
    BranchOrbit {
        orbit: *orbit,
        speed: orbit.speed(),
        dphi: orbit.pitch_rate(),
        period: orbit.period(),
        mean_speed: lin.final_x / orbit.period(),
        gait: crate::gait::classify(orbit),
        multipliers: floquet.as_ref().map(|f| f.multipliers.clone()).unwrap_or_default(),
        stable: floquet.as_ref().map(|f| f.stable).unwrap_or(false),
        max_abs_residual: max_abs(lin.residual.as_slice()),
    }
}

/// Settings of a branch continuation.
#[derive(Clone, Debug)]
pub struct Settings {
    /// First step (Euclidean norm in the 22-number layout).
    pub initial_step: f64,
    pub min_step: f64,
    pub max_step: f64,
    /// Speed window; the branch stops when its apex speed leaves it.
    pub min_speed: f64,
    pub max_speed: f64,
    /// Most points on one branch.
    pub max_points: usize,
    /// Smallest cosine between consecutive tangents (larger turns are
    /// retried with a smaller step, to avoid jumping between branches).
    pub min_tangent_cosine: f64,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            initial_step: 0.05,
            min_step: 1e-4,
            max_step: 0.35,
            min_speed: 0.0,
            max_speed: 10.0,
            max_points: 1500,
            min_tangent_cosine: 0.95,
        }
    }
}

/// A converged point of a branch with its full Jacobian and unit tangent.
#[derive(Clone, Debug)]
pub struct Point {
    pub orbit: OrbitVector,
    pub linearization: Linearization,
    /// Unit tangent of the branch (22 numbers, inside the subspace),
    /// oriented in the direction of continuation.
    pub tangent: DVector<f64>,
}

/// A continued branch.
#[derive(Clone, Debug)]
pub struct Trace {
    pub subspace: Subspace,
    pub points: Vec<Point>,
    pub stop: StopReason,
}

/// Index of the smallest singular value (nalgebra does not sort them).
pub fn smallest(singular_values: &DVector<f64>) -> usize {
    singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(i, _)| i)
}

/// The unit tangent of the branch through a point: the null vector of
/// `J E`, oriented along `previous`.
pub fn tangent(jacobian: &DMatrix<f64>, basis: &DMatrix<f64>, previous: &DVector<f64>) -> DVector<f64> {
    let je = jacobian * basis;
    let svd = je.svd(false, true);
    let v_t = svd.v_t.expect("computed");
    let k = smallest(&svd.singular_values);
    let mut t = basis * v_t.row(k).transpose();
    t /= t.norm();
    if t.dot(previous) < 0.0 {
        t = -t;
    }
    t
}

/// A converged orbit as a branch point: full Jacobian and tangent.
pub fn point(
    model: &Model,
    subspace: Subspace,
    orbit: OrbitVector,
    previous: &DVector<f64>,
) -> Result<Point, StrideError> {
    let linearization = linearize(model, &Dop853::default(), &orbit.0)?;
    let tangent = tangent(&linearization.jacobian, &subspace.basis(), previous);
    Ok(Point {
        orbit,
        linearization,
        tangent,
    })
}

/// Distance of `u` from the linear subspace `s`.
pub fn distance_to(s: Subspace, u: &[f64; ORBIT_DIM]) -> f64 {
    let b = s.basis();
    let v = DVector::from_row_slice(u);
    (&v - &b * (b.transpose() * &v)).norm()
}

/// The proper symmetry subspaces inside `s` that a branch of `s` can run
/// into (and end at, having joined a more symmetric branch there).
pub fn smaller_subspaces(s: Subspace) -> &'static [Subspace] {
    match s {
        Subspace::Full => &[Subspace::FrontSync, Subspace::HindSync],
        Subspace::FrontSync | Subspace::HindSync => &[Subspace::Bounding],
        Subspace::Bounding => &[Subspace::Pronking],
        Subspace::Pronking | Subspace::Vertical => &[],
    }
}

/// Continues the branch through `start` inside `subspace`, first along
/// `direction`. Coming back into a more symmetric subspace (the one it grew
/// out of, `parent`, or another) ends the branch: it has joined a branch
/// there.
pub fn continue_branch(
    model: &Model,
    subspace: Subspace,
    start: OrbitVector,
    direction: &DVector<f64>,
    parent: Option<Subspace>,
    settings: &Settings,
    observer: &dyn Observer,
) -> Trace {
    let smaller = smaller_subspaces(subspace);
    let basis = subspace.basis();
    let corrector = Corrector::default().with_basis(Some(basis.clone()));
    let mut points = Vec::new();
    let first = match point(model, subspace, start, direction) {
        Ok(p) => p,
        Err(e) => {
            return Trace {
                subspace,
                points,
                stop: StopReason::StepBelowMinimum(e.to_string()),
            }
        }
    };
    points.push(first);
    let mut ds = settings.initial_step;
    let mut max_distance: Vec<f64> = smaller.iter().map(|&s| distance_to(s, &start.0)).collect();
    let stop = loop {
        if observer.cancelled() {
            break StopReason::Cancelled;
        }
        if points.len() >= settings.max_points {
            break StopReason::MaxPoints;
        }
        let last = points.last().expect("non-empty");
        let mut guess = last.orbit;
        for i in 0..ORBIT_DIM {
            guess.0[i] += ds * last.tangent[i];
        }
        let constraint = Constraint::Arclength {
            tangent: last.tangent.clone(),
            origin: last.orbit.0,
            step: ds,
        };
        let outcome = corrector.correct(model, &guess, &constraint).and_then(|c| {
            point(model, subspace, c.orbit, &last.tangent)
                .map(|p| (p, c.iterations))
                .map_err(CorrectError::from)
        });
        match outcome {
            Ok((p, iterations))
                if p.tangent.dot(&last.tangent) >= settings.min_tangent_cosine || ds <= settings.min_step * 1.01 =>
            {
                let speed = p.orbit.speed();
                let back_home = points.len() > 5 && {
                    let d: f64 = (0..ORBIT_DIM)
                        .map(|i| (p.orbit.0[i] - start.0[i]).powi(2))
                        .sum::<f64>()
                        .sqrt();
                    d < 0.5 * ds
                };
                let distances: Vec<f64> = smaller.iter().map(|&s| distance_to(s, &p.orbit.0)).collect();
                points.push(p);
                // A branch may start a little below the window (pronking
                // starts just behind the in-place hop).
                let below = speed < settings.min_speed && (speed < settings.min_speed - 0.05 || points.len() > 3);
                if speed > settings.max_speed || below {
                    break StopReason::SpeedLimit;
                }
                if back_home {
                    break StopReason::FoldBackToStart;
                }
                let joined = smaller
                    .iter()
                    .zip(distances.iter())
                    .zip(max_distance.iter_mut())
                    .find_map(|((s, &d), max)| {
                        *max = max.max(d);
                        // A branch returns to its parent subspace tangentially
                        // (the daughters of a pitchfork meet it like a
                        // parabola), so that needs to come close; another
                        // subspace it crosses transversally, where the distance
                        // falls linearly with arclength: within half a step
                        // means the crossing is on this step.
                        let near = if Some(*s) == parent {
                            0.02
                        } else {
                            0.02_f64.max(0.5 * ds)
                        };
                        (points.len() > 3 && d < 0.2 * *max && d < near).then_some(*s)
                    });
                if let Some(s) = joined {
                    break StopReason::JoinedParent(format!(
                        "returned into the {} subspace at speed {:.4}",
                        s.name(),
                        speed
                    ));
                }
                if iterations <= 3 {
                    ds = (ds * 1.5).min(settings.max_step);
                }
            }
            Ok(_) => {
                ds *= 0.5;
                if ds < settings.min_step {
                    break StopReason::StepBelowMinimum("the branch turned too sharply".into());
                }
            }
            Err(e) => {
                ds *= 0.5;
                if ds < settings.min_step {
                    break match e {
                        CorrectError::EventOrder(m) => StopReason::EventOrderChanged(m),
                        CorrectError::NonPhysical(m) => StopReason::NonPhysical(m),
                        other => StopReason::StepBelowMinimum(other.to_string()),
                    };
                }
            }
        }
    };
    Trace { subspace, points, stop }
}
