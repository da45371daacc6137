//! The HTTP service: `gaitd serve`. JSON over HTTP (axum), the store
//! ([`crate::store`]) and the job runner ([`crate::jobs`]) behind it.
//!
//! One module per resource, each with its own routes; [`routes`] merges
//! them and [`router`] adds the tower layers once (trace, panic catcher,
//! problem+json for every error, timeout, body limit, request metrics).
//! [`App`] is the service without its listener (store, job runner,
//! router): [`run`] serves it on a socket, the tests also call it
//! in-process. The route table that [`routes`] builds is the single list of what the
//! server serves; a test compares it with `openapi.yaml`, which describes
//! each route, its parameters, schemas and problems:
//!
//! ```text
//! GET    /healthz, /readyz, /metrics, /openapi.yaml
//! POST   /v1/gaits                      200 cached orbit | 202 job | 422 absent
//!                                       (model in its units, or a robot in SI)
//! GET    /v1/jobs/{id}                  POST /v1/jobs/{id}/cancel
//! POST   /v1/models                     200 model, atlas stored | 202 atlas job
//! GET    /v1/models/{model_id}          .../branches, .../bifurcations
//! POST   /v1/models/{model_id}/loci     200 cached locus | 202 job | 422 unknown point
//! GET    /v1/models/{model_id}/loci     .../loci/{locus_id}
//! GET    /v1/branches/{id}
//! GET    /v1/orbits/{id}                .../trajectory (json | csv, SI scaling)
//! POST   /v1/residual
//! ```

pub mod error;
mod extract;

mod branches;
mod designs;
mod gaits;
mod health;
mod jobs;
mod loci;
mod maps;
mod models;
mod orbits;
mod prefer;
mod residual;
mod serve;
mod sweeps;
pub mod trajectory_cache;
pub mod trajectory_formats;
pub mod trajectory_render;
mod viewer;

pub use orbits::MAX_SERVED_SAMPLES;

use std::future::Future;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::{Duration, Instant};

use anyhow::Context as _;
use axum::extract::{MatchedPath, Request};
use axum::handler::Handler;
use axum::http::{Method, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{on, MethodFilter};
use axum::Router;
use metrics_exporter_prometheus::{Matcher, PrometheusBuilder, PrometheusHandle};
use tokio::net::TcpListener;
use tokio::sync::Semaphore;
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::limit::RequestBodyLimitLayer;
use tower_http::timeout::TimeoutLayer;
use tower_http::trace::{DefaultMakeSpan, DefaultOnResponse, TraceLayer};
use tracing::Level;

use crate::jobs::{metric, replica_name, CoreEngine, Engine, Jobs, JobsConfig, SharedQueue, DEFAULT_POLL};
use crate::store::{Database, Store};
use gaitd_core::atlas::AtlasOptions;

/// The database of `gaitd serve` when none is named: a SQLite file in the
/// working directory.
pub const DEFAULT_DATABASE: &str = "gaitd.db";

/// Settings of `gaitd serve`; each can also be set from the environment.
#[derive(Clone, Debug, clap::Args)]
pub struct ServeConfig {
    /// Address and port to listen on.
    #[arg(long, env = "GAITD_ADDR", default_value = "127.0.0.1:8080")]
    pub addr: SocketAddr,
    /// The database: a SQLite file (a path or `sqlite://PATH`, created
    /// with its schema on first start), or a PostgreSQL database that
    /// several replicas may share (`postgres://user@host:port/db`, its
    /// tables made on first start). Unset: `DATABASE_URL` if set, else
    /// `gaitd.db`.
    #[arg(long, env = "GAITD_DB")]
    pub db: Option<Database>,
    /// On PostgreSQL, where replicas share one job queue: this replica's
    /// name in it (unique among them) [default: host name, process id and
    /// a random suffix].
    #[arg(long, env = "GAITD_REPLICA_ID")]
    pub replica_id: Option<String>,
    /// On PostgreSQL: seconds a replica's claim on a job holds without
    /// renewal (renewed every third of it). A replica that dies loses its
    /// jobs to the others this long after its last renewal.
    #[arg(long, env = "GAITD_LEASE_SECS", default_value_t = crate::jobs::DEFAULT_LEASE.as_secs(),
          value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub lease_secs: u64,
    /// How many jobs compute at the same time (an atlas uses every core);
    /// a design or map computes beside them, one at a time.
    #[arg(long, env = "GAITD_JOBS", default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=16))]
    pub jobs: u16,
    /// Longest time one request may take, in seconds (jobs run longer, in
    /// the background).
    #[arg(long, env = "GAITD_REQUEST_TIMEOUT", default_value_t = 30, value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub request_timeout_secs: u64,
    /// Largest accepted request body, in bytes.
    #[arg(long, env = "GAITD_BODY_LIMIT", default_value_t = 64 * 1024)]
    pub body_limit: usize,
    /// Longest time one job may compute, in seconds; then it is stopped
    /// and failed.
    #[arg(long, env = "GAITD_JOB_TIMEOUT", default_value_t = 1800, value_parser = clap::value_parser!(u64).range(1..))]
    pub job_timeout_secs: u64,
    /// The least top apex speed of every atlas (a locus's atlas covers
    /// up to it); a gait at speed V gets an atlas to at least
    /// `gaitd_core::speed_window(V)` as well, as on the command line.
    #[arg(long, env = "GAITD_ATLAS_MAX_SPEED", default_value_t = gaitd_core::atlas::DEFAULT_MAX_SPEED)]
    pub atlas_max_speed: f64,
    /// Most jobs queued or running at once; a request for new work past
    /// it is refused with 503 and `Retry-After`.
    #[arg(long, env = "GAITD_MAX_PENDING_JOBS", default_value_t = crate::jobs::DEFAULT_MAX_PENDING as u32,
          value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub max_pending_jobs: u32,
    /// Bearer token that requests which change state (POST) must carry
    /// (`Authorization: Bearer TOKEN`); reads stay open. Unset: no
    /// authentication (then listen on loopback only).
    #[arg(long, env = "GAITD_API_TOKEN", hide_env_values = true)]
    pub api_token: Option<String>,
    /// Longest a client may take to send a request's head, in seconds;
    /// then the connection is closed.
    #[arg(long, env = "GAITD_HEADER_TIMEOUT", default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..=600))]
    pub header_read_timeout_secs: u64,
    /// Most connections open at once; more wait in the listen backlog.
    #[arg(long, env = "GAITD_MAX_CONNECTIONS", default_value_t = 512, value_parser = clap::value_parser!(u32).range(1..=65_536))]
    pub max_connections: u32,
    /// Hours an ended job stays readable when its model never got an
    /// atlas (a job cancelled early); then the job and the model row are
    /// deleted. 0: at the next job that ends without a result.
    #[arg(long, env = "GAITD_JOB_RETENTION_HOURS", default_value_t = (crate::jobs::DEFAULT_RETENTION.as_secs() / 3600) as u32,
          value_parser = clap::value_parser!(u32).range(0..=87_600))]
    pub job_retention_hours: u32,
    /// POSTs one client (by IP address) may make per minute; past it, 429
    /// with `Retry-After`. 0: no limit. Behind a reverse proxy every
    /// client has the proxy's address: limit there instead.
    #[arg(long, env = "GAITD_POSTS_PER_MINUTE", default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1_000_000))]
    pub posts_per_minute: u32,
    /// Memory for rendered trajectories kept to answer again (MiB); the
    /// least recently used go first. 0: none kept.
    #[arg(long, env = "GAITD_TRAJECTORY_CACHE_MB", default_value_t = trajectory_cache::DEFAULT_TRAJECTORY_CACHE_MB,
          value_parser = clap::value_parser!(u32).range(0..=1_048_576))]
    pub trajectory_cache_mb: u32,
}

impl ServeConfig {
    /// The defaults, listening on `addr` with the database `db` (a
    /// SQLite path, or a [`Database`]).
    pub fn new(addr: SocketAddr, db: impl Into<Database>) -> Self {
        ServeConfig {
            addr,
            db: Some(db.into()),
            replica_id: None,
            lease_secs: crate::jobs::DEFAULT_LEASE.as_secs(),
            jobs: 1,
            request_timeout_secs: 30,
            body_limit: 64 * 1024,
            job_timeout_secs: 1800,
            atlas_max_speed: gaitd_core::atlas::DEFAULT_MAX_SPEED,
            max_pending_jobs: crate::jobs::DEFAULT_MAX_PENDING as u32,
            api_token: None,
            header_read_timeout_secs: 10,
            max_connections: 512,
            job_retention_hours: (crate::jobs::DEFAULT_RETENTION.as_secs() / 3600) as u32,
            posts_per_minute: 0,
            trajectory_cache_mb: trajectory_cache::DEFAULT_TRAJECTORY_CACHE_MB,
        }
    }

    /// The atlas settings of the numerical core for this service.
    /// The database to open: `--db` (or `GAITD_DB`), else `DATABASE_URL`,
    /// else the SQLite file `gaitd.db`.
    pub fn database(&self) -> Database {
        self.db.clone().unwrap_or_else(|| {
            Database::parse(&std::env::var("DATABASE_URL").unwrap_or_else(|_| DEFAULT_DATABASE.to_string()))
        })
    }

    pub fn atlas_options(&self) -> anyhow::Result<AtlasOptions> {
        let options = AtlasOptions {
            max_speed: self.atlas_max_speed,
            ..AtlasOptions::default()
        };
        options
            .validate()
            .map_err(|e| anyhow::anyhow!("--atlas-max-speed: {e}"))?;
        Ok(options)
    }
}

/// What every handler can reach.
#[derive(Clone)]
pub struct AppState {
    pub store: Store,
    pub jobs: Jobs,
    pub metrics: PrometheusHandle,
    /// Bounds the blocking threads that direct evaluations (residuals,
    /// trajectories, orbit details) occupy at once.
    pub evaluations: Arc<Semaphore>,
    /// Rendered trajectories ([`trajectory_cache`]).
    pub trajectories: Arc<trajectory_cache::TrajectoryCache>,
    /// The ends of the gaits' intervals of the most recently shown
    /// models, with their sensitivities (`GET /v1/models/{id}`), by model.
    pub interval_ends: Arc<std::sync::Mutex<lru::LruCache<String, Arc<Vec<gaitd_core::sensitivity::IntervalEnd>>>>>,
}

/// How many models' interval ends [`AppState::interval_ends`] keeps.
pub const INTERVAL_ENDS_CACHE: usize = 64;

impl AppState {
    pub fn new(store: Store, jobs: Jobs) -> Self {
        AppState {
            store,
            jobs,
            metrics: metrics_handle(),
            evaluations: Arc::new(Semaphore::new(4)),
            trajectories: Arc::new(trajectory_cache::TrajectoryCache::with_megabytes(
                trajectory_cache::DEFAULT_TRAJECTORY_CACHE_MB,
            )),
            interval_ends: Arc::new(std::sync::Mutex::new(lru::LruCache::new(
                std::num::NonZeroUsize::new(INTERVAL_ENDS_CACHE).unwrap_or(std::num::NonZeroUsize::MIN),
            ))),
        }
    }

    /// This state with a trajectory cache of `megabytes` MiB.
    pub fn with_trajectory_cache_mb(mut self, megabytes: u32) -> Self {
        self.trajectories = Arc::new(trajectory_cache::TrajectoryCache::with_megabytes(megabytes));
        self
    }

    /// Runs a CPU-bound evaluation on the blocking pool, a few at a time.
    /// An evaluation is one stride (bounded by the integrator's step
    /// limit per piece, milliseconds at worst). A request that times out
    /// while it waits for a slot never starts its evaluation; one that
    /// times out after its evaluation was handed to the pool but before
    /// it began is skipped there. Once begun, the evaluation keeps its
    /// slot until it ends, so timed-out requests cannot pile up threads.
    pub async fn evaluate<T: Send + 'static>(
        &self,
        f: impl FnOnce() -> T + Send + 'static,
    ) -> Result<T, error::ApiError> {
        /// Marks the request abandoned when its future is dropped (the
        /// request timeout, or the client went away).
        struct Abandon(Arc<AtomicBool>);
        impl Drop for Abandon {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Relaxed);
            }
        }
        let permit = self
            .evaluations
            .clone()
            .acquire_owned()
            .await
            .map_err(|e| anyhow::anyhow!(e))?;
        let abandoned = Arc::new(AtomicBool::new(false));
        let _guard = Abandon(abandoned.clone());
        tokio::task::spawn_blocking(move || {
            let _permit = permit;
            (!abandoned.load(Ordering::Relaxed)).then(f)
        })
        .await
        .map_err(|e| error::ApiError::Internal(anyhow::anyhow!("evaluation failed: {e}")))?
        .ok_or_else(|| error::ApiError::Internal(anyhow::anyhow!("evaluation abandoned")))
    }
}

/// One route the server serves.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Route {
    pub method: Method,
    pub path: &'static str,
}

/// A resource's routes: the axum router and the table of what it serves,
/// built together so that they cannot disagree.
pub struct Routes {
    router: Router<AppState>,
    table: Vec<Route>,
}

impl Default for Routes {
    fn default() -> Self {
        Routes {
            router: Router::new(),
            table: Vec::new(),
        }
    }
}

impl Routes {
    pub fn route<H, T>(mut self, method: Method, path: &'static str, handler: H) -> Self
    where
        H: Handler<T, AppState>,
        T: 'static,
    {
        let filter = MethodFilter::try_from(method.clone()).expect("a standard method");
        self.router = self.router.route(path, on(filter, handler));
        self.table.push(Route { method, path });
        self
    }

    pub fn merge(mut self, other: Routes) -> Self {
        self.router = self.router.merge(other.router);
        self.table.extend(other.table);
        self
    }

    /// What these routes serve.
    pub fn table(&self) -> &[Route] {
        &self.table
    }
}

/// Every route of the service.
pub fn routes() -> Routes {
    Routes::default()
        .merge(health::routes())
        .merge(gaits::routes())
        .merge(jobs::routes())
        .merge(models::routes())
        .merge(loci::routes())
        .merge(designs::routes())
        .merge(maps::routes())
        .merge(sweeps::routes())
        .merge(branches::routes())
        .merge(orbits::routes())
        .merge(residual::routes())
        .merge(viewer::routes())
}

/// The table of every route the server serves (method, path).
pub fn route_table() -> Vec<Route> {
    let mut table = routes().table;
    table.sort();
    table
}

/// Limits and policy applied by [`router_with`].
#[derive(Clone, Debug)]
pub struct Limits {
    pub request_timeout: Duration,
    pub body_limit: usize,
    /// The bearer token that requests which change state (every method
    /// but GET, HEAD and OPTIONS) must carry; `None`: no authentication.
    pub api_token: Option<Arc<str>>,
    /// POSTs a client (by peer IP address) may make per minute, in a
    /// burst or spread out; past it, 429 with `Retry-After`. 0: no limit.
    pub posts_per_minute: u32,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            request_timeout: Duration::from_secs(30),
            body_limit: 64 * 1024,
            api_token: None,
            posts_per_minute: 0,
        }
    }
}

/// The per-client limit on POSTs ([`Limits::posts_per_minute`]), by the
/// peer's IP address (the accept loop gives every request its
/// `ConnectInfo`): tower_governor's token bucket, a burst of `n` that
/// refills one request every 60/n s. Refused requests get a 429 problem
/// with `Retry-After`. Its table of clients is trimmed every minute.
fn post_rate_limit(
    posts_per_minute: u32,
) -> Option<
    tower_governor::GovernorLayer<
        tower_governor::key_extractor::PeerIpKeyExtractor,
        governor::middleware::NoOpMiddleware<governor::clock::QuantaInstant>,
        axum::body::Body,
    >,
> {
    if posts_per_minute == 0 {
        return None;
    }
    let config = tower_governor::governor::GovernorConfigBuilder::default()
        .period(Duration::from_secs(60) / posts_per_minute)
        .burst_size(posts_per_minute)
        .methods(vec![Method::POST])
        .finish()?;
    let config = Arc::new(config);
    if let Ok(runtime) = tokio::runtime::Handle::try_current() {
        let limiter = Arc::downgrade(config.limiter());
        runtime.spawn(async move {
            let mut every = tokio::time::interval(Duration::from_secs(60));
            loop {
                every.tick().await;
                let Some(limiter) = limiter.upgrade() else { break };
                limiter.retain_recent();
            }
        });
    }
    Some(tower_governor::GovernorLayer::new(config).error_handler(|e| {
        let wait = match e {
            tower_governor::GovernorError::TooManyRequests { wait_time, .. } => wait_time.max(1),
            _ => 1,
        };
        let mut response = error::problem_response(&error::Problem::new(
            "rate-limited",
            "Too many requests",
            StatusCode::TOO_MANY_REQUESTS,
            format!("this client has used its POSTs per minute; retry in {wait} s"),
        ));
        response
            .headers_mut()
            .insert(axum::http::header::RETRY_AFTER, axum::http::HeaderValue::from(wait));
        response
    }))
}

/// Requires `Authorization: Bearer TOKEN` on every request that is not
/// safe (anything but GET, HEAD, OPTIONS: today the POSTs) when a token
/// is set (401 problem+json otherwise, with `WWW-Authenticate`). The
/// comparison takes the same time wherever the tokens differ.
async fn require_token(
    axum::extract::State(token): axum::extract::State<Option<Arc<str>>>,
    request: Request,
    next: Next,
) -> Response {
    let Some(token) = token else {
        return next.run(request).await;
    };
    if request.method().is_safe() {
        return next.run(request).await;
    }
    let given = request
        .headers()
        .get(axum::http::header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "));
    let matches = given.is_some_and(|given| {
        let (a, b) = (given.as_bytes(), token.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
    });
    if matches {
        return next.run(request).await;
    }
    let mut response = error::problem_response(&error::Problem::new(
        "unauthorized",
        "Unauthorized",
        StatusCode::UNAUTHORIZED,
        "POST requests need `Authorization: Bearer TOKEN` with the server's API token".into(),
    ));
    response.headers_mut().insert(
        axum::http::header::WWW_AUTHENTICATE,
        axum::http::HeaderValue::from_static("Bearer"),
    );
    response
}

/// The application with default limits.
pub fn router(state: AppState) -> Router {
    router_with(state, Limits::default())
}

/// The application: every route, with the tower layers added once.
pub fn router_with(state: AppState, limits: Limits) -> Router {
    // `Router::layer` wraps what is there already: the last layer added
    // is the outermost, so this list reads from the inside out.
    routes()
        .router
        .layer(axum::extract::DefaultBodyLimit::max(limits.body_limit))
        .layer(RequestBodyLimitLayer::new(limits.body_limit))
        .layer(TimeoutLayer::with_status_code(
            StatusCode::SERVICE_UNAVAILABLE,
            limits.request_timeout,
        ))
        .layer(middleware::from_fn_with_state(limits.api_token.clone(), require_token))
        .layer(tower::util::option_layer(post_rate_limit(limits.posts_per_minute)))
        .layer(middleware::from_fn(track_request))
        .layer(CatchPanicLayer::custom(panic_response))
        .layer(middleware::from_fn(error::problem_for_plain_errors))
        .layer(
            TraceLayer::new_for_http()
                .make_span_with(DefaultMakeSpan::new().level(Level::INFO))
                .on_response(DefaultOnResponse::new().level(Level::INFO)),
        )
        .with_state(state)
}

fn panic_response(_panic: Box<dyn std::any::Any + Send + 'static>) -> Response {
    // The panic message is printed by the panic hook; the client gets
    // the generic internal problem.
    tracing::error!("a request handler panicked");
    error::ApiError::Internal(anyhow::anyhow!("panic")).into_response()
}

/// Counts requests by route and status, and times them.
async fn track_request(request: Request, next: Next) -> Response {
    let method = request.method().to_string();
    let route = request
        .extensions()
        .get::<MatchedPath>()
        .map(|p| p.as_str().to_string())
        .unwrap_or_else(|| "unmatched".to_string());
    let start = Instant::now();
    let response = next.run(request).await;
    let status = response.status().as_u16().to_string();
    metrics::counter!("gaitd_http_requests_total", "method" => method.clone(), "route" => route.clone(), "status" => status)
        .increment(1);
    metrics::histogram!("gaitd_http_request_duration_seconds", "method" => method, "route" => route)
        .record(start.elapsed().as_secs_f64());
    response
}

/// The process-wide Prometheus recorder (installed once; servers started
/// in the same process, as in the tests, share it).
fn metrics_handle() -> PrometheusHandle {
    static HANDLE: OnceLock<PrometheusHandle> = OnceLock::new();
    HANDLE
        .get_or_init(|| {
            let seconds = [0.001, 0.01, 0.1, 0.5, 1.0, 2.5, 5.0, 10.0, 30.0, 60.0, 300.0, 1800.0];
            let builder = PrometheusBuilder::new()
                .set_buckets_for_metric(Matcher::Full(metric::SOLVE_SECONDS.into()), &seconds)
                .and_then(|b| b.set_buckets_for_metric(Matcher::Full(metric::ATLAS_SECONDS.into()), &seconds))
                .and_then(|b| b.set_buckets_for_metric(Matcher::Full(metric::LOCUS_SECONDS.into()), &seconds))
                .and_then(|b| {
                    b.set_buckets_for_metric(Matcher::Full("gaitd_http_request_duration_seconds".into()), &seconds)
                })
                .expect("bucket lists are not empty");
            let recorder = builder.build_recorder();
            let handle = recorder.handle();
            if metrics::set_global_recorder(recorder).is_err() {
                tracing::warn!("a metrics recorder was installed already; /metrics will be empty");
            }
            describe_metrics();
            handle
        })
        .clone()
}

fn describe_metrics() {
    metrics::describe_counter!("gaitd_http_requests_total", "HTTP requests by method, route and status");
    metrics::describe_histogram!(
        "gaitd_http_request_duration_seconds",
        metrics::Unit::Seconds,
        "HTTP request handling time"
    );
    metrics::describe_gauge!(metric::QUEUE_DEPTH, "jobs waiting for a worker");
    metrics::describe_gauge!(metric::JOBS_RUNNING, "jobs computing now");
    metrics::describe_counter!(metric::JOBS_TOTAL, "jobs run, by outcome");
    metrics::describe_gauge!(metric::ORBITS_CACHED, "orbits in the store (atlas and solved)");
    metrics::describe_histogram!(
        metric::SOLVE_SECONDS,
        metrics::Unit::Seconds,
        "time to solve a gait on an atlas"
    );
    metrics::describe_histogram!(
        metric::ATLAS_SECONDS,
        metrics::Unit::Seconds,
        "time to compute an atlas"
    );
    metrics::describe_histogram!(
        metric::LOCUS_SECONDS,
        metrics::Unit::Seconds,
        "time to follow a locus on an atlas"
    );
}

/// Logs to stderr, filtered by `RUST_LOG` (default: info for gaitd and
/// the request trace).
pub fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("gaitd=info,tower_http=info"));
    let ansi = std::io::IsTerminal::is_terminal(&std::io::stderr());
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(ansi)
        .try_init();
}

/// `gaitd serve`: listens on `config.addr` until SIGINT or SIGTERM.
pub async fn serve(config: ServeConfig) -> anyhow::Result<()> {
    init_tracing();
    let engine = Arc::new(CoreEngine::new(config.atlas_options()?));
    let listener = TcpListener::bind(config.addr)
        .await
        .with_context(|| format!("cannot listen on {}", config.addr))?;
    run(listener, &config, engine, shutdown_signal()).await
}

/// The service without its listener: the store opened, the job runner
/// started (jobs left unfinished resumed), and the application
/// [`Router`] with the limits of a [`ServeConfig`]: what [`run`] serves.
///
/// Also the entry point of the tests that call the application in-process
/// (`tower::ServiceExt::oneshot` on [`App::router`]); the listener's own
/// settings (address, header timeout, connection cap) are [`run`]'s, and a
/// router called in-process has no peer address (`ConnectInfo`), which
/// the per-client POST limit needs.
pub struct App {
    router: Router,
    store: Store,
    jobs: Jobs,
    evaluations: Arc<Semaphore>,
    upkeep: tokio::task::JoinHandle<()>,
    /// How many unfinished jobs were resumed at the start.
    pub resumed: usize,
}

impl App {
    /// Opens the database at `config.db` (creating it and its schema),
    /// starts the job runner on `engine` and builds the router.
    pub async fn start(config: &ServeConfig, engine: Arc<dyn Engine>) -> anyhow::Result<App> {
        let database = config.database();
        let store = Store::connect(&database)
            .await
            .with_context(|| format!("cannot open the database {database}"))?;
        let atlas_options = config.atlas_options()?;
        let jobs_config = JobsConfig {
            min_atlas_speed: atlas_options.max_speed,
            concurrency: usize::from(config.jobs),
            time_limit: Duration::from_secs(config.job_timeout_secs),
            max_pending: config.max_pending_jobs as usize,
            retention: Duration::from_secs(u64::from(config.job_retention_hours) * 3600),
            ..JobsConfig::default()
        };
        // Replicas on one PostgreSQL database share its job queue; a
        // SQLite file has one process, whose runner queues in memory.
        let queue = store.is_postgres().then(|| SharedQueue {
            owner: config.replica_id.clone().unwrap_or_else(replica_name),
            lease: Duration::from_secs(config.lease_secs),
            poll: DEFAULT_POLL,
        });
        if let Some(queue) = &queue {
            tracing::info!(replica = %queue.owner, lease_s = config.lease_secs, "on the shared job queue");
        }
        let jobs = Jobs::with_queue(store.clone(), engine, jobs_config, queue);
        let state = AppState::new(store.clone(), jobs.clone()).with_trajectory_cache_mb(config.trajectory_cache_mb);
        metrics::gauge!(metric::ORBITS_CACHED).set(store.count_orbits().await? as f64);
        metrics::gauge!(metric::QUEUE_DEPTH).increment(0.0);
        metrics::gauge!(metric::JOBS_RUNNING).increment(0.0);
        for outcome in ["succeeded", "failed", "cancelled", "interrupted"] {
            metrics::counter!(metric::JOBS_TOTAL, "outcome" => outcome).increment(0);
        }
        let upkeep = {
            let handle = state.metrics.clone();
            tokio::spawn(async move {
                let mut tick = tokio::time::interval(Duration::from_secs(5));
                loop {
                    tick.tick().await;
                    handle.run_upkeep();
                }
            })
        };
        let resumed = jobs.resume().await?;
        let evaluations = state.evaluations.clone();
        let router = router_with(state, config.limits());
        Ok(App {
            router,
            store,
            jobs,
            evaluations,
            upkeep,
            resumed,
        })
    }

    /// The application, every route with its layers (cheap to clone).
    pub fn router(&self) -> Router {
        self.router.clone()
    }

    /// The evaluation slots of its router ([`AppState::evaluations`]), for
    /// tests that hold them all to see what is answered without one.
    pub fn evaluations(&self) -> Arc<Semaphore> {
        self.evaluations.clone()
    }

    /// Lets running jobs stop (they are re-run at the next start) and
    /// closes the database, as at a shutdown.
    pub async fn stop(self) {
        self.jobs.shutdown(Duration::from_secs(5)).await;
        self.upkeep.abort();
        self.store.close().await;
    }
}

impl ServeConfig {
    /// The request limits and policy of this configuration.
    pub fn limits(&self) -> Limits {
        Limits {
            request_timeout: Duration::from_secs(self.request_timeout_secs),
            body_limit: self.body_limit,
            api_token: self.api_token.as_deref().filter(|t| !t.is_empty()).map(Arc::from),
            posts_per_minute: self.posts_per_minute,
        }
    }
}

/// Runs the service on a bound listener until `shutdown` completes, then
/// stops taking requests, lets running jobs stop (they are re-run at the
/// next start) and closes the database.
pub async fn run(
    listener: TcpListener,
    config: &ServeConfig,
    engine: Arc<dyn Engine>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> anyhow::Result<()> {
    let app = App::start(config, engine).await?;
    let addr = listener.local_addr()?;
    if config.limits().api_token.is_none() && !addr.ip().is_loopback() {
        tracing::warn!(
            %addr,
            "listening on a non-loopback address without an API token: anyone who can reach it may start and cancel jobs; set --api-token or GAITD_API_TOKEN"
        );
    }
    tracing::info!(%addr, db = %config.database(), resumed = app.resumed, "gaitd listening");
    let connections = serve::ConnectionLimits {
        header_read_timeout: Duration::from_secs(config.header_read_timeout_secs),
        max_connections: config.max_connections as usize,
        shutdown_grace: Duration::from_secs(5),
    };
    let served = serve::serve(listener, app.router(), connections, shutdown).await;
    tracing::info!("shutting down: stopping jobs");
    app.stop().await;
    served.context("the server failed")?;
    tracing::info!("stopped");
    Ok(())
}

/// Completes at SIGINT (Ctrl-C) or SIGTERM.
pub async fn shutdown_signal() {
    let ctrl_c = async {
        if let Err(e) = tokio::signal::ctrl_c().await {
            tracing::error!(error = %e, "cannot listen for Ctrl-C");
            std::future::pending::<()>().await;
        }
    };
    #[cfg(unix)]
    let terminate = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(e) => {
                tracing::error!(error = %e, "cannot listen for SIGTERM");
                std::future::pending::<()>().await;
            }
        }
    };
    #[cfg(not(unix))]
    let terminate = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => tracing::info!("SIGINT received"),
        _ = terminate => tracing::info!("SIGTERM received"),
    }
}

/// Links between resources, in one place.
pub mod links {
    pub fn job(id: &str) -> String {
        format!("/v1/jobs/{id}")
    }
    pub fn orbit(id: i64) -> String {
        format!("/v1/orbits/{id}")
    }
    pub fn trajectory(id: i64) -> String {
        format!("/v1/orbits/{id}/trajectory")
    }
    pub fn branch(id: i64) -> String {
        format!("/v1/branches/{id}")
    }
    pub fn model(id: &str) -> String {
        format!("/v1/models/{id}")
    }
    pub fn branches(model_id: &str) -> String {
        format!("/v1/models/{model_id}/branches")
    }
    pub fn bifurcations(model_id: &str) -> String {
        format!("/v1/models/{model_id}/bifurcations")
    }
    pub fn loci(model_id: &str) -> String {
        format!("/v1/models/{model_id}/loci")
    }
    pub fn locus(model_id: &str, id: i64) -> String {
        format!("/v1/models/{model_id}/loci/{id}")
    }
    pub fn design(id: i64) -> String {
        format!("/v1/designs/{id}")
    }
    pub fn map(id: i64) -> String {
        format!("/v1/maps/{id}")
    }
    pub fn sweep(id: &str) -> String {
        format!("/v1/sweeps/{id}")
    }
    /// `path` with a scaling as its query, so that whoever follows the
    /// link gets SI units (f64 `Display` is the shortest text that reads
    /// back to the same number).
    pub fn scaled(path: &str, scaling: &gaitd_core::robot::Scaling) -> String {
        format!(
            "{path}?mass_kg={}&leg_length_m={}&gravity={}",
            scaling.mass_kg, scaling.leg_length_m, scaling.gravity
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use axum::body::Body;
    use axum::http::Request as HttpRequest;
    use tower::ServiceExt;

    struct Idle;
    impl Engine for Idle {
        fn atlas(
            &self,
            _: &gaitd_core::model::Model,
            _: f64,
            _: &dyn gaitd_core::observe::Observer,
        ) -> Result<gaitd_core::atlas::Atlas, gaitd_core::atlas::AtlasError> {
            Err(gaitd_core::atlas::AtlasError::NoSeed("idle".into()))
        }
    }

    async fn app(dir: &std::path::Path) -> Router {
        let store = Store::open(&dir.join("t.db")).await.unwrap();
        let jobs = Jobs::new(store.clone(), Arc::new(Idle), JobsConfig::default());
        router(AppState::new(store, jobs))
    }

    #[test]
    fn every_route_is_listed_once() {
        let table = route_table();
        let mut dedup = table.clone();
        dedup.dedup();
        assert_eq!(table, dedup);
        assert!(table.iter().all(|r| r.path == "/healthz"
            || r.path == "/readyz"
            || r.path == "/metrics"
            || r.path == "/openapi.yaml"
            || r.path == "/"
            || r.path.starts_with("/viewer/")
            || r.path.starts_with("/v1/")));
    }

    #[tokio::test]
    async fn unknown_routes_and_methods_are_problems() {
        let dir = tempfile::tempdir().unwrap();
        let app = app(dir.path()).await;
        for (method, path, status) in [
            ("GET", "/nope", StatusCode::NOT_FOUND),
            ("PUT", "/v1/gaits", StatusCode::METHOD_NOT_ALLOWED),
            ("GET", "/v1/jobs/x", StatusCode::NOT_FOUND),
        ] {
            let request = HttpRequest::builder()
                .method(method)
                .uri(path)
                .body(Body::empty())
                .unwrap();
            let response = app.clone().oneshot(request).await.unwrap();
            assert_eq!(response.status(), status, "{method} {path}");
            assert_eq!(response.headers()["content-type"], error::PROBLEM_JSON);
            let bytes = axum::body::to_bytes(response.into_body(), 1 << 16).await.unwrap();
            let problem: error::Problem = serde_json::from_slice(&bytes).unwrap();
            assert_eq!(problem.status, status.as_u16());
        }
    }

    #[tokio::test]
    async fn internal_errors_do_not_leak_their_text() {
        let response = error::ApiError::Internal(anyhow::anyhow!("secret path /etc/x")).into_response();
        assert_eq!(response.status(), StatusCode::INTERNAL_SERVER_ERROR);
        let bytes = axum::body::to_bytes(response.into_body(), 1 << 16).await.unwrap();
        let text = String::from_utf8(bytes.to_vec()).unwrap();
        assert!(!text.contains("secret"), "{text}");
    }
}
