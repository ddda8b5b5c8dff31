//! `clothtool demo`: the main job on built-in defaults.
//!
//! First one recording, end to end: simulates a human-like corner fold of the reference
//! napkin (one controller grasps a corner, carries it over the fold line, releases),
//! records it at 10 Hz through the real writer, reads it back and validates every frame,
//! converts it to MCAP, extracts the 28 dGLI coordinates of every frame and renders an
//! animated GIF.
//!
//! Then the whole loop of the reference framework on a small dataset: generates a
//! demonstration of every sequence of the state graph (`generate`), labels their frames
//! from the intended paths (`label`), extracts dGLI (`extract-dgli`), trains a random
//! forest on every repetition but the last of each sequence and reports its accuracy on
//! the held-out last ones (a random third of the demonstrations with one repetition),
//! beside the signature labeller that needs no training.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context as _;
use clothtool::classify::{self, Forest, ForestOptions};
use clothtool::episode::{self, EpisodeConfig};
use clothtool::features::{self, ExtractOptions};
use clothtool::generate::{self, GenerateOptions};
use clothtool::inspect;
use clothtool::labels;
use clothtool::render::{self, RenderOptions};
use clothtool::state_check::StateCheckOptions;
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
    /// Skip the GIF.
    #[arg(long)]
    pub no_render: bool,
    /// Only the corner-fold recording and its derived files, not the dataset loop (a few
    /// seconds instead of a few minutes).
    #[arg(long)]
    pub recording_only: bool,
    /// Demonstrations of every graph sequence in the dataset loop; with 2 or more, the
    /// last repetition of every sequence is held out for the accuracy (with 1, a random
    /// third of the demonstrations).
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=20))]
    pub reps: u32,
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
    if !args.recording_only {
        print(&text)?;
        text = dataset_loop(ctx, &args)?;
    }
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

/// Share of the demonstrations held out for the accuracy with one repetition.
const TEST_FRACTION: f64 = 1.0 / 3.0;

/// The whole loop on a small generated dataset; returns the report (also written to
/// `OUT/report.txt`).
fn dataset_loop(ctx: &Context, args: &DemoArgs) -> anyhow::Result<String> {
    let started = std::time::Instant::now();
    let dir = &args.out;
    let data = dir.join("dataset");
    std::fs::create_dir_all(&data).with_context(|| format!("creating {}", data.display()))?;
    let registry = dataset::Registry::builtin()?;

    // 1. Generate: one demonstration per sequence and repetition (existing files are kept).
    let opts = GenerateOptions {
        reps: args.reps,
        extra: 0,
        seed: args.seed,
        ..GenerateOptions::default()
    };
    let scene = episode::builtin_scene("napkin").expect("napkin is a built-in scene");
    let specs = generate::plan(&registry, &opts)?;
    let pb = super::bar(ctx, specs.len() as u64, "demonstrations");
    let reports = generate::run_all(&scene, &specs, &registry, &opts, &data, &|| pb.inc(1));
    pb.finish_and_clear();
    super::generate::write_atomically(
        &data.join("manifest.csv"),
        &generate::manifest(&specs, &reports, opts.format),
    )?;
    let (files, last_rep): (Vec<PathBuf>, Vec<bool>) = reports
        .iter()
        .zip(&specs)
        .filter(|(r, _)| r.error.is_none())
        .map(|(r, s)| (r.file.clone(), s.repetition == args.reps))
        .unzip();
    let names: Vec<String> = files.iter().map(|p| p.display().to_string()).collect();
    let generated_s = started.elapsed().as_secs_f64();

    // 2. Ground truth from each recording's intended path.
    let read = ReadOptions::default();
    let gt_opts = dataset::GroundTruthOptions::default();
    let truth = labels::label_recordings(&files, &read, &registry, &gt_opts, || {});
    let summary = labels::Summary::of(&files, &truth);
    let labels_csv = dir.join("labels.csv");
    let mut buf = Vec::new();
    labels::write_csv_to(&mut buf, &truth)?;
    super::generate::write_atomically(&labels_csv, &String::from_utf8(buf)?)?;

    // 3. dGLI of every frame.
    let fopts = ExtractOptions::default();
    let (table, failures) = features::extract_dgli(&files, &fopts, || {});
    if let Some(f) = failures.first() {
        anyhow::bail!("extracting dGLI from {}: {}", f.file, f.error);
    }
    let dgli_csv = dir.join("dataset_dgli.csv");
    features::write_csv(&dgli_csv, &table, &fopts)
        .with_context(|| format!("writing {}", dgli_csv.display()))?;

    // 4. Train on all but the held-out demonstrations (the last repetition of every
    // sequence, or a random third with one repetition), test on those.
    let label_names: Vec<String> = registry
        .labels
        .labels
        .iter()
        .map(|l| l.name.clone())
        .collect();
    let all = classify::join(&table, &truth, &label_names, &names)?;
    let held_out = if args.reps >= 2 {
        last_rep
    } else {
        classify::split_recordings(files.len(), TEST_FRACTION, args.seed)
    };
    let train = all.select(|r| !held_out[r as usize]);
    let test = all.select(|r| held_out[r as usize]);
    anyhow::ensure!(
        !train.is_empty() && !test.is_empty(),
        "the dataset has too few labelled frames to train and test ({} frames in {} \
         recordings that follow their path)",
        all.len(),
        summary.following
    );
    let fopts_forest = ForestOptions {
        seed: args.seed,
        ..ForestOptions::default()
    };
    let forest = Forest::train(&train.x, train.width, &train.y, &fopts_forest)?;
    let predicted = forest.predict(&test.x)?;
    let forest_acc = classify::accuracy(&predicted, &test.y);

    // 5. The signature labeller on the same held-out frames (no training).
    let sig = labels::signature_labels_all(
        &files,
        &truth,
        &read,
        &registry,
        &StateCheckOptions::default(),
    )
    .map_err(anyhow::Error::msg)?;
    let (mut sig_right, mut sig_total) = (0usize, 0usize);
    for (rec, r) in truth.iter().enumerate() {
        let Ok(gt) = r else { continue };
        if !held_out[rec] {
            continue;
        }
        for (f, s) in gt.frames.iter().zip(&sig[rec]) {
            sig_total += 1;
            sig_right += usize::from(&f.label == s);
        }
    }
    let sig_acc = sig_right as f64 / sig_total.max(1) as f64;

    let reached = reports.iter().filter(|r| !r.skipped && r.reached()).count();
    let made = reports.iter().filter(|r| !r.skipped).count();
    let mut text =
        String::from("\nclothtool demo: the whole loop on a small generated dataset\n\n");
    let _ = writeln!(
        text,
        "  {:<36} {}\n  {:<36} {} recordings of {} sequences x {} ({} made now, {} kept from an \
         earlier run; {} reached every intended state), {:.0} s",
        "demonstrations (generate)",
        data.display(),
        "",
        files.len(),
        registry.sequences().len(),
        args.reps,
        made,
        reports.len() - made,
        reached,
        generated_s
    );
    let _ = writeln!(
        text,
        "  {:<36} {}\n  {:<36} {} of {} recordings follow their path, {} intervals, {} \
         labelled frames, {} corrections removed",
        "ground truth (label)",
        labels_csv.display(),
        "",
        summary.following,
        summary.recordings,
        summary.intervals,
        summary.frames,
        summary.corrections
    );
    let _ = writeln!(
        text,
        "  {:<36} {}\n  {:<36} {} rows x 28 coordinates",
        "dGLI coordinates (extract-dgli)",
        dgli_csv.display(),
        "",
        table.rows()
    );
    let _ = writeln!(
        text,
        "\n  held out: {} of {} demonstrations, {} ({} frames); trained on {} frames of \
         the others\n  random forest ({} trees, dGLI)   {:5.1} % of held-out frames\n  \
         signature labeller (no training)  {:5.1} % of the same frames\n",
        held_out.iter().filter(|&&t| t).count(),
        files.len(),
        if args.reps >= 2 {
            "the last repetition of each sequence"
        } else {
            "drawn at random"
        },
        test.len(),
        train.len(),
        fopts_forest.trees,
        100.0 * forest_acc,
        100.0 * sig_acc
    );
    text.push_str("  random forest, held-out frames:\n");
    let conf = classify::confusion(&predicted, &test.y, label_names.len());
    for line in classify::confusion_text(&conf, &label_names).lines() {
        let _ = writeln!(text, "    {line}");
    }
    let _ = writeln!(
        text,
        "\n  whole loop {:.0} s; the paper's full experiment: python -m \
         clothtool.experiments.table2 (docs/RESULTS.md)",
        started.elapsed().as_secs_f64()
    );
    let report = dir.join("report.txt");
    super::generate::write_atomically(&report, &text)?;
    let _ = writeln!(text, "  report: {}\n", report.display());
    Ok(text)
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
