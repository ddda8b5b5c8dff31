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
    recording(66)
}

/// A valid 3 x 3 recording of `frames` frames.
fn recording(frames: u32) -> Vec<u8> {
    let header = Header::for_grid(ClothInfo::grid("tiny", 3, 3, 0.1, 0.1));
    let mut w = McapWriter::in_memory(&header).expect("writer");
    for i in 0..frames {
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

/// Rewrites the data-section and summary CRCs after an edit, as a careful forger
/// would: what is left for the reader to find is the edit itself.
fn fix_crcs(bytes: &mut [u8]) {
    let recs = records(bytes);
    let &(_, data_end) = recs.iter().find(|&&(op, _)| op == 0x0F).expect("data end");
    let crc = crc32fast::hash(&bytes[..data_end]);
    bytes[data_end + 9..data_end + 13].copy_from_slice(&crc.to_le_bytes());
    let &(_, footer) = recs.iter().find(|&&(op, _)| op == 0x02).expect("footer");
    let summary_start =
        u64::from_le_bytes(bytes[footer + 9..footer + 17].try_into().expect("8")) as usize;
    let crc = crc32fast::hash(&bytes[summary_start..footer + 9 + 16]);
    bytes[footer + 25..footer + 29].copy_from_slice(&crc.to_le_bytes());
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
    fix_crcs(&mut layout);
    v.push(("future_layout.mcap", layout, "layout version 9"));
    let mut schema = good.clone();
    patch_after(&mut schema, b"schema_version", b'7');
    fix_crcs(&mut schema);
    v.push(("future_schema.mcap", schema, "schema version 7"));
    let mut missing = good.clone();
    // Renamed in the record and in its index: a file with no header record.
    let names: Vec<usize> = missing
        .windows(16)
        .enumerate()
        .filter(|(_, w)| *w == b"clothtool.header")
        .map(|(at, _)| at)
        .collect();
    assert_eq!(names.len(), 2, "metadata record and index");
    for at in names {
        missing[at + 15] = b'x';
    }
    fix_crcs(&mut missing);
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

// ---- issue 11: integrity of the indexed reader every command uses. Each of these was
// accepted before the fix (the summary and data-section CRCs were never checked, the
// statistics were trusted, trailing bytes ignored).

/// Every reader path must reject `bytes`: both readers and `dataset::read` on a file.
/// Returns the error texts (streaming, indexed, `dataset::read`).
fn rejected_everywhere(bytes: &[u8], what: &str) -> Vec<String> {
    let errs = errors(bytes, what);
    assert_eq!(errs.len(), 2, "{what}: both readers must fail: {errs:?}");
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("edited.mcap");
    std::fs::write(&path, bytes).expect("write");
    let read = dataset::read(&path, &ReadOptions::default());
    let read_err = match read {
        Ok(r) => panic!(
            "{what}: dataset::read accepted the file with {} frames",
            r.frames.len()
        ),
        Err(e) => e,
    };
    errs.iter()
        .chain([&read_err])
        .map(ToString::to_string)
        .collect()
}

fn record_at(bytes: &[u8], opcode: u8) -> usize {
    records(bytes)
        .into_iter()
        .find(|&(op, _)| op == opcode)
        .map(|(_, at)| at)
        .expect("record present")
}

#[test]
fn issue_11_statistics_edit_72_to_70_frames_is_an_error_not_70_frames() {
    let good = recording(72);
    let summary = mcap::Summary::read(&good)
        .expect("summary")
        .expect("has one");
    let frame_channel = summary
        .channels
        .values()
        .find(|c| c.topic == dataset::FRAME_TOPIC)
        .expect("frame channel")
        .id;
    let stats = record_at(&good, 0x0B);
    let mut pattern = frame_channel.to_le_bytes().to_vec();
    pattern.extend_from_slice(&72u64.to_le_bytes());
    let at = stats
        + good[stats..]
            .windows(pattern.len())
            .position(|w| w == pattern)
            .expect("frame count in the statistics");
    let mut edited = good.clone();
    edited[at + 2] = 70; // the one-byte edit of the report
    let texts = rejected_everywhere(&edited, "statistics edit");
    assert!(
        texts
            .iter()
            .all(|t| t.contains("crc") || t.contains("statistics")),
        "{texts:?}"
    );
    // The same edit with both CRCs recomputed: the cross-check still finds it.
    fix_crcs(&mut edited);
    let texts = rejected_everywhere(&edited, "statistics edit, crcs fixed");
    assert!(
        texts.iter().all(|t| t.contains("statistics")),
        "the error must name the statistics: {texts:?}"
    );
}

#[test]
fn issue_11_data_end_and_footer_crc_flips_are_errors() {
    let good = valid();
    for (opcode, field) in [(0x0F, 9), (0x02, 9 + 16)] {
        for bit in [0, 13, 31] {
            let mut bad = good.clone();
            bad[record_at(&good, opcode) + field + bit / 8] ^= 1 << (bit % 8);
            let texts = rejected_everywhere(&bad, &format!("crc flip {opcode:#x} bit {bit}"));
            assert!(texts.iter().all(|t| t.contains("crc")), "{texts:?}");
        }
    }
}

#[test]
fn issue_11_concatenated_files_and_trailing_bytes_are_errors() {
    let (a, b) = (valid(), recording(5));
    let cases = [
        ("a+a", [a.clone(), a.clone()].concat()),
        ("a+b", [a.clone(), b.clone()].concat()),
        ("b+a", [b, a.clone()].concat()),
        ("a+one byte", [a.clone(), vec![0]].concat()),
        ("a+magic", [a, mcap::MAGIC.to_vec()].concat()),
    ];
    for (what, bytes) in cases {
        let texts = rejected_everywhere(&bytes, what);
        assert!(
            texts[1].contains("appended") || texts[1].contains("trailing"),
            "{what}: {texts:?}"
        );
    }
}

/// Reads `bytes` with both readers; `Ok` only if both accept every frame.
fn read_both(bytes: &[u8]) -> Option<(Header, Vec<Frame>, Header, Vec<Frame>)> {
    let s = McapReader::new(Cursor::new(bytes), "<s>".into(), ReadOptions::default()).ok()?;
    let sh = s.header().clone();
    let sf: Vec<Frame> = s.collect::<Result<_, _>>().ok()?;
    let i =
        McapIndexedReader::from_bytes(bytes.to_vec(), "<i>".into(), ReadOptions::default()).ok()?;
    let ih = i.header().clone();
    let fi: Vec<Frame> = i.collect::<Result<_, _>>().ok()?;
    Some((sh, sf, ih, fi))
}

/// Every bit of a small file (every byte for the streaming reader).
#[test]
fn issue_11_every_single_bit_flip_is_rejected_or_harmless() {
    let good = recording(3);
    let (header, frames, ..) = read_both(&good).expect("valid");
    let mut accepted = 0;
    for at in 0..good.len() {
        for bit in 0..8 {
            let mut bad = good.clone();
            bad[at] ^= 1 << bit;
            // Each reader on its own: a reader that accepts must give the same data.
            if let Ok(r) =
                McapIndexedReader::from_bytes(bad.clone(), "<flip>".into(), ReadOptions::default())
            {
                let h = r.header().clone();
                if let Ok(f) = r.collect::<Result<Vec<_>, _>>() {
                    accepted += 1;
                    assert!(
                        h == header && f == frames,
                        "indexed: flip of bit {bit} at byte {at} changed the data silently"
                    );
                }
            }
            // The streaming reader is slower in debug builds: one bit per byte.
            if bit != at % 8 {
                continue;
            }
            if let Ok(r) = McapReader::new(
                Cursor::new(&bad[..]),
                "<flip>".into(),
                ReadOptions::default(),
            ) {
                let h = r.header().clone();
                if let Ok(f) = r.collect::<Result<Vec<_>, _>>() {
                    assert!(
                        h == header && f == frames,
                        "streaming: flip of bit {bit} at byte {at} changed the data silently"
                    );
                }
            }
        }
    }
    // Every byte of a clothtool MCAP file is covered by a CRC or checked exactly.
    assert_eq!(
        accepted, 0,
        "the indexed reader accepted {accepted} flipped files"
    );
}

#[test]
fn issue_11_header_metadata_bit_flips_are_errors() {
    let good = valid();
    let at = record_at(&good, 0x0C);
    let len = 9 + u64::from_le_bytes(good[at + 1..at + 9].try_into().expect("8")) as usize;
    for byte in at..at + len {
        let mut bad = good.clone();
        bad[byte] ^= 0x04;
        let errs = errors(&bad, "<flip>");
        assert_eq!(
            errs.len(),
            2,
            "a flip at byte {byte} of the header metadata was accepted: {errs:?}"
        );
    }
}

#[test]
fn layout_version_1_files_still_read() {
    // Written by the clothtool before layout version 2 (delta frames) from
    // tests/data/valid_3x3.xml: `clothtool convert valid_3x3.xml layout_v1.mcap`.
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let old = dataset::read(dir.join("mcap/layout_v1.mcap"), &ReadOptions::default())
        .expect("a layout 1 file reads");
    let xml = dataset::read(dir.join("valid_3x3.xml"), &ReadOptions::default()).expect("xml");
    assert_eq!(old.frames, xml.frames);
    assert_eq!(old.header.cloth, xml.header.cloth);
    let bytes = std::fs::read(dir.join("mcap/layout_v1.mcap")).expect("read");
    let r =
        McapIndexedReader::from_bytes(bytes, "v1".into(), ReadOptions::default()).expect("indexed");
    assert_eq!(r.verify().expect("every chunk checks"), 3);
}

#[test]
fn issue_11_verify_checks_the_visual_chunks_too() {
    let good = valid();
    let chunks: Vec<usize> = records(&good)
        .into_iter()
        .filter(|&(op, _)| op == 0x06)
        .map(|(_, at)| at)
        .collect();
    let ok = McapIndexedReader::from_bytes(good.clone(), "ok".into(), ReadOptions::default())
        .expect("valid");
    assert_eq!(ok.verify().expect("valid file verifies"), 66);
    // Chunk 1 is the first group's visual chunk: damage its CRC and re-sign the file.
    let mut bad = good;
    bad[chunks[1] + 9 + 24] ^= 0x01;
    fix_crcs(&mut bad);
    let r = McapIndexedReader::from_bytes(bad, "bad".into(), ReadOptions::default())
        .expect("the summary is consistent");
    // Reading frames never decompresses a visual chunk...
    assert_eq!(r.read_range(0..66).expect("frames").len(), 66);
    // ...validation does.
    let e = r.verify().expect_err("the visual chunk's CRC is wrong");
    assert!(e.to_string().contains("crc mismatch"), "{e}");
    assert!(
        e.to_string()
            .contains(&format!("chunk at offset {}", chunks[1])),
        "{e}"
    );
}
