//! Errors of the dataset crate.

use std::fmt;
use std::sync::Arc;

/// Where in an input a problem was found: file, line:column and frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Location {
    /// File name (or `<memory>` / `<stdin>`).
    pub file: Arc<str>,
    /// 1-based line, 0 when unknown.
    pub line: u32,
    /// 1-based column (bytes), 0 when unknown.
    pub col: u32,
    /// Frame index (the frame's ordinal in the file when its index is unknown).
    pub frame: Option<u32>,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.col)?;
        }
        if let Some(frame) = self.frame {
            write!(f, ": frame {frame}")?;
        }
        Ok(())
    }
}

/// Everything that can go wrong reading or writing a recording.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DatasetError {
    /// The operating system failed a read or write.
    #[error("{file}: {source}")]
    Io {
        /// File involved.
        file: Arc<str>,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },
    /// Malformed XML, or XML that breaks the recording schema.
    #[error("{loc}: {msg}")]
    Xml {
        /// Where.
        loc: Location,
        /// What, lowercase, no trailing period.
        msg: String,
    },
    /// A file written by a newer clothtool.
    #[error("{file}: schema version {found} is newer than the supported {supported}")]
    SchemaVersion {
        /// File involved.
        file: Arc<str>,
        /// Version in the file.
        found: u32,
        /// Newest version this build reads.
        supported: u32,
    },
    /// A size limit of [`crate::ReadOptions`] was exceeded.
    #[error("{loc}: {what} exceeds the limit of {limit}")]
    Limit {
        /// Where.
        loc: Location,
        /// Which limit.
        what: &'static str,
        /// The configured limit.
        limit: u64,
    },
    /// A frame handed to a writer breaks the recording's invariants.
    #[error("{file}: frame {frame}: {msg}")]
    InvalidFrame {
        /// File being written.
        file: Arc<str>,
        /// Offending frame index.
        frame: u32,
        /// What is wrong.
        msg: String,
    },
    /// A layout profile is invalid (TOML syntax, unknown key, bad value).
    #[error("{file}: invalid layout profile: {msg}")]
    Layout {
        /// Profile file.
        file: Arc<str>,
        /// What is wrong, naming the key.
        msg: String,
    },
    /// A label, grasp-type or state-graph file is invalid; `entry` names the entry
    /// (`edges[4].to`, `grasp_types[2].code`) or, for broken JSON, the line and column.
    #[error("{file}: {entry}: {msg}")]
    Registry {
        /// The registry file (`data/graph.json (built in)` for the shipped ones).
        file: Arc<str>,
        /// The entry.
        entry: String,
        /// What is wrong.
        msg: String,
    },
    /// A header handed to a writer is inconsistent.
    #[error("{file}: invalid header: {msg}")]
    InvalidHeader {
        /// File being written.
        file: Arc<str>,
        /// What is wrong.
        msg: String,
    },
    /// Malformed or unsupported MCAP data.
    #[error("{file}: {msg}")]
    Mcap {
        /// File involved.
        file: Arc<str>,
        /// What is wrong, naming the record (and the frame) where known.
        msg: String,
        /// The frame the problem concerns, when it concerns one.
        frame: Option<u32>,
    },
    /// The file's extension names no supported format.
    #[error("{file}: unknown recording format (expected .xml or .mcap)")]
    UnknownFormat {
        /// File involved.
        file: Arc<str>,
    },
    /// The recording identity stored in a file does not match its header and frames
    /// (the file was changed after it was written).
    #[error(
        "{file}: the stored identity ({stored}) does not match the recording ({computed}); \
         was the file edited after it was written?"
    )]
    IdentityMismatch {
        /// File involved.
        file: Arc<str>,
        /// The identity the file stores.
        stored: crate::identity::RecordingId,
        /// The identity of what was read.
        computed: crate::identity::RecordingId,
    },
    /// A writer was used after an earlier write failed.
    #[error("{file}: writer is unusable after an earlier error")]
    Poisoned {
        /// File being written.
        file: Arc<str>,
    },
}

impl DatasetError {
    /// The frame the error refers to, if any.
    pub fn frame(&self) -> Option<u32> {
        match self {
            DatasetError::Xml { loc, .. } | DatasetError::Limit { loc, .. } => loc.frame,
            DatasetError::InvalidFrame { frame, .. } => Some(*frame),
            DatasetError::Mcap { frame, .. } => *frame,
            _ => None,
        }
    }

    pub(crate) fn io(file: &Arc<str>, source: std::io::Error) -> Self {
        DatasetError::Io {
            file: file.clone(),
            source,
        }
    }
}

/// Result alias of the dataset crate.
pub type Result<T> = std::result::Result<T, DatasetError>;
