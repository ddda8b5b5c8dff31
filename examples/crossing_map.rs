//! Where and when a scenario's cloth passes through itself (issue 10 diagnostics).
//!
//! ```text
//! cargo run --release --example crossing_map -- fo_h_to_fo_h2_pp_c
//! ```
//!
//! Prints the crossing count every 0.1 s of simulated time (with how many particles each
//! hand holds), then every crossing left at the end as grid coordinates `(row, col)` of
//! the edge's ends and the triangle's corners with their heights, and a map of layer
//! counts over the table (one character per 1.5 cm cell).

use cloth_sim::{CrossingCounter, Hand, layers_at};
use clothtool::scenarios;

fn main() {
    let name = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "fo_h_to_fo_h2_pp_c".into());
    let Some(scenario) = scenarios::find(&name) else {
        eprintln!("no scenario called {name}");
        std::process::exit(2);
    };
    let scene = (scenario.scene)();
    let mesh = scene.mesh.clone();
    let cols = mesh.grid_spec().map_or(1, |g| g.cols);
    let rc = |p: u32| (p / cols, p % cols);
    let dt = f64::from(scene.params.dt);
    let every = (0.1 / dt).round().max(1.0) as u64;
    let mut counter = CrossingCounter::default();
    let mut step = 0u64;
    let mut last: Vec<[f32; 3]> = Vec::new();
    let outcome = scenarios::run_observed(
        &scenario,
        |_| {},
        |state, _| {
            step += 1;
            if step.is_multiple_of(every) {
                let x = state.positions();
                let n = counter.count(&mesh, x).count;
                let held: Vec<usize> = Hand::BOTH
                    .iter()
                    .map(|&h| state.held_particles(h).count())
                    .collect();
                let top = x.iter().map(|p| p[2]).fold(f32::MIN, f32::max);
                println!(
                    "t {:5.1} s  crossings {n:4}  held {:?}  top {:5.1} mm",
                    step as f64 * dt,
                    held,
                    top * 1e3
                );
            }
            last = state.positions().to_vec();
        },
    )
    .unwrap_or_else(|e| {
        eprintln!("{e}");
        std::process::exit(1);
    });
    println!(
        "\n{}: {} crossings at rest (peak {})",
        outcome.name, outcome.crossings_at_rest, outcome.peak_crossings
    );
    let tris = mesh.triangles();
    for (e, t) in counter.list(&mesh, &last) {
        let tri = tris[t as usize];
        let z = |p: u32| last[p as usize][2] * 1e3;
        println!(
            "edge {:?}-{:?} (z {:.1}, {:.1} mm) through triangle {:?} {:?} {:?} (z {:.1} {:.1} {:.1})",
            rc(e[0]),
            rc(e[1]),
            z(e[0]),
            z(e[1]),
            rc(tri[0]),
            rc(tri[1]),
            rc(tri[2]),
            z(tri[0]),
            z(tri[1]),
            z(tri[2]),
        );
    }
    let (mut lo, mut hi) = ([f32::MAX; 2], [f32::MIN; 2]);
    for p in &last {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if let Some(c) = std::env::args().nth(2).and_then(|c| c.parse().ok()) {
        println!("\ncolumn {c}:");
        section(&last, cols, c);
    }
    if let Some(r) = std::env::args().nth(3).and_then(|c| c.parse::<u32>().ok()) {
        println!("\nrow {r}:");
        for (i, p) in last
            .iter()
            .enumerate()
            .skip((r * cols) as usize)
            .take(cols as usize)
        {
            println!(
                "  ({r}, {:2}) x {:6.1} y {:6.1} z {:5.1} mm",
                i as u32 % cols,
                p[0] * 1e3,
                p[1] * 1e3,
                p[2] * 1e3
            );
        }
    }
    let cell = 0.015f32;
    println!("\nlayers, x -> right, y up, {cell} m cells:");
    let mut y = hi[1];
    while y >= lo[1] {
        let mut line = String::new();
        let mut x = lo[0];
        while x <= hi[0] {
            let n = layers_at(&mesh, &last, [x, y]);
            line.push(match n {
                0 => '.',
                1..=9 => char::from(b'0' + n as u8),
                _ => '#',
            });
            x += cell;
        }
        println!("{line}");
        y -= cell;
    }
}

/// Prints column `col` of the grid, particle by particle along the rows: where each one
/// ended up (for a side view of the layers).
fn section(x: &[[f32; 3]], cols: u32, col: u32) {
    for (i, p) in x
        .iter()
        .enumerate()
        .filter(|(i, _)| *i as u32 % cols == col)
    {
        println!(
            "  ({:2}, {col}) x {:6.1} y {:6.1} z {:5.1} mm",
            i as u32 / cols,
            p[0] * 1e3,
            p[1] * 1e3,
            p[2] * 1e3
        );
    }
}
