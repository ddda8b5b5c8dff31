//! The positional fast path: one frame's bytes are collected with a light tokenizer
//! that records every element (name, attribute bytes, children) in a flat table, and
//! the cloth vertices, most of the frame's bytes, are read from that table without
//! building a tree or allocating per vertex. The frame's other children (a few dozen
//! small elements) still go through quick-xml and the element tree, with the vertex
//! list's content cut out.
//!
//! The fast path accepts a subset of what the tree path accepts and gives the same
//! numbers for it; anything else (comments, entities, non-ASCII bytes in the vertex
//! list, odd attribute syntax, a value the fast float parser rejects, a missing
//! place) sends the whole frame through the tree path, which reports the error.

use std::io::BufRead;

use quick_xml::events::Event;

use crate::error::{DatasetError, Result};
use crate::model::Frame;
use crate::xml::dom::Node;
use crate::xml::layout::Step;
use crate::xml::lines::LineCounter;

/// No element.
const NONE: u32 = u32::MAX;

/// One element of a frame, by byte offsets into the frame's bytes.
#[derive(Debug, Clone, Copy)]
pub(super) struct Elem {
    name: (u32, u32),
    /// Offset of the `>` (or `/>`) that ends the start tag.
    tag_end: u32,
    /// Offset of the `<` of the end tag (equal to `tag_end` for an empty element).
    close: u32,
    first_child: u32,
    next_sibling: u32,
    /// One past the last descendant's index in the table (descendants are contiguous).
    desc_end: u32,
}

/// Outcome of feeding bytes to the [`FrameScan`].
pub(super) enum Scan {
    /// The frame element ends at this offset (exclusive).
    Done(usize),
    /// More bytes are needed.
    More,
}

/// Tokenizer state for one frame, resumable across input buffers.
#[derive(Default)]
pub(super) struct FrameScan {
    /// The frame's bytes so far.
    pub bytes: Vec<u8>,
    pub elems: Vec<Elem>,
    /// `(element, last child)` of the open elements.
    stack: Vec<(u32, u32)>,
    pos: usize,
    /// Something the fast path does not handle (comments, PIs, CDATA, a mismatched
    /// end tag, nesting deeper than allowed): use the tree path for this frame.
    pub odd: bool,
}

impl FrameScan {
    pub(super) fn reset(&mut self) {
        self.bytes.clear();
        self.elems.clear();
        self.stack.clear();
        self.pos = 0;
        self.odd = false;
    }

    /// Tokenizes the bytes appended since the last call. `max_depth` bounds the
    /// nesting inside the frame.
    pub(super) fn feed(&mut self, max_depth: usize) -> Scan {
        let b = &self.bytes[..];
        loop {
            let Some(lt) = find_short(b'<', &b[self.pos..]) else {
                self.pos = b.len();
                return Scan::More;
            };
            let at = self.pos + lt;
            let Some(&next) = b.get(at + 1) else {
                self.pos = at;
                return Scan::More;
            };
            match next {
                b'/' => {
                    let Some(gt) = find_short(b'>', &b[at..]) else {
                        self.pos = at;
                        return Scan::More;
                    };
                    let end = at + gt;
                    let Some((open, _)) = self.stack.pop() else {
                        self.odd = true;
                        return Scan::Done(end + 1);
                    };
                    let n_elems = self.elems.len() as u32;
                    let e = &mut self.elems[open as usize];
                    let name = &b[e.name.0 as usize..e.name.1 as usize];
                    let closing = b[at + 2..end].trim_ascii_end();
                    if closing != name {
                        self.odd = true;
                    }
                    e.close = at as u32;
                    e.desc_end = n_elems;
                    self.pos = end + 1;
                    if self.stack.is_empty() {
                        return Scan::Done(end + 1);
                    }
                }
                b'!' | b'?' => {
                    let rest = &b[at..];
                    let close: &[u8] = if rest.starts_with(b"<!--") {
                        b"-->"
                    } else if rest.starts_with(b"<![CDATA[") {
                        b"]]>"
                    } else if next == b'?' {
                        b"?>"
                    } else if rest.len() < 9 {
                        // Not yet known which construct this is.
                        self.pos = at;
                        return Scan::More;
                    } else {
                        b">"
                    };
                    self.odd = true;
                    match memchr::memmem::find(&rest[2..], close) {
                        Some(k) => self.pos = at + 2 + k + close.len(),
                        None => {
                            self.pos = at;
                            return Scan::More;
                        }
                    }
                }
                _ => {
                    // A start tag: the name, then up to `>` outside quotes.
                    let mut i = at + 1;
                    while i < b.len() && !matches!(b[i], b' ' | b'\t' | b'\r' | b'\n' | b'/' | b'>')
                    {
                        i += 1;
                    }
                    let name_end = i;
                    // Jump between quotes and `>` with memchr rather than byte by byte:
                    // most of a frame's bytes are attribute values.
                    // Attribute names and values are a few bytes each: plain loops beat
                    // `memchr` calls on spans this short.
                    let gt = loop {
                        let Some(k) = b[i..]
                            .iter()
                            .position(|&c| matches!(c, b'>' | b'"' | b'\''))
                        else {
                            break None;
                        };
                        i += k;
                        let quote = b[i];
                        if quote == b'>' {
                            break Some(i);
                        }
                        // Inside a value up to its closing quote; a `<` there is odd.
                        let Some(q) = b[i + 1..].iter().position(|&c| c == quote || c == b'<')
                        else {
                            break None;
                        };
                        i += 1 + q;
                        if b[i] == b'<' {
                            self.odd = true;
                            match memchr::memchr(quote, &b[i..]) {
                                Some(q) => i += q,
                                None => break None,
                            }
                        }
                        i += 1;
                    };
                    let Some(gt) = gt else {
                        self.pos = at;
                        return Scan::More;
                    };
                    if name_end == at + 1 {
                        self.odd = true;
                    }
                    let empty = b[gt - 1] == b'/' && gt > name_end;
                    let tag_end = if empty { gt - 1 } else { gt };
                    let idx = self.elems.len() as u32;
                    self.elems.push(Elem {
                        name: ((at + 1) as u32, name_end as u32),
                        tag_end: tag_end as u32,
                        close: tag_end as u32,
                        first_child: NONE,
                        next_sibling: NONE,
                        desc_end: idx + 1,
                    });
                    if let Some((parent, last)) = self.stack.last_mut() {
                        if *last == NONE {
                            self.elems[*parent as usize].first_child = idx;
                        } else {
                            self.elems[*last as usize].next_sibling = idx;
                        }
                        *last = idx;
                    }
                    self.pos = gt + 1;
                    if !empty {
                        self.stack.push((idx, NONE));
                        if self.stack.len() > max_depth {
                            self.odd = true;
                        }
                    } else if self.stack.is_empty() {
                        // An empty frame element: the tree path reports it.
                        self.odd = true;
                        return Scan::Done(gt + 1);
                    }
                }
            }
        }
    }

    fn name(&self, e: u32) -> &[u8] {
        let e = &self.elems[e as usize];
        &self.bytes[e.name.0 as usize..e.name.1 as usize]
    }

    fn children(&self, e: u32) -> impl Iterator<Item = u32> + '_ {
        let mut c = self.elems[e as usize].first_child;
        std::iter::from_fn(move || {
            (c != NONE).then(|| {
                let this = c;
                c = self.elems[c as usize].next_sibling;
                this
            })
        })
    }

    /// Follows `steps` from element `e`.
    pub(super) fn walk(&self, mut e: u32, steps: &[Step]) -> Option<u32> {
        for s in steps {
            e = match s {
                Step::Index(i) => self.children(e).nth(*i)?,
                Step::Name(n) => self.children(e).find(|&c| self.name(c) == n.as_bytes())?,
            };
        }
        Some(e)
    }

    /// Byte range of the content of element `e` (between its start and end tags).
    pub(super) fn content(&self, e: u32) -> (usize, usize) {
        let el = &self.elems[e as usize];
        if el.close == el.tag_end {
            (el.tag_end as usize, el.tag_end as usize)
        } else {
            (el.tag_end as usize + 1, el.close as usize)
        }
    }

    /// The vertices: the children of `list`, each one's coordinates on the element at
    /// `item`, attributes `names`. `None` when anything in the list is outside what
    /// the fast path handles (the tree path then reads the frame).
    pub(super) fn vertices(
        &self,
        list: u32,
        item: &[Step],
        names: [&[u8]; 3],
        max: usize,
        out: &mut Vec<[f32; 3]>,
    ) -> Option<()> {
        let (a, z) = self.content(list);
        let content = &self.bytes[a..z];
        // Entities need decoding and non-ASCII bytes a UTF-8 check: the tree path does both.
        if memchr::memchr(b'&', content).is_some() || !content.is_ascii() {
            return None;
        }
        out.clear();
        for v in self.children(list) {
            if out.len() >= max {
                return None;
            }
            let p = self.walk(v, item)?;
            // Every element under the list must have attributes the tree path accepts;
            // the coordinates' element is checked while its values are picked out.
            for e in v..self.elems[v as usize].desc_end {
                if e != p {
                    check_attrs(self.attr_bytes(e))?;
                }
            }
            let mut xyz = [0f32; 3];
            let mut vals: [&[u8]; 3] = [&[]; 3];
            let mut found = [NONE; 3];
            check_attrs_named(self.attr_bytes(p), names, &mut vals, &mut found)?;
            for k in 0..3 {
                if found[k] == NONE {
                    return None;
                }
                xyz[k] = parse(vals[k])?;
            }
            out.push(xyz);
        }
        Some(())
    }

    fn attr_bytes(&self, e: u32) -> &[u8] {
        let el = &self.elems[e as usize];
        &self.bytes[el.name.1 as usize..el.tag_end as usize]
    }
}

/// `memchr(needle, b)` for spans that are usually short (the indentation between two
/// tags, a closing tag): a plain loop over the first bytes, `memchr` past them.
#[inline]
fn find_short(needle: u8, b: &[u8]) -> Option<usize> {
    const SHORT: usize = 24;
    let head = &b[..b.len().min(SHORT)];
    match head.iter().position(|&c| c == needle) {
        Some(k) => Some(k),
        None if b.len() > SHORT => memchr::memchr(needle, &b[SHORT..]).map(|k| k + SHORT),
        None => None,
    }
}

/// A coordinate value, correctly rounded; `None` for anything the tree path's parser
/// might treat differently (it then decides).
fn parse(v: &[u8]) -> Option<f32> {
    let x = match super::decimal::parse_decimal_f32(v) {
        Some((x, n)) if n == v.len() => x,
        _ => fast_float2::parse(v).ok()?,
    };
    x.is_finite().then_some(x)
}

/// Checks the attribute syntax of a start tag's bytes after the name (whitespace
/// separated `name="value"` pairs, either quote, no duplicates among the first 16).
fn check_attrs(b: &[u8]) -> Option<()> {
    let mut seen: [&[u8]; 16] = [&[]; 16];
    let mut n = 0;
    each_attr(b, |k, _| {
        if n == seen.len() || seen[..n].iter().any(|s| same(s, k)) {
            return None;
        }
        seen[n] = k;
        n += 1;
        Some(())
    })
}

/// [`check_attrs`], also picking out the values of `names` into `vals`.
fn check_attrs_named<'b>(
    b: &'b [u8],
    names: [&[u8]; 3],
    vals: &mut [&'b [u8]; 3],
    found: &mut [u32; 3],
) -> Option<()> {
    let mut seen: [&[u8]; 16] = [&[]; 16];
    let mut n = 0;
    each_attr(b, |k, v| {
        if n == seen.len() || seen[..n].iter().any(|s| same(s, k)) {
            return None;
        }
        seen[n] = k;
        n += 1;
        for (slot, want) in names.iter().enumerate() {
            if same(k, want) {
                vals[slot] = v;
                found[slot] = 0;
            }
        }
        Some(())
    })
}

/// Byte equality written out: attribute names are a few bytes, too short to be worth a
/// call to `memcmp`, which `==` on slices makes.
#[inline]
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x == y)
}

/// Calls `f(name, value)` for each attribute; `None` for anything but plain pairs.
#[inline]
fn each_attr<'b>(b: &'b [u8], mut f: impl FnMut(&'b [u8], &'b [u8]) -> Option<()>) -> Option<()> {
    let ws = |c: u8| matches!(c, b' ' | b'\t' | b'\r' | b'\n');
    let mut i = 0;
    loop {
        let j = i + b[i..].iter().take_while(|&&c| ws(c)).count();
        if j == b.len() {
            return Some(());
        }
        if j == i {
            return None; // pairs must be separated by whitespace
        }
        let mut k = j;
        while k < b.len() && super::vertex::is_name_byte(b[k]) {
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
        // Values are a few bytes: a plain loop beats two `memchr` calls (quote, then a
        // `<` inside the value) on spans this short.
        let mut end = start;
        loop {
            match *b.get(end)? {
                c if c == quote => break,
                b'<' => return None,
                _ => end += 1,
            }
        }
        f(&b[j..k], &b[start..end])?;
        i = end + 1;
    }
}

impl<R: BufRead> super::XmlReader<R> {
    /// Reads the next positional frame through the fast path. `None` when the next
    /// item is not a frame's start tag (the end of the list, a comment, an input
    /// error): the event loop then handles it, having consumed nothing but whitespace.
    pub(super) fn read_frame_fast(&mut self) -> Option<Result<Option<Frame>>> {
        // Whitespace between frames, then a start tag.
        loop {
            let b = self.xml.get_mut().fill_buf().ok()?;
            let ws = b.iter().take_while(|c| c.is_ascii_whitespace()).count();
            let starts =
                b.len() > ws + 1 && b[ws] == b'<' && !matches!(b[ws + 1], b'/' | b'!' | b'?');
            let more = ws == b.len() && ws > 0;
            self.xml.get_mut().consume(ws);
            if starts {
                break;
            }
            if !more {
                return None;
            }
        }
        let start = self.pos();
        let ordinal = Some(self.ordinal);
        let depth = (self.opts.max_depth as usize).saturating_sub(2);
        let mut scan = std::mem::take(&mut self.scan);
        scan.reset();
        loop {
            let avail = match self.xml.get_mut().fill_buf() {
                Ok(b) => b,
                Err(e) => {
                    self.finished = true;
                    self.scan = scan;
                    return Some(Err(DatasetError::io(&self.file, e)));
                }
            };
            if avail.is_empty() {
                self.finished = true;
                self.scan = scan;
                return Some(Err(self.truncated(start, ordinal, "frame")));
            }
            // At most 64 KiB at a time: a slice input's buffer is the whole rest of it.
            let n = avail.len().min(1 << 16);
            let before = scan.bytes.len();
            scan.bytes.extend_from_slice(&avail[..n]);
            match scan.feed(depth) {
                Scan::Done(end) => {
                    self.xml.get_mut().consume(end - before);
                    scan.bytes.truncate(end);
                    break;
                }
                Scan::More => self.xml.get_mut().consume(n),
            }
        }
        if let Some(at) = self.xml.get_ref().nul_at() {
            self.finished = true;
            self.scan = scan;
            return Some(Err(self.err_at(
                at,
                ordinal,
                "NUL byte (U+0000 is not allowed in XML)",
            )));
        }
        let r = self.interpret_scanned(&scan, start);
        self.scan = scan;
        Some(r.map(Some))
    }

    /// The frame in `scan`: vertices from the table when the fast path handles them,
    /// the rest (or, failing that, all) as a tree.
    fn interpret_scanned(&mut self, scan: &FrameScan, start: (u32, u32)) -> Result<Frame> {
        let default_item = [Step::Index(0)];
        let default_list = [Step::Index(11), Step::Index(0), Step::Index(0)];
        let layout = self.opts.layout.clone();
        let (list, item, names): (&[Step], &[Step], [&[u8]; 3]) = match &layout {
            Some(l) => (
                l.vertices.child.steps(),
                l.vertices.item.steps(),
                [
                    l.vertices.attrs[0].as_bytes(),
                    l.vertices.attrs[1].as_bytes(),
                    l.vertices.attrs[2].as_bytes(),
                ],
            ),
            None => (&default_list, &default_item, [b"x", b"y", b"z"]),
        };
        let max = self.opts.max_particles as usize;
        let mut fast = None;
        if !scan.odd
            && let Some(l) = scan.walk(0, list)
        {
            let mut out = Vec::with_capacity(self.header.cloth.particle_count as usize);
            if scan.vertices(l, item, names, max, &mut out).is_some() {
                fast = Some((scan.content(l), out));
            }
        }
        if let Some(((a, z), positions)) = fast {
            let node = self.tree_of(&scan.bytes[..a], &scan.bytes[z..], start)?;
            if let Ok(frame) = self.interpret_positional(&node, Some(positions)) {
                return self.sequence_checked(frame, start);
            }
            // An error: read the whole frame as a tree so it names the right line.
        }
        let node = self.tree_of(&scan.bytes, &[], start)?;
        let frame = self.interpret_positional(&node, None)?;
        self.sequence_checked(frame, start)
    }

    fn sequence_checked(&mut self, frame: Frame, start: (u32, u32)) -> Result<Frame> {
        match self.check_sequence(frame.index, frame.t_ns, frame.positions.len(), start, true) {
            Some(e) => Err(e),
            None => Ok(frame),
        }
    }

    /// The element tree of `head` followed by `tail`, which start at `start` in the file.
    fn tree_of(&mut self, head: &[u8], tail: &[u8], start: (u32, u32)) -> Result<Node> {
        let mut bytes = Vec::with_capacity(head.len() + tail.len());
        bytes.extend_from_slice(head);
        bytes.extend_from_slice(tail);
        let ordinal = Some(self.ordinal);
        let sub = match &mut self.sub {
            Some(s) => s,
            None => self.sub.insert(Box::new(super::XmlReader {
                xml: quick_xml::Reader::from_reader(LineCounter::new(std::io::Cursor::new(
                    Vec::new(),
                ))),
                bufs: Vec::new(),
                file: self.file.clone(),
                header: self.header.clone(),
                opts: self.opts.clone(),
                positional: true,
                ordinal: 0,
                expected_index: 0,
                prev_t_ns: None,
                finished: false,
                pending: None,
                notes: Default::default(),
                scan: FrameScan::default(),
                sub: None,
            })),
        };
        sub.xml = quick_xml::Reader::from_reader(LineCounter::at(
            std::io::Cursor::new(bytes),
            start.0,
            start.1,
        ));
        sub.xml.config_mut().trim_text(false);
        let mut buf = sub.take_buf();
        let (ev, pos) = sub.next_event(&mut buf, ordinal)?;
        let node = match ev {
            Event::Start(e) => {
                let e = e.into_owned();
                sub.read_node(&e, pos, 2, ordinal)
            }
            Event::Empty(_) => Err(sub.err_at(pos, ordinal, "empty frame element")),
            _ => Err(sub.err_at(pos, ordinal, "expected a frame element")),
        };
        sub.put_buf(buf);
        if node.is_err() {
            self.finished = true;
        }
        node
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scan(text: &str, chunk: usize) -> FrameScan {
        let mut s = FrameScan::default();
        for c in text.as_bytes().chunks(chunk) {
            s.bytes.extend_from_slice(c);
            if let Scan::Done(n) = s.feed(64) {
                assert_eq!(n, text.len());
                return s;
            }
        }
        panic!("frame did not end");
    }

    #[test]
    fn reads_vertices_across_any_chunking() {
        let text = r#"<F><a/><b k='1'><c/></b><M><O><L><V><C y="2" x="1" z="3"/><N n="q"/></V><V> <C z="6" x="4" y="5" /></V></L><S/></O></M></F>"#;
        for chunk in [1, 2, 3, 7, 1000] {
            let s = scan(text, chunk);
            assert!(!s.odd);
            let list = s
                .walk(0, &[Step::Index(2), Step::Index(0), Step::Index(0)])
                .expect("list");
            let mut out = Vec::new();
            s.vertices(list, &[Step::Index(0)], [b"x", b"y", b"z"], 10, &mut out)
                .expect("fast");
            assert_eq!(out, vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
        }
        // A `>` or the other quote inside a value does not end the tag.
        let text = r#"<F><L><V><C n='a>"b' x="1" y='2' z="3" m="'>"/></V></L></F>"#;
        for chunk in [1, 4, 1000] {
            let s = scan(text, chunk);
            assert!(!s.odd);
            let list = s.walk(0, &[Step::Index(0)]).expect("list");
            let mut out = Vec::new();
            s.vertices(list, &[Step::Index(0)], [b"x", b"y", b"z"], 10, &mut out)
                .expect("fast");
            assert_eq!(out, vec![[1.0, 2.0, 3.0]]);
        }
    }

    #[test]
    fn leaves_what_it_does_not_handle_to_the_tree_path() {
        let base = |v: &str| format!("<F><L>{v}</L></F>");
        let list = |s: &FrameScan| s.walk(0, &[Step::Index(0)]).expect("list");
        for bad in [
            r#"<V><C x="1" y="2"/></V>"#,
            r#"<V><C x="1" y="2" z="&#48;"/></V>"#,
            r#"<V><C x="1" y="2" z="3" x="1"/></V>"#,
            r#"<V><C x="1"y="2" z="3"/></V>"#,
            r#"<V><C x="1" y="2" z="NaN"/></V>"#,
            r#"<V><C x="1" y="2" z=" 3"/></V>"#,
        ] {
            let s = scan(&base(bad), 5);
            let mut out = Vec::new();
            let r = s.vertices(
                list(&s),
                &[Step::Index(0)],
                [b"x", b"y", b"z"],
                10,
                &mut out,
            );
            assert!(r.is_none(), "{bad}");
        }
        for odd in [
            "<F><L a='<'/></F>",
            r#"<F><L a="x<y" b='>'/></F>"#,
            "<F><!-- c --><L/></F>",
            "<F><L></X></F>",
            "<F><?p?><L/></F>",
        ] {
            assert!(scan(odd, 3).odd, "{odd}");
        }
    }
}
