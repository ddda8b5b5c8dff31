//! Format-independent entry points: open any recording by its extension.

use std::io::BufRead;
use std::path::Path;

use crate::atomic::AtomicFile;
use crate::error::{DatasetError, Result};
use crate::mcap::{McapIndexedReader, McapReader, McapWriter};
use crate::model::{Frame, Header};
use crate::xml::{ReadOptions, WriteSummary, XmlReader, XmlWriter};

/// On-disk recording formats.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// XML format v1 (`.xml`).
    Xml,
    /// MCAP (`.mcap`).
    Mcap,
}

impl Format {
    /// The format named by a path's extension.
    ///
    /// # Errors
    /// [`DatasetError::UnknownFormat`] for any other extension.
    pub fn from_path(path: &Path) -> Result<Self> {
        match path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .as_deref()
        {
            Some("xml") => Ok(Format::Xml),
            Some("mcap") => Ok(Format::Mcap),
            _ => Err(DatasetError::UnknownFormat {
                file: path.display().to_string().into(),
            }),
        }
    }

    /// True for paths with a recording extension.
    pub fn is_recording(path: &Path) -> bool {
        Self::from_path(path).is_ok()
    }
}

/// A stream of frames with its header, whatever the file format.
pub trait FrameSource: Iterator<Item = Result<Frame>> + Send {
    /// The recording's header.
    fn header(&self) -> &Header;
    /// Things the reader had to assume or could not recognise.
    fn notes(&self) -> Vec<String>;
    /// Bytes consumed so far (for progress and throughput).
    fn bytes_read(&self) -> u64;
}

impl<R: BufRead + Send> FrameSource for XmlReader<R> {
    fn header(&self) -> &Header {
        XmlReader::header(self)
    }
    fn notes(&self) -> Vec<String> {
        XmlReader::notes(self).map(str::to_owned).collect()
    }
    fn bytes_read(&self) -> u64 {
        XmlReader::bytes_read(self)
    }
}

impl<R: std::io::Read + Send> FrameSource for McapReader<R> {
    fn header(&self) -> &Header {
        McapReader::header(self)
    }
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    fn bytes_read(&self) -> u64 {
        McapReader::bytes_read(self)
    }
}

impl FrameSource for McapIndexedReader {
    fn header(&self) -> &Header {
        McapIndexedReader::header(self)
    }
    fn notes(&self) -> Vec<String> {
        Vec::new()
    }
    fn bytes_read(&self) -> u64 {
        McapIndexedReader::bytes_read(self)
    }
}

/// What kind of special file `file_type` is (`FIFO`, `socket`, `character device`,
/// `block device`), or `None` for regular files, directories and links.
///
/// Recordings are read from regular files only: opening a FIFO blocks until another
/// program writes to it, so directory walks skip special files and [`open`] refuses
/// them.
pub fn special_file_kind(file_type: &std::fs::FileType) -> Option<&'static str> {
    if file_type.is_file() || file_type.is_dir() || file_type.is_symlink() {
        return None;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if file_type.is_fifo() {
            return Some("FIFO");
        } else if file_type.is_socket() {
            return Some("socket");
        } else if file_type.is_char_device() {
            return Some("character device");
        } else if file_type.is_block_device() {
            return Some("block device");
        }
    }
    Some("special file")
}

/// Opens a recording for streaming, choosing the reader by extension.
///
/// # Errors
/// If the file cannot be opened, is a special file (a FIFO, say; see
/// [`special_file_kind`]), has an unknown extension, or its header is invalid.
pub fn open(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<Box<dyn FrameSource>> {
    let path = path.as_ref();
    if let Ok(meta) = std::fs::metadata(path)
        && let Some(kind) = special_file_kind(&meta.file_type())
    {
        let msg = format!("a {kind}, not a regular file (recordings are read from files)");
        return Err(DatasetError::Io {
            file: path.display().to_string().into(),
            source: std::io::Error::new(std::io::ErrorKind::InvalidInput, msg),
        });
    }
    match Format::from_path(path)? {
        Format::Xml => Ok(Box::new(XmlReader::open(path, opts.clone())?)),
        // The indexed reader (integrity checked, visual chunks skipped); a file with
        // no summary (truncated) goes to the streaming reader, which names the bad record.
        Format::Mcap => crate::mcap::open_source(path, opts),
    }
}

/// A whole recording in memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// The header.
    pub header: Header,
    /// All frames, in order.
    pub frames: Vec<Frame>,
}

/// Reads a whole recording; the first invalid frame is an error.
///
/// # Errors
/// Any read error, with file, line:column and frame.
pub fn read(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<Recording> {
    let mut src = open(path, opts)?;
    let frames = src.by_ref().collect::<Result<Vec<_>>>()?;
    Ok(Recording {
        header: src.header().clone(),
        frames,
    })
}

/// A file writer of either format, chosen once: the one place that maps a [`Format`]
/// to its writer (simulate, convert, demo and [`write()`] all go through it).
///
/// Like the writers it wraps, the file appears atomically at [`RecordingWriter::finish`]
/// and a dropped, unfinished writer leaves nothing behind.
///
/// ```no_run
/// use dataset::{Frame, Header, RecordingWriter};
/// let header = Header::napkin();
/// let mut w = RecordingWriter::create("out.mcap", &header)?; // MCAP by the extension
/// w.write_frame(&Frame::new(0, 0, vec![[0.0; 3]; 400]))?;
/// let summary = w.finish()?;
/// # Ok::<(), dataset::DatasetError>(())
/// ```
#[non_exhaustive]
pub enum RecordingWriter {
    /// XML format v1 (both writers are a few KiB of state; boxed, the enum is small).
    Xml(Box<XmlWriter<AtomicFile>>),
    /// MCAP.
    Mcap(Box<McapWriter<AtomicFile>>),
}

impl RecordingWriter {
    /// A writer for `path` in the format its extension names.
    ///
    /// # Errors
    /// [`DatasetError::UnknownFormat`] for another extension; as the format's `create`.
    pub fn create(path: impl AsRef<Path>, header: &Header) -> Result<Self> {
        let path = path.as_ref();
        Self::create_as(path, Format::from_path(path)?, header)
    }

    /// A writer for `path` in `format`, whatever the extension.
    ///
    /// # Errors
    /// If the header is invalid or the temporary file cannot be created.
    pub fn create_as(path: impl AsRef<Path>, format: Format, header: &Header) -> Result<Self> {
        Ok(match format {
            Format::Xml => RecordingWriter::Xml(Box::new(XmlWriter::create(path, header)?)),
            Format::Mcap => RecordingWriter::Mcap(Box::new(McapWriter::create(path, header)?)),
        })
    }

    /// The format being written.
    pub fn format(&self) -> Format {
        match self {
            RecordingWriter::Xml(_) => Format::Xml,
            RecordingWriter::Mcap(_) => Format::Mcap,
        }
    }

    /// Appends one frame.
    ///
    /// # Errors
    /// As the format's `write_frame` (an invalid frame, an IO error, a poisoned writer).
    pub fn write_frame(&mut self, frame: &Frame) -> Result<()> {
        match self {
            RecordingWriter::Xml(w) => w.write_frame(frame),
            RecordingWriter::Mcap(w) => w.write_frame(frame),
        }
    }

    /// Completes the file and moves it into place.
    ///
    /// # Errors
    /// As the format's `finish`.
    pub fn finish(self) -> Result<WriteSummary> {
        match self {
            RecordingWriter::Xml(w) => w.finish(),
            RecordingWriter::Mcap(w) => w.finish(),
        }
    }
}

/// Writes a whole recording atomically, choosing the format by extension.
///
/// # Errors
/// If a frame is invalid or the file cannot be written (the target is then untouched).
pub fn write(path: impl AsRef<Path>, rec: &Recording) -> Result<WriteSummary> {
    let mut w = RecordingWriter::create(path, &rec.header)?;
    for f in &rec.frames {
        w.write_frame(f)?;
    }
    w.finish()
}
