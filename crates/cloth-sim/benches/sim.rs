#![allow(missing_docs)] // criterion macros generate undocumented items
//! Frames/s of the drop scene (cloth held flat 0.3 m over the floor, released at t = 0,
//! 600-frame episodes at 60 Hz), for the napkin (20 x 20) and a 64 x 64 cloth, at 4 x 1
//! and 10 x 10 substeps x iterations, self-collision on and off, on 1 thread and on all
//! threads (the thread count only matters with `--features parallel`).
//!
//! One iteration is one frame, so criterion's `elem/s` is frames/s; the real-time factor
//! is that divided by 60.
//!
//! `cargo bench -p cloth-sim --bench sim [--features parallel]`

use std::time::{Duration, Instant};

use cloth_sim::{ClothMesh, Drive, GridSpec, Scene, Solver};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};

const EPISODE: u64 = 600;

fn scene(n: u32, substeps: u32, iterations: u32, self_collision: bool) -> Scene {
    let mut s = Scene::drop();
    if n != 20 {
        s.mesh = ClothMesh::grid(GridSpec {
            rows: n,
            cols: n,
            width_m: 0.5 * n as f32 / 20.0,
            height_m: 0.5 * n as f32 / 20.0,
            mass_per_area_kg_m2: 0.4,
        })
        .expect("valid grid");
    }
    s.params.substeps = substeps;
    s.params.iterations = iterations;
    s.params.contact.self_collision = self_collision;
    s
}

fn bench(c: &mut Criterion) {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut g = c.benchmark_group("drop");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(1));
    for n in [20u32, 64] {
        for (ss, it) in [(4u32, 1u32), (10, 10)] {
            for sc in [true, false] {
                let counts: &[usize] = if all > 1 { &[1, all] } else { &[1] };
                for &threads in counts {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .expect("pool");
                    let s = scene(n, ss, it, sc);
                    let id = format!(
                        "{n}x{n}/{ss}x{it}/self_{}/t{threads}",
                        if sc { "on" } else { "off" }
                    );
                    g.bench_function(BenchmarkId::from_parameter(id), |b| {
                        b.iter_custom(|iters| {
                            pool.install(|| {
                                let mut solver = Solver::new(&s).expect("valid scene");
                                let mut state = s.initial_state();
                                let drive = Drive::idle();
                                let mut total = Duration::ZERO;
                                let mut done = 0;
                                while done < iters {
                                    let frames = (iters - done).min(EPISODE);
                                    let t0 = Instant::now();
                                    for _ in 0..frames {
                                        std::hint::black_box(solver.step(&mut state, &drive));
                                    }
                                    total += t0.elapsed();
                                    done += frames;
                                    state = s.initial_state();
                                    solver = Solver::new(&s).expect("valid scene");
                                }
                                total
                            })
                        })
                    });
                }
            }
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
