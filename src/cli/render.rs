//! `clothtool render`: render a recording to an animated GIF or PNG frames.

use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::render::{RenderOptions, View, render_recording, render_summary};

use super::{Context, Outcome, bar, print};

/// Panels to draw.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ViewArg {
    /// Oblique and top views side by side.
    Both,
    /// Oblique perspective view.
    Oblique,
    /// Top view.
    Top,
}

/// Arguments of `clothtool render`.
#[derive(Debug, clap::Args)]
pub struct RenderArgs {
    /// Recording (.xml or .mcap).
    pub input: PathBuf,
    /// Output: `NAME.gif` for an animated GIF, `NAME.png` for one contact sheet of
    /// `--sheet-frames` frames spread evenly over the recording, anything else is a
    /// directory of PNG frames.
    #[arg(long)]
    pub out: PathBuf,
    /// Image size WIDTHxHEIGHT in pixels.
    #[arg(long, default_value = "640x360", value_parser = parse_size)]
    pub size: (u32, u32),
    /// Render every N-th frame.
    #[arg(long, default_value_t = 1, value_parser = super::limits::every)]
    pub every: u32,
    /// Panels to draw.
    #[arg(long, value_enum, default_value = "both")]
    pub view: ViewArg,
    /// Contact sheet (`--out NAME.png`): frames on it, the first, the last and the others
    /// evenly in between.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub sheet_frames: u32,
    /// Contact sheet: frames per row.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub sheet_columns: u32,
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("expected WIDTHxHEIGHT, found `{s}`"))?;
    let num = |v: &str| {
        let n = v
            .trim()
            .parse::<u32>()
            .map_err(|e| format!("`{v}` in `{s}`: {e}"))?;
        if !(16..=clothtool::render::MAX_SIDE).contains(&n) {
            return Err(format!(
                "`{v}` in `{s}`: each side must be in 16..={}",
                clothtool::render::MAX_SIDE
            ));
        }
        Ok(n)
    };
    Ok((num(w)?, num(h)?))
}

pub fn run(ctx: &Context, args: RenderArgs) -> anyhow::Result<Outcome> {
    clothtool::guard::check_outputs(
        &[clothtool::guard::Role::new("INPUT", &args.input)],
        &[clothtool::guard::Role::new("--out", &args.out)],
    )?;
    let opts = RenderOptions {
        width: args.size.0,
        height: args.size.1,
        every: args.every,
        view: match args.view {
            ViewArg::Both => View::Both,
            ViewArg::Oblique => View::Oblique,
            ViewArg::Top => View::Top,
        },
        sheet_frames: args.sheet_frames,
        sheet_columns: args.sheet_columns,
    };
    let pb = bar(ctx, 1000, "rendering");
    let mut progress = |done: u64, total: u64| {
        if done == 1 {
            pb.set_length(total);
        }
        pb.set_position(done);
    };
    let result = render_recording(&args.input, &args.out, &opts, &mut progress);
    pb.finish_and_clear();
    let summary = result.with_context(|| {
        format!(
            "rendering {} to {}",
            args.input.display(),
            args.out.display()
        )
    })?;
    print(&render_summary(&summary))?;
    Ok(Outcome::Success)
}
