//! Issue 11 item 9: an interrupted run (SIGINT or SIGTERM) leaves no temporary files, and
//! the next run removes stale temporaries that a killed run left, only ours and only old.
//! Before, `.NAME.XXXXXX.tmp` files of up to 400 MB stayed behind after 8 of 18 interrupts.

#![cfg(unix)]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

const BIN: &str = env!("CARGO_BIN_EXE_clothtool");

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .expect("ls")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Starts a long simulation into `dir`, waits until its temporary output exists, sends
/// `signal`, and returns the exit code.
fn interrupt(dir: &Path, signal: &str) -> Option<i32> {
    let mut child = Command::new(BIN)
        .args(["simulate", "--duration", "3000", "--out"])
        .arg(dir.join("long.xml"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let start = Instant::now();
    while names(dir).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no temporary file appeared"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    // Let it write for a moment: the temporary is live and growing.
    std::thread::sleep(Duration::from_millis(300));
    let status = Command::new("kill")
        .args([signal, &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(status.success());
    child.wait().expect("wait").code()
}

#[test]
fn sigint_and_sigterm_remove_the_temporary_output() {
    for signal in ["-INT", "-TERM"] {
        let dir = tempfile::tempdir().expect("tempdir");
        let code = interrupt(dir.path(), signal);
        assert_eq!(code, Some(130), "{signal}");
        assert_eq!(names(dir.path()), Vec::<String>::new(), "{signal}");
    }
}

#[test]
fn the_next_run_sweeps_stale_temporaries_but_nothing_else() {
    let dir = tempfile::tempdir().expect("tempdir");
    let d = dir.path();
    let old = SystemTime::now() - Duration::from_secs(3600);
    let make = |name: &str, mtime: SystemTime| {
        let f = std::fs::File::create(d.join(name)).expect("create");
        f.set_modified(mtime).expect("mtime");
    };
    // A killed run's temporary (its process, 4e9, cannot exist), a recent one, and a user's
    // files that only look similar.
    make(".rec.xml.clothtool-4000000000-AbC123.tmp", old);
    make(
        ".other.xml.clothtool-4000000000-XyZ789.tmp",
        SystemTime::now(),
    );
    make(".rec.xml.tmp", old);
    make("notes.clothtool-1-a.tmp", old);
    let o = Command::new(BIN)
        .args(["simulate", "--duration", "0.5", "--out"])
        .arg(d.join("rec.xml"))
        .output()
        .expect("run");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        names(d),
        [
            ".other.xml.clothtool-4000000000-XyZ789.tmp",
            ".rec.xml.tmp",
            "notes.clothtool-1-a.tmp",
            "rec.xml"
        ]
    );
}
