//! The label, grasp-type and state-graph registry (domain notes §1, §2, §3.2, §7.3,
//! §7.4): data files, loaded and validated at run time, never hard-coded.
//!
//! - [`Labels`] (`data/labels.json`): the cloth-state labels in their fixed order, each
//!   with one or more geometric [`Signature`]s.
//! - [`GraspTypes`] (`data/grasp_types.json`): the grasp types with their file-name
//!   codes (`1PC`, `1LM`, `2PC`, `2PM`, `2PCM`).
//! - [`StateGraph`] (`data/graph.json`): edges between labels, each with the grasp types
//!   that can make it; [`Registry::sequences`] enumerates every (path, grasp choice)
//!   from the start to a terminal state.
//!
//! The shipped files are embedded ([`Registry::builtin`]) and parsed by the same loader as
//! replacements ([`Registry::load`]). Every error names the file and the entry.
//!
//! ```
//! let reg = dataset::Registry::builtin()?;
//! let seqs = reg.sequences();
//! assert_eq!(seqs.len(), reg.graph.expected_sequence_count.unwrap_or(seqs.len()));
//! assert!(seqs.iter().any(|s| s.code() == "2PM_2PCM" && s.path == ["FL", "FO_H", "FO_H2"]));
//! # Ok::<(), dataset::DatasetError>(())
//! ```

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::{DatasetError, Result};
use crate::model::GraspPointKind;

const LABELS_JSON: &str = include_str!("../../../data/labels.json");
const GRASP_TYPES_JSON: &str = include_str!("../../../data/grasp_types.json");
const GRAPH_JSON: &str = include_str!("../../../data/graph.json");

/// One ideal geometric signature of a label on a unit square cloth (§7.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Signature {
    /// Which symmetric variant or candidate meaning this is (`adjacent`, `strip`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variant: Option<String>,
    /// Footprint area on the table plane / L².
    pub footprint: f64,
    /// Vertices of the outline.
    pub outline_vertices: u32,
    /// Aspect ratio of the outline (long / short side), when it is defined.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub aspect: Option<f64>,
    /// Most cloth layers over any point.
    pub max_layers: u32,
}

/// One cloth-state label.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Label {
    /// The label (`FL`, `FO_1C`, ...).
    pub name: String,
    /// What the state looks like.
    #[serde(default)]
    pub meaning: String,
    /// Confidence tag of the reading (`H`, `M`, `L`; domain notes §0).
    #[serde(default)]
    pub confidence: String,
    /// Its signatures; a state matches the label if it matches any of them.
    pub signatures: Vec<Signature>,
}

/// The label registry, in file order (the fixed class order of confusion matrices).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Labels {
    /// Where the file comes from and how sure it is.
    #[serde(default)]
    pub status: String,
    /// The labels.
    pub labels: Vec<Label>,
}

/// One grasp type (§3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspType {
    /// Identifier used by the graph (`PP_c`, `LL_m`, ...).
    pub id: String,
    /// File-name code (`<hands><contact P|L><locations C|M|CM>`, e.g. `2PCM`).
    pub code: String,
    /// Hands used (1 or 2).
    pub hands: u8,
    /// Contact type, `PP` (double point) or `LL` (double line).
    pub contact: String,
    /// Where each hand grasps, one entry per hand.
    pub locations: Vec<GraspPointKind>,
    /// Whether the table supports the cloth during the move (Π_e).
    pub table_contact: bool,
    /// Half width of a line grasp along the edge, m.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub line_halfwidth_m: Option<f64>,
}

impl GraspType {
    /// The file-name code its hands, contact and locations spell.
    pub fn expected_code(&self) -> String {
        let contact = self.contact.chars().next().unwrap_or('?');
        let mut locs: Vec<char> = self
            .locations
            .iter()
            .map(|l| match l {
                GraspPointKind::Corner => 'C',
                GraspPointKind::EdgeMid => 'M',
            })
            .collect();
        locs.sort_unstable();
        locs.dedup();
        format!(
            "{}{contact}{}",
            self.hands,
            locs.into_iter().collect::<String>()
        )
    }
}

/// The grasp-type registry, in file order.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspTypes {
    /// Where the file comes from and how sure it is.
    #[serde(default)]
    pub status: String,
    /// The grasp types.
    pub grasp_types: Vec<GraspType>,
}

/// One edge of the state graph.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Edge {
    /// Label before the manipulation.
    pub from: String,
    /// Label after it.
    pub to: String,
    /// Grasp type ids that can make it, in order.
    pub grasps: Vec<String>,
    /// The fold program that makes it (domain §7.2: `corner_to_centre`, `half`,
    /// `half_perpendicular`, `half_parallel`), for demonstrators; `None` if the file
    /// does not say.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fold: Option<String>,
}

/// The graph of state sequences.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateGraph {
    /// Where the graph comes from.
    #[serde(default)]
    pub status: String,
    /// The label every demonstration starts in.
    pub start: String,
    /// The labels a sequence ends in.
    pub terminals: Vec<String>,
    /// If set, the number of sequences the graph must yield (checked on load).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expected_sequence_count: Option<usize>,
    /// The edges, in order.
    pub edges: Vec<Edge>,
}

/// One manipulation sequence: a path from the start to a terminal and a grasp type per
/// manipulation.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Sequence {
    /// Labels along the path, start first (one more than manipulations).
    pub path: Vec<String>,
    /// Grasp type id of each manipulation.
    pub grasps: Vec<String>,
    /// File-name code of each manipulation.
    pub codes: Vec<String>,
}

impl Sequence {
    /// The codes joined by `_` (`2PM_2PCM`), as in file names and `TaskInfo::sequence`.
    pub fn code(&self) -> String {
        self.codes.join("_")
    }
}

/// The files of a registry; `None` takes the built-in one.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RegistryFiles {
    /// Label file (default `data/labels.json`).
    pub labels: Option<PathBuf>,
    /// Grasp-type file (default `data/grasp_types.json`).
    pub grasp_types: Option<PathBuf>,
    /// Graph file (default `data/graph.json`).
    pub graph: Option<PathBuf>,
}

/// Labels, grasp types and the graph, checked against each other.
#[derive(Debug, Clone, PartialEq)]
pub struct Registry {
    /// The labels.
    pub labels: Labels,
    /// The grasp types.
    pub grasp_types: GraspTypes,
    /// The state graph.
    pub graph: StateGraph,
}

fn registry_error(file: &str, entry: impl Into<String>, msg: impl Into<String>) -> DatasetError {
    DatasetError::Registry {
        file: Arc::from(file),
        entry: entry.into(),
        msg: msg.into(),
    }
}

/// Parses one JSON registry file; a syntax or schema error names line and column.
fn parse_json<T: for<'de> Deserialize<'de>>(text: &str, file: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| {
        let full = e.to_string();
        let suffix = format!(" at line {} column {}", e.line(), e.column());
        let msg = full.strip_suffix(&suffix).unwrap_or(&full).to_owned();
        registry_error(
            file,
            format!("line {} column {}", e.line(), e.column()),
            msg,
        )
    })
}

fn duplicates<'a>(
    names: impl Iterator<Item = &'a str>,
    file: &str,
    what: &str,
    field: &str,
) -> Result<()> {
    let mut seen = HashSet::new();
    for (i, n) in names.enumerate() {
        if n.is_empty() {
            return Err(registry_error(
                file,
                format!("{what}[{i}].{field}"),
                "empty",
            ));
        }
        if !seen.insert(n) {
            return Err(registry_error(
                file,
                format!("{what}[{i}].{field}"),
                format!("`{n}` is defined twice"),
            ));
        }
    }
    Ok(())
}

impl Labels {
    /// Parses and checks a label file (`file` names it in errors).
    ///
    /// # Errors
    /// [`DatasetError::Registry`]: broken JSON, an unknown key, a duplicate or empty
    /// name, a label without signatures or a signature out of range.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let labels: Labels = parse_json(text, file)?;
        duplicates(
            labels.labels.iter().map(|l| l.name.as_str()),
            file,
            "labels",
            "name",
        )?;
        for (i, l) in labels.labels.iter().enumerate() {
            if l.signatures.is_empty() {
                return Err(registry_error(
                    file,
                    format!("labels[{i}] ({})", l.name),
                    "no signatures",
                ));
            }
            for (j, s) in l.signatures.iter().enumerate() {
                let entry = || format!("labels[{i}] ({}).signatures[{j}]", l.name);
                if !(s.footprint > 0.0 && s.footprint <= 1.0) {
                    return Err(registry_error(
                        file,
                        entry(),
                        format!("footprint {} is outside (0, 1]", s.footprint),
                    ));
                }
                if s.outline_vertices < 3 || s.max_layers < 1 {
                    return Err(registry_error(
                        file,
                        entry(),
                        "an outline has at least 3 vertices and a cloth at least 1 layer",
                    ));
                }
                if let Some(a) = s.aspect
                    && !(a.is_finite() && a >= 1.0)
                {
                    return Err(registry_error(
                        file,
                        entry(),
                        format!("aspect {a} is below 1 (long side / short side)"),
                    ));
                }
            }
        }
        Ok(labels)
    }

    /// The label named `name`.
    pub fn get(&self, name: &str) -> Option<&Label> {
        self.labels.iter().find(|l| l.name == name)
    }

    /// The label names in order.
    pub fn names(&self) -> Vec<&str> {
        self.labels.iter().map(|l| l.name.as_str()).collect()
    }
}

impl GraspTypes {
    /// Parses and checks a grasp-type file (`file` names it in errors).
    ///
    /// # Errors
    /// [`DatasetError::Registry`]: broken JSON, an unknown key, a duplicate id or code,
    /// a code that does not spell the type's hands, contact and locations.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let types: GraspTypes = parse_json(text, file)?;
        let list = &types.grasp_types;
        duplicates(
            list.iter().map(|g| g.id.as_str()),
            file,
            "grasp_types",
            "id",
        )?;
        duplicates(
            list.iter().map(|g| g.code.as_str()),
            file,
            "grasp_types",
            "code",
        )?;
        for (i, g) in list.iter().enumerate() {
            let entry = |field: &str| format!("grasp_types[{i}] ({}).{field}", g.id);
            if !matches!(g.hands, 1 | 2) || g.locations.len() != usize::from(g.hands) {
                return Err(registry_error(
                    file,
                    entry("locations"),
                    format!(
                        "{} hands need {0} locations, found {}",
                        g.hands,
                        g.locations.len()
                    ),
                ));
            }
            if !matches!(g.contact.as_str(), "PP" | "LL") {
                return Err(registry_error(
                    file,
                    entry("contact"),
                    format!("unknown contact `{}` (expected PP or LL)", g.contact),
                ));
            }
            let expected = g.expected_code();
            if g.code != expected {
                return Err(registry_error(
                    file,
                    entry("code"),
                    format!(
                        "`{}` does not spell the grasp (expected `{expected}`)",
                        g.code
                    ),
                ));
            }
        }
        Ok(types)
    }

    /// The grasp type with id `id`.
    pub fn get(&self, id: &str) -> Option<&GraspType> {
        self.grasp_types.iter().find(|g| g.id == id)
    }

    /// The grasp type with file-name code `code`.
    pub fn by_code(&self, code: &str) -> Option<&GraspType> {
        self.grasp_types.iter().find(|g| g.code == code)
    }
}

impl StateGraph {
    /// Parses a graph file and checks it against `labels` and `grasp_types`.
    ///
    /// # Errors
    /// [`DatasetError::Registry`]: broken JSON, an unknown key, an unknown label or grasp
    /// type (naming the entry), a repeated edge, a cycle, or a sequence count other than
    /// `expected_sequence_count`.
    pub fn parse(
        text: &str,
        file: &str,
        labels: &Labels,
        grasp_types: &GraspTypes,
    ) -> Result<Self> {
        let graph: StateGraph = parse_json(text, file)?;
        let label = |entry: String, name: &str| -> Result<()> {
            match labels.get(name) {
                Some(_) => Ok(()),
                None => Err(registry_error(
                    file,
                    entry,
                    format!(
                        "unknown label `{name}` (the labels are {})",
                        labels.names().join(", ")
                    ),
                )),
            }
        };
        label("start".into(), &graph.start)?;
        for (i, t) in graph.terminals.iter().enumerate() {
            label(format!("terminals[{i}]"), t)?;
        }
        let mut seen = HashSet::new();
        for (i, e) in graph.edges.iter().enumerate() {
            label(format!("edges[{i}].from"), &e.from)?;
            label(format!("edges[{i}].to"), &e.to)?;
            if !seen.insert((&e.from, &e.to)) {
                return Err(registry_error(
                    file,
                    format!("edges[{i}]"),
                    format!("a second edge {} -> {}", e.from, e.to),
                ));
            }
            if e.grasps.is_empty() {
                return Err(registry_error(file, format!("edges[{i}].grasps"), "empty"));
            }
            for (j, g) in e.grasps.iter().enumerate() {
                if grasp_types.get(g).is_none() {
                    let ids: Vec<&str> = grasp_types
                        .grasp_types
                        .iter()
                        .map(|g| g.id.as_str())
                        .collect();
                    return Err(registry_error(
                        file,
                        format!("edges[{i}].grasps[{j}]"),
                        format!(
                            "unknown grasp type `{g}` (the grasp types are {})",
                            ids.join(", ")
                        ),
                    ));
                }
            }
        }
        if let Some(cycle) = graph.find_cycle() {
            return Err(registry_error(
                file,
                "edges",
                format!("the graph has a cycle through {cycle}"),
            ));
        }
        if let Some(n) = graph.expected_sequence_count {
            let found = graph.sequences(grasp_types).len();
            if found != n {
                return Err(registry_error(
                    file,
                    "expected_sequence_count",
                    format!("the graph yields {found} sequences, not {n}"),
                ));
            }
        }
        Ok(graph)
    }

    /// The outgoing edges of `label`, in file order.
    pub fn edges_from<'a>(&'a self, label: &'a str) -> impl Iterator<Item = &'a Edge> + 'a {
        self.edges.iter().filter(move |e| e.from == label)
    }

    /// A label on a cycle, if there is one (depth-first search).
    fn find_cycle(&self) -> Option<String> {
        fn visit<'a>(
            g: &'a StateGraph,
            at: &'a str,
            stack: &mut Vec<&'a str>,
            done: &mut HashSet<&'a str>,
        ) -> Option<String> {
            if stack.contains(&at) {
                return Some(at.to_owned());
            }
            if !done.insert(at) {
                return None;
            }
            stack.push(at);
            for e in g.edges_from(at) {
                if let Some(c) = visit(g, &e.to, stack, done) {
                    return Some(c);
                }
            }
            stack.pop();
            None
        }
        let mut done = HashSet::new();
        self.edges
            .iter()
            .find_map(|e| visit(self, &e.from, &mut Vec::new(), &mut done))
    }

    /// Every sequence from `start` to a terminal: each path, times each grasp choice per
    /// edge, in file order (depth first, edges and grasps as listed).
    ///
    /// # Panics
    /// If a grasp id is not in `grasp_types` (the graph was checked against them).
    pub fn sequences(&self, grasp_types: &GraspTypes) -> Vec<Sequence> {
        let mut out = Vec::new();
        let mut path = vec![self.start.clone()];
        let mut grasps = Vec::new();
        self.walk(&self.start, &mut path, &mut grasps, &mut out, grasp_types);
        out
    }

    fn walk(
        &self,
        at: &str,
        path: &mut Vec<String>,
        grasps: &mut Vec<String>,
        out: &mut Vec<Sequence>,
        types: &GraspTypes,
    ) {
        if path.len() > 1 && self.terminals.iter().any(|t| t == at) {
            let codes = grasps
                .iter()
                .map(|g| {
                    types
                        .get(g)
                        .expect("grasp ids are checked on load")
                        .code
                        .clone()
                })
                .collect();
            out.push(Sequence {
                path: path.clone(),
                grasps: grasps.clone(),
                codes,
            });
        }
        for e in self.edges_from(at) {
            for g in &e.grasps {
                path.push(e.to.clone());
                grasps.push(g.clone());
                self.walk(&e.to, path, grasps, out, types);
                path.pop();
                grasps.pop();
            }
        }
    }
}

/// The name of a built-in registry file in errors.
fn builtin_name(file: &str) -> String {
    format!("data/{file} (built in)")
}

fn read(path: &Path) -> Result<(String, String)> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| DatasetError::Io {
        file: Arc::from(name.as_str()),
        source: e,
    })?;
    Ok((text, name))
}

impl Registry {
    /// The shipped registry (`data/*.json`, embedded at build time, parsed now).
    ///
    /// # Errors
    /// Only if the shipped files are broken (a test checks they are not).
    pub fn builtin() -> Result<Self> {
        Self::load(&RegistryFiles::default())
    }

    /// The registry from `files`, the built-in file for each `None`.
    ///
    /// # Errors
    /// [`DatasetError::Io`] if a file cannot be read; [`DatasetError::Registry`] naming
    /// the file and entry of any problem.
    pub fn load(files: &RegistryFiles) -> Result<Self> {
        let source =
            |path: &Option<PathBuf>, builtin: &str, name: &str| -> Result<(String, String)> {
                match path {
                    Some(p) => read(p),
                    None => Ok((builtin.to_owned(), builtin_name(name))),
                }
            };
        let (text, name) = source(&files.labels, LABELS_JSON, "labels.json")?;
        let labels = Labels::parse(&text, &name)?;
        let (text, name) = source(&files.grasp_types, GRASP_TYPES_JSON, "grasp_types.json")?;
        let grasp_types = GraspTypes::parse(&text, &name)?;
        let (text, name) = source(&files.graph, GRAPH_JSON, "graph.json")?;
        let graph = StateGraph::parse(&text, &name, &labels, &grasp_types)?;
        Ok(Self {
            labels,
            grasp_types,
            graph,
        })
    }

    /// Every sequence of the graph (see [`StateGraph::sequences`]).
    pub fn sequences(&self) -> Vec<Sequence> {
        self.graph.sequences(&self.grasp_types)
    }

    /// The grasp codes of a sequence code (`2PM_2PCM`) as grasp types.
    ///
    /// # Errors
    /// [`DatasetError::Registry`] naming the unknown code (file: the grasp-type file).
    pub fn grasp_types_of(&self, sequence: &str) -> Result<Vec<&GraspType>> {
        sequence
            .split('_')
            .map(|c| {
                self.grasp_types.by_code(c).ok_or_else(|| {
                    registry_error(
                        "grasp types",
                        format!("code `{c}`"),
                        format!("unknown grasp code in `{sequence}`"),
                    )
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn builtin() -> Registry {
        Registry::builtin().expect("the shipped registry is valid")
    }

    fn seq(path: &[&str], codes: &[&str]) -> (Vec<String>, Vec<String>) {
        (
            path.iter().map(|s| s.to_string()).collect(),
            codes.iter().map(|s| s.to_string()).collect(),
        )
    }

    /// Domain notes §7.3 tests 1, 2 and 4: 19 sequences, every label on a node, the
    /// codes of the one file name seen (`01_2PM_2PCM_09`).
    #[test]
    fn the_shipped_graph_yields_19_sequences_over_every_label() {
        let reg = builtin();
        let seqs = reg.sequences();
        assert_eq!(Some(seqs.len()), reg.graph.expected_sequence_count);
        assert_eq!(seqs.len(), 19);
        let found: Vec<(Vec<String>, Vec<String>)> = seqs
            .iter()
            .map(|s| (s.path.clone(), s.codes.clone()))
            .collect();
        for known in [
            seq(&["FL", "FO_H", "FO_H2"], &["2PM", "2PCM"]),
            seq(&["FL", "FO_1C", "FO_2C", "FO_3C", "FO_S"], &["1PC"; 4]),
            seq(&["FL", "FO_H", "FO_H_A"], &["1LM", "2PC"]),
        ] {
            assert!(found.contains(&known), "{known:?}");
        }
        let on_nodes: HashSet<&str> = reg
            .graph
            .edges
            .iter()
            .flat_map(|e| [e.from.as_str(), e.to.as_str()])
            .collect();
        for l in reg.labels.names() {
            assert!(on_nodes.contains(l), "{l} is on no node");
        }
        assert!(seqs.iter().all(|s| s.path.len() == s.codes.len() + 1));
        let codes: HashSet<&str> = reg
            .grasp_types
            .grasp_types
            .iter()
            .map(|g| g.code.as_str())
            .collect();
        assert_eq!(codes, HashSet::from(["1PC", "1LM", "2PC", "2PM", "2PCM"]));
    }

    #[test]
    fn unknown_labels_and_grasp_types_name_the_file_and_entry() {
        let reg = builtin();
        let graph = GRAPH_JSON.replace("\"to\": \"FO_H2\"", "\"to\": \"FO_H3\"");
        let e = StateGraph::parse(&graph, "g.json", &reg.labels, &reg.grasp_types)
            .expect_err("unknown label");
        assert_eq!(
            e.to_string(),
            "g.json: edges[5].to: unknown label `FO_H3` (the labels are FL, FO_1C, FO_2C, FO_3C, FO_S, FO_H, FO_H2, FO_H_A)"
        );
        let graph = GRAPH_JSON.replace("[\"PP_cm\", \"LL_m\", \"PP_c\"]", "[\"PP_cm\", \"LL_x\"]");
        let e = StateGraph::parse(&graph, "g.json", &reg.labels, &reg.grasp_types)
            .expect_err("unknown grasp");
        assert!(
            e.to_string()
                .starts_with("g.json: edges[5].grasps[1]: unknown grasp type `LL_x`"),
            "{e}"
        );
        let graph = GRAPH_JSON.replace("\"start\": \"FL\"", "\"start\": \"FLAT\"");
        let e = StateGraph::parse(&graph, "g.json", &reg.labels, &reg.grasp_types)
            .expect_err("unknown start");
        assert!(
            e.to_string()
                .starts_with("g.json: start: unknown label `FLAT`"),
            "{e}"
        );
        let e = reg.grasp_types_of("2PM_3PX").expect_err("unknown code");
        assert!(e.to_string().contains("code `3PX`"), "{e}");
        assert_eq!(reg.grasp_types_of("2PM_2PCM").expect("known").len(), 2);
    }

    #[test]
    fn bad_grasp_codes_and_label_files_name_the_entry() {
        let types = GRASP_TYPES_JSON.replace("\"code\": \"2PCM\"", "\"code\": \"2PMC\"");
        let e = GraspTypes::parse(&types, "t.json").expect_err("bad code");
        assert_eq!(
            e.to_string(),
            "t.json: grasp_types[4] (PP_cm).code: `2PMC` does not spell the grasp (expected `2PCM`)"
        );
        let types = GRASP_TYPES_JSON.replace("\"code\": \"1LM\"", "\"code\": \"1PC\"");
        let e = GraspTypes::parse(&types, "t.json").expect_err("duplicate code");
        assert!(
            e.to_string()
                .contains("grasp_types[1].code: `1PC` is defined twice"),
            "{e}"
        );
        let labels = LABELS_JSON.replace("\"footprint\": 0.875", "\"footprint\": 1.875");
        let e = Labels::parse(&labels, "l.json").expect_err("footprint");
        assert!(
            e.to_string()
                .starts_with("l.json: labels[1] (FO_1C).signatures[0]"),
            "{e}"
        );
        let e =
            Labels::parse("{\"labels\": [], \"colour\": 1}", "l.json").expect_err("unknown key");
        assert!(e.to_string().starts_with("l.json: line 1 column"), "{e}");
        assert!(e.to_string().contains("colour"), "{e}");
    }

    #[test]
    fn cycles_and_wrong_counts_are_refused() {
        let reg = builtin();
        let graph = GRAPH_JSON.replace(
            "{\"from\": \"FL\",    \"to\": \"FO_1C\",  \"grasps\": [\"PP_c\"], \"fold\": \"corner_to_centre\"},",
            "{\"from\": \"FL\",    \"to\": \"FO_1C\",  \"grasps\": [\"PP_c\"], \"fold\": \"corner_to_centre\"},\n    {\"from\": \"FO_3C\", \"to\": \"FO_1C\", \"grasps\": [\"PP_c\"]},",
        );
        let e =
            StateGraph::parse(&graph, "g.json", &reg.labels, &reg.grasp_types).expect_err("cycle");
        assert!(e.to_string().contains("cycle"), "{e}");
        let graph = GRAPH_JSON.replace(
            "\"expected_sequence_count\": 19",
            "\"expected_sequence_count\": 20",
        );
        let e =
            StateGraph::parse(&graph, "g.json", &reg.labels, &reg.grasp_types).expect_err("count");
        assert!(e.to_string().contains("yields 19 sequences, not 20"), "{e}");
    }
}
