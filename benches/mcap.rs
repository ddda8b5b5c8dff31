//! MCAP vs XML on the same 600-frame, 400-particle recordings: file size, write and
//! read throughput (streaming and indexed), range reads, and `extract-dgli` from both.
//!
//! `cargo bench --bench mcap`. After the criterion groups it prints a same-run summary
//! (`mcap/summary: ...`): sizes and best-of-7 read and extract times of both formats.

use std::hint::black_box;
use std::io::Cursor;
use std::path::{Path, PathBuf};

use clothtool::features::{ExtractOptions, extract_dgli};
use criterion::{Criterion, Throughput, criterion_group};
use dataset::{McapIndexedReader, McapReader, McapWriter, ReadOptions, Recording};

mod common;

use common::best_of;

const FRAMES: u32 = 600;

fn write_mcap(path: &Path, rec: &Recording) -> u64 {
    let mut w = McapWriter::create(path, &rec.header).expect("create");
    for f in &rec.frames {
        w.write_frame(f).expect("frame");
    }
    w.finish().expect("finish").bytes
}

/// The bench recordings, written as XML and MCAP: the 600-frame wavy napkin of
/// `benches/common` and the 78-frame procedural corner fold of `clothtool demo`.
fn inputs() -> Vec<(&'static str, Recording, PathBuf, PathBuf)> {
    let dir = common::data_dir();
    let wavy = common::wavy_recording(FRAMES, 20);
    let fold =
        clothtool::procedural::corner_fold(&clothtool::procedural::CornerFoldParams::default());
    [("wavy", wavy), ("corner_fold", fold)]
        .into_iter()
        .map(|(name, rec)| {
            let xml = dir.join(format!("mcap_{name}.xml"));
            let mcap = dir.join(format!("mcap_{name}.mcap"));
            common::write_xml(&xml, &rec);
            write_mcap(&mcap, &rec);
            (name, rec, xml, mcap)
        })
        .collect()
}

fn open_count(path: &Path) -> usize {
    dataset::open(path, &ReadOptions::default())
        .expect("open")
        .map(|f| f.expect("frame").positions.len())
        .sum()
}

fn extract(path: &Path) -> usize {
    let (table, failures) = extract_dgli(&[path.to_path_buf()], &ExtractOptions::default(), || {});
    assert!(
        failures.is_empty(),
        "extract-dgli failed on {}",
        path.display()
    );
    table.rows()
}

fn benches(c: &mut Criterion) {
    let inputs = inputs();
    let (_, rec, xml, mcap) = &inputs[0];
    let mcap_bytes = std::fs::read(mcap).expect("read mcap");
    let mut g = c.benchmark_group("mcap");
    g.throughput(Throughput::Elements(u64::from(FRAMES)));
    g.bench_function("write_600x400_frames", |b| {
        b.iter(|| {
            let mut w = McapWriter::in_memory(&rec.header).expect("w");
            for f in &rec.frames {
                w.write_frame(f).expect("frame");
            }
            black_box(w.finish_into_inner().expect("finish").0)
        })
    });
    g.bench_function("read_stream_600x400_frames", |b| {
        b.iter(|| {
            let r = McapReader::new(
                Cursor::new(&mcap_bytes[..]),
                "b".into(),
                ReadOptions::default(),
            )
            .expect("header");
            black_box(r.map(|f| f.expect("frame").positions.len()).sum::<usize>())
        })
    });
    g.bench_function("read_indexed_600x400_frames", |b| {
        b.iter(|| {
            let r = McapIndexedReader::open(mcap, ReadOptions::default()).expect("open");
            black_box(r.map(|f| f.expect("frame").positions.len()).sum::<usize>())
        })
    });
    g.bench_function("open_mcap_600x400_frames", |b| {
        b.iter(|| black_box(open_count(mcap)))
    });
    g.bench_function("open_xml_600x400_frames", |b| {
        b.iter(|| black_box(open_count(xml)))
    });
    g.bench_function("extract_dgli_mcap_600x400_frames", |b| {
        b.iter(|| black_box(extract(mcap)))
    });
    g.bench_function("extract_dgli_xml_600x400_frames", |b| {
        b.iter(|| black_box(extract(xml)))
    });
    g.throughput(Throughput::Elements(64));
    let indexed = McapIndexedReader::open(mcap, ReadOptions::default()).expect("open");
    g.bench_function("read_range_64_of_600", |b| {
        b.iter(|| black_box(indexed.read_range(300..364).expect("range").len()))
    });
    g.finish();
}

/// Same-run figures for both recordings: sizes, `dataset::open` + full iteration and
/// `extract_dgli` from XML and from MCAP.
fn summary() {
    for (name, rec, xml, mcap) in inputs() {
        let (xs, ms) = (
            std::fs::metadata(&xml).expect("xml").len(),
            std::fs::metadata(&mcap).expect("mcap").len(),
        );
        let read_xml = best_of(7, || {
            black_box(open_count(&xml));
        });
        let read_mcap = best_of(7, || {
            black_box(open_count(&mcap));
        });
        let ex_xml = best_of(7, || {
            black_box(extract(&xml));
        });
        let ex_mcap = best_of(7, || {
            black_box(extract(&mcap));
        });
        let fps = |s: f64| rec.frames.len() as f64 / s;
        println!(
            "mcap/summary {name} ({} frames): XML {xs} B, MCAP {ms} B ({:.1}x smaller); open+iterate XML {:.0} frames/s, MCAP {:.0} frames/s ({:.1}x); extract_dgli XML {:.0} frames/s, MCAP {:.0} frames/s ({:.1}x)",
            rec.frames.len(),
            xs as f64 / ms as f64,
            fps(read_xml),
            fps(read_mcap),
            read_xml / read_mcap,
            fps(ex_xml),
            fps(ex_mcap),
            ex_xml / ex_mcap,
        );
    }
}

criterion_group!(mcap, benches);

fn main() {
    mcap();
    summary();
    criterion::Criterion::default()
        .configure_from_args()
        .final_summary();
}
