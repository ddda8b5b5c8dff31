//! Every public test vector (`tests/data/public.json`, a copy of the shared
//! `vectors/dgli/public.json`) with the spec's like-with-like tolerances:
//! `|got - expected| <= atol + rtol * |expected|`, `null` = NaN.

use dgli::{
    Border, DgliOptions, Kernel, Method, PairClass, coords, coords_batch_f64, dgli_pair,
    dgli_pair_with, gli, gli_normalized, pair_class,
};
use serde_json::Value;

fn vectors() -> Vec<Value> {
    let text = include_str!("data/public.json");
    let file: Value = serde_json::from_str(text).expect("public.json parses");
    assert_eq!(file["format"], "clothtool-dgli-vectors/1");
    let vectors = file["vectors"].as_array().expect("vectors array").clone();
    assert_eq!(vectors.len() as u64, file["count"].as_u64().expect("count"));
    vectors
}

fn point(v: &Value) -> [f64; 3] {
    let a = v.as_array().expect("point");
    [0, 1, 2].map(|i| a[i].as_f64().expect("coordinate"))
}

/// `null` stands for NaN.
fn num(v: &Value) -> f64 {
    v.as_f64().unwrap_or(f64::NAN)
}

fn tol(v: &Value, which: &str) -> (f64, f64) {
    let t = &v["tolerance"][which];
    (num(&t["atol"]), num(&t["rtol"]))
}

#[track_caller]
fn check(id: &str, what: &str, got: f64, want: f64, (atol, rtol): (f64, f64)) {
    if want.is_nan() {
        assert!(got.is_nan(), "{id} {what}: got {got}, expected NaN");
    } else {
        let ok = (got - want).abs() <= atol + rtol * want.abs();
        assert!(
            ok,
            "{id} {what}: got {got:e}, expected {want:e} (atol {atol}, rtol {rtol})"
        );
    }
}

fn class(name: &str) -> PairClass {
    match name {
        "regular" => PairClass::Regular,
        "rigid" => PairClass::Rigid,
        "singular" => PairClass::Singular,
        other => panic!("unknown class {other}"),
    }
}

#[test]
fn segment_pair_vectors() {
    let mut seen = 0;
    for v in vectors().iter().filter(|v| v["kind"] == "segment_pair") {
        let id = v["id"].as_str().expect("id");
        let input = &v["input"];
        let [a, b, c, d] = ["A", "B", "C", "D"].map(|k| point(&input[k]));
        let eps = num(&input["eps"]);
        let e = &v["expected"];
        let (tg, td) = (tol(v, "gli"), tol(v, "dgli"));
        assert_eq!(
            pair_class(a, b, c, d),
            class(e["class"].as_str().expect("class")),
            "{id}"
        );
        check(id, "gli", gli(a, b, c, d), num(&e["gli"]), tg);
        let tgn = (tg.0 / (4.0 * std::f64::consts::PI), tg.1);
        check(
            id,
            "gli_normalized",
            gli_normalized(a, b, c, d),
            num(&e["gli_normalized"]),
            tgn,
        );
        let fd = dgli_pair(a, b, c, d, Method::ForwardDifference { eps });
        check(id, "dgli_fd", fd, num(&e["dgli_fd"]), td);
        check(
            id,
            "dgli_analytic",
            dgli_pair(a, b, c, d, Method::Analytic),
            num(&e["dgli_analytic"]),
            td,
        );
        check(
            id,
            "dgli_public_compat",
            dgli_pair(a, b, c, d, Method::Legacy),
            num(&e["dgli_public_compat"]),
            td,
        );
        // Rigid pairs are exactly 0, never a rounding residue.
        if e["class"] == "rigid" {
            assert_eq!(fd, 0.0, "{id}");
        }
        // The sentinel appears only in legacy mode.
        assert_ne!(fd, -10.0, "{id}");
        seen += 1;
    }
    assert_eq!(seen, 16);
}

#[test]
fn normalised_dgli_is_raw_over_four_pi() {
    for v in vectors().iter().filter(|v| v["kind"] == "segment_pair") {
        let input = &v["input"];
        let [a, b, c, d] = ["A", "B", "C", "D"].map(|k| point(&input[k]));
        for method in [Method::FD, Method::Analytic] {
            let raw = dgli_pair(a, b, c, d, method);
            let options = DgliOptions {
                method,
                normalized: true,
            };
            let normalized = dgli_pair_with(a, b, c, d, options);
            assert!(
                raw.is_nan() && normalized.is_nan()
                    || normalized == raw / (4.0 * std::f64::consts::PI)
            );
        }
    }
}

struct Grid {
    id: String,
    n: usize,
    eps: f64,
    positions: Vec<[f64; 3]>,
    segments: Vec<[u32; 2]>,
    fd: Vec<f64>,
    analytic: Vec<f64>,
    tol: (f64, f64),
}

fn grids() -> Vec<Grid> {
    vectors()
        .iter()
        .filter(|v| v["kind"] == "grid")
        .map(|v| {
            let e = &v["expected"];
            let list = |x: &Value| {
                x.as_array()
                    .expect("array")
                    .iter()
                    .map(num)
                    .collect::<Vec<_>>()
            };
            Grid {
                id: v["id"].as_str().expect("id").to_owned(),
                n: v["input"]["n"].as_u64().expect("n") as usize,
                eps: num(&v["input"]["eps"]),
                positions: v["input"]["positions"]
                    .as_array()
                    .expect("positions")
                    .iter()
                    .map(point)
                    .collect(),
                segments: e["segments"]
                    .as_array()
                    .expect("segments")
                    .iter()
                    .map(|s| [0, 1].map(|i| s[i].as_u64().expect("index") as u32))
                    .collect(),
                fd: list(&e["coords_fd"]),
                analytic: list(&e["coords_analytic"]),
                tol: tol(v, "dgli"),
            }
        })
        .collect()
}

#[test]
fn grid_vectors_scalar() {
    let grids = grids();
    assert_eq!(grids.len(), 8);
    for g in &grids {
        assert_eq!(g.positions.len(), g.n * g.n, "{}", g.id);
        let segments = Border::grid(g.n, g.n)
            .expect("grid")
            .segments(1)
            .expect("segments");
        assert_eq!(segments.to_vec(), g.segments, "{}", g.id);
        let fd = coords(
            &g.positions,
            &segments,
            Method::ForwardDifference { eps: g.eps },
        );
        let analytic = coords(&g.positions, &segments, Method::Analytic);
        for k in 0..28 {
            check(&g.id, &format!("coords_fd[{k}]"), fd[k], g.fd[k], g.tol);
            check(
                &g.id,
                &format!("coords_analytic[{k}]"),
                analytic[k],
                g.analytic[k],
                g.tol,
            );
        }
    }
}

#[test]
fn grid_vectors_batch_kernel() {
    let grids = grids();
    // All grids as one batch through the vectorised kernel.
    let n = grids[0].n;
    let flat: Vec<f64> = grids
        .iter()
        .flat_map(|g| g.positions.iter().flatten().copied())
        .collect();
    let segments = Border::grid(n, n)
        .expect("grid")
        .segments(1)
        .expect("segments");
    for (method, field) in [(Method::FD, 0), (Method::Analytic, 1)] {
        for kernel in [Kernel::Simd, Kernel::Scalar] {
            let options = dgli::BatchOptions {
                dgli: method.into(),
                kernel,
            };
            let v = coords_batch_f64(&flat, n * n, &segments, options).expect("batch");
            for (f, g) in grids.iter().enumerate() {
                let want = if field == 0 { &g.fd } else { &g.analytic };
                for k in 0..28 {
                    check(
                        &g.id,
                        &format!("{kernel:?} {method:?} [{k}]"),
                        v[f * 28 + k],
                        want[k],
                        g.tol,
                    );
                }
            }
        }
    }
}

/// The `relation` fields: a vector's expected values follow from another's.
#[test]
fn grid_relations_hold_for_computed_values() {
    let grids = grids();
    let by_id = |id: &str| grids.iter().find(|g| g.id == id).expect("related vector");
    for v in vectors()
        .iter()
        .filter(|v| v["kind"] == "grid" && v.get("relation").is_some())
    {
        let g = by_id(v["id"].as_str().expect("id"));
        let rel = &v["relation"];
        let other = by_id(rel["of"].as_str().expect("of"));
        let sign = match rel["type"].as_str().expect("type") {
            "equal" => 1.0,
            "negated" => -1.0,
            t => panic!("relation {t} not used by the public vectors"),
        };
        let segments = Border::grid(g.n, g.n)
            .expect("grid")
            .segments(1)
            .expect("segments");
        let mine = coords(&g.positions, &segments, Method::Analytic);
        let theirs = coords(&other.positions, &segments, Method::Analytic);
        for k in 0..28 {
            check(
                &g.id,
                &format!("relation [{k}]"),
                mine[k],
                sign * theirs[k],
                g.tol,
            );
        }
    }
}

/// Spec §2.4: the public code returns −10 at coordinates (4,1) and (5,0) of the exact half
/// fold; legacy mode reproduces that, and only legacy mode ever returns −10.
#[test]
fn legacy_sentinel_on_the_half_fold() {
    let g = grids()
        .into_iter()
        .find(|g| g.id == "grid_half_folded")
        .expect("half fold vector");
    let segments = Border::grid(g.n, g.n)
        .expect("grid")
        .segments(1)
        .expect("segments");
    let legacy = coords(&g.positions, &segments, Method::Legacy);
    let sentinels: Vec<(usize, usize)> = (0..28)
        .filter(|&k| legacy[k] == dgli::LEGACY_SENTINEL)
        .map(|k| dgli::PAIRS[k])
        .collect();
    assert_eq!(sentinels, [(4, 1), (5, 0)]);
    for method in [Method::FD, Method::Analytic] {
        let v = coords(&g.positions, &segments, method);
        assert!(
            v.iter()
                .all(|x| x.is_finite() && *x != dgli::LEGACY_SENTINEL)
        );
    }
}
