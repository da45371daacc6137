//! gaitd: the natural gaits of a spring-mass quadruped (Ding & Gan, RA-L
//! 2024) as periodic orbits of a hybrid system, found by continuation.
//!
//! The numerical core (`model`, `integrate`, `orbit`, ...) knows nothing of
//! HTTP, SQL or async; the command line lives in `cli`.

pub mod cli;
pub mod integrate;
pub mod model;
pub mod orbit;
pub mod scalar;
