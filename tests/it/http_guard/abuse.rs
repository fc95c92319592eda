//! Abuse over raw sockets: a declared body over the limit refused at once, a body that never
//! arrives timed out, slow and idle connections closed by the header timeout and pushed out
//! at the connection limit while `/api/health` still answers, event streams outliving the
//! timeouts and counting against the limit, and the metrics' labels bounded whatever method
//! names clients send.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use relight_server::api::StateView;
use relight_server::{ServeConfig, DEFAULT_TIMEOUT};
use reqwest::{Method, StatusCode};
use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::support::Lcg;

use super::{a_light, http, raw, read_reply, start};

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_declared_body_over_the_limit_is_refused_at_once() {
    let server = start(ServeConfig::default()).await;
    let light = a_light(&server).await;
    let mut stream = TcpStream::connect(server.address).await.expect("connect");
    let head = format!(
        "PATCH /api/lights/{light} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nContent-Type: application/json\r\nContent-Length: 10000000000\r\n\r\n",
        server.address.port()
    );
    // Refused from the head alone: well before the 10 s body timeout could end the wait.
    // (Bounds here and below are loose against the timeouts they tell apart, so a loaded
    // machine does not flake them.)
    stream.write_all(head.as_bytes()).await.expect("write");
    let reply = read_reply(&mut stream, DEFAULT_TIMEOUT / 2).await;
    assert_eq!(reply.status, 413);
    assert!(reply.error().contains("10000000000"), "{}", reply.error());
    // A body that streams past the limit without declaring it (chunked): 413 too.
    let mut request = format!(
        "POST /api/state HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nConnection: close\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n",
        server.address.port()
    );
    for _ in 0..100 {
        request.push_str(&format!("400\r\n{}\r\n", " ".repeat(1024)));
    }
    request.push_str("0\r\n\r\n");
    let reply = raw(server.address, &request).await;
    assert_eq!(reply.status, 413);
    assert!(
        reply.error().contains("larger than the limit"),
        "{}",
        reply.error()
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_body_that_never_arrives_times_out() {
    let server = start(ServeConfig {
        body_timeout: Duration::from_secs(1),
        ..ServeConfig::default()
    })
    .await;
    let light = a_light(&server).await;
    let mut stream = TcpStream::connect(server.address).await.expect("connect");
    let head = format!(
        "PATCH /api/lights/{light} HTTP/1.1\r\nHost: 127.0.0.1:{}\r\nContent-Type: application/json\r\nContent-Length: 40\r\n\r\n{{\"on\":",
        server.address.port()
    );
    let started = Instant::now();
    stream.write_all(head.as_bytes()).await.expect("write");
    let reply = read_reply(&mut stream, DEFAULT_TIMEOUT).await;
    let took = started.elapsed();
    assert_eq!(reply.status, 408);
    assert!(
        reply.error().contains("did not arrive"),
        "{}",
        reply.error()
    );
    // The configured 1 s, not the 10 s default: never sooner, and well before the default.
    assert!(
        took >= Duration::from_millis(900) && took < DEFAULT_TIMEOUT / 2,
        "{took:?}"
    );
    let state: StateView = server.get_json("/api/state").await;
    assert_eq!(state.version, 0);
}

/// A socket that sends a request head one byte per `every`, until closed or told to stop.
fn trickle(address: SocketAddr, every: Duration) -> tokio::task::JoinHandle<Option<Duration>> {
    tokio::spawn(async move {
        let started = Instant::now();
        let mut stream = TcpStream::connect(address).await.ok()?;
        // Never a complete head: the padding header goes on and on.
        let mut head = b"GET /api/health HTTP/1.1\r\nHost: 127.0.0.1\r\nX-Padding: ".to_vec();
        head.extend([b'a'; 200]);
        let mut buffer = [0u8; 256];
        for byte in head {
            if stream.write_all(&[byte]).await.is_err() {
                return Some(started.elapsed());
            }
            // Closed by the server (EOF, an answer, or a reset) while we wait?
            match tokio::time::timeout(every, stream.read(&mut buffer)).await {
                Err(_) => {}
                Ok(_) => return Some(started.elapsed()),
            }
        }
        None
    })
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn slow_headers_are_cut_off_and_cannot_lock_out_health() {
    // A long header timeout: only the connection limit's eviction can make room.
    let server = start(ServeConfig {
        max_connections: 64,
        header_timeout: Duration::from_secs(30),
        ..ServeConfig::default()
    })
    .await;
    let slow: Vec<_> = (0..200)
        .map(|_| trickle(server.address, Duration::from_secs(1)))
        .collect();
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let mut worst = Duration::ZERO;
    for _ in 0..5 {
        let started = Instant::now();
        // Locked out, it would wait for the 30 s header timeout: a third of that is loose.
        let response = tokio::time::timeout(
            Duration::from_secs(10),
            reqwest::Client::new().get(server.url("/api/health")).send(),
        )
        .await
        .expect("/api/health answers within 10 s under 200 slow sockets")
        .expect("GET /api/health");
        assert_eq!(response.status(), StatusCode::OK);
        worst = worst.max(started.elapsed());
    }
    println!("/api/health under 200 slow sockets (limit 64): worst of 5 {worst:?}");
    // At most the limit of them stay open (the evicted ones see their close within a beat;
    // polled, not slept on, so a loaded machine only waits longer).
    let deadline = Instant::now() + DEFAULT_TIMEOUT;
    let mut open = slow.iter().filter(|t| !t.is_finished()).count();
    while open > 64 && Instant::now() < deadline {
        tokio::time::sleep(Duration::from_millis(50)).await;
        open = slow.iter().filter(|t| !t.is_finished()).count();
    }
    assert!(open <= 64, "{open} slow sockets still open");
    for task in slow {
        task.abort();
    }

    // A short header timeout closes every slow socket, and an idle keep-alive one.
    let server = start(ServeConfig {
        header_timeout: Duration::from_secs(1),
        ..ServeConfig::default()
    })
    .await;
    let slow: Vec<_> = (0..20)
        .map(|_| trickle(server.address, Duration::from_millis(300)))
        .collect();
    let mut idle = TcpStream::connect(server.address).await.expect("connect");
    let request = format!(
        "GET /api/health HTTP/1.1\r\nHost: 127.0.0.1:{}\r\n\r\n",
        server.address.port()
    );
    idle.write_all(request.as_bytes()).await.expect("write");
    let mut buffer = vec![0u8; 4096];
    let n = idle.read(&mut buffer).await.expect("an answer");
    assert!(String::from_utf8_lossy(&buffer[..n]).starts_with("HTTP/1.1 200"));
    for task in slow {
        let closed_after = tokio::time::timeout(DEFAULT_TIMEOUT, task)
            .await
            .expect("closed before the 10 s default timeout")
            .expect("task")
            .expect("closed by the server");
        // By the configured 1 s timeout: never sooner, and well before the 10 s default.
        assert!(
            closed_after >= Duration::from_millis(900) && closed_after < DEFAULT_TIMEOUT / 2,
            "a slow socket closed after {closed_after:?}"
        );
    }
    let eof = tokio::time::timeout(DEFAULT_TIMEOUT / 2, idle.read(&mut buffer))
        .await
        .expect("the idle connection is closed by the 1 s timeout, not the 10 s default");
    assert!(matches!(eof, Ok(0) | Err(_)), "{eof:?}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn event_streams_outlive_the_timeouts_and_cannot_take_the_connections_writers_need() {
    let server = start(ServeConfig {
        max_connections: 4,
        header_timeout: Duration::from_secs(1),
        ..ServeConfig::default()
    })
    .await;
    let light = a_light(&server).await;
    let mut first = server.get("/api/events").await;
    let second = server.get("/api/events").await;
    assert_eq!(first.status(), StatusCode::OK);
    assert_eq!(second.status(), StatusCode::OK);
    // Half the connection limit streams: a third subscriber is answered 503 at once,
    // naming the limit and the routes to poll instead.
    let third = server.get("/api/events").await;
    assert_eq!(third.status(), StatusCode::SERVICE_UNAVAILABLE);
    let error: Value = third.json().await.expect("JSON");
    let error = error["error"].as_str().unwrap_or_default().to_string();
    assert!(
        error.contains("event streams") && error.contains("/api/changes"),
        "{error}"
    );
    // Health and changes still get connections, however many subscribers wait.
    let health = raw(
        server.address,
        &http(
            "GET",
            "/api/health",
            &[format!("Host: 127.0.0.1:{}", server.address.port())],
            "",
        ),
    )
    .await;
    assert_eq!(health.status, 200, "{}", health.body);
    // Past the header timeout, the stream still delivers.
    tokio::time::sleep(Duration::from_millis(2500)).await;
    drop(second);
    // The closed stream's place is free again, once the server has seen it close (polled).
    let deadline = Instant::now() + DEFAULT_TIMEOUT;
    let again = loop {
        let again = server.get("/api/events").await;
        if again.status() == StatusCode::OK || Instant::now() >= deadline {
            break again;
        }
        tokio::time::sleep(Duration::from_millis(50)).await;
    };
    assert_eq!(again.status(), StatusCode::OK);
    let applied = server
        .change(
            Method::PATCH,
            &format!("/api/lights/{light}"),
            serde_json::json!({"on": false}),
        )
        .await;
    let mut seen = String::new();
    while !seen.contains("event: change") {
        let chunk = tokio::time::timeout(Duration::from_secs(5), first.chunk())
            .await
            .expect("an event within 5 s")
            .expect("stream")
            .expect("the stream stays open");
        seen.push_str(&String::from_utf8_lossy(&chunk));
    }
    assert!(seen.contains(&format!("id: {}", applied.version)), "{seen}");
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn metrics_labels_stay_bounded_whatever_the_method() {
    let server = start(ServeConfig::default()).await;
    let mut rng = Lcg(7);
    let client = reqwest::Client::new();
    let before = server
        .get("/metrics")
        .await
        .text()
        .await
        .expect("text")
        .len();
    for _ in 0..200 {
        let name: String = (0..10_000)
            .map(|_| (b'A' + rng.below(26) as u8) as char)
            .collect();
        let method = Method::from_bytes(name.as_bytes()).expect("a method token");
        let response = client
            .request(method, server.url("/api/health"))
            .send()
            .await
            .expect("request");
        assert_eq!(response.status(), StatusCode::METHOD_NOT_ALLOWED);
    }
    let text = server.get("/metrics").await.text().await.expect("text");
    assert!(
        text.contains(
            "relight_http_requests_total{method=\"other\",route=\"/api/health\",status=\"405\"} 200"
        ),
        "{text}"
    );
    assert!(
        text.len() < before + 1024,
        "/metrics grew from {before} to {} bytes",
        text.len()
    );
}
