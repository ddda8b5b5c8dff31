//! Solver, material, contact and grasp parameters. Units are stated per field.

use crate::error::{Result, check};

/// Everything [`crate::Solver`] needs besides the mesh and the world. `Default` gives the
/// reference setup: 60 Hz frames, 4 substeps x 1 iteration, near-inextensible cloth.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct SimParams {
    /// Frame duration in seconds (one [`crate::Solver::step`]).
    pub dt: f32,
    /// Substeps per frame; XPBD multipliers are reset at every substep.
    pub substeps: u32,
    /// Gauss-Seidel iterations per substep.
    pub iterations: u32,
    /// Largest distance (m) the fastest particle or a holding hand may travel in one
    /// substep, relative to the cloth's mean motion: a frame where either would go
    /// farther takes more substeps than `substeps`, up to `max_substeps` (a displacement
    /// bound per substep, after Vertex Block Descent's bounds, Chen et al. 2024: at the
    /// defaults a pile landing at 1.5 m/s moves 6 mm per substep, two cloth thicknesses,
    /// and passes through itself). 0 keeps `substeps` fixed. With one iteration per
    /// substep, the frames that take more substeps also bend stiffer (docs/physics.md,
    /// "More substeps make the same compliance stiffer").
    pub substep_travel: f32,
    /// Most substeps a frame takes under `substep_travel`.
    pub max_substeps: u32,
    /// Gravity in m/s² (world frame, z up).
    pub gravity: [f32; 3],
    /// Global velocity damping in 1/s (velocity scaled by `1 - damping * h` per substep).
    pub damping: f32,
    /// Free particles slower than this (m/s) at the end of a substep have their velocity
    /// zeroed (sleeping), which stops resting cloth from creeping; 0 disables.
    pub sleep_threshold: f32,
    /// Frame-level sleeping: while no hand holds the cloth, a free particle that has
    /// stayed within this distance (m) of one point for `sleep_frames` frames is held
    /// there (position kept, velocity zeroed) until a step moves it farther; this stops
    /// resting layers that jitter in place (and, with `freeze`, the whole cloth sleeps
    /// once every particle does). 0 disables both.
    pub sleep_radius: f32,
    /// Frames a particle must stay within `sleep_radius` before it sleeps (at 60 Hz,
    /// 15 frames is 0.25 s: with the default 1 mm radius, a mean speed under 4 mm/s,
    /// below the 5 mm/s the scenario suite calls resting).
    pub sleep_frames: u32,
    /// Whole-cloth sleep: once every free particle sleeps and none has drifted half
    /// of `sleep_radius` over `sleep_frames` frames (and the cloth has no crossings), the
    /// steps are skipped until a hand holds the cloth or the caller changes the state
    /// (`StepReport::frozen`). Off, a resting cloth is solved every frame as before.
    pub freeze: bool,
    /// Cloth material.
    pub material: Material,
    /// Air drag and lift.
    pub aero: Aero,
    /// Collision and self-collision settings.
    pub contact: ContactParams,
    /// Controller grasp settings.
    pub grasp: GraspParams,
    /// Optional, costlier diagnostics.
    pub diagnostics: Diagnostics,
    /// Particles per constraint block (at least 1). Stretch, shear and bending
    /// constraints are grouped by their lowest particle index into blocks of this many
    /// indices; blocks that touch disjoint particle ranges are swept at the same time with
    /// the `parallel` feature, each block Gauss-Seidel colour by colour. A mesh with at
    /// most this many particles is one block. The value sets the sweep order, so results
    /// depend on it, but never on the feature or the thread count. Attachment colours
    /// with at least this many constraints are projected with rayon too.
    pub block_particles: u32,
    /// Mesh refinement of grid cloths (1 or 2). At 2 the solver simulates the
    /// `(2 rows - 1) x (2 cols - 1)` grid whose even-index particles are the mesh's
    /// particles: grasps, colliders and self-contact act on the fine particles, and the
    /// [`crate::ClothState`] the caller sees holds the even-index ones (the recorded
    /// layout is unchanged). A crease can then be one fine edge (half the mesh spacing)
    /// wide, and both diagonals of every mesh quad are lines of fine edges. About four
    /// times the cost. Ignored for meshes not built by [`crate::ClothMesh::grid`].
    pub refine: u32,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            dt: 1.0 / 60.0,
            substeps: 4,
            iterations: 1,
            substep_travel: 0.0,
            max_substeps: 16,
            gravity: [0.0, 0.0, -9.81],
            damping: 0.2,
            sleep_threshold: 0.002,
            sleep_radius: 0.001,
            sleep_frames: 15,
            freeze: true,
            material: Material::default(),
            aero: Aero::default(),
            contact: ContactParams::default(),
            grasp: GraspParams::default(),
            diagnostics: Diagnostics::default(),
            block_particles: 512,
            refine: 1,
        }
    }
}

/// Constraint compliances (inverse stiffness, m/N) and limits.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Material {
    /// Compliance of the mesh edges (m/N); 0 is inextensible.
    pub stretch_compliance: f32,
    /// Compliance of the cross diagonals of quads (m/N).
    pub shear_compliance: f32,
    /// Compliance of the isometric bending constraints (m/N). The default, 0.5, gives
    /// the dataset napkin a cotton napkin's bending length, about 3 cm in the
    /// cantilever test (`napkin_bending_length_is_that_of_cotton`); 100 is chiffon
    /// (1 cm). It is per constraint, so a finer mesh needs a smaller value for the same
    /// cloth.
    pub bend_compliance: f32,
    /// Bending plasticity (as Obi's plastic yield and creep): where the discrete
    /// curvature `|K x|` of a bending constraint exceeds its rest value by more than
    /// `bend_yield` times the edge length, the rest value creeps toward it at
    /// `bend_creep` (1/s, fraction of the excess per second). A crease held for a moment
    /// sets, so a folded flap does not spring back; gentle drapes stay elastic.
    pub bend_yield: f32,
    /// Creep rate of bending plasticity (1/s); 0 disables plasticity.
    pub bend_creep: f32,
    /// Deformation-rate gate of the bending creep (m/s; `None`, the default, creeps
    /// everywhere): a bending element creeps only while each of its four particles
    /// moves within this speed of their mean velocity. A fold carried rigidly still
    /// sets; the rolling loop of a flap being laid (one wing moving, the other lying
    /// still) does not leave plastic memory on every line it passes, which pulls the
    /// crease back toward the corner after the release (docs/physics.md, "Release
    /// slip"). 0.02 with `bend_set_whole` and `bend_yield` 0.1 reaches 110 of 123
    /// generated demonstrations (101 with the defaults) but fails 4 more scenarios.
    pub bend_creep_gate: Option<f32>,
    /// Past the yield, creep the whole excess while an element bends further (a held
    /// crease sets completely), not only the part over `bend_yield` (the default,
    /// false: a held crease keeps an elastic excess of exactly the yield). Unbending
    /// creeps as before.
    pub bend_set_whole: bool,
    /// Fraction of the rest length a warp or weft edge (a mesh edge that is not a quad
    /// diagonal) may shorten without resistance (0..1). Cloth buckles instead of resisting
    /// compression; with 0, a cloth that lands crumpled keeps compressed edges pushing
    /// against stretched ones. Keep it small: every unresisted percent lets a particle
    /// tent up out of a compressed patch (10 % allows 11 mm tents on the napkin).
    pub max_compression: f32,
    /// Compression set (1/s; 0, the default, is off): a warp or weft edge held shorter
    /// than `max_compression` allows (a layer squeezed by the flap above it and held by
    /// the table's friction) lowers its minimum toward its length at this rate, and
    /// raises it again as far as it lengthens. A squeezed layer then stays where it was
    /// left instead of pushing a fold back when the hand lets go (docs/physics.md,
    /// "Release slip"). Needs `fold_shortening` (the edges it applies to).
    pub compression_set: f32,
    /// Fraction of the rest length a quad diagonal (the mesh diagonal of a quad and its
    /// shear diagonal, the cloth's bias direction) may shorten without resistance (0..=1),
    /// never below the contact thickness. At 1 the diagonals resist only extension (which
    /// still resists shear: shearing a quad lengthens one of its diagonals), so the cloth
    /// can crease across a quad, as woven cloth does along any line; the napkin's 2.6 cm
    /// quads are far coarser than a real crease. Lower values prop a diagonal crease open
    /// into a loop: at 0.1 a folded corner's crease stands 3 cm high.
    pub diagonal_compression: f32,
    /// Fold-dependent shortening of warp and weft edges: an edge whose line through its
    /// collinear neighbours turns by `phi` may shorten to `cos(phi / 2)` of its rest
    /// length (never below one thickness), the chord of an edge folded about its middle.
    /// A fold whose crease falls between two particle rows then lies flat instead of
    /// standing the strip between them up as a wall one edge (26 mm) high, while a flat
    /// or gently curved cloth keeps `max_compression` (docs/physics.md, "Creases between
    /// particle rows"). Default true.
    pub fold_shortening: bool,
    /// Long-range attachments to kinematic particles: a particle may be at most
    /// `tether_scale` times its rest distance from its nearest kinematic particle.
    /// `None` disables them.
    pub tether_scale: Option<f32>,
    /// Strain limiting: after a step that ends with an edge stretched by more than this
    /// fraction, the next step's last substep pulls over-stretched stretch and shear
    /// constraints back to `(1 + strain_limit) * rest` (position only, velocities kept;
    /// up to 8 sweeps over the over-stretched ones). One Gauss-Seidel sweep per substep
    /// cannot relax a cloth that landed crumpled, where weight hangs on long chains;
    /// this does, and costs nothing while no edge is over. `None` disables it.
    pub strain_limit: Option<f32>,
}

impl Default for Material {
    fn default() -> Self {
        Self {
            stretch_compliance: 0.0,
            shear_compliance: 1e-4,
            bend_compliance: 0.5,
            bend_yield: 0.3,
            bend_creep: 4.0,
            bend_creep_gate: None,
            bend_set_whole: false,
            max_compression: 0.02,
            compression_set: 0.0,
            diagonal_compression: 1.0,
            fold_shortening: true,
            tether_scale: Some(1.0),
            strain_limit: Some(0.01),
        }
    }
}

/// Per-triangle aerodynamics, evaluated once per frame from the frame-start velocities.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Aero {
    /// Drag coefficient (dimensionless) on the velocity component normal to a triangle.
    pub drag: f32,
    /// Lift coefficient (dimensionless).
    pub lift: f32,
    /// Air density in kg/m³.
    pub air_density: f32,
    /// Wind velocity in m/s.
    pub wind: [f32; 3],
}

impl Default for Aero {
    fn default() -> Self {
        Self {
            drag: 0.5,
            lift: 0.1,
            air_density: 1.2,
            wind: [0.0; 3],
        }
    }
}

/// Collision settings shared by all colliders and self-collision.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct ContactParams {
    /// Cloth thickness in metres: particles keep `thickness / 2` from colliders and
    /// `thickness` from non-adjacent cloth triangles.
    pub thickness: f32,
    /// Extra distance (m) at which contacts are counted and self-collision candidates are
    /// gathered (once per frame).
    pub margin: f32,
    /// Particle-triangle self-collision with layer-order preservation.
    pub self_collision: bool,
    /// Friction coefficient between cloth layers. The default 0.5 is cotton on cotton's
    /// static coefficient as textile tables give it (0.51); at 0.3 (the default until
    /// 2026-12-18) the top layer of a folded napkin slid over the bottom one when the
    /// fold edge was laid on the open edge (docs/physics.md, "The strip fold at the
    /// fold ends").
    pub self_friction: f32,
    /// Untangling by global intersection analysis (Baraff, Witkin and Kass 2003): the
    /// mesh edges through non-adjacent triangles are cut out of the mesh graph, every
    /// part but the largest that they enclose is the part that went through, and its
    /// self-contacts with the layer it went through get their side memory reversed, so
    /// the contacts push it back instead of holding the tangle. Needs `self_collision`.
    /// Off by default: on the scenario suite it does not yet lower the crossings at
    /// rest (docs/physics.md, "Untangling").
    pub untangle: bool,
    /// Frames between two intersection checks while the cloth is intersection free
    /// (at least 1); while it is not, every frame is checked.
    pub untangle_every: u32,
    /// Largest push (m) of one reversed contact in one projection: a tangle comes
    /// undone over a few frames instead of in one jerk that overstretches the cloth.
    pub untangle_step: f32,
    /// Crease-aware exclusion of near-neighbour self-contacts. A particle-triangle pair
    /// whose particle shares a mesh edge with a vertex of the triangle, or an edge pair
    /// with an end of one next to an end of the other, is a pair across a tight fold of
    /// the cloth itself. Such a pair is skipped only when its closest points lie within
    /// this distance (m) of each other at rest, that is along the surface: a crease
    /// cannot be sharper than one mesh edge, so pairs closer than about one edge are the
    /// crease's own apex and are left to bending and stretch, while a flap folded back
    /// onto its neighbours further along is kept a thickness off them (frictionless: on a
    /// mesh whose crease loop is one edge wide, friction there holds the loop open as a
    /// wall). `None` (default): 0.99 of the shortest mesh edge (26.0 mm on the napkin).
    /// A distance larger than the cloth skips every near pair (the behaviour before
    /// issue 10's crease work: on the scenario suite, about twice the crossings at rest;
    /// docs/physics.md, "Crease-aware self-contact").
    pub crease_reach: Option<f32>,
}

impl Default for ContactParams {
    fn default() -> Self {
        Self {
            thickness: 0.003,
            margin: 0.005,
            self_collision: true,
            self_friction: 0.5,
            untangle: false,
            untangle_every: 4,
            untangle_step: 0.001,
            crease_reach: None,
        }
    }
}

/// How controllers pick and hold particles.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct GraspParams {
    /// Trigger value (0..1) above which a released controller grasps.
    pub grasp_threshold: f32,
    /// Trigger value below which a grasping controller releases (< `grasp_threshold`).
    pub release_threshold: f32,
    /// P grasp: if no particle is within `pinch_radius` of the tool point, the pinch
    /// centres on the nearest particle within this distance (m) of it instead.
    pub point_radius: f32,
    /// P grasp: every particle within this distance (m) of the pinch point (the tool
    /// point, or the nearest particle if none is that close) is taken, through every
    /// layer stacked there, as fingers close on a fold; 0 takes just the nearest
    /// particle. The default 2 cm is under the napkin's 2.6 cm spacing, so a pinch on
    /// a particle takes it and what lies on or under it, and a pinch between particles
    /// takes those around it.
    pub pinch_radius: f32,
    /// A grasp point counts as held (the [`crate::GraspRegistry`] flag) when its
    /// controller holds one of its particles or any particle whose rest position is
    /// within this distance (m) of one of them: a pinch 1-2 cm off a corner is recorded
    /// as that corner held. 0 flags only the point's own particles.
    pub held_radius: f32,
    /// L grasp: half length (m) of the segment along the controller x-axis.
    pub line_half_length: f32,
    /// L grasp: particles within this distance (m) of the segment are taken.
    pub line_radius: f32,
    /// Tool point in the controller frame (m).
    pub tool_offset: [f32; 3],
}

impl Default for GraspParams {
    fn default() -> Self {
        Self {
            grasp_threshold: 0.5,
            release_threshold: 0.3,
            point_radius: 0.04,
            pinch_radius: 0.02,
            held_radius: 0.03,
            line_half_length: 0.05,
            line_radius: 0.02,
            tool_offset: [0.0; 3],
        }
    }
}

/// Diagnostics that cost extra time per step.
#[derive(Debug, Clone, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(default, deny_unknown_fields))]
pub struct Diagnostics {
    /// Compute [`crate::StepReport::min_gap`] (a spatial-hash pass at the end of the step).
    pub min_gap: bool,
}

impl SimParams {
    /// Checks ranges; called by [`crate::Solver::new`].
    ///
    /// # Errors
    /// [`crate::SimError::InvalidParam`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        let fin = |x: f32| x.is_finite();
        check(fin(self.dt) && self.dt > 0.0, "dt", self.dt as f64)?;
        check(
            (1..=1000).contains(&self.substeps),
            "substeps",
            self.substeps as f64,
        )?;
        check(
            (1..=1000).contains(&self.iterations),
            "iterations",
            self.iterations as f64,
        )?;
        let travel = self.substep_travel;
        check(
            fin(travel) && travel >= 0.0,
            "substep_travel",
            travel as f64,
        )?;
        check(
            (1..=1000).contains(&self.max_substeps)
                && (travel == 0.0 || self.max_substeps >= self.substeps),
            "max_substeps",
            self.max_substeps as f64,
        )?;
        check(
            self.block_particles >= 1,
            "block_particles",
            self.block_particles as f64,
        )?;
        check((1..=2).contains(&self.refine), "refine", self.refine as f64)?;
        for g in self.gravity {
            check(fin(g), "gravity", g as f64)?;
        }
        check(
            fin(self.damping) && self.damping >= 0.0,
            "damping",
            self.damping as f64,
        )?;
        let st = self.sleep_threshold;
        check(fin(st) && st >= 0.0, "sleep_threshold", st as f64)?;
        let sr = self.sleep_radius;
        check(fin(sr) && sr >= 0.0, "sleep_radius", sr as f64)?;
        let m = &self.material;
        for (name, v) in [
            ("material.stretch_compliance", m.stretch_compliance),
            ("material.shear_compliance", m.shear_compliance),
            ("material.bend_compliance", m.bend_compliance),
        ] {
            check(fin(v) && v >= 0.0, name, v as f64)?;
        }
        check(
            fin(m.bend_yield) && m.bend_yield >= 0.0,
            "material.bend_yield",
            m.bend_yield as f64,
        )?;
        check(
            fin(m.bend_creep) && m.bend_creep >= 0.0,
            "material.bend_creep",
            m.bend_creep as f64,
        )?;
        let mc = m.max_compression;
        check(
            fin(mc) && (0.0..1.0).contains(&mc),
            "material.max_compression",
            mc as f64,
        )?;
        check(
            fin(m.compression_set) && m.compression_set >= 0.0,
            "material.compression_set",
            m.compression_set as f64,
        )?;
        let dc = m.diagonal_compression;
        check(
            fin(dc) && (0.0..=1.0).contains(&dc),
            "material.diagonal_compression",
            dc as f64,
        )?;
        if let Some(g) = m.bend_creep_gate {
            check(fin(g) && g >= 0.0, "material.bend_creep_gate", g as f64)?;
        }
        if let Some(s) = m.strain_limit {
            check(fin(s) && s >= 0.0, "material.strain_limit", s as f64)?;
        }
        if let Some(s) = m.tether_scale {
            check(fin(s) && s >= 1.0, "material.tether_scale", s as f64)?;
        }
        let a = &self.aero;
        check(fin(a.drag) && a.drag >= 0.0, "aero.drag", a.drag as f64)?;
        check(fin(a.lift) && a.lift >= 0.0, "aero.lift", a.lift as f64)?;
        check(
            fin(a.air_density) && a.air_density >= 0.0,
            "aero.air_density",
            a.air_density as f64,
        )?;
        for w in a.wind {
            check(fin(w), "aero.wind", w as f64)?;
        }
        let c = &self.contact;
        check(
            fin(c.thickness) && c.thickness > 0.0,
            "contact.thickness",
            c.thickness as f64,
        )?;
        check(
            fin(c.margin) && c.margin >= 0.0,
            "contact.margin",
            c.margin as f64,
        )?;
        let sf = c.self_friction;
        check(fin(sf) && sf >= 0.0, "contact.self_friction", sf as f64)?;
        check(
            c.untangle_every >= 1,
            "contact.untangle_every",
            c.untangle_every as f64,
        )?;
        let us = c.untangle_step;
        check(fin(us) && us > 0.0, "contact.untangle_step", us as f64)?;
        if let Some(r) = c.crease_reach {
            check(fin(r) && r >= 0.0, "contact.crease_reach", r as f64)?;
        }
        let g = &self.grasp;
        let gt = g.grasp_threshold;
        check(
            fin(gt) && gt > 0.0 && gt <= 1.0,
            "grasp.grasp_threshold",
            gt as f64,
        )?;
        let rt = g.release_threshold;
        check(
            fin(rt) && rt >= 0.0 && rt < gt,
            "grasp.release_threshold",
            rt as f64,
        )?;
        for (name, v) in [
            ("grasp.point_radius", g.point_radius),
            ("grasp.pinch_radius", g.pinch_radius),
            ("grasp.held_radius", g.held_radius),
            ("grasp.line_half_length", g.line_half_length),
            ("grasp.line_radius", g.line_radius),
        ] {
            check(fin(v) && v >= 0.0, name, v as f64)?;
        }
        for t in g.tool_offset {
            check(fin(t), "grasp.tool_offset", t as f64)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SimError;

    #[test]
    fn a_bad_creep_gate_is_named() {
        for bad in [f32::NAN, f32::INFINITY, -0.01] {
            let mut p = SimParams::default();
            p.material.bend_creep_gate = Some(bad);
            match p.validate() {
                Err(SimError::InvalidParam { name, .. }) => {
                    assert_eq!(name, "material.bend_creep_gate")
                }
                other => panic!("{bad}: {other:?}"),
            }
        }
        let mut p = SimParams::default();
        p.material.bend_creep_gate = Some(0.02);
        p.material.bend_set_whole = true;
        assert!(p.validate().is_ok());
    }

    #[test]
    fn a_bad_compression_set_is_named() {
        for bad in [f32::NAN, f32::INFINITY, -1.0] {
            let mut p = SimParams::default();
            p.material.compression_set = bad;
            match p.validate() {
                Err(SimError::InvalidParam { name, .. }) => {
                    assert_eq!(name, "material.compression_set")
                }
                other => panic!("{bad}: {other:?}"),
            }
        }
        let mut p = SimParams::default();
        p.material.compression_set = 1.0;
        assert!(p.validate().is_ok());
    }

    #[test]
    fn a_bad_substep_travel_or_cap_is_named() {
        for bad in [f32::NAN, f32::INFINITY, -0.001] {
            let mut p = SimParams {
                substep_travel: bad,
                ..SimParams::default()
            };
            match p.validate() {
                Err(SimError::InvalidParam { name, .. }) => assert_eq!(name, "substep_travel"),
                other => panic!("{bad}: {other:?}"),
            }
            p.substep_travel = 0.004;
            assert!(p.validate().is_ok());
        }
        // A cap below the fixed substeps, or none at all, is refused once the bound is on.
        for cap in [0, 3] {
            let p = SimParams {
                substep_travel: 0.004,
                max_substeps: cap,
                ..SimParams::default()
            };
            match p.validate() {
                Err(SimError::InvalidParam { name, .. }) => assert_eq!(name, "max_substeps"),
                other => panic!("{cap}: {other:?}"),
            }
        }
    }
}
