//! Issue 12 §1: `clothtool graph` lists every sequence of the registry's state graph, and
//! replacement registry files are checked, naming the file and entry of a problem.

use std::process::{Command, Output};

fn clothtool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn json(args: &[&str]) -> serde_json::Value {
    let o = clothtool(args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).expect("graph --json prints JSON")
}

#[test]
fn the_shipped_graph_has_19_sequences() {
    let v = json(&["graph", "--json"]);
    let seqs = v["sequences"].as_array().expect("sequences");
    assert_eq!(seqs.len(), 19);
    assert_eq!(v["start"], "FL");
    let has = |path: &[&str], code: &str| {
        seqs.iter().any(|s| {
            s["code"] == code
                && s["path"]
                    .as_array()
                    .expect("path")
                    .iter()
                    .map(|p| p.as_str())
                    .collect::<Vec<_>>()
                    == path.iter().map(|p| Some(*p)).collect::<Vec<_>>()
        })
    };
    // The file name seen in the public data, `01_2PM_2PCM_09`, and the corner chain.
    assert!(has(&["FL", "FO_H", "FO_H2"], "2PM_2PCM"));
    assert!(has(
        &["FL", "FO_1C", "FO_2C", "FO_3C", "FO_S"],
        "1PC_1PC_1PC_1PC"
    ));
    assert!(has(&["FL", "FO_H", "FO_H_A"], "2PC_2PM"));

    let o = clothtool(&["graph"]);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.starts_with("19 sequences from FL to FO_S, FO_H2, FO_H_A\n"),
        "{text}"
    );
    assert_eq!(text.lines().filter(|l| l.contains(" -> ")).count(), 19);
}

#[test]
fn replacement_files_are_loaded_and_checked() {
    let dir = tempfile::tempdir().expect("tempdir");
    let graph = dir.path().join("graph.json");
    std::fs::write(
        &graph,
        r#"{"start": "FL", "terminals": ["FO_H"], "edges": [
            {"from": "FL", "to": "FO_H", "grasps": ["PP_cc", "PP_mm"]}]}"#,
    )
    .expect("write");
    let g = graph.to_str().expect("utf-8");
    let v = json(&["graph", "--json", "--graph", g]);
    assert_eq!(v["sequences"].as_array().expect("sequences").len(), 2);

    std::fs::write(
        &graph,
        r#"{"start": "FL", "terminals": ["FO_H"], "edges": [
            {"from": "FL", "to": "FO_H", "grasps": ["PP_cc", "PP_xx"]}]}"#,
    )
    .expect("write");
    let o = clothtool(&["graph", "--graph", g]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "{g}: edges[0].grasps[1]: unknown grasp type `PP_xx`"
        )),
        "{err}"
    );

    let types = dir.path().join("types.json");
    std::fs::write(
        &types,
        r#"{"grasp_types": [{"id": "PP_c", "code": "1PM", "hands": 1, "contact": "PP",
            "locations": ["corner"], "table_contact": true}]}"#,
    )
    .expect("write");
    let t = types.to_str().expect("utf-8");
    let o = clothtool(&["graph", "--grasp-types", t]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains(&format!(
            "{t}: grasp_types[0] (PP_c).code: `1PM` does not spell"
        )),
        "{err}"
    );
}
