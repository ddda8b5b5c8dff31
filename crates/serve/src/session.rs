//! The live session: the solver loop on its own thread at a fixed rate, the take being
//! recorded, and the writer thread that saves takes.
//!
//! The loop never waits for the network. Each step it reads the latest controller input
//! (a mutex holding one value, overwritten by the controlling client), drains the
//! commands, steps the [`Simulation`], and publishes the encoded state frame on a
//! `tokio::sync::watch` channel (each client sends the newest frame; a slow client skips
//! frames instead of slowing the loop).
//!
//! A take records what `clothtool simulate --trace` needs to reproduce it: it starts
//! from the scene's pose (with the session's random seed), and its trace holds the
//! controllers of every solver step (so the trace's interpolation returns exactly the
//! values that drove each step); the recording holds every `step_hz / rate` step, as
//! `simulate` records.

use std::collections::HashSet;
use std::path::PathBuf;
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dataset::{Frame, Header, Registry, TaskInfo};
use vr_io::{HandSample, TraceSample};

use crate::protocol::{self, ModelLabel, ServerMessage, Status};
use crate::take::{self, WriteJob};

/// The physics behind a session, implemented by the `clothtool` library on its scene and
/// solver (`clothtool::live`), so a live step is the same code as a `simulate` step.
pub trait Simulation: Send + 'static {
    /// Solver step, s (1/60 for the built-in scenes).
    fn step_s(&self) -> f64;
    /// The header of a recording of this scene with `task` (10 Hz).
    fn header(&self, task: &TaskInfo) -> Header;
    /// The cloth back at the scene's initial pose, randomised by `seed` as `simulate
    /// --seed` does, with a new solver.
    ///
    /// # Errors
    /// If the scene cannot be built (message for the page).
    fn restart(&mut self, seed: Option<u64>) -> Result<(), String>;
    /// Fills `frame` with the current state and `hands`, no grasp point held (frame 0 of
    /// a take). `frame.index` and `frame.t_ns` are the caller's.
    fn initial_frame(&mut self, hands: &[HandSample; 2], frame: &mut Frame);
    /// One solver step driven by `hands` (orientations already normalised); fills
    /// `frame` with the state after it.
    ///
    /// # Errors
    /// If the solver diverged (the session restarts the cloth).
    fn step(&mut self, hands: &[HandSample; 2], frame: &mut Frame) -> Result<(), String>;
    /// The state check of `frames` against `header.task.path`, as `clothtool check
    /// --json` prints one file's intervals.
    fn check(&self, header: &Header, frames: &[Frame]) -> serde_json::Value;
    /// Half sizes of the table top (x, y) and its height, m (for the page).
    fn table(&self) -> [f32; 3];
    /// The trained model's label of the cloth in `frame`, or `None` when the session
    /// has no model (the default).
    ///
    /// # Errors
    /// If the model cannot label this frame (message for the page).
    fn predict(&mut self, frame: &Frame) -> Option<Result<ModelLabel, String>> {
        let _ = frame;
        None
    }
}

/// Options of a session.
#[derive(Debug, Clone)]
pub struct SessionOptions {
    /// Where takes are written.
    pub out_dir: PathBuf,
    /// Recording format.
    pub format: dataset::Format,
    /// Labels, grasp types and the graph (sequences, file-name codes).
    pub registry: Registry,
    /// Scene name for the header's tags.
    pub scene: String,
    /// A take in progress is also saved (marked incomplete) this often, s, so a killed
    /// server loses at most this much (default 5).
    pub checkpoint_s: f64,
    /// Released this long after a grasp, s, a manipulation is over and checked
    /// (default 1: the cloth settles).
    pub settle_s: f64,
}

impl SessionOptions {
    /// Defaults for `out_dir`, XML, the built-in registry.
    pub fn new(out_dir: PathBuf, registry: Registry) -> Self {
        Self {
            out_dir,
            format: dataset::Format::Xml,
            registry,
            scene: "napkin".to_owned(),
            checkpoint_s: 5.0,
            settle_s: 1.0,
        }
    }
}

/// What the network side asks of the loop.
#[derive(Debug)]
pub(crate) enum Command {
    Record(bool),
    Reset,
    Randomize,
    Sequence(Option<u32>),
    /// The controlling client went away: release, save a take as incomplete.
    ControllerGone,
    /// Save a take as incomplete and end the loop.
    Shutdown,
}

/// The latest controller input.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Input {
    pub hands: [HandSample; 2],
    pub seq: u32,
}

/// The channels between the loop and the network side.
pub(crate) struct Channels {
    pub input: Arc<Mutex<Input>>,
    pub commands: mpsc::Sender<Command>,
    pub state: tokio::sync::watch::Receiver<Arc<Vec<u8>>>,
    pub events: tokio::sync::broadcast::Sender<String>,
    pub status: Arc<Mutex<Status>>,
}

/// Solver time per step, measured by the loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct StepTimes {
    /// Steps measured.
    pub steps: u64,
    /// Sum of step times, s.
    pub total_s: f64,
    /// Longest step, s.
    pub max_s: f64,
    /// Steps that started late by more than one step period.
    pub late: u64,
}

/// The take being recorded.
struct Take {
    stem: String,
    header: Header,
    frames: Vec<Frame>,
    samples: Vec<TraceSample>,
    steps: u64,
    last_checkpoint: Instant,
}

/// Everything the loop thread owns.
struct Loop {
    sim: Box<dyn Simulation>,
    opts: SessionOptions,
    sequences: Vec<dataset::Sequence>,
    status: Status,
    shared_status: Arc<Mutex<Status>>,
    take: Option<Take>,
    frame: Frame,
    events: tokio::sync::broadcast::Sender<String>,
    writer: mpsc::SyncSender<WriteJob>,
    used_stems: HashSet<String>,
    /// Steps since the last release, while released after a grasp.
    released_for: Option<u64>,
    held: bool,
    last_hands: [HandSample; 2],
    step_s: f64,
    frame_every: f64,
}

/// A running loop: its thread and its channels.
pub(crate) struct Running {
    pub channels: Channels,
    pub thread: std::thread::JoinHandle<StepTimes>,
    pub writer_thread: std::thread::JoinHandle<()>,
}

/// Starts the loop thread and the writer thread.
pub(crate) fn start(sim: Box<dyn Simulation>, opts: SessionOptions) -> std::io::Result<Running> {
    std::fs::create_dir_all(&opts.out_dir)?;
    let (cmd_tx, cmd_rx) = mpsc::channel();
    let (events, _) = tokio::sync::broadcast::channel(64);
    let input = Arc::new(Mutex::new(Input {
        hands: [HandSample::default(); 2],
        seq: 0,
    }));
    let mut frame = Frame::default();
    let mut sim = sim;
    sim.initial_frame(&[HandSample::default(); 2], &mut frame);
    let mut first = Vec::new();
    protocol::encode_state(&mut first, 0, 0, 0, &frame);
    let (state_tx, state_rx) = tokio::sync::watch::channel(Arc::new(first));
    // Two jobs may wait: the final save of a take is never dropped for a checkpoint.
    let (job_tx, job_rx) = mpsc::sync_channel::<WriteJob>(2);
    let writer_events = events.clone();
    let writer_thread = std::thread::Builder::new()
        .name("serve-writer".into())
        .spawn(move || {
            for job in job_rx {
                let msg = match take::write(&job) {
                    Ok(files) if job.announce => ServerMessage::Saved {
                        files,
                        complete: job.complete,
                        frames: job.frames.len() as u64,
                    },
                    Ok(_) => continue,
                    Err(e) => ServerMessage::Error {
                        code: "write",
                        msg: e,
                    },
                };
                if let ServerMessage::Error { msg, .. } = &msg {
                    eprintln!("serve: {msg}");
                }
                let _ = writer_events.send(msg.to_json());
            }
        })?;
    let sequences = opts.registry.graph.sequences(&opts.registry.grasp_types);
    let step_s = sim.step_s();
    let frame_every = 1.0 / (take::RATE_HZ * step_s);
    let status = Status::default();
    let shared_status = Arc::new(Mutex::new(status.clone()));
    let mut lp = Loop {
        sim,
        opts,
        sequences,
        status,
        shared_status: shared_status.clone(),
        take: None,
        frame,
        events: events.clone(),
        writer: job_tx,
        used_stems: HashSet::new(),
        released_for: None,
        held: false,
        last_hands: [HandSample::default(); 2],
        step_s,
        frame_every,
    };
    let loop_input = input.clone();
    let thread = std::thread::Builder::new()
        .name("serve-solver".into())
        .spawn(move || lp.run(&loop_input, &cmd_rx, &state_tx))?;
    Ok(Running {
        channels: Channels {
            input,
            commands: cmd_tx,
            state: state_rx,
            events,
            status: shared_status,
        },
        thread,
        writer_thread,
    })
}

impl Loop {
    fn run(
        &mut self,
        input: &Mutex<Input>,
        commands: &mpsc::Receiver<Command>,
        state: &tokio::sync::watch::Sender<Arc<Vec<u8>>>,
    ) -> StepTimes {
        let period = Duration::from_secs_f64(self.step_s);
        let mut times = StepTimes::default();
        let mut next = Instant::now() + period;
        let mut step: u64 = 0;
        let mut buf = Vec::new();
        loop {
            loop {
                match commands.try_recv() {
                    Ok(Command::Shutdown) | Err(mpsc::TryRecvError::Disconnected) => {
                        self.stop_take(false);
                        return times;
                    }
                    Ok(c) => self.command(c),
                    Err(mpsc::TryRecvError::Empty) => break,
                }
            }
            let Input { mut hands, seq } = *input.lock().expect("input lock (no panics inside)");
            for h in &mut hands {
                h.orientation = vr_io::pose::normalize(h.orientation);
            }
            let t0 = Instant::now();
            let result = self.sim.step(&hands, &mut self.frame);
            let dt = t0.elapsed().as_secs_f64();
            times.steps += 1;
            times.total_s += dt;
            times.max_s = times.max_s.max(dt);
            step += 1;
            match result {
                Ok(()) => self.after_step(&hands),
                Err(e) => {
                    self.stop_take(false);
                    self.error("sim", format!("{e}; the cloth was reset"));
                    self.restart();
                }
            }
            let flags = if self.take.is_some() {
                protocol::flags::RECORDING
            } else {
                0
            };
            protocol::encode_state(&mut buf, step, seq, flags, &self.frame);
            state.send_replace(Arc::new(buf.clone()));
            // Fixed rate: sleep to the next tick; after a stall (a debugger, a
            // suspended laptop) start again from now rather than racing to catch up.
            let now = Instant::now();
            if now < next {
                std::thread::sleep(next - now);
                next += period;
            } else {
                if now - next > period {
                    times.late += 1;
                }
                next = if now - next > 10 * period {
                    now + period
                } else {
                    next + period
                };
            }
        }
    }

    fn command(&mut self, c: Command) {
        match c {
            Command::Record(true) => self.start_take(),
            Command::Record(false) => self.stop_take(true),
            Command::Reset => {
                self.stop_take(true);
                self.restart();
            }
            Command::Randomize => {
                self.stop_take(true);
                self.status.seed = Some(random_seed());
                self.restart();
            }
            Command::Sequence(n) => {
                if self.take.is_some() {
                    self.error("busy", "stop recording before choosing another sequence");
                } else if n.is_some_and(|n| n == 0 || n as usize > self.sequences.len()) {
                    self.error("invalid", "no such sequence");
                } else {
                    self.status.sequence = n;
                    self.publish_status();
                }
            }
            Command::ControllerGone => self.stop_take(false),
            Command::Shutdown => {}
        }
    }

    fn restart(&mut self) {
        if let Err(e) = self.sim.restart(self.status.seed) {
            self.error("sim", e);
        }
        let hands = [HandSample::default(); 2];
        self.sim.initial_frame(&hands, &mut self.frame);
        self.held = false;
        self.released_for = None;
        self.status.manipulations = 0;
        self.publish_status();
    }

    fn start_take(&mut self) {
        if self.take.is_some() {
            return;
        }
        let (number, code, path) = match self.status.sequence {
            Some(n) => {
                let s = &self.sequences[n as usize - 1];
                (n, s.code(), s.path.clone())
            }
            None => (0, "free".to_owned(), Vec::new()),
        };
        let (stem, repetition) = take::next_stem(
            &self.opts.out_dir,
            number,
            &code,
            self.opts.format,
            &self.used_stems,
        );
        self.used_stems.insert(stem.clone());
        let task = TaskInfo {
            sequence: if number == 0 { String::new() } else { code },
            path,
            repetition,
            seed: self.status.seed,
            tags: vec![
                ("source".to_owned(), "clothtool serve".to_owned()),
                ("scene".to_owned(), self.opts.scene.clone()),
                ("trace".to_owned(), format!("{stem}.jsonl")),
            ],
        };
        let header = self.sim.header(&task);
        if let Err(e) = self.sim.restart(self.status.seed) {
            self.error("sim", e);
            return;
        }
        self.held = false;
        self.released_for = None;
        self.status.manipulations = 0;
        // Frame 0 and sample 0: the new pose, with the controllers as they are now.
        let hands = self.last_hands;
        self.sim.initial_frame(&hands, &mut self.frame);
        let mut f0 = self.frame.clone();
        f0.index = 0;
        f0.t_ns = 0;
        self.take = Some(Take {
            stem: stem.clone(),
            header,
            frames: vec![f0],
            samples: vec![TraceSample { t_ns: 0, hands }],
            steps: 0,
            last_checkpoint: Instant::now(),
        });
        self.status.recording = true;
        self.status.file = Some(stem);
        self.status.frames = 1;
        self.publish_status();
    }
    fn stop_take(&mut self, complete: bool) {
        let Some(take) = self.take.take() else {
            return;
        };
        self.status.recording = false;
        self.publish_status();
        self.save(take, complete, true);
    }

    /// Hands a copy of the take to the writer thread.
    fn save(&mut self, take: Take, complete: bool, announce: bool) {
        let mut header = take.header;
        header.task.tags.push((
            take::STATUS_TAG.to_owned(),
            if complete { "complete" } else { "incomplete" }.to_owned(),
        ));
        let job = WriteJob {
            dir: self.opts.out_dir.clone(),
            stem: take.stem,
            format: self.opts.format,
            header,
            frames: take.frames,
            samples: take.samples,
            complete,
            announce,
        };
        if announce {
            // The final save of a take waits for room: it must not be lost.
            if self.writer.send(job).is_err() {
                eprintln!("serve: the writer thread has stopped; a take was not saved");
            }
        } else if let Err(mpsc::TrySendError::Disconnected(_)) = self.writer.try_send(job) {
            eprintln!("serve: the writer thread has stopped; a checkpoint was not saved");
        }
    }

    fn after_step(&mut self, hands: &[HandSample; 2]) {
        self.last_hands = *hands;
        let held = !self.frame.is_released();
        if let Some(take) = &mut self.take {
            take.steps += 1;
            take.samples.push(TraceSample {
                t_ns: dataset::seconds_to_ns(take.steps as f64 * self.step_s),
                hands: *hands,
            });
            // Frame i is the state after step round(i * step_hz / rate), as `simulate`
            // records it.
            let i = take.frames.len() as u64;
            if take.steps == (i as f64 * self.frame_every).round() as u64 {
                let mut f = self.frame.clone();
                f.index = i as u32;
                f.t_ns = dataset::seconds_to_ns(take.steps as f64 * self.step_s);
                take.frames.push(f);
                self.status.frames = take.frames.len() as u64;
            }
        }
        if let Some(take) = &self.take
            && take.last_checkpoint.elapsed().as_secs_f64() >= self.opts.checkpoint_s
        {
            let copy = Take {
                stem: take.stem.clone(),
                header: take.header.clone(),
                frames: take.frames.clone(),
                samples: take.samples.clone(),
                steps: take.steps,
                last_checkpoint: Instant::now(),
            };
            if let Some(t) = &mut self.take {
                t.last_checkpoint = Instant::now();
            }
            self.save(copy, false, false);
        }
        // A manipulation: a grasp, then released for `settle_s`.
        if held {
            self.released_for = None;
        } else if self.held {
            self.released_for = Some(0);
        }
        self.held = held;
        if let Some(n) = &mut self.released_for {
            *n += 1;
            if *n as f64 * self.step_s >= self.opts.settle_s {
                self.released_for = None;
                self.status.manipulations += 1;
                self.verdict();
                self.publish_status();
            }
        }
    }

    /// The state check after a manipulation: of the take so far, or of the cloth now
    /// against the chosen sequence's next state when not recording.
    fn verdict(&mut self) {
        let (file, checks) = match &self.take {
            Some(t) => (Some(t.stem.clone()), self.sim.check(&t.header, &t.frames)),
            None => {
                let path = self
                    .status
                    .sequence
                    .map(|n| self.sequences[n as usize - 1].path.clone())
                    .unwrap_or_default();
                let k = self.status.manipulations as usize;
                let task = TaskInfo {
                    path: path.get(k).cloned().into_iter().collect(),
                    ..TaskInfo::default()
                };
                let header = self.sim.header(&task);
                (
                    None,
                    self.sim.check(&header, std::slice::from_ref(&self.frame)),
                )
            }
        };
        let model = match self.sim.predict(&self.frame) {
            Some(Ok(label)) => Some(label),
            Some(Err(e)) => {
                self.error("model", e);
                None
            }
            None => None,
        };
        let _ = self.events.send(
            ServerMessage::Verdict {
                file,
                checks,
                model,
            }
            .to_json(),
        );
    }

    fn publish_status(&mut self) {
        *self
            .shared_status
            .lock()
            .expect("status lock (no panics inside)") = self.status.clone();
        let _ = self
            .events
            .send(ServerMessage::Status(self.status.clone()).to_json());
    }

    fn error(&self, code: &'static str, msg: impl Into<String>) {
        let _ = self.events.send(
            ServerMessage::Error {
                code,
                msg: msg.into(),
            }
            .to_json(),
        );
    }
}

fn random_seed() -> u64 {
    let mut b = [0u8; 8];
    if getrandom::fill(&mut b).is_err() {
        // The OS source failing is not worth refusing a new pose for.
        let t = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos() as u64);
        return t;
    }
    u64::from_le_bytes(b)
}

/// The repetition index of a file stem `NN_<codes>_RR` (for the `free` stems too).
pub fn stem_repetition(stem: &str) -> Option<u32> {
    stem.rsplit_once('_').and_then(|(_, r)| r.parse().ok())
}
