//! Errors of the trace readers, writers and constructors.

/// Result alias of this crate.
pub type Result<T, E = TraceError> = std::result::Result<T, E>;

/// Errors of a controller trace.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TraceError {
    /// A JSON Lines line is not a valid sample; `msg` names the field.
    #[error("line {line}: {msg}")]
    Parse {
        /// 1-based line number (for traces built in memory: sample index + 1).
        line: usize,
        /// What is wrong, naming the field (`left.trigger: ...`).
        msg: String,
    },
    /// A CSV cell (or the header row) is invalid.
    #[error("line {line}, column {column} ({field}): {msg}")]
    Csv {
        /// 1-based line number.
        line: usize,
        /// 1-based column number.
        column: usize,
        /// The column's name (from the header row; `?` beyond it).
        field: String,
        /// What is wrong.
        msg: String,
    },
    /// A sample's time is not later than the one before.
    #[error("line {line}: time does not increase ({prev_ns} ns -> {t_ns} ns)")]
    NonMonotonicTime {
        /// 1-based line number (for traces built in memory: sample index + 1).
        line: usize,
        /// 0-based sample index.
        index: usize,
        /// Time of the previous sample, ns.
        prev_ns: u64,
        /// Time of this sample, ns.
        t_ns: u64,
    },
    /// The trace has no samples.
    #[error("the trace has no samples")]
    Empty,
    /// Reading or writing failed.
    // The message includes the io error, so it is not also reported as the source (anyhow
    // would print it twice).
    #[error("trace io: {0}")]
    Io(std::io::Error),
}

impl From<std::io::Error> for TraceError {
    fn from(e: std::io::Error) -> Self {
        TraceError::Io(e)
    }
}
