//! End-to-end tests of `clothtool render`: GIF and PNG outputs from a simulated recording.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn clothtool(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("temp paths are UTF-8")
}

/// A 1.2 s corner-fold recording (13 frames at 10 Hz) with tracked controllers.
fn recording(dir: &Path) -> PathBuf {
    let out = dir.join("rec.xml");
    let o = clothtool(&[
        "simulate",
        "--builtin",
        "corner-fold",
        "--duration",
        "1.2",
        "--out",
        path_str(&out),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "PNG signature");
    assert_eq!(&bytes[12..16], b"IHDR");
    let be = |o: usize| u32::from_be_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
    (be(16), be(20))
}

#[test]
fn gif_has_a_valid_header_and_one_frame_per_rendered_frame() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let gif = dir.path().join("out.gif");
    let o = clothtool(&[
        "render",
        path_str(&rec),
        "--out",
        path_str(&gif),
        "--size",
        "320x180",
        "--every",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(String::from_utf8_lossy(&o.stdout).contains("7 GIF frames of 13"));
    let bytes = std::fs::read(&gif).expect("gif written");
    assert_eq!(&bytes[..6], b"GIF89a");
    assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]), 320);
    assert_eq!(u16::from_le_bytes([bytes[8], bytes[9]]), 180);
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(&bytes[..]).expect("decodes");
    let mut frames = 0;
    let mut distinct = std::collections::HashSet::new();
    while let Some(f) = dec.read_next_frame().expect("frame decodes") {
        assert_eq!((f.width, f.height), (320, 180));
        // 2 frames at 10 Hz = 20 cs per GIF frame.
        assert_eq!(f.delay, 20);
        distinct.insert(f.buffer.to_vec());
        frames += 1;
    }
    assert_eq!(frames, 7); // ceil(13 / 2)
    // The controller moves, so the frames differ.
    assert!(distinct.len() > 3);

    // Same input, same bytes.
    let again = dir.path().join("again.gif");
    let o = clothtool(&[
        "render",
        path_str(&rec),
        "--out",
        path_str(&again),
        "--size",
        "320x180",
        "--every",
        "2",
    ]);
    assert!(o.status.success());
    assert_eq!(bytes, std::fs::read(&again).expect("read"));
}

#[test]
fn png_frames_have_the_requested_size_and_draw_the_cloth() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let out = dir.path().join("frames");
    for (view, w, h) in [("both", 400u32, 200u32), ("top", 240, 240)] {
        let sub = out.join(view);
        let size = format!("{w}x{h}");
        let o = clothtool(&[
            "render",
            path_str(&rec),
            "--out",
            path_str(&sub),
            "--size",
            &size,
            "--every",
            "5",
            "--view",
            view,
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let mut names: Vec<String> = std::fs::read_dir(&sub)
            .expect("dir")
            .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(
            names,
            ["frame_00000.png", "frame_00005.png", "frame_00010.png"]
        );
        for n in &names {
            let bytes = std::fs::read(sub.join(n)).expect("read");
            assert_eq!(png_size(&bytes), (w, h), "{n}");
        }
    }
    // The top view's centre pixel is cloth (the front colour is blue).
    let img = tiny_skia::Pixmap::load_png(out.join("top/frame_00000.png")).expect("decodes");
    let p = img.pixel(120, 120).expect("inside");
    assert!(p.blue() > p.red() + 40, "{p:?}");
}

#[test]
fn a_png_out_is_one_contact_sheet_of_evenly_spread_frames() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let sheet = dir.path().join("sheet.png");
    let o = clothtool(&[
        "render",
        path_str(&rec),
        "--out",
        path_str(&sheet),
        "--size",
        "200x120",
        "--view",
        "top",
        "--sheet-frames",
        "5",
        "--sheet-columns",
        "3",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("5 frames on a contact sheet of 13"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    let bytes = std::fs::read(&sheet).expect("sheet written");
    // 5 tiles, 3 per row: 2 rows.
    assert_eq!(png_size(&bytes), (600, 240));
    let img = tiny_skia::Pixmap::load_png(&sheet).expect("decodes");
    // Each of the 5 tiles shows cloth at its centre (top view); the sixth slot is blank.
    for k in 0..6u32 {
        let (x, y) = ((k % 3) * 200 + 100, (k / 3) * 120 + 60);
        let p = img.pixel(x, y).expect("inside");
        if k < 5 {
            assert!(p.blue() > p.red() + 40, "tile {k}: {p:?}");
        } else {
            assert_eq!(
                (p.red(), p.green(), p.blue()),
                (255, 255, 255),
                "empty slot"
            );
        }
    }
    // The first and the last frame are on it: frames 0 and 12 differ (the fold moved),
    // so the first and fifth tiles differ; rendering again gives the same bytes.
    let tile = |k: u32| {
        let (x0, y0) = ((k % 3) * 200, (k / 3) * 120);
        (0..120)
            .flat_map(|y| (0..200).map(move |x| (x0 + x, y0 + y)))
            .map(|(x, y)| img.pixel(x, y).expect("inside").blue())
            .collect::<Vec<u8>>()
    };
    assert_ne!(tile(0), tile(4));
    let again = dir.path().join("again.png");
    let o = clothtool(&[
        "render",
        path_str(&rec),
        "--out",
        path_str(&again),
        "--size",
        "200x120",
        "--view",
        "top",
        "--sheet-frames",
        "5",
        "--sheet-columns",
        "3",
    ]);
    assert!(o.status.success());
    assert_eq!(bytes, std::fs::read(&again).expect("read"));
}

#[test]
fn bad_sizes_and_inputs_are_clear_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(dir.path());
    let gif = dir.path().join("x.gif");
    let o = clothtool(&[
        "render",
        path_str(&rec),
        "--out",
        path_str(&gif),
        "--size",
        "640",
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("WIDTHxHEIGHT"));
    let o = clothtool(&[
        "render",
        path_str(&rec),
        "--out",
        path_str(&gif),
        "--size",
        "8x8",
    ]);
    // Checked when the command line is parsed (a usage error), before any work.
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("8x8") && err.contains("16..=4096"), "{err}");
    assert!(!gif.exists());
    let missing = dir.path().join("missing.xml");
    let o = clothtool(&["render", path_str(&missing), "--out", path_str(&gif)]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("missing.xml"));
}
