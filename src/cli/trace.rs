//! `clothtool trace extract REC -o TRACE`: the controllers of a recording as a trace.

use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::trace::{ExtractOptions, trace_from_recording};
use vr_io::{PinchMode, TraceFormat};

use super::args::ModeArg;
use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct TraceArgs {
    #[command(subcommand)]
    pub command: TraceCommand,
}

/// Pinch mode of a hand (recordings do not store it).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Default)]
pub enum PinchArg {
    /// Nearest particle.
    #[default]
    Point,
    /// Particles along the controller x-axis.
    Line,
}

impl From<PinchArg> for PinchMode {
    fn from(p: PinchArg) -> Self {
        match p {
            PinchArg::Point => PinchMode::Point,
            PinchArg::Line => PinchMode::Line,
        }
    }
}

#[derive(Debug, clap::Subcommand)]
pub enum TraceCommand {
    /// Write the controllers of a recording as a controller trace, one sample per frame,
    /// to simulate it again (`simulate --trace`). Identical frames need a recording of
    /// every solver step (`simulate --rate 60`).
    Extract {
        /// A recording (.xml or .mcap).
        recording: PathBuf,
        /// Output trace: CSV for `.csv`, JSON Lines otherwise (written atomically).
        #[arg(long, short)]
        out: PathBuf,
        /// Pinch mode of the left hand.
        #[arg(long, value_enum, default_value_t)]
        left_mode: PinchArg,
        /// Pinch mode of the right hand.
        #[arg(long, value_enum, default_value_t)]
        right_mode: PinchArg,
        /// How to read XML files.
        #[arg(long, value_enum, default_value_t)]
        mode: ModeArg,
        /// Layout profile for a positional XML file.
        #[arg(long, value_name = "FILE")]
        layout: Option<PathBuf>,
    },
}

pub fn run(_ctx: &Context, args: TraceArgs) -> anyhow::Result<Outcome> {
    match args.command {
        TraceCommand::Extract {
            recording,
            out,
            left_mode,
            right_mode,
            mode,
            layout,
        } => {
            use clothtool::guard::{Role, check_outputs};
            let mut inputs = vec![Role::new("RECORDING", &recording)];
            if let Some(l) = &layout {
                inputs.push(Role::new("--layout", l));
            }
            check_outputs(&inputs, &[Role::new("--out", &out)])?;
            let read = super::args::read_options(mode, layout.as_deref())?;
            let opts = ExtractOptions {
                modes: [left_mode.into(), right_mode.into()],
            };
            let trace = trace_from_recording(&recording, &read, &opts)
                .with_context(|| format!("reading {}", recording.display()))?;
            let format = TraceFormat::from_path(&out);
            let mut file = dataset::AtomicFile::create(&out)
                .with_context(|| format!("creating {}", out.display()))?;
            format
                .write(&trace, &mut file)
                .with_context(|| format!("writing {}", out.display()))?;
            file.commit()
                .with_context(|| format!("writing {}", out.display()))?;
            print(&render_extract(&out, format, &trace))?;
            Ok(Outcome::Success)
        }
    }
}

/// One line: what was written, with the grasps the triggers make (vr-io's hysteresis
/// with its default thresholds, the solver's).
pub fn render_extract(out: &std::path::Path, format: TraceFormat, trace: &vr_io::Trace) -> String {
    let opts = vr_io::GraspEventOptions::default();
    let events = vr_io::grasp_events(trace, &opts);
    let grasps = |hand: usize| {
        events
            .iter()
            .filter(|e| e.hand == hand && e.kind == vr_io::GraspEventKind::Close)
            .count()
    };
    format!(
        "wrote {} ({}): {} samples, {:.2} s; grasps: left {}, right {} (trigger above {}, release below {})\n",
        out.display(),
        format.as_str(),
        trace.samples().len(),
        trace.duration_s(),
        grasps(0),
        grasps(1),
        opts.close_above,
        opts.open_below,
    )
}
