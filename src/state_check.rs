//! Did a demonstration reach its intended states? A check from positions alone (issue 12
//! §3): the footprint of the cloth on the table plane (area / L², convex outline corners,
//! aspect ratio, layers; `cloth_sim::footprint`) compared with each label's signatures
//! from the registry (`data/labels.json`, domain notes §7.4).
//!
//! [`check_recording`] measures the last frame of every released interval (after removing
//! short corrective grasps, as `clothtool segment` does) and compares
//! it with the label the recording's intended path (`TaskInfo::path`) gives that
//! interval (the k-th released interval has the k-th label). Tolerances are options
//! ([`StateCheckOptions`]).

use std::path::Path;

use cloth_sim::{ClothMesh, FootprintParams};
use dataset::{Frame, Header, Label, ReadOptions, Registry};
use serde::Serialize;

use crate::episode::{PipelineError, Result};

/// Tolerances of the state check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateCheckOptions {
    /// Largest difference of the footprint (area / L²) from a signature's (default 0.1).
    pub footprint_tolerance: f32,
    /// Largest relative difference of the aspect ratio, when the signature has one
    /// (default 0.3).
    pub aspect_tolerance: f32,
    /// Outline corners may differ from the signature's by this many (default 1: a human
    /// fold rounds or adds a corner).
    pub outline_slack: u32,
    /// The footprint raster and outline simplification.
    pub footprint: FootprintParams,
    /// Short corrective grasps removed before the intervals are counted, as `segment`
    /// and `label` do (default: theirs).
    pub cleaning: dataset::CleaningOptions,
}

impl Default for StateCheckOptions {
    fn default() -> Self {
        Self {
            footprint_tolerance: 0.1,
            aspect_tolerance: 0.3,
            outline_slack: 1,
            footprint: FootprintParams::default(),
            cleaning: dataset::CleaningOptions::default(),
        }
    }
}

/// The measured signature of one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Measured {
    /// Footprint area / cloth area.
    pub footprint: f32,
    /// Corners of the simplified convex outline.
    pub outline_vertices: u32,
    /// Long over short side of the smallest rectangle around the outline.
    pub aspect: f32,
    /// Most layers over a noticeable part of the footprint.
    pub max_layers: u32,
}

/// One released interval checked against its intended label.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IntervalCheck {
    /// 0-based released interval (0: before any grasp, normally FL).
    pub interval: usize,
    /// The frame measured (the interval's last).
    pub frame: u32,
    /// The intended label, if the path has one for this interval.
    pub intended: Option<String>,
    /// What was measured.
    pub measured: Measured,
    /// Whether it matches a signature of the intended label (`None` without one).
    pub reached: Option<bool>,
    /// The matching variant, or what failed for the closest signature.
    pub note: String,
}

/// A cloth mesh for measuring frames of a recording with `header` (rest positions from
/// the grid, topology from the header).
fn mesh_of(header: &Header) -> Result<ClothMesh> {
    let c = &header.cloth;
    let n = c.particle_count as usize;
    let rest: Vec<[f32; 3]> = if c.is_grid() {
        (0..c.particle_count)
            .map(|p| c.grid_rest_position(p))
            .collect()
    } else {
        vec![[0.0; 3]; n]
    };
    ClothMesh::new(rest, c.triangles.clone(), vec![1.0; n]).map_err(PipelineError::from)
}

/// The signature of positions `x` of a cloth of `area_m2` (width x height).
pub fn measure(
    mesh: &ClothMesh,
    x: &[[f32; 3]],
    area_m2: f32,
    opts: &StateCheckOptions,
) -> Measured {
    let f = cloth_sim::footprint(mesh, x, &opts.footprint);
    Measured {
        footprint: f.area_m2 / area_m2.max(f32::MIN_POSITIVE),
        outline_vertices: f.outline.len() as u32,
        aspect: f.aspect,
        max_layers: f.max_layers,
    }
}

/// Whether `m` matches one of `label`'s signatures: `Ok(variant)` or `Err(what failed
/// for the closest signature)`.
pub fn matches(m: &Measured, label: &Label, opts: &StateCheckOptions) -> Result<String, String> {
    let mut best: Option<(usize, String)> = None;
    for s in &label.signatures {
        let mut misses = Vec::new();
        if (m.footprint - s.footprint as f32).abs() > opts.footprint_tolerance {
            misses.push(format!(
                "footprint {:.2} (expected {:.2})",
                m.footprint, s.footprint
            ));
        }
        if m.outline_vertices.abs_diff(s.outline_vertices) > opts.outline_slack {
            misses.push(format!(
                "{} outline corners (expected {})",
                m.outline_vertices, s.outline_vertices
            ));
        }
        // A non-finite aspect (degenerate outline) never matches.
        let aspect_ok = |a: f64| (m.aspect - a as f32).abs() <= opts.aspect_tolerance * a as f32;
        if let Some(a) = s.aspect
            && !aspect_ok(a)
        {
            misses.push(format!("aspect {:.2} (expected {a:.2})", m.aspect));
        }
        if m.max_layers != s.max_layers {
            misses.push(format!(
                "{} layers (expected {})",
                m.max_layers, s.max_layers
            ));
        }
        if misses.is_empty() {
            return Ok(s.variant.clone().unwrap_or_default());
        }
        if best.as_ref().is_none_or(|(n, _)| misses.len() < *n) {
            best = Some((misses.len(), misses.join(", ")));
        }
    }
    Err(best
        .map(|(_, m)| m)
        .unwrap_or_else(|| "no signatures".into()))
}

/// How far `m` is from signature `s`, in tolerances: the squared sum of the footprint
/// difference over `footprint_tolerance`, the outline difference over
/// `outline_slack + 1`, the relative aspect difference over `aspect_tolerance` (when the
/// signature has an aspect; a degenerate measured aspect counts as 10 tolerances) and the
/// layer difference.
pub fn signature_distance(m: &Measured, s: &dataset::Signature, opts: &StateCheckOptions) -> f64 {
    let sq = |x: f64| x * x;
    let mut d = sq((f64::from(m.footprint) - s.footprint) / f64::from(opts.footprint_tolerance));
    d += sq(f64::from(m.outline_vertices.abs_diff(s.outline_vertices))
        / f64::from(opts.outline_slack + 1));
    if let Some(a) = s.aspect {
        d += if m.aspect.is_finite() {
            sq((f64::from(m.aspect) - a) / (f64::from(opts.aspect_tolerance) * a))
        } else {
            100.0
        };
    }
    d + sq(f64::from(m.max_layers.abs_diff(s.max_layers)))
}

/// The label of `labels` with a signature nearest to `m` ([`signature_distance`]; the
/// first in file order on a tie), and that distance: the labeller that needs no
/// training. `None` only for an empty registry.
pub fn nearest_label<'a>(
    m: &Measured,
    labels: &'a dataset::Labels,
    opts: &StateCheckOptions,
) -> Option<(&'a Label, f64)> {
    let mut best: Option<(&Label, f64)> = None;
    for l in &labels.labels {
        for s in &l.signatures {
            let d = signature_distance(m, s, opts);
            if best.is_none_or(|(_, b)| d < b) {
                best = Some((l, d));
            }
        }
    }
    best
}

/// The signatures of frames `frames` (stored indices, any order) of the recording at
/// `path`, streamed, in the order asked; a frame the file does not have is missing from
/// the result.
///
/// # Errors
/// As [`dataset::open`], or a frame read error.
pub fn measure_frames(
    path: &Path,
    read: &ReadOptions,
    frames: &[u32],
    opts: &StateCheckOptions,
) -> Result<Vec<(u32, Measured)>> {
    let mut src = dataset::open(path, read)?;
    let header = src.header().clone();
    let mesh = mesh_of(&header)?;
    let area = (header.cloth.size_m[0] * header.cloth.size_m[1]) as f32;
    let wanted: std::collections::HashSet<u32> = frames.iter().copied().collect();
    let mut measured = std::collections::HashMap::new();
    for f in src.by_ref() {
        let f = f?;
        if wanted.contains(&f.index) {
            let positions: Vec<[f32; 3]> = if header.up_axis == dataset::UpAxis::Y {
                f.positions.iter().map(|p| [p[0], p[2], p[1]]).collect()
            } else {
                f.positions
            };
            measured.insert(f.index, measure(&mesh, &positions, area, opts));
        }
    }
    Ok(frames
        .iter()
        .filter_map(|i| measured.get(i).map(|m| (*i, *m)))
        .collect())
}

/// Checks every released interval of `frames` (of a recording with `header`) against the
/// header's intended path, with the signatures of `registry`.
///
/// # Errors
/// A frame read error; [`PipelineError::Config`] for a label of the path that the
/// registry does not know.
pub fn check_frames(
    header: &Header,
    frames: impl IntoIterator<Item = dataset::Result<Frame>>,
    registry: &Registry,
    opts: &StateCheckOptions,
) -> Result<Vec<IntervalCheck>> {
    let mesh = mesh_of(header)?;
    let area = (header.cloth.size_m[0] * header.cloth.size_m[1]) as f32;
    // Released runs as dataset::Segmenter defines them (no grasp point held); the last
    // frame of the run in progress is kept until the run ends.
    let mut last_released: Option<Frame> = None;
    let mut runs: Vec<Frame> = Vec::new();
    let mut segmenter = dataset::Segmenter::new();
    for f in frames {
        let f = f?;
        segmenter.push(&f);
        if f.is_released() {
            last_released = Some(f);
        } else if let Some(done) = last_released.take() {
            runs.push(done);
        }
    }
    runs.extend(last_released);
    // After cleaning, a released interval that absorbed a corrective grasp spans several
    // runs: its state is the one at the end of the last of them.
    let side = header.cloth.size_m[0].min(header.cloth.size_m[1]);
    let cleaned = segmenter.clean(&opts.cleaning, side);
    let ends: Vec<&Frame> = cleaned
        .released
        .iter()
        .filter_map(|iv| {
            runs.iter()
                .rev()
                .find(|f| (iv.start_frame..=iv.end_frame).contains(&f.index))
        })
        .collect();
    let mut out = Vec::new();
    for (k, frame) in ends.iter().enumerate() {
        let measured = measure(&mesh, &frame.positions, area, opts);
        let intended = header.task.path.get(k).cloned();
        let (reached, note) = match &intended {
            None => (None, "no intended label".to_owned()),
            Some(name) => {
                let label = registry.labels.get(name).ok_or_else(|| {
                    PipelineError::Config(format!(
                        "intended label `{name}` is not in the label registry"
                    ))
                })?;
                match matches(&measured, label, opts) {
                    Ok(v) => (Some(true), v),
                    Err(why) => (Some(false), why),
                }
            }
        };
        out.push(IntervalCheck {
            interval: k,
            frame: frame.index,
            intended,
            measured,
            reached,
            note,
        });
    }
    Ok(out)
}

/// [`check_frames`] on the recording at `path`, streamed.
///
/// # Errors
/// As [`dataset::open`] and [`check_frames`].
pub fn check_recording(
    path: &Path,
    read: &ReadOptions,
    registry: &Registry,
    opts: &StateCheckOptions,
) -> Result<Vec<IntervalCheck>> {
    let mut src = dataset::open(path, read)?;
    let header = src.header().clone();
    let mut checks = check_frames(&header, src.by_ref(), registry, opts)?;
    add_unshown_states(&header, &mut checks);
    Ok(checks)
}

/// Appends to the `checks` of a finished recording (with `header`) the states of its
/// intended path that it never shows, each not reached, measured on the last interval's
/// frame. A manipulation whose hands held no grasp point leaves no released interval of
/// its own: the recording's grasp flags are all it has to show one.
pub fn add_unshown_states(header: &Header, checks: &mut Vec<IntervalCheck>) {
    let Some(last) = checks.last().cloned() else {
        return;
    };
    let shown = checks.len();
    for (k, name) in header.task.path.iter().enumerate().skip(shown) {
        checks.push(IntervalCheck {
            interval: k,
            frame: last.frame,
            intended: Some(name.clone()),
            measured: last.measured,
            reached: Some(false),
            note: format!(
                "not in the recording: its grasp flags show {shown} released intervals after \
                 cleaning, the path has {} states",
                header.task.path.len()
            ),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dataset::Holder;

    /// A 20 x 20 napkin: flat, then folded in half (top half mirrored onto the bottom,
    /// one thickness up), released before and after a grasp.
    fn recording(path: &[&str], fold: bool) -> (Header, Vec<Frame>) {
        let mut header = Header::napkin();
        header.task.path = path.iter().map(|s| s.to_string()).collect();
        let flat: Vec<[f32; 3]> = (0..400)
            .map(|p| header.cloth.grid_rest_position(p))
            .collect();
        let folded: Vec<[f32; 3]> = flat
            .iter()
            .map(|&[x, y, z]| {
                if y > 0.0 {
                    [x, -y, z + 0.003]
                } else {
                    [x, y, z]
                }
            })
            .collect();
        let end = if fold { folded } else { flat.clone() };
        let mut frames = Vec::new();
        // Frames 0.6 s apart; c0 held over frames 3-5 (1.2 s) while it moves 20 cm: a
        // manipulation, not a correction.
        for i in 0..8u32 {
            let pos = if i < 3 { flat.clone() } else { end.clone() };
            let mut f = Frame::new(i, u64::from(i) * 600_000_000, pos);
            if (3..6).contains(&i) {
                f.grasp_points[0].holder = Holder::Left;
                f.grasp_points[0].position = [0.0, 0.1 * (i - 3) as f32, 0.0];
            }
            frames.push(f);
        }
        (header, frames)
    }

    /// A short corrective grasp in the flat interval is removed before counting, so the
    /// fold is still the second interval.
    #[test]
    fn a_corrective_grasp_does_not_shift_the_intervals() {
        let (h, mut frames) = recording(&["FL", "FO_H"], true);
        frames[1].grasp_points[1].holder = Holder::Right;
        let reg = Registry::builtin().expect("shipped registry");
        let c = check_frames(
            &h,
            frames.into_iter().map(Ok),
            &reg,
            &StateCheckOptions::default(),
        )
        .expect("checks");
        assert_eq!(c.len(), 2, "{c:?}");
        assert_eq!((c[0].frame, c[1].frame), (2, 7));
        assert_eq!(c[1].reached, Some(true), "{:?}", c[1]);
    }

    fn check(path: &[&str], fold: bool) -> Vec<IntervalCheck> {
        let (h, frames) = recording(path, fold);
        let reg = Registry::builtin().expect("shipped registry");
        check_frames(
            &h,
            frames.into_iter().map(Ok),
            &reg,
            &StateCheckOptions::default(),
        )
        .expect("checks")
    }

    /// The labeller without training: a flat cloth is FL, a half fold FO_H.
    #[test]
    fn nearest_signatures_name_flat_and_half_folds() {
        let reg = Registry::builtin().expect("shipped registry");
        let opts = StateCheckOptions::default();
        let (h, frames) = recording(&["FL", "FO_H"], true);
        let mesh = mesh_of(&h).expect("mesh");
        let area = 0.25;
        let flat = measure(&mesh, &frames[0].positions, area, &opts);
        let half = measure(&mesh, &frames[7].positions, area, &opts);
        let name = |m: &Measured| nearest_label(m, &reg.labels, &opts).map(|(l, _)| l.name.clone());
        assert_eq!(name(&flat).as_deref(), Some("FL"));
        assert_eq!(name(&half).as_deref(), Some("FO_H"));
    }

    #[test]
    fn a_half_fold_reaches_fo_h() {
        let c = check(&["FL", "FO_H"], true);
        assert_eq!(c.len(), 2);
        assert_eq!((c[0].frame, c[1].frame), (2, 7));
        assert_eq!(c[0].reached, Some(true), "{:?}", c[0]);
        assert_eq!(c[1].reached, Some(true), "{:?}", c[1]);
        assert!(
            (c[1].measured.footprint - 0.5).abs() < 0.05,
            "{:?}",
            c[1].measured
        );
        assert_eq!(c[1].measured.max_layers, 2);
    }

    /// The check is honest: a flat cloth labelled as folded fails, and a half fold is
    /// not a quarter fold.
    #[test]
    fn a_flat_cloth_labelled_as_folded_fails() {
        let c = check(&["FL", "FO_H"], false);
        assert_eq!(c[1].reached, Some(false), "{:?}", c[1]);
        assert!(c[1].note.contains("footprint 1.00"), "{}", c[1].note);
        let c = check(&["FL", "FO_H2"], true);
        assert_eq!(c[1].reached, Some(false), "{:?}", c[1]);
        let c = check(&["FL"], true);
        assert_eq!(c[1].reached, None);
    }

    /// A path longer than the recording's intervals: the states it never shows are
    /// named, not reached, so a fold made without grasp flags cannot pass.
    #[test]
    fn states_the_recording_never_shows_are_not_reached() {
        let path = ["FL", "FO_H", "FO_H_A"];
        let mut c = check(&path, true);
        assert_eq!(c.len(), 2);
        add_unshown_states(&recording(&path, true).0, &mut c);
        assert_eq!(c.len(), 3, "{c:?}");
        assert_eq!(c[1].reached, Some(true), "{:?}", c[1]);
        assert_eq!((c[2].interval, c[2].frame), (2, 7));
        assert_eq!(c[2].intended.as_deref(), Some("FO_H_A"));
        assert_eq!(c[2].reached, Some(false));
        assert!(
            c[2].note.contains("show 2 released intervals"),
            "{}",
            c[2].note
        );
        // A recording that shows its whole path gains nothing.
        let mut c = check(&["FL", "FO_H"], true);
        add_unshown_states(&recording(&["FL", "FO_H"], true).0, &mut c);
        assert_eq!(c.len(), 2);
    }
}
