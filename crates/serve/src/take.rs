//! Saving a take: the trace (JSON Lines) and the recording (XML or MCAP), committed
//! together (`dataset::commit_together`: temporary files, then renames), named as
//! `clothtool generate` names files, `NN_<codes>_RR`.

use std::collections::HashSet;
use std::path::{Path, PathBuf};

use dataset::{AtomicFile, Format, Frame, Header, McapWriter, XmlWriter};
use vr_io::{Trace, TraceSample};

/// Recording rate of a take, Hz (the dataset's 10 Hz).
pub const RATE_HZ: f64 = 10.0;
/// Header tag saying whether a take was stopped normally (`complete`) or cut short by a
/// disconnect, a shutdown, or a checkpoint of a take still going (`incomplete`).
pub const STATUS_TAG: &str = "status";

/// A take to write.
#[derive(Debug, Clone)]
pub(crate) struct WriteJob {
    pub dir: PathBuf,
    pub stem: String,
    pub format: Format,
    pub header: Header,
    pub frames: Vec<Frame>,
    pub samples: Vec<TraceSample>,
    pub complete: bool,
    /// Tell the clients (a final save; checkpoints are silent).
    pub announce: bool,
}

/// The file extension of a recording format.
pub fn extension(format: Format) -> &'static str {
    match format {
        Format::Xml => "xml",
        _ => "mcap",
    }
}

/// The first stem `NN_<code>_RR` (RR from 00) with no file in `dir` and not in `used`,
/// and its repetition index.
pub(crate) fn next_stem(
    dir: &Path,
    number: u32,
    code: &str,
    format: Format,
    used: &HashSet<String>,
) -> (String, u32) {
    for rr in 0u32.. {
        let stem = format!("{number:02}_{code}_{rr:02}");
        let taken = used.contains(&stem)
            || ["jsonl", extension(format)]
                .iter()
                .any(|ext| dir.join(format!("{stem}.{ext}")).exists());
        if !taken {
            return (stem, rr);
        }
    }
    unreachable!("u32 repetitions run out only after 4 billion files")
}

/// Writes both files of `job` and commits them together.
///
/// # Errors
/// What failed, with the file (the targets are then as before).
pub(crate) fn write(job: &WriteJob) -> Result<Vec<String>, String> {
    let rec_path = job
        .dir
        .join(format!("{}.{}", job.stem, extension(job.format)));
    let trace_path = job.dir.join(format!("{}.jsonl", job.stem));
    let at = |p: &Path, e: &dyn std::fmt::Display| format!("writing {}: {e}", p.display());
    let trace = Trace::new(job.samples.clone()).map_err(|e| at(&trace_path, &e))?;
    let mut trace_file = AtomicFile::create(&trace_path).map_err(|e| at(&trace_path, &e))?;
    trace
        .write(&mut trace_file)
        .map_err(|e| at(&trace_path, &e))?;
    let rec_file = AtomicFile::create(&rec_path).map_err(|e| at(&rec_path, &e))?;
    let name = rec_path.display().to_string();
    // Each format's writer on an uncommitted AtomicFile, so both files are renamed into
    // place together (`RecordingWriter` commits its file on `finish`).
    let rec_file = match job.format {
        Format::Xml => {
            let mut w = XmlWriter::with_name(rec_file, &job.header, name.into())
                .map_err(|e| at(&rec_path, &e))?;
            for f in &job.frames {
                w.write_frame(f).map_err(|e| at(&rec_path, &e))?;
            }
            w.finish_into_inner().map_err(|e| at(&rec_path, &e))?.1
        }
        _ => {
            let mut w = McapWriter::with_name(rec_file, &job.header, name.into())
                .map_err(|e| at(&rec_path, &e))?;
            for f in &job.frames {
                w.write_frame(f).map_err(|e| at(&rec_path, &e))?;
            }
            w.finish_into_inner().map_err(|e| at(&rec_path, &e))?.1
        }
    };
    dataset::commit_together(vec![trace_file, rec_file]).map_err(|e| at(&rec_path, &e))?;
    Ok(vec![
        rec_path.display().to_string(),
        trace_path.display().to_string(),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_count_repetitions_past_existing_files() {
        let dir = std::env::temp_dir().join(format!("serve-stems-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let mut used = HashSet::new();
        let (s, r) = next_stem(&dir, 1, "1PC_1PC", Format::Xml, &used);
        assert_eq!((s.as_str(), r), ("01_1PC_1PC_00", 0));
        std::fs::write(dir.join("01_1PC_1PC_00.jsonl"), "").expect("write");
        used.insert("01_1PC_1PC_01".to_owned());
        let (s, r) = next_stem(&dir, 1, "1PC_1PC", Format::Xml, &used);
        assert_eq!((s.as_str(), r), ("01_1PC_1PC_02", 2));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
