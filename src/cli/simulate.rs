//! `clothtool simulate`: simulate a scene, optionally driven by a controller trace, and
//! record it.

use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::episode::{
    self, EpisodeConfig, OutputFormat, PipelineError, Trace, corner_fold_trace, half_fold_trace,
    load_scene,
};
use dataset::TaskInfo;

use super::{Context, Outcome, bar, print};

/// Scripted traces built into the tool.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BuiltinTrace {
    /// One hand folds corner c0 onto the cloth centre (FL -> FO_1C, grasp code 1PC).
    CornerFold,
    /// Two hands fold edge c0-c1 onto the opposite edge (FL -> FO_H, grasp code 2PC).
    HalfFold,
}

/// Recording file format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FormatArg {
    /// XML format v1.
    Xml,
    /// MCAP.
    Mcap,
}

/// Arguments of `clothtool simulate` (`--threads` is the global option).
#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Controller trace (JSON Lines, see docs/format-trace.md).
    #[arg(long, conflicts_with = "builtin")]
    pub trace: Option<PathBuf>,
    /// A scripted trace instead of a file.
    #[arg(long, value_enum)]
    pub builtin: Option<BuiltinTrace>,
    /// Built-in scene (napkin, tablecloth, drop) or a TOML scene file.
    #[arg(long, default_value = "napkin")]
    pub scene: String,
    /// Output recording.
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the driving trace (e.g. a built-in one) as JSON Lines to this file.
    #[arg(long)]
    pub save_trace: Option<PathBuf>,
    /// Output format (default: from the --out extension, else xml).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Recording rate, Hz.
    #[arg(long, default_value_t = 10.0, value_parser = super::limits::rate_hz)]
    pub rate: f64,
    /// Episode length, s (default: the trace's length, or 5 s without a trace; at most
    /// 3600 s).
    #[arg(long, value_parser = super::limits::duration_s)]
    pub duration: Option<f64>,
    /// Randomise the cloth's position (±--max-offset m) and yaw on the table.
    #[arg(long)]
    pub seed: Option<u64>,
    /// Largest x/y offset of a randomised cloth, m.
    #[arg(long, default_value_t = 0.15, requires = "seed", value_parser = super::limits::offset_m)]
    pub max_offset: f32,
    /// Solver substeps per frame (overrides the scene; 1..=1000).
    #[arg(long, value_parser = super::limits::solver_passes)]
    pub substeps: Option<u32>,
    /// Solver iterations per substep (overrides the scene; 1..=1000).
    #[arg(long, value_parser = super::limits::solver_passes)]
    pub iterations: Option<u32>,
    /// Manipulation sequence code for the header (default: the built-in trace's).
    #[arg(long)]
    pub sequence: Option<String>,
    /// Intended label path, comma separated, e.g. FL,FO_1C (default: the built-in trace's).
    #[arg(long, value_delimiter = ',')]
    pub path: Option<Vec<String>>,
    /// Repetition index for the header.
    #[arg(long, default_value_t = 0)]
    pub repetition: u32,
    /// A `key=value` tag for the header (repeatable).
    #[arg(long = "tag", value_parser = parse_tag)]
    pub tags: Vec<(String, String)>,
}

/// The output guard: `--out` and `--save-trace` are neither the trace nor the scene file,
/// nor each other.
fn check_paths(args: &SimulateArgs) -> anyhow::Result<()> {
    use clothtool::guard::{Role, check_outputs};
    let scene = std::path::Path::new(&args.scene);
    let mut inputs = Vec::new();
    if let Some(t) = &args.trace {
        inputs.push(Role::new("--trace", t));
    }
    if episode::builtin_scene(&args.scene).is_none() {
        inputs.push(Role::new("--scene", scene));
    }
    let mut outputs = vec![Role::new("--out", &args.out)];
    if let Some(s) = &args.save_trace {
        outputs.push(Role::new("--save-trace", s));
    }
    Ok(check_outputs(&inputs, &outputs)?)
}

fn parse_tag(s: &str) -> Result<(String, String), String> {
    match s.split_once('=') {
        Some((k, v)) if !k.is_empty() => Ok((k.to_owned(), v.to_owned())),
        _ => Err(format!("expected key=value, found `{s}`")),
    }
}

pub fn run(ctx: &Context, args: SimulateArgs) -> anyhow::Result<Outcome> {
    check_paths(&args)?;
    let named = load_scene(&args.scene).with_context(|| format!("loading scene {}", args.scene))?;
    let mut scene = named.scene;
    if let Some(seed) = args.seed {
        scene = scene.randomized(seed, args.max_offset);
    }
    if let Some(s) = args.substeps {
        scene.params.substeps = s;
    }
    if let Some(i) = args.iterations {
        scene.params.iterations = i;
    }
    let (trace, defaults) = match (&args.trace, args.builtin) {
        (Some(path), _) => {
            let file = std::fs::File::open(path)
                .with_context(|| format!("opening trace {}", path.display()))?;
            let trace = Trace::parse(std::io::BufReader::new(file))
                .with_context(|| format!("reading trace {}", path.display()))?;
            let tag = ("trace".to_owned(), path.display().to_string());
            (Some(trace), (String::new(), Vec::new(), tag))
        }
        (None, Some(BuiltinTrace::CornerFold)) => (
            Some(corner_fold_trace(&scene)),
            (
                "1PC".to_owned(),
                vec!["FL".to_owned(), "FO_1C".to_owned()],
                ("trace".to_owned(), "builtin corner-fold".to_owned()),
            ),
        ),
        (None, Some(BuiltinTrace::HalfFold)) => (
            Some(half_fold_trace(&scene)),
            (
                "2PC".to_owned(),
                vec!["FL".to_owned(), "FO_H".to_owned()],
                ("trace".to_owned(), "builtin half-fold".to_owned()),
            ),
        ),
        (None, None) => (
            None,
            (
                String::new(),
                Vec::new(),
                ("trace".to_owned(), "none".to_owned()),
            ),
        ),
    };
    if let (Some(out), Some(trace)) = (&args.save_trace, &trace) {
        let mut file = dataset::AtomicFile::create(out)
            .with_context(|| format!("creating {}", out.display()))?;
        trace
            .write(&mut file)
            .with_context(|| format!("writing trace {}", out.display()))?;
        file.commit()
            .with_context(|| format!("writing trace {}", out.display()))?;
    }
    let (seq, path, source_tag) = defaults;
    let mut tags = vec![
        ("source".to_owned(), "clothtool simulate".to_owned()),
        ("scene".to_owned(), args.scene.clone()),
        source_tag,
    ];
    tags.extend(args.tags.iter().cloned());
    let format = match args.format {
        Some(FormatArg::Xml) => OutputFormat::Xml,
        Some(FormatArg::Mcap) => OutputFormat::Mcap,
        None => match dataset::Format::from_path(&args.out) {
            Ok(dataset::Format::Mcap) => OutputFormat::Mcap,
            _ => OutputFormat::Xml,
        },
    };
    let cfg = EpisodeConfig {
        rate_hz: args.rate,
        duration_s: args.duration,
        cloth_name: named.name,
        task: TaskInfo {
            sequence: args.sequence.clone().unwrap_or(seq),
            path: args.path.clone().unwrap_or(path),
            repetition: args.repetition,
            seed: args.seed,
            tags,
        },
        format,
    };
    let pb = bar(ctx, 1000, "simulating");
    let mut progress = |done: u64, total: u64| {
        if done == 1 {
            pb.set_length(total);
        }
        pb.set_position(done);
    };
    let result = episode::run_episode(&scene, trace.as_ref(), &cfg, &args.out, &mut progress);
    pb.finish_and_clear();
    let summary = match result {
        Ok(s) => s,
        Err(e @ PipelineError::Diverged { .. }) => {
            return Err(anyhow::Error::new(e).context(format!(
                "simulating {} (nothing was written to {})",
                args.scene,
                args.out.display()
            )));
        }
        Err(e) => {
            return Err(anyhow::Error::new(e).context(format!("writing {}", args.out.display())));
        }
    };
    print(&episode::render_summary(&args.out, &summary))?;
    Ok(Outcome::Success)
}
