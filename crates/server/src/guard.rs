//! The gate every request passes before its route: nobody uninvited changes the state.
//!
//! - **Host** must name this server (DNS rebinding): the IP literal the connection arrived
//!   at, the bound address, the loopback names (`localhost`, `127.0.0.1`, `[::1]`) with the
//!   bound port when bound to loopback or to every address, or a `--allow-host` name;
//!   anything else is 421, a missing Host 400.
//! - A **declared body** over `MAX_BODY_BYTES` is 413 before a byte of it is read.
//! - A **change** (any method but GET, HEAD and OPTIONS) carrying an `Origin` that is neither
//!   this server's own (`http://` or `https://` + an allowed Host) nor a `--cors-origin` is
//!   403; so is one without `Origin` that says `Sec-Fetch-Site: cross-site`.
//! - With a **token** configured, a change must carry `Authorization: Bearer <token>`
//!   (compared in constant time with `subtle`); otherwise 401 with `WWW-Authenticate`.
//!   Reads stay open.
//!
//! What passed is left in the request's extensions: `Caller` (peer address, whether a token
//! authenticated it) for the change log, and `BodyDeadline` for `api::JsonBody`. The
//! Content-Type of a change is checked where its body is read (`api::JsonBody`: 415).

use std::net::{IpAddr, SocketAddr};
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use axum::extract::{ConnectInfo, FromRequestParts, Request, State};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, HeaderValue, Method, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use subtle::ConstantTimeEq;

use super::error::ApiError;
use super::{ServeConfig, MAX_BODY_BYTES};

/// The environment variable `serve` reads the token from when `--token-file` is not given.
pub const TOKEN_ENV: &str = "RELIGHT_TOKEN";
/// The shortest token accepted, in bytes (after trimming).
pub const MIN_TOKEN_BYTES: usize = 16;

/// The bearer token changes must carry. Never printed: `Debug` shows its length only.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(Vec<u8>);

impl Token {
    /// `text` trimmed; refused if empty or shorter than `MIN_TOKEN_BYTES`.
    pub fn new(text: &str) -> Result<Token, String> {
        let token = text.trim();
        if token.is_empty() {
            return Err("the token is empty".into());
        }
        if token.len() < MIN_TOKEN_BYTES {
            return Err(format!(
                "the token is {} bytes long: it must be at least {MIN_TOKEN_BYTES}",
                token.len()
            ));
        }
        if token.chars().any(|c| c.is_control()) {
            return Err("the token must not contain control characters (a line break, say)".into());
        }
        Ok(Token(token.as_bytes().to_vec()))
    }

    /// The token in the file at `path` (trimmed).
    pub fn from_file(path: &Path) -> Result<Token, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("reading the token file {}: {e}", path.display()))?;
        Token::new(&text).map_err(|e| format!("the token file {}: {e}", path.display()))
    }

    /// Whether `presented` is this token, in time independent of where they differ (a
    /// different length answers at once: the length is not the secret).
    fn matches(&self, presented: &[u8]) -> bool {
        self.0.ct_eq(presented).into()
    }
}

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Token({} bytes)", self.0.len())
    }
}

/// The local address a connection arrived at (put in each request by `listener`).
#[derive(Clone, Copy, Debug)]
pub struct LocalAddr(pub SocketAddr);

/// When a request's body must have arrived whole (`api::JsonBody` answers 408 after it).
#[derive(Clone, Copy, Debug)]
pub struct BodyDeadline {
    pub at: tokio::time::Instant,
    pub timeout: Duration,
}

/// Who sent a request, as the guard saw it.
#[derive(Clone, Copy, Debug, Default)]
pub struct Caller {
    /// The peer's address (None for a router driven in process).
    pub peer: Option<SocketAddr>,
    /// Whether a configured token authenticated the request.
    pub authenticated: bool,
}

impl std::fmt::Display for Caller {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.peer {
            Some(peer) => write!(f, "{peer}"),
            None => write!(f, "in-process"),
        }
    }
}

impl<S: Send + Sync> FromRequestParts<S> for Caller {
    type Rejection = std::convert::Infallible;

    async fn from_request_parts(parts: &mut Parts, _: &S) -> Result<Self, Self::Rejection> {
        Ok(parts
            .extensions
            .get::<Caller>()
            .copied()
            .unwrap_or_default())
    }
}

/// A name the server answers to: lower-case host (IPv6 in brackets) and, if given, a port.
#[derive(Clone, Debug, PartialEq, Eq)]
struct HostName {
    name: String,
    port: Option<u16>,
}

impl HostName {
    /// `name`, `name:port`, `[v6]` or `[v6]:port`.
    fn parse(text: &str) -> Option<HostName> {
        let text = text.trim();
        let (name, port) = if let Some(rest) = text.strip_prefix('[') {
            let (inner, after) = rest.split_once(']')?;
            let port = match after {
                "" => None,
                _ => Some(after.strip_prefix(':')?),
            };
            (format!("[{inner}]"), port)
        } else {
            match text.split_once(':') {
                Some((name, port)) => (name.to_string(), Some(port)),
                None => (text.to_string(), None),
            }
        };
        let valid = |c: char| c.is_ascii_alphanumeric() || "-._:[]".contains(c);
        if name.is_empty() || !name.chars().all(valid) {
            return None;
        }
        let port = match port {
            Some(digits) => Some(digits.parse::<u16>().ok()?),
            None => None,
        };
        Some(HostName {
            name: name.to_ascii_lowercase(),
            port,
        })
    }

    fn ip(&self) -> Option<IpAddr> {
        let bare = self
            .name
            .strip_prefix('[')
            .and_then(|n| n.strip_suffix(']'))
            .unwrap_or(&self.name);
        bare.parse::<IpAddr>().ok().map(|ip| ip.to_canonical())
    }
}

/// The guard's settings, for the address the server is bound to.
#[derive(Debug)]
pub struct Guard {
    /// None: a router driven in process, which answers to the loopback names on any port.
    bound: Option<SocketAddr>,
    allowed_hosts: Vec<HostName>,
    cors_origins: Vec<String>,
    token: Option<Token>,
    body_timeout: Duration,
}

impl Guard {
    /// `config` checked: every `--allow-host` a host name and every `--cors-origin` an
    /// origin (`scheme://host[:port]`, no path).
    pub fn new(config: &ServeConfig, bound: Option<SocketAddr>) -> Result<Guard, String> {
        let allowed_hosts = config
            .allowed_hosts
            .iter()
            .map(|text| {
                HostName::parse(text).ok_or_else(|| {
                    format!("--allow-host {text:?} is not a host name (NAME or NAME:PORT)")
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let cors_origins = config
            .cors_origins
            .iter()
            .map(|text| {
                normalise_origin(text).ok_or_else(|| {
                    format!("--cors-origin {text:?} is not an origin (http://HOST[:PORT] or https://HOST[:PORT], no path)")
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Guard {
            bound,
            allowed_hosts,
            cors_origins,
            token: config.token.clone(),
            body_timeout: config.body_timeout,
        })
    }

    /// The configured CORS origins, normalised (`scheme://host[:port]`, lower case).
    pub fn cors_origins(&self) -> &[String] {
        &self.cors_origins
    }

    /// Whether `host` (a Host header or a URI authority) names this server, for a connection
    /// that arrived at `local`.
    fn host_allowed(&self, host: &str, local: Option<SocketAddr>) -> bool {
        let Some(host) = HostName::parse(host) else {
            return false;
        };
        let port = host.port.unwrap_or(80);
        let ip = host.ip();
        let same = |addr: SocketAddr| ip == Some(addr.ip().to_canonical()) && port == addr.port();
        if local.is_some_and(same) {
            return true;
        }
        if let Some(bound) = self.bound {
            if !bound.ip().is_unspecified() && same(bound) {
                return true;
            }
        }
        let loopback_name = host.name == "localhost" || ip.is_some_and(|ip| ip.is_loopback());
        let loopback_allowed = match self.bound {
            None => true,
            Some(bound) => {
                (bound.ip().is_loopback() || bound.ip().is_unspecified()) && port == bound.port()
            }
        };
        if loopback_name && loopback_allowed {
            return true;
        }
        self.allowed_hosts
            .iter()
            .any(|allowed| allowed.name == host.name && allowed.port.is_none_or(|p| p == port))
    }

    /// Whether a change from a page of `origin` may be answered.
    fn origin_allowed(&self, origin: &str, local: Option<SocketAddr>) -> bool {
        let Some(origin) = normalise_origin(origin) else {
            return false;
        };
        if self.cors_origins.contains(&origin) {
            return true;
        }
        let authority = origin
            .strip_prefix("http://")
            .or_else(|| origin.strip_prefix("https://"));
        authority.is_some_and(|authority| self.host_allowed(authority, local))
    }

    /// What the accepted Host names are, for the 421 message.
    fn describe_hosts(&self) -> String {
        let mut names: Vec<String> = Vec::new();
        match self.bound {
            Some(bound) => {
                if !bound.ip().is_unspecified() {
                    names.push(bound.to_string());
                }
                if bound.ip().is_loopback() || bound.ip().is_unspecified() {
                    let port = bound.port();
                    names.extend([
                        format!("localhost:{port}"),
                        format!("127.0.0.1:{port}"),
                        format!("[::1]:{port}"),
                    ]);
                }
            }
            None => names.push("localhost".into()),
        }
        names.extend(self.allowed_hosts.iter().map(|h| match h.port {
            Some(port) => format!("{}:{port}", h.name),
            None => h.name.clone(),
        }));
        names.join(", ")
    }
}

/// `scheme://host[:port]` lower-cased with any trailing `/` dropped; None if it is not one.
fn normalise_origin(text: &str) -> Option<String> {
    let text = text.trim().trim_end_matches('/').to_ascii_lowercase();
    let (scheme, authority) = text.split_once("://")?;
    if !matches!(scheme, "http" | "https") || authority.contains('/') {
        return None;
    }
    HostName::parse(authority)?;
    Some(text)
}

/// Whether a request of this method changes something (and so must pass the write checks).
pub fn is_change(method: &Method) -> bool {
    !matches!(*method, Method::GET | Method::HEAD | Method::OPTIONS)
}

fn refuse(status: StatusCode, message: String) -> Response {
    ApiError::new(status, message).into_response()
}

fn unauthorised(message: &str, invalid: bool) -> Response {
    let challenge = if invalid {
        "Bearer realm=\"relight\", error=\"invalid_token\""
    } else {
        "Bearer realm=\"relight\""
    };
    let mut response = refuse(StatusCode::UNAUTHORIZED, message.to_string());
    response.headers_mut().insert(
        header::WWW_AUTHENTICATE,
        HeaderValue::from_static(challenge),
    );
    response
}

fn text(headers: &HeaderMap, name: header::HeaderName) -> Option<&str> {
    headers.get(name).map(|v| v.to_str().unwrap_or("\u{fffd}"))
}

/// The middleware: refuses what must not reach a handler, and says who passed.
pub async fn check(State(guard): State<Arc<Guard>>, mut request: Request, next: Next) -> Response {
    let local = request.extensions().get::<LocalAddr>().map(|l| l.0);
    let peer = request
        .extensions()
        .get::<ConnectInfo<SocketAddr>>()
        .map(|c| c.0);
    let headers = request.headers();

    let host = text(headers, header::HOST)
        .map(str::to_string)
        .or_else(|| request.uri().authority().map(|a| a.to_string()));
    let Some(host) = host else {
        return refuse(
            StatusCode::BAD_REQUEST,
            "the request has no Host header".into(),
        );
    };
    if !guard.host_allowed(&host, local) {
        return refuse(
            StatusCode::MISDIRECTED_REQUEST,
            format!(
                "Host {host:?} is not this server: it answers to {} (start it with --allow-host NAME to accept another name)",
                guard.describe_hosts()
            ),
        );
    }

    let mut authenticated = false;
    if is_change(request.method()) {
        if let Some(origin) = text(headers, header::ORIGIN) {
            if !guard.origin_allowed(origin, local) {
                return refuse(
                    StatusCode::FORBIDDEN,
                    format!("changes from the origin {origin:?} are refused: only this server's own pages and --cors-origin origins may change the state"),
                );
            }
        } else if text(headers, header::HeaderName::from_static("sec-fetch-site"))
            .is_some_and(|site| site.eq_ignore_ascii_case("cross-site"))
        {
            return refuse(
                StatusCode::FORBIDDEN,
                "cross-site changes are refused (Sec-Fetch-Site: cross-site)".into(),
            );
        }
        if let Some(token) = &guard.token {
            let presented = text(headers, header::AUTHORIZATION).and_then(|value| {
                let (scheme, credentials) = value.trim().split_once(' ')?;
                scheme
                    .eq_ignore_ascii_case("bearer")
                    .then(|| credentials.trim())
            });
            match presented {
                None => {
                    return unauthorised(
                        "this server takes changes with a token only: send Authorization: Bearer <token> (the token it was started with, from --token-file or RELIGHT_TOKEN)",
                        false,
                    )
                }
                Some(presented) if !token.matches(presented.as_bytes()) => {
                    return unauthorised("the bearer token is not this server's", true)
                }
                Some(_) => authenticated = true,
            }
        }
    }

    if let Some(length) = text(headers, header::CONTENT_LENGTH) {
        match length.trim().parse::<u64>() {
            Ok(length) if length > MAX_BODY_BYTES as u64 => {
                return refuse(
                    StatusCode::PAYLOAD_TOO_LARGE,
                    format!(
                        "the request body is larger than the limit of {MAX_BODY_BYTES} bytes (Content-Length: {length})"
                    ),
                )
            }
            Ok(_) => {}
            Err(_) => {
                return refuse(
                    StatusCode::BAD_REQUEST,
                    format!("Content-Length {length:?} is not a number of bytes"),
                )
            }
        }
    }

    request.extensions_mut().insert(Caller {
        peer,
        authenticated,
    });
    request.extensions_mut().insert(BodyDeadline {
        at: tokio::time::Instant::now() + guard.body_timeout,
        timeout: guard.body_timeout,
    });
    next.run(request).await
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard(bound: &str, hosts: &[&str], origins: &[&str]) -> Guard {
        let config = ServeConfig {
            allowed_hosts: hosts.iter().map(|s| s.to_string()).collect(),
            cors_origins: origins.iter().map(|s| s.to_string()).collect(),
            ..ServeConfig::default()
        };
        Guard::new(&config, Some(bound.parse().expect("address"))).expect("guard")
    }

    #[test]
    fn hosts_on_loopback() {
        let g = guard("127.0.0.1:8080", &["relight.lan"], &[]);
        for ok in [
            "127.0.0.1:8080",
            "localhost:8080",
            "LOCALHOST:8080",
            "[::1]:8080",
            "relight.lan",
            "relight.lan:9000",
        ] {
            assert!(g.host_allowed(ok, None), "{ok}");
        }
        for bad in [
            "evil.example:8080",
            "localhost:8081",
            "localhost",
            "127.0.0.1",
            "10.0.0.1:8080",
            "",
            "localhost:8080:1",
            "[::1",
            "local host:8080",
        ] {
            assert!(!g.host_allowed(bad, None), "{bad}");
        }
    }

    #[test]
    fn hosts_on_every_address() {
        let g = guard("0.0.0.0:8080", &["box:8080"], &[]);
        let local: SocketAddr = "192.0.2.7:8080".parse().expect("address");
        assert!(g.host_allowed("192.0.2.7:8080", Some(local)));
        assert!(g.host_allowed("localhost:8080", Some(local)));
        assert!(g.host_allowed("box:8080", Some(local)));
        assert!(!g.host_allowed("box:80", Some(local)));
        assert!(!g.host_allowed("0.0.0.0:8080", Some(local)));
        assert!(!g.host_allowed("192.0.2.8:8080", Some(local)));
        // On a non-loopback address, the loopback names are not this server's.
        let g = guard("192.0.2.7:8080", &[], &[]);
        assert!(!g.host_allowed("localhost:8080", Some(local)));
        assert!(g.host_allowed("192.0.2.7:8080", Some(local)));
    }

    #[test]
    fn origins() {
        let g = guard("127.0.0.1:8080", &[], &["https://App.example/"]);
        assert!(g.origin_allowed("http://127.0.0.1:8080", None));
        assert!(g.origin_allowed("http://localhost:8080", None));
        assert!(g.origin_allowed("https://app.example", None));
        assert!(!g.origin_allowed("http://app.example", None));
        assert!(!g.origin_allowed("null", None));
        assert!(!g.origin_allowed("http://evil.example:8080", None));
        assert!(!g.origin_allowed("http://localhost:8080/path", None));
        let bad = ServeConfig {
            cors_origins: vec!["app.example".into()],
            ..ServeConfig::default()
        };
        assert!(Guard::new(&bad, None).is_err());
    }

    #[test]
    fn tokens() {
        assert!(Token::new("  ").is_err());
        assert!(Token::new("short").is_err());
        assert!(Token::new("0123456789\nabcdef").is_err(), "a line break");
        let token = Token::new(" 0123456789abcdef\n").expect("token");
        assert!(token.matches(b"0123456789abcdef"));
        assert!(!token.matches(b"0123456789abcdeF"));
        assert!(!token.matches(b"0123456789abcde"));
        assert_eq!(format!("{token:?}"), "Token(16 bytes)");
    }
}
