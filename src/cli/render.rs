//! `clothtool render`: render a recording.

use super::{Context, Outcome};

/// Arguments of `clothtool render` (not built yet).
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Arguments are accepted but the command is not built yet.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    pub rest: Vec<String>,
}

pub fn run(_ctx: &Context, _args: RenderArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("`clothtool render` is not built yet (issue 4)")
}
