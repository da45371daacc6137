//! Designs: `POST /v1/designs` and `GET /v1/designs/{id}`: refusals that
//! name the field, a design job on the README's robot (progress, result,
//! cache), cancellation.

use crate::harness::*;

fn robot_design(free: Value) -> Value {
    json!({"robot": twelve_kg_robot(), "gait": "BG", "speed_m_per_s": 2.0, "free": free})
}

#[tokio::test]
async fn a_design_request_names_the_field_at_fault() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let cases = [
        (
            robot_design(json!({"colour": [1, 2]})),
            StatusCode::BAD_REQUEST,
            "free.colour",
        ),
        (robot_design(json!({})), StatusCode::BAD_REQUEST, "free"),
        (robot_design(json!([1, 2])), StatusCode::BAD_REQUEST, "free"),
        (
            robot_design(json!({"pitch_inertia_kg_m2": [1, "a"]})),
            StatusCode::BAD_REQUEST,
            "free.pitch_inertia_kg_m2",
        ),
        // The robot's 2.16 kg m^2 is outside.
        (
            robot_design(json!({"pitch_inertia_kg_m2": [0.05, 1.0]})),
            StatusCode::UNPROCESSABLE_ENTITY,
            "free.pitch_inertia_kg_m2",
        ),
        (
            json!({"robot": twelve_kg_robot(), "gait": "BG", "free": {"pitch_inertia_kg_m2": [0.05, 2.16]}}),
            StatusCode::BAD_REQUEST,
            "speed_m_per_s",
        ),
        (
            json!({"gait": "XX", "speed": 3, "free": {"pitch_inertia": [0.5, 2]}}),
            StatusCode::BAD_REQUEST,
            "gait",
        ),
        (
            json!({"gait": "BG", "speed": 3, "free": {"pitch_inertia": [0.5, 2]}, "min_margin": -1}),
            StatusCode::BAD_REQUEST,
            "min_margin",
        ),
        (
            json!({"gait": "BG", "speed": 3, "free": {"pitch_inertia": [0.5, 2]}, "objective": "fastest"}),
            StatusCode::BAD_REQUEST,
            "objective",
        ),
        // A model parameter's name with a robot: known, but not here.
        (
            robot_design(json!({"pitch_inertia": [0.5, 2]})),
            StatusCode::UNPROCESSABLE_ENTITY,
            "free.pitch_inertia",
        ),
        (
            robot_design(json!({"pitch_inertia_kg_m2": [2.16, 0.05]})),
            StatusCode::UNPROCESSABLE_ENTITY,
            "free.pitch_inertia_kg_m2",
        ),
        // The reference model's J = 2 is outside.
        (
            json!({"gait": "BG", "speed": 3, "free": {"J": [0.5, 1.5]}}),
            StatusCode::UNPROCESSABLE_ENTITY,
            "free.pitch_inertia",
        ),
    ];
    for (body, status, field) in cases {
        let p = problem(server.post("/v1/designs", &body).await, status).await;
        assert_eq!(p["field"], field, "{body}: {p}");
        assert!(p["allowed"].is_string(), "{p}");
    }
    // A member the spec types without null, given as null.
    let mut null_interval = robot_design(json!({"pitch_inertia_kg_m2": [0.05, 2.16]}));
    null_interval["speed_interval_m_per_s"] = Value::Null;
    problem(
        server.post("/v1/designs", &null_interval).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    // Fields that do not go together.
    let body = json!({"gait": "BG", "speed": 3, "free": {"J": [0.5, 2]}, "min_margin_m_per_s": 0.1});
    let p = problem(
        server.post("/v1/designs", &body).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["type"], "/problems/conflicting-fields", "{p}");
    // Nothing was queued by any of them.
    let r = server.get("/v1/designs/1").await;
    assert_eq!(r.status(), StatusCode::NOT_FOUND);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_a_design_job_gives_the_twelve_kg_robot_bounding_at_2_m_s() {
    // The README's robot bounds only from 7.2 m/s; with its pitch inertia
    // free the design job finds the inertia that brings BG down to 2 m/s,
    // and a plain gait request on the designed robot gets the orbit.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let body = robot_design(json!({"pitch_inertia_kg_m2": [0.05, 2.16]}));
    let r = server.post("/v1/designs", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    let job: Value = r.json().await.unwrap();
    assert_eq!(job["kind"], "design", "{job}");
    assert_eq!(job["design"]["gait"], "BG");
    assert!(job["design"]["robot"].is_object(), "{job}");
    // The same request while it runs shares the job.
    let again: Value = server.post("/v1/designs", &body).await.json().await.unwrap();
    assert_eq!(again["id"], job["id"]);
    let job = server
        .wait_job(&location, Duration::from_secs(300), |j| {
            status_of(j) != "queued" && status_of(j) != "running"
        })
        .await;
    assert_eq!(status_of(&job), "succeeded", "{job}");
    assert_eq!(job["progress"]["fraction"], 1.0);
    let id = job["result_design"].as_i64().expect("result_design");
    assert_eq!(job["links"]["result"], format!("/v1/designs/{id}"));
    let design: Value = server.get(&format!("/v1/designs/{id}")).await.json().await.unwrap();
    assert_eq!(design["outcome"], "found", "{design}");
    assert_eq!(design["id"], id);
    let inertia = f(&design["robot"]["pitch_inertia_kg_m2"]);
    assert!(inertia > 0.5 && inertia < 2.16, "{design}");
    for field in ["mass_kg", "leg_length_m", "leg_stiffness_n_per_m", "swing_frequency_hz"] {
        assert_eq!(
            design["robot"][field],
            twelve_kg_robot()[field],
            "only the free field changes"
        );
    }
    assert_eq!(design["orbit"].as_array().unwrap().len(), 22);
    let (lo, hi) = (f(&design["interval"][0]), f(&design["interval"][1]));
    assert!(lo <= 2.0 && 2.0 <= hi, "{design}");
    // Cached: the same request answers 200 at once.
    let r = server.post("/v1/designs", &body).await;
    assert_eq!(r.status(), StatusCode::OK);
    let cached: Value = r.json().await.unwrap();
    assert_eq!(cached["id"], id);
    assert_eq!(cached["orbit"], design["orbit"]);
    // Verified independently: a plain request on the designed robot.
    let solved = solve(
        &server,
        &json!({"robot": design["robot"], "gait": "BG", "speed_m_per_s": 2.0}),
    )
    .await;
    assert_eq!(solved["gait"], "BG", "{solved}");
    let ours = orbit_vector(&solved);
    let theirs: Vec<f64> = design["orbit"].as_array().unwrap().iter().map(f).collect();
    let gap = ours.iter().zip(&theirs).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(gap < 1e-6, "the solve's orbit and the design's differ by {gap}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_design_job_can_be_cancelled() {
    let (_dir, db) = temp_db();
    // The gate holds the design until it is cancelled: a real design
    // takes a second or two, and could end between the poll that saw it
    // running and the cancel (it did, on a loaded machine).
    let gate = Arc::new(GateEngine::default());
    let server = Server::start(&db, gate.clone()).await;
    let body = robot_design(json!({"swing_frequency_hz": [0.5, 6.0]}));
    let r = server.post("/v1/designs", &body).await;
    assert_eq!(r.status(), StatusCode::ACCEPTED);
    let location = r.headers()["location"].to_str().unwrap().to_string();
    gate.wait_for_calls(1).await;
    let r = server.cancel(&location).await;
    assert!(r.status().is_success(), "{}", r.status());
    let job = server
        .wait_job(&location, Duration::from_secs(60), |j| status_of(j) == "cancelled")
        .await;
    assert!(job["result_design"].is_null(), "{job}");
    assert_eq!(gate.calls.load(Ordering::SeqCst), 1, "the design ran on the engine");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_a_design_covers_a_speed_interval() {
    // BG over all of [2, 3] m/s on the README's robot, pitch inertia free:
    // the design's interval contains both ends.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let free = json!({"pitch_inertia_kg_m2": [0.05, 2.16]});
    // Refused: an interval upside down, or given with a speed.
    let upside_down =
        json!({"robot": twelve_kg_robot(), "gait": "BG", "speed_interval_m_per_s": [3.0, 2.0], "free": free});
    let p = problem(
        server.post("/v1/designs", &upside_down).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["field"], "speed_interval_m_per_s", "{p}");
    let both = json!({"robot": twelve_kg_robot(), "gait": "BG", "speed_m_per_s": 2.0,
                      "speed_interval_m_per_s": [2.0, 3.0], "free": free});
    let p = problem(
        server.post("/v1/designs", &both).await,
        StatusCode::UNPROCESSABLE_ENTITY,
    )
    .await;
    assert_eq!(p["type"], "/problems/conflicting-fields", "{p}");

    let body = json!({"robot": twelve_kg_robot(), "gait": "BG", "speed_interval_m_per_s": [2.0, 3.0], "free": free});
    let location = post_job(&server, "/v1/designs", &body).await;
    let design = job_result(&server, &location, Duration::from_secs(300)).await;
    assert_eq!(design["outcome"], "found", "{design}");
    let covering = &design["request"]["covering"];
    assert_relative(f(&covering[0]), 2.0 / speed_unit(), "covering lo");
    let (lo, hi) = (f(&design["interval"][0]), f(&design["interval"][1]));
    assert!(
        lo <= 2.0 + 1e-9 && hi >= 3.0 - 1e-9,
        "BG on [{lo}, {hi}] m/s must cover [2, 3]: {design}"
    );
    // Both ends are bounding on the designed robot, by plain requests.
    for speed in [2.0, 3.0] {
        let solved = solve(
            &server,
            &json!({"robot": design["robot"], "gait": "BG", "speed_m_per_s": speed}),
        )
        .await;
        assert_eq!(solved["gait"], "BG", "{solved}");
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn designs_and_maps_have_their_own_bound_and_never_fill_the_job_queue() {
    // Past MAX_PENDING_STUDIES designs and maps in flight a new one is a
    // 429 with Retry-After; a gait request is still taken, and it does
    // not wait for the studies (they run one at a time, on their own
    // slot). The designs are held until cancelled, so that none ends
    // before the map is asked for and the gait is answered while one
    // computes; the gait is the real one.
    let (_dir, db) = temp_db();
    let engine = Arc::new(HeldDesignsEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let limit = gaitd::jobs::MAX_PENDING_STUDIES;
    let mut locations = Vec::new();
    for i in 0..limit {
        let high = 2.16 + 0.01 * i as f64;
        let robot = with_robot_field("pitch_inertia_kg_m2", json!(2.16));
        let body = json!({"robot": robot, "gait": "BG", "speed_m_per_s": 2.0,
                          "free": {"pitch_inertia_kg_m2": [0.05, high]}});
        let r = server.post("/v1/designs", &body).await;
        assert_eq!(r.status(), StatusCode::ACCEPTED, "design {i}");
        locations.push(r.headers()["location"].to_str().unwrap().to_string());
    }
    let map = json!({"model": {}, "axes": {"pitch_inertia": [1.9, 2.1, 3]}});
    let r = server.post("/v1/maps", &map).await;
    assert_eq!(r.headers()["retry-after"], "5");
    let p = problem(r, StatusCode::TOO_MANY_REQUESTS).await;
    assert_eq!(p["type"], "/problems/studies-busy", "{p}");
    // A gait is answered meanwhile.
    let gait = solve(&server, &json!({"gait": "PF", "speed": 0.5})).await;
    assert_eq!(gait["gait"], "PF", "{gait}");
    // The first design computes (held) while the gait was answered.
    engine.gate.wait_for_calls(1).await;
    // The queued ones are cancelled first, so that none takes the slot
    // the first one gives back.
    for location in locations.iter().rev() {
        let r = server.cancel(location).await;
        assert!(r.status().is_success(), "{}", r.status());
    }
    for location in &locations {
        server
            .wait_job(location, Duration::from_secs(60), |j| status_of(j) == "cancelled")
            .await;
    }
    // One at a time: the first was computing (held), the others were
    // cancelled queued.
    assert_eq!(engine.gate.calls.load(Ordering::SeqCst), 1);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn real_atlas_a_stable_design_job_gives_a_model_whose_orbit_a_plain_request_finds_stable() {
    // PF at apex speed 0.5 with ks = 10 is unstable; the stable design
    // raises ks, and a plain POST /v1/gaits on it answers a stable orbit.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    let model = json!({"ks": 10.0});
    let body = json!({"model": model, "gait": "PF", "speed": 0.5,
                      "free": {"swing_stiffness": [5.0, 30.0]}, "objective": "stable"});
    let location = post_job(&server, "/v1/designs", &body).await;
    let design = job_result(&server, &location, Duration::from_secs(300)).await;
    assert_eq!(design["outcome"], "found", "{design}");
    assert_eq!(design["objective"], "stable", "{design}");
    assert_eq!(design["request"]["objective"], "stable", "{design}");
    assert_eq!(design["stable"], true, "{design}");
    assert!(f(&design["start_spectral_radius"]) > 1.0, "{design}");
    let ks = f(&design["model"]["swing_stiffness"]);
    assert!(ks > 10.0 && ks <= 15.0, "{design}");
    let solved = solve(&server, &json!({"model": design["model"], "gait": "PF", "speed": 0.5})).await;
    assert_eq!(solved["stable"], true, "{solved}");
    assert_relative(
        f(&solved["spectral_radius"]),
        f(&design["spectral_radius"]),
        "spectral radius",
    );
    // The nearest design (no objective) is another request: the user's own model.
    let nearest = json!({"model": model, "gait": "PF", "speed": 0.5, "free": {"swing_stiffness": [5.0, 30.0]}});
    let location = post_job(&server, "/v1/designs", &nearest).await;
    let plain = job_result(&server, &location, Duration::from_secs(300)).await;
    assert_eq!(plain["outcome"], "already_there", "{plain}");
    server.stop().await;
}
