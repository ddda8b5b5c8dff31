//! `clothtool simulate`: simulate a scene, optionally driven by a controller trace, and
//! record it.

use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::episode::{
    self, BuiltinDemo, EpisodeConfig, OutputFormat, PipelineError, TraceFormat, load_scene,
};
use dataset::TaskInfo;

use super::{Context, Outcome, bar, print};

/// Scripted traces built into the tool.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BuiltinTrace {
    /// One hand folds corner c0 onto the cloth centre (grasp type PP_c, FL -> FO_1C).
    CornerFold,
    /// Two hands fold edge c0-c1 onto the opposite edge (grasp type PP_cc, FL -> FO_H).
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
    /// Controller trace: CSV for a `.csv` file, JSON Lines otherwise (docs/format-trace.md).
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
    /// Also write the driving trace (e.g. a built-in one) to this file (CSV for `.csv`,
    /// JSON Lines otherwise).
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
    /// Warn when the peak edge strain of the episode is above this fraction.
    #[arg(long, default_value_t = DEFAULT_STRAIN_LIMIT)]
    pub strain_limit: f32,
    /// Where a built-in trace's sequence code and path come from.
    #[command(flatten)]
    pub registry: super::graph::RegistryArgs,
}

/// Default of `--strain-limit`: 10 % (issue 10's bar for a cloth that folds like cloth).
pub const DEFAULT_STRAIN_LIMIT: f32 = 0.10;

/// Physics checks of a finished episode, measured on its last recorded frames.
#[derive(Debug, Clone, PartialEq)]
pub struct EndCheck {
    /// Mesh edges passing through a triangle they do not touch, at the last frame.
    pub crossings: u32,
    /// Fastest particle's mean speed over the last frame interval, m/s (`None` with a
    /// single frame).
    pub final_speed: Option<f32>,
    /// Largest edge strain over all solver steps.
    pub peak_strain: f32,
    /// The `--strain-limit` in force.
    pub strain_limit: f32,
}

/// Reads the recording back and measures its last frame against the scene's mesh.
fn end_check(
    mesh: &cloth_sim::ClothMesh,
    out: &std::path::Path,
    peak_strain: f32,
    strain_limit: f32,
) -> anyhow::Result<EndCheck> {
    let reading = || format!("reading back {}", out.display());
    let mut frames = dataset::open(out, &dataset::ReadOptions::default()).with_context(reading)?;
    let (mut prev, mut last): (Option<dataset::Frame>, Option<dataset::Frame>) = (None, None);
    for frame in frames.by_ref() {
        prev = last.replace(frame.with_context(reading)?);
    }
    let last = last.with_context(|| format!("{} has no frames", out.display()))?;
    anyhow::ensure!(
        last.positions.len() == mesh.particle_count(),
        "{}: frame {} has {} particles, the scene's cloth {}",
        out.display(),
        last.index,
        last.positions.len(),
        mesh.particle_count()
    );
    let final_speed = prev.filter(|p| p.t_ns < last.t_ns).map(|p| {
        let dt = (last.t_ns - p.t_ns) as f32 * 1e-9;
        let v: Vec<[f32; 3]> = p
            .positions
            .iter()
            .zip(&last.positions)
            .map(|(a, b)| std::array::from_fn(|k| (b[k] - a[k]) / dt))
            .collect();
        cloth_sim::fastest_particle(&v).map_or(0.0, |(_, s)| s)
    });
    Ok(EndCheck {
        crossings: cloth_sim::count_crossings(mesh, &last.positions).count,
        final_speed,
        peak_strain,
        strain_limit,
    })
}

/// The end-of-run report line (stdout) and the warnings (stderr), one per problem.
pub fn render_end_check(c: &EndCheck) -> (String, Vec<String>) {
    let speed = match c.final_speed {
        Some(v) => format!(", fastest particle {:.1} mm/s", 1e3 * v),
        None => String::new(),
    };
    let line = format!(
        "  at the end: {} self-intersections (edges through triangles){speed}; peak strain {:.2} %\n",
        c.crossings,
        100.0 * c.peak_strain
    );
    let mut warnings = Vec::new();
    if c.crossings > 0 {
        warnings.push(format!(
            "the cloth intersects itself at the end: {} mesh edges pass through triangles",
            c.crossings
        ));
    }
    if c.peak_strain > c.strain_limit {
        warnings.push(format!(
            "peak strain {:.2} % is above the {:.2} % limit (--strain-limit)",
            100.0 * c.peak_strain,
            100.0 * c.strain_limit
        ));
    }
    (line, warnings)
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
    for (name, p) in [
        ("--labels", &args.registry.labels),
        ("--grasp-types", &args.registry.grasp_types),
        ("--graph", &args.registry.graph),
    ] {
        if let Some(p) = p {
            inputs.push(Role::new(name, p));
        }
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
            let trace = TraceFormat::from_path(path)
                .read(std::io::BufReader::new(file))
                .with_context(|| format!("reading trace {}", path.display()))?;
            let tag = ("trace".to_owned(), path.display().to_string());
            (Some(trace), (String::new(), Vec::new(), tag))
        }
        (None, Some(b)) => {
            let (demo, name) = match b {
                BuiltinTrace::CornerFold => (BuiltinDemo::CornerFold, "corner-fold"),
                BuiltinTrace::HalfFold => (BuiltinDemo::HalfFold, "half-fold"),
            };
            let (code, path) = demo.task(&args.registry.load()?)?;
            let tag = ("trace".to_owned(), format!("builtin {name}"));
            (Some(demo.trace(&scene)), (code, path, tag))
        }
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
        TraceFormat::from_path(out)
            .write(trace, &mut file)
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
    let check = end_check(
        &scene.mesh,
        &args.out,
        summary.max_strain,
        args.strain_limit,
    )?;
    let (line, warnings) = render_end_check(&check);
    print(&(episode::render_summary(&args.out, &summary) + &line))?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    Ok(Outcome::Success)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn end_check_warns_about_crossings_and_strain() {
        let mut c = EndCheck {
            crossings: 0,
            final_speed: Some(0.001),
            peak_strain: 0.03,
            strain_limit: DEFAULT_STRAIN_LIMIT,
        };
        let (line, warnings) = render_end_check(&c);
        assert_eq!(
            line,
            "  at the end: 0 self-intersections (edges through triangles), fastest particle 1.0 mm/s; peak strain 3.00 %\n"
        );
        assert!(warnings.is_empty());
        c.crossings = 45;
        c.peak_strain = 0.376;
        let (_, warnings) = render_end_check(&c);
        assert_eq!(
            warnings,
            [
                "the cloth intersects itself at the end: 45 mesh edges pass through triangles",
                "peak strain 37.60 % is above the 10.00 % limit (--strain-limit)"
            ]
        );
    }
}
