//! The exact form-factor kernel, and the analytic method built on it.
//!
//! Point to polygon (Lambert 1760; Baum, Rushmeier & Winget 1989): with `v_k = p_k - x` the
//! vertices seen from `x`, `F_{dA->P} = -1/(2 pi) sum_k n . unit(v_k x v_{k+1}) angle(v_k,
//! v_{k+1})` for `P` counter-clockwise seen from its front, after clipping `P` to the half
//! space above the tangent plane of `x`.
//!
//! Polygon to polygon: `A_a F_ab = (1/A_a) int_a F_{dA->b} dA` restricted to the parts of `a`
//! and `b` in front of each other's planes (exact, because a pair of points contributes iff
//! each lies in front of the other's plane). Two quadratures, both adaptive:
//! - separated pairs (gap >= radius): tensor Gauss-Legendre of increasing order over the
//!   shooter's triangles (smooth integrand, geometric convergence);
//! - close or touching pairs: the double contour integral `A_a F_ab = 1/(2 pi) sum_ij
//!   (u_i . u_j) int_i int_j ln r dt ds` (Sparrow 1963; Mitalas & Stephenson 1966), inner
//!   integral in closed form, outer by globally adaptive Gauss-Kronrod (7, 15) with breakpoints
//!   at the corners of the other polygon: the log singularity of shared edges and vertices is
//!   integrable and handled without any regularisation (Walton 2002's "1AI" scheme, View3D).
//!
//! `A_a F_ab` is computed once per unordered pair in a canonical order, so reciprocity holds
//! to rounding.
//!
//! The method [`Analytic`] multiplies the exact kernel by a visibility fraction from shadow rays
//! between stratified points of the two patches (Wallace, Elmquist & Haines 1989).
//!
//! | parameter | meaning | default | effect |
//! |---|---|---|---|
//! | `tolerance` | relative error target of the unoccluded kernel | 1e-9 | cost grows ~ log(1/tol) |
//! | `visibility_samples` | shadow rays per pair (rounded to a square) | 16 | visibility error ~ 1/sqrt(N) on partially occluded pairs |
//! | `seed` | seed of the jittered ray end points | 0 | none on unoccluded pairs |

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::f64::consts::PI;
use std::sync::OnceLock;

use glam::{DVec2, DVec3};

use meshing::Mesh;

use super::{FormFactorMethod, RowEstimate};
use crate::sampling::{paired_strata, PatchSampler, Pcg32};
use crate::trace::TraceMesh;

/// Newell's normal scaled by twice the polygon's area.
fn area_vector(polygon: &[DVec3]) -> DVec3 {
    let n = polygon.len();
    let o = polygon[0];
    let mut s = DVec3::ZERO;
    for k in 1..n.saturating_sub(1) {
        s += (polygon[k] - o).cross(polygon[k + 1] - o);
    }
    s
}

/// Area of a planar polygon.
pub fn polygon_area(polygon: &[DVec3]) -> f64 {
    if polygon.len() < 3 {
        return 0.0;
    }
    0.5 * area_vector(polygon).length()
}

/// Sutherland-Hodgman clip of `polygon` to `{p : n . (p - o) >= 0}`; points within `eps` of the
/// plane count as on it.
fn clip_to_halfspace(polygon: &[DVec3], o: DVec3, n: DVec3, eps: f64) -> Vec<DVec3> {
    let m = polygon.len();
    let d: Vec<f64> = polygon
        .iter()
        .map(|&p| {
            let d = n.dot(p - o);
            if d.abs() <= eps {
                0.0
            } else {
                d
            }
        })
        .collect();
    if d.iter().all(|&x| x >= 0.0) {
        return polygon.to_vec();
    }
    let mut out = Vec::with_capacity(m + 1);
    for k in 0..m {
        let (p, q) = (polygon[k], polygon[(k + 1) % m]);
        let (dp, dq) = (d[k], d[(k + 1) % m]);
        if dp >= 0.0 {
            out.push(p);
        }
        if (dp > 0.0 && dq < 0.0) || (dp < 0.0 && dq > 0.0) {
            let t = dp / (dp - dq);
            out.push(p + (q - p) * t);
        }
    }
    out
}

/// The exact form factor from a differential area at `x` with unit normal `n` to `polygon`
/// (planar, simple, counter-clockwise seen from its front), front sides only.
///
/// Only the part of the polygon above the tangent plane of `x` counts; the result is 0 when
/// `x` is not strictly in front of the polygon, or the polygon has fewer than 3 vertices.
/// Error: a few ulp of the terms `angle * cos`, each at most `pi/2`; relative error about
/// `1e-15 * (sum of |terms|) / F`, i.e. near machine precision for any distance, since the
/// terms shrink with the form factor.
pub fn point_to_polygon(x: DVec3, n: DVec3, polygon: &[DVec3]) -> f64 {
    match polygon.len() {
        0..=2 => 0.0,
        3 | 4 => point_to_small_polygon(x, n, polygon),
        _ => point_to_any_polygon(x, n, polygon),
    }
}

/// [`point_to_polygon`] for any polygon, clipping into a new vector.
fn point_to_any_polygon(x: DVec3, n: DVec3, polygon: &[DVec3]) -> f64 {
    let front = area_vector(polygon);
    if front.dot(x - polygon[0]) <= 0.0 {
        return 0.0;
    }
    let scale = polygon
        .iter()
        .map(|p| (*p - x).abs().max_element())
        .fold(0.0, f64::max);
    let clipped = clip_to_halfspace(polygon, x, n, 1e-15 * scale);
    if clipped.len() < 3 {
        return 0.0;
    }
    -contour_sum(x, n, &clipped) / (2.0 * PI)
}

/// [`point_to_polygon`] for a receiver of at most 4 corners, without allocating (the hemicube's
/// and the gather's hot path):
/// the same operations in the same order (front test on Newell's area vector, clip to the
/// tangent half space of `x` with tolerance `1e-15` times the largest coordinate offset, the
/// contour sum), hence the same value bit for bit and the same error (near machine precision).
fn point_to_small_polygon(x: DVec3, n: DVec3, polygon: &[DVec3]) -> f64 {
    let m = polygon.len();
    debug_assert!((3..=4).contains(&m));
    let o = polygon[0];
    let mut front = DVec3::ZERO;
    for k in 1..m - 1 {
        front += (polygon[k] - o).cross(polygon[k + 1] - o);
    }
    if front.dot(x - o) <= 0.0 {
        return 0.0;
    }
    let scale = polygon
        .iter()
        .map(|p| (*p - x).abs().max_element())
        .fold(0.0, f64::max);
    let eps = 1e-15 * scale;
    let mut d = [0.0; 4];
    for (dk, &p) in d.iter_mut().zip(polygon) {
        let v = n.dot(p - x);
        *dk = if v.abs() <= eps { 0.0 } else { v };
    }
    if d[..m].iter().all(|&v| v >= 0.0) {
        return -contour_sum(x, n, polygon) / (2.0 * PI);
    }
    // Sutherland-Hodgman: a convex quad cut by one plane keeps at most 5 corners (m + 1).
    let mut clipped = [DVec3::ZERO; 5];
    let mut len = 0;
    for k in 0..m {
        let (p, q) = (polygon[k], polygon[(k + 1) % m]);
        let (dp, dq) = (d[k], d[(k + 1) % m]);
        if dp >= 0.0 && len < clipped.len() {
            clipped[len] = p;
            len += 1;
        }
        if ((dp > 0.0 && dq < 0.0) || (dp < 0.0 && dq > 0.0)) && len < clipped.len() {
            let t = dp / (dp - dq);
            clipped[len] = p + (q - p) * t;
            len += 1;
        }
    }
    if len < 3 {
        return 0.0;
    }
    -contour_sum(x, n, &clipped[..len]) / (2.0 * PI)
}

/// `sum_k n . unit(v_k x v_{k+1}) angle(v_k, v_{k+1})` with `v_k = p_k - x`.
fn contour_sum(x: DVec3, n: DVec3, polygon: &[DVec3]) -> f64 {
    let m = polygon.len();
    let mut sum = 0.0;
    for k in 0..m {
        let p = polygon[k];
        let q = polygon[(k + 1) % m];
        let v = p - x;
        let w = q - x;
        // v x w = v x (q - p): the edge vector is exact-ish even when x is far away.
        let c = v.cross(q - p);
        let len = c.length();
        if len == 0.0 {
            continue;
        }
        let angle = len.atan2(v.dot(w));
        sum += n.dot(c) / len * angle;
    }
    sum
}

/// The canonical-order comparison of two polygons (lexicographic on coordinates).
fn polygon_order(a: &[DVec3], b: &[DVec3]) -> Ordering {
    let fa = a.iter().flat_map(|p| p.to_array());
    let fb = b.iter().flat_map(|p| p.to_array());
    for (x, y) in fa.zip(fb) {
        match x.total_cmp(&y) {
            Ordering::Equal => continue,
            o => return o,
        }
    }
    a.len().cmp(&b.len())
}

/// The unoccluded form factor `F_ab` between planar polygons (simple, counter-clockwise seen
/// from their fronts, convex for exactness of the front-side clipping: a concave polygon
/// cut by the other's plane is clipped as by Sutherland-Hodgman), front sides only, with an
/// estimate of its absolute error.
///
/// `tolerance` is the relative error target (clamped to `[1e-13, 0.1]`). The error estimate is
/// the adaptive quadrature's (difference of successive orders, or Kronrod minus Gauss), a
/// pessimistic bound in practice. Degenerate input (fewer than 3 vertices, zero area,
/// non-finite coordinates) gives `(0, 0)`. Shared edges and vertices, and touching or
/// interpenetrating polygons, are handled exactly (integrable log singularity).
pub fn polygon_to_polygon(a: &[DVec3], b: &[DVec3], tolerance: f64) -> (f64, f64) {
    let (s, err) = area_times_form_factor(a, b, tolerance);
    let area_a = polygon_area(a);
    if area_a == 0.0 || s == 0.0 {
        return (0.0, 0.0);
    }
    (s / area_a, err / area_a)
}

/// `A_a F_ab = A_b F_ba` and its absolute error, computed in a canonical order.
pub fn area_times_form_factor(a: &[DVec3], b: &[DVec3], tolerance: f64) -> (f64, f64) {
    let valid = |p: &[DVec3]| p.len() >= 3 && p.iter().all(|v| v.is_finite());
    if !valid(a) || !valid(b) {
        return (0.0, 0.0);
    }
    let tol = if tolerance.is_finite() {
        tolerance.clamp(1e-13, 0.1)
    } else {
        1e-9
    };
    let (a, b) = if polygon_order(a, b) == Ordering::Greater {
        (b, a)
    } else {
        (a, b)
    };
    // Translate and scale to unit size with the union's bounding box (symmetric in a, b): the
    // form factor is invariant, and the contour's ln r stays O(1) for scenes in mm or km.
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for p in a.iter().chain(b) {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let center = 0.5 * (lo + hi);
    let size = (hi - lo).max_element();
    if size <= 0.0 || !size.is_finite() {
        return (0.0, 0.0);
    }
    let inv = 1.0 / size;
    let a: Vec<DVec3> = a.iter().map(|p| (*p - center) * inv).collect();
    let b: Vec<DVec3> = b.iter().map(|p| (*p - center) * inv).collect();
    let (va, vb) = (area_vector(&a), area_vector(&b));
    if va.length() <= 1e-300 || vb.length() <= 1e-300 {
        return (0.0, 0.0);
    }
    let (na, nb) = (va.normalize(), vb.normalize());
    // Points within 1e-13 (relative to the union's size) of the other plane count as on it.
    let eps = 1e-13;
    let ac = clip_to_halfspace(&a, b[0], nb, eps);
    let bc = clip_to_halfspace(&b, a[0], na, eps);
    let area_floor = 1e-24;
    // Coplanar or facing away: every point of one on or behind the other's plane.
    if ac.len() < 3 || bc.len() < 3 {
        return (0.0, 0.0);
    }
    if polygon_area(&ac) <= area_floor || polygon_area(&bc) <= area_floor {
        return (0.0, 0.0);
    }
    // Area quadrature over the smaller polygon for separated pairs; the contour integral for
    // close ones, unless its cancellation (terms ln r times edge lengths against a small
    // A F) leaves it above the tolerance, when the better of the two estimates is kept.
    let area_first = polygon_area(&ac) <= polygon_area(&bc);
    let by_area = || {
        if area_first {
            area_quadrature(&ac, na, &bc, tol)
        } else {
            area_quadrature(&bc, nb, &ac, tol)
        }
    };
    let (s, err) = if separation(&ac, &bc) >= 1.0 {
        by_area()
    } else {
        let (s, err) = contour_quadrature(&ac, &bc, tol);
        if err > tol * s.abs() {
            let (s2, err2) = by_area();
            if err2 < err {
                (s2, err2)
            } else {
                (s, err)
            }
        } else {
            (s, err)
        }
    };
    let scale2 = size * size;
    (s.max(0.0) * scale2, err * scale2)
}

/// The parts of convex polygons `a` and `b` in front of each other's planes (the only parts
/// that exchange power), or `None` if they do not see each other at all.
pub fn front_parts(a: &[DVec3], b: &[DVec3]) -> Option<(Vec<DVec3>, Vec<DVec3>)> {
    let (va, vb) = (area_vector(a), area_vector(b));
    if a.len() < 3 || b.len() < 3 || va.length() == 0.0 || vb.length() == 0.0 {
        return None;
    }
    let size = a
        .iter()
        .chain(b)
        .map(|p| (*p - a[0]).abs().max_element())
        .fold(0.0, f64::max);
    let eps = 1e-13 * size;
    let ac = clip_to_halfspace(a, b[0], vb.normalize(), eps);
    let bc = clip_to_halfspace(b, a[0], va.normalize(), eps);
    let floor = 1e-24 * size * size;
    (ac.len() >= 3 && bc.len() >= 3 && polygon_area(&ac) > floor && polygon_area(&bc) > floor)
        .then_some((ac, bc))
}

/// Gap between the bounding spheres (about the vertex centroids) over the larger radius.
fn separation(a: &[DVec3], b: &[DVec3]) -> f64 {
    let sphere = |p: &[DVec3]| {
        let c = p.iter().copied().sum::<DVec3>() / p.len() as f64;
        let r = p.iter().map(|v| (*v - c).length()).fold(0.0, f64::max);
        (c, r)
    };
    let (ca, ra) = sphere(a);
    let (cb, rb) = sphere(b);
    ((ca - cb).length() - ra - rb) / ra.max(rb)
}

/// Gauss-Legendre nodes and weights on [0, 1] (Newton on the Legendre recurrence; nodes to
/// about 1e-15). Shared by the kernel's quadratures and the study's reference integrals.
pub fn gauss_legendre01(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let k = k as f64;
                let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pm = if n == 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pm) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out.push((0.5 * (1.0 - x), 0.5 * w));
    }
    out
}

/// `int_a F_{dA->b} dA` (`na` the unit normal of `a`) by tensor Gauss-Legendre of doubling order on the Duffy-collapsed
/// triangles of `a`, subdividing a triangle in four when order 32 has not converged.
fn area_quadrature(a: &[DVec3], na: DVec3, b: &[DVec3], tol: f64) -> (f64, f64) {
    static RULES: OnceLock<Vec<Vec<(f64, f64)>>> = OnceLock::new();
    let rules = RULES.get_or_init(|| {
        [4, 8, 16, 32]
            .iter()
            .map(|&n| gauss_legendre01(n))
            .collect()
    });
    let triangle = |p0: DVec3, p1: DVec3, p2: DVec3, rule: &[(f64, f64)]| {
        let area2 = (p1 - p0).cross(p2 - p0).length();
        let mut s = 0.0;
        for &(u, wu) in rule {
            for &(v, wv) in rule {
                let x = p0 + (p1 - p0) * u + (p2 - p1) * (u * v);
                // b lies in front of a's plane (clipped by the caller): no clipping per point.
                s += wu * wv * u * contour_sum(x, na, b);
            }
        }
        -s * area2 / (2.0 * PI)
    };
    let mut stack: Vec<([DVec3; 3], u32)> = (1..a.len() - 1)
        .map(|k| ([a[0], a[k], a[k + 1]], 0))
        .collect();
    let (mut sum, mut err) = (0.0, 0.0);
    while let Some((t, depth)) = stack.pop() {
        let t_area = polygon_area(&t);
        let mut prev = triangle(t[0], t[1], t[2], &rules[0]);
        let mut done = false;
        for rule in &rules[1..] {
            let q = triangle(t[0], t[1], t[2], rule);
            let diff = (q - prev).abs();
            prev = q;
            // All contributions are positive: a relative target per triangle is one overall.
            if diff <= tol * q.abs() || diff <= 1e-16 * t_area {
                sum += q;
                err += diff;
                done = true;
                break;
            }
            if rule.len() == 32 && depth >= 6 {
                sum += q;
                err += diff;
                done = true;
            }
        }
        if !done {
            let m01 = 0.5 * (t[0] + t[1]);
            let m12 = 0.5 * (t[1] + t[2]);
            let m20 = 0.5 * (t[2] + t[0]);
            for s in [
                [t[0], m01, m20],
                [m01, t[1], m12],
                [m20, m12, t[2]],
                [m01, m12, m20],
            ] {
                stack.push((s, depth + 1));
            }
        }
    }
    (sum, err)
}

/// Gauss-Kronrod (7, 15) abscissae on [-1, 1] (non-negative half; QUADPACK's `qk15`).
const XGK: [f64; 8] = [
    0.991_455_371_120_812_6,
    0.949_107_912_342_758_5,
    0.864_864_423_359_769_1,
    0.741_531_185_599_394_4,
    0.586_087_235_467_691_1,
    0.405_845_151_377_397_2,
    0.207_784_955_007_898_5,
    0.0,
];
const WGK: [f64; 8] = [
    0.022_935_322_010_529_22,
    0.063_092_092_629_978_55,
    0.104_790_010_322_250_18,
    0.140_653_259_715_525_92,
    0.169_004_726_639_267_9,
    0.190_350_578_064_785_4,
    0.204_432_940_075_298_9,
    0.209_482_141_084_727_83,
];
const WG: [f64; 4] = [
    0.129_484_966_168_869_7,
    0.279_705_391_489_276_7,
    0.381_830_050_505_118_9,
    0.417_959_183_673_469_4,
];

/// `(Kronrod 15, |Kronrod 15 - Gauss 7|)` of `f` on `[lo, hi]` (also the edge quadrature of
/// `crate::photometry`).
pub(crate) fn gk15(f: &dyn Fn(f64) -> f64, lo: f64, hi: f64) -> (f64, f64) {
    let c = 0.5 * (lo + hi);
    let h = 0.5 * (hi - lo);
    let fc = f(c);
    let mut k = WGK[7] * fc;
    let mut g = WG[3] * fc;
    for j in 0..7 {
        let x = h * XGK[j];
        let s = f(c - x) + f(c + x);
        k += WGK[j] * s;
        if j % 2 == 1 {
            g += WG[j / 2] * s;
        }
    }
    (k * h, ((k - g) * h).abs())
}

/// One interval of the global adaptive scheme, ordered by its error.
struct Interval {
    edge: usize,
    lo: f64,
    hi: f64,
    value: f64,
    error: f64,
}

impl PartialEq for Interval {
    fn eq(&self, other: &Self) -> bool {
        self.error == other.error
    }
}
impl Eq for Interval {}
impl PartialOrd for Interval {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Interval {
    fn cmp(&self, other: &Self) -> Ordering {
        self.error.total_cmp(&other.error)
    }
}

/// `int_0^L ln |p - (q0 + t u)| dt` in closed form (`u` unit): with `t0` the projection of
/// `p - q0` on `u` and `d` the distance of `p` from the line, the antiderivative is
/// `tau ln sqrt(tau^2 + d^2) - tau + d atan(tau / d)`.
fn segment_log_integral(p: DVec3, q0: DVec3, u: DVec3, len: f64) -> f64 {
    let w = p - q0;
    let t0 = w.dot(u);
    let d = w.cross(u).length();
    let xlogx = |tau: f64| {
        let r2 = tau * tau + d * d;
        if tau == 0.0 {
            0.0
        } else {
            0.5 * tau * r2.ln()
        }
    };
    let t1 = len - t0;
    xlogx(t1) + xlogx(t0) - len + d * (t1.atan2(d) + t0.atan2(d))
}

/// `2 pi A_a F_ab` by the double contour integral, normalised by `2 pi`, with the outer
/// integrals over a's edges globally adaptive.
fn contour_quadrature(a: &[DVec3], b: &[DVec3], tol: f64) -> (f64, f64) {
    struct Edge {
        start: DVec3,
        dir: DVec3,
        len: f64,
    }
    let edges = |p: &[DVec3]| -> Vec<Edge> {
        (0..p.len())
            .filter_map(|k| {
                let s = p[k];
                let e = p[(k + 1) % p.len()] - s;
                let len = e.length();
                (len > 0.0).then(|| Edge {
                    start: s,
                    dir: e / len,
                    len,
                })
            })
            .collect()
    };
    let ea = edges(a);
    let eb = edges(b);
    let integrand = |i: usize, s: f64| {
        let e = &ea[i];
        let p = e.start + e.dir * s;
        let mut acc = 0.0;
        for f in &eb {
            let w = e.dir.dot(f.dir);
            if w != 0.0 {
                acc += w * segment_log_integral(p, f.start, f.dir, f.len);
            }
        }
        acc
    };
    let mut heap = BinaryHeap::new();
    let (mut total, mut total_err, mut magnitude) = (0.0, 0.0, 0.0);
    for (i, e) in ea.iter().enumerate() {
        // Breakpoints at the projections of b's corners near this edge: where the integrand
        // has its log kinks.
        let mut cuts = vec![0.0, e.len];
        for f in &eb {
            for q in [f.start, f.start + f.dir * f.len] {
                let w = q - e.start;
                let t = w.dot(e.dir);
                let d = w.cross(e.dir).length();
                if t > 1e-12 * e.len && t < e.len * (1.0 - 1e-12) && d < 0.25 * e.len {
                    cuts.push(t);
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|x, y| (*x - *y).abs() <= 1e-12 * e.len);
        for w in cuts.windows(2) {
            let f = |s: f64| integrand(i, s);
            let (value, error) = gk15(&f, w[0], w[1]);
            total += value;
            total_err += error;
            magnitude += value.abs();
            heap.push(Interval {
                edge: i,
                lo: w[0],
                hi: w[1],
                value,
                error,
            });
        }
    }
    let max_intervals = 20_000;
    // Both contours counter-clockwise seen from their fronts (so opposite as seen from a
    // common side when they face each other): the sum is positive.
    let norm = 1.0 / (2.0 * PI);
    while total_err > tol * total.abs()
        && total_err > 64.0 * f64::EPSILON * magnitude
        && heap.len() < max_intervals
    {
        let Some(worst) = heap.pop() else { break };
        let mid = 0.5 * (worst.lo + worst.hi);
        total -= worst.value;
        total_err -= worst.error;
        magnitude -= worst.value.abs();
        let f = |s: f64| integrand(worst.edge, s);
        for (lo, hi) in [(worst.lo, mid), (mid, worst.hi)] {
            let (value, error) = gk15(&f, lo, hi);
            total += value;
            total_err += error;
            magnitude += value.abs();
            heap.push(Interval {
                edge: worst.edge,
                lo,
                hi,
                value,
                error,
            });
        }
    }
    // Recompute the sum from the intervals: the running sum accumulates rounding.
    let total: f64 = heap.iter().map(|iv| iv.value).sum();
    let err: f64 = heap.iter().map(|iv| iv.error).sum::<f64>() + 64.0 * f64::EPSILON * magnitude;
    (total * norm, err * norm.abs())
}

/// The point-pair kernel `A_b cos_a cos_b / (pi r^2)` (front sides only).
fn pair_kernel(x: DVec3, na: DVec3, y: DVec3, nb: DVec3, area_b: f64) -> f64 {
    let d = y - x;
    let r2 = d.length_squared();
    let ca = na.dot(d);
    let cb = -nb.dot(d);
    if ca <= 0.0 || cb <= 0.0 || r2 == 0.0 {
        return 0.0;
    }
    area_b * ca * cb / (PI * r2 * r2)
}

/// Monte Carlo estimate of the unoccluded `F_ab` between convex polygons, with its standard
/// error: `samples` point pairs, points on `a` stratified (one per stratum of `u.x`), points on
/// `b` independent uniform, seeded by `Pcg32::new(seed, 0)`.
///
/// The standard error is the collapsed-strata estimate over pairs of adjacent strata
/// (conservative). The variance is infinite for polygons sharing an edge (the kernel grows as
/// 1/r^2 there): use [`polygon_to_polygon`]. Degenerate input or `samples < 2` gives `(0, 0)`.
pub fn polygon_to_polygon_mc(a: &[DVec3], b: &[DVec3], samples: usize, seed: u64) -> (f64, f64) {
    let valid = |p: &[DVec3]| p.len() >= 3 && p.iter().all(|v| v.is_finite());
    if !valid(a) || !valid(b) || samples < 2 {
        return (0.0, 0.0);
    }
    let (va, vb) = (area_vector(a), area_vector(b));
    let area_b = 0.5 * vb.length();
    if va.length() == 0.0 || area_b == 0.0 {
        return (0.0, 0.0);
    }
    let (na, nb) = (va.normalize(), vb.normalize());
    let (sa, sb) = (PatchSampler::new(a), PatchSampler::new(b));
    let mut rng = Pcg32::new(seed, 0);
    let pairs = samples / 2;
    let strata = (2 * pairs) as f64;
    let (mut sum, mut var) = (0.0, 0.0);
    for h in 0..pairs {
        let mut f = [0.0; 2];
        for (k, fk) in f.iter_mut().enumerate() {
            let ux = ((2 * h + k) as f64 + rng.next_f64()) / strata;
            let x = sa.point(DVec2::new(ux, rng.next_f64()));
            let y = sb.point(DVec2::new(rng.next_f64(), rng.next_f64()));
            *fk = pair_kernel(x, na, y, nb, area_b);
        }
        sum += f[0] + f[1];
        var += (f[0] - f[1]) * (f[0] - f[1]);
    }
    let n = strata;
    (sum / n, var.sqrt() / n)
}

/// Parameters of [`Analytic`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AnalyticParams {
    /// Relative error target of the unoccluded kernel, per pair.
    pub tolerance: f64,
    /// Shadow rays per pair, rounded down to a square `k x k` (at least 1).
    pub visibility_samples: usize,
    /// Seed of the jittered ray end points.
    pub seed: u64,
}

impl Default for AnalyticParams {
    fn default() -> Self {
        AnalyticParams {
            tolerance: 1e-9,
            visibility_samples: 16,
            seed: 0,
        }
    }
}

/// The exact kernel times a shadow-ray visibility fraction, pair by pair.
///
/// `F_ij = F_ij^exact * V_ij` with `V_ij` the fraction of `k^2` segments between stratified
/// points of the mutually visible parts of i and j that no other patch blocks (Wallace,
/// Elmquist & Haines 1989). The rays of a pair are seeded by the unordered pair, so
/// `A_i F_ij = A_j F_ji` holds to rounding even with occlusion. Pairs with every ray clear get
/// the exact value; the visibility of partially blocked pairs has binomial error
/// `sqrt(V (1 - V) / k^2)` and is exact only in the limit (a blocker missed by every ray goes
/// unseen: raise `visibility_samples` for small occluders).
pub struct Analytic<'a> {
    mesh: &'a Mesh,
    trace: &'a TraceMesh,
    params: AnalyticParams,
}

impl<'a> Analytic<'a> {
    /// The method over `mesh`, with shadow rays in `trace` (built from the same mesh).
    pub fn new(mesh: &'a Mesh, trace: &'a TraceMesh, params: AnalyticParams) -> Self {
        Analytic {
            mesh,
            trace,
            params,
        }
    }

    /// The parameters in use.
    pub fn params(&self) -> AnalyticParams {
        self.params
    }

    /// The corners of patch `i`.
    fn polygon(&self, i: usize) -> Vec<DVec3> {
        self.mesh.patch_polygon(i)
    }

    /// Whether every corner of patch `j` is on or behind the plane of patch `i`.
    fn behind(&self, i: usize, j: usize) -> bool {
        let pi = &self.mesh.patches[i];
        let pj = &self.mesh.patches[j];
        let scale = (pj.area + pi.area).sqrt();
        pj.corners()
            .iter()
            .all(|&c| pi.normal.dot(self.mesh.vertices[c as usize] - pi.centroid) <= 1e-12 * scale)
    }

    /// `(F_ij, its estimated absolute error)`.
    pub fn pair(&self, i: usize, j: usize) -> (f64, f64) {
        let (f, err, _) = self.pair_through(i, j);
        (f, err)
    }

    /// `(F_ij, its estimated absolute error, the part of F_ij's light that clear panes passed
    /// on)`: the kernel times the mean transmittance of the shadow rays (grey: clear glazing is
    /// grey by the scene's rules), and the kernel times the mean of what the panes crossed
    /// passed on, light going from i to j ([`crate::trace::Passage::transmitted`]).
    pub fn pair_through(&self, i: usize, j: usize) -> (f64, f64, f64) {
        if i == j || self.behind(i, j) || self.behind(j, i) {
            return (0.0, 0.0, 0.0);
        }
        let (a, b) = (self.polygon(i), self.polygon(j));
        let (f, err) = polygon_to_polygon(&a, &b, self.params.tolerance);
        if f == 0.0 {
            return (0.0, 0.0, 0.0);
        }
        let Some((ac, bc)) = front_parts(&a, &b) else {
            return (f, err, 0.0);
        };
        // The same rays for (i, j) and (j, i): seeded by the unordered pair, end points in a
        // fixed order.
        let (lo, hi) = (i.min(j), i.max(j));
        let (plo, phi) = if i == lo { (&ac, &bc) } else { (&bc, &ac) };
        let n = self.mesh.patches.len() as u64;
        let mut rng = Pcg32::new(self.params.seed, lo as u64 * n + hi as u64);
        let k = ((self.params.visibility_samples.max(1) as f64).sqrt() as usize).max(1);
        let rays = k * k;
        let (s_lo, s_hi) = (PatchSampler::new(plo), PatchSampler::new(phi));
        // Strata on both ends, paired through a random permutation.
        let pairs = paired_strata(k, &mut rng);
        let mut clear = 0usize;
        let (mut seen, mut passed) = (0.0, 0.0);
        let glass = self.trace.has_clear_glass();
        for &(u, w) in &pairs {
            let p = s_lo.point(u);
            let q = s_hi.point(w);
            if glass {
                let (from, to) = if i == lo { (p, q) } else { (q, p) };
                let g = self.trace.passage(from, i as u32, to, j as u32);
                seen += g.transmittance[0];
                passed += g.transmitted[0];
                if g.transmittance[0] == 1.0 {
                    clear += 1;
                }
            } else if self.trace.visible(p, lo as u32, q, hi as u32) {
                clear += 1;
            }
        }
        if clear == rays {
            return (f, err, 0.0);
        }
        let v = if glass {
            seen / rays as f64
        } else {
            clear as f64 / rays as f64
        };
        // Binomial standard error, kept above zero for fully blocked pairs (which may still
        // see each other through gaps the rays missed).
        let se = ((v * (1.0 - v)).max(1.0 / rays as f64) / rays as f64).sqrt();
        (f * v, f * se + err * v, f * passed / rays as f64)
    }
}

impl FormFactorMethod for Analytic<'_> {
    fn name(&self) -> &'static str {
        "analytic"
    }

    fn len(&self) -> usize {
        self.mesh.patches.len()
    }

    fn row(&self, i: usize, out: &mut [f64]) -> RowEstimate {
        let mut estimate = RowEstimate {
            transport: self.trace.has_clear_glass(),
            ..RowEstimate::default()
        };
        let mut largest = 0.0;
        for (j, slot) in out.iter_mut().enumerate() {
            let (f, err, passed) = self.pair_through(i, j);
            *slot = f;
            estimate.row_sum += f;
            estimate.transmitted += passed;
            if f > largest {
                largest = f;
                estimate.error = err;
            }
        }
        estimate
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn small_polygon_path_matches_the_general_path_bit_for_bit() {
        // Random points and normals against a triangle and a quad, many of them cut by the
        // point's tangent plane or behind the receiver.
        let mut rng = crate::sampling::Pcg32::new(7, 0);
        let mut u = || 4.0 * rng.next_f64() - 2.0;
        let quad = [
            DVec3::new(-0.5, -0.4, 1.0),
            DVec3::new(0.6, -0.5, 1.1),
            DVec3::new(0.5, 0.7, 0.9),
            DVec3::new(-0.4, 0.5, 1.0),
        ];
        let tri = [quad[0], quad[1], quad[2]];
        let (mut cut, mut nonzero) = (0, 0);
        for _ in 0..2000 {
            let x = DVec3::new(u(), u(), u() + 3.2);
            let n = DVec3::new(u(), u(), u()).normalize();
            for poly in [&quad[..], &tri[..]] {
                let want = point_to_any_polygon(x, n, poly);
                let got = point_to_small_polygon(x, n, poly);
                assert_eq!(
                    got.to_bits(),
                    want.to_bits(),
                    "x {x}, n {n}, {} corners: {got} vs {want}",
                    poly.len()
                );
                let crossing = poly.iter().any(|p| n.dot(*p - x) < 0.0);
                nonzero += (got != 0.0) as u32;
                cut += (crossing && got != 0.0) as u32;
            }
        }
        assert!(
            nonzero > 500 && cut > 200,
            "nonzero {nonzero}, cut and seen {cut}"
        );
    }

    use super::*;

    #[test]
    fn quadrature_rules_integrate_polynomials_exactly() {
        // Gauss-Legendre with n points on [0, 1] is exact to degree 2n - 1: int x^k = 1/(k+1).
        for n in [1, 2, 4, 8, 16, 32] {
            let rule = gauss_legendre01(n);
            for k in 0..2 * n {
                let q: f64 = rule.iter().map(|&(x, w)| w * x.powi(k as i32)).sum();
                let truth = 1.0 / (k + 1) as f64;
                assert!((q - truth).abs() <= 1e-14, "n = {n}, x^{k}: {q} vs {truth}");
            }
        }
        // Kronrod 15 is exact to degree 22, Gauss 7 to degree 13.
        for k in 0..23 {
            let f = |x: f64| x.powi(k);
            let (q, diff) = gk15(&f, 0.0, 2.0);
            let truth = 2f64.powi(k + 1) / (k + 1) as f64;
            assert!((q - truth).abs() <= 1e-13 * truth, "x^{k}: {q} vs {truth}");
            if k <= 13 {
                assert!(diff <= 1e-13 * truth, "x^{k}: Gauss differs by {diff}");
            }
        }
    }

    #[test]
    fn segment_log_integral_matches_quadrature() {
        // Off the line, beyond its end and close to it: against composite Gauss-Kronrod.
        let (q0, u, len) = (DVec3::new(0.1, 0.2, 0.3), DVec3::new(0.6, 0.8, 0.0), 2.0);
        for p in [
            DVec3::new(1.0, -0.5, 0.7),
            q0 + u * 3.0,
            q0 + u * 1.0 + DVec3::Z * 1e-2,
        ] {
            let exact = segment_log_integral(p, q0, u, len);
            let f = |t: f64| (p - q0 - u * t).length().ln();
            let n = 256;
            let q: f64 = (0..n)
                .map(|k| {
                    let (a, b) = (len * k as f64 / n as f64, len * (k + 1) as f64 / n as f64);
                    gk15(&f, a, b).0
                })
                .sum();
            assert!(
                (exact - q).abs() <= 1e-12,
                "p = {p}: closed {exact} vs quadrature {q}"
            );
        }
        // On the segment: int_0^L ln|t - t0| dt = t0 ln t0 + (L - t0) ln(L - t0) - L.
        let t0 = 0.7f64;
        let exact = segment_log_integral(q0 + u * t0, q0, u, len);
        let truth = t0 * t0.ln() + (len - t0) * (len - t0).ln() - len;
        assert!((exact - truth).abs() <= 1e-15, "{exact} vs {truth}");
    }

    #[test]
    fn clipping_keeps_the_front_part() {
        let square = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        let half = clip_to_halfspace(&square, DVec3::new(0.25, 0.0, 0.0), DVec3::X, 0.0);
        assert!((polygon_area(&half) - 0.75).abs() <= 1e-15, "{half:?}");
        let none = clip_to_halfspace(&square, DVec3::new(2.0, 0.0, 0.0), DVec3::X, 0.0);
        assert!(none.len() < 3 || polygon_area(&none) == 0.0, "{none:?}");
    }
}
