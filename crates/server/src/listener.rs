//! The accept loop: HTTP/1.1 connections with a header timeout and a connection limit.
//!
//! Each accepted connection is served by hyper's `http1` connection with a header read
//! timeout; hyper starts that timer whenever it waits for a request head, so it is also the
//! keep-alive idle timeout, while a response is being sent (an event stream, a large atlas)
//! no timer runs. At most `max_connections` connections are open. When one more arrives, the
//! oldest connection with no request in flight (a slow or idle one: still sending its head,
//! or between requests) is closed to make room; if every connection has a request in flight
//! (event streams count), the new one is answered 503 and closed at once, never queued. So
//! sockets that trickle their headers cannot lock a fresh client out: each new connection
//! pushes the oldest of them out, and the header timeout ends the rest.
//!
//! Every request carries the peer address (`ConnectInfo`) and the address it arrived at
//! (`guard::LocalAddr`). On shutdown the loop stops accepting, every connection finishes its
//! request in flight and closes, and `run` returns when all have.

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::future::Future;
use std::net::SocketAddr;
use std::pin::Pin;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll};
use std::time::Duration;

use axum::body::Body;
use axum::extract::ConnectInfo;
use axum::http::{header, HeaderValue, Request, Response, StatusCode};
use axum::Router;
use bytes::Bytes;
use http_body::{Frame, SizeHint};
use hyper::body::Incoming;
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{watch, Notify};
use tokio::task::JoinSet;
use tower::ServiceExt;

use super::guard::LocalAddr;

/// What the accept loop needs to know.
#[derive(Clone, Copy, Debug)]
pub struct Limits {
    pub max_connections: usize,
    pub header_timeout: Duration,
}

/// `in_flight` holds this while the connection is being closed to make room.
const EVICTED: usize = usize::MAX;

/// One open connection: how many of its requests are in flight, and the signal that closes
/// it to make room for a new one.
#[derive(Debug, Default)]
struct Slot {
    in_flight: AtomicUsize,
    evict: Notify,
}

impl Slot {
    /// Counts a request in; false if the connection is being closed.
    fn begin_request(&self) -> bool {
        self.in_flight
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n != EVICTED).then_some(n + 1)
            })
            .is_ok()
    }

    fn end_request(&self) {
        let _ = self
            .in_flight
            .fetch_update(Ordering::AcqRel, Ordering::Acquire, |n| {
                (n != EVICTED && n > 0).then(|| n - 1)
            });
    }

    /// Marks the connection for closing if no request of it is in flight.
    fn try_evict(&self) -> bool {
        let evicted = self
            .in_flight
            .compare_exchange(0, EVICTED, Ordering::AcqRel, Ordering::Acquire)
            .is_ok();
        if evicted {
            self.evict.notify_one();
        }
        evicted
    }
}

/// The open connections, oldest first.
#[derive(Debug, Default)]
struct Slots {
    open: Mutex<(u64, BTreeMap<u64, Arc<Slot>>)>,
}

enum Admission {
    Admitted(u64, Arc<Slot>),
    /// Admitted by closing the oldest connection with nothing in flight.
    MadeRoom(u64, Arc<Slot>),
    Full,
}

impl Slots {
    fn lock(&self) -> std::sync::MutexGuard<'_, (u64, BTreeMap<u64, Arc<Slot>>)> {
        self.open.lock().unwrap_or_else(|p| p.into_inner())
    }

    fn admit(&self, max: usize) -> Admission {
        let mut guard = self.lock();
        let (next, open) = &mut *guard;
        let mut made_room = false;
        if open.len() >= max {
            let idle = open
                .iter()
                .find(|(_, slot)| slot.try_evict())
                .map(|(&id, _)| id);
            match idle {
                Some(id) => {
                    open.remove(&id);
                    made_room = true;
                }
                None => return Admission::Full,
            }
        }
        let id = *next;
        *next += 1;
        let slot = Arc::new(Slot::default());
        open.insert(id, slot.clone());
        if made_room {
            Admission::MadeRoom(id, slot)
        } else {
            Admission::Admitted(id, slot)
        }
    }

    fn release(&self, id: u64) {
        self.lock().1.remove(&id);
    }
}

/// Serves `router` on `listener` until `shutdown` completes, then lets every connection
/// finish its request in flight and returns when all are closed.
pub async fn run(
    listener: TcpListener,
    router: Router,
    limits: Limits,
    shutdown: impl Future<Output = ()> + Send + 'static,
) -> std::io::Result<()> {
    let slots = Arc::new(Slots::default());
    let (stopping, stop) = watch::channel(false);
    let mut connections = JoinSet::new();
    let mut builder = hyper::server::conn::http1::Builder::new();
    builder
        .timer(TokioTimer::new())
        .header_read_timeout(limits.header_timeout)
        .keep_alive(true);
    let builder = Arc::new(builder);
    tokio::pin!(shutdown);
    loop {
        let (stream, peer) = tokio::select! {
            () = &mut shutdown => break,
            Some(_) = connections.join_next(), if !connections.is_empty() => continue,
            accepted = listener.accept() => match accepted {
                Ok(accepted) => accepted,
                Err(error) => {
                    // Out of file descriptors, say: wait a little rather than spin.
                    tracing::warn!("accepting a connection failed: {error}");
                    tokio::time::sleep(Duration::from_millis(50)).await;
                    continue;
                }
            },
        };
        // Answers go out as soon as they are written: without TCP_NODELAY, Nagle's algorithm
        // holds a response's last small segment until the client's delayed ACK (≈ 40 ms).
        if let Err(error) = stream.set_nodelay(true) {
            tracing::debug!(%peer, "TCP_NODELAY could not be set: {error}");
        }
        let (id, slot) = match slots.admit(limits.max_connections) {
            Admission::Admitted(id, slot) => (id, slot),
            Admission::MadeRoom(id, slot) => {
                tracing::debug!(%peer, "at the connection limit: closed the oldest idle connection");
                (id, slot)
            }
            Admission::Full => {
                tracing::warn!(
                    %peer,
                    limit = limits.max_connections,
                    "refused a connection: every connection has a request in flight"
                );
                refuse_full(stream, limits.max_connections);
                continue;
            }
        };
        let local = stream.local_addr().unwrap_or(peer);
        connections.spawn(serve_connection(ConnectionTask {
            stream,
            peer,
            local,
            router: router.clone(),
            builder: builder.clone(),
            slot,
            stop: stop.clone(),
            release: Release {
                slots: slots.clone(),
                id,
            },
        }));
    }
    stopping.send_replace(true);
    drop(listener);
    while connections.join_next().await.is_some() {}
    Ok(())
}

/// Removes a connection from the open set when its task ends, however it ends.
struct Release {
    slots: Arc<Slots>,
    id: u64,
}

impl Drop for Release {
    fn drop(&mut self) {
        self.slots.release(self.id);
    }
}

struct ConnectionTask {
    stream: TcpStream,
    peer: SocketAddr,
    local: SocketAddr,
    router: Router,
    builder: Arc<hyper::server::conn::http1::Builder>,
    slot: Arc<Slot>,
    stop: watch::Receiver<bool>,
    release: Release,
}

async fn serve_connection(task: ConnectionTask) {
    let ConnectionTask {
        stream,
        peer,
        local,
        router,
        builder,
        slot,
        mut stop,
        release: _release,
    } = task;
    let requests = slot.clone();
    let service = hyper::service::service_fn(move |mut request: Request<Incoming>| {
        let router = router.clone();
        let slot = requests.clone();
        async move {
            if !slot.begin_request() {
                return Ok::<_, Infallible>(closing());
            }
            request.extensions_mut().insert(ConnectInfo(peer));
            request.extensions_mut().insert(LocalAddr(local));
            let response = match router.oneshot(request.map(Body::new)).await {
                Ok(response) => response,
                Err(never) => match never {},
            };
            Ok(response.map(|body| {
                Body::new(InFlight {
                    body,
                    slot: Some(slot),
                })
            }))
        }
    });
    let connection = builder.serve_connection(TokioIo::new(stream), service);
    tokio::pin!(connection);
    let mut shutting_down = false;
    loop {
        tokio::select! {
            result = connection.as_mut() => {
                if let Err(error) = result {
                    tracing::debug!(%peer, "connection closed: {error}");
                }
                break;
            }
            () = slot.evict.notified() => {
                tracing::debug!(%peer, "closed an idle connection to make room");
                break;
            }
            _ = stop.wait_for(|stopping| *stopping), if !shutting_down => {
                shutting_down = true;
                connection.as_mut().graceful_shutdown();
            }
        }
    }
}

/// The answer to a request that arrives on a connection being closed to make room.
fn closing() -> Response<Body> {
    let mut response = Response::new(Body::from(
        "{\"error\":\"the server is at its connection limit: this connection is being closed\"}",
    ));
    *response.status_mut() = StatusCode::SERVICE_UNAVAILABLE;
    let headers = response.headers_mut();
    headers.insert(
        header::CONTENT_TYPE,
        HeaderValue::from_static("application/json"),
    );
    headers.insert(header::CONNECTION, HeaderValue::from_static("close"));
    response
}

/// Answers 503 without waiting (a fresh socket's send buffer is empty) and closes.
fn refuse_full(stream: TcpStream, limit: usize) {
    let body = format!(
        "{{\"error\":\"the server is at its limit of {limit} connections, each with a request in flight: try again later\"}}"
    );
    let reply = format!(
        "HTTP/1.1 503 Service Unavailable\r\ncontent-type: application/json\r\ncontent-length: {}\r\nconnection: close\r\nretry-after: 1\r\n\r\n{body}",
        body.len()
    );
    let _ = stream.try_write(reply.as_bytes());
}

/// A response body that counts its request as in flight until it is sent or dropped.
struct InFlight {
    body: Body,
    slot: Option<Arc<Slot>>,
}

impl InFlight {
    fn finish(&mut self) {
        if let Some(slot) = self.slot.take() {
            slot.end_request();
        }
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        self.finish();
    }
}

impl http_body::Body for InFlight {
    type Data = Bytes;
    type Error = axum::Error;

    fn poll_frame(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, axum::Error>>> {
        let this = self.get_mut();
        let polled = Pin::new(&mut this.body).poll_frame(cx);
        if let Poll::Ready(None) = polled {
            this.finish();
        }
        polled
    }

    fn is_end_stream(&self) -> bool {
        self.body.is_end_stream()
    }

    fn size_hint(&self) -> SizeHint {
        self.body.size_hint()
    }
}
