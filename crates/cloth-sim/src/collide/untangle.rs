//! Global intersection analysis for untangling (after Baraff, Witkin and Kass 2003,
//! "Untangling cloth").
//!
//! Where the cloth passes through itself, the intersection curve crosses the mesh edges
//! that pierce triangles. Cutting those edges out of the mesh graph splits off the part
//! the curve encloses (a corner poked through a layer, a pleat pushed through a fold);
//! every part but the largest is taken as the part that went through. Each such part
//! remembers the particles of the triangles it pierced (the layer it went through). Self-contacts between the part and that layer then get their side
//! memory reversed at gathering time, so instead of holding the tangle they push the part
//! back through; contacts with any other layer keep the side they are found on.

use crate::diagnostics::CrossingCounter;
use crate::math::V3;
use crate::mesh::ClothMesh;

/// Largest part of a piece of cloth (fraction of its particles) taken as having gone
/// through: a corner or a pleat, not half the cloth.
const MAX_THROUGH_FRACTION: f32 = 0.1;

/// No region / no layer.
const NONE: u32 = u32::MAX;

/// Result of the last analysis: per particle its region and the region (if any) whose
/// pierced layer it is part of.
#[derive(Debug, Default)]
pub(crate) struct Untangle {
    counter: CrossingCounter,
    /// Crossing edges (by mesh edge index) and the triangle each pierces.
    crossings: Vec<(u32, u32)>,
    cut: Vec<bool>,
    /// Connected component of each particle with the crossing edges cut.
    region: Vec<u32>,
    /// Per region: it is the largest of its piece of cloth (the mesh's connected
    /// component with nothing cut), so it did not go through.
    main: Vec<bool>,
    /// Connected component of each particle with nothing cut.
    piece: Vec<u32>,
    /// Per particle: a region that went through the layer this particle is in.
    layer_of: Vec<u32>,
    queue: Vec<u32>,
    /// Some region went through: the gathering must consult [`Untangle::reverses`].
    pub tangled: bool,
    /// Crossings found by the last analysis.
    pub crossing_count: u32,
    /// Frames since the last analysis.
    pub frames_since: u32,
}

impl Untangle {
    /// Analyses the state `x` of `mesh`; returns true if some part of the cloth went
    /// through another (then [`Untangle::reverses`] says which contacts to reverse).
    pub fn analyse(&mut self, mesh: &ClothMesh, x: &[V3]) -> bool {
        let n = mesh.particle_count();
        let edges = mesh.edges();
        self.frames_since = 0;
        self.crossings.clear();
        let crossings = &mut self.crossings;
        self.counter
            .for_each(mesh, x, |ei, _, ti| crossings.push((ei as u32, ti)));
        self.crossing_count = self.crossings.len() as u32;
        self.tangled = false;
        if self.crossings.is_empty() {
            return false;
        }
        self.cut.clear();
        self.cut.resize(edges.len(), false);
        for &(e, _) in &self.crossings {
            self.cut[e as usize] = true;
        }
        // Pieces, then regions: components by depth-first search over all mesh edges,
        // then over the uncut ones.
        let piece_sizes = components(mesh, &mut self.piece, &mut self.queue, |_| false);
        let pieces = piece_sizes.len();
        let cut = &self.cut;
        let sizes = components(mesh, &mut self.region, &mut self.queue, |k| cut[k]);
        if sizes.len() <= pieces {
            return false;
        }
        // The largest region of each piece (lowest index on ties) stayed where it was.
        let mut best: Vec<u32> = vec![NONE; pieces];
        let mut region_piece = vec![NONE; sizes.len()];
        for p in 0..n {
            region_piece[self.region[p] as usize] = self.piece[p];
        }
        for (r, &size) in sizes.iter().enumerate() {
            let b = &mut best[region_piece[r] as usize];
            if *b == NONE || size > sizes[*b as usize] {
                *b = r as u32;
            }
        }
        self.main.clear();
        self.main.resize(sizes.len(), false);
        for b in best {
            self.main[b as usize] = true;
        }
        // A large region is more likely a piece the intersection curve cuts in two
        // (a sheet across a fold) than a part that went through: pushing it back would
        // drag much of the cloth through itself. Leave it as it is.
        let mut any = false;
        for (r, &size) in sizes.iter().enumerate() {
            let piece = piece_sizes[region_piece[r] as usize];
            if size as f32 > MAX_THROUGH_FRACTION * piece as f32 {
                self.main[r] = true;
            }
            any |= !self.main[r];
        }
        if !any {
            return false;
        }
        // The layer each enclosed region went through: the vertices of the triangles
        // its boundary edges pierce. Growing it by two rings of neighbours also
        // reversed contacts with layers the region never went through (under it in a
        // stack) and made the drop worse (docs/physics.md).
        self.layer_of.clear();
        self.layer_of.resize(n, NONE);
        let tris = mesh.triangles();
        for &(e, t) in &self.crossings {
            let e = edges[e as usize];
            for r in e.map(|p| self.region[p as usize]) {
                if self.main[r as usize] {
                    continue;
                }
                for v in tris[t as usize] {
                    let v = v as usize;
                    if self.region[v] != r && self.layer_of[v] == NONE {
                        self.layer_of[v] = r;
                    }
                }
            }
        }
        self.tangled = true;
        true
    }

    /// True if the pair of `a` (a particle or an edge's ends) and `b` (a triangle's or an
    /// edge's vertices) must end on the side opposite to the one they are on now: one of
    /// them is in a region that went through, and the other in the layer it went
    /// through. A triangle or edge counts as in a region when most of its vertices are
    /// (an edge: either end), and as in a layer when any vertex is.
    pub fn reverses(&self, a: &[u32], b: &[u32]) -> bool {
        if !self.tangled {
            return false;
        }
        let through = |s: &[u32]| {
            let mut best = NONE;
            let mut count = 0;
            for &p in s {
                let r = self.region[p as usize];
                if !self.main[r as usize] {
                    let c = s.iter().filter(|&&q| self.region[q as usize] == r).count();
                    if 2 * c >= s.len() && c > count {
                        best = r;
                        count = c;
                    }
                }
            }
            best
        };
        let in_layer = |s: &[u32], r: u32| {
            s.iter().any(|&p| self.layer_of[p as usize] == r)
                && s.iter().all(|&p| self.region[p as usize] != r)
        };
        let ra = through(a);
        if ra != NONE && in_layer(b, ra) {
            return true;
        }
        let rb = through(b);
        rb != NONE && in_layer(a, rb)
    }
}

/// Labels every particle with its connected component over the mesh edges that are not
/// `cut` (by edge index); returns the component sizes. Components are numbered in order
/// of their lowest particle, so the labels are deterministic.
fn components(
    mesh: &ClothMesh,
    label: &mut Vec<u32>,
    stack: &mut Vec<u32>,
    cut: impl Fn(usize) -> bool,
) -> Vec<u32> {
    let n = mesh.particle_count();
    let edges = mesh.edges();
    label.clear();
    label.resize(n, NONE);
    let mut sizes = Vec::new();
    for s in 0..n {
        if label[s] != NONE {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        stack.clear();
        stack.push(s as u32);
        label[s] = id;
        while let Some(p) = stack.pop() {
            size += 1;
            for &q in mesh.neighbours(p) {
                if label[q as usize] != NONE {
                    continue;
                }
                let e = if p < q { [p, q] } else { [q, p] };
                let k = edges
                    .binary_search(&e)
                    .expect("neighbours share a mesh edge");
                if cut(k) {
                    continue;
                }
                label[q as usize] = id;
                stack.push(q);
            }
        }
        sizes.push(size);
    }
    sizes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::GridSpec;

    #[test]
    fn a_corner_pushed_through_a_layer_is_the_region_that_went_through() {
        // Two 10x10 sheets (one mesh, 5 cm spacing): the second 3 mm above the first,
        // with one of its particles pushed 1 cm below the first.
        let spec = GridSpec {
            rows: 10,
            cols: 10,
            width_m: 0.45,
            height_m: 0.45,
            mass_per_area_kg_m2: 0.2,
        };
        let sheet = ClothMesh::grid(spec).expect("valid grid");
        let k = sheet.particle_count();
        let mut x: Vec<V3> = sheet.positions().to_vec();
        let mut tris = sheet.triangles().to_vec();
        for p in sheet.positions() {
            x.push([p[0] + 0.013, p[1] + 0.017, p[2] + 0.003]);
        }
        for t in sheet.triangles() {
            tris.push(t.map(|v| v + k as u32));
        }
        let corner = (k + 22) as u32;
        x[corner as usize][2] = -0.01;
        let masses = vec![0.01; 2 * k];
        let mesh = ClothMesh::new(x.clone(), tris, masses).expect("valid mesh");
        let mut u = Untangle::default();
        assert!(u.analyse(&mesh, &x));
        assert!(u.crossing_count > 0);
        let r = u.region[corner as usize];
        assert!(!u.main[r as usize]);
        assert_eq!(
            (0..2 * k).filter(|&i| u.region[i] == r).count(),
            1,
            "only the pushed particle went through"
        );
        // Its contact with the triangle of the lower sheet under it is reversed, not
        // one with a far triangle.
        let under = mesh
            .triangles()
            .iter()
            .position(|t| t.contains(&22) && t.iter().all(|&v| (v as usize) < k))
            .expect("a lower triangle at the corner");
        let t = mesh.triangles()[under];
        assert!(u.reverses(&[corner], &t));
        let far = mesh.triangles()[sheet.triangles().len() - 1];
        assert!(!u.reverses(&[corner], &far));
    }
}
