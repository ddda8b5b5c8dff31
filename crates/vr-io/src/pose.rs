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

    /// The translation, m.
    pub fn translation(&self) -> [f32; 3] {
        let t = self.iso.translation.vector;
        [t.x, t.y, t.z]
    }

    /// The rotation, `[x, y, z, w]`.
    pub fn rotation(&self) -> [f32; 4] {
        from_quaternion(&self.iso.rotation.into_inner())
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
/// The rotation part is orthonormalised (the runtime's matrices carry float noise), so
/// the quaternion is unit even for a slightly skewed matrix.
pub fn from_pose_matrix(m: [[f32; 4]; 3]) -> ([f32; 3], [f32; 4]) {
    let r = nalgebra::Matrix3::from_fn(|row, col| m[row][col]);
    // Shepperd's closed form, exact for a rotation matrix, then the iterative nearest
    // rotation from there. (The iteration alone, started at the identity, stops early on
    // a quarter turn: 90° about x came out as 2.4°.)
    let guess = UnitQuaternion::new_normalize(
        UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r))
            .into_inner(),
    );
    let q = UnitQuaternion::from_matrix_eps(&r, f32::EPSILON, 32, guess);
    (
        [m[0][3], m[1][3], m[2][3]],
        from_quaternion(&q.into_inner()),
    )
}

/// An OpenVR quaternion (`HmdQuaternionf_t`, ordered `w, x, y, z`) as `[x, y, z, w]`.
pub fn from_openvr_quaternion(wxyz: [f32; 4]) -> [f32; 4] {
    [wxyz[1], wxyz[2], wxyz[3], wxyz[0]]
}

/// `[x, y, z, w]` in OpenVR's order `w, x, y, z`.
pub fn to_openvr_quaternion(q: [f32; 4]) -> [f32; 4] {
    [q[3], q[0], q[1], q[2]]
}

/// A position and an orientation (`[x, y, z, w]`, normalised here) as an OpenVR pose
/// matrix (`HmdMatrix34_t`: 3 x 4, row major), the inverse of [`from_pose_matrix`].
pub fn to_pose_matrix(position: [f32; 3], orientation: [f32; 4]) -> [[f32; 4]; 3] {
    let r =
        UnitQuaternion::from_quaternion(to_quaternion(normalize(orientation))).to_rotation_matrix();
    let r = r.matrix();
    std::array::from_fn(|row| [r[(row, 0)], r[(row, 1)], r[(row, 2)], position[row]])
}

/// [`from_pose_matrix`] for a matrix from outside: `None` unless every entry is finite and
/// the rotation part is a proper rotation (determinant near +1, so not a reflection, a
/// scale or a zero matrix, which a runtime reports for a device it has lost).
pub fn try_from_pose_matrix(m: [[f32; 4]; 3]) -> Option<([f32; 3], [f32; 4])> {
    if m.iter().flatten().any(|v| !v.is_finite()) {
        return None;
    }
    let r = nalgebra::Matrix3::from_fn(|row, col| m[row][col]);
    // Runtime matrices are orthonormal to about 1e-6; 1e-2 only refuses what is not a
    // rotation at all.
    if (r.determinant() - 1.0).abs() > 1e-2 {
        return None;
    }
    Some(from_pose_matrix(m))
}

/// Where a calibration tracker sits in the table frame: it is placed at a known point of
/// the table (say a corner, or a mark at the centre), its axes in a known direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackerMount {
    /// The tracker's origin in the table frame, m (table top at z = 0; a puck lying on the
    /// table has its origin a little above it).
    pub position: [f32; 3],
    /// The tracker's orientation in the table frame, `[x, y, z, w]`, with the tracking
    /// frame's axes already turned z up (see [`TrackingUp`]).
    pub orientation: [f32; 4],
    /// Take only the tracker's heading (its rotation about the vertical) and keep the
    /// tracking system's up as the table's up, so a tracker that sits a little tilted does
    /// not tilt the table. Tracking systems level their frames with gravity, so this is
    /// the default.
    pub level: bool,
}

impl Default for TrackerMount {
    /// A tracker at the table frame's origin, on the table top, axes along the table's.
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            orientation: IDENTITY,
            level: true,
        }
    }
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
    /// The calibration that puts a tracker, seen at `position` / `orientation` in the
    /// tracking frame (`up` axes), at its known `mount` in the table frame.
    ///
    /// The table frame is the tracker's frame moved to the mount: `to_table` maps the
    /// tracker's pose (after the axis change) onto `mount`'s. With `mount.level` only the
    /// heading of that map is kept (a rotation about z), and the tracker's origin still
    /// lands exactly on `mount.position`.
    pub fn from_tracker(
        up: TrackingUp,
        position: [f32; 3],
        orientation: [f32; 4],
        mount: &TrackerMount,
    ) -> Self {
        let axes = Calibration {
            up,
            to_table: RigidTransform::identity(),
        };
        let seen = RigidTransform::new(axes.position(position), axes.orientation(orientation));
        let placed = RigidTransform::new(mount.position, mount.orientation);
        let mut to_table = placed.compose(&seen.inverse());
        if mount.level {
            // The heading of the map: where it sends the x axis, projected on the table.
            let x = to_table.iso.rotation * Vector3::x();
            let yaw = if x.x.abs() + x.y.abs() > 1e-6 {
                x.y.atan2(x.x)
            } else {
                // x maps onto the vertical (a tracker mounted on its side with x up): take
                // the heading from y instead.
                let y = to_table.iso.rotation * Vector3::y();
                y.y.atan2(y.x) - std::f32::consts::FRAC_PI_2
            };
            let rotation = axis_angle([0.0, 0.0, 1.0], yaw);
            let turned = RigidTransform::new([0.0; 3], rotation).apply_point(seen.translation());
            let t = std::array::from_fn(|k| mount.position[k] - turned[k]);
            to_table = RigidTransform::new(t, rotation);
        }
        Self { up, to_table }
    }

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

    fn near3(a: [f32; 3], b: [f32; 3], tol: f32) -> bool {
        a.iter().zip(&b).all(|(x, y)| (x - y).abs() <= tol)
    }

    fn determinant(m: &[[f32; 4]; 3]) -> f32 {
        nalgebra::Matrix3::from_fn(|r, c| m[r][c]).determinant()
    }

    #[test]
    fn openvr_quaternions_are_ordered_w_x_y_z() {
        // 90° about y: (w, x, y, z) = (cos 45°, 0, sin 45°, 0).
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let q = from_openvr_quaternion([h, 0.0, h, 0.0]);
        assert_eq!(q, [0.0, h, 0.0, h]);
        assert!(close(
            q,
            axis_angle([0.0, 1.0, 0.0], std::f32::consts::FRAC_PI_2),
            1e-6
        ));
        assert_eq!(to_openvr_quaternion(q), [h, 0.0, h, 0.0]);
        // The identity is w = 1 first in OpenVR, last here.
        assert_eq!(from_openvr_quaternion([1.0, 0.0, 0.0, 0.0]), IDENTITY);
    }

    /// Known rotations as OpenVR matrices: about each axis by 90°, and the half turn.
    #[test]
    fn pose_matrices_of_known_rotations() {
        let quarter = std::f32::consts::FRAC_PI_2;
        // Rotation about z by 90°: x -> y, y -> -x (columns are the images of the axes).
        let z90 = [
            [0.0, -1.0, 0.0, 0.5],
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, -0.5],
        ];
        let (p, q) = from_pose_matrix(z90);
        assert_eq!(p, [0.5, 0.0, -0.5]);
        assert!(
            close(q, axis_angle([0.0, 0.0, 1.0], quarter), 1e-6),
            "{q:?}"
        );
        // Rotation about x by 90°: y -> z, z -> -y.
        let x90 = [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, -1.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
        ];
        let (_, q) = from_pose_matrix(x90);
        assert!(
            close(q, axis_angle([1.0, 0.0, 0.0], quarter), 1e-6),
            "{q:?}"
        );
        // Half turn about y: x -> -x, z -> -z (the quaternion's w is 0).
        let y180 = [
            [-1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0, 0.0],
        ];
        let (_, q) = from_pose_matrix(y180);
        assert!(close(q, [0.0, 1.0, 0.0, 0.0], 1e-6), "{q:?}");
        for m in [z90, x90, y180] {
            assert!((determinant(&m) - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn pose_matrices_round_trip() {
        for (i, (axis, angle)) in [
            ([0.0, 0.0, 1.0], 0.0),
            ([0.3, -0.5, 0.8], 2.1),
            ([1.0, 1.0, 0.0], -0.7),
            ([0.0, 1.0, 0.0], 3.1),
        ]
        .into_iter()
        .enumerate()
        {
            let q = axis_angle(axis, angle);
            let p = [0.1 * i as f32, -0.2, 1.5];
            let m = to_pose_matrix(p, q);
            assert!((determinant(&m) - 1.0).abs() < 1e-5, "case {i}");
            let (p2, q2) = try_from_pose_matrix(m).expect("a rotation matrix");
            assert_eq!(p2, p, "case {i}");
            assert!(close(q2, q, 1e-5), "case {i}: {q2:?} vs {q:?}");
            // And back to the same matrix.
            let m2 = to_pose_matrix(p2, q2);
            let err = m
                .iter()
                .flatten()
                .zip(m2.iter().flatten())
                .map(|(a, b)| (a - b).abs());
            assert!(err.fold(0.0, f32::max) < 1e-5, "case {i}");
        }
    }

    #[test]
    fn reflections_and_lost_poses_are_not_poses() {
        // x mirrored: a left-handed basis (determinant -1).
        let mirror = [
            [-1.0, 0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
        ];
        assert!((determinant(&mirror) + 1.0).abs() < 1e-6);
        assert_eq!(try_from_pose_matrix(mirror), None);
        assert_eq!(try_from_pose_matrix([[0.0; 4]; 3]), None);
        let mut nan = to_pose_matrix([0.0; 3], IDENTITY);
        nan[1][3] = f32::NAN;
        assert_eq!(try_from_pose_matrix(nan), None);
    }

    /// The y-up to z-up change on named axes: up stays up, SteamVR's forward (-z, where
    /// the user faces at the start) is the table's +y, right (+x) stays +x, and the map is
    /// a proper rotation (determinant +1: handedness kept, no axis mirrored).
    #[test]
    fn y_up_to_z_up_on_named_axes() {
        let c = Calibration {
            up: TrackingUp::OpenVrY,
            to_table: RigidTransform::identity(),
        };
        let up = c.position([0.0, 1.0, 0.0]);
        let forward = c.position([0.0, 0.0, -1.0]);
        let right = c.position([1.0, 0.0, 0.0]);
        assert_eq!(up, [0.0, 0.0, 1.0]);
        assert_eq!(forward, [0.0, 1.0, 0.0]);
        assert_eq!(right, [1.0, 0.0, 0.0]);
        let m = nalgebra::Matrix3::from_columns(&[
            Vector3::from(right),
            Vector3::from(c.position([0.0, 1.0, 0.0])),
            Vector3::from(c.position([0.0, 0.0, 1.0])),
        ]);
        assert_eq!(m.determinant(), 1.0);
        // right x forward = up in both frames (right-handed before and after).
        let (r, f) = (Vector3::from(right), Vector3::from(forward));
        assert_eq!(r.cross(&f), Vector3::from(up));
        let (r0, f0) = (Vector3::<f32>::x(), -Vector3::<f32>::z());
        assert_eq!(r0.cross(&f0), Vector3::y());
        // Orientations turn with the positions: a controller's own axis (its x, y or z,
        // as SteamVR defines them), seen in the tracking frame and then converted, is
        // where its converted orientation sends that same own axis.
        let q = axis_angle([0.2, 0.9, -0.4], 1.3);
        let seen = RigidTransform::new([0.0; 3], q);
        let table = RigidTransform::new([0.0; 3], c.orientation(q));
        for e in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]] {
            let a = c.position(seen.apply_point(e));
            let b = table.apply_point(e);
            assert!(near3(a, b, 1e-6), "{e:?}: {a:?} vs {b:?}");
        }
        // Pose matrices converted this way stay proper rotations.
        let m = to_pose_matrix([0.0; 3], c.orientation(q));
        assert!((determinant(&m) - 1.0).abs() < 1e-5);
    }

    /// A tracker lying on the table at a known corner calibrates the table frame: its
    /// origin lands on the mount point, and a point beside it lands beside the mount.
    #[test]
    fn tracker_calibration_puts_the_tracker_on_its_mount() {
        // The tracker, seen in SteamVR: 0.8 m up, 1 m ahead, turned 30° about up.
        let yaw = 30f32.to_radians();
        let seen_p = [0.2, 0.8, -1.0];
        let seen_q = axis_angle([0.0, 1.0, 0.0], yaw);
        // In the table frame it lies at the corner (-0.25, -0.25), origin 1 cm up, and its
        // own axes (turned z up) are the table's.
        let mount = TrackerMount {
            position: [-0.25, -0.25, 0.01],
            orientation: axis_angle([1.0, 0.0, 0.0], std::f32::consts::FRAC_PI_2),
            level: false,
        };
        for level in [false, true] {
            let mount = TrackerMount { level, ..mount };
            let c = Calibration::from_tracker(TrackingUp::OpenVrY, seen_p, seen_q, &mount);
            assert!(
                near3(c.position(seen_p), mount.position, 1e-5),
                "level {level}"
            );
            assert!(
                close(c.orientation(seen_q), mount.orientation, 1e-5),
                "level {level}: {:?}",
                c.orientation(seen_q)
            );
            // 0.1 m along the tracker's own x axis (its right) is 0.1 m along the table's x.
            let beside = RigidTransform::new(seen_p, seen_q).apply_point([0.1, 0.0, 0.0]);
            let p = c.position(beside);
            assert!(near3(p, [-0.15, -0.25, 0.01], 1e-5), "level {level}: {p:?}");
            // 0.5 m straight up in SteamVR is 0.5 m up above the table.
            let above = c.position([seen_p[0], seen_p[1] + 0.5, seen_p[2]]);
            assert!(
                near3(above, [-0.25, -0.25, 0.51], 1e-5),
                "level {level}: {above:?}"
            );
        }
    }

    /// A tilted tracker tilts the table unless `level`, which keeps only its heading.
    #[test]
    fn level_tracker_calibration_ignores_tilt() {
        let tilt = axis_angle([1.0, 0.0, 0.0], 0.1);
        let seen_q = multiply(axis_angle([0.0, 1.0, 0.0], 0.4), tilt);
        let seen_p = [0.0, 0.75, -0.6];
        let mount = TrackerMount {
            position: [0.0, 0.0, 0.0],
            orientation: axis_angle([1.0, 0.0, 0.0], std::f32::consts::FRAC_PI_2),
            level: true,
        };
        let c = Calibration::from_tracker(TrackingUp::OpenVrY, seen_p, seen_q, &mount);
        // Vertical in SteamVR stays vertical on the table.
        let a = c.position([1.0, 0.0, 1.0]);
        let b = c.position([1.0, 2.0, 1.0]);
        assert!(near3(
            [b[0] - a[0], b[1] - a[1], b[2] - a[2]],
            [0.0, 0.0, 2.0],
            1e-5
        ));
        assert!(near3(c.position(seen_p), [0.0; 3], 1e-5));
        // Without `level` the same tilt comes through: vertical is no longer vertical.
        let tilted = Calibration::from_tracker(
            TrackingUp::OpenVrY,
            seen_p,
            seen_q,
            &TrackerMount {
                level: false,
                ..mount
            },
        );
        let a = tilted.position([1.0, 0.0, 1.0]);
        let b = tilted.position([1.0, 2.0, 1.0]);
        assert!((b[2] - a[2] - 2.0).abs() > 1e-3, "{a:?} {b:?}");
    }
}
