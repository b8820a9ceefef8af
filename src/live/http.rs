//! The service's HTTP API (tokio + axum), on a runtime of its own so the
//! capture and worker threads never share a scheduler with it:
//!
//! - `GET /status`: [`LiveStatus`](super::LiveStatus) as JSON (with the
//!   sections of the frame taps: `preview`, `spine`, `calibration`);
//! - `GET /metrics`: the same in the Prometheus text format (`vocap_*`);
//! - `POST /session/start`, `POST /session/stop`: the
//!   [`SessionControl`] decides (202 done, 409 already started / not
//!   running, 500 when finalizing failed); without one, the session runs
//!   from launch, `stop` ends it (as SIGINT: the queued frame sets are
//!   processed, the recording finalized) and `start` is 409;
//! - `GET /`: the live page (`page/`: per-camera thumbnails with the
//!   silhouette tinted, the carved mesh and the Spine in a WebGL view,
//!   the |E_t| histogram, drops, latency, the calibration figures), and
//!   its data: `GET /camera/<i>.png` (camera `i`'s latest thumbnail),
//!   `GET /mesh` (the latest surface, binary, see
//!   [`preview`](super::preview)), `GET /spine` (the online Spine's limbs
//!   and the latest skeleton, JSON), `GET /rig` (cameras and volume). All
//!   served from the binary itself (no CDN: the rig is often offline);
//!   204 before there is anything to show.
//!
//! Binding a non-loopback address needs a token; with one, the control
//! endpoints (`POST`) demand `Authorization: Bearer <token>` (401 without).
//! Unknown paths are 404, wrong methods 405, malformed requests 400: none
//! stops the service. Connections are bounded in number and idle time
//! ([`connections`](super::connections)), so idle clients cannot take the
//! file descriptors the recording needs.

use super::calibrate::WandCapture;
use super::connections::{BoundedListener, IDLE_TIMEOUT, MAX_CONNECTIONS};
use super::control::{ControlError, SessionControl};
use super::online_spine::OnlineSpine;
use super::preview::Preview;
use super::service::StatusHandle;
use axum::Router;
use axum::extract::{Path, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use std::net::SocketAddr;
use std::sync::Arc;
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

/// What the live page shows and controls besides the status: each part
/// is optional (`None`: its endpoint answers 204, its panel stays empty).
#[derive(Clone, Default)]
pub struct LiveViews {
    /// Thumbnails, mesh, skeleton and rig.
    pub preview: Option<Arc<Preview>>,
    /// The online Spine's limbs.
    pub spine: Option<Arc<OnlineSpine>>,
    /// The calibration capture (its figures are in `/status`).
    pub calibration: Option<Arc<WandCapture>>,
    /// What `POST /session/start|stop` do; `None`: one session from
    /// launch, `stop` ends the capture.
    pub control: Option<Arc<dyn SessionControl>>,
}

#[derive(Clone)]
struct AppState {
    handle: StatusHandle,
    token: Option<String>,
    views: LiveViews,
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
/// and the live page of `views` on a thread of its own.
pub fn serve(
    addr: SocketAddr,
    token: Option<String>,
    handle: StatusHandle,
    views: LiveViews,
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
    let app = router(AppState {
        handle,
        token,
        views,
    });
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let listener = {
        let _guard = runtime.enter();
        tokio::net::TcpListener::from_std(listener).map_err(bind)?
    };
    let thread = std::thread::Builder::new()
        .name("vocap-http".into())
        .spawn(move || {
            runtime.block_on(async move {
                let listener = BoundedListener::new(listener, MAX_CONNECTIONS, IDLE_TIMEOUT);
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

/// The live page, compiled into the binary.
const INDEX_HTML: &str = include_str!("page/index.html");
/// Its style sheet.
const STYLE_CSS: &str = include_str!("page/style.css");
/// Its status panels (tables, thumbnails, histogram, calibration).
const APP_JS: &str = include_str!("page/app.js");
/// Its WebGL view of the mesh and the Spine.
const VIEW3D_JS: &str = include_str!("page/view3d.js");

fn router(state: AppState) -> Router {
    Router::new()
        .route("/", get(index))
        .route(
            "/style.css",
            get(|| asset("text/css; charset=utf-8", STYLE_CSS)),
        )
        .route(
            "/app.js",
            get(|| asset("text/javascript; charset=utf-8", APP_JS)),
        )
        .route(
            "/view3d.js",
            get(|| asset("text/javascript; charset=utf-8", VIEW3D_JS)),
        )
        .route("/camera/{file}", get(camera_png))
        .route("/mesh", get(mesh))
        .route("/spine", get(spine))
        .route("/rig", get(rig))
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
        "no such endpoint: GET /, GET /status, GET /metrics, GET /camera/<i>.png, GET /mesh, GET /spine, GET /rig, POST /session/start, POST /session/stop",
    )
}

async fn asset(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind)], body).into_response()
}

/// 204: nothing to show yet.
fn nothing_yet() -> Response {
    StatusCode::NO_CONTENT.into_response()
}

fn no_store(kind: &'static str, body: Vec<u8>) -> Response {
    (
        [
            (header::CONTENT_TYPE, kind),
            (header::CACHE_CONTROL, "no-store"),
        ],
        body,
    )
        .into_response()
}

async fn camera_png(State(app): State<AppState>, Path(file): Path<String>) -> Response {
    let Some(camera) = file
        .strip_suffix(".png")
        .and_then(|i| i.parse::<usize>().ok())
    else {
        return json_error(
            StatusCode::NOT_FOUND,
            "GET /camera/<i>.png: i is the camera's index in session order",
        );
    };
    let cameras = app.handle.camera_count();
    if camera >= cameras {
        return json_error(
            StatusCode::NOT_FOUND,
            &format!(
                "no camera {camera}: the rig has {cameras} (0 to {})",
                cameras.saturating_sub(1)
            ),
        );
    }
    let Some(preview) = app.views.preview else {
        return nothing_yet();
    };
    let png = tokio::task::spawn_blocking(move || preview.thumbnail_png(camera)).await;
    match png {
        Ok(Some(png)) => no_store("image/png", png.as_ref().clone()),
        _ => nothing_yet(),
    }
}

async fn mesh(State(app): State<AppState>) -> Response {
    let Some(preview) = app.views.preview else {
        return nothing_yet();
    };
    match tokio::task::spawn_blocking(move || preview.mesh_binary()).await {
        Ok(Some(bytes)) => no_store("application/octet-stream", bytes.as_ref().clone()),
        _ => nothing_yet(),
    }
}

async fn spine(State(app): State<AppState>) -> Response {
    let skeleton = app.views.preview.as_ref().and_then(|p| p.skeleton());
    let pose = app.views.spine.as_ref().and_then(|s| s.pose());
    if skeleton.is_none() && pose.is_none() {
        return nothing_yet();
    }
    let body = serde_json::json!({
        "spine": pose,
        "skeleton": skeleton.map(|s| serde_json::json!({
            "frame": s.frame,
            "nodes": s.nodes,
            "edges": s.edges,
            "tips": s.tips,
        })),
    });
    ([(header::CACHE_CONTROL, "no-store")], axum::Json(body)).into_response()
}

async fn rig(State(app): State<AppState>) -> Response {
    match &app.views.preview {
        Some(p) => axum::Json(p.rig()).into_response(),
        None => nothing_yet(),
    }
}

async fn index() -> Response {
    (
        [(header::CONTENT_TYPE, "text/html; charset=utf-8")],
        INDEX_HTML,
    )
        .into_response()
}

async fn status(State(app): State<AppState>) -> Response {
    let status = app.handle.status();
    let session = match &app.views.control {
        Some(c) => c.status(),
        None => serde_json::json!({
            "mode": "single",
            "state": if status.state == "capturing" { "running" } else { status.state.as_str() },
        }),
    };
    let mut body = serde_json::to_value(&status).unwrap_or_default();
    if let Some(o) = body.as_object_mut() {
        o.insert("session".into(), session);
    }
    axum::Json(body).into_response()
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

/// The answer to a control request.
fn control_answer(outcome: Result<serde_json::Value, ControlError>) -> Response {
    match outcome {
        Ok(body) => (StatusCode::ACCEPTED, axum::Json(body)).into_response(),
        Err(e @ (ControlError::AlreadyRunning(_) | ControlError::NotRunning(_))) => {
            json_error(StatusCode::CONFLICT, &e.to_string())
        }
        Err(e @ ControlError::Failed(_)) => {
            json_error(StatusCode::INTERNAL_SERVER_ERROR, &e.to_string())
        }
    }
}

async fn session_start(State(app): State<AppState>, headers: HeaderMap) -> Response {
    if let Err(r) = authorize(&app, &headers) {
        return r;
    }
    let outcome = match app.views.control.clone() {
        Some(c) => tokio::task::spawn_blocking(move || c.start())
            .await
            .unwrap_or_else(|e| Err(ControlError::Failed(e.to_string()))),
        None if app.handle.stop_requested() => Err(ControlError::AlreadyRunning(
            "it is stopping; start a new `vocap capture` (or use --idle) for the next one".into(),
        )),
        None => Err(ControlError::AlreadyRunning(
            "one session per `vocap capture` process without --idle".into(),
        )),
    };
    control_answer(outcome)
}

async fn session_stop(State(app): State<AppState>, headers: HeaderMap) -> Response {
    if let Err(r) = authorize(&app, &headers) {
        return r;
    }
    let outcome = match app.views.control.clone() {
        Some(c) => tokio::task::spawn_blocking(move || c.stop())
            .await
            .unwrap_or_else(|e| Err(ControlError::Failed(e.to_string()))),
        None if app.handle.stop_requested() => {
            Err(ControlError::NotRunning("already stopping".into()))
        }
        None => {
            app.handle.request_stop();
            Ok(serde_json::json!({ "state": "stopping" }))
        }
    };
    control_answer(outcome)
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
