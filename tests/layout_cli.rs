//! Issue 15 through the binary: `layout guess`, `--layout` on `info` and `convert`.

use std::process::Command;

fn clothtool(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_clothtool"))
        .args(args)
        .output()
        .expect("run clothtool")
}

/// A positional file with names the reader never saw: point 0 is held in frames 10..20.
fn positional_file(frames: usize) -> String {
    let pose = |name: &str, p: [f32; 3]| {
        format!(
            r#"<{name}><Position x="{}" y="{}" z="{}"/><Rotation x="0" y="0" z="0" w="1"/></{name}>"#,
            p[0], p[1], p[2]
        )
    };
    let mut s = String::from("<?xml version=\"1.0\"?>\n<Root>\n<Info/>\n<Extra/>\n<Frames>\n");
    for f in 0..frames {
        let held = (10..20).contains(&f);
        let gps: String = (0..8)
            .map(|g| pose("GraspPoint", [g as f32 * 0.1, 0.0, 0.0]))
            .collect();
        let grasped: String = (0..8)
            .map(|g| {
                format!(
                    r#"<Grasped id="{g}" value="{}"/>"#,
                    if held && g == 0 { "True" } else { "False" }
                )
            })
            .collect();
        let verts: String = (0..400)
            .map(|i| {
                format!(
                    r#"<V><C x="{}" y="{}" z="0"/></V>"#,
                    (i % 20) as f32 * 0.025,
                    (i / 20) as f32 * 0.025
                )
            })
            .collect();
        s.push_str(&format!(
            "<Frame><Time>{}</Time>{}{}<LeftTrigger value=\"{}\"/><RightTrigger value=\"0\"/>\
             <GraspedPoints>{grasped}</GraspedPoints><GraspPoints>{gps}</GraspPoints><U/><U/><U/><U/>\
             <Mesh><Obj><Verts>{verts}</Verts></Obj></Mesh></Frame>\n",
            f as f64 * 0.1,
            pose("LeftController", [0.0, 0.0, 0.3]),
            pose("RightController", [0.5, 0.0, 0.3]),
            if (9..20).contains(&f) { 0.9 } else { 0.0 },
        ));
    }
    s.push_str("</Frames>\n</Root>\n");
    s
}

#[test]
fn guess_then_info_and_convert_with_the_profile() {
    let dir = tempfile::tempdir().expect("tempdir");
    let xml = dir.path().join("demo.xml");
    std::fs::write(&xml, positional_file(30)).expect("write");
    let xml_s = xml.to_str().expect("utf-8");

    let out = clothtool(&["layout", "guess", xml_s]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let profile = String::from_utf8(out.stdout).expect("utf-8");
    assert!(
        profile.contains("[grasped]") && profile.contains("#   grasped:"),
        "{profile}"
    );
    let toml = dir.path().join("demo.toml");
    std::fs::write(&toml, &profile).expect("write profile");
    let toml_s = toml.to_str().expect("utf-8");

    let out = clothtool(&["info", "--layout", toml_s, xml_s]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("1 grasped, 2 released"), "{text}");
    assert!(text.contains("frames    10..19"), "{text}");
    assert!(
        text.contains("reads vertices, time, controllers.left"),
        "{text}"
    );

    // Converting keeps the mapped fields: the MCAP copy has the same intervals.
    let mcap = dir.path().join("demo.mcap");
    let out = clothtool(&[
        "convert",
        "--layout",
        toml_s,
        xml_s,
        mcap.to_str().expect("utf-8"),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = clothtool(&["info", mcap.to_str().expect("utf-8")]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("1 grasped, 2 released"), "{text}");

    // A wrong profile names the key, the file, the line and the frame.
    std::fs::write(
        &toml,
        profile.replace("attr = \"value\"\ntrue", "attr = \"state\"\ntrue"),
    )
    .expect("write profile");
    let out = clothtool(&["info", "--layout", toml_s, xml_s]);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!out.status.success());
    assert!(
        text.contains("key `grasped.attr`") && text.contains("demo.xml:"),
        "{text}"
    );
    assert!(text.contains("frame 0"), "{text}");
}

#[test]
fn convert_keeps_the_children_a_profile_does_not_map() {
    let dir = tempfile::tempdir().expect("tempdir");
    let src = dir.path().join("public.xml");
    std::fs::write(&src, positional_file(12)).expect("write");
    let close = concat!(env!("CARGO_MANIFEST_DIR"), "/layouts/close.toml");
    let s = |p: &std::path::Path| p.to_str().expect("utf-8").to_owned();
    // The shipped profile maps only the vertices: children 0..=10 go along verbatim.
    let xml = dir.path().join("copy.xml");
    let out = clothtool(&["convert", "--layout", close, &s(&src), &s(&xml)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let copy = std::fs::read_to_string(&xml).expect("read copy");
    assert_eq!(
        copy.matches("<extra child=").count(),
        12 * 11,
        "{}",
        &copy[..2000]
    );
    assert!(copy.contains(r#"<extra child="0"><Time>0.1</Time></extra>"#));
    assert!(copy.contains(r#"<extra child="3"><LeftTrigger value="0"/></extra>"#));
    assert!(copy.contains(r#"<Grasped id="0" value="True"/>"#));
    // Through MCAP and back, the same opaque children.
    let mcap = dir.path().join("copy.mcap");
    let back = dir.path().join("back.xml");
    for (a, b) in [(&xml, &mcap), (&mcap, &back)] {
        let out = clothtool(&["convert", &s(a), &s(b)]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let back = std::fs::read_to_string(&back).expect("read back");
    let extras = |t: &str| -> Vec<String> {
        t.lines()
            .filter(|l| l.contains("<extra "))
            .map(str::to_owned)
            .collect()
    };
    assert_eq!(extras(&back), extras(&copy));
    // extract-dgli reads the same vertices either way (the opaque data is not needed).
    let out = clothtool(&["validate", &s(&mcap)]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
}
