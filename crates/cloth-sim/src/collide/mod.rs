//! Colliders (table, bar) and cloth self-collision.

mod collider;
pub(crate) mod grid;
pub(crate) mod self_collision;
pub(crate) mod untangle;

pub use collider::{Collider, Friction, Shape};
pub(crate) use collider::{
    ContactSlices, Contacts, count_contacts, project_capsule_edges, project_colliders,
};
