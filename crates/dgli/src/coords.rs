//! The 28 dGLI cloth coordinates of one frame (scalar reference).

use crate::border::Segments;
use crate::pair::{DgliOptions, dgli_pair};

/// Number of dGLI coordinates: pairs of the 8 segments.
pub const COORDS: usize = 28;

/// The segment pairs `(i, j)`, `i > j`, in coordinate order (spec §3.4, normative):
/// `(1,0), (2,0), (2,1), (3,0), …, (7,6)`; coordinate `k = i(i-1)/2 + j` is
/// dGLI(S_i, S_j) with S_i supplying A, B and S_j supplying C, D.
pub const PAIRS: [(usize, usize); COORDS] = {
    let mut pairs = [(0, 0); COORDS];
    let (mut i, mut k) = (1, 0);
    while i < 8 {
        let mut j = 0;
        while j < i {
            pairs[k] = (i, j);
            j += 1;
            k += 1;
        }
        i += 1;
    }
    pairs
};

/// Index of the coordinate of segments `i` and `j` (either order): `k = i(i-1)/2 + j` with
/// `i > j`.
///
/// # Panics
///
/// If `i == j` or either is 8 or more.
pub const fn pair_index(i: usize, j: usize) -> usize {
    assert!(i != j && i < 8 && j < 8, "two distinct segments 0..8");
    let (i, j) = if i > j { (i, j) } else { (j, i) };
    i * (i - 1) / 2 + j
}

/// The 28 dGLI coordinates of one frame, in [`PAIRS`] order; per length unit (1/m).
///
/// `positions` are the particles' `[x, y, z]` (z up, metres); `segments` are particle
/// indices, usually from [`Border::segments`](crate::Border::segments). This is the scalar
/// reference; [`coords_batch`](crate::coords_batch) runs the vectorised kernel over frames.
///
/// # Panics
///
/// If a segment index is out of range for `positions`.
///
/// # Examples
///
/// ```
/// use dgli::{Border, Method, coords, pair_index};
/// // A flat 20 x 20 grid, 1 m side, counter-clockwise border.
/// let n = 20;
/// let h = 1.0 / (n - 1) as f64;
/// let positions: Vec<[f64; 3]> =
///     (0..n * n).map(|p| [(p % n) as f64 * h, (p / n) as f64 * h, 0.0]).collect();
/// let segments = Border::grid(n, n)?.segments(1)?;
/// let v = coords(&positions, &segments, Method::Analytic);
/// assert_eq!(v[pair_index(1, 0)], 0.0); // collinear: same side of the square
/// assert!((v[pair_index(7, 0)] - 6.540615135).abs() < 1e-8); // same corner (spec §5.1)
/// # Ok::<(), dgli::DgliError>(())
/// ```
pub fn coords(
    positions: &[[f64; 3]],
    segments: &Segments,
    options: impl Into<DgliOptions>,
) -> [f64; COORDS] {
    let options = options.into();
    let ends = segments.map(|[s, e]| (positions[s as usize], positions[e as usize]));
    PAIRS.map(|(i, j)| {
        let ((a, b), (c, d)) = (ends[i], ends[j]);
        options.finish(dgli_pair(a, b, c, d, options.method))
    })
}
