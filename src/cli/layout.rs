//! `clothtool layout guess FILE`: proposes a layout profile for a positional XML file.

use std::path::PathBuf;

use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct LayoutArgs {
    #[command(subcommand)]
    pub command: LayoutCommand,
}

#[derive(Debug, clap::Subcommand)]
pub enum LayoutCommand {
    /// Inspect the first frames of FILE and print a proposed profile (TOML, with what
    /// was recognised and why as comments), to check, edit and pass as --layout.
    Guess {
        /// A positional XML recording.
        file: PathBuf,
    },
}

pub fn run(_ctx: &Context, args: LayoutArgs) -> anyhow::Result<Outcome> {
    match args.command {
        LayoutCommand::Guess { file } => {
            let g = dataset::layout::guess_layout(&file)?;
            print(&render_guess(&file.display().to_string(), &g))?;
            Ok(Outcome::Success)
        }
    }
}

/// The proposed profile, preceded by the reasons as TOML comments.
pub fn render_guess(file: &str, g: &dataset::layout::LayoutGuess) -> String {
    let mut s = format!(
        "# Layout proposed for {file} from its first {} frames at most.\n# What was recognised and why:\n",
        dataset::layout::GUESS_FRAMES
    );
    for r in &g.reasons {
        s.push_str(&format!("#   {r}\n"));
    }
    s.push('\n');
    s.push_str(&g.toml);
    s
}
