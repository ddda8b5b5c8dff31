//! MCAP recordings (`docs/format-mcap.md`): a lossless `/clothtool/frame` channel
//! that the readers rebuild every frame from, bit for bit, plus Foxglove well-known
//! visual channels so a recording opens in Foxglove with no set-up.
//!
//! - [`McapWriter`]: streams frames into zstd chunks (lossless and visual chunks apart).
//! - [`McapReader`]: streaming, constant memory, from any `Read`.
//! - [`McapIndexedReader`]: memory map + summary, [`McapIndexedReader::read_range`].
//! - [`write_labels_mcap`]: a labels file beside a recording (`/labels`, one message per
//!   frame).

mod integrity;
mod labels;
mod layout;
mod read;
mod visual;
mod write;

use std::sync::Arc;

use crate::error::DatasetError;

pub use labels::{
    FrameLabel, LABELS_METADATA, LABELS_PROFILE, LABELS_SCHEMA, LABELS_TOPIC, write_labels_mcap,
};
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

/// Header metadata key (layout 2) holding the cloth's triangles, left out of
/// `header_json`: lowercase hex of the zstd-compressed `u32` LE index stream, three
/// per triangle, each index stored as the wrapping difference to the same corner of
/// the triangle before (mostly 1 for a grid). Metadata records are not compressed, and as JSON the topology is the one
/// large header field (8.7 kB of the napkin's 10.5 kB header).
pub(crate) const TRIANGLES_KEY: &str = "triangles_zstd";

/// [`TRIANGLES_KEY`]'s value for `triangles`.
pub(crate) fn pack_triangles(triangles: &[[u32; 3]]) -> String {
    let flat: Vec<u32> = triangles.iter().flatten().copied().collect();
    let raw: Vec<u8> = (0..flat.len())
        .map(|k| match k.checked_sub(3) {
            Some(j) => flat[k].wrapping_sub(flat[j]),
            None => flat[k],
        })
        .flat_map(u32::to_le_bytes)
        .collect();
    // Level 19: the topology is written once, and small.
    let packed = zstd::bulk::compress(&raw, 19).expect("compressing a memory buffer");
    packed.iter().map(|b| format!("{b:02x}")).collect()
}

/// The triangles of a [`TRIANGLES_KEY`] value; `most` bounds the triangle count.
pub(crate) fn unpack_triangles(hex: &str, most: usize) -> Result<Vec<[u32; 3]>, String> {
    let digits = hex.as_bytes();
    if !digits.len().is_multiple_of(2) {
        return Err("odd number of hex digits".into());
    }
    let packed = digits
        .chunks(2)
        .map(|d| {
            std::str::from_utf8(d)
                .ok()
                .and_then(|d| u8::from_str_radix(d, 16).ok())
        })
        .collect::<Option<Vec<u8>>>()
        .ok_or("not hex")?;
    let raw = zstd::bulk::decompress(&packed, most.saturating_mul(12))
        .map_err(|e| format!("zstd: {e}"))?;
    if raw.len() % 12 != 0 {
        return Err(format!(
            "{} bytes is not a whole number of triangles",
            raw.len()
        ));
    }
    let mut flat: Vec<u32> = raw
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
        .collect();
    for k in 3..flat.len() {
        flat[k] = flat[k].wrapping_add(flat[k - 3]);
    }
    Ok(flat.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect())
}

pub(crate) fn mcap_error(file: &Arc<str>, what: &str, e: mcap::McapError) -> DatasetError {
    DatasetError::Mcap {
        file: file.clone(),
        msg: format!("{what}: {e}"),
        frame: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangles_pack_and_unpack_exactly() {
        let grid = crate::model::ClothInfo::grid("g", 20, 20, 0.5, 0.5).triangles;
        for tris in [
            grid.clone(),
            vec![],
            vec![[0, u32::MAX, 7]],
            vec![[5, 4, 3], [0, 1, 2]],
        ] {
            let packed = pack_triangles(&tris);
            assert_eq!(
                unpack_triangles(&packed, tris.len()).expect("unpacks"),
                tris
            );
        }
        let packed = pack_triangles(&[[1, 2, 3], [4, 5, 6]]);
        assert!(
            unpack_triangles(&packed, 1).is_err(),
            "more triangles than allowed"
        );
        assert!(
            unpack_triangles(&packed[1..], 9).is_err(),
            "odd digit count"
        );
        assert!(unpack_triangles("zz", 9).is_err(), "not hex");
        let napkin = pack_triangles(&grid);
        assert!(
            napkin.len() < 600,
            "722 grid triangles pack into {} hex digits",
            napkin.len()
        );
    }
}
