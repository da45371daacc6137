//! Orbits: `POST /v1/residual` on published orbits, and trajectories (`GET
//! /v1/orbits/{id}/trajectory`) as JSON and CSV, dimensionless and in SI
//! units.

use crate::harness::*;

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

/// Column `name` of a JSON trajectory.
fn json_column(t: &Value, name: &str) -> Vec<f64> {
    let index = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .position(|c| c["name"] == name)
        .unwrap_or_else(|| panic!("no column {name}"));
    t["rows"].as_array().unwrap().iter().map(|r| f(&r[index])).collect()
}

fn json_unit(t: &Value, name: &str) -> String {
    let c = t["columns"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["name"] == name)
        .unwrap();
    c["unit"].as_str().unwrap().to_string()
}

/// `grid=exact`, `loop=true`, the clock, acceleration, rate and foot
/// velocity columns, the events table (in the JSON and as
/// `format=events.csv`), each with its own ETag, and the same bytes as the
/// core's; bad values of the new parameters are problems naming the field.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn exact_clocks_loops_and_the_events_table() {
    let (_dir, db) = temp_db();
    let id = store_the_reference_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let ts = (LEG / GRAVITY).sqrt();
    let period = PF_ORBIT[21];
    let period_s = period * ts;
    let robot = gaitd_core::robot::Scaling::new(12.0, LEG, GRAVITY).unwrap();
    let model = gaitd_core::model::ModelParams::default().build().unwrap();
    let orbit = gaitd_core::orbit::OrbitVector::from(PF_ORBIT);
    let path = |query: &str| format!("/v1/orbits/{id}/trajectory?mass_kg=12&leg_length_m={LEG}&{query}");

    // A 500 Hz clock over two strides: t = k / 500 s exactly, the last
    // strictly before 2 T.
    let r = server.get(&path("rate_hz=500&strides=2&grid=exact")).await;
    assert_eq!(r.status(), StatusCode::OK);
    let exact_tag = r.header("etag").unwrap().to_string();
    let t: Value = r.json().await.unwrap();
    assert_eq!((t["grid"].as_str(), t["loop"].as_bool()), (Some("exact"), Some(false)));
    assert!(t["wrap_interval"].is_null());
    assert_eq!(f(&t["sample_interval"]), 1.0 / 500.0);
    assert_eq!(t["time_unit"], "s");
    let time = json_column(&t, "t");
    assert!(time.iter().enumerate().all(|(k, &v)| v == k as f64 / 500.0));
    assert!(*time.last().unwrap() < 2.0 * period_s && time.len() as f64 / 500.0 >= 2.0 * period_s);
    let stride = json_column(&t, "stride");
    let phase = json_column(&t, "phase");
    for k in 0..time.len() {
        let cycles = time[k] / period_s;
        assert_eq!(stride[k], cycles.floor());
        assert!((0.0..1.0).contains(&phase[k]) && (phase[k] - cycles.fract()).abs() < 1e-9);
    }
    for (name, unit) in [
        ("ddx", "m/s^2"),
        ("ddy", "m/s^2"),
        ("ddphi", "rad/s^2"),
        ("dtheta_BL", "rad/s"),
        ("ddalpha_FL", "rad/s^2"),
        ("ddtheta_BR", "rad/s^2"),
        ("dlength_FR", "m/s"),
        ("ddlength_FR", "m/s^2"),
        ("foot_dx_BL", "m/s"),
        ("foot_dy_BL", "m/s"),
        ("phase", "1"),
        ("stride", "1"),
    ] {
        assert_eq!(json_unit(&t, name), unit, "{name}");
    }
    // The first 43 columns are where they always were.
    assert_eq!(t["columns"][42]["name"], "contact_FR");
    assert_eq!(t["columns"][43]["name"], "phase");
    // In flight at the apex, falling at g.
    assert!((json_column(&t, "ddy")[0] + GRAVITY).abs() < 1e-9);
    // Events: 8 a stride at the orbit's times, in s and as phases.
    let table = t["events"].as_array().unwrap();
    assert_eq!(table.len(), 16);
    for e in table {
        let leg = ["BL", "FL", "BR", "FR"].iter().position(|l| e["leg"] == *l).unwrap();
        let index = 13 + 2 * leg + usize::from(e["kind"] == "liftoff");
        assert!(e["kind"] == "touchdown" || e["kind"] == "liftoff", "{e}");
        let at = PF_ORBIT[index];
        assert!((f(&e["phase"]) - at / period).abs() < 1e-15);
        let expected = (f(&e["stride"]) * period + at) * ts;
        assert!((f(&e["time"]) - expected).abs() < 1e-12, "{e}");
    }
    let expected = gaitd_core::trajectory::sample_with(
        &model,
        &orbit,
        &gaitd_core::trajectory::Sampling {
            grid: gaitd_core::trajectory::Grid::Exact,
            ..gaitd_core::trajectory::Sampling::uniform(500.0, 2)
        },
        Some(&robot),
    )
    .unwrap();
    assert!(
        t == serde_json::to_value(&expected).unwrap(),
        "JSON differs from the core's"
    );

    // A loop: one stride without its endpoint, as CSV, the same bytes as
    // the core's; its first column is the clock.
    let looped = gaitd_core::trajectory::Sampling {
        looped: true,
        ..gaitd_core::trajectory::Sampling::uniform(500.0, 1)
    };
    for (query, sampling) in [
        ("rate_hz=500&loop=true&format=csv", looped),
        (
            "rate_hz=500&loop=true&grid=exact&format=csv",
            gaitd_core::trajectory::Sampling {
                grid: gaitd_core::trajectory::Grid::Exact,
                ..looped
            },
        ),
    ] {
        let r = server.get(&path(query)).await;
        assert_eq!(r.status(), StatusCode::OK, "{query}");
        let tag = r.header("etag").unwrap().to_string();
        assert_ne!(tag, exact_tag);
        let csv = r.text().await.unwrap();
        let core = gaitd_core::trajectory::sample_with(&model, &orbit, &sampling, Some(&robot)).unwrap();
        assert!(csv == core.to_csv(), "{query}: CSV differs from the core's");
        let lines: Vec<&str> = csv.lines().collect();
        assert!(lines[0].starts_with("t [s],x [m]"), "{}", lines[0]);
        for needed in [
            "phase [1]",
            "stride [1]",
            "ddx [m/s^2]",
            "ddalpha_BL [rad/s^2]",
            "foot_dy_FR [m/s]",
        ] {
            assert!(lines[0].contains(needed), "{needed}");
        }
        let times: Vec<f64> = lines[1..]
            .iter()
            .map(|l| l.split(',').next().unwrap().parse().unwrap())
            .collect();
        assert_eq!(times.len(), core.samples.len());
        assert!(*times.last().unwrap() < period_s);
        if sampling.grid == gaitd_core::trajectory::Grid::Exact {
            assert!(times.iter().enumerate().all(|(k, &v)| v == k as f64 / 500.0));
        } else {
            assert_eq!(times.len(), (period_s * 500.0).floor() as usize);
        }
    }

    // The events table alone: one stride by default, whatever the rate
    // (no sample limit: it has 8 rows a stride).
    let r = server.get(&path("format=events.csv")).await;
    assert_eq!(r.status(), StatusCode::OK);
    assert_eq!(r.header("content-type"), Some("text/csv; charset=utf-8"));
    let events_tag = r.header("etag").unwrap().to_string();
    let csv = r.text().await.unwrap();
    let core = gaitd_core::trajectory::events(&model, &orbit, &looped, Some(&robot)).unwrap();
    let mut expected = Vec::new();
    gaitd_core::trajectory::write_events_csv(&core, true, &mut expected).unwrap();
    assert_eq!(csv.as_bytes(), &expected[..]);
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "leg,kind,stride,time [s],phase [1]");
    assert_eq!(lines.len(), 9);
    let again = server
        .get_with(&path("format=events.csv"), &[("if-none-match", &events_tag)])
        .await;
    assert_eq!(again.status(), StatusCode::NOT_MODIFIED);
    let many = server.get(&path("format=events.csv&rate_hz=10000&strides=100")).await;
    assert_eq!(many.status(), StatusCode::OK);
    assert_eq!(many.text().await.unwrap().lines().count(), 801);

    // Bad values name their field.
    for (query, status, field) in [
        ("grid=fast", StatusCode::BAD_REQUEST, "grid"),
        ("grid=", StatusCode::BAD_REQUEST, "grid"),
        ("loop=yes", StatusCode::BAD_REQUEST, "loop"),
        ("loop=1", StatusCode::BAD_REQUEST, "loop"),
        ("format=events", StatusCode::BAD_REQUEST, "format"),
        ("loop=true&strides=2", StatusCode::UNPROCESSABLE_ENTITY, "strides"),
        ("grid=exact&rate_hz=1", StatusCode::UNPROCESSABLE_ENTITY, "rate_hz"),
        ("loop=true&rate_hz=5", StatusCode::UNPROCESSABLE_ENTITY, "rate_hz"),
        ("grid=exact&rate_hz=0", StatusCode::BAD_REQUEST, "rate_hz"),
    ] {
        let p = problem(server.get(&path(query)).await, status).await;
        assert_eq!(p["field"], field, "{query}: {p}");
        assert!(p["detail"].as_str().unwrap().contains(field), "{query}: {p}");
    }
    let p = problem(server.get(&path("grid=fast")).await, StatusCode::BAD_REQUEST).await;
    assert_eq!(p["allowed"], "uniform or exact");
    let p = problem(server.get(&path("format=xml")).await, StatusCode::BAD_REQUEST).await;
    assert_eq!(p["allowed"], "json, csv, events.csv, npz, amp, mcap, ocs2");
    server.stop().await;
}

/// Every orbit answer says whether the orbit is stable and its spectral
/// radius: `GET /v1/orbits/{id}`, the `POST /v1/gaits` answer (200 from
/// the store, and with `Prefer: wait` from the job), each of its
/// `orbits`, and its branch.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stability_and_spectral_radius_are_in_every_orbit_answer() {
    let model = gaitd_core::model::ModelParams::default().build().unwrap();
    let reference = reference_orbit(&model);
    let radius = reference
        .spectral_radius
        .expect("the multipliers of the reference orbit");
    let check = |o: &Value, what: &str| {
        assert_eq!(o["stable"].as_bool(), Some(reference.stable), "{what}: {o}");
        assert_eq!(o["spectral_radius"].as_f64(), Some(radius), "{what}: {o}");
    };
    let (_dir, db) = temp_db();
    let request = store_with_a_cached_orbit(&db).await;
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    let r = server.post("/v1/gaits", &request).await;
    assert_eq!(r.status(), StatusCode::OK);
    let answer: Value = r.json().await.unwrap();
    check(&answer, "POST /v1/gaits");
    for o in answer["orbits"].as_array().unwrap() {
        check(o, "POST /v1/gaits orbits[]");
    }
    let robot = server
        .get(&format!(
            "{}?mass_kg=12&leg_length_m={LEG}",
            answer["links"]["self"].as_str().unwrap()
        ))
        .await
        .json::<Value>()
        .await
        .unwrap();
    check(&robot, "GET /v1/orbits/{id} in SI");
    let detail: Value = server
        .get(answer["links"]["self"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    check(&detail, "GET /v1/orbits/{id}");
    // The multipliers it is the largest non-trivial modulus of.
    assert!(!detail["multipliers"].as_array().unwrap().is_empty());
    server.stop().await;

    // From a job, with Prefer: wait.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(ReferenceEngine::default())).await;
    let r = server.post_with("/v1/gaits", &[("prefer", "wait=5")], &request).await;
    assert_eq!(r.status(), StatusCode::OK);
    let answer: Value = r.json().await.unwrap();
    check(&answer, "POST /v1/gaits with Prefer: wait");
    let branch: Value = server
        .get(answer["links"]["branch"].as_str().unwrap())
        .await
        .json()
        .await
        .unwrap();
    for o in branch["orbits"].as_array().unwrap() {
        check(o, "GET /v1/branches/{id}");
    }
    server.stop().await;
}
