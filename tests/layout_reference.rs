//! Issue 15, done-when: on positional files whose element names, attribute spellings
//! and child orders the reader has never seen, `clothtool info` finds the grasp
//! intervals that a reference computes from the grasped flags, with a guessed and with
//! a written profile; the triggers and poses that `convert` writes are the file's. The
//! reference reads the generated files with the tiny parser below, not with clothtool.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn clothtool(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("run clothtool")
}

fn ok(args: &[&str]) -> String {
    let out = clothtool(args);
    assert!(
        out.status.success(),
        "clothtool {args:?}: {}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8")
}

// ---------------------------------------------------------------------------------
// An independent reference parser: enough XML for the files generated here (elements,
// attributes in double quotes, text, comments and the declaration skipped).

#[derive(Debug, Default)]
struct El {
    name: String,
    attrs: Vec<(String, String)>,
    text: String,
    kids: Vec<El>,
    line: usize,
}

impl El {
    fn attr(&self, k: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(a, _)| a == k)
            .map(|(_, v)| v.as_str())
    }
    fn named(&self, n: &str) -> &El {
        self.kids
            .iter()
            .find(|c| c.name == n)
            .unwrap_or_else(|| panic!("reference: <{}> has no <{n}>", self.name))
    }
    fn f32(&self, k: &str) -> f32 {
        self.attr(k)
            .unwrap_or_else(|| panic!("reference: <{}> has no {k}", self.name))
            .parse()
            .expect("reference: number")
    }
}

fn parse(text: &str) -> El {
    let b = text.as_bytes();
    let mut stack = vec![El::default()];
    let mut i = 0;
    let mut line = 1;
    while i < b.len() {
        if b[i] == b'<' {
            if text[i..].starts_with("<?") {
                let e = text[i..].find("?>").expect("decl end");
                i += e + 2;
                continue;
            }
            if text[i..].starts_with("<!--") {
                let e = text[i..].find("-->").expect("comment end");
                line += text[i..i + e].matches('\n').count();
                i += e + 3;
                continue;
            }
            let end = i + text[i..].find('>').expect("tag end");
            let tag = &text[i + 1..end];
            line += tag.matches('\n').count();
            if let Some(_name) = tag.strip_prefix('/') {
                let el = stack.pop().expect("open element");
                stack.last_mut().expect("parent").kids.push(el);
            } else {
                let empty = tag.ends_with('/');
                let tag = tag.trim_end_matches('/');
                let mut parts = tag.splitn(2, char::is_whitespace);
                let name = parts.next().expect("name").to_owned();
                let mut attrs = Vec::new();
                let mut rest = parts.next().unwrap_or("").trim();
                while !rest.is_empty() {
                    let eq = rest.find('=').expect("attr =");
                    let key = rest[..eq].trim().to_owned();
                    let after = &rest[eq + 1..];
                    let q0 = after.find('"').expect("open quote");
                    let q1 = q0 + 1 + after[q0 + 1..].find('"').expect("close quote");
                    attrs.push((key, after[q0 + 1..q1].to_owned()));
                    rest = after[q1 + 1..].trim();
                }
                let el = El {
                    name,
                    attrs,
                    line,
                    ..El::default()
                };
                if empty {
                    stack.last_mut().expect("parent").kids.push(el);
                } else {
                    stack.push(el);
                }
            }
            i = end + 1;
        } else {
            let next = text[i..].find('<').map_or(b.len(), |e| i + e);
            line += text[i..next].matches('\n').count();
            stack
                .last_mut()
                .expect("open")
                .text
                .push_str(&text[i..next]);
            i = next;
        }
    }
    let mut top = stack.pop().expect("document");
    top.kids.pop().expect("root element")
}

// ---------------------------------------------------------------------------------
// Generated layouts.

/// One positional layout: names, spellings and the order of frame children 0..=10
/// (the cloth stays at child 11, as in the public layout).
struct Variant {
    frame: &'static str,
    time: (&'static str, Option<&'static str>),
    ctrl: [&'static str; 2],
    pos: &'static str,
    rot: &'static str,
    pos_attrs: [&'static str; 3],
    rot_attrs: [&'static str; 4],
    trig: [&'static str; 2],
    trig_attr: Option<&'static str>,
    flags: (&'static str, &'static str),
    /// Attribute of the flag, or `None` for the item's text.
    flag_attr: Option<&'static str>,
    spell: (&'static str, &'static str),
    gps: (&'static str, &'static str),
    mesh: [&'static str; 3],
    vert: (&'static str, &'static str),
    coords: [&'static str; 3],
    /// Frame children 0..=10 by role: T time, L/R controllers, l/r triggers, F flags,
    /// G grasp points, U unknown.
    order: &'static str,
    /// Whether `layout guess` is expected to recognise everything.
    guessable: bool,
}

const VARIANTS: [Variant; 4] = [
    Variant {
        frame: "Frame",
        time: ("Time", None),
        ctrl: ["LeftController", "RightController"],
        pos: "Position",
        rot: "Rotation",
        pos_attrs: ["x", "y", "z"],
        rot_attrs: ["x", "y", "z", "w"],
        trig: ["LeftTrigger", "RightTrigger"],
        trig_attr: Some("value"),
        flags: ("GraspedPoints", "Grasped"),
        flag_attr: Some("value"),
        spell: ("True", "False"),
        gps: ("GraspPoints", "GraspPoint"),
        mesh: ["Mesh", "Obj", "Verts"],
        vert: ("V", "C"),
        coords: ["x", "y", "z"],
        order: "TLRlrFGUUUU",
        guessable: true,
    },
    Variant {
        frame: "Muestra",
        time: ("Sello", Some("t")),
        ctrl: ["ManoIzq", "ManoDer"],
        pos: "Pos",
        rot: "Quat",
        pos_attrs: ["X", "Y", "Z"],
        rot_attrs: ["X", "Y", "Z", "W"],
        trig: ["GatilloIzq", "GatilloDer"],
        trig_attr: Some("v"),
        flags: ("Agarres", "A"),
        flag_attr: Some("estado"),
        spell: ("1", "0"),
        gps: ("Puntos", "P"),
        mesh: ["Malla", "Sub", "Lista"],
        vert: ("Vert", "Coord"),
        coords: ["X", "Y", "Z"],
        order: "UGRFUlTrLUU",
        guessable: true,
    },
    Variant {
        frame: "f",
        time: ("clock", Some("sec")),
        ctrl: ["left_hand", "right_hand"],
        pos: "p",
        rot: "q",
        pos_attrs: ["px", "py", "pz"],
        rot_attrs: ["qx", "qy", "qz", "qw"],
        trig: ["left_pull", "right_pull"],
        trig_attr: None,
        flags: ("held", "h"),
        flag_attr: None,
        spell: ("yes", "no"),
        gps: ("points", "pt"),
        mesh: ["cloth", "m", "vs"],
        vert: ("v", "c"),
        coords: ["a", "b", "c"],
        order: "rFUGLlUTRUU",
        guessable: false,
    },
    Variant {
        frame: "Step",
        time: ("Timestamp", Some("value")),
        ctrl: ["LeftHand", "RightHand"],
        pos: "Translation",
        rot: "Orientation",
        pos_attrs: ["x", "y", "z"],
        rot_attrs: ["x", "y", "z", "w"],
        trig: ["LeftGrip", "RightGrip"],
        trig_attr: Some("amount"),
        flags: ("Holds", "Hold"),
        flag_attr: Some("on"),
        spell: ("true", "false"),
        gps: ("Handles", "Handle"),
        mesh: ["Garment", "Body", "Points"],
        vert: ("Pt", "Xyz"),
        coords: ["x", "y", "z"],
        order: "GUFUTUrRlUL",
        guessable: true,
    },
];

/// Which grasp points are held in frame `f` of variant `k`: two manipulations.
fn held(k: usize, f: usize) -> [bool; 8] {
    let mut h = [false; 8];
    let a = 4 + k;
    if (a..a + 9).contains(&f) {
        h[k % 8] = true;
    }
    if (20..27).contains(&f) {
        h[(k + 3) % 8] = true;
        h[(k + 5) % 8] = true;
    }
    h
}

const FRAMES: usize = 34;
const SIDE: usize = 6;

fn ctrl_pos(side: usize, f: usize) -> [f32; 3] {
    let x = if side == 0 { -0.4 } else { 0.6 };
    [x + f as f32 * 0.001, 0.25 + f as f32 * 0.003, 0.1]
}

fn ctrl_rot(side: usize, f: usize) -> [f32; 4] {
    let a = 0.01 * f as f32 + side as f32 * 0.2;
    [0.0, a.sin(), 0.0, a.cos()]
}

fn trigger(side: usize, k: usize, f: usize) -> f32 {
    // Rises in the two frames before each grasp, then stays high while held.
    let h = held(k, f).iter().any(|&x| x) || held(k, f + 1).iter().any(|&x| x);
    let base = if h { 0.875 } else { 0.0625 };
    if side == 0 { base } else { base * 0.5 }
}

/// Grasp point `g`: left points on the left side of the cloth, right on the right.
fn gp_pos(g: usize) -> [f32; 3] {
    [
        if g.is_multiple_of(2) { -0.3 } else { 0.5 },
        0.0,
        g as f32 * 0.01,
    ]
}

fn generate(v: &Variant, k: usize, missing_trigger_attr_in: Option<usize>) -> String {
    let vec3 = |name: &str, n: [&str; 3], p: [f32; 3]| {
        format!(
            r#"<{name} {}="{}" {}="{}" {}="{}"/>"#,
            n[0], p[0], n[1], p[1], n[2], p[2]
        )
    };
    // Rotation attributes in another order than the position's: w first.
    let vec4 = |name: &str, n: [&str; 4], q: [f32; 4]| {
        format!(
            r#"<{name} {}="{}" {}="{}" {}="{}" {}="{}"/>"#,
            n[3], q[3], n[0], q[0], n[2], q[2], n[1], q[1]
        )
    };
    let pose = |outer: &str, p: [f32; 3], q: [f32; 4]| {
        format!(
            "<{outer}>{}{}</{outer}>",
            vec3(v.pos, v.pos_attrs, p),
            vec4(v.rot, v.rot_attrs, q)
        )
    };
    let mut s = String::from("<?xml version=\"1.0\"?>\n<Session>\n<Meta a=\"1\"/>\n<!-- c -->\n");
    s.push_str("<Setup><Thing/></Setup>\n<Recording>\n");
    for f in 0..FRAMES {
        let h = held(k, f);
        s.push_str(&format!("<{}>\n", v.frame));
        let mut unknown = 0;
        for role in v.order.chars() {
            let child = match role {
                'T' => match v.time.1 {
                    Some(a) => format!(r#"<{} {a}="{}"/>"#, v.time.0, f as f64 * 0.05),
                    None => format!("<{0}>{1}</{0}>", v.time.0, f as f64 * 0.05),
                },
                'L' | 'R' => {
                    let side = usize::from(role == 'R');
                    pose(v.ctrl[side], ctrl_pos(side, f), ctrl_rot(side, f))
                }
                'l' | 'r' => {
                    let side = usize::from(role == 'r');
                    let t = trigger(side, k, f);
                    match v.trig_attr {
                        _ if side == 0 && missing_trigger_attr_in == Some(f) => {
                            format!(r#"<{} other="{t}"/>"#, v.trig[side])
                        }
                        Some(a) => format!(r#"<{} {a}="{t}"/>"#, v.trig[side]),
                        None => format!("<{0}>{t}</{0}>", v.trig[side]),
                    }
                }
                'F' => {
                    let items: String = (0..8)
                        .map(|g| {
                            let word = if h[g] { v.spell.0 } else { v.spell.1 };
                            match v.flag_attr {
                                Some(a) => format!(r#"<{} id="{g}" {a}="{word}"/>"#, v.flags.1),
                                None => format!("<{0}>{word}</{0}>", v.flags.1),
                            }
                        })
                        .collect();
                    format!("<{0}>{items}</{0}>", v.flags.0)
                }
                'G' => {
                    let items: String = (0..8)
                        .map(|g| pose(v.gps.1, gp_pos(g), [0.0, 0.0, 0.0, 1.0]))
                        .collect();
                    format!("<{0}>{items}</{0}>", v.gps.0)
                }
                _ => {
                    unknown += 1;
                    format!(r#"<Unknown{unknown} data="u{}"/>"#, f * unknown)
                }
            };
            s.push_str(&child);
            s.push('\n');
        }
        // The cloth, with siblings of the vertex list and of each vertex's coordinates.
        let [m0, m1, m2] = v.mesh;
        s.push_str(&format!("<{m0}><{m1}><{m2}>"));
        for i in 0..SIDE * SIDE {
            let (r, c) = ((i / SIDE) as f32, (i % SIDE) as f32);
            let p = [c * 0.1, 0.001 * f as f32, r * 0.1];
            s.push_str(&format!(
                "<{}>{}<N n=\"0 1 0\"/></{}>",
                v.vert.0,
                vec3(v.vert.1, v.coords, p),
                v.vert.0
            ));
        }
        s.push_str(&format!(
            "</{m2}><Normals count=\"0\"/></{m1}><Material/></{m0}>\n</{}>\n",
            v.frame
        ));
    }
    s.push_str("</Recording>\n</Session>\n");
    s
}

/// A profile for `v` written by hand from the variant's names (not guessed).
fn written_profile(v: &Variant) -> String {
    let q = |a: &[&str]| {
        let items: Vec<String> = a.iter().map(|s| format!("\"{s}\"")).collect();
        format!("[{}]", items.join(", "))
    };
    let attr = |a: Option<&str>| a.map(|a| format!(", attr = \"{a}\"")).unwrap_or_default();
    let mut s = format!(
        "format = \"clothtool-layout\"\nversion = 1\nname = \"test\"\n\n\
         [document]\nframes = 2\nup = \"y\"\n\n\
         [vertices]\nchild = [11, 0, 0]\nitem = 0\nattrs = {}\n\n\
         [time]\nchild = \"{}\"\n{}unit = \"s\"\n\n",
        q(&v.coords),
        v.time.0,
        v.time
            .1
            .map(|a| format!("attr = \"{a}\"\n"))
            .unwrap_or_default()
    );
    for (side, name) in ["left", "right"].iter().enumerate() {
        s.push_str(&format!(
            "[controllers.{name}]\n\
             position = {{ child = [\"{c}\", \"{p}\"], attrs = {pa} }}\n\
             rotation = {{ child = [\"{c}\", \"{r}\"], attrs = {ra} }}\n\
             trigger = {{ child = \"{t}\"{ta} }}\n\n",
            c = v.ctrl[side],
            p = v.pos,
            r = v.rot,
            pa = q(&v.pos_attrs),
            ra = q(&v.rot_attrs),
            t = v.trig[side],
            ta = attr(v.trig_attr)
        ));
    }
    s.push_str(&format!(
        "[grasped]\nchild = \"{}\"\nitem = \"{}\"\n{}true = [\"{}\"]\nfalse = [\"{}\"]\n\n",
        v.flags.0,
        v.flags.1,
        v.flag_attr
            .map(|a| format!("attr = \"{a}\"\n"))
            .unwrap_or_default(),
        v.spell.0,
        v.spell.1
    ));
    s.push_str(&format!(
        "[grasp_points]\nchild = \"{}\"\nitem = \"{}\"\n\
         position = {{ child = \"{}\", attrs = {} }}\n\
         rotation = {{ child = \"{}\", attrs = {} }}\n",
        v.gps.0,
        v.gps.1,
        v.pos,
        q(&v.pos_attrs),
        v.rot,
        q(&v.rot_attrs)
    ));
    s
}

// ---------------------------------------------------------------------------------
// The reference and the comparison.

/// Grasp intervals from the file's flags: maximal runs of frames with a held point,
/// with `name:holder` of every point held during the run (the nearer controller).
fn reference_intervals(v: &Variant, doc: &El) -> Vec<(u64, u64, Vec<String>)> {
    let frames = &doc.kids[2].kids;
    let mut out: Vec<(u64, u64, BTreeMap<usize, String>)> = Vec::new();
    let mut prev = false;
    for (f, fr) in frames.iter().enumerate() {
        let flags = fr.named(v.flags.0);
        let ctrl: Vec<[f32; 3]> = v
            .ctrl
            .iter()
            .map(|c| {
                let p = fr.named(c).named(v.pos);
                [
                    p.f32(v.pos_attrs[0]),
                    p.f32(v.pos_attrs[1]),
                    p.f32(v.pos_attrs[2]),
                ]
            })
            .collect();
        let gps = &fr.named(v.gps.0).kids;
        let mut any = false;
        for (g, item) in flags.kids.iter().enumerate() {
            let word = match v.flag_attr {
                Some(a) => item.attr(a).expect("flag").to_owned(),
                None => item.text.clone(),
            };
            if word != v.spell.0 {
                continue;
            }
            any = true;
            let p = gps[g].named(v.pos);
            let gp = [
                p.f32(v.pos_attrs[0]),
                p.f32(v.pos_attrs[1]),
                p.f32(v.pos_attrs[2]),
            ];
            let d = |c: [f32; 3]| (0..3).map(|k| (c[k] - gp[k]).powi(2)).sum::<f32>();
            let who = if d(ctrl[1]) < d(ctrl[0]) {
                "right"
            } else {
                "left"
            };
            if !prev {
                out.push((f as u64, f as u64, BTreeMap::new()));
                prev = true;
            }
            let last = out.last_mut().expect("open run");
            last.2
                .entry(g)
                .or_insert_with(|| format!("{}:{who}", dataset::GRASP_POINT_NAMES[g]));
        }
        if any {
            out.last_mut().expect("open run").1 = f as u64;
        }
        prev = any;
    }
    out.into_iter()
        .map(|(a, b, m)| (a, b, m.into_values().collect()))
        .collect()
}

fn info_intervals(json: &str) -> Vec<(u64, u64, Vec<String>)> {
    let v: serde_json::Value = serde_json::from_str(json).expect("info json");
    v[0]["grasp_intervals"]
        .as_array()
        .expect("grasp_intervals")
        .iter()
        .map(|g| {
            (
                g["start_frame"].as_u64().expect("start"),
                g["end_frame"].as_u64().expect("end"),
                g["points"]
                    .as_array()
                    .expect("points")
                    .iter()
                    .map(|p| p.as_str().expect("name").to_owned())
                    .collect(),
            )
        })
        .collect()
}

/// The controllers and grasp points that `convert` wrote equal the generated file's.
fn check_converted(v: &Variant, k: usize, src: &El, converted: &Path) {
    let text = std::fs::read_to_string(converted).expect("converted");
    let out = parse(&text);
    let frames = &out.named("frames").kids;
    assert_eq!(frames.len(), FRAMES);
    for (f, (fr, orig)) in frames.iter().zip(&src.kids[2].kids).enumerate() {
        let ctrls: Vec<&El> = fr.kids.iter().filter(|c| c.name == "controller").collect();
        for (side, c) in ctrls.iter().enumerate() {
            let o = orig.named(v.ctrl[side]);
            let (p, r) = (o.named(v.pos), o.named(v.rot));
            let want = [
                p.f32(v.pos_attrs[0]),
                p.f32(v.pos_attrs[1]),
                p.f32(v.pos_attrs[2]),
                r.f32(v.rot_attrs[0]),
                r.f32(v.rot_attrs[1]),
                r.f32(v.rot_attrs[2]),
                r.f32(v.rot_attrs[3]),
            ];
            let got = ["x", "y", "z", "qx", "qy", "qz", "qw"].map(|a| c.f32(a));
            assert_eq!(
                got.to_vec(),
                want.to_vec(),
                "variant {k} frame {f} side {side}"
            );
            let t = orig.named(v.trig[side]);
            let want_t: f32 = match v.trig_attr {
                Some(a) => t.f32(a),
                None => t.text.parse().expect("trigger text"),
            };
            assert_eq!(c.f32("trigger"), want_t, "variant {k} frame {f} trigger");
        }
        let gps: Vec<&El> = fr.kids.iter().filter(|c| c.name == "grasp_point").collect();
        assert_eq!(gps.len(), 8);
        for (g, gp) in gps.iter().enumerate() {
            let o = orig.named(v.gps.0).kids[g].named(v.pos);
            let want = v.pos_attrs.map(|a| o.f32(a));
            assert_eq!(
                ["x", "y", "z"].map(|a| gp.f32(a)),
                want,
                "variant {k} gp {g}"
            );
        }
    }
}

#[test]
fn info_finds_the_reference_grasp_intervals_with_guessed_and_written_profiles() {
    let dir = tempfile::tempdir().expect("tempdir");
    for (k, v) in VARIANTS.iter().enumerate() {
        let text = generate(v, k, None);
        let doc = parse(&text);
        let want = reference_intervals(v, &doc);
        assert_eq!(want.len(), 2, "variant {k}: the generator makes two grasps");
        let xml = dir.path().join(format!("v{k}.xml"));
        std::fs::write(&xml, &text).expect("write");
        let xml_s = xml.to_str().expect("utf-8");

        let written = dir.path().join(format!("v{k}.toml"));
        std::fs::write(&written, written_profile(v)).expect("write profile");
        let mut profiles = vec![("written", written.clone())];
        if v.guessable {
            let guessed = dir.path().join(format!("v{k}.guessed.toml"));
            std::fs::write(&guessed, ok(&["layout", "guess", xml_s])).expect("write");
            profiles.push(("guessed", guessed));
        }
        for (what, profile) in &profiles {
            let p = profile.to_str().expect("utf-8");
            let got = info_intervals(&ok(&["info", "--json", "--layout", p, xml_s]));
            assert_eq!(got, want, "variant {k}, {what} profile");
            let out = dir.path().join(format!("v{k}.{what}.out.xml"));
            ok(&[
                "convert",
                "--layout",
                p,
                xml_s,
                out.to_str().expect("utf-8"),
            ]);
            check_converted(v, k, &doc, &out);
        }
        if v.guessable {
            // The automatic mode uses the same guesser.
            let got = info_intervals(&ok(&["info", "--json", xml_s]));
            assert_eq!(got, want, "variant {k}, automatic mode");
        }
    }
}

/// The error's `file:line:col` prefix and frame, from `info`'s text output.
fn error_text(args: &[&str]) -> String {
    let out = clothtool(args);
    assert!(!out.status.success(), "{args:?} should fail");
    format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

#[test]
fn a_wrong_profile_names_the_key_file_line_and_frame() {
    let dir = tempfile::tempdir().expect("tempdir");
    let v = &VARIANTS[0];

    // An attribute missing in one frame only.
    let bad_frame = 17;
    let text = generate(v, 0, Some(bad_frame));
    let doc = parse(&text);
    let line = doc.kids[2].kids[bad_frame].named(v.trig[0]).line;
    let xml = dir.path().join("gap.xml");
    std::fs::write(&xml, &text).expect("write");
    let profile = dir.path().join("p.toml");
    std::fs::write(&profile, written_profile(v)).expect("write");
    let (xml_s, p) = (
        xml.to_str().expect("utf-8"),
        profile.to_str().expect("utf-8"),
    );
    let msg = error_text(&["validate", "--layout", p, xml_s]);
    assert!(
        msg.contains("key `controllers.left.trigger.attr`"),
        "key missing: {msg}"
    );
    assert!(
        msg.contains(&format!("gap.xml:{line}:")),
        "line missing: {msg}"
    );
    assert!(msg.contains(&format!("frame {bad_frame}")), "frame: {msg}");
    assert!(msg.contains("p.toml"), "profile file: {msg}");

    // A child index that does not exist (the frame has 12 children).
    let xml = dir.path().join("ok.xml");
    std::fs::write(&xml, generate(v, 0, None)).expect("write");
    let bad = written_profile(v).replace("child = [11, 0, 0]", "child = [11, 0, 3]");
    std::fs::write(&profile, bad).expect("write");
    let msg = error_text(&["info", "--layout", p, xml.to_str().expect("utf-8")]);
    assert!(msg.contains("key `vertices.child`"), "{msg}");
    assert!(msg.contains("has no child 3"), "{msg}");
    assert!(msg.contains("ok.xml:") && msg.contains("frame 0"), "{msg}");
}
