//! Golden hashes of the state bits after a scripted corner fold. CI runs this with and
//! without the `parallel` feature against the same constants. The napkin as shipped is one
//! constraint block (swept serially either way); split into blocks of 100 particles
//! (`block_particles`: five rows, four blocks in two block colours), the parallel run sweeps
//! two blocks at a time and projects the tether colours with rayon. A re-mint is its own
//! commit.

mod common;

use cloth_sim::{Scene, Solver};
use common::{fold_path, run_paths};

/// The napkin with default parameters.
const GOLDEN: u64 = 0x217f_1601_3897_50cf;
/// The napkin in blocks of 100 particles.
const GOLDEN_BLOCKS: u64 = 0xe4fd_dc3f_559d_cc43;

fn run(block_particles: Option<u32>) -> u64 {
    let mut scene = Scene::napkin().randomized(42, 0.1);
    if let Some(b) = block_particles {
        scene.params.block_particles = b;
    }
    let mut solver = Solver::new(&scene).expect("valid scene");
    let mut st = scene.initial_state();
    let p0 = st.positions()[0];
    let path = fold_path(p0, [p0[0] * 0.5, p0[1] * 0.5, p0[2] + 0.003], 0.08, 0.015);
    run_paths(&mut solver, &mut st, [Some(&path), None], 0.2);
    st.bit_hash()
}

#[test]
fn state_hash_matches_golden_and_repeats() {
    let a = run(None);
    let b = run(None);
    assert_eq!(a, b, "two runs differ");
    assert_eq!(
        a, GOLDEN,
        "state hash {a:#018x} differs from the golden value"
    );
}

#[test]
fn blocked_state_hash_matches_golden_and_repeats() {
    let a = run(Some(100));
    let b = run(Some(100));
    assert_eq!(a, b, "two runs differ");
    assert_eq!(
        a, GOLDEN_BLOCKS,
        "state hash {a:#018x} differs from the golden value"
    );
}

/// The same blocked run on pools of 1, 2 and 3 threads (steps called from inside the
/// pool, where the parallel sweeps join on the calling thread).
#[cfg(feature = "parallel")]
#[test]
fn blocked_state_hash_is_the_same_on_any_thread_count() {
    for threads in 1..=3 {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool");
        let h = pool.install(|| run(Some(100)));
        assert_eq!(h, GOLDEN_BLOCKS, "{threads} threads: state hash {h:#018x}");
    }
}
