//! Reading memory does not grow with the number of frames: the peak heap while
//! streaming 2000 frames is no higher than while streaming 200 (within a small slack).
//! The input is generated on the fly by the real writer, so no large file is needed.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::RefCell;
use std::io::{BufReader, Read};
use std::rc::Rc;
use std::sync::atomic::{AtomicUsize, Ordering};

use dataset::{Frame, Header, ReadOptions, XmlReader, XmlWriter};

struct Counting;

static LIVE: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

// SAFETY: forwards to the system allocator and only adds bookkeeping.
#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let now = LIVE.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        PEAK.fetch_max(now, Ordering::Relaxed);
        // SAFETY: same layout contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        LIVE.fetch_sub(layout.size(), Ordering::Relaxed);
        // SAFETY: `ptr` came from `alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[derive(Clone, Default)]
struct Shared(Rc<RefCell<Vec<u8>>>);

impl std::io::Write for Shared {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// A `Read` that produces a recording of `frames` frames lazily, one frame at a time.
struct Generated {
    writer: Option<XmlWriter<Shared>>,
    sink: Shared,
    next: u32,
    frames: u32,
    frame: Frame,
    pos: usize,
}

impl Generated {
    fn new(frames: u32) -> Self {
        let header = Header::napkin();
        let sink = Shared::default();
        let writer = XmlWriter::new(sink.clone(), &header).expect("header");
        let rest = (0..400)
            .map(|p| header.cloth.grid_rest_position(p))
            .collect();
        Generated {
            writer: Some(writer),
            sink,
            next: 0,
            frames,
            frame: Frame::new(0, 0, rest),
            pos: 0,
        }
    }
}

impl Read for Generated {
    fn read(&mut self, out: &mut [u8]) -> std::io::Result<usize> {
        loop {
            {
                let mut buf = self.sink.0.borrow_mut();
                if self.pos < buf.len() {
                    let n = (buf.len() - self.pos).min(out.len());
                    out[..n].copy_from_slice(&buf[self.pos..self.pos + n]);
                    self.pos += n;
                    if self.pos == buf.len() {
                        buf.clear();
                        self.pos = 0;
                    }
                    return Ok(n);
                }
            }
            let Some(w) = self.writer.as_mut() else {
                return Ok(0);
            };
            if self.next < self.frames {
                self.frame.index = self.next;
                self.frame.t_ns = u64::from(self.next) * 100_000_000;
                self.frame.positions[0][2] = self.next as f32 * 1e-3;
                w.write_frame(&self.frame).expect("frame");
                self.next += 1;
            } else {
                let w = self.writer.take().expect("writer");
                w.finish_into_inner().expect("finish");
            }
        }
    }
}

fn peak_while_reading(frames: u32) -> usize {
    let input = BufReader::new(Generated::new(frames));
    PEAK.store(LIVE.load(Ordering::Relaxed), Ordering::Relaxed);
    let base = LIVE.load(Ordering::Relaxed);
    let mut reader =
        XmlReader::new(input, "generated".into(), ReadOptions::default()).expect("header");
    let mut frame = Frame::default();
    let mut n = 0u32;
    while reader.read_frame_into(&mut frame).expect("frame") {
        assert_eq!(frame.index, n);
        n += 1;
    }
    assert_eq!(n, frames);
    PEAK.load(Ordering::Relaxed) - base
}

#[test]
fn peak_memory_does_not_grow_with_frames() {
    let short = peak_while_reading(200);
    let long = peak_while_reading(2000);
    // 2000 frames of 400 particles is ~40 MB of XML; one decoded frame is ~5 kB.
    assert!(
        long < 1 << 20,
        "peak {long} bytes is more than a few buffers"
    );
    assert!(
        long <= short + 16 * 1024,
        "peak grew with the frame count: {short} B for 200 frames, {long} B for 2000"
    );
}
