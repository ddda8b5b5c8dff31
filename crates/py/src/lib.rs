//! The `clothtool._clothtool` extension module: numpy in and out over the clothtool crates.
//!
//! One file per area: [`dataset`] (recordings), [`dgli`] (cloth coordinates), [`generate`]
//! (`clothtool generate`'s demonstrations), [`pipeline`] (the root library's multi-file
//! work), [`sim`] (traces and simulated episodes), [`errors`] (the exception tree). The
//! wrappers only convert; the logic lives in the Rust crates. Long Rust work runs with the
//! GIL released.

use pyo3::prelude::*;

mod dataset;
mod dgli;
mod errors;
mod generate;
mod pipeline;
mod sim;

/// The native part of the `clothtool` Python package (import `clothtool`, not this).
#[pymodule]
mod _clothtool {
    #[pymodule_export]
    use crate::dataset::{
        PyFrame, PyFrameIterator, PyRecording, graph_sequences, iter_frames, label_names, read,
        write,
    };
    #[pymodule_export]
    use crate::dgli::{border, border_image, dgli, gli, normalized_border, pairs, segments};
    #[pymodule_export]
    use crate::errors::{
        ClothtoolError, DatasetError, DgliError, FeatureError, SimError, TraceError,
    };
    #[pymodule_export]
    use crate::generate::{
        generate_all, generate_one, generate_plan, generate_summary, write_generate_manifest,
    };
    #[pymodule_export]
    use crate::pipeline::{
        collect_recordings, extract_dgli, forest_predict, label_frames, write_frame_labels,
    };
    #[pymodule_export]
    use crate::sim::{PyTrace, simulate};
    use pyo3::prelude::*;

    /// The clothtool version this module was built from.
    #[pyfunction]
    fn version() -> &'static str {
        env!("CARGO_PKG_VERSION")
    }
}
