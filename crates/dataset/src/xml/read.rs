//! Streaming XML reader: strict format v1 and a positional (legacy) mode.

use std::collections::BTreeSet;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::sync::Arc;

use quick_xml::events::{BytesStart, Event};

use super::dom::Node;
use super::lines::LineCounter;
use crate::error::{DatasetError, Location, Result};
use crate::model::{
    ClothInfo, Controller, Frame, GRASP_POINTS, GraspPointDef, GraspPointKind, GraspPointState,
    Header, Holder, SCHEMA_VERSION, TaskInfo, UpAxis, grid_grasp_points, seconds_to_ns,
};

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
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions {
            mode: ReadMode::Auto,
            max_depth: 64,
            max_particles: 1 << 22,
            fallback_rate_hz: 10.0,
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
        let pos = self.pos();
        match self.xml.read_event_into(buf) {
            Ok(ev) => Ok((ev, pos)),
            Err(e) => {
                let pos = self.pos();
                let at_end = self.xml.get_mut().fill_buf().is_ok_and(<[u8]>::is_empty);
                let msg = if at_end {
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

    fn read_prologue(&mut self) -> Result<()> {
        let mut buf = self.take_buf();
        // Declaration, then the root element.
        let root = loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Decl(d) => {
                    if let Some(Ok(enc)) = d.encoding() {
                        let enc = enc.to_ascii_lowercase();
                        if enc != "utf-8" && enc != "utf8" {
                            return Err(self.err_at(
                                pos,
                                None,
                                format!("wrong encoding: {enc} (recordings are UTF-8)"),
                            ));
                        }
                    }
                }
                Event::Start(e) => {
                    let node = Node::from_start(&e, pos).map_err(|m| self.err_at(pos, None, m))?;
                    break node;
                }
                Event::Empty(_) => {
                    return Err(self.err_at(pos, None, "empty root element: no frames"));
                }
                Event::Eof => return Err(self.err_at(pos, None, "empty file: no root element")),
                Event::Text(t) if !t.bytes().all(|b| b.is_ascii_whitespace()) => {
                    return Err(self.err_at(pos, None, "text before the root element"));
                }
                _ => {}
            }
        };
        let ours = root.name == "recording" && root.attr("format") == Some("clothtool-recording");
        if ours {
            match root.attr("schema").map(str::parse::<u32>) {
                Some(Ok(v)) if v > SCHEMA_VERSION => {
                    return Err(DatasetError::SchemaVersion {
                        file: self.file.clone(),
                        found: v,
                        supported: SCHEMA_VERSION,
                    });
                }
                Some(Ok(0)) | Some(Err(_)) | None => {
                    return Err(self.err_at(
                        (root.line, root.col),
                        None,
                        "<recording> needs a schema=\"1\" attribute",
                    ));
                }
                Some(Ok(_)) => {}
            }
        }
        self.positional = match self.opts.mode {
            ReadMode::Strict if !ours => {
                return Err(self.err_at(
                    (root.line, root.col),
                    None,
                    format!(
                        "<{}> is not a clothtool recording (use positional mode for other files)",
                        root.name
                    ),
                ));
            }
            ReadMode::Strict => false,
            ReadMode::Auto => !ours,
            ReadMode::Positional => true,
        };
        // Children 0 and 1 of the root, then the frame list (child 2).
        let mut header_node = None;
        let mut topology = None;
        let mut index = 0usize;
        loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Start(e) => {
                    let is_frames = e.name().as_ref() == "frames";
                    if (self.positional && index == 2) || (!self.positional && is_frames) {
                        break;
                    }
                    let node = self.read_node(&e.into_owned(), pos, 1, None)?;
                    match node.name.as_str() {
                        "header" => header_node = Some(node),
                        "topology" => topology = Some(node),
                        _ => {}
                    }
                    index += 1;
                }
                Event::Empty(e) => {
                    if self.positional && index == 2 || e.name().as_ref() == "frames" {
                        return Err(self.err_at(pos, None, "the frame list is empty"));
                    }
                    index += 1;
                }
                Event::End(_) => {
                    let what = if self.positional {
                        "the root has fewer than 3 children: no frame list at root[2]"
                    } else {
                        "no <frames> element"
                    };
                    return Err(self.err_at(pos, None, what));
                }
                Event::Eof => return Err(self.truncated(pos, None, &root.name)),
                _ => {}
            }
        }
        match (header_node, self.positional) {
            (Some(h), _) => {
                self.header = self.parse_header(&h, topology.as_ref())?;
                if let Some(w) = root.attr("writer") {
                    self.header.writer = w.to_owned();
                }
            }
            (None, false) => {
                return Err(self.err_at((root.line, root.col), None, "no <header> element"));
            }
            (None, true) => {
                // Derive the header from the first frame.
                match self.read_frame_positional(true) {
                    Ok(Some(f)) => self.pending = Some(Ok(f)),
                    Ok(None) => {
                        return Err(self.err_at(
                            (root.line, root.col),
                            None,
                            "the frame list is empty",
                        ));
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        Ok(())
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

    fn parse_header(&self, h: &Node, topology: Option<&Node>) -> Result<Header> {
        let at = |n: &Node, msg: String| self.err_at((n.line, n.col), None, msg);
        let cloth_node = h
            .child("cloth")
            .ok_or_else(|| at(h, "<header> has no <cloth>".into()))?;
        let num = |n: &Node, key: &str| -> Result<f64> {
            let v = n
                .attr(key)
                .ok_or_else(|| at(n, format!("<{}> needs a {key} attribute", n.name)))?;
            let x: f64 = v
                .trim()
                .parse()
                .map_err(|_| at(n, format!("{key}=\"{v}\" is not a number")))?;
            if !x.is_finite() {
                return Err(at(n, format!("{key}=\"{v}\" is not finite")));
            }
            Ok(x)
        };
        let int = |n: &Node, key: &str| -> Result<u32> {
            let v = n
                .attr(key)
                .ok_or_else(|| at(n, format!("<{}> needs a {key} attribute", n.name)))?;
            v.trim()
                .parse()
                .map_err(|_| at(n, format!("{key}=\"{v}\" is not a non-negative integer")))
        };
        let particle_count = int(cloth_node, "particles")?;
        if particle_count == 0 {
            return Err(at(cloth_node, "cloth has no particles".into()));
        }
        if particle_count > self.opts.max_particles {
            return Err(DatasetError::Limit {
                loc: self.loc((cloth_node.line, cloth_node.col), None),
                what: "particle count",
                limit: u64::from(self.opts.max_particles),
            });
        }
        let rows = int(cloth_node, "rows")?;
        let cols = int(cloth_node, "cols")?;
        if rows * cols != 0 && u64::from(rows) * u64::from(cols) != u64::from(particle_count) {
            return Err(at(
                cloth_node,
                format!("grid {rows} x {cols} does not match {particle_count} particles"),
            ));
        }
        let mut triangles = Vec::new();
        if let Some(t) = topology {
            let mut it = t.text.split_ascii_whitespace();
            loop {
                let mut tri = [0u32; 3];
                let mut got = 0;
                for slot in &mut tri {
                    match it.next() {
                        Some(s) => {
                            *slot = s.parse().map_err(|_| {
                                at(t, format!("topology index {s:?} is not an integer"))
                            })?;
                            if *slot >= particle_count {
                                return Err(at(
                                    t,
                                    format!(
                                        "topology index {s} >= particle count {particle_count}"
                                    ),
                                ));
                            }
                            got += 1;
                        }
                        None => break,
                    }
                }
                match got {
                    0 => break,
                    3 => triangles.push(tri),
                    _ => return Err(at(t, "topology length is not a multiple of 3".into())),
                }
            }
            if let Some(n) = t.attr("triangles")
                && n.parse::<usize>().ok() != Some(triangles.len())
            {
                return Err(at(
                    t,
                    format!("topology says {n} triangles but holds {}", triangles.len()),
                ));
            }
        }
        let cloth = ClothInfo {
            name: cloth_node.attr("name").unwrap_or("").to_owned(),
            rows,
            cols,
            size_m: [num(cloth_node, "width")?, num(cloth_node, "height")?],
            particle_count,
            particle_radius_m: num(cloth_node, "radius")?,
            triangles,
        };
        let (mut length_unit, mut time_unit, mut up_axis) =
            ("m".to_owned(), "s".to_owned(), UpAxis::Z);
        if let Some(u) = h.child("units") {
            length_unit = u.attr("length").unwrap_or("m").to_owned();
            time_unit = u.attr("time").unwrap_or("s").to_owned();
            if let Some(up) = u.attr("up") {
                up_axis = UpAxis::parse(up)
                    .ok_or_else(|| at(u, format!("up=\"{up}\" is not x, y or z")))?;
            }
        }
        if length_unit != "m" || time_unit != "s" {
            return Err(at(
                h,
                format!("units {length_unit}/{time_unit} are not supported (expected m/s)"),
            ));
        }
        let sample_rate_hz = match h.child("sampling") {
            Some(s) => num(s, "rate_hz")?,
            None => 10.0,
        };
        if sample_rate_hz <= 0.0 {
            return Err(at(h, format!("sample rate {sample_rate_hz} Hz")));
        }
        let mut grasp_points = Vec::new();
        if let Some(g) = h.child("grasp_points") {
            for p in g.children.iter().filter(|c| c.name == "grasp_point") {
                let name = p.attr("name").unwrap_or("").to_owned();
                let kind = p
                    .attr("kind")
                    .and_then(GraspPointKind::parse)
                    .ok_or_else(|| at(p, "grasp point kind must be corner or edge_mid".into()))?;
                let mut particles = Vec::new();
                for s in p.attr("particles").unwrap_or("").split_ascii_whitespace() {
                    let i: u32 = s.parse().map_err(|_| {
                        at(p, format!("grasp point particle {s:?} is not an integer"))
                    })?;
                    if i >= particle_count {
                        return Err(at(
                            p,
                            format!("grasp point particle {i} >= {particle_count}"),
                        ));
                    }
                    particles.push(i);
                }
                if particles.is_empty() {
                    return Err(at(p, format!("grasp point {name} maps to no particle")));
                }
                grasp_points.push(GraspPointDef {
                    name,
                    kind,
                    particles,
                });
            }
            if grasp_points.len() != GRASP_POINTS {
                return Err(at(
                    g,
                    format!(
                        "{} grasp points (expected {GRASP_POINTS})",
                        grasp_points.len()
                    ),
                ));
            }
        }
        let mut task = TaskInfo::default();
        if let Some(t) = h.child("task") {
            task.sequence = t.attr("sequence").unwrap_or("").to_owned();
            task.repetition = match t.attr("repetition") {
                Some(_) => int(t, "repetition")?,
                None => 0,
            };
            task.seed = match t.attr("seed") {
                Some(s) => Some(
                    s.parse()
                        .map_err(|_| at(t, format!("seed=\"{s}\" is not an integer")))?,
                ),
                None => None,
            };
            for c in &t.children {
                match c.name.as_str() {
                    "state" => task.path.push(c.attr("label").unwrap_or("").to_owned()),
                    "tag" => task.tags.push((
                        c.attr("key").unwrap_or("").to_owned(),
                        c.attr("value").unwrap_or("").to_owned(),
                    )),
                    _ => {}
                }
            }
        }
        Ok(Header {
            schema_version: SCHEMA_VERSION,
            writer: h
                .attr("writer")
                .map(str::to_owned)
                .unwrap_or_else(|| "unknown".into()),
            cloth,
            up_axis,
            length_unit,
            time_unit,
            sample_rate_hz,
            grasp_points,
            task,
        })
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

    /// Finds the next `<frame>` start tag (strict mode) or the end of the frame list.
    fn read_frame_strict(&mut self, frame: &mut Frame) -> FrameResult<bool> {
        let mut buf = self.take_buf();
        let ordinal = Some(self.ordinal);
        loop {
            let (ev, pos) = self
                .next_event(&mut buf, ordinal)
                .map_err(FrameError::Fatal)?;
            match ev {
                Event::Start(e) if e.name().as_ref() == "frame" => {
                    let index = attr_u32(&e, "index");
                    drop(e);
                    self.put_buf(buf);
                    return self.read_frame_body(frame, index, pos);
                }
                Event::Start(e) => {
                    let name = e.name().as_ref().to_owned();
                    self.skip_element(2, ordinal, &name)
                        .map_err(FrameError::Fatal)?;
                }
                Event::Empty(e) if e.name().as_ref() == "frame" => {
                    let e = self.err_at(pos, ordinal, "empty <frame/>");
                    return Err(FrameError::Content(e));
                }
                Event::End(_) => {
                    // </frames>: the rest must close the root.
                    self.finish_document().map_err(FrameError::Fatal)?;
                    self.finished = true;
                    return Ok(false);
                }
                Event::Eof => {
                    let e = self.truncated(pos, ordinal, "frames");
                    return Err(self.fatal(e));
                }
                _ => {}
            }
        }
    }

    fn finish_document(&mut self) -> Result<()> {
        let mut buf = self.take_buf();
        loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Eof => {
                    return Err(self.truncated(pos, None, "recording"));
                }
                Event::End(_) => break,
                Event::Start(e) => {
                    let name = e.name().as_ref().to_owned();
                    self.skip_element(1, None, &name)?;
                }
                _ => {}
            }
        }
        loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Eof => return Ok(()),
                Event::Text(t) if t.bytes().all(|b| b.is_ascii_whitespace()) => {}
                Event::Comment(_) | Event::PI(_) => {}
                _ => return Err(self.err_at(pos, None, "content after the root element")),
            }
        }
    }

    /// Parses the children of `<frame>` (strict v1 names), leaving the reader after
    /// `</frame>` even when the content is invalid.
    fn read_frame_body(
        &mut self,
        frame: &mut Frame,
        index: std::result::Result<Option<u32>, String>,
        start: (u32, u32),
    ) -> FrameResult<bool> {
        let mut buf = self.take_buf();
        let mut first: Option<DatasetError> = None;
        let index = match index {
            Ok(Some(i)) => i,
            Ok(None) => {
                first = Some(self.err_at(
                    start,
                    Some(self.ordinal),
                    "<frame> needs an index attribute",
                ));
                self.ordinal
            }
            Err(m) => {
                first = Some(self.err_at(start, Some(self.ordinal), m));
                self.ordinal
            }
        };
        let fr = Some(index);
        let note = |first: &mut Option<DatasetError>, e: DatasetError| {
            if first.is_none() {
                *first = Some(e);
            }
        };
        frame.index = index;
        frame.positions.clear();
        let mut t_ns: Option<u64> = None;
        let mut seen_ctrl = [false; 2];
        let mut seen_gp = [false; GRASP_POINTS];
        let mut seen_cloth = false;
        loop {
            let (ev, pos) = self.next_event(&mut buf, fr).map_err(|e| self.fatal(e))?;
            let (e, empty) = match ev {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(_) => break,
                Event::Eof => {
                    let e = self.truncated(pos, fr, "frame");
                    return Err(self.fatal(e));
                }
                _ => continue,
            };
            let at = |this: &Self, m: String| this.err_at(pos, fr, m);
            match e.name().as_ref() {
                "time" => match Attrs::of(&e).and_then(|a| parse_time(&a)) {
                    Ok(t) => t_ns = Some(t),
                    Err(m) => note(&mut first, at(self, m)),
                },
                "controller" => match Attrs::of(&e) {
                    Err(m) => note(&mut first, at(self, m)),
                    Ok(a) => {
                        let side = match a.get("side") {
                            Some("left") => Some(0),
                            Some("right") => Some(1),
                            _ => None,
                        };
                        match side {
                            Some(s) => {
                                if seen_ctrl[s] {
                                    note(&mut first, at(self, "duplicate controller".into()));
                                }
                                seen_ctrl[s] = true;
                                match parse_controller(&a) {
                                    Ok(c) => frame.controllers[s] = c,
                                    Err(m) => note(&mut first, at(self, m)),
                                }
                            }
                            None => note(
                                &mut first,
                                at(
                                    self,
                                    "<controller> needs side=\"left\" or side=\"right\"".into(),
                                ),
                            ),
                        }
                    }
                },
                "grasp_point" => match Attrs::of(&e) {
                    Err(m) => note(&mut first, at(self, m)),
                    Ok(a) => match a.u32("id") {
                        Ok(Some(id)) if (id as usize) < GRASP_POINTS => {
                            let id = id as usize;
                            if seen_gp[id] {
                                note(&mut first, at(self, format!("duplicate grasp point {id}")));
                            }
                            seen_gp[id] = true;
                            match parse_grasp_point(&a) {
                                Ok(g) => frame.grasp_points[id] = g,
                                Err(m) => note(&mut first, at(self, m)),
                            }
                        }
                        _ => note(
                            &mut first,
                            at(self, "<grasp_point> needs an id in 0..8".into()),
                        ),
                    },
                },
                "cloth" if !empty => {
                    seen_cloth = true;
                    if let Err(e) = self.read_cloth(frame, fr)? {
                        note(&mut first, e);
                    }
                    continue;
                }
                _ => {}
            }
            if !empty {
                let name = e.name().as_ref().to_owned();
                self.skip_element(3, fr, &name).map_err(|e| self.fatal(e))?;
            }
        }
        // Completeness and sequence checks, at the frame's start tag.
        let missing: Vec<String> = [
            (t_ns.is_none() && first.is_none(), "<time>".to_owned()),
            (!seen_ctrl[0], "<controller side=\"left\">".into()),
            (!seen_ctrl[1], "<controller side=\"right\">".into()),
            (!seen_cloth, "<cloth>".into()),
        ]
        .into_iter()
        .filter(|(m, _)| *m)
        .map(|(_, s)| s)
        .chain(
            seen_gp
                .iter()
                .enumerate()
                .filter(|(_, s)| !**s)
                .map(|(i, _)| format!("<grasp_point id=\"{i}\">")),
        )
        .collect();
        if !missing.is_empty() {
            note(
                &mut first,
                self.err_at(start, fr, format!("missing {}", missing.join(", "))),
            );
        }
        self.put_buf(buf);
        let t = t_ns.unwrap_or(0);
        frame.t_ns = t;
        if let Some(e) = self.check_sequence(index, t, frame.positions.len(), start, seen_cloth) {
            note(&mut first, e);
        }
        match first {
            Some(e) => Err(FrameError::Content(e)),
            None => Ok(true),
        }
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

    /// Reads `<cloth><mesh><vertices><v><p x y z/></v>...` up to `</cloth>`.
    /// Outer `Err` is fatal; inner `Err` is a content error of this frame.
    fn read_cloth(
        &mut self,
        frame: &mut Frame,
        fr: Option<u32>,
    ) -> FrameResult<std::result::Result<(), DatasetError>> {
        let mut buf = self.take_buf();
        let mut first: Option<DatasetError> = None;
        // depth relative to <cloth>: 1 = mesh, 2 = vertices, 3 = v, 4 = p
        let mut path: Vec<bool> = Vec::with_capacity(8); // true = on the vertex path
        let mut vertex_has_pos = false;
        let max = self.opts.max_particles as usize;
        let mut after_tag = true;
        loop {
            // quick-xml leaves the `<` that ends a text event for its next call, so
            // the fast path may only take over right after a tag.
            if after_tag && path.len() == 2 && path.iter().all(|&b| b) {
                self.fast_vertices(frame, max);
            }
            let (ev, pos) = self.next_event(&mut buf, fr).map_err(|e| self.fatal(e))?;
            after_tag = matches!(ev, Event::Start(_) | Event::End(_) | Event::Empty(_));
            match ev {
                Event::Start(e) => {
                    let depth = path.len() + 1;
                    if depth as u32 + 4 > self.opts.max_depth {
                        let e = DatasetError::Limit {
                            loc: self.loc(pos, fr),
                            what: "element nesting depth",
                            limit: u64::from(self.opts.max_depth),
                        };
                        return Err(self.fatal(e));
                    }
                    let on = path.iter().all(|&b| b)
                        && match (depth, e.name().as_ref()) {
                            (1, "mesh") | (2, "vertices") | (3, "v") => true,
                            (4, "p") => !vertex_has_pos,
                            _ => false,
                        };
                    if on && depth == 3 {
                        vertex_has_pos = false;
                    }
                    if on && depth == 4 {
                        vertex_has_pos = true;
                        self.push_vertex(&e, frame, pos, fr, max, &mut first)?;
                    }
                    path.push(on);
                }
                Event::Empty(e) => {
                    let depth = path.len() + 1;
                    let on = path.iter().all(|&b| b);
                    if on && depth == 4 && e.name().as_ref() == "p" && !vertex_has_pos {
                        vertex_has_pos = true;
                        self.push_vertex(&e, frame, pos, fr, max, &mut first)?;
                    } else if on && depth == 3 && e.name().as_ref() == "v" && first.is_none() {
                        first = Some(self.err_at(
                            pos,
                            fr,
                            format!("vertex {} has no <p> position", frame.positions.len()),
                        ));
                    }
                }
                Event::End(_) => match path.pop() {
                    None => break,
                    Some(on) => {
                        if on && path.len() == 2 && !vertex_has_pos && first.is_none() {
                            first = Some(self.err_at(
                                pos,
                                fr,
                                format!("vertex {} has no <p> position", frame.positions.len()),
                            ));
                        }
                    }
                },
                Event::Eof => {
                    let e = self.truncated(pos, fr, "cloth");
                    return Err(self.fatal(e));
                }
                _ => {}
            }
        }
        self.put_buf(buf);
        Ok(match first {
            Some(e) => Err(e),
            None => Ok(()),
        })
    }

    /// Fast path inside `<vertices>`: consumes complete, valid canonical vertices
    /// (`<v><p x=".." y=".." z=".."/></v>`, any attribute order, whitespace, extra
    /// attributes) straight from the input buffer. It stops, consuming nothing of it, at
    /// anything else (a vertex split by the buffer end, an invalid value, comments,
    /// unknown elements, `</vertices>`), which the event loop then handles with full
    /// error reporting. Both paths accept exactly the same vertices.
    fn fast_vertices(&mut self, frame: &mut Frame, max: usize) {
        loop {
            let used = {
                let Ok(b) = self.xml.get_mut().fill_buf() else {
                    return;
                };
                let mut used = 0;
                while frame.positions.len() < max {
                    match scan_vertex(&b[used..]) {
                        Some((n, xyz)) => {
                            frame.positions.push(xyz);
                            used += n;
                        }
                        None => break,
                    }
                }
                used
            };
            if used == 0 {
                return;
            }
            // One consume per buffer: the line counter scans the batch once.
            self.xml.get_mut().consume(used);
        }
    }

    fn push_vertex(
        &mut self,
        e: &BytesStart<'_>,
        frame: &mut Frame,
        pos: (u32, u32),
        fr: Option<u32>,
        max: usize,
        first: &mut Option<DatasetError>,
    ) -> FrameResult<()> {
        if frame.positions.len() >= max {
            let e = DatasetError::Limit {
                loc: self.loc(pos, fr),
                what: "particle count",
                limit: max as u64,
            };
            return Err(self.fatal(e));
        }
        match parse_xyz(e, "x", "y", "z") {
            Ok(Some(p)) => frame.positions.push(p),
            Ok(None) => {
                if first.is_none() {
                    *first = Some(self.err_at(
                        pos,
                        fr,
                        format!("vertex {} needs x, y and z", frame.positions.len()),
                    ));
                }
                frame.positions.push([0.0; 3]);
            }
            Err(m) => {
                if first.is_none() {
                    *first = Some(self.err_at(
                        pos,
                        fr,
                        format!("vertex {}: {m}", frame.positions.len()),
                    ));
                }
                frame.positions.push([0.0; 3]);
            }
        }
        Ok(())
    }

    /// Positional mode: reads the next child of the frame list as a tree and
    /// interprets it by position. With `derive_header`, also builds the header.
    fn read_frame_positional(&mut self, derive_header: bool) -> Result<Option<Frame>> {
        let mut buf = self.take_buf();
        let ordinal = Some(self.ordinal);
        let node = loop {
            let (ev, pos) = match self.next_event(&mut buf, ordinal) {
                Ok(x) => x,
                Err(e) => {
                    self.finished = true;
                    return Err(e);
                }
            };
            match ev {
                Event::Start(e) => {
                    let e = e.into_owned();
                    match self.read_node(&e, pos, 2, ordinal) {
                        Ok(n) => break n,
                        Err(err) => {
                            self.finished = true;
                            return Err(err);
                        }
                    }
                }
                Event::Empty(_) => {
                    return Err(self.err_at(pos, ordinal, "empty frame element"));
                }
                Event::End(_) => {
                    if let Err(e) = self.finish_document() {
                        self.finished = true;
                        return Err(e);
                    }
                    self.finished = true;
                    return Ok(None);
                }
                Event::Eof => {
                    self.finished = true;
                    return Err(self.truncated(pos, ordinal, "frame list"));
                }
                _ => {}
            }
        };
        let frame = self.interpret_positional(&node)?;
        if derive_header {
            self.header = self.derive_header(&frame);
        }
        let start = (node.line, node.col);
        match self.check_sequence(frame.index, frame.t_ns, frame.positions.len(), start, true) {
            Some(e) => Err(e),
            None => Ok(Some(frame)),
        }
    }

    fn derive_header(&mut self, first: &Frame) -> Header {
        let n = first.positions.len() as u32;
        let side = (f64::from(n)).sqrt().round() as u32;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &first.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(f64::from(p[k]));
                hi[k] = hi[k].max(f64::from(p[k]));
            }
        }
        let spread: Vec<f64> = (0..3).map(|k| hi[k] - lo[k]).collect();
        // The up axis is the axis of least spread in the first (flat) frame.
        let up = if spread[1] < spread[2] && spread[1] < spread[0] {
            UpAxis::Y
        } else {
            UpAxis::Z
        };
        let (w, h) = match up {
            UpAxis::Z => (spread[0], spread[1]),
            UpAxis::Y => (spread[0], spread[2]),
        };
        self.notes.insert(format!(
            "header derived from the first frame: {n} particles, up axis {} (least spread)",
            up.as_str()
        ));
        let mut header = if side >= 2 && side * side == n {
            self.notes.insert(format!(
                "assumed a {side} x {side} row-major grid with the standard grasp points"
            ));
            let mut h = Header::for_grid(ClothInfo::grid("unknown", side, side, w, h));
            h.grasp_points = grid_grasp_points(side, side);
            h
        } else {
            self.notes.insert(format!(
                "{n} particles is not a square grid: no topology and no grasp points"
            ));
            let mut info = ClothInfo::grid("unknown", 2, 2, w, h);
            info.rows = 0;
            info.cols = 0;
            info.particle_count = n;
            info.triangles.clear();
            let mut h = Header::for_grid(info);
            h.grasp_points.clear();
            h
        };
        header.up_axis = up;
        header.writer = "unknown (positional read)".into();
        header.sample_rate_hz = self.opts.fallback_rate_hz;
        header
    }

    fn interpret_positional(&mut self, node: &Node) -> Result<Frame> {
        let fr = Some(self.ordinal);
        let at = |n: &Node, m: String| DatasetError::Xml {
            loc: Location {
                file: self.file.clone(),
                line: n.line,
                col: n.col,
                frame: fr,
            },
            msg: m,
        };
        let kids = &node.children;
        if kids.len() < 12 {
            return Err(at(
                node,
                format!(
                    "frame <{}> has {} child elements; the positional layout needs the cloth at child 11",
                    node.name,
                    kids.len()
                ),
            ));
        }
        let verts = kids[11]
            .children
            .first()
            .and_then(|m| m.children.first())
            .ok_or_else(|| at(&kids[11], "frame child 11 has no [0][0] vertex list".into()))?;
        let mut positions = Vec::with_capacity(verts.children.len());
        if verts.children.len() > self.opts.max_particles as usize {
            return Err(DatasetError::Limit {
                loc: self.loc((verts.line, verts.col), fr),
                what: "particle count",
                limit: u64::from(self.opts.max_particles),
            });
        }
        for (i, v) in verts.children.iter().enumerate() {
            let p = v
                .children
                .first()
                .ok_or_else(|| at(v, format!("vertex {i} has no child carrying x, y, z")))?;
            let mut xyz = [0f32; 3];
            for (k, key) in ["x", "y", "z"].iter().enumerate() {
                let s = p
                    .attr(key)
                    .ok_or_else(|| at(p, format!("vertex {i} has no {key} attribute")))?;
                xyz[k] = parse_f32(s).map_err(|m| at(p, format!("vertex {i}: {key}: {m}")))?;
            }
            positions.push(xyz);
        }
        let index = match node.attr("index").map(str::parse::<u32>) {
            Some(Ok(i)) => i,
            Some(Err(_)) => return Err(at(node, "frame index is not an integer".into())),
            None => self.ordinal,
        };
        let mut frame = Frame::new(index, 0, positions);
        // Child 0: time.
        let tnode = &kids[0];
        frame.t_ns = match positional_time(tnode) {
            Some(Ok(t)) => t,
            Some(Err(m)) => return Err(at(tnode, m)),
            None => {
                self.notes.insert(format!(
                    "frame child 0 <{}>: no time recognised; using index / {} Hz",
                    tnode.name, self.opts.fallback_rate_hz
                ));
                seconds_to_ns(f64::from(index) / self.opts.fallback_rate_hz)
            }
        };
        // Children 1, 2: controllers.
        let mut have_ctrl = [false; 2];
        for (slot, n) in kids[1..3].iter().enumerate() {
            match positional_pose(n) {
                Some((pos, rot)) => {
                    let c = &mut frame.controllers[slot];
                    c.position = pos;
                    if let Some(q) = rot {
                        c.orientation = q;
                    } else {
                        self.notes.insert(format!(
                            "frame child {} <{}>: no controller orientation recognised",
                            slot + 1,
                            n.name
                        ));
                    }
                    c.tracked = true;
                    have_ctrl[slot] = true;
                    match positional_scalar(n, &["trigger"]) {
                        Some(t) => c.trigger = t,
                        None => {
                            self.notes.insert(format!(
                                "frame child {} <{}>: no trigger value recognised",
                                slot + 1,
                                n.name
                            ));
                        }
                    }
                }
                None => {
                    self.notes.insert(format!(
                        "frame child {} <{}>: no controller pose recognised",
                        slot + 1,
                        n.name
                    ));
                }
            }
        }
        // Children 3..=10: grasp points.
        for (g, n) in kids[3..11].iter().enumerate() {
            let gp = &mut frame.grasp_points[g];
            match positional_pose(n) {
                Some((pos, rot)) => {
                    gp.position = pos;
                    if let Some(q) = rot {
                        gp.orientation = q;
                    }
                }
                None => {
                    self.notes.insert(format!(
                        "frame child {} <{}>: no grasp-point pose recognised",
                        g + 3,
                        n.name
                    ));
                }
            }
            match positional_holder(n) {
                Some(PositionalHeld::Holder(h)) => gp.holder = h,
                Some(PositionalHeld::Yes) => {
                    // A plain "grasped" flag: attribute it to the nearer controller.
                    let d = |c: &Controller| {
                        (0..3)
                            .map(|k| (c.position[k] - gp.position[k]).powi(2))
                            .sum::<f32>()
                    };
                    gp.holder = if have_ctrl[0] && have_ctrl[1] {
                        if d(&frame.controllers[0]) <= d(&frame.controllers[1]) {
                            Holder::Left
                        } else {
                            Holder::Right
                        }
                    } else {
                        Holder::Left
                    };
                    self.notes.insert(
                        "grasped flags carry no controller: attributed to the nearer controller"
                            .into(),
                    );
                }
                Some(PositionalHeld::No) => gp.holder = Holder::None,
                None => {
                    self.notes.insert(format!(
                        "frame child {} <{}>: no grasped flag recognised",
                        g + 3,
                        n.name
                    ));
                }
            }
        }
        Ok(frame)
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

// ---- attribute helpers (strict path) ----

type Attr<'a> = std::borrow::Cow<'a, str>;

/// An element's attributes, decoded once. Each key carries a fingerprint (its length
/// and first seven bytes) so lookups and the duplicate check compare one word per key
/// instead of calling `memcmp` (this was a hot spot of the per-frame elements).
struct Attrs<'a>(Vec<(u64, &'a str, Attr<'a>)>);

/// Equal fingerprints mean equal keys for keys of up to seven bytes; longer keys are
/// confirmed by comparing the bytes.
#[inline]
fn key_fingerprint(k: &str) -> u64 {
    let b = k.as_bytes();
    let mut w = [0u8; 8];
    let n = b.len().min(7);
    w[..n].copy_from_slice(&b[..n]);
    w[7] = u8::try_from(b.len()).unwrap_or(u8::MAX);
    u64::from_le_bytes(w)
}

/// Splits `raw` (an element's text after its name) into `name="value"` pairs when
/// it has the plain shape the writer emits: whitespace-separated pairs, either quote,
/// no entities, no duplicates. `None` leaves the element to quick-xml's attribute
/// parser, which accepts the same pairs and reports what is wrong with the rest.
fn plain_attrs<'a>(raw: &'a str, out: &mut Vec<(u64, &'a str, Attr<'a>)>) -> Option<()> {
    let b = raw.as_bytes();
    let mut i = 0;
    loop {
        let j = skip_ws(b, i);
        if j == b.len() {
            return Some(());
        }
        if j == i {
            return None;
        }
        let mut k = j;
        while k < b.len() && is_name_byte(b[k]) {
            k += 1;
        }
        if k == j || b.get(k) != Some(&b'=') {
            return None;
        }
        let quote = *b.get(k + 1)?;
        if quote != b'"' && quote != b'\'' {
            return None;
        }
        let start = k + 2;
        let len = b.get(start..)?.iter().position(|&c| c == quote)?;
        let value = &raw[start..start + len];
        if value.bytes().any(|c| c == b'&' || c == b'<') {
            return None;
        }
        let key = &raw[j..k];
        let fp = key_fingerprint(key);
        if out.iter().any(|(f, k, _)| *f == fp && *k == key) {
            return None;
        }
        out.push((fp, key, Attr::Borrowed(value)));
        i = start + len + 1;
    }
}

impl<'a> Attrs<'a> {
    fn of(e: &'a BytesStart<'_>) -> std::result::Result<Self, String> {
        let mut v: Vec<(u64, &'a str, Attr<'a>)> = Vec::with_capacity(16);
        if plain_attrs(e.attributes_raw(), &mut v).is_some() {
            return Ok(Attrs(v));
        }
        v.clear();
        // Duplicates are checked here, with fingerprints, instead of by quick-xml.
        for a in e.attributes().with_checks(false) {
            let a = a.map_err(|err| format!("xml syntax: bad attribute: {err}"))?;
            let key = a.key.0;
            let fp = key_fingerprint(key);
            if v.iter().any(|(f, k, _)| *f == fp && *k == key) {
                return Err(format!("xml syntax: duplicate attribute `{key}`"));
            }
            v.push((fp, key, a.value));
        }
        Ok(Attrs(v))
    }

    fn get(&self, key: &str) -> Option<&str> {
        let fp = key_fingerprint(key);
        self.0
            .iter()
            .find(|(f, k, _)| *f == fp && (key.len() < 8 || *k == key))
            .map(|(_, _, v)| v.as_ref())
    }

    fn f32(&self, key: &str) -> std::result::Result<Option<f32>, String> {
        self.get(key)
            .map(|v| parse_f32(v).map_err(|m| format!("{key}: {m}")))
            .transpose()
    }

    fn u32(&self, key: &str) -> std::result::Result<Option<u32>, String> {
        self.get(key)
            .map(|v| {
                v.trim()
                    .parse()
                    .map_err(|_| format!("{key}=\"{v}\" is not a non-negative integer"))
            })
            .transpose()
    }

    /// `Ok(None)` if any of the three is missing.
    fn xyz(&self, keys: [&str; 3]) -> std::result::Result<Option<[f32; 3]>, String> {
        let mut out = [0f32; 3];
        for (slot, k) in out.iter_mut().zip(keys) {
            match self.f32(k)? {
                Some(v) => *slot = v,
                None => return Ok(None),
            }
        }
        Ok(Some(out))
    }

    fn quat(&self) -> std::result::Result<[f32; 4], String> {
        let mut q = [0f32; 4];
        for (slot, k) in q.iter_mut().zip(["qx", "qy", "qz", "qw"]) {
            *slot = self.f32(k)?.ok_or("orientation needs qx, qy, qz and qw")?;
        }
        Ok(q)
    }

    fn bool(&self, key: &str) -> std::result::Result<bool, String> {
        match self.get(key) {
            Some("1") | Some("true") => Ok(true),
            Some("0") | Some("false") => Ok(false),
            Some(v) => Err(format!("{key}=\"{v}\" is not 0 or 1")),
            None => Err(format!("missing {key} attribute")),
        }
    }
}

fn attr_u32(e: &BytesStart<'_>, key: &str) -> std::result::Result<Option<u32>, String> {
    Attrs::of(e)?.u32(key)
}

fn parse_f32(s: &str) -> std::result::Result<f32, String> {
    if let Some((v, n)) = parse_decimal_f32(s.as_bytes())
        && n == s.len()
    {
        return Ok(v);
    }
    let x: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?} is not a number"))?;
    if !x.is_finite() {
        return Err(format!("{s:?} is not a finite 32-bit float"));
    }
    Ok(x)
}

/// Reads the three attributes named `kx`, `ky`, `kz`. `Ok(None)` if any is missing.
fn parse_xyz(
    e: &BytesStart<'_>,
    kx: &str,
    ky: &str,
    kz: &str,
) -> std::result::Result<Option<[f32; 3]>, String> {
    Attrs::of(e)?.xyz([kx, ky, kz])
}

fn parse_controller(a: &Attrs<'_>) -> std::result::Result<Controller, String> {
    let position = a
        .xyz(["x", "y", "z"])?
        .ok_or("controller needs x, y and z")?;
    let orientation = a.quat()?;
    let trigger = a
        .f32("trigger")?
        .ok_or("controller needs a trigger attribute")?;
    crate::check::check_trigger(trigger)?;
    Ok(Controller {
        position,
        orientation,
        trigger,
        grip: a.bool("grip")?,
        trackpad: a.bool("trackpad")?,
        trackpad_axis: [a.f32("tx")?.unwrap_or(0.0), a.f32("ty")?.unwrap_or(0.0)],
        tracked: a.bool("tracked")?,
    })
}

fn parse_grasp_point(a: &Attrs<'_>) -> std::result::Result<GraspPointState, String> {
    let position = a
        .xyz(["x", "y", "z"])?
        .ok_or("grasp point needs x, y and z")?;
    let orientation = a.quat()?;
    let holder = match a.get("held") {
        Some(v) => {
            Holder::parse(v).ok_or_else(|| format!("held=\"{v}\" is not none, left or right"))?
        }
        None => return Err("grasp point needs a held attribute".into()),
    };
    Ok(GraspPointState {
        position,
        orientation,
        holder,
    })
}

fn parse_time(a: &Attrs<'_>) -> std::result::Result<u64, String> {
    if let Some(v) = a.get("ns") {
        return v
            .trim()
            .parse::<u64>()
            .map_err(|_| format!("time ns=\"{v}\" is not a non-negative integer"));
    }
    if let Some(v) = a.get("s") {
        let x: f64 = v
            .trim()
            .parse()
            .map_err(|_| format!("time s=\"{v}\" is not a number"))?;
        if !(x.is_finite() && (0.0..1.8e10).contains(&x)) {
            return Err(format!("time s=\"{v}\" is out of range"));
        }
        return Ok(seconds_to_ns(x));
    }
    Err("<time> needs an ns or s attribute".into())
}

// ---- vertex fast path ----

fn skip_ws(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && matches!(b[i], b' ' | b'\n' | b'\r' | b'\t') {
        i += 1;
    }
    i
}

fn is_name_byte(c: u8) -> bool {
    c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'.' | b':')
}

/// Parses one complete, valid canonical vertex at the start of `b` (after optional
/// whitespace). Returns the bytes it spans and the position, or `None` when `b` does
/// not start with one (the caller then uses the general parser).
fn scan_vertex(b: &[u8]) -> Option<(usize, [f32; 3])> {
    let i = skip_ws(b, 0);
    if let Some(hit) = scan_canonical(b, i) {
        return Some(hit);
    }
    scan_general(b, i)
}

/// The exact layout the writer emits: `<v><p x="X" y="Y" z="Z"/></v>`.
fn scan_canonical(b: &[u8], i: usize) -> Option<(usize, [f32; 3])> {
    // Constant-length literals compile to inline compares, not memcmp calls.
    fn lit<const N: usize>(b: &[u8], i: usize, want: &[u8; N]) -> Option<usize> {
        (b.get(i..i + N)? == want).then_some(i + N)
    }
    let i = lit(b, i, b"<v><p x=\"")?;
    let (x, n) = scan_decimal(b.get(i..)?)?;
    let i = lit(b, i + n, b"\" y=\"")?;
    let (y, n) = scan_decimal(b.get(i..)?)?;
    let i = lit(b, i + n, b"\" z=\"")?;
    let (z, n) = scan_decimal(b.get(i..)?)?;
    let i = lit(b, i + n, b"\"/></v>")?;
    // Converting after scanning lets the three divisions overlap in the pipeline.
    let (x, y, z) = (x.to_f32(), y.to_f32(), z.to_f32());
    Some((i, [x?, y?, z?]))
}

/// Parses a plain decimal (`-?digits[.digits][e[+-]digits]`, at most 19 significant
/// digits) at the start of `b`, correctly rounded to f32. Returns the value and the
/// bytes consumed (the caller checks what follows), or `None` for anything else, including
/// the rare inputs whose rounding it cannot prove (the caller then uses the general
/// parser, so results are always those of `str::parse::<f32>`).
///
/// Method: the mantissa `m` (< 2^64, exact) and power of ten `k` give `m * 10^k`.
/// When `m < 2^53` and `|k| <= 22` both are exact f64s, so one f64 multiply or divide
/// is the correctly rounded f64 of the true value. Narrowing that to f32 is correct
/// unless the f64 lies exactly halfway between two f32s (then the true value may be
/// on either side); that pattern, and results outside the normal f32 range, fall back.
fn parse_decimal_f32(b: &[u8]) -> Option<(f32, usize)> {
    let (d, n) = scan_decimal(b)?;
    Some((d.to_f32()?, n))
}

/// A decimal `(-1)^neg * m * 10^k` as scanned, before rounding.
#[derive(Clone, Copy)]
struct Decimal {
    m: u64,
    k: i32,
    neg: bool,
}

/// Scans `-?digits[.digits][e[+-]digits]` at the start of `b` (see [`parse_decimal_f32`]).
fn scan_decimal(b: &[u8]) -> Option<(Decimal, usize)> {
    let mut i = 0;
    let neg = b.first() == Some(&b'-');
    if neg {
        i += 1;
    }
    let mut m: u64 = 0;
    let mut digits = 0u32;
    let mut k: i32 = 0;
    let int_len = read_digits(b, &mut i, &mut m, &mut digits);
    let mut frac_len = 0;
    if b.get(i) == Some(&b'.') {
        i += 1;
        frac_len = read_digits(b, &mut i, &mut m, &mut digits);
        k -= frac_len as i32;
    }
    if int_len + frac_len == 0 || digits > 19 {
        return None;
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        i += 1;
        let eneg = match b.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let estart = i;
        let mut e: i32 = 0;
        while let Some(&c) = b.get(i) {
            if !c.is_ascii_digit() || i - estart > 4 {
                break;
            }
            e = e * 10 + i32::from(c - b'0');
            i += 1;
        }
        if i == estart {
            return None;
        }
        k += if eneg { -e } else { e };
    }
    if m >= 1 << 53 {
        return None;
    }
    Some((Decimal { m, k, neg }, i))
}

impl Decimal {
    /// The correctly rounded f32, or `None` where exactness is not proven.
    fn to_f32(self) -> Option<f32> {
        const POW10: [f64; 23] = [
            1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
            1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
        ];
        let Decimal { m, k, neg } = self;
        let mf = m as f64;
        let d = if m == 0 {
            0.0
        } else if (0..=22).contains(&k) {
            mf * POW10[k as usize]
        } else if (-22..0).contains(&k) {
            mf / POW10[(-k) as usize]
        } else {
            return None;
        };
        if d != 0.0 {
            // Outside the normal f32 range, or exactly halfway between two f32s.
            if !(f64::from(f32::MIN_POSITIVE)..=f64::from(f32::MAX)).contains(&d)
                || d.to_bits() & 0x1FFF_FFFF == 0x1000_0000
            {
                return None;
            }
        }
        let v = d as f32;
        Some(if neg { -v } else { v })
    }
}

/// Appends the decimal digits at `b[*i..]` to `m`, eight at a time where possible
/// (SWAR), and returns how many it read. `digits` over-counts significant digits
/// (never under-counts), which only sends more inputs to the general parser.
fn read_digits(b: &[u8], i: &mut usize, m: &mut u64, digits: &mut u32) -> usize {
    let start = *i;
    while *digits <= 11 {
        let Some(chunk) = b.get(*i..*i + 8) else {
            break;
        };
        let v = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
        let all_digits = ((v & 0xF0F0_F0F0_F0F0_F0F0)
            | (((v.wrapping_add(0x0606_0606_0606_0606)) & 0xF0F0_F0F0_F0F0_F0F0) >> 4))
            == 0x3333_3333_3333_3333;
        if !all_digits {
            break;
        }
        let v = v - 0x3030_3030_3030_3030;
        let v = v.wrapping_mul(10) + (v >> 8);
        let v = ((v & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32))
            + ((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32)))
            >> 32;
        *m = m.wrapping_mul(100_000_000).wrapping_add(v);
        if *m != 0 {
            *digits += 8;
        }
        *i += 8;
    }
    while let Some(&c) = b.get(*i) {
        if !c.is_ascii_digit() || *digits >= 20 {
            break;
        }
        *m = m.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
        *digits += u32::from(*m != 0);
        *i += 1;
    }
    *i - start
}

/// Any attribute order, extra attributes, whitespace, either quote.
fn scan_general(b: &[u8], mut i: usize) -> Option<(usize, [f32; 3])> {
    if b.get(i..i + 3)? != b"<v>" {
        return None;
    }
    i = skip_ws(b, i + 3);
    if b.get(i..i + 2)? != b"<p" {
        return None;
    }
    i += 2;
    let mut xyz = [0f32; 3];
    let mut seen = 0u8;
    loop {
        let j = skip_ws(b, i);
        if b.get(j..j + 2)? == b"/>" {
            i = j + 2;
            break;
        }
        if j == i {
            return None; // attributes must be separated by whitespace
        }
        let name_start = j;
        let mut k = j;
        while k < b.len() && is_name_byte(b[k]) {
            k += 1;
        }
        if k == name_start || *b.get(k)? != b'=' {
            return None;
        }
        let name = &b[name_start..k];
        let quote = *b.get(k + 1)?;
        if quote != b'"' && quote != b'\'' {
            return None;
        }
        let vstart = k + 2;
        let vlen = b.get(vstart..)?.iter().position(|&c| c == quote)?;
        let value = &b[vstart..vstart + vlen];
        if value.iter().any(|&c| c == b'&' || c == b'<') {
            return None;
        }
        let slot = match name {
            b"x" => 0,
            b"y" => 1,
            b"z" => 2,
            _ => 3,
        };
        if slot < 3 {
            if seen & (1 << slot) != 0 {
                return None;
            }
            // Correctly rounded like `str::parse`, straight from bytes; anything it
            // rejects (whitespace, odd syntax) goes to the general parser.
            let v: f32 = fast_float2::parse(value).ok()?;
            if !v.is_finite() {
                return None;
            }
            xyz[slot] = v;
            seen |= 1 << slot;
        } else if std::str::from_utf8(value).is_err() {
            return None;
        }
        i = vstart + vlen + 1;
    }
    if seen != 7 {
        return None;
    }
    i = skip_ws(b, i);
    if b.get(i..i + 4)? != b"</v>" {
        return None;
    }
    Some((i + 4, xyz))
}

// ---- positional helpers ----

fn positional_time(n: &Node) -> Option<std::result::Result<u64, String>> {
    if let Some(ns) = n.attr("ns") {
        return Some(
            ns.trim()
                .parse::<u64>()
                .map_err(|_| format!("time ns=\"{ns}\" is not an integer")),
        );
    }
    let text = n.text.trim();
    let candidate = n
        .attr_any(&["s", "t", "time", "seconds", "timestamp", "value"])
        .map(|(_, v)| v)
        .or((!text.is_empty()).then_some(text))
        .or_else(|| (n.attrs.len() == 1).then(|| n.attrs[0].1.as_str()))?;
    let x: f64 = candidate.trim().parse().ok()?;
    if !(x.is_finite() && (0.0..1.8e10).contains(&x)) {
        return Some(Err(format!("time {candidate:?} is out of range")));
    }
    Some(Ok(seconds_to_ns(x)))
}

fn xyz_of(n: &Node) -> Option<[f32; 3]> {
    let mut out = [0f32; 3];
    for (k, key) in ["x", "y", "z"].iter().enumerate() {
        out[k] = parse_f32(n.attr_any(&[key])?.1).ok()?;
    }
    Some(out)
}

fn quat_of(n: &Node) -> Option<[f32; 4]> {
    let mut q = [0f32; 4];
    for (k, key) in ["qx", "qy", "qz", "qw"].iter().enumerate() {
        q[k] = parse_f32(n.attr_any(&[key])?.1).ok()?;
    }
    Some(q)
}

fn quat_child(n: &Node) -> Option<[f32; 4]> {
    let c = n.child_like(&["rot", "orient", "quat"])?;
    let mut q = [0f32; 4];
    for (k, key) in ["x", "y", "z", "w"].iter().enumerate() {
        q[k] = parse_f32(c.attr_any(&[key])?.1).ok()?;
    }
    Some(q)
}

/// A position (attributes x, y, z on the element or a `position`-like child) and an
/// orientation (qx..qw attributes or a `rotation`-like child with x, y, z, w).
fn positional_pose(n: &Node) -> Option<([f32; 3], Option<[f32; 4]>)> {
    let pos = xyz_of(n).or_else(|| n.child_like(&["pos"]).and_then(xyz_of))?;
    let rot = quat_of(n).or_else(|| quat_child(n));
    Some((pos, rot))
}

fn positional_scalar(n: &Node, names: &[&str]) -> Option<f32> {
    if let Some((_, v)) = n.attr_any(names) {
        return parse_f32(v).ok();
    }
    let c = n.child_like(names)?;
    let v = c
        .attr_any(&["value", "v"])
        .map(|(_, v)| v)
        .unwrap_or(c.text.trim());
    parse_f32(v).ok()
}

enum PositionalHeld {
    Holder(Holder),
    Yes,
    No,
}

fn positional_holder(n: &Node) -> Option<PositionalHeld> {
    let keys = [
        "held",
        "grasped",
        "isgrasped",
        "is_grasped",
        "holder",
        "grabbed",
    ];
    let v = n.attr_any(&keys).map(|(_, v)| v.to_owned()).or_else(|| {
        n.child_like(&["grasp", "held", "grab"]).map(|c| {
            c.attr_any(&["value", "v"])
                .map(|(_, v)| v.to_owned())
                .unwrap_or_else(|| c.text.trim().to_owned())
        })
    })?;
    Some(match v.to_ascii_lowercase().as_str() {
        "left" | "l" => PositionalHeld::Holder(Holder::Left),
        "right" | "r" => PositionalHeld::Holder(Holder::Right),
        "none" | "false" | "0" | "no" => PositionalHeld::No,
        "true" | "1" | "yes" => PositionalHeld::Yes,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::parse_decimal_f32;

    fn check(text: &str) {
        let quoted = format!("{text}\"");
        let want: f32 = text.parse().expect("valid");
        if let Some((got, n)) = parse_decimal_f32(quoted.as_bytes()) {
            assert_eq!(got.to_bits(), want.to_bits(), "{text}");
            assert_eq!(n, text.len());
        }
    }

    /// The plain attribute splitter answers exactly like quick-xml where it answers.
    #[test]
    fn plain_attribute_splitter_agrees_with_quick_xml() {
        use quick_xml::events::BytesStart;
        let cases = [
            (r#"a x="1" y='2'  z="-0.5""#, true),
            (r#"a side="left" held="none""#, true),
            ("a\n  x=\"1\"\t", true),
            (r#"a"#, true),
            (r#"a v="x &amp; y""#, false),
            (r#"a x = "1""#, false),
            (r#"a x="1"y="2""#, false),
            (r#"a x="1" x="2""#, false),
            (r#"a x=1"#, false),
        ];
        for (text, plain) in cases {
            let e = BytesStart::from_content(text, 1);
            let mut fast = Vec::new();
            let got = super::plain_attrs(e.attributes_raw(), &mut fast);
            assert_eq!(got.is_some(), plain, "{text}");
            if plain {
                let want: Vec<(String, String)> = e
                    .attributes()
                    .map(|a| {
                        let a = a.expect("valid");
                        (a.key.0.to_owned(), a.value.into_owned())
                    })
                    .collect();
                let fast: Vec<(String, String)> = fast
                    .into_iter()
                    .map(|(_, k, v)| (k.to_owned(), v.into_owned()))
                    .collect();
                assert_eq!(fast, want, "{text}");
            }
        }
    }

    #[test]
    fn fast_decimal_parse_matches_std_on_shortest_f32_output() {
        // Every 4099th f32 bit pattern, as the writer prints it (ryu, shortest).
        let mut buf = ryu::Buffer::new();
        let mut hits = 0;
        for bits in (0..=u32::MAX).step_by(4099) {
            let v = f32::from_bits(bits);
            if !v.is_finite() {
                continue;
            }
            let text = buf.format_finite(v);
            check(text);
            hits += u32::from(parse_decimal_f32(format!("{text}\"").as_bytes()).is_some());
        }
        assert!(
            hits > 100_000,
            "the fast path must cover most values: {hits}"
        );
    }

    #[test]
    fn fast_decimal_parse_matches_std_on_random_decimals() {
        // Random mantissas of 1..=17 digits with random decimal points and exponents.
        let mut x = 0x9E37_79B9_7F4A_7C15u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        for _ in 0..400_000 {
            let digits = 1 + next() % 17;
            let m = next() % 10u64.pow(digits as u32);
            let point = next() % (digits + 1);
            let mut text = format!("{m:0width$}", width = digits as usize);
            text.insert(point as usize, '.');
            if text.ends_with('.') {
                text.push('0');
            }
            if next() % 3 == 0 {
                text.push_str(&format!("e-{}", next() % 12));
            }
            check(&text);
        }
    }

    #[test]
    fn fast_decimal_parse_matches_std_on_long_and_odd_decimals() {
        for text in [
            "0",
            "-0",
            "0.0",
            "-0.0",
            "1",
            "1.5",
            "0.1",
            "0.2",
            "0.3",
            "16777217",
            "16777219",
            "0.026315789473684211",
            "3.4028235e38",
            "1.1754944e-38",
            "1e-45",
            "123456789012345678",
            "1.00000005960464477539",
            "0.000000059604644775390625",
            "2.5e-3",
            "7E2",
        ] {
            check(text);
        }
        for bad in ["", "-", ".", "e5", "1e", "+1", "nan", "inf"] {
            assert!(parse_decimal_f32(bad.as_bytes()).is_none(), "{bad}");
        }
        // Stops at the first byte that is not part of the number.
        assert_eq!(parse_decimal_f32(b"1x"), Some((1.0, 1)));
        assert_eq!(parse_decimal_f32(b"1.2.3"), Some((1.2, 3)));
    }
}
