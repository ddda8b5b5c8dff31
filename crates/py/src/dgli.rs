//! dGLI coordinates and the other cloth-state representations: `gli`, `dgli`, `border`,
//! `segments`, `pairs`, `normalized_border`, `border_image`.

use std::borrow::Cow;

use ::dgli::{BatchOptions, Border, DgliOptions, ImageOptions, Method, PAIRS};
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{
    IntoPyArray, PyArrayDyn, PyArrayMethods, PyReadonlyArrayDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;

use crate::errors::to_py;

/// Positions as they came from Python: float32 or float64, contiguous or not.
pub(crate) enum Positions<'py> {
    F32(PyReadonlyArrayDyn<'py, f32>),
    F64(PyReadonlyArrayDyn<'py, f64>),
}

/// A checked positions argument: F frames (None for a single `(N, 3)` frame) of N particles.
pub(crate) struct PositionsArg<'py> {
    data: Positions<'py>,
    pub(crate) frames: Option<usize>,
    pub(crate) particles: usize,
}

impl<'py> PositionsArg<'py> {
    /// Accepts a float32/float64 array (lists are converted to float64) of shape (N, 3) or
    /// (F, N, 3); with `particles`, N must equal it.
    pub(crate) fn new(value: &Bound<'py, PyAny>, particles: Option<usize>) -> PyResult<Self> {
        let expected = match particles {
            Some(n) => format!("(N, 3) or (F, N, 3) with N = {n}"),
            None => "(N, 3) or (F, N, 3)".to_owned(),
        };
        let py = value.py();
        let value = if value.cast::<PyUntypedArray>().is_ok() {
            value.clone()
        } else {
            py.import("numpy")?
                .call_method1("asarray", (value, "float64"))
                .map_err(|_| {
                    PyTypeError::new_err(format!(
                        "positions must be a float32 or float64 array of shape {expected}"
                    ))
                })?
        };
        let untyped = value.cast::<PyUntypedArray>()?;
        let shape = untyped.shape().to_vec();
        let (frames, n) = match shape[..] {
            [n, 3] => (None, n),
            [f, n, 3] => (Some(f), n),
            _ => {
                return Err(PyValueError::new_err(format!(
                    "positions must have shape {expected}, got {}",
                    shape_text(&shape)
                )));
            }
        };
        if particles.is_some_and(|p| p != n) {
            return Err(PyValueError::new_err(format!(
                "positions must have shape {expected}, got {}",
                shape_text(&shape)
            )));
        }
        let data = if let Ok(a) = value.cast::<PyArrayDyn<f32>>() {
            Positions::F32(a.readonly())
        } else if let Ok(a) = value.cast::<PyArrayDyn<f64>>() {
            Positions::F64(a.readonly())
        } else {
            let dtype = untyped.dtype().str()?.to_string();
            return Err(PyTypeError::new_err(format!(
                "positions must be float32 or float64 of shape {expected}, got dtype {dtype}"
            )));
        };
        Ok(PositionsArg {
            data,
            frames,
            particles: n,
        })
    }

    /// Every frame as `[f64; 3]` points (copies; for the per-frame representations).
    fn frames_f64(&self) -> Vec<Vec<[f64; 3]>> {
        let flat: Vec<f64> = match &self.data {
            Positions::F32(a) => a.as_array().iter().map(|&x| f64::from(x)).collect(),
            Positions::F64(a) => a.as_array().iter().copied().collect(),
        };
        flat.chunks_exact(3)
            .map(|p| [p[0], p[1], p[2]])
            .collect::<Vec<_>>()
            .chunks(self.particles.max(1))
            .map(<[_]>::to_vec)
            .collect()
    }

    /// The leading shape of a per-frame result: `[F]` for a batch, `[]` for one frame.
    fn lead(&self) -> Vec<usize> {
        self.frames.into_iter().collect()
    }
}

/// A shape as Python prints it: `(10, 3)`.
pub(crate) fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// A contiguous view of an array (no copy when it already is C-contiguous).
fn contiguous<'a, T: numpy::Element + Copy>(a: &'a PyReadonlyArrayDyn<'_, T>) -> Cow<'a, [T]> {
    match a.as_slice() {
        Ok(s) => Cow::Borrowed(s),
        Err(_) => Cow::Owned(a.as_array().iter().copied().collect()),
    }
}

fn to_array<'py, T: numpy::Element>(
    py: Python<'py>,
    shape: &[usize],
    data: Vec<T>,
) -> Bound<'py, PyArrayDyn<T>> {
    ArrayD::from_shape_vec(IxDyn(shape), data)
        .expect("result length matches its shape by construction")
        .into_pyarray(py)
}

/// The grid's border, with the error of a too-small grid as `DgliError`.
fn grid_border(grid: (usize, usize)) -> PyResult<Border> {
    Border::grid(grid.0, grid.1).map_err(to_py)
}

/// Parses the `method` argument.
pub(crate) fn parse_method(method: &str, eps: Option<f64>) -> PyResult<Method> {
    match (method, eps) {
        ("fd", None) => Ok(Method::FD),
        ("fd", Some(eps)) if eps > 0.0 && eps.is_finite() => Ok(Method::ForwardDifference { eps }),
        ("fd", Some(eps)) => Err(PyValueError::new_err(format!(
            "eps must be a positive finite number, got {eps}"
        ))),
        ("analytic", None) => Ok(Method::Analytic),
        ("legacy", None) => Ok(Method::Legacy),
        ("analytic" | "legacy", Some(_)) => {
            Err(PyValueError::new_err("eps applies to method=\"fd\" only"))
        }
        (other, _) => Err(PyValueError::new_err(format!(
            "method must be \"fd\", \"analytic\" or \"legacy\", got {other:?}"
        ))),
    }
}

/// The `grid` argument, or a square grid inferred from N.
fn grid_or_square(grid: Option<(usize, usize)>, particles: usize) -> PyResult<(usize, usize)> {
    match grid {
        Some(g) => Ok(g),
        None => {
            let side = (particles as f64).sqrt().round() as usize;
            if side * side == particles {
                Ok((side, side))
            } else {
                Err(PyValueError::new_err(format!(
                    "{particles} particles are not a square grid: pass grid=(rows, cols)"
                )))
            }
        }
    }
}

/// The Gauss linking integral of segments AB and CD: the signed solid angle Ω (radians),
/// or Ω / 4π with `normalized=True`. Each point is a sequence of 3 floats (x, y, z).
/// Degenerate pairs (touching, collinear, zero-length) give 0.
#[pyfunction]
#[pyo3(signature = (a, b, c, d, *, normalized=false))]
pub fn gli(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3], normalized: bool) -> f64 {
    if normalized {
        ::dgli::gli_normalized(a, b, c, d)
    } else {
        ::dgli::gli(a, b, c, d)
    }
}

/// The 28 dGLI cloth coordinates of one frame or a batch of frames.
///
/// - `positions`: (N, 3) or (F, N, 3), float32 or float64 (lists are read as float64),
///   metres, z up, N = rows * cols particles stored row-major. Not copied when C-contiguous.
/// - `grid`: (rows, cols); default: a square grid inferred from N.
/// - `method`: "fd" (canonical forward difference, ε = `eps` = 1e-5 m), "analytic" (exact
///   derivative) or "legacy" (the public CloSE code's values, -10 where it gives NaN).
/// - `offset`: segment offset from the corners (1 for the reference dataset).
/// - `normalized`: divide by 4π.
///
/// Returns float64 of shape (28,) for one frame or (F, 28) for a batch, radians per metre,
/// in `pairs()` order. The GIL is released and frames are split over all cores; the
/// result is bit-identical for any thread count.
///
/// Raises `ValueError` for a wrong shape or method, `TypeError` for a wrong dtype,
/// `DgliError` for a grid whose sides are too short for `offset`.
#[pyfunction]
#[pyo3(signature = (positions, grid=None, *, method="fd", offset=1, normalized=false, eps=None))]
pub fn dgli<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    grid: Option<(usize, usize)>,
    method: &str,
    offset: usize,
    normalized: bool,
    eps: Option<f64>,
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let method = parse_method(method, eps)?;
    let arg = PositionsArg::new(positions, grid.map(|(r, c)| r * c))?;
    let grid = grid_or_square(grid, arg.particles)?;
    let segments = grid_border(grid)?.segments(offset).map_err(to_py)?;
    let options = BatchOptions::from(DgliOptions { method, normalized });
    let n = arg.particles;
    let values = match &arg.data {
        Positions::F32(a) => {
            let flat = contiguous(a);
            py.detach(|| ::dgli::coords_batch_f32(&flat, n, &segments, options))
        }
        Positions::F64(a) => {
            let flat = contiguous(a);
            py.detach(|| ::dgli::coords_batch_f64(&flat, n, &segments, options))
        }
    }
    .map_err(to_py)?;
    let mut shape = arg.lead();
    shape.push(::dgli::COORDS);
    Ok(to_array(py, &shape, values))
}

/// The border of a (rows, cols) grid: (L,) uint32 particle indices in traversal order
/// (counter-clockwise from particle 0 seen from +z), L = 2 (rows - 1) + 2 (cols - 1).
///
/// Raises `DgliError` for a grid smaller than 2 x 2.
#[pyfunction]
pub fn border<'py>(py: Python<'py>, grid: (usize, usize)) -> PyResult<Bound<'py, PyArrayDyn<u32>>> {
    let border = grid_border(grid)?;
    let indices = border.indices().to_vec();
    Ok(to_array(py, &[indices.len()], indices))
}

/// The 8 dGLI segments of a (rows, cols) grid: (8, 2) uint32 `[start, end]` particle
/// indices, oriented along the border.
///
/// Raises `DgliError` when a side is too short for `offset`.
#[pyfunction]
#[pyo3(signature = (grid, offset=1))]
pub fn segments<'py>(
    py: Python<'py>,
    grid: (usize, usize),
    offset: usize,
) -> PyResult<Bound<'py, PyArrayDyn<u32>>> {
    let segments = grid_border(grid)?.segments(offset).map_err(to_py)?;
    Ok(to_array(
        py,
        &[8, 2],
        segments.iter().flatten().copied().collect(),
    ))
}

/// The segment pair `(i, j)` of each of the 28 coordinates: (28, 2) int64, `i > j`.
#[pyfunction]
pub fn pairs(py: Python<'_>) -> Bound<'_, PyArrayDyn<i64>> {
    let flat = PAIRS
        .iter()
        .flat_map(|&(i, j)| [i as i64, j as i64])
        .collect();
    to_array(py, &[PAIRS.len(), 2], flat)
}

/// The normalised border: `p_i - p_0` for each border vertex in traversal order, flattened
/// x, y, z. `positions` (N, 3) or (F, N, 3) float32/float64, N = rows * cols; returns
/// float64 (3 L,) or (F, 3 L), metres.
#[pyfunction]
pub fn normalized_border<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    grid: (usize, usize),
) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let arg = PositionsArg::new(positions, Some(grid.0 * grid.1))?;
    let border = grid_border(grid)?;
    let frames = arg.frames_f64();
    let values: Vec<f64> = py.detach(|| {
        frames
            .iter()
            .flat_map(|f| ::dgli::normalized_border(f, &border))
            .collect()
    });
    let mut shape = arg.lead();
    shape.push(3 * border.len());
    Ok(to_array(py, &shape, values))
}

/// The border image: the closed border projected on the table (x, y) and rasterised in a
/// fixed window. `positions` (N, 3) or (F, N, 3) float32/float64, N = rows * cols.
///
/// `size` pixels square, window `x_range` / `y_range` metres, `line_width` pixels. Row 0
/// is the top of the window (y = y_range[1]). Returns uint8 0/1 of shape (size, size) or
/// (F, size, size).
#[pyfunction]
#[pyo3(signature = (positions, grid, *, size=64, x_range=(-0.5, 0.5), y_range=(-0.5, 0.5), line_width=1.0))]
pub fn border_image<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    grid: (usize, usize),
    size: usize,
    x_range: (f64, f64),
    y_range: (f64, f64),
    line_width: f64,
) -> PyResult<Bound<'py, PyArrayDyn<u8>>> {
    let arg = PositionsArg::new(positions, Some(grid.0 * grid.1))?;
    let border = grid_border(grid)?;
    let options = ImageOptions {
        width: size,
        height: size,
        x_range: [x_range.0, x_range.1],
        y_range: [y_range.0, y_range.1],
        line_width,
    };
    let frames = arg.frames_f64();
    let pixels: Vec<u8> = py.detach(|| {
        frames
            .iter()
            .flat_map(|f| ::dgli::border_image(f, &border, &options))
            .collect()
    });
    let mut shape = arg.lead();
    shape.extend([size, size]);
    Ok(to_array(py, &shape, pixels))
}
