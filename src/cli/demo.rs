//! `clothtool demo`: the main job on built-in defaults.
//!
//! Today: a procedurally animated corner fold of the reference napkin, written with the
//! real XML writer, then read back and validated with the real reader.

use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::inspect;
use clothtool::procedural::{CornerFoldParams, corner_fold};
use dataset::{ReadOptions, XmlWriter};

use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder (created if missing).
    #[arg(long, default_value = "clothtool-demo")]
    pub out: PathBuf,
}

pub fn run(_ctx: &Context, args: DemoArgs) -> anyhow::Result<Outcome> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating output folder {}", args.out.display()))?;
    let rec = corner_fold(&CornerFoldParams::default());
    let path = args.out.join("corner_fold.xml");
    let mut w = XmlWriter::create(&path, &rec.header)
        .with_context(|| format!("writing {}", path.display()))?;
    for f in &rec.frames {
        w.write_frame(f)?;
    }
    let summary = w.finish()?;
    let check = inspect::inspect(&path, &ReadOptions::default(), 10, |_| {});
    if let Some(e) = check.problems.first() {
        anyhow::bail!("the demo recording does not read back: {e}");
    }
    let mut text = format!(
        "wrote {} ({} frames, {} bytes)\n\n",
        path.display(),
        summary.frames,
        summary.bytes
    );
    text.push_str(&super::info::render_text(std::slice::from_ref(&check)));
    text.push_str(&format!(
        "next: clothtool info {0}\n      clothtool validate {1}\n",
        path.display(),
        args.out.display()
    ));
    print(&text)?;
    Ok(Outcome::Success)
}
