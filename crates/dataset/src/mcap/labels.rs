//! A labels file beside an MCAP recording: one `/labels` message per frame at the frame's
//! log time, so Foxglove shows the labels on the recording's timeline when both files are
//! opened together (`docs/format-mcap.md`, "Labels files").

use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::sync::Arc;

use mcap::records::{MessageHeader, Metadata};

use super::mcap_error;
use crate::error::{DatasetError, Result};

/// Topic of the labels channel.
pub const LABELS_TOPIC: &str = "/labels";
/// Name of the labels channel's JSON schema.
pub const LABELS_SCHEMA: &str = "clothtool.Label";
/// MCAP profile of a labels file (not a recording: the readers refuse it).
pub const LABELS_PROFILE: &str = "clothtool.labels";
/// Name of the metadata record that says what was labelled.
pub const LABELS_METADATA: &str = "clothtool.labels";

const SCHEMA_JSON: &str = r#"{"title":"clothtool.Label","type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"frame":{"type":"integer"},"label":{"type":"string"}}}"#;

/// The label of one frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FrameLabel {
    /// Frame index, as stored in the recording.
    pub frame: u32,
    /// The frame's time, ns from the start of the recording (its MCAP log time).
    pub t_ns: u64,
    /// The label.
    pub label: String,
}

/// Writes `labels` as a labels MCAP file to `out` and returns the sink (not committed):
/// channel [`LABELS_TOPIC`] (JSON, schema [`LABELS_SCHEMA`]) with one message per label,
/// `{"timestamp":{"sec","nsec"},"frame","label"}`, log and publish time `t_ns`, and a
/// metadata record [`LABELS_METADATA`] with `recording` (the labelled file's name),
/// `frames` and the caller's `extra` keys (who labelled it). `file` names the output in
/// errors.
///
/// # Errors
/// [`DatasetError::Mcap`] if the MCAP writer fails (an IO error of the sink).
pub fn write_labels_mcap<W: Write + Seek>(
    out: W,
    file: &str,
    recording: &str,
    labels: &[FrameLabel],
    extra: &BTreeMap<String, String>,
) -> Result<W> {
    let file: Arc<str> = file.into();
    let err = |what: &str, e| mcap_error(&file, what, e);
    let opts = mcap::WriteOptions::new()
        .profile(LABELS_PROFILE)
        .library(crate::model::writer_version())
        .compression(Some(mcap::Compression::Zstd))
        .compression_threads(0);
    let mut mcap = opts
        .create(out)
        .map_err(|e| err("writing the MCAP header", e))?;
    let mut metadata = extra.clone();
    metadata.insert("recording".to_owned(), recording.to_owned());
    metadata.insert("frames".to_owned(), labels.len().to_string());
    mcap.write_metadata(&Metadata {
        name: LABELS_METADATA.to_owned(),
        metadata,
    })
    .map_err(|e| err("writing the metadata", e))?;
    let schema = mcap
        .add_schema(LABELS_SCHEMA, "jsonschema", SCHEMA_JSON.as_bytes())
        .map_err(|e| err("adding the schema", e))?;
    let channel = mcap
        .add_channel(schema, LABELS_TOPIC, "json", &BTreeMap::new())
        .map_err(|e| err("adding the channel", e))?;
    let mut buf = Vec::new();
    for (seq, l) in labels.iter().enumerate() {
        buf.clear();
        let msg = serde_json::json!({
            "timestamp": {"sec": l.t_ns / 1_000_000_000, "nsec": l.t_ns % 1_000_000_000},
            "frame": l.frame,
            "label": l.label,
        });
        serde_json::to_writer(&mut buf, &msg).map_err(|e| DatasetError::Mcap {
            file: file.clone(),
            msg: format!("encoding label {seq}: {e}"),
            frame: Some(l.frame),
        })?;
        let header = MessageHeader {
            channel_id: channel,
            sequence: u32::try_from(seq).unwrap_or(u32::MAX),
            log_time: l.t_ns,
            publish_time: l.t_ns,
        };
        mcap.write_to_known_channel(&header, &buf)
            .map_err(|e| err("writing a label", e))?;
    }
    mcap.finish().map_err(|e| err("writing the summary", e))?;
    Ok(mcap.into_inner())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_read_back_in_order_at_their_times() {
        let labels: Vec<FrameLabel> = (0..3)
            .map(|k| FrameLabel {
                frame: k,
                t_ns: 100_000_000 * u64::from(k),
                label: format!("L{k}"),
            })
            .collect();
        let out = write_labels_mcap(
            std::io::Cursor::new(Vec::new()),
            "x.labels.mcap",
            "x.mcap",
            &labels,
            &BTreeMap::new(),
        )
        .expect("writes");
        let bytes = out.into_inner();
        let msgs: Vec<_> = mcap::MessageStream::new(&bytes)
            .expect("an MCAP file")
            .collect::<std::result::Result<_, _>>()
            .expect("messages");
        assert_eq!(msgs.len(), 3);
        for (k, m) in msgs.iter().enumerate() {
            assert_eq!(m.channel.topic, LABELS_TOPIC);
            assert_eq!(m.log_time, 100_000_000 * k as u64);
            let v: serde_json::Value = serde_json::from_slice(&m.data).expect("JSON");
            assert_eq!(v["label"], format!("L{k}"));
            assert_eq!(v["frame"], k);
        }
    }
}
