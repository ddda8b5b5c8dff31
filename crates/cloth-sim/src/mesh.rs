//! Cloth meshes: particles, triangles, masses, topology and grasp points.

use crate::error::{Result, SimError, check};
use crate::math::{V3, cross, norm, sub};

/// Size and resolution of a rectangular cloth grid.
///
/// Particle `p = r * cols + c` sits at `x = c * width_m / (cols - 1) - width_m / 2`,
/// `y = r * height_m / (rows - 1) - height_m / 2`, `z = 0` (local frame, centred).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GridSpec {
    /// Particle rows (along y), at least 2.
    pub rows: u32,
    /// Particle columns (along x), at least 2.
    pub cols: u32,
    /// Extent along x in metres.
    pub width_m: f32,
    /// Extent along y in metres.
    pub height_m: f32,
    /// Areal density in kg/m².
    pub mass_per_area_kg_m2: f32,
}

/// A named cloth location that a controller can hold: one particle, or a pair when a
/// midpoint falls between two particles.
#[derive(Debug, Clone, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct GraspPoint {
    /// `c0`..`c3` for corners, `m01`, `m12`, `m23`, `m30` for edge midpoints.
    pub name: String,
    /// Particle indices that make up the point.
    pub particles: Vec<u32>,
}

/// Names of the default grasp points of a grid, so the solver reports holders when used
/// alone. The registry is `dataset::GRASP_POINT_NAMES` / `dataset::grid_grasp_points`;
/// the clothtool pipeline replaces these with it (`set_grasp_points`), and a root test
/// checks the two agree.
const GRASP_POINT_NAMES: [&str; 8] = ["c0", "c1", "c2", "c3", "m01", "m12", "m23", "m30"];

/// A validated triangle mesh with per-particle masses and the topology the solver needs.
///
/// Rest positions are in the cloth's local frame; a [`crate::Scene`] places the cloth in
/// the world (z up, table top at z = 0).
#[derive(Debug, Clone, PartialEq)]
pub struct ClothMesh {
    positions: Vec<V3>,
    triangles: Vec<[u32; 3]>,
    masses: Vec<f32>,
    grid: Option<GridSpec>,
    grasp_points: Vec<GraspPoint>,
    edges: Vec<[u32; 2]>,
    /// Per edge: the vertices opposite to it in its one or two triangles (`u32::MAX` if none).
    edge_opposite: Vec<[u32; 2]>,
    neighbour_start: Vec<u32>,
    neighbours: Vec<u32>,
    /// Per particle, a row of bits, one per particle: set for its neighbours and itself
    /// (empty above [`NEIGHBOUR_BITS_MAX`] particles). The self-contact gathering asks
    /// [`ClothMesh::are_neighbours`] a few million times a second; a bit is one load
    /// where the binary search was a few dependent branches.
    neighbour_bits: Vec<u64>,
}

/// Particles up to which [`ClothMesh`] keeps its neighbour bits (n² bits: 128 KiB here).
const NEIGHBOUR_BITS_MAX: usize = 1024;

impl ClothMesh {
    /// Builds a mesh from rest positions (m), triangles and per-particle masses (kg).
    ///
    /// A mass of 0 makes the particle kinematic (it never moves unless grasped).
    ///
    /// # Errors
    /// [`SimError::DegenerateTriangle`] for a triangle with repeated or out-of-range indices
    /// or zero area; [`SimError::InvalidParam`] for a non-finite position, a negative or
    /// non-finite mass, or mismatched lengths.
    pub fn new(positions: Vec<V3>, triangles: Vec<[u32; 3]>, masses: Vec<f32>) -> Result<Self> {
        let n = positions.len();
        check(n > 0, "positions.len", 0.0)?;
        check(n < u32::MAX as usize, "positions.len", n as f64)?;
        check(masses.len() == n, "masses.len", masses.len() as f64)?;
        for p in &positions {
            for &c in p {
                check(c.is_finite(), "positions", c as f64)?;
            }
        }
        for &m in &masses {
            check(m.is_finite() && m >= 0.0, "masses", m as f64)?;
        }
        for (tri, t) in triangles.iter().enumerate() {
            let bad_index = t.iter().any(|&i| i as usize >= n);
            if bad_index || t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return Err(SimError::DegenerateTriangle { tri });
            }
            let [a, b, c] = t.map(|i| positions[i as usize]);
            let e = norm(sub(b, a)).max(norm(sub(c, a))).max(norm(sub(c, b)));
            let area2 = norm(cross(sub(b, a), sub(c, a)));
            if area2.is_nan() || area2 <= 1e-6 * e * e {
                return Err(SimError::DegenerateTriangle { tri });
            }
        }
        let (edges, edge_opposite) = build_edges(&triangles);
        let (neighbour_start, neighbours) = build_neighbours(n, &edges);
        let neighbour_bits = neighbour_bits(n, &edges);
        Ok(Self {
            positions,
            triangles,
            masses,
            grid: None,
            grasp_points: Vec::new(),
            edges,
            edge_opposite,
            neighbour_start,
            neighbours,
            neighbour_bits,
        })
    }

    /// Builds a rectangular grid, triangulated with alternating diagonals (isotropic
    /// shear; on an even square grid, both of the square's diagonals are mesh edges),
    /// masses lumped from triangle areas, and the 8 grasp points.
    ///
    /// # Errors
    /// [`SimError::InvalidParam`] if rows or cols < 2 or a size or density is not positive.
    ///
    /// # Examples
    /// ```
    /// use cloth_sim::{ClothMesh, GridSpec};
    /// let mesh = ClothMesh::grid(GridSpec {
    ///     rows: 3, cols: 4, width_m: 0.3, height_m: 0.2, mass_per_area_kg_m2: 0.2,
    /// })?;
    /// assert_eq!(mesh.particle_count(), 12);
    /// assert_eq!(mesh.grasp_points()[1].particles, vec![3]); // c1 = (row 0, last col)
    /// # Ok::<(), cloth_sim::SimError>(())
    /// ```
    pub fn grid(spec: GridSpec) -> Result<Self> {
        let GridSpec {
            rows,
            cols,
            width_m,
            height_m,
            mass_per_area_kg_m2,
        } = spec;
        check(rows >= 2, "rows", rows as f64)?;
        check(cols >= 2, "cols", cols as f64)?;
        check(
            (rows as u64 * cols as u64) < (1 << 30),
            "rows*cols",
            rows as f64 * cols as f64,
        )?;
        check(
            width_m.is_finite() && width_m > 0.0,
            "width_m",
            width_m as f64,
        )?;
        check(
            height_m.is_finite() && height_m > 0.0,
            "height_m",
            height_m as f64,
        )?;
        check(
            mass_per_area_kg_m2.is_finite() && mass_per_area_kg_m2 > 0.0,
            "mass_per_area_kg_m2",
            mass_per_area_kg_m2 as f64,
        )?;
        let (r_n, c_n) = (rows as usize, cols as usize);
        let dx = width_m / (cols - 1) as f32;
        let dy = height_m / (rows - 1) as f32;
        let mut positions = Vec::with_capacity(r_n * c_n);
        for r in 0..r_n {
            for c in 0..c_n {
                positions.push([
                    c as f32 * dx - 0.5 * width_m,
                    r as f32 * dy - 0.5 * height_m,
                    0.0,
                ]);
            }
        }
        let id = |r: usize, c: usize| (r * c_n + c) as u32;
        // Quad (r, c) is split along its diagonal from (r, c) to (r + 1, c + 1) when
        // `slash`: alternating (the 4-8 mesh, isotropic shear), so that lines at 45°
        // through every other particle are mesh edges. A crease can only lie straight
        // along mesh edges: across a quad whose diagonal crosses it, the quad folds
        // whole to one side or the other and the crease is a staircase one cell wide.
        // On a square grid with an even particle count, the alternation puts the
        // diagonal through c1 and c3 on the wrong lines, so the quads along it are
        // flipped (all but the centre one, which both diagonals cross): both diagonal
        // folds then crease along mesh edges (docs/physics.md, "Creases in any
        // direction").
        let anti_flip = r_n == c_n && r_n.is_multiple_of(2);
        let slash = |r: usize, c: usize| {
            if anti_flip && r + c == c_n - 2 && r != c {
                false
            } else {
                (r + c).is_multiple_of(2)
            }
        };
        let mut triangles = Vec::with_capacity(2 * (r_n - 1) * (c_n - 1));
        for r in 0..r_n - 1 {
            for c in 0..c_n - 1 {
                let (a, b, cc, d) = (id(r, c), id(r, c + 1), id(r + 1, c + 1), id(r + 1, c));
                if slash(r, c) {
                    triangles.push([a, b, cc]);
                    triangles.push([a, cc, d]);
                } else {
                    triangles.push([a, b, d]);
                    triangles.push([b, cc, d]);
                }
            }
        }
        let tri_mass = 0.5 * dx * dy * mass_per_area_kg_m2 / 3.0;
        let mut masses = vec![0.0f32; r_n * c_n];
        for t in &triangles {
            for &i in t {
                masses[i as usize] += tri_mass;
            }
        }
        let mut mesh = Self::new(positions, triangles, masses)?;
        mesh.grid = Some(spec);
        let mid = |n: usize| -> Vec<usize> {
            if n % 2 == 1 {
                vec![n / 2]
            } else {
                vec![n / 2 - 1, n / 2]
            }
        };
        let (lr, lc) = (r_n - 1, c_n - 1);
        let row_mid = mid(r_n);
        let col_mid = mid(c_n);
        let pts: [Vec<u32>; 8] = [
            vec![id(0, 0)],
            vec![id(0, lc)],
            vec![id(lr, lc)],
            vec![id(lr, 0)],
            col_mid.iter().map(|&c| id(0, c)).collect(),
            row_mid.iter().map(|&r| id(r, lc)).collect(),
            col_mid.iter().map(|&c| id(lr, c)).collect(),
            row_mid.iter().map(|&r| id(r, 0)).collect(),
        ];
        mesh.grasp_points = GRASP_POINT_NAMES
            .iter()
            .zip(pts)
            .map(|(&name, particles)| GraspPoint {
                name: name.to_owned(),
                particles,
            })
            .collect();
        Ok(mesh)
    }

    /// The `(2 rows - 1) x (2 cols - 1)` grid of the same size and density whose
    /// even-index particles are this grid's particles, with this grid's grasp points
    /// mapped onto it, and the map from this mesh's particles to the fine ones. `None`
    /// for meshes not built by [`ClothMesh::grid`].
    pub(crate) fn refined(&self) -> Option<(ClothMesh, Vec<u32>)> {
        let spec = self.grid?;
        let (rows, cols) = (spec.rows as usize, spec.cols as usize);
        let fine_cols = 2 * cols - 1;
        let mut fine = Self::grid(GridSpec {
            rows: 2 * spec.rows - 1,
            cols: 2 * spec.cols - 1,
            ..spec
        })
        .ok()?;
        let map: Vec<u32> = (0..rows * cols)
            .map(|p| (2 * (p / cols) * fine_cols + 2 * (p % cols)) as u32)
            .collect();
        // The even-index rest positions are this mesh's, bit for bit.
        for (p, &f) in map.iter().enumerate() {
            fine.positions[f as usize] = self.positions[p];
        }
        fine.grasp_points = self
            .grasp_points
            .iter()
            .map(|gp| GraspPoint {
                name: gp.name.clone(),
                particles: gp.particles.iter().map(|&p| map[p as usize]).collect(),
            })
            .collect();
        Some((fine, map))
    }

    /// The dataset napkin: 0.5 x 0.5 m, 20 x 20 particles, 0.4 kg/m² (0.1 kg in total).
    pub fn napkin() -> Self {
        Self::grid(Self::NAPKIN).expect("napkin spec is valid")
    }

    /// Grid spec of [`ClothMesh::napkin`].
    pub const NAPKIN: GridSpec = GridSpec {
        rows: 20,
        cols: 20,
        width_m: 0.5,
        height_m: 0.5,
        mass_per_area_kg_m2: 0.4,
    };

    /// The rectangular tablecloth: 1.70 m (x, 34 columns) by 2.50 m (y, 50 rows),
    /// about 5 cm spacing, 0.2 kg/m² (cotton, 0.85 kg in total).
    pub fn tablecloth() -> Self {
        Self::grid(Self::TABLECLOTH).expect("tablecloth spec is valid")
    }

    /// Grid spec of [`ClothMesh::tablecloth`].
    pub const TABLECLOTH: GridSpec = GridSpec {
        rows: 50,
        cols: 34,
        width_m: 1.70,
        height_m: 2.50,
        mass_per_area_kg_m2: 0.2,
    };

    /// Number of particles.
    pub fn particle_count(&self) -> usize {
        self.positions.len()
    }
    /// Rest positions in the local frame (m).
    pub fn positions(&self) -> &[V3] {
        &self.positions
    }
    /// Triangles as particle index triples.
    pub fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
    /// Particle masses (kg); 0 marks a kinematic particle.
    pub fn masses(&self) -> &[f32] {
        &self.masses
    }
    /// Total mass (kg).
    pub fn total_mass(&self) -> f32 {
        self.masses.iter().sum()
    }
    /// The grid spec if the mesh was built by [`ClothMesh::grid`].
    pub fn grid_spec(&self) -> Option<GridSpec> {
        self.grid
    }
    /// The 8 grasp points (corners c0..c3, then midpoints m01, m12, m23, m30) of a grid;
    /// empty for other meshes.
    pub fn grasp_points(&self) -> &[GraspPoint] {
        &self.grasp_points
    }
    /// Replaces the grasp points (for non-grid meshes). At most 8 are tracked by the
    /// registry.
    ///
    /// # Errors
    /// [`SimError::InvalidParam`] if there are more than 8 or an index is out of range.
    pub fn set_grasp_points(&mut self, points: Vec<GraspPoint>) -> Result<()> {
        check(points.len() <= 8, "grasp_points.len", points.len() as f64)?;
        for gp in &points {
            for &p in &gp.particles {
                check(
                    (p as usize) < self.positions.len(),
                    "grasp_points.particle",
                    p as f64,
                )?;
            }
        }
        self.grasp_points = points;
        Ok(())
    }
    /// Unique undirected edges `[a, b]` with `a < b`, sorted.
    pub fn edges(&self) -> &[[u32; 2]] {
        &self.edges
    }
    /// Per edge, the opposite vertices of its adjacent triangles (`u32::MAX` when absent).
    pub(crate) fn edge_opposite(&self) -> &[[u32; 2]] {
        &self.edge_opposite
    }
    /// Particles sharing an edge with `p`, sorted.
    pub fn neighbours(&self, p: u32) -> &[u32] {
        let s = self.neighbour_start[p as usize] as usize;
        let e = self.neighbour_start[p as usize + 1] as usize;
        &self.neighbours[s..e]
    }
    /// True if `a` and `b` share an edge of the rest mesh (or are the same particle).
    #[inline]
    pub fn are_neighbours(&self, a: u32, b: u32) -> bool {
        let n = self.positions.len();
        if !self.neighbour_bits.is_empty() && (a as usize) < n && (b as usize) < n {
            let bit = a as usize * n + b as usize;
            return self.neighbour_bits[bit / 64] >> (bit % 64) & 1 == 1;
        }
        a == b || self.neighbours(a).binary_search(&b).is_ok()
    }
}

fn build_edges(triangles: &[[u32; 3]]) -> (Vec<[u32; 2]>, Vec<[u32; 2]>) {
    // (a, b, opposite) for every triangle side, sorted so equal edges are adjacent.
    let mut sides: Vec<(u32, u32, u32)> = Vec::with_capacity(triangles.len() * 3);
    for t in triangles {
        for k in 0..3 {
            let (a, b, o) = (t[k], t[(k + 1) % 3], t[(k + 2) % 3]);
            sides.push((a.min(b), a.max(b), o));
        }
    }
    sides.sort_unstable();
    let mut edges = Vec::new();
    let mut opp = Vec::new();
    let mut i = 0;
    while i < sides.len() {
        let (a, b, o) = sides[i];
        let mut pair = [o, u32::MAX];
        let mut j = i + 1;
        while j < sides.len() && sides[j].0 == a && sides[j].1 == b {
            if j == i + 1 {
                pair[1] = sides[j].2;
            }
            j += 1;
        }
        edges.push([a, b]);
        opp.push(pair);
        i = j;
    }
    (edges, opp)
}

/// The bits of [`ClothMesh::are_neighbours`]: bit `a * n + b` is set if `a` and `b` share
/// an edge or are the same particle; empty for more than [`NEIGHBOUR_BITS_MAX`] particles.
fn neighbour_bits(n: usize, edges: &[[u32; 2]]) -> Vec<u64> {
    if n > NEIGHBOUR_BITS_MAX {
        return Vec::new();
    }
    let mut bits = vec![0u64; (n * n).div_ceil(64)];
    let mut set = |a: usize, b: usize| bits[(a * n + b) / 64] |= 1 << ((a * n + b) % 64);
    for p in 0..n {
        set(p, p);
    }
    for e in edges {
        let (a, b) = (e[0] as usize, e[1] as usize);
        set(a, b);
        set(b, a);
    }
    bits
}

fn build_neighbours(n: usize, edges: &[[u32; 2]]) -> (Vec<u32>, Vec<u32>) {
    let mut count = vec![0u32; n + 1];
    for e in edges {
        count[e[0] as usize + 1] += 1;
        count[e[1] as usize + 1] += 1;
    }
    for i in 0..n {
        count[i + 1] += count[i];
    }
    let mut fill = count.clone();
    let mut nb = vec![0u32; edges.len() * 2];
    for e in edges {
        for (a, b) in [(e[0], e[1]), (e[1], e[0])] {
            nb[fill[a as usize] as usize] = b;
            fill[a as usize] += 1;
        }
    }
    for p in 0..n {
        nb[count[p] as usize..count[p + 1] as usize].sort_unstable();
    }
    (count, nb)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The neighbour bits answer as the sorted neighbour lists do, for every pair of a
    /// napkin and of an irregular mesh, and for indices past the end.
    #[test]
    fn neighbour_bits_agree_with_the_neighbour_lists() {
        let fan = ClothMesh::new(
            vec![
                [0.0, 0.0, 0.0],
                [1.0, 0.0, 0.0],
                [0.3, 1.0, 0.0],
                [-0.8, 0.6, 0.0],
                [-0.5, -0.9, 0.0],
                [0.9, -0.7, 0.0],
            ],
            vec![[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5], [0, 5, 1]],
            vec![0.1; 6],
        )
        .expect("a valid fan");
        for m in [ClothMesh::napkin(), fan] {
            let n = m.particle_count() as u32;
            assert!(!m.neighbour_bits.is_empty());
            let mut pairs = 0;
            for a in 0..n {
                for b in 0..n + 3 {
                    let listed = a == b || m.neighbours(a).binary_search(&b).is_ok();
                    assert_eq!(m.are_neighbours(a, b), listed, "{a} {b}");
                    pairs += usize::from(listed && a != b);
                }
            }
            assert_eq!(pairs, 2 * m.edges().len());
        }
    }

    #[test]
    fn napkin_mass_and_grasp_points() {
        let m = ClothMesh::napkin();
        assert_eq!(m.particle_count(), 400);
        assert!((m.total_mass() - 0.1).abs() < 1e-4);
        let gp = m.grasp_points();
        assert_eq!(gp.len(), 8);
        assert_eq!(gp[0].particles, vec![0]);
        assert_eq!(gp[1].particles, vec![19]);
        assert_eq!(gp[2].particles, vec![399]);
        assert_eq!(gp[3].particles, vec![380]);
        assert_eq!(gp[4].particles, vec![9, 10]);
        assert_eq!(gp[5].particles, vec![9 * 20 + 19, 10 * 20 + 19]);
        assert_eq!(gp[6].particles, vec![389, 390]);
        assert_eq!(gp[7].particles, vec![180, 200]);
        assert!(m.are_neighbours(0, 1) && !m.are_neighbours(0, 2));
    }

    #[test]
    fn odd_grid_has_single_midpoints() {
        let m = ClothMesh::grid(GridSpec {
            rows: 5,
            cols: 3,
            width_m: 1.0,
            height_m: 1.0,
            mass_per_area_kg_m2: 1.0,
        })
        .expect("valid");
        assert_eq!(m.grasp_points()[4].particles, vec![1]);
        assert_eq!(m.grasp_points()[5].particles, vec![2 * 3 + 2]);
        assert_eq!(m.edges().len(), 4 * 3 + 5 * 2 + 8);
    }

    #[test]
    fn rejects_degenerate_triangles() {
        let p = vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]];
        let e =
            ClothMesh::new(p.clone(), vec![[0, 1, 2]], vec![1.0; 3]).expect_err("must be rejected");
        assert_eq!(e, SimError::DegenerateTriangle { tri: 0 });
        let e =
            ClothMesh::new(p.clone(), vec![[0, 1, 1]], vec![1.0; 3]).expect_err("must be rejected");
        assert_eq!(e, SimError::DegenerateTriangle { tri: 0 });
        let e = ClothMesh::new(p, vec![[0, 1, 7]], vec![1.0; 3]).expect_err("must be rejected");
        assert_eq!(e, SimError::DegenerateTriangle { tri: 0 });
        let e = ClothMesh::grid(GridSpec {
            rows: 1,
            ..ClothMesh::NAPKIN
        })
        .expect_err("must be rejected");
        assert!(matches!(e, SimError::InvalidParam { name: "rows", .. }));
    }
}
