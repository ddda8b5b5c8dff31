//! The vertex fast path: canonical `<v><p x y z/></v>` vertices straight from the
//! input buffer.

use std::io::BufRead;

use super::XmlReader;
use super::decimal::parse_prefix_f32;
use crate::model::Frame;

impl<R: BufRead> XmlReader<R> {
    /// Fast path inside `<vertices>`: consumes complete, valid canonical vertices
    /// (`<v><p x=".." y=".." z=".."/></v>`, any attribute order, whitespace, extra
    /// attributes) straight from the input buffer. It stops, consuming nothing of it, at
    /// anything else (a vertex split by the buffer end, an invalid value, comments,
    /// unknown elements, `</vertices>`), which the event loop then handles with full
    /// error reporting. Both paths accept exactly the same vertices.
    pub(super) fn fast_vertices(&mut self, frame: &mut Frame, max: usize) {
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
}

pub(super) fn skip_ws(b: &[u8], mut i: usize) -> usize {
    while i < b.len() && matches!(b[i], b' ' | b'\n' | b'\r' | b'\t') {
        i += 1;
    }
    i
}

pub(super) fn is_name_byte(c: u8) -> bool {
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
    let (x, n) = parse_prefix_f32(b.get(i..)?)?;
    let i = lit(b, i + n, b"\" y=\"")?;
    let (y, n) = parse_prefix_f32(b.get(i..)?)?;
    let i = lit(b, i + n, b"\" z=\"")?;
    let (z, n) = parse_prefix_f32(b.get(i..)?)?;
    let i = lit(b, i + n, b"\"/></v>")?;
    Some((i, [x, y, z]))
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
