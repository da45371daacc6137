//! Design sweeps: `POST /v1/sweeps`, `GET /v1/sweeps/{id}` (JSON and CSV)
//! and `POST /v1/sweeps/{id}/cancel`: refusals that name the field, each
//! point an atlas job whose row is the core's own summary, the same points
//! as the same sweep, cancel and re-queue, and sweep points that neither
//! count in the job queue's bound nor hold up other jobs.

use crate::harness::*;

/// Polls a sweep until no point is queued or running.
async fn wait_sweep(server: &Server, location: &str, timeout: Duration) -> Value {
    let deadline = Instant::now() + timeout;
    loop {
        let r = server.get(location).await;
        assert_eq!(r.status(), StatusCode::OK);
        let sweep: Value = r.json().await.unwrap();
        if sweep["status"] != "running" {
            return sweep;
        }
        assert!(Instant::now() < deadline, "the sweep did not finish: {sweep}");
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[tokio::test]
async fn a_sweep_request_names_the_field_at_fault() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let cases = [
        (
            json!({"grid": {"colour": [1, 2, 3]}}),
            StatusCode::BAD_REQUEST,
            "grid.colour",
        ),
        (json!({"grid": [1, 2]}), StatusCode::BAD_REQUEST, "grid"),
        (json!({}), StatusCode::BAD_REQUEST, "grid"),
        (json!({"points": {"k": 3}}), StatusCode::BAD_REQUEST, "points"),
        (json!({"points": [{"zz": 1}]}), StatusCode::BAD_REQUEST, "points[0].zz"),
        (
            json!({"grid": {"k": [-5, 15, 3]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "grid (point 0).leg_stiffness",
        ),
        (
            json!({"grid": {"k": [5, 15, 100], "J": [1, 2, 100]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "grid",
        ),
        (
            json!({"points": [{}, {"lb": 1.5}]}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "points[1].com_from_hind_hip",
        ),
        // Valid numbers the model cannot take, at the extremes.
        (
            json!({"grid": {"k": [1e308, 1e308, 1]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "grid (point 0).leg_stiffness",
        ),
        (
            json!({"points": [{"k": 1e308}]}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "points[0].leg_stiffness",
        ),
        (
            json!({"grid": {"k": [5, 15, 3]}, "points": [{}]}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "grid",
        ),
        (
            json!({"model": {"k": -1}, "grid": {"J": [1, 2, 2]}}),
            StatusCode::BAD_REQUEST,
            "model.k",
        ),
    ];
    for (body, status, field) in cases {
        let r = server.post("/v1/sweeps", &body).await;
        assert_eq!(r.status(), status, "{body}");
        let p = problem(r, status).await;
        let named = p["field"]
            .as_str()
            .or_else(|| p["fields"][0].as_str())
            .or_else(|| p["errors"][0]["field"].as_str());
        assert!(named.is_some_and(|f| f.starts_with(field)), "{body}: {p}");
    }
    assert_eq!(server.get("/v1/sweeps/nope").await.status(), StatusCode::NOT_FOUND);
    assert_eq!(
        server.post("/v1/sweeps/nope/cancel", &json!({})).await.status(),
        StatusCode::NOT_FOUND
    );
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_each_point_of_a_sweep_is_its_atlas_s_summary_and_the_same_points_are_the_same_sweep() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let r = server
        .post("/v1/sweeps", &json!({"grid": {"pitch_inertia": [1.9, 2.1, 3]}}))
        .await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let first: Value = r.json().await.unwrap();
    assert_eq!(first["progress"]["points"], 3, "{first}");
    assert_eq!(first["table"].as_array().unwrap().len(), 3);
    let sweep = wait_sweep(&server, &location, Duration::from_secs(300)).await;
    assert_eq!(sweep["status"], "succeeded", "{sweep}");
    assert_eq!(sweep["progress"]["fraction"], 1.0);
    assert_eq!(sweep["progress"]["succeeded"], 3);
    let table = sweep["table"].as_array().unwrap();
    for (i, row) in table.iter().enumerate() {
        assert_eq!(row["point"], i);
        assert_eq!(row["status"], "succeeded", "{row}");
        assert!(row["links"]["job"].as_str().is_some(), "{row}");
    }
    // The middle point is the reference model: its row is the core's
    // summary of the core's own atlas, gait by gait.
    let reference = gaitd_core::model::ModelParams::default();
    assert_eq!(f(&table[1]["params"]["pitch_inertia"]), reference.pitch_inertia);
    let atlas = gaitd_core::atlas::compute(
        &reference.build().unwrap(),
        &gaitd_core::atlas::AtlasOptions::default(),
        &gaitd_core::observe::Silent,
    )
    .unwrap();
    let core = gaitd_core::sweep::SweepRow::of(&reference, &atlas);
    assert_eq!(table[1]["gaits"], serde_json::to_value(&core.gaits).unwrap());
    assert_eq!(
        table[1]["bifurcations"],
        serde_json::to_value(&core.bifurcations).unwrap()
    );
    let gaits: Vec<&str> = core.gaits.iter().map(|g| g.gait.name()).collect();
    assert!(gaits.contains(&"BG") && gaits.contains(&"GG"), "{gaits:?}");

    // CSV: one row per (point, gait, interval), the points by position.
    let r = server.get(&format!("{location}?format=csv")).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(r.header("content-type").unwrap().starts_with("text/csv"));
    let csv = r.text().await.unwrap();
    let mut lines = csv.lines();
    assert!(lines.next().unwrap().starts_with("point,k,ks,J,l,lb,kr,gait,"));
    let points: std::collections::BTreeSet<&str> = lines.map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(points.into_iter().collect::<Vec<_>>(), ["0", "1", "2"]);
    assert_eq!(
        problem(
            server.get(&format!("{location}?format=xml")).await,
            StatusCode::BAD_REQUEST
        )
        .await["field"],
        "format"
    );

    // The same models as a list: the same sweep, finished (200).
    let again = json!({"points": [{"J": 1.9}, {"J": 2.0}, {"J": 2.1}]});
    let r = server.post("/v1/sweeps", &again).await;
    assert_eq!(r.status(), StatusCode::OK);
    let same: Value = r.json().await.unwrap();
    assert_eq!(same["id"], sweep["id"]);
    // Another sweep over two of those models needs no atlas job: their
    // rows are kept.
    let r = server
        .post("/v1/sweeps", &json!({"points": [{"J": 2.1}, {"J": 1.9}]}))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    let other: Value = r.json().await.unwrap();
    assert_ne!(other["id"], sweep["id"]);
    assert_eq!(other["progress"]["succeeded"], 2, "{other}");
    assert!(other["table"][0]["job_id"].is_null(), "{other}");
    assert_eq!(other["table"][0]["gaits"], table[2]["gaits"]);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_sweep_runs_one_point_at_a_time_outside_the_queue_bound_and_can_be_cancelled_and_queued_again() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start_with(&db, engine.clone(), |c| {
        c.max_pending_jobs = 1;
        c.jobs = 2;
    })
    .await;
    let body = json!({"grid": {"k": [8, 12, 5]}});
    let r = server.post("/v1/sweeps", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    // One point computes (the sweeps' slot); the rest wait.
    let deadline = Instant::now() + Duration::from_secs(30);
    let sweep = loop {
        let s: Value = server.get(&location).await.json().await.unwrap();
        if s["progress"]["running"] == 1 {
            break s;
        }
        assert!(Instant::now() < deadline, "no point started: {s}");
        tokio::time::sleep(Duration::from_millis(20)).await;
    };
    assert_eq!(sweep["progress"]["queued"], 4, "{sweep}");
    tokio::time::sleep(Duration::from_millis(200)).await;
    let s: Value = server.get(&location).await.json().await.unwrap();
    assert_eq!(s["progress"]["running"], 1, "a second point started: {s}");

    // Five sweep points in flight, and a queue bound of one: an atlas
    // request is still taken, and gets the other worker at once.
    let r = server.post("/v1/models", &json!({"model": {"J": 2.7}})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let job = r.headers()["location"].to_str().unwrap().to_string();
    server
        .wait_job(&job, Duration::from_secs(30), |j| status_of(j) == "running")
        .await;
    assert!(server.cancel(&job).await.status().is_success());

    // Cancel: no point is left queued or running.
    let r = server.post(&format!("{location}/cancel"), &json!({})).await;
    assert_eq!(r.status(), StatusCode::OK);
    let cancelled = wait_sweep(&server, &location, Duration::from_secs(30)).await;
    assert_eq!(cancelled["status"], "incomplete", "{cancelled}");
    assert_eq!(cancelled["progress"]["cancelled"], 5, "{cancelled}");

    // The same request again queues the cancelled points again.
    let r = server.post("/v1/sweeps", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let again: Value = r.json().await.unwrap();
    assert_eq!(again["id"], cancelled["id"]);
    assert_eq!(again["progress"]["cancelled"], 0, "{again}");
    let jobs: Vec<&Value> = again["table"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| &p["job_id"])
        .collect();
    let before: Vec<&Value> = cancelled["table"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| &p["job_id"])
        .collect();
    assert!(jobs.iter().zip(&before).all(|(a, b)| a != b), "{again}");
    server.post(&format!("{location}/cancel"), &json!({})).await;
    wait_sweep(&server, &location, Duration::from_secs(30)).await;
    engine.release.store(true, Ordering::SeqCst);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_failed_point_keeps_its_error_in_the_table() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    // Released at once: every atlas fails as if no seed were found.
    engine.release.store(true, Ordering::SeqCst);
    let server = Server::start(&db, engine).await;
    let r = server
        .post("/v1/sweeps", &json!({"points": [{"k": 9}, {"k": 11}]}))
        .await;
    // 202, or 200 when both points had already failed by the time the
    // answer was written (the engine fails at once).
    let status = r.status();
    assert!(matches!(status, StatusCode::ACCEPTED | StatusCode::OK), "{status}");
    let answer: Value = r.json().await.unwrap();
    let location = answer["links"]["self"].as_str().unwrap().to_string();
    let sweep = wait_sweep(&server, &location, Duration::from_secs(30)).await;
    assert_eq!(sweep["status"], "succeeded", "{sweep}");
    assert_eq!(sweep["progress"]["failed"], 2, "{sweep}");
    for row in sweep["table"].as_array().unwrap() {
        assert_eq!(row["status"], "failed");
        assert!(
            row["error"]
                .as_str()
                .is_some_and(|e| e.contains("released by the test")),
            "{row}"
        );
    }
    let csv = server
        .get(&format!("{location}?format=csv"))
        .await
        .text()
        .await
        .unwrap();
    assert_eq!(csv.lines().count(), 3, "{csv}");
    assert!(csv.contains("released by the test"), "{csv}");
    server.stop().await;
}
