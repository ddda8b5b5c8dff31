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
//! `--refine N` (`SimParams::refine`), `--crease-reach M|none` (`contact.crease_reach`, m),
//! `--substeps N`, `--untangle on|off` (`contact.untangle`).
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
    let mut untangle: Option<bool> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| {
            args.next()
                .unwrap_or_else(|| panic!("{name} needs a value"))
        };
        match a.as_str() {
            "--refine" => refine = Some(value("--refine").parse().expect("--refine N")),
            "--crease-reach" => {
                let v = value("--crease-reach");
                crease_reach = Some((v != "none").then(|| v.parse().expect("--crease-reach M")));
            }
            "--untangle" => untangle = Some(value("--untangle") == "on"),
            "--substeps" => substeps = Some(value("--substeps").parse().expect("--substeps N")),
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
        if let Some(s) = substeps {
            scene.params.substeps = s;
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
