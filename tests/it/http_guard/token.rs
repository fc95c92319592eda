//! The bearer token guards every change and no read; `serve` refuses a non-loopback address
//! without one; an accepted change is logged with who made it.

use relight_server::api::StateView;
use relight_server::{AppState, ServeConfig, Token};
use reqwest::{Method, StatusCode};
use serde_json::Value;

use crate::support::repo_path;

use super::{a_light, session, start, TOKEN};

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
