//! `clothtool convert`: XML <-> MCAP conversion.

use super::{Context, Outcome};

/// Arguments of `clothtool convert` (not built yet).
#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// Arguments are accepted but the command is not built yet.
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    pub rest: Vec<String>,
}

pub fn run(_ctx: &Context, _args: ConvertArgs) -> anyhow::Result<Outcome> {
    anyhow::bail!("`clothtool convert` is not built yet (issue 5)")
}
