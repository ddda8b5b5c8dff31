//! XPBD particle cloth solver with controller grasping, table contact and self-collision.
//!
//! The solver follows the Obi Cloth model that the original VR folding framework used:
//! extended position-based dynamics with per-substep Lagrange multipliers, compliance in
//! m/N, 4 substeps x 1 iteration per 60 Hz frame by default, and constraints grouped into
//! particle-disjoint colours that are swept Gauss-Seidel style (in parallel within a colour
//! with the `parallel` feature, bit-identical to the serial sweep).
//!
//! Scalars are `f32` throughout; the API speaks `[f32; 3]` positions and `[x, y, z, w]`
//! quaternions in the world frame (z up, table top at z = 0). There is no IO here.
//!
//! Main types: [`ClothMesh`] (validated triangle mesh, grid builders, the 8 grasp points),
//! [`SimParams`], [`Scene`] (mesh + params + [`Collider`]s + [`Pin`]s + [`InitialPose`]),
//! [`Solver`], [`ClothState`], [`Drive`] (two controllers per step) and [`StepReport`]
//! (diagnostics and the [`GraspRegistry`]).
//!
//! ```
//! use cloth_sim::{Drive, GraspMode, Hand, Scene, Solver};
//!
//! let scene = Scene::napkin();
//! let mut solver = Solver::new(&scene)?;
//! let mut state = scene.initial_state();
//! // Grasp corner c0 with the left controller and lift it 10 cm.
//! let c0 = state.positions()[scene.mesh.grasp_points()[0].particles[0] as usize];
//! let mut drive = Drive::idle();
//! for k in 0..30 {
//!     let left = drive.hand_mut(Hand::Left);
//!     left.position = [c0[0], c0[1], c0[2] + 0.1 * k as f32 / 29.0];
//!     left.trigger = 1.0;
//!     left.mode = GraspMode::Point;
//!     let report = solver.step(&mut state, &drive);
//!     assert_eq!(report.grasp.holder(0), Some(Hand::Left));
//! }
//! assert!((state.positions()[0][2] - (c0[2] + 0.1)).abs() < 1e-4);
//! # Ok::<(), cloth_sim::SimError>(())
//! ```

#![warn(missing_docs)]

mod collide;
mod constraints;
mod diagnostics;
mod drive;
mod error;
mod grasp;
mod math;
mod mesh;
mod params;
mod scene;
mod sleep;
mod solver;
mod state;

pub use collide::{Collider, Friction, Shape};
pub use diagnostics::{
    Crossing, CrossingCounter, Crossings, Footprint, FootprintParams, RESTING_SPEED, Strain,
    count_crossings, fastest_particle, footprint, layers_at, strain,
};
pub use drive::{ControllerInput, Drive, GraspMode, Hand};
pub use error::{Result, SimError};
pub use grasp::GraspRegistry;
pub use mesh::{ClothMesh, GraspPoint, GridSpec};
pub use params::{Aero, ContactParams, Diagnostics, GraspParams, Material, SimParams};
pub use scene::{InitialPose, Pin, Scene};
pub use solver::{Solver, StepReport};
pub use state::ClothState;
