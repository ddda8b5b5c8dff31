//! Finding recordings: files are taken as given, directories are walked recursively
//! for `.xml` and `.mcap` files, and the result is sorted so every run sees the same order.
//!
//! [`expand`] is the one function every command and the Python module use. It also
//! takes a recording stored in both formats once: an XML file whose
//! [`dataset::RecordingId`] equals that of an MCAP file with the same stem is skipped
//! (MCAP reads several times faster), unless [`ExpandOptions::all_formats`] is set.
//! Identities are read from the files' ends (both writers store one); files without
//! one (older files, the public dataset's layout) are read whole and hashed, but only
//! when an MCAP file shares their stem. Special files (FIFOs, sockets, devices) found
//! in directories are skipped, since opening one can block forever; given explicitly,
//! they are an error.

use std::collections::{BTreeMap, HashMap};
use std::ffi::OsString;
use std::fmt;
use std::path::{Path, PathBuf};

use dataset::{Format, ReadOptions, RecordingId};
use rayon::prelude::*;

/// How [`expand`] treats recordings stored in several formats.
#[derive(Debug, Clone, Default)]
pub struct ExpandOptions {
    /// Keep every copy of a recording found in several formats (no identities are read).
    pub all_formats: bool,
    /// How to read files that store no identity, to compute theirs.
    pub read: ReadOptions,
}

/// What [`expand`] found.
#[derive(Debug, Clone, Default)]
pub struct Expansion {
    /// The recordings to read, sorted.
    pub files: Vec<PathBuf>,
    /// An XML and an MCAP file with the same stem: in the same directory, or a copy
    /// found elsewhere among the inputs. Sorted by XML path.
    pub pairs: Vec<FormatPair>,
    /// Special files with a recording's name found in directories, not read.
    pub special: Vec<SpecialFile>,
}

/// An XML file and an MCAP file that share a stem.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FormatPair {
    /// The XML file.
    pub xml: PathBuf,
    /// The MCAP file.
    pub mcap: PathBuf,
    /// Whether they hold the same recording.
    pub verdict: Verdict,
}

/// Whether the two files of a [`FormatPair`] hold the same recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Verdict {
    /// Same identity: the XML copy is skipped.
    Same(RecordingId),
    /// Different identities: both are read.
    Different,
    /// One identity could not be computed (the message says why): both are read, and
    /// the job reports the file's error.
    Unknown(String),
    /// Not compared ([`ExpandOptions::all_formats`]): both are read.
    NotCompared,
}

impl FormatPair {
    /// True when the XML copy was left out of [`Expansion::files`].
    pub fn xml_skipped(&self) -> bool {
        matches!(self.verdict, Verdict::Same(_))
    }
}

impl fmt::Display for FormatPair {
    /// One sentence, no flag names: the caller adds how to keep both.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (x, m) = (self.xml.display(), self.mcap.display());
        match &self.verdict {
            Verdict::Same(id) => write!(f, "skipped {x}: the same recording as {m} ({id})"),
            Verdict::Different => write!(
                f,
                "{x} and {m} share a name but hold different recordings; reading both"
            ),
            Verdict::Unknown(e) => {
                write!(
                    f,
                    "{x} and {m} share a name; could not compare them ({e}); reading both"
                )
            }
            Verdict::NotCompared => write!(f, "{x} and {m} share a name; reading both"),
        }
    }
}

/// A special file skipped by a directory walk.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecialFile {
    /// Its path.
    pub path: PathBuf,
    /// `FIFO`, `socket`, `character device`, `block device` or `special file`.
    pub kind: &'static str,
}

impl fmt::Display for SpecialFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "skipped {}: a {}, not a regular file",
            self.path.display(),
            self.kind
        )
    }
}

impl Expansion {
    /// Every note worth telling the user, in a stable order: special files skipped,
    /// copies skipped, same-named different recordings. Pairs read both ways on purpose
    /// ([`Verdict::NotCompared`]) are not noted.
    pub fn notes(&self) -> Vec<String> {
        let special = self.special.iter().map(ToString::to_string);
        let pairs = self
            .pairs
            .iter()
            .filter(|p| p.verdict != Verdict::NotCompared)
            .map(ToString::to_string);
        special.chain(pairs).collect()
    }

    /// How many XML copies were skipped.
    pub fn skipped_copies(&self) -> usize {
        self.pairs.iter().filter(|p| p.xml_skipped()).count()
    }
}

/// Expands `inputs` (files or directories) into the sorted list of recordings to read,
/// taking a recording stored as both XML and MCAP once (see the module docs).
///
/// # Errors
/// If an input does not exist or is a special file, or a directory cannot be listed
/// (the message names it).
pub fn expand(inputs: &[PathBuf], opts: &ExpandOptions) -> std::io::Result<Expansion> {
    let mut files = Vec::new();
    let mut special = Vec::new();
    for input in inputs {
        let meta = std::fs::metadata(input)
            .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", input.display())))?;
        if meta.is_dir() {
            walk(input, &mut files, &mut special)?;
        } else if let Some(kind) = dataset::special_file_kind(&meta.file_type()) {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                format!(
                    "{}: a {kind}, not a regular file (recordings are read from files)",
                    input.display()
                ),
            ));
        } else {
            files.push(input.clone());
        }
    }
    files.sort();
    files.dedup();
    special.sort_by(|a: &SpecialFile, b| a.path.cmp(&b.path));
    let pairs = pair_formats(&files, opts);
    let skipped: Vec<&Path> = pairs
        .iter()
        .filter(|p| p.xml_skipped())
        .map(|p| p.xml.as_path())
        .collect();
    files.retain(|f| !skipped.contains(&f.as_path()));
    Ok(Expansion {
        files,
        pairs,
        special,
    })
}

/// [`expand`] with the default options, without its notes: the recordings every job
/// reads.
///
/// # Errors
/// As [`expand`].
pub fn collect_recordings(inputs: &[PathBuf]) -> std::io::Result<Vec<PathBuf>> {
    expand(inputs, &ExpandOptions::default()).map(|e| e.files)
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>, special: &mut Vec<SpecialFile>) -> std::io::Result<()> {
    let entries = std::fs::read_dir(dir)
        .map_err(|e| std::io::Error::new(e.kind(), format!("{}: {e}", dir.display())))?;
    for entry in entries {
        let entry = entry?;
        let path = entry.path();
        let name = entry.file_name();
        if name.to_string_lossy().starts_with('.') {
            continue; // hidden files, including our own in-flight temporary outputs
        }
        let mut file_type = entry.file_type()?;
        if file_type.is_dir() {
            walk(&path, out, special)?;
            continue;
        }
        // Labels files beside a recording (`a.mcap.labels.mcap`) are not recordings.
        if !Format::is_recording(&path) || crate::label_files::is_labels_file(&path) {
            continue;
        }
        // A link is judged by its target (a dangling one is kept, and its reader says
        // so); linked directories are not followed, so a walk cannot loop.
        if file_type.is_symlink()
            && let Ok(meta) = std::fs::metadata(&path)
        {
            file_type = meta.file_type();
        }
        match dataset::special_file_kind(&file_type) {
            Some(kind) => special.push(SpecialFile { path, kind }),
            None if !file_type.is_dir() => out.push(path),
            None => {}
        }
    }
    Ok(())
}

/// Pairs XML and MCAP files with the same stem and decides which XML copies to skip.
fn pair_formats(files: &[PathBuf], opts: &ExpandOptions) -> Vec<FormatPair> {
    // stem -> (xml files, mcap files), each sorted as `files` is.
    let mut groups: BTreeMap<OsString, (Vec<&PathBuf>, Vec<&PathBuf>)> = BTreeMap::new();
    for f in files {
        let (Some(stem), Ok(format)) = (f.file_stem(), Format::from_path(f)) else {
            continue;
        };
        let g = groups.entry(stem.to_os_string()).or_default();
        match format {
            Format::Mcap => g.1.push(f),
            _ => g.0.push(f),
        }
    }
    groups.retain(|_, (xml, mcap)| !xml.is_empty() && !mcap.is_empty());
    let same_dir = |a: &Path, b: &Path| a.parent() == b.parent();
    if opts.all_formats {
        let mut pairs: Vec<FormatPair> = groups
            .values()
            .flat_map(|(xml, mcap)| {
                xml.iter().flat_map(move |x| {
                    mcap.iter()
                        .filter(move |m| same_dir(x, m))
                        .map(move |m| FormatPair {
                            xml: (*x).clone(),
                            mcap: (*m).clone(),
                            verdict: Verdict::NotCompared,
                        })
                })
            })
            .collect();
        pairs.sort_by(|a, b| a.xml.cmp(&b.xml));
        return pairs;
    }
    // Each file's identity once, in parallel (a file without a stored one is read).
    let mut todo: Vec<&PathBuf> = groups
        .values()
        .flat_map(|(x, m)| x.iter().chain(m))
        .copied()
        .collect();
    todo.sort();
    let ids: HashMap<&PathBuf, Result<RecordingId, String>> = todo
        .par_iter()
        .map(|&f| {
            (
                f,
                dataset::identity(f, &opts.read).map_err(|e| e.to_string()),
            )
        })
        .collect();
    let mut pairs = Vec::new();
    for (xml, mcap) in groups.values() {
        for x in xml {
            let id_x = &ids[x];
            let copy_of = mcap
                .iter()
                .find(|m| matches!((id_x, &ids[*m]), (Ok(a), Ok(b)) if a == b));
            if let (Some(m), Ok(id)) = (copy_of, id_x) {
                pairs.push(FormatPair {
                    xml: (*x).clone(),
                    mcap: (*m).clone(),
                    verdict: Verdict::Same(*id),
                });
                continue;
            }
            for m in mcap.iter().filter(|m| same_dir(x, m)) {
                let verdict = match (id_x, &ids[*m]) {
                    (Err(e), _) | (_, Err(e)) => Verdict::Unknown(e.clone()),
                    _ => Verdict::Different,
                };
                pairs.push(FormatPair {
                    xml: (*x).clone(),
                    mcap: (*m).clone(),
                    verdict,
                });
            }
        }
    }
    pairs.sort_by(|a, b| a.xml.cmp(&b.xml).then_with(|| a.mcap.cmp(&b.mcap)));
    pairs
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(root: &Path, files: &[PathBuf]) -> Vec<String> {
        files
            .iter()
            .map(|p| p.strip_prefix(root).expect("prefix").display().to_string())
            .collect()
    }

    #[test]
    fn walks_directories_sorted_and_skips_other_files() {
        let dir = tempfile::tempdir().expect("tempdir");
        let sub = dir.path().join("b");
        std::fs::create_dir(&sub).expect("mkdir");
        for p in ["z.xml", "a.mcap", "notes.txt", ".hidden.xml"] {
            std::fs::write(dir.path().join(p), b"").expect("write");
        }
        std::fs::write(sub.join("m.XML"), b"").expect("write");
        let got = collect_recordings(&[dir.path().to_path_buf()]).expect("walk");
        assert_eq!(names(dir.path(), &got), ["a.mcap", "b/m.XML", "z.xml"]);
    }

    #[test]
    fn missing_input_names_the_path() {
        let err = collect_recordings(&[PathBuf::from("/no/such/dir")]).expect_err("missing");
        assert!(err.to_string().contains("/no/such/dir"), "{err}");
    }

    /// Unreadable same-stem files cannot be compared: both stay, and the pair says why.
    #[test]
    fn uncomparable_pairs_keep_both_files() {
        let dir = tempfile::tempdir().expect("tempdir");
        for p in ["a.xml", "a.mcap"] {
            std::fs::write(dir.path().join(p), b"not a recording").expect("write");
        }
        let e = expand(&[dir.path().to_path_buf()], &ExpandOptions::default()).expect("walk");
        assert_eq!(names(dir.path(), &e.files), ["a.mcap", "a.xml"]);
        assert_eq!(e.pairs.len(), 1);
        assert!(
            matches!(e.pairs[0].verdict, Verdict::Unknown(_)),
            "{:?}",
            e.pairs
        );
        assert!(
            e.notes()[0].contains("could not compare"),
            "{:?}",
            e.notes()
        );
    }

    /// A folder converted into a sibling folder, both given: the copies are found by
    /// stem and identity across directories; same-named files elsewhere that differ are
    /// read without a note (only same-directory pairs are noted).
    #[test]
    fn copies_in_sibling_folders_are_found_and_other_same_names_are_quiet() {
        let dir = tempfile::tempdir().expect("tempdir");
        let rec = crate::procedural::corner_fold(&crate::procedural::CornerFoldParams::default());
        let mut other = rec.clone();
        other.frames.truncate(10);
        for (path, r) in [
            ("xml/a.xml", &rec),
            ("mcap/a.mcap", &rec),
            ("s1/b.xml", &rec),
            ("s2/b.mcap", &other),
        ] {
            let path = dir.path().join(path);
            std::fs::create_dir_all(path.parent().expect("parent")).expect("mkdir");
            dataset::write(&path, r).expect("write");
        }
        let e = expand(&[dir.path().to_path_buf()], &ExpandOptions::default()).expect("walk");
        assert_eq!(
            names(dir.path(), &e.files),
            ["mcap/a.mcap", "s1/b.xml", "s2/b.mcap"]
        );
        assert_eq!(e.skipped_copies(), 1);
        assert_eq!(e.notes().len(), 1, "{:?}", e.notes());
        let all = ExpandOptions {
            all_formats: true,
            ..ExpandOptions::default()
        };
        let e = expand(&[dir.path().to_path_buf()], &all).expect("walk");
        assert_eq!(e.files.len(), 4);
        assert!(e.notes().is_empty(), "{:?}", e.notes());
    }

    #[cfg(unix)]
    #[test]
    fn fifos_are_skipped_in_walks_and_refused_when_given() {
        let dir = tempfile::tempdir().expect("tempdir");
        let fifo = dir.path().join("p.xml");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .expect("run mkfifo");
        assert!(made.success());
        std::os::unix::fs::symlink(&fifo, dir.path().join("q.mcap")).expect("symlink");
        std::fs::write(dir.path().join("r.xml"), b"").expect("write");
        let e = expand(&[dir.path().to_path_buf()], &ExpandOptions::default()).expect("walk");
        assert_eq!(names(dir.path(), &e.files), ["r.xml"]);
        let skipped: Vec<_> = e
            .special
            .iter()
            .map(|s| (names(dir.path(), std::slice::from_ref(&s.path)), s.kind))
            .collect();
        assert_eq!(
            skipped,
            [
                (vec!["p.xml".to_owned()], "FIFO"),
                (vec!["q.mcap".to_owned()], "FIFO")
            ]
        );
        assert!(
            e.notes()[0].ends_with("p.xml: a FIFO, not a regular file"),
            "{:?}",
            e.notes()
        );
        let err =
            expand(std::slice::from_ref(&fifo), &ExpandOptions::default()).expect_err("a FIFO");
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        assert!(
            err.to_string()
                .contains("p.xml: a FIFO, not a regular file"),
            "{err}"
        );
    }
}
