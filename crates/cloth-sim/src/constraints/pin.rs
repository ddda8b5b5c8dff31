//! Single-particle constraints: compliant pins to a fixed target and tethers
//! (long-range attachments) to kinematic particles.

use super::Constraint;
use crate::math::{V3, axpy, norm, sub};

/// A particle pinned to a world target (XPBD, compliance in m/N), or a tether keeping it
/// within `max_len` of an anchor particle that never moves (`anchor` is read from `x`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Attach {
    p: [u32; 1],
    anchor: Anchor,
    max_len: f32,
    compliance: f32,
}

#[derive(Debug, Clone, Copy)]
enum Anchor {
    Point(V3),
    Particle(u32),
}

impl Attach {
    pub fn pin(p: u32, target: V3, compliance: f32) -> Self {
        Self {
            p: [p],
            anchor: Anchor::Point(target),
            max_len: 0.0,
            compliance,
        }
    }
    pub fn tether(p: u32, anchor: u32, max_len: f32) -> Self {
        Self {
            p: [p],
            anchor: Anchor::Particle(anchor),
            max_len,
            compliance: 0.0,
        }
    }
}

impl Constraint for Attach {
    type Delta = V3;

    fn particles(&self) -> &[u32] {
        &self.p
    }

    #[inline]
    fn solve(&self, lambda: &mut f32, x: &[V3], w: &[f32], alpha_scale: f32) -> Option<V3> {
        let i = self.p[0] as usize;
        let target = match self.anchor {
            Anchor::Point(t) => t,
            Anchor::Particle(a) => x[a as usize],
        };
        let d = sub(x[i], target);
        let l = norm(d);
        let c = l - self.max_len;
        if c <= 0.0 || w[i] == 0.0 {
            return None;
        }
        let at = self.compliance * alpha_scale;
        let dl = (-c - at * *lambda) / (w[i] + at);
        *lambda += dl;
        let mut out = [0.0; 3];
        axpy(&mut out, w[i] * dl / l, d);
        Some(out)
    }

    #[inline]
    fn apply(&self, d: &V3, x: &mut [V3]) {
        axpy(&mut x[self.p[0] as usize], 1.0, *d);
    }
}
