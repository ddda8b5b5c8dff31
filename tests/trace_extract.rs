//! Issue 12 §1: `clothtool trace extract` turns a recording's controllers back into a
//! trace; simulated again on the same scene it gives the same frames, on another cloth a
//! different, valid demonstration. The output guard refuses to overwrite the recording.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use dataset::{Frame, ReadOptions};

fn clothtool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn ok(args: &[&str]) -> String {
    let o = clothtool(args);
    assert!(
        o.status.success(),
        "{args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

fn frames(p: &Path) -> Vec<Frame> {
    dataset::read(p, &ReadOptions::default())
        .expect("the recording reads")
        .frames
}

/// A corner fold recorded at the solver's rate (every step is a frame).
fn recorded(dir: &Path, name: &str) -> PathBuf {
    let out = dir.join(name);
    ok(&[
        "simulate",
        "--builtin",
        "corner-fold",
        "--rate",
        "60",
        "--out",
        s(&out),
    ]);
    out
}

#[test]
fn extracted_controllers_simulate_to_the_same_frames() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recorded(dir.path(), "fold.mcap");
    for name in ["fold.csv", "fold.jsonl"] {
        let trace = dir.path().join(name);
        let text = ok(&["trace", "extract", s(&rec), "-o", s(&trace)]);
        assert!(text.starts_with("wrote "), "{text}");
        // The corner fold closes the left trigger once; the right hand idles.
        assert!(text.contains("grasps: left 1, right 0"), "{text}");
        let again = dir.path().join(format!("again_{name}.xml"));
        ok(&[
            "simulate",
            "--trace",
            s(&trace),
            "--rate",
            "60",
            "--out",
            s(&again),
        ]);
        let (a, b) = (frames(&rec), frames(&again));
        assert_eq!(a.len(), b.len(), "{name}");
        // Positions, controllers, grasp points and holders, frame by frame.
        assert!(a == b, "{name}: the re-simulated frames differ");
        assert!(a.iter().any(|f| !f.is_released()), "the fold grasps");
    }
}

#[test]
fn on_another_cloth_the_trace_gives_a_different_valid_demonstration() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recorded(dir.path(), "fold.xml");
    let trace = dir.path().join("fold.csv");
    ok(&["trace", "extract", s(&rec), "-o", s(&trace)]);
    let scene = dir.path().join("stiff.toml");
    std::fs::write(
        &scene,
        "name = \"stiff-napkin\"\n[cloth]\nrows = 21\ncols = 21\nmass_per_area_kg_m2 = 0.6\n",
    )
    .expect("write scene");
    let other = dir.path().join("other.xml");
    ok(&[
        "simulate",
        "--trace",
        s(&trace),
        "--scene",
        s(&scene),
        "--rate",
        "60",
        "--out",
        s(&other),
    ]);
    let (a, b) = (frames(&rec), frames(&other));
    assert_eq!(a.len(), b.len());
    assert_eq!(b[0].positions.len(), 441);
    assert!(
        b.iter().any(|f| !f.is_released()),
        "the other cloth is grasped too"
    );
    ok(&["validate", s(&other)]);
}

#[test]
fn extract_refuses_to_overwrite_its_recording() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recorded(dir.path(), "fold.xml");
    let before = std::fs::read(&rec).expect("read");
    let spelled = dir.path().join(".").join("fold.xml");
    let o = clothtool(&["trace", "extract", s(&rec), "-o", s(&spelled)]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("refusing to overwrite an input"), "{err}");
    assert_eq!(std::fs::read(&rec).expect("read"), before);
}
