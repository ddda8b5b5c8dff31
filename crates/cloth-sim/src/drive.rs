//! Per-step controller input: poses, analog triggers and grasp modes.

/// One of the two VR controllers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Hand {
    /// Controller 0.
    Left,
    /// Controller 1.
    Right,
}

impl Hand {
    /// Both hands, in controller order.
    pub const BOTH: [Hand; 2] = [Hand::Left, Hand::Right];

    /// Controller index (0 left, 1 right).
    pub fn index(self) -> usize {
        match self {
            Hand::Left => 0,
            Hand::Right => 1,
        }
    }
}

/// How a controller picks particles when its trigger engages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum GraspMode {
    /// Point pinch (PP): every particle within `grasp.pinch_radius` of the tool point
    /// (all layers), else of the nearest particle within `grasp.point_radius`.
    #[default]
    Point,
    /// Line pinch (LL): every particle within `grasp.line_radius` of a segment of half
    /// length `grasp.line_half_length` along the controller x-axis.
    Line,
}

/// Pose and trigger of one controller for one step.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct ControllerInput {
    /// Controller position in the world frame (m) at the end of the step.
    pub position: [f32; 3],
    /// Orientation quaternion `[x, y, z, w]` (normalised by the solver).
    pub orientation: [f32; 4],
    /// Analog trigger, 0 (released) to 1 (fully pressed).
    pub trigger: f32,
    /// Grasp mode used when the trigger engages.
    pub mode: GraspMode,
}

impl Default for ControllerInput {
    fn default() -> Self {
        Self {
            position: [0.0, 0.0, 1.0],
            orientation: [0.0, 0.0, 0.0, 1.0],
            trigger: 0.0,
            mode: GraspMode::Point,
        }
    }
}

/// Input for one [`crate::Solver::step`]: the two controllers (left, right).
///
/// The solver moves grasped particles from the previous step's pose to this one over the
/// substeps, so a trace sampled at the frame rate drives the cloth smoothly.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Drive {
    /// `[left, right]`.
    pub controllers: [ControllerInput; 2],
}

impl Drive {
    /// No controller pressed.
    pub fn idle() -> Self {
        Self::default()
    }

    /// The input of one hand.
    pub fn hand(&self, hand: Hand) -> &ControllerInput {
        &self.controllers[hand.index()]
    }

    /// Mutable input of one hand.
    pub fn hand_mut(&mut self, hand: Hand) -> &mut ControllerInput {
        &mut self.controllers[hand.index()]
    }
}
