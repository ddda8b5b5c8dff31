//! A `BufRead` adapter that knows the line and column of the next unread byte.

use std::io::{self, BufRead, Read};

/// Wraps a `BufRead` and counts newlines in the bytes its consumer takes.
pub(crate) struct LineCounter<R> {
    inner: R,
    consumed: u64,
    line: u32,
    line_start: u64,
    nul_at: Option<(u32, u32)>,
}

impl<R: BufRead> LineCounter<R> {
    pub(crate) fn new(inner: R) -> Self {
        LineCounter {
            inner,
            consumed: 0,
            line: 1,
            line_start: 0,
            nul_at: None,
        }
    }

    /// A counter whose first byte is at `(line, col)` of an enclosing file (for a
    /// frame's bytes read again on their own); [`Self::consumed`] is then offset.
    pub(crate) fn at(inner: R, line: u32, col: u32) -> Self {
        LineCounter {
            inner,
            consumed: u64::from(col.max(1) - 1),
            line,
            line_start: 0,
            nul_at: None,
        }
    }

    /// `(line, column)` of the next unread byte, both 1-based.
    pub(crate) fn position(&self) -> (u32, u32) {
        let col = self.consumed - self.line_start + 1;
        (self.line, u32::try_from(col).unwrap_or(u32::MAX))
    }

    /// `(line, column)` of the first NUL byte consumed, if any (XML forbids U+0000).
    pub(crate) fn nul_at(&self) -> Option<(u32, u32)> {
        self.nul_at
    }

    /// Bytes consumed so far.
    pub(crate) fn consumed(&self) -> u64 {
        self.consumed
    }
}

impl<R: BufRead> Read for LineCounter<R> {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        let n = {
            let avail = self.fill_buf()?;
            let n = avail.len().min(out.len());
            out[..n].copy_from_slice(&avail[..n]);
            n
        };
        self.consume(n);
        Ok(n)
    }
}

impl<R: BufRead> BufRead for LineCounter<R> {
    fn fill_buf(&mut self) -> io::Result<&[u8]> {
        self.inner.fill_buf()
    }

    fn consume(&mut self, amt: usize) {
        if amt == 0 {
            return;
        }
        // `fill_buf` on already-buffered data returns the same slice without IO.
        if let Ok(avail) = self.inner.fill_buf() {
            let taken = &avail[..amt.min(avail.len())];
            let (newlines, nul) = count_newlines_and_nul(taken);
            if nul && self.nul_at.is_none() {
                let at = taken.iter().position(|&b| b == 0).expect("a NUL was seen");
                let before = &taken[..at];
                let (line, line_start) = match before.iter().rposition(|&b| b == b'\n') {
                    Some(nl) => (
                        self.line.saturating_add(
                            u32::try_from(count_newlines_and_nul(before).0).unwrap_or(u32::MAX),
                        ),
                        self.consumed + nl as u64 + 1,
                    ),
                    None => (self.line, self.line_start),
                };
                let col = self.consumed + at as u64 - line_start + 1;
                self.nul_at = Some((line, u32::try_from(col).unwrap_or(u32::MAX)));
            }
            if newlines > 0 {
                self.line = self
                    .line
                    .saturating_add(u32::try_from(newlines).unwrap_or(u32::MAX));
                let last = taken
                    .iter()
                    .rposition(|&b| b == b'\n')
                    .expect("a newline was counted");
                self.line_start = self.consumed + last as u64 + 1;
            }
        }
        self.consumed += amt as u64;
        self.inner.consume(amt);
    }
}

/// Counts `\n` bytes and says whether there is a NUL, in one pass; u8 accumulators
/// over 255-byte chunks let the loop vectorise 16 bytes at a time (a plain
/// `filter().count()` widens every byte to u64).
fn count_newlines_and_nul(b: &[u8]) -> (usize, bool) {
    b.chunks(255).fold((0, false), |(n, z), c| {
        let (lines, zeros) = c.iter().fold((0u8, 0u8), |(acc, zero), &x| {
            (
                acc.wrapping_add(u8::from(x == b'\n')),
                zero | u8::from(x == 0),
            )
        });
        (n + lines as usize, z | (zeros != 0))
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn counts_newlines_across_chunks() {
        let mut v = vec![b'a'; 1000];
        for i in (0..1000).step_by(7) {
            v[i] = b'\n';
        }
        assert_eq!(super::count_newlines_and_nul(&v), (143, false));
        assert_eq!(super::count_newlines_and_nul(&[b'\n'; 600]), (600, false));
        v[999] = 0;
        assert_eq!(super::count_newlines_and_nul(&v), (143, true));
    }

    use super::*;

    #[test]
    fn tracks_lines_and_columns() {
        let mut r = LineCounter::new(&b"ab\ncd\nef"[..]);
        assert_eq!(r.position(), (1, 1));
        r.consume(4);
        assert_eq!(r.position(), (2, 2));
        r.consume(3);
        assert_eq!(r.position(), (3, 2));
    }

    #[test]
    fn remembers_the_first_nul() {
        let mut r = LineCounter::new(&b"ab\ncd\0e\0"[..]);
        r.consume(2);
        assert_eq!(r.nul_at(), None);
        r.consume(6);
        assert_eq!(r.nul_at(), Some((2, 3)));
    }
}
