//! Issue 12 §3: `clothtool check` measures the last frame of every released interval and
//! compares it with the intended label's signatures; a fold labelled as another state
//! fails (exit code 1).

use std::path::Path;
use std::process::{Command, Output};

fn clothtool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

#[test]
fn check_reports_each_interval_and_fails_a_wrong_label() {
    let dir = tempfile::tempdir().expect("tempdir");
    let good = dir.path().join("corner.xml");
    let wrong = dir.path().join("labelled_half.mcap");
    for (out, path) in [(&good, "FL,FO_1C"), (&wrong, "FL,FO_H")] {
        let o = clothtool(&[
            "simulate",
            "--builtin",
            "corner-fold",
            "--path",
            path,
            "--out",
            s(out),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let o = clothtool(&["check", "--json", s(&good)]);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let intervals = v[0]["intervals"].as_array().expect("intervals");
    assert_eq!(intervals.len(), 2);
    assert_eq!(intervals[0]["intended"], "FL");
    assert_eq!(intervals[1]["intended"], "FO_1C");
    assert!(intervals.iter().all(|i| i["reached"] == true), "{v}");

    // The same fold labelled FO_H: its footprint is far from a half fold's 0.5.
    let o = clothtool(&["check", s(&wrong)]);
    assert_eq!(o.status.code(), Some(1));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("FO_H") && text.contains("NOT reached: footprint"),
        "{text}"
    );
}
