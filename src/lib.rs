//! gaitd: the service and the command line over the numerical core
//! ([`gaitd_core`], its own crate, which knows nothing of HTTP, SQL or
//! async). Layers, each importing only those below it:
//! - [`cli`]: the command line (`gaitd solve`, `atlas`, `serve`, ...);
//! - [`api`]: the HTTP service (axum), RFC 9457 problems, the accept loop;
//! - [`jobs`]: background computations, their progress and cancellation;
//! - [`store`]: the SQLite cache of models, atlases, orbits, jobs, loci;
//! - [`job`]: what a job is (its work, status, failure), shared by all.
//!
//! See ARCHITECTURE.md for the map.

pub mod api;
pub mod cli;
pub mod job;
pub mod jobs;
pub mod store;
