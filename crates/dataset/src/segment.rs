//! Segmentation of a recording into grasp intervals and released intervals, and the
//! cleaning of short corrective manipulations (domain notes §4.4, §4.5 rule 1).

use serde::Serialize;

use crate::model::{Frame, GRASP_POINTS, Holder};

/// A maximal run of frames with the same grasp state (some point held, or none).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Interval {
    /// First frame index of the run.
    pub start_frame: u32,
    /// Last frame index of the run (inclusive).
    pub end_frame: u32,
    /// Time of the first frame, ns.
    pub start_ns: u64,
    /// Time of the last frame, ns.
    pub end_ns: u64,
    /// Who held each of the 8 grasp points during the run (all `None` when released).
    pub holders: [Holder; GRASP_POINTS],
}

impl Interval {
    /// True when no grasp point is held during the run.
    pub fn is_released(&self) -> bool {
        self.holders.iter().all(|h| *h == Holder::None)
    }

    /// Number of frames in the run.
    pub fn frames(&self) -> u32 {
        self.end_frame - self.start_frame + 1
    }
}

/// Streams frames into grasp-state intervals without keeping the frames.
///
/// Besides the runs it measures, per manipulation, how far the grasped points travel
/// (from the frames' grasp-point positions; [`crate::ground_truth()`] first refreshes
/// them from the particles), which [`Segmenter::clean`] uses to tell corrections from
/// manipulations.
#[derive(Debug, Default, Clone)]
pub struct Segmenter {
    intervals: Vec<Interval>,
    /// Per manipulation (merged grasp run), the largest distance any grasped point moved
    /// from where it was when it was grasped, metres.
    travel: Vec<f64>,
    /// Where each point was when it was grasped in the current manipulation.
    grasped_at: [Option<[f32; 3]>; GRASP_POINTS],
}

/// One manipulation: a grasp interval (consecutive grasped runs merged) and how it moved
/// the cloth.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Manipulation {
    /// The grasped frames, with every point held at some time during them.
    pub interval: Interval,
    /// From the first grasped frame to the first released frame after it (to the last
    /// grasped frame if the recording ends grasped), seconds.
    pub duration_s: f64,
    /// Largest distance any grasped point moved from where it was grasped, metres.
    pub travel_m: f64,
}

/// Thresholds of [`Segmenter::clean`] (domain notes §4.5 rule 1; the paper gives no
/// numbers, these are the notes' proposal).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CleaningOptions {
    /// A grasp lasting less than this is a correction, seconds (default 1.0: ten frames
    /// at 10 Hz).
    pub min_grasp_s: f64,
    /// A grasp whose grasped points all move less than this fraction of the cloth's
    /// shorter side is a correction (default 0.1: 5 cm on a 0.5 m napkin).
    pub min_travel: f64,
}

impl Default for CleaningOptions {
    fn default() -> Self {
        Self {
            min_grasp_s: 1.0,
            min_travel: 0.1,
        }
    }
}

/// Why a manipulation was removed as a correction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum CorrectionReason {
    /// It lasted less than the minimum.
    Short {
        /// Its duration, seconds.
        duration_s: f64,
        /// The minimum, seconds.
        min_s: f64,
    },
    /// Its grasped points moved less than the minimum.
    Still {
        /// The largest distance a grasped point moved, metres.
        travel_m: f64,
        /// The minimum, metres.
        min_m: f64,
    },
}

impl std::fmt::Display for CorrectionReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CorrectionReason::Short { duration_s, min_s } => {
                write!(f, "lasted {duration_s:.2} s (under {min_s:.2} s)")
            }
            CorrectionReason::Still { travel_m, min_m } => write!(
                f,
                "grasped points moved {:.1} cm (under {:.1} cm)",
                travel_m * 100.0,
                min_m * 100.0
            ),
        }
    }
}

/// A manipulation removed by cleaning.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Correction {
    /// The manipulation.
    pub manipulation: Manipulation,
    /// Why it was removed.
    pub reason: CorrectionReason,
}

/// A segmentation after cleaning: the released intervals around each correction merged.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Cleaned {
    /// Released intervals, in order; one that absorbed a correction spans it (its grasped
    /// frames stay grasped: they are inside the interval but not released).
    pub released: Vec<Interval>,
    /// The manipulations that remain, in order.
    pub manipulations: Vec<Manipulation>,
    /// The manipulations removed, in order.
    pub corrections: Vec<Correction>,
}

impl Segmenter {
    /// An empty segmenter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the next frame (frames must arrive in order).
    pub fn push(&mut self, frame: &Frame) {
        let holders = frame.grasp_points.map(|g| g.holder);
        self.measure_travel(frame);
        match self.intervals.last_mut() {
            Some(last) if last.holders == holders => {
                last.end_frame = frame.index;
                last.end_ns = frame.t_ns;
            }
            _ => self.intervals.push(Interval {
                start_frame: frame.index,
                end_frame: frame.index,
                start_ns: frame.t_ns,
                end_ns: frame.t_ns,
                holders,
            }),
        }
    }

    /// All runs so far, released and grasped alternating as they occurred.
    pub fn intervals(&self) -> &[Interval] {
        &self.intervals
    }

    /// The runs where something is held, merging consecutive runs that differ only in
    /// which points are held (one manipulation = one grasp interval).
    pub fn grasp_intervals(&self) -> Vec<Interval> {
        merge(&self.intervals, false)
    }

    /// The released intervals (paper §4.4: maximal runs with no grasped point).
    pub fn released_intervals(&self) -> Vec<Interval> {
        merge(&self.intervals, true)
    }

    /// Tracks the distance of each held point from where it was grasped.
    fn measure_travel(&mut self, frame: &Frame) {
        if frame.is_released() {
            self.grasped_at = [None; GRASP_POINTS];
            return;
        }
        let starts = self.intervals.last().is_none_or(Interval::is_released);
        if starts {
            self.travel.push(0.0);
        }
        let travel = self
            .travel
            .last_mut()
            .expect("pushed when the grasp started");
        for (g, state) in frame.grasp_points.iter().enumerate() {
            if state.holder == Holder::None {
                continue;
            }
            let at = *self.grasped_at[g].get_or_insert(state.position);
            let d = (0..3)
                .map(|k| (f64::from(state.position[k]) - f64::from(at[k])).powi(2))
                .sum::<f64>()
                .sqrt();
            *travel = travel.max(d);
        }
    }

    /// The manipulations (see [`Segmenter::grasp_intervals`]) with their duration and
    /// travel.
    pub fn manipulations(&self) -> Vec<Manipulation> {
        let released = self.released_intervals();
        self.grasp_intervals()
            .into_iter()
            .zip(&self.travel)
            .map(|(interval, &travel_m)| {
                let end_ns = released
                    .iter()
                    .find(|r| r.start_frame > interval.end_frame)
                    .map_or(interval.end_ns, |r| r.start_ns);
                Manipulation {
                    duration_s: end_ns.saturating_sub(interval.start_ns) as f64 * 1e-9,
                    travel_m,
                    interval,
                }
            })
            .collect()
    }

    /// Removes short corrective manipulations (domain notes §4.5 rule 1): a grasp shorter
    /// than `opts.min_grasp_s`, or whose grasped points all move less than
    /// `opts.min_travel x cloth_side_m`, is dropped, and the released intervals on
    /// either side of it are merged into one.
    pub fn clean(&self, opts: &CleaningOptions, cloth_side_m: f64) -> Cleaned {
        let min_m = opts.min_travel * cloth_side_m;
        let mut released = self.released_intervals().into_iter().peekable();
        let mut out = Cleaned {
            released: Vec::new(),
            manipulations: Vec::new(),
            corrections: Vec::new(),
        };
        // Released intervals before the next manipulation go out first, so `out.released`
        // ends with the interval just before the manipulation at hand (if any).
        for m in self.manipulations() {
            while let Some(r) = released.next_if(|r| r.end_frame < m.interval.start_frame) {
                out.released.push(r);
            }
            let reason = if m.duration_s < opts.min_grasp_s {
                Some(CorrectionReason::Short {
                    duration_s: m.duration_s,
                    min_s: opts.min_grasp_s,
                })
            } else if m.travel_m < min_m {
                Some(CorrectionReason::Still {
                    travel_m: m.travel_m,
                    min_m,
                })
            } else {
                None
            };
            let Some(reason) = reason else {
                out.manipulations.push(m);
                continue;
            };
            // Merge the interval before with the one after (when both exist).
            let before_is_adjacent = out
                .released
                .last()
                .is_some_and(|r| r.end_frame + 1 == m.interval.start_frame);
            if before_is_adjacent
                && let Some(after) = released.next_if(|r| r.start_frame == m.interval.end_frame + 1)
            {
                let last = out.released.last_mut().expect("checked above");
                last.end_frame = after.end_frame;
                last.end_ns = after.end_ns;
            }
            out.corrections.push(Correction {
                manipulation: m,
                reason,
            });
        }
        out.released.extend(released);
        out
    }
}

fn merge(runs: &[Interval], released: bool) -> Vec<Interval> {
    let mut out: Vec<Interval> = Vec::new();
    let mut prev_kept = false;
    for r in runs {
        if r.is_released() != released {
            prev_kept = false;
            continue;
        }
        match out.last_mut() {
            Some(last) if prev_kept => {
                last.end_frame = r.end_frame;
                last.end_ns = r.end_ns;
                for (h, n) in last.holders.iter_mut().zip(r.holders) {
                    if *h == Holder::None {
                        *h = n;
                    }
                }
            }
            _ => out.push(r.clone()),
        }
        prev_kept = true;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(i: u32, held: &[(usize, Holder)]) -> Frame {
        let mut f = Frame::new(i, u64::from(i) * 100_000_000, vec![]);
        for &(g, h) in held {
            f.grasp_points[g].holder = h;
        }
        f
    }

    /// A frame whose grasp point `g` sits at `x` metres along x (the others at 0).
    fn moved(i: u32, held: &[(usize, Holder)], x: f32) -> Frame {
        let mut f = frame(i, held);
        for &(g, _) in held {
            f.grasp_points[g].position = [x, 0.0, 0.0];
        }
        f
    }

    /// Released 0..4, a real fold 5..19 (moves 0.3 m), released 20..24, a short grasp
    /// 25..27, released 28..31, a long but still grasp 32..45 (1 cm), released 46..50, a
    /// last fold 51..65, released 66..69: two corrections, merged away.
    #[test]
    fn corrections_are_removed_and_their_neighbours_merged() {
        let mut s = Segmenter::new();
        let c0 = [(0, Holder::Left)];
        let both = [(1, Holder::Left), (2, Holder::Right)];
        for i in 0..70u32 {
            let f = match i {
                5..=19 => moved(i, &c0, 0.02 * (i - 5) as f32),
                25..=27 => moved(i, &c0, 0.1 * (i - 25) as f32),
                32..=45 => moved(i, &both, 0.001 * (i - 32) as f32),
                51..=65 => moved(i, &both, 0.02 * (i - 51) as f32),
                _ => frame(i, &[]),
            };
            s.push(&f);
        }
        let m = s.manipulations();
        assert_eq!(m.len(), 4);
        assert!((m[0].travel_m - 0.28).abs() < 1e-6, "{}", m[0].travel_m);
        assert!((m[0].duration_s - 1.5).abs() < 1e-9, "{}", m[0].duration_s);
        assert!((m[1].duration_s - 0.3).abs() < 1e-9);
        assert!((m[2].travel_m - 0.013).abs() < 1e-6);
        let c = s.clean(&CleaningOptions::default(), 0.5);
        let spans: Vec<(u32, u32)> = c
            .released
            .iter()
            .map(|r| (r.start_frame, r.end_frame))
            .collect();
        assert_eq!(spans, [(0, 4), (20, 50), (66, 69)]);
        let kept: Vec<u32> = c
            .manipulations
            .iter()
            .map(|m| m.interval.start_frame)
            .collect();
        assert_eq!(kept, [5, 51]);
        assert_eq!(c.corrections.len(), 2);
        assert!(matches!(
            c.corrections[0].reason,
            CorrectionReason::Short { .. }
        ));
        assert!(matches!(
            c.corrections[1].reason,
            CorrectionReason::Still { .. }
        ));
        assert_eq!(
            c.corrections[1].reason.to_string(),
            "grasped points moved 1.3 cm (under 5.0 cm)"
        );
        // With no thresholds, nothing is a correction.
        let none = CleaningOptions {
            min_grasp_s: 0.0,
            min_travel: 0.0,
        };
        let c = s.clean(&none, 0.5);
        assert_eq!((c.released.len(), c.manipulations.len()), (5, 4));
    }

    /// A correction at the very start or end has one neighbour only: it is dropped and
    /// nothing is merged.
    #[test]
    fn corrections_at_the_ends_drop_without_merging() {
        let mut s = Segmenter::new();
        for i in 0..12u32 {
            let held = if !(2..10).contains(&i) {
                vec![(3, Holder::Right)]
            } else {
                vec![]
            };
            s.push(&frame(i, &held));
        }
        let c = s.clean(&CleaningOptions::default(), 0.5);
        assert_eq!(c.corrections.len(), 2);
        assert_eq!(c.manipulations.len(), 0);
        assert_eq!(c.released.len(), 1);
        assert_eq!((c.released[0].start_frame, c.released[0].end_frame), (2, 9));
    }

    #[test]
    fn splits_released_and_grasped_runs() {
        let mut s = Segmenter::new();
        for i in 0..3 {
            s.push(&frame(i, &[]));
        }
        s.push(&frame(3, &[(0, Holder::Left)]));
        s.push(&frame(4, &[(0, Holder::Left), (1, Holder::Right)]));
        s.push(&frame(5, &[]));
        assert_eq!(s.intervals().len(), 4);
        let g = s.grasp_intervals();
        assert_eq!(g.len(), 1);
        assert_eq!((g[0].start_frame, g[0].end_frame), (3, 4));
        assert_eq!(g[0].holders[1], Holder::Right);
        let r = s.released_intervals();
        assert_eq!(r.len(), 2);
        assert_eq!(
            (r[0].start_frame, r[0].end_frame, r[1].start_frame),
            (0, 2, 5)
        );
    }
}
