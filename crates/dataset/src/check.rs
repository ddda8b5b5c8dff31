//! The one set of header and frame checks that every reader and writer applies, XML
//! and MCAP alike: what one format accepts, the other accepts too, so `convert` can
//! never write a file that `validate` rejects.
//!
//! The XML reader checks values while it parses ([`check_trigger`]); the MCAP readers
//! decode a whole frame first and run [`check_frame`] on it; both writers run
//! [`check_header`] and [`check_frame`] before anything is written.

use std::sync::Arc;

use crate::error::{DatasetError, Result};
use crate::model::{Frame, GRASP_POINTS, Header, SCHEMA_VERSION};

/// The analog trigger range, inclusive.
pub(crate) const TRIGGER_RANGE: std::ops::RangeInclusive<f32> = 0.0..=1.0;

/// Checks one trigger value (`0..=1`; NaN is outside).
pub(crate) fn check_trigger(trigger: f32) -> std::result::Result<(), String> {
    if TRIGGER_RANGE.contains(&trigger) {
        Ok(())
    } else {
        Err(format!("trigger {trigger} is outside 0..1"))
    }
}

/// Checks a frame against the header and the previous frame: index in sequence, time
/// increasing, particle count, finite values, trigger range.
///
/// # Errors
/// [`DatasetError::InvalidFrame`] naming the frame; readers turn it into their own
/// located error.
pub(crate) fn check_frame(
    file: &Arc<str>,
    header: &Header,
    frame: &Frame,
    expected_index: u32,
    prev_t_ns: Option<u64>,
) -> Result<()> {
    let bad = |msg: String| DatasetError::InvalidFrame {
        file: file.clone(),
        frame: frame.index,
        msg,
    };
    if frame.index != expected_index {
        return Err(bad(format!(
            "frame index {} out of sequence (expected {expected_index})",
            frame.index
        )));
    }
    if let Some(prev) = prev_t_ns
        && frame.t_ns <= prev
    {
        return Err(bad(format!(
            "time does not increase ({prev} ns -> {} ns)",
            frame.t_ns
        )));
    }
    if frame.positions.len() != header.cloth.particle_count as usize {
        return Err(bad(format!(
            "{} particles, header says {}",
            frame.positions.len(),
            header.cloth.particle_count
        )));
    }
    if let Some(p) = frame
        .positions
        .iter()
        .position(|x| !x.iter().all(|v| v.is_finite()))
    {
        return Err(bad(format!("particle {p} has a non-finite position")));
    }
    for (side, c) in frame.controllers.iter().enumerate() {
        let finite = c
            .position
            .iter()
            .chain(&c.orientation)
            .chain(&c.trackpad_axis)
            .all(|v| v.is_finite())
            && c.trigger.is_finite();
        if !finite {
            return Err(bad(format!("controller {side} has a non-finite value")));
        }
        check_trigger(c.trigger).map_err(|msg| bad(format!("controller {side}: {msg}")))?;
        if c.orientation.iter().all(|&v| v == 0.0) {
            return Err(bad(format!("controller {side} has a zero quaternion")));
        }
    }
    for (i, g) in frame.grasp_points.iter().enumerate() {
        if !g
            .position
            .iter()
            .chain(&g.orientation)
            .all(|v| v.is_finite())
        {
            return Err(bad(format!("grasp point {i} has a non-finite pose")));
        }
        if g.orientation.iter().all(|&v| v == 0.0) {
            return Err(bad(format!("grasp point {i} has a zero quaternion")));
        }
    }
    check_extra(frame).map_err(bad)
}

/// Most bytes of opaque XML ([`crate::Opaque`]) one frame may carry, all children together.
pub const MAX_EXTRA_BYTES: usize = 1 << 16;

/// Opaque children: in increasing source order, each one well-formed element, at most
/// [`MAX_EXTRA_BYTES`] together.
pub(crate) fn check_extra(frame: &Frame) -> std::result::Result<(), String> {
    let total: usize = frame.extra.iter().map(|x| x.xml.len()).sum();
    if total > MAX_EXTRA_BYTES {
        return Err(format!(
            "{total} bytes of opaque children exceed the limit of {MAX_EXTRA_BYTES}"
        ));
    }
    for (k, x) in frame.extra.iter().enumerate() {
        if k > 0 && x.child <= frame.extra[k - 1].child {
            return Err(format!(
                "opaque child {} follows child {} (they must increase)",
                x.child,
                frame.extra[k - 1].child
            ));
        }
        crate::xml::check_fragment(&x.xml, 64)
            .map_err(|m| format!("opaque child {}: {m}", x.child))?;
    }
    Ok(())
}

/// Checks a header before anything is written, and after any reader built it.
///
/// # Errors
/// [`DatasetError::InvalidHeader`] saying what is inconsistent.
pub(crate) fn check_header(file: &Arc<str>, header: &Header) -> Result<()> {
    let bad = |msg: String| DatasetError::InvalidHeader {
        file: file.clone(),
        msg,
    };
    let n = header.cloth.particle_count;
    if header.schema_version != SCHEMA_VERSION {
        return Err(bad(format!(
            "schema version {} (this writer writes {SCHEMA_VERSION})",
            header.schema_version
        )));
    }
    if n == 0 {
        return Err(bad("cloth has no particles".into()));
    }
    if header.cloth.rows * header.cloth.cols != 0 && header.cloth.rows * header.cloth.cols != n {
        return Err(bad(format!(
            "grid {} x {} does not match {n} particles",
            header.cloth.rows, header.cloth.cols
        )));
    }
    if let Some(t) = header
        .cloth
        .triangles
        .iter()
        .position(|t| t.iter().any(|&p| p >= n))
    {
        return Err(bad(format!("triangle {t} references a particle >= {n}")));
    }
    if !header.grasp_points.is_empty() && header.grasp_points.len() != GRASP_POINTS {
        return Err(bad(format!(
            "{} grasp points (expected {GRASP_POINTS})",
            header.grasp_points.len()
        )));
    }
    for g in &header.grasp_points {
        if g.particles.is_empty() || g.particles.iter().any(|&p| p >= n) {
            return Err(bad(format!(
                "grasp point {} maps to no valid particle",
                g.name
            )));
        }
    }
    if !(header.sample_rate_hz.is_finite() && header.sample_rate_hz > 0.0) {
        return Err(bad(format!("sample rate {} Hz", header.sample_rate_hz)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{ClothInfo, LEFT, RIGHT};

    fn frame(header: &Header) -> Frame {
        let n = header.cloth.particle_count;
        Frame::new(
            0,
            0,
            (0..n).map(|p| header.cloth.grid_rest_position(p)).collect(),
        )
    }

    #[test]
    fn trigger_outside_0_1_is_rejected_for_either_hand() {
        let header = Header::for_grid(ClothInfo::grid("t", 2, 2, 0.1, 0.1));
        let file: Arc<str> = "f".into();
        let ok = frame(&header);
        check_frame(&file, &header, &ok, 0, None).expect("valid frame");
        for side in [LEFT, RIGHT] {
            for t in [5.0, -0.01, f32::NAN] {
                let mut f = ok.clone();
                f.controllers[side].trigger = t;
                let e = check_frame(&file, &header, &f, 0, None).expect_err("bad trigger");
                assert_eq!(e.frame(), Some(0));
                assert!(e.to_string().contains(&format!("controller {side}")), "{e}");
            }
            let mut edge = ok.clone();
            edge.controllers[side].trigger = 1.0;
            check_frame(&file, &header, &edge, 0, None).expect("1.0 is in range");
        }
    }
}
