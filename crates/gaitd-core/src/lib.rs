//! gaitd-core: the natural gaits of a spring-mass quadruped (Ding & Gan, RA-L
//! 2024) as periodic orbits of a hybrid system, found by continuation.
//!
//! The front door is [`solve`]: gait G at apex speed V on a model, with
//! one [`Error`]. The types most callers need are re-exported here; the
//! modules below hold the rest.
//!
//! The numerical core knows nothing of HTTP, SQL or async:
//! - [`observe`]: progress and cancellation of long computations;
//! - [`model`]: parameters, equations of motion, events, resets;
//! - [`scalar`]: `f64` and dual numbers for exact derivatives;
//! - [`step`]: the step-size controller and secant predictor of every
//!   path follower (continuation, homotopy, corrector, locus);
//! - [`integrate`]: the DOP853 integrator with dense output;
//! - [`orbit`]: the 22-number layout, stride map, residual, Jacobian,
//!   corrector, Floquet multipliers, and admissibility (whether a periodic
//!   orbit is a gait, MODEL.md §2);
//! - [`continuation`], [`bifurcation`], [`atlas`]: branches, branch points
//!   and the tree of gaits;
//! - [`gait`]: classification and symmetries;
//! - [`seed`], [`homotopy`]: where an atlas starts (the in-place hop, or
//!   orbits carried over from the fore-aft symmetric model);
//! - [`locus`]: a bifurcation point followed over a model parameter;
//! - [`sensitivity`]: how the ends of a gait's speed interval move with
//!   each model parameter (exact derivatives);
//! - [`design`]: the model nearest to the user's on which a gait exists
//!   at a speed, changing only the parameters set free;
//! - [`map`]: where each gait exists over one or two model parameters (a
//!   sampled grid with each gait's exact speed intervals at every sample);
//! - [`sweep`]: the atlases of many models (a grid over any parameters or
//!   a list of points) as one table of gaits, stability and bifurcations;
//! - [`robot`], [`trajectory`]: SI units and sampled reference trajectories;
//! - [`joints`]: a SLIP leg as the hip and knee of a two-link leg, with a
//!   swing-foot clearance profile.

#![warn(missing_docs)]
pub mod atlas;
pub mod bifurcation;
pub mod continuation;
pub mod design;
mod front;
pub mod gait;
pub mod homotopy;
pub mod integrate;
pub mod joints;
pub mod locus;
pub mod map;
pub mod model;
pub mod observe;
pub mod orbit;
pub mod robot;
pub mod scalar;
pub mod seed;
pub mod sensitivity;
pub mod step;
pub mod sweep;
pub mod trajectory;

pub use atlas::{Atlas, AtlasError, AtlasOptions, BranchOrbit, Solution, SolveError, WindowError};
pub use front::{scope_of, solve, speed_window, Error};
pub use gait::Gait;
pub use model::{Model, ModelParams, ParameterError};
pub use observe::{Observer, Progress, Silent, Stage};
pub use orbit::OrbitVector;
pub use robot::{Robot, Scaling};
