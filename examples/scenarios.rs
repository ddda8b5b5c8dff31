//! Runs the scripted physics scenarios of issue 10 and prints the measured table
//! (Markdown) to stdout.
//!
//! ```text
//! cargo run --release --example scenarios                 # all of them
//! cargo run --release --example scenarios -- fo_h drop    # names containing any word
//! ```
//!
//! Exit code 0 whatever the verdicts: this reports, the tests in `tests/scenarios.rs`
//! assert.

use std::time::Instant;

use clothtool::scenarios;

fn main() {
    let words: Vec<String> = std::env::args().skip(1).collect();
    let started = Instant::now();
    let rows: Vec<_> = scenarios::all()
        .into_iter()
        .filter(|s| words.is_empty() || words.iter().any(|w| s.name.contains(w.as_str())))
        .map(|s| {
            let t = Instant::now();
            let r = scenarios::run(&s);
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
