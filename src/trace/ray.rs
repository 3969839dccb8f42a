//! Rays, hits, and leaving a surface without hitting it again.
//!
//! [`offset_ray_origin`] moves a point on a surface off its plane by a distance that exceeds the
//! rounding error of every intersection test run against the scene, the idea of pbrt's
//! `OffsetRayOrigin` (Pharr, Jakob & Humphreys 2016, §3.9.5) and of Wächter & Binder 2019
//! ("A fast and robust method for avoiding self-intersection", Ray Tracing Gems ch. 6),
//! adapted to f64 with a scene-wide error scale instead of a per-point error bound.
//!
//! | parameter | meaning | effect |
//! |---|---|---|
//! | `scale` | bound on the absolute value of every coordinate in the scene (e.g. [`super::Bvh::error_scale`]) | offset = [`OFFSET_ULPS`] · ε · `scale` along the normal |

use glam::DVec3;

/// A ray `origin + t * dir`, `t >= 0`.
///
/// Precondition: `dir` is a finite unit vector (the queries report distances in units of
/// `dir`, and a zero direction finds nothing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    pub origin: DVec3,
    pub dir: DVec3,
}

impl Ray {
    /// A ray from `origin` along unit `dir`.
    pub fn new(origin: DVec3, dir: DVec3) -> Ray {
        Ray { origin, dir }
    }

    /// The point at parameter `t`.
    pub fn at(&self, t: f64) -> DVec3 {
        self.origin + t * self.dir
    }
}

/// A ray/triangle intersection.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Ray parameter of the hit (a distance, `dir` being unit).
    pub t: f64,
    /// Index of the triangle in the order given to [`super::Bvh::build`].
    pub prim: u32,
    /// Barycentric weight of the triangle's second vertex: the hit point is
    /// `(1 - u - v) v0 + u v1 + v v2`.
    pub u: f64,
    /// Barycentric weight of the triangle's third vertex.
    pub v: f64,
    /// The ray hit the front side: `dir · ((v1 - v0) × (v2 - v0)) < 0`.
    pub front: bool,
}

/// The offset of [`offset_ray_origin`], in units of `f64::EPSILON * scale`.
///
/// The rounding error of the watertight test's shear transform, edge functions and distance is
/// a small multiple (below 16) of ε times the magnitude of the vertex coordinates relative to the
/// origin, which is at most `2 * scale`; 256 leaves a wide margin and is still only
/// 5.7e-14 · `scale`, far below any geometric feature a radiosity mesh resolves.
pub const OFFSET_ULPS: f64 = 256.0;

/// A ray origin near `p` (a point on a surface with unit normal `n`) on the side of the
/// surface that `dir` points into, so that a ray from it along `dir` does not hit the surface
/// it starts on.
///
/// `scale` bounds the absolute value of every coordinate the ray can be tested against (use
/// [`super::Bvh::error_scale`]). The returned point is `p ± OFFSET_ULPS · ε · max(scale, |p|∞) · n`;
/// `p` itself must be within rounding error of the surface (e.g. sampled by
/// [`crate::sampling::uniform_triangle`], whose error is a few ε · |p|∞).
/// A `dir` tangent to the surface (`dir · n == 0`) is offset to the front.
pub fn offset_ray_origin(p: DVec3, n: DVec3, dir: DVec3, scale: f64) -> DVec3 {
    let s = scale.abs().max(p.abs().max_element());
    let d = OFFSET_ULPS * f64::EPSILON * s;
    if dir.dot(n) < 0.0 {
        p - d * n
    } else {
        p + d * n
    }
}
