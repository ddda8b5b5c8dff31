//! Distance constraints for stretch (mesh edges, with compression slack) and shear
//! (quad cross diagonals).

use super::Constraint;
use super::blocked::Local;
use crate::math::{V3, axpy, norm2, scale, sub};

/// Keeps `|x_a - x_b|` within `[min_len, rest]` (a one-sided slack below the rest length).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Distance {
    p: [u32; 2],
    rest: f32,
    min_len: f32,
    compliance: f32,
    /// Squared lengths outside which the constraint is active (no square root needed to
    /// skip a satisfied edge): `rest²·(1 + TOLERANCE)` and `min_len²·(1 - TOLERANCE)`.
    hi2: f32,
    lo2: f32,
    /// For a warp or weft edge, its collinear mesh neighbours at rest (global indices):
    /// the particle before `p[0]` and the one after `p[1]` along the edge's line, or
    /// `u32::MAX` (see [`Distance::fold_min`]).
    line: [u32; 2],
    /// The shortest length the edge keeps when it is not folded.
    base_min: f32,
    /// `base_min` lowered by compression set (see [`Distance::fold_min`]): never above
    /// `base_min`, equal to it unless the edge was held shorter.
    set_min: f32,
    /// `cos(phi)` of the turn at which folding starts to allow more than `base_min`:
    /// `2 (base_min / rest)² - 1`.
    straight_cos: f32,
}

/// Relative squared-length tolerance (a strain of 5e-7) under which an edge counts as
/// satisfied; it spares the square root for the many edges of a cloth at rest.
const TOLERANCE: f32 = 1e-6;

impl Distance {
    pub fn new(a: u32, b: u32, rest: f32, min_len: f32, compliance: f32) -> Self {
        Self {
            p: [a, b],
            rest,
            min_len,
            compliance,
            hi2: rest * rest * (1.0 + TOLERANCE),
            lo2: min_len * min_len * (1.0 - TOLERANCE),
            line: [u32::MAX; 2],
            base_min: min_len,
            set_min: min_len,
            straight_cos: if rest > 0.0 {
                2.0 * (min_len / rest).powi(2) - 1.0
            } else {
                1.0
            },
        }
    }

    /// The same edge with collinear neighbours `before` `p[0]` and `after` `p[1]`.
    pub fn with_line(self, before: u32, after: u32) -> Self {
        Self {
            line: [before, after],
            ..self
        }
    }

    /// True if the edge has collinear neighbours at both ends.
    pub fn has_line(&self) -> bool {
        self.line[0] != u32::MAX && self.line[1] != u32::MAX
    }

    /// Lets the edge shorten as far as a crease inside it needs. The polyline
    /// `before, a, b, after` turns by `phi` over the edge; an edge that spans a fold
    /// (`phi` near 180°, a crease between two particle rows: the strip between them
    /// would otherwise stand as a wall one edge high) may shorten to `rest * cos(phi / 2)`
    /// (the chord of an edge folded in two about its middle), never below `floor` (one
    /// cloth thickness) and never above the unfolded minimum. `x` are the global
    /// positions, `base` the block's first particle. No-op for an edge without a line.
    ///
    /// With `set > 0` (a fraction per call), compression sets: an edge shorter than its
    /// unfolded minimum lowers that minimum by `set` of the difference each call (cloth
    /// held squeezed buckles below the mesh scale and stays so, instead of pushing back
    /// when let go), and raises it again, up to the unfolded minimum, as far as the edge
    /// lengthens (never pushing it longer). `set = 0` keeps the unfolded minimum fixed.
    #[inline]
    pub fn fold_min(&mut self, x: &[V3], base: usize, floor: f32, set: f32) {
        if self.line[0] == u32::MAX || self.line[1] == u32::MAX {
            return;
        }
        let (a, b) = (self.p[0] as usize + base, self.p[1] as usize + base);
        if set > 0.0 {
            let l = norm2(sub(x[a], x[b])).sqrt();
            self.set_min = if l < self.set_min {
                (self.set_min - set * (self.set_min - l)).max(floor)
            } else {
                l.min(self.base_min)
            };
        }
        let u = sub(x[a], x[self.line[0] as usize]);
        let v = sub(x[self.line[1] as usize], x[b]);
        let (lu, lv) = (norm2(u), norm2(v));
        let d = u[0] * v[0] + u[1] * v[1] + u[2] * v[2];
        // Fast path, no square root: bent by less than the unfolded minimum allows
        // (`cos(phi / 2) >= base_min / rest`, that is `cos(phi) >= straight_cos`).
        let c0 = self.straight_cos;
        let min = if c0 >= 0.0 && d > 0.0 && d * d >= c0 * c0 * lu * lv {
            self.set_min
        } else if lu > 0.0 && lv > 0.0 {
            let cos_phi = d / (lu * lv).sqrt();
            let half = (0.5 * (1.0 + cos_phi)).max(0.0).sqrt();
            (self.rest * half).max(floor).min(self.set_min)
        } else {
            self.set_min
        };
        if min.is_finite() && min != self.min_len {
            self.min_len = min;
            self.lo2 = min * min * (1.0 - TOLERANCE);
        }
    }
}

impl Distance {
    /// Strain limiting: if the constraint is longer than `(1 + limit) * rest`, moves both
    /// ends (by inverse mass) to that length, shifting `prev` by the same amount so the
    /// velocity the substep ends with is unchanged. `scale2` is `(1 + limit)²`. Returns
    /// true if it moved anything.
    #[inline]
    pub fn limit(&self, x: &mut [V3], prev: &mut [V3], w: &[f32], limit: f32, scale2: f32) -> bool {
        let (a, b) = (self.p[0] as usize, self.p[1] as usize);
        let d = sub(x[a], x[b]);
        let l2 = norm2(d);
        if l2 <= self.rest * self.rest * scale2 {
            return false;
        }
        let (wa, wb) = (w[a], w[b]);
        if wa + wb <= 0.0 {
            return false;
        }
        let l = l2.sqrt();
        let s = (l - self.rest * (1.0 + limit)) / (l * (wa + wb));
        for (p, f) in [(a, -wa * s), (b, wb * s)] {
            axpy(&mut x[p], f, d);
            axpy(&mut prev[p], f, d);
        }
        true
    }
}

impl Local for Distance {
    fn rebased(&self, base: u32) -> Self {
        Self {
            p: self.p.map(|i| i - base),
            ..*self
        }
    }
}

impl Constraint for Distance {
    type Delta = [V3; 2];

    #[inline]
    fn particles(&self) -> &[u32] {
        &self.p
    }

    #[inline]
    fn solve(&self, lambda: &mut f32, x: &[V3], w: &[f32], alpha_scale: f32) -> Option<[V3; 2]> {
        let (a, b) = (self.p[0] as usize, self.p[1] as usize);
        let d = sub(x[a], x[b]);
        let l2 = norm2(d);
        if l2 <= self.hi2 && l2 >= self.lo2 {
            return None;
        }
        let l = l2.sqrt();
        let c = l - l.max(self.min_len).min(self.rest);
        let (wa, wb) = (w[a], w[b]);
        let at = self.compliance * alpha_scale;
        let den = wa + wb + at;
        if den <= 0.0 || l <= 0.0 {
            return None;
        }
        let dl = (-c - at * *lambda) / den;
        *lambda += dl;
        let s = dl / l;
        Some([scale(d, wa * s), scale(d, -wb * s)])
    }

    #[inline]
    fn apply(&self, d: &[V3; 2], x: &mut [V3]) {
        let (a, b) = (self.p[0] as usize, self.p[1] as usize);
        axpy(&mut x[a], 1.0, d[0]);
        axpy(&mut x[b], 1.0, d[1]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Particles 0-1-2-3 on a line along x, 1 cm apart; the edge 1-2 with its line.
    fn edge() -> Distance {
        Distance::new(1, 2, 0.01, 0.0098, 0.0).with_line(0, 3)
    }

    #[test]
    fn a_straight_or_gently_bent_edge_keeps_its_minimum() {
        let mut d = edge();
        let straight = [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.02, 0.0, 0.0],
            [0.03, 0.0, 0.0],
        ];
        d.fold_min(&straight, 0, 0.003, 0.0);
        assert_eq!(d.min_len, 0.0098);
        // 10° over the edge: cos 5° = 0.996 of the rest length, above the minimum; 30°:
        // cos 15° = 0.966, below it (3.4 % of shortening allowed).
        let bent = |deg: f32| {
            let (c, s) = (deg.to_radians().cos(), deg.to_radians().sin());
            [
                [0.0, 0.0, 0.0],
                [0.01, 0.0, 0.0],
                [0.02, 0.0, 0.0],
                [0.02 + 0.01 * c, 0.0, 0.01 * s],
            ]
        };
        d.fold_min(&bent(10.0), 0, 0.003, 0.0);
        assert_eq!(d.min_len, 0.0098);
        d.fold_min(&bent(30.0), 0, 0.003, 0.0);
        assert!((d.min_len - 0.01 * 15f32.to_radians().cos()).abs() < 1e-7);
    }

    #[test]
    fn an_edge_folded_back_on_itself_may_shorten_to_the_floor_and_recovers() {
        let mut d = edge();
        // The line turns 180° over the edge (a crease inside it): 0 -> 1 along +x, 2 -> 3
        // along -x, 3 mm above.
        let folded = [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.012, 0.0, 0.003],
            [0.002, 0.0, 0.003],
        ];
        d.fold_min(&folded, 0, 0.003, 0.0);
        assert!((d.min_len - 0.003).abs() < 1e-7, "{}", d.min_len);
        // A right angle over the edge: cos 45° of the rest length.
        let square = [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.015, 0.0, 0.005],
            [0.015, 0.0, 0.015],
        ];
        d.fold_min(&square, 0, 0.003, 0.0);
        assert!(
            (d.min_len - 0.01 * 0.5f32.sqrt()).abs() < 1e-6,
            "{}",
            d.min_len
        );
        let straight = [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.02, 0.0, 0.0],
            [0.03, 0.0, 0.0],
        ];
        d.fold_min(&straight, 0, 0.003, 0.0);
        assert_eq!(d.min_len, 0.0098);
        // The constraint then pushes a shortened edge back out to the minimum.
        let mut lambda = 0.0;
        let x = [
            [0.0; 3],
            [0.01, 0.0, 0.0],
            [0.015, 0.0, 0.0],
            [0.03, 0.0, 0.0],
        ];
        let dx = d.solve(&mut lambda, &x, &[1.0; 4], 0.0).expect("active");
        assert!(dx[0][0] < 0.0 && dx[1][0] > 0.0, "{dx:?}");
    }

    /// Particles 0-1-2-3 on a line along x with the edge 1-2 `len` long.
    fn squeezed(len: f32) -> [V3; 4] {
        [
            [0.0, 0.0, 0.0],
            [0.01, 0.0, 0.0],
            [0.01 + len, 0.0, 0.0],
            [0.02 + len, 0.0, 0.0],
        ]
    }

    #[test]
    fn a_held_squeeze_sets_and_lengthening_takes_the_set_back() {
        // Without compression set the minimum stays, however long the edge is held short.
        let mut fixed = edge();
        for _ in 0..100 {
            fixed.fold_min(&squeezed(0.009), 0, 0.003, 0.0);
        }
        assert_eq!(fixed.min_len, 0.0098);
        // With it, the minimum moves toward the held length by the fraction each call:
        // 0.0098 - 0.5 * 0.0008, then half the rest of the way.
        let mut d = edge();
        d.fold_min(&squeezed(0.009), 0, 0.003, 0.5);
        assert!((d.min_len - 0.0094).abs() < 1e-7, "{}", d.min_len);
        for _ in 0..40 {
            d.fold_min(&squeezed(0.009), 0, 0.003, 0.5);
        }
        assert!((d.min_len - 0.009).abs() < 1e-6, "{}", d.min_len);
        // The set edge no longer pushes at its held length.
        let mut lambda = 0.0;
        assert!(
            d.solve(&mut lambda, &squeezed(0.009), &[1.0; 4], 0.0)
                .is_none_or(|dx| dx.iter().all(|p| norm2(*p) < 1e-14))
        );
        // Never below the floor (one thickness).
        let mut flat = edge();
        for _ in 0..100 {
            flat.fold_min(&squeezed(0.001), 0, 0.003, 0.5);
        }
        assert!((flat.min_len - 0.003).abs() < 1e-7, "{}", flat.min_len);
        // Lengthening takes the set back as far as the edge goes, never pushing it
        // longer, and never past the unfolded minimum.
        d.fold_min(&squeezed(0.0095), 0, 0.003, 0.5);
        assert!((d.min_len - 0.0095).abs() < 1e-7, "{}", d.min_len);
        d.fold_min(&squeezed(0.01), 0, 0.003, 0.5);
        assert_eq!(d.min_len, 0.0098);
    }

    #[test]
    fn an_edge_without_a_line_is_left_alone() {
        let mut d = Distance::new(1, 2, 0.01, 0.0098, 0.0);
        let folded = [
            [0.0; 3],
            [0.01, 0.0, 0.0],
            [0.012, 0.0, 0.003],
            [0.002, 0.0, 0.003],
        ];
        d.fold_min(&folded, 0, 0.003, 0.0);
        assert_eq!(d.min_len, 0.0098);
    }
}
