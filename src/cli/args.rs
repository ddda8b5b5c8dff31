//! Command-line arguments (clap derive).

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// clothtool: record, simulate and label cloth-manipulation demonstrations.
#[derive(Debug, Parser)]
#[command(name = "clothtool", version, about, long_about = None)]
pub struct Args {
    /// Worker threads for parallel jobs (default: all cores).
    #[arg(long, global = true)]
    pub threads: Option<usize>,
    /// No progress bars.
    #[arg(long, short, global = true)]
    pub quiet: bool,
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Summarise recordings: frames, duration, particles, grasp intervals, size.
    Info(InfoArgs),
    /// Check recordings frame by frame; exit code 1 if any file is invalid.
    Validate(ValidateArgs),
    /// Run the main job on built-in defaults and write its outputs to a folder.
    Demo(DemoArgs),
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
}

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
    /// Most problems listed per file (the rest are counted).
    #[arg(long, default_value_t = 100)]
    pub max_problems: usize,
}

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "clothtool-demo")]
    pub out: PathBuf,
}
