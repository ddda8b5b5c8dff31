//! Isometric bending (Bergou et al. 2006, "A quadratic bending model for inextensible
//! surfaces") as an XPBD constraint on each interior edge and its two opposite vertices.
//!
//! `C = |K0 x0 + K1 x1 + K2 x2 + K3 x3| - |K x̄|` with cotangent weights `K` from the rest
//! shape; the vector `K x` is the discrete curvature normal across the edge, zero for a
//! flat rest patch. Its gradient is `K_i n`, so a projection costs one square root.

use super::Constraint;
use super::blocked::Local;
use crate::math::{V3, add, axpy, cross, dot, norm, norm2, scale, sub};

/// The plasticity rule of [`Bend::creep`] (`material.bend_yield`, `bend_creep_gate`,
/// `bend_set_whole`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Creep {
    pub yield_ratio: f32,
    pub gate: Option<f32>,
    pub set_whole: bool,
}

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
    /// `c.yield_ratio * edge`, the rest value moves toward it by `fraction` of the
    /// excess over the yield (of the whole excess while bending further with
    /// `c.set_whole`). With `c.gate`, nothing creeps while one of the four particles'
    /// velocities `vel` differs from their mean by more than the gate, or while one of
    /// them is `asleep` (a sleeping particle's velocity is zero whatever the cloth under
    /// it does; an empty `asleep` means none sleeps).
    #[inline]
    pub fn creep(&mut self, x: &[V3], vel: &[V3], asleep: &[bool], c: &Creep, fraction: f32) {
        let (ii, v) = self.kx(x);
        let l2 = dot(v, v);
        let y = c.yield_ratio * self.edge;
        // Flat rest and within the yield: the common case, without a square root.
        if self.rest == 0.0 && l2 <= y * y {
            return;
        }
        if let Some(gate) = c.gate {
            if !asleep.is_empty() && ii.iter().any(|&i| asleep[i]) {
                return;
            }
            let mut mean = [0.0f32; 3];
            for &i in &ii {
                mean = add(mean, scale(vel[i], 0.25));
            }
            if ii.iter().any(|&i| norm2(sub(vel[i], mean)) > gate * gate) {
                return;
            }
        }
        let excess = l2.sqrt() - self.rest;
        if excess.abs() > y {
            let kept = if c.set_whole && excess > 0.0 {
                0.0
            } else {
                y.copysign(excess)
            };
            self.rest = (self.rest + fraction * (excess - kept)).max(0.0);
        }
    }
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
        let x = flat();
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

    /// The flat unit patch of `flat_patch_is_at_rest_and_fold_is_not`.
    fn flat() -> Vec<V3> {
        vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.4, 1.0, 0.0],
            [0.6, -1.0, 0.0],
        ]
    }

    /// [`flat`] with its wing `o1` turned 90° about the shared edge, its bending
    /// constraint, and that patch's `|K x|`.
    fn folded() -> (Bend, Vec<V3>, f32) {
        let b = Bend::new(0, 1, 2, 3, &flat(), 0.0);
        let mut x = flat();
        x[3] = [0.6, 0.0, 1.0];
        let (_, v) = b.kx(&x);
        (b, x, norm(v))
    }

    const RULE: Creep = Creep {
        yield_ratio: 0.3,
        gate: None,
        set_whole: false,
    };

    #[test]
    fn a_held_crease_keeps_the_yield_unless_it_sets_whole() {
        let (mut b, x, k) = folded();
        let still = [[0.0; 3]; 4];
        b.creep(&x, &still, &[], &RULE, 1.0);
        assert!((b.rest - (k - 0.3)).abs() < 1e-5, "{} vs {k}", b.rest);
        let (mut whole, x, k) = folded();
        let rule = Creep {
            set_whole: true,
            ..RULE
        };
        whole.creep(&x, &still, &[], &rule, 1.0);
        assert!((whole.rest - k).abs() < 1e-5, "{} vs {k}", whole.rest);
        // Unbending is the same rule for both: flat again, the rest value creeps down
        // to the yield.
        whole.creep(&flat(), &still, &[], &rule, 1.0);
        assert!((whole.rest - 0.3).abs() < 1e-5, "{}", whole.rest);
    }

    #[test]
    fn the_gate_stops_creep_while_the_element_deforms_not_while_it_is_carried() {
        let rule = Creep {
            gate: Some(0.02),
            ..RULE
        };
        // Carried: every particle at 1 m/s, the same velocity.
        let (mut b, x, k) = folded();
        b.creep(&x, &[[1.0, 0.0, 0.0]; 4], &[], &rule, 1.0);
        assert!((b.rest - (k - 0.3)).abs() < 1e-5, "{}", b.rest);
        // Deforming: one wing moves 5 cm/s against the rest.
        let (mut b, x, _) = folded();
        let mut vel = [[0.0; 3]; 4];
        vel[3] = [0.0, -0.05, 0.0];
        b.creep(&x, &vel, &[], &rule, 1.0);
        assert_eq!(b.rest, 0.0);
        // Without the gate the same element creeps.
        let (mut b, x, _) = folded();
        b.creep(&x, &vel, &[], &RULE, 1.0);
        assert!(b.rest > 0.0);
        // Still but with one particle asleep (its zero velocity says nothing about the
        // cloth under it): the gate stops the creep; an awake one does not.
        let (mut b, x, _) = folded();
        b.creep(&x, &[[0.0; 3]; 4], &[false, false, true, false], &rule, 1.0);
        assert_eq!(b.rest, 0.0);
        b.creep(&x, &[[0.0; 3]; 4], &[false; 4], &rule, 1.0);
        assert!(b.rest > 0.0);
        // Without the gate sleeping does not matter (the defaults are unchanged).
        let (mut b, x, _) = folded();
        b.creep(&x, &[[0.0; 3]; 4], &[true; 4], &RULE, 1.0);
        assert!(b.rest > 0.0);
    }
}
