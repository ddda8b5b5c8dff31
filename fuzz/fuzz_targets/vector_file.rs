//! Any bytes as a dGLI test-vector file: `vectors::evaluate_file` returns evaluations or
//! an error, never panics, and rendering what it evaluated never fails.
#![no_main]

use clothtool::vectors::{evaluate_file, render_json, render_text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok((file, evaluations)) = evaluate_file(text) {
        render_json(&file, &evaluations).expect("rendering computed values");
        let _ = render_text(&evaluations);
    }
});
