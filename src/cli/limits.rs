//! Value parsers for numeric options: every number is checked when the command line is
//! parsed (exit 2, clap names the option), so NaN, infinities, negative or huge values never
//! reach the work. The limits are listed in `docs/RELIABILITY.md`.

use std::ops::RangeInclusive;

/// Most worker threads `--threads` accepts.
pub const MAX_THREADS: u64 = 256;
/// Most solver substeps per frame or iterations per substep.
pub const MAX_SOLVER_PASSES: u64 = 1000;
/// Largest `--rate`, Hz.
pub const MAX_RATE_HZ: f64 = 10_000.0;
/// Largest `--max-offset`, m.
pub const MAX_OFFSET_M: f64 = 10.0;
/// Largest `--eps`, m.
pub const MAX_EPS_M: f64 = 1.0;
/// Largest `--offset` (border vertices).
pub const MAX_CORNER_OFFSET: u64 = 100_000;
/// Largest `--image-size` of `extract-dgli` (pixels per side; the table gets side² columns).
pub const MAX_IMAGE_SIZE: u64 = 1024;

/// A finite float in `range`, or an error saying what was expected.
fn float_in(
    s: &str,
    range: RangeInclusive<f64>,
    open_low: bool,
    unit: &str,
) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a number{unit}, found `{s}`"))?;
    let (lo, hi) = (*range.start(), *range.end());
    let low_ok = if open_low { v > lo } else { v >= lo };
    if !(v.is_finite() && low_ok && v <= hi) {
        let low = if open_low { "above" } else { "from" };
        return Err(format!(
            "must be a finite number {low} {lo} up to {hi}{unit}"
        ));
    }
    Ok(v)
}

/// An integer in `range`.
fn count_in(s: &str, range: RangeInclusive<u64>) -> Result<u64, String> {
    let v: u64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a whole number in {range:?}, found `{s}`"))?;
    if !range.contains(&v) {
        return Err(format!("must be in {range:?}"));
    }
    Ok(v)
}

/// `--threads`: 1..=[`MAX_THREADS`].
pub fn threads(s: &str) -> Result<usize, String> {
    count_in(s, 1..=MAX_THREADS).map(|v| v as usize)
}

/// `--substeps`, `--iterations`: 1..=[`MAX_SOLVER_PASSES`].
pub fn solver_passes(s: &str) -> Result<u32, String> {
    count_in(s, 1..=MAX_SOLVER_PASSES).map(|v| v as u32)
}

/// `--rate`: above 0 up to [`MAX_RATE_HZ`] Hz.
pub fn rate_hz(s: &str) -> Result<f64, String> {
    float_in(s, 0.0..=MAX_RATE_HZ, true, " Hz")
}

/// `--duration`: 0 up to [`clothtool::episode::MAX_DURATION_S`] s.
pub fn duration_s(s: &str) -> Result<f64, String> {
    float_in(s, 0.0..=clothtool::episode::MAX_DURATION_S, false, " s")
}

/// `--max-offset`: 0 up to [`MAX_OFFSET_M`] m.
pub fn offset_m(s: &str) -> Result<f32, String> {
    float_in(s, 0.0..=MAX_OFFSET_M, false, " m").map(|v| v as f32)
}

/// `--eps`: above 0 up to [`MAX_EPS_M`] m.
pub fn eps_m(s: &str) -> Result<f64, String> {
    float_in(s, 0.0..=MAX_EPS_M, true, " m")
}

/// `--offset`: 0..=[`MAX_CORNER_OFFSET`].
pub fn corner_offset(s: &str) -> Result<usize, String> {
    count_in(s, 0..=MAX_CORNER_OFFSET).map(|v| v as usize)
}

/// `extract-dgli --image-size`: 1..=[`MAX_IMAGE_SIZE`].
pub fn image_size(s: &str) -> Result<usize, String> {
    count_in(s, 1..=MAX_IMAGE_SIZE).map(|v| v as usize)
}

/// `render --every`: at least 1.
pub fn every(s: &str) -> Result<u32, String> {
    count_in(s, 1..=u64::from(u32::MAX)).map(|v| v as u32)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_numbers_are_refused_with_the_range() {
        for bad in ["NaN", "nan", "inf", "-inf", "-5", "1e300", "", "x"] {
            assert!(offset_m(bad).is_err(), "{bad}");
            assert!(rate_hz(bad).is_err(), "{bad}");
            assert!(duration_s(bad).is_err(), "{bad}");
            assert!(eps_m(bad).is_err(), "{bad}");
        }
        assert!(rate_hz("0").is_err(), "rate is open at 0");
        assert_eq!(offset_m("0"), Ok(0.0));
        assert_eq!(rate_hz("10"), Ok(10.0));
        let e = offset_m("-5").expect_err("negative");
        assert!(e.contains("0") && e.contains("10"), "{e}");
        for bad in ["-1", "0", "20000", "18446744073709551616", "1.5", "NaN"] {
            assert!(threads(bad).is_err(), "{bad}");
        }
        assert_eq!(threads("2"), Ok(2));
        assert!(corner_offset("18446744073709551615").is_err());
        assert!(image_size("100000").is_err());
        assert_eq!(image_size("64"), Ok(64));
        assert!(every("0").is_err());
    }
}
