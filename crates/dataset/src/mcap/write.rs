//! Streaming MCAP writer.

use std::collections::{BTreeMap, HashMap};
use std::io::{self, Cursor, Seek, Write};
use std::path::Path;
use std::sync::Arc;

use foxglove::Encode;
use foxglove::schemas::{FrameTransform, PoseInFrame, SceneUpdate};
use mcap::records::{MessageHeader, Metadata};

use super::layout;
use super::visual::{self, VisualEncoder};
use super::{
    FRAME_ENCODING, FRAME_TOPIC, FRAMES_PER_CHUNK, HEADER_METADATA, TRIANGLES_KEY, mcap_error,
    pack_triangles,
};
use crate::atomic::{AtomicFile, Commit};
use crate::check::{check_frame, check_header};
use crate::error::{DatasetError, Result};
use crate::identity::{IDENTITY_METADATA, IdentityHasher};
use crate::model::{Frame, Header, UpAxis};
use crate::xml::WriteSummary;

impl Commit for Cursor<Vec<u8>> {
    fn commit(self) -> io::Result<()> {
        Ok(())
    }
}

struct Channels {
    frame: u16,
    cloth: u16,
    controller: [u16; 2],
    grasp_points: Vec<u16>,
    controllers_json: u16,
    grasped_json: u16,
    tf: Option<u16>,
}

/// A visual message held back until its group's lossless chunk is closed.
struct Pending {
    channel: u16,
    log_time: u64,
    range: std::ops::Range<usize>,
}

/// Streams a recording to MCAP (`docs/format-mcap.md`): the lossless
/// `/clothtool/frame` channel, Foxglove visual channels, the header as metadata.
///
/// Frames are written in groups of [`FRAMES_PER_CHUNK`]: one zstd chunk with the
/// group's lossless messages, then one with its visual messages, so the indexed reader
/// decompresses only the chunks it needs. Like [`crate::XmlWriter`], `finish` must be
/// called and checked; after a failed write every later call errors; dropping an
/// unfinished writer over an [`AtomicFile`] leaves no file behind.
pub struct McapWriter<W: Write + Seek> {
    mcap: Option<mcap::Writer<W>>,
    header: Header,
    file: Arc<str>,
    channels: Channels,
    extra: HashMap<String, u16>,
    visual: VisualEncoder,
    frames: u64,
    last_t_ns: Option<u64>,
    in_group: usize,
    pending: Vec<Pending>,
    pending_bytes: Vec<u8>,
    buf: Vec<u8>,
    /// Positions of the previous two frames of the current group (delta frames).
    last_positions: Vec<[f32; 3]>,
    before_positions: Vec<[f32; 3]>,
    poisoned: bool,
    identity: IdentityHasher,
}

impl McapWriter<AtomicFile> {
    /// Creates `path` atomically (it appears only after [`McapWriter::finish`]).
    ///
    /// # Errors
    /// If the header is invalid or the temporary file cannot be created.
    pub fn create(path: impl AsRef<Path>, header: &Header) -> Result<Self> {
        let path = path.as_ref();
        let file: Arc<str> = path.display().to_string().into();
        let out = AtomicFile::create(path).map_err(|e| DatasetError::io(&file, e))?;
        Self::with_name(out, header, file)
    }
}

impl McapWriter<Cursor<Vec<u8>>> {
    /// A writer into memory; [`McapWriter::finish_into_inner`] returns the bytes.
    ///
    /// # Errors
    /// If the header is invalid.
    pub fn in_memory(header: &Header) -> Result<Self> {
        Self::with_name(Cursor::new(Vec::new()), header, "<memory>".into())
    }
}

impl<W: Write + Seek> McapWriter<W> {
    /// Starts a recording on any seekable sink, naming it `file` in errors.
    ///
    /// # Errors
    /// If the header is invalid or the sink fails.
    pub fn with_name(out: W, header: &Header, file: Arc<str>) -> Result<Self> {
        check_header(&file, header)?;
        let err = |e| mcap_error(&file, "writing the MCAP header", e);
        let opts = mcap::WriteOptions::new()
            .profile("clothtool")
            .library(crate::model::writer_version())
            .compression(Some(mcap::Compression::Zstd))
            // zstd level 9: 10.9x smaller than XML on the 600-frame bench recording
            // (level 3: 9.7x) for ~20 % more write time; decompression speed is the same.
            .compression_level(9)
            // Chunks are closed by the writer's frame groups, never by size, so the
            // indexed reader knows which frames each lossless chunk holds.
            .chunk_size(None)
            // One compression thread: the same bytes whatever the machine.
            .compression_threads(0);
        let mut mcap = opts.create(out).map_err(err)?;
        // The triangles go into their own, compressed, metadata value.
        let triangles = pack_triangles(&header.cloth.triangles);
        let mut stored = header.clone();
        stored.cloth.triangles.clear();
        let header_json = serde_json::to_string(&stored).map_err(|e| DatasetError::Mcap {
            file: file.clone(),
            msg: format!("encoding the header: {e}"),
            frame: None,
        })?;
        let mut metadata = BTreeMap::from([
            (
                "schema_version".to_owned(),
                header.schema_version.to_string(),
            ),
            (
                "layout_version".to_owned(),
                layout::LAYOUT_VERSION.to_string(),
            ),
            ("frames_per_chunk".to_owned(), FRAMES_PER_CHUNK.to_string()),
            ("header_json".to_owned(), header_json),
        ]);
        metadata.insert(TRIANGLES_KEY.to_owned(), triangles);
        mcap.write_metadata(&Metadata {
            name: HEADER_METADATA.to_owned(),
            metadata,
        })
        .map_err(err)?;
        let channels = add_channels(&mut mcap, header).map_err(err)?;
        Ok(McapWriter {
            mcap: Some(mcap),
            header: header.clone(),
            file,
            channels,
            extra: HashMap::new(),
            visual: VisualEncoder::new(header),
            frames: 0,
            last_t_ns: None,
            in_group: 0,
            pending: Vec::new(),
            pending_bytes: Vec::new(),
            buf: Vec::new(),
            last_positions: Vec::new(),
            before_positions: Vec::new(),
            poisoned: false,
            identity: IdentityHasher::new(header),
        })
    }

    /// The header being written.
    pub fn header(&self) -> &Header {
        &self.header
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<W>> {
        match (&mut self.mcap, self.poisoned) {
            (Some(w), false) => Ok(w),
            _ => Err(DatasetError::Poisoned {
                file: self.file.clone(),
            }),
        }
    }

    fn fail(&mut self, what: &str, e: mcap::McapError) -> DatasetError {
        self.poisoned = true;
        mcap_error(&self.file, what, e)
    }

    /// Appends one frame: its lossless message now, its visual messages with the group.
    ///
    /// # Errors
    /// [`DatasetError::InvalidFrame`] when the frame does not follow the previous one
    /// or breaks the header (nothing is written then); IO errors poison the writer.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<()> {
        self.writer()?;
        let expected = u32::try_from(self.frames).unwrap_or(u32::MAX);
        check_frame(&self.file, &self.header, frame, expected, self.last_t_ns)?;
        self.write_checked(frame)
    }

    /// Writes a frame that breaks the frame checks, so tests can show the readers
    /// reject what no writer produces.
    #[cfg(test)]
    pub(crate) fn write_frame_unchecked(&mut self, frame: &Frame) -> Result<()> {
        self.write_checked(frame)
    }

    fn write_checked(&mut self, frame: &Frame) -> Result<()> {
        self.buf.clear();
        // The first frame of a group (= of a lossless chunk) is a full frame and the
        // second a first-order delta, so every chunk decodes on its own.
        let history = layout::History {
            last: (self.in_group > 0).then_some(&self.last_positions[..]),
            before: (self.in_group > 1).then_some(&self.before_positions[..]),
        };
        layout::encode(frame, history, &mut self.buf);
        std::mem::swap(&mut self.before_positions, &mut self.last_positions);
        self.last_positions.clear();
        self.last_positions.extend_from_slice(&frame.positions);
        let msg = MessageHeader {
            channel_id: self.channels.frame,
            sequence: frame.index,
            log_time: frame.t_ns,
            publish_time: frame.t_ns,
        };
        let buf = std::mem::take(&mut self.buf);
        let res = self.writer()?.write_to_known_channel(&msg, &buf);
        self.buf = buf;
        if let Err(e) = res {
            return Err(self.fail(
                &format!("frame {}: writing the lossless message", frame.index),
                e,
            ));
        }
        if self.frames == 0
            && let Some(tf) = self.channels.tf
        {
            let start = self.pending_bytes.len();
            visual::encode(
                &visual::up_axis_transform(frame.t_ns),
                &mut self.pending_bytes,
            );
            self.push_pending(tf, frame.t_ns, start);
        }
        self.queue_visual(frame);
        self.identity.update(frame);
        self.frames += 1;
        self.last_t_ns = Some(frame.t_ns);
        self.in_group += 1;
        if self.in_group == FRAMES_PER_CHUNK as usize {
            self.end_group()?;
        }
        Ok(())
    }

    fn push_pending(&mut self, channel: u16, log_time: u64, start: usize) {
        self.pending.push(Pending {
            channel,
            log_time,
            range: start..self.pending_bytes.len(),
        });
    }

    fn queue_visual(&mut self, frame: &Frame) {
        let t = frame.t_ns;
        let start = self.pending_bytes.len();
        self.visual
            .cloth(&self.header, frame, &mut self.pending_bytes);
        self.push_pending(self.channels.cloth, t, start);
        for (side, c) in frame.controllers.iter().enumerate() {
            let start = self.pending_bytes.len();
            self.visual
                .pose(t, c.position, c.orientation, &mut self.pending_bytes);
            self.push_pending(self.channels.controller[side], t, start);
        }
        for i in 0..self.channels.grasp_points.len() {
            let g = &frame.grasp_points[i];
            let start = self.pending_bytes.len();
            self.visual
                .pose(t, g.position, g.orientation, &mut self.pending_bytes);
            self.push_pending(self.channels.grasp_points[i], t, start);
        }
        let start = self.pending_bytes.len();
        visual::controllers_json(frame, &mut self.pending_bytes);
        self.push_pending(self.channels.controllers_json, t, start);
        let start = self.pending_bytes.len();
        visual::grasped_json(&self.header, frame, &mut self.pending_bytes);
        self.push_pending(self.channels.grasped_json, t, start);
    }

    /// Writes an extra JSON message on `topic` at time `t_ns` (normally a frame's
    /// time): the hook for plottable channels such as `/dgli` (`{"values": [..]}`) and
    /// `/labels`. The channel is created on first use with JSON encoding and no schema;
    /// the message goes out with the visual messages of the current frame group.
    ///
    /// # Errors
    /// [`DatasetError::Mcap`] if `json` is not a JSON object or the topic is reserved
    /// by clothtool; IO errors poison the writer.
    pub fn write_json(&mut self, topic: &str, t_ns: u64, json: &[u8]) -> Result<()> {
        self.writer()?;
        let bad = |msg: String| DatasetError::Mcap {
            file: self.file.clone(),
            msg,
            frame: None,
        };
        if topic == FRAME_TOPIC || !topic.starts_with('/') {
            return Err(bad(format!(
                "topic {topic:?} cannot take extra JSON messages"
            )));
        }
        if !json.trim_ascii_start().starts_with(b"{") {
            return Err(bad(format!("topic {topic}: message is not a JSON object")));
        }
        let channel = match self.extra.get(topic) {
            Some(&id) => id,
            None => {
                let res = self
                    .writer()?
                    .add_channel(0, topic, "json", &BTreeMap::new());
                let id = res.map_err(|e| self.fail(&format!("adding channel {topic}"), e))?;
                self.extra.insert(topic.to_owned(), id);
                id
            }
        };
        let start = self.pending_bytes.len();
        self.pending_bytes.extend_from_slice(json);
        self.push_pending(channel, t_ns, start);
        Ok(())
    }

    /// Closes the group's lossless chunk, then writes its visual messages as the next.
    fn end_group(&mut self) -> Result<()> {
        self.in_group = 0;
        let mut pending = std::mem::take(&mut self.pending);
        let bytes = std::mem::take(&mut self.pending_bytes);
        let mut result = self.writer()?.flush();
        let mut seq: HashMap<u16, u32> = HashMap::new();
        for p in &pending {
            if result.is_err() {
                break;
            }
            let s = seq.entry(p.channel).or_insert(0);
            let header = MessageHeader {
                channel_id: p.channel,
                sequence: *s,
                log_time: p.log_time,
                publish_time: p.log_time,
            };
            *s += 1;
            result = self
                .writer()?
                .write_to_known_channel(&header, &bytes[p.range.clone()]);
        }
        if result.is_ok() {
            result = self.writer()?.flush();
        }
        pending.clear();
        self.pending = pending;
        self.pending_bytes = bytes;
        self.pending_bytes.clear();
        result.map_err(|e| self.fail("writing a chunk", e))
    }

    fn close(&mut self) -> Result<(WriteSummary, W)> {
        if self.in_group > 0 || !self.pending.is_empty() {
            self.end_group()?;
        }
        let mut mcap = match self.mcap.take() {
            Some(w) if !self.poisoned => w,
            _ => {
                return Err(DatasetError::Poisoned {
                    file: self.file.clone(),
                });
            }
        };
        // The identity is known only now: a metadata record after the last chunk.
        mcap.write_metadata(&Metadata {
            name: IDENTITY_METADATA.to_owned(),
            metadata: self.identity.identity().mcap_metadata(),
        })
        .map_err(|e| mcap_error(&self.file, "writing the identity", e))?;
        mcap.finish()
            .map_err(|e| mcap_error(&self.file, "writing the summary", e))?;
        let mut out = mcap.into_inner();
        let bytes = out
            .stream_position()
            .map_err(|e| DatasetError::io(&self.file, e))?;
        Ok((
            WriteSummary {
                frames: self.frames,
                bytes,
                last_t_ns: self.last_t_ns.unwrap_or(0),
            },
            out,
        ))
    }

    /// Writes the summary and returns the sink without committing it.
    ///
    /// # Errors
    /// If the final writes fail.
    pub fn finish_into_inner(mut self) -> Result<(WriteSummary, W)> {
        self.close()
    }
}

impl<W: Write + Seek + Commit> McapWriter<W> {
    /// Writes the summary and commits the sink (an [`AtomicFile`] is renamed into
    /// place).
    ///
    /// # Errors
    /// If the final writes or the rename fail; the target is then left untouched.
    pub fn finish(mut self) -> Result<WriteSummary> {
        let (summary, out) = self.close()?;
        out.commit().map_err(|e| DatasetError::io(&self.file, e))?;
        Ok(summary)
    }
}

fn schema<M: Encode>(mcap: &mut mcap::Writer<impl Write + Seek>) -> mcap::McapResult<u16> {
    let s = M::get_schema().expect("foxglove well-known types carry their schema");
    mcap.add_schema(&s.name, &s.encoding, &s.data)
}

fn add_channels<W: Write + Seek>(
    mcap: &mut mcap::Writer<W>,
    header: &Header,
) -> mcap::McapResult<Channels> {
    let none = BTreeMap::new();
    let frame_meta = BTreeMap::from([(
        "layout_version".to_owned(),
        layout::LAYOUT_VERSION.to_string(),
    )]);
    let frame = mcap.add_channel(0, FRAME_TOPIC, FRAME_ENCODING, &frame_meta)?;
    let scene = schema::<SceneUpdate>(mcap)?;
    let cloth = mcap.add_channel(scene, "/cloth", "protobuf", &none)?;
    let pose = schema::<PoseInFrame>(mcap)?;
    let controller = [
        mcap.add_channel(pose, "/controllers/left", "protobuf", &none)?,
        mcap.add_channel(pose, "/controllers/right", "protobuf", &none)?,
    ];
    let grasp_points = header
        .grasp_points
        .iter()
        .map(|g| {
            let topic = format!("/grasp_points/{}", visual::topic_name(&g.name));
            mcap.add_channel(pose, &topic, "protobuf", &none)
        })
        .collect::<mcap::McapResult<Vec<_>>>()?;
    let cs = mcap.add_schema(
        "clothtool.Controllers",
        "jsonschema",
        visual::CONTROLLERS_SCHEMA.as_bytes(),
    )?;
    let controllers_json = mcap.add_channel(cs, "/controllers", "json", &none)?;
    let gs = mcap.add_schema(
        "clothtool.Grasped",
        "jsonschema",
        visual::GRASPED_SCHEMA.as_bytes(),
    )?;
    let grasped_json = mcap.add_channel(gs, "/grasped", "json", &none)?;
    let tf = if header.up_axis == UpAxis::Y {
        let ft = schema::<FrameTransform>(mcap)?;
        Some(mcap.add_channel(ft, "/tf", "protobuf", &none)?)
    } else {
        None
    };
    Ok(Channels {
        frame,
        cloth,
        controller,
        grasp_points,
        controllers_json,
        grasped_json,
        tf,
    })
}
