//! Particle-triangle self-collision that preserves layer order.
//!
//! Candidates (a particle near a triangle it is not a vertex of) are gathered once per
//! frame with a margin that covers the frame's motion. Each candidate remembers on which
//! side of the triangle the particle was at gathering time, and every substep keeps the
//! particle at least `thickness` on that side, so a flap that starts above a layer stays
//! above it even if one substep would carry it through.
//!
//! Edge-edge candidates (two mesh edges with no common vertex or neighbour whose closest
//! points are inside both) do the same for the common normal of the two edges: on the
//! napkin's 2.6 cm triangles, two layers crossing at an angle (a pile, a second fold)
//! otherwise pass edges through each other's triangles with every vertex clear.

use super::grid::Grid;
use super::untangle::Untangle;
use crate::math::{V3, add, axpy, cross, dot, norm, norm2, scale, sub};

#[derive(Debug, Clone, Copy)]
pub(crate) struct Candidate {
    p: u32,
    t: [u32; 3],
    side: f32,
    /// The side was reversed by the intersection analysis: the particle went through
    /// the triangle's layer and is pushed back (at most `untangle_step` per pass).
    reverse: bool,
    /// A pair across a tight fold of the cloth itself (the particle shares a mesh edge
    /// with a vertex of the triangle; kept only with `contact.crease_reach`): pushed
    /// apart but frictionless. On a mesh whose crease loop is one edge wide, friction
    /// there holds the loop open as a wall instead of letting the layers settle.
    frictionless: bool,
}

#[derive(Debug, Default)]
pub(crate) struct SelfCollision {
    pub grid: Grid,
    pub candidates: Vec<Candidate>,
    /// Contacts that were active in the last projection pass.
    pub active: u32,
    /// Positions when the candidates were gathered.
    built_at: Vec<V3>,
    /// Per particle, the slack (m) of the gathering (see [`SelfCollision::refresh`]).
    slack_of: Vec<f32>,
    valid: bool,
    /// Contacts pushed apart in the last projection pass, for velocity-level friction.
    contacts: Vec<SelfContact>,
    /// Mesh edges, for edge-edge contacts; empty until [`SelfCollision::set_edges`].
    edges: Vec<[u32; 2]>,
    /// The edges are strictly sorted (then candidates in index order are in edge order).
    edges_sorted: bool,
    /// Per edge, its grown box; the strips that pair the boxes, and the candidates found
    /// with their index pair (reused by every gathering).
    edge_boxes: Vec<(V3, V3)>,
    edge_strips: EdgeStrips,
    edge_found: Vec<(u64, EdgeCandidate)>,
    /// The counting sort of the candidates: per edge, its start; per candidate, its key.
    edge_bucket: Vec<u32>,
    edge_keys: Vec<u64>,
    /// Edge-edge candidates of the current list.
    pub edge_candidates: Vec<EdgeCandidate>,
    /// The last intersection analysis; gathering reverses the sides it says to.
    pub untangle: Untangle,
    /// Crease-aware exclusion (`contact.crease_reach`): rest positions and the rest
    /// distance under which near-neighbour pairs are skipped. `None` skips them all.
    crease: Option<(Vec<V3>, f32)>,
}

/// Two mesh edges near each other, with the gathering-time unit normal `n0` of both
/// (`e x f`) and the side of `f` along it `e` was on.
#[derive(Debug, Clone, Copy)]
pub(crate) struct EdgeCandidate {
    e: [u32; 2],
    f: [u32; 2],
    n0: V3,
    side: f32,
}

/// An active particle-triangle contact: barycentric weights of the contact point, the
/// normal towards the particle, the push-out depth (m) and the effective inverse mass.
#[derive(Debug, Clone, Copy)]
struct SelfContact {
    p: u32,
    t: [u32; 3],
    b: [f32; 3],
    n: V3,
    pen: f32,
    denom: f32,
}

/// What [`SelfCollision::project`] computes from a triangle's vertices alone, kept for
/// the triangle's next candidate while no contact has moved anything.
#[derive(Debug, Clone, Copy)]
struct TriangleTerms {
    t: [u32; 3],
    a: V3,
    e0: V3,
    e1: V3,
    nn: V3,
    len: f32,
    d00: f32,
    d01: f32,
    d11: f32,
}

impl TriangleTerms {
    /// Terms of no triangle (no mesh has a particle `u32::MAX` three times over).
    const NONE: Self = Self {
        t: [u32::MAX; 3],
        a: [0.0; 3],
        e0: [0.0; 3],
        e1: [0.0; 3],
        nn: [0.0; 3],
        len: 0.0,
        d00: 0.0,
        d01: 0.0,
        d11: 0.0,
    };

    #[inline(always)]
    fn new(t: [u32; 3], a: V3, b: V3, c: V3) -> Self {
        let e0 = sub(b, a);
        let e1 = sub(c, a);
        let nn = cross(e0, e1);
        Self {
            t,
            a,
            e0,
            e1,
            nn,
            len: norm(nn),
            d00: dot(e0, e0),
            d01: dot(e0, e1),
            d11: dot(e1, e1),
        }
    }
}

/// How reversed contacts (see [`Candidate::reverse`]) are projected: from up to `depth`
/// (m) on the wrong side, by at most `step` (m) per pass.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Reverse {
    pub depth: f32,
    pub step: f32,
}

/// The largest move of one vertex by one contact's correction, in penetrations. 1 (no
/// vertex further than the penetration) left held stacks in second folds pressed into
/// the layer under them (`fo_h_to_fo_h2_pp_cm` kept moving; 10 of 18 scenarios passed);
/// 3 gives the scenario suite's results without the cap (11 of 18) and bounds the fling
/// of a free vertex of a mostly held triangle (generate's `14_2PM_2PCM_02`, which threw a
/// particle 240 m and diverged).
const MAX_PUSH: f32 = 3.0;

/// Barycentric coordinates of tolerance: projections this far outside a triangle still
/// count, so a particle over a shared edge is caught by both triangles.
const BARY_TOLERANCE: f32 = 0.02;

impl SelfCollision {
    pub fn with_capacity(n: usize) -> Self {
        Self {
            grid: Grid::with_capacity(n),
            candidates: Vec::with_capacity(4 * n),
            active: 0,
            built_at: Vec::with_capacity(n),
            valid: false,
            contacts: Vec::with_capacity(n),
            ..Self::default()
        }
    }

    /// Enables edge-edge contacts for the mesh `edges`: two sheets
    /// crossing at an angle can pass an edge through a triangle while every vertex stays
    /// clear of the other sheet's triangles, which particle-triangle contacts miss.
    pub fn set_edges(&mut self, edges: &[[u32; 2]]) {
        self.edges = edges.to_vec();
        self.edges_sorted = edges.windows(2).all(|w| w[0] < w[1]);
    }

    /// Near-neighbour pairs are skipped only when their closest points lie within
    /// `reach` (m) of each other in the `rest` positions (see `contact.crease_reach`).
    pub fn set_crease(&mut self, rest: &[V3], reach: f32) {
        self.crease = Some((rest.to_vec(), reach));
    }

    /// Makes the next [`SelfCollision::refresh`] gather again (the intersection analysis
    /// changed which sides to keep).
    pub fn invalidate(&mut self) {
        self.valid = false;
    }

    /// Keeps the candidate list valid for the coming frame, gathering again only when it
    /// may have gone stale (a Verlet list with a slack per particle). Each particle `i`
    /// gets a slack `s_i = skin / 2 + m_i` at gathering time, where `m_i = 2 |v_i - mean v|
    /// dt` (capped at `max_motion`) is what it may move relative to the cloth's mean
    /// motion in the coming frame; a pair is gathered within `contact_reach + s_p + s_q`.
    /// The list then stays complete while every particle's displacement relative to the
    /// mean one, plus its coming motion, is within its own slack: the pair's relative
    /// motion is at most the sum of the two. A rigid drop needs no rebuild, and one fast
    /// corner widens only its own pairs (a single slack for all, the largest, made two
    /// thirds of the candidates of a manipulation pairs more than 15 mm apart).
    /// Returns true if it gathered.
    #[allow(clippy::too_many_arguments)]
    pub fn refresh(
        &mut self,
        x: &[V3],
        v: &[V3],
        tris: &[[u32; 3]],
        contact_reach: f32,
        skin: f32,
        dt: f32,
        max_motion: f32,
        are_neighbours: impl Fn(u32, u32) -> bool,
    ) -> bool {
        let n = x.len().max(1) as f32;
        let mean = |f: &dyn Fn(usize) -> V3| {
            let mut m = [0.0f32; 3];
            for i in 0..x.len() {
                m = add(m, f(i));
            }
            scale(m, 1.0 / n)
        };
        let vmean = mean(&|i| v[i]);
        let motion = |i: usize| (2.0 * norm(sub(v[i], vmean)) * dt).min(max_motion);
        if self.valid && self.built_at.len() == x.len() && self.slack_of.len() == x.len() {
            let built = &self.built_at;
            let dmean = mean(&|i| sub(x[i], built[i]));
            // NaN fails the test and forces a gather, which then finds nothing.
            let stale = (0..x.len()).any(|i| {
                let drift = norm(sub(sub(x[i], built[i]), dmean));
                (drift + motion(i))
                    .partial_cmp(&self.slack_of[i])
                    .is_none_or(|o| o.is_gt())
            });
            if !stale {
                return false;
            }
        }
        let mut slack = std::mem::take(&mut self.slack_of);
        slack.clear();
        slack.extend((0..x.len()).map(|i| 0.5 * skin + motion(i)));
        // Cells as large as a pair of resting particles needs: fast particles widen
        // the query boxes, not the cells (large cells enumerate more particles).
        let least = slack.iter().copied().fold(f32::INFINITY, f32::min);
        let cell = contact_reach + 2.0 * least;
        self.gather_in(x, v, tris, contact_reach, &slack, cell, are_neighbours);
        self.slack_of = slack;
        self.built_at.clear();
        self.built_at.extend_from_slice(x);
        self.valid = x.iter().flatten().all(|c| c.is_finite());
        true
    }

    /// Rebuilds the candidate list with one `reach` for every pair and grid cells of at
    /// least `cell` (tests; the solver gathers through [`SelfCollision::refresh`]).
    #[cfg(test)]
    pub fn gather(
        &mut self,
        x: &[V3],
        v: &[V3],
        tris: &[[u32; 3]],
        reach: f32,
        cell: f32,
        are_neighbours: impl Fn(u32, u32) -> bool,
    ) {
        let slack = vec![0.0; x.len()];
        self.gather_in(x, v, tris, reach, &slack, cell, are_neighbours);
    }

    /// Rebuilds the candidate list: particle-triangle pairs within `reach + s_p + s_t`
    /// (`reach` is thickness + margin, `s_t` the largest `slack` of the triangle's
    /// vertices), on grid cells of at least `cell`. Particles sharing an edge with a
    /// vertex of the triangle are skipped (`are_neighbours`): the stretch and bending
    /// constraints already keep them apart, and at a tight crease a thickness push between
    /// them fights the stretch constraints.
    #[allow(clippy::too_many_arguments)]
    fn gather_in(
        &mut self,
        x: &[V3],
        v: &[V3],
        tris: &[[u32; 3]],
        reach: f32,
        slack: &[f32],
        cell: f32,
        are_neighbours: impl Fn(u32, u32) -> bool,
    ) {
        self.candidates.clear();
        let most = slack.iter().copied().fold(0.0f32, f32::max);
        if !self.grid.build(x, cell.max(reach)) {
            return;
        }
        for t in tris {
            let (a, b, c) = (x[t[0] as usize], x[t[1] as usize], x[t[2] as usize]);
            let st = slack[t[0] as usize]
                .max(slack[t[1] as usize])
                .max(slack[t[2] as usize]);
            let tlo = [0, 1, 2].map(|k| a[k].min(b[k]).min(c[k]));
            let thi = [0, 1, 2].map(|k| a[k].max(b[k]).max(c[k]));
            let wide = reach + st + most;
            let lo = tlo.map(|l| l - wide);
            let hi = thi.map(|h| h + wide);
            let n = cross(sub(b, a), sub(c, a));
            let nlen = norm(n);
            let cands = &mut self.candidates;
            let untangle = &self.untangle;
            let crease = &self.crease;
            self.grid.for_each_in_box(lo, hi, |p| {
                let xp = x[p as usize];
                let r = reach + st + slack[p as usize];
                if xp[0] < tlo[0] - r
                    || xp[0] > thi[0] + r
                    || xp[1] < tlo[1] - r
                    || xp[1] > thi[1] + r
                    || xp[2] < tlo[2] - r
                    || xp[2] > thi[2] + r
                {
                    return;
                }
                let d = dot(sub(xp, a), n);
                // |n| * r: the plane-distance prefilter compares unnormalised distances.
                if d.abs() > nlen * r || p == t[0] || p == t[1] || p == t[2] {
                    return;
                }
                let near = || {
                    are_neighbours(p, t[0]) || are_neighbours(p, t[1]) || are_neighbours(p, t[2])
                };
                // Cheap exclusion first unless the analysis may reverse the pair or
                // the exclusion depends on where the closest point is.
                if !untangle.tangled && crease.is_none() && near() {
                    return;
                }
                let (q, bary) = closest_on_triangle_bary(xp, a, b, c);
                if norm2(sub(xp, q)) >= r * r {
                    return;
                }
                // A pair the analysis reverses is pushed apart even between near
                // neighbours: that is where a tight fold passed through itself.
                let reverse = untangle.reverses(&[p], t);
                let close_at_rest = || {
                    crease.as_ref().is_none_or(|(rest, r)| {
                        let mut qr = [0.0f32; 3];
                        for (k, &i) in t.iter().enumerate() {
                            axpy(&mut qr, bary[k], rest[i as usize]);
                        }
                        norm2(sub(rest[p as usize], qr)) < r * r
                    })
                };
                let near = near();
                if !reverse && near && close_at_rest() {
                    return;
                }
                let side = if d.abs() > 1e-12 {
                    d.signum()
                } else {
                    // In the plane: it came from the side opposite to its motion.
                    let (va, vb, vc) = (v[t[0] as usize], v[t[1] as usize], v[t[2] as usize]);
                    let vt = scale(add(add(va, vb), vc), 1.0 / 3.0);
                    let rel = dot(sub(v[p as usize], vt), n);
                    if rel > 0.0 { -1.0 } else { 1.0 }
                };
                let side = if reverse { -side } else { side };
                cands.push(Candidate {
                    p,
                    t: *t,
                    side,
                    reverse,
                    frictionless: near,
                });
            });
        }
        self.gather_edges(x, reach, slack, &are_neighbours);
    }

    /// Edge-edge candidates: pairs of edges sharing no vertex and no mesh neighbour whose
    /// closest points are interior to both and within `reach + s_e + s_f` (`s` the larger
    /// `slack` of an edge's two ends). The pairs come from the edges' boxes, each grown by
    /// `reach / 2` and its own slack: a fast edge widens only its own box, and every pair
    /// of overlapping boxes is looked at once (a query of the particle grid around every
    /// edge, with the largest slack for all, cost three quarters of a gathering). The
    /// boxes are cut into strips across the cloth's second longest extent, each strip
    /// sorted and swept along the longest one (see [`EdgeStrips`]).
    fn gather_edges(
        &mut self,
        x: &[V3],
        reach: f32,
        slack: &[f32],
        are_neighbours: &impl Fn(u32, u32) -> bool,
    ) {
        self.edge_candidates.clear();
        let Self {
            edges,
            edges_sorted,
            edge_boxes: boxes,
            edge_strips: strips,
            edge_found: found,
            edge_bucket: bucket,
            edge_keys: keys,
            edge_candidates,
            crease,
            ..
        } = self;
        let pad_of = |e: &[u32; 2]| 0.5 * reach + slack[e[0] as usize].max(slack[e[1] as usize]);
        boxes.clear();
        boxes.extend(edges.iter().map(|e| {
            let (a, b) = (x[e[0] as usize], x[e[1] as usize]);
            let pad = pad_of(e);
            (
                [0, 1, 2].map(|k| a[k].min(b[k]) - pad),
                [0, 1, 2].map(|k| a[k].max(b[k]) + pad),
            )
        }));
        found.clear();
        strips.for_each_overlap(boxes, |p, q| {
            let (i, k) = if p < q { (p, q) } else { (q, p) };
            let (e, f) = (edges[i as usize], edges[k as usize]);
            if e.iter().any(|v| f.contains(v)) {
                return;
            }
            // Near neighbours in the mesh: without the crease exclusion they are skipped
            // wherever their closest points are, so before those are computed.
            let near = e.iter().any(|&p| f.iter().any(|&q| are_neighbours(p, q)));
            if near && crease.is_none() {
                return;
            }
            let (a, b) = (x[e[0] as usize], x[e[1] as usize]);
            let (c, d) = (x[f[0] as usize], x[f[1] as usize]);
            let r = pad_of(&e) + pad_of(&f);
            let Some((s, t, diff)) = closest_interior(a, b, c, d) else {
                return;
            };
            if norm2(diff) >= r * r {
                return;
            }
            // Edge pairs are never reversed by untangling: at a crossing the crossing
            // edge passes through the layer, so it has no side to restore (reversing
            // them too made the drop worse, docs/physics.md).
            match crease {
                None if near => return,
                Some((rest, cr)) if near => {
                    let at = |g: [u32; 2], u: f32| {
                        let (g0, g1) = (rest[g[0] as usize], rest[g[1] as usize]);
                        add(g0, scale(sub(g1, g0), u))
                    };
                    if norm2(sub(at(e, s), at(f, t))) < *cr * *cr {
                        return;
                    }
                }
                _ => {}
            }
            let nn = cross(sub(b, a), sub(d, c));
            let l = norm(nn);
            if l.is_nan() || l <= 1e-9 {
                return;
            }
            let n0 = scale(nn, 1.0 / l);
            let dd = dot(diff, n0);
            if dd == 0.0 {
                return;
            }
            let c = EdgeCandidate {
                e,
                f,
                n0,
                side: dd.signum(),
            };
            found.push(((u64::from(i) << 32) | u64::from(k), c));
        });
        // In edge order, whatever order the strips found them in: for strictly sorted
        // edges (a mesh's) the order of `(e, f)` is that of the indices `(i, k)`, so a
        // counting sort by `i` and an insertion sort of each edge's few pairs by `k`.
        if !*edges_sorted {
            edge_candidates.extend(found.iter().map(|f| f.1));
            edge_candidates.sort_unstable_by_key(|c| (c.e, c.f));
            return;
        }
        let Some(&(_, fill)) = found.first() else {
            return;
        };
        bucket.clear();
        bucket.resize(edges.len() + 1, 0);
        for &(key, _) in found.iter() {
            bucket[(key >> 32) as usize + 1] += 1;
        }
        for i in 0..edges.len() {
            bucket[i + 1] += bucket[i];
        }
        edge_candidates.resize(found.len(), fill);
        keys.clear();
        keys.resize(found.len(), 0);
        for &(key, c) in found.iter() {
            let slot = &mut bucket[(key >> 32) as usize];
            let mut j = *slot as usize;
            *slot += 1;
            // Insert among the pairs of `i` placed so far: the slots before them hold
            // smaller keys (an earlier edge's, or 0 where not filled yet; `k > i >= 0`).
            keys[j] = key;
            edge_candidates[j] = c;
            while j > 0 && keys[j - 1] > key {
                keys.swap(j - 1, j);
                edge_candidates.swap(j - 1, j);
                j -= 1;
            }
        }
    }

    /// One pass over the edge-edge candidates: the closest points of the two edges are
    /// kept `thickness` apart along their common normal, on the side they were gathered
    /// on (a pair found more than `max_depth` on the wrong side is left alone).
    pub fn project_edges(&mut self, x: &mut [V3], w: &[f32], thickness: f32, max_depth: f32) {
        for c in &self.edge_candidates {
            let [ia, ib] = c.e.map(|i| i as usize);
            let [ic, id] = c.f.map(|i| i as usize);
            let (a, b, cc, d) = (x[ia], x[ib], x[ic], x[id]);
            let Some((s, t, diff)) = closest_interior(a, b, cc, d) else {
                continue;
            };
            let nn = cross(sub(b, a), sub(d, cc));
            let l = norm(nn);
            if l.is_nan() || l <= 1e-9 {
                continue;
            }
            // Keep the normal's orientation continuous with the gathering-time one.
            let mut n = scale(nn, 1.0 / l);
            if dot(n, c.n0) < 0.0 {
                n = scale(n, -1.0);
            }
            let n = scale(n, c.side);
            let dist = dot(diff, n);
            if dist >= thickness || dist < -max_depth {
                continue;
            }
            let (wa, wb, wc, wd) = (w[ia] * (1.0 - s), w[ib] * s, w[ic] * (1.0 - t), w[id] * t);
            let denom = wa * (1.0 - s) + wb * s + wc * (1.0 - t) + wd * t;
            if denom <= 0.0 {
                continue;
            }
            // As for particle-triangle contacts: no end moves further than MAX_PUSH
            // times the penetration, whatever the free ends' share of the effective mass.
            let pen = thickness - dist;
            let k = (pen / denom).min(MAX_PUSH * pen / wa.max(wb).max(wc).max(wd));
            axpy(&mut x[ia], wa * k, n);
            axpy(&mut x[ib], wb * k, n);
            axpy(&mut x[ic], -wc * k, n);
            axpy(&mut x[id], -wd * k, n);
        }
    }

    /// One Gauss-Seidel pass over the candidates (hard constraints, so no multipliers).
    ///
    /// A particle found more than `max_depth` on the wrong side is left alone: it either
    /// passed through during a violent frame or was classified on the wrong side, and
    /// dragging it back through the sheet would fight the stretch constraints. A pair
    /// the intersection analysis reversed is pushed back from up to `untangle.depth` on
    /// the wrong side, by at most `untangle.step` per pass, and takes no friction.
    pub fn project(
        &mut self,
        x: &mut [V3],
        w: &[f32],
        thickness: f32,
        max_depth: f32,
        untangle: Reverse,
    ) {
        let mut active = 0;
        self.contacts.clear();
        // The candidates of one triangle are consecutive (gathered triangle by
        // triangle), and two thirds of the tests find no contact: until a contact moves
        // something, the next candidate of the same triangle reads the same vertices, so
        // it reuses what they gave (the same operations on the same bits).
        let mut t = TriangleTerms::NONE;
        for c in &self.candidates {
            let (ip, [ia, ib, ic]) = (c.p as usize, c.t.map(|i| i as usize));
            if t.t != c.t {
                t = TriangleTerms::new(c.t, x[ia], x[ib], x[ic]);
            }
            let TriangleTerms {
                a, e0, e1, nn, len, ..
            } = t;
            if len.is_nan() || len <= 0.0 {
                continue;
            }
            let p = x[ip];
            let n = scale(nn, c.side / len);
            let ap = sub(p, a);
            let d = dot(ap, n);
            let depth = if c.reverse { untangle.depth } else { max_depth };
            if d >= thickness || d < -depth {
                continue;
            }
            // Barycentric coordinates of the projection onto the plane.
            let q = sub(ap, scale(n, d));
            let (d00, d01, d11) = (t.d00, t.d01, t.d11);
            let (d20, d21) = (dot(q, e0), dot(q, e1));
            let den = d00 * d11 - d01 * d01;
            // A sliver whose Gram determinant rounds to 0 has no barycentric coordinates
            // (0/0 would make every correction NaN).
            if den.is_nan() || den <= 0.0 {
                continue;
            }
            let bv = (d11 * d20 - d01 * d21) / den;
            let bw = (d00 * d21 - d01 * d20) / den;
            let bu = 1.0 - bv - bw;
            if bu < -BARY_TOLERANCE || bv < -BARY_TOLERANCE || bw < -BARY_TOLERANCE {
                continue;
            }
            let (bu, bv, bw) = (bu.max(0.0), bv.max(0.0), bw.max(0.0));
            let s = bu + bv + bw;
            let (bu, bv, bw) = (bu / s, bv / s, bw / s);
            let (wp, wa, wb, wc) = (w[ip], w[ia], w[ib], w[ic]);
            let denom = wp + wa * bu * bu + wb * bv * bv + wc * bw * bw;
            if denom <= 0.0 {
                continue;
            }
            active += 1;
            // The correction below moves the triangle's vertices.
            t = TriangleTerms::NONE;
            let pen = thickness - d;
            let pen = if c.reverse {
                pen.min(untangle.step)
            } else {
                pen
            };
            // No vertex moves further than MAX_PUSH times the penetration: with the
            // particle and two triangle vertices held (inverse mass 0), the free
            // vertex's share of the effective mass is `w bu^2` and the plain correction
            // `pen / bu` flung it metres away when `bu` was small. With free, equal
            // masses the largest share is 1, so this never binds.
            let k = (pen / denom).min(MAX_PUSH * pen / wp.max(wa * bu).max(wb * bv).max(wc * bw));
            axpy(&mut x[ip], wp * k, n);
            axpy(&mut x[ia], -wa * bu * k, n);
            axpy(&mut x[ib], -wb * bv * k, n);
            axpy(&mut x[ic], -wc * bw * k, n);
            if c.reverse || c.frictionless {
                continue;
            }
            self.contacts.push(SelfContact {
                p: c.p,
                t: c.t,
                b: [bu, bv, bw],
                n,
                pen,
                denom,
            });
        }
        self.active = active;
    }
}

impl SelfCollision {
    /// Coulomb friction between layers on the velocities, for the contacts of the last
    /// projection pass: the relative tangential velocity of the particle over the
    /// triangle's contact point is cancelled while it is within `mu * depth / h` (the
    /// normal velocity change of the push-out), else reduced by that much. This is what
    /// holds a folded flap on the layer under it; a position-level version scaled by the
    /// per-substep depth (a fraction of a millimetre for resting contact) let it slide.
    pub fn apply_friction(&self, v: &mut [V3], w: &[f32], inv_h: f32, mu: f32) {
        if mu <= 0.0 {
            return;
        }
        for c in &self.contacts {
            let (ip, [ia, ib, ic]) = (c.p as usize, c.t.map(|i| i as usize));
            let [bu, bv, bw] = c.b;
            let mut rel = v[ip];
            axpy(&mut rel, -bu, v[ia]);
            axpy(&mut rel, -bv, v[ib]);
            axpy(&mut rel, -bw, v[ic]);
            let rn = dot(rel, c.n);
            axpy(&mut rel, -rn, c.n);
            let s2 = norm2(rel);
            if s2 <= 0.0 {
                continue;
            }
            let s = s2.sqrt();
            let budget = mu * c.pen * inv_h;
            let k = if s <= budget { 1.0 } else { budget / s };
            // Relative velocity change -k * rel, shared by inverse mass.
            let f = k / c.denom;
            axpy(&mut v[ip], -w[ip] * f, rel);
            axpy(&mut v[ia], w[ia] * bu * f, rel);
            axpy(&mut v[ib], w[ib] * bv * f, rel);
            axpy(&mut v[ic], w[ic] * bw * f, rel);
        }
    }
}

/// The pairs of overlapping boxes, by strips and sweeps. The boxes are sorted along the
/// axis of the longest extent (by `f32::total_cmp`, then index; the order of the last
/// call is the start of an insertion sort, since boxes move little between two
/// gatherings), and cut into strips about one mean box wide across the second longest
/// extent: a box is in every strip it overlaps, and a pair is reported only in the strip
/// of the larger of its two low ends on that axis, which holds both. Each strip is swept
/// along the first axis. On a napkin lying flat a plain sweep along one axis looks at
/// every box in a band across the whole cloth; the strips look at a band a few boxes
/// long (`strip_pairs_are_those_of_an_all_pairs_search`).
#[derive(Debug, Default)]
struct EdgeStrips {
    /// The axis of the last sort, and per box in sorted order its key (the sort key's
    /// monotonic bits, then the box index).
    axis: Option<usize>,
    keys: Vec<u64>,
    /// Per strip, the start of its entries (a prefix sum).
    start: Vec<u32>,
    entries: Vec<StripEntry>,
    /// The overlapping pairs of the last sweep, in the order found.
    pairs: Vec<[u32; 2]>,
}

/// A box in a strip: its bounds, sweep axis first, the first strip it is in and its index.
#[derive(Debug, Clone, Copy)]
struct StripEntry {
    b: [f32; 6],
    first: u32,
    id: u32,
}

/// Strips at most (a cloth spread far along one axis).
const MAX_STRIPS: usize = 256;

/// Insertion-sort shifts allowed per box before the sort gives up on the last order.
const MAX_SHIFTS_PER_BOX: usize = 16;

/// `f32::total_cmp` order as an unsigned integer order.
#[inline]
fn total_order_bits(v: f32) -> u32 {
    let b = v.to_bits() as i32;
    (b ^ (((b >> 31) as u32) >> 1) as i32) as u32 ^ 0x8000_0000
}

impl EdgeStrips {
    /// Calls `f(p, q)` once for every pair of boxes that overlap (closed intervals on
    /// all three axes), and for some that do not; boxes with a NaN bound are skipped.
    fn for_each_overlap(&mut self, boxes: &[(V3, V3)], mut f: impl FnMut(u32, u32)) {
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for (l, h) in boxes {
            for k in 0..3 {
                lo[k] = lo[k].min(l[k]);
                hi[k] = hi[k].max(h[k]);
            }
        }
        if !lo.iter().chain(&hi).all(|c| c.is_finite()) {
            return;
        }
        let ext = [0, 1, 2].map(|k| hi[k] - lo[k]);
        let ax = if ext[0] >= ext[1] && ext[0] >= ext[2] {
            0
        } else if ext[1] >= ext[2] {
            1
        } else {
            2
        };
        let (ay, az) = {
            let (u, w) = ((ax + 1) % 3, (ax + 2) % 3);
            if ext[u] >= ext[w] { (u, w) } else { (w, u) }
        };
        self.sort(boxes, ax);
        // Strips about one mean box wide: a box is in two on average.
        let n = boxes.len().max(1) as f32;
        let mean = boxes.iter().map(|(l, h)| h[ay] - l[ay]).sum::<f32>() / n;
        let count = if mean > 0.0 && ext[ay] > 0.0 {
            ((ext[ay] / mean) as usize).clamp(1, MAX_STRIPS)
        } else {
            1
        };
        let inv = if count > 1 {
            count as f32 / ext[ay]
        } else {
            0.0
        };
        let strip = |v: f32| (((v - lo[ay]) * inv) as usize).min(count - 1);
        let Self {
            keys,
            start,
            entries,
            pairs,
            ..
        } = self;
        start.clear();
        start.resize(count + 1, 0);
        let usable = |(l, h): &(V3, V3)| !l.iter().chain(h).any(|c| c.is_nan());
        for &key in keys.iter() {
            let bx = &boxes[key as u32 as usize];
            if usable(bx) {
                for s in strip(bx.0[ay])..=strip(bx.1[ay]) {
                    start[s + 1] += 1;
                }
            }
        }
        for s in 0..count {
            start[s + 1] += start[s];
        }
        entries.clear();
        entries.resize(
            start[count] as usize,
            StripEntry {
                b: [0.0; 6],
                first: 0,
                id: 0,
            },
        );
        // Filled in sorted order, so every strip is sorted; `start[s]` is the cursor.
        for &key in keys.iter() {
            let id = key as u32;
            let (l, h) = boxes[id as usize];
            if !usable(&(l, h)) {
                continue;
            }
            let first = strip(l[ay]);
            let entry = StripEntry {
                b: [l[ax], h[ax], l[ay], h[ay], l[az], h[az]],
                first: first as u32,
                id,
            };
            for s in first..=strip(h[ay]) {
                entries[start[s] as usize] = entry;
                start[s] += 1;
            }
        }
        for s in (1..=count).rev() {
            start[s] = start[s - 1];
        }
        start[0] = 0;
        // The sweep writes every pair and keeps it by advancing the cursor on the
        // verdict, without a branch on it: about a third of the boxes a sweep meets
        // overlap, so a branch on the verdict is mispredicted most of the time.
        pairs.clear();
        for s in 0..count {
            let strip = &entries[start[s] as usize..start[s + 1] as usize];
            for (i, p) in strip.iter().enumerate() {
                let pb = &p.b;
                let rest = &strip[i + 1..];
                let m = rest.iter().take_while(|q| q.b[0] <= pb[1]).count();
                let mut n = pairs.len();
                pairs.resize(n + m, [0, 0]);
                for q in &rest[..m] {
                    let qb = &q.b;
                    let keep = (p.first.max(q.first) as usize == s)
                        & (qb[2] <= pb[3])
                        & (pb[2] <= qb[3])
                        & (qb[4] <= pb[5])
                        & (pb[4] <= qb[5]);
                    pairs[n] = [p.id, q.id];
                    n += usize::from(keep);
                }
                pairs.truncate(n);
            }
        }
        for &[p, q] in pairs.iter() {
            f(p, q);
        }
    }

    /// Sorts `keys` to the boxes' order along `ax` (low end by `f32::total_cmp`, then
    /// index), from the last order if it was along the same axis.
    fn sort(&mut self, boxes: &[(V3, V3)], ax: usize) {
        let key =
            |i: u32| (u64::from(total_order_bits(boxes[i as usize].0[ax])) << 32) | u64::from(i);
        let keys = &mut self.keys;
        if self.axis != Some(ax) || keys.len() != boxes.len() {
            keys.clear();
            keys.extend((0..boxes.len() as u32).map(key));
            keys.sort_unstable();
            self.axis = Some(ax);
            return;
        }
        for k in keys.iter_mut() {
            *k = key(*k as u32);
        }
        let mut budget = MAX_SHIFTS_PER_BOX * keys.len();
        for i in 1..keys.len() {
            let k = keys[i];
            let mut j = i;
            while j > 0 && keys[j - 1] > k {
                keys[j] = keys[j - 1];
                j -= 1;
            }
            keys[j] = k;
            budget = budget.saturating_sub(i - j);
            if budget == 0 {
                keys.sort_unstable();
                return;
            }
        }
    }
}

/// Closest points `a + s (b - a)` and `c + t (d - c)` of two segments and their
/// difference, if both lie strictly inside their segments (otherwise a vertex is closest,
/// which particle-triangle contacts handle) and the segments are not parallel.
#[inline(always)]
fn closest_interior(a: V3, b: V3, c: V3, d: V3) -> Option<(f32, f32, V3)> {
    let d1 = sub(b, a);
    let d2 = sub(d, c);
    let r = sub(a, c);
    let (aa, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    let cc = dot(d1, r);
    let bb = dot(d1, d2);
    let denom = aa * e - bb * bb;
    if denom.is_nan() || denom <= 1e-12 * aa * e {
        return None;
    }
    let (sn, tn) = (bb * f - cc * e, aa * f - bb * cc);
    // The same verdict as the test below, without the divisions, for most pairs (an end
    // is closest): `denom > 0` here and rounding is monotonic, so `sn <= 0` gives
    // `s <= 0` and `sn >= denom` gives `s >= 1` (a NaN passes on to the test).
    if sn <= 0.0 || sn >= denom || tn <= 0.0 || tn >= denom {
        return None;
    }
    let s = sn / denom;
    let t = tn / denom;
    if !(s > 0.0 && s < 1.0 && t > 0.0 && t < 1.0) {
        return None;
    }
    let p = add(a, scale(d1, s));
    let q = add(c, scale(d2, t));
    Some((s, t, sub(p, q)))
}

/// Closest point to `p` on triangle `abc` (Ericson, Real-Time Collision Detection 5.1.5).
#[cfg(test)]
pub(crate) fn closest_on_triangle(p: V3, a: V3, b: V3, c: V3) -> V3 {
    closest_on_triangle_bary(p, a, b, c).0
}

/// [`closest_on_triangle`] and its barycentric weights on `a`, `b`, `c`.
pub(crate) fn closest_on_triangle_bary(p: V3, a: V3, b: V3, c: V3) -> (V3, [f32; 3]) {
    let ab = sub(b, a);
    let ac = sub(c, a);
    let ap = sub(p, a);
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, [1.0, 0.0, 0.0]);
    }
    let bp = sub(p, b);
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, [0.0, 1.0, 0.0]);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (add(a, scale(ab, v)), [1.0 - v, v, 0.0]);
    }
    let cp = sub(p, c);
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, [0.0, 0.0, 1.0]);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (add(a, scale(ac, w)), [1.0 - w, 0.0, w]);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (add(b, scale(sub(c, b), w)), [0.0, 1.0 - w, w]);
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (add(a, add(scale(ab, v), scale(ac, w))), [1.0 - v - w, v, w])
}

/// Smallest distance between particles that are not mesh neighbours, among pairs closer
/// than `reach`; `f32::INFINITY` if there is none. Uses `grid`, rebuilt here.
pub(crate) fn min_gap(
    grid: &mut Grid,
    x: &[V3],
    reach: f32,
    are_neighbours: impl Fn(u32, u32) -> bool,
) -> f32 {
    if !grid.build(x, reach) {
        return f32::NAN;
    }
    let mut best = f32::INFINITY;
    for (i, &p) in x.iter().enumerate() {
        let lo = [p[0] - reach, p[1] - reach, p[2] - reach];
        let hi = [p[0] + reach, p[1] + reach, p[2] + reach];
        grid.for_each_in_box(lo, hi, |j| {
            if (j as usize) <= i {
                return;
            }
            let d2 = norm2(sub(x[j as usize], p));
            if d2 < reach * reach && d2.sqrt() < best && !are_neighbours(i as u32, j) {
                best = d2.sqrt();
            }
        });
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    const NO_REVERSE: Reverse = Reverse {
        depth: 0.0,
        step: 0.0,
    };

    /// The reference: [`closest_interior`] as it was before its division-free rejection.
    fn closest_interior_by_division(a: V3, b: V3, c: V3, d: V3) -> Option<(f32, f32, V3)> {
        let d1 = sub(b, a);
        let d2 = sub(d, c);
        let r = sub(a, c);
        let (aa, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
        let cc = dot(d1, r);
        let bb = dot(d1, d2);
        let denom = aa * e - bb * bb;
        if denom.is_nan() || denom <= 1e-12 * aa * e {
            return None;
        }
        let s = (bb * f - cc * e) / denom;
        let t = (aa * f - bb * cc) / denom;
        if !(s > 0.0 && s < 1.0 && t > 0.0 && t < 1.0) {
            return None;
        }
        let p = add(a, scale(d1, s));
        let q = add(c, scale(d2, t));
        Some((s, t, sub(p, q)))
    }

    /// The reference: [`SelfCollision::project`] as it was before it kept a triangle's
    /// terms for the triangle's next candidate (every candidate from its own vertices).
    fn project_each_from_its_vertices(
        sc: &mut SelfCollision,
        x: &mut [V3],
        w: &[f32],
        thickness: f32,
        max_depth: f32,
        untangle: Reverse,
    ) {
        let mut active = 0;
        sc.contacts.clear();
        for c in &sc.candidates {
            let (ip, [ia, ib, ic]) = (c.p as usize, c.t.map(|i| i as usize));
            let (p, a, b, cc) = (x[ip], x[ia], x[ib], x[ic]);
            let e0 = sub(b, a);
            let e1 = sub(cc, a);
            let nn = cross(e0, e1);
            let len = norm(nn);
            if len.is_nan() || len <= 0.0 {
                continue;
            }
            let n = scale(nn, c.side / len);
            let ap = sub(p, a);
            let d = dot(ap, n);
            let depth = if c.reverse { untangle.depth } else { max_depth };
            if d >= thickness || d < -depth {
                continue;
            }
            let q = sub(ap, scale(n, d));
            let (d00, d01, d11) = (dot(e0, e0), dot(e0, e1), dot(e1, e1));
            let (d20, d21) = (dot(q, e0), dot(q, e1));
            let den = d00 * d11 - d01 * d01;
            if den.is_nan() || den <= 0.0 {
                continue;
            }
            let bv = (d11 * d20 - d01 * d21) / den;
            let bw = (d00 * d21 - d01 * d20) / den;
            let bu = 1.0 - bv - bw;
            if bu < -BARY_TOLERANCE || bv < -BARY_TOLERANCE || bw < -BARY_TOLERANCE {
                continue;
            }
            let (bu, bv, bw) = (bu.max(0.0), bv.max(0.0), bw.max(0.0));
            let s = bu + bv + bw;
            let (bu, bv, bw) = (bu / s, bv / s, bw / s);
            let (wp, wa, wb, wc) = (w[ip], w[ia], w[ib], w[ic]);
            let denom = wp + wa * bu * bu + wb * bv * bv + wc * bw * bw;
            if denom <= 0.0 {
                continue;
            }
            active += 1;
            let pen = thickness - d;
            let pen = if c.reverse {
                pen.min(untangle.step)
            } else {
                pen
            };
            let k = (pen / denom).min(MAX_PUSH * pen / wp.max(wa * bu).max(wb * bv).max(wc * bw));
            axpy(&mut x[ip], wp * k, n);
            axpy(&mut x[ia], -wa * bu * k, n);
            axpy(&mut x[ib], -wb * bv * k, n);
            axpy(&mut x[ic], -wc * bw * k, n);
            if c.reverse || c.frictionless {
                continue;
            }
            sc.contacts.push(SelfContact {
                p: c.p,
                t: c.t,
                b: [bu, bv, bw],
                n,
                pen,
                denom,
            });
        }
        sc.active = active;
    }

    /// A small deterministic generator (xorshift) for the randomised comparisons.
    struct Xs(u64);
    impl Xs {
        fn next(&mut self) -> u64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            self.0
        }
        /// Uniform in `[-1, 1)`.
        fn unit(&mut self) -> f32 {
            (self.next() >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        }
    }

    /// The division-free rejection of `closest_interior` changes no verdict and no bit:
    /// random segment pairs, nearly parallel ones, touching ends, degenerate ones and
    /// non-finite coordinates give what the division first gave.
    #[test]
    fn closest_interior_equals_the_division_first_version() {
        let mut rng = Xs(0x9e37_79b9_7f4a_7c15);
        let v3 = |rng: &mut Xs, s: f32| [rng.unit() * s, rng.unit() * s, rng.unit() * s];
        let (mut some, mut none) = (0, 0);
        for k in 0..200_000 {
            let a = v3(&mut rng, 0.05);
            let b = match k % 5 {
                // Degenerate and tiny segments.
                0 => a,
                1 => add(a, v3(&mut rng, 1e-6)),
                _ => add(a, v3(&mut rng, 0.03)),
            };
            let c = add(a, v3(&mut rng, 0.02));
            let d = match k % 7 {
                // Nearly parallel to `a`-`b`, shifted.
                0 => add(c, add(sub(b, a), v3(&mut rng, 1e-5))),
                // Sharing an end.
                1 => b,
                2 => [f32::NAN, c[1], c[2]],
                3 => [f32::INFINITY, c[1], c[2]],
                _ => add(c, v3(&mut rng, 0.03)),
            };
            let old = closest_interior_by_division(a, b, c, d);
            let new = closest_interior(a, b, c, d);
            let bits = |r: Option<(f32, f32, V3)>| {
                r.map(|(s, t, v)| [s, t, v[0], v[1], v[2]].map(f32::to_bits))
            };
            assert_eq!(bits(old), bits(new), "{a:?} {b:?} {c:?} {d:?}");
            if old.is_some() { some += 1 } else { none += 1 }
        }
        assert!(
            some > 10_000 && none > 10_000,
            "{some} interior, {none} not"
        );
    }

    /// Keeping a triangle's terms for its next candidate changes no bit: two random,
    /// crumpled sheets 2 mm apart (about 1,500 candidates per round, most sharing their
    /// triangle with the one before, about 5 % in contact; held vertices, reversed pairs,
    /// a collapsed triangle), three passes each, against the version that computed every
    /// candidate from its vertices.
    #[test]
    fn triangle_terms_kept_between_candidates_change_no_bit() {
        let mut rng = Xs(0x2545_f491_4f6c_dd1d);
        let side = 7usize;
        let per = side * side;
        let mut tris = Vec::new();
        for layer in 0..2 {
            let o = (layer * per) as u32;
            for r in 0..side - 1 {
                for c in 0..side - 1 {
                    let i = o + (r * side + c) as u32;
                    let s = side as u32;
                    tris.push([i, i + 1, i + s]);
                    tris.push([i + 1, i + s + 1, i + s]);
                }
            }
        }
        let (mut contacts, mut tests, mut shared) = (0usize, 0usize, 0usize);
        for round in 0..300u32 {
            let mut x: Vec<V3> = (0..2 * per)
                .map(|i| {
                    let (layer, k) = (i / per, i % per);
                    let (r, c) = ((k / side) as f32, (k % side) as f32);
                    [
                        0.01 * c + 0.002 * rng.unit(),
                        0.01 * r + 0.002 * rng.unit(),
                        0.002 * layer as f32 + 0.001 * rng.unit(),
                    ]
                })
                .collect();
            if round.is_multiple_of(10) {
                // A collapsed triangle: all three vertices in one point.
                x[1] = x[0];
                x[side] = x[0];
            }
            let v: Vec<V3> = (0..x.len()).map(|_| [0.0, 0.0, 0.1 * rng.unit()]).collect();
            let w: Vec<f32> = (0..x.len())
                .map(|_| {
                    if rng.next().is_multiple_of(6) {
                        0.0
                    } else {
                        1.0 + rng.unit() * 0.5
                    }
                })
                .collect();
            let mut sc = SelfCollision::with_capacity(x.len());
            sc.gather(&x, &v, &tris, 0.006, 0.01, |a, b| a == b);
            for (k, c) in sc.candidates.iter_mut().enumerate() {
                c.reverse = k.is_multiple_of(11);
                c.frictionless = k.is_multiple_of(13);
            }
            shared += sc
                .candidates
                .windows(2)
                .filter(|p| p[0].t == p[1].t)
                .count();
            // Carried a little, as a substep would.
            for p in &mut x {
                for c in p.iter_mut() {
                    *c += 0.001 * rng.unit();
                }
            }
            let reverse = Reverse {
                depth: 0.02,
                step: 0.0005,
            };
            let mut reference = SelfCollision {
                candidates: sc.candidates.clone(),
                ..SelfCollision::default()
            };
            let mut xr = x.clone();
            for _ in 0..3 {
                sc.project(&mut x, &w, 0.003, 0.006, reverse);
                project_each_from_its_vertices(&mut reference, &mut xr, &w, 0.003, 0.006, reverse);
                let bits = |x: &[V3]| x.iter().flatten().map(|c| c.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&x), bits(&xr), "round {round}");
                assert_eq!(sc.active, reference.active);
                assert_eq!(sc.contacts.len(), reference.contacts.len());
                for (a, b) in sc.contacts.iter().zip(&reference.contacts) {
                    assert_eq!((a.p, a.t), (b.p, b.t));
                    let f = |c: &SelfContact| {
                        [
                            c.b[0], c.b[1], c.b[2], c.n[0], c.n[1], c.n[2], c.pen, c.denom,
                        ]
                        .map(f32::to_bits)
                    };
                    assert_eq!(f(a), f(b));
                }
                contacts += sc.active as usize;
                tests += sc.candidates.len();
            }
        }
        // The comparison saw what the solver sees: shared triangles and contacts.
        assert!(
            shared * 2 > tests / 3,
            "{shared} of {tests} share a triangle"
        );
        assert!(contacts * 25 > tests, "{contacts} of {tests}");
    }

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
        let q = closest_on_triangle([0.2, 0.2, 1.0], a, b, c);
        assert!(norm(sub(q, [0.2, 0.2, 0.0])) < 1e-6, "{q:?}");
        assert_eq!(closest_on_triangle([-1.0, -1.0, 0.0], a, b, c), a);
        assert_eq!(
            closest_on_triangle([0.5, -1.0, 0.0], a, b, c),
            [0.5, 0.0, 0.0]
        );
    }

    /// The sort and sweep finds exactly the edge pairs a test of every pair finds, with a
    /// different slack per particle, on an 8 x 8 sheet folded over itself and perturbed.
    #[test]
    fn swept_edge_pairs_are_those_of_an_all_pairs_search() {
        let (rows, cols, h) = (8usize, 8usize, 0.026f32);
        let mut x = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                let wob = ((r * 7 + c * 13) % 11) as f32 * 0.0007;
                let (px, pz) = if c < 4 {
                    (c as f32 * h, 0.0)
                } else {
                    ((7 - c) as f32 * h + 0.3 * h, 0.004 + wob)
                };
                x.push([px + wob, r as f32 * h + 0.3 * wob, pz + wob]);
            }
        }
        let id = |r: usize, c: usize| (r * cols + c) as u32;
        let mut edges = Vec::new();
        for r in 0..rows {
            for c in 0..cols {
                if c + 1 < cols {
                    edges.push([id(r, c), id(r, c + 1)]);
                }
                if r + 1 < rows {
                    edges.push([id(r, c), id(r + 1, c)]);
                }
                if r + 1 < rows && c + 1 < cols {
                    edges.push([id(r, c), id(r + 1, c + 1)]);
                }
            }
        }
        edges.sort_unstable();
        let slack: Vec<f32> = (0..x.len()).map(|i| 0.001 * (i % 5) as f32).collect();
        let reach = 0.008;
        let mut sc = SelfCollision::with_capacity(x.len());
        sc.set_edges(&edges);
        sc.gather_edges(&x, reach, &slack, &|a: u32, b: u32| a == b);
        let found: Vec<([u32; 2], [u32; 2])> =
            sc.edge_candidates.iter().map(|c| (c.e, c.f)).collect();
        let pad = |e: [u32; 2]| 0.5 * reach + slack[e[0] as usize].max(slack[e[1] as usize]);
        let mut all = Vec::new();
        for (i, &e) in edges.iter().enumerate() {
            for &f in &edges[i + 1..] {
                if e.iter().any(|v| f.contains(v)) {
                    continue;
                }
                let [a, b, c, d] = [e[0], e[1], f[0], f[1]].map(|k| x[k as usize]);
                let Some((_, _, diff)) = closest_interior(a, b, c, d) else {
                    continue;
                };
                let l = norm(cross(sub(b, a), sub(d, c)));
                let r = pad(e) + pad(f);
                if norm2(diff) < r * r && l > 1e-9 && dot(diff, cross(sub(b, a), sub(d, c))) != 0.0
                {
                    all.push((e, f));
                }
            }
        }
        all.sort_unstable();
        assert!(
            all.len() > 20,
            "a folded sheet has edge pairs: {}",
            all.len()
        );
        assert_eq!(found, all);
        // Unsorted edges: the same pairs, in edge order all the same.
        let mut reversed = edges.clone();
        reversed.reverse();
        sc.set_edges(&reversed);
        sc.gather_edges(&x, reach, &slack, &|a: u32, b: u32| a == b);
        let again: Vec<([u32; 2], [u32; 2])> = sc
            .edge_candidates
            .iter()
            .map(|c| (c.e.min(c.f), c.e.max(c.f)))
            .collect();
        let mut sorted = again.clone();
        sorted.sort_unstable();
        assert_eq!(again.len(), all.len());
        assert_eq!(sorted, all);
    }

    /// The strips report every pair of overlapping boxes exactly once, whatever the boxes'
    /// sizes (from points to a third of the cloth), with NaN boxes and flat extents, and
    /// their sort from the last call's order equals a fresh sort.
    #[test]
    fn strip_pairs_are_those_of_an_all_pairs_search() {
        let mut rng = Xs(0x2545_f491_4f6c_dd1d);
        let mut strips = EdgeStrips::default();
        for round in 0..60 {
            let n = 1 + (rng.next() % 300) as usize;
            let flat = round % 4 == 1;
            let boxes: Vec<(V3, V3)> = (0..n)
                .map(|i| {
                    let c = [rng.unit() * 0.25, rng.unit() * 0.25, rng.unit() * 0.02];
                    let size = match i % 9 {
                        0 => 0.0,
                        1 => 0.08,
                        _ => 0.01 + 0.02 * rng.unit().abs(),
                    };
                    let mut h = [0, 1, 2].map(|_| size * rng.unit().abs());
                    if flat {
                        h[2] = 0.0;
                    }
                    let mut lo = [0, 1, 2].map(|k| c[k] - h[k]);
                    if flat {
                        lo[2] = 0.0;
                    }
                    if round % 5 == 2 && i % 37 == 5 {
                        lo[1] = f32::NAN;
                    }
                    let hi = [0, 1, 2].map(|k| if flat && k == 2 { 0.0 } else { c[k] + h[k] });
                    (lo, hi)
                })
                .collect();
            let overlap = |p: usize, q: usize| {
                let ((pl, ph), (ql, qh)) = (boxes[p], boxes[q]);
                (0..3).all(|k| pl[k] <= qh[k] && ql[k] <= ph[k])
            };
            let mut found = Vec::new();
            strips.for_each_overlap(&boxes, |p, q| {
                if overlap(p as usize, q as usize) {
                    found.push((p.min(q), p.max(q)));
                }
            });
            found.sort_unstable();
            let mut all = Vec::new();
            for p in 0..n {
                for q in p + 1..n {
                    if overlap(p, q) {
                        all.push((p as u32, q as u32));
                    }
                }
            }
            assert_eq!(found, all, "round {round}: {n} boxes");
            // The insertion sort from this call's order, on moved boxes, and a fresh one.
            let moved: Vec<(V3, V3)> = boxes
                .iter()
                .map(|&(l, h)| {
                    let dx = 0.01 * rng.unit();
                    (l.map(|c| c + dx), h.map(|c| c + dx))
                })
                .collect();
            let ax = strips.axis.unwrap_or(0);
            strips.sort(&moved, ax);
            let mut fresh = EdgeStrips::default();
            fresh.sort(&moved, ax);
            assert_eq!(strips.keys, fresh.keys, "round {round}");
            let mut by_cmp: Vec<u32> = (0..n as u32).collect();
            by_cmp.sort_by(|&p, &q| {
                moved[p as usize].0[ax]
                    .total_cmp(&moved[q as usize].0[ax])
                    .then(p.cmp(&q))
            });
            let ids: Vec<u32> = fresh.keys.iter().map(|&k| k as u32).collect();
            assert_eq!(ids, by_cmp, "round {round}");
        }
    }

    #[test]
    fn keeps_crossing_edges_on_their_sides() {
        // Edge 0-1 along x at z = 0.002 above edge 2-3 along y at z = 0; a substep then
        // carries the upper one 2 mm below the lower one.
        let mut x = vec![
            [-0.1, 0.0, 0.002],
            [0.1, 0.0, 0.002],
            [0.0, -0.005, 0.0],
            [0.0, 0.1, 0.0],
        ];
        let v = vec![[0.0; 3]; 4];
        let mut sc = SelfCollision::with_capacity(4);
        sc.set_edges(&[[0, 1], [2, 3]]);
        sc.gather(&x, &v, &[], 0.01, 0.05, |a, b| a == b);
        assert_eq!(sc.edge_candidates.len(), 1);
        x[0][2] = -0.002;
        x[1][2] = -0.002;
        sc.project_edges(&mut x, &[1.0; 4], 0.003, 0.01);
        // Closest points: the middle of 0-1, and where 2-3 crosses y = 0.
        let t = (0.0 - x[2][1]) / (x[3][1] - x[2][1]);
        let gap = 0.5 * (x[0][2] + x[1][2]) - (x[2][2] + t * (x[3][2] - x[2][2]));
        assert!((gap - 0.003).abs() < 1e-5, "edges {gap} m apart: {x:?}");
    }

    #[test]
    fn crease_reach_keeps_near_pairs_that_are_far_apart_along_the_surface() {
        // Particle 3 shares an edge with vertex 0 and lies 2 mm over the triangle.
        let tris = [[0u32, 1, 2]];
        let x = vec![
            [0.0, 0.0, 0.0],
            [0.1, 0.0, 0.0],
            [0.0, 0.1, 0.0],
            [0.02, 0.02, 0.002],
        ];
        let v = vec![[0.0; 3]; 4];
        let near = |a: u32, b: u32| a == b || (a.min(b), a.max(b)) == (0, 3);
        let count = |rest: Option<&[V3]>| {
            let mut sc = SelfCollision::with_capacity(4);
            if let Some(rest) = rest {
                sc.set_crease(rest, 0.026);
            }
            sc.gather(&x, &v, &tris, 0.01, 0.5, near);
            sc.candidates.len()
        };
        // Folded back from 5 cm away along the surface: a layer, kept a thickness off.
        let folded = [x[0], x[1], x[2], [-0.05, 0.02, 0.0]];
        // Next to the closest point at rest (1 cm): the crease's own apex, skipped.
        let apex = [x[0], x[1], x[2], [0.01, 0.01, 0.0]];
        assert_eq!(count(None), 0);
        assert_eq!(count(Some(&folded)), 1);
        assert_eq!(count(Some(&apex)), 0);
    }

    #[test]
    fn keeps_particle_on_its_side() {
        let tris = [[0u32, 1, 2]];
        // Particle starts above the triangle, then a substep carries it below.
        let mut x = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.2, 0.2, 0.002],
        ];
        let v = vec![[0.0; 3]; 4];
        let mut sc = SelfCollision::with_capacity(4);
        sc.gather(&x, &v, &tris, 0.01, 0.5, |a, b| a == b);
        assert_eq!(sc.candidates.len(), 1);
        x[3][2] = -0.004;
        let w = [1.0, 1.0, 1.0, 1.0];
        sc.project(&mut x, &w, 0.003, 0.01, NO_REVERSE);
        let plane = 0.6 * x[0][2] + 0.2 * x[1][2] + 0.2 * x[2][2];
        assert!(x[3][2] - plane > 0.0029, "particle ended at {:?}", x[3]);
    }

    #[test]
    fn a_contact_with_held_particles_moves_nothing_further_than_max_push_penetrations() {
        // The particle (3) and two triangle vertices (1, 2) are held (inverse mass 0);
        // the particle lies 1 mm below the triangle at barycentric weight 0.02 on the one
        // free vertex (0). Before the cap, the push on vertex 0 was pen / 0.02 = 0.2 m
        // (generate's 14_2PM_2PCM_02 flung a particle 240 m this way, then diverged).
        let tris = [[0u32, 1, 2]];
        let (a, b, c) = ([0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.0, 0.1, 0.0]);
        // p = 0.02 a + 0.49 b + 0.49 c, 2 mm above, then carried 1 mm below.
        let at = |z: f32| [0.049, 0.049, z];
        let mut x = vec![a, b, c, at(0.002)];
        let v = vec![[0.0; 3]; 4];
        let mut sc = SelfCollision::with_capacity(4);
        sc.gather(&x, &v, &tris, 0.01, 0.5, |a, b| a == b);
        assert_eq!(sc.candidates.len(), 1);
        x[3] = at(-0.001);
        let before = x.clone();
        let w = [1.0, 0.0, 0.0, 0.0];
        sc.project(&mut x, &w, 0.003, 0.01, NO_REVERSE);
        let pen = 0.003 + 0.001;
        for (i, (p, q)) in x.iter().zip(&before).enumerate() {
            let moved = norm(sub(*p, *q));
            assert!(
                moved.is_finite() && moved <= MAX_PUSH * pen * 1.0001,
                "vertex {i} moved {moved} m"
            );
        }
        assert!(
            x[0][2] < -0.9 * pen,
            "the free vertex is pushed away: {:?}",
            x[0]
        );
    }

    #[test]
    fn an_edge_contact_with_held_ends_moves_nothing_further_than_max_push_penetrations() {
        // Edge 0-1 (1 held) lies 2 mm over edge 2-3 (both held) and crosses it near its
        // held end: the free end 0 has the weight 1 - s = 0.05 of the closest point.
        let mut x = vec![
            [-0.095, 0.0, 0.002],
            [0.005, 0.0, 0.002],
            [0.0, -0.05, 0.0],
            [0.0, 0.05, 0.0],
        ];
        let v = vec![[0.0; 3]; 4];
        let mut sc = SelfCollision::with_capacity(4);
        sc.set_edges(&[[0, 1], [2, 3]]);
        sc.gather(&x, &v, &[], 0.01, 0.05, |a, b| a == b);
        assert_eq!(sc.edge_candidates.len(), 1);
        // The held end goes 0.5 mm under: the closest point is 0.375 mm below edge 2-3.
        x[1][2] = -0.0005;
        let before = x.clone();
        sc.project_edges(&mut x, &[1.0, 0.0, 0.0, 0.0], 0.003, 0.01);
        let pen = 0.003 + 0.000375;
        for (i, (p, q)) in x.iter().zip(&before).enumerate() {
            let moved = norm(sub(*p, *q));
            // Before the cap: 0.0675 m (pen / 0.05) on end 0.
            assert!(
                moved.is_finite() && moved <= MAX_PUSH * pen * 1.001,
                "end {i} moved {moved} m"
            );
        }
        assert!(
            x[0][2] > before[0][2] + 0.9 * pen,
            "the free end is pushed up: {:?}",
            x[0]
        );
    }
}
