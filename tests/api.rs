//! The HTTP service end to end: each test starts the real server
//! (`gaitd::api::run`) on an ephemeral port with a fresh SQLite file and
//! talks HTTP to it.
//!
//! Most tests drive jobs with [`GateEngine`], an engine whose "atlas" runs
//! until it is cancelled, so that queueing, sharing, cancelling and
//! resuming can be observed without the numerical core, and
//! [`ReferenceEngine`], whose one-branch atlas holds a published orbit.
//! The `real_atlas_*` tests run the real atlas (`gaitd_core::atlas::compute`,
//! seconds per model).

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use gaitd::api::{self, ServeConfig};
use gaitd::jobs::{CoreEngine, Engine};
use gaitd_core::atlas::{Atlas, AtlasError};
use gaitd_core::model::Model;
use gaitd_core::observe::{Observer, Progress};
use reqwest::{Client, Response, StatusCode};
use serde_json::{json, Value};
use tokio::sync::oneshot;

/// A published pronking orbit of the reference model (PF.json, orbit 50):
/// its residual is below 1e-9.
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

/// An engine whose atlas reports progress until it is cancelled (or
/// released, when it fails as if no seed were found).
#[derive(Default)]
struct GateEngine {
    calls: AtomicUsize,
    release: AtomicBool,
}

impl Engine for GateEngine {
    fn atlas(&self, _model: &Model, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        self.calls.fetch_add(1, Ordering::SeqCst);
        let mut orbits = 0;
        loop {
            if observer.cancelled() {
                return Err(AtlasError::Cancelled);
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

struct Server {
    base: String,
    client: Client,
    shutdown: Option<oneshot::Sender<()>>,
    task: tokio::task::JoinHandle<anyhow::Result<()>>,
}

impl Server {
    async fn start(db: &Path, engine: Arc<dyn Engine>) -> Server {
        Server::start_with(db, engine, |_| {}).await
    }

    async fn start_with(db: &Path, engine: Arc<dyn Engine>, configure: impl FnOnce(&mut ServeConfig)) -> Server {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr: SocketAddr = listener.local_addr().unwrap();
        let mut config = ServeConfig::new(addr, db.to_path_buf());
        configure(&mut config);
        let (tx, rx) = oneshot::channel::<()>();
        let task = tokio::spawn(async move {
            api::run(listener, &config, engine, async move {
                let _ = rx.await;
            })
            .await
        });
        let server = Server {
            base: format!("http://{addr}"),
            client: fresh_connections(),
            shutdown: Some(tx),
            task,
        };
        // Ready once it answers.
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

    /// The `host:port` it listens on, for raw connections.
    fn addr(&self) -> String {
        self.base.trim_start_matches("http://").to_string()
    }

    fn url(&self, path: &str) -> String {
        format!("{}{path}", self.base)
    }

    async fn get(&self, path: &str) -> Response {
        self.client.get(self.url(path)).send().await.unwrap()
    }

    async fn post(&self, path: &str, body: &Value) -> Response {
        self.client.post(self.url(path)).json(body).send().await.unwrap()
    }

    async fn post_raw(&self, path: &str, body: &str) -> Response {
        self.client
            .post(self.url(path))
            .header("content-type", "application/json")
            .body(body.to_string())
            .send()
            .await
            .unwrap()
    }

    async fn delete(&self, path: &str) -> Response {
        self.client.delete(self.url(path)).send().await.unwrap()
    }

    /// Cancels the job at `location` (a job's URL, with or without a
    /// scaling query): `POST {path}/cancel`.
    async fn cancel(&self, location: &str) -> Response {
        let path = location.split('?').next().unwrap();
        self.client
            .post(self.url(&format!("{path}/cancel")))
            .send()
            .await
            .unwrap()
    }

    /// Graceful shutdown, as at SIGTERM.
    async fn stop(mut self) {
        let _ = self.shutdown.take().unwrap().send(());
        tokio::time::timeout(Duration::from_secs(60), &mut self.task)
            .await
            .expect("server stops within 60 s")
            .unwrap()
            .unwrap();
    }

    /// Polls a job until `done` accepts it.
    async fn wait_job(&self, location: &str, timeout: Duration, done: impl Fn(&Value) -> bool) -> Value {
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

fn temp_db() -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("gaitd.db");
    (dir, db)
}

/// Asserts a problem+json response and returns the problem.
async fn problem(r: Response, status: StatusCode) -> Value {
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

fn status_of(job: &Value) -> &str {
    job["status"].as_str().unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn healthz_answers_and_creates_the_database() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server.get("/healthz").await;
    assert_eq!(r.status(), StatusCode::OK);
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["status"], "ok");
    assert!(db.exists(), "the SQLite file is created on first start");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_are_prometheus_text() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    server.get("/healthz").await;
    let r = server.get("/metrics").await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(r.headers()["content-type"].to_str().unwrap().starts_with("text/plain"));
    let text = r.text().await.unwrap();
    for name in [
        "gaitd_http_requests_total",
        "gaitd_job_queue_depth",
        "gaitd_jobs_running",
        "gaitd_jobs_total",
        "gaitd_orbits_cached",
        "# TYPE gaitd_http_request_duration_seconds histogram",
    ] {
        assert!(text.contains(name), "/metrics lacks {name}:\n{text}");
    }
    assert!(
        text.contains("route=\"/healthz\""),
        "requests are counted by route:\n{text}"
    );
    server.stop().await;
}

/// The (METHOD, path) pairs of an OpenAPI document.
fn spec_routes(spec: &serde_yaml::Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let paths = spec["paths"].as_mapping().expect("paths is a mapping");
    for (path, item) in paths {
        for (method, _) in item.as_mapping().unwrap() {
            let method = method.as_str().unwrap();
            if ["get", "put", "post", "delete", "patch", "head", "options", "trace"].contains(&method) {
                out.push((method.to_uppercase(), path.as_str().unwrap().to_string()));
            }
        }
    }
    out.sort();
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_describes_exactly_the_served_routes() {
    let file = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("openapi.yaml")).unwrap();
    let spec: serde_yaml::Value = serde_yaml::from_str(&file).unwrap();
    assert_eq!(spec["openapi"].as_str().unwrap(), "3.1.0");
    let mut served: Vec<(String, String)> = api::route_table()
        .iter()
        .map(|r| (r.method.as_str().to_string(), r.path.to_string()))
        .collect();
    served.sort();
    let described = spec_routes(&spec);
    let missing: Vec<_> = served.iter().filter(|r| !described.contains(r)).collect();
    let extra: Vec<_> = described.iter().filter(|r| !served.contains(r)).collect();
    assert!(missing.is_empty(), "served but not in openapi.yaml: {missing:?}");
    assert!(extra.is_empty(), "in openapi.yaml but not served: {extra:?}");

    // Every served route answers something other than 404/405 for its
    // method (path parameters filled with placeholders), and the spec is
    // served as it is in the repository.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    for (method, path) in &served {
        let concrete = path
            .replace("{model_id}", "0000000000000000")
            .replace("{id}", "1")
            .replace("{locus_id}", "1");
        let method = reqwest::Method::from_bytes(method.as_bytes()).unwrap();
        let mut request = server.client.request(method.clone(), server.url(&concrete));
        if method == reqwest::Method::POST {
            request = request.json(&json!({}));
        }
        let r = request.send().await.unwrap();
        assert_ne!(r.status(), StatusCode::METHOD_NOT_ALLOWED, "{method} {concrete}");
        if r.status() == StatusCode::NOT_FOUND {
            // Only "no such resource", never "no such route".
            let p = problem(r, StatusCode::NOT_FOUND).await;
            assert_ne!(p["detail"], "no resource at this path", "{method} {concrete}");
        }
    }
    let served_spec = server.get("/openapi.yaml").await.text().await.unwrap();
    assert_eq!(served_spec, file);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_requests_are_problem_json() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;

    // Malformed JSON.
    let p = problem(
        server.post_raw("/v1/gaits", "{\"gait\": ").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["type"], "/problems/malformed-body");
    // Not JSON at all (no content type).
    let r = server
        .client
        .post(server.url("/v1/gaits"))
        .body("gait=BG")
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::UNSUPPORTED_MEDIA_TYPE).await;
    // A missing field and an unknown one.
    let p = problem(
        server.post("/v1/gaits", &json!({"gait": "BG"})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("speed"), "{p}");
    let p = problem(
        server
            .post("/v1/gaits", &json!({"gait": "BG", "speed": 5, "colour": 1}))
            .await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("colour"), "{p}");

    // Unknown gait.
    let p = problem(
        server.post("/v1/gaits", &json!({"gait": "XX", "speed": 5.0})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "gait");
    assert!(p["allowed"].as_str().unwrap().contains("BG"), "{p}");

    // Non-finite and out-of-range speeds.
    let p = problem(
        server.post_raw("/v1/gaits", r#"{"gait": "BG", "speed": 1e999}"#).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["type"], "/problems/malformed-body");
    problem(
        server.post_raw("/v1/gaits", r#"{"gait": "BG", "speed": NaN}"#).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    problem(
        server.post("/v1/gaits", &json!({"gait": "BG", "speed": "fast"})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    for speed in [-0.5, 20.5, 1e300] {
        let p = problem(
            server.post("/v1/gaits", &json!({"gait": "BG", "speed": speed})).await,
            StatusCode::BAD_REQUEST,
        )
        .await;
        assert_eq!(p["field"], "speed");
        assert_eq!(p["allowed"], "finite and in [0, 20]");
    }

    // A bad model parameter, by its paper alias.
    let body = json!({"model": {"k": -1.0}, "gait": "BG", "speed": 5.0});
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::BAD_REQUEST).await;
    assert_eq!(p["field"], "model.leg_stiffness");
    assert_eq!(p["allowed"], "finite and > 0");
    let body = json!({"model": {"lb": 1.5}, "gait": "BG", "speed": 5.0});
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::BAD_REQUEST).await;
    assert_eq!(p["field"], "model.com_from_hind_hip");
    let body = json!({"model": {"stiffness": 3}, "gait": "BG", "speed": 5.0});
    problem(server.post("/v1/gaits", &body).await, StatusCode::BAD_REQUEST).await;

    // Huge or malformed trajectory parameters are rejected before the
    // orbit is looked up.
    let p = problem(
        server.get("/v1/orbits/1/trajectory?rate_hz=1e12").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "rate_hz");
    let p = problem(
        server.get("/v1/orbits/1/trajectory?rate_hz=inf").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "rate_hz");
    let p = problem(
        server.get("/v1/orbits/1/trajectory?strides=1000000").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "strides");
    problem(
        server
            .get("/v1/orbits/1/trajectory?strides=99999999999999999999999")
            .await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    problem(
        server.get("/v1/orbits/1/trajectory?strides=-1").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    let p = problem(
        server.get("/v1/orbits/1/trajectory?format=xml").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "format");
    let p = problem(
        server.get("/v1/orbits/1/trajectory?mass_kg=20").await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "leg_length_m");
    let p = problem(
        server.get("/v1/orbits/1/trajectory?mass_kg=-2&leg_length_m=0.5").await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "mass_kg");
    // A path parameter that is not an id.
    problem(server.get("/v1/orbits/abc").await, StatusCode::BAD_REQUEST).await;
    problem(server.get("/v1/orbits/99999").await, StatusCode::NOT_FOUND).await;
    problem(server.get("/v1/jobs/nope").await, StatusCode::NOT_FOUND).await;
    problem(server.get("/v1/models/0123456789abcdef").await, StatusCode::NOT_FOUND).await;
    problem(server.get("/v1/branches/7").await, StatusCode::NOT_FOUND).await;

    // Routing errors.
    problem(server.get("/v1/nothing-here").await, StatusCode::NOT_FOUND).await;
    problem(server.delete("/v1/gaits").await, StatusCode::METHOD_NOT_ALLOWED).await;

    // A body over the limit.
    let huge = format!(
        "{{\"gait\": \"BG\", \"speed\": 5, \"pad\": \"{}\"}}",
        "x".repeat(200 * 1024)
    );
    // The server may close the connection before the client has written
    // the whole body; a reset is a refusal too, a response must be a 413.
    let sent = server
        .client
        .post(server.url("/v1/gaits"))
        .header("content-type", "application/json")
        .body(huge)
        .send()
        .await;
    if let Ok(r) = sent {
        problem(r, StatusCode::PAYLOAD_TOO_LARGE).await;
    }

    // Still healthy after all that.
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_over_the_time_limit_is_a_503_problem() {
    let (_dir, db) = temp_db();
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| c.request_timeout_secs = 1).await;
    // A body that never arrives keeps the handler waiting.
    let addr = server.addr();
    let response = tokio::task::spawn_blocking(move || {
        use std::io::{Read, Write};
        let mut stream = std::net::TcpStream::connect(addr).unwrap();
        stream.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        let head = "POST /v1/residual HTTP/1.1\r\nHost: test\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{";
        stream.write_all(head.as_bytes()).unwrap();
        let mut buffer = vec![0u8; 4096];
        let n = stream.read(&mut buffer).unwrap();
        String::from_utf8_lossy(&buffer[..n]).to_string()
    })
    .await
    .unwrap();
    assert!(response.starts_with("HTTP/1.1 503"), "{response}");
    assert!(response.contains("application/problem+json"), "{response}");
    assert!(response.contains("/problems/timeout"), "{response}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn garbage_is_always_a_4xx_problem() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let deep = format!("{}{}", "[".repeat(10_000), "]".repeat(10_000));
    let bodies: Vec<String> = vec![
        "".into(),
        "null".into(),
        "[]".into(),
        "42".into(),
        "\"BG\"".into(),
        "{".into(),
        "{}".into(),
        deep,
        r#"{"gait": null, "speed": null}"#.into(),
        r#"{"gait": ["BG"], "speed": 5}"#.into(),
        r#"{"gait": "BG", "speed": 5, "gait": "BE"}"#.into(),
        r#"{"gait": "\u0000", "speed": 5}"#.into(),
        r#"{"gait": "ＢＧ", "speed": 5}"#.into(),
        r#"{"gait": "BG", "speed": -1e-320}"#.into(),
        r#"{"gait": "BG", "speed": 5, "model": []}"#.into(),
        r#"{"gait": "BG", "speed": 5, "model": {"k": 10, "leg_stiffness": 10}}"#.into(),
        r#"{"gait": "BG", "speed": 5, "model": {"k": 1e400}}"#.into(),
        r#"{"orbit": "x"}"#.into(),
        r#"{"orbit": [1, 2, 3]}"#.into(),
        r#"{"orbit": [1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308,
                      1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308, 1e308]}"#
            .into(),
        "\u{feff}{}".into(),
        "\x7f\u{1}".into(),
        r#"{"gait": "BG", "speed_m_per_s": 5, "robot": null}"#.into(),
        r#"{"gait": "BG", "speed_m_per_s": 5, "robot": "12 kg"}"#.into(),
        r#"{"gait": "BG", "speed_m_per_s": 5, "robot": {"mass_kg": {}}}"#.into(),
        r#"{"gait": "BG", "speed_m_per_s": 5, "robot": {"mass_kg": 1e308, "leg_length_m": 1e308, "leg_stiffness_n_per_m": 1e308,
            "pitch_inertia_kg_m2": 1e-308, "com_from_hind_hip_m": 1e-308, "swing_frequency_hz": 1e308}}"#
            .into(),
        r#"{"gait": "BG", "speed_m_per_s": 1e308, "robot": {"mass_kg": 12, "leg_length_m": 0.3, "leg_stiffness_n_per_m": 3924,
            "pitch_inertia_kg_m2": 2.16, "com_from_hind_hip_m": 0.15, "swing_frequency_hz": 4}}"#
            .into(),
        r#"{"gait": "BG", "speed": 5, "speed_m_per_s": 5}"#.into(),
    ];
    for path in ["/v1/gaits", "/v1/residual"] {
        for body in &bodies {
            let r = server.post_raw(path, body).await;
            let status = r.status();
            assert!(status.is_client_error(), "{path} {body:.60}: {status}");
            let content_type = r.headers()["content-type"].to_str().unwrap().to_string();
            assert_eq!(content_type, "application/problem+json", "{path} {body:.60}");
        }
    }
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn residual_of_a_published_orbit_vanishes() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let body = json!({"model": {"k": 10.0, "ks": 20.0, "J": 2.0, "l": 1.0, "lb": 0.5, "kr": 1.0}, "orbit": PF_ORBIT});
    let r = server.post("/v1/residual", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let out: Value = r.json().await.unwrap();
    let residual: Vec<f64> = out["residual"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(residual.len(), 22);
    let max = residual.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    assert!(max <= 1e-9, "max |residual| = {max}");
    assert_eq!(out["max_abs_residual"].as_f64().unwrap(), max);
    assert_eq!(out["layout"][21], "T");
    assert_eq!(out["admissible"], true, "{out}");

    // The model defaults to the reference one.
    let r = server.post("/v1/residual", &json!({"orbit": PF_ORBIT})).await;
    assert_eq!(r.status(), StatusCode::OK);

    // An orbit that zeroes every residual but is recorded from inside a
    // stance (the lb = 0.6 atlas of the code before admissibility checks,
    // crates/gaitd-core/tests/data) is reported as no gait, naming the condition.
    let data: Value = serde_json::from_str(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/crates/gaitd-core/tests/data/inadmissible_lb06.json"
        ))
        .unwrap(),
    )
    .unwrap();
    let out: Value = server
        .post(
            "/v1/residual",
            &json!({"model": {"lb": 0.6}, "orbit": data["stance_at_section"]["orbit"]}),
        )
        .await
        .json()
        .await
        .unwrap();
    assert!(f(&out["max_abs_residual"]) <= 1e-9, "{out}");
    assert_eq!(out["admissible"], false, "{out}");
    assert!(
        out["violation"].as_str().unwrap().contains("in stance at the section"),
        "{out}"
    );

    // A perturbed orbit has a residual.
    let mut off = PF_ORBIT;
    off[1] += 0.01;
    let out: Value = server
        .post("/v1/residual", &json!({"orbit": off}))
        .await
        .json()
        .await
        .unwrap();
    assert!(out["max_abs_residual"].as_f64().unwrap() > 1e-4);

    // Wrong length, bad period, bad model.
    let p = problem(
        server.post("/v1/residual", &json!({"orbit": &PF_ORBIT[..21]})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "orbit");
    let mut bad = PF_ORBIT;
    bad[21] = -1.0;
    let p = problem(
        server.post("/v1/residual", &json!({"orbit": bad})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "orbit");
    let p = problem(
        server
            .post("/v1/residual", &json!({"model": {"J": 0}, "orbit": PF_ORBIT}))
            .await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "model.pitch_inertia");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_new_request_is_a_job_with_location() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let r = server.post("/v1/gaits", &json!({"gait": "bg", "speed": 5.0})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(location, format!("/v1/jobs/{}", job["id"].as_str().unwrap()));
    assert_eq!(job["gait"], "BG");
    assert_eq!(job["speed"], 5.0);
    assert_eq!(job["links"]["self"], location);

    // It runs, with progress from the observer.
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| {
            status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0)
        })
        .await;
    assert_eq!(job["progress"]["current"], "branch 0 (PF)");
    assert_eq!(job["progress"]["fraction"], 0.5);

    // The model exists and its atlas is being computed.
    let model_id = job["model_id"].as_str().unwrap();
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "computing");
    assert_eq!(model["parameters"]["leg_stiffness"], 10.0);
    // No gait intervals before the atlas is ready.
    assert!(model["atlas"]["gaits"].is_null(), "{model}");

    // Released, the engine fails as if no seed was found: a 422 problem
    // on the job, and the model's atlas is marked failed.
    engine.release.store(true, Ordering::SeqCst);
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    assert_eq!(job["error"]["status"], 422);
    assert!(job["error"]["detail"]
        .as_str()
        .unwrap()
        .contains("released by the test"));
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "failed");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn identical_concurrent_requests_share_one_job() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Arc::new(Server::start(&db, engine.clone()).await);
    let body = json!({"model": {"k": 12.0}, "gait": "BG", "speed": 5.0});
    let mut handles = Vec::new();
    for _ in 0..6 {
        let (server, body) = (server.clone(), body.clone());
        handles.push(tokio::spawn(async move {
            let r = server.post("/v1/gaits", &body).await;
            assert_eq!(r.status(), StatusCode::ACCEPTED);
            let job: Value = r.json().await.unwrap();
            job["id"].as_str().unwrap().to_string()
        }));
    }
    let mut ids = Vec::new();
    for h in handles {
        ids.push(h.await.unwrap());
    }
    assert!(ids.iter().all(|id| id == &ids[0]), "{ids:?}");
    server
        .wait_job(&format!("/v1/jobs/{}", ids[0]), Duration::from_secs(30), |j| {
            status_of(j) == "running"
        })
        .await;
    // The same model spelled differently is the same request.
    let same = json!({"model": {"leg_stiffness": 12, "ks": 20.0}, "gait": "BG", "speed": 5});
    let job: Value = server.post("/v1/gaits", &same).await.json().await.unwrap();
    assert_eq!(job["id"], ids[0].as_str());
    // Another speed is another job, queued behind the first (one worker).
    let other: Value = server
        .post("/v1/gaits", &json!({"model": {"k": 12.0}, "gait": "BG", "speed": 5.5}))
        .await
        .json()
        .await
        .unwrap();
    assert_ne!(other["id"], ids[0].as_str());
    let other = server
        .wait_job(
            &format!("/v1/jobs/{}", other["id"].as_str().unwrap()),
            Duration::from_secs(5),
            |_| true,
        )
        .await;
    assert_eq!(status_of(&other), "queued");
    let metrics = server.get("/metrics").await.text().await.unwrap();
    assert!(
        metrics
            .lines()
            .any(|l| l.starts_with("gaitd_job_queue_depth ") && !l.ends_with(" 0")),
        "{metrics}"
    );

    engine.release.store(true, Ordering::SeqCst);
    let server = Arc::try_unwrap(server).ok().unwrap();
    server
        .wait_job(&format!("/v1/jobs/{}", ids[0]), Duration::from_secs(30), |j| {
            status_of(j) == "failed"
        })
        .await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cancel_stops_a_running_and_a_queued_job() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server.post("/v1/gaits", &json!({"gait": "HG", "speed": 4.0})).await;
    let running = r.headers()["location"].to_str().unwrap().to_string();
    server
        .wait_job(&running, Duration::from_secs(30), |j| status_of(j) == "running")
        .await;
    let r = server.post("/v1/gaits", &json!({"gait": "HG", "speed": 4.5})).await;
    let queued = r.headers()["location"].to_str().unwrap().to_string();

    // The queued one is cancelled at once.
    let r = server.cancel(&queued).await;
    assert_eq!(r.status(), StatusCode::OK);
    let job: Value = r.json().await.unwrap();
    assert_eq!(status_of(&job), "cancelled");

    // The running one stops at its observer's next check.
    let r = server.cancel(&running).await;
    assert!(
        r.status() == StatusCode::ACCEPTED || r.status() == StatusCode::OK,
        "{}",
        r.status()
    );
    let job: Value = r.json().await.unwrap();
    assert_eq!(job["cancel_requested"], true);
    let job = server
        .wait_job(&running, Duration::from_secs(30), |j| status_of(j) == "cancelled")
        .await;
    assert!(job["error"].is_null());
    server
        .wait_job(&queued, Duration::from_secs(30), |j| status_of(j) == "cancelled")
        .await;

    // Cancelling again is harmless; a new identical request is a new job.
    assert_eq!(server.cancel(&running).await.status(), StatusCode::OK);
    problem(server.cancel("/v1/jobs/unknown").await, StatusCode::NOT_FOUND).await;
    // Cancelling is not deleting: DELETE is not a method of a job, and the
    // cancelled job stays readable.
    problem(server.delete(&running).await, StatusCode::METHOD_NOT_ALLOWED).await;
    assert_eq!(
        status_of(&server.get(&running).await.json().await.unwrap()),
        "cancelled"
    );
    let r = server.post("/v1/gaits", &json!({"gait": "HG", "speed": 4.0})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    assert_ne!(r.headers()["location"].to_str().unwrap(), running);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_restart_keeps_models_and_resumes_interrupted_jobs() {
    let (_dir, db) = temp_db();
    let first = Arc::new(GateEngine::default());
    let server = Server::start(&db, first.clone()).await;
    let r = server
        .post("/v1/gaits", &json!({"model": {"J": 2.5}, "gait": "BE", "speed": 3.0}))
        .await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let computing = |j: &Value| status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0);
    let job = server.wait_job(&location, Duration::from_secs(30), computing).await;
    let model_id = job["model_id"].as_str().unwrap().to_string();
    // Shut down while the job runs: it is put back in the queue.
    server.stop().await;
    assert_eq!(first.calls.load(Ordering::SeqCst), 1);

    let second = Arc::new(GateEngine::default());
    let server = Server::start(&db, second.clone()).await;
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["id"], model_id.as_str());
    assert_eq!(model["parameters"]["pitch_inertia"], 2.5);
    // The interrupted job runs again under the same id.
    server.wait_job(&location, Duration::from_secs(30), computing).await;
    assert_eq!(second.calls.load(Ordering::SeqCst), 1);
    // And a new identical request joins it.
    let r = server
        .post("/v1/gaits", &json!({"model": {"J": 2.5}, "gait": "BE", "speed": 3.0}))
        .await;
    assert_eq!(r.headers()["location"].to_str().unwrap(), location);
    assert_eq!(server.cancel(&location).await.status(), StatusCode::ACCEPTED);
    server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "cancelled")
        .await;
    server.stop().await;

    // A cancelled job is not resumed.
    let third = Arc::new(GateEngine::default());
    let server = Server::start(&db, third.clone()).await;
    let job: Value = server.get(&location).await.json().await.unwrap();
    assert_eq!(status_of(&job), "cancelled");
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(third.calls.load(Ordering::SeqCst), 0);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_over_its_time_limit_fails() {
    let (_dir, db) = temp_db();
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| c.job_timeout_secs = 1).await;
    let r = server.post("/v1/gaits", &json!({"gait": "PF", "speed": 1.0})).await;
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    assert_eq!(job["error"]["status"], 422);
    assert!(job["error"]["detail"].as_str().unwrap().contains("time limit"), "{job}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_job_that_keeps_crashing_the_server_is_not_resumed_forever() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server.post("/v1/gaits", &json!({"gait": "PF", "speed": 1.0})).await;
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let computing = |j: &Value| status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0);
    server.wait_job(&location, Duration::from_secs(30), computing).await;
    // A clean shutdown does not count against the job...
    server.stop().await;
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", db.display()))
        .await
        .unwrap();
    let (status, attempts): (String, i64) = sqlx::query_as("SELECT status, attempts FROM jobs")
        .fetch_one(&pool)
        .await
        .unwrap();
    assert_eq!((status.as_str(), attempts), ("queued", 0));
    // ...but being left running by three crashes does.
    sqlx::query("UPDATE jobs SET status = 'running', attempts = 3")
        .execute(&pool)
        .await
        .unwrap();
    pool.close().await;
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let job: Value = server.get(&location).await.json().await.unwrap();
    assert_eq!(status_of(&job), "failed");
    assert!(
        job["error"]["detail"].as_str().unwrap().contains("interrupted 3 times"),
        "{job}"
    );
    // A server-side cause: a 5xx problem, not a client error.
    assert_eq!(job["error"]["status"], 500, "{job}");
    assert_eq!(engine.calls.load(Ordering::SeqCst), 0);
    server.stop().await;
}

// ---------------------------------------------------------------------
// With a stand-in atlas made of one published orbit: the cache, the
// stored atlas and the orbit, branch and trajectory routes, without the
// continuation.

/// An "atlas" of one pronking branch holding [`PF_ORBIT`], with one
/// bifurcation point on it; its solve answers PF at that orbit's speed.
#[derive(Default)]
struct ReferenceEngine {
    atlases: AtomicUsize,
    solves: AtomicUsize,
}

fn reference_orbit(model: &Model) -> gaitd_core::atlas::BranchOrbit {
    gaitd_core::atlas::describe(model, &gaitd_core::orbit::OrbitVector::from(PF_ORBIT)).unwrap()
}

impl Engine for ReferenceEngine {
    fn atlas(&self, model: &Model, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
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
            branches: vec![branch],
            bifurcations: vec![bifurcation],
            seeding: Default::default(),
        })
    }

    fn solve(
        &self,
        atlas: &Atlas,
        model: &Model,
        gait: gaitd_core::gait::Gait,
        speed: f64,
    ) -> Result<Vec<gaitd_core::atlas::Solution>, gaitd_core::atlas::SolveError> {
        self.solves.fetch_add(1, Ordering::SeqCst);
        if gait == gaitd_core::gait::Gait::PF && speed == PF_ORBIT[0] {
            return Ok(vec![gaitd_core::atlas::Solution {
                orbit: reference_orbit(model),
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_solved_orbit_is_cached_stored_and_served() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(ReferenceEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let body = json!({"gait": "PF", "speed": PF_ORBIT[0]});
    let orbit = solve(&server, &body).await;
    assert_eq!(orbit["gait"], "PF");
    assert_eq!(
        orbit_vector(&orbit),
        PF_ORBIT.to_vec(),
        "the orbit reads back bit for bit"
    );
    assert!(orbit["max_abs_residual"].as_f64().unwrap() <= 1e-9);
    assert_eq!(orbit["requested_speed"].as_f64().unwrap(), PF_ORBIT[0]);

    // Cached: 200, the same orbit, no new solve.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let cached: Value = r.json().await.unwrap();
    assert_eq!(cached["id"], orbit["id"]);
    assert_eq!(engine.solves.load(Ordering::SeqCst), 1);

    // With the atlas known, an absent gait is a 422 at once.
    let p = problem(
        server.post("/v1/gaits", &json!({"gait": "BG", "speed": 5.0})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["type"], "/problems/gait-absent");
    assert_eq!(p["intervals"], json!([]));
    let p = problem(
        server.post("/v1/gaits", &json!({"gait": "PF", "speed": 3.0})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["intervals"], json!([[PF_ORBIT[0], PF_ORBIT[0]]]));
    assert_eq!(engine.atlases.load(Ordering::SeqCst), 1);

    // The orbit's details.
    let details: Value = server
        .get(orbit["links"]["self"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(details["symmetries"]["time_reversible"], true);
    assert!(!details["symmetries"]["permutations"].as_array().unwrap().is_empty());
    assert!(!details["multipliers"].as_array().unwrap().is_empty());
    assert_eq!(details["timing"]["legs"].as_array().unwrap().len(), 4);
    assert_eq!(details["timing"]["scaled"], false);
    let si: Value = server
        .get(&format!(
            "{}?mass_kg=20&leg_length_m=0.5",
            orbit["links"]["self"].as_str().unwrap()
        ))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(si["timing"]["scaled"], true);
    let expected = PF_ORBIT[21] * (0.5f64 / 9.81).sqrt();
    assert!((si["timing"]["period"].as_f64().unwrap() - expected).abs() < 1e-12);

    // Its branch, the model, the atlas lists.
    let branch: Value = server
        .get(orbit["links"]["branch"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(branch["gait"], "PF");
    assert_eq!(branch["subspace"], "pronking");
    assert_eq!(branch["gaits"], json!(["PF"]));
    assert_eq!(branch["stop_reason"]["kind"], "speed_limit");
    let orbits = branch["orbits"].as_array().unwrap();
    assert_eq!(orbits.len(), 2);
    assert_eq!(orbits[0]["speed"].as_f64().unwrap(), PF_ORBIT[0]);
    let model_id = orbit["model_id"].as_str().unwrap().to_string();
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "ready");
    assert_eq!(model["atlas"]["branches"], 1);
    let branches: Value = server
        .get(&format!("/v1/models/{model_id}/branches"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(branches["branches"][0]["id"], branch["id"]);
    assert_eq!(branches["branches"][0]["orbit_count"], 2);
    let bifurcations: Value = server
        .get(&format!("/v1/models/{model_id}/bifurcations"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(bifurcations["bifurcations"][0]["label"], "A");
    assert_eq!(bifurcations["bifurcations"][0]["on_branch"], branch["id"]);
    assert_eq!(bifurcations["bifurcations"][0]["orbit"], json!(PF_ORBIT));

    // The trajectory, JSON and CSV, SI and dimensionless.
    let link = orbit["links"]["trajectory"].as_str().unwrap().to_string();
    let period_s = PF_ORBIT[21] * (0.5f64 / 9.81).sqrt();
    let rows = (period_s * 500.0 * (1.0 + 1e-12)).floor() as usize + 1;
    let t: Value = server
        .get(&format!("{link}?rate_hz=500&mass_kg=20&leg_length_m=0.5"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(t["rows"].as_array().unwrap().len(), rows);
    assert_eq!(t["scaled"], true);
    assert_eq!(t["columns"][0]["unit"], "s");
    let r = server
        .get(&format!(
            "{link}?rate_hz=500&format=csv&mass_kg=20&leg_length_m=0.5&gravity=9.81"
        ))
        .await;
    assert!(r.headers()["content-type"].to_str().unwrap().starts_with("text/csv"));
    assert_eq!(r.text().await.unwrap().lines().count(), rows + 1);
    let t: Value = server
        .get(&format!("{link}?strides=2&rate_hz=50"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(t["scaled"], false);
    assert_eq!(
        t["rows"].as_array().unwrap().len(),
        (2.0 * PF_ORBIT[21] * 50.0 * (1.0 + 1e-12)).floor() as usize + 1
    );
    let p = problem(
        server.get(&format!("{link}?rate_hz=10000&strides=100")).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "rate_hz");
    let metrics = server.get("/metrics").await.text().await.unwrap();
    assert!(metrics.contains("gaitd_solve_seconds_bucket"), "{metrics}");
    assert!(metrics.contains("gaitd_atlas_seconds_bucket"), "{metrics}");
    server.stop().await;

    // After a restart: the cache and the atlas are still there.
    let engine = Arc::new(ReferenceEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let again: Value = r.json().await.unwrap();
    assert_eq!(again["id"], orbit["id"]);
    assert_eq!(orbit_vector(&again), PF_ORBIT.to_vec());
    problem(
        server.post("/v1/gaits", &json!({"gait": "BG", "speed": 5.0})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(engine.atlases.load(Ordering::SeqCst), 0);
    assert_eq!(engine.solves.load(Ordering::SeqCst), 0);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_solve_is_a_failed_job_with_a_problem() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    // Before the atlas is known, an absent gait is a job that fails with
    // the 422 problem; afterwards the answer is immediate.
    let r = server.post("/v1/gaits", &json!({"gait": "GE", "speed": 7.0})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    assert_eq!(job["error"]["status"], 422);
    assert_eq!(job["error"]["type"], "/problems/gait-absent");
    assert!(job["error"]["detail"].as_str().unwrap().contains("GE"));
    assert!(job["links"]["result"].is_null());
    // A finished job cannot be cancelled.
    problem(server.cancel(&location).await, StatusCode::CONFLICT).await;
    problem(
        server.post("/v1/gaits", &json!({"gait": "GE", "speed": 7.0})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    server.stop().await;
}

// ---------------------------------------------------------------------
// With the real atlas (`gaitd_core::atlas::compute`, seconds per model); run
// these alone with `cargo test --test api real_atlas`.

fn real_engine() -> Arc<dyn Engine> {
    Arc::new(CoreEngine::default())
}

async fn solve(server: &Server, body: &Value) -> Value {
    let r = server.post("/v1/gaits", body).await;
    if r.status() == StatusCode::OK {
        return r.json().await.unwrap();
    }
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(600), |j| {
            status_of(j) != "queued" && status_of(j) != "running"
        })
        .await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    let r = server.get(job["links"]["result"].as_str().unwrap()).await;
    assert_eq!(r.status(), StatusCode::OK);
    r.json().await.unwrap()
}

fn orbit_vector(orbit: &Value) -> Vec<f64> {
    orbit["orbit"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_bounding_at_speed_5_is_solved_cached_and_kept_across_restarts() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let body = json!({"gait": "BG", "speed": 5.0});
    let orbit = solve(&server, &body).await;
    assert_eq!(orbit["gait"], "BG");
    let v = orbit_vector(&orbit);
    assert_eq!(v.len(), 22);
    assert!((v[0] - 5.0).abs() <= 1e-9, "apex speed {}", v[0]);
    assert!((orbit["speed"].as_f64().unwrap() - 5.0).abs() <= 1e-9);
    assert!(orbit["max_abs_residual"].as_f64().unwrap() <= 1e-9, "{orbit}");
    assert!(orbit["period"].as_f64().unwrap() > 0.0);

    // An independent check of the residual.
    let check: Value = server
        .post("/v1/residual", &json!({"orbit": v}))
        .await
        .json()
        .await
        .unwrap();
    assert!(check["max_abs_residual"].as_f64().unwrap() <= 1e-9, "{check}");
    // ... and it is a gait, not only periodic (MODEL.md §2).
    assert_eq!(check["admissible"], true, "{check}");
    assert!(check["violation"].is_null());
    assert_eq!(check["admissibility"]["checks"].as_array().unwrap().len(), 5);
    // Bounding lands a pair at a time; the suspension read off the apex
    // geometry agrees with dphi > 0 on the centred model.
    assert_eq!(orbit["suspension"], "gathered");
    assert_eq!(orbit["footfalls"].as_array().unwrap().len(), 4);
    assert!(orbit["spectral_radius"].as_f64().unwrap() > 0.0);

    // The second request is answered from the cache, with every orbit of
    // BG at 5 under `orbits` (most stable first; the first is the top level).
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let cached: Value = r.json().await.unwrap();
    assert_eq!(cached["id"], orbit["id"]);
    assert_eq!(orbit_vector(&cached), v);
    let all = cached["orbits"].as_array().unwrap();
    assert!(!all.is_empty());
    assert_eq!(all[0]["id"], cached["id"]);
    for o in all {
        assert_eq!(o["gait"], "BG");
        assert!((f(&o["speed"]) - 5.0).abs() <= 1e-9);
    }

    // The orbit's details and its branch.
    let details: Value = server
        .get(orbit["links"]["self"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(details["symmetries"]["time_reversible"], true);
    assert!(!details["multipliers"].as_array().unwrap().is_empty());
    assert_eq!(details["timing"]["legs"].as_array().unwrap().len(), 4);
    let branch: Value = server
        .get(orbit["links"]["branch"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    assert!(branch["orbits"].as_array().unwrap().len() > 2);
    let first = &branch["orbits"][0];
    for key in ["speed", "dphi", "period", "stable"] {
        assert!(!first[key].is_null(), "branch orbit lacks {key}");
    }

    // The model's atlas.
    let model_id = orbit["model_id"].as_str().unwrap().to_string();
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "ready");
    // Which gait at which speeds: BG where it was just solved, and every
    // gait of the reference atlas.
    let gait_intervals = model["atlas"]["gaits"].clone();
    let intervals_of = |gaits: &Value, gait: &str| -> Vec<(f64, f64)> {
        gaits[gait]
            .as_array()
            .unwrap_or_else(|| panic!("no {gait} in {gaits}"))
            .iter()
            .map(|i| (f(&i[0]), f(&i[1])))
            .collect()
    };
    assert!(
        intervals_of(&gait_intervals, "BG")
            .iter()
            .any(|&(a, b)| a <= 5.0 && 5.0 <= b),
        "{gait_intervals}"
    );
    for gait in ["PF", "BG", "BE", "HG", "HE", "FG", "FE", "GG", "GE"] {
        assert!(
            intervals_of(&gait_intervals, gait).iter().all(|&(a, b)| a < b),
            "{gait}: {gait_intervals}"
        );
    }
    // With a scaling, the same intervals in m/s.
    let scaled: Value = server
        .get(&format!("/v1/models/{model_id}?mass_kg=12&leg_length_m=0.3"))
        .await
        .json()
        .await
        .unwrap();
    let unit = (9.81_f64 * 0.3).sqrt();
    let (bg, bg_si) = (
        intervals_of(&gait_intervals, "BG"),
        intervals_of(&scaled["si"]["gaits_m_per_s"], "BG"),
    );
    assert_eq!(bg.len(), bg_si.len());
    for ((a, b), (a_si, b_si)) in bg.iter().zip(&bg_si) {
        assert_relative(a * unit, *a_si, "BG interval start in m/s");
        assert_relative(b * unit, *b_si, "BG interval end in m/s");
    }
    assert!(
        scaled["links"]["self"].as_str().unwrap().contains("mass_kg=12"),
        "{scaled}"
    );
    let bad = problem(
        server.get(&format!("/v1/models/{model_id}?leg_length_m=0.3")).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(bad["field"], "mass_kg");
    let branches: Value = server
        .get(&format!("/v1/models/{model_id}/branches"))
        .await
        .json()
        .await
        .unwrap();
    let gaits: Vec<&str> = branches["branches"]
        .as_array()
        .unwrap()
        .iter()
        .map(|b| b["gait"].as_str().unwrap())
        .collect();
    assert!(gaits.contains(&"PF") && gaits.contains(&"BG"), "{gaits:?}");
    let bifurcations: Value = server
        .get(&format!("/v1/models/{model_id}/bifurcations"))
        .await
        .json()
        .await
        .unwrap();
    assert!(!bifurcations["bifurcations"].as_array().unwrap().is_empty());
    let metrics = server.get("/metrics").await.text().await.unwrap();
    assert!(metrics.contains("gaitd_solve_seconds_bucket"), "{metrics}");
    server.stop().await;

    // After a restart the cache is still there.
    let server = Server::start(&db, real_engine()).await;
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let again: Value = r.json().await.unwrap();
    assert_eq!(again["id"], orbit["id"]);
    assert_eq!(orbit_vector(&again), v);
    // The gait intervals come back from the store unchanged.
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["gaits"], gait_intervals);
    // Another speed on the same model needs no new atlas: a quick job.
    let other = solve(&server, &json!({"gait": "BG", "speed": 5.2})).await;
    assert!((other["speed"].as_f64().unwrap() - 5.2).abs() <= 1e-9);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_an_off_centre_model_never_seen_is_answered_by_homotopy() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    // COM towards the hind legs: no in-place hop, no pronking; BG exists
    // at intermediate speeds (MODEL.md §4).
    let orbit = solve(&server, &json!({"model": {"lb": 0.45}, "gait": "BG", "speed": 4.0})).await;
    assert_eq!(orbit["gait"], "BG");
    assert!((orbit["speed"].as_f64().unwrap() - 4.0).abs() <= 1e-9);
    assert!(orbit["max_abs_residual"].as_f64().unwrap() <= 1e-9, "{orbit}");
    let check: Value = server
        .post(
            "/v1/residual",
            &json!({"model": {"lb": 0.45}, "orbit": orbit_vector(&orbit)}),
        )
        .await
        .json()
        .await
        .unwrap();
    assert!(check["max_abs_residual"].as_f64().unwrap() <= 1e-9, "{check}");
    // The model says where its atlas came from, sample by sample.
    let model_id = orbit["model_id"].as_str().unwrap().to_string();
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["homotopy_from"]["com_from_hind_hip"], 0.5, "{model}");
    let samples = model["atlas"]["homotopy_samples"].as_array().unwrap();
    assert!(samples.iter().any(|s| s["outcome"] == "arrived"), "{samples:?}");
    // The model's gaits: BG at the solved speed, and no pronking at any
    // forward speed (MODEL.md §4).
    let gaits = &model["atlas"]["gaits"];
    assert!(
        gaits["BG"]
            .as_array()
            .unwrap()
            .iter()
            .any(|i| f(&i[0]) <= 4.0 && 4.0 <= f(&i[1])),
        "{gaits}"
    );
    if let Some(pf) = gaits["PF"].as_array() {
        assert!(pf.iter().all(|i| f(&i[1]) <= 0.1), "{gaits}");
    }
    // Pronking at a forward speed is absent here: 422 naming intervals.
    let r = server
        .post("/v1/gaits", &json!({"model": {"lb": 0.45}, "gait": "PF", "speed": 2.0}))
        .await;
    let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(p["intervals"].is_array(), "{p}");
    // After a restart the homotopy report is still there.
    server.stop().await;
    let server = Server::start(&db, real_engine()).await;
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(
        model["atlas"]["homotopy_samples"].as_array().unwrap().len(),
        samples.len()
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_trajectory_in_si_units_as_json_and_csv() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let orbit = solve(&server, &json!({"gait": "BG", "speed": 5.0})).await;
    let period = orbit["period"].as_f64().unwrap();
    let (mass, leg, g) = (20.0_f64, 0.5_f64, 9.81_f64);
    let period_s = period * (leg / g).sqrt();
    let expected_rows = (period_s * 500.0 * (1.0 + 1e-12)).floor() as usize + 1;
    let link = orbit["links"]["trajectory"].as_str().unwrap();

    let r = server
        .get(&format!(
            "{link}?rate_hz=500&strides=1&mass_kg={mass}&leg_length_m={leg}"
        ))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(r.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("application/json"));
    let t: Value = r.json().await.unwrap();
    assert_eq!(t["scaled"], true);
    let rows = t["rows"].as_array().unwrap();
    assert_eq!(rows.len(), expected_rows);
    let columns: Vec<(String, String)> = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            (
                c["name"].as_str().unwrap().to_string(),
                c["unit"].as_str().unwrap().to_string(),
            )
        })
        .collect();
    let col = |name: &str| {
        columns
            .iter()
            .position(|c| c.0 == name)
            .unwrap_or_else(|| panic!("no column {name}"))
    };
    assert_eq!(columns[col("t")].1, "s");
    assert_eq!(columns[col("y")].1, "m");
    assert_eq!(columns[col("dx")].1, "m/s");
    let value = |row: &Value, c: usize| row[c].as_f64().unwrap();
    let (time, x, y, dy) = (col("t"), col("x"), col("y"), col("dy"));
    // Evenly spaced from 0 to exactly one period: floor(T * rate)
    // intervals, so a little over 1/rate each.
    let dt = t["sample_interval"].as_f64().unwrap();
    assert!((dt - period_s / (rows.len() - 1) as f64).abs() < 1e-15, "dt {dt}");
    assert!(
        dt >= 1.0 / 500.0 - 1e-15 && dt < 1.0 / (500.0 - 1.0 / period_s),
        "dt {dt}"
    );
    assert_eq!(value(&rows[0], time), 0.0);
    assert!((value(&rows[1], time) - dt).abs() < 1e-12);
    let last = &rows[rows.len() - 1];
    assert!((value(last, time) - period_s).abs() < 1e-12 * period_s.max(1.0));
    assert!((t["period"].as_f64().unwrap() - period_s).abs() < 1e-12);
    // The stride ends where it began, one stride length further on.
    assert!((value(last, y) - value(&rows[0], y)).abs() < 1e-8, "y is periodic");
    assert!((value(last, dy) - value(&rows[0], dy)).abs() < 1e-7, "dy is periodic");
    let stride = t["stride_displacement"].as_f64().unwrap();
    assert!((value(last, x) - value(&rows[0], x) - stride).abs() < 1e-9);
    let mean_speed = orbit["mean_speed"].as_f64().unwrap() * (g * leg).sqrt();
    assert!(
        (stride / period_s - mean_speed).abs() < 1e-6,
        "x(T)/T is the mean speed"
    );
    assert!((value(&rows[0], y) - v0(&orbit, 1) * leg).abs() < 1e-9);
    assert!((value(&rows[0], col("dx")) - 5.0 * (g * leg).sqrt()).abs() < 1e-9);

    let r = server
        .get(&format!(
            "{link}?rate_hz=500&format=csv&mass_kg={mass}&leg_length_m={leg}&gravity={g}"
        ))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(r.headers()["content-type"].to_str().unwrap().starts_with("text/csv"));
    let csv = r.text().await.unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), expected_rows + 1);
    assert!(lines[0].starts_with("t [s]"), "{}", lines[0]);
    assert_eq!(lines[1].split(',').count(), columns.len());

    // Dimensionless by default; too many samples is a 400.
    let t: Value = server.get(&format!("{link}?rate_hz=100")).await.json().await.unwrap();
    assert_eq!(t["scaled"], false);
    assert_eq!(
        t["rows"].as_array().unwrap().len(),
        (period * 100.0 * (1.0 + 1e-12)).floor() as usize + 1
    );
    let p = problem(
        server.get(&format!("{link}?rate_hz=10000&strides=100")).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "rate_hz");
    server.stop().await;
}

fn v0(orbit: &Value, i: usize) -> f64 {
    orbit["orbit"][i].as_f64().unwrap()
}

// ---------------------------------------------------------------------
// Robots in SI units: `POST /v1/gaits` with `robot` and `speed_m_per_s`.

const GRAVITY: f64 = 9.81;
/// Leg (and torso) length of the test robot, m.
const LEG: f64 = 0.3;

/// A 12 kg robot with 0.3 m legs whose dimensionless parameters are the
/// reference model's (k = 10, ks = 20, J = 2, lb = 0.5): 3924 N/m legs
/// swinging at 4.07 Hz, 2.16 kg m^2 of pitch inertia.
fn twelve_kg_robot() -> Value {
    let robot = gaitd_core::robot::Robot::from_params(&gaitd_core::model::ModelParams::default(), 12.0, LEG, GRAVITY);
    json!(robot)
}

fn with_robot_field(name: &str, value: Value) -> Value {
    let mut robot = twelve_kg_robot();
    robot[name] = value;
    robot
}

/// sqrt(g L), m/s per model speed unit.
fn speed_unit() -> f64 {
    (GRAVITY * LEG).sqrt()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn assert_relative(a: f64, b: f64, what: &str) {
    assert!((a - b).abs() <= 1e-9 * b.abs(), "{what}: {a} vs {b}");
}

/// The SI figures of an orbit body are its dimensionless ones scaled by
/// sqrt(L/g) and sqrt(g L).
fn assert_si_figures(orbit: &Value) {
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

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_a_robot_gets_its_orbit_and_trajectory_in_si_units() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let speed_m_per_s = 5.0 * speed_unit();
    let body = json!({"robot": twelve_kg_robot(), "gait": "BG", "speed_m_per_s": speed_m_per_s});

    // A job, whose Location keeps the robot's scaling.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(
        location,
        format!(
            "/v1/jobs/{}?mass_kg=12&leg_length_m=0.3&gravity=9.81",
            job["id"].as_str().unwrap()
        )
    );
    assert_eq!(job["links"]["self"], location.as_str());
    assert_eq!(job["robot"], twelve_kg_robot());
    // The conversion is rounded to 12 digits: exactly the reference model,
    // at exactly apex speed 5.
    assert_eq!(job["parameters_used"], json!(gaitd_core::model::ModelParams::default()));
    assert_eq!(job["speed"], 5.0);
    assert_eq!(f(&job["si"]["requested_speed_m_per_s"]), speed_m_per_s);
    let job = server
        .wait_job(&location, Duration::from_secs(600), |j| {
            status_of(j) != "queued" && status_of(j) != "running"
        })
        .await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    let result = job["links"]["result"].as_str().unwrap();
    assert!(
        result.ends_with("?mass_kg=12&leg_length_m=0.3&gravity=9.81"),
        "{result}"
    );

    // The job's result in SI units.
    let details: Value = server.get(result).await.json().await.unwrap();
    assert_eq!(details["gait"], "BG");
    assert_si_figures(&details);
    assert_relative(f(&details["si"]["speed_m_per_s"]), speed_m_per_s, "apex speed");
    assert_eq!(
        details["parameters_used"],
        json!(gaitd_core::model::ModelParams::default())
    );
    assert_eq!(details["timing"]["scaled"], true);
    assert_relative(
        f(&details["timing"]["period"]),
        f(&details["si"]["period_s"]),
        "timing period",
    );

    // The same request now answers 200 from the cache, in SI units.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let orbit: Value = r.json().await.unwrap();
    assert_eq!(orbit["id"], details["id"]);
    assert_si_figures(&orbit);
    assert_eq!(orbit["robot"], twelve_kg_robot());
    assert_eq!(
        orbit["parameters_used"],
        json!(gaitd_core::model::ModelParams::default())
    );
    assert_eq!(f(&orbit["si"]["requested_speed_m_per_s"]), speed_m_per_s);
    assert_eq!(orbit["links"]["self"], result);

    // Its trajectory link gives SI units with no conversion by the client.
    let link = orbit["links"]["trajectory"].as_str().unwrap();
    assert!(
        link.ends_with("/trajectory?mass_kg=12&leg_length_m=0.3&gravity=9.81"),
        "{link}"
    );
    let t: Value = server.get(&format!("{link}&rate_hz=1000")).await.json().await.unwrap();
    assert_eq!(t["scaled"], true);
    let names: Vec<&str> = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    let col = |name: &str| names.iter().position(|n| *n == name).unwrap();
    assert_eq!(t["columns"][col("t")]["unit"], "s");
    assert_eq!(t["columns"][col("y")]["unit"], "m");
    assert_eq!(t["columns"][col("dx")]["unit"], "m/s");
    let period_s = f(&orbit["si"]["period_s"]);
    assert_relative(f(&t["period"]), period_s, "trajectory period");
    let rows = t["rows"].as_array().unwrap();
    assert_relative(
        f(&rows[0][col("dx")]),
        f(&orbit["si"]["speed_m_per_s"]),
        "dx at the apex",
    );
    assert_relative(f(&rows[0][col("y")]), v0(&orbit, 1) * LEG, "apex height");
    assert_relative(f(&rows[rows.len() - 1][col("t")]), period_s, "last sample time");
    let mean = f(&t["stride_displacement"]) / period_s;
    assert!(
        (mean - f(&orbit["si"]["mean_speed_m_per_s"])).abs() < 1e-6,
        "x(T)/T is the mean speed: {mean}"
    );

    // The robot is the reference model: a request in the model's units
    // shares the cached orbit.
    let r = server.post("/v1/gaits", &json!({"gait": "BG", "speed": 5.0})).await;
    assert_eq!(r.status(), StatusCode::OK);
    let plain: Value = r.json().await.unwrap();
    assert_eq!(plain["id"], orbit["id"]);
    assert!(plain.get("si").is_none() && plain.get("robot").is_none(), "{plain}");
    assert_eq!(
        plain["links"]["trajectory"],
        format!("/v1/orbits/{}/trajectory", orbit["id"])
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn robot_and_model_together_bad_robot_fields_and_out_of_range_speeds_are_problems() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let request =
        |robot: Value, speed_m_per_s: f64| json!({"robot": robot, "gait": "BG", "speed_m_per_s": speed_m_per_s});

    // Fields that do not go together: 422 naming each.
    for (body, fields) in [
        (
            json!({"model": {"k": 10}, "robot": twelve_kg_robot(), "gait": "BG", "speed_m_per_s": 5.0}),
            json!(["model", "robot"]),
        ),
        (
            json!({"model": {}, "robot": twelve_kg_robot(), "gait": "BG", "speed": 5.0}),
            json!(["model", "robot"]),
        ),
        (
            json!({"robot": twelve_kg_robot(), "gait": "BG", "speed": 5.0}),
            json!(["robot", "speed"]),
        ),
        (
            json!({"gait": "BG", "speed_m_per_s": 5.0}),
            json!(["speed_m_per_s", "robot"]),
        ),
        (
            json!({"model": {"k": 10}, "gait": "BG", "speed_m_per_s": 5.0}),
            json!(["speed_m_per_s", "robot"]),
        ),
        (
            json!({"robot": twelve_kg_robot(), "gait": "BG", "speed": 1.0, "speed_m_per_s": 5.0}),
            json!(["speed", "speed_m_per_s"]),
        ),
    ] {
        let p = problem(server.post("/v1/gaits", &body).await, StatusCode::UNPROCESSABLE_ENTITY).await;
        assert_eq!(p["type"], "/problems/conflicting-fields", "{body}");
        assert_eq!(p["fields"], fields, "{body}");
        for field in fields.as_array().unwrap() {
            assert!(
                p["detail"]
                    .as_str()
                    .unwrap()
                    .contains(&format!("`{}`", field.as_str().unwrap())),
                "{p}"
            );
        }
    }

    // A bad robot field: 400 naming `robot.FIELD` and its range.
    for (robot, field, allowed) in [
        (
            with_robot_field("mass_kg", json!(-1.0)),
            "robot.mass_kg",
            "[1e-5, 1e5] kg",
        ),
        (
            with_robot_field("mass_kg", json!("NaN")),
            "robot.mass_kg",
            "[1e-5, 1e5] kg",
        ),
        (
            with_robot_field("mass_kg", json!(null)),
            "robot.mass_kg",
            "[1e-5, 1e5] kg",
        ),
        (
            with_robot_field("mass_kg", json!(1e6)),
            "robot.mass_kg",
            "[1e-5, 1e5] kg",
        ),
        (
            with_robot_field("leg_length_m", json!("0.3")),
            "robot.leg_length_m",
            "[1e-4, 100] m",
        ),
        (
            with_robot_field("gravity", json!(0.0)),
            "robot.gravity",
            "[0.1, 100] m/s^2",
        ),
        (
            with_robot_field("swing_frequency_hz", json!(-4.0)),
            "robot.swing_frequency_hz",
            "[0, 1000] Hz",
        ),
        (
            with_robot_field("com_from_hind_hip_m", json!(0.3)),
            "robot.com_from_hind_hip_m",
            "(0, 0.3) m",
        ),
        (with_robot_field("colour", json!("red")), "robot.colour", "mass_kg"),
        (
            json!({"mass_kg": 12, "leg_length_m": 0.3}),
            "robot.leg_stiffness_n_per_m",
            "N/m",
        ),
        (json!([12, 0.3]), "robot", "mass_kg"),
    ] {
        // A COM outside the torso is wrong given the torso length (422);
        // every other case breaks a field's own rule (400).
        let (status, kind) = if field == "robot.com_from_hind_hip_m" {
            (StatusCode::UNPROCESSABLE_ENTITY, "/problems/inconsistent-input")
        } else {
            (StatusCode::BAD_REQUEST, "/problems/invalid-input")
        };
        let p = problem(server.post("/v1/gaits", &request(robot.clone(), 1.0)).await, status).await;
        assert_eq!(p["type"], kind, "{robot}");
        assert_eq!(p["field"], field, "{robot}");
        assert!(p["allowed"].as_str().unwrap().contains(allowed), "{robot}: {p}");
        assert!(p["detail"].as_str().unwrap().contains(&format!("`{field}`")), "{p}");
    }
    let p = problem(
        server
            .post("/v1/gaits", &json!({"robot": twelve_kg_robot(), "gait": "BG"}))
            .await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "speed_m_per_s");

    // A speed outside [0, 20] once converted: the range in m/s for this
    // robot, 20 sqrt(g L) = 34.3103 m/s.
    let top = format!("{:.4}", 20.0 * speed_unit());
    for speed_m_per_s in [-0.5, 20.0 * speed_unit() * 1.001, 1e300] {
        let p = problem(
            server
                .post("/v1/gaits", &request(twelve_kg_robot(), speed_m_per_s))
                .await,
            StatusCode::UNPROCESSABLE_ENTITY,
        )
        .await;
        assert_eq!(p["field"], "speed_m_per_s");
        let allowed = p["allowed"].as_str().unwrap();
        assert!(allowed.contains(&format!("[0, {top}] m/s")), "{allowed}");
        assert!(
            p["detail"]
                .as_str()
                .unwrap()
                .contains(&format!("= {speed_m_per_s:?} m/s")),
            "{p}"
        );
    }
    // A longer robot has a wider range in m/s: 20 m/s is apex speed 20 / sqrt(9.81 * 1.2).
    let long = json!({"mass_kg": 50, "leg_length_m": 1.2, "leg_stiffness_n_per_m": 4000, "pitch_inertia_kg_m2": 14,
                      "com_from_hind_hip_m": 0.6, "swing_frequency_hz": 2});
    let r = server.post("/v1/gaits", &request(long, 20.0)).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_relative(f(&job["speed"]), 20.0 / (9.81f64 * 1.2).sqrt(), "converted speed");
    assert_relative(
        f(&job["parameters_used"]["leg_stiffness"]),
        4000.0 * 1.2 / (50.0 * 9.81),
        "k",
    );
    assert_relative(f(&job["si"]["speed_m_per_s"]), 20.0, "job speed in m/s");

    // None of the rejected requests started a computation.
    let computing = |j: &Value| status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0);
    server.wait_job(&location, Duration::from_secs(30), computing).await;
    assert_eq!(engine.calls.load(Ordering::SeqCst), 1);
    engine.release.store(true, Ordering::SeqCst);
    server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_absent_gait_of_a_robot_is_reported_in_m_per_s() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    // The stand-in atlas has PF only at PF_ORBIT's apex speed.
    let body = json!({"robot": twelve_kg_robot(), "gait": "PF", "speed_m_per_s": 3.0 * speed_unit()});
    let pf = [PF_ORBIT[0], PF_ORBIT[0]];
    let pf_m_per_s = [PF_ORBIT[0] * speed_unit(), PF_ORBIT[0] * speed_unit()];
    let check = |p: &Value| {
        assert_eq!(p["type"], "/problems/gait-absent");
        assert_eq!(p["field"], "speed_m_per_s");
        assert_eq!(p["intervals"], json!([pf]));
        let si = p["intervals_m_per_s"][0].as_array().unwrap();
        assert_relative(f(&si[0]), pf_m_per_s[0], "interval start");
        assert_relative(f(&si[1]), pf_m_per_s[1], "interval end");
        let detail = p["detail"].as_str().unwrap();
        assert!(
            detail.contains(&format!("{:.4} m/s (apex speed 3)", 3.0 * speed_unit())),
            "{detail}"
        );
        assert!(
            detail.contains(&format!("[{0:.4}, {0:.4}] m/s", pf_m_per_s[0])),
            "{detail}"
        );
    };

    // Before the atlas is known: a job, which fails with the problem in m/s
    // when polled at its Location.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    check(&job["error"]);
    assert_relative(f(&job["si"]["speed_m_per_s"]), 3.0 * speed_unit(), "job speed");
    // Without the scaling the job is in the model's units.
    let plain: Value = server
        .get(location.split('?').next().unwrap())
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(plain["error"]["field"], "speed");
    assert!(plain["error"].get("intervals_m_per_s").is_none(), "{plain}");

    // With the atlas known, at once.
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::UNPROCESSABLE_ENTITY).await;
    check(&p);
    // In the model's units, as before.
    let p = problem(
        server.post("/v1/gaits", &json!({"gait": "PF", "speed": 3.0})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "speed");
    assert_eq!(p["intervals"], json!([pf]));
    assert!(p.get("intervals_m_per_s").is_none(), "{p}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_an_absent_gait_is_422_naming_its_intervals() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let body = json!({"gait": "HG", "speed": 8.0});
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(600), |j| {
            status_of(j) == "failed" || status_of(j) == "succeeded"
        })
        .await;
    assert_eq!(status_of(&job), "failed", "{job}");
    assert_eq!(job["error"]["status"], 422);
    assert_eq!(job["error"]["type"], "/problems/gait-absent");
    // With the atlas known, the answer is immediate.
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(p["field"], "speed");
    let intervals = p["intervals"].as_array().unwrap();
    assert!(!intervals.is_empty(), "HG exists somewhere on the reference model");
    for i in intervals {
        let (a, b) = (i[0].as_f64().unwrap(), i[1].as_f64().unwrap());
        assert!(a <= b && !(a..=b).contains(&8.0));
    }
    assert!(p["detail"].as_str().unwrap().contains("HG"));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_healthz_answers_promptly_while_a_continuation_runs() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    // A model never seen before: its atlas is computed on the blocking pool.
    let r = server
        .post("/v1/gaits", &json!({"model": {"k": 11.0}, "gait": "BE", "speed": 6.0}))
        .await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let started = Instant::now();
    let mut slowest = Duration::ZERO;
    let mut probes_while_running = 0;
    loop {
        let job: Value = server.get(&location).await.json().await.unwrap();
        let status = status_of(&job).to_string();
        if status != "queued" && status != "running" {
            assert_eq!(status, "succeeded", "{job}");
            break;
        }
        if status == "running" {
            let t = Instant::now();
            assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
            slowest = slowest.max(t.elapsed());
            probes_while_running += 1;
        }
        assert!(started.elapsed() < Duration::from_secs(600), "job did not finish");
        tokio::time::sleep(Duration::from_millis(25)).await;
    }
    let job_time = started.elapsed();
    assert!(
        probes_while_running >= 3,
        "the job ran too briefly to probe ({job_time:?})"
    );
    // Relative, not absolute: every probe answered in a small fraction of
    // the time the continuation took.
    assert!(
        slowest * 10 < job_time,
        "slowest /healthz {slowest:?} during a {job_time:?} job"
    );
    server.stop().await;
}

// ---------------------------------------------------------------------
// Loci: `POST /v1/models/{model_id}/loci`, a bifurcation point followed
// over a model parameter.

/// The reference model's id, created by asking for a gait on it (a job:
/// the model exists from then on).
async fn reference_model(server: &Server) -> (String, String) {
    let r = server.post("/v1/gaits", &json!({"gait": "BG", "speed": 5.0})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    (job["model_id"].as_str().unwrap().to_string(), location)
}

fn loci_path(model_id: &str) -> String {
    format!("/v1/models/{model_id}/loci")
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn bad_locus_requests_are_problems_naming_the_field() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let (model_id, gait_job) = reference_model(&server).await;
    let path = loci_path(&model_id);
    let good = json!({"point": "A", "parameter": "lb", "from": 0.49, "to": 0.51, "step": 0.005});
    let with = |field: &str, value: Value| {
        let mut body = good.clone();
        body[field] = value;
        body
    };

    // An unknown model: 404 on every locus route.
    problem(
        server.post(&loci_path("0123456789abcdef"), &good).await,
        StatusCode::NOT_FOUND,
    )
    .await;
    problem(server.get(&loci_path("0123456789abcdef")).await, StatusCode::NOT_FOUND).await;
    problem(
        server.get(&format!("{}/1", loci_path("0123456789abcdef"))).await,
        StatusCode::NOT_FOUND,
    )
    .await;
    problem(server.get(&format!("{path}/1")).await, StatusCode::NOT_FOUND).await;
    problem(server.get(&format!("{path}/x")).await, StatusCode::BAD_REQUEST).await;

    // An unknown parameter: its allowed names, readable and symbols.
    let p = problem(
        server.post(&path, &with("parameter", json!("colour"))).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "parameter");
    let allowed = p["allowed"].as_str().unwrap();
    for name in [
        "leg_stiffness (k)",
        "com_from_hind_hip (lb)",
        "stiffness_ratio (kr)",
        "pitch_inertia (J)",
    ] {
        assert!(allowed.contains(name), "{allowed}");
    }
    assert!(p["detail"].as_str().unwrap().contains("colour"), "{p}");

    // An interval that does not contain the model's lb = 0.5: the end to
    // move, both fields, and the range.
    for (from, to, field, allowed) in [(0.51, 0.6, "from", "<= 0.5"), (0.4, 0.49, "to", ">= 0.5")] {
        let body = json!({"point": "A", "parameter": "lb", "from": from, "to": to});
        let p = problem(server.post(&path, &body).await, StatusCode::UNPROCESSABLE_ENTITY).await;
        assert_eq!(p["type"], "/problems/inconsistent-input");
        assert_eq!(p["field"], field, "{p}");
        assert_eq!(p["fields"], json!(["from", "to"]));
        let text = p["allowed"].as_str().unwrap();
        assert!(text.contains(allowed) && text.contains("(0, 1)"), "{text}");
        assert!(p["detail"].as_str().unwrap().contains("com_from_hind_hip = 0.5"), "{p}");
    }
    // Reversed, or an end that is not a valid model: rules about the
    // parameter named in another field, so 422.
    let p = problem(
        server.post(&path, &with("from", json!(0.6))).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "to");
    let p = problem(
        server.post(&path, &with("to", json!(1.2))).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "to");
    assert!(p["allowed"].as_str().unwrap().contains("(0, 1)"), "{p}");
    let body = json!({"point": "A", "parameter": "k", "from": -1.0, "to": 11.0});
    let p = problem(server.post(&path, &body).await, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert_eq!(p["field"], "from");
    assert!(p["allowed"].as_str().unwrap().contains("> 0"), "{p}");

    // Steps: positive (the spec says so: 400), and at most 400 points
    // over the interval (422).
    for (step, status) in [
        (json!(0.0), StatusCode::BAD_REQUEST),
        (json!(-0.005), StatusCode::BAD_REQUEST),
        (json!(1e-5), StatusCode::UNPROCESSABLE_ENTITY),
    ] {
        let p = problem(server.post(&path, &with("step", step.clone())).await, status).await;
        assert_eq!(p["field"], "step", "{step}");
        assert!(p["allowed"].as_str().unwrap().contains("400 points"), "{p}");
    }

    // Points that are not labels; NaN, strings, missing and unknown fields.
    for point in [json!(""), json!("A; DROP TABLE loci"), json!("x".repeat(100))] {
        let p = problem(server.post(&path, &with("point", point)).await, StatusCode::BAD_REQUEST).await;
        assert_eq!(p["field"], "point");
    }
    let raw = r#"{"point": "A", "parameter": "lb", "from": NaN, "to": 0.51}"#;
    assert_eq!(
        problem(server.post_raw(&path, raw).await, StatusCode::BAD_REQUEST).await["type"],
        "/problems/malformed-body"
    );
    let raw = r#"{"point": "A", "parameter": "lb", "from": 0.49, "to": 1e999}"#;
    problem(server.post_raw(&path, raw).await, StatusCode::BAD_REQUEST).await;
    problem(
        server.post(&path, &with("from", json!("0.49"))).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    problem(
        server.post(&path, &with("parameter", json!(3))).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    let p = problem(
        server
            .post(&path, &json!({"point": "A", "parameter": "lb", "from": 0.49}))
            .await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("`to`"), "{p}");
    let p = problem(
        server.post(&path, &with("colour", json!(1))).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("colour"), "{p}");
    for body in ["", "null", "[]", "{", r#"{"point": null}"#, "\u{feff}{}"] {
        let r = server.post_raw(&path, body).await;
        assert!(r.status().is_client_error(), "{body}: {}", r.status());
        assert_eq!(r.headers()["content-type"], "application/problem+json", "{body}");
    }

    // None of them made a job or a locus.
    let list: Value = server.get(&path).await.json().await.unwrap();
    assert_eq!(list, json!({"model_id": model_id, "loci": []}));
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", db.display()))
        .await
        .unwrap();
    let (jobs,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM jobs")
        .fetch_one(&pool)
        .await
        .unwrap();
    pool.close().await;
    assert_eq!(jobs, 1, "only the gait job");
    assert_eq!(engine.calls.load(Ordering::SeqCst), 1);
    engine.release.store(true, Ordering::SeqCst);
    server
        .wait_job(&gait_job, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_locus_is_a_job_shared_by_identical_requests_with_progress_and_cancel() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let (model_id, gait_job) = reference_model(&server).await;
    server
        .wait_job(&gait_job, Duration::from_secs(30), |j| status_of(j) == "running")
        .await;

    // Queued behind the gait job (one worker); the request is normalised.
    let r = server
        .post(
            &loci_path(&model_id),
            &json!({"point": "a", "parameter": "lb", "from": 0.45, "to": 0.55}),
        )
        .await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(location, format!("/v1/jobs/{}", job["id"].as_str().unwrap()));
    assert_eq!(job["kind"], "locus");
    assert_eq!(job["status"], "queued");
    assert_eq!(job["model_id"], model_id.as_str());
    assert_eq!(job["locus"]["point"], "A");
    assert_eq!(job["locus"]["parameter"], "com_from_hind_hip");
    assert_eq!((f(&job["locus"]["from"]), f(&job["locus"]["to"])), (0.45, 0.55));
    assert_eq!(
        f(&job["locus"]["step"]),
        (0.55 - 0.45) / 20.0,
        "the default step, made explicit"
    );
    assert!(job["result_locus"].is_null() && job.get("gait").is_none(), "{job}");

    // The same request spelled otherwise shares the job; another step is
    // another job.
    let same =
        json!({"point": "A", "parameter": "com_from_hind_hip", "from": 0.45, "to": 0.55, "step": (0.55 - 0.45) / 20.0});
    let again: Value = server.post(&loci_path(&model_id), &same).await.json().await.unwrap();
    assert_eq!(again["id"], job["id"]);
    let other = json!({"point": "A", "parameter": "lb", "from": 0.45, "to": 0.55, "step": 0.01});
    let other: Value = server.post(&loci_path(&model_id), &other).await.json().await.unwrap();
    assert_ne!(other["id"], job["id"]);
    let other_location = format!("/v1/jobs/{}", other["id"].as_str().unwrap());
    // A gait job shows its kind too.
    let gait: Value = server.get(&gait_job).await.json().await.unwrap();
    assert_eq!(
        (gait["kind"].as_str(), gait["gait"].as_str()),
        (Some("gait"), Some("BG"))
    );

    // With the gait job cancelled, the locus job computes the model's
    // atlas, which is the first half of its progress.
    assert_eq!(server.cancel(&gait_job).await.status(), StatusCode::ACCEPTED);
    let computing = |j: &Value| status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0);
    let running = server.wait_job(&location, Duration::from_secs(30), computing).await;
    assert_eq!(running["progress"]["current"], "atlas: branch 0 (PF)");
    assert_eq!(running["progress"]["fraction"], 0.25);
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "computing");
    assert_eq!(model["links"]["loci"], loci_path(&model_id));

    // Cancelled with the jobs' route, queued and running alike.
    assert_eq!(server.cancel(&other_location).await.status(), StatusCode::OK);
    let r = server.cancel(&location).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "cancelled")
        .await;
    assert!(job["error"].is_null() && job["links"]["result"].is_null(), "{job}");
    let list: Value = server.get(&loci_path(&model_id)).await.json().await.unwrap();
    assert_eq!(list["loci"], json!([]));
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_unknown_point_is_422_listing_the_labels_at_once_or_in_the_job() {
    let (_dir, db) = temp_db();
    // Before the atlas is known: a job. Stopped while it waits, it is
    // resumed at the next start and fails when the atlas shows no such
    // point.
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let (model_id, _) = reference_model(&server).await;
    let body = json!({"point": "Z", "parameter": "lb", "from": 0.49, "to": 0.51, "step": 0.005});
    let r = server.post(&loci_path(&model_id), &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    server.stop().await;

    // The stand-in atlas has one point, A.
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    assert_eq!(job["kind"], "locus");
    let check = |p: &Value| {
        assert_eq!(p["status"], 422);
        assert_eq!(p["type"], "/problems/unknown-point");
        assert_eq!(p["field"], "point");
        assert_eq!(p["labels"], json!(["A"]));
        assert_eq!(p["allowed"], "one of A");
        let detail = p["detail"].as_str().unwrap();
        assert!(detail.contains("`Z`") && detail.contains("it has A"), "{detail}");
    };
    check(&job["error"]);

    // With the atlas known, at once, and no job.
    let r = server.post(&loci_path(&model_id), &body).await;
    check(&problem(r, StatusCode::UNPROCESSABLE_ENTITY).await);
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "ready");
    let list: Value = server.get(&loci_path(&model_id)).await.json().await.unwrap();
    assert_eq!(list["loci"], json!([]));
    server.stop().await;
}

/// The points of a locus with their parameter value and speed.
fn locus_points(locus: &Value) -> Vec<(f64, f64, f64)> {
    let points = locus["points"]
        .as_array()
        .unwrap_or_else(|| panic!("no points: {locus}"));
    points
        .iter()
        .map(|p| (f(&p["value"]), f(&p["speed"]), f(&p["max_abs_residual"])))
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_the_locus_of_a_over_lb_is_computed_cached_and_listed_while_healthz_answers() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    // The model's atlas is computed by the gait job; the locus job uses it.
    let (model_id, _) = reference_model(&server).await;
    let body = json!({"point": "A", "parameter": "lb", "from": 0.49, "to": 0.51, "step": 0.005});
    let r = server.post(&loci_path(&model_id), &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();

    // Poll, probing /healthz while the locus is followed.
    let started = Instant::now();
    let (mut slowest, mut probes, mut progress_seen) = (Duration::ZERO, 0, false);
    let job = loop {
        let job: Value = server.get(&location).await.json().await.unwrap();
        let status = status_of(&job).to_string();
        if status != "queued" && status != "running" {
            break job;
        }
        if status == "running" {
            let fraction = f(&job["progress"]["fraction"]);
            assert!((0.0..=1.0).contains(&fraction), "{job}");
            // The locus's own messages name the point (the atlas's are
            // the gait job's, before).
            progress_seen |= fraction > 0.0 && job["progress"]["current"].as_str().unwrap().starts_with('A');
            let t = Instant::now();
            assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
            slowest = slowest.max(t.elapsed());
            probes += 1;
        }
        assert!(started.elapsed() < Duration::from_secs(600), "job did not finish");
        tokio::time::sleep(Duration::from_millis(25)).await;
    };
    let job_time = started.elapsed();
    assert_eq!(status_of(&job), "succeeded", "{job}");
    assert!(probes >= 3, "the job ran too briefly to probe ({job_time:?})");
    assert!(
        slowest * 10 < job_time,
        "slowest /healthz {slowest:?} during a {job_time:?} job"
    );
    assert!(progress_seen, "the locus's progress was shown while it ran");
    let result = job["links"]["result"].as_str().unwrap().to_string();
    assert_eq!(result, format!("{}/{}", loci_path(&model_id), job["result_locus"]));

    let r = server.get(&result).await;
    assert_eq!(r.status(), StatusCode::OK);
    let locus: Value = r.json().await.unwrap();
    assert_eq!(
        locus["request"],
        json!({"point": "A", "parameter": "com_from_hind_hip", "from": 0.49, "to": 0.51, "step": 0.005})
    );
    assert_eq!(
        locus["parameters_used"],
        json!(gaitd_core::model::ModelParams::default())
    );
    assert_eq!(locus["links"]["self"], result.as_str());
    let loci = locus["loci"].as_array().unwrap();
    assert!(loci.len() >= 2, "A is followed as two pitchforks: {locus}");
    for l in loci {
        assert_eq!(l["label"], "A");
        assert_eq!(l["parameter"], "com_from_hind_hip");
        assert!(l["breaking"]["into"].is_string() && l["ends"].is_array(), "{l}");
        let points = locus_points(l);
        assert!(points.len() >= 2, "{l}");
        // A itself (a curve may cross lb = 0.5 again elsewhere).
        let at_a = points
            .iter()
            .any(|p| (p.0 - 0.5).abs() < 1e-12 && (p.1 - 4.434).abs() <= 0.005);
        assert!(at_a, "no point at lb = 0.5, speed 4.434: {points:?}");
        for &(value, speed, residual) in &points {
            assert!((0.49 - 1e-12..=0.51 + 1e-12).contains(&value), "{value}");
            assert!(
                residual <= 1e-9,
                "max |residual| {residual} at lb = {value} (speed {speed})"
            );
        }
        assert_eq!(l["points"][0]["orbit"].as_array().unwrap().len(), 22);
    }

    // The same request, spelled otherwise, is answered from the cache.
    let same = json!({"point": "a", "parameter": "com_from_hind_hip", "from": 0.49, "to": 0.51, "step": 0.005});
    let r = server.post(&loci_path(&model_id), &same).await;
    assert_eq!(r.status(), StatusCode::OK);
    let cached: Value = r.json().await.unwrap();
    assert_eq!(cached, locus);

    // Listed with the model.
    let list: Value = server.get(&loci_path(&model_id)).await.json().await.unwrap();
    let listed = list["loci"].as_array().unwrap();
    assert_eq!(listed.len(), 1);
    assert_eq!(listed[0]["id"], locus["id"]);
    assert_eq!(listed[0]["request"], locus["request"]);
    assert_eq!(listed[0]["links"]["self"], result.as_str());
    assert!(
        listed[0]["created_at"].is_string() && listed[0].get("loci").is_none(),
        "{list}"
    );
    let metrics = server.get("/metrics").await.text().await.unwrap();
    assert!(metrics.contains("gaitd_locus_seconds_bucket"), "{metrics}");
    server.stop().await;
}

/// A client that opens a new connection for every request: the server
/// closes a connection after rejecting an over-long body (413) while the
/// client may still be writing it, and a pooled client would then send
/// the next request into that closed connection (a flaky broken pipe).
fn fresh_connections() -> Client {
    Client::builder()
        .pool_max_idle_per_host(0)
        .build()
        .expect("a plain HTTP client")
}

// ---------------------------------------------------------------------
// Hardening (issue #10): extreme inputs, cancellation and deadlines of
// every phase, a bounded queue, persisted cancellation, readiness.

/// An engine that ignores cancellation for up to `seconds` (a computation
/// that does not check its observer), then fails.
struct StubbornEngine {
    seconds: u64,
}

impl Engine for StubbornEngine {
    fn atlas(&self, _model: &Model, _observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        std::thread::sleep(Duration::from_secs(self.seconds));
        Err(AtlasError::NoSeed("the stubborn engine gave up".into()))
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn extreme_models_get_a_4xx_naming_the_field_and_the_server_keeps_serving() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    for (model, field) in [
        (json!({"k": 1e308}), "leg_stiffness"),
        (json!({"k": 9e307}), "leg_stiffness"),
        (json!({"kr": 1e-320}), "stiffness_ratio"),
        (json!({"J": 1e-310}), "pitch_inertia"),
        (json!({"l": 1e-200}), "leg_length"),
        (json!({"l": 1e308}), "leg_length"),
    ] {
        let r = server
            .post("/v1/gaits", &json!({"model": model, "gait": "BG", "speed": 5.0}))
            .await;
        // Each value is in its own range; a quantity derived from it is
        // not: well formed, inconsistent.
        let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
        assert_eq!(p["type"], "/problems/inconsistent-input", "{model}: {p}");
        assert_eq!(p["field"], format!("model.{field}"), "{model}: {p}");
        let detail = p["detail"].as_str().unwrap();
        assert!(detail.contains(field), "{model}: {p}");
        // The number is printed short (1e308, not 309 digits).
        assert!(detail.len() < 300, "{model}: {p}");
    }
    // A long gait name is quoted as a short prefix only.
    let long = "X".repeat(60_000);
    let r = server.post("/v1/gaits", &json!({"gait": long, "speed": 5.0})).await;
    let p = problem(r, StatusCode::BAD_REQUEST).await;
    assert!(
        p["detail"].as_str().unwrap().len() < 600,
        "{}",
        p["detail"].as_str().unwrap().len()
    );
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    server.stop().await;
}

/// Polls a job until it has the status, and how long that took.
async fn time_until(server: &Server, location: &str, status: &str, limit: Duration) -> Duration {
    let start = Instant::now();
    server.wait_job(location, limit, |j| status_of(j) == status).await;
    start.elapsed()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_stiff_model_in_its_seed_phase_is_stopped_by_cancel_and_by_the_time_limit() {
    let (_dir, db) = temp_db();
    // k = 1e20: valid, but a stride of it is far too stiff to integrate;
    // the seed scan runs into the integrator's step bound each time.
    let body = json!({"model": {"k": 1e20}, "gait": "BG", "speed": 5.0});
    let server = Server::start(&db, real_engine()).await;
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    server
        .wait_job(&location, Duration::from_secs(30), |j| {
            status_of(j) == "running" && j["progress"]["current"].as_str().is_some_and(|c| c.contains("seed"))
        })
        .await;
    assert_eq!(server.cancel(&location).await.status(), StatusCode::ACCEPTED);
    let took = time_until(&server, &location, "cancelled", Duration::from_secs(30)).await;
    assert!(
        took < Duration::from_secs(1),
        "cancel took {took:?} to stop the seed phase"
    );
    server.stop().await;

    let (_dir, db) = temp_db();
    let server = Server::start_with(&db, real_engine(), |c| c.job_timeout_secs = 1).await;
    let r = server.post("/v1/gaits", &body).await;
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let took = time_until(&server, &location, "failed", Duration::from_secs(30)).await;
    // The 1 s limit, then within 1 s of it.
    assert!(
        took < Duration::from_secs(2),
        "the 1 s time limit took {took:?} to stop the job"
    );
    let job: Value = server.get(&location).await.json().await.unwrap();
    assert!(job["error"]["detail"].as_str().unwrap().contains("time limit"), "{job}");
    server.stop().await;
}

/// A store with a solved PF orbit of the reference model cached.
async fn store_with_a_cached_orbit(db: &Path) -> Value {
    let store = gaitd::store::Store::open(db).await.unwrap();
    let params = gaitd_core::model::ModelParams::default();
    let id = store.upsert_model(&params).await.unwrap();
    let orbit = reference_orbit(&params.build().unwrap());
    store.insert_solved(&id, PF_ORBIT[0], &[(0, orbit)]).await.unwrap();
    store.close().await;
    json!({"gait": "PF", "speed": PF_ORBIT[0]})
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_flood_of_new_models_is_refused_past_the_queue_bound_while_cached_answers_flow() {
    let (_dir, db) = temp_db();
    let cached = store_with_a_cached_orbit(&db).await;
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| c.max_pending_jobs = 8).await;
    let (mut accepted, mut refused) = (0, 0);
    for i in 0..200 {
        let body = json!({"model": {"J": 1.0 + i as f64 / 1000.0}, "gait": "BG", "speed": 5.0});
        let r = server.post("/v1/gaits", &body).await;
        match r.status() {
            StatusCode::ACCEPTED => accepted += 1,
            StatusCode::SERVICE_UNAVAILABLE => {
                let retry: u64 = r.headers()["retry-after"].to_str().unwrap().parse().unwrap();
                assert!(retry > 0);
                let p = problem(r, StatusCode::SERVICE_UNAVAILABLE).await;
                assert_eq!(p["type"], "/problems/overloaded", "{p}");
                refused += 1;
            }
            other => panic!("request {i}: {other}"),
        }
        if i % 50 == 0 {
            // Cached answers keep coming.
            assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
        }
    }
    assert_eq!((accepted, refused), (8, 192));
    // Readiness says why.
    let ready = problem(server.get("/readyz").await, StatusCode::SERVICE_UNAVAILABLE).await;
    assert_eq!(ready["jobs_pending"], 8);
    assert!(ready["detail"].as_str().unwrap().contains("queue is full"), "{ready}");
    assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cancelled_job_stays_cancelled_across_a_restart() {
    let (_dir, db) = temp_db();
    // The computation does not notice the cancel before the server stops.
    let server = Server::start(&db, Arc::new(StubbornEngine { seconds: 8 })).await;
    let r = server.post("/v1/gaits", &json!({"gait": "PF", "speed": 1.0})).await;
    let location = r.headers()["location"].to_str().unwrap().to_string();
    server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "running")
        .await;
    assert_eq!(server.cancel(&location).await.status(), StatusCode::ACCEPTED);
    server.stop().await;
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let job: Value = server.get(&location).await.json().await.unwrap();
    assert_eq!(status_of(&job), "cancelled", "{job}");
    tokio::time::sleep(Duration::from_millis(200)).await;
    assert_eq!(engine.calls.load(Ordering::SeqCst), 0, "a cancelled job ran again");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn models_abandoned_before_their_atlas_are_deleted_with_their_jobs_after_the_retention() {
    let (_dir, db) = temp_db();
    let cached = store_with_a_cached_orbit(&db).await;
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| c.job_retention_hours = 0).await;
    let mut abandoned = Vec::new();
    for j in [1.5, 1.6, 1.7] {
        let r = server
            .post("/v1/gaits", &json!({"model": {"J": j}, "gait": "BG", "speed": 5.0}))
            .await;
        assert_eq!(r.status(), StatusCode::ACCEPTED);
        let location = r.headers()["location"].to_str().unwrap().to_string();
        let job: Value = r.json().await.unwrap();
        let model = format!("/v1/models/{}", job["model_id"].as_str().unwrap());
        assert_eq!(server.get(&model).await.status(), StatusCode::OK);
        server
            .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "running")
            .await;
        assert!(server.cancel(&location).await.status().is_success());
        // Cancelled, or already pruned: with a retention of 0 h the job's
        // own end may delete it.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            let r = server.get(&location).await;
            if r.status() == StatusCode::NOT_FOUND {
                break;
            }
            let job: Value = r.json().await.unwrap();
            if status_of(&job) == "cancelled" {
                break;
            }
            assert!(Instant::now() < deadline, "job not cancelled: {job}");
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
        abandoned.push((location, model));
        // Past the retention (0 h) by a clear margin of the clock's
        // millisecond resolution.
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    // The last job's end pruned the first two models and their jobs.
    for (location, model) in &abandoned[..2] {
        problem(server.get(model).await, StatusCode::NOT_FOUND).await;
        problem(server.get(location).await, StatusCode::NOT_FOUND).await;
    }
    // A model with cached orbits is kept, and answers from its cache.
    assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
    server.stop().await;
    // With the default retention a cancelled job and its model stay.
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server
        .post("/v1/gaits", &json!({"model": {"J": 1.8}, "gait": "BG", "speed": 5.0}))
        .await;
    let location = r.headers()["location"].to_str().unwrap().to_string();
    assert!(server.cancel(&location).await.status().is_success());
    server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "cancelled")
        .await;
    tokio::time::sleep(Duration::from_millis(50)).await;
    server.stop().await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let job: Value = server.get(&location).await.json().await.unwrap();
    assert_eq!(status_of(&job), "cancelled", "{job}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn past_its_posts_per_minute_a_client_gets_429_with_retry_after_and_reads_stay_open() {
    let (_dir, db) = temp_db();
    let cached = store_with_a_cached_orbit(&db).await;
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| c.posts_per_minute = 3).await;
    for _ in 0..3 {
        assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
    }
    let r = server.post("/v1/gaits", &cached).await;
    let retry: u64 = r.headers()["retry-after"].to_str().unwrap().parse().unwrap();
    assert!((1..=20).contains(&retry), "Retry-After {retry}");
    let p = problem(r, StatusCode::TOO_MANY_REQUESTS).await;
    assert_eq!(p["type"], "/problems/rate-limited", "{p}");
    // Reads are not limited.
    for _ in 0..10 {
        assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    }
    server.stop().await;
    // Without the setting there is no limit.
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    for _ in 0..20 {
        assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn readiness_fails_on_a_database_that_refuses_writes_while_liveness_and_cached_answers_hold() {
    let (_dir, db) = temp_db();
    let cached = store_with_a_cached_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server.get("/readyz").await;
    assert_eq!(r.status(), StatusCode::OK);
    let ready: Value = r.json().await.unwrap();
    assert_eq!(ready["ready"], true);
    assert_eq!(ready["database_writable"], true);
    // The tests run as root, whom file modes do not stop, so the database
    // is made to refuse writes from inside: every insert fails.
    let pool = sqlx::SqlitePool::connect(&format!("sqlite://{}", db.display()))
        .await
        .unwrap();
    for table in ["health", "models", "jobs", "orbits"] {
        sqlx::query(&format!(
            "CREATE TRIGGER refuse_{table} BEFORE INSERT ON {table} BEGIN SELECT RAISE(ABORT, 'attempt to write a readonly database'); END"
        ))
        .execute(&pool)
        .await
        .unwrap();
    }
    pool.close().await;
    let r = server.get("/readyz").await;
    assert_eq!(r.status(), StatusCode::SERVICE_UNAVAILABLE);
    assert!(r.headers().contains_key("retry-after"));
    let ready = problem(r, StatusCode::SERVICE_UNAVAILABLE).await;
    assert_eq!(ready["type"], "/problems/not-ready");
    assert_eq!(ready["ready"], false);
    assert_eq!(ready["database_writable"], false, "{ready}");
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    // A cached answer needs no write.
    assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
    // New work cannot be recorded: a 5xx problem, not a hang.
    let r = server
        .post("/v1/gaits", &json!({"model": {"J": 2.5}, "gait": "PF", "speed": 1.0}))
        .await;
    assert!(r.status().is_server_error(), "{}", r.status());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_atlas_is_answered_from_the_store_without_computing_again() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    engine.release.store(true, Ordering::SeqCst);
    let server = Server::start(&db, engine.clone()).await;
    let body = json!({"model": {"J": 2.5}, "gait": "PF", "speed": 1.0});
    let r = server.post("/v1/gaits", &body).await;
    let location = r.headers()["location"].to_str().unwrap().to_string();
    server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    assert_eq!(engine.calls.load(Ordering::SeqCst), 1);
    // The same model again (another gait): the stored failure at once.
    let r = server
        .post("/v1/gaits", &json!({"model": {"J": 2.5}, "gait": "BG", "speed": 2.0}))
        .await;
    let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
    assert!(p["detail"].as_str().unwrap().contains("could not be computed"), "{p}");
    assert_eq!(engine.calls.load(Ordering::SeqCst), 1);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn with_an_api_token_posts_need_it_and_reads_stay_open() {
    let (_dir, db) = temp_db();
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| {
        c.api_token = Some("s3cret-token".into())
    })
    .await;
    let body = json!({"gait": "PF", "speed": 1.0});
    // Without the token, and with a wrong one: 401 problem+json.
    let r = server.post("/v1/gaits", &body).await;
    assert_eq!(r.headers()["www-authenticate"], "Bearer");
    let p = problem(r, StatusCode::UNAUTHORIZED).await;
    assert_eq!(p["type"], "/problems/unauthorized");
    let r = server
        .client
        .post(server.url("/v1/gaits"))
        .bearer_auth("s3cret-tokeX")
        .json(&body)
        .send()
        .await
        .unwrap();
    problem(r, StatusCode::UNAUTHORIZED).await;
    // With it: the job.
    let r = server
        .client
        .post(server.url("/v1/gaits"))
        .bearer_auth("s3cret-token")
        .json(&body)
        .send()
        .await
        .unwrap();
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    // Reads need no token.
    assert_eq!(server.get(&location).await.status(), StatusCode::OK);
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    // Cancelling needs it.
    problem(server.cancel(&location).await, StatusCode::UNAUTHORIZED).await;
    let r = server
        .client
        .post(server.url(&format!("{location}/cancel")))
        .bearer_auth("s3cret-token")
        .send()
        .await
        .unwrap();
    assert!(r.status().is_success(), "{}", r.status());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_header_connection_is_closed_after_the_header_timeout() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let (_dir, db) = temp_db();
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| c.header_read_timeout_secs = 1).await;
    let addr = server.addr();
    for partial in ["GET /healthz HTTP/1.1\r\nHost: x\r\n", ""] {
        let mut stream = tokio::net::TcpStream::connect(&addr).await.unwrap();
        stream.write_all(partial.as_bytes()).await.unwrap();
        let start = Instant::now();
        // The server answers (408) or closes; either way the read ends.
        let mut buf = Vec::new();
        let read = tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut buf)).await;
        assert!(read.is_ok(), "{partial:?}: the connection was still open after 10 s");
        let took = start.elapsed();
        assert!(
            took >= Duration::from_millis(900),
            "{partial:?}: closed after {took:?}, before the timeout"
        );
    }
    // Meanwhile a normal request is served.
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_chunked_body_over_the_limit_is_the_same_problem_as_an_announced_one() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    // Announced: Content-Length over the limit.
    let big = format!("{{\"gait\": \"{}\", \"speed\": 1.0}}", "x".repeat(200_000));
    let announced = problem(server.post_raw("/v1/gaits", &big).await, StatusCode::PAYLOAD_TOO_LARGE).await;
    // Chunked: the length is found while reading.
    let addr = server.addr();
    let mut stream = tokio::net::TcpStream::connect(&addr).await.unwrap();
    let head = "POST /v1/gaits HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n";
    stream.write_all(head.as_bytes()).await.unwrap();
    let chunk = "x".repeat(16 * 1024);
    for _ in 0..13 {
        // The server may answer and close before it has read it all.
        if stream
            .write_all(format!("{:x}\r\n{chunk}\r\n", chunk.len()).as_bytes())
            .await
            .is_err()
        {
            break;
        }
    }
    let _ = stream.write_all(b"0\r\n\r\n").await;
    let mut response = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut response)).await;
    let text = String::from_utf8_lossy(&response);
    assert!(text.starts_with("HTTP/1.1 413"), "{text}");
    assert!(text.contains(announced["type"].as_str().unwrap()), "{text}");
    assert_eq!(announced["type"], "/problems/body-too-large");
    server.stop().await;
}

/// Resident set size of this process, in bytes (Linux).
fn rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clients_that_never_read_a_large_trajectory_do_not_grow_memory() {
    use tokio::io::AsyncWriteExt;
    let (_dir, db) = temp_db();
    let cached = store_with_a_cached_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let orbit: Value = server.post("/v1/gaits", &cached).await.json().await.unwrap();
    let path = format!("/v1/orbits/{}/trajectory?rate_hz=10000&strides=3", orbit["id"]);
    // One client that reads: the streamed document is whole and parses.
    let r = server.get(&path).await;
    assert_eq!(r.status(), StatusCode::OK);
    let text = r.text().await.unwrap();
    let size = text.len();
    let body: Value = serde_json::from_str(&text).unwrap();
    let rows = body["rows"].as_array().unwrap();
    assert!(rows.len() > 40_000, "{} rows", rows.len());
    assert_eq!(
        rows[0].as_array().unwrap().len(),
        body["columns"].as_array().unwrap().len()
    );
    let csv = server.get(&format!("{path}&format=csv")).await.text().await.unwrap();
    assert_eq!(csv.lines().count(), rows.len() + 1);
    drop((text, body, csv));
    // Fifty that ask for it and never read.
    let before = rss_bytes();
    let addr = server.addr();
    let mut idle = Vec::new();
    for _ in 0..50 {
        let mut stream = tokio::net::TcpStream::connect(&addr).await.unwrap();
        let request = format!("GET {path} HTTP/1.1\r\nHost: x\r\n\r\n");
        stream.write_all(request.as_bytes()).await.unwrap();
        idle.push(stream);
    }
    tokio::time::sleep(Duration::from_secs(3)).await;
    let grown = rss_bytes().saturating_sub(before);
    eprintln!(
        "a {} MB trajectory, 50 clients that do not read: RSS grew by {} MB",
        size >> 20,
        grown >> 20
    );
    assert!(grown < 200 << 20, "RSS grew by {} MB", grown >> 20);
    // The server still answers.
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    drop(idle);
    server.stop().await;
}
