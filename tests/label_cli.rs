//! Issue 13 §1: `clothtool segment` and `clothtool label` on recordings with known
//! corrections. The recordings are written here frame by frame (grasp flags, grasp-point
//! travel and particle motion all chosen), so every interval, correction and labelled
//! frame is known exactly; one simulated corner fold checks a real trace end to end.

use std::path::Path;
use std::process::{Command, Output};

use dataset::{Frame, Header, Holder, RecordingWriter};

fn clothtool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

/// One stretch of a scripted recording.
#[derive(Clone, Copy)]
enum Part {
    /// `n` released frames; the cloth rises 2 mm per frame for the first `settle`
    /// frames (it is settling), then stays still.
    Rest { n: u32, settle: u32 },
    /// `n` frames holding `points` (grasp point, hand); the held points travel
    /// `travel_m` in total, and the cloth ends `lift_m` higher than it started.
    Grasp {
        n: u32,
        points: &'static [(usize, Holder)],
        travel_m: f32,
        lift_m: f32,
    },
}

const M01_M23: &[(usize, Holder)] = &[(4, Holder::Left), (6, Holder::Right)];
const C0_M12: &[(usize, Holder)] = &[(0, Holder::Left), (5, Holder::Right)];
const C0: &[(usize, Holder)] = &[(0, Holder::Left)];
const C1: &[(usize, Holder)] = &[(1, Holder::Left)];
const C2: &[(usize, Holder)] = &[(2, Holder::Right)];

/// Writes a 20 x 20 napkin recording at 10 Hz made of `parts`; `path` is the header's
/// intended path (empty: the file name says it).
fn write(file: &Path, path: &[&str], parts: &[Part]) {
    let mut header = Header::napkin();
    header.task.path = path.iter().map(|p| p.to_string()).collect();
    let rest: Vec<[f32; 3]> = (0..400)
        .map(|p| header.cloth.grid_rest_position(p))
        .collect();
    let mut w = RecordingWriter::create(file, &header).expect("writer");
    let (mut index, mut z) = (0u32, 0.0f32);
    for part in parts {
        let (n, held, step_z, travel) = match *part {
            Part::Rest { n, .. } => (n, &[][..], 0.0, 0.0),
            Part::Grasp {
                n,
                points,
                travel_m,
                lift_m,
            } => (n, points, lift_m / n as f32, travel_m / (n - 1) as f32),
        };
        for j in 0..n {
            match *part {
                Part::Rest { settle, .. } if j > 0 && j <= settle => z += 0.002,
                Part::Grasp { .. } => z += step_z,
                _ => {}
            }
            let mut positions: Vec<[f32; 3]> = rest.iter().map(|&[x, y, _]| [x, y, z]).collect();
            // The held points' particles travel along x (the rest of the cloth only lifts).
            for &(g, _) in held {
                for &p in &header.grasp_points[g].particles {
                    positions[p as usize][0] += travel * j as f32;
                }
            }
            let mut f = Frame::new(index, u64::from(index) * 100_000_000, positions);
            f.update_grasp_positions(&header.grasp_points);
            for &(g, hand) in held {
                f.grasp_points[g].holder = hand;
            }
            w.write_frame(&f).expect("frame");
            index += 1;
        }
    }
    w.finish().expect("finish");
}

fn grasp(n: u32, points: &'static [(usize, Holder)], travel_m: f32) -> Part {
    Part::Grasp {
        n,
        points,
        travel_m,
        lift_m: 0.01,
    }
}

/// FL 0..9 (still), a PP_mm fold 10..24, FO_H 25..39 (settles 3 frames), a PP_cm fold
/// 40..54, FO_H2 55..69 (settles 2 frames).
fn two_folds() -> Vec<Part> {
    vec![
        Part::Rest { n: 10, settle: 0 },
        grasp(15, M01_M23, 0.3),
        Part::Rest { n: 15, settle: 3 },
        grasp(15, C0_M12, 0.3),
        Part::Rest { n: 15, settle: 2 },
    ]
}

/// The same with two corrections: a short one (4 frames, 0.4 s, 20 cm) at 30..33 that
/// lifts the cloth 3 mm, and a long still one (16 frames, 1 cm) at 60..75.
fn two_folds_corrected() -> Vec<Part> {
    vec![
        Part::Rest { n: 10, settle: 0 },
        grasp(15, M01_M23, 0.3),
        Part::Rest { n: 5, settle: 3 },
        Part::Grasp {
            n: 4,
            points: C2,
            travel_m: 0.2,
            lift_m: 0.003,
        },
        Part::Rest { n: 6, settle: 0 },
        grasp(15, C0_M12, 0.3),
        Part::Rest { n: 5, settle: 2 },
        Part::Grasp {
            n: 16,
            points: C1,
            travel_m: 0.01,
            lift_m: 0.0,
        },
        Part::Rest { n: 10, settle: 0 },
    ]
}

/// The four recordings of the tests: a clean two-step demo, the same with two
/// corrections, one whose file name promises two manipulations but holds one, and a
/// one-step MCAP recording whose header gives the path.
fn dataset(dir: &Path) {
    write(&dir.join("01_2PM_2PCM_00.xml"), &[], &two_folds());
    write(&dir.join("02_2PM_2PCM_00.xml"), &[], &two_folds_corrected());
    write(&dir.join("03_2PM_2PCM_00.xml"), &[], &two_folds()[..3]);
    write(
        &dir.join("corner.mcap"),
        &["FL", "FO_1C"],
        &[
            Part::Rest { n: 10, settle: 0 },
            grasp(15, C0, 0.3),
            Part::Rest { n: 15, settle: 3 },
        ],
    );
}

/// FL keeps 7 evenly spaced frames of 0..9 although the cloth never moves in it.
const FL_FRAMES: [u64; 7] = [0, 1, 3, 4, 6, 7, 9];

#[test]
fn segment_removes_the_corrections_and_labels_each_interval() {
    let dir = tempfile::tempdir().expect("tempdir");
    dataset(dir.path());
    let file = dir.path().join("02_2PM_2PCM_00.xml");
    let o = clothtool(&["segment", "--json", s(&file)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let r = &v[0];
    assert_eq!(r["follows_path"], true, "{r}");
    assert_eq!(
        r["intended"]["path"],
        serde_json::json!(["FL", "FO_H", "FO_H2"])
    );
    assert_eq!(r["intended"]["source"], "file_name");
    let spans: Vec<(u64, u64, &str)> = r["released"]
        .as_array()
        .expect("released")
        .iter()
        .map(|i| {
            (
                i["interval"]["start_frame"].as_u64().expect("start"),
                i["interval"]["end_frame"].as_u64().expect("end"),
                i["label"].as_str().expect("label"),
            )
        })
        .collect();
    assert_eq!(
        spans,
        [(0, 9, "FL"), (25, 39, "FO_H"), (55, 85, "FO_H2")],
        "{r}"
    );
    let codes: Vec<&str> = r["manipulations"]
        .as_array()
        .expect("manipulations")
        .iter()
        .map(|m| m["code"].as_str().expect("a code"))
        .collect();
    assert_eq!(codes, ["2PM", "2PCM"]);
    let corrections = r["corrections"].as_array().expect("corrections");
    assert_eq!(corrections.len(), 2);
    assert_eq!(
        corrections[0]["manipulation"]["interval"]["start_frame"],
        30
    );
    assert_eq!(corrections[0]["reason"]["kind"], "short");
    assert_eq!(
        corrections[1]["manipulation"]["interval"]["start_frame"],
        60
    );
    assert_eq!(corrections[1]["reason"]["kind"], "still");
    assert_eq!(
        corrections[1]["message"],
        "grasped points moved 1.0 cm (under 5.0 cm)"
    );
    // FL topped up to 7; FO_H: first frame, 3 settling frames, and the frame after the
    // correction lifted the cloth; FO_H2: first frame and 2 settling frames.
    let mut expected: Vec<u64> = FL_FRAMES.to_vec();
    expected.extend([25, 26, 27, 28, 34, 55, 56, 57]);
    let frames: Vec<u64> = r["labelled_frames"]
        .as_array()
        .expect("frames")
        .iter()
        .map(|f| f.as_u64().expect("frame"))
        .collect();
    assert_eq!(frames, expected);

    // Without cleaning the same recording has four manipulations and is excluded.
    let o = clothtool(&["segment", "--min-grasp", "0", "--min-travel", "0", s(&file)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains(
            "excluded: 4 manipulations after cleaning (0 corrections removed), the intended path has 2"
        ),
        "{text}"
    );
    // The text form lists the removed correction between the intervals.
    let o = clothtool(&["segment", s(&file)]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("correction: lasted 0.40 s (under 1.00 s)"),
        "{text}"
    );
    assert!(text.contains("2PM (intended 2PM)"), "{text}");
}

#[test]
fn label_writes_rows_that_join_extract_dgli_and_reports_exclusions() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = dir.path().join("data");
    std::fs::create_dir(&data).expect("mkdir");
    dataset(&data);
    let out = dir.path().join("labels.csv");
    let o = clothtool(&["label", s(&data), "-o", s(&out)]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    // One recording is excluded: finished with warnings.
    assert_eq!(o.status.code(), Some(3), "{stdout}");
    assert!(
        stdout.contains(
            "recordings 4, graph-following 3, intervals 8, labelled frames 40 (2 corrections removed)"
        ),
        "{stdout}"
    );
    let bad = data.join("03_2PM_2PCM_00.xml");
    assert!(
        stdout.contains(&format!(
            "excluded {}: 1 manipulation after cleaning (0 corrections removed), the intended path has 2",
            bad.display()
        )),
        "{stdout}"
    );
    let csv = std::fs::read_to_string(&out).expect("labels.csv");
    let rows: Vec<Vec<&str>> = csv.lines().map(|l| l.split(',').collect()).collect();
    assert_eq!(rows[0], ["recording", "frame", "interval", "label"]);
    assert_eq!(rows.len(), 41);
    let of = |rec: &str| -> Vec<(u64, &str, &str)> {
        rows[1..]
            .iter()
            .filter(|r| r[0] == rec)
            .map(|r| (r[1].parse().expect("frame"), r[2], r[3]))
            .collect()
    };
    let corner = of("3");
    let mut expected: Vec<(u64, &str, &str)> = FL_FRAMES.iter().map(|&f| (f, "0", "FL")).collect();
    expected.extend([25, 26, 27, 28].map(|f| (f, "1", "FO_1C")));
    assert_eq!(corner, expected);
    assert!(of("2").is_empty(), "the excluded recording has no rows");
    assert_eq!(of("0").len(), 14);
    assert_eq!(of("1").len(), 15);

    // The same inputs through extract-dgli: the same file list, and every labelled
    // (recording, frame) is a row of the feature table.
    let feat = dir.path().join("feat.csv");
    let o = clothtool(&["extract-dgli", s(&data), "-o", s(&feat)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let list = |p: &Path| -> Vec<String> {
        std::fs::read_to_string(p)
            .expect("list")
            .lines()
            .filter(|l| !l.starts_with('#'))
            .map(str::to_owned)
            .collect()
    };
    assert_eq!(
        list(&dir.path().join("labels.csv.files.txt")),
        list(&dir.path().join("feat.csv.files.txt"))
    );
    let features = std::fs::read_to_string(&feat).expect("features");
    let keys: std::collections::HashSet<(String, String)> = features
        .lines()
        .skip(1)
        .map(|l| {
            let mut it = l.split(',');
            (
                it.next().expect("recording").to_owned(),
                it.next().expect("frame").to_owned(),
            )
        })
        .collect();
    for r in &rows[1..] {
        assert!(keys.contains(&(r[0].to_owned(), r[1].to_owned())), "{r:?}");
    }
}

#[test]
fn label_refuses_to_overwrite_an_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    dataset(dir.path());
    let labels = dir.path().join("labels.csv");
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("data/labels.json"),
        &labels,
    )
    .expect("copy");
    let o = clothtool(&[
        "label",
        s(dir.path()),
        "--labels",
        s(&labels),
        "-o",
        s(&labels),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("is also --labels"), "{err}");
    let o = clothtool(&["label", s(dir.path()), "-o", s(&dir.path().join("l.npy"))]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("written as .csv"));
}

/// A simulated corner fold (the scripted PP_c trace through the solver): two released
/// intervals, FL and FO_1C, the flat one with 7 frames.
#[test]
fn a_simulated_corner_fold_follows_its_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = dir.path().join("corner.xml");
    let o = clothtool(&["simulate", "--builtin", "corner-fold", "--out", s(&rec)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = clothtool(&["segment", "--json", s(&rec)]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    assert_eq!(v[0]["follows_path"], true, "{}", v[0]);
    let released = v[0]["released"].as_array().expect("released");
    assert_eq!(released.len(), 2);
    assert_eq!(released[0]["label"], "FL");
    assert_eq!(released[0]["kept_frames"], 7);
    assert_eq!(released[1]["label"], "FO_1C");
    assert!(released[1]["kept_frames"].as_u64().expect("kept") >= 1);
    assert_eq!(v[0]["manipulations"][0]["code"], "1PC");
    assert_eq!(v[0]["corrections"].as_array().map(Vec::len), Some(0));
}
