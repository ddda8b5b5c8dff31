//! The vectorised kernel of the batch API.
//!
//! Frames are processed in groups of [`LANES`], one frame per vector lane: the 16 segment
//! endpoints of each frame are gathered into a [`Group`] (48 values per frame), per-segment
//! lengths are computed once, and each of the 28 pairs is then evaluated for all lanes by a
//! loop over the lanes that the compiler vectorises (2 lanes with SSE2, 4 with AVX2; the
//! AVX2 copy is chosen at run time by the batch code). The lane body is branch-free: `if`
//! expressions become selects, `atan2` is a polynomial ([`atan2`]), and only IEEE-exact
//! operations (+ − × ÷ √) are used, with no fused multiply-add, so every instruction set
//! gives bit-identical results, and a frame's result never depends on the other frames of
//! its group.
//!
//! A cheap conservative test flags pairs whose segments might be within τ (and non-finite
//! input); flagged (pair, frame) values are recomputed by the scalar reference
//! [`dgli_pair`], which applies the pair classes exactly. The analytic lane performs exactly
//! the reference's operations, so its values equal the reference bit for bit. The
//! forward-difference lane builds the lifted fan from the base one by ε-updates and takes a
//! single polynomial atan2 of z'·conj(z) per pair (see [`ForwardDifference`]); it agrees
//! with the reference to ~1e-11 per metre (tested at 1e-9).

use crate::coords::{COORDS, PAIRS};
use crate::pair::{Method, TAU_REL, analytic_fan, dgli_pair};
use crate::vec3::{Point, cross, dot, lift, norm, sub};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

#[inline(always)]
fn max(a: f64, b: f64) -> f64 {
    if a > b { a } else { b }
}

#[inline(always)]
fn min(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

// Cephes `atan` (S. L. Moshier): rational approximation on |t| <= 0.66 after reduction by
// tan(3π/8) and tan(π/8); relative error about 1e-16.
const T3P8: f64 = 2.414_213_562_373_095;
const MOREBITS: f64 = 6.123_233_995_736_766e-17;
const P: [f64; 5] = [
    -0.8750608600031904,
    -16.157537187333652,
    -75.00855792314705,
    -122.88666844901361,
    -64.85021904942025,
];
const Q: [f64; 5] = [
    24.858464901423062,
    165.02700983169885,
    432.88106049129027,
    485.3903996359137,
    194.5506571482614,
];

/// Branch-free `atan2(y, x)` for the vectorised loop: within a few ulp of `f64::atan2`
/// (tested at ≤ 4e-16 absolute on [-π, π]), so Ω is off by ~1e-15 rad and the forward
/// difference by ~1e-10 per metre, four orders below the 1e-6 tolerance.
/// `atan2(0, 0) = 0`; signed zeros and infinities are not treated like `f64::atan2`
/// (the kernel hands such lanes to the scalar reference).
#[inline(always)]
pub(crate) fn atan2(y: f64, x: f64) -> f64 {
    let (ay, ax) = (y.abs(), x.abs());
    let big = ay > T3P8 * ax; // |y/x| > tan(3π/8): atan = π/2 + atan(−x/y)
    let mid = ay > 0.66 * ax; // |y/x| > 0.66: atan = π/4 + atan((y − x)/(y + x))
    let num = if big {
        -ax
    } else if mid {
        ay - ax
    } else {
        ay
    };
    let den = if big {
        ay
    } else if mid {
        ay + ax
    } else {
        ax
    };
    let den = if den == 0.0 { 1.0 } else { den };
    let (base, more) = if big {
        (FRAC_PI_2, MOREBITS)
    } else if mid {
        (FRAC_PI_4, 0.5 * MOREBITS)
    } else {
        (0.0, 0.0)
    };
    let t = num / den;
    let z = t * t;
    let p = (((P[0] * z + P[1]) * z + P[2]) * z + P[3]) * z + P[4];
    let q = ((((z + Q[0]) * z + Q[1]) * z + Q[2]) * z + Q[3]) * z + Q[4];
    let r = base + ((t * (z * p / q) + t) + more);
    let r = if x < 0.0 { PI - r } else { r };
    if y < 0.0 { -r } else { r }
}

/// Whether Ω = 0 by the degenerate rules 1-4 of spec §1.3, as [`gli`](crate::gli) tests
/// them, with `|N1|` for the triple product (they are equal: ((D−C)×(B−A))·(C−A) = −N1).
#[inline(always)]
fn degenerate(n: [f64; 4], l1: f64, l2: f64, n1: f64) -> bool {
    let r = max(max(n[0], n[1]), max(n[2], n[3]));
    let s = max(max(l1, l2), r);
    let tau = TAU_REL * s;
    let shortest = min(min(n[0], n[1]), min(n[2], n[3]));
    (s == 0.0)
        | (l1 <= tau)
        | (l2 <= tau)
        | (shortest <= tau)
        | (n1.abs() <= 8.0 * f64::EPSILON * l1 * l2 * r)
}

/// The fan product z = (Δ1 + iN1)(Δ2 + iN2), whose argument is −Ω/2, or 1 (Ω = 0) when
/// degenerate. atan2(N1, Δ1) + atan2(N2, Δ2) = arg z exactly modulo 2π, and the sum is
/// −Ω/2 ∈ (−π, π).
#[inline(always)]
fn fan_product(n1: f64, d1: f64, n2: f64, d2: f64, degenerate: bool) -> [f64; 2] {
    let re = if degenerate { 1.0 } else { d1 * d2 - n1 * n2 };
    let im = if degenerate { 0.0 } else { n1 * d2 + n2 * d1 };
    [re, im]
}

/// Conservative "certainly regular" test: the midpoints are farther apart than the half
/// lengths plus a 1e-9 relative margin, so d_min > τ = 1e-12 s whatever the rounding of the
/// reference's segment distance. `false` for NaN or infinite input. Pairs failing it (close
/// or touching segments) go to the scalar reference, which classifies them exactly.
#[inline(always)]
fn certainly_regular(r13: Point, r24: Point, len_ab: f64, len_cd: f64) -> bool {
    let m = [r13[0] + r24[0], r13[1] + r24[1], r13[2] + r24[2]]; // 2 (mid CD − mid AB)
    let m2 = dot(m, m);
    let l = len_ab + len_cd;
    (m2 > l * l * (1.0 + 4e-9)) & (m2 <= f64::MAX) & (l <= f64::MAX)
}

/// Per-segment data shared by the 7 pairs a segment takes part in.
#[derive(Clone, Copy, Default)]
struct Segment {
    /// |B − A|.
    len: f64,
    /// |B + ε e3 − A| (forward difference only).
    lifted_len: f64,
}

/// One pair's value and its "certainly regular" flag. A trait rather than a closure so the
/// evaluation is force-inlined into the lane loop, which then vectorises.
trait Lane {
    fn segment(&self, a: Point, b: Point) -> Segment;
    fn eval(&self, a: Point, b: Point, c: Point, d: Point, ab: Segment, cd: Segment)
    -> (f64, bool);
}

struct ForwardDifference {
    eps: f64,
}

/// Ω' − Ω = −2 arg(z' · conj(z)) with z, z' the fans of the base and the lifted pair: one
/// atan2 per pair, and no cancellation between two O(1) angles. The difference is small
/// (|ε · dGLI| < π) unless the lift swaps which segment is on top (spec §2.3, breakdown);
/// such lanes, and lanes where z' · conj(z) under- or overflows, are flagged for the
/// reference, which then gives the ±4π/ε jump.
impl Lane for ForwardDifference {
    #[inline(always)]
    fn segment(&self, a: Point, b: Point) -> Segment {
        Segment {
            len: norm(sub(b, a)),
            lifted_len: norm(sub(lift(b, self.eps), a)),
        }
    }

    #[inline(always)]
    fn eval(
        &self,
        a: Point,
        b: Point,
        c: Point,
        d: Point,
        ab: Segment,
        cd: Segment,
    ) -> (f64, bool) {
        let (r13, r14, r23, r24) = (sub(c, a), sub(d, a), sub(c, b), sub(d, b));
        let ok = certainly_regular(r13, r24, ab.len, cd.len);
        let eps = self.eps;
        // Base fan of spec §1.3 with a = r13, b = r14, c = r24, d = r23.
        let (a, b, c, d) = (r13, r14, r24, r23);
        let (na, nb, nc, nd) = (norm(a), norm(b), norm(c), norm(d));
        let (ab_, ac, ad, bc, cd_) = (dot(a, b), dot(a, c), dot(a, d), dot(b, c), dot(c, d));
        let n1 = dot(a, cross(b, c));
        let n2 = dot(a, cross(c, d));
        let d1 = na * nb * nc + ab_ * nc + ac * nb + bc * na;
        let d2 = na * nc * nd + ac * nd + ad * nc + cd_ * na;
        let base = degenerate([na, nb, nc, nd], ab.len, cd.len, n1);
        let [x, y] = fan_product(n1, d1, n2, d2, base);
        // Lifted fan: b += ε e3, d −= ε e3, a and c unchanged, so the dot and triple
        // products change by ε times a component (the same updates as in spec §2.2).
        let (bz, dz) = (b[2] + eps, d[2] - eps);
        let nb = (b[0] * b[0] + b[1] * b[1] + bz * bz).sqrt();
        let nd = (d[0] * d[0] + d[1] * d[1] + dz * dz).sqrt();
        let (ab_, ad) = (ab_ + eps * a[2], ad - eps * a[2]);
        let (bc, cd_) = (bc + eps * c[2], cd_ - eps * c[2]);
        let n_prime = eps * (c[0] * a[1] - c[1] * a[0]);
        let (n1, n2) = (n1 + n_prime, n2 + n_prime);
        let d1 = na * nb * nc + ab_ * nc + ac * nb + bc * na;
        let d2 = na * nc * nd + ac * nd + ad * nc + cd_ * na;
        let lifted = degenerate([na, nb, nc, nd], ab.lifted_len, cd.lifted_len, n1);
        let [u, v] = fan_product(n1, d1, n2, d2, lifted);
        // w = z' conj(z), arg w = (Ω − Ω') / 2.
        let (re, im) = (u * x + v * y, v * x - u * y);
        let size = re.abs() + im.abs();
        let ok = ok & (re > 0.0) & (size > 1e-280) & (size < 1e280);
        (atan2(im, re) * (-2.0 / eps), ok)
    }
}

struct Analytic;

impl Lane for Analytic {
    #[inline(always)]
    fn segment(&self, a: Point, b: Point) -> Segment {
        Segment {
            len: norm(sub(b, a)),
            lifted_len: 0.0,
        }
    }

    /// Same operations as the scalar reference, so equal to it bit for bit.
    #[inline(always)]
    fn eval(
        &self,
        a: Point,
        b: Point,
        c: Point,
        d: Point,
        ab: Segment,
        cd: Segment,
    ) -> (f64, bool) {
        let (r13, r14, r23, r24) = (sub(c, a), sub(d, a), sub(c, b), sub(d, b));
        let ok = certainly_regular(r13, r24, ab.len, cd.len);
        (analytic_fan(r13, r14, r24, r23), ok)
    }
}

/// Frames per group: the vector lanes.
pub(crate) const LANES: usize = 4;

/// The 16 segment endpoints of `LANES` frames, lane = frame:
/// `p[segment][0 = start, 1 = end][axis][lane]`.
#[derive(Clone, Copy)]
pub(crate) struct Group {
    pub(crate) p: [[[[f64; LANES]; 3]; 2]; 8],
}

impl Group {
    #[inline(always)]
    fn point(&self, segment: usize, end: usize, lane: usize) -> Point {
        let q = &self.p[segment][end];
        [q[0][lane], q[1][lane], q[2][lane]]
    }
}

/// The 28 raw (not normalised) coordinates of the `LANES` frames of `group`.
#[inline(always)]
pub(crate) fn group(group: &Group, method: Method, out: &mut [[f64; COORDS]; LANES]) {
    match method {
        Method::ForwardDifference { eps } => {
            pairs(group, method, out, ForwardDifference { eps });
        }
        Method::Analytic => pairs(group, method, out, Analytic),
        Method::Legacy => {
            for (lane, out) in out.iter_mut().enumerate() {
                for (k, &(i, j)) in PAIRS.iter().enumerate() {
                    let (a, b) = (group.point(i, 0, lane), group.point(i, 1, lane));
                    let (c, d) = (group.point(j, 0, lane), group.point(j, 1, lane));
                    out[k] = dgli_pair(a, b, c, d, method);
                }
            }
        }
    }
}

/// Evaluates all pairs of a group, one pair at a time across the lanes, then repairs the
/// flagged (pair, lane) values with the scalar reference.
#[inline(always)]
fn pairs(group: &Group, method: Method, out: &mut [[f64; COORDS]; LANES], lane: impl Lane) {
    let mut segments = [[Segment::default(); LANES]; 8];
    for (s, segment) in segments.iter_mut().enumerate() {
        for (l, segment) in segment.iter_mut().enumerate() {
            *segment = lane.segment(group.point(s, 0, l), group.point(s, 1, l));
        }
    }
    let mut flagged = [[false; LANES]; COORDS];
    for (k, &(i, j)) in PAIRS.iter().enumerate() {
        let mut values = [0.0; LANES];
        let mut ok = [false; LANES];
        for l in 0..LANES {
            let (a, b) = (group.point(i, 0, l), group.point(i, 1, l));
            let (c, d) = (group.point(j, 0, l), group.point(j, 1, l));
            (values[l], ok[l]) = lane.eval(a, b, c, d, segments[i][l], segments[j][l]);
        }
        for l in 0..LANES {
            out[l][k] = values[l];
            flagged[k][l] = !ok[l];
        }
    }
    for (k, &(i, j)) in PAIRS.iter().enumerate() {
        for l in 0..LANES {
            if flagged[k][l] {
                let (a, b) = (group.point(i, 0, l), group.point(i, 1, l));
                let (c, d) = (group.point(j, 0, l), group.point(j, 1, l));
                out[l][k] = dgli_pair(a, b, c, d, method);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny LCG, enough for test inputs.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    #[test]
    fn atan2_matches_std_to_a_few_ulp() {
        let mut rng = Lcg(7);
        let mut worst: f64 = 0.0;
        for _ in 0..200_000 {
            // Magnitudes over many decades, all four quadrants, exact ties and zeros.
            let e1 = (rng.next() * 40.0 - 20.0).exp2();
            let e2 = (rng.next() * 40.0 - 20.0).exp2();
            let y = (rng.next() - 0.5) * e1;
            let x = (rng.next() - 0.5) * e2;
            for (y, x) in [
                (y, x),
                (x, x),
                (y, 0.0),
                (0.0, x),
                (y, y * T3P8),
                (y, y / 0.66),
            ] {
                let (got, want) = (atan2(y, x), y.atan2(x));
                worst = worst.max((got - want).abs());
            }
        }
        assert!(worst <= 4.5e-16, "worst absolute error {worst:e}");
        assert_eq!(atan2(0.0, 0.0), 0.0);
    }
}
