//! The command line's cache: the service's SQLite store
//! ([`crate::store`]) in one file, by default [`CACHE_FILE`] under the
//! user's cache directory, so that `gaitd solve` and `gaitd trajectory`
//! answer a request they answered before without computing, and answer
//! any gait at any speed from an atlas `gaitd atlas` computed.
//!
//! `--db PATH` picks another file (a service's `gaitd.db` works: it is the
//! same schema); `--no-cache` neither reads nor writes one. Where the
//! default file cannot be opened (no home directory, a read-only one) the
//! command says so on stderr and computes without it; a `--db` that
//! cannot be opened is an error.

use std::future::Future;
use std::path::{Path, PathBuf};

use gaitd_core::atlas::{Atlas, BranchOrbit};
use gaitd_core::gait::Gait;
use gaitd_core::model::ModelParams;

use super::CliError;
use crate::store::Store;

/// The cache file, relative to the user's cache directory
/// (`$XDG_CACHE_HOME` or `~/.cache` on Linux, `~/Library/Caches` on
/// macOS, `%LOCALAPPDATA%` on Windows).
pub const CACHE_FILE: &str = "gaitd/cli.db";

/// The cache options every computing command takes.
#[derive(Debug, Clone, clap::Args)]
pub struct CacheArgs {
    /// The cache: an SQLite file in the service's format, created if
    /// missing [default: gaitd/cli.db under the user's cache directory,
    /// e.g. ~/.cache/gaitd/cli.db].
    #[arg(long, value_name = "PATH", env = "GAITD_CLI_DB", conflicts_with = "no_cache")]
    pub db: Option<PathBuf>,
    /// Neither read nor write the cache: compute everything.
    #[arg(long)]
    pub no_cache: bool,
}

/// The default cache file, if the platform has a user cache directory.
pub fn default_path() -> Option<PathBuf> {
    dirs::cache_dir().map(|dir| dir.join(CACHE_FILE))
}

/// An open cache: the store and the runtime its queries run on (the
/// command line is synchronous; sqlx is not).
pub struct Cache {
    runtime: tokio::runtime::Runtime,
    store: Store,
    path: PathBuf,
}

/// Where an answer came from, as the commands report it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The cached answer to the same request: nothing computed.
    CachedAnswer,
    /// Solved on the model's cached atlas: one correction per orbit.
    CachedAtlas,
    /// The atlas was computed.
    Computed,
}

impl Cache {
    /// The cache `args` ask for: `None` with `--no-cache`, or when the
    /// default file cannot be opened (said on stderr).
    pub fn open(args: &CacheArgs) -> Result<Option<Cache>, CliError> {
        if args.no_cache {
            return Ok(None);
        }
        let (path, explicit) = match &args.db {
            Some(path) => (path.clone(), true),
            None => match default_path() {
                Some(path) => (path, false),
                None => {
                    eprintln!("warning: no user cache directory: computing without a cache (--db PATH keeps one)");
                    return Ok(None);
                }
            },
        };
        match Self::open_at(&path) {
            Ok(cache) => Ok(Some(cache)),
            Err(e) if explicit => Err(CliError::Input(format!("--db {}: {e}", path.display()))),
            Err(e) => {
                eprintln!(
                    "warning: cannot open the cache {}: {e}; computing without it (--db PATH picks another file)",
                    path.display()
                );
                Ok(None)
            }
        }
    }

    fn open_at(path: &Path) -> Result<Cache, String> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        }
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(|e| format!("cannot start the runtime of the cache: {e}"))?;
        let store = runtime.block_on(Store::open(path)).map_err(|e| e.to_string())?;
        Ok(Cache {
            runtime,
            store,
            path: path.to_path_buf(),
        })
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    fn run<F: Future<Output = Result<T, crate::store::StoreError>>, T>(&self, query: F) -> Result<T, CliError> {
        self.runtime
            .block_on(query)
            .map_err(|e| CliError::Compute(format!("cache {}: {e}", self.path.display())))
    }

    /// The model's id, its row made if missing.
    pub fn model(&self, params: &ModelParams) -> Result<String, CliError> {
        self.run(self.store.upsert_model(params))
    }

    /// The cached answer to "gait at speed": its orbits in rank order
    /// with their ids (empty when never answered).
    pub fn answer(&self, model_id: &str, gait: Gait, speed: f64) -> Result<Vec<(i64, BranchOrbit)>, CliError> {
        let rows = self.run(self.store.solved_orbits(model_id, gait, speed))?;
        Ok(rows.into_iter().map(|row| (row.id, row.orbit)).collect())
    }

    /// Caches an answer (each orbit with the index of the cached atlas's
    /// branch it was solved on, if it was); the ids of its rows.
    pub fn keep_answer(
        &self,
        model_id: &str,
        speed: f64,
        orbits: &[(Option<usize>, BranchOrbit)],
    ) -> Result<Vec<i64>, CliError> {
        self.run(self.store.insert_solved(model_id, speed, orbits))
    }

    /// The model's cached whole atlas, if any.
    pub fn atlas(&self, model_id: &str) -> Result<Option<Atlas>, CliError> {
        self.run(self.store.load_atlas(model_id))
    }

    /// Caches a whole atlas as the model's (cached answers keep their
    /// rows).
    pub fn keep_atlas(&self, model_id: &str, atlas: &Atlas) -> Result<(), CliError> {
        self.run(self.store.write_atlas(model_id, atlas, &[]))
    }
}
