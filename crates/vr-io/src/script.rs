//! Scripted, human-like demonstrations (domain notes §7.5) from plain data: where the
//! cloth's grasp points are and where its centre is ([`ClothPlacement`]).
//!
//! A fold moves one grasped point: hold at rest, a minimum-jerk approach to 5 cm above the
//! point, descend, close the trigger, carry the point on a half ellipse over the fold line
//! to just short of its mirror image, place it one thickness up, open, retract and return
//! to rest; the trace ends with a settle.

use nalgebra::{Vector2, Vector3};

use crate::pose;
use crate::trace::{HandSample, Trace, TraceSample, lerp, seconds_to_ns};

/// Internal sampling rate of the scripted traces, Hz (§7.5: 100-200 Hz).
pub const SCRIPT_HZ: f64 = 120.0;
/// Fraction of the way to the mirror image that a folded point travels (lands just
/// short of it, so the flap does not overhang the fold line).
pub const FOLD_REACH: f32 = 0.92;

/// Where the cloth is now, in the table frame (z up, table top at z = 0), m.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClothPlacement {
    /// The 8 grasp points in registry order (`c0..c3`, `m01`, `m12`, `m23`, `m30`; the
    /// names come from `dataset::GRASP_POINT_NAMES`, the root passes the positions).
    pub grasp_points: [[f32; 3]; 8],
    /// The cloth centre (mean of the particles).
    pub center: [f32; 3],
    /// Cloth thickness: a folded point lands this much above where it started.
    pub thickness: f32,
}

/// Grasp point indices used by the scripts (registry order).
const C0: usize = 0;
const C1: usize = 1;
const M01: usize = 4;
const M12: usize = 5;
const M30: usize = 7;

/// One scripted move: to `to` over `dur` seconds (minimum jerk), lifted by
/// `arc * sin(pi s)` (a half ellipse), while the trigger ramps linearly to `trigger`.
#[derive(Debug, Clone, Copy)]
struct Move {
    dur: f64,
    to: [f32; 3],
    arc: f32,
    trigger: f32,
}

/// A hand's script from `start` with the trigger open.
#[derive(Debug, Clone)]
struct Script {
    start: [f32; 3],
    orientation: [f32; 4],
    moves: Vec<Move>,
}

impl Script {
    fn duration(&self) -> f64 {
        self.moves.iter().map(|m| m.dur).sum()
    }

    fn at(&self, t: f64) -> ([f32; 3], f32) {
        let (mut from, mut trig, mut t0) = (self.start, 0.0f32, 0.0);
        for m in &self.moves {
            if t <= t0 + m.dur {
                let u = ((t - t0) / m.dur).clamp(0.0, 1.0);
                let s = (u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)) as f32;
                let mut p: [f32; 3] = std::array::from_fn(|k| lerp(from[k], m.to[k], s));
                p[2] += m.arc * (std::f32::consts::PI * s).sin();
                return (p, lerp(trig, m.trigger, u as f32));
            }
            t0 += m.dur;
            from = m.to;
            trig = m.trigger;
        }
        (from, trig)
    }
}

/// A fold of one grasped point `p` to `target`, from and back to `rest`.
fn fold_script(rest: [f32; 3], p: [f32; 3], target: [f32; 3], apex: f32) -> Script {
    let above = |q: [f32; 3], dz: f32| [q[0], q[1], q[2] + dz];
    let dist = (Vector2::new(target[0], target[1]) - Vector2::new(p[0], p[1])).norm();
    // Yaw from the rest point toward the grasp point, pitched 40° down (§7.5: 30-50°).
    let yaw = (p[1] - rest[1]).atan2(p[0] - rest[0]);
    let orientation = pose::multiply(
        pose::axis_angle([0.0, 0.0, 1.0], yaw),
        pose::axis_angle([0.0, 1.0, 0.0], 40f32.to_radians()),
    );
    let mv = |dur: f64, to: [f32; 3], arc: f32, trigger: f32| Move {
        dur,
        to,
        arc,
        trigger,
    };
    let (hold, lift) = (0.01, 0.015);
    Script {
        start: rest,
        orientation,
        moves: vec![
            mv(0.4, rest, 0.0, 0.0),            // rest
            mv(0.8, above(p, 0.05), 0.0, 0.0),  // approach
            mv(0.4, above(p, hold), 0.0, 0.0),  // descend
            mv(0.15, above(p, hold), 0.0, 1.0), // grasp
            mv(
                0.8 + 1.2 * f64::from(dist) / 0.5,
                above(target, lift),
                apex,
                1.0,
            ), // lift + transport
            mv(0.3, above(target, lift), 0.0, 1.0), // place
            mv(0.1, above(target, lift), 0.0, 0.0), // release
            mv(0.65, above(target, 0.10), 0.0, 0.0), // retract
            mv(0.8, rest, 0.0, 0.0),            // back to rest
        ],
    }
}

/// Samples scripts (`None`: that hand idles, tracked, at its `idle` rest point) at
/// [`SCRIPT_HZ`] and appends `settle_s` seconds at the end.
fn script_trace(scripts: [Option<Script>; 2], idle: [[f32; 3]; 2], settle_s: f64) -> Trace {
    let end = scripts
        .iter()
        .flatten()
        .map(Script::duration)
        .fold(0.0, f64::max)
        + settle_s;
    let n = (end * SCRIPT_HZ).ceil() as u64;
    let samples = (0..=n)
        .map(|k| {
            let t = k as f64 / SCRIPT_HZ;
            let hands = std::array::from_fn(|h| {
                let (position, trigger, orientation) = match &scripts[h] {
                    Some(s) => {
                        let (p, tr) = s.at(t);
                        (p, tr, s.orientation)
                    }
                    None => (idle[h], 0.0, pose::IDENTITY),
                };
                HandSample {
                    position,
                    orientation,
                    trigger,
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

/// `p` mirrored across the line through `a` and `b` in the table plane (z kept), and the
/// distance from `p` to that line.
fn mirror(p: [f32; 3], a: [f32; 3], b: [f32; 3]) -> ([f32; 3], f32) {
    let (p2, a2) = (Vector2::new(p[0], p[1]), Vector2::new(a[0], a[1]));
    let d = Vector2::new(b[0] - a[0], b[1] - a[1]);
    let d = d / d.norm().max(1e-9);
    let foot = a2 + d * (p2 - a2).dot(&d);
    let off = p2 - foot;
    let m = foot - off;
    ([m.x, m.y, p[2]], off.norm())
}

/// Rest point of a hand working on grasp point `p`: 0.15 m beyond it (away from the cloth
/// centre) and 0.30 m above the table (§7.5).
fn rest_near(p: [f32; 3], center: [f32; 3]) -> [f32; 3] {
    let out = Vector3::new(p[0] - center[0], p[1] - center[1], 0.0);
    let out = out / out.norm().max(1e-9);
    [p[0] + 0.15 * out.x, p[1] + 0.15 * out.y, 0.30]
}

fn fold_target(p: [f32; 3], mirrored: [f32; 3], thickness: f32) -> [f32; 3] {
    [
        lerp(p[0], mirrored[0], FOLD_REACH),
        lerp(p[1], mirrored[1], FOLD_REACH),
        p[2] + thickness,
    ]
}

/// A one-hand corner fold (grasp type `PP_c`, FL -> FO_1C): the left controller takes
/// corner c0 and carries it over the fold line joining the two adjacent edge midpoints
/// (m01, m30) to just short of its mirror image (the centre of a square cloth); the right
/// controller idles beside the cloth. The trace ends with 2 s of settling.
pub fn corner_fold(cloth: &ClothPlacement) -> Trace {
    let g = &cloth.grasp_points;
    let p = g[C0];
    let (mirrored, dist) = mirror(p, g[M01], g[M30]);
    let target = fold_target(p, mirrored, cloth.thickness);
    let apex = (0.6 * dist).max(0.05);
    let left = fold_script(rest_near(p, cloth.center), p, target, apex);
    let idle_right = rest_near(g[C1], cloth.center);
    script_trace([Some(left), None], [[0.0; 3], idle_right], 2.0)
}

/// A two-hand half fold (grasp type `PP_cc`, FL -> FO_H): the left controller takes c0
/// and the right c1 (the two corners of edge m01) and both carry them on parallel arcs
/// onto the opposite edge, folding about the line through m12 and m30; then release,
/// retract and settle for 2 s.
pub fn half_fold(cloth: &ClothPlacement) -> Trace {
    let g = &cloth.grasp_points;
    let (a, b) = (g[M12], g[M30]);
    let script = |p: [f32; 3]| {
        let (m, dist) = mirror(p, a, b);
        fold_script(
            rest_near(p, cloth.center),
            p,
            fold_target(p, m, cloth.thickness),
            (0.6 * dist).max(0.05),
        )
    };
    script_trace(
        [Some(script(g[C0])), Some(script(g[C1]))],
        [[0.0; 3]; 2],
        2.0,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flat square of side `l` centred at the origin, registry order.
    fn square(l: f32) -> ClothPlacement {
        let h = 0.5 * l;
        ClothPlacement {
            grasp_points: [
                [-h, -h, 0.0],
                [h, -h, 0.0],
                [h, h, 0.0],
                [-h, h, 0.0],
                [0.0, -h, 0.0],
                [h, 0.0, 0.0],
                [0.0, h, 0.0],
                [-h, 0.0, 0.0],
            ],
            center: [0.0; 3],
            thickness: 0.003,
        }
    }

    #[test]
    fn mirror_reflects_across_the_line() {
        let (m, d) = mirror([-0.25, -0.25, 0.0], [0.0, -0.25, 0.0], [-0.25, 0.0, 0.0]);
        assert!(m[0].abs() < 1e-6 && m[1].abs() < 1e-6, "{m:?}");
        assert!((d - 0.25 * std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-6);
    }

    #[test]
    fn corner_fold_grasps_c0_and_releases_near_the_centre() {
        let cloth = square(0.5);
        let tr = corner_fold(&cloth);
        let s = tr.samples();
        let closed = s
            .iter()
            .position(|x| x.hands[0].trigger >= 1.0)
            .expect("closes");
        let p = s[closed].hands[0].position;
        assert!(
            (p[0] + 0.25).abs() < 1e-4 && (p[1] + 0.25).abs() < 1e-4,
            "{p:?}"
        );
        let open = closed
            + s[closed..]
                .iter()
                .position(|x| x.hands[0].trigger <= 0.0)
                .expect("opens");
        let q = s[open].hands[0].position;
        let expect = -0.25 * (1.0 - FOLD_REACH);
        assert!(
            (q[0] - expect).abs() < 1e-4 && (q[1] - expect).abs() < 1e-4,
            "{q:?}"
        );
        assert!(
            s.iter()
                .all(|x| x.hands[1].trigger == 0.0 && x.hands[1].tracked)
        );
        // Ends with the settle: the last 2 s are idle.
        assert!(tr.duration_s() - s[open].t_ns as f64 * 1e-9 > 2.0);
    }

    #[test]
    fn half_fold_moves_both_corners_onto_the_opposite_edge() {
        let cloth = square(0.5);
        let tr = half_fold(&cloth);
        for h in 0..2 {
            let s = tr.samples();
            let closed = s
                .iter()
                .position(|x| x.hands[h].trigger >= 1.0)
                .expect("closes");
            let open = closed
                + s[closed..]
                    .iter()
                    .position(|x| x.hands[h].trigger <= 0.0)
                    .expect("opens");
            let q = s[open].hands[h].position;
            assert!(
                (q[1] - (-0.25 + 0.5 * FOLD_REACH)).abs() < 1e-4,
                "hand {h}: {q:?}"
            );
        }
    }

    #[test]
    fn scripts_are_deterministic() {
        assert_eq!(corner_fold(&square(0.5)), corner_fold(&square(0.5)));
    }
}
