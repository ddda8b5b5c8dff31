//! XPBD particle cloth solver (work in progress).
