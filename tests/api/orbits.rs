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
