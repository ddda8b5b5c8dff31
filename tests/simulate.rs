//! End-to-end tests of `clothtool simulate` and the episode library: traces, scenes,
//! recorded frames, determinism and divergence.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use clothtool::episode::{EpisodeConfig, PipelineError, load_scene, record_episode, run_episode};
use dataset::{Holder, ReadOptions, Segmenter};

fn clothtool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

fn simulate(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(name);
    let mut args = vec!["simulate", "--out", path_str(&out)];
    args.extend_from_slice(extra);
    let o = clothtool(&args);
    assert!(o.status.success(), "simulate {extra:?}: {}", stderr(&o));
    out
}

#[test]
fn trace_errors_name_the_line_and_field() {
    let dir = tempfile::tempdir().expect("tempdir");
    let trace = dir.path().join("bad.jsonl");
    std::fs::write(
        &trace,
        "{\"t\": 0, \"left\": {\"pos\": [0, 0, 0.3]}}\n\n{\"t\": 0.1, \"left\": {\"pos\": [0, 0, 0.3], \"trigger\": \"on\"}}\n",
    )
    .expect("write");
    let out = dir.path().join("rec.xml");
    let o = clothtool(&[
        "simulate",
        "--trace",
        path_str(&trace),
        "--out",
        path_str(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("line 3") && err.contains("left.trigger"),
        "{err}"
    );
    assert!(err.contains("bad.jsonl"), "{err}");
    assert!(!out.exists());

    std::fs::write(
        &trace,
        "{\"t\": 0.5, \"right\": {\"pos\": [0, 0, 0.3]}}\n{\"t\": 0.2, \"right\": {\"pos\": [0, 0, 0.3]}}\n",
    )
    .expect("write");
    let o = clothtool(&[
        "simulate",
        "--trace",
        path_str(&trace),
        "--out",
        path_str(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("line 2") && err.contains("time does not increase"),
        "{err}"
    );
}

#[test]
fn builtin_corner_fold_records_a_clean_fold() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = simulate(
        dir.path(),
        "fold.xml",
        &[
            "--builtin",
            "corner-fold",
            "--scene",
            "napkin",
            "--tag",
            "who=test",
        ],
    );
    let o = clothtool(&["validate", path_str(&out)]);
    assert!(
        o.status.success(),
        "validate: {}",
        String::from_utf8_lossy(&o.stdout)
    );

    let rec = dataset::read(&out, &ReadOptions::default()).expect("reads back");
    let h = &rec.header;
    assert_eq!(
        (h.cloth.rows, h.cloth.cols, h.cloth.particle_count),
        (20, 20, 400)
    );
    assert_eq!(h.cloth.triangles.len(), 2 * 19 * 19);
    assert!((h.cloth.particle_radius_m - 0.0015).abs() < 1e-9);
    assert_eq!(h.grasp_points[0].particles, vec![0]);
    assert_eq!(h.grasp_points[4].particles, vec![9, 10]);
    assert_eq!(h.task.sequence, "1PC");
    assert_eq!(h.task.path, ["FL", "FO_1C"]);
    assert!(h.task.tags.contains(&("who".into(), "test".into())));
    assert_eq!(h.sample_rate_hz, 10.0);
    // 10 Hz frames at exact times; the trace settles for >= 1.5 s after retracting.
    assert!(rec.frames.len() > 60, "{} frames", rec.frames.len());
    for (i, f) in rec.frames.iter().enumerate() {
        assert_eq!(f.t_ns, i as u64 * 100_000_000);
        assert!(f.controllers.iter().all(|c| c.tracked));
    }

    // One grasp interval, c0 held by the left controller only.
    let mut seg = Segmenter::new();
    rec.frames.iter().for_each(|f| seg.push(f));
    let grasps = seg.grasp_intervals();
    assert_eq!(grasps.len(), 1, "{grasps:?}");
    let g = &grasps[0];
    assert_eq!(g.holders[0], Holder::Left);
    assert!(g.holders[1..].iter().all(|&x| x == Holder::None), "{g:?}");
    assert!(g.frames() >= 10, "held for {} frames", g.frames());
    // While held, the grasp point takes the controller's orientation and trigger is closed.
    let held = &rec.frames[g.start_frame as usize + 2];
    assert_eq!(
        held.grasp_points[0].orientation,
        held.controllers[0].orientation
    );
    assert!(held.controllers[0].trigger > 0.5);
    // The last released stretch is long enough to count as settled (>= 15 frames).
    let last_grasp_frame = g.end_frame as usize;
    assert!(rec.frames.len() - last_grasp_frame >= 15);

    // Last frame: corner c0 near the cloth centre, above the base layer beneath it.
    let last = rec.frames.last().expect("frames");
    let x = &last.positions;
    // The cloth centre is where the napkin started (the flap moves the mean of the
    // folded cloth toward the corner).
    let x0 = &rec.frames[0].positions;
    let centre = x0
        .iter()
        .fold([0.0f32; 2], |a, p| [a[0] + p[0], a[1] + p[1]]);
    let centre = centre.map(|v| v / x0.len() as f32);
    let c0 = last.grasp_points[0].position;
    assert_eq!(c0, x[0]);
    let d = (c0[0] - centre[0]).hypot(c0[1] - centre[1]);
    // The script places it 2.8 cm short of the centre (92 % of the way); allow the
    // flap some settling.
    assert!(d < 0.07, "c0 {c0:?} is {d} m from the centre {centre:?}");
    // Base particles (not in the flap r + c < 10) within 3 cm of c0 in the plane.
    let base_z = (0..400usize)
        .filter(|p| p % 20 + p / 20 >= 10)
        .filter(|&p| (x[p][0] - c0[0]).hypot(x[p][1] - c0[1]) < 0.03)
        .map(|p| x[p][2])
        .fold(f32::NEG_INFINITY, f32::max);
    assert!(base_z.is_finite(), "no base particle under c0");
    // One cloth thickness (3 mm) up, less the solver's ~0.4 mm contact tolerance.
    assert!(c0[2] - base_z > 0.0026, "c0 z {} over base {base_z}", c0[2]);

    // A clean fold lies flat: no particle under the table (radius 1.5 mm, less 0.1 mm
    // of contact tolerance) and none higher than four thicknesses (12 mm). Two layers
    // put particle centres at 1.5 and 4.5 mm; the rest is room for the crease's loop
    // (9.3 mm high with the napkin's cotton bending, docs/physics.md "Bending
    // stiffness"). Issue 4: the crease used to stand 3.4 cm high here.
    let t = 2.0 * h.cloth.particle_radius_m as f32;
    for (i, p) in x.iter().enumerate() {
        assert!(
            p[2] > 0.5 * t - 1e-4 && p[2] < 4.0 * t,
            "particle {i} at {p:?} after settling: not lying flat"
        );
    }
    // c0 lands near its mirror image across the fold line m01-m30 (the script aims 92 %
    // of the way there): the crease forms on the nearest line of particles, and the
    // cotton flap springs back (2.9 cm short measured; 1.3 cm with the old 100 m/N
    // chiffon, which this bound, one grid diagonal step of 1.9 cm, was set for). The
    // bound is the cloth-sim corner-fold test's for the default cloth.
    let (m01, m30) = (
        rec.frames[0].grasp_points[4].position,
        rec.frames[0].grasp_points[7].position,
    );
    let start = rec.frames[0].grasp_points[0].position;
    let d = [m30[0] - m01[0], m30[1] - m01[1]];
    let len = d[0].hypot(d[1]);
    let d = [d[0] / len, d[1] / len];
    let along = (start[0] - m01[0]) * d[0] + (start[1] - m01[1]) * d[1];
    let foot = [m01[0] + along * d[0], m01[1] + along * d[1]];
    let target = [
        start[0] + 0.92 * 2.0 * (foot[0] - start[0]),
        start[1] + 0.92 * 2.0 * (foot[1] - start[1]),
    ];
    let off = (c0[0] - target[0]).hypot(c0[1] - target[1]);
    assert!(
        off < 0.035,
        "c0 {c0:?} is {off} m from its target {target:?}"
    );
}

#[test]
fn builtin_half_fold_settles_flat() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = simulate(dir.path(), "half.xml", &["--builtin", "half-fold"]);
    let rec = dataset::read(&out, &ReadOptions::default()).expect("reads back");
    let t = 2.0 * rec.header.cloth.particle_radius_m as f32;
    let last = rec.frames.last().expect("frames");
    assert!(last.grasp_points.iter().all(|g| g.holder == Holder::None));
    let x = &last.positions;
    // Flat as for the corner fold (see builtin_corner_fold_records_a_clean_fold).
    for (i, p) in x.iter().enumerate() {
        assert!(
            p[2] > 0.5 * t - 1e-4 && p[2] < 3.0 * t,
            "particle {i} at {p:?} after settling: not lying flat"
        );
    }
    // c0 and c1 land 92 % of the way to their mirror images across the fold line
    // m30-m12 (where the script aims them), within 2 cm, one layer up.
    let first = &rec.frames[0].positions;
    let (a, b) = (
        rec.frames[0].grasp_points[7].position,
        rec.frames[0].grasp_points[5].position,
    );
    let d = [b[0] - a[0], b[1] - a[1]];
    let len = d[0].hypot(d[1]);
    let d = [d[0] / len, d[1] / len];
    for c in [0usize, 19] {
        let (s, p) = (first[c], x[c]);
        let along = (s[0] - a[0]) * d[0] + (s[1] - a[1]) * d[1];
        let foot = [a[0] + along * d[0], a[1] + along * d[1]];
        let target = [
            s[0] + 0.92 * 2.0 * (foot[0] - s[0]),
            s[1] + 0.92 * 2.0 * (foot[1] - s[1]),
        ];
        let off = (p[0] - target[0]).hypot(p[1] - target[1]);
        assert!(
            off < 0.02 && p[2] > t,
            "corner {c} at {p:?} is {off} m from its target {target:?}"
        );
    }
}

#[test]
fn same_seed_gives_identical_bytes_serial_or_parallel() {
    let dir = tempfile::tempdir().expect("tempdir");
    let args = ["--builtin", "half-fold", "--seed", "7", "--duration", "3"];
    let a = simulate(dir.path(), "a.xml", &args);
    let b = simulate(dir.path(), "b.xml", &args);
    let mut one = vec!["--threads", "1"];
    one.extend_from_slice(&args);
    let c = simulate(dir.path(), "c.xml", &one);
    let mut two = vec!["--threads", "2"];
    two.extend_from_slice(&args);
    let d = simulate(dir.path(), "d.xml", &two);
    let bytes = |p: &Path| std::fs::read(p).expect("read");
    let a_bytes = bytes(&a);
    assert_eq!(a_bytes, bytes(&b));
    assert_eq!(a_bytes, bytes(&c));
    assert_eq!(a_bytes, bytes(&d));
    // A different seed moves the cloth.
    let mut other = args.to_vec();
    other[3] = "8";
    let e = simulate(dir.path(), "e.xml", &other);
    assert_ne!(a_bytes, bytes(&e));
    let rec = dataset::read(&a, &ReadOptions::default()).expect("reads");
    assert_eq!(rec.header.task.seed, Some(7));
    // The seeded cloth is moved and turned, and the scripted hands still grasp it.
    assert_ne!(rec.frames[0].positions[0], [-0.25, -0.25, 0.0015]);
    assert!(
        rec.frames
            .iter()
            .any(|f| f.grasp_points[0].holder == Holder::Left)
    );
    assert!(
        rec.frames
            .iter()
            .any(|f| f.grasp_points[1].holder == Holder::Right)
    );
}

#[test]
fn a_diverging_scene_is_an_error_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let scene = dir.path().join("diverge.toml");
    // No colliders and absurd gravity: the state overflows within a few steps.
    std::fs::write(
        &scene,
        "colliders = []\n[params]\ngravity = [0.0, 0.0, -1e7]\n",
    )
    .expect("write");
    let out = dir.path().join("rec.xml");
    let o = clothtool(&[
        "simulate",
        "--scene",
        path_str(&scene),
        "--duration",
        "2",
        "--out",
        path_str(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(err.contains("diverged at step"), "{err}");
    assert!(!out.exists());
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .expect("list")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(left.len(), 1, "temporary files left behind: {left:?}");

    // The library reports the step and particle.
    let named = load_scene(path_str(&scene)).expect("loads");
    let cfg = EpisodeConfig {
        duration_s: Some(2.0),
        ..EpisodeConfig::default()
    };
    let r = run_episode(&named.scene, None, &cfg, &out, &mut |_, _| {});
    match r {
        Err(PipelineError::Diverged { step, particle }) => {
            assert!(step < 60 && (particle as usize) < 400, "{step} {particle}");
        }
        other => panic!("expected Diverged, got {other:?}"),
    }
    assert!(!out.exists());
}

#[test]
fn mcap_output_validates_and_matches_the_xml_frames() {
    let dir = tempfile::tempdir().expect("tempdir");
    let args = ["--scene", "drop", "--duration", "1"];
    let x = simulate(dir.path(), "drop.xml", &args);
    let m = simulate(dir.path(), "drop.mcap", &args);
    let o = clothtool(&["validate", path_str(&m)]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stdout));
    let rx = dataset::read(&x, &ReadOptions::default()).expect("xml");
    let rm = dataset::read(&m, &ReadOptions::default()).expect("mcap");
    assert_eq!(rx.frames.len(), 11);
    assert_eq!(rx.frames, rm.frames);
    // Without a trace no controller is tracked, and the napkin falls toward the floor.
    assert!(
        rx.frames
            .iter()
            .all(|f| f.controllers.iter().all(|c| !c.tracked))
    );
    let z0 = rx.frames[0].positions[0][2];
    let z1 = rx.frames[10].positions[0][2];
    assert!(z0 > 0.29 && z1 < 0.05, "{z0} -> {z1}");
    let o = clothtool(&[
        "simulate",
        "--scene",
        "drop",
        "--rate",
        "100",
        "--out",
        path_str(&x),
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        stderr(&o).contains("at most the solver's 60 Hz"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn example_scene_files_load_and_unknown_keys_are_named() {
    let scenes = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes");
    let slippery = load_scene(path_str(&scenes.join("napkin-slippery.toml"))).expect("loads");
    assert_eq!(slippery.scene.params.substeps, 8);
    assert_eq!(slippery.scene.colliders[0].friction.static_coefficient, 0.3);
    assert_eq!(slippery.scene.mesh.particle_count(), 400);
    let set = load_scene(path_str(&scenes.join("napkin-set-creases.toml"))).expect("loads");
    let m = &set.scene.params.material;
    assert_eq!((m.bend_creep_gate, m.bend_set_whole), (Some(0.02), true));
    assert_eq!((m.bend_yield, m.compression_set), (0.1, 1.0));
    assert_eq!(set.scene.params.contact.self_friction, 0.8);
    assert_eq!(set.scene.mesh.particle_count(), 400);
    let square = load_scene(path_str(&scenes.join("square-60cm.toml"))).expect("loads");
    assert_eq!(square.name, "square-60cm");
    assert_eq!(square.scene.mesh.particle_count(), 625);
    assert_eq!(square.scene.colliders.len(), 2);
    assert_eq!(square.scene.params.iterations, 2);
    // The square cloth runs and records its own grid and thickness.
    let cfg = EpisodeConfig {
        duration_s: Some(0.2),
        cloth_name: square.name.clone(),
        ..EpisodeConfig::default()
    };
    let (rec, _) = record_episode(&square.scene, None, &cfg).expect("runs");
    assert_eq!((rec.header.cloth.rows, rec.header.cloth.cols), (25, 25));
    assert_eq!(
        rec.header.cloth.size_m,
        [0.6000000238418579, 0.6000000238418579]
    );
    assert!((rec.header.cloth.particle_radius_m - 0.002).abs() < 1e-6);
    assert_eq!(rec.header.cloth.name, "square-60cm");

    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[params.contact]\nthicknes = 0.003\n").expect("write");
    let out = dir.path().join("rec.xml");
    let o = clothtool(&[
        "simulate",
        "--scene",
        path_str(&bad),
        "--out",
        path_str(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("thicknes") && err.contains("bad.toml"),
        "{err}"
    );
    let o = clothtool(&["simulate", "--scene", "tablecoth", "--out", path_str(&out)]);
    assert!(stderr(&o).contains("built-in scenes: napkin, tablecloth, drop"));
}

#[test]
fn simulate_reports_self_intersections_and_peak_strain_at_the_end() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("fold.xml");
    let run = |limit: &str| {
        clothtool(&[
            "simulate",
            "--builtin",
            "corner-fold",
            "--out",
            path_str(&out),
            "--strain-limit",
            limit,
        ])
    };
    // The clean corner fold ends layered, at rest and under the 10 % default.
    let o = run("0.1");
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(
        text.contains("at the end: 0 self-intersections"),
        "stdout: {text}"
    );
    assert!(text.contains("peak strain"), "stdout: {text}");
    assert!(!stderr(&o).contains("warning"), "stderr: {}", stderr(&o));
    // Any strain is above a zero limit: warned on stderr, still exit 0 with the file.
    let o = run("0");
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("warning: peak strain") && err.contains("above the 0.00 % limit"),
        "stderr: {err}"
    );
    assert!(!err.contains("intersects itself"), "stderr: {err}");
}

/// Issue 12: `--trace t.csv` reads CSV (the format follows the extension), a bad cell is
/// named by line, column and column name, and a built-in trace saved as CSV drives the
/// same episode as the built-in itself.
#[test]
fn csv_traces_by_extension() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("bad.csv");
    std::fs::write(
        &bad,
        "t,left_x,left_y,left_z,left_trigger\n0,0,0,0.3,0\n0.1,0,0,0.3,on\n",
    )
    .expect("write");
    let out = dir.path().join("rec.xml");
    let o = clothtool(&[
        "simulate",
        "--trace",
        path_str(&bad),
        "--out",
        path_str(&out),
    ]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("bad.csv") && err.contains("line 3, column 5 (left_trigger)"),
        "{err}"
    );
    assert!(!out.exists());

    let csv = dir.path().join("fold.csv");
    let builtin = simulate(
        dir.path(),
        "builtin.xml",
        &["--builtin", "corner-fold", "--save-trace", path_str(&csv)],
    );
    let text = std::fs::read_to_string(&csv).expect("saved trace");
    assert!(
        text.starts_with("t,left_x,left_y,left_z,"),
        "{}",
        &text[..80]
    );
    let from_csv = simulate(dir.path(), "from_csv.xml", &["--trace", path_str(&csv)]);
    let frames = |p: &Path| {
        dataset::read(p, &ReadOptions::default())
            .expect("reads")
            .frames
    };
    assert_eq!(frames(&from_csv), frames(&builtin));
}
