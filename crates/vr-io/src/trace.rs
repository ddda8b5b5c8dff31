//! The controller trace: samples, hands, pinch mode, validation and interpolation.

use crate::error::{Result, TraceError};
use crate::pose;

/// How a controller picks cloth when its trigger closes (the trace's `"mode"`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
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

    /// Parses the on-disk name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "point" => Some(PinchMode::Point),
            "line" => Some(PinchMode::Line),
            _ => None,
        }
    }
}

/// The two controllers, in sample order.
pub const HANDS: [&str; 2] = ["left", "right"];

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
            orientation: pose::IDENTITY,
            trigger: 0.0,
            grip: false,
            trackpad: false,
            mode: PinchMode::Point,
            tracked: false,
        }
    }
}

impl HandSample {
    /// Checks the values a file or a caller could get wrong.
    ///
    /// # Errors
    /// The field and the problem (`pos: not finite`, `trigger: 1.5 is outside 0..=1`).
    pub fn validate(&self) -> Result<(), String> {
        if self.position.iter().any(|x| !x.is_finite()) {
            return Err("pos: not finite".into());
        }
        let n2: f32 = self.orientation.iter().map(|x| x * x).sum();
        if !n2.is_finite() || n2 < 1e-12 {
            return Err("rot: not a finite non-zero quaternion".into());
        }
        if !(0.0..=1.0).contains(&self.trigger) {
            return Err(format!("trigger: {} is outside 0..=1", self.trigger));
        }
        Ok(())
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

/// The largest trace time, s: `t` in nanoseconds must fit in a u64 (about 584 years).
pub const MAX_TRACE_TIME_S: f64 = u64::MAX as f64 * 1e-9;

/// Seconds to nanoseconds, rounded to the nearest (the on-disk time of a sample).
pub fn seconds_to_ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

/// A sample time in seconds to nanoseconds, or why it is not one.
pub(crate) fn time_ns(t: f64) -> Result<u64, String> {
    if !(t.is_finite() && t >= 0.0) {
        return Err(format!("{t} is not a time >= 0 s"));
    }
    // `seconds_to_ns` saturates; a later line would then be blamed for not increasing.
    if t * 1e9 >= u64::MAX as f64 {
        return Err(format!(
            "{t} s is too large (at most {MAX_TRACE_TIME_S:.0} s, nanoseconds in 64 bits)"
        ));
    }
    Ok(seconds_to_ns(t))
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

impl Trace {
    /// A trace from samples.
    ///
    /// # Errors
    /// [`TraceError::Empty`] without samples; [`TraceError::NonMonotonicTime`] if a time
    /// does not increase; [`TraceError::Parse`] for a non-finite value or a trigger
    /// outside 0..=1 (line = sample index + 1).
    pub fn new(samples: Vec<TraceSample>) -> Result<Self> {
        if samples.is_empty() {
            return Err(TraceError::Empty);
        }
        for (i, s) in samples.iter().enumerate() {
            for (side, h) in HANDS.iter().zip(&s.hands) {
                h.validate().map_err(|msg| TraceError::Parse {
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

    /// A trace from samples the caller has already checked (parsers).
    pub(crate) fn from_checked(samples: Vec<TraceSample>) -> Self {
        debug_assert!(!samples.is_empty());
        Self { samples }
    }

    /// The samples, in time order (never empty).
    pub fn samples(&self) -> &[TraceSample] {
        &self.samples
    }

    /// The samples, consuming the trace.
    pub fn into_samples(self) -> Vec<TraceSample> {
        self.samples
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
    ///
    /// A time that rounds to a sample's nanosecond returns that sample exactly, so a
    /// trace sampled at the solver's step times (one extracted from a recording of every
    /// step) drives the solver with exactly the recorded values.
    pub fn at(&self, t_s: f64) -> [HandSample; 2] {
        let t = self.start_ns() as f64 + t_s * 1e9;
        let s = &self.samples;
        if t >= 0.0 && t < u64::MAX as f64 {
            let exact = t.round() as u64;
            if let Ok(k) = s.binary_search_by_key(&exact, |x| x.t_ns) {
                return s[k].hands;
            }
        }
        let k = s.partition_point(|x| (x.t_ns as f64) <= t);
        if k == 0 {
            return s[0].hands;
        }
        if k == s.len() {
            return s[k - 1].hands;
        }
        let (a, b) = (&s[k - 1], &s[k]);
        let u = ((t - a.t_ns as f64) / (b.t_ns - a.t_ns) as f64) as f32;
        std::array::from_fn(|h| interpolate(&a.hands[h], &b.hands[h], u))
    }

    /// The trace with every pose mapped by `calibration` (tracking frame to table frame).
    pub fn calibrated(&self, calibration: &pose::Calibration) -> Self {
        let samples = self
            .samples
            .iter()
            .map(|s| TraceSample {
                t_ns: s.t_ns,
                hands: s.hands.map(|h| HandSample {
                    position: calibration.position(h.position),
                    orientation: calibration.orientation(h.orientation),
                    ..h
                }),
            })
            .collect();
        Self { samples }
    }
}

/// `a` (`u = 0`) to `b` (`u = 1`): positions and trigger linearly, rotation by slerp,
/// the rest from `a`.
pub fn interpolate(a: &HandSample, b: &HandSample, u: f32) -> HandSample {
    HandSample {
        position: std::array::from_fn(|i| lerp(a.position[i], b.position[i], u)),
        orientation: pose::slerp(a.orientation, b.orientation, u),
        trigger: lerp(a.trigger, b.trigger, u),
        ..*a
    }
}

/// Linear interpolation.
pub fn lerp(a: f32, b: f32, u: f32) -> f32 {
    a + (b - a) * u
}

#[cfg(test)]
mod tests {
    use super::*;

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
    fn a_time_on_a_sample_returns_it_exactly() {
        let mut samples: Vec<TraceSample> = (0..=60u64)
            .map(|n| TraceSample {
                t_ns: seconds_to_ns(n as f64 / 60.0),
                hands: [hand(0.1 + n as f32 * 0.013), hand(0.3)],
            })
            .collect();
        samples[7].hands[0].orientation = [0.1, 0.2, 0.3, 0.9];
        let tr = Trace::new(samples.clone()).expect("valid");
        for (n, s) in samples.iter().enumerate() {
            assert_eq!(tr.at(n as f64 * (1.0 / 60.0)), s.hands, "step {n}");
        }
    }

    #[test]
    fn new_names_the_bad_sample_and_field() {
        let mut s = TraceSample::default();
        s.hands[1].trigger = -0.5;
        match Trace::new(vec![TraceSample::default(), TraceSample { t_ns: 5, ..s }]) {
            Err(TraceError::Parse { line: 2, msg }) => {
                assert!(msg.starts_with("right.trigger"), "{msg}")
            }
            other => panic!("{other:?}"),
        }
        assert!(matches!(Trace::new(Vec::new()), Err(TraceError::Empty)));
        assert!(matches!(
            Trace::new(vec![TraceSample::default(); 2]),
            Err(TraceError::NonMonotonicTime { index: 1, .. })
        ));
    }
}
