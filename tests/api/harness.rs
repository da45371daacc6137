//! The one harness of the service's tests: a [`Server`] is the real
//! application (`gaitd::api::App`: store, job runner, router with its
//! layers) on a fresh or given SQLite file, called either in-process
//! through `tower::ServiceExt::oneshot` ([`Server::start`], most tests:
//! validation, resources, jobs, restarts) or over a socket
//! ([`Server::live`], for what needs one: raw connections, timeouts of the
//! accept loop, streaming to clients that do not read, the per-client POST
//! limit, which keys on the peer address, and concurrency under load).
//! Both answer with a buffered [`Response`], so a test reads the same
//! either way; its bytes are the router's, not decoded (a compressed body
//! stays compressed). An in-process server can also have its evaluation
//! slots held ([`Server::hold_evaluations`]).
//!
//! Also the engines the tests drive jobs with: [`GateEngine`], whose
//! "atlas" (and design) runs until it is cancelled, so that queueing, sharing,
//! cancelling and resuming can be observed without the numerical core;
//! [`ReferenceEngine`], whose one-branch atlas holds a published orbit;
//! [`StubbornEngine`], which ignores cancellation for a while; and
//! [`real_engine`], the real atlas (`gaitd_core::atlas::compute`, seconds
//! per model; those tests are named `real_atlas_*`).

pub use std::net::SocketAddr;
pub use std::path::{Path, PathBuf};
pub use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
pub use std::sync::Arc;
pub use std::time::{Duration, Instant};

pub use gaitd::api::{self, ServeConfig};
pub use gaitd::jobs::{CoreEngine, Engine};
pub use gaitd_core::atlas::{Atlas, AtlasError};
pub use gaitd_core::model::Model;
pub use gaitd_core::observe::{Observer, Progress};
pub use reqwest::{Client, StatusCode};
pub use serde_json::{json, Value};

#[path = "../common/postgres.rs"]
mod postgres;

use axum::body::{Body, Bytes};
use axum::http::{HeaderMap, Method, Request};
use tokio::sync::oneshot;
use tower::ServiceExt;

/// A response read whole: its status, headers and body (the methods a
/// test uses are named as `reqwest`'s).
#[derive(Debug)]
pub struct Response {
    status: StatusCode,
    headers: HeaderMap,
    body: Bytes,
}

impl Response {
    pub fn status(&self) -> StatusCode {
        self.status
    }

    pub fn headers(&self) -> &HeaderMap {
        &self.headers
    }

    pub async fn json<T: serde::de::DeserializeOwned>(self) -> serde_json::Result<T> {
        serde_json::from_slice(&self.body)
    }

    pub async fn text(self) -> Result<String, std::string::FromUtf8Error> {
        String::from_utf8(self.body.to_vec())
    }

    /// The body as sent (still compressed under a `Content-Encoding`).
    pub async fn bytes(self) -> Bytes {
        self.body
    }

    /// A header's value, if it has one (and it is text).
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).map(|v| v.to_str().expect("a text header"))
    }

    async fn from_reqwest(r: reqwest::Response) -> Response {
        let status = r.status();
        let headers = r.headers().clone();
        let body = r.bytes().await.expect("a whole response body");
        Response { status, headers, body }
    }
}

/// How a [`Server`] is reached.
enum Transport {
    /// The router, called in-process.
    InProcess { app: Option<api::App> },
    /// The real accept loop on an ephemeral port.
    Live {
        base: String,
        client: Client,
        shutdown: Option<oneshot::Sender<()>>,
        task: tokio::task::JoinHandle<anyhow::Result<()>>,
    },
}

/// The service on a SQLite file, in-process or live.
pub struct Server {
    transport: Transport,
}

impl Server {
    /// The application in-process with the default settings.
    pub async fn start(db: &Path, engine: Arc<dyn Engine>) -> Server {
        Server::start_with(db, engine, |_| {}).await
    }

    /// The application in-process, with settings changed by `configure`
    /// (the listener's own are not used).
    pub async fn start_with(db: &Path, engine: Arc<dyn Engine>, configure: impl FnOnce(&mut ServeConfig)) -> Server {
        let mut config = ServeConfig::new(SocketAddr::from(([127, 0, 0, 1], 0)), database(db).await);
        configure(&mut config);
        let app = api::App::start(&config, engine).await.expect("the service starts");
        Server {
            transport: Transport::InProcess { app: Some(app) },
        }
    }

    /// The real server (`gaitd::api::run`) on an ephemeral port.
    pub async fn live(db: &Path, engine: Arc<dyn Engine>) -> Server {
        Server::live_with(db, engine, |_| {}).await
    }

    /// The real server with settings changed by `configure`.
    pub async fn live_with(db: &Path, engine: Arc<dyn Engine>, configure: impl FnOnce(&mut ServeConfig)) -> Server {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr: SocketAddr = listener.local_addr().unwrap();
        let mut config = ServeConfig::new(addr, database(db).await);
        configure(&mut config);
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(async move {
            api::run(listener, &config, engine, async move {
                let _ = rx.await;
            })
            .await
        });
        let base = format!("http://{addr}");
        let client = fresh_connections();
        // Ready once it answers.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Ok(r) = client.get(format!("{base}/healthz")).send().await {
                if r.status() == StatusCode::OK {
                    break;
                }
            }
            assert!(Instant::now() < deadline, "server did not start");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        Server {
            transport: Transport::Live {
                base,
                client,
                shutdown: Some(tx),
                task,
            },
        }
    }

    /// The `host:port` a live server listens on, for raw connections.
    pub fn addr(&self) -> String {
        match &self.transport {
            Transport::Live { base, .. } => base.trim_start_matches("http://").to_string(),
            Transport::InProcess { .. } => panic!("an in-process server has no address: use Server::live"),
        }
    }

    /// A request with `headers` and `body`.
    pub async fn send(&self, method: Method, path: &str, headers: &[(&str, &str)], body: impl Into<Bytes>) -> Response {
        let body: Bytes = body.into();
        match &self.transport {
            Transport::InProcess { app } => {
                let mut request = Request::builder().method(method).uri(path);
                if !body.is_empty() {
                    // As an HTTP client announces a body it knows whole.
                    request = request.header("content-length", body.len());
                }
                for (name, value) in headers {
                    request = request.header(*name, *value);
                }
                let request = request.body(Body::from(body)).unwrap();
                let router = app.as_ref().expect("running").router();
                let exchange = async {
                    let response = router.oneshot(request).await.unwrap();
                    let (parts, body) = response.into_parts();
                    let body = axum::body::to_bytes(body, usize::MAX)
                        .await
                        .expect("a whole response body");
                    (parts, body)
                };
                let (parts, body) = tokio::time::timeout(REQUEST_TIMEOUT, exchange)
                    .await
                    .unwrap_or_else(|_| panic!("no response to {path} within {REQUEST_TIMEOUT:?}"));
                Response {
                    status: parts.status,
                    headers: parts.headers,
                    body,
                }
            }
            Transport::Live { base, client, .. } => {
                let mut request = client.request(method, format!("{base}{path}"));
                for (name, value) in headers {
                    request = request.header(*name, *value);
                }
                Response::from_reqwest(request.body(body).send().await.unwrap()).await
            }
        }
    }

    pub async fn get(&self, path: &str) -> Response {
        self.send(Method::GET, path, &[], Bytes::new()).await
    }

    /// A GET with request headers (`If-None-Match`, `Accept-Encoding`).
    pub async fn get_with(&self, path: &str, headers: &[(&str, &str)]) -> Response {
        self.send(Method::GET, path, headers, Bytes::new()).await
    }

    pub async fn post(&self, path: &str, body: &Value) -> Response {
        self.post_raw(path, &body.to_string()).await
    }

    /// A JSON POST with request headers (`Prefer`).
    pub async fn post_with(&self, path: &str, headers: &[(&str, &str)], body: &Value) -> Response {
        let mut all = vec![("content-type", "application/json")];
        all.extend_from_slice(headers);
        self.send(Method::POST, path, &all, body.to_string()).await
    }

    pub async fn post_raw(&self, path: &str, body: &str) -> Response {
        self.send(
            Method::POST,
            path,
            &[("content-type", "application/json")],
            body.to_string(),
        )
        .await
    }

    pub async fn delete(&self, path: &str) -> Response {
        self.send(Method::DELETE, path, &[], Bytes::new()).await
    }

    /// Cancels the job at `location` (a job's URL, with or without a
    /// scaling query): `POST {path}/cancel`.
    pub async fn cancel(&self, location: &str) -> Response {
        let path = location.split('?').next().unwrap();
        self.send(Method::POST, &format!("{path}/cancel"), &[], Bytes::new())
            .await
    }

    /// Takes every evaluation slot of an in-process server (the blocking
    /// work of residuals, trajectories and orbit details) until the permit
    /// is dropped: what it answers meanwhile needed no slot, and what
    /// needs one waits.
    pub async fn hold_evaluations(&self) -> tokio::sync::OwnedSemaphorePermit {
        match &self.transport {
            Transport::InProcess { app } => {
                let slots = app.as_ref().expect("running").evaluations();
                let all = slots.available_permits() as u32;
                slots.acquire_many_owned(all).await.expect("the slots are open")
            }
            Transport::Live { .. } => panic!("a live server's slots are out of reach: use Server::start"),
        }
    }

    /// Graceful shutdown, as at SIGTERM.
    pub async fn stop(mut self) {
        match &mut self.transport {
            Transport::InProcess { app } => {
                let app = app.take().expect("running");
                tokio::time::timeout(Duration::from_secs(60), app.stop())
                    .await
                    .expect("server stops within 60 s");
            }
            Transport::Live { shutdown, task, .. } => {
                let _ = shutdown.take().unwrap().send(());
                tokio::time::timeout(Duration::from_secs(60), task)
                    .await
                    .expect("server stops within 60 s")
                    .unwrap()
                    .unwrap();
            }
        }
    }

    /// Polls a job until `done` accepts it.
    pub async fn wait_job(&self, location: &str, timeout: Duration, done: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + timeout;
        loop {
            let r = self.get(location).await;
            assert_eq!(r.status(), StatusCode::OK);
            let job: Value = r.json().await.unwrap();
            if done(&job) {
                return job;
            }
            assert!(Instant::now() < deadline, "job did not reach the expected state: {job}");
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    }
}

/// The longest a test waits for one response (the longest a server may
/// hold one is `Prefer: wait`'s 10 s): a hang fails the test instead of
/// the run.
pub const REQUEST_TIMEOUT: Duration = Duration::from_secs(120);

/// A client that opens a new connection for every request: the server
/// closes a connection after rejecting an over-long body (413) while the
/// client may still be writing it, and a pooled client would then send
/// the next request into that closed connection (a flaky broken pipe).
pub fn fresh_connections() -> Client {
    Client::builder()
        .pool_max_idle_per_host(0)
        .timeout(REQUEST_TIMEOUT)
        .build()
        .expect("a plain HTTP client")
}

/// A published pronking orbit of the reference model (PF.json, orbit 50):
/// its residual is below 1e-9.
pub const PF_ORBIT: [f64; 22] = [
    0.8204965526547537,
    1.1007137253576407,
    5.979357334395749e-14,
    4.093884639279921e-15,
    2.0015291090201204e-14,
    -7.214029913348702e-13,
    1.1678537024824465,
    -6.544881209946922e-13,
    1.1678537024824343,
    -7.201836502613175e-13,
    1.1678537024824478,
    -6.556891395161468e-13,
    1.1678537024824351,
    0.4949426195724683,
    1.0206642439049247,
    0.4949426195724706,
    1.020664243904869,
    0.4949426195724673,
    1.0206642439049236,
    0.49494261957247165,
    1.0206642439048699,
    1.5156068634764548,
];

/// An engine whose atlas (and design) reports progress until it is
/// cancelled (or released, when it fails as if no seed were found).
#[derive(Default)]
pub struct GateEngine {
    pub calls: AtomicUsize,
    pub release: AtomicBool,
}

impl GateEngine {
    /// Waits until the engine was called `n` times (at most a minute): on
    /// the shared queue a job shows `running` from its claim on, before
    /// it reaches the engine.
    pub async fn wait_for_calls(&self, n: usize) {
        let until = Instant::now() + Duration::from_secs(60);
        while self.calls.load(Ordering::SeqCst) < n {
            assert!(Instant::now() < until, "the engine was never called {n} times");
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
    }
}

/// How long a [`GateEngine`] waits to be released or cancelled before it
/// gives up: a test that fails before it releases the gate must not keep
/// its runtime (which waits for blocking tasks when dropped) forever.
pub const GATE_LIMIT: Duration = Duration::from_secs(120);

impl Engine for GateEngine {
    fn design(
        &self,
        _request: &gaitd_core::design::DesignRequest,
        observer: &dyn Observer,
    ) -> Result<gaitd_core::design::DesignOutcome, gaitd_core::design::DesignError> {
        // Held like an atlas: a design job runs until it is cancelled (or
        // released). The gate's atlas only ever ends in an error.
        let stopped = self.atlas(&Model::default(), 10.0, observer).err();
        Err(gaitd_core::design::DesignError::Atlas(
            stopped.unwrap_or(AtlasError::Cancelled),
        ))
    }

    fn atlas(&self, _model: &Model, _max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        let started = Instant::now();
        let mut orbits = 0;
        loop {
            if observer.cancelled() {
                return Err(AtlasError::Cancelled);
            }
            if started.elapsed() > GATE_LIMIT {
                return Err(AtlasError::NoSeed("the gate was never released".into()));
            }
            if self.release.load(Ordering::SeqCst) {
                return Err(AtlasError::NoSeed("released by the test".into()));
            }
            orbits += 1;
            observer.progress(&Progress {
                fraction: 0.5,
                current: "branch 0 (PF)".into(),
                orbits,
            });
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

/// A new temporary directory and the name of a database in it: a SQLite
/// file, or (on PostgreSQL, [`database`]) the key of a database of its
/// own.
pub fn temp_db() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("gaitd.db");
    (dir, db)
}

/// The PostgreSQL server the suite runs on instead of SQLite files
/// (`GAITD_TEST_DATABASE=postgres`, the server's URL in
/// `GAITD_TEST_POSTGRES`: `.ci/run` runs the suite a second time so),
/// or `None` for SQLite.
pub fn postgres_server() -> Option<String> {
    match std::env::var("GAITD_TEST_DATABASE").as_deref() {
        Ok("postgres") => Some(
            std::env::var("GAITD_TEST_POSTGRES")
                .expect("GAITD_TEST_DATABASE=postgres needs the server's URL in GAITD_TEST_POSTGRES"),
        ),
        Ok("sqlite") | Err(_) => None,
        Ok(other) => panic!("GAITD_TEST_DATABASE={other}: expected sqlite or postgres"),
    }
}

/// The database a test's `db` names: the SQLite file itself, or on
/// PostgreSQL ([`postgres_server`]) a database of its own, named after
/// the path and created on first use, so that a test that restarts the
/// service on the same `db` finds what it left.
pub async fn database(db: &Path) -> gaitd::store::Database {
    use sha2::Digest;

    let Some(server) = postgres_server() else {
        return gaitd::store::Database::Sqlite(db.to_path_buf());
    };
    let digest = sha2::Sha256::digest(db.to_string_lossy().as_bytes());
    let name: String = std::iter::once("gaitd_t_".to_string())
        .chain(digest.iter().take(10).map(|b| format!("{b:02x}")))
        .collect();
    gaitd::store::Database::Postgres(postgres::database_on(&server, &name).await)
}

/// A plain connection pool on the database of `db` ([`database`]), for a
/// test that reads or changes rows behind the service's back; its
/// queries must be SQL both databases take.
pub async fn raw_pool(db: &Path) -> sqlx::AnyPool {
    sqlx::any::install_default_drivers();
    let url = match database(db).await {
        gaitd::store::Database::Sqlite(path) => format!("sqlite://{}", path.display()),
        gaitd::store::Database::Postgres(url) => url,
    };
    sqlx::AnyPool::connect(&url).await.unwrap()
}

/// Asserts a problem+json response and returns the problem.
pub async fn problem(r: Response, status: StatusCode) -> Value {
    assert_eq!(r.status(), status);
    let content_type = r.headers()["content-type"].to_str().unwrap().to_string();
    assert_eq!(content_type, "application/problem+json");
    let p: Value = r.json().await.unwrap();
    assert_eq!(p["status"], status.as_u16());
    for key in ["type", "title", "detail"] {
        assert!(p[key].is_string(), "problem lacks {key}: {p}");
    }
    p
}

pub fn status_of(job: &Value) -> &str {
    job["status"].as_str().unwrap()
}

// ---------------------------------------------------------------------
// With a stand-in atlas made of one published orbit: the cache, the
// stored atlas and the orbit, branch and trajectory routes, without the
// continuation.

/// An "atlas" of one pronking branch holding [`PF_ORBIT`], with one
/// bifurcation point on it; its solve answers PF at that orbit's speed.
#[derive(Default)]
pub struct ReferenceEngine {
    pub atlases: AtomicUsize,
    pub solves: AtomicUsize,
}

pub fn reference_orbit(model: &Model) -> gaitd_core::atlas::BranchOrbit {
    gaitd_core::atlas::describe(model, &gaitd_core::orbit::OrbitVector::from(PF_ORBIT)).unwrap()
}

impl Engine for ReferenceEngine {
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        self.atlases.fetch_add(1, Ordering::SeqCst);
        observer.progress(&Progress {
            fraction: 1.0,
            current: "branch 0 (PF)".into(),
            orbits: 1,
        });
        let orbit = reference_orbit(model);
        let branch = gaitd_core::atlas::Branch {
            id: 0,
            gait: gaitd_core::gait::Gait::PF,
            gaits: vec![gaitd_core::gait::Gait::PF],
            subspace: gaitd_core::gait::Subspace::Pronking,
            parent: None,
            from_bifurcation: None,
            mirror_of: None,
            permutation: None,
            speed_min: orbit.speed,
            speed_max: orbit.speed,
            stop_reason: gaitd_core::continuation::StopReason::SpeedLimit,
            orbits: vec![orbit.clone(), orbit.clone()],
        };
        let bifurcation = gaitd_core::atlas::Bifurcation {
            id: 0,
            label: "A".into(),
            speed: orbit.speed,
            on_branch: 0,
            into: gaitd_core::gait::Subspace::Bounding,
            daughters: vec![],
            orbit: orbit.orbit,
        };
        Ok(Atlas {
            model: *model,
            window: (0.0, max_speed),
            scope: None,
            branches: vec![branch],
            bifurcations: vec![bifurcation],
            seeding: Default::default(),
        })
    }

    fn solve(
        &self,
        atlas: &Atlas,
        gait: gaitd_core::gait::Gait,
        speed: f64,
    ) -> Result<Vec<gaitd_core::atlas::Solution>, gaitd_core::atlas::SolveError> {
        self.solves.fetch_add(1, Ordering::SeqCst);
        if gait == gaitd_core::gait::Gait::PF && speed == PF_ORBIT[0] {
            return Ok(vec![gaitd_core::atlas::Solution {
                orbit: reference_orbit(&atlas.model),
                branch: 0,
            }]);
        }
        Err(gaitd_core::atlas::SolveError::GaitAbsent {
            gait,
            speed,
            intervals: atlas.intervals(gait),
        })
    }
}

/// [`ReferenceEngine`]'s atlas with a run of pronking: its branch holds
/// [`PF_ORBIT`] and the same orbit corrected to 0.1 faster, so PF exists
/// on one interval of speeds; solved by the real `solve_all`.
#[derive(Default)]
pub struct PronkingRunEngine;

impl Engine for PronkingRunEngine {
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        let mut atlas = ReferenceEngine::default().atlas(model, max_speed, observer)?;
        let first = reference_orbit(model);
        let corrected = gaitd_core::orbit::Corrector::default()
            .correct_to_speed(model, &first.orbit, first.speed + 0.1)
            .map_err(|e| AtlasError::NoSeed(e.to_string()))?;
        let second =
            gaitd_core::atlas::describe(model, &corrected.orbit).map_err(|e| AtlasError::NoSeed(e.to_string()))?;
        let branch = &mut atlas.branches[0];
        branch.speed_max = second.speed;
        branch.orbits = vec![first, second];
        Ok(atlas)
    }
}

// ---------------------------------------------------------------------
// With the real atlas (`gaitd_core::atlas::compute`, seconds per model); run
// these alone with `cargo test --test api real_atlas`.

/// The real atlas, with every design held ([`GateEngine`]'s design) until
/// it is cancelled: for a test that needs designs in flight while real
/// gaits are answered.
#[derive(Default)]
pub struct HeldDesignsEngine {
    pub core: CoreEngine,
    pub gate: GateEngine,
}

impl Engine for HeldDesignsEngine {
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        self.core.atlas(model, max_speed, observer)
    }

    fn targeted(
        &self,
        model: &Model,
        max_speed: f64,
        scope: gaitd_core::gait::Subspace,
        observer: &dyn Observer,
    ) -> Result<Option<Atlas>, AtlasError> {
        self.core.targeted(model, max_speed, scope, observer)
    }

    fn design(
        &self,
        request: &gaitd_core::design::DesignRequest,
        observer: &dyn Observer,
    ) -> Result<gaitd_core::design::DesignOutcome, gaitd_core::design::DesignError> {
        self.gate.design(request, observer)
    }
}

pub fn real_engine() -> Arc<dyn Engine> {
    Arc::new(CoreEngine::default())
}

pub async fn solve(server: &Server, body: &Value) -> Value {
    let r = server.post("/v1/gaits", body).await;
    if r.status() == StatusCode::OK {
        return r.json().await.unwrap();
    }
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    job_result(server, &location, Duration::from_secs(600)).await
}

/// POSTs `body` to `path`, which must answer 202 with a job; its `Location`.
pub async fn post_job(server: &Server, path: &str, body: &Value) -> String {
    let r = server.post(path, body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    r.headers()["location"].to_str().unwrap().to_string()
}

/// Waits (at most `timeout`) for the job at `location` to end, which must
/// be a success, and returns its result (`links.result`).
pub async fn job_result(server: &Server, location: &str, timeout: Duration) -> Value {
    let job = server
        .wait_job(location, timeout, |j| {
            status_of(j) != "queued" && status_of(j) != "running"
        })
        .await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    let r = server.get(job["links"]["result"].as_str().unwrap()).await;
    assert_eq!(r.status(), StatusCode::OK);
    r.json().await.unwrap()
}

/// Waits until the model's whole atlas is stored (a gait is answered
/// from its subspace's atlas first, the whole atlas follows in the
/// background) and returns the model's document.
pub async fn wait_for_atlas(server: &Server, model_id: &str) -> Value {
    let started = Instant::now();
    loop {
        let model: Value = server
            .get(&format!("/v1/models/{model_id}"))
            .await
            .json()
            .await
            .unwrap();
        if model["atlas"]["status"] != "none" && model["atlas"]["status"] != "computing" {
            return model;
        }
        assert!(
            started.elapsed() < Duration::from_secs(600),
            "the atlas of {model_id} is not ready: {model}"
        );
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
}

pub fn orbit_vector(orbit: &Value) -> Vec<f64> {
    orbit["orbit"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

pub fn v0(orbit: &Value, i: usize) -> f64 {
    orbit["orbit"][i].as_f64().unwrap()
}

// ---------------------------------------------------------------------
// Robots in SI units: `POST /v1/gaits` with `robot` and `speed_m_per_s`.

pub const GRAVITY: f64 = 9.81;

/// Leg (and torso) length of the test robot, m.
pub const LEG: f64 = 0.3;

/// A 12 kg robot with 0.3 m legs whose dimensionless parameters are the
/// reference model's (k = 10, ks = 20, J = 2, lb = 0.5): 3924 N/m legs
/// swinging at 4.07 Hz, 2.16 kg m^2 of pitch inertia.
pub fn twelve_kg_robot() -> Value {
    let robot = gaitd_core::robot::Robot::from_params(&gaitd_core::model::ModelParams::default(), 12.0, LEG, GRAVITY);
    json!(robot)
}

pub fn with_robot_field(name: &str, value: Value) -> Value {
    let mut robot = twelve_kg_robot();
    robot[name] = value;
    robot
}

/// sqrt(g L), m/s per model speed unit.
pub fn speed_unit() -> f64 {
    (GRAVITY * LEG).sqrt()
}

pub fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

pub fn assert_relative(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * b.abs(), "{what}: {a} vs {b}");
}

/// The SI figures of an orbit body are its dimensionless ones scaled by
/// sqrt(L/g) and sqrt(g L).
pub fn assert_si_figures(orbit: &Value) {
    let si = &orbit["si"];
    assert_relative(
        f(&si["period_s"]),
        f(&orbit["period"]) * (LEG / GRAVITY).sqrt(),
        "period_s",
    );
    assert_relative(
        f(&si["speed_m_per_s"]),
        f(&orbit["speed"]) * speed_unit(),
        "speed_m_per_s",
    );
    assert_relative(
        f(&si["mean_speed_m_per_s"]),
        f(&orbit["mean_speed"]) * speed_unit(),
        "mean_speed_m_per_s",
    );
    assert_relative(f(&si["units"]["speed"]), speed_unit(), "units.speed");
    assert_eq!(
        si["scaling"],
        json!({"mass_kg": 12.0, "leg_length_m": LEG, "gravity": GRAVITY})
    );
}

// ---------------------------------------------------------------------
// Loci: `POST /v1/models/{model_id}/loci`, a bifurcation point followed
// over a model parameter.

/// The reference model's id, created by asking for a gait on it (a job:
/// the model exists from then on).
pub async fn reference_model(server: &Server) -> (String, String) {
    let r = server.post("/v1/gaits", &json!({"gait": "BG", "speed": 5.0})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    (job["model_id"].as_str().unwrap().to_string(), location)
}

pub fn loci_path(model_id: &str) -> String {
    format!("/v1/models/{model_id}/loci")
}

// ---------------------------------------------------------------------
// Hardening (issue #10): extreme inputs, cancellation and deadlines of
// every phase, a bounded queue, persisted cancellation, readiness.

/// An engine that ignores cancellation for up to `seconds` (a computation
/// that does not check its observer), then fails.
pub struct StubbornEngine {
    pub seconds: u64,
}

impl Engine for StubbornEngine {
    fn atlas(&self, _model: &Model, _max_speed: f64, _observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        std::thread::sleep(Duration::from_secs(self.seconds));
        Err(AtlasError::NoSeed("the stubborn engine gave up".into()))
    }
}

/// Polls a job until it has the status, and how long that took.
pub async fn time_until(server: &Server, location: &str, status: &str, limit: Duration) -> Duration {
    let start = Instant::now();
    server.wait_job(location, limit, |j| status_of(j) == status).await;
    start.elapsed()
}

/// A store with a solved PF orbit of the reference model cached; the
/// request that finds it.
pub async fn store_with_a_cached_orbit(db: &Path) -> Value {
    store_the_reference_orbit(db).await;
    json!({"gait": "PF", "speed": PF_ORBIT[0]})
}

/// The store at `db` with [`PF_ORBIT`] solved on the reference model; the
/// orbit's id (`/v1/orbits/{id}`).
pub async fn store_the_reference_orbit(db: &Path) -> i64 {
    let store = gaitd::store::Store::connect(&database(db).await).await.unwrap();
    let params = gaitd_core::model::ModelParams::default();
    let id = store.upsert_model(&params).await.unwrap();
    let orbit = reference_orbit(&params.build().unwrap());
    store
        .insert_solved(&id, PF_ORBIT[0], &[(Some(0), orbit)])
        .await
        .unwrap();
    let rows = store
        .solved_orbits(&id, gaitd_core::gait::Gait::PF, PF_ORBIT[0])
        .await
        .unwrap();
    store.close().await;
    rows[0].id
}
