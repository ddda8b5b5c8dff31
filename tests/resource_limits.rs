//! Issue 11 item 8: sizes that used to run until killed or abort now meet a documented
//! limit, checked before the work starts, with an error naming the option or field and the
//! limit; and `render` of a recording with a vertex at 3e7 m finishes (its 10 cm grid loop
//! `v += 0.1` stopped advancing at that magnitude).

use std::path::Path;
use std::process::{Command, Output};

use clothtool::procedural::{CornerFoldParams, corner_fold};

const BIN: &str = env!("CARGO_BIN_EXE_clothtool");

fn run(cwd: &Path, args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run")
}

fn fails_with(o: &Output, code: i32, needles: &[&str]) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(code), "{err}");
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
}

#[test]
fn episode_sizes_have_limits() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let o = run(d, &["simulate", "--duration", "1e12", "--out", "a.xml"]);
    fails_with(&o, 2, &["--duration", "3600"]);
    let o = run(d, &["--threads", "20000", "info", "a.xml"]);
    fails_with(&o, 2, &["--threads", "256"]);

    // A trace whose last time is 1e12 s.
    std::fs::write(
        d.join("long.jsonl"),
        "{\"t\": 0, \"left\": {\"pos\": [0, 0, 0.3]}}\n{\"t\": 1e12, \"left\": {\"pos\": [0, 0, 0.3]}}\n",
    )
    .expect("trace");
    let o = run(d, &["simulate", "--trace", "long.jsonl", "--out", "a.xml"]);
    fails_with(&o, 1, &["long.jsonl", "line 2", "too large"]);
    std::fs::write(
        d.join("day.jsonl"),
        "{\"t\": 0, \"left\": {\"pos\": [0, 0, 0.3]}}\n{\"t\": 86400, \"left\": {\"pos\": [0, 0, 0.3]}}\n",
    )
    .expect("trace");
    let o = run(d, &["simulate", "--trace", "day.jsonl", "--out", "a.xml"]);
    fails_with(&o, 1, &["the trace lasts 86400 s", "limit of 3600 s"]);

    std::fs::write(d.join("tiny_dt.toml"), "[params]\ndt = 1e-12\n").expect("scene");
    let o = run(
        d,
        &["simulate", "--scene", "tiny_dt.toml", "--out", "a.xml"],
    );
    fails_with(&o, 1, &["dt = ", "over the limit"]);

    std::fs::write(d.join("huge.toml"), "[cloth]\nrows = 2000\ncols = 2000\n").expect("scene");
    let o = run(d, &["simulate", "--scene", "huge.toml", "--out", "a.xml"]);
    fails_with(&o, 1, &["huge.toml", "4000000 particles", "1000000"]);
    assert!(!d.join("a.xml").exists());
}

#[test]
fn table_and_image_sizes_have_limits() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let o = run(
        d,
        &[
            "extract-dgli",
            "a.xml",
            "-o",
            "f.npy",
            "--repr",
            "image",
            "--image-size",
            "100000",
        ],
    );
    fails_with(&o, 2, &["--image-size", "1024"]);
    let o = run(
        d,
        &[
            "render",
            "a.xml",
            "--out",
            "a.gif",
            "--size",
            "100000x100000",
        ],
    );
    fails_with(&o, 2, &["--size", "4096"]);
    let o = run(
        d,
        &[
            "extract-dgli",
            "a.xml",
            "-o",
            "f.npy",
            "--offset",
            "18446744073709551615",
        ],
    );
    fails_with(&o, 2, &["--offset"]);
}

#[test]
fn render_of_a_far_vertex_finishes() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut rec = corner_fold(&CornerFoldParams {
        side_particles: 8,
        ..CornerFoldParams::default()
    });
    rec.frames.truncate(3);
    rec.frames[1].positions[0] = [3.0e7, 0.0, 0.0];
    let xml = dir.path().join("far.xml");
    dataset::write(&xml, &rec).expect("write");
    let o = run(
        dir.path(),
        &["render", "far.xml", "--out", "far.gif", "--size", "64x36"],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.path().join("far.gif").exists());
}

/// Issue 11 item 12: "invalid parameter substeps = 0: invalid parameter substeps = 0" (the
/// solver error was both the message and its source).
#[test]
fn scene_errors_say_it_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    std::fs::write(dir.path().join("zero.toml"), "[params]\nsubsteps = 0\n").expect("scene");
    let o = run(
        dir.path(),
        &["simulate", "--scene", "zero.toml", "--out", "a.xml"],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("substeps").count(), 1, "{err}");
}
