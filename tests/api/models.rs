//! Models: abandoned models are pruned, a failed atlas is remembered, and
//! `POST /v1/models` computes (or finds) a model's whole atlas as a job.

use crate::harness::*;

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

/// Polls a job until it has ended (succeeded, failed or cancelled).
async fn ended(server: &Server, location: &str) -> Value {
    server
        .wait_job(location, Duration::from_secs(30), |j| {
            !matches!(status_of(j), "queued" | "running")
        })
        .await
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_atlas_job_stores_the_whole_atlas_and_then_the_model_is_the_answer() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(ReferenceEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    // Neither `model` nor `robot`: the reference model, as for a gait.
    let r = server.post("/v1/models", &json!({})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(location, format!("/v1/jobs/{}", job["id"].as_str().unwrap()));
    assert_eq!(job["kind"], "atlas");
    let model_id = job["model_id"].as_str().unwrap().to_string();
    let model_link = format!("/v1/models/{model_id}");
    // No request members and no result member of its own.
    for member in ["gait", "speed", "locus", "result_orbit", "result_locus"] {
        assert!(job.get(member).is_none(), "{member}: {job}");
    }

    let job = ended(&server, &location).await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    assert_eq!(job["links"]["result"], model_link.as_str());
    assert_eq!(job["links"]["model"], model_link.as_str());
    assert_eq!(job["progress"]["fraction"], 1.0);
    assert!(
        job.get("result_orbit").is_none() && job.get("result_locus").is_none(),
        "{job}"
    );
    assert!(job["error"].is_null(), "{job}");

    // Now stored: 200 with exactly the model's document, no new job.
    let r = server.post("/v1/models", &json!({})).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert!(r.headers().get("location").is_none());
    let answer: Value = r.json().await.unwrap();
    let model: Value = server.get(&model_link).await.json().await.unwrap();
    assert_eq!(answer, model);
    assert_eq!(answer["atlas"]["status"], "ready");
    assert_eq!(answer["atlas"]["branches"], 1);
    assert_eq!(engine.atlases.load(Ordering::SeqCst), 1);
    // The same model spelled out is the same model.
    let r = server.post("/v1/models", &json!({"model": {"k": 10, "J": 2}})).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(r.json::<Value>().await.unwrap()["id"], model_id.as_str());

    // The atlas's branch lists its orbits with their apex height.
    let branches: Value = server
        .get(&format!("{model_link}/branches"))
        .await
        .json()
        .await
        .unwrap();
    let branch: Value = server
        .get(branches["branches"][0]["links"]["self"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    for orbit in branch["orbits"].as_array().unwrap() {
        assert_eq!(orbit["apex_height"].as_f64(), Some(PF_ORBIT[1]), "{orbit}");
    }

    // With `Prefer: wait`, a new model's job that ends in time answers
    // with the model itself.
    let r = server
        .post_with("/v1/models", &[("prefer", "wait=5")], &json!({"model": {"J": 2.2}}))
        .await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(r.header("preference-applied"), Some("wait=5"));
    let answer: Value = r.json().await.unwrap();
    assert_eq!(answer["atlas"]["status"], "ready");
    assert_eq!(answer["parameters"]["pitch_inertia"], 2.2);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn identical_atlas_requests_share_one_job_and_a_gait_job_s_atlas_is_not_computed_twice() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let body = json!({"model": {"J": 2.3}});
    let (a, b) = tokio::join!(server.post("/v1/models", &body), server.post("/v1/models", &body));
    assert_eq!((a.status(), b.status()), (StatusCode::ACCEPTED, StatusCode::ACCEPTED));
    let location = a.headers()["location"].to_str().unwrap().to_string();
    assert_eq!(b.headers()["location"].to_str().unwrap(), location);
    // Its progress is the atlas's, as the engine reports it.
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| {
            status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0)
        })
        .await;
    assert_eq!(job["progress"]["fraction"], 0.5);
    assert_eq!(job["progress"]["current"], "branch 0 (PF)");
    assert!(job.get("links").unwrap().get("result").is_none(), "{job}");
    let model: Value = server
        .get(&format!("/v1/models/{}", job["model_id"].as_str().unwrap()))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "computing");
    // A gait on the same model is another job, which waits for this one's
    // atlas instead of computing it again.
    let r = server
        .post("/v1/gaits", &json!({"model": {"J": 2.3}, "gait": "BG", "speed": 5.0}))
        .await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let gait = r.headers()["location"].to_str().unwrap().to_string();
    assert_ne!(gait, location);
    // Released, the atlas fails: both jobs end with its failure, from
    // one computation.
    engine.release.store(true, Ordering::SeqCst);
    for job in [&location, &gait] {
        let job = ended(&server, job).await;
        assert_eq!(status_of(&job), "failed", "{job}");
        assert_eq!(job["error"]["status"], 422, "{job}");
        assert!(job["links"].get("result").is_none(), "{job}");
    }
    assert_eq!(engine.calls.load(Ordering::SeqCst), 1);
    // The failure is the answer at once afterwards, with or without a wait.
    for headers in [&[][..], &[("prefer", "wait=3")][..]] {
        let p = problem(
            server.post_with("/v1/models", headers, &body).await,
            StatusCode::UNPROCESSABLE_ENTITY,
        )
        .await;
        assert!(p["detail"].as_str().unwrap().contains("could not be computed"), "{p}");
    }
    assert_eq!(engine.calls.load(Ordering::SeqCst), 1);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_atlas_request_is_checked_as_a_gait_request_is() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    // A parameter out of its range, by its alias; one that is unknown.
    let p = problem(
        server.post("/v1/models", &json!({"model": {"k": -1.0}})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "model.k");
    assert_eq!(p["allowed"], "finite and > 0");
    let p = problem(
        server.post("/v1/models", &json!({"model": {"K": 10, "lb": 1.5}})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    let mut fields: Vec<&str> = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["field"].as_str().unwrap())
        .collect();
    fields.sort();
    assert_eq!(fields, ["model.K", "model.lb"], "{p}");
    // A derived quantity out of range: 422.
    let p = problem(
        server.post("/v1/models", &json!({"model": {"k": 1e308}})).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["type"], "/problems/inconsistent-input", "{p}");
    assert!(p["field"].as_str().unwrap().starts_with("model."), "{p}");
    // Not an object; a robot's field; both forms at once.
    let p = problem(
        server.post("/v1/models", &json!({"model": [1, 2]})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "model");
    let p = problem(
        server
            .post("/v1/models", &json!({"robot": with_robot_field("mass_kg", json!(-12))}))
            .await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "robot.mass_kg");
    assert!(p["allowed"].as_str().unwrap().contains("kg"), "{p}");
    let p = problem(
        server
            .post(
                "/v1/models",
                &json!({"robot": with_robot_field("com_from_hind_hip_m", json!(0.3))}),
            )
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "robot.com_from_hind_hip_m");
    let p = problem(
        server
            .post("/v1/models", &json!({"model": {}, "robot": twelve_kg_robot()}))
            .await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["type"], "/problems/conflicting-fields");
    assert_eq!(p["fields"], json!(["model", "robot"]));
    // Unknown members are refused, as for a gait; so is a body that is
    // not JSON.
    problem(
        server.post("/v1/models", &json!({"gait": "BG"})).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    problem(server.post_raw("/v1/models", "{").await, StatusCode::BAD_REQUEST).await;
    problem(
        server
            .send(
                reqwest::Method::POST,
                "/v1/models",
                &[("content-type", "text/plain")],
                "{}",
            )
            .await,
        StatusCode::UNSUPPORTED_MEDIA_TYPE,
    )
    .await;
    // Nothing was computed.
    assert_eq!(engine.calls.load(Ordering::SeqCst), 0);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_robot_s_atlas_job_and_model_keep_its_scaling() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    let body = json!({"robot": twelve_kg_robot()});
    let r = server.post("/v1/models", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let scaling = format!("?mass_kg=12&leg_length_m={LEG}&gravity={GRAVITY}");
    let job: Value = r.json().await.unwrap();
    assert_eq!(location, format!("/v1/jobs/{}{scaling}", job["id"].as_str().unwrap()));
    assert_eq!(job["links"]["self"], location.as_str());
    assert_eq!(job["kind"], "atlas");
    let job = ended(&server, &location).await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    let model_id = job["model_id"].as_str().unwrap();
    let scaled_model = format!("/v1/models/{model_id}{scaling}");
    assert_eq!(job["links"]["result"], scaled_model.as_str());
    // Without the scaling the job links the model plainly.
    let plain: Value = server
        .get(&format!("/v1/jobs/{}", job["id"].as_str().unwrap()))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(plain["links"]["result"], format!("/v1/models/{model_id}").as_str());

    // Stored: the model in the robot's SI units, as GET with its scaling.
    let r = server.post("/v1/models", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let answer: Value = r.json().await.unwrap();
    let model: Value = server.get(&scaled_model).await.json().await.unwrap();
    assert_eq!(answer, model);
    assert_eq!(answer["links"]["self"], scaled_model.as_str());
    assert_eq!(
        answer["si"]["scaling"],
        json!({"mass_kg": 12.0, "leg_length_m": LEG, "gravity": GRAVITY})
    );
    assert_relative(f(&answer["si"]["units"]["speed"]), speed_unit(), "units.speed");
    assert_eq!(answer["atlas"]["status"], "ready");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_interrupted_atlas_job_is_resumed_after_a_restart() {
    let (_dir, db) = temp_db();
    let first = Arc::new(GateEngine::default());
    let server = Server::start(&db, first.clone()).await;
    let body = json!({"model": {"J": 2.6}});
    let r = server.post("/v1/models", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let computing = |j: &Value| status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0);
    server.wait_job(&location, Duration::from_secs(30), computing).await;
    server.stop().await;
    assert_eq!(first.calls.load(Ordering::SeqCst), 1);

    // Put back in the queue by the shutdown, it runs again under its id,
    // and a new identical request joins it.
    let second = Arc::new(GateEngine::default());
    let server = Server::start(&db, second.clone()).await;
    let job = server.wait_job(&location, Duration::from_secs(30), computing).await;
    assert_eq!(job["kind"], "atlas");
    assert_eq!(second.calls.load(Ordering::SeqCst), 1);
    let r = server.post("/v1/models", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    assert_eq!(r.headers()["location"].to_str().unwrap(), location);
    assert_eq!(server.cancel(&location).await.status(), StatusCode::ACCEPTED);
    let job = ended(&server, &location).await;
    assert_eq!(status_of(&job), "cancelled", "{job}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_new_atlas_job_past_the_queue_bound_is_refused_with_retry_after() {
    let (_dir, db) = temp_db();
    let server = Server::start_with(&db, Arc::new(GateEngine::default()), |c| c.max_pending_jobs = 1).await;
    let r = server.post("/v1/models", &json!({"model": {"J": 2.7}})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let r = server.post("/v1/models", &json!({"model": {"J": 2.8}})).await;
    assert_eq!(r.header("retry-after"), Some("5"));
    let p = problem(r, StatusCode::SERVICE_UNAVAILABLE).await;
    assert_eq!(p["type"], "/problems/overloaded", "{p}");
    // The job in flight is still joined.
    let r = server.post("/v1/models", &json!({"model": {"J": 2.7}})).await;
    assert_eq!(r.headers()["location"].to_str().unwrap(), location);
    assert!(server.cancel(&location).await.status().is_success());
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_the_model_says_how_each_gait_s_interval_ends_move() {
    // GET /v1/models/{id} gives, for every gait's interval ends, what they
    // are and their exact derivatives in each parameter: the same as the
    // core's on its own atlas of the model, and in SI with a scaling.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let r = server.post("/v1/models", &json!({"robot": twelve_kg_robot()})).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let job: Value = r.json().await.unwrap();
    let model_id = job["model_id"].as_str().unwrap().to_string();
    let model = wait_for_atlas(&server, &model_id).await;
    let ends = &model["atlas"]["ends"];
    let bg = ends["BG"].as_array().unwrap_or_else(|| panic!("no BG ends: {model}"));
    let fold = bg
        .iter()
        .find(|e| e["lower"] == true && e["kind"]["kind"] == "fold")
        .unwrap_or_else(|| panic!("BG starts at a fold: {bg:?}"));

    let core = gaitd_core::atlas::compute(
        &gaitd_core::model::ModelParams::default().build().unwrap(),
        &gaitd_core::AtlasOptions::default(),
        &gaitd_core::Silent,
    )
    .unwrap();
    let theirs = gaitd_core::sensitivity::interval_ends(&core, gaitd_core::Gait::BG);
    let expected = theirs
        .iter()
        .find(|e| e.lower && e.kind == gaitd_core::sensitivity::EndKind::Fold)
        .expect("the core's BG fold");
    assert!(
        (f(&fold["speed"]) - expected.speed).abs() < 1e-9,
        "{fold} vs {}",
        expected.speed
    );
    let dj = expected
        .derivatives
        .iter()
        .find(|(p, _)| *p == gaitd_core::locus::Parameter::PitchInertia)
        .and_then(|(_, d)| *d)
        .expect("dJ");
    assert!((f(&fold["derivatives"]["pitch_inertia"]) - dj).abs() <= 1e-9 * dj.abs().max(1.0));

    // In SI: m/s per kg m^2 is the model's derivative times dJ/dI = 1/(M L^2)
    // and the speed unit sqrt(g L).
    let scaled: Value = server
        .get(&format!(
            "/v1/models/{model_id}?mass_kg=12&leg_length_m=0.3&gravity=9.81"
        ))
        .await
        .json()
        .await
        .unwrap();
    let si_bg = scaled["si"]["ends_m_per_s"]["BG"].as_array().unwrap();
    let si_fold = si_bg
        .iter()
        .find(|e| e["lower"] == true && (f(&e["speed_m_per_s"]) - expected.speed * speed_unit()).abs() < 1e-9)
        .unwrap_or_else(|| panic!("{si_bg:?}"));
    let per_kg_m2 = dj / (12.0 * LEG * LEG) * speed_unit();
    assert_relative(
        f(&si_fold["derivatives"]["pitch_inertia_kg_m2"]),
        per_kg_m2,
        "m/s per kg m^2",
    );
    assert_eq!(si_fold["per"]["pitch_inertia_kg_m2"], "kg m^2");
    server.stop().await;
}
