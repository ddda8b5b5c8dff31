//! Shared helpers for the physics tests: scripted controller paths and layer checks.
#![allow(dead_code)]

use cloth_sim::{ClothMesh, ClothState, Drive, GraspMode, Hand, Solver, StepReport};

/// One controller keyframe segment: move to `to` over `dur` seconds with a minimum-jerk
/// profile, lifted by `arc * sin(pi s)` (a half-ellipse when `arc > 0`), while the trigger
/// ramps linearly to `trigger`.
#[derive(Clone, Copy, Debug)]
pub struct Seg {
    pub dur: f32,
    pub to: [f32; 3],
    pub arc: f32,
    pub trigger: f32,
}

/// A hand's scripted path from `start` (trigger 0).
#[derive(Clone, Debug)]
pub struct HandPath {
    pub start: [f32; 3],
    pub segs: Vec<Seg>,
    pub mode: GraspMode,
}

impl HandPath {
    pub fn duration(&self) -> f32 {
        self.segs.iter().map(|s| s.dur).sum()
    }

    /// Position and trigger at time `t` (s).
    pub fn at(&self, t: f32) -> ([f32; 3], f32) {
        let mut from = self.start;
        let mut trig = 0.0;
        let mut t0 = 0.0;
        for s in &self.segs {
            if t <= t0 + s.dur {
                let u = ((t - t0) / s.dur).clamp(0.0, 1.0);
                let m = u * u * u * (10.0 - 15.0 * u + 6.0 * u * u); // minimum jerk
                let mut p = [0.0; 3];
                for k in 0..3 {
                    p[k] = from[k] + (s.to[k] - from[k]) * m;
                }
                p[2] += s.arc * (std::f32::consts::PI * m).sin();
                return (p, trig + (s.trigger - trig) * u);
            }
            t0 += s.dur;
            from = s.to;
            trig = s.trigger;
        }
        (from, trig)
    }
}

/// Runs the paths (left, right; `None` = idle) then `settle_s` seconds idle. Returns all
/// step reports. Panics on a non-finite state.
pub fn run_paths(
    solver: &mut Solver,
    state: &mut ClothState,
    paths: [Option<&HandPath>; 2],
    settle_s: f32,
) -> Vec<StepReport> {
    let dt = solver.params().dt;
    let dur = paths
        .iter()
        .flatten()
        .map(|p| p.duration())
        .fold(0.0, f32::max)
        + settle_s;
    let frames = (dur / dt).ceil() as usize;
    let mut reports = Vec::with_capacity(frames);
    let mut drive = Drive::idle();
    for f in 0..frames {
        let t = (f + 1) as f32 * dt;
        for (hand, path) in Hand::BOTH.into_iter().zip(paths) {
            let c = drive.hand_mut(hand);
            match path {
                Some(p) => {
                    let (pos, trig) = p.at(t);
                    c.position = pos;
                    c.trigger = trig;
                    c.mode = p.mode;
                }
                None => c.trigger = 0.0,
            }
        }
        let r = solver.step(state, &drive);
        assert_eq!(r.first_non_finite, None, "non-finite at step {}", r.step);
        reports.push(r);
    }
    reports
}

/// A place-and-fold path for one hand: from 1 cm above `p` grasp, arc to `target`
/// (+ `lift` above it), dwell, release, retract.
pub fn fold_path(p: [f32; 3], target: [f32; 3], apex: f32, lift: f32) -> HandPath {
    let above = |q: [f32; 3], dz: f32| [q[0], q[1], q[2] + dz];
    let dist = ((target[0] - p[0]).powi(2) + (target[1] - p[1]).powi(2)).sqrt();
    HandPath {
        start: above(p, 0.01),
        mode: GraspMode::Point,
        segs: vec![
            Seg {
                dur: 0.15,
                to: above(p, 0.01),
                arc: 0.0,
                trigger: 1.0,
            },
            Seg {
                dur: 0.8 + 1.2 * dist / 0.5,
                to: above(target, lift),
                arc: apex,
                trigger: 1.0,
            },
            Seg {
                dur: 0.3,
                to: above(target, lift),
                arc: 0.0,
                trigger: 1.0,
            },
            Seg {
                dur: 0.1,
                to: above(target, lift),
                arc: 0.0,
                trigger: 0.0,
            },
            Seg {
                dur: 0.6,
                to: above(target, 0.1),
                arc: 0.0,
                trigger: 0.0,
            },
        ],
    }
}

/// Smallest distance between particles that share no mesh edge (brute force).
pub fn min_non_neighbour_gap(mesh: &ClothMesh, x: &[[f32; 3]]) -> (f32, u32, u32) {
    let mut best = (f32::INFINITY, 0, 0);
    for i in 0..x.len() {
        for j in i + 1..x.len() {
            let d = dist(x[i], x[j]);
            if d < best.0 && !mesh.are_neighbours(i as u32, j as u32) {
                best = (d, i as u32, j as u32);
            }
        }
    }
    best
}

pub fn dist(a: [f32; 3], b: [f32; 3]) -> f32 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// For each flap particle over the base layer (base = particles not in the flap), the
/// height above the base surface interpolated from the base triangle under it. Returns
/// the smallest such height and how many flap particles were over the base.
///
/// Base triangles with a vertex that is a mesh neighbour of the flap particle are the
/// crease itself (the particle is hinged to them), not a layer under it; the solver's
/// self-collision exempts them too, so they are skipped here.
pub fn flap_clearance(
    mesh: &ClothMesh,
    x: &[[f32; 3]],
    is_flap: &dyn Fn(u32) -> bool,
) -> (f32, usize) {
    let base_tris: Vec<[u32; 3]> = mesh
        .triangles()
        .iter()
        .copied()
        .filter(|t| t.iter().all(|&p| !is_flap(p)))
        .collect();
    let mut min_h = f32::INFINITY;
    let mut over = 0;
    for p in (0..x.len() as u32).filter(|&p| is_flap(p)) {
        let q = x[p as usize];
        let mut best: Option<f32> = None;
        for t in &base_tris {
            if t.iter().any(|&v| mesh.are_neighbours(p, v)) {
                continue;
            }
            let [a, b, c] = t.map(|i| x[i as usize]);
            if let Some(z) = interpolate_z(q, a, b, c) {
                // The highest base sheet under the particle (the base is one layer).
                best = Some(best.map_or(z, |bz: f32| bz.max(z)));
            }
        }
        if let Some(z) = best {
            over += 1;
            min_h = min_h.min(q[2] - z);
        }
    }
    (min_h, over)
}

fn interpolate_z(q: [f32; 3], a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> Option<f32> {
    let det = (b[1] - c[1]) * (a[0] - c[0]) + (c[0] - b[0]) * (a[1] - c[1]);
    if det.abs() < 1e-12 {
        return None;
    }
    let l1 = ((b[1] - c[1]) * (q[0] - c[0]) + (c[0] - b[0]) * (q[1] - c[1])) / det;
    let l2 = ((c[1] - a[1]) * (q[0] - c[0]) + (a[0] - c[0]) * (q[1] - c[1])) / det;
    let l3 = 1.0 - l1 - l2;
    (l1 >= 0.0 && l2 >= 0.0 && l3 >= 0.0).then(|| l1 * a[2] + l2 * b[2] + l3 * c[2])
}
