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
    /// One past the element's last byte (the `>` of its end tag, or of `/>`).
    end: u32,
    /// The attributes are whitespace separated `name="value"` pairs (either quote, no
    /// `<` in a value), at most 16, no name twice: what [`each_attr`] accepts.
    plain: bool,
    first_child: u32,
    next_sibling: u32,
    /// One past the last descendant's index in the table (descendants are contiguous).
    desc_end: u32,
    /// Index of the element's first attribute in [`FrameScan::attrs`] (its attributes
    /// end where the next element's start; an element that is not `plain` has none).
    attrs: u32,
}

/// One attribute of a `plain` element, by byte offsets into the frame's bytes: the
/// value starts two bytes after the name (`="`) and ends at its closing quote.
#[derive(Debug, Clone, Copy)]
pub(super) struct Attr {
    name: (u32, u32),
    value_end: u32,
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
    /// The attributes of the `plain` elements, as [`plain_tag`] checked them, so the
    /// vertices are read without scanning their tags again.
    attrs: Vec<Attr>,
    /// `(element, last child)` of the open elements.
    stack: Vec<(u32, u32)>,
    pos: usize,
    /// Something the fast path does not handle (comments, PIs, CDATA, a mismatched
    /// end tag, nesting deeper than allowed): use the tree path for this frame.
    pub odd: bool,
    /// Length of the last frame read (kept by [`Self::reset`]).
    pub last_len: usize,
    /// The last frame's table tree, whose buffers [`Self::tree_into`] reuses.
    pub tree: Node,
}

impl FrameScan {
    pub(super) fn reset(&mut self) {
        self.bytes.clear();
        self.elems.clear();
        self.attrs.clear();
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
                    if !same(closing, name) {
                        self.odd = true;
                    }
                    e.close = at as u32;
                    e.end = (end + 1) as u32;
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
                    while i < b.len() && !is(b[i], NAME_END) {
                        i += 1;
                    }
                    let name_end = i;
                    // Most tags are plain `name="value"` lists: check their syntax
                    // while looking for the `>`, so the vertices need no second pass.
                    let first_attr = self.attrs.len() as u32;
                    let (gt, plain) = match plain_tag(b, name_end, &mut self.attrs) {
                        Tag::End(gt) => (Some(gt), true),
                        Tag::More => (None, true),
                        Tag::Odd => (find_tag_end(b, name_end, &mut self.odd), false),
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
                        end: (gt + 1) as u32,
                        plain,
                        first_child: NONE,
                        next_sibling: NONE,
                        desc_end: idx + 1,
                        attrs: first_attr,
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
    #[inline]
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
            // Every element under the list must have attributes the tree path accepts,
            // which the tokenizer checked.
            if !self.elems[v as usize..self.elems[v as usize].desc_end as usize]
                .iter()
                .all(|e| e.plain)
            {
                return None;
            }
            let xyz = plain_xyz(&self.bytes, self.attrs_of(p), names)?;
            out.push(xyz);
        }
        Some(())
    }

    /// The attributes of element `e` as the tokenizer found them (none unless `plain`).
    fn attrs_of(&self, e: u32) -> &[Attr] {
        let from = self.elems[e as usize].attrs as usize;
        let to = self
            .elems
            .get(e as usize + 1)
            .map_or(self.attrs.len(), |next| next.attrs as usize);
        &self.attrs[from..to]
    }

    fn attr_bytes(&self, e: u32) -> &[u8] {
        let el = &self.elems[e as usize];
        &self.bytes[el.name.1 as usize..el.tag_end as usize]
    }

    /// Fills `tree` with the frame's element tree built from the table, without
    /// `cut`'s content (the vertices, read by [`Self::vertices`]), reusing the strings
    /// and vectors `tree` holds from the last frame (frames share their shape, so after
    /// the first one this allocates nothing). It is the tree quick-xml gives for the
    /// same bytes, except that every `line` and `col` is 0: a frame whose
    /// interpretation fails is read again through quick-xml, which reports the error
    /// with its position, so the table tree needs none and counts no lines. `None` for
    /// anything whose tree needs quick-xml's decoding (entities, non-ASCII text,
    /// carriage returns, whitespace inside attribute values, odd attribute syntax or
    /// names), which the caller then builds that way (`tree` is then unspecified).
    pub(super) fn tree_into(&self, cut: u32, tree: &mut Node) -> Option<()> {
        if self.odd || self.elems.is_empty() {
            return None;
        }
        let (a, z) = self.content(cut);
        let plain = |b: &[u8]| b.is_ascii() && memchr::memchr2(b'&', b'\r', b).is_none();
        if !plain(&self.bytes[..a]) || !plain(&self.bytes[z..]) {
            return None;
        }
        self.fill_node(0, cut, tree)
    }

    fn fill_node(&self, e: u32, cut: u32, node: &mut Node) -> Option<()> {
        let el = self.elems[e as usize];
        let name = self.name(e);
        if name.is_empty() || !name.iter().all(|&c| super::vertex::is_name_byte(c)) {
            return None;
        }
        set_ascii(&mut node.name, name)?;
        let attrs = &mut node.attrs;
        let mut n = 0;
        each_attr(self.attr_bytes(e), |k, v| {
            if attrs[..n].iter().any(|(s, _)| same(s.as_bytes(), k)) {
                return None;
            }
            // quick-xml normalises tabs and newlines in values to spaces.
            if v.iter().any(|&c| matches!(c, b'\t' | b'\n')) {
                return None;
            }
            if n == attrs.len() {
                attrs.push(Default::default());
            }
            let (key, value) = &mut attrs[n];
            set_ascii(key, k)?;
            set_ascii(value, v)?;
            n += 1;
            Some(())
        })?;
        attrs.truncate(n);
        node.line = 0;
        node.col = 0;
        node.text.clear();
        if e == cut || el.close == el.tag_end {
            node.children.clear();
            return Some(());
        }
        let mut text_from = el.tag_end as usize + 1;
        let mut n = 0;
        for c in self.children(e) {
            let ce = self.elems[c as usize];
            node.text
                .push_str(ascii_str(&self.bytes[text_from..ce.name.0 as usize - 1])?);
            if n == node.children.len() {
                node.children.push(Node::default());
            }
            self.fill_node(c, cut, &mut node.children[n])?;
            n += 1;
            text_from = ce.end as usize;
        }
        node.children.truncate(n);
        node.text
            .push_str(ascii_str(&self.bytes[text_from..el.close as usize])?);
        Some(())
    }
}

/// Byte classes for the tokenizer's loops: one table load per byte instead of a chain
/// of comparisons.
const WS: u8 = 1;
/// A byte of an attribute name ([`super::vertex::is_name_byte`]).
const NAME: u8 = 2;
/// A byte that ends an element name: whitespace, `/` or `>`.
const NAME_END: u8 = 4;

static CLASS: [u8; 256] = {
    let mut t = [0u8; 256];
    let mut c = 0;
    while c < 256 {
        let b = c as u8;
        if matches!(b, b' ' | b'\t' | b'\r' | b'\n') {
            t[c] |= WS | NAME_END;
        }
        if matches!(b, b'/' | b'>') {
            t[c] |= NAME_END;
        }
        if b.is_ascii_alphanumeric() || matches!(b, b'_' | b'-' | b'.' | b':') {
            t[c] |= NAME;
        }
        c += 1;
    }
    t
};

#[inline]
fn is(c: u8, class: u8) -> bool {
    CLASS[c as usize] & class != 0
}

/// What [`plain_tag`] found.
enum Tag {
    /// A plain tag whose `>` is at this offset.
    End(usize),
    /// The tag goes on past the bytes so far.
    More,
    /// Not a plain tag: [`find_tag_end`] finds its end.
    Odd,
}

/// Scans the attributes of a start tag from `i` (just after its name) up to its `>`,
/// accepting exactly what [`each_attr`] and its callers accept: whitespace separated
/// `name="value"` pairs (either quote, no `<` in a value), at most 16 of them and no
/// name twice, then optional whitespace and `>` or `/>`.
/// The attributes go to the end of `attrs` when the tag is plain (`Tag::End`).
#[inline]
fn plain_tag(b: &[u8], i: usize, attrs: &mut Vec<Attr>) -> Tag {
    let first = attrs.len();
    let tag = plain_tag_attrs(b, i, attrs, first);
    if !matches!(tag, Tag::End(_)) {
        attrs.truncate(first);
    }
    tag
}

#[inline]
fn plain_tag_attrs(b: &[u8], mut i: usize, attrs: &mut Vec<Attr>, first: usize) -> Tag {
    loop {
        let (j, k, quote) = match short_attr(b, i) {
            Short::End(gt) => return Tag::End(gt),
            Short::Attr(j, k, quote) => {
                if attrs.len() - first == 16 {
                    return Tag::Odd;
                }
                (j, k, quote)
            }
            Short::Other => {
                let mut j = i;
                while j < b.len() && is(b[j], WS) {
                    j += 1;
                }
                let Some(&c) = b.get(j) else {
                    return Tag::More;
                };
                if c == b'>' {
                    return Tag::End(j);
                }
                if c == b'/' {
                    return match b.get(j + 1) {
                        Some(b'>') => Tag::End(j + 1),
                        Some(_) => Tag::Odd,
                        None => Tag::More,
                    };
                }
                if j == i || attrs.len() - first == 16 {
                    return Tag::Odd;
                }
                let mut k = j;
                while k < b.len() && is(b[k], NAME) {
                    k += 1;
                }
                let (Some(&eq), Some(&quote)) = (b.get(k), b.get(k + 1)) else {
                    return Tag::More;
                };
                if k == j || eq != b'=' || (quote != b'"' && quote != b'\'') {
                    return Tag::Odd;
                }
                (j, k, quote)
            }
        };
        let name = &b[j..k];
        if attrs[first..]
            .iter()
            .any(|a| same(&b[a.name.0 as usize..a.name.1 as usize], name))
        {
            return Tag::Odd;
        }
        let Some(end) = value_end(b, k + 2, quote) else {
            return Tag::More;
        };
        if b[end] == b'<' {
            return Tag::Odd;
        }
        attrs.push(Attr {
            name: (j as u32, k as u32),
            value_end: end as u32,
        });
        i = end + 1;
    }
}

/// What [`short_attr`] found.
enum Short {
    /// The tag ends with the `>` at this offset.
    End(usize),
    /// An attribute: its name `j..k`, then `=` and this opening quote.
    Attr(usize, usize, u8),
    /// Anything else: the byte-by-byte scan decides.
    Other,
}

/// The common next step of a plain tag, from one eight-byte word at `i`: the tag's end
/// (`>` or `/>`), or ` name="` with a single space and a name of one to five bytes.
/// The byte-by-byte scan in [`plain_tag_attrs`] would find the same, but there every
/// byte's class is a load that waits for the one before, and the offsets of one
/// attribute wait for the end of the last value; here they come from one load and a
/// few register operations, so the chain from value to value is shorter.
#[inline(always)]
fn short_attr(b: &[u8], i: usize) -> Short {
    let Some(chunk) = b.get(i..i + 8) else {
        return Short::Other;
    };
    let w = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
    match w as u8 {
        b'>' => Short::End(i),
        b'/' if (w >> 8) as u8 == b'>' => Short::End(i + 1),
        b' ' => {
            // A one-byte name first, on its own path: the offsets are then known
            // from `i` alone while the bytes are checked, so the next value's search
            // need not wait for the load and the search for `=`.
            let quote = chunk[3];
            if chunk[2] == b'=' && is(chunk[1], NAME) && (quote == b'"' || quote == b'\'') {
                return Short::Attr(i + 1, i + 2, quote);
            }
            // The first `=` (byte 0 is the space, so the lowest mark is a true one).
            let p = (marks(w, b'=').trailing_zeros() / 8) as usize;
            if !(2..=6).contains(&p) {
                return Short::Other;
            }
            let quote = chunk[p + 1];
            if (quote == b'"' || quote == b'\'') && chunk[1..p].iter().all(|&c| is(c, NAME)) {
                Short::Attr(i + 1, i + p, quote)
            } else {
                Short::Other
            }
        }
        _ => Short::Other,
    }
}

/// The bytes of `w` equal to `c`, as their high bits; a false mark can only follow a
/// true one, so the lowest mark is the first match.
#[inline(always)]
fn marks(w: u64, c: u8) -> u64 {
    const LO: u64 = 0x0101_0101_0101_0101;
    const HI: u64 = 0x8080_8080_8080_8080;
    let x = w ^ (LO * u64::from(c));
    x.wrapping_sub(LO) & !x & HI
}

/// The offset of the first `quote` or `<` at or after `i`, eight bytes at a time.
#[inline]
fn value_end(b: &[u8], mut i: usize, quote: u8) -> Option<usize> {
    // Values of up to 15 bytes (all coordinates) from two words, the offset picked by
    // a select: whether a value ends in the first word or the second varies from value
    // to value, and a branch on it would often be mispredicted.
    if let Some(chunk) = b.get(i..i + 16) {
        let word = |k: usize| u64::from_le_bytes(chunk[k..k + 8].try_into().expect("8 bytes"));
        let (w1, w2) = (word(0), word(8));
        let m1 = marks(w1, quote) | marks(w1, b'<');
        let m2 = marks(w2, quote) | marks(w2, b'<');
        let in_first = (m1.trailing_zeros() / 8) as usize;
        let in_second = 8 + (m2.trailing_zeros() / 8) as usize;
        let at = if m1 != 0 { in_first } else { in_second };
        if at < 16 {
            return Some(i + at);
        }
        i += 16;
    }
    while let Some(chunk) = b.get(i..i + 8) {
        let mut word = [0u8; 8];
        word.copy_from_slice(chunk);
        let w = u64::from_le_bytes(word);
        let m = marks(w, quote) | marks(w, b'<');
        if m != 0 {
            return Some(i + (m.trailing_zeros() / 8) as usize);
        }
        i += 8;
    }
    b[i..]
        .iter()
        .position(|&c| c == quote || c == b'<')
        .map(|k| i + k)
}

/// The `>` that ends a start tag whose attributes start at `i`, outside quotes; `None`
/// when it is past the bytes so far. Sets `odd` for a `<` inside a value.
fn find_tag_end(b: &[u8], mut i: usize, odd: &mut bool) -> Option<usize> {
    loop {
        let k = b[i..]
            .iter()
            .position(|&c| matches!(c, b'>' | b'"' | b'\''))?;
        i += k;
        let quote = b[i];
        if quote == b'>' {
            return Some(i);
        }
        // Inside a value up to its closing quote; a `<` there is odd.
        let q = b[i + 1..].iter().position(|&c| c == quote || c == b'<')?;
        i += 1 + q;
        if b[i] == b'<' {
            *odd = true;
            i += memchr::memchr(quote, &b[i..])?;
        }
        i += 1;
    }
}

fn ascii_str(b: &[u8]) -> Option<&str> {
    std::str::from_utf8(b).ok()
}

/// Sets `s` to the ASCII bytes `b`, keeping its allocation.
fn set_ascii(s: &mut String, b: &[u8]) -> Option<()> {
    s.clear();
    s.push_str(ascii_str(b)?);
    Some(())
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
    let x: f32 = fast_float2::parse(v).ok()?;
    x.is_finite().then_some(x)
}

/// The values of attributes `names` among `attrs` (as [`plain_tag`] found them in
/// `frame`), as coordinates; `None` when one is missing or its value is not one the
/// fast parser takes.
fn plain_xyz(frame: &[u8], attrs: &[Attr], names: [&[u8]; 3]) -> Option<[f32; 3]> {
    let mut xyz = [0f32; 3];
    let mut found = 0u8;
    for a in attrs {
        let name = &frame[a.name.0 as usize..a.name.1 as usize];
        let Some(k) = names.iter().position(|want| same(name, want)) else {
            continue;
        };
        let (start, end) = (a.name.1 as usize + 2, a.value_end as usize);
        xyz[k] = parse(&frame[start..end])?;
        found |= 1 << k;
    }
    (found == 7).then_some(xyz)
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
            // The first piece is about the last frame's size, so the bytes of the next
            // frame are not copied twice.
            let piece = match (scan.bytes.is_empty(), scan.last_len) {
                (true, last) if last > 0 => (last + 1024).clamp(4096, 1 << 16),
                _ => 1 << 16,
            };
            let n = avail.len().min(piece);
            let before = scan.bytes.len();
            scan.bytes.extend_from_slice(&avail[..n]);
            match scan.feed(depth) {
                Scan::Done(end) => {
                    self.xml.get_mut().consume(end - before);
                    scan.bytes.truncate(end);
                    scan.last_len = end;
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
        let mut tree = std::mem::take(&mut scan.tree);
        let r = self.interpret_scanned(&scan, &mut tree, start);
        scan.tree = tree;
        self.scan = scan;
        Some(r.map(Some))
    }

    /// The frame in `scan`: vertices from the table when the fast path handles them,
    /// the rest (or, failing that, all) as a tree.
    /// `tree` is the buffer for the table tree.
    fn interpret_scanned(
        &mut self,
        scan: &FrameScan,
        tree: &mut Node,
        start: (u32, u32),
    ) -> Result<Frame> {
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
                fast = Some((l, out));
            }
        }
        if let Some((l, positions)) = fast {
            if scan.tree_into(l, tree).is_none() {
                let (a, z) = scan.content(l);
                *tree = self.tree_of(&scan.bytes[..a], &scan.bytes[z..], start)?;
            }
            if let Ok(frame) = self.interpret_positional(tree, Some(positions)) {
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

    /// A seeded xorshift stream of numbers below `n` (`rand(n)`).
    fn below(mut state: u64) -> impl FnMut(usize) -> usize {
        move |n| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state % n as u64) as usize
        }
    }

    #[test]
    fn value_end_is_the_first_quote_or_lt_at_every_offset_and_length() {
        let mut rand = below(0x2545_F491_4F6C_DD1D);
        let alphabet = b"\"'<0123456789.-ax \xe9";
        for len in 0..80 {
            for _ in 0..40 {
                // Sparse ends, so values of every length up to the tail occur.
                let b: Vec<u8> = (0..len)
                    .map(|_| match rand(12) {
                        0 => alphabet[rand(3)],
                        _ => alphabet[3 + rand(alphabet.len() - 3)],
                    })
                    .collect();
                for i in 0..=len {
                    for quote in [b'"', b'\''] {
                        let want = (i..len).find(|&k| b[k] == quote || b[k] == b'<');
                        assert_eq!(value_end(&b, i, quote), want, "{i} in {b:?}");
                    }
                }
            }
        }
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

    /// A reader whose `tree_of` builds quick-xml trees (any positional file will do).
    fn tree_reader() -> super::super::XmlReader<&'static [u8]> {
        let mut doc = String::from("<?xml version=\"1.0\"?>\n<R>\n<A/>\n<B/>\n<Fs>\n<F>");
        doc.push_str("<t s=\"0\"/>");
        for _ in 0..10 {
            doc.push_str("<c/>");
        }
        doc.push_str("<M><O><L><V><C x=\"1\" y=\"2\" z=\"3\"/></V></L></O></M></F>\n</Fs>\n</R>\n");
        let doc: &'static str = Box::leak(doc.into_boxed_str());
        super::super::XmlReader::new(doc.as_bytes(), "t.xml".into(), Default::default())
            .expect("positional file")
    }

    fn without_positions(n: &mut Node) {
        n.line = 0;
        n.col = 0;
        n.children.iter_mut().for_each(without_positions);
    }

    /// The table's tree where it gives one, against quick-xml's for the same bytes.
    fn check_tree(r: &mut super::super::XmlReader<&'static [u8]>, text: &str) -> bool {
        // The reader starts a frame's bytes at its `<`.
        if !text.starts_with('<')
            || text
                .as_bytes()
                .get(1)
                .is_some_and(|&c| matches!(c, b'/' | b'!' | b'?'))
        {
            return false;
        }
        let mut s = FrameScan::default();
        s.bytes.extend_from_slice(text.as_bytes());
        let Scan::Done(n) = s.feed(64) else {
            return false;
        };
        s.bytes.truncate(n);
        // The tokenizer's attribute check is the splitter's, and so are the attribute
        // spans it keeps.
        for e in 0..s.elems.len() as u32 {
            let mut seen: Vec<(&[u8], &[u8])> = Vec::new();
            let split = each_attr(s.attr_bytes(e), |k, v| {
                if seen.len() == 16 || seen.iter().any(|&(s, _)| s == k) {
                    return None;
                }
                seen.push((k, v));
                Some(())
            });
            assert_eq!(s.elems[e as usize].plain, split.is_some(), "{text:?}");
            let kept: Vec<(&[u8], &[u8])> = s
                .attrs_of(e)
                .iter()
                .map(|a| {
                    let (j, k) = (a.name.0 as usize, a.name.1 as usize);
                    (&s.bytes[j..k], &s.bytes[k + 2..a.value_end as usize])
                })
                .collect();
            if split.is_some() {
                assert_eq!(kept, seen, "{text:?}");
            } else {
                assert!(kept.is_empty(), "{text:?}");
            }
        }
        // Cut out the content of the last element that has no newline in it, so
        // quick-xml sees the same lines and columns.
        let cut = (0..s.elems.len() as u32)
            .rev()
            .find(|&e| {
                let (a, z) = s.content(e);
                !s.bytes[a..z].contains(&b'\n')
            })
            .unwrap_or(0);
        let (a, z) = s.content(cut);
        let start = (7, 3);
        // A tree left from another frame, to check that every buffer is refilled.
        let mut tree = r
            .tree_of(
                b"<F a=\"1\" b=\"2\" c=\"3\">x<y/><z q=\"1\"><w/></z>",
                b"</F>",
                start,
            )
            .expect("stale tree");
        let ours = s.tree_into(cut, &mut tree).map(|()| tree);
        // The table tree has no positions (an error is reported from quick-xml's).
        let theirs = r.tree_of(&s.bytes[..a], &s.bytes[z..], start).map(|mut t| {
            without_positions(&mut t);
            t
        });
        r.finished = false;
        match (ours, theirs) {
            (Some(o), Ok(t)) => {
                assert_eq!(format!("{o:?}"), format!("{t:?}"), "{text:?}");
                true
            }
            (Some(o), Err(e)) => panic!(
                "{text:?}: table tree {o:?}, quick-xml error {e} (cut {cut}: {:?} + {:?})",
                String::from_utf8_lossy(&s.bytes[..a]),
                String::from_utf8_lossy(&s.bytes[z..])
            ),
            (None, _) => false,
        }
    }

    #[test]
    fn the_table_tree_is_the_quick_xml_tree() {
        let mut r = tree_reader();
        let base = "<F i=\"1\">\n <t s='0.5'/> text <a b=\"x y\" c='\"'>in<b/>side</a>\n\
                    <L><V><C x=\"1\" y=\"2\" z=\"3\"/></V>\n<V><C x=\"4\" y=\"5\" z=\"6\"/></V></L>\n\
                    <e  k=\"v\"/><g></g >\n</F>";
        for text in [
            "<F><a/></F>",
            "<F>\n\n  <a\tk=\"1\"\n/>\n</F>",
            "<F><a k=\"1\" k=\"2\"/></F>",
            "<F><a k=\"a\tb\"/></F>",
            "<F><a k=\"a\nb\"/></F>",
            "<F><a k=\"1\"/>\r\n</F>",
            "<F><a>&#48;</a></F>",
            "<F><a>\u{e9}</a></F>",
            "<F><a/b></F>",
            "<F><a k=\"1\"l=\"2\"/></F>",
            "<F><a k=1/></F>",
            "<F><a k/></F>",
            "<F><a/ ></F>",
            "<F><a></a\n></F>",
            "<F><1a/></F>",
            "<F><a.b-c:d_e/></F>",
            "<F>]]></F>",
            "<F>a>b</F>",
            "<F><a c='&quot;'/></F>",
            "<F><a k = \"v\"/></F>",
            base,
        ] {
            check_tree(&mut r, text);
        }
        assert!(check_tree(&mut r, base), "the table builds the usual frame");
        // Random edits of the usual frame: wherever the table gives a tree, it is
        // quick-xml's.
        let alphabet = b"<>/=\"' \t\n\r&;#!?-ax01.:]";
        let mut rand = below(0x9E37_79B9_7F4A_7C15);
        let (mut built, mut tried) = (0, 0);
        for _ in 0..20_000 {
            let mut b = base.as_bytes().to_vec();
            for _ in 0..1 + rand(3) {
                let at = rand(b.len());
                let c = alphabet[rand(alphabet.len())];
                match rand(3) {
                    0 => b[at] = c,
                    1 => b.insert(at, c),
                    _ => {
                        b.remove(at);
                    }
                }
            }
            let Ok(text) = String::from_utf8(b) else {
                continue;
            };
            tried += 1;
            if check_tree(&mut r, &text) {
                built += 1;
            }
        }
        assert!(built > tried / 10, "{built} of {tried}");
    }
}
