//! Live input recorded into a trace file (`clothtool record`): [`record_trace`] runs a
//! [`vr_io::live::Recorder`] on any [`LiveInput`] and writes what it recorded atomically,
//! also when the recording is stopped early (Ctrl-C raises the stop flag).
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use vr_io::live::{Pacing, RecordOptions, ScriptedInput};
//!
//! let dir = tempfile::tempdir()?;
//! let out = dir.path().join("t.jsonl");
//! let script = vr_io::Trace::parse(&b"{\"t\":0,\"left\":{\"pos\":[0,0,0.2]}}\n{\"t\":0.1,\"left\":{\"pos\":[0.1,0,0.2]}}\n"[..])?;
//! let opts = RecordOptions { pacing: Pacing::Unpaced, ..RecordOptions::default() };
//! let done = clothtool::record::record_trace(&mut ScriptedInput::new(script), opts, &AtomicBool::new(false), &out)?;
//! assert_eq!(done.samples, 2);
//! assert_eq!(vr_io::Trace::parse(std::fs::File::open(&out).map(std::io::BufReader::new)?)?.samples().len(), 2);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use vr_io::TraceFormat;
use vr_io::live::{LiveError, LiveInput, RecordOptions, Recorder, StopReason};

/// Errors of [`record_trace`].
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// The input or the recorder options failed.
    #[error(transparent)]
    Live(#[from] LiveError),
    /// No sample came in, so there is no trace to write (nothing was written).
    #[error("no sample was recorded ({polls} polls), nothing written to {}", path.display())]
    Empty {
        /// The output that was not written.
        path: PathBuf,
        /// Polls made.
        polls: u64,
    },
    /// Creating, writing or renaming the output failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The output.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
}

/// What [`record_trace`] wrote.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordSummary {
    /// Samples written.
    pub samples: usize,
    /// From the first to the last sample, s.
    pub duration_s: f64,
    /// Why the recording stopped.
    pub stop: StopReason,
    /// Polls made (samples plus dropped repeats plus the final poll of an ended input).
    pub polls: u64,
    /// Polls that repeated the previous sample's time (dropped).
    pub repeated: u64,
    /// Polls more than one period late.
    pub late: u64,
    /// Hand readings that had to be made valid (non-finite pose, trigger out of range).
    pub unsanitary: u64,
}

/// Records `input` with `opts` until the duration, `stop` or the end of the input, and
/// writes the trace to `out` (CSV for `.csv`, JSON Lines otherwise) atomically: the file
/// appears complete or not at all, and an existing file is replaced only then.
///
/// The output's temporary file is created before the first poll, so a directory that
/// cannot be written is reported before anyone starts a demonstration.
///
/// # Errors
/// [`RecordError::Live`] for bad options or a failing input (nothing is written),
/// [`RecordError::Empty`] without samples, [`RecordError::Io`] if writing fails.
pub fn record_trace(
    input: &mut dyn LiveInput,
    opts: RecordOptions,
    stop: &AtomicBool,
    out: &Path,
) -> Result<RecordSummary, RecordError> {
    let io = |source| RecordError::Io {
        path: out.to_path_buf(),
        source,
    };
    let recorder = Recorder::new(opts)?;
    let mut file = dataset::AtomicFile::create(out).map_err(io)?;
    let recorded = recorder.run(input, stop)?;
    let Some(trace) = recorded.trace else {
        return Err(RecordError::Empty {
            path: out.to_path_buf(),
            polls: recorded.polls,
        });
    };
    TraceFormat::from_path(out)
        .write(&trace, &mut file)
        .map_err(|e| match e {
            vr_io::TraceError::Io(source) => io(source),
            other => io(std::io::Error::other(other.to_string())),
        })?;
    file.flush().map_err(io)?;
    file.commit().map_err(io)?;
    Ok(RecordSummary {
        samples: trace.samples().len(),
        duration_s: trace.duration_s(),
        stop: recorded.stop,
        polls: recorded.polls,
        repeated: recorded.repeated,
        late: recorded.late,
        unsanitary: recorded.unsanitary,
    })
}
