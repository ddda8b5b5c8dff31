//! Frames of clothtool format v1, element by element with full error reporting.

use std::io::BufRead;

use quick_xml::events::{BytesStart, Event};

use super::attrs::{Attrs, attr_u32, shown};
use super::{FrameError, FrameResult, XmlReader};
use crate::error::{DatasetError, Result};
use crate::model::{
    Controller, Frame, GRASP_POINTS, GraspPointState, Holder, Opaque, seconds_to_ns,
};

impl<R: BufRead> XmlReader<R> {
    /// Finds the next `<frame>` start tag (strict mode) or the end of the frame list.
    pub(super) fn read_frame_strict(&mut self, frame: &mut Frame) -> FrameResult<bool> {
        let mut buf = self.take_buf();
        let ordinal = Some(self.ordinal);
        loop {
            let (ev, pos) = self
                .next_event(&mut buf, ordinal)
                .map_err(FrameError::Fatal)?;
            match ev {
                Event::Start(e) if e.name().as_ref() == "frame" => {
                    let index = attr_u32(&e, "index");
                    drop(e);
                    self.put_buf(buf);
                    return self.read_frame_body(frame, index, pos);
                }
                Event::Start(e) => {
                    let name = e.name().as_ref().to_owned();
                    self.skip_element(2, ordinal, &name)
                        .map_err(FrameError::Fatal)?;
                }
                Event::Empty(e) if e.name().as_ref() == "frame" => {
                    let e = self.err_at(pos, ordinal, "empty <frame/>");
                    return Err(FrameError::Content(e));
                }
                Event::End(_) => {
                    // </frames>: the rest must close the root.
                    self.finish_document().map_err(FrameError::Fatal)?;
                    self.finished = true;
                    return Ok(false);
                }
                Event::Eof => {
                    let e = self.truncated(pos, ordinal, "frames");
                    return Err(self.fatal(e));
                }
                _ => {}
            }
        }
    }

    pub(super) fn finish_document(&mut self) -> Result<()> {
        let mut buf = self.take_buf();
        loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Eof => {
                    return Err(self.truncated(pos, None, "recording"));
                }
                Event::End(_) => break,
                Event::Start(e) => {
                    let name = e.name().as_ref().to_owned();
                    self.skip_element(1, None, &name)?;
                }
                _ => {}
            }
        }
        loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Eof => return Ok(()),
                Event::Text(t) if t.bytes().all(|b| b.is_ascii_whitespace()) => {}
                Event::Comment(_) | Event::PI(_) => {}
                _ => return Err(self.err_at(pos, None, "content after the root element")),
            }
        }
    }

    /// Parses the children of `<frame>` (strict v1 names), leaving the reader after
    /// `</frame>` even when the content is invalid.
    fn read_frame_body(
        &mut self,
        frame: &mut Frame,
        index: std::result::Result<Option<u32>, String>,
        start: (u32, u32),
    ) -> FrameResult<bool> {
        let mut buf = self.take_buf();
        let mut first: Option<DatasetError> = None;
        let index = match index {
            Ok(Some(i)) => i,
            Ok(None) => {
                first = Some(self.err_at(
                    start,
                    Some(self.ordinal),
                    "<frame> needs an index attribute",
                ));
                self.ordinal
            }
            Err(m) => {
                first = Some(self.err_at(start, Some(self.ordinal), m));
                self.ordinal
            }
        };
        let fr = Some(index);
        let note = |first: &mut Option<DatasetError>, e: DatasetError| {
            if first.is_none() {
                *first = Some(e);
            }
        };
        frame.index = index;
        frame.positions.clear();
        frame.extra.clear();
        let mut t_ns: Option<u64> = None;
        let mut seen_ctrl = [false; 2];
        let mut seen_gp = [false; GRASP_POINTS];
        let mut seen_cloth = false;
        loop {
            let (ev, pos) = self.next_event(&mut buf, fr).map_err(|e| self.fatal(e))?;
            let (e, empty) = match ev {
                Event::Start(e) => (e, false),
                Event::Empty(e) => (e, true),
                Event::End(_) => break,
                Event::Eof => {
                    let e = self.truncated(pos, fr, "frame");
                    return Err(self.fatal(e));
                }
                _ => continue,
            };
            let at = |this: &Self, m: String| this.err_at(pos, fr, m);
            match e.name().as_ref() {
                "time" => match Attrs::of(&e).and_then(|a| parse_time(&a)) {
                    Ok(t) => t_ns = Some(t),
                    Err(m) => note(&mut first, at(self, m)),
                },
                "controller" => match Attrs::of(&e) {
                    Err(m) => note(&mut first, at(self, m)),
                    Ok(a) => {
                        let side = match a.get("side") {
                            Some("left") => Some(0),
                            Some("right") => Some(1),
                            _ => None,
                        };
                        match side {
                            Some(s) => {
                                if seen_ctrl[s] {
                                    note(&mut first, at(self, "duplicate controller".into()));
                                }
                                seen_ctrl[s] = true;
                                match parse_controller(&a) {
                                    Ok(c) => frame.controllers[s] = c,
                                    Err(m) => note(&mut first, at(self, m)),
                                }
                            }
                            None => note(
                                &mut first,
                                at(
                                    self,
                                    "<controller> needs side=\"left\" or side=\"right\"".into(),
                                ),
                            ),
                        }
                    }
                },
                "grasp_point" => match Attrs::of(&e) {
                    Err(m) => note(&mut first, at(self, m)),
                    Ok(a) => match a.u32("id") {
                        Ok(Some(id)) if (id as usize) < GRASP_POINTS => {
                            let id = id as usize;
                            if seen_gp[id] {
                                note(&mut first, at(self, format!("duplicate grasp point {id}")));
                            }
                            seen_gp[id] = true;
                            match parse_grasp_point(&a) {
                                Ok(g) => frame.grasp_points[id] = g,
                                Err(m) => note(&mut first, at(self, m)),
                            }
                        }
                        _ => note(
                            &mut first,
                            at(self, "<grasp_point> needs an id in 0..8".into()),
                        ),
                    },
                },
                "extra" => {
                    let child = Attrs::of(&e).and_then(|a| a.u32("child"));
                    let node = if empty {
                        None
                    } else {
                        let e = e.into_owned();
                        let r = self.read_node(&e, pos, 3, fr);
                        Some(r.map_err(|e| self.fatal(e))?)
                    };
                    let kept = node.as_ref().map_or(&[][..], |n| &n.children[..]);
                    match (child, kept) {
                        (Ok(Some(child)), [one]) => frame.extra.push(Opaque {
                            child,
                            xml: one.to_xml(),
                        }),
                        (Err(m), _) => note(&mut first, at(self, m)),
                        (Ok(None), _) => {
                            note(&mut first, at(self, "<extra> needs a child index".into()));
                        }
                        (Ok(Some(_)), k) => note(
                            &mut first,
                            at(
                                self,
                                format!("<extra> holds one element, found {}", k.len()),
                            ),
                        ),
                    }
                    continue;
                }
                "cloth" if !empty => {
                    seen_cloth = true;
                    if let Err(e) = self.read_cloth(frame, fr)? {
                        note(&mut first, e);
                    }
                    continue;
                }
                _ => {}
            }
            if !empty {
                let name = e.name().as_ref().to_owned();
                self.skip_element(3, fr, &name).map_err(|e| self.fatal(e))?;
            }
        }
        // Completeness and sequence checks, at the frame's start tag.
        let missing: Vec<String> = [
            (t_ns.is_none() && first.is_none(), "<time>".to_owned()),
            (!seen_ctrl[0], "<controller side=\"left\">".into()),
            (!seen_ctrl[1], "<controller side=\"right\">".into()),
            (!seen_cloth, "<cloth>".into()),
        ]
        .into_iter()
        .filter(|(m, _)| *m)
        .map(|(_, s)| s)
        .chain(
            seen_gp
                .iter()
                .enumerate()
                .filter(|(_, s)| !**s)
                .map(|(i, _)| format!("<grasp_point id=\"{i}\">")),
        )
        .collect();
        if !missing.is_empty() {
            note(
                &mut first,
                self.err_at(start, fr, format!("missing {}", missing.join(", "))),
            );
        }
        self.put_buf(buf);
        let t = t_ns.unwrap_or(0);
        frame.t_ns = t;
        if let Some(e) = self.check_sequence(index, t, frame.positions.len(), start, seen_cloth) {
            note(&mut first, e);
        }
        match first {
            Some(e) => Err(FrameError::Content(e)),
            None => Ok(true),
        }
    }

    /// Reads `<cloth><mesh><vertices><v><p x y z/></v>...` up to `</cloth>`.
    /// Outer `Err` is fatal; inner `Err` is a content error of this frame.
    fn read_cloth(
        &mut self,
        frame: &mut Frame,
        fr: Option<u32>,
    ) -> FrameResult<std::result::Result<(), DatasetError>> {
        let mut buf = self.take_buf();
        let mut first: Option<DatasetError> = None;
        // depth relative to <cloth>: 1 = mesh, 2 = vertices, 3 = v, 4 = p
        let mut path: Vec<bool> = Vec::with_capacity(8); // true = on the vertex path
        let mut vertex_has_pos = false;
        let max = self.opts.max_particles as usize;
        let mut after_tag = true;
        loop {
            // quick-xml leaves the `<` that ends a text event for its next call, so
            // the fast path may only take over right after a tag.
            if after_tag && path.len() == 2 && path.iter().all(|&b| b) {
                self.fast_vertices(frame, max);
            }
            let (ev, pos) = self.next_event(&mut buf, fr).map_err(|e| self.fatal(e))?;
            after_tag = matches!(ev, Event::Start(_) | Event::End(_) | Event::Empty(_));
            match ev {
                Event::Start(e) => {
                    let depth = path.len() + 1;
                    if depth as u32 + 4 > self.opts.max_depth {
                        let e = DatasetError::Limit {
                            loc: self.loc(pos, fr),
                            what: "element nesting depth",
                            limit: u64::from(self.opts.max_depth),
                        };
                        return Err(self.fatal(e));
                    }
                    let on = path.iter().all(|&b| b)
                        && match (depth, e.name().as_ref()) {
                            (1, "mesh") | (2, "vertices") | (3, "v") => true,
                            (4, "p") => !vertex_has_pos,
                            _ => false,
                        };
                    if on && depth == 3 {
                        vertex_has_pos = false;
                    }
                    if on && depth == 4 {
                        vertex_has_pos = true;
                        self.push_vertex(&e, frame, pos, fr, max, &mut first)?;
                    }
                    path.push(on);
                }
                Event::Empty(e) => {
                    let depth = path.len() + 1;
                    let on = path.iter().all(|&b| b);
                    if on && depth == 4 && e.name().as_ref() == "p" && !vertex_has_pos {
                        vertex_has_pos = true;
                        self.push_vertex(&e, frame, pos, fr, max, &mut first)?;
                    } else if on && depth == 3 && e.name().as_ref() == "v" && first.is_none() {
                        first = Some(self.err_at(
                            pos,
                            fr,
                            format!("vertex {} has no <p> position", frame.positions.len()),
                        ));
                    }
                }
                Event::End(_) => match path.pop() {
                    None => break,
                    Some(on) => {
                        if on && path.len() == 2 && !vertex_has_pos && first.is_none() {
                            first = Some(self.err_at(
                                pos,
                                fr,
                                format!("vertex {} has no <p> position", frame.positions.len()),
                            ));
                        }
                    }
                },
                Event::Eof => {
                    let e = self.truncated(pos, fr, "cloth");
                    return Err(self.fatal(e));
                }
                _ => {}
            }
        }
        self.put_buf(buf);
        Ok(match first {
            Some(e) => Err(e),
            None => Ok(()),
        })
    }

    fn push_vertex(
        &mut self,
        e: &BytesStart<'_>,
        frame: &mut Frame,
        pos: (u32, u32),
        fr: Option<u32>,
        max: usize,
        first: &mut Option<DatasetError>,
    ) -> FrameResult<()> {
        if frame.positions.len() >= max {
            let e = DatasetError::Limit {
                loc: self.loc(pos, fr),
                what: "particle count",
                limit: max as u64,
            };
            return Err(self.fatal(e));
        }
        match parse_xyz(e, "x", "y", "z") {
            Ok(Some(p)) => frame.positions.push(p),
            Ok(None) => {
                if first.is_none() {
                    *first = Some(self.err_at(
                        pos,
                        fr,
                        format!("vertex {} needs x, y and z", frame.positions.len()),
                    ));
                }
                frame.positions.push([0.0; 3]);
            }
            Err(m) => {
                if first.is_none() {
                    *first = Some(self.err_at(
                        pos,
                        fr,
                        format!("vertex {}: {m}", frame.positions.len()),
                    ));
                }
                frame.positions.push([0.0; 3]);
            }
        }
        Ok(())
    }
}

/// Reads the three attributes named `kx`, `ky`, `kz`. `Ok(None)` if any is missing.
fn parse_xyz(
    e: &BytesStart<'_>,
    kx: &str,
    ky: &str,
    kz: &str,
) -> std::result::Result<Option<[f32; 3]>, String> {
    Attrs::of(e)?.xyz([kx, ky, kz])
}

fn parse_controller(a: &Attrs<'_>) -> std::result::Result<Controller, String> {
    let position = a
        .xyz(["x", "y", "z"])?
        .ok_or("controller needs x, y and z")?;
    let orientation = a.quat()?;
    let trigger = a
        .f32("trigger")?
        .ok_or("controller needs a trigger attribute")?;
    crate::check::check_trigger(trigger)?;
    Ok(Controller {
        position,
        orientation,
        trigger,
        grip: a.bool("grip")?,
        trackpad: a.bool("trackpad")?,
        trackpad_axis: [a.f32("tx")?.unwrap_or(0.0), a.f32("ty")?.unwrap_or(0.0)],
        tracked: a.bool("tracked")?,
    })
}

fn parse_grasp_point(a: &Attrs<'_>) -> std::result::Result<GraspPointState, String> {
    let position = a
        .xyz(["x", "y", "z"])?
        .ok_or("grasp point needs x, y and z")?;
    let orientation = a.quat()?;
    let holder = match a.get("held") {
        Some(v) => Holder::parse(v)
            .ok_or_else(|| format!("held={} is not none, left or right", shown(v)))?,
        None => return Err("grasp point needs a held attribute".into()),
    };
    Ok(GraspPointState {
        position,
        orientation,
        holder,
    })
}

fn parse_time(a: &Attrs<'_>) -> std::result::Result<u64, String> {
    // `s` is checked even beside `ns`: a file with s="NaN" must not validate.
    let seconds = match a.get("s") {
        Some(v) => {
            let x: f64 = v
                .trim()
                .parse()
                .map_err(|_| format!("time s={} is not a number", shown(v)))?;
            if !(x.is_finite() && (0.0..1.8e10).contains(&x)) {
                return Err(format!("time s={} is out of range", shown(v)));
            }
            Some(x)
        }
        None => None,
    };
    if let Some(v) = a.get("ns") {
        return v
            .trim()
            .parse::<u64>()
            .map_err(|_| format!("time ns={} is not a non-negative integer", shown(v)));
    }
    match seconds {
        Some(x) => Ok(seconds_to_ns(x)),
        None => Err("<time> needs an ns or s attribute".into()),
    }
}
