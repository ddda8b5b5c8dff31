//! `clothtool convert IN OUT`: XML <-> MCAP, file to file or directory to directory.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use dataset::{Format, ReadOptions, WriteSummary};
use rayon::prelude::*;

use super::args::ModeArg;
use super::{Context, Outcome, bar, print};

/// Output format of `--to`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// XML format v1.
    Xml,
    /// MCAP (Foxglove-ready, lossless).
    Mcap,
}

impl From<FormatArg> for Format {
    fn from(f: FormatArg) -> Self {
        match f {
            FormatArg::Xml => Format::Xml,
            FormatArg::Mcap => Format::Mcap,
        }
    }
}

#[derive(Debug, clap::Args)]
pub struct ConvertArgs {
    /// A recording (.xml or .mcap) or a directory, searched recursively.
    pub input: PathBuf,
    /// The output file (its extension picks the format) or, for a directory input, the
    /// output directory (relative paths are mirrored, extensions changed).
    pub output: PathBuf,
    /// Format to write for directory inputs (default: each file's other format).
    #[arg(long, value_enum)]
    pub to: Option<FormatArg>,
    /// How to read XML files.
    #[arg(long, value_enum, default_value_t)]
    pub mode: ModeArg,
    /// Layout profile (TOML, see layouts/) saying where each field of a positional XML
    /// file lives; without it the layout is guessed.
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
}

fn extension(f: Format) -> &'static str {
    match f {
        Format::Mcap => "mcap",
        _ => "xml",
    }
}

fn other(f: Format) -> Format {
    match f {
        Format::Xml => Format::Mcap,
        _ => Format::Xml,
    }
}

/// The (input, output) pairs of one invocation, checked by the output guard before any
/// work starts: no output is an input (however spelled), no two inputs share an output.
fn plan(ctx: &Context, args: &ConvertArgs) -> anyhow::Result<Vec<(PathBuf, PathBuf)>> {
    use clothtool::guard::{self, Role};
    let meta = std::fs::metadata(&args.input)
        .with_context(|| format!("reading {}", args.input.display()))?;
    if !meta.is_dir() {
        if let Some(kind) = dataset::special_file_kind(&meta.file_type()) {
            anyhow::bail!(
                "{}: a {kind}, not a regular file (recordings are read from files)",
                args.input.display()
            );
        }
        let in_format = Format::from_path(&args.input)?;
        let out = if args.output.is_dir() {
            let to = args.to.map_or(other(in_format), Format::from);
            let name = args.input.file_name().unwrap_or_default();
            args.output
                .join(Path::new(name).with_extension(extension(to)))
        } else {
            Format::from_path(&args.output)
                .with_context(|| format!("output {}", args.output.display()))?;
            args.output.clone()
        };
        guard::check_outputs(
            &[Role::new("INPUT", &args.input)],
            &[Role::new("OUTPUT", &out)],
        )?;
        return Ok(vec![(args.input.clone(), out)]);
    }
    if args.output.exists() && !args.output.is_dir() {
        anyhow::bail!(
            "{} is a directory but the output {} is not",
            args.input.display(),
            args.output.display()
        );
    }
    // Every file in the tree first: an output directory inside the input tree holds
    // earlier outputs, which are not inputs (and must not stand in for one as its copy).
    let every = clothtool::files::expand(
        std::slice::from_ref(&args.input),
        &clothtool::files::ExpandOptions {
            all_formats: true,
            ..clothtool::files::ExpandOptions::default()
        },
    )
    .context("listing inputs")?;
    eprint!("{}", super::render_notes(&every));
    let mut found = every.files;
    if guard::strictly_inside(&args.output, &args.input) {
        found.retain(|f| !guard::strictly_inside(f, &args.output));
    }
    if found.is_empty() {
        anyhow::bail!(
            "no .xml or .mcap recordings found in {}",
            args.input.display()
        );
    }
    // Then a recording stored twice is converted once (unless --all-formats).
    let files = super::recordings(ctx, &found, args.mode, false)?.files;
    let mut out = Vec::with_capacity(files.len());
    for f in files {
        let in_format = Format::from_path(&f)?;
        let to = args.to.map_or(other(in_format), Format::from);
        let rel = f.strip_prefix(&args.input).unwrap_or(&f);
        out.push((
            f.clone(),
            args.output.join(rel).with_extension(extension(to)),
        ));
    }
    // A skipped copy is still an input: converting in place must not overwrite it.
    guard::check_jobs_beside(&out, &found)?;
    Ok(out)
}

/// Converts one file, streaming frame by frame; the output appears atomically.
pub fn convert_file(
    input: &Path,
    output: &Path,
    opts: &ReadOptions,
) -> anyhow::Result<WriteSummary> {
    if clothtool::guard::same_file(input, output) {
        anyhow::bail!("{}: input and output are the same file", input.display());
    }
    // Nothing is lost: frame children no field maps to go along as opaque XML.
    let opts = ReadOptions {
        keep_unmapped: true,
        ..opts.clone()
    };
    let mut src = dataset::open(input, &opts)?;
    if let Some(dir) = output.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let mut w = dataset::RecordingWriter::create(output, src.header())?;
    for f in src.by_ref() {
        w.write_frame(&f?)?;
    }
    Ok(w.finish()?)
}

/// One line per converted file plus a total; the failures are listed by `run` on stderr.
pub fn render_text(done: &[(PathBuf, PathBuf, WriteSummary, u64)], failed: usize) -> String {
    let mut text = String::new();
    let (mut bytes_in, mut bytes_out) = (0u64, 0u64);
    for (i, o, s, in_len) in done {
        text.push_str(&format!(
            "{} -> {}: {} frames, {} -> {} bytes\n",
            i.display(),
            o.display(),
            s.frames,
            in_len,
            s.bytes
        ));
        bytes_in += in_len;
        bytes_out += s.bytes;
    }
    text.push_str(&format!(
        "converted {} file(s), {bytes_in} -> {bytes_out} bytes; {failed} failed\n",
        done.len()
    ));
    text
}

pub fn run(ctx: &Context, args: ConvertArgs) -> anyhow::Result<Outcome> {
    let jobs = plan(ctx, &args)?;
    if jobs.is_empty() {
        anyhow::bail!(
            "no .xml or .mcap recordings found in {}",
            args.input.display()
        );
    }
    let opts = super::args::read_options(args.mode, args.layout.as_deref())?;
    let pb = bar(ctx, jobs.len() as u64, "converting");
    let results: Vec<_> = jobs
        .par_iter()
        .map(|(i, o)| {
            let r = convert_file(i, o, &opts)
                .with_context(|| format!("converting {} -> {}", i.display(), o.display()));
            pb.inc(1);
            r
        })
        .collect();
    pb.finish_and_clear();
    let mut done = Vec::new();
    let mut failed = 0;
    for ((i, o), r) in jobs.into_iter().zip(results) {
        match r {
            Ok(s) => {
                let in_len = std::fs::metadata(&i).map(|m| m.len()).unwrap_or(0);
                done.push((i, o, s, in_len));
            }
            Err(e) => {
                eprintln!("error: {e:#}");
                failed += 1;
            }
        }
    }
    print(&render_text(&done, failed))?;
    Ok(if failed > 0 {
        Outcome::Invalid
    } else {
        Outcome::Success
    })
}
