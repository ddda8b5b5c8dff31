//! Decimal text to f32, correctly rounded.

use super::attrs::shown;
pub(super) fn parse_f32(s: &str) -> std::result::Result<f32, String> {
    if let Some((v, n)) = parse_decimal_f32(s.as_bytes())
        && n == s.len()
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

/// Parses a plain decimal (`-?digits[.digits][e[+-]digits]`, at most 19 significant
/// digits) at the start of `b`, correctly rounded to f32. Returns the value and the
/// bytes consumed (the caller checks what follows), or `None` for anything else, including
/// the rare inputs whose rounding it cannot prove (the caller then uses the general
/// parser, so results are always those of `str::parse::<f32>`).
///
/// Method: the mantissa `m` (< 2^64, exact) and power of ten `k` give `m * 10^k`.
/// When `m < 2^53` and `|k| <= 22` both are exact f64s, so one f64 multiply or divide
/// is the correctly rounded f64 of the true value. Narrowing that to f32 is correct
/// unless the f64 lies exactly halfway between two f32s (then the true value may be
/// on either side); that pattern, and results outside the normal f32 range, fall back.
pub(crate) fn parse_decimal_f32(b: &[u8]) -> Option<(f32, usize)> {
    let (d, n) = scan_decimal(b)?;
    Some((d.to_f32()?, n))
}

/// A decimal `(-1)^neg * m * 10^k` as scanned, before rounding.
#[derive(Clone, Copy)]
pub(super) struct Decimal {
    m: u64,
    k: i32,
    neg: bool,
}

/// Scans `-?digits[.digits][e[+-]digits]` at the start of `b` (see [`parse_decimal_f32`]).
// Inlined whole into the vertex loop: returned through memory, the scanned value
// cost a store-forwarding stall on every coordinate (perf annotate).
#[inline(always)]
pub(super) fn scan_decimal(b: &[u8]) -> Option<(Decimal, usize)> {
    match scan_short_decimal(b) {
        Some(hit) => hit,
        None => scan_decimal_general(b),
    }
}

/// [`scan_decimal_general`] for the common shape, a number of at most 16 digits with
/// no exponent and eight bytes readable from the start of each run of digits (as in an
/// attribute value with a tag after it), with no loop over digits: each
/// run of digits (the integer part, then up to two pieces of the fraction) is read
/// eight bytes at a time, its length found from a mask of the bytes that are not
/// digits. `None` when `b` is not of that shape (the general scanner then reads it);
/// otherwise the general scanner's result, to the bit (the tests compare them).
///
/// With at most 16 digits the mantissa is exact in a `u64` and the general scanner's
/// digit count (at most 16) never reaches its limit of 19, so its only rejection left
/// is the same `m >= 2^53`.
#[inline(always)]
fn scan_short_decimal(b: &[u8]) -> Option<Option<(Decimal, usize)>> {
    const POW10: [u64; 9] = [
        1,
        10,
        100,
        1_000,
        10_000,
        100_000,
        1_000_000,
        10_000_000,
        100_000_000,
    ];
    let neg = *b.first()? == b'-';
    let sign = usize::from(neg);
    // 24 bytes hold the longest shape read here: seven integer digits, the point and
    // two words of fraction digits (the second read only after a full first one).
    let w = b.get(sign..sign + 24)?;
    let (int, int_len) = digits8(&w[..8]);
    if int_len == 8 {
        return None;
    }
    // The fraction's words are read whether or not they are used, and their lengths
    // chosen by selects rather than branches: how many digits a value has varies from
    // value to value, so a branch on it would often be mispredicted.
    let dot = w[int_len] == b'.';
    let at = int_len + usize::from(dot);
    let (f1, n1) = digits8(&w[at..at + 8]);
    let (f1, n1) = if dot { (f1, n1) } else { (0, 0) };
    let (f2, n2) = digits8(&w[at + n1..at + n1 + 8]);
    let (f2, n2) = if n1 == 8 { (f2, n2) } else { (0, 0) };
    let frac_len = n1 + n2;
    if n2 == 8 || int_len + frac_len > 16 || matches!(w[at + frac_len], b'e' | b'E') {
        return None;
    }
    // At most 16 digits: no overflow.
    let m = (int * POW10[n1] + f1) * POW10[n2] + f2;
    let i = sign + at + frac_len;
    if int_len + frac_len == 0 || m >= 1 << 53 {
        return Some(None);
    }
    Some(Some((
        Decimal {
            m,
            k: -(frac_len as i32),
            neg,
        },
        i,
    )))
}

/// The leading decimal digits of `chunk` (up to all eight) as a number, and how many.
#[inline(always)]
fn digits8(chunk: &[u8]) -> (u64, usize) {
    let v = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
    // Byte by byte: `d = c ^ '0'` is the digit's value for `'0'..='9'`; a byte is a
    // digit when `d < 10`, that is when its top bit is clear and its low seven bits
    // plus 0x76 stay below 0x80 (no carry crosses bytes: 0x7F + 0x76 < 0x100).
    let d = v ^ 0x3030_3030_3030_3030;
    let not_digit =
        (((d & 0x7F7F_7F7F_7F7F_7F7F) + 0x7676_7676_7676_7676) | d) & 0x8080_8080_8080_8080;
    let n = (not_digit.trailing_zeros() / 8) as usize;
    // The `n` digits moved to the top bytes (dropping the bytes after them), as if
    // after `8 - n` leading zeros; the first digit, the lowest byte, is the most
    // significant. No digit at all shifts by 64, which `checked_shl` makes 0 without
    // a branch.
    let digits = d.checked_shl(8 * (8 - n) as u32).unwrap_or(0);
    (swar8(digits), n)
}

/// The scanner for any decimal of the grammar (see [`parse_decimal_f32`]).
#[inline(never)]
fn scan_decimal_general(b: &[u8]) -> Option<(Decimal, usize)> {
    let mut i = 0;
    let neg = b.first() == Some(&b'-');
    if neg {
        i += 1;
    }
    let mut m: u64 = 0;
    let mut digits = 0u32;
    let mut k: i32 = 0;
    let int_len = read_digits(b, &mut i, &mut m, &mut digits);
    let mut frac_len = 0;
    if b.get(i) == Some(&b'.') {
        i += 1;
        frac_len = read_digits(b, &mut i, &mut m, &mut digits);
        k -= frac_len as i32;
    }
    if int_len + frac_len == 0 || digits > 19 {
        return None;
    }
    if matches!(b.get(i), Some(b'e' | b'E')) {
        i += 1;
        let eneg = match b.get(i) {
            Some(b'-') => {
                i += 1;
                true
            }
            Some(b'+') => {
                i += 1;
                false
            }
            _ => false,
        };
        let estart = i;
        let mut e: i32 = 0;
        while let Some(&c) = b.get(i) {
            if !c.is_ascii_digit() || i - estart > 4 {
                break;
            }
            e = e * 10 + i32::from(c - b'0');
            i += 1;
        }
        if i == estart {
            return None;
        }
        k += if eneg { -e } else { e };
    }
    if m >= 1 << 53 {
        return None;
    }
    Some((Decimal { m, k, neg }, i))
}

/// Eight digit values (0..=9), one per byte, the lowest byte most significant, as a
/// number.
#[inline]
fn swar8(v: u64) -> u64 {
    let v = v.wrapping_mul(10) + (v >> 8);
    ((v & 0x0000_00FF_0000_00FF).wrapping_mul(100 + (1_000_000 << 32))
        + ((v >> 16) & 0x0000_00FF_0000_00FF).wrapping_mul(1 + (10_000 << 32)))
        >> 32
}

impl Decimal {
    /// The correctly rounded f32, or `None` where exactness is not proven.
    ///
    /// `m * 10^k` is computed in f64: for `0 <= k <= 22` one multiply of two exact f64s
    /// (so the f64 is the correctly rounded one), for `-22 <= k < 0` one multiply by the
    /// f64 nearest `10^k` (no divide: about a third of this function's time went to
    /// `divsd`), whose two roundings leave it within 2 f64 ulps of the true value. The
    /// f64 then narrows to the correctly rounded f32 unless an f32 rounding midpoint may
    /// lie between it and the true value: midpoints are the f64s whose low 29 bits are
    /// `0x1000_0000`, so any f64 within `MIDPOINT_MARGIN` of that pattern falls back to
    /// the general parser (about 1 input in 30 million).
    #[inline]
    pub(super) fn to_f32(self) -> Option<f32> {
        const POW10: [f64; 23] = [
            1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
            1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
        ];
        const NEG_POW10: [f64; 23] = [
            1e0, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12, 1e-13,
            1e-14, 1e-15, 1e-16, 1e-17, 1e-18, 1e-19, 1e-20, 1e-21, 1e-22,
        ];
        /// Distance (in f64 bit patterns) from a midpoint under which a result is not
        /// trusted: the error bound is 2 ulps (4 counted in the binade below a power of
        /// two), doubled for margin.
        const MIDPOINT_MARGIN: u64 = 8;
        let Decimal { m, k, neg } = self;
        // `m < 2^53`, so the signed conversion (one instruction) is exact too.
        let mf = m as i64 as f64;
        let (d, exact) = if m == 0 {
            (0.0, true)
        } else if (0..=22).contains(&k) {
            (mf * POW10[k as usize], true)
        } else if (-22..0).contains(&k) {
            (mf * NEG_POW10[(-k) as usize], false)
        } else {
            return None;
        };
        if d != 0.0 {
            let low = d.to_bits() & 0x1FFF_FFFF;
            let margin = if exact { 0 } else { MIDPOINT_MARGIN };
            // Outside the normal f32 range, or (near) halfway between two f32s.
            if !(f64::from(f32::MIN_POSITIVE)..=f64::from(f32::MAX)).contains(&d)
                || low.abs_diff(0x1000_0000) <= margin
            {
                return None;
            }
        }
        let v = d as f32;
        Some(if neg { -v } else { v })
    }
}

/// Appends the decimal digits at `b[*i..]` to `m`, eight at a time where possible
/// (SWAR), and returns how many it read. `digits` over-counts significant digits
/// (never under-counts), which only sends more inputs to the general parser.
fn read_digits(b: &[u8], i: &mut usize, m: &mut u64, digits: &mut u32) -> usize {
    let start = *i;
    while *digits <= 11 {
        let Some(chunk) = b.get(*i..*i + 8) else {
            break;
        };
        let v = u64::from_le_bytes(chunk.try_into().expect("8 bytes"));
        let all_digits = ((v & 0xF0F0_F0F0_F0F0_F0F0)
            | (((v.wrapping_add(0x0606_0606_0606_0606)) & 0xF0F0_F0F0_F0F0_F0F0) >> 4))
            == 0x3333_3333_3333_3333;
        if !all_digits {
            break;
        }
        let v = swar8(v - 0x3030_3030_3030_3030);
        *m = m.wrapping_mul(100_000_000).wrapping_add(v);
        if *m != 0 {
            *digits += 8;
        }
        *i += 8;
    }
    while let Some(&c) = b.get(*i) {
        if !c.is_ascii_digit() || *digits >= 20 {
            break;
        }
        *m = m.wrapping_mul(10).wrapping_add(u64::from(c - b'0'));
        *digits += u32::from(*m != 0);
        *i += 1;
    }
    *i - start
}

#[cfg(test)]
mod tests {
    use super::{parse_decimal_f32, scan_decimal, scan_decimal_general, scan_short_decimal};

    /// The scanner's result as plain values, to compare.
    fn scanned(r: Option<(super::Decimal, usize)>) -> Option<(u64, i32, bool, usize)> {
        r.map(|(d, n)| (d.m, d.k, d.neg, n))
    }

    #[test]
    fn the_short_decimal_scanner_is_the_general_one() {
        // Random digits, points, signs, exponents and other bytes, each cut at every
        // length so the eight-byte reads meet the end of the input everywhere.
        let mut next = xorshift(0x0123_4567_89AB_CDEF);
        let alphabet = b"0123456789000.-eE+\"x /\xff";
        let mut texts: Vec<Vec<u8>> = vec![
            b"0.0032729574\"/>".to_vec(),
            b"-0.118421055\" y=\"-0.25\"/>".to_vec(),
            b"1234567.12345678\"".to_vec(),
            b"1234567.123456789\"".to_vec(),
            b"12345678.5\"".to_vec(),
            b"9007199254740993\"".to_vec(),
            b"9007199254740992\"".to_vec(),
            b".12345678901234567\"".to_vec(),
            b"-.5e3\"".to_vec(),
            b"1.\"".to_vec(),
            b"-\"".to_vec(),
            b".\"".to_vec(),
        ];
        for _ in 0..200_000 {
            let len = (next() % 28) as usize;
            let mut t: Vec<u8> = (0..len)
                .map(|_| alphabet[(next() % alphabet.len() as u64) as usize])
                .collect();
            if next().is_multiple_of(2) {
                // Mostly numbers: digits, a point, more digits.
                let int = (next() % 10) as usize;
                let frac = (next() % 19) as usize;
                let mut n: Vec<u8> = (0..int).map(|_| b'0' + (next() % 10) as u8).collect();
                n.push(b'.');
                n.extend((0..frac).map(|_| b'0' + (next() % 10) as u8));
                n.extend_from_slice(&t);
                t = n;
            }
            texts.push(t);
        }
        let mut short = 0;
        for t in &texts {
            for cut in 0..=t.len() {
                let b = &t[..cut];
                short += u32::from(matches!(scan_short_decimal(b), Some(Some(_))));
                assert_eq!(
                    scanned(scan_decimal(b)),
                    scanned(scan_decimal_general(b)),
                    "{:?}",
                    String::from_utf8_lossy(b)
                );
            }
        }
        assert!(
            short > 150_000,
            "the short scanner reads many of them: {short}"
        );
    }

    /// A xorshift64 stream from `seed` (nonzero): reproducible test inputs.
    fn xorshift(mut x: u64) -> impl FnMut() -> u64 {
        move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        }
    }

    fn check(text: &str) {
        let quoted = format!("{text}\"");
        let want: f32 = text.parse().expect("valid");
        if let Some((got, n)) = parse_decimal_f32(quoted.as_bytes()) {
            assert_eq!(got.to_bits(), want.to_bits(), "{text}");
            assert_eq!(n, text.len());
        }
    }

    #[test]
    fn fast_decimal_parse_matches_std_on_shortest_f32_output() {
        // Every 4099th f32 bit pattern, as the writer prints it (ryu, shortest).
        let mut buf = ryu::Buffer::new();
        let mut hits = 0;
        for bits in (0..=u32::MAX).step_by(4099) {
            let v = f32::from_bits(bits);
            if !v.is_finite() {
                continue;
            }
            let text = buf.format_finite(v);
            check(text);
            hits += u32::from(parse_decimal_f32(format!("{text}\"").as_bytes()).is_some());
        }
        assert!(
            hits > 100_000,
            "the fast path must cover most values: {hits}"
        );
    }

    #[test]
    fn fast_decimal_parse_matches_std_on_random_decimals() {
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
    fn fast_decimal_parse_matches_std_next_to_f32_rounding_midpoints() {
        // Decimals of 15-16 significant digits (so the mantissa fits 2^53 and the fast
        // path may take them) within 64 f64 ulps of the point halfway between two
        // neighbouring f32s, where the multiply by an inexact 10^-k could round the wrong
        // way: each must parse as std does, the ones nearest the midpoint by falling back.
        let mut next = xorshift(0x2545_F491_4F6C_DD1D);
        let mut fast = 0;
        for _ in 0..200_000 {
            // A normal f32 in [1e-6, 4.5e9), the midpoint to its successor (exact in f64).
            let v = f32::from_bits(0x3586_37BD + (next() % 0x1A00_0000) as u32);
            let up = f32::from_bits(v.to_bits() + 1);
            let mid = (f64::from(v) + f64::from(up)) / 2.0;
            let nudge = (next() % 129) as i64 - 64;
            let near = f64::from_bits((mid.to_bits() as i64 + nudge) as u64);
            let digits = 15 + (next() % 2) as usize;
            let text = format!("{:.*e}", digits - 1, near);
            check(&text);
            fast += u32::from(parse_decimal_f32(format!("{text}\"").as_bytes()).is_some());
        }
        assert!(fast > 100_000, "most of them take the fast path: {fast}");
    }

    #[test]
    fn fast_decimal_parse_matches_std_on_long_and_odd_decimals() {
        for text in [
            "0",
            "-0",
            "0.0",
            "-0.0",
            "1",
            "1.5",
            "0.1",
            "0.2",
            "0.3",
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
        ] {
            check(text);
        }
        for bad in ["", "-", ".", "e5", "1e", "+1", "nan", "inf"] {
            assert!(parse_decimal_f32(bad.as_bytes()).is_none(), "{bad}");
        }
        // Stops at the first byte that is not part of the number.
        assert_eq!(parse_decimal_f32(b"1x"), Some((1.0, 1)));
        assert_eq!(parse_decimal_f32(b"1.2.3"), Some((1.2, 3)));
    }
}
