//! `clothtool demo`: the main job on built-in defaults.
//!
//! Simulates a human-like corner fold of the reference napkin (one controller grasps a
//! corner, carries it over the fold line, releases), records it at 10 Hz through the
//! real writer, reads it back and validates every frame, converts it to MCAP, extracts
//! the 28 dGLI coordinates of every frame and renders an animated GIF.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clothtool::episode::{self, EpisodeConfig};
use clothtool::features::{self, ExtractOptions};
use clothtool::inspect;
use clothtool::render::{self, RenderOptions};
use dataset::{ReadOptions, TaskInfo};

use super::{Context, Outcome, print};

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Output folder (created if missing; existing demo files in it are replaced).
    #[arg(long, default_value = "clothtool-demo")]
    pub out: PathBuf,
    /// Random seed for the cloth's placement on the table (0 = centred, no yaw).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Skip the GIF (the slowest step).
    #[arg(long)]
    pub no_render: bool,
}

/// One line of the demo's report.
struct Step {
    what: &'static str,
    path: PathBuf,
    detail: String,
}

pub fn run(ctx: &Context, args: DemoArgs) -> anyhow::Result<Outcome> {
    let dir = &args.out;
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output folder {}", dir.display()))?;
    let mut steps = Vec::new();

    // 1. Simulate and record.
    let named = episode::builtin_scene("napkin").expect("napkin is a built-in scene");
    let scene = if args.seed == 0 {
        named.scene
    } else {
        named.scene.randomized(args.seed, 0.1)
    };
    let demo = episode::BuiltinDemo::CornerFold;
    let trace = demo.trace(&scene);
    let (sequence, path) = demo.task(&dataset::Registry::builtin()?)?;
    let cfg = EpisodeConfig {
        task: TaskInfo {
            sequence,
            path,
            repetition: 0,
            seed: Some(args.seed),
            tags: vec![(
                "source".into(),
                "clothtool demo: simulated corner fold".into(),
            )],
        },
        ..EpisodeConfig::default()
    };
    let xml = dir.join("corner_fold.xml");
    let total = (trace.duration_s() * 60.0).ceil() as u64;
    let pb = super::bar(ctx, total, "simulating");
    let sim = episode::run_episode(&scene, Some(&trace), &cfg, &xml, &mut |done, _| {
        pb.set_position(done)
    })
    .with_context(|| format!("simulating the corner fold into {}", xml.display()))?;
    pb.finish_and_clear();
    steps.push(Step {
        what: "recording (XML)",
        path: xml.clone(),
        detail: format!(
            "{} frames, {:.1} s simulated in {:.2} s wall time, max strain {:.1} %",
            sim.frames,
            sim.duration_s,
            sim.wall_time_s,
            100.0 * sim.max_strain
        ),
    });

    // 2. Read back and validate every frame with the real reader.
    let check = inspect::inspect(&xml, &ReadOptions::default(), 10, |_| {});
    if let Some(e) = check.problems.first() {
        anyhow::bail!("the demo recording does not validate: {e}");
    }

    // 3. MCAP for Foxglove.
    let mcap = dir.join("corner_fold.mcap");
    let rec = dataset::read(&xml, &ReadOptions::default())
        .with_context(|| format!("reading {}", xml.display()))?;
    let written =
        dataset::write(&mcap, &rec).with_context(|| format!("writing {}", mcap.display()))?;
    let back = dataset::read(&mcap, &ReadOptions::default())
        .with_context(|| format!("reading {}", mcap.display()))?;
    anyhow::ensure!(back == rec, "the MCAP copy differs from the XML recording");
    steps.push(Step {
        what: "recording (MCAP, open in Foxglove)",
        path: mcap.clone(),
        detail: format!(
            "{} bytes, {:.1}x smaller than the XML, lossless",
            written.bytes,
            file_len(&xml) as f64 / written.bytes.max(1) as f64
        ),
    });

    // 4. dGLI coordinates of every frame.
    let csv = dir.join("corner_fold_dgli.csv");
    let opts = ExtractOptions::default();
    let (table, failures) = features::extract_dgli(std::slice::from_ref(&xml), &opts, || {});
    if let Some(f) = failures.first() {
        anyhow::bail!("extracting dGLI from {}: {}", f.file, f.error);
    }
    features::write_csv(&csv, &table, &opts)
        .with_context(|| format!("writing {}", csv.display()))?;
    let last = table.row(table.rows() - 1);
    let same_corner = last[dgli::pair_index(7, 0)];
    steps.push(Step {
        what: "dGLI coordinates (28 per frame)",
        path: csv,
        detail: format!(
            "{} rows; corner-0 coordinate d(7,0) = {:+.3} /m at the end (flat: +13.08, \
             folded corner: negative)",
            table.rows(),
            same_corner
        ),
    });

    // 5. A look at it.
    if !args.no_render {
        let gif = dir.join("corner_fold.gif");
        let pb = super::bar(ctx, sim.frames, "rendering");
        let r = render::render_recording(&xml, &gif, &RenderOptions::default(), &mut |done, _| {
            pb.set_position(done)
        })
        .with_context(|| format!("rendering {}", gif.display()))?;
        pb.finish_and_clear();
        steps.push(Step {
            what: "animation",
            path: gif,
            detail: format!("{} frames, {}x{} px", r.frames, r.size[0], r.size[1]),
        });
    }

    let mut text = render_steps(&steps);
    text.push('\n');
    text.push_str(&super::info::render_text(std::slice::from_ref(&check)));
    let _ = writeln!(
        text,
        "next: clothtool info {}\n      clothtool validate {}\n      clothtool extract-dgli {} -o dgli.npy",
        mcap.display(),
        dir.display(),
        dir.display()
    );
    print(&text)?;
    Ok(Outcome::Success)
}

fn file_len(p: &Path) -> u64 {
    std::fs::metadata(p).map_or(0, |m| m.len())
}

/// The list of what the demo wrote.
fn render_steps(steps: &[Step]) -> String {
    let mut s = String::from("clothtool demo: simulated corner fold of the 0.5 m napkin\n\n");
    for st in steps {
        let _ = writeln!(
            s,
            "  {:<36} {}\n  {:<36} {}",
            st.what,
            st.path.display(),
            "",
            st.detail
        );
    }
    s
}
