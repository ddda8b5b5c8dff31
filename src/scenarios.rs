//! Scripted physics scenarios (issue 10): human-like controller traces for every grasp
//! type of the state graph R* and for the hard cases of the issue, run on the solver with
//! the cloth-sim diagnostics measured at every step.
//!
//! A scenario is a scene and a list of manipulations. Each manipulation is a pure
//! function from [`Landmarks`] (where the grasp points are now, read from the simulated
//! state just before it) to a [`Plan`]: a controller [`Trace`] in the format of
//! `clothtool simulate --trace` and the grasp points each hand must be recorded as
//! holding. [`run`] plays the plans one after the other on one solver and measures
//! crossings, strain, resting, the footprint signature and the grasp flags into an
//! [`Outcome`]; [`check`] compares it with the thresholds of issue 10 and returns what
//! fails, in words.
//!
//! Trajectories follow the domain notes §7.5: rest, minimum-jerk approach to 5 cm above
//! the grasp point, descend to 1 cm, trigger ramp, lift and carry on a half ellipse (apex
//! 0.6 x the distance to the fold line, at least 5 cm), place, release, retract 10 cm,
//! back to rest, settle. During a fold's carry the wrist rolls 150° about the fold line
//! (§7.5: 90-150°), turning about the held point, so a pinched stack of layers turns
//! over with its flap, and the hand places it on top of the layers already at the
//! target (read from the particles under it), not into them. Everything is
//! deterministic (no random draws; the "sloppy" fold has fixed errors).
//!
//! ```
//! use clothtool::scenarios::{self, Intended};
//! let s = scenarios::find("fl_to_fo_1c_pp_c").expect("a built-in scenario");
//! assert!(matches!(s.intended, Intended::State { label: "FO_1C", .. }));
//! let outcome = scenarios::run(&s)?;
//! assert_eq!(outcome.manipulations, 1);
//! # Ok::<(), clothtool::episode::PipelineError>(())
//! ```

use cloth_sim::{
    ClothMesh, CrossingCounter, Drive, Footprint, FootprintParams, GraspMode, Hand, RESTING_SPEED,
    Scene, Solver, fastest_particle, footprint, strain,
};
use dataset::seconds_to_ns;

use crate::episode::{HandSample, PinchMode, PipelineError, Trace, TraceSample};

/// Internal sampling rate of the scripted traces, Hz (§7.5: 100-200 Hz).
pub const SCRIPT_HZ: f64 = 120.0;

/// Peak edge strain a scenario may reach (issue 10: under 10 %).
pub const MAX_STRAIN: f32 = 0.10;
/// The cloth must rest (fastest particle under [`RESTING_SPEED`]) within this many
/// seconds of the last release.
pub const REST_WITHIN_S: f32 = 2.0;
/// Footprint tolerance against the intended signature, in units of the flat area
/// (a human fold lands 1-3 cm off; 0.08 of the napkin is 200 cm²).
pub const FOOTPRINT_TOLERANCE: f32 = 0.08;
/// Relative tolerance of the outline aspect against the intended signature.
pub const ASPECT_TOLERANCE: f32 = 0.25;
/// Lowest a particle may go on a table scene, m (the table top is z = 0; one
/// Gauss-Seidel sweep may leave a millimetre of a contact).
pub const LOWEST_Z: f32 = -0.001;

/// Grasp point indices in [`dataset::GRASP_POINT_NAMES`] order.
const C0: usize = 0;
const C1: usize = 1;
const C2: usize = 2;
const C3: usize = 3;
const M01: usize = 4;
const M12: usize = 5;
const M23: usize = 6;
const M30: usize = 7;

/// Where the cloth is now: the 8 grasp points (mean of their particles), the mean of all
/// particles, the particles themselves (to see how high the cloth is stacked under a
/// point) and the cloth's thickness. The input of every manipulation planner.
#[derive(Debug, Clone, PartialEq)]
pub struct Landmarks {
    /// `c0, c1, c2, c3, m01, m12, m23, m30`, m, world frame.
    pub points: [[f32; 3]; 8],
    /// Mean particle position, m.
    pub center: [f32; 3],
    /// Cloth thickness (one layer), m.
    pub thickness: f32,
    /// Every particle's position, m.
    pub cloth: Vec<[f32; 3]>,
    /// How the demonstrator moves this time (errors, tempo, roll); the default is the
    /// scenarios' exact demonstrator.
    pub style: Style,
}

/// Per-manipulation variability of a demonstrator (domain §7.5), drawn by the caller
/// from a seeded RNG. The default is none: exact targets, the default tempo, a 150°
/// roll, no onset lag.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Style {
    /// Landing error of each hand (left, right) on the table plane, m.
    pub landing_error: [[f32; 2]; 2],
    /// Duration factor of every phase (1: the default tempo).
    pub time_scale: f64,
    /// Onset lag of the second hand of a two-hand grasp, s.
    pub lag: f64,
    /// Wrist roll of a fold's carry, rad.
    pub roll: f32,
}

impl Default for Style {
    fn default() -> Self {
        Self {
            landing_error: [[0.0; 2]; 2],
            time_scale: 1.0,
            lag: 0.0,
            roll: FOLD_ROLL,
        }
    }
}

/// Radius around a point within which [`Landmarks::column`] looks for layers: the pinch
/// radius of the solver's grasp (2 cm), so it sees the layers a pinch there takes.
const COLUMN_RADIUS: f32 = 0.02;

/// The eight symmetries of the square on the grasp points `c0, c1, c2, c3, m01, m12,
/// m23, m30` (corners in order around the cloth, each midpoint between two of them):
/// the four rotations, then the four reflections. For [`Landmarks::permuted`].
pub const SYMMETRIES: [[usize; 8]; 8] = [
    [0, 1, 2, 3, 4, 5, 6, 7],
    [1, 2, 3, 0, 5, 6, 7, 4],
    [2, 3, 0, 1, 6, 7, 4, 5],
    [3, 0, 1, 2, 7, 4, 5, 6],
    [0, 3, 2, 1, 7, 6, 5, 4],
    [1, 0, 3, 2, 4, 7, 6, 5],
    [2, 1, 0, 3, 5, 4, 7, 6],
    [3, 2, 1, 0, 6, 5, 4, 7],
];

/// The mean of positions `x[i]` over `ids` (summed in f64), or the origin for none.
fn mean_position(x: &[[f32; 3]], ids: &mut dyn Iterator<Item = usize>) -> [f32; 3] {
    let (mut s, mut n) = ([0.0f64; 3], 0.0f64);
    for i in ids {
        for k in 0..3 {
            s[k] += f64::from(x[i][k]);
        }
        n += 1.0;
    }
    s.map(|v| (v / n.max(1.0)) as f32)
}

impl Landmarks {
    /// Reads the landmarks of `mesh` at positions `x`. A mesh without 8 grasp points uses
    /// the centre for the missing ones.
    pub fn read(mesh: &ClothMesh, x: &[[f32; 3]], thickness: f32) -> Self {
        let center = mean_position(x, &mut (0..mesh.particle_count()));
        let mut points = [center; 8];
        for (slot, gp) in points.iter_mut().zip(mesh.grasp_points()) {
            *slot = mean_position(x, &mut gp.particles.iter().map(|&p| p as usize));
        }
        Self {
            points,
            center,
            thickness,
            cloth: x.to_vec(),
            style: Style::default(),
        }
    }

    /// The same cloth with its grasp points renamed by `perm` (`points[i]` becomes the
    /// old `points[perm[i]]`): a planner given these folds the corner or side `perm`
    /// maps its fixed choice to. [`SYMMETRIES`] lists the square's eight.
    pub fn permuted(&self, perm: &[usize; 8]) -> Self {
        let mut out = self.clone();
        out.points = std::array::from_fn(|i| self.points[perm[i]]);
        out
    }

    /// The lowest and highest particle height within [`COLUMN_RADIUS`] of `p` on the table
    /// plane (the bottom and top of the layers stacked there), or `None` if no particle
    /// is that close.
    pub fn column(&self, p: [f32; 3]) -> Option<(f32, f32)> {
        let r2 = COLUMN_RADIUS * COLUMN_RADIUS;
        self.cloth
            .iter()
            .filter(|q| (q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) <= r2)
            .fold(None, |acc, q| match acc {
                None => Some((q[2], q[2])),
                Some((lo, hi)) => Some((lo.min(q[2]), hi.max(q[2]))),
            })
    }

    /// Where a hand takes the stack of grasp points `a` and `b` (two layers' corners or
    /// edge midpoints after a fold) so that it holds both layers, at the top one's
    /// height: between them when they are close. A fold laid down in the air can leave
    /// them a few cm apart, and a pinch between them then takes one (3.5 cm apart, it
    /// took one and the other was left behind). The layers overlap inside the inner
    /// point (the one nearer the cloth's centre), so a person takes it there, 5 mm in.
    fn stack(&self, a: usize, b: usize) -> [f32; 3] {
        let (pa, pb) = (self.points[a], self.points[b]);
        let top = self.top(&[a, b])[2];
        if dist_xy(pa, pb) <= STACK_APART {
            let m = mid(pa, pb);
            return [m[0], m[1], top];
        }
        let c = self.center;
        let inner = if dist_xy(pa, c) <= dist_xy(pb, c) {
            pa
        } else {
            pb
        };
        let s = STACK_PINCH_INSET / dist_xy(inner, c).max(1e-9);
        [
            inner[0] + s * (c[0] - inner[0]),
            inner[1] + s * (c[1] - inner[1]),
            top,
        ]
    }

    /// The highest of the given grasp points (the top of a stack of layers).
    fn top(&self, ids: &[usize]) -> [f32; 3] {
        ids.iter()
            .map(|&i| self.points[i])
            .fold([0.0, 0.0, f32::NEG_INFINITY], |a, b| {
                if b[2] > a[2] { b } else { a }
            })
    }
}

/// One scripted controller move: to `to` over `dur` seconds with a minimum-jerk profile,
/// lifted by `arc * sin(pi s)` on the way (a half ellipse), while the trigger ramps
/// linearly to `trigger`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Move {
    /// Duration, s.
    pub dur: f64,
    /// End position, m.
    pub to: [f32; 3],
    /// Height of the half ellipse added on the way, m.
    pub arc: f32,
    /// Trigger at the end, 0..=1.
    pub trigger: f32,
    /// Wrist roll at the end, rad, about the script's [`HandScript::roll_axis`], with the
    /// same minimum-jerk profile.
    pub roll: f32,
}

/// A hand's script: a start point (trigger open), an orientation, a pinch mode and
/// moves. The wrist rolls about `roll_axis` by each move's `roll` while turning about the
/// held point, `pivot` below the controller: the grasped cloth turns over with the
/// hand instead of swinging about it.
#[derive(Debug, Clone, PartialEq)]
pub struct HandScript {
    /// Position at t = 0, m.
    pub start: [f32; 3],
    /// Orientation `[x, y, z, w]` with no roll.
    pub orientation: [f32; 4],
    /// Pinch mode when the trigger closes.
    pub mode: PinchMode,
    /// The moves, in order.
    pub moves: Vec<Move>,
    /// Axis of the wrist roll, world frame (unit, or zero for none).
    pub roll_axis: [f32; 3],
    /// From the held point to the controller with no roll, m: the controller turns
    /// about `position - pivot`.
    pub pivot: [f32; 3],
}

impl HandScript {
    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        self.moves.iter().map(|m| m.dur).sum()
    }

    /// Position (before the roll's turn about the held point), trigger and roll at `t`
    /// seconds (held at the end after the last move).
    fn path_at(&self, t: f64) -> ([f32; 3], f32, f32) {
        let (mut from, mut trig, mut roll, mut t0) = (self.start, 0.0f32, 0.0f32, 0.0);
        for m in &self.moves {
            if t <= t0 + m.dur {
                let u = if m.dur > 0.0 {
                    ((t - t0) / m.dur).clamp(0.0, 1.0)
                } else {
                    1.0
                };
                let s = (u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)) as f32;
                let mut p: [f32; 3] = std::array::from_fn(|k| from[k] + (m.to[k] - from[k]) * s);
                p[2] += m.arc * (std::f32::consts::PI * s).sin();
                return (
                    p,
                    trig + (m.trigger - trig) * u as f32,
                    roll + (m.roll - roll) * s,
                );
            }
            t0 += m.dur;
            from = m.to;
            trig = m.trigger;
            roll = m.roll;
        }
        (from, trig, roll)
    }

    /// The wrist roll about the script's axis by `angle`, `[x, y, z, w]`.
    fn roll_rotation(&self, angle: f32) -> [f32; 4] {
        let n = self.roll_axis.iter().map(|c| c * c).sum::<f32>();
        if angle == 0.0 || n <= 1e-12 {
            return [0.0, 0.0, 0.0, 1.0];
        }
        vr_io::pose::axis_angle(self.roll_axis, angle)
    }

    /// Position and trigger at `t` seconds (held at the end after the last move).
    pub fn at(&self, t: f64) -> ([f32; 3], f32) {
        let (p, trigger, roll) = self.path_at(t);
        if roll == 0.0 {
            return (p, trigger);
        }
        let q = self.roll_rotation(roll);
        let c = [-q[0], -q[1], -q[2], q[3]];
        let v = [self.pivot[0], self.pivot[1], self.pivot[2], 0.0];
        let r = vr_io::pose::multiply(vr_io::pose::multiply(q, v), c);
        let p = std::array::from_fn(|k| p[k] + r[k] - self.pivot[k]);
        (p, trigger)
    }

    /// Orientation `[x, y, z, w]` at `t` seconds: the roll, then the script's orientation.
    pub fn orientation_at(&self, t: f64) -> [f32; 4] {
        let (_, _, roll) = self.path_at(t);
        vr_io::pose::multiply(self.roll_rotation(roll), self.orientation)
    }
}

/// Samples two hand scripts (`None`: that hand idles at `idle`, trigger open) at
/// [`SCRIPT_HZ`] into a trace, with `settle_s` seconds appended after the longer one.
pub fn sample(scripts: [Option<&HandScript>; 2], idle: [[f32; 3]; 2], settle_s: f64) -> Trace {
    let end = scripts
        .iter()
        .flatten()
        .map(|s| s.duration())
        .fold(0.0, f64::max)
        + settle_s;
    let n = (end * SCRIPT_HZ).ceil() as u64;
    let samples = (0..=n)
        .map(|k| {
            let t = k as f64 / SCRIPT_HZ;
            let hands = std::array::from_fn(|h| {
                let (position, trigger, orientation, mode) = match scripts[h] {
                    Some(s) => {
                        let (p, tr) = s.at(t);
                        (p, tr, s.orientation_at(t), s.mode)
                    }
                    None => (idle[h], 0.0, [0.0, 0.0, 0.0, 1.0], PinchMode::Point),
                };
                HandSample {
                    position,
                    orientation,
                    trigger,
                    mode,
                    tracked: true,
                    ..HandSample::default()
                }
            });
            TraceSample {
                t_ns: seconds_to_ns(t),
                hands,
            }
        })
        .collect();
    Trace::new(samples).expect("scripted samples are finite and increasing")
}

/// Durations of the phases around the carry (§7.5), s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timing {
    /// Wait at the rest point before moving.
    pub rest: f64,
    /// Minimum-jerk move to 5 cm above the grasp point.
    pub approach: f64,
    /// Down to [`Timing::hold_height`] above the grasp point.
    pub descend: f64,
    /// Trigger ramp 0 -> 1.
    pub grasp: f64,
    /// Trigger ramp 1 -> 0.
    pub release: f64,
    /// Up by 10 cm after the release.
    pub retract: f64,
    /// Back to the rest point.
    pub back: f64,
    /// Settling after the manipulation, with no grasp (§7.5: at least 1.5 s).
    pub settle: f64,
    /// Height of the tool point above the grasped particle while holding it, m.
    pub hold_height: f32,
}

impl Default for Timing {
    fn default() -> Self {
        Self {
            rest: 0.4,
            approach: 0.8,
            descend: 0.4,
            grasp: 0.15,
            release: 0.1,
            retract: 0.65,
            back: 0.8,
            settle: 2.5,
            hold_height: 0.01,
        }
    }
}

impl Timing {
    /// A hurried demonstrator: everything about twice as fast, grasping 5 mm above.
    pub fn hurried() -> Self {
        Self {
            rest: 0.2,
            approach: 0.5,
            descend: 0.2,
            grasp: 0.1,
            release: 0.1,
            retract: 0.4,
            back: 0.5,
            settle: 2.5,
            hold_height: 0.005,
        }
    }
}

/// One hand's part of a manipulation.
#[derive(Debug, Clone, PartialEq)]
pub struct Grip {
    /// The controller.
    pub hand: Hand,
    /// Where it pinches, m (the grasped particle's position now).
    pub at: [f32; 3],
    /// Point or line pinch.
    pub mode: PinchMode,
    /// Controller yaw about z, rad: the line of a line pinch runs along it.
    pub yaw: f32,
    /// Path of the grasped point after the trigger closes, trigger held (the hand stays
    /// [`Timing::hold_height`] above it).
    pub carry: Vec<Move>,
    /// Extra wait before this hand starts, s (bimanual onset lag).
    pub lag: f64,
    /// Axis of the wrist roll during the carry, world frame (zero: none; see
    /// [`HandScript`]).
    pub roll_axis: [f32; 3],
}

/// The grasp points a hand must be recorded as holding during a manipulation; an empty
/// list (a place that is none of the 8 points, e.g. the middle of a folded edge) only
/// asks that the hand holds some particle.
#[derive(Debug, Clone, PartialEq)]
pub struct ExpectedHold {
    /// The controller.
    pub hand: Hand,
    /// Acceptable grasp point indices (any one of them; a stack lists its layers).
    pub points: Vec<usize>,
}

/// A manipulation ready to run: the trace and the holds it must produce.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// Grasp code of §3.2 (`PP_c`, `LL_m`, ...).
    pub grasp: &'static str,
    /// Controller trace, starting at 0 s.
    pub trace: Trace,
    /// Holds to find in the grasp registry.
    pub holds: Vec<ExpectedHold>,
}

fn above(p: [f32; 3], dz: f32) -> [f32; 3] {
    [p[0], p[1], p[2] + dz]
}

fn dist_xy(a: [f32; 3], b: [f32; 3]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn mid(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    std::array::from_fn(|k| 0.5 * (a[k] + b[k]))
}

/// `p` mirrored across the line through `a` and `b` in the table plane (z kept), and
/// its distance to that line.
fn mirror(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> ([f32; 3], f32) {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = d[0].hypot(d[1]).max(1e-9);
    let d = [d[0] / len, d[1] / len];
    let along = (p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1];
    let foot = [a[0] + along * d[0], a[1] + along * d[1]];
    let off = [p[0] - foot[0], p[1] - foot[1]];
    (
        [foot[0] - off[0], foot[1] - off[1], p[2]],
        off[0].hypot(off[1]),
    )
}

/// The rest point of a hand working at `p`: 0.15 m beyond it, away from the cloth
/// centre, 0.30 m above the table (§7.5).
fn rest_near(p: [f32; 3], center: [f32; 3]) -> [f32; 3] {
    let d = [p[0] - center[0], p[1] - center[1]];
    let len = d[0].hypot(d[1]).max(1e-9);
    [p[0] + 0.15 * d[0] / len, p[1] + 0.15 * d[1] / len, 0.30]
}

/// Yaw from the rest point toward `p`, and the orientation of a pinch there: pitched
/// 40° down (§7.5) for a point pinch, level for a line pinch (the line is the x-axis).
fn orientation(yaw: f32, mode: PinchMode) -> [f32; 4] {
    let pitch = match mode {
        PinchMode::Point => 40f32.to_radians(),
        PinchMode::Line => 0.0,
    };
    let (sy, cy) = (0.5 * yaw).sin_cos();
    let (sp, cp) = (0.5 * pitch).sin_cos();
    // q = q_yaw(z) * q_pitch(y)
    [-sy * sp, cy * sp, sy * cp, cy * cp]
}

/// Where a folded point lands: its mirror image, 1 cm short (a person aims at the edge,
/// not past it), off by the hand's landing `error` on the table plane, and high enough
/// that every layer the hand holds there comes down on top of the layers already where
/// it lands (one layer above them on a flat cloth), not into them: a person places a
/// folded corner on the stack, not through it. The stack is looked up where the hand
/// lands, error included: a corner aimed beside a flap folded before and landing on
/// its edge goes on top of it (looked up at the aim, it went in beside the flap's edge
/// at the same height, and sprang 6 cm back on release).
fn landing(p: [f32; 3], mirrored: [f32; 3], error: [f32; 2], l: &Landmarks) -> [f32; 3] {
    let d = dist_xy(p, mirrored).max(1e-9);
    let s = (1.0 - 0.01 / d).max(0.0);
    let to = [
        p[0] + (mirrored[0] - p[0]) * s + error[0],
        p[1] + (mirrored[1] - p[1]) * s + error[1],
        p[2],
    ];
    // The wrist roll of the carry turns the held layers over about the grasped point
    // (the top of its stack), so that point ends at the bottom of what the hand holds.
    let rise = match l.column(to) {
        Some((_, target_top)) => (target_top + l.thickness - p[2]).max(l.thickness),
        None => l.thickness,
    };
    [to[0], to[1], p[2] + rise]
}

/// Wrist roll of a fold's carry, rad (§7.5: 90-150°, undone after the release): the
/// held layers turn over with the flap, so a pinched stack lands in the order the fold
/// puts its layers in.
const FOLD_ROLL: f32 = 150.0 * std::f32::consts::PI / 180.0;

/// The axis a hand at `p` rolls about to turn a flap over the fold line `a`-`b`: along
/// the line, oriented so that a positive roll tips the hand's up direction toward the
/// line.
fn roll_axis(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    let (m, d) = mirror(p, a, b);
    if d <= 1e-6 {
        return [0.0; 3];
    }
    // n: from the fold line toward p on the table plane; axis = n x z.
    let n = [(p[0] - m[0]) / (2.0 * d), (p[1] - m[1]) / (2.0 * d)];
    [n[1], -n[0], 0.0]
}

/// The carry of a fold: a half ellipse to `to` (apex 0.6 x the distance to the fold
/// line, at least 5 cm) over `0.8 + 1.2 * travel / 0.5 m` seconds rolling the wrist by
/// `roll` ([`FOLD_ROLL`] by default), then 0.3 s placing.
fn fold_carry(to: [f32; 3], travel: f32, to_line: f32, roll: f32) -> Vec<Move> {
    vec![
        Move {
            dur: 0.8 + 1.2 * f64::from(travel) / 0.5,
            to,
            arc: (0.6 * to_line).max(0.05),
            trigger: 1.0,
            roll,
        },
        Move {
            dur: 0.3,
            to,
            arc: 0.0,
            trigger: 1.0,
            roll,
        },
    ]
}

/// How much closer than the points they hold two hands may land, m (§7.5: the
/// distance between the hands is kept within 2 cm, edge taut, light sag).
const SPAN_SLACK: f32 = 0.02;

/// Two hands' landing points no farther apart than the points they hold (`span`, on
/// the table plane) and no more than [`SPAN_SLACK`] closer: a person carrying an edge
/// by two corners feels it go taut and does not stretch it, nor lets it sag much
/// (§7.5). Independent landing errors that break this move both landings, half each,
/// along the line between them.
fn keep_span(a: &mut [f32; 3], b: &mut [f32; 3], span: f32) {
    let d = dist_xy(*a, *b);
    let want = d.clamp((span - SPAN_SLACK).max(0.0), span);
    if want == d || d <= 1e-9 {
        return;
    }
    let s = 0.5 * (d - want) / d;
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    a[0] += s * dx;
    a[1] += s * dy;
    b[0] -= s * dx;
    b[1] -= s * dy;
}

/// A point or line fold of several grasped points about the line `a`-`b`, carried in
/// step (the transport time of the longest travel for all).
fn fold(
    grips: &[(Hand, [f32; 3], PinchMode, f32)],
    a: [f32; 3],
    b: [f32; 3],
    l: &Landmarks,
) -> Vec<Grip> {
    // (landing point, distance of the grasped point to the fold line) per grip.
    let mut legs: Vec<([f32; 3], f32)> = grips
        .iter()
        .map(|&(hand, p, _, _)| {
            let (m, to_line) = mirror(p, a, b);
            let to = landing(p, m, l.style.landing_error[hand as usize], l);
            (to, to_line)
        })
        .collect();
    if let ([(_, p, ..), (_, q, ..)], [(to_p, _), (to_q, _)]) = (grips, legs.as_mut_slice()) {
        keep_span(to_p, to_q, dist_xy(*p, *q));
    }
    let travel = grips
        .iter()
        .zip(&legs)
        .map(|(g, (to, _))| dist_xy(g.1, *to))
        .fold(0.0, f32::max);
    let to_line = legs.iter().map(|g| g.1).fold(0.0, f32::max);
    grips
        .iter()
        .zip(legs)
        .map(|(&(hand, at, mode, yaw), (to, _))| Grip {
            hand,
            at,
            mode,
            yaw,
            carry: fold_carry(to, travel, to_line, l.style.roll),
            lag: 0.0,
            roll_axis: roll_axis(at, a, b),
        })
        .collect()
}

/// Builds the trace of a manipulation: each hand rests, approaches, descends, closes,
/// carries, opens, retracts and goes back to rest; then `timing.settle` seconds.
pub fn manipulation(grips: &[Grip], l: &Landmarks, timing: &Timing) -> Trace {
    let k = l.style.time_scale;
    let timing = &Timing {
        rest: timing.rest * k,
        approach: timing.approach * k,
        descend: timing.descend * k,
        grasp: timing.grasp * k,
        release: timing.release * k,
        retract: timing.retract * k,
        back: timing.back * k,
        ..*timing
    };
    let scripts: Vec<(Hand, HandScript)> = grips
        .iter()
        .enumerate()
        .map(|(i, g)| {
            let lag = if i > 0 { l.style.lag } else { 0.0 };
            let g = &Grip {
                lag: g.lag + lag,
                carry: g
                    .carry
                    .iter()
                    .map(|m| Move {
                        dur: m.dur * k,
                        ..*m
                    })
                    .collect(),
                ..g.clone()
            };
            let rest = rest_near(g.at, l.center);
            let yaw = match g.mode {
                PinchMode::Point => (g.at[1] - rest[1]).atan2(g.at[0] - rest[0]),
                PinchMode::Line => g.yaw,
            };
            let h = timing.hold_height;
            let mv = |dur: f64, to: [f32; 3], trigger: f32| Move {
                dur,
                to,
                arc: 0.0,
                trigger,
                roll: 0.0,
            };
            let mut moves = vec![
                mv(timing.rest + g.lag, rest, 0.0),
                mv(timing.approach, above(g.at, 0.05), 0.0),
                mv(timing.descend, above(g.at, h), 0.0),
                mv(timing.grasp, above(g.at, h), 1.0),
            ];
            moves.extend(g.carry.iter().map(|m| Move {
                to: above(m.to, h),
                ..*m
            }));
            let end = *moves.last().expect("moves are not empty");
            let last = end.to;
            moves.extend([
                Move {
                    roll: end.roll,
                    ..mv(timing.release, last, 0.0)
                },
                mv(timing.retract, above(last, 0.10), 0.0),
                mv(timing.back, rest, 0.0),
            ]);
            (
                g.hand,
                HandScript {
                    start: rest,
                    orientation: orientation(yaw, g.mode),
                    mode: g.mode,
                    moves,
                    roll_axis: g.roll_axis,
                    pivot: [0.0, 0.0, h],
                },
            )
        })
        .collect();
    let script = |hand: Hand| scripts.iter().find(|s| s.0 == hand).map(|s| &s.1);
    let idle = [
        rest_near(l.points[C0], l.center),
        rest_near(l.points[C1], l.center),
    ];
    sample(
        [script(Hand::Left), script(Hand::Right)],
        idle,
        timing.settle,
    )
}

fn hold(hand: Hand, points: &[usize]) -> ExpectedHold {
    ExpectedHold {
        hand,
        points: points.to_vec(),
    }
}

/// The hand on the side of `p` (left for x below the cloth centre).
fn side(p: [f32; 3], l: &Landmarks) -> Hand {
    if p[0] < l.center[0] {
        Hand::Left
    } else {
        Hand::Right
    }
}

fn yaw_of(a: [f32; 3], b: [f32; 3]) -> f32 {
    (b[1] - a[1]).atan2(b[0] - a[0])
}

// ---------------------------------------------------------------------------------------
// Planners: Landmarks -> Plan, one per manipulation.
// ---------------------------------------------------------------------------------------

/// `PP_c`: corner `k` (0..=3) to the centre, folding about the line through its two
/// adjacent edge midpoints (FL -> FO_1C -> FO_2C -> FO_3C -> FO_S), with the hand on
/// its side. `offset` moves the pinch off the corner (m, in the table plane).
fn corner_to_centre(l: &Landmarks, k: usize, offset: [f32; 2]) -> Plan {
    let (ma, mb) = [(M01, M30), (M01, M12), (M12, M23), (M23, M30)][k];
    let p = l.points[k];
    let hand = side(p, l);
    let mut grips = fold(
        &[(hand, p, PinchMode::Point, 0.0)],
        l.points[ma],
        l.points[mb],
        l,
    );
    grips[0].at = [p[0] + offset[0], p[1] + offset[1], p[2]];
    Plan {
        grasp: "PP_c",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(hand, &[k])],
    }
}

/// `PP_cc` on FL: c0 and c1 (edge m01) onto c3 and c2, folding about m30-m12.
fn half_fold_pp_cc(l: &Landmarks) -> Plan {
    let grips = fold(
        &[
            (Hand::Left, l.points[C0], PinchMode::Point, 0.0),
            (Hand::Right, l.points[C1], PinchMode::Point, 0.0),
        ],
        l.points[M30],
        l.points[M12],
        l,
    );
    Plan {
        grasp: "PP_cc",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[C0]), hold(Hand::Right, &[C1])],
    }
}

/// `LL_m` on FL: a line pinch along edge c0-c1 at its middle m01, carried onto m23.
fn half_fold_ll_m(l: &Landmarks) -> Plan {
    let yaw = yaw_of(l.points[C0], l.points[C1]);
    let grips = fold(
        &[(Hand::Right, l.points[M01], PinchMode::Line, yaw)],
        l.points[M30],
        l.points[M12],
        l,
    );
    Plan {
        grasp: "LL_m",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Right, &[M01])],
    }
}

/// `PP_mm` in the air: both hands pinch the midpoints `a`, `b` of two opposite edges,
/// lift until the halves (hanging `hang` m below the grasp line, face to face: a half
/// fold hanging from its fold line) clear the table by 10 cm, hold 0.4 s for the swing
/// to damp, lower until the free edges are 1 cm over the table, then move `hang`
/// sideways (toward `toward`) while descending to the table, laying the hanging fold
/// down behind the hands like a carpet, and release on the fold line. Peak hand speed
/// stays under 0.3 m/s. (domain.md §7.5 moves only `hang / 2` sideways while descending
/// from the top: the 2 x `hang` of hanging cloth then lands on half that length and
/// bunches into a strip of 5-6 layers, which is what `fl_to_fo_h_pp_mm` measured.)
fn in_air(l: &Landmarks, a: [f32; 3], b: [f32; 3], hang: f32, toward: [f32; 3]) -> Vec<Grip> {
    let line = mid(a, b);
    let d = [toward[0] - line[0], toward[1] - line[1]];
    let len = d[0].hypot(d[1]).max(1e-9);
    let shift = [hang * d[0] / len, hang * d[1] / len];
    let lift = hang + 0.10;
    let touch = hang + 0.01;
    let down = 2.0 * l.thickness;
    // Minimum jerk peaks at 1.875 x the mean speed: mean 0.15 m/s keeps under 0.3.
    let lift_s = f64::from(lift / 0.15).max(1.0);
    let lower_s = f64::from((lift - touch) / 0.15).max(0.5);
    let lay_s = f64::from(hang.hypot(touch - down) / 0.15).max(1.0);
    [(Hand::Left, a), (Hand::Right, b)]
        .into_iter()
        .map(|(hand, p)| {
            let up = [p[0], p[1], lift];
            let low = [p[0], p[1], touch];
            let lay = [p[0] + shift[0], p[1] + shift[1], down];
            Grip {
                hand,
                at: p,
                mode: PinchMode::Point,
                yaw: 0.0,
                carry: vec![
                    Move {
                        dur: lift_s,
                        to: up,
                        arc: 0.0,
                        trigger: 1.0,
                        roll: 0.0,
                    },
                    Move {
                        dur: 0.4,
                        to: up,
                        arc: 0.0,
                        trigger: 1.0,
                        roll: 0.0,
                    },
                    Move {
                        dur: lower_s,
                        to: low,
                        arc: 0.0,
                        trigger: 1.0,
                        roll: 0.0,
                    },
                    Move {
                        dur: lay_s,
                        to: lay,
                        arc: 0.0,
                        trigger: 1.0,
                        roll: 0.0,
                    },
                    Move {
                        dur: 0.3,
                        to: lay,
                        arc: 0.0,
                        trigger: 1.0,
                        roll: 0.0,
                    },
                ],
                lag: 0.0,
                roll_axis: [0.0; 3],
            }
        })
        .collect()
}

/// `PP_mm` on FL: m30 and m12, lifted, laid down toward m01 (FO_H without the table).
fn half_fold_pp_mm(l: &Landmarks) -> Plan {
    let hang = dist_xy(l.points[M30], l.points[C0]);
    let grips = in_air(l, l.points[M30], l.points[M12], hang, l.points[M01]);
    Plan {
        grasp: "PP_mm",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[M30]), hold(Hand::Right, &[M12])],
    }
}

/// How far inside a corner stack's inner corner, toward the cloth's centre, a hand
/// pinches it, m.
const STACK_PINCH_INSET: f32 = 0.005;

/// Corners of a stack farther apart than this (m, table plane) are pinched at the
/// inner one: a pinch between them would be more than the 2 cm pinch radius from
/// each once the hand's height is counted.
const STACK_APART: f32 = 0.02;

/// The short edges of FO_H made by [`half_fold_pp_cc`]: (corner stack, fold-end
/// midpoint) on the left (c0 on c3, m30) and on the right (c1 on c2, m12).
fn fo_h_short_edges(l: &Landmarks) -> [([f32; 3], [f32; 3]); 2] {
    [
        (l.stack(C0, C3), l.points[M30]),
        (l.stack(C1, C2), l.points[M12]),
    ]
}

/// The quarter-fold line of FO_H: through the middles of its two long edges.
fn quarter_line(l: &Landmarks) -> ([f32; 3], [f32; 3]) {
    let [(sl, ml), (sr, mr)] = fo_h_short_edges(l);
    (mid(sl, sr), mid(ml, mr))
}

/// The strip-fold line of FO_H: through the middles of its two short edges.
fn strip_line(l: &Landmarks) -> ([f32; 3], [f32; 3]) {
    let [(sl, ml), (sr, mr)] = fo_h_short_edges(l);
    (mid(sl, ml), mid(sr, mr))
}

/// `PP_cm` on FO_H: the left corner stack and m30 onto the right short edge (FO_H2).
fn quarter_pp_cm(l: &Landmarks) -> Plan {
    let [(stack, m), _] = fo_h_short_edges(l);
    let (a, b) = quarter_line(l);
    let grips = fold(
        &[
            (Hand::Left, stack, PinchMode::Point, 0.0),
            (Hand::Right, m, PinchMode::Point, 0.0),
        ],
        a,
        b,
        l,
    );
    Plan {
        grasp: "PP_cm",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[C0, C3]), hold(Hand::Right, &[M30])],
    }
}

/// `LL_m` on FO_H: a line pinch along the left short edge at its midpoint grasp point
/// (m30, where the edge meets the first fold), reaching 8 cm along the edge toward the
/// corner stack, onto the right short edge (FO_H2). The reference grasps within a few cm
/// of a grasp point (domain.md §7.5), and a grasp that holds no grasp point leaves no
/// flag, so segmentation could not see it; the edge's middle has none.
fn quarter_ll_m(l: &Landmarks) -> Plan {
    let [(stack, m), _] = fo_h_short_edges(l);
    let (a, b) = quarter_line(l);
    let len = dist_xy(m, stack).max(1e-6);
    let reach = QUARTER_LINE_OFFSET.min(0.5 * len) / len;
    let at = [
        m[0] + reach * (stack[0] - m[0]),
        m[1] + reach * (stack[1] - m[1]),
        m[2],
    ];
    let grips = fold(
        &[(Hand::Left, at, PinchMode::Line, yaw_of(m, stack))],
        a,
        b,
        l,
    );
    Plan {
        grasp: "LL_m",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[M30])],
    }
}

/// How far along the short edge from its midpoint grasp point the quarter fold's line
/// grasp is centred, m (with the 5 cm half length it holds from 1 cm outside the fold to
/// 8 cm along the edge).
const QUARTER_LINE_OFFSET: f32 = 0.03;

/// `PP_c` on FO_H: the left corner stack onto the right one (FO_H2, §7.5).
fn quarter_pp_c(l: &Landmarks) -> Plan {
    let [(stack, _), _] = fo_h_short_edges(l);
    let (a, b) = quarter_line(l);
    let grips = fold(&[(Hand::Left, stack, PinchMode::Point, 0.0)], a, b, l);
    Plan {
        grasp: "PP_c",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[C0, C3])],
    }
}

/// `PP_cc` on FO_H: both corner stacks onto the fold edge (FO_H_A, a strip).
fn strip_pp_cc(l: &Landmarks) -> Plan {
    let [(sl, _), (sr, _)] = fo_h_short_edges(l);
    let (a, b) = strip_line(l);
    let grips = fold(
        &[
            (Hand::Left, sl, PinchMode::Point, 0.0),
            (Hand::Right, sr, PinchMode::Point, 0.0),
        ],
        a,
        b,
        l,
    );
    Plan {
        grasp: "PP_cc",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[C0, C3]), hold(Hand::Right, &[C1, C2])],
    }
}

/// How far past its landing point the strip fold's line grasp lays the edge, m, before
/// drawing it back to the landing point in the place dwell.
const STRIP_LINE_OVERSHOOT: f32 = 0.03;

/// How far past the open edge the PP_mm strip fold lays the fold edge, m, before drawing
/// it back in the place dwell.
const STRIP_FOLD_EDGE_OVERSHOOT: f32 = 0.05;

/// The place dwell of a fold laid past its landing point, s (§7.5 place: 0.2-0.4 s).
const DRAW_BACK_S: f64 = 0.4;

/// The arc of a fold laid past its landing point, in the grasped point's distance to the
/// fold line: the high end of §7.5's 0.5-0.8 (the other folds take 0.6, [`fold_carry`]).
const HIGH_ARC: f32 = 0.8;

/// `LL_m` on FO_H: a line pinch along the open long edge at its middle (m01 on m23),
/// onto the fold edge (FO_H_A). The hand holds 10 cm of the 50 cm doubled edge, and the
/// flap's ends lag: carried on the usual arc and laid at the fold edge, the ends were
/// still standing at the release and pulled the whole flap back open (8 of 27 strip
/// folds of seeds 0-2 missed). So the carry takes the high end of §7.5's arc (0.8 of
/// the distance to the fold line) and lays the edge 3 cm past the fold edge, drawing it
/// back during the dwell: the ends come over (1-2 of 27 missed; docs/generate.md).
fn strip_ll_m(l: &Landmarks) -> Plan {
    let [(sl, _), (sr, _)] = fo_h_short_edges(l);
    let (a, b) = strip_line(l);
    let mut grips = fold(
        &[(
            Hand::Right,
            l.stack(M01, M23),
            PinchMode::Line,
            yaw_of(sl, sr),
        )],
        a,
        b,
        l,
    );
    lay_past(&mut grips[0], a, b, STRIP_LINE_OVERSHOOT);
    Plan {
        grasp: "LL_m",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Right, &[M01, M23])],
    }
}

/// Makes `g`'s carry (from [`fold`] about the line `a`-`b`: the arc, then the dwell at
/// the landing point) go on the [`HIGH_ARC`] to `past` beyond the landing point, along
/// the carry's direction on the table, and come back to the landing point in the dwell
/// ([`DRAW_BACK_S`]).
fn lay_past(g: &mut Grip, a: [f32; 3], b: [f32; 3], past: f32) {
    let (_, to_line) = mirror(g.at, a, b);
    let arc = (HIGH_ARC * to_line).max(0.05);
    let [carry, dwell] = &mut g.carry[..] else {
        return;
    };
    let to = carry.to;
    let d = [to[0] - g.at[0], to[1] - g.at[1]];
    let n = d[0].hypot(d[1]);
    if n > 1e-6 {
        carry.to = [to[0] + past * d[0] / n, to[1] + past * d[1] / n, to[2]];
    }
    carry.arc = arc;
    dwell.to = to;
    dwell.dur = DRAW_BACK_S;
}

/// `PP_mm` on FO_H at grasp points: the hands pinch the two fold-end midpoints m30 and
/// m12 and lay the fold edge onto the open edge, over the strip line (FO_H_A). The
/// midpoints of FO_H's short edges, where an in-air fold would hold it, are no grasp
/// points, and a recording shows a grasp only where a grasp point is held; held at the
/// fold ends, FO_H hangs as one doubled sheet with no halves to lay one over the other,
/// so the fold uses the table, as domain.md §2.4 notes this edge needs. On the usual arc
/// FO_H's inner layer slid out from under the rolling fold (13 of 27 strip folds of
/// seeds 0-2 missed, docs/physics.md, "The strip fold at the fold ends"); like the line
/// grasp's ([`strip_ll_m`]), the carry takes the high end of §7.5's arc and lays the fold
/// edge past the open edge, here 5 cm, drawing it back in the dwell (4 of 27 missed).
fn strip_pp_mm(l: &Landmarks) -> Plan {
    let [(_, ml), (_, mr)] = fo_h_short_edges(l);
    let (a, b) = strip_line(l);
    let mut grips = fold(
        &[
            (Hand::Left, ml, PinchMode::Point, 0.0),
            (Hand::Right, mr, PinchMode::Point, 0.0),
        ],
        a,
        b,
        l,
    );
    for g in &mut grips {
        lay_past(g, a, b, STRIP_FOLD_EDGE_OVERSHOOT);
    }
    Plan {
        grasp: "PP_mm",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[M30]), hold(Hand::Right, &[M12])],
    }
}

/// `PP_c`: c0 onto the opposite corner c2, folding about the diagonal c1-c3. The carry
/// is a half circle about the fold line (apex 35 cm, the corner's distance to it), as a
/// hand turns a flap this large over whole; on the lower arc of the other folds (0.6 of
/// that distance, domain.md §7.5) the cotton flap curls, its crease forms about 8 cm
/// short of the diagonal, and laying c0 on c2 drags the bottom layer 4 cm (docs/physics.md,
/// "Bending stiffness").
fn diagonal_fold(l: &Landmarks) -> Plan {
    let mut grips = fold(
        &[(Hand::Left, l.points[C0], PinchMode::Point, 0.0)],
        l.points[C1],
        l.points[C3],
        l,
    );
    let (_, to_line) = mirror(l.points[C0], l.points[C1], l.points[C3]);
    grips[0].carry[0].arc = to_line;
    Plan {
        grasp: "PP_c",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[C0])],
    }
}

/// `PP_cc` in a hurry: grasp to release in about 1.5 s, a low arc, the right hand
/// 0.1 s late, landings 1.5 cm off.
fn fast_sloppy_half_fold(l: &Landmarks) -> Plan {
    let mut grips = fold(
        &[
            (Hand::Left, l.points[C0], PinchMode::Point, 0.0),
            (Hand::Right, l.points[C1], PinchMode::Point, 0.0),
        ],
        l.points[M30],
        l.points[M12],
        l,
    );
    for (g, err) in grips.iter_mut().zip([[0.012, -0.009], [-0.015, 0.008]]) {
        let to = g.carry[0].to;
        let to = [to[0] + err[0], to[1] + err[1], to[2]];
        let arc = 0.5 * g.carry[0].arc;
        g.carry = vec![
            Move {
                dur: 1.1,
                to,
                arc,
                trigger: 1.0,
                roll: 0.0,
            },
            Move {
                dur: 0.1,
                to,
                arc: 0.0,
                trigger: 1.0,
                roll: 0.0,
            },
        ];
    }
    grips[1].lag = 0.1;
    Plan {
        grasp: "PP_cc",
        trace: manipulation(&grips, l, &Timing::hurried()),
        holds: vec![hold(Hand::Left, &[C0]), hold(Hand::Right, &[C1])],
    }
}

/// `PP_cc`: c0 and c1 lifted 0.6 m (the napkin hangs clear), held 1 s, let go.
fn lift_and_drop(l: &Landmarks) -> Plan {
    let grips: Vec<Grip> = [(Hand::Left, l.points[C0]), (Hand::Right, l.points[C1])]
        .into_iter()
        .map(|(hand, p)| {
            let up = [p[0], p[1], 0.6];
            Grip {
                hand,
                at: p,
                mode: PinchMode::Point,
                yaw: 0.0,
                carry: vec![
                    Move {
                        dur: 2.0,
                        to: up,
                        arc: 0.0,
                        trigger: 1.0,
                        roll: 0.0,
                    },
                    Move {
                        dur: 1.0,
                        to: up,
                        arc: 0.0,
                        trigger: 1.0,
                        roll: 0.0,
                    },
                ],
                lag: 0.0,
                roll_axis: [0.0; 3],
            }
        })
        .collect();
    Plan {
        grasp: "PP_cc",
        trace: manipulation(&grips, l, &Timing::default()),
        holds: vec![hold(Hand::Left, &[C0]), hold(Hand::Right, &[C1])],
    }
}

/// A pinch 1.5 cm along the edge c0-c1 and 0.5 cm in (1.6 cm off corner c0, nearer to
/// its neighbour along the edge than to the corner), folding it to the centre: the
/// registry must still say c0 is held.
fn pinch_off_corner(l: &Landmarks) -> Plan {
    let c = l.points[C0];
    let d = [l.center[0] - c[0], l.center[1] - c[1]];
    let s = [d[0].signum(), d[1].signum()];
    corner_to_centre(l, C0, [0.015 * s[0], 0.005 * s[1]])
}

/// `PP_cc` on the tablecloth hanging over its bar: both corners of the front hanging
/// edge, pulled up and forward off the bar (2.6 m from it, farther than the cloth is
/// long), brought over the near end of the table with the far edge just touching it,
/// then carried forward and down along `z = 1.17 m - y` so the cloth lies down behind
/// the hands and passes under the bar (8 cm clear at y = 0), released at the far end.
/// Corner to corner 1.6 m while carrying (§7.5).
fn tablecloth_off_the_bar(l: &Landmarks) -> Plan {
    let (c0, c1) = (l.points[C0], l.points[C1]);
    let m = mid(c0, c1);
    let d = [c1[0] - c0[0], c1[1] - c0[1]];
    let len = d[0].hypot(d[1]).max(1e-9);
    let half = [0.8 * d[0] / len, 0.8 * d[1] / len];
    let y0 = l.center[1];
    let grips: Vec<Grip> = [(Hand::Left, c0, -1.0f32), (Hand::Right, c1, 1.0)]
        .into_iter()
        .map(|(hand, p, sgn)| {
            let x = m[0] + sgn * half[0];
            let mv = |dur: f64, to: [f32; 3]| Move {
                dur,
                to,
                arc: 0.0,
                trigger: 1.0,
                roll: 0.0,
            };
            Grip {
                hand,
                at: p,
                mode: PinchMode::Point,
                yaw: 0.0,
                carry: vec![
                    mv(3.0, [x, y0 - 2.0, 3.0]),
                    mv(0.5, [x, y0 - 2.0, 3.0]),
                    mv(1.5, [x, y0 - 1.3, 2.47]),
                    mv(4.5, [x, y0 + 1.12, 0.05]),
                    mv(0.3, [x, y0 + 1.12, 0.05]),
                ],
                lag: 0.0,
                roll_axis: [0.0; 3],
            }
        })
        .collect();
    Plan {
        grasp: "PP_cc",
        trace: manipulation(
            &grips,
            l,
            &Timing {
                settle: 3.0,
                ..Timing::default()
            },
        ),
        holds: vec![hold(Hand::Left, &[C0]), hold(Hand::Right, &[C1])],
    }
}

// ---------------------------------------------------------------------------------------
// Scenarios
// ---------------------------------------------------------------------------------------

/// What a scenario should end in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Intended {
    /// A labelled state with its ideal signature (domain notes §7.4), in units of the
    /// flat cloth: footprint / L², max layers, outline corners, aspect (`None`: any).
    State {
        /// Label (`FO_1C`, `FO_H2`, ...), or a descriptive name for states off the graph.
        label: &'static str,
        /// Footprint over the flat area.
        footprint: f32,
        /// Max layers.
        layers: u32,
        /// Outline corners (reported, not asserted: a real fold rounds its corners).
        outline: u32,
        /// Long over short side of the outline, if the signature fixes it.
        aspect: Option<f32>,
    },
    /// A pile after a drop: only intersection-free and at rest.
    Pile,
    /// Spread on the table: footprint at least this fraction of the flat area.
    Spread {
        /// Smallest footprint over the flat area.
        min_footprint: f32,
    },
}

const FO_1C: Intended = Intended::State {
    label: "FO_1C",
    footprint: 0.875,
    layers: 2,
    outline: 5,
    aspect: None,
};
const FO_2C: Intended = Intended::State {
    label: "FO_2C",
    footprint: 0.75,
    layers: 2,
    outline: 5,
    aspect: None,
};
const FO_3C: Intended = Intended::State {
    label: "FO_3C",
    footprint: 0.625,
    layers: 2,
    outline: 5,
    aspect: None,
};
const FO_S: Intended = Intended::State {
    label: "FO_S",
    footprint: 0.5,
    layers: 2,
    outline: 4,
    aspect: Some(1.0),
};
const FO_H: Intended = Intended::State {
    label: "FO_H",
    footprint: 0.5,
    layers: 2,
    outline: 4,
    aspect: Some(2.0),
};
const FO_H2: Intended = Intended::State {
    label: "FO_H2",
    footprint: 0.25,
    layers: 4,
    outline: 4,
    aspect: Some(1.0),
};
const FO_H_A: Intended = Intended::State {
    label: "FO_H_A",
    footprint: 0.25,
    layers: 4,
    outline: 4,
    aspect: Some(4.0),
};
const TRIANGLE: Intended = Intended::State {
    label: "diagonal triangle",
    footprint: 0.5,
    layers: 2,
    outline: 3,
    aspect: None,
};

/// A planner: landmarks of the current state to a manipulation.
pub type Planner = fn(&Landmarks) -> Plan;

/// Names of the fold programs [`planner`] knows (domain §7.2), as the graph file's
/// edges name them.
pub const FOLDS: [&str; 4] = [
    "corner_to_centre",
    "half",
    "half_perpendicular",
    "half_parallel",
];

/// `PP_c`: corner c0 (c1, c2, c3) to the centre, the pinch on the corner.
fn c0(l: &Landmarks) -> Plan {
    corner_to_centre(l, C0, [0.0; 2])
}
fn c1(l: &Landmarks) -> Plan {
    corner_to_centre(l, C1, [0.0; 2])
}
fn c2(l: &Landmarks) -> Plan {
    corner_to_centre(l, C2, [0.0; 2])
}
fn c3(l: &Landmarks) -> Plan {
    corner_to_centre(l, C3, [0.0; 2])
}

/// The demonstrator's planner for fold program `fold` made with grasp type `grasp` (ids
/// of the grasp-type registry); `corner` picks the corner of `corner_to_centre` (0..=3,
/// the k-th corner fold of a sequence folds corner k). `None` if there is none.
pub fn planner(fold: &str, grasp: &str, corner: usize) -> Option<Planner> {
    Some(match (fold, grasp) {
        ("corner_to_centre", "PP_c") => *[c0 as Planner, c1, c2, c3].get(corner)?,
        ("half", "PP_cc") => half_fold_pp_cc,
        ("half", "LL_m") => half_fold_ll_m,
        ("half", "PP_mm") => half_fold_pp_mm,
        ("half_perpendicular", "PP_cm") => quarter_pp_cm,
        ("half_perpendicular", "LL_m") => quarter_ll_m,
        ("half_perpendicular", "PP_c") => quarter_pp_c,
        ("half_parallel", "PP_cc") => strip_pp_cc,
        ("half_parallel", "LL_m") => strip_ll_m,
        ("half_parallel", "PP_mm") => strip_pp_mm,
        _ => return None,
    })
}

/// A short corrective grasp (domain §7.5: under 1 s, under 5 cm): grasp point `point`
/// pinched, slid `shift` (m, table plane) and let go, as a person straightening the
/// cloth. The cleaning step of segmentation removes it.
pub fn correction(l: &Landmarks, point: usize, shift: [f32; 2]) -> Plan {
    let p = l.points[point];
    let hand = side(p, l);
    let to = [p[0] + shift[0], p[1] + shift[1], p[2]];
    let grips = [Grip {
        hand,
        at: p,
        mode: PinchMode::Point,
        yaw: 0.0,
        carry: vec![Move {
            dur: 0.4,
            to,
            arc: 0.01,
            trigger: 1.0,
            roll: 0.0,
        }],
        lag: 0.0,
        roll_axis: [0.0; 3],
    }];
    let timing = Timing {
        rest: 0.2,
        approach: 0.5,
        descend: 0.2,
        grasp: 0.1,
        release: 0.1,
        retract: 0.3,
        back: 0.5,
        settle: 1.0,
        ..Timing::default()
    };
    Plan {
        grasp: "correction",
        trace: manipulation(&grips, l, &timing),
        holds: vec![hold(hand, &[point])],
    }
}

/// A scripted scenario.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Identifier (also the test's name).
    pub name: &'static str,
    /// What it exercises (the issue 10 row or the R* edge).
    pub what: &'static str,
    /// The world.
    pub scene: fn() -> Scene,
    /// Manipulations in order.
    pub steps: Vec<Planner>,
    /// What it should end in.
    pub intended: Intended,
    /// A table is under the cloth: no particle may go below [`LOWEST_Z`].
    pub on_table: bool,
    /// Idle time before the first manipulation, s (a hanging cloth first stretches to
    /// its hanging length, so its corners are read where they will be grasped).
    pub lead_in_s: f64,
}

/// Every scenario: each edge of R* with each of its grasp types (§7.3), then the issue
/// 10 rows that are not one of those (diagonal fold, fast fold, drop, pinch off the
/// corner, tablecloth). The tilted table belongs to the friction tests of the solver.
pub fn all() -> Vec<Scenario> {
    let napkin = |name, what, steps: Vec<Planner>, intended| Scenario {
        name,
        what,
        scene: Scene::napkin,
        steps,
        intended,
        on_table: true,
        lead_in_s: 0.0,
    };
    let h: Planner = half_fold_pp_cc;
    vec![
        napkin("fl_to_fo_1c_pp_c", "R*: FL -PP_c-> FO_1C", vec![c0], FO_1C),
        napkin(
            "fo_1c_to_fo_2c_pp_c",
            "R*: FO_1C -PP_c-> FO_2C (c0, then c1)",
            vec![c0, c1],
            FO_2C,
        ),
        napkin(
            "fo_2c_to_fo_3c_pp_c",
            "R*: FO_2C -PP_c-> FO_3C (c0, c1, then c2)",
            vec![c0, c1, c2],
            FO_3C,
        ),
        napkin(
            "fo_3c_to_fo_s_pp_c",
            "R*: FO_3C -PP_c-> FO_S; issue: four corners to the centre in turn",
            vec![c0, c1, c2, c3],
            FO_S,
        ),
        napkin(
            "fl_to_fo_h_pp_cc",
            "R*: FL -PP_cc-> FO_H; issue: two-hand half fold",
            vec![h],
            FO_H,
        ),
        napkin(
            "fl_to_fo_h_ll_m",
            "R*: FL -LL_m-> FO_H; issue: LL_m line grasp of an edge's middle",
            vec![half_fold_ll_m],
            FO_H,
        ),
        napkin(
            "fl_to_fo_h_pp_mm",
            "R*: FL -PP_mm-> FO_H; issue: PP_mm in the air, laid down",
            vec![half_fold_pp_mm],
            FO_H,
        ),
        napkin(
            "fo_h_to_fo_h2_pp_cm",
            "R*: FO_H -PP_cm-> FO_H2; issue: half fold, then a PP_cm quarter fold",
            vec![h, quarter_pp_cm],
            FO_H2,
        ),
        napkin(
            "fo_h_to_fo_h2_ll_m",
            "R*: FO_H -LL_m-> FO_H2",
            vec![h, quarter_ll_m],
            FO_H2,
        ),
        napkin(
            "fo_h_to_fo_h2_pp_c",
            "R*: FO_H -PP_c-> FO_H2",
            vec![h, quarter_pp_c],
            FO_H2,
        ),
        napkin(
            "fo_h_to_fo_h_a_pp_cc",
            "R*: FO_H -PP_cc-> FO_H_A (strip)",
            vec![h, strip_pp_cc],
            FO_H_A,
        ),
        napkin(
            "fo_h_to_fo_h_a_ll_m",
            "R*: FO_H -LL_m-> FO_H_A (strip)",
            vec![h, strip_ll_m],
            FO_H_A,
        ),
        napkin(
            "fo_h_to_fo_h_a_pp_mm",
            "R*: FO_H -PP_mm-> FO_H_A (strip)",
            vec![h, strip_pp_mm],
            FO_H_A,
        ),
        napkin(
            "diagonal_fold",
            "issue: diagonal fold (corner onto opposite corner)",
            vec![diagonal_fold],
            TRIANGLE,
        ),
        napkin(
            "fast_sloppy_half_fold",
            "issue: fast sloppy half fold (1.5 s)",
            vec![fast_sloppy_half_fold],
            FO_H,
        ),
        napkin(
            "lift_and_drop",
            "issue: lifted by two corners and dropped",
            vec![lift_and_drop],
            Intended::Pile,
        ),
        napkin(
            "pinch_off_corner",
            "issue: a pinch 1-2 cm off the corner",
            vec![pinch_off_corner],
            FO_1C,
        ),
        Scenario {
            name: "tablecloth_off_the_bar",
            what: "issue: tablecloth pulled off the bar by two corners, laid on the table",
            scene: Scene::tablecloth,
            steps: vec![tablecloth_off_the_bar],
            intended: Intended::Spread { min_footprint: 0.8 },
            on_table: false,
            lead_in_s: 1.0,
        },
    ]
}

/// The scenario called `name`.
pub fn find(name: &str) -> Option<Scenario> {
    all().into_iter().find(|s| s.name == name)
}

/// Whether a hand was recorded holding what a manipulation needed.
#[derive(Debug, Clone, PartialEq)]
pub struct HoldCheck {
    /// Manipulation index (0-based).
    pub manipulation: usize,
    /// Grasp code of the manipulation.
    pub grasp: &'static str,
    /// What was expected.
    pub expected: ExpectedHold,
    /// It was seen at some step of the manipulation.
    pub seen: bool,
    /// How far its grasp points moved on the table plane from where the hand last held
    /// them to the end of the manipulation (after the settle), m: the release slip of a
    /// placed corner or edge. `None` if the hand never held them.
    pub slip_m: Option<f32>,
}

/// What a scenario measured.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// Scenario name.
    pub name: &'static str,
    /// Manipulations run.
    pub manipulations: usize,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Edge-through-triangle crossings at the last step.
    pub crossings_at_rest: u32,
    /// Most crossings at any step.
    pub peak_crossings: u32,
    /// With `SimParams::refine = 2`: crossings of the simulated fine mesh at the last
    /// step (the counts above are of the recorded, even-index mesh).
    pub fine_crossings_at_rest: Option<u32>,
    /// From the last release (no particle held) until the fastest particle stays under
    /// [`RESTING_SPEED`] to the end, s; `None` if it is still moving at the end.
    pub rest_after_release_s: Option<f32>,
    /// Time from the last release to the end of the run, s.
    pub observed_after_release_s: f32,
    /// Fastest particle at the last step, m/s.
    pub final_speed: f32,
    /// Largest edge strain at any step.
    pub peak_strain: f32,
    /// Lowest particle z at any step, m.
    pub lowest_z: f32,
    /// Footprint of the last step.
    pub footprint: Footprint,
    /// Flat area of the cloth, m² (the unit of the signature's footprint).
    pub flat_area_m2: f32,
    /// One entry per expected hold of each manipulation.
    pub holds: Vec<HoldCheck>,
    /// What the hands did, one sample per step (time = end of the step), from the
    /// initial state: `clothtool simulate --trace` on it with the scenario's scene
    /// replays the scenario (the lead-in with both hands open at the origin).
    pub played: Trace,
}

impl Outcome {
    /// Footprint over the flat area.
    pub fn footprint_fraction(&self) -> f32 {
        self.footprint.area_m2 / self.flat_area_m2
    }
}

fn drive_of(hands: &[HandSample; 2]) -> Drive {
    let mut drive = Drive::idle();
    for (c, h) in drive.controllers.iter_mut().zip(hands) {
        c.position = h.position;
        c.orientation = h.orientation;
        c.trigger = h.trigger;
        c.mode = match h.mode {
            PinchMode::Point => GraspMode::Point,
            PinchMode::Line => GraspMode::Line,
        };
    }
    drive
}

/// Runs a scenario: builds its scene and solver, then for each manipulation reads the
/// landmarks, plans, and plays the trace step by step (step `n` of a trace ends at
/// `n * dt` and is driven by the trace at that time), measuring after every step.
///
/// # Errors
/// [`PipelineError::Sim`] for an invalid scene, [`PipelineError::Diverged`] if the state
/// becomes non-finite.
pub fn run(scenario: &Scenario) -> Result<Outcome, PipelineError> {
    run_with(scenario, |_| {})
}

/// [`run`] with the scenario's scene changed by `tweak` first (for parameter trials:
/// `examples/scenarios.rs --refine 2`).
///
/// # Errors
/// As [`run`].
pub fn run_with(scenario: &Scenario, tweak: impl Fn(&mut Scene)) -> Result<Outcome, PipelineError> {
    run_observed(scenario, tweak, |_, _| {})
}

/// [`run_with`], calling `observe` with the state after every step of the manipulations
/// (and of the settling that ends each one), for diagnostics such as which particle is
/// still moving.
///
/// # Errors
/// As [`run`].
pub fn run_observed(
    scenario: &Scenario,
    tweak: impl Fn(&mut Scene),
    mut observe: impl FnMut(&cloth_sim::ClothState, &cloth_sim::StepReport),
) -> Result<Outcome, PipelineError> {
    let mut scene = (scenario.scene)();
    tweak(&mut scene);
    let mut solver = Solver::new(&scene)?;
    let mut state = scene.initial_state();
    let mesh = &scene.mesh;
    let dt = f64::from(scene.params.dt);
    let thickness = scene.params.contact.thickness;
    let mut counter = CrossingCounter::default();
    let mut peak_crossings = 0;
    let mut peak_strain = 0.0f32;
    let mut lowest_z = f32::INFINITY;
    let mut speeds: Vec<f32> = Vec::new();
    let mut last_held: Option<usize> = None;
    let mut holds = Vec::new();
    let mut crossings = 0;
    let open = HandSample {
        trigger: 0.0,
        tracked: true,
        ..HandSample::default()
    };
    let mut played = vec![TraceSample {
        t_ns: 0,
        hands: [open, open],
    }];
    let lead_in = (scenario.lead_in_s / dt).round() as u64;
    for k in 1..=lead_in {
        played.push(TraceSample {
            t_ns: seconds_to_ns(k as f64 * dt),
            hands: [open, open],
        });
        let report = solver.step(&mut state, &Drive::idle());
        if let Some(particle) = report.first_non_finite {
            return Err(PipelineError::Diverged {
                step: report.step,
                particle,
            });
        }
    }
    for (k, planner) in scenario.steps.iter().enumerate() {
        let plan = planner(&Landmarks::read(mesh, state.positions(), thickness));
        let mut seen = vec![false; plan.holds.len()];
        // Each expected hold's grasp points where its hand last held them.
        let mut let_go: Vec<Option<Vec<[f32; 3]>>> = vec![None; plan.holds.len()];
        let steps = (plan.trace.duration_s() / dt).ceil() as u64;
        for n in 1..=steps {
            let hands = plan.trace.at(n as f64 * dt);
            let drive = drive_of(&hands);
            played.push(TraceSample {
                t_ns: seconds_to_ns((played.len()) as f64 * dt),
                hands,
            });
            let report = solver.step(&mut state, &drive);
            if let Some(particle) = report.first_non_finite {
                return Err(PipelineError::Diverged {
                    step: report.step,
                    particle,
                });
            }
            observe(&state, &report);
            let x = state.positions();
            crossings = counter.count(mesh, x).count;
            peak_crossings = peak_crossings.max(crossings);
            peak_strain = peak_strain.max(strain(mesh, x).max);
            lowest_z = x.iter().map(|p| p[2]).fold(lowest_z, f32::min);
            speeds.push(fastest_particle(state.velocities()).map_or(0.0, |(_, s)| s));
            let mut any = false;
            for hand in Hand::BOTH {
                any |= state.held_particles(hand).next().is_some();
            }
            if any {
                last_held = Some(speeds.len() - 1);
            }
            for ((s, e), at) in seen.iter_mut().zip(&plan.holds).zip(&mut let_go) {
                let held = if e.points.is_empty() {
                    state.held_particles(e.hand).next().is_some()
                } else {
                    e.points
                        .iter()
                        .any(|&p| report.grasp.holder(p) == Some(e.hand))
                };
                *s |= held;
                if held && !e.points.is_empty() {
                    *at = Some(grasp_point_positions(mesh, x, &e.points));
                }
            }
        }
        let x = state.positions();
        holds.extend(
            plan.holds
                .into_iter()
                .zip(seen)
                .zip(let_go)
                .map(|((expected, seen), at)| {
                    let slip_m = at.map(|at| {
                        grasp_point_positions(mesh, x, &expected.points)
                            .iter()
                            .zip(&at)
                            .map(|(now, then)| dist_xy(*now, *then))
                            .fold(0.0, f32::max)
                    });
                    HoldCheck {
                        manipulation: k,
                        grasp: plan.grasp,
                        expected,
                        seen,
                        slip_m,
                    }
                }),
        );
    }
    // The first step with nothing held after the last hold (0 if nothing was held).
    let released = last_held.map_or(0, |i| i + 1);
    let moving_until = speeds
        .iter()
        .rposition(|&s| s >= RESTING_SPEED || s.is_nan())
        .map_or(0, |i| i + 1);
    let rest_after_release_s = (moving_until < speeds.len())
        .then(|| (moving_until.saturating_sub(released) as f64 * dt) as f32);
    let flat_area_m2 = footprint(mesh, mesh.positions(), &FootprintParams::default()).area_m2;
    Ok(Outcome {
        name: scenario.name,
        manipulations: scenario.steps.len(),
        duration_s: speeds.len() as f64 * dt,
        crossings_at_rest: crossings,
        peak_crossings,
        fine_crossings_at_rest: solver
            .refined_cloth()
            .map(|(m, x)| cloth_sim::count_crossings(m, x).count),
        rest_after_release_s,
        observed_after_release_s: ((speeds.len() - released.min(speeds.len())) as f64 * dt) as f32,
        final_speed: speeds.last().copied().unwrap_or(0.0),
        peak_strain,
        lowest_z,
        footprint: footprint(mesh, state.positions(), &FootprintParams::default()),
        flat_area_m2,
        holds,
        played: Trace::new(played)?,
    })
}

/// The positions of grasp points `ids` at `x`, as [`Landmarks::read`] has them.
fn grasp_point_positions(mesh: &ClothMesh, x: &[[f32; 3]], ids: &[usize]) -> Vec<[f32; 3]> {
    ids.iter()
        .map(|&i| {
            let gp = &mesh.grasp_points()[i];
            mean_position(x, &mut gp.particles.iter().map(|&p| p as usize))
        })
        .collect()
}

impl Outcome {
    /// The largest release slip of any hold (see [`HoldCheck::slip_m`]), m.
    pub fn max_slip_m(&self) -> Option<f32> {
        self.holds.iter().filter_map(|h| h.slip_m).reduce(f32::max)
    }
}

/// Compares an outcome with the issue 10 thresholds: zero crossings at rest, at rest
/// within [`REST_WITHIN_S`] of the last release, peak strain under [`MAX_STRAIN`], no
/// particle under the table, every expected hold seen, and the intended signature
/// (footprint within [`FOOTPRINT_TOLERANCE`], max layers exact, aspect within
/// [`ASPECT_TOLERANCE`]) or spread. Returns one sentence per failure (empty: passes).
pub fn check(scenario: &Scenario, o: &Outcome) -> Vec<String> {
    let mut fail = Vec::new();
    if o.crossings_at_rest != 0 {
        fail.push(format!(
            "{} edge-through-triangle crossings at rest (peak {})",
            o.crossings_at_rest, o.peak_crossings
        ));
    }
    match o.rest_after_release_s {
        Some(t) if t <= REST_WITHIN_S => {}
        Some(t) => fail.push(format!(
            "at rest {t:.2} s after the last release (limit {REST_WITHIN_S} s)"
        )),
        None => fail.push(format!(
            "still moving at {:.1} mm/s {:.2} s after the last release",
            1e3 * o.final_speed,
            o.observed_after_release_s
        )),
    }
    if o.peak_strain >= MAX_STRAIN {
        fail.push(format!(
            "peak strain {:.1} % (limit {:.0} %)",
            100.0 * o.peak_strain,
            100.0 * MAX_STRAIN
        ));
    }
    if scenario.on_table && o.lowest_z < LOWEST_Z {
        fail.push(format!(
            "a particle went {:.1} mm below the table top",
            -1e3 * o.lowest_z
        ));
    }
    for h in o.holds.iter().filter(|h| !h.seen) {
        let what = if h.expected.points.is_empty() {
            "any particle".to_owned()
        } else {
            h.expected
                .points
                .iter()
                .map(|&p| dataset::GRASP_POINT_NAMES[p])
                .collect::<Vec<_>>()
                .join(" or ")
        };
        fail.push(format!(
            "manipulation {} ({}): {:?} hand never recorded holding {what}",
            h.manipulation + 1,
            h.grasp,
            h.expected.hand
        ));
    }
    let fp = o.footprint_fraction();
    match scenario.intended {
        Intended::State {
            label,
            footprint,
            layers,
            aspect,
            ..
        } => {
            if (fp - footprint).abs() > FOOTPRINT_TOLERANCE {
                fail.push(format!(
                    "footprint {fp:.3} of flat, {label} is {footprint} (±{FOOTPRINT_TOLERANCE})"
                ));
            }
            if o.footprint.max_layers != layers {
                fail.push(format!(
                    "{} layers, {label} has {layers}",
                    o.footprint.max_layers
                ));
            }
            if let Some(a) = aspect
                && (o.footprint.aspect / a - 1.0).abs() > ASPECT_TOLERANCE
            {
                fail.push(format!(
                    "aspect {:.2}, {label} is {a} (±{:.0} %)",
                    o.footprint.aspect,
                    100.0 * ASPECT_TOLERANCE
                ));
            }
        }
        Intended::Pile => {}
        Intended::Spread { min_footprint } => {
            if fp < min_footprint {
                fail.push(format!(
                    "footprint {fp:.3} of flat, spread needs at least {min_footprint}"
                ));
            }
        }
    }
    fail
}

/// The report table (Markdown) of measured outcomes: crossings at rest (peak), time to
/// rest after the last release, peak strain, footprint / layers / outline corners /
/// aspect against the intended signature, grasp flags seen, lowest particle, and the
/// failed checks.
pub fn render_table(rows: &[(Scenario, Result<Outcome, PipelineError>)]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    s.push_str("| scenario | crossings at rest (peak) | rest after release | peak strain | footprint / flat (want) | layers (want) | outline, aspect (want) | grasp flags | release slip | lowest z | verdict |\n");
    s.push_str("|---|---|---|---|---|---|---|---|---|---|---|\n");
    for (sc, r) in rows {
        let o = match r {
            Ok(o) => o,
            Err(e) => {
                let _ = writeln!(s, "| {} | error: {e} | | | | | | | | | fail |", sc.name);
                continue;
            }
        };
        let rest = match o.rest_after_release_s {
            Some(t) => format!("{t:.2} s"),
            None => format!(
                "moving ({:.1} mm/s after {:.1} s)",
                1e3 * o.final_speed,
                o.observed_after_release_s
            ),
        };
        let (want_fp, want_layers, want_shape) = match sc.intended {
            Intended::State {
                label,
                footprint,
                layers,
                outline,
                aspect,
            } => (
                format!("{label} {footprint}"),
                layers.to_string(),
                format!(
                    "{outline}, {}",
                    aspect.map_or("-".to_owned(), |a| format!("{a}"))
                ),
            ),
            Intended::Pile => ("pile".to_owned(), "-".to_owned(), "-".to_owned()),
            Intended::Spread { min_footprint } => (
                format!(">= {min_footprint}"),
                "-".to_owned(),
                "-".to_owned(),
            ),
        };
        let seen = o.holds.iter().filter(|h| h.seen).count();
        let slip = o
            .max_slip_m()
            .map_or("-".to_owned(), |m| format!("{:.1} cm", 100.0 * m));
        let failures = check(sc, o);
        let verdict = if failures.is_empty() {
            "pass".to_owned()
        } else {
            format!("FAIL: {}", failures.join("; "))
        };
        let _ = writeln!(
            s,
            "| {} | {} ({}){} | {rest} | {:.1} % | {:.3} ({want_fp}) | {} ({want_layers}) | {}, {:.2} ({want_shape}) | {seen}/{} | {slip} | {:.1} mm | {verdict} |",
            sc.name,
            o.crossings_at_rest,
            o.peak_crossings,
            o.fine_crossings_at_rest
                .map_or(String::new(), |f| format!(", fine mesh {f}")),
            100.0 * o.peak_strain,
            o.footprint_fraction(),
            o.footprint.max_layers,
            o.footprint.outline.len(),
            o.footprint.aspect,
            o.holds.len(),
            1e3 * o.lowest_z,
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fold_lands_on_the_layers_where_the_hand_lands_not_where_it_aimed() {
        // A flat layer at 1.5 mm, and a flap (4.5 mm) 3 cm in +x of the centre: the
        // fold of a point at (-0.2, 0) about x = -0.1 aims at (-0.01, 0) beside it.
        let mut cloth = Vec::new();
        for i in 0..21 {
            for j in 0..21 {
                cloth.push([-0.25 + 0.025 * i as f32, -0.25 + 0.025 * j as f32, 0.0015]);
            }
        }
        cloth.push([0.03, 0.0, 0.0045]);
        let l = Landmarks {
            points: [[0.0; 3]; 8],
            center: [0.0; 3],
            thickness: 0.003,
            cloth,
            style: Style::default(),
        };
        let p = [-0.2, 0.0, 0.0015];
        let (m, _) = mirror(p, [-0.1, -1.0, 0.0], [-0.1, 1.0, 0.0]);
        let aimed = landing(p, m, [0.0, 0.0], &l);
        assert!((aimed[0] + 0.01).abs() < 1e-6 && aimed[1].abs() < 1e-6);
        assert!((aimed[2] - 0.0045).abs() < 1e-6, "one layer up: {aimed:?}");
        // 2.5 cm off in +x: within a pinch's reach of the flap, so on top of it.
        let off = landing(p, m, [0.025, 0.0], &l);
        assert!((off[0] - 0.015).abs() < 1e-6, "{off:?}");
        assert!((off[2] - 0.0075).abs() < 1e-6, "on the flap: {off:?}");
    }

    #[test]
    fn scripts_follow_minimum_jerk_and_end_where_they_say() {
        let s = HandScript {
            start: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            mode: PinchMode::Point,
            moves: vec![Move {
                dur: 1.0,
                to: [1.0, 0.0, 0.0],
                arc: 0.2,
                trigger: 1.0,
                roll: 0.0,
            }],
            roll_axis: [0.0; 3],
            pivot: [0.0; 3],
        };
        let (p, tr) = s.at(0.5);
        assert!((p[0] - 0.5).abs() < 1e-6 && (p[2] - 0.2).abs() < 1e-6);
        assert!((tr - 0.5).abs() < 1e-6);
        assert_eq!(s.at(2.0), ([1.0, 0.0, 0.0], 1.0));
        // Minimum jerk: a quarter of the way in time is 10.4 % of the way in space.
        assert!((s.at(0.25).0[0] - 0.103_515_625).abs() < 1e-6);
    }

    #[test]
    fn a_wrist_roll_turns_the_hand_about_the_held_point() {
        // Held point 1 cm under the controller; roll 180° about +y while moving 0.3 m in x.
        let s = HandScript {
            start: [0.0, 0.0, 0.01],
            orientation: [0.0, 0.0, 0.0, 1.0],
            mode: PinchMode::Point,
            moves: vec![Move {
                dur: 1.0,
                to: [0.3, 0.0, 0.01],
                arc: 0.0,
                trigger: 1.0,
                roll: std::f32::consts::PI,
            }],
            roll_axis: [0.0, 1.0, 0.0],
            pivot: [0.0, 0.0, 0.01],
        };
        // At the end the controller is upside down 1 cm under the held point (0.3, 0, 0).
        let (p, _) = s.at(1.0);
        assert!((p[0] - 0.3).abs() < 1e-5 && p[1].abs() < 1e-6 && (p[2] + 0.01).abs() < 1e-5);
        let q = s.orientation_at(1.0);
        assert!((q[1].abs() - 1.0).abs() < 1e-5, "{q:?}");
        // Halfway the controller is beside the held point (0.15, 0, 0), a quarter turn.
        let (p, _) = s.at(0.5);
        assert!((p[0] - 0.16).abs() < 1e-5 && p[2].abs() < 1e-5, "{p:?}");
        // Without a roll the script is the plain path.
        let plain = HandScript {
            roll_axis: [0.0; 3],
            ..s.clone()
        };
        assert_eq!(plain.at(0.5).0, [0.15, 0.0, 0.01]);
    }

    #[test]
    fn roll_axis_tips_the_hand_toward_the_fold_line() {
        // Fold line x = 0 (along y); a hand at x = -0.2 rolls about +-y so its up
        // direction (z) turns toward +x.
        let axis = roll_axis([-0.2, 0.1, 0.0], [0.0, -1.0, 0.0], [0.0, 1.0, 0.0]);
        let q = vr_io::pose::axis_angle(axis, 0.5 * std::f32::consts::PI);
        let c = [-q[0], -q[1], -q[2], q[3]];
        let up = vr_io::pose::multiply(vr_io::pose::multiply(q, [0.0, 0.0, 1.0, 0.0]), c);
        assert!((up[0] - 1.0).abs() < 1e-5 && up[2].abs() < 1e-5, "{up:?}");
    }

    #[test]
    fn mirror_reflects_across_the_fold_line() {
        let (m, d) = mirror([-0.25, -0.25, 0.1], [0.0, -0.25, 0.0], [-0.25, 0.0, 0.0]);
        assert!(m[0].abs() < 1e-6 && m[1].abs() < 1e-6 && m[2] == 0.1);
        assert!((d - 0.125 * 2f32.sqrt()).abs() < 1e-6);
    }

    /// The largest distance between the two hands (table plane) while both hold.
    fn widest_two_hand_hold(plan: &Plan) -> f32 {
        plan.trace
            .samples()
            .iter()
            .filter(|s| s.hands.iter().all(|h| h.trigger >= 1.0))
            .map(|s| dist_xy(s.hands[0].position, s.hands[1].position))
            .fold(0.0, f32::max)
    }

    #[test]
    fn two_hands_never_carry_an_edge_wider_than_it_is() {
        let scene = Scene::napkin();
        let st = scene.initial_state();
        let mut l = Landmarks::read(&scene.mesh, st.positions(), 0.003);
        // c0 and c1 are 0.5 m apart along x; errors pulling the landings 6 cm apart.
        l.style.landing_error = [[-0.03, 0.01], [0.03, -0.01]];
        let wide = widest_two_hand_hold(&half_fold_pp_cc(&l));
        assert!(wide > 0.49 && wide <= 0.5 + 1e-4, "hands {wide} m apart");
        // Errors bringing them 1.5 cm closer are kept (light sag); 4 cm closer come
        // back to 2 cm.
        let landed = |l: &Landmarks| {
            let plan = half_fold_pp_cc(l);
            let last_hold = plan
                .trace
                .samples()
                .iter()
                .rfind(|s| s.hands.iter().all(|h| h.trigger >= 1.0))
                .expect("a two-hand hold")
                .hands;
            dist_xy(last_hold[0].position, last_hold[1].position)
        };
        l.style.landing_error = [[0.0075, 0.0], [-0.0075, 0.0]];
        let d = landed(&l);
        assert!((d - 0.485).abs() < 2e-3, "hands {d} m apart at the landing");
        l.style.landing_error = [[0.02, 0.0], [-0.02, 0.0]];
        let d = landed(&l);
        assert!((d - 0.48).abs() < 2e-3, "hands {d} m apart at the landing");
        // Each hand comes in by half the excess, along the line between them.
        let (mut a, mut b) = ([0.0, 0.0, 0.0], [0.3, 0.4, 0.0]);
        keep_span(&mut a, &mut b, 0.4);
        assert!((dist_xy(a, b) - 0.4).abs() < 1e-6);
        assert!((a[0] - 0.03).abs() < 1e-6 && (a[1] - 0.04).abs() < 1e-6);
    }

    #[test]
    fn a_corner_stack_is_pinched_where_both_layers_are() {
        // FO_H: the left short edge at x = 0, c0 on c3 at the bottom; the cloth's
        // centre at (0.125, 0).
        let mut l = Landmarks {
            points: [[0.0; 3]; 8],
            center: [0.125, 0.0, 0.0],
            thickness: 0.003,
            cloth: Vec::new(),
            style: Style::default(),
        };
        l.points[C0] = [0.0, -0.25, 0.002];
        l.points[C3] = [0.004, -0.248, 0.005];
        let [(stack, _), _] = fo_h_short_edges(&l);
        // 4.5 mm apart: between them, at the top layer's height.
        assert_eq!(stack, [0.002, -0.249, 0.005]);
        // 3.5 cm apart (c3 inward): at c3, 5 mm toward the centre.
        l.points[C3] = [0.035, -0.25, 0.005];
        let [(stack, _), _] = fo_h_short_edges(&l);
        let d = dist_xy(l.points[C3], l.center);
        let s = 0.005 / d;
        let want = [0.035 + s * 0.09, -0.25 + s * 0.25];
        assert!((stack[0] - want[0]).abs() < 1e-6 && (stack[1] - want[1]).abs() < 1e-6);
        assert_eq!(stack[2], 0.005);
    }

    #[test]
    fn a_fold_laid_past_its_landing_is_drawn_back_to_it() {
        // The LL_m half fold of the flat napkin (m01 onto m23 about the line m30-m12),
        // laid past as the strip fold's line grasp is.
        let scene = Scene::napkin();
        let st = scene.initial_state();
        let l = Landmarks::read(&scene.mesh, st.positions(), 0.003);
        let (a, b) = (l.points[M30], l.points[M12]);
        let at = l.points[M01];
        let mut grips = fold(&[(Hand::Right, at, PinchMode::Line, 0.0)], a, b, &l);
        let landing = grips[0].carry[0].to;
        lay_past(&mut grips[0], a, b, 0.03);
        let trace = manipulation(&grips, &l, &Timing::default());
        let held: Vec<[f32; 3]> = trace
            .samples()
            .iter()
            .map(|s| s.hands[Hand::Right as usize])
            .filter(|h| h.trigger >= 1.0)
            .map(|h| h.position)
            .collect();
        let dir = {
            let d = [landing[0] - at[0], landing[1] - at[1]];
            let n = d[0].hypot(d[1]);
            [d[0] / n, d[1] / n]
        };
        let past = |p: &[f32; 3]| (p[0] - landing[0]) * dir[0] + (p[1] - landing[1]) * dir[1];
        // (The controller is a few millimetres off the held point: the wrist rolls.)
        let farthest = held.iter().map(past).fold(f32::MIN, f32::max);
        let last = held.last().expect("a hold");
        let back = farthest - past(last);
        assert!((back - 0.03).abs() < 3e-3, "drawn back {back} m");
        assert!(dist_xy(*last, landing) < 0.01, "the hold ends {last:?}");
        // The arc: 0.8 of the 25 cm to the fold line above the held point.
        let top = held.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
        let hold_z = held[0][2];
        assert!(
            (top - hold_z - 0.2).abs() < 0.01,
            "apex {top} from {hold_z}"
        );
    }

    #[test]
    fn every_plan_is_a_valid_trace_and_names_its_holds() {
        let scene = Scene::napkin();
        let st = scene.initial_state();
        let l = Landmarks::read(&scene.mesh, st.positions(), 0.003);
        assert!((l.points[C0][0] + 0.25).abs() < 1e-6 && (l.points[M01][0]).abs() < 1e-6);
        for s in all() {
            let scene = (s.scene)();
            let st = scene.initial_state();
            let l = Landmarks::read(&scene.mesh, st.positions(), 0.003);
            let plan = (s.steps[0])(&l);
            assert!(!plan.holds.is_empty(), "{}", s.name);
            assert!(plan.trace.duration_s() > 3.0, "{}", s.name);
            // The trace starts and ends open.
            let first = plan.trace.samples()[0].hands;
            let last = plan.trace.samples().last().expect("not empty").hands;
            assert!(first.iter().chain(&last).all(|h| h.trigger == 0.0));
            // Deterministic: planning twice gives the same trace.
            assert_eq!(plan, (s.steps[0])(&l), "{}", s.name);
        }
    }
}
