//! Constraint projection for one iteration of one substep.

use crate::collide::self_collision::SelfCollision;
use crate::collide::{Collider, Contacts, project_colliders};
use crate::constraints::Colored;
use crate::constraints::bend::Bend;
use crate::constraints::pin::Attach;
use crate::constraints::stretch::Distance;
use crate::math::V3;
use crate::params::SimParams;

pub(super) struct Batches<'a> {
    pub distance: &'a mut Colored<Distance>,
    pub bend: &'a mut Colored<Bend>,
    pub attach: &'a mut Colored<Attach>,
    pub self_collision: &'a mut SelfCollision,
    pub contacts: &'a mut Contacts,
}

/// Stretch and shear, bending, attachments, colliders, then self-collision (followed by
/// a second collider pass, so a layer pushed down by the one above cannot end the
/// substep inside the table).
pub(super) fn run(
    b: &mut Batches<'_>,
    colliders: &[Collider],
    x: &mut [V3],
    prev: &[V3],
    w: &[f32],
    p: &SimParams,
    h: f32,
) {
    let alpha_scale = 1.0 / (h * h);
    let par_min = p.parallel_min_batch as usize;
    b.distance.project(x, w, alpha_scale, par_min);
    b.bend.project(x, w, alpha_scale, par_min);
    b.attach.project(x, w, alpha_scale, par_min);
    let radius = 0.5 * p.contact.thickness;
    project_colliders(colliders, x, w, radius, b.contacts);
    if p.contact.self_collision && !b.self_collision.candidates.is_empty() {
        let c = &p.contact;
        b.self_collision.project(
            x,
            prev,
            w,
            c.thickness,
            c.thickness + c.margin,
            c.self_friction,
        );
        project_colliders(colliders, x, w, radius, b.contacts);
    } else {
        b.self_collision.active = 0;
    }
}
