//! A `BufRead` adapter that knows the line and column of the next unread byte.

use std::io::{self, BufRead, Read};

/// Wraps a `BufRead` and counts newlines in the bytes its consumer takes.
pub(crate) struct LineCounter<R> {
    inner: R,
    consumed: u64,
    line: u32,
    line_start: u64,
}

impl<R: BufRead> LineCounter<R> {
    pub(crate) fn new(inner: R) -> Self {
        LineCounter {
            inner,
            consumed: 0,
            line: 1,
            line_start: 0,
        }
    }

    /// `(line, column)` of the next unread byte, both 1-based.
    pub(crate) fn position(&self) -> (u32, u32) {
        let col = self.consumed - self.line_start + 1;
        (self.line, u32::try_from(col).unwrap_or(u32::MAX))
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
            let newlines = count_newlines(taken);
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

/// Counts `\n` bytes; u8 accumulators over 255-byte chunks let the loop vectorise
/// 16 bytes at a time (a plain `filter().count()` widens every byte to u64).
fn count_newlines(b: &[u8]) -> usize {
    b.chunks(255)
        .map(|c| {
            c.iter()
                .fold(0u8, |acc, &x| acc.wrapping_add(u8::from(x == b'\n'))) as usize
        })
        .sum()
}

#[cfg(test)]
mod tests {
    #[test]
    fn counts_newlines_across_chunks() {
        let mut v = vec![b'a'; 1000];
        for i in (0..1000).step_by(7) {
            v[i] = b'\n';
        }
        assert_eq!(super::count_newlines(&v), 143);
        assert_eq!(super::count_newlines(&[b'\n'; 600]), 600);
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
}
