//! The other two cloth-state representations of the paper's Table II: the normalised border
//! and the border image.

use crate::border::Border;

/// The normalised border: `p_i − p_0` for every border vertex `i` in traversal order,
/// flattened to `[x, y, z, x, y, z, …]` (3 · `border.len()` values, metres; the first three
/// are 0).
///
/// Translation invariant, but not rotation invariant (the paper's baseline representation).
///
/// # Panics
///
/// If a border index is out of range for `positions`.
///
/// # Examples
///
/// ```
/// let border = dgli::Border::grid(2, 2)?; // particles 0, 1, 3, 2
/// let positions = [[1.0, 1.0, 0.0], [2.0, 1.0, 0.0], [1.0, 2.0, 0.0], [2.0, 2.0, 0.0]];
/// let v = dgli::normalized_border(&positions, &border);
/// assert_eq!(v, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0, 0.0]);
/// # Ok::<(), dgli::DgliError>(())
/// ```
pub fn normalized_border(positions: &[[f64; 3]], border: &Border) -> Vec<f64> {
    let origin = positions[border.indices()[0] as usize];
    border
        .indices()
        .iter()
        .flat_map(|&p| {
            let q = positions[p as usize];
            [q[0] - origin[0], q[1] - origin[1], q[2] - origin[2]]
        })
        .collect()
}

/// Options of [`border_image`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImageOptions {
    /// Image width in pixels (default 64).
    pub width: usize,
    /// Image height in pixels (default 64).
    pub height: usize,
    /// Table window along x, `[min, max]` in metres (default `[-0.5, 0.5]`).
    pub x_range: [f64; 2],
    /// Table window along y, `[min, max]` in metres (default `[-0.5, 0.5]`).
    pub y_range: [f64; 2],
    /// Line width in pixels (default 1): a pixel is set when its centre lies within half
    /// this width of the polyline.
    pub line_width: f64,
}

impl Default for ImageOptions {
    fn default() -> Self {
        ImageOptions {
            width: 64,
            height: 64,
            x_range: [-0.5, 0.5],
            y_range: [-0.5, 0.5],
            line_width: 1.0,
        }
    }
}

/// The border image: the closed border polyline projected on the table plane (x, y; z is
/// dropped) and rasterised in the fixed window of `options`.
///
/// Returns `width * height` pixels, row-major, each 0 or 1. Row 0 is the top of the window
/// (`y = y_range[1]`) and column 0 its left (`x = x_range[0]`), so the image shows the table
/// seen from above. Pixel `(row, col)` has its centre at
/// `x = x0 + (col + 0.5) (x1 − x0) / width`, `y = y1 − (row + 0.5) (y1 − y0) / height`.
/// Distances are measured in pixels (anisotropic if the window and the image have different
/// aspect ratios). Parts of the border outside the window are clipped; an empty window
/// (`max <= min`) gives an all-zero image.
///
/// # Panics
///
/// If a border index is out of range for `positions`.
///
/// # Examples
///
/// ```
/// use dgli::{Border, ImageOptions, border_image};
/// // A 0.5 m square centred on the table.
/// let border = Border::grid(2, 2)?;
/// let positions = [[-0.25, -0.25, 0.0], [0.25, -0.25, 0.0], [-0.25, 0.25, 0.0], [0.25, 0.25, 0.0]];
/// let image = border_image(&positions, &border, &ImageOptions::default());
/// assert_eq!(image.len(), 64 * 64);
/// assert_eq!(image[16 * 64 + 32], 1); // top edge, y = 0.25
/// assert_eq!(image[32 * 64 + 32], 0); // centre
/// # Ok::<(), dgli::DgliError>(())
/// ```
pub fn border_image(positions: &[[f64; 3]], border: &Border, options: &ImageOptions) -> Vec<u8> {
    let (w, h) = (options.width, options.height);
    let mut image = vec![0u8; w * h];
    let ([x0, x1], [y0, y1]) = (options.x_range, options.y_range);
    if !(x1 > x0 && y1 > y0) || w == 0 || h == 0 {
        return image;
    }
    // Pixel coordinates: u to the right, v downwards, pixel (row, col) centred at (col+½, row+½).
    let to_pixels = |p: [f64; 3]| {
        [
            (p[0] - x0) / (x1 - x0) * w as f64,
            (y1 - p[1]) / (y1 - y0) * h as f64,
        ]
    };
    let half = 0.5 * options.line_width.max(0.0);
    let indices = border.indices();
    for (m, &p) in indices.iter().enumerate() {
        let q = indices[(m + 1) % indices.len()];
        let (a, b) = (
            to_pixels(positions[p as usize]),
            to_pixels(positions[q as usize]),
        );
        // Pixels whose centre can be within `half` of the edge: a clipped bounding box.
        let span = |lo: f64, hi: f64, n: usize| {
            let first = (lo - half - 0.5).ceil().max(0.0);
            let last = (hi + half - 0.5).floor().min(n as f64 - 1.0);
            if last >= first {
                first as usize..last as usize + 1
            } else {
                0..0
            }
        };
        let cols = span(a[0].min(b[0]), a[0].max(b[0]), w);
        for row in span(a[1].min(b[1]), a[1].max(b[1]), h) {
            for col in cols.clone() {
                let centre = [col as f64 + 0.5, row as f64 + 0.5];
                if distance_sq_2d(centre, a, b) <= half * half {
                    image[row * w + col] = 1;
                }
            }
        }
    }
    image
}

/// Squared distance from `p` to the segment `a b` in the plane.
fn distance_sq_2d(p: [f64; 2], a: [f64; 2], b: [f64; 2]) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (px, py) = (p[0] - a[0], p[1] - a[1]);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        ((px * dx + py * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let (ex, ey) = (px - t * dx, py - t * dy);
    ex * ex + ey * ey
}
