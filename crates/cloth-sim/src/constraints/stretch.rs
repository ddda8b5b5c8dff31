//! Distance constraints for stretch (mesh edges, with compression slack) and shear
//! (quad cross diagonals).

use super::Constraint;
use crate::math::{V3, axpy, norm, sub};

/// Keeps `|x_a - x_b|` within `[min_len, rest]` (a one-sided slack below the rest length).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Distance {
    p: [u32; 2],
    rest: f32,
    min_len: f32,
    compliance: f32,
}

impl Distance {
    pub fn new(a: u32, b: u32, rest: f32, min_len: f32, compliance: f32) -> Self {
        Self {
            p: [a, b],
            rest,
            min_len,
            compliance,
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
    fn solve(&self, lambda: &mut f32, x: &[V3], w: &[f32], alpha_scale: f32) -> [V3; 2] {
        let (a, b) = (self.p[0] as usize, self.p[1] as usize);
        let d = sub(x[a], x[b]);
        let l = norm(d);
        let c = if l > self.rest {
            l - self.rest
        } else if l < self.min_len {
            l - self.min_len
        } else {
            return [[0.0; 3]; 2];
        };
        let (wa, wb) = (w[a], w[b]);
        let at = self.compliance * alpha_scale;
        let den = wa + wb + at;
        if den <= 0.0 || l <= 0.0 {
            return [[0.0; 3]; 2];
        }
        let dl = (-c - at * *lambda) / den;
        *lambda += dl;
        let s = dl / l;
        let mut da = [0.0; 3];
        let mut db = [0.0; 3];
        axpy(&mut da, wa * s, d);
        axpy(&mut db, -wb * s, d);
        [da, db]
    }

    #[inline]
    fn apply(&self, d: &[V3; 2], x: &mut [V3]) {
        let (a, b) = (self.p[0] as usize, self.p[1] as usize);
        axpy(&mut x[a], 1.0, d[0]);
        axpy(&mut x[b], 1.0, d[1]);
    }
}
