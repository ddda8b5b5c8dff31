//! Per-frame features of many recordings in one table: the 28 dGLI coordinates, the
//! normalised border or the border image of every frame (paper's Table II).
//!
//! [`extract_dgli`] streams each recording through [`dataset::open`] (any format the dataset
//! crate reads), computes the chosen [`Representation`] per frame and returns one
//! [`FeatureTable`] with the rows of all files in input order, plus a [`FileFailure`] for
//! every file that could not be processed. Files run in parallel (rayon); the output does
//! not depend on the thread count. [`write_npy`] and [`write_csv`] store a table atomically.
//!
//! ```no_run
//! use clothtool::features::{ExtractOptions, extract_dgli};
//! let paths = [std::path::PathBuf::from("corner_fold.xml")];
//! let (table, failures) = extract_dgli(&paths, &ExtractOptions::default(), || {});
//! assert!(failures.is_empty());
//! assert_eq!(table.width, 28);
//! println!("{} frames", table.rows());
//! ```

use std::fmt::Write as _;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use dataset::{AtomicFile, DatasetError, Frame, Header, Holder, ReadOptions, UpAxis};
use dgli::{BatchOptions, Border, DgliError, ImageOptions, Kernel, Method, Segments};
use rayon::prelude::*;

/// Frames handed to the batch kernel at once: bounds the f32 staging buffer (256 frames of
/// a 20 x 20 cloth are 1.2 MB) while keeping the kernel's rayon tasks full.
const BATCH_FRAMES: usize = 256;

/// Number of leading metadata columns in the matrix outputs: recording, frame, time_s,
/// grasp_state.
pub const META_COLUMNS: usize = 4;

/// Which cloth-state representation to compute per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Representation {
    /// The 28 dGLI coordinates (1/m), in [`dgli::PAIRS`] order.
    #[default]
    Dgli,
    /// The border vertices relative to the first one, `[x, y, z]` each (metres, 3 x border
    /// length values; see [`dgli::normalized_border`]).
    NormalizedBorder,
    /// The border polyline rasterised on the table plane, 0 or 1 per pixel, row-major
    /// (see [`dgli::border_image`]).
    Image,
}

/// Options of [`extract_dgli`].
#[derive(Debug, Clone)]
pub struct ExtractOptions {
    /// The representation (default: the dGLI coordinates).
    pub repr: Representation,
    /// How dGLI values are computed (default: forward difference, ε = 1e-5 m).
    pub method: Method,
    /// Corner offset of the 8 segments, in border vertices (default 1, spec §3.2).
    pub offset: usize,
    /// Resolution and window of [`Representation::Image`] (default 64 x 64 over ±0.5 m).
    pub image: ImageOptions,
    /// How recordings are read (mode and size limits).
    pub read: ReadOptions,
    /// Worker threads: `None` uses the current rayon pool (the global one by default),
    /// `Some(n)` runs in a new local pool of `n` threads. Results are the same either way.
    pub threads: Option<usize>,
}

impl Default for ExtractOptions {
    fn default() -> Self {
        ExtractOptions {
            repr: Representation::Dgli,
            method: Method::FD,
            offset: 1,
            image: ImageOptions::default(),
            read: ReadOptions::default(),
            threads: None,
        }
    }
}

/// The features of every frame of several recordings, one row per frame.
///
/// All per-row vectors have [`FeatureTable::rows`] entries; rows of one recording are
/// contiguous, in frame order, and recordings follow the input order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct FeatureTable {
    /// Recording id of each row: the index of its file in [`FeatureTable::files`].
    pub recording: Vec<u32>,
    /// Frame index of each row, as stored in the recording.
    pub frame: Vec<u32>,
    /// Time of each row from the start of its recording, seconds.
    pub time_s: Vec<f64>,
    /// Grasp state of each row: 0 released (no grasp point held), 1 held by the left
    /// controller only, 2 by the right controller only, 3 by both (bit 0 = left holds at
    /// least one grasp point, bit 1 = right does).
    pub grasp_state: Vec<i8>,
    /// Feature values per row: 28 for dGLI, 3 x border length for the normalised border,
    /// width x height for the image.
    pub width: usize,
    /// The features, rows x width, row-major.
    pub features: Vec<f64>,
    /// Every input file in input order (also those that failed, which have no rows);
    /// `files[k]` is recording id `k`.
    pub files: Vec<String>,
}

impl FeatureTable {
    /// Number of rows (frames).
    pub fn rows(&self) -> usize {
        self.frame.len()
    }

    /// The features of row `r`.
    ///
    /// # Panics
    /// If `r` is not below [`FeatureTable::rows`].
    pub fn row(&self, r: usize) -> &[f64] {
        &self.features[r * self.width..][..self.width]
    }
}

/// A file [`extract_dgli`] could not process; its rows are left out of the table.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FileFailure {
    /// The file, as given.
    pub file: String,
    /// What went wrong (file, line and frame where known).
    pub error: String,
}

/// Why one file could not be turned into features.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FeatureError {
    /// Reading the recording failed (the message carries file, line and frame).
    #[error(transparent)]
    Read(#[from] DatasetError),
    /// The cloth is not a rows x cols particle grid, so its border is unknown.
    #[error(
        "{file}: cloth {name:?} is not a particle grid ({rows} x {cols} grid, {particles} \
         particles): dGLI features need a grid border"
    )]
    NotAGrid {
        /// The file.
        file: String,
        /// Cloth name from the header.
        name: String,
        /// Grid rows in the header.
        rows: u32,
        /// Grid columns in the header.
        cols: u32,
        /// Particles in the header.
        particles: u32,
    },
    /// The border or its 8 segments cannot be built for this grid and offset.
    #[error("{file}: {rows} x {cols} grid, offset {offset}: {source}")]
    Border {
        /// The file.
        file: String,
        /// Grid rows.
        rows: u32,
        /// Grid columns.
        cols: u32,
        /// Segment offset asked for.
        offset: usize,
        /// The dgli error.
        source: DgliError,
    },
    /// A frame has a different particle count than the header's grid.
    #[error("{file}: frame {frame}: {got} particles, the header's grid has {expected}")]
    ParticleCount {
        /// The file.
        file: String,
        /// Frame index.
        frame: u32,
        /// Particles in the frame.
        got: usize,
        /// Particles of the grid.
        expected: usize,
    },
    /// The representation has a different width than the earlier files' (normalised
    /// borders of different grids cannot share a table).
    #[error("{file}: {width} features per frame, but {first} has {expected}")]
    Width {
        /// The file.
        file: String,
        /// Its width.
        width: usize,
        /// The first successful file.
        first: String,
        /// The width of the table.
        expected: usize,
    },
}

/// Computes the features of every frame of every file.
///
/// Files are processed in parallel; each file's rows are collected separately and
/// concatenated in input order, so the table is the same for any thread count. A file
/// that fails (unreadable, a bad frame, not a grid, a normalised border of another
/// width than the first good file's) contributes no rows and one [`FileFailure`]; the
/// other files are unaffected. `on_file_done` is called once per file, from worker
/// threads, when it finishes (for progress bars).
///
/// Positions are used in a z-up frame: recordings whose header says `up_axis = y` are
/// mapped `(x, y, z) -> (x, z, y)` first (spec §3.5, a reflection that also makes the
/// Unity frame right-handed).
pub fn extract_dgli(
    paths: &[PathBuf],
    opts: &ExtractOptions,
    on_file_done: impl Fn() + Sync,
) -> (FeatureTable, Vec<FileFailure>) {
    let work = || {
        paths
            .par_iter()
            .map(|p| {
                let r = extract_file(p, opts);
                on_file_done();
                r
            })
            .collect::<Vec<_>>()
    };
    // A pool that cannot be built (the OS refused threads) falls back to the current one:
    // the results are the same, only the parallelism differs.
    let per_file = match opts.threads.map(|n| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
    }) {
        Some(Ok(pool)) => pool.install(work),
        _ => work(),
    };
    assemble(paths, opts, per_file)
}

/// The rows of one file.
struct FileRows {
    frame: Vec<u32>,
    time_s: Vec<f64>,
    grasp_state: Vec<i8>,
    width: usize,
    features: Vec<f64>,
}

fn assemble(
    paths: &[PathBuf],
    opts: &ExtractOptions,
    per_file: Vec<Result<FileRows, FeatureError>>,
) -> (FeatureTable, Vec<FileFailure>) {
    let files: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    let mut table = FeatureTable {
        width: fixed_width(opts).unwrap_or(0),
        ..FeatureTable::default()
    };
    let mut first: Option<usize> = None;
    let mut failures = Vec::new();
    for (id, result) in per_file.into_iter().enumerate() {
        let rows = result.and_then(|rows| match first {
            Some(f) if rows.width != table.width => Err(FeatureError::Width {
                file: files[id].clone(),
                width: rows.width,
                first: files[f].clone(),
                expected: table.width,
            }),
            _ => Ok(rows),
        });
        match rows {
            Ok(rows) => {
                if first.is_none() {
                    first = Some(id);
                    table.width = rows.width;
                }
                let id = u32::try_from(id).expect("fewer than 2^32 input files");
                table
                    .recording
                    .extend(std::iter::repeat_n(id, rows.frame.len()));
                table.frame.extend(rows.frame);
                table.time_s.extend(rows.time_s);
                table.grasp_state.extend(rows.grasp_state);
                table.features.extend(rows.features);
            }
            Err(e) => failures.push(FileFailure {
                file: files[id].clone(),
                error: e.to_string(),
            }),
        }
    }
    table.files = files;
    (table, failures)
}

/// The width of representations that do not depend on the cloth.
fn fixed_width(opts: &ExtractOptions) -> Option<usize> {
    match opts.repr {
        Representation::Dgli => Some(dgli::COORDS),
        Representation::Image => Some(opts.image.width * opts.image.height),
        Representation::NormalizedBorder => None,
    }
}

/// The grasp-state code of a frame (see [`FeatureTable::grasp_state`]).
pub fn grasp_state(frame: &Frame) -> i8 {
    let held = |h: Holder| frame.grasp_points.iter().any(|g| g.holder == h);
    i8::from(held(Holder::Left)) | (i8::from(held(Holder::Right)) << 1)
}

/// What one file needs per frame: the border, its segments and the z-up mapping.
struct Geometry {
    border: Border,
    segments: Option<Segments>,
    rows: u32,
    cols: u32,
    particles: usize,
    y_up: bool,
}

/// The features of frames of one recording, frame by frame: what [`extract_dgli`] runs
/// on every frame of a file, for callers that have frames rather than files (the live
/// label of `clothtool serve --model`).
///
/// ```
/// use clothtool::features::{ExtractOptions, Featurizer};
/// let rec = clothtool::procedural::corner_fold(&Default::default());
/// let mut f = Featurizer::new(&rec.header, &ExtractOptions::default(), "corner_fold")?;
/// let coords = f.features(&rec.frames[0])?;
/// assert_eq!(coords.len(), 28);
/// # Ok::<(), clothtool::features::FeatureError>(())
/// ```
pub struct Featurizer {
    geometry: Geometry,
    opts: ExtractOptions,
    width: usize,
    file: String,
    staged: Vec<f32>,
    scratch: Vec<[f64; 3]>,
}

impl Featurizer {
    /// The featurizer of recordings with `header`'s cloth; `file` names them in errors.
    ///
    /// # Errors
    /// [`FeatureError::NotAGrid`] or [`FeatureError::Border`] when the cloth has no grid
    /// border for these options.
    pub fn new(header: &Header, opts: &ExtractOptions, file: &str) -> Result<Self, FeatureError> {
        let cloth = &header.cloth;
        if !cloth.is_grid() {
            return Err(FeatureError::NotAGrid {
                file: file.to_owned(),
                name: cloth.name.clone(),
                rows: cloth.rows,
                cols: cloth.cols,
                particles: cloth.particle_count,
            });
        }
        let border_error = |source| FeatureError::Border {
            file: file.to_owned(),
            rows: cloth.rows,
            cols: cloth.cols,
            offset: opts.offset,
            source,
        };
        let border =
            Border::grid(cloth.rows as usize, cloth.cols as usize).map_err(border_error)?;
        let segments = match opts.repr {
            Representation::Dgli => Some(border.segments(opts.offset).map_err(border_error)?),
            _ => None,
        };
        let geometry = Geometry {
            segments,
            rows: cloth.rows,
            cols: cloth.cols,
            particles: cloth.particle_count as usize,
            y_up: header.up_axis == UpAxis::Y,
            border,
        };
        let width = match opts.repr {
            Representation::Dgli => dgli::COORDS,
            Representation::NormalizedBorder => 3 * geometry.border.len(),
            Representation::Image => opts.image.width * opts.image.height,
        };
        Ok(Self {
            geometry,
            opts: opts.clone(),
            width,
            file: file.to_owned(),
            staged: Vec::new(),
            scratch: Vec::new(),
        })
    }

    /// Features per frame.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Appends the features of `frame` to `out`. dGLI frames are staged and computed in
    /// batches: call [`Featurizer::flush`] after the last frame.
    ///
    /// # Errors
    /// [`FeatureError::ParticleCount`] if the frame does not fit the header's grid.
    pub fn push(&mut self, frame: &Frame, out: &mut Vec<f64>) -> Result<(), FeatureError> {
        let g = &self.geometry;
        if frame.positions.len() != g.particles {
            return Err(FeatureError::ParticleCount {
                file: self.file.clone(),
                frame: frame.index,
                got: frame.positions.len(),
                expected: g.particles,
            });
        }
        if g.segments.is_some() {
            for p in &frame.positions {
                self.staged.extend(z_up(*p, g.y_up));
            }
            if self.staged.len() >= BATCH_FRAMES * g.particles * 3 {
                self.flush(out)?;
            }
            return Ok(());
        }
        self.scratch.clear();
        self.scratch.extend(
            frame
                .positions
                .iter()
                .map(|p| z_up(*p, g.y_up).map(f64::from)),
        );
        if self.opts.repr == Representation::Image {
            let image = dgli::border_image(&self.scratch, &g.border, &self.opts.image);
            out.extend(image.into_iter().map(f64::from));
        } else {
            out.extend(dgli::normalized_border(&self.scratch, &g.border));
        }
        Ok(())
    }

    /// Computes the staged frames and appends their features to `out`.
    ///
    /// # Errors
    /// [`FeatureError::Border`] if the kernel refuses the input (not expected: every
    /// frame was checked against the grid).
    pub fn flush(&mut self, out: &mut Vec<f64>) -> Result<(), FeatureError> {
        let g = &self.geometry;
        let Some(segments) = &g.segments else {
            return Ok(());
        };
        if self.staged.is_empty() {
            return Ok(());
        }
        let options = BatchOptions {
            dgli: self.opts.method.into(),
            kernel: Kernel::Simd,
        };
        // The segments come from the header's grid and every frame was checked to hold that
        // many particles, so the kernel's input checks cannot fail; map them anyway.
        let coords = dgli::coords_batch_f32(&self.staged, g.particles, segments, options).map_err(
            |source| FeatureError::Border {
                file: self.file.clone(),
                rows: g.rows,
                cols: g.cols,
                offset: self.opts.offset,
                source,
            },
        )?;
        out.extend_from_slice(&coords);
        self.staged.clear();
        Ok(())
    }

    /// The features of one frame ([`Featurizer::push`] then [`Featurizer::flush`]).
    ///
    /// # Errors
    /// As [`Featurizer::push`].
    pub fn features(&mut self, frame: &Frame) -> Result<Vec<f64>, FeatureError> {
        let mut out = Vec::with_capacity(self.width);
        self.push(frame, &mut out)?;
        self.flush(&mut out)?;
        Ok(out)
    }
}

fn extract_file(path: &Path, opts: &ExtractOptions) -> Result<FileRows, FeatureError> {
    let file = path.display().to_string();
    let mut source = dataset::open(path, &opts.read)?;
    let mut featurizer = Featurizer::new(source.header(), opts, &file)?;
    let mut rows = FileRows {
        frame: Vec::new(),
        time_s: Vec::new(),
        grasp_state: Vec::new(),
        width: featurizer.width(),
        features: Vec::new(),
    };
    for frame in source.by_ref() {
        let frame = frame?;
        featurizer.push(&frame, &mut rows.features)?;
        rows.frame.push(frame.index);
        rows.time_s.push(frame.time_s());
        rows.grasp_state.push(grasp_state(&frame));
    }
    featurizer.flush(&mut rows.features)?;
    Ok(rows)
}

#[inline]
fn z_up(p: [f32; 3], y_up: bool) -> [f32; 3] {
    if y_up { [p[0], p[2], p[1]] } else { p }
}

/// The column names of a table written by [`write_csv`] (and the columns of
/// [`write_npy`]): `recording, frame, time_s, grasp_state`, then the features:
/// `d_{i}_{j}` for the dGLI pair (i, j) of [`dgli::PAIRS`], `b_{m}_{x|y|z}` for border
/// vertex m, `px_{row}_{col}` for image pixels.
pub fn column_names(table: &FeatureTable, opts: &ExtractOptions) -> Vec<String> {
    let mut names: Vec<String> = ["recording", "frame", "time_s", "grasp_state"]
        .map(String::from)
        .to_vec();
    match opts.repr {
        Representation::Dgli => {
            names.extend(dgli::PAIRS.iter().map(|(i, j)| format!("d_{i}_{j}")));
        }
        Representation::NormalizedBorder => {
            for m in 0..table.width / 3 {
                names.extend(["x", "y", "z"].map(|a| format!("b_{m}_{a}")));
            }
        }
        Representation::Image => {
            let w = opts.image.width.max(1);
            names.extend((0..table.width).map(|k| format!("px_{}_{}", k / w, k % w)));
        }
    }
    names
}

/// Writes the table as a NumPy `.npy` file (format 1.0), atomically: one little-endian
/// float64 matrix of shape `(rows, 4 + width)`, C order, whose columns are recording,
/// frame, time_s, grasp_state and then the features (all exact in float64).
///
/// # Errors
/// If the file cannot be written; the target is then untouched.
pub fn write_npy(path: &Path, table: &FeatureTable) -> io::Result<()> {
    let mut out = AtomicFile::create(path)?;
    write_npy_to(&mut out, table)?;
    out.commit()
}

/// [`write_npy`] into any writer.
///
/// # Errors
/// If writing fails.
pub fn write_npy_to(out: &mut impl Write, table: &FeatureTable) -> io::Result<()> {
    let cols = META_COLUMNS + table.width;
    out.write_all(&npy_header(table.rows(), cols))?;
    let mut row = Vec::with_capacity(cols * 8);
    for r in 0..table.rows() {
        row.clear();
        for v in meta(table, r)
            .into_iter()
            .chain(table.row(r).iter().copied())
        {
            row.extend_from_slice(&v.to_le_bytes());
        }
        out.write_all(&row)?;
    }
    Ok(())
}

/// The four metadata columns of row `r`, as float64.
fn meta(table: &FeatureTable, r: usize) -> [f64; META_COLUMNS] {
    [
        f64::from(table.recording[r]),
        f64::from(table.frame[r]),
        table.time_s[r],
        f64::from(table.grasp_state[r]),
    ]
}

/// The `.npy` v1.0 preamble: magic, version, header length and the header dict padded with
/// spaces and a newline to a multiple of 64 bytes.
fn npy_header(rows: usize, cols: usize) -> Vec<u8> {
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}");
    let unpadded = 10 + dict.len() + 1;
    let len = dict.len() + 1 + (64 - unpadded % 64) % 64;
    let mut out = Vec::with_capacity(10 + len);
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    let len16 = u16::try_from(len).expect("a 2-number shape fits the 16-bit header length");
    out.extend_from_slice(&len16.to_le_bytes());
    out.extend_from_slice(dict.as_bytes());
    out.resize(10 + len - 1, b' ');
    out.push(b'\n');
    out
}

/// Writes the table as CSV, atomically: a header row of [`column_names`], then one row per
/// frame; integers as integers, floats in the shortest form that reads back to the same
/// f64 (`NaN` for undefined dGLI values).
///
/// # Errors
/// If the file cannot be written; the target is then untouched.
pub fn write_csv(path: &Path, table: &FeatureTable, opts: &ExtractOptions) -> io::Result<()> {
    let mut out = AtomicFile::create(path)?;
    write_csv_to(&mut out, table, opts)?;
    out.commit()
}

/// [`write_csv`] into any writer.
///
/// # Errors
/// If writing fails.
pub fn write_csv_to(
    out: &mut impl Write,
    table: &FeatureTable,
    opts: &ExtractOptions,
) -> io::Result<()> {
    out.write_all(column_names(table, opts).join(",").as_bytes())?;
    out.write_all(b"\n")?;
    let mut line = String::new();
    let mut ryu = ryu::Buffer::new();
    for r in 0..table.rows() {
        line.clear();
        let _ = write!(
            line,
            "{},{},{},{}",
            table.recording[r],
            table.frame[r],
            float(&mut ryu, table.time_s[r]),
            table.grasp_state[r]
        );
        for &v in table.row(r) {
            line.push(',');
            line.push_str(float(&mut ryu, v));
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// Shortest round-trip text of `v` (`NaN`, `inf`, `-inf` for non-finite values).
fn float(buf: &mut ryu::Buffer, v: f64) -> &str {
    if v.is_finite() {
        buf.format_finite(v)
    } else if v.is_nan() {
        "NaN"
    } else if v > 0.0 {
        "inf"
    } else {
        "-inf"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn npy_header_is_padded_to_64_bytes_and_ends_with_newline() {
        for (rows, cols) in [(0, 32), (7, 4), (123_456_789, 4100)] {
            let h = npy_header(rows, cols);
            assert_eq!(h.len() % 64, 0);
            assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
            assert_eq!(usize::from(u16::from_le_bytes([h[8], h[9]])), h.len() - 10);
            assert_eq!(h.last(), Some(&b'\n'));
            let text = std::str::from_utf8(&h[10..]).expect("ascii");
            assert!(text.starts_with(&format!(
                "{{'descr': '<f8', 'fortran_order': False, 'shape': ({rows}, {cols}), }}"
            )));
        }
    }

    #[test]
    fn grasp_state_codes() {
        let mut f = Frame::new(0, 0, vec![]);
        assert_eq!(grasp_state(&f), 0);
        f.grasp_points[2].holder = Holder::Left;
        assert_eq!(grasp_state(&f), 1);
        f.grasp_points[5].holder = Holder::Right;
        assert_eq!(grasp_state(&f), 3);
        f.grasp_points[2].holder = Holder::None;
        assert_eq!(grasp_state(&f), 2);
    }

    #[test]
    fn csv_floats_round_trip() {
        let mut b = ryu::Buffer::new();
        for v in [0.1, -2.5e-300, 1e22, 6.540615135 / 0.5, f64::MIN_POSITIVE] {
            let s = float(&mut b, v).to_owned();
            assert_eq!(s.parse::<f64>().expect("parses").to_bits(), v.to_bits());
        }
        assert_eq!(float(&mut b, f64::NAN), "NaN");
    }
}
