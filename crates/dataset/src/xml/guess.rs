//! Proposes a layout profile for a positional file from its first frames, with the
//! reason for every field it maps (`clothtool layout guess FILE`; the automatic mode
//! uses the same rules on the first frame).
//!
//! Rules, per child of a frame (the cloth stays at child 11, the public layout):
//! - a list of 8 items whose attribute (or text) is spelled True/False/1/0 in every
//!   frame: the grasped flags;
//! - a list of 8 items that each hold a position/rotation pair: the grasp points;
//! - an element holding a position child (x, y, z) and a rotation child (x, y, z, w):
//!   a controller, left or right by its name (else by order);
//! - a number in 0..1 (`value` attribute or text) whose name says left/right: a
//!   trigger; the reason says whether it rises before grasps;
//! - a number that increases in every frame: the time.

use std::io::BufRead;
use std::path::Path;

use quick_xml::events::Event;

use super::dom::Node;
use super::layout::Layout;
use crate::error::{DatasetError, Location, Result};
use crate::model::GRASP_POINTS;

/// A proposed profile and why.
#[derive(Debug, Clone)]
pub struct LayoutGuess {
    /// The profile as TOML text (what `layout guess` prints).
    pub toml: String,
    /// The same profile, parsed.
    pub layout: Layout,
    /// One line per field: what was recognised and why, or what was not found.
    pub reasons: Vec<String>,
}

const BOOL_WORDS: [&str; 6] = ["True", "False", "true", "false", "1", "0"];

/// Frames examined by [`guess_layout`].
pub const GUESS_FRAMES: usize = 200;

/// Reads up to [`GUESS_FRAMES`] frames of `path` and proposes a profile.
///
/// # Errors
/// If the file cannot be read, is not XML, or has no frame list at `root[2]`.
pub fn guess_layout(path: impl AsRef<Path>) -> Result<LayoutGuess> {
    let path = path.as_ref();
    let name: std::sync::Arc<str> = path.display().to_string().into();
    let f = std::fs::File::open(path).map_err(|e| DatasetError::io(&name, e))?;
    let frames = read_frames(std::io::BufReader::new(f), &name, GUESS_FRAMES)?;
    guess_from_frames(&frames, &name)
}

fn xml_err(file: &std::sync::Arc<str>, msg: String) -> DatasetError {
    DatasetError::Xml {
        loc: Location {
            file: file.clone(),
            line: 0,
            col: 0,
            frame: None,
        },
        msg,
    }
}

/// The first `max` children of `root[2]`, as trees.
fn read_frames<R: BufRead>(input: R, file: &std::sync::Arc<str>, max: usize) -> Result<Vec<Node>> {
    let mut xml = quick_xml::Reader::from_reader(input);
    let mut buf = Vec::new();
    let mut depth = 0usize;
    let mut root_child = 0usize;
    let mut stack: Vec<Node> = Vec::new();
    let mut frames = Vec::new();
    loop {
        buf.clear();
        let ev = xml
            .read_event_into(&mut buf)
            .map_err(|e| xml_err(file, format!("xml syntax: {e}")))?;
        let in_frames = depth >= 2 && root_child == 2;
        match ev {
            Event::Start(e) => {
                depth += 1;
                if depth > 64 {
                    return Err(xml_err(file, "element nesting too deep".into()));
                }
                if depth >= 3 && in_frames {
                    stack.push(Node::from_start(&e, (0, 0)).map_err(|m| xml_err(file, m))?);
                }
            }
            Event::Empty(e) => {
                if depth >= 3 && in_frames {
                    let n = Node::from_start(&e, (0, 0)).map_err(|m| xml_err(file, m))?;
                    match stack.last_mut() {
                        Some(p) => p.children.push(n),
                        None => frames.push(n),
                    }
                } else if depth == 1 {
                    root_child += 1;
                }
            }
            Event::Text(t) => {
                if let Some(p) = stack.last_mut() {
                    p.text.push_str(&t);
                }
            }
            Event::End(_) => {
                if depth >= 3 && in_frames {
                    let n = stack.pop().expect("balanced tags");
                    match stack.last_mut() {
                        Some(p) => p.children.push(n),
                        None => {
                            frames.push(n);
                            if frames.len() >= max {
                                return Ok(frames);
                            }
                        }
                    }
                }
                depth -= 1;
                if depth == 1 {
                    if root_child == 2 {
                        return Ok(frames);
                    }
                    root_child += 1;
                }
            }
            Event::Eof => break,
            _ => {}
        }
    }
    if frames.is_empty() {
        return Err(xml_err(file, "no frames at root[2]".into()));
    }
    Ok(frames)
}

/// The attribute of `n` named like `want` (any case), with its spelling in the file.
fn attr_like<'n>(n: &'n Node, want: &str) -> Option<&'n str> {
    n.attrs
        .iter()
        .find(|(k, _)| k.eq_ignore_ascii_case(want))
        .map(|(k, _)| k.as_str())
}

/// `[x, y, z]` attribute spellings of `n`, and whether it also has `w`.
fn xyz_names(n: &Node) -> Option<([String; 3], Option<String>)> {
    let x = attr_like(n, "x")?;
    let y = attr_like(n, "y")?;
    let z = attr_like(n, "z")?;
    Some((
        [x.to_owned(), y.to_owned(), z.to_owned()],
        attr_like(n, "w").map(str::to_owned),
    ))
}

/// A child step: the name when it is unique among the siblings, else the index.
fn step(parent: &Node, i: usize) -> String {
    let name = &parent.children[i].name;
    if parent.children.iter().filter(|c| &c.name == name).count() == 1 {
        format!("\"{name}\"")
    } else {
        i.to_string()
    }
}

fn quoted(v: &[String]) -> String {
    let items: Vec<String> = v.iter().map(|s| format!("\"{s}\"")).collect();
    format!("[{}]", items.join(", "))
}

/// `(position step, xyz, rotation step, xyzw)` inside `n`.
fn pose(n: &Node) -> Option<(String, [String; 3], String, [String; 4])> {
    let mut pos = None;
    let mut rot = None;
    for (i, c) in n.children.iter().enumerate() {
        match xyz_names(c) {
            Some((xyz, None)) if pos.is_none() => pos = Some((step(n, i), xyz)),
            Some(([x, y, z], Some(w))) if rot.is_none() => rot = Some((step(n, i), [x, y, z, w])),
            _ => {}
        }
    }
    let (ps, pxyz) = pos?;
    let (rs, rq) = rot?;
    Some((ps, pxyz, rs, rq))
}

/// A number carried by `n`: its `value` attribute, its only attribute, or its text.
fn scalar(n: &Node) -> Option<(Option<String>, f64)> {
    if let Some(k) = attr_like(n, "value") {
        return n
            .attr(k)?
            .trim()
            .parse()
            .ok()
            .map(|v| (Some(k.to_owned()), v));
    }
    if n.attrs.len() == 1 && n.children.is_empty() {
        let (k, v) = &n.attrs[0];
        return v.trim().parse().ok().map(|v| (Some(k.clone()), v));
    }
    if n.children.is_empty() {
        return n.text.trim().parse().ok().map(|v| (None, v));
    }
    None
}

fn side_of(name: &str) -> Option<usize> {
    let l = name.to_ascii_lowercase();
    if l.contains("left") || l.contains("izq") || l.starts_with('l') {
        Some(0)
    } else if l.contains("right") || l.contains("der") || l.starts_with('r') {
        Some(1)
    } else {
        None
    }
}

/// Proposes a profile from frame trees (see the module docs for the rules).
pub(crate) fn guess_from_frames(
    frames: &[Node],
    file: &std::sync::Arc<str>,
) -> Result<LayoutGuess> {
    let first = &frames[0];
    let mut reasons = Vec::new();
    let mut toml = String::from(
        "format = \"clothtool-layout\"\nversion = 1\nname = \"guessed\"\n\
         description = \"proposed by clothtool layout guess; check before use\"\n\n\
         [document]\nframes = 2\nup = \"auto\"\n\n",
    );
    // Vertices: the public layout's place, with the coordinate spellings found there.
    let vert = first
        .children
        .get(11)
        .and_then(|c| c.children.first())
        .and_then(|c| c.children.first())
        .and_then(|l| l.children.first())
        .and_then(|v| v.children.first())
        .and_then(xyz_names);
    let Some((vxyz, _)) = vert else {
        return Err(xml_err(
            file,
            "no vertex list at frame[11][0][0] with x, y, z on each vertex's first child".into(),
        ));
    };
    toml.push_str(&format!(
        "[vertices]\nchild = [11, 0, 0]\nitem = 0\nattrs = {}\n\n",
        quoted(&vxyz)
    ));
    reasons.push(format!(
        "vertices: frame[11][0][0], coordinates {} on each vertex's first child",
        vxyz.join("/")
    ));

    let n_kids = first.children.len();
    let same_everywhere = |i: usize| {
        frames
            .iter()
            .all(|f| f.children.get(i).map(|c| &c.name) == Some(&first.children[i].name))
    };
    let mut time = None;
    let mut controllers: [Option<String>; 2] = [None, None];
    let mut triggers: [Option<(String, Vec<f64>)>; 2] = [None, None];
    let mut unsided_ctrl = Vec::new();
    let mut grasped = None;
    let mut grasped_flags: Vec<Vec<bool>> = Vec::new();
    let mut grasp_points = None;
    for i in (0..n_kids).filter(|&i| i != 11 && same_everywhere(i)) {
        let c = &first.children[i];
        let at = step(first, i);
        // A list of 8 items.
        if c.children.len() == GRASP_POINTS {
            let item = &c.children[0].name;
            let item_sel = if c.children.iter().all(|x| &x.name == item) {
                item.clone()
            } else {
                "*".into()
            };
            // Grasped flags: an attribute spelled as a boolean in every item of every frame.
            let flag_attr = c.children[0]
                .attrs
                .iter()
                .map(|(k, _)| k.clone())
                .find(|k| {
                    frames.iter().all(|f| {
                        f.children[i].children.len() == GRASP_POINTS
                            && f.children[i]
                                .children
                                .iter()
                                .all(|x| x.attr(k).is_some_and(|v| BOOL_WORDS.contains(&v)))
                    })
                });
            if grasped.is_none()
                && let Some(k) = flag_attr
            {
                let mut seen: Vec<String> = Vec::new();
                for f in frames {
                    let mut row = Vec::new();
                    for x in &f.children[i].children {
                        let v = x.attr(&k).expect("checked above").to_owned();
                        row.push(matches!(v.as_str(), "True" | "true" | "1"));
                        if !seen.contains(&v) {
                            seen.push(v);
                        }
                    }
                    grasped_flags.push(row);
                }
                let held = grasped_flags.iter().flatten().filter(|&&b| b).count();
                reasons.push(format!(
                    "grasped: child {at} <{}> holds 8 <{item}> whose {k} is spelled {} in all {} \
                     frames ({held} held flags)",
                    c.name,
                    seen.join("/"),
                    frames.len()
                ));
                grasped = Some(format!(
                    "[grasped]\nchild = {at}\nitem = \"{item_sel}\"\nattr = \"{k}\"\n\
                     true = [\"True\", \"true\", \"1\"]\nfalse = [\"False\", \"false\", \"0\"]\n\n"
                ));
                continue;
            }
            if grasp_points.is_none()
                && let Some((ps, pxyz, rs, rq)) = pose(&c.children[0])
            {
                reasons.push(format!(
                    "grasp_points: child {at} <{}> holds 8 <{item}>, each with a position \
                     child ({}) and a rotation child ({}): a per-point list of 8",
                    c.name,
                    pxyz.join("/"),
                    rq.join("/")
                ));
                grasp_points = Some(format!(
                    "[grasp_points]\nchild = {at}\nitem = \"{item_sel}\"\n\
                     position = {{ child = {ps}, attrs = {} }}\n\
                     rotation = {{ child = {rs}, attrs = {} }}\n\n",
                    quoted(&pxyz),
                    quoted(&rq)
                ));
                continue;
            }
        }
        if let Some((ps, pxyz, rs, rq)) = pose(c) {
            let text = format!(
                "position = {{ child = [{at}, {ps}], attrs = {} }}\n\
                 rotation = {{ child = [{at}, {rs}], attrs = {} }}\n",
                quoted(&pxyz),
                quoted(&rq)
            );
            match side_of(&c.name) {
                Some(s) if controllers[s].is_none() => {
                    reasons.push(format!(
                        "controllers.{}: child {at} <{}> has a position/rotation child pair; \
                         the name says {}",
                        ["left", "right"][s],
                        c.name,
                        ["left", "right"][s]
                    ));
                    controllers[s] = Some(text);
                }
                _ => unsided_ctrl.push((c.name.clone(), at.clone(), text)),
            }
            continue;
        }
        let values: Option<Vec<(Option<String>, f64)>> =
            frames.iter().map(|f| scalar(&f.children[i])).collect();
        let Some(values) = values else { continue };
        let attr = values[0].0.clone();
        let xs: Vec<f64> = values.iter().map(|v| v.1).collect();
        let increasing = xs.windows(2).all(|w| w[1] > w[0]);
        let in_unit = xs.iter().all(|x| (0.0..=1.0).contains(x));
        let attr_line = attr
            .as_ref()
            .map(|a| format!("attr = \"{a}\"\n"))
            .unwrap_or_default();
        let side = side_of(&c.name);
        if in_unit && let Some(s) = side.filter(|&s| triggers[s].is_none()) {
            triggers[s] = Some((
                format!(
                    "trigger = {{ child = {at}{} }}\n",
                    attr.as_ref()
                        .map(|a| format!(", attr = \"{a}\""))
                        .unwrap_or_default()
                ),
                xs,
            ));
            reasons.push(format!(
                "controllers.{}.trigger: child {at} <{}> is a number in 0..1 in every frame",
                ["left", "right"][s],
                c.name
            ));
            continue;
        }
        let named_time = c.name.to_ascii_lowercase().contains("time");
        if time.is_none() && (increasing && frames.len() >= 2 || frames.len() == 1 && named_time) {
            let step_s = (xs[xs.len() - 1] - xs[0]) / (xs.len().max(2) - 1) as f64;
            let unit = if step_s >= 1.0 { "ms" } else { "s" };
            reasons.push(if frames.len() == 1 {
                format!(
                    "time: child {at} <{}> is named like a time and holds a number",
                    c.name
                )
            } else {
                format!(
                    "time: child {at} <{}> increases in every frame (mean step {step_s:.4} {unit})",
                    c.name
                )
            });
            time = Some(format!(
                "[time]\nchild = {at}\n{attr_line}unit = \"{unit}\"\n\n"
            ));
        }
    }
    // Controllers whose names say no side: the first is left, the next right.
    for (name, at, text) in unsided_ctrl {
        if let Some(s) = controllers.iter().position(Option::is_none) {
            reasons.push(format!(
                "controllers.{}: child {at} <{name}> has a position/rotation child pair \
                 (no side in its name: taken in order)",
                ["left", "right"][s]
            ));
            controllers[s] = Some(text);
        }
    }
    // Triggers that rise before grasps support the pairing.
    if !grasped_flags.is_empty() {
        for (s, t) in triggers.iter().enumerate() {
            if let Some((_, xs)) = t {
                let starts: Vec<usize> = (1..grasped_flags.len())
                    .filter(|&f| {
                        grasped_flags[f].iter().any(|&b| b)
                            && !grasped_flags[f - 1].iter().any(|&b| b)
                    })
                    .collect();
                if starts.is_empty() {
                    continue;
                }
                let rising = starts
                    .iter()
                    .filter(|&&f| (f.saturating_sub(3)..=f).any(|g| g > 0 && xs[g] > xs[g - 1]))
                    .count();
                reasons.push(format!(
                    "controllers.{}.trigger rises within 3 frames before {rising} of {} grasps",
                    ["left", "right"][s],
                    starts.len()
                ));
            }
        }
    }
    if let Some(t) = &time {
        toml.push_str(t);
    } else {
        reasons.push("time: not found (index / 10 Hz will be used)".into());
    }
    for s in 0..2 {
        let side = ["left", "right"][s];
        if controllers[s].is_none() && triggers[s].is_none() {
            reasons.push(format!("controllers.{side}: not found"));
            continue;
        }
        toml.push_str(&format!("[controllers.{side}]\n"));
        if let Some(c) = &controllers[s] {
            toml.push_str(c);
        }
        if let Some((t, _)) = &triggers[s] {
            toml.push_str(t);
        }
        toml.push('\n');
    }
    match &grasped {
        Some(g) => toml.push_str(g),
        None => reasons.push("grasped: no list of 8 boolean flags found".into()),
    }
    match &grasp_points {
        Some(g) => toml.push_str(g),
        None => reasons.push("grasp_points: no list of 8 poses found".into()),
    }
    let layout = Layout::from_toml(&toml, format!("{file} (guessed)"))?;
    Ok(LayoutGuess {
        toml,
        layout,
        reasons,
    })
}
