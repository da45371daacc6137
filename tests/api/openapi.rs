//! The route table against `openapi.yaml`: every served route is described,
//! every described route is served.

use crate::harness::*;

/// The (METHOD, path) pairs of an OpenAPI document.
fn spec_routes(spec: &serde_yaml::Value) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let paths = spec["paths"].as_mapping().expect("paths is a mapping");
    for (path, item) in paths {
        for (method, _) in item.as_mapping().unwrap() {
            let method = method.as_str().unwrap();
            if ["get", "put", "post", "delete", "patch", "head", "options", "trace"].contains(&method) {
                out.push((method.to_uppercase(), path.as_str().unwrap().to_string()));
            }
        }
    }
    out.sort();
    out
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn openapi_describes_exactly_the_served_routes() {
    let file = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("openapi.yaml")).unwrap();
    let spec: serde_yaml::Value = serde_yaml::from_str(&file).unwrap();
    assert_eq!(spec["openapi"].as_str().unwrap(), "3.1.0");
    let mut served: Vec<(String, String)> = api::route_table()
        .iter()
        .map(|r| (r.method.as_str().to_string(), r.path.to_string()))
        .collect();
    served.sort();
    let described = spec_routes(&spec);
    let missing: Vec<_> = served.iter().filter(|r| !described.contains(r)).collect();
    let extra: Vec<_> = described.iter().filter(|r| !served.contains(r)).collect();
    assert!(missing.is_empty(), "served but not in openapi.yaml: {missing:?}");
    assert!(extra.is_empty(), "in openapi.yaml but not served: {extra:?}");

    // Every served route answers something other than 404/405 for its
    // method (path parameters filled with placeholders), and the spec is
    // served as it is in the repository.
    let (_dir, db) = temp_db();
    let server = Server::start(&db, Arc::new(GateEngine::default())).await;
    for (method, path) in &served {
        let concrete = path
            .replace("{model_id}", "0000000000000000")
            .replace("{id}", "1")
            .replace("{locus_id}", "1");
        let method = reqwest::Method::from_bytes(method.as_bytes()).unwrap();
        let r = if method == reqwest::Method::POST {
            server.post(&concrete, &json!({})).await
        } else {
            server.send(method.clone(), &concrete, &[], "").await
        };
        assert_ne!(r.status(), StatusCode::METHOD_NOT_ALLOWED, "{method} {concrete}");
        if r.status() == StatusCode::NOT_FOUND {
            // Only "no such resource", never "no such route".
            let p = problem(r, StatusCode::NOT_FOUND).await;
            assert_ne!(p["detail"], "no resource at this path", "{method} {concrete}");
        }
    }
    let served_spec = server.get("/openapi.yaml").await.text().await.unwrap();
    assert_eq!(served_spec, file);
    server.stop().await;
}

#[test]
fn openapi_states_the_limits_of_the_core() {
    use gaitd_core::atlas::SOLVE_SPEED_RANGE;
    use gaitd_core::locus::{DEFAULT_POINTS, MAX_POINTS};
    use gaitd_core::trajectory::{MAX_RATE_HZ, MAX_STRIDES};
    let file = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("openapi.yaml")).unwrap();
    let spec: serde_yaml::Value = serde_yaml::from_str(&file).unwrap();
    let schemas = &spec["components"]["schemas"];
    let speed = &schemas["GaitRequest"]["properties"]["speed"];
    assert_eq!(speed["minimum"].as_f64(), Some(SOLVE_SPEED_RANGE.0));
    assert_eq!(speed["maximum"].as_f64(), Some(SOLVE_SPEED_RANGE.1));
    let step = schemas["LocusRequest"]["properties"]["step"]["description"]
        .as_str()
        .unwrap();
    assert!(step.contains(&format!("most {MAX_POINTS}.")), "{step}");
    assert!(step.contains(&format!("(to - from) / {DEFAULT_POINTS}.")), "{step}");
    let parameters = spec["paths"]["/v1/orbits/{id}/trajectory"]["parameters"]
        .as_sequence()
        .unwrap();
    let parameter = |name: &str| {
        parameters
            .iter()
            .find(|p| p["name"].as_str() == Some(name))
            .unwrap_or_else(|| panic!("no query parameter {name}"))
    };
    let rate = parameter("rate_hz");
    assert_eq!(rate["schema"]["maximum"].as_f64(), Some(MAX_RATE_HZ));
    let served = gaitd::api::MAX_SERVED_SAMPLES;
    let text = rate["description"].as_str().unwrap();
    assert!(text.contains(&format!("(0, {MAX_RATE_HZ}]")), "{text}");
    assert!(text.contains(&format!("at most {served} samples")), "{text}");
    assert_eq!(
        parameter("strides")["schema"]["maximum"].as_u64(),
        Some(MAX_STRIDES as u64)
    );
    // The grids, the loop flag and the formats the route parses.
    let grids: Vec<&str> = parameter("grid")["schema"]["enum"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let names: Vec<&str> = gaitd_core::trajectory::Grid::ALL.iter().map(|g| g.name()).collect();
    assert_eq!(grids, names);
    assert_eq!(parameter("grid")["schema"]["default"].as_str(), Some("uniform"));
    assert_eq!(parameter("loop")["schema"]["type"].as_str(), Some("boolean"));
    let formats: Vec<&str> = parameter("format")["schema"]["enum"]
        .as_sequence()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    let names: Vec<&str> = gaitd::api::trajectory_render::Format::ALL
        .iter()
        .map(|f| f.name())
        .collect();
    assert_eq!(formats, names);
}
