//! `clothtool serve --tls-cert/--tls-key` end to end: a self-signed certificate for
//! localhost and 127.0.0.1 made at test time, the server started in-process with it, and
//! clients that trust exactly that certificate: the page over `https:`, the WebSocket over
//! `wss:` (hello, one input, a state frame), and a plain-http client on the same port
//! getting no page.

#[path = "common/serve_client.rs"]
mod serve_client;

use std::net::SocketAddr;
use std::path::Path;
use std::sync::Arc;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use rustls::ClientConfig;
use rustls::pki_types::{CertificateDer, ServerName};
use serve::protocol::{DecodedState, decode_state};
use serve_client::input;
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWriteExt};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{Connector, MaybeTlsStream, WebSocketStream};

const T: Duration = Duration::from_secs(5);
/// Longer than any handshake timeout of the server (axum-server's default is 10 s).
const CLOSE_WITHIN: Duration = Duration::from_secs(15);
/// Text of the embedded page (crates/serve/web/index.html).
const PAGE_MARKER: &str = "<title>clothtool serve</title>";

/// A fresh self-signed certificate for `localhost` and `127.0.0.1`, written as PEM files
/// `cert.pem` and `key.pem` in `dir`; returns the certificate.
fn make_certificate(dir: &Path) -> CertificateDer<'static> {
    let names = vec!["localhost".to_owned(), "127.0.0.1".to_owned()];
    let made = rcgen::generate_simple_self_signed(names).expect("rcgen makes a certificate");
    std::fs::write(dir.join("cert.pem"), made.cert.pem()).expect("write cert.pem");
    std::fs::write(dir.join("key.pem"), made.signing_key.serialize_pem()).expect("write key.pem");
    made.cert.der().clone()
}

/// A TLS server on a free loopback port with a fresh certificate, takes written under
/// `dir`; returns it and the certificate it presents.
fn start_tls_server(dir: &Path) -> (serve::Server, CertificateDer<'static>) {
    let cert = make_certificate(dir);
    let registry = dataset::Registry::builtin().expect("shipped registry");
    let scene = clothtool::episode::load_scene("napkin").expect("built-in scene");
    let live = clothtool::live::LiveScene::new(scene, registry.clone()).expect("napkin builds");
    let mut session = serve::SessionOptions::new(dir.join("takes"), registry);
    session.checkpoint_s = 60.0;
    let opts = serve::ServeOptions {
        port: 0,
        tls: Some((dir.join("cert.pem"), dir.join("key.pem"))),
        ..serve::ServeOptions::default()
    };
    let server = serve::Server::start(Box::new(live), session, opts).expect("server starts");
    assert!(server.url("localhost").starts_with("https://127.0.0.1:"));
    (server, cert)
}

/// A rustls client configuration whose only root is `cert`, on the server's ring provider.
fn trusting(cert: &CertificateDer<'static>) -> Arc<ClientConfig> {
    let mut roots = rustls::RootCertStore::empty();
    roots
        .add(cert.clone())
        .expect("the certificate is a usable root");
    // ring is deprecated in rustls 0.23.48 only for lacking post-quantum key exchange; the
    // server uses it too (crates/serve/src/server.rs, `tls_config`).
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let config = ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .expect("ring supports the default protocol versions")
        .with_root_certificates(roots)
        .with_no_client_auth();
    Arc::new(config)
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("runtime")
}

/// An HTTP response: status code and body.
struct Response {
    status: u16,
    body: Vec<u8>,
}

/// The Content-Length of an HTTP head, if it has one.
fn content_length(head: &str) -> Option<usize> {
    head.lines().find_map(|l| {
        let (k, v) = l.split_once(':')?;
        k.trim()
            .eq_ignore_ascii_case("content-length")
            .then(|| v.trim().parse().ok())?
    })
}

/// Reads one HTTP/1.1 response (Content-Length framed, or up to the end of the stream).
async fn read_response(stream: &mut (impl AsyncRead + Unpin)) -> std::io::Result<Response> {
    let mut buf = Vec::new();
    let mut chunk = [0u8; 8192];
    loop {
        if let Some(end) = buf.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&buf[..end]).into_owned();
            if content_length(&head).is_some_and(|n| buf.len() >= end + 4 + n) {
                break;
            }
        }
        match stream.read(&mut chunk).await {
            Ok(0) => break,
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
            // A peer that closes without TLS close_notify: judge what arrived.
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => break,
            Err(e) => return Err(e),
        }
    }
    let end = buf
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .ok_or_else(|| std::io::Error::other("no complete HTTP head"))?;
    let head = String::from_utf8_lossy(&buf[..end]).into_owned();
    let status = head
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .ok_or_else(|| std::io::Error::other(format!("bad status line: {head:.80}")))?;
    let mut body = buf[end + 4..].to_vec();
    if let Some(n) = content_length(&head) {
        if body.len() < n {
            return Err(std::io::Error::other(format!(
                "body of {} bytes, Content-Length {n}",
                body.len()
            )));
        }
        body.truncate(n);
    }
    Ok(Response { status, body })
}

/// `GET path` over TLS to `addr`, verifying the server as `name`.
async fn https_get(
    addr: SocketAddr,
    config: Arc<ClientConfig>,
    name: &str,
    path: &str,
) -> std::io::Result<Response> {
    let tcp = TcpStream::connect(addr).await?;
    let server_name = ServerName::try_from(name.to_owned()).expect("a valid server name");
    let mut tls = tokio_rustls::TlsConnector::from(config)
        .connect(server_name, tcp)
        .await?;
    let request = format!("GET {path} HTTP/1.1\r\nHost: {name}\r\nConnection: close\r\n\r\n");
    tls.write_all(request.as_bytes()).await?;
    tls.flush().await?;
    read_response(&mut tls).await
}

/// [`https_get`] within [`T`].
async fn https_get_in_time(
    addr: SocketAddr,
    config: Arc<ClientConfig>,
    name: &str,
    path: &str,
) -> std::io::Result<Response> {
    tokio::time::timeout(T, https_get(addr, config, name, path))
        .await
        .unwrap_or_else(|_| panic!("https GET {path} as {name}: no answer within {T:?}"))
}

fn assert_is_the_page(r: &Response) {
    assert_eq!(r.status, 200);
    let page = serve::web::asset("index.html").expect("embedded page").0;
    let body = String::from_utf8_lossy(&r.body);
    assert!(body.contains(PAGE_MARKER), "{body:.200}");
    assert_eq!(body, page, "the body is the embedded page");
}

#[test]
fn the_page_is_served_over_https_to_a_client_trusting_the_certificate() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (server, cert) = start_tls_server(dir.path());
    let addr = server.addr();
    runtime().block_on(async {
        let config = trusting(&cert);
        // Both names of the certificate: the DNS name and the IP address.
        for name in ["localhost", "127.0.0.1"] {
            let r = https_get_in_time(addr, config.clone(), name, "/")
                .await
                .unwrap_or_else(|e| panic!("https GET / as {name}: {e}"));
            assert_is_the_page(&r);
        }
        // A client trusting another certificate refuses this server.
        let other = tempfile::tempdir().expect("temp dir");
        let stranger = trusting(&make_certificate(other.path()));
        let e = https_get_in_time(addr, stranger, "localhost", "/")
            .await
            .err()
            .expect("a client trusting another certificate gets no page");
        let rustls_error = e.get_ref().and_then(|e| e.downcast_ref::<rustls::Error>());
        assert!(
            matches!(rustls_error, Some(rustls::Error::InvalidCertificate(_))),
            "{e}"
        );
    });
    server.shutdown();
}

type Wss = WebSocketStream<MaybeTlsStream<TcpStream>>;

/// The next text or binary message, skipping control frames; `None` after
/// `timeout` or when the connection closed.
async fn next_message(ws: &mut Wss, timeout: Duration) -> Option<Message> {
    let deadline = tokio::time::Instant::now() + timeout;
    loop {
        let msg = tokio::time::timeout_at(deadline, ws.next()).await.ok()??;
        match msg.ok()? {
            m @ (Message::Text(_) | Message::Binary(_)) => return Some(m),
            Message::Close(_) => return None,
            _ => {}
        }
    }
}

#[test]
fn the_websocket_upgrades_over_wss_and_serves_the_session() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (server, cert) = start_tls_server(dir.path());
    let addr = server.addr();
    runtime().block_on(async {
        let url = format!("wss://127.0.0.1:{}/ws", addr.port());
        let connector = Connector::Rustls(trusting(&cert));
        let connecting =
            tokio_tungstenite::connect_async_tls_with_config(url, None, false, Some(connector));
        let (mut ws, response) = tokio::time::timeout(T, connecting)
            .await
            .expect("the wss handshake within 5 s")
            .expect("wss connects");
        assert_eq!(response.status(), 101);
        assert!(matches!(ws.get_ref(), MaybeTlsStream::Rustls(_)));

        let deadline = tokio::time::Instant::now() + T;
        let hello = loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            match next_message(&mut ws, left).await {
                Some(Message::Text(t)) => {
                    let v: serde_json::Value = serde_json::from_str(t.as_str()).expect("JSON");
                    if v["type"] == "hello" {
                        break v;
                    }
                }
                Some(_) => {}
                None => panic!("no hello within {T:?}"),
            }
        };
        assert_eq!(hello["role"], "control", "{hello:.200}");
        assert_eq!(hello["particles"], 400);

        let msg = input(1, [[0.05, 0.0, 0.3], [0.1, 0.0, 0.3]], [0.0, 0.0]);
        ws.send(Message::Text(msg.to_string().into()))
            .await
            .expect("send over wss");
        let deadline = tokio::time::Instant::now() + T;
        let state: DecodedState = loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            match next_message(&mut ws, left).await {
                Some(Message::Binary(b)) => {
                    let s = decode_state(&b).expect("a state frame");
                    if s.input_seq >= 1 {
                        break s;
                    }
                }
                Some(_) => {}
                None => panic!("no state frame reflecting input 1 within {T:?}"),
            }
        };
        assert_eq!(state.positions.len(), 400);
        assert!(
            (state.controllers[0][0] - 0.05).abs() < 1e-6,
            "{:?}",
            state.controllers
        );
        let _ = ws.close(None).await;
    });
    server.shutdown();
}

#[test]
fn plain_http_on_the_tls_port_gets_no_page() {
    let dir = tempfile::tempdir().expect("temp dir");
    let (server, cert) = start_tls_server(dir.path());
    let addr = server.addr();
    runtime().block_on(async {
        let mut tcp = tokio::time::timeout(T, TcpStream::connect(addr))
            .await
            .expect("connect within 5 s")
            .expect("the port accepts TCP");
        let request = "GET / HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n\r\n";
        // The server may already have hung up: a failed write is a refusal too.
        let _ = tcp.write_all(request.as_bytes()).await;
        let mut got = Vec::new();
        let ended = tokio::time::timeout(CLOSE_WITHIN, async {
            let mut chunk = [0u8; 4096];
            loop {
                match tcp.read(&mut chunk).await {
                    Ok(0) | Err(_) => return,
                    Ok(n) => got.extend_from_slice(&chunk[..n]),
                }
            }
        })
        .await;
        assert!(
            ended.is_ok(),
            "the server kept a plain-http connection open for {CLOSE_WITHIN:?}"
        );
        let text = String::from_utf8_lossy(&got);
        assert!(!text.starts_with("HTTP/"), "an HTTP answer: {text:.200}");
        // At most a TLS alert record (content type 21) before the close.
        assert!(got.is_empty() || got[0] == 21, "not a TLS alert: {got:?}");
        assert!(!text.contains(PAGE_MARKER), "the page over plain http");
        // The refused client did not stop the listener.
        let r = https_get_in_time(addr, trusting(&cert), "localhost", "/")
            .await
            .expect("https still served");
        assert_is_the_page(&r);
    });
    server.shutdown();
}
