//! `clothtool convert`: XML -> MCAP -> XML is byte-identical, directories are mirrored,
//! bad inputs are named and make the exit code 1, and info/validate read MCAP.

use std::path::Path;
use std::process::{Command, Output};

fn clothtool(args: &[&std::ffi::OsStr]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("run clothtool")
}

fn run(args: &[&Path]) -> Output {
    let args: Vec<&std::ffi::OsStr> = args.iter().map(|p| p.as_os_str()).collect();
    clothtool(&args)
}

/// The XML recording of `clothtool demo` (a simulated corner fold), made once per run.
fn demo_xml() -> std::path::PathBuf {
    static DEMO: std::sync::OnceLock<tempfile::TempDir> = std::sync::OnceLock::new();
    let dir = DEMO.get_or_init(|| {
        let dir = tempfile::tempdir().expect("tempdir");
        let out = run(&[
            Path::new("demo"),
            Path::new("--recording-only"),
            Path::new("--out"),
            dir.path(),
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        dir
    });
    dir.path().join("corner_fold.xml")
}

#[test]
fn xml_to_mcap_and_back_is_byte_identical() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let xml = demo_xml();
    let mcap = tmp.path().join("fold.mcap");
    let back = tmp.path().join("back.xml");
    let out = run(&[Path::new("convert"), &xml, &mcap]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let (xml_len, mcap_len) = (
        std::fs::metadata(&xml).expect("xml").len(),
        std::fs::metadata(&mcap).expect("mcap").len(),
    );
    // Simulated positions use every mantissa bit, so the lossless channel cannot shrink
    // them much (about 8.7x today): this guards against regressions, it is not the target.
    assert!(
        mcap_len * 5 <= xml_len,
        "MCAP {mcap_len} bytes vs XML {xml_len}"
    );
    let out = run(&[Path::new("convert"), &mcap, &back]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(&xml).expect("xml"),
        std::fs::read(&back).expect("back")
    );

    let info = run(&[Path::new("info"), &mcap]);
    let text = String::from_utf8_lossy(&info.stdout);
    assert!(info.status.success() && text.contains("mcap"), "{text}");
    let valid = run(&[Path::new("validate"), &mcap]);
    assert!(
        valid.status.success(),
        "{}",
        String::from_utf8_lossy(&valid.stdout)
    );
}

#[test]
fn directories_are_mirrored_and_failures_named() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let xml = demo_xml();
    let input = tmp.path().join("in");
    std::fs::create_dir_all(input.join("sub")).expect("mkdir");
    std::fs::copy(&xml, input.join("sub/a.xml")).expect("copy");
    std::fs::copy(&xml, input.join("b.xml")).expect("copy");
    std::fs::write(input.join("broken.xml"), b"<recording").expect("write");
    let output = tmp.path().join("out");
    let out = run(&[Path::new("convert"), &input, &output]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("broken.xml"), "{stderr}");
    assert!(output.join("sub/a.mcap").is_file());
    assert!(output.join("b.mcap").is_file());
    assert!(
        !output.join("broken.mcap").exists(),
        "failed outputs never appear"
    );
    let leftovers: Vec<_> = std::fs::read_dir(&output)
        .expect("ls")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");

    // And back again, MCAP directory -> XML directory.
    let again = tmp.path().join("again");
    let out = run(&[Path::new("convert"), &output, &again]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        std::fs::read(again.join("sub/a.xml")).expect("a"),
        std::fs::read(&xml).expect("xml")
    );
}

#[test]
fn bad_outputs_are_refused() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let xml = demo_xml();
    let out = run(&[Path::new("convert"), &xml, &tmp.path().join("x.txt")]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("x.txt"));
    let out = run(&[Path::new("convert"), &xml, &xml]);
    assert_eq!(out.status.code(), Some(1));
}
