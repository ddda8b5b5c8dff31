//! Finding recordings: files are taken as given, directories are walked recursively
//! for `.xml` and `.mcap` files, and the result is sorted so every run sees the same order.

use std::path::{Path, PathBuf};

use dataset::Format;

/// Expands `inputs` (files or directories) into a sorted, de-duplicated list of
/// recording files.
///
/// # Errors
/// If an input does not exist, or a directory cannot be listed (the message names it).
pub fn collect_recordings(inputs: &[PathBuf]) -> std::io::Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    for input in inputs {
        let meta = std::fs::metadata(input)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", input.display())))?;
        if meta.is_dir() {
            walk(input, &mut out)?;
        } else {
            out.push(input.clone());
        }
    }
    out.sort();
    out.dedup();
    Ok(out)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", dir.display())))?;
    for entry in entries {
        let entry = entry?;
        let path = entry.path();
        let name = entry.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue; // hidden files, including our own in-flight temporary outputs
        }
        if entry.file_type()?.is_dir() {
            walk(&path, out)?;
        } else if Format::is_recording(&path) {
            out.push(path);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walks_directories_sorted_and_skips_other_files() {
        let dir = tempfile::tempdir().expect("tempdir");
        let sub = dir.path().join("b");
        std::fs::create_dir(&sub).expect("mkdir");
        for p in ["z.xml", "a.mcap", "notes.txt", ".hidden.xml"] {
            std::fs::write(dir.path().join(p), b"").expect("write");
        }
        std::fs::write(sub.join("m.XML"), b"").expect("write");
        let got = collect_recordings(&[dir.path().to_path_buf()]).expect("walk");
        let names: Vec<String> = got
            .iter()
            .map(|p| {
                p.strip_prefix(dir.path())
                    .expect("prefix")
                    .display()
                    .to_string()
            })
            .collect();
        assert_eq!(names, ["a.mcap", "b/m.XML", "z.xml"]);
    }

    #[test]
    fn missing_input_names_the_path() {
        let err = collect_recordings(&[PathBuf::from("/no/such/dir")]).expect_err("missing");
        assert!(err.to_string().contains("/no/such/dir"), "{err}");
    }
}
