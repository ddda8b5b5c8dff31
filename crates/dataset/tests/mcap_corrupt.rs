//! Corrupted MCAP files give a clear `DatasetError::Mcap` (or `SchemaVersion`) naming the
//! file and the record, from both readers and from `dataset::open`, and never panic.
//!
//! The corpus in `tests/data/mcap/` is made by `regenerate_corpus` (run it with
//! `cargo test -p dataset --test mcap_corrupt -- --ignored regenerate_corpus`).

use std::io::Cursor;
use std::path::PathBuf;

use dataset::{
    ClothInfo, DatasetError, Frame, Header, McapIndexedReader, McapReader, McapWriter, ReadOptions,
};

fn corpus_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/mcap")
}

/// A small valid recording: a 3 x 3 cloth, 66 frames (two lossless chunks).
fn valid() -> Vec<u8> {
    let header = Header::for_grid(ClothInfo::grid("tiny", 3, 3, 0.1, 0.1));
    let mut w = McapWriter::in_memory(&header).expect("writer");
    for i in 0..66u32 {
        let positions = (0..9)
            .map(|p| {
                let r = header.cloth.grid_rest_position(p);
                [
                    r[0],
                    r[1],
                    (f64::from(i) * 0.001 + f64::from(p) * 1e-4) as f32,
                ]
            })
            .collect();
        w.write_frame(&Frame::new(i, u64::from(i) * 100_000_000, positions))
            .expect("frame");
    }
    w.finish_into_inner().expect("finish").1.into_inner()
}

/// Offsets of the top-level records (opcode, start) after the magic.
fn records(bytes: &[u8]) -> Vec<(u8, usize)> {
    let mut out = Vec::new();
    let mut at = 8;
    while at + 9 <= bytes.len() {
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().expect("8 bytes")) as usize;
        out.push((bytes[at], at));
        at += 9 + len;
    }
    out
}

/// Sets the one-character value of metadata key `key` (the map is stored as
/// u32-length-prefixed strings, so the pattern cannot match inside the header JSON).
fn patch_after(bytes: &mut [u8], key: &[u8], value: u8) {
    let mut pattern = (key.len() as u32).to_le_bytes().to_vec();
    pattern.extend_from_slice(key);
    pattern.extend_from_slice(&1u32.to_le_bytes());
    let at = bytes
        .windows(pattern.len())
        .position(|w| w == pattern)
        .expect("key present");
    bytes[at + pattern.len()] = value;
}

/// (file name, bytes, text every error must contain)
fn corpus() -> Vec<(&'static str, Vec<u8>, &'static str)> {
    let good = valid();
    let chunks: Vec<usize> = records(&good)
        .into_iter()
        .filter(|&(op, _)| op == 0x06)
        .map(|(_, at)| at)
        .collect();
    let mut v = Vec::new();
    v.push((
        "truncated.mcap",
        good[..chunks[2] + 40].to_vec(),
        "truncated",
    ));
    let mut crc = good.clone();
    crc[chunks[0] + 9 + 24] ^= 0xFF; // the chunk's uncompressed CRC
    v.push(("bad_chunk_crc.mcap", crc, "crc"));
    let mut data = good.clone();
    let mid = chunks[0] + (chunks[1] - chunks[0]) / 2;
    data[mid] ^= 0x5A; // inside the compressed records
    v.push(("corrupt_chunk.mcap", data, "chunk"));
    let mut magic = good.clone();
    magic[1] = b'X';
    v.push(("bad_magic.mcap", magic, "bad magic"));
    let mut layout = good.clone();
    patch_after(&mut layout, b"layout_version", b'9');
    v.push(("future_layout.mcap", layout, "layout version 9"));
    let mut schema = good.clone();
    patch_after(&mut schema, b"schema_version", b'7');
    v.push(("future_schema.mcap", schema, "schema version 7"));
    let mut missing = good.clone();
    let at = missing
        .windows(16)
        .position(|w| w == b"clothtool.header")
        .expect("metadata name");
    missing[at + 15] = b'x';
    v.push(("missing_header.mcap", missing, "missing header"));
    v.push(("empty.mcap", Vec::new(), "mcap"));
    v
}

#[test]
#[ignore = "writes the committed corpus"]
fn regenerate_corpus() {
    std::fs::create_dir_all(corpus_dir()).expect("mkdir");
    for (name, bytes, _) in corpus() {
        std::fs::write(corpus_dir().join(name), bytes).expect("write");
    }
}

/// Reads everything both ways; returns the first error of each reader.
fn errors(bytes: &[u8], name: &str) -> Vec<DatasetError> {
    let mut out = Vec::new();
    match McapReader::new(Cursor::new(bytes), name.into(), ReadOptions::default()) {
        Err(e) => out.push(e),
        Ok(r) => {
            if let Some(e) = r.filter_map(Result::err).next() {
                out.push(e);
            }
        }
    }
    match McapIndexedReader::from_bytes(bytes.to_vec(), name.into(), ReadOptions::default()) {
        Err(e) => out.push(e),
        Ok(r) => {
            if let Some(e) = r.filter_map(Result::err).next() {
                out.push(e);
            }
        }
    }
    out
}

#[test]
fn committed_corpus_files_all_fail_clearly() {
    for (name, _, expect) in corpus() {
        let path = corpus_dir().join(name);
        let bytes = std::fs::read(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; run regenerate_corpus (see the file docs)",
                path.display()
            )
        });
        let file = path.display().to_string();
        let errs = errors(&bytes, &file);
        assert_eq!(errs.len(), 2, "{name}: both readers must fail: {errs:?}");
        for e in &errs {
            let text = e.to_string();
            assert!(
                text.starts_with(&file),
                "{name}: error does not name the file: {text}"
            );
            assert!(
                text.to_lowercase().contains(expect),
                "{name}: expected {expect:?} in: {text}"
            );
            assert!(
                matches!(
                    e,
                    DatasetError::Mcap { .. } | DatasetError::SchemaVersion { .. }
                ),
                "{name}: {e:?}"
            );
        }
        // dataset::open falls back to the streaming reader: it must fail too.
        let failed = match dataset::open(&path, &ReadOptions::default()) {
            Err(_) => true,
            Ok(src) => src.into_iter().any(|f| f.is_err()),
        };
        assert!(failed, "{name}: dataset::open must report the corruption");
    }
}

#[test]
fn truncation_at_any_point_is_an_error_never_a_panic() {
    let good = valid();
    let step = (good.len() / 400).max(1);
    for len in (0..good.len()).step_by(step) {
        let errs = errors(&good[..len], "<cut>");
        assert!(
            !errs.is_empty(),
            "cut at {len} of {} was accepted",
            good.len()
        );
    }
}

#[test]
fn flipping_bytes_never_panics_and_never_changes_frames_silently() {
    let good = valid();
    let frames: Vec<Frame> = McapReader::new(
        Cursor::new(&good[..]),
        "<ok>".into(),
        ReadOptions::default(),
    )
    .expect("valid")
    .collect::<Result<_, _>>()
    .expect("valid frames");
    let step = (good.len() / 300).max(1);
    for at in (0..good.len()).step_by(step) {
        let mut bad = good.clone();
        bad[at] ^= 0x10;
        if let Ok(r) = McapReader::new(
            Cursor::new(&bad[..]),
            "<flip>".into(),
            ReadOptions::default(),
        ) {
            let got: Result<Vec<Frame>, _> = r.collect();
            if let Ok(got) = got {
                // CRCs cover every byte of the data section, so only bytes no reader
                // uses (the summary offsets, say) can change without an error.
                assert_eq!(got, frames, "flip at {at} changed frames silently");
            }
        }
        if let Ok(r) = McapIndexedReader::from_bytes(bad, "<flip>".into(), ReadOptions::default()) {
            let _ = r.read_range(0..r.frame_count());
        }
    }
}
