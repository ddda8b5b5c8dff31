//! dGLI throughput: the batch kernel in frames/s (scalar vs SIMD, forward difference vs
//! analytic, one core and all cores), and `extract_dgli` end to end in MB/s and frames/s on
//! a folder of ten 600-frame 20 x 20 recordings, with the two Python pipelines of
//! `benches/python/` timed on the same folder in the same run.
//!
//! `cargo bench --bench dgli`. The Python comparison needs numpy and lxml for the
//! interpreter in `CLOTHTOOL_BENCH_PYTHON` (default `python3`); without them it prints how
//! to install them and is skipped. `CLOTHTOOL_BENCH_SKIP_PUBLIC=1` skips the public-style
//! pipeline, which takes minutes.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use clothtool::features::{ExtractOptions, extract_dgli};
use criterion::{BenchmarkId, Criterion, Throughput, criterion_group};
use dgli::{BatchOptions, Border, Kernel, Method, coords_batch_f32};

mod common;

use common::best_of;

const N: usize = 20;
/// Frames per kernel batch: one recording of the end-to-end case (2.9 MB of f32, fits L3).
const FRAMES: usize = 600;
/// Recordings in the end-to-end folder.
const FILES: u32 = 10;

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

/// The dgli crate's kernel-bench input: FRAMES frames of a 0.5 m 20 x 20 cloth with corner
/// 0 folded over x + y = c (c varying per frame, flap lifted 4 mm) and 1 mm noise, as flat
/// f32 (frames x N² x 3).
fn kernel_frames() -> Vec<f32> {
    let mut rng = Lcg(0x5eed);
    let h = 0.5 / (N - 1) as f64;
    let mut out = Vec::with_capacity(FRAMES * N * N * 3);
    for _ in 0..FRAMES {
        let fold = 0.1 + 0.1 * rng.next();
        for p in 0..N * N {
            let (x, y) = ((p % N) as f64 * h, (p / N) as f64 * h);
            let (x, y, z) = if x + y < fold {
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
    let positions = kernel_frames();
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

/// The end-to-end folder: ten 600-frame 20 x 20 wavy recordings (phase-shifted copies are
/// not needed: every file is parsed and computed in full). Returns the files and bytes.
fn folder() -> (PathBuf, Vec<PathBuf>, u64) {
    let dir = common::data_dir().join("dgli10");
    std::fs::create_dir_all(&dir).expect("create dgli10");
    let rec = common::wavy_recording(FRAMES as u32, N as u32);
    let mut bytes = 0;
    let files = (0..FILES)
        .map(|i| {
            let path = dir.join(format!("rec{i:02}.xml"));
            bytes += common::write_xml(&path, &rec);
            path
        })
        .collect();
    (dir, files, bytes)
}

fn end_to_end(c: &mut Criterion) {
    let (_, files, bytes) = folder();
    let frames = u64::from(FILES) * FRAMES as u64;
    let mut group = c.benchmark_group("extract_dgli_ten_files");
    group.sample_size(10);
    for (name, threads) in [("all_cores", None), ("one_core", Some(1))] {
        let opts = ExtractOptions {
            threads,
            ..ExtractOptions::default()
        };
        let run = |b: &mut criterion::Bencher| {
            b.iter(|| {
                let (table, failures) = extract_dgli(black_box(&files), &opts, || {});
                assert!(failures.is_empty());
                black_box(table.rows())
            })
        };
        group.throughput(Throughput::Bytes(bytes));
        group.bench_function(format!("{name}_bytes"), run);
        group.throughput(Throughput::Elements(frames));
        group.bench_function(format!("{name}_frames"), run);
    }
    group.finish();
}

/// Runs one Python pipeline on the folder; its best wall time in seconds.
fn python(python: &str, script: &str, dir: &Path, repeat: u32) -> Result<(f64, u64), String> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/python/").to_owned() + script;
    let out = std::process::Command::new(python)
        .arg(&path)
        .arg(dir)
        .args(["--repeat", &repeat.to_string()])
        .output()
        .map_err(|e| format!("cannot run {python}: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "{python} {script} failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .map_err(|e| format!("{script} printed no JSON: {e}"))?;
    let best = v["best_s"].as_f64().ok_or("no best_s")?;
    let frames = v["frames"].as_u64().ok_or("no frames")?;
    Ok((best, frames))
}

/// Same-run ratios against the Python pipelines, on the same files.
fn python_comparison() {
    let (dir, files, bytes) = folder();
    let frames = f64::from(FILES) * FRAMES as f64;
    let interpreter =
        std::env::var("CLOTHTOOL_BENCH_PYTHON").unwrap_or_else(|_| "python3".to_owned());
    let probe = std::process::Command::new(&interpreter)
        .args(["-c", "import numpy, lxml"])
        .output();
    if !probe.is_ok_and(|o| o.status.success()) {
        eprintln!(
            "dgli/python_comparison skipped: {interpreter} lacks numpy or lxml. Install them, e.g.\n  \
             python3 -m venv /tmp/venv-bench && /tmp/venv-bench/bin/pip install numpy lxml\n  \
             CLOTHTOOL_BENCH_PYTHON=/tmp/venv-bench/bin/python cargo bench --bench dgli"
        );
        return;
    }
    let rust = |threads| {
        let opts = ExtractOptions {
            threads,
            ..ExtractOptions::default()
        };
        best_of(5, || {
            let (table, failures) = extract_dgli(&files, &opts, || {});
            assert!(failures.is_empty());
            black_box(table.rows());
        })
    };
    let (all, one) = (rust(None), rust(Some(1)));
    let rate = |s: f64| {
        format!(
            "{:.0} frames/s, {:.1} MB/s",
            frames / s,
            bytes as f64 / s / 1e6
        )
    };
    println!(
        "dgli/extract_dgli ten files ({:.1} MB, {} frames): all cores {all:.4} s ({}), \
         one core {one:.4} s ({})",
        bytes as f64 / 1e6,
        frames,
        rate(all),
        rate(one)
    );
    let mut pipelines = vec![(
        "best_effort.py (lxml + vectorised numpy)",
        "best_effort.py",
        3,
    )];
    if std::env::var_os("CLOTHTOOL_BENCH_SKIP_PUBLIC").is_none() {
        pipelines.push((
            "public_pipeline.py (ElementTree + per-pair numpy)",
            "public_pipeline.py",
            1,
        ));
    }
    for (name, script, repeat) in pipelines {
        match python(&interpreter, script, &dir, repeat) {
            Ok((py, n)) => {
                assert_eq!(n as f64, frames, "{script} saw every frame");
                println!(
                    "dgli/python_comparison: {name} {py:.3} s ({}) -> extract_dgli is {:.1}x \
                     faster on all cores, {:.1}x on one core",
                    rate(py),
                    py / all,
                    py / one
                );
            }
            Err(e) => eprintln!("dgli/python_comparison {script} skipped: {e}"),
        }
    }
}

criterion_group!(dgli_benches, kernel, end_to_end);

fn main() {
    dgli_benches();
    python_comparison();
    Criterion::default().configure_from_args().final_summary();
}
