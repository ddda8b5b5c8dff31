//! Golden hash of the state bits after a scripted corner fold. CI runs this with and
//! without the `parallel` feature against the same constant; the parallel run forces
//! every colour through rayon (`parallel_min_batch = 1`). A re-mint is its own commit.

mod common;

use cloth_sim::{Scene, Solver};
use common::{fold_path, run_paths};

const GOLDEN: u64 = 0x6f5c_cdf5_5138_b377;

fn run() -> u64 {
    let mut scene = Scene::napkin().randomized(42, 0.1);
    scene.params.parallel_min_batch = 1;
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let path = fold_path(p0, [p0[0] * 0.5, p0[1] * 0.5, p0[2] + 0.003], 0.08, 0.015);
    run_paths(&mut solver, &mut st, [Some(&path), None], 0.2);
    st.bit_hash()
}

#[test]
fn state_hash_matches_golden_and_repeats() {
    let a = run();
    let b = run();
    assert_eq!(a, b, "two runs differ");
    assert_eq!(
        a, GOLDEN,
        "state hash {a:#018x} differs from the golden value"
    );
}
