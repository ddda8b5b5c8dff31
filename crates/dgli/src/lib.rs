//! dGLI cloth coordinates and the other cloth-state representations, in `f64` with plain
//! arrays in and out.
//!
//! The dGLI of two segments AB and CD is the rate at which their Gauss linking integral (the
//! signed solid angle Ω, [`gli`]) changes when the second endpoints B and D are lifted
//! vertically; the 28 dGLI cloth coordinates are the dGLIs of all pairs of 8 border segments
//! near the cloth's corners. Everything follows `docs/dgli-spec.md` of the shared docs:
//! z is up, positions are in metres, Ω is raw (no 1/(4π) unless normalised), dGLI values are
//! radians per metre, and the canonical value is the forward difference with ε = 1e-5.
//!
//! - One pair: [`gli`], [`gli_normalized`], [`pair_class`] ([`PairClass`]), [`dgli_pair`]
//!   with a [`Method`] (forward difference, analytic, legacy) or [`dgli_pair_with`]
//!   ([`DgliOptions`]).
//! - Borders and segments: [`Border`] (grids or index lists), [`Border::segments`].
//! - The 28 coordinates: [`coords`] (one frame, scalar reference), [`coords_batch`] (many
//!   frames, vectorised and multithreaded), in [`PAIRS`] order.
//! - The other representations: [`normalized_border`] and [`border_image`].
//!
//! # Examples
//!
//! ```
//! use dgli::{Border, Method, coords, coords_batch};
//!
//! // A flat 20 x 20 cloth, 0.5 m side, on the table.
//! let (n, side) = (20, 0.5);
//! let h = side / (n - 1) as f64;
//! let positions: Vec<[f64; 3]> =
//!     (0..n * n).map(|p| [(p % n) as f64 * h, (p / n) as f64 * h, 0.0]).collect();
//! let segments = Border::grid(n, n)?.segments(1)?;
//!
//! let v = coords(&positions, &segments, Method::FD); // canonical forward difference
//! // Same-corner pair (7, 0) of a flat square: 6.540615135 / side (spec §5.1).
//! assert!((v[21] - 6.540615135 / side).abs() < 1e-6);
//!
//! // Many frames at once, from a flat f32 array.
//! let flat: Vec<f32> = positions.iter().flatten().map(|&x| x as f32).collect();
//! let batch = coords_batch(&flat, n * n, &segments, Method::FD)?;
//! assert_eq!(batch.len(), 28);
//! assert!((batch[21] - v[21]).abs() < 1e-5);
//! # Ok::<(), dgli::DgliError>(())
//! ```

mod batch;
mod border;
mod coords;
mod error;
mod kernel;
mod pair;
mod repr;
mod vec3;

pub use batch::{
    BatchOptions, Coordinate, Kernel, coords_batch, coords_batch_f32, coords_batch_f64,
};
pub use border::{Border, Segments};
pub use coords::{COORDS, PAIRS, coords, pair_index};
pub use error::{DgliError, Result};
pub use pair::{
    DgliOptions, EPS, LEGACY_SENTINEL, Method, PairClass, TAU_REL, dgli_pair, dgli_pair_with, gli,
    gli_normalized, pair_class,
};
pub use repr::{ImageOptions, border_image, normalized_border};
