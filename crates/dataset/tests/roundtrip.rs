//! Write -> read is bit-exact for every field of the recording model.

use dataset::{
    ClothInfo, Controller, Frame, GraspPointState, Header, Holder, ReadOptions, TaskInfo,
    XmlReader, XmlWriter,
};
use proptest::prelude::*;

fn any_f32() -> impl Strategy<Value = f32> {
    // Every finite f32 bit pattern: subnormals, -0.0, extremes.
    any::<u32>()
        .prop_map(f32::from_bits)
        .prop_filter("finite", |v| v.is_finite())
}

fn xyz() -> impl Strategy<Value = [f32; 3]> {
    [any_f32(), any_f32(), any_f32()]
}

fn quat() -> impl Strategy<Value = [f32; 4]> {
    [any_f32(), any_f32(), any_f32(), any_f32()]
}

fn holder() -> impl Strategy<Value = Holder> {
    prop_oneof![Just(Holder::None), Just(Holder::Left), Just(Holder::Right)]
}

fn controller() -> impl Strategy<Value = Controller> {
    (
        xyz(),
        quat(),
        0.0f32..=1.0,
        any::<[bool; 3]>(),
        [any_f32(), any_f32()],
    )
        .prop_map(
            |(position, orientation, trigger, b, trackpad_axis)| Controller {
                position,
                orientation,
                trigger,
                grip: b[0],
                trackpad: b[1],
                trackpad_axis,
                tracked: b[2],
            },
        )
}

fn grasp_point() -> impl Strategy<Value = GraspPointState> {
    (xyz(), quat(), holder()).prop_map(|(position, orientation, holder)| GraspPointState {
        position,
        orientation,
        holder,
    })
}

fn header() -> impl Strategy<Value = Header> {
    (
        2u32..6,
        2u32..6,
        "[ -~]{0,12}",
        proptest::collection::vec("[A-Za-z0-9_<>&\"' ]{1,8}", 0..4),
        proptest::option::of(any::<u64>()),
        0.5f64..120.0,
    )
        .prop_map(|(rows, cols, seq, path, seed, rate)| {
            let mut h = Header::for_grid(ClothInfo::grid("cl&th <x>", rows, cols, 0.5, 0.7));
            h.sample_rate_hz = rate;
            h.task = TaskInfo {
                sequence: seq,
                path: path.clone(),
                repetition: 3,
                seed,
                tags: path.into_iter().map(|p| (p.clone(), p + "\"'")).collect(),
            };
            h
        })
}

fn recording() -> impl Strategy<Value = (Header, Vec<Frame>)> {
    header().prop_flat_map(|h| {
        let n = h.cloth.particle_count as usize;
        let frame = (
            proptest::collection::vec(xyz(), n),
            [controller(), controller()],
            proptest::array::uniform8(grasp_point()),
            1u64..1_000_000_000,
        );
        (Just(h), proptest::collection::vec(frame, 0..5)).prop_map(|(h, raw)| {
            let mut t = 0u64;
            let frames = raw
                .into_iter()
                .enumerate()
                .map(|(i, (positions, controllers, grasp_points, dt))| {
                    t += dt;
                    Frame {
                        index: i as u32,
                        t_ns: t,
                        positions,
                        controllers,
                        grasp_points,
                        extra: Vec::new(),
                    }
                })
                .collect();
            (h, frames)
        })
    })
}

fn bits(f: &Frame) -> Vec<u32> {
    let mut out: Vec<u32> = f.positions.iter().flatten().map(|v| v.to_bits()).collect();
    for c in &f.controllers {
        out.extend(
            c.position
                .iter()
                .chain(&c.orientation)
                .chain(&c.trackpad_axis)
                .map(|v| v.to_bits()),
        );
        out.push(c.trigger.to_bits());
    }
    for g in &f.grasp_points {
        out.extend(g.position.iter().chain(&g.orientation).map(|v| v.to_bits()));
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn write_then_read_is_bit_exact((header, frames) in recording()) {
        let mut w = XmlWriter::new(Vec::new(), &header).expect("valid header");
        for f in &frames {
            w.write_frame(f).expect("valid frame");
        }
        let (summary, bytes) = w.finish_into_inner().expect("finish");
        prop_assert_eq!(summary.frames, frames.len() as u64);
        prop_assert_eq!(summary.bytes, bytes.len() as u64);
        let r = XmlReader::new(&bytes[..], "mem".into(), ReadOptions::default()).expect("header");
        prop_assert_eq!(r.header(), &header);
        let back: Vec<Frame> = r.collect::<Result<_, _>>().expect("frames");
        prop_assert_eq!(back.len(), frames.len());
        for (a, b) in frames.iter().zip(&back) {
            prop_assert_eq!(bits(a), bits(b));
            prop_assert_eq!((a.index, a.t_ns), (b.index, b.t_ns));
            prop_assert_eq!(a.grasp_points.map(|g| g.holder), b.grasp_points.map(|g| g.holder));
            prop_assert_eq!(a.controllers.map(|c| (c.grip, c.trackpad, c.tracked)),
                            b.controllers.map(|c| (c.grip, c.trackpad, c.tracked)));
        }
    }
}

#[test]
fn writer_rejects_bad_frames_without_writing_them() {
    let h = Header::for_grid(ClothInfo::grid("c", 2, 2, 1.0, 1.0));
    let mut w = XmlWriter::new(Vec::new(), &h).expect("header");
    let ok = Frame::new(0, 0, vec![[0.0; 3]; 4]);
    w.write_frame(&ok).expect("first frame");
    let mut nan = Frame::new(1, 10, vec![[0.0; 3]; 4]);
    nan.positions[2][1] = f32::NAN;
    let e = w.write_frame(&nan).expect_err("nan");
    assert!(
        e.to_string()
            .contains("particle 2 has a non-finite position"),
        "{e}"
    );
    let e = w
        .write_frame(&Frame::new(1, 0, vec![[0.0; 3]; 4]))
        .expect_err("time");
    assert!(e.to_string().contains("time does not increase"), "{e}");
    let e = w
        .write_frame(&Frame::new(1, 10, vec![[0.0; 3]; 3]))
        .expect_err("count");
    assert!(e.to_string().contains("3 particles, header says 4"), "{e}");
    let e = w
        .write_frame(&Frame::new(5, 10, vec![[0.0; 3]; 4]))
        .expect_err("index");
    assert!(e.to_string().contains("out of sequence"), "{e}");
    w.write_frame(&Frame::new(1, 10, vec![[0.0; 3]; 4]))
        .expect("the writer is still usable");
    let (s, bytes) = w.finish_into_inner().expect("finish");
    assert_eq!(s.frames, 2);
    let r = XmlReader::new(&bytes[..], "mem".into(), ReadOptions::default()).expect("header");
    assert_eq!(r.filter(Result::is_ok).count(), 2);
}

#[test]
fn atomic_file_appears_only_after_finish() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("rec.xml");
    let h = Header::napkin();
    let mut w = XmlWriter::create(&path, &h).expect("create");
    w.write_frame(&Frame::new(0, 0, vec![[0.0; 3]; 400]))
        .expect("frame");
    assert!(!path.exists(), "nothing at the target before finish");
    drop(w);
    assert!(!path.exists(), "an abandoned writer leaves nothing behind");
    assert_eq!(
        std::fs::read_dir(dir.path()).expect("ls").count(),
        0,
        "no temp file left"
    );
    let mut w = XmlWriter::create(&path, &h).expect("create");
    w.write_frame(&Frame::new(0, 0, vec![[0.0; 3]; 400]))
        .expect("frame");
    let s = w.finish().expect("finish");
    assert_eq!(std::fs::metadata(&path).expect("exists").len(), s.bytes);
}

/// Issue 11 item 11: the reader rejects a zero quaternion, so the writers (XML and
/// MCAP share this check) must not write one either.
#[test]
fn writers_refuse_a_zero_quaternion() {
    let header = Header::napkin();
    let rest: Vec<[f32; 3]> = (0..header.cloth.particle_count)
        .map(|p| header.cloth.grid_rest_position(p))
        .collect();
    let mut frame = Frame::new(0, 0, rest);
    frame.grasp_points[3].orientation = [0.0, -0.0, 0.0, 0.0];
    let mut w = XmlWriter::new(Vec::new(), &header).expect("valid header");
    let err = w.write_frame(&frame).expect_err("zero quaternion");
    assert!(
        err.to_string()
            .contains("grasp point 3 has a zero quaternion"),
        "{err}"
    );
}
