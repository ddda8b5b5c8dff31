//! The clothtool pipeline library: the glue between the leaf crates that both the
//! `clothtool` binary and the Python module use.
//!
//! - [`episode`]: controller traces, scene files, and simulated episodes recorded through
//!   the dataset writers (`clothtool simulate`, `demo`).
//! - [`features`]: dGLI (and the other representations) of every frame of many
//!   recordings, in parallel, with `.npy`/`.csv` writers (`clothtool extract-dgli`).
//! - [`render`]: a software renderer for recordings (`clothtool render`).
//! - [`forest`]: tree ensembles exported from scikit-learn, evaluated here
//!   (`serve --model`, `label --model`).
//! - [`files`]: finding recordings in files and directories, in a stable order.
//! - [`guard`]: the output guard every command runs (no output is an input or another
//!   output, however the paths are spelled).
//! - [`inspect`]: one streaming pass over a recording that validates every frame and
//!   summarises it (frames, duration, grasp intervals).
//! - [`label_files`]: every frame's label written beside its recording (CSV, and an
//!   MCAP `/labels` file for Foxglove).
//! - [`labels`]: ground-truth labels of many recordings and the labels table
//!   (`clothtool label`).
//! - [`live`]: the scene and solver behind `clothtool serve` (the `serve` crate's
//!   `Simulation`), built from the same helpers as [`episode`].
//! - [`procedural`]: a procedurally animated corner fold: recording data with exact,
//!   known geometry and no solver (benches, tests).
//! - [`record`]: live controller input (any `vr_io::live::LiveInput`) recorded into a
//!   trace file, written atomically also when stopped early (`clothtool record`).
//! - [`vectors`]: dGLI test-vector files evaluated with this implementation (`clothtool dgli`).
//! - [`state_check`]: did a demonstration reach its intended states (footprint, outline,
//!   aspect and layers against the label signatures; `clothtool check`).
//! - [`trace`]: the controllers of a recording back into a controller trace
//!   (`clothtool trace extract`), so any demonstration can be simulated again.
//! - [`scenarios`]: scripted physics scenarios (every grasp type and edge of the state
//!   graph, plus the hard cases of issue 10) with measured diagnostics.
//!
//! ```
//! let rec = clothtool::procedural::corner_fold(&clothtool::procedural::CornerFoldParams::default());
//! assert!(rec.frames.len() > 50);
//! assert!(rec.frames.iter().any(|f| !f.is_released()));
//! ```

pub use dataset;

pub mod classify;
pub mod episode;
pub mod features;
pub mod files;
pub mod forest;
pub mod generate;
pub mod guard;
pub mod inspect;
pub mod label_files;
pub mod labels;
pub mod live;
pub mod procedural;
pub mod record;
pub mod render;
pub mod scenarios;
pub mod state_check;
pub mod trace;
pub mod vectors;
