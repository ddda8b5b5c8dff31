//! Files with the public dataset's positional shape but other element names.

use dataset::{Holder, ReadMode, ReadOptions, UpAxis, XmlReader};

/// A made-up "legacy" file: names unlike ours, y-up, a plain grasped flag, time as text.
fn legacy(frames: usize, n: usize) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<Manipulation>\n<Info subject=\"3\"/>\n<Mesh/>\n<Frames>\n",
    );
    for f in 0..frames {
        s.push_str(&format!("<Frame>\n<Time>{}</Time>\n", f as f64 * 0.1));
        for side in ["Left", "Right"] {
            s.push_str(&format!(
                "<{side}Hand><Position x=\"0.1\" y=\"0.3\" z=\"-0.2\"/><Rotation x=\"0\" y=\"0\" z=\"0\" w=\"1\"/><Trigger>{}</Trigger></{side}Hand>\n",
                if f == 1 { 1.0 } else { 0.0 }
            ));
        }
        for g in 0..8 {
            s.push_str(&format!(
                "<GP{g} x=\"0.1\" y=\"0.0\" z=\"-0.2\" isGrasped=\"{}\"/>\n",
                if f == 1 && g == 0 { "True" } else { "False" }
            ));
        }
        s.push_str("<ClothState><Obj><Verts>\n");
        for i in 0..n {
            let (r, c) = (i / 20, i % 20);
            // y-up: the cloth lies in the x-z plane.
            s.push_str(&format!(
                "<Vert id=\"{i}\"><Pos z=\"{}\" x=\"{}\" y=\"{}\"/></Vert>\n",
                r as f32 * 0.025,
                c as f32 * 0.025,
                0.76
            ));
        }
        s.push_str("</Verts></Obj></ClothState>\n</Frame>\n");
    }
    s.push_str("</Frames>\n</Manipulation>\n");
    s
}

#[test]
fn reads_vertices_positionally_and_reports_what_it_assumed() {
    let text = legacy(3, 400);
    let r = XmlReader::new(text.as_bytes(), "legacy.xml".into(), ReadOptions::default())
        .expect("positional header");
    assert!(r.is_positional());
    assert_eq!(r.header().cloth.particle_count, 400);
    assert_eq!((r.header().cloth.rows, r.header().cloth.cols), (20, 20));
    assert_eq!(r.header().up_axis, UpAxis::Y, "least spread is along y");
    let notes: Vec<String> = r.notes().map(str::to_owned).collect();
    assert!(
        notes.iter().any(|n| n.contains("header derived")),
        "{notes:?}"
    );
    let mut r = r;
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().expect("frames");
    assert_eq!(frames.len(), 3);
    assert_eq!(
        frames[1].t_ns, 100_000_000,
        "time read from the text of child 0"
    );
    assert_eq!(frames[2].positions[21], [0.025, 0.76, 0.025]);
    assert_eq!(
        frames[1].controllers[1].trigger, 1.0,
        "trigger child recognised"
    );
    assert_eq!(frames[1].controllers[0].orientation, [0.0, 0.0, 0.0, 1.0]);
    assert_ne!(frames[1].grasp_points[0].holder, Holder::None);
    assert_eq!(frames[0].grasp_points[0].holder, Holder::None);
    let notes: Vec<String> = r.notes().map(str::to_owned).collect();
    assert!(
        notes.iter().any(|n| n.contains("nearer controller")),
        "a plain grasped flag is reported as an assumption: {notes:?}"
    );
}

#[test]
fn unrecognised_children_are_reported_not_guessed() {
    let text = legacy(2, 400)
        .replace("<Time>", "<Stamp>")
        .replace("</Time>", "</Stamp>")
        .replace("0.1</Stamp>", "later</Stamp>")
        .replace("0</Stamp>", "soon</Stamp>");
    let mut r = XmlReader::new(text.as_bytes(), "legacy.xml".into(), ReadOptions::default())
        .expect("header");
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().expect("frames");
    assert_eq!(frames[1].t_ns, 100_000_000, "falls back to index / 10 Hz");
    assert!(
        r.notes()
            .any(|n| n.contains("frame child 0 <Stamp>: no time recognised")),
        "{:?}",
        r.notes().collect::<Vec<_>>()
    );
}

#[test]
fn our_own_files_read_positionally_too() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/valid_3x3.xml");
    let strict: Vec<_> = XmlReader::open(path, ReadOptions::default())
        .expect("strict")
        .collect::<Result<_, _>>()
        .expect("frames");
    let opts = ReadOptions {
        mode: ReadMode::Positional,
        ..ReadOptions::default()
    };
    let r = XmlReader::open(path, opts).expect("positional");
    assert_eq!(
        r.header().cloth.name,
        "tiny",
        "our header is used when present"
    );
    let pos: Vec<_> = r.collect::<Result<_, _>>().expect("frames");
    assert_eq!(strict, pos);
}

#[test]
fn strict_mode_rejects_foreign_files() {
    let opts = ReadOptions {
        mode: ReadMode::Strict,
        ..ReadOptions::default()
    };
    let text = legacy(1, 4);
    let e = XmlReader::new(text.as_bytes(), "legacy.xml".into(), opts)
        .err()
        .expect("error");
    assert!(e.to_string().contains("not a clothtool recording"), "{e}");
}

#[test]
fn short_frames_name_the_missing_child() {
    let text = "<a><b/><c/><frames><frame><t>0</t></frame></frames></a>";
    let mut r = XmlReader::new(text.as_bytes(), "x.xml".into(), ReadOptions::default())
        .err()
        .map(|e| e.to_string());
    let msg = r.take().expect("error");
    assert!(msg.contains("needs the cloth at child 11"), "{msg}");
    assert!(msg.contains("x.xml:1:"), "{msg}");
}

/// Reads every frame (or the error in its place) with a `cap`-byte input buffer.
fn read_all(text: &str, cap: usize, opts: &ReadOptions) -> Vec<Result<dataset::Frame, String>> {
    let input = std::io::BufReader::with_capacity(cap, text.as_bytes());
    let r = XmlReader::new(input, "legacy.xml".into(), opts.clone()).expect("header");
    r.map(|f| f.map_err(|e| e.to_string())).collect()
}

#[test]
fn the_fast_path_reads_what_the_tree_path_reads_for_any_buffer_size() {
    // Frame 2 has a vertex value that is not a number, frame 4 a vertex without z.
    let text = legacy(6, 400);
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    let frame_starts: Vec<usize> = (0..lines.len())
        .filter(|&i| lines[i] == "<Frame>")
        .collect();
    lines[frame_starts[2] + 20] = lines[frame_starts[2] + 20].replacen("x=\"", "x=\"1.2.", 1);
    lines[frame_starts[4] + 30] = lines[frame_starts[4] + 30].replacen(" z=\"", " w=\"", 1);
    let text = lines.join("\n") + "\n";
    // A comment in every frame sends it through the tree path (same lines and columns
    // for everything after it).
    let tree = text.replace("<Frame>\n", "<Frame><!-- tree -->\n");
    let layout = dataset::Layout::from_toml(
        &std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../layouts/close.toml"
        ))
        .expect("close.toml"),
        "close.toml",
    )
    .expect("profile");
    for opts in [
        ReadOptions::default(),
        ReadOptions {
            layout: Some(std::sync::Arc::new(layout)),
            ..ReadOptions::default()
        },
    ] {
        let want = read_all(&tree, 1 << 16, &opts);
        assert_eq!(want.len(), 6);
        assert!(
            want[2].as_ref().is_err_and(|e| e.contains("1.2.")),
            "{:?}",
            want[2]
        );
        assert!(
            want[4].as_ref().is_err_and(|e| e.contains("no z")),
            "{:?}",
            want[4]
        );
        assert!(want[5].is_ok());
        for cap in [7, 64, 1000, 4096, 1 << 18] {
            assert_eq!(read_all(&text, cap, &opts), want, "buffer {cap}");
        }
    }
}

/// The line of the first line of `text` that contains `needle`, 1-based.
fn line_of(text: &str, needle: &str) -> usize {
    let at = text.find(needle).expect("needle in text");
    text[..at].matches('\n').count() + 1
}

#[test]
fn errors_beside_the_vertex_list_name_the_element_line_on_the_fast_path() {
    // The fast path counts no lines: a frame whose other children hold an error is read
    // again as a tree, which names the element's line. Frame 2 has a time out of range
    // before its vertices, frame 3 (read with a profile) an unreadable stamp after them.
    let text = legacy(5, 400);
    let mut parts: Vec<String> = text.split("<Frame>\n").map(str::to_owned).collect();
    for (f, part) in parts.iter_mut().enumerate().skip(1) {
        let stamp = if f == 4 {
            "x".to_owned()
        } else {
            f.to_string()
        };
        *part = part.replacen(
            "</ClothState>\n",
            &format!("</ClothState>\n<Stamp t=\"{stamp}\"/>\n"),
            1,
        );
    }
    parts[3] = parts[3].replacen("<Time>0.2</Time>", "<Time>1e30</Time>", 1);
    let text = parts.join("<Frame>\n");
    let tree = text.replace("<Frame>\n", "<Frame><!-- tree -->\n");
    let profile = "format = \"clothtool-layout\"\nversion = 1\nname = \"stamp\"\n\
                   [document]\nframes = 2\n[vertices]\nchild = [11, 0, 0]\nitem = 0\n\
                   attrs = [\"x\", \"y\", \"z\"]\n[time]\nchild = \"Stamp\"\nattr = \"t\"\n";
    let with_profile = ReadOptions {
        layout: Some(std::sync::Arc::new(
            dataset::Layout::from_toml(profile, "stamp.toml").expect("profile"),
        )),
        ..ReadOptions::default()
    };
    for (opts, frame, needle) in [
        (ReadOptions::default(), 2, "<Time>1e30"),
        (with_profile, 3, "<Stamp t=\"x\""),
    ] {
        let want = format!("legacy.xml:{}:1:", line_of(&text, needle));
        let tree_path = read_all(&tree, 1 << 16, &opts);
        for cap in [7, 64, 1000, 1 << 18] {
            let fast = read_all(&text, cap, &opts);
            assert_eq!(fast, tree_path, "buffer {cap}");
            let err = fast[frame].as_ref().expect_err("the bad frame");
            assert!(err.starts_with(&want), "{err} (want {want})");
        }
    }
}
