//! dGLI test-vector files (format `clothtool-dgli-vectors/1`, `../shared/vectors/dgli`),
//! evaluated with this implementation (`clothtool dgli --vectors FILE`).
//!
//! Every vector's `input` is evaluated under the same field names as its `expected`;
//! where the file has expected values they are compared with the vector's tolerances
//! (`|got - want| <= atol + rtol |want|`, NaN only matches NaN).
//!
//! ```
//! let file = r#"{"format": "clothtool-dgli-vectors/1", "vectors": [{"id": "x",
//!   "kind": "segment_pair", "input": {"A": [0,0,0], "B": [1,0,0], "C": [0,1,1], "D": [0,-1,1]}}]}"#;
//! let (_, evaluations) = clothtool::vectors::evaluate_file(file).unwrap();
//! assert_eq!(evaluations[0].kind, "segment_pair");
//! assert!(evaluations[0].computed["gli"].is_number());
//! ```

use std::fmt::Write as _;

use anyhow::Context as _;
use dgli::{Border, Method, PairClass};
use serde_json::{Value, json};

/// One evaluated vector.
#[derive(Debug, Clone)]
pub struct Evaluation {
    /// The vector's id.
    pub id: String,
    /// Its kind (`segment_pair` or `grid`).
    pub kind: String,
    /// The computed values, under the field names of `expected` (null for NaN).
    pub computed: Value,
    /// Fields that miss the expected value, with got and expected; `None` when the vector
    /// has no expected values.
    pub mismatches: Option<Vec<String>>,
}

/// The only vector-file format this command reads.
pub const FORMAT: &str = "clothtool-dgli-vectors/1";

/// Parses a vector file's text and evaluates every vector.
///
/// Returns the parsed file (for [`render_json`]) and one evaluation per vector.
///
/// # Errors
/// If the text is not JSON, the format tag is not [`FORMAT`], there is no `vectors` array,
/// or a vector is malformed (the error names its index and id).
pub fn evaluate_file(text: &str) -> anyhow::Result<(Value, Vec<Evaluation>)> {
    // A UTF-8 byte order mark is accepted (serde_json would call it an invalid value).
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let file: Value = serde_json::from_str(text).context("not JSON")?;
    match file.get("format").and_then(Value::as_str) {
        Some(FORMAT) => {}
        other => anyhow::bail!(
            "format: expected \"{FORMAT}\", found {}",
            other.map_or_else(|| file["format"].to_string(), |s| format!("\"{s}\""))
        ),
    }
    let vectors = file["vectors"].as_array().context("no \"vectors\" array")?;
    let evaluations = vectors
        .iter()
        .enumerate()
        .map(|(k, v)| {
            evaluate(v).with_context(|| {
                let id = v["id"].as_str().unwrap_or("?");
                format!("vector {k} ({id})")
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok((file, evaluations))
}

/// A JSON number, or null for NaN (and infinities, which JSON cannot hold).
fn number(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

/// `null` stands for NaN.
fn value_f64(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn point(v: &Value, name: &str) -> anyhow::Result<[f64; 3]> {
    let a = v
        .as_array()
        .filter(|a| a.len() == 3)
        .with_context(|| format!("{name}: expected [x, y, z]"))?;
    let mut p = [0.0; 3];
    for (x, a) in p.iter_mut().zip(a) {
        *x = a
            .as_f64()
            .with_context(|| format!("{name}: coordinate is not a number"))?;
    }
    Ok(p)
}

fn class_name(c: PairClass) -> &'static str {
    match c {
        PairClass::Regular => "regular",
        PairClass::Rigid => "rigid",
        PairClass::Singular => "singular",
    }
}

/// Evaluates one vector with this implementation.
///
/// # Errors
/// If its kind is unknown or its input is malformed.
pub fn evaluate(v: &Value) -> anyhow::Result<Evaluation> {
    let id = v["id"].as_str().unwrap_or("").to_owned();
    let kind = v["kind"].as_str().context("no \"kind\"")?.to_owned();
    let input = &v["input"];
    let eps = match input.get("eps") {
        None => dgli::EPS,
        Some(e) => e
            .as_f64()
            .filter(|e| e.is_finite() && *e > 0.0)
            .with_context(|| {
                format!("input.eps: expected a positive number of metres, found {e}")
            })?,
    };
    let fd = Method::ForwardDifference { eps };
    let computed = match kind.as_str() {
        "segment_pair" => {
            let [a, b, c, d] = ["A", "B", "C", "D"].map(|k| point(&input[k], k));
            let (a, b, c, d) = (a?, b?, c?, d?);
            json!({
                "class": class_name(dgli::pair_class(a, b, c, d)),
                "gli": number(dgli::gli(a, b, c, d)),
                "gli_normalized": number(dgli::gli_normalized(a, b, c, d)),
                "dgli_fd": number(dgli::dgli_pair(a, b, c, d, fd)),
                "dgli_analytic": number(dgli::dgli_pair(a, b, c, d, Method::Analytic)),
                "dgli_public_compat": number(dgli::dgli_pair(a, b, c, d, Method::Legacy)),
            })
        }
        "grid" => {
            let n = input["n"]
                .as_u64()
                .and_then(|n| usize::try_from(n).ok())
                .filter(|n| n.checked_mul(*n).is_some())
                .context("grid: \"n\" is not a count")?;
            let positions = input["positions"]
                .as_array()
                .context("grid: no \"positions\" array")?
                .iter()
                .enumerate()
                .map(|(p, x)| point(x, &format!("positions[{p}]")))
                .collect::<anyhow::Result<Vec<_>>>()?;
            if positions.len() != n * n {
                anyhow::bail!(
                    "grid: {} positions for n = {n} (expected n*n = {})",
                    positions.len(),
                    n * n
                );
            }
            let segments = Border::grid(n, n)
                .and_then(|b| b.segments(1))
                .with_context(|| format!("grid n = {n}"))?;
            let coords_fd = dgli::coords(&positions, &segments, fd);
            let coords_analytic = dgli::coords(&positions, &segments, Method::Analytic);
            let max_diff = coords_fd
                .iter()
                .zip(&coords_analytic)
                .map(|(a, b)| (a - b).abs())
                .filter(|d| !d.is_nan())
                .fold(0.0, f64::max);
            json!({
                "segments": segments.to_vec(),
                "coords_fd": coords_fd.iter().map(|&x| number(x)).collect::<Vec<_>>(),
                "coords_analytic": coords_analytic.iter().map(|&x| number(x)).collect::<Vec<_>>(),
                "max_abs_fd_minus_analytic": number(max_diff),
            })
        }
        other => anyhow::bail!("unknown vector kind {other:?}"),
    };
    let mismatches = v
        .get("expected")
        .filter(|e| e.is_object())
        .map(|e| compare(&computed, e, &v["tolerance"]));
    Ok(Evaluation {
        id,
        kind,
        computed,
        mismatches,
    })
}

/// The fields of `expected` that `computed` misses, as readable lines.
fn compare(computed: &Value, expected: &Value, tolerance: &Value) -> Vec<String> {
    let tol = |which: &str| {
        let t = &tolerance[which];
        (
            t["atol"].as_f64().unwrap_or(0.0),
            t["rtol"].as_f64().unwrap_or(0.0),
        )
    };
    let (gli_tol, dgli_tol) = (tol("gli"), tol("dgli"));
    let mut out = Vec::new();
    let Some(fields) = expected.as_object() else {
        return out;
    };
    for (name, want) in fields {
        let got = &computed[name.as_str()];
        let (atol, rtol) = match name.as_str() {
            "gli" => gli_tol,
            // The normalised GLI is Ω / 4π: the same relative, a 4π smaller absolute error.
            "gli_normalized" => (gli_tol.0 / (4.0 * std::f64::consts::PI), gli_tol.1),
            _ => dgli_tol,
        };
        let close = |g: &Value, w: &Value| match (g, w) {
            (Value::Number(_) | Value::Null, Value::Number(_) | Value::Null) => {
                let (g, w) = (value_f64(g), value_f64(w));
                if w.is_nan() {
                    g.is_nan()
                } else {
                    (g - w).abs() <= atol + rtol * w.abs()
                }
            }
            (g, w) => g == w,
        };
        let ok = match (got, want) {
            (Value::Array(g), Value::Array(w)) if name != "segments" => {
                g.len() == w.len() && g.iter().zip(w).all(|(g, w)| close(g, w))
            }
            (g, w) => close(g, w),
        };
        if !ok {
            out.push(format!("{name}: got {got}, expected {want}"));
        }
    }
    out
}

/// `{"format", "count", "vectors": [...]}` with the computed values.
pub fn render_json(file: &Value, evaluations: &[Evaluation]) -> anyhow::Result<String> {
    let vectors: Vec<Value> = evaluations
        .iter()
        .map(|e| {
            json!({
                "id": e.id,
                "kind": e.kind,
                "computed": e.computed,
                "within_tolerance": e.mismatches.as_ref().map(Vec::is_empty),
            })
        })
        .collect();
    let out = json!({
        "format": file["format"],
        "implementation": dataset::writer_version(),
        "count": vectors.len(),
        "vectors": vectors,
    });
    Ok(serde_json::to_string_pretty(&out)? + "\n")
}

/// One line per vector (ok / FAIL / computed), then a count.
pub fn render_text(evaluations: &[Evaluation]) -> String {
    let mut s = String::new();
    let mut failed = 0;
    for e in evaluations {
        match &e.mismatches {
            Some(m) if m.is_empty() => {
                let _ = writeln!(s, "ok        {} ({})", e.id, e.kind);
            }
            Some(m) => {
                failed += 1;
                let _ = writeln!(s, "FAIL      {} ({})", e.id, e.kind);
                for line in m {
                    let _ = writeln!(s, "  {line}");
                }
            }
            None => {
                let _ = writeln!(s, "computed  {} ({}): {}", e.id, e.kind, e.computed);
            }
        }
    }
    let _ = writeln!(
        s,
        "{} vectors, {failed} outside tolerance",
        evaluations.len()
    );
    s
}
