//! Issue 17: the same recording stored as XML and MCAP in one folder (as `clothtool demo`
//! and an in-place `convert` leave it) was counted twice by every directory job. Now
//! directory expansion reads it once (the MCAP copy) and says so on stderr, reads two
//! different recordings that share a name both (and says so), `--all-formats` keeps
//! both copies, and `info`/`validate` report the pairs and whether they agree. Special
//! files named like recordings are skipped by walks (a FIFO used to block `validate`).

use std::path::Path;
use std::process::{Command, Output, Stdio};

use dataset::{ClothInfo, Frame, Header, Holder};

const BIN: &str = env!("CARGO_BIN_EXE_clothtool");

fn clothtool(args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("--quiet")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("run clothtool")
}

fn ok(out: &Output) -> (String, String) {
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    );
    assert!(out.status.success(), "{stdout}\n{stderr}");
    (stdout, stderr)
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8 path")
}

/// A `frames`-frame 6 x 6 recording whose cloth lifts with `phase`.
fn recording(frames: u32, phase: f32) -> dataset::Recording {
    let header = Header::for_grid(ClothInfo::grid("napkin", 6, 6, 0.3, 0.3));
    let frames = (0..frames)
        .map(|i| {
            let positions = (0..36)
                .map(|p| {
                    let r = header.cloth.grid_rest_position(p);
                    let z = 0.002 + 0.01 * (r[0] * 7.0 + i as f32 * 0.2 + phase).sin().abs();
                    [r[0], r[1], z]
                })
                .collect();
            let mut f = Frame::new(i, u64::from(i) * 100_000_000, positions);
            f.update_grasp_positions(&header.grasp_points);
            if i % 3 == 1 {
                f.grasp_points[0].holder = Holder::Left;
            }
            f
        })
        .collect();
    dataset::Recording { header, frames }
}

/// Rows of a `.npy` table written by `extract-dgli` (its header names the shape).
fn npy_rows(path: &Path) -> usize {
    let bytes = std::fs::read(path).expect("read npy");
    let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
    let header = std::str::from_utf8(&bytes[10..10 + len]).expect("ascii header");
    let shape = header.split("'shape': (").nth(1).expect("shape");
    shape
        .split(',')
        .next()
        .expect("rows")
        .trim()
        .parse()
        .expect("a number")
}

fn files_list(out: &Path) -> Vec<String> {
    let mut name = out.file_name().expect("name").to_os_string();
    name.push(".files.txt");
    std::fs::read_to_string(out.with_file_name(name))
        .expect("files list")
        .lines()
        // The last line pairs the list with its table (`# table ...`).
        .filter(|l| !l.starts_with('#'))
        .map(|l| {
            Path::new(l)
                .file_name()
                .expect("name")
                .to_string_lossy()
                .into_owned()
        })
        .collect()
}

#[test]
fn the_same_recording_in_both_formats_is_read_once_from_mcap() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = dir.path().join("data");
    std::fs::create_dir(&data).expect("mkdir");
    let rec = recording(30, 0.0);
    dataset::write(data.join("a.xml"), &rec).expect("write");
    dataset::write(data.join("a.mcap"), &rec).expect("write");
    dataset::write(data.join("b.xml"), &recording(12, 1.0)).expect("write");
    let out = dir.path().join("t.npy");

    let (_, stderr) = ok(&clothtool(&["extract-dgli", s(&data), "-o", s(&out)]));
    assert_eq!(npy_rows(&out), 30 + 12, "{stderr}");
    assert_eq!(files_list(&out), ["a.mcap", "b.xml"]);
    let note = format!(
        "skipped {}: the same recording as {}",
        s(&data.join("a.xml")),
        s(&data.join("a.mcap"))
    );
    assert!(stderr.contains(&note), "{stderr}");
    assert!(stderr.contains("--all-formats reads both"), "{stderr}");

    // Given one by one (a shell glob), the pair is recognised too.
    let glob = [data.join("a.mcap"), data.join("a.xml")];
    ok(&clothtool(&[
        "extract-dgli",
        s(&glob[0]),
        s(&glob[1]),
        "-o",
        s(&out),
    ]));
    assert_eq!(npy_rows(&out), 30);

    // --all-formats keeps both copies, quietly.
    let (_, stderr) = ok(&clothtool(&[
        "extract-dgli",
        "--all-formats",
        s(&data),
        "-o",
        s(&out),
    ]));
    assert_eq!(npy_rows(&out), 30 + 30 + 12);
    assert_eq!(files_list(&out), ["a.mcap", "a.xml", "b.xml"]);
    assert!(!stderr.contains("skipped"), "{stderr}");
}

#[test]
fn different_recordings_that_share_a_name_are_both_read() {
    let dir = tempfile::tempdir().expect("tempdir");
    dataset::write(dir.path().join("a.xml"), &recording(20, 0.0)).expect("write");
    let mut other = recording(20, 0.0);
    other.frames[7].positions[3][2] += 1e-3; // one coordinate of one frame
    dataset::write(dir.path().join("a.mcap"), &other).expect("write");
    let out = dir.path().join("t.npy");
    let (_, stderr) = ok(&clothtool(&["extract-dgli", s(dir.path()), "-o", s(&out)]));
    assert_eq!(npy_rows(&out), 40);
    assert!(
        stderr.contains("share a name but hold different recordings; reading both"),
        "{stderr}"
    );

    let (stdout, _) = ok(&clothtool(&["validate", s(dir.path())]));
    assert!(stdout.contains("a.mcap: different recordings"), "{stdout}");
    assert!(stdout.contains("2 files, 0 invalid"), "{stdout}");
}

#[test]
fn copies_without_a_stored_identity_are_compared_by_content() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(25, 0.5);
    let xml = dir.path().join("old.xml");
    dataset::write(&xml, &rec).expect("write");
    dataset::write(dir.path().join("old.mcap"), &rec).expect("write");
    // An XML file from before identities: drop the identity line the writer adds.
    let text = std::fs::read_to_string(&xml).expect("read");
    let cut = text.trim_end().rfind('\n').expect("lines");
    std::fs::write(&xml, &text[..=cut]).expect("write");
    assert_eq!(dataset::stored_identity(&xml).expect("read"), None);

    let out = dir.path().join("t.npy");
    let (_, stderr) = ok(&clothtool(&["extract-dgli", s(dir.path()), "-o", s(&out)]));
    assert_eq!(npy_rows(&out), 25, "{stderr}");
    assert!(
        stderr.contains("old.xml: the same recording as"),
        "{stderr}"
    );
}

#[test]
fn the_readme_demo_sequence_gives_one_recordings_rows() {
    let dir = tempfile::tempdir().expect("tempdir");
    let demo = dir.path().join("clothtool-demo");
    ok(&clothtool(&["demo", "--recording-only", "--out", s(&demo)]));
    assert!(demo.join("corner_fold.xml").is_file() && demo.join("corner_fold.mcap").is_file());
    let out = dir.path().join("dgli.npy");
    let (_, stderr) = ok(&clothtool(&["extract-dgli", s(&demo), "-o", s(&out)]));
    assert_eq!(npy_rows(&out), 72, "{stderr}");
    assert_eq!(files_list(&out), ["corner_fold.mcap"]);

    // info and validate check both files and say that they agree.
    let (stdout, _) = ok(&clothtool(&["validate", s(&demo)]));
    assert!(stdout.contains("2 files, 0 invalid"), "{stdout}");
    let pair = format!(
        "pair     {} + {}: the same recording (72 frames",
        s(&demo.join("corner_fold.xml")),
        s(&demo.join("corner_fold.mcap"))
    );
    assert!(stdout.contains(&pair), "{stdout}");
    let (stdout, _) = ok(&clothtool(&["info", s(&demo)]));
    assert!(stdout.contains(&pair), "{stdout}");
}

#[test]
fn a_copy_edited_after_writing_fails_validation() {
    let dir = tempfile::tempdir().expect("tempdir");
    let xml = dir.path().join("e.xml");
    dataset::write(&xml, &recording(5, 0.0)).expect("write");
    let text = std::fs::read_to_string(&xml).expect("read");
    // A hand edit that keeps the file valid but no longer matches its identity line.
    let edited = text.replacen("held=\"none\"/>", "held=\"right\"/>", 1);
    assert_ne!(edited, text);
    std::fs::write(&xml, edited).expect("write");
    let out = clothtool(&["validate", s(&xml)]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(1), "{stdout}");
    assert!(stdout.contains("does not match the recording"), "{stdout}");
}

#[test]
fn folder_convert_converts_a_recording_stored_twice_once() {
    let dir = tempfile::tempdir().expect("tempdir");
    let data = dir.path().join("data");
    std::fs::create_dir(&data).expect("mkdir");
    let rec = recording(10, 0.0);
    dataset::write(data.join("x.xml"), &rec).expect("write");
    dataset::write(data.join("x.mcap"), &rec).expect("write");
    let out = dir.path().join("out");
    let (stdout, stderr) = ok(&clothtool(&["convert", s(&data), s(&out), "--to", "mcap"]));
    assert!(stderr.contains("skipped"), "{stderr}");
    assert!(stdout.contains("converted 1 file"), "{stdout}");
    let got = dataset::read(out.join("x.mcap"), &dataset::ReadOptions::default()).expect("read");
    assert_eq!(got.frames, rec.frames);
}

#[cfg(unix)]
#[test]
fn fifos_named_like_recordings_are_skipped_or_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fifo = dir.path().join("pipe.xml");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("mkfifo")
            .success()
    );
    dataset::write(dir.path().join("r.xml"), &recording(4, 0.0)).expect("write");

    // Before the fix this blocked forever opening the FIFO: run it in a child that a
    // guard kills, so a regression fails instead of hanging the suite.
    let run = |args: &[&str]| -> Output {
        let mut child = Command::new(BIN)
            .arg("--quiet")
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("spawn");
        for _ in 0..600 {
            if child.try_wait().expect("wait").is_some() {
                return child.wait_with_output().expect("output");
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        child.kill().expect("kill");
        panic!("clothtool {args:?} blocked on a FIFO");
    };
    let out = run(&["validate", s(dir.path())]);
    let (stdout, stderr) = ok(&out);
    assert!(stdout.contains("1 files, 0 invalid"), "{stdout}");
    assert!(
        stderr.contains(&format!(
            "note: skipped {}: a FIFO, not a regular file",
            s(&fifo)
        )),
        "{stderr}"
    );

    for cmd in [
        vec!["validate", s(&fifo)],
        vec!["convert", s(&fifo), "o.mcap"],
    ] {
        let out = run(&cmd);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{cmd:?}: {stderr}");
        assert!(
            stderr.contains("pipe.xml: a FIFO, not a regular file"),
            "{cmd:?}: {stderr}"
        );
    }
}
