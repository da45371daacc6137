//! Models: abandoned models are pruned, a failed atlas is remembered.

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
