//! Cloth-state classification in Rust, for `clothtool demo`'s whole loop: the labelled
//! frames of many recordings joined with their features, a split **by demonstration**
//! (no frame of a held-out recording is trained on), a random forest (smartcore) and its
//! accuracy and confusion matrix in the registry's label order.
//!
//! The paper's experiment (30 repetitions, three representations, scikit-learn) is
//! `python -m clothtool.experiments.table2`; this module is the small version of one
//! repetition that needs no Python. It trains its own forests; evaluating a forest
//! exported from scikit-learn (`clothtool serve --model`, `label --model`) is
//! [`crate::forest`].
//!
//! ```
//! use clothtool::classify::{Forest, ForestOptions};
//! // Two classes that differ in the first feature.
//! let x = vec![0.0, 1.0, 0.1, 0.9, 1.0, 0.0, 0.9, 0.2];
//! let y = vec![0, 0, 1, 1];
//! let forest = Forest::train(&x, 2, &y, &ForestOptions { trees: 10, seed: 1 })?;
//! assert_eq!(forest.predict(&[0.05, 0.5, 0.95, 0.5])?, vec![0, 1]);
//! # Ok::<(), clothtool::classify::ClassifyError>(())
//! ```

use std::collections::HashMap;

use dataset::{DatasetError, GroundTruth};
use rand::SeedableRng as _;
use rand::seq::SliceRandom as _;
use smartcore::ensemble::random_forest_classifier::{
    RandomForestClassifier, RandomForestClassifierParameters,
};
use smartcore::linalg::basic::matrix::DenseMatrix;

use crate::features::FeatureTable;

/// What can go wrong.
#[derive(Debug, thiserror::Error)]
pub enum ClassifyError {
    /// Training or prediction data of the wrong shape, or nothing to train on.
    #[error("{0}")]
    Data(String),
    /// The forest library refused the data.
    #[error("random forest: {0}")]
    Forest(String),
}

/// Random-forest settings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ForestOptions {
    /// Trees (the paper's scikit-learn default: 100).
    pub trees: u16,
    /// Seed of the bootstrap samples and feature draws (same seed, same forest).
    pub seed: u64,
}

impl Default for ForestOptions {
    fn default() -> Self {
        Self {
            trees: 100,
            seed: 0,
        }
    }
}

type Inner = RandomForestClassifier<f64, u32, DenseMatrix<f64>, Vec<u32>>;

/// A trained random forest over feature rows of a fixed width; classes are `0..k`.
pub struct Forest {
    inner: Inner,
    width: usize,
}

impl std::fmt::Debug for Forest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Forest")
            .field("width", &self.width)
            .finish_non_exhaustive()
    }
}

fn matrix(x: &[f64], width: usize) -> Result<DenseMatrix<f64>, ClassifyError> {
    if width == 0 || x.is_empty() || !x.len().is_multiple_of(width) {
        return Err(ClassifyError::Data(format!(
            "{} values are not whole rows of {width} features",
            x.len()
        )));
    }
    if let Some(i) = x.iter().position(|v| !v.is_finite()) {
        return Err(ClassifyError::Data(format!(
            "feature {} of row {} is {} (features must be finite)",
            i % width,
            i / width,
            x[i]
        )));
    }
    // Column-major = false: `x` is row after row.
    DenseMatrix::new(x.len() / width, width, x.to_vec(), false)
        .map_err(|e| ClassifyError::Forest(e.to_string()))
}

impl Forest {
    /// Trains on `x` (row after row, `width` features each) with classes `y`.
    ///
    /// # Errors
    /// [`ClassifyError::Data`] if `x` is not `y.len()` rows or holds a non-finite value;
    /// [`ClassifyError::Forest`] if smartcore fails.
    pub fn train(
        x: &[f64],
        width: usize,
        y: &[usize],
        opts: &ForestOptions,
    ) -> Result<Self, ClassifyError> {
        let m = matrix(x, width)?;
        if x.len() / width != y.len() {
            return Err(ClassifyError::Data(format!(
                "{} feature rows but {} labels",
                x.len() / width,
                y.len()
            )));
        }
        let y: Vec<u32> = y.iter().map(|&c| c as u32).collect();
        let params = RandomForestClassifierParameters::default()
            .with_n_trees(opts.trees.max(1))
            .with_seed(opts.seed);
        let inner = Inner::fit(&m, &y, params).map_err(|e| ClassifyError::Forest(e.to_string()))?;
        Ok(Self { inner, width })
    }

    /// The class of every row of `x`.
    ///
    /// # Errors
    /// [`ClassifyError::Data`] if `x` is not whole rows of the trained width.
    pub fn predict(&self, x: &[f64]) -> Result<Vec<usize>, ClassifyError> {
        let m = matrix(x, self.width)?;
        let p = self
            .inner
            .predict(&m)
            .map_err(|e| ClassifyError::Forest(e.to_string()))?;
        Ok(p.into_iter().map(|c| c as usize).collect())
    }
}

/// Which recordings are held out: `round(n * test_fraction)` of `n` (at least one and
/// at most `n - 1` when `n >= 2`), drawn with `seed` (ChaCha8, the same on every
/// platform). `true` = held out.
pub fn split_recordings(n: usize, test_fraction: f64, seed: u64) -> Vec<bool> {
    let mut order: Vec<usize> = (0..n).collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    order.shuffle(&mut rng);
    let k = if n < 2 {
        0
    } else {
        ((n as f64 * test_fraction).round() as usize).clamp(1, n - 1)
    };
    let mut test = vec![false; n];
    for &i in &order[..k] {
        test[i] = true;
    }
    test
}

/// The labelled frames of a feature table: rows of `features` that have a ground-truth
/// label, in table order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Labelled {
    /// Feature rows, row after row.
    pub x: Vec<f64>,
    /// Features per row.
    pub width: usize,
    /// Class of each row (index into the label order given to [`join`]).
    pub y: Vec<usize>,
    /// Recording (index into the input list) of each row.
    pub recording: Vec<u32>,
}

impl Labelled {
    /// Rows.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// No rows.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// The rows whose recording `keep` selects.
    pub fn select(&self, keep: impl Fn(u32) -> bool) -> Labelled {
        let mut out = Labelled {
            width: self.width,
            ..Labelled::default()
        };
        for (r, &rec) in self.recording.iter().enumerate() {
            if keep(rec) {
                out.x
                    .extend_from_slice(&self.x[r * self.width..(r + 1) * self.width]);
                out.y.push(self.y[r]);
                out.recording.push(rec);
            }
        }
        out
    }
}

/// Joins `table` (features of the recordings, `table.recording` = index in `truth`) with
/// the ground truth by (recording, frame). `labels` is the class order (the registry's);
/// a label not in it is an error naming the recording.
///
/// # Errors
/// [`ClassifyError::Data`] for a label outside `labels`.
pub fn join(
    table: &FeatureTable,
    truth: &[Result<GroundTruth, DatasetError>],
    labels: &[String],
    files: &[String],
) -> Result<Labelled, ClassifyError> {
    let class: HashMap<&str, usize> = labels
        .iter()
        .enumerate()
        .map(|(i, l)| (l.as_str(), i))
        .collect();
    let mut by_key: HashMap<(u32, u32), usize> = HashMap::new();
    for (rec, r) in truth.iter().enumerate() {
        let Ok(gt) = r else { continue };
        for f in &gt.frames {
            let c = *class.get(f.label.as_str()).ok_or_else(|| {
                ClassifyError::Data(format!(
                    "{}: frame {} has label {:?}, which is not in the registry",
                    files.get(rec).map_or("?", String::as_str),
                    f.frame,
                    f.label
                ))
            })?;
            by_key.insert((rec as u32, f.frame), c);
        }
    }
    let mut out = Labelled {
        width: table.width,
        ..Labelled::default()
    };
    for r in 0..table.rows() {
        if let Some(&c) = by_key.get(&(table.recording[r], table.frame[r])) {
            out.x.extend_from_slice(table.row(r));
            out.y.push(c);
            out.recording.push(table.recording[r]);
        }
    }
    Ok(out)
}

/// Share of `predicted` equal to `truth` (0 for no rows).
pub fn accuracy(predicted: &[usize], truth: &[usize]) -> f64 {
    if truth.is_empty() {
        return 0.0;
    }
    let right = predicted.iter().zip(truth).filter(|(p, t)| p == t).count();
    right as f64 / truth.len() as f64
}

/// `m[true][predicted]` counts over `k` classes.
pub fn confusion(predicted: &[usize], truth: &[usize], k: usize) -> Vec<Vec<u32>> {
    let mut m = vec![vec![0u32; k]; k];
    for (&p, &t) in predicted.iter().zip(truth) {
        if p < k && t < k {
            m[t][p] += 1;
        }
    }
    m
}

/// A confusion matrix as text: one row per true label that occurs, columns for labels
/// that occur as truth or prediction, and each row's recall.
pub fn confusion_text(m: &[Vec<u32>], labels: &[String]) -> String {
    use std::fmt::Write as _;
    let k = m.len();
    let used: Vec<usize> = (0..k)
        .filter(|&i| m[i].iter().any(|&c| c > 0) || m.iter().any(|row| row[i] > 0))
        .collect();
    let w = used
        .iter()
        .map(|&i| labels[i].len())
        .max()
        .unwrap_or(0)
        .max(5);
    let corner = "true \\ predicted";
    let first = corner.len().max(w);
    let mut s = format!("{corner:<first$}");
    for &j in &used {
        let _ = write!(s, " {:>w$}", labels[j]);
    }
    s.push_str("  recall\n");
    for &i in &used {
        let total: u32 = m[i].iter().sum();
        if total == 0 {
            continue;
        }
        let _ = write!(s, "{:<first$}", labels[i]);
        for &j in &used {
            let _ = write!(s, " {:>w$}", m[i][j]);
        }
        let _ = writeln!(
            s,
            "  {:5.1} %",
            100.0 * f64::from(m[i][i]) / f64::from(total)
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three classes in 4 features: class c has feature c near 1, the others near 0,
    /// plus a little deterministic jitter.
    fn blobs(n: usize) -> (Vec<f64>, Vec<usize>) {
        let mut x = Vec::new();
        let mut y = Vec::new();
        for i in 0..n {
            let c = i % 3;
            for f in 0..4 {
                let jitter = ((i * 7 + f * 13) % 11) as f64 / 40.0;
                x.push(if f == c { 1.0 } else { 0.0 } + jitter);
            }
            y.push(c);
        }
        (x, y)
    }

    #[test]
    fn a_forest_learns_separable_classes_and_is_deterministic() {
        let (x, y) = blobs(60);
        let opts = ForestOptions { trees: 20, seed: 3 };
        let f = Forest::train(&x, 4, &y, &opts).expect("train");
        let (tx, ty) = blobs(31);
        let p = f.predict(&tx).expect("predict");
        assert!(accuracy(&p, &ty) > 0.95, "{}", accuracy(&p, &ty));
        let again = Forest::train(&x, 4, &y, &opts).expect("train");
        assert_eq!(again.predict(&tx).expect("predict"), p);
    }

    #[test]
    fn bad_shapes_and_values_are_named() {
        let e = Forest::train(&[1.0, 2.0, 3.0], 2, &[0], &ForestOptions::default())
            .expect_err("ragged");
        assert!(e.to_string().contains("not whole rows of 2"), "{e}");
        let e =
            Forest::train(&[1.0, f64::NAN], 2, &[0], &ForestOptions::default()).expect_err("nan");
        assert!(e.to_string().contains("feature 1 of row 0 is NaN"), "{e}");
        let e =
            Forest::train(&[1.0, 2.0], 2, &[0, 1], &ForestOptions::default()).expect_err("labels");
        assert!(e.to_string().contains("1 feature rows but 2 labels"), "{e}");
    }

    #[test]
    fn the_split_holds_out_whole_recordings_reproducibly() {
        let s = split_recordings(12, 1.0 / 3.0, 5);
        assert_eq!(s.iter().filter(|&&t| t).count(), 4);
        assert_eq!(s, split_recordings(12, 1.0 / 3.0, 5));
        assert_ne!(s, split_recordings(12, 1.0 / 3.0, 6));
        assert_eq!(
            split_recordings(2, 0.01, 0).iter().filter(|&&t| t).count(),
            1
        );
        assert_eq!(split_recordings(1, 0.5, 0), vec![false]);
    }

    #[test]
    fn accuracy_and_confusion_count_right_and_wrong() {
        let truth = [0, 0, 1, 2];
        let pred = [0, 1, 1, 2];
        assert_eq!(accuracy(&pred, &truth), 0.75);
        let m = confusion(&pred, &truth, 3);
        assert_eq!(m, vec![vec![1, 1, 0], vec![0, 1, 0], vec![0, 0, 1]]);
        let labels: Vec<String> = ["FL", "FO_1C", "FO_2C"].map(String::from).into();
        let text = confusion_text(&m, &labels);
        assert!(text.contains(" 50.0 %"), "{text}");
        assert!(text.contains("100.0 %"), "{text}");
    }

    #[test]
    fn select_keeps_the_chosen_recordings_rows() {
        let l = Labelled {
            x: vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0],
            width: 2,
            y: vec![0, 1, 2],
            recording: vec![0, 1, 0],
        };
        let s = l.select(|r| r == 0);
        assert_eq!(s.x, vec![1.0, 2.0, 5.0, 6.0]);
        assert_eq!(s.y, vec![0, 2]);
        assert_eq!(s.len(), 2);
    }
}
