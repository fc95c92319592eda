//! Who may change the state, and what the server does under abuse, over real sockets: the
//! Host check (DNS rebinding), cross-origin changes, the bearer token, CORS only where
//! configured, `serve` refusing a non-loopback address without a token; a declared body over
//! the limit refused at once, a body that never arrives, slow and idle connections closed by
//! the header timeout and pushed out at the connection limit while `/api/health` still
//! answers, event streams outliving the timeouts and counting against the limit, and the
//! metrics' labels bounded whatever method names clients send.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use relight_core::cache::Model;
use relight_core::live::Session;
use relight_server::api::{SceneView, StateView};
use relight_server::{AppState, ServeConfig, Token, DEFAULT_TIMEOUT};
use reqwest::{Method, StatusCode};
use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::support::{gallery_bake_direct, repo_path, Lcg, TestServer};

const TOKEN: &str = "correct-horse-battery-staple";

fn session() -> Session {
    Session::new(gallery_bake_direct(), Model::Exact, None).expect("session")
}

async fn start(config: ServeConfig) -> TestServer {
    TestServer::start_with(session(), config).await
}

/// An answer read off a raw socket: status, head (lower-cased) and body.
struct Raw {
    status: u16,
    head: String,
    body: String,
}

impl Raw {
    fn header(&self, name: &str) -> Option<String> {
        self.head.lines().find_map(|line| {
            let (key, value) = line.split_once(':')?;
            (key.trim() == name).then(|| value.trim().to_string())
        })
    }

    fn error(&self) -> String {
        let body: Value = serde_json::from_str(&self.body)
            .unwrap_or_else(|_| panic!("not JSON: {:?}", self.body));
        body["error"].as_str().expect("an error").to_string()
    }
}

/// Sends `request` as it is (it should say `Connection: close`) and reads the answer whole.
async fn raw(address: SocketAddr, request: &str) -> Raw {
    let mut stream = TcpStream::connect(address).await.expect("connect");
    stream
        .write_all(request.as_bytes())
        .await
        .expect("write the request");
    read_reply(&mut stream, Duration::from_secs(5)).await
}

async fn read_reply(stream: &mut TcpStream, within: Duration) -> Raw {
    let mut bytes = Vec::new();
    let _ = tokio::time::timeout(within, stream.read_to_end(&mut bytes))
        .await
        .expect("the server answers and closes");
    let text = String::from_utf8_lossy(&bytes).to_string();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("no status line in {text:?}"));
    Raw {
        status,
        head: head.to_ascii_lowercase(),
        body: body.to_string(),
    }
}

/// `METHOD path` with `headers` (each `Name: value`), `Connection: close` and `body`.
fn http(method: &str, path: &str, headers: &[String], body: &str) -> String {
    let mut text = format!("{method} {path} HTTP/1.1\r\nConnection: close\r\n");
    for header in headers {
        text.push_str(header);
        text.push_str("\r\n");
    }
    if !body.is_empty() {
        text.push_str(&format!(
            "Content-Type: application/json\r\nContent-Length: {}\r\n",
            body.len()
        ));
    }
    text.push_str("\r\n");
    text.push_str(body);
    text
}

async fn a_light(server: &TestServer) -> String {
    let scene: SceneView = server.get_json("/api/scene").await;
    crate::support::first_modifiable(&scene)
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn host_must_name_this_server() {
    let server = start(ServeConfig {
        allowed_hosts: vec!["relight.test".into()],
        ..ServeConfig::default()
    })
    .await;
    let (address, port) = (server.address, server.address.port());
    for host in [
        format!("127.0.0.1:{port}"),
        format!("localhost:{port}"),
        format!("[::1]:{port}"),
        "relight.test".to_string(),
        format!("relight.test:{port}"),
    ] {
        let reply = raw(
            address,
            &http("GET", "/api/health", &[format!("Host: {host}")], ""),
        )
        .await;
        assert_eq!(reply.status, 200, "Host: {host}");
    }
    // A rebound name is refused for reads as well as changes: the page behind it would read
    // the scene otherwise.
    for host in [
        format!("evil.example:{port}"),
        format!("localhost:{}", port.wrapping_add(1)),
        "localhost".to_string(),
        format!("127.0.0.1.evil.example:{port}"),
    ] {
        let reply = raw(
            address,
            &http("GET", "/api/state", &[format!("Host: {host}")], ""),
        )
        .await;
        assert_eq!(reply.status, 421, "Host: {host}");
        let message = reply.error();
        assert!(
            message.contains(&host) && message.contains("--allow-host"),
            "{message}"
        );
    }
    let reply = raw(
        address,
        "GET /api/health HTTP/1.0\r\nConnection: close\r\n\r\n",
    )
    .await;
    assert_eq!(reply.status, 400);
    assert!(reply.error().contains("no Host"), "{}", reply.error());
    let metrics = server.get("/metrics").await.text().await.expect("metrics");
    assert!(
        metrics.contains(
            "relight_http_requests_total{method=\"GET\",route=\"/api/state\",status=\"421\"} 4"
        ),
        "refusals are counted:\n{metrics}"
    );
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cross_origin_changes_are_refused() {
    let server = start(ServeConfig::default()).await;
    let light = a_light(&server).await;
    let (address, port) = (server.address, server.address.port());
    let host = format!("Host: 127.0.0.1:{port}");
    let path = format!("/api/lights/{light}");
    let change = |origin: Option<&str>, extra: Option<&str>| {
        let mut headers = vec![host.clone()];
        headers.extend(origin.map(|o| format!("Origin: {o}")));
        headers.extend(extra.map(str::to_string));
        http("PATCH", &path, &headers, r#"{"on": false}"#)
    };
    for origin in [
        "http://evil.example",
        "http://evil.example:8080",
        "null",
        "https://127.0.0.1.evil.example",
        &format!("http://localhost:{}", port.wrapping_add(1)),
    ] {
        let reply = raw(address, &change(Some(origin), None)).await;
        assert_eq!(reply.status, 403, "Origin: {origin}");
        assert!(reply.error().contains("origin"), "{}", reply.error());
        assert!(
            reply.header("access-control-allow-origin").is_none(),
            "no CORS without --cors-origin"
        );
    }
    let reply = raw(address, &change(None, Some("Sec-Fetch-Site: cross-site"))).await;
    assert_eq!(reply.status, 403);
    assert!(reply.error().contains("cross-site"));
    let state: StateView = server.get_json("/api/state").await;
    assert_eq!(state.version, 0, "nothing refused changed anything");

    // A read from another origin is answered (the browser keeps it from the page, without CORS).
    let reply = raw(
        address,
        &http(
            "GET",
            "/api/state",
            &[host.clone(), "Origin: http://evil.example".into()],
            "",
        ),
    )
    .await;
    assert_eq!(reply.status, 200);
    assert!(reply.header("access-control-allow-origin").is_none());
    // The server's own page, and a client sending no Origin (curl), may change the state.
    for (origin, site) in [
        (Some(format!("http://127.0.0.1:{port}")), None),
        (
            Some(format!("http://localhost:{port}")),
            Some("Sec-Fetch-Site: same-origin"),
        ),
        (None, Some("Sec-Fetch-Site: none")),
        (None, None),
    ] {
        let reply = raw(address, &change(origin.as_deref(), site)).await;
        assert_eq!(
            reply.status, 200,
            "Origin {origin:?} {site:?}: {}",
            reply.body
        );
    }
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn cors_answers_only_configured_origins() {
    let app = "http://app.test:3000";
    let server = start(ServeConfig {
        cors_origins: vec![app.into()],
        ..ServeConfig::default()
    })
    .await;
    let light = a_light(&server).await;
    let (address, port) = (server.address, server.address.port());
    let host = format!("Host: 127.0.0.1:{port}");
    let path = format!("/api/lights/{light}");
    let preflight = |origin: &str| {
        http(
            "OPTIONS",
            &path,
            &[
                host.clone(),
                format!("Origin: {origin}"),
                "Access-Control-Request-Method: PATCH".into(),
                "Access-Control-Request-Headers: content-type, authorization".into(),
            ],
            "",
        )
    };
    let reply = raw(address, &preflight(app)).await;
    assert_eq!(reply.status, 200, "{}", reply.head);
    assert_eq!(
        reply.header("access-control-allow-origin").as_deref(),
        Some(app)
    );
    let methods = reply
        .header("access-control-allow-methods")
        .unwrap_or_default();
    assert!(
        methods.contains("patch") && methods.contains("post"),
        "{methods}"
    );
    let allowed = reply
        .header("access-control-allow-headers")
        .unwrap_or_default();
    assert!(allowed.contains("content-type") && allowed.contains("authorization"));
    let reply = raw(address, &preflight("http://evil.example")).await;
    assert!(reply.header("access-control-allow-origin").is_none());

    // The configured origin may change the state, and reads the answer.
    let reply = raw(
        address,
        &http(
            "PATCH",
            &path,
            &[host.clone(), format!("Origin: {app}")],
            r#"{"on": false}"#,
        ),
    )
    .await;
    assert_eq!(reply.status, 200, "{}", reply.body);
    assert_eq!(
        reply.header("access-control-allow-origin").as_deref(),
        Some(app)
    );
    let reply = raw(
        address,
        &http(
            "PATCH",
            &path,
            &[host.clone(), "Origin: http://evil.example".into()],
            r#"{"on": true}"#,
        ),
    )
    .await;
    assert_eq!(reply.status, 403);

    // No --cors-origin: a preflight gets no CORS header at all.
    let plain = start(ServeConfig::default()).await;
    let reply = raw(
        plain.address,
        &http(
            "OPTIONS",
            &path,
            &[
                format!("Host: 127.0.0.1:{}", plain.address.port()),
                format!("Origin: {app}"),
                "Access-Control-Request-Method: PATCH".into(),
            ],
            "",
        ),
    )
    .await;
    assert_eq!(reply.status, 405);
    assert!(reply.header("access-control-allow-origin").is_none());
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_token_guards_every_change_and_no_read() {
    let server = start(ServeConfig {
        token: Some(Token::new(TOKEN).expect("token")),
        ..ServeConfig::default()
    })
    .await;
    let light = a_light(&server).await;
    let client = &server.client;
    let patch = |auth: Option<String>, path: String, body: &'static str| {
        let mut request = client
            .patch(server.url(&path))
            .header("content-type", "application/json")
            .body(body);
        if let Some(auth) = auth {
            request = request.header("authorization", auth);
        }
        request.send()
    };
    let light_path = format!("/api/lights/{light}");
    for (auth, invalid) in [
        (None, false),
        (Some("Bearer".to_string()), false),
        (Some(format!("Basic {TOKEN}")), false),
        (Some("Bearer wrong-token-wrong-token".to_string()), true),
        (Some(format!("Bearer {TOKEN}x")), true),
        (Some(format!("Bearer {}", &TOKEN[1..])), true),
    ] {
        let response = patch(auth.clone(), light_path.clone(), r#"{"on": false}"#)
            .await
            .expect("PATCH");
        assert_eq!(response.status(), StatusCode::UNAUTHORIZED, "{auth:?}");
        let challenge = response
            .headers()
            .get("www-authenticate")
            .and_then(|v| v.to_str().ok())
            .unwrap_or_default()
            .to_string();
        assert!(challenge.starts_with("Bearer"), "{challenge}");
        assert_eq!(challenge.contains("invalid_token"), invalid, "{auth:?}");
        let error: Value = response.json().await.expect("JSON");
        assert!(error["error"].as_str().is_some_and(|e| e.contains("token")));
    }
    // Every mutating route, and a method no route takes, wants the token first.
    for (method, path) in [
        (Method::POST, "/api/state".to_string()),
        (Method::PATCH, "/api/objects/anything".to_string()),
        (Method::DELETE, "/api/state".to_string()),
    ] {
        let response = server.send(method.clone(), &path, "{}".into()).await;
        assert_eq!(
            response.status(),
            StatusCode::UNAUTHORIZED,
            "{method} {path}"
        );
    }
    let state: StateView = server.get_json("/api/state").await;
    assert_eq!(state.version, 0);
    // Reads stay open.
    for path in [
        "/api/health",
        "/api/scene",
        "/api/tiles/0/0.png",
        "/metrics",
        "/",
    ] {
        assert_eq!(server.get(path).await.status(), StatusCode::OK, "{path}");
    }
    for auth in [format!("Bearer {TOKEN}"), format!("bearer   {TOKEN} ")] {
        let response = patch(Some(auth.clone()), light_path.clone(), r#"{"on": false}"#)
            .await
            .expect("PATCH");
        assert_eq!(response.status(), StatusCode::OK, "{auth:?}");
    }
    let state: StateView = server.get_json("/api/state").await;
    assert!(!state.lights[&light].on && state.version == 1);
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn serve_refuses_a_non_loopback_address_without_a_token() {
    let listener = tokio::net::TcpListener::bind("0.0.0.0:0")
        .await
        .expect("bind");
    let app = AppState::new(session());
    let error = relight_server::serve(listener, app.clone(), async {})
        .await
        .expect_err("refused");
    assert_eq!(error.kind(), std::io::ErrorKind::InvalidInput);
    let message = error.to_string();
    assert!(
        message.contains("--token-file") && message.contains("RELIGHT_TOKEN"),
        "{message}"
    );
    // With a token it serves (and stops at once here).
    let listener = tokio::net::TcpListener::bind("0.0.0.0:0")
        .await
        .expect("bind");
    let config = ServeConfig {
        token: Some(Token::new(TOKEN).expect("token")),
        ..ServeConfig::default()
    };
    relight_server::serve_with(listener, app, config, async {})
        .await
        .expect("serves with a token");

    // The command line says so before it bakes anything, and checks the token file.
    let dir = tempfile::tempdir().expect("temp dir");
    let short = dir.path().join("short.token");
    std::fs::write(&short, "  too short \n").expect("write");
    for (args, needles) in [
        (
            vec!["--addr", "0.0.0.0:0"],
            vec!["--token-file", "RELIGHT_TOKEN", "0.0.0.0"],
        ),
        (
            vec![
                "--addr",
                "127.0.0.1:0",
                "--token-file",
                short.to_str().expect("path"),
            ],
            vec!["short.token", "at least 16"],
        ),
        (
            vec!["--addr", "127.0.0.1:0", "--cors-origin", "app.test"],
            vec!["--cors-origin", "not an origin"],
        ),
    ] {
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_relight"))
            .arg("serve")
            .arg(dir.path().join("no-scene.gltf"))
            .args(&args)
            .env_remove("RELIGHT_TOKEN")
            .output()
            .expect("running relight serve");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert!(!output.status.success(), "{args:?}");
        for needle in needles {
            assert!(stderr.contains(needle), "{args:?}: {stderr}");
        }
        assert!(
            !stderr.contains("no-scene"),
            "refused before loading anything: {stderr}"
        );
    }
}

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

#[test]
fn an_accepted_change_is_logged_with_who_made_it() {
    let dir = tempfile::tempdir().expect("temp dir");
    let token_file = dir.path().join("token");
    std::fs::write(&token_file, format!("{TOKEN}\n")).expect("write");
    let bake_dir = dir.path().join("cornell.bake");
    let scene = repo_path("scenes/cornell.gltf");
    let server = crate::support::ServeProcess::start_with(
        dir.path(),
        &[
            scene.to_str().expect("path"),
            "--bake-dir",
            bake_dir.to_str().expect("path"),
            "--addr",
            "127.0.0.1:0",
            "--atlas-size",
            "64",
            "--tile-size",
            "16",
            "--area-samples",
            "1",
            "--subsamples",
            "1",
            "--bounces",
            "0",
            "--token-file",
            token_file.to_str().expect("path"),
        ],
        &["RELIGHT_TOKEN"],
    );
    let address = server.address.clone();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime");
    let light = runtime.block_on(async {
        let client = reqwest::Client::new();
        let state: StateView = client
            .get(format!("http://{address}/api/state"))
            .send()
            .await
            .expect("GET")
            .json()
            .await
            .expect("JSON");
        let light = state.lights.keys().next().expect("a light").clone();
        let url = format!("http://{address}/api/lights/{light}");
        let refused = client
            .patch(&url)
            .header("content-type", "application/json")
            .body(r#"{"on": false}"#)
            .send()
            .await
            .expect("PATCH");
        assert_eq!(refused.status(), StatusCode::UNAUTHORIZED);
        let accepted = client
            .patch(&url)
            .header("content-type", "application/json")
            .header("authorization", format!("Bearer {TOKEN}"))
            .body(r#"{"intensity": [2, 1, 0.5]}"#)
            .send()
            .await
            .expect("PATCH");
        assert_eq!(accepted.status(), StatusCode::OK);
        light
    });
    let (_, log) = server.interrupt();
    let log = strip_ansi(&log);
    assert!(log.contains("changes need the bearer token"), "{log}");
    let accepted: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("change accepted"))
        .collect();
    assert_eq!(accepted.len(), 1, "one change accepted:\n{log}");
    let line = accepted[0];
    for needle in [
        " INFO ",
        "peer=127.0.0.1:",
        "token=true",
        "version=1",
        &format!("{light:?}.intensity=[2,1,0.5]"),
    ] {
        assert!(line.contains(needle), "{needle:?} missing from {line:?}");
    }
}

/// `text` without ANSI colour sequences (ESC [ ... letter).
fn strip_ansi(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for c in chars.by_ref() {
                if c.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}
