//! Operational routes and policy: liveness, metrics, readiness, the API
//! token.

use crate::harness::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn healthz_answers_and_creates_the_database() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server.get("/healthz").await;
    assert_eq!(r.status(), StatusCode::OK);
    let body: Value = r.json().await.unwrap();
    assert_eq!(body["status"], "ok");
    if postgres_server().is_none() {
        assert!(db.exists(), "the SQLite file is created on first start");
    } else {
        let pool = raw_pool(&db).await;
        let tables: i64 = sqlx::query_scalar("SELECT COUNT(*) FROM models")
            .fetch_one(&pool)
            .await
            .unwrap();
        assert_eq!(tables, 0, "the schema is made on first start");
        pool.close().await;
    }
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
    let pool = raw_pool(&db).await;
    if postgres_server().is_some() {
        sqlx::query(
            "CREATE FUNCTION refuse() RETURNS trigger AS $$ BEGIN \
             RAISE EXCEPTION 'attempt to write a readonly database'; END $$ LANGUAGE plpgsql",
        )
        .execute(&pool)
        .await
        .unwrap();
    }
    for table in ["health", "models", "jobs", "orbits"] {
        let trigger = if postgres_server().is_some() {
            format!("CREATE TRIGGER refuse_{table} BEFORE INSERT OR UPDATE ON {table} FOR EACH ROW EXECUTE FUNCTION refuse()")
        } else {
            format!(
                "CREATE TRIGGER refuse_{table} BEFORE INSERT ON {table} BEGIN SELECT RAISE(ABORT, 'attempt to write a readonly database'); END"
            )
        };
        sqlx::query(&trigger).execute(&pool).await.unwrap();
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
        .send(
            reqwest::Method::POST,
            "/v1/gaits",
            &[
                ("authorization", "Bearer s3cret-tokeX"),
                ("content-type", "application/json"),
            ],
            body.to_string(),
        )
        .await;
    problem(r, StatusCode::UNAUTHORIZED).await;
    // With it: the job.
    let r = server
        .send(
            reqwest::Method::POST,
            "/v1/gaits",
            &[
                ("authorization", "Bearer s3cret-token"),
                ("content-type", "application/json"),
            ],
            body.to_string(),
        )
        .await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    // Reads need no token.
    assert_eq!(server.get(&location).await.status(), StatusCode::OK);
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    // Cancelling needs it.
    problem(server.cancel(&location).await, StatusCode::UNAUTHORIZED).await;
    let r = server
        .send(
            reqwest::Method::POST,
            &format!("{location}/cancel"),
            &[("authorization", "Bearer s3cret-token")],
            "",
        )
        .await;
    assert!(r.status().is_success(), "{}", r.status());
    server.stop().await;
}
