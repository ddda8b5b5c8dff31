//! `clothtool graph [--json]`: every manipulation sequence of the state graph (path and
//! grasp codes), from the registry files (`data/*.json` unless replaced).

use std::fmt::Write as _;
use std::path::PathBuf;

use dataset::{Registry, RegistryFiles, Sequence};

use super::{Context, Outcome, print};

/// The registry files, shared by every command that uses labels or the graph.
#[derive(Debug, Clone, clap::Args)]
pub struct RegistryArgs {
    /// Label registry (JSON; default: the built-in data/labels.json).
    #[arg(long, value_name = "FILE")]
    pub labels: Option<PathBuf>,
    /// Grasp-type registry (JSON; default: the built-in data/grasp_types.json).
    #[arg(long, value_name = "FILE")]
    pub grasp_types: Option<PathBuf>,
    /// State graph (JSON; default: the built-in data/graph.json).
    #[arg(long, value_name = "FILE")]
    pub graph: Option<PathBuf>,
}

impl RegistryArgs {
    /// Loads and checks the registry.
    pub fn load(&self) -> anyhow::Result<Registry> {
        Ok(Registry::load(&RegistryFiles {
            labels: self.labels.clone(),
            grasp_types: self.grasp_types.clone(),
            graph: self.graph.clone(),
        })?)
    }
}

#[derive(Debug, clap::Args)]
pub struct GraphArgs {
    /// Print JSON (start, terminals, and one object per sequence) instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

pub fn run(_ctx: &Context, args: GraphArgs) -> anyhow::Result<Outcome> {
    let reg = args.registry.load()?;
    let seqs = reg.sequences();
    let text = if args.json {
        render_json(&reg, &seqs)
    } else {
        render_text(&reg, &seqs)
    };
    print(&text)?;
    Ok(Outcome::Success)
}

/// A header line, then one line per sequence: number, codes, path.
pub fn render_text(reg: &Registry, seqs: &[Sequence]) -> String {
    let g = &reg.graph;
    let mut s = format!(
        "{} sequences from {} to {}\n",
        seqs.len(),
        g.start,
        g.terminals.join(", ")
    );
    if !g.status.is_empty() {
        let _ = writeln!(s, "graph: {}", g.status);
    }
    let width = seqs.iter().map(|q| q.code().len()).max().unwrap_or(0);
    for (i, q) in seqs.iter().enumerate() {
        let _ = writeln!(
            s,
            "{:02}  {:width$}  {}",
            i + 1,
            q.code(),
            q.path.join(" -> ")
        );
    }
    s
}

/// The same as JSON: `{start, terminals, status, sequences: [{number, code, codes,
/// grasps, path}]}`.
pub fn render_json(reg: &Registry, seqs: &[Sequence]) -> String {
    let list: Vec<serde_json::Value> = seqs
        .iter()
        .enumerate()
        .map(|(i, q)| {
            serde_json::json!({
                "number": i + 1,
                "code": q.code(),
                "codes": q.codes,
                "grasps": q.grasps,
                "path": q.path,
            })
        })
        .collect();
    let v = serde_json::json!({
        "start": reg.graph.start,
        "terminals": reg.graph.terminals,
        "status": reg.graph.status,
        "sequences": list,
    });
    serde_json::to_string_pretty(&v).expect("json values serialise") + "\n"
}
