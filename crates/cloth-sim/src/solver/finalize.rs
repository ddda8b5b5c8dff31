//! Velocity update, sleeping, and the per-step report.

use super::{Solver, StepReport};
use crate::collide::self_collision::{SelfCollision, min_gap};
use crate::collide::{ContactSlices, Contacts, count_contacts};
use crate::grasp::GraspRegistry;
use crate::math::{V3, norm, norm2, sub};
use crate::state::ClothState;

/// `v = (x - prev) / h`, collider and self-contact friction, then free particles slower
/// than `sleep` lose their velocity. Their position keeps the substep's corrections, so
/// tension still propagates through a slowly dragged cloth; only the velocity that would
/// make resting cloth creep is dropped. With `par` (and the `parallel` feature) the
/// per-particle parts run in chunks on the rayon pool, with the same result.
#[allow(clippy::too_many_arguments)]
pub(super) fn run(
    x: &[V3],
    v: &mut [V3],
    prev: &[V3],
    w: &[f32],
    contacts: &Contacts,
    self_contacts: Option<(&SelfCollision, f32)>,
    sleep: f32,
    h: f32,
    par: bool,
) {
    let inv_h = 1.0 / h;
    let sleep2 = sleep * sleep;
    // Per particle: velocity, collider friction and (if no self-contact friction has to
    // come between) sleeping, in one pass.
    let fused = self_contacts.is_none();
    let first = |x: &[V3], v: &mut [V3], prev: &[V3], w: &[f32], c: ContactSlices<'_>| {
        velocity(x, v, prev, inv_h);
        c.apply_friction(v, inv_h);
        if fused {
            fall_asleep(v, w, sleep2);
        }
    };
    par_particles(par, x, v, prev, w, contacts, first);
    if let Some((sc, mu)) = self_contacts {
        sc.apply_friction(v, w, inv_h, mu);
        par_particles(par, x, v, prev, w, contacts, |_, v, _, w, _| {
            fall_asleep(v, w, sleep2)
        });
    }
}

/// Runs `f` on the whole arrays, or with `par` (and the `parallel` feature) on chunks of
/// them on the rayon pool.
fn par_particles<F>(par: bool, x: &[V3], v: &mut [V3], prev: &[V3], w: &[f32], c: &Contacts, f: F)
where
    F: Fn(&[V3], &mut [V3], &[V3], &[f32], ContactSlices<'_>) + Sync,
{
    #[cfg(feature = "parallel")]
    if par && rayon::current_num_threads() > 1 {
        use rayon::prelude::*;
        const C: usize = super::PARTICLE_CHUNK;
        v.par_chunks_mut(C).enumerate().for_each(|(k, v)| {
            let r = k * C..k * C + v.len();
            let cs = ContactSlices::of(c, r.clone());
            f(&x[r.clone()], v, &prev[r.clone()], &w[r], cs)
        });
        return;
    }
    let _ = par;
    let n = v.len();
    f(x, v, prev, w, ContactSlices::of(c, 0..n));
}

#[inline]
fn velocity(x: &[V3], v: &mut [V3], prev: &[V3], inv_h: f32) {
    let n = v.len();
    let (x, prev) = (&x[..n], &prev[..n]);
    for ((vi, xi), pi) in v.iter_mut().zip(x).zip(prev) {
        *vi = [
            (xi[0] - pi[0]) * inv_h,
            (xi[1] - pi[1]) * inv_h,
            (xi[2] - pi[2]) * inv_h,
        ];
    }
}

#[inline]
fn fall_asleep(v: &mut [V3], w: &[f32], sleep2: f32) {
    for (vi, &wi) in v.iter_mut().zip(w) {
        if wi > 0.0 && norm2(*vi) < sleep2 {
            *vi = [0.0; 3];
        }
    }
}

/// Diagnostics of the finished step.
pub(super) fn report(s: &mut Solver, state: &ClothState, step: u64) -> StepReport {
    let (x, v) = (&state.x, &state.v);
    let first_non_finite = x
        .iter()
        .zip(v)
        .position(|(p, q)| !p.iter().chain(q.iter()).all(|c| c.is_finite()))
        .map(|i| i as u32);
    let mut max_strain = 0.0f32;
    let mut sum_strain = 0.0f32;
    for &(a, b, inv_rest) in &s.edge_inv_rest {
        let e = (norm(sub(x[a as usize], x[b as usize])) * inv_rest - 1.0).max(0.0);
        max_strain = max_strain.max(e);
        sum_strain += e;
    }
    let mut ke = 0.0f32;
    let mut vmax2 = 0.0f32;
    for (vi, &m) in v.iter().zip(&s.masses) {
        let v2 = norm2(*vi);
        ke += 0.5 * m * v2;
        vmax2 = vmax2.max(v2);
    }
    let c = &s.params.contact;
    let contact_count = count_contacts(&s.colliders, x, 0.5 * c.thickness + c.margin);
    let min_gap = if s.params.diagnostics.min_gap {
        let mesh = &s.mesh;
        Some(min_gap(&mut s.self_collision.grid, x, 0.02, |a, b| {
            mesh.are_neighbours(a, b)
        }))
    } else {
        None
    };
    StepReport {
        step,
        first_non_finite,
        max_strain,
        mean_strain: sum_strain / s.edge_inv_rest.len().max(1) as f32,
        kinetic_energy: ke,
        max_speed: vmax2.sqrt(),
        contact_count,
        self_contact_count: s.self_collision.active,
        min_gap,
        grasp: GraspRegistry::from_state(s.mesh.grasp_points(), state),
    }
}
