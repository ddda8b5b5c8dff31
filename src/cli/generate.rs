//! `clothtool generate --out DIR`: human-like demonstrations of every sequence of the state
//! graph, one recording each, with a manifest and a summary (`clothtool::generate`).

use std::path::PathBuf;

use anyhow::Context as _;
use clothtool::generate::{self, GenerateOptions};

use super::convert::FormatArg;
use super::graph::RegistryArgs;
use super::{Context, Outcome, print};

/// Most demonstrations one run may make.
pub const MAX_DEMOS: u32 = 100_000;

#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Output directory (created if missing). Recordings `NN_<codes>_RR.xml` and
    /// `manifest.csv`; files already there are kept and not made again (resume).
    #[arg(long)]
    pub out: PathBuf,
    /// Demonstrations of every sequence.
    #[arg(long, default_value_t = 3)]
    pub reps: u32,
    /// Extra demonstrations, spread over the sequences made with point grasps only.
    #[arg(long, default_value_t = 66)]
    pub extra: u32,
    /// Seed of every random draw (same seed, same files, for any --threads).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Recording format.
    #[arg(long, value_enum, default_value = "xml")]
    pub format: FormatArg,
    /// The paper's randomised set: the cloth at a random position and yaw on the table,
    /// `--count` demonstrations of sequences drawn at random (instead of --reps/--extra).
    #[arg(long)]
    pub randomize_pose: bool,
    /// Demonstrations of the randomised set.
    #[arg(long, default_value_t = 81, requires = "randomize_pose")]
    pub count: u32,
    /// Scene (built-in name or TOML file; the napkin by default).
    #[arg(long, default_value = "napkin")]
    pub scene: String,
    /// Recording rate, Hz.
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

pub fn run(ctx: &Context, args: GenerateArgs) -> anyhow::Result<Outcome> {
    let registry = args.registry.load()?;
    let total = if args.randomize_pose {
        u64::from(args.count)
    } else {
        u64::from(args.reps) * registry.sequences().len() as u64 + u64::from(args.extra)
    };
    anyhow::ensure!(
        total <= u64::from(MAX_DEMOS),
        "{total} demonstrations, over the limit of {MAX_DEMOS} per run"
    );
    anyhow::ensure!(
        args.rate.is_finite() && args.rate > 0.0,
        "--rate {}: must be a positive number of Hz",
        args.rate
    );
    let opts = GenerateOptions {
        reps: args.reps,
        extra: args.extra,
        seed: args.seed,
        format: args.format.into(),
        randomize_pose: args.randomize_pose.then_some(args.count),
        rate_hz: args.rate,
    };
    let scene = clothtool::episode::load_scene(&args.scene)?;
    let specs = generate::plan(&registry, &opts)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let pb = super::bar(ctx, specs.len() as u64, "demonstrations");
    let reports = generate::run_all(&scene, &specs, &registry, &opts, &args.out, &|| pb.inc(1));
    pb.finish_and_clear();
    let manifest = args.out.join("manifest.csv");
    write_atomically(
        &manifest,
        &generate::manifest(&specs, &reports, opts.format),
    )?;
    let mut text = generate::summary(&reports);
    text.push_str(&format!(
        "wrote {} recordings and {} to {}\n",
        reports
            .iter()
            .filter(|r| !r.skipped && r.error.is_none())
            .count(),
        manifest.display(),
        args.out.display()
    ));
    print(&text)?;
    Ok(if reports.iter().any(|r| r.error.is_some()) {
        Outcome::Warnings
    } else {
        Outcome::Success
    })
}

/// Writes `text` to `path` atomically (`dataset::AtomicFile`).
pub(super) fn write_atomically(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    use std::io::Write as _;
    let mut f = dataset::AtomicFile::create(path)
        .with_context(|| format!("creating {}", path.display()))?;
    f.write_all(text.as_bytes())
        .with_context(|| format!("writing {}", path.display()))?;
    f.commit()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
