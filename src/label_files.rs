//! Every frame's label written beside its recording (`clothtool label --model`,
//! `clothtool.learn.label_all`): `NAME.labels.csv` for every recording and, for an MCAP
//! recording, `NAME.labels.mcap` with a `/labels` channel that Foxglove shows on the
//! recording's timeline. `NAME` is the recording's whole file name (`a.mcap` ->
//! `a.mcap.labels.csv`), so the XML and MCAP copies of one recording never collide.
//!
//! The recording itself is only read: [`write_label_files`] reads its frame indices and
//! times, checks that the labels are one per frame in order, refuses to replace an
//! existing labels file unless asked to, and commits the files together, atomically.
//!
//! ```no_run
//! use clothtool::label_files::{LabelFileOptions, write_label_files};
//! let labels = vec!["FL".to_owned(); 72];
//! let frames: Vec<u32> = (0..72).collect();
//! let written = write_label_files("corner_fold.mcap".as_ref(), &frames, &labels,
//!     &LabelFileOptions::default())?;
//! assert_eq!(written.len(), 2); // .labels.csv and .labels.mcap
//! # Ok::<(), clothtool::label_files::LabelFileError>(())
//! ```

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};

use dataset::{AtomicFile, DatasetError, Format, FrameLabel, ReadOptions};

use crate::forest::Forest;
use crate::labels::csv_field;

/// Suffix of the CSV labels file.
pub const CSV_SUFFIX: &str = ".labels.csv";
/// Suffix of the MCAP labels file (MCAP recordings only).
pub const MCAP_SUFFIX: &str = ".labels.mcap";

/// Options of [`write_label_files`].
#[derive(Debug, Clone, Default)]
pub struct LabelFileOptions {
    /// Replace existing labels files (default: refuse).
    pub overwrite: bool,
    /// How the recording is read.
    pub read: ReadOptions,
    /// Extra metadata for the MCAP labels file (`model` = the model file, say).
    pub metadata: BTreeMap<String, String>,
}

/// Why labels files were not written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LabelFileError {
    /// Reading the recording or writing the MCAP file failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// Writing a file failed.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// A labels file exists and `overwrite` was not set.
    #[error("{file}: exists; not replacing it (overwrite=True / --overwrite replaces it)")]
    Exists {
        /// The labels file.
        file: String,
    },
    /// An output would be the recording (or another input) itself.
    #[error("{file}: is the recording {recording}; refusing to overwrite an input")]
    IsInput {
        /// The output.
        file: String,
        /// The recording.
        recording: String,
    },
    /// The model's features could not be computed (the message names the file).
    #[error("{0}")]
    Features(String),
    /// The output guard refused an output (an input, or two outputs that are one file).
    #[error("{0}")]
    Refused(String),
    /// The labels do not match the recording's frames.
    #[error("{file}: {msg}")]
    Frames {
        /// The recording.
        file: String,
        /// What differs.
        msg: String,
    },
}

/// What [`label_recordings`] wrote.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Labelled {
    /// The labels files, in the recordings' order.
    pub written: Vec<PathBuf>,
    /// Frames labelled.
    pub frames: usize,
    /// Frames per label, in the model's class order (labels it never predicted included).
    pub counts: Vec<(String, usize)>,
}

/// Labels every frame of `files` with `forest` (its representation computed by
/// [`crate::features::extract_dgli`], as `extract-dgli` computes it) and writes each
/// recording's labels files ([`write_label_files`]). Every output is checked before the
/// first is written: none may exist (unless `overwrite`) or be an input.
///
/// # Errors
/// The first output that exists or is an input, the first file whose features could not
/// be computed ([`LabelFileError::Features`]), or the first write that failed (the
/// recordings before it are labelled).
pub fn label_recordings(
    files: &[PathBuf],
    forest: &Forest,
    opts: &LabelFileOptions,
) -> Result<Labelled, LabelFileError> {
    let mut outputs = Vec::new();
    for f in files {
        let (csv, mcap) = label_paths(f);
        outputs.push(csv);
        outputs.extend(mcap);
    }
    {
        use crate::guard::{Role, check_outputs};
        let inputs: Vec<Role<'_>> = files.iter().map(|f| Role::new("input", f)).collect();
        let outs: Vec<Role<'_>> = outputs
            .iter()
            .map(|o| Role::new("labels file", o))
            .collect();
        check_outputs(&inputs, &outs).map_err(|e| LabelFileError::Refused(e.to_string()))?;
    }
    if !opts.overwrite
        && let Some(o) = outputs
            .iter()
            .find(|o| std::fs::symlink_metadata(o).is_ok())
    {
        return Err(LabelFileError::Exists {
            file: o.display().to_string(),
        });
    }
    let mut extract = forest.extract_options();
    extract.read = opts.read.clone();
    let (table, failures) = crate::features::extract_dgli(files, &extract, || {});
    if let Some(f) = failures.first() {
        return Err(LabelFileError::Features(f.error.clone()));
    }
    let mut labels = Vec::with_capacity(table.rows());
    let mut counts = vec![0usize; forest.classes().len()];
    for r in 0..table.rows() {
        let k = forest
            .predict(table.row(r))
            .map_err(|e| LabelFileError::Features(e.to_string()))?;
        counts[k] += 1;
        labels.push(forest.classes()[k].clone());
    }
    let mut out = Labelled {
        frames: table.rows(),
        counts: forest.classes().iter().cloned().zip(counts).collect(),
        ..Labelled::default()
    };
    let mut start = 0;
    for (id, f) in files.iter().enumerate() {
        let end = start
            + table.recording[start..]
                .iter()
                .take_while(|&&r| r as usize == id)
                .count();
        out.written.extend(write_label_files(
            f,
            &table.frame[start..end],
            &labels[start..end],
            opts,
        )?);
        start = end;
    }
    Ok(out)
}

/// Where the labels of `recording` go: the CSV file, and the MCAP file for an MCAP
/// recording.
pub fn label_paths(recording: &Path) -> (PathBuf, Option<PathBuf>) {
    let with = |suffix: &str| {
        let mut s = recording.as_os_str().to_owned();
        s.push(suffix);
        PathBuf::from(s)
    };
    let mcap = matches!(Format::from_path(recording), Ok(Format::Mcap)).then(|| with(MCAP_SUFFIX));
    (with(CSV_SUFFIX), mcap)
}

/// Whether `path` is a labels file of this module (directory walks skip them: they are
/// not recordings).
pub fn is_labels_file(path: &Path) -> bool {
    path.file_name()
        .and_then(|n| n.to_str())
        .is_some_and(|n| n.ends_with(CSV_SUFFIX) || n.ends_with(MCAP_SUFFIX))
}

/// Writes the labels of every frame of `recording` beside it (see the module docs):
/// `frames[k]` is the index of the recording's k-th frame, `labels[k]` its label. CSV
/// columns: `recording` (the recording's file name), `frame`, `time_s` (shortest
/// round-trip), `label`. Returns the files written.
///
/// # Errors
/// [`LabelFileError::Frames`] if `frames` is not the recording's frame list or `labels`
/// has another length, [`LabelFileError::Exists`] for an existing labels file without
/// `overwrite`, [`LabelFileError::IsInput`] if an output is the recording, and read or
/// write errors. Nothing is written then.
pub fn write_label_files(
    recording: &Path,
    frames: &[u32],
    labels: &[String],
    opts: &LabelFileOptions,
) -> Result<Vec<PathBuf>, LabelFileError> {
    let file = recording.display().to_string();
    if frames.len() != labels.len() {
        return Err(LabelFileError::Frames {
            file,
            msg: format!("{} frames but {} labels", frames.len(), labels.len()),
        });
    }
    let (csv_path, mcap_path) = label_paths(recording);
    let outputs: Vec<&PathBuf> = std::iter::once(&csv_path).chain(&mcap_path).collect();
    for out in &outputs {
        if crate::guard::same_file(out, recording) {
            return Err(LabelFileError::IsInput {
                file: out.display().to_string(),
                recording: file,
            });
        }
        if !opts.overwrite && std::fs::symlink_metadata(out).is_ok() {
            return Err(LabelFileError::Exists {
                file: out.display().to_string(),
            });
        }
    }
    // The recording's own frame indices and times: the labels files carry its clock.
    let mut rows = Vec::with_capacity(frames.len());
    let mut times = Vec::with_capacity(frames.len());
    let source = dataset::open(recording, &opts.read)?;
    for (k, frame) in source.enumerate() {
        let frame = frame?;
        match frames.get(k) {
            Some(&f) if f == frame.index => {}
            Some(&f) => {
                return Err(LabelFileError::Frames {
                    file,
                    msg: format!(
                        "label {k} is for frame {f}, the recording's frame {k} is {}",
                        frame.index
                    ),
                });
            }
            None => {
                return Err(LabelFileError::Frames {
                    file,
                    msg: format!("{} labels, the recording has more frames", labels.len()),
                });
            }
        }
        times.push(frame.time_s());
        rows.push(FrameLabel {
            frame: frame.index,
            t_ns: frame.t_ns,
            label: labels[k].clone(),
        });
    }
    if rows.len() != labels.len() {
        return Err(LabelFileError::Frames {
            file,
            msg: format!(
                "{} labels, the recording has {} frames",
                labels.len(),
                rows.len()
            ),
        });
    }
    let name = recording
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| file.clone());
    let io = |p: &Path| {
        let file = p.display().to_string();
        move |source| LabelFileError::Io { file, source }
    };
    let mut csv = AtomicFile::create(&csv_path).map_err(io(&csv_path))?;
    let mut text = String::with_capacity(32 * rows.len() + 32);
    text.push_str("recording,frame,time_s,label\n");
    let quoted_name = csv_field(&name);
    let mut ryu = ryu::Buffer::new();
    for (r, &t) in rows.iter().zip(&times) {
        text.push_str(&quoted_name);
        text.push(',');
        text.push_str(&r.frame.to_string());
        text.push(',');
        text.push_str(ryu.format(t));
        text.push(',');
        text.push_str(&csv_field(&r.label));
        text.push('\n');
    }
    csv.write_all(text.as_bytes()).map_err(io(&csv_path))?;
    let mut files = vec![csv];
    if let Some(mcap_path) = &mcap_path {
        let out = AtomicFile::create(mcap_path).map_err(io(mcap_path))?;
        let out = dataset::write_labels_mcap(
            out,
            &mcap_path.display().to_string(),
            &name,
            &rows,
            &opts.metadata,
        )?;
        files.push(out);
    }
    dataset::commit_together(files).map_err(io(&csv_path))?;
    Ok(outputs.into_iter().cloned().collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_files_are_named_after_the_whole_file_name() {
        let (csv, mcap) = label_paths(Path::new("d/a.mcap"));
        assert_eq!(csv, Path::new("d/a.mcap.labels.csv"));
        assert_eq!(mcap.as_deref(), Some(Path::new("d/a.mcap.labels.mcap")));
        assert_eq!(label_paths(Path::new("a.xml")).1, None);
        assert!(is_labels_file(Path::new("d/a.mcap.labels.mcap")));
        assert!(!is_labels_file(Path::new("d/a.mcap")));
        assert_eq!(csv_field("a,b"), "\"a,b\"");
    }

    #[test]
    fn every_frame_gets_its_label_and_existing_files_are_kept() {
        let dir = tempfile::tempdir().expect("temp dir");
        let rec = crate::procedural::corner_fold(&Default::default());
        let path = dir.path().join("fold.mcap");
        dataset::write(&path, &rec).expect("written");
        let frames: Vec<u32> = rec.frames.iter().map(|f| f.index).collect();
        let labels: Vec<String> = frames.iter().map(|f| format!("S{}", f % 3)).collect();
        let opts = LabelFileOptions::default();
        let written = write_label_files(&path, &frames, &labels, &opts).expect("writes");
        assert_eq!(written.len(), 2);
        let text = std::fs::read_to_string(&written[0]).expect("csv");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "recording,frame,time_s,label");
        assert_eq!(lines.len(), frames.len() + 1);
        assert!(lines[2].starts_with("fold.mcap,1,"), "{}", lines[2]);
        // A second run refuses, and with overwrite replaces.
        let e = write_label_files(&path, &frames, &labels, &opts).expect_err("exists");
        assert!(matches!(e, LabelFileError::Exists { .. }), "{e}");
        let over = LabelFileOptions {
            overwrite: true,
            ..LabelFileOptions::default()
        };
        write_label_files(&path, &frames, &labels, &over).expect("replaces");
        // Labels that are not one per frame are refused.
        let e = write_label_files(&path, &frames[1..], &labels[1..], &over).expect_err("short");
        assert!(matches!(e, LabelFileError::Frames { .. }), "{e}");
    }
}
