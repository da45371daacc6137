//! Fast answers (issue #12): trajectories rendered once and answered from
//! memory (ETag and 304, `Cache-Control`, gzip and br, the same bytes as
//! an uncached render, served while every evaluation slot is busy), and
//! `POST /v1/gaits` with `Prefer: wait=N` (RFC 7240).
//!
//! The harness bits (the published pronking orbit, the reference and gate
//! engines, a server on an ephemeral port) are copied from `tests/api.rs`
//! so that this file is its own test target.

use std::io::Read as _;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use axum::body::Body;
use axum::http::{Request, StatusCode as HttpStatus};
use gaitd::api::{self, AppState, ServeConfig};
use gaitd::jobs::{Engine, Jobs, JobsConfig};
use gaitd_core::atlas::{Atlas, AtlasError};
use gaitd_core::model::{Model, ModelParams};
use gaitd_core::observe::{Observer, Progress};
use reqwest::{Client, StatusCode};
use serde_json::{json, Value};
use tokio::sync::oneshot;
use tower::ServiceExt as _;

/// A published pronking orbit of the reference model (PF.json, orbit 50).
const PF_ORBIT: [f64; 22] = [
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

fn reference_orbit(model: &Model) -> gaitd_core::atlas::BranchOrbit {
    gaitd_core::atlas::describe(model, &gaitd_core::orbit::OrbitVector::from(PF_ORBIT)).unwrap()
}

/// An "atlas" of one pronking branch holding [`PF_ORBIT`]; its solve
/// answers PF at that orbit's speed: a job of a few milliseconds.
#[derive(Default)]
struct ReferenceEngine {
    atlases: AtomicUsize,
}

impl Engine for ReferenceEngine {
    fn atlas(&self, model: &Model, max_speed: f64, _observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        self.atlases.fetch_add(1, Ordering::SeqCst);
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
        Ok(Atlas {
            model: *model,
            window: (0.0, max_speed),
            branches: vec![branch],
            bifurcations: vec![],
            seeding: Default::default(),
        })
    }

    fn solve(
        &self,
        atlas: &Atlas,
        gait: gaitd_core::gait::Gait,
        speed: f64,
    ) -> Result<Vec<gaitd_core::atlas::Solution>, gaitd_core::atlas::SolveError> {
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

/// An engine whose atlas runs until it is cancelled: a slow job.
struct GateEngine;

impl Engine for GateEngine {
    fn atlas(&self, _model: &Model, _max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        loop {
            if observer.cancelled() {
                return Err(AtlasError::Cancelled);
            }
            observer.progress(&Progress {
                fraction: 0.5,
                current: "branch 0 (PF)".into(),
                orbits: 1,
            });
            std::thread::sleep(Duration::from_millis(5));
        }
    }
}

struct Server {
    base: String,
    client: Client,
    shutdown: Option<oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<anyhow::Result<()>>,
}

impl Server {
    async fn start(db: &Path, engine: Arc<dyn Engine>) -> Server {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr: SocketAddr = listener.local_addr().unwrap();
        let config = ServeConfig::new(addr, db.to_path_buf());
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(async move {
            api::run(listener, &config, engine, async move {
                let _ = rx.await;
            })
            .await
        });
        let server = Server {
            base: format!("http://{addr}"),
            client: Client::builder().pool_max_idle_per_host(0).build().unwrap(),
            shutdown: Some(tx),
            task,
        };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            if let Ok(r) = server.client.get(server.url("/healthz")).send().await {
                if r.status() == StatusCode::OK {
                    break;
                }
            }
            assert!(Instant::now() < deadline, "server did not start");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        server
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    async fn get(&self, path: &str) -> reqwest::Response {
        self.client.get(self.url(path)).send().await.unwrap()
    }

    async fn stop(mut self) {
        let _ = self.shutdown.take().unwrap().send(());
        tokio::time::timeout(Duration::from_secs(60), &mut self.task)
            .await
            .expect("server stops within 60 s")
            .unwrap()
            .unwrap();
    }
}

fn temp_db() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("gaitd.db");
    (dir, db)
}

/// The store at `db` with [`PF_ORBIT`] solved on the reference model;
/// the orbit's id.
async fn store_with_a_cached_orbit(db: &Path) -> i64 {
    let store = gaitd::store::Store::open(db).await.unwrap();
    let params = ModelParams::default();
    let id = store.upsert_model(&params).await.unwrap();
    let orbit = reference_orbit(&params.build().unwrap());
    store.insert_solved(&id, PF_ORBIT[0], &[(0, orbit)]).await.unwrap();
    let rows = store
        .solved_orbits(&id, gaitd_core::gait::Gait::PF, PF_ORBIT[0])
        .await
        .unwrap();
    store.close().await;
    rows[0].id
}

/// The trajectory of [`PF_ORBIT`] as the core renders it, uncached.
fn uncached(
    rate_hz: f64,
    strides: usize,
    scaling: Option<&gaitd_core::robot::Scaling>,
) -> gaitd_core::trajectory::Trajectory {
    let model = ModelParams::default().build().unwrap();
    gaitd_core::trajectory::sample(
        &model,
        &gaitd_core::orbit::OrbitVector::from(PF_ORBIT),
        rate_hz,
        strides,
        scaling,
    )
    .unwrap()
}

fn header<'a>(r: &'a reqwest::Response, name: &str) -> Option<&'a str> {
    r.headers().get(name).map(|v| v.to_str().unwrap())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_trajectory_has_an_etag_answers_if_none_match_with_304_and_is_immutable() {
    let (_dir, db) = temp_db();
    let id = store_with_a_cached_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine)).await;
    let path = format!("/v1/orbits/{id}/trajectory?rate_hz=200&strides=2&format=csv");
    let first = server.get(&path).await;
    assert_eq!(first.status(), StatusCode::OK);
    let etag = header(&first, "etag").unwrap().to_string();
    assert!(etag.starts_with('"') && etag.ends_with('"'), "a strong tag: {etag}");
    assert_eq!(
        header(&first, "cache-control"),
        Some("public, max-age=31536000, immutable")
    );
    assert_eq!(header(&first, "content-type"), Some("text/csv; charset=utf-8"));
    let body = first.text().await.unwrap();
    // From the cache: the same bytes and tag.
    let again = server.get(&path).await;
    assert_eq!(header(&again, "etag"), Some(etag.as_str()));
    assert_eq!(again.text().await.unwrap(), body);
    // The tag back: 304, no body, the same tag and caching.
    for tags in [
        etag.clone(),
        format!("W/{etag}"),
        format!("\"other\", {etag}"),
        "*".into(),
    ] {
        let r = server
            .client
            .get(server.url(&path))
            .header("if-none-match", &tags)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), StatusCode::NOT_MODIFIED, "{tags}");
        assert_eq!(header(&r, "etag"), Some(etag.as_str()));
        assert_eq!(header(&r, "cache-control"), Some("public, max-age=31536000, immutable"));
        assert!(r.bytes().await.unwrap().is_empty());
    }
    let other = server
        .client
        .get(server.url(&path))
        .header("if-none-match", "\"other\"")
        .send()
        .await
        .unwrap();
    assert_eq!(other.status(), StatusCode::OK);
    // Another input, another tag; the tag is the same after a restart
    // (a function of the inputs, not of the process).
    let json = server
        .get(&format!("/v1/orbits/{id}/trajectory?rate_hz=200&strides=2"))
        .await;
    let json_tag = header(&json, "etag").unwrap().to_string();
    assert_ne!(json_tag, etag);
    server.stop().await;
    let server = Server::start(&db, Arc::new(GateEngine)).await;
    let r = server
        .client
        .get(server.url(&path))
        .header("if-none-match", &etag)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::NOT_MODIFIED);
    // Errors are not cached as immutable.
    let bad = server.get(&format!("/v1/orbits/{id}/trajectory?rate_hz=-1")).await;
    assert_eq!(bad.status(), StatusCode::BAD_REQUEST);
    assert_eq!(header(&bad, "cache-control"), None);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bodies_are_the_bytes_of_an_uncached_render_and_gzip_or_br_when_asked() {
    let (_dir, db) = temp_db();
    let id = store_with_a_cached_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine)).await;
    let robot = gaitd_core::robot::Scaling::new(12.0, 0.3, 9.81).unwrap();
    for (query, rate, strides, scaling) in [
        ("rate_hz=500&strides=2", 500.0, 2, None),
        (
            "rate_hz=300&strides=1&mass_kg=12&leg_length_m=0.3",
            300.0,
            1,
            Some(&robot),
        ),
        // Over the cached size: streamed, the same bytes.
        ("rate_hz=10000&strides=1", 10_000.0, 1, None),
    ] {
        let expected = uncached(rate, strides, scaling);
        let csv_path = format!("/v1/orbits/{id}/trajectory?{query}&format=csv");
        let json_path = format!("/v1/orbits/{id}/trajectory?{query}");
        for _ in 0..2 {
            let csv = server.get(&csv_path).await.text().await.unwrap();
            assert!(csv == expected.to_csv(), "{query}: CSV differs from the core's");
            let json: Value = server.get(&json_path).await.json().await.unwrap();
            assert!(
                json == serde_json::to_value(&expected).unwrap(),
                "{query}: JSON differs from the core's"
            );
        }
        // gzip: decompressed, the same bytes; its own strong tag.
        let plain = server.get(&csv_path).await;
        let plain_tag = header(&plain, "etag").unwrap().to_string();
        let plain = plain.bytes().await.unwrap();
        let zipped = server
            .client
            .get(server.url(&csv_path))
            .header("accept-encoding", "gzip")
            .send()
            .await
            .unwrap();
        assert_eq!(zipped.status(), StatusCode::OK);
        assert_eq!(header(&zipped, "content-encoding"), Some("gzip"));
        assert!(header(&zipped, "vary")
            .unwrap()
            .to_ascii_lowercase()
            .contains("accept-encoding"));
        let zipped_tag = header(&zipped, "etag").unwrap().to_string();
        assert_eq!(zipped_tag, format!("{}-gzip\"", plain_tag.trim_end_matches('"')));
        let compressed = zipped.bytes().await.unwrap();
        assert!(
            compressed.len() < plain.len() / 2,
            "{} of {}",
            compressed.len(),
            plain.len()
        );
        let mut unzipped = Vec::new();
        flate2::read::GzDecoder::new(&compressed[..])
            .read_to_end(&mut unzipped)
            .unwrap();
        assert!(unzipped == plain, "{query}: gzip decompresses to another body");
        // Its tag back is a 304 too.
        let r = server
            .client
            .get(server.url(&csv_path))
            .header("accept-encoding", "gzip")
            .header("if-none-match", &zipped_tag)
            .send()
            .await
            .unwrap();
        assert_eq!(r.status(), StatusCode::NOT_MODIFIED);
        assert_eq!(header(&r, "etag"), Some(zipped_tag.as_str()));
        let br = server
            .client
            .get(server.url(&json_path))
            .header("accept-encoding", "br")
            .send()
            .await
            .unwrap();
        assert_eq!(header(&br, "content-encoding"), Some("br"));
        assert!(header(&br, "etag").unwrap().ends_with("-br\""));
    }
    server.stop().await;
}

async fn oneshot(app: &axum::Router, uri: &str, if_none_match: Option<&str>) -> axum::response::Response {
    let mut request = Request::builder().uri(uri);
    if let Some(tag) = if_none_match {
        request = request.header("if-none-match", tag);
    }
    app.clone().oneshot(request.body(Body::empty()).unwrap()).await.unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cached_trajectory_and_a_304_are_served_while_every_evaluation_slot_is_busy() {
    let (_dir, db) = temp_db();
    let id = store_with_a_cached_orbit(&db).await;
    let store = gaitd::store::Store::open(&db).await.unwrap();
    let jobs = Jobs::new(store.clone(), Arc::new(GateEngine), JobsConfig::default());
    let state = AppState::new(store, jobs);
    let app = api::router(state.clone());
    let cached = format!("/v1/orbits/{id}/trajectory?rate_hz=500&strides=2&format=csv");
    let first = oneshot(&app, &cached, None).await;
    assert_eq!(first.status(), HttpStatus::OK);
    assert!(first.headers().contains_key("etag"));
    let body = axum::body::to_bytes(first.into_body(), 1 << 26).await.unwrap();
    let other = format!("/v1/orbits/{id}/trajectory?rate_hz=400&strides=2&format=csv");
    let other_tag = oneshot(&app, &other, None).await.headers()["etag"]
        .to_str()
        .unwrap()
        .to_string();
    // Every slot taken: what is cached is still answered, and so is a
    // 304 for a trajectory rendered elsewhere (its tag needs no render).
    let slots = state.evaluations.available_permits() as u32;
    let held = state.evaluations.clone().acquire_many_owned(slots).await.unwrap();
    let started = Instant::now();
    let hit = tokio::time::timeout(Duration::from_secs(5), oneshot(&app, &cached, None))
        .await
        .expect("a cached trajectory does not wait for a slot");
    assert_eq!(hit.status(), HttpStatus::OK);
    assert_eq!(axum::body::to_bytes(hit.into_body(), 1 << 26).await.unwrap(), body);
    let fresh = api::router(AppState::new(state.store.clone(), state.jobs.clone()));
    let not_modified = tokio::time::timeout(Duration::from_secs(5), oneshot(&fresh, &other, Some(&other_tag)))
        .await
        .expect("a 304 does not render");
    assert_eq!(not_modified.status(), HttpStatus::NOT_MODIFIED);
    assert!(started.elapsed() < Duration::from_secs(5));
    // What is not cached waits for a slot, and gets it when one is free.
    let uncached = format!("/v1/orbits/{id}/trajectory?rate_hz=250&strides=2");
    let waiting = tokio::spawn({
        let app = app.clone();
        async move { oneshot(&app, &uncached, None).await.status() }
    });
    tokio::time::sleep(Duration::from_millis(300)).await;
    assert!(!waiting.is_finished(), "an uncached trajectory took no slot");
    drop(held);
    assert_eq!(waiting.await.unwrap(), HttpStatus::OK);
}

async fn post_gait(server: &Server, prefer: Option<&str>) -> (reqwest::Response, Duration) {
    let mut request = server
        .client
        .post(server.url("/v1/gaits"))
        .json(&json!({"gait": "PF", "speed": PF_ORBIT[0]}));
    if let Some(prefer) = prefer {
        request = request.header("prefer", prefer);
    }
    let started = Instant::now();
    let response = request.send().await.unwrap();
    (response, started.elapsed())
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn prefer_wait_answers_a_quick_job_with_its_orbit() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    let (r, elapsed) = post_gait(&server, Some("wait=5")).await;
    assert_eq!(r.status(), StatusCode::OK, "{elapsed:?}");
    assert_eq!(header(&r, "preference-applied"), Some("wait=5"));
    assert!(header(&r, "location").is_none());
    let answer: Value = r.json().await.unwrap();
    // The same body as the same POST answered from the store afterwards,
    // and the orbit of the job's result link.
    let (again, _) = post_gait(&server, None).await;
    assert_eq!(again.status(), StatusCode::OK);
    assert!(again.headers().get("preference-applied").is_none());
    assert_eq!(again.json::<Value>().await.unwrap(), answer);
    let orbit: Value = server
        .get(answer["links"]["self"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    for (key, value) in answer.as_object().unwrap() {
        if key != "orbits" {
            assert_eq!(&orbit[key], value, "{key}");
        }
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn prefer_wait_gives_a_slow_job_202_after_the_wait_and_never_waits_past_the_cap() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine)).await;
    // Not a valid wait: ignored, 202 at once.
    for prefer in ["wait=soon", "wait=-1", "respond-async"] {
        let (r, elapsed) = post_gait(&server, Some(prefer)).await;
        assert_eq!(r.status(), StatusCode::ACCEPTED, "{prefer}");
        assert!(header(&r, "preference-applied").is_none(), "{prefer}");
        assert!(elapsed < Duration::from_secs(1), "{prefer}: {elapsed:?}");
    }
    let (r, elapsed) = post_gait(&server, Some("wait=1")).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    assert_eq!(header(&r, "preference-applied"), Some("wait=1"));
    let location = header(&r, "location").unwrap().to_string();
    assert!(location.starts_with("/v1/jobs/"), "{location}");
    assert!(
        elapsed >= Duration::from_secs(1) && elapsed < Duration::from_secs(3),
        "{elapsed:?}"
    );
    // Past the cap: waits the cap, no more.
    let (r, elapsed) = post_gait(&server, Some("wait=600")).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    assert_eq!(header(&r, "preference-applied"), Some("wait=10"));
    assert_eq!(header(&r, "location"), Some(location.as_str()));
    assert!(
        elapsed >= Duration::from_secs(10) && elapsed < Duration::from_secs(12),
        "{elapsed:?}"
    );
    server.stop().await;
}
