//! `clothtool serve`: live demonstrations in a browser. One process runs the cloth solver
//! in real time on its own thread ([`Simulation`] behind a fixed-rate loop, decoupled from the
//! network), takes controller input from one controlling page over a WebSocket, streams
//! the cloth state to every page as binary frames ([`protocol`], `docs/serve.md`), and
//! records takes (trace + recording, [`take`]). The page, embedded in the binary
//! ([`web`]), renders the table, cloth, controllers and grasp points with WebGL2 and
//! drives the session from a mouse (desktop mode) or a WebXR headset.
//!
//! The physics is the caller's: the `clothtool` library implements [`Simulation`] on its
//! scenes and solver, so this crate depends only on the leaf crates `dataset` and `vr-io`.
//!
//! ```
//! use serve::protocol::{ClientMessage, parse_client_message};
//!
//! let msg = parse_client_message(r#"{"type":"record","on":true}"#)?;
//! assert_eq!(msg, ClientMessage::Record(true));
//! let bad = parse_client_message(r#"{"type":"input","seq":1,"hands":[
//!     {"pos":[0,0,0.1],"rot":[0,0,0,2],"trigger":0},
//!     {"pos":[0,0,0.1],"rot":[0,0,0,1],"trigger":0}]}"#).unwrap_err();
//! assert_eq!(bad.code, "invalid");
//! # Ok::<(), serve::protocol::MessageError>(())
//! ```

pub mod protocol;
mod server;
mod session;
pub mod take;
pub mod web;

pub use server::{MAX_TRANSPORT_BYTES, ServeError, ServeOptions, Server};
pub use session::{SessionOptions, Simulation, StepTimes, stem_repetition};
