//! Static rigid colliders with position-based friction.

use crate::math::{V3, add, axpy, dot, norm2, scale, sub};

/// Static and dynamic (kinetic) friction coefficients, applied to the displacement of a
/// contact over a substep (Coulomb: tangential correction at most `coefficient * normal
/// correction`).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Friction {
    /// Tangential displacement within `static_coefficient * normal correction` is
    /// cancelled (the contact sticks).
    pub static_coefficient: f32,
    /// Otherwise the tangential displacement shortens by `dynamic_coefficient * normal
    /// correction` (it slides).
    pub dynamic_coefficient: f32,
}

impl Default for Friction {
    fn default() -> Self {
        Self {
            static_coefficient: 0.6,
            dynamic_coefficient: 0.4,
        }
    }
}

/// Collider geometry in the world frame (m).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub enum Shape {
    /// Everything below `z = height` is solid.
    HalfSpace {
        /// Height of the surface (m).
        height: f32,
    },
    /// Axis-aligned box (a table: top face at `center.z + half_extents.z`).
    Box {
        /// Box centre (m).
        center: [f32; 3],
        /// Half sizes along x, y, z (m).
        half_extents: [f32; 3],
    },
    /// Capsule around the segment `a`-`b` (a bar or rod).
    Capsule {
        /// Segment start (m).
        a: [f32; 3],
        /// Segment end (m).
        b: [f32; 3],
        /// Radius (m).
        radius: f32,
    },
}

/// A static collider.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Collider {
    /// Geometry.
    pub shape: Shape,
    /// Friction against the cloth.
    pub friction: Friction,
}

impl Collider {
    /// A table box with its top face at `top_z`, centred at `(x, y)`, half sizes `hx, hy`
    /// and 0.4 m deep, default friction.
    pub fn table(center_xy: [f32; 2], half_xy: [f32; 2], top_z: f32) -> Self {
        Self {
            shape: Shape::Box {
                center: [center_xy[0], center_xy[1], top_z - 0.4],
                half_extents: [half_xy[0], half_xy[1], 0.4],
            },
            friction: Friction::default(),
        }
    }

    /// An infinite floor at `height`, default friction.
    pub fn floor(height: f32) -> Self {
        Self {
            shape: Shape::HalfSpace { height },
            friction: Friction::default(),
        }
    }

    /// Signed distance of `p` to the surface and the outward normal.
    #[inline]
    pub(crate) fn distance(&self, p: V3) -> (f32, V3) {
        match self.shape {
            Shape::HalfSpace { height } => (p[2] - height, [0.0, 0.0, 1.0]),
            Shape::Box {
                center,
                half_extents,
            } => box_distance(p, center, half_extents),
            Shape::Capsule { a, b, radius } => {
                let ab = sub(b, a);
                let l2 = norm2(ab);
                let t = if l2 > 0.0 {
                    (dot(sub(p, a), ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let mut q = a;
                axpy(&mut q, t, ab);
                let d = sub(p, q);
                let l = norm2(d).sqrt();
                if l > 1e-12 {
                    (l - radius, scale(d, 1.0 / l))
                } else {
                    (-radius, [0.0, 0.0, 1.0])
                }
            }
        }
    }
}

/// True if `shape` is a box and `p` lies more than `radius` outside it along one axis:
/// then [`box_distance`] is more than `radius` too (bit for bit: it is at least that
/// axis' excess, as `sqrt(x * x) == x` in floating point), with no square root or
/// division (most of a cloth above a table, or on a layer, is not in contact with it).
#[inline]
fn box_is_beyond(shape: Shape, p: V3, radius: f32) -> bool {
    let Shape::Box {
        center: c,
        half_extents: h,
    } = shape
    else {
        return false;
    };
    (0..3).any(|k| (p[k] - c[k]).abs() - h[k] > radius)
}

fn box_distance(p: V3, c: V3, h: V3) -> (f32, V3) {
    let d = [p[0] - c[0], p[1] - c[1], p[2] - c[2]];
    let q = [d[0].abs() - h[0], d[1].abs() - h[1], d[2].abs() - h[2]];
    if q[0] <= 0.0 && q[1] <= 0.0 && q[2] <= 0.0 {
        // Inside: leave through the nearest face.
        let mut k = 2;
        if q[0] > q[k] {
            k = 0;
        }
        if q[1] > q[k] {
            k = 1;
        }
        let mut n = [0.0; 3];
        n[k] = if d[k] >= 0.0 { 1.0 } else { -1.0 };
        (q[k], n)
    } else {
        let o = [q[0].max(0.0), q[1].max(0.0), q[2].max(0.0)];
        let l = norm2(o).sqrt();
        let n = [
            o[0] * d[0].signum() / l,
            o[1] * d[1].signum() / l,
            o[2] * d[2].signum() / l,
        ];
        (l, n)
    }
}

/// Per-particle contact of the current substep: total push-out depth (m), the normal of
/// the last push and its friction. Friction is applied to the positions once all the
/// substep's projections are done (see [`ContactSlices::apply_friction`]).
#[derive(Debug, Default, Clone)]
pub(crate) struct Contacts {
    pub depth: Vec<f32>,
    pub normal: Vec<V3>,
    pub friction: Vec<Friction>,
}

impl Contacts {
    pub fn new(n: usize) -> Self {
        Self {
            depth: vec![0.0; n],
            normal: vec![[0.0; 3]; n],
            friction: vec![Friction::default(); n],
        }
    }

    pub fn clear(&mut self) {
        self.depth.iter_mut().for_each(|d| *d = 0.0);
    }

    #[inline]
    fn record(&mut self, i: usize, pen: f32, n: V3, f: Friction) {
        self.depth[i] += pen;
        self.normal[i] = n;
        self.friction[i] = f;
    }

    /// The contacts of particles `r`.
    pub fn slices(&mut self, r: std::ops::Range<usize>) -> ContactsMut<'_> {
        ContactsMut {
            depth: &mut self.depth[r.clone()],
            normal: &mut self.normal[r.clone()],
            friction: &mut self.friction[r],
        }
    }
}

/// The contacts of a range of particles, for reading (friction).
#[derive(Debug, Clone, Copy)]
pub(crate) struct ContactSlices<'a> {
    depth: &'a [f32],
    normal: &'a [V3],
    friction: &'a [Friction],
}

impl<'a> ContactSlices<'a> {
    /// The contacts of particles `r`.
    pub fn of(c: &'a Contacts, r: std::ops::Range<usize>) -> Self {
        Self {
            depth: &c.depth[r.clone()],
            normal: &c.normal[r.clone()],
            friction: &c.friction[r],
        }
    }

    /// Coulomb friction at the position level (Macklin et al. 2014, "Unified particle
    /// physics for real-time applications", §6.1) for the particles of the range that
    /// touched a collider during the substep: the tangential part of the substep's
    /// displacement `x - prev` is cancelled while it is within `static * depth` (the
    /// normal correction the collider made), else shortened by `dynamic * depth`. The
    /// velocity derived from the positions then carries the same friction, and a contact
    /// inside the friction cone does not move at all, whatever the substep count.
    pub fn apply_friction(self, x: &mut [V3], prev: &[V3]) {
        let n = x.len();
        let (depth, normal, friction) = (&self.depth[..n], &self.normal[..n], &self.friction[..n]);
        let prev = &prev[..n];
        for ((((xi, pi), &d), &n), &f) in
            x.iter_mut().zip(prev).zip(depth).zip(normal).zip(friction)
        {
            if d <= 0.0 {
                continue;
            }
            let mut dx = sub(*xi, *pi);
            if coulomb(&mut dx, d, n, f) {
                *xi = add(*pi, dx);
            }
        }
    }
}

/// The contacts of a range of particles, for recording.
#[derive(Debug)]
pub(crate) struct ContactsMut<'a> {
    depth: &'a mut [f32],
    normal: &'a mut [V3],
    friction: &'a mut [Friction],
}

impl ContactsMut<'_> {
    #[inline]
    fn record(&mut self, i: usize, pen: f32, n: V3, f: Friction) {
        self.depth[i] += pen;
        self.normal[i] = n;
        self.friction[i] = f;
    }
}

/// Coulomb friction on the displacement `dx` of a contact with normal `n` and normal
/// correction `dn` (m): a tangential part within `static * dn` is cancelled, else
/// shortened by `dynamic * dn`. Returns false if `dx` has no tangential part (unchanged).
#[inline]
fn coulomb(dx: &mut V3, dn: f32, n: V3, f: Friction) -> bool {
    let xn = dot(*dx, n);
    let mut xt = *dx;
    axpy(&mut xt, -xn, n);
    let s2 = norm2(xt);
    if s2 <= 0.0 {
        return false;
    }
    let s = s2.sqrt();
    let Friction {
        static_coefficient: mu_s,
        dynamic_coefficient: mu_k,
    } = f;
    let k = if s <= mu_s * dn {
        1.0
    } else {
        (mu_k * dn / s).min(1.0)
    };
    axpy(dx, -k, xt);
    true
}

/// Pushes particles out of every collider to `radius`, recording the contacts. With
/// `par` (and the `parallel` feature) the particles are split into chunks run on the
/// rayon pool; each particle meets the colliders in order either way, so the result is
/// the same.
pub(crate) fn project_colliders(
    colliders: &[Collider],
    x: &mut [V3],
    w: &[f32],
    radius: f32,
    contacts: &mut Contacts,
    par: bool,
) {
    #[cfg(feature = "parallel")]
    if par && rayon::current_num_threads() > 1 {
        use rayon::prelude::*;
        const C: usize = crate::solver::PARTICLE_CHUNK;
        let Contacts {
            depth,
            normal,
            friction,
        } = contacts;
        x.par_chunks_mut(C)
            .zip(w.par_chunks(C))
            .zip(depth.par_chunks_mut(C))
            .zip(normal.par_chunks_mut(C))
            .zip(friction.par_chunks_mut(C))
            .for_each(|((((x, w), depth), normal), friction)| {
                let c = ContactsMut {
                    depth,
                    normal,
                    friction,
                };
                colliders_chunk(colliders, x, w, radius, c)
            });
        return;
    }
    let _ = par;
    let n = x.len();
    colliders_chunk(colliders, x, w, radius, contacts.slices(0..n));
}

fn colliders_chunk(
    colliders: &[Collider],
    x: &mut [V3],
    w: &[f32],
    radius: f32,
    mut c: ContactsMut<'_>,
) {
    for col in colliders {
        if let Shape::HalfSpace { height } = col.shape {
            // The common table case, kept branch-light.
            let floor = height + radius;
            let n = x.len();
            let (w, depth, normal, friction) = (
                &w[..n],
                &mut c.depth[..n],
                &mut c.normal[..n],
                &mut c.friction[..n],
            );
            let slots = depth.iter_mut().zip(normal).zip(friction);
            for ((xi, &wi), ((d, nm), f)) in x.iter_mut().zip(w).zip(slots) {
                let pen = floor - xi[2];
                if pen > 0.0 && wi > 0.0 {
                    xi[2] = floor;
                    *d += pen;
                    *nm = [0.0, 0.0, 1.0];
                    *f = col.friction;
                }
            }
            continue;
        }
        for i in 0..x.len() {
            if w[i] == 0.0 || box_is_beyond(col.shape, x[i], radius) {
                continue;
            }
            let (d, n) = col.distance(x[i]);
            let pen = radius - d;
            if pen > 0.0 {
                axpy(&mut x[i], pen, n);
                c.record(i, pen, n, col.friction);
            }
        }
    }
}

/// Keeps mesh edges out of capsules (a bar thinner than the particle spacing would
/// otherwise slip between two particles): the closest point of each edge to the capsule
/// axis is pushed out to `capsule radius + radius`, the push shared by the two ends by
/// their barycentric weight and inverse mass. Only edges with an end near a capsule are
/// tested.
pub(crate) fn project_capsule_edges(
    colliders: &[Collider],
    edges: &[[u32; 2]],
    max_edge: f32,
    x: &mut [V3],
    w: &[f32],
    radius: f32,
    contacts: &mut Contacts,
) {
    for col in colliders {
        let Shape::Capsule { a, b, radius: cr } = col.shape else {
            continue;
        };
        let reach = cr + radius;
        let near = reach + max_edge;
        let lo = [0, 1, 2].map(|k| a[k].min(b[k]) - near);
        let hi = [0, 1, 2].map(|k| a[k].max(b[k]) + near);
        for e in edges {
            let (i, j) = (e[0] as usize, e[1] as usize);
            let (wi, wj) = (w[i], w[j]);
            if wi + wj == 0.0 {
                continue;
            }
            let (pi, pj) = (x[i], x[j]);
            // Cheap reject: an end outside the capsule's box grown by an edge length.
            if (0..3).any(|k| pi[k] < lo[k] || pi[k] > hi[k]) {
                continue;
            }
            let (s, c) = closest_segment_segment(pi, pj, a, b);
            let q = add(pi, scale(sub(pj, pi), s));
            let d = sub(q, c);
            let l2 = norm2(d);
            if l2 >= reach * reach {
                continue;
            }
            let l = l2.sqrt();
            if l <= 1e-9 {
                continue;
            }
            let pen = reach - l;
            let n = scale(d, 1.0 / l);
            let (bi, bj) = (1.0 - s, s);
            let den = wi * bi * bi + wj * bj * bj;
            if den <= 0.0 {
                continue;
            }
            let k = pen / den;
            for (p, wp, bp) in [(i, wi, bi), (j, wj, bj)] {
                if wp > 0.0 && bp > 0.0 {
                    axpy(&mut x[p], wp * bp * k, n);
                    contacts.record(p, wp * bp * bp * k, n, col.friction);
                }
            }
        }
    }
}

/// Parameters `(s, point on cd)` of the closest points between segments `p0 p1` and
/// `c d` (Ericson, Real-Time Collision Detection 5.1.9); `s` is along `p0 p1`.
fn closest_segment_segment(p0: V3, p1: V3, c: V3, d: V3) -> (f32, V3) {
    let d1 = sub(p1, p0);
    let d2 = sub(d, c);
    let r = sub(p0, c);
    let (a, e, f) = (dot(d1, d1), dot(d2, d2), dot(d2, r));
    let (s, t) = if a <= 1e-12 && e <= 1e-12 {
        (0.0, 0.0)
    } else if a <= 1e-12 {
        (0.0, (f / e).clamp(0.0, 1.0))
    } else {
        let cc = dot(d1, r);
        if e <= 1e-12 {
            ((-cc / a).clamp(0.0, 1.0), 0.0)
        } else {
            let b = dot(d1, d2);
            let denom = a * e - b * b;
            let mut s = if denom > 1e-12 {
                ((b * f - cc * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t = (b * s + f) / e;
            if t < 0.0 {
                t = 0.0;
                s = (-cc / a).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((b - cc) / a).clamp(0.0, 1.0);
            }
            (s, t)
        }
    };
    (s, add(c, scale(d2, t)))
}

/// Particles within `radius + margin` of any collider.
pub(crate) fn count_contacts(colliders: &[Collider], x: &[V3], reach: f32) -> u32 {
    x.iter()
        .filter(|&&p| colliders.iter().any(|c| c.distance(p).0 < reach))
        .count() as u32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A particle the box test skips has no contact by the distance either: random points
    /// around a table, many just beyond `radius` of a face, edge or corner.
    #[test]
    fn a_particle_beyond_a_box_is_not_in_contact() {
        let table = Collider::table([0.1, -0.2], [0.8, 0.6], 0.0);
        let mut s = 0x853c_49e6_748f_ea9bu64;
        let mut unit = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 40) as f32 / (1u64 << 23) as f32 - 1.0
        };
        let radius = 0.0015;
        let mut skipped = 0;
        for k in 0..200_000 {
            let near = |c: f32, unit: f32| c + radius * (1.0 + 0.01 * unit);
            let p = match k % 3 {
                0 => [unit(), unit(), 0.05 * unit()],
                1 => [0.1 + 0.5 * unit(), -0.2 + 0.4 * unit(), near(0.0, unit())],
                _ => [near(0.9, unit()), near(0.4, unit()), near(0.0, unit())],
            };
            if box_is_beyond(table.shape, p, radius) {
                skipped += 1;
                let (d, _) = table.distance(p);
                let pen = radius - d;
                assert!(pen <= 0.0, "{p:?}: {d}");
            }
        }
        assert!(skipped > 50_000, "{skipped}");
    }

    #[test]
    fn box_and_capsule_distances() {
        let t = Collider::table([0.0, 0.0], [0.5, 0.5], 0.0);
        let (d, n) = t.distance([0.1, 0.0, 0.01]);
        assert!((d - 0.01).abs() < 1e-6 && n == [0.0, 0.0, 1.0]);
        let (d, n) = t.distance([0.1, 0.0, -0.01]);
        assert!((d + 0.01).abs() < 1e-6 && n == [0.0, 0.0, 1.0]);
        let (d, _) = t.distance([0.6, 0.0, 0.0]);
        assert!((d - 0.1).abs() < 1e-6);
        let bar = Collider {
            shape: Shape::Capsule {
                a: [-1.0, 0.0, 1.0],
                b: [1.0, 0.0, 1.0],
                radius: 0.02,
            },
            friction: Friction::default(),
        };
        let (d, n) = bar.distance([0.3, 0.0, 1.1]);
        assert!((d - 0.08).abs() < 1e-6 && (n[2] - 1.0).abs() < 1e-6);
    }
}
