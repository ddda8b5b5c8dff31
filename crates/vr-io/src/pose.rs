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
    /// y up, right-handed (OpenVR/SteamVR and OpenXR tracking spaces, WebXR): a rotation
    /// of +90° about x, `(x, y, z) -> (x, -z, y)`; an orientation is rotated the same way
    /// (`q -> r * q`, the controller's own axes stay as the runtime defines them).
    OpenVrY,
}

/// +90° about x: y-up right-handed tracking axes to the table's z-up axes.
fn y_up_to_z_up() -> UnitQuaternion<f32> {
    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f32::consts::FRAC_PI_2)
}

/// An OpenVR pose (`HmdMatrix34_t`: 3 x 4, row major, rotation in the first three
/// columns, translation in the fourth, metres) as a position and a unit quaternion
/// `[x, y, z, w]`, both still in the tracking frame.
///
/// The rotation part is orthonormalised first (the runtime's matrices carry float
/// noise), so the quaternion is unit even for a slightly skewed matrix.
pub fn from_pose_matrix(m: [[f32; 4]; 3]) -> ([f32; 3], [f32; 4]) {
    let r = nalgebra::Matrix3::new(
        m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2],
    );
    let q = UnitQuaternion::from_matrix(&r);
    (
        [m[0][3], m[1][3], m[2][3]],
        from_quaternion(&q.into_inner()),
    )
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
            TrackingUp::OpenVrY => [p[0], -p[2], p[1]],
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
            TrackingUp::OpenVrY => from_quaternion(
                &(y_up_to_z_up() * UnitQuaternion::from_quaternion(to_quaternion(normalize(q))))
                    .into_inner(),
            ),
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

    /// OpenVR's y-up, right-handed frame: 1.0 m up (y) is z = 1.0; the user faces -z, so
    /// 0.5 m ahead (z = -0.5) is y = +0.5 on the table.
    #[test]
    fn openvr_calibration_turns_y_up_into_z_up() {
        let c = Calibration {
            up: TrackingUp::OpenVrY,
            to_table: RigidTransform::new([0.0, 0.0, -0.75], IDENTITY),
        };
        let p = c.position([0.1, 0.8, -0.5]);
        assert!(
            (p[0] - 0.1).abs() < 1e-6 && (p[1] - 0.5).abs() < 1e-6,
            "{p:?}"
        );
        assert!((p[2] - 0.05).abs() < 1e-6, "{p:?}");
        // A yaw about the tracking y axis (up) is a yaw about the table's z axis, same sense
        // (both frames are right-handed).
        let yaw = c.orientation(axis_angle([0.0, 1.0, 0.0], 0.5));
        let expect = multiply(
            axis_angle([0.0, 0.0, 1.0], 0.5),
            axis_angle([1.0, 0.0, 0.0], std::f32::consts::FRAC_PI_2),
        );
        assert!(close(yaw, expect, 1e-6), "{yaw:?} vs {expect:?}");
        // The identity pose (controller level, pointing along -z) points along +y.
        let q = c.orientation(IDENTITY);
        let fwd = RigidTransform::new([0.0; 3], q).apply_point([0.0, 0.0, -1.0]);
        assert!((fwd[1] - 1.0).abs() < 1e-6, "{fwd:?}");
    }

    #[test]
    fn pose_matrices_become_position_and_quaternion() {
        // 90° about y, then 1, 2, 3 m: row-major 3 x 4 as OpenVR stores it.
        let (s, c) = (1.0f32, 0.0f32);
        let m = [[c, 0.0, s, 1.0], [0.0, 1.0, 0.0, 2.0], [-s, 0.0, c, 3.0]];
        let (p, q) = from_pose_matrix(m);
        assert_eq!(p, [1.0, 2.0, 3.0]);
        assert!(
            close(
                q,
                axis_angle([0.0, 1.0, 0.0], std::f32::consts::FRAC_PI_2),
                1e-6
            ),
            "{q:?}"
        );
        // Round trip through a rotation matrix for an arbitrary rotation, and float noise.
        let r = axis_angle([0.3, -0.5, 0.8], 2.1);
        let t = RigidTransform::new([0.0; 3], r);
        let cols = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]].map(|e| t.apply_point(e));
        let mut m = [[0.0f32; 4]; 3];
        for (row, mr) in m.iter_mut().enumerate() {
            for col in 0..3 {
                mr[col] = cols[col][row] * (1.0 + 1e-5 * (row + col) as f32);
            }
        }
        let (_, q) = from_pose_matrix(m);
        let n: f32 = q.iter().map(|x| x * x).sum();
        assert!((n - 1.0).abs() < 1e-5);
        assert!(close(q, r, 1e-4), "{q:?} vs {r:?}");
    }
}
