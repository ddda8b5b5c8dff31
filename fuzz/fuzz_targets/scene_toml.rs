//! Any text as a scene file: parse and build return a scene or an error naming the key,
//! never panic (the size limits keep a built scene small enough to place).
#![no_main]

use clothtool::episode::SceneFile;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(file) = SceneFile::parse(text)
        && let Ok(named) = file.build()
    {
        let _ = named.scene.initial_state();
    }
});
