//! VR controller traces for clothtool: the [`Trace`] of two controllers (poses, analog
//! triggers, buttons, pinch mode), its interpolation to any time ([`Trace::at`]: lerp
//! and slerp), its two file formats (JSON Lines and CSV, `docs/format-trace.md`), trigger
//! to grasp events with hysteresis ([`grasp_events`]), pose maths on `nalgebra`
//! ([`pose`]: slerp, rigid transforms, the VR-to-table [`pose::Calibration`]), and the
//! scripted human-like demonstrations ([`script`]) built from plain cloth data, and live
//! input ([`live`]: the backend-neutral [`live::LiveInput`] and the [`live::Recorder`] that
//! polls it into a trace; the SteamVR backend `OpenVrInput` with the `openvr` feature).
//!
//! This is a leaf crate: it depends on no other clothtool crate and parses `impl BufRead`.
//! Times are `u64` nanoseconds from the file's clock; scalars are `f32` (metres).
//!
//! ```
//! use vr_io::{Trace, TraceFormat};
//!
//! let text = "t,left_x,left_y,left_z,left_trigger\n0,0,0,0.3,0\n1,0.2,0,0.3,1\n";
//! let trace = TraceFormat::Csv.read(text.as_bytes())?;
//! let [left, _right] = trace.at(0.5);
//! assert!((left.position[0] - 0.1).abs() < 1e-6 && (left.trigger - 0.5).abs() < 1e-6);
//!
//! let mut jsonl = Vec::new();
//! TraceFormat::JsonLines.write(&trace, &mut jsonl)?;
//! assert_eq!(Trace::parse(&jsonl[..])?, trace);
//! # Ok::<(), vr_io::TraceError>(())
//! ```

mod csv;
mod error;
mod events;
mod jsonl;
pub mod live;
#[cfg(feature = "openvr")]
mod openvr_input;
pub mod pose;
pub mod script;
mod trace;

use std::io::{BufRead, Write};
use std::path::Path;

pub use crate::csv::{HAND_COLUMNS, columns as csv_columns};
pub use error::{Result, TraceError};
pub use events::{GraspEvent, GraspEventKind, GraspEventOptions, TriggerState, grasp_events};
#[cfg(feature = "openvr")]
pub use openvr_input::OpenVrInput;
pub use script::ClothPlacement;
pub use trace::{
    HANDS, HandSample, MAX_TRACE_TIME_S, PinchMode, Trace, TraceSample, interpolate, lerp,
    seconds_to_ns,
};

/// The on-disk trace formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TraceFormat {
    /// JSON Lines, one sample object per line (`.jsonl`, `.ndjson`, `.json`).
    #[default]
    JsonLines,
    /// CSV with a header row, one row per sample (`.csv`).
    Csv,
}

impl TraceFormat {
    /// The format named by a path's extension: `.csv` is CSV, anything else JSON Lines
    /// (the format traces had before CSV existed).
    pub fn from_path(path: &Path) -> Self {
        match path.extension().and_then(|e| e.to_str()) {
            Some(e) if e.eq_ignore_ascii_case("csv") => TraceFormat::Csv,
            _ => TraceFormat::JsonLines,
        }
    }

    /// The format's name (`jsonl`, `csv`).
    pub fn as_str(self) -> &'static str {
        match self {
            TraceFormat::JsonLines => "jsonl",
            TraceFormat::Csv => "csv",
        }
    }

    /// Parses a trace in this format.
    ///
    /// # Errors
    /// As [`Trace::parse`] or [`Trace::parse_csv`].
    pub fn read(self, reader: impl BufRead) -> Result<Trace> {
        match self {
            TraceFormat::JsonLines => Trace::parse(reader),
            TraceFormat::Csv => Trace::parse_csv(reader),
        }
    }

    /// Writes a trace in this format.
    ///
    /// # Errors
    /// If the writer fails.
    pub fn write(self, trace: &Trace, out: impl Write) -> Result<()> {
        match self {
            TraceFormat::JsonLines => trace.write(out),
            TraceFormat::Csv => trace.write_csv(out),
        }
    }
}
