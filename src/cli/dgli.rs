//! `clothtool dgli`: evaluate a dGLI test-vector file (format `clothtool-dgli-vectors/1`)
//! with this implementation (the parsing and evaluation are [`clothtool::vectors`]).

use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::vectors::{evaluate_file, render_json, render_text};

use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct DgliArgs {
    /// Vector file (JSON, format clothtool-dgli-vectors/1).
    #[arg(long)]
    pub vectors: PathBuf,
    /// Print the computed values as JSON: {"format", "count", "vectors": [{"id", "kind",
    /// "computed": {same fields as "expected", null for NaN}, "within_tolerance"}]}.
    #[arg(long)]
    pub json: bool,
}

pub fn run(_ctx: &Context, args: DgliArgs) -> anyhow::Result<Outcome> {
    let path = &args.vectors;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading vector file {}", path.display()))?;
    let (file, evaluations) =
        evaluate_file(&text).with_context(|| format!("vector file {}", path.display()))?;
    let out = if args.json {
        render_json(&file, &evaluations)?
    } else {
        render_text(&evaluations)
    };
    print(&out)?;
    let failed = evaluations
        .iter()
        .any(|e| e.mismatches.as_ref().is_some_and(|m| !m.is_empty()));
    Ok(if failed {
        Outcome::Invalid
    } else {
        Outcome::Success
    })
}
