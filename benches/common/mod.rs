//! Shared bench inputs, generated in code so every run measures the same data.

#![allow(dead_code)] // each bench uses a different subset

use std::path::{Path, PathBuf};
use std::time::Instant;

use dataset::{ClothInfo, Frame, Header, Holder, RIGHT, Recording, XmlWriter};

/// A `frames`-frame recording of a `side x side` cloth (0.5 m) with a travelling wave
/// and a grasp in the middle third, so every float has a realistic number of digits.
pub fn wavy_recording(frames: u32, side: u32) -> Recording {
    let header = Header::for_grid(ClothInfo::grid("napkin", side, side, 0.5, 0.5));
    let n = side * side;
    let frames = (0..frames)
        .map(|i| {
            let t = f64::from(i) * 0.1;
            let positions = (0..n)
                .map(|p| {
                    let r = header.cloth.grid_rest_position(p);
                    let z = 0.02
                        * ((f64::from(r[0]) * 12.0 + t).sin() * (f64::from(r[1]) * 9.0 - t).cos());
                    [r[0], r[1], (0.0015 + z.abs()) as f32]
                })
                .collect();
            let mut f = Frame::new(i, dataset::seconds_to_ns(t), positions);
            f.controllers[RIGHT].position = [0.3 * t.sin() as f32, -0.2, 0.31];
            f.controllers[RIGHT].trigger = (t.sin() * 0.5 + 0.5) as f32;
            f.controllers[RIGHT].tracked = true;
            f.update_grasp_positions(&header.grasp_points);
            if (frames_third(i)) == 1 {
                f.grasp_points[0].holder = Holder::Right;
            }
            f
        })
        .collect();
    Recording { header, frames }
}

fn frames_third(i: u32) -> u32 {
    (i / 200).min(2)
}

/// Where bench data files live (inside the cargo target directory).
pub fn data_dir() -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("target"));
    let dir = target.join("bench-data");
    std::fs::create_dir_all(&dir).expect("create bench data dir");
    dir
}

/// Writes `rec` as XML to `path` (atomically) and returns its size in bytes.
pub fn write_xml(path: &Path, rec: &Recording) -> u64 {
    let mut w = XmlWriter::create(path, &rec.header).expect("create");
    for f in &rec.frames {
        w.write_frame(f).expect("frame");
    }
    w.finish().expect("finish").bytes
}

/// Best-of-`n` wall time of `f`, seconds.
pub fn best_of(n: usize, mut f: impl FnMut()) -> f64 {
    (0..n)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}
