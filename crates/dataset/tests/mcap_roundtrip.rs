//! MCAP write/read: XML -> MCAP -> XML is lossless, the streaming and indexed readers
//! agree, range reads decode only what they need, and `open`/`write` pick MCAP by
//! extension.

use std::io::Cursor;

use dataset::{
    ClothInfo, Frame, GraspPointState, Header, Holder, LEFT, McapIndexedReader, McapReader,
    McapWriter, RIGHT, ReadOptions, Recording, TaskInfo, UpAxis, XmlReader, XmlWriter,
};

/// A 600-frame napkin recording in which every coordinate moves (a travelling wave,
/// a drift and a lift), both controllers and grasps change, so no field is constant.
fn napkin_600() -> Recording {
    let mut header = Header::napkin();
    header.task = TaskInfo {
        sequence: "2PM_2PCM".into(),
        path: vec!["FL".into(), "FO_H".into()],
        repetition: 3,
        seed: Some(42),
        tags: vec![("operator".into(), "a \"quoted\" name".into())],
    };
    let n = header.cloth.particle_count;
    let frames = (0..600u32)
        .map(|i| {
            let t = f64::from(i) * 0.1;
            let positions = (0..n)
                .map(|p| {
                    let r = header.cloth.grid_rest_position(p);
                    let (x, y) = (f64::from(r[0]), f64::from(r[1]));
                    let z = 0.02 * ((x * 12.0 + t).sin() * (y * 9.0 - t).cos());
                    [
                        (x + 0.003 * (t + y).sin()) as f32,
                        (y - 0.002 * (t * 0.7 + x).cos()) as f32,
                        (0.0015 + z.abs() + 0.001 * t.sin()) as f32,
                    ]
                })
                .collect();
            let mut f = Frame::new(i, dataset::seconds_to_ns(t) + 7, positions);
            for (side, c) in f.controllers.iter_mut().enumerate() {
                let s = side as f64;
                c.position = [(0.3 * (t + s).sin()) as f32, -0.2, 0.31 + s as f32 * 0.01];
                c.orientation = [0.0, (0.1 * t).sin() as f32, 0.0, (0.1 * t).cos() as f32];
                c.trigger = ((t + s).sin() * 0.5 + 0.5) as f32;
                c.grip = (i / 50 + side as u32).is_multiple_of(2);
                c.trackpad = i % 7 == 0;
                c.trackpad_axis = [(t.cos() * 0.5) as f32, -0.25];
                c.tracked = i % 97 != 0;
            }
            f.update_grasp_positions(&header.grasp_points);
            if (200..400).contains(&i) {
                f.grasp_points[0].holder = Holder::Right;
                f.grasp_points[2].holder = Holder::Left;
                f.grasp_points[2].orientation = [0.5, 0.5, 0.5, 0.5];
            }
            f
        })
        .collect();
    Recording { header, frames }
}

fn to_mcap(rec: &Recording) -> Vec<u8> {
    let mut w = McapWriter::in_memory(&rec.header).expect("writer");
    for f in &rec.frames {
        w.write_frame(f).expect("frame");
    }
    let (summary, out) = w.finish_into_inner().expect("finish");
    assert_eq!(summary.frames, rec.frames.len() as u64);
    let bytes = out.into_inner();
    assert_eq!(summary.bytes, bytes.len() as u64);
    bytes
}

fn to_xml(rec: &Recording) -> Vec<u8> {
    let mut w = XmlWriter::new(Vec::new(), &rec.header).expect("xml writer");
    for f in &rec.frames {
        w.write_frame(f).expect("frame");
    }
    w.finish_into_inner().expect("finish").1
}

fn stream(bytes: &[u8]) -> (Header, Vec<Frame>) {
    let r = McapReader::new(
        Cursor::new(bytes),
        "<memory>".into(),
        ReadOptions::default(),
    )
    .expect("reader");
    let header = r.header().clone();
    let frames = r.collect::<Result<Vec<_>, _>>().expect("frames");
    (header, frames)
}

fn assert_bit_identical(a: &[Frame], b: &[Frame]) {
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(x, y, "frame {}", x.index);
        let bits =
            |f: &Frame| -> Vec<u32> { f.positions.iter().flatten().map(|v| v.to_bits()).collect() };
        assert_eq!(bits(x), bits(y), "frame {} position bits", x.index);
    }
}

#[test]
fn xml_to_mcap_to_xml_is_lossless() {
    let rec = napkin_600();
    let xml = to_xml(&rec);
    let from_xml = XmlReader::new(&xml[..], "<xml>".into(), ReadOptions::default()).expect("xml");
    let header = from_xml.header().clone();
    let frames: Vec<Frame> = from_xml.collect::<Result<_, _>>().expect("xml frames");
    let mcap = to_mcap(&Recording {
        header: header.clone(),
        frames: frames.clone(),
    });
    let (h2, f2) = stream(&mcap);
    assert_eq!(h2, rec.header);
    assert_bit_identical(&f2, &rec.frames);
    let xml2 = to_xml(&Recording {
        header: h2,
        frames: f2,
    });
    assert_eq!(xml2, xml, "XML -> MCAP -> XML gives the same bytes");
    eprintln!(
        "600-frame napkin: XML {} bytes, MCAP {} bytes ({:.1}x smaller)",
        xml.len(),
        mcap.len(),
        xml.len() as f64 / mcap.len() as f64
    );
}

#[test]
fn indexed_reader_matches_the_streaming_reader() {
    let rec = napkin_600();
    let bytes = to_mcap(&rec);
    let (_, streamed) = stream(&bytes);
    let r = McapIndexedReader::from_bytes(bytes, "<memory>".into(), ReadOptions::default())
        .expect("indexed");
    assert_eq!(r.frame_count(), 600);
    assert_eq!(r.header(), &rec.header);
    for range in [
        0..600,
        0..1,
        63..65,
        64..128,
        130..131,
        599..600,
        100..100,
        250..479,
    ] {
        let got = r.read_range(range.clone()).expect("range");
        assert_bit_identical(&got, &streamed[range.start as usize..range.end as usize]);
    }
    let err = r.read_range(590..601).expect_err("past the end");
    assert!(err.to_string().contains("out of range"), "{err}");
    let all: Vec<Frame> = r.collect::<Result<_, _>>().expect("iterate");
    assert_bit_identical(&all, &streamed);
}

#[test]
fn open_and_write_choose_mcap_by_extension() {
    let dir = tempfile::tempdir().expect("tempdir");
    let mut rec = napkin_600();
    rec.frames.truncate(130);
    let path = dir.path().join("rec.mcap");
    let summary = dataset::write(&path, &rec).expect("write");
    assert_eq!(summary.frames, 130);
    assert_eq!(std::fs::metadata(&path).expect("stat").len(), summary.bytes);
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .expect("ls")
        .map(|e| e.expect("entry").file_name())
        .collect();
    assert_eq!(
        names.len(),
        1,
        "no temporary file is left behind: {names:?}"
    );
    let back = dataset::read(&path, &ReadOptions::default()).expect("read");
    assert_eq!(back, rec);
    let via_stream = McapReader::open(&path, ReadOptions::default()).expect("stream");
    assert_eq!(via_stream.count(), 130);
}

#[test]
fn y_up_headers_and_non_grid_cloths_round_trip() {
    let mut cloth = ClothInfo::grid("strip", 3, 4, 0.3, 0.2);
    cloth.rows = 0;
    cloth.cols = 0;
    let mut header = Header::for_grid(cloth);
    header.up_axis = UpAxis::Y;
    header.sample_rate_hz = 90.0;
    let frames: Vec<Frame> = (0..70u32)
        .map(|i| {
            let mut f = Frame::new(
                i,
                u64::from(i) * 11_111_111 + 1,
                vec![[i as f32, -0.0, 1e-30]; 12],
            );
            f.controllers[LEFT].trigger = 1.0;
            f.controllers[RIGHT].grip = true;
            f.grasp_points[7] = GraspPointState {
                position: [1.0, 2.0, 3.0],
                orientation: [0.0, 0.0, 1.0, 0.0],
                holder: Holder::None,
            };
            f
        })
        .collect();
    let rec = Recording { header, frames };
    let bytes = to_mcap(&rec);
    let (h, f) = stream(&bytes);
    assert_eq!(h, rec.header);
    assert!(h.grasp_points.is_empty());
    assert_bit_identical(&f, &rec.frames);
    let r = McapIndexedReader::from_bytes(bytes, "<m>".into(), ReadOptions::default())
        .expect("indexed");
    assert_bit_identical(&r.read_range(60..70).expect("range"), &rec.frames[60..70]);
}

#[test]
fn writes_are_deterministic_and_validated() {
    let mut rec = napkin_600();
    rec.frames.truncate(100);
    assert_eq!(to_mcap(&rec), to_mcap(&rec), "same input, same bytes");
    let mut w = McapWriter::in_memory(&rec.header).expect("writer");
    w.write_frame(&rec.frames[0]).expect("frame 0");
    let err = w.write_frame(&rec.frames[2]).expect_err("skipped frame");
    assert!(err.to_string().contains("out of sequence"), "{err}");
    let mut nan = rec.frames[1].clone();
    nan.positions[5][1] = f32::NAN;
    assert!(w.write_frame(&nan).is_err());
    w.write_frame(&rec.frames[1]).expect("frame 1 still fits");
    w.write_json("/dgli", rec.frames[1].t_ns, br#"{"values":[0.5,0.25]}"#)
        .expect("extra json");
    assert!(w.write_json("/clothtool/frame", 0, b"{}").is_err());
    assert!(w.write_json("/labels", 0, b"[1]").is_err());
    let (_, out) = w.finish_into_inner().expect("finish");
    let (_, frames) = stream(&out.into_inner());
    assert_eq!(frames.len(), 2);
}
