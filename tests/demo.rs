//! `clothtool demo`: the main job on built-in defaults writes a recording that validates,
//! its MCAP copy, a dGLI table and an animation, and can be run again over its own output.

use std::path::Path;
use std::process::Command;

fn clothtool(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("run clothtool")
}

fn run_demo(dir: &Path, extra: &[&str]) -> String {
    let mut args = vec!["demo", "--quiet", "--out", dir.to_str().expect("utf-8")];
    args.extend_from_slice(extra);
    let out = clothtool(&args);
    assert!(
        out.status.success(),
        "demo failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 stdout")
}

#[test]
fn demo_writes_a_valid_recording_and_its_derived_files() {
    let dir = tempfile::tempdir().expect("tempdir");
    let report = run_demo(dir.path(), &[]);
    let xml = dir.path().join("corner_fold.xml");
    for name in [
        "corner_fold.xml",
        "corner_fold.mcap",
        "corner_fold_dgli.csv",
        "corner_fold.gif",
    ] {
        assert!(
            report.contains(name),
            "report does not mention {name}:\n{report}"
        );
        assert!(dir.path().join(name).is_file(), "{name} missing");
    }

    // Every frame validates, both formats, through the CLI.
    let v = clothtool(&["validate", dir.path().to_str().expect("utf-8")]);
    let vtext = String::from_utf8_lossy(&v.stdout);
    assert!(v.status.success(), "{vtext}");
    assert!(vtext.contains("2 files, 0 invalid"), "{vtext}");

    // The recording is a corner fold: one grasp interval, corner c0 ends near the centre.
    let rec = dataset::read(&xml, &dataset::ReadOptions::default()).expect("read");
    let mut seg = dataset::Segmenter::new();
    rec.frames.iter().for_each(|f| seg.push(f));
    assert_eq!(seg.grasp_intervals().len(), 1);
    let first = &rec.frames[0].positions;
    let last = &rec.frames.last().expect("frames").positions;
    let centre = first.iter().fold([0.0f32; 2], |a, p| {
        [a[0] + p[0] / 400.0, a[1] + p[1] / 400.0]
    });
    let d = ((last[0][0] - centre[0]).powi(2) + (last[0][1] - centre[1]).powi(2)).sqrt();
    assert!(d < 0.08, "corner c0 ends {d} m from the centre");
    assert!(
        last[0][2] > first[0][2],
        "the corner lies on top of the cloth"
    );

    // The MCAP copy holds the same frames.
    let mcap = dataset::read(
        dir.path().join("corner_fold.mcap"),
        &dataset::ReadOptions::default(),
    )
    .expect("read mcap");
    assert_eq!(mcap, rec);

    // One CSV row per frame: 4 key columns + 28 coordinates.
    let csv = std::fs::read_to_string(dir.path().join("corner_fold_dgli.csv")).expect("csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("header").split(',').collect();
    assert_eq!(header.len(), 32);
    assert_eq!(header[..4], ["recording", "frame", "time_s", "grasp_state"]);
    assert_eq!(lines.count(), rec.frames.len());

    let gif = std::fs::read(dir.path().join("corner_fold.gif")).expect("gif");
    assert_eq!(&gif[..6], b"GIF89a");

    // A second run replaces the files atomically and gives the same recording.
    let before = std::fs::read(&xml).expect("xml");
    run_demo(dir.path(), &["--no-render"]);
    assert_eq!(
        std::fs::read(&xml).expect("xml"),
        before,
        "demo is deterministic"
    );
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .expect("ls")
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
}
