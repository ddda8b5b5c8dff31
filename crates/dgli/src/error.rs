//! The crate's error type.

/// What can go wrong when building a [`Border`](crate::Border) or validating batch input.
///
/// Code that works on a validated `Border` and checked inputs cannot fail.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum DgliError {
    /// The closed border has fewer than 4 vertices (it needs 4 corners).
    #[error("border has {len} vertices, at least 4 are needed")]
    BorderTooShort {
        /// Number of border vertices given.
        len: usize,
    },
    /// A grid needs at least 2 rows and 2 columns, and at most `u32::MAX` particles.
    #[error("grid of {rows} x {cols} particles has no usable border")]
    GridTooSmall {
        /// Rows of the grid.
        rows: usize,
        /// Columns of the grid.
        cols: usize,
    },
    /// A grid has more particles than `u32` indices can address.
    #[error("grid of {rows} x {cols} particles is too large for u32 indices")]
    GridTooLarge {
        /// Rows of the grid.
        rows: usize,
        /// Columns of the grid.
        cols: usize,
    },
    /// The corner positions are not 4 distinct border positions in traversal order.
    #[error("corner positions {corners:?} are not increasing positions below {len}")]
    BadCorners {
        /// The corner positions given (indices into the border).
        corners: [usize; 4],
        /// Number of border vertices.
        len: usize,
    },
    /// A particle appears twice in the border.
    #[error("particle {particle} appears at border positions {first} and {second}")]
    RepeatedParticle {
        /// The repeated particle index.
        particle: u32,
        /// First border position where it appears.
        first: usize,
        /// Second border position where it appears.
        second: usize,
    },
    /// A side of the border is too short for the requested segment offset.
    #[error("side {side} has {edges} edges, offset {offset} needs at least {needed}")]
    SideTooShort {
        /// The side (0..4, starting at corner `side`).
        side: usize,
        /// Number of border edges on that side.
        edges: usize,
        /// The requested offset.
        offset: usize,
        /// Minimum number of edges for this offset (`2 * offset + 3`).
        needed: usize,
    },
    /// A particle index is not below the number of particles per frame.
    #[error("particle index {index} out of range for {particles} particles")]
    ParticleOutOfRange {
        /// The offending particle index.
        index: u32,
        /// Particles per frame.
        particles: usize,
    },
    /// The flat positions array is not a whole number of frames.
    #[error("{len} values are not a whole number of frames of {particles} particles x 3")]
    PositionsLength {
        /// Length of the flat array.
        len: usize,
        /// Particles per frame.
        particles: usize,
    },
}

/// `Result` with [`DgliError`].
pub type Result<T> = std::result::Result<T, DgliError>;
