//! Mesh refinement (`SimParams::refine = 2`): the solver simulates the
//! `(2 rows - 1) x (2 cols - 1)` grid whose even-index particles are the scene's grid,
//! and the caller's [`ClothState`] holds those even-index particles.
//!
//! The fine state lives here, next to the fine solver. After every step the coarse
//! state is written from it (positions, velocities, holds, controller state), and a
//! snapshot of what was written is kept. A coarse state that no longer matches the
//! snapshot (a new state, or one the caller edited) is interpolated onto the fine grid
//! before the step: even particles copied, the others the mean of their two or four
//! coarse neighbours, so a flat or piecewise-flat cloth is reproduced exactly.

use super::{Solver, StepReport};
use crate::drive::Drive;
use crate::error::Result;
use crate::math::V3;
use crate::mesh::ClothMesh;
use crate::scene::{Pin, Scene};
use crate::state::{ClothState, Hold};

/// The fine solver, its state, and the coarse-fine index maps.
#[derive(Debug)]
pub(crate) struct Refined {
    pub solver: Solver,
    fine: ClothState,
    /// Coarse particle -> fine particle (the even-index ones).
    map: Vec<u32>,
    /// Fine particle -> nearest coarse particle.
    nearest: Vec<u32>,
    coarse_cols: usize,
    fine_cols: usize,
    /// The coarse positions, velocities and step count last written.
    written: Option<(Vec<V3>, Vec<V3>, u64)>,
}

impl Refined {
    /// `None` if the scene's mesh is not a grid.
    pub fn new(scene: &Scene) -> Result<Option<Self>> {
        let Some((mesh, map)) = scene.mesh.refined() else {
            return Ok(None);
        };
        let spec = scene.mesh.grid_spec().expect("refined meshes are grids");
        let (coarse_cols, fine_cols) = (spec.cols as usize, 2 * spec.cols as usize - 1);
        let mut params = scene.params.clone();
        params.refine = 1;
        let fine_scene = Scene {
            pins: scene
                .pins
                .iter()
                .map(|p| Pin {
                    particle: map[p.particle as usize],
                    ..*p
                })
                .collect(),
            params,
            mesh,
            colliders: scene.colliders.clone(),
            pose: scene.pose,
        };
        let solver = Solver::new(&fine_scene)?;
        let fine = fine_scene.initial_state();
        let nearest = (0..fine.x.len())
            .map(|f| {
                let (r, c) = (f / fine_cols, f % fine_cols);
                ((r / 2) * coarse_cols + c / 2) as u32
            })
            .collect();
        // The scene's own initial state needs no interpolation: the fine pose is placed
        // exactly (a cloth over a bar stays wrapped on the bar).
        let coarse = scene.initial_state();
        let mut r = Self {
            solver,
            fine,
            map,
            nearest,
            coarse_cols,
            fine_cols,
            written: None,
        };
        let placed: Vec<V3> = r.map.iter().map(|&f| r.fine.x[f as usize]).collect();
        if placed == coarse.x {
            r.written = Some((coarse.x, coarse.v, 0));
        }
        Ok(Some(r))
    }

    /// The fine mesh and positions.
    pub fn fine(&self) -> (&ClothMesh, &[V3]) {
        (self.solver.mesh(), &self.fine.x)
    }

    pub fn step(&mut self, state: &mut ClothState, drive: &Drive) -> StepReport {
        assert_eq!(
            state.x.len(),
            self.map.len(),
            "state and solver meshes differ"
        );
        let current = self
            .written
            .as_ref()
            .is_some_and(|(x, v, s)| *x == state.x && *v == state.v && *s == state.steps);
        if !current {
            self.interpolate(state);
        }
        let mut report = self.solver.step(&mut self.fine, drive);
        report.first_non_finite = report.first_non_finite.map(|f| self.nearest[f as usize]);
        self.write_back(state);
        report
    }

    /// Fine state from a coarse one.
    fn interpolate(&mut self, state: &ClothState) {
        let (cc, fc) = (self.coarse_cols, self.fine_cols);
        let coarse = |v: &[V3], r: usize, c: usize| v[r * cc + c];
        let fill = |src: &[V3], dst: &mut [V3]| {
            for (f, d) in dst.iter_mut().enumerate() {
                let (r, c) = (f / fc, f % fc);
                let rows: &[usize] = if r % 2 == 0 {
                    &[r / 2]
                } else {
                    &[r / 2, r / 2 + 1]
                };
                let cols: &[usize] = if c % 2 == 0 {
                    &[c / 2]
                } else {
                    &[c / 2, c / 2 + 1]
                };
                let k = (rows.len() * cols.len()) as f32;
                let mut s = [0.0f32; 3];
                for &rr in rows {
                    for &ccol in cols {
                        let p = coarse(src, rr, ccol);
                        for i in 0..3 {
                            s[i] += p[i];
                        }
                    }
                }
                *d = if k == 1.0 { s } else { s.map(|c| c / k) };
            }
        };
        fill(&state.x, &mut self.fine.x);
        fill(&state.v, &mut self.fine.v);
        self.fine.held_by.fill(0);
        self.fine.holds.clear();
        for h in &state.holds {
            let f = self.map[h.particle as usize];
            self.fine.held_by[f as usize] = h.hand;
            self.fine.holds.push(Hold { particle: f, ..*h });
        }
        self.fine.engaged = state.engaged;
        self.fine.last_pose = state.last_pose;
        self.fine.steps = state.steps;
    }

    /// Coarse state from the fine one: even particles, and each fine hold as a hold of
    /// its nearest coarse particle (once).
    fn write_back(&mut self, state: &mut ClothState) {
        for (i, &f) in self.map.iter().enumerate() {
            state.x[i] = self.fine.x[f as usize];
            state.v[i] = self.fine.v[f as usize];
        }
        state.held_by.fill(0);
        state.holds.clear();
        for h in &self.fine.holds {
            let p = self.nearest[h.particle as usize];
            if state.held_by[p as usize] == 0 {
                state.held_by[p as usize] = h.hand;
                state.holds.push(Hold { particle: p, ..*h });
            }
        }
        state.engaged = self.fine.engaged;
        state.last_pose = self.fine.last_pose;
        state.steps = self.fine.steps;
        match &mut self.written {
            Some((x, v, s)) => {
                x.copy_from_slice(&state.x);
                v.copy_from_slice(&state.v);
                *s = state.steps;
            }
            None => self.written = Some((state.x.clone(), state.v.clone(), state.steps)),
        }
    }
}
