//! Streaming XML writer (format v1, see `docs/format-xml.md`).

use std::io::Write;
use std::path::Path;
use std::sync::Arc;

use quick_xml::escape::escape;

use crate::atomic::{AtomicFile, Commit};
use crate::check::{check_frame, check_header};
use crate::error::{DatasetError, Result};
use crate::identity::IdentityHasher;
use crate::model::{Controller, Frame, Header, SCHEMA_VERSION};

/// What a finished writer wrote.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct WriteSummary {
    /// Frames written.
    pub frames: u64,
    /// Bytes written.
    pub bytes: u64,
    /// Time of the last frame, nanoseconds (0 when empty).
    pub last_t_ns: u64,
}

/// Streams a recording to XML format v1.
///
/// `new` writes the prologue, header and topology; `write_frame` appends one frame;
/// `finish` closes the document and commits the sink (for [`AtomicFile`], the rename).
/// After a failed write every later call errors ([`DatasetError::Poisoned`]). Dropping
/// the writer without `finish` abandons the output: an [`AtomicFile`] is deleted, it
/// is never completed behind the caller's back.
pub struct XmlWriter<W: Write> {
    out: Counting<W>,
    header: Header,
    file: Arc<str>,
    frames: u64,
    last_t_ns: Option<u64>,
    poisoned: bool,
    line: Vec<u8>,
    identity: IdentityHasher,
}

impl XmlWriter<AtomicFile> {
    /// Creates `path` atomically (it appears only after [`XmlWriter::finish`]).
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

impl<W: Write> XmlWriter<W> {
    /// Starts a recording on any byte sink.
    ///
    /// # Errors
    /// If the header is invalid or the sink fails.
    pub fn new(out: W, header: &Header) -> Result<Self> {
        Self::with_name(out, header, "<memory>".into())
    }

    /// Like [`XmlWriter::new`], naming the output `file` in error messages.
    ///
    /// # Errors
    /// If the header is invalid or the sink fails.
    pub fn with_name(out: W, header: &Header, file: Arc<str>) -> Result<Self> {
        check_header(&file, header)?;
        let mut w = XmlWriter {
            out: Counting {
                inner: out,
                bytes: 0,
            },
            header: header.clone(),
            file,
            frames: 0,
            last_t_ns: None,
            poisoned: false,
            line: Vec::with_capacity(1 << 16),
            identity: IdentityHasher::new(header),
        };
        w.write_prologue()?;
        Ok(w)
    }

    /// The header being written.
    pub fn header(&self) -> &Header {
        &self.header
    }

    fn write_prologue(&mut self) -> Result<()> {
        let h = &self.header;
        let b = &mut self.line;
        b.clear();
        b.extend_from_slice(b"<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
        push_fmt(
            b,
            format_args!(
                "<recording format=\"clothtool-recording\" schema=\"{}\" writer=\"{}\">\n",
                SCHEMA_VERSION,
                escape(&h.writer)
            ),
        );
        b.extend_from_slice(b" <header>\n");
        push_fmt(
            b,
            format_args!(
                "  <units length=\"{}\" time=\"{}\" up=\"{}\"/>\n  <sampling rate_hz=\"{}\"/>\n",
                escape(&h.length_unit),
                escape(&h.time_unit),
                h.up_axis.as_str(),
                h.sample_rate_hz
            ),
        );
        let c = &h.cloth;
        push_fmt(
            b,
            format_args!(
                "  <cloth name=\"{}\" rows=\"{}\" cols=\"{}\" width=\"{}\" height=\"{}\" particles=\"{}\" radius=\"{}\"/>\n",
                escape(&c.name),
                c.rows,
                c.cols,
                c.size_m[0],
                c.size_m[1],
                c.particle_count,
                c.particle_radius_m
            ),
        );
        b.extend_from_slice(b"  <grasp_points>\n");
        for (i, g) in h.grasp_points.iter().enumerate() {
            let parts: Vec<String> = g.particles.iter().map(u32::to_string).collect();
            push_fmt(
                b,
                format_args!(
                    "   <grasp_point id=\"{i}\" name=\"{}\" kind=\"{}\" particles=\"{}\"/>\n",
                    escape(&g.name),
                    g.kind.as_str(),
                    parts.join(" ")
                ),
            );
        }
        b.extend_from_slice(b"  </grasp_points>\n");
        let t = &h.task;
        push_fmt(
            b,
            format_args!(
                "  <task sequence=\"{}\" repetition=\"{}\"",
                escape(&t.sequence),
                t.repetition
            ),
        );
        if let Some(seed) = t.seed {
            push_fmt(b, format_args!(" seed=\"{seed}\""));
        }
        b.extend_from_slice(b">\n");
        for s in &t.path {
            push_fmt(b, format_args!("   <state label=\"{}\"/>\n", escape(s)));
        }
        for (k, v) in &t.tags {
            push_fmt(
                b,
                format_args!("   <tag key=\"{}\" value=\"{}\"/>\n", escape(k), escape(v)),
            );
        }
        b.extend_from_slice(b"  </task>\n </header>\n");
        push_fmt(
            b,
            format_args!(" <topology triangles=\"{}\">", c.triangles.len()),
        );
        for (i, tri) in c.triangles.iter().enumerate() {
            if i > 0 {
                b.push(if i % 16 == 0 { b'\n' } else { b' ' });
            }
            push_fmt(b, format_args!("{} {} {}", tri[0], tri[1], tri[2]));
        }
        b.extend_from_slice(b"</topology>\n <frames>\n");
        self.flush_line()
    }

    fn flush_line(&mut self) -> Result<()> {
        if let Err(e) = self.out.write_all(&self.line) {
            self.poisoned = true;
            return Err(DatasetError::io(&self.file, e));
        }
        self.line.clear();
        Ok(())
    }

    /// Appends one frame.
    ///
    /// # Errors
    /// [`DatasetError::InvalidFrame`] when the frame's index is not the next one, its
    /// time does not increase, its particle count differs from the header or a value is
    /// not finite (nothing is written then); IO errors poison the writer.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<()> {
        if self.poisoned {
            return Err(DatasetError::Poisoned {
                file: self.file.clone(),
            });
        }
        let expected = u32::try_from(self.frames).unwrap_or(u32::MAX);
        check_frame(&self.file, &self.header, frame, expected, self.last_t_ns)?;
        let b = &mut self.line;
        let mut fb = ryu::Buffer::new();
        push_fmt(b, format_args!("  <frame index=\"{}\">\n", frame.index));
        push_fmt(
            b,
            format_args!(
                "   <time ns=\"{}\" s=\"{}\"/>\n",
                frame.t_ns,
                fb.format(frame.time_s())
            ),
        );
        for (side, c) in ["left", "right"].iter().zip(&frame.controllers) {
            write_controller(b, &mut fb, side, c);
        }
        for (i, g) in frame.grasp_points.iter().enumerate() {
            push_fmt(b, format_args!("   <grasp_point id=\"{i}\""));
            push_xyz(b, &mut fb, g.position);
            push_quat(b, &mut fb, g.orientation);
            push_fmt(b, format_args!(" held=\"{}\"/>\n", g.holder.as_str()));
        }
        b.extend_from_slice(b"   <cloth>\n    <mesh>\n     <vertices>\n");
        for p in &frame.positions {
            b.extend_from_slice(b"<v><p");
            push_xyz(b, &mut fb, *p);
            b.extend_from_slice(b"/></v>\n");
        }
        b.extend_from_slice(b"     </vertices>\n    </mesh>\n   </cloth>\n");
        for x in &frame.extra {
            push_fmt(b, format_args!("   <extra child=\"{}\">", x.child));
            b.extend_from_slice(x.xml.as_bytes());
            b.extend_from_slice(b"</extra>\n");
        }
        b.extend_from_slice(b"  </frame>\n");
        self.flush_line()?;
        self.identity.update(frame);
        self.frames += 1;
        self.last_t_ns = Some(frame.t_ns);
        Ok(())
    }

    fn close(&mut self) -> Result<WriteSummary> {
        if self.poisoned {
            return Err(DatasetError::Poisoned {
                file: self.file.clone(),
            });
        }
        self.line.extend_from_slice(b" </frames>\n</recording>\n");
        // The identity is known only now, so it follows the root element.
        let id = self.identity.identity().xml_instruction();
        self.line.extend_from_slice(id.as_bytes());
        self.line.push(b'\n');
        self.flush_line()?;
        self.out
            .flush()
            .map_err(|e| DatasetError::io(&self.file, e))?;
        Ok(WriteSummary {
            frames: self.frames,
            bytes: self.out.bytes,
            last_t_ns: self.last_t_ns.unwrap_or(0),
        })
    }

    /// Closes the document and returns the sink without committing it.
    ///
    /// # Errors
    /// If the final write fails.
    pub fn finish_into_inner(mut self) -> Result<(WriteSummary, W)> {
        let summary = self.close()?;
        Ok((summary, self.out.inner))
    }
}

impl<W: Commit> XmlWriter<W> {
    /// Closes the document and commits the sink (an [`AtomicFile`] is renamed into place).
    ///
    /// # Errors
    /// If the final write, flush or rename fails; the target is then left untouched.
    pub fn finish(mut self) -> Result<WriteSummary> {
        let summary = self.close()?;
        let file = self.file.clone();
        self.out
            .inner
            .commit()
            .map_err(|e| DatasetError::io(&file, e))?;
        Ok(summary)
    }
}

fn write_controller(b: &mut Vec<u8>, fb: &mut ryu::Buffer, side: &str, c: &Controller) {
    push_fmt(b, format_args!("   <controller side=\"{side}\""));
    push_xyz(b, fb, c.position);
    push_quat(b, fb, c.orientation);
    b.extend_from_slice(b" trigger=\"");
    b.extend_from_slice(fb.format(c.trigger).as_bytes());
    push_fmt(
        b,
        format_args!(
            "\" grip=\"{}\" trackpad=\"{}\"",
            u8::from(c.grip),
            u8::from(c.trackpad)
        ),
    );
    b.extend_from_slice(b" tx=\"");
    b.extend_from_slice(fb.format(c.trackpad_axis[0]).as_bytes());
    b.extend_from_slice(b"\" ty=\"");
    b.extend_from_slice(fb.format(c.trackpad_axis[1]).as_bytes());
    push_fmt(
        b,
        format_args!("\" tracked=\"{}\"/>\n", u8::from(c.tracked)),
    );
}

fn push_xyz(b: &mut Vec<u8>, fb: &mut ryu::Buffer, x: [f32; 3]) {
    for (name, v) in [(&b" x=\""[..], x[0]), (b" y=\"", x[1]), (b" z=\"", x[2])] {
        b.extend_from_slice(name);
        b.extend_from_slice(fb.format_finite(v).as_bytes());
        b.push(b'"');
    }
}

fn push_quat(b: &mut Vec<u8>, fb: &mut ryu::Buffer, q: [f32; 4]) {
    for (name, v) in [
        (&b" qx=\""[..], q[0]),
        (b" qy=\"", q[1]),
        (b" qz=\"", q[2]),
        (b" qw=\"", q[3]),
    ] {
        b.extend_from_slice(name);
        b.extend_from_slice(fb.format_finite(v).as_bytes());
        b.push(b'"');
    }
}

fn push_fmt(b: &mut Vec<u8>, args: std::fmt::Arguments<'_>) {
    b.write_fmt(args).expect("writing to a Vec cannot fail");
}

struct Counting<W> {
    inner: W,
    bytes: u64,
}

impl<W: Write> Write for Counting<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}
