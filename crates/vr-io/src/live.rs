//! Live controller input: the backend-neutral [`LiveInput`] trait, a [`ScriptedInput`]
//! that plays a trace back as if it were live (tests, rehearsals), and the [`Recorder`]
//! that polls an input at a fixed rate into a [`Trace`] in the table frame.
//!
//! Backends report poses in their own tracking frame ([`LiveInput::up`] says which way
//! is up) with times from their own monotonic clock; the recorder turns them into table
//! coordinates with a [`Calibration`] and into trace times (first sample at `t = 0`).
//! The OpenVR backend is `OpenVrInput` behind the `openvr` feature.
//!
//! ```
//! use std::sync::atomic::AtomicBool;
//! use vr_io::live::{Pacing, RecordOptions, Recorder, ScriptedInput};
//! use vr_io::{HandSample, Trace, TraceSample};
//!
//! let samples = (0..5u64)
//!     .map(|i| TraceSample { t_ns: i * 10_000_000, hands: [HandSample::default(); 2] })
//!     .collect();
//! let mut input = ScriptedInput::new(Trace::new(samples)?);
//! let opts = RecordOptions { rate_hz: 100.0, pacing: Pacing::Unpaced, ..RecordOptions::default() };
//! let recorded = Recorder::new(opts)?.run(&mut input, &AtomicBool::new(false))?;
//! assert_eq!(recorded.trace.expect("samples").samples().len(), 5);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::HandSample;
use crate::pose::{Calibration, TrackingUp};
use crate::trace::{Trace, TraceSample};

/// Errors of live input and of recording it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LiveError {
    /// No VR runtime could be started (for OpenVR: SteamVR is not installed or not
    /// running, or no headset is connected).
    #[error("no VR runtime: {msg}")]
    NoRuntime {
        /// The runtime's own words.
        msg: String,
    },
    /// This build has no such backend (a cargo feature is off).
    #[error("the {backend} backend is not compiled in (cargo feature `{feature}`)")]
    NotBuilt {
        /// The backend's name.
        backend: &'static str,
        /// The cargo feature that builds it.
        feature: &'static str,
    },
    /// The tracker asked for calibration is not connected or has no valid pose.
    #[error("tracker {wanted}: {msg}")]
    Tracker {
        /// The tracker as asked for (serial number or index).
        wanted: String,
        /// What is wrong, with the trackers that were found.
        msg: String,
    },
    /// The runtime failed while polling.
    #[error("polling the VR runtime: {msg}")]
    Poll {
        /// What failed.
        msg: String,
    },
    /// A recording option is out of range.
    #[error("{name} = {value}: {msg}")]
    Option {
        /// The option's name in [`RecordOptions`].
        name: &'static str,
        /// Its value.
        value: f64,
        /// The accepted range.
        msg: String,
    },
}

/// Result alias of live input.
pub type LiveResult<T> = std::result::Result<T, LiveError>;

/// A tracked device to calibrate from: its serial number, or its device index.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum TrackerId {
    /// The runtime's serial number (`LHR-1A2B3C4D`).
    Serial(String),
    /// The runtime's device index (0 is the headset in OpenVR).
    Index(u32),
}

impl TrackerId {
    /// A number is an index, anything else a serial number.
    pub fn parse(s: &str) -> Self {
        match s.trim().parse::<u32>() {
            Ok(i) => TrackerId::Index(i),
            Err(_) => TrackerId::Serial(s.trim().to_owned()),
        }
    }
}

impl std::fmt::Display for TrackerId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            TrackerId::Serial(s) => write!(f, "serial {s}"),
            TrackerId::Index(i) => write!(f, "index {i}"),
        }
    }
}

/// A source of live controller input: both hands' poses, triggers and buttons now.
pub trait LiveInput {
    /// Which way is up in the poses this input reports.
    fn up(&self) -> TrackingUp;

    /// Both hands now, in the input's tracking frame, `t_ns` from the input's monotonic
    /// clock; `Ok(None)` when the input has ended (a script played out, the runtime asked
    /// the application to quit). A hand the runtime cannot see has `tracked: false` and
    /// its last known pose.
    ///
    /// # Errors
    /// [`LiveError::Poll`] if the runtime fails.
    fn poll(&mut self) -> LiveResult<Option<TraceSample>>;

    /// A tracker's pose now (position, m, and orientation `[x, y, z, w]`), in the same
    /// frame as [`poll`](Self::poll)'s.
    ///
    /// # Errors
    /// [`LiveError::Tracker`] if it is not connected or has no valid pose.
    fn tracker_pose(&mut self, tracker: &TrackerId) -> LiveResult<([f32; 3], [f32; 4])>;
}

/// A trace played back as live input, one sample per poll (tests of the recorder, and
/// rehearsing a recording session without a headset).
#[derive(Debug, Clone)]
pub struct ScriptedInput {
    samples: Vec<TraceSample>,
    next: usize,
    up: TrackingUp,
    trackers: Vec<(TrackerId, [f32; 3], [f32; 4])>,
}

impl ScriptedInput {
    /// Plays `trace`'s samples in order, z up.
    pub fn new(trace: Trace) -> Self {
        Self {
            samples: trace.into_samples(),
            next: 0,
            up: TrackingUp::Z,
            trackers: Vec::new(),
        }
    }

    /// The same samples, reported as coming from a tracking frame with `up`.
    pub fn with_up(mut self, up: TrackingUp) -> Self {
        self.up = up;
        self
    }

    /// Adds a tracker that [`LiveInput::tracker_pose`] finds by `id`.
    pub fn with_tracker(
        mut self,
        id: TrackerId,
        position: [f32; 3],
        orientation: [f32; 4],
    ) -> Self {
        self.trackers.push((id, position, orientation));
        self
    }

    /// How many samples have been polled.
    pub fn polled(&self) -> usize {
        self.next
    }
}

impl LiveInput for ScriptedInput {
    fn up(&self) -> TrackingUp {
        self.up
    }

    fn poll(&mut self) -> LiveResult<Option<TraceSample>> {
        let s = self.samples.get(self.next).copied();
        self.next += usize::from(s.is_some());
        Ok(s)
    }

    fn tracker_pose(&mut self, tracker: &TrackerId) -> LiveResult<([f32; 3], [f32; 4])> {
        match self.trackers.iter().find(|(id, _, _)| id == tracker) {
            Some((_, p, q)) => Ok((*p, *q)),
            None => Err(LiveError::Tracker {
                wanted: tracker.to_string(),
                msg: format!("not found ({} scripted trackers)", self.trackers.len()),
            }),
        }
    }
}

/// How the recorder waits between polls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Pacing {
    /// On the wall clock: poll `k` happens `k / rate_hz` seconds after the first (live input).
    #[default]
    RealTime,
    /// No waiting (an input with its own clock, such as a [`ScriptedInput`]).
    Unpaced,
}

/// Most samples one recording holds: an hour at 1 kHz.
pub const MAX_RECORD_SAMPLES: usize = 3_600_000;

/// Largest polling rate, Hz.
pub const MAX_RECORD_RATE_HZ: f64 = 1000.0;

/// How a [`Recorder`] polls.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecordOptions {
    /// Polling rate, Hz (above 0, at most [`MAX_RECORD_RATE_HZ`]). Default 90, the
    /// refresh rate of most SteamVR headsets.
    pub rate_hz: f64,
    /// Stop after this many seconds of input time; `None` runs until the stop flag or the
    /// end of the input.
    pub duration_s: Option<f64>,
    /// Tracking frame (after the input's axis change) to table frame. Its `up` is
    /// replaced by the input's [`LiveInput::up`].
    pub calibration: Calibration,
    /// Waiting between polls.
    pub pacing: Pacing,
}

impl Default for RecordOptions {
    fn default() -> Self {
        Self {
            rate_hz: 90.0,
            duration_s: None,
            calibration: Calibration::default(),
            pacing: Pacing::RealTime,
        }
    }
}

/// Why a recording stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StopReason {
    /// `duration_s` was reached.
    Duration,
    /// The stop flag was raised (Ctrl-C).
    Stopped,
    /// The input ended.
    InputEnded,
    /// [`MAX_RECORD_SAMPLES`] were recorded.
    Full,
}

/// What a recording produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Recorded {
    /// The samples in the table frame, the first at `t = 0`; `None` if no sample came in.
    pub trace: Option<Trace>,
    /// Why it stopped.
    pub stop: StopReason,
    /// Polls made.
    pub polls: u64,
    /// Polls whose time was not later than the previous sample's (dropped: a runtime
    /// that had no new pose yet).
    pub repeated: u64,
    /// Polls that came later than one period after their tick (the machine was busy).
    pub late: u64,
    /// Hand readings that were not valid (a non-finite pose, kept as the last valid one
    /// and marked untracked; a trigger outside 0..=1, clamped).
    pub unsanitary: u64,
}

/// A hand reading in the table frame, made valid for a [`Trace`]: a non-finite pose
/// becomes the previous sample's (or the default) with `tracked: false`, the trigger is
/// clamped to 0..=1 (0 if not a number). The flag says whether anything was changed.
fn sanitize(
    h: HandSample,
    prev: Option<HandSample>,
    calibration: &Calibration,
) -> (HandSample, bool) {
    let mut out = HandSample {
        position: calibration.position(h.position),
        orientation: calibration.orientation(h.orientation),
        ..h
    };
    let mut changed = false;
    if !(0.0..=1.0).contains(&out.trigger) {
        out.trigger = if out.trigger.is_nan() {
            0.0
        } else {
            out.trigger.clamp(0.0, 1.0)
        };
        changed = true;
    }
    if out.validate().is_err() {
        let keep = prev.unwrap_or_default();
        out.position = keep.position;
        out.orientation = keep.orientation;
        out.tracked = false;
        changed = true;
    }
    (out, changed)
}

/// Polls a [`LiveInput`] at a fixed rate into a trace in the table frame.
#[derive(Debug, Clone)]
pub struct Recorder {
    opts: RecordOptions,
}

impl Recorder {
    /// A recorder with checked options.
    ///
    /// # Errors
    /// [`LiveError::Option`] for a rate or duration that is not finite and positive, or
    /// out of range.
    pub fn new(opts: RecordOptions) -> LiveResult<Self> {
        let r = opts.rate_hz;
        if !(r.is_finite() && r > 0.0 && r <= MAX_RECORD_RATE_HZ) {
            return Err(LiveError::Option {
                name: "rate_hz",
                value: r,
                msg: format!("must be above 0 and at most {MAX_RECORD_RATE_HZ} Hz"),
            });
        }
        if let Some(d) = opts.duration_s
            && !(d.is_finite() && d > 0.0 && d * r <= MAX_RECORD_SAMPLES as f64)
        {
            return Err(LiveError::Option {
                name: "duration_s",
                value: d,
                msg: format!(
                    "must be above 0 s, and at {r} Hz at most {} s",
                    MAX_RECORD_SAMPLES as f64 / r
                ),
            });
        }
        Ok(Self { opts })
    }

    /// Polls `input` until the duration is reached, `stop` is raised or the input ends,
    /// and returns what was recorded. Samples whose time does not increase are dropped;
    /// every pose is mapped to the table frame.
    ///
    /// `stop` is read before every poll, so a Ctrl-C handler that raises it ends the
    /// recording within one period, with every sample so far kept.
    ///
    /// # Errors
    /// The input's errors; what was recorded before is lost with them, so a backend
    /// should report a lost device as `tracked: false`, not as an error.
    pub fn run(&self, input: &mut dyn LiveInput, stop: &AtomicBool) -> LiveResult<Recorded> {
        let calibration = Calibration {
            up: input.up(),
            ..self.opts.calibration
        };
        let period = Duration::from_secs_f64(1.0 / self.opts.rate_hz);
        let limit_ns = self.opts.duration_s.map(crate::trace::seconds_to_ns);
        let started = Instant::now();
        let mut samples: Vec<TraceSample> = Vec::new();
        let (mut polls, mut repeated, mut late, mut unsanitary) = (0u64, 0u64, 0u64, 0u64);
        let mut first_ns: Option<u64> = None;
        let stop_reason = loop {
            if stop.load(Ordering::SeqCst) {
                break StopReason::Stopped;
            }
            if samples.len() >= MAX_RECORD_SAMPLES {
                break StopReason::Full;
            }
            if self.opts.pacing == Pacing::RealTime {
                // Tick k at k periods from the start (no drift from sleeping late).
                let tick = period.mul_f64(polls as f64);
                let now = started.elapsed();
                if let Some(wait) = tick.checked_sub(now) {
                    std::thread::sleep(wait);
                } else if now - tick > period {
                    late += 1;
                }
            }
            polls += 1;
            let Some(raw) = input.poll()? else {
                break StopReason::InputEnded;
            };
            let first = *first_ns.get_or_insert(raw.t_ns);
            let Some(t_ns) = raw.t_ns.checked_sub(first) else {
                repeated += 1;
                continue;
            };
            if limit_ns.is_some_and(|limit| t_ns > limit) {
                break StopReason::Duration;
            }
            if samples.last().is_some_and(|s| s.t_ns >= t_ns) {
                repeated += 1;
                continue;
            }
            let prev = samples.last().map(|s| s.hands);
            let hands = std::array::from_fn(|k| {
                let h = sanitize(raw.hands[k], prev.map(|p| p[k]), &calibration);
                unsanitary += u64::from(h.1);
                h.0
            });
            samples.push(TraceSample { t_ns, hands });
            if limit_ns == Some(t_ns) {
                break StopReason::Duration;
            }
        };
        let trace = if samples.is_empty() {
            None
        } else {
            // `sanitize` made every hand valid and the times increase, so this cannot
            // fail; an error here is a bug, reported rather than panicking mid-session.
            Some(Trace::new(samples).map_err(|e| LiveError::Poll {
                msg: format!("recorded samples do not form a trace: {e}"),
            })?)
        };
        Ok(Recorded {
            trace,
            stop: stop_reason,
            polls,
            repeated,
            late,
            unsanitary,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pose::{self, TrackerMount};

    fn hand(x: f32, trigger: f32) -> HandSample {
        HandSample {
            position: [x, 0.0, 0.2],
            trigger,
            tracked: true,
            ..HandSample::default()
        }
    }

    fn script(n: u64, step_ns: u64) -> Trace {
        let samples = (0..n)
            .map(|i| TraceSample {
                t_ns: 5_000_000_000 + i * step_ns,
                hands: [hand(i as f32 * 0.01, (i % 2) as f32), hand(-0.1, 0.0)],
            })
            .collect();
        Trace::new(samples).expect("a valid script")
    }

    fn unpaced(rate_hz: f64, duration_s: Option<f64>) -> Recorder {
        Recorder::new(RecordOptions {
            rate_hz,
            duration_s,
            pacing: Pacing::Unpaced,
            ..RecordOptions::default()
        })
        .expect("valid options")
    }

    #[test]
    fn records_every_sample_from_zero_until_the_input_ends() {
        let mut input = ScriptedInput::new(script(7, 10_000_000));
        let r = unpaced(100.0, None)
            .run(&mut input, &AtomicBool::new(false))
            .expect("no input errors");
        assert_eq!(r.stop, StopReason::InputEnded);
        assert_eq!(r.polls, 8);
        let trace = r.trace.expect("samples");
        let t: Vec<u64> = trace.samples().iter().map(|s| s.t_ns).collect();
        assert_eq!(t, (0..7).map(|i| i * 10_000_000).collect::<Vec<_>>());
        assert_eq!(trace.samples()[3].hands[0].position, [0.03, 0.0, 0.2]);
        assert_eq!(trace.samples()[3].hands[0].trigger, 1.0);
    }

    #[test]
    fn stops_at_the_duration() {
        let mut input = ScriptedInput::new(script(100, 10_000_000));
        let r = unpaced(100.0, Some(0.25))
            .run(&mut input, &AtomicBool::new(false))
            .expect("no input errors");
        assert_eq!(r.stop, StopReason::Duration);
        let trace = r.trace.expect("samples");
        assert_eq!(trace.samples().len(), 26, "0 ..= 0.25 s at 100 Hz");
        assert!((trace.duration_s() - 0.25).abs() < 1e-9);
    }

    #[test]
    fn a_raised_stop_flag_ends_it_with_nothing_recorded_lost() {
        let stop = AtomicBool::new(true);
        let mut input = ScriptedInput::new(script(10, 10_000_000));
        let r = unpaced(100.0, None).run(&mut input, &stop).expect("ok");
        assert_eq!((r.stop, r.polls, r.trace), (StopReason::Stopped, 0, None));
        // Raised from another thread while polling in real time.
        let stop = AtomicBool::new(false);
        let rec = Recorder::new(RecordOptions {
            rate_hz: 200.0,
            ..RecordOptions::default()
        })
        .expect("valid options");
        let mut input = ScriptedInput::new(script(10_000, 5_000_000));
        let r = std::thread::scope(|s| {
            s.spawn(|| {
                std::thread::sleep(Duration::from_millis(100));
                stop.store(true, Ordering::SeqCst);
            });
            rec.run(&mut input, &stop).expect("ok")
        });
        assert_eq!(r.stop, StopReason::Stopped);
        let n = r.trace.expect("samples").samples().len();
        assert_eq!(n, input.polled(), "every polled sample is kept");
        // 100 ms at 200 Hz is 20 polls; a loaded machine may make fewer, never many more.
        assert!((2..=30).contains(&n), "{n} samples");
    }

    #[test]
    fn real_time_pacing_polls_at_the_rate() {
        let rec = Recorder::new(RecordOptions {
            rate_hz: 50.0,
            duration_s: Some(10.0),
            ..RecordOptions::default()
        })
        .expect("valid options");
        let mut input = ScriptedInput::new(script(10, 1_000));
        let t0 = Instant::now();
        let r = rec.run(&mut input, &AtomicBool::new(false)).expect("ok");
        // 11 polls (the 11th finds the end) at 50 Hz: the last one 10 periods, 200 ms, in.
        let wall = t0.elapsed();
        assert_eq!(r.polls, 11);
        assert!(wall >= Duration::from_millis(200), "{wall:?}");
    }

    #[test]
    fn repeated_times_are_dropped() {
        let mut s = script(4, 10_000_000).into_samples();
        s[2].t_ns = s[1].t_ns + 1;
        let mut dup = s.clone();
        dup.insert(2, s[1]);
        // A scripted input normally plays a valid trace; build one with a repeat by hand.
        let mut input = ScriptedInput {
            samples: dup,
            next: 0,
            up: TrackingUp::Z,
            trackers: Vec::new(),
        };
        let r = unpaced(100.0, None)
            .run(&mut input, &AtomicBool::new(false))
            .expect("ok");
        assert_eq!(r.repeated, 1);
        assert_eq!(r.trace.expect("samples").samples().len(), 4);
    }

    #[test]
    fn poses_are_mapped_to_the_table_frame() {
        // A y-up input: 1 m up is z = 1 - 0.75 above a table top at 0.75 m.
        let mut samples = script(2, 10_000_000).into_samples();
        samples[0].hands[0].position = [0.1, 1.0, -0.3];
        let mut input = ScriptedInput::new(Trace::new(samples).expect("valid"))
            .with_up(TrackingUp::OpenVrY)
            .with_tracker(TrackerId::Index(3), [0.0, 0.75, 0.0], pose::IDENTITY);
        let (tp, tq) = input
            .tracker_pose(&TrackerId::parse("3"))
            .expect("a scripted tracker");
        let calibration = Calibration::from_tracker(
            TrackingUp::OpenVrY,
            tp,
            tq,
            &TrackerMount {
                orientation: pose::axis_angle([1.0, 0.0, 0.0], std::f32::consts::FRAC_PI_2),
                ..TrackerMount::default()
            },
        );
        let rec = Recorder::new(RecordOptions {
            calibration,
            pacing: Pacing::Unpaced,
            ..RecordOptions::default()
        })
        .expect("valid options");
        let r = rec.run(&mut input, &AtomicBool::new(false)).expect("ok");
        let p = r.trace.expect("samples").samples()[0].hands[0].position;
        let want = [0.1, 0.3, 0.25];
        assert!(
            p.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-6),
            "{p:?}"
        );
        assert_eq!(
            input
                .tracker_pose(&TrackerId::parse("LHR-X"))
                .map_err(|e| e.to_string()),
            Err("tracker serial LHR-X: not found (1 scripted trackers)".to_owned())
        );
    }

    #[test]
    fn invalid_readings_are_kept_valid_and_counted() {
        let mut s = script(3, 10_000_000).into_samples();
        // Bypass the trace checks: a backend could hand over such values.
        s[1].hands[0].position = [f32::NAN, 0.0, 0.0];
        s[2].hands[1].trigger = 1.5;
        let mut input = ScriptedInput {
            samples: s,
            next: 0,
            up: TrackingUp::Z,
            trackers: Vec::new(),
        };
        let r = unpaced(100.0, None)
            .run(&mut input, &AtomicBool::new(false))
            .expect("ok");
        assert_eq!(r.unsanitary, 2);
        let t = r.trace.expect("samples");
        let h = t.samples()[1].hands[0];
        assert_eq!(
            (h.position, h.tracked),
            (t.samples()[0].hands[0].position, false)
        );
        assert_eq!(t.samples()[2].hands[1].trigger, 1.0);
    }

    #[test]
    fn options_are_checked() {
        for (rate, duration) in [
            (0.0, None),
            (f64::NAN, None),
            (2000.0, None),
            (90.0, Some(-1.0)),
        ] {
            let e = Recorder::new(RecordOptions {
                rate_hz: rate,
                duration_s: duration,
                ..RecordOptions::default()
            });
            assert!(
                matches!(e, Err(LiveError::Option { .. })),
                "{rate} {duration:?}"
            );
        }
    }
}
