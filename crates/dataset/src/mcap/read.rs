//! MCAP readers: streaming from any `Read`, and indexed over a memory map.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use mcap::records::{ChunkIndex, Metadata, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::layout::{self, DecodeError};
use super::{FRAME_ENCODING, FRAME_TOPIC, HEADER_METADATA};
use crate::error::{DatasetError, Result};
use crate::model::{Frame, Header, SCHEMA_VERSION};
use crate::check::{check_frame, check_header};
use crate::xml::ReadOptions;

/// Largest record (or decompressed chunk) the readers accept, bytes.
const RECORD_LIMIT: usize = 1 << 30;

/// The validating options of every linear read.
fn stream_options() -> LinearReaderOptions {
    LinearReaderOptions::default()
        .with_validate_chunk_crcs(true)
        .with_prevalidate_chunk_crcs(true)
        .with_validate_data_section_crc(true)
        .with_validate_summary_section_crc(true)
        .with_record_length_limit(RECORD_LIMIT)
}

fn mcap_err(file: &Arc<str>, msg: String) -> DatasetError {
    DatasetError::Mcap {
        file: file.clone(),
        msg,
    }
}

/// The header from the `clothtool.header` metadata record, validated.
fn parse_header(file: &Arc<str>, m: &Metadata) -> Result<(Header, u32)> {
    let field = |key: &str| {
        m.metadata.get(key).ok_or_else(|| {
            mcap_err(
                file,
                format!("metadata {HEADER_METADATA}: missing key {key:?}"),
            )
        })
    };
    let number = |key: &str| -> Result<u32> {
        field(key)?.parse().map_err(|_| {
            mcap_err(
                file,
                format!("metadata {HEADER_METADATA}: {key} is not a number"),
            )
        })
    };
    let schema = number("schema_version")?;
    if schema > SCHEMA_VERSION {
        return Err(DatasetError::SchemaVersion {
            file: file.clone(),
            found: schema,
            supported: SCHEMA_VERSION,
        });
    }
    let layout_version = number("layout_version")?;
    if layout_version > u32::from(layout::LAYOUT_VERSION) || layout_version == 0 {
        return Err(mcap_err(
            file,
            format!(
                "metadata {HEADER_METADATA}: frame layout version {layout_version} is not supported (this build reads 1..={})",
                layout::LAYOUT_VERSION
            ),
        ));
    }
    let per_chunk = number("frames_per_chunk")?;
    if per_chunk == 0 {
        return Err(mcap_err(
            file,
            format!("metadata {HEADER_METADATA}: frames_per_chunk is 0"),
        ));
    }
    let header: Header = serde_json::from_str(field("header_json")?).map_err(|e| {
        mcap_err(
            file,
            format!("metadata {HEADER_METADATA}: header_json: {e}"),
        )
    })?;
    if header.schema_version != schema {
        return Err(mcap_err(
            file,
            format!(
                "metadata {HEADER_METADATA}: schema_version {schema} but the header says {}",
                header.schema_version
            ),
        ));
    }
    check_header(file, &header).map_err(|e| match e {
        DatasetError::InvalidHeader { msg, .. } => mcap_err(
            file,
            format!("metadata {HEADER_METADATA}: invalid header: {msg}"),
        ),
        other => other,
    })?;
    Ok((header, per_chunk))
}

fn check_frame_channel(file: &Arc<str>, c: &mcap::records::Channel) -> Result<()> {
    if c.message_encoding != FRAME_ENCODING {
        return Err(mcap_err(
            file,
            format!(
                "channel {FRAME_TOPIC}: message encoding {:?} (expected {FRAME_ENCODING:?})",
                c.message_encoding
            ),
        ));
    }
    if let Some(v) = c.metadata.get("layout_version")
        && v.parse::<u16>()
            .map_or(true, |v| v > layout::LAYOUT_VERSION || v == 0)
    {
        return Err(mcap_err(
            file,
            format!("channel {FRAME_TOPIC}: frame layout version {v} is not supported"),
        ));
    }
    Ok(())
}

/// Decodes and checks one lossless message; `ordinal` is its position on the channel.
fn decode_frame(
    file: &Arc<str>,
    header: &Header,
    opts: &ReadOptions,
    data: &[u8],
    ordinal: u64,
    expected: u32,
    prev_t_ns: Option<u64>,
) -> Result<Frame> {
    let mut frame = Frame::default();
    let what = || match layout::peek_index(data) {
        Some(i) => format!("{FRAME_TOPIC} message {ordinal} (frame {i})"),
        None => format!("{FRAME_TOPIC} message {ordinal}"),
    };
    layout::decode_into(data, opts.max_particles, &mut frame).map_err(|e| match e {
        DecodeError::Version(v) => mcap_err(
            file,
            format!(
                "{}: frame layout version {v} is newer than the supported {}",
                what(),
                layout::LAYOUT_VERSION
            ),
        ),
        e => mcap_err(file, format!("{}: {e}", what())),
    })?;
    check_frame(file, header, &frame, expected, prev_t_ns).map_err(|e| match e {
        DatasetError::InvalidFrame { msg, .. } => mcap_err(file, format!("{}: {msg}", what())),
        other => other,
    })?;
    Ok(frame)
}

/// Streams the frames of an MCAP recording from any [`Read`] in constant memory
/// (one chunk at a time), checking chunk, data-section and summary CRCs on the way.
/// The visual channels are skipped; frames come from `/clothtool/frame`.
///
/// Any error ends the stream: MCAP framing cannot resynchronise after corruption.
pub struct McapReader<R: Read> {
    input: R,
    linear: LinearReader,
    state: StreamState,
}

struct StreamState {
    file: Arc<str>,
    opts: ReadOptions,
    header: Option<Header>,
    frame_channel: Option<u16>,
    records: u64,
    last_record: &'static str,
    messages: u64,
    expected_index: u32,
    prev_t_ns: Option<u64>,
    bytes: u64,
    done: bool,
}

impl McapReader<BufReader<File>> {
    /// Opens a file and reads up to its header.
    ///
    /// # Errors
    /// If the file cannot be opened, is not MCAP or has no valid clothtool header.
    pub fn open(path: impl AsRef<Path>, opts: ReadOptions) -> Result<Self> {
        let path = path.as_ref();
        let name: Arc<str> = path.display().to_string().into();
        let f = File::open(path).map_err(|e| DatasetError::io(&name, e))?;
        Self::new(BufReader::with_capacity(1 << 16, f), name, opts)
    }
}

enum Step {
    Frame(Box<Frame>),
    Header,
    Other,
}

impl<R: Read> McapReader<R> {
    /// Starts reading `input`, naming it `file` in errors, and reads up to the header.
    ///
    /// # Errors
    /// If the input is not MCAP, is corrupt before the header, or has no valid header.
    pub fn new(input: R, file: Arc<str>, opts: ReadOptions) -> Result<Self> {
        let options = stream_options();
        let mut r = McapReader {
            input,
            linear: LinearReader::new_with_options(options),
            state: StreamState {
                file,
                opts,
                header: None,
                frame_channel: None,
                records: 0,
                last_record: "start of file",
                messages: 0,
                expected_index: 0,
                prev_t_ns: None,
                bytes: 0,
                done: false,
            },
        };
        loop {
            match r.step()? {
                Some(Step::Header) => return Ok(r),
                Some(Step::Frame(_)) => unreachable!("frames are rejected before the header"),
                Some(Step::Other) => {}
                None => {
                    return Err(mcap_err(
                        &r.state.file,
                        format!("missing header: no {HEADER_METADATA} metadata record"),
                    ));
                }
            }
        }
    }

    /// The recording's header.
    pub fn header(&self) -> &Header {
        self.state
            .header
            .as_ref()
            .expect("new() returns only after the header")
    }

    /// Name of the input used in errors.
    pub fn file(&self) -> &Arc<str> {
        &self.state.file
    }

    /// Bytes of the input consumed so far.
    pub fn bytes_read(&self) -> u64 {
        self.state.bytes
    }

    /// Processes records until one is a frame, the header, or the end of the file.
    fn step(&mut self) -> Result<Option<Step>> {
        let st = &mut self.state;
        while let Some(event) = self.linear.next_event() {
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let read = loop {
                        match self.input.read(self.linear.insert(need)) {
                            Ok(n) => break n,
                            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
                            Err(e) => return Err(DatasetError::io(&st.file, e)),
                        }
                    };
                    st.bytes += read as u64;
                    self.linear.notify_read(read);
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    st.records += 1;
                    let record = mcap::parse_record(opcode, data).map_err(|e| {
                        mcap_err(
                            &st.file,
                            format!("record {} (opcode {opcode:#04x}): {e}", st.records),
                        )
                    })?;
                    let step = st.record(record)?;
                    if !matches!(step, Step::Other) {
                        return Ok(Some(step));
                    }
                }
                Err(e) => {
                    return Err(mcap_err(
                        &st.file,
                        format!(
                            "after record {} ({}), byte {}: {}",
                            st.records,
                            st.last_record,
                            st.bytes,
                            describe(&e)
                        ),
                    ));
                }
            }
        }
        Ok(None)
    }
}

/// A clearer wording for the MCAP errors corrupt files produce.
fn describe(e: &mcap::McapError) -> String {
    use mcap::McapError as E;
    match e {
        E::BadMagic => "not an MCAP file (bad magic)".to_owned(),
        E::UnexpectedEof | E::UnexpectedEoc => {
            format!("truncated file ({e})")
        }
        other => other.to_string(),
    }
}

impl StreamState {
    fn record(&mut self, record: Record<'_>) -> Result<Step> {
        let kind = record_kind(&record);
        self.last_record = kind;
        match record {
            Record::Metadata(m) if m.name == HEADER_METADATA => {
                if self.header.is_some() {
                    return Err(mcap_err(
                        &self.file,
                        format!(
                            "record {}: a second {HEADER_METADATA} metadata record",
                            self.records
                        ),
                    ));
                }
                let (header, _) = parse_header(&self.file, &m)?;
                self.header = Some(header);
                Ok(Step::Header)
            }
            Record::Channel(c) if c.topic == FRAME_TOPIC => {
                check_frame_channel(&self.file, &c)?;
                match self.frame_channel {
                    Some(id) if id != c.id => Err(mcap_err(
                        &self.file,
                        format!(
                            "record {}: a second {FRAME_TOPIC} channel (id {})",
                            self.records, c.id
                        ),
                    )),
                    _ => {
                        self.frame_channel = Some(c.id);
                        Ok(Step::Other)
                    }
                }
            }
            Record::Message { header: mh, data } if Some(mh.channel_id) == self.frame_channel => {
                let Some(header) = &self.header else {
                    return Err(mcap_err(
                        &self.file,
                        format!(
                            "missing header: {FRAME_TOPIC} message before the {HEADER_METADATA} metadata record"
                        ),
                    ));
                };
                let frame = decode_frame(
                    &self.file,
                    header,
                    &self.opts,
                    &data,
                    self.messages,
                    self.expected_index,
                    self.prev_t_ns,
                )?;
                self.messages += 1;
                self.expected_index = frame.index.saturating_add(1);
                self.prev_t_ns = Some(frame.t_ns);
                Ok(Step::Frame(Box::new(frame)))
            }
            _ => Ok(Step::Other),
        }
    }
}

fn record_kind(r: &Record<'_>) -> &'static str {
    match r {
        Record::Header(_) => "header",
        Record::Footer(_) => "footer",
        Record::Schema { .. } => "schema",
        Record::Channel(_) => "channel",
        Record::Message { .. } => "message",
        Record::Chunk { .. } => "chunk",
        Record::MessageIndex(_) => "message index",
        Record::ChunkIndex(_) => "chunk index",
        Record::Attachment { .. } => "attachment",
        Record::AttachmentIndex(_) => "attachment index",
        Record::Statistics(_) => "statistics",
        Record::Metadata(_) => "metadata",
        Record::MetadataIndex(_) => "metadata index",
        Record::SummaryOffset(_) => "summary offset",
        Record::DataEnd(_) => "data end",
        Record::Unknown { .. } => "unknown record",
    }
}

impl<R: Read> Iterator for McapReader<R> {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.state.done {
            return None;
        }
        loop {
            match self.step() {
                Ok(Some(Step::Frame(f))) => return Some(Ok(*f)),
                Ok(Some(_)) => {}
                Ok(None) => {
                    self.state.done = true;
                    return None;
                }
                Err(e) => {
                    self.state.done = true;
                    return Some(Err(e));
                }
            }
        }
    }
}

/// The bytes of a recording: a read-only memory map, or a buffer.
enum Bytes {
    Map(memmap2::Mmap),
    Owned(Vec<u8>),
}

impl std::ops::Deref for Bytes {
    type Target = [u8];
    fn deref(&self) -> &[u8] {
        match self {
            Bytes::Map(m) => m,
            Bytes::Owned(v) => v,
        }
    }
}

#[allow(unsafe_code)]
fn map(file: &File) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: the map is read-only and private to this reader. clothtool replaces
    // recordings by atomic rename, never in place, so a mapped file's contents do not
    // change underneath it; another program truncating it would be a bug of that program.
    unsafe { memmap2::Mmap::map(file) }
}

/// Random access to an MCAP recording through its summary: only the chunks that hold
/// the requested frames are read and decompressed, the visual chunks never are.
///
/// As an iterator it yields every frame in order, one chunk in memory at a time.
pub struct McapIndexedReader {
    bytes: Bytes,
    file: Arc<str>,
    header: Header,
    opts: ReadOptions,
    frame_channel: u16,
    chunks: Vec<ChunkIndex>,
    per_chunk: u32,
    frame_count: u32,
    next_chunk: usize,
    buffered: VecDeque<Frame>,
    expected_index: u32,
    prev_t_ns: Option<u64>,
    bytes_read: u64,
    done: bool,
}

fn span(file: &Arc<str>, what: &str, offset: u64, length: u64, len: usize) -> Result<Range<usize>> {
    let end = offset.checked_add(length);
    match end {
        Some(end) if end <= len as u64 => Ok(offset as usize..end as usize),
        _ => Err(mcap_err(
            file,
            format!("{what} at offset {offset} (+{length} bytes) lies outside the {len}-byte file"),
        )),
    }
}

impl McapIndexedReader {
    /// Memory-maps `path` and reads its summary and header.
    ///
    /// # Errors
    /// If the file cannot be read, has no summary (a truncated file), or its summary
    /// or header is invalid.
    pub fn open(path: impl AsRef<Path>, opts: ReadOptions) -> Result<Self> {
        let path = path.as_ref();
        let name: Arc<str> = path.display().to_string().into();
        let f = File::open(path).map_err(|e| DatasetError::io(&name, e))?;
        let m = map(&f).map_err(|e| DatasetError::io(&name, e))?;
        Self::from_bytes_inner(Bytes::Map(m), name, opts)
    }

    /// Reads a recording held in memory.
    ///
    /// # Errors
    /// As [`McapIndexedReader::open`].
    pub fn from_bytes(bytes: Vec<u8>, file: Arc<str>, opts: ReadOptions) -> Result<Self> {
        Self::from_bytes_inner(Bytes::Owned(bytes), file, opts)
    }

    fn from_bytes_inner(bytes: Bytes, file: Arc<str>, opts: ReadOptions) -> Result<Self> {
        let e = |msg: String| mcap_err(&file, msg);
        if !bytes.starts_with(mcap::MAGIC) {
            return Err(e("not an MCAP file (bad magic)".into()));
        }
        let summary = mcap::Summary::read(&bytes)
            .map_err(|x| e(format!("summary section: {}", describe(&x))))?
            .ok_or_else(|| {
                e("no summary section (the streaming reader can still read it)".into())
            })?;
        let idx = summary
            .metadata_indexes
            .iter()
            .find(|m| m.name == HEADER_METADATA)
            .ok_or_else(|| {
                e(format!(
                    "missing header: no {HEADER_METADATA} metadata record"
                ))
            })?;
        span(
            &file,
            "metadata record",
            idx.offset,
            idx.length,
            bytes.len(),
        )?;
        let m = mcap::read::metadata(&bytes, idx)
            .map_err(|x| e(format!("metadata record at offset {}: {x}", idx.offset)))?;
        if m.name != HEADER_METADATA {
            return Err(e(format!(
                "missing header: the metadata record at offset {} is {:?}, the index says {HEADER_METADATA}",
                idx.offset, m.name
            )));
        }
        let (header, per_chunk) = parse_header(&file, &m)?;
        let (frame_channel, channel) = summary
            .channels
            .iter()
            .find(|(_, c)| c.topic == FRAME_TOPIC)
            .map(|(&id, c)| (id, c.clone()))
            .ok_or_else(|| e(format!("no {FRAME_TOPIC} channel in the summary")))?;
        check_frame_channel(
            &file,
            &mcap::records::Channel {
                id: frame_channel,
                schema_id: 0,
                topic: channel.topic.clone(),
                message_encoding: channel.message_encoding.clone(),
                metadata: channel.metadata.clone(),
            },
        )?;
        let count = summary
            .stats
            .as_ref()
            .and_then(|s| s.channel_message_counts.get(&frame_channel).copied())
            .unwrap_or(0);
        let frame_count = u32::try_from(count)
            .map_err(|_| e(format!("statistics: {count} frames is too many")))?;
        let mut chunks: Vec<ChunkIndex> = summary
            .chunk_indexes
            .iter()
            .filter(|c| c.message_index_offsets.contains_key(&frame_channel))
            .cloned()
            .collect();
        chunks.sort_by_key(|c| c.chunk_start_offset);
        let needed = frame_count.div_ceil(per_chunk) as usize;
        if chunks.len() != needed {
            return Err(e(format!(
                "chunk index: {} chunks hold {FRAME_TOPIC}, expected {needed} for {frame_count} frames of {per_chunk} per chunk",
                chunks.len()
            )));
        }
        for c in &chunks {
            span(
                &file,
                "chunk",
                c.chunk_start_offset,
                c.chunk_length,
                bytes.len(),
            )?;
            if c.chunk_length < 9 {
                return Err(e(format!(
                    "chunk at offset {} is too short",
                    c.chunk_start_offset
                )));
            }
        }
        Ok(McapIndexedReader {
            bytes,
            file,
            header,
            opts,
            frame_channel,
            chunks,
            per_chunk,
            frame_count,
            next_chunk: 0,
            buffered: VecDeque::new(),
            expected_index: 0,
            prev_t_ns: None,
            bytes_read: 0,
            done: false,
        })
    }

    /// The recording's header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Number of frames in the recording (from the summary statistics).
    pub fn frame_count(&self) -> u32 {
        self.frame_count
    }

    /// Name of the input used in errors.
    pub fn file(&self) -> &Arc<str> {
        &self.file
    }

    /// Decodes lossless chunk `j`, checking it holds exactly its frames.
    fn decode_chunk(&self, j: usize) -> Result<Vec<Frame>> {
        let c = &self.chunks[j];
        let first = j as u32 * self.per_chunk;
        let n = self.per_chunk.min(self.frame_count - first);
        let what = format!(
            "chunk at offset {} (frames {first}..{})",
            c.chunk_start_offset,
            first + n
        );
        // The chunk header's uncompressed size sizes the decompression buffer: bound it
        // by what this many frames can need, so a corrupt size cannot exhaust memory.
        let at = c.chunk_start_offset as usize + 9 + 16;
        let size = self
            .bytes
            .get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
        let most = u64::from(n)
            * layout::encoded_len(self.header.cloth.particle_count as usize) as u64
            + (1 << 20);
        match size {
            Some(size) if size <= most && size == c.uncompressed_size => {}
            Some(size) => {
                return Err(mcap_err(
                    &self.file,
                    format!(
                        "{what}: corrupt chunk header (uncompressed size {size}, index says {})",
                        c.uncompressed_size
                    ),
                ));
            }
            None => {
                return Err(mcap_err(
                    &self.file,
                    format!("{what}: truncated chunk header"),
                ));
            }
        }
        // The chunk goes through the same validating reader as a stream (CRC checked
        // before any record is used, record lengths bounded), not through the index's
        // trust-the-lengths path.
        let start = c.chunk_start_offset as usize;
        let mut src = &self.bytes[start..start + c.chunk_length as usize];
        let mut linear = LinearReader::new_with_options(
            stream_options()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true),
        );
        let mut frames = Vec::with_capacity(n as usize);
        let mut prev = None;
        while frames.len() < n as usize {
            let Some(event) = linear.next_event() else {
                break;
            };
            match event {
                Ok(LinearReadEvent::ReadRequest(need)) => {
                    let k = need.min(src.len());
                    linear.insert(k).copy_from_slice(&src[..k]);
                    src = &src[k..];
                    linear.notify_read(k);
                }
                Ok(LinearReadEvent::Record { data, opcode }) => {
                    let record = mcap::parse_record(opcode, data).map_err(|x| {
                        mcap_err(
                            &self.file,
                            format!("{what}: record (opcode {opcode:#04x}): {x}"),
                        )
                    })?;
                    let Record::Message { header, data } = record else {
                        continue;
                    };
                    if header.channel_id != self.frame_channel {
                        continue;
                    }
                    let index = first + frames.len() as u32;
                    let f = decode_frame(
                        &self.file,
                        &self.header,
                        &self.opts,
                        &data,
                        u64::from(index),
                        index,
                        prev,
                    )?;
                    prev = Some(f.t_ns);
                    frames.push(f);
                }
                Err(x) => {
                    return Err(mcap_err(&self.file, format!("{what}: {}", describe(&x))));
                }
            }
        }
        if frames.len() != n as usize {
            return Err(mcap_err(
                &self.file,
                format!("{what}: holds {} frames, expected {n}", frames.len()),
            ));
        }
        Ok(frames)
    }

    /// The frames with indices in `frames`, decoding only the chunks that hold them.
    ///
    /// # Errors
    /// If the range reaches past the last frame or a needed chunk is corrupt.
    pub fn read_range(&self, frames: Range<u32>) -> Result<Vec<Frame>> {
        if frames.start > frames.end || frames.end > self.frame_count {
            return Err(mcap_err(
                &self.file,
                format!(
                    "frames {}..{} out of range (the recording has {} frames)",
                    frames.start, frames.end, self.frame_count
                ),
            ));
        }
        let mut out = Vec::with_capacity(frames.len());
        if frames.is_empty() {
            return Ok(out);
        }
        let (a, b) = (
            frames.start / self.per_chunk,
            (frames.end - 1) / self.per_chunk,
        );
        for j in a..=b {
            out.extend(
                self.decode_chunk(j as usize)?
                    .into_iter()
                    .filter(|f| frames.contains(&f.index)),
            );
        }
        Ok(out)
    }

    /// Bytes of chunk data read so far by the iterator.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
}

impl Iterator for McapIndexedReader {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.done {
            return None;
        }
        if self.buffered.is_empty() {
            if self.next_chunk == self.chunks.len() {
                self.done = true;
                return None;
            }
            let j = self.next_chunk;
            self.next_chunk += 1;
            match self.decode_chunk(j) {
                Ok(frames) => {
                    self.bytes_read += self.chunks[j].chunk_length;
                    self.buffered.extend(frames);
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
        let f = self.buffered.pop_front()?;
        if let Some(prev) = self.prev_t_ns
            && f.t_ns <= prev
        {
            self.done = true;
            return Some(Err(mcap_err(
                &self.file,
                format!(
                    "{FRAME_TOPIC} frame {}: time does not increase ({prev} ns -> {} ns)",
                    f.index, f.t_ns
                ),
            )));
        }
        self.expected_index = f.index + 1;
        self.prev_t_ns = Some(f.t_ns);
        Some(Ok(f))
    }
}
