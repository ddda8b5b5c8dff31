//! Layout profiles: TOML files that say where each field of the recording model lives
//! in a positional XML layout (`docs/format-xml.md`, "Layout profiles"; examples in
//! the repository's `layouts/` folder).
//!
//! A profile names places relative to a frame element by child index or element
//! name, and the attribute (or the text) that carries each value. The reader checks
//! every mapped place in every frame, so a wrong profile fails with the profile key,
//! the file, line and frame, instead of silently reading defaults.

use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;

use crate::error::{DatasetError, Result};
use crate::model::UpAxis;

/// One step from an element to one of its children: by index or by element name.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(untagged)]
pub enum Step {
    /// The n-th child element (0-based).
    Index(usize),
    /// The first child element with this name.
    Name(String),
}

/// A path of [`Step`]s: one step (`child = 7`, `child = "Trigger"`) or several
/// (`child = [11, 0, 0]`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(untagged)]
pub enum ChildPath {
    /// A single step.
    One(Step),
    /// Steps taken in order.
    Many(Vec<Step>),
}

impl Default for ChildPath {
    fn default() -> Self {
        ChildPath::Many(Vec::new())
    }
}

impl ChildPath {
    /// The steps, in order.
    pub fn steps(&self) -> &[Step] {
        match self {
            ChildPath::One(s) => std::slice::from_ref(s),
            ChildPath::Many(v) => v,
        }
    }
}

/// A scalar value: the attribute `attr` (or the text when absent) of the element at
/// `child` (the element itself when absent).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct Scalar {
    /// ChildPath from the enclosing element.
    #[serde(default)]
    pub child: ChildPath,
    /// Attribute carrying the value; the element's text when absent.
    pub attr: Option<String>,
}

/// A vector value: attributes `attrs` (in component order) of the element at `child`.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vector {
    /// ChildPath from the enclosing element.
    #[serde(default)]
    pub child: ChildPath,
    /// Attribute names in component order: x, y, z (and w for a rotation).
    pub attrs: Vec<String>,
}

/// Where the cloth vertices are.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vertices {
    /// ChildPath from the frame to the element whose children are the vertices.
    pub child: ChildPath,
    /// ChildPath from each vertex element to the element carrying its coordinates.
    #[serde(default)]
    pub item: ChildPath,
    /// Coordinate attribute names, x y z.
    #[serde(default = "xyz")]
    pub attrs: Vec<String>,
}

fn xyz() -> Vec<String> {
    ["x", "y", "z"].map(String::from).to_vec()
}

/// Frame time.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Time {
    /// ChildPath from the frame.
    #[serde(default)]
    pub child: ChildPath,
    /// Attribute carrying the time; the text when absent.
    pub attr: Option<String>,
    /// `s`, `ms`, `us` or `ns`.
    #[serde(default = "seconds")]
    pub unit: String,
}

fn seconds() -> String {
    "s".into()
}

/// One controller (hand); every path starts at the frame element.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerPlace {
    /// Position.
    pub position: Option<Vector>,
    /// Orientation quaternion in the file's component order (attrs name x, y, z, w).
    pub rotation: Option<Vector>,
    /// Analog trigger in 0..1.
    pub trigger: Option<Scalar>,
}

/// A list of 8 per-grasp-point items: the children of the element at `child`
/// (`item = "*"`: every child element in order; a name: only children of that name).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspedFlags {
    /// ChildPath from the frame to the list.
    pub child: ChildPath,
    /// `"*"` or an element name.
    #[serde(default = "star")]
    pub item: String,
    /// Attribute carrying the flag; the text when absent.
    pub attr: Option<String>,
    /// Spellings of "held". `left`/`right` (any case) always name the holder.
    #[serde(rename = "true", default = "true_words")]
    pub true_words: Vec<String>,
    /// Spellings of "not held".
    #[serde(rename = "false", default = "false_words")]
    pub false_words: Vec<String>,
}

fn star() -> String {
    "*".into()
}

fn true_words() -> Vec<String> {
    ["True", "true", "1"].map(String::from).to_vec()
}

fn false_words() -> Vec<String> {
    ["False", "false", "0"].map(String::from).to_vec()
}

/// The 8 grasp-point poses.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspPointPlaces {
    /// ChildPath from the frame to the list.
    pub child: ChildPath,
    /// `"*"` or an element name.
    #[serde(default = "star")]
    pub item: String,
    /// Position relative to each item.
    pub position: Option<Vector>,
    /// Orientation relative to each item.
    pub rotation: Option<Vector>,
}

/// The two controllers.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controllers {
    /// Left hand.
    pub left: Option<ControllerPlace>,
    /// Right hand.
    pub right: Option<ControllerPlace>,
}

/// Document-level facts.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Document {
    /// Index of the root's child that holds the frames.
    pub frames: usize,
    /// `y`, `z` or `auto` (the axis of least spread in the first frame).
    #[serde(default = "auto")]
    pub up: String,
    /// Length unit of the coordinates; only `m` is supported.
    #[serde(default = "metres")]
    pub length_unit: String,
    /// Frame rate used when no time is mapped, Hz.
    pub rate_hz: Option<f64>,
}

fn auto() -> String {
    "auto".into()
}

fn metres() -> String {
    "m".into()
}

/// A layout profile (see the module docs and `layouts/*.toml`).
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Layout {
    /// Always `"clothtool-layout"`.
    pub format: String,
    /// Profile format version (1).
    pub version: u32,
    /// Short name of the layout.
    pub name: String,
    /// What the layout is and where it comes from.
    #[serde(default)]
    pub description: String,
    /// Document-level facts.
    pub document: Document,
    /// Cloth vertices (required).
    pub vertices: Vertices,
    /// Frame time.
    pub time: Option<Time>,
    /// Controllers.
    pub controllers: Option<Controllers>,
    /// Per-grasp-point grasped flags.
    pub grasped: Option<GraspedFlags>,
    /// Per-grasp-point poses.
    pub grasp_points: Option<GraspPointPlaces>,
    /// File the profile was read from, for errors.
    #[serde(skip)]
    pub source: Arc<str>,
}

/// Newest profile format version this reader understands.
pub const LAYOUT_VERSION: u32 = 1;

impl Layout {
    /// The first step of every path this profile reads at frame level: the frame
    /// children it maps to a field (the others are kept as opaque data on conversion).
    pub(crate) fn frame_steps(&self) -> Vec<&Step> {
        let mut paths: Vec<&ChildPath> = vec![&self.vertices.child];
        if let Some(t) = &self.time {
            paths.push(&t.child);
        }
        if let Some(c) = &self.controllers {
            for place in [&c.left, &c.right].into_iter().flatten() {
                paths.extend(place.position.as_ref().map(|v| &v.child));
                paths.extend(place.rotation.as_ref().map(|v| &v.child));
                paths.extend(place.trigger.as_ref().map(|v| &v.child));
            }
        }
        if let Some(g) = &self.grasped {
            paths.push(&g.child);
        }
        if let Some(g) = &self.grasp_points {
            paths.push(&g.child);
        }
        paths.iter().filter_map(|p| p.steps().first()).collect()
    }

    /// Parses a profile from TOML text; `source` names it in errors.
    ///
    /// # Errors
    /// [`DatasetError::Layout`] for TOML errors, unknown keys and invalid values.
    pub fn from_toml(text: &str, source: impl Into<Arc<str>>) -> Result<Self> {
        let source = source.into();
        let bad = |msg: String| DatasetError::Layout {
            file: source.clone(),
            msg,
        };
        let mut layout: Layout = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        if layout.format != "clothtool-layout" {
            return Err(bad(format!(
                "key `format`: {:?} (expected \"clothtool-layout\")",
                layout.format
            )));
        }
        if layout.version == 0 || layout.version > LAYOUT_VERSION {
            return Err(bad(format!(
                "key `version`: {} (this reader understands 1..={LAYOUT_VERSION})",
                layout.version
            )));
        }
        if layout.document.up != "auto" && UpAxis::parse(&layout.document.up).is_none() {
            return Err(bad(format!(
                "key `document.up`: {:?} (expected y, z or auto)",
                layout.document.up
            )));
        }
        if layout.document.length_unit != "m" {
            return Err(bad(format!(
                "key `document.length_unit`: {:?} (only m is supported)",
                layout.document.length_unit
            )));
        }
        if let Some(r) = layout.document.rate_hz
            && !(r.is_finite() && r > 0.0)
        {
            return Err(bad(format!("key `document.rate_hz`: {r} (must be > 0)")));
        }
        if layout.vertices.attrs.len() != 3 {
            return Err(bad("key `vertices.attrs`: needs 3 names (x, y, z)".into()));
        }
        if let Some(t) = &layout.time
            && unit_ns(&t.unit).is_none()
        {
            return Err(bad(format!(
                "key `time.unit`: {:?} (expected s, ms, us or ns)",
                t.unit
            )));
        }
        let vectors = layout
            .controllers
            .iter()
            .flat_map(|c| [("left", &c.left), ("right", &c.right)])
            .filter_map(|(side, c)| c.as_ref().map(|c| (side, c)))
            .flat_map(|(side, c)| {
                [
                    (format!("controllers.{side}.position"), &c.position, 3),
                    (format!("controllers.{side}.rotation"), &c.rotation, 4),
                ]
            })
            .chain(layout.grasp_points.iter().flat_map(|g| {
                [
                    ("grasp_points.position".to_owned(), &g.position, 3),
                    ("grasp_points.rotation".to_owned(), &g.rotation, 4),
                ]
            }));
        for (key, v, n) in vectors {
            if let Some(v) = v
                && v.attrs.len() != n
            {
                return Err(bad(format!("key `{key}.attrs`: needs {n} names")));
            }
        }
        layout.source = source;
        Ok(layout)
    }

    /// Reads a profile file.
    ///
    /// # Errors
    /// If the file cannot be read or is not a valid profile.
    pub fn open(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let name: Arc<str> = path.display().to_string().into();
        let text = std::fs::read_to_string(path).map_err(|e| DatasetError::io(&name, e))?;
        Self::from_toml(&text, name)
    }

    /// The up axis the profile fixes, or `None` for `auto`.
    pub fn up_axis(&self) -> Option<UpAxis> {
        UpAxis::parse(&self.document.up)
    }

    /// Names of the mapped fields, for reports ("time", "controllers.left", ...).
    pub fn mapped_fields(&self) -> Vec<&'static str> {
        let mut out = vec!["vertices"];
        if self.time.is_some() {
            out.push("time");
        }
        if let Some(c) = &self.controllers {
            if let Some(l) = &c.left {
                out.push("controllers.left");
                if l.trigger.is_some() {
                    out.push("controllers.left.trigger");
                }
            }
            if let Some(r) = &c.right {
                out.push("controllers.right");
                if r.trigger.is_some() {
                    out.push("controllers.right.trigger");
                }
            }
        }
        if self.grasped.is_some() {
            out.push("grasped");
        }
        if self.grasp_points.is_some() {
            out.push("grasp_points");
        }
        out
    }
}

/// Nanoseconds per unit of a time unit name.
pub(crate) fn unit_ns(unit: &str) -> Option<f64> {
    Some(match unit {
        "s" => 1e9,
        "ms" => 1e6,
        "us" => 1e3,
        "ns" => 1.0,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const SHIPPED: &str = include_str!("../../../../layouts/close.toml");

    #[test]
    fn the_shipped_profile_parses() {
        let l = Layout::from_toml(SHIPPED, "close.toml").expect("valid profile");
        assert_eq!(l.document.frames, 2);
        assert_eq!(
            l.vertices.child.steps(),
            &[Step::Index(11), Step::Index(0), Step::Index(0)]
        );
    }

    #[test]
    fn bad_profiles_name_the_key() {
        let cases = [
            (
                SHIPPED.replace("up = \"auto\"", "up = \"w\""),
                "document.up",
            ),
            (SHIPPED.replace("version = 1", "version = 9"), "version"),
            (format!("{SHIPPED}\nsurprise = 1\n"), "surprise"),
        ];
        for (text, key) in cases {
            let e = Layout::from_toml(&text, "p.toml").expect_err(key);
            let msg = e.to_string();
            assert!(msg.contains(key) && msg.contains("p.toml"), "{msg}");
        }
    }
}
