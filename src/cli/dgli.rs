//! `clothtool dgli`: evaluate dGLI test vectors.

use super::{Context, Outcome};

/// Arguments of `clothtool dgli` (not built yet).
#[derive(Debug, clap::Args)]
pub struct DgliArgs {
    /// Arguments are accepted but the command is not built yet.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    pub rest: Vec<String>,
}

pub fn run(_ctx: &Context, _args: DgliArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("`clothtool dgli` is not built yet (issue 3)")
}
