//! The service's HTTP API (tokio + axum), on a runtime of its own so the
//! capture and worker threads never share a scheduler with it:
//!
//! - `GET /status`: [`LiveStatus`](super::LiveStatus) as JSON;
//! - `GET /metrics`: the same in the Prometheus text format (`vocap_*`);
//! - `POST /session/stop`: stop the session (as SIGINT: the queued frame
//!   sets are processed, the recording finalized), answers 202;
//! - `POST /session/start`: 409 while a session runs (the service runs one
//!   session per process; start another `vocap capture`);
//! - `GET /`: a status page (per-camera fps, drops and skew, latency
//!   percentiles; refreshed every second from `/status`), served from the
//!   binary itself (no CDN: the rig is often offline). The WebGL view of
//!   the mesh and Spine comes with the live page of issue 7.
//!
//! Binding a non-loopback address needs a token; with one, the control
//! endpoints (`POST`) demand `Authorization: Bearer <token>` (401 without).
//! Unknown paths are 404, wrong methods 405, malformed requests 400: none
//! stops the service.

use super::service::StatusHandle;
use axum::Router;
use axum::extract::State;
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use std::net::SocketAddr;
use std::thread::JoinHandle;

/// The default listening address.
pub const DEFAULT_LISTEN: &str = "127.0.0.1:8750";

/// Why the HTTP API could not start.
#[derive(Debug, thiserror::Error)]
pub enum HttpError {
    /// A non-loopback address without a token.
    #[error(
        "--listen {addr} is reachable from other machines: refusing to serve the control API without --token (or listen on 127.0.0.1)"
    )]
    NoToken {
        /// The address asked for.
        addr: SocketAddr,
    },
    /// An empty token.
    #[error("--token must not be empty")]
    EmptyToken,
    /// Binding failed.
    #[error("cannot listen on {addr}: {source}")]
    Bind {
        /// The address asked for.
        addr: SocketAddr,
        /// The cause.
        source: std::io::Error,
    },
}

/// Refuse a non-loopback `addr` without a token, and an empty token.
pub fn check_listen(addr: SocketAddr, token: Option<&str>) -> Result<(), HttpError> {
    match token {
        Some("") => Err(HttpError::EmptyToken),
        None if !addr.ip().is_loopback() => Err(HttpError::NoToken { addr }),
        _ => Ok(()),
    }
}

#[derive(Clone)]
struct AppState {
    handle: StatusHandle,
    token: Option<String>,
}

/// The running HTTP API; dropping it (or [`HttpServer::shutdown`]) stops it.
pub struct HttpServer {
    addr: SocketAddr,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl HttpServer {
    /// The address actually bound (port 0 picks a free one).
    pub fn local_addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stop serving and wait for the server thread.
    pub fn shutdown(mut self) {
        self.close();
    }

    fn close(&mut self) {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for HttpServer {
    fn drop(&mut self) {
        self.close();
    }
}

/// Bind `addr` (checked by [`check_listen`]) and serve the API of `handle`
/// on a thread of its own.
pub fn serve(
    addr: SocketAddr,
    token: Option<String>,
    handle: StatusHandle,
) -> Result<HttpServer, HttpError> {
    check_listen(addr, token.as_deref())?;
    let bind = |source| HttpError::Bind { addr, source };
    let listener = std::net::TcpListener::bind(addr).map_err(bind)?;
    listener.set_nonblocking(true).map_err(bind)?;
    let local = listener.local_addr().map_err(bind)?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .thread_name("vocap-http")
        .enable_io()
        .enable_time()
        .build()
        .map_err(bind)?;
    let app = router(AppState { handle, token });
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let listener = {
        let _guard = runtime.enter();
        tokio::net::TcpListener::from_std(listener).map_err(bind)?
    };
    let thread = std::thread::Builder::new()
        .name("vocap-http".into())
        .spawn(move || {
            runtime.block_on(async move {
                let served = axum::serve(listener, app)
                    .with_graceful_shutdown(async {
                        let _ = stop_rx.await;
                    })
                    .await;
                if let Err(e) = served {
                    tracing::error!("HTTP server on {local}: {e}");
                }
            });
        })
        .expect("spawn the HTTP thread");
    tracing::info!("serving /status and /metrics on http://{local}");
    Ok(HttpServer {
        addr: local,
        stop: Some(stop_tx),
        thread: Some(thread),
    })
}

/// The status page, compiled into the binary.
const INDEX_HTML: &str = include_str!("page/index.html");

fn router(state: AppState) -> Router {
    Router::new()
        .route("/", get(index))
        .route("/status", get(status))
        .route("/metrics", get(metrics))
        .route("/session/start", post(session_start))
        .route("/session/stop", post(session_stop))
        .fallback(not_found)
        .with_state(state)
}

fn json_error(code: StatusCode, message: &str) -> Response {
    (code, axum::Json(serde_json::json!({ "error": message }))).into_response()
}

async fn not_found() -> Response {
    json_error(
        StatusCode::NOT_FOUND,
        "no such endpoint: GET /, GET /status, GET /metrics, POST /session/start, POST /session/stop",
    )
}

async fn index() -> Response {
    (
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        INDEX_HTML,
    )
        .into_response()
}

async fn status(State(app): State<AppState>) -> Response {
    axum::Json(app.handle.status()).into_response()
}

async fn metrics(State(app): State<AppState>) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        app.handle.status().prometheus(),
    )
        .into_response()
}

/// `Err(401)` unless the request carries the token (when one is set).
fn authorize(app: &AppState, headers: &HeaderMap) -> Result<(), Response> {
    let Some(token) = &app.token else {
        return Ok(());
    };
    let given = headers
        .get(header::AUTHORIZATION)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.strip_prefix("Bearer "))
        .map(str::trim);
    // Compare without an early exit on the first differing byte.
    let ok = given.is_some_and(|g| {
        g.len() == token.len()
            && g.bytes()
                .zip(token.bytes())
                .fold(0u8, |acc, (a, b)| acc | (a ^ b))
                == 0
    });
    if ok {
        Ok(())
    } else {
        let mut r = json_error(
            StatusCode::UNAUTHORIZED,
            "this endpoint needs `Authorization: Bearer <token>` (the --token of vocap capture)",
        );
        r.headers_mut().insert(
            header::WWW_AUTHENTICATE,
            header::HeaderValue::from_static("Bearer"),
        );
        Err(r)
    }
}

async fn session_start(State(app): State<AppState>, headers: HeaderMap) -> Response {
    if let Err(r) = authorize(&app, &headers) {
        return r;
    }
    json_error(
        StatusCode::CONFLICT,
        if app.handle.stop_requested() {
            "the session is stopping; start a new `vocap capture` for the next one"
        } else {
            "a session is already running (one session per `vocap capture` process)"
        },
    )
}

async fn session_stop(State(app): State<AppState>, headers: HeaderMap) -> Response {
    if let Err(r) = authorize(&app, &headers) {
        return r;
    }
    app.handle.request_stop();
    (
        StatusCode::ACCEPTED,
        axum::Json(serde_json::json!({ "state": "stopping" })),
    )
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_loopback_address_needs_a_token() {
        let open: SocketAddr = "0.0.0.0:8750".parse().unwrap();
        let local: SocketAddr = "127.0.0.1:8750".parse().unwrap();
        let err = check_listen(open, None).unwrap_err();
        assert!(err.to_string().contains("--token"), "{err}");
        assert!(check_listen(open, Some("s3cret")).is_ok());
        assert!(check_listen(local, None).is_ok());
        assert!(check_listen("[::1]:1".parse().unwrap(), None).is_ok());
        assert!(matches!(
            check_listen(local, Some("")),
            Err(HttpError::EmptyToken)
        ));
    }
}
