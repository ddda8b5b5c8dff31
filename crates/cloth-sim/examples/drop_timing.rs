//! Quick frames/s of the drop scene without criterion, for profiling:
//! `cargo run --release -p cloth-sim --example drop_timing -- [n|tablecloth] [self_collision 0|1] [repeats] [block_particles] [sleep_radius_m] [refine] [crease_reach_m|auto|off] [fold_shortening 0|1] [bend_compliance]`.

use std::time::Instant;

use cloth_sim::{ClothMesh, Drive, GridSpec, Scene, Solver};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    // `tablecloth` instead of a size runs the tablecloth hanging over its bar.
    let tablecloth = args.get(1).is_some_and(|s| s == "tablecloth");
    let n: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(20);
    let sc = args.get(2).is_none_or(|s| s != "0");
    let repeats: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(5);
    let mut s = if tablecloth {
        Scene::tablecloth()
    } else {
        Scene::drop()
    };
    if n != 20 && !tablecloth {
        s.mesh = ClothMesh::grid(GridSpec {
            rows: n,
            cols: n,
            width_m: 0.5 * n as f32 / 20.0,
            height_m: 0.5 * n as f32 / 20.0,
            mass_per_area_kg_m2: 0.4,
        })
        .expect("valid grid");
    }
    s.params.contact.self_collision = sc;
    if let Some(b) = args.get(4).and_then(|s| s.parse().ok()) {
        s.params.block_particles = b;
    }
    if let Some(r) = args.get(5).and_then(|s| s.parse().ok()) {
        s.params.sleep_radius = r;
    }
    if let Some(r) = args.get(6).and_then(|s| s.parse().ok()) {
        s.params.refine = r;
    }
    if let Some(c) = args.get(7) {
        s.params.contact.crease_reach = match c.as_str() {
            "off" => Some(1e3),
            m => m.parse().ok(),
        };
    }
    if let Some(f) = args.get(8) {
        s.params.material.fold_shortening = f != "0";
    }
    if let Some(c) = args.get(9).and_then(|s| s.parse().ok()) {
        s.params.material.bend_compliance = c;
    }
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repeats {
        let mut solver = Solver::new(&s).expect("valid scene");
        let mut st = s.initial_state();
        let t0 = Instant::now();
        for _ in 0..600 {
            last = Some(solver.step(&mut st, &Drive::idle()));
        }
        best = best.min(t0.elapsed().as_secs_f64());
    }
    let fps = 600.0 / best;
    let name = if tablecloth {
        "tablecloth".to_string()
    } else {
        format!("{n}x{n}")
    };
    println!(
        "{name} refine={} crease_reach={:?} fold_shortening={} self_collision={sc}: {fps:.0} frames/s, {:.1}x real time, {:.2} us/substep; last {:?}",
        s.params.refine,
        s.params.contact.crease_reach,
        s.params.material.fold_shortening,
        fps / 60.0,
        best / 600.0 / s.params.substeps as f64 * 1e6,
        last.map(|r| (r.max_strain, r.self_contact_count, r.contact_count))
    );
}
