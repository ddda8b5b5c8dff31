//! clothtool pipeline library.
