//! XPBD constraints, stored flat and grouped into colours of particle-disjoint batches.

pub(crate) mod bend;
pub(crate) mod blocked;
pub(crate) mod pin;
pub(crate) mod stretch;

use crate::math::V3;

/// An XPBD constraint over a fixed set of particles. `solve` only reads, so constraints of
/// one colour can be solved in any order or in parallel and then applied.
pub(crate) trait Constraint: Send + Sync {
    /// Position corrections, one per particle of the constraint.
    type Delta: Send + Copy + Default + std::fmt::Debug;
    /// Particles touched by the constraint (for colouring).
    fn particles(&self) -> &[u32];
    /// Computes the correction and updates the multiplier, or `None` if the constraint is
    /// satisfied (or cannot move), which spares writing zeros back. `alpha_scale` is
    /// `1 / h²`.
    fn solve(&self, lambda: &mut f32, x: &[V3], w: &[f32], alpha_scale: f32)
    -> Option<Self::Delta>;
    /// Adds the correction to the positions.
    fn apply(&self, d: &Self::Delta, x: &mut [V3]);
}

/// Constraints sorted by colour: no two constraints of one colour share a particle.
#[derive(Debug, Clone)]
pub(crate) struct Colored<C: Constraint> {
    pub items: Vec<C>,
    pub lambda: Vec<f32>,
    /// Colour `k` is `items[ranges[k].0 .. ranges[k].1]`.
    pub ranges: Vec<(usize, usize)>,
    pub scratch: Vec<Option<C::Delta>>,
}

impl<C: Constraint> Colored<C> {
    /// Greedy colouring in input order (deterministic).
    pub fn new(items: Vec<C>, particle_count: usize) -> Self {
        // used[p] = bitmask of colours already touching particle p, in 64-colour words.
        let mut used: Vec<Vec<u64>> = vec![Vec::new(); particle_count];
        let mut color_of = Vec::with_capacity(items.len());
        let mut ncolors = 0usize;
        for c in &items {
            let mut k = 0usize;
            loop {
                let (word, bit) = (k / 64, k % 64);
                let taken = c.particles().iter().any(|&p| {
                    used[p as usize]
                        .get(word)
                        .is_some_and(|m| m & (1 << bit) != 0)
                });
                if !taken {
                    break;
                }
                k += 1;
            }
            for &p in c.particles() {
                let u = &mut used[p as usize];
                if u.len() <= k / 64 {
                    u.resize(k / 64 + 1, 0);
                }
                u[k / 64] |= 1 << (k % 64);
            }
            color_of.push(k);
            ncolors = ncolors.max(k + 1);
        }
        let mut order: Vec<usize> = (0..items.len()).collect();
        order.sort_by_key(|&i| color_of[i]); // stable: input order within a colour
        let mut ranges = Vec::with_capacity(ncolors);
        let mut s = 0;
        for k in 0..ncolors {
            let e = s + order[s..].iter().take_while(|&&i| color_of[i] == k).count();
            ranges.push((s, e));
            s = e;
        }
        let mut slots: Vec<Option<C>> = items.into_iter().map(Some).collect();
        let items: Vec<C> = order
            .iter()
            .map(|&i| slots[i].take().expect("each index appears once"))
            .collect();
        let widest = ranges.iter().map(|r| r.1 - r.0).max().unwrap_or(0);
        Self {
            lambda: vec![0.0; items.len()],
            items,
            ranges,
            scratch: Vec::with_capacity(widest),
        }
    }

    #[cfg(test)]
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// Resets the multipliers (start of a substep).
    pub fn reset(&mut self) {
        self.lambda.iter_mut().for_each(|l| *l = 0.0);
    }

    /// One Gauss-Seidel sweep, colour by colour, on this thread.
    pub fn project(&mut self, x: &mut [V3], w: &[f32], alpha_scale: f32) {
        for &(s, e) in &self.ranges {
            sweep_color(&self.items[s..e], &mut self.lambda[s..e], x, w, alpha_scale);
        }
    }

    /// One Gauss-Seidel sweep, colour by colour; with the `parallel` feature, colours of
    /// at least `parallel_min` constraints are solved with rayon (same result).
    pub fn project_wide(&mut self, x: &mut [V3], w: &[f32], alpha_scale: f32, parallel_min: usize) {
        for &(s, e) in &self.ranges {
            project_color(
                &self.items[s..e],
                &mut self.lambda[s..e],
                x,
                w,
                alpha_scale,
                parallel_min,
                &mut self.scratch,
            );
        }
    }
}

/// Solves and applies the constraints of one colour in order. Kept apart from the rayon
/// path so that the hot serial loop is compiled (and inlined) the same with or without
/// the `parallel` feature.
#[inline]
fn sweep_color<C: Constraint>(
    items: &[C],
    lambda: &mut [f32],
    x: &mut [V3],
    w: &[f32],
    alpha_scale: f32,
) {
    for (c, l) in items.iter().zip(lambda.iter_mut()) {
        if let Some(d) = c.solve(l, x, w, alpha_scale) {
            c.apply(&d, x);
        }
    }
}

/// Constraints in a colour share no particles, so solving them all from the same
/// positions and then applying matches a serial in-place sweep bit for bit.
fn project_color<C: Constraint>(
    items: &[C],
    lambda: &mut [f32],
    x: &mut [V3],
    w: &[f32],
    alpha_scale: f32,
    parallel_min: usize,
    scratch: &mut Vec<Option<C::Delta>>,
) {
    #[cfg(feature = "parallel")]
    if items.len() >= parallel_min && rayon::current_num_threads() > 1 {
        use rayon::prelude::*;
        let x_read: &[V3] = x;
        items
            .par_iter()
            .zip(lambda.par_iter_mut())
            .map(|(c, l)| c.solve(l, x_read, w, alpha_scale))
            .collect_into_vec(scratch);
        for (c, d) in items.iter().zip(scratch.iter()) {
            if let Some(d) = d {
                c.apply(d, x);
            }
        }
        return;
    }
    let _ = (parallel_min, scratch);
    sweep_color(items, lambda, x, w, alpha_scale);
}

#[cfg(test)]
mod tests {
    use super::stretch::Distance;
    use super::*;

    #[test]
    fn colours_are_particle_disjoint() {
        let mesh = crate::ClothMesh::napkin();
        let items: Vec<Distance> = mesh
            .edges()
            .iter()
            .map(|e| Distance::new(e[0], e[1], 0.1, 0.1, 0.0))
            .collect();
        let n = items.len();
        let col = Colored::new(items, mesh.particle_count());
        assert_eq!(col.len(), n);
        assert!(col.ranges.len() <= 12, "{} colours", col.ranges.len());
        for &(s, e) in &col.ranges {
            let mut seen = vec![false; mesh.particle_count()];
            for c in &col.items[s..e] {
                for &p in c.particles() {
                    assert!(!seen[p as usize]);
                    seen[p as usize] = true;
                }
            }
        }
    }
}
