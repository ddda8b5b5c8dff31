//! The lossless `/clothtool/frame` message: a versioned little-endian layout
//! (`docs/format-mcap.md`, "Lossless frame layout").
//!
//! ```text
//! offset  size      field
//! 0       4         magic "CTFR"
//! 4       2         layout version (u16, = 1)
//! 6       2         flags (u16, 0; reserved)
//! 8       4         frame index (u32)
//! 12      8         t_ns (u64)
//! 20      4         particle count n (u32)
//! 24      12 n      positions, f32, byte-shuffled planes (see below)
//! ..      2 x 41    controllers left, right: position 3 f32, orientation 4 f32 (x y z w),
//!                   trigger f32, trackpad axis 2 f32, buttons u8 (bit 0 grip,
//!                   bit 1 trackpad, bit 2 tracked)
//! ..      8 x 29    grasp points in header order: position 3 f32, orientation 4 f32,
//!                   holder u8 (0 none, 1 left, 2 right)
//! ```
//!
//! Positions are stored as 12 planes of `n` bytes: for axis x, y, z and for byte
//! 0 (least significant) ..= 3 of the f32's bit pattern, one byte per particle. The
//! planes of similar values (exponents, an axis that does not move) are long runs of
//! equal bytes that zstd compresses well; no value is rounded, so decoding gives the
//! identical bits.

use crate::model::{Controller, Frame, GRASP_POINTS, GraspPointState, Holder};

/// First bytes of every lossless frame message.
pub(crate) const MAGIC: &[u8; 4] = b"CTFR";
/// The layout version this build writes and the newest it reads.
pub(crate) const LAYOUT_VERSION: u16 = 1;
const FIXED: usize = 24;
const CONTROLLER: usize = 41;
const GRASP: usize = 29;

/// Encoded size of a frame with `n` particles.
pub(crate) fn encoded_len(n: usize) -> usize {
    FIXED + 12 * n + 2 * CONTROLLER + GRASP_POINTS * GRASP
}

/// Appends `frame` to `out` in layout version 1.
pub(crate) fn encode(frame: &Frame, out: &mut Vec<u8>) {
    let n = frame.positions.len();
    out.reserve(encoded_len(n));
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&LAYOUT_VERSION.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&frame.index.to_le_bytes());
    out.extend_from_slice(&frame.t_ns.to_le_bytes());
    out.extend_from_slice(&(n as u32).to_le_bytes());
    let start = out.len();
    out.resize(start + 12 * n, 0);
    let planes = &mut out[start..];
    for (p, x) in frame.positions.iter().enumerate() {
        for (axis, v) in x.iter().enumerate() {
            for (b, byte) in v.to_bits().to_le_bytes().into_iter().enumerate() {
                planes[(axis * 4 + b) * n + p] = byte;
            }
        }
    }
    for c in &frame.controllers {
        push_f32s(out, &c.position);
        push_f32s(out, &c.orientation);
        push_f32s(out, &[c.trigger]);
        push_f32s(out, &c.trackpad_axis);
        out.push(u8::from(c.grip) | u8::from(c.trackpad) << 1 | u8::from(c.tracked) << 2);
    }
    for g in &frame.grasp_points {
        push_f32s(out, &g.position);
        push_f32s(out, &g.orientation);
        out.push(g.holder.code() as u8);
    }
}

fn push_f32s(out: &mut Vec<u8>, v: &[f32]) {
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// Why a message could not be decoded (the caller adds file and record).
#[derive(Debug, PartialEq, Eq)]
pub(crate) enum DecodeError {
    /// Not a lossless frame message.
    Magic,
    /// A layout version newer than [`LAYOUT_VERSION`].
    Version(u16),
    /// Anything else, lowercase.
    Malformed(String),
}

impl std::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DecodeError::Magic => write!(f, "not a clothtool frame message (bad magic)"),
            DecodeError::Version(v) => write!(
                f,
                "frame layout version {v} is newer than the supported {LAYOUT_VERSION}"
            ),
            DecodeError::Malformed(m) => write!(f, "{m}"),
        }
    }
}

struct Cursor<'a> {
    buf: &'a [u8],
    pos: usize,
}

impl<'a> Cursor<'a> {
    fn take(&mut self, len: usize) -> Result<&'a [u8], DecodeError> {
        let end = self.pos.checked_add(len).filter(|&e| e <= self.buf.len());
        let Some(end) = end else {
            return Err(DecodeError::Malformed(format!(
                "message is {} bytes, truncated at byte {} (needs {len} more)",
                self.buf.len(),
                self.pos
            )));
        };
        let s = &self.buf[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], DecodeError> {
        let s = self.take(N)?;
        Ok(s.try_into().expect("take returned N bytes"))
    }
    fn u8(&mut self) -> Result<u8, DecodeError> {
        Ok(self.array::<1>()?[0])
    }
    fn u16(&mut self) -> Result<u16, DecodeError> {
        Ok(u16::from_le_bytes(self.array()?))
    }
    fn u32(&mut self) -> Result<u32, DecodeError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    fn u64(&mut self) -> Result<u64, DecodeError> {
        Ok(u64::from_le_bytes(self.array()?))
    }
    fn f32s<const N: usize>(&mut self) -> Result<[f32; N], DecodeError> {
        let mut out = [0.0; N];
        for v in &mut out {
            *v = f32::from_le_bytes(self.array()?);
        }
        Ok(out)
    }
}

/// Reads the frame index of a message without decoding the rest.
pub(crate) fn peek_index(buf: &[u8]) -> Option<u32> {
    let b = buf.get(8..12)?;
    Some(u32::from_le_bytes(b.try_into().ok()?))
}

/// Decodes one message into `frame` (reusing its position buffer). `max_particles`
/// bounds the allocation a hostile particle count can cause.
pub(crate) fn decode_into(
    buf: &[u8],
    max_particles: u32,
    frame: &mut Frame,
) -> Result<(), DecodeError> {
    let mut c = Cursor { buf, pos: 0 };
    if c.take(4)? != MAGIC {
        return Err(DecodeError::Magic);
    }
    let version = c.u16()?;
    if version > LAYOUT_VERSION || version == 0 {
        return Err(DecodeError::Version(version));
    }
    let _flags = c.u16()?;
    frame.index = c.u32()?;
    frame.t_ns = c.u64()?;
    let n = c.u32()?;
    if n > max_particles {
        return Err(DecodeError::Malformed(format!(
            "{n} particles exceed the limit of {max_particles}"
        )));
    }
    let n = n as usize;
    let planes = c.take(12 * n)?;
    frame.positions.clear();
    frame.positions.resize(n, [0.0; 3]);
    for axis in 0..3 {
        let plane = |b: usize| &planes[(axis * 4 + b) * n..(axis * 4 + b + 1) * n];
        let (b0, b1, b2, b3) = (plane(0), plane(1), plane(2), plane(3));
        for (p, x) in frame.positions.iter_mut().enumerate() {
            x[axis] = f32::from_bits(u32::from_le_bytes([b0[p], b1[p], b2[p], b3[p]]));
        }
    }
    for (side, ctl) in frame.controllers.iter_mut().enumerate() {
        let position = c.f32s::<3>()?;
        let orientation = c.f32s::<4>()?;
        let [trigger] = c.f32s::<1>()?;
        let trackpad_axis = c.f32s::<2>()?;
        let buttons = c.u8()?;
        if buttons > 0b111 {
            return Err(DecodeError::Malformed(format!(
                "controller {side}: unknown button bits {buttons:#04x}"
            )));
        }
        *ctl = Controller {
            position,
            orientation,
            trigger,
            grip: buttons & 1 != 0,
            trackpad: buttons & 2 != 0,
            trackpad_axis,
            tracked: buttons & 4 != 0,
        };
    }
    for (i, g) in frame.grasp_points.iter_mut().enumerate() {
        let position = c.f32s::<3>()?;
        let orientation = c.f32s::<4>()?;
        let code = c.u8()?;
        let holder = i8::try_from(code)
            .ok()
            .and_then(Holder::from_code)
            .ok_or_else(|| DecodeError::Malformed(format!("grasp point {i}: holder {code}")))?;
        *g = GraspPointState {
            position,
            orientation,
            holder,
        };
    }
    if c.pos != buf.len() {
        return Err(DecodeError::Malformed(format!(
            "{} trailing bytes after the frame",
            buf.len() - c.pos
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{LEFT, RIGHT};

    fn sample() -> Frame {
        let mut f = Frame::new(
            7,
            123_456_789,
            vec![[0.1, -0.0, 3.5e-7], [f32::MAX, 1.0, -2.0]],
        );
        f.controllers[LEFT].trigger = 0.25;
        f.controllers[LEFT].grip = true;
        f.controllers[RIGHT].tracked = true;
        f.controllers[RIGHT].trackpad = true;
        f.controllers[RIGHT].trackpad_axis = [-1.0, 0.5];
        f.grasp_points[3].holder = Holder::Right;
        f.grasp_points[5].orientation = [0.5, 0.5, 0.5, 0.5];
        f
    }

    #[test]
    fn encode_decode_is_bit_exact() {
        let f = sample();
        let mut buf = Vec::new();
        encode(&f, &mut buf);
        assert_eq!(buf.len(), encoded_len(2));
        let mut g = Frame::default();
        decode_into(&buf, 1 << 20, &mut g).expect("decode");
        assert_eq!(g, f);
        assert_eq!(g.positions[0][1].to_bits(), (-0.0f32).to_bits());
        assert_eq!(peek_index(&buf), Some(7));
    }

    #[test]
    fn every_truncation_is_an_error() {
        let mut buf = Vec::new();
        encode(&sample(), &mut buf);
        for len in 0..buf.len() {
            let mut g = Frame::default();
            assert!(
                decode_into(&buf[..len], 1 << 20, &mut g).is_err(),
                "len {len}"
            );
        }
    }

    #[test]
    fn newer_versions_and_bad_fields_are_rejected() {
        let mut buf = Vec::new();
        encode(&sample(), &mut buf);
        let mut g = Frame::default();
        let mut v2 = buf.clone();
        v2[4] = 2;
        assert_eq!(
            decode_into(&v2, 1 << 20, &mut g),
            Err(DecodeError::Version(2))
        );
        let mut magic = buf.clone();
        magic[0] = b'X';
        assert_eq!(
            decode_into(&magic, 1 << 20, &mut g),
            Err(DecodeError::Magic)
        );
        assert!(decode_into(&buf, 1, &mut g).is_err());
        let mut holder = buf.clone();
        let last = holder.len() - 1;
        holder[last] = 9;
        assert!(decode_into(&holder, 1 << 20, &mut g).is_err());
        let mut long = buf;
        long.push(0);
        assert!(decode_into(&long, 1 << 20, &mut g).is_err());
    }
}
