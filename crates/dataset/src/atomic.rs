//! Atomic output files: write to a temporary file beside the target, then rename.
//!
//! Temporary files are named `.NAME.clothtool-PID-XXXXXX.tmp` (NAME the target's file
//! name, PID the writing process) so that they are recognisably ours:
//!
//! - every live temporary is in a process-wide registry, and [`remove_temporaries`]
//!   (called by the CLI's SIGINT/SIGTERM handler) deletes them all and refuses new ones;
//! - the first [`AtomicFile::create`] in a directory removes the stale temporaries an
//!   earlier, killed run left there: only names of the form above, only when their
//!   process is gone and they have not been touched for [`STALE_AFTER`] (or for a day,
//!   whatever the process), never anything else;
//! - [`commit_together`] makes several outputs of one job appear together or not at all.

use std::collections::{BTreeSet, HashSet};
use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, SystemTime};

use tempfile::NamedTempFile;

/// The marker in our temporary file names, between the target name and the process id.
const MARKER: &str = ".clothtool-";

/// A temporary file of a process that is gone is stale after this long untouched.
pub const STALE_AFTER: Duration = Duration::from_secs(10 * 60);

/// Any of our temporary files untouched for this long is stale (covers process ids that
/// cannot be checked, such as another machine's on a shared disk).
const ABANDONED_AFTER: Duration = Duration::from_secs(24 * 3600);

/// Live temporary paths, and whether the process is shutting down.
struct Registry {
    live: BTreeSet<PathBuf>,
    shutting_down: bool,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    live: BTreeSet::new(),
    shutting_down: false,
});

/// Directories already swept for stale temporaries by this process.
static SWEPT: Mutex<Option<HashSet<PathBuf>>> = Mutex::new(None);

fn registry() -> std::sync::MutexGuard<'static, Registry> {
    // A panic while holding the lock leaves the set intact; keep using it.
    REGISTRY
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// Deletes every live temporary file of this process and makes later
/// [`AtomicFile::create`] calls fail; returns how many were removed.
///
/// For signal handlers: call it, then exit. A [`commit_together`] in progress finishes
/// first (it holds the same lock), so a job's outputs are never left half-renamed.
pub fn remove_temporaries() -> usize {
    let mut reg = registry();
    reg.shutting_down = true;
    let mut removed = 0;
    for p in std::mem::take(&mut reg.live) {
        if std::fs::remove_file(&p).is_ok() {
            removed += 1;
        }
    }
    removed
}

/// Whether `name` is one of our temporary file names, and the process id in it.
fn temporary_pid(name: &str) -> Option<u32> {
    if !name.starts_with('.') || !name.ends_with(".tmp") {
        return None;
    }
    let at = name.rfind(MARKER)? + MARKER.len();
    let rest = &name[at..];
    let (pid, random) = rest.split_once('-')?;
    let random = random.strip_suffix(".tmp")?;
    if random.is_empty() || !random.bytes().all(|b| b.is_ascii_alphanumeric()) {
        return None;
    }
    pid.parse().ok()
}

/// `Some(alive)` where the process table can be checked (Linux `/proc`), else `None`.
fn process_alive(pid: u32) -> Option<bool> {
    let proc_root = Path::new("/proc");
    if !proc_root.join("self").exists() {
        return None;
    }
    Some(proc_root.join(pid.to_string()).exists())
}

/// Removes the stale temporaries of earlier runs from `dir` (see the module docs); returns
/// how many. Errors (an unreadable directory, a file that vanished) are not reported: the
/// sweep is housekeeping, and the write that triggered it reports its own errors.
pub fn remove_stale_temporaries(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let now = SystemTime::now();
    let me = std::process::id();
    let mut removed = 0;
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temporary_pid) else {
            continue;
        };
        let Ok(meta) = entry.metadata() else {
            continue;
        };
        if !meta.is_file() || pid == me {
            continue;
        }
        let idle = meta
            .modified()
            .ok()
            .and_then(|m| now.duration_since(m).ok())
            .unwrap_or(Duration::ZERO);
        let gone = process_alive(pid) == Some(false);
        if (gone && idle >= STALE_AFTER || idle >= ABANDONED_AFTER)
            && std::fs::remove_file(entry.path()).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

/// Sweeps `dir` once per process.
fn sweep_once(dir: &Path) {
    let key = dir.canonicalize().unwrap_or_else(|_| dir.to_path_buf());
    let first = SWEPT
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
        .get_or_insert_with(HashSet::new)
        .insert(key);
    if first {
        remove_stale_temporaries(dir);
    }
}

/// A registered temporary path; dropping it unregisters the path.
#[derive(Debug)]
struct Registered(PathBuf);

impl Drop for Registered {
    fn drop(&mut self) {
        registry().live.remove(&self.0);
    }
}

/// A file that appears at its path only when [`AtomicFile::commit`] succeeds.
///
/// Bytes go to a hidden temporary file in the target's directory; `commit` flushes,
/// syncs and renames it over the target in one step. Dropping an uncommitted
/// `AtomicFile` deletes the temporary file, so a crash or an error never leaves a
/// half-written output behind (and never clobbers an existing good file).
#[derive(Debug)]
pub struct AtomicFile {
    inner: BufWriter<NamedTempFile>,
    target: PathBuf,
    _registered: Registered,
}

fn dir_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

impl AtomicFile {
    /// Starts writing `target`.
    ///
    /// # Errors
    /// If the temporary file cannot be created in the target's directory, or the process
    /// is shutting down after a signal ([`io::ErrorKind::Interrupted`]).
    pub fn create(target: impl AsRef<Path>) -> io::Result<Self> {
        let target = target.as_ref().to_path_buf();
        let dir = dir_of(&target);
        sweep_once(&dir);
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        // Create and register under one lock, so a signal either comes first (and this
        // fails) or finds the new file in the registry.
        let mut reg = registry();
        if reg.shutting_down {
            return Err(io::Error::new(
                io::ErrorKind::Interrupted,
                "interrupted: not starting a new output",
            ));
        }
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}{MARKER}{}-", std::process::id()))
            .suffix(".tmp")
            .tempfile_in(dir)?;
        let path = tmp.path().to_path_buf();
        reg.live.insert(path.clone());
        drop(reg);
        Ok(AtomicFile {
            inner: BufWriter::with_capacity(1 << 16, tmp),
            target,
            _registered: Registered(path),
        })
    }

    /// The path the file will have once committed.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes, syncs and renames the temporary file to the target path.
    ///
    /// # Errors
    /// If flushing, syncing or renaming fails; the temporary file is then removed.
    pub fn commit(self) -> io::Result<()> {
        let (tmp, target, registered) = self.finish()?;
        tmp.persist(&target).map_err(|e| e.error)?;
        // Unregistered only now: until the rename, a signal handler must find it.
        drop(registered);
        Ok(())
    }

    /// Flushed, synced and with the output mode, ready to be renamed.
    fn finish(self) -> io::Result<(NamedTempFile, PathBuf, Registered)> {
        let AtomicFile {
            inner,
            target,
            _registered: registered,
        } = self;
        let tmp = inner.into_inner().map_err(|e| e.into_error())?;
        // Temporary files are created private (0600); an output gets the usual mode.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            tmp.as_file()
                .set_permissions(std::fs::Permissions::from_mode(0o644))?;
        }
        tmp.as_file().sync_all()?;
        Ok((tmp, target, registered))
    }
}

/// Commits several outputs of one job together: they all get their new contents, or (on an
/// error) every target keeps its old contents and the temporaries are removed.
///
/// Every file is flushed and synced before the first rename. The renames then run in the
/// given order while holding the registry lock (so a signal handler calling
/// [`remove_temporaries`] waits for them); a target that existed is first hard-linked to a
/// backup beside it, which restores it if a later rename fails. Only a power cut or
/// SIGKILL between two renames can leave the first targets new and the rest old: callers
/// that need to detect that record a pairing in the first file (as `extract-dgli` does).
///
/// # Errors
/// The first flush, sync, backup or rename error; all targets are then as before.
pub fn commit_together(files: Vec<AtomicFile>) -> io::Result<()> {
    let mut ready = Vec::with_capacity(files.len());
    // Unregistered (dropped) only after the lock below is released, in reverse order of
    // declaration: `_reg` goes first.
    let mut registered = Vec::with_capacity(files.len());
    for f in files {
        let (tmp, target, r) = f.finish()?;
        registered.push(r);
        ready.push((target, tmp));
    }
    let _reg = registry();
    let mut done: Vec<(PathBuf, Option<PathBuf>)> = Vec::new();
    let result = (|| -> io::Result<()> {
        for (target, tmp) in ready.drain(..) {
            let backup = if target.exists() {
                let b = backup_path(&target);
                std::fs::hard_link(&target, &b)
                    .or_else(|_| std::fs::copy(&target, &b).map(drop))?;
                Some(b)
            } else {
                None
            };
            match tmp.persist(&target) {
                Ok(_) => done.push((target, backup)),
                Err(e) => {
                    if let Some(b) = backup {
                        let _ = std::fs::remove_file(b);
                    }
                    return Err(e.error);
                }
            }
        }
        Ok(())
    })();
    match result {
        Ok(()) => {
            for (_, b) in &done {
                if let Some(b) = b {
                    let _ = std::fs::remove_file(b);
                }
            }
            if let Some((t, _)) = done.first() {
                sync_dir(&dir_of(t));
            }
            Ok(())
        }
        Err(e) => {
            for (target, backup) in done.into_iter().rev() {
                match backup {
                    Some(b) => {
                        let _ = std::fs::rename(&b, &target);
                    }
                    None => {
                        let _ = std::fs::remove_file(&target);
                    }
                }
            }
            Err(e)
        }
    }
}

/// A backup name beside `target`, in the temporary-file form (so a killed run's backup is
/// swept like its other temporaries).
fn backup_path(target: &Path) -> PathBuf {
    let name = target
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let nanos = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    target.with_file_name(format!(
        ".{name}{MARKER}{}-bak{nanos:09}.tmp",
        std::process::id()
    ))
}

/// Makes the renames durable (best effort: not every platform can sync a directory).
fn sync_dir(dir: &Path) {
    #[cfg(unix)]
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
    #[cfg(not(unix))]
    let _ = dir;
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.inner.write(buf)
    }
    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.inner.write_all(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.inner.flush()
    }
}

/// Seeking flushes the buffer first (MCAP writers patch chunk headers in place).
impl Seek for AtomicFile {
    fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
        self.inner.seek(pos)
    }
}

/// A byte sink that a writer can close: files commit, memory buffers just keep their bytes.
pub trait Commit: Write {
    /// Makes the written bytes final (for [`AtomicFile`]: the rename).
    ///
    /// # Errors
    /// If the final flush or rename fails.
    fn commit(self) -> io::Result<()>;
}

impl Commit for AtomicFile {
    fn commit(self) -> io::Result<()> {
        AtomicFile::commit(self)
    }
}

impl Commit for Vec<u8> {
    fn commit(self) -> io::Result<()> {
        Ok(())
    }
}

impl Commit for io::Sink {
    fn commit(self) -> io::Result<()> {
        Ok(())
    }
}

impl Commit for File {
    fn commit(mut self) -> io::Result<()> {
        self.flush()
    }
}

impl<W: Write> Commit for BufWriter<W> {
    fn commit(mut self) -> io::Result<()> {
        self.flush()
    }
}

impl Commit for &mut Vec<u8> {
    fn commit(self) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporaries_are_recognisably_named() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("out.xml");
        let f = AtomicFile::create(&target).expect("create");
        let names: Vec<String> = std::fs::read_dir(dir.path())
            .expect("ls")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names.len(), 1);
        assert_eq!(
            temporary_pid(&names[0]),
            Some(std::process::id()),
            "{names:?}"
        );
        assert!(registry().live.iter().any(|p| p.starts_with(dir.path())));
        drop(f);
        assert!(!registry().live.iter().any(|p| p.starts_with(dir.path())));
        // Names that only look similar are not ours.
        for other in [
            "out.xml",
            ".out.xml.tmp",
            ".out.xml.clothtool-12.tmp",
            ".out.xml.clothtool-x-abc.tmp",
            "out.xml.clothtool-12-abc.tmp",
        ] {
            assert_eq!(temporary_pid(other), None, "{other}");
        }
        assert_eq!(
            temporary_pid(".a.clothtool-b.clothtool-42-Xy9.tmp"),
            Some(42)
        );
    }

    #[test]
    fn only_old_temporaries_of_dead_processes_are_swept() {
        let dir = tempfile::tempdir().expect("tempdir");
        // A pid far above any default pid_max: never a live process.
        let dead = 4_000_000_000u32;
        let old = SystemTime::now() - 2 * STALE_AFTER;
        let make = |name: &str, mtime: Option<SystemTime>| {
            let p = dir.path().join(name);
            let f = File::create(&p).expect("create");
            if let Some(t) = mtime {
                f.set_modified(t).expect("mtime");
            }
            p
        };
        let stale = make(&format!(".a.xml{MARKER}{dead}-AbC123.tmp"), Some(old));
        let fresh = make(&format!(".b.xml{MARKER}{dead}-AbC123.tmp"), None);
        let mine = make(
            &format!(".c.xml{MARKER}{}-AbC123.tmp", std::process::id()),
            Some(old),
        );
        let user = make(".notes.tmp", Some(old));
        let user2 = make("a.xml", Some(old));
        assert_eq!(remove_stale_temporaries(dir.path()), 1);
        assert!(!stale.exists());
        for kept in [fresh, mine, user, user2] {
            assert!(kept.exists(), "{} was removed", kept.display());
        }
    }

    #[test]
    fn commit_together_rolls_back_when_a_rename_fails() {
        let dir = tempfile::tempdir().expect("tempdir");
        let a = dir.path().join("a.txt");
        let b = dir.path().join("b.txt");
        std::fs::write(&a, b"old a").expect("seed");
        // b's target is a non-empty directory: the rename over it fails.
        std::fs::create_dir(&b).expect("mkdir");
        std::fs::write(b.join("x"), b"x").expect("seed");
        let mut fa = AtomicFile::create(&a).expect("a");
        fa.write_all(b"new a").expect("write");
        let mut fb = AtomicFile::create(&b).expect("b");
        fb.write_all(b"new b").expect("write");
        commit_together(vec![fa, fb]).expect_err("b cannot be renamed");
        assert_eq!(std::fs::read(&a).expect("a"), b"old a", "a restored");
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .expect("ls")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(left.len(), 2, "no temporaries or backups left: {left:?}");

        let c = dir.path().join("c.txt");
        let mut fa = AtomicFile::create(&a).expect("a");
        fa.write_all(b"new a").expect("write");
        let mut fc = AtomicFile::create(&c).expect("c");
        fc.write_all(b"new c").expect("write");
        commit_together(vec![fa, fc]).expect("commit");
        assert_eq!(std::fs::read(&a).expect("a"), b"new a");
        assert_eq!(std::fs::read(&c).expect("c"), b"new c");
        assert_eq!(std::fs::read_dir(dir.path()).expect("ls").count(), 3);
    }

    #[test]
    fn uncommitted_file_never_appears() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("out.xml");
        {
            let mut f = AtomicFile::create(&target).expect("create");
            f.write_all(b"half").expect("write");
        }
        assert!(!target.exists());
        assert_eq!(std::fs::read_dir(dir.path()).expect("ls").count(), 0);
    }

    #[test]
    fn commit_replaces_existing_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("out.xml");
        std::fs::write(&target, b"old").expect("seed");
        let mut f = AtomicFile::create(&target).expect("create");
        f.write_all(b"new contents").expect("write");
        assert_eq!(std::fs::read(&target).expect("read"), b"old");
        f.commit().expect("commit");
        assert_eq!(std::fs::read(&target).expect("read"), b"new contents");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&target)
                .expect("meta")
                .permissions()
                .mode();
            assert_eq!(mode & 0o777, 0o644, "outputs are not private temp files");
        }
    }
}
