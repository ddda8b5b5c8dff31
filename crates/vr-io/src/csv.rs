//! The CSV trace format (`docs/format-trace.md`, "CSV"): a header row naming the
//! columns, then one row per sample.
//!
//! Columns: `t` (s), then per hand (`left_`, `right_` prefix) `x y z` (m), `qx qy qz qw`,
//! `trigger`, `grip`, `trackpad`, `mode`, `tracked`. Only `t` and, for each hand that is
//! present, its `x y z` are required; missing columns and empty cells take the JSON
//! Lines defaults, and a row whose `x y z` cells are all empty has that hand untracked.
//! Lines starting with `#` are comments. Errors name the line, the column and its name.

use std::io::{BufRead, Write};

use crate::error::{Result, TraceError};
use crate::jsonl::push_sample;
use crate::trace::{HANDS, HandSample, PinchMode, Trace, TraceSample, time_ns};

/// The per-hand columns, in the order the writer emits them.
pub const HAND_COLUMNS: [&str; 12] = [
    "x", "y", "z", "qx", "qy", "qz", "qw", "trigger", "grip", "trackpad", "mode", "tracked",
];

/// Every column name, in the order the writer emits them (`t`, then `left_*`, `right_*`).
pub fn columns() -> Vec<String> {
    let mut out = vec!["t".to_owned()];
    for side in HANDS {
        out.extend(HAND_COLUMNS.iter().map(|c| format!("{side}_{c}")));
    }
    out
}

/// Where each known column sits in the file (0-based), from the header row.
struct ColumnMap {
    names: Vec<String>,
    t: usize,
    /// `[hand][HAND_COLUMNS index]`.
    hands: [[Option<usize>; 12]; 2],
}

fn header_error(line: usize, column: usize, field: &str, msg: impl Into<String>) -> TraceError {
    TraceError::Csv {
        line,
        column,
        field: field.to_owned(),
        msg: msg.into(),
    }
}

impl ColumnMap {
    fn new(names: Vec<String>, line: usize) -> Result<Self> {
        let known = columns();
        let mut t = None;
        let mut hands = [[None; 12]; 2];
        for (i, name) in names.iter().enumerate() {
            if names[..i].contains(name) {
                return Err(header_error(line, i + 1, name, "duplicate column"));
            }
            if name == "t" {
                t = Some(i);
                continue;
            }
            let slot = known.iter().position(|k| k == name).ok_or_else(|| {
                header_error(
                    line,
                    i + 1,
                    name,
                    format!("unknown column, expected one of {}", known.join(", ")),
                )
            })? - 1;
            hands[slot / 12][slot % 12] = Some(i);
        }
        let t = t.ok_or_else(|| {
            header_error(
                line,
                names.len() + 1,
                "t",
                "missing column (time in seconds)",
            )
        })?;
        for (h, side) in HANDS.iter().enumerate() {
            let present = hands[h].iter().any(Option::is_some);
            for (k, c) in HAND_COLUMNS[..3].iter().enumerate() {
                if present && hands[h][k].is_none() {
                    return Err(header_error(
                        line,
                        names.len() + 1,
                        &format!("{side}_{c}"),
                        format!("missing column (the {side} hand has other columns)"),
                    ));
                }
            }
        }
        Ok(Self { names, t, hands })
    }
}

/// A cell's value or why not.
fn number(cell: &str) -> Result<f64, String> {
    cell.parse::<f64>()
        .map_err(|_| format!("expected a number, found `{cell}`"))
}

fn boolean(cell: &str) -> Result<bool, String> {
    match cell {
        "true" | "1" => Ok(true),
        "false" | "0" => Ok(false),
        _ => Err(format!("expected true, false, 1 or 0, found `{cell}`")),
    }
}

fn parse_row(map: &ColumnMap, record: &csv::StringRecord, line: usize) -> Result<TraceSample> {
    let field_error = |i: usize, msg: String| TraceError::Csv {
        line,
        column: i + 1,
        field: map.names.get(i).cloned().unwrap_or_else(|| "?".into()),
        msg,
    };
    if record.len() != map.names.len() {
        let i = record.len().min(map.names.len());
        return Err(field_error(
            i,
            format!(
                "{} cells, the header row has {} columns",
                record.len(),
                map.names.len()
            ),
        ));
    }
    let cell = |i: usize| record.get(i).map_or("", str::trim);
    let t = number(cell(map.t)).map_err(|m| field_error(map.t, m))?;
    let t_ns = time_ns(t).map_err(|m| field_error(map.t, m))?;
    let mut sample = TraceSample {
        t_ns,
        hands: [HandSample::default(); 2],
    };
    for h in 0..2 {
        let cols = &map.hands[h];
        let get = |k: usize| cols[k].map(|i| (i, cell(i))).filter(|(_, c)| !c.is_empty());
        if (0..3).all(|k| get(k).is_none()) {
            continue; // hand absent on this row (or from the file): untracked
        }
        let mut hand = HandSample {
            tracked: true,
            ..HandSample::default()
        };
        let float = |k: usize, default: f32| -> Result<f32> {
            match get(k) {
                None if k < 3 => {
                    let i = cols[k].expect("position columns are checked in the header");
                    Err(field_error(
                        i,
                        "empty (the other position cells are set)".into(),
                    ))
                }
                None => Ok(default),
                Some((i, c)) => {
                    let v = number(c).map_err(|m| field_error(i, m))? as f32;
                    if v.is_finite() {
                        Ok(v)
                    } else {
                        Err(field_error(i, format!("{c} is out of range")))
                    }
                }
            }
        };
        for k in 0..3 {
            hand.position[k] = float(k, 0.0)?;
        }
        for k in 0..4 {
            hand.orientation[k] = float(3 + k, crate::pose::IDENTITY[k])?;
        }
        hand.trigger = float(7, 0.0)?;
        for (k, slot) in [(8, &mut hand.grip), (9, &mut hand.trackpad)] {
            if let Some((i, c)) = get(k) {
                *slot = boolean(c).map_err(|m| field_error(i, m))?;
            }
        }
        if let Some((i, c)) = get(10) {
            hand.mode = PinchMode::parse(c)
                .ok_or_else(|| field_error(i, format!("expected point or line, found `{c}`")))?;
        }
        if let Some((i, c)) = get(11) {
            hand.tracked = boolean(c).map_err(|m| field_error(i, m))?;
        }
        if let Err(msg) = hand.validate() {
            // `validate` names the JSON key; point at the matching column.
            let k = match msg.split(':').next() {
                Some("pos") => 0,
                Some("rot") => 3,
                _ => 7,
            };
            let i = cols[k].unwrap_or(map.t);
            let detail = msg.split_once(": ").map_or(msg.as_str(), |(_, d)| d);
            return Err(field_error(i, detail.to_owned()));
        }
        sample.hands[h] = hand;
    }
    Ok(sample)
}

impl Trace {
    /// Parses a CSV trace (header row, then one row per sample).
    ///
    /// # Errors
    /// [`TraceError::Csv`] naming line, column and column name;
    /// [`TraceError::NonMonotonicTime`], [`TraceError::Empty`], [`TraceError::Io`].
    ///
    /// # Examples
    /// ```
    /// use vr_io::{Trace, TraceError};
    /// let text = "t,left_x,left_y,left_z,left_trigger\n0,0,0,0.3,0\n0.5,0,0,0.2,1.5\n";
    /// let err = Trace::parse_csv(text.as_bytes()).unwrap_err();
    /// assert!(matches!(err, TraceError::Csv { line: 3, column: 5, .. }));
    /// assert_eq!(err.to_string(), "line 3, column 5 (left_trigger): 1.5 is outside 0..=1");
    /// ```
    pub fn parse_csv(reader: impl BufRead) -> Result<Self> {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .from_reader(reader);
        let mut map: Option<ColumnMap> = None;
        let mut samples = Vec::new();
        let mut record = csv::StringRecord::new();
        loop {
            match rdr.read_record(&mut record) {
                Ok(true) => {}
                Ok(false) => break,
                Err(e) => return Err(csv_error(e)),
            }
            let line = record.position().map_or(0, |p| p.line() as usize);
            if record.iter().all(|c| c.trim().is_empty()) {
                continue;
            }
            match &map {
                None => {
                    let names = record
                        .iter()
                        .enumerate()
                        .map(|(i, c)| {
                            let c = if i == 0 {
                                c.trim_start_matches('\u{feff}')
                            } else {
                                c
                            };
                            c.trim().to_owned()
                        })
                        .collect();
                    map = Some(ColumnMap::new(names, line)?);
                }
                Some(m) => push_sample(&mut samples, parse_row(m, &record, line)?, line)?,
            }
        }
        if samples.is_empty() {
            return Err(TraceError::Empty);
        }
        Ok(Self::from_checked(samples))
    }

    /// Writes the trace as CSV with every column; [`Trace::parse_csv`] reads it back
    /// unchanged. Untracked hands are written with `tracked` false and their values.
    ///
    /// # Errors
    /// If the writer fails.
    pub fn write_csv(&self, out: impl Write) -> Result<()> {
        let mut w = csv::WriterBuilder::new().from_writer(out);
        w.write_record(columns()).map_err(csv_error)?;
        let mut row: Vec<String> = Vec::with_capacity(25);
        for s in self.samples() {
            row.clear();
            row.push(seconds_text(s.t_ns));
            for h in &s.hands {
                // `{}` on f32 prints the shortest digits that read back to the same value.
                row.extend(h.position.iter().map(|v| v.to_string()));
                row.extend(h.orientation.iter().map(|v| v.to_string()));
                row.push(h.trigger.to_string());
                row.push(h.grip.to_string());
                row.push(h.trackpad.to_string());
                row.push(h.mode.as_str().to_owned());
                row.push(h.tracked.to_string());
            }
            w.write_record(&row).map_err(csv_error)?;
        }
        w.flush()?;
        Ok(())
    }
}

/// Nanoseconds as exact decimal seconds (`1.25`, `0.016666667`).
fn seconds_text(t_ns: u64) -> String {
    let (s, ns) = (t_ns / 1_000_000_000, t_ns % 1_000_000_000);
    if ns == 0 {
        return s.to_string();
    }
    let frac = format!("{ns:09}");
    format!("{s}.{}", frac.trim_end_matches('0'))
}

fn csv_error(e: csv::Error) -> TraceError {
    let line = e.position().map_or(0, |p| p.line() as usize);
    match e.into_kind() {
        csv::ErrorKind::Io(io) => TraceError::Io(io),
        csv::ErrorKind::Utf8 { err, .. } => TraceError::Csv {
            line,
            column: err.field() + 1,
            field: "?".into(),
            msg: "not UTF-8".into(),
        },
        other => TraceError::Csv {
            line,
            column: 0,
            field: "?".into(),
            msg: format!("{other:?}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Trace> {
        Trace::parse_csv(text.as_bytes())
    }

    #[test]
    fn minimal_file_with_defaults_and_comments() {
        let tr = parse("# a comment\nt,right_x,right_y,right_z\n\n0,0.1,0.2,0.3\n0.5,,,\n")
            .expect("parses");
        let s = tr.samples();
        assert_eq!(s.len(), 2);
        assert_eq!(s[0].hands[1].position, [0.1, 0.2, 0.3]);
        assert!(s[0].hands[1].tracked && !s[0].hands[0].tracked);
        assert!(!s[1].hands[1].tracked, "empty position cells: untracked");
        assert_eq!(s[1].t_ns, 500_000_000);
    }

    #[test]
    fn errors_name_line_column_and_field() {
        let head = "t,left_x,left_y,left_z,left_mode";
        let cases: [(String, usize, usize, &str, &str); 8] = [
            (
                format!("{head},wobble\n0,0,0,0,point,1\n"),
                1,
                6,
                "wobble",
                "unknown column",
            ),
            (format!("{head},t\n"), 1, 6, "t", "duplicate column"),
            (
                "left_x,left_y,left_z\n0,0,0\n".into(),
                1,
                4,
                "t",
                "missing column",
            ),
            (
                "t,left_x,left_z\n0,0,0\n".into(),
                1,
                4,
                "left_y",
                "missing column",
            ),
            (
                format!("{head}\n0,0,0,0,point\n1,0,x,0,point\n"),
                3,
                3,
                "left_y",
                "expected a number",
            ),
            (
                format!("{head}\n0,0,0,0,fist\n"),
                2,
                5,
                "left_mode",
                "point or line",
            ),
            (format!("{head}\n0,0,,0,point\n"), 2, 3, "left_y", "empty"),
            (format!("{head}\n0,0,0,0\n"), 2, 5, "left_mode", "4 cells"),
        ];
        for (text, line, column, field, needle) in cases {
            match parse(&text) {
                Err(TraceError::Csv {
                    line: l,
                    column: c,
                    field: f,
                    msg,
                }) => {
                    assert_eq!((l, c, f.as_str()), (line, column, field), "{text}: {msg}");
                    assert!(msg.contains(needle), "{text}: {msg}");
                }
                other => panic!("{text}: {other:?}"),
            }
        }
        let e = parse("t\n1\n1\n").expect_err("repeat");
        assert!(
            matches!(e, TraceError::NonMonotonicTime { line: 3, .. }),
            "{e}"
        );
        assert!(matches!(
            parse("t,left_x,left_y,left_z\n"),
            Err(TraceError::Empty)
        ));
        let e = parse("t,left_x,left_y,left_z,left_qx,left_qy,left_qz,left_qw\n0,0,0,0,0,0,0,0\n")
            .expect_err("zero quaternion");
        assert!(matches!(&e, TraceError::Csv { column: 5, .. }), "{e}");
    }

    #[test]
    fn seconds_text_is_exact() {
        assert_eq!(seconds_text(0), "0");
        assert_eq!(seconds_text(1_250_000_000), "1.25");
        assert_eq!(seconds_text(16_666_667), "0.016666667");
    }
}
