//! The physics of `clothtool serve`: [`LiveScene`] implements [`serve::Simulation`] on a
//! scene and the solver with the same helpers `simulate` uses
//! ([`episode::set_drive`], [`episode::fill_frame`], [`episode::episode_header`]), so a
//! live take and `clothtool simulate --trace` on its saved trace give the same frames.
//!
//! ```
//! use clothtool::live::LiveScene;
//! use serve::Simulation;
//!
//! let mut live = LiveScene::new(clothtool::episode::load_scene("napkin")?, dataset::Registry::builtin()?)?;
//! let mut frame = dataset::Frame::default();
//! live.step(&[vr_io::HandSample::default(); 2], &mut frame).expect("a finite step");
//! assert_eq!(frame.positions.len(), 400);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use cloth_sim::{ClothState, Drive, Scene, Shape, Solver};
use dataset::{Frame, GraspPointDef, Header, Registry, TaskInfo};
use vr_io::HandSample;

use crate::episode::{self, EpisodeConfig, NamedScene, PipelineError};
use crate::features::Featurizer;
use crate::forest::{Forest, ForestError};
use crate::state_check::{StateCheckOptions, check_frames};

/// Largest x/y offset of a randomised cloth, m (`simulate --max-offset`'s default, so
/// `simulate --seed S` places the cloth as the take did).
pub const MAX_OFFSET_M: f32 = 0.15;

/// A scene being simulated live.
pub struct LiveScene {
    base: NamedScene,
    scene: Scene,
    solver: Solver,
    state: ClothState,
    drive: Drive,
    defs: Vec<GraspPointDef>,
    registry: Registry,
    check: StateCheckOptions,
    model: Option<LiveModel>,
}

/// A trained model and the featurizer of its representation for this scene's cloth.
struct LiveModel {
    forest: Forest,
    featurizer: Featurizer,
}

impl LiveScene {
    /// The scene at its initial pose, with the registry that the state check uses.
    ///
    /// # Errors
    /// [`PipelineError::Sim`] if the solver rejects the scene.
    pub fn new(base: NamedScene, registry: Registry) -> Result<Self, PipelineError> {
        let scene = base.scene.clone();
        let solver = Solver::new(&scene)?;
        let state = scene.initial_state();
        let defs = episode::episode_header(&scene, &EpisodeConfig::default()).grasp_points;
        Ok(Self {
            base,
            scene,
            solver,
            state,
            drive: Drive::idle(),
            defs,
            registry,
            check: StateCheckOptions::default(),
            model: None,
        })
    }

    /// Labels the cloth after each manipulation with `forest` (`serve --model`): its
    /// representation of the current frame, computed by [`Featurizer`] (the code of
    /// `extract-dgli`), then [`Forest::predict`].
    ///
    /// # Errors
    /// [`ForestError::Features`] if the representation cannot be computed for this
    /// cloth, [`ForestError::Width`] if it has another width than the model's.
    pub fn with_model(mut self, forest: Forest) -> Result<Self, ForestError> {
        let header = episode::episode_header(&self.scene, &EpisodeConfig::default());
        let featurizer = Featurizer::new(&header, &forest.extract_options(), forest.file())?;
        if featurizer.width() != forest.n_features() {
            return Err(ForestError::Width {
                file: forest.file().to_owned(),
                repr: forest.repr().to_owned(),
                expected: forest.n_features(),
                got: featurizer.width(),
            });
        }
        self.model = Some(LiveModel { forest, featurizer });
        Ok(self)
    }
}

impl serve::Simulation for LiveScene {
    fn step_s(&self) -> f64 {
        // As `simulate_episode` rounds it: 1/60 exactly for dt = 0.016666668.
        let dt = f64::from(self.scene.params.dt);
        let hz = (1.0 / dt).round();
        if (1.0 / dt - hz).abs() < 1e-3 {
            1.0 / hz
        } else {
            dt
        }
    }

    fn header(&self, task: &TaskInfo) -> Header {
        episode::episode_header(
            &self.scene,
            &EpisodeConfig {
                rate_hz: serve::take::RATE_HZ,
                cloth_name: self.base.name.clone(),
                task: task.clone(),
                ..EpisodeConfig::default()
            },
        )
    }

    fn restart(&mut self, seed: Option<u64>) -> Result<(), String> {
        let scene = match seed {
            Some(s) => self.base.scene.clone().randomized(s, MAX_OFFSET_M),
            None => self.base.scene.clone(),
        };
        self.solver = Solver::new(&scene).map_err(|e| e.to_string())?;
        self.state = scene.initial_state();
        self.drive = Drive::idle();
        self.scene = scene;
        Ok(())
    }

    fn initial_frame(&mut self, hands: &[HandSample; 2], frame: &mut Frame) {
        episode::fill_frame(frame, &self.defs, self.state.positions(), hands, [None; 8]);
    }

    fn step(&mut self, hands: &[HandSample; 2], frame: &mut Frame) -> Result<(), String> {
        episode::set_drive(&mut self.drive, hands);
        let report = self.solver.step(&mut self.state, &self.drive);
        if let Some(p) = report.first_non_finite {
            return Err(format!(
                "the simulation diverged at step {} (particle {p} is not finite)",
                report.step
            ));
        }
        episode::fill_frame(
            frame,
            &self.defs,
            self.state.positions(),
            hands,
            report.grasp.holders,
        );
        Ok(())
    }

    fn check(&self, header: &Header, frames: &[Frame]) -> serde_json::Value {
        match check_frames(
            header,
            frames.iter().cloned().map(Ok),
            &self.registry,
            &self.check,
        ) {
            Ok(c) => serde_json::to_value(c).unwrap_or(serde_json::Value::Null),
            Err(e) => serde_json::json!({ "error": e.to_string() }),
        }
    }

    fn predict(&mut self, frame: &Frame) -> Option<Result<serve::protocol::ModelLabel, String>> {
        let model = self.model.as_mut()?;
        let result = model
            .featurizer
            .features(frame)
            .map_err(|e| e.to_string())
            .and_then(|x| model.forest.predict_proba(&x).map_err(|e| e.to_string()))
            .map(|p| {
                let k = crate::forest::argmax(&p);
                serve::protocol::ModelLabel {
                    label: model.forest.classes()[k].clone(),
                    probability: p[k],
                    repr: model.forest.repr().to_owned(),
                }
            });
        Some(result)
    }

    fn table(&self) -> [f32; 3] {
        self.scene
            .colliders
            .iter()
            .find_map(|c| match c.shape {
                Shape::Box {
                    center,
                    half_extents,
                } => Some([
                    half_extents[0],
                    half_extents[1],
                    center[2] + half_extents[2],
                ]),
                _ => None,
            })
            .unwrap_or([0.6, 0.6, 0.0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serve::Simulation;

    fn hand(position: [f32; 3], trigger: f32) -> HandSample {
        HandSample {
            position,
            trigger,
            tracked: true,
            ..HandSample::default()
        }
    }

    /// A hand that closes on a corner of a cloth at rest holds it and lifts it.
    #[test]
    fn a_closed_hand_on_a_resting_corner_holds_it() {
        let scene = episode::load_scene("napkin").expect("built in");
        let mut live =
            LiveScene::new(scene, Registry::builtin().expect("registry")).expect("builds");
        let mut frame = Frame::default();
        let away = hand([0.4, -0.5, 0.25], 0.0);
        for _ in 0..240 {
            live.step(&[away, away], &mut frame).expect("finite");
        }
        let c0 = frame.grasp_points[0].position;
        for _ in 0..5 {
            live.step(&[hand(c0, 0.0), away], &mut frame)
                .expect("finite");
        }
        live.step(&[hand(c0, 1.0), away], &mut frame)
            .expect("finite");
        assert_eq!(frame.grasp_points[0].holder, dataset::Holder::Left);
        let up = [c0[0], c0[1], c0[2] + 0.05];
        for _ in 0..30 {
            live.step(&[hand(up, 1.0), away], &mut frame)
                .expect("finite");
        }
        assert!(
            frame.grasp_points[0].position[2] > 0.04,
            "{:?}",
            frame.grasp_points[0]
        );
    }
}
