//! Tiny 3-vector helpers on `[f64; 3]` (the crate's only geometry type).

pub(crate) type Point = [f64; 3];

#[inline(always)]
pub(crate) fn sub(a: Point, b: Point) -> Point {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

#[inline(always)]
pub(crate) fn dot(a: Point, b: Point) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
pub(crate) fn cross(a: Point, b: Point) -> Point {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
pub(crate) fn norm(a: Point) -> f64 {
    dot(a, a).sqrt()
}

/// `p + eps * e3`: the vertical lift of the dGLI.
#[inline(always)]
pub(crate) fn lift(p: Point, eps: f64) -> Point {
    [p[0], p[1], p[2] + eps]
}

#[inline(always)]
pub(crate) fn clamp01(x: f64) -> f64 {
    // Written with comparisons (not `f64::clamp`) so it if-converts to selects in the kernel.
    let x = if x < 0.0 { 0.0 } else { x };
    if x > 1.0 { 1.0 } else { x }
}

/// Squared minimum distance between the closed segments `p1 q1` and `p2 q2`.
///
/// Ericson's closest-point algorithm (Real-Time Collision Detection, 5.1.9), written with
/// selects instead of branches so the batch kernel can vectorise the very same arithmetic.
/// Zero-length segments are handled (`a == 0` or `e == 0`).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn segment_distance_sq(
    d1: Point, // q1 - p1
    d2: Point, // q2 - p2
    r: Point,  // p1 - p2
) -> f64 {
    let a = dot(d1, d1);
    let e = dot(d2, d2);
    let b = dot(d1, d2);
    let c = dot(d1, r);
    let f = dot(d2, r);
    let denom = a * e - b * b;
    // Closest point of the infinite line 1 to line 2, clamped; arbitrary (0) when parallel.
    let s0 = if denom > 0.0 {
        clamp01((b * f - c * e) / denom)
    } else {
        0.0
    };
    let t0 = if e > 0.0 { (b * s0 + f) / e } else { 0.0 };
    let t = clamp01(t0);
    // If t had to be clamped (or segment 2 is a point), recompute s for the clamped t.
    let s1 = if a > 0.0 {
        clamp01((b * t - c) / a)
    } else {
        0.0
    };
    let s = if t != t0 || e <= 0.0 { s1 } else { s0 };
    let w = [
        r[0] + d1[0] * s - d2[0] * t,
        r[1] + d1[1] * s - d2[1] * t,
        r[2] + d1[2] * s - d2[2] * t,
    ];
    dot(w, w)
}

/// Squared distance from point `p` to the closed segment from `a` to `b`.
pub(crate) fn point_segment_distance_sq(p: Point, a: Point, b: Point) -> f64 {
    segment_distance_sq([0.0; 3], sub(b, a), sub(p, a))
}
