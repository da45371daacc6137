//! Jobs: `202` with `Location`, sharing, cancelling, time limits, restarts
//! and resuming, the bounded queue.

use crate::harness::*;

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
    let server = Arc::new(Server::live(&db, engine.clone()).await);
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
    // The gauge is the process's, shared by every server of this suite. On
    // SQLite each server only adds and takes away its own jobs, so this one's
    // waiting job keeps it above 0. On PostgreSQL each server sets it to the
    // count of its own database (the shared queue's depth), every idle claim
    // loop every 200 ms, so here it is whichever server set it last.
    if postgres_server().is_none() {
        let metrics = server.get("/metrics").await.text().await.unwrap();
        assert!(
            metrics
                .lines()
                .any(|l| l.starts_with("gaitd_job_queue_depth ") && !l.ends_with(" 0")),
            "{metrics}"
        );
    }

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
    let pool = raw_pool(&db).await;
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
