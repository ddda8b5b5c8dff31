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
    let (found, mut results) = super::inspect_inputs(
        ctx,
        &args.inputs,
        args.mode,
        args.layout.as_deref(),
        args.max_problems,
        "validating",
    )?;
    verify_mcap_chunks(&found.files, &mut results);
    let names: Vec<String> = found
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    let text = if args.json {
        render_json(&names, &results)?
    } else {
        render_text(&names, &results) + &super::render_pairs(&found, &results)
    };
    print(&text)?;
    Ok(if results.iter().all(Inspection::is_valid) {
        Outcome::Success
    } else {
        Outcome::Invalid
    })
}

/// Reading an MCAP file checks its CRCs, summary and the chunks that hold frames;
/// validating also decompresses and checks every other chunk (the visual channels).
fn verify_mcap_chunks(files: &[PathBuf], results: &mut [Inspection]) {
    use rayon::prelude::*;
    files
        .par_iter()
        .zip(results.par_iter_mut())
        .filter(|(f, r)| {
            r.is_valid() && dataset::Format::from_path(f).is_ok_and(|x| x == dataset::Format::Mcap)
        })
        .for_each(|(f, r)| {
            let checked = dataset::McapIndexedReader::open(f, dataset::ReadOptions::default())
                .and_then(|m| m.verify());
            if let Err(e) = checked {
                r.problems.push(e);
            }
        });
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
                "identity": r.identity.map(|i| i.digest_hex()),
            })
        })
        .collect();
    Ok(serde_json::to_string_pretty(&items)? + "\n")
}
