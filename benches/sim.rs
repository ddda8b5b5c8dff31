//! Frames/s and real-time factor of the cloth-sim `drop` scene (the napkin held flat
//! 0.3 m over a floor plane, released at t = 0, 600-frame episodes at 60 Hz), for the
//! napkin (20 x 20) and a 64 x 64 cloth, at 4 x 1 and 10 x 10 substeps x iterations,
//! self-collision on and off, on 1 thread and on all threads. clothtool enables the
//! `cloth-sim/parallel` feature: the napkin is one constraint block and runs serially at
//! any thread count, larger cloths sweep their blocks in parallel. Then the same scene in
//! MuJoCo flex (`benches/python/mujoco_drop.py`) in the same run, with both MuJoCo
//! self-collision settings, and the ratio.
//!
//! One criterion iteration is one frame, so its `elem/s` is frames/s; the real-time
//! factor is that divided by 60, printed per scene after the criterion runs.
//!
//! `cargo bench --bench sim`. The MuJoCo comparison runs when `CLOTHTOOL_BENCH_PYTHON`
//! (default `python3`) can `import mujoco`; it is skipped with a message otherwise
//! (`python3 -m venv /tmp/venv-mj && /tmp/venv-mj/bin/pip install mujoco`, then
//! `CLOTHTOOL_BENCH_PYTHON=/tmp/venv-mj/bin/python`).
//!
//! Targets (issue 4): the napkin at 4 x 1 with self-collision and table friction at least
//! 150x real time on one core, and at least 50x MuJoCo flex on the same scene.

#![allow(missing_docs)] // criterion macros generate undocumented items

use std::hint::black_box;
use std::time::{Duration, Instant};

use cloth_sim::{ClothMesh, Drive, GridSpec, Scene, Solver};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group};

/// Frames per episode (10 s at 60 Hz), as in the MuJoCo script.
const EPISODE: u64 = 600;
const FPS: f64 = 60.0;

/// The drop scene with an `n x n` cloth at the napkin's spacing and density.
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
    // Every frame solved, as MuJoCo does: the whole-cloth sleep (on by default) would
    // skip most of the episode's resting seconds. `real_time_factors` also reports the
    // napkin with it on.
    s.params.freeze = false;
    s
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

/// Thread counts to measure: 1 and all, or just 1 on a one-core machine.
fn thread_counts() -> Vec<usize> {
    let all = std::thread::available_parallelism().map_or(1, |n| n.get());
    if all > 1 { vec![1, all] } else { vec![1] }
}

fn id(n: u32, ss: u32, it: u32, sc: bool, threads: usize) -> String {
    let sc = if sc { "on" } else { "off" };
    format!("{n}x{n}/{ss}x{it}/self_{sc}/t{threads}")
}

/// A drop episode in progress: criterion's iterations continue it frame by frame and a
/// new episode starts (untimed) after frame 600, so the measured mean is that of whole
/// episodes (fall, landing and rest), not of their first frames.
struct Episode<'a> {
    scene: &'a Scene,
    solver: Solver,
    state: cloth_sim::ClothState,
    frame: u64,
}

impl<'a> Episode<'a> {
    fn new(scene: &'a Scene) -> Self {
        Self {
            scene,
            solver: Solver::new(scene).expect("valid scene"),
            state: scene.initial_state(),
            frame: 0,
        }
    }

    /// Runs `frames` frames; returns the time spent stepping.
    fn run(&mut self, frames: u64) -> Duration {
        let drive = Drive::idle();
        let mut total = Duration::ZERO;
        let mut done = 0;
        while done < frames {
            if self.frame == EPISODE {
                *self = Self::new(self.scene);
            }
            let n = (frames - done).min(EPISODE - self.frame);
            let t0 = Instant::now();
            for _ in 0..n {
                black_box(self.solver.step(&mut self.state, &drive));
            }
            total += t0.elapsed();
            done += n;
            self.frame += n;
        }
        total
    }
}

/// Time of `iters` frames in fresh 600-frame episodes.
fn run_frames(s: &Scene, iters: u64) -> Duration {
    Episode::new(s).run(iters)
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("drop");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3));
    g.throughput(Throughput::Elements(1)); // one frame per iteration
    for n in [20u32, 64] {
        for (ss, it) in [(4u32, 1u32), (10, 10)] {
            for sc in [true, false] {
                for threads in thread_counts() {
                    let s = scene(n, ss, it, sc);
                    let p = pool(threads);
                    let mut episode = Episode::new(&s);
                    g.bench_function(
                        BenchmarkId::from_parameter(id(n, ss, it, sc, threads)),
                        |b| b.iter_custom(|iters| p.install(|| episode.run(iters))),
                    );
                }
            }
        }
    }
    g.finish();
}

/// Best-of-`reps` frames/s of whole 600-frame episodes.
fn episode_fps(s: &Scene, threads: usize, reps: usize) -> f64 {
    let p = pool(threads);
    let best = (0..reps)
        .map(|_| p.install(|| run_frames(s, EPISODE)).as_secs_f64())
        .fold(f64::INFINITY, f64::min);
    EPISODE as f64 / best
}

/// Real-time factors of the headline rows, from whole episodes (best of 5), plus a
/// 128 x 128 cloth at 4 x 1 with self-collision (not in the criterion group: too slow
/// at 10 x 10).
fn real_time_factors() {
    let rows = [
        (20, true, 1),
        (20, false, 1),
        (64, true, 1),
        (64, false, 1),
        (128, true, 1),
    ];
    for (n, sc, threads) in rows.into_iter().chain(
        thread_counts()
            .into_iter()
            .skip(1)
            .flat_map(|t| [(64, true, t), (64, false, t), (128, true, t)]),
    ) {
        let fps = episode_fps(&scene(n, 4, 1, sc), threads, 5);
        println!(
            "sim/real_time: drop {} {fps:.0} frames/s = {:.1}x real time",
            id(n, 4, 1, sc, threads),
            fps / FPS
        );
    }
    let mut frozen = scene(20, 4, 1, true);
    frozen.params.freeze = true;
    let fps = episode_fps(&frozen, 1, 5);
    println!(
        "sim/real_time: drop {} with whole-cloth sleep (the default) {fps:.0} frames/s = \
         {:.1}x real time",
        id(20, 4, 1, true, 1),
        fps / FPS
    );
}

/// What untangling (issue 10, `contact.untangle`) costs the headline row: the same
/// scene with it on and off, measured alternately in this run so machine load hits both
/// alike.
fn untangle_cost() {
    let off = scene(20, 4, 1, true);
    let mut on = off.clone();
    on.params.contact.untangle = true;
    let (mut best_on, mut best_off) = (0.0f64, 0.0f64);
    for _ in 0..3 {
        best_on = best_on.max(episode_fps(&on, 1, 3));
        best_off = best_off.max(episode_fps(&off, 1, 3));
    }
    println!(
        "sim/untangle_cost: drop {} untangle on {best_on:.0} frames/s ({:.1}x real time), \
         off {best_off:.0} frames/s ({:.1}x): on/off = {:.3}",
        id(20, 4, 1, true, 1),
        best_on / FPS,
        best_off / FPS,
        best_on / best_off
    );
}

/// Frames/s of the MuJoCo flex drop, or why it could not run.
fn mujoco_fps(python: &str, selfcollide: bool) -> Result<f64, String> {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/python/mujoco_drop.py");
    let mut cmd = std::process::Command::new(python);
    cmd.args([script, "--frames", &EPISODE.to_string()]);
    if selfcollide {
        cmd.arg("--selfcollide");
    }
    let out = cmd
        .output()
        .map_err(|e| format!("cannot run {python}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{python} failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let text = String::from_utf8_lossy(&out.stdout);
    let v: serde_json::Value =
        serde_json::from_str(text.trim()).map_err(|e| format!("bad JSON from script: {e}"))?;
    v["frames_per_s"]
        .as_f64()
        .ok_or_else(|| "no frames_per_s in the script output".into())
}

/// Same-run ratio against MuJoCo flex: the napkin drop at 4 x 1 with self-collision
/// (cloth-sim, one thread) against MuJoCo with flex self-collision off and on.
fn mujoco_comparison() {
    let python = std::env::var("CLOTHTOOL_BENCH_PYTHON").unwrap_or_else(|_| "python3".into());
    let probe = std::process::Command::new(&python)
        .args(["-c", "import mujoco"])
        .output();
    match probe {
        Ok(o) if o.status.success() => {}
        Ok(_) => {
            eprintln!(
                "sim/mujoco_comparison skipped: {python} cannot import mujoco \
                 (set CLOTHTOOL_BENCH_PYTHON to a Python with `pip install mujoco`)"
            );
            return;
        }
        Err(e) => {
            eprintln!("sim/mujoco_comparison skipped: cannot run {python}: {e}");
            return;
        }
    }
    // Measured again right next to MuJoCo, so both see the same machine load.
    let ours = episode_fps(&scene(20, 4, 1, true), 1, 5);
    for selfcollide in [false, true] {
        let setting = if selfcollide { "bvh" } else { "none" };
        match mujoco_fps(&python, selfcollide) {
            Ok(mj) => println!(
                "sim/mujoco_comparison: cloth-sim napkin drop 4x1 self-collision on, 1 thread: \
                 {ours:.0} frames/s ({:.1}x real time); MuJoCo flex selfcollide={setting}: \
                 {mj:.1} frames/s ({:.2}x real time) -> cloth-sim is {:.1}x faster",
                ours / FPS,
                mj / FPS,
                ours / mj
            ),
            Err(e) => eprintln!("sim/mujoco_comparison (selfcollide={setting}) skipped: {e}"),
        }
    }
}

criterion_group!(sim, bench);

fn main() {
    sim();
    untangle_cost();
    real_time_factors();
    mujoco_comparison();
    Criterion::default().configure_from_args().final_summary();
}
