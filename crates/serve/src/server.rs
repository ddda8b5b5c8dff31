//! The HTTP side: the embedded page, the WebSocket endpoint, the session token, and which
//! client controls the session.

use std::net::{IpAddr, SocketAddr};
use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use axum::extract::ws::{Message, WebSocket, WebSocketUpgrade};
use axum::extract::{Path as UrlPath, Query, State};
use axum::http::{HeaderMap, StatusCode, header};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use vr_io::HandSample;

use crate::protocol::{
    self, ClientMessage, GraspPointInfo, MessageError, RateLimit, SequenceInfo, ServerMessage,
};
use crate::session::{self, Command, Input, SessionOptions, Simulation, StepTimes};

/// Largest WebSocket message the transport accepts, bytes; a bigger one closes the
/// connection (smaller ones over [`protocol::MAX_MESSAGE_BYTES`] are answered and dropped).
pub const MAX_TRANSPORT_BYTES: usize = 64 * 1024;

/// Where and how to listen.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Address to bind (default 127.0.0.1).
    pub host: IpAddr,
    /// Port (0: any free port).
    pub port: u16,
    /// PEM certificate chain and private key: serve HTTPS (and `wss:`).
    pub tls: Option<(PathBuf, PathBuf)>,
    /// Require this token on a loopback bind too (a non-loopback bind always makes one).
    pub token: Option<String>,
}

impl Default for ServeOptions {
    fn default() -> Self {
        Self {
            host: IpAddr::from([127, 0, 0, 1]),
            port: 8080,
            tls: None,
            token: None,
        }
    }
}

/// Errors of [`Server::start`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServeError {
    /// Binding, starting a thread or creating the output folder failed.
    #[error("{what}: {source}")]
    Io {
        /// What was being done.
        what: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// The certificate or key could not be used.
    #[error("TLS: {0}")]
    Tls(String),
}

/// A running `clothtool serve`.
pub struct Server {
    addr: SocketAddr,
    token: Option<String>,
    tls: bool,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    net_thread: Option<std::thread::JoinHandle<()>>,
    loop_thread: Option<std::thread::JoinHandle<StepTimes>>,
    writer_thread: Option<std::thread::JoinHandle<()>>,
    commands: std::sync::mpsc::Sender<Command>,
}

/// A random 128-bit token, hex.
fn new_token() -> Result<String, ServeError> {
    let mut b = [0u8; 16];
    getrandom::fill(&mut b).map_err(|e| ServeError::Io {
        what: "making the session token".into(),
        source: std::io::Error::other(e.to_string()),
    })?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

impl Server {
    /// Binds, starts the solver loop and the network threads, and returns at once.
    ///
    /// A non-loopback `host` always gets a session token (`opts.token`, or a random one).
    ///
    /// # Errors
    /// [`ServeError::Io`] if the port cannot be bound or `out_dir` created;
    /// [`ServeError::Tls`] for an unusable certificate or key.
    pub fn start(
        sim: Box<dyn Simulation>,
        session: SessionOptions,
        opts: ServeOptions,
    ) -> Result<Self, ServeError> {
        let token = match (&opts.token, opts.host.is_loopback()) {
            (Some(t), _) => Some(t.clone()),
            (None, false) => Some(new_token()?),
            (None, true) => None,
        };
        let tls_config = match &opts.tls {
            Some((cert, key)) => Some(tls_config(cert, key)?),
            None => None,
        };
        let io = |what: String| move |source| ServeError::Io { what, source };
        let listener = std::net::TcpListener::bind((opts.host, opts.port))
            .map_err(io(format!("binding {}:{}", opts.host, opts.port)))?;
        listener
            .set_nonblocking(true)
            .map_err(io("configuring the socket".into()))?;
        let addr = listener
            .local_addr()
            .map_err(io("reading the bound address".into()))?;
        let header = sim.header(&dataset::TaskInfo::default());
        let table = sim.table();
        let step_s = sim.step_s();
        let sequences = session
            .registry
            .graph
            .sequences(&session.registry.grasp_types)
            .into_iter()
            .enumerate()
            .map(|(i, s)| SequenceInfo {
                number: i as u32 + 1,
                code: s.code(),
                path: s.path,
                grasps: s.grasps,
            })
            .collect();
        let hello = HelloParts {
            particles: header.cloth.particle_count,
            triangles: header.cloth.triangles.clone(),
            grasp_points: header
                .grasp_points
                .iter()
                .map(|g| GraspPointInfo {
                    name: g.name.clone(),
                    kind: g.kind.as_str().to_owned(),
                })
                .collect(),
            sequences,
            table,
            step_s,
        };
        let out_dir = session.out_dir.clone();
        let running = session::start(sim, session)
            .map_err(io(format!("starting the session in {}", out_dir.display())))?;
        let commands = running.channels.commands.clone();
        let app = Arc::new(App {
            token: token.clone(),
            hello,
            channels: running.channels,
            controller: Mutex::new(None),
            next_id: AtomicU64::new(1),
        });
        let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .thread_name("serve-net")
            .enable_all()
            .build()
            .map_err(io("starting the network runtime".into()))?;
        let router = router(app);
        let net_thread = std::thread::Builder::new()
            .name("serve-accept".into())
            .spawn(move || {
                runtime.block_on(async move {
                    let result = match tls_config {
                        None => match tokio::net::TcpListener::from_std(listener) {
                            Ok(l) => axum::serve(l, router)
                                .with_graceful_shutdown(async {
                                    let _ = stop_rx.await;
                                })
                                .await
                                .map_err(|e| e.to_string()),
                            Err(e) => Err(e.to_string()),
                        },
                        Some(cfg) => {
                            let handle = axum_server::Handle::new();
                            let h = handle.clone();
                            tokio::spawn(async move {
                                let _ = stop_rx.await;
                                h.graceful_shutdown(Some(Duration::from_secs(1)));
                            });
                            axum_server::from_tcp_rustls(listener, cfg)
                                .handle(handle)
                                .serve(router.into_make_service())
                                .await
                                .map_err(|e| e.to_string())
                        }
                    };
                    if let Err(e) = result {
                        eprintln!("serve: the server stopped: {e}");
                    }
                });
                // Open WebSocket tasks end with the runtime.
                runtime.shutdown_timeout(Duration::from_secs(1));
            })
            .map_err(io("starting the network thread".into()))?;
        Ok(Self {
            addr,
            token,
            tls: opts.tls.is_some(),
            stop: Some(stop_tx),
            net_thread: Some(net_thread),
            loop_thread: Some(running.thread),
            writer_thread: Some(running.writer_thread),
            commands,
        })
    }

    /// The bound address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The session token, if one is required.
    pub fn token(&self) -> Option<&str> {
        self.token.as_deref()
    }

    /// The page's URL (with the token); `host` replaces an unspecified bind address.
    pub fn url(&self, host: &str) -> String {
        let scheme = if self.tls { "https" } else { "http" };
        let h = if self.addr.ip().is_unspecified() {
            host.to_owned()
        } else {
            self.addr.ip().to_string()
        };
        match &self.token {
            Some(t) => format!("{scheme}://{h}:{}/?token={t}", self.addr.port()),
            None => format!("{scheme}://{h}:{}/", self.addr.port()),
        }
    }

    /// Stops: a take in progress is saved (marked incomplete), the threads end.
    /// Returns the solver's step times.
    pub fn shutdown(mut self) -> StepTimes {
        self.stop_threads()
    }

    /// Blocks until the network side stops (it does not stop by itself; for the CLI,
    /// which ends on Ctrl-C).
    pub fn wait(mut self) {
        if let Some(t) = self.net_thread.take() {
            let _ = t.join();
        }
        self.stop_threads();
    }

    fn stop_threads(&mut self) -> StepTimes {
        let _ = self.commands.send(Command::Shutdown);
        let times = self
            .loop_thread
            .take()
            .and_then(|t| t.join().ok())
            .unwrap_or_default();
        if let Some(s) = self.stop.take() {
            let _ = s.send(());
        }
        if let Some(t) = self.net_thread.take() {
            let _ = t.join();
        }
        // The loop's writer sender is gone with the loop: the writer drains and ends.
        if let Some(t) = self.writer_thread.take() {
            let _ = t.join();
        }
        times
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        if self.loop_thread.is_some() {
            self.stop_threads();
        }
    }
}

fn tls_config(
    cert: &std::path::Path,
    key: &std::path::Path,
) -> Result<axum_server::tls_rustls::RustlsConfig, ServeError> {
    use rustls::pki_types::pem::PemObject;
    use rustls::pki_types::{CertificateDer, PrivateKeyDer};
    let certs: Vec<CertificateDer<'static>> = CertificateDer::pem_file_iter(cert)
        .and_then(|it| it.collect::<Result<_, _>>())
        .map_err(|e| ServeError::Tls(format!("{}: {e}", cert.display())))?;
    let key = PrivateKeyDer::from_pem_file(key)
        .map_err(|e| ServeError::Tls(format!("{}: {e}", key.display())))?;
    // ring (pure Rust build, no cmake) is deprecated in rustls 0.23.48 only for lacking
    // post-quantum key exchange, which a headset on the local network does not need.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = rustls::ServerConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(|e| ServeError::Tls(e.to_string()))?
        .with_no_client_auth()
        .with_single_cert(certs, key)
        .map_err(|e| ServeError::Tls(e.to_string()))?;
    Ok(axum_server::tls_rustls::RustlsConfig::from_config(
        Arc::new(config),
    ))
}

/// The constant part of the hello message.
struct HelloParts {
    particles: u32,
    triangles: Vec<[u32; 3]>,
    grasp_points: Vec<GraspPointInfo>,
    sequences: Vec<SequenceInfo>,
    table: [f32; 3],
    step_s: f64,
}

struct App {
    token: Option<String>,
    hello: HelloParts,
    channels: session::Channels,
    /// The id of the controlling client.
    controller: Mutex<Option<u64>>,
    next_id: AtomicU64,
}

fn router(app: Arc<App>) -> axum::Router {
    axum::Router::new()
        .route("/", get(index))
        .route("/ws", get(ws))
        .route("/{file}", get(asset))
        .with_state(app)
}

#[derive(Debug, serde::Deserialize)]
struct PageQuery {
    token: Option<String>,
    #[serde(default)]
    watch: bool,
}

fn token_ok(app: &App, q: &PageQuery) -> bool {
    match &app.token {
        None => true,
        Some(t) => q.token.as_deref().is_some_and(|g| constant_time_eq(g, t)),
    }
}

fn constant_time_eq(a: &str, b: &str) -> bool {
    a.len() == b.len()
        && a.bytes()
            .zip(b.bytes())
            .fold(0u8, |acc, (x, y)| acc | (x ^ y))
            == 0
}

async fn index(State(app): State<Arc<App>>, Query(q): Query<PageQuery>) -> Response {
    if !token_ok(&app, &q) {
        return (
            StatusCode::FORBIDDEN,
            "this server needs the session token printed at its start: open the URL it printed\n",
        )
            .into_response();
    }
    asset_response("index.html")
}

async fn asset(UrlPath(file): UrlPath<String>) -> Response {
    asset_response(&file)
}

fn asset_response(file: &str) -> Response {
    match crate::web::asset(file) {
        Some((body, mime)) => (
            [
                (header::CONTENT_TYPE, mime),
                (header::CACHE_CONTROL, "no-cache"),
            ],
            body,
        )
            .into_response(),
        None => (StatusCode::NOT_FOUND, "not found\n").into_response(),
    }
}

/// A browser page of another site may open a WebSocket to localhost: a request with an
/// `Origin` must come from this server's own page.
fn origin_ok(headers: &HeaderMap) -> bool {
    let Some(origin) = headers.get(header::ORIGIN).and_then(|v| v.to_str().ok()) else {
        return true;
    };
    let host = headers.get(header::HOST).and_then(|v| v.to_str().ok());
    let origin_host = origin.split_once("://").map(|(_, h)| h);
    matches!((origin_host, host), (Some(o), Some(h)) if o.eq_ignore_ascii_case(h))
}

async fn ws(
    State(app): State<Arc<App>>,
    Query(q): Query<PageQuery>,
    headers: HeaderMap,
    upgrade: WebSocketUpgrade,
) -> Response {
    if !token_ok(&app, &q) {
        return (StatusCode::FORBIDDEN, "missing or wrong session token\n").into_response();
    }
    if !origin_ok(&headers) {
        return (StatusCode::FORBIDDEN, "cross-origin WebSocket refused\n").into_response();
    }
    upgrade
        .max_message_size(MAX_TRANSPORT_BYTES)
        .max_frame_size(MAX_TRANSPORT_BYTES)
        .on_upgrade(move |socket| client(app, socket, q.watch))
}

fn role(controlling: bool) -> &'static str {
    if controlling { "control" } else { "watch" }
}

/// Errors answered at most this often per client (a flood is not echoed back).
const ERROR_INTERVAL: Duration = Duration::from_millis(200);

async fn client(app: Arc<App>, mut socket: WebSocket, watch: bool) {
    let id = app.next_id.fetch_add(1, Ordering::Relaxed);
    let mut controlling = !watch && try_take_control(&app, id);
    let hello = ServerMessage::Hello {
        role: role(controlling),
        particles: app.hello.particles,
        triangles: app.hello.triangles.clone(),
        grasp_points: app.hello.grasp_points.clone(),
        sequences: app.hello.sequences.clone(),
        table: app.hello.table,
        step_s: app.hello.step_s,
    };
    let status = app
        .channels
        .status
        .lock()
        .expect("status lock (no panics inside)")
        .clone();
    let mut events = app.channels.events.subscribe();
    let mut state = app.channels.state.clone();
    let mut limit = RateLimit::default();
    let mut last_error: Option<Instant> = None;
    let mut ok = send_text(&mut socket, hello.to_json()).await
        && send_text(&mut socket, ServerMessage::Status(status).to_json()).await;
    while ok {
        tokio::select! {
            changed = state.changed() => {
                if changed.is_err() {
                    break;
                }
                let mut frame = state.borrow_and_update().as_ref().clone();
                protocol::set_controlling(&mut frame, controlling);
                ok = socket.send(Message::Binary(frame.into())).await.is_ok();
            }
            event = events.recv() => {
                match event {
                    Ok(text) => ok = send_text(&mut socket, text).await,
                    Err(tokio::sync::broadcast::error::RecvError::Lagged(_)) => {}
                    Err(_) => break,
                }
            }
            msg = socket.recv() => {
                let reply = match msg {
                    Some(Ok(Message::Text(text))) => {
                        if limit.allow() {
                            handle(&app, id, &mut controlling, text.as_str())
                        } else {
                            Err(MessageError::new(
                                "rate_limited",
                                format!("more than {} messages per second", protocol::MESSAGES_PER_SECOND),
                            ))
                        }
                    }
                    Some(Ok(Message::Binary(_))) => Err(MessageError::new(
                        "binary",
                        "client messages are JSON text",
                    )),
                    Some(Ok(Message::Ping(_) | Message::Pong(_))) => Ok(None),
                    Some(Ok(Message::Close(_))) | None | Some(Err(_)) => break,
                };
                match reply {
                    Ok(Some(m)) => ok = send_text(&mut socket, m.to_json()).await,
                    Ok(None) => {}
                    Err(e) => {
                        if last_error.is_none_or(|t| t.elapsed() >= ERROR_INTERVAL) {
                            last_error = Some(Instant::now());
                            let m = ServerMessage::Error { code: e.code, msg: e.msg };
                            ok = send_text(&mut socket, m.to_json()).await;
                        }
                    }
                }
            }
        }
    }
    if controlling {
        release_control(&app, id);
    }
}

async fn send_text(socket: &mut WebSocket, text: String) -> bool {
    socket.send(Message::Text(text.into())).await.is_ok()
}

fn try_take_control(app: &App, id: u64) -> bool {
    let mut c = app
        .controller
        .lock()
        .expect("controller lock (no panics inside)");
    match *c {
        None => {
            *c = Some(id);
            true
        }
        Some(other) => other == id,
    }
}

/// The controller left: its hands open and untracked, a take in progress is saved.
fn release_control(app: &App, id: u64) {
    let mut c = app
        .controller
        .lock()
        .expect("controller lock (no panics inside)");
    if *c == Some(id) {
        *c = None;
        let mut input = app
            .channels
            .input
            .lock()
            .expect("input lock (no panics inside)");
        input.hands = [HandSample::default(); 2];
        drop(input);
        let _ = app.channels.commands.send(Command::ControllerGone);
    }
}

/// One validated message; `Ok(Some(reply))` is sent back to this client only.
fn handle(
    app: &App,
    id: u64,
    controlling: &mut bool,
    text: &str,
) -> Result<Option<ServerMessage>, MessageError> {
    let msg = protocol::parse_client_message(text)?;
    if msg.needs_control() && !*controlling {
        return Err(MessageError::new(
            "not_controlling",
            "another client controls the session; this one watches",
        ));
    }
    let command = match msg {
        ClientMessage::Input { seq, hands } => {
            *app.channels
                .input
                .lock()
                .expect("input lock (no panics inside)") = Input { hands, seq };
            return Ok(None);
        }
        ClientMessage::Ping(id) => return Ok(Some(ServerMessage::Pong { id })),
        ClientMessage::Control => {
            if try_take_control(app, id) {
                *controlling = true;
                return Ok(Some(ServerMessage::Role { role: role(true) }));
            }
            return Err(MessageError::new(
                "busy",
                "another client controls the session",
            ));
        }
        ClientMessage::Record(on) => Command::Record(on),
        ClientMessage::Reset => Command::Reset,
        ClientMessage::Randomize => Command::Randomize,
        ClientMessage::Sequence(n) => Command::Sequence(n),
    };
    app.channels
        .commands
        .send(command)
        .map_err(|_| MessageError::new("refused", "the session has stopped"))?;
    Ok(None)
}
