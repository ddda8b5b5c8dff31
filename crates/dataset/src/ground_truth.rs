//! Ground-truth labels of a recording (domain notes §4.4, §4.5): segment by the grasped
//! flags, remove short corrective manipulations, check that what remains follows the
//! intended path, give the k-th released interval the k-th label of the path, and drop
//! the frames where the cloth does not move (except in the flat interval).
//!
//! [`ground_truth`] reads a recording twice, streaming (once to segment, once to pick
//! the frames), and never holds more than two frames. The intended path comes from the
//! header (`TaskInfo::path`, or `TaskInfo::sequence` looked up in the graph) or from the
//! file name `NN_<code>_<code>..._RR` ([`intended_path`]). A recording that does not
//! follow its path gets an [`Exclusion`] (data, not an error) and no labelled frames.
//!
//! ```
//! use dataset::{Frame, GroundTruthOptions, Header, Holder, Registry, ground_truth_frames};
//!
//! let mut header = Header::napkin();
//! header.task.path = vec!["FL".into(), "FO_1C".into()];
//! let rest: Vec<[f32; 3]> = (0..400).map(|p| header.cloth.grid_rest_position(p)).collect();
//! let frames: Vec<Frame> = (0..40u32)
//!     .map(|i| {
//!         let mut f = Frame::new(i, u64::from(i) * 100_000_000, rest.clone());
//!         if (10..25).contains(&i) {
//!             f.grasp_points[0].holder = Holder::Left; // c0, particle 0
//!             f.positions[0][2] = 0.01 * (i - 10) as f32;
//!         }
//!         f
//!     })
//!     .collect();
//! let reg = Registry::builtin()?;
//! let gt = ground_truth_frames(&header, "demo", || Ok(frames.iter().cloned().map(Ok)), &reg,
//!     &GroundTruthOptions::default())?;
//! assert!(gt.follows_path());
//! assert_eq!(gt.released[1].label.as_deref(), Some("FO_1C"));
//! # Ok::<(), dataset::DatasetError>(())
//! ```

use std::fmt;
use std::path::Path;

use serde::Serialize;

use crate::error::Result;
use crate::model::{Frame, GRASP_POINTS, GraspPointKind, Header, Holder};
use crate::recording::open;
use crate::registry::Registry;
use crate::segment::{CleaningOptions, Correction, Interval, Manipulation, Segmenter};
use crate::xml::ReadOptions;

/// Options of [`ground_truth`]; every default is documented in `docs/labelling.md`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GroundTruthOptions {
    /// Which grasps are corrections.
    pub cleaning: CleaningOptions,
    /// A released frame whose particles all lie within this distance of the previous
    /// kept frame's is dropped as a repeat, metres (default 0.001, domain notes §4.5).
    pub still_m: f64,
    /// The flat interval (labelled with the graph's start label) keeps at least this many
    /// frames, evenly spaced, even though the cloth does not move in it (default 7: the
    /// paper's 2135 frames over 315 intervals are 6.8 per interval, so FL is about as
    /// represented as the other labels).
    pub flat_frames: usize,
}

impl Default for GroundTruthOptions {
    fn default() -> Self {
        Self {
            cleaning: CleaningOptions::default(),
            still_m: 0.001,
            flat_frames: 7,
        }
    }
}

/// Where an intended path was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PathSource {
    /// The header's `task.path`.
    Header,
    /// The header's `task.sequence`, looked up in the graph.
    Sequence,
    /// The file name's codes (`NN_<codes>_RR`), looked up in the graph.
    FileName,
}

impl PathSource {
    /// Lowercase words for messages (`header path`, `header sequence`, `file name`).
    pub fn as_str(self) -> &'static str {
        match self {
            PathSource::Header => "header path",
            PathSource::Sequence => "header sequence",
            PathSource::FileName => "file name",
        }
    }
}

/// The path a demonstration meant to follow.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct IntendedPath {
    /// Labels, start first: one more than manipulations.
    pub path: Vec<String>,
    /// Grasp code of each manipulation (empty when the source gives none).
    pub codes: Vec<String>,
    /// Where it came from.
    pub source: PathSource,
}

impl IntendedPath {
    /// Manipulations the path needs.
    pub fn manipulations(&self) -> usize {
        self.path.len().saturating_sub(1)
    }
}

/// Why a recording gets no labels.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
#[non_exhaustive]
pub enum Exclusion {
    /// Neither the header nor the file name says what the path is.
    NoPath,
    /// The path names a label the registry does not have.
    UnknownLabel {
        /// The label.
        label: String,
    },
    /// A code is not in the grasp-type registry.
    UnknownCode {
        /// The code.
        code: String,
        /// Where it was read.
        source: PathSource,
    },
    /// The codes make no path of the graph from its start.
    NotOnGraph {
        /// The codes.
        codes: Vec<String>,
        /// Where they were read.
        source: PathSource,
    },
    /// The codes make several paths of the graph (one grasp type on several edges).
    Ambiguous {
        /// The codes.
        codes: Vec<String>,
        /// The paths they make.
        paths: Vec<Vec<String>>,
        /// Where they were read.
        source: PathSource,
    },
    /// After cleaning, the number of manipulations is not the path's.
    Manipulations {
        /// Manipulations left after cleaning.
        found: usize,
        /// Manipulations the path needs.
        expected: usize,
        /// Corrections removed.
        corrections: usize,
    },
    /// The recording starts or ends while something is held, so its released intervals
    /// do not pair with the path's labels.
    Released {
        /// Released intervals after cleaning.
        found: usize,
        /// Labels of the path.
        expected: usize,
    },
    /// The recording has no frames.
    Empty,
}

impl fmt::Display for Exclusion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Exclusion::NoPath => write!(
                f,
                "no intended path: the header has no path or sequence and the file name is \
                 not NN_<codes>_RR"
            ),
            Exclusion::UnknownLabel { label } => {
                write!(f, "intended label `{label}` is not in the label registry")
            }
            Exclusion::UnknownCode { code, source } => {
                write!(f, "{}: unknown grasp code `{code}`", source.as_str())
            }
            Exclusion::NotOnGraph { codes, source } => write!(
                f,
                "{}: the codes {} make no path of the state graph",
                source.as_str(),
                codes.join("_")
            ),
            Exclusion::Ambiguous {
                codes,
                paths,
                source,
            } => {
                let paths: Vec<String> = paths.iter().map(|p| p.join(" -> ")).collect();
                write!(
                    f,
                    "{}: the codes {} make {} paths of the state graph ({})",
                    source.as_str(),
                    codes.join("_"),
                    paths.len(),
                    paths.join("; ")
                )
            }
            Exclusion::Manipulations {
                found,
                expected,
                corrections,
            } => write!(
                f,
                "{found} manipulation{} after cleaning ({corrections} correction{} removed), \
                 the intended path has {expected}",
                plural(*found),
                plural(*corrections)
            ),
            Exclusion::Released { found, expected } => write!(
                f,
                "{found} released interval{} for a path of {expected} states (the recording \
                 starts or ends grasped)",
                plural(*found)
            ),
            Exclusion::Empty => write!(f, "no frames"),
        }
    }
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

/// A released interval after cleaning, with its label.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LabelledInterval {
    /// The frames (it may span a removed correction, whose frames are not labelled).
    pub interval: Interval,
    /// The label of the path for it; `None` when the recording is excluded.
    pub label: Option<String>,
    /// Frames of it kept as labelled samples (0 when excluded).
    pub kept_frames: usize,
}

/// A manipulation that remains after cleaning, with the grasp it looks like.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ObservedManipulation {
    /// Frames, duration, travel, holders.
    #[serde(flatten)]
    pub manipulation: Manipulation,
    /// The grasp-type code its hands and held locations spell, when exactly one grasp
    /// type of the registry fits (double point and double line grasps look alike in
    /// the flags; so do stacked points).
    pub code: Option<String>,
    /// The grasp points held, `name:holder` (`c0:left`).
    pub held: Vec<String>,
}

/// One labelled frame.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct LabelledFrame {
    /// Frame index as stored.
    pub frame: u32,
    /// 0-based released interval (after cleaning).
    pub interval: u32,
    /// Its label.
    pub label: String,
}

/// The ground truth of one recording.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GroundTruth {
    /// Frames read.
    pub frames_read: u64,
    /// The intended path, when one was found.
    pub intended: Option<IntendedPath>,
    /// Released intervals after cleaning, in order.
    pub released: Vec<LabelledInterval>,
    /// Manipulations after cleaning, in order.
    pub manipulations: Vec<ObservedManipulation>,
    /// Corrections removed.
    pub corrections: Vec<Correction>,
    /// Why the recording gets no labels, if it does not.
    pub exclusion: Option<Exclusion>,
    /// Labelled frames, in order (empty when excluded).
    pub frames: Vec<LabelledFrame>,
}

impl GroundTruth {
    /// True when the recording follows its intended path (and so has labels).
    pub fn follows_path(&self) -> bool {
        self.exclusion.is_none()
    }
}

/// The recording's intended path: the header's `task.path` if set, else its
/// `task.sequence`, else the codes of a file stem `NN_<code>_..._RR` (`NN`, `RR`
/// digits), the codes looked up as a walk of the state graph from its start.
///
/// # Errors
/// The [`Exclusion`] saying why no single known path was found.
pub fn intended_path(
    header: &Header,
    file_stem: &str,
    registry: &Registry,
) -> std::result::Result<IntendedPath, Exclusion> {
    let task = &header.task;
    let split = |s: &str| -> Vec<String> {
        s.split('_')
            .filter(|c| !c.is_empty())
            .map(str::to_owned)
            .collect()
    };
    let found = if !task.path.is_empty() {
        IntendedPath {
            path: task.path.clone(),
            codes: split(&task.sequence),
            source: PathSource::Header,
        }
    } else if !task.sequence.is_empty() {
        walk_codes(&split(&task.sequence), PathSource::Sequence, registry)?
    } else {
        let codes = file_name_codes(file_stem).ok_or(Exclusion::NoPath)?;
        walk_codes(&codes, PathSource::FileName, registry)?
    };
    if let Some(label) = found.path.iter().find(|l| registry.labels.get(l).is_none()) {
        return Err(Exclusion::UnknownLabel {
            label: label.clone(),
        });
    }
    Ok(found)
}

/// The codes of a stem `NN_<code>_..._RR`, or `None` if it is not one.
pub fn file_name_codes(stem: &str) -> Option<Vec<String>> {
    let parts: Vec<&str> = stem.split('_').collect();
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if parts.len() < 3 || !digits(parts[0]) || !digits(parts[parts.len() - 1]) {
        return None;
    }
    let codes = &parts[1..parts.len() - 1];
    if codes.iter().any(|c| c.is_empty()) {
        return None;
    }
    Some(codes.iter().map(|c| (*c).to_owned()).collect())
}

/// The one path of the graph from its start whose edges can be made by the grasp types
/// of `codes`, in order.
fn walk_codes(
    codes: &[String],
    source: PathSource,
    registry: &Registry,
) -> std::result::Result<IntendedPath, Exclusion> {
    let mut ids = Vec::with_capacity(codes.len());
    for c in codes {
        let g = registry
            .grasp_types
            .by_code(c)
            .ok_or_else(|| Exclusion::UnknownCode {
                code: c.clone(),
                source,
            })?;
        ids.push(g.id.as_str());
    }
    let mut paths: Vec<Vec<String>> = vec![vec![registry.graph.start.clone()]];
    for id in ids {
        paths = paths
            .into_iter()
            .flat_map(|p| {
                let at = p.last().expect("paths are never empty").clone();
                registry
                    .graph
                    .edges_from(&at)
                    .filter(|e| e.grasps.iter().any(|g| g == id))
                    .map(|e| {
                        let mut q = p.clone();
                        q.push(e.to.clone());
                        q
                    })
                    .collect::<Vec<_>>()
            })
            .collect();
    }
    match paths.len() {
        0 => Err(Exclusion::NotOnGraph {
            codes: codes.to_vec(),
            source,
        }),
        1 => Ok(IntendedPath {
            path: paths.pop().expect("one path"),
            codes: codes.to_vec(),
            source,
        }),
        _ => Err(Exclusion::Ambiguous {
            codes: codes.to_vec(),
            paths,
            source,
        }),
    }
}

/// The grasp code a manipulation's holders spell: hands = distinct controllers, each
/// hand's location = corner if it held a corner, else edge midpoint; the code of the one
/// registry grasp type with those hands and locations.
fn observed_code(
    holders: &[Holder; GRASP_POINTS],
    header: &Header,
    reg: &Registry,
) -> Option<String> {
    let kind = |g: usize| {
        header
            .grasp_points
            .get(g)
            .map_or(GraspPointKind::of_index(g), |d| d.kind)
    };
    let mut hands: Vec<GraspPointKind> = Vec::new();
    for hand in [Holder::Left, Holder::Right] {
        let held: Vec<GraspPointKind> = (0..GRASP_POINTS)
            .filter(|&g| holders[g] == hand)
            .map(kind)
            .collect();
        if held.is_empty() {
            continue;
        }
        hands.push(if held.contains(&GraspPointKind::Corner) {
            GraspPointKind::Corner
        } else {
            GraspPointKind::EdgeMid
        });
    }
    let key = |v: &[GraspPointKind]| {
        let mut k: Vec<&str> = v.iter().map(|l| l.as_str()).collect();
        k.sort_unstable();
        k
    };
    let want = key(&hands);
    let mut fits = reg
        .grasp_types
        .grasp_types
        .iter()
        .filter(|g| usize::from(g.hands) == hands.len() && key(&g.locations) == want);
    match (fits.next(), fits.next()) {
        (Some(g), None) => Some(g.code.clone()),
        _ => None,
    }
}

fn held_names(holders: &[Holder; GRASP_POINTS], header: &Header) -> Vec<String> {
    (0..GRASP_POINTS)
        .filter(|&g| holders[g] != Holder::None)
        .map(|g| {
            let name = header.grasp_points.get(g).map_or_else(
                || crate::model::GRASP_POINT_NAMES[g].to_owned(),
                |d| d.name.clone(),
            );
            format!("{name}:{}", holders[g].as_str())
        })
        .collect()
}

/// [`ground_truth_frames`] on the recording at `path` (read twice, streaming); the file
/// stem gives the path when the header does not.
///
/// # Errors
/// Any read error of either pass.
pub fn ground_truth(
    path: &Path,
    read: &ReadOptions,
    registry: &Registry,
    opts: &GroundTruthOptions,
) -> Result<GroundTruth> {
    let header = open(path, read)?.header().clone();
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    ground_truth_frames(&header, &stem, || open(path, read), registry, opts)
}

/// The ground truth of a recording with `header` whose frames `frames()` yields (called
/// once or twice: once to segment, again to pick the labelled frames).
///
/// # Errors
/// Any error `frames` returns or yields.
pub fn ground_truth_frames<I>(
    header: &Header,
    file_stem: &str,
    mut frames: impl FnMut() -> Result<I>,
    registry: &Registry,
    opts: &GroundTruthOptions,
) -> Result<GroundTruth>
where
    I: Iterator<Item = Result<Frame>>,
{
    let mut seg = Segmenter::new();
    let mut frames_read = 0u64;
    for f in frames()? {
        // Travel is measured on the particles each grasp point maps to (the header's
        // grasp-point map), not on the recorded grasp-point poses, which a positional
        // layout may not map at all.
        let mut f = f?;
        f.update_grasp_positions(&header.grasp_points);
        seg.push(&f);
        frames_read += 1;
    }
    let side = header.cloth.size_m[0].min(header.cloth.size_m[1]);
    let cleaned = seg.clean(&opts.cleaning, side);
    let intended = intended_path(header, file_stem, registry);
    let exclusion = match &intended {
        Err(e) => Some(e.clone()),
        Ok(_) if frames_read == 0 => Some(Exclusion::Empty),
        Ok(p) if cleaned.manipulations.len() != p.manipulations() => {
            Some(Exclusion::Manipulations {
                found: cleaned.manipulations.len(),
                expected: p.manipulations(),
                corrections: cleaned.corrections.len(),
            })
        }
        Ok(p) if cleaned.released.len() != p.path.len() => Some(Exclusion::Released {
            found: cleaned.released.len(),
            expected: p.path.len(),
        }),
        Ok(_) => None,
    };
    let intended = intended.ok();
    let mut released: Vec<LabelledInterval> = cleaned
        .released
        .into_iter()
        .enumerate()
        .map(|(k, interval)| LabelledInterval {
            label: match (&exclusion, &intended) {
                (None, Some(p)) => p.path.get(k).cloned(),
                _ => None,
            },
            interval,
            kept_frames: 0,
        })
        .collect();
    let labelled = if exclusion.is_none() {
        pick_frames(frames()?, &mut released, &registry.graph.start, opts)?
    } else {
        Vec::new()
    };
    let manipulations = cleaned
        .manipulations
        .into_iter()
        .map(|m| ObservedManipulation {
            code: observed_code(&m.interval.holders, header, registry),
            held: held_names(&m.interval.holders, header),
            manipulation: m,
        })
        .collect();
    Ok(GroundTruth {
        frames_read,
        intended,
        released,
        manipulations,
        corrections: cleaned.corrections,
        exclusion,
        frames: labelled,
    })
}

/// The labelled frames: in each released interval, the released frames whose particles
/// moved at least `still_m` from the previous kept frame of the interval (its first
/// released frame is always kept); an interval labelled `flat` is topped up to
/// `flat_frames` evenly spaced frames.
fn pick_frames(
    frames: impl Iterator<Item = Result<Frame>>,
    released: &mut [LabelledInterval],
    flat: &str,
    opts: &GroundTruthOptions,
) -> Result<Vec<LabelledFrame>> {
    // Per interval: the frames kept for moving, and (flat intervals only) every released
    // frame index, to space the extra ones over.
    let mut moving: Vec<Vec<u32>> = vec![Vec::new(); released.len()];
    let mut every: Vec<Vec<u32>> = vec![Vec::new(); released.len()];
    let mut reference: Option<(usize, Vec<[f32; 3]>)> = None;
    let still2 = opts.still_m * opts.still_m;
    for f in frames {
        let f = f?;
        if !f.is_released() {
            continue;
        }
        let Some(k) = released
            .iter()
            .position(|r| r.interval.start_frame <= f.index && f.index <= r.interval.end_frame)
        else {
            continue;
        };
        if released[k].label.as_deref() == Some(flat) {
            every[k].push(f.index);
        }
        let moved = match &reference {
            Some((rk, x)) if *rk == k => {
                x.len() != f.positions.len()
                    || x.iter().zip(&f.positions).any(|(a, b)| {
                        (0..3)
                            .map(|i| (f64::from(a[i]) - f64::from(b[i])).powi(2))
                            .sum::<f64>()
                            >= still2
                    })
            }
            _ => true,
        };
        if moved {
            moving[k].push(f.index);
            reference = Some((k, f.positions));
        }
    }
    let mut out = Vec::new();
    for (k, r) in released.iter_mut().enumerate() {
        let Some(label) = r.label.clone() else {
            continue;
        };
        let mut kept = std::mem::take(&mut moving[k]);
        let all = &every[k];
        if !all.is_empty() && kept.len() < opts.flat_frames {
            let n = opts.flat_frames.min(all.len());
            kept.extend((0..n).map(|i| {
                let at = if n == 1 {
                    0
                } else {
                    i * (all.len() - 1) / (n - 1)
                };
                all[at]
            }));
            kept.sort_unstable();
            kept.dedup();
        }
        r.kept_frames = kept.len();
        let interval = u32::try_from(k).expect("fewer than 2^32 intervals");
        out.extend(kept.into_iter().map(|frame| LabelledFrame {
            frame,
            interval,
            label: label.clone(),
        }));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn reg() -> Registry {
        Registry::builtin().expect("shipped registry")
    }

    #[test]
    fn file_names_give_codes() {
        assert_eq!(
            file_name_codes("01_2PM_2PCM_09"),
            Some(vec!["2PM".to_owned(), "2PCM".to_owned()])
        );
        assert_eq!(file_name_codes("01_1PC_3"), Some(vec!["1PC".to_owned()]));
        assert_eq!(file_name_codes("corner_fold"), None);
        assert_eq!(file_name_codes("01_09"), None);
        assert_eq!(file_name_codes("a1_2PM_09"), None);
    }

    #[test]
    fn codes_walk_the_graph() {
        let reg = reg();
        let h = Header::napkin();
        let p = intended_path(&h, "01_2PM_2PCM_09", &reg).expect("one path");
        assert_eq!(p.path, ["FL", "FO_H", "FO_H2"]);
        assert_eq!(p.source, PathSource::FileName);
        let p = intended_path(&h, "03_1PC_1PC_1PC_00", &reg).expect("one path");
        assert_eq!(p.path, ["FL", "FO_1C", "FO_2C", "FO_3C"]);
        // LL_m makes both FO_H -> FO_H2 and FO_H -> FO_H_A.
        let e = intended_path(&h, "01_1LM_1LM_00", &reg).expect_err("ambiguous");
        assert!(
            matches!(&e, Exclusion::Ambiguous { paths, .. } if paths.len() == 2),
            "{e}"
        );
        assert!(e.to_string().contains("FL -> FO_H -> FO_H_A"), "{e}");
        let e = intended_path(&h, "01_2PCM_00", &reg).expect_err("not from FL");
        assert!(matches!(e, Exclusion::NotOnGraph { .. }), "{e}");
        let e = intended_path(&h, "01_9XX_00", &reg).expect_err("unknown");
        assert_eq!(e.to_string(), "file name: unknown grasp code `9XX`");
        assert_eq!(intended_path(&h, "x", &reg), Err(Exclusion::NoPath));
        // The header wins over the file name.
        let mut h = Header::napkin();
        h.task.sequence = "1PC".into();
        let p = intended_path(&h, "01_2PM_2PCM_09", &reg).expect("sequence");
        assert_eq!((p.path.len(), p.source), (2, PathSource::Sequence));
        h.task.path = vec!["FL".into(), "FO_X".into()];
        let e = intended_path(&h, "x", &reg).expect_err("unknown label");
        assert_eq!(
            e.to_string(),
            "intended label `FO_X` is not in the label registry"
        );
    }

    #[test]
    fn observed_codes_follow_the_hands_and_locations() {
        let reg = reg();
        let h = Header::napkin();
        let mut holders = [Holder::None; GRASP_POINTS];
        holders[0] = Holder::Left;
        assert_eq!(observed_code(&holders, &h, &reg).as_deref(), Some("1PC"));
        holders[1] = Holder::Right;
        assert_eq!(observed_code(&holders, &h, &reg).as_deref(), Some("2PC"));
        holders[1] = Holder::None;
        holders[5] = Holder::Right;
        assert_eq!(observed_code(&holders, &h, &reg).as_deref(), Some("2PCM"));
        holders[0] = Holder::None;
        holders[7] = Holder::Left;
        assert_eq!(observed_code(&holders, &h, &reg).as_deref(), Some("2PM"));
        holders[5] = Holder::None;
        assert_eq!(observed_code(&holders, &h, &reg).as_deref(), Some("1LM"));
    }
}
