//! `clothtool generate` end to end on a one-edge graph (FL -PP_c-> FO_1C), so it runs in
//! seconds: file names, headers, manifest, the state check, resume, and bit-identical
//! files for any thread count.

use std::path::Path;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
}

const GRAPH: &str = r#"{
  "status": "test: one edge",
  "start": "FL",
  "terminals": ["FO_1C"],
  "edges": [{"from": "FL", "to": "FO_1C", "grasps": ["PP_c"], "fold": "corner_to_centre"}]
}"#;

fn generate(dir: &Path, graph: &Path, threads: &str) -> std::process::Output {
    let out = bin()
        .args(["--threads", threads, "generate", "--out"])
        .arg(dir)
        .args(["--reps", "2", "--extra", "1", "--seed", "7", "--graph"])
        .arg(graph)
        .output()
        .expect("runs");
    assert!(
        out.status.success(),
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// `clothtool generate ARGS --out DIR --graph GRAPH`, whatever its exit status.
fn generate_into(dir: &Path, graph: &Path, args: &[&str]) -> std::process::Output {
    bin()
        .arg("generate")
        .args(args)
        .arg("--out")
        .arg(dir)
        .arg("--graph")
        .arg(graph)
        .output()
        .expect("runs")
}

/// How many grasps the recording at `path` shows (frames where a grasp point becomes
/// held after none was).
fn grasps_shown(path: &Path) -> usize {
    let rec = dataset::read(path, &dataset::ReadOptions::default()).expect("recording");
    rec.frames
        .windows(2)
        .filter(|w| w[0].is_released() && !w[1].is_released())
        .count()
}

#[test]
fn generate_writes_named_checked_resumable_deterministic_recordings() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let graph = tmp.path().join("graph.json");
    std::fs::write(&graph, GRAPH).expect("graph");
    let a = tmp.path().join("a");
    let out = generate(&a, &graph, "2");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("| PP_c | 3 | 100.0 % |"), "{text}");
    let names = ["01_1PC_01.xml", "01_1PC_02.xml", "01_1PC_03.xml"];
    for n in names {
        let rec =
            dataset::read(a.join(n), &dataset::ReadOptions::default()).expect("a valid recording");
        assert_eq!(rec.header.task.path, ["FL", "FO_1C"]);
        assert_eq!(rec.header.task.sequence, "1PC");
        assert!(rec.header.task.seed.is_some());
        // 10 Hz, and some frame has a grasp point held.
        assert!(rec.frames.len() > 50, "{}", rec.frames.len());
        assert!(rec.frames.iter().any(|f| !f.is_released()));
    }
    let manifest = std::fs::read_to_string(a.join("manifest.csv")).expect("manifest");
    let rows: Vec<&str> = manifest.lines().collect();
    assert_eq!(
        rows[0],
        "file,sequence,codes,path,seed,repetition,corrected,reached,missed"
    );
    assert_eq!(rows.len(), 4, "{manifest}");
    assert!(
        rows[1].starts_with("01_1PC_01.xml,1,1PC,FL>FO_1C,"),
        "{}",
        rows[1]
    );
    assert!(
        rows[1..].iter().all(|r| r.ends_with(",true,")),
        "{manifest}"
    );
    // The state check agrees on the file.
    let check = bin()
        .arg("check")
        .arg(a.join(names[0]))
        .output()
        .expect("runs");
    assert!(
        check.status.success(),
        "{}",
        String::from_utf8_lossy(&check.stdout)
    );
    // One thread gives the same bytes.
    let b = tmp.path().join("b");
    generate(&b, &graph, "1");
    for n in names {
        assert_eq!(
            std::fs::read(a.join(n)).expect("a"),
            std::fs::read(b.join(n)).expect("b"),
            "{n} differs between 1 and 2 threads"
        );
    }
    // A second run skips what is there and leaves it alone.
    let before = std::fs::metadata(a.join(names[0]))
        .expect("meta")
        .modified()
        .ok();
    let out = generate(&a, &graph, "2");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("(3 skipped as complete)"), "{text}");
    // Kept files are checked from their recordings, so the manifest keeps its verdicts.
    assert!(
        text.contains("3 kept from an earlier run: 3 reach every state"),
        "{text}"
    );
    let again = std::fs::read_to_string(a.join("manifest.csv")).expect("manifest");
    for (old, new) in manifest.lines().zip(again.lines()).skip(1) {
        let (old, new): (Vec<&str>, Vec<&str>) =
            (old.split(',').collect(), new.split(',').collect());
        assert_eq!(new[..6], old[..6], "{again}");
        assert_eq!((new[6], new[7]), ("", old[7]), "{again}");
    }
    assert_eq!(
        std::fs::metadata(a.join(names[0]))
            .expect("meta")
            .modified()
            .ok(),
        before
    );
}

#[test]
fn an_edge_without_a_fold_program_is_named() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let graph = tmp.path().join("graph.json");
    std::fs::write(&graph, GRAPH.replace(r#", "fold": "corner_to_centre""#, "")).expect("graph");
    let out = bin()
        .args(["generate", "--out"])
        .arg(tmp.path().join("o"))
        .arg("--graph")
        .arg(&graph)
        .output()
        .expect("runs");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("FL -> FO_1C") && err.contains("fold"), "{err}");
}

/// FL -PP_cc-> FO_H -PP_mm-> FO_H_A. What generate reports for each file must be what
/// `clothtool check` finds in the recording: the recording has only its grasp flags to
/// show a manipulation, so a fold made without them is not reached there. (The strip
/// fold's hands pinched the middles of FO_H's short edges, where no grasp point is,
/// until they took the fold ends; generate had counted it reached.)
#[test]
fn generate_reports_what_the_recording_shows() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let graph = tmp.path().join("graph.json");
    std::fs::write(
        &graph,
        r#"{
  "status": "test: the in-air strip fold",
  "start": "FL",
  "terminals": ["FO_H_A"],
  "edges": [
    {"from": "FL", "to": "FO_H", "grasps": ["PP_cc"], "fold": "half"},
    {"from": "FO_H", "to": "FO_H_A", "grasps": ["PP_mm"], "fold": "half_parallel"}
  ]
}"#,
    )
    .expect("graph");
    let dir = tmp.path().join("o");
    let out = generate_into(
        &dir,
        &graph,
        &["--reps", "1", "--extra", "0", "--seed", "7"],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let manifest = std::fs::read_to_string(dir.join("manifest.csv")).expect("manifest");
    let row = manifest.lines().nth(1).expect("one demonstration");
    // The eight plain fields, then `missed` (quoted when it holds commas).
    let cols: Vec<&str> = row.splitn(9, ',').collect();
    let file = dir.join(cols[0]);
    let reported = cols[7] == "true";
    assert!(cols[7] == "true" || cols[7] == "false", "{row}");
    assert_eq!(reported, cols[8].is_empty(), "a miss says why: {row}");
    let check = bin().arg("check").arg(&file).output().expect("runs");
    let checked = String::from_utf8_lossy(&check.stdout);
    assert_eq!(
        reported,
        check.status.success(),
        "generate said reached = {reported}:\n{text}\ncheck said:\n{checked}"
    );
    // Every hold of the recording is a grasp point held; a manipulation without one is
    // named as such, not counted reached.
    if grasps_shown(&file) < 2 {
        assert!(!reported, "{text}");
        assert!(text.contains("no grasp point is held"), "{text}");
    }
}

/// The shipped graph (`data/graph.json`): every manipulation of every sequence holds a
/// grasp point, so each recording shows its whole path to `segment`, `label` and `check`.
#[test]
fn every_sequence_of_the_shipped_graph_records_every_manipulation() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let graph = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/graph.json");
    let dir = tmp.path().join("o");
    let out = generate_into(&dir, &graph, &["-q", "--reps", "1", "--extra", "0"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("19 demonstrations made"), "{text}");
    assert!(!text.contains("no grasp point is held"), "{text}");
    let check = bin().arg("check").arg(&dir).output().expect("runs");
    let checked = String::from_utf8_lossy(&check.stdout);
    assert_eq!(checked.matches(".xml").count(), 19, "{checked}");
    assert!(!checked.contains("not in the recording"), "{checked}");
    // Every file shows as many released intervals as its path has states.
    for row in std::fs::read_to_string(dir.join("manifest.csv"))
        .expect("manifest")
        .lines()
        .skip(1)
    {
        let cols: Vec<&str> = row.split(',').collect();
        let states = cols[3].split('>').count();
        let grasps = grasps_shown(&dir.join(cols[0]));
        assert!(grasps + 1 >= states, "{row}: {grasps} grasps");
    }
}

/// A file in `--out` made by another run (another seed) is kept untouched and named,
/// not counted as this run's demonstration.
#[test]
fn a_file_from_another_run_is_kept_and_named() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let graph = tmp.path().join("graph.json");
    std::fs::write(&graph, GRAPH).expect("graph");
    let a = tmp.path().join("a");
    generate(&a, &graph, "2");
    let name = a.join("01_1PC_01.xml");
    let before = std::fs::read(&name).expect("file");
    let out = generate_into(&a, &graph, &["--reps", "2", "--extra", "1", "--seed", "8"]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(3), "{text}");
    assert!(
        text.contains("kept: ") && text.contains("01_1PC_01.xml: kept, but it is not this run"),
        "{text}"
    );
    assert!(text.contains("this run makes seed"), "{text}");
    assert_eq!(std::fs::read(&name).expect("file"), before);
    let manifest = std::fs::read_to_string(a.join("manifest.csv")).expect("manifest");
    // Corrected and reached empty, and why in the missed column (quoted: it has commas).
    assert!(
        manifest
            .lines()
            .skip(1)
            .all(|l| l.contains(",,,\"kept, but it is not this run's demonstration")),
        "{manifest}"
    );
}
