//! The recording data model: a [`Header`] plus a stream of [`Frame`]s.

use serde::{Deserialize, Serialize};

/// The on-disk schema version this crate writes and the newest it reads.
pub const SCHEMA_VERSION: u32 = 1;

// The grasp-point registry: defined here once (names, order, kinds and the grid mapping,
// `grid_grasp_points`). dataset owns it because it is part of the on-disk schema (every
// header lists the points) and the positional reader needs it without a mesh. The root
// passes it to the solver (`clothtool::episode::registry_grasp_points`); vr-io's scripts
// take positions in this order.

/// Number of grasp points on a cloth: 4 corners + 4 edge midpoints.
pub const GRASP_POINTS: usize = 8;

/// Canonical grasp-point names, in recording order: the corners `c0..c3`, then the
/// midpoints of edges c0-c1, c1-c2, c2-c3, c3-c0 (domain notes §7.1).
pub const GRASP_POINT_NAMES: [&str; GRASP_POINTS] =
    ["c0", "c1", "c2", "c3", "m01", "m12", "m23", "m30"];

/// The writer string stamped into every file this build writes.
pub fn writer_version() -> String {
    format!("clothtool {}", env!("CARGO_PKG_VERSION"))
}

/// Which world axis points up (away from the table).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum UpAxis {
    /// z up (robotics convention, the clothtool default).
    #[default]
    Z,
    /// y up (Unity / OpenVR convention).
    Y,
}

impl UpAxis {
    /// The lowercase name used on disk (`"z"` or `"y"`).
    pub fn as_str(self) -> &'static str {
        match self {
            UpAxis::Z => "z",
            UpAxis::Y => "y",
        }
    }

    /// Parses `"z"`/`"y"` (case-insensitive).
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "z" | "Z" => Some(UpAxis::Z),
            "y" | "Y" => Some(UpAxis::Y),
            _ => None,
        }
    }
}

/// What kind of cloth location a grasp point is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspPointKind {
    /// A cloth corner.
    Corner,
    /// The midpoint of a cloth edge.
    EdgeMid,
}

impl GraspPointKind {
    /// The name used on disk.
    pub fn as_str(self) -> &'static str {
        match self {
            GraspPointKind::Corner => "corner",
            GraspPointKind::EdgeMid => "edge_mid",
        }
    }

    /// The kind of the registry's `index`-th grasp point (`0..4` corners, then midpoints).
    pub fn of_index(index: usize) -> Self {
        if index < 4 {
            GraspPointKind::Corner
        } else {
            GraspPointKind::EdgeMid
        }
    }

    /// Parses the on-disk name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "corner" => Some(GraspPointKind::Corner),
            "edge_mid" => Some(GraspPointKind::EdgeMid),
            _ => None,
        }
    }
}

/// One of the 8 grasp points, mapped onto cloth particles.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct GraspPointDef {
    /// Name (`c0`..`c3`, `m01`, `m12`, `m23`, `m30`).
    pub name: String,
    /// Corner or edge midpoint.
    pub kind: GraspPointKind,
    /// The particle (corner, or odd edge) or the particle pair (even edge) it sits on.
    pub particles: Vec<u32>,
}

/// Static description of the cloth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClothInfo {
    /// Free-form cloth name (`napkin`, `tablecloth`, ...).
    pub name: String,
    /// Grid rows (particles along the cloth's v direction); 0 if the mesh is not a grid.
    pub rows: u32,
    /// Grid columns (particles along the cloth's u direction); 0 if the mesh is not a grid.
    pub cols: u32,
    /// Physical size `[width along u, height along v]`, metres.
    pub size_m: [f64; 2],
    /// Number of particles in every frame.
    pub particle_count: u32,
    /// Particle radius (half the cloth thickness), metres.
    pub particle_radius_m: f64,
    /// Triangle topology, particle indices, counter-clockwise seen from above at rest.
    pub triangles: Vec<[u32; 3]>,
}

impl ClothInfo {
    /// A rectangular `rows x cols` grid cloth of `width x height` metres, row-major
    /// (particle `p = r * cols + c`), two triangles per cell.
    ///
    /// # Panics
    /// If `rows < 2` or `cols < 2`.
    pub fn grid(name: &str, rows: u32, cols: u32, width_m: f64, height_m: f64) -> Self {
        assert!(
            rows >= 2 && cols >= 2,
            "a grid cloth needs at least 2x2 particles"
        );
        let mut triangles = Vec::with_capacity(2 * ((rows - 1) * (cols - 1)) as usize);
        for r in 0..rows - 1 {
            for c in 0..cols - 1 {
                let p = r * cols + c;
                triangles.push([p, p + 1, p + cols + 1]);
                triangles.push([p, p + cols + 1, p + cols]);
            }
        }
        ClothInfo {
            name: name.to_owned(),
            rows,
            cols,
            size_m: [width_m, height_m],
            particle_count: rows * cols,
            particle_radius_m: 0.0015,
            triangles,
        }
    }

    /// True when the cloth is a `rows x cols` particle grid.
    pub fn is_grid(&self) -> bool {
        self.rows >= 2 && self.cols >= 2 && self.rows * self.cols == self.particle_count
    }

    /// The rest position of particle `p` of a grid cloth, flat in the z = 0 plane,
    /// centred on the origin (u along x, v along y).
    pub fn grid_rest_position(&self, p: u32) -> [f32; 3] {
        let (r, c) = (p / self.cols, p % self.cols);
        let u = f64::from(c) / f64::from(self.cols - 1);
        let v = f64::from(r) / f64::from(self.rows - 1);
        [
            ((u - 0.5) * self.size_m[0]) as f32,
            ((v - 0.5) * self.size_m[1]) as f32,
            0.0,
        ]
    }
}

/// The 8 standard grasp points of a `rows x cols` grid: corners `c0=(0,0)`,
/// `c1=(0,cols-1)`, `c2=(rows-1,cols-1)`, `c3=(rows-1,0)`, then the edge midpoints
/// `m01` (row 0), `m12` (last column), `m23` (last row), `m30` (column 0). An edge with
/// an even particle count has its midpoint between two particles, so it maps to both.
pub fn grid_grasp_points(rows: u32, cols: u32) -> Vec<GraspPointDef> {
    let at = |r: u32, c: u32| r * cols + c;
    let mids = |n: u32| -> Vec<u32> {
        if n % 2 == 1 {
            vec![n / 2]
        } else {
            vec![n / 2 - 1, n / 2]
        }
    };
    let (lr, lc) = (rows - 1, cols - 1);
    let corners = [at(0, 0), at(0, lc), at(lr, lc), at(lr, 0)];
    let mut out: Vec<GraspPointDef> = corners
        .iter()
        .enumerate()
        .map(|(i, &p)| GraspPointDef {
            name: GRASP_POINT_NAMES[i].to_owned(),
            kind: GraspPointKind::of_index(i),
            particles: vec![p],
        })
        .collect();
    let edges: [Vec<u32>; 4] = [
        mids(cols).into_iter().map(|c| at(0, c)).collect(),
        mids(rows).into_iter().map(|r| at(r, lc)).collect(),
        mids(cols).into_iter().map(|c| at(lr, lc - c)).collect(),
        mids(rows).into_iter().map(|r| at(lr - r, 0)).collect(),
    ];
    for (i, particles) in edges.into_iter().enumerate() {
        let mut particles = particles;
        particles.sort_unstable();
        out.push(GraspPointDef {
            name: GRASP_POINT_NAMES[4 + i].to_owned(),
            kind: GraspPointKind::of_index(4 + i),
            particles,
        });
    }
    out
}

/// What the demonstration was meant to do.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, Default)]
pub struct TaskInfo {
    /// Manipulation sequence code, e.g. `2PM_2PCM` (one grasp code per manipulation).
    pub sequence: String,
    /// Intended path of cloth-state labels, e.g. `["FL", "FO_H", "FO_H2"]`.
    pub path: Vec<String>,
    /// Repetition index of this sequence.
    pub repetition: u32,
    /// Random seed that generated the demonstration, if any.
    pub seed: Option<u64>,
    /// Free-form `(key, value)` tags, in order.
    pub tags: Vec<(String, String)>,
}

/// Everything about a recording that does not change per frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Schema version of the file (see [`SCHEMA_VERSION`]).
    pub schema_version: u32,
    /// Program that wrote the file, e.g. `clothtool 0.1.0`.
    pub writer: String,
    /// The cloth.
    pub cloth: ClothInfo,
    /// World up axis.
    pub up_axis: UpAxis,
    /// Length unit; always `"m"` for files clothtool writes.
    pub length_unit: String,
    /// Time unit; always `"s"` for files clothtool writes.
    pub time_unit: String,
    /// Nominal frame rate, Hz (10 by default).
    pub sample_rate_hz: f64,
    /// The 8 grasp points.
    pub grasp_points: Vec<GraspPointDef>,
    /// Task metadata.
    pub task: TaskInfo,
}

impl Header {
    /// A header for a grid cloth with the standard grasp points, 10 Hz, z up.
    pub fn for_grid(cloth: ClothInfo) -> Self {
        let grasp_points = if cloth.is_grid() {
            grid_grasp_points(cloth.rows, cloth.cols)
        } else {
            Vec::new()
        };
        Header {
            schema_version: SCHEMA_VERSION,
            writer: writer_version(),
            cloth,
            up_axis: UpAxis::Z,
            length_unit: "m".to_owned(),
            time_unit: "s".to_owned(),
            sample_rate_hz: 10.0,
            grasp_points,
            task: TaskInfo::default(),
        }
    }

    /// The napkin of the reference dataset: 0.5 x 0.5 m, 20 x 20 particles.
    pub fn napkin() -> Self {
        Self::for_grid(ClothInfo::grid("napkin", 20, 20, 0.5, 0.5))
    }
}

/// Which controller (if any) holds a grasp point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize, Hash)]
#[serde(rename_all = "lowercase")]
pub enum Holder {
    /// Not grasped.
    #[default]
    None,
    /// Held by the left controller.
    Left,
    /// Held by the right controller.
    Right,
}

impl Holder {
    /// The on-disk name.
    pub fn as_str(self) -> &'static str {
        match self {
            Holder::None => "none",
            Holder::Left => "left",
            Holder::Right => "right",
        }
    }

    /// Parses the on-disk name.
    pub fn parse(s: &str) -> Option<Self> {
        match s {
            "none" => Some(Holder::None),
            "left" => Some(Holder::Left),
            "right" => Some(Holder::Right),
            _ => None,
        }
    }

    /// `0` none, `1` left, `2` right (the integer used in arrays).
    pub fn code(self) -> i8 {
        match self {
            Holder::None => 0,
            Holder::Left => 1,
            Holder::Right => 2,
        }
    }

    /// Inverse of [`Holder::code`].
    pub fn from_code(code: i8) -> Option<Self> {
        match code {
            0 => Some(Holder::None),
            1 => Some(Holder::Left),
            2 => Some(Holder::Right),
            _ => None,
        }
    }
}

/// A tracked VR controller in one frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Controller {
    /// Position, metres, world frame.
    pub position: [f32; 3],
    /// Orientation quaternion `[x, y, z, w]`.
    pub orientation: [f32; 4],
    /// Analog trigger, 0 (released) ..= 1 (fully pressed).
    pub trigger: f32,
    /// Grip button pressed.
    pub grip: bool,
    /// Trackpad (or thumbstick) pressed.
    pub trackpad: bool,
    /// Trackpad touch position, each axis in -1..=1.
    pub trackpad_axis: [f32; 2],
    /// Whether the tracking system had a valid pose this frame.
    pub tracked: bool,
}

impl Default for Controller {
    fn default() -> Self {
        Controller {
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            trigger: 0.0,
            grip: false,
            trackpad: false,
            trackpad_axis: [0.0; 2],
            tracked: false,
        }
    }
}

/// A grasp point's pose in one frame and who holds it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GraspPointState {
    /// Position, metres, world frame.
    pub position: [f32; 3],
    /// Orientation quaternion `[x, y, z, w]`.
    pub orientation: [f32; 4],
    /// Which controller grasps it.
    pub holder: Holder,
}

impl Default for GraspPointState {
    fn default() -> Self {
        GraspPointState {
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            holder: Holder::None,
        }
    }
}

/// Index of the left controller in [`Frame::controllers`].
pub const LEFT: usize = 0;
/// Index of the right controller in [`Frame::controllers`].
pub const RIGHT: usize = 1;

/// One recorded sample.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Frame {
    /// Frame index, 0-based, consecutive.
    pub index: u32,
    /// Time since the start of the recording, nanoseconds.
    pub t_ns: u64,
    /// All particle positions, metres, world frame.
    pub positions: Vec<[f32; 3]>,
    /// Left (index 0) and right (index 1) controller.
    pub controllers: [Controller; 2],
    /// The 8 grasp points, in header order.
    pub grasp_points: [GraspPointState; GRASP_POINTS],
    /// Children of a positional frame that no field of the model maps to, kept as opaque
    /// XML so converting a recording loses nothing (empty for clothtool's own recordings
    /// and whenever [`crate::ReadOptions::keep_unmapped`] is off).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub extra: Vec<Opaque>,
}

/// One element of a source file that the recording model has no field for, kept verbatim
/// as XML: for example a frame child of the published layout that no layout profile maps.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Opaque {
    /// Its position among the frame element's children in the source file.
    pub child: u32,
    /// The element itself, as one well-formed XML element (`<Name ...>...</Name>`).
    pub xml: String,
}

impl Frame {
    /// A frame with the given index, time and positions and idle controllers.
    pub fn new(index: u32, t_ns: u64, positions: Vec<[f32; 3]>) -> Self {
        Frame {
            index,
            t_ns,
            positions,
            ..Frame::default()
        }
    }

    /// Time in seconds.
    pub fn time_s(&self) -> f64 {
        self.t_ns as f64 * 1e-9
    }

    /// True when no grasp point is held by any controller.
    pub fn is_released(&self) -> bool {
        self.grasp_points.iter().all(|g| g.holder == Holder::None)
    }

    /// Fills each grasp point's position from the particles it maps to (their mean).
    /// Orientation and holder are left unchanged.
    pub fn update_grasp_positions(&mut self, defs: &[GraspPointDef]) {
        for (state, def) in self.grasp_points.iter_mut().zip(defs) {
            let mut sum = [0.0f64; 3];
            let mut n = 0.0;
            for &p in &def.particles {
                if let Some(x) = self.positions.get(p as usize) {
                    for k in 0..3 {
                        sum[k] += f64::from(x[k]);
                    }
                    n += 1.0;
                }
            }
            if n > 0.0 {
                state.position = sum.map(|s| (s / n) as f32);
            }
        }
    }
}

/// Converts seconds to the on-disk nanoseconds, rounding to the nearest.
pub fn seconds_to_ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn napkin_grasp_points_follow_the_dataset_layout() {
        let gp = grid_grasp_points(20, 20);
        let parts: Vec<Vec<u32>> = gp.iter().map(|g| g.particles.clone()).collect();
        assert_eq!(parts[0..4], [vec![0], vec![19], vec![399], vec![380]]);
        assert_eq!(parts[4], vec![9, 10]);
        assert_eq!(parts[5], vec![199, 219]);
        assert_eq!(parts[6], vec![389, 390]);
        assert_eq!(parts[7], vec![180, 200]);
    }

    #[test]
    fn odd_grid_midpoints_are_single_particles() {
        let gp = grid_grasp_points(21, 21);
        assert_eq!(gp[4].particles, vec![10]);
        assert_eq!(gp[7].particles, vec![210]);
    }

    #[test]
    fn grid_topology_counts() {
        let c = ClothInfo::grid("n", 20, 20, 0.5, 0.5);
        assert_eq!(c.triangles.len(), 2 * 19 * 19);
        assert!(c.triangles.iter().flatten().all(|&p| p < 400));
        assert_eq!(c.grid_rest_position(0), [-0.25, -0.25, 0.0]);
        assert_eq!(c.grid_rest_position(399), [0.25, 0.25, 0.0]);
    }
}
