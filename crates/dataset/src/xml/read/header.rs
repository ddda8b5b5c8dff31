//! The prologue (declaration, root element, children before the frame list) and the
//! v1 header.

use std::io::BufRead;

use quick_xml::events::Event;

use super::attrs::shown;
use super::{ReadMode, XmlReader};
use crate::error::{DatasetError, Result};
use crate::model::{
    ClothInfo, GRASP_POINTS, GraspPointDef, GraspPointKind, Header, SCHEMA_VERSION, TaskInfo,
    UpAxis,
};
use crate::xml::dom::Node;

impl<R: BufRead> XmlReader<R> {
    pub(super) fn read_prologue(&mut self) -> Result<()> {
        let mut buf = self.take_buf();
        // Declaration, then the root element.
        let root = loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Decl(d) => {
                    if let Some(Ok(enc)) = d.encoding() {
                        let enc = enc.to_ascii_lowercase();
                        if enc != "utf-8" && enc != "utf8" {
                            return Err(self.err_at(
                                pos,
                                None,
                                format!("wrong encoding: {enc} (recordings are UTF-8)"),
                            ));
                        }
                    }
                }
                Event::Start(e) => {
                    let node = Node::from_start(&e, pos).map_err(|m| self.err_at(pos, None, m))?;
                    break node;
                }
                Event::Empty(_) => {
                    return Err(self.err_at(pos, None, "empty root element: no frames"));
                }
                Event::Eof => return Err(self.err_at(pos, None, "empty file: no root element")),
                Event::Text(t) if !t.bytes().all(|b| b.is_ascii_whitespace()) => {
                    return Err(self.err_at(pos, None, "text before the root element"));
                }
                _ => {}
            }
        };
        let ours = root.name == "recording" && root.attr("format") == Some("clothtool-recording");
        let local_name = root.name.rsplit(':').next().unwrap_or("");
        let namespaced = root.name.contains(':')
            || root
                .attrs
                .iter()
                .any(|(k, _)| k == "xmlns" || k.starts_with("xmlns:"));
        if namespaced
            && local_name == "recording"
            && root.attr_any(&["format"]).map(|(_, v)| v) == Some("clothtool-recording")
        {
            return Err(self.err_at(
                (root.line, root.col),
                None,
                format!(
                    "namespaced root <{}>: clothtool recordings use no XML namespace",
                    root.name
                ),
            ));
        }
        if ours {
            match root.attr("schema").map(str::parse::<u32>) {
                Some(Ok(v)) if v > SCHEMA_VERSION => {
                    return Err(DatasetError::SchemaVersion {
                        file: self.file.clone(),
                        found: v,
                        supported: SCHEMA_VERSION,
                    });
                }
                Some(Ok(0)) | Some(Err(_)) | None => {
                    return Err(self.err_at(
                        (root.line, root.col),
                        None,
                        "<recording> needs a schema=\"1\" attribute",
                    ));
                }
                Some(Ok(_)) => {}
            }
        }
        self.positional = match self.opts.mode {
            ReadMode::Strict if !ours => {
                return Err(self.err_at(
                    (root.line, root.col),
                    None,
                    format!(
                        "<{}> is not a clothtool recording (use positional mode for other files)",
                        root.name
                    ),
                ));
            }
            ReadMode::Strict => false,
            ReadMode::Auto => !ours,
            ReadMode::Positional => true,
        };
        // Children 0 and 1 of the root, then the frame list (child 2).
        let mut header_node = None;
        let mut topology = None;
        let mut index = 0usize;
        let frames_at = self.opts.layout.as_ref().map_or(2, |l| l.document.frames);
        loop {
            let (ev, pos) = self.next_event(&mut buf, None)?;
            match ev {
                Event::Start(e) => {
                    let is_frames = e.name().as_ref() == "frames";
                    if (self.positional && index == frames_at) || (!self.positional && is_frames) {
                        break;
                    }
                    let node = self.read_node(&e.into_owned(), pos, 1, None)?;
                    match node.name.as_str() {
                        "header" => header_node = Some(node),
                        "topology" => topology = Some(node),
                        _ => {}
                    }
                    index += 1;
                }
                Event::Empty(e) => {
                    if self.positional && index == frames_at || e.name().as_ref() == "frames" {
                        return Err(self.err_at(pos, None, "the frame list is empty"));
                    }
                    index += 1;
                }
                Event::End(_) => {
                    let what = if self.positional {
                        format!(
                            "the root has fewer than {} children: no frame list at root[{frames_at}]",
                            frames_at + 1
                        )
                    } else {
                        "no <frames> element".to_owned()
                    };
                    return Err(self.err_at(pos, None, what));
                }
                Event::Eof => return Err(self.truncated(pos, None, &root.name)),
                _ => {}
            }
        }
        match (header_node, self.positional) {
            (Some(h), _) => {
                self.header = self.parse_header(&h, topology.as_ref())?;
                if let Some(w) = root.attr("writer") {
                    self.header.writer = w.to_owned();
                }
            }
            (None, false) => {
                return Err(self.err_at((root.line, root.col), None, "no <header> element"));
            }
            (None, true) => {
                // Derive the header from the first frame.
                match self.read_frame_positional(true) {
                    Ok(Some(f)) => self.pending = Some(Ok(f)),
                    Ok(None) => {
                        return Err(self.err_at(
                            (root.line, root.col),
                            None,
                            "the frame list is empty",
                        ));
                    }
                    Err(e) => return Err(e),
                }
            }
        }
        Ok(())
    }

    fn parse_header(&self, h: &Node, topology: Option<&Node>) -> Result<Header> {
        let at = |n: &Node, msg: String| self.err_at((n.line, n.col), None, msg);
        let cloth_node = h
            .child("cloth")
            .ok_or_else(|| at(h, "<header> has no <cloth>".into()))?;
        let num = |n: &Node, key: &str| -> Result<f64> {
            let v = n
                .attr(key)
                .ok_or_else(|| at(n, format!("<{}> needs a {key} attribute", n.name)))?;
            let x: f64 = v
                .trim()
                .parse()
                .map_err(|_| at(n, format!("{key}={} is not a number", shown(v))))?;
            if !x.is_finite() {
                return Err(at(n, format!("{key}={} is not finite", shown(v))));
            }
            Ok(x)
        };
        let int = |n: &Node, key: &str| -> Result<u32> {
            let v = n
                .attr(key)
                .ok_or_else(|| at(n, format!("<{}> needs a {key} attribute", n.name)))?;
            v.trim().parse().map_err(|_| {
                at(
                    n,
                    format!("{key}={} is not a non-negative integer", shown(v)),
                )
            })
        };
        let particle_count = int(cloth_node, "particles")?;
        if particle_count == 0 {
            return Err(at(cloth_node, "cloth has no particles".into()));
        }
        if particle_count > self.opts.max_particles {
            return Err(DatasetError::Limit {
                loc: self.loc((cloth_node.line, cloth_node.col), None),
                what: "particle count",
                limit: u64::from(self.opts.max_particles),
            });
        }
        let rows = int(cloth_node, "rows")?;
        let cols = int(cloth_node, "cols")?;
        if rows * cols != 0 && u64::from(rows) * u64::from(cols) != u64::from(particle_count) {
            return Err(at(
                cloth_node,
                format!("grid {rows} x {cols} does not match {particle_count} particles"),
            ));
        }
        let mut triangles = Vec::new();
        if let Some(t) = topology {
            let mut it = t.text.split_ascii_whitespace();
            loop {
                let mut tri = [0u32; 3];
                let mut got = 0;
                for slot in &mut tri {
                    match it.next() {
                        Some(s) => {
                            *slot = s.parse().map_err(|_| {
                                at(t, format!("topology index {} is not an integer", shown(s)))
                            })?;
                            if *slot >= particle_count {
                                return Err(at(
                                    t,
                                    format!(
                                        "topology index {s} >= particle count {particle_count}"
                                    ),
                                ));
                            }
                            got += 1;
                        }
                        None => break,
                    }
                }
                match got {
                    0 => break,
                    3 => triangles.push(tri),
                    _ => return Err(at(t, "topology length is not a multiple of 3".into())),
                }
            }
            if let Some(n) = t.attr("triangles")
                && n.parse::<usize>().ok() != Some(triangles.len())
            {
                return Err(at(
                    t,
                    format!("topology says {n} triangles but holds {}", triangles.len()),
                ));
            }
        }
        let cloth = ClothInfo {
            name: cloth_node.attr("name").unwrap_or("").to_owned(),
            rows,
            cols,
            size_m: [num(cloth_node, "width")?, num(cloth_node, "height")?],
            particle_count,
            particle_radius_m: num(cloth_node, "radius")?,
            triangles,
        };
        let (mut length_unit, mut time_unit, mut up_axis) =
            ("m".to_owned(), "s".to_owned(), UpAxis::Z);
        if let Some(u) = h.child("units") {
            length_unit = u.attr("length").unwrap_or("m").to_owned();
            time_unit = u.attr("time").unwrap_or("s").to_owned();
            if let Some(up) = u.attr("up") {
                up_axis = UpAxis::parse(up)
                    .ok_or_else(|| at(u, format!("up={} is not x, y or z", shown(up))))?;
            }
        }
        if length_unit != "m" || time_unit != "s" {
            return Err(at(
                h,
                format!("units {length_unit}/{time_unit} are not supported (expected m/s)"),
            ));
        }
        let sample_rate_hz = match h.child("sampling") {
            Some(s) => num(s, "rate_hz")?,
            None => 10.0,
        };
        if sample_rate_hz <= 0.0 {
            return Err(at(h, format!("sample rate {sample_rate_hz} Hz")));
        }
        let mut grasp_points = Vec::new();
        if let Some(g) = h.child("grasp_points") {
            let mut seen_ids = [false; GRASP_POINTS];
            for (slot, p) in g
                .children
                .iter()
                .filter(|c| c.name == "grasp_point")
                .enumerate()
            {
                // Ids name the frames' <grasp_point id> slots: each once, in order.
                if let Some(v) = p.attr("id") {
                    let id = v.trim().parse::<usize>().ok().filter(|&i| i < GRASP_POINTS);
                    let Some(id) = id else {
                        return Err(at(p, format!("grasp point id={} is not in 0..8", shown(v))));
                    };
                    if seen_ids[id] {
                        return Err(at(p, format!("duplicate grasp point id {id}")));
                    }
                    seen_ids[id] = true;
                    if id != slot {
                        return Err(at(
                            p,
                            format!("grasp point id {id} is out of order (expected {slot})"),
                        ));
                    }
                }
                let name = p.attr("name").unwrap_or("").to_owned();
                let kind = p
                    .attr("kind")
                    .and_then(GraspPointKind::parse)
                    .ok_or_else(|| at(p, "grasp point kind must be corner or edge_mid".into()))?;
                let mut particles = Vec::new();
                for s in p.attr("particles").unwrap_or("").split_ascii_whitespace() {
                    let i: u32 = s.parse().map_err(|_| {
                        at(
                            p,
                            format!("grasp point particle {} is not an integer", shown(s)),
                        )
                    })?;
                    if i >= particle_count {
                        return Err(at(
                            p,
                            format!("grasp point particle {i} >= {particle_count}"),
                        ));
                    }
                    particles.push(i);
                }
                if particles.is_empty() {
                    return Err(at(p, format!("grasp point {name} maps to no particle")));
                }
                grasp_points.push(GraspPointDef {
                    name,
                    kind,
                    particles,
                });
            }
            if grasp_points.len() != GRASP_POINTS {
                return Err(at(
                    g,
                    format!(
                        "{} grasp points (expected {GRASP_POINTS})",
                        grasp_points.len()
                    ),
                ));
            }
        }
        let mut task = TaskInfo::default();
        if let Some(t) = h.child("task") {
            task.sequence = t.attr("sequence").unwrap_or("").to_owned();
            task.repetition = match t.attr("repetition") {
                Some(_) => int(t, "repetition")?,
                None => 0,
            };
            task.seed = match t.attr("seed") {
                Some(s) => Some(
                    s.parse()
                        .map_err(|_| at(t, format!("seed={} is not an integer", shown(s))))?,
                ),
                None => None,
            };
            for c in &t.children {
                match c.name.as_str() {
                    "state" => task.path.push(c.attr("label").unwrap_or("").to_owned()),
                    "tag" => task.tags.push((
                        c.attr("key").unwrap_or("").to_owned(),
                        c.attr("value").unwrap_or("").to_owned(),
                    )),
                    _ => {}
                }
            }
        }
        Ok(Header {
            schema_version: SCHEMA_VERSION,
            writer: h
                .attr("writer")
                .map(str::to_owned)
                .unwrap_or_else(|| "unknown".into()),
            cloth,
            up_axis,
            length_unit,
            time_unit,
            sample_rate_hz,
            grasp_points,
            task,
        })
    }
}
