//! Feeds arbitrary bytes to the XML reader and iterates every frame: frames or errors,
//! never a panic.
#![no_main]

use dataset::{ReadOptions, XmlReader};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let opts = ReadOptions {
        max_particles: 1 << 16,
        ..ReadOptions::default()
    };
    if let Ok(r) = XmlReader::new(data, "<fuzz>".into(), opts) {
        for frame in r.take(1 << 16) {
            let _ = frame;
        }
    }
});
