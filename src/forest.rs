//! Decision-tree ensembles exported from scikit-learn (`clothtool.learn.export_model`),
//! evaluated in Rust, so `clothtool serve --model` and `clothtool label --model` label
//! cloth states without Python.
//!
//! The file format (`clothtool.forest`, version 1) is documented in `docs/labelling.md`:
//! the representation the model was trained on, the feature count, the class labels in
//! the model's order, and per tree its nodes (a split: `feature`, `threshold`, `left`,
//! `right`; every node: `value`, the class weights). [`Forest::load`] checks every entry and
//! names the file and the JSON path of the first bad one; [`Forest::predict`] follows
//! scikit-learn's semantics exactly: features are rounded to `f32` (the trees' input
//! type), a sample goes left when `x <= threshold`, each tree's leaf values are
//! normalised to probabilities and averaged over the trees, and the label is the
//! argmax, the lowest class index on ties. This module knows the format, not scikit-learn.
//!
//! ```
//! let json = r#"{"format": "clothtool.forest", "version": 1, "repr": "dgli",
//!   "n_features": 28, "classes": ["FL", "FO_1C"],
//!   "trees": [{"nodes": [
//!     {"feature": 3, "threshold": 0.5, "left": 1, "right": 2, "value": [0.5, 0.5]},
//!     {"value": [1.0, 0.0]}, {"value": [0.0, 1.0]}]}]}"#;
//! let forest = clothtool::forest::Forest::from_json(json, "model.json")?;
//! let mut x = [0.0; 28];
//! assert_eq!(forest.predict_label(&x)?, "FL");
//! x[3] = 0.7;
//! assert_eq!(forest.predict_label(&x)?, "FO_1C");
//! # Ok::<(), clothtool::forest::ForestError>(())
//! ```

use std::path::Path;

use serde_json::Value;

use crate::features::{ExtractOptions, Representation};

/// The `format` value of a model file.
pub const FORMAT: &str = "clothtool.forest";
/// The newest `version` this build reads.
pub const VERSION: u64 = 1;
/// Largest model file read, bytes (a 100-tree forest on the paper's data is a few MB).
pub const MAX_FILE_BYTES: u64 = 512 << 20;

/// Why a model file cannot be used, or a feature vector does not fit it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ForestError {
    /// The file cannot be read.
    #[error("{file}: {source}")]
    Io {
        /// The file.
        file: String,
        /// The IO error.
        source: std::io::Error,
    },
    /// The file is not JSON.
    #[error("{file}:{line}:{column}: {msg}")]
    Json {
        /// The file.
        file: String,
        /// Line (1-based).
        line: usize,
        /// Column (1-based).
        column: usize,
        /// What the parser said.
        msg: String,
    },
    /// An entry is missing or wrong; `path` is its JSON path (`trees[3].nodes[17].left`).
    #[error("{file}: {path}: {msg}")]
    Entry {
        /// The file.
        file: String,
        /// JSON path of the entry.
        path: String,
        /// What is wrong.
        msg: String,
    },
    /// The model's representation cannot be computed for a cloth.
    #[error(transparent)]
    Features(#[from] crate::features::FeatureError),
    /// A feature vector has another length than the model's.
    #[error("{file}: the model takes {expected} features ({repr}), got {got}")]
    Width {
        /// The model file.
        file: String,
        /// The model's representation.
        repr: String,
        /// The model's feature count.
        expected: usize,
        /// The vector's length.
        got: usize,
    },
}

/// One tree node: a split, or a leaf (`children` is `None`).
#[derive(Debug, Clone, PartialEq)]
struct Node {
    /// Feature index, threshold, left child, right child.
    split: Option<(usize, f64, usize, usize)>,
    /// Class probabilities (the node's values, normalised to sum 1).
    probabilities: Vec<f64>,
}

/// An exported tree ensemble (a random forest, or one decision tree).
#[derive(Debug, Clone, PartialEq)]
pub struct Forest {
    file: String,
    repr: String,
    image_size: Option<usize>,
    n_features: usize,
    classes: Vec<String>,
    trees: Vec<Vec<Node>>,
}

impl Forest {
    /// Reads and checks a model file.
    ///
    /// # Errors
    /// [`ForestError::Io`], [`ForestError::Json`] (with line and column) or
    /// [`ForestError::Entry`] (with the JSON path of the bad entry).
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ForestError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let io = |source| ForestError::Io {
            file: file.clone(),
            source,
        };
        let len = std::fs::metadata(path).map_err(io)?.len();
        if len > MAX_FILE_BYTES {
            return Err(ForestError::Entry {
                file,
                path: "$".into(),
                msg: format!("{len} bytes, at most {MAX_FILE_BYTES} read"),
            });
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        Self::from_json(&text, &file)
    }

    /// Parses and checks a model from its JSON text; `file` names it in errors.
    ///
    /// # Errors
    /// As [`Forest::load`], without IO.
    pub fn from_json(text: &str, file: &str) -> Result<Self, ForestError> {
        let root: Value = serde_json::from_str(text).map_err(|e| ForestError::Json {
            file: file.to_owned(),
            line: e.line(),
            column: e.column(),
            msg: e.to_string(),
        })?;
        Parser { file }.forest(&root)
    }

    /// The model file, as given.
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The representation the model was trained on (`dgli`, `border`, `image`).
    pub fn repr(&self) -> &str {
        &self.repr
    }

    /// Features per sample.
    pub fn n_features(&self) -> usize {
        self.n_features
    }

    /// The class labels, in the model's order (the order of [`Forest::predict_proba`]).
    pub fn classes(&self) -> &[String] {
        &self.classes
    }

    /// Number of trees.
    pub fn trees(&self) -> usize {
        self.trees.len()
    }

    /// The [`ExtractOptions`] that compute this model's features (the representation and,
    /// for images, the image size), as `extract-dgli` computes them.
    pub fn extract_options(&self) -> ExtractOptions {
        let mut opts = ExtractOptions {
            repr: match self.repr.as_str() {
                "border" => Representation::NormalizedBorder,
                "image" => Representation::Image,
                _ => Representation::Dgli,
            },
            ..ExtractOptions::default()
        };
        if let Some(n) = self.image_size {
            opts.image.width = n;
            opts.image.height = n;
        }
        opts
    }

    /// The class probabilities of one sample: the mean over the trees of the normalised
    /// values of the leaf the sample reaches.
    ///
    /// # Errors
    /// [`ForestError::Width`] if `x` has another length than [`Forest::n_features`].
    pub fn predict_proba(&self, x: &[f64]) -> Result<Vec<f64>, ForestError> {
        if x.len() != self.n_features {
            return Err(ForestError::Width {
                file: self.file.clone(),
                repr: self.repr.clone(),
                expected: self.n_features,
                got: x.len(),
            });
        }
        // scikit-learn evaluates trees on float32 input.
        let x: Vec<f64> = x.iter().map(|&v| f64::from(v as f32)).collect();
        let mut sum = vec![0.0; self.classes.len()];
        for tree in &self.trees {
            let mut i = 0;
            // Children always come after their parent (checked at load), so this ends.
            while let Some((feature, threshold, left, right)) = tree[i].split {
                i = if x[feature] <= threshold { left } else { right };
            }
            for (s, p) in sum.iter_mut().zip(&tree[i].probabilities) {
                *s += p;
            }
        }
        let n = self.trees.len() as f64;
        Ok(sum.into_iter().map(|s| s / n).collect())
    }

    /// The index of the predicted class (argmax of [`Forest::predict_proba`], the lowest
    /// index on ties).
    ///
    /// # Errors
    /// As [`Forest::predict_proba`].
    pub fn predict(&self, x: &[f64]) -> Result<usize, ForestError> {
        Ok(argmax(&self.predict_proba(x)?))
    }

    /// The predicted label.
    ///
    /// # Errors
    /// As [`Forest::predict_proba`].
    pub fn predict_label(&self, x: &[f64]) -> Result<&str, ForestError> {
        Ok(&self.classes[self.predict(x)?])
    }
}

/// The index of the largest value, the lowest index on ties (numpy's `argmax`); 0 for
/// an empty slice.
pub fn argmax(p: &[f64]) -> usize {
    let mut best = 0;
    for (k, v) in p.iter().enumerate() {
        if *v > p[best] {
            best = k;
        }
    }
    best
}

/// The representations a model file may name: the names of `clothtool.learn`.
pub const REPRESENTATIONS: [&str; 3] = ["dgli", "border", "image"];

struct Parser<'a> {
    file: &'a str,
}

impl Parser<'_> {
    fn err(&self, path: &str, msg: impl Into<String>) -> ForestError {
        ForestError::Entry {
            file: self.file.to_owned(),
            path: path.to_owned(),
            msg: msg.into(),
        }
    }

    fn field<'v>(&self, obj: &'v Value, path: &str, key: &str) -> Result<&'v Value, ForestError> {
        obj.get(key)
            .ok_or_else(|| self.err(&join(path, key), "missing"))
    }

    fn index(&self, v: &Value, path: &str) -> Result<usize, ForestError> {
        v.as_u64()
            .and_then(|n| usize::try_from(n).ok())
            .ok_or_else(|| self.err(path, format!("expected a non-negative integer, got {v}")))
    }

    fn number(&self, v: &Value, path: &str) -> Result<f64, ForestError> {
        match v.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            _ => Err(self.err(path, format!("expected a finite number, got {v}"))),
        }
    }

    fn array<'v>(&self, v: &'v Value, path: &str) -> Result<&'v [Value], ForestError> {
        v.as_array()
            .map(Vec::as_slice)
            .ok_or_else(|| self.err(path, "expected an array"))
    }

    fn forest(&self, root: &Value) -> Result<Forest, ForestError> {
        if !root.is_object() {
            return Err(self.err("$", "expected a JSON object"));
        }
        let format = self.field(root, "", "format")?;
        if format.as_str() != Some(FORMAT) {
            return Err(self.err("format", format!("expected \"{FORMAT}\", got {format}")));
        }
        let version = self.index(self.field(root, "", "version")?, "version")?;
        if version as u64 > VERSION || version == 0 {
            return Err(self.err(
                "version",
                format!("version {version}; this build reads version {VERSION}"),
            ));
        }
        let repr_value = self.field(root, "", "repr")?;
        let repr = match repr_value.as_str() {
            Some(r) if REPRESENTATIONS.contains(&r) => r.to_owned(),
            _ => {
                return Err(self.err(
                    "repr",
                    format!(
                        "expected one of {}, got {repr_value}",
                        REPRESENTATIONS.join(", ")
                    ),
                ));
            }
        };
        let n_features = self.index(self.field(root, "", "n_features")?, "n_features")?;
        let image_size = match root.get("image_size") {
            None | Some(Value::Null) => None,
            Some(v) => Some(self.index(v, "image_size")?),
        };
        let expected = match repr.as_str() {
            "dgli" => Some(dgli::COORDS),
            "image" => {
                let n = image_size.unwrap_or(ExtractOptions::default().image.width);
                Some(n * n)
            }
            _ => None, // the border's length depends on the cloth: checked when used
        };
        if let Some(e) = expected
            && e != n_features
        {
            return Err(self.err(
                "n_features",
                format!("{n_features}, but the {repr} representation has {e} features"),
            ));
        }
        let classes_value = self.array(self.field(root, "", "classes")?, "classes")?;
        let mut classes = Vec::with_capacity(classes_value.len());
        for (k, c) in classes_value.iter().enumerate() {
            match c.as_str() {
                Some(s) if !s.is_empty() => classes.push(s.to_owned()),
                _ => return Err(self.err(&format!("classes[{k}]"), "expected a label (a string)")),
            }
        }
        if classes.is_empty() {
            return Err(self.err("classes", "no classes"));
        }
        let trees_value = self.array(self.field(root, "", "trees")?, "trees")?;
        if trees_value.is_empty() {
            return Err(self.err("trees", "no trees"));
        }
        let trees = trees_value
            .iter()
            .enumerate()
            .map(|(t, tree)| self.tree(tree, &format!("trees[{t}]"), n_features, classes.len()))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Forest {
            file: self.file.to_owned(),
            repr,
            image_size,
            n_features,
            classes,
            trees,
        })
    }

    fn tree(
        &self,
        tree: &Value,
        path: &str,
        n_features: usize,
        n_classes: usize,
    ) -> Result<Vec<Node>, ForestError> {
        let nodes_path = join(path, "nodes");
        let nodes = self.array(self.field(tree, path, "nodes")?, &nodes_path)?;
        if nodes.is_empty() {
            return Err(self.err(&nodes_path, "no nodes"));
        }
        let mut out = Vec::with_capacity(nodes.len());
        for (i, node) in nodes.iter().enumerate() {
            let np = format!("{nodes_path}[{i}]");
            if !node.is_object() {
                return Err(self.err(&np, "expected an object"));
            }
            let split = match node.get("feature") {
                None | Some(Value::Null) => {
                    for key in ["threshold", "left", "right"] {
                        if node.get(key).is_some_and(|v| !v.is_null()) {
                            return Err(
                                self.err(&join(&np, key), "a leaf (no feature) has no children")
                            );
                        }
                    }
                    None
                }
                Some(f) => {
                    let fp = join(&np, "feature");
                    let feature = self.index(f, &fp)?;
                    if feature >= n_features {
                        return Err(self.err(
                            &fp,
                            format!("feature {feature}, but the model has {n_features}"),
                        ));
                    }
                    let threshold =
                        self.number(self.field(node, &np, "threshold")?, &join(&np, "threshold"))?;
                    let child = |key: &str| -> Result<usize, ForestError> {
                        let cp = join(&np, key);
                        let c = self.index(self.field(node, &np, key)?, &cp)?;
                        if c <= i || c >= nodes.len() {
                            return Err(self.err(
                                &cp,
                                format!(
                                    "node {c}: a child must come after its parent ({i}) and \
                                     before the end ({} nodes)",
                                    nodes.len()
                                ),
                            ));
                        }
                        Ok(c)
                    };
                    let left = child("left")?;
                    let right = child("right")?;
                    Some((feature, threshold, left, right))
                }
            };
            let vp = join(&np, "value");
            let values = self.array(self.field(node, &np, "value")?, &vp)?;
            if values.len() != n_classes {
                return Err(self.err(
                    &vp,
                    format!("{} values, the model has {n_classes} classes", values.len()),
                ));
            }
            let mut probabilities = Vec::with_capacity(n_classes);
            for (k, v) in values.iter().enumerate() {
                let x = self.number(v, &format!("{vp}[{k}]"))?;
                if x < 0.0 {
                    return Err(self.err(&format!("{vp}[{k}]"), format!("negative weight {x}")));
                }
                probabilities.push(x);
            }
            let total: f64 = probabilities.iter().sum();
            if total > 0.0 {
                probabilities.iter_mut().for_each(|p| *p /= total);
            } else if split.is_none() {
                return Err(self.err(&vp, "a leaf's values sum to 0"));
            }
            out.push(Node {
                split,
                probabilities,
            });
        }
        Ok(out)
    }
}

fn join(path: &str, key: &str) -> String {
    if path.is_empty() {
        key.to_owned()
    } else {
        format!("{path}.{key}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(trees: &str) -> String {
        format!(
            r#"{{"format": "clothtool.forest", "version": 1, "repr": "dgli", "n_features": 28,
               "classes": ["A", "B", "C"], "trees": {trees}}}"#
        )
    }

    const STUMP: &str = r#"{"nodes": [
        {"feature": 0, "threshold": 0.5, "left": 1, "right": 2, "value": [1, 1, 1]},
        {"value": [3, 1, 0]}, {"value": [0, 2, 2]}]}"#;

    #[test]
    fn trees_are_averaged_and_ties_go_to_the_first_class() {
        let f = Forest::from_json(&model(&format!("[{STUMP}]")), "m.json").expect("valid");
        let mut x = [0.0; 28];
        assert_eq!(f.predict_proba(&x).expect("28"), vec![0.75, 0.25, 0.0]);
        assert_eq!(f.predict_label(&x).expect("28"), "A");
        x[0] = 0.5; // x <= threshold goes left
        assert_eq!(f.predict_label(&x).expect("28"), "A");
        x[0] = 0.6;
        // [0, .5, .5]: a tie between B and C goes to B.
        assert_eq!(f.predict_label(&x).expect("28"), "B");
        let two = format!("[{STUMP}, {{\"nodes\": [{{\"value\": [0, 0, 4]}}]}}]");
        let f = Forest::from_json(&model(&two), "m.json").expect("valid");
        assert_eq!(f.predict_proba(&x).expect("28"), vec![0.0, 0.25, 0.75]);
        assert_eq!(f.predict_label(&x).expect("28"), "C");
    }

    #[test]
    fn features_are_compared_as_f32() {
        // 0.1 as f32 is 0.10000000149..., above the f64 threshold 0.1.
        let t = r#"[{"nodes": [
            {"feature": 0, "threshold": 0.1, "left": 1, "right": 2, "value": [1, 1, 1]},
            {"value": [1, 0, 0]}, {"value": [0, 1, 0]}]}]"#;
        let f = Forest::from_json(&model(t), "m.json").expect("valid");
        let mut x = [0.0; 28];
        x[0] = 0.1;
        assert_eq!(f.predict_label(&x).expect("28"), "B");
    }

    #[test]
    fn bad_entries_name_their_json_path() {
        let cases = [
            (
                model(r#"[{"nodes": [{"value": [1, 0]}]}]"#),
                "trees[0].nodes[0].value",
            ),
            (
                model(
                    r#"[{"nodes": [{"feature": 0, "threshold": 0, "left": 0, "right": 1,
                        "value": [1, 0, 0]}, {"value": [1, 0, 0]}]}]"#,
                ),
                "trees[0].nodes[0].left",
            ),
            (
                model(
                    r#"[{"nodes": [{"value": [1, 0, 0]}]}, {"nodes": [{"feature": 28,
                        "threshold": 0, "left": 1, "right": 2, "value": [1, 0, 0]}]}]"#,
                ),
                "trees[1].nodes[0].feature",
            ),
            (model("[]"), "trees"),
            (
                model(r#"[{"nodes": [{"value": [1, "x", 0]}]}]"#),
                "trees[0].nodes[0].value[1]",
            ),
            (
                model("[]").replace("\"n_features\": 28", "\"n_features\": 27"),
                "n_features",
            ),
            (model("[]").replace("\"dgli\"", "\"pixels\""), "repr"),
            (
                model("[]").replace("\"version\": 1", "\"version\": 2"),
                "version",
            ),
            (model("[]").replace("\"B\"", "7"), "classes[1]"),
        ];
        for (text, path) in cases {
            match Forest::from_json(&text, "m.json") {
                Err(ForestError::Entry { path: p, file, .. }) => {
                    assert_eq!((p.as_str(), file.as_str()), (path, "m.json"));
                }
                other => panic!("{path}: {other:?}"),
            }
        }
        let e = Forest::from_json("{\n  \"format\": ", "m.json").expect_err("truncated");
        assert!(matches!(e, ForestError::Json { line: 2, .. }), "{e}");
    }

    #[test]
    fn a_vector_of_another_length_is_refused() {
        let f = Forest::from_json(&model(&format!("[{STUMP}]")), "m.json").expect("valid");
        let e = f.predict(&[0.0; 27]).expect_err("27");
        assert_eq!(
            e.to_string(),
            "m.json: the model takes 28 features (dgli), got 27"
        );
    }
}
