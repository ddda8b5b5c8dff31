//! Placeholder: the sim bench lands with its issue.

fn main() {}
