//! `clothtool segment REC...`: the released intervals and manipulations of a recording
//! after cleaning, with times, grasp codes and ground-truth labels (domain notes §4.4,
//! §4.5).

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::Context as _;
use dataset::{CleaningOptions, GroundTruth, GroundTruthOptions};

use super::args::ModeArg;
use super::graph::RegistryArgs;
use super::{Context, Outcome, print};

/// The cleaning and frame-selection options shared by `segment` and `label`.
#[derive(Debug, Clone, clap::Args)]
pub struct GroundTruthArgs {
    /// A grasp lasting less than this is a correction and is removed, seconds.
    #[arg(long, default_value_t = CleaningOptions::default().min_grasp_s, value_name = "S")]
    pub min_grasp: f64,
    /// A grasp whose grasped points all move less than this fraction of the cloth's
    /// shorter side is a correction and is removed.
    #[arg(long, default_value_t = CleaningOptions::default().min_travel, value_name = "FRACTION")]
    pub min_travel: f64,
    /// A released frame whose particles all moved less than this from the previous kept
    /// frame is dropped, metres.
    #[arg(long, default_value_t = GroundTruthOptions::default().still_m, value_name = "M")]
    pub still: f64,
    /// Frames kept in the flat interval (the graph's start label), evenly spaced.
    #[arg(long, default_value_t = GroundTruthOptions::default().flat_frames, value_name = "N")]
    pub flat_frames: usize,
}

impl GroundTruthArgs {
    /// The options, checked.
    pub fn options(&self) -> anyhow::Result<GroundTruthOptions> {
        for (name, v) in [
            ("--min-grasp", self.min_grasp),
            ("--min-travel", self.min_travel),
            ("--still", self.still),
        ] {
            anyhow::ensure!(
                v.is_finite() && v >= 0.0,
                "{name} {v}: must be a non-negative number"
            );
        }
        Ok(GroundTruthOptions {
            cleaning: CleaningOptions {
                min_grasp_s: self.min_grasp,
                min_travel: self.min_travel,
            },
            still_m: self.still,
            flat_frames: self.flat_frames,
        })
    }
}

#[derive(Debug, clap::Args)]
pub struct SegmentArgs {
    /// Recording files or directories (searched recursively for .xml and .mcap).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Print JSON (one object per file) instead of text.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub ground_truth: GroundTruthArgs,
    /// How to read XML files.
    #[arg(long, value_enum, default_value_t)]
    pub mode: ModeArg,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

pub fn run(ctx: &Context, args: SegmentArgs) -> anyhow::Result<Outcome> {
    let opts = args.ground_truth.options()?;
    let registry = args.registry.load()?;
    let found = super::recordings(ctx, &args.inputs, args.mode, false)?;
    anyhow::ensure!(
        !found.files.is_empty(),
        "no .xml or .mcap recordings found in the given inputs"
    );
    let read = super::args::read_options(args.mode, None)?;
    let mut results = Vec::new();
    for f in &found.files {
        let gt = dataset::ground_truth(f, &read, &registry, &opts)
            .with_context(|| format!("segmenting {}", f.display()))?;
        results.push((f.display().to_string(), gt));
    }
    let text = if args.json {
        render_json(&results)
    } else {
        render_text(&results)
    };
    print(&text)?;
    Ok(Outcome::Success)
}

fn span(start: u32, end: u32, start_ns: u64, end_ns: u64) -> String {
    let times = format!(
        "{:.2}..{:.2} s",
        start_ns as f64 * 1e-9,
        end_ns as f64 * 1e-9
    );
    format!("frames {start:>5}..{end:<5}  {times:<17}")
}

/// Per file: the intended path, then one line per released interval, manipulation and
/// removed correction in time order, then the verdict.
pub fn render_text(results: &[(String, GroundTruth)]) -> String {
    let mut s = String::new();
    for (file, gt) in results {
        let _ = writeln!(s, "{file}");
        match &gt.intended {
            Some(p) => {
                let codes = if p.codes.is_empty() {
                    String::new()
                } else {
                    format!(", codes {}", p.codes.join("_"))
                };
                let _ = writeln!(
                    s,
                    "  path        {} ({}{codes})",
                    p.path.join(" -> "),
                    p.source.as_str()
                );
            }
            None => {
                let _ = writeln!(s, "  path        ?");
            }
        }
        // (start frame, line) for every row, sorted by start.
        let mut rows: Vec<(u32, String)> = Vec::new();
        for (k, r) in gt.released.iter().enumerate() {
            let i = &r.interval;
            let label = r.label.as_deref().unwrap_or("-");
            let kept = if r.label.is_some() {
                format!("  {} frames kept", r.kept_frames)
            } else {
                String::new()
            };
            rows.push((
                i.start_frame,
                format!(
                    "  released {k:>2} {}  {label}{kept}",
                    span(i.start_frame, i.end_frame, i.start_ns, i.end_ns)
                ),
            ));
        }
        for (k, m) in gt.manipulations.iter().enumerate() {
            let i = &m.manipulation.interval;
            let intended = gt
                .intended
                .as_ref()
                .and_then(|p| p.codes.get(k))
                .map(|c| format!(" (intended {c})"))
                .unwrap_or_default();
            rows.push((
                i.start_frame,
                format!(
                    "  grasp    {k:>2} {}  {}{intended}  {}  {:.2} s, {:.1} cm",
                    span(i.start_frame, i.end_frame, i.start_ns, i.end_ns),
                    m.code.as_deref().unwrap_or("?"),
                    m.held.join(" "),
                    m.manipulation.duration_s,
                    m.manipulation.travel_m * 100.0
                ),
            ));
        }
        for c in &gt.corrections {
            let i = &c.manipulation.interval;
            rows.push((
                i.start_frame,
                format!(
                    "  removed     {}  correction: {}",
                    span(i.start_frame, i.end_frame, i.start_ns, i.end_ns),
                    c.reason
                ),
            ));
        }
        rows.sort_by_key(|(start, _)| *start);
        for (_, line) in rows {
            let _ = writeln!(s, "{line}");
        }
        match &gt.exclusion {
            None => {
                let _ = writeln!(
                    s,
                    "  follows its path: {} manipulation{}, {} correction{} removed, {} labelled frames",
                    gt.manipulations.len(),
                    if gt.manipulations.len() == 1 { "" } else { "s" },
                    gt.corrections.len(),
                    if gt.corrections.len() == 1 { "" } else { "s" },
                    gt.frames.len()
                );
            }
            Some(e) => {
                let _ = writeln!(s, "  excluded: {e}");
            }
        }
    }
    s
}

/// `[{file, follows_path, ...GroundTruth without the frame list}]`.
pub fn render_json(results: &[(String, GroundTruth)]) -> String {
    let v: Vec<serde_json::Value> = results
        .iter()
        .map(|(file, gt)| {
            let exclusion = gt.exclusion.as_ref().map(|e| {
                let mut v = serde_json::to_value(e).expect("exclusions serialise");
                v["message"] = e.to_string().into();
                v
            });
            let corrections: Vec<serde_json::Value> = gt
                .corrections
                .iter()
                .map(|c| {
                    let mut v = serde_json::to_value(c).expect("corrections serialise");
                    v["message"] = c.reason.to_string().into();
                    v
                })
                .collect();
            serde_json::json!({
                "file": file,
                "frames_read": gt.frames_read,
                "follows_path": gt.follows_path(),
                "intended": gt.intended,
                "released": gt.released,
                "manipulations": gt.manipulations,
                "corrections": corrections,
                "exclusion": exclusion,
                "labelled_frames": gt.frames.iter().map(|f| f.frame).collect::<Vec<_>>(),
            })
        })
        .collect();
    serde_json::to_string_pretty(&v).expect("json values serialise") + "\n"
}
