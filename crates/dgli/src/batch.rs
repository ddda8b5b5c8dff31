//! The batch API: F frames x N particles in, F x 28 coordinates out, frames split across
//! rayon threads.

use crate::border::Segments;
use crate::coords::{COORDS, PAIRS};
use crate::error::{DgliError, Result};
use crate::kernel::{self, Group, LANES};
use crate::pair::{DgliOptions, dgli_pair};
use rayon::prelude::*;

/// Frames per rayon task. Each frame is computed on its own, so this changes scheduling only,
/// never results.
const FRAMES_PER_TASK: usize = 64;

mod sealed {
    pub trait Sealed {}
    impl Sealed for f32 {}
    impl Sealed for f64 {}
}

/// A coordinate type accepted by the batch API: `f32` or `f64` (converted to `f64` exactly).
pub trait Coordinate: Copy + Send + Sync + sealed::Sealed {
    /// The value as `f64`.
    fn to_f64(self) -> f64;
}

impl Coordinate for f32 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        f64::from(self)
    }
}

impl Coordinate for f64 {
    #[inline(always)]
    fn to_f64(self) -> f64 {
        self
    }
}

/// Which implementation evaluates the frames of a batch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[non_exhaustive]
pub enum Kernel {
    /// The vectorised kernel (AVX2 when the CPU has it, else SSE2/baseline), the default.
    /// Analytic values equal [`Kernel::Scalar`]'s bit for bit; forward-difference values
    /// agree with them to about 1e-11 per metre (one polynomial atan2 per pair replaces the
    /// reference's four `f64::atan2`). Close or touching pairs, and non-finite input, are
    /// computed by the scalar reference inside this kernel too.
    #[default]
    Simd,
    /// The scalar reference: [`dgli_pair`] for every pair, as [`coords`](crate::coords).
    Scalar,
}

/// Options of the batch API: the dGLI options and the kernel.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BatchOptions {
    /// Method and normalisation (default: forward difference, ε = 1e-5, raw Ω).
    pub dgli: DgliOptions,
    /// Implementation (default: [`Kernel::Simd`]). [`Method::Legacy`](crate::Method::Legacy)
    /// always runs the scalar code.
    pub kernel: Kernel,
}

impl From<DgliOptions> for BatchOptions {
    fn from(dgli: DgliOptions) -> Self {
        BatchOptions {
            dgli,
            kernel: Kernel::default(),
        }
    }
}

impl From<crate::Method> for BatchOptions {
    fn from(method: crate::Method) -> Self {
        DgliOptions::from(method).into()
    }
}

/// The 28 coordinates of every frame of a batch, as an F x 28 row-major `Vec<f64>`.
///
/// `positions` holds F frames of `particles` particles, each `[x, y, z]` (z up, metres),
/// contiguous: value `positions[(f * particles + p) * 3 + axis]`. Only the 16 endpoints of
/// `segments` are read per frame.
///
/// Threads: frames are split across the current rayon pool (the global one unless the
/// caller runs this inside [`rayon::ThreadPool::install`]). Every frame is computed
/// independently by the same code, so the result is bit-identical for any number of
/// threads.
///
/// # Errors
///
/// [`DgliError::ParticleOutOfRange`] if a segment index is not below `particles`,
/// [`DgliError::PositionsLength`] if `positions.len()` is not a multiple of
/// `particles * 3`.
///
/// # Examples
///
/// ```
/// use dgli::{Border, Method, coords_batch};
/// let n = 8;
/// let flat: Vec<f32> = (0..n * n)
///     .flat_map(|p| [(p % n) as f32 * 0.05, (p / n) as f32 * 0.05, 0.0])
///     .collect();
/// let two_frames = [flat.clone(), flat].concat();
/// let segments = Border::grid(n, n)?.segments(1)?;
/// let v = coords_batch(&two_frames, n * n, &segments, Method::Analytic)?;
/// assert_eq!(v.len(), 2 * 28);
/// assert_eq!(v[..28], v[28..]);
/// # Ok::<(), dgli::DgliError>(())
/// ```
pub fn coords_batch<T: Coordinate>(
    positions: &[T],
    particles: usize,
    segments: &Segments,
    options: impl Into<BatchOptions>,
) -> Result<Vec<f64>> {
    let options = options.into();
    let frames = check(positions, particles, segments)?;
    let mut out = vec![0.0; frames * COORDS];
    if frames == 0 {
        return Ok(out);
    }
    let stride = particles * 3;
    out.par_chunks_mut(FRAMES_PER_TASK * COORDS)
        .zip(positions.par_chunks(FRAMES_PER_TASK * stride))
        .for_each(|(out, positions)| run(positions, stride, segments, &options, out));
    Ok(out)
}

/// [`coords_batch`] for `f32` positions (the simulator's and the recordings' type).
///
/// # Errors
///
/// As [`coords_batch`].
pub fn coords_batch_f32(
    positions: &[f32],
    particles: usize,
    segments: &Segments,
    options: impl Into<BatchOptions>,
) -> Result<Vec<f64>> {
    coords_batch(positions, particles, segments, options)
}

/// [`coords_batch`] for `f64` positions.
///
/// # Errors
///
/// As [`coords_batch`].
pub fn coords_batch_f64(
    positions: &[f64],
    particles: usize,
    segments: &Segments,
    options: impl Into<BatchOptions>,
) -> Result<Vec<f64>> {
    coords_batch(positions, particles, segments, options)
}

/// Validates the batch input; returns the number of frames.
fn check<T>(positions: &[T], particles: usize, segments: &Segments) -> Result<usize> {
    if let Some(&index) = segments
        .iter()
        .flatten()
        .find(|&&i| i as usize >= particles)
    {
        return Err(DgliError::ParticleOutOfRange { index, particles });
    }
    let stride = particles * 3; // particles > 0 here: the segments hold indices below it
    if !positions.len().is_multiple_of(stride) {
        return Err(DgliError::PositionsLength {
            len: positions.len(),
            particles,
        });
    }
    Ok(positions.len() / stride)
}

/// One task's frames, on the best instruction set of this CPU.
fn run<T: Coordinate>(
    positions: &[T],
    stride: usize,
    segments: &Segments,
    options: &BatchOptions,
    out: &mut [f64],
) {
    #[cfg(target_arch = "x86_64")]
    if options.kernel == Kernel::Simd && std::arch::is_x86_feature_detected!("avx2") {
        #[allow(unsafe_code)]
        // SAFETY: `run_avx2` only needs AVX2, which the CPU was just detected to have.
        unsafe {
            run_avx2(positions, stride, segments, options, out)
        };
        return;
    }
    run_portable(positions, stride, segments, options, out);
}

/// The kernel compiled for AVX2 (4 f64 lanes); same source and results as `run_portable`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn run_avx2<T: Coordinate>(
    positions: &[T],
    stride: usize,
    segments: &Segments,
    options: &BatchOptions,
    out: &mut [f64],
) {
    run_portable(positions, stride, segments, options, out);
}

/// The frames of one task, for the target's baseline instruction set.
#[inline(always)]
fn run_portable<T: Coordinate>(
    positions: &[T],
    stride: usize,
    segments: &Segments,
    options: &BatchOptions,
    out: &mut [f64],
) {
    let method = options.dgli.method;
    let frames = positions.len() / stride;
    let point = |frame: usize, p: u32| {
        let p = frame * stride + p as usize * 3;
        [
            positions[p].to_f64(),
            positions[p + 1].to_f64(),
            positions[p + 2].to_f64(),
        ]
    };
    match options.kernel {
        Kernel::Simd => {
            let mut group = Group {
                p: [[[[0.0; LANES]; 3]; 2]; 8],
            };
            let mut values = [[0.0; COORDS]; LANES];
            for first in (0..frames).step_by(LANES) {
                let count = LANES.min(frames - first);
                // Short last group: repeat its last frame in the spare lanes (lanes are
                // independent, so this changes nothing for the real frames).
                for l in 0..LANES {
                    let frame = first + l.min(count - 1);
                    for (s, ends) in segments.iter().enumerate() {
                        for (e, &p) in ends.iter().enumerate() {
                            for (axis, x) in group.p[s][e].iter_mut().zip(point(frame, p)) {
                                axis[l] = x;
                            }
                        }
                    }
                }
                kernel::group(&group, method, &mut values);
                for (l, v) in values.iter().take(count).enumerate() {
                    out[(first + l) * COORDS..][..COORDS].copy_from_slice(v);
                }
            }
        }
        Kernel::Scalar => {
            for (frame, out) in out.chunks_exact_mut(COORDS).enumerate() {
                let ends = segments.map(|[s, e]| (point(frame, s), point(frame, e)));
                for (k, &(i, j)) in PAIRS.iter().enumerate() {
                    let ((a, b), (c, d)) = (ends[i], ends[j]);
                    out[k] = dgli_pair(a, b, c, d, method);
                }
            }
        }
    }
    if options.dgli.normalized {
        for v in out.iter_mut() {
            *v = options.dgli.finish(*v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Border, Method};

    /// The AVX2 copy and the baseline (SSE2) copy of the kernel give the same bits.
    #[test]
    fn instruction_sets_agree_bit_for_bit() {
        let n = 12;
        let mut seed = 9u64;
        let mut next = || {
            seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let positions: Vec<f64> = (0..37 * n * n)
            .flat_map(|p| {
                let (r, c) = (((p % (n * n)) / n) as f64, (p % n) as f64);
                [
                    0.05 * c + 0.01 * next(),
                    0.05 * r + 0.01 * next(),
                    0.02 * next(),
                ]
            })
            .collect();
        let segments = Border::grid(n, n)
            .expect("grid")
            .segments(1)
            .expect("segments");
        for method in [Method::FD, Method::Analytic] {
            let options = BatchOptions::from(method);
            let mut baseline = vec![0.0; 37 * COORDS];
            run_portable(&positions, n * n * 3, &segments, &options, &mut baseline);
            let mut dispatched = vec![0.0; 37 * COORDS];
            run(&positions, n * n * 3, &segments, &options, &mut dispatched);
            assert!(
                baseline
                    .iter()
                    .zip(&dispatched)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
            );
        }
    }
}
