//! `clothtool validate`: every problem of every file, exit code 1 if any.

use std::fmt::Write as _;

use std::path::PathBuf;

use clothtool::inspect::Inspection;

use super::args::ModeArg;
use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct ValidateArgs {
    /// Recording files or directories (searched recursively for .xml and .mcap).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// How to read XML files.
    #[arg(long, value_enum, default_value_t)]
    pub mode: ModeArg,
    /// Layout profile (TOML, see layouts/) saying where each field of a positional XML
    /// file lives; without it the layout is guessed.
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
    /// Most problems listed per file (the rest are counted).
    #[arg(long, default_value_t = 100)]
    pub max_problems: usize,
}

pub fn run(ctx: &Context, args: ValidateArgs) -> anyhow::Result<Outcome> {
    let (files, results) = super::inspect_inputs(
        ctx,
        &args.inputs,
        args.mode,
        args.layout.as_deref(),
        args.max_problems,
        "validating",
    )?;
    let names: Vec<String> = files.iter().map(|f| f.display().to_string()).collect();
    let text = if args.json {
        render_json(&names, &results)?
    } else {
        render_text(&names, &results)
    };
    print(&text)?;
    Ok(if results.iter().all(Inspection::is_valid) {
        Outcome::Success
    } else {
        Outcome::Invalid
    })
}

/// One line per valid file, the file then one line per problem for invalid ones.
pub fn render_text(names: &[String], results: &[Inspection]) -> String {
    let mut s = String::new();
    let mut invalid = 0;
    for (name, r) in names.iter().zip(results) {
        let frames = r.info.as_ref().map_or(0, |i| i.frames);
        if r.is_valid() {
            let _ = writeln!(s, "ok       {name} ({frames} frames)");
            continue;
        }
        invalid += 1;
        let _ = writeln!(s, "INVALID  {name}");
        for p in &r.problems {
            let _ = writeln!(s, "  {p}");
        }
        if r.more_problems > 0 {
            let _ = writeln!(s, "  ... and {} more problems", r.more_problems);
        }
    }
    let _ = writeln!(s, "{} files, {invalid} invalid", names.len());
    s
}

fn render_json(names: &[String], results: &[Inspection]) -> anyhow::Result<String> {
    let items: Vec<serde_json::Value> = names
        .iter()
        .zip(results)
        .map(|(name, r)| {
            serde_json::json!({
                "path": name,
                "valid": r.is_valid(),
                "frames": r.info.as_ref().map_or(0, |i| i.frames),
                "problems": r.problems.iter().map(ToString::to_string).collect::<Vec<_>>(),
                "more_problems": r.more_problems,
            })
        })
        .collect();
    Ok(serde_json::to_string_pretty(&items)? + "\n")
}
