//! The clothtool pipeline library: the glue between the leaf crates that both the
//! `clothtool` binary and the Python module use.
//!
//! - [`files`]: finding recordings in files and directories, in a stable order.
//! - [`inspect`]: one streaming pass over a recording that validates every frame and
//!   summarises it (frames, duration, grasp intervals).
//! - [`procedural`]: a procedurally animated corner fold, the built-in demo data until
//!   the simulator drives `demo`.
//!
//! ```
//! let rec = clothtool::procedural::corner_fold(&clothtool::procedural::CornerFoldParams::default());
//! assert!(rec.frames.len() > 50);
//! assert!(rec.frames.iter().any(|f| !f.is_released()));
//! ```

pub use dataset;

pub mod features;
pub mod files;
pub mod inspect;
pub mod procedural;
pub mod episode;
pub mod render;
