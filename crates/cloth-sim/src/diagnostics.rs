//! Physics diagnostics of a cloth state, cheap enough to run every frame: self-intersections
//! (mesh edges through triangles they do not touch), edge strain, layers at a point,
//! the resting check, and the footprint on the table plane with its outline and aspect.
//!
//! Everything here reads positions (and velocities) and the mesh; nothing changes the
//! state, and every result depends only on its inputs (no hashing by address, no
//! threads), so it is the same run to run and serial or parallel.
//!
//! Geometric predicates are evaluated in `f64` from the `f32` positions. A contact that
//! is exactly tangent (an edge ending on a triangle, two coplanar sheets) is not a
//! crossing: only an edge whose ends lie strictly on opposite sides of a triangle's plane
//! and whose line passes strictly inside the triangle counts.

use crate::math::V3;
use crate::mesh::ClothMesh;

/// Fastest particle speed (m/s) below which a cloth counts as resting (issue 10: 5 mm/s).
pub const RESTING_SPEED: f32 = 0.005;

/// One mesh edge passing through a triangle that has neither of its end points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Crossing {
    /// The edge `[a, b]` (`a < b`, as in [`ClothMesh::edges`]).
    pub edge: [u32; 2],
    /// Index of the triangle in [`ClothMesh::triangles`].
    pub triangle: u32,
}

/// Edge-through-triangle crossings of one state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Crossings {
    /// Number of (edge, triangle) pairs that cross. An intersection-free cloth has 0; two
    /// sheets passing through each other typically give two crossings per pierced
    /// triangle pair (an edge of each through the other).
    pub count: u32,
    /// The crossing with the lowest edge index (then triangle index), to look at.
    pub first: Option<Crossing>,
}

/// Counts mesh edges crossing non-adjacent triangles with a uniform grid over the
/// cloth's bounding box; the scratch buffers are kept between calls.
///
/// The grid's cell is the mean current edge length, so an edge overlaps few cells; each
/// triangle is listed in every cell its bounding box touches (counting sort, so cells
/// list triangles in index order) and each edge tests the triangles of the cells its
/// bounding box touches, once each, after a bounding-box reject. For a cloth that is not
/// blown up the cost is about linear in the triangle count; a crumpled cloth puts more
/// triangles in each cell and costs more.
///
/// # Examples
/// ```
/// use cloth_sim::{ClothMesh, CrossingCounter};
/// let mesh = ClothMesh::napkin();
/// let mut counter = CrossingCounter::default();
/// assert_eq!(counter.count(&mesh, mesh.positions()).count, 0);
/// ```
#[derive(Debug, Clone, Default)]
pub struct CrossingCounter {
    boxes: Vec<[V3; 2]>,
    start: Vec<u32>,
    items: Vec<u32>,
    stamp: Vec<u32>,
}

/// Upper bound on grid cells per triangle: a blown-up cloth makes cells larger instead.
const CELLS_PER_TRIANGLE: usize = 8;

type D3 = [f64; 3];

fn d3(p: V3) -> D3 {
    [f64::from(p[0]), f64::from(p[1]), f64::from(p[2])]
}
fn dsub(a: D3, b: D3) -> D3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn dcross(a: D3, b: D3) -> D3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
fn ddot(a: D3, b: D3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn finite(p: V3) -> bool {
    p.iter().all(|c| c.is_finite())
}

/// True if segment `pq` passes strictly through the interior of triangle `abc`.
fn segment_crosses_triangle(p: V3, q: V3, a: V3, b: V3, c: V3) -> bool {
    let (p, q, a, b, c) = (d3(p), d3(q), d3(a), d3(b), d3(c));
    let n = dcross(dsub(b, a), dsub(c, a));
    let sp = ddot(n, dsub(p, a));
    let sq = ddot(n, dsub(q, a));
    if !((sp > 0.0 && sq < 0.0) || (sp < 0.0 && sq > 0.0)) {
        return false;
    }
    // The line pq passes inside abc iff it turns the same way around all three sides.
    let d = dsub(q, p);
    let (pa, pb, pc) = (dsub(a, p), dsub(b, p), dsub(c, p));
    let s1 = ddot(d, dcross(pa, pb));
    let s2 = ddot(d, dcross(pb, pc));
    let s3 = ddot(d, dcross(pc, pa));
    (s1 > 0.0 && s2 > 0.0 && s3 > 0.0) || (s1 < 0.0 && s2 < 0.0 && s3 < 0.0)
}

impl CrossingCounter {
    /// Counts the (edge, triangle) pairs of `mesh` at positions `x` where the edge passes
    /// through the triangle and shares no vertex with it. Edges or triangles with a
    /// non-finite vertex are skipped.
    ///
    /// # Panics
    /// If `x` has fewer entries than the mesh has particles.
    pub fn count(&mut self, mesh: &ClothMesh, x: &[V3]) -> Crossings {
        let mut out = Crossings::default();
        let mut first_edge = usize::MAX;
        self.for_each(mesh, x, |ei, e, ti| {
            out.count += 1;
            if first_edge == usize::MAX || first_edge == ei {
                first_edge = ei;
                let lowest = out.first.map_or(ti, |f| f.triangle.min(ti));
                out.first = Some(Crossing {
                    edge: e,
                    triangle: lowest,
                });
            }
        });
        out
    }

    /// Every crossing of [`CrossingCounter::count`] as (edge, triangle index), edge by
    /// edge in index order: where the cloth passes through itself, for diagnostics.
    ///
    /// # Panics
    /// If `x` has fewer entries than the mesh has particles.
    pub fn list(&mut self, mesh: &ClothMesh, x: &[V3]) -> Vec<([u32; 2], u32)> {
        let mut out = Vec::new();
        self.for_each(mesh, x, |_, e, t| out.push((e, t)));
        out
    }

    /// Calls `f(edge index, edge, triangle index)` for every crossing of
    /// [`CrossingCounter::count`], edge by edge in index order.
    pub(crate) fn for_each(
        &mut self,
        mesh: &ClothMesh,
        x: &[V3],
        mut f: impl FnMut(usize, [u32; 2], u32),
    ) {
        assert!(
            x.len() >= mesh.particle_count(),
            "positions do not match the mesh"
        );
        let tris = mesh.triangles();
        let edges = mesh.edges();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in x.iter().take(mesh.particle_count()).filter(|p| finite(**p)) {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        // Cells of the mean current edge length: a triangle spans a few cells and a cell
        // holds a few triangles even where the cloth is crumpled.
        let (mut sum, mut n_ok) = (0.0f64, 0u32);
        for e in edges {
            let (a, b) = (x[e[0] as usize], x[e[1] as usize]);
            if finite(a) && finite(b) {
                sum += f64::from(crate::math::norm(crate::math::sub(a, b)));
                n_ok += 1;
            }
        }
        let mut cell = (sum / f64::from(n_ok.max(1))) as f32;
        if tris.is_empty() || !(cell > 0.0 && lo[0].is_finite()) {
            return;
        }
        let max_cells = tris.len() * CELLS_PER_TRIANGLE + 1;
        let dims = loop {
            let d: [usize; 3] = std::array::from_fn(|k| ((hi[k] - lo[k]) / cell) as usize + 1);
            if d[0].saturating_mul(d[1]).saturating_mul(d[2]) <= max_cells {
                break d;
            }
            cell *= 1.5;
        };
        let inv = 1.0 / cell;
        let cell_range = |pts: &[V3]| -> [[usize; 2]; 3] {
            std::array::from_fn(|k| {
                let mn = pts.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min);
                let mx = pts.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max);
                let c = |v: f32| (((v - lo[k]) * inv) as usize).min(dims[k] - 1);
                [c(mn), c(mx)]
            })
        };
        let index = |i: usize, j: usize, k: usize| (k * dims[1] + j) * dims[0] + i;
        let n_cells = dims[0] * dims[1] * dims[2];

        // Counting sort of triangles into the cells of their bounding boxes.
        self.start.clear();
        self.start.resize(n_cells + 1, 0);
        let tri_ok = |t: &[u32; 3]| t.iter().all(|&v| finite(x[v as usize]));
        let for_cells = |r: [[usize; 2]; 3], f: &mut dyn FnMut(usize)| {
            for k in r[2][0]..=r[2][1] {
                for j in r[1][0]..=r[1][1] {
                    for i in r[0][0]..=r[0][1] {
                        f(index(i, j, k));
                    }
                }
            }
        };
        for t in tris.iter().filter(|t| tri_ok(t)) {
            let r = cell_range(&t.map(|v| x[v as usize]));
            for_cells(r, &mut |c| self.start[c + 1] += 1);
        }
        for c in 0..n_cells {
            self.start[c + 1] += self.start[c];
        }
        self.items.clear();
        self.items.resize(self.start[n_cells] as usize, 0);
        let mut fill = self.start.clone();
        for (ti, t) in tris.iter().enumerate().filter(|(_, t)| tri_ok(t)) {
            let r = cell_range(&t.map(|v| x[v as usize]));
            for_cells(r, &mut |c| {
                self.items[fill[c] as usize] = ti as u32;
                fill[c] += 1;
            });
        }

        self.boxes.clear();
        self.boxes.extend(tris.iter().map(|t| {
            let p = t.map(|v| x[v as usize]);
            let lo: V3 = std::array::from_fn(|k| p[0][k].min(p[1][k]).min(p[2][k]));
            let hi: V3 = std::array::from_fn(|k| p[0][k].max(p[1][k]).max(p[2][k]));
            [lo, hi]
        }));
        self.stamp.clear();
        self.stamp.resize(tris.len(), 0);
        for (ei, e) in edges.iter().enumerate() {
            let (p, q) = (x[e[0] as usize], x[e[1] as usize]);
            if !(finite(p) && finite(q)) {
                continue;
            }
            let mark = ei as u32 + 1;
            let r = cell_range(&[p, q]);
            let elo: V3 = std::array::from_fn(|k| p[k].min(q[k]));
            let ehi: V3 = std::array::from_fn(|k| p[k].max(q[k]));
            for_cells(r, &mut |c| {
                for &ti in &self.items[self.start[c] as usize..self.start[c + 1] as usize] {
                    if self.stamp[ti as usize] == mark {
                        continue;
                    }
                    self.stamp[ti as usize] = mark;
                    let [blo, bhi] = self.boxes[ti as usize];
                    if (0..3).any(|k| blo[k] > ehi[k] || bhi[k] < elo[k]) {
                        continue;
                    }
                    let t = tris[ti as usize];
                    if t.contains(&e[0]) || t.contains(&e[1]) {
                        continue;
                    }
                    let [a, b, c] = t.map(|v| x[v as usize]);
                    if segment_crosses_triangle(p, q, a, b, c) {
                        f(ei, *e, ti);
                    }
                }
            });
        }
    }
}

/// [`CrossingCounter::count`] with fresh scratch buffers.
pub fn count_crossings(mesh: &ClothMesh, x: &[V3]) -> Crossings {
    CrossingCounter::default().count(mesh, x)
}

/// Tensile strain of the mesh edges, `max(0, |x_a - x_b| / rest - 1)`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Strain {
    /// Largest strain over the edges (0.1 = 10 % longer than at rest).
    pub max: f32,
    /// Mean strain over the edges.
    pub mean: f32,
    /// The edge with the largest strain, if any edge is stretched.
    pub worst_edge: Option<[u32; 2]>,
}

/// Edge strain of positions `x` against the mesh's rest lengths. Compressed edges count
/// as 0 (cloth buckles rather than shortens).
///
/// # Panics
/// If `x` has fewer entries than the mesh has particles.
pub fn strain(mesh: &ClothMesh, x: &[V3]) -> Strain {
    let rest = mesh.positions();
    let mut s = Strain::default();
    let mut sum = 0.0f64;
    for e in mesh.edges() {
        let (a, b) = (e[0] as usize, e[1] as usize);
        let l0 = crate::math::norm(crate::math::sub(rest[a], rest[b]));
        let l = crate::math::norm(crate::math::sub(x[a], x[b]));
        let eps = (l / l0 - 1.0).max(0.0);
        if eps.is_nan() {
            continue;
        }
        sum += f64::from(eps);
        if eps > s.max {
            s.max = eps;
            s.worst_edge = Some(*e);
        }
    }
    s.mean = (sum / mesh.edges().len().max(1) as f64) as f32;
    s
}

/// The fastest particle and its speed (m/s), or `None` without particles. Compare the
/// speed with [`RESTING_SPEED`] for the resting check.
pub fn fastest_particle(v: &[V3]) -> Option<(u32, f32)> {
    let mut best: Option<(u32, f32)> = None;
    for (i, p) in v.iter().enumerate() {
        let s = crate::math::norm(*p);
        if best.is_none_or(|(_, b)| s > b || (s.is_nan() && !b.is_nan())) {
            best = Some((i as u32, s));
        }
    }
    best
}

/// A triangle projected on the table plane, counter-clockwise, with the top-left fill
/// rule: a point on a shared side belongs to exactly one of the two triangles of a flat
/// sheet, so a vertical line meets each sheet once.
struct Flat2 {
    v: [[f64; 2]; 3],
    top_left: [bool; 3],
}

impl Flat2 {
    fn new(a: V3, b: V3, c: V3) -> Option<Self> {
        let p = |q: V3| [f64::from(q[0]), f64::from(q[1])];
        let (a, mut b, mut c) = (p(a), p(b), p(c));
        let area2 = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        if !area2.is_finite() || area2 == 0.0 {
            return None;
        }
        if area2 < 0.0 {
            std::mem::swap(&mut b, &mut c);
        }
        let v = [a, b, c];
        let top_left = std::array::from_fn(|k| {
            let (s, e) = (v[k], v[(k + 1) % 3]);
            let (dx, dy) = (e[0] - s[0], e[1] - s[1]);
            dy < 0.0 || (dy == 0.0 && dx < 0.0)
        });
        Some(Self { v, top_left })
    }

    fn contains(&self, q: [f64; 2]) -> bool {
        (0..3).all(|k| {
            let (s, e) = (self.v[k], self.v[(k + 1) % 3]);
            let w = (e[0] - s[0]) * (q[1] - s[1]) - (e[1] - s[1]) * (q[0] - s[0]);
            w > 0.0 || (w == 0.0 && self.top_left[k])
        })
    }

    fn bounds(&self) -> [[f64; 2]; 2] {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for p in &self.v {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        [lo, hi]
    }
}

/// How many cloth sheets the vertical line through `point = [x, y]` (m) crosses: the
/// triangles whose projection on the table plane contains the point (vertical triangles
/// count 0). A cloth lying flat gives 1 inside and 0 outside; folded flat, 2 in the
/// folded part.
///
/// # Panics
/// If `x` has fewer entries than the mesh has particles.
pub fn layers_at(mesh: &ClothMesh, x: &[V3], point: [f32; 2]) -> u32 {
    let q = [f64::from(point[0]), f64::from(point[1])];
    mesh.triangles()
        .iter()
        .filter_map(|t| Flat2::new(x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]))
        .filter(|f| f.contains(q))
        .count() as u32
}

/// Options of [`footprint`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootprintParams {
    /// Raster cell size on the table plane, m (default 5 mm).
    pub cell_m: f32,
    /// [`Footprint::max_layers`] is the largest layer count covering at least this
    /// fraction of the footprint (default 0.02), so a crumpled pleat does not count.
    pub min_layer_fraction: f32,
    /// Outline corners closer than this fraction of `sqrt(hull area)` to the line
    /// through their neighbours are dropped (default 0.08: 4 cm on the flat 0.5 m
    /// napkin, 2 cm on a quarter fold). A fold's crease is a loop as wide as a few
    /// thicknesses that bulges up to 2 cm past the flap's edge at the ends of the
    /// crease; at 0.05 those bulges counted as corners (6 where the quarter fold has 4).
    /// The smallest true corner of the shipped signatures is 11 cm off its neighbours'
    /// line (FO_1C's cut).
    pub outline_tolerance: f32,
}

impl Default for FootprintParams {
    fn default() -> Self {
        Self {
            cell_m: 0.005,
            min_layer_fraction: 0.02,
            outline_tolerance: 0.08,
        }
    }
}

/// What the cloth covers on the table plane (its projection along z): area, layers,
/// outline and aspect — the quantities of a label signature (domain notes §7.4).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Footprint {
    /// Area of the union of the projected triangles, m², sampled at the centres of a
    /// raster of [`FootprintParams::cell_m`] cells (so within about one cell times the
    /// perimeter of the exact area).
    pub area_m2: f32,
    /// `layer_area_m2[k]`: the area covered by at least `k + 1` layers, m².
    pub layer_area_m2: Vec<f32>,
    /// Largest layer count over at least [`FootprintParams::min_layer_fraction`] of
    /// [`Footprint::area_m2`] (0 for an empty footprint).
    pub max_layers: u32,
    /// Area of the convex hull of the projected particles, m².
    pub hull_area_m2: f32,
    /// Corners of the convex hull after dropping nearly straight ones (counter-clockwise,
    /// m); the signature's "outline vertices" is its length.
    pub outline: Vec<[f32; 2]>,
    /// Long over short side of the smallest-area rectangle around the hull (1 for a
    /// square, 2 for a half fold, `INFINITY` for a degenerate hull).
    pub aspect: f32,
}

/// The footprint of positions `x` on the table plane.
///
/// # Panics
/// If `x` has fewer entries than the mesh has particles.
pub fn footprint(mesh: &ClothMesh, x: &[V3], params: &FootprintParams) -> Footprint {
    let n = mesh.particle_count();
    let flats: Vec<Flat2> = mesh
        .triangles()
        .iter()
        .filter_map(|t| Flat2::new(x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]))
        .collect();
    let mut out = Footprint {
        aspect: f32::INFINITY,
        ..Footprint::default()
    };
    let pts: Vec<[f64; 2]> = x[..n]
        .iter()
        .filter(|p| finite(**p))
        .map(|p| [f64::from(p[0]), f64::from(p[1])])
        .collect();
    let cell = f64::from(params.cell_m);
    if flats.is_empty() || pts.is_empty() || cell.is_nan() || cell <= 0.0 {
        return out;
    }
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for f in &flats {
        let [l, h] = f.bounds();
        for k in 0..2 {
            lo[k] = lo[k].min(l[k]);
            hi[k] = hi[k].max(h[k]);
        }
    }
    // Cap the raster at 4 M cells; a blown-up cloth gets coarser cells.
    let mut cell = cell;
    while ((hi[0] - lo[0]) / cell + 1.0) * ((hi[1] - lo[1]) / cell + 1.0) > 4.0e6 {
        cell *= 2.0;
    }
    let nx = ((hi[0] - lo[0]) / cell) as usize + 1;
    let ny = ((hi[1] - lo[1]) / cell) as usize + 1;
    let mut counts = vec![0u16; nx * ny];
    for f in &flats {
        let [l, h] = f.bounds();
        // Cells whose centre lo + (i + 0.5) cell lies in [l, h].
        let first = |v: f64, k: usize| ((v - lo[k]) / cell - 0.5).ceil().max(0.0) as usize;
        let last = |v: f64, k: usize, nk: usize| {
            (((v - lo[k]) / cell - 0.5).floor().max(-1.0) as i64).min(nk as i64 - 1)
        };
        let (i0, i1) = (first(l[0], 0), last(h[0], 0, nx));
        let (j0, j1) = (first(l[1], 1), last(h[1], 1, ny));
        for j in j0 as i64..=j1 {
            let y = lo[1] + (j as f64 + 0.5) * cell;
            for i in i0 as i64..=i1 {
                let xq = lo[0] + (i as f64 + 0.5) * cell;
                if f.contains([xq, y]) {
                    let c = &mut counts[j as usize * nx + i as usize];
                    *c = c.saturating_add(1);
                }
            }
        }
    }
    let max_count = counts.iter().copied().max().unwrap_or(0) as usize;
    // Cells with exactly k layers, then (accumulated from the top) with at least k.
    let mut at_least = vec![0u64; max_count + 1];
    for &c in &counts {
        at_least[c as usize] += 1;
    }
    for k in (1..max_count).rev() {
        at_least[k] += at_least[k + 1];
    }
    let cell_area = (cell * cell) as f32;
    out.layer_area_m2 = at_least[1..]
        .iter()
        .map(|&c| c as f32 * cell_area)
        .collect();
    out.area_m2 = out.layer_area_m2.first().copied().unwrap_or(0.0);
    let min_area = params.min_layer_fraction * out.area_m2;
    out.max_layers = out
        .layer_area_m2
        .iter()
        .rposition(|&a| a > 0.0 && a >= min_area)
        .map_or(0, |k| k as u32 + 1);

    let hull = convex_hull(pts);
    let hull_area = polygon_area(&hull);
    out.hull_area_m2 = hull_area as f32;
    out.aspect = min_rectangle_aspect(&hull) as f32;
    let tol = f64::from(params.outline_tolerance) * hull_area.sqrt();
    out.outline = simplify_outline(hull, tol)
        .into_iter()
        .map(|p| [p[0] as f32, p[1] as f32])
        .collect();
    out
}

/// Andrew's monotone chain: the convex hull, counter-clockwise, without collinear points.
fn convex_hull(mut pts: Vec<[f64; 2]>) -> Vec<[f64; 2]> {
    pts.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let turn = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    let mut hull: Vec<[f64; 2]> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &[f64; 2]>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && turn(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

fn polygon_area(poly: &[[f64; 2]]) -> f64 {
    let n = poly.len();
    let twice: f64 = (0..n)
        .map(|i| {
            let (a, b) = (poly[i], poly[(i + 1) % n]);
            a[0] * b[1] - a[1] * b[0]
        })
        .sum();
    0.5 * twice.abs()
}

/// Drops, one at a time, the corner nearest to the line through its two neighbours while
/// that distance is under `tol` (ties: the lowest index), keeping at least 3.
fn simplify_outline(mut poly: Vec<[f64; 2]>, tol: f64) -> Vec<[f64; 2]> {
    while poly.len() > 3 {
        let n = poly.len();
        let (mut best, mut best_d) = (0, f64::INFINITY);
        for i in 0..n {
            let (a, p, b) = (poly[(i + n - 1) % n], poly[i], poly[(i + 1) % n]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len = dx.hypot(dy);
            let d = if len > 0.0 {
                ((p[0] - a[0]) * dy - (p[1] - a[1]) * dx).abs() / len
            } else {
                (p[0] - a[0]).hypot(p[1] - a[1])
            };
            if d < best_d {
                (best, best_d) = (i, d);
            }
        }
        if best_d >= tol {
            break;
        }
        poly.remove(best);
    }
    poly
}

/// Long over short side of the smallest-area rectangle containing the convex polygon
/// (one side of the optimum lies along a hull edge).
fn min_rectangle_aspect(hull: &[[f64; 2]]) -> f64 {
    let n = hull.len();
    if n < 3 {
        return f64::INFINITY;
    }
    let mut best = (f64::INFINITY, f64::INFINITY);
    for i in 0..n {
        let (a, b) = (hull[i], hull[(i + 1) % n]);
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len = dx.hypot(dy);
        if len == 0.0 {
            continue;
        }
        let (ux, uy) = (dx / len, dy / len);
        let (mut u0, mut u1, mut v0, mut v1) = (
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
        );
        for p in hull {
            let (rx, ry) = (p[0] - a[0], p[1] - a[1]);
            let u = rx * ux + ry * uy;
            let v = -rx * uy + ry * ux;
            (u0, u1) = (u0.min(u), u1.max(u));
            (v0, v1) = (v0.min(v), v1.max(v));
        }
        let (w, h) = (u1 - u0, v1 - v0);
        if w * h < best.0 {
            best = (w * h, w.max(h) / w.min(h));
        }
    }
    best.1
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::GridSpec;

    /// An 11 x 11 grid, 1 m square, centred: particles every 0.1 m.
    fn sheet() -> ClothMesh {
        ClothMesh::grid(GridSpec {
            rows: 11,
            cols: 11,
            width_m: 1.0,
            height_m: 1.0,
            mass_per_area_kg_m2: 0.2,
        })
        .expect("valid grid")
    }

    #[test]
    fn a_flat_sheet_has_no_crossings_one_layer_and_its_own_area() {
        let mesh = sheet();
        let x = mesh.positions().to_vec();
        assert_eq!(count_crossings(&mesh, &x), Crossings::default());
        assert_eq!(layers_at(&mesh, &x, [0.123, -0.271]), 1);
        // On a grid line and on a particle: still exactly one sheet (top-left rule).
        assert_eq!(layers_at(&mesh, &x, [0.1, 0.05]), 1);
        assert_eq!(layers_at(&mesh, &x, [0.2, 0.3]), 1);
        assert_eq!(layers_at(&mesh, &x, [0.7, 0.0]), 0);
        let f = footprint(&mesh, &x, &FootprintParams::default());
        assert!((f.area_m2 - 1.0).abs() < 0.01, "area {}", f.area_m2);
        assert_eq!(f.max_layers, 1);
        assert_eq!(f.layer_area_m2.len(), 1);
        assert_eq!(f.outline.len(), 4);
        assert!((f.hull_area_m2 - 1.0).abs() < 1e-5);
        assert!((f.aspect - 1.0).abs() < 1e-5);
        let s = strain(&mesh, &x);
        assert_eq!((s.max, s.mean, s.worst_edge), (0.0, 0.0, None));
    }

    #[test]
    fn a_crossing_built_by_hand_counts() {
        // Triangle A lies in z = 0. Triangle B stands in the plane through the vertical
        // line x = y = 0.25 and (-1, -0.5, 0): its edge 3-4 pierces A at (0.25, 0.25, 0),
        // and A's edge 0-2 (x = 0) passes through B at (0, 0.1, 0). No shared vertex.
        let x = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.25, 0.25, -1.0],
            [0.25, 0.25, 1.0],
            [-1.0, -0.5, 0.0],
        ];
        let mesh = ClothMesh::new(x.clone(), vec![[0, 1, 2], [3, 4, 5]], vec![1.0; 6])
            .expect("valid mesh");
        let c = count_crossings(&mesh, &x);
        assert_eq!(c.count, 2);
        assert_eq!(
            c.first,
            Some(Crossing {
                edge: [0, 2],
                triangle: 1
            })
        );
        // Lift B clear of A: no crossing.
        let mut y = x.clone();
        for p in &mut y[3..] {
            p[2] += 2.0;
        }
        assert_eq!(count_crossings(&mesh, &y).count, 0);
        // Sharing a vertex makes them adjacent: an edge through a triangle it touches
        // does not count (B's apex moved onto A's vertex 0 and welded to it).
        let mesh = ClothMesh::new(x.clone(), vec![[0, 1, 2], [3, 4, 0]], vec![1.0; 6])
            .expect("valid mesh");
        assert_eq!(count_crossings(&mesh, &x).count, 1, "3-4 still pierces A");
    }

    #[test]
    fn a_sheet_pushed_through_itself_counts_and_the_counter_is_reusable() {
        let mesh = sheet();
        let mut x = mesh.positions().to_vec();
        let mut counter = CrossingCounter::default();
        assert_eq!(counter.count(&mesh, &x).count, 0);
        // Fold the y > 0 half flat onto the other half (3 mm up), then push one particle
        // of the top layer 1 cm down through the bottom layer.
        for p in &mut x {
            if p[1] > 1e-6 {
                *p = [p[0], -p[1], 0.003];
            }
        }
        assert_eq!(counter.count(&mesh, &x).count, 0);
        // Row 8, column 5 (0, 0.3) lies at (0, -0.3) on top; move it off the grid lines
        // of the bottom layer so the sheets cross inside triangles, not on their sides.
        let top = 8 * 11 + 5;
        x[top] = [0.013, -0.307, -0.01];
        let c = counter.count(&mesh, &x);
        assert!(c.count >= 2, "{c:?}");
        assert_eq!(
            c,
            count_crossings(&mesh, &x),
            "scratch reuse changes nothing"
        );
    }

    #[test]
    fn a_sheet_folded_flat_counts_two_layers_in_the_folded_part() {
        let mesh = sheet();
        let mut x = mesh.positions().to_vec();
        for p in &mut x {
            if p[1] > 1e-6 {
                *p = [p[0], -p[1], 0.003];
            }
        }
        assert_eq!(count_crossings(&mesh, &x).count, 0);
        assert_eq!(layers_at(&mesh, &x, [0.13, -0.27]), 2);
        assert_eq!(
            layers_at(&mesh, &x, [-0.41, -0.05]),
            2,
            "next to the crease"
        );
        assert_eq!(layers_at(&mesh, &x, [0.13, 0.27]), 0, "the half it left");
        let f = footprint(&mesh, &x, &FootprintParams::default());
        assert!((f.area_m2 - 0.5).abs() < 0.01, "area {}", f.area_m2);
        assert_eq!(f.max_layers, 2);
        assert!((f.layer_area_m2[1] - 0.5).abs() < 0.01);
        assert_eq!(f.outline.len(), 4);
        assert!((f.aspect - 2.0).abs() < 1e-4, "aspect {}", f.aspect);
    }

    #[test]
    fn a_corner_folded_to_the_centre_has_the_fo_1c_signature() {
        // Corner c0 = (-0.5, -0.5) folded about the line x + y = -0.5 through the two
        // adjacent edge midpoints: footprint 7/8, 5 outline corners, 2 layers (§7.4).
        // Every quad is split along x + y = const, so the crease follows mesh edges (with
        // the grid's alternating diagonals, half the crease quads would fold across
        // their diagonal and collapse, leaving holes in the footprint).
        let grid = sheet();
        let id = |r: u32, c: u32| r * 11 + c;
        let mut tris = Vec::new();
        for r in 0..10 {
            for c in 0..10 {
                let (a, b, cc, d) = (id(r, c), id(r, c + 1), id(r + 1, c + 1), id(r + 1, c));
                tris.extend([[a, b, d], [b, cc, d]]);
            }
        }
        let mesh =
            ClothMesh::new(grid.positions().to_vec(), tris, vec![1.0; 121]).expect("valid mesh");
        let mut x = mesh.positions().to_vec();
        for p in &mut x {
            if p[0] + p[1] < -0.5 - 1e-6 {
                *p = [-0.5 - p[1], -0.5 - p[0], 0.003];
            }
        }
        let f = footprint(&mesh, &x, &FootprintParams::default());
        assert!((f.area_m2 - 0.875).abs() < 0.01, "area {}", f.area_m2);
        assert_eq!(f.outline.len(), 5, "{:?}", f.outline);
        assert_eq!(f.max_layers, 2);
        assert!((f.layer_area_m2[1] - 0.125).abs() < 0.01);
        assert_eq!(layers_at(&mesh, &x, [-0.2, -0.2]), 2, "under the flap");
        assert_eq!(
            layers_at(&mesh, &x, [-0.3, -0.3]),
            0,
            "where the corner was"
        );
    }

    #[test]
    fn strain_and_speed_find_the_worst_edge_and_particle() {
        let mesh = sheet();
        let mut x = mesh.positions().to_vec();
        // Stretch the edge 0-1 (0.1 m) by 1 cm: 10 %; its neighbours stretch less.
        x[0][0] -= 0.01;
        let s = strain(&mesh, &x);
        assert!((s.max - 0.1).abs() < 1e-5, "{s:?}");
        assert_eq!(s.worst_edge, Some([0, 1]));
        assert!(s.mean > 0.0 && s.mean < s.max);
        let mut v = vec![[0.0f32; 3]; 5];
        v[3] = [0.003, -0.004, 0.0];
        assert_eq!(fastest_particle(&v), Some((3, 0.005)));
        assert_eq!(fastest_particle(&[]), None);
    }

    #[test]
    fn the_counter_tolerates_non_finite_positions() {
        let mesh = sheet();
        let mut x = mesh.positions().to_vec();
        x[60] = [f32::NAN, 0.0, 0.0];
        assert_eq!(count_crossings(&mesh, &x).count, 0);
    }
}
