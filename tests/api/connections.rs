//! What needs a socket: the request timeout of a body that never arrives,
//! the header timeout, chunked bodies over the limit, clients that never
//! read a streamed trajectory, and the per-client POST limit (keyed by the
//! peer address). Live servers only.

use crate::harness::*;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_request_over_the_time_limit_is_a_503_problem() {
    let (_dir, db) = temp_db();
    let server = Server::live_with(&db, Arc::new(GateEngine::default()), |c| c.request_timeout_secs = 1).await;
    // A body that never arrives keeps the handler waiting.
    let addr = server.addr();
    let response = tokio::task::spawn_blocking(move || {
        use std::io::{Read, Write};
        let mut stream = std::net::TcpStream::connect(addr).unwrap();
        stream.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        let head = "POST /v1/residual HTTP/1.1\r\nHost: test\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{";
        stream.write_all(head.as_bytes()).unwrap();
        let mut buffer = vec![0u8; 4096];
        let n = stream.read(&mut buffer).unwrap();
        String::from_utf8_lossy(&buffer[..n]).to_string()
    })
    .await
    .unwrap();
    assert!(response.starts_with("HTTP/1.1 503"), "{response}");
    assert!(response.contains("application/problem+json"), "{response}");
    assert!(response.contains("/problems/timeout"), "{response}");
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn past_its_posts_per_minute_a_client_gets_429_with_retry_after_and_reads_stay_open() {
    let (_dir, db) = temp_db();
    let cached = store_with_a_cached_orbit(&db).await;
    let server = Server::live_with(&db, Arc::new(GateEngine::default()), |c| c.posts_per_minute = 3).await;
    for _ in 0..3 {
        assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
    }
    let r = server.post("/v1/gaits", &cached).await;
    let retry: u64 = r.headers()["retry-after"].to_str().unwrap().parse().unwrap();
    assert!((1..=20).contains(&retry), "Retry-After {retry}");
    let p = problem(r, StatusCode::TOO_MANY_REQUESTS).await;
    assert_eq!(p["type"], "/problems/rate-limited", "{p}");
    // Reads are not limited.
    for _ in 0..10 {
        assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    }
    server.stop().await;
    // Without the setting there is no limit.
    let server = Server::live(&db, Arc::new(GateEngine::default())).await;
    for _ in 0..20 {
        assert_eq!(server.post("/v1/gaits", &cached).await.status(), StatusCode::OK);
    }
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_slow_header_connection_is_closed_after_the_header_timeout() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let (_dir, db) = temp_db();
    let server = Server::live_with(&db, Arc::new(GateEngine::default()), |c| c.header_read_timeout_secs = 1).await;
    let addr = server.addr();
    for partial in ["GET /healthz HTTP/1.1\r\nHost: x\r\n", ""] {
        let mut stream = tokio::net::TcpStream::connect(&addr).await.unwrap();
        stream.write_all(partial.as_bytes()).await.unwrap();
        let start = Instant::now();
        // The server answers (408) or closes; either way the read ends.
        let mut buf = Vec::new();
        let read = tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut buf)).await;
        assert!(read.is_ok(), "{partial:?}: the connection was still open after 10 s");
        let took = start.elapsed();
        assert!(
            took >= Duration::from_millis(900),
            "{partial:?}: closed after {took:?}, before the timeout"
        );
    }
    // Meanwhile a normal request is served.
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    server.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_chunked_body_over_the_limit_is_the_same_problem_as_an_announced_one() {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let (_dir, db) = temp_db();
    let server = Server::live(&db, Arc::new(GateEngine::default())).await;
    // Announced: Content-Length over the limit.
    let big = format!("{{\"gait\": \"{}\", \"speed\": 1.0}}", "x".repeat(200_000));
    let announced = problem(server.post_raw("/v1/gaits", &big).await, StatusCode::PAYLOAD_TOO_LARGE).await;
    // Chunked: the length is found while reading.
    let addr = server.addr();
    let mut stream = tokio::net::TcpStream::connect(&addr).await.unwrap();
    let head = "POST /v1/gaits HTTP/1.1\r\nHost: x\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\nConnection: close\r\n\r\n";
    stream.write_all(head.as_bytes()).await.unwrap();
    let chunk = "x".repeat(16 * 1024);
    for _ in 0..13 {
        // The server may answer and close before it has read it all.
        if stream
            .write_all(format!("{:x}\r\n{chunk}\r\n", chunk.len()).as_bytes())
            .await
            .is_err()
        {
            break;
        }
    }
    let _ = stream.write_all(b"0\r\n\r\n").await;
    let mut response = Vec::new();
    let _ = tokio::time::timeout(Duration::from_secs(10), stream.read_to_end(&mut response)).await;
    let text = String::from_utf8_lossy(&response);
    assert!(text.starts_with("HTTP/1.1 413"), "{text}");
    assert!(text.contains(announced["type"].as_str().unwrap()), "{text}");
    assert_eq!(announced["type"], "/problems/body-too-large");
    server.stop().await;
}

/// Resident set size of this process, in bytes (Linux).
fn rss_bytes() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn clients_that_never_read_a_large_trajectory_do_not_grow_memory() {
    use tokio::io::AsyncWriteExt;
    let (_dir, db) = temp_db();
    let cached = store_with_a_cached_orbit(&db).await;
    let server = Server::live(&db, Arc::new(GateEngine::default())).await;
    let orbit: Value = server.post("/v1/gaits", &cached).await.json().await.unwrap();
    let path = format!("/v1/orbits/{}/trajectory?rate_hz=10000&strides=3", orbit["id"]);
    // One client that reads: the streamed document is whole and parses.
    let r = server.get(&path).await;
    assert_eq!(r.status(), StatusCode::OK);
    let text = r.text().await.unwrap();
    let size = text.len();
    let body: Value = serde_json::from_str(&text).unwrap();
    let rows = body["rows"].as_array().unwrap();
    assert!(rows.len() > 40_000, "{} rows", rows.len());
    assert_eq!(
        rows[0].as_array().unwrap().len(),
        body["columns"].as_array().unwrap().len()
    );
    let csv = server.get(&format!("{path}&format=csv")).await.text().await.unwrap();
    assert_eq!(csv.lines().count(), rows.len() + 1);
    drop((text, body, csv));
    // Fifty that ask for it and never read.
    let before = rss_bytes();
    let addr = server.addr();
    let mut idle = Vec::new();
    for _ in 0..50 {
        let mut stream = tokio::net::TcpStream::connect(&addr).await.unwrap();
        let request = format!("GET {path} HTTP/1.1\r\nHost: x\r\n\r\n");
        stream.write_all(request.as_bytes()).await.unwrap();
        idle.push(stream);
    }
    tokio::time::sleep(Duration::from_secs(3)).await;
    let grown = rss_bytes().saturating_sub(before);
    eprintln!(
        "a {} MB trajectory, 50 clients that do not read: RSS grew by {} MB",
        size >> 20,
        grown >> 20
    );
    assert!(grown < 200 << 20, "RSS grew by {} MB", grown >> 20);
    // The server still answers.
    assert_eq!(server.get("/healthz").await.status(), StatusCode::OK);
    drop(idle);
    server.stop().await;
}
