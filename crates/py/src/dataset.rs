//! Recordings: `read`, `write`, `iter_frames`, and the `Recording` / `Frame` classes.
//!
//! A recording crosses to Python as columns: one numpy array per frame field, the frame
//! axis first. The header crosses as a dict (its serde form, minus the triangles, which
//! get their own array).

use std::path::PathBuf;
use std::sync::Mutex;

use dataset::{
    Controller, Frame, FrameSource, GRASP_POINTS, GraspPointState, Header, Holder, ReadOptions,
};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArray, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::errors::to_py;

/// The per-frame fields of a recording as flat, frame-major columns.
#[derive(Default)]
struct Columns {
    frames: usize,
    particles: usize,
    index: Vec<u32>,
    t_ns: Vec<u64>,
    times: Vec<f64>,
    positions: Vec<f32>,
    controller_positions: Vec<f32>,
    controller_orientations: Vec<f32>,
    triggers: Vec<f32>,
    buttons: Vec<bool>,
    trackpad_axes: Vec<f32>,
    grasp_positions: Vec<f32>,
    grasp_orientations: Vec<f32>,
    grasped: Vec<i8>,
}

impl Columns {
    fn push(&mut self, f: &Frame) {
        self.frames += 1;
        self.particles = f.positions.len();
        self.index.push(f.index);
        self.t_ns.push(f.t_ns);
        self.times.push(f.time_s());
        self.positions.extend(f.positions.iter().flatten());
        for c in &f.controllers {
            self.controller_positions.extend(c.position);
            self.controller_orientations.extend(c.orientation);
            self.triggers.push(c.trigger);
            self.buttons.extend([c.grip, c.trackpad, c.tracked]);
            self.trackpad_axes.extend(c.trackpad_axis);
        }
        for g in &f.grasp_points {
            self.grasp_positions.extend(g.position);
            self.grasp_orientations.extend(g.orientation);
            self.grasped.push(g.holder.code());
        }
    }
}

/// A numpy array owning `data` (no copy), with shape `lead ++ rest`.
fn array<'py, T: numpy::Element>(
    py: Python<'py>,
    lead: &[usize],
    rest: &[usize],
    data: Vec<T>,
) -> Py<PyArrayDyn<T>> {
    let shape: Vec<usize> = lead.iter().chain(rest).copied().collect();
    ArrayD::from_shape_vec(IxDyn(&shape), data)
        .expect("column length matches its shape by construction")
        .into_pyarray(py)
        .unbind()
}

/// All the arrays of a recording (frame axis first) or of one frame (no frame axis).
struct Arrays {
    index: Py<PyArrayDyn<u32>>,
    t_ns: Py<PyArrayDyn<u64>>,
    times: Py<PyArrayDyn<f64>>,
    positions: Py<PyArrayDyn<f32>>,
    controller_positions: Py<PyArrayDyn<f32>>,
    controller_orientations: Py<PyArrayDyn<f32>>,
    triggers: Py<PyArrayDyn<f32>>,
    buttons: Py<PyArrayDyn<bool>>,
    trackpad_axes: Py<PyArrayDyn<f32>>,
    grasp_positions: Py<PyArrayDyn<f32>>,
    grasp_orientations: Py<PyArrayDyn<f32>>,
    grasped: Py<PyArrayDyn<i8>>,
}

impl Arrays {
    /// `batch`: keep the frame axis (a recording) or drop it (one frame).
    fn new(py: Python<'_>, c: Columns, batch: bool) -> Self {
        let lead: &[usize] = if batch { &[c.frames] } else { &[] };
        let n = c.particles;
        Arrays {
            index: array(py, lead, &[], c.index),
            t_ns: array(py, lead, &[], c.t_ns),
            times: array(py, lead, &[], c.times),
            positions: array(py, lead, &[n, 3], c.positions),
            controller_positions: array(py, lead, &[2, 3], c.controller_positions),
            controller_orientations: array(py, lead, &[2, 4], c.controller_orientations),
            triggers: array(py, lead, &[2], c.triggers),
            buttons: array(py, lead, &[2, 3], c.buttons),
            trackpad_axes: array(py, lead, &[2, 2], c.trackpad_axes),
            grasp_positions: array(py, lead, &[GRASP_POINTS, 3], c.grasp_positions),
            grasp_orientations: array(py, lead, &[GRASP_POINTS, 4], c.grasp_orientations),
            grasped: array(py, lead, &[GRASP_POINTS], c.grasped),
        }
    }
}

/// The header as a Python dict, without `cloth.triangles` (returned separately).
fn header_to_dict<'py>(py: Python<'py>, header: &Header) -> PyResult<Bound<'py, PyAny>> {
    let mut value = serde_json::to_value(header).expect("a header always serialises");
    if let Some(cloth) = value.get_mut("cloth").and_then(|c| c.as_object_mut()) {
        cloth.remove("triangles");
    }
    let json = py.import("json")?;
    json.call_method1("loads", (value.to_string(),))
}

/// The header from its dict form plus the triangle array.
fn header_from_dict(dict: &Bound<'_, PyAny>, triangles: Vec<[u32; 3]>) -> PyResult<Header> {
    let py = dict.py();
    let text: String = py
        .import("json")?
        .call_method1("dumps", (dict,))?
        .extract()?;
    let mut value: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| PyValueError::new_err(format!("header is not valid JSON: {e}")))?;
    let cloth = value
        .get_mut("cloth")
        .and_then(|c| c.as_object_mut())
        .ok_or_else(|| PyValueError::new_err("header needs a 'cloth' dict"))?;
    cloth.insert(
        "triangles".into(),
        serde_json::to_value(triangles).expect("integers serialise"),
    );
    serde_json::from_value(value).map_err(|e| PyValueError::new_err(format!("invalid header: {e}")))
}

/// A whole recording as numpy arrays, frame axis first.
///
/// Attributes (F frames, N particles, T triangles):
///
/// - `header`: dict, the recording header (cloth, grasp points, task, rates, units); the
///   triangles are in `triangles`, not in the dict.
/// - `index` (F,) uint32: frame indices. `t_ns` (F,) uint64: time, nanoseconds (exact).
/// - `times` (F,) float64: time, seconds.
/// - `positions` (F, N, 3) float32: particle positions, metres.
/// - `controller_positions` (F, 2, 3) float32, `controller_orientations` (F, 2, 4) float32
///   quaternions x, y, z, w; controller 0 is left, 1 right.
/// - `triggers` (F, 2) float32 in 0..1; `buttons` (F, 2, 3) bool: grip, trackpad, tracked;
///   `trackpad_axes` (F, 2, 2) float32 in -1..1.
/// - `grasp_positions` (F, 8, 3) float32, `grasp_orientations` (F, 8, 4) float32.
/// - `grasped` (F, 8) int8: who holds each grasp point, 0 none, 1 left, 2 right.
/// - `triangles` (T, 3) uint32: particle indices.
///
/// Build one from arrays with `Recording(header, positions, ...)`; missing fields get idle
/// defaults (times 0.1 s apart, untracked controllers, nothing grasped).
#[pyclass(name = "Recording", module = "clothtool", frozen)]
pub struct PyRecording {
    header: Py<PyAny>,
    arrays: Arrays,
    triangles: Py<PyArrayDyn<u32>>,
    frames: usize,
    particles: usize,
}

/// One `#[pymethods]` block: an array getter per listed field of `self.arrays`, then the
/// methods written out after the braces.
macro_rules! methods_with_getters {
    ($ty:ident { $($(#[$doc:meta])* $name:ident: $elem:ty),* $(,)? } $($rest:tt)*) => {
        #[pymethods]
        impl $ty {
            $(
                $(#[$doc])*
                #[getter]
                fn $name<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<$elem>> {
                    self.arrays.$name.bind(py).clone()
                }
            )*
            $($rest)*
        }
    };
}

/// An array argument converted to `T`, with its shape checked against `expected` (`None`
/// entries are free); the error names the argument and the expected shape.
pub(crate) fn shaped<'py, T: numpy::Element + Copy>(
    name: &str,
    value: &Bound<'py, PyAny>,
    expected: &[Option<usize>],
    shape_text: &str,
) -> PyResult<Vec<T>> {
    let py = value.py();
    let type_error = || {
        PyTypeError::new_err(format!(
            "{name} must be an array of shape {shape_text} convertible to {}",
            std::any::type_name::<T>()
        ))
    };
    let arr = py
        .import("numpy")?
        .call_method1("asarray", (value, numpy::dtype::<T>(py)))
        .map_err(|_| type_error())?
        .cast_into::<PyArrayDyn<T>>()
        .map_err(|_| type_error())?
        .readonly();
    let shape = arr.shape();
    let ok = shape.len() == expected.len()
        && shape
            .iter()
            .zip(expected)
            .all(|(&s, e)| e.is_none_or(|e| e == s));
    if !ok {
        return Err(PyValueError::new_err(format!(
            "{name} must have shape {shape_text}, got {}",
            crate::dgli::shape_text(shape)
        )));
    }
    Ok(arr.as_array().iter().copied().collect())
}

/// The optional array `value`, or `default` repeated when it is `None`.
pub(crate) fn shaped_or<'py, T: numpy::Element + Copy>(
    name: &str,
    value: Option<&Bound<'py, PyAny>>,
    expected: &[Option<usize>],
    shape_text: &str,
    default: &[T],
) -> PyResult<Vec<T>> {
    match value {
        Some(v) => shaped(name, v, expected, shape_text),
        None => {
            let per: usize = expected[1..].iter().map(|e| e.unwrap_or(1)).product();
            let frames = expected[0].unwrap_or(0);
            Ok(default.iter().copied().cycle().take(frames * per).collect())
        }
    }
}

methods_with_getters! { PyRecording {
    /// (F,) uint32: frame indices.
    index: u32,
    /// (F,) uint64: time since the start, nanoseconds (exact).
    t_ns: u64,
    /// (F,) float64: time since the start, seconds.
    times: f64,
    /// (F, N, 3) float32: particle positions, metres.
    positions: f32,
    /// (F, 2, 3) float32: controller positions (0 left, 1 right), metres.
    controller_positions: f32,
    /// (F, 2, 4) float32: controller orientations, quaternions x, y, z, w.
    controller_orientations: f32,
    /// (F, 2) float32: analog triggers, 0 released .. 1 pressed.
    triggers: f32,
    /// (F, 2, 3) bool: grip, trackpad, tracked.
    buttons: bool,
    /// (F, 2, 2) float32: trackpad touch positions, -1..1.
    trackpad_axes: f32,
    /// (F, 8, 3) float32: grasp point positions, metres.
    grasp_positions: f32,
    /// (F, 8, 4) float32: grasp point orientations, quaternions x, y, z, w.
    grasp_orientations: f32,
    /// (F, 8) int8: who holds each grasp point, 0 none, 1 left, 2 right.
    grasped: i8,
}
    /// Builds a recording from arrays; see the class docstring for dtypes and shapes.
    /// Arrays are converted to the documented dtype (copied).
    #[new]
    #[pyo3(signature = (header, positions, *, times=None, t_ns=None, index=None, triangles=None,
        controller_positions=None, controller_orientations=None, triggers=None, buttons=None,
        trackpad_axes=None, grasp_positions=None, grasp_orientations=None, grasped=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        header: &Bound<'_, PyAny>,
        positions: &Bound<'_, PyAny>,
        times: Option<&Bound<'_, PyAny>>,
        t_ns: Option<&Bound<'_, PyAny>>,
        index: Option<&Bound<'_, PyAny>>,
        triangles: Option<&Bound<'_, PyAny>>,
        controller_positions: Option<&Bound<'_, PyAny>>,
        controller_orientations: Option<&Bound<'_, PyAny>>,
        triggers: Option<&Bound<'_, PyAny>>,
        buttons: Option<&Bound<'_, PyAny>>,
        trackpad_axes: Option<&Bound<'_, PyAny>>,
        grasp_positions: Option<&Bound<'_, PyAny>>,
        grasp_orientations: Option<&Bound<'_, PyAny>>,
        grasped: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let pos_shape = positions
            .cast::<PyUntypedArray>()
            .map(|a| a.shape().to_vec())
            .unwrap_or_default();
        let (f, n) = match pos_shape[..] {
            [f, n, 3] => (f, n),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "positions must be an array of shape (F, N, 3), got {}",
                    crate::dgli::shape_text(&pos_shape)
                )));
            }
        };
        let fx = Some(f);
        let positions: Vec<f32> = shaped("positions", positions, &[fx, Some(n), Some(3)], "(F, N, 3)")?;
        let t_ns: Vec<u64> = match (t_ns, times) {
            (Some(t), _) => shaped("t_ns", t, &[fx], "(F,)")?,
            (None, Some(t)) => shaped::<f64>("times", t, &[fx], "(F,)")?
                .into_iter()
                .map(dataset::seconds_to_ns)
                .collect(),
            (None, None) => (0..f as u64).map(|i| i * 100_000_000).collect(),
        };
        let index: Vec<u32> = match index {
            Some(i) => shaped("index", i, &[fx], "(F,)")?,
            None => (0..f as u32).collect(),
        };
        let tri: Vec<u32> = match triangles {
            Some(t) => shaped("triangles", t, &[None, Some(3)], "(T, 3)")?,
            None => Vec::new(),
        };
        let idle = Controller::default();
        let rest = GraspPointState::default();
        let c = Columns {
            frames: f,
            particles: n,
            times: t_ns.iter().map(|&t| t as f64 * 1e-9).collect(),
            index,
            t_ns,
            positions,
            controller_positions: shaped_or("controller_positions", controller_positions,
                &[fx, Some(2), Some(3)], "(F, 2, 3)", &idle.position)?,
            controller_orientations: shaped_or("controller_orientations", controller_orientations,
                &[fx, Some(2), Some(4)], "(F, 2, 4)", &idle.orientation)?,
            triggers: shaped_or("triggers", triggers, &[fx, Some(2)], "(F, 2)", &[idle.trigger])?,
            buttons: shaped_or("buttons", buttons, &[fx, Some(2), Some(3)], "(F, 2, 3)",
                &[idle.grip, idle.trackpad, idle.tracked])?,
            trackpad_axes: shaped_or("trackpad_axes", trackpad_axes, &[fx, Some(2), Some(2)],
                "(F, 2, 2)", &idle.trackpad_axis)?,
            grasp_positions: shaped_or("grasp_positions", grasp_positions,
                &[fx, Some(GRASP_POINTS), Some(3)], "(F, 8, 3)", &rest.position)?,
            grasp_orientations: shaped_or("grasp_orientations", grasp_orientations,
                &[fx, Some(GRASP_POINTS), Some(4)], "(F, 8, 4)", &rest.orientation)?,
            grasped: shaped_or("grasped", grasped, &[fx, Some(GRASP_POINTS)], "(F, 8)", &[0])?,
        };
        if let Some(bad) = c.grasped.iter().find(|&&g| Holder::from_code(g).is_none()) {
            return Err(PyValueError::new_err(format!(
                "grasped values must be 0 (none), 1 (left) or 2 (right), got {bad}"
            )));
        }
        // Validate the header now rather than at write time.
        let triples: Vec<[u32; 3]> = tri.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        header_from_dict(header, triples)?;
        let dict = header.call_method0("copy")?.unbind();
        let rows = tri.len() / 3;
        Ok(PyRecording {
            header: dict,
            arrays: Arrays::new(py, c, true),
            triangles: array(py, &[rows], &[3], tri),
            frames: f,
            particles: n,
        })
    }

    /// The header dict (cloth, grasp_points, task, sample_rate_hz, ...). Mutating it
    /// changes what `write` writes.
    #[getter]
    fn header<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.header.bind(py).clone()
    }

    /// (T, 3) uint32: the cloth's triangles, particle indices.
    #[getter]
    fn triangles<'py>(&self, py: Python<'py>) -> Bound<'py, PyArrayDyn<u32>> {
        self.triangles.bind(py).clone()
    }

    /// The cloth grid `(rows, cols)` from the header, as `dgli(..., grid=...)` takes it.
    #[getter]
    fn grid(&self, py: Python<'_>) -> PyResult<(usize, usize)> {
        let cloth = self.header.bind(py).get_item("cloth")?;
        Ok((
            cloth.get_item("rows")?.extract()?,
            cloth.get_item("cols")?.extract()?,
        ))
    }

    /// Number of particles per frame (N).
    #[getter]
    fn particle_count(&self) -> usize {
        self.particles
    }

    fn __len__(&self) -> usize {
        self.frames
    }

    fn __repr__(&self) -> String {
        format!(
            "<clothtool.Recording: {} frames, {} particles>",
            self.frames, self.particles
        )
    }
}

impl PyRecording {
    /// A Python recording from a Rust one (the frames are converted to columns).
    pub(crate) fn from_recording(py: Python<'_>, rec: dataset::Recording) -> PyResult<Self> {
        let columns = py.detach(|| {
            let mut c = Columns::default();
            rec.frames.iter().for_each(|f| c.push(f));
            c
        });
        Self::from_parts(py, &rec.header, columns)
    }

    fn from_parts(py: Python<'_>, header: &Header, c: Columns) -> PyResult<Self> {
        let tri: Vec<u32> = header.cloth.triangles.iter().flatten().copied().collect();
        let (frames, particles) = (c.frames, c.particles);
        let particles = if frames == 0 {
            header.cloth.particle_count as usize
        } else {
            particles
        };
        Ok(PyRecording {
            header: header_to_dict(py, header)?.unbind(),
            arrays: Arrays::new(py, c, true),
            triangles: array(py, &[header.cloth.triangles.len()], &[3], tri),
            frames,
            particles,
        })
    }

    /// The recording back as a `dataset::Recording` (copies the arrays).
    fn to_rust(&self, py: Python<'_>) -> PyResult<dataset::Recording> {
        fn vec<T: numpy::Element + Copy>(py: Python<'_>, a: &Py<PyArrayDyn<T>>) -> Vec<T> {
            a.bind(py).readonly().as_array().iter().copied().collect()
        }
        let a = &self.arrays;
        let tri = vec(py, &self.triangles);
        let triangles = tri.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
        let header = header_from_dict(self.header.bind(py), triangles)?;
        let (index, t_ns, pos) = (vec(py, &a.index), vec(py, &a.t_ns), vec(py, &a.positions));
        let (cp, co, tr) = (
            vec(py, &a.controller_positions),
            vec(py, &a.controller_orientations),
            vec(py, &a.triggers),
        );
        let (bt, ax) = (vec(py, &a.buttons), vec(py, &a.trackpad_axes));
        let (gp, go, gh) = (
            vec(py, &a.grasp_positions),
            vec(py, &a.grasp_orientations),
            vec(py, &a.grasped),
        );
        let n = self.particles;
        let frames = (0..self.frames)
            .map(|i| {
                let positions = pos[i * n * 3..(i + 1) * n * 3]
                    .chunks_exact(3)
                    .map(|p| [p[0], p[1], p[2]])
                    .collect();
                let controllers = std::array::from_fn(|k| {
                    let j = i * 2 + k;
                    Controller {
                        position: std::array::from_fn(|x| cp[j * 3 + x]),
                        orientation: std::array::from_fn(|x| co[j * 4 + x]),
                        trigger: tr[j],
                        grip: bt[j * 3],
                        trackpad: bt[j * 3 + 1],
                        tracked: bt[j * 3 + 2],
                        trackpad_axis: [ax[j * 2], ax[j * 2 + 1]],
                    }
                });
                let grasp_points = std::array::from_fn(|k| {
                    let j = i * GRASP_POINTS + k;
                    GraspPointState {
                        position: std::array::from_fn(|x| gp[j * 3 + x]),
                        orientation: std::array::from_fn(|x| go[j * 4 + x]),
                        holder: Holder::from_code(gh[j]).unwrap_or_default(),
                    }
                });
                Frame {
                    index: index[i],
                    t_ns: t_ns[i],
                    positions,
                    controllers,
                    grasp_points,
                    extra: Vec::new(),
                }
            })
            .collect();
        Ok(dataset::Recording { header, frames })
    }
}

/// Reads a whole recording (XML or MCAP, by extension) into numpy arrays.
///
/// Returns a `Recording` whose arrays own their data (no copy on the way to numpy):
/// `times` (F,) float64 seconds, `positions` (F, N, 3) float32 metres, `grasped` (F, 8)
/// int8 and the other columns listed on `Recording`. The GIL is released while the file
/// is parsed.
///
/// `layout` is a layout profile (TOML file, see `layouts/`) for positional XML files;
/// without it the layout is guessed.
///
/// Raises `DatasetError` (a `ClothtoolError`) naming the file, line and frame when the file
/// is missing, malformed, or written by a newer clothtool, and naming the profile key when
/// `layout` does not match the file.
#[pyfunction]
#[pyo3(signature = (path, layout = None))]
pub fn read(py: Python<'_>, path: PathBuf, layout: Option<PathBuf>) -> PyResult<PyRecording> {
    let (header, columns) = py
        .detach(move || -> dataset::Result<(Header, Columns)> {
            let opts = ReadOptions {
                layout: match layout {
                    Some(p) => Some(std::sync::Arc::new(dataset::Layout::open(p)?)),
                    None => None,
                },
                ..ReadOptions::default()
            };
            let mut src = dataset::open(&path, &opts)?;
            let mut columns = Columns::default();
            for frame in src.by_ref() {
                columns.push(&frame?);
            }
            Ok((src.header().clone(), columns))
        })
        .map_err(to_py)?;
    PyRecording::from_parts(py, &header, columns)
}

/// Writes `recording` to `path`, XML or MCAP by the extension, atomically (a temp file
/// renamed into place; on error the target is untouched). The GIL is released while
/// writing.
///
/// Raises `DatasetError` for an unknown extension, an invalid frame (non-consecutive
/// indices, time going backwards, a particle count that differs from the header) or an
/// IO failure; `ValueError` for a header dict that is not a valid header.
#[pyfunction]
pub fn write(py: Python<'_>, path: PathBuf, recording: &PyRecording) -> PyResult<()> {
    let rec = recording.to_rust(py)?;
    py.detach(move || dataset::write(&path, &rec))
        .map_err(to_py)?;
    Ok(())
}

/// One frame of a recording, as numpy arrays without the frame axis.
///
/// Attributes (N particles): `index` (int), `t_ns` (int, nanoseconds), `time` (float,
/// seconds), `positions` (N, 3) float32, `controller_positions` (2, 3) float32,
/// `controller_orientations` (2, 4) float32 (x, y, z, w), `triggers` (2,) float32,
/// `buttons` (2, 3) bool (grip, trackpad, tracked), `trackpad_axes` (2, 2) float32,
/// `grasp_positions` (8, 3) float32, `grasp_orientations` (8, 4) float32, `grasped` (8,)
/// int8 (0 none, 1 left, 2 right).
#[pyclass(name = "Frame", module = "clothtool", frozen)]
pub struct PyFrame {
    arrays: Arrays,
    index: u32,
    t_ns: u64,
}

methods_with_getters! { PyFrame {
    /// (N, 3) float32: particle positions, metres.
    positions: f32,
    /// (2, 3) float32: controller positions (0 left, 1 right), metres.
    controller_positions: f32,
    /// (2, 4) float32: controller orientations, quaternions x, y, z, w.
    controller_orientations: f32,
    /// (2,) float32: analog triggers, 0 released .. 1 pressed.
    triggers: f32,
    /// (2, 3) bool: grip, trackpad, tracked.
    buttons: bool,
    /// (2, 2) float32: trackpad touch positions, -1..1.
    trackpad_axes: f32,
    /// (8, 3) float32: grasp point positions, metres.
    grasp_positions: f32,
    /// (8, 4) float32: grasp point orientations, quaternions x, y, z, w.
    grasp_orientations: f32,
    /// (8,) int8: who holds each grasp point, 0 none, 1 left, 2 right.
    grasped: i8,
}
    /// Frame index (int).
    #[getter]
    fn index(&self) -> u32 {
        self.index
    }

    /// Time since the start of the recording, nanoseconds (int, exact).
    #[getter]
    fn t_ns(&self) -> u64 {
        self.t_ns
    }

    /// Time since the start of the recording, seconds (float).
    #[getter]
    fn time(&self) -> f64 {
        self.t_ns as f64 * 1e-9
    }

    fn __repr__(&self) -> String {
        format!("<clothtool.Frame {} at {:.3} s>", self.index, self.time())
    }
}

/// A stream of `Frame`s read one at a time; memory does not grow with the file.
///
/// `header` is the recording header (dict, without the triangles). Iterating raises
/// `DatasetError` at the first invalid frame.
#[pyclass(name = "FrameIterator", module = "clothtool")]
pub struct PyFrameIterator {
    source: Mutex<Box<dyn FrameSource>>,
    header: Py<PyAny>,
}

#[pymethods]
impl PyFrameIterator {
    /// The recording header (dict).
    #[getter]
    fn header<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.header.bind(py).clone()
    }

    fn __iter__(slf: PyRef<'_, Self>) -> PyRef<'_, Self> {
        slf
    }

    fn __next__(&self, py: Python<'_>) -> PyResult<Option<PyFrame>> {
        let next = py.detach(|| {
            self.source
                .lock()
                .expect("the frame source is only used under this lock")
                .next()
        });
        match next {
            None => Ok(None),
            Some(Err(e)) => Err(to_py(e)),
            Some(Ok(frame)) => {
                let mut c = Columns::default();
                c.push(&frame);
                Ok(Some(PyFrame {
                    arrays: Arrays::new(py, c, false),
                    index: frame.index,
                    t_ns: frame.t_ns,
                }))
            }
        }
    }
}

/// Opens a recording (XML or MCAP, by extension) and returns an iterator of `Frame`s that
/// reads one frame at a time (`positions` (N, 3) float32 per frame; see `Frame`).
///
/// Raises `DatasetError` naming the file if it cannot be opened or its header is invalid.
#[pyfunction]
pub fn iter_frames(py: Python<'_>, path: PathBuf) -> PyResult<PyFrameIterator> {
    let source = py
        .detach(move || dataset::open(&path, &ReadOptions::default()))
        .map_err(to_py)?;
    let header = header_to_dict(py, source.header())?.unbind();
    Ok(PyFrameIterator {
        source: Mutex::new(source),
        header,
    })
}

/// Every manipulation sequence of the state graph, from the registry files (the built-in
/// `data/*.json` unless `labels`, `grasp_types` or `graph` name other files): a list of
/// dicts with `code` (`"2PM_2PCM"`), `codes`, `grasps` (grasp type ids) and `path`
/// (labels, start first).
///
/// Raises `DatasetError` naming the file and entry of a problem in a registry file.
#[pyfunction]
#[pyo3(signature = (labels=None, grasp_types=None, graph=None))]
pub fn graph_sequences(
    py: Python<'_>,
    labels: Option<PathBuf>,
    grasp_types: Option<PathBuf>,
    graph: Option<PathBuf>,
) -> PyResult<Vec<Py<pyo3::types::PyDict>>> {
    let files = dataset::RegistryFiles {
        labels,
        grasp_types,
        graph,
    };
    let reg = py
        .detach(|| dataset::Registry::load(&files))
        .map_err(to_py)?;
    reg.sequences()
        .into_iter()
        .map(|s| {
            let d = pyo3::types::PyDict::new(py);
            d.set_item("code", s.code())?;
            d.set_item("codes", s.codes)?;
            d.set_item("grasps", s.grasps)?;
            d.set_item("path", s.path)?;
            Ok(d.unbind())
        })
        .collect()
}

/// The registry's label names in their fixed order (the class order of confusion
/// matrices), from `labels` or the built-in `data/labels.json`.
///
/// Raises `DatasetError` naming the file and entry of a problem in the file.
#[pyfunction]
#[pyo3(signature = (labels=None))]
pub fn label_names(py: Python<'_>, labels: Option<PathBuf>) -> PyResult<Vec<String>> {
    let files = dataset::RegistryFiles {
        labels,
        ..dataset::RegistryFiles::default()
    };
    let reg = py
        .detach(|| dataset::Registry::load(&files))
        .map_err(to_py)?;
    Ok(reg.labels.names().into_iter().map(str::to_owned).collect())
}
