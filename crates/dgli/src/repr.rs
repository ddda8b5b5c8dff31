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

#[cfg(test)]
mod tests {
    use super::*;

    fn square(n: usize, centre: [f64; 2], side: f64) -> Vec<[f64; 3]> {
        let h = side / (n - 1) as f64;
        (0..n * n)
            .map(|p| {
                let (r, c) = ((p / n) as f64, (p % n) as f64);
                [
                    centre[0] - side / 2.0 + c * h,
                    centre[1] - side / 2.0 + r * h,
                    0.01 * r,
                ]
            })
            .collect()
    }

    #[test]
    fn normalized_border_is_relative_to_the_first_vertex() {
        let border = Border::grid(4, 4).expect("grid");
        let p = square(4, [3.0, -2.0], 0.3);
        let v = normalized_border(&p, &border);
        assert_eq!(v.len(), 3 * 12);
        assert_eq!(v[..3], [0.0, 0.0, 0.0]);
        for (m, &q) in border.indices().iter().enumerate() {
            for k in 0..3 {
                assert!((v[3 * m + k] - (p[q as usize][k] - p[0][k])).abs() < 1e-12);
            }
        }
        // Translation invariant.
        let shifted: Vec<[f64; 3]> = p
            .iter()
            .map(|x| [x[0] + 1.0, x[1] - 5.0, x[2] + 0.5])
            .collect();
        let w = normalized_border(&shifted, &border);
        assert!(v.iter().zip(&w).all(|(a, b)| (a - b).abs() < 1e-12));
    }

    #[test]
    fn border_image_draws_the_outline_only() {
        let border = Border::grid(10, 10).expect("grid");
        let options = ImageOptions::default();
        // Side 0.5 m centred: edges at ±0.25 m, i.e. pixel rows/columns 16 and 48 in 64.
        let image = border_image(&square(10, [0.0, 0.0], 0.5), &border, &options);
        assert_eq!(image.len(), 64 * 64);
        assert!(image.iter().all(|&x| x <= 1));
        let at = |r: usize, c: usize| image[r * 64 + c];
        for i in 17..47 {
            // The outline is on the pixel boundaries 16 and 48: both neighbours are set.
            assert_eq!((at(15, i), at(16, i), at(47, i), at(48, i)), (1, 1, 1, 1));
            assert_eq!((at(i, 15), at(i, 16), at(i, 47), at(i, 48)), (1, 1, 1, 1));
            assert_eq!((at(14, i), at(32, i), at(i, 32), at(49, i)), (0, 0, 0, 0));
        }
        // 4 lines of 2 x 32 pixels (centres within 0.5 px of the edge, end caps reach no
        // further centre); the two lines through each corner share 1 pixel.
        assert_eq!(image.iter().filter(|&&x| x == 1).count(), 4 * 2 * 32 - 4);
    }

    #[test]
    fn border_image_orientation_clipping_and_width() {
        let border = Border::grid(2, 2).expect("grid");
        // A small square in the window's upper-left quadrant shows up in the upper-left.
        let p = [
            [-0.4, 0.3, 0.0],
            [-0.3, 0.3, 0.0],
            [-0.4, 0.4, 0.0],
            [-0.3, 0.4, 0.0],
        ];
        let image = border_image(&p, &border, &ImageOptions::default());
        let set: Vec<usize> = (0..64 * 64).filter(|&i| image[i] == 1).collect();
        assert!(!set.is_empty() && set.iter().all(|&i| i / 64 < 32 && i % 64 < 32));
        // Entirely outside the window: empty image.
        let far: Vec<[f64; 3]> = p.iter().map(|x| [x[0] + 10.0, x[1], x[2]]).collect();
        assert!(
            border_image(&far, &border, &ImageOptions::default())
                .iter()
                .all(|&x| x == 0)
        );
        // A wider line sets more pixels; a degenerate window gives zeros.
        let wide = ImageOptions {
            line_width: 3.0,
            ..ImageOptions::default()
        };
        let count = |img: Vec<u8>| img.iter().filter(|&&x| x == 1).count();
        assert!(count(border_image(&p, &border, &wide)) > set.len());
        let empty = ImageOptions {
            x_range: [1.0, 1.0],
            ..ImageOptions::default()
        };
        assert_eq!(count(border_image(&p, &border, &empty)), 0);
        let small = ImageOptions {
            width: 8,
            height: 4,
            ..ImageOptions::default()
        };
        assert_eq!(border_image(&p, &border, &small).len(), 32);
    }
}
