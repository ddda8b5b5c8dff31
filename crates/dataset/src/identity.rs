//! Recording identity: a content hash that is the same for one recording in any format.
//!
//! [`RecordingId`] is the BLAKE3 hash of a canonical binary encoding of the header (all
//! of it but the writer string and schema version) and of every frame, plus the frame
//! count. Both writers compute it while writing (an [`IdentityHasher`] fed each frame)
//! and store it after the last frame, where it is known:
//!
//! - XML: a processing instruction after the root element, the file's last line:
//!   `<?clothtool-identity frames="72" blake3="…64 hex digits…"?>`. XML readers,
//!   clothtool's included, skip processing instructions.
//! - MCAP: a `clothtool.identity` metadata record with the keys `frames` and `blake3`,
//!   found through the summary's metadata index.
//!
//! [`stored_identity`] reads it back cheaply (the XML file's last bytes, the MCAP
//! footer and summary); [`compute_identity`] reads the whole recording for files that
//! have none (older files, the public dataset's layout). Floats are hashed by their
//! bits, so a copy converted between formats (both store f32 values exactly) keeps
//! its identity, and any changed value changes it. Opaque children ([`crate::Opaque`],
//! kept from another layout) are not part of it: a positional file read without them and
//! its converted copy, which carries them, are the same recording.

use std::fmt;
use std::fs::File;
use std::io::{Read, Seek, SeekFrom};
use std::path::Path;
use std::sync::Arc;

use crate::error::{DatasetError, Result};
use crate::model::{Frame, Header};
use crate::recording::Format;
use crate::xml::ReadOptions;

/// Name of the MCAP metadata record that holds the identity.
pub const IDENTITY_METADATA: &str = "clothtool.identity";

/// Target of the XML processing instruction that holds the identity.
const XML_PI: &str = "clothtool-identity";

/// Bytes read from the end of an XML file to find the identity (the instruction is
/// about 110 bytes; the rest tolerates trailing whitespace).
const XML_TAIL: u64 = 1024;

/// Largest MCAP summary section read to find the identity (a 100k-frame recording's
/// summary is well under 1 MiB).
const MCAP_SUMMARY_LIMIT: u64 = 64 << 20;

/// Domain separation: a different encoding gets a different version here.
const DOMAIN: &[u8] = b"clothtool recording identity v1\0";

/// The identity of a recording: frame count and BLAKE3 content hash.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RecordingId {
    /// Frames in the recording.
    pub frames: u64,
    /// BLAKE3 hash of the canonical encoding of header and frames.
    pub digest: [u8; 32],
}

impl RecordingId {
    /// The digest as 64 lowercase hex digits.
    pub fn digest_hex(&self) -> String {
        self.digest.iter().map(|b| format!("{b:02x}")).collect()
    }

    /// Parses the on-disk pair (`frames` decimal, `blake3` 64 hex digits).
    fn parse(frames: &str, hex: &str) -> Option<Self> {
        let frames = frames.parse().ok()?;
        if hex.len() != 64 {
            return None;
        }
        let mut digest = [0u8; 32];
        for (i, d) in digest.iter_mut().enumerate() {
            *d = u8::from_str_radix(hex.get(2 * i..2 * i + 2)?, 16).ok()?;
        }
        Some(RecordingId { frames, digest })
    }

    /// The XML processing instruction that stores this identity (no newline).
    pub(crate) fn xml_instruction(&self) -> String {
        format!(
            "<?{XML_PI} frames=\"{}\" blake3=\"{}\"?>",
            self.frames,
            self.digest_hex()
        )
    }

    /// The keys of the MCAP identity metadata record.
    pub(crate) fn mcap_metadata(&self) -> std::collections::BTreeMap<String, String> {
        std::collections::BTreeMap::from([
            ("frames".to_owned(), self.frames.to_string()),
            ("blake3".to_owned(), self.digest_hex()),
        ])
    }
}

impl fmt::Display for RecordingId {
    /// `72 frames, blake3 0123456789abcdef` (the first 16 hex digits).
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let hex = self.digest_hex();
        write!(f, "{} frames, blake3 {}", self.frames, &hex[..16])
    }
}

/// Computes a [`RecordingId`] from a header and the frames that follow it.
#[derive(Debug, Clone)]
pub struct IdentityHasher {
    hasher: blake3::Hasher,
    frames: u64,
    scratch: Vec<u8>,
}

impl IdentityHasher {
    /// Starts a hash with the recording's header.
    pub fn new(header: &Header) -> Self {
        let mut hasher = blake3::Hasher::new();
        hasher.update(DOMAIN);
        let mut b = Vec::with_capacity(4096);
        encode_header(header, &mut b);
        hasher.update(&b);
        IdentityHasher {
            hasher,
            frames: 0,
            scratch: b,
        }
    }

    /// Adds the next frame.
    pub fn update(&mut self, frame: &Frame) {
        self.scratch.clear();
        encode_frame(frame, &mut self.scratch);
        self.hasher.update(&self.scratch);
        self.frames += 1;
    }

    /// The identity of the header and the frames added so far.
    pub fn identity(&self) -> RecordingId {
        let mut h = self.hasher.clone();
        h.update(&self.frames.to_le_bytes());
        RecordingId {
            frames: self.frames,
            digest: *h.finalize().as_bytes(),
        }
    }
}

fn put_str(b: &mut Vec<u8>, s: &str) {
    b.extend_from_slice(&(s.len() as u64).to_le_bytes());
    b.extend_from_slice(s.as_bytes());
}

fn put_f32s(b: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        b.extend_from_slice(&x.to_bits().to_le_bytes());
    }
}

fn encode_header(h: &Header, b: &mut Vec<u8>) {
    let c = &h.cloth;
    put_str(b, &c.name);
    for v in [c.rows, c.cols, c.particle_count] {
        b.extend_from_slice(&v.to_le_bytes());
    }
    for v in [
        c.size_m[0],
        c.size_m[1],
        c.particle_radius_m,
        h.sample_rate_hz,
    ] {
        b.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    b.extend_from_slice(&(c.triangles.len() as u64).to_le_bytes());
    for t in &c.triangles {
        for p in t {
            b.extend_from_slice(&p.to_le_bytes());
        }
    }
    put_str(b, h.up_axis.as_str());
    put_str(b, &h.length_unit);
    put_str(b, &h.time_unit);
    b.extend_from_slice(&(h.grasp_points.len() as u64).to_le_bytes());
    for g in &h.grasp_points {
        put_str(b, &g.name);
        put_str(b, g.kind.as_str());
        b.extend_from_slice(&(g.particles.len() as u64).to_le_bytes());
        for p in &g.particles {
            b.extend_from_slice(&p.to_le_bytes());
        }
    }
    let t = &h.task;
    put_str(b, &t.sequence);
    b.extend_from_slice(&(t.path.len() as u64).to_le_bytes());
    for s in &t.path {
        put_str(b, s);
    }
    b.extend_from_slice(&t.repetition.to_le_bytes());
    match t.seed {
        Some(s) => {
            b.push(1);
            b.extend_from_slice(&s.to_le_bytes());
        }
        None => b.push(0),
    }
    b.extend_from_slice(&(t.tags.len() as u64).to_le_bytes());
    for (k, v) in &t.tags {
        put_str(b, k);
        put_str(b, v);
    }
}

fn encode_frame(f: &Frame, b: &mut Vec<u8>) {
    b.extend_from_slice(&f.index.to_le_bytes());
    b.extend_from_slice(&f.t_ns.to_le_bytes());
    b.extend_from_slice(&(f.positions.len() as u64).to_le_bytes());
    for p in &f.positions {
        put_f32s(b, p);
    }
    for c in &f.controllers {
        put_f32s(b, &c.position);
        put_f32s(b, &c.orientation);
        put_f32s(b, &[c.trigger]);
        put_f32s(b, &c.trackpad_axis);
        b.extend_from_slice(&[u8::from(c.grip), u8::from(c.trackpad), u8::from(c.tracked)]);
    }
    for g in &f.grasp_points {
        put_f32s(b, &g.position);
        put_f32s(b, &g.orientation);
        b.extend_from_slice(&g.holder.code().to_le_bytes());
    }
}

/// The identity stored in the recording at `path` by the writer, if any; reads only
/// the file's end (XML) or its footer and summary (MCAP).
///
/// `Ok(None)` for a file without one (written before identities, or by another
/// program) and for a stored identity that cannot be parsed: the caller then falls
/// back on [`compute_identity`].
///
/// # Errors
/// If the file cannot be opened or read, or its extension names no format.
pub fn stored_identity(path: impl AsRef<Path>) -> Result<Option<RecordingId>> {
    let path = path.as_ref();
    let name: Arc<str> = path.display().to_string().into();
    let io = |e| DatasetError::io(&name, e);
    let format = Format::from_path(path)?;
    let mut f = File::open(path).map_err(io)?;
    let len = f.metadata().map_err(io)?.len();
    match format {
        Format::Xml => {
            let start = len.saturating_sub(XML_TAIL);
            let tail = read_at(&mut f, start, len - start).map_err(io)?;
            Ok(parse_xml_tail(&tail))
        }
        Format::Mcap => stored_mcap_identity(&mut f, len).map_err(io),
    }
}

fn read_at(f: &mut File, offset: u64, len: u64) -> std::io::Result<Vec<u8>> {
    f.seek(SeekFrom::Start(offset))?;
    let mut buf = Vec::with_capacity(len as usize);
    f.take(len).read_to_end(&mut buf)?;
    Ok(buf)
}

/// The identity in the processing instruction that ends `tail`, if it is the last
/// thing in the file (only whitespace after it).
fn parse_xml_tail(tail: &[u8]) -> Option<RecordingId> {
    let text = std::str::from_utf8(tail.trim_ascii_end()).ok()?;
    let body = text.strip_suffix("?>")?;
    let open = format!("<?{XML_PI} ");
    let body = &body[body.rfind(&open)? + open.len()..];
    let (mut frames, mut hex) = (None, None);
    for part in body.split_ascii_whitespace() {
        let (key, value) = part.split_once('=')?;
        let value = value.strip_prefix('"')?.strip_suffix('"')?;
        match key {
            "frames" => frames = Some(value),
            "blake3" => hex = Some(value),
            _ => {}
        }
    }
    RecordingId::parse(frames?, hex?)
}

/// Footer record (opcode, length, summary start, summary offset start, CRC) + magic.
const MCAP_FOOTER_TAIL: u64 = 1 + 8 + 8 + 8 + 4 + 8;

fn stored_mcap_identity(f: &mut File, len: u64) -> std::io::Result<Option<RecordingId>> {
    if len < MCAP_FOOTER_TAIL + 8 {
        return Ok(None);
    }
    let tail = read_at(f, len - MCAP_FOOTER_TAIL, MCAP_FOOTER_TAIL)?;
    let footer = match mcap::read::LinearReader::sans_magic(&tail[..tail.len() - 8]).next() {
        Some(Ok(mcap::records::Record::Footer(footer))) if tail.ends_with(mcap::MAGIC) => footer,
        _ => return Ok(None),
    };
    let summary_end = len - MCAP_FOOTER_TAIL;
    let start = footer.summary_start;
    if start == 0 || start >= summary_end || summary_end - start > MCAP_SUMMARY_LIMIT {
        return Ok(None);
    }
    let summary = read_at(f, start, summary_end - start)?;
    let index = mcap::read::LinearReader::sans_magic(&summary).find_map(|r| match r {
        Ok(mcap::records::Record::MetadataIndex(i)) if i.name == IDENTITY_METADATA => Some(i),
        _ => None,
    });
    let Some(index) = index else {
        return Ok(None);
    };
    if index.length > MCAP_SUMMARY_LIMIT || index.offset.saturating_add(index.length) > start {
        return Ok(None);
    }
    let record = read_at(f, index.offset, index.length)?;
    let metadata = match mcap::read::LinearReader::sans_magic(&record).next() {
        Some(Ok(mcap::records::Record::Metadata(m))) if m.name == IDENTITY_METADATA => m,
        _ => return Ok(None),
    };
    let get = |k: &str| metadata.metadata.get(k).map(String::as_str);
    Ok(get("frames")
        .zip(get("blake3"))
        .and_then(|(frames, hex)| RecordingId::parse(frames, hex)))
}

/// Reads the whole recording at `path` and computes its identity.
///
/// # Errors
/// Any read error of the recording (the first invalid frame included).
pub fn compute_identity(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<RecordingId> {
    let mut src = crate::recording::open(path, opts)?;
    let mut hasher = IdentityHasher::new(src.header());
    for frame in src.by_ref() {
        hasher.update(&frame?);
    }
    Ok(hasher.identity())
}

/// The identity of the recording at `path`: the stored one, else computed by reading
/// the whole file.
///
/// # Errors
/// As [`stored_identity`] and [`compute_identity`].
pub fn identity(path: impl AsRef<Path>, opts: &ReadOptions) -> Result<RecordingId> {
    let path = path.as_ref();
    match stored_identity(path)? {
        Some(id) => Ok(id),
        None => compute_identity(path, opts),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Holder;

    fn frames(n: u32) -> (Header, Vec<Frame>) {
        let header = Header::for_grid(crate::model::ClothInfo::grid("n", 3, 3, 0.2, 0.2));
        let rest: Vec<[f32; 3]> = (0..9).map(|p| header.cloth.grid_rest_position(p)).collect();
        let frames = (0..n)
            .map(|i| Frame::new(i, u64::from(i) * 100_000_000, rest.clone()))
            .collect();
        (header, frames)
    }

    fn id_of(header: &Header, frames: &[Frame]) -> RecordingId {
        let mut h = IdentityHasher::new(header);
        frames.iter().for_each(|f| h.update(f));
        h.identity()
    }

    #[test]
    fn any_changed_value_changes_the_identity() {
        let (header, frames) = frames(4);
        let base = id_of(&header, &frames);
        assert_eq!(base, id_of(&header, &frames), "deterministic");
        assert_eq!(base.frames, 4);
        let mut moved = frames.clone();
        moved[2].positions[5][1] = f32::from_bits(moved[2].positions[5][1].to_bits() + 1);
        assert_ne!(base, id_of(&header, &moved));
        let mut held = frames.clone();
        held[1].grasp_points[3].holder = Holder::Left;
        assert_ne!(base, id_of(&header, &held));
        let mut relabelled = header.clone();
        relabelled.task.path = vec!["FL".into()];
        assert_ne!(base, id_of(&relabelled, &frames));
        assert_ne!(base, id_of(&header, &frames[..3]));
        let mut rewritten = header.clone();
        rewritten.writer = "clothtool 9.9.9".into();
        assert_eq!(
            base,
            id_of(&rewritten, &frames),
            "the writer is not content"
        );
    }

    #[test]
    fn xml_tail_is_found_only_at_the_end() {
        let id = RecordingId {
            frames: 72,
            digest: [0xab; 32],
        };
        let file = format!("</recording>\n{}\n\n", id.xml_instruction());
        assert_eq!(parse_xml_tail(file.as_bytes()), Some(id));
        let later = format!("{}\n<!-- edited -->\n", id.xml_instruction());
        assert_eq!(parse_xml_tail(later.as_bytes()), None);
        let short = id.xml_instruction().replace("ab\"", "\"");
        assert_eq!(parse_xml_tail(short.as_bytes()), None);
        assert_eq!(parse_xml_tail(b"</recording>\n"), None);
    }
}
