//! Shared helpers of the integration tests: generated cloth states.

#![allow(dead_code)]

/// A smooth, noisy state of an `n x n` grid of side `side` (metres): a flat square with
/// vertical bumps of up to `0.1 side` and in-plane noise of up to 5 % of the spacing, so
/// no two border segments come close to each other.
pub fn wavy_grid(
    n: usize,
    side: f64,
    [k1, k2, amp, phase]: [f64; 4],
    noise: &[f64],
) -> Vec<[f64; 3]> {
    let h = side / (n - 1) as f64;
    (0..n * n)
        .map(|p| {
            let (r, c) = ((p / n) as f64, (p % n) as f64);
            let (x, y) = (c * h, r * h);
            let e = |k: usize| noise[(3 * p + k) % noise.len()];
            let z = amp * side * 0.1 * ((k1 * x / side + phase).sin() * (k2 * y / side).cos());
            [
                x + 0.05 * h * e(0),
                y + 0.05 * h * e(1),
                z + 0.05 * h * e(2),
            ]
        })
        .collect()
}

/// Relabels a grid: new particle `(r, c)` is old particle `f(r, c)`.
pub fn relabel(
    p: &[[f64; 3]],
    n: usize,
    f: impl Fn(usize, usize) -> (usize, usize),
) -> Vec<[f64; 3]> {
    (0..n * n)
        .map(|q| {
            let (r, c) = f(q / n, q % n);
            p[r * n + c]
        })
        .collect()
}

/// `|a - b| <= atol + rtol * max(|a|, |b|)`, NaN equal to NaN.
pub fn close(a: f64, b: f64, atol: f64, rtol: f64) -> bool {
    (a.is_nan() && b.is_nan()) || (a - b).abs() <= atol + rtol * a.abs().max(b.abs())
}
