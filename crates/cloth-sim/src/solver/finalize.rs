//! Velocity update, sleeping, and the per-step report.

use super::{Solver, StepReport};
use crate::collide::self_collision::{SelfCollision, min_gap};
use crate::collide::{Contacts, count_contacts};
use crate::grasp::GraspRegistry;
use crate::math::{V3, norm, norm2, sub};
use crate::state::ClothState;

/// `v = (x - prev) / h`, collider and self-contact friction, then free particles slower
/// than `sleep` lose their velocity. Their position keeps the substep's corrections, so
/// tension still propagates through a slowly dragged cloth; only the velocity that would
/// make resting cloth creep is dropped.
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
) {
    let inv_h = 1.0 / h;
    let sleep2 = sleep * sleep;
    let n = v.len();
    let (x, prev, w) = (&x[..n], &prev[..n], &w[..n]);
    for ((vi, xi), pi) in v.iter_mut().zip(x).zip(prev) {
        *vi = [
            (xi[0] - pi[0]) * inv_h,
            (xi[1] - pi[1]) * inv_h,
            (xi[2] - pi[2]) * inv_h,
        ];
    }
    contacts.apply_friction(v, inv_h);
    if let Some((sc, mu)) = self_contacts {
        sc.apply_friction(v, w, inv_h, mu);
    }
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
