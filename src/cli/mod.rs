//! Command implementations. Each command is `run(ctx, args) -> anyhow::Result<Outcome>`
//! and prints through pure `render_*` functions.

pub mod args;
mod check;
mod convert;
mod demo;
mod dgli;
mod extract_dgli;
mod generate;
mod graph;
mod info;
mod label;
mod layout;
mod limits;
pub mod record;
mod render;
mod segment;
mod serve;
mod simulate;
mod trace;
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
    /// Read both copies of recordings stored in two formats (`--all-formats`).
    pub all_formats: bool,
}

pub fn run(args: Args) -> anyhow::Result<Outcome> {
    let ctx = Context {
        progress: !args.quiet && std::io::stderr().is_terminal(),
        all_formats: args.all_formats,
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
        Command::Simulate(a) => simulate::run(&ctx, *a),
        Command::Render(a) => render::run(&ctx, a),
        Command::Layout(a) => layout::run(&ctx, a),
        Command::Trace(a) => trace::run(&ctx, a),
        Command::Graph(a) => graph::run(&ctx, a),
        Command::Check(a) => check::run(&ctx, a),
        Command::Segment(a) => segment::run(&ctx, a),
        Command::Label(a) => label::run(&ctx, a),
        Command::Serve(a) => serve::run(&ctx, a),
        Command::Generate(a) => generate::run(&ctx, a),
        Command::Record(a) => record::run(&ctx, a),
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

/// Notes of one kind printed before they are counted instead.
const NOTES_SHOWN: usize = 10;

/// The recordings under `inputs` to read (`clothtool::files::expand`: a recording stored
/// as XML and MCAP is read once unless `--all-formats`), its notes printed on stderr.
///
/// `every_file` lists every file whatever `--all-formats` says (`info`, `validate`: they
/// check files, not recordings), pairing same-named copies without comparing them.
pub fn recordings(
    ctx: &Context,
    inputs: &[std::path::PathBuf],
    mode: args::ModeArg,
    every_file: bool,
) -> anyhow::Result<clothtool::files::Expansion> {
    use anyhow::Context as _;
    let opts = clothtool::files::ExpandOptions {
        all_formats: ctx.all_formats || every_file,
        read: dataset::ReadOptions {
            mode: mode.into(),
            ..dataset::ReadOptions::default()
        },
    };
    let found = clothtool::files::expand(inputs, &opts).context("listing inputs")?;
    eprint!("{}", render_notes(&found));
    Ok(found)
}

/// The expansion's notes, one `note: ` line each, the first [`NOTES_SHOWN`] in full.
pub fn render_notes(found: &clothtool::files::Expansion) -> String {
    use std::fmt::Write as _;
    let notes = found.notes();
    let mut s = String::new();
    for n in notes.iter().take(NOTES_SHOWN) {
        let _ = writeln!(s, "note: {n}");
    }
    if notes.len() > NOTES_SHOWN {
        let _ = writeln!(
            s,
            "note: ... and {} more like these",
            notes.len() - NOTES_SHOWN
        );
    }
    match found.skipped_copies() {
        0 => {}
        n => {
            let _ = writeln!(
                s,
                "note: {n} XML {} of MCAP recordings skipped; --all-formats reads both",
                if n == 1 { "copy" } else { "copies" }
            );
        }
    }
    s
}

/// Inspects every recording under `inputs` in parallel (input order kept), with a
/// progress bar; `max_problems` per file. Every file is inspected, copies included;
/// the expansion's pairs say which files share a name.
pub fn inspect_inputs(
    ctx: &Context,
    inputs: &[std::path::PathBuf],
    mode: args::ModeArg,
    layout: Option<&std::path::Path>,
    max_problems: usize,
    what: &str,
) -> anyhow::Result<(
    clothtool::files::Expansion,
    Vec<clothtool::inspect::Inspection>,
)> {
    use rayon::prelude::*;
    let found = recordings(ctx, inputs, mode, true)?;
    let files = &found.files;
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
    Ok((found, results))
}

/// How the copies of each same-named XML/MCAP pair compare, from their inspections:
/// `info` and `validate` of a folder list these.
pub fn render_pairs(
    found: &clothtool::files::Expansion,
    results: &[clothtool::inspect::Inspection],
) -> String {
    use std::fmt::Write as _;
    let index = |p: &std::path::Path| found.files.iter().position(|f| f == p);
    let mut s = String::new();
    for pair in &found.pairs {
        let id = |p: &std::path::Path| index(p).and_then(|i| results[i].identity);
        let verdict = match (id(&pair.xml), id(&pair.mcap)) {
            (Some(a), Some(b)) if a == b => format!("the same recording ({a})"),
            (Some(_), Some(_)) => "different recordings".to_owned(),
            _ => "not compared (a copy is invalid)".to_owned(),
        };
        let _ = writeln!(
            s,
            "pair     {} + {}: {verdict}",
            pair.xml.display(),
            pair.mcap.display()
        );
    }
    s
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
