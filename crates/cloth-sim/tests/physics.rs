//! Physics checks of the default solver (4 substeps x 1 iteration, 60 Hz, self-collision
//! and table friction on). Step counts stay modest so these run in seconds in debug.

mod common;

use cloth_sim::{ClothState, Collider, Drive, GraspMode, Hand, Pin, Scene, Shape, Solver};
use common::{HandPath, Seg, dist, flap_clearance, fold_path, min_non_neighbour_gap, run_paths};

/// Tolerance on the thickness checks: one XPBD sweep per substep leaves part of a 3 mm
/// contact unresolved next to a crease, where the hinge pulls the flap down (0.57 mm
/// measured for the stiff 30 m/N cloth folded onto the centre since static table
/// friction holds the base under the hinge, 0.45 mm before; about 0.2 mm elsewhere).
const GAP_TOLERANCE: f32 = 0.6e-3;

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

/// Folds corner c0 toward the centre, completing `travel` of the way (1 = the corner on
/// the centre), then releases and lets the cloth settle for 2 s.
fn fold_corner(scene: &Scene, travel: f32) -> (ClothState, Vec<cloth_sim::StepReport>, [f32; 3]) {
    let mut solver = Solver::new(scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let t = scene.params.contact.thickness;
    let target = [p0[0] * (1.0 - travel), p0[1] * (1.0 - travel), p0[2] + t];
    let path = fold_path(p0, target, 0.106, 0.015);
    let reports = run_paths(&mut solver, &mut st, [Some(&path), None], 2.0);
    (st, reports, target)
}

fn check_corner_fold(scene: &Scene, travel: f32) {
    let (st, reports, target) = fold_corner(scene, travel);
    let t = scene.params.contact.thickness;
    let what = format!(
        "bend compliance {} m/N, travel {travel}",
        scene.params.material.bend_compliance
    );
    assert!(
        reports
            .iter()
            .any(|r| r.grasp.holder(0) == Some(Hand::Left)),
        "{what}: never grasped"
    );
    assert!(reports.last().expect("ran").grasp.holder(0).is_none());
    let x = st.positions();
    // The corner stays where it was put 2 s after release (no spring-back): within 6 cm.
    let off = dist([x[0][0], x[0][1], 0.0], [target[0], target[1], 0.0]);
    assert!(
        off < 0.06,
        "{what}: corner {off} m from its target, at {:?}",
        x[0]
    );
    assert!(
        x[0][2] > t,
        "{what}: corner not on the base layer: {:?}",
        x[0]
    );
    assert_corner_flap_layered(&what, scene, x, 10);
}

/// Layer order and no interpenetration after a corner-0 fold of the 20 x 20 napkin: at
/// least `min_over` flap particles (those with row + column < 10) lie over the base, at
/// least a thickness above it, and no two non-neighbouring particles are closer than a
/// thickness (less [`GAP_TOLERANCE`]).
fn assert_corner_flap_layered(what: &str, scene: &Scene, x: &[[f32; 3]], min_over: usize) {
    let t = scene.params.contact.thickness;
    let (clearance, over) = flap_clearance(&scene.mesh, x, &|p| p % 20 + p / 20 < 10);
    assert!(
        over >= min_over,
        "{what}: only {over} flap particles over the base"
    );
    assert!(
        clearance > t - GAP_TOLERANCE,
        "{what}: flap {clearance} m above base"
    );
    let (gap, a, b) = min_non_neighbour_gap(&scene.mesh, x);
    assert!(
        gap > t - GAP_TOLERANCE,
        "{what}: particles {a} and {b} are {gap} m apart"
    );
}

/// Checks that a folded napkin lies flat on the table: no particle below the table
/// (radius `t / 2`, less 0.1 mm of contact tolerance) and none higher than four
/// thicknesses. Two stacked layers put the particle centres at `t / 2` and `3 t / 2`;
/// the bound leaves two and a half thicknesses for the loop of a crease (a cotton
/// napkin's crease is round: 9.4 mm high in the corner fold with the default 0.5 m/N
/// bending) and is a third of the 3.4 cm the crease used to stand (issue 4).
fn assert_flat(what: &str, x: &[[f32; 3]], t: f32) {
    let (low, high) =
        x.iter()
            .enumerate()
            .fold(((0, f32::MAX), (0, f32::MIN)), |(lo, hi), (i, p)| {
                (
                    if p[2] < lo.1 { (i, p[2]) } else { lo },
                    if p[2] > hi.1 { (i, p[2]) } else { hi },
                )
            });
    assert!(
        low.1 > 0.5 * t - 1e-4,
        "{what}: particle {} at {} m is below the table",
        low.0,
        low.1
    );
    assert!(
        high.1 < 4.0 * t,
        "{what}: particle {} stands {} m above the table (at most {} allowed)",
        high.0,
        high.1,
        4.0 * t
    );
}

/// Issue 4: after the scripted corner fold settled, the crease stood up to 3.4 cm. The
/// fold line crosses the quads of the grid, so a flat crease needs the quad diagonals
/// across it to shorten to about the cloth thickness; they were limited to 10 %
/// compression, which propped the crease open into a loop held taut between stretched
/// warp/weft edges and compressed diagonals. The same 10 % slack on the warp/weft edges
/// let the flap stay compressed and tent up. Now the diagonals (the bias direction)
/// resist only extension (down to one thickness) and warp/weft edges may shorten 2 %.
///
/// Run on the 100 m/N chiffon this was written for, where the corner lands within one
/// grid diagonal step, and on the default cotton (0.5 m/N), whose stiffer flap springs
/// back further and whose corner tip curls up off the base (2.9 cm from the target, the
/// tip 5.6 mm above the table, measured when the default changed).
#[test]
fn corner_fold_settles_flat_with_the_corner_at_its_target() {
    // (bend compliance, corner within, corner height tolerance)
    for (compliance, within, dz) in [(100.0, 0.019, 0.5e-3), (0.5, 0.035, 1.5e-3)] {
        let mut scene = Scene::napkin();
        scene.params.material.bend_compliance = compliance;
        let what = format!("corner fold, {compliance} m/N");
        let t = scene.params.contact.thickness;
        let (st, reports, target) = fold_corner(&scene, 0.92);
        assert!(reports.last().expect("ran").grasp.holder(0).is_none());
        let x = st.positions();
        assert_flat(&what, x, t);
        // The crease lies on a line of particles, so on the chiffon the corner lands
        // within one grid diagonal step (1.9 cm) of where the hand put it (1.3 cm
        // measured).
        let off = dist([x[0][0], x[0][1], 0.0], [target[0], target[1], 0.0]);
        assert!(
            off < within,
            "{what}: corner {off} m from its target, at {:?}",
            x[0]
        );
        // On the base layer: one thickness over the base under it.
        assert!(
            (x[0][2] - 1.5 * t).abs() < dz,
            "{what}: corner at {:?}",
            x[0]
        );
        // Layer order everywhere and no interpenetration, as for the other folds (27
        // flap particles over the base measured).
        assert_corner_flap_layered(&what, &scene, x, 20);
    }
}

#[test]
fn corner_fold_keeps_the_flap_above_the_base_without_interpenetration() {
    check_corner_fold(&Scene::napkin(), 0.92);
}

/// Issue 4: the fold used to hold only at bend compliance 100 m/N and 92 % travel; with
/// stiffer bending or another travel the flap slid back over the base and unfolded.
/// Cause: nothing held the flap: self-contact friction was position-level, scaled by the
/// per-substep push-out (a fraction of a millimetre at rest), and a sharp crease's
/// bending force exceeds any friction. Now self-contacts have velocity-level Coulomb
/// friction and bending has plastic yield and creep (Obi's model), so a held crease sets.
/// Compliances 200..10 m/N span a thin napkin to stiff cotton (bending rigidity about
/// 1e-6..2e-5 N·m for the 2.6 cm napkin edges: compliance ~ edge² / (3 B)).
#[test]
fn corner_fold_holds_for_realistic_bending_and_travels() {
    for compliance in [200.0, 30.0, 10.0] {
        for travel in [0.8, 1.0] {
            let mut scene = Scene::napkin();
            scene.params.material.bend_compliance = compliance;
            check_corner_fold(&scene, travel);
        }
    }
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
    // Both corners stay where they were put (no spring-back).
    for (p, q) in [(0usize, 380usize), (19, 399)] {
        let target = to(x0[p], x0[q]);
        let off = dist([x[p][0], x[p][1], 0.0], [target[0], target[1], 0.0]);
        assert!(off < 0.03, "corner {p} {off} m from its target");
    }
    // About half the flap lies over base triangles (the rows in the fold's loop and any
    // flap particle past the base's side edges do not count).
    let (clearance, over) = flap_clearance(&scene.mesh, x, &|p| p / 20 < 10);
    assert!(over >= 80, "only {over} flap particles over the base");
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
    assert_flat("half fold", x, t);
}

/// Grasps c0, lifts it 30 cm in half a second, shakes it sideways (x = `a` sin(`w` t),
/// peak hand speed `a w`) for two seconds, releases it and lets it fall for two more.
/// Returns the worst strain while shaken, the worst strain in the last second, and the
/// crossings at the end.
fn shake_and_drop(a: f32, w: f32) -> (f32, f32, u32) {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let mut drive = Drive::idle();
    let mut worst = 0.0f32;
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
    let mut worst_late = 0.0f32;
    for f in 0..120 {
        let r = solver.step(&mut st, &Drive::idle());
        assert_eq!(r.first_non_finite, None, "diverged after release");
        if f >= 60 {
            worst_late = worst_late.max(r.max_strain);
        }
    }
    let crossings = cloth_sim::count_crossings(&scene.mesh, st.positions()).count;
    (worst, worst_late, crossings)
}

#[test]
fn controller_at_three_metres_per_second_stays_stable() {
    let (worst, worst_late, _) = shake_and_drop(0.15, 20.0);
    // At 4 x 1 a 3 m/s shake stretches the whipping free end transiently (one
    // Gauss-Seidel sweep per substep cannot keep up; strain limiting pulls it back after
    // each frame); it must stay finite and bounded.
    assert!(worst < 1.5, "strain {worst}");
    // Release: the cloth lands crumpled on the table and must relax. Issue 4 measured
    // ~44 % strain locked in here, from compressed edges and shear diagonals pushing
    // against stretched ones in the pile (max_compression was 0) and self-contacts holding
    // tangles; compression slack and strain limiting after the contacts fix both. With
    // the cotton bending one border edge of the pile stays 6-10 % stretched (7.7 %
    // measured), held by self-contacts; the bound is issue 10's strain limit.
    assert!(worst_late < 0.10, "strain after release {worst_late}");
}

/// Issue 10's rule that a crossing must not outlive a fraction of a second, on eight
/// shakes at 1.8-3.6 m/s. The piles of half of them keep 1-96 crossings for good (the
/// contacts keep a crossing once they have taken it in, and the intersection analysis,
/// off by default, ends them with 282 in all when on), and which half depends on
/// the order the edge-edge contacts are projected in: four orders of the same candidates
/// gave 108, 113, 165 and 212 crossings in all, the solver before the swept edge search 53
/// (docs/physics.md, "Shakes"). The single 3 m/s shake this test replaces passed by that
/// luck.
#[test]
#[ignore = "issue 10: crossings after violent shakes are not all undone (docs/physics.md, Shakes)"]
fn shaken_and_dropped_napkins_end_without_crossings() {
    let shakes = [
        (0.15f32, 20.0f32),
        (0.12, 20.0),
        (0.15, 16.0),
        (0.15, 24.0),
        (0.10, 25.0),
        (0.18, 15.0),
        (0.12, 14.0),
        (0.20, 12.0),
    ];
    let left: Vec<String> = shakes
        .iter()
        .filter_map(|&(a, w)| {
            let (_, _, c) = shake_and_drop(a, w);
            (c > 0).then(|| format!("a {a} m, w {w} rad/s: {c} crossings"))
        })
        .collect();
    assert!(left.is_empty(), "{}", left.join("; "));
}

/// The whole-cloth sleep: a napkin lying on the table freezes (its steps are skipped and
/// change no bit of the positions), a grasp wakes it, and so does a push.
#[test]
fn a_resting_napkin_freezes_and_a_grasp_or_a_push_wakes_it() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let idle = Drive::idle();
    let first = (0..120).find(|_| solver.step(&mut st, &idle).frozen);
    // Every particle sleeps after 15 still frames, and the cloth freezes 15 frames later.
    let first = first.expect("a napkin flat on the table freezes within 2 s");
    assert!((25..=60).contains(&first), "froze at frame {first}");
    let at = st.positions().to_vec();
    for _ in 0..30 {
        assert!(solver.step(&mut st, &idle).frozen);
    }
    assert_eq!(st.positions(), &at[..]);
    assert!(st.velocities().iter().all(|v| *v == [0.0; 3]));

    // A push on one particle wakes the cloth, which then settles and freezes again.
    st.velocities_mut()[210] = [0.0, 0.0, 0.5];
    assert!(!solver.step(&mut st, &idle).frozen);
    assert_ne!(st.positions(), &at[..]);
    assert!((0..120).any(|_| solver.step(&mut st, &idle).frozen));

    // A hand pinching the corner wakes it and lifts the corner.
    let c0 = st.positions()[0];
    let mut drive = Drive::idle();
    for f in 0..30 {
        let c = drive.hand_mut(Hand::Left);
        c.trigger = 1.0;
        c.mode = GraspMode::Point;
        c.position = [c0[0], c0[1], c0[2] + 0.005 * f as f32];
        assert!(!solver.step(&mut st, &drive).frozen, "frame {f}");
    }
    assert!(
        st.positions()[0][2] > c0[2] + 0.1,
        "{:?}",
        st.positions()[0]
    );
}

/// A cloth with crossings never freezes while they last: the contacts and the
/// intersection analysis still have to undo them. The top layer of a half-folded napkin
/// has one particle pushed under the bottom layer.
#[test]
fn a_napkin_with_crossings_does_not_freeze() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let rest = scene.initial_state().positions().to_vec();
    let cols = 20;
    let y = |i: usize| rest[i][1];
    let mid = 0.5 * (y(9 * cols) + y(10 * cols));
    let mut x = rest.clone();
    for (i, p) in x.iter_mut().enumerate() {
        if i / cols >= 10 {
            p[1] = 2.0 * mid - p[1];
            p[2] += 0.006;
        }
    }
    let under = 14 * cols + 10;
    x[under][2] = rest[under][2] - 0.001;
    let mut st = ClothState::from_positions(&scene.mesh, x).expect("valid positions");
    let at_start = cloth_sim::count_crossings(&scene.mesh, st.positions()).count;
    assert!(
        at_start > 0,
        "the pushed-under particle's edges cross the bottom layer"
    );
    let idle = Drive::idle();
    for f in 0..240 {
        let crossed = cloth_sim::count_crossings(&scene.mesh, st.positions()).count;
        let r = solver.step(&mut st, &idle);
        assert!(
            !(r.frozen && crossed > 0),
            "froze with {crossed} crossings at frame {f}"
        );
    }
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

/// Distance from `p` to the bar axis of [`Scene::tablecloth`] and the bar radius.
fn bar_distance(scene: &Scene, p: [f32; 3]) -> (f32, f32) {
    let Some(&Collider {
        shape: Shape::Capsule { a, b, radius },
        ..
    }) = scene
        .colliders
        .iter()
        .find(|c| matches!(c.shape, Shape::Capsule { .. }))
    else {
        panic!("the tablecloth scene has a bar");
    };
    let ab = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
    let ap = [p[0] - a[0], p[1] - a[1], p[2] - a[2]];
    let l2 = ab[0] * ab[0] + ab[1] * ab[1] + ab[2] * ab[2];
    let s = ((ap[0] * ab[0] + ap[1] * ab[1] + ap[2] * ab[2]) / l2).clamp(0.0, 1.0);
    (
        dist(p, [a[0] + s * ab[0], a[1] + s * ab[1], a[2] + s * ab[2]]),
        radius,
    )
}

#[test]
fn tablecloth_hangs_from_the_bar_without_falling_through() {
    let scene = Scene::tablecloth();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let r = 0.5 * scene.params.contact.thickness;
    let mut worst = 0.0f32;
    for f in 0..120 {
        let rep = solver.step(&mut st, &Drive::idle());
        assert_eq!(rep.first_non_finite, None, "diverged at step {f}");
        if f >= 30 {
            worst = worst.max(rep.max_strain);
        }
    }
    let x = st.positions();
    // Nothing inside the bar (one Gauss-Seidel sweep may leave 1 mm of a contact).
    let inside = x
        .iter()
        .map(|&p| {
            let (d, radius) = bar_distance(&scene, p);
            d - radius - r
        })
        .fold(f32::INFINITY, f32::min);
    assert!(inside > -1e-3, "a particle is {inside} m inside the bar");
    // Still draped over it: both halves hang, and the cloth still touches the top (the
    // bar's top is at 1.32 m; a 5 cm edge kept out of the 2 cm bar rides up to about
    // 1 cm above it).
    let top = x.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
    assert!(top > 1.3 && top < 1.34, "highest particle at {top} m");
    // Both halves hang: particles halfway down on either side of the bar (with static
    // table friction the edges stay where they land, right under the bar).
    let hanging = |side: f32| {
        x.iter()
            .filter(|p| p[1] * side > 0.01 && p[2] > 0.4 && p[2] < 1.0)
            .count()
    };
    let (front, back) = (hanging(-1.0), hanging(1.0));
    assert!(
        front > 100 && back > 100,
        "not hanging on both sides: {front} in front, {back} behind"
    );
    assert!(x[0][2] < 0.5 && x[x.len() - 1][2] < 0.5, "edges not down");
    // 25 rows hanging on each side with no kinematic particle to tether to: at the
    // default 4 x 1 one sweep per substep left 12 % (strain limiting included); the
    // scene's 8 x 1 leaves about 3 % (measured) once hanging (from frame 30).
    assert!(worst < 0.05, "max strain {worst}");
}

#[test]
fn tablecloth_lifted_by_two_corners_comes_off_the_bar() {
    let scene = Scene::tablecloth();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    // Let it hang still, then grasp the two corners of the front edge (row 0).
    for _ in 0..30 {
        solver.step(&mut st, &Drive::idle());
    }
    let gp = scene.mesh.grasp_points();
    let corners = [gp[0].particles[0] as usize, gp[1].particles[0] as usize];
    let start = corners.map(|p| st.positions()[p]);
    let mut drive = Drive::idle();
    // Over 2 s, raise both hands to 3 m and pull them 2 m to the front, 2.6 m from the
    // bar, farther than the 2.5 m cloth is long (at 0.6 m to the front, 1.8 m from it,
    // the back 0.7 m of a nearly inextensible cloth still hangs over the bar); hold 1 s.
    let frames = 180;
    for f in 0..frames {
        let s = (f as f32 / 120.0).min(1.0);
        let m = s * s * (3.0 - 2.0 * s);
        for (hand, p) in Hand::BOTH.into_iter().zip(start) {
            let c = drive.hand_mut(hand);
            c.trigger = 1.0;
            c.mode = GraspMode::Point;
            c.position = [p[0], p[1] - 2.0 * m, p[2] + (3.0 - p[2]) * m];
        }
        let rep = solver.step(&mut st, &drive);
        assert_eq!(rep.first_non_finite, None, "diverged at step {f}");
        if f == frames - 1 {
            assert_eq!(rep.grasp.holder(0), Some(Hand::Left));
            assert_eq!(rep.grasp.holder(1), Some(Hand::Right));
            // 2.5 m hanging from two points at the scene's 8 x 1: tethers to the held
            // corners and strain limiting keep it under 2 % (1.5 % measured).
            assert!(rep.max_strain < 0.05, "strain {}", rep.max_strain);
        }
    }
    let x = st.positions();
    for (p, h) in corners.into_iter().zip(drive.controllers) {
        assert!(dist(x[p], h.position) < 1e-3, "corner {p} left its hand");
    }
    // Off the bar: every particle clear of it by more than 5 cm.
    let clear = x
        .iter()
        .map(|&p| {
            let (d, radius) = bar_distance(&scene, p);
            d - radius
        })
        .fold(f32::INFINITY, f32::min);
    assert!(clear > 0.05, "a particle is still {clear} m from the bar");
}

/// Centroid of the positions.
fn centroid(x: &[[f32; 3]]) -> [f32; 3] {
    let mut c = [0.0f32; 3];
    for p in x {
        for k in 0..3 {
            c[k] += p[k];
        }
    }
    c.map(|v| v / x.len() as f32)
}

/// Creep speed (m/s) of the napkin lying on a table tilted by `deg` (gravity tilted in
/// the x-z plane, which is the same thing for a plane): the centroid's travel between
/// 1 s and 3 s after it is laid down, over those 2 s.
fn creep_on_tilted_table(deg: f32) -> f32 {
    let mut scene = Scene {
        colliders: vec![Collider::floor(0.0)],
        ..Scene::napkin()
    };
    let (s, c) = deg.to_radians().sin_cos();
    scene.params.gravity = [9.81 * s, 0.0, -9.81 * c];
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let mut at_1s = [0.0; 3];
    for f in 0..180 {
        let r = solver.step(&mut st, &Drive::idle());
        assert_eq!(r.first_non_finite, None);
        if f == 59 {
            at_1s = centroid(st.positions());
        }
    }
    dist(centroid(st.positions()), at_1s) / 2.0
}

#[test]
fn napkin_on_a_table_tilted_below_the_friction_angle_does_not_creep() {
    // Shipped table friction: static 0.6, the friction angle atan(0.6) = 31 degrees.
    for deg in [10.0, 20.0, 28.0] {
        let v = creep_on_tilted_table(deg);
        assert!(v < 1e-4, "tilted {deg} degrees: creeps at {} mm/s", v * 1e3);
    }
}

#[test]
fn napkin_on_a_table_tilted_above_the_friction_angle_slides() {
    // Dynamic friction 0.4: at 40 degrees it accelerates at g (sin - 0.4 cos) = 3.3 m/s²;
    // at 35 degrees (just over the static angle) at 2.4 m/s².
    for deg in [35.0, 40.0] {
        let v = creep_on_tilted_table(deg);
        assert!(v > 1.0, "tilted {deg} degrees: slides at only {v} m/s");
    }
}

#[test]
fn two_hand_half_fold_does_not_drag_the_bottom_layer() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let x0 = st.positions().to_vec();
    let t = scene.params.contact.thickness;
    let to = |_: [f32; 3], q: [f32; 3]| [q[0], q[1], q[2] + t];
    let left = fold_path(x0[0], to(x0[0], x0[380]), 0.15, 0.015);
    let right = fold_path(x0[19], to(x0[19], x0[399]), 0.15, 0.015);
    run_paths(&mut solver, &mut st, [Some(&left), Some(&right)], 2.0);
    let x = st.positions();
    // The far edge (row 19) is the bottom layer's: it stays where it lay.
    let slide = (380..400)
        .map(|p| dist([x[p][0], x[p][1], 0.0], [x0[p][0], x0[p][1], 0.0]))
        .fold(0.0, f32::max);
    assert!(slide < 0.01, "bottom layer dragged {slide} m");
    // The open edges (rows 0 and 19) end together.
    let apart = (0..20)
        .map(|c| dist([x[c][0], x[c][1], 0.0], [x[380 + c][0], x[380 + c][1], 0.0]))
        .fold(0.0, f32::max);
    assert!(apart < 0.02, "open edges {apart} m apart");
}

/// One step of `drive` with the left hand at `pos` (trigger pulled, point mode).
fn pinch_at(
    solver: &mut Solver,
    st: &mut ClothState,
    drive: &mut Drive,
    pos: [f32; 3],
) -> cloth_sim::StepReport {
    let c = drive.hand_mut(Hand::Left);
    c.position = pos;
    c.trigger = 1.0;
    c.mode = GraspMode::Point;
    solver.step(st, drive)
}

#[test]
fn pinch_off_the_corner_is_recorded_as_the_corner_held() {
    let scene = Scene::napkin();
    let c0 = scene.initial_state().positions()[0];
    // 1 and 2 cm off the corner: along each edge, along the diagonal, and outside.
    let s = std::f32::consts::FRAC_1_SQRT_2;
    for d in [0.01, 0.015, 0.02] {
        for dir in [[1.0, 0.0], [0.0, 1.0], [s, s], [-s, -s], [-1.0, 0.0]] {
            let mut solver = Solver::new(&scene).expect("valid scene");
            let mut st = scene.initial_state();
            let mut drive = Drive::idle();
            let at = [c0[0] + d * dir[0], c0[1] + d * dir[1], c0[2] + 0.005];
            let r = pinch_at(&mut solver, &mut st, &mut drive, at);
            assert_eq!(
                r.grasp.holder(0),
                Some(Hand::Left),
                "pinch {d} m off c0 towards {dir:?} not flagged as c0 held"
            );
            // Only that corner: the others are 0.5 m away.
            assert!((1..8).all(|g| r.grasp.holder(g).is_none()), "{:?}", r.grasp);
        }
    }
}

#[test]
fn pinching_a_folded_corner_lifts_every_layer() {
    let scene = Scene::napkin();
    let (mut st, _, _) = fold_corner(&scene, 0.6);
    let mut solver = Solver::new(&scene).expect("valid scene");
    let x0 = st.positions().to_vec();
    let corner = x0[0];
    // The base particles under the folded corner (within 1 cm of it across the table).
    let under: Vec<usize> = (0..x0.len())
        .filter(|&p| {
            let r = p / 20;
            let c = p % 20;
            r + c >= 10 && dist([x0[p][0], x0[p][1], 0.0], [corner[0], corner[1], 0.0]) < 0.01
        })
        .collect();
    assert!(
        !under.is_empty(),
        "no base particle under the corner at {corner:?}"
    );
    let mut drive = Drive::idle();
    for k in 0..60 {
        let lift = 0.1 * k as f32 / 59.0;
        pinch_at(
            &mut solver,
            &mut st,
            &mut drive,
            [corner[0], corner[1], corner[2] + 0.005 + lift],
        );
    }
    let x = st.positions();
    assert!(x[0][2] > corner[2] + 0.09, "corner at {:?}", x[0]);
    for &p in &under {
        assert!(
            x[p][2] > x0[p][2] + 0.09,
            "base particle {p} under the corner left behind at {:?}",
            x[p]
        );
    }
}

#[test]
fn held_particles_never_go_below_the_table() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let c0 = st.positions()[0];
    let r = 0.5 * scene.params.contact.thickness;
    let mut drive = Drive::idle();
    // Grasp the corner, press the hand 3 cm into the table, then lift it again.
    for k in 0..90 {
        let dz = if k < 60 {
            -0.03 * k as f32 / 59.0
        } else {
            -0.03 + 0.1 * (k - 59) as f32 / 30.0
        };
        let rep = pinch_at(&mut solver, &mut st, &mut drive, [c0[0], c0[1], c0[2] + dz]);
        assert_eq!(rep.grasp.holder(0), Some(Hand::Left), "step {k}");
        let low = st
            .positions()
            .iter()
            .map(|p| p[2])
            .fold(f32::INFINITY, f32::min);
        assert!(low > r - 1e-4, "step {k}: a particle at z = {low}");
    }
    // The hand has it again once above the table.
    assert!(
        (st.positions()[0][2] - (c0[2] + 0.07)).abs() < 1e-4,
        "{:?}",
        st.positions()[0]
    );
}

/// A one-segment-per-phase path: grasp above `p`, carry along an arc of height `apex` to
/// above `to` in `carry` seconds, release there, retract.
fn carry_path(p: [f32; 3], to: [f32; 3], apex: f32, lift: f32, carry: f32) -> HandPath {
    let above = |q: [f32; 3], dz: f32| [q[0], q[1], q[2] + dz];
    let seg = |dur, to, arc, trigger| Seg {
        dur,
        to,
        arc,
        trigger,
    };
    HandPath {
        start: above(p, 0.01),
        mode: GraspMode::Point,
        segs: vec![
            seg(0.1, above(p, 0.01), 0.0, 1.0),
            seg(carry, above(to, lift), apex, 1.0),
            seg(0.1, above(to, lift), 0.0, 0.0),
            seg(0.3, above(to, 0.1), 0.0, 0.0),
        ],
    }
}

/// Runs the paths and then `settle_s` idle, returning the crossings, the fastest
/// particle's speed over the last frame (m/s, from displacement) and the peak strain
/// after the last release.
fn run_scenario(
    solver: &mut Solver,
    st: &mut ClothState,
    paths: [Option<&HandPath>; 2],
    settle_s: f32,
) -> (u32, f32, f32) {
    let mesh = solver.mesh().clone();
    let reports = run_paths(solver, st, paths, settle_s);
    let released = reports
        .iter()
        .rposition(|r| r.grasp.any_held())
        .unwrap_or(0);
    let peak = reports[released..]
        .iter()
        .map(|r| r.max_strain)
        .fold(0.0, f32::max);
    let x1 = st.positions().to_vec();
    solver.step(st, &Drive::idle());
    let speed = st
        .positions()
        .iter()
        .zip(&x1)
        .map(|(a, b)| dist(*a, *b) * 60.0)
        .fold(0.0, f32::max);
    (
        cloth_sim::count_crossings(&mesh, st.positions()).count,
        speed,
        peak,
    )
}

fn half_fold_paths(x0: &[[f32; 3]], t: f32, carry: f32, apex: f32) -> [HandPath; 2] {
    let to = |q: [f32; 3]| [q[0], q[1] - 0.01, q[2] + t];
    [
        carry_path(x0[0], to(x0[380]), apex, 0.01, carry),
        carry_path(x0[19], to(x0[399]), apex, 0.01, carry),
    ]
}

#[test]
fn fast_half_fold_ends_layered_and_at_rest() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let x0 = st.positions().to_vec();
    let [l, r] = half_fold_paths(&x0, scene.params.contact.thickness, 1.0, 0.12);
    let (crossings, speed, peak) = run_scenario(&mut solver, &mut st, [Some(&l), Some(&r)], 2.0);
    println!("fast half fold: {crossings} crossings, {speed} m/s, strain {peak}");
    assert_eq!(crossings, 0, "crossings at rest");
    assert!(speed < 0.005, "still moving at {speed} m/s");
    assert!(peak < 0.1, "peak strain {peak}");
}

#[test]
#[ignore = "known failure (issue 10): 20 crossings at rest with the cotton bending (22 with the 100 m/N chiffon, 179 before crease-aware contacts and fold shortening, 719 before edge-edge contacts)"]
fn half_then_quarter_fold_ends_layered_and_at_rest() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let x0 = st.positions().to_vec();
    let t = scene.params.contact.thickness;
    let [l, r] = half_fold_paths(&x0, t, 1.8, 0.15);
    let (c1, _, _) = run_scenario(&mut solver, &mut st, [Some(&l), Some(&r)], 1.0);
    println!("half fold: {c1} crossings");
    // PP_cm: the stacked corners c1/c2 and the crease end m12 (x = +0.25) onto x = -0.23.
    let x = st.positions().to_vec();
    let corner = x[19];
    let crease = x[189];
    let to = |q: [f32; 3]| [-q[0] + 0.02, q[1], q[2] + 2.0 * t];
    let left = carry_path(corner, to(corner), 0.12, 0.01, 1.8);
    let right = carry_path(crease, to(crease), 0.12, 0.01, 1.8);
    let (crossings, speed, peak) =
        run_scenario(&mut solver, &mut st, [Some(&left), Some(&right)], 2.0);
    println!("quarter fold: {crossings} crossings, {speed} m/s, strain {peak}");
    assert_eq!(crossings, 0, "crossings at rest");
    assert!(speed < 0.005, "still moving at {speed} m/s");
    assert!(peak < 0.1, "peak strain {peak}");
}

#[test]
fn napkin_lifted_by_two_corners_and_dropped_piles_without_crossings() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let x0 = st.positions().to_vec();
    let up = |q: [f32; 3]| [q[0], q[1] + 0.25, 0.45];
    let lift = |p: [f32; 3]| HandPath {
        start: [p[0], p[1], p[2] + 0.01],
        mode: GraspMode::Point,
        segs: vec![
            Seg {
                dur: 0.1,
                to: [p[0], p[1], p[2] + 0.01],
                arc: 0.0,
                trigger: 1.0,
            },
            Seg {
                dur: 1.2,
                to: up(p),
                arc: 0.0,
                trigger: 1.0,
            },
            Seg {
                dur: 1.0,
                to: up(p),
                arc: 0.0,
                trigger: 1.0,
            },
            Seg {
                dur: 0.05,
                to: up(p),
                arc: 0.0,
                trigger: 0.0,
            },
        ],
    };
    let (l, r) = (lift(x0[0]), lift(x0[19]));
    let (crossings, speed, peak) = run_scenario(&mut solver, &mut st, [Some(&l), Some(&r)], 2.0);
    println!("drop: {crossings} crossings, {speed} m/s, strain {peak}");
    assert_eq!(crossings, 0, "crossings at rest");
    assert!(speed < 0.005, "still moving at {speed} m/s");
    assert!(peak < 0.1, "peak strain {peak}");
}

#[test]
fn sloppy_fast_half_fold_ends_layered_at_rest_and_above_the_table() {
    let scene = Scene::napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let x0 = st.positions().to_vec();
    // 1 s carry, a low arc, 3 cm past the far corners and 2 cm into the table.
    let to = |q: [f32; 3]| [q[0], q[1] + 0.03, -0.02];
    let left = carry_path(x0[0], to(x0[380]), 0.08, 0.0, 1.0);
    let right = carry_path(x0[19], to(x0[399]), 0.08, 0.0, 1.0);
    let r = 0.5 * scene.params.contact.thickness;
    let mut drive = Drive::idle();
    let mut grasped = false;
    for f in 0..(left.duration() * 60.0).ceil() as usize {
        let t = (f + 1) as f32 / 60.0;
        for (hand, p) in Hand::BOTH.into_iter().zip([&left, &right]) {
            let c = drive.hand_mut(hand);
            (c.position, c.trigger) = p.at(t);
            c.mode = p.mode;
        }
        let rep = solver.step(&mut st, &drive);
        grasped |= rep.grasp.holder(0) == Some(Hand::Left);
        // Held or not, nothing goes into the table (issue 10: a held particle ended
        // 22 mm below the table top).
        let low = st
            .positions()
            .iter()
            .map(|p| p[2])
            .fold(f32::INFINITY, f32::min);
        assert!(low > r - 1e-4, "step {f}: a particle at z = {low}");
    }
    assert!(grasped, "never grasped");
    let (crossings, speed, peak) = run_scenario(&mut solver, &mut st, [None, None], 2.0);
    println!("sloppy half fold: {crossings} crossings, {speed} m/s, strain {peak}");
    assert_eq!(crossings, 0, "crossings at rest");
    assert!(speed < 0.005, "still moving at {speed} m/s");
    assert!(peak < 0.1, "peak strain {peak}");
}

/// Peirce's cantilever test (ASTM D1388): the napkin lies on the table with `edges`
/// mesh edges of it over the table's edge (x = 0.8 m); after 3 s the chord from the
/// table edge to the overhang's tip (the middle rows of the last column) droops by
/// `theta`, and the bending length is `c = l (cos(theta / 2) / (8 tan theta))^(1/3)`
/// for an overhang `l`. Returns `c` in metres.
fn bending_length(scene: &Scene, edges: u32) -> f32 {
    let cell = 0.5 / 19.0;
    let overhang = edges as f32 * cell;
    let mut scene = scene.clone();
    scene.pose = cloth_sim::InitialPose::Flat {
        center: [
            0.8 + overhang - 0.25,
            0.0,
            0.5 * scene.params.contact.thickness,
        ],
        yaw_rad: 0.0,
    };
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    for _ in 0..180 {
        let r = solver.step(&mut st, &Drive::idle());
        assert_eq!(r.first_non_finite, None);
    }
    let x = st.positions();
    // The tip: the last column (index 19 of each row), rows 5..15 (away from the
    // free corners).
    let tip: Vec<[f32; 3]> = (5..15).map(|r| x[r * 20 + 19]).collect();
    let n = tip.len() as f32;
    let (tx, tz) = (
        tip.iter().map(|p| p[0]).sum::<f32>() / n,
        tip.iter().map(|p| p[2]).sum::<f32>() / n,
    );
    let theta = (-tz).atan2(tx - 0.8);
    overhang * ((0.5 * theta).cos() / (8.0 * theta.tan())).cbrt()
}

/// The napkin's bending stiffness is a cotton napkin's: a bending length of 2-4 cm in
/// the cantilever test (ASTM D1388 figures: light shirting 1.5-2.5 cm, napkin and
/// table linen 2.5-3.5 cm, denim 3-5 cm), measured on the elastic part alone (no
/// plastic creep) with 3 and 4 edges (7.9 and 10.5 cm) over the edge, where the droop is
/// small and the formula well conditioned. The old default, 100 m/N, was chiffon: about
/// 1 cm. Measured (`cargo test --release -p cloth-sim --test physics bending_length --
/// --nocapture`): 3.0 and 3.3 cm at the default 0.5 m/N, 1.0 and 1.1 cm at 100.
#[test]
fn napkin_bending_length_is_that_of_cotton() {
    let default = Scene::napkin().params.material.bend_compliance;
    // (bend compliance, the bending lengths it must give, m)
    for (compliance, range) in [(default, 0.02..0.04), (100.0, 0.0..0.015)] {
        let mut scene = Scene::napkin();
        scene.params.material.bend_creep = 0.0;
        scene.params.material.bend_compliance = compliance;
        for edges in [3, 4] {
            let c = bending_length(&scene, edges);
            eprintln!(
                "{compliance} m/N, {edges} edges over: bending length {:.2} cm",
                100.0 * c
            );
            assert!(
                range.contains(&c),
                "{compliance} m/N, {edges} edges over: {c} m"
            );
        }
    }
}
