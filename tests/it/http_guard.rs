//! Who may change the state, and what the server does under abuse, over real sockets: the
//! Host check (DNS rebinding), cross-origin changes, the bearer token, CORS only where
//! configured, `serve` refusing a non-loopback address without a token; a declared body over
//! the limit refused at once, a body that never arrives, slow and idle connections closed by
//! the header timeout and pushed out at the connection limit while `/api/health` still
//! answers, event streams outliving the timeouts and counting against the limit, and the
//! metrics' labels bounded whatever method names clients send.
//!
//! Here: what the three parts share (a server on a real socket, raw HTTP requests and their
//! answers). `origins`: Host, Origin and CORS; `token`: the bearer token and who is logged;
//! `abuse`: bodies, slow and idle connections, event streams and the metrics' labels.

mod abuse;
mod origins;
mod token;

use std::net::SocketAddr;
use std::time::Duration;

use relight_core::cache::Model;
use relight_core::live::Session;
use relight_server::api::SceneView;
use relight_server::ServeConfig;
use serde_json::Value;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;

use crate::support::{gallery_bake_direct, TestServer};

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
