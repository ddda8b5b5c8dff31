//! The root library's pipeline: finding recordings and extracting features from many files.

use std::path::PathBuf;

use clothtool::features::{self, ExtractOptions, Representation};
use numpy::IntoPyArray;
use numpy::ndarray::Array2;
use pyo3::exceptions::{PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::dgli::parse_method;
use crate::errors::{Failure, to_py};

/// Notes of one kind written in full before they are counted instead.
const NOTES_SHOWN: usize = 10;

/// Expands `inputs` as every command does and writes its notes (copies skipped,
/// same-named different recordings, special files skipped) to `sys.stderr`.
fn expand(py: Python<'_>, inputs: Vec<PathBuf>, all_formats: bool) -> PyResult<Vec<PathBuf>> {
    let opts = clothtool::files::ExpandOptions {
        all_formats,
        ..clothtool::files::ExpandOptions::default()
    };
    let found = py
        .detach(move || clothtool::files::expand(&inputs, &opts))
        .map_err(|e| PyOSError::new_err(format!("listing inputs: {e}")))?;
    let notes = found.notes();
    let mut text = String::new();
    for n in notes.iter().take(NOTES_SHOWN) {
        text.push_str(&format!("clothtool: note: {n}\n"));
    }
    if notes.len() > NOTES_SHOWN {
        let more = notes.len() - NOTES_SHOWN;
        text.push_str(&format!(
            "clothtool: note: ... and {more} more like these\n"
        ));
    }
    if found.skipped_copies() > 0 {
        text.push_str("clothtool: note: all_formats=True reads both copies\n");
    }
    if !text.is_empty() {
        py.import("sys")?
            .getattr("stderr")?
            .call_method1("write", (text,))?;
    }
    Ok(found.files)
}

/// The recordings (`.xml`, `.mcap`) in `paths`: files as given, directories searched
/// recursively, in the stable order the CLI uses. Returns a list of `str`.
///
/// A recording stored as both XML and MCAP with the same name (the same recording
/// identity) is listed once, as its MCAP file, unless `all_formats=True`; special files
/// (FIFOs, ...) in directories are skipped. Notes saying so go to `sys.stderr`.
///
/// Raises `OSError` if a path cannot be listed or a given path is a special file.
#[pyfunction]
#[pyo3(signature = (paths, *, all_formats=false))]
pub fn collect_recordings(
    py: Python<'_>,
    paths: Vec<PathBuf>,
    all_formats: bool,
) -> PyResult<Vec<String>> {
    let found = expand(py, paths, all_formats)?;
    Ok(found.iter().map(|p| p.display().to_string()).collect())
}

/// One path or a sequence of paths.
fn path_list(paths: &Bound<'_, PyAny>) -> PyResult<Vec<PathBuf>> {
    if let Ok(one) = paths.extract::<PathBuf>() {
        return Ok(vec![one]);
    }
    paths.extract::<Vec<PathBuf>>().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err("paths must be a path or a sequence of paths")
    })
}

fn parse_repr(repr: &str) -> PyResult<Representation> {
    match repr {
        "dgli" => Ok(Representation::Dgli),
        "normalized_border" => Ok(Representation::NormalizedBorder),
        "image" => Ok(Representation::Image),
        other => Err(PyValueError::new_err(format!(
            "repr must be \"dgli\", \"normalized_border\" or \"image\", got {other:?}"
        ))),
    }
}

/// Features of every frame of many recordings, computed in Rust on all cores with the GIL
/// released (the same code and the same table as `clothtool extract-dgli`).
///
/// - `paths`: a path or a sequence of paths; directories are searched recursively for
///   `.xml` / `.mcap` recordings (see `collect_recordings`).
/// - `all_formats`: read both copies of a recording stored as XML and MCAP (by default
///   only the MCAP copy is read, with a note on `sys.stderr`).
/// - `threads`: worker threads (default: all cores, or `RAYON_NUM_THREADS`). The result
///   does not depend on it.
/// - `repr`: "dgli" (28 coordinates, 1/m), "normalized_border" (3 L values, metres) or
///   "image" (`image_size`² pixels, 0/1).
/// - `method`, `offset`, `eps`: as for `dgli`.
/// - `errors`: "raise" (default) raises `FeatureError` naming every file that failed;
///   "skip" leaves their rows out and lists them under "failures".
///
/// Returns a dict of R rows (frames of all files, in input order):
/// "recording" (R,) uint32 index into "files", "frame" (R,) uint32, "time" (R,) float64
/// seconds, "grasp_state" (R,) int8 (0 released, 1 left holds, 2 right, 3 both),
/// "features" (R, W) float64 (owned by numpy without a copy), "columns" (list of W
/// feature names), "files" (list of str), "failures" (list of (file, message) tuples).
#[pyfunction]
#[pyo3(signature = (paths, threads=None, *, repr="dgli", method="fd", offset=1, eps=None,
    image_size=64, errors="raise", all_formats=false))]
#[allow(clippy::too_many_arguments)]
pub fn extract_dgli<'py>(
    py: Python<'py>,
    paths: &Bound<'py, PyAny>,
    threads: Option<usize>,
    repr: &str,
    method: &str,
    offset: usize,
    eps: Option<f64>,
    image_size: usize,
    errors: &str,
    all_formats: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let raise = match errors {
        "raise" => true,
        "skip" => false,
        other => {
            return Err(PyValueError::new_err(format!(
                "errors must be \"raise\" or \"skip\", got {other:?}"
            )));
        }
    };
    if threads == Some(0) {
        return Err(PyValueError::new_err("threads must be at least 1"));
    }
    let inputs = path_list(paths)?;
    let mut opts = ExtractOptions {
        repr: parse_repr(repr)?,
        method: parse_method(method, eps)?,
        offset,
        threads,
        ..ExtractOptions::default()
    };
    opts.image.width = image_size;
    opts.image.height = image_size;
    let worker_opts = opts.clone();
    let files = expand(py, inputs, all_formats)?;
    let (table, failures) = py.detach(move || features::extract_dgli(&files, &worker_opts, || {}));
    if raise && !failures.is_empty() {
        let lines: Vec<String> = failures.iter().map(|f| f.error.clone()).collect();
        return Err(to_py(Failure::Feature(format!(
            "{} of {} files failed:\n{}",
            failures.len(),
            table.files.len(),
            lines.join("\n")
        ))));
    }
    let columns: Vec<String> =
        features::column_names(&table, &opts).split_off(features::META_COLUMNS);
    let rows = table.rows();
    let features = Array2::from_shape_vec((rows, table.width), table.features)
        .expect("the table holds rows x width features");
    let out = PyDict::new(py);
    out.set_item("recording", table.recording.into_pyarray(py))?;
    out.set_item("frame", table.frame.into_pyarray(py))?;
    out.set_item("time", table.time_s.into_pyarray(py))?;
    out.set_item("grasp_state", table.grasp_state.into_pyarray(py))?;
    out.set_item("features", features.into_pyarray(py))?;
    out.set_item("columns", columns)?;
    out.set_item("files", table.files)?;
    let failures: Vec<(String, String)> = failures.into_iter().map(|f| (f.file, f.error)).collect();
    out.set_item("failures", failures)?;
    Ok(out)
}

/// Ground-truth labels of every kept frame of many recordings (the same code and rows as
/// `clothtool label`): corrections removed, recordings that do not follow their intended
/// path excluded, the k-th released interval labelled with the k-th label of the path.
///
/// - `paths`: a path or a sequence of paths (see `collect_recordings`); the recording
///   ids are the same as `extract_dgli` gives the same paths.
/// - `min_grasp` (s, default 1.0), `min_travel` (fraction of the cloth's shorter side,
///   default 0.1): grasps below either are corrections. `still` (m, default 0.001): a
///   released frame moving less than this from the previous kept one is dropped.
///   `flat_frames` (default 7): frames kept in the flat interval.
/// - `labels`, `grasp_types`, `graph`: registry files (default: the built-in ones).
/// - `errors`: "raise" (default) raises `DatasetError` naming every unreadable file;
///   "skip" lists them under "failures".
/// - `signatures`: also label every row with the signature labeller (no training: the
///   registry label whose footprint, outline, aspect and layers are nearest to the
///   frame's), under "signature".
///
/// Returns a dict of R rows: "recording" (R,) uint32 index into "files", "frame" (R,)
/// uint32, "interval" (R,) uint32, "label" (list of R str), "files" (list of str),
/// "label_names" (the registry's labels in their fixed order), "excluded" (list of
/// (file, reason)), "failures" (list of (file, message)), "summary" (dict: recordings,
/// following, intervals, frames, corrections).
#[pyfunction]
#[pyo3(signature = (paths, *, min_grasp=None, min_travel=None, still=None, flat_frames=None,
    labels=None, grasp_types=None, graph=None, errors="raise", all_formats=false,
    signatures=false))]
#[allow(clippy::too_many_arguments)]
pub fn label_frames<'py>(
    py: Python<'py>,
    paths: &Bound<'py, PyAny>,
    min_grasp: Option<f64>,
    min_travel: Option<f64>,
    still: Option<f64>,
    flat_frames: Option<usize>,
    labels: Option<PathBuf>,
    grasp_types: Option<PathBuf>,
    graph: Option<PathBuf>,
    errors: &str,
    all_formats: bool,
    signatures: bool,
) -> PyResult<Bound<'py, PyDict>> {
    use clothtool::labels::{Summary, label_recordings, signature_labels_all};
    let raise = match errors {
        "raise" => true,
        "skip" => false,
        other => {
            return Err(PyValueError::new_err(format!(
                "errors must be \"raise\" or \"skip\", got {other:?}"
            )));
        }
    };
    let mut opts = dataset::GroundTruthOptions::default();
    for (name, given, slot) in [
        ("min_grasp", min_grasp, &mut opts.cleaning.min_grasp_s),
        ("min_travel", min_travel, &mut opts.cleaning.min_travel),
        ("still", still, &mut opts.still_m),
    ] {
        if let Some(v) = given {
            if !(v.is_finite() && v >= 0.0) {
                return Err(PyValueError::new_err(format!(
                    "{name} must be a non-negative number, got {v}"
                )));
            }
            *slot = v;
        }
    }
    if let Some(n) = flat_frames {
        opts.flat_frames = n;
    }
    let files = dataset::RegistryFiles {
        labels,
        grasp_types,
        graph,
    };
    let registry = py
        .detach(|| dataset::Registry::load(&files))
        .map_err(to_py)?;
    let inputs = path_list(paths)?;
    let found = expand(py, inputs, all_formats)?;
    let read = dataset::ReadOptions::default();
    let (results, summary, signature) = py.detach(|| {
        let results = label_recordings(&found, &read, &registry, &opts, || {});
        let summary = Summary::of(&found, &results);
        let signature = signatures.then(|| {
            let check = clothtool::state_check::StateCheckOptions::default();
            signature_labels_all(&found, &results, &read, &registry, &check)
        });
        (results, summary, signature)
    });
    if raise && !summary.failed.is_empty() {
        let lines: Vec<String> = summary.failed.iter().map(|(_, e)| e.clone()).collect();
        return Err(crate::errors::DatasetError::new_err(format!(
            "{} of {} files failed:\n{}",
            summary.failed.len(),
            summary.recordings,
            lines.join("\n")
        )));
    }
    let (mut recording, mut frame, mut interval, mut label) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::<String>::new());
    for (id, r) in results.iter().enumerate() {
        let Ok(gt) = r else { continue };
        let id = u32::try_from(id).expect("fewer than 2^32 input files");
        for f in &gt.frames {
            recording.push(id);
            frame.push(f.frame);
            interval.push(f.interval);
            label.push(f.label.clone());
        }
    }
    let out = PyDict::new(py);
    out.set_item("recording", recording.into_pyarray(py))?;
    out.set_item("frame", frame.into_pyarray(py))?;
    out.set_item("interval", interval.into_pyarray(py))?;
    out.set_item("label", label)?;
    if let Some(sig) = signature {
        let sig = sig.map_err(|e| to_py(Failure::Feature(e)))?;
        let flat: Vec<String> = sig.into_iter().flatten().collect();
        out.set_item("signature", flat)?;
    }
    let names: Vec<String> = found.iter().map(|p| p.display().to_string()).collect();
    out.set_item("files", names)?;
    let label_names: Vec<String> = registry
        .labels
        .names()
        .into_iter()
        .map(str::to_owned)
        .collect();
    out.set_item("label_names", label_names)?;
    let excluded: Vec<(String, String)> = summary
        .excluded
        .iter()
        .map(|(f, e)| (f.clone(), e.to_string()))
        .collect();
    out.set_item("excluded", excluded)?;
    out.set_item("failures", summary.failed.clone())?;
    let s = PyDict::new(py);
    s.set_item("recordings", summary.recordings)?;
    s.set_item("following", summary.following)?;
    s.set_item("intervals", summary.intervals)?;
    s.set_item("frames", summary.frames)?;
    s.set_item("corrections", summary.corrections)?;
    out.set_item("summary", s)?;
    Ok(out)
}

/// The labels a model file (`clothtool.learn.export_model`) predicts for the rows of
/// `features` ((R, W) float64, W the model's feature count), evaluated in Rust as
/// `clothtool serve --model` and `clothtool label --model` evaluate it. Returns a list of
/// R str.
///
/// Raises `ClothtoolError` naming the file and the JSON path of a bad entry, or when W is
/// not the model's feature count.
#[pyfunction]
pub fn forest_predict(
    py: Python<'_>,
    model: PathBuf,
    features: numpy::PyReadonlyArray2<'_, f64>,
) -> PyResult<Vec<String>> {
    let x = features.as_array().to_owned();
    py.detach(move || {
        let forest = clothtool::forest::Forest::load(&model)?;
        x.rows()
            .into_iter()
            .map(|row| {
                let row: Vec<f64> = row.iter().copied().collect();
                forest.predict_label(&row).map(str::to_owned)
            })
            .collect::<Result<Vec<_>, _>>()
    })
    .map_err(|e| crate::errors::ClothtoolError::new_err(e.to_string()))
}

/// Writes the label of every frame of `recording` beside it, atomically:
/// `<file name>.labels.csv` (columns recording, frame, time_s, label) and, for an `.mcap`
/// recording, `<file name>.labels.mcap` with a `/labels` channel (one JSON message per
/// frame at the frame's log time) that Foxglove shows with the recording. `frames`
/// ((R,) uint32) must be the recording's frame indices in order and `labels` (R str)
/// their labels. An existing labels file is refused unless `overwrite=True`; the
/// recording is never modified. `metadata` goes into the MCAP file's
/// `clothtool.labels` record. Returns the paths written.
///
/// Raises `FileExistsError`, `DatasetError` (the recording cannot be read) or
/// `ClothtoolError` (frames that do not match, a write that failed).
#[pyfunction]
#[pyo3(signature = (recording, frames, labels, *, overwrite=false, metadata=None))]
pub fn write_frame_labels(
    py: Python<'_>,
    recording: PathBuf,
    frames: Vec<u32>,
    labels: Vec<String>,
    overwrite: bool,
    metadata: Option<std::collections::BTreeMap<String, String>>,
) -> PyResult<Vec<String>> {
    use clothtool::label_files::{LabelFileError, LabelFileOptions, write_label_files};
    let opts = LabelFileOptions {
        overwrite,
        metadata: metadata.unwrap_or_default(),
        ..LabelFileOptions::default()
    };
    let written = py
        .detach(move || write_label_files(&recording, &frames, &labels, &opts))
        .map_err(|e| match e {
            LabelFileError::Exists { .. } => {
                pyo3::exceptions::PyFileExistsError::new_err(e.to_string())
            }
            LabelFileError::Dataset(e) => to_py(e),
            other => crate::errors::ClothtoolError::new_err(other.to_string()),
        })?;
    Ok(written.iter().map(|p| p.display().to_string()).collect())
}
