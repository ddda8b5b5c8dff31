//! Decimal text to f32, correctly rounded: the `fast-float2` crate, with the standard
//! library's parser for the error cases.
//!
//! A hand-written parser was here until a same-run measurement inside the reader found
//! the crate no slower (docs/PERFORMANCE.md, "The decimal parser: `fast-float2` inside
//! the reader").

use super::attrs::shown;

/// `s` as a finite f32, correctly rounded, or why not. Accepts what `str::parse::<f32>`
/// accepts after trimming whitespace (the tests check the crate accepts nothing more).
pub(super) fn parse_f32(s: &str) -> std::result::Result<f32, String> {
    if let Ok(v) = fast_float2::parse::<f32, _>(s)
        && v.is_finite()
    {
        return Ok(v);
    }
    let x: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{} is not a number", shown(s)))?;
    if !x.is_finite() {
        return Err(format!("{} is not a finite 32-bit float", shown(s)));
    }
    Ok(x)
}

/// The finite number at the start of `b`, correctly rounded, and the bytes it spans (the
/// caller checks what follows); `None` when `b` does not start with one.
#[inline]
pub(super) fn parse_prefix_f32(b: &[u8]) -> Option<(f32, usize)> {
    let (v, n): (f32, usize) = fast_float2::parse_partial(b).ok()?;
    v.is_finite().then_some((v, n))
}

#[cfg(test)]
mod tests {
    use super::{parse_f32, parse_prefix_f32};

    /// A xorshift64 stream from `seed` (nonzero): reproducible test inputs.
    fn xorshift(mut x: u64) -> impl FnMut() -> u64 {
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        }
    }

    /// Both reader paths give `str::parse`'s bits for `text`, the prefix parser stopping
    /// at the quote after it as in an attribute value.
    fn check(text: &str) {
        let want: f32 = text.parse().expect("valid");
        assert_eq!(
            parse_f32(text).map(f32::to_bits),
            Ok(want.to_bits()),
            "{text}"
        );
        let quoted = format!("{text}\"");
        assert_eq!(
            parse_prefix_f32(quoted.as_bytes()).map(|(v, n)| (v.to_bits(), n)),
            Some((want.to_bits(), text.len())),
            "{text}"
        );
    }

    #[test]
    fn decimal_parse_matches_std_on_shortest_f32_output() {
        // Every 4099th f32 bit pattern, as the writer prints it (ryu, shortest).
        let mut buf = ryu::Buffer::new();
        for bits in (0..=u32::MAX).step_by(4099) {
            let v = f32::from_bits(bits);
            if v.is_finite() {
                check(buf.format_finite(v));
            }
        }
    }

    #[test]
    fn decimal_parse_matches_std_on_random_decimals() {
        // Random mantissas of 1..=17 digits with random decimal points and exponents.
        let mut next = xorshift(0x9E37_79B9_7F4A_7C15);
        for _ in 0..400_000 {
            let digits = 1 + next() % 17;
            let m = next() % 10u64.pow(digits as u32);
            let point = next() % (digits + 1);
            let mut text = format!("{m:0width$}", width = digits as usize);
            text.insert(point as usize, '.');
            if text.ends_with('.') {
                text.push('0');
            }
            if next().is_multiple_of(3) {
                text.push_str(&format!("e-{}", next() % 12));
            }
            check(&text);
        }
    }

    #[test]
    fn decimal_parse_matches_std_next_to_f32_rounding_midpoints() {
        // Decimals of 15-16 significant digits within 64 f64 ulps of the point halfway
        // between two neighbouring f32s, where a parser that rounds twice goes wrong.
        let mut next = xorshift(0x2545_F491_4F6C_DD1D);
        for _ in 0..200_000 {
            let v = f32::from_bits(0x3586_37BD + (next() % 0x1A00_0000) as u32);
            let up = f32::from_bits(v.to_bits() + 1);
            let mid = (f64::from(v) + f64::from(up)) / 2.0;
            let nudge = (next() % 129) as i64 - 64;
            let near = f64::from_bits((mid.to_bits() as i64 + nudge) as u64);
            let digits = 15 + (next() % 2) as usize;
            check(&format!("{:.*e}", digits - 1, near));
        }
    }

    #[test]
    fn decimal_parse_matches_std_on_long_and_odd_decimals() {
        for text in [
            "0",
            "-0",
            "0.0",
            "-0.0",
            "1",
            "1.5",
            "0.1",
            "16777217",
            "16777219",
            "0.026315789473684211",
            "3.4028235e38",
            "1.1754944e-38",
            "1e-45",
            "123456789012345678",
            "1.00000005960464477539",
            "0.000000059604644775390625",
            "2.5e-3",
            "7E2",
            "+1",
            ".5",
            "1.",
        ] {
            check(text);
        }
        for bad in [
            "",
            "-",
            ".",
            "e5",
            "1e",
            "nan",
            "inf",
            "-infinity",
            "1e39",
            "0x10",
        ] {
            assert!(parse_f32(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_f32(" 0.5\n"), Ok(0.5), "trimmed as before");
        // Stops at the first byte that is not part of the number.
        assert_eq!(parse_prefix_f32(b"1x"), Some((1.0, 1)));
        assert_eq!(parse_prefix_f32(b"1.2.3"), Some((1.2, 3)));
        assert_eq!(parse_prefix_f32(b"1e\""), Some((1.0, 1)));
        assert_eq!(parse_prefix_f32(b"inf\""), None);
        assert_eq!(parse_prefix_f32(b"\""), None);
    }

    #[test]
    fn decimal_parse_accepts_exactly_what_std_accepts() {
        // Random short texts of number-like bytes: `parse_f32` takes a text exactly
        // when `str::parse` does (after trimming) with a finite result, with its bits.
        let mut next = xorshift(0x0123_4567_89AB_CDEF);
        let alphabet = b"0123456789000..--++eEiInNfFaAtTyY x_";
        for _ in 0..300_000 {
            let len = (next() % 12) as usize;
            let text: String = (0..len)
                .map(|_| char::from(alphabet[(next() % alphabet.len() as u64) as usize]))
                .collect();
            let want = text.trim().parse::<f32>().ok().filter(|v| v.is_finite());
            assert_eq!(
                parse_f32(&text).ok().map(f32::to_bits),
                want.map(f32::to_bits),
                "{text:?}"
            );
        }
    }
}
