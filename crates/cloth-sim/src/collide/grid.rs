//! Dense uniform grid over the cloth's bounding box, rebuilt by counting sort (stable,
//! so queries visit particles in index order and results are deterministic).

use crate::math::V3;

/// Upper bound on cells, relative to the particle count, so a blown-up cloth cannot make
/// the grid huge: the cell size grows instead.
const CELLS_PER_PARTICLE: usize = 8;

#[derive(Debug, Default, Clone)]
pub(crate) struct Grid {
    pub cell: f32,
    inv_cell: f32,
    origin: V3,
    dims: [usize; 3],
    start: Vec<u32>,
    items: Vec<u32>,
    cell_of: Vec<u32>,
}

impl Grid {
    pub fn with_capacity(n: usize) -> Self {
        Self {
            start: Vec::with_capacity(n * CELLS_PER_PARTICLE + 2),
            items: Vec::with_capacity(n),
            cell_of: Vec::with_capacity(n),
            ..Self::default()
        }
    }

    /// Rebuilds over `x` with cells of at least `cell` metres. Returns false (and leaves
    /// the grid empty) if a position is not finite.
    pub fn build(&mut self, x: &[V3], cell: f32) -> bool {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in x {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        self.items.clear();
        self.cell_of.clear();
        self.start.clear();
        self.dims = [0; 3];
        if x.is_empty()
            || !(lo.iter().chain(hi.iter()).all(|c| c.is_finite()))
            || cell.is_nan()
            || cell <= 0.0
        {
            return false;
        }
        let max_cells = x.len() * CELLS_PER_PARTICLE + 1;
        let mut cell = cell;
        let dims = loop {
            let d = [
                ((hi[0] - lo[0]) / cell) as usize + 1,
                ((hi[1] - lo[1]) / cell) as usize + 1,
                ((hi[2] - lo[2]) / cell) as usize + 1,
            ];
            if d[0].saturating_mul(d[1]).saturating_mul(d[2]) <= max_cells {
                break d;
            }
            cell *= 2.0;
        };
        self.cell = cell;
        self.inv_cell = 1.0 / cell;
        self.origin = lo;
        self.dims = dims;
        let ncell = dims[0] * dims[1] * dims[2];
        self.start.resize(ncell + 1, 0);
        for p in x {
            let c = self.cell_index(self.coords(*p));
            self.cell_of.push(c as u32);
            self.start[c + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        self.items.resize(x.len(), 0);
        // Stable placement: walk particles in order, filling each cell from its start.
        // `start[c]` is used as the fill cursor and restored afterwards.
        for (i, &c) in self.cell_of.iter().enumerate() {
            let slot = &mut self.start[c as usize];
            self.items[*slot as usize] = i as u32;
            *slot += 1;
        }
        for c in (1..=ncell).rev() {
            self.start[c] = self.start[c - 1];
        }
        self.start[0] = 0;
        true
    }

    #[inline]
    fn coords(&self, p: V3) -> [usize; 3] {
        let axis = |k: usize| {
            let f = (p[k] - self.origin[k]) * self.inv_cell;
            (f.max(0.0) as usize).min(self.dims[k] - 1)
        };
        [axis(0), axis(1), axis(2)]
    }

    #[inline]
    fn cell_index(&self, c: [usize; 3]) -> usize {
        c[0] + self.dims[0] * (c[1] + self.dims[1] * c[2])
    }

    /// Calls `f(particle)` for every particle in the cells overlapping the box `lo..hi`.
    #[inline]
    pub fn for_each_in_box(&self, lo: V3, hi: V3, mut f: impl FnMut(u32)) {
        if self.dims[0] == 0 {
            return;
        }
        let a = self.coords(lo);
        let b = self.coords(hi);
        for cz in a[2]..=b[2] {
            for cy in a[1]..=b[1] {
                let row = self.dims[0] * (cy + self.dims[1] * cz);
                let s = self.start[row + a[0]] as usize;
                let e = self.start[row + b[0] + 1] as usize;
                for &p in &self.items[s..e] {
                    f(p);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_particles_in_box() {
        let x: Vec<V3> = (0..50)
            .map(|i| [i as f32 * 0.01, (i % 7) as f32 * 0.01, 0.0])
            .collect();
        let mut g = Grid::with_capacity(x.len());
        assert!(g.build(&x, 0.02));
        let mut found = Vec::new();
        g.for_each_in_box([0.095, -0.01, -0.01], [0.205, 0.1, 0.01], |p| found.push(p));
        for (i, p) in x.iter().enumerate() {
            let inside = p[0] >= 0.095 && p[0] <= 0.205;
            if inside {
                assert!(found.contains(&(i as u32)), "missing {i}");
            }
        }
        assert!(!g.build(&[[f32::NAN, 0.0, 0.0]], 0.02));
    }
}
