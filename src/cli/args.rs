//! Command-line arguments (clap derive).

use clap::{Parser, Subcommand};

/// clothtool: record, simulate and label cloth-manipulation demonstrations.
#[derive(Debug, Parser)]
#[command(name = "clothtool", version, about, long_about = None)]
pub struct Args {
    /// Worker threads for parallel jobs (default: all cores).
    #[arg(long, global = true, value_parser = super::limits::threads)]
    pub threads: Option<usize>,
    /// No progress bars.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// Read both copies of a recording found as XML and MCAP with the same name (by
    /// default directory jobs read the MCAP copy only, and say which files they skipped).
    #[arg(long, global = true)]
    pub all_formats: bool,
    #[command(subcommand)]
    pub command: Command,
}

// Each command's argument struct lives in its own file, beside its `run`.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Summarise recordings: frames, duration, particles, grasp intervals, size.
    Info(super::info::InfoArgs),
    /// Check recordings frame by frame; exit code 1 if any file is invalid.
    Validate(super::validate::ValidateArgs),
    /// Run the main job on built-in defaults and write its outputs to a folder.
    Demo(super::demo::DemoArgs),
    /// Compute the 28 dGLI coordinates (or another representation) of every frame.
    #[command(name = "extract-dgli")]
    ExtractDgli(super::extract_dgli::ExtractDgliArgs),
    /// Evaluate a dGLI test-vector file with this implementation.
    Dgli(super::dgli::DgliArgs),
    /// Convert recordings between XML and MCAP.
    Convert(super::convert::ConvertArgs),
    /// Simulate a scene, optionally driven by a controller trace, and record it.
    // Boxed: its many options make it much larger than the other variants.
    Simulate(Box<super::simulate::SimulateArgs>),
    /// Render a recording to PNG frames or an animated GIF.
    Render(super::render::RenderArgs),
    /// Layout profiles of positional XML files (`layout guess FILE`).
    Layout(super::layout::LayoutArgs),
    /// Controller traces (`trace extract REC -o t.csv`: a recording's controllers).
    Trace(super::trace::TraceArgs),
    /// List every manipulation sequence of the state graph (path and grasp codes).
    Graph(super::graph::GraphArgs),
    /// Check that each released interval reached its intended label (footprint, outline,
    /// aspect, layers against the label signatures); exit code 1 if one did not.
    Check(super::check::CheckArgs),
    /// Released intervals and manipulations after removing corrections, with times, grasp
    /// codes and the ground-truth label of each interval.
    Segment(super::segment::SegmentArgs),
    /// Ground-truth labels of every kept frame of the recordings that follow their path,
    /// as a table joining extract-dgli's by (recording, frame).
    Label(super::label::LabelArgs),
    /// Live demonstrations in a browser (mouse or WebXR headset): the solver in real time,
    /// takes recorded as trace + recording.
    Serve(super::serve::ServeArgs),
    /// Human-like demonstrations of every sequence of the state graph, simulated closed
    /// loop: one recording each, a manifest and the state check's summary.
    Generate(super::generate::GenerateArgs),
    /// Record live controller input (SteamVR through OpenVR) into a trace, optionally
    /// simulated into a recording afterwards.
    Record(super::record::RecordArgs),
}

/// How to read the input files.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum ModeArg {
    /// Strict for clothtool files, positional for other XML.
    #[default]
    Auto,
    /// clothtool format v1 only.
    Strict,
    /// Positional layout of the public dataset (frames at root[2], vertices at frame[11][0][0]).
    Positional,
}

impl From<ModeArg> for dataset::ReadMode {
    fn from(m: ModeArg) -> Self {
        match m {
            ModeArg::Auto => dataset::ReadMode::Auto,
            ModeArg::Strict => dataset::ReadMode::Strict,
            ModeArg::Positional => dataset::ReadMode::Positional,
        }
    }
}

/// Read options from `--mode` and `--layout FILE` (the profile is read once here).
pub fn read_options(
    mode: ModeArg,
    layout: Option<&std::path::Path>,
) -> anyhow::Result<dataset::ReadOptions> {
    let layout = match layout {
        Some(p) => Some(std::sync::Arc::new(dataset::Layout::open(p)?)),
        None => None,
    };
    Ok(dataset::ReadOptions {
        mode: mode.into(),
        layout,
        ..dataset::ReadOptions::default()
    })
}
