//! Simulated episodes: controller traces drive the `cloth-sim` solver and every frame of
//! the recording model is written through a `dataset` writer.
//!
//! - [`Trace`]: a controller trace (plain data, JSON Lines on disk, see
//!   `docs/format-trace.md`), interpolated to the solver's step times with [`Trace::at`].
//! - [`load_scene`] / [`SceneFile`]: the built-in scenes `napkin`, `tablecloth`, `drop` and
//!   TOML scene files (see `docs/scenes.md`).
//! - [`run_episode`]: builds the solver, steps it at the scene's rate driven by the trace,
//!   records at [`EpisodeConfig::rate_hz`] and writes the file atomically; a diverging
//!   simulation is [`PipelineError::Diverged`] and leaves no file behind.
//! - [`corner_fold_trace`] / [`half_fold_trace`]: scripted, human-like folds (domain
//!   notes §7.5) for tests and demos.
//!
//! ```
//! use clothtool::episode::{EpisodeConfig, corner_fold_trace, load_scene, record_episode};
//!
//! let scene = load_scene("napkin")?;
//! let trace = corner_fold_trace(&scene.scene);
//! let (rec, summary) = record_episode(&scene.scene, Some(&trace), &EpisodeConfig::default())?;
//! assert_eq!(rec.frames.len() as u64, summary.frames);
//! // The corner c0 (particle 0) ends up near the cloth centre.
//! let c0 = rec.frames.last().expect("frames").positions[0];
//! assert!(c0[0].hypot(c0[1]) < 0.1);
//! # Ok::<(), clothtool::episode::PipelineError>(())
//! ```

use std::fmt::Write as _;
use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use cloth_sim::{
    ClothMesh, Collider, Drive, Friction, GraspMode, Hand, InitialPose, Pin, Scene, Shape,
    SimError, SimParams, Solver,
};
use dataset::{
    ClothInfo, Controller, DatasetError, Frame, GRASP_POINTS, GraspPointDef, GraspPointKind,
    GraspPointState, Header, Holder, McapWriter, Recording, SCHEMA_VERSION, TaskInfo, UpAxis,
    XmlWriter, seconds_to_ns, writer_version,
};
use serde::Deserialize;
use serde_json::{Map, Value};

/// Result alias of the pipeline glue.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Errors of a controller trace.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TraceError {
    /// A line is not a valid sample; `msg` names the field.
    #[error("line {line}: {msg}")]
    Parse {
        /// 1-based line number.
        line: usize,
        /// What is wrong, naming the field (`left.trigger: ...`).
        msg: String,
    },
    /// A sample's time is not later than the one before.
    #[error("line {line}: time does not increase ({prev_ns} ns -> {t_ns} ns)")]
    NonMonotonicTime {
        /// 1-based line number (for traces built in memory: sample index + 1).
        line: usize,
        /// 0-based sample index.
        index: usize,
        /// Time of the previous sample, ns.
        prev_ns: u64,
        /// Time of this sample, ns.
        t_ns: u64,
    },
    /// The trace has no samples.
    #[error("the trace has no samples")]
    Empty,
    /// Reading or writing failed.
    // The message includes the io error, so it is not also reported as the source (anyhow
    // would print it twice).
    #[error("trace io: {0}")]
    Io(std::io::Error),
}

impl From<std::io::Error> for TraceError {
    fn from(e: std::io::Error) -> Self {
        TraceError::Io(e)
    }
}

/// Errors of the pipeline glue.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A bad controller trace.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// The solver rejected the scene.
    // Not a `#[source]`: the message already holds it (no "x: x" in anyhow's chain).
    #[error("scene: {0}")]
    Sim(SimError),
    /// Writing the recording failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A scene file could not be read or parsed; `msg` names the key.
    #[error("{file}: {msg}")]
    SceneFile {
        /// The scene file.
        file: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// Inconsistent options.
    #[error("{0}")]
    Config(String),
    /// The simulation produced NaN or infinite state; nothing was written.
    #[error("the simulation diverged at step {step} (particle {particle} is not finite)")]
    Diverged {
        /// 0-based solver step.
        step: u64,
        /// Lowest non-finite particle.
        particle: u32,
    },
}

impl From<SimError> for PipelineError {
    fn from(e: SimError) -> Self {
        PipelineError::Sim(e)
    }
}

// ---------------------------------------------------------------------------------------
// Traces
// ---------------------------------------------------------------------------------------

/// How a controller picks cloth when its trigger closes (the trace's `"mode"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PinchMode {
    /// Point pinch: the nearest particle (`"point"`).
    #[default]
    Point,
    /// Line pinch: particles along the controller x-axis (`"line"`).
    Line,
}

impl PinchMode {
    /// The on-disk name.
    pub fn as_str(self) -> &'static str {
        match self {
            PinchMode::Point => "point",
            PinchMode::Line => "line",
        }
    }
}

/// One controller in one trace sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandSample {
    /// Position, m, world frame (z up, table top at z = 0).
    pub position: [f32; 3],
    /// Orientation quaternion `[x, y, z, w]` (not necessarily normalised).
    pub orientation: [f32; 4],
    /// Analog trigger, 0 (open) ..= 1 (closed).
    pub trigger: f32,
    /// Grip button pressed.
    pub grip: bool,
    /// Trackpad pressed.
    pub trackpad: bool,
    /// Pinch mode used when the trigger closes.
    pub mode: PinchMode,
    /// Whether the tracking system had a pose (false for a hand missing from the line).
    pub tracked: bool,
}

impl Default for HandSample {
    fn default() -> Self {
        Self {
            position: [0.0, 0.0, 1.0],
            orientation: [0.0, 0.0, 0.0, 1.0],
            trigger: 0.0,
            grip: false,
            trackpad: false,
            mode: PinchMode::Point,
            tracked: false,
        }
    }
}

/// Both controllers at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceSample {
    /// Time, ns, as written in the trace (`t` seconds).
    pub t_ns: u64,
    /// `[left, right]`.
    pub hands: [HandSample; 2],
}

/// A controller trace: samples at any rate with strictly increasing times.
///
/// The episode starts at the first sample (episode time = `t - t_first`). Between
/// samples, positions and triggers are interpolated linearly and rotations by slerp;
/// buttons, mode and tracking hold the earlier sample's value.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    samples: Vec<TraceSample>,
}

const SAMPLE_KEYS: [&str; 3] = ["t", "left", "right"];
const HAND_KEYS: [&str; 7] = [
    "pos", "rot", "trigger", "grip", "trackpad", "mode", "tracked",
];

impl Trace {
    /// A trace from samples.
    ///
    /// # Errors
    /// [`TraceError::Empty`] without samples; [`TraceError::NonMonotonicTime`] if a time
    /// does not increase; [`TraceError::Parse`] for a non-finite value or a trigger
    /// outside 0..=1 (line = sample index + 1).
    pub fn new(samples: Vec<TraceSample>) -> Result<Self, TraceError> {
        if samples.is_empty() {
            return Err(TraceError::Empty);
        }
        for (i, s) in samples.iter().enumerate() {
            for (side, h) in ["left", "right"].iter().zip(&s.hands) {
                check_hand(h).map_err(|msg| TraceError::Parse {
                    line: i + 1,
                    msg: format!("{side}.{msg}"),
                })?;
            }
            if i > 0 && s.t_ns <= samples[i - 1].t_ns {
                return Err(TraceError::NonMonotonicTime {
                    line: i + 1,
                    index: i,
                    prev_ns: samples[i - 1].t_ns,
                    t_ns: s.t_ns,
                });
            }
        }
        Ok(Self { samples })
    }

    /// Parses a JSON Lines trace (one sample object per line; blank lines are skipped).
    ///
    /// # Errors
    /// [`TraceError::Parse`] naming the line and field, [`TraceError::NonMonotonicTime`],
    /// [`TraceError::Empty`], [`TraceError::Io`].
    ///
    /// # Examples
    /// ```
    /// use clothtool::episode::{Trace, TraceError};
    /// let text = r#"{"t": 0, "left": {"pos": [0, 0, 0.3]}}
    /// {"t": 0.5, "left": {"pos": [0, 0, 0.2], "trigger": 1.5}}"#;
    /// let err = Trace::parse(text.as_bytes()).unwrap_err();
    /// assert!(matches!(err, TraceError::Parse { line: 2, .. }));
    /// assert!(err.to_string().contains("left.trigger"));
    /// ```
    pub fn parse(reader: impl BufRead) -> Result<Self, TraceError> {
        let mut samples: Vec<TraceSample> = Vec::new();
        for (i, line) in reader.lines().enumerate() {
            let line_no = i + 1;
            let line = line?;
            // A UTF-8 byte order mark (some editors write one) is not part of the first line.
            let line = match (i, line.strip_prefix('\u{feff}')) {
                (0, Some(rest)) => rest.to_owned(),
                _ => line,
            };
            if line.trim().is_empty() {
                continue;
            }
            let s = parse_sample(&line).map_err(|msg| TraceError::Parse { line: line_no, msg })?;
            if let Some(prev) = samples.last()
                && s.t_ns <= prev.t_ns
            {
                return Err(TraceError::NonMonotonicTime {
                    line: line_no,
                    index: samples.len(),
                    prev_ns: prev.t_ns,
                    t_ns: s.t_ns,
                });
            }
            samples.push(s);
        }
        if samples.is_empty() {
            return Err(TraceError::Empty);
        }
        Ok(Self { samples })
    }

    /// Writes the trace as JSON Lines; [`Trace::parse`] reads it back unchanged.
    ///
    /// # Errors
    /// If the writer fails.
    pub fn write(&self, mut out: impl Write) -> Result<(), TraceError> {
        let mut line = String::new();
        for s in &self.samples {
            line.clear();
            let t = s.t_ns as f64 * 1e-9;
            let _ = write!(line, "{{\"t\":{}", Value::from(t));
            for (side, h) in ["left", "right"].iter().zip(&s.hands) {
                // Shortest f32 round-trip digits ("0.3", not 0.30000001192092896).
                let _ = write!(
                    line,
                    ",\"{side}\":{{\"pos\":{},\"rot\":{},\"trigger\":{},\"grip\":{},\"trackpad\":{},\"mode\":\"{}\"",
                    f32s(&h.position),
                    f32s(&h.orientation),
                    f32s(&[h.trigger]).trim_matches(['[', ']']),
                    h.grip,
                    h.trackpad,
                    h.mode.as_str()
                );
                if !h.tracked {
                    line.push_str(",\"tracked\":false");
                }
                line.push('}');
            }
            line.push_str("}\n");
            out.write_all(line.as_bytes())?;
        }
        out.flush()?;
        Ok(())
    }

    /// The samples, in time order (never empty).
    pub fn samples(&self) -> &[TraceSample] {
        &self.samples
    }

    /// Time of the first sample, ns.
    pub fn start_ns(&self) -> u64 {
        self.samples[0].t_ns
    }

    /// Length from the first to the last sample, seconds.
    pub fn duration_s(&self) -> f64 {
        let last = self.samples[self.samples.len() - 1].t_ns;
        (last - self.start_ns()) as f64 * 1e-9
    }

    /// Both controllers at episode time `t_s` seconds after the first sample, clamped to
    /// the trace's ends.
    pub fn at(&self, t_s: f64) -> [HandSample; 2] {
        let t = self.start_ns() as f64 + t_s * 1e9;
        let s = &self.samples;
        let k = s.partition_point(|x| (x.t_ns as f64) <= t);
        if k == 0 {
            return s[0].hands;
        }
        if k == s.len() {
            return s[k - 1].hands;
        }
        let (a, b) = (&s[k - 1], &s[k]);
        let u = ((t - a.t_ns as f64) / (b.t_ns - a.t_ns) as f64) as f32;
        std::array::from_fn(|h| {
            let (ha, hb) = (&a.hands[h], &b.hands[h]);
            HandSample {
                position: std::array::from_fn(|i| lerp(ha.position[i], hb.position[i], u)),
                orientation: slerp(ha.orientation, hb.orientation, u),
                trigger: lerp(ha.trigger, hb.trigger, u),
                ..*ha
            }
        })
    }
}

fn lerp(a: f32, b: f32, u: f32) -> f32 {
    a + (b - a) * u
}

/// A JSON array of `f32`s in their shortest round-trip form.
fn f32s(v: &[f32]) -> String {
    serde_json::to_string(v).expect("finite floats serialize")
}

/// Normalised spherical interpolation on the shorter arc.
fn slerp(a: [f32; 4], b: [f32; 4], u: f32) -> [f32; 4] {
    let a = quat_normalize(a);
    let mut b = quat_normalize(b);
    let mut d: f32 = (0..4).map(|i| a[i] * b[i]).sum();
    if d < 0.0 {
        b = b.map(|x| -x);
        d = -d;
    }
    if d > 0.9995 {
        return quat_normalize(std::array::from_fn(|i| lerp(a[i], b[i], u)));
    }
    let th = d.clamp(-1.0, 1.0).acos();
    let (wa, wb) = (((1.0 - u) * th).sin(), (u * th).sin());
    let s = th.sin();
    quat_normalize(std::array::from_fn(|i| (wa * a[i] + wb * b[i]) / s))
}

fn quat_normalize(q: [f32; 4]) -> [f32; 4] {
    let n = q.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n.is_finite() && n > 1e-12 {
        q.map(|x| x / n)
    } else {
        [0.0, 0.0, 0.0, 1.0]
    }
}

fn check_hand(h: &HandSample) -> Result<(), String> {
    if h.position.iter().any(|x| !x.is_finite()) {
        return Err("pos: not finite".into());
    }
    let n2: f32 = h.orientation.iter().map(|x| x * x).sum();
    if !n2.is_finite() || n2 < 1e-12 {
        return Err("rot: not a finite non-zero quaternion".into());
    }
    if !(0.0..=1.0).contains(&h.trigger) {
        return Err(format!("trigger: {} is outside 0..=1", h.trigger));
    }
    Ok(())
}

/// serde_json's message without its " at line L column C" suffix (a trace line is one
/// JSON document, so only the column is useful).
fn json_msg(e: &serde_json::Error) -> String {
    let full = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    let msg = full.strip_suffix(&suffix).unwrap_or(&full);
    format!("invalid JSON at column {}: {msg}", e.column())
}

/// The largest trace time, s: `t` in nanoseconds must fit in a u64 (about 584 years).
pub const MAX_TRACE_TIME_S: f64 = u64::MAX as f64 * 1e-9;

fn parse_sample(line: &str) -> Result<TraceSample, String> {
    serde_json::from_str::<NoDuplicateKeys>(line).map_err(|e| json_msg(&e))?;
    let v: Value = serde_json::from_str(line).map_err(|e| json_msg(&e))?;
    let obj = v.as_object().ok_or("expected a JSON object per line")?;
    unknown_keys(obj, &SAMPLE_KEYS, "")?;
    let t = obj
        .get("t")
        .ok_or("missing field `t` (time in seconds)")?
        .as_f64()
        .ok_or("t: expected a number of seconds")?;
    if !(t.is_finite() && t >= 0.0) {
        return Err(format!("t: {t} is not a time >= 0 s"));
    }
    // `seconds_to_ns` saturates; a later line would then be blamed for not increasing.
    if t * 1e9 >= u64::MAX as f64 {
        return Err(format!(
            "t: {t} s is too large (at most {MAX_TRACE_TIME_S:.0} s, nanoseconds in 64 bits)"
        ));
    }
    let mut s = TraceSample {
        t_ns: seconds_to_ns(t),
        hands: [HandSample::default(); 2],
    };
    for (i, side) in ["left", "right"].into_iter().enumerate() {
        if let Some(h) = obj.get(side) {
            s.hands[i] = parse_hand(h).map_err(|m| format!("{side}.{m}"))?;
        }
    }
    Ok(s)
}

/// Walks a JSON document and fails on an object with a repeated key (`serde_json::Value`
/// keeps the last one silently, so `{"t": 0, "t": 5}` would be read as t = 5).
struct NoDuplicateKeys;

impl<'de> serde::Deserialize<'de> for NoDuplicateKeys {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(NoDuplicateKeys)
    }
}

impl<'de> serde::de::Visitor<'de> for NoDuplicateKeys {
    type Value = NoDuplicateKeys;

    fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_bool<E>(self, _: bool) -> Result<Self::Value, E> {
        Ok(self)
    }
    fn visit_i64<E>(self, _: i64) -> Result<Self::Value, E> {
        Ok(self)
    }
    fn visit_u64<E>(self, _: u64) -> Result<Self::Value, E> {
        Ok(self)
    }
    fn visit_f64<E>(self, _: f64) -> Result<Self::Value, E> {
        Ok(self)
    }
    fn visit_str<E>(self, _: &str) -> Result<Self::Value, E> {
        Ok(self)
    }
    fn visit_unit<E>(self) -> Result<Self::Value, E> {
        Ok(self)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        while seq.next_element::<NoDuplicateKeys>()?.is_some() {}
        Ok(self)
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        let mut seen = std::collections::HashSet::new();
        while let Some(key) = map.next_key::<String>()? {
            if !seen.insert(key.clone()) {
                return Err(serde::de::Error::custom(format!("duplicate key `{key}`")));
            }
            map.next_value::<NoDuplicateKeys>()?;
        }
        Ok(self)
    }
}

fn unknown_keys(obj: &Map<String, Value>, known: &[&str], prefix: &str) -> Result<(), String> {
    match obj.keys().find(|k| !known.contains(&k.as_str())) {
        Some(k) => Err(format!(
            "{prefix}{k}: unknown field, expected one of {}",
            known.join(", ")
        )),
        None => Ok(()),
    }
}

fn parse_hand(v: &Value) -> Result<HandSample, String> {
    // The error names the field; parse_sample prefixes the hand.
    let obj = v.as_object().ok_or(": expected an object")?;
    unknown_keys(obj, &HAND_KEYS, "")?;
    let mut h = HandSample {
        tracked: true,
        ..HandSample::default()
    };
    h.position = floats::<3>(obj.get("pos").ok_or("pos: missing field")?, "pos")?;
    if let Some(r) = obj.get("rot") {
        h.orientation = floats::<4>(r, "rot")?;
    }
    if let Some(t) = obj.get("trigger") {
        h.trigger = t.as_f64().ok_or("trigger: expected a number in 0..=1")? as f32;
    }
    for (key, slot) in [("grip", &mut h.grip), ("trackpad", &mut h.trackpad)] {
        if let Some(b) = obj.get(key) {
            *slot = b
                .as_bool()
                .ok_or(format!("{key}: expected true or false"))?;
        }
    }
    if let Some(b) = obj.get("tracked") {
        h.tracked = b.as_bool().ok_or("tracked: expected true or false")?;
    }
    if let Some(m) = obj.get("mode") {
        h.mode = match m.as_str() {
            Some("point") => PinchMode::Point,
            Some("line") => PinchMode::Line,
            _ => return Err(format!("mode: expected \"point\" or \"line\", found {m}")),
        };
    }
    check_hand(&h)?;
    Ok(h)
}

fn floats<const N: usize>(v: &Value, key: &str) -> Result<[f32; N], String> {
    let bad = || format!("{key}: expected an array of {N} numbers");
    let a = v.as_array().ok_or_else(bad)?;
    if a.len() != N {
        return Err(bad());
    }
    let mut out = [0.0f32; N];
    for (o, x) in out.iter_mut().zip(a) {
        *o = x.as_f64().ok_or_else(bad)? as f32;
        if !o.is_finite() {
            return Err(format!("{key}: {x} is out of range"));
        }
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------
// Scenes
// ---------------------------------------------------------------------------------------

/// Names of the built-in scenes.
pub const BUILTIN_SCENES: [&str; 3] = ["napkin", "tablecloth", "drop"];

/// A scene with the cloth name recorded in the header.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedScene {
    /// Cloth name for the recording (`napkin`, `tablecloth`, or the file's `name`).
    pub name: String,
    /// The scene.
    pub scene: Scene,
}

/// A built-in scene by name (`napkin`, `tablecloth`, `drop`).
pub fn builtin_scene(name: &str) -> Option<NamedScene> {
    let (cloth, scene) = match name {
        "napkin" => ("napkin", Scene::napkin()),
        "tablecloth" => ("tablecloth", Scene::tablecloth()),
        "drop" => ("napkin", Scene::drop()),
        _ => return None,
    };
    Some(NamedScene {
        name: cloth.to_owned(),
        scene,
    })
}

/// A built-in scene name, or the path of a TOML scene file.
///
/// # Errors
/// [`PipelineError::SceneFile`] if the file cannot be read or has an unknown key or a
/// bad value; [`PipelineError::Sim`] if the scene is invalid.
pub fn load_scene(name_or_path: &str) -> Result<NamedScene> {
    if let Some(s) = builtin_scene(name_or_path) {
        return Ok(s);
    }
    let path = Path::new(name_or_path);
    let text = std::fs::read_to_string(path).map_err(|e| PipelineError::SceneFile {
        file: path.to_owned(),
        msg: if e.kind() == std::io::ErrorKind::NotFound {
            format!(
                "not found (built-in scenes: {}; otherwise a .toml file)",
                BUILTIN_SCENES.join(", ")
            )
        } else {
            e.to_string()
        },
    })?;
    SceneFile::parse(&text)
        .and_then(SceneFile::build)
        .map_err(|msg| PipelineError::SceneFile {
            file: path.to_owned(),
            msg,
        })
}

/// A TOML scene file. Every section is optional and replaces that part of the `base`
/// scene; unknown keys are errors. See `docs/scenes.md`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Cloth name written to recordings (default: the base scene's).
    pub name: Option<String>,
    /// Built-in scene to start from (default `napkin`).
    pub base: Option<String>,
    /// Cloth grid; missing keys keep the base (or `builtin`) cloth's values.
    pub cloth: Option<ClothSection>,
    /// Solver and material parameters (`cloth_sim::SimParams`; missing keys take their
    /// defaults).
    pub params: Option<SimParams>,
    /// Colliders, replacing the base scene's.
    pub colliders: Option<Vec<ColliderSection>>,
    /// Pins, replacing the base scene's.
    pub pins: Option<Vec<PinSection>>,
    /// Initial pose, replacing the base scene's.
    pub pose: Option<PoseSection>,
}

/// `[cloth]`: a rectangular grid, starting from a built-in cloth.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothSection {
    /// `napkin` or `tablecloth`: start from that cloth's grid (default: the base scene's).
    pub builtin: Option<String>,
    /// Particle rows (along y).
    pub rows: Option<u32>,
    /// Particle columns (along x).
    pub cols: Option<u32>,
    /// Size along x, m.
    pub width_m: Option<f32>,
    /// Size along y, m.
    pub height_m: Option<f32>,
    /// Areal density, kg/m².
    pub mass_per_area_kg_m2: Option<f32>,
}

/// One `[[colliders]]` entry, tagged by `type`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ColliderSection {
    /// A table box whose top face is at `top_z`.
    Table {
        /// Centre of the top face (x, y), m.
        #[serde(default)]
        center: [f32; 2],
        /// Half sizes along x and y, m.
        half_size: [f32; 2],
        /// Height of the top face, m.
        #[serde(default)]
        top_z: f32,
        /// Static friction coefficient.
        #[serde(default = "default_static_friction")]
        static_friction: f32,
        /// Dynamic friction coefficient.
        #[serde(default = "default_dynamic_friction")]
        dynamic_friction: f32,
    },
    /// An infinite floor.
    Floor {
        /// Height, m.
        #[serde(default)]
        height: f32,
        /// Static friction coefficient.
        #[serde(default = "default_static_friction")]
        static_friction: f32,
        /// Dynamic friction coefficient.
        #[serde(default = "default_dynamic_friction")]
        dynamic_friction: f32,
    },
    /// A bar (capsule) from `a` to `b`.
    Bar {
        /// Segment start, m.
        a: [f32; 3],
        /// Segment end, m.
        b: [f32; 3],
        /// Radius, m.
        radius: f32,
        /// Static friction coefficient.
        #[serde(default = "default_static_friction")]
        static_friction: f32,
        /// Dynamic friction coefficient.
        #[serde(default = "default_dynamic_friction")]
        dynamic_friction: f32,
    },
}

fn default_static_friction() -> f32 {
    Friction::default().static_coefficient
}
fn default_dynamic_friction() -> f32 {
    Friction::default().dynamic_coefficient
}

/// One `[[pins]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinSection {
    /// Particle index.
    pub particle: u32,
    /// World target, m (default: where the initial pose puts the particle).
    pub target: Option<[f32; 3]>,
    /// Compliance, m/N; 0 (default) is a static pin.
    #[serde(default)]
    pub compliance: f32,
}

/// `[pose]`, tagged by `kind`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PoseSection {
    /// Flat, centred at `center`, rotated by `yaw_deg` about z.
    Flat {
        /// Position of the cloth centre, m.
        center: [f32; 3],
        /// Rotation about z, degrees.
        #[serde(default)]
        yaw_deg: f32,
    },
    /// Hung over a horizontal bar through `center` along the (yawed) x axis.
    OverBar {
        /// Bar centre, m.
        center: [f32; 3],
        /// Wrap radius (bar radius + half the thickness), m.
        radius: f32,
        /// Rotation about z, degrees.
        #[serde(default)]
        yaw_deg: f32,
    },
}

impl SceneFile {
    /// Parses TOML text.
    ///
    /// # Errors
    /// The TOML error (with line, column and the unknown or bad key) as text.
    pub fn parse(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string().trim_end().to_owned())
    }

    /// Builds the scene on top of its `base`.
    ///
    /// # Errors
    /// An unknown base or builtin name, or an invalid mesh or scene (message names the
    /// field).
    pub fn build(self) -> Result<NamedScene, String> {
        let base_name = self.base.as_deref().unwrap_or("napkin");
        let base = builtin_scene(base_name).ok_or_else(|| {
            format!(
                "base: unknown scene `{base_name}` (expected one of {})",
                BUILTIN_SCENES.join(", ")
            )
        })?;
        let mut name = base.name;
        let mut scene = base.scene;
        if let Some(c) = self.cloth {
            let mut spec = match c.builtin.as_deref() {
                None => scene.mesh.grid_spec().unwrap_or(ClothMesh::NAPKIN),
                Some("napkin") => ClothMesh::NAPKIN,
                Some("tablecloth") => ClothMesh::TABLECLOTH,
                Some(other) => {
                    return Err(format!(
                        "cloth.builtin: unknown cloth `{other}` (expected napkin or tablecloth)"
                    ));
                }
            };
            if let Some(b) = &c.builtin {
                name.clone_from(b);
            }
            spec.rows = c.rows.unwrap_or(spec.rows);
            spec.cols = c.cols.unwrap_or(spec.cols);
            let particles = u64::from(spec.rows) * u64::from(spec.cols);
            if particles > MAX_PARTICLES as u64 {
                return Err(format!(
                    "cloth: {} x {} = {particles} particles, over the limit of {MAX_PARTICLES}",
                    spec.rows, spec.cols
                ));
            }
            spec.width_m = c.width_m.unwrap_or(spec.width_m);
            spec.height_m = c.height_m.unwrap_or(spec.height_m);
            spec.mass_per_area_kg_m2 = c.mass_per_area_kg_m2.unwrap_or(spec.mass_per_area_kg_m2);
            scene.mesh = ClothMesh::grid(spec).map_err(|e| format!("cloth: {e}"))?;
        }
        if let Some(p) = self.params {
            p.validate().map_err(|e| format!("params: {e}"))?;
            scene.params = p;
        }
        if let Some(cs) = self.colliders {
            scene.colliders = cs.into_iter().map(ColliderSection::into_collider).collect();
        }
        if let Some(ps) = self.pins {
            scene.pins = ps
                .into_iter()
                .map(|p| Pin {
                    particle: p.particle,
                    target: p.target,
                    compliance: p.compliance,
                })
                .collect();
        }
        if let Some(p) = self.pose {
            scene.pose = match p {
                PoseSection::Flat { center, yaw_deg } => InitialPose::Flat {
                    center,
                    yaw_rad: yaw_deg.to_radians(),
                },
                PoseSection::OverBar {
                    center,
                    radius,
                    yaw_deg,
                } => InitialPose::OverBar {
                    center,
                    radius,
                    yaw_rad: yaw_deg.to_radians(),
                },
            };
        }
        if let Some(n) = self.name {
            name = n;
        }
        scene.validate().map_err(|e| e.to_string())?;
        // TOML has `nan` and `inf`: a non-finite pose would panic when placing the cloth.
        check_scene_size(&scene).map_err(|e| e.to_string())?;
        Ok(NamedScene { name, scene })
    }
}

impl ColliderSection {
    fn into_collider(self) -> Collider {
        let f = |s, d| Friction {
            static_coefficient: s,
            dynamic_coefficient: d,
        };
        match self {
            ColliderSection::Table {
                center,
                half_size,
                top_z,
                static_friction,
                dynamic_friction,
            } => Collider {
                friction: f(static_friction, dynamic_friction),
                ..Collider::table(center, half_size, top_z)
            },
            ColliderSection::Floor {
                height,
                static_friction,
                dynamic_friction,
            } => Collider {
                shape: Shape::HalfSpace { height },
                friction: f(static_friction, dynamic_friction),
            },
            ColliderSection::Bar {
                a,
                b,
                radius,
                static_friction,
                dynamic_friction,
            } => Collider {
                shape: Shape::Capsule { a, b, radius },
                friction: f(static_friction, dynamic_friction),
            },
        }
    }
}

// ---------------------------------------------------------------------------------------
// Episodes
// ---------------------------------------------------------------------------------------

/// Output format of [`run_episode`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum OutputFormat {
    /// XML format v1.
    #[default]
    Xml,
    /// MCAP (`dataset::McapWriter`).
    Mcap,
}

/// How an episode is run and recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeConfig {
    /// Recording rate, Hz (at most the solver's step rate). Default 10.
    pub rate_hz: f64,
    /// Episode length, s. `None`: the trace's length, or 5 s without a trace.
    pub duration_s: Option<f64>,
    /// Cloth name written to the header.
    pub cloth_name: String,
    /// Task metadata written to the header.
    pub task: TaskInfo,
    /// File format of [`run_episode`].
    pub format: OutputFormat,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            duration_s: None,
            cloth_name: "napkin".to_owned(),
            task: TaskInfo::default(),
            format: OutputFormat::Xml,
        }
    }
}

/// What an episode did.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// Recorded frames.
    pub frames: u64,
    /// Solver steps taken.
    pub sim_steps: u64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Largest edge strain over all steps.
    pub max_strain: f32,
    /// Largest edge strain after the last step.
    pub final_strain: f32,
    /// Solver steps during which some grasp point was held.
    pub grasped_steps: u64,
    /// Bytes written (0 for in-memory recordings).
    pub bytes: u64,
    /// Wall-clock time of the episode, s (not part of any output file).
    pub wall_time_s: f64,
}

/// The recording header of an episode on `scene`: cloth grid, size, topology, particle
/// radius (half the thickness), grasp points from the mesh, `cfg`'s rate and task.
pub fn episode_header(scene: &Scene, cfg: &EpisodeConfig) -> Header {
    let mesh = &scene.mesh;
    let n = mesh.particle_count() as u32;
    let (rows, cols, size) = match mesh.grid_spec() {
        Some(g) => (
            g.rows,
            g.cols,
            [f64::from(g.width_m), f64::from(g.height_m)],
        ),
        None => {
            let ext = |k: usize| {
                let it = mesh.positions().iter().map(|p| f64::from(p[k]));
                it.clone().fold(f64::MIN, f64::max) - it.fold(f64::MAX, f64::min)
            };
            (0, 0, [ext(0), ext(1)])
        }
    };
    let grasp_points = if mesh.grasp_points().len() == GRASP_POINTS {
        mesh.grasp_points()
            .iter()
            .map(|g| GraspPointDef {
                name: g.name.clone(),
                kind: if g.name.starts_with('c') {
                    GraspPointKind::Corner
                } else {
                    GraspPointKind::EdgeMid
                },
                particles: g.particles.clone(),
            })
            .collect()
    } else {
        Vec::new()
    };
    Header {
        schema_version: SCHEMA_VERSION,
        writer: writer_version(),
        cloth: ClothInfo {
            name: cfg.cloth_name.clone(),
            rows,
            cols,
            size_m: size,
            particle_count: n,
            particle_radius_m: 0.5 * f64::from(scene.params.contact.thickness),
            triangles: mesh.triangles().to_vec(),
        },
        up_axis: UpAxis::Z,
        length_unit: "m".to_owned(),
        time_unit: "s".to_owned(),
        sample_rate_hz: cfg.rate_hz,
        grasp_points,
        task: cfg.task.clone(),
    }
}

/// Runs the episode and writes it to `out` atomically (the file appears only when the
/// whole episode succeeded). `progress(done, total)` is called after every solver step.
///
/// # Errors
/// [`PipelineError::Diverged`] (no file is written), [`PipelineError::Sim`] for an invalid
/// scene, [`PipelineError::Config`] for bad options, [`PipelineError::Dataset`] if writing
/// fails.
pub fn run_episode(
    scene: &Scene,
    trace: Option<&Trace>,
    cfg: &EpisodeConfig,
    out: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<EpisodeSummary> {
    match cfg.format {
        OutputFormat::Xml => {
            let header = episode_header(scene, cfg);
            let mut w = XmlWriter::create(out, &header)?;
            let mut summary =
                simulate_episode(scene, trace, cfg, progress, &mut |f| Ok(w.write_frame(f)?))?;
            summary.bytes = w.finish()?.bytes;
            Ok(summary)
        }
        OutputFormat::Mcap => {
            let header = episode_header(scene, cfg);
            let mut w = McapWriter::create(out, &header)?;
            let mut summary =
                simulate_episode(scene, trace, cfg, progress, &mut |f| Ok(w.write_frame(f)?))?;
            summary.bytes = w.finish()?.bytes;
            Ok(summary)
        }
    }
}

/// Most particles a simulated cloth may have (a 1000 x 1000 grid).
pub const MAX_PARTICLES: usize = 1_000_000;
/// Longest episode, s (whether set explicitly or taken from a trace).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Most solver substeps in one episode (steps x substeps per step): 3600 s at 60 Hz with
/// 400 substeps, far beyond any shipped scene.
pub const MAX_SUBSTEPS_TOTAL: f64 = 1e8;

/// The size limits, checked before the solver is built: particles, a finite pose.
fn check_scene_size(scene: &Scene) -> Result<()> {
    let n = scene.mesh.particle_count();
    if n > MAX_PARTICLES {
        return Err(PipelineError::Config(format!(
            "the cloth has {n} particles, over the limit of {MAX_PARTICLES}"
        )));
    }
    let (center, rest) = match scene.pose {
        InitialPose::Flat { center, yaw_rad } => (center, [yaw_rad, 0.0]),
        InitialPose::OverBar {
            center,
            radius,
            yaw_rad,
        } => (center, [yaw_rad, radius]),
    };
    if center.iter().chain(&rest).any(|v| !v.is_finite()) {
        return Err(PipelineError::Config(format!(
            "the cloth's initial pose is not finite (center {center:?})"
        )));
    }
    Ok(())
}

/// The time limits, checked before the first step.
fn check_episode_length(duration: f64, step_s: f64, substeps: u32, from_trace: bool) -> Result<()> {
    if duration > MAX_DURATION_S {
        let what = if from_trace {
            "the trace lasts"
        } else {
            "duration"
        };
        return Err(PipelineError::Config(format!(
            "{what} {duration} s, over the limit of {MAX_DURATION_S} s"
        )));
    }
    let total = (duration / step_s).ceil() * f64::from(substeps.max(1));
    if total.is_nan() || total > MAX_SUBSTEPS_TOTAL {
        return Err(PipelineError::Config(format!(
            "{duration} s at dt = {step_s} s with {substeps} substeps needs {total:.3e} \
             substeps, over the limit of {MAX_SUBSTEPS_TOTAL:.0e}"
        )));
    }
    Ok(())
}

/// Runs the episode into memory.
///
/// # Errors
/// As [`run_episode`], without the IO ones.
pub fn record_episode(
    scene: &Scene,
    trace: Option<&Trace>,
    cfg: &EpisodeConfig,
) -> Result<(Recording, EpisodeSummary)> {
    let header = episode_header(scene, cfg);
    let mut frames = Vec::new();
    let summary = simulate_episode(scene, trace, cfg, &mut |_, _| {}, &mut |f| {
        frames.push(f.clone());
        Ok(())
    })?;
    Ok((Recording { header, frames }, summary))
}

/// The core loop: steps the solver and hands each recorded frame to `on_frame`.
///
/// Step `n` (1-based) ends at `n * dt`; its drive is the trace at that time. Frame `i` is
/// the state after the step nearest to `i / rate_hz` (frame 0 is the initial state), so
/// with the default 60 Hz solver and 10 Hz recording every 6th step is recorded. When
/// `1 / dt` is within 1e-3 of an integer the step time is taken as exactly its inverse,
/// so frame times are round numbers.
///
/// # Errors
/// As [`run_episode`]; errors of `on_frame` are passed through.
pub fn simulate_episode(
    scene: &Scene,
    trace: Option<&Trace>,
    cfg: &EpisodeConfig,
    progress: &mut dyn FnMut(u64, u64),
    on_frame: &mut dyn FnMut(&Frame) -> Result<()>,
) -> Result<EpisodeSummary> {
    let started = Instant::now();
    check_scene_size(scene)?;
    let mut solver = Solver::new(scene)?;
    let dt = f64::from(scene.params.dt);
    let step_hz = (1.0 / dt).round();
    let step_s = if (1.0 / dt - step_hz).abs() < 1e-3 {
        1.0 / step_hz
    } else {
        dt
    };
    let rate = cfg.rate_hz;
    if !(rate.is_finite() && rate > 0.0 && rate <= 1.0 / step_s + 1e-9) {
        return Err(PipelineError::Config(format!(
            "recording rate {rate} Hz must be positive and at most the solver's {} Hz",
            1.0 / step_s
        )));
    }
    let duration = match (cfg.duration_s, trace) {
        (Some(d), _) => d,
        (None, Some(t)) => t.duration_s(),
        (None, None) => 5.0,
    };
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(PipelineError::Config(format!(
            "duration {duration} s must be >= 0"
        )));
    }
    check_episode_length(
        duration,
        step_s,
        scene.params.substeps,
        cfg.duration_s.is_none() && trace.is_some(),
    )?;
    let total_steps = (duration / step_s - 1e-9).ceil().max(0.0) as u64;
    let frame_step = |i: u64| ((i as f64 / rate) / step_s).round() as u64;
    let hands_at = |t: f64| -> [HandSample; 2] {
        match trace {
            Some(tr) => tr.at(t),
            None => [HandSample::default(); 2],
        }
    };
    let defs = episode_header(scene, cfg).grasp_points;
    let mut state = scene.initial_state();
    let mut frame = Frame::default();
    let mut frames = 0u64;
    let mut summary = EpisodeSummary {
        frames: 0,
        sim_steps: 0,
        duration_s: total_steps as f64 * step_s,
        max_strain: 0.0,
        final_strain: 0.0,
        grasped_steps: 0,
        bytes: 0,
        wall_time_s: 0.0,
    };
    let mut emit = |frame: &mut Frame,
                    positions: &[[f32; 3]],
                    hands: &[HandSample; 2],
                    holders: [Option<Hand>; 8],
                    step: u64,
                    index: u64|
     -> Result<()> {
        frame.index = index as u32;
        frame.t_ns = seconds_to_ns(step as f64 * step_s);
        frame.positions.clear();
        frame.positions.extend_from_slice(positions);
        for (c, h) in frame.controllers.iter_mut().zip(hands) {
            *c = Controller {
                position: h.position,
                orientation: quat_normalize(h.orientation),
                trigger: h.trigger,
                grip: h.grip,
                trackpad: h.trackpad,
                trackpad_axis: [0.0; 2],
                tracked: h.tracked,
            };
        }
        frame.grasp_points = [GraspPointState::default(); GRASP_POINTS];
        frame.update_grasp_positions(&defs);
        for (g, holder) in frame.grasp_points.iter_mut().zip(holders) {
            if let Some(hand) = holder {
                g.holder = match hand {
                    Hand::Left => Holder::Left,
                    Hand::Right => Holder::Right,
                };
                g.orientation = frame.controllers[hand.index()].orientation;
            }
        }
        on_frame(frame)
    };
    emit(
        &mut frame,
        state.positions(),
        &hands_at(0.0),
        [None; 8],
        0,
        0,
    )?;
    frames += 1;
    let mut next_frame = frame_step(1);
    let mut drive = Drive::idle();
    for n in 1..=total_steps {
        let hands = hands_at(n as f64 * step_s);
        for (c, h) in drive.controllers.iter_mut().zip(&hands) {
            c.position = h.position;
            c.orientation = h.orientation;
            c.trigger = h.trigger;
            c.mode = match h.mode {
                PinchMode::Point => GraspMode::Point,
                PinchMode::Line => GraspMode::Line,
            };
        }
        let report = solver.step(&mut state, &drive);
        if let Some(particle) = report.first_non_finite {
            return Err(PipelineError::Diverged {
                step: report.step,
                particle,
            });
        }
        summary.max_strain = summary.max_strain.max(report.max_strain);
        summary.final_strain = report.max_strain;
        summary.grasped_steps += u64::from(report.grasp.any_held());
        if n == next_frame {
            emit(
                &mut frame,
                state.positions(),
                &hands,
                report.grasp.holders,
                n,
                frames,
            )?;
            frames += 1;
            next_frame = frame_step(frames);
        }
        progress(n, total_steps);
    }
    summary.frames = frames;
    summary.sim_steps = total_steps;
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(summary)
}

/// Text summary of an episode (for the CLI).
pub fn render_summary(out: &Path, s: &EpisodeSummary) -> String {
    let rtf = if s.wall_time_s > 0.0 {
        s.duration_s / s.wall_time_s
    } else {
        f64::INFINITY
    };
    format!(
        "wrote {}: {} frames, {} bytes\n  simulated {:.2} s in {} steps, {:.2} s wall ({:.0}x real time)\n  max strain {:.2} % (final {:.2} %), grasping during {} steps\n",
        out.display(),
        s.frames,
        s.bytes,
        s.duration_s,
        s.sim_steps,
        s.wall_time_s,
        rtf,
        100.0 * s.max_strain,
        100.0 * s.final_strain,
        s.grasped_steps,
    )
}

// ---------------------------------------------------------------------------------------
// Scripted traces (domain notes §7.5)
// ---------------------------------------------------------------------------------------

/// Internal sampling rate of the scripted traces, Hz (§7.5: 100-200 Hz).
const SCRIPT_HZ: f64 = 120.0;
/// Fraction of the way to the mirror image that a folded corner travels (lands just
/// short of it, so the flap does not overhang the fold line).
const FOLD_REACH: f32 = 0.92;

/// One scripted move: to `to` over `dur` seconds (minimum jerk), lifted by
/// `arc * sin(pi s)` (a half ellipse), while the trigger ramps linearly to `trigger`.
#[derive(Debug, Clone, Copy)]
struct Move {
    dur: f64,
    to: [f32; 3],
    arc: f32,
    trigger: f32,
}

/// A hand's script from `start` with the trigger open.
#[derive(Debug, Clone)]
struct Script {
    start: [f32; 3],
    orientation: [f32; 4],
    moves: Vec<Move>,
}

impl Script {
    fn duration(&self) -> f64 {
        self.moves.iter().map(|m| m.dur).sum()
    }

    fn at(&self, t: f64) -> ([f32; 3], f32) {
        let (mut from, mut trig, mut t0) = (self.start, 0.0f32, 0.0);
        for m in &self.moves {
            if t <= t0 + m.dur {
                let u = ((t - t0) / m.dur).clamp(0.0, 1.0);
                let s = (u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)) as f32;
                let mut p: [f32; 3] = std::array::from_fn(|k| lerp(from[k], m.to[k], s));
                p[2] += m.arc * (std::f32::consts::PI * s).sin();
                return (p, lerp(trig, m.trigger, u as f32));
            }
            t0 += m.dur;
            from = m.to;
            trig = m.trigger;
        }
        (from, trig)
    }
}

/// A fold of one grasped point: hold at rest, approach, descend, close, carry along a
/// half ellipse to `target`, dwell, open, retract and return to rest.
fn fold_script(rest: [f32; 3], p: [f32; 3], target: [f32; 3], apex: f32) -> Script {
    let above = |q: [f32; 3], dz: f32| [q[0], q[1], q[2] + dz];
    let dist = (target[0] - p[0]).hypot(target[1] - p[1]);
    // Yaw from the rest point toward the grasp point, pitched 40° down (§7.5: 30-50°).
    let yaw = (p[1] - rest[1]).atan2(p[0] - rest[0]);
    let pitch = 40f32.to_radians();
    let (sy, cy) = (0.5 * yaw).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    // q = q_yaw(z) * q_pitch(y)
    let orientation = [-sy * sp, cy * sp, sy * cp, cy * cp];
    let mv = |dur: f64, to: [f32; 3], arc: f32, trigger: f32| Move {
        dur,
        to,
        arc,
        trigger,
    };
    let (hold, lift) = (0.01, 0.015);
    Script {
        start: rest,
        orientation,
        moves: vec![
            mv(0.4, rest, 0.0, 0.0),            // rest
            mv(0.8, above(p, 0.05), 0.0, 0.0),  // approach
            mv(0.4, above(p, hold), 0.0, 0.0),  // descend
            mv(0.15, above(p, hold), 0.0, 1.0), // grasp
            mv(
                0.8 + 1.2 * f64::from(dist) / 0.5,
                above(target, lift),
                apex,
                1.0,
            ), // lift + transport
            mv(0.3, above(target, lift), 0.0, 1.0), // place
            mv(0.1, above(target, lift), 0.0, 0.0), // release
            mv(0.65, above(target, 0.10), 0.0, 0.0), // retract
            mv(0.8, rest, 0.0, 0.0),            // back to rest
        ],
    }
}

/// Samples scripts (`None`: that hand idles, tracked, at its `idle` rest point) at
/// [`SCRIPT_HZ`] and appends `settle_s` seconds at the end.
fn script_trace(scripts: [Option<Script>; 2], idle: [[f32; 3]; 2], settle_s: f64) -> Trace {
    let end = scripts
        .iter()
        .flatten()
        .map(Script::duration)
        .fold(0.0, f64::max)
        + settle_s;
    let n = (end * SCRIPT_HZ).ceil() as u64;
    let samples = (0..=n)
        .map(|k| {
            let t = k as f64 / SCRIPT_HZ;
            let hands = std::array::from_fn(|h| {
                let (position, trigger, orientation) = match &scripts[h] {
                    Some(s) => {
                        let (p, tr) = s.at(t);
                        (p, tr, s.orientation)
                    }
                    None => (idle[h], 0.0, [0.0, 0.0, 0.0, 1.0]),
                };
                HandSample {
                    position,
                    orientation,
                    trigger,
                    tracked: true,
                    ..HandSample::default()
                }
            });
            TraceSample {
                t_ns: seconds_to_ns(t),
                hands,
            }
        })
        .collect();
    Trace::new(samples).expect("scripted samples are finite and increasing")
}

/// Where the scene's cloth starts: grasp point positions (mean of their particles) and
/// the cloth centre.
struct Layout {
    points: Vec<[f32; 3]>,
    center: [f32; 3],
}

fn layout(scene: &Scene) -> Layout {
    let st = scene.initial_state();
    let x = st.positions();
    let mean = |ids: &mut dyn Iterator<Item = usize>| {
        let (mut s, mut n) = ([0.0f32; 3], 0.0f32);
        for i in ids {
            for k in 0..3 {
                s[k] += x[i][k];
            }
            n += 1.0;
        }
        s.map(|v| v / n.max(1.0))
    };
    let mut points: Vec<[f32; 3]> = scene
        .mesh
        .grasp_points()
        .iter()
        .map(|g| mean(&mut g.particles.iter().map(|&p| p as usize)))
        .collect();
    if points.len() < GRASP_POINTS {
        // Not a grid: fall back to the extreme particles so scripts stay well defined.
        points.resize(GRASP_POINTS, x[0]);
    }
    let center = mean(&mut (0..x.len()));
    Layout { points, center }
}

/// `p` mirrored across the line through `a` and `b` (in the xy plane; z kept).
fn mirror(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> ([f32; 3], f32) {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = d[0].hypot(d[1]).max(1e-9);
    let d = [d[0] / len, d[1] / len];
    let ap = [p[0] - a[0], p[1] - a[1]];
    let along = ap[0] * d[0] + ap[1] * d[1];
    let foot = [a[0] + along * d[0], a[1] + along * d[1]];
    let off = [p[0] - foot[0], p[1] - foot[1]];
    (
        [foot[0] - off[0], foot[1] - off[1], p[2]],
        off[0].hypot(off[1]),
    )
}

/// Rest point of a hand working on grasp point `p`: 0.15 m beyond it (away from the cloth
/// centre) and 0.30 m above the table (§7.5).
fn rest_near(p: [f32; 3], center: [f32; 3]) -> [f32; 3] {
    let d = [p[0] - center[0], p[1] - center[1]];
    let len = d[0].hypot(d[1]).max(1e-9);
    [p[0] + 0.15 * d[0] / len, p[1] + 0.15 * d[1] / len, 0.30]
}

fn fold_target(p: [f32; 3], mirrored: [f32; 3], thickness: f32) -> [f32; 3] {
    [
        lerp(p[0], mirrored[0], FOLD_REACH),
        lerp(p[1], mirrored[1], FOLD_REACH),
        p[2] + thickness,
    ]
}

/// A one-hand corner fold (grasp code `PP_c`, FL -> FO_1C) on `scene`'s cloth as placed
/// by its initial pose: the left controller approaches corner c0 with a minimum-jerk
/// move, closes, carries the corner on a half ellipse over the fold line joining the two
/// adjacent edge midpoints (m01, m30) to just short of its mirror image (the cloth centre
/// for a square cloth), places it one thickness up, releases, retracts, and the trace
/// ends with more than 1.5 s of settling. The right controller idles beside the cloth.
pub fn corner_fold_trace(scene: &Scene) -> Trace {
    let l = layout(scene);
    let t = scene.params.contact.thickness;
    let p = l.points[0];
    let (mirrored, dist) = mirror(p, l.points[4], l.points[7]);
    let target = fold_target(p, mirrored, t);
    let apex = (0.6 * dist).max(0.05);
    let left = fold_script(rest_near(p, l.center), p, target, apex);
    let idle_right = rest_near(l.points[1], l.center);
    script_trace([Some(left), None], [[0.0; 3], idle_right], 2.0)
}

/// A two-hand half fold (grasp code `PP_cc`, FL -> FO_H): the left controller takes c0
/// and the right c1 (the two corners of edge m01) and both carry them on parallel arcs
/// onto the opposite edge (c3, c2), folding about the line through m12 and m30; then
/// release, retract and settle for 2 s.
pub fn half_fold_trace(scene: &Scene) -> Trace {
    let l = layout(scene);
    let t = scene.params.contact.thickness;
    let (a, b) = (l.points[5], l.points[7]);
    let script = |p: [f32; 3]| {
        let (m, dist) = mirror(p, a, b);
        fold_script(
            rest_near(p, l.center),
            p,
            fold_target(p, m, t),
            (0.6 * dist).max(0.05),
        )
    };
    let left = script(l.points[0]);
    let right = script(l.points[1]);
    script_trace([Some(left), Some(right)], [[0.0; 3]; 2], 2.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/scenes.md lists every key with its default: the listing must parse, and
    /// its `[params]` must be exactly the solver's defaults.
    #[test]
    fn the_documented_scene_listing_parses_and_shows_the_defaults() {
        let doc = include_str!("../docs/scenes.md");
        let start = doc.find("```toml\n").expect("a toml listing") + "```toml\n".len();
        let len = doc[start..].find("```").expect("listing end");
        let file = SceneFile::parse(&doc[start..start + len]).expect("the listing parses");
        assert_eq!(file.params.as_ref(), Some(&SimParams::default()));
        let named = file.build().expect("the listing builds a scene");
        assert_eq!(named.name, "square-60cm");
    }

    fn hand(x: f32) -> HandSample {
        HandSample {
            position: [x, 0.0, 0.3],
            tracked: true,
            ..HandSample::default()
        }
    }

    #[test]
    fn interpolates_positions_triggers_and_rotations() {
        let mut a = TraceSample {
            t_ns: 0,
            hands: [hand(0.0), hand(1.0)],
        };
        a.hands[0].trigger = 0.0;
        let mut b = TraceSample {
            t_ns: 1_000_000_000,
            hands: [hand(1.0), hand(1.0)],
        };
        b.hands[0].trigger = 1.0;
        let h = std::f32::consts::FRAC_1_SQRT_2;
        b.hands[0].orientation = [0.0, 0.0, h, h]; // 90° about z
        let tr = Trace::new(vec![a, b]).expect("valid");
        let m = tr.at(0.5);
        assert!((m[0].position[0] - 0.5).abs() < 1e-6);
        assert!((m[0].trigger - 0.5).abs() < 1e-6);
        // Halfway is 45° about z.
        let q = m[0].orientation;
        assert!(
            (q[2] - (std::f32::consts::PI / 8.0).sin()).abs() < 1e-5,
            "{q:?}"
        );
        assert!(
            (q[3] - (std::f32::consts::PI / 8.0).cos()).abs() < 1e-5,
            "{q:?}"
        );
        // Clamped outside the trace.
        assert_eq!(tr.at(-1.0)[0].position, [0.0, 0.0, 0.3]);
        assert_eq!(tr.at(9.0)[0].position, [1.0, 0.0, 0.3]);
    }

    #[test]
    fn write_then_parse_is_identity() {
        let scene = Scene::napkin();
        let tr = corner_fold_trace(&scene);
        let mut buf = Vec::new();
        tr.write(&mut buf).expect("write");
        let back = Trace::parse(&buf[..]).expect("parse");
        assert_eq!(back, tr);
    }

    #[test]
    fn parse_errors_name_line_and_field() {
        let cases: [(&str, usize, &str); 7] = [
            ("{\"t\": 0, \"left\": {\"pos\": [0,0]}}", 1, "left.pos"),
            (
                "{\"t\": 0}\n{\"t\": 1, \"right\": {\"pos\": [0,0,0], \"trigger\": 2}}",
                2,
                "right.trigger",
            ),
            ("{\"t\": 0, \"lft\": {}}", 1, "lft: unknown field"),
            (
                "{\"t\": 0, \"left\": {\"pos\": [0,0,0], \"spin\": 1}}",
                1,
                "left.spin",
            ),
            (
                "\n\n{\"t\": 0, \"left\": {\"pos\": [0,0,0], \"mode\": \"fist\"}}",
                3,
                "left.mode",
            ),
            ("{\"t\": \"soon\"}", 1, "t: expected"),
            ("{\"t\": 0,", 1, "invalid JSON"),
        ];
        for (text, line, needle) in cases {
            let e = Trace::parse(text.as_bytes()).expect_err(text);
            match &e {
                TraceError::Parse { line: l, msg } => {
                    assert_eq!(*l, line, "{text}: {msg}");
                    assert!(msg.contains(needle), "{text}: {msg}");
                }
                other => panic!("{text}: {other}"),
            }
        }
        let e = Trace::parse("{\"t\": 1}\n{\"t\": 1}".as_bytes()).expect_err("repeat");
        assert!(matches!(
            e,
            TraceError::NonMonotonicTime {
                line: 2,
                index: 1,
                ..
            }
        ));
        assert!(matches!(Trace::parse(&b"\n"[..]), Err(TraceError::Empty)));
    }

    /// Issue 11 items 11/12: a duplicate key, a time too large for nanoseconds (blamed on
    /// its own line, not the next), and a leading BOM.
    #[test]
    fn duplicate_keys_huge_times_and_a_bom() {
        let line = |t: &str| format!("{{\"t\": {t}, \"left\": {{\"pos\": [0, 0, 0.3]}}}}\n");
        let dup = "{\"t\": 0, \"t\": 5, \"left\": {\"pos\": [0, 0, 0.3]}}\n";
        let e = Trace::parse(format!("{}{dup}", line("0")).as_bytes()).expect_err("dup");
        assert!(
            matches!(&e, TraceError::Parse { line: 2, msg } if msg.contains("duplicate key `t`")),
            "{e}"
        );
        let nested = "{\"t\": 0, \"left\": {\"pos\": [0, 0, 0.3], \"pos\": [1, 1, 1]}}";
        assert!(Trace::parse(nested.as_bytes()).is_err());
        let text = format!("{}{}{}", line("0"), line("1e12"), line("2e12"));
        let e = Trace::parse(text.as_bytes()).expect_err("too large");
        assert!(
            matches!(&e, TraceError::Parse { line: 2, msg } if msg.contains("too large")),
            "{e}"
        );
        let bom = format!("\u{feff}{}{}", line("0"), line("0.5"));
        let tr = Trace::parse(bom.as_bytes()).expect("a BOM is accepted");
        assert_eq!(tr.samples().len(), 2);
    }

    #[test]
    fn scene_file_with_a_nan_pose_is_an_error() {
        let f =
            SceneFile::parse("[pose]\nkind = \"flat\"\ncenter = [nan, 0.0, 0.0]\nyaw_deg = 0.0\n");
        match f {
            Ok(f) => {
                let e = f.build().expect_err("nan pose");
                assert!(e.contains("pose"), "{e}");
            }
            Err(e) => panic!("the pose section should parse: {e}"),
        }
    }

    #[test]
    fn scene_file_unknown_key_is_named() {
        let e = SceneFile::parse("[params]\nsubsteps = 8\nwobble = 1\n").expect_err("unknown");
        assert!(e.contains("wobble"), "{e}");
        let e =
            SceneFile::parse("[[colliders]]\ntype = \"table\"\nhalf_size = [1, 1]\nheight = 2\n")
                .expect_err("unknown");
        assert!(e.contains("height"), "{e}");
        let e = SceneFile::parse("colour = \"red\"\n").expect_err("unknown");
        assert!(e.contains("colour"), "{e}");
    }

    #[test]
    fn scene_file_overrides_the_base() {
        let f = SceneFile::parse(
            "name = \"big\"\n[cloth]\nrows = 30\ncols = 31\n[params]\nsubsteps = 8\n[params.contact]\nself_collision = false\n[pose]\nkind = \"flat\"\ncenter = [0.1, 0, 0.0015]\nyaw_deg = 90\n",
        )
        .expect("parses");
        let s = f.build().expect("builds");
        assert_eq!(s.name, "big");
        assert_eq!(s.scene.mesh.particle_count(), 930);
        assert_eq!(s.scene.params.substeps, 8);
        assert!(!s.scene.params.contact.self_collision);
        assert_eq!(s.scene.colliders, Scene::napkin().colliders);
        match s.scene.pose {
            InitialPose::Flat { yaw_rad, .. } => {
                assert!((yaw_rad - std::f32::consts::FRAC_PI_2).abs() < 1e-6)
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn frames_follow_the_recording_rate() {
        let scene = Scene::drop();
        let cfg = EpisodeConfig {
            duration_s: Some(0.5),
            ..EpisodeConfig::default()
        };
        let (rec, s) = record_episode(&scene, None, &cfg).expect("runs");
        assert_eq!(s.sim_steps, 30);
        assert_eq!(rec.frames.len(), 6);
        let t: Vec<u64> = rec.frames.iter().map(|f| f.t_ns).collect();
        assert_eq!(
            t,
            [
                0,
                100_000_000,
                200_000_000,
                300_000_000,
                400_000_000,
                500_000_000
            ]
        );
        assert!(rec.frames.iter().all(|f| !f.controllers[0].tracked));
        // The cloth falls.
        assert!(rec.frames[5].positions[0][2] < rec.frames[0].positions[0][2] - 0.05);
    }
}
