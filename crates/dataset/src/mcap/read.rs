//! MCAP readers: streaming from any `Read`, and indexed over a memory map.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufReader, ErrorKind, Read};
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use std::collections::BTreeMap;

use mcap::records::{Metadata, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use super::integrity::{self, Chunk, Failure};
use super::layout::{self, DecodeError};
use super::{FRAME_ENCODING, FRAME_TOPIC, HEADER_METADATA};
use crate::check::{check_frame, check_header};
use crate::error::{DatasetError, Result};
use crate::model::{Frame, Header, SCHEMA_VERSION};
use crate::recording::FrameSource;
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
        .with_check_finishes_after_end_magic(true)
        .with_record_length_limit(RECORD_LIMIT)
}

fn mcap_err(file: &Arc<str>, msg: String) -> DatasetError {
    frame_err(file, None, msg)
}

/// An error that concerns frame `frame` (so [`DatasetError::frame`] returns it).
fn frame_err(file: &Arc<str>, frame: Option<u32>, msg: String) -> DatasetError {
    DatasetError::Mcap {
        file: file.clone(),
        msg,
        frame,
    }
}

/// The header from the `clothtool.header` metadata record, validated.
fn parse_header(file: &Arc<str>, m: &Metadata, max_particles: u32) -> Result<(Header, u32)> {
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
    let mut header: Header = serde_json::from_str(field("header_json")?).map_err(|e| {
        mcap_err(
            file,
            format!("metadata {HEADER_METADATA}: header_json: {e}"),
        )
    })?;
    if let Some(packed) = m.metadata.get(super::TRIANGLES_KEY) {
        let bad = |msg: String| {
            mcap_err(
                file,
                format!(
                    "metadata {HEADER_METADATA}: {}: {msg}",
                    super::TRIANGLES_KEY
                ),
            )
        };
        if !header.cloth.triangles.is_empty() {
            return Err(bad("header_json lists triangles too".into()));
        }
        // A closed triangle mesh has fewer than 2 triangles per particle; allow 4.
        let most = 4 * header.cloth.particle_count.min(max_particles) as usize + 16;
        header.cloth.triangles = super::unpack_triangles(packed, most).map_err(bad)?;
    }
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

/// One lossless message with what its MCAP message header says.
struct FrameMessage<'a> {
    data: &'a [u8],
    /// Position on the channel.
    ordinal: u64,
    sequence: u32,
    log_time: u64,
}

/// What a frame is checked against: the one before it.
struct Previous<'a> {
    expected: u32,
    t_ns: Option<u64>,
    /// The previous frames of the same chunk (for delta frames).
    history: layout::History<'a>,
}

/// Decodes and checks one lossless message. Errors name the frame (its index in the
/// message, else the expected one).
fn decode_frame(
    file: &Arc<str>,
    header: &Header,
    opts: &ReadOptions,
    m: &FrameMessage<'_>,
    prev: &Previous<'_>,
) -> Result<Frame> {
    let mut frame = Frame::default();
    let index = layout::peek_index(m.data).unwrap_or(prev.expected);
    let what = format!("{FRAME_TOPIC} message {} (frame {index})", m.ordinal);
    let err = |msg: String| frame_err(file, Some(index), format!("{what}: {msg}"));
    layout::decode_into(m.data, opts.max_particles, prev.history, &mut frame).map_err(
        |e| match e {
            DecodeError::Version(v) => err(format!(
                "frame layout version {v} is newer than the supported {}",
                layout::LAYOUT_VERSION
            )),
            e => err(e.to_string()),
        },
    )?;
    check_frame(file, header, &frame, prev.expected, prev.t_ns).map_err(|e| match e {
        DatasetError::InvalidFrame { msg, .. } => err(msg),
        other => other,
    })?;
    // The writer sets both from the frame; a mismatch means one of them was altered.
    if m.log_time != frame.t_ns || m.sequence != frame.index {
        return Err(err(format!(
            "message header (sequence {}, log time {} ns) disagrees with the frame (index {}, t_ns {} ns)",
            m.sequence, m.log_time, frame.index, frame.t_ns
        )));
    }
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
    /// Positions of the previous two frames of the current chunk (delta frames).
    last_positions: Option<Vec<[f32; 3]>>,
    before_positions: Option<Vec<[f32; 3]>>,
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
                last_positions: None,
                before_positions: None,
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
pub(crate) fn describe(e: &mcap::McapError) -> String {
    use mcap::McapError as E;
    match e {
        E::BadMagic => "not an MCAP file (bad magic)".to_owned(),
        E::BytesAfterEndMagic => {
            "trailing data after the end magic (another MCAP file appended?)".to_owned()
        }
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
                let (header, _) = parse_header(&self.file, &m, self.opts.max_particles)?;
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
                let m = FrameMessage {
                    data: &data,
                    ordinal: self.messages,
                    sequence: mh.sequence,
                    log_time: mh.log_time,
                };
                let prev = Previous {
                    expected: self.expected_index,
                    t_ns: self.prev_t_ns,
                    history: layout::History {
                        last: self.last_positions.as_deref(),
                        before: self.before_positions.as_deref(),
                    },
                };
                let frame = decode_frame(&self.file, header, &self.opts, &m, &prev)?;
                self.messages += 1;
                self.expected_index = frame.index.saturating_add(1);
                self.prev_t_ns = Some(frame.t_ns);
                // Reuse the older buffer for the newest frame.
                let mut positions = self.before_positions.take().unwrap_or_default();
                positions.clone_from(&frame.positions);
                self.before_positions = self.last_positions.replace(positions);
                Ok(Step::Frame(Box::new(frame)))
            }
            // Message indexes follow each chunk: the next frame starts a new chunk, and
            // must be a full frame (as the indexed reader requires).
            Record::MessageIndex(_) => {
                self.last_positions = None;
                self.before_positions = None;
                Ok(Step::Other)
            }
            Record::DataEnd(d) if d.data_section_crc == 0 => Err(mcap_err(
                &self.file,
                format!(
                    "record {}: the data-section crc is missing (0; clothtool always writes it)",
                    self.records
                ),
            )),
            Record::Footer(f) if f.summary_crc == 0 => Err(mcap_err(
                &self.file,
                format!(
                    "record {}: the summary crc is missing (0; clothtool always writes it)",
                    self.records
                ),
            )),
            Record::Statistics(s) => {
                let said = self
                    .frame_channel
                    .and_then(|c| s.channel_message_counts.get(&c).copied())
                    .unwrap_or(0);
                if said != self.messages {
                    return Err(mcap_err(
                        &self.file,
                        format!(
                            "statistics: {said} {FRAME_TOPIC} messages, the data section holds {}",
                            self.messages
                        ),
                    ));
                }
                Ok(Step::Other)
            }
            _ => Ok(Step::Other),
        }
    }
}

pub(crate) fn record_kind(r: &Record<'_>) -> &'static str {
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
/// the requested frames are decompressed, the visual chunks never are.
///
/// Opening checks the whole file first (`integrity`): magic, the data-section and
/// summary CRCs, that nothing follows the end magic, and that the summary (chunk,
/// message and metadata indexes, statistics) matches the data section. Each chunk's CRC
/// and message list are checked when it is decompressed; [`McapIndexedReader::verify`]
/// decompresses and checks every chunk, visual ones included.
///
/// As an iterator it yields every frame in order, one chunk in memory at a time.
pub struct McapIndexedReader {
    bytes: Bytes,
    file: Arc<str>,
    header: Header,
    opts: ReadOptions,
    frame_channel: u16,
    /// Chunks that hold frames, in file order.
    chunks: Vec<Chunk>,
    /// The other chunks (visual channels, extras).
    other_chunks: Vec<Chunk>,
    channels: BTreeMap<u16, mcap::records::Channel>,
    per_chunk: u32,
    frame_count: u32,
    next_chunk: usize,
    buffered: VecDeque<Frame>,
    expected_index: u32,
    prev_t_ns: Option<u64>,
    bytes_read: u64,
    done: bool,
}

/// Opens an MCAP recording for streaming: the indexed reader, or the streaming reader
/// when the file has no summary to check (a truncated file: it then names the first bad
/// record). A file whose summary or CRCs are wrong is an error, never read around.
pub(crate) fn open_source(path: &Path, opts: &ReadOptions) -> Result<Box<dyn FrameSource>> {
    let name: Arc<str> = path.display().to_string().into();
    let f = File::open(path).map_err(|e| DatasetError::io(&name, e))?;
    let m = map(&f).map_err(|e| DatasetError::io(&name, e))?;
    match McapIndexedReader::build(Bytes::Map(m), name, opts.clone()) {
        Ok(r) => Ok(Box::new(r)),
        Err(Failure::NoSummary(_)) => Ok(Box::new(McapReader::open(path, opts.clone())?)),
        Err(Failure::Invalid(e)) => Err(e),
    }
}

impl McapIndexedReader {
    /// Memory-maps `path`, checks the file's integrity and reads its summary and header.
    ///
    /// # Errors
    /// If the file cannot be read, has no summary (a truncated file), or fails any
    /// integrity check (CRCs, summary against data, trailing data) or header check.
    pub fn open(path: impl AsRef<Path>, opts: ReadOptions) -> Result<Self> {
        let path = path.as_ref();
        let name: Arc<str> = path.display().to_string().into();
        let f = File::open(path).map_err(|e| DatasetError::io(&name, e))?;
        let m = map(&f).map_err(|e| DatasetError::io(&name, e))?;
        Self::build(Bytes::Map(m), name, opts).map_err(Failure::into_error)
    }

    /// Reads a recording held in memory.
    ///
    /// # Errors
    /// As [`McapIndexedReader::open`].
    pub fn from_bytes(bytes: Vec<u8>, file: Arc<str>, opts: ReadOptions) -> Result<Self> {
        Self::build(Bytes::Owned(bytes), file, opts).map_err(Failure::into_error)
    }

    fn build(
        bytes: Bytes,
        file: Arc<str>,
        opts: ReadOptions,
    ) -> std::result::Result<Self, Failure> {
        let verified = integrity::verify(&bytes, &file)?;
        let invalid = |msg: String| Failure::Invalid(mcap_err(&file, msg));
        let mut headers = verified
            .metadata
            .iter()
            .filter(|m| m.name == HEADER_METADATA);
        let m = headers.next().ok_or_else(|| {
            invalid(format!(
                "missing header: no {HEADER_METADATA} metadata record"
            ))
        })?;
        if headers.next().is_some() {
            return Err(invalid(format!(
                "a second {HEADER_METADATA} metadata record"
            )));
        }
        let (header, per_chunk) =
            parse_header(&file, m, opts.max_particles).map_err(Failure::Invalid)?;
        let mut frame_channels = verified
            .channels
            .values()
            .filter(|c| c.topic == FRAME_TOPIC);
        let channel = frame_channels
            .next()
            .ok_or_else(|| invalid(format!("no {FRAME_TOPIC} channel in the summary")))?;
        if frame_channels.next().is_some() {
            return Err(invalid(format!("a second {FRAME_TOPIC} channel")));
        }
        check_frame_channel(&file, channel).map_err(Failure::Invalid)?;
        let frame_channel = channel.id;
        // The integrity check has matched the statistics with the message indexes.
        let count = verified
            .stats
            .channel_message_counts
            .get(&frame_channel)
            .copied()
            .unwrap_or(0);
        let frame_count = u32::try_from(count)
            .map_err(|_| invalid(format!("statistics: {count} frames is too many")))?;
        let (chunks, other_chunks): (Vec<Chunk>, Vec<Chunk>) = verified
            .chunks
            .into_iter()
            .partition(|c| c.count(frame_channel) > 0);
        let needed = frame_count.div_ceil(per_chunk) as usize;
        if chunks.len() != needed {
            return Err(invalid(format!(
                "chunk index: {} chunks hold {FRAME_TOPIC}, expected {needed} for {frame_count} frames of {per_chunk} per chunk",
                chunks.len()
            )));
        }
        for (j, c) in chunks.iter().enumerate() {
            let first = j as u32 * per_chunk;
            let want = per_chunk.min(frame_count - first) as usize;
            if c.count(frame_channel) != want {
                return Err(Failure::Invalid(frame_err(
                    &file,
                    Some(first),
                    format!(
                        "chunk at offset {} (frames {first}..): its message index lists {} frames, expected {want}",
                        c.offset,
                        c.count(frame_channel)
                    ),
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
            other_chunks,
            channels: verified.channels,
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

    /// Number of frames in the recording (statistics, checked against the indexes).
    pub fn frame_count(&self) -> u32 {
        self.frame_count
    }

    /// Name of the input used in errors.
    pub fn file(&self) -> &Arc<str> {
        &self.file
    }

    /// Largest uncompressed chunk that `frames` frames (and the channel and schema
    /// records the first chunk carries) can need.
    fn chunk_limit(&self, frames: usize) -> u64 {
        let frame = layout::encoded_len(self.header.cloth.particle_count as usize) as u64
            + crate::check::MAX_EXTRA_BYTES as u64;
        (frames as u64 * frame + (1 << 20)).min(RECORD_LIMIT as u64)
    }

    /// Decodes lossless chunk `j`, checking its CRC, its message index and its frames.
    fn decode_chunk(&self, j: usize) -> Result<Vec<Frame>> {
        let c = &self.chunks[j];
        let first = j as u32 * self.per_chunk;
        let n = c.count(self.frame_channel);
        let what = format!(
            "chunk at offset {} (frames {first}..{})",
            c.offset,
            first as usize + n
        );
        let mut buf = Vec::new();
        let messages = integrity::check_chunk(
            &self.bytes,
            c,
            &self.channels,
            // A frame chunk holds frames only (plus, for the first, channel records).
            self.chunk_limit(n),
            &mut buf,
        )
        .map_err(|m| frame_err(&self.file, Some(first), format!("{what}: {m}")))?;
        let mut frames: Vec<Frame> = Vec::with_capacity(n);
        let mut prev_t_ns = None;
        for m in messages.iter().filter(|m| m.channel == self.frame_channel) {
            let index = first + frames.len() as u32;
            let msg = FrameMessage {
                data: m.data,
                ordinal: u64::from(index),
                sequence: m.sequence,
                log_time: m.log_time,
            };
            let k = frames.len();
            let prev = Previous {
                expected: index,
                t_ns: prev_t_ns,
                history: layout::History {
                    last: k.checked_sub(1).map(|i| &frames[i].positions[..]),
                    before: k.checked_sub(2).map(|i| &frames[i].positions[..]),
                },
            };
            let f = decode_frame(&self.file, &self.header, &self.opts, &msg, &prev)?;
            prev_t_ns = Some(f.t_ns);
            frames.push(f);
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

    /// Decompresses and checks every chunk, visual ones included (CRC, message
    /// indexes), and decodes and checks every frame; returns the number of frames.
    /// What `clothtool validate` runs on MCAP files.
    ///
    /// # Errors
    /// The first problem found, naming the chunk (and the frame where one is concerned).
    pub fn verify(&self) -> Result<u32> {
        let mut buf = Vec::new();
        for c in &self.other_chunks {
            let limit = RECORD_LIMIT as u64;
            integrity::check_chunk(&self.bytes, c, &self.channels, limit, &mut buf)
                .map_err(|m| mcap_err(&self.file, format!("chunk at offset {}: {m}", c.offset)))?;
        }
        let mut prev: Option<u64> = None;
        let mut count = 0;
        for j in 0..self.chunks.len() {
            for f in self.decode_chunk(j)? {
                check_time(&self.file, &f, prev)?;
                prev = Some(f.t_ns);
                count += 1;
            }
        }
        Ok(count)
    }

    /// Bytes of chunk data read so far by the iterator.
    pub fn bytes_read(&self) -> u64 {
        self.bytes_read
    }
}

fn check_time(file: &Arc<str>, f: &Frame, prev: Option<u64>) -> Result<()> {
    match prev {
        Some(prev) if f.t_ns <= prev => Err(frame_err(
            file,
            Some(f.index),
            format!(
                "{FRAME_TOPIC} frame {}: time does not increase ({prev} ns -> {} ns)",
                f.index, f.t_ns
            ),
        )),
        _ => Ok(()),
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
                    self.bytes_read += self.chunks[j].length;
                    self.buffered.extend(frames);
                }
                Err(e) => {
                    self.done = true;
                    return Some(Err(e));
                }
            }
        }
        let f = self.buffered.pop_front()?;
        if let Err(e) = check_time(&self.file, &f, self.prev_t_ns) {
            self.done = true;
            return Some(Err(e));
        }
        self.expected_index = f.index + 1;
        self.prev_t_ns = Some(f.t_ns);
        Some(Ok(f))
    }
}

#[cfg(test)]
mod tests {
    use std::io::Cursor;

    use super::*;
    use crate::mcap::McapWriter;
    use crate::model::{ClothInfo, LEFT};
    use crate::xml::XmlWriter;

    fn frames(header: &Header, n: u32) -> Vec<Frame> {
        (0..n)
            .map(|i| {
                let p = (0..header.cloth.particle_count)
                    .map(|p| {
                        let r = header.cloth.grid_rest_position(p);
                        [r[0], r[1], i as f32 * 0.01]
                    })
                    .collect();
                Frame::new(i, u64::from(i) * 100_000_000, p)
            })
            .collect()
    }

    /// An MCAP file whose frame `bad` has left trigger 5.0, written past the checks.
    fn with_trigger_5(bad: u32) -> (Header, Vec<u8>) {
        let header = Header::for_grid(ClothInfo::grid("t", 3, 3, 0.1, 0.1));
        let mut w = McapWriter::in_memory(&header).expect("writer");
        for mut f in frames(&header, 70) {
            if f.index == bad {
                f.controllers[LEFT].trigger = 5.0;
            }
            w.write_frame_unchecked(&f).expect("frame");
        }
        (
            header,
            w.finish_into_inner().expect("finish").1.into_inner(),
        )
    }

    /// Issue 11 item 5: an MCAP frame with trigger 5.0 validated, and `convert` then
    /// wrote an XML that `validate` rejected. Both MCAP readers now reject it, naming
    /// the frame, as the XML reader does; no writer accepts it.
    #[test]
    fn trigger_5_is_rejected_by_both_mcap_readers_with_its_frame() {
        for bad in [0, 3, 66] {
            let (header, bytes) = with_trigger_5(bad);
            let stream =
                McapReader::new(Cursor::new(&bytes[..]), "s".into(), ReadOptions::default())
                    .expect("header")
                    .find_map(Result::err)
                    .expect("streaming reader rejects trigger 5");
            let indexed =
                McapIndexedReader::from_bytes(bytes.clone(), "i".into(), ReadOptions::default())
                    .expect("summary")
                    .find_map(Result::err)
                    .expect("indexed reader rejects trigger 5");
            let chunk = bad / 64 * 64;
            let range = McapIndexedReader::from_bytes(bytes, "r".into(), ReadOptions::default())
                .expect("summary")
                .read_range(chunk..chunk + 1)
                .expect_err("read_range decodes the whole chunk");
            for e in [&stream, &indexed, &range] {
                assert_eq!(e.frame(), Some(bad), "{e}");
                assert!(e.to_string().contains("trigger 5 is outside 0..1"), "{e}");
            }
            let mut xml = XmlWriter::new(Vec::new(), &header).expect("xml writer");
            let mut f = frames(&header, bad + 1);
            for g in &f[..bad as usize] {
                xml.write_frame(g).expect("valid frame");
            }
            let last = f.last_mut().expect("frame");
            last.controllers[LEFT].trigger = 5.0;
            let e = xml
                .write_frame(last)
                .expect_err("the XML writer refuses it");
            assert_eq!(e.frame(), Some(bad));
        }
    }

    #[test]
    fn mcap_errors_about_a_frame_carry_its_number() {
        let header = Header::for_grid(ClothInfo::grid("t", 3, 3, 0.1, 0.1));
        let mut w = McapWriter::in_memory(&header).expect("writer");
        let mut fs = frames(&header, 10);
        fs[7].t_ns = fs[6].t_ns; // time stands still at frame 7
        for f in &fs {
            w.write_frame_unchecked(f).expect("frame");
        }
        let bytes = w.finish_into_inner().expect("finish").1.into_inner();
        let e = McapIndexedReader::from_bytes(bytes.clone(), "i".into(), ReadOptions::default())
            .expect("summary")
            .find_map(Result::err)
            .expect("error");
        assert_eq!(e.frame(), Some(7), "{e}");
        let e = McapReader::new(Cursor::new(&bytes[..]), "s".into(), ReadOptions::default())
            .expect("header")
            .find_map(Result::err)
            .expect("error");
        assert_eq!(e.frame(), Some(7), "{e}");
        // Errors about the file as a whole name no frame.
        let e = McapIndexedReader::from_bytes(
            bytes[..100].to_vec(),
            "cut".into(),
            ReadOptions::default(),
        )
        .err()
        .expect("truncated");
        assert_eq!(e.frame(), None);
    }

    #[test]
    fn delta_frames_start_over_in_every_chunk() {
        let header = Header::for_grid(ClothInfo::grid("t", 3, 3, 0.1, 0.1));
        let mut w = McapWriter::in_memory(&header).expect("writer");
        let fs = frames(&header, 130);
        for f in &fs {
            w.write_frame(f).expect("frame");
        }
        let bytes = w.finish_into_inner().expect("finish").1.into_inner();
        let r =
            McapIndexedReader::from_bytes(bytes, "i".into(), ReadOptions::default()).expect("open");
        assert_eq!(r.verify().expect("every chunk"), 130);
        // A range in the last chunk decodes without the chunks before it.
        assert_eq!(r.read_range(129..130).expect("range"), fs[129..]);
        let mut buf = Vec::new();
        let c = &r.chunks[1];
        let msgs =
            integrity::check_chunk(&r.bytes, c, &r.channels, 1 << 30, &mut buf).expect("chunk");
        let frames: Vec<_> = msgs
            .iter()
            .filter(|m| m.channel == r.frame_channel)
            .collect();
        assert_eq!(frames[0].data[6], 0, "the first frame of a chunk is full");
        assert_eq!(frames[1].data[6], 1, "the second a first-order delta");
        assert!(
            frames[2..].iter().all(|m| m.data[6] == 3),
            "the rest second-order deltas"
        );
    }
}
