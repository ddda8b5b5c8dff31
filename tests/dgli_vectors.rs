//! `clothtool dgli --vectors FILE --json` on the public vectors file: every computed value
//! matches `expected` within the vector's own tolerances, checked here independently of the
//! command's own verdict; a file with a wrong expected value makes it fail.

use std::process::{Command, Output};

use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_clothtool");
const PUBLIC: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/crates/dgli/tests/data/public.json"
);

fn run_vectors(path: &str) -> (Output, Value) {
    let out = Command::new(BIN)
        .args(["dgli", "--vectors", path, "--json"])
        .output()
        .expect("run clothtool dgli");
    let json = serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "stdout is JSON ({e}): {}\nstderr: {}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )
    });
    (out, json)
}

/// `|got - want| <= atol + rtol |want|`; `null` is NaN and matches only NaN.
fn close(got: &Value, want: &Value, (atol, rtol): (f64, f64)) -> bool {
    match (want.as_f64(), got.as_f64()) {
        (None, g) => want.is_null() && g.is_none() && got.is_null(),
        (Some(w), Some(g)) => (g - w).abs() <= atol + rtol * w.abs(),
        (Some(_), None) => false,
    }
}

fn tolerance(v: &Value, which: &str) -> (f64, f64) {
    let t = &v["tolerance"][which];
    (
        t["atol"].as_f64().expect("atol"),
        t["rtol"].as_f64().expect("rtol"),
    )
}

#[test]
fn public_vectors_are_reproduced_within_tolerance() {
    let (out, json) = run_vectors(PUBLIC);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let file: Value =
        serde_json::from_str(&std::fs::read_to_string(PUBLIC).expect("read")).expect("parse");
    let vectors = file["vectors"].as_array().expect("vectors");
    let computed = json["vectors"].as_array().expect("computed vectors");
    assert_eq!(json["format"], "clothtool-dgli-vectors/1");
    assert_eq!(computed.len(), vectors.len());
    assert_eq!(json["count"].as_u64(), Some(vectors.len() as u64));

    let mut checked = 0;
    for (v, c) in vectors.iter().zip(computed) {
        let id = v["id"].as_str().expect("id");
        assert_eq!(c["id"], v["id"]);
        assert_eq!(c["kind"], v["kind"]);
        assert_eq!(c["within_tolerance"], true, "{id}");
        let (expected, got) = (v["expected"].as_object().expect("expected"), &c["computed"]);
        // Same field names as `expected`, no more, no fewer.
        let names: Vec<&String> = got.as_object().expect("computed object").keys().collect();
        let mut want_names: Vec<&String> = expected.keys().collect();
        let mut got_names = names.clone();
        want_names.sort();
        got_names.sort();
        assert_eq!(got_names, want_names, "{id}");
        let (gli_tol, dgli_tol) = (tolerance(v, "gli"), tolerance(v, "dgli"));
        for (name, want) in expected {
            let got = &got[name.as_str()];
            match name.as_str() {
                "class" | "segments" => assert_eq!(got, want, "{id} {name}"),
                "coords_fd" | "coords_analytic" => {
                    let (g, w) = (
                        got.as_array().expect("array"),
                        want.as_array().expect("array"),
                    );
                    assert_eq!(g.len(), 28, "{id} {name}");
                    assert_eq!(w.len(), 28, "{id} {name}");
                    for k in 0..28 {
                        assert!(
                            close(&g[k], &w[k], dgli_tol),
                            "{id} {name}[{k}]: {} vs {}",
                            g[k],
                            w[k]
                        );
                    }
                }
                "gli" => assert!(close(got, want, gli_tol), "{id} gli: {got} vs {want}"),
                "gli_normalized" => {
                    let t = (gli_tol.0 / (4.0 * std::f64::consts::PI), gli_tol.1);
                    assert!(close(got, want, t), "{id} gli_normalized: {got} vs {want}");
                }
                _ => assert!(close(got, want, dgli_tol), "{id} {name}: {got} vs {want}"),
            }
            checked += 1;
        }
    }
    // 16 pairs x 6 fields + 8 grids x 4 fields.
    assert_eq!(checked, 16 * 6 + 8 * 4);
    // Undefined values are null, not a sentinel.
    let b_eq_c = computed
        .iter()
        .find(|c| c["id"] == "pair_shared_B_eq_C")
        .expect("vector");
    assert!(b_eq_c["computed"]["dgli_fd"].is_null());
    assert_eq!(b_eq_c["computed"]["class"], "singular");
}

#[test]
fn a_wrong_expected_value_fails_the_command() {
    let text = std::fs::read_to_string(PUBLIC).expect("read");
    let mut file: Value = serde_json::from_str(&text).expect("parse");
    let v = &mut file["vectors"][0]["expected"]["coords_fd"][21];
    let right = v.as_f64().expect("number");
    *v = Value::from(right + 1e-3);
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("wrong.json");
    std::fs::write(&path, serde_json::to_string(&file).expect("json")).expect("write");
    let (out, json) = run_vectors(path.to_str().expect("utf-8"));
    assert_eq!(out.status.code(), Some(1));
    let verdicts: Vec<&Value> = json["vectors"]
        .as_array()
        .expect("vectors")
        .iter()
        .map(|c| &c["within_tolerance"])
        .collect();
    assert_eq!(verdicts[0], false);
    assert!(verdicts[1..].iter().all(|v| **v == true));
    // The computed value is still the right one.
    let got = json["vectors"][0]["computed"]["coords_fd"][21]
        .as_f64()
        .expect("number");
    assert!((got - right).abs() < 1e-6);

    // Text mode names the failing field.
    let text = Command::new(BIN)
        .args(["dgli", "--vectors", path.to_str().expect("utf-8")])
        .output()
        .expect("run");
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(stdout.contains("FAIL      grid_flat_20"), "{stdout}");
    assert!(stdout.contains("coords_fd"), "{stdout}");
}

/// Issue 11 item 13: exactly parallel 3D pairs get the public code's value, −10 where numpy
/// hits NaN. Before, the vector file was parsed up to 1 ulp off (serde_json without
/// `float_roundtrip`), so many pairs were no longer parallel and gave 0.0 instead of −10.
#[test]
fn legacy_parallel_pairs_match_the_public_code() {
    let file = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/crates/dgli/tests/data/legacy_parallel.json"
    );
    let (out, json) = run_vectors(file);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let vectors = json["vectors"].as_array().expect("vectors");
    assert_eq!(vectors.len(), 80);
    let sentinels = vectors
        .iter()
        .filter(|v| v["computed"]["dgli_public_compat"] == -10.0)
        .count();
    assert_eq!(sentinels, 44, "numpy gives -10 on 44 of the 80 pairs");
    assert!(vectors.iter().all(|v| v["within_tolerance"] == true));
}

/// Issue 11 items 11/12: a bad `eps`, a wrong format tag and a leading BOM.
#[test]
fn vector_files_are_checked_not_defaulted() {
    let dir = tempfile::tempdir().expect("tempdir");
    let pair = r#"{"id": "p", "kind": "segment_pair", "input": {"A": [0,0,0], "B": [1,0,0], "C": [0,1,0.5], "D": [1,1,0.6]EPS}}"#;
    let file = |format: &str, eps: &str, bom: bool| {
        let text = format!(
            "{}{{\"format\": {format}, \"vectors\": [{}]}}",
            if bom { "\u{feff}" } else { "" },
            pair.replace("EPS", eps)
        );
        let p = dir.path().join("v.json");
        std::fs::write(&p, text).expect("write");
        p
    };
    let run = |p: &std::path::Path| {
        Command::new(BIN)
            .args(["dgli", "--vectors", p.to_str().expect("utf-8")])
            .output()
            .expect("run")
    };
    let ok = r#""clothtool-dgli-vectors/1""#;
    let o = run(&file(ok, r#", "eps": "x""#, false));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("input.eps") && err.contains("\"x\""), "{err}");
    let o = run(&file(r#""clothtool-dgli-vectors/9""#, "", false));
    let err = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("format") && err.contains("vectors/9"), "{err}");
    let o = run(&file(ok, r#", "eps": 1e-6"#, true));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}
