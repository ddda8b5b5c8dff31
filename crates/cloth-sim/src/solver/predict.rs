//! Substep prediction: external forces, damping, explicit position update, and moving
//! held particles with their controllers.

use crate::collide::Collider;
use crate::math::{
    Quat, V3, add, axpy, cross, dot, lerp, norm, norm2, quat_nlerp, quat_rotate, scale, sub,
};
use crate::params::{Aero, SimParams};
use crate::state::Hold;

/// A controller pose at the start and end of the frame.
pub(super) type FramePoses = ((V3, Quat), (V3, Quat));

/// `v += h (g + a)`, damping, `prev = x`, `x += h v` for free particles; kinematic
/// particles only record `prev`. With `par` (and the `parallel` feature) the particles
/// are split into chunks run on the rayon pool; each particle is independent, so the
/// result is the same.
#[allow(clippy::too_many_arguments)]
pub(super) fn run(
    x: &mut [V3],
    v: &mut [V3],
    prev: &mut [V3],
    w: &[f32],
    accel: &[V3],
    p: &SimParams,
    h: f32,
    par: bool,
) {
    let g = p.gravity;
    let damp = (1.0 - p.damping * h).max(0.0);
    #[cfg(feature = "parallel")]
    if par && rayon::current_num_threads() > 1 {
        use rayon::prelude::*;
        const C: usize = super::PARTICLE_CHUNK;
        x.par_chunks_mut(C)
            .zip(v.par_chunks_mut(C))
            .zip(prev.par_chunks_mut(C))
            .zip(w.par_chunks(C))
            .zip(accel.par_chunks(C))
            .for_each(|((((x, v), prev), w), a)| chunk(x, v, prev, w, a, g, damp, h));
        return;
    }
    let _ = par;
    chunk(x, v, prev, w, accel, g, damp, h);
}

#[allow(clippy::too_many_arguments)]
#[inline]
fn chunk(
    x: &mut [V3],
    v: &mut [V3],
    prev: &mut [V3],
    w: &[f32],
    accel: &[V3],
    g: V3,
    damp: f32,
    h: f32,
) {
    let n = x.len();
    let (v, prev, w, accel) = (&mut v[..n], &mut prev[..n], &w[..n], &accel[..n]);
    for ((((xi, vi), pi), &wi), a) in x.iter_mut().zip(v).zip(prev).zip(w).zip(accel) {
        *pi = *xi;
        if wi == 0.0 {
            continue;
        }
        for k in 0..3 {
            vi[k] = (vi[k] + h * (g[k] + a[k])) * damp;
            xi[k] += h * vi[k];
        }
    }
}

/// Places held particles on their controller at fraction `t` of the frame, then out of
/// every collider to `radius`: a hand pushed into the table leaves its particles on the
/// table top (the table wins), and they follow the hand again once it rises.
pub(super) fn move_held(
    x: &mut [V3],
    holds: &[Hold],
    poses: &[FramePoses; 2],
    t: f32,
    colliders: &[Collider],
    radius: f32,
) {
    if holds.is_empty() {
        return;
    }
    let at = poses.map(|((c0, q0), (c1, q1))| (lerp(c0, c1, t), quat_nlerp(q0, q1, t)));
    for hold in holds {
        let (c, q) = at[hold.hand as usize - 1];
        let mut p = add(c, quat_rotate(q, hold.offset));
        for col in colliders {
            let (d, n) = col.distance(p);
            if d < radius {
                axpy(&mut p, radius - d, n);
            }
        }
        x[hold.particle as usize] = p;
    }
}

/// Triangles around each particle, in ascending order (compressed rows), for the
/// parallel aerodynamics gather.
#[derive(Debug, Clone, Default)]
#[cfg_attr(not(feature = "parallel"), allow(dead_code))]
pub(super) struct Incidence {
    start: Vec<u32>,
    tris: Vec<u32>,
}

impl Incidence {
    pub fn new(tris: &[[u32; 3]], n: usize) -> Self {
        let mut count = vec![0u32; n + 1];
        for t in tris {
            for &i in t {
                count[i as usize + 1] += 1;
            }
        }
        for i in 0..n {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut out = vec![0u32; count[n] as usize];
        for (k, t) in tris.iter().enumerate() {
            for &i in t {
                out[fill[i as usize] as usize] = k as u32;
                fill[i as usize] += 1;
            }
        }
        Self {
            start: count,
            tris: out,
        }
    }
}

/// Per-triangle drag and lift from the frame-start velocities, spread over the
/// triangle's vertices as accelerations (constant over the frame's substeps). With
/// `par` (the incidence and a force buffer, and the `parallel` feature) the triangle
/// forces are computed in parallel and each particle then gathers those of its
/// triangles in ascending order, the order in which the serial loop adds them: the
/// result is the same.
#[allow(clippy::too_many_arguments)]
pub(super) fn aerodynamics(
    accel: &mut [V3],
    x: &[V3],
    v: &[V3],
    tris: &[[u32; 3]],
    masses: &[f32],
    w: &[f32],
    aero: &Aero,
    par: Option<(&Incidence, &mut Vec<Option<V3>>)>,
) {
    if (aero.drag == 0.0 && aero.lift == 0.0) || aero.air_density == 0.0 {
        accel.iter_mut().for_each(|a| *a = [0.0; 3]);
        return;
    }
    #[cfg(feature = "parallel")]
    if let Some((inc, forces)) = par
        && rayon::current_num_threads() > 1
    {
        use rayon::prelude::*;
        tris.par_iter()
            .with_min_len(super::PARTICLE_CHUNK)
            .map(|t| tri_force(t, x, v, aero))
            .collect_into_vec(forces);
        let forces: &[Option<V3>] = forces;
        accel
            .par_iter_mut()
            .with_min_len(super::PARTICLE_CHUNK)
            .enumerate()
            .for_each(|(i, a)| {
                *a = [0.0; 3];
                if !(w[i] > 0.0 && masses[i] > 0.0) {
                    return;
                }
                let (s, e) = (inc.start[i] as usize, inc.start[i + 1] as usize);
                for &k in &inc.tris[s..e] {
                    if let Some(f) = forces[k as usize] {
                        axpy(a, 1.0 / (3.0 * masses[i]), f);
                    }
                }
            });
        return;
    }
    let _ = par;
    accel.iter_mut().for_each(|a| *a = [0.0; 3]);
    for t in tris {
        let Some(f) = tri_force(t, x, v, aero) else {
            continue;
        };
        for &i in &[t[0] as usize, t[1] as usize, t[2] as usize] {
            if w[i] > 0.0 && masses[i] > 0.0 {
                axpy(&mut accel[i], 1.0 / (3.0 * masses[i]), f);
            }
        }
    }
}

/// Drag and lift on one triangle, or `None` if it is at rest in the air or degenerate.
#[inline(always)]
fn tri_force(t: &[u32; 3], x: &[V3], v: &[V3], aero: &Aero) -> Option<V3> {
    let half_rho = 0.5 * aero.air_density;
    let (a, b, c) = (t[0] as usize, t[1] as usize, t[2] as usize);
    // Relative air speed first: resting triangles are skipped before any square root.
    let vt = scale(add(add(v[a], v[b]), v[c]), 1.0 / 3.0);
    let rel = sub(vt, aero.wind);
    let speed2 = norm2(rel);
    if speed2.is_nan() || speed2 <= 1e-12 {
        return None;
    }
    let speed = speed2.sqrt();
    let n2 = cross(sub(x[b], x[a]), sub(x[c], x[a]));
    let len = norm(n2);
    if len.is_nan() || len <= 0.0 {
        return None;
    }
    let area = 0.5 * len;
    let n = scale(n2, 1.0 / len);
    let vn = dot(rel, n);
    // Drag opposes the normal velocity component.
    let mut f = scale(n, -half_rho * aero.drag * area * speed * vn);
    // Lift: perpendicular to the relative velocity, in the plane of n and v, with
    // magnitude ∝ cos θ sin θ (flat plate).
    let np = if vn >= 0.0 { n } else { scale(n, -1.0) };
    let r = scale(rel, 1.0 / speed);
    let cos = dot(np, r);
    let dir = sub(scale(r, cos), np);
    axpy(
        &mut f,
        half_rho * aero.lift * area * speed * speed * cos,
        dir,
    );
    Some(f)
}
