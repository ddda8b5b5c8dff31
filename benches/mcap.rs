//! Placeholder: the mcap bench lands with its issue.

fn main() {}
