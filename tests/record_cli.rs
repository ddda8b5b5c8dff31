//! End-to-end tests of `clothtool record` (issue 14 item 5) and of the recorder loop
//! behind it, driven by a scripted input instead of SteamVR: the message without the
//! `openvr` feature (or without SteamVR), option checks, the output guard, a replayed
//! recording simulated afterwards, and Ctrl-C writing what was recorded.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use clothtool::record::{RecordError, record_trace};
use vr_io::live::{Pacing, RecordOptions, ScriptedInput, StopReason};
use vr_io::pose::{self, Calibration, RigidTransform, TrackingUp};
use vr_io::{HandSample, Trace, TraceSample};

const BIN: &str = env!("CARGO_BIN_EXE_clothtool");

fn clothtool(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("ls")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// `n` samples 10 ms apart from `t = 0`: the left hand sweeps along x over the napkin and
/// closes its trigger half way, the right one rests.
fn script(n: u64) -> Trace {
    let samples = (0..n)
        .map(|i| {
            let u = i as f32 / n.max(2) as f32;
            TraceSample {
                t_ns: i * 10_000_000,
                hands: [
                    HandSample {
                        position: [-0.2 + 0.3 * u, -0.2, 0.05],
                        orientation: pose::axis_angle([0.0, 0.0, 1.0], u),
                        trigger: if u > 0.5 { 1.0 } else { 0.0 },
                        tracked: true,
                        ..HandSample::default()
                    },
                    HandSample {
                        position: [0.4, 0.4, 0.3],
                        tracked: true,
                        ..HandSample::default()
                    },
                ],
            }
        })
        .collect();
    Trace::new(samples).expect("a valid script")
}

fn write_trace(path: &Path, trace: &Trace) {
    let mut bytes = Vec::new();
    trace.write(&mut bytes).expect("write to memory");
    std::fs::write(path, bytes).expect("write trace");
}

fn read_trace(path: &Path) -> Trace {
    let f = std::fs::File::open(path).expect("open trace");
    Trace::parse(std::io::BufReader::new(f)).expect("a valid trace")
}

#[cfg(not(feature = "openvr"))]
#[test]
fn openvr_without_the_feature_says_how_to_build_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("t.jsonl");
    let o = clothtool(&["record", "--openvr", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("built without the `openvr` feature"), "{e}");
    assert!(e.contains("cargo build --release --features openvr"), "{e}");
    assert_eq!(names(dir.path()), Vec::<String>::new(), "nothing written");
}

/// With the feature, on a machine without SteamVR (CI), the constructor's error, not a
/// panic.
#[cfg(feature = "openvr")]
#[test]
fn openvr_without_steamvr_is_a_clear_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("t.jsonl");
    let o = clothtool(&["record", "--openvr", "--out", s(&out)]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("--openvr: no VR runtime:"), "{e}");
    assert!(e.contains("SteamVR"), "{e}");
    assert!(!e.contains("panicked"), "{e}");
    assert_eq!(names(dir.path()), Vec::<String>::new(), "nothing written");
}

#[test]
fn options_are_checked_before_anything_starts() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in.jsonl");
    write_trace(&input, &script(5));
    let out = dir.path().join("t.jsonl");
    let (i, o) = (s(&input), s(&out));
    for (args, want) in [
        (vec!["record", "--out", o], "--openvr"),
        (
            vec!["record", "--openvr", "--replay", i, "--out", o],
            "cannot be used with",
        ),
        (
            vec!["record", "--replay", i, "--out", o, "--rate", "0"],
            "--rate",
        ),
        (
            vec!["record", "--replay", i, "--out", o, "--rate", "NaN"],
            "--rate",
        ),
        (
            vec!["record", "--replay", i, "--out", o, "--rate", "5000"],
            "--rate",
        ),
        (
            vec!["record", "--replay", i, "--out", o, "--duration=-1"],
            "--duration",
        ),
        (
            vec!["record", "--replay", i, "--out", o, "--scene", "napkin"],
            "--simulate",
        ),
        (
            vec![
                "record",
                "--openvr",
                "--out",
                o,
                "--calibrate-tracker",
                "3",
                "--tracker-at",
                "1,2",
            ],
            "--tracker-at",
        ),
        (
            vec![
                "record",
                "--openvr",
                "--out",
                o,
                "--calibrate-tracker",
                "3",
                "--tracker-yaw",
                "inf",
            ],
            "--tracker-yaw",
        ),
        (
            vec!["record", "--openvr", "--out", o, "--tracker-at", "0,0,0"],
            "--calibrate-tracker",
        ),
        (
            vec![
                "record",
                "--openvr",
                "--out",
                o,
                "--calibrate-tracker",
                "3",
                "--table-height",
                "0.7",
            ],
            "cannot be used with",
        ),
    ] {
        let r = clothtool(&args);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {}", stderr(&r));
        assert!(stderr(&r).contains(want), "{args:?}: {}", stderr(&r));
    }
    assert_eq!(names(dir.path()), ["in.jsonl"], "nothing written");
}

#[test]
fn outputs_are_neither_the_input_nor_each_other() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in.jsonl");
    write_trace(&input, &script(5));
    let before = std::fs::read(&input).expect("read");
    let spelled = dir.path().join(".").join("in.jsonl");
    let r = clothtool(&["record", "--replay", s(&input), "--out", s(&spelled)]);
    assert_eq!(r.status.code(), Some(1));
    assert!(
        stderr(&r).contains("refusing to overwrite an input"),
        "{}",
        stderr(&r)
    );
    let out = dir.path().join("t.jsonl");
    let r = clothtool(&[
        "record",
        "--replay",
        s(&input),
        "--out",
        s(&out),
        "--simulate",
        s(&out),
    ]);
    assert_eq!(r.status.code(), Some(1));
    assert!(stderr(&r).contains("are the same file"), "{}", stderr(&r));
    assert_eq!(std::fs::read(&input).expect("read"), before);
    assert_eq!(names(dir.path()), ["in.jsonl"]);
}

/// A replayed trace comes out as it went in (it is in the table frame already), and
/// `--simulate` gives the recording `clothtool simulate --trace` gives.
#[test]
fn replay_records_the_trace_and_simulates_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in.jsonl");
    let script = script(40);
    write_trace(&input, &script);
    let out = dir.path().join("t.jsonl");
    let rec = dir.path().join("rec.xml");
    let r = clothtool(&[
        "record",
        "--replay",
        s(&input),
        "--rate",
        "500",
        "--out",
        s(&out),
        "--simulate",
        s(&rec),
    ]);
    assert!(r.status.success(), "{}", stderr(&r));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        stdout.contains("40 samples, 0.390 s (the input ended)"),
        "{stdout}"
    );
    let got = read_trace(&out);
    assert_eq!(got.samples().len(), 40);
    for (a, b) in got.samples().iter().zip(script.samples()) {
        assert_eq!(a.t_ns, b.t_ns);
        for (ha, hb) in a.hands.iter().zip(&b.hands) {
            // The identity calibration maps values exactly; the JSON round trip is exact
            // for f32 (shortest round-trip formatting).
            assert_eq!(ha.position, hb.position);
            assert_eq!(ha.trigger, hb.trigger);
            let d = ha
                .orientation
                .iter()
                .zip(&hb.orientation)
                .map(|(x, y)| (x - y).abs());
            assert!(d.fold(0.0, f32::max) <= 1e-7);
        }
    }
    // The same as simulating the written trace directly.
    let direct = dir.path().join("direct.xml");
    let r = clothtool(&["simulate", "--trace", s(&out), "--out", s(&direct)]);
    assert!(r.status.success(), "{}", stderr(&r));
    let frames = |p: &Path| -> Vec<dataset::Frame> {
        dataset::open(p, &dataset::ReadOptions::default())
            .expect("open recording")
            .map(|f| f.expect("valid frame"))
            .collect()
    };
    let (a, b) = (frames(&rec), frames(&direct));
    // 0.39 s at 10 Hz: frames 0 to 0.4 s (the last step rounded up to a frame).
    assert_eq!(a.len(), 5);
    assert_eq!(a, b);
    let v = clothtool(&["validate", s(&rec)]);
    assert!(v.status.success(), "{}", stderr(&v));
}

/// Ctrl-C during a recording stops it and writes every sample so far; the exit code is 0
/// (that is how a recording without --duration ends) and no temporary file stays.
#[cfg(unix)]
#[test]
fn ctrl_c_writes_what_was_recorded() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in.jsonl");
    write_trace(&input, &script(100_000));
    let out = dir.path().join("t.jsonl");
    let child = Command::new(BIN)
        .args([
            "record",
            "--replay",
            s(&input),
            "--rate",
            "100",
            "--out",
            s(&out),
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn");
    // The temporary output is created before the first poll.
    let start = Instant::now();
    while names(dir.path()).len() < 2 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no temporary output appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    let o = child.wait_with_output().expect("wait");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("stopping: writing the trace"),
        "{}",
        stderr(&o)
    );
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("(stopped by Ctrl-C)"), "{stdout}");
    let n = read_trace(&out).samples().len();
    // About 0.5 s at 100 Hz; a loaded machine polls fewer, never the whole script.
    assert!((5..10_000).contains(&n), "{n} samples");
    assert_eq!(names(dir.path()), ["in.jsonl", "t.jsonl"]);
}

/// The recorder loop with a scripted y-up input: calibrated poses, the duration, and the
/// stop flag, written atomically.
#[test]
fn the_recorder_writes_calibrated_samples_atomically() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("t.jsonl");
    // A y-up script: the left hand 0.8 m above SteamVR's floor, 0.3 m ahead (-z).
    let mut samples = script(50).into_samples();
    for smp in &mut samples {
        smp.hands[0].position = [0.1, 0.8, -0.3];
        smp.hands[0].orientation = pose::IDENTITY;
    }
    let mut input =
        ScriptedInput::new(Trace::new(samples).expect("valid")).with_up(TrackingUp::OpenVrY);
    let opts = RecordOptions {
        rate_hz: 100.0,
        duration_s: Some(0.2),
        calibration: Calibration {
            up: TrackingUp::Z,
            to_table: RigidTransform::new([0.0, 0.0, -0.75], pose::IDENTITY),
        },
        pacing: Pacing::Unpaced,
    };
    let done = record_trace(&mut input, opts, &AtomicBool::new(false), &out).expect("recorded");
    assert_eq!((done.samples, done.stop), (21, StopReason::Duration));
    let t = read_trace(&out);
    let h = t.samples()[7].hands[0];
    let want = [0.1, 0.3, 0.05];
    assert!(
        h.position
            .iter()
            .zip(&want)
            .all(|(a, b)| (a - b).abs() < 1e-6),
        "{:?}",
        h.position
    );
    // Level and pointing along -z in SteamVR is pointing along +y on the table.
    let fwd = RigidTransform::new([0.0; 3], h.orientation).apply_point([0.0, 0.0, -1.0]);
    assert!((fwd[1] - 1.0).abs() < 1e-6, "{fwd:?}");

    // A raised stop flag before the first poll: no samples, so nothing is written and the
    // old file stays as it was.
    let before = std::fs::read(&out).expect("read");
    let e = record_trace(
        &mut ScriptedInput::new(script(5)),
        RecordOptions {
            pacing: Pacing::Unpaced,
            ..RecordOptions::default()
        },
        &AtomicBool::new(true),
        &out,
    )
    .expect_err("no samples");
    assert!(matches!(e, RecordError::Empty { polls: 0, .. }), "{e}");
    assert_eq!(std::fs::read(&out).expect("read"), before);
    assert_eq!(names(dir.path()), ["t.jsonl"], "no temporary left");

    // A directory that does not exist is reported before polling.
    let mut input = ScriptedInput::new(script(5));
    let e = record_trace(
        &mut input,
        RecordOptions::default(),
        &AtomicBool::new(false),
        &dir.path().join("missing").join("t.jsonl"),
    )
    .expect_err("no directory");
    assert!(matches!(e, RecordError::Io { .. }), "{e}");
    assert!(e.to_string().contains("missing"), "{e}");
    assert_eq!(input.polled(), 0);
}
