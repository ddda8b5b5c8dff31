//! Velocity update, sleeping, and the per-step report.

use super::{Solver, StepReport};
use crate::collide::self_collision::{SelfCollision, min_gap};
use crate::collide::{ContactSlices, Contacts, count_contacts};
use crate::grasp::GraspRegistry;
use crate::math::{V3, norm, norm2, sub};
use crate::state::ClothState;

/// Position-level collider friction, `v = (x - prev) / h`, self-contact friction on the
/// velocities, then free particles slower than `sleep` lose their velocity. Their
/// position keeps the substep's corrections, so tension still propagates through a slowly
/// dragged cloth; only the velocity that would make resting cloth creep is dropped. With
/// `par` (and the `parallel` feature) the per-particle parts run in chunks on the rayon
/// pool, with the same result.
///
/// Collider friction acts on the substep's displacement (the table holds a contact
/// inside its friction cone still, whatever the substep count), self-contact friction on
/// the relative velocity: at the position level it also undoes the bending and stretch
/// corrections that flatten a flap resting on a layer, and a half fold ended with a
/// 27 mm tent (see docs/PERFORMANCE.md, "Solver fidelity").
#[allow(clippy::too_many_arguments)]
pub(super) fn run(
    x: &mut [V3],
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
    // Per particle: collider friction, velocity and (if no self-contact friction has to
    // come between) sleeping, in one pass.
    let fused = self_contacts.is_none();
    let first = |x: &mut [V3], v: &mut [V3], prev: &[V3], w: &[f32], c: ContactSlices<'_>| {
        c.apply_friction(x, prev);
        velocity(x, v, prev, inv_h);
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
fn par_particles<F>(
    par: bool,
    x: &mut [V3],
    v: &mut [V3],
    prev: &[V3],
    w: &[f32],
    c: &Contacts,
    f: F,
) where
    F: Fn(&mut [V3], &mut [V3], &[V3], &[f32], ContactSlices<'_>) + Sync,
{
    #[cfg(feature = "parallel")]
    if par && rayon::current_num_threads() > 1 {
        use rayon::prelude::*;
        const C: usize = super::PARTICLE_CHUNK;
        x.par_chunks_mut(C)
            .zip(v.par_chunks_mut(C))
            .enumerate()
            .for_each(|(k, (x, v))| {
                let r = k * C..k * C + v.len();
                let cs = ContactSlices::of(c, r.clone());
                f(x, v, &prev[r.clone()], &w[r], cs)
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

/// Sums and extremes of the report over one chunk of particles and edges.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Tally {
    first_non_finite: Option<u32>,
    max_strain: f32,
    sum_strain: f32,
    ke: f32,
    vmax2: f32,
    contacts: u32,
}

/// The tally of particles `r` and of `edges`; `x` and `v` are the full arrays.
fn tally(
    s: &Solver,
    x: &[V3],
    v: &[V3],
    r: std::ops::Range<usize>,
    edges: &[(u32, u32, f32)],
) -> Tally {
    let base = r.start as u32;
    let (xr, vr) = (&x[r.clone()], &v[r.clone()]);
    let first_non_finite = xr
        .iter()
        .zip(vr)
        .position(|(p, q)| !p.iter().chain(q.iter()).all(|c| c.is_finite()))
        .map(|i| base + i as u32);
    let mut max_strain = 0.0f32;
    let mut sum_strain = 0.0f32;
    for &(a, b, inv_rest) in edges {
        let e = (norm(sub(x[a as usize], x[b as usize])) * inv_rest - 1.0).max(0.0);
        max_strain = max_strain.max(e);
        sum_strain += e;
    }
    let mut ke = 0.0f32;
    let mut vmax2 = 0.0f32;
    for (vi, &m) in vr.iter().zip(&s.masses[r]) {
        let v2 = norm2(*vi);
        ke += 0.5 * m * v2;
        vmax2 = vmax2.max(v2);
    }
    let c = &s.params.contact;
    let contacts = count_contacts(&s.colliders, xr, 0.5 * c.thickness + c.margin);
    Tally {
        first_non_finite,
        max_strain,
        sum_strain,
        ke,
        vmax2,
        contacts,
    }
}

/// Diagnostics of the finished step. A solver with parallel blocks tallies chunks of
/// `PARTICLE_CHUNK` particles (and as many chunks of edges), on the rayon pool with the
/// `parallel` feature, and adds the chunk sums in order, so the figures do not depend on
/// the feature or the thread count; any other solver tallies in one pass.
pub(super) fn report(s: &mut Solver, state: &ClothState, step: u64) -> StepReport {
    let (x, v) = (&state.x, &state.v);
    let n = x.len();
    let chunks = if s.parallel_blocks {
        n.div_ceil(super::PARTICLE_CHUNK).max(1)
    } else {
        1
    };
    let ne = s.edge_inv_rest.len();
    let mut tallies = std::mem::take(&mut s.tallies);
    {
        let s: &Solver = s;
        let chunk = |k: usize| {
            let r = k * n / chunks..(k + 1) * n / chunks;
            tally(
                s,
                x,
                v,
                r,
                &s.edge_inv_rest[k * ne / chunks..(k + 1) * ne / chunks],
            )
        };
        #[cfg(feature = "parallel")]
        if chunks > 1 && rayon::current_num_threads() > 1 {
            use rayon::prelude::*;
            (0..chunks)
                .into_par_iter()
                .map(chunk)
                .collect_into_vec(&mut tallies);
        } else {
            tallies.clear();
            tallies.extend((0..chunks).map(chunk));
        }
        #[cfg(not(feature = "parallel"))]
        {
            tallies.clear();
            tallies.extend((0..chunks).map(chunk));
        }
    }
    let mut t = Tally::default();
    for c in &tallies {
        t.first_non_finite = t.first_non_finite.or(c.first_non_finite);
        t.max_strain = t.max_strain.max(c.max_strain);
        t.sum_strain += c.sum_strain;
        t.ke += c.ke;
        t.vmax2 = t.vmax2.max(c.vmax2);
        t.contacts += c.contacts;
    }
    s.tallies = tallies;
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
        first_non_finite: t.first_non_finite,
        max_strain: t.max_strain,
        mean_strain: t.sum_strain / ne.max(1) as f32,
        kinetic_energy: t.ke,
        max_speed: t.vmax2.sqrt(),
        contact_count: t.contacts,
        self_contact_count: s.self_collision.active,
        min_gap,
        grasp: GraspRegistry::from_state(&s.held_zones, state),
        frozen: false,
    }
}
