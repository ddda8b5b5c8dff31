//! One streaming pass over a recording: every frame is validated, and the file is
//! summarised without keeping frames in memory.

use std::path::Path;

use dataset::{
    DatasetError, FrameSource, GRASP_POINT_NAMES, Holder, Interval, ReadOptions, Segmenter,
};
use serde::Serialize;

/// A summary of one recording.
#[derive(Debug, Clone, Serialize)]
pub struct RecordingInfo {
    /// The file.
    pub path: String,
    /// `xml` or `mcap`.
    pub format: String,
    /// File size, bytes.
    pub bytes: u64,
    /// Frames read.
    pub frames: u64,
    /// Time of the last frame minus time of the first, seconds.
    pub duration_s: f64,
    /// Particles per frame.
    pub particles: u32,
    /// Grid shape `[rows, cols]` (`[0, 0]` when not a grid).
    pub grid: [u32; 2],
    /// Physical size `[width, height]`, metres.
    pub size_m: [f64; 2],
    /// Nominal frame rate, Hz.
    pub sample_rate_hz: f64,
    /// Task sequence code.
    pub sequence: String,
    /// Intended path of states.
    pub path_labels: Vec<String>,
    /// Grasp intervals (one per manipulation).
    pub grasp_intervals: Vec<GraspSpan>,
    /// Number of released intervals.
    pub released_intervals: usize,
    /// What the reader had to assume (positional mode).
    pub notes: Vec<String>,
    /// The recording identity of what was read (`dataset::RecordingId`'s 64 hex
    /// digits), when every frame was valid; equal for copies in any format.
    pub identity: Option<String>,
}

/// One grasp interval as shown by `info`.
#[derive(Debug, Clone, Serialize)]
pub struct GraspSpan {
    /// First frame.
    pub start_frame: u32,
    /// Last frame (inclusive).
    pub end_frame: u32,
    /// Start time, seconds.
    pub start_s: f64,
    /// End time, seconds.
    pub end_s: f64,
    /// `name:holder` of every held grasp point, e.g. `c0:right`.
    pub points: Vec<String>,
}

impl From<&Interval> for GraspSpan {
    fn from(i: &Interval) -> Self {
        GraspSpan {
            start_frame: i.start_frame,
            end_frame: i.end_frame,
            start_s: i.start_ns as f64 * 1e-9,
            end_s: i.end_ns as f64 * 1e-9,
            points: i
                .holders
                .iter()
                .enumerate()
                .filter(|(_, h)| **h != Holder::None)
                .map(|(g, h)| format!("{}:{}", GRASP_POINT_NAMES[g], h.as_str()))
                .collect(),
        }
    }
}

/// The outcome of inspecting one file: a summary when the header could be read, and
/// every problem found (empty for a valid file).
#[derive(Debug)]
pub struct Inspection {
    /// The summary (absent when the file could not be opened or has no valid header).
    pub info: Option<RecordingInfo>,
    /// Every problem, in file order, each naming file, line:column and frame.
    pub problems: Vec<DatasetError>,
    /// Problems beyond `max_problems` that were counted but not kept.
    pub more_problems: usize,
    /// The identity of the frames read, when the file is valid.
    pub identity: Option<dataset::RecordingId>,
}

impl Inspection {
    /// True when no problem was found.
    pub fn is_valid(&self) -> bool {
        self.problems.is_empty()
    }
}

/// Reads the whole recording at `path`, validating every frame.
///
/// Reading continues after a frame with invalid content, so one call lists every such
/// frame (up to `max_problems`); malformed XML ends the pass at its error.
/// `on_progress` receives the bytes read so far every few frames.
pub fn inspect(
    path: &Path,
    opts: &ReadOptions,
    max_problems: usize,
    mut on_progress: impl FnMut(u64),
) -> Inspection {
    let mut problems = Vec::new();
    let mut more_problems = 0;
    let mut src: Box<dyn FrameSource> = match dataset::open(path, opts) {
        Ok(s) => s,
        Err(e) => {
            return Inspection {
                info: None,
                problems: vec![e],
                more_problems: 0,
                identity: None,
            };
        }
    };
    let mut seg = Segmenter::new();
    let (mut frames, mut first_ns, mut last_ns) = (0u64, None, 0u64);
    let mut hasher = dataset::IdentityHasher::new(src.header());
    while let Some(item) = src.next() {
        match item {
            Ok(f) => {
                hasher.update(&f);
                seg.push(&f);
                frames += 1;
                first_ns.get_or_insert(f.t_ns);
                last_ns = f.t_ns;
            }
            Err(e) => {
                if problems.len() < max_problems {
                    problems.push(e);
                } else {
                    more_problems += 1;
                }
            }
        }
        if frames % 64 == 0 {
            on_progress(src.bytes_read());
        }
    }
    on_progress(src.bytes_read());
    // A stored identity that the frames do not match (a file edited after writing)
    // would make directory jobs skip a copy that differs.
    let identity = problems.is_empty().then(|| hasher.identity());
    if let Some(computed) = identity
        && let Ok(Some(stored)) = dataset::stored_identity(path)
        && stored != computed
    {
        problems.push(DatasetError::IdentityMismatch {
            file: path.display().to_string().into(),
            stored,
            computed,
        });
    }
    let identity = identity.filter(|_| problems.is_empty());
    let h = src.header();
    let info = RecordingInfo {
        path: path.display().to_string(),
        format: dataset::Format::from_path(path)
            .map(|f| format!("{f:?}").to_lowercase())
            .unwrap_or_default(),
        bytes: std::fs::metadata(path).map(|m| m.len()).unwrap_or(0),
        frames,
        duration_s: (last_ns.saturating_sub(first_ns.unwrap_or(0))) as f64 * 1e-9,
        particles: h.cloth.particle_count,
        grid: [h.cloth.rows, h.cloth.cols],
        size_m: h.cloth.size_m,
        sample_rate_hz: h.sample_rate_hz,
        sequence: h.task.sequence.clone(),
        path_labels: h.task.path.clone(),
        grasp_intervals: seg.grasp_intervals().iter().map(GraspSpan::from).collect(),
        released_intervals: seg.released_intervals().len(),
        notes: src.notes(),
        identity: identity.map(|i| i.digest_hex()),
    };
    Inspection {
        info: Some(info),
        problems,
        more_problems,
        identity,
    }
}
