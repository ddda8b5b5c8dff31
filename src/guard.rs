//! Output guards: no command may write over one of its inputs or write two of its outputs
//! to the same file, however the paths are spelled.
//!
//! Two paths name the same file when their canonical forms are equal (`./p.xml`,
//! `/abs/p.xml`, `dir/../p.xml`, a symlink to `p.xml`), or when both exist and share a file
//! identity (device and inode on Unix, so a hard link counts too). A path that does not exist
//! yet is compared by its canonical parent directory plus its file name.
//!
//! ```
//! use clothtool::guard::{Role, check_outputs};
//! let dir = tempfile::tempdir()?;
//! let input = dir.path().join("p.xml");
//! std::fs::write(&input, b"<x/>")?;
//! let spelled = dir.path().join(".").join("p.xml");
//! let err = check_outputs(&[Role::new("INPUT", &input)], &[Role::new("OUTPUT", &spelled)])
//!     .unwrap_err();
//! assert!(err.to_string().contains("is also INPUT"));
//! # Ok::<(), std::io::Error>(())
//! ```

use std::collections::HashMap;
use std::ffi::OsString;
use std::path::{Component, Path, PathBuf};

use same_file::Handle;

/// A path with the name of the role it plays (a CLI option, "input", ...), for messages.
#[derive(Debug, Clone, Copy)]
pub struct Role<'a> {
    /// What the path is (the caller's words: `--out`, `INPUT`, `the file list`).
    pub name: &'a str,
    /// The path as given.
    pub path: &'a Path,
}

impl<'a> Role<'a> {
    /// A named path.
    pub fn new(name: &'a str, path: &'a Path) -> Self {
        Self { name, path }
    }
}

/// Why a set of outputs is refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum GuardError {
    /// An output is (another spelling of) an input.
    #[error("{output_role} {} is also {input_role} {}: refusing to overwrite an input", output.display(), input.display())]
    OutputIsInput {
        /// The output's role.
        output_role: String,
        /// The output path as given.
        output: PathBuf,
        /// The input's role.
        input_role: String,
        /// The input path as given.
        input: PathBuf,
    },
    /// Two outputs are the same file.
    #[error("{first_role} {} and {second_role} {} are the same file", first.display(), second.display())]
    SameOutput {
        /// The first output's role.
        first_role: String,
        /// The first output.
        first: PathBuf,
        /// The second output's role.
        second_role: String,
        /// The second output.
        second: PathBuf,
    },
    /// Two inputs of a directory job map to one output.
    #[error("{} and {} would both be written to {}; rename one or convert with --to", first_input.display(), second_input.display(), output.display())]
    Collision {
        /// The output both inputs map to.
        output: PathBuf,
        /// The first input (in sorted order).
        first_input: PathBuf,
        /// The second input.
        second_input: PathBuf,
    },
}

/// A key that is equal for two spellings of one path: the canonical path, or for a path that
/// does not exist yet, its longest existing ancestor canonicalised plus the rest, with `.`
/// and `..` resolved lexically.
pub fn path_key(path: &Path) -> PathBuf {
    let absolute = if path.is_absolute() {
        path.to_path_buf()
    } else {
        std::env::current_dir()
            .map(|d| d.join(path))
            .unwrap_or_else(|_| path.to_path_buf())
    };
    if let Ok(c) = absolute.canonicalize() {
        return c;
    }
    // Walk up to an existing ancestor, then re-append the missing tail.
    let mut tail: Vec<OsString> = Vec::new();
    let mut cur = absolute.as_path();
    loop {
        if let Ok(c) = cur.canonicalize() {
            let mut out = c;
            for t in tail.iter().rev() {
                out.push(t);
            }
            return lexical(&out);
        }
        match (cur.parent(), cur.file_name()) {
            (Some(parent), Some(name)) => {
                tail.push(name.to_os_string());
                cur = parent;
            }
            _ => return lexical(&absolute),
        }
    }
}

/// `.` and `..` removed without touching the file system (only used for the missing tail).
fn lexical(p: &Path) -> PathBuf {
    let mut out = PathBuf::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            other => out.push(other.as_os_str()),
        }
    }
    out
}

/// Whether `a` and `b` name the same file (see the module docs).
pub fn same_file(a: &Path, b: &Path) -> bool {
    if path_key(a) == path_key(b) {
        return true;
    }
    match (Handle::from_path(a), Handle::from_path(b)) {
        (Ok(x), Ok(y)) => x == y,
        _ => false,
    }
}

/// Refuses `outputs` if one of them is one of `inputs`, or two of them are the same file.
///
/// Call it once per command, after every path is known and before any work starts.
///
/// # Errors
/// [`GuardError::OutputIsInput`] or [`GuardError::SameOutput`], naming both roles.
pub fn check_outputs(inputs: &[Role<'_>], outputs: &[Role<'_>]) -> Result<(), GuardError> {
    let input_keys: Vec<PathBuf> = inputs.iter().map(|r| path_key(r.path)).collect();
    let input_handles: Vec<Option<Handle>> = inputs
        .iter()
        .map(|r| Handle::from_path(r.path).ok())
        .collect();
    let mut seen: Vec<(PathBuf, Option<Handle>, &Role<'_>)> = Vec::new();
    for out in outputs {
        let key = path_key(out.path);
        let handle = Handle::from_path(out.path).ok();
        let hit = input_keys
            .iter()
            .zip(&input_handles)
            .position(|(k, h)| *k == key || matches!((h, &handle), (Some(a), Some(b)) if a == b));
        if let Some(i) = hit {
            return Err(GuardError::OutputIsInput {
                output_role: out.name.to_owned(),
                output: out.path.to_owned(),
                input_role: inputs[i].name.to_owned(),
                input: inputs[i].path.to_owned(),
            });
        }
        if let Some((_, _, first)) = seen
            .iter()
            .find(|(k, h, _)| *k == key || matches!((h, &handle), (Some(a), Some(b)) if a == b))
        {
            return Err(GuardError::SameOutput {
                first_role: first.name.to_owned(),
                first: first.path.to_owned(),
                second_role: out.name.to_owned(),
                second: out.path.to_owned(),
            });
        }
        seen.push((key, handle, out));
    }
    Ok(())
}

/// Checks the (input, output) pairs of a many-file job: no output is any job's input, and no
/// two inputs map to one output. Inputs must be existing files; the check runs before any
/// output is written, so a failure leaves everything untouched.
///
/// # Errors
/// [`GuardError::Collision`] naming both inputs, or [`GuardError::OutputIsInput`].
pub fn check_jobs(jobs: &[(PathBuf, PathBuf)]) -> Result<(), GuardError> {
    check_jobs_beside(jobs, &[])
}

/// [`check_jobs`], where `also_inputs` are files the job read or found but does not
/// convert (a copy of a recording skipped because another format holds it): no output
/// may be one of them either.
///
/// # Errors
/// As [`check_jobs`].
pub fn check_jobs_beside(
    jobs: &[(PathBuf, PathBuf)],
    also_inputs: &[PathBuf],
) -> Result<(), GuardError> {
    let mut by_output: HashMap<PathBuf, &Path> = HashMap::with_capacity(jobs.len());
    let mut inputs: HashMap<PathBuf, &Path> = HashMap::with_capacity(jobs.len());
    let mut input_ids: Vec<(Handle, &Path)> = Vec::new();
    for i in jobs.iter().map(|(i, _)| i).chain(also_inputs) {
        inputs.insert(path_key(i), i);
        if let Ok(h) = Handle::from_path(i) {
            input_ids.push((h, i));
        }
    }
    for (i, o) in jobs {
        let key = path_key(o);
        let hit = inputs.get(&key).copied().or_else(|| {
            let h = Handle::from_path(o).ok()?;
            input_ids.iter().find(|(x, _)| *x == h).map(|(_, p)| *p)
        });
        if let Some(input) = hit {
            return Err(GuardError::OutputIsInput {
                output_role: format!("the output of {}", i.display()),
                output: o.clone(),
                input_role: "the input".to_owned(),
                input: input.to_owned(),
            });
        }
        if let Some(first) = by_output.insert(key, i) {
            return Err(GuardError::Collision {
                output: o.clone(),
                first_input: first.to_owned(),
                second_input: i.clone(),
            });
        }
    }
    Ok(())
}

/// Whether `path` lies strictly inside the directory `dir` (both canonicalised), so that a
/// walk of `dir` would find it.
pub fn strictly_inside(path: &Path, dir: &Path) -> bool {
    let (p, d) = (path_key(path), path_key(dir));
    p != d && p.starts_with(&d)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setup() -> (tempfile::TempDir, PathBuf) {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("p.xml");
        std::fs::write(&p, b"data").expect("write");
        (dir, p)
    }

    fn refused(input: &Path, output: &Path) -> bool {
        matches!(
            check_outputs(&[Role::new("INPUT", input)], &[Role::new("OUTPUT", output)]),
            Err(GuardError::OutputIsInput { .. })
        )
    }

    #[test]
    fn spellings_of_one_file_are_refused() {
        let (dir, p) = setup();
        assert!(refused(&p, &dir.path().join(".").join("p.xml")));
        assert!(refused(&p, &dir.path().join("sub/../p.xml")));
        #[cfg(unix)]
        {
            let link = dir.path().join("link.xml");
            std::os::unix::fs::symlink(&p, &link).expect("symlink");
            assert!(refused(&p, &link));
            let hard = dir.path().join("hard.xml");
            std::fs::hard_link(&p, &hard).expect("hard link");
            assert!(refused(&p, &hard));
            assert!(refused(&hard, &p));
        }
        assert!(!refused(&p, &dir.path().join("q.xml")));
    }

    #[test]
    fn relative_and_absolute_spellings_match() {
        let (_dir, p) = setup();
        let cwd = std::env::current_dir().expect("cwd");
        // A relative spelling of the absolute path, through the root.
        let rel = pathdiff_like(&cwd, &p);
        assert_eq!(path_key(&rel), path_key(&p));
    }

    /// `../../..` up to the root from `from`, then `to`.
    fn pathdiff_like(from: &Path, to: &Path) -> PathBuf {
        let mut rel = PathBuf::new();
        for _ in from.components().skip(1) {
            rel.push("..");
        }
        rel.join(to.strip_prefix("/").unwrap_or(to))
    }

    #[test]
    fn two_outputs_on_one_file_are_refused() {
        let (dir, p) = setup();
        let out = dir.path().join("new/t.jsonl");
        let same = dir.path().join("new/./t.jsonl");
        let err = check_outputs(
            &[Role::new("INPUT", &p)],
            &[Role::new("--out", &out), Role::new("--save-trace", &same)],
        )
        .expect_err("same output");
        assert!(matches!(err, GuardError::SameOutput { .. }), "{err}");
        assert!(err.to_string().contains("--out") && err.to_string().contains("--save-trace"));
    }

    #[test]
    fn colliding_jobs_name_both_inputs() {
        let (dir, p) = setup();
        let q = dir.path().join("p.mcap");
        std::fs::write(&q, b"x").expect("write");
        let out = dir.path().join("out/p.mcap");
        let err = check_jobs(&[(q.clone(), out.clone()), (p.clone(), out)]).expect_err("collide");
        let msg = err.to_string();
        assert!(msg.contains("p.mcap") && msg.contains("p.xml"), "{msg}");
        // In place: x.xml -> x.mcap while x.mcap is itself an input.
        let err = check_jobs(&[(p.clone(), q.clone()), (q, p)]).expect_err("in place");
        assert!(matches!(err, GuardError::OutputIsInput { .. }), "{err}");
    }

    #[test]
    fn inside_is_strict() {
        let (dir, _) = setup();
        assert!(strictly_inside(&dir.path().join("out/a.xml"), dir.path()));
        assert!(!strictly_inside(dir.path(), dir.path()));
        assert!(!strictly_inside(&dir.path().join("../x"), dir.path()));
    }
}
