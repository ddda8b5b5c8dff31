//! XML read and write throughput of a 600-frame, 400-particle recording, and the same
//! file read by Python's `xml.etree.ElementTree` positional loader in the same run.
//!
//! `cargo bench --bench xml` (the Python comparison runs when `python3` is on PATH;
//! set `CLOTHTOOL_BENCH_PYTHON` to choose the interpreter).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group};
use dataset::{Frame, ReadOptions, XmlReader, XmlWriter};

mod common;

use common::best_of;

const FRAMES: u32 = 600;

fn read_all(bytes: &[u8]) -> u64 {
    let mut r = XmlReader::new(bytes, "bench".into(), ReadOptions::default()).expect("header");
    let mut f = Frame::default();
    let mut sum = 0u64;
    while r.read_frame_into(&mut f).expect("frame") {
        sum += f.positions.len() as u64;
    }
    sum
}

fn benches(c: &mut Criterion) {
    let rec = common::wavy_recording(FRAMES, 20);
    let path = common::data_dir().join("xml_600x400.xml");
    let size = common::write_xml(&path, &rec);
    let bytes = std::fs::read(&path).expect("read bench file");

    let mut g = c.benchmark_group("xml");
    g.throughput(Throughput::Bytes(size));
    g.bench_function("read_600x400_bytes", |b| {
        b.iter(|| black_box(read_all(&bytes)))
    });
    g.bench_function("read_600x400_file", |b| {
        b.iter(|| {
            let r = XmlReader::open(&path, ReadOptions::default()).expect("open");
            black_box(r.count())
        })
    });
    g.bench_function("write_600x400", |b| {
        b.iter(|| {
            let mut w = XmlWriter::new(Vec::with_capacity(size as usize), &rec.header).expect("w");
            for f in &rec.frames {
                w.write_frame(f).expect("frame");
            }
            black_box(w.finish_into_inner().expect("finish").0)
        })
    });
    g.throughput(Throughput::Elements(u64::from(FRAMES)));
    g.bench_function("read_600x400_frames", |b| {
        b.iter(|| black_box(read_all(&bytes)))
    });
    g.finish();
}

/// Same-run ratio against ElementTree: both read the same file from disk, single thread.
fn etree_comparison() {
    let path = common::data_dir().join("xml_600x400.xml");
    if !path.exists() {
        return;
    }
    let python = std::env::var("CLOTHTOOL_BENCH_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/python/etree_read.py");
    let rust = best_of(7, || {
        // The public entry point, as a user opens a file (64 KiB buffer).
        let r = XmlReader::open(&path, ReadOptions::default()).expect("header");
        black_box(r.map(|f| f.expect("frame").positions.len()).sum::<usize>());
    });
    let out = std::process::Command::new(&python)
        .args([script, path.to_str().expect("utf-8 path"), "--repeat", "3"])
        .output();
    let size = std::fs::metadata(&path).expect("size").len() as f64;
    match out {
        Ok(o) if o.status.success() => {
            let text = String::from_utf8_lossy(&o.stdout);
            let v: serde_json::Value = serde_json::from_str(text.trim()).expect("etree json");
            let py = v["best_s"].as_f64().expect("best_s");
            println!(
                "xml/etree_comparison: clothtool {:.4} s ({:.0} MB/s, {:.0} frames/s), \
                 ElementTree positional {:.4} s ({:.1} MB/s) -> clothtool is {:.1}x faster",
                rust,
                size / rust / 1e6,
                f64::from(FRAMES) / rust,
                py,
                size / py / 1e6,
                py / rust
            );
        }
        Ok(o) => eprintln!(
            "xml/etree_comparison skipped: {python} failed: {}",
            String::from_utf8_lossy(&o.stderr)
        ),
        Err(e) => eprintln!("xml/etree_comparison skipped: cannot run {python}: {e}"),
    }
}

criterion_group!(xml, benches);

fn main() {
    xml();
    etree_comparison();
    Criterion::default().configure_from_args().final_summary();
}
