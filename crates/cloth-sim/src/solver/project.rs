//! Constraint projection for one iteration of one substep.

use crate::collide::self_collision::{Reverse, SelfCollision};
use crate::collide::{Collider, Contacts, project_capsule_edges, project_colliders};
use crate::constraints::Colored;
use crate::constraints::bend::Bend;
use crate::constraints::blocked::Blocked;
use crate::constraints::pin::Attach;
use crate::constraints::stretch::Distance;
use crate::math::V3;
use crate::params::SimParams;

/// Mesh edges checked against capsules, and the longest edge (m); `None` without capsules.
pub(super) type CapsuleEdges<'a> = Option<(&'a [[u32; 2]], f32)>;

pub(super) struct Batches<'a> {
    pub distance: &'a mut Blocked<Distance>,
    pub bend: &'a mut Blocked<Bend>,
    pub attach: &'a mut Colored<Attach>,
    pub self_collision: &'a mut SelfCollision,
    pub contacts: &'a mut Contacts,
    pub capsule_edges: CapsuleEdges<'a>,
    /// Run per-particle passes in parallel chunks (`PARTICLE_CHUNK` particles each).
    pub par: bool,
    /// How far (m) on the wrong side a reversed self-contact is still pushed back.
    pub reverse_depth: f32,
}

/// Strain-limiting sweeps per frame at most (they stop as soon as no edge is over).
const LIMIT_SWEEPS: u32 = 8;

/// `first` is the first iteration of a substep: stretch, shear and bending multipliers
/// start from zero. Stretch and shear, bending, attachments, colliders, then self-collision (followed by
/// a second collider pass, so a layer pushed down by the one above cannot end the
/// substep inside the table), then strain limiting if `relax` (and colliders again).
#[allow(clippy::too_many_arguments)]
pub(super) fn run(
    b: &mut Batches<'_>,
    colliders: &[Collider],
    x: &mut [V3],
    prev: &mut [V3],
    w: &[f32],
    p: &SimParams,
    h: f32,
    relax: bool,
    first: bool,
) {
    let alpha_scale = 1.0 / (h * h);
    b.distance.project(x, w, alpha_scale, first);
    b.bend.project(x, w, alpha_scale, first);
    b.attach
        .project_wide(x, w, alpha_scale, p.block_particles as usize);
    let radius = 0.5 * p.contact.thickness;
    project_colliders(colliders, x, w, radius, b.contacts, b.par);
    if let Some((edges, max_edge)) = b.capsule_edges {
        project_capsule_edges(colliders, edges, max_edge, x, w, radius, b.contacts);
    }
    if p.contact.self_collision
        && !(b.self_collision.candidates.is_empty() && b.self_collision.edge_candidates.is_empty())
    {
        let c = &p.contact;
        let reverse = Reverse {
            depth: b.reverse_depth,
            step: c.untangle_step,
        };
        b.self_collision
            .project(x, w, c.thickness, c.thickness + c.margin, reverse);
        b.self_collision
            .project_edges(x, w, c.thickness, c.thickness + c.margin);
        project_colliders(colliders, x, w, radius, b.contacts, b.par);
    } else {
        b.self_collision.active = 0;
    }
    // Strain limiting last, so a contact that holds a tangle cannot keep an edge
    // stretched: the limit wins, and the tangle can come undone.
    if let (true, Some(limit)) = (relax, p.material.strain_limit) {
        b.distance.limit(x, prev, w, limit, LIMIT_SWEEPS);
        project_colliders(colliders, x, w, radius, b.contacts, b.par);
    }
}
