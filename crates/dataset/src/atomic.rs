//! Atomic output files: write to a temporary file beside the target, then rename.

use std::fs::File;
use std::io::{self, BufWriter, Seek, Write};
use std::path::{Path, PathBuf};

use tempfile::NamedTempFile;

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
}

impl AtomicFile {
    /// Starts writing `target`.
    ///
    /// # Errors
    /// If the temporary file cannot be created in the target's directory.
    pub fn create(target: impl AsRef<Path>) -> io::Result<Self> {
        let target = target.as_ref().to_path_buf();
        let dir = match target.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = target
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let tmp = tempfile::Builder::new()
            .prefix(&format!(".{name}."))
            .suffix(".tmp")
            .tempfile_in(dir)?;
        Ok(AtomicFile {
            inner: BufWriter::with_capacity(1 << 16, tmp),
            target,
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
        let tmp = self.inner.into_inner().map_err(|e| e.into_error())?;
        // Temporary files are created private (0600); an output gets the usual mode.
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            tmp.as_file()
                .set_permissions(std::fs::Permissions::from_mode(0o644))?;
        }
        tmp.as_file().sync_all()?;
        tmp.persist(&self.target).map_err(|e| e.error)?;
        Ok(())
    }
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
