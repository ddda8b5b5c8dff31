//! XML recording format v1 (`docs/format-xml.md`): streaming reader and writer.

mod dom;
mod guess;
mod layout;
mod lines;
mod read;
mod write;

pub(crate) use dom::check_fragment;
pub use guess::{GUESS_FRAMES, LayoutGuess, guess_layout};
pub use layout::{
    ChildPath, ControllerPlace, Controllers, Document, GraspPointPlaces, GraspedFlags,
    LAYOUT_VERSION, Layout, Scalar, Step, Time, Vector, Vertices,
};
pub use read::{ReadMode, ReadOptions, XmlReader};
pub use write::{WriteSummary, XmlWriter};
