//! dGLI kernel throughput in frames/s: scalar reference vs vectorised kernel, forward
//! difference vs analytic, on one core and on all cores.
//!
//! Self-contained (inputs generated here, no shared setup) so it can move to the root
//! `benches/dgli.rs`. Run: `cargo bench -p dgli --bench kernel`.

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use dgli::{BatchOptions, Border, Kernel, Method, coords_batch_f32};
use std::hint::black_box;

const N: usize = 20;
/// One recording of the issue-3 end-to-end case: 600 frames (2.9 MB of f32, fits L3).
const FRAMES: usize = 600;

/// A tiny LCG (fixed seed): uniform in [0, 1).
struct Lcg(u64);

impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// FRAMES frames of a 0.5 m 20 x 20 cloth with corner 0 folded over the line x + y = c
/// (c varying per frame, flap lifted 4 mm) and 1 mm noise, as flat f32 (frames x N² x 3).
fn frames() -> Vec<f32> {
    let mut rng = Lcg(0x5eed);
    let h = 0.5 / (N - 1) as f64;
    let mut out = Vec::with_capacity(FRAMES * N * N * 3);
    for _ in 0..FRAMES {
        let fold = 0.1 + 0.1 * rng.next();
        for p in 0..N * N {
            let (x, y) = ((p % N) as f64 * h, (p / N) as f64 * h);
            let (x, y, z) = if x + y < fold {
                // Reflect across x + y = fold.
                let d = fold - x - y;
                (x + d, y + d, 0.004)
            } else {
                (x, y, 0.0)
            };
            let noise = |rng: &mut Lcg| (rng.next() - 0.5) * 2e-3;
            out.extend(
                [
                    x + noise(&mut rng),
                    y + noise(&mut rng),
                    z + noise(&mut rng),
                ]
                .map(|v| v as f32),
            );
        }
    }
    out
}

fn kernel(c: &mut Criterion) {
    let positions = frames();
    let segments = Border::grid(N, N)
        .expect("20 x 20 grid")
        .segments(1)
        .expect("offset 1");
    let one_core = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("pool");
    let methods = [("fd", Method::FD), ("analytic", Method::Analytic)];

    let mut group = c.benchmark_group("dgli_kernel_one_core");
    group.throughput(Throughput::Elements(FRAMES as u64));
    for (kernel_name, kernel) in [("scalar", Kernel::Scalar), ("simd", Kernel::Simd)] {
        for (method_name, method) in methods {
            let options = BatchOptions {
                dgli: method.into(),
                kernel,
            };
            let id = BenchmarkId::new(format!("{kernel_name}_{method_name}"), FRAMES);
            group.bench_with_input(id, &positions, |b, positions| {
                one_core.install(|| {
                    b.iter(|| coords_batch_f32(black_box(positions), N * N, &segments, options))
                })
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("dgli_batch_all_cores");
    group.throughput(Throughput::Elements(FRAMES as u64));
    for (method_name, method) in methods {
        let id = BenchmarkId::new(format!("simd_{method_name}"), FRAMES);
        group.bench_with_input(id, &positions, |b, positions| {
            b.iter(|| coords_batch_f32(black_box(positions), N * N, &segments, method))
        });
    }
    group.finish();
}

criterion_group!(benches, kernel);
criterion_main!(benches);
