//! The HTTP service end to end: the application (`gaitd::api::App`) on a
//! fresh SQLite file (or, with `GAITD_TEST_DATABASE=postgres`, a fresh
//! PostgreSQL database: `harness::database`), called in-process through `Router::oneshot` or, for
//! what needs a socket, as a live server (`gaitd::api::run` on an
//! ephemeral port); see [`harness`]. One module per resource or concern
//! (`fast`: the trajectory cache and `Prefer: wait`).

mod harness;

mod connections;
mod designs;
mod fast;
mod formats;
mod gaits;
mod jobs;
mod loci;
mod maps;
mod models;
mod openapi;
mod orbits;
mod robots;
mod service;
mod sweeps;
mod validation;
