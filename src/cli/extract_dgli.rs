//! `clothtool extract-dgli`: dGLI features (or another representation) of every frame of
//! many recordings, in one `.npy` or `.csv` table.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use clothtool::features::{self, ExtractOptions, FeatureTable, FileFailure, Representation};
use dgli::{ImageOptions, Method};

use super::args::ModeArg;
use super::{Context, Outcome, bar, print};

/// Output columns (both formats): recording, frame, time_s, grasp_state, then the features.
///
/// `recording` is the index of the file in the sorted input list, which is written beside
/// the table as `OUT.files.txt` (line k = recording k). `grasp_state` is 0 released, 1 held
/// by the left controller only, 2 by the right only, 3 by both.
///
/// `.npy`: one float64 matrix (NumPy format 1.0, C order) of shape (frames, 4 + width) with
/// those columns; `numpy.load(OUT)[:, 4:]` are the features. `.csv`: a header row
/// `recording,frame,time_s,grasp_state,d_1_0,d_2_0,...` (dGLI pair (i, j)), `b_0_x,...`
/// (border vertex m, x/y/z) or `px_0_0,...` (image pixel row, column); shortest round-trip
/// floats, NaN for undefined values. Parquet is not supported (the arrow/parquet crates
/// are too heavy for what they would add); convert the `.npy` with pandas or pyarrow.
#[derive(Debug, clap::Args)]
#[command(
    after_help = "Output columns: recording, frame, time_s, grasp_state, features. \
    .npy = one float64 matrix (frames, 4 + width); .csv = header row with column names. \
    recording = line of OUT.files.txt; grasp_state 0 released, 1 left only, 2 right only, \
    3 both. Parquet is not supported."
)]
pub struct ExtractDgliArgs {
    /// Recording files or directories (searched recursively for .xml and .mcap).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output table: .npy (one float64 matrix) or .csv (header row of column names).
    #[arg(long, short)]
    pub output: PathBuf,
    /// Representation per frame: the 28 dGLI coordinates, the normalised border (3 values
    /// per border vertex) or the border image (0/1 pixels).
    #[arg(long, value_enum, default_value_t)]
    pub repr: ReprArg,
    /// dGLI method: forward difference (canonical), exact derivative, or the public code's
    /// legacy value (comparisons only).
    #[arg(long, value_enum, default_value_t)]
    pub method: MethodArg,
    /// Lift ε of the forward difference, metres.
    #[arg(long, default_value_t = dgli::EPS)]
    pub eps: f64,
    /// Corner offset of the 8 segments, in border vertices.
    #[arg(long, default_value_t = 1)]
    pub offset: usize,
    /// Border image side in pixels (--repr image; window ±0.5 m on x and y).
    #[arg(long, default_value_t = 64)]
    pub image_size: usize,
    /// How to read XML files.
    #[arg(long, value_enum, default_value_t)]
    pub mode: ModeArg,
    /// Layout profile (TOML, see layouts/) saying where each field of a positional XML
    /// file lives; without it the layout is guessed.
    #[arg(long, value_name = "FILE")]
    pub layout: Option<PathBuf>,
}

/// `--repr`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum ReprArg {
    /// The 28 dGLI coordinates (1/m).
    #[default]
    Dgli,
    /// Border vertices relative to the first one (m).
    Border,
    /// Border polyline rasterised on the table plane.
    Image,
}

/// `--method`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum MethodArg {
    /// Forward difference with --eps (canonical).
    #[default]
    Fd,
    /// Exact derivative.
    Analytic,
    /// The public CloSE code's value (arcsin, double lift, -10 for NaN).
    Legacy,
}

/// Table formats, by extension.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OutputFormat {
    Npy,
    Csv,
}

fn output_format(path: &Path) -> anyhow::Result<OutputFormat> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("npy") => Ok(OutputFormat::Npy),
        Some("csv") => Ok(OutputFormat::Csv),
        Some("parquet") => anyhow::bail!(
            "{}: parquet output is not supported; write .npy or .csv",
            path.display()
        ),
        _ => anyhow::bail!(
            "{}: unknown output format (use a .npy or .csv extension)",
            path.display()
        ),
    }
}

pub fn run(ctx: &Context, args: ExtractDgliArgs) -> anyhow::Result<Outcome> {
    let format = output_format(&args.output)?;
    if !(args.eps.is_finite() && args.eps > 0.0) {
        anyhow::bail!("--eps {}: must be a positive number of metres", args.eps);
    }
    if args.image_size == 0 {
        anyhow::bail!("--image-size must be at least 1");
    }
    let files = clothtool::files::collect_recordings(&args.inputs).context("listing inputs")?;
    if files.is_empty() {
        anyhow::bail!("no .xml or .mcap recordings found in the given inputs");
    }
    let opts = ExtractOptions {
        repr: match args.repr {
            ReprArg::Dgli => Representation::Dgli,
            ReprArg::Border => Representation::NormalizedBorder,
            ReprArg::Image => Representation::Image,
        },
        method: match args.method {
            MethodArg::Fd => Method::ForwardDifference { eps: args.eps },
            MethodArg::Analytic => Method::Analytic,
            MethodArg::Legacy => Method::Legacy,
        },
        offset: args.offset,
        image: ImageOptions {
            width: args.image_size,
            height: args.image_size,
            ..ImageOptions::default()
        },
        read: super::args::read_options(args.mode, args.layout.as_deref())?,
        // The global --threads already sized the global pool.
        threads: None,
    };
    let bytes: u64 = files
        .iter()
        .filter_map(|f| std::fs::metadata(f).ok())
        .map(|m| m.len())
        .sum();
    let start = Instant::now();
    let pb = bar(ctx, files.len() as u64, "extracting");
    let (table, failures) = features::extract_dgli(&files, &opts, || pb.inc(1));
    pb.finish_and_clear();
    let seconds = start.elapsed().as_secs_f64();

    for f in &failures {
        eprintln!("error: {}: {}", f.file, f.error);
    }
    let out = &args.output;
    match format {
        OutputFormat::Npy => features::write_npy(out, &table),
        OutputFormat::Csv => features::write_csv(out, &table, &opts),
    }
    .with_context(|| format!("writing {}", out.display()))?;
    let list = files_list_path(out);
    write_files_list(&list, &table).with_context(|| format!("writing {}", list.display()))?;

    print(&render_summary(
        &table, &failures, out, &list, bytes, seconds,
    ))?;
    Ok(if failures.is_empty() {
        Outcome::Success
    } else {
        Outcome::Invalid
    })
}

/// `OUT.files.txt` beside `OUT`.
fn files_list_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".files.txt");
    out.with_file_name(name)
}

/// One input path per line, line k = recording id k.
fn write_files_list(path: &Path, table: &FeatureTable) -> std::io::Result<()> {
    use std::io::Write as _;
    let mut w = dataset::AtomicFile::create(path)?;
    for f in &table.files {
        writeln!(w, "{f}")?;
    }
    w.commit()
}

/// The run summary: files, frames, time and throughput.
pub fn render_summary(
    table: &FeatureTable,
    failures: &[FileFailure],
    out: &Path,
    list: &Path,
    bytes: u64,
    seconds: f64,
) -> String {
    let mut s = String::new();
    let n = table.files.len();
    let _ = writeln!(
        s,
        "wrote {} ({} frames x {} columns) and {}",
        out.display(),
        table.rows(),
        features::META_COLUMNS + table.width,
        list.display()
    );
    let secs = seconds.max(1e-9);
    let _ = writeln!(
        s,
        "{} files ({} failed), {} frames in {:.3} s: {:.0} frames/s, {:.1} MB/s",
        n,
        failures.len(),
        table.rows(),
        seconds,
        table.rows() as f64 / secs,
        bytes as f64 / secs / 1e6
    );
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_formats_by_extension() {
        assert_eq!(
            output_format(Path::new("a/b.NPY")).expect("npy"),
            OutputFormat::Npy
        );
        assert_eq!(
            output_format(Path::new("b.csv")).expect("csv"),
            OutputFormat::Csv
        );
        let e = output_format(Path::new("b.parquet")).expect_err("parquet");
        assert!(e.to_string().contains("not supported"), "{e}");
        assert!(output_format(Path::new("b")).is_err());
        assert_eq!(
            files_list_path(Path::new("x/feat.npy")),
            Path::new("x/feat.npy.files.txt")
        );
    }
}
