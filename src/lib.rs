//! gaitd: the natural gaits of a spring-mass quadruped (Ding & Gan, RA-L
//! 2024) as periodic orbits of a hybrid system, found by continuation.
//!
//! The numerical core knows nothing of HTTP, SQL or async:
//! - [`model`]: parameters, equations of motion, events, resets;
//! - [`scalar`]: `f64` and dual numbers for exact derivatives;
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
//! - [`robot`], [`trajectory`]: SI units and sampled reference trajectories.
//!
//! The command line is [`cli`].

// Tolerance tests are written `!(error <= tolerance)` on purpose: a NaN
// must fail them, which `error > tolerance` would let through.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod api;
pub mod atlas;
pub mod bifurcation;
pub mod cli;
pub mod continuation;
pub mod gait;
pub mod homotopy;
pub mod integrate;
pub mod jobs;
pub mod locus;
pub mod model;
pub mod orbit;
pub mod robot;
pub mod scalar;
pub mod seed;
pub mod store;
pub mod trajectory;
