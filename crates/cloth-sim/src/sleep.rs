//! Particle sleeping at the frame level: once no hand holds the cloth, a free particle
//! that has stayed within `sleep_radius` of one point for `sleep_frames` frames is held
//! there (its position follows a quarter of each step's move) until a step moves it out
//! of that radius.
//!
//! Macklin et al. 2014 ("Unified particle physics for real-time applications", §4.5)
//! skip the position update of particles slower than a threshold, which is what
//! `SimParams::sleep_threshold` does to velocities per substep. That does not stop a
//! particle that jitters in place: a flap resting on a layer trades corrections with its
//! contacts every substep and shows 5-20 mm/s at a standstill for seconds. Measuring the
//! displacement over a window instead of the speed over a substep separates the two: a
//! jittering particle stays within a fraction of a millimetre, a settling one leaves it.

use crate::math::{V3, norm2, sub};

/// Fraction of the way from its anchor to where the step put it that a sleeping
/// particle moves per frame: at most `FOLLOW * sleep_radius` (0.05 mm, 3 mm/s at 60 Hz).
const FOLLOW: f32 = 0.25;

/// How far (in `sleep_radius`) any anchor may drift over `sleep_frames` frames with every
/// particle asleep for the whole cloth to freeze: 0.5 mm in a quarter of a second at the
/// defaults, 2 mm/s, the default `sleep_threshold` (the speed the solver calls at rest)
/// and two thirds of what one sleeping particle may still creep. At a quarter (1 mm/s),
/// a settling fold whose sleeping anchors crept at 1-2 mm/s was solved for another
/// window after window (94 windows restarted in 12 demonstrations of `generate`).
const FREEZE_DRIFT: f32 = 0.5;

/// Where each particle settled and for how many frames it has stayed there; and the
/// whole cloth's sleep (an island in rigid-body terms): once every free particle has
/// slept for `sleep_frames` frames with the anchors drifting less than
/// `FREEZE_DRIFT * sleep_radius`, the cloth freezes and the solver skips its steps until a
/// hand holds it or the caller changes the state.
#[derive(Debug, Clone, Default)]
pub(crate) struct Sleep {
    anchor: Vec<V3>,
    still: Vec<u32>,
    /// Frames in a row with every free particle asleep, and the anchors at the first.
    quiet: u32,
    window: Vec<V3>,
    /// The positions the cloth froze at, and whether the solver has checked them (a
    /// cloth with crossings must not freeze: the contacts still have to undo them).
    frozen: Option<Vec<V3>>,
    checked: bool,
}

impl Sleep {
    /// Updates the anchors after a step; particles asleep are put back on their anchor
    /// with zero velocity. `free` is the inverse mass (0: kinematic, never touched);
    /// `awake` (a hand holds particles) resets every count. Returns how many sleep.
    pub fn run(
        &mut self,
        x: &mut [V3],
        v: &mut [V3],
        w: &[f32],
        awake: bool,
        radius: f32,
        frames: u32,
    ) -> usize {
        self.frozen = None;
        if radius <= 0.0 || frames == 0 {
            return 0;
        }
        if self.anchor.len() != x.len() {
            self.anchor = x.to_vec();
            self.still = vec![0; x.len()];
        }
        let r2 = radius * radius;
        let mut asleep = 0;
        let mut free = 0;
        for i in 0..x.len() {
            free += usize::from(w[i] != 0.0);
            if awake || w[i] == 0.0 || norm2(sub(x[i], self.anchor[i])) > r2 {
                self.anchor[i] = x[i];
                self.still[i] = 0;
                continue;
            }
            self.still[i] = self.still[i].saturating_add(1);
            if self.still[i] >= frames {
                // The anchor follows the particle at a quarter of the way per frame:
                // jitter is filtered out, a steady correction (a contact still pushing
                // by a fraction of a millimetre) is still carried out over a few frames.
                let a = &mut self.anchor[i];
                for k in 0..3 {
                    a[k] += FOLLOW * (x[i][k] - a[k]);
                }
                x[i] = *a;
                v[i] = [0.0; 3];
                asleep += 1;
            }
        }
        if awake || free == 0 || asleep < free {
            self.quiet = 0;
            return asleep;
        }
        if self.quiet == 0 {
            self.window.clone_from(&self.anchor);
        }
        self.quiet += 1;
        if self.quiet >= frames {
            let drift = (FREEZE_DRIFT * radius).powi(2);
            let settled = (0..x.len())
                .filter(|&i| w[i] != 0.0)
                .all(|i| norm2(sub(self.anchor[i], self.window[i])) <= drift);
            if settled {
                self.frozen = Some(x.to_vec());
                self.checked = false;
            } else {
                // Still creeping: measure a new window from here.
                self.quiet = 0;
            }
        }
        asleep
    }

    /// True if the cloth froze at exactly `x` and no free particle (inverse mass `w`
    /// nonzero) has a velocity: the next step would change nothing but a sub-millimetre
    /// drift, so the solver may skip it. A state the caller moved or pushed wakes it.
    pub fn frozen_at(&self, x: &[V3], v: &[V3], w: &[f32]) -> bool {
        self.frozen.as_deref() == Some(x)
            && v.iter()
                .zip(w)
                .all(|(vi, &wi)| wi == 0.0 || *vi == [0.0; 3])
    }

    /// Writes into `out` whether each particle sleeps (has stayed within the radius for
    /// `frames` frames); all false before the first step or with sleeping off.
    pub fn asleep_into(&self, frames: u32, out: &mut Vec<bool>) {
        out.clear();
        out.extend(self.still.iter().map(|&s| frames > 0 && s >= frames));
    }

    /// Whether the frozen state was checked and found fit to stay frozen.
    pub fn checked(&self) -> bool {
        self.checked
    }

    /// The solver's verdict on the frozen state: fit to stay frozen, or not (then the
    /// cloth wakes and needs another full window of stillness before it may freeze).
    pub fn check(&mut self, fit: bool) {
        if fit {
            self.checked = true;
        } else {
            self.frozen = None;
            self.quiet = 0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two particles still for 15 frames (they fall asleep), then pushed `push` m past
    /// their anchors every frame (a steady correction): whether the cloth froze within
    /// `frames` frames at 60 Hz.
    fn freezes_under_a_steady_push(push: f32, frames: u32) -> bool {
        let mut s = Sleep::default();
        let w = [1.0, 1.0];
        let mut x = vec![[0.0; 3], [0.1, 0.0, 0.0]];
        let mut v = vec![[0.0; 3]; 2];
        for f in 0..frames {
            if f >= 15 {
                for xi in &mut x {
                    xi[0] += push;
                }
            }
            s.run(&mut x, &mut v, &w, false, 1e-3, 15);
            if s.frozen.is_some() {
                return true;
            }
        }
        false
    }

    #[test]
    fn a_creep_under_the_rest_speed_freezes_a_faster_one_does_not() {
        // The anchors follow a quarter of each push: 0.2 mm a frame creeps at 3 mm/s,
        // 0.1 mm at 1.5 mm/s; the freeze takes 2 mm/s (half the radius per window).
        assert!(!freezes_under_a_steady_push(2e-4, 300));
        assert!(freezes_under_a_steady_push(1e-4, 300));
        // Still particles freeze on the 29th frame: asleep on the 15th, then a window of 15.
        assert!(!freezes_under_a_steady_push(0.0, 28));
        assert!(freezes_under_a_steady_push(0.0, 29));
    }

    #[test]
    fn jitter_sleeps_motion_does_not() {
        let mut s = Sleep::default();
        let mut x = vec![[0.0; 3], [0.0; 3]];
        let mut v = vec![[0.0; 3]; 2];
        let w = [1.0, 1.0];
        for f in 0..30 {
            // Particle 0 jitters by 0.2 mm, particle 1 moves 1 mm per frame.
            x[0] = [if f % 2 == 0 { 2e-4 } else { -2e-4 }, 0.0, 0.0];
            x[1] = [1e-3 * f as f32, 0.0, 0.0];
            v = vec![[0.01, 0.0, 0.0]; 2];
            s.run(&mut x, &mut v, &w, false, 5e-4, 15);
        }
        assert_eq!(v[0], [0.0; 3]);
        assert_eq!(x[0], s.anchor[0]);
        assert!(x[0][0].abs() < 1e-4, "jitter filtered: {:?}", x[0]);
        assert_eq!(v[1], [0.01, 0.0, 0.0]);
        // A hand engaged wakes everything.
        x[0] = [2e-4, 0.0, 0.0];
        v[0] = [0.01, 0.0, 0.0];
        assert_eq!(s.run(&mut x, &mut v, &w, true, 5e-4, 15), 0);
        assert_eq!(v[0], [0.01, 0.0, 0.0]);
    }
}
