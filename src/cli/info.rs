//! `clothtool info`: a summary per recording.

use std::fmt::Write as _;

use std::path::PathBuf;

use clothtool::inspect::{Inspection, RecordingInfo};

use super::args::ModeArg;
use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct InfoArgs {
    /// Recording files or directories (searched recursively for .xml and .mcap).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Print JSON (one array with an object per file) instead of text.
    #[arg(long)]
    pub json: bool,
    /// How to read XML files.
    #[arg(long, value_enum, default_value_t)]
    pub mode: ModeArg,
    /// Layout profile (TOML, see layouts/) saying where each field of a positional XML
    /// file lives; without it the layout is guessed.
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
}

pub fn run(ctx: &Context, args: InfoArgs) -> anyhow::Result<Outcome> {
    let (found, results) = super::inspect_inputs(
        ctx,
        &args.inputs,
        args.mode,
        args.layout.as_deref(),
        1,
        "reading",
    )?;
    let failed = results.iter().any(|r| !r.is_valid());
    let text = if args.json {
        render_json(&results)?
    } else {
        render_text(&results) + &super::render_pairs(&found, &results)
    };
    print(&text)?;
    Ok(if failed {
        Outcome::Invalid
    } else {
        Outcome::Success
    })
}

fn render_json(results: &[Inspection]) -> anyhow::Result<String> {
    let items: Vec<serde_json::Value> = results
        .iter()
        .map(|r| {
            let mut v = match &r.info {
                Some(i) => serde_json::to_value(i).expect("info serialises"),
                None => serde_json::json!({}),
            };
            if let Some(e) = r.problems.first() {
                v["error"] = serde_json::Value::String(e.to_string());
            }
            v
        })
        .collect();
    Ok(serde_json::to_string_pretty(&items)? + "\n")
}

/// Human-readable summary of every file.
pub fn render_text(results: &[Inspection]) -> String {
    let mut s = String::new();
    for r in results {
        if let Some(i) = &r.info {
            render_one(&mut s, i);
        }
        if let Some(e) = r.problems.first() {
            let _ = writeln!(s, "  error: {e}");
        }
        s.push('\n');
    }
    s
}

fn render_one(s: &mut String, i: &RecordingInfo) {
    let _ = writeln!(s, "{}", i.path);
    let _ = writeln!(s, "  format     {} ({})", i.format, human_bytes(i.bytes));
    let _ = writeln!(
        s,
        "  frames     {} over {:.1} s (nominal {} Hz)",
        i.frames, i.duration_s, i.sample_rate_hz
    );
    let grid = if i.grid[0] > 0 {
        format!("{} x {} grid, ", i.grid[0], i.grid[1])
    } else {
        String::new()
    };
    let _ = writeln!(
        s,
        "  cloth      {} particles, {grid}{} x {} m",
        i.particles, i.size_m[0], i.size_m[1]
    );
    if !i.sequence.is_empty() || !i.path_labels.is_empty() {
        let _ = writeln!(
            s,
            "  task       {} ({})",
            i.sequence,
            i.path_labels.join(" -> ")
        );
    }
    let _ = writeln!(
        s,
        "  intervals  {} grasped, {} released",
        i.grasp_intervals.len(),
        i.released_intervals
    );
    for g in &i.grasp_intervals {
        let _ = writeln!(
            s,
            "    frames {:>5}..{:<5} {:>7.2}..{:<7.2} s  {}",
            g.start_frame,
            g.end_frame,
            g.start_s,
            g.end_s,
            g.points.join(" ")
        );
    }
    for n in &i.notes {
        let _ = writeln!(s, "  note: {n}");
    }
}

fn human_bytes(b: u64) -> String {
    let b = b as f64;
    if b >= 1e9 {
        format!("{:.2} GB", b / 1e9)
    } else if b >= 1e6 {
        format!("{:.2} MB", b / 1e6)
    } else if b >= 1e3 {
        format!("{:.1} kB", b / 1e3)
    } else {
        format!("{b} B")
    }
}
