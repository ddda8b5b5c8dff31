//! The WebSocket protocol (`docs/serve.md`): JSON text messages from the page, validated
//! here before anything else sees them, and the binary state frames the server streams.
//!
//! A client message is one JSON object tagged by `type`. Validation happens once, at this
//! boundary ([`parse_client_message`]): size cap, known type and fields, finite numbers,
//! unit quaternions, triggers in 0..=1. A bad message is answered with a
//! [`ServerMessage::Error`] and dropped; nothing downstream can fail on its values.

use serde::{Deserialize, Serialize};
use vr_io::{HandSample, PinchMode};

/// Largest client message, bytes (an input message is about 300).
pub const MAX_MESSAGE_BYTES: usize = 4096;
/// A quaternion is unit when its norm is within this of 1 (f32 from a browser's f64
/// maths, rounded in JSON).
pub const UNIT_QUATERNION_TOLERANCE: f32 = 1e-3;
/// Largest distance of a controller from the table origin, m (a room).
pub const MAX_POSITION_M: f32 = 10.0;

/// Why a client message was refused; `code` is stable, for the page and tests.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{code}: {msg}")]
pub struct MessageError {
    /// `too_large`, `binary`, `json`, `invalid`, `rate_limited`, `not_controlling`,
    /// `busy` or `refused`.
    pub code: &'static str,
    /// What was wrong, with the field path where there is one (`hands[0].rot`).
    pub msg: String,
}

impl MessageError {
    pub(crate) fn new(code: &'static str, msg: impl Into<String>) -> Self {
        Self {
            code,
            msg: msg.into(),
        }
    }
}

/// One controller in an input message, as sent by the page.
#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireHand {
    pos: [f64; 3],
    rot: [f64; 4],
    trigger: f64,
    #[serde(default)]
    grip: bool,
    #[serde(default)]
    trackpad: bool,
    #[serde(default)]
    line: bool,
    #[serde(default = "yes")]
    tracked: bool,
}

fn yes() -> bool {
    true
}

/// A client message as it arrives (before the values are checked). Each variant is a
/// struct of its own with `deny_unknown_fields`: on an internally tagged enum the
/// container's `deny_unknown_fields` does not reach the variants.
#[derive(Debug, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
enum WireMessage {
    Input(WireInput),
    Control(Empty),
    Record(WireRecord),
    Reset(Empty),
    Randomize(Empty),
    Sequence(WireSequence),
    Ping(WirePing),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireInput {
    seq: u32,
    hands: [WireHand; 2],
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Empty {}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireRecord {
    on: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WireSequence {
    number: Option<u32>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WirePing {
    id: u32,
}

/// A validated client message.
#[derive(Debug, Clone, PartialEq)]
pub enum ClientMessage {
    /// Both controllers now; `seq` is echoed in the state frames that reflect it.
    Input {
        /// The client's counter (latency measurement).
        seq: u32,
        /// `[left, right]`, values checked.
        hands: [HandSample; 2],
    },
    /// Ask to become the controlling client.
    Control,
    /// Start (`true`) or stop recording.
    Record(bool),
    /// The cloth back to its initial pose (stops a recording first).
    Reset,
    /// A new random cloth pose (stops a recording first).
    Randomize,
    /// The graph sequence to demonstrate (1-based, as `clothtool graph` numbers them), or
    /// `None` for free demonstrations.
    Sequence(Option<u32>),
    /// Answered with a pong carrying `id` (round trips without the solver).
    Ping(u32),
}

impl ClientMessage {
    /// Whether only the controlling client may send it.
    pub fn needs_control(&self) -> bool {
        !matches!(self, ClientMessage::Control | ClientMessage::Ping(_))
    }
}

/// Parses and validates one text message.
///
/// # Errors
/// `too_large` over [`MAX_MESSAGE_BYTES`], `json` for malformed JSON, an unknown type or
/// field, `invalid` for a value out of range.
pub fn parse_client_message(text: &str) -> Result<ClientMessage, MessageError> {
    if text.len() > MAX_MESSAGE_BYTES {
        return Err(MessageError::new(
            "too_large",
            format!(
                "{} bytes, at most {MAX_MESSAGE_BYTES} per message",
                text.len()
            ),
        ));
    }
    let wire: WireMessage =
        serde_json::from_str(text).map_err(|e| MessageError::new("json", e.to_string()))?;
    Ok(match wire {
        WireMessage::Input(WireInput { seq, hands }) => {
            let mut out = [HandSample::default(); 2];
            for (k, (w, h)) in hands.iter().zip(&mut out).enumerate() {
                *h =
                    hand(w).map_err(|m| MessageError::new("invalid", format!("hands[{k}].{m}")))?;
            }
            ClientMessage::Input { seq, hands: out }
        }
        WireMessage::Control(Empty {}) => ClientMessage::Control,
        WireMessage::Record(WireRecord { on }) => ClientMessage::Record(on),
        WireMessage::Reset(Empty {}) => ClientMessage::Reset,
        WireMessage::Randomize(Empty {}) => ClientMessage::Randomize,
        WireMessage::Sequence(WireSequence { number }) => ClientMessage::Sequence(number),
        WireMessage::Ping(WirePing { id }) => ClientMessage::Ping(id),
    })
}

/// One checked controller.
fn hand(w: &WireHand) -> Result<HandSample, String> {
    if w.pos.iter().any(|x| !x.is_finite()) {
        return Err("pos: not finite".into());
    }
    if w.pos.iter().any(|x| x.abs() > f64::from(MAX_POSITION_M)) {
        return Err(format!(
            "pos: further than {MAX_POSITION_M} m from the table"
        ));
    }
    if w.rot.iter().any(|x| !x.is_finite()) {
        return Err("rot: not finite".into());
    }
    let n = w.rot.iter().map(|x| x * x).sum::<f64>().sqrt();
    if (n - 1.0).abs() > f64::from(UNIT_QUATERNION_TOLERANCE) {
        return Err(format!("rot: norm {n:.4}, not a unit quaternion"));
    }
    if !(w.trigger.is_finite() && (0.0..=1.0).contains(&w.trigger)) {
        return Err(format!("trigger: {} is outside 0..=1", w.trigger));
    }
    Ok(HandSample {
        position: w.pos.map(|x| x as f32),
        orientation: w.rot.map(|x| x as f32),
        trigger: w.trigger as f32,
        grip: w.grip,
        trackpad: w.trackpad,
        mode: if w.line {
            PinchMode::Line
        } else {
            PinchMode::Point
        },
        tracked: w.tracked,
    })
}

/// A token bucket: `rate` messages per second sustained, bursts of `burst`.
#[derive(Debug, Clone)]
pub struct RateLimit {
    rate: f64,
    burst: f64,
    tokens: f64,
    last: std::time::Instant,
}

/// Sustained client messages per second (an XR frame loop sends 72-120).
pub const MESSAGES_PER_SECOND: f64 = 250.0;
/// Burst size of the rate limit (about a second of a 120 Hz headset, plus buttons).
pub const MESSAGE_BURST: f64 = 250.0;

impl Default for RateLimit {
    fn default() -> Self {
        Self::new(MESSAGES_PER_SECOND, MESSAGE_BURST)
    }
}

impl RateLimit {
    /// A full bucket.
    pub fn new(rate: f64, burst: f64) -> Self {
        Self {
            rate,
            burst,
            tokens: burst,
            last: std::time::Instant::now(),
        }
    }

    /// Takes one token if there is one.
    pub fn allow(&mut self) -> bool {
        let now = std::time::Instant::now();
        let dt = now.duration_since(self.last).as_secs_f64();
        self.last = now;
        self.tokens = (self.tokens + dt * self.rate).min(self.burst);
        if self.tokens >= 1.0 {
            self.tokens -= 1.0;
            true
        } else {
            false
        }
    }
}

/// A grasp point as the page shows it.
#[derive(Debug, Clone, Serialize)]
pub struct GraspPointInfo {
    /// Registry name (`c0`, `m01`, ...).
    pub name: String,
    /// `corner` or `middle`.
    pub kind: String,
}

/// A graph sequence as the page offers it.
#[derive(Debug, Clone, Serialize)]
pub struct SequenceInfo {
    /// 1-based number (as `clothtool graph` prints it).
    pub number: u32,
    /// Codes joined by `_`.
    pub code: String,
    /// Labels, start first.
    pub path: Vec<String>,
    /// Grasp type id per manipulation.
    pub grasps: Vec<String>,
}

/// A text message from the server (JSON, tagged by `type`).
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ServerMessage {
    /// The first message on a connection: the cloth topology and the choices.
    Hello {
        /// `control` or `watch`.
        role: &'static str,
        /// Particles in each state frame.
        particles: u32,
        /// Triangles (particle indices).
        triangles: Vec<[u32; 3]>,
        /// The 8 grasp points.
        grasp_points: Vec<GraspPointInfo>,
        /// Graph sequences.
        sequences: Vec<SequenceInfo>,
        /// Half sizes of the table top (x, y), m, and its height.
        table: [f32; 3],
        /// Solver step, s.
        step_s: f64,
    },
    /// What the session is doing (sent on every change).
    Status(Status),
    /// A state-check verdict after a manipulation.
    Verdict {
        /// The recording's file stem, if recording.
        file: Option<String>,
        /// The state check's per-interval results (`clothtool check --json` shape).
        checks: serde_json::Value,
        /// The trained model's label of the cloth now (`serve --model`); absent without
        /// a model.
        #[serde(skip_serializing_if = "Option::is_none")]
        model: Option<ModelLabel>,
    },
    /// A file was written.
    Saved {
        /// The recording and the trace.
        files: Vec<String>,
        /// Whether the demonstration was stopped normally (`false`: disconnect).
        complete: bool,
        /// Frames in the recording.
        frames: u64,
    },
    /// A refused message or a failed action.
    Error {
        /// See [`MessageError::code`], or `write`/`sim` for server-side failures.
        code: &'static str,
        /// What went wrong.
        msg: String,
    },
    /// The answer to a ping.
    Pong {
        /// The ping's id.
        id: u32,
    },
    /// This client's role changed.
    Role {
        /// `control` or `watch`.
        role: &'static str,
    },
}

/// What a trained model (`serve --model`) says the cloth is after a manipulation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelLabel {
    /// The predicted label (one of the model file's classes).
    pub label: String,
    /// The model's probability of that label (the trees' mean), 0..=1.
    pub probability: f64,
    /// The representation the model reads (`dgli`, `border`, `image`).
    pub repr: String,
}

/// The session state the page shows.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Status {
    /// Recording now.
    pub recording: bool,
    /// File stem of the recording in progress or last written (`01_1PC_1PC_1PC_1PC_00`).
    pub file: Option<String>,
    /// Chosen sequence number (`None`: free).
    pub sequence: Option<u32>,
    /// Manipulations finished in this recording (grasp, then release).
    pub manipulations: u32,
    /// Seed of the cloth pose (`None`: the scene's own pose).
    pub seed: Option<u64>,
    /// Recorded frames so far.
    pub frames: u64,
}

impl ServerMessage {
    /// The JSON text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("server messages serialise (plain data, finite)")
    }
}

/// First bytes of a state frame: `CT` + format version 1.
pub const STATE_MAGIC: [u8; 4] = *b"CTS1";
/// Bytes before the positions.
pub const STATE_HEADER_BYTES: usize = 24;
/// Bytes per controller: position (3 f32), orientation (4 f32), trigger (f32), flags (u32).
pub const CONTROLLER_BYTES: usize = 36;
/// Bytes per grasp point: position (3 f32), holder (u32: 0 none, 1 left, 2 right).
pub const GRASP_POINT_BYTES: usize = 16;

/// Flag bits of a state frame's header.
pub mod flags {
    /// A recording is in progress.
    pub const RECORDING: u32 = 1;
    /// The receiving client is the controlling one.
    pub const CONTROLLING: u32 = 2;
}

/// Flag bits of a controller in a state frame.
pub mod hand_flags {
    /// The controller is tracked.
    pub const TRACKED: u32 = 1;
    /// Grip pressed.
    pub const GRIP: u32 = 2;
}

/// The size of a state frame with `particles` particles, bytes.
pub fn state_frame_len(particles: usize) -> usize {
    STATE_HEADER_BYTES + 12 * particles + 2 * CONTROLLER_BYTES + 8 * GRASP_POINT_BYTES
}

/// Encodes one state frame (little endian; layout in `docs/serve.md`).
///
/// `flags` carries [`flags::RECORDING`]; the server sets [`flags::CONTROLLING`] per client
/// by rewriting byte 8 ([`set_controlling`]).
pub fn encode_state(
    out: &mut Vec<u8>,
    step: u64,
    input_seq: u32,
    flags: u32,
    frame: &dataset::Frame,
) {
    out.clear();
    out.reserve(state_frame_len(frame.positions.len()));
    out.extend_from_slice(&STATE_MAGIC);
    out.extend_from_slice(&(frame.positions.len() as u32).to_le_bytes());
    out.extend_from_slice(&flags.to_le_bytes());
    out.extend_from_slice(&input_seq.to_le_bytes());
    out.extend_from_slice(&step.to_le_bytes());
    for p in &frame.positions {
        for v in p {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    for c in &frame.controllers {
        for v in c.position.iter().chain(&c.orientation) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&c.trigger.to_le_bytes());
        let mut f = 0u32;
        if c.tracked {
            f |= hand_flags::TRACKED;
        }
        if c.grip {
            f |= hand_flags::GRIP;
        }
        out.extend_from_slice(&f.to_le_bytes());
    }
    for g in &frame.grasp_points {
        for v in &g.position {
            out.extend_from_slice(&v.to_le_bytes());
        }
        let holder: u32 = match g.holder {
            dataset::Holder::Left => 1,
            dataset::Holder::Right => 2,
            _ => 0,
        };
        out.extend_from_slice(&holder.to_le_bytes());
    }
}

/// Sets or clears [`flags::CONTROLLING`] in an encoded state frame.
pub fn set_controlling(frame: &mut [u8], controlling: bool) {
    if frame.len() >= 12 {
        let mut f = u32::from_le_bytes([frame[8], frame[9], frame[10], frame[11]]);
        if controlling {
            f |= flags::CONTROLLING;
        } else {
            f &= !flags::CONTROLLING;
        }
        frame[8..12].copy_from_slice(&f.to_le_bytes());
    }
}

/// The parts of a state frame a client reads back (tests, the latency example).
#[derive(Debug, Clone, PartialEq)]
pub struct DecodedState {
    /// Header flags.
    pub flags: u32,
    /// Last input `seq` applied.
    pub input_seq: u32,
    /// Solver step since the server started.
    pub step: u64,
    /// Particle positions, m.
    pub positions: Vec<[f32; 3]>,
    /// Controller positions, m.
    pub controllers: [[f32; 3]; 2],
    /// Holder of each grasp point (0 none, 1 left, 2 right).
    pub holders: [u32; 8],
}

/// Decodes a state frame.
///
/// # Errors
/// If the magic, or the length for its particle count, is wrong.
pub fn decode_state(b: &[u8]) -> Result<DecodedState, String> {
    if b.len() < STATE_HEADER_BYTES || b[..4] != STATE_MAGIC {
        return Err("not a state frame".into());
    }
    let u32_at = |o: usize| u32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let f32_at = |o: usize| f32::from_le_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    let n = u32_at(4) as usize;
    if b.len() != state_frame_len(n) {
        return Err(format!(
            "{} bytes for {n} particles, expected {}",
            b.len(),
            state_frame_len(n)
        ));
    }
    let mut step = [0u8; 8];
    step.copy_from_slice(&b[16..24]);
    let positions = (0..n)
        .map(|i| std::array::from_fn(|k| f32_at(STATE_HEADER_BYTES + 12 * i + 4 * k)))
        .collect();
    let c0 = STATE_HEADER_BYTES + 12 * n;
    let controllers =
        std::array::from_fn(|h| std::array::from_fn(|k| f32_at(c0 + h * CONTROLLER_BYTES + 4 * k)));
    let g0 = c0 + 2 * CONTROLLER_BYTES;
    let holders = std::array::from_fn(|g| u32_at(g0 + g * GRASP_POINT_BYTES + 12));
    Ok(DecodedState {
        flags: u32_at(8),
        input_seq: u32_at(12),
        step: u64::from_le_bytes(step),
        positions,
        controllers,
        holders,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"{"type":"input","seq":7,"hands":[
        {"pos":[0.1,0.2,0.3],"rot":[0,0,0,1],"trigger":1},
        {"pos":[0,0,1],"rot":[0,0,0.7071068,0.7071068],"trigger":0,"line":true,"tracked":false}]}"#;

    #[test]
    fn a_good_input_message_parses() {
        match parse_client_message(GOOD) {
            Ok(ClientMessage::Input { seq: 7, hands }) => {
                assert_eq!(hands[0].position, [0.1, 0.2, 0.3]);
                assert_eq!(hands[0].trigger, 1.0);
                assert!(hands[0].tracked);
                assert_eq!(hands[1].mode, PinchMode::Line);
                assert!(!hands[1].tracked);
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn bad_messages_say_what_is_wrong() {
        let cases = [
            (r#"{"type":"warp"}"#, "json"),
            (r#"{"type":"reset","x":1}"#, "json"),
            (&GOOD.replace("\"seq\":7", "\"seq\":7,\"extra\":0"), "json"),
            (
                &GOOD.replace("\"trigger\":1", "\"trigger\":1,\"spin\":2"),
                "json",
            ),
            ("not json", "json"),
            (r#"{"type":"input","seq":1,"hands":[]}"#, "json"),
            (&GOOD.replace("0.3]", "1e999]"), "json"),
            (&GOOD.replace("\"trigger\":1", "\"trigger\":1.5"), "invalid"),
            (&GOOD.replace("[0,0,0,1]", "[0,0,0,2]"), "invalid"),
            (&GOOD.replace("[0.1,0.2,0.3]", "[0.1,0.2,300]"), "invalid"),
        ];
        for (text, code) in cases {
            let e = parse_client_message(text).expect_err(text);
            assert_eq!(e.code, code, "{text}: {e}");
        }
        let big = format!("{{\"type\":\"reset\",\"pad\":\"{}\"}}", "x".repeat(5000));
        assert_eq!(
            parse_client_message(&big).expect_err("big").code,
            "too_large"
        );
        let e =
            parse_client_message(&GOOD.replace("[0,0,0,1]", "[0,0,0,0.5]")).expect_err("not unit");
        assert!(e.msg.starts_with("hands[0].rot"), "{e}");
    }

    #[test]
    fn rate_limit_allows_a_burst_then_refuses() {
        let mut r = RateLimit::new(10.0, 5.0);
        let allowed = (0..50).filter(|_| r.allow()).count();
        assert!((5..=6).contains(&allowed), "{allowed}");
    }

    #[test]
    fn state_frames_round_trip() {
        let mut f = dataset::Frame::new(0, 0, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        f.controllers[1].position = [0.5, 0.25, 0.125];
        f.grasp_points[3].holder = dataset::Holder::Right;
        let mut b = Vec::new();
        encode_state(&mut b, 99, 12, flags::RECORDING, &f);
        assert_eq!(b.len(), state_frame_len(2));
        set_controlling(&mut b, true);
        let d = decode_state(&b).expect("decodes");
        assert_eq!(d.flags, flags::RECORDING | flags::CONTROLLING);
        assert_eq!((d.step, d.input_seq), (99, 12));
        assert_eq!(d.positions, f.positions);
        assert_eq!(d.controllers[1], [0.5, 0.25, 0.125]);
        assert_eq!(d.holders[3], 2);
    }
}
