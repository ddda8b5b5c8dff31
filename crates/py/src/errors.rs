//! The exception tree and the one place where Rust errors become Python exceptions.
//!
//! `ClothtoolError` is the base; each failure family of the Rust crates has its own
//! subclass. Bad arguments (wrong shape, wrong dtype, unknown option) are not clothtool
//! failures: they raise the built-in `ValueError` / `TypeError`.

use pyo3::create_exception;
use pyo3::exceptions::PyException;
use pyo3::prelude::*;

create_exception!(
    clothtool,
    ClothtoolError,
    PyException,
    "Base class of every error raised by clothtool's Rust code."
);
create_exception!(
    clothtool,
    DatasetError,
    ClothtoolError,
    "A recording could not be read or written (the message names the file, line and frame)."
);
create_exception!(
    clothtool,
    DgliError,
    ClothtoolError,
    "The dGLI code rejected its input (a border too short for the grid, an index out of range)."
);
create_exception!(
    clothtool,
    SimError,
    ClothtoolError,
    "The simulator rejected the scene or diverged, or a scene file is invalid."
);
create_exception!(
    clothtool,
    TraceError,
    ClothtoolError,
    "A controller trace is invalid (the message names the line) or cannot be read or written."
);
create_exception!(
    clothtool,
    FeatureError,
    ClothtoolError,
    "Feature extraction failed for one or more files (the message names them)."
);

/// Every Rust failure the module can report, one variant per family.
pub(crate) enum Failure {
    Dataset(dataset::DatasetError),
    Dgli(dgli::DgliError),
    Feature(String),
    Trace(String),
    Pipeline(clothtool::episode::PipelineError),
}

impl From<clothtool::episode::PipelineError> for Failure {
    fn from(e: clothtool::episode::PipelineError) -> Self {
        Failure::Pipeline(e)
    }
}

impl From<dataset::DatasetError> for Failure {
    fn from(e: dataset::DatasetError) -> Self {
        Failure::Dataset(e)
    }
}

impl From<dgli::DgliError> for Failure {
    fn from(e: dgli::DgliError) -> Self {
        Failure::Dgli(e)
    }
}

/// Maps a Rust failure onto its Python exception class (the one mapping function: both
/// the error types and `PyErr` are foreign here, so `impl From` is not allowed).
pub(crate) fn to_py(err: impl Into<Failure>) -> PyErr {
    match err.into() {
        Failure::Dataset(e) => DatasetError::new_err(e.to_string()),
        Failure::Dgli(e) => DgliError::new_err(e.to_string()),
        Failure::Feature(msg) => FeatureError::new_err(msg),
        Failure::Trace(msg) => TraceError::new_err(msg),
        Failure::Pipeline(e) => {
            use clothtool::episode::PipelineError as P;
            let msg = e.to_string();
            match e {
                P::Trace(_) => TraceError::new_err(msg),
                P::Dataset(_) => DatasetError::new_err(msg),
                P::Sim(_) | P::SceneFile { .. } | P::Diverged { .. } => SimError::new_err(msg),
                _ => ClothtoolError::new_err(msg),
            }
        }
    }
}
