//! `clothtool demo`: the main job on built-in defaults writes a recording that validates,
//! its MCAP copy, a dGLI table and an animation, and can be run again over its own output;
//! its dataset loop generates, labels, extracts and trains, and reports what it measured.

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
    let report = run_demo(dir.path(), &["--recording-only"]);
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
    run_demo(dir.path(), &["--no-render", "--recording-only"]);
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

/// A number after `prefix` in `text` (the first one).
fn number_after(text: &str, prefix: &str) -> f64 {
    let at = text
        .find(prefix)
        .unwrap_or_else(|| panic!("{prefix:?} not in:\n{text}"));
    text[at + prefix.len()..]
        .split_whitespace()
        .next()
        .and_then(|w| w.parse().ok())
        .unwrap_or_else(|| panic!("no number after {prefix:?} in:\n{text}"))
}

#[test]
fn the_dataset_loop_generates_labels_trains_and_reports_held_out_accuracy() {
    let dir = tempfile::tempdir().expect("tempdir");
    let report = run_demo(dir.path(), &["--no-render", "--reps", "1"]);
    let data = dir.path().join("dataset");

    // One recording per graph sequence, and the manifest.
    let graph = clothtool(&["graph", "--json"]);
    let graph: serde_json::Value = serde_json::from_slice(&graph.stdout).expect("graph json");
    let sequences = graph["sequences"].as_array().expect("sequences").len();
    let recordings = std::fs::read_dir(&data)
        .expect("ls dataset")
        .filter_map(Result::ok)
        .filter(|e| e.path().extension().is_some_and(|x| x == "xml"))
        .count();
    assert_eq!(recordings, sequences, "{report}");
    let manifest = std::fs::read_to_string(data.join("manifest.csv")).expect("manifest");
    assert_eq!(manifest.lines().count(), sequences + 1);

    // The labels table and the dGLI table join: every labelled (recording, frame) has a
    // feature row.
    let labels = std::fs::read_to_string(dir.path().join("labels.csv")).expect("labels");
    let dgli = std::fs::read_to_string(dir.path().join("dataset_dgli.csv")).expect("dgli");
    let keys: std::collections::HashSet<(&str, &str)> = dgli
        .lines()
        .skip(1)
        .map(|l| {
            let mut f = l.split(',');
            (f.next().expect("rec"), f.next().expect("frame"))
        })
        .collect();
    let labelled: Vec<&str> = labels.lines().skip(1).collect();
    assert!(!labelled.is_empty());
    for l in &labelled {
        let mut f = l.split(',');
        let key = (f.next().expect("rec"), f.next().expect("frame"));
        assert!(
            keys.contains(&key),
            "labelled frame {key:?} has no dGLI row"
        );
    }

    // The report's figures are the files' figures, and accuracies are percentages.
    let frames = number_after(&report, "intervals, ");
    assert_eq!(frames as usize, labelled.len(), "{report}");
    let forest = number_after(&report, "random forest (100 trees, dGLI)");
    let signature = number_after(&report, "signature labeller (no training)");
    for acc in [forest, signature] {
        assert!((0.0..=100.0).contains(&acc), "{report}");
    }
    let saved = std::fs::read_to_string(dir.path().join("report.txt")).expect("report.txt");
    assert!(saved.contains("held out: "), "{saved}");
    assert!(
        report.contains(saved.trim_end()),
        "printed and saved reports differ"
    );

    // Run again over its own output: the recordings are kept, the report is the same.
    let again = run_demo(dir.path(), &["--no-render", "--reps", "1"]);
    assert!(
        again.contains(&format!("0 made now, {sequences} kept")),
        "{again}"
    );
    assert_eq!(
        number_after(&again, "random forest (100 trees, dGLI)"),
        forest
    );
}
