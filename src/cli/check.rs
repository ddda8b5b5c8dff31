//! `clothtool check REC...`: per released interval, the intended label, the measured
//! signature and whether it was reached (issue 12 §3).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::state_check::{IntervalCheck, StateCheckOptions, check_recording};

use super::args::ModeArg;
use super::graph::RegistryArgs;
use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// Recording files or directories (searched recursively for .xml and .mcap).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Print JSON (one object per file) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Largest footprint difference (area / L²) from a signature.
    #[arg(long, default_value_t = StateCheckOptions::default().footprint_tolerance)]
    pub footprint_tolerance: f32,
    /// Largest relative aspect-ratio difference from a signature.
    #[arg(long, default_value_t = StateCheckOptions::default().aspect_tolerance)]
    pub aspect_tolerance: f32,
    /// Outline corners may differ from a signature's by this many.
    #[arg(long, default_value_t = StateCheckOptions::default().outline_slack)]
    pub outline_slack: u32,
    /// How to read XML files.
    #[arg(long, value_enum, default_value_t)]
    pub mode: ModeArg,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

pub fn run(ctx: &Context, args: CheckArgs) -> anyhow::Result<Outcome> {
    let registry = args.registry.load()?;
    let found = super::recordings(ctx, &args.inputs, args.mode, false)?;
    anyhow::ensure!(
        !found.files.is_empty(),
        "no .xml or .mcap recordings found in the given inputs"
    );
    let read = super::args::read_options(args.mode, None)?;
    let opts = StateCheckOptions {
        footprint_tolerance: args.footprint_tolerance,
        aspect_tolerance: args.aspect_tolerance,
        outline_slack: args.outline_slack,
        ..StateCheckOptions::default()
    };
    let mut results = Vec::new();
    for f in &found.files {
        let checks = check_recording(f, &read, &registry, &opts)
            .with_context(|| format!("checking {}", f.display()))?;
        results.push((f.display().to_string(), checks));
    }
    let missed = results
        .iter()
        .any(|(_, c)| c.iter().any(|i| i.reached == Some(false)));
    let text = if args.json {
        render_json(&results)
    } else {
        render_text(&results)
    };
    print(&text)?;
    Ok(if missed {
        Outcome::Invalid
    } else {
        Outcome::Success
    })
}

/// Per file a header line, then one line per released interval.
pub fn render_text(results: &[(String, Vec<IntervalCheck>)]) -> String {
    let mut s = String::new();
    for (file, checks) in results {
        let _ = writeln!(s, "{file}");
        for c in checks {
            let m = &c.measured;
            let verdict = match c.reached {
                Some(true) => "reached",
                Some(false) => "NOT reached",
                None => "-",
            };
            let _ = writeln!(
                s,
                "  {:>2}  frame {:>5}  {:<7}  footprint {:.2}  outline {}  aspect {:.2}  layers {}  {verdict}{}",
                c.interval,
                c.frame,
                c.intended.as_deref().unwrap_or("?"),
                m.footprint,
                m.outline_vertices,
                m.aspect,
                m.max_layers,
                if c.note.is_empty() {
                    String::new()
                } else {
                    format!(": {}", c.note)
                }
            );
        }
    }
    s
}

/// `[{file, intervals: [IntervalCheck]}]`.
pub fn render_json(results: &[(String, Vec<IntervalCheck>)]) -> String {
    let v: Vec<serde_json::Value> = results
        .iter()
        .map(|(file, checks)| serde_json::json!({"file": file, "intervals": checks}))
        .collect();
    serde_json::to_string_pretty(&v).expect("json values serialise") + "\n"
}
