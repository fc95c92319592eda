//! The recomposite service: HTTP over a live `Session`.
//!
//! The work (validate, dirty tiles, recomposite in parallel, commit atomically) is done by
//! `relight_core::live::Session`; this module only puts it on the wire. `routes` declares every
//! route; `handlers`, `events` (server-sent change feed) and `metrics` (Prometheus text)
//! answer them; `api` is the JSON on the wire; `error` is the `{"error": "..."}` refusal;
//! `preview` serves the preview page (embedded from `web/`) and the scene geometry it draws,
//! written by `glb`. `guard` refuses uninvited requests (Host, Origin, token, declared body
//! size) before any handler; `listener` is the accept loop (connection limit, timeouts).
//! All handlers share one `Arc<AppState>`. Where a bake comes from is the command line's
//! business (`src/cli/`).

#![deny(missing_docs)]

pub mod api;
pub mod bundle;
mod error;
mod events;
mod glb;
mod guard;
mod handlers;
mod listener;
mod metrics;
mod preview;
mod routes;
mod three_example;

use std::future::Future;
use std::sync::Arc;
use std::time::Duration;

use tokio::net::TcpListener;
use tokio::sync::watch;

pub use error::ApiError;
pub use guard::{Token, TOKEN_ENV};
pub use metrics::Metrics;
pub use preview::SceneGlb;
pub use routes::router;
pub use three_example::default_three_dir;

use relight_core::live::Session;

/// What every handler shares.
pub struct AppState {
    /// The live session: the bake, the current state and the finished tiles.
    pub session: Session,
    /// The request and change counts `GET /metrics` reports.
    pub metrics: Metrics,
    /// The scene geometry `GET /api/scene.glb` answers, built once at start-up.
    pub scene_glb: preview::SceneGlb,
    /// The three.js npm package the example page loads (`three_example`).
    pub three_dir: std::path::PathBuf,
    /// Flips to true when the server begins shutting down (ends the event streams).
    shutdown: watch::Sender<bool>,
    /// Event streams open now, and the most that may be (`events::MAX_SHARE` of the
    /// connection limit): the rest of the connections stay free for health checks, reads
    /// and changes, however many idle subscribers there are.
    pub(crate) event_streams: std::sync::atomic::AtomicUsize,
    pub(crate) max_event_streams: std::sync::atomic::AtomicUsize,
}

impl AppState {
    /// The state for serving `session` without scene geometry (`/api/scene.glb` answers 404)
    /// and with the default three.js package (`default_three_dir`).
    pub fn new(session: Session) -> Arc<AppState> {
        AppState::with_scene_glb(
            session,
            preview::SceneGlb::unavailable("the server was started without the scene geometry"),
        )
    }

    /// `with_scene_glb`, with the three.js package at `three_dir`.
    pub fn with_three_dir(
        session: Session,
        scene_glb: preview::SceneGlb,
        three_dir: std::path::PathBuf,
    ) -> Arc<AppState> {
        Arc::new(AppState {
            session,
            metrics: Metrics::default(),
            scene_glb,
            three_dir,
            shutdown: watch::Sender::new(false),
            event_streams: std::sync::atomic::AtomicUsize::new(0),
            max_event_streams: std::sync::atomic::AtomicUsize::new(events::stream_limit(
                DEFAULT_MAX_CONNECTIONS,
            )),
        })
    }

    /// `new`, with the geometry for the preview page's 3D view.
    pub fn with_scene_glb(session: Session, scene_glb: preview::SceneGlb) -> Arc<AppState> {
        AppState::with_three_dir(session, scene_glb, three_example::default_three_dir())
    }

    /// Ends every open event stream, so graceful shutdown is not held up by them.
    pub fn begin_shutdown(&self) {
        self.shutdown.send_replace(true);
    }
}

/// How the server meets the network: who may change the state, and how long and how many
/// connections it keeps. The default is what `relight serve` on loopback without flags has.
#[derive(Clone, Debug)]
pub struct ServeConfig {
    /// The bearer token every change must carry; required to serve a non-loopback address.
    pub token: Option<Token>,
    /// More names the Host header may carry (`NAME`: any port, or `NAME:PORT`).
    pub allowed_hosts: Vec<String>,
    /// Origins that may call the API from a browser (CORS), and change it.
    pub cors_origins: Vec<String>,
    /// Connections open at once; over it the oldest idle one is closed, else the new one.
    pub max_connections: usize,
    /// Time to send a request's head; also how long an idle keep-alive connection is kept.
    pub header_timeout: Duration,
    /// Time for a change's body to arrive whole (408 after it).
    pub body_timeout: Duration,
}

impl Default for ServeConfig {
    fn default() -> Self {
        ServeConfig {
            token: None,
            allowed_hosts: Vec::new(),
            cors_origins: Vec::new(),
            max_connections: DEFAULT_MAX_CONNECTIONS,
            header_timeout: DEFAULT_TIMEOUT,
            body_timeout: DEFAULT_TIMEOUT,
        }
    }
}

/// `ServeConfig::max_connections` by default: well under the usual 1024-descriptor limit
/// with the bake's files and the runtime's own; raise `ulimit -n` to go higher.
pub const DEFAULT_MAX_CONNECTIONS: usize = 512;
/// The header and body timeouts by default: a loopback or LAN client sends a head or a
/// 64 KiB body in milliseconds; ten seconds leaves room for a slow link.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(10);
/// Largest request body accepted (413 above it): a batch of changes for hundreds of lights.
pub const MAX_BODY_BYTES: usize = 64 * 1024;

impl ServeConfig {
    /// Why the server must not start on `addr` with this configuration, if it must not.
    pub fn refusal(&self, addr: std::net::SocketAddr) -> Option<String> {
        if !addr.ip().is_loopback() && self.token.is_none() {
            return Some(format!(
                "{addr} is not a loopback address: anyone who can reach it could change the state, so a token is required (--token-file PATH, or the environment variable {})",
                guard::TOKEN_ENV
            ));
        }
        if self.max_connections < 2 {
            return Some(format!(
                "--max-connections {} is too few: at least 2",
                self.max_connections
            ));
        }
        if self.header_timeout.is_zero() || self.body_timeout.is_zero() {
            return Some("the header and body timeouts must be longer than zero".into());
        }
        guard::Guard::new(self, Some(addr)).err()
    }
}

/// Serves `app` on `listener` with the default `ServeConfig` until `shutdown` completes,
/// then finishes the requests in flight and returns.
pub async fn serve(
    listener: TcpListener,
    app: Arc<AppState>,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    serve_with(listener, app, ServeConfig::default(), shutdown).await
}

/// `serve` with `config`; refuses (`InvalidInput`) a configuration `ServeConfig::refusal`
/// names a reason against.
pub async fn serve_with(
    listener: TcpListener,
    app: Arc<AppState>,
    config: ServeConfig,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let bound = listener.local_addr()?;
    let invalid = |reason: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, reason);
    if let Some(reason) = config.refusal(bound) {
        return Err(invalid(reason));
    }
    let guard = guard::Guard::new(&config, Some(bound)).map_err(invalid)?;
    app.max_event_streams.store(
        events::stream_limit(config.max_connections),
        std::sync::atomic::Ordering::Relaxed,
    );
    let router = routes::router_with(app.clone(), Arc::new(guard));
    let limits = listener::Limits {
        max_connections: config.max_connections,
        header_timeout: config.header_timeout,
    };
    listener::run(listener, router, limits, async move {
        shutdown.await;
        app.begin_shutdown();
    })
    .await
}

/// Listens for Ctrl-C (SIGINT) and, on Unix, SIGTERM, and returns a future that completes on
/// the first of them. The handlers are installed here, before the future is first polled: a
/// signal that arrives once the caller has announced the address (and a client has been
/// served) must shut down gracefully, not kill the process by the default action. Must be
/// called inside the Tokio runtime. If a signal cannot be listened for, the future waits on
/// the others (or forever) and says so.
pub fn shutdown_signal() -> impl Future<Output = ()> + Send + 'static {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let listen = |kind: SignalKind, name: &'static str| match signal(kind) {
            Ok(stream) => Some((stream, name)),
            Err(error) => {
                tracing::warn!("cannot listen for {name} ({error}); stop the server another way");
                None
            }
        };
        let interrupt = listen(SignalKind::interrupt(), "Ctrl-C");
        let terminate = listen(SignalKind::terminate(), "SIGTERM");
        async move {
            let received = |signal: Option<(tokio::signal::unix::Signal, &'static str)>| async move {
                match signal {
                    Some((mut stream, name)) => {
                        stream.recv().await;
                        name
                    }
                    None => std::future::pending().await,
                }
            };
            let name = tokio::select! {
                name = received(interrupt) => name,
                name = received(terminate) => name,
            };
            tracing::info!("{name}: shutting down");
        }
    }
    #[cfg(not(unix))]
    {
        async {
            match tokio::signal::ctrl_c().await {
                Ok(()) => tracing::info!("Ctrl-C: shutting down"),
                Err(error) => {
                    tracing::warn!(
                        "cannot listen for Ctrl-C ({error}); stop the server another way"
                    );
                    std::future::pending::<()>().await
                }
            }
        }
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::shutdown_signal;
    use std::time::Duration;

    /// A signal that arrives before the future is first polled is still seen: the handler was
    /// installed by `shutdown_signal` itself. (Were it installed on first poll, SIGTERM's
    /// default action would end this test binary here.)
    #[test]
    fn a_signal_before_the_first_poll_completes_the_future() {
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .expect("runtime");
        runtime.block_on(async {
            let shutdown = shutdown_signal();
            let sent = std::process::Command::new("kill")
                .args(["-TERM", &std::process::id().to_string()])
                .status()
                .expect("kill -TERM");
            assert!(sent.success());
            tokio::time::timeout(Duration::from_secs(10), shutdown)
                .await
                .expect("the signal sent before the first poll completes the future");
        });
    }
}
