//! Issue 11 item 7: every numeric option of every command, given NaN, infinities, negative
//! or huge values, ends in a clean usage error naming the option, never a panic.
//! (`simulate --builtin corner-fold --seed 3 --max-offset NaN` panicked in
//! `Scene::initial_state`; `--max-offset=-5` was accepted.)

use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_clothtool");

const BAD: [&str; 8] = [
    "NaN",
    "inf",
    "-inf",
    "-5",
    "1e300",
    "18446744073709551615",
    "99999999999999999999999",
    "1e12",
];

/// (arguments before the option, option, values that are valid for it and so skipped).
fn cases() -> Vec<(Vec<&'static str>, &'static str, Vec<&'static str>)> {
    let sim = vec!["simulate", "--builtin", "corner-fold", "--out", "never.xml"];
    let mut seeded = sim.clone();
    seeded.extend(["--seed", "3"]);
    let extract = vec!["extract-dgli", "never.xml", "-o", "never.npy"];
    let render = vec!["render", "never.xml", "--out", "never.gif"];
    vec![
        (vec!["info", "never.xml"], "--threads", vec![]),
        (sim.clone(), "--rate", vec![]),
        (sim.clone(), "--duration", vec![]),
        (sim.clone(), "--seed", vec!["18446744073709551615"]),
        (seeded, "--max-offset", vec![]),
        (sim.clone(), "--substeps", vec![]),
        (sim.clone(), "--iterations", vec![]),
        (sim, "--repetition", vec![]),
        (extract.clone(), "--eps", vec![]),
        (extract.clone(), "--offset", vec![]),
        (extract, "--image-size", vec![]),
        (render.clone(), "--every", vec![]),
        (render, "--size", vec![]),
        (
            vec!["demo", "--out", "never"],
            "--seed",
            vec!["18446744073709551615"],
        ),
    ]
}

#[test]
fn bad_numbers_are_usage_errors_naming_the_option() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut checked = 0;
    for (prefix, option, valid) in cases() {
        for value in BAD.iter().filter(|v| !valid.contains(v)) {
            let value = if option == "--size" {
                format!("{value}x{value}")
            } else {
                (*value).to_owned()
            };
            let arg = format!("{option}={value}");
            let out = Command::new(BIN)
                .args(&prefix)
                .arg(&arg)
                .current_dir(dir.path())
                .output()
                .expect("run");
            let err = String::from_utf8_lossy(&out.stderr);
            assert_eq!(out.status.code(), Some(2), "{prefix:?} {arg}: {err}");
            assert!(err.contains(option), "{prefix:?} {arg}: {err}");
            assert!(!err.contains("panicked"), "{prefix:?} {arg}: {err}");
            checked += 1;
        }
    }
    assert!(checked > 100, "{checked} cases");
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("ls").count(),
        0,
        "nothing was written"
    );
}
