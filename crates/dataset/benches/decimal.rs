//! The XML reader's decimal parser against the `fast-float2` crate (issue 11: "keep the
//! hand-written decimal parser only if a bench shows it beats the crate").
//!
//! Both parse the same 1.2 million coordinates, as the writers and the published dataset
//! spell them (the shortest text that reads back as the same f32: `-0.2236842`,
//! `0.0032729574`, `0.25`, `0`), each from the start of a value inside a buffer with a
//! quote after it, as the reader sees them; both must give the same bits. Criterion
//! times each, then the two alternate 7 times and the best of each gives their ratio.
//!
//! `cargo bench -p dataset --bench decimal`

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, Throughput, criterion_group};

/// 1.2 million values: 600 frames of a 400-particle cloth (x, y, z), plus a few
/// whole and half values as the grasp points and flat cloth have.
fn coordinates() -> (Vec<u8>, Vec<usize>) {
    let mut state: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        ((state >> 40) as f32) / ((1u64 << 24) as f32)
    };
    let mut text = Vec::new();
    let mut starts = Vec::new();
    for i in 0..1_200_000usize {
        let v: f32 = match i % 50 {
            0 => 0.0,
            1 => 0.25,
            2 => -0.25,
            // z: millimetres above the table
            k if k % 3 == 2 => next() * 0.05,
            _ => next() * 0.6 - 0.3,
        };
        starts.push(text.len());
        text.extend_from_slice(format!("{v}").as_bytes());
        text.push(b'"');
    }
    (text, starts)
}

fn in_tree(text: &[u8], starts: &[usize]) -> f64 {
    let mut s = 0f64;
    for &i in starts {
        let (v, _) = dataset::bench_parse_decimal_f32(&text[i..]).expect("in-tree parse");
        s += f64::from(v);
    }
    s
}

fn crate_parser(text: &[u8], starts: &[usize]) -> f64 {
    let mut s = 0f64;
    for &i in starts {
        let (v, _): (f32, usize) = fast_float2::parse_partial(&text[i..]).expect("fast-float2");
        s += f64::from(v);
    }
    s
}

fn same_bits(text: &[u8], starts: &[usize]) {
    for &i in starts {
        let a = dataset::bench_parse_decimal_f32(&text[i..]).expect("in-tree parse");
        let b: (f32, usize) = fast_float2::parse_partial(&text[i..]).expect("fast-float2");
        assert_eq!(
            (a.0.to_bits(), a.1),
            (b.0.to_bits(), b.1),
            "value at byte {i}"
        );
    }
}

fn seconds(f: impl FnOnce()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_secs_f64()
}

fn benches(c: &mut Criterion) {
    let (text, starts) = coordinates();
    same_bits(&text, &starts);
    let mut g = c.benchmark_group("decimal");
    g.throughput(Throughput::Elements(starts.len() as u64));
    g.bench_function("in_tree_1_2M_coordinates", |b| {
        b.iter(|| black_box(in_tree(&text, &starts)))
    });
    g.bench_function("fast_float2_1_2M_coordinates", |b| {
        b.iter(|| black_box(crate_parser(&text, &starts)))
    });
    g.finish();
}

fn comparison() {
    let (text, starts) = coordinates();
    let mut ours = f64::INFINITY;
    let mut theirs = f64::INFINITY;
    // Alternate the two so that a noisy moment hits both alike.
    for _ in 0..7 {
        ours = ours.min(seconds(|| {
            black_box(in_tree(&text, &starts));
        }));
        theirs = theirs.min(seconds(|| {
            black_box(crate_parser(&text, &starts));
        }));
    }
    println!(
        "decimal/comparison: {} coordinates, {:.1} MB: in-tree {:.2} ms ({:.1} ns each), \
         fast-float2 {:.2} ms ({:.1} ns each) -> in-tree is {:.2}x the crate's speed",
        starts.len(),
        text.len() as f64 / 1e6,
        ours * 1e3,
        ours * 1e9 / starts.len() as f64,
        theirs * 1e3,
        theirs * 1e9 / starts.len() as f64,
        theirs / ours
    );
}

criterion_group!(decimal, benches);

fn main() {
    decimal();
    comparison();
}
