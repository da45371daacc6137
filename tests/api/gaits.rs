//! `POST /v1/gaits`: cached, stored and served orbits, failed solves,
//! absent gaits, and the real atlas (`real_atlas_*`).

use crate::harness::*;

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
    // The stand-in atlas has PF at one speed only: a zero-width run,
    // which intervals leave out.
    assert_eq!(p["intervals"], json!([]));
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
        .get(details["links"]["branch"].as_str().unwrap())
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
    // The apex height is the orbit vector's y, in model units.
    assert_eq!(orbits[0]["apex_height"].as_f64().unwrap(), PF_ORBIT[1]);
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

    // The answer came from the atlas of the bounding subspace; the
    // whole atlas follows in the background and, once stored, names the
    // branch the orbit lies on.
    assert!(orbit["branch_id"].is_null(), "answered before the whole atlas: {orbit}");
    let model_id = orbit["model_id"].as_str().unwrap().to_string();
    let model = wait_for_atlas(&server, &model_id).await;
    assert_eq!(model["atlas"]["status"], "ready");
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
        .get(details["links"]["branch"].as_str().unwrap())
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
    // The model says where its atlas came from, sample by sample (once
    // the whole atlas, computed after the answer, is stored).
    let model_id = orbit["model_id"].as_str().unwrap().to_string();
    let model = wait_for_atlas(&server, &model_id).await;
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
    // The verdict came from the atlas of the gait's subspace; the whole
    // atlas follows in the background, and with it known the answer is
    // immediate.
    wait_for_atlas(&server, job["model_id"].as_str().unwrap()).await;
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
    let server = Server::live(&db, real_engine()).await;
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
// The atlas window of a gait request (the rule of the command line,
// `gaitd_core::speed_window`), and the limits the spec states.

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_speed_past_the_atlas_window_gets_a_wider_atlas_not_an_absent_gait() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(ReferenceEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let pf = json!({"gait": "PF", "speed": PF_ORBIT[0]});
    let first = solve(&server, &pf).await;
    assert_eq!(engine.atlases.load(Ordering::SeqCst), 1);
    // The atlas reaches 10: at 12 it cannot say PF is absent, so a job
    // computes one to speed_window(12) = 13.
    let fast = json!({"gait": "PF", "speed": 12.0});
    let r = server.post("/v1/gaits", &fast).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job = server
        .wait_job(&location, Duration::from_secs(30), |j| status_of(j) == "failed")
        .await;
    assert_eq!(job["error"]["type"], "/problems/gait-absent");
    assert_eq!(engine.atlases.load(Ordering::SeqCst), 2);
    // Now the atlas reaches 13: absent at once, at 12 and below.
    for speed in [12.0, 5.0] {
        let p = problem(
            server.post("/v1/gaits", &json!({"gait": "PF", "speed": speed})).await,
            StatusCode::UNPROCESSABLE_ENTITY,
        )
        .await;
        assert_eq!(p["type"], "/problems/gait-absent");
    }
    assert_eq!(engine.atlases.load(Ordering::SeqCst), 2);
    // The answer solved on the narrower atlas is still served, by id too.
    let again: Value = server.post("/v1/gaits", &pf).await.json().await.unwrap();
    assert_eq!(again["id"], first["id"]);
    let r = server.get(&format!("/v1/orbits/{}", first["id"])).await;
    assert_eq!(r.status(), StatusCode::OK);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_bounding_at_speed_12_is_answered_past_the_default_window() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let orbit = solve(&server, &json!({"gait": "BG", "speed": 12.0})).await;
    assert_eq!(orbit["gait"], "BG");
    assert!((orbit["speed"].as_f64().unwrap() - 12.0).abs() < 1e-9, "{orbit}");
    assert!(orbit["max_abs_residual"].as_f64().unwrap() <= 1e-9);
    server.stop().await;
}

/// The real core, but its whole atlas waits until the test opens the
/// gate (the atlas of a gait's subspace does not).
#[derive(Default)]
struct HeldWholeAtlas {
    core: CoreEngine,
    open: AtomicBool,
    whole: AtomicUsize,
}

impl Engine for HeldWholeAtlas {
    fn atlas(&self, model: &Model, max_speed: f64, observer: &dyn Observer) -> Result<Atlas, AtlasError> {
        self.whole.fetch_add(1, Ordering::SeqCst);
        while !self.open.load(Ordering::SeqCst) {
            if observer.cancelled() {
                return Err(AtlasError::Cancelled);
            }
            std::thread::sleep(Duration::from_millis(5));
        }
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
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_the_first_answer_does_not_wait_for_the_whole_atlas() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(HeldWholeAtlas::default());
    let server = Server::start(&db, engine.clone()).await;
    // An off-centre model never seen: answered from the atlas of the
    // bounding subspace (seeded from its centred model), while the whole
    // atlas is held.
    let body = json!({"model": {"lb": 0.45}, "gait": "BG", "speed": 4.0});
    let orbit = solve(&server, &body).await;
    assert_eq!(orbit["gait"], "BG");
    assert!((f(&orbit["speed"]) - 4.0).abs() <= 1e-9);
    assert!(f(&orbit["max_abs_residual"]) <= 1e-9, "{orbit}");
    assert!(orbit["branch_id"].is_null(), "{orbit}");
    let model_id = orbit["model_id"].as_str().unwrap().to_string();
    let model: Value = server
        .get(&format!("/v1/models/{model_id}"))
        .await
        .json()
        .await
        .unwrap();
    assert_eq!(model["atlas"]["status"], "computing", "the whole atlas waits: {model}");
    // Another speed of the same gait is answered from the same targeted
    // atlas, with the whole one still held.
    let other = solve(&server, &json!({"model": {"lb": 0.45}, "gait": "BG", "speed": 3.5})).await;
    assert!((f(&other["speed"]) - 3.5).abs() <= 1e-9);
    // The whole atlas was started once, in the background.
    let started = Instant::now();
    while engine.whole.load(Ordering::SeqCst) == 0 {
        assert!(started.elapsed() < Duration::from_secs(60), "no background atlas");
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    engine.open.store(true, Ordering::SeqCst);
    let model = wait_for_atlas(&server, &model_id).await;
    assert_eq!(model["atlas"]["status"], "ready", "{model}");
    assert_eq!(engine.whole.load(Ordering::SeqCst), 1);
    // The whole atlas finds the same orbits (to 1e-6 in every number, or
    // it would not link them) and names their branches; the cached rows
    // and ids stay.
    for answer in [&orbit, &other] {
        let details: Value = server
            .get(answer["links"]["self"].as_str().unwrap())
            .await
            .json()
            .await
            .unwrap();
        assert_eq!(details["id"], answer["id"]);
        assert_eq!(orbit_vector(&details), orbit_vector(answer));
        assert!(details["branch_id"].is_i64(), "not linked: {details}");
    }
    let again = solve(&server, &body).await;
    assert_eq!(again["id"], orbit["id"]);
    server.stop().await;
}
