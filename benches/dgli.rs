//! Placeholder: the dgli bench lands with its issue.

fn main() {}
