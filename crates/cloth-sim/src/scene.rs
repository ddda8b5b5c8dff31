//! Scenes as plain data: a mesh, parameters, colliders, pins and an initial pose.

use crate::collide::{Collider, Friction, Shape};
use crate::error::{Result, check};
use crate::math::V3;
use crate::mesh::ClothMesh;
use crate::params::SimParams;
use crate::state::ClothState;

/// Fixes a particle. With `compliance == 0` the particle becomes kinematic (inverse mass
/// 0, static attachment); otherwise an XPBD pin (m/N) pulls it toward the target
/// (dynamic attachment).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Pin {
    /// Particle index.
    pub particle: u32,
    /// World target (m); `None` pins the particle where the initial pose puts it.
    pub target: Option<[f32; 3]>,
    /// Compliance in m/N; 0 makes the pin static.
    pub compliance: f32,
}

/// Where the cloth starts.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum InitialPose {
    /// The rest mesh rotated by `yaw_rad` about z and moved to `center` (m).
    Flat {
        /// Position of the mesh's local origin (m).
        center: [f32; 3],
        /// Rotation about the world z axis (rad).
        yaw_rad: f32,
    },
    /// Hung over a horizontal bar along the (yawed) local x axis: the local y direction is
    /// wrapped over a half circle of `radius` around `center`, then hangs straight down.
    OverBar {
        /// Centre of the bar (m).
        center: [f32; 3],
        /// Radius of the wrapped surface (m): bar radius plus half the cloth thickness.
        radius: f32,
        /// Rotation about the world z axis (rad).
        yaw_rad: f32,
    },
}

impl InitialPose {
    /// Maps rest positions (local frame) to world positions.
    pub fn place(&self, rest: &[V3]) -> Vec<V3> {
        let (center, yaw, f): (V3, f32, Box<dyn Fn(V3) -> V3>) = match *self {
            InitialPose::Flat { center, yaw_rad } => (center, yaw_rad, Box::new(|p| p)),
            InitialPose::OverBar {
                center,
                radius,
                yaw_rad,
            } => (
                center,
                yaw_rad,
                Box::new(move |p: V3| {
                    let s = p[1];
                    let quarter = std::f32::consts::FRAC_PI_2 * radius;
                    if s.abs() <= quarter {
                        let th = s / radius;
                        [p[0], radius * th.sin(), radius * th.cos()]
                    } else {
                        [p[0], radius * s.signum(), -(s.abs() - quarter)]
                    }
                }),
            ),
        };
        let (sn, cs) = yaw.sin_cos();
        rest.iter()
            .map(|&p| {
                let q = f(p);
                [
                    center[0] + cs * q[0] - sn * q[1],
                    center[1] + sn * q[0] + cs * q[1],
                    center[2] + q[2],
                ]
            })
            .collect()
    }
}

/// A cloth in a world: everything needed to build a [`crate::Solver`] and its initial
/// [`ClothState`].
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The cloth.
    pub mesh: ClothMesh,
    /// Solver and material parameters.
    pub params: SimParams,
    /// Static colliders.
    pub colliders: Vec<Collider>,
    /// Static or compliant pins.
    pub pins: Vec<Pin>,
    /// Initial pose of the cloth.
    pub pose: InitialPose,
}

impl Scene {
    /// The dataset napkin lying flat on a 1.6 x 1.2 m table (top at z = 0), centred.
    pub fn napkin() -> Self {
        let params = SimParams::default();
        let z = 0.5 * params.contact.thickness;
        Self {
            mesh: ClothMesh::napkin(),
            params,
            colliders: vec![Collider::table([0.0, 0.0], [0.8, 0.6], 0.0)],
            pins: Vec::new(),
            pose: InitialPose::Flat {
                center: [0.0, 0.0, z],
                yaw_rad: 0.0,
            },
        }
    }

    /// The benchmark scene: the napkin held flat 0.3 m above a floor plane (z = 0) and
    /// released at t = 0.
    pub fn drop() -> Self {
        Self {
            colliders: vec![Collider::floor(0.0)],
            pose: InitialPose::Flat {
                center: [0.0, 0.0, 0.3],
                yaw_rad: 0.0,
            },
            ..Self::napkin()
        }
    }

    /// The tablecloth (1.70 x 2.50 m) hanging over a bar 1.3 m above a 2.0 x 3.0 m table,
    /// at 8 substeps x 1 iteration. Each side hangs from the bar on 25 rows with no
    /// kinematic particle to tether to, and one Gauss-Seidel sweep per substep only
    /// carries the weight a few rows up: at the default 4 substeps the hanging cloth
    /// settles 10-12 % stretched (strain limiting included), at 8 about 3 %, for a third
    /// more time per frame (a hanging napkin's 10 rows need no more than 4).
    pub fn tablecloth() -> Self {
        let mut params = SimParams {
            substeps: 8,
            ..SimParams::default()
        };
        // A light tablecloth, draping in folds over the 2 cm bar (the napkin's stiffer
        // default has not been tried on the tablecloth scenario).
        params.material.bend_compliance = 100.0;
        let bar_r = 0.02;
        let bar = Collider {
            shape: Shape::Capsule {
                a: [-1.1, 0.0, 1.3],
                b: [1.1, 0.0, 1.3],
                radius: bar_r,
            },
            friction: Friction {
                static_coefficient: 0.8,
                dynamic_coefficient: 0.6,
            },
        };
        let radius = bar_r + 0.5 * params.contact.thickness;
        Self {
            mesh: ClothMesh::tablecloth(),
            params,
            colliders: vec![Collider::table([0.0, 0.0], [1.0, 1.5], 0.0), bar],
            pins: Vec::new(),
            pose: InitialPose::OverBar {
                center: [0.0, 0.0, 1.3],
                radius,
                yaw_rad: 0.0,
            },
        }
    }

    /// Randomises a flat pose: yaw uniform in (-π, π] and an x/y offset uniform in
    /// `±max_offset_m`, from `seed` (deterministic, platform independent).
    pub fn randomized(mut self, seed: u64, max_offset_m: f32) -> Self {
        let mut rng = SplitMix64(seed);
        let (dx, dy) = (
            rng.symmetric() * max_offset_m,
            rng.symmetric() * max_offset_m,
        );
        let dyaw = rng.symmetric() * std::f32::consts::PI;
        self.pose = match self.pose {
            InitialPose::Flat { center, yaw_rad } => InitialPose::Flat {
                center: [center[0] + dx, center[1] + dy, center[2]],
                yaw_rad: yaw_rad + dyaw,
            },
            InitialPose::OverBar {
                center,
                radius,
                yaw_rad,
            } => InitialPose::OverBar {
                center,
                radius,
                yaw_rad: yaw_rad + dyaw,
            },
        };
        self
    }

    /// The state at t = 0: the posed mesh at rest, static pins at their targets.
    pub fn initial_state(&self) -> ClothState {
        let mut x = self.pose.place(self.mesh.positions());
        for pin in &self.pins {
            if let (Some(t), Some(p)) = (pin.target, x.get_mut(pin.particle as usize))
                && pin.compliance == 0.0
            {
                *p = t;
            }
        }
        ClothState::from_positions(&self.mesh, x).expect("placed positions are finite")
    }

    /// Checks pins and colliders; params are checked by [`crate::Solver::new`].
    ///
    /// # Errors
    /// [`crate::SimError::InvalidParam`] naming the bad field.
    pub fn validate(&self) -> Result<()> {
        let n = self.mesh.particle_count();
        let mut seen = vec![false; n];
        for pin in &self.pins {
            let p = pin.particle as usize;
            check(p < n, "pins.particle", pin.particle as f64)?;
            check(!seen[p], "pins.particle (duplicate)", pin.particle as f64)?;
            seen[p] = true;
            check(
                pin.compliance.is_finite() && pin.compliance >= 0.0,
                "pins.compliance",
                pin.compliance as f64,
            )?;
            if let Some(t) = pin.target {
                for c in t {
                    check(c.is_finite(), "pins.target", c as f64)?;
                }
            }
        }
        for c in &self.colliders {
            let f = c.friction;
            for (name, v) in [
                (
                    "colliders.friction.static_coefficient",
                    f.static_coefficient,
                ),
                (
                    "colliders.friction.dynamic_coefficient",
                    f.dynamic_coefficient,
                ),
            ] {
                check(v.is_finite() && v >= 0.0, name, v as f64)?;
            }
            let vals: Vec<f32> = match c.shape {
                Shape::HalfSpace { height } => vec![height],
                Shape::Box {
                    center,
                    half_extents,
                } => {
                    for h in half_extents {
                        check(h > 0.0, "colliders.half_extents", h as f64)?;
                    }
                    center.to_vec()
                }
                Shape::Capsule { a, b, radius } => {
                    check(radius > 0.0, "colliders.radius", radius as f64)?;
                    a.iter().chain(b.iter()).copied().collect()
                }
            };
            for v in vals {
                check(v.is_finite(), "colliders", v as f64)?;
            }
        }
        match self.pose {
            InitialPose::Flat { center, yaw_rad }
            | InitialPose::OverBar {
                center, yaw_rad, ..
            } => {
                for c in center {
                    check(c.is_finite(), "pose.center", c as f64)?;
                }
                check(yaw_rad.is_finite(), "pose.yaw_rad", yaw_rad as f64)?;
            }
        }
        if let InitialPose::OverBar { radius, .. } = self.pose {
            check(
                radius.is_finite() && radius > 0.0,
                "pose.radius",
                radius as f64,
            )?;
        }
        Ok(())
    }
}

/// SplitMix64 (Steele et al.), enough for placing a cloth.
struct SplitMix64(u64);

impl SplitMix64 {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1).
    fn symmetric(&mut self) -> f32 {
        ((self.next() >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn randomized_is_deterministic_and_bounded() {
        let a = Scene::napkin().randomized(7, 0.15);
        let b = Scene::napkin().randomized(7, 0.15);
        assert_eq!(a.pose, b.pose);
        let c = Scene::napkin().randomized(8, 0.15);
        assert_ne!(a.pose, c.pose);
        if let InitialPose::Flat { center, yaw_rad } = a.pose {
            assert!(center[0].abs() <= 0.15 && center[1].abs() <= 0.15);
            assert!(yaw_rad.abs() <= std::f32::consts::PI);
        }
    }

    #[test]
    fn over_bar_pose_wraps_and_hangs() {
        let s = Scene::tablecloth();
        let st = s.initial_state();
        let zmax = st.positions().iter().map(|p| p[2]).fold(f32::MIN, f32::max);
        let zmin = st.positions().iter().map(|p| p[2]).fold(f32::MAX, f32::min);
        assert!(zmax > 1.3 && zmax < 1.33, "{zmax}");
        assert!(zmin > 0.0 && zmin < 0.2, "{zmin}");
    }
}
