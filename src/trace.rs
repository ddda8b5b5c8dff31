//! Traces from recordings: the controllers of any recording back into a
//! [`vr_io::Trace`], so every recorded demonstration can be simulated again
//! (`clothtool trace extract`).
//!
//! Each frame becomes one sample at the frame's time: both controllers' position,
//! orientation, trigger, buttons and tracking flag. Recordings do not store the pinch
//! mode, so it is an option ([`ExtractOptions::modes`], point by default). A y-up
//! recording's poses are converted to the table frame (z up) with
//! [`vr_io::pose::TrackingUp::UnityY`].
//!
//! Simulating the extracted trace on the recording's scene gives the recording's frames
//! again when the recording holds every solver step (`simulate --rate` equal to the
//! solver's rate, 60 Hz by default); at a lower rate the trace is the recorded
//! controllers interpolated between frames, a close but not identical demonstration.
//!
//! ```
//! use clothtool::episode::{EpisodeConfig, corner_fold_trace, load_scene, record_episode};
//! use clothtool::trace::{ExtractOptions, trace_from_frames};
//!
//! let scene = load_scene("napkin")?.scene;
//! let cfg = EpisodeConfig { rate_hz: 60.0, ..EpisodeConfig::default() };
//! let (rec, _) = record_episode(&scene, Some(&corner_fold_trace(&scene)), &cfg)?;
//! let trace = trace_from_frames(&rec.header, rec.frames.iter().cloned().map(Ok), &ExtractOptions::default())?;
//! let (again, _) = record_episode(&scene, Some(&trace), &cfg)?;
//! assert_eq!(again.frames, rec.frames);
//! # Ok::<(), clothtool::episode::PipelineError>(())
//! ```

use std::path::Path;

use dataset::{Controller, Frame, Header, ReadOptions, UpAxis};
use vr_io::pose::{Calibration, TrackingUp};
use vr_io::{HandSample, PinchMode, Trace, TraceSample};

use crate::episode::Result;

/// Options of [`trace_from_frames`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExtractOptions {
    /// Pinch mode of `[left, right]` for every sample (not stored in recordings).
    pub modes: [PinchMode; 2],
}

/// One recorded controller as a trace hand.
fn hand(c: &Controller, mode: PinchMode) -> HandSample {
    HandSample {
        position: c.position,
        orientation: c.orientation,
        trigger: c.trigger,
        grip: c.grip,
        trackpad: c.trackpad,
        mode,
        tracked: c.tracked,
    }
}

/// The controllers of `frames` (of a recording with `header`) as a trace.
///
/// # Errors
/// A read error of a frame (`PipelineError::Dataset`); `PipelineError::Trace` if the
/// recording has no frames or a controller value is invalid (line = frame ordinal + 1).
pub fn trace_from_frames(
    header: &Header,
    frames: impl IntoIterator<Item = dataset::Result<Frame>>,
    opts: &ExtractOptions,
) -> Result<Trace> {
    let mut samples = Vec::new();
    for frame in frames {
        let f = frame?;
        samples.push(TraceSample {
            t_ns: f.t_ns,
            hands: std::array::from_fn(|h| hand(&f.controllers[h], opts.modes[h])),
        });
    }
    let trace = Trace::new(samples)?;
    Ok(match header.up_axis {
        UpAxis::Z => trace,
        UpAxis::Y => trace.calibrated(&Calibration {
            up: TrackingUp::UnityY,
            ..Calibration::default()
        }),
    })
}

/// The controllers of the recording at `path` as a trace (streamed, one frame at a time).
///
/// # Errors
/// As [`dataset::open`] and [`trace_from_frames`].
pub fn trace_from_recording(
    path: &Path,
    read: &ReadOptions,
    opts: &ExtractOptions,
) -> Result<Trace> {
    let mut src = dataset::open(path, read)?;
    let header = src.header().clone();
    trace_from_frames(&header, src.by_ref(), opts)
}
