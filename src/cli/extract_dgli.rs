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
    #[arg(long, default_value_t = dgli::EPS, value_parser = super::limits::eps_m)]
    pub eps: f64,
    /// Corner offset of the 8 segments, in border vertices.
    #[arg(long, default_value_t = 1, value_parser = super::limits::corner_offset)]
    pub offset: usize,
    /// Border image side in pixels (--repr image; window ±0.5 m on x and y; at most 1024).
    #[arg(long, default_value_t = 64, value_parser = super::limits::image_size)]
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
    let files = super::recordings(ctx, &args.inputs, args.mode, false)?.files;
    if files.is_empty() {
        anyhow::bail!("no .xml or .mcap recordings found in the given inputs");
    }
    let list = files_list_path(&args.output);
    {
        use clothtool::guard::{Role, check_outputs};
        let inputs: Vec<Role<'_>> = files.iter().map(|f| Role::new("input", f)).collect();
        check_outputs(
            &inputs,
            &[
                Role::new("--output", &args.output),
                Role::new("the file list", &list),
            ],
        )?;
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
    write_outputs(out, &list, format, &table, &opts, &files)?;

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
pub(super) fn files_list_path(out: &Path) -> PathBuf {
    let mut name = out.file_name().unwrap_or_default().to_os_string();
    name.push(".files.txt");
    out.with_file_name(name)
}

/// Writes the table and its file list so that both commit or neither (see
/// [`dataset::commit_together`]): the list is renamed first and ends with a line recording
/// the table it belongs to (`# table NAME: BYTES bytes, fnv1a64 HASH`), so that even a
/// power cut between the two renames is detectable.
fn write_outputs(
    out: &Path,
    list: &Path,
    format: OutputFormat,
    table: &FeatureTable,
    opts: &ExtractOptions,
    files: &[PathBuf],
) -> anyhow::Result<()> {
    write_table_and_list(out, list, files, |w| match format {
        OutputFormat::Npy => features::write_npy_to(w, table),
        OutputFormat::Csv => features::write_csv_to(w, table, opts),
    })
}

/// [`write_outputs`] for any table `write` produces (`clothtool label` shares it, so its
/// list has the same form and recording ids).
pub(super) fn write_table_and_list(
    out: &Path,
    list: &Path,
    files: &[PathBuf],
    write: impl FnOnce(&mut Fnv64<&mut dataset::AtomicFile>) -> std::io::Result<()>,
) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut table_file =
        dataset::AtomicFile::create(out).with_context(|| format!("writing {}", out.display()))?;
    let mut hashed = Fnv64::new(&mut table_file);
    write(&mut hashed).with_context(|| format!("writing {}", out.display()))?;
    let (bytes, hash) = (hashed.bytes, hashed.hash);
    let mut list_file =
        dataset::AtomicFile::create(list).with_context(|| format!("writing {}", list.display()))?;
    let mut text = files_list(files);
    let name = out.file_name().unwrap_or_default();
    let _ = writeln!(
        text,
        "# table {}: {bytes} bytes, fnv1a64 {hash:016x}",
        escape_name(name.as_encoded_bytes())
    );
    list_file
        .write_all(text.as_bytes())
        .with_context(|| format!("writing {}", list.display()))?;
    dataset::commit_together(vec![list_file, table_file])
        .with_context(|| format!("writing {} and {}", out.display(), list.display()))
}

/// One escaped input path per line, line k = recording id k (see [`escape_name`]).
fn files_list(files: &[PathBuf]) -> String {
    let mut s = String::new();
    for f in files {
        s.push_str(&escape_name(f.as_os_str().as_encoded_bytes()));
        s.push('\n');
    }
    s
}

/// A path as one line of printable text: UTF-8 is kept, `\\` becomes `\\\\`, newline,
/// carriage return and tab become `\\n`, `\\r`, `\\t`, every other control byte and every byte
/// that is not valid UTF-8 becomes `\\xHH`, and a leading `#` becomes `\\x23` (lines starting
/// with `#` are comments). Python's `codecs.escape_decode(line.encode())[0]` reverses it
/// to the original bytes.
fn escape_name(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len());
    for chunk in bytes.utf8_chunks() {
        for c in chunk.valid().chars() {
            match c {
                '\\' => s.push_str("\\\\"),
                '\n' => s.push_str("\\n"),
                '\r' => s.push_str("\\r"),
                '\t' => s.push_str("\\t"),
                '#' if s.is_empty() => s.push_str("\\x23"),
                c if c.is_control() => {
                    let mut buf = [0u8; 4];
                    for b in c.encode_utf8(&mut buf).bytes() {
                        let _ = write!(s, "\\x{b:02x}");
                    }
                }
                c => s.push(c),
            }
        }
        for b in chunk.invalid() {
            let _ = write!(s, "\\x{b:02x}");
        }
    }
    s
}

/// A writer that passes bytes through and keeps their count and FNV-1a 64-bit hash.
pub(super) struct Fnv64<W> {
    inner: W,
    bytes: u64,
    hash: u64,
}

impl<W> Fnv64<W> {
    fn new(inner: W) -> Self {
        Self {
            inner,
            bytes: 0,
            hash: 0xcbf2_9ce4_8422_2325,
        }
    }
}

impl<W: std::io::Write> std::io::Write for Fnv64<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        for &b in &buf[..n] {
            self.hash = (self.hash ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
        }
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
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

    #[test]
    fn names_are_escaped_to_one_line_each() {
        assert_eq!(escape_name(b"data/a b.xml"), "data/a b.xml");
        assert_eq!(escape_name("caf\u{e9}.xml".as_bytes()), "caf\u{e9}.xml");
        assert_eq!(escape_name(b"a\nb.xml"), "a\\nb.xml");
        assert_eq!(escape_name(b"a\\n.xml"), "a\\\\n.xml");
        assert_eq!(escape_name(b"x\xff\x01.xml"), "x\\xff\\x01.xml");
        assert_eq!(escape_name(b"#1.xml"), "\\x231.xml");
        assert_eq!(escape_name(b"a#1.xml"), "a#1.xml");
        let list = files_list(&[PathBuf::from("a\nb.xml"), PathBuf::from("c.xml")]);
        assert_eq!(list.lines().count(), 2, "{list:?}");
    }

    #[test]
    fn the_hashing_writer_is_fnv1a() {
        use std::io::Write as _;
        let mut h = Fnv64::new(Vec::new());
        h.write_all(b"a").expect("write");
        // The published FNV-1a 64 test value of "a".
        assert_eq!(h.hash, 0xaf63_dc4c_8601_ec8c);
        assert_eq!((h.bytes, h.inner.as_slice()), (1, &b"a"[..]));
    }
}
