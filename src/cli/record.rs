//! `clothtool record`: live controller input (SteamVR through OpenVR, or a trace played
//! back) polled into a trace, optionally simulated into a recording afterwards.

use std::ffi::OsString;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context as _;
use clap::Parser as _;
use clothtool::record::{RecordSummary, record_trace};
use vr_io::live::{LiveInput, Pacing, RecordOptions, ScriptedInput, StopReason, TrackerId};
use vr_io::pose::{self, Calibration, RigidTransform, TrackerMount};

use super::{Context, Outcome, print};

/// Arguments of `clothtool record`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["openvr", "replay"])))]
pub struct RecordArgs {
    /// Read the controllers from SteamVR (OpenVR). Needs a binary built with
    /// `--features openvr` and SteamVR running.
    #[arg(long)]
    pub openvr: bool,
    /// Play a trace back as live input instead, one sample per poll (a rehearsal without
    /// a headset; the trace is taken as already in the table frame).
    #[arg(long, value_name = "TRACE")]
    pub replay: Option<PathBuf>,
    /// Output trace (CSV for `.csv`, JSON Lines otherwise), written atomically when the
    /// recording ends: at --duration, on Ctrl-C, or when SteamVR quits.
    #[arg(long)]
    pub out: PathBuf,
    /// Afterwards, simulate the trace in --scene and record it to this file, as
    /// `clothtool simulate --trace OUT --out REC` does.
    #[arg(long, value_name = "REC")]
    pub simulate: Option<PathBuf>,
    /// Scene of --simulate: built-in (napkin, tablecloth, drop) or a TOML scene file.
    #[arg(long, default_value = "napkin", requires = "simulate")]
    pub scene: String,
    /// Polling rate, Hz (above 0, at most 1000).
    #[arg(long, default_value_t = 90.0, value_parser = rate_hz)]
    pub rate: f64,
    /// Stop after this many seconds (default: until Ctrl-C; at most 3600).
    #[arg(long, value_parser = super::limits::duration_s)]
    pub duration: Option<f64>,
    /// Calibrate the table frame from this tracker (serial number such as LHR-1A2B3C4D,
    /// or device index), read once before recording starts.
    #[arg(long, value_name = "SERIAL|INDEX", conflicts_with = "replay")]
    pub calibrate_tracker: Option<String>,
    /// Where the calibration tracker's origin is in the table frame, m (`X,Y,Z`; the table
    /// top is z = 0).
    #[arg(long, value_name = "X,Y,Z", default_value = "0,0,0", value_parser = point_m, requires = "calibrate_tracker")]
    pub tracker_at: [f32; 3],
    /// The calibration tracker's heading on the table, degrees about z: 0 when its forward
    /// axis (-z in SteamVR's convention) points along the table's +y.
    #[arg(long, value_name = "DEG", default_value_t = 0.0, allow_hyphen_values = true, value_parser = yaw_deg, requires = "calibrate_tracker")]
    pub tracker_yaw: f32,
    /// Without a tracker: the height of the table top above SteamVR's floor, m (the table
    /// frame is then SteamVR's standing frame turned z up, moved down by this).
    #[arg(long, value_name = "M", default_value_t = 0.75, value_parser = height_m, conflicts_with = "calibrate_tracker")]
    pub table_height: f32,
}

/// Raised by the first Ctrl-C while a recording runs (see [`interrupt`]).
static STOP: AtomicBool = AtomicBool::new(false);
/// Whether a recording is polling, so that Ctrl-C should stop it instead of exiting.
static RECORDING: AtomicBool = AtomicBool::new(false);

/// The Ctrl-C hook of `main`: while a recording runs, the first Ctrl-C stops it (the trace
/// so far is then written) and this returns `true`; otherwise, and on a second Ctrl-C, it
/// returns `false` and `main` removes the temporaries and exits.
pub fn interrupt() -> bool {
    if RECORDING.load(Ordering::SeqCst) && !STOP.swap(true, Ordering::SeqCst) {
        eprintln!("stopping: writing the trace recorded so far (Ctrl-C again to abandon it)");
        return true;
    }
    false
}

fn rate_hz(s: &str) -> Result<f64, String> {
    let v: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected a rate in Hz, found `{s}`"))?;
    if !(v.is_finite() && v > 0.0 && v <= vr_io::live::MAX_RECORD_RATE_HZ) {
        return Err(format!(
            "must be above 0 and at most {} Hz",
            vr_io::live::MAX_RECORD_RATE_HZ
        ));
    }
    Ok(v)
}

fn finite(s: &str, what: &str, max_abs: f32) -> Result<f32, String> {
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("expected {what}, found `{s}`"))?;
    if !(v.is_finite() && v.abs() <= max_abs) {
        return Err(format!(
            "{what} must be finite and at most {max_abs} in size"
        ));
    }
    Ok(v)
}

fn point_m(s: &str) -> Result<[f32; 3], String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 3 {
        return Err(format!("expected X,Y,Z in metres, found `{s}`"));
    }
    let mut p = [0.0; 3];
    for (v, part) in p.iter_mut().zip(parts) {
        *v = finite(part, "a coordinate in metres", 100.0)?;
    }
    Ok(p)
}

fn yaw_deg(s: &str) -> Result<f32, String> {
    finite(s, "an angle in degrees", 360.0)
}

fn height_m(s: &str) -> Result<f32, String> {
    finite(s, "a height in metres", 10.0)
}

/// The live input of `--openvr`.
#[cfg(feature = "openvr")]
fn openvr_input() -> anyhow::Result<Box<dyn LiveInput>> {
    let input = vr_io::OpenVrInput::new().context("--openvr")?;
    Ok(Box::new(input))
}

/// `--openvr` in a binary built without the feature.
#[cfg(not(feature = "openvr"))]
fn openvr_input() -> anyhow::Result<Box<dyn LiveInput>> {
    anyhow::bail!(
        "--openvr: this clothtool was built without the `openvr` feature; rebuild it with \
         `cargo build --release --features openvr` (needs cmake, g++ and libclang-dev; see \
         docs/openvr.md) and run it with SteamVR running"
    )
}

/// The table calibration: from a tracker on its mount, or SteamVR's floor frame moved
/// down to the table top.
fn calibration(input: &mut dyn LiveInput, args: &RecordArgs) -> anyhow::Result<Calibration> {
    let up = input.up();
    if args.replay.is_some() {
        // A replayed trace is already in the table frame.
        return Ok(Calibration::default());
    }
    let Some(id) = &args.calibrate_tracker else {
        return Ok(Calibration {
            up,
            to_table: RigidTransform::new([0.0, 0.0, -args.table_height], pose::IDENTITY),
        });
    };
    let id = TrackerId::parse(id);
    let (p, q) = input
        .tracker_pose(&id)
        .with_context(|| format!("--calibrate-tracker {id}"))?;
    // The tracker's own axes follow the tracking system's convention (y up, -z forward
    // for OpenVR): lying flat and facing +y, its orientation in the table frame is that
    // axis change, then the heading.
    let flat = Calibration {
        up,
        to_table: RigidTransform::identity(),
    }
    .orientation(pose::IDENTITY);
    let mount = TrackerMount {
        position: args.tracker_at,
        orientation: pose::multiply(
            pose::axis_angle([0.0, 0.0, 1.0], args.tracker_yaw.to_radians()),
            flat,
        ),
        level: true,
    };
    let c = Calibration::from_tracker(up, p, q, &mount);
    eprintln!(
        "calibrated from tracker {id}: tracker at {:?} m in the tracking frame is {:?} m on the table",
        p, mount.position
    );
    Ok(c)
}

fn check_paths(args: &RecordArgs) -> anyhow::Result<()> {
    use clothtool::guard::{Role, check_outputs};
    let scene = std::path::Path::new(&args.scene);
    let mut inputs = Vec::new();
    if let Some(r) = &args.replay {
        inputs.push(Role::new("--replay", r));
    }
    if args.simulate.is_some() && clothtool::episode::builtin_scene(&args.scene).is_none() {
        inputs.push(Role::new("--scene", scene));
    }
    let mut outputs = vec![Role::new("--out", &args.out)];
    if let Some(s) = &args.simulate {
        outputs.push(Role::new("--simulate", s));
    }
    Ok(check_outputs(&inputs, &outputs)?)
}

/// The summary line of a finished recording.
pub fn render_summary(out: &std::path::Path, s: &RecordSummary) -> String {
    let why = match s.stop {
        StopReason::Duration => "--duration reached",
        StopReason::Stopped => "stopped by Ctrl-C",
        StopReason::InputEnded => "the input ended",
        StopReason::Full => "the sample limit was reached",
    };
    let mut line = format!(
        "{}: {} samples, {:.3} s ({why})",
        out.display(),
        s.samples,
        s.duration_s
    );
    if s.repeated > 0 {
        line += &format!("; {} polls without a new pose dropped", s.repeated);
    }
    if s.late > 0 {
        line += &format!("; {} polls late", s.late);
    }
    if s.unsanitary > 0 {
        line += &format!("; {} invalid hand readings kept as untracked", s.unsanitary);
    }
    line + "\n"
}

pub fn run(ctx: &Context, args: RecordArgs) -> anyhow::Result<Outcome> {
    check_paths(&args)?;
    // Both inputs are polled on the wall clock: a replay plays at --rate samples a second.
    let mut input: Box<dyn LiveInput> = match &args.replay {
        Some(path) => {
            let file = std::fs::File::open(path)
                .with_context(|| format!("opening --replay {}", path.display()))?;
            let trace = vr_io::TraceFormat::from_path(path)
                .read(std::io::BufReader::new(file))
                .with_context(|| format!("reading --replay {}", path.display()))?;
            Box::new(ScriptedInput::new(trace))
        }
        None => openvr_input()?,
    };
    let calibration = calibration(input.as_mut(), &args)?;
    let opts = RecordOptions {
        rate_hz: args.rate,
        duration_s: args.duration,
        calibration,
        pacing: Pacing::RealTime,
    };
    eprintln!(
        "recording at {} Hz into {}{}; Ctrl-C stops and writes it",
        args.rate,
        args.out.display(),
        match args.duration {
            Some(d) => format!(" for {d} s"),
            None => String::new(),
        }
    );
    RECORDING.store(true, Ordering::SeqCst);
    let result = record_trace(input.as_mut(), opts, &STOP, &args.out);
    RECORDING.store(false, Ordering::SeqCst);
    drop(input);
    let summary = result.with_context(|| format!("recording --out {}", args.out.display()))?;
    print(&render_summary(&args.out, &summary))?;
    if let Some(rec) = &args.simulate {
        let mut argv: Vec<OsString> = vec!["simulate".into(), "--trace".into()];
        argv.push(args.out.clone().into());
        argv.extend([
            "--scene".into(),
            OsString::from(&args.scene),
            "--out".into(),
        ]);
        argv.push(rec.clone().into());
        let source = if args.openvr { "openvr" } else { "replay" };
        argv.extend([
            "--tag".into(),
            format!("input=clothtool record --{source}").into(),
        ]);
        let sim = SimulateCommand::try_parse_from(argv)
            .context("building the --simulate options")?
            .args;
        return super::simulate::run(ctx, sim).with_context(|| {
            format!(
                "--simulate {} (the trace {} is kept)",
                rec.display(),
                args.out.display()
            )
        });
    }
    Ok(Outcome::Success)
}

/// `clothtool simulate`'s options parsed from an argument list, so `--simulate` runs it
/// with its own defaults.
#[derive(clap::Parser)]
struct SimulateCommand {
    #[command(flatten)]
    args: super::simulate::SimulateArgs,
}
