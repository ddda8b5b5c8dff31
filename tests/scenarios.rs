//! The physics scenario suite of issue 10: every edge of the state graph R* with each of
//! its grasp types, and the hard cases of the issue (diagonal fold, fast fold, drop,
//! pinch off the corner, tablecloth), each a scripted trace run on the solver.
//!
//! Every test asserts the full thresholds of [`clothtool::scenarios::check`]: zero
//! edge-through-triangle crossings at rest, at rest (fastest particle under 5 mm/s)
//! within 2 s of the last release, peak strain under 10 %, no particle under the table,
//! grasp flags set for every manipulation, and the intended state's signature (§7.4).
//! Scenarios the current solver fails are `#[ignore]`d with what was measured, so
//! `cargo test --test scenarios -- --ignored` lists what remains of issue 10;
//! `cargo run --release --example scenarios` prints the whole measured table.

use clothtool::scenarios::{self, Intended};

fn assert_scenario(name: &str) {
    let s = scenarios::find(name).expect("a built-in scenario");
    let o = scenarios::run(&s).unwrap_or_else(|e| panic!("{name}: {e}"));
    let failures = scenarios::check(&s, &o);
    assert!(
        failures.is_empty(),
        "{name} ({}):\n  {}",
        s.what,
        failures.join("\n  ")
    );
}

/// Every scenario has a test below (a new scenario must get one).
const TESTED: [&str; 18] = [
    "fl_to_fo_1c_pp_c",
    "fo_1c_to_fo_2c_pp_c",
    "fo_2c_to_fo_3c_pp_c",
    "fo_3c_to_fo_s_pp_c",
    "fl_to_fo_h_pp_cc",
    "fl_to_fo_h_ll_m",
    "fl_to_fo_h_pp_mm",
    "fo_h_to_fo_h2_pp_cm",
    "fo_h_to_fo_h2_ll_m",
    "fo_h_to_fo_h2_pp_c",
    "fo_h_to_fo_h_a_pp_cc",
    "fo_h_to_fo_h_a_ll_m",
    "fo_h_to_fo_h_a_pp_mm",
    "diagonal_fold",
    "fast_sloppy_half_fold",
    "lift_and_drop",
    "pinch_off_corner",
    "tablecloth_off_the_bar",
];

#[test]
fn every_scenario_is_tested_and_every_graph_edge_and_grasp_is_covered() {
    let names: Vec<&str> = scenarios::all().iter().map(|s| s.name).collect();
    assert_eq!(names, TESTED);
    // R* (domain notes §7.3): each (edge, grasp) pair has a scenario ending in the
    // edge's target label, its last manipulation using that grasp.
    let edges: [(&str, &str, &[&str]); 7] = [
        ("FL", "FO_1C", &["PP_c"]),
        ("FO_1C", "FO_2C", &["PP_c"]),
        ("FO_2C", "FO_3C", &["PP_c"]),
        ("FO_3C", "FO_S", &["PP_c"]),
        ("FL", "FO_H", &["PP_cc", "LL_m", "PP_mm"]),
        ("FO_H", "FO_H2", &["PP_cm", "LL_m", "PP_c"]),
        ("FO_H", "FO_H_A", &["PP_cc", "LL_m", "PP_mm"]),
    ];
    let scene = cloth_sim::Scene::napkin();
    let st = scene.initial_state();
    let l = scenarios::Landmarks::read(&scene.mesh, st.positions(), 0.003);
    for (from, to, grasps) in edges {
        for g in grasps {
            let name = format!("{}_to_{}_{}", from, to, g).to_lowercase();
            let s = scenarios::find(&name).unwrap_or_else(|| panic!("no scenario {name}"));
            assert!(matches!(s.intended, Intended::State { label, .. } if label == to));
            let last = s.steps.last().expect("has manipulations");
            assert_eq!(last(&l).grasp, *g, "{name}");
        }
    }
}

#[test]
fn a_scenario_is_deterministic() {
    let s = scenarios::find("fl_to_fo_1c_pp_c").expect("a built-in scenario");
    let a = scenarios::run(&s).expect("runs");
    let b = scenarios::run(&s).expect("runs");
    assert_eq!(a, b);
}

#[test]
fn fl_to_fo_1c_pp_c() {
    assert_scenario("fl_to_fo_1c_pp_c");
}

#[test]
fn fo_1c_to_fo_2c_pp_c() {
    assert_scenario("fo_1c_to_fo_2c_pp_c");
}

#[test]
fn fo_2c_to_fo_3c_pp_c() {
    assert_scenario("fo_2c_to_fo_3c_pp_c");
}

#[test]
fn fo_3c_to_fo_s_pp_c() {
    assert_scenario("fo_3c_to_fo_s_pp_c");
}

#[test]
fn fl_to_fo_h_pp_cc() {
    assert_scenario("fl_to_fo_h_pp_cc");
}

#[test]
fn fl_to_fo_h_ll_m() {
    assert_scenario("fl_to_fo_h_ll_m");
}

#[test]
fn fl_to_fo_h_pp_mm() {
    assert_scenario("fl_to_fo_h_pp_mm");
}

#[test]
fn fo_h_to_fo_h2_pp_cm() {
    assert_scenario("fo_h_to_fo_h2_pp_cm");
}

#[test]
fn fo_h_to_fo_h2_ll_m() {
    assert_scenario("fo_h_to_fo_h2_ll_m");
}

#[test]
fn fo_h_to_fo_h2_pp_c() {
    assert_scenario("fo_h_to_fo_h2_pp_c");
}

#[test]
fn fo_h_to_fo_h_a_pp_cc() {
    assert_scenario("fo_h_to_fo_h_a_pp_cc");
}

#[test]
fn fo_h_to_fo_h_a_ll_m() {
    assert_scenario("fo_h_to_fo_h_a_ll_m");
}

#[test]
#[ignore = "issue 10: held at the fold ends, 6 crossings at rest (peak 26); footprint 0.250 and aspect 3.57 pass (before the fold was laid past and friction 0.5: 14 crossings, footprint 0.434, aspect 2.10)"]
fn fo_h_to_fo_h_a_pp_mm() {
    assert_scenario("fo_h_to_fo_h_a_pp_mm");
}

#[test]
fn diagonal_fold() {
    assert_scenario("diagonal_fold");
}

#[test]
fn fast_sloppy_half_fold() {
    assert_scenario("fast_sloppy_half_fold");
}

#[test]
#[ignore = "issue 10: 19 edge-through-triangle crossings at rest (peak 29); peak strain 15.1 % (limit 10 %)"]
fn lift_and_drop() {
    assert_scenario("lift_and_drop");
}

/// The drop with the per-substep displacement bound on (`SimParams::substep_travel`,
/// 4 mm, off by default): with cloth-cloth friction 0.3 the pile ended intersection free
/// and at rest; with 0.5 (the default since 2026-12-18) it does not, and the outcome
/// flips with the friction (0.4 and 0.45 pass, 0.5 and 0.6 fail; docs/physics.md,
/// "Cloth-cloth friction 0.5"). With the bound off it keeps 19 crossings (`lift_and_drop`).
#[test]
#[ignore = "issue 10: at self_friction 0.5, 7 crossings at rest (peak 30), at rest 3.33 s after the last release (limit 2 s)"]
fn lift_and_drop_with_a_substep_travel_bound() {
    let s = scenarios::find("lift_and_drop").expect("a built-in scenario");
    let o = scenarios::run_with(&s, |scene| scene.params.substep_travel = 0.004)
        .unwrap_or_else(|e| panic!("lift_and_drop: {e}"));
    let failures = scenarios::check(&s, &o);
    assert!(failures.is_empty(), "{}", failures.join("\n  "));
}

#[test]
fn pinch_off_corner() {
    assert_scenario("pinch_off_corner");
}

#[test]
#[ignore = "issue 10: 20 edge-through-triangle crossings at rest (peak 22); at rest 2.50 s after the last release (limit 2 s); peak strain 21.0 % (limit 10 %); footprint 0.812 passes"]
fn tablecloth_off_the_bar() {
    assert_scenario("tablecloth_off_the_bar");
}

/// The largest release slip of scenario `name` (how far a held grasp point moved from
/// where its hand let go to the end of the manipulation), m.
fn release_slip(name: &str) -> f32 {
    let s = scenarios::find(name).expect("a built-in scenario");
    let o = scenarios::run(&s).unwrap_or_else(|e| panic!("{name}: {e}"));
    o.max_slip_m().expect("the scenario holds grasp points")
}

/// A fold laid down along mesh lines stays where the hand left it: the half folds'
/// corners and edge move under 1 cm after the release (measured 0.3 and 0.5 cm).
#[test]
fn a_half_fold_stays_where_the_hand_left_it() {
    for name in ["fl_to_fo_h_pp_cc", "fl_to_fo_h_ll_m"] {
        let slip = release_slip(name);
        assert!(
            slip < 0.01,
            "{name}: slipped {:.1} cm after the release",
            100.0 * slip
        );
    }
}

/// A corner folded to the centre should stay there too (a cotton napkin's corner does),
/// but it springs back 4.5 cm when the hand lets go (4.5-4.9 cm on the four corner
/// scenarios, 5.1 cm pinched off the corner). Measured causes (docs/physics.md, "Release
/// slip"): the bottom layer past the crease is held 6-21 % compressed by the table's
/// friction, and the rolling crease leaves bending memory on the rows nearer the
/// corner; a trial fixing both gives 0.1 cm. A 39 x 39 simulated mesh (`SimParams::refine = 2`) gives 0.6 cm, with 11.3 %
/// peak strain and the scenario taking 1.4-1.5 s instead of 0.2-0.3 s
/// (`cargo run --release --example scenarios -- --refine 2 fl_to_fo_1c`).
#[test]
#[ignore = "issue 10: a corner folded to the centre springs back 4.5 cm at the release"]
fn a_corner_fold_stays_where_the_hand_left_it() {
    let slip = release_slip("fl_to_fo_1c_pp_c");
    assert!(
        slip < 0.015,
        "slipped {:.1} cm after the release",
        100.0 * slip
    );
}
