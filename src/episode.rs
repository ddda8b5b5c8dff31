//! Simulated episodes: controller traces drive the `cloth-sim` solver and every frame of
//! the recording model is written through a `dataset` writer.
//!
//! - [`Trace`]: a controller trace (re-exported from the `vr-io` crate: JSON Lines or CSV
//!   on disk, see `docs/format-trace.md`), interpolated to the solver's step times with
//!   [`Trace::at`].
//! - [`load_scene`] / [`SceneFile`]: the built-in scenes `napkin`, `tablecloth`, `drop` and
//!   TOML scene files (see `docs/scenes.md`).
//! - [`run_episode`]: builds the solver, steps it at the scene's rate driven by the trace,
//!   records at [`EpisodeConfig::rate_hz`] and writes the file atomically; a diverging
//!   simulation is [`PipelineError::Diverged`] and leaves no file behind.
//! - [`corner_fold_trace`] / [`half_fold_trace`]: the scripted, human-like folds of
//!   `vr_io::script` (domain notes §7.5) on a scene's cloth, via [`cloth_placement`].
//!
//! ```
//! use clothtool::episode::{EpisodeConfig, corner_fold_trace, load_scene, record_episode};
//!
//! let scene = load_scene("napkin")?;
//! let trace = corner_fold_trace(&scene.scene);
//! let (rec, summary) = record_episode(&scene.scene, Some(&trace), &EpisodeConfig::default())?;
//! assert_eq!(rec.frames.len() as u64, summary.frames);
//! // The corner c0 (particle 0) ends up near the cloth centre.
//! let c0 = rec.frames.last().expect("frames").positions[0];
//! assert!(c0[0].hypot(c0[1]) < 0.1);
//! # Ok::<(), clothtool::episode::PipelineError>(())
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use cloth_sim::{
    ClothMesh, Collider, Drive, Friction, GraspMode, GraspPoint, Hand, InitialPose, Pin, Scene,
    Shape, SimError, SimParams, Solver,
};
use dataset::{
    ClothInfo, Controller, DatasetError, Frame, GRASP_POINTS, GraspPointDef, GraspPointKind,
    GraspPointState, Header, Holder, Recording, RecordingWriter, SCHEMA_VERSION, TaskInfo, UpAxis,
    seconds_to_ns, writer_version,
};
use serde::Deserialize;
pub use vr_io::{
    ClothPlacement, HandSample, MAX_TRACE_TIME_S, PinchMode, Trace, TraceError, TraceFormat,
    TraceSample,
};

/// Result alias of the pipeline glue.
pub type Result<T, E = PipelineError> = std::result::Result<T, E>;

// ---------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------

/// Errors of the pipeline glue.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum PipelineError {
    /// A bad controller trace.
    #[error(transparent)]
    Trace(#[from] TraceError),
    /// The solver rejected the scene.
    // Not a `#[source]`: the message already holds it (no "x: x" in anyhow's chain).
    #[error("scene: {0}")]
    Sim(SimError),
    /// Writing the recording failed.
    #[error(transparent)]
    Dataset(#[from] DatasetError),
    /// A scene file could not be read or parsed; `msg` names the key.
    #[error("{file}: {msg}")]
    SceneFile {
        /// The scene file.
        file: PathBuf,
        /// What is wrong.
        msg: String,
    },
    /// Inconsistent options.
    #[error("{0}")]
    Config(String),
    /// The simulation produced NaN or infinite state; nothing was written.
    #[error("the simulation diverged at step {step} (particle {particle} is not finite)")]
    Diverged {
        /// 0-based solver step.
        step: u64,
        /// Lowest non-finite particle.
        particle: u32,
    },
}

impl From<SimError> for PipelineError {
    fn from(e: SimError) -> Self {
        PipelineError::Sim(e)
    }
}

// ---------------------------------------------------------------------------------------
// Scenes
// ---------------------------------------------------------------------------------------

/// Names of the built-in scenes.
pub const BUILTIN_SCENES: [&str; 3] = ["napkin", "tablecloth", "drop"];

/// A scene with the cloth name recorded in the header.
#[derive(Debug, Clone, PartialEq)]
pub struct NamedScene {
    /// Cloth name for the recording (`napkin`, `tablecloth`, or the file's `name`).
    pub name: String,
    /// The scene.
    pub scene: Scene,
}

/// A built-in scene by name (`napkin`, `tablecloth`, `drop`).
pub fn builtin_scene(name: &str) -> Option<NamedScene> {
    let (cloth, scene) = match name {
        "napkin" => ("napkin", Scene::napkin()),
        "tablecloth" => ("tablecloth", Scene::tablecloth()),
        "drop" => ("napkin", Scene::drop()),
        _ => return None,
    };
    Some(NamedScene {
        name: cloth.to_owned(),
        scene: with_registry_grasp_points(scene),
    })
}

/// The grasp points of `mesh` from the one registry, `dataset::grid_grasp_points`
/// (names, order and particles), for a grid mesh; a non-grid mesh keeps the points it was
/// given (`ClothMesh::set_grasp_points`).
///
/// `cloth_sim::ClothMesh::grid` still attaches the same points itself so the solver
/// reports holders when used alone (its tests); every scene the pipeline simulates goes
/// through here, so recordings, headers and the solver's holder report all follow the
/// dataset registry (`registry_matches_the_solver_default` checks that the two agree).
pub fn registry_grasp_points(mesh: &ClothMesh) -> Vec<GraspPoint> {
    match mesh.grid_spec() {
        Some(g) => dataset::grid_grasp_points(g.rows, g.cols)
            .into_iter()
            .map(|d| GraspPoint {
                name: d.name,
                particles: d.particles,
            })
            .collect(),
        None => mesh.grasp_points().to_vec(),
    }
}

/// `scene` with its mesh's grasp points from the registry ([`registry_grasp_points`]).
fn with_registry_grasp_points(mut scene: Scene) -> Scene {
    let points = registry_grasp_points(&scene.mesh);
    scene
        .mesh
        .set_grasp_points(points)
        .expect("registry grasp points of a grid are in range");
    scene
}

/// A built-in scene name, or the path of a TOML scene file.
///
/// # Errors
/// [`PipelineError::SceneFile`] if the file cannot be read or has an unknown key or a
/// bad value; [`PipelineError::Sim`] if the scene is invalid.
pub fn load_scene(name_or_path: &str) -> Result<NamedScene> {
    if let Some(s) = builtin_scene(name_or_path) {
        return Ok(s);
    }
    let path = Path::new(name_or_path);
    let text = std::fs::read_to_string(path).map_err(|e| PipelineError::SceneFile {
        file: path.to_owned(),
        msg: if e.kind() == std::io::ErrorKind::NotFound {
            format!(
                "not found (built-in scenes: {}; otherwise a .toml file)",
                BUILTIN_SCENES.join(", ")
            )
        } else {
            e.to_string()
        },
    })?;
    SceneFile::parse(&text)
        .and_then(SceneFile::build)
        .map_err(|msg| PipelineError::SceneFile {
            file: path.to_owned(),
            msg,
        })
}

/// A TOML scene file. Every section is optional and replaces that part of the `base`
/// scene; unknown keys are errors. See `docs/scenes.md`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    /// Cloth name written to recordings (default: the base scene's).
    pub name: Option<String>,
    /// Built-in scene to start from (default `napkin`).
    pub base: Option<String>,
    /// Cloth grid; missing keys keep the base (or `builtin`) cloth's values.
    pub cloth: Option<ClothSection>,
    /// Solver and material parameters (`cloth_sim::SimParams`; missing keys take their
    /// defaults).
    pub params: Option<SimParams>,
    /// Colliders, replacing the base scene's.
    pub colliders: Option<Vec<ColliderSection>>,
    /// Pins, replacing the base scene's.
    pub pins: Option<Vec<PinSection>>,
    /// Initial pose, replacing the base scene's.
    pub pose: Option<PoseSection>,
}

/// `[cloth]`: a rectangular grid, starting from a built-in cloth.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothSection {
    /// `napkin` or `tablecloth`: start from that cloth's grid (default: the base scene's).
    pub builtin: Option<String>,
    /// Particle rows (along y).
    pub rows: Option<u32>,
    /// Particle columns (along x).
    pub cols: Option<u32>,
    /// Size along x, m.
    pub width_m: Option<f32>,
    /// Size along y, m.
    pub height_m: Option<f32>,
    /// Areal density, kg/m².
    pub mass_per_area_kg_m2: Option<f32>,
}

/// One `[[colliders]]` entry, tagged by `type`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ColliderSection {
    /// A table box whose top face is at `top_z`.
    Table {
        /// Centre of the top face (x, y), m.
        #[serde(default)]
        center: [f32; 2],
        /// Half sizes along x and y, m.
        half_size: [f32; 2],
        /// Height of the top face, m.
        #[serde(default)]
        top_z: f32,
        /// Static friction coefficient.
        #[serde(default = "default_static_friction")]
        static_friction: f32,
        /// Dynamic friction coefficient.
        #[serde(default = "default_dynamic_friction")]
        dynamic_friction: f32,
    },
    /// An infinite floor.
    Floor {
        /// Height, m.
        #[serde(default)]
        height: f32,
        /// Static friction coefficient.
        #[serde(default = "default_static_friction")]
        static_friction: f32,
        /// Dynamic friction coefficient.
        #[serde(default = "default_dynamic_friction")]
        dynamic_friction: f32,
    },
    /// A bar (capsule) from `a` to `b`.
    Bar {
        /// Segment start, m.
        a: [f32; 3],
        /// Segment end, m.
        b: [f32; 3],
        /// Radius, m.
        radius: f32,
        /// Static friction coefficient.
        #[serde(default = "default_static_friction")]
        static_friction: f32,
        /// Dynamic friction coefficient.
        #[serde(default = "default_dynamic_friction")]
        dynamic_friction: f32,
    },
}

fn default_static_friction() -> f32 {
    Friction::default().static_coefficient
}
fn default_dynamic_friction() -> f32 {
    Friction::default().dynamic_coefficient
}

/// One `[[pins]]` entry.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PinSection {
    /// Particle index.
    pub particle: u32,
    /// World target, m (default: where the initial pose puts the particle).
    pub target: Option<[f32; 3]>,
    /// Compliance, m/N; 0 (default) is a static pin.
    #[serde(default)]
    pub compliance: f32,
}

/// `[pose]`, tagged by `kind`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PoseSection {
    /// Flat, centred at `center`, rotated by `yaw_deg` about z.
    Flat {
        /// Position of the cloth centre, m.
        center: [f32; 3],
        /// Rotation about z, degrees.
        #[serde(default)]
        yaw_deg: f32,
    },
    /// Hung over a horizontal bar through `center` along the (yawed) x axis.
    OverBar {
        /// Bar centre, m.
        center: [f32; 3],
        /// Wrap radius (bar radius + half the thickness), m.
        radius: f32,
        /// Rotation about z, degrees.
        #[serde(default)]
        yaw_deg: f32,
    },
}

impl SceneFile {
    /// Parses TOML text.
    ///
    /// # Errors
    /// The TOML error (with line, column and the unknown or bad key) as text.
    pub fn parse(text: &str) -> Result<Self, String> {
        toml::from_str(text).map_err(|e| e.to_string().trim_end().to_owned())
    }

    /// Builds the scene on top of its `base`.
    ///
    /// # Errors
    /// An unknown base or builtin name, or an invalid mesh or scene (message names the
    /// field).
    pub fn build(self) -> Result<NamedScene, String> {
        let base_name = self.base.as_deref().unwrap_or("napkin");
        let base = builtin_scene(base_name).ok_or_else(|| {
            format!(
                "base: unknown scene `{base_name}` (expected one of {})",
                BUILTIN_SCENES.join(", ")
            )
        })?;
        let mut name = base.name;
        let mut scene = base.scene;
        if let Some(c) = self.cloth {
            let mut spec = match c.builtin.as_deref() {
                None => scene.mesh.grid_spec().unwrap_or(ClothMesh::NAPKIN),
                Some("napkin") => ClothMesh::NAPKIN,
                Some("tablecloth") => ClothMesh::TABLECLOTH,
                Some(other) => {
                    return Err(format!(
                        "cloth.builtin: unknown cloth `{other}` (expected napkin or tablecloth)"
                    ));
                }
            };
            if let Some(b) = &c.builtin {
                name.clone_from(b);
            }
            spec.rows = c.rows.unwrap_or(spec.rows);
            spec.cols = c.cols.unwrap_or(spec.cols);
            let particles = u64::from(spec.rows) * u64::from(spec.cols);
            if particles > MAX_PARTICLES as u64 {
                return Err(format!(
                    "cloth: {} x {} = {particles} particles, over the limit of {MAX_PARTICLES}",
                    spec.rows, spec.cols
                ));
            }
            spec.width_m = c.width_m.unwrap_or(spec.width_m);
            spec.height_m = c.height_m.unwrap_or(spec.height_m);
            spec.mass_per_area_kg_m2 = c.mass_per_area_kg_m2.unwrap_or(spec.mass_per_area_kg_m2);
            scene.mesh = ClothMesh::grid(spec).map_err(|e| format!("cloth: {e}"))?;
            scene = with_registry_grasp_points(scene);
        }
        if let Some(p) = self.params {
            p.validate().map_err(|e| format!("params: {e}"))?;
            scene.params = p;
        }
        if let Some(cs) = self.colliders {
            scene.colliders = cs.into_iter().map(ColliderSection::into_collider).collect();
        }
        if let Some(ps) = self.pins {
            scene.pins = ps
                .into_iter()
                .map(|p| Pin {
                    particle: p.particle,
                    target: p.target,
                    compliance: p.compliance,
                })
                .collect();
        }
        if let Some(p) = self.pose {
            scene.pose = match p {
                PoseSection::Flat { center, yaw_deg } => InitialPose::Flat {
                    center,
                    yaw_rad: yaw_deg.to_radians(),
                },
                PoseSection::OverBar {
                    center,
                    radius,
                    yaw_deg,
                } => InitialPose::OverBar {
                    center,
                    radius,
                    yaw_rad: yaw_deg.to_radians(),
                },
            };
        }
        if let Some(n) = self.name {
            name = n;
        }
        scene.validate().map_err(|e| e.to_string())?;
        // TOML has `nan` and `inf`: a non-finite pose would panic when placing the cloth.
        check_scene_size(&scene).map_err(|e| e.to_string())?;
        Ok(NamedScene { name, scene })
    }
}

impl ColliderSection {
    fn into_collider(self) -> Collider {
        let f = |s, d| Friction {
            static_coefficient: s,
            dynamic_coefficient: d,
        };
        match self {
            ColliderSection::Table {
                center,
                half_size,
                top_z,
                static_friction,
                dynamic_friction,
            } => Collider {
                friction: f(static_friction, dynamic_friction),
                ..Collider::table(center, half_size, top_z)
            },
            ColliderSection::Floor {
                height,
                static_friction,
                dynamic_friction,
            } => Collider {
                shape: Shape::HalfSpace { height },
                friction: f(static_friction, dynamic_friction),
            },
            ColliderSection::Bar {
                a,
                b,
                radius,
                static_friction,
                dynamic_friction,
            } => Collider {
                shape: Shape::Capsule { a, b, radius },
                friction: f(static_friction, dynamic_friction),
            },
        }
    }
}

// ---------------------------------------------------------------------------------------
// Episodes
// ---------------------------------------------------------------------------------------

/// Output format of [`run_episode`]: the dataset crate's [`dataset::Format`].
pub use dataset::Format as OutputFormat;

/// How an episode is run and recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeConfig {
    /// Recording rate, Hz (at most the solver's step rate). Default 10.
    pub rate_hz: f64,
    /// Episode length, s. `None`: the trace's length, or 5 s without a trace.
    pub duration_s: Option<f64>,
    /// Cloth name written to the header.
    pub cloth_name: String,
    /// Task metadata written to the header.
    pub task: TaskInfo,
    /// File format of [`run_episode`].
    pub format: OutputFormat,
}

impl Default for EpisodeConfig {
    fn default() -> Self {
        Self {
            rate_hz: 10.0,
            duration_s: None,
            cloth_name: "napkin".to_owned(),
            task: TaskInfo::default(),
            format: OutputFormat::Xml,
        }
    }
}

/// What an episode did.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSummary {
    /// Recorded frames.
    pub frames: u64,
    /// Solver steps taken.
    pub sim_steps: u64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Largest edge strain over all steps.
    pub max_strain: f32,
    /// Largest edge strain after the last step.
    pub final_strain: f32,
    /// Solver steps during which some grasp point was held.
    pub grasped_steps: u64,
    /// Bytes written (0 for in-memory recordings).
    pub bytes: u64,
    /// Wall-clock time of the episode, s (not part of any output file).
    pub wall_time_s: f64,
}

/// The recording header of an episode on `scene`: cloth grid, size, topology, particle
/// radius (half the thickness), grasp points from the mesh, `cfg`'s rate and task.
pub fn episode_header(scene: &Scene, cfg: &EpisodeConfig) -> Header {
    let mesh = &scene.mesh;
    let n = mesh.particle_count() as u32;
    let (rows, cols, size) = match mesh.grid_spec() {
        Some(g) => (
            g.rows,
            g.cols,
            [f64::from(g.width_m), f64::from(g.height_m)],
        ),
        None => {
            let ext = |k: usize| {
                let it = mesh.positions().iter().map(|p| f64::from(p[k]));
                it.clone().fold(f64::MIN, f64::max) - it.fold(f64::MAX, f64::min)
            };
            (0, 0, [ext(0), ext(1)])
        }
    };
    // The registry's definitions for a grid; a non-grid mesh's own points, their kind
    // from the registry name.
    let grasp_points = match mesh.grid_spec() {
        Some(g) => dataset::grid_grasp_points(g.rows, g.cols),
        None if mesh.grasp_points().len() == GRASP_POINTS => mesh
            .grasp_points()
            .iter()
            .enumerate()
            .map(|(i, g)| GraspPointDef {
                name: g.name.clone(),
                kind: GraspPointKind::of_index(i),
                particles: g.particles.clone(),
            })
            .collect(),
        None => Vec::new(),
    };
    Header {
        schema_version: SCHEMA_VERSION,
        writer: writer_version(),
        cloth: ClothInfo {
            name: cfg.cloth_name.clone(),
            rows,
            cols,
            size_m: size,
            particle_count: n,
            particle_radius_m: 0.5 * f64::from(scene.params.contact.thickness),
            triangles: mesh.triangles().to_vec(),
        },
        up_axis: UpAxis::Z,
        length_unit: "m".to_owned(),
        time_unit: "s".to_owned(),
        sample_rate_hz: cfg.rate_hz,
        grasp_points,
        task: cfg.task.clone(),
    }
}

/// Runs the episode and writes it to `out` atomically (the file appears only when the
/// whole episode succeeded). `progress(done, total)` is called after every solver step.
///
/// # Errors
/// [`PipelineError::Diverged`] (no file is written), [`PipelineError::Sim`] for an invalid
/// scene, [`PipelineError::Config`] for bad options, [`PipelineError::Dataset`] if writing
/// fails.
pub fn run_episode(
    scene: &Scene,
    trace: Option<&Trace>,
    cfg: &EpisodeConfig,
    out: &Path,
    progress: &mut dyn FnMut(u64, u64),
) -> Result<EpisodeSummary> {
    let mut w = RecordingWriter::create_as(out, cfg.format, &episode_header(scene, cfg))?;
    let mut summary =
        simulate_episode(scene, trace, cfg, progress, &mut |f| Ok(w.write_frame(f)?))?;
    summary.bytes = w.finish()?.bytes;
    Ok(summary)
}

/// Most particles a simulated cloth may have (a 1000 x 1000 grid).
pub const MAX_PARTICLES: usize = 1_000_000;
/// Longest episode, s (whether set explicitly or taken from a trace).
pub const MAX_DURATION_S: f64 = 3600.0;
/// Most solver substeps in one episode (steps x substeps per step): 3600 s at 60 Hz with
/// 400 substeps, far beyond any shipped scene.
pub const MAX_SUBSTEPS_TOTAL: f64 = 1e8;

/// The size limits, checked before the solver is built: particles, a finite pose.
fn check_scene_size(scene: &Scene) -> Result<()> {
    let n = scene.mesh.particle_count();
    if n > MAX_PARTICLES {
        return Err(PipelineError::Config(format!(
            "the cloth has {n} particles, over the limit of {MAX_PARTICLES}"
        )));
    }
    let (center, rest) = match scene.pose {
        InitialPose::Flat { center, yaw_rad } => (center, [yaw_rad, 0.0]),
        InitialPose::OverBar {
            center,
            radius,
            yaw_rad,
        } => (center, [yaw_rad, radius]),
    };
    if center.iter().chain(&rest).any(|v| !v.is_finite()) {
        return Err(PipelineError::Config(format!(
            "the cloth's initial pose is not finite (center {center:?})"
        )));
    }
    Ok(())
}

/// The time limits, checked before the first step.
fn check_episode_length(duration: f64, step_s: f64, substeps: u32, from_trace: bool) -> Result<()> {
    if duration > MAX_DURATION_S {
        let what = if from_trace {
            "the trace lasts"
        } else {
            "duration"
        };
        return Err(PipelineError::Config(format!(
            "{what} {duration} s, over the limit of {MAX_DURATION_S} s"
        )));
    }
    let total = (duration / step_s).ceil() * f64::from(substeps.max(1));
    if total.is_nan() || total > MAX_SUBSTEPS_TOTAL {
        return Err(PipelineError::Config(format!(
            "{duration} s at dt = {step_s} s with {substeps} substeps needs {total:.3e} \
             substeps, over the limit of {MAX_SUBSTEPS_TOTAL:.0e}"
        )));
    }
    Ok(())
}

/// Runs the episode into memory.
///
/// # Errors
/// As [`run_episode`], without the IO ones.
pub fn record_episode(
    scene: &Scene,
    trace: Option<&Trace>,
    cfg: &EpisodeConfig,
) -> Result<(Recording, EpisodeSummary)> {
    let header = episode_header(scene, cfg);
    let mut frames = Vec::new();
    let summary = simulate_episode(scene, trace, cfg, &mut |_, _| {}, &mut |f| {
        frames.push(f.clone());
        Ok(())
    })?;
    Ok((Recording { header, frames }, summary))
}

/// The solver's step, s: `dt`, or exactly its inverse's reciprocal when `1 / dt` is
/// within 1e-3 of an integer (so a 60 Hz solver's frame times are round numbers).
pub fn step_seconds(scene: &Scene) -> f64 {
    let dt = f64::from(scene.params.dt);
    let step_hz = (1.0 / dt).round();
    if (1.0 / dt - step_hz).abs() < 1e-3 {
        1.0 / step_hz
    } else {
        dt
    }
}

/// `rate_hz` if it is a recording rate the solver can give (positive, at most one frame
/// per step of `step_s` seconds).
///
/// # Errors
/// [`PipelineError::Config`] otherwise.
pub fn check_rate(rate_hz: f64, step_s: f64) -> Result<f64> {
    if rate_hz.is_finite() && rate_hz > 0.0 && rate_hz <= 1.0 / step_s + 1e-9 {
        Ok(rate_hz)
    } else {
        Err(PipelineError::Config(format!(
            "recording rate {rate_hz} Hz must be positive and at most the solver's {} Hz",
            1.0 / step_s
        )))
    }
}

/// The solver step after which frame `i` is recorded: the step nearest to `i / rate_hz`.
pub fn frame_step(i: u64, rate_hz: f64, step_s: f64) -> u64 {
    ((i as f64 / rate_hz) / step_s).round() as u64
}

/// The core loop: steps the solver and hands each recorded frame to `on_frame`.
///
/// Step `n` (1-based) ends at `n * dt`; its drive is the trace at that time. Frame `i` is
/// the state after the step nearest to `i / rate_hz` (frame 0 is the initial state), so
/// with the default 60 Hz solver and 10 Hz recording every 6th step is recorded. When
/// `1 / dt` is within 1e-3 of an integer the step time is taken as exactly its inverse,
/// so frame times are round numbers.
///
/// # Errors
/// As [`run_episode`]; errors of `on_frame` are passed through.
pub fn simulate_episode(
    scene: &Scene,
    trace: Option<&Trace>,
    cfg: &EpisodeConfig,
    progress: &mut dyn FnMut(u64, u64),
    on_frame: &mut dyn FnMut(&Frame) -> Result<()>,
) -> Result<EpisodeSummary> {
    let started = Instant::now();
    check_scene_size(scene)?;
    let mut solver = Solver::new(scene)?;
    let step_s = step_seconds(scene);
    let rate = check_rate(cfg.rate_hz, step_s)?;
    let duration = match (cfg.duration_s, trace) {
        (Some(d), _) => d,
        (None, Some(t)) => t.duration_s(),
        (None, None) => 5.0,
    };
    if !(duration.is_finite() && duration >= 0.0) {
        return Err(PipelineError::Config(format!(
            "duration {duration} s must be >= 0"
        )));
    }
    check_episode_length(
        duration,
        step_s,
        scene.params.substeps,
        cfg.duration_s.is_none() && trace.is_some(),
    )?;
    // The tolerance absorbs nanosecond rounding of trace times (a trace whose last sample
    // is at step N's time, rounded to ns, lasts N steps, not N + 1).
    let total_steps = (duration / step_s - 1e-6).ceil().max(0.0) as u64;
    let frame_step = |i: u64| frame_step(i, rate, step_s);
    // One normalised orientation both drives the solver and is recorded, so a trace
    // extracted from a recording of every step drives a second run identically
    // (`vr_io::pose::normalize` leaves a unit quaternion's bits alone).
    let hands_at = |t: f64| -> [HandSample; 2] {
        let mut hands = match trace {
            Some(tr) => tr.at(t),
            None => [HandSample::default(); 2],
        };
        for h in &mut hands {
            h.orientation = vr_io::pose::normalize(h.orientation);
        }
        hands
    };
    let defs = episode_header(scene, cfg).grasp_points;
    let mut state = scene.initial_state();
    let mut frame = Frame::default();
    let mut frames = 0u64;
    let mut summary = EpisodeSummary {
        frames: 0,
        sim_steps: 0,
        duration_s: total_steps as f64 * step_s,
        max_strain: 0.0,
        final_strain: 0.0,
        grasped_steps: 0,
        bytes: 0,
        wall_time_s: 0.0,
    };
    let mut emit = |frame: &mut Frame,
                    positions: &[[f32; 3]],
                    hands: &[HandSample; 2],
                    holders: [Option<Hand>; 8],
                    step: u64,
                    index: u64|
     -> Result<()> {
        fill_frame(frame, &defs, positions, hands, holders);
        frame.index = index as u32;
        frame.t_ns = seconds_to_ns(step as f64 * step_s);
        on_frame(frame)
    };
    emit(
        &mut frame,
        state.positions(),
        &hands_at(0.0),
        [None; 8],
        0,
        0,
    )?;
    frames += 1;
    let mut next_frame = frame_step(1);
    let mut drive = Drive::idle();
    for n in 1..=total_steps {
        let hands = hands_at(n as f64 * step_s);
        set_drive(&mut drive, &hands);
        let report = solver.step(&mut state, &drive);
        if let Some(particle) = report.first_non_finite {
            return Err(PipelineError::Diverged {
                step: report.step,
                particle,
            });
        }
        summary.max_strain = summary.max_strain.max(report.max_strain);
        summary.final_strain = report.max_strain;
        summary.grasped_steps += u64::from(report.grasp.any_held());
        if n == next_frame {
            emit(
                &mut frame,
                state.positions(),
                &hands,
                report.grasp.holders,
                n,
                frames,
            )?;
            frames += 1;
            next_frame = frame_step(frames);
        }
        progress(n, total_steps);
    }
    summary.frames = frames;
    summary.sim_steps = total_steps;
    summary.wall_time_s = started.elapsed().as_secs_f64();
    Ok(summary)
}

/// Puts the controllers `hands` into `drive` (pose, trigger, pinch mode): the one place
/// a trace sample becomes solver input (`simulate` and the live `serve` loop).
pub fn set_drive(drive: &mut Drive, hands: &[HandSample; 2]) {
    for (c, h) in drive.controllers.iter_mut().zip(hands) {
        c.position = h.position;
        c.orientation = h.orientation;
        c.trigger = h.trigger;
        c.mode = match h.mode {
            PinchMode::Point => GraspMode::Point,
            PinchMode::Line => GraspMode::Line,
        };
    }
}

/// Fills `frame` (all but `index` and `t_ns`) from the cloth `positions`, the controllers
/// `hands` and the solver's `holders` of the grasp points `defs`: the one place a solver
/// state becomes a recorded frame (`simulate` and the live `serve` loop).
pub fn fill_frame(
    frame: &mut Frame,
    defs: &[GraspPointDef],
    positions: &[[f32; 3]],
    hands: &[HandSample; 2],
    holders: [Option<Hand>; 8],
) {
    frame.positions.clear();
    frame.positions.extend_from_slice(positions);
    for (c, h) in frame.controllers.iter_mut().zip(hands) {
        *c = Controller {
            position: h.position,
            orientation: h.orientation,
            trigger: h.trigger,
            grip: h.grip,
            trackpad: h.trackpad,
            trackpad_axis: [0.0; 2],
            tracked: h.tracked,
        };
    }
    frame.grasp_points = [GraspPointState::default(); GRASP_POINTS];
    frame.update_grasp_positions(defs);
    for (g, holder) in frame.grasp_points.iter_mut().zip(holders) {
        if let Some(hand) = holder {
            g.holder = match hand {
                Hand::Left => Holder::Left,
                Hand::Right => Holder::Right,
            };
            g.orientation = frame.controllers[hand.index()].orientation;
        }
    }
}

/// Text summary of an episode (for the CLI).
pub fn render_summary(out: &Path, s: &EpisodeSummary) -> String {
    let rtf = if s.wall_time_s > 0.0 {
        s.duration_s / s.wall_time_s
    } else {
        f64::INFINITY
    };
    format!(
        "wrote {}: {} frames, {} bytes\n  simulated {:.2} s in {} steps, {:.2} s wall ({:.0}x real time)\n  max strain {:.2} % (final {:.2} %), grasping during {} steps\n",
        out.display(),
        s.frames,
        s.bytes,
        s.duration_s,
        s.sim_steps,
        s.wall_time_s,
        rtf,
        100.0 * s.max_strain,
        100.0 * s.final_strain,
        s.grasped_steps,
    )
}

// ---------------------------------------------------------------------------------------
// Scripted traces (domain notes §7.5): vr-io builds them from plain data
// ---------------------------------------------------------------------------------------

/// Where the scene's cloth starts, as plain data for `vr_io::script`: grasp point
/// positions (mean of their particles), the cloth centre, and the contact thickness.
pub fn cloth_placement(scene: &Scene) -> ClothPlacement {
    let st = scene.initial_state();
    let x = st.positions();
    let mean = |ids: &mut dyn Iterator<Item = usize>| {
        let (mut s, mut n) = ([0.0f32; 3], 0.0f32);
        for i in ids {
            for k in 0..3 {
                s[k] += x[i][k];
            }
            n += 1.0;
        }
        s.map(|v| v / n.max(1.0))
    };
    // Not a grid: fall back to the first particle so scripts stay well defined.
    let mut grasp_points = [x[0]; GRASP_POINTS];
    for (slot, g) in grasp_points.iter_mut().zip(scene.mesh.grasp_points()) {
        *slot = mean(&mut g.particles.iter().map(|&p| p as usize));
    }
    ClothPlacement {
        grasp_points,
        center: mean(&mut (0..x.len())),
        thickness: scene.params.contact.thickness,
    }
}

/// A built-in scripted demonstration: which grasp type makes which edge of the state
/// graph. The codes and the path it records come from the registry, not from here.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuiltinDemo {
    /// [`corner_fold_trace`]: grasp type `PP_c` on the edge FL -> FO_1C.
    CornerFold,
    /// [`half_fold_trace`]: grasp type `PP_cc` on the edge FL -> FO_H.
    HalfFold,
}

impl BuiltinDemo {
    /// `(grasp type id, from label, to label)`.
    fn edge(self) -> (&'static str, &'static str, &'static str) {
        match self {
            BuiltinDemo::CornerFold => ("PP_c", "FL", "FO_1C"),
            BuiltinDemo::HalfFold => ("PP_cc", "FL", "FO_H"),
        }
    }

    /// The scripted trace on `scene`'s cloth.
    pub fn trace(self, scene: &Scene) -> Trace {
        match self {
            BuiltinDemo::CornerFold => corner_fold_trace(scene),
            BuiltinDemo::HalfFold => half_fold_trace(scene),
        }
    }

    /// The sequence code and intended path this demonstration records, looked up in
    /// `registry` (so a replaced grasp-type file renames the code).
    ///
    /// # Errors
    /// [`PipelineError::Config`] if the registry has no such grasp type, or its graph has
    /// no edge `from -> to` that the grasp type can make.
    pub fn task(self, registry: &dataset::Registry) -> Result<(String, Vec<String>)> {
        let (grasp, from, to) = self.edge();
        let code = registry
            .grasp_types
            .get(grasp)
            .ok_or_else(|| {
                PipelineError::Config(format!("the grasp-type registry has no `{grasp}`"))
            })?
            .code
            .clone();
        let on_graph = registry
            .graph
            .edges_from(from)
            .any(|e| e.to == to && e.grasps.iter().any(|g| g == grasp));
        if !on_graph {
            return Err(PipelineError::Config(format!(
                "the state graph has no edge {from} -> {to} made by {grasp}"
            )));
        }
        Ok((code, vec![from.to_owned(), to.to_owned()]))
    }
}

/// The one-hand corner fold of `vr_io::script::corner_fold` (grasp code `PP_c`,
/// FL -> FO_1C) on `scene`'s cloth as placed by its initial pose.
pub fn corner_fold_trace(scene: &Scene) -> Trace {
    vr_io::script::corner_fold(&cloth_placement(scene))
}

/// The two-hand half fold of `vr_io::script::half_fold` (grasp code `PP_cc`,
/// FL -> FO_H) on `scene`'s cloth as placed by its initial pose.
pub fn half_fold_trace(scene: &Scene) -> Trace {
    vr_io::script::half_fold(&cloth_placement(scene))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// docs/scenes.md lists every key with its default: the listing must parse, and
    /// its `[params]` must be exactly the solver's defaults.
    #[test]
    fn the_documented_scene_listing_parses_and_shows_the_defaults() {
        let doc = include_str!("../docs/scenes.md");
        let start = doc.find("```toml\n").expect("a toml listing") + "```toml\n".len();
        let len = doc[start..].find("```").expect("listing end");
        let file = SceneFile::parse(&doc[start..start + len]).expect("the listing parses");
        assert_eq!(file.params.as_ref(), Some(&SimParams::default()));
        let named = file.build().expect("the listing builds a scene");
        assert_eq!(named.name, "square-60cm");
    }

    /// The grasp-point registry is dataset's; cloth-sim's standalone default for grids
    /// must name the same particles, or its own tests would report other holders.
    #[test]
    fn registry_matches_the_solver_default() {
        for (rows, cols) in [(20, 20), (21, 21), (50, 34), (2, 3), (7, 4)] {
            let spec = cloth_sim::GridSpec {
                rows,
                cols,
                ..ClothMesh::NAPKIN
            };
            let mesh = ClothMesh::grid(spec).expect("valid grid");
            assert_eq!(
                mesh.grasp_points(),
                registry_grasp_points(&mesh),
                "{rows}x{cols}"
            );
        }
        let scene = builtin_scene("napkin").expect("built in").scene;
        assert_eq!(scene.mesh.grasp_points()[4].particles, [9, 10]);
    }

    #[test]
    fn builtin_demos_take_their_task_from_the_registry() {
        let reg = dataset::Registry::builtin().expect("shipped registry");
        let (code, path) = BuiltinDemo::CornerFold.task(&reg).expect("on the graph");
        assert_eq!(
            (code.as_str(), path),
            ("1PC", vec!["FL".into(), "FO_1C".into()])
        );
        let (code, _) = BuiltinDemo::HalfFold.task(&reg).expect("on the graph");
        assert_eq!(code, "2PC");
        let mut other = reg.clone();
        other.graph.edges.retain(|e| e.to != "FO_1C");
        assert!(BuiltinDemo::CornerFold.task(&other).is_err());
    }

    #[test]
    fn write_then_parse_is_identity() {
        let scene = Scene::napkin();
        let tr = corner_fold_trace(&scene);
        for format in [TraceFormat::JsonLines, TraceFormat::Csv] {
            let mut buf = Vec::new();
            format.write(&tr, &mut buf).expect("write");
            assert_eq!(format.read(&buf[..]).expect("parse"), tr);
        }
    }

    #[test]
    fn scene_file_with_a_nan_pose_is_an_error() {
        let f =
            SceneFile::parse("[pose]\nkind = \"flat\"\ncenter = [nan, 0.0, 0.0]\nyaw_deg = 0.0\n");
        match f {
            Ok(f) => {
                let e = f.build().expect_err("nan pose");
                assert!(e.contains("pose"), "{e}");
            }
            Err(e) => panic!("the pose section should parse: {e}"),
        }
    }

    #[test]
    fn scene_file_unknown_key_is_named() {
        let e = SceneFile::parse("[params]\nsubsteps = 8\nwobble = 1\n").expect_err("unknown");
        assert!(e.contains("wobble"), "{e}");
        let e =
            SceneFile::parse("[[colliders]]\ntype = \"table\"\nhalf_size = [1, 1]\nheight = 2\n")
                .expect_err("unknown");
        assert!(e.contains("height"), "{e}");
        let e = SceneFile::parse("colour = \"red\"\n").expect_err("unknown");
        assert!(e.contains("colour"), "{e}");
    }

    #[test]
    fn scene_file_overrides_the_base() {
        let f = SceneFile::parse(
            "name = \"big\"\n[cloth]\nrows = 30\ncols = 31\n[params]\nsubsteps = 8\n[params.contact]\nself_collision = false\n[pose]\nkind = \"flat\"\ncenter = [0.1, 0, 0.0015]\nyaw_deg = 90\n",
        )
        .expect("parses");
        let s = f.build().expect("builds");
        assert_eq!(s.name, "big");
        assert_eq!(s.scene.mesh.particle_count(), 930);
        assert_eq!(s.scene.params.substeps, 8);
        assert!(!s.scene.params.contact.self_collision);
        assert_eq!(s.scene.colliders, Scene::napkin().colliders);
        match s.scene.pose {
            InitialPose::Flat { yaw_rad, .. } => {
                assert!((yaw_rad - std::f32::consts::FRAC_PI_2).abs() < 1e-6)
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn frames_follow_the_recording_rate() {
        let scene = Scene::drop();
        let cfg = EpisodeConfig {
            duration_s: Some(0.5),
            ..EpisodeConfig::default()
        };
        let (rec, s) = record_episode(&scene, None, &cfg).expect("runs");
        assert_eq!(s.sim_steps, 30);
        assert_eq!(rec.frames.len(), 6);
        let t: Vec<u64> = rec.frames.iter().map(|f| f.t_ns).collect();
        assert_eq!(
            t,
            [
                0,
                100_000_000,
                200_000_000,
                300_000_000,
                400_000_000,
                500_000_000
            ]
        );
        assert!(rec.frames.iter().all(|f| !f.controllers[0].tracked));
        // The cloth falls.
        assert!(rec.frames[5].positions[0][2] < rec.frames[0].positions[0][2] - 0.05);
    }
}
