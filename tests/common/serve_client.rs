//! A WebSocket client of `clothtool serve` for the protocol tests and the latency
//! example: the server started in-process on the napkin scene, and a thin client that
//! reads text messages as JSON and binary ones as state frames.

#![allow(dead_code)] // each user takes the parts it needs

use std::net::SocketAddr;
use std::path::Path;
use std::time::Duration;

use futures_util::{SinkExt, StreamExt};
use serve::protocol::{DecodedState, decode_state};
use tokio::net::TcpStream;
use tokio_tungstenite::tungstenite::Message;
use tokio_tungstenite::{MaybeTlsStream, WebSocketStream};

/// A server on a free loopback port (or `host`), takes written to `out`.
pub fn start_server(out: &Path, host: &str) -> serve::Server {
    start_server_with_model(out, host, None)
}

/// [`start_server`] with a trained model (`serve --model`).
pub fn start_server_with_model(
    out: &Path,
    host: &str,
    model: Option<clothtool::forest::Forest>,
) -> serve::Server {
    let registry = dataset::Registry::builtin().expect("shipped registry");
    let scene = clothtool::episode::load_scene("napkin").expect("built-in scene");
    let mut live = clothtool::live::LiveScene::new(scene, registry.clone()).expect("napkin builds");
    if let Some(model) = model {
        live = live
            .with_model(model)
            .expect("a dGLI model fits the napkin");
    }
    let mut session = serve::SessionOptions::new(out.to_path_buf(), registry);
    session.checkpoint_s = 60.0;
    let opts = serve::ServeOptions {
        host: host.parse().expect("an IP address"),
        port: 0,
        ..serve::ServeOptions::default()
    };
    serve::Server::start(Box::new(live), session, opts).expect("server starts")
}

/// One message from the server.
#[derive(Debug)]
pub enum Received {
    Text(serde_json::Value),
    State(DecodedState),
}

pub struct Client {
    ws: WebSocketStream<MaybeTlsStream<TcpStream>>,
}

/// Connects to `/ws?{query}` on `addr`.
pub async fn connect(
    addr: SocketAddr,
    query: &str,
) -> Result<Client, tokio_tungstenite::tungstenite::Error> {
    let url = format!("ws://127.0.0.1:{}/ws?{query}", addr.port());
    let (ws, _) = tokio_tungstenite::connect_async(url).await?;
    Ok(Client { ws })
}

impl Client {
    pub async fn send_text(&mut self, text: impl Into<String>) {
        self.ws
            .send(Message::Text(text.into().into()))
            .await
            .expect("send");
    }

    pub async fn send_json(&mut self, v: serde_json::Value) {
        self.send_text(v.to_string()).await;
    }

    pub async fn send_binary(&mut self, b: Vec<u8>) {
        self.ws.send(Message::Binary(b.into())).await.expect("send");
    }

    /// The next message, or `None` after `timeout` or when the connection closed.
    pub async fn recv(&mut self, timeout: Duration) -> Option<Received> {
        loop {
            let msg = tokio::time::timeout(timeout, self.ws.next()).await.ok()??;
            match msg.ok()? {
                Message::Text(t) => {
                    return Some(Received::Text(
                        serde_json::from_str(t.as_str()).expect("server text is JSON"),
                    ));
                }
                Message::Binary(b) => {
                    return Some(Received::State(decode_state(&b).expect("a state frame")));
                }
                Message::Close(_) => return None,
                _ => {}
            }
        }
    }

    /// The next text message of `type` (others are skipped), within `timeout`.
    pub async fn expect_type(&mut self, ty: &str, timeout: Duration) -> serde_json::Value {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            match self.recv(left).await {
                Some(Received::Text(v)) if v["type"] == ty => return v,
                Some(_) => {}
                None => panic!("no `{ty}` message within {timeout:?}"),
            }
        }
    }

    /// The next state frame whose `input_seq` is at least `seq`.
    pub async fn state_reflecting(&mut self, seq: u32, timeout: Duration) -> DecodedState {
        let deadline = tokio::time::Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(tokio::time::Instant::now());
            match self.recv(left).await {
                Some(Received::State(s)) if s.input_seq >= seq => return s,
                Some(_) => {}
                None => panic!("no state frame reflecting input {seq} within {timeout:?}"),
            }
        }
    }

    pub async fn close(mut self) {
        let _ = self.ws.close(None).await;
    }
}

/// An input message: both hands at `pos`, identity orientation.
pub fn input(seq: u32, pos: [[f32; 3]; 2], trigger: [f32; 2]) -> serde_json::Value {
    serde_json::json!({
        "type": "input",
        "seq": seq,
        "hands": [
            {"pos": pos[0], "rot": [0, 0, 0, 1], "trigger": trigger[0]},
            {"pos": pos[1], "rot": [0, 0, 0, 1], "trigger": trigger[1]},
        ]
    })
}

/// A `vr_io::HandSample` pair as an input message (what a page sends).
pub fn input_of(seq: u32, hands: &[vr_io::HandSample; 2]) -> serde_json::Value {
    let hand = |h: &vr_io::HandSample| {
        serde_json::json!({
            "pos": h.position, "rot": vr_io::pose::normalize(h.orientation), "trigger": h.trigger,
            "grip": h.grip, "line": h.mode == vr_io::PinchMode::Line, "tracked": h.tracked,
        })
    };
    serde_json::json!({"type": "input", "seq": seq, "hands": [hand(&hands[0]), hand(&hands[1])]})
}
