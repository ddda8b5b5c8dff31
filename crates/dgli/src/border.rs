//! Closed cloth borders and the 8 corner segments (spec §3.1 and §3.2).

use crate::error::{DgliError, Result};

/// The 8 selected segments as `[start, end]` particle indices, oriented along the border.
pub type Segments = [[u32; 2]; 8];

/// A closed border: particle indices in traversal order plus the border positions of its
/// 4 corners.
///
/// Border edge `m` joins vertex `m` to vertex `(m + 1) mod len`. A validated `Border` has at
/// least 4 vertices, no repeated particle, and 4 distinct corners in traversal order.
///
/// # Examples
///
/// ```
/// let border = dgli::Border::grid(20, 20)?;
/// assert_eq!(border.len(), 76);
/// assert_eq!(border.corners(), [0, 19, 38, 57]);
/// assert_eq!(border.segments(1)?[2], [39, 59]);
/// # Ok::<(), dgli::DgliError>(())
/// ```
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Border {
    indices: Vec<u32>,
    corners: [usize; 4],
}

impl Border {
    /// The border of a `rows` x `cols` particle grid stored row-major (`p = r * cols + c`).
    ///
    /// Traversal (spec §3.1, generalised to rectangles): row 0 with `c = 0 .. cols-2`, column
    /// `cols-1` with `r = 0 .. rows-2`, row `rows-1` with `c = cols-1 .. 1`, column 0 with
    /// `r = rows-1 .. 1`; `2 (rows-1) + 2 (cols-1)` vertices. The corners are particles
    /// `0`, `cols-1`, `rows*cols-1` and `(rows-1)*cols`. With positions `(x, y) = (c h, r h)`
    /// the traversal is counter-clockwise seen from +z.
    ///
    /// # Errors
    ///
    /// [`DgliError::GridTooSmall`] if `rows < 2` or `cols < 2`, [`DgliError::GridTooLarge`]
    /// if the particles do not fit `u32` indices.
    pub fn grid(rows: usize, cols: usize) -> Result<Border> {
        if rows < 2 || cols < 2 {
            return Err(DgliError::GridTooSmall { rows, cols });
        }
        if rows
            .checked_mul(cols)
            .is_none_or(|n| n - 1 > u32::MAX as usize)
        {
            return Err(DgliError::GridTooLarge { rows, cols });
        }
        let p = |r: usize, c: usize| (r * cols + c) as u32;
        let mut indices = Vec::with_capacity(2 * (rows - 1) + 2 * (cols - 1));
        indices.extend((0..cols - 1).map(|c| p(0, c)));
        indices.extend((0..rows - 1).map(|r| p(r, cols - 1)));
        indices.extend((1..cols).rev().map(|c| p(rows - 1, c)));
        indices.extend((1..rows).rev().map(|r| p(r, 0)));
        let corners = [0, cols - 1, cols - 1 + rows - 1, 2 * (cols - 1) + rows - 1];
        Ok(Border { indices, corners })
    }

    /// A closed border given as particle indices in traversal order, with the border
    /// positions (indices into `indices`) of its 4 corners.
    ///
    /// The corners must be distinct and in traversal order, cyclically: after rotating the
    /// border to start at `corners[0]`, the positions increase.
    ///
    /// # Errors
    ///
    /// [`DgliError::BorderTooShort`] for fewer than 4 vertices, [`DgliError::BadCorners`]
    /// for corners out of range or out of order, [`DgliError::RepeatedParticle`] if a
    /// particle appears twice.
    ///
    /// # Examples
    ///
    /// ```
    /// // The border of a 3 x 4 grid, listed by hand, starting at its second corner.
    /// let border = dgli::Border::from_indices(vec![3, 7, 11, 10, 9, 8, 4, 0, 1, 2], [0, 2, 5, 7])?;
    /// assert_eq!(border.corners(), [0, 2, 5, 7]);
    /// # Ok::<(), dgli::DgliError>(())
    /// ```
    pub fn from_indices(indices: Vec<u32>, corners: [usize; 4]) -> Result<Border> {
        let len = indices.len();
        if len < 4 {
            return Err(DgliError::BorderTooShort { len });
        }
        let rel = corners.map(|q| (q + len - corners[0] % len) % len);
        let ordered =
            corners.iter().all(|&q| q < len) && rel[1] > 0 && rel[1] < rel[2] && rel[2] < rel[3];
        if !ordered {
            return Err(DgliError::BadCorners { corners, len });
        }
        let mut sorted: Vec<(u32, usize)> = indices.iter().copied().zip(0..).collect();
        sorted.sort_unstable();
        if let Some(w) = sorted.windows(2).find(|w| w[0].0 == w[1].0) {
            return Err(DgliError::RepeatedParticle {
                particle: w[0].0,
                first: w[0].1,
                second: w[1].1,
            });
        }
        Ok(Border { indices, corners })
    }

    /// The particle indices in traversal order.
    pub fn indices(&self) -> &[u32] {
        &self.indices
    }

    /// Number of border vertices (= number of border edges).
    pub fn len(&self) -> usize {
        self.indices.len()
    }

    /// Always `false`: a validated border has at least 4 vertices.
    pub fn is_empty(&self) -> bool {
        self.indices.is_empty()
    }

    /// Border positions of the 4 corners.
    pub fn corners(&self) -> [usize; 4] {
        self.corners
    }

    /// Number of edges on side `k` (from corner `k` to corner `k + 1`).
    fn side_edges(&self, k: usize) -> usize {
        let len = self.len();
        (self.corners[(k + 1) % 4] + len - self.corners[k]) % len
    }

    /// The 8 corner segments with the given `offset` (spec §3.2; default 1), as
    /// `[start, end]` particle indices oriented along the border, in border order.
    ///
    /// For each corner `k` at border position `q_k`: `S_2k` is the edge starting `offset`
    /// vertices after the corner, `S_2k+1` the edge ending `offset` vertices before corner
    /// `k + 1`. Offset 0 takes the corner-incident edges, whose same-corner pairs are singular
    /// (spec §3.3); it is kept for experiments.
    ///
    /// # Errors
    ///
    /// [`DgliError::SideTooShort`] if a side has fewer than `2 * offset + 3` edges, the
    /// minimum for its two segments not to share a vertex (for square grids with offset 1:
    /// `n >= 6`).
    pub fn segments(&self, offset: usize) -> Result<Segments> {
        let len = self.len();
        // An offset near usize::MAX must not wrap around to a small `needed`.
        let needed = offset
            .checked_mul(2)
            .and_then(|n| n.checked_add(3))
            .unwrap_or(usize::MAX);
        if let Some(side) = (0..4).find(|&k| self.side_edges(k) < needed) {
            return Err(DgliError::SideTooShort {
                side,
                edges: self.side_edges(side),
                offset,
                needed,
            });
        }
        let at = |pos: usize| self.indices[pos % len];
        let mut segments = [[0; 2]; 8];
        for k in 0..4 {
            let q = self.corners[k];
            let next = q + self.side_edges(k);
            segments[2 * k] = [at(q + offset), at(q + offset + 1)];
            segments[2 * k + 1] = [at(next - 1 - offset), at(next - offset)];
        }
        Ok(segments)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Issue 11 item 10: `2 * offset + 3` wrapped for offset = usize::MAX, so the side check
    /// passed and every segment index was garbage (288 NaN values with exit 0).
    #[test]
    fn a_huge_offset_is_an_error_not_a_wrap() {
        let border = Border::grid(20, 20).expect("grid");
        for offset in [usize::MAX, usize::MAX / 2, usize::MAX / 2 - 1, 9] {
            let e = border.segments(offset).expect_err("too large");
            assert!(matches!(e, DgliError::SideTooShort { .. }), "{e}");
        }
        assert!(border.segments(8).is_ok());
    }

    #[test]
    fn square_grid_matches_the_spec() {
        let border = Border::grid(20, 20).expect("grid");
        assert_eq!(border.len(), 76);
        assert_eq!(border.corners(), [0, 19, 38, 57]);
        let corners = border.corners().map(|q| border.indices()[q]);
        assert_eq!(corners, [0, 19, 399, 380]);
        let expected = [
            [1, 2],
            [17, 18],
            [39, 59],
            [359, 379],
            [398, 397],
            [382, 381],
            [360, 340],
            [40, 20],
        ];
        assert_eq!(border.segments(1).expect("offset 1"), expected);
    }

    #[test]
    fn rectangular_grid_order_and_segments() {
        // 6 rows x 8 columns, p = r * 8 + c.
        let border = Border::grid(6, 8).expect("grid");
        assert_eq!(border.len(), 2 * 5 + 2 * 7);
        #[rustfmt::skip]
        let expected = [
            0, 1, 2, 3, 4, 5, 6,          // row 0
            7, 15, 23, 31, 39,            // column 7
            47, 46, 45, 44, 43, 42, 41,   // row 5
            40, 32, 24, 16, 8,            // column 0
        ];
        assert_eq!(border.indices(), expected);
        assert_eq!(border.corners(), [0, 7, 12, 19]);
        let segments = border.segments(1).expect("offset 1");
        assert_eq!(
            segments,
            [
                [1, 2],
                [5, 6],
                [15, 23],
                [31, 39],
                [46, 45],
                [42, 41],
                [32, 24],
                [16, 8]
            ]
        );
        // Offset 0: the corner-incident edges.
        assert_eq!(border.segments(0).expect("offset 0")[0], [0, 1]);
        assert_eq!(border.segments(0).expect("offset 0")[7], [8, 0]);
        // Offset 2 needs 7 edges per side, the short sides have 5.
        assert_eq!(
            border.segments(2),
            Err(DgliError::SideTooShort {
                side: 1,
                edges: 5,
                offset: 2,
                needed: 7
            })
        );
    }

    #[test]
    fn from_indices_rotated_start_gives_the_same_segments_rotated() {
        let grid = Border::grid(7, 9).expect("grid");
        let (idx, q) = (grid.indices(), grid.corners());
        // Start the list at corner 1; corner 1 becomes corner 0.
        let rotated: Vec<u32> = idx[q[1]..].iter().chain(&idx[..q[1]]).copied().collect();
        let len = idx.len();
        let corners = [0, q[2] - q[1], q[3] - q[1], len - q[1]];
        let border = Border::from_indices(rotated, corners).expect("valid");
        let (a, b) = (grid.segments(1).expect("a"), border.segments(1).expect("b"));
        for i in 0..8 {
            assert_eq!(b[i], a[(i + 2) % 8]);
        }
        // Corners given from another start, cyclically.
        let same = Border::from_indices(idx.to_vec(), [q[1], q[2], q[3], q[0]]).expect("cyclic");
        assert_eq!(same.segments(1).expect("c")[0], a[2]);
    }

    #[test]
    fn validation_errors() {
        assert_eq!(
            Border::from_indices(vec![1, 2, 3], [0, 1, 2, 2]),
            Err(DgliError::BorderTooShort { len: 3 })
        );
        assert_eq!(
            Border::from_indices(vec![1, 2, 3, 4, 5], [0, 2, 1, 3]),
            Err(DgliError::BadCorners {
                corners: [0, 2, 1, 3],
                len: 5
            })
        );
        assert_eq!(
            Border::from_indices(vec![1, 2, 3, 4, 5], [0, 1, 2, 5]),
            Err(DgliError::BadCorners {
                corners: [0, 1, 2, 5],
                len: 5
            })
        );
        assert_eq!(
            Border::from_indices(vec![1, 2, 3, 4, 5], [1, 1, 2, 3]),
            Err(DgliError::BadCorners {
                corners: [1, 1, 2, 3],
                len: 5
            })
        );
        assert_eq!(
            Border::from_indices(vec![7, 2, 3, 7, 5], [0, 1, 2, 3]),
            Err(DgliError::RepeatedParticle {
                particle: 7,
                first: 0,
                second: 3
            })
        );
        assert_eq!(
            Border::grid(1, 5),
            Err(DgliError::GridTooSmall { rows: 1, cols: 5 })
        );
        assert_eq!(
            Border::grid(1 << 20, 1 << 13),
            Err(DgliError::GridTooLarge {
                rows: 1 << 20,
                cols: 1 << 13
            })
        );
        let small = Border::grid(5, 5).expect("grid");
        assert!(matches!(
            small.segments(1),
            Err(DgliError::SideTooShort {
                edges: 4,
                needed: 5,
                ..
            })
        ));
        assert!(Border::grid(6, 6).expect("grid").segments(1).is_ok());
        assert_eq!(
            DgliError::BorderTooShort { len: 3 }.to_string(),
            "border has 3 vertices, at least 4 are needed"
        );
    }
}
