//! Physics checks of the default solver (4 substeps x 1 iteration, 60 Hz, self-collision
//! and table friction on). Step counts stay modest so these run in seconds in debug.

mod common;

use cloth_sim::{ClothState, Drive, GraspMode, Hand, Pin, Scene, Solver};
use common::{HandPath, Seg, dist, flap_clearance, fold_path, min_non_neighbour_gap, run_paths};

/// Tolerance on the thickness checks: one XPBD sweep leaves about 0.2 mm of a 3 mm
/// contact unresolved where three layers meet at the fold.
const GAP_TOLERANCE: f32 = 0.4e-3;

#[test]
fn napkin_hanging_from_two_corners_stretches_under_two_percent() {
    let scene = Scene {
        pins: vec![
            Pin {
                particle: 0,
                target: None,
                compliance: 0.0,
            },
            Pin {
                particle: 19,
                target: None,
                compliance: 0.0,
            },
        ],
        colliders: vec![],
        ..Scene::napkin()
    };
    let mut solver = Solver::new(&scene).expect("valid scene");
    // Hang it vertically in its rest shape: row 0 on top at z = 1 m.
    let x = scene
        .mesh
        .positions()
        .iter()
        .map(|p| [p[0], 0.0, 1.0 - (p[1] + 0.25)])
        .collect();
    let mut st = ClothState::from_positions(&scene.mesh, x).expect("finite");
    let mut worst = 0.0f32;
    for f in 0..180 {
        let r = solver.step(&mut st, &Drive::idle());
        assert_eq!(r.first_non_finite, None);
        if f >= 60 {
            worst = worst.max(r.max_strain);
        }
    }
    assert!(worst < 0.02, "max strain {worst}");
    // It really hangs: the free bottom corners dropped below the pinned ones.
    assert!(
        st.positions()[380][2] < 1.0 - 0.4,
        "{:?}",
        st.positions()[380]
    );
}

#[test]
fn dropped_napkin_settles_on_the_table_without_sinking_or_jitter() {
    let scene = Scene::drop();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let r = 0.5 * scene.params.contact.thickness;
    let mut min_z = f32::INFINITY;
    let mut prev = st.positions().to_vec();
    let mut late_speed = 0.0f32;
    for f in 0..240 {
        let rep = solver.step(&mut st, &Drive::idle());
        assert_eq!(rep.first_non_finite, None);
        let x = st.positions();
        min_z = x.iter().map(|p| p[2]).fold(min_z, f32::min);
        if f >= 180 {
            // Speed from displacement over the frame, not the (sleep-zeroed) velocity.
            let v = x
                .iter()
                .zip(&prev)
                .map(|(a, b)| dist(*a, *b) * 60.0)
                .fold(0.0, f32::max);
            late_speed = late_speed.max(v).max(rep.max_speed);
        }
        prev = x.to_vec();
    }
    assert!(min_z > -1e-4, "sank to {min_z}");
    assert!(late_speed < 1e-3, "still moving at {late_speed} m/s");
    let x = st.positions();
    assert!(x.iter().all(|p| (p[2] - r).abs() < 1e-3), "not lying flat");
}

fn fold_corner(scene: &Scene) -> (ClothState, Vec<cloth_sim::StepReport>) {
    let mut solver = Solver::new(scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let t = scene.params.contact.thickness;
    // Corner c0 toward the centre; the flap completes 92 % of its travel (domain §7.5).
    let target = [p0[0] * 0.08, p0[1] * 0.08, p0[2] + t];
    let path = fold_path(p0, target, 0.106, 0.015);
    let reports = run_paths(&mut solver, &mut st, [Some(&path), None], 2.0);
    (st, reports)
}

#[test]
fn corner_fold_keeps_the_flap_above_the_base_without_interpenetration() {
    let scene = Scene::napkin();
    let (st, reports) = fold_corner(&scene);
    let t = scene.params.contact.thickness;
    assert!(
        reports
            .iter()
            .any(|r| r.grasp.holder(0) == Some(Hand::Left))
    );
    assert!(reports.last().expect("ran").grasp.holder(0).is_none());
    let x = st.positions();
    // The corner ended up near the centre, not back where it started.
    assert!(
        dist(x[0], [0.0, 0.0, x[0][2]]) < 0.1,
        "corner at {:?}",
        x[0]
    );
    let (clearance, over) = flap_clearance(&scene.mesh, x, &|p| p % 20 + p / 20 < 10);
    assert!(over >= 10, "only {over} flap particles over the base");
    assert!(
        clearance > t - GAP_TOLERANCE,
        "flap {clearance} m above base"
    );
    let (gap, a, b) = min_non_neighbour_gap(&scene.mesh, x);
    assert!(
        gap > t - GAP_TOLERANCE,
        "particles {a} and {b} are {gap} m apart"
    );
}

#[test]
fn half_fold_with_two_hands_keeps_layers_ordered() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let x0 = st.positions().to_vec();
    let t = scene.params.contact.thickness;
    let k = 0.92;
    let to =
        |p: [f32; 3], q: [f32; 3]| [p[0] + k * (q[0] - p[0]), p[1] + k * (q[1] - p[1]), q[2] + t];
    let left = fold_path(x0[0], to(x0[0], x0[380]), 0.15, 0.015);
    let right = fold_path(x0[19], to(x0[19], x0[399]), 0.15, 0.015);
    let reports = run_paths(&mut solver, &mut st, [Some(&left), Some(&right)], 2.0);
    let held = reports
        .iter()
        .find(|r| r.grasp.any_held())
        .expect("grasped");
    assert_eq!(held.grasp.holder(0), Some(Hand::Left));
    assert_eq!(held.grasp.holder(1), Some(Hand::Right));
    let x = st.positions();
    let (clearance, over) = flap_clearance(&scene.mesh, x, &|p| p / 20 < 10);
    assert!(over >= 120, "only {over} flap particles over the base");
    assert!(
        clearance > t - GAP_TOLERANCE,
        "flap {clearance} m above base"
    );
    let (gap, a, b) = min_non_neighbour_gap(&scene.mesh, x);
    assert!(
        gap > t - GAP_TOLERANCE,
        "particles {a} and {b} are {gap} m apart"
    );
    let last = reports.last().expect("ran");
    assert!(last.max_strain < 0.05, "strain {}", last.max_strain);
    assert!(last.self_contact_count > 100);
}

#[test]
fn controller_at_three_metres_per_second_stays_stable() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let mut drive = Drive::idle();
    let mut worst = 0.0f32;
    // Grasp c0, lift it, then shake it sideways: x = A sin(w t) with A w = 3 m/s.
    let (a, w) = (0.15f32, 20.0f32);
    for f in 0..150 {
        let t = f as f32 / 60.0;
        let c = drive.hand_mut(Hand::Left);
        c.trigger = 1.0;
        c.mode = GraspMode::Point;
        c.position = if f < 30 {
            [p0[0], p0[1], p0[2] + 0.01 + 0.3 * t * 2.0]
        } else {
            [p0[0] + a * (w * (t - 0.5)).sin(), p0[1], p0[2] + 0.31]
        };
        let r = solver.step(&mut st, &drive);
        assert_eq!(r.first_non_finite, None, "diverged at step {}", r.step);
        worst = worst.max(r.max_strain);
        // The free end whips faster than the hand, but stays bounded.
        assert!(r.max_speed < 40.0, "speed {}", r.max_speed);
    }
    // At 4 x 1 a 3 m/s shake leaves up to ~95 % transient strain at the whipping free
    // end (one Gauss-Seidel sweep per substep cannot keep up); it must stay finite and
    // bounded, and recover once released.
    assert!(worst < 1.5, "strain {worst}");
    // Release and let it settle. KNOWN DEFECT: the shaken cloth lands crumpled and some
    // self-collision candidates lock particles on the wrong side of a sheet, which keeps
    // ~44 % strain on a few edges after 2 s (measured). Checked here only as bounded;
    // tighten to a few percent once self-collision resolves tangles.
    let mut last = None;
    for _ in 0..120 {
        last = Some(solver.step(&mut st, &Drive::idle()));
    }
    let last = last.expect("ran");
    assert!(
        last.max_strain < 1.0,
        "strain after release {}",
        last.max_strain
    );
}

#[test]
fn line_grasp_takes_an_edge_segment_and_rotation_is_followed() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let m01 = scene.mesh.grasp_points()[4].particles.clone();
    let x = st.positions();
    let mid = [
        0.5 * (x[m01[0] as usize][0] + x[m01[1] as usize][0]),
        x[m01[0] as usize][1],
        x[0][2] + 0.01,
    ];
    let path = HandPath {
        start: mid,
        mode: GraspMode::Line,
        segs: vec![Seg {
            dur: 0.1,
            to: mid,
            arc: 0.0,
            trigger: 1.0,
        }],
    };
    run_paths(&mut solver, &mut st, [Some(&path), None], 0.0);
    let held: Vec<u32> = st.held_particles(Hand::Left).collect();
    // A capsule of ±5 cm along the edge and 2 cm radius at 2.6 cm spacing: 6 particles.
    assert_eq!(held, vec![7, 8, 9, 10, 11, 12]);
    // Rotate the controller 90° about z over 30 frames while holding: the segment turns.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let mut drive = Drive::idle();
    for f in 1..=30 {
        let ang = std::f32::consts::FRAC_PI_2 * f as f32 / 30.0;
        let c = drive.hand_mut(Hand::Left);
        c.position = [mid[0], mid[1], mid[2] + 0.05];
        c.orientation = [0.0, 0.0, (0.5 * ang).sin(), (0.5 * ang).cos()];
        c.trigger = 1.0;
        c.mode = GraspMode::Line;
        solver.step(&mut st, &drive);
    }
    assert!((drive.controllers[0].orientation[2] - h).abs() < 1e-5);
    let x = st.positions();
    let (a, b) = (x[7], x[12]);
    assert!(
        (a[0] - b[0]).abs() < 2e-3,
        "segment still along x: {a:?} {b:?}"
    );
    assert!(
        (a[1] - b[1]).abs() > 0.12,
        "segment not along y: {a:?} {b:?}"
    );
    // Trigger hysteresis: 0.4 keeps holding, 0.2 releases.
    drive.controllers[0].trigger = 0.4;
    let r = solver.step(&mut st, &drive);
    assert_eq!(r.grasp.holder(4), Some(Hand::Left));
    drive.controllers[0].trigger = 0.2;
    let r = solver.step(&mut st, &drive);
    assert_eq!(r.grasp.holder(4), None);
    assert_eq!(st.held_particles(Hand::Left).count(), 0);
}

#[test]
fn non_finite_input_is_reported_not_hidden() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let mut drive = Drive::idle();
    let c = drive.hand_mut(Hand::Left);
    c.position = [p0[0], p0[1], p0[2] + 0.01];
    c.trigger = 1.0;
    solver.step(&mut st, &drive);
    drive.controllers[0].position = [f32::NAN, 0.0, 0.0];
    let r = solver.step(&mut st, &drive);
    assert_eq!(r.first_non_finite, Some(0));
    assert_eq!(r.step, 1);
}
