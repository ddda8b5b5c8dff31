//! `clothtool generate`'s cost per demonstration (issue 12), against a same-run baseline:
//! the same number of solver steps of the napkin lying flat and untouched on the table
//! (`Scene::napkin`, no hands), so the ratio says what closed-loop planning, recording and
//! above all the layered cloth's self-contacts add. Two demonstrations: the one-corner
//! fold (`01_1PC...`'s first manipulation on its own graph) and the half fold then
//! quarter fold (FL -PP_cc-> FO_H -PP_cm-> FO_H2), both with seed 0.
//!
//! `cargo bench --bench generate`. The whole-protocol figure (123 + 81 demonstrations on
//! 2 cores) is `time clothtool generate ...` in docs/PERFORMANCE.md.

#![allow(missing_docs)] // criterion macros generate undocumented items

use std::hint::black_box;
use std::time::Duration;

use cloth_sim::{Drive, Solver};
use clothtool::episode::builtin_scene;
use clothtool::generate::{self, DemoSpec, GenerateOptions};
use criterion::{Criterion, criterion_group};
use dataset::Registry;

fn spec(registry: &Registry, codes: &str, opts: &GenerateOptions) -> DemoSpec {
    generate::plan(registry, opts)
        .expect("plan")
        .into_iter()
        .find(|s| s.codes.join("_") == codes && s.repetition == 1)
        .expect("a sequence with these codes")
}

fn bench(c: &mut Criterion) {
    let registry = Registry::builtin().expect("registry");
    let opts = GenerateOptions::default();
    let napkin = builtin_scene("napkin").expect("napkin");
    let mut g = c.benchmark_group("generate");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for codes in ["2PC_2PCM", "1PC_1PC_1PC_1PC"] {
        let s = spec(&registry, codes, &opts);
        let (rec, report) = generate::demonstrate(&napkin, &s, &registry, &opts).expect("runs");
        let steps = (report.duration_s * 60.0).round() as u64;
        println!(
            "{codes}: {:.1} s simulated, {steps} steps, {} frames, reached {}",
            report.duration_s,
            rec.frames.len(),
            report.reached()
        );
        g.bench_function(format!("demonstration {codes}"), |b| {
            b.iter(|| {
                black_box(generate::demonstrate(&napkin, &s, &registry, &opts).expect("runs"))
            })
        });
        g.bench_function(
            format!("baseline: {steps} steps of the napkin at rest ({codes})"),
            |b| {
                b.iter(|| {
                    let mut solver = Solver::new(&napkin.scene).expect("solver");
                    let mut state = napkin.scene.initial_state();
                    for _ in 0..steps {
                        solver.step(&mut state, &Drive::idle());
                    }
                    black_box(state.positions()[0])
                })
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    benches();
    Criterion::default().configure_from_args().final_summary();
}
