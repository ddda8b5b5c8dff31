//! `clothtool simulate`: simulate and record a scene.

use super::{Context, Outcome};

/// Arguments of `clothtool simulate` (not built yet).
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Arguments are accepted but the command is not built yet.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    pub rest: Vec<String>,
}

pub fn run(_ctx: &Context, _args: SimulateArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("`clothtool simulate` is not built yet (issue 4)")
}
