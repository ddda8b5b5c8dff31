//! Positional frames read through a layout profile: every mapped field is read from
//! the place the profile names, in every frame, and a missing place is an error that
//! names the profile key, the file, line and frame.

use std::io::BufRead;

use super::XmlReader;
use super::attrs::shown;
use super::decimal::parse_f32;
use crate::error::{DatasetError, Location, Result};
use crate::model::{Controller, Frame, GRASP_POINTS, Holder};
use crate::xml::dom::Node;
use crate::xml::layout::{ChildPath, Layout, Step, Vector, unit_ns};

/// Follows `path` from `n`. On failure, the last element reached and what is missing.
fn walk<'n>(n: &'n Node, path: &ChildPath) -> std::result::Result<&'n Node, (&'n Node, String)> {
    let mut at = n;
    for step in path.steps() {
        let next = match step {
            Step::Index(i) => at.children.get(*i),
            Step::Name(name) => at.child(name),
        };
        at = next.ok_or_else(|| {
            let what = match step {
                Step::Index(i) => format!(
                    "<{}> has no child {i} (it has {})",
                    at.name,
                    at.children.len()
                ),
                Step::Name(name) => format!("<{}> has no child <{name}>", at.name),
            };
            (at, what)
        })?;
    }
    Ok(at)
}

/// The items of a per-grasp-point list: every child (`"*"`) or the children named `item`.
fn items<'n>(list: &'n Node, item: &str) -> Vec<&'n Node> {
    list.children
        .iter()
        .filter(|c| item == "*" || c.name == item)
        .collect()
}

impl<R: BufRead> XmlReader<R> {
    pub(super) fn interpret_layout(
        &mut self,
        node: &Node,
        layout: &Layout,
        pre: Option<Vec<[f32; 3]>>,
    ) -> Result<Frame> {
        let fr = Some(self.ordinal);
        let file = self.file.clone();
        let err = |n: &Node, key: &str, m: String| DatasetError::Xml {
            loc: Location {
                file: file.clone(),
                line: n.line,
                col: n.col,
                frame: fr,
            },
            msg: format!("layout {}: key `{key}`: {m}", layout.source),
        };
        let vector = |from: &Node, v: &Vector, key: &str, out: &mut [f32]| -> Result<()> {
            let n = walk(from, &v.child).map_err(|(n, m)| err(n, &format!("{key}.child"), m))?;
            for (slot, a) in out.iter_mut().zip(&v.attrs) {
                let s = n.attr(a).ok_or_else(|| {
                    err(
                        n,
                        &format!("{key}.attrs"),
                        format!("<{}> has no {a} attribute", n.name),
                    )
                })?;
                *slot = parse_f32(s)
                    .map_err(|m| err(n, &format!("{key}.attrs"), format!("{a}: {m}")))?;
            }
            Ok(())
        };
        let text = |n: &'_ Node, attr: Option<&str>, key: &str| -> Result<String> {
            match attr {
                Some(a) => n
                    .attr(a)
                    .map(str::to_owned)
                    .ok_or_else(|| err(n, key, format!("<{}> has no {a} attribute", n.name))),
                None => Ok(n.text.trim().to_owned()),
            }
        };

        // Vertices.
        let verts =
            walk(node, &layout.vertices.child).map_err(|(n, m)| err(n, "vertices.child", m))?;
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
            let p = walk(v, &layout.vertices.item).map_err(|(n, m)| err(n, "vertices.item", m))?;
            let mut xyz = [0f32; 3];
            for (k, a) in layout.vertices.attrs.iter().enumerate() {
                let s = p.attr(a).ok_or_else(|| {
                    err(
                        p,
                        "vertices.attrs",
                        format!("vertex {i} <{}> has no {a} attribute", p.name),
                    )
                })?;
                xyz[k] = parse_f32(s)
                    .map_err(|m| err(p, "vertices.attrs", format!("vertex {i}: {a}: {m}")))?;
            }
            positions.push(xyz);
        }
        let index = match node.attr("index").map(str::parse::<u32>) {
            Some(Ok(i)) => i,
            Some(Err(_)) => return Err(err(node, "frame", "frame index is not an integer".into())),
            None => self.ordinal,
        };
        let mut frame = Frame::new(index, 0, positions);

        // Time.
        frame.t_ns = match &layout.time {
            Some(t) => {
                let n = walk(node, &t.child).map_err(|(n, m)| err(n, "time.child", m))?;
                let v = text(n, t.attr.as_deref(), "time.attr")?;
                let x: f64 = v
                    .parse()
                    .map_err(|_| err(n, "time", format!("{} is not a number", shown(&v))))?;
                let ns = x * unit_ns(&t.unit).expect("checked when the profile was read");
                if !(ns.is_finite() && (0.0..1.8e19).contains(&ns)) {
                    return Err(err(n, "time", format!("{} is out of range", shown(&v))));
                }
                ns.round() as u64
            }
            None => {
                self.notes.insert(format!(
                    "time not mapped by the layout: index / {} Hz",
                    self.rate_hz()
                ));
                crate::model::seconds_to_ns(f64::from(index) / self.rate_hz())
            }
        };

        // Controllers.
        let mut have_ctrl = [false; 2];
        let sides = layout
            .controllers
            .as_ref()
            .map(|c| [c.left.as_ref(), c.right.as_ref()])
            .unwrap_or([None, None]);
        for (slot, (side, place_c)) in ["left", "right"].iter().zip(sides).enumerate() {
            let Some(pc) = place_c else {
                self.notes
                    .insert(format!("controllers.{side} not mapped by the layout"));
                continue;
            };
            let c: &mut Controller = &mut frame.controllers[slot];
            if let Some(v) = &pc.position {
                vector(
                    node,
                    v,
                    &format!("controllers.{side}.position"),
                    &mut c.position,
                )?;
                c.tracked = true;
                have_ctrl[slot] = true;
            }
            if let Some(v) = &pc.rotation {
                vector(
                    node,
                    v,
                    &format!("controllers.{side}.rotation"),
                    &mut c.orientation,
                )?;
            }
            if let Some(t) = &pc.trigger {
                let key = format!("controllers.{side}.trigger");
                let n =
                    walk(node, &t.child).map_err(|(n, m)| err(n, &format!("{key}.child"), m))?;
                let v = text(n, t.attr.as_deref(), &format!("{key}.attr"))?;
                let x = parse_f32(&v).map_err(|m| err(n, &key, m))?;
                if !(0.0..=1.0).contains(&x) {
                    return Err(err(n, &key, format!("trigger {x} is outside 0..1")));
                }
                c.trigger = x;
            }
        }

        // The list of one item per grasp point that `key` names.
        let per_point = |path: &ChildPath, item: &str, key: &str| -> Result<Vec<&Node>> {
            let list = walk(node, path).map_err(|(n, m)| err(n, &format!("{key}.child"), m))?;
            let it = items(list, item);
            if it.len() != GRASP_POINTS {
                return Err(err(
                    list,
                    &format!("{key}.item"),
                    format!(
                        "{} items {item:?} in <{}> (expected {GRASP_POINTS})",
                        it.len(),
                        list.name
                    ),
                ));
            }
            Ok(it)
        };

        // Grasp-point poses.
        if let Some(g) = &layout.grasp_points {
            let it = per_point(&g.child, &g.item, "grasp_points")?;
            for (k, n) in it.into_iter().enumerate() {
                let gp = &mut frame.grasp_points[k];
                if let Some(v) = &g.position {
                    vector(n, v, "grasp_points.position", &mut gp.position)?;
                }
                if let Some(v) = &g.rotation {
                    vector(n, v, "grasp_points.rotation", &mut gp.orientation)?;
                }
            }
        } else {
            self.notes
                .insert("grasp_points not mapped by the layout".into());
        }

        // Grasped flags.
        if let Some(g) = &layout.grasped {
            let it = per_point(&g.child, &g.item, "grasped")?;
            for (k, n) in it.into_iter().enumerate() {
                let v = text(n, g.attr.as_deref(), "grasped.attr")?;
                let holder = if g.true_words.contains(&v) {
                    None
                } else if g.false_words.contains(&v) {
                    Some(Holder::None)
                } else if v.eq_ignore_ascii_case("left") {
                    Some(Holder::Left)
                } else if v.eq_ignore_ascii_case("right") {
                    Some(Holder::Right)
                } else {
                    return Err(err(
                        n,
                        "grasped",
                        format!(
                            "{} is not one of true = {:?}, false = {:?}, left, right",
                            shown(&v),
                            g.true_words,
                            g.false_words
                        ),
                    ));
                };
                frame.grasp_points[k].holder = match holder {
                    Some(h) => h,
                    None => nearer_controller(&frame, k, have_ctrl),
                };
            }
            if layout.grasped.is_some() && !(have_ctrl[0] && have_ctrl[1]) {
                self.notes.insert(
                    "grasped flags without both controller positions: attributed to the left"
                        .into(),
                );
            }
        } else {
            self.notes.insert("grasped not mapped by the layout".into());
        }
        if self.opts.keep_unmapped {
            let steps = layout.frame_steps();
            frame.extra = super::positional::unmapped_children(node, |i| {
                super::positional::is_mapped(node, &steps, i)
            });
        }
        Ok(frame)
    }
}

/// A plain "grasped" flag names no controller: the nearer one holds the point.
pub(super) fn nearer_controller(frame: &Frame, point: usize, have: [bool; 2]) -> Holder {
    let gp = frame.grasp_points[point].position;
    let d = |c: &Controller| (0..3).map(|k| (c.position[k] - gp[k]).powi(2)).sum::<f32>();
    if have[0] && have[1] && d(&frame.controllers[1]) < d(&frame.controllers[0]) {
        Holder::Right
    } else {
        Holder::Left
    }
}
