//! Issue 11, items 2, 3, 4 and 6: no command writes over one of its inputs or writes two
//! outputs to one file, however the paths are spelled; directory `convert` refuses colliding
//! output names before any work; `extract-dgli` commits its table and file list together and
//! escapes the names in the list.
//!
//! Before the fix, `convert p.xml ./p.xml` and `convert p.xml /abs/p.xml` replaced the input
//! (the guard compared strings), `x.xml` + `x.mcap` converted `--to mcap` both went to
//! `out/x.mcap` (one silently lost), `simulate --trace t.jsonl --out t.jsonl` overwrote the
//! trace, and a newline in a file name shifted every later id in `OUT.files.txt`.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use clothtool::procedural::{CornerFoldParams, corner_fold};

fn clothtool(args: &[&std::ffi::OsStr], cwd: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .current_dir(cwd)
        .output()
        .expect("run clothtool")
}

fn run(cwd: &Path, args: &[&str]) -> Output {
    let args: Vec<&std::ffi::OsStr> = args.iter().map(std::ffi::OsStr::new).collect();
    clothtool(&args, cwd)
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

/// A small procedural recording (8x8 cloth) at `path`; returns its bytes.
fn recording(path: &Path) -> Vec<u8> {
    recording_sized(path, 8)
}

/// A procedural recording with `side` x `side` particles (another side, another
/// recording: not a copy of the 8 x 8 one in the other format).
fn recording_sized(path: &Path, side: u32) -> Vec<u8> {
    let rec = corner_fold(&CornerFoldParams {
        side_particles: side,
        ..CornerFoldParams::default()
    });
    dataset::write(path, &rec).expect("write recording");
    std::fs::read(path).expect("read back")
}

/// Asserts a refusal (exit 1, message containing every `needle`) and that nothing changed.
fn refused(o: &Output, needles: &[&str]) {
    assert_eq!(o.status.code(), Some(1), "{}", stderr(o));
    let err = stderr(o);
    for n in needles {
        assert!(err.contains(n), "{n:?} not in: {err}");
    }
}

#[test]
fn convert_refuses_its_input_under_any_spelling() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("p.xml");
    let before = recording(&p);
    let abs = s(&p).to_owned();
    let mut spellings = vec![
        "./p.xml".to_owned(),
        abs.clone(),
        format!("{}/sub/../p.xml", s(dir.path())),
    ];
    std::fs::create_dir(dir.path().join("sub")).expect("mkdir");
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&p, dir.path().join("link.xml")).expect("symlink");
        std::fs::hard_link(&p, dir.path().join("hard.xml")).expect("hard link");
        spellings.push("link.xml".into());
        spellings.push("hard.xml".into());
    }
    for out in &spellings {
        let o = run(dir.path(), &["convert", "p.xml", out]);
        refused(&o, &["refusing to overwrite an input"]);
        assert_eq!(std::fs::read(&p).expect("p"), before, "convert p.xml {out}");
    }
    // A real output next to it still works.
    let o = run(dir.path(), &["convert", "p.xml", "./q.mcap"]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn directory_convert_refuses_colliding_names_before_any_work() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in");
    std::fs::create_dir(&input).expect("mkdir");
    recording(&input.join("x.xml"));
    // A different recording that shares the stem: both are read (the same recording in
    // both formats would be converted once, from the MCAP copy).
    recording_sized(&input.join("x.mcap"), 6);
    recording(&input.join("y.xml"));
    let out = dir.path().join("out");
    let o = run(dir.path(), &["convert", "in", "out", "--to", "mcap"]);
    refused(&o, &["x.xml", "x.mcap", "would both be written"]);
    assert!(!out.exists(), "nothing was written before the check");
}

#[test]
fn directory_convert_in_place_refuses_to_overwrite_inputs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("in");
    std::fs::create_dir(&input).expect("mkdir");
    let xml = recording(&input.join("x.xml"));
    // x.xml -> in/x.mcap, which is itself an input.
    let mcap_path = input.join("x.mcap");
    recording(&mcap_path);
    let mcap = std::fs::read(&mcap_path).expect("mcap");
    let o = run(dir.path(), &["convert", "in", "./in"]);
    refused(&o, &["refusing to overwrite an input"]);
    assert_eq!(std::fs::read(input.join("x.xml")).expect("x.xml"), xml);
    assert_eq!(std::fs::read(&mcap_path).expect("x.mcap"), mcap);
}

#[test]
fn an_output_directory_inside_the_input_is_not_read_as_input() {
    let dir = tempfile::tempdir().expect("tempdir");
    let input = dir.path().join("data");
    std::fs::create_dir(&input).expect("mkdir");
    recording(&input.join("a.xml"));
    for _ in 0..2 {
        let o = run(dir.path(), &["convert", "data", "data/out"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(text.contains("converted 1 file(s)"), "{text}");
    }
    assert!(input.join("out/a.mcap").exists());
    assert!(
        !input.join("out/out").exists(),
        "outputs were converted again"
    );
}

#[test]
fn simulate_refuses_to_overwrite_its_trace_or_write_one_file_twice() {
    let dir = tempfile::tempdir().expect("tempdir");
    let trace = dir.path().join("t.jsonl");
    let text = "{\"t\": 0, \"left\": {\"pos\": [0, 0, 0.3]}}\n{\"t\": 0.2, \"left\": {\"pos\": [0, 0, 0.3]}}\n";
    std::fs::write(&trace, text).expect("trace");
    let o = run(
        dir.path(),
        &["simulate", "--trace", "t.jsonl", "--out", "./t.jsonl"],
    );
    refused(&o, &["--out", "--trace"]);
    assert_eq!(std::fs::read_to_string(&trace).expect("trace"), text);

    let o = run(
        dir.path(),
        &[
            "simulate",
            "--builtin",
            "corner-fold",
            "--save-trace",
            "s.xml",
            "--out",
            "./s.xml",
        ],
    );
    refused(&o, &["--out", "--save-trace", "same file"]);
    assert!(!dir.path().join("s.xml").exists());

    let scene = dir.path().join("scene.toml");
    std::fs::write(&scene, "name = \"n\"\n").expect("scene");
    let o = run(
        dir.path(),
        &["simulate", "--scene", "scene.toml", "--out", "scene.toml"],
    );
    refused(&o, &["--scene"]);
    assert_eq!(
        std::fs::read_to_string(&scene).expect("scene"),
        "name = \"n\"\n"
    );
}

#[test]
fn extract_dgli_and_render_refuse_their_inputs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("p.xml");
    let before = recording(&p);
    let o = run(dir.path(), &["extract-dgli", "p.xml", "-o", "./p.xml"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(&p).expect("p"), before);
    // An input named like the file list of the output.
    let list = dir.path().join("f.npy.files.txt");
    std::fs::copy(&p, &list).expect("copy");
    let o = run(
        dir.path(),
        &["extract-dgli", "p.xml", "f.npy.files.txt", "-o", "./f.npy"],
    );
    refused(&o, &["the file list", "is also input"]);
    assert_eq!(std::fs::read(&list).expect("list"), before);
    assert!(!dir.path().join("f.npy").exists());

    let o = run(dir.path(), &["render", "p.xml", "--out", "./p.xml"]);
    refused(&o, &["--out", "INPUT"]);
    assert_eq!(std::fs::read(&p).expect("p"), before);
}

/// Reverses the list's escaping (the Rust twin of Python's `codecs.escape_decode`).
fn unescape(line: &str) -> Vec<u8> {
    let b = line.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'\\' {
            match b[i + 1] {
                b'n' => out.push(b'\n'),
                b'r' => out.push(b'\r'),
                b't' => out.push(b'\t'),
                b'\\' => out.push(b'\\'),
                b'x' => {
                    let hex = std::str::from_utf8(&b[i + 2..i + 4]).expect("hex");
                    out.push(u8::from_str_radix(hex, 16).expect("hex"));
                    i += 2;
                }
                other => panic!("unknown escape {other}"),
            }
            i += 2;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    out
}

#[cfg(unix)]
#[test]
fn file_list_names_cannot_shift_ids_and_the_list_records_its_table() {
    use std::os::unix::ffi::OsStrExt;
    let dir = tempfile::tempdir().expect("tempdir");
    let data = dir.path().join("data");
    std::fs::create_dir(&data).expect("mkdir");
    let names: [&[u8]; 4] = [b"a\nb.xml", b"b\xff.xml", b"c\\n.xml", b"d.xml"];
    for n in names {
        recording(&data.join(std::ffi::OsStr::from_bytes(n)));
    }
    let out = dir.path().join("f.npy");
    let o = run(dir.path(), &["extract-dgli", "data", "-o", s(&out)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let list = std::fs::read_to_string(dir.path().join("f.npy.files.txt")).expect("list");
    let lines: Vec<&str> = list.lines().collect();
    assert_eq!(lines.len(), names.len() + 1, "{list:?}");
    let mut want: Vec<Vec<u8>> = names
        .iter()
        .map(|n| {
            Path::new("data")
                .join(std::ffi::OsStr::from_bytes(n))
                .as_os_str()
                .as_bytes()
                .to_vec()
        })
        .collect();
    want.sort();
    for (k, w) in want.iter().enumerate() {
        assert_eq!(&unescape(lines[k]), w, "line {k}: {}", lines[k]);
    }
    // The trailer pairs the list with this table: its size and FNV-1a hash.
    let table = std::fs::read(&out).expect("table");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in &table {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    assert_eq!(
        lines[names.len()],
        format!("# table f.npy: {} bytes, fnv1a64 {h:016x}", table.len())
    );
}

#[test]
fn extract_dgli_changes_neither_output_when_one_cannot_be_committed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let p = dir.path().join("p.xml");
    recording(&p);
    let out = dir.path().join("f.npy");
    std::fs::write(&out, b"old table").expect("seed");
    // The list's target is a non-empty directory, so its rename fails after both
    // temporaries are complete.
    let list = dir.path().join("f.npy.files.txt");
    std::fs::create_dir(&list).expect("mkdir");
    std::fs::write(list.join("keep"), b"x").expect("seed");
    let o = run(dir.path(), &["extract-dgli", "p.xml", "-o", "f.npy"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(&out).expect("table"), b"old table");
    let left: Vec<PathBuf> = std::fs::read_dir(dir.path())
        .expect("ls")
        .map(|e| e.expect("entry").path())
        .collect();
    assert_eq!(left.len(), 3, "no temporaries left: {left:?}");

    // Now the table's rename fails (second in order): the list written first is rolled back.
    std::fs::remove_dir_all(&list).expect("rm");
    std::fs::write(&list, b"old list").expect("seed");
    std::fs::remove_file(&out).expect("rm");
    std::fs::create_dir(&out).expect("mkdir");
    std::fs::write(out.join("keep"), b"x").expect("seed");
    let o = run(dir.path(), &["extract-dgli", "p.xml", "-o", "f.npy"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert_eq!(std::fs::read(&list).expect("list"), b"old list");
    assert_eq!(std::fs::read_dir(dir.path()).expect("ls").count(), 3);
}
