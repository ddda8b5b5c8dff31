//! Constraints grouped into particle blocks, so that a large cloth is swept in a few
//! parallel passes instead of one pass per colour.
//!
//! A block holds the constraints whose lowest particle index falls in one range of
//! `block_particles` indices, coloured on their own and stored with indices relative to
//! the block's span (the lowest to the highest particle its constraints touch). Blocks
//! whose spans overlap get different block colours; a sweep runs the block colours in
//! order and, within one, every block Gauss-Seidel colour by colour. Blocks of one colour
//! touch disjoint index ranges, so running them at the same time (rayon, on disjoint
//! sub-slices of the positions) gives the serial sweep bit for bit, at any thread count.
//! A grid mesh numbered row by row makes each block a strip of rows and needs two block
//! colours: one sweep costs two synchronisations instead of one per constraint colour.

use super::{Colored, Constraint};
use crate::math::V3;

/// A constraint that can be renumbered for a block's local slice of the positions.
pub(crate) trait Local: Constraint + Sized {
    /// The same constraint with every particle index lowered by `base`.
    fn rebased(&self, base: u32) -> Self;
}

/// One block: its constraints, coloured, with indices relative to `lo`; they touch
/// particles `lo..hi` only.
#[derive(Debug, Clone)]
pub(crate) struct Block<C: Constraint> {
    pub lo: usize,
    pub hi: usize,
    pub c: Colored<C>,
}

/// Blocks sorted by block colour, then by `lo`.
#[derive(Debug, Clone)]
pub(crate) struct Blocked<C: Constraint> {
    pub blocks: Vec<Block<C>>,
    /// Block colour `k` is `blocks[ranges[k].0 .. ranges[k].1]`; their spans are disjoint.
    pub ranges: Vec<(usize, usize)>,
}

impl<C: Local> Blocked<C> {
    /// Splits `items` into blocks of `block_particles` particle indices (by their lowest
    /// particle) and colours the blocks greedily by span overlap, in block order
    /// (deterministic). A mesh of at most `block_particles` particles is one block, swept
    /// exactly as one [`Colored`].
    pub fn new(items: Vec<C>, particle_count: usize, block_particles: usize) -> Self {
        let size = block_particles.max(1);
        let nblocks = particle_count.div_ceil(size).max(1);
        let mut groups: Vec<Vec<C>> = (0..nblocks).map(|_| Vec::new()).collect();
        for c in items {
            let min = c.particles().iter().copied().min().unwrap_or(0) as usize;
            groups[(min / size).min(nblocks - 1)].push(c);
        }
        let mut blocks: Vec<(usize, Block<C>)> = Vec::new();
        // Spans already given each block colour, for the greedy overlap test.
        let mut spans: Vec<Vec<(usize, usize)>> = Vec::new();
        for g in groups.into_iter().filter(|g| !g.is_empty()) {
            let lo = g.iter().flat_map(|c| c.particles()).copied().min();
            let hi = g.iter().flat_map(|c| c.particles()).copied().max();
            let (lo, hi) = (lo.unwrap_or(0) as usize, hi.unwrap_or(0) as usize + 1);
            let k = spans
                .iter()
                .position(|s| s.iter().all(|&(l, h)| h <= lo || hi <= l))
                .unwrap_or(spans.len());
            if k == spans.len() {
                spans.push(Vec::new());
            }
            spans[k].push((lo, hi));
            let local: Vec<C> = g.iter().map(|c| c.rebased(lo as u32)).collect();
            let c = Colored::new(local, hi - lo);
            blocks.push((k, Block { lo, hi, c }));
        }
        blocks.sort_by_key(|(k, b)| (*k, b.lo)); // stable
        let mut ranges = Vec::with_capacity(spans.len());
        let mut s = 0;
        for k in 0..spans.len() {
            let e = s + blocks[s..].iter().take_while(|(bk, _)| *bk == k).count();
            ranges.push((s, e));
            s = e;
        }
        Self {
            blocks: blocks.into_iter().map(|(_, b)| b).collect(),
            ranges,
        }
    }
}

impl<C: Constraint> Blocked<C> {
    /// True if some block colour has more than one block.
    pub fn has_parallel_work(&self) -> bool {
        self.ranges.iter().any(|&(s, e)| e - s > 1)
    }

    /// Most constraint colours in one block.
    pub fn max_colors(&self) -> usize {
        self.blocks
            .iter()
            .map(|b| b.c.ranges.len())
            .max()
            .unwrap_or(0)
    }

    /// One Gauss-Seidel sweep: block colours in order, the blocks of one colour at the
    /// same time with the `parallel` feature (on more than one rayon thread).
    /// With `reset`, each block resets its multipliers first (the first iteration of a
    /// substep), on the thread that sweeps it.
    #[inline]
    pub fn project(&mut self, x: &mut [V3], w: &[f32], alpha_scale: f32, reset: bool) {
        for &(s, e) in &self.ranges {
            sweep_blocks(&mut self.blocks[s..e], x, w, alpha_scale, reset);
        }
    }
}

impl Blocked<super::bend::Bend> {
    /// Plastic creep of every bending constraint (see [`super::bend::Bend::creep`]).
    /// Each constraint only changes itself, so with `par` (and the `parallel` feature)
    /// the blocks run on the rayon pool, with the same result.
    pub fn creep(
        &mut self,
        x: &[V3],
        vel: &[V3],
        asleep: &[bool],
        rule: &super::bend::Creep,
        fraction: f32,
        par: bool,
    ) {
        let creep = |b: &mut Block<super::bend::Bend>| {
            let x = &x[b.lo..b.hi];
            let vel = &vel[b.lo..b.hi];
            let asleep = if asleep.is_empty() {
                asleep
            } else {
                &asleep[b.lo..b.hi]
            };
            for c in &mut b.c.items {
                c.creep(x, vel, asleep, rule, fraction);
            }
        };
        #[cfg(feature = "parallel")]
        if par && rayon::current_num_threads() > 1 {
            use rayon::prelude::*;
            self.blocks.par_iter_mut().for_each(creep);
            return;
        }
        let _ = par;
        self.blocks.iter_mut().for_each(creep);
    }
}

impl Blocked<super::stretch::Distance> {
    /// `(block, item)` of every edge with a line (the ones [`Blocked::fold_min`] updates).
    pub fn fold_list(&self) -> Vec<(u32, u32)> {
        let mut list = Vec::new();
        for (k, b) in self.blocks.iter().enumerate() {
            for (i, c) in b.c.items.iter().enumerate() {
                if c.has_line() {
                    list.push((k as u32, i as u32));
                }
            }
        }
        list
    }

    /// Updates the fold-dependent minimum length of the edges of `list` (from
    /// [`Blocked::fold_list`]) from the global positions `x`, with compression set `set` (see
    /// [`super::stretch::Distance::fold_min`]).
    pub fn fold_min(&mut self, list: &[(u32, u32)], x: &[V3], floor: f32, set: f32) {
        for &(k, i) in list {
            let b = &mut self.blocks[k as usize];
            b.c.items[i as usize].fold_min(x, b.lo, floor, set);
        }
    }

    /// Up to `sweeps` strain-limiting sweeps (see [`super::stretch::Distance::limit`]),
    /// block by block in sweep order, stopping after the first sweep that moves nothing.
    /// Returns the sweeps run.
    pub fn limit(&self, x: &mut [V3], prev: &mut [V3], w: &[f32], limit: f32, sweeps: u32) -> u32 {
        let scale2 = (1.0 + limit) * (1.0 + limit);
        for k in 0..sweeps {
            let mut moved = false;
            for b in &self.blocks {
                let (x, prev, w) = (&mut x[b.lo..b.hi], &mut prev[b.lo..b.hi], &w[b.lo..b.hi]);
                for c in &b.c.items {
                    moved |= c.limit(x, prev, w, limit, scale2);
                }
            }
            if !moved {
                return k + 1;
            }
        }
        sweeps
    }
}

/// Sweeps the blocks of one block colour (disjoint spans, sorted by `lo`).
#[inline]
fn sweep_blocks<C: Constraint>(
    blocks: &mut [Block<C>],
    x: &mut [V3],
    w: &[f32],
    alpha: f32,
    reset: bool,
) {
    #[cfg(feature = "parallel")]
    if blocks.len() > 1 && rayon::current_num_threads() > 1 {
        sweep_parallel(blocks, x, 0, w, alpha, reset);
        return;
    }
    for b in blocks {
        b.sweep(&mut x[b.lo..b.hi], w, alpha, reset);
    }
}

impl<C: Constraint> Block<C> {
    /// Sweeps this block; `x` is the block's span, `w` the full inverse masses.
    #[inline]
    fn sweep(&mut self, x: &mut [V3], w: &[f32], alpha: f32, reset: bool) {
        if reset {
            self.c.reset();
        }
        self.c.project(x, &w[self.lo..self.hi], alpha);
    }
}

/// Splits the blocks and `x` (which starts at particle `base`) in halves and sweeps the
/// halves with `rayon::join`: spans are disjoint, so the halves never touch one particle.
#[cfg(feature = "parallel")]
fn sweep_parallel<C: Constraint>(
    blocks: &mut [Block<C>],
    x: &mut [V3],
    base: usize,
    w: &[f32],
    alpha: f32,
    reset: bool,
) {
    if let [b] = blocks {
        let (lo, hi) = (b.lo - base, b.hi - base);
        b.sweep(&mut x[lo..hi], w, alpha, reset);
        return;
    }
    let (left, right) = blocks.split_at_mut(blocks.len() / 2);
    let cut = right[0].lo;
    let (xl, xr) = x.split_at_mut(cut - base);
    rayon::join(
        || sweep_parallel(left, xl, base, w, alpha, reset),
        || sweep_parallel(right, xr, cut, w, alpha, reset),
    );
}

#[cfg(test)]
mod tests {
    use super::super::stretch::Distance;
    use super::*;

    fn edges(n: usize) -> (crate::ClothMesh, Vec<Distance>) {
        let mesh = crate::ClothMesh::grid(crate::GridSpec {
            rows: n as u32,
            cols: n as u32,
            width_m: 0.5,
            height_m: 0.5,
            mass_per_area_kg_m2: 0.4,
        })
        .expect("grid");
        let items = mesh
            .edges()
            .iter()
            .map(|e| Distance::new(e[0], e[1], 0.1, 0.1, 0.0))
            .collect();
        (mesh, items)
    }

    #[test]
    fn block_colours_have_disjoint_spans() {
        let (mesh, items) = edges(32);
        let n = items.len();
        let b = Blocked::new(items, mesh.particle_count(), 128);
        assert_eq!(b.blocks.len(), 8);
        assert_eq!(
            b.ranges.len(),
            2,
            "a row-major grid needs two block colours"
        );
        let total: usize = b.blocks.iter().map(|b| b.c.items.len()).sum();
        assert_eq!(total, n);
        for &(s, e) in &b.ranges {
            for pair in b.blocks[s..e].windows(2) {
                assert!(pair[0].hi <= pair[1].lo, "{:?}", (pair[0].hi, pair[1].lo));
            }
        }
        for blk in &b.blocks {
            for c in &blk.c.items {
                assert!(
                    c.particles()
                        .iter()
                        .all(|&p| (p as usize) < blk.hi - blk.lo)
                );
            }
        }
    }

    #[test]
    fn small_mesh_is_one_block() {
        let (mesh, items) = edges(20);
        let b = Blocked::new(items, mesh.particle_count(), 512);
        assert_eq!((b.blocks.len(), b.ranges.len()), (1, 1));
        assert_eq!(b.blocks[0].lo, 0);
    }
}
