//! Feeds arbitrary bytes to the XML reader and iterates every frame, once as most
//! commands read (model fields only) and once as `convert` reads (unmapped children kept
//! as opaque XML, which the writers then check): frames or errors, never a panic, and a
//! frame with opaque children always passes the writers' check.
#![no_main]

use dataset::{ReadOptions, XmlReader, XmlWriter};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for keep_unmapped in [false, true] {
        let opts = ReadOptions {
            max_particles: 1 << 16,
            keep_unmapped,
            ..ReadOptions::default()
        };
        if let Ok(mut r) = XmlReader::new(data, "<fuzz>".into(), opts) {
            let header = r.header().clone();
            for frame in r.by_ref().take(1 << 16) {
                if let Ok(mut f) = frame
                    && !f.extra.is_empty()
                    && f.extra.iter().map(|x| x.xml.len()).sum::<usize>() <= dataset::MAX_EXTRA_BYTES
                {
                    // What the reader kept is what a writer accepts (or refuses for a
                    // reason other than the opaque children).
                    f.index = 0;
                    if let Ok(mut w) = XmlWriter::new(Vec::new(), &header)
                        && let Err(e) = w.write_frame(&f)
                    {
                        assert!(!e.to_string().contains("opaque child"), "{e}");
                    }
                }
            }
        }
    }
});
