//! Feeds arbitrary bytes to both MCAP readers (and the indexed reader's integrity
//! checks and `verify`): every input must give frames or an error, never a panic, an
//! abort or unbounded memory.
#![no_main]

use std::io::Cursor;

use dataset::{McapIndexedReader, McapReader, ReadOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let opts = ReadOptions {
        max_particles: 1 << 16,
        ..ReadOptions::default()
    };
    if let Ok(r) = McapReader::new(Cursor::new(data), "<fuzz>".into(), opts.clone()) {
        for frame in r {
            if frame.is_err() {
                break;
            }
        }
    }
    if let Ok(r) = McapIndexedReader::from_bytes(data.to_vec(), "<fuzz>".into(), opts) {
        let n = r.frame_count();
        let _ = r.read_range(n / 2..n);
        // The full check `validate` runs, visual chunks included.
        let _ = r.verify();
        for frame in r {
            if frame.is_err() {
                break;
            }
        }
    }
});
