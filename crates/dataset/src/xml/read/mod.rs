//! Streaming XML reader: strict format v1 and a positional (legacy) mode.
//!
//! One job per file: this one holds the reader's state machine (events, element
//! trees, skipping, the frame loop); `header` reads the prologue and the header,
//! `strict` the v1 frames, `positional` the public positional layout, `attrs` the
//! attribute splitter, `vertex` the vertex fast path and `decimal` the float parser.

mod attrs;
mod decimal;
mod header;
mod positional;
mod profile;
mod scan;
mod strict;
mod vertex;

pub(crate) use attrs::first_duplicate;

use std::collections::BTreeSet;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::sync::Arc;

use quick_xml::events::{BytesStart, Event};

use super::dom::Node;
use super::layout::Layout;
use super::lines::LineCounter;
use crate::error::{DatasetError, Location, Result};
use crate::model::{Frame, Header};

/// How the reader interprets the document.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ReadMode {
    /// Strict for clothtool files, positional for anything else.
    #[default]
    Auto,
    /// Only clothtool format v1; anything else is an error.
    Strict,
    /// The positional shape of the public dataset: frames are the children of the
    /// root's third child, the vertices are `frame[11][0][0][i][0]@x,y,z`; the rest is
    /// recognised where possible and reported through [`XmlReader::notes`].
    Positional,
}

/// Reader options, including the size limits that protect against hostile input.
#[derive(Debug, Clone)]
pub struct ReadOptions {
    /// Interpretation of the document.
    pub mode: ReadMode,
    /// Deepest element nesting accepted (the v1 format needs 7).
    pub max_depth: u32,
    /// Most particles accepted per frame.
    pub max_particles: u32,
    /// Frame rate assumed in positional mode when frames carry no recognisable time, Hz.
    pub fallback_rate_hz: f64,
    /// Where each field lives in a positional layout; `None` guesses (see
    /// [`XmlReader::notes`]). Used only when the file is read positionally.
    pub layout: Option<Arc<Layout>>,
    /// Keep the children of a positional frame that no field maps to as
    /// [`crate::Opaque`] XML in [`Frame::extra`] (what `convert` does, so nothing is
    /// lost). Off by default: readers that only need the model skip serialising them.
    pub keep_unmapped: bool,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            mode: ReadMode::Auto,
            max_depth: 64,
            max_particles: 1 << 22,
            fallback_rate_hz: 10.0,
            layout: None,
            keep_unmapped: false,
        }
    }
}

/// Streams the frames of an XML recording. Memory does not grow with the frame count:
/// one frame is decoded at a time into reused buffers.
///
/// A frame whose XML is well-formed but whose content is invalid (a NaN, a missing
/// controller, a duplicate index) yields an error and reading continues with the next
/// frame; malformed XML or a truncated file ends the stream after its error.
pub struct XmlReader<R: BufRead> {
    xml: quick_xml::Reader<LineCounter<R>>,
    bufs: Vec<Vec<u8>>,
    file: Arc<str>,
    header: Header,
    opts: ReadOptions,
    positional: bool,
    ordinal: u32,
    expected_index: u32,
    prev_t_ns: Option<u64>,
    finished: bool,
    pending: Option<Result<Frame>>,
    notes: BTreeSet<String>,
    /// The positional fast path's tokenizer (reused buffers).
    scan: scan::FrameScan,
    /// Reads the small rest of a positional frame from its collected bytes.
    sub: Option<Box<XmlReader<std::io::Cursor<Vec<u8>>>>>,
}

/// The result of parsing one frame's XML: syntax errors end the stream, content
/// errors only reject the frame.
enum FrameError {
    Fatal(DatasetError),
    Content(DatasetError),
}

type FrameResult<T> = std::result::Result<T, FrameError>;

impl XmlReader<BufReader<File>> {
    /// Opens a file and reads its header.
    ///
    /// # Errors
    /// If the file cannot be opened or its header is invalid.
    pub fn open(path: impl AsRef<Path>, opts: ReadOptions) -> Result<Self> {
        let path = path.as_ref();
        let name: Arc<str> = path.display().to_string().into();
        let f = File::open(path).map_err(|e| DatasetError::io(&name, e))?;
        // 256 KiB: fewer refills (each one splits a vertex the fast path then leaves to
        // quick-xml) measured ~3% faster than 64 KiB; memory stays bounded.
        Self::new(BufReader::with_capacity(1 << 18, f), name, opts)
    }
}

impl<R: BufRead> XmlReader<R> {
    /// Starts reading `input`, naming it `file` in errors, and reads the header.
    ///
    /// # Errors
    /// If the input is not UTF-8 XML, not a recording, or its header is invalid.
    pub fn new(mut input: R, file: Arc<str>, opts: ReadOptions) -> Result<Self> {
        let head = input.fill_buf().map_err(|e| DatasetError::io(&file, e))?;
        let loc0 = Location {
            file: file.clone(),
            line: 1,
            col: 1,
            frame: None,
        };
        if head.starts_with(&[0xFE, 0xFF]) || head.starts_with(&[0xFF, 0xFE]) {
            return Err(DatasetError::Xml {
                loc: loc0,
                msg: "wrong encoding: UTF-16 byte-order mark (recordings are UTF-8)".into(),
            });
        }
        // Without a byte-order mark, UTF-16 shows as ASCII bytes alternating with zeros.
        let utf16 = head.len() >= 2
            && ((head[0] == 0) != (head[1] == 0))
            && [head[0], head[1]]
                .iter()
                .any(|&b| b == b'<' || b.is_ascii_whitespace());
        if utf16 {
            return Err(DatasetError::Xml {
                loc: loc0,
                msg: "wrong encoding: UTF-16 without a byte-order mark (recordings are UTF-8)"
                    .into(),
            });
        }
        if head.starts_with(b"\x89MCAP") {
            return Err(DatasetError::Xml {
                loc: loc0,
                msg: "not XML: the file starts with the MCAP magic bytes (an MCAP recording \
                      with an .xml name?)"
                    .into(),
            });
        }
        let bom = head.starts_with(&[0xEF, 0xBB, 0xBF]);
        if bom {
            input.consume(3);
        }
        let mut xml = quick_xml::Reader::from_reader(LineCounter::new(input));
        xml.config_mut().trim_text(false);
        let mut r = XmlReader {
            xml,
            bufs: Vec::new(),
            file,
            header: Header::napkin(),
            opts,
            positional: false,
            ordinal: 0,
            expected_index: 0,
            prev_t_ns: None,
            finished: false,
            pending: None,
            notes: BTreeSet::new(),
            scan: scan::FrameScan::default(),
            sub: None,
        };
        r.read_prologue()?;
        Ok(r)
    }

    /// The recording's header (derived from the first frame in positional mode).
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// True when the file is being read positionally.
    pub fn is_positional(&self) -> bool {
        self.positional
    }

    /// What positional mode could not recognise or had to assume, one line each.
    pub fn notes(&self) -> impl Iterator<Item = &str> {
        self.notes.iter().map(String::as_str)
    }

    /// Name of the input used in errors.
    pub fn file(&self) -> &Arc<str> {
        &self.file
    }

    /// Bytes of the input consumed so far.
    pub fn bytes_read(&self) -> u64 {
        self.xml.get_ref().consumed()
    }

    fn pos(&self) -> (u32, u32) {
        self.xml.get_ref().position()
    }

    fn loc(&self, (line, col): (u32, u32), frame: Option<u32>) -> Location {
        Location {
            file: self.file.clone(),
            line,
            col,
            frame,
        }
    }

    fn err_at(&self, pos: (u32, u32), frame: Option<u32>, msg: impl Into<String>) -> DatasetError {
        DatasetError::Xml {
            loc: self.loc(pos, frame),
            msg: msg.into(),
        }
    }

    fn take_buf(&mut self) -> Vec<u8> {
        self.bufs.pop().unwrap_or_default()
    }

    fn put_buf(&mut self, buf: Vec<u8>) {
        self.bufs.push(buf);
    }

    /// Reads the next event into `buf`; maps parser errors to located errors.
    fn next_event<'b>(
        &mut self,
        buf: &'b mut Vec<u8>,
        frame: Option<u32>,
    ) -> Result<(Event<'b>, (u32, u32))> {
        buf.clear();
        let start = self.pos();
        let result = self.xml.read_event_into(buf);
        if let Some(at) = self.xml.get_ref().nul_at() {
            return Err(self.err_at(at, frame, "NUL byte (U+0000 is not allowed in XML)"));
        }
        match result {
            Ok(ev) => Ok((ev, start)),
            Err(e) => {
                let mut pos = self.pos();
                let at_end = self.xml.get_mut().fill_buf().is_ok_and(<[u8]>::is_empty);
                use quick_xml::errors::SyntaxError as Syntax;
                let unclosed = match e {
                    quick_xml::Error::Syntax(
                        Syntax::UnclosedSingleQuotedAttributeValue
                        | Syntax::UnclosedDoubleQuotedAttributeValue,
                    ) => Some("an attribute value that opens in this tag (a quote left open?)"),
                    quick_xml::Error::Syntax(Syntax::UnclosedTag) => Some("this tag"),
                    _ => None,
                };
                let msg = if let Some(what) = unclosed.filter(|_| at_end) {
                    // A quote left open swallows the rest of the file into one tag:
                    // point at where that tag starts, not at the end of the file.
                    pos = start;
                    format!("unexpected end of file inside {what}")
                } else if at_end {
                    format!("unexpected end of file (truncated file?): {e}")
                } else {
                    format!("xml syntax: {e}")
                };
                Err(DatasetError::Xml {
                    loc: Location {
                        file: self.file.clone(),
                        line: pos.0,
                        col: pos.1,
                        frame,
                    },
                    msg,
                })
            }
        }
    }

    fn truncated(&self, pos: (u32, u32), frame: Option<u32>, inside: &str) -> DatasetError {
        self.err_at(
            pos,
            frame,
            format!("unexpected end of file inside <{inside}> (truncated file?)"),
        )
    }

    /// Reads the element whose start tag was just read into a tree.
    fn read_node(
        &mut self,
        start: &BytesStart<'static>,
        pos: (u32, u32),
        depth: u32,
        frame: Option<u32>,
    ) -> Result<Node> {
        let mut buf = self.take_buf();
        if depth > self.opts.max_depth {
            return Err(DatasetError::Limit {
                loc: self.loc(pos, frame),
                what: "element nesting depth",
                limit: u64::from(self.opts.max_depth),
            });
        }
        let mut node = Node::from_start(start, pos).map_err(|m| self.err_at(pos, frame, m))?;
        loop {
            let (ev, p) = self.next_event(&mut buf, frame)?;
            match ev {
                Event::Start(e) => {
                    let e = e.into_owned();
                    let child = self.read_node(&e, p, depth + 1, frame)?;
                    node.children.push(child);
                }
                Event::Empty(e) => {
                    if depth + 1 > self.opts.max_depth {
                        return Err(DatasetError::Limit {
                            loc: self.loc(p, frame),
                            what: "element nesting depth",
                            limit: u64::from(self.opts.max_depth),
                        });
                    }
                    let child = Node::from_start(&e, p).map_err(|m| self.err_at(p, frame, m))?;
                    node.children.push(child);
                }
                Event::Text(t) => {
                    node.text.push_str(&t);
                }
                Event::GeneralRef(r) => {
                    if let Ok(Some(ch)) = r.resolve_char_ref() {
                        node.text.push(ch);
                        continue;
                    }
                    let ch = match &*r {
                        "lt" => "<",
                        "gt" => ">",
                        "amp" => "&",
                        "quot" => "\"",
                        "apos" => "'",
                        _ => "",
                    };
                    node.text.push_str(ch);
                }
                Event::CData(c) => node.text.push_str(&c),
                Event::End(_) => return Ok(node),
                Event::Eof => return Err(self.truncated(p, frame, &node.name)),
                _ => {}
            }
        }
    }

    /// Skips the rest of an element whose start tag was just read.
    fn skip_element(&mut self, depth: u32, frame: Option<u32>, name: &str) -> Result<()> {
        let mut buf = self.take_buf();
        let mut level = 1u32;
        while level > 0 {
            let (ev, p) = self.next_event(&mut buf, frame)?;
            match ev {
                Event::Start(_) => {
                    level += 1;
                    if depth + level > self.opts.max_depth {
                        return Err(DatasetError::Limit {
                            loc: self.loc(p, frame),
                            what: "element nesting depth",
                            limit: u64::from(self.opts.max_depth),
                        });
                    }
                }
                Event::End(_) => level -= 1,
                Event::Eof => return Err(self.truncated(p, frame, name)),
                _ => {}
            }
        }
        Ok(())
    }

    /// Reads the next frame into `frame`, reusing its buffers. Returns `Ok(false)` at
    /// the end of the recording.
    ///
    /// # Errors
    /// Content errors reject this frame only (the next call reads the next frame);
    /// syntax errors and truncation end the stream.
    pub fn read_frame_into(&mut self, frame: &mut Frame) -> Result<bool> {
        if let Some(p) = self.pending.take() {
            self.ordinal += 1;
            return p.map(|f| {
                *frame = f;
                true
            });
        }
        if self.finished {
            return Ok(false);
        }
        let r = if self.positional {
            match self.read_frame_positional(false) {
                Ok(Some(f)) => {
                    *frame = f;
                    Ok(true)
                }
                Ok(None) => Ok(false),
                Err(e) => Err(e),
            }
        } else {
            match self.read_frame_strict(frame) {
                Ok(more) => Ok(more),
                Err(FrameError::Content(e)) => Err(e),
                Err(FrameError::Fatal(e)) => {
                    self.finished = true;
                    Err(e)
                }
            }
        };
        if r.is_ok() && !self.finished {
            self.ordinal += 1;
        }
        r
    }

    fn fatal(&mut self, e: DatasetError) -> FrameError {
        self.finished = true;
        FrameError::Fatal(e)
    }

    /// Index, time and vertex-count checks shared by both modes; advances the expected
    /// index so one missing frame gives one error, not one per later frame.
    fn check_sequence(
        &mut self,
        index: u32,
        t_ns: u64,
        vertices: usize,
        start: (u32, u32),
        check_vertices: bool,
    ) -> Option<DatasetError> {
        let fr = Some(index);
        let mut err = None;
        if index < self.expected_index {
            err = Some(self.err_at(
                start,
                fr,
                format!(
                    "duplicate frame index {index} (expected {})",
                    self.expected_index
                ),
            ));
        } else if index > self.expected_index {
            err = Some(self.err_at(
                start,
                fr,
                format!(
                    "missing frames {}..{} (frame index jumps from {} to {index})",
                    self.expected_index,
                    index,
                    self.expected_index.wrapping_sub(1) as i64
                ),
            ));
        }
        if err.is_none()
            && let Some(prev) = self.prev_t_ns
            && t_ns <= prev
        {
            err = Some(self.err_at(
                start,
                fr,
                format!("time is not increasing ({prev} ns -> {t_ns} ns)"),
            ));
        }
        let want = self.header.cloth.particle_count as usize;
        if err.is_none() && check_vertices && vertices != want {
            err = Some(self.err_at(
                start,
                fr,
                format!("{vertices} vertices, the header says {want}"),
            ));
        }
        self.expected_index = self.expected_index.max(index.saturating_add(1));
        self.prev_t_ns = Some(self.prev_t_ns.map_or(t_ns, |p| p.max(t_ns)));
        err
    }
}

impl<R: BufRead> Iterator for XmlReader<R> {
    type Item = Result<Frame>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut f = Frame {
            positions: Vec::with_capacity(self.header.cloth.particle_count as usize),
            ..Frame::default()
        };
        match self.read_frame_into(&mut f) {
            Ok(true) => Some(Ok(f)),
            Ok(false) => None,
            Err(e) => Some(Err(e)),
        }
    }
}
