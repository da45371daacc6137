//! The service's persistent store: content-addressed models, their
//! atlases (branches, orbits, bifurcations), the solved orbits that
//! answer gait requests, the loci that answer locus requests, the
//! designs and maps that answer design and map requests, and the job log
//! that lets an interrupted job be re-run after a restart.
//!
//! One store on either database ([`Database`]): an embedded SQLite file
//! (WAL mode, the default) or a PostgreSQL server that several replicas
//! share. Every query is written once, through sqlx's `Any` driver; what
//! differs between the two is in [`database`]. The schema is in
//! `migrations/sqlite` and `migrations/postgres` (the same tables in each
//! dialect) and applied at open. Orbit vectors are stored as
//! little-endian `f64` blobs so that a cached orbit reads back bit for
//! bit (a JSON text round trip is not guaranteed to). A locus is stored
//! as the JSON of the library's result, opaque to the store; its key is
//! the model and the normalised request ([`LocusSpec`]).

use std::collections::HashMap;
use std::path::Path;
use std::str::FromStr;
use std::sync::Once;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use sqlx::any::AnyPoolOptions;
use sqlx::{AnyPool, Executor};

use gaitd_core::atlas::{Atlas, Bifurcation, Branch, BranchOrbit};
use gaitd_core::continuation::StopReason;
use gaitd_core::gait::{Gait, Permutation, Subspace};
use gaitd_core::locus::Parameter;
use gaitd_core::model::ModelParams;
use gaitd_core::observe::Progress;

use crate::job::{DesignSpec, JobFailure, JobStatus, LocusSpec, Work};
use gaitd_core::orbit::layout::ORBIT_DIM;
use gaitd_core::orbit::OrbitVector;

mod atlases;
mod codec;
pub mod database;
mod designs;
mod jobs;
mod loci;
mod maps;
mod models;
mod orbits;
mod queue;
mod sweeps;

use database::Dialect;

pub use atlases::{BifurcationRow, BranchRow};
pub use codec::{canonical_params, model_id};
pub use database::Database;
pub use designs::DesignRow;
pub use jobs::JobRow;
pub use loci::{LocusRow, LocusSummary};
pub use maps::MapRow;
pub use models::{AtlasStatus, ModelRow, LEGACY_WINDOW};
pub use orbits::OrbitRow;
pub use queue::{AtlasLock, QueueCounts, Room};
pub use sweeps::{SweepJob, SweepPointRow, SweepRecordRow};

/// The version of the atlas algorithm whose atlases and solved orbits the
/// store serves. Bump it when a change makes stored atlases wrong or
/// incomplete: a model whose atlas has another version counts as having
/// none, and is recomputed on the next request. Version 1: admissible
/// gaits only (MODEL.md §2), every symmetry image, every orbit at a speed.
pub const ATLAS_VERSION: i64 = 1;

/// Connections of the pool on a SQLite file (one writer at a time in
/// any case).
const SQLITE_CONNECTIONS: u32 = 4;
/// Connections of the pool on a PostgreSQL server, per replica (opened
/// as needed). Each atlas computing holds one for its [`AtlasLock`]:
/// up to 16 workers (`--jobs`) and the background atlas, with 7 left for
/// the queries, so that a store of an atlas never waits for a
/// connection that only a computing atlas could give back.
const POSTGRES_CONNECTIONS: u32 = 24;
/// How long a query waits for a SQLite file another connection is
/// writing, in milliseconds.
const SQLITE_BUSY_TIMEOUT_MS: u32 = 10_000;

/// Why a store operation failed.
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    #[error("migration failed: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// A database path or URL that cannot be opened as given.
    #[error("{0}")]
    Location(String),
    /// A targeted atlas ([`gaitd_core::AtlasOptions::scope`]) offered as a
    /// model's atlas.
    #[error("a targeted atlas (scope {0:?}) is not stored as a model's atlas")]
    Targeted(gaitd_core::gait::Subspace),
    #[error("corrupt row in table {table}: {detail}")]
    Corrupt { table: &'static str, detail: String },
}

/// A handle on the database; cheap to clone.
#[derive(Clone, Debug)]
pub struct Store {
    pool: AnyPool,
    dialect: Dialect,
}

/// A table whose ids are public and never handed out twice.
#[derive(Clone, Copy, Debug)]
pub(super) enum IdSequence {
    Orbits,
    Branches,
}

/// The next id of `sequence`, never one handed out before (even if its
/// row was deleted since): the `id_sequences` table keeps the last one.
pub(super) async fn next_id(
    tx: &mut sqlx::Transaction<'_, sqlx::Any>,
    sequence: IdSequence,
) -> Result<i64, StoreError> {
    let name = match sequence {
        IdSequence::Orbits => "orbits",
        IdSequence::Branches => "branches",
    };
    Ok(
        sqlx::query_scalar("UPDATE id_sequences SET last = last + 1 WHERE name = $1 RETURNING last")
            .bind(name)
            .fetch_one(&mut **tx)
            .await?,
    )
}

impl Store {
    /// Opens (creating it if missing) the SQLite file at `path`, in WAL
    /// mode with foreign keys on, and applies the migrations.
    pub async fn open(path: &Path) -> Result<Self, StoreError> {
        Store::connect(&Database::Sqlite(path.to_path_buf())).await
    }

    /// Opens the store on `database` and applies its migrations: a SQLite
    /// file is created if missing (WAL mode, foreign keys on); a
    /// PostgreSQL database must exist, and its tables are made on first
    /// use. Several replicas may open one PostgreSQL database at once.
    pub async fn connect(database: &Database) -> Result<Self, StoreError> {
        static DRIVERS: Once = Once::new();
        DRIVERS.call_once(sqlx::any::install_default_drivers);
        let dialect = database.dialect();
        let url = database.url().map_err(StoreError::Location)?;
        let options = match dialect {
            Dialect::Sqlite => AnyPoolOptions::new()
                .max_connections(SQLITE_CONNECTIONS)
                .after_connect(|conn, _| {
                    Box::pin(async move {
                        conn.execute(
                            format!(
                                "PRAGMA journal_mode = WAL; PRAGMA synchronous = NORMAL; \
                                 PRAGMA foreign_keys = ON; PRAGMA busy_timeout = {SQLITE_BUSY_TIMEOUT_MS};"
                            )
                            .as_str(),
                        )
                        .await?;
                        Ok(())
                    })
                }),
            Dialect::Postgres => AnyPoolOptions::new().max_connections(POSTGRES_CONNECTIONS),
        };
        let pool = options.connect(&url).await?;
        match dialect {
            Dialect::Sqlite => sqlx::migrate!("./migrations/sqlite").run(&pool).await?,
            Dialect::Postgres => sqlx::migrate!("./migrations/postgres").run(&pool).await?,
        }
        Ok(Store { pool, dialect })
    }

    /// Which database the store is on.
    pub fn is_postgres(&self) -> bool {
        self.dialect == Dialect::Postgres
    }

    /// A trivial query: the database answers.
    pub async fn ping(&self) -> Result<(), StoreError> {
        sqlx::query("SELECT 1").execute(&self.pool).await?;
        Ok(())
    }

    /// Closes the pool (checkpointing a SQLite file's WAL).
    pub async fn close(&self) {
        self.pool.close().await;
    }

    /// Whether the database takes writes: one row of `health` rewritten.
    pub async fn check_writable(&self) -> Result<(), StoreError> {
        let now = self.dialect.now();
        sqlx::query(&format!(
            "INSERT INTO health (id, checked_at) VALUES (1, {now}) \
             ON CONFLICT (id) DO UPDATE SET checked_at = excluded.checked_at"
        ))
        .execute(&self.pool)
        .await?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::codec::*;
    use super::jobs::failure_from_json;

    /// A job's failure reads back as it was written, and so does the
    /// problem document rows written before failures were stored as such.
    #[test]
    fn job_failures_read_back_also_from_rendered_problems() {
        let absent = JobFailure::GaitAbsent {
            detail: "gait HG does not exist".into(),
            intervals: vec![(4.6, 6.2)],
            advice: None,
        };
        assert_eq!(failure_from_json(&to_json(&absent)).unwrap(), absent);
        let old = r#"{"type":"/problems/gait-absent","title":"Gait does not exist at this speed","status":422,"detail":"gait HG does not exist","field":"speed","intervals":[[4.6,6.2]]}"#;
        assert_eq!(failure_from_json(old).unwrap(), absent);
        let old = r#"{"type":"/problems/unknown-point","title":"t","status":422,"detail":"the atlas of model m has no bifurcation point labelled `Q`; it has A, B","labels":["A","B"]}"#;
        assert_eq!(
            failure_from_json(old).unwrap(),
            JobFailure::UnknownPoint {
                label: "Q".into(),
                labels: vec!["A".into(), "B".into()]
            }
        );
        let old = r#"{"type":"/problems/computation-failed","title":"t","status":422,"detail":"took too long"}"#;
        assert_eq!(
            failure_from_json(old).unwrap(),
            JobFailure::Failed {
                detail: "took too long".into()
            }
        );
        assert!(failure_from_json("{}").is_err());
    }

    use super::*;
    use sqlx::sqlite::{SqliteConnectOptions, SqlitePoolOptions};
    use sqlx::SqlitePool;
    use std::time::Duration;

    #[test]
    fn model_id_ignores_spelling_and_negative_zero() {
        let a = ModelParams::default();
        let b: ModelParams = serde_json::from_str(r#"{"ks": 20.000000000000000, "k": 1e1}"#).unwrap();
        assert_eq!(model_id(&a), model_id(&b));
        let zero = ModelParams {
            swing_stiffness: 0.0,
            ..ModelParams::default()
        };
        let negative_zero = ModelParams {
            swing_stiffness: -0.0,
            ..ModelParams::default()
        };
        assert_eq!(model_id(&zero), model_id(&negative_zero));
        assert_eq!(model_id(&a).len(), 16);
        let next = ModelParams {
            leg_stiffness: 10.000000000000002,
            ..ModelParams::default()
        };
        assert_ne!(model_id(&a), model_id(&next));
    }

    #[test]
    fn canonical_json_is_parseable_and_ordered() {
        let text = canonical_params(&ModelParams::default());
        assert!(text.starts_with("{\"leg_stiffness\":10.0,\"swing_stiffness\":20.0"));
        let back: ModelParams = serde_json::from_str(&text).unwrap();
        assert_eq!(back, ModelParams::default());
    }

    fn spec(step: f64) -> LocusSpec {
        LocusSpec {
            point: "A".into(),
            parameter: Parameter::ComFromHindHip,
            from: 0.49,
            to: 0.51,
            step,
        }
    }

    /// A pool on a new database at `path` made by the migrations whose
    /// names sort before `cutoff` only (copied into `dir`): the schema an
    /// older gaitd left, for testing the migrations after it.
    async fn migrated_before(path: &Path, dir: &Path, cutoff: &str) -> SqlitePool {
        std::fs::create_dir(dir).unwrap();
        let migrations = Path::new(env!("CARGO_MANIFEST_DIR")).join("migrations").join("sqlite");
        for entry in std::fs::read_dir(&migrations).unwrap() {
            let name = entry.unwrap().file_name();
            if name.to_string_lossy().as_ref() < cutoff {
                std::fs::copy(migrations.join(&name), dir.join(&name)).unwrap();
            }
        }
        let options = SqliteConnectOptions::new()
            .filename(path)
            .create_if_missing(true)
            .foreign_keys(true);
        let pool = SqlitePoolOptions::new()
            .max_connections(1)
            .connect_with(options)
            .await
            .unwrap();
        sqlx::migrate::Migrator::new(dir)
            .await
            .unwrap()
            .run(&pool)
            .await
            .unwrap();
        pool
    }

    /// A database made by the first schema, with a finished and an
    /// unfinished gait job, keeps both through the migration that gives
    /// jobs a kind, and then takes locus jobs and loci.
    #[tokio::test]
    async fn the_loci_migration_keeps_every_job() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.db");
        {
            let pool = migrated_before(&path, &dir.path().join("first"), "20261214000000").await;
            let params = ModelParams::default();
            sqlx::query("INSERT INTO models (id, params) VALUES (?, ?)")
                .bind(model_id(&params))
                .bind(canonical_params(&params))
                .execute(&pool)
                .await
                .unwrap();
            for (id, status) in [("done", "succeeded"), ("waiting", "queued")] {
                sqlx::query(
                    "INSERT INTO jobs (id, model_id, gait, speed, status, attempts) VALUES (?, ?, 'BG', 5.0, ?, 1)",
                )
                .bind(id)
                .bind(model_id(&params))
                .bind(status)
                .execute(&pool)
                .await
                .unwrap();
            }
            pool.close().await;
        }
        let store = Store::open(&path).await.unwrap();
        let done = store.job("done").await.unwrap().unwrap();
        assert_eq!(
            done.work,
            Work::Gait {
                gait: Gait::BG,
                speed: 5.0
            }
        );
        assert_eq!(
            (done.status, done.attempts, done.result),
            (JobStatus::Succeeded, 1, None)
        );
        let unfinished = store.unfinished_jobs().await.unwrap();
        assert_eq!(
            unfinished.iter().map(|j| j.id.as_str()).collect::<Vec<_>>(),
            ["waiting"]
        );

        let model = model_id(&ModelParams::default());
        let work = Work::Locus { locus: spec(0.005) };
        store.insert_job("locus", &ModelParams::default(), &work).await.unwrap();
        let id = store
            .insert_locus(&model, &spec(0.005), &serde_json::json!([{"label": "A"}]))
            .await
            .unwrap();
        store
            .update_job("locus", JobStatus::Succeeded, None, Some(id), None)
            .await
            .unwrap();
        let job = store.job("locus").await.unwrap().unwrap();
        assert_eq!((job.work, job.result), (work, Some(id)));
        store.close().await;
    }

    /// A database made by every migration before atlas jobs, with a gait
    /// job and a locus job, keeps both (every column) through the
    /// migration that rebuilds `jobs` for them, and then takes atlas jobs:
    /// stored, left unfinished, ended with no result.
    #[tokio::test]
    async fn the_atlas_jobs_migration_keeps_every_job() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.db");
        let model = model_id(&ModelParams::default());
        {
            let pool = migrated_before(&path, &dir.path().join("before"), "20261219000000").await;
            sqlx::query("INSERT INTO models (id, params) VALUES (?, ?)")
                .bind(&model)
                .bind(canonical_params(&ModelParams::default()))
                .execute(&pool)
                .await
                .unwrap();
            sqlx::query(
                "INSERT INTO jobs (id, model_id, kind, gait, speed, status, attempts, error) \
                 VALUES ('gait', ?, 'gait', 'BG', 5.0, 'failed', 2, '{\"failure\":\"internal\"}')",
            )
            .bind(&model)
            .execute(&pool)
            .await
            .unwrap();
            sqlx::query(
                "INSERT INTO jobs (id, model_id, kind, locus, status) VALUES ('locus', ?, 'locus', ?, 'queued')",
            )
            .bind(&model)
            .bind(to_json(&spec(0.005)))
            .execute(&pool)
            .await
            .unwrap();
            pool.close().await;
        }
        let store = Store::open(&path).await.unwrap();
        let gait = store.job("gait").await.unwrap().unwrap();
        assert_eq!(
            (gait.work, gait.status, gait.attempts, gait.error),
            (
                Work::Gait {
                    gait: Gait::BG,
                    speed: 5.0
                },
                JobStatus::Failed,
                2,
                Some(JobFailure::Internal)
            )
        );
        let locus = store.job("locus").await.unwrap().unwrap();
        assert_eq!(locus.work, Work::Locus { locus: spec(0.005) });

        store
            .insert_job("atlas", &ModelParams::default(), &Work::Atlas)
            .await
            .unwrap();
        let unfinished: Vec<(String, Work)> = store
            .unfinished_jobs()
            .await
            .unwrap()
            .into_iter()
            .map(|j| (j.id, j.work))
            .collect();
        assert_eq!(
            unfinished,
            [
                ("locus".to_string(), Work::Locus { locus: spec(0.005) }),
                ("atlas".to_string(), Work::Atlas)
            ]
        );
        store
            .update_job("atlas", JobStatus::Succeeded, None, Some(1), None)
            .await
            .unwrap();
        let atlas = store.job("atlas").await.unwrap().unwrap();
        assert_eq!(
            (atlas.work, atlas.status, atlas.result),
            (Work::Atlas, JobStatus::Succeeded, None)
        );
        store.close().await;
    }

    /// The designs migration keeps every job (a gait job and an atlas job
    /// written before it), then takes design jobs whose result is a
    /// cached design; a design is cached once per request, and a model
    /// with a design is not pruned as abandoned.
    #[tokio::test]
    async fn the_designs_migration_keeps_every_job_and_takes_design_jobs() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("old.db");
        let model = model_id(&ModelParams::default());
        {
            let pool = migrated_before(&path, &dir.path().join("before"), "20261220000000").await;
            sqlx::query("INSERT INTO models (id, params) VALUES (?, ?)")
                .bind(&model)
                .bind(canonical_params(&ModelParams::default()))
                .execute(&pool)
                .await
                .unwrap();
            sqlx::query(
                "INSERT INTO jobs (id, model_id, kind, gait, speed, status, attempts) \
                 VALUES ('gait', ?, 'gait', 'BG', 5.0, 'succeeded', 1)",
            )
            .bind(&model)
            .execute(&pool)
            .await
            .unwrap();
            sqlx::query("INSERT INTO jobs (id, model_id, kind, status) VALUES ('atlas', ?, 'atlas', 'queued')")
                .bind(&model)
                .execute(&pool)
                .await
                .unwrap();
            pool.close().await;
        }
        let store = Store::open(&path).await.unwrap();
        let gait = store.job("gait").await.unwrap().unwrap();
        assert_eq!(
            (gait.work, gait.status, gait.attempts),
            (
                Work::Gait {
                    gait: Gait::BG,
                    speed: 5.0
                },
                JobStatus::Succeeded,
                1
            )
        );
        assert_eq!(store.job("atlas").await.unwrap().unwrap().work, Work::Atlas);

        let mut free = serde_json::Map::new();
        free.insert("pitch_inertia".into(), serde_json::json!([0.5, 2.0]));
        let spec = DesignSpec {
            gait: Gait::BG,
            speed: 3.0,
            robot: None,
            free,
            min_margin: 0.0,
            covering: None,
            objective: gaitd_core::design::Objective::Nearest,
        };
        let work = Work::Design { design: spec.clone() };
        store
            .insert_job("design", &ModelParams::default(), &work)
            .await
            .unwrap();
        let first = store
            .insert_design(&model, &spec, &serde_json::json!({"outcome": "found"}))
            .await
            .unwrap();
        let again = store
            .insert_design(&model, &spec, &serde_json::json!({"outcome": "none"}))
            .await
            .unwrap();
        assert_eq!(first, again, "a cached design is never replaced");
        store
            .update_job("design", JobStatus::Succeeded, None, Some(first), None)
            .await
            .unwrap();
        let job = store.job("design").await.unwrap().unwrap();
        assert_eq!((job.work, job.result), (work, Some(first)));
        let row = store.design_by_id(first).await.unwrap().unwrap();
        assert_eq!((row.spec, row.report), (spec, serde_json::json!({"outcome": "found"})));
        assert_eq!(store.prune_abandoned_models(Duration::ZERO).await.unwrap(), 0);
        store.close().await;
    }

    /// A locus is cached once per request; a later insert for the same
    /// request keeps the first, another step is another locus.
    #[tokio::test]
    async fn a_cached_locus_is_never_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("t.db")).await.unwrap();
        let model = store.upsert_model(&ModelParams::default()).await.unwrap();
        let first = store
            .insert_locus(&model, &spec(0.005), &serde_json::json!(["first"]))
            .await
            .unwrap();
        let again = store
            .insert_locus(&model, &spec(0.005), &serde_json::json!(["second"]))
            .await
            .unwrap();
        assert_eq!(first, again);
        let row = store.locus(&model, &spec(0.005)).await.unwrap().unwrap();
        assert_eq!(row.loci, serde_json::json!(["first"]));
        assert_eq!(row.spec, spec(0.005));
        let other = store
            .insert_locus(&model, &spec(0.01), &serde_json::json!(["other"]))
            .await
            .unwrap();
        assert_ne!(other, first);
        let listed: Vec<i64> = store.loci(&model).await.unwrap().iter().map(|l| l.id).collect();
        assert_eq!(listed, [first, other]);
        assert!(store.locus_by_id("0000000000000000", first).await.unwrap().is_none());
        store.close().await;
    }

    /// A wider atlas replacing a model's atlas deletes its branches and
    /// orbits; their ids are never handed out again (a client may keep an
    /// orbit's trajectory under its URL), and the cached answer keeps its
    /// id and is linked to the new atlas's branch.
    #[tokio::test]
    async fn public_ids_are_never_handed_out_twice() {
        use gaitd_core::atlas::{compute, AtlasOptions};
        use gaitd_core::observe::Silent;

        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(&dir.path().join("t.db")).await.unwrap();
        let params = ModelParams::default();
        let model = store.upsert_model(&params).await.unwrap();
        let atlas = compute(&params.build().unwrap(), &AtlasOptions::default(), &Silent).unwrap();
        let ids = |table: &'static str| {
            let pool = store.pool.clone();
            async move {
                sqlx::query_scalar::<_, i64>(&format!("SELECT id FROM {table} ORDER BY id"))
                    .fetch_all(&pool)
                    .await
                    .unwrap()
            }
        };
        store.write_atlas(&model, &atlas, &[]).await.unwrap();
        let (orbits, branches) = (ids("orbits").await, ids("branches").await);
        assert!(orbits.len() > 100 && !branches.is_empty());
        // The same atlas again: every row is replaced, none keeps an id of
        // before (SQLite alone would start again after the largest id
        // left, here none).
        store.write_atlas(&model, &atlas, &[]).await.unwrap();
        let (new_orbits, new_branches) = (ids("orbits").await, ids("branches").await);
        assert_eq!(new_orbits.len(), orbits.len());
        assert!(new_orbits[0] > *orbits.last().unwrap(), "an orbit id came back");
        assert!(new_branches[0] > *branches.last().unwrap(), "a branch id came back");
        for &old in &orbits {
            assert!(store.orbit(old).await.unwrap().is_none(), "orbit {old} came back");
        }
        // A cached answer keeps its id through a new atlas and is linked
        // to its branch.
        let solution = atlas.solve(Gait::BG, 5.0).unwrap();
        let solved = store
            .insert_solved(&model, 5.0, &[(Some(solution.branch), solution.orbit.clone())])
            .await
            .unwrap()[0];
        store
            .write_atlas(&model, &atlas, &[(solved, solution.branch)])
            .await
            .unwrap();
        let answer = store.orbit(solved).await.unwrap().unwrap();
        assert_eq!(answer.orbit.orbit, solution.orbit.orbit);
        assert_eq!(
            answer.branch_id,
            store.branch_id(&model, solution.branch).await.unwrap()
        );
        assert!(answer.branch_id.is_some());
        store.close().await;
    }
}
