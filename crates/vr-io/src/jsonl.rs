//! The JSON Lines trace format (`docs/format-trace.md`): one sample object per line.
//!
//! The line structure is a pair of serde-derived types with `deny_unknown_fields`, so an
//! unknown, duplicate or mistyped key is an error naming the line and the field path
//! (`left.trigger`); values are then checked by [`HandSample::validate`].

use std::fmt::Write as _;
use std::io::{BufRead, Write};

use serde::Deserialize;

use crate::error::{Result, TraceError};
use crate::pose;
use crate::trace::{HANDS, HandSample, PinchMode, Trace, TraceSample, time_ns};

/// One line of a JSON Lines trace.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonSample {
    /// Time, s.
    t: f64,
    left: Option<JsonHand>,
    right: Option<JsonHand>,
}

/// One controller of a line; missing keys take the documented defaults.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct JsonHand {
    pos: [f32; 3],
    #[serde(default = "identity")]
    rot: [f32; 4],
    #[serde(default)]
    trigger: f32,
    #[serde(default)]
    grip: bool,
    #[serde(default)]
    trackpad: bool,
    #[serde(default)]
    mode: PinchMode,
    #[serde(default = "yes")]
    tracked: bool,
}

fn identity() -> [f32; 4] {
    pose::IDENTITY
}
fn yes() -> bool {
    true
}

impl JsonHand {
    fn into_hand(self) -> HandSample {
        HandSample {
            position: self.pos,
            orientation: self.rot,
            trigger: self.trigger,
            grip: self.grip,
            trackpad: self.trackpad,
            mode: self.mode,
            tracked: self.tracked,
        }
    }
}

/// The error of one line: serde's message prefixed with the field path, or the column
/// for broken JSON (serde_json's " at line L column C" suffix dropped: a trace line is one
/// JSON document, so only the column is useful).
fn line_error(e: &serde_path_to_error::Error<serde_json::Error>) -> String {
    let inner = e.inner();
    let full = inner.to_string();
    let suffix = format!(" at line {} column {}", inner.line(), inner.column());
    let msg = full.strip_suffix(&suffix).unwrap_or(&full);
    if inner.is_syntax() || inner.is_eof() {
        let at = format!("invalid JSON at column {}: {msg}", inner.column());
        // A number too large for f32 is a syntax error inside a known field.
        return match e.path().to_string() {
            p if p == "." || inner.is_eof() => at,
            p => format!("{p}: {at}"),
        };
    }
    // serde_path_to_error's path already ends with an unknown key (`left.spin`).
    let path = e.path().to_string();
    let msg = match msg.strip_prefix("unknown field `") {
        Some(rest) => match rest.split_once('`') {
            Some((_, expected)) => format!(
                "unknown field, {}",
                expected.trim_start_matches(", ").replace('`', "")
            ),
            None => msg.to_owned(),
        },
        None => msg.to_owned(),
    };
    if path == "." {
        msg
    } else {
        format!("{path}: {msg}")
    }
}

/// Parses one line into a sample.
fn parse_line(line: &str) -> Result<TraceSample, String> {
    let mut de = serde_json::Deserializer::from_str(line);
    let raw: JsonSample = serde_path_to_error::deserialize(&mut de).map_err(|e| line_error(&e))?;
    de.end()
        .map_err(|e| format!("invalid JSON at column {}: trailing characters", e.column()))?;
    let t_ns = time_ns(raw.t).map_err(|m| format!("t: {m}"))?;
    let mut s = TraceSample {
        t_ns,
        hands: [HandSample::default(); 2],
    };
    for (i, hand) in [raw.left, raw.right].into_iter().enumerate() {
        if let Some(h) = hand {
            let h = h.into_hand();
            h.validate().map_err(|m| format!("{}.{m}", HANDS[i]))?;
            s.hands[i] = h;
        }
    }
    Ok(s)
}

impl Trace {
    /// Parses a JSON Lines trace (one sample object per line; blank lines are skipped).
    ///
    /// # Errors
    /// [`TraceError::Parse`] naming the line and field, [`TraceError::NonMonotonicTime`],
    /// [`TraceError::Empty`], [`TraceError::Io`].
    ///
    /// # Examples
    /// ```
    /// use vr_io::{Trace, TraceError};
    /// let text = r#"{"t": 0, "left": {"pos": [0, 0, 0.3]}}
    /// {"t": 0.5, "left": {"pos": [0, 0, 0.2], "trigger": 1.5}}"#;
    /// let err = Trace::parse(text.as_bytes()).unwrap_err();
    /// assert!(matches!(err, TraceError::Parse { line: 2, .. }));
    /// assert!(err.to_string().contains("left.trigger"));
    /// ```
    pub fn parse(reader: impl BufRead) -> Result<Self> {
        let mut samples: Vec<TraceSample> = Vec::new();
        for (i, line) in reader.lines().enumerate() {
            let line_no = i + 1;
            let line = line?;
            // A UTF-8 byte order mark (some editors write one) is not part of the first line.
            let line = match (i, line.strip_prefix('\u{feff}')) {
                (0, Some(rest)) => rest.to_owned(),
                _ => line,
            };
            if line.trim().is_empty() {
                continue;
            }
            let s = parse_line(&line).map_err(|msg| TraceError::Parse { line: line_no, msg })?;
            push_sample(&mut samples, s, line_no)?;
        }
        if samples.is_empty() {
            return Err(TraceError::Empty);
        }
        Ok(Self::from_checked(samples))
    }

    /// Writes the trace as JSON Lines; [`Trace::parse`] reads it back unchanged.
    ///
    /// # Errors
    /// If the writer fails.
    pub fn write(&self, mut out: impl Write) -> Result<()> {
        let mut line = String::new();
        for s in self.samples() {
            line.clear();
            let t = s.t_ns as f64 * 1e-9;
            let _ = write!(line, "{{\"t\":{}", serde_json::Value::from(t));
            for (side, h) in HANDS.iter().zip(&s.hands) {
                // Shortest f32 round-trip digits ("0.3", not 0.30000001192092896).
                let _ = write!(
                    line,
                    ",\"{side}\":{{\"pos\":{},\"rot\":{},\"trigger\":{},\"grip\":{},\"trackpad\":{},\"mode\":\"{}\"",
                    f32s(&h.position),
                    f32s(&h.orientation),
                    f32s(&[h.trigger]).trim_matches(['[', ']']),
                    h.grip,
                    h.trackpad,
                    h.mode.as_str()
                );
                if !h.tracked {
                    line.push_str(",\"tracked\":false");
                }
                line.push('}');
            }
            line.push_str("}\n");
            out.write_all(line.as_bytes())?;
        }
        out.flush()?;
        Ok(())
    }
}

/// Appends `s` after checking that its time increases.
pub(crate) fn push_sample(
    samples: &mut Vec<TraceSample>,
    s: TraceSample,
    line: usize,
) -> Result<()> {
    if let Some(prev) = samples.last()
        && s.t_ns <= prev.t_ns
    {
        return Err(TraceError::NonMonotonicTime {
            line,
            index: samples.len(),
            prev_ns: prev.t_ns,
            t_ns: s.t_ns,
        });
    }
    samples.push(s);
    Ok(())
}

/// A JSON array of `f32`s in their shortest round-trip form.
fn f32s(v: &[f32]) -> String {
    serde_json::to_string(v).expect("finite floats serialize")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_errors_name_line_and_field() {
        let cases: [(&str, usize, &str); 9] = [
            ("{\"t\": 0, \"left\": {\"pos\": [0,0]}}", 1, "left.pos"),
            (
                "{\"t\": 0}\n{\"t\": 1, \"right\": {\"pos\": [0,0,0], \"trigger\": 2}}",
                2,
                "right.trigger",
            ),
            ("{\"t\": 0, \"lft\": {}}", 1, "lft: unknown field"),
            (
                "{\"t\": 0, \"left\": {\"pos\": [0,0,0], \"spin\": 1}}",
                1,
                "left.spin: unknown field",
            ),
            (
                "\n\n{\"t\": 0, \"left\": {\"pos\": [0,0,0], \"mode\": \"fist\"}}",
                3,
                "left.mode",
            ),
            ("{\"t\": \"soon\"}", 1, "t: invalid type"),
            ("{\"t\": 0,", 1, "invalid JSON"),
            ("{\"left\": {\"pos\": [0,0,0]}}", 1, "missing field `t`"),
            ("{\"t\": 0, \"left\": {\"pos\": [0,0,1e39]}}", 1, "left.pos"),
        ];
        for (text, line, needle) in cases {
            let e = Trace::parse(text.as_bytes()).expect_err(text);
            match &e {
                TraceError::Parse { line: l, msg } => {
                    assert_eq!(*l, line, "{text}: {msg}");
                    assert!(msg.contains(needle), "{text}: {msg}");
                }
                other => panic!("{text}: {other}"),
            }
        }
        let e = Trace::parse("{\"t\": 1}\n{\"t\": 1}".as_bytes()).expect_err("repeat");
        assert!(matches!(
            e,
            TraceError::NonMonotonicTime {
                line: 2,
                index: 1,
                ..
            }
        ));
        assert!(matches!(Trace::parse(&b"\n"[..]), Err(TraceError::Empty)));
    }

    /// The unknown-field message lists the known keys, as docs/format-trace.md shows.
    #[test]
    fn unknown_field_message_lists_the_keys() {
        let e = Trace::parse("{\"t\": 0, \"lft\": {}}".as_bytes()).expect_err("unknown");
        assert_eq!(
            e.to_string(),
            "line 1: lft: unknown field, expected one of t, left, right"
        );
    }

    /// Issue 11 items 11/12: a duplicate key, a time too large for nanoseconds (blamed on
    /// its own line, not the next), and a leading BOM.
    #[test]
    fn duplicate_keys_huge_times_and_a_bom() {
        let line = |t: &str| format!("{{\"t\": {t}, \"left\": {{\"pos\": [0, 0, 0.3]}}}}\n");
        let dup = "{\"t\": 0, \"t\": 5, \"left\": {\"pos\": [0, 0, 0.3]}}\n";
        let e = Trace::parse(format!("{}{dup}", line("0")).as_bytes()).expect_err("dup");
        assert!(
            matches!(&e, TraceError::Parse { line: 2, msg } if msg.contains("duplicate field `t`")),
            "{e}"
        );
        let nested = "{\"t\": 0, \"left\": {\"pos\": [0, 0, 0.3], \"pos\": [1, 1, 1]}}";
        let e = Trace::parse(nested.as_bytes()).expect_err("nested dup");
        assert!(e.to_string().contains("left"), "{e}");
        let text = format!("{}{}{}", line("0"), line("1e12"), line("2e12"));
        let e = Trace::parse(text.as_bytes()).expect_err("too large");
        assert!(
            matches!(&e, TraceError::Parse { line: 2, msg } if msg.contains("too large")),
            "{e}"
        );
        let bom = format!("\u{feff}{}{}", line("0"), line("0.5"));
        let tr = Trace::parse(bom.as_bytes()).expect("a BOM is accepted");
        assert_eq!(tr.samples().len(), 2);
    }

    #[test]
    fn defaults_and_untracked_hands() {
        let tr = Trace::parse("{\"t\": 0.25, \"right\": {\"pos\": [1, 2, 3]}}".as_bytes())
            .expect("parses");
        let s = tr.samples()[0];
        assert_eq!(s.t_ns, 250_000_000);
        assert!(!s.hands[0].tracked);
        assert_eq!(s.hands[1].position, [1.0, 2.0, 3.0]);
        assert!(s.hands[1].tracked);
        assert_eq!(s.hands[1].mode, PinchMode::Point);
        assert_eq!(s.hands[1].orientation, pose::IDENTITY);
    }
}
