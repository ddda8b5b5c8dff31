//! Isometric bending (Bergou et al. 2006, "A quadratic bending model for inextensible
//! surfaces") as an XPBD constraint on each interior edge and its two opposite vertices.
//!
//! `C = |K0 x0 + K1 x1 + K2 x2 + K3 x3| - |K x̄|` with cotangent weights `K` from the rest
//! shape; the vector `K x` is the discrete curvature normal across the edge, zero for a
//! flat rest patch. Its gradient is `K_i n`, so a projection costs one square root.

use super::Constraint;
use super::blocked::Local;
use crate::math::{V3, axpy, cross, dot, norm, scale, sub};
use crate::mesh::{ClothMesh, GridSpec};

#[derive(Debug, Clone, Copy)]
pub(crate) struct Bend {
    p: [u32; 4],
    k: [f32; 4],
    rest: f32,
    compliance: f32,
    /// `|K x|²` below which a flat-rest constraint is skipped without a square root.
    skip2: f32,
    /// Length of the shared edge (m), the scale of the plastic yield.
    edge: f32,
}

fn cot(a: V3, b: V3) -> f32 {
    let c = dot(a, b);
    let s = norm(cross(a, b));
    c / s.max(1e-12)
}

impl Bend {
    /// `e0`-`e1` is the shared edge, `o0` and `o1` the opposite vertices; `x` rest positions.
    pub fn new(e0: u32, e1: u32, o0: u32, o1: u32, x: &[V3], compliance: f32) -> Self {
        let [x0, x1, x2, x3] = [e0, e1, o0, o1].map(|i| x[i as usize]);
        let a0 = sub(x1, x0);
        let a1 = sub(x2, x0);
        let a2 = sub(x3, x0);
        let a3 = sub(x2, x1);
        let a4 = sub(x3, x1);
        let c01 = cot(a0, a1);
        let c02 = cot(a0, a2);
        let c03 = cot(scale(a0, -1.0), a3);
        let c04 = cot(scale(a0, -1.0), a4);
        let k = [c03 + c04, c01 + c02, -c01 - c03, -c02 - c04];
        let mut v = [0.0; 3];
        for (ki, xi) in k.iter().zip([x0, x1, x2, x3]) {
            axpy(&mut v, *ki, xi);
        }
        let rest = norm(v);
        let rest = if rest < 1e-6 * norm(a0) { 0.0 } else { rest };
        // 1e-6 of the edge length: far below any visible bend, far above rounding.
        let skip = if rest == 0.0 { 1e-6 * norm(a0) } else { 0.0 };
        Self {
            p: [e0, e1, o0, o1],
            k,
            rest,
            compliance,
            skip2: skip * skip,
            edge: norm(a0),
        }
    }
}

impl Bend {
    /// A stencil with explicit weights `k` on particles `p` (weights summing to zero, so
    /// a rigid motion leaves `K x` unchanged); `x` rest positions, `edge` the length
    /// that scales the plastic yield. A particle may repeat with weight 0 (a three-point
    /// stencil).
    fn with_weights(p: [u32; 4], k: [f32; 4], x: &[V3], edge: f32, compliance: f32) -> Self {
        let mut v = [0.0; 3];
        for (ki, &i) in k.iter().zip(&p) {
            axpy(&mut v, *ki, x[i as usize]);
        }
        let rest = norm(v);
        let rest = if rest < 1e-6 * edge { 0.0 } else { rest };
        let skip = if rest == 0.0 { 1e-6 * edge } else { 0.0 };
        Self {
            p,
            k,
            rest,
            compliance,
            skip2: skip * skip,
            edge,
        }
    }

    /// The particle indices and `K0 x0 + K1 x1 + K2 x2 + K3 x3`, whose length is the
    /// bending measure (shared by the projection and the creep update).
    #[inline(always)]
    fn kx(&self, x: &[V3]) -> ([usize; 4], V3) {
        let [i0, i1, i2, i3] = self.p.map(|i| i as usize);
        let k = self.k;
        let (x0, x1, x2, x3) = (x[i0], x[i1], x[i2], x[i3]);
        let v = [
            k[0] * x0[0] + k[1] * x1[0] + k[2] * x2[0] + k[3] * x3[0],
            k[0] * x0[1] + k[1] * x1[1] + k[2] * x2[1] + k[3] * x3[1],
            k[0] * x0[2] + k[1] * x1[2] + k[2] * x2[2] + k[3] * x3[2],
        ];
        ([i0, i1, i2, i3], v)
    }

    /// Plastic creep: where `|K x|` differs from the rest value by more than
    /// `yield_ratio * edge`, the rest value moves toward it by `fraction` of the excess.
    #[inline]
    pub fn creep(&mut self, x: &[V3], yield_ratio: f32, fraction: f32) {
        let (_, v) = self.kx(x);
        let l2 = dot(v, v);
        let y = yield_ratio * self.edge;
        // Flat rest and within the yield: the common case, without a square root.
        if self.rest == 0.0 && l2 <= y * y {
            return;
        }
        let excess = l2.sqrt() - self.rest;
        if excess.abs() > y {
            self.rest = (self.rest + fraction * (excess - y.copysign(excess))).max(0.0);
        }
    }
}

/// Bending constraints for `mesh`: the grid stencils of [`grid`] when the mesh is a
/// [`ClothMesh::grid`] and `on_grid` is set, else Bergou's stencil on every interior edge.
pub(crate) fn for_mesh(mesh: &ClothMesh, compliance: f32, on_grid: bool) -> Vec<Bend> {
    match mesh.grid_spec() {
        Some(spec) if on_grid => grid(spec, mesh.positions(), compliance),
        _ => mesh
            .edges()
            .iter()
            .zip(mesh.edge_opposite())
            .filter(|(_, o)| o[1] != u32::MAX)
            .map(|(e, o)| Bend::new(e[0], e[1], o[0], o[1], mesh.positions(), compliance))
            .collect(),
    }
}

/// Quadratic bending on a grid, independent of its triangulation: at every interior
/// particle the second differences along its row and its column, and on every quad the
/// twist `x_a + x_c - x_b - x_d` (weight √2), all as `|K x| - |K x̄|` constraints.
///
/// For a nearly isometric deformation of a flat sheet, with rest coordinates `(u, v)`,
/// `|x_uu|² + 2 |x_uv|² + |x_vv|²` is the squared second fundamental form, `4 H²`
/// (Gaussian curvature stays 0), so the sum of squared constraints is the same Willmore
/// energy that Bergou et al. 2006 discretise with cotangent weights, and it is rotation
/// invariant: a crease costs the same in every direction. Bergou's per-edge stencils on
/// the napkin's right triangles are the row/column second differences of only the
/// particles with four neighbours (twice each) plus the quad twist with weight 2, that
/// is `|x_uu|² + |x_vv|² + 4 |x_uv|²`: a diagonal crease costs 1.5 times an axis crease
/// and creases prefer the mesh lines (see docs/physics.md, "Creases in any direction").
/// Every stencil is symmetric under the grid's mirrors, so every corner bends alike.
fn grid(spec: GridSpec, x: &[V3], compliance: f32) -> Vec<Bend> {
    let (rows, cols) = (spec.rows as usize, spec.cols as usize);
    let hx = spec.width_m / (cols - 1) as f32;
    let hy = spec.height_m / (rows - 1) as f32;
    let id = |r: usize, c: usize| (r * cols + c) as u32;
    // Weights scaled so every |K x| is (curvature) x (cell area), as Bergou's are.
    let (sx, sy, st) = (hy / hx, hx / hy, std::f32::consts::SQRT_2);
    let mut out = Vec::with_capacity(2 * rows * cols + (rows - 1) * (cols - 1));
    for r in 0..rows {
        for c in 0..cols {
            let p = id(r, c);
            if c > 0 && c + 1 < cols {
                let k = [2.0 * sx, 0.0, -sx, -sx];
                out.push(Bend::with_weights(
                    [p, p, id(r, c - 1), id(r, c + 1)],
                    k,
                    x,
                    hx,
                    compliance,
                ));
            }
            if r > 0 && r + 1 < rows {
                let k = [2.0 * sy, 0.0, -sy, -sy];
                out.push(Bend::with_weights(
                    [p, p, id(r - 1, c), id(r + 1, c)],
                    k,
                    x,
                    hy,
                    compliance,
                ));
            }
            if r + 1 < rows && c + 1 < cols {
                let k = [st, st, -st, -st];
                out.push(Bend::with_weights(
                    [p, id(r + 1, c + 1), id(r, c + 1), id(r + 1, c)],
                    k,
                    x,
                    (hx * hy).sqrt(),
                    compliance,
                ));
            }
        }
    }
    out
}

impl Local for Bend {
    fn rebased(&self, base: u32) -> Self {
        Self {
            p: self.p.map(|i| i - base),
            ..*self
        }
    }
}

impl Constraint for Bend {
    type Delta = [V3; 4];

    #[inline]
    fn particles(&self) -> &[u32] {
        &self.p
    }

    #[inline]
    fn solve(&self, lambda: &mut f32, x: &[V3], w: &[f32], alpha_scale: f32) -> Option<[V3; 4]> {
        let ([i0, i1, i2, i3], v) = self.kx(x);
        let k = self.k;
        let l2 = dot(v, v);
        // A flat patch (the common resting case) needs no square root.
        if l2 < 1e-18 || l2 < self.skip2 {
            return None;
        }
        let l = l2.sqrt();
        let c = l - self.rest;
        let (w0, w1, w2, w3) = (w[i0], w[i1], w[i2], w[i3]);
        let at = self.compliance * alpha_scale;
        let den = at + w0 * k[0] * k[0] + w1 * k[1] * k[1] + w2 * k[2] * k[2] + w3 * k[3] * k[3];
        let ok = den > 0.0;
        let dl = (-c - at * *lambda) / den;
        let dl = if ok { dl } else { 0.0 };
        *lambda += dl;
        // The unit normal folded into the per-particle factor: one division for all four.
        let s = if ok { dl / l } else { 0.0 };
        Some([
            scale(v, w0 * k[0] * s),
            scale(v, w1 * k[1] * s),
            scale(v, w2 * k[2] * s),
            scale(v, w3 * k[3] * s),
        ])
    }

    #[inline]
    fn apply(&self, d: &[V3; 4], x: &mut [V3]) {
        let [i0, i1, i2, i3] = [
            self.p[0] as usize,
            self.p[1] as usize,
            self.p[2] as usize,
            self.p[3] as usize,
        ];
        axpy(&mut x[i0], 1.0, d[0]);
        axpy(&mut x[i1], 1.0, d[1]);
        axpy(&mut x[i2], 1.0, d[2]);
        axpy(&mut x[i3], 1.0, d[3]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_patch_is_at_rest_and_fold_is_not() {
        let x = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.4, 1.0, 0.0],
            [0.6, -1.0, 0.0],
        ];
        let b = Bend::new(0, 1, 2, 3, &x, 0.0);
        assert_eq!(b.rest, 0.0);
        let mut l = 0.0;
        assert!(b.solve(&mut l, &x, &[1.0; 4], 1.0).is_none());
        let mut bent = x.clone();
        bent[3] = [0.6, -0.7, 0.7];
        let d = b.solve(&mut l, &bent, &[1.0; 4], 1.0).expect("bent");
        assert!(d.iter().any(|v| norm(*v) > 1e-3));
        // Corrections conserve momentum (weights sum to zero).
        let s: f32 = (0..4).map(|i| d[i][2]).sum();
        assert!(s.abs() < 1e-5);
    }
}
