//! `clothtool generate`: human-like demonstrations of every sequence of the state graph
//! (issue 12 §2 and §4), simulated closed loop and written one recording per
//! demonstration.
//!
//! A demonstration is a sequence of the graph (`data/graph.json`: a path of labels and a
//! grasp type per manipulation). Before each manipulation the demonstrator reads the
//! simulated cloth as it is now ([`Landmarks`]) and plans the next fold from the edge's
//! fold program (the graph's `fold` field) and grasp type ([`scenarios::planner`]), so a
//! fold that went a little wrong is followed by one planned on what is really there.
//! Each demonstration draws from its own seeded RNG (derived from `--seed` and its index
//! only, so the files are bit-identical for any thread count): which of the square's
//! eight symmetries it works in (which corner or side goes first, which way it folds),
//! a landing error per hand, tempo, wrist roll and the second hand's onset lag (domain
//! §7.5), and, for about one in eight, a short corrective grasp before one
//! manipulation (under 1 s and 5 cm, so segmentation's cleaning removes it).
//!
//! After each manipulation the cloth at rest is checked against the intended label's
//! signature ([`state_check`]); the demonstration reached its state when every
//! manipulation did.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use cloth_sim::{InitialPose, Scene, Solver};
use dataset::{
    Format, Frame, Header, Recording, RecordingWriter, Registry, TaskInfo, seconds_to_ns,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::episode::{
    EpisodeConfig, HandSample, NamedScene, PipelineError, Result, check_rate, episode_header,
    fill_frame, frame_step, set_drive, step_seconds,
};
use crate::labels::csv_field;
use crate::scenarios::{self, Landmarks, Planner, SYMMETRIES, Style};
use crate::state_check::{self, StateCheckOptions};

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct GenerateOptions {
    /// Demonstrations of every sequence (the paper: 3).
    pub reps: u32,
    /// Extra demonstrations beyond `reps` per sequence, spread over the sequences made
    /// with point grasps only (the paper: 66).
    pub extra: u32,
    /// Seed of every random draw.
    pub seed: u64,
    /// Recording format.
    pub format: Format,
    /// The cloth at a random position and yaw on the table (the paper's randomised set),
    /// with `count` demonstrations of sequences drawn at random instead of `reps` and
    /// `extra`.
    pub randomize_pose: Option<u32>,
    /// Recording rate, Hz.
    pub rate_hz: f64,
}

impl Default for GenerateOptions {
    fn default() -> Self {
        Self {
            reps: 3,
            extra: 66,
            seed: 0,
            format: Format::Xml,
            randomize_pose: None,
            rate_hz: 10.0,
        }
    }
}

/// Largest position offset of a randomised pose from the table centre, m (the napkin,
/// 0.5 m wide and turned at any yaw, stays on the 1.6 x 1.2 m table).
pub const POSE_OFFSET_M: f32 = 0.2;

/// Share of demonstrations that get one corrective grasp (domain §7.5: 10-15 %).
pub const CORRECTION_SHARE: f64 = 0.125;

/// A manipulation's planner with its draws bound.
type PlanFn = Box<dyn Fn(&Landmarks) -> scenarios::Plan>;

/// One planned demonstration.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoSpec {
    /// Position in the whole job (0-based); its RNG stream.
    pub index: usize,
    /// Sequence number in the graph's order (1-based, `NN` of the file name).
    pub sequence_no: usize,
    /// Labels along the path, start first.
    pub path: Vec<String>,
    /// Grasp type id of each manipulation.
    pub grasps: Vec<String>,
    /// File-name code of each manipulation.
    pub codes: Vec<String>,
    /// Fold program of each manipulation (from the graph's edges).
    pub folds: Vec<String>,
    /// Repetition number (1-based, `RR` of the file name).
    pub repetition: u32,
    /// The demonstration's seed.
    pub seed: u64,
    /// Randomised cloth pose: centre offset (m) and yaw (rad).
    pub pose: Option<([f32; 2], f32)>,
}

impl DemoSpec {
    /// `NN_<codes>_RR.<ext>`.
    pub fn file_name(&self, format: Format) -> String {
        format!(
            "{:02}_{}_{:02}.{}",
            self.sequence_no,
            self.codes.join("_"),
            self.repetition,
            match format {
                Format::Xml => "xml",
                Format::Mcap => "mcap",
            }
        )
    }
}

/// A 64-bit mix of `seed` and `index` (SplitMix64's finaliser): one independent stream
/// per demonstration whatever order they run in.
fn demo_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed ^ index.wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The demonstrations of `opts` over the graph of `registry`, in file order.
///
/// # Errors
/// [`PipelineError::Config`] if an edge of the graph has no fold program, or a fold
/// program and grasp type have no planner (naming the edge and the graph file's field).
pub fn plan(registry: &Registry, opts: &GenerateOptions) -> Result<Vec<DemoSpec>> {
    let sequences = registry.sequences();
    if sequences.is_empty() {
        return Err(PipelineError::Config(
            "the state graph has no sequence to demonstrate".into(),
        ));
    }
    let mut base = Vec::new();
    for (i, s) in sequences.iter().enumerate() {
        let mut folds = Vec::new();
        for (k, g) in s.grasps.iter().enumerate() {
            let (from, to) = (&s.path[k], &s.path[k + 1]);
            let edge = registry
                .graph
                .edges
                .iter()
                .find(|e| &e.from == from && &e.to == to)
                .ok_or_else(|| PipelineError::Config(format!("no graph edge {from} -> {to}")))?;
            let fold = edge.fold.clone().ok_or_else(|| {
                PipelineError::Config(format!(
                    "graph edge {from} -> {to} has no \"fold\" program (one of {})",
                    scenarios::FOLDS.join(", ")
                ))
            })?;
            if scenarios::planner(&fold, g, 0).is_none() {
                return Err(PipelineError::Config(format!(
                    "graph edge {from} -> {to}: the demonstrator cannot make fold \"{fold}\" \
                     with grasp type {g} (folds: {})",
                    scenarios::FOLDS.join(", ")
                )));
            }
            folds.push(fold);
        }
        base.push((i + 1, s, folds));
    }
    let mut specs = Vec::new();
    let mut push = |seq: &(usize, &dataset::Sequence, Vec<String>), repetition: u32| {
        let index = specs.len();
        specs.push(DemoSpec {
            index,
            sequence_no: seq.0,
            path: seq.1.path.clone(),
            grasps: seq.1.grasps.clone(),
            codes: seq.1.codes.clone(),
            folds: seq.2.clone(),
            repetition,
            seed: demo_seed(opts.seed, index as u64),
            pose: None,
        });
    };
    match opts.randomize_pose {
        Some(count) => {
            let mut rng = ChaCha8Rng::seed_from_u64(demo_seed(opts.seed, u64::MAX));
            let mut reps = vec![0u32; base.len()];
            for _ in 0..count {
                let k = rng.random_range(0..base.len());
                reps[k] += 1;
                push(&base[k], reps[k]);
            }
            for s in &mut specs {
                let mut r = ChaCha8Rng::seed_from_u64(s.seed ^ 0x5eed);
                let off = [
                    r.random_range(-POSE_OFFSET_M..POSE_OFFSET_M),
                    r.random_range(-POSE_OFFSET_M..POSE_OFFSET_M),
                ];
                let yaw = r.random_range(0.0..std::f32::consts::TAU);
                s.pose = Some((off, yaw));
            }
        }
        None => {
            for seq in &base {
                for r in 1..=opts.reps {
                    push(seq, r);
                }
            }
            // Extras: the sequences made with point grasps only, in turn.
            let pp: Vec<usize> = (0..base.len())
                .filter(|&i| {
                    base[i].1.grasps.iter().all(|g| {
                        registry
                            .grasp_types
                            .get(g)
                            .is_some_and(|t| t.contact == "PP")
                    })
                })
                .collect();
            let pool: Vec<usize> = if pp.is_empty() {
                (0..base.len()).collect()
            } else {
                pp
            };
            let mut reps = vec![opts.reps; base.len()];
            for j in 0..opts.extra as usize {
                let k = pool[j % pool.len()];
                reps[k] += 1;
                push(&base[k], reps[k]);
            }
        }
    }
    Ok(specs)
}

/// How one demonstration went.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoReport {
    /// The file written (or found complete and skipped).
    pub file: PathBuf,
    /// Whether it was skipped because the file already existed.
    pub skipped: bool,
    /// Per manipulation: grasp type, intended label, reached, the check's words.
    pub manipulations: Vec<(String, String, bool, String)>,
    /// Whether a corrective grasp was made.
    pub corrected: bool,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Why the demonstration failed (nothing was written), if it did.
    pub error: Option<String>,
}

impl DemoReport {
    /// Every manipulation reached its label (and the demonstration did not fail).
    pub fn reached(&self) -> bool {
        self.error.is_none() && self.manipulations.iter().all(|m| m.2)
    }

    /// Why the demonstration did not reach every state, in the state check's words: each
    /// manipulation that missed (`manipulation K (GRASP to LABEL): WORDS`, joined by
    /// `; `), or why it was not made or could not be checked; empty if it reached every
    /// state.
    pub fn missed(&self) -> String {
        if let Some(e) = &self.error {
            return e.clone();
        }
        self.misses().collect::<Vec<_>>().join("; ")
    }

    /// Each manipulation that missed, as `manipulation K (GRASP to LABEL): WORDS`.
    fn misses(&self) -> impl Iterator<Item = String> + '_ {
        self.manipulations
            .iter()
            .enumerate()
            .filter(|(_, m)| !m.2)
            .map(|(k, (g, label, _, words))| {
                format!("manipulation {} ({g} to {label}): {words}", k + 1)
            })
    }

    /// [`Self::reached`], or `None` for a kept file that could not be checked (it does
    /// not read, or another run made it).
    pub fn reached_known(&self) -> Option<bool> {
        (!self.skipped || (self.error.is_none() && !self.manipulations.is_empty()))
            .then(|| self.reached())
    }
}

/// The scene of a demonstration: `base` with the spec's pose.
fn scene_of(base: &Scene, spec: &DemoSpec) -> Scene {
    let mut scene = base.clone();
    if let (Some((off, yaw)), InitialPose::Flat { center, .. }) = (spec.pose, scene.pose) {
        scene.pose = InitialPose::Flat {
            center: [center[0] + off[0], center[1] + off[1], center[2]],
            yaw_rad: yaw,
        };
    }
    scene
}

/// Runs one demonstration closed loop and returns its recording (frames at
/// `opts.rate_hz`, header with the intended path, codes, repetition and seed) and what
/// the state check found after each manipulation.
///
/// # Errors
/// [`PipelineError::Sim`] for an invalid scene, [`PipelineError::Diverged`],
/// [`PipelineError::Config`] for a spec the planner does not know or a bad rate.
pub fn demonstrate(
    base: &NamedScene,
    spec: &DemoSpec,
    registry: &Registry,
    opts: &GenerateOptions,
) -> Result<(Recording, DemoReport)> {
    let scene = scene_of(&base.scene, spec);
    let mut rng = ChaCha8Rng::seed_from_u64(spec.seed);
    let symmetry = SYMMETRIES[rng.random_range(0..SYMMETRIES.len())];
    let landing = Normal::new(0.0f32, 0.012).map_err(|e| PipelineError::Config(e.to_string()))?;
    let correction_before = rng
        .random_bool(CORRECTION_SHARE)
        .then(|| rng.random_range(0..spec.grasps.len().max(1)));
    let cfg = EpisodeConfig {
        rate_hz: opts.rate_hz,
        duration_s: None,
        cloth_name: base.name.clone(),
        task: TaskInfo {
            sequence: spec.codes.join("_"),
            path: spec.path.clone(),
            repetition: spec.repetition,
            seed: Some(spec.seed),
            tags: vec![
                ("generator".into(), "clothtool generate".into()),
                ("symmetry".into(), format!("{symmetry:?}")),
            ],
        },
        format: opts.format,
    };
    let header = episode_header(&scene, &cfg);
    let mut solver = Solver::new(&scene)?;
    let mut state = scene.initial_state();
    // The same stepping and frame times as `simulate` (episode::simulate_episode).
    let step_s = step_seconds(&scene);
    let rate = check_rate(opts.rate_hz, step_s)?;
    let frame_step = |i: u64| frame_step(i, rate, step_s);
    let defs = header.grasp_points.clone();
    let mut frames: Vec<Frame> = Vec::new();
    let mut frame = Frame::default();
    let open = HandSample {
        trigger: 0.0,
        tracked: true,
        ..HandSample::default()
    };
    fill_frame(
        &mut frame,
        &defs,
        state.positions(),
        &[open, open],
        [None; 8],
    );
    frame.index = 0;
    frame.t_ns = 0;
    frames.push(frame.clone());
    let mut step = 0u64;
    let mut next_frame = frame_step(1);
    let mut drive = cloth_sim::Drive::idle();
    let thickness = scene.params.contact.thickness;
    let opts_check = StateCheckOptions::default();
    let area = (header.cloth.size_m[0] * header.cloth.size_m[1]) as f32;
    let mesh = &scene.mesh;
    let mut report = DemoReport {
        file: PathBuf::new(),
        skipped: false,
        manipulations: Vec::new(),
        corrected: correction_before.is_some(),
        duration_s: 0.0,
        error: None,
    };
    let mut corners = 0usize;
    // Whether every manipulation holds a grasp point in some frame: the recording's only
    // record of a grasp (a hand that holds no grasp point leaves no trace in it).
    let mut all_flagged = true;
    for k in 0..spec.grasps.len() {
        let mut flagged = false;
        let mut plans: Vec<PlanFn> = Vec::new();
        if correction_before == Some(k) {
            let point = rng.random_range(0..8usize);
            let angle = rng.random_range(0.0..std::f32::consts::TAU);
            let len = rng.random_range(0.02f32..0.04);
            plans.push(Box::new(move |l: &Landmarks| {
                scenarios::correction(l, point, [len * angle.cos(), len * angle.sin()])
            }));
        }
        let fold = &spec.folds[k];
        let planner: Planner =
            scenarios::planner(fold, &spec.grasps[k], corners).ok_or_else(|| {
                PipelineError::Config(format!(
                    "no demonstrator for fold \"{fold}\" with grasp type {}",
                    spec.grasps[k]
                ))
            })?;
        if fold == "corner_to_centre" {
            corners += 1;
        }
        let style = Style {
            landing_error: [
                [landing.sample(&mut rng), landing.sample(&mut rng)],
                [landing.sample(&mut rng), landing.sample(&mut rng)],
            ],
            time_scale: rng.random_range(0.85..1.15),
            lag: rng.random_range(0.0..0.15),
            roll: rng.random_range(120f32..150.0).to_radians(),
        };
        plans.push(Box::new(move |l: &Landmarks| {
            let mut l = l.clone();
            l.style = style;
            planner(&l)
        }));
        let main_plan = plans.len() - 1;
        for (p, make) in plans.into_iter().enumerate() {
            let l = Landmarks::read(mesh, state.positions(), thickness).permuted(&symmetry);
            let plan = make(&l);
            let steps = (plan.trace.duration_s() / step_s - 1e-6).ceil().max(0.0) as u64;
            for n in 1..=steps {
                let mut hands = plan.trace.at(n as f64 * step_s);
                for h in &mut hands {
                    h.orientation = vr_io::pose::normalize(h.orientation);
                }
                set_drive(&mut drive, &hands);
                let r = solver.step(&mut state, &drive);
                if let Some(particle) = r.first_non_finite {
                    return Err(PipelineError::Diverged {
                        step: r.step,
                        particle,
                    });
                }
                step += 1;
                if step == next_frame {
                    fill_frame(
                        &mut frame,
                        &defs,
                        state.positions(),
                        &hands,
                        r.grasp.holders,
                    );
                    frame.index = frames.len() as u32;
                    frame.t_ns = seconds_to_ns(step as f64 * step_s);
                    flagged |= p == main_plan && !frame.is_released();
                    frames.push(frame.clone());
                    next_frame = frame_step(frames.len() as u64);
                }
            }
        }
        let intended = &spec.path[k + 1];
        let label = registry.labels.get(intended).ok_or_else(|| {
            PipelineError::Config(format!(
                "intended label `{intended}` is not in the label registry"
            ))
        })?;
        let m = state_check::measure(mesh, state.positions(), area, &opts_check);
        let (mut ok, mut words) = match state_check::matches(&m, label, &opts_check) {
            Ok(w) => (true, w),
            Err(w) => (false, w),
        };
        all_flagged &= flagged;
        if !flagged {
            ok = false;
            words = format!(
                "{words}; but no grasp point is held in any frame of it, so the recording \
                 shows no manipulation here"
            );
        }
        report
            .manipulations
            .push((spec.grasps[k].clone(), intended.clone(), ok, words));
    }
    report.duration_s = step as f64 * step_s;
    let rec = Recording { header, frames };
    if all_flagged {
        recorded_check(&rec, registry, &opts_check, &mut report)?;
    }
    Ok((rec, report))
}

/// Checks `rec`, whose every manipulation holds a grasp point, as `clothtool check`
/// reads it (released intervals from the grasp flags, cleaned) and marks missed every
/// manipulation the recording does not show reached, so a report never says more than
/// the recording holds.
fn recorded_check(
    rec: &Recording,
    registry: &Registry,
    opts: &StateCheckOptions,
    report: &mut DemoReport,
) -> Result<()> {
    let mut seen = state_check::check_frames(
        &rec.header,
        rec.frames.iter().cloned().map(Ok),
        registry,
        opts,
    )?;
    state_check::add_unshown_states(&rec.header, &mut seen);
    let want = report.manipulations.len() + 1;
    if seen.len() != want {
        if let Some(last) = report.manipulations.iter_mut().rev().find(|m| m.2) {
            last.2 = false;
            last.3 = format!(
                "{}; but the recording shows {} released intervals after cleaning, not {want}",
                last.3,
                seen.len()
            );
        }
        return Ok(());
    }
    for (m, c) in report.manipulations.iter_mut().zip(&seen[1..]) {
        if m.2 && c.reached != Some(true) {
            m.2 = false;
            m.3 = format!(
                "{}; but in the recording (frame {}): {}",
                m.3, c.frame, c.note
            );
        }
    }
    Ok(())
}

/// Writes `rec` to `path` atomically.
fn write(path: &Path, format: Format, header: &Header, frames: &[Frame]) -> Result<()> {
    let mut w = RecordingWriter::create_as(path, format, header)?;
    for f in frames {
        w.write_frame(f)?;
    }
    w.finish()?;
    Ok(())
}

/// Runs the demonstrations of `specs` in parallel (rayon's pool) into `out_dir`, skipping
/// those whose file exists (an earlier run wrote it atomically, so it is complete);
/// `progress()` after each. Reports come back in `specs` order. A demonstration that
/// fails (the solver diverged, a write failed) writes nothing and says why in its
/// report's `error`; the others go on.
pub fn run_all(
    base: &NamedScene,
    specs: &[DemoSpec],
    registry: &Registry,
    opts: &GenerateOptions,
    out_dir: &Path,
    progress: &(dyn Fn() + Sync),
) -> Vec<DemoReport> {
    use rayon::prelude::*;
    specs
        .par_iter()
        .map(|spec| {
            let file = out_dir.join(spec.file_name(opts.format));
            let failed = |error: String| DemoReport {
                file: file.clone(),
                skipped: false,
                manipulations: Vec::new(),
                corrected: false,
                duration_s: 0.0,
                error: Some(error),
            };
            let r = if file.exists() {
                kept(&file, spec, registry)
            } else {
                match demonstrate(base, spec, registry, opts).and_then(|(rec, mut report)| {
                    write(&file, opts.format, &rec.header, &rec.frames)?;
                    report.file = file.clone();
                    Ok(report)
                }) {
                    Ok(r) => r,
                    Err(e) => failed(e.to_string()),
                }
            };
            progress();
            r
        })
        .collect()
}

/// The report of a demonstration whose file `file` exists (kept, not made again): the
/// state check of the recording as `clothtool check` reads it, per manipulation. A file
/// made by another run (another seed or path in its header) or one that does not read
/// is kept untouched and reported in `error`.
fn kept(file: &Path, spec: &DemoSpec, registry: &Registry) -> DemoReport {
    let mut r = DemoReport {
        file: file.to_path_buf(),
        skipped: true,
        manipulations: Vec::new(),
        corrected: false,
        duration_s: 0.0,
        error: None,
    };
    // One read: the header says whose demonstration it is, the frames what it shows.
    let checks = dataset::open(file, &dataset::ReadOptions::default())
        .map_err(|e| format!("kept, but it does not read: {e}"))
        .and_then(|mut src| {
            let header = src.header().clone();
            let task = &header.task;
            if task.seed != Some(spec.seed) || task.path != spec.path {
                return Err(format!(
                    "kept, but it is not this run's demonstration: its header has seed {} and \
                     path {}, this run makes seed {} and path {} (use another --out, or remove \
                     it)",
                    task.seed.map_or("none".to_owned(), |s| s.to_string()),
                    task.path.join(">"),
                    spec.seed,
                    spec.path.join(">")
                ));
            }
            let mut checks = state_check::check_frames(
                &header,
                src.by_ref(),
                registry,
                &StateCheckOptions::default(),
            )
            .map_err(|e| format!("kept, but its state check failed: {e}"))?;
            state_check::add_unshown_states(&header, &mut checks);
            Ok(checks)
        });
    match checks {
        Ok(checks) => {
            for (k, grasp) in spec.grasps.iter().enumerate() {
                let c = checks.get(k + 1);
                r.manipulations.push((
                    grasp.clone(),
                    spec.path[k + 1].clone(),
                    c.is_some_and(|c| c.reached == Some(true)),
                    c.map_or_else(|| "not in the recording".to_owned(), |c| c.note.clone()),
                ));
            }
        }
        Err(why) => r.error = Some(why),
    }
    r
}

/// `manifest.csv`: one row per demonstration (file, sequence number, codes, path, seed,
/// repetition, corrected, reached, missed; for a file kept from an earlier run, corrected
/// is empty and reached is its recording's state check, empty if it could not be
/// checked). `missed` is [`DemoReport::missed`], quoted as CSV (RFC 4180) when it holds
/// a comma, a quote or a line break.
pub fn manifest(specs: &[DemoSpec], reports: &[DemoReport], format: Format) -> String {
    let mut s = String::from("file,sequence,codes,path,seed,repetition,corrected,reached,missed\n");
    for (spec, r) in specs.iter().zip(reports) {
        let reached = r.reached_known().map(|v| v.to_string()).unwrap_or_default();
        let corrected = if r.skipped {
            String::new()
        } else {
            r.corrected.to_string()
        };
        let missed = r.missed();
        let missed = csv_field(&missed);
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{corrected},{reached},{missed}",
            spec.file_name(format),
            spec.sequence_no,
            spec.codes.join("_"),
            spec.path.join(">"),
            spec.seed,
            spec.repetition,
        );
    }
    s
}

/// The summary table: per grasp type, manipulations made, reached %, and per
/// demonstration count and mean duration; skipped files are not counted.
pub fn summary(reports: &[DemoReport]) -> String {
    let mut by: Vec<(String, u32, u32)> = Vec::new();
    for r in reports.iter().filter(|r| !r.skipped) {
        for (g, _, ok, _) in &r.manipulations {
            match by.iter_mut().find(|b| &b.0 == g) {
                Some(b) => {
                    b.1 += 1;
                    b.2 += u32::from(*ok);
                }
                None => by.push((g.clone(), 1, u32::from(*ok))),
            }
        }
    }
    let made: Vec<&DemoReport> = reports.iter().filter(|r| !r.skipped).collect();
    let mut s = String::from("| grasp type | manipulations | reached |\n|---|---|---|\n");
    for (g, n, ok) in &by {
        let _ = writeln!(
            s,
            "| {g} | {n} | {:.1} % |",
            100.0 * f64::from(*ok) / f64::from((*n).max(1))
        );
    }
    let reached = made.iter().filter(|r| r.reached()).count();
    let mean = made.iter().map(|r| r.duration_s).sum::<f64>() / made.len().max(1) as f64;
    let _ = writeln!(
        s,
        "\n{} demonstrations made ({} skipped as complete), {} reached every state ({:.1} %), \
         {} with a corrective grasp, mean duration {mean:.1} s",
        made.len(),
        reports.len() - made.len(),
        reached,
        100.0 * reached as f64 / made.len().max(1) as f64,
        made.iter().filter(|r| r.corrected).count(),
    );
    for r in made.iter().filter(|r| r.error.is_none() && !r.reached()) {
        for miss in r.misses() {
            let _ = writeln!(s, "missed: {}: {miss}", r.file.display());
        }
    }
    let kept: Vec<&DemoReport> = reports.iter().filter(|r| r.skipped).collect();
    if !kept.is_empty() {
        let _ = writeln!(
            s,
            "{} kept from an earlier run: {} reach every state by their recordings",
            kept.len(),
            kept.iter()
                .filter(|r| r.reached_known() == Some(true))
                .count()
        );
    }
    for r in kept.iter().filter(|r| r.error.is_some()) {
        let _ = writeln!(
            s,
            "kept: {}: {}",
            r.file.display(),
            r.error.as_deref().unwrap_or_default()
        );
    }
    for r in made.iter().filter(|r| r.error.is_some()) {
        let _ = writeln!(
            s,
            "failed: {}: {}",
            r.file.display(),
            r.error.as_deref().unwrap_or_default()
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_paper_protocol_plans_123_and_81_demonstrations() {
        let reg = Registry::builtin().expect("registry");
        let specs = plan(&reg, &GenerateOptions::default()).expect("plan");
        assert_eq!(specs.len(), 19 * 3 + 66);
        // Every file name is unique and follows NN_<codes>_RR.
        let mut names: Vec<String> = specs.iter().map(|s| s.file_name(Format::Xml)).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), specs.len());
        assert!(
            names.contains(&"01_1PC_1PC_1PC_1PC_01.xml".to_owned()),
            "{names:?}"
        );
        // Extras only on sequences made with point grasps.
        for s in specs.iter().filter(|s| s.repetition > 3) {
            assert!(s.codes.iter().all(|c| c.contains('P')), "{s:?}");
            assert!(!s.codes.iter().any(|c| c.contains('L')), "{s:?}");
        }
        let pr = plan(
            &reg,
            &GenerateOptions {
                randomize_pose: Some(81),
                ..GenerateOptions::default()
            },
        )
        .expect("plan");
        assert_eq!(pr.len(), 81);
        assert!(pr.iter().all(|s| s.pose.is_some()));
        // Seeds depend on the index and the seed only.
        let again = plan(&reg, &GenerateOptions::default()).expect("plan");
        assert_eq!(specs, again);
    }

    /// The manifest's `missed` column says which manipulation missed and why, as one CSV
    /// field however many commas and quotes the words hold; empty when every state was
    /// reached; the error when nothing was made.
    #[test]
    fn the_manifest_says_why_a_demonstration_missed() {
        let reg = Registry::builtin().expect("registry");
        let specs = plan(&reg, &GenerateOptions::default()).expect("plan");
        let specs = &specs[..3];
        let report = |manipulations: Vec<(String, String, bool, String)>, error| DemoReport {
            file: PathBuf::from("x"),
            skipped: false,
            manipulations,
            corrected: false,
            duration_s: 1.0,
            error,
        };
        let m = |g: &str, l: &str, ok, w: &str| (g.to_owned(), l.to_owned(), ok, w.to_owned());
        let reports = [
            report(vec![m("PP_c", "FO_1C", true, "")], None),
            report(
                vec![
                    m("PP_cc", "FO_H", true, ""),
                    m(
                        "PP_mm",
                        "FO_H_A",
                        false,
                        "footprint 0.37 (expected 0.25), aspect 2.51 (\"4\")",
                    ),
                ],
                None,
            ),
            report(
                Vec::new(),
                Some("the solver diverged at frame 7".to_owned()),
            ),
        ];
        let text = manifest(specs, &reports, Format::Xml);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 4, "{text}");
        assert!(lines[0].ends_with(",reached,missed"), "{text}");
        assert!(lines[1].ends_with(",false,true,"), "{text}");
        assert!(
            lines[2].ends_with(
                ",false,false,\"manipulation 2 (PP_mm to FO_H_A): footprint 0.37 (expected \
                 0.25), aspect 2.51 (\"\"4\"\")\""
            ),
            "{text}"
        );
        assert!(
            lines[3].ends_with(",false,false,the solver diverged at frame 7"),
            "{text}"
        );
        // Every row has the header's nine fields (a quoted field counts once).
        for l in &lines[1..] {
            let mut fields = 1;
            let mut quoted = false;
            for ch in l.chars() {
                match ch {
                    '"' => quoted = !quoted,
                    ',' if !quoted => fields += 1,
                    _ => {}
                }
            }
            assert_eq!(fields, 9, "{l}");
        }
        assert_eq!(reports[1].missed().matches("manipulation").count(), 1);
        assert_eq!(reports[0].missed(), "");
    }
}
