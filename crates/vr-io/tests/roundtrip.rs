//! Trace parse-write-parse in both formats (STYLE §10: property tests of the IO).

use proptest::prelude::*;
use vr_io::{HandSample, PinchMode, Trace, TraceFormat, TraceSample};

fn hand() -> impl Strategy<Value = HandSample> {
    (
        prop::array::uniform3(-2.0f32..2.0),
        prop::array::uniform4(-1.0f32..1.0),
        0.0f32..=1.0,
        any::<[bool; 4]>(),
    )
        .prop_filter_map(
            "non-zero rotation",
            |(position, mut orientation, trigger, b)| {
                if orientation.iter().map(|x| x * x).sum::<f32>() < 1e-6 {
                    orientation = [0.0, 0.0, 0.0, 1.0];
                }
                Some(HandSample {
                    position,
                    orientation,
                    trigger,
                    grip: b[0],
                    trackpad: b[1],
                    mode: if b[2] {
                        PinchMode::Line
                    } else {
                        PinchMode::Point
                    },
                    tracked: b[3],
                })
            },
        )
}

fn trace() -> impl Strategy<Value = Trace> {
    prop::collection::vec((1u64..5_000_000_000, hand(), hand()), 1..20).prop_map(|v| {
        let mut t = 0u64;
        let samples = v
            .into_iter()
            .map(|(dt, l, r)| {
                t += dt;
                TraceSample {
                    t_ns: t,
                    hands: [l, r],
                }
            })
            .collect();
        Trace::new(samples).expect("generated samples are valid")
    })
}

proptest! {
    #[test]
    fn parse_write_parse_is_identity(tr in trace()) {
        for format in [TraceFormat::JsonLines, TraceFormat::Csv] {
            let mut buf = Vec::new();
            format.write(&tr, &mut buf).expect("write");
            let back = format.read(&buf[..]).expect("parse");
            // Both formats keep an untracked hand's values, so the round trip is exact.
            prop_assert_eq!(&back, &tr, "{}", format.as_str());
        }
    }
}

#[test]
fn the_format_follows_the_extension() {
    use std::path::Path;
    assert_eq!(
        TraceFormat::from_path(Path::new("a/t.CSV")),
        TraceFormat::Csv
    );
    assert_eq!(
        TraceFormat::from_path(Path::new("t.jsonl")),
        TraceFormat::JsonLines
    );
    assert_eq!(
        TraceFormat::from_path(Path::new("t")),
        TraceFormat::JsonLines
    );
}
