//! Segmentation of a recording into grasp intervals and released intervals.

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
#[derive(Debug, Default, Clone)]
pub struct Segmenter {
    intervals: Vec<Interval>,
}

impl Segmenter {
    /// An empty segmenter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the next frame (frames must arrive in order).
    pub fn push(&mut self, frame: &Frame) {
        let holders = frame.grasp_points.map(|g| g.holder);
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
