//! The Host check (DNS rebinding), cross-origin changes refused, and CORS headers only for
//! the configured origins.

use relight_server::api::StateView;
use relight_server::ServeConfig;

use super::{a_light, http, raw, start};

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
