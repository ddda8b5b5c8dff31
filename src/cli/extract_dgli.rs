//! `clothtool extract-dgli`: dGLI features of every frame.

use super::{Context, Outcome};

/// Arguments of `clothtool extract-dgli` (not built yet).
#[derive(Debug, clap::Args)]
pub struct ExtractDgliArgs {
    /// Arguments are accepted but the command is not built yet.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    pub rest: Vec<String>,
}

pub fn run(_ctx: &Context, _args: ExtractDgliArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("`clothtool extract-dgli` is not built yet (issue 3)")
}
