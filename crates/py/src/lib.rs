//! The `clothtool._clothtool` extension module (work in progress).

use pyo3::prelude::*;

/// The native part of the `clothtool` Python package.
#[pymodule]
mod _clothtool {
    use pyo3::prelude::*;

    /// The clothtool version this module was built from.
    #[pyfunction]
    fn version() -> &'static str {
        env!("CARGO_PKG_VERSION")
    }
}
