//! dGLI cloth coordinates (work in progress).
