//! Build-time errors of the solver.

/// Errors raised while building a mesh, scene or solver. The step itself is infallible.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimError {
    /// Triangle `tri` has repeated or out-of-range indices, or (near) zero area.
    #[error("triangle {tri} is degenerate (repeated or out-of-range index, or zero area)")]
    DegenerateTriangle {
        /// Index of the triangle in the mesh's triangle list.
        tri: usize,
    },
    /// A parameter is out of its valid range (negative compliance, zero substeps, ...).
    #[error("invalid parameter {name} = {value}")]
    InvalidParam {
        /// Name of the parameter, as spelled in the params struct (`"substeps"`).
        name: &'static str,
        /// The rejected value, converted to f64 for display.
        value: f64,
    },
}

/// Result alias of the crate.
pub type Result<T> = std::result::Result<T, SimError>;

pub(crate) fn check(ok: bool, name: &'static str, value: f64) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(SimError::InvalidParam { name, value })
    }
}
