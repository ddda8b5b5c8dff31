//! Controller grasping: trigger hysteresis, particle selection (P and L grasps), and the
//! registry of which controller holds which of the 8 grasp points.

use crate::drive::{Drive, GraspMode, Hand};
use crate::math::{
    Quat, V3, add, axpy, dot, norm2, quat_normalize, quat_rotate, quat_rotate_inv, scale, sub,
};
use crate::mesh::GraspPoint;
use crate::params::GraspParams;
use crate::state::{ClothState, Hold};

/// For each grasp point of the mesh (in [`crate::ClothMesh::grasp_points`] order, at most
/// 8), the controller holding it, if any. A point is held when any of its particles is,
/// or any particle resting within `grasp.held_radius` of them (see [`HeldZones`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct GraspRegistry {
    /// Holder per grasp point; entries past [`GraspRegistry::len`] are `None`.
    pub holders: [Option<Hand>; 8],
    len: u8,
}

impl GraspRegistry {
    /// Number of grasp points tracked.
    pub fn len(&self) -> usize {
        self.len as usize
    }
    /// True if the mesh has no grasp points.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    /// Holder of grasp point `i`.
    pub fn holder(&self, i: usize) -> Option<Hand> {
        self.holders.get(i).copied().flatten()
    }
    /// True if any grasp point is held by any controller.
    pub fn any_held(&self) -> bool {
        self.holders.iter().any(Option::is_some)
    }

    pub(crate) fn from_state(zones: &HeldZones, state: &ClothState) -> Self {
        let mut r = Self {
            holders: [None; 8],
            len: zones.0.len().min(8) as u8,
        };
        if state.holds.is_empty() {
            return r;
        }
        for (slot, zone) in r.holders.iter_mut().zip(&zones.0) {
            *slot = zone.iter().find_map(|&p| state.holder(p));
        }
        r
    }
}

/// Per grasp point, the particles whose holding flags it: its own particles first, then
/// every other particle whose rest position is within `held_radius` of one of them, in
/// index order (so the flag names the same controller whatever the grasp order).
#[derive(Debug, Clone, Default)]
pub(crate) struct HeldZones(Vec<Vec<u32>>);

impl HeldZones {
    pub fn new(points: &[GraspPoint], rest: &[V3], held_radius: f32) -> Self {
        let r2 = held_radius * held_radius;
        Self(
            points
                .iter()
                .map(|gp| {
                    let mut zone = gp.particles.clone();
                    zone.extend((0..rest.len() as u32).filter(|p| {
                        !gp.particles.contains(p)
                            && gp
                                .particles
                                .iter()
                                .any(|&q| norm2(sub(rest[*p as usize], rest[q as usize])) <= r2)
                    }));
                    zone
                })
                .collect(),
        )
    }
}

/// A controller pose with a normalised orientation (`[0,0,0,1]` if the input is invalid).
pub(crate) fn pose_of(drive: &Drive, hand: Hand) -> (V3, Quat) {
    let c = drive.hand(hand);
    (c.position, quat_normalize(c.orientation))
}

/// Applies trigger hysteresis for both hands, grasping or releasing particles. Returns
/// true if the set of held particles changed.
pub(crate) fn update(
    state: &mut ClothState,
    drive: &Drive,
    gp: &GraspParams,
    base_w: &[f32],
) -> bool {
    let mut changed = false;
    for hand in Hand::BOTH {
        let h = hand.index();
        let input = drive.hand(hand);
        let trig = if input.trigger.is_finite() {
            input.trigger
        } else {
            0.0
        };
        if state.engaged[h] && trig < gp.release_threshold {
            state.engaged[h] = false;
            let code = h as u8 + 1;
            for hold in state.holds.iter().filter(|hd| hd.hand == code) {
                state.held_by[hold.particle as usize] = 0;
            }
            let before = state.holds.len();
            state.holds.retain(|hd| hd.hand != code);
            changed |= state.holds.len() != before;
        } else if !state.engaged[h] && trig > gp.grasp_threshold {
            state.engaged[h] = true;
            let (c, q) = pose_of(drive, hand);
            let before = state.holds.len();
            select(state, hand, input.mode, c, q, gp, base_w);
            changed |= state.holds.len() != before;
            // The hand starts moving its particles from here on.
            state.last_pose[h] = Some((c, q));
        }
    }
    changed
}

fn select(
    state: &mut ClothState,
    hand: Hand,
    mode: GraspMode,
    c: V3,
    q: Quat,
    gp: &GraspParams,
    base_w: &[f32],
) {
    let tool = add(c, quat_rotate(q, gp.tool_offset));
    let free = |state: &ClothState, p: usize| state.held_by[p] == 0 && base_w[p] > 0.0;
    let code = hand.index() as u8 + 1;
    let take = |state: &mut ClothState, p: usize| {
        state.held_by[p] = code;
        let offset = quat_rotate_inv(q, sub(state.x[p], c));
        state.holds.push(Hold {
            particle: p as u32,
            hand: code,
            offset,
        });
    };
    match mode {
        GraspMode::Point => {
            // The pinch point: the tool point if a particle lies within the pinch
            // radius of it, else the nearest particle within `point_radius`.
            let pr2 = gp.pinch_radius * gp.pinch_radius;
            let r2 = gp.point_radius.max(gp.pinch_radius).powi(2);
            let mut best: Option<(f32, usize)> = None;
            for p in 0..state.x.len() {
                let d2 = norm2(sub(state.x[p], tool));
                if d2 <= r2 && free(state, p) && best.is_none_or(|(b, _)| d2 < b) {
                    best = Some((d2, p));
                }
            }
            let Some((d2, nearest)) = best else { return };
            let center = if d2 <= pr2 { tool } else { state.x[nearest] };
            // Every free particle within the pinch radius of it, whatever its layer.
            for p in 0..state.x.len() {
                if p == nearest || (norm2(sub(state.x[p], center)) <= pr2 && free(state, p)) {
                    take(state, p);
                }
            }
        }
        GraspMode::Line => {
            let axis = quat_rotate(q, [1.0, 0.0, 0.0]);
            let mut a = tool;
            axpy(&mut a, -gp.line_half_length, axis);
            let ab = scale(axis, 2.0 * gp.line_half_length);
            let l2 = norm2(ab);
            let r2 = gp.line_radius * gp.line_radius;
            for p in 0..state.x.len() {
                let ap = sub(state.x[p], a);
                let t = if l2 > 0.0 {
                    (dot(ap, ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let mut d = ap;
                axpy(&mut d, -t, ab);
                if norm2(d) <= r2 && free(state, p) {
                    take(state, p);
                }
            }
        }
    }
}
