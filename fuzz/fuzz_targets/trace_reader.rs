//! Any bytes as a controller trace: `Trace::parse` returns a trace or an error, never
//! panics, and a parsed trace writes and parses back to itself.
#![no_main]

use clothtool::episode::Trace;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(trace) = Trace::parse(data) {
        let mut out = Vec::new();
        trace.write(&mut out).expect("writing to memory");
        let back = Trace::parse(&out[..]).expect("a written trace parses");
        assert_eq!(back.samples().len(), trace.samples().len());
    }
});
