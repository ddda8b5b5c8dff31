//! MCAP recordings (`docs/format-mcap.md`): a lossless `/clothtool/frame` channel
//! that the readers rebuild every frame from, bit for bit, plus Foxglove well-known
//! visual channels so a recording opens in Foxglove with no set-up.
//!
//! - [`McapWriter`]: streams frames into zstd chunks (lossless and visual chunks apart).
//! - [`McapReader`]: streaming, constant memory, from any `Read`.
//! - [`McapIndexedReader`]: memory map + summary, [`McapIndexedReader::read_range`].

mod integrity;
mod layout;
mod read;
mod visual;
mod write;

use std::sync::Arc;

use crate::error::DatasetError;

pub(crate) use read::open_source;
pub use read::{McapIndexedReader, McapReader};
pub use write::McapWriter;

/// Topic of the lossless frame channel.
pub const FRAME_TOPIC: &str = "/clothtool/frame";
/// Message encoding of [`FRAME_TOPIC`] (the layout of `docs/format-mcap.md`).
pub const FRAME_ENCODING: &str = "clothtool.frame";
/// Name of the metadata record that holds the header.
pub const HEADER_METADATA: &str = "clothtool.header";
/// Frames per lossless chunk (and per visual chunk).
pub const FRAMES_PER_CHUNK: u32 = 64;
/// Version of the lossless frame layout this build writes and the newest it reads.
pub const FRAME_LAYOUT_VERSION: u16 = layout::LAYOUT_VERSION;

/// Header metadata key saying how the cloth's triangles are stored (layout 2).
pub(crate) const TRIANGLES_KEY: &str = "triangles";
/// [`TRIANGLES_KEY`] value: the triangles are those of `ClothInfo::grid` for the
/// header's rows and columns, left out of `header_json`.
pub(crate) const GRID_TRIANGLES: &str = "grid";

/// The triangles of a `rows x cols` grid cloth (`rows, cols >= 2`).
pub(crate) fn grid_triangles(rows: u32, cols: u32) -> Vec<[u32; 3]> {
    crate::model::ClothInfo::grid("", rows, cols, 1.0, 1.0).triangles
}

pub(crate) fn mcap_error(file: &Arc<str>, what: &str, e: mcap::McapError) -> DatasetError {
    DatasetError::Mcap {
        file: file.clone(),
        msg: format!("{what}: {e}"),
        frame: None,
    }
}
