//! The lossless `/clothtool/frame` message: a versioned little-endian layout
//! (`docs/format-mcap.md`, "Lossless frame layout").
//!
//! ```text
//! offset  size      field
//! 0       4         magic "CTFR"
//! 4       2         layout version (u16, 1, 2 or 3)
//! 6       2         flags (u16): bit 0 = delta frame, bit 1 = second-order (version 2),
//!                   bit 2 = opaque children follow (version 3)
//! 8       4         frame index (u32)
//! 12      8         t_ns (u64)
//! 20      4         particle count n (u32)
//! 24      12 n      positions, f32, byte-shuffled planes (see below)
//! ..      2 x 41    controllers left, right: position 3 f32, orientation 4 f32 (x y z w),
//!                   trigger f32, trackpad axis 2 f32, buttons u8 (bit 0 grip,
//!                   bit 1 trackpad, bit 2 tracked)
//! ..      8 x 29    grasp points in header order: position 3 f32, orientation 4 f32,
//!                   holder u8 (0 none, 1 left, 2 right)
//! ..      4         with flag bit 2: count k of opaque children (u32), then k times:
//!                   source child index u32, byte length u32, the element as UTF-8 XML
//! ```
//!
//! Positions are stored as 12 planes of `n` bytes: for axis x, y, z and for byte
//! 0 (least significant) ..= 3 of the f32's bit pattern, one byte per particle. The
//! planes of similar values (exponents, an axis that does not move) are long runs of
//! equal bytes that zstd compresses well; no value is rounded, so decoding gives the
//! identical bits.
//!
//! Version 2 adds delta frames (flag bit 0): each position word is then
//! `zigzag(bits - predicted)` (wrapping `i32` difference of IEEE-754 bit patterns),
//! before the byte planes, where `predicted` is the previous frame's bits, or with flag
//! bit 1 the linear extrapolation `2 last - before` of the two previous frames (wrapping
//! `u32` arithmetic). Between frames of a simulation every coordinate moves, so the raw
//! low bytes look random; the residuals have mostly zero high bytes. The writer makes the
//! first frame of every chunk a full frame and the second a first-order delta, so each
//! chunk decodes on its own; version 1 files (never delta) still read.
//!
//! Version 3 adds the opaque children of a frame read from another layout
//! ([`crate::Opaque`], flag bit 2); a frame without any is a version 2 frame with the
//! version field 3, and version 1 and 2 files still read.

use crate::model::{Controller, Frame, GRASP_POINTS, GraspPointState, Holder};

/// First bytes of every lossless frame message.
pub(crate) const MAGIC: &[u8; 4] = b"CTFR";
/// The layout version this build writes and the newest it reads.
pub(crate) const LAYOUT_VERSION: u16 = 3;
/// Flag bit 0: the position words are residuals against a prediction from the
/// previous frame(s).
pub(crate) const FLAG_DELTA: u16 = 1;
/// Flag bit 1 (with bit 0): the prediction is `2 last - before`, else `last`.
pub(crate) const FLAG_SECOND_ORDER: u16 = 2;
/// Flag bit 2 (version 3): the frame's opaque children follow the grasp points.
pub(crate) const FLAG_EXTRA: u16 = 4;

/// The frames before the one being coded, on the same channel and in the same chunk.
#[derive(Clone, Copy, Default)]
pub(crate) struct History<'a> {
    /// Positions of the previous frame.
    pub last: Option<&'a [[f32; 3]]>,
    /// Positions of the frame before that.
    pub before: Option<&'a [[f32; 3]]>,
}

/// Flags and predictor frames the encoder uses for `n` particles.
type Predictor<'a> = (u16, Option<&'a [[f32; 3]]>, Option<&'a [[f32; 3]]>);

impl<'a> History<'a> {
    fn for_encoding(self, n: usize) -> Predictor<'a> {
        let fits = |p: &&[[f32; 3]]| p.len() == n;
        match (self.last.filter(fits), self.before.filter(fits)) {
            (Some(l), Some(b)) => (FLAG_DELTA | FLAG_SECOND_ORDER, Some(l), Some(b)),
            (Some(l), None) => (FLAG_DELTA, Some(l), None),
            _ => (0, None, None),
        }
    }
}

/// The predicted bit pattern of one coordinate.
#[inline]
fn predict(last: u32, before: Option<u32>) -> u32 {
    match before {
        Some(b) => last.wrapping_mul(2).wrapping_sub(b),
        None => last,
    }
}
const FIXED: usize = 24;
const CONTROLLER: usize = 41;
const GRASP: usize = 29;

/// Encoded size of a frame with `n` particles.
pub(crate) fn encoded_len(n: usize) -> usize {
    FIXED + 12 * n + 2 * CONTROLLER + GRASP_POINTS * GRASP
}

/// Zigzag map of a wrapping `i32` difference: small magnitudes of either sign become
/// small unsigned values (0, -1, 1, -2 .. -> 0, 1, 2, 3 ..).
fn zigzag(d: u32) -> u32 {
    (d << 1) ^ ((d as i32 >> 31) as u32)
}

fn unzigzag(z: u32) -> u32 {
    (z >> 1) ^ (z & 1).wrapping_neg()
}

/// Appends `frame` to `out` in layout version 3: a second-order delta frame when
/// `history` has two previous frames (same particle count), a first-order one with
/// one, else a full frame.
pub(crate) fn encode(frame: &Frame, history: History<'_>, out: &mut Vec<u8>) {
    let n = frame.positions.len();
    let (mut flags, last, before) = history.for_encoding(n);
    if !frame.extra.is_empty() {
        flags |= FLAG_EXTRA;
    }
    out.reserve(encoded_len(n));
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&LAYOUT_VERSION.to_le_bytes());
    out.extend_from_slice(&flags.to_le_bytes());
    out.extend_from_slice(&frame.index.to_le_bytes());
    out.extend_from_slice(&frame.t_ns.to_le_bytes());
    out.extend_from_slice(&(n as u32).to_le_bytes());
    let start = out.len();
    out.resize(start + 12 * n, 0);
    let planes = &mut out[start..];
    for (p, x) in frame.positions.iter().enumerate() {
        for (axis, v) in x.iter().enumerate() {
            let word = match last {
                Some(last) => {
                    let b = before.map(|b| b[p][axis].to_bits());
                    zigzag(
                        v.to_bits()
                            .wrapping_sub(predict(last[p][axis].to_bits(), b)),
                    )
                }
                None => v.to_bits(),
            };
            for (b, byte) in word.to_le_bytes().into_iter().enumerate() {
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
    if !frame.extra.is_empty() {
        out.extend_from_slice(&(frame.extra.len() as u32).to_le_bytes());
        for x in &frame.extra {
            out.extend_from_slice(&x.child.to_le_bytes());
            out.extend_from_slice(&(x.xml.len() as u32).to_le_bytes());
            out.extend_from_slice(x.xml.as_bytes());
        }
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

/// True if the message is a delta frame (needs the previous frame to decode).
#[cfg(test)]
fn is_delta(buf: &[u8]) -> bool {
    buf.get(6..8)
        .is_some_and(|b| u16::from_le_bytes([b[0], b[1]]) & FLAG_DELTA != 0)
}

/// Decodes one message into `frame` (reusing its position buffer). A delta frame
/// needs the previous frame(s) of its chunk in `history`. `max_particles` bounds the
/// allocation a hostile particle count can cause.
pub(crate) fn decode_into(
    buf: &[u8],
    max_particles: u32,
    history: History<'_>,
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
    let flags = c.u16()?;
    let known = match version {
        1 => 0,
        2 => FLAG_DELTA | FLAG_SECOND_ORDER,
        _ => FLAG_DELTA | FLAG_SECOND_ORDER | FLAG_EXTRA,
    };
    if flags & !known != 0 || flags & (FLAG_DELTA | FLAG_SECOND_ORDER) == FLAG_SECOND_ORDER {
        return Err(DecodeError::Malformed(format!(
            "unknown flags {flags:#06x} for layout version {version}"
        )));
    }
    frame.index = c.u32()?;
    frame.t_ns = c.u64()?;
    let n = c.u32()?;
    if n > max_particles {
        return Err(DecodeError::Malformed(format!(
            "{n} particles exceed the limit of {max_particles}"
        )));
    }
    let n = n as usize;
    let needs = match flags & (FLAG_DELTA | FLAG_SECOND_ORDER) {
        0 => 0,
        FLAG_DELTA => 1,
        _ => 2,
    };
    for (k, h) in [history.last, history.before]
        .iter()
        .take(needs)
        .enumerate()
    {
        match h {
            Some(h) if h.len() == n => {}
            Some(h) => {
                return Err(DecodeError::Malformed(format!(
                    "delta frame of {n} particles after a frame of {}",
                    h.len()
                )));
            }
            None => {
                return Err(DecodeError::Malformed(format!(
                    "delta frame needs {needs} previous frames in its chunk, it has {k}"
                )));
            }
        }
    }
    let delta = history.last.filter(|_| needs > 0);
    let before = history.before.filter(|_| needs > 1);
    let planes = c.take(12 * n)?;
    frame.positions.clear();
    frame.positions.resize(n, [0.0; 3]);
    for axis in 0..3 {
        let plane = |b: usize| &planes[(axis * 4 + b) * n..(axis * 4 + b + 1) * n];
        let (b0, b1, b2, b3) = (plane(0), plane(1), plane(2), plane(3));
        match delta {
            None => {
                for (p, x) in frame.positions.iter_mut().enumerate() {
                    x[axis] = f32::from_bits(u32::from_le_bytes([b0[p], b1[p], b2[p], b3[p]]));
                }
            }
            // One loop per predictor, so the hot loop has no branch.
            Some(last) => match before {
                None => {
                    for (p, x) in frame.positions.iter_mut().enumerate() {
                        let z = u32::from_le_bytes([b0[p], b1[p], b2[p], b3[p]]);
                        let predicted = predict(last[p][axis].to_bits(), None);
                        x[axis] = f32::from_bits(predicted.wrapping_add(unzigzag(z)));
                    }
                }
                Some(before) => {
                    for (p, x) in frame.positions.iter_mut().enumerate() {
                        let z = u32::from_le_bytes([b0[p], b1[p], b2[p], b3[p]]);
                        let b = Some(before[p][axis].to_bits());
                        let predicted = predict(last[p][axis].to_bits(), b);
                        x[axis] = f32::from_bits(predicted.wrapping_add(unzigzag(z)));
                    }
                }
            },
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
    frame.extra.clear();
    if flags & FLAG_EXTRA != 0 {
        let k = c.u32()?;
        for j in 0..k {
            let child = c.u32()?;
            let len = c.u32()? as usize;
            let bytes = c.take(len)?;
            let xml = std::str::from_utf8(bytes)
                .map_err(|_| DecodeError::Malformed(format!("opaque child {j}: not UTF-8")))?;
            frame.extra.push(crate::model::Opaque {
                child,
                xml: xml.to_owned(),
            });
        }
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
        encode(&f, History::default(), &mut buf);
        assert_eq!(buf.len(), encoded_len(2));
        let mut g = Frame::default();
        decode_into(&buf, 1 << 20, History::default(), &mut g).expect("decode");
        assert_eq!(g, f);
        assert_eq!(g.positions[0][1].to_bits(), (-0.0f32).to_bits());
        assert_eq!(peek_index(&buf), Some(7));
    }

    #[test]
    fn every_truncation_is_an_error() {
        let mut buf = Vec::new();
        encode(&sample(), History::default(), &mut buf);
        for len in 0..buf.len() {
            let mut g = Frame::default();
            assert!(
                decode_into(&buf[..len], 1 << 20, History::default(), &mut g).is_err(),
                "len {len}"
            );
        }
    }

    #[test]
    fn newer_versions_and_bad_fields_are_rejected() {
        let mut buf = Vec::new();
        encode(&sample(), History::default(), &mut buf);
        let mut g = Frame::default();
        let mut v2 = buf.clone();
        v2[4] = 4;
        assert_eq!(
            decode_into(&v2, 1 << 20, History::default(), &mut g),
            Err(DecodeError::Version(4))
        );
        let mut magic = buf.clone();
        magic[0] = b'X';
        assert_eq!(
            decode_into(&magic, 1 << 20, History::default(), &mut g),
            Err(DecodeError::Magic)
        );
        assert!(decode_into(&buf, 1, History::default(), &mut g).is_err());
        let mut holder = buf.clone();
        let last = holder.len() - 1;
        holder[last] = 9;
        assert!(decode_into(&holder, 1 << 20, History::default(), &mut g).is_err());
        let mut long = buf;
        long.push(0);
        assert!(decode_into(&long, 1 << 20, History::default(), &mut g).is_err());
    }

    fn hist<'a>(last: &'a [[f32; 3]], before: Option<&'a [[f32; 3]]>) -> History<'a> {
        History {
            last: Some(last),
            before,
        }
    }

    #[test]
    fn delta_frames_are_bit_exact_including_sign_changes_and_specials() {
        let a = sample();
        let mut b = a.clone();
        b.index = 8;
        b.positions = vec![
            [0.1000001, 0.0, -3.5e-7],
            [-f32::MAX, f32::MIN_POSITIVE, -2.0],
        ];
        let mut c = b.clone();
        c.index = 9;
        c.positions = vec![[f32::NAN, -0.0, 1e-40], [7.0, -f32::MAX, f32::INFINITY]];
        let mut full = Vec::new();
        encode(&b, History::default(), &mut full);
        let one = hist(&a.positions, None);
        let two = hist(&b.positions, Some(&a.positions));
        let mut delta = Vec::new();
        encode(&b, one, &mut delta);
        let mut second = Vec::new();
        encode(&c, two, &mut second);
        assert!(is_delta(&delta) && is_delta(&second) && !is_delta(&full));
        assert_eq!((delta[6], second[6]), (1, 3));
        assert_eq!(delta.len(), full.len());
        let mut g = Frame::default();
        decode_into(&delta, 1 << 20, one, &mut g).expect("delta decodes");
        assert_eq!(g, b);
        decode_into(&second, 1 << 20, two, &mut g).expect("second order decodes");
        for (x, y) in g
            .positions
            .iter()
            .flatten()
            .zip(c.positions.iter().flatten())
        {
            assert_eq!(x.to_bits(), y.to_bits());
        }
        // Without (or with the wrong) previous frames a delta frame is an error, not garbage.
        assert!(decode_into(&delta, 1 << 20, History::default(), &mut g).is_err());
        assert!(decode_into(&second, 1 << 20, one, &mut g).is_err());
        let short = hist(&a.positions[..1], None);
        assert!(decode_into(&delta, 1 << 20, short, &mut g).is_err());
    }

    #[test]
    fn small_moves_give_zero_high_bytes() {
        let a = sample();
        let mut b = a.clone();
        b.positions[0][0] = f32::from_bits(a.positions[0][0].to_bits() - 3);
        let mut delta = Vec::new();
        encode(&b, hist(&a.positions, None), &mut delta);
        let n = 2;
        // x of particle 0 moved by -3 ulp: zigzag 5 in byte 0, zeros above.
        assert_eq!(delta[FIXED], 5);
        for byte in 1..4 {
            assert_eq!(delta[FIXED + byte * n], 0);
        }
        // Moving on at the same speed: the second-order residual is zero.
        let mut c = b.clone();
        c.positions[0][0] = f32::from_bits(b.positions[0][0].to_bits() - 3);
        let mut second = Vec::new();
        encode(&c, hist(&b.positions, Some(&a.positions)), &mut second);
        assert!(second[FIXED..FIXED + 12 * n].iter().all(|&x| x == 0));
    }

    #[test]
    fn version_1_files_still_read_and_reject_delta_flags() {
        let f = sample();
        let mut v1 = Vec::new();
        encode(&f, History::default(), &mut v1);
        v1[4] = 1; // a full frame is byte-identical to layout version 1
        let mut g = Frame::default();
        decode_into(&v1, 1 << 20, History::default(), &mut g).expect("v1 reads");
        assert_eq!(g, f);
        v1[6] = 1; // version 1 had no delta frames
        assert!(decode_into(&v1, 1 << 20, hist(&f.positions, None), &mut g).is_err());
    }

    #[test]
    fn zigzag_round_trips() {
        for d in [0u32, 1, u32::MAX, 0x8000_0000, 0x7FFF_FFFF, 12345] {
            assert_eq!(unzigzag(zigzag(d)), d);
        }
        assert_eq!(zigzag(u32::MAX), 1);
        assert_eq!(zigzag(1), 2);
    }
}
