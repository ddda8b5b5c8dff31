//! The public positional layout: frames at `root[2]`, vertices at `frame[11][0][0]`.

use std::io::BufRead;

use quick_xml::events::Event;

use super::XmlReader;
use super::attrs::shown;
use super::decimal::parse_f32;
use crate::error::{DatasetError, Location, Result};
use crate::model::{
    ClothInfo, Controller, Frame, Header, Holder, Opaque, UpAxis, grid_grasp_points, seconds_to_ns,
};
use crate::xml::dom::Node;
use crate::xml::layout::Step;

/// The children of `frame` for which `mapped` is false, as opaque XML.
pub(super) fn unmapped_children(frame: &Node, mapped: impl Fn(usize) -> bool) -> Vec<Opaque> {
    frame
        .children
        .iter()
        .enumerate()
        .filter(|(i, _)| !mapped(*i))
        .map(|(i, c)| Opaque {
            child: u32::try_from(i).unwrap_or(u32::MAX),
            xml: c.to_xml(),
        })
        .collect()
}

/// Whether frame child `i` is the target of one of `steps` (a name step names the first
/// child of that name, as the profile reader follows it).
pub(super) fn is_mapped(frame: &Node, steps: &[&Step], i: usize) -> bool {
    steps.iter().any(|s| match s {
        Step::Index(k) => *k == i,
        Step::Name(n) => frame.children.iter().position(|c| &c.name == n) == Some(i),
    })
}

impl<R: BufRead> XmlReader<R> {
    /// Positional mode: reads the next child of the frame list as a tree and
    /// interprets it by position. With `derive_header`, also builds the header.
    pub(super) fn read_frame_positional(&mut self, derive_header: bool) -> Result<Option<Frame>> {
        // The first frame is read as a tree: the header and the guess need all of it.
        if !derive_header && let Some(r) = self.read_frame_fast() {
            return r;
        }
        let mut buf = self.take_buf();
        let ordinal = Some(self.ordinal);
        let node = loop {
            let (ev, pos) = match self.next_event(&mut buf, ordinal) {
                Ok(x) => x,
                Err(e) => {
                    self.finished = true;
                    return Err(e);
                }
            };
            match ev {
                Event::Start(e) => {
                    let e = e.into_owned();
                    match self.read_node(&e, pos, 2, ordinal) {
                        Ok(n) => break n,
                        Err(err) => {
                            self.finished = true;
                            return Err(err);
                        }
                    }
                }
                Event::Empty(_) => {
                    return Err(self.err_at(pos, ordinal, "empty frame element"));
                }
                Event::End(_) => {
                    if let Err(e) = self.finish_document() {
                        self.finished = true;
                        return Err(e);
                    }
                    self.finished = true;
                    return Ok(None);
                }
                Event::Eof => {
                    self.finished = true;
                    return Err(self.truncated(pos, ordinal, "frame list"));
                }
                _ => {}
            }
        };
        if derive_header && self.opts.layout.is_none() {
            self.adopt_guessed_layout(&node);
        }
        let frame = self.interpret_positional(&node, None)?;
        if derive_header {
            self.header = self.derive_header(&frame);
        }
        let start = (node.line, node.col);
        match self.check_sequence(frame.index, frame.t_ns, frame.positions.len(), start, true) {
            Some(e) => Err(e),
            None => Ok(Some(frame)),
        }
    }

    fn derive_header(&mut self, first: &Frame) -> Header {
        let n = first.positions.len() as u32;
        let side = (f64::from(n)).sqrt().round() as u32;
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in &first.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(f64::from(p[k]));
                hi[k] = hi[k].max(f64::from(p[k]));
            }
        }
        let spread: Vec<f64> = (0..3).map(|k| hi[k] - lo[k]).collect();
        // The up axis is the axis of least spread in the first (flat) frame.
        let fixed_up = self.opts.layout.as_ref().and_then(|l| l.up_axis());
        let up = if let Some(up) = fixed_up {
            up
        } else if spread[1] < spread[2] && spread[1] < spread[0] {
            UpAxis::Y
        } else {
            UpAxis::Z
        };
        let (w, h) = match up {
            UpAxis::Z => (spread[0], spread[1]),
            UpAxis::Y => (spread[0], spread[2]),
        };
        self.notes.insert(format!(
            "header derived from the first frame: {n} particles, up axis {} ({})",
            up.as_str(),
            if fixed_up.is_some() {
                "from the layout"
            } else {
                "least spread"
            }
        ));
        let mut header = if side >= 2 && side * side == n {
            self.notes.insert(format!(
                "assumed a {side} x {side} row-major grid with the standard grasp points"
            ));
            let mut h = Header::for_grid(ClothInfo::grid("unknown", side, side, w, h));
            h.grasp_points = grid_grasp_points(side, side);
            h
        } else {
            self.notes.insert(format!(
                "{n} particles is not a square grid: no topology and no grasp points"
            ));
            let mut info = ClothInfo::grid("unknown", 2, 2, w, h);
            info.rows = 0;
            info.cols = 0;
            info.particle_count = n;
            info.triangles.clear();
            let mut h = Header::for_grid(info);
            h.grasp_points.clear();
            h
        };
        if let Some(l) = &self.opts.layout {
            self.notes.insert(format!(
                "layout {} ({}): reads {}",
                l.name,
                l.source,
                l.mapped_fields().join(", ")
            ));
        }
        header.up_axis = up;
        header.writer = "unknown (positional read)".into();
        header.sample_rate_hz = self.rate_hz();
        header
    }

    /// Automatic mode: the `layout guess` rules on the first frame. The guess is used
    /// when it finds per-point lists (grasped flags or poses), which the per-child
    /// recognition below cannot read; otherwise that recognition stays.
    fn adopt_guessed_layout(&mut self, first: &Node) {
        let Ok(g) = crate::xml::guess::guess_from_frames(std::slice::from_ref(first), &self.file)
        else {
            return;
        };
        if g.layout.grasped.is_none() && g.layout.grasp_points.is_none() {
            return;
        }
        for r in &g.reasons {
            self.notes.insert(format!("guessed layout: {r}"));
        }
        self.opts.layout = Some(std::sync::Arc::new(g.layout));
    }

    /// Frame rate assumed when frames carry no time: the layout's, else the option's.
    pub(super) fn rate_hz(&self) -> f64 {
        self.opts
            .layout
            .as_ref()
            .and_then(|l| l.document.rate_hz)
            .unwrap_or(self.opts.fallback_rate_hz)
    }

    /// Interprets a frame tree; `pre` holds the vertices when the fast path read them
    /// (the tree's vertex list is then empty).
    pub(super) fn interpret_positional(
        &mut self,
        node: &Node,
        pre: Option<Vec<[f32; 3]>>,
    ) -> Result<Frame> {
        if let Some(layout) = self.opts.layout.clone() {
            return self.interpret_layout(node, &layout, pre);
        }
        let fr = Some(self.ordinal);
        let at = |n: &Node, m: String| DatasetError::Xml {
            loc: Location {
                file: self.file.clone(),
                line: n.line,
                col: n.col,
                frame: fr,
            },
            msg: m,
        };
        let kids = &node.children;
        if kids.len() < 12 {
            return Err(at(
                node,
                format!(
                    "frame <{}> has {} child elements; the positional layout needs the cloth at child 11",
                    node.name,
                    kids.len()
                ),
            ));
        }
        let verts = kids[11]
            .children
            .first()
            .and_then(|m| m.children.first())
            .ok_or_else(|| at(&kids[11], "frame child 11 has no [0][0] vertex list".into()))?;
        if verts.children.len() > self.opts.max_particles as usize {
            return Err(DatasetError::Limit {
                loc: self.loc((verts.line, verts.col), fr),
                what: "particle count",
                limit: u64::from(self.opts.max_particles),
            });
        }
        let read = pre.is_some();
        let mut positions = pre.unwrap_or_else(|| Vec::with_capacity(verts.children.len()));
        for (i, v) in verts.children.iter().enumerate().filter(|_| !read) {
            let p = v
                .children
                .first()
                .ok_or_else(|| at(v, format!("vertex {i} has no child carrying x, y, z")))?;
            let mut xyz = [0f32; 3];
            for (k, key) in ["x", "y", "z"].iter().enumerate() {
                let s = p
                    .attr(key)
                    .ok_or_else(|| at(p, format!("vertex {i} has no {key} attribute")))?;
                xyz[k] = parse_f32(s).map_err(|m| at(p, format!("vertex {i}: {key}: {m}")))?;
            }
            positions.push(xyz);
        }
        let index = match node.attr("index").map(str::parse::<u32>) {
            Some(Ok(i)) => i,
            Some(Err(_)) => return Err(at(node, "frame index is not an integer".into())),
            None => self.ordinal,
        };
        let mut frame = Frame::new(index, 0, positions);
        // Child 0: time.
        let tnode = &kids[0];
        frame.t_ns = match positional_time(tnode) {
            Some(Ok(t)) => t,
            Some(Err(m)) => return Err(at(tnode, m)),
            None => {
                self.notes.insert(format!(
                    "frame child 0 <{}>: no time recognised; using index / {} Hz",
                    tnode.name, self.opts.fallback_rate_hz
                ));
                seconds_to_ns(f64::from(index) / self.opts.fallback_rate_hz)
            }
        };
        // Children 1, 2: controllers.
        let mut have_ctrl = [false; 2];
        for (slot, n) in kids[1..3].iter().enumerate() {
            match positional_pose(n) {
                Some((pos, rot)) => {
                    let c = &mut frame.controllers[slot];
                    c.position = pos;
                    if let Some(q) = rot {
                        c.orientation = q;
                    } else {
                        self.notes.insert(format!(
                            "frame child {} <{}>: no controller orientation recognised",
                            slot + 1,
                            n.name
                        ));
                    }
                    c.tracked = true;
                    have_ctrl[slot] = true;
                    match positional_scalar(n, &["trigger"]) {
                        Some(t) => c.trigger = t,
                        None => {
                            self.notes.insert(format!(
                                "frame child {} <{}>: no trigger value recognised",
                                slot + 1,
                                n.name
                            ));
                        }
                    }
                }
                None => {
                    self.notes.insert(format!(
                        "frame child {} <{}>: no controller pose recognised",
                        slot + 1,
                        n.name
                    ));
                }
            }
        }
        // Children 3..=10: grasp points.
        for (g, n) in kids[3..11].iter().enumerate() {
            let gp = &mut frame.grasp_points[g];
            match positional_pose(n) {
                Some((pos, rot)) => {
                    gp.position = pos;
                    if let Some(q) = rot {
                        gp.orientation = q;
                    }
                }
                None => {
                    self.notes.insert(format!(
                        "frame child {} <{}>: no grasp-point pose recognised",
                        g + 3,
                        n.name
                    ));
                }
            }
            match positional_holder(n) {
                Some(PositionalHeld::Holder(h)) => gp.holder = h,
                Some(PositionalHeld::Yes) => {
                    // A plain "grasped" flag: attribute it to the nearer controller.
                    let d = |c: &Controller| {
                        (0..3)
                            .map(|k| (c.position[k] - gp.position[k]).powi(2))
                            .sum::<f32>()
                    };
                    gp.holder = if have_ctrl[0] && have_ctrl[1] {
                        if d(&frame.controllers[0]) <= d(&frame.controllers[1]) {
                            Holder::Left
                        } else {
                            Holder::Right
                        }
                    } else {
                        Holder::Left
                    };
                    self.notes.insert(
                        "grasped flags carry no controller: attributed to the nearer controller"
                            .into(),
                    );
                }
                Some(PositionalHeld::No) => gp.holder = Holder::None,
                None => {
                    self.notes.insert(format!(
                        "frame child {} <{}>: no grasped flag recognised",
                        g + 3,
                        n.name
                    ));
                }
            }
        }
        if self.opts.keep_unmapped {
            // Children 0..=11 are what the positional layout reads.
            frame.extra = unmapped_children(node, |i| i <= 11);
        }
        Ok(frame)
    }
}

fn positional_time(n: &Node) -> Option<std::result::Result<u64, String>> {
    if let Some(ns) = n.attr("ns") {
        return Some(
            ns.trim()
                .parse::<u64>()
                .map_err(|_| format!("time ns={} is not an integer", shown(ns))),
        );
    }
    let text = n.text.trim();
    let candidate = n
        .attr_any(&["s", "t", "time", "seconds", "timestamp", "value"])
        .map(|(_, v)| v)
        .or((!text.is_empty()).then_some(text))
        .or_else(|| (n.attrs.len() == 1).then(|| n.attrs[0].1.as_str()))?;
    let x: f64 = candidate.trim().parse().ok()?;
    if !(x.is_finite() && (0.0..1.8e10).contains(&x)) {
        return Some(Err(format!("time {candidate:?} is out of range")));
    }
    Some(Ok(seconds_to_ns(x)))
}

fn xyz_of(n: &Node) -> Option<[f32; 3]> {
    let mut out = [0f32; 3];
    for (k, key) in ["x", "y", "z"].iter().enumerate() {
        out[k] = parse_f32(n.attr_any(&[key])?.1).ok()?;
    }
    Some(out)
}

fn quat_of(n: &Node) -> Option<[f32; 4]> {
    let mut q = [0f32; 4];
    for (k, key) in ["qx", "qy", "qz", "qw"].iter().enumerate() {
        q[k] = parse_f32(n.attr_any(&[key])?.1).ok()?;
    }
    Some(q)
}

fn quat_child(n: &Node) -> Option<[f32; 4]> {
    let c = n.child_like(&["rot", "orient", "quat"])?;
    let mut q = [0f32; 4];
    for (k, key) in ["x", "y", "z", "w"].iter().enumerate() {
        q[k] = parse_f32(c.attr_any(&[key])?.1).ok()?;
    }
    Some(q)
}

/// A position (attributes x, y, z on the element or a `position`-like child) and an
/// orientation (qx..qw attributes or a `rotation`-like child with x, y, z, w).
fn positional_pose(n: &Node) -> Option<([f32; 3], Option<[f32; 4]>)> {
    let pos = xyz_of(n).or_else(|| n.child_like(&["pos"]).and_then(xyz_of))?;
    let rot = quat_of(n).or_else(|| quat_child(n));
    Some((pos, rot))
}

fn positional_scalar(n: &Node, names: &[&str]) -> Option<f32> {
    if let Some((_, v)) = n.attr_any(names) {
        return parse_f32(v).ok();
    }
    let c = n.child_like(names)?;
    let v = c
        .attr_any(&["value", "v"])
        .map(|(_, v)| v)
        .unwrap_or(c.text.trim());
    parse_f32(v).ok()
}

enum PositionalHeld {
    Holder(Holder),
    Yes,
    No,
}

fn positional_holder(n: &Node) -> Option<PositionalHeld> {
    let keys = [
        "held",
        "grasped",
        "isgrasped",
        "is_grasped",
        "holder",
        "grabbed",
    ];
    let v = n.attr_any(&keys).map(|(_, v)| v.to_owned()).or_else(|| {
        n.child_like(&["grasp", "held", "grab"]).map(|c| {
            c.attr_any(&["value", "v"])
                .map(|(_, v)| v.to_owned())
                .unwrap_or_else(|| c.text.trim().to_owned())
        })
    })?;
    Some(match v.to_ascii_lowercase().as_str() {
        "left" | "l" => PositionalHeld::Holder(Holder::Left),
        "right" | "r" => PositionalHeld::Holder(Holder::Right),
        "none" | "false" | "0" | "no" => PositionalHeld::No,
        "true" | "1" | "yes" => PositionalHeld::Yes,
        _ => return None,
    })
}
