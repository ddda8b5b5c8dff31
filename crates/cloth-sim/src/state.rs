//! Dynamic cloth state: positions, velocities and the controllers' holds.

use crate::drive::Hand;
use crate::error::{Result, check};
use crate::math::{Quat, V3};
use crate::mesh::ClothMesh;

/// One grasped particle and its offset in the holding controller's frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Hold {
    pub particle: u32,
    pub hand: u8,
    pub offset: V3,
}

/// Positions (m), velocities (m/s) and grasp state of a cloth, in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct ClothState {
    pub(crate) x: Vec<V3>,
    pub(crate) v: Vec<V3>,
    /// 0 free, 1 left, 2 right.
    pub(crate) held_by: Vec<u8>,
    pub(crate) holds: Vec<Hold>,
    pub(crate) engaged: [bool; 2],
    pub(crate) last_pose: [Option<(V3, Quat)>; 2],
    pub(crate) steps: u64,
}

impl ClothState {
    /// The mesh's rest positions, at rest, nothing held.
    pub fn at_rest(mesh: &ClothMesh) -> Self {
        Self::new_unchecked(mesh.positions().to_vec())
    }

    /// A state at rest with the given positions (m).
    ///
    /// # Errors
    /// [`crate::SimError::InvalidParam`] if the length differs from the mesh's particle
    /// count or a coordinate is not finite.
    pub fn from_positions(mesh: &ClothMesh, positions: Vec<V3>) -> Result<Self> {
        check(
            positions.len() == mesh.particle_count(),
            "positions.len",
            positions.len() as f64,
        )?;
        for p in &positions {
            for &c in p {
                check(c.is_finite(), "positions", c as f64)?;
            }
        }
        Ok(Self::new_unchecked(positions))
    }

    fn new_unchecked(x: Vec<V3>) -> Self {
        let n = x.len();
        Self {
            v: vec![[0.0; 3]; n],
            held_by: vec![0; n],
            holds: Vec::with_capacity(n),
            engaged: [false; 2],
            last_pose: [None; 2],
            steps: 0,
            x,
        }
    }

    /// Particle positions (m).
    pub fn positions(&self) -> &[V3] {
        &self.x
    }
    /// Particle velocities (m/s).
    pub fn velocities(&self) -> &[V3] {
        &self.v
    }
    /// Mutable positions, e.g. to set up a test. Held particles follow their controller
    /// again on the next step.
    pub fn positions_mut(&mut self) -> &mut [V3] {
        &mut self.x
    }
    /// Mutable velocities.
    pub fn velocities_mut(&mut self) -> &mut [V3] {
        &mut self.v
    }
    /// Number of steps taken from this state.
    pub fn step_count(&self) -> u64 {
        self.steps
    }
    /// The controller holding particle `p`, if any.
    pub fn holder(&self, p: u32) -> Option<Hand> {
        match self.held_by.get(p as usize) {
            Some(1) => Some(Hand::Left),
            Some(2) => Some(Hand::Right),
            _ => None,
        }
    }
    /// Particles held by `hand`, in grasp order.
    pub fn held_particles(&self, hand: Hand) -> impl Iterator<Item = u32> + '_ {
        let code = hand.index() as u8 + 1;
        self.holds
            .iter()
            .filter(move |h| h.hand == code)
            .map(|h| h.particle)
    }
    /// True while `hand`'s trigger is engaged (between grasp and release thresholds).
    pub fn is_engaged(&self, hand: Hand) -> bool {
        self.engaged[hand.index()]
    }

    /// FNV-1a hash of the position and velocity bits, for golden determinism tests.
    pub fn bit_hash(&self) -> u64 {
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for p in self.x.iter().chain(self.v.iter()) {
            for c in p {
                for b in c.to_bits().to_le_bytes() {
                    h ^= b as u64;
                    h = h.wrapping_mul(0x0000_0100_0000_01b3);
                }
            }
        }
        h
    }
}
