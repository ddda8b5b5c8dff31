//! Runs the scripted physics scenarios of issue 10 and prints the measured table
//! (Markdown) to stdout.
//!
//! ```text
//! cargo run --release --example scenarios                 # all of them
//! cargo run --release --example scenarios -- fo_h drop    # names containing any word
//! cargo run --release --example scenarios -- --refine 1 fo_h   # with a parameter changed
//! ```
//!
//! Parameter trials (each changes every scenario's scene before it runs):
//! `--refine N` (`SimParams::refine`), `--crease-reach M|auto|off` (`contact.crease_reach`,
//! m; `off` skips every near-neighbour pair, as before the crease work),
//! `--substeps N`, `--substep-travel M` and `--max-substeps N` (`substep_travel`, m, and
//! `max_substeps`), `--untangle on|off` (`contact.untangle`), `--sleep-radius M`
//! (`sleep_radius`, m), `--self-friction MU` (`contact.self_friction`), `--max-compression F`
//! (`material.max_compression`), `--fold-shortening on|off` (`material.fold_shortening`),
//! `--line-half-length M` (`grasp.line_half_length`, the L grasp's reach along the edge),
//! `--pinch-radius M` (`grasp.pinch_radius`, what a P grasp takes around its point),
//! `--bend-compliance C` (`material.bend_compliance`, m/N), `--bend-creep R`
//! (`material.bend_creep`, 1/s), `--bend-yield F` (`material.bend_yield`),
//! `--bend-creep-gate V` (`material.bend_creep_gate`, m/s), `--bend-set-whole`
//! (`material.bend_set_whole`), `--compression-set R` (`material.compression_set`, 1/s),
//! `--save-traces DIR` (writes `DIR/<scenario>.jsonl`, what
//! the hands did: `clothtool simulate --trace DIR/<scenario>.jsonl --scene napkin` replays
//! it for `clothtool render`).
//!
//! Exit code 0 whatever the verdicts: this reports, the tests in `tests/scenarios.rs`
//! assert.

use std::time::Instant;

use clothtool::scenarios;

fn main() {
    let mut words: Vec<String> = Vec::new();
    let mut refine: Option<u32> = None;
    let mut crease_reach: Option<Option<f32>> = None;
    let mut substeps: Option<u32> = None;
    let mut substep_travel: Option<f32> = None;
    let mut max_substeps: Option<u32> = None;
    let mut untangle: Option<bool> = None;
    let mut sleep_radius: Option<f32> = None;
    let mut self_friction: Option<f32> = None;
    let mut max_compression: Option<f32> = None;
    let mut compression_set: Option<f32> = None;
    let mut fold_shortening: Option<bool> = None;
    let mut line_half_length: Option<f32> = None;
    let mut pinch_radius: Option<f32> = None;
    let mut creep_gate: Option<f32> = None;
    let mut set_whole = false;
    let mut bend_compliance: Option<f32> = None;
    let mut bend_creep: Option<f32> = None;
    let mut bend_yield: Option<f32> = None;
    let mut save_traces: Option<std::path::PathBuf> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .unwrap_or_else(|| panic!("{name} needs a value"))
        };
        let mut number = |name: &str| -> f32 {
            let v = value(name);
            v.parse()
                .unwrap_or_else(|_| panic!("{name} needs a number, got {v:?}"))
        };
        match a.as_str() {
            "--refine" => refine = Some(value("--refine").parse().expect("--refine N")),
            "--crease-reach" => {
                let v = value("--crease-reach");
                crease_reach = Some(match v.as_str() {
                    "auto" => None,
                    "off" => Some(1e3),
                    m => Some(m.parse().expect("--crease-reach M|auto|off")),
                });
            }
            "--untangle" => untangle = Some(value("--untangle") == "on"),
            "--substeps" => substeps = Some(value("--substeps").parse().expect("--substeps N")),
            "--substep-travel" => substep_travel = Some(number("--substep-travel")),
            "--max-substeps" => {
                max_substeps = Some(value("--max-substeps").parse().expect("--max-substeps N"))
            }
            "--sleep-radius" => sleep_radius = Some(number("--sleep-radius")),
            "--self-friction" => self_friction = Some(number("--self-friction")),
            "--max-compression" => max_compression = Some(number("--max-compression")),
            "--compression-set" => compression_set = Some(number("--compression-set")),
            "--fold-shortening" => fold_shortening = Some(value("--fold-shortening") == "on"),
            "--line-half-length" => line_half_length = Some(number("--line-half-length")),
            "--pinch-radius" => pinch_radius = Some(number("--pinch-radius")),
            "--bend-creep-gate" => creep_gate = Some(number("--bend-creep-gate")),
            "--bend-set-whole" => set_whole = true,
            "--bend-compliance" => bend_compliance = Some(number("--bend-compliance")),
            "--bend-creep" => bend_creep = Some(number("--bend-creep")),
            "--bend-yield" => bend_yield = Some(number("--bend-yield")),
            "--save-traces" => save_traces = Some(value("--save-traces").into()),
            _ => words.push(a),
        }
    }
    let tweak = |scene: &mut cloth_sim::Scene| {
        if let Some(r) = refine {
            scene.params.refine = r;
        }
        if let Some(c) = crease_reach {
            scene.params.contact.crease_reach = c;
        }
        if let Some(u) = untangle {
            scene.params.contact.untangle = u;
        }
        if let Some(t) = substep_travel {
            scene.params.substep_travel = t;
        }
        if let Some(n) = max_substeps {
            scene.params.max_substeps = n;
        }
        if let Some(s) = substeps {
            scene.params.substeps = s;
        }
        if let Some(r) = sleep_radius {
            scene.params.sleep_radius = r;
        }
        if let Some(f) = max_compression {
            scene.params.material.max_compression = f;
        }
        if let Some(r) = compression_set {
            scene.params.material.compression_set = r;
        }
        if let Some(mu) = self_friction {
            scene.params.contact.self_friction = mu;
        }
        if let Some(f) = fold_shortening {
            scene.params.material.fold_shortening = f;
        }
        if let Some(r) = pinch_radius {
            scene.params.grasp.pinch_radius = r;
        }
        if creep_gate.is_some() {
            scene.params.material.bend_creep_gate = creep_gate;
        }
        if set_whole {
            scene.params.material.bend_set_whole = true;
        }
        if let Some(h) = line_half_length {
            scene.params.grasp.line_half_length = h;
        }
        if let Some(c) = bend_compliance {
            scene.params.material.bend_compliance = c;
        }
        if let Some(r) = bend_creep {
            scene.params.material.bend_creep = r;
        }
        if let Some(y) = bend_yield {
            scene.params.material.bend_yield = y;
        }
    };
    let started = Instant::now();
    let rows: Vec<_> = scenarios::all()
        .into_iter()
        .filter(|s| words.is_empty() || words.iter().any(|w| s.name.contains(w.as_str())))
        .map(|s| {
            let t = Instant::now();
            let r = scenarios::run_with(&s, tweak);
            eprintln!("{}: {:.1} s", s.name, t.elapsed().as_secs_f64());
            if let (Some(dir), Ok(o)) = (&save_traces, &r) {
                std::fs::create_dir_all(dir).expect("--save-traces: create the directory");
                let path = dir.join(format!("{}.jsonl", s.name));
                let file = std::fs::File::create(&path).expect("--save-traces: create a file");
                let mut out = std::io::BufWriter::new(file);
                o.played
                    .write(&mut out)
                    .expect("--save-traces: write the trace");
                std::io::Write::flush(&mut out).expect("--save-traces: write the trace");
            }
            (s, r)
        })
        .collect();
    print!("{}", scenarios::render_table(&rows));
    eprintln!(
        "{} scenarios in {:.1} s",
        rows.len(),
        started.elapsed().as_secs_f64()
    );
}
