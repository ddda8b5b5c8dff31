//! Creases in any direction (issue 10 item 3): a one-hand fold about a diagonal line must
//! end with a crease as straight as a fold along the mesh lines, and every corner must
//! fold to the centre as well as every other.
//!
//! Straightness is measured on the settled napkin: the crease is where the cloth reaches
//! furthest past the fold line. Along the fold line, in bins one grid spacing wide, take
//! the furthest reach of the cloth; the crease waviness is the spread (max - min) of
//! those reaches over the bins inside the cloth. A staircase crease, one grid cell wide,
//! has a waviness of about a cell diagonal; a straight one a few millimetres.
//!
//! `cargo test --release -p cloth-sim --test creases -- --nocapture --include-ignored`
//! prints the table (docs/physics.md, "Creases in any direction").

mod common;

use cloth_sim::{Scene, Solver};
use common::{HandPath, fold_path, run_paths};

/// Grid spacing of the napkin (m).
const SPACING: f32 = 0.5 / 19.0;

/// What a fold left behind.
#[derive(Debug)]
struct Crease {
    /// RMS deviation of the crease's reach from a smooth (quadratic) curve along the
    /// fold line (m): the staircase.
    roughness: f32,
    /// Spread of that smooth curve (m): how much the crease bows.
    bow: f32,
    /// Largest reach of the cloth past the fold line (m); the crease's roundness.
    bulge: f32,
    /// RMS distance in the table plane of the moved particles from their mirror images (m).
    fold_error: f32,
}

/// Folds the napkin by carrying `grips` (particle, target particle whose mirror is the
/// target) about the line `a`-`b` (world xy), settles 2 s, measures the crease.
fn fold(scene: &Scene, grips: &[u32], a: [f32; 2], b: [f32; 2]) -> Crease {
    let mut solver = Solver::new(scene).expect("valid scene");
    let mut st = scene.initial_state();
    let x0 = st.positions().to_vec();
    let t = scene.params.contact.thickness;
    let d = {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let l = dx.hypot(dy);
        [dx / l, dy / l]
    };
    // Normal toward the side that stays (away from the first grasped particle).
    let g = x0[grips[0] as usize];
    let mut n = [-d[1], d[0]];
    if (g[0] - a[0]) * n[0] + (g[1] - a[1]) * n[1] > 0.0 {
        n = [-n[0], -n[1]];
    }
    let s_of = |p: [f32; 3]| (p[0] - a[0]) * n[0] + (p[1] - a[1]) * n[1];
    let mirror = |p: [f32; 3]| {
        let s = s_of(p);
        [p[0] - 2.0 * s * n[0], p[1] - 2.0 * s * n[1], p[2]]
    };
    let paths: Vec<HandPath> = grips
        .iter()
        .map(|&p| {
            let p0 = x0[p as usize];
            let m = mirror(p0);
            // 6 % short of the mirror image, as the scenario folds (a flap laid exactly
            // onto the base edge hangs its edge over it).
            let to = [
                p0[0] + 0.94 * (m[0] - p0[0]),
                p0[1] + 0.94 * (m[1] - p0[1]),
                p0[2] + t,
            ];
            let apex = (0.6 * s_of(p0).abs()).max(0.05);
            fold_path(p0, to, apex, 0.015)
        })
        .collect();
    let reports = run_paths(&mut solver, &mut st, [paths.first(), paths.get(1)], 2.0);
    assert!(
        reports.iter().any(|r| r.grasp.any_held()),
        "the fold never grasped"
    );
    let x = &aligned(&x0, st.positions(), &|p| s_of(p) > 3.0 * SPACING);
    // Reach past the fold line, binned along it; only bins whose stretch of the line
    // lies inside the rest cloth with a cell to spare count.
    let along = |p: [f32; 3]| (p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1];
    let (lo, hi) = x0
        .iter()
        .filter(|p| s_of(**p).abs() < 0.5 * SPACING)
        .map(|p| along(*p))
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(l, h), v| {
            (l.min(v), h.max(v))
        });
    let (lo, hi) = (lo + SPACING, hi - SPACING);
    let bins = ((hi - lo) / SPACING).floor().max(1.0) as usize;
    let mut reach = vec![f32::NEG_INFINITY; bins];
    // The outline is sampled along every mesh edge, so that each bin sees the cloth's
    // reach and not only where particles happen to sit (a diagonal line of particles
    // is spaced 1.4 bins apart).
    for e in scene.mesh.edges() {
        let (pa, pb) = (x[e[0] as usize], x[e[1] as usize]);
        for k in 0..=8 {
            let f = k as f32 / 8.0;
            let p: [f32; 3] = std::array::from_fn(|i| pa[i] + f * (pb[i] - pa[i]));
            let u = (along(p) - lo) / SPACING;
            if u >= 0.0 && (u as usize) < bins {
                let r = &mut reach[u as usize];
                *r = r.max(-s_of(p));
            }
        }
    }
    let reach: Vec<f32> = reach.into_iter().filter(|r| r.is_finite()).collect();
    let max = reach.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let (fit, roughness) = quadratic_fit(&reach);
    let bow = fit.iter().copied().fold(f32::NEG_INFINITY, f32::max)
        - fit.iter().copied().fold(f32::INFINITY, f32::min);
    let moved: Vec<usize> = (0..x.len()).filter(|&i| s_of(x0[i]) < 0.0).collect();
    let sum2: f32 = moved
        .iter()
        .map(|&i| {
            let m = mirror(x0[i]);
            (x[i][0] - m[0]).powi(2) + (x[i][1] - m[1]).powi(2)
        })
        .sum();
    Crease {
        roughness,
        bow,
        bulge: max,
        fold_error: (sum2 / moved.len().max(1) as f32).sqrt(),
    }
}

/// The least-squares quadratic through `y` (at 0, 1, 2, ...) and the RMS residual.
fn quadratic_fit(y: &[f32]) -> (Vec<f32>, f32) {
    let n = y.len();
    if n < 3 {
        return (y.to_vec(), 0.0);
    }
    // Normal equations in f64, t centred and scaled to [-1, 1].
    let t = |i: usize| (2.0 * i as f64 / (n - 1) as f64) - 1.0;
    let mut m = [[0.0f64; 4]; 3];
    for (i, &yi) in y.iter().enumerate() {
        let b = [1.0, t(i), t(i) * t(i)];
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += b[r] * b[c];
            }
            m[r][3] += b[r] * f64::from(yi);
        }
    }
    for col in 0..3 {
        let pivot = m[col];
        for (r, row) in m.iter_mut().enumerate() {
            if r != col {
                let f = row[col] / pivot[col];
                for (v, p) in row.iter_mut().zip(pivot) {
                    *v -= f * p;
                }
            }
        }
    }
    let coef: Vec<f64> = m
        .iter()
        .enumerate()
        .map(|(r, row)| row[3] / row[r])
        .collect();
    let fit: Vec<f32> = (0..n)
        .map(|i| (coef[0] + coef[1] * t(i) + coef[2] * t(i) * t(i)) as f32)
        .collect();
    let ss: f32 = y.iter().zip(&fit).map(|(a, b)| (a - b).powi(2)).sum();
    (fit, (ss / n as f32).sqrt())
}

/// `x` moved rigidly in the table plane so that the particles `base` picks (by rest
/// position) best match their rest positions `x0` (2-D Procrustes): the crease is then
/// measured in the cloth's frame, whatever the base layer slid (the two-hand half
/// fold drags it, docs/physics.md).
fn aligned(x0: &[[f32; 3]], x: &[[f32; 3]], base: &dyn Fn([f32; 3]) -> bool) -> Vec<[f32; 3]> {
    let ids: Vec<usize> = (0..x0.len()).filter(|&i| base(x0[i])).collect();
    let n = ids.len().max(1) as f32;
    let mean = |v: &[[f32; 3]]| {
        ids.iter().fold([0.0f32; 2], |m, &i| {
            [m[0] + v[i][0] / n, m[1] + v[i][1] / n]
        })
    };
    let (q0, p0) = (mean(x0), mean(x));
    let (mut sc, mut cc) = (0.0f32, 0.0f32);
    for &i in &ids {
        let (px, py) = (x[i][0] - p0[0], x[i][1] - p0[1]);
        let (qx, qy) = (x0[i][0] - q0[0], x0[i][1] - q0[1]);
        sc += px * qy - py * qx;
        cc += px * qx + py * qy;
    }
    let (sn, cs) = sc.atan2(cc).sin_cos();
    x.iter()
        .map(|p| {
            let (px, py) = (p[0] - p0[0], p[1] - p0[1]);
            [q0[0] + cs * px - sn * py, q0[1] + sn * px + cs * py, p[2]]
        })
        .collect()
}

/// World xy of napkin particle (row, column) at rest.
fn at(r: u32, c: u32) -> [f32; 2] {
    let x = Scene::napkin().initial_state().positions()[(r * 20 + c) as usize];
    [x[0], x[1]]
}

fn mid2(a: [f32; 2], b: [f32; 2]) -> [f32; 2] {
    [0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])]
}

/// The folds compared: a half fold along the mesh lines (two hands), both diagonals,
/// and each corner to the centre.
fn folds(scene: &Scene) -> Vec<(&'static str, Crease)> {
    let (c0, c1, c2, c3) = (at(0, 0), at(0, 19), at(19, 19), at(19, 0));
    let (m01, m12, m23, m30) = (mid2(c0, c1), mid2(c1, c2), mid2(c2, c3), mid2(c3, c0));
    vec![
        (
            "half fold c0,c1 onto c3,c2 (mesh line)",
            fold(scene, &[0, 19], m30, m12),
        ),
        (
            "diagonal c0 onto c2 (about c1-c3)",
            fold(scene, &[0], c1, c3),
        ),
        (
            "diagonal c1 onto c3 (about c0-c2)",
            fold(scene, &[19], c0, c2),
        ),
        ("corner c0 to the centre", fold(scene, &[0], m01, m30)),
        ("corner c1 to the centre", fold(scene, &[19], m01, m12)),
        ("corner c2 to the centre", fold(scene, &[399], m12, m23)),
        ("corner c3 to the centre", fold(scene, &[380], m23, m30)),
    ]
}

fn print(title: &str, rows: &[(&str, Crease)]) {
    println!("{title}");
    println!("| fold | crease roughness RMS (mm) | bow (mm) | bulge (mm) | fold error RMS (mm) |");
    println!("|---|---|---|---|---|");
    for (name, c) in rows {
        println!(
            "| {name} | {:.1} | {:.1} | {:.1} | {:.1} |",
            1e3 * c.roughness,
            1e3 * c.bow,
            1e3 * c.bulge,
            1e3 * c.fold_error
        );
    }
}

#[test]
fn every_corner_folds_to_the_centre_with_a_smooth_crease() {
    let rows = folds(&Scene::napkin());
    print("default napkin", &rows);
    let axis = &rows[0].1;
    for (name, c) in &rows[3..] {
        assert!(
            c.roughness <= 2.0 * axis.roughness.max(0.001),
            "{name}: crease roughness {:.1} mm vs {:.1} mm along the mesh lines",
            1e3 * c.roughness,
            1e3 * axis.roughness
        );
    }
}

#[test]
#[ignore = "issue 10 item 3: diagonal creases 3.3 mm RMS rough (a staircase) against 0.8 mm along the mesh lines, with the cotton bending (2.2 and 1.9 against 0.4 with the 100 m/N chiffon)"]
fn diagonal_folds_crease_as_straight_as_the_mesh_lines() {
    let rows = folds(&Scene::napkin());
    let axis = &rows[0].1;
    for (name, c) in &rows[1..3] {
        assert!(
            c.roughness <= 2.0 * axis.roughness.max(0.001),
            "{name}: crease roughness {:.1} mm vs {:.1} mm along the mesh lines",
            1e3 * c.roughness,
            1e3 * axis.roughness
        );
    }
}

#[test]
#[ignore = "issue 10 item 3: the crease ends 19.4, 2.6, 19.7, 2.0 mm past the fold line for c0..c3 with the cotton bending (19.5, 6.4, 1.3, 6.6 with the 100 m/N chiffon)"]
fn every_corner_folds_to_the_centre_alike() {
    let rows = folds(&Scene::napkin());
    let bulge: Vec<f32> = rows[3..].iter().map(|r| r.1.bulge).collect();
    let (lo, hi) = bulge
        .iter()
        .fold((f32::INFINITY, 0.0f32), |(l, h), &b| (l.min(b), h.max(b)));
    assert!(hi - lo < 0.005, "crease bulges {bulge:?} m");
}
