//! `SimParams::refine = 2`: the solver simulates the 39 x 39 grid whose even-index
//! particles are the napkin, and the caller sees the 20 x 20 napkin.

mod common;

use cloth_sim::{Drive, GraspMode, Hand, Scene, Solver};
use common::{fold_path, run_paths};

fn refined_napkin() -> Scene {
    let mut scene = Scene::napkin();
    scene.params.refine = 2;
    scene
}

#[test]
fn refined_solver_simulates_the_fine_grid_and_reports_the_napkin() {
    let scene = refined_napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    assert_eq!(solver.mesh().particle_count(), 400);
    let (fine, x) = solver.refined_cloth().expect("refined");
    assert_eq!(fine.particle_count(), 39 * 39);
    assert_eq!(x.len(), 39 * 39);
    // The even-index rest positions are the napkin's, bit for bit.
    for (p, &rest) in scene.mesh.positions().iter().enumerate() {
        let f = 2 * (p / 20) * 39 + 2 * (p % 20);
        assert_eq!(fine.positions()[f], rest);
    }
    assert_eq!(fine.grasp_points()[2].particles, vec![39 * 39 - 1]);
    assert_eq!(fine.grasp_points()[4].particles, vec![18, 20]);

    // Grasp c0 and lift it 10 cm: the napkin's c0 follows the hand, c0 is flagged.
    let mut state = scene.initial_state();
    let c0 = state.positions()[0];
    let mut drive = Drive::idle();
    for k in 0..30 {
        let left = drive.hand_mut(Hand::Left);
        left.position = [c0[0], c0[1], c0[2] + 0.1 * k as f32 / 29.0];
        left.trigger = 1.0;
        left.mode = GraspMode::Point;
        let report = solver.step(&mut state, &drive);
        assert_eq!(report.first_non_finite, None);
        assert_eq!(report.grasp.holder(0), Some(Hand::Left));
    }
    assert!((state.positions()[0][2] - (c0[2] + 0.1)).abs() < 1e-4);
    assert_eq!(state.holder(0), Some(Hand::Left));
    assert_eq!(state.step_count(), 30);
    let (_, x) = solver.refined_cloth().expect("refined");
    for (p, &q) in state.positions().iter().enumerate() {
        assert_eq!(x[2 * (p / 20) * 39 + 2 * (p % 20)], q);
    }
}

/// A corner fold of the refined napkin (1521 simulated particles: three constraint
/// blocks, swept in parallel with the `parallel` feature).
fn refined_fold_hash() -> u64 {
    let scene = refined_napkin().randomized(42, 0.1);
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let path = fold_path(p0, [p0[0] * 0.5, p0[1] * 0.5, p0[2] + 0.003], 0.08, 0.015);
    run_paths(&mut solver, &mut st, [Some(&path), None], 0.2);
    st.bit_hash()
}

#[test]
fn refined_runs_repeat_bit_for_bit() {
    assert_eq!(refined_fold_hash(), refined_fold_hash());
}

#[cfg(feature = "parallel")]
#[test]
fn refined_runs_are_the_same_on_any_thread_count() {
    let hashes: Vec<u64> = (1..=3)
        .map(|threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool")
                .install(refined_fold_hash)
        })
        .collect();
    assert!(hashes.iter().all(|&h| h == hashes[0]), "{hashes:x?}");
}

#[test]
fn a_state_edited_by_the_caller_is_interpolated_onto_the_fine_grid() {
    let scene = refined_napkin();
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    solver.step(&mut st, &Drive::idle());
    // Lift the whole napkin 10 cm: the fine cloth follows, it does not stay on the table.
    for p in st.positions_mut() {
        p[2] += 0.1;
    }
    solver.step(&mut st, &Drive::idle());
    let (_, x) = solver.refined_cloth().expect("refined");
    let lowest = x.iter().map(|p| p[2]).fold(f32::INFINITY, f32::min);
    assert!(lowest > 0.09, "fine cloth at {lowest}");
    assert!(st.positions().iter().all(|p| p[2] > 0.09));
}
