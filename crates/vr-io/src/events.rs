//! Trigger to grasp events with hysteresis: a hand grasps when its analog trigger rises
//! above [`GraspEventOptions::close_above`] and releases when it falls below
//! [`GraspEventOptions::open_below`]; in between it keeps its state, so a trigger
//! hovering around one threshold does not chatter.

use crate::trace::{HANDS, Trace};

/// Thresholds of [`grasp_events`] (`docs/format-trace.md`, "Grasp events").
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GraspEventOptions {
    /// A trigger strictly above this closes the hand (default 0.5, the solver's
    /// `params.grasp` default).
    pub close_above: f32,
    /// A trigger strictly below this opens a closed hand (default 0.3).
    pub open_below: f32,
    /// An untracked sample opens a closed hand (default true: the pose is unknown).
    pub release_when_untracked: bool,
}

impl Default for GraspEventOptions {
    fn default() -> Self {
        Self {
            close_above: 0.5,
            open_below: 0.3,
            release_when_untracked: true,
        }
    }
}

impl GraspEventOptions {
    /// Checks `0 <= open_below <= close_above <= 1`.
    ///
    /// # Errors
    /// The option and the problem.
    pub fn validate(&self) -> Result<(), String> {
        let (o, c) = (self.open_below, self.close_above);
        if !(o.is_finite() && c.is_finite() && (0.0..=1.0).contains(&o) && (0.0..=1.0).contains(&c))
        {
            return Err(format!(
                "thresholds must be in 0..=1 (open_below {o}, close_above {c})"
            ));
        }
        if o > c {
            return Err(format!("open_below {o} is above close_above {c}"));
        }
        Ok(())
    }
}

/// Whether a grasp starts or ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GraspEventKind {
    /// The hand closes (grasps).
    Close,
    /// The hand opens (releases).
    Open,
}

/// One grasp or release of one hand.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GraspEvent {
    /// 0 left, 1 right (see [`HANDS`]).
    pub hand: usize,
    /// Close or open.
    pub kind: GraspEventKind,
    /// Index of the sample at which the state changed.
    pub sample: usize,
    /// Time of that sample, ns (trace time, as written).
    pub t_ns: u64,
}

impl GraspEvent {
    /// `left` or `right`.
    pub fn hand_name(&self) -> &'static str {
        HANDS[self.hand]
    }
}

/// The hysteresis state machine of one hand.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TriggerState {
    closed: bool,
}

impl TriggerState {
    /// Whether the hand is closed now.
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Feeds one sample; returns the event it causes, if any.
    pub fn update(
        &mut self,
        trigger: f32,
        tracked: bool,
        opts: &GraspEventOptions,
    ) -> Option<GraspEventKind> {
        if self.closed {
            if trigger < opts.open_below || (!tracked && opts.release_when_untracked) {
                self.closed = false;
                return Some(GraspEventKind::Open);
            }
        } else if trigger > opts.close_above && (tracked || !opts.release_when_untracked) {
            self.closed = true;
            return Some(GraspEventKind::Close);
        }
        None
    }
}

/// Every grasp and release of both hands over the trace, in sample order (left before
/// right within a sample). A hand still closed at the end has no `Open` event.
pub fn grasp_events(trace: &Trace, opts: &GraspEventOptions) -> Vec<GraspEvent> {
    let mut state = [TriggerState::default(); 2];
    let mut out = Vec::new();
    for (i, s) in trace.samples().iter().enumerate() {
        for (h, hand) in s.hands.iter().enumerate() {
            if let Some(kind) = state[h].update(hand.trigger, hand.tracked, opts) {
                out.push(GraspEvent {
                    hand: h,
                    kind,
                    sample: i,
                    t_ns: s.t_ns,
                });
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::{HandSample, TraceSample};

    fn trace(triggers: &[f32]) -> Trace {
        Trace::new(
            triggers
                .iter()
                .enumerate()
                .map(|(i, &t)| TraceSample {
                    t_ns: i as u64 * 10,
                    hands: [
                        HandSample {
                            trigger: t,
                            tracked: true,
                            ..HandSample::default()
                        },
                        HandSample::default(),
                    ],
                })
                .collect(),
        )
        .expect("valid")
    }

    fn kinds(ev: &[GraspEvent]) -> Vec<(usize, GraspEventKind)> {
        ev.iter().map(|e| (e.sample, e.kind)).collect()
    }

    #[test]
    fn a_trigger_hovering_between_the_thresholds_does_not_chatter() {
        use GraspEventKind::{Close, Open};
        let tr = trace(&[
            0.0, 0.45, 0.55, 0.45, 0.52, 0.35, 0.31, 0.29, 0.45, 0.6, 1.0, 0.0,
        ]);
        let ev = grasp_events(&tr, &GraspEventOptions::default());
        assert_eq!(kinds(&ev), [(2, Close), (7, Open), (9, Close), (11, Open)]);
        assert!(ev.iter().all(|e| e.hand == 0 && e.hand_name() == "left"));
        assert_eq!(ev[1].t_ns, 70);
    }

    #[test]
    fn thresholds_are_options_and_exact_values_do_not_switch() {
        use GraspEventKind::{Close, Open};
        let tr = trace(&[0.5, 0.8, 0.3, 0.1]);
        // At exactly close_above nothing happens; at exactly open_below neither.
        let ev = grasp_events(&tr, &GraspEventOptions::default());
        assert_eq!(kinds(&ev), [(1, Close), (3, Open)]);
        let wide = GraspEventOptions {
            close_above: 0.9,
            open_below: 0.05,
            ..GraspEventOptions::default()
        };
        assert!(grasp_events(&tr, &wide).is_empty());
        assert!(wide.validate().is_ok());
        let crossed = GraspEventOptions {
            close_above: 0.2,
            open_below: 0.4,
            ..GraspEventOptions::default()
        };
        assert!(crossed.validate().is_err());
    }

    #[test]
    fn losing_tracking_releases() {
        use GraspEventKind::{Close, Open};
        let mut samples = trace(&[0.0, 1.0, 1.0, 1.0]).into_samples();
        samples[2].hands[0].tracked = false;
        let tr = Trace::new(samples).expect("valid");
        let ev = grasp_events(&tr, &GraspEventOptions::default());
        assert_eq!(kinds(&ev), [(1, Close), (2, Open), (3, Close)]);
        let keep = GraspEventOptions {
            release_when_untracked: false,
            ..GraspEventOptions::default()
        };
        assert_eq!(kinds(&grasp_events(&tr, &keep)), [(1, Close)]);
    }
}
