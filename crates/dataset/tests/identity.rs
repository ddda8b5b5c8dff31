//! Recording identity (issue 17): both writers store the same content hash for the same
//! recording, it survives XML <-> MCAP conversion, it is read back from the file's end
//! without reading the frames, and a file without one gets the same identity computed.

use dataset::{
    ClothInfo, Frame, Header, Holder, ReadOptions, Recording, TaskInfo, UpAxis, compute_identity,
    stored_identity,
};

/// Every field moves, y-up, tags that need escaping: what a lossy copy would change.
fn recording(frames: u32, phase: f32) -> Recording {
    let mut header = Header::for_grid(ClothInfo::grid("towel", 5, 4, 0.3, 0.4));
    header.up_axis = UpAxis::Y;
    header.task = TaskInfo {
        sequence: "1PC".into(),
        path: vec!["FL".into(), "FO_1C".into()],
        repetition: 2,
        seed: Some(7),
        tags: vec![("who".into(), "a <\"quoted\"> & name".into())],
    };
    let frames = (0..frames)
        .map(|i| {
            let t = i as f32 * 0.1 + phase;
            let positions = (0..20)
                .map(|p| {
                    let r = header.cloth.grid_rest_position(p);
                    [
                        r[0] + 0.01 * t.sin(),
                        (p as f32 * 0.37 + t).cos() * 1e-3,
                        r[1] - 1e-7,
                    ]
                })
                .collect();
            let mut f = Frame::new(i, u64::from(i) * 33_333_333 + 11, positions);
            f.controllers[1].trigger = (t * 0.3).sin().abs();
            f.controllers[0].position = [t, -0.0, 1.0 / 3.0];
            f.controllers[0].grip = i % 3 == 0;
            f.update_grasp_positions(&header.grasp_points);
            if i > 2 {
                f.grasp_points[1].holder = Holder::Right;
            }
            f
        })
        .collect();
    Recording { header, frames }
}

#[test]
fn xml_and_mcap_copies_store_the_same_identity_as_the_content() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (xml, mcap) = (dir.path().join("a.xml"), dir.path().join("a.mcap"));
    let rec = recording(130, 0.0);
    dataset::write(&xml, &rec).expect("write xml");
    dataset::write(&mcap, &rec).expect("write mcap");
    let opts = ReadOptions::default();
    let from_xml = stored_identity(&xml)
        .expect("read")
        .expect("xml has an identity");
    let from_mcap = stored_identity(&mcap)
        .expect("read")
        .expect("mcap has an identity");
    assert_eq!(from_xml, from_mcap);
    assert_eq!(from_xml.frames, 130);
    assert_eq!(compute_identity(&xml, &opts).expect("hash xml"), from_xml);
    assert_eq!(compute_identity(&mcap, &opts).expect("hash mcap"), from_xml);

    // A copy converted from the XML copy (what `convert` does) keeps it, and so does
    // its conversion back.
    let back = dir.path().join("b.mcap");
    dataset::write(&back, &dataset::read(&xml, &opts).expect("read xml")).expect("convert");
    assert_eq!(stored_identity(&back).expect("read"), Some(from_xml));
    let again = dir.path().join("b.xml");
    dataset::write(&again, &dataset::read(&back, &opts).expect("read")).expect("convert");
    assert_eq!(stored_identity(&again).expect("read"), Some(from_xml));

    // Another recording differs.
    let other = dir.path().join("c.mcap");
    dataset::write(&other, &recording(130, 0.5)).expect("write");
    assert_ne!(stored_identity(&other).expect("read"), Some(from_xml));
}

#[test]
fn files_without_a_stored_identity_get_it_computed() {
    let dir = tempfile::tempdir().expect("tempdir");
    let xml = dir.path().join("old.xml");
    let rec = recording(9, 0.0);
    dataset::write(&xml, &rec).expect("write");
    let stored = stored_identity(&xml).expect("read").expect("stored");
    // A file written before identities: the same bytes without the last line.
    let text = std::fs::read_to_string(&xml).expect("read");
    let old = text
        .trim_end()
        .rsplit_once('\n')
        .expect("two lines")
        .0
        .to_owned()
        + "\n";
    assert!(old.trim_end().ends_with("</recording>"), "{old}");
    std::fs::write(&xml, old).expect("write");
    assert_eq!(stored_identity(&xml).expect("read"), None);
    let computed = compute_identity(&xml, &ReadOptions::default()).expect("hash");
    assert_eq!(computed, stored);
    assert_eq!(
        dataset::read(&xml, &ReadOptions::default())
            .expect("read")
            .frames,
        rec.frames
    );
}

#[test]
fn the_identity_line_does_not_disturb_readers() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rec = recording(70, 0.2);
    for name in ["r.xml", "r.mcap"] {
        let path = dir.path().join(name);
        dataset::write(&path, &rec).expect("write");
        assert_eq!(
            dataset::read(&path, &ReadOptions::default()).expect("read"),
            rec
        );
    }
    // The streaming MCAP reader too (the indexed one is `dataset::read`'s choice).
    let bytes = std::fs::read(dir.path().join("r.mcap")).expect("read");
    let frames: Vec<Frame> =
        dataset::McapReader::new(&bytes[..], "<m>".into(), ReadOptions::default())
            .expect("open")
            .collect::<Result<_, _>>()
            .expect("frames");
    assert_eq!(frames, rec.frames);
}
