//! XML recording format v1 (`docs/format-xml.md`): streaming reader and writer.

mod dom;
mod lines;
mod read;
mod write;

pub use read::{ReadMode, ReadOptions, XmlReader};
pub use write::{WriteSummary, XmlWriter};
