//! `clothtool generate` from Python: the plan, one demonstration (a Dask task), the whole
//! job, and the manifest and summary of a job's rows (`clothtool::generate`).
//!
//! Every function takes the CLI's options under the CLI's names and defaults, so the same
//! options write the same files (names and bytes) and the same `manifest.csv` as
//! `clothtool generate`. A demonstration's report crosses to Python as a dict (a "row":
//! the manifest's columns plus what the summary needs) and comes back the same way, so
//! rows made on Dask workers give the same manifest and summary as one local run.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use clothtool::episode::{NamedScene, load_scene};
use clothtool::generate::{self, DemoReport, DemoSpec, GenerateOptions};
use clothtool::guard::{Role, check_outputs};
use dataset::{Format, Registry, RegistryFiles};
use pyo3::exceptions::{PyIndexError, PyNotADirectoryError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use crate::errors::to_py;

/// Most demonstrations one call may plan (the CLI's limit, `src/cli/generate.rs`).
const MAX_DEMOS: u64 = 100_000;

/// The manifest's file name in the output directory (as the CLI writes it).
const MANIFEST: &str = "manifest.csv";

/// The options every function takes, as given (the CLI's flags under their names).
struct Args<'a> {
    reps: i64,
    extra: i64,
    seed: i128,
    format: &'a str,
    randomize_pose: bool,
    count: i64,
    scene: &'a str,
    rate: f64,
    labels: Option<PathBuf>,
    grasp_types: Option<PathBuf>,
    graph: Option<PathBuf>,
}

/// The options checked, with everything they name loaded and the plan made.
struct Job {
    opts: GenerateOptions,
    registry: Registry,
    files: RegistryFiles,
    /// The `scene` argument, and the scene it names.
    scene_arg: String,
    scene: NamedScene,
    specs: Vec<DemoSpec>,
}

/// A count argument: a non-negative integer that fits `u32`.
fn count(name: &str, value: i64) -> PyResult<u32> {
    u32::try_from(value).map_err(|_| {
        PyValueError::new_err(format!(
            "{name} must be a non-negative integer (at most {}), got {value}",
            u32::MAX
        ))
    })
}

fn parse_format(format: &str) -> PyResult<Format> {
    match format {
        "xml" => Ok(Format::Xml),
        "mcap" => Ok(Format::Mcap),
        other => Err(PyValueError::new_err(format!(
            "format must be \"xml\" or \"mcap\", got {other:?}"
        ))),
    }
}

/// Checks the options as the CLI does, loads the registry and the scene, and plans.
fn job(py: Python<'_>, args: Args<'_>) -> PyResult<Job> {
    let reps = count("reps", args.reps)?;
    let extra = count("extra", args.extra)?;
    let n = count("count", args.count)?;
    let seed = u64::try_from(args.seed).map_err(|_| {
        PyValueError::new_err(format!(
            "seed must be an integer from 0 to {}, got {}",
            u64::MAX,
            args.seed
        ))
    })?;
    let format = parse_format(args.format)?;
    if !(args.rate.is_finite() && args.rate > 0.0) {
        return Err(PyValueError::new_err(format!(
            "rate must be a positive number of Hz, got {}",
            args.rate
        )));
    }
    let files = RegistryFiles {
        labels: args.labels,
        grasp_types: args.grasp_types,
        graph: args.graph,
    };
    let registry = py.detach(|| Registry::load(&files)).map_err(to_py)?;
    let total = if args.randomize_pose {
        u64::from(n)
    } else {
        u64::from(reps) * registry.sequences().len() as u64 + u64::from(extra)
    };
    if total > MAX_DEMOS {
        return Err(PyValueError::new_err(format!(
            "{total} demonstrations, over the limit of {MAX_DEMOS} per run"
        )));
    }
    let opts = GenerateOptions {
        reps,
        extra,
        seed,
        format,
        randomize_pose: args.randomize_pose.then_some(n),
        rate_hz: args.rate,
    };
    let scene = py.detach(|| load_scene(args.scene)).map_err(to_py)?;
    let specs = generate::plan(&registry, &opts).map_err(to_py)?;
    Ok(Job {
        opts,
        registry,
        files,
        scene_arg: args.scene.to_owned(),
        scene,
        specs,
    })
}

/// Refuses an output directory that is a file or an input, and outputs (every recording
/// of the plan, the manifest) that are inputs (the scene file, the registry files),
/// before anything is written.
fn check_out(out: &Path, job: &Job) -> PyResult<()> {
    let mut inputs = Vec::new();
    if clothtool::episode::builtin_scene(&job.scene_arg).is_none() {
        inputs.push(Role::new("scene", Path::new(&job.scene_arg)));
    }
    for (name, path) in [
        ("labels", &job.files.labels),
        ("grasp_types", &job.files.grasp_types),
        ("graph", &job.files.graph),
    ] {
        if let Some(p) = path {
            inputs.push(Role::new(name, p));
        }
    }
    let manifest = out.join(MANIFEST);
    let recordings: Vec<PathBuf> = job
        .specs
        .iter()
        .map(|s| out.join(s.file_name(job.opts.format)))
        .collect();
    let mut outputs = vec![Role::new("out", out), Role::new("the manifest", &manifest)];
    outputs.extend(recordings.iter().map(|p| Role::new("the recording", p)));
    check_outputs(&inputs, &outputs).map_err(|e| PyValueError::new_err(e.to_string()))?;
    if out.exists() && !out.is_dir() {
        return Err(PyNotADirectoryError::new_err(format!(
            "out {}: not a directory (a file is there)",
            out.display()
        )));
    }
    Ok(())
}

/// [`check_out`], then creates `out` (and its parents) if missing.
fn prepare_out(out: &Path, job: &Job) -> PyResult<()> {
    check_out(out, job)?;
    std::fs::create_dir_all(out)
        .map_err(|e| PyOSError::new_err(format!("creating {}: {e}", out.display())))
}

/// One planned demonstration as a dict.
fn spec_dict<'py>(
    py: Python<'py>,
    spec: &DemoSpec,
    format: Format,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("index", spec.index)?;
    d.set_item("file", spec.file_name(format))?;
    d.set_item("sequence", spec.sequence_no)?;
    d.set_item("codes", spec.codes.join("_"))?;
    d.set_item("path", spec.path.join(">"))?;
    d.set_item("seed", spec.seed)?;
    d.set_item("repetition", spec.repetition)?;
    d.set_item("grasps", spec.grasps.clone())?;
    d.set_item("folds", spec.folds.clone())?;
    match spec.pose {
        Some((offset, yaw)) => {
            let pose = PyDict::new(py);
            pose.set_item("offset", offset.to_vec())?;
            pose.set_item("yaw", yaw)?;
            d.set_item("pose", pose)?;
        }
        None => d.set_item("pose", py.None())?,
    }
    Ok(d)
}

/// One demonstration's row: the manifest's columns (`corrected` is `None` for a file
/// kept from an earlier run, `reached` too when that file could not be checked, as they
/// are empty in the manifest) and the report.
fn row<'py>(
    py: Python<'py>,
    spec: &DemoSpec,
    report: &DemoReport,
    format: Format,
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("file", spec.file_name(format))?;
    d.set_item("sequence", spec.sequence_no)?;
    d.set_item("codes", spec.codes.join("_"))?;
    d.set_item("path", spec.path.join(">"))?;
    d.set_item("seed", spec.seed)?;
    d.set_item("repetition", spec.repetition)?;
    d.set_item("corrected", (!report.skipped).then_some(report.corrected))?;
    d.set_item("reached", report.reached_known())?;
    d.set_item("recording", report.file.display().to_string())?;
    d.set_item("skipped", report.skipped)?;
    d.set_item("duration", report.duration_s)?;
    d.set_item("error", report.error.clone())?;
    d.set_item("missed", report.missed())?;
    let manipulations = PyList::empty(py);
    for (grasp, label, reached, check) in &report.manipulations {
        let m = PyDict::new(py);
        m.set_item("grasp", grasp)?;
        m.set_item("label", label)?;
        m.set_item("reached", *reached)?;
        m.set_item("check", check)?;
        manipulations.append(m)?;
    }
    d.set_item("manipulations", manipulations)?;
    Ok(d)
}

/// `rows[k][key]`, with an error naming both when it is missing or of the wrong type.
fn field<'py, T: for<'a> FromPyObject<'a, 'py>>(
    row: &Bound<'py, PyAny>,
    k: usize,
    key: &str,
) -> PyResult<T> {
    let value = row.get_item(key).map_err(|_| {
        PyValueError::new_err(format!(
            "rows[{k}] has no {key:?} (rows must come from generate or generate_one)"
        ))
    })?;
    value.extract::<T>().map_err(|_| {
        PyValueError::new_err(format!("rows[{k}][{key:?}] has the wrong type: {value}"))
    })
}

/// The report behind `rows[k]` (a dict from `generate` or `generate_one`), with its file
/// in `out` as the CLI's reports have it, and the row's file name.
fn report_of(row: &Bound<'_, PyAny>, k: usize, out: &Path) -> PyResult<(String, DemoReport)> {
    let file: String = field(row, k, "file")?;
    let mut manipulations = Vec::new();
    let ms: Vec<Bound<'_, PyAny>> = field(row, k, "manipulations")?;
    for m in &ms {
        manipulations.push((
            field(m, k, "grasp")?,
            field(m, k, "label")?,
            field(m, k, "reached")?,
            field(m, k, "check")?,
        ));
    }
    let corrected: Option<bool> = field(row, k, "corrected")?;
    let report = DemoReport {
        file: out.join(&file),
        skipped: field(row, k, "skipped")?,
        manipulations,
        corrected: corrected.unwrap_or(false),
        duration_s: field(row, k, "duration")?,
        error: field(row, k, "error")?,
    };
    Ok((file, report))
}

/// A pool of `threads` workers, or `None` for rayon's global pool.
fn pool(threads: Option<usize>) -> PyResult<Option<rayon::ThreadPool>> {
    match threads {
        None => Ok(None),
        Some(0) => Err(PyValueError::new_err("threads must be at least 1")),
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build()
            .map(Some)
            .map_err(|e| PyOSError::new_err(format!("threads={n}: {e}"))),
    }
}

fn in_pool<T: Send>(pool: Option<&rayon::ThreadPool>, work: impl FnOnce() -> T + Send) -> T {
    match pool {
        Some(p) => p.install(work),
        None => work(),
    }
}

/// Writes `text` to Python's `sys.stderr` (from any thread; takes the GIL). Progress is
/// best effort: a failing `sys.stderr` does not stop the job.
fn write_stderr(text: &str) {
    Python::attach(|py| {
        let _ = py
            .import("sys")
            .and_then(|sys| sys.getattr("stderr"))
            .and_then(|err| err.call_method1("write", (text,)));
    });
}

/// The demonstrations `generate` (and `clothtool generate`) would make with these
/// options, in file order, without running them. Every option is checked and every file
/// it names is read, so a bad option fails here; with `out`, the output checks of
/// `generate` run too (nothing is created). Returns a list of dicts: "index" (position in
/// the job, the argument of `generate_one`), "file" (name in the output directory),
/// "sequence" (number in the graph's order), "codes" (grasp codes joined by "_"), "path"
/// (labels joined by ">"), "seed", "repetition", "grasps" and "folds" (list of str, one
/// per manipulation), "pose" (None, or with `randomize_pose` a dict: "offset" [x, y] m
/// and "yaw" rad).
///
/// Options as for `generate`. Raises `ValueError` for a bad option (or an output that is
/// an input), `NotADirectoryError` when `out` is a file, `DatasetError` for a bad
/// registry file, `SimError` for a bad scene file, `ClothtoolError` for a graph the
/// demonstrator cannot make.
#[pyfunction]
#[pyo3(signature = (out=None, *, reps=3, extra=66, seed=0, format="xml", randomize_pose=false,
    count=81, scene="napkin", rate=10.0, labels=None, grasp_types=None, graph=None))]
#[allow(clippy::too_many_arguments)]
pub fn generate_plan<'py>(
    py: Python<'py>,
    out: Option<PathBuf>,
    reps: i64,
    extra: i64,
    seed: i128,
    format: &str,
    randomize_pose: bool,
    count: i64,
    scene: &str,
    rate: f64,
    labels: Option<PathBuf>,
    grasp_types: Option<PathBuf>,
    graph: Option<PathBuf>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let args = Args {
        reps,
        extra,
        seed,
        format,
        randomize_pose,
        count,
        scene,
        rate,
        labels,
        grasp_types,
        graph,
    };
    let job = job(py, args)?;
    if let Some(out) = &out {
        check_out(out, &job)?;
    }
    job.specs
        .iter()
        .map(|s| spec_dict(py, s, job.opts.format))
        .collect()
}

/// `clothtool generate --out OUT ...`: human-like demonstrations of every sequence of the
/// state graph, one recording each, written into `out` (created if missing) with
/// `manifest.csv`: the same files (names and bytes) as the CLI with the same options, and
/// the same defaults. Files already in `out` are kept and not made again (resume; every
/// file is written atomically, so one that exists is complete). Runs on all cores (or
/// `threads`) with the GIL released; the files do not depend on `threads`.
///
/// - `reps`: demonstrations of every sequence; `extra`: more, spread over the sequences
///   made with point grasps only; `seed`: seed of every random draw.
/// - `format`: "xml" or "mcap".
/// - `randomize_pose`: the cloth at a random position and yaw on the table, `count`
///   demonstrations of sequences drawn at random (instead of `reps` and `extra`).
/// - `scene`: a built-in scene name or a TOML scene file; `rate`: recording rate, Hz.
/// - `threads`: worker threads (default: all cores, or `RAYON_NUM_THREADS`).
/// - `progress`: write "k/N demonstrations" to `sys.stderr` as they finish.
/// - `labels`, `grasp_types`, `graph`: registry files (default: the built-in ones).
///
/// Returns one dict per demonstration, in file order: the manifest's columns "file",
/// "sequence", "codes", "path", "seed", "repetition", "corrected", "reached" (for a file
/// kept from an earlier run "corrected" is None and "reached" its recording's state
/// check, None if it could not be checked, as in the manifest), "missed" (the state
/// check's words for each manipulation that missed, or the error; "" if every state was
/// reached), and "recording" (the
/// file's path), "skipped", "duration" (simulated seconds), "error" (why it failed and
/// wrote nothing, or why a kept file could not be checked, or None), "manipulations"
/// (list of dicts: "grasp",
/// "label", "reached", "check"). `generate_summary(rows)` gives the CLI's summary.
///
/// Raises as `generate_plan`. A demonstration that fails (the solver diverged) does not
/// raise: its row says why, and the others go on.
#[pyfunction]
#[pyo3(signature = (out, *, reps=3, extra=66, seed=0, format="xml", randomize_pose=false,
    count=81, scene="napkin", rate=10.0, threads=None, progress=false, labels=None,
    grasp_types=None, graph=None))]
#[pyo3(name = "generate")]
#[allow(clippy::too_many_arguments)]
pub fn generate_all<'py>(
    py: Python<'py>,
    out: PathBuf,
    reps: i64,
    extra: i64,
    seed: i128,
    format: &str,
    randomize_pose: bool,
    count: i64,
    scene: &str,
    rate: f64,
    threads: Option<usize>,
    progress: bool,
    labels: Option<PathBuf>,
    grasp_types: Option<PathBuf>,
    graph: Option<PathBuf>,
) -> PyResult<Vec<Bound<'py, PyDict>>> {
    let args = Args {
        reps,
        extra,
        seed,
        format,
        randomize_pose,
        count,
        scene,
        rate,
        labels,
        grasp_types,
        graph,
    };
    let job = job(py, args)?;
    let pool = pool(threads)?;
    prepare_out(&out, &job)?;
    let total = job.specs.len();
    let done = AtomicUsize::new(0);
    let tick = || {
        let k = done.fetch_add(1, Ordering::Relaxed) + 1;
        if progress {
            let end = if k == total { "\n" } else { "" };
            write_stderr(&format!(
                "\rclothtool generate: {k}/{total} demonstrations{end}"
            ));
        }
    };
    let reports = py.detach(|| {
        in_pool(pool.as_ref(), || {
            generate::run_all(
                &job.scene,
                &job.specs,
                &job.registry,
                &job.opts,
                &out,
                &tick,
            )
        })
    });
    write_manifest(py, &out, &job, &reports)?;
    job.specs
        .iter()
        .zip(&reports)
        .map(|(s, r)| row(py, s, r, job.opts.format))
        .collect()
}

/// `out/manifest.csv`, atomically (`dataset::AtomicFile`), as the CLI writes it.
fn write_manifest(
    py: Python<'_>,
    out: &Path,
    job: &Job,
    reports: &[DemoReport],
) -> PyResult<PathBuf> {
    use std::io::Write as _;
    let path = out.join(MANIFEST);
    let text = generate::manifest(&job.specs, reports, job.opts.format);
    py.detach(|| -> std::io::Result<()> {
        let mut f = dataset::AtomicFile::create(&path)?;
        f.write_all(text.as_bytes())?;
        f.commit()
    })
    .map_err(|e| PyOSError::new_err(format!("writing {}: {e}", path.display())))?;
    Ok(path)
}

/// One demonstration of the plan (`generate_plan(...)[index]`), made and written into
/// `out` (created if missing) exactly as `generate` makes it, with the GIL released: one
/// Dask task of `clothtool.dask.generate`. A file already there is kept and not made
/// again. Options as for `generate`; every call of one job must get the same options.
/// Returns the demonstration's row (see `generate`); `write_generate_manifest` writes the
/// job's manifest from all of them.
///
/// Raises `IndexError` when `index` is not in the plan, otherwise as `generate_plan`.
#[pyfunction]
#[pyo3(signature = (out, index, *, reps=3, extra=66, seed=0, format="xml", randomize_pose=false,
    count=81, scene="napkin", rate=10.0, threads=None, labels=None, grasp_types=None,
    graph=None))]
#[allow(clippy::too_many_arguments)]
pub fn generate_one<'py>(
    py: Python<'py>,
    out: PathBuf,
    index: usize,
    reps: i64,
    extra: i64,
    seed: i128,
    format: &str,
    randomize_pose: bool,
    count: i64,
    scene: &str,
    rate: f64,
    threads: Option<usize>,
    labels: Option<PathBuf>,
    grasp_types: Option<PathBuf>,
    graph: Option<PathBuf>,
) -> PyResult<Bound<'py, PyDict>> {
    let args = Args {
        reps,
        extra,
        seed,
        format,
        randomize_pose,
        count,
        scene,
        rate,
        labels,
        grasp_types,
        graph,
    };
    let job = job(py, args)?;
    let pool = pool(threads)?;
    let n = job.specs.len();
    if index >= n {
        return Err(PyIndexError::new_err(format!(
            "index {index} is not in the plan, which has {n} demonstrations"
        )));
    }
    prepare_out(&out, &job)?;
    let one = &job.specs[index..=index];
    let reports = py.detach(|| {
        in_pool(pool.as_ref(), || {
            generate::run_all(&job.scene, one, &job.registry, &job.opts, &out, &|| {})
        })
    });
    row(py, &one[0], &reports[0], job.opts.format)
}

/// Writes `out/manifest.csv` (atomically) for a job whose demonstrations were made one by
/// one (`generate_one`, on Dask workers): `rows` are their rows in plan order, one per
/// demonstration of the plan, and the options must be the job's. The manifest is byte
/// for byte the one `generate` writes for the same files. Returns its path (str).
///
/// Raises `ValueError` when `rows` do not match the plan (naming the first row that does
/// not), otherwise as `generate_plan`.
#[pyfunction]
#[pyo3(signature = (out, rows, *, reps=3, extra=66, seed=0, format="xml", randomize_pose=false,
    count=81, scene="napkin", rate=10.0, labels=None, grasp_types=None, graph=None))]
#[allow(clippy::too_many_arguments)]
pub fn write_generate_manifest(
    py: Python<'_>,
    out: PathBuf,
    rows: &Bound<'_, PyAny>,
    reps: i64,
    extra: i64,
    seed: i128,
    format: &str,
    randomize_pose: bool,
    count: i64,
    scene: &str,
    rate: f64,
    labels: Option<PathBuf>,
    grasp_types: Option<PathBuf>,
    graph: Option<PathBuf>,
) -> PyResult<String> {
    let args = Args {
        reps,
        extra,
        seed,
        format,
        randomize_pose,
        count,
        scene,
        rate,
        labels,
        grasp_types,
        graph,
    };
    let job = job(py, args)?;
    prepare_out(&out, &job)?;
    let named = rows
        .try_iter()?
        .enumerate()
        .map(|(k, r)| report_of(&r?, k, &out))
        .collect::<PyResult<Vec<_>>>()?;
    if named.len() != job.specs.len() {
        return Err(PyValueError::new_err(format!(
            "{} rows for a plan of {} demonstrations",
            named.len(),
            job.specs.len()
        )));
    }
    for (k, (spec, (file, _))) in job.specs.iter().zip(&named).enumerate() {
        let want = spec.file_name(job.opts.format);
        if *file != want {
            return Err(PyValueError::new_err(format!(
                "rows[{k}] is {file}, the plan's demonstration {k} is {want} \
                 (rows must be in plan order, made with the same options)"
            )));
        }
    }
    let reports: Vec<DemoReport> = named.into_iter().map(|(_, r)| r).collect();
    let path = write_manifest(py, &out, &job, &reports)?;
    Ok(path.display().to_string())
}

/// The CLI's summary of a job's rows (from `generate` or `generate_one`): a Markdown
/// table per grasp type (manipulations made, share that reached the intended label),
/// then demonstrations made and skipped, reached, corrected, mean duration, and a line
/// per missed manipulation and per failed demonstration. Returns a str.
#[pyfunction]
pub fn generate_summary(rows: &Bound<'_, PyAny>) -> PyResult<String> {
    let mut reports = Vec::new();
    for (k, r) in rows.try_iter()?.enumerate() {
        let r = r?;
        let (_, mut report) = report_of(&r, k, Path::new(""))?;
        report.file = field(&r, k, "recording")?;
        reports.push(report);
    }
    Ok(generate::summary(&reports))
}
