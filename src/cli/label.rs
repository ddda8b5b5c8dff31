//! `clothtool label DIR... -o labels.csv`: the ground-truth label of every kept frame of
//! every recording that follows its intended path, in a table that joins
//! `extract-dgli`'s by (recording, frame).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use clothtool::labels::{self, Summary};

use super::args::ModeArg;
use super::extract_dgli::{files_list_path, write_table_and_list};
use super::graph::RegistryArgs;
use super::segment::GroundTruthArgs;
use super::{Context, Outcome, bar, print};

#[derive(Debug, clap::Args)]
#[command(
    after_help = "Output columns: recording, frame, interval, label (one row per labelled \
    frame). recording = line of OUT.files.txt, the same ids as extract-dgli gives the same \
    inputs. Exit code 3 when some recordings do not follow their path (they are listed)."
)]
pub struct LabelArgs {
    /// Recording files or directories (searched recursively for .xml and .mcap).
    #[arg(required = true)]
    pub inputs: Vec<PathBuf>,
    /// Output table (.csv); its file list is written beside it as OUT.files.txt.
    #[arg(
        long,
        short,
        required_unless_present = "model",
        conflicts_with = "model"
    )]
    pub output: Option<PathBuf>,
    /// Label every frame with a trained model (`clothtool.learn.export_model`) instead of
    /// the ground truth, writing NAME.labels.csv beside each recording (and
    /// NAME.labels.mcap, a /labels channel for Foxglove, beside MCAP recordings).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// With --model: replace existing labels files (default: refuse).
    #[arg(long, requires = "model")]
    pub overwrite: bool,
    #[command(flatten)]
    pub ground_truth: GroundTruthArgs,
    /// How to read XML files.
    #[arg(long, value_enum, default_value_t)]
    pub mode: ModeArg,
    #[command(flatten)]
    pub registry: RegistryArgs,
}

pub fn run(ctx: &Context, args: LabelArgs) -> anyhow::Result<Outcome> {
    if let Some(model) = &args.model {
        return run_model(ctx, &args, model);
    }
    let Some(output) = args.output.clone() else {
        anyhow::bail!("--output is required without --model");
    };
    let ext = output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    anyhow::ensure!(
        ext.as_deref() == Some("csv"),
        "{}: the labels table is written as .csv",
        output.display()
    );
    let opts = args.ground_truth.options()?;
    let registry = args.registry.load()?;
    let files = super::recordings(ctx, &args.inputs, args.mode, false)?.files;
    anyhow::ensure!(
        !files.is_empty(),
        "no .xml or .mcap recordings found in the given inputs"
    );
    let list = files_list_path(&output);
    {
        use clothtool::guard::{Role, check_outputs};
        let mut inputs: Vec<Role<'_>> = files.iter().map(|f| Role::new("input", f)).collect();
        for (name, p) in [
            ("--labels", &args.registry.labels),
            ("--grasp-types", &args.registry.grasp_types),
            ("--graph", &args.registry.graph),
        ] {
            if let Some(p) = p {
                inputs.push(Role::new(name, p));
            }
        }
        check_outputs(
            &inputs,
            &[
                Role::new("--output", &output),
                Role::new("the file list", &list),
            ],
        )?;
    }
    let read = super::args::read_options(args.mode, None)?;
    let pb = bar(ctx, files.len() as u64, "labelling");
    let results = labels::label_recordings(&files, &read, &registry, &opts, || pb.inc(1));
    pb.finish_and_clear();
    let summary = Summary::of(&files, &results);
    for (file, e) in &summary.failed {
        eprintln!("error: {file}: {e}");
    }
    write_table_and_list(&output, &list, &files, |w| {
        labels::write_csv_to(w, &results)
    })?;
    print(&render_summary(&summary, &output, &list))?;
    Ok(if !summary.failed.is_empty() {
        Outcome::Invalid
    } else if !summary.excluded.is_empty() {
        Outcome::Warnings
    } else {
        Outcome::Success
    })
}

/// `clothtool label --model FOREST.json DIR...`: every frame of every recording labelled
/// by the model, beside the recording.
fn run_model(ctx: &Context, args: &LabelArgs, model: &Path) -> anyhow::Result<Outcome> {
    let forest = clothtool::forest::Forest::load(model)?;
    let files = super::recordings(ctx, &args.inputs, args.mode, false)?.files;
    anyhow::ensure!(
        !files.is_empty(),
        "no .xml or .mcap recordings found in the given inputs"
    );
    let opts = clothtool::label_files::LabelFileOptions {
        overwrite: args.overwrite,
        read: super::args::read_options(args.mode, None)?,
        metadata: [
            ("model".to_owned(), model.display().to_string()),
            ("repr".to_owned(), forest.repr().to_owned()),
        ]
        .into(),
    };
    let done = clothtool::label_files::label_recordings(&files, &forest, &opts)?;
    print(&render_model_summary(&done, files.len(), model))?;
    Ok(Outcome::Success)
}

/// The files written and how many frames got each label.
pub fn render_model_summary(
    done: &clothtool::label_files::Labelled,
    recordings: usize,
    model: &Path,
) -> String {
    let mut t = String::new();
    for w in &done.written {
        let _ = writeln!(t, "wrote {}", w.display());
    }
    let counts: Vec<String> = done
        .counts
        .iter()
        .map(|(label, n)| format!("{label} {n}"))
        .collect();
    let _ = writeln!(
        t,
        "recordings {recordings}, frames {} labelled by {}: {}",
        done.frames,
        model.display(),
        counts.join(", ")
    );
    t
}

/// What was written, the counts, and every excluded recording with its reason.
pub fn render_summary(s: &Summary, out: &Path, list: &Path) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "wrote {} ({} labelled frames) and {}",
        out.display(),
        s.frames,
        list.display()
    );
    let _ = writeln!(
        t,
        "recordings {}, graph-following {}, intervals {}, labelled frames {} ({} corrections removed)",
        s.recordings, s.following, s.intervals, s.frames, s.corrections
    );
    for (file, e) in &s.excluded {
        let _ = writeln!(t, "excluded {file}: {e}");
    }
    for (file, _) in &s.failed {
        let _ = writeln!(t, "failed   {file} (see the error above)");
    }
    t
}
