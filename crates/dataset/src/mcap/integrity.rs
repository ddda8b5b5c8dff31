//! Whole-file integrity of an MCAP recording, checked before the indexed reader trusts
//! its summary (`docs/format-mcap.md`, "Integrity").
//!
//! One pass over the record headers from the first byte to the last (record bodies are
//! skipped, chunks are not decompressed):
//!
//! - magic at both ends, a Header record first, exactly one Footer followed by the end
//!   magic and nothing else (so a second file appended, or any trailing byte, fails);
//! - the data-section CRC (DataEnd) over every byte before it, and the summary CRC
//!   (Footer) over the summary section and the footer's offsets; neither may be absent;
//! - the summary cross-checked against the data section: every chunk index names a chunk
//!   record with the same offset, length, times, sizes and compression, and its message
//!   index offsets name the message index records written after that chunk; metadata
//!   indexes match the metadata records; the Statistics counts equal what the data
//!   section holds (chunks, metadata, attachments, messages per channel, first and last
//!   log time); summary offsets match the summary's record groups.
//!
//! Chunk contents are checked when a chunk is decompressed ([`check_chunk`]): its CRC,
//! and that its messages are exactly the ones its message indexes list.

use std::collections::BTreeMap;
use std::ops::Range;
use std::sync::Arc;

use mcap::records::{
    self, ChunkHeader, MessageIndexEntry, Metadata, Record, Statistics, SummaryOffset, op,
};

use crate::error::DatasetError;

/// A chunk record of the data section with the message index entries written after it.
pub(crate) struct Chunk {
    /// Offset of the record's opcode.
    pub offset: u64,
    /// Length of the whole record (opcode and length field included).
    pub length: u64,
    pub header: ChunkHeader,
    /// The compressed records, as a byte range of the file.
    pub data: Range<usize>,
    /// Message index entries per channel (from the data section's message index records).
    pub index: BTreeMap<u16, Vec<MessageIndexEntry>>,
}

impl Chunk {
    /// Messages on `channel` the message indexes list for this chunk.
    pub fn count(&self, channel: u16) -> usize {
        self.index.get(&channel).map_or(0, Vec::len)
    }
}

/// What a verified file holds.
pub(crate) struct Verified {
    /// Every chunk, in file order.
    pub chunks: Vec<Chunk>,
    /// Channels of the summary by id.
    pub channels: BTreeMap<u16, records::Channel>,
    /// Metadata records of the data section, in file order.
    pub metadata: Vec<Metadata>,
    pub stats: Statistics,
}

/// Why a file could not be verified.
pub(crate) enum Failure {
    /// The file ends before its footer or has no summary: the streaming reader can
    /// still read (and locate the damage in) what is there.
    NoSummary(DatasetError),
    /// Anything else: the file is corrupt.
    Invalid(DatasetError),
}

impl Failure {
    pub fn into_error(self) -> DatasetError {
        match self {
            Failure::NoSummary(e) | Failure::Invalid(e) => e,
        }
    }
}

const RECORD_HEADER: usize = 9;
const FOOTER_BODY: usize = 8 + 8 + 4;

fn err(file: &Arc<str>, msg: String) -> DatasetError {
    DatasetError::Mcap {
        file: file.clone(),
        msg,
        frame: None,
    }
}

fn le_u64(b: &[u8], at: usize) -> u64 {
    u64::from_le_bytes(b[at..at + 8].try_into().expect("8 bytes"))
}

fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes"))
}

/// Checks the whole file's structure, CRCs and summary (see the module docs).
pub(crate) fn verify(bytes: &[u8], file: &Arc<str>) -> Result<Verified, Failure> {
    let bad = |msg: String| Failure::Invalid(err(file, msg));
    let magic = mcap::MAGIC;
    if !bytes.starts_with(magic) {
        return Err(bad("not an MCAP file (bad magic)".into()));
    }
    let len = bytes.len();
    let mut at = magic.len();
    let mut data_end: Option<usize> = None;
    let mut footer: Option<(usize, records::Footer)> = None;
    let mut chunks: Vec<Chunk> = Vec::new();
    // Message index records: (offset, total length, chunk they follow, record).
    let mut indexes: Vec<(u64, u64, Option<usize>, records::MessageIndex)> = Vec::new();
    let mut metadata: Vec<(u64, u64, Metadata)> = Vec::new();
    let mut attachments = 0u32;
    // Summary section.
    let mut channels: BTreeMap<u16, records::Channel> = BTreeMap::new();
    let mut schemas = 0u32;
    let mut stats: Vec<Statistics> = Vec::new();
    let mut chunk_indexes: Vec<records::ChunkIndex> = Vec::new();
    let mut metadata_indexes: Vec<records::MetadataIndex> = Vec::new();
    let mut attachment_indexes = 0u32;
    let mut summary_offsets: Vec<SummaryOffset> = Vec::new();
    let mut first_offset: Option<usize> = None;
    // (opcode, start, length) of runs of equal opcodes in the summary section.
    let mut groups: Vec<(u8, u64, u64)> = Vec::new();
    let mut records = 0u64;
    let mut data_crc_mismatch: Option<String> = None;
    while footer.is_none() {
        if at + RECORD_HEADER > len {
            return Err(Failure::NoSummary(err(
                file,
                format!(
                    "truncated file: it ends at byte {len} inside or before record {} (no footer)",
                    records + 1
                ),
            )));
        }
        let opcode = bytes[at];
        let body_len = le_u64(bytes, at + 1);
        let body_start = at + RECORD_HEADER;
        let end = usize::try_from(body_len)
            .ok()
            .and_then(|l| body_start.checked_add(l))
            .filter(|&e| e <= len);
        let Some(end) = end else {
            return Err(Failure::NoSummary(err(
                file,
                format!(
                    "truncated file: record {} (opcode {opcode:#04x}) at offset {at} claims {body_len} bytes, the file has {} left",
                    records + 1,
                    len - body_start
                ),
            )));
        };
        records += 1;
        let body = &bytes[body_start..end];
        let here = format!("record {records} (opcode {opcode:#04x}) at offset {at}");
        if records == 1 && opcode != op::HEADER {
            return Err(bad(format!("{here}: the first record is not a header")));
        }
        let in_summary = data_end.is_some();
        if opcode == op::FOOTER {
            if body.len() != FOOTER_BODY {
                return Err(bad(format!("{here}: footer of {} bytes", body.len())));
            }
            let f = records::Footer {
                summary_start: le_u64(body, 0),
                summary_offset_start: le_u64(body, 8),
                summary_crc: le_u32(body, 16),
            };
            footer = Some((at, f));
            at = end;
            break;
        }
        let record = mcap::parse_record(opcode, body)
            .map_err(|e| bad(format!("{here}: {}", super::read::describe(&e))))?;
        if in_summary {
            match groups.last_mut() {
                Some(g) if g.0 == opcode => g.2 += (end - at) as u64,
                _ => groups.push((opcode, at as u64, (end - at) as u64)),
            }
        }
        match (in_summary, record) {
            (_, Record::Header(_)) if records == 1 => {}
            (false, Record::DataEnd(d)) => {
                let calculated = crc32fast::hash(&bytes[..at]);
                if d.data_section_crc == 0 {
                    return Err(bad(format!(
                        "{here}: the data-section crc is missing (0; clothtool always writes it, expected {calculated:#010x})"
                    )));
                }
                if d.data_section_crc != calculated {
                    // Reported at the end, naming the damaged chunk if one is.
                    data_crc_mismatch = Some(format!(
                        "data-section crc mismatch (stored {:#010x}, computed {calculated:#010x})",
                        d.data_section_crc
                    ));
                }
                data_end = Some(end);
            }
            (false, Record::Chunk { header, data }) => {
                let data_len = data.len();
                chunks.push(Chunk {
                    offset: at as u64,
                    length: (end - at) as u64,
                    header,
                    data: end - data_len..end,
                    index: BTreeMap::new(),
                });
            }
            (false, Record::MessageIndex(m)) => {
                let follows = if chunks.is_empty() {
                    None
                } else {
                    Some(chunks.len() - 1)
                };
                indexes.push((at as u64, (end - at) as u64, follows, m));
            }
            (false, Record::Metadata(m)) => metadata.push((at as u64, (end - at) as u64, m)),
            // parse_record has checked the attachment's CRC.
            (false, Record::Attachment { .. }) => attachments += 1,
            (false, Record::Message { .. }) => {
                return Err(bad(format!(
                    "{here}: a message outside any chunk (clothtool writes every message in a chunk)"
                )));
            }
            (false, Record::Schema { .. } | Record::Channel(_)) => {}
            (true, Record::Schema { .. }) => schemas += 1,
            (true, Record::Channel(c)) => {
                if channels.insert(c.id, c).is_some() {
                    return Err(bad(format!("{here}: a second summary channel record")));
                }
            }
            (true, Record::Statistics(s)) => stats.push(s),
            (true, Record::ChunkIndex(c)) => chunk_indexes.push(c),
            (true, Record::MetadataIndex(m)) => metadata_indexes.push(m),
            (true, Record::AttachmentIndex(_)) => attachment_indexes += 1,
            (true, Record::SummaryOffset(s)) => {
                first_offset.get_or_insert(at);
                summary_offsets.push(s);
            }
            (_, Record::Unknown { .. }) => {}
            (_, other) => {
                let place = if in_summary { "summary" } else { "data" };
                return Err(bad(format!(
                    "{here}: unexpected {} record in the {place} section",
                    super::read::record_kind(&other)
                )));
            }
        }
        if first_offset.is_some() && opcode != op::SUMMARY_OFFSET {
            return Err(bad(format!("{here}: a record after the summary offsets")));
        }
        at = end;
    }
    let (footer_at, footer) = footer.expect("the loop ends at the footer");
    let trailing = len - at;
    if trailing < magic.len() || &bytes[at..at + magic.len()] != magic {
        return Err(bad(format!(
            "no end magic after the footer at offset {footer_at}"
        )));
    }
    if trailing > magic.len() {
        let extra = trailing - magic.len();
        let what = if bytes[at + magic.len()..].starts_with(magic) {
            "another MCAP file is appended"
        } else {
            "trailing data"
        };
        return Err(bad(format!(
            "{what}: {extra} bytes after the end magic at offset {}",
            at + magic.len()
        )));
    }
    let Some(data_end) = data_end else {
        return Err(bad(
            "no data-end record before the footer (the data-section crc is missing)".into(),
        ));
    };
    if footer.summary_start == 0 {
        return Err(Failure::NoSummary(err(
            file,
            "no summary section (the streaming reader can still read it)".into(),
        )));
    }
    if footer.summary_start != data_end as u64 {
        return Err(bad(format!(
            "footer: summary start {} but the summary section starts at {data_end}",
            footer.summary_start
        )));
    }
    let want_offset_start = first_offset.map_or(0, |o| o as u64);
    if footer.summary_offset_start != want_offset_start {
        return Err(bad(format!(
            "footer: summary offset start {} but the summary offsets start at {want_offset_start}",
            footer.summary_offset_start
        )));
    }
    let calculated = crc32fast::hash(&bytes[data_end..footer_at + RECORD_HEADER + 16]);
    if footer.summary_crc == 0 {
        return Err(bad(format!(
            "footer: the summary crc is missing (0; clothtool always writes it, expected {calculated:#010x})"
        )));
    }
    if footer.summary_crc != calculated {
        return Err(bad(format!(
            "footer: summary crc mismatch (stored {:#010x}, computed {calculated:#010x})",
            footer.summary_crc
        )));
    }

    // Summary offsets must describe the summary's record groups.
    let mut offsets: Vec<(u8, u64, u64)> = summary_offsets
        .iter()
        .map(|s| (s.group_opcode, s.group_start, s.group_length))
        .collect();
    offsets.sort_unstable_by_key(|g| g.1);
    let described: Vec<(u8, u64, u64)> = groups
        .iter()
        .copied()
        .filter(|g| g.0 != op::SUMMARY_OFFSET)
        .collect();
    if offsets != described {
        return Err(bad(format!(
            "summary offsets {offsets:?} do not match the summary's record groups {described:?}"
        )));
    }

    // Message index records belong to the chunk they follow.
    for (offset, _, follows, m) in &indexes {
        let Some(j) = *follows else {
            return Err(bad(format!(
                "message index at offset {offset} precedes every chunk"
            )));
        };
        if chunks[j]
            .index
            .insert(m.channel_id, m.records.clone())
            .is_some()
        {
            return Err(bad(format!(
                "message index at offset {offset}: a second index of channel {} for the chunk at offset {}",
                m.channel_id, chunks[j].offset
            )));
        }
    }

    // Chunk indexes <-> chunk records.
    if chunk_indexes.len() != chunks.len() {
        return Err(bad(format!(
            "chunk index: the summary lists {} chunks, the data section holds {}",
            chunk_indexes.len(),
            chunks.len()
        )));
    }
    chunk_indexes.sort_unstable_by_key(|c| c.chunk_start_offset);
    for (ci, c) in chunk_indexes.iter().zip(&chunks) {
        let what = format!("chunk index of the chunk at offset {}", c.offset);
        let h = &c.header;
        let mismatch = if ci.chunk_start_offset != c.offset {
            Some(format!("offset {}", ci.chunk_start_offset))
        } else if ci.chunk_length != c.length {
            Some(format!("length {} (record: {})", ci.chunk_length, c.length))
        } else if ci.message_start_time != h.message_start_time
            || ci.message_end_time != h.message_end_time
        {
            Some(format!(
                "times {}..{} (chunk: {}..{})",
                ci.message_start_time,
                ci.message_end_time,
                h.message_start_time,
                h.message_end_time
            ))
        } else if ci.uncompressed_size != h.uncompressed_size
            || ci.compressed_size != c.data.len() as u64
            || ci.compression != h.compression
        {
            Some(format!(
                "sizes or compression ({} / {} / {:?}, chunk: {} / {} / {:?})",
                ci.uncompressed_size,
                ci.compressed_size,
                ci.compression,
                h.uncompressed_size,
                c.data.len(),
                h.compression
            ))
        } else {
            None
        };
        if let Some(m) = mismatch {
            return Err(bad(format!("{what}: {m}")));
        }
        let mut listed: Vec<(u16, u64)> = ci
            .message_index_offsets
            .iter()
            .map(|(&ch, &o)| (ch, o))
            .collect();
        listed.sort_unstable();
        let mut actual: Vec<(u16, u64)> = Vec::new();
        let mut total = 0;
        for (offset, length, follows, m) in &indexes {
            if follows.is_some_and(|j| chunks[j].offset == c.offset) {
                actual.push((m.channel_id, *offset));
                total += length;
            }
        }
        actual.sort_unstable();
        if listed != actual || ci.message_index_length != total {
            return Err(bad(format!(
                "{what}: message index offsets {listed:?} (+{} bytes), the data section has {actual:?} (+{total} bytes)",
                ci.message_index_length
            )));
        }
    }

    // Metadata indexes <-> metadata records.
    let mut listed: Vec<(u64, u64, &str)> = metadata_indexes
        .iter()
        .map(|m| (m.offset, m.length, m.name.as_str()))
        .collect();
    listed.sort_unstable();
    let actual: Vec<(u64, u64, &str)> = metadata
        .iter()
        .map(|(o, l, m)| (*o, *l, m.name.as_str()))
        .collect();
    if listed != actual {
        return Err(bad(format!(
            "metadata index {listed:?} does not match the metadata records {actual:?}"
        )));
    }
    if attachment_indexes != attachments {
        return Err(bad(format!(
            "attachment index: the summary lists {attachment_indexes} attachments, the data section holds {attachments}"
        )));
    }

    // Statistics <-> data section.
    let stats = match <[Statistics; 1]>::try_from(stats) {
        Ok([s]) => s,
        Err(v) => {
            return Err(bad(format!(
                "statistics: the summary has {} statistics records (expected 1)",
                v.len()
            )));
        }
    };
    let mut per_channel: BTreeMap<u16, u64> = BTreeMap::new();
    for c in &chunks {
        for (&ch, e) in &c.index {
            *per_channel.entry(ch).or_default() += e.len() as u64;
        }
    }
    let channel_ids: std::collections::BTreeSet<u16> = per_channel
        .keys()
        .chain(stats.channel_message_counts.keys())
        .copied()
        .collect();
    for ch in channel_ids {
        let said = stats.channel_message_counts.get(&ch).copied().unwrap_or(0);
        let found = per_channel.get(&ch).copied().unwrap_or(0);
        if said != found {
            let topic = channels
                .get(&ch)
                .map_or_else(|| format!("channel {ch}"), |c| c.topic.clone());
            return Err(bad(format!(
                "statistics: {said} messages on {topic}, the message indexes list {found}"
            )));
        }
        if found > 0 && !channels.contains_key(&ch) {
            return Err(bad(format!(
                "messages on channel {ch}, which the summary does not list"
            )));
        }
    }
    let total: u64 = per_channel.values().sum();
    let with_messages = || chunks.iter().filter(|c| !c.index.is_empty());
    let (start, end) = (
        with_messages().map(|c| c.header.message_start_time).min(),
        with_messages().map(|c| c.header.message_end_time).max(),
    );
    let counts = [
        ("messages", stats.message_count, total),
        ("chunks", u64::from(stats.chunk_count), chunks.len() as u64),
        (
            "metadata records",
            u64::from(stats.metadata_count),
            metadata.len() as u64,
        ),
        (
            "attachments",
            u64::from(stats.attachment_count),
            u64::from(attachments),
        ),
        (
            "channels",
            u64::from(stats.channel_count),
            channels.len() as u64,
        ),
        ("schemas", u64::from(stats.schema_count), u64::from(schemas)),
        (
            "first log time",
            stats.message_start_time,
            start.unwrap_or(0),
        ),
        ("last log time", stats.message_end_time, end.unwrap_or(0)),
    ];
    for (what, said, found) in counts {
        if said != found {
            return Err(bad(format!(
                "statistics: {said} {what}, the file holds {found}"
            )));
        }
    }
    if let Some(msg) = data_crc_mismatch {
        let mut buf = Vec::new();
        for c in &chunks {
            if let Err(m) = check_chunk(bytes, c, &channels, 1 << 30, &mut buf) {
                return Err(bad(format!("{msg}: chunk at offset {}: {m}", c.offset)));
            }
        }
        return Err(bad(format!(
            "{msg}: the damage is outside the chunks' compressed records"
        )));
    }
    Ok(Verified {
        chunks,
        channels,
        metadata: metadata.into_iter().map(|(_, _, m)| m).collect(),
        stats,
    })
}

/// One message of a decompressed chunk.
pub(crate) struct ChunkMessage<'a> {
    pub channel: u16,
    pub sequence: u32,
    pub log_time: u64,
    pub data: &'a [u8],
}

/// Decompresses `chunk` into `buf` (reused), checks its CRC and that its messages are
/// exactly those its message indexes list (channel, log time, offset), and returns the
/// messages in order. `limit` bounds the uncompressed size.
pub(crate) fn check_chunk<'b>(
    bytes: &[u8],
    chunk: &Chunk,
    channels: &BTreeMap<u16, records::Channel>,
    limit: u64,
    buf: &'b mut Vec<u8>,
) -> Result<Vec<ChunkMessage<'b>>, String> {
    let h = &chunk.header;
    if h.uncompressed_size > limit {
        return Err(format!(
            "uncompressed size {} exceeds the limit of {limit}",
            h.uncompressed_size
        ));
    }
    let size = h.uncompressed_size as usize;
    let compressed = &bytes[chunk.data.clone()];
    buf.clear();
    match h.compression.as_str() {
        "zstd" => {
            buf.resize(size, 0);
            let n = zstd::bulk::decompress_to_buffer(compressed, &mut buf[..])
                .map_err(|e| format!("zstd: {e}"))?;
            if n != size {
                return Err(format!("decompresses to {n} bytes, the header says {size}"));
            }
        }
        "" => {
            if compressed.len() != size {
                return Err(format!(
                    "{} bytes, the header says {size}",
                    compressed.len()
                ));
            }
            buf.extend_from_slice(compressed);
        }
        other => return Err(format!("unsupported compression {other:?}")),
    }
    let crc = crc32fast::hash(buf);
    if h.uncompressed_crc == 0 {
        return Err(format!(
            "the chunk crc is missing (0; clothtool always writes it, expected {crc:#010x})"
        ));
    }
    if h.uncompressed_crc != crc {
        return Err(format!(
            "chunk crc mismatch (stored {:#010x}, computed {crc:#010x})",
            h.uncompressed_crc
        ));
    }
    let buf: &'b [u8] = buf;
    let mut out = Vec::new();
    let mut seen: BTreeMap<u16, usize> = BTreeMap::new();
    let (mut first, mut last) = (u64::MAX, 0u64);
    let mut at = 0usize;
    while at < buf.len() {
        if at + RECORD_HEADER > buf.len() {
            return Err(format!("truncated record at byte {at} of the chunk"));
        }
        let opcode = buf[at];
        let body_len = le_u64(buf, at + 1);
        let start = at + RECORD_HEADER;
        let end = usize::try_from(body_len)
            .ok()
            .and_then(|l| start.checked_add(l))
            .filter(|&e| e <= buf.len())
            .ok_or_else(|| format!("record at byte {at} of the chunk overruns it"))?;
        let body = &buf[start..end];
        match opcode {
            op::MESSAGE => {
                if body.len() < 22 {
                    return Err(format!("message record at byte {at} is too short"));
                }
                let channel = u16::from_le_bytes([body[0], body[1]]);
                let sequence = le_u32(body, 2);
                let log_time = le_u64(body, 6);
                if !channels.contains_key(&channel) {
                    return Err(format!(
                        "message at byte {at} on channel {channel}, which the summary does not list"
                    ));
                }
                let k = seen.entry(channel).or_default();
                let listed = chunk.index.get(&channel).and_then(|e| e.get(*k));
                if listed.is_none_or(|e| e.log_time != log_time || e.offset != at as u64) {
                    return Err(format!(
                        "message {k} of channel {channel} (byte {at}, log time {log_time}) is not the one the message index lists ({listed:?})"
                    ));
                }
                *k += 1;
                first = first.min(log_time);
                last = last.max(log_time);
                out.push(ChunkMessage {
                    channel,
                    sequence,
                    log_time,
                    data: &body[22..],
                });
            }
            op::SCHEMA => {}
            op::CHANNEL => {
                let Ok(Record::Channel(c)) = mcap::parse_record(opcode, body) else {
                    return Err(format!("malformed channel record at byte {at}"));
                };
                let same = channels.get(&c.id).is_some_and(|s| {
                    s.topic == c.topic
                        && s.message_encoding == c.message_encoding
                        && s.schema_id == c.schema_id
                        && s.metadata == c.metadata
                });
                if !same {
                    return Err(format!(
                        "channel record for {} (id {}) at byte {at} differs from the summary",
                        c.topic, c.id
                    ));
                }
            }
            other => {
                return Err(format!(
                    "unexpected record (opcode {other:#04x}) at byte {at} of the chunk"
                ));
            }
        }
        at = end;
    }
    for (ch, entries) in &chunk.index {
        let k = seen.get(ch).copied().unwrap_or(0);
        if k != entries.len() {
            return Err(format!(
                "holds {k} messages of channel {ch}, its message index lists {}",
                entries.len()
            ));
        }
    }
    if !out.is_empty() && (first != h.message_start_time || last != h.message_end_time) {
        return Err(format!(
            "messages span {first}..{last} ns, the chunk header says {}..{}",
            h.message_start_time, h.message_end_time
        ));
    }
    Ok(out)
}
