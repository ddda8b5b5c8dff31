//! XML read and write throughput of a 600-frame, 400-particle recording, and the same
//! file read by Python's `xml.etree.ElementTree` positional loader in the same run.
//!
//! Also the positional layout of the public dataset (issue 11, "Speed on the published
//! dataset's layout"; issue 15): generated 600-frame files with element names the reader
//! never saw, attributes in varying order and the vertices' siblings present, read
//! without a profile, with the vertex-only profile (`layouts/close.toml`) and with a
//! profile mapping every field, on one and on two threads, beside an lxml + numpy
//! extract of the same files (`benches/python/lxml_positional.py`) in the same run.
//!
//! `cargo bench --bench xml` (the Python comparisons run when `python3` is on PATH;
//! set `CLOTHTOOL_BENCH_PYTHON` to choose the interpreter, e.g. a venv with lxml).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use dataset::{Frame, Layout, ReadOptions, XmlReader, XmlWriter};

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

/// A 600-frame file in the public positional layout with names the reader never saw;
/// `variant` changes the coordinates' attribute order per vertex and the numbers.
fn positional_file(variant: u32) -> Vec<u8> {
    use std::fmt::Write as _;
    let rec = common::wavy_recording(FRAMES, 20);
    let mut s = String::from(
        "<?xml version=\"1.0\" encoding=\"utf-8\"?>\n<Cz>\n<Q0 a=\"1\"/>\n<Q1/>\n<Fs>\n",
    );
    let pose = |s: &mut String, name: &str, p: [f32; 3]| {
        let _ = write!(
            s,
            "<{name}><Loc x=\"{}\" y=\"{}\" z=\"{}\"/><Ori x=\"0\" y=\"0\" z=\"0\" w=\"1\"/></{name}>",
            p[0], p[1], p[2]
        );
    };
    for f in &rec.frames {
        let _ = write!(s, "<Fr>\n<Tq val=\"{}\"/>\n", f.time_s());
        pose(&mut s, "HandA", f.controllers[0].position);
        pose(&mut s, "HandB", f.controllers[1].position);
        let _ = write!(
            s,
            "\n<TrA value=\"{}\"/><TrB value=\"{}\"/>\n<Held>",
            f.controllers[0].trigger, f.controllers[1].trigger
        );
        for (k, g) in f.grasp_points.iter().enumerate() {
            let held = if g.holder == dataset::Holder::None {
                "False"
            } else {
                "True"
            };
            let _ = write!(s, "<H id=\"{k}\" value=\"{held}\"/>");
        }
        s.push_str("</Held>\n<Pts>");
        for g in &f.grasp_points {
            pose(&mut s, "Pt", g.position);
        }
        s.push_str("</Pts>\n<Z1 k=\"a\"/><Z2/><Z3 k=\"b\"/><Z4/>\n<Cl><Mm><Vs>\n");
        for (i, p) in f.positions.iter().enumerate() {
            let p = [p[0] + variant as f32 * 1e-3, p[1], p[2]];
            let c = match (i as u32 + variant) % 3 {
                0 => format!("x=\"{}\" y=\"{}\" z=\"{}\"", p[0], p[1], p[2]),
                1 => format!("z=\"{}\" x=\"{}\" y=\"{}\"", p[2], p[0], p[1]),
                _ => format!("y=\"{}\" z=\"{}\" x=\"{}\"", p[1], p[2], p[0]),
            };
            let _ = writeln!(s, "<Vx><Pp {c}/><Nn x=\"0\" y=\"0\" z=\"1\"/></Vx>");
        }
        s.push_str("</Vs><Uv n=\"0\"/></Mm></Cl>\n</Fr>\n");
    }
    s.push_str("</Fs>\n</Cz>\n");
    s.into_bytes()
}

/// A profile mapping every field of [`positional_file`].
const FULL_PROFILE: &str = r#"
format = "clothtool-layout"
version = 1
name = "bench"
[document]
frames = 2
up = "z"
[vertices]
child = [11, 0, 0]
item = 0
attrs = ["x", "y", "z"]
[time]
child = "Tq"
attr = "val"
[controllers.left]
position = { child = ["HandA", "Loc"], attrs = ["x", "y", "z"] }
rotation = { child = ["HandA", "Ori"], attrs = ["x", "y", "z", "w"] }
trigger = { child = "TrA", attr = "value" }
[controllers.right]
position = { child = ["HandB", "Loc"], attrs = ["x", "y", "z"] }
rotation = { child = ["HandB", "Ori"], attrs = ["x", "y", "z", "w"] }
trigger = { child = "TrB", attr = "value" }
[grasped]
child = "Held"
item = "H"
attr = "value"
[grasp_points]
child = "Pts"
item = "Pt"
position = { child = "Loc", attrs = ["x", "y", "z"] }
rotation = { child = "Ori", attrs = ["x", "y", "z", "w"] }
"#;

fn profile(which: &str) -> Option<Arc<Layout>> {
    let text = match which {
        "none" => return None,
        "vertex-only" => {
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/layouts/close.toml"))
                .expect("layouts/close.toml")
        }
        _ => FULL_PROFILE.to_owned(),
    };
    Some(Arc::new(
        Layout::from_toml(&text, which).expect("bench profile"),
    ))
}

fn opts(layout: Option<Arc<Layout>>) -> ReadOptions {
    ReadOptions {
        layout,
        ..ReadOptions::default()
    }
}

fn read_positional(input: impl std::io::BufRead, o: &ReadOptions) -> f64 {
    let mut r = XmlReader::new(input, "bench".into(), o.clone()).expect("header");
    assert!(r.is_positional());
    let mut f = Frame::default();
    let mut sum = 0f64;
    let mut n = 0;
    while r.read_frame_into(&mut f).expect("frame") {
        sum += f64::from(f.positions[7][0]);
        n += 1;
    }
    assert_eq!(n, FRAMES);
    sum
}

fn read_positional_file(path: &Path, o: &ReadOptions) -> f64 {
    let f = std::fs::File::open(path).expect("open");
    read_positional(std::io::BufReader::with_capacity(1 << 18, f), o)
}

fn positional_files() -> Vec<(PathBuf, u64)> {
    (0..2)
        .map(|v| {
            let path = common::data_dir().join(format!("positional_600x400_{v}.xml"));
            let bytes = positional_file(v);
            std::fs::write(&path, &bytes).expect("write bench file");
            (path, bytes.len() as u64)
        })
        .collect()
}

fn positional_benches(c: &mut Criterion) {
    let bytes = positional_file(0);
    // The same frames with a comment in each: the tree path (the reader before the
    // fast path), for the speed-up.
    let tree = String::from_utf8(bytes.clone())
        .expect("utf-8")
        .replace("<Fr>\n", "<Fr><!-- c -->\n")
        .into_bytes();
    let mut g = c.benchmark_group("xml_positional");
    g.throughput(Throughput::Bytes(bytes.len() as u64));
    for which in ["none", "vertex-only", "full"] {
        let o = opts(profile(which));
        g.bench_function(format!("read_600x400_profile_{which}"), |b| {
            b.iter(|| black_box(read_positional(&bytes[..], &o)))
        });
    }
    let o = opts(profile("full"));
    g.bench_function("read_600x400_tree_path_full", |b| {
        b.iter(|| black_box(read_positional(&tree[..], &o)))
    });
    g.finish();
}

/// One- and two-thread positional extract from files, beside lxml + numpy on one core.
fn positional_comparison() {
    let files = positional_files();
    let total: u64 = files.iter().map(|f| f.1).sum();
    let mut line = String::new();
    let mut one_full = 0.0;
    for which in ["none", "vertex-only", "full"] {
        let o = opts(profile(which));
        let one = best_of(5, || {
            for (p, _) in &files {
                black_box(read_positional_file(p, &o));
            }
        });
        let two = best_of(5, || {
            std::thread::scope(|s| {
                for (p, _) in &files {
                    let o = &o;
                    s.spawn(move || black_box(read_positional_file(p, o)));
                }
            })
        });
        if which == "full" {
            one_full = one;
        }
        line.push_str(&format!(
            "\n  profile {which:<11}: 1 thread {:.4} s ({:.0} MB/s), 2 threads {:.4} s ({:.0} MB/s)",
            one,
            total as f64 / one / 1e6,
            two,
            total as f64 / two / 1e6
        ));
    }
    println!(
        "xml/positional_comparison: {} files, {:.1} MB{line}",
        files.len(),
        total as f64 / 1e6
    );
    let python = std::env::var("CLOTHTOOL_BENCH_PYTHON").unwrap_or_else(|_| "python3".into());
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/benches/python/lxml_positional.py"
    );
    let mut args = vec![script.to_owned()];
    args.extend(files.iter().map(|f| f.0.display().to_string()));
    args.extend(["--repeat".into(), "3".into()]);
    match std::process::Command::new(&python).args(&args).output() {
        Ok(o) if o.status.success() => {
            let v: serde_json::Value =
                serde_json::from_str(String::from_utf8_lossy(&o.stdout).trim()).expect("json");
            let py = v["best_s"].as_f64().expect("best_s");
            println!(
                "xml/positional_comparison: lxml + numpy {:.4} s ({:.1} MB/s, 1 core) -> \
                 clothtool (full profile, 1 thread) is {:.1}x faster",
                py,
                total as f64 / py / 1e6,
                py / one_full
            );
        }
        Ok(o) => eprintln!(
            "xml/positional_comparison: lxml baseline skipped ({python}): {}",
            String::from_utf8_lossy(&o.stderr)
                .lines()
                .last()
                .unwrap_or("")
        ),
        Err(e) => eprintln!("xml/positional_comparison: lxml baseline skipped: {e}"),
    }
}

criterion_group!(xml, benches, positional_benches);

fn main() {
    xml();
    etree_comparison();
    positional_comparison();
    Criterion::default().configure_from_args().final_summary();
}
