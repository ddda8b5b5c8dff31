//! Property tests of the invariances and symmetries of spec §2.2 and §4, and of the
//! degenerate-pair rules of spec §1.3 and §2.5.

mod common;

use common::{close, relabel, wavy_grid};
use dgli::{Border, Method, PairClass, coords, dgli_pair, gli, pair_class, pair_index};
use proptest::prelude::*;

/// Grid states: size, side (m), shape parameters and noise.
fn grid_state() -> impl Strategy<Value = (usize, Vec<[f64; 3]>)> {
    (
        6usize..=12,
        0.2f64..1.5,
        [0.5f64..3.0, 0.5f64..3.0, -1.0f64..1.0, 0.0f64..6.3],
        prop::collection::vec(-1.0f64..1.0, 64),
    )
        .prop_map(|(n, side, shape, noise)| (n, wavy_grid(n, side, shape, &noise)))
}

fn values(n: usize, p: &[[f64; 3]], method: Method) -> [f64; 28] {
    let segments = Border::grid(n, n)
        .expect("n >= 6")
        .segments(1)
        .expect("offset 1");
    coords(p, &segments, method)
}

fn map(p: &[[f64; 3]], f: impl Fn([f64; 3]) -> [f64; 3]) -> Vec<[f64; 3]> {
    p.iter().copied().map(f).collect()
}

// Tolerances. Analytic: the identities are exact, rounding gives ~1e-13 relative (1e-9 is
// generous). Forward difference: exact up to rounding of Ω (~1e-16) amplified by 1/ε = 1e5,
// so the spec's dgli tolerance (1e-6 absolute and relative) applies.
const AN: (f64, f64) = (1e-9, 1e-9);
const FD: (f64, f64) = (1e-6, 1e-6);

fn assert_related(
    got: &[f64; 28],
    want: impl Fn(usize) -> f64,
    (atol, rtol): (f64, f64),
) -> Result<(), TestCaseError> {
    for (k, &g) in got.iter().enumerate() {
        let w = want(k);
        prop_assert!(close(g, w, atol, rtol), "coordinate {}: {} vs {}", k, g, w);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn translation_invariant((n, p) in grid_state(), t in prop::array::uniform3(-3.0f64..3.0)) {
        let q = map(&p, |x| [x[0] + t[0], x[1] + t[1], x[2] + t[2]]);
        for (method, tol) in [(Method::Analytic, AN), (Method::FD, FD)] {
            let (v, w) = (values(n, &p, method), values(n, &q, method));
            // Translating by metres loses bits of the centimetre differences: scale atol.
            let tol = (tol.0 * (1.0 + t.iter().map(|x| x.abs()).sum::<f64>()), tol.1);
            assert_related(&w, |k| v[k], tol)?;
        }
    }

    #[test]
    fn rotation_about_vertical_axis_invariant((n, p) in grid_state(), angle in 0.0f64..6.3) {
        let (s, c) = angle.sin_cos();
        let q = map(&p, |x| [c * x[0] - s * x[1], s * x[0] + c * x[1], x[2]]);
        for (method, tol) in [(Method::Analytic, AN), (Method::FD, FD)] {
            let (v, w) = (values(n, &p, method), values(n, &q, method));
            assert_related(&w, |k| v[k], tol)?;
        }
    }

    #[test]
    fn mirror_flips_sign((n, p) in grid_state(), angle in 0.0f64..6.3) {
        // Reflection in the vertical plane through the origin at `angle`.
        let (s, c) = (2.0 * angle).sin_cos();
        let q = map(&p, |x| [c * x[0] + s * x[1], s * x[0] - c * x[1], x[2]]);
        for (method, tol) in [(Method::Analytic, AN), (Method::FD, FD)] {
            let (v, w) = (values(n, &p, method), values(n, &q, method));
            assert_related(&w, |k| -v[k], tol)?;
        }
    }

    #[test]
    fn turning_over_flips_sign((n, p) in grid_state()) {
        // Rotation by π about the x axis: y -> -y, z -> -z.
        let q = map(&p, |x| [x[0], -x[1], -x[2]]);
        let (v, w) = (values(n, &p, Method::Analytic), values(n, &q, Method::Analytic));
        assert_related(&w, |k| -v[k], AN)?;
    }

    #[test]
    fn scaling_divides_by_lambda((n, p) in grid_state(), lambda in 0.1f64..10.0) {
        let q = map(&p, |x| x.map(|c| c * lambda));
        let (v, w) = (values(n, &p, Method::Analytic), values(n, &q, Method::Analytic));
        assert_related(&w, |k| v[k] / lambda, AN)?;
        // The forward difference scales exactly when ε scales with the positions.
        let eps = 1e-5;
        let v = values(n, &p, Method::ForwardDifference { eps });
        let w = values(n, &q, Method::ForwardDifference { eps: eps * lambda });
        assert_related(&w, |k| v[k] / lambda, FD)?;
    }

    #[test]
    fn label_rotation_shifts_segments_by_two((n, p) in grid_state()) {
        // P'[r, c] = P[c, n-1-r]: S'_i = S_{i+2 mod 8}, values unchanged.
        let q = relabel(&p, n, |r, c| (c, n - 1 - r));
        for (method, tol) in [(Method::Analytic, AN), (Method::FD, FD)] {
            let (v, w) = (values(n, &p, method), values(n, &q, method));
            let perm = |k: usize| {
                let (i, j) = dgli::PAIRS[k];
                v[pair_index((i + 2) % 8, (j + 2) % 8)]
            };
            assert_related(&w, perm, tol)?;
        }
    }

    #[test]
    fn label_transpose_reverses_and_negates((n, p) in grid_state()) {
        // P'[r, c] = P[c, r]: S'_i = reversed S_{7-i}, coordinate (i, j) = −(7-i, 7-j).
        // Exact for the analytic value only (the FD lift moves the other endpoint).
        let q = relabel(&p, n, |r, c| (c, r));
        let (v, w) = (values(n, &p, Method::Analytic), values(n, &q, Method::Analytic));
        let perm = |k: usize| {
            let (i, j) = dgli::PAIRS[k];
            -v[pair_index(7 - i, 7 - j)]
        };
        assert_related(&w, perm, AN)?;
    }

    #[test]
    fn fd_converges_to_analytic((n, p) in grid_state()) {
        // ≈ 0.2 ε/d relative (spec §2.3) with d ≥ 1 cm here: within 1e-3 relative.
        let (v, w) = (values(n, &p, Method::Analytic), values(n, &p, Method::FD));
        assert_related(&w, |k| v[k], (1e-6, 1e-3))?;
    }
}

/// Random segment pairs far enough apart for the identities to hold to rounding.
fn separated_pair() -> impl Strategy<Value = [[f64; 3]; 4]> {
    prop::array::uniform4(prop::array::uniform3(-1.0f64..1.0)).prop_filter(
        "regular",
        |[a, b, c, d]| {
            pair_class(*a, *b, *c, *d) == PairClass::Regular
                && dgli_pair(*a, *b, *c, *d, Method::Analytic).abs() < 1e3
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn dgli_is_symmetric_and_odd_under_double_reversal([a, b, c, d] in separated_pair()) {
        let v = dgli_pair(a, b, c, d, Method::Analytic);
        prop_assert!(close(dgli_pair(c, d, a, b, Method::Analytic), v, 1e-9, 1e-9));
        prop_assert!(close(dgli_pair(b, a, d, c, Method::Analytic), -v, 1e-9, 1e-9));
        prop_assert!(close(gli(c, d, a, b), gli(a, b, c, d), 1e-12, 1e-9));
        // Reversing one segment flips the linking number.
        prop_assert!(close(gli(b, a, c, d), -gli(a, b, c, d), 1e-12, 1e-9));
    }

    #[test]
    fn legacy_agrees_with_fd_on_separated_pairs([a, b, c, d] in separated_pair()) {
        // The double lift is a forward difference at 1.5 ε: O(ε) apart from the canonical FD.
        let (fd, legacy) = (dgli_pair(a, b, c, d, Method::FD), dgli_pair(a, b, c, d, Method::Legacy));
        prop_assume!(legacy != dgli::LEGACY_SENTINEL);
        prop_assert!(close(legacy, fd, 1e-3, 1e-2), "{} vs {}", legacy, fd);
    }

    #[test]
    fn shared_start_or_end_is_rigid(
        [a, b, c, d] in prop::array::uniform4(prop::array::uniform3(-1.0f64..1.0)),
        which in 0usize..2,
        scale in prop::sample::select(vec![1e-6, 1.0, 1e6]),
    ) {
        let s = |p: [f64; 3]| p.map(|x| x * scale);
        let (a, b, c, d) = (s(a), s(b), s(c), s(d));
        let (c, d) = if which == 0 { (a, d) } else { (c, b) }; // A = C or B = D
        prop_assert_eq!(pair_class(a, b, c, d), PairClass::Rigid);
        prop_assert_eq!(gli(a, b, c, d), 0.0);
        prop_assert_eq!(dgli_pair(a, b, c, d, Method::FD), 0.0);
        prop_assert_eq!(dgli_pair(a, b, c, d, Method::Analytic), 0.0);
    }

    #[test]
    fn touching_pairs_are_singular(
        [a, b, c] in prop::array::uniform3(prop::array::uniform3(-1.0f64..1.0)),
        t in 0.05f64..0.95,
        kind in 0usize..6,
    ) {
        let on_ab = [0, 1, 2].map(|k| a[k] + t * (b[k] - a[k]));
        let through = [0, 1, 2].map(|k| 2.0 * on_ab[k] - c[k]);
        let (c, d) = match kind {
            0 => (b, c),         // B = C
            1 => (c, a),         // A = D
            2 => (c, through),   // crossing at an interior point of both
            3 => (on_ab, c),     // T-contact
            4 => (a, b),         // identical
            _ => (b, a),         // reversed identical
        };
        prop_assert_eq!(pair_class(a, b, c, d), PairClass::Singular, "kind {}", kind);
        prop_assert!(dgli_pair(a, b, c, d, Method::FD).is_nan());
        prop_assert!(dgli_pair(a, b, c, d, Method::Analytic).is_nan());
        prop_assert!(gli(a, b, c, d).is_finite());
    }

    #[test]
    fn near_contact_class_follows_tau(
        [a, b, c] in prop::array::uniform3(prop::array::uniform3(-1.0f64..1.0)),
        t in 0.1f64..0.9,
    ) {
        // CD crosses AB's interior point M at a perpendicular offset g: singular for
        // g far below τ = 1e-12 s, regular (and finite) for g far above it.
        let m = [0, 1, 2].map(|k| a[k] + t * (b[k] - a[k]));
        let ab = [0, 1, 2].map(|k| b[k] - a[k]);
        let mc = [0, 1, 2].map(|k| c[k] - m[k]);
        let n = [ab[1] * mc[2] - ab[2] * mc[1], ab[2] * mc[0] - ab[0] * mc[2], ab[0] * mc[1] - ab[1] * mc[0]];
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        prop_assume!(len > 1e-3);
        for (g, class) in [(1e-16, PairClass::Singular), (1e-9, PairClass::Regular)] {
            let c2 = [0, 1, 2].map(|k| c[k] + g * n[k] / len);
            let d2 = [0, 1, 2].map(|k| 2.0 * m[k] - c[k] + g * n[k] / len);
            prop_assert_eq!(pair_class(a, b, c2, d2), class, "gap {}", g);
            let v = dgli_pair(a, b, c2, d2, Method::Analytic);
            prop_assert_eq!(v.is_nan(), class == PairClass::Singular);
        }
    }

    #[test]
    fn arbitrary_input_never_panics(
        p in prop::array::uniform4(prop::array::uniform3(prop_oneof![
            Just(0.0), Just(1.0), Just(-1.0), Just(f64::NAN), Just(f64::INFINITY), Just(1e-300), Just(1e300), -1.0f64..1.0
        ])),
    ) {
        let [a, b, c, d] = p;
        let class = pair_class(a, b, c, d);
        for method in [Method::FD, Method::Analytic, Method::Legacy] {
            let v = dgli_pair(a, b, c, d, method);
            if method != Method::Legacy {
                prop_assert!(v != dgli::LEGACY_SENTINEL || class == PairClass::Regular);
                if class == PairClass::Rigid { prop_assert_eq!(v, 0.0); }
                if class == PairClass::Singular { prop_assert!(v.is_nan()); }
            }
        }
        let _ = gli(a, b, c, d);
        if p.iter().flatten().any(|x| !x.is_finite()) {
            prop_assert_eq!(class, PairClass::Singular);
        }
    }
}

#[test]
fn fixed_degenerate_cases() {
    let o = [0.0; 3];
    let x = [1.0, 0.0, 0.0];
    let y = [0.0, 1.0, 0.0];
    // Zero-length segment away from CD: regular, Ω = 0, finite dGLI.
    assert_eq!(
        pair_class(o, o, [1.0, -1.0, 0.0], [1.0, 1.0, 0.0]),
        PairClass::Regular
    );
    // All four points coincident.
    assert_eq!(pair_class(o, o, o, o), PairClass::Singular);
    assert!(dgli_pair(o, o, o, o, Method::FD).is_nan());
    // A = C with CD along AB's direction (overlap) is singular; pointing away it is rigid.
    assert_eq!(pair_class(o, x, o, [0.5, 0.0, 0.0]), PairClass::Singular);
    assert_eq!(pair_class(o, x, o, [-1.0, 0.0, 0.0]), PairClass::Rigid);
    assert_eq!(pair_class(o, x, o, y), PairClass::Rigid);
    // Collinear, apart: regular with value exactly 0 (rule 4 and a vertical plane).
    assert_eq!(
        dgli_pair(o, x, [2.0, 0.0, 0.0], [3.0, 0.0, 0.0], Method::FD),
        0.0
    );
}
