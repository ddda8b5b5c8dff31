//! The vectorised kernel of the batch API.
//!
//! One frame at a time: gather the 16 segment endpoints, lay out the 28 pairs as
//! structure-of-arrays lanes, and evaluate all pairs in one straight-line loop that the
//! compiler vectorises (2 lanes with SSE2, 4 with AVX2; the AVX2 copy is chosen at run time).
//! The loop body is branch-free: `if` expressions become selects, `atan2` is a polynomial
//! ([`atan2`]), and only IEEE-exact operations (+ − × ÷ √) are used, with no fused
//! multiply-add, so every instruction set gives bit-identical results.
//!
//! Pairs closer than τ, and non-finite input, are flagged by the loop and recomputed with the
//! scalar reference [`dgli_pair`], which applies the pair classes. The analytic lane performs
//! exactly the reference's operations, so its values equal the reference bit for bit; the
//! forward-difference lane differs from it only by the atan2 polynomial (see [`atan2`]).

use crate::coords::{COORDS, PAIRS};
use crate::pair::{Method, TAU_REL, analytic_fan, dgli_pair};
use crate::vec3::{Point, cross, dot, lift, norm, segment_distance_sq, sub};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI};

/// The 16 endpoints of one frame's 8 segments.
#[derive(Clone, Copy)]
pub(crate) struct Endpoints {
    pub(crate) start: [Point; 8],
    pub(crate) end: [Point; 8],
}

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

/// Ω of one pair from its difference vectors with the degenerate rules of spec §1.3, as
/// [`gli`](crate::gli) computes it but with selects and [`atan2`].
#[inline(always)]
fn gli_lane(r12: Point, r34: Point, r13: Point, r14: Point, r23: Point, r24: Point) -> f64 {
    let (l1, l2) = (norm(r12), norm(r34));
    let (n13, n14, n23, n24) = (norm(r13), norm(r14), norm(r23), norm(r24));
    let r = max(max(max(n13, n14), n23), n24);
    let s = max(max(l1, l2), r);
    let tau = TAU_REL * s;
    let shortest = min(min(min(n13, n14), n23), n24);
    let triple = dot(cross(r34, r12), r13);
    let degenerate = (s == 0.0)
        | (l1 <= tau)
        | (l2 <= tau)
        | (shortest <= tau)
        | (triple.abs() <= 8.0 * f64::EPSILON * l1 * l2 * r);
    // The fan of spec §1.3 with a = r13, b = r14, c = r24, d = r23.
    let (a, b, c, d) = (r13, r14, r24, r23);
    let (na, nb, nc, nd) = (n13, n14, n24, n23);
    let (ab, ac, ad, bc, cd) = (dot(a, b), dot(a, c), dot(a, d), dot(b, c), dot(c, d));
    let n1 = dot(a, cross(b, c));
    let d1 = na * nb * nc + ab * nc + ac * nb + bc * na;
    let n2 = dot(a, cross(c, d));
    let d2 = na * nc * nd + ac * nd + ad * nc + cd * na;
    let omega = -2.0 * (atan2(n1, d1) + atan2(n2, d2));
    if degenerate { 0.0 } else { omega }
}

/// `true` if the pair is certainly regular: the segments are farther apart than τ and all
/// inputs are finite (a NaN makes the comparison false).
#[inline(always)]
fn regular(a: Point, c: Point, r12: Point, r34: Point, s: f64) -> bool {
    let tau = TAU_REL * s;
    segment_distance_sq(r12, r34, sub(a, c)) > tau * tau
}

/// Forward difference of one pair (valid when the flag is `true`).
#[inline(always)]
fn fd_lane(a: Point, b: Point, c: Point, d: Point, eps: f64) -> (f64, bool) {
    let (r12, r34) = (sub(b, a), sub(d, c));
    let (r13, r14, r23, r24) = (sub(c, a), sub(d, a), sub(c, b), sub(d, b));
    let q = [r12, r34, r13, r14, r23, r24].map(|v| dot(v, v));
    let s = max(max(max(q[0], q[1]), max(q[2], q[3])), max(q[4], q[5])).sqrt();
    let ok = regular(a, c, r12, r34, s);
    let base = gli_lane(r12, r34, r13, r14, r23, r24);
    let (bl, dl) = (lift(b, eps), lift(d, eps));
    let lifted = gli_lane(
        sub(bl, a),
        sub(dl, c),
        r13,
        sub(dl, a),
        sub(c, bl),
        sub(dl, bl),
    );
    ((lifted - base) / eps, ok)
}

/// Exact derivative of one pair (valid when the flag is `true`); same operations as the
/// scalar reference.
#[inline(always)]
fn analytic_lane(a: Point, b: Point, c: Point, d: Point) -> (f64, bool) {
    let (r12, r34) = (sub(b, a), sub(d, c));
    let (r13, r14, r23, r24) = (sub(c, a), sub(d, a), sub(c, b), sub(d, b));
    let q = [r12, r34, r13, r14, r23, r24].map(|v| dot(v, v));
    // √ is monotone and correctly rounded, so √max = max √: the reference's s exactly.
    let s = max(max(max(q[0], q[1]), max(q[2], q[3])), max(q[4], q[5])).sqrt();
    let ok = regular(a, c, r12, r34, s);
    (analytic_fan(r13, r14, r24, r23), ok)
}

/// Evaluates all 28 pairs of one frame with `lane`, then repairs flagged pairs.
#[inline(always)]
fn pairs(
    ends: &Endpoints,
    method: Method,
    out: &mut [f64; COORDS],
    lane: impl Fn(Point, Point, Point, Point) -> (f64, bool),
) {
    // Structure of arrays: lane k holds pair k = (i, j), A B from S_i and C D from S_j.
    let mut p = [[[0.0; COORDS]; 3]; 4];
    for (k, &(i, j)) in PAIRS.iter().enumerate() {
        let corners = [ends.start[i], ends.end[i], ends.start[j], ends.end[j]];
        for (lanes, point) in p.iter_mut().zip(corners) {
            for (lane, x) in lanes.iter_mut().zip(point) {
                lane[k] = x;
            }
        }
    }
    let mut flagged = [false; COORDS];
    for k in 0..COORDS {
        let point = |m: usize| [p[m][0][k], p[m][1][k], p[m][2][k]];
        let (value, ok) = lane(point(0), point(1), point(2), point(3));
        out[k] = value;
        flagged[k] = !ok;
    }
    for (k, &(i, j)) in PAIRS.iter().enumerate() {
        if flagged[k] {
            let (a, b, c, d) = (ends.start[i], ends.end[i], ends.start[j], ends.end[j]);
            out[k] = dgli_pair(a, b, c, d, method);
        }
    }
}

/// The 28 raw (not normalised) coordinates of one frame.
#[inline(always)]
pub(crate) fn frame(ends: &Endpoints, method: Method, out: &mut [f64; COORDS]) {
    match method {
        Method::ForwardDifference { eps } => {
            pairs(ends, method, out, |a, b, c, d| fd_lane(a, b, c, d, eps));
        }
        Method::Analytic => pairs(ends, method, out, analytic_lane),
        Method::Legacy => {
            for (k, &(i, j)) in PAIRS.iter().enumerate() {
                let (a, b, c, d) = (ends.start[i], ends.end[i], ends.start[j], ends.end[j]);
                out[k] = dgli_pair(a, b, c, d, method);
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
