//! `clothtool extract-dgli` end to end: recordings written with the dataset writer (and by
//! `clothtool demo`) in a folder, the binary run on it, its `.npy` (header parsed here) and
//! `.csv` outputs read back and compared with `dgli` called directly on the same frames.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use clothtool::features::{self, ExtractOptions, Representation};
use dataset::{ClothInfo, Frame, Header, Holder, ReadOptions};
use dgli::{Border, Method};

const BIN: &str = env!("CARGO_BIN_EXE_clothtool");

fn clothtool(args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("--quiet")
        .args(args)
        .output()
        .expect("run clothtool")
}

/// A `frames`-frame `side x side` recording: a corner fold whose fold line moves, a wave
/// in z and grasps by the left, right and both controllers so every grasp code appears.
fn recording(frames: u32, side: u32, phase: f64) -> dataset::Recording {
    let header = Header::for_grid(ClothInfo::grid("napkin", side, side, 0.5, 0.5));
    let frames = (0..frames)
        .map(|i| {
            let t = f64::from(i) * 0.1;
            let fold = -0.4 + 0.03 * f64::from(i) + phase;
            let positions = (0..side * side)
                .map(|p| {
                    let r = header.cloth.grid_rest_position(p);
                    let (x, y) = (f64::from(r[0]), f64::from(r[1]));
                    let wave = 0.01 * (x * 9.0 + t + phase).sin() * (y * 7.0 - t).cos();
                    let (x, y, z) = if x + y < fold {
                        let d = fold - x - y;
                        (x + d, y + d, 0.006 + wave.abs())
                    } else {
                        (x, y, 0.0015 + wave.abs())
                    };
                    [x as f32, y as f32, z as f32]
                })
                .collect();
            let mut f = Frame::new(i, dataset::seconds_to_ns(t), positions);
            f.update_grasp_positions(&header.grasp_points);
            match i % 4 {
                1 => f.grasp_points[0].holder = Holder::Left,
                2 => f.grasp_points[3].holder = Holder::Right,
                3 => {
                    f.grasp_points[1].holder = Holder::Left;
                    f.grasp_points[2].holder = Holder::Right;
                }
                _ => {}
            }
            f
        })
        .collect();
    dataset::Recording { header, frames }
}

/// A folder with two written recordings and what `clothtool demo` writes (its
/// `corner_fold.xml`, and an MCAP copy once MCAP lands), in extract-dgli's order.
fn folder() -> (tempfile::TempDir, Vec<PathBuf>) {
    let dir = tempfile::tempdir().expect("tempdir");
    let a = dir.path().join("a.xml");
    let b = dir.path().join("b.xml");
    dataset::write(&a, &recording(23, 20, 0.0)).expect("write a");
    dataset::write(&b, &recording(300, 12, 0.2)).expect("write b");
    let demo = clothtool(&[
        "demo",
        "--recording-only",
        "--out",
        dir.path().to_str().expect("utf-8"),
    ]);
    assert!(
        demo.status.success(),
        "{}",
        String::from_utf8_lossy(&demo.stderr)
    );
    assert!(dir.path().join("corner_fold.xml").exists());
    // The demo may write other recordings too (an MCAP copy): take the folder as
    // extract-dgli lists it, sorted.
    let files = clothtool::files::collect_recordings(&[dir.path().to_path_buf()]).expect("list");
    assert!(files.len() >= 3 && files[..2] == [a, b], "{files:?}");
    (dir, files)
}

/// A file in the public dataset's positional layout (other element names), y-up: the
/// cloth is an `n`-particle sheet in the x-z plane, 20 particles per row, with a bump.
fn positional(frames: usize, n: usize) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<Manipulation>\n<Info subject=\"3\"/>\n<Mesh/>\n<Frames>\n",
    );
    for f in 0..frames {
        s.push_str(&format!("<Frame>\n<Time>{}</Time>\n", f as f64 * 0.1));
        for side in ["Left", "Right"] {
            s.push_str(&format!(
                "<{side}Hand><Position x=\"0.1\" y=\"0.3\" z=\"-0.2\"/><Rotation x=\"0\" y=\"0\" z=\"0\" w=\"1\"/><Trigger>0</Trigger></{side}Hand>\n"
            ));
        }
        for g in 0..8 {
            s.push_str(&format!(
                "<GP{g} x=\"0.1\" y=\"0.0\" z=\"-0.2\" isGrasped=\"False\"/>\n"
            ));
        }
        s.push_str("<ClothState><Obj><Verts>\n");
        for i in 0..n {
            let (r, c) = ((i / 20) as f32, (i % 20) as f32);
            let bump = 0.01 * ((r - 9.5).powi(2) + (c - 9.5).powi(2) + f as f32).sqrt();
            s.push_str(&format!(
                "<Vert id=\"{i}\"><Pos x=\"{}\" y=\"{}\" z=\"{}\"/></Vert>\n",
                c * 0.025,
                0.76 + bump,
                r * 0.025,
            ));
        }
        s.push_str("</Verts></Obj></ClothState>\n</Frame>\n");
    }
    s.push_str("</Frames>\n</Manipulation>\n");
    s
}

#[test]
fn y_up_positional_files_are_mapped_to_z_up() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("public_like.xml");
    std::fs::write(&path, positional(4, 400)).expect("write");
    let (table, failures) = features::extract_dgli(
        std::slice::from_ref(&path),
        &ExtractOptions::default(),
        || {},
    );
    assert!(failures.is_empty(), "{failures:?}");
    assert_eq!(table.rows(), 4);
    let rec = dataset::read(&path, &ReadOptions::default()).expect("read");
    assert_eq!(rec.header.up_axis, dataset::UpAxis::Y);
    let segments = Border::grid(20, 20)
        .expect("grid")
        .segments(1)
        .expect("segments");
    for (r, frame) in rec.frames.iter().enumerate() {
        // (x, y, z) -> (x, z, y): y is up in the file.
        let z_up: Vec<[f64; 3]> = frame
            .positions
            .iter()
            .map(|p| [p[0], p[2], p[1]].map(f64::from))
            .collect();
        let want = dgli::coords(&z_up, &segments, Method::FD);
        let unmapped = dgli::coords(&positions_f64(frame), &segments, Method::FD);
        for (k, (&got, &want)) in table.row(r).iter().zip(&want).enumerate() {
            assert!(
                (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "row {r} [{k}]"
            );
        }
        assert!(
            table
                .row(r)
                .iter()
                .zip(&unmapped)
                .any(|(a, b)| (a - b).abs() > 1e-3)
        );
    }
}

/// A parsed `.npy`: shape and values.
struct Npy {
    rows: usize,
    cols: usize,
    data: Vec<f64>,
}

/// Parses a NumPy v1.0 `<f8` C-order 2-D file, checking every part of the preamble.
fn read_npy(path: &Path) -> Npy {
    let bytes = std::fs::read(path).expect("read npy");
    assert_eq!(&bytes[..8], b"\x93NUMPY\x01\x00", "magic and version 1.0");
    let len = usize::from(u16::from_le_bytes([bytes[8], bytes[9]]));
    assert_eq!((10 + len) % 64, 0, "header padded to 64 bytes");
    let header = std::str::from_utf8(&bytes[10..10 + len]).expect("ascii header");
    assert!(header.ends_with('\n'));
    assert!(header.contains("'descr': '<f8'"), "{header}");
    assert!(header.contains("'fortran_order': False"), "{header}");
    let shape = header
        .split("'shape': (")
        .nth(1)
        .and_then(|s| s.split(')').next())
        .expect("shape");
    let dims: Vec<usize> = shape
        .split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().expect("dimension"))
        .collect();
    assert_eq!(dims.len(), 2, "{header}");
    let body = &bytes[10 + len..];
    assert_eq!(
        body.len(),
        dims[0] * dims[1] * 8,
        "body size matches the shape"
    );
    let data = body
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
        .collect();
    Npy {
        rows: dims[0],
        cols: dims[1],
        data,
    }
}

impl Npy {
    fn row(&self, r: usize) -> &[f64] {
        &self.data[r * self.cols..][..self.cols]
    }
}

fn positions_f64(frame: &Frame) -> Vec<[f64; 3]> {
    frame.positions.iter().map(|p| p.map(f64::from)).collect()
}

/// The expected rows: (recording, frame, time, grasp, features) from `dgli` directly.
fn expected_rows(files: &[PathBuf], method: Method) -> Vec<(usize, Frame, [f64; 28])> {
    let mut out = Vec::new();
    for (id, f) in files.iter().enumerate() {
        let rec = dataset::read(f, &ReadOptions::default()).expect("read back");
        let (rows, cols) = (
            rec.header.cloth.rows as usize,
            rec.header.cloth.cols as usize,
        );
        let segments = Border::grid(rows, cols)
            .expect("grid")
            .segments(1)
            .expect("segments");
        for frame in rec.frames {
            let v = dgli::coords(&positions_f64(&frame), &segments, method);
            out.push((id, frame, v));
        }
    }
    out
}

fn grasp_code(f: &Frame) -> f64 {
    let left = f.grasp_points.iter().any(|g| g.holder == Holder::Left);
    let right = f.grasp_points.iter().any(|g| g.holder == Holder::Right);
    f64::from(u8::from(left) + 2 * u8::from(right))
}

#[test]
fn npy_and_csv_equal_dgli_coords_on_the_same_frames() {
    let (dir, files) = folder();
    let npy = dir.path().join("out").join("features.npy");
    std::fs::create_dir(dir.path().join("out")).expect("mkdir");
    let input = dir.path().to_str().expect("utf-8");
    let run = clothtool(&["extract-dgli", input, "-o", npy.to_str().expect("utf-8")]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let summary = String::from_utf8_lossy(&run.stdout);
    let listed = format!("{} files (0 failed)", files.len());
    assert!(summary.contains(&listed), "{summary}");

    let table = read_npy(&npy);
    let want = expected_rows(&files, Method::FD);
    assert_eq!(table.rows, want.len());
    assert_eq!(table.cols, 4 + 28);
    // The vectorised kernel's forward difference agrees with the scalar reference to about
    // 1e-11 per metre (dgli's Kernel::Simd docs); 1e-9 (absolute + relative) leaves margin.
    for (r, (id, frame, v)) in want.iter().enumerate() {
        let row = table.row(r);
        assert_eq!(row[0], *id as f64, "row {r} recording");
        assert_eq!(row[1], f64::from(frame.index), "row {r} frame");
        assert_eq!(row[2], frame.time_s(), "row {r} time");
        assert_eq!(row[3], grasp_code(frame), "row {r} grasp state");
        for k in 0..28 {
            let (got, want) = (row[4 + k], v[k]);
            assert!(
                (got - want).abs() <= 1e-9 * (1.0 + want.abs()),
                "row {r} coordinate {k}: {got} vs {want}"
            );
        }
    }
    // Every grasp code and recording appears; frames are not all alike.
    for code in 0..4 {
        assert!((0..table.rows).any(|r| table.row(r)[3] == f64::from(code)));
    }
    assert!((0..table.rows).any(|r| table.row(r)[4..] != table.row(0)[4..]));
    let list =
        std::fs::read_to_string(dir.path().join("out/features.npy.files.txt")).expect("files list");
    // One line per input, then the `# table ...` line pairing the list with the table.
    let listed: Vec<&str> = list
        .lines()
        .filter(|l| !l.starts_with("# table "))
        .collect();
    let given: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    assert_eq!(listed, given);

    // CSV: the same numbers (shortest round-trip text parses back to the same bits).
    let csv = dir.path().join("out").join("features.csv");
    let run = clothtool(&["extract-dgli", input, "-o", csv.to_str().expect("utf-8")]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let text = std::fs::read_to_string(&csv).expect("read csv");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(
        header[..6],
        [
            "recording",
            "frame",
            "time_s",
            "grasp_state",
            "d_1_0",
            "d_2_0"
        ]
    );
    assert_eq!(header[6], "d_2_1");
    assert_eq!(header.last(), Some(&"d_7_6"));
    assert_eq!(header.len(), 32);
    let mut n = 0;
    for (r, line) in lines.enumerate() {
        let cells: Vec<f64> = line
            .split(',')
            .map(|c| c.parse().expect("number"))
            .collect();
        let row = table.row(r);
        assert_eq!(cells.len(), row.len());
        assert!(
            cells
                .iter()
                .zip(row)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "csv row {r} differs from npy"
        );
        n += 1;
    }
    assert_eq!(n, table.rows);
}

#[test]
fn analytic_method_is_bit_identical_to_the_scalar_reference() {
    let (dir, files) = folder();
    let out = dir.path().join("analytic.npy");
    let run = clothtool(&[
        "extract-dgli",
        dir.path().to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
        "--method",
        "analytic",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let table = read_npy(&out);
    let want = expected_rows(&files, Method::Analytic);
    assert_eq!(table.rows, want.len());
    for (r, (_, _, v)) in want.iter().enumerate() {
        let row = &table.row(r)[4..];
        assert!(
            row.iter().zip(v).all(|(a, b)| a.to_bits() == b.to_bits()),
            "row {r}: {row:?} vs {v:?}"
        );
    }
}

#[test]
fn a_bad_file_fails_the_run_but_keeps_the_other_files_rows() {
    let dir = tempfile::tempdir().expect("tempdir");
    dataset::write(dir.path().join("a.xml"), &recording(10, 20, 0.0)).expect("a");
    dataset::write(dir.path().join("c.xml"), &recording(7, 20, 0.1)).expect("c");
    // b_bad.xml: a valid recording truncated in the middle of its frames.
    let elsewhere = tempfile::tempdir().expect("tempdir");
    let full = elsewhere.path().join("full.xml");
    dataset::write(&full, &recording(10, 20, 0.0)).expect("full");
    let full = std::fs::read(full).expect("read");
    std::fs::write(dir.path().join("b_bad.xml"), &full[..full.len() * 2 / 3]).expect("bad");

    let out = dir.path().join("out.npy");
    let run = clothtool(&[
        "extract-dgli",
        dir.path().to_str().expect("utf-8"),
        "-o",
        out.to_str().expect("utf-8"),
    ]);
    assert_eq!(
        run.status.code(),
        Some(1),
        "non-zero exit for a failed file"
    );
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.contains("b_bad.xml"),
        "error names the file: {stderr}"
    );
    assert!(
        !stderr.contains("a.xml:") && !stderr.contains("c.xml:"),
        "{stderr}"
    );
    let table = read_npy(&out);
    assert_eq!(table.rows, 10 + 7, "rows of a.xml and c.xml");
    let ids: Vec<f64> = (0..table.rows).map(|r| table.row(r)[0]).collect();
    assert!(ids[..10].iter().all(|&i| i == 0.0) && ids[10..].iter().all(|&i| i == 2.0));
    let list = std::fs::read_to_string(dir.path().join("out.npy.files.txt")).expect("list");
    assert!(list.lines().nth(1).expect("3 lines").ends_with("b_bad.xml"));
}

#[test]
fn output_bytes_do_not_depend_on_the_thread_count() {
    let (dir, _) = folder();
    let input = dir.path().to_str().expect("utf-8");
    for ext in ["npy", "csv"] {
        let outputs: Vec<Vec<u8>> = ["1", "2"]
            .iter()
            .map(|threads| {
                let out = dir.path().join(format!("t{threads}.{ext}"));
                let run = clothtool(&[
                    "--threads",
                    threads,
                    "extract-dgli",
                    input,
                    "-o",
                    out.to_str().expect("utf-8"),
                ]);
                assert!(
                    run.status.success(),
                    "{}",
                    String::from_utf8_lossy(&run.stderr)
                );
                std::fs::read(out).expect("read output")
            })
            .collect();
        assert!(outputs[0].len() > 1000);
        assert!(
            outputs[0] == outputs[1],
            "{ext} differs between 1 and 2 threads"
        );
    }
}

#[test]
fn border_and_image_representations_have_their_widths() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(9, 20, 0.05);
    let path = dir.path().join("a.xml");
    dataset::write(&path, &rec).expect("write");
    let run_repr = |repr: &str, extra: &[&str]| {
        let out = dir.path().join(format!("{repr}.npy"));
        let mut args = vec![
            "extract-dgli",
            path.to_str().expect("utf-8"),
            "-o",
            out.to_str().expect("utf-8"),
            "--repr",
            repr,
        ];
        args.extend_from_slice(extra);
        let run = clothtool(&args);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        read_npy(&out)
    };
    let back = dataset::read(&path, &ReadOptions::default()).expect("read");
    let border = Border::grid(20, 20).expect("grid");

    // 76 border vertices x 3.
    let b = run_repr("border", &[]);
    assert_eq!((b.rows, b.cols), (9, 4 + 3 * 76));
    for (r, frame) in back.frames.iter().enumerate() {
        let want = dgli::normalized_border(&positions_f64(frame), &border);
        assert_eq!(b.row(r)[4..], want[..], "row {r}");
    }

    let img = run_repr("image", &["--image-size", "16"]);
    assert_eq!((img.rows, img.cols), (9, 4 + 16 * 16));
    let options = dgli::ImageOptions {
        width: 16,
        height: 16,
        ..dgli::ImageOptions::default()
    };
    for (r, frame) in back.frames.iter().enumerate() {
        let want = dgli::border_image(&positions_f64(frame), &border, &options);
        let got: Vec<u8> = img.row(r)[4..].iter().map(|&v| v as u8).collect();
        assert_eq!(got, want, "row {r}");
        assert!(got.contains(&1));
    }
    let default_image = run_repr("image", &[]);
    assert_eq!(default_image.cols, 4 + 64 * 64);
}

#[test]
fn library_threads_option_and_non_grid_cloth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let good = dir.path().join("good.xml");
    dataset::write(&good, &recording(40, 10, 0.0)).expect("good");
    // A positional (public-layout) file of 30 particles: no grid topology.
    let blob = dir.path().join("blob.xml");
    std::fs::write(&blob, positional(3, 30)).expect("blob");

    let paths = vec![blob.clone(), good.clone()];
    let done = std::sync::atomic::AtomicUsize::new(0);
    let run = |threads| {
        let opts = ExtractOptions {
            threads: Some(threads),
            ..ExtractOptions::default()
        };
        features::extract_dgli(&paths, &opts, || {
            done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        })
    };
    let (one, failures) = run(1);
    let (two, _) = run(2);
    assert_eq!(done.load(std::sync::atomic::Ordering::Relaxed), 4);
    assert_eq!(one, two);
    assert_eq!(failures.len(), 1);
    assert_eq!(failures[0].file, blob.display().to_string());
    assert!(
        failures[0].error.contains("not a particle grid"),
        "{}",
        failures[0].error
    );
    assert_eq!(one.rows(), 40);
    assert!(one.recording.iter().all(|&r| r == 1));
    assert_eq!(one.files.len(), 2);

    // Normalised borders of different grids cannot share a table: the later file fails.
    let other = dir.path().join("other.xml");
    dataset::write(&other, &recording(5, 8, 0.0)).expect("other");
    let opts = ExtractOptions {
        repr: Representation::NormalizedBorder,
        ..ExtractOptions::default()
    };
    let (table, failures) = features::extract_dgli(&[good, other.clone()], &opts, || {});
    assert_eq!(table.width, 3 * 36);
    assert_eq!(table.rows(), 40);
    assert_eq!(failures.len(), 1);
    assert!(
        failures[0].error.contains("other.xml"),
        "{}",
        failures[0].error
    );
}
