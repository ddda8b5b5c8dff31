//! Command implementations. Each command is `run(ctx, args) -> anyhow::Result<Outcome>`
//! and prints through pure `render_*` functions.

pub mod args;
mod convert;
mod demo;
mod dgli;
mod extract_dgli;
mod info;
mod layout;
mod render;
mod simulate;
mod validate;

use std::io::{IsTerminal, Write};
use std::process::ExitCode;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use args::{Args, Command};

/// How a command ended; `main` maps it to the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Everything worked (exit 0).
    Success,
    /// The command ran but found invalid input (exit 1).
    Invalid,
    /// Finished, with warnings (exit 3).
    #[allow(dead_code)] // used by commands that skip diverged episodes
    Warnings,
}

impl Outcome {
    pub fn exit_code(self) -> ExitCode {
        match self {
            Outcome::Success => ExitCode::SUCCESS,
            Outcome::Invalid => ExitCode::from(1),
            Outcome::Warnings => ExitCode::from(3),
        }
    }
}

/// Shared settings of one invocation.
pub struct Context {
    /// Draw progress bars (stderr is a terminal and `--quiet` is off).
    pub progress: bool,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let ctx = Context {
        progress: !args.quiet && std::io::stderr().is_terminal(),
    };
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .map_err(|e| anyhow::anyhow!("--threads {n}: {e}"))?;
    }
    match args.command {
        Command::Info(a) => info::run(&ctx, a),
        Command::Validate(a) => validate::run(&ctx, a),
        Command::Demo(a) => demo::run(&ctx, a),
        Command::ExtractDgli(a) => extract_dgli::run(&ctx, a),
        Command::Dgli(a) => dgli::run(&ctx, a),
        Command::Convert(a) => convert::run(&ctx, a),
        Command::Simulate(a) => simulate::run(&ctx, a),
        Command::Render(a) => render::run(&ctx, a),
        Command::Layout(a) => layout::run(&ctx, a),
    }
}

/// Writes `text` to stdout; a closed pipe (`clothtool info | head`) is not an error.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) => Err(e.into()),
    }
}

pub fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// Inspects every recording under `inputs` in parallel (input order kept), with a
/// progress bar; `max_problems` per file.
pub fn inspect_inputs(
    ctx: &Context,
    inputs: &[std::path::PathBuf],
    mode: args::ModeArg,
    layout: Option<&std::path::Path>,
    max_problems: usize,
    what: &str,
) -> anyhow::Result<(Vec<std::path::PathBuf>, Vec<clothtool::inspect::Inspection>)> {
    use anyhow::Context as _;
    use rayon::prelude::*;
    let files = clothtool::files::collect_recordings(inputs).context("listing inputs")?;
    if files.is_empty() {
        anyhow::bail!("no .xml or .mcap recordings found in the given inputs");
    }
    let opts = args::read_options(mode, layout)?;
    let pb = bar(ctx, files.len() as u64, what);
    let results = files
        .par_iter()
        .map(|f| {
            let r = clothtool::inspect::inspect(f, &opts, max_problems.max(1), |_| {});
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    Ok((files, results))
}

/// A progress bar over `len` items (hidden unless progress is on and there is more than one).
pub fn bar(ctx: &Context, len: u64, what: &str) -> ProgressBar {
    if !ctx.progress || len < 2 {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::stderr());
    pb.set_style(
        ProgressStyle::with_template("{spinner} {msg} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
            .expect("static template is valid")
            .progress_chars("=> "),
    );
    pb.set_message(what.to_owned());
    pb
}
