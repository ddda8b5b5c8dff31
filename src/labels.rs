//! Ground-truth labels of many recordings (`clothtool label`, the Python
//! `label_frames`): [`dataset::ground_truth`] on every file in parallel, a summary, and
//! the labels table that joins `extract-dgli`'s by (recording, frame).
//!
//! The table has one row per labelled frame: `recording,frame,interval,label`, where
//! `recording` is the index of the file in the input list, exactly as in
//! [`crate::features::FeatureTable::recording`] for the same inputs, `frame` the stored
//! frame index and `interval` the 0-based released interval after cleaning.
//!
//! ```no_run
//! use clothtool::labels::{label_recordings, Summary};
//! let reg = dataset::Registry::builtin()?;
//! let files = [std::path::PathBuf::from("01_2PC_00.xml")];
//! let results = label_recordings(&files, &Default::default(), &reg, &Default::default(), || {});
//! let summary = Summary::of(&files, &results);
//! println!("{} of {} recordings follow their path", summary.following, summary.recordings);
//! # Ok::<(), dataset::DatasetError>(())
//! ```

use std::io::{self, Write};
use std::path::PathBuf;

use dataset::{DatasetError, Exclusion, GroundTruth, GroundTruthOptions, ReadOptions, Registry};
use rayon::prelude::*;

/// The ground truth of every file, in input order (files in parallel, in the current
/// rayon pool); `on_file_done` is called once per file from worker threads.
pub fn label_recordings(
    paths: &[PathBuf],
    read: &ReadOptions,
    registry: &Registry,
    opts: &GroundTruthOptions,
    on_file_done: impl Fn() + Sync,
) -> Vec<Result<GroundTruth, DatasetError>> {
    paths
        .par_iter()
        .map(|p| {
            let r = dataset::ground_truth(p, read, registry, opts);
            on_file_done();
            r
        })
        .collect()
}

/// What [`label_recordings`] found over all files (the paper's 123 / 104 / 315 / 2135).
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct Summary {
    /// Files given.
    pub recordings: usize,
    /// Recordings that follow their intended path after cleaning.
    pub following: usize,
    /// Released intervals of those recordings.
    pub intervals: usize,
    /// Labelled frames.
    pub frames: usize,
    /// Corrections removed from the recordings that follow their path.
    pub corrections: usize,
    /// Recordings left out, with why.
    pub excluded: Vec<(String, Exclusion)>,
    /// Files that could not be read, with the error.
    pub failed: Vec<(String, String)>,
}

impl Summary {
    /// Counts `results` (one per path, in order).
    pub fn of(paths: &[PathBuf], results: &[Result<GroundTruth, DatasetError>]) -> Self {
        let mut s = Summary {
            recordings: paths.len(),
            ..Summary::default()
        };
        for (p, r) in paths.iter().zip(results) {
            let name = p.display().to_string();
            match r {
                Ok(gt) => match &gt.exclusion {
                    None => {
                        s.following += 1;
                        s.intervals += gt.released.len();
                        s.frames += gt.frames.len();
                        s.corrections += gt.corrections.len();
                    }
                    Some(e) => s.excluded.push((name, e.clone())),
                },
                Err(e) => s.failed.push((name, e.to_string())),
            }
        }
        s
    }
}

/// The signature labeller's label for every labelled frame of `gt` (the recording at
/// `path`), in `gt.frames` order: the registry label whose geometric signature is nearest
/// to the frame's measured footprint, outline, aspect and layers
/// ([`crate::state_check::nearest_label`]). No training.
///
/// # Errors
/// As [`crate::state_check::measure_frames`].
pub fn signature_labels(
    path: &std::path::Path,
    gt: &GroundTruth,
    read: &ReadOptions,
    registry: &Registry,
    opts: &crate::state_check::StateCheckOptions,
) -> crate::episode::Result<Vec<String>> {
    let frames: Vec<u32> = gt.frames.iter().map(|f| f.frame).collect();
    let measured = crate::state_check::measure_frames(path, read, &frames, opts)?;
    Ok(measured
        .iter()
        .map(|(_, m)| {
            crate::state_check::nearest_label(m, &registry.labels, opts)
                .map(|(l, _)| l.name.clone())
                .unwrap_or_default()
        })
        .collect())
}

/// [`signature_labels`] of every recording that [`label_recordings`] labelled (in
/// parallel; an empty list for the others), in input order.
///
/// # Errors
/// The first file whose frames could not be measured, named.
pub fn signature_labels_all(
    paths: &[PathBuf],
    results: &[Result<GroundTruth, DatasetError>],
    read: &ReadOptions,
    registry: &Registry,
    opts: &crate::state_check::StateCheckOptions,
) -> Result<Vec<Vec<String>>, String> {
    paths
        .par_iter()
        .zip(results)
        .map(|(p, r)| match r {
            Ok(gt) => signature_labels(p, gt, read, registry, opts)
                .map_err(|e| format!("{}: {e}", p.display())),
            Err(_) => Ok(Vec::new()),
        })
        .collect()
}

/// The CSV header of [`write_csv_to`].
pub const CSV_HEADER: &str = "recording,frame,interval,label";

/// Writes the labels table: [`CSV_HEADER`], then one row per labelled frame of every
/// recording that follows its path (`recording` = index in `results`).
///
/// # Errors
/// If writing fails.
pub fn write_csv_to(
    out: &mut impl Write,
    results: &[Result<GroundTruth, DatasetError>],
) -> io::Result<()> {
    writeln!(out, "{CSV_HEADER}")?;
    for (id, r) in results.iter().enumerate() {
        let Ok(gt) = r else { continue };
        for f in &gt.frames {
            writeln!(
                out,
                "{id},{},{},{}",
                f.frame,
                f.interval,
                csv_field(&f.label)
            )?;
        }
    }
    Ok(())
}

/// A CSV field, quoted when it holds a comma, quote or line break (RFC 4180; registry
/// labels are data files, so a label may). The one CSV quoting of the crate's writers.
pub(crate) fn csv_field(s: &str) -> std::borrow::Cow<'_, str> {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\"")).into()
    } else {
        s.into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fields_are_quoted_only_when_needed() {
        assert_eq!(csv_field("FO_1C"), "FO_1C");
        assert_eq!(csv_field("a,b"), "\"a,b\"");
        assert_eq!(csv_field("say \"x\""), "\"say \"\"x\"\"\"");
    }
}
