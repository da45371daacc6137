//! Loci: `POST /v1/models/{model_id}/loci`, a bifurcation point followed
//! over a model parameter; jobs, unknown points, the real locus.

use crate::harness::*;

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
    let server = Server::live(&db, real_engine()).await;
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
