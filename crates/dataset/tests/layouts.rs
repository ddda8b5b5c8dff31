//! Issue 15: positional files read through layout profiles. Several synthetic layouts
//! (different element names, attribute spellings, child orders) are generated from one
//! ground truth; each is read with its own written profile and the grasp intervals,
//! triggers and poses must match the ground truth, which the generator knows
//! independently of the reader.

use std::sync::Arc;

use dataset::{DatasetError, Holder, Layout, ReadOptions, Segmenter, XmlReader};

const FRAMES: usize = 40;
const N: usize = 16; // a 4 x 4 cloth

/// Ground truth of one frame.
struct Truth {
    t_s: f64,
    trigger: [f32; 2],
    hand: [[f32; 3]; 2],
    rotation: [f32; 4],
    grasped: [bool; 8],
    gp: [[f32; 3]; 8],
}

fn truth(f: usize) -> Truth {
    // Grasp point 0 is held by the left hand in frames 10..20, point 2 by the right
    // hand in 25..31; the trigger rises one frame before each grasp.
    let held0 = (10..20).contains(&f);
    let held2 = (25..31).contains(&f);
    let mut grasped = [false; 8];
    grasped[0] = held0;
    grasped[2] = held2;
    let gp: [[f32; 3]; 8] = std::array::from_fn(|g| [g as f32 * 0.1, 0.02 * f as f32, 0.0]);
    let mut hand = [[-0.5, 0.0, 0.3], [0.5, 0.0, 0.3]];
    if held0 {
        hand[0] = gp[0];
    }
    if held2 {
        hand[1] = gp[2];
    }
    Truth {
        t_s: f as f64 * 0.1 + 0.05,
        trigger: [
            if (9..20).contains(&f) { 0.75 } else { 0.125 },
            if (24..31).contains(&f) { 0.5 } else { 0.0 },
        ],
        hand,
        rotation: [0.0, 0.6, 0.0, 0.8],
        grasped,
        gp,
    }
}

/// How one synthetic layout spells things.
struct Spelling {
    /// Names of: frame list, frame, time, left, right, left trigger, right trigger,
    /// grasped list, grasped item, grasp-point list, grasp-point item, position,
    /// rotation, mesh, vertex.
    names: [&'static str; 15],
    /// Coordinate attribute names.
    xyz: [&'static str; 3],
    /// Spellings of held / not held.
    yes_no: [&'static str; 2],
    /// Order of the frame's children: indices into [time, left, right, ltrig, rtrig,
    /// grasped, gps, cloth]; the cloth must stay at child 11, so filler elements pad.
    order: [usize; 8],
}

const A: Spelling = Spelling {
    names: [
        "Frames",
        "Frame",
        "Time",
        "LeftController",
        "RightController",
        "LeftTrigger",
        "RightTrigger",
        "GraspedPoints",
        "Grasped",
        "GraspPoints",
        "GraspPoint",
        "Position",
        "Rotation",
        "Mesh",
        "Vertex",
    ],
    xyz: ["x", "y", "z"],
    yes_no: ["True", "False"],
    order: [0, 1, 2, 3, 4, 5, 6, 7],
};

const B: Spelling = Spelling {
    names: [
        "toma",
        "instante",
        "tiempo",
        "manoIzq",
        "manoDer",
        "gatilloIzq",
        "gatilloDer",
        "agarrados",
        "agarre",
        "puntos",
        "punto",
        "pos",
        "rot",
        "malla",
        "v",
    ],
    xyz: ["X", "Y", "Z"],
    yes_no: ["1", "0"],
    order: [6, 5, 2, 1, 4, 3, 0, 7],
};

const C: Spelling = Spelling {
    names: [
        "seq", "f", "stamp", "hl", "hr", "tl", "tr", "held", "h", "gpl", "g", "p", "q", "cloth",
        "pt",
    ],
    xyz: ["px", "py", "pz"],
    yes_no: ["yes", "no"],
    order: [3, 0, 6, 2, 5, 1, 4, 7],
};

fn xyz_attrs(s: &Spelling, p: [f32; 3]) -> String {
    // Attribute order varies with the spelling too: z first for B.
    if s.xyz[0] == "X" {
        format!(
            r#"{}="{}" {}="{}" {}="{}""#,
            s.xyz[2], p[2], s.xyz[0], p[0], s.xyz[1], p[1]
        )
    } else {
        format!(
            r#"{}="{}" {}="{}" {}="{}""#,
            s.xyz[0], p[0], s.xyz[1], p[1], s.xyz[2], p[2]
        )
    }
}

fn document(s: &Spelling) -> String {
    let n = &s.names;
    let mut out = format!(
        "<?xml version=\"1.0\"?>\n<Root>\n<Info/>\n<Extra/>\n<{}>\n",
        n[0]
    );
    for f in 0..FRAMES {
        let t = truth(f);
        let pose = |name: &str, p: [f32; 3]| {
            format!(
                r#"<{name}><{pos} {xyz}/><{rot} x="{}" y="{}" z="{}" w="{}"/><Sibling a="1"/></{name}>"#,
                t.rotation[0],
                t.rotation[1],
                t.rotation[2],
                t.rotation[3],
                pos = n[11],
                rot = n[12],
                xyz = xyz_attrs(s, p),
            )
        };
        let grasped: String = t
            .grasped
            .iter()
            .enumerate()
            .map(|(g, &b)| {
                format!(
                    r#"<{} id="{g}" value="{}"/>"#,
                    n[8],
                    s.yes_no[usize::from(!b)]
                )
            })
            .collect();
        let gps: String = t.gp.iter().map(|&p| pose(n[10], p)).collect();
        let mut cloth = format!("<{}><Obj><Verts>", n[13]);
        for i in 0..N {
            let p = [(i % 4) as f32 * 0.1, (i / 4) as f32 * 0.1, 0.001 * f as f32];
            cloth.push_str(&format!(
                r#"<{} id="{i}"><C {}/><N a="0"/></{}>"#,
                n[14],
                xyz_attrs(s, p),
                n[14]
            ));
        }
        cloth.push_str(&format!("</Verts></Obj></{}>", n[13]));
        let parts = [
            format!("<{}>{}</{}>", n[2], t.t_s, n[2]),
            pose(n[3], t.hand[0]),
            pose(n[4], t.hand[1]),
            format!(r#"<{} value="{}"/>"#, n[5], t.trigger[0]),
            format!(r#"<{} value="{}"/>"#, n[6], t.trigger[1]),
            format!("<{}>{grasped}</{}>", n[7], n[7]),
            format!("<{}>{gps}</{}>", n[9], n[9]),
            cloth,
        ];
        out.push_str(&format!("<{}>\n", n[1]));
        for &k in &s.order[..7] {
            out.push_str(&parts[k]);
            out.push('\n');
        }
        // Fillers keep the cloth at child 11.
        for _ in 7..11 {
            out.push_str("<Unknown k=\"v\"/>\n");
        }
        out.push_str(&parts[7]);
        out.push_str(&format!("\n</{}>\n", n[1]));
    }
    out.push_str(&format!("</{}>\n</Root>\n", n[0]));
    out
}

fn profile(s: &Spelling) -> String {
    let n = &s.names;
    let x = |v: [&str; 3]| format!("[\"{}\", \"{}\", \"{}\"]", v[0], v[1], v[2]);
    format!(
        r#"format = "clothtool-layout"
version = 1
name = "synthetic-{frame}"

[document]
frames = 2
up = "z"

[vertices]
child = [11, 0, 0]
item = 0
attrs = {xyz}

[time]
child = "{time}"
unit = "s"

[controllers.left]
position = {{ child = ["{left}", "{pos}"], attrs = {xyz} }}
rotation = {{ child = ["{left}", "{rot}"], attrs = ["x", "y", "z", "w"] }}
trigger = {{ child = "{ltrig}", attr = "value" }}

[controllers.right]
position = {{ child = ["{right}", "{pos}"], attrs = {xyz} }}
rotation = {{ child = ["{right}", "{rot}"], attrs = ["x", "y", "z", "w"] }}
trigger = {{ child = "{rtrig}", attr = "value" }}

[grasped]
child = "{glist}"
item = "{gitem}"
attr = "value"
true = ["{yes}"]
false = ["{no}"]

[grasp_points]
child = "{plist}"
item = "{pitem}"
position = {{ child = "{pos}", attrs = {xyz} }}
rotation = {{ child = "{rot}", attrs = ["x", "y", "z", "w"] }}
"#,
        frame = n[1],
        xyz = x(s.xyz),
        time = n[2],
        left = n[3],
        right = n[4],
        ltrig = n[5],
        rtrig = n[6],
        glist = n[7],
        gitem = n[8],
        plist = n[9],
        pitem = n[10],
        pos = n[11],
        rot = n[12],
        yes = s.yes_no[0],
        no = s.yes_no[1],
    )
}

fn read_with(text: &str, layout: Layout) -> Result<Vec<dataset::Frame>, DatasetError> {
    let opts = ReadOptions {
        layout: Some(Arc::new(layout)),
        ..ReadOptions::default()
    };
    XmlReader::new(text.as_bytes(), "synthetic.xml".into(), opts)?.collect()
}

/// Grasp intervals of the ground truth, as (first frame, last frame, point).
fn truth_intervals() -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    let mut start = None;
    for f in 0..=FRAMES {
        let held = f < FRAMES && truth(f).grasped.iter().any(|&b| b);
        match (held, start) {
            (true, None) => start = Some(f as u32),
            (false, Some(s)) => {
                out.push((s, f as u32 - 1));
                start = None;
            }
            _ => {}
        }
    }
    out
}

#[test]
fn written_profiles_read_every_field_of_several_layouts() {
    for s in [&A, &B, &C] {
        let text = document(s);
        let layout = Layout::from_toml(&profile(s), "synthetic.toml").expect("valid profile");
        let frames = read_with(&text, layout).unwrap_or_else(|e| panic!("{}: {e}", s.names[1]));
        assert_eq!(frames.len(), FRAMES);
        let mut seg = Segmenter::new();
        for (f, fr) in frames.iter().enumerate() {
            let t = truth(f);
            assert_eq!(
                fr.t_ns,
                (t.t_s * 1e9).round() as u64,
                "{} frame {f}",
                s.names[1]
            );
            assert_eq!(fr.positions.len(), N);
            assert_eq!(fr.positions[5], [0.1, 0.1, 0.001 * f as f32]);
            for side in 0..2 {
                assert_eq!(fr.controllers[side].trigger, t.trigger[side], "frame {f}");
                assert_eq!(fr.controllers[side].position, t.hand[side], "frame {f}");
                assert_eq!(fr.controllers[side].orientation, t.rotation);
            }
            for g in 0..8 {
                assert_eq!(fr.grasp_points[g].position, t.gp[g]);
                let want = match (t.grasped[g], g) {
                    (false, _) => Holder::None,
                    (true, 0) => Holder::Left,
                    (true, _) => Holder::Right,
                };
                assert_eq!(
                    fr.grasp_points[g].holder, want,
                    "{} frame {f} point {g}",
                    s.names[1]
                );
            }
            seg.push(fr);
        }
        let got: Vec<(u32, u32)> = seg
            .grasp_intervals()
            .iter()
            .map(|i| (i.start_frame, i.end_frame))
            .collect();
        assert_eq!(got, truth_intervals(), "{}", s.names[1]);
    }
}

#[test]
fn a_wrong_profile_names_the_key_file_line_and_frame() {
    let text = document(&A);
    let good = profile(&A);
    let cases = [
        // A child index that does not exist.
        (
            good.replace("child = [11, 0, 0]", "child = [11, 0, 5]"),
            "vertices.child",
            "has no child 5",
        ),
        // A child name that does not exist.
        (
            good.replace("child = \"LeftTrigger\"", "child = \"LeftTriger\""),
            "controllers.left.trigger.child",
            "no child <LeftTriger>",
        ),
        // An attribute that is missing.
        (
            good.replace("attr = \"value\"\ntrue", "attr = \"state\"\ntrue"),
            "grasped.attr",
            "has no state attribute",
        ),
    ];
    for (p, key, what) in cases {
        let layout = Layout::from_toml(&p, "wrong.toml").expect("parses");
        let err = read_with(&text, layout).expect_err(key);
        let msg = err.to_string();
        assert!(msg.contains(&format!("key `{key}`")), "{msg}");
        assert!(msg.contains(what) && msg.contains("wrong.toml"), "{msg}");
        assert!(msg.starts_with("synthetic.xml:"), "{msg}");
        assert_eq!(err.frame(), Some(0), "{msg}");
    }
    // An attribute missing in one frame only: the error names that frame and line.
    let marker = r#"<GraspedPoints><Grasped id="0" value="False"/>"#;
    let nth = text.match_indices(marker).nth(7).expect("frame 7").0;
    let broken = format!(
        "{}{}{}",
        &text[..nth],
        marker.replace("value=", "valeur="),
        &text[nth + marker.len()..]
    );
    let layout = Layout::from_toml(&good, "good.toml").expect("parses");
    let err = read_with(&broken, layout).expect_err("missing attribute");
    assert_eq!(err.frame(), Some(7), "{err}");
    let line = broken[..nth].lines().count() as u32 + 1;
    let DatasetError::Xml { loc, .. } = &err else {
        panic!("{err:?}")
    };
    assert_eq!(loc.line, line, "{err}");
    assert!(err.to_string().contains("key `grasped.attr`"), "{err}");
}

#[test]
fn the_shipped_close_profile_reads_the_public_layout() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../layouts/close.toml");
    let layout = Layout::open(path).expect("shipped profile");
    let text = document(&A);
    let frames = read_with(&text, layout).expect("vertices only");
    assert_eq!(frames.len(), FRAMES);
    assert_eq!(frames[3].positions[5], [0.1, 0.1, 0.003]);
}

#[test]
fn guessed_profiles_read_the_same_fields_as_written_ones() {
    let dir = tempfile::tempdir().expect("tempdir");
    for s in [&A, &B] {
        let path = dir.path().join(format!("{}.xml", s.names[1]));
        let text = document(s);
        std::fs::write(&path, &text).expect("write");
        let g = dataset::layout::guess_layout(&path).expect("guess");
        for field in [
            "time:",
            "controllers.left:",
            "controllers.right:",
            "grasped:",
            "grasp_points:",
        ] {
            assert!(
                g.reasons.iter().any(|r| r.starts_with(field)),
                "{field} {:?}",
                g.reasons
            );
        }
        assert!(
            g.reasons
                .iter()
                .any(|r| r.contains("rises within 3 frames before 1 of 2 grasps")),
            "{:?}",
            g.reasons
        );
        let written = Layout::from_toml(&profile(s), "w.toml").expect("valid");
        let by_guess = read_with(&text, g.layout.clone()).expect("guessed profile reads");
        let by_profile = read_with(&text, written).expect("written profile reads");
        assert_eq!(by_guess, by_profile, "{}\n{}", s.names[1], g.toml);
        // The automatic mode (no profile) uses the same guesser on the first frame.
        let auto: Vec<_> =
            XmlReader::new(text.as_bytes(), "auto.xml".into(), ReadOptions::default())
                .expect("header")
                .collect::<Result<_, _>>()
                .expect("frames");
        let intervals = |frames: &[dataset::Frame]| {
            let mut seg = Segmenter::new();
            frames.iter().for_each(|f| seg.push(f));
            seg.grasp_intervals()
                .iter()
                .map(|i| (i.start_frame, i.end_frame))
                .collect::<Vec<_>>()
        };
        assert_eq!(intervals(&auto), truth_intervals(), "{}", s.names[1]);
        for (a, b) in auto.iter().zip(&by_profile) {
            assert_eq!(a.controllers, b.controllers);
            assert_eq!(a.grasp_points, b.grasp_points);
        }
    }
}

/// Header and frames of `text` read with `layout`, keeping unmapped children or not.
fn read_keeping(text: &str, layout: Layout, keep: bool) -> (dataset::Header, Vec<dataset::Frame>) {
    let opts = ReadOptions {
        layout: Some(Arc::new(layout)),
        keep_unmapped: keep,
        ..ReadOptions::default()
    };
    let mut r = XmlReader::new(text.as_bytes(), "synthetic.xml".into(), opts).expect("open");
    let frames: Vec<_> = r.by_ref().collect::<Result<_, _>>().expect("frames");
    (r.header().clone(), frames)
}

/// The frames written as clothtool XML and read back.
fn via_xml(header: &dataset::Header, frames: &[dataset::Frame]) -> Vec<dataset::Frame> {
    let mut w = dataset::XmlWriter::new(Vec::new(), header).expect("xml writer");
    for f in frames {
        w.write_frame(f).expect("write xml frame");
    }
    let bytes = w.finish_into_inner().expect("finish").1;
    XmlReader::new(&bytes[..], "copy.xml".into(), ReadOptions::default())
        .expect("read xml copy")
        .collect::<Result<_, _>>()
        .expect("xml copy frames")
}

/// The frames written as MCAP and read back through the indexed reader.
fn via_mcap(header: &dataset::Header, frames: &[dataset::Frame]) -> Vec<dataset::Frame> {
    let mut w = dataset::McapWriter::in_memory(header).expect("mcap writer");
    for f in frames {
        w.write_frame(f).expect("write mcap frame");
    }
    let bytes = w.finish_into_inner().expect("finish").1.into_inner();
    let r =
        dataset::McapIndexedReader::from_bytes(bytes, "copy.mcap".into(), ReadOptions::default())
            .expect("read mcap copy");
    r.read_range(0..r.frame_count()).expect("mcap copy frames")
}

#[test]
fn unmapped_children_are_kept_as_opaque_xml_through_both_formats() {
    for s in [&A, &B, &C] {
        let layout = Layout::from_toml(&profile(s), "p.toml").expect("profile");
        let (header, frames) = read_keeping(&document(s), layout.clone(), true);
        // The four fillers at children 7..=10 are mapped by no key of the profile.
        for f in &frames {
            let kept: Vec<(u32, &str)> =
                f.extra.iter().map(|x| (x.child, x.xml.as_str())).collect();
            assert_eq!(
                kept,
                (7..=10)
                    .map(|c| (c, r#"<Unknown k="v"/>"#))
                    .collect::<Vec<_>>(),
                "frame {}",
                f.index
            );
        }
        // Off (the default), nothing is serialised and the model fields are the same.
        let (_, plain) = read_keeping(&document(s), layout, false);
        assert!(plain.iter().all(|f| f.extra.is_empty()));
        for (a, b) in plain.iter().zip(&frames) {
            assert_eq!(
                (a.t_ns, &a.positions, &a.controllers),
                (b.t_ns, &b.positions, &b.controllers)
            );
        }
        // Both formats keep them, and a second conversion changes nothing.
        let xml = via_xml(&header, &frames);
        assert_eq!(xml, frames);
        let mcap = via_mcap(&header, &xml);
        assert_eq!(mcap, frames);
        assert_eq!(via_xml(&header, &mcap), frames);
    }
}

#[test]
fn the_close_profile_keeps_every_child_but_the_vertices() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../layouts/close.toml");
    let layout = Layout::open(path).expect("shipped profile");
    let text = document(&A);
    let (header, frames) = read_keeping(&text, layout, true);
    let f = &frames[12];
    let children: Vec<u32> = f.extra.iter().map(|x| x.child).collect();
    assert_eq!(children, (0..=10).collect::<Vec<_>>());
    // What the profile does not map is there verbatim: the time, the controller poses
    // with their unknown siblings, the grasped flags of this frame.
    let t = truth(12);
    assert_eq!(f.extra[0].xml, format!("<{0}>{1}</{0}>", A.names[2], t.t_s));
    let holder_child = A.order.iter().position(|&k| k == 5).expect("grasped part");
    let flags = &f.extra[holder_child].xml;
    for (g, &b) in t.grasped.iter().enumerate() {
        let want = format!(
            r#"<{} id="{g}" value="{}"/>"#,
            A.names[8],
            A.yes_no[usize::from(!b)]
        );
        assert!(flags.contains(&want), "{flags} lacks {want}");
    }
    assert!(f.extra.iter().any(|x| x.xml.contains("<Sibling a=\"1\"/>")));
    assert_eq!(via_mcap(&header, &via_xml(&header, &frames)), frames);
}

#[test]
fn writers_refuse_opaque_children_that_are_not_one_element_in_order() {
    let layout = Layout::from_toml(&profile(&A), "p.toml").expect("profile");
    let (header, frames) = read_keeping(&document(&A), layout, true);
    let cases = [
        (vec![(3, "<a>")], "opaque child 3: "),
        (vec![(3, "<a/><b/>")], "2 elements where one is expected"),
        (vec![(3, "text")], "opaque child 3"),
        (vec![(3, "<!DOCTYPE a><a/>")], "DTD"),
        (vec![(3, "<a>&custom;</a>")], "entity"),
        (
            vec![(5, "<a/>"), (4, "<b/>")],
            "opaque child 4 follows child 5",
        ),
    ];
    for (extra, want) in cases {
        let mut f = frames[0].clone();
        f.extra = extra
            .into_iter()
            .map(|(child, xml)| dataset::Opaque {
                child,
                xml: xml.into(),
            })
            .collect();
        let mut x = dataset::XmlWriter::new(Vec::new(), &header).expect("xml writer");
        let e = x
            .write_frame(&f)
            .expect_err("xml writer accepted it")
            .to_string();
        assert!(e.contains(want), "xml: {e} (wanted {want})");
        let mut m = dataset::McapWriter::in_memory(&header).expect("mcap writer");
        let e = m
            .write_frame(&f)
            .expect_err("mcap writer accepted it")
            .to_string();
        assert!(e.contains(want), "mcap: {e} (wanted {want})");
    }
    let mut big = frames[0].clone();
    big.extra = vec![dataset::Opaque {
        child: 0,
        xml: format!("<a>{}</a>", "x".repeat(dataset::MAX_EXTRA_BYTES)),
    }];
    let mut x = dataset::XmlWriter::new(Vec::new(), &header).expect("xml writer");
    let e = x.write_frame(&big).expect_err("too big").to_string();
    assert!(e.contains("exceed the limit"), "{e}");
}
