//! Recordings of cloth manipulation: the data model, streaming XML IO (MCAP arrives
//! with its own module), segmentation into grasp intervals, cleaning and ground-truth
//! labels ([`ground_truth()`]).
//!
//! A recording is a [`Header`] (cloth, grasp points, task) plus a stream of [`Frame`]s
//! (particle positions, two controllers, the 8 grasp points and who holds them).
//! Readers are iterators that hold one frame at a time; writers stream and write
//! files atomically.
//!
//! ```
//! use dataset::{Frame, Header, ReadOptions, XmlReader, XmlWriter};
//!
//! let header = Header::napkin();
//! let rest: Vec<[f32; 3]> = (0..400).map(|p| header.cloth.grid_rest_position(p)).collect();
//! let mut w = XmlWriter::new(Vec::new(), &header)?;
//! for i in 0..3 {
//!     w.write_frame(&Frame::new(i, u64::from(i) * 100_000_000, rest.clone()))?;
//! }
//! let (summary, bytes) = w.finish_into_inner()?;
//! assert_eq!(summary.frames, 3);
//!
//! let r = XmlReader::new(&bytes[..], "<memory>".into(), ReadOptions::default())?;
//! let frames: Vec<Frame> = r.collect::<Result<_, _>>()?;
//! assert_eq!(frames[2].positions, rest);
//! # Ok::<(), dataset::DatasetError>(())
//! ```

mod atomic;
mod check;
mod error;
mod ground_truth;
mod identity;
mod mcap;
mod model;
mod recording;
mod registry;
mod segment;
mod xml;

pub use crate::mcap::{
    FRAME_ENCODING, FRAME_LAYOUT_VERSION, FRAME_TOPIC, FRAMES_PER_CHUNK, FrameLabel,
    HEADER_METADATA, LABELS_METADATA, LABELS_PROFILE, LABELS_SCHEMA, LABELS_TOPIC,
    McapIndexedReader, McapReader, McapWriter, write_labels_mcap,
};
pub use atomic::{
    AtomicFile, Commit, STALE_AFTER, commit_together, remove_stale_temporaries, remove_temporaries,
};
pub use check::MAX_EXTRA_BYTES;
pub use error::{DatasetError, Location, Result};
pub use ground_truth::{
    Exclusion, GroundTruth, GroundTruthOptions, IntendedPath, LabelledFrame, LabelledInterval,
    ObservedManipulation, PathSource, file_name_codes, ground_truth, ground_truth_frames,
    intended_path,
};
pub use identity::{
    IDENTITY_METADATA, IdentityHasher, RecordingId, compute_identity, identity, stored_identity,
};
pub use model::{
    ClothInfo, Controller, Frame, GRASP_POINT_NAMES, GRASP_POINTS, GraspPointDef, GraspPointKind,
    GraspPointState, Header, Holder, LEFT, Opaque, RIGHT, SCHEMA_VERSION, TaskInfo, UpAxis,
    grid_grasp_points, seconds_to_ns, writer_version,
};
pub use recording::{
    Format, FrameSource, Recording, RecordingWriter, open, read, special_file_kind, write,
};
pub use registry::{
    Edge, GraspType, GraspTypes, Label, Labels, Registry, RegistryFiles, Sequence, Signature,
    StateGraph,
};
pub use segment::{
    Cleaned, CleaningOptions, Correction, CorrectionReason, Interval, Manipulation, Segmenter,
};
pub use xml::{ReadMode, ReadOptions, WriteSummary, XmlReader, XmlWriter};
/// Layout profiles for positional XML (`docs/format-xml.md`, "Layout profiles").
pub mod layout {
    pub use crate::xml::{
        ChildPath, ControllerPlace, Controllers, Document, GraspPointPlaces, GraspedFlags,
        LAYOUT_VERSION, Layout, Scalar, Step, Time, Vector, Vertices,
    };
    pub use crate::xml::{GUESS_FRAMES, LayoutGuess, guess_layout};
}
pub use xml::Layout;
