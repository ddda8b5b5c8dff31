//! A procedurally animated corner fold: real recording data without a simulator.
//!
//! A flat napkin lies on the table (z up, table top at z = 0). The right controller
//! approaches corner `c0`, closes its trigger, carries the corner along a hinge arc
//! about the fold line through the two adjacent edge midpoints until the corner lies
//! on the centre one layer up, releases and retracts. Particles on the corner's side of
//! the fold line rotate rigidly about that line (the flap); the rest stay flat.

use dataset::{ClothInfo, Frame, Header, Holder, RIGHT, Recording, TaskInfo};

/// Parameters of [`corner_fold`].
#[derive(Debug, Clone)]
pub struct CornerFoldParams {
    /// Particles per side of the square cloth.
    pub side_particles: u32,
    /// Cloth side length, metres.
    pub side_m: f64,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Cloth thickness (flap lift above the base layer), metres.
    pub thickness_m: f64,
}

impl Default for CornerFoldParams {
    fn default() -> Self {
        CornerFoldParams {
            side_particles: 20,
            side_m: 0.5,
            rate_hz: 10.0,
            thickness_m: 0.003,
        }
    }
}

/// Phase lengths in seconds: rest, approach, grasp, fold, release, retract, settle.
const PHASES: [f64; 7] = [1.0, 1.0, 0.3, 2.5, 0.2, 0.8, 2.0];

/// Minimum-jerk easing of `s` in 0..=1.
fn ease(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

/// Builds the whole corner-fold recording (label path FL -> FO_1C, grasp code `1PC`).
///
/// # Panics
/// If `side_particles < 3`.
pub fn corner_fold(p: &CornerFoldParams) -> Recording {
    assert!(p.side_particles >= 3, "need at least 3 particles per side");
    let n = p.side_particles;
    let cloth = ClothInfo::grid("napkin", n, n, p.side_m, p.side_m);
    let mut header = Header::for_grid(cloth);
    header.sample_rate_hz = p.rate_hz;
    header.task = TaskInfo {
        sequence: "1PC".into(),
        path: vec!["FL".into(), "FO_1C".into()],
        repetition: 0,
        seed: None,
        tags: vec![("source".into(), "procedural corner fold".into())],
    };
    let radius = header.cloth.particle_radius_m;
    let rest: Vec<[f64; 3]> = (0..n * n)
        .map(|i| {
            let x = header.cloth.grid_rest_position(i);
            [f64::from(x[0]), f64::from(x[1]), radius]
        })
        .collect();
    // Corner c0 is particle 0 at (-L/2, -L/2); the fold line joins the midpoints of
    // its two edges, (0, -L/2) and (-L/2, 0): direction (-1, 1)/sqrt 2.
    let h = p.side_m / 2.0;
    let line_point = [0.0, -h];
    let dir = [
        -std::f64::consts::FRAC_1_SQRT_2,
        std::f64::consts::FRAC_1_SQRT_2,
    ];
    // In-plane normal pointing from the line towards the corner.
    let normal = [-dir[1], dir[0]];
    let normal = if (rest[0][0] - line_point[0]) * normal[0]
        + (rest[0][1] - line_point[1]) * normal[1]
        > 0.0
    {
        normal
    } else {
        [-normal[0], -normal[1]]
    };
    let signed =
        |q: &[f64; 3]| (q[0] - line_point[0]) * normal[0] + (q[1] - line_point[1]) * normal[1];
    let fold = |q: &[f64; 3], theta: f64| -> [f64; 3] {
        let d = signed(q);
        if d <= 0.0 {
            return *q;
        }
        // Rotate about the fold line; lift grows with the angle so the landed flap sits
        // one thickness above the base layer.
        let along = (q[0] - line_point[0]) * dir[0] + (q[1] - line_point[1]) * dir[1];
        let r = d + p.thickness_m * 0.5 * (theta / std::f64::consts::PI);
        let inplane = r * theta.cos();
        [
            line_point[0] + along * dir[0] + inplane * normal[0],
            line_point[1] + along * dir[1] + inplane * normal[1],
            radius + r * theta.sin() + p.thickness_m * (theta / std::f64::consts::PI),
        ]
    };
    let dt = 1.0 / p.rate_hz;
    let total: f64 = PHASES.iter().sum();
    let frames_n = (total * p.rate_hz).round() as u32;
    let bounds: Vec<f64> = PHASES
        .iter()
        .scan(0.0, |acc, d| {
            *acc += d;
            Some(*acc)
        })
        .collect();
    let rest_hand = [0.35, -0.35, 0.3];
    let mut frames = Vec::with_capacity(frames_n as usize);
    for i in 0..frames_n {
        let t = f64::from(i) * dt;
        let phase = bounds
            .iter()
            .position(|&b| t < b)
            .unwrap_or(PHASES.len() - 1);
        let start = if phase == 0 { 0.0 } else { bounds[phase - 1] };
        let s = (t - start) / PHASES[phase];
        let (theta, trigger, held) = match phase {
            0 | 1 => (0.0, 0.0, false),
            2 => (0.0, s, s > 0.5),
            3 => (std::f64::consts::PI * ease(s), 1.0, true),
            4 => (std::f64::consts::PI, 1.0 - s, s < 0.5),
            _ => (std::f64::consts::PI, 0.0, false),
        };
        let positions: Vec<[f32; 3]> = rest
            .iter()
            .map(|q| fold(q, theta).map(|v| v as f32))
            .collect();
        let corner = fold(&rest[0], theta);
        let above = [corner[0], corner[1], corner[2] + 0.02];
        let hand = match phase {
            0 => rest_hand,
            1 => lerp(rest_hand, above, ease(s)),
            2..=4 => above,
            5 => lerp(above, [above[0], above[1], above[2] + 0.12], ease(s)),
            _ => [above[0], above[1], above[2] + 0.12],
        };
        let mut f = Frame::new(i, dataset::seconds_to_ns(t), positions);
        let c = &mut f.controllers[RIGHT];
        c.position = hand.map(|v| v as f32);
        // Pinch pitched down 40 degrees about x.
        let half = 40f64.to_radians() / 2.0;
        c.orientation = [half.sin() as f32, 0.0, 0.0, half.cos() as f32];
        c.trigger = trigger as f32;
        c.tracked = true;
        let l = &mut f.controllers[dataset::LEFT];
        l.position = [-0.35, -0.35, 0.3];
        l.tracked = true;
        f.update_grasp_positions(&header.grasp_points);
        if held {
            f.grasp_points[0].holder = Holder::Right;
        }
        frames.push(f);
    }
    Recording { header, frames }
}

fn lerp(a: [f64; 3], b: [f64; 3], s: f64) -> [f64; 3] {
    [
        a[0] + (b[0] - a[0]) * s,
        a[1] + (b[1] - a[1]) * s,
        a[2] + (b[2] - a[2]) * s,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn corner_lands_on_the_centre_above_the_base() {
        let rec = corner_fold(&CornerFoldParams::default());
        let last = rec.frames.last().expect("frames");
        let c0 = last.positions[0];
        assert!(c0[0].abs() < 0.01 && c0[1].abs() < 0.01, "corner at {c0:?}");
        assert!(c0[2] > 0.003, "flap above the base layer: {c0:?}");
        // The far corner never moves.
        assert_eq!(last.positions[399], rec.frames[0].positions[399]);
        let held: Vec<u32> = rec
            .frames
            .iter()
            .filter(|f| !f.is_released())
            .map(|f| f.index)
            .collect();
        assert!(!held.is_empty());
        assert!(
            held.windows(2).all(|w| w[1] == w[0] + 1),
            "one grasp interval"
        );
    }
}
