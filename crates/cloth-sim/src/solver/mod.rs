//! The XPBD solver: built once per scene, then stepped once per frame.

mod finalize;
mod predict;
mod project;
mod refine;

use crate::collide::self_collision::SelfCollision;
use crate::collide::{Collider, Contacts};
use crate::constraints::Colored;
use crate::constraints::bend::{Bend, Creep};
use crate::constraints::blocked::Blocked;
use crate::constraints::pin::Attach;
use crate::constraints::stretch::Distance;
use crate::drive::{Drive, Hand};
use crate::error::Result;
use crate::grasp::{self, GraspRegistry};
use crate::math::{V3, add, dot, norm, norm2, scale, sub};
use crate::mesh::ClothMesh;
use crate::params::SimParams;
use crate::scene::Scene;
use crate::state::{ClothState, Hold};

/// What happened during one [`Solver::step`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport {
    /// Index of the step (0 for the first step taken from a state).
    pub step: u64,
    /// Lowest particle index whose position or velocity is NaN or infinite after the
    /// step. The state is then unusable; the caller decides what to do.
    pub first_non_finite: Option<u32>,
    /// Largest tensile strain `|x_a - x_b| / rest - 1` over the mesh edges (0 if none
    /// is stretched).
    pub max_strain: f32,
    /// Mean tensile strain over the mesh edges.
    pub mean_strain: f32,
    /// Kinetic energy in joules.
    pub kinetic_energy: f32,
    /// Largest particle speed in m/s.
    pub max_speed: f32,
    /// Particles within `thickness / 2 + margin` of a collider.
    pub contact_count: u32,
    /// Particle-triangle self-contacts active in the last substep.
    pub self_contact_count: u32,
    /// Smallest distance between particles that are not mesh neighbours, if
    /// `diagnostics.min_gap` is on (`INFINITY` when no pair is within 2 cm).
    pub min_gap: Option<f32>,
    /// Which controller holds each grasp point.
    pub grasp: GraspRegistry,
    /// The whole cloth was asleep and the step skipped: every free particle stayed put
    /// (see [`SimParams::freeze`]).
    pub frozen: bool,
}

/// XPBD cloth solver for one scene. Validated at construction; [`Solver::step`] cannot
/// fail.
///
/// # Examples
/// ```
/// use cloth_sim::{Drive, Scene, Solver};
/// let scene = Scene::drop();
/// let mut solver = Solver::new(&scene)?;
/// let mut state = scene.initial_state();
/// for _ in 0..30 {
///     let report = solver.step(&mut state, &Drive::idle());
///     assert!(report.first_non_finite.is_none());
/// }
/// assert!(state.positions()[0][2] < 0.3);
/// # Ok::<(), cloth_sim::SimError>(())
/// ```
#[derive(Debug)]
pub struct Solver {
    params: SimParams,
    mesh: ClothMesh,
    colliders: Vec<Collider>,
    masses: Vec<f32>,
    base_w: Vec<f32>,
    w: Vec<f32>,
    /// Mesh edges `(a, b, 1 / rest)` for the strain report.
    edge_inv_rest: Vec<(u32, u32, f32)>,
    distance: Blocked<Distance>,
    bend: Blocked<Bend>,
    attach: Colored<Attach>,
    /// Compliant pins (the static ones are kinematic particles instead).
    pins: Vec<Attach>,
    prev: Vec<V3>,
    accel: Vec<V3>,
    self_collision: SelfCollision,
    contacts: Contacts,
    mean_edge: f32,
    /// A capsule collider exists: mesh edges are kept out of it too.
    has_capsule: bool,
    /// Longest mesh edge at rest (m).
    max_edge: f32,
    /// Triangles per particle, for solvers with parallel blocks.
    aero_gather: Option<predict::Incidence>,
    /// Per-triangle aerodynamic forces (reused by the parallel path).
    tri_forces: Vec<Option<V3>>,
    /// Per-chunk report tallies (reused).
    tallies: Vec<finalize::Tally>,
    /// Some block colour has more than one block (work for parallel sweeps).
    parallel_blocks: bool,
    /// Per grasp point, the particles whose holding flags it.
    held_zones: grasp::HeldZones,
    /// The last step ended with an edge over `material.strain_limit`: limit strain in
    /// the last substep of the next one.
    relax: bool,
    /// Frame-level particle sleeping (`sleep_radius`, `sleep_frames`).
    sleep: crate::sleep::Sleep,
    /// Which particles sleep, for the creep gate (refilled before each creep update).
    asleep: Vec<bool>,
    /// `params.refine == 2` on a grid: the fine solver that does the work.
    refined: Option<Box<refine::Refined>>,
    /// The warp and weft edges with fold shortening (`material.fold_shortening`).
    fold_list: Vec<(u32, u32)>,
}

/// Particles per chunk of the per-particle passes run in parallel (solvers with
/// parallel blocks only; chunks never change a result).
pub(crate) const PARTICLE_CHUNK: usize = 1024;

/// `contact.crease_reach = None`: near-neighbour self-contacts are skipped when their
/// closest points lie within this fraction of the shortest mesh edge at rest (just under
/// one edge: the crease's own apex).
const AUTO_CREASE_REACH: f32 = 0.99;

/// Steps between two plastic-creep updates of the bending rest values.
const CREEP_EVERY: u64 = 4;

/// True if `max_strain` exceeds the strain limit (if any).
fn p_strain_over(p: &SimParams, max_strain: f32) -> bool {
    p.material.strain_limit.is_some_and(|l| max_strain > l)
}

impl Solver {
    /// Builds the constraints (stretch on mesh edges, shear on quad diagonals, bending on
    /// interior edges, pins, optional tethers) and colours them into particle-disjoint
    /// batches.
    ///
    /// # Errors
    /// [`crate::SimError::InvalidParam`] for bad params, pins or colliders.
    pub fn new(scene: &Scene) -> Result<Self> {
        scene.params.validate()?;
        scene.validate()?;
        let params = scene.params.clone();
        let mesh = scene.mesh.clone();
        let n = mesh.particle_count();
        let rest = mesh.positions();
        let m = &params.material;
        let masses = mesh.masses().to_vec();
        let mut base_w: Vec<f32> = masses
            .iter()
            .map(|&m| if m > 0.0 { 1.0 / m } else { 0.0 })
            .collect();
        for pin in scene.pins.iter().filter(|p| p.compliance == 0.0) {
            base_w[pin.particle as usize] = 0.0;
        }

        // Quad diagonals (bias direction) may shorten to `diagonal_compression` of their
        // length, but never below one cloth thickness: a quad creased across its diagonal
        // keeps its two layers a thickness apart.
        let thickness = scene.params.contact.thickness;
        let bias_min = |l: f32| (l * (1.0 - m.diagonal_compression)).max(thickness.min(l));
        // A quad diagonal is an interior edge whose opposite vertices are about as far
        // apart as its ends (a quad split along it); the other edges are warp and weft.
        let is_diag: Vec<bool> = mesh
            .edges()
            .iter()
            .zip(mesh.edge_opposite())
            .map(|(e, o)| {
                o[1] != u32::MAX && {
                    let shared = norm(sub(rest[e[0] as usize], rest[e[1] as usize]));
                    let cross = norm(sub(rest[o[0] as usize], rest[o[1] as usize]));
                    cross < 1.5 * shared
                }
            })
            .collect();
        let mut distance = Vec::new();
        let mut edge_rest = Vec::with_capacity(mesh.edges().len());
        let mut adjacent: Vec<Vec<u32>> = vec![Vec::new(); n];
        for e in mesh.edges() {
            adjacent[e[0] as usize].push(e[1]);
            adjacent[e[1] as usize].push(e[0]);
        }
        // The neighbour `k` of `from` with `from - k` along `dir` at rest, if any.
        let collinear = |from: u32, dir: V3| {
            let from = from as usize;
            adjacent[from]
                .iter()
                .copied()
                .find(|&k| {
                    let d = sub(rest[from], rest[k as usize]);
                    dot(d, dir) > 0.99 * norm(d) * norm(dir)
                })
                .unwrap_or(u32::MAX)
        };
        for (e, &diag) in mesh.edges().iter().zip(&is_diag) {
            let l = norm(sub(rest[e[0] as usize], rest[e[1] as usize]));
            edge_rest.push((e[0], e[1], l));
            let min = if diag {
                bias_min(l)
            } else {
                l * (1.0 - m.max_compression)
            };
            let mut c = Distance::new(e[0], e[1], l, min, m.stretch_compliance);
            if !diag && m.fold_shortening {
                let dir = sub(rest[e[1] as usize], rest[e[0] as usize]);
                let before = collinear(e[0], dir);
                let after = collinear(e[1], scale(dir, -1.0));
                c = c.with_line(before, after);
            }
            distance.push(c);
        }
        let mut bend = Vec::new();
        for (e, o) in mesh.edges().iter().zip(mesh.edge_opposite()) {
            if o[1] == u32::MAX {
                continue;
            }
            let shared = norm(sub(rest[e[0] as usize], rest[e[1] as usize]));
            let cross = norm(sub(rest[o[0] as usize], rest[o[1] as usize]));
            // The other diagonal of a quad split along `e`: a shear spring.
            if cross < 1.5 * shared && !mesh.are_neighbours(o[0], o[1]) {
                let min = bias_min(cross);
                distance.push(Distance::new(o[0], o[1], cross, min, m.shear_compliance));
            }
            bend.push(Bend::new(e[0], e[1], o[0], o[1], rest, m.bend_compliance));
        }

        let placed = scene.pose.place(rest);
        let pins: Vec<Attach> = scene
            .pins
            .iter()
            .filter(|p| p.compliance > 0.0)
            .map(|pin| {
                Attach::pin(
                    pin.particle,
                    pin.target.unwrap_or(placed[pin.particle as usize]),
                    pin.compliance,
                )
            })
            .collect();
        let mean_edge = edge_rest.iter().map(|e| e.2).sum::<f32>() / edge_rest.len().max(1) as f32;
        let edge_inv_rest = edge_rest.iter().map(|&(a, b, l)| (a, b, 1.0 / l)).collect();
        let distance = Blocked::new(distance, n, params.block_particles as usize);
        let bend = Blocked::new(bend, n, params.block_particles as usize);
        let parallel_blocks = distance.has_parallel_work() || bend.has_parallel_work();
        let fold_list = distance.fold_list();
        let mut solver = Self {
            tallies: Vec::new(),
            aero_gather: (cfg!(feature = "parallel") && parallel_blocks)
                .then(|| predict::Incidence::new(mesh.triangles(), n)),
            tri_forces: Vec::new(),
            parallel_blocks,
            distance,
            bend,
            attach: Colored::new(Vec::new(), n),
            pins,
            w: base_w.clone(),
            base_w,
            masses,
            edge_inv_rest,
            prev: vec![[0.0; 3]; n],
            accel: vec![[0.0; 3]; n],
            self_collision: SelfCollision::with_capacity(n),
            contacts: Contacts::new(n),
            mean_edge: if mean_edge > 0.0 { mean_edge } else { 0.01 },
            relax: false,
            sleep: Default::default(),
            asleep: Vec::new(),
            refined: None,
            fold_list,
            has_capsule: scene
                .colliders
                .iter()
                .any(|c| matches!(c.shape, crate::collide::Shape::Capsule { .. })),
            max_edge: edge_rest.iter().map(|e| e.2).fold(0.0, f32::max),
            colliders: scene.colliders.clone(),
            held_zones: grasp::HeldZones::new(
                mesh.grasp_points(),
                mesh.positions(),
                params.grasp.held_radius,
            ),
            mesh,
            params,
        };
        solver.self_collision.set_edges(solver.mesh.edges());
        let reach = solver.params.contact.crease_reach.unwrap_or_else(|| {
            let shortest = edge_rest.iter().map(|e| e.2).fold(f32::INFINITY, f32::min);
            AUTO_CREASE_REACH * shortest
        });
        solver
            .self_collision
            .set_crease(solver.mesh.positions(), reach);
        solver.rebuild_attachments(&[]);
        if scene.params.refine >= 2 {
            solver.refined = refine::Refined::new(scene)?.map(Box::new);
        }
        Ok(solver)
    }

    /// Pins plus tethers from every free particle to its nearest anchors (kinematic
    /// particles: static pins and the currently held particles). For a flat, nearly
    /// inextensible cloth the straight rest distance bounds the distance in any pose, so
    /// tethers are exact limits that stop the stretch a single Gauss-Seidel sweep leaves
    /// near kinematic particles. Runs at build time and whenever the grasp set changes.
    fn rebuild_attachments(&mut self, held: &[u32]) {
        // One tether per nearest anchor, up to this many per particle: two pinned corners
        // each need their own, or the cloth stretches where their regions meet.
        const MAX_TETHERS: usize = 4;
        let n = self.masses.len();
        let mut attach = self.pins.clone();
        if let Some(scale) = self.params.material.tether_scale {
            let rest = self.mesh.positions();
            let mut anchors: Vec<usize> = (0..n).filter(|&i| self.base_w[i] == 0.0).collect();
            anchors.extend(held.iter().map(|&p| p as usize));
            anchors.sort_unstable();
            anchors.dedup();
            let k = MAX_TETHERS.min(anchors.len());
            let mut near: Vec<(f32, usize)> = Vec::with_capacity(anchors.len());
            let is_anchor = |i: usize| anchors.binary_search(&i).is_ok();
            for round in 0..k {
                for i in (0..n).filter(|&i| !is_anchor(i)) {
                    near.clear();
                    near.extend(anchors.iter().map(|&a| (norm2(sub(rest[i], rest[a])), a)));
                    near.select_nth_unstable_by(round, |x, y| {
                        x.0.total_cmp(&y.0).then(x.1.cmp(&y.1))
                    });
                    let (d2, a) = near[round];
                    attach.push(Attach::tether(i as u32, a as u32, d2.sqrt() * scale));
                }
            }
        }
        self.attach = Colored::new(attach, n);
    }

    /// The parameters in use.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The mesh the solver was built for.
    pub fn mesh(&self) -> &ClothMesh {
        &self.mesh
    }

    /// With `params.refine == 2` on a grid, the mesh actually simulated and its current
    /// positions (the state of the last step; the scene's initial pose before the
    /// first), for diagnostics; `None` otherwise.
    pub fn refined_cloth(&self) -> Option<(&ClothMesh, &[V3])> {
        self.refined.as_ref().map(|r| r.fine())
    }

    /// Number of constraint colours (distance, bending, attachments); for distance and
    /// bending the most in one block (see [`SimParams::block_particles`]).
    pub fn color_counts(&self) -> [usize; 3] {
        if let Some(r) = &self.refined {
            return r.solver.color_counts();
        }
        [
            self.distance.max_colors(),
            self.bend.max_colors(),
            self.attach.ranges.len(),
        ]
    }

    /// Advances `state` by `params.dt` seconds: grasp update, per-frame aerodynamics and
    /// self-collision candidates, then per substep predict, project, finalize.
    ///
    /// # Panics
    /// If `state` was made for a mesh with a different particle count.
    pub fn step(&mut self, state: &mut ClothState, drive: &Drive) -> StepReport {
        if let Some(r) = &mut self.refined {
            return r.step(state, drive);
        }
        // Called from outside the rayon pool with blocks to sweep in parallel: run the
        // whole step on a pool thread, so each parallel sweep is a cheap local
        // `rayon::join` rather than a job sent to the pool and waited for.
        #[cfg(feature = "parallel")]
        if self.parallel_blocks
            && rayon::current_thread_index().is_none()
            && rayon::current_num_threads() > 1
        {
            return rayon::scope(|_| self.step_here(state, drive));
        }
        self.step_here(state, drive)
    }

    /// Whether a cloth that froze at `x` may stay frozen: only without crossings (with
    /// self-collision on), which the contacts must still undo. Counted once per freeze.
    fn frozen_is_clean(&mut self, x: &[V3]) -> bool {
        if self.sleep.checked() {
            return true;
        }
        let clean = !self.params.contact.self_collision
            || crate::diagnostics::count_crossings(&self.mesh, x).count == 0;
        self.sleep.check(clean);
        clean
    }

    fn step_here(&mut self, state: &mut ClothState, drive: &Drive) -> StepReport {
        assert_eq!(
            state.x.len(),
            self.masses.len(),
            "state and solver meshes differ"
        );
        let p = &self.params;

        if grasp::update(state, drive, &p.grasp, &self.base_w) {
            let held: Vec<u32> = state.holds.iter().map(|h| h.particle).collect();
            self.rebuild_attachments(&held);
        }
        self.w.copy_from_slice(&self.base_w);
        for hold in &state.holds {
            self.w[hold.particle as usize] = 0.0;
        }
        let poses: [predict::FramePoses; 2] = Hand::BOTH.map(|hand| {
            let end = grasp::pose_of(drive, hand);
            (state.last_pose[hand.index()].unwrap_or(end), end)
        });
        if self.params.freeze
            && state.holds.is_empty()
            && !self.self_collision.untangle.tangled
            && self.sleep.frozen_at(&state.x, &state.v, &self.base_w)
            && self.frozen_is_clean(&state.x)
        {
            // The whole cloth sleeps (crate::sleep): nothing to solve this frame.
            for hand in Hand::BOTH {
                state.last_pose[hand.index()] = Some(poses[hand.index()].1);
            }
            let step = state.steps;
            state.steps += 1;
            let mut report = finalize::report(self, state, step);
            report.frozen = true;
            return report;
        }
        let p = &self.params;
        let substeps = frame_substeps(p, &state.v, &poses, &state.holds) as usize;
        let h = p.dt / substeps as f32;

        predict::aerodynamics(
            &mut self.accel,
            &state.x,
            &state.v,
            self.mesh.triangles(),
            &self.masses,
            &self.w,
            &p.aero,
            self.aero_gather
                .as_ref()
                .map(|inc| (inc, &mut self.tri_forces)),
        );
        if p.contact.self_collision {
            let c = &p.contact;
            let mesh = &self.mesh;
            if c.untangle {
                // Every `untangle_every` frames while intersection free, every frame
                // while not; a change of verdict re-gathers the contacts with the new
                // sides.
                let u = &mut self.self_collision.untangle;
                u.frames_since += 1;
                if u.tangled || u.frames_since >= c.untangle_every {
                    let was = u.tangled;
                    if u.analyse(mesh, &state.x) || was {
                        self.self_collision.invalidate();
                    }
                }
            }
            self.self_collision.refresh(
                &state.x,
                &state.v,
                mesh.triangles(),
                c.thickness + c.margin,
                c.margin,
                p.dt,
                self.mean_edge,
                |a, b| mesh.are_neighbours(a, b),
            );
        }

        if !self.fold_list.is_empty() {
            let set = (p.material.compression_set * p.dt).min(1.0);
            self.distance
                .fold_min(&self.fold_list, &state.x, p.contact.thickness, set);
        }
        for s in 0..substeps {
            let t = (s + 1) as f32 / substeps as f32;
            predict::run(
                &mut state.x,
                &mut state.v,
                &mut self.prev,
                &self.w,
                &self.accel,
                p,
                h,
                self.parallel_blocks,
            );
            predict::move_held(
                &mut state.x,
                &state.holds,
                &poses,
                t,
                &self.colliders,
                0.5 * p.contact.thickness,
            );
            self.attach.reset();
            self.contacts.clear();
            for it in 0..p.iterations {
                project::run(
                    &mut project::Batches {
                        distance: &mut self.distance,
                        bend: &mut self.bend,
                        attach: &mut self.attach,
                        self_collision: &mut self.self_collision,
                        contacts: &mut self.contacts,
                        capsule_edges: self
                            .has_capsule
                            .then_some((self.mesh.edges(), self.max_edge)),
                        par: self.parallel_blocks,
                        reverse_depth: self.mean_edge,
                    },
                    &self.colliders,
                    &mut state.x,
                    &mut self.prev,
                    &self.w,
                    p,
                    h,
                    self.relax && s + 1 == substeps,
                    it == 0,
                );
            }
            let self_contacts = (p.contact.self_collision && self.self_collision.active > 0)
                .then_some((&self.self_collision, p.contact.self_friction));
            finalize::run(
                &mut state.x,
                &mut state.v,
                &self.prev,
                &self.w,
                &self.contacts,
                self_contacts,
                p.sleep_threshold,
                h,
                self.parallel_blocks,
            );
        }
        for hand in Hand::BOTH {
            state.last_pose[hand.index()] = Some(poses[hand.index()].1);
        }
        // Plastic creep every CREEP_EVERY steps with the compounded fraction: creases set
        // over tenths of a second, so this is as good and costs a quarter.
        let m = &p.material;
        if m.bend_creep > 0.0 && state.steps.is_multiple_of(CREEP_EVERY) {
            let per_step = (m.bend_creep * p.dt).min(1.0);
            let fraction = 1.0 - (1.0 - per_step).powi(CREEP_EVERY as i32);
            let rule = Creep {
                yield_ratio: m.bend_yield,
                gate: m.bend_creep_gate,
                set_whole: m.bend_set_whole,
            };
            // The gate also keeps sleeping particles' elements from creeping: their
            // velocity is zero whatever the cloth under them does.
            if rule.gate.is_some() {
                self.sleep.asleep_into(p.sleep_frames, &mut self.asleep);
            } else {
                self.asleep.clear();
            }
            if self.asleep.len() != state.x.len() {
                self.asleep.clear();
            }
            self.bend.creep(
                &state.x,
                &state.v,
                &self.asleep,
                &rule,
                fraction,
                self.parallel_blocks,
            );
        }
        let awake = !state.holds.is_empty();
        let (x, v) = (&mut state.x, &mut state.v);
        self.sleep
            .run(x, v, &self.base_w, awake, p.sleep_radius, p.sleep_frames);
        let step = state.steps;
        state.steps += 1;
        let report = finalize::report(self, state, step);
        self.relax = p_strain_over(&self.params, report.max_strain);
        report
    }
}

/// Substeps of a frame: `p.substeps`, or with `p.substep_travel` set as many as keep
/// the fastest particle (its velocity at the start of the frame) and the faster hand
/// that holds the cloth (one with a hold in `holds`; its move over the frame) within that
/// distance per substep, at most `p.max_substeps`. Both are taken relative to the
/// cloth's mean velocity: a sheet falling or carried whole does not pass through itself,
/// and the table and bar stop a particle however far it moves; what tunnels is a layer
/// moving against another, as a pile forming on landing.
fn frame_substeps(
    p: &SimParams,
    v: &[V3],
    poses: &[predict::FramePoses; 2],
    holds: &[Hold],
) -> u32 {
    if p.substep_travel <= 0.0 || p.max_substeps <= p.substeps || v.is_empty() {
        return p.substeps;
    }
    let mut mean = [0.0f32; 3];
    for vi in v {
        mean = add(mean, *vi);
    }
    let mean = scale(mean, 1.0 / v.len() as f32);
    let fastest = v
        .iter()
        .map(|vi| norm2(sub(*vi, mean)))
        .fold(0.0f32, f32::max)
        .sqrt()
        * p.dt;
    let drift = scale(mean, p.dt);
    // `Hold::hand` is the hand's index + 1 (0 in `held_by` is no hand).
    let holding = |k: usize| holds.iter().any(|h| usize::from(h.hand) == k + 1);
    let hand = poses
        .iter()
        .enumerate()
        .filter(|&(k, _)| holding(k))
        .map(|(_, ((a, _), (b, _)))| norm(sub(sub(*b, *a), drift)))
        .fold(0.0f32, f32::max);
    let need = (fastest.max(hand) / p.substep_travel).ceil();
    // `f32::max` passes over NaN: a diverged state takes the fixed count, and the step
    // reports it.
    if need >= p.max_substeps as f32 {
        return p.max_substeps;
    }
    (need as u32).max(p.substeps)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn still_hands() -> [predict::FramePoses; 2] {
        let q = [0.0, 0.0, 0.0, 1.0];
        [(([0.0; 3], q), ([0.0; 3], q)); 2]
    }

    #[test]
    fn a_frame_takes_substeps_for_relative_motion_only() {
        // The fixed count spelled out, so the figures below do not move with the default.
        let off = SimParams {
            substeps: 4,
            ..SimParams::default()
        };
        let p = SimParams {
            substep_travel: 0.004,
            ..off.clone()
        };
        // Off: the fixed count whatever moves.
        assert_eq!(
            frame_substeps(&off, &[[0.0, 0.0, -3.0], [0.0; 3]], &still_hands(), &[]),
            4
        );
        // At rest, and a sheet falling whole at 3 m/s: the fixed 4.
        assert_eq!(frame_substeps(&p, &[[0.0; 3]; 3], &still_hands(), &[]), 4);
        assert_eq!(
            frame_substeps(&p, &[[0.0, 0.0, -3.0]; 3], &still_hands(), &[]),
            4
        );
        // One particle of two at 1.5 m/s against the other (0.75 m/s off the mean):
        // 12.5 mm per frame, 4 mm per substep -> 4 substeps; 3 m/s -> 7 (25 mm / 4 mm).
        assert_eq!(
            frame_substeps(&p, &[[1.5, 0.0, 0.0], [0.0; 3]], &still_hands(), &[]),
            4
        );
        assert_eq!(
            frame_substeps(&p, &[[3.0, 0.0, 0.0], [0.0; 3]], &still_hands(), &[]),
            7
        );
        // A hand moving 3 cm in the frame over a cloth at rest: 8 substeps if it holds
        // the cloth, none more if it does not.
        let mut hands = still_hands();
        hands[1].1.0 = [0.03, 0.0, 0.0];
        let held_by = |hand: u8| Hold {
            particle: 0,
            hand,
            offset: [0.0; 3],
        };
        assert_eq!(frame_substeps(&p, &[[0.0; 3]; 2], &hands, &[held_by(2)]), 8);
        assert_eq!(frame_substeps(&p, &[[0.0; 3]; 2], &hands, &[held_by(1)]), 4);
        // Capped; a NaN (a diverged state, which the step reports) takes the fixed count.
        assert_eq!(
            frame_substeps(&p, &[[30.0, 0.0, 0.0], [0.0; 3]], &still_hands(), &[]),
            16
        );
        assert_eq!(
            frame_substeps(&p, &[[f32::NAN, 0.0, 0.0], [0.0; 3]], &still_hands(), &[]),
            4
        );
    }
}
