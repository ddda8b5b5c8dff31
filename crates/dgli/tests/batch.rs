//! The batch API: vectorised kernel against the scalar reference, bit-identical results for
//! any thread count, f32 and f64 input, normalisation, legacy mode and input errors.

mod common;

use common::{close, wavy_grid};
use dgli::{
    BatchOptions, Border, DgliError, DgliOptions, Kernel, Method, Segments, coords, coords_batch,
    coords_batch_f32, coords_batch_f64,
};

const N: usize = 20;

/// A tiny LCG: uniform in [-1, 1).
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// `frames` varied 20 x 20 states, plus degenerate ones that exercise the kernel's fallback:
/// a frame with coincident particles, a frame with a NaN, a frame folded flat onto itself
/// with zero thickness (segments exactly on top of each other), and a collapsed frame.
fn frames(frames: usize) -> Vec<f64> {
    let mut rng = Lcg(42);
    let mut out = Vec::new();
    for f in 0..frames {
        let shape = [
            rng.next() * 3.0,
            rng.next() * 3.0,
            rng.next(),
            rng.next() * 3.0,
        ];
        let noise: Vec<f64> = (0..97).map(|_| rng.next()).collect();
        let mut p = wavy_grid(N, 0.3 + 0.2 * (f % 5) as f64, shape, &noise);
        match f % 11 {
            3 => p[2] = p[1],         // S0 = (1, 2) has zero length
            5 => p[18][0] = f64::NAN, // S1's end
            7 => {
                // Half fold with zero thickness: rows r < 10 mirrored onto rows 19 - r.
                for r in 0..10 {
                    for c in 0..N {
                        let q = p[(19 - r) * N + c];
                        p[r * N + c] = q;
                    }
                }
            }
            9 => p.iter_mut().for_each(|x| *x = [0.1, 0.2, 0.3]),
            _ => {}
        }
        out.extend(p.iter().flatten());
    }
    out
}

fn segments() -> Segments {
    Border::grid(N, N)
        .expect("grid")
        .segments(1)
        .expect("segments")
}

fn reference(positions: &[f64], options: DgliOptions) -> Vec<f64> {
    positions
        .chunks_exact(N * N * 3)
        .flat_map(|f| {
            let p: Vec<[f64; 3]> = f.chunks_exact(3).map(|x| [x[0], x[1], x[2]]).collect();
            coords(&p, &segments(), options)
        })
        .collect()
}

#[test]
fn simd_matches_scalar_reference() {
    let positions = frames(203); // not a multiple of the 4 lanes
    let scalar_fd = reference(&positions, Method::FD.into());
    let simd_fd = coords_batch_f64(&positions, N * N, &segments(), Method::FD).expect("batch");
    let scalar_an = reference(&positions, Method::Analytic.into());
    let simd_an =
        coords_batch_f64(&positions, N * N, &segments(), Method::Analytic).expect("batch");
    let mut nan = 0;
    for k in 0..scalar_fd.len() {
        // Analytic: the kernel performs the reference's operations, so the bits agree.
        assert_eq!(
            simd_an[k].to_bits(),
            scalar_an[k].to_bits(),
            "analytic value {k}"
        );
        // FD: polynomial atan2 and one atan2 of z' conj(z) instead of two: Ω differs by
        // ~1e-16 rad, which the 1/ε = 1e5 turns into ~1e-11 per metre. 1e-9 leaves margin
        // and is still 1000 x tighter than the spec's 1e-6.
        assert!(
            close(simd_fd[k], scalar_fd[k], 1e-9, 1e-9),
            "fd value {k}: {} vs {}",
            simd_fd[k],
            scalar_fd[k]
        );
        nan += usize::from(scalar_fd[k].is_nan());
    }
    assert!(nan > 0, "the degenerate frames produce singular pairs");
}

#[test]
fn scalar_kernel_is_the_reference() {
    let positions = frames(23);
    for method in [Method::FD, Method::Analytic, Method::Legacy] {
        let options = BatchOptions {
            dgli: method.into(),
            kernel: Kernel::Scalar,
        };
        let got = coords_batch_f64(&positions, N * N, &segments(), options).expect("batch");
        let want = reference(&positions, method.into());
        assert!(
            got.iter()
                .zip(&want)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{method:?}"
        );
    }
}

#[test]
fn legacy_batch_matches_legacy_pairs() {
    let positions = frames(12);
    let got = coords_batch_f64(&positions, N * N, &segments(), Method::Legacy).expect("batch");
    let want = reference(&positions, Method::Legacy.into());
    assert!(
        got.iter()
            .zip(&want)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
    assert!(
        got.iter().all(|v| !v.is_nan()),
        "legacy mode replaces NaN by -10"
    );
}

#[test]
fn results_are_bit_identical_for_any_thread_count() {
    let positions = frames(1029); // many rayon tasks, a ragged last task and lane group
    for method in [Method::FD, Method::Analytic] {
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("pool");
            pool.install(|| {
                coords_batch_f64(&positions, N * N, &segments(), method).expect("batch")
            })
        };
        let (one, four) = (run(1), run(4));
        assert_eq!(one.len(), 1029 * 28);
        assert!(
            one.iter()
                .zip(&four)
                .all(|(a, b)| a.to_bits() == b.to_bits()),
            "{method:?}"
        );
    }
}

#[test]
fn f32_input_is_converted_exactly() {
    let positions = frames(9);
    let as_f32: Vec<f32> = positions.iter().map(|&x| x as f32).collect();
    let widened: Vec<f64> = as_f32.iter().map(|&x| f64::from(x)).collect();
    let a = coords_batch_f32(&as_f32, N * N, &segments(), Method::Analytic).expect("batch");
    let b = coords_batch(&widened, N * N, &segments(), Method::Analytic).expect("batch");
    assert!(a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()));
}

#[test]
fn normalized_batch_is_raw_over_four_pi() {
    let positions = frames(8);
    let raw = coords_batch_f64(&positions, N * N, &segments(), Method::FD).expect("batch");
    let options = DgliOptions {
        method: Method::FD,
        normalized: true,
    };
    let normalized = coords_batch_f64(&positions, N * N, &segments(), options).expect("batch");
    for (r, n) in raw.iter().zip(&normalized) {
        assert!(close(*n, r / (4.0 * std::f64::consts::PI), 0.0, 1e-15));
    }
}

#[test]
fn empty_batch_and_input_errors() {
    let s = segments();
    assert_eq!(coords_batch_f64(&[], N * N, &s, Method::FD), Ok(vec![]));
    assert_eq!(
        coords_batch_f64(&[0.0; 7], N * N, &s, Method::FD),
        Err(DgliError::PositionsLength {
            len: 7,
            particles: N * N
        })
    );
    assert_eq!(
        coords_batch_f64(&[0.0; 30], 10, &s, Method::FD),
        Err(DgliError::ParticleOutOfRange {
            index: 17,
            particles: 10
        })
    );
    assert!(matches!(
        coords_batch_f64(&[], 0, &s, Method::FD),
        Err(DgliError::ParticleOutOfRange { .. })
    ));
}
