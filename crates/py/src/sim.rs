//! Simulated episodes: `Trace` (controller traces) and `simulate` (XPBD cloth driven by a
//! trace, recorded like a VR demonstration).

use std::path::PathBuf;

use clothtool::episode::{
    self, EpisodeConfig, HandSample, PinchMode, Trace, TraceSample, load_scene,
};
use dataset::TaskInfo;
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::dataset::{PyRecording, shaped, shaped_or};
use crate::errors::{Failure, to_py};

/// A controller trace: S samples of both controllers (0 left, 1 right) at strictly
/// increasing times. Between samples the simulator interpolates positions and triggers
/// linearly and rotations by slerp.
///
/// Build one with `Trace.read(path)` (JSON Lines, as `clothtool simulate --trace` reads),
/// `Trace.from_arrays(times, positions, ...)` or `Trace.builtin("corner_fold")`.
#[pyclass(name = "Trace", module = "clothtool", frozen)]
pub struct PyTrace {
    pub(crate) inner: Trace,
}

fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> Bound<'py, PyArrayDyn<T>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .expect("length matches the shape by construction")
        .into_pyarray(py)
}

impl PyTrace {
    fn hands(&self) -> impl Iterator<Item = &HandSample> {
        self.inner.samples().iter().flat_map(|s| s.hands.iter())
    }

    fn len(&self) -> usize {
        self.inner.samples().len()
    }
}

/// A scene by name (`napkin`, `tablecloth`, `drop`) or TOML path, optionally with the
/// cloth's placement randomised by `seed`.
fn scene_for(name: &str, seed: Option<u64>, max_offset: f32) -> PyResult<episode::NamedScene> {
    let mut named = load_scene(name).map_err(to_py)?;
    if let Some(seed) = seed {
        named.scene = named.scene.randomized(seed, max_offset);
    }
    Ok(named)
}

/// A built-in trace on `scene`, with the sequence code and path it demonstrates (from
/// the built-in registry).
fn builtin(name: &str, scene: &episode::NamedScene) -> PyResult<(Trace, String, Vec<String>)> {
    let demo = match name {
        "corner_fold" => episode::BuiltinDemo::CornerFold,
        "half_fold" => episode::BuiltinDemo::HalfFold,
        other => {
            return Err(PyValueError::new_err(format!(
                "built-in traces are \"corner_fold\" and \"half_fold\", got {other:?}"
            )));
        }
    };
    let registry = dataset::Registry::builtin().map_err(to_py)?;
    let (code, path) = demo.task(&registry).map_err(to_py)?;
    Ok((demo.trace(&scene.scene), code, path))
}

#[pymethods]
impl PyTrace {
    /// Reads a trace file: CSV for `.csv`, JSON Lines otherwise (one sample per line: `t`
    /// seconds, `left` / `right` with `pos`, `rot`, `trigger`, `grip`, `trackpad`, `mode`,
    /// `tracked`; docs/format-trace.md).
    ///
    /// Raises `TraceError` naming the line for a bad sample or time going backwards,
    /// `OSError`-like `TraceError` for a missing file.
    #[staticmethod]
    fn read(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let inner = py
            .detach(|| {
                let file =
                    std::fs::File::open(&path).map_err(|e| format!("{}: {e}", path.display()))?;
                clothtool::episode::TraceFormat::from_path(&path)
                    .read(std::io::BufReader::new(file))
                    .map_err(|e| format!("{}: {e}", path.display()))
            })
            .map_err(|msg| to_py(Failure::Trace(msg)))?;
        Ok(PyTrace { inner })
    }

    /// A trace from arrays (S samples; controller 0 left, 1 right):
    ///
    /// - `times` (S,) float64 seconds, strictly increasing;
    /// - `positions` (S, 2, 3) float32 metres (z up, table top at z = 0);
    /// - `orientations` (S, 2, 4) float32 quaternions x, y, z, w (default identity);
    /// - `triggers` (S, 2) float32 0..1 (default 0: open);
    /// - `buttons` (S, 2, 3) bool grip, trackpad, tracked (default: tracked only);
    /// - `line_pinch` (S, 2) bool: pinch a line of particles instead of one (default no).
    ///
    /// Raises `ValueError` for wrong shapes, `TraceError` for times that do not increase.
    #[staticmethod]
    #[pyo3(signature = (times, positions, *, orientations=None, triggers=None, buttons=None, line_pinch=None))]
    fn from_arrays(
        times: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        orientations: Option<&Bound<'_, PyAny>>,
        triggers: Option<&Bound<'_, PyAny>>,
        buttons: Option<&Bound<'_, PyAny>>,
        line_pinch: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let t: Vec<f64> = shaped("times", times, &[None], "(S,)")?;
        let s = Some(t.len());
        let pos: Vec<f32> = shaped("positions", positions, &[s, Some(2), Some(3)], "(S, 2, 3)")?;
        let rot: Vec<f32> = shaped_or(
            "orientations",
            orientations,
            &[s, Some(2), Some(4)],
            "(S, 2, 4)",
            &[0.0, 0.0, 0.0, 1.0],
        )?;
        let trig: Vec<f32> = shaped_or("triggers", triggers, &[s, Some(2)], "(S, 2)", &[0.0])?;
        let btn: Vec<bool> = shaped_or(
            "buttons",
            buttons,
            &[s, Some(2), Some(3)],
            "(S, 2, 3)",
            &[false, false, true],
        )?;
        let line: Vec<bool> =
            shaped_or("line_pinch", line_pinch, &[s, Some(2)], "(S, 2)", &[false])?;
        if let Some(bad) = t.iter().find(|x| !x.is_finite() || **x < 0.0) {
            return Err(PyValueError::new_err(format!(
                "times must be finite and non-negative seconds, got {bad}"
            )));
        }
        let samples = t
            .iter()
            .enumerate()
            .map(|(i, &ts)| TraceSample {
                t_ns: dataset::seconds_to_ns(ts),
                hands: std::array::from_fn(|k| {
                    let j = i * 2 + k;
                    HandSample {
                        position: std::array::from_fn(|x| pos[j * 3 + x]),
                        orientation: std::array::from_fn(|x| rot[j * 4 + x]),
                        trigger: trig[j],
                        grip: btn[j * 3],
                        trackpad: btn[j * 3 + 1],
                        tracked: btn[j * 3 + 2],
                        mode: if line[j] {
                            PinchMode::Line
                        } else {
                            PinchMode::Point
                        },
                    }
                }),
            })
            .collect();
        let inner = Trace::new(samples).map_err(|e| to_py(Failure::Trace(e.to_string())))?;
        Ok(PyTrace { inner })
    }

    /// A built-in scripted trace on a scene: `name` "corner_fold" (one hand folds corner
    /// c0 onto the centre) or "half_fold" (two hands fold edge c0-c1 onto c3-c2);
    /// `scene` and `seed` as for `simulate`.
    #[staticmethod]
    #[pyo3(signature = (name, scene="napkin", seed=None, *, max_offset=0.15))]
    fn builtin(name: &str, scene: &str, seed: Option<u64>, max_offset: f32) -> PyResult<Self> {
        let named = scene_for(scene, seed, max_offset)?;
        Ok(PyTrace {
            inner: builtin(name, &named)?.0,
        })
    }

    /// Writes the trace as JSON Lines, atomically (`Trace.read` reads it back exactly).
    fn write(&self, path: PathBuf) -> PyResult<()> {
        let write = || -> std::io::Result<()> {
            let mut file = dataset::AtomicFile::create(&path)?;
            self.inner.write(&mut file).map_err(std::io::Error::other)?;
            file.commit()
        };
        write().map_err(|e| to_py(Failure::Trace(format!("{}: {e}", path.display()))))
    }

    /// (S,) float64: sample times, seconds, as written (the episode starts at the first).
    #[getter]
    fn times<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f64>> {
        let t = self
            .inner
            .samples()
            .iter()
            .map(|s| s.t_ns as f64 * 1e-9)
            .collect();
        array(py, &[self.len()], t)
    }

    /// (S, 2, 3) float32: controller positions, metres.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        array(
            py,
            &[self.len(), 2, 3],
            self.hands().flat_map(|h| h.position).collect(),
        )
    }

    /// (S, 2, 4) float32: controller orientations, quaternions x, y, z, w.
    #[getter]
    fn orientations<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        array(
            py,
            &[self.len(), 2, 4],
            self.hands().flat_map(|h| h.orientation).collect(),
        )
    }

    /// (S, 2) float32: triggers, 0 open .. 1 closed.
    #[getter]
    fn triggers<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<f32>> {
        array(
            py,
            &[self.len(), 2],
            self.hands().map(|h| h.trigger).collect(),
        )
    }

    /// (S, 2, 3) bool: grip, trackpad, tracked.
    #[getter]
    fn buttons<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<bool>> {
        let b = self
            .hands()
            .flat_map(|h| [h.grip, h.trackpad, h.tracked])
            .collect();
        array(py, &[self.len(), 2, 3], b)
    }

    /// (S, 2) bool: line pinch (true) or point pinch (false).
    #[getter]
    fn line_pinch<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<bool>> {
        array(
            py,
            &[self.len(), 2],
            self.hands().map(|h| h.mode == PinchMode::Line).collect(),
        )
    }

    /// Time from the first sample to the last, seconds.
    #[getter]
    fn duration(&self) -> f64 {
        self.inner.duration_s()
    }

    fn __len__(&self) -> usize {
        self.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "<clothtool.Trace: {} samples over {:.2} s>",
            self.len(),
            self.duration()
        )
    }
}

/// Simulates an episode with the XPBD cloth solver and records it like a VR
/// demonstration (the same episode as `clothtool simulate`).
///
/// - `trace`: a `Trace`, the path of a JSON Lines trace file, "corner_fold" or
///   "half_fold" (built-in scripted folds on this scene), or None (no controllers: the
///   cloth settles).
/// - `scene`: "napkin", "tablecloth", "drop" or the path of a TOML scene file.
/// - `seed`: None keeps the scene's cloth placement; an int randomises the cloth's
///   position (±`max_offset` m) and yaw, deterministically per seed.
/// - `rate_hz`: recording rate; `duration`: seconds (default: the trace's length, 5 s
///   without one); `substeps` / `iterations` override the scene's solver settings.
///
/// Returns a `Recording` (positions (F, N, 3) float32, ...). Same inputs and seed give
/// bit-identical arrays. The GIL is released while the solver runs.
///
/// Raises `SimError` for an invalid scene or a diverged simulation, `TraceError` for a
/// bad trace file.
#[pyfunction]
#[pyo3(signature = (trace=None, scene="napkin", seed=None, *, max_offset=0.15, rate_hz=10.0,
    duration=None, substeps=None, iterations=None))]
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    py: Python<'_>,
    trace: Option<&Bound<'_, PyAny>>,
    scene: &str,
    seed: Option<u64>,
    max_offset: f32,
    rate_hz: f64,
    duration: Option<f64>,
    substeps: Option<u32>,
    iterations: Option<u32>,
) -> PyResult<PyRecording> {
    let mut named = scene_for(scene, seed, max_offset)?;
    if let Some(s) = substeps {
        named.scene.params.substeps = s;
    }
    if let Some(i) = iterations {
        named.scene.params.iterations = i;
    }
    let mut task = TaskInfo {
        seed,
        tags: vec![
            ("source".to_owned(), "clothtool python simulate".to_owned()),
            ("scene".to_owned(), scene.to_owned()),
        ],
        ..TaskInfo::default()
    };
    let trace: Option<Trace> = match trace {
        None => None,
        Some(t) => {
            if let Ok(t) = t.cast::<PyTrace>() {
                Some(t.get().inner.clone())
            } else if let Ok(name) = t.extract::<String>()
                && matches!(name.as_str(), "corner_fold" | "half_fold")
            {
                let (trace, sequence, path) = builtin(&name, &named)?;
                task.sequence = sequence;
                task.path = path;
                Some(trace)
            } else if let Ok(path) = t.extract::<PathBuf>() {
                Some(PyTrace::read(py, path)?.inner)
            } else {
                return Err(PyTypeError::new_err(
                    "trace must be a Trace, a trace file path, \"corner_fold\", \"half_fold\" or None",
                ));
            }
        }
    };
    let cfg = EpisodeConfig {
        rate_hz,
        duration_s: duration,
        cloth_name: named.name.clone(),
        task,
        ..EpisodeConfig::default()
    };
    let (recording, _summary) = py
        .detach(|| episode::record_episode(&named.scene, trace.as_ref(), &cfg))
        .map_err(to_py)?;
    PyRecording::from_recording(py, recording)
}
