//! GLI and dGLI of one pair of segments: the scalar reference of the spec's sections 1 and 2.

use crate::vec3::{
    Point, cross, dot, lift, norm, point_segment_distance_sq, segment_distance_sq, sub,
};
use std::f64::consts::PI;

/// The canonical forward-difference step ε = 1e-5, in the length unit of the positions.
pub const EPS: f64 = 1e-5;

/// Relative tolerance of the degenerate rules: τ = `TAU_REL` · s (spec §1.3).
pub const TAU_REL: f64 = 1e-12;

/// The value the public CloSE code returns instead of NaN ([`Method::Legacy`] only).
pub const LEGACY_SENTINEL: f64 = -10.0;

/// How the dGLI of a pair is computed.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum Method {
    /// Forward difference from the unperturbed base (spec §2.1, the canonical value with
    /// `eps = 1e-5`): `(Ω(A, B + ε e3, C, D + ε e3) − Ω(A, B, C, D)) / ε`.
    ForwardDifference {
        /// Lift ε, in the length unit of the positions (metres).
        eps: f64,
    },
    /// The exact derivative, the ε → 0 limit of the forward difference (spec §2.2).
    Analytic,
    /// The public CloSE Python code's value, for comparisons only: arcsin form, B and D lifted
    /// twice (a forward difference at 1.5 ε with ε = 1e-5), no pair classes, and NaN replaced
    /// by [`LEGACY_SENTINEL`] (spec §2.4).
    ///
    /// The operations follow numpy's (`cross`, `norm`, unclipped `arcsin`, `sign`), so the
    /// structural NaNs (zero cross products: A = C, B = D contacts, zero-length segments) are
    /// reproduced. NaNs caused by an arcsin argument rounding to 1 + ulp depend on numpy's
    /// and BLAS's exact rounding and may differ: on the public grids this mode gives −10 at
    /// (4,1) and (5,0) of the half fold, as the spec reports, but at one collinear pair of the
    /// rotated flat square instead of three.
    Legacy,
}

impl Method {
    /// The canonical method: forward difference with ε = [`EPS`].
    pub const FD: Method = Method::ForwardDifference { eps: EPS };
}

impl Default for Method {
    /// [`Method::FD`], the canonical value.
    fn default() -> Self {
        Method::FD
    }
}

/// Options of a dGLI evaluation: the method and the 1/(4π) normalisation.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DgliOptions {
    /// How the derivative is computed (default: forward difference, ε = 1e-5).
    pub method: Method,
    /// Divide by 4π (values of the Gauss linking integral instead of the raw solid angle Ω).
    /// Default `false`: raw Ω, radians per metre. The legacy sentinel is never divided.
    pub normalized: bool,
}

impl From<Method> for DgliOptions {
    fn from(method: Method) -> Self {
        DgliOptions {
            method,
            normalized: false,
        }
    }
}

impl DgliOptions {
    /// Applies the normalisation to a raw value (the legacy sentinel stays as it is).
    #[inline]
    pub(crate) fn finish(&self, raw: f64) -> f64 {
        if self.normalized && !(self.method == Method::Legacy && raw == LEGACY_SENTINEL) {
            raw / (4.0 * PI)
        } else {
            raw
        }
    }
}

/// The class of a segment pair (spec §2.5), which decides whether its dGLI is defined.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PairClass {
    /// The closed segments are farther apart than τ: the dGLI is finite (also for zero-length,
    /// collinear, parallel and planar non-crossing segments).
    Regular,
    /// The segments touch only at A = C, or only at B = D (not overlapping): the lift keeps
    /// the contact, so the dGLI is exactly 0.
    Rigid,
    /// Any other contact (B = C, A = D, crossing, T-contact, overlap, identical segments, all
    /// points coincident) or a non-finite coordinate: the dGLI is undefined (NaN).
    Singular,
}

/// The six difference vectors of a pair and the scale quantities of the degenerate rules.
struct PairGeometry {
    r12: Point,
    r34: Point,
    r13: Point,
    r14: Point,
    r23: Point,
    r24: Point,
    /// τ = 1e-12 · max(|r12|, |r34|, |r13|, |r14|, |r23|, |r24|).
    tau: f64,
}

impl PairGeometry {
    fn new(a: Point, b: Point, c: Point, d: Point) -> PairGeometry {
        let (r12, r34) = (sub(b, a), sub(d, c));
        let (r13, r14, r23, r24) = (sub(c, a), sub(d, a), sub(c, b), sub(d, b));
        let s = [
            norm(r12),
            norm(r34),
            norm(r13),
            norm(r14),
            norm(r23),
            norm(r24),
        ]
        .into_iter()
        .fold(0.0, f64::max);
        PairGeometry {
            r12,
            r34,
            r13,
            r14,
            r23,
            r24,
            tau: TAU_REL * s,
        }
    }
}

fn all_finite(points: &[Point]) -> bool {
    points.iter().flatten().all(|x| x.is_finite())
}

/// Signed solid angle Ω of the segments AB and CD, in radians, in (−2π, 2π); no 1/(4π).
///
/// Robust form of the spec (§1.3, normative): the Van Oosterom–Strackee atan2 fan over the
/// quadrangle r13, r14, r24, r23, with Ω = 0 for zero-length segments, shared endpoints and
/// coplanar pairs (within the spec's tolerances). The sign is that of
/// `((D − C) × (B − A)) · (C − A)`. Ω does not depend on the length unit. Any non-finite
/// coordinate gives NaN.
///
/// # Examples
///
/// ```
/// // Two perpendicular unit segments crossing 1 mm apart: nearly a full linking, Ω ≈ −2π.
/// let omega = dgli::gli([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 1e-3], [0.0, 1.0, 1e-3]);
/// assert!((omega + 2.0 * std::f64::consts::PI).abs() < 1e-2);
/// ```
pub fn gli(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    if !all_finite(&[a, b, c, d]) {
        return f64::NAN;
    }
    let (r12, r34) = (sub(b, a), sub(d, c));
    let (r13, r14, r23, r24) = (sub(c, a), sub(d, a), sub(c, b), sub(d, b));
    let (l1, l2) = (norm(r12), norm(r34));
    let (n13, n14, n23, n24) = (norm(r13), norm(r14), norm(r23), norm(r24));
    let r = n13.max(n14).max(n23).max(n24);
    let s = l1.max(l2).max(r);
    let tau = TAU_REL * s;
    // Rules 1-4 of spec §1.3: each case has the exact value 0.
    if s == 0.0 || l1 <= tau || l2 <= tau || n13.min(n14).min(n23).min(n24) <= tau {
        return 0.0;
    }
    if dot(cross(r34, r12), r13).abs() <= 8.0 * f64::EPSILON * l1 * l2 * r {
        return 0.0;
    }
    fan(r13, r14, r24, r23, [n13, n14, n24, n23])
}

/// Ω from the two-triangle fan of spec §1.3: `a = r13, b = r14, c = r24, d = r23`.
#[inline]
fn fan(a: Point, b: Point, c: Point, d: Point, [na, nb, nc, nd]: [f64; 4]) -> f64 {
    let (ab, ac, ad, bc, cd) = (dot(a, b), dot(a, c), dot(a, d), dot(b, c), dot(c, d));
    let n1 = dot(a, cross(b, c));
    let d1 = na * nb * nc + ab * nc + ac * nb + bc * na;
    let n2 = dot(a, cross(c, d));
    let d2 = na * nc * nd + ac * nd + ad * nc + cd * na;
    -2.0 * (n1.atan2(d1) + n2.atan2(d2))
}

/// The Gauss linking integral of the segments AB and CD: [`gli`] / (4π), in (−1/2, 1/2).
pub fn gli_normalized(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> f64 {
    gli(a, b, c, d) / (4.0 * PI)
}

/// The class of the pair AB, CD (spec §2.5), with τ = 1e-12 · s as in [`gli`].
///
/// Distances are computed between the closed segments, so the class does not depend on the
/// length unit.
///
/// # Examples
///
/// ```
/// use dgli::{PairClass, pair_class};
/// let (o, x, y) = ([0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]);
/// assert_eq!(pair_class(o, x, o, y), PairClass::Rigid); // A = C
/// assert_eq!(pair_class(o, x, x, y), PairClass::Singular); // B = C
/// assert_eq!(pair_class(o, x, y, [1.0, 1.0, 0.0]), PairClass::Regular);
/// ```
pub fn pair_class(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3]) -> PairClass {
    if !all_finite(&[a, b, c, d]) {
        return PairClass::Singular;
    }
    let f = PairGeometry::new(a, b, c, d);
    let tau2 = f.tau * f.tau;
    let r31 = sub(a, c);
    if segment_distance_sq(f.r12, f.r34, r31) > tau2 {
        return PairClass::Regular;
    }
    let near = |v: Point| dot(v, v) <= tau2;
    let (ac, ad, bc, bd) = (near(f.r13), near(f.r14), near(f.r23), near(f.r24));
    if bc || ad || (ac && bd) {
        return PairClass::Singular;
    }
    // Two straight segments sharing one point meet elsewhere only if they overlap, i.e. the
    // free end of one lies on the other.
    let overlap = if ac {
        point_segment_distance_sq(b, c, d) <= tau2 || point_segment_distance_sq(d, a, b) <= tau2
    } else if bd {
        point_segment_distance_sq(a, c, d) <= tau2 || point_segment_distance_sq(c, a, b) <= tau2
    } else {
        true // contact away from the endpoints: crossing or T-contact
    };
    if overlap {
        PairClass::Singular
    } else {
        PairClass::Rigid
    }
}

/// The dGLI of the pair AB, CD: dΩ/dε when B and D are lifted by ε·e3 (spec §2), in radians
/// per length unit (1/m for positions in metres); not normalised.
///
/// [`PairClass::Rigid`] pairs give exactly 0 and [`PairClass::Singular`] pairs NaN, for the
/// forward difference and the analytic derivative. [`Method::Legacy`] ignores the classes and
/// reproduces the public code, −10 sentinel included. Use [`dgli_pair_with`] for the 1/(4π)
/// normalisation.
///
/// # Examples
///
/// ```
/// use dgli::{Method, dgli_pair};
/// // Planar L-shaped pair (vector `pair_planar_corner_L`).
/// let (a, b, c, d) = ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.1, 0.1, 0.0], [1.1, 1.1, 0.0]);
/// let exact = dgli_pair(a, b, c, d, Method::Analytic);
/// let fd = dgli_pair(a, b, c, d, Method::FD);
/// assert!((exact - 5.585628311888049).abs() < 1e-12);
/// assert!((fd - exact).abs() < 1e-6);
/// ```
pub fn dgli_pair(a: [f64; 3], b: [f64; 3], c: [f64; 3], d: [f64; 3], method: Method) -> f64 {
    match method {
        Method::Legacy => return legacy(a, b, c, d),
        Method::ForwardDifference { .. } | Method::Analytic => {}
    }
    match pair_class(a, b, c, d) {
        PairClass::Rigid => 0.0,
        PairClass::Singular => f64::NAN,
        PairClass::Regular => match method {
            Method::ForwardDifference { eps } => {
                (gli(a, lift(b, eps), c, lift(d, eps)) - gli(a, b, c, d)) / eps
            }
            _ => analytic(a, b, c, d),
        },
    }
}

/// [`dgli_pair`] with options (method and 1/(4π) normalisation).
pub fn dgli_pair_with(
    a: [f64; 3],
    b: [f64; 3],
    c: [f64; 3],
    d: [f64; 3],
    options: impl Into<DgliOptions>,
) -> f64 {
    let options = options.into();
    options.finish(dgli_pair(a, b, c, d, options.method))
}

/// The exact derivative of the atan2 fan (spec §2.2); only meaningful for regular pairs.
pub(crate) fn analytic(a: Point, b: Point, c: Point, d: Point) -> f64 {
    let (ra, rb, rc, rd) = (sub(c, a), sub(d, a), sub(d, b), sub(c, b)); // r13 r14 r24 r23
    analytic_fan(ra, rb, rc, rd)
}

#[inline(always)]
pub(crate) fn analytic_fan(a: Point, b: Point, c: Point, d: Point) -> f64 {
    let (na, nb, nc, nd) = (norm(a), norm(b), norm(c), norm(d));
    let (ab, ac, ad, bc, cd) = (dot(a, b), dot(a, c), dot(a, d), dot(b, c), dot(c, d));
    let n1 = dot(a, cross(b, c));
    let d1 = na * nb * nc + ab * nc + ac * nb + bc * na;
    let n2 = dot(a, cross(c, d));
    let d2 = na * nc * nd + ac * nd + ad * nc + cd * na;
    // b = r14 moves by +e3 and d = r23 by −e3; a = r13 and c = r24 stay.
    let n_prime = c[0] * a[1] - c[1] * a[0];
    let k = na * nc + ac;
    let side = a[2] * nc + c[2] * na;
    let d1_prime = b[2] / nb * k + side;
    let d2_prime = -(d[2] / nd * k) - side;
    let t1 = (d1 * n_prime - n1 * d1_prime) / (n1 * n1 + d1 * d1);
    let t2 = (d2 * n_prime - n2 * d2_prime) / (n2 * n2 + d2 * d2);
    -2.0 * (t1 + t2)
}

/// The public CloSE code's dGLI (spec §2.4): Klenin–Langowski arcsin form without clipping,
/// `np.sign` of the triple product, B and D lifted once for the base and once more for the
/// perturbed configuration, NaN replaced by −10.
pub(crate) fn legacy(a: Point, b: Point, c: Point, d: Point) -> f64 {
    let base = (a, lift(b, EPS), c, lift(d, EPS));
    let perturbed = (base.0, lift(base.1, EPS), base.2, lift(base.3, EPS));
    let omega = |(p1, p2, p3, p4): (Point, Point, Point, Point)| legacy_omega(p1, p2, p3, p4);
    let ret = (omega(perturbed) - omega(base)) / EPS;
    if ret.is_nan() { LEGACY_SENTINEL } else { ret }
}

/// Klenin–Langowski Ω as the public code evaluates it (numpy operation order).
fn legacy_omega(p1: Point, p2: Point, p3: Point, p4: Point) -> f64 {
    let unit = |v: Point| {
        let n = norm(v);
        [v[0] / n, v[1] / n, v[2] / n]
    };
    let n1 = unit(cross(sub(p3, p1), sub(p4, p1)));
    let n2 = unit(cross(sub(p4, p1), sub(p4, p2)));
    let n3 = unit(cross(sub(p4, p2), sub(p3, p2)));
    let n4 = unit(cross(sub(p3, p2), sub(p3, p1)));
    let triple = dot(cross(sub(p4, p3), sub(p2, p1)), sub(p3, p1));
    // np.sign: 0 for 0, NaN for NaN; 0 * NaN stays NaN, as in numpy.
    let sign = if triple > 0.0 {
        1.0
    } else if triple < 0.0 {
        -1.0
    } else if triple == 0.0 {
        0.0
    } else {
        f64::NAN
    };
    let sum = dot(n1, n2).asin() + dot(n2, n3).asin() + dot(n3, n4).asin() + dot(n4, n1).asin();
    sign * sum
}
