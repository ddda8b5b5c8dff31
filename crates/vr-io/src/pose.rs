//! Pose maths on `nalgebra`: quaternion normalisation and slerp for the trace
//! interpolation, rigid transforms, and the VR-to-table calibration.
//!
//! Quaternions cross the API as `[x, y, z, w]` arrays (the trace and recording order);
//! inside, they are `nalgebra::UnitQuaternion<f32>`.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// The identity rotation, `[x, y, z, w]`.
pub const IDENTITY: [f32; 4] = [0.0, 0.0, 0.0, 1.0];

/// `[x, y, z, w]` to a nalgebra quaternion (not normalised).
pub fn to_quaternion(q: [f32; 4]) -> Quaternion<f32> {
    Quaternion::new(q[3], q[0], q[1], q[2])
}

/// A nalgebra quaternion to `[x, y, z, w]`.
pub fn from_quaternion(q: &Quaternion<f32>) -> [f32; 4] {
    [q.i, q.j, q.k, q.w]
}

/// The unit quaternion of `q`; the identity for a zero or non-finite `q`.
///
/// A quaternion that is already unit to f32 precision is returned unchanged, so
/// normalising twice gives the same bits as normalising once (a recorded orientation
/// drives the solver exactly as the one it was recorded from).
pub fn normalize(q: [f32; 4]) -> [f32; 4] {
    let n2: f32 = q.iter().map(|x| x * x).sum();
    if !n2.is_finite() || n2 < 1e-24 {
        return IDENTITY;
    }
    if (n2 - 1.0).abs() <= 4.0 * f32::EPSILON {
        return q;
    }
    from_quaternion(&UnitQuaternion::from_quaternion(to_quaternion(q)).into_inner())
}

/// Spherical interpolation on the shorter arc from `a` (`u = 0`) to `b` (`u = 1`), both
/// normalised first; the result is a unit quaternion.
pub fn slerp(a: [f32; 4], b: [f32; 4], u: f32) -> [f32; 4] {
    let qa = UnitQuaternion::from_quaternion(to_quaternion(normalize(a)));
    let mut qb = UnitQuaternion::from_quaternion(to_quaternion(normalize(b)));
    if qa.coords.dot(&qb.coords) < 0.0 {
        // q and -q are the same rotation; the other sign is the shorter way round.
        qb = UnitQuaternion::new_unchecked(-qb.into_inner());
    }
    // With the signs aligned the two are at most 90° apart in 4-D, so slerp is defined;
    // nearly equal rotations fall back to a normalised lerp (nalgebra's own threshold).
    let q = qa
        .try_slerp(&qb, u, 1e-6)
        .unwrap_or_else(|| UnitQuaternion::new_normalize(qa.lerp(&qb, u)));
    from_quaternion(&q.into_inner())
}

/// A rotation of `angle_rad` about `axis` (normalised here), `[x, y, z, w]`.
pub fn axis_angle(axis: [f32; 3], angle_rad: f32) -> [f32; 4] {
    let axis = nalgebra::Unit::new_normalize(Vector3::from(axis));
    from_quaternion(&UnitQuaternion::from_axis_angle(&axis, angle_rad).into_inner())
}

/// The product `a * b` (rotate by `b`, then by `a`), `[x, y, z, w]`.
pub fn multiply(a: [f32; 4], b: [f32; 4]) -> [f32; 4] {
    from_quaternion(&(to_quaternion(a) * to_quaternion(b)))
}

/// A rigid transform (rotation, then translation), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidTransform {
    iso: Isometry3<f32>,
}

impl Default for RigidTransform {
    fn default() -> Self {
        Self::identity()
    }
}

impl RigidTransform {
    /// The identity.
    pub fn identity() -> Self {
        Self {
            iso: Isometry3::identity(),
        }
    }

    /// Rotation `rotation` (`[x, y, z, w]`, normalised here) followed by `translation`, m.
    pub fn new(translation: [f32; 3], rotation: [f32; 4]) -> Self {
        Self {
            iso: Isometry3::from_parts(
                Translation3::from(Vector3::from(translation)),
                UnitQuaternion::from_quaternion(to_quaternion(normalize(rotation))),
            ),
        }
    }

    /// A rotation of `yaw_rad` about +z followed by `translation` (placing a cloth or a
    /// table frame on the table plane).
    pub fn yaw(translation: [f32; 3], yaw_rad: f32) -> Self {
        Self::new(translation, axis_angle([0.0, 0.0, 1.0], yaw_rad))
    }

    /// `self` after `other` (apply `other` first).
    pub fn compose(&self, other: &RigidTransform) -> Self {
        Self {
            iso: self.iso * other.iso,
        }
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Self {
        Self {
            iso: self.iso.inverse(),
        }
    }

    /// A point mapped by the transform.
    pub fn apply_point(&self, p: [f32; 3]) -> [f32; 3] {
        let q = self.iso * nalgebra::Point3::from(p);
        [q.x, q.y, q.z]
    }

    /// An orientation mapped by the transform's rotation, `[x, y, z, w]`.
    pub fn apply_rotation(&self, q: [f32; 4]) -> [f32; 4] {
        let r = self.iso.rotation * UnitQuaternion::from_quaternion(to_quaternion(normalize(q)));
        from_quaternion(&r.into_inner())
    }
}

/// Which way is up in the tracking system's frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum TrackingUp {
    /// z up already (robotics convention; no axis change).
    #[default]
    Z,
    /// y up, left-handed (Unity / SteamVR through Unity): `(x, y, z) -> (x, z, y)` and
    /// `q -> (w, -x, -z, -y)`, the conversion of the IRI exporter (domain notes §4.3).
    UnityY,
}

/// The VR-to-table calibration: the axis change of the tracking system, then a rigid
/// transform that puts the table top at z = 0 (table frame: z up, metres).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Calibration {
    /// Up axis (and handedness) of the tracking frame.
    pub up: TrackingUp,
    /// Tracking frame (after the axis change) to table frame.
    pub to_table: RigidTransform,
}

impl Calibration {
    /// A tracked position in the table frame.
    pub fn position(&self, p: [f32; 3]) -> [f32; 3] {
        let p = match self.up {
            TrackingUp::Z => p,
            TrackingUp::UnityY => [p[0], p[2], p[1]],
        };
        self.to_table.apply_point(p)
    }

    /// A tracked orientation (`[x, y, z, w]`) in the table frame.
    pub fn orientation(&self, q: [f32; 4]) -> [f32; 4] {
        let q = match self.up {
            TrackingUp::Z => q,
            // Unity (x, y, z, w) -> (-x, -z, -y, w): swapping y and z flips handedness,
            // which negates the rotation's sense.
            TrackingUp::UnityY => [-q[0], -q[2], -q[1], q[3]],
        };
        self.to_table.apply_rotation(q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f32; 4], b: [f32; 4], tol: f32) -> bool {
        // q and -q are the same rotation.
        let d = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f32::max);
        let e = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x + y).abs())
            .fold(0.0, f32::max);
        d.min(e) <= tol
    }

    #[test]
    fn slerp_takes_the_shorter_arc_and_hits_the_ends() {
        let a = IDENTITY;
        let b = axis_angle([0.0, 0.0, 1.0], 1.0);
        assert!(close(slerp(a, b, 0.0), a, 1e-6));
        assert!(close(slerp(a, b, 1.0), b, 1e-6));
        assert!(close(
            slerp(a, b, 0.5),
            axis_angle([0.0, 0.0, 1.0], 0.5),
            1e-6
        ));
        // -b is the same rotation: the path must still be the 0.5 rad one.
        let nb = b.map(|x| -x);
        assert!(close(
            slerp(a, nb, 0.5),
            axis_angle([0.0, 0.0, 1.0], 0.5),
            1e-6
        ));
    }

    #[test]
    fn normalize_is_idempotent_and_rejects_zero() {
        let q = normalize([1.0, 2.0, 3.0, 4.0]);
        assert_eq!(normalize(q), q);
        assert_eq!(normalize([0.0; 4]), IDENTITY);
        assert_eq!(normalize([f32::NAN, 0.0, 0.0, 1.0]), IDENTITY);
    }

    #[test]
    fn rigid_transforms_compose_and_invert() {
        let t = RigidTransform::yaw([1.0, 2.0, 0.0], std::f32::consts::FRAC_PI_2);
        let p = t.apply_point([1.0, 0.0, 0.5]);
        assert!((p[0] - 1.0).abs() < 1e-6 && (p[1] - 3.0).abs() < 1e-6 && p[2] == 0.5);
        let back = t.inverse().compose(&t).apply_point([0.3, -0.2, 0.1]);
        assert!((back[0] - 0.3).abs() < 1e-6 && (back[1] + 0.2).abs() < 1e-6);
    }

    #[test]
    fn unity_calibration_swaps_y_and_z() {
        let c = Calibration {
            up: TrackingUp::UnityY,
            to_table: RigidTransform::new([0.0, 0.0, -0.75], IDENTITY),
        };
        // A point 0.8 m up in Unity (y) is 5 cm above a table top at 0.75 m.
        let p = c.position([0.1, 0.8, 0.2]);
        assert!((p[0] - 0.1).abs() < 1e-6 && (p[1] - 0.2).abs() < 1e-6);
        assert!((p[2] - 0.05).abs() < 1e-6);
        // A Unity yaw (about y) becomes a rotation about z.
        let yaw = c.orientation([0.0, (0.25f32).sin(), 0.0, (0.25f32).cos()]);
        assert!(
            close(yaw, axis_angle([0.0, 0.0, 1.0], -0.5), 1e-6),
            "{yaw:?}"
        );
    }
}
