//! Requests that break `openapi.yaml` (400) or are well formed but
//! inconsistent (422) are problem+json documents naming the field; all
//! in-process.

use crate::harness::*;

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
    let r = server.send(reqwest::Method::POST, "/v1/gaits", &[], "gait=BG").await;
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

    // Unknown gait: the codes with their meanings.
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
    assert_eq!(p["field"], "model.k");
    assert_eq!(p["allowed"], "finite and > 0");
    let body = json!({"model": {"lb": 1.5}, "gait": "BG", "speed": 5.0});
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::BAD_REQUEST).await;
    assert_eq!(p["field"], "model.lb");
    let body = json!({"model": {"com_from_hind_hip": 1.5}, "gait": "BG", "speed": 5.0});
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
    // (Over a socket the server may close the connection before the
    // client has written the whole body; in-process the answer is a 413.)
    let r = server.post_raw("/v1/gaits", &huge).await;
    problem(r, StatusCode::PAYLOAD_TOO_LARGE).await;

    // Still healthy after all that.
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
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
async fn bad_locus_requests_are_problems_naming_the_field() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let (model_id, gait_job) = reference_model(&server).await;
    // The gait job holds the model's atlas (the engine counts one call).
    server
        .wait_job(&gait_job, Duration::from_secs(30), |j| {
            status_of(j) == "running" && j["progress"]["orbits"].as_u64() > Some(0)
        })
        .await;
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
    // A step given as null: the spec types it as a number (left out, it
    // is the default).
    let p = problem(
        server.post(&path, &with("step", Value::Null)).await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert!(p["detail"].as_str().unwrap().contains("null"), "{p}");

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
    let pool = raw_pool(&db).await;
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
async fn extreme_models_get_a_4xx_naming_the_field_and_the_server_keeps_serving() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, real_engine()).await;
    for (model, field, written) in [
        (json!({"k": 1e308}), "leg_stiffness", "k"),
        (json!({"k": 9e307}), "leg_stiffness", "k"),
        (json!({"kr": 1e-320}), "stiffness_ratio", "kr"),
        (json!({"J": 1e-310}), "pitch_inertia", "J"),
        (json!({"l": 1e-200}), "leg_length", "l"),
        (json!({"leg_length": 1e308}), "leg_length", "leg_length"),
    ] {
        let r = server
            .post("/v1/gaits", &json!({"model": model, "gait": "BG", "speed": 5.0}))
            .await;
        // Each value is in its own range; a quantity derived from it is
        // not: well formed, inconsistent.
        let p = problem(r, StatusCode::UNPROCESSABLE_ENTITY).await;
        assert_eq!(p["type"], "/problems/inconsistent-input", "{model}: {p}");
        // Named as the client wrote it.
        assert_eq!(p["field"], format!("model.{written}"), "{model}: {p}");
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

/// A gait name that is not a code gets every code with its meaning.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_gait_name_that_is_not_a_code_gets_the_codes_with_their_meanings() {
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let p = problem(
        server
            .post("/v1/gaits", &json!({"gait": "bounding", "speed": 5.0}))
            .await,
        StatusCode::BAD_REQUEST,
    )
    .await;
    assert_eq!(p["field"], "gait");
    let codes = p["gaits"].as_array().unwrap();
    assert_eq!(codes.len(), 9, "{p}");
    let table: Vec<(String, String)> = codes
        .iter()
        .map(|c| {
            (
                c["code"].as_str().unwrap().into(),
                c["meaning"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(table[0], ("PF".into(), "pronking".into()));
    assert_eq!(table[1], ("BG".into(), "bounding, gathered suspension".into()));
    assert_eq!(table[2], ("BE".into(), "bounding, extended suspension".into()));
    assert!(table[7].1.starts_with("galloping"), "{p}");
    // The words are in the detail and `allowed` too.
    for text in [&p["detail"], &p["allowed"]] {
        let text = text.as_str().unwrap();
        assert!(text.contains("BG (bounding, gathered suspension)"), "{text}");
        assert!(
            text.contains("HE (half-bounding with spread hind legs, extended suspension)"),
            "{text}"
        );
    }
    server.stop().await;
}

/// A request with several wrong fields gets one 400 listing them all,
/// each named as the client wrote it.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_problem_of_a_request_comes_in_one_400() {
    let (_dir, db) = temp_db();
    let engine = Arc::new(GateEngine::default());
    let server = Server::start(&db, engine.clone()).await;
    let fields_of = |p: &Value| -> Vec<String> {
        p["errors"]
            .as_array()
            .unwrap_or_else(|| panic!("no errors: {p}"))
            .iter()
            .map(|e| {
                assert!(e["detail"].is_string(), "{e}");
                e["field"].as_str().unwrap().to_string()
            })
            .collect()
    };

    // A model with four problems: an unknown member (`K`), a symbol out of
    // range (`lb`), a name given a string (`pitch_inertia`), and a
    // parameter given twice (`ks` and `swing_stiffness`); plus a bad gait
    // and a speed out of range.
    let body = json!({
        "model": {"K": 10, "lb": 1.5, "pitch_inertia": "2", "ks": 20, "swing_stiffness": 20},
        "gait": "bounding",
        "speed": -1.0,
    });
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::BAD_REQUEST).await;
    assert_eq!(p["type"], "/problems/invalid-input", "{p}");
    let mut fields = fields_of(&p);
    fields.sort();
    let mut expected = vec![
        "gait",
        "model.K",
        "model.lb",
        "model.pitch_inertia",
        // Whichever of the two came second in the object.
        if fields.contains(&"model.ks".to_string()) {
            "model.ks"
        } else {
            "model.swing_stiffness"
        },
        "speed",
    ];
    expected.sort();
    assert_eq!(fields, expected, "{p}");
    assert_eq!(p["field"], p["errors"][0]["field"]);
    assert!(p["gaits"].is_array(), "{p}");
    let detail = p["detail"].as_str().unwrap();
    assert!(detail.starts_with("6 problems"), "{detail}");

    // A robot with four problems: one round trip, not four.
    let robot = json!({"mass_kg": -12, "leg_length_m": "0.3", "colour": "red", "pitch_inertia_kg_m2": 2.16,
                       "com_from_hind_hip_m": 0.15, "swing_frequency_hz": 4.0});
    let body = json!({"robot": robot, "gait": "BG", "speed_m_per_s": 5.0});
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::BAD_REQUEST).await;
    let mut fields = fields_of(&p);
    fields.sort();
    assert_eq!(
        fields,
        [
            "robot.colour",
            "robot.leg_length_m",
            "robot.leg_stiffness_n_per_m",
            "robot.mass_kg"
        ],
        "{p}"
    );
    let missing = p["errors"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["field"] == "robot.leg_stiffness_n_per_m")
        .unwrap();
    assert!(missing["detail"].as_str().unwrap().contains("is missing"), "{missing}");
    assert!(missing["allowed"].as_str().unwrap().contains("N/m"), "{missing}");

    // One problem is still one problem, with a one-entry `errors`.
    let body = json!({"model": {"K": 10}, "gait": "BG", "speed": 5.0});
    let p = problem(server.post("/v1/gaits", &body).await, StatusCode::BAD_REQUEST).await;
    assert_eq!(p["field"], "model.K", "{p}");
    assert_eq!(fields_of(&p), ["model.K"]);
    assert!(p["allowed"].as_str().unwrap().contains("leg_stiffness (k)"), "{p}");

    // Nothing was computed.
    assert_eq!(engine.calls.load(Ordering::SeqCst), 0);
    server.stop().await;
}
