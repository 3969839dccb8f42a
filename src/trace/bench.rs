//! Ray throughput on form-factor-like rays, and a synthetic Cornell-like box to measure it on.
//!
//! Rays: a uniformly chosen patch, a uniform point on it (triangle chosen by area), a
//! cosine-weighted direction about its normal ([`crate::sampling::cosine_hemisphere`]), the
//! origin offset by [`super::offset_ray_origin`]; visibility queries join that point to a
//! uniform point on a second uniformly chosen patch ([`TraceMesh::visible`]). Rays are
//! generated before timing (seeded per chunk, so the same for any thread count); only the
//! queries are timed, in parallel on the current rayon pool.
//!
//! | parameter | meaning | effect |
//! |---|---|---|
//! | `rays` | queries per kind | more: steadier timing |
//! | `seed` | ray generator seed | which rays |

use std::time::Instant;

use glam::{DVec2, DVec3};
use meshing::{Mesh, Patch, SurfaceId};
use rayon::prelude::*;

use super::{Bvh, Ray, TraceMesh};
use crate::sampling::{cosine_hemisphere, orthonormal_basis, PatchSampler, Pcg32};

/// Rays per parallel work item.
const CHUNK: usize = 4096;

/// Measured query rates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Throughput {
    /// Rays per query kind.
    pub rays: usize,
    /// Threads of the rayon pool that ran the queries.
    pub threads: usize,
    pub patches: usize,
    pub triangles: usize,
    pub nodes: usize,
    pub depth: usize,
    /// Wall time of [`Bvh::build`] on the same triangles, in seconds.
    pub build_seconds: f64,
    /// [`Bvh::closest_hit`], `t` in `(0, ∞)`.
    pub closest_hit_per_s: f64,
    /// [`Bvh::any_hit`], `t` in `(0, ∞)`.
    pub any_hit_per_s: f64,
    /// [`TraceMesh::visible`] between points on two random patches (bounded any-hit).
    pub visible_per_s: f64,
    /// Fraction of the closest-hit rays that hit something.
    pub hit_fraction: f64,
    /// Fraction of the visibility queries that found an occluder.
    pub occluded_fraction: f64,
}

/// A generated query: a form-factor-like ray from `p`, and a visibility pair `p`, `q`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Query {
    /// From `p` (offset off its patch), cosine-distributed about the patch normal.
    pub ray: Ray,
    /// A uniform point on patch `patch_p`.
    pub p: DVec3,
    pub patch_p: u32,
    /// A uniform point on patch `patch_q` (uniformly chosen, may equal `patch_p`).
    pub q: DVec3,
    pub patch_q: u32,
}

/// A uniform point on patch `i` ([`PatchSampler::point_random`] over its fan triangles).
fn point_on_patch(trace: &TraceMesh, i: u32, rng: &mut Pcg32) -> DVec3 {
    let tris: Vec<[DVec3; 3]> = trace
        .patch_prims(i)
        .map(|p| trace.bvh().triangle(p))
        .collect();
    let mut corners = vec![tris[0][0], tris[0][1]];
    corners.extend(tris.iter().map(|t| t[2]));
    PatchSampler::new(&corners).point_random(rng)
}

/// Times closest-hit, any-hit and visibility queries on `rays` form-factor-like rays each.
///
/// Library code never prints; the caller formats the result. An empty mesh gives zero rates.
pub fn measure_throughput(trace: &TraceMesh, rays: usize, seed: u64) -> Throughput {
    let bvh = trace.bvh();
    let n_patches = trace.patch_count() as u32;
    let triangles: Vec<[DVec3; 3]> = (0..bvh.len() as u32).map(|p| bvh.triangle(p)).collect();
    let start = Instant::now();
    let rebuilt = Bvh::build(triangles);
    let build_seconds = start.elapsed().as_secs_f64();
    drop(rebuilt);
    let mut out = Throughput {
        rays,
        threads: rayon::current_num_threads(),
        patches: n_patches as usize,
        triangles: bvh.len(),
        nodes: bvh.node_count(),
        depth: bvh.depth(),
        build_seconds,
        closest_hit_per_s: 0.0,
        any_hit_per_s: 0.0,
        visible_per_s: 0.0,
        hit_fraction: 0.0,
        occluded_fraction: 0.0,
    };
    if n_patches == 0 || rays == 0 {
        return out;
    }

    let queries = sample_queries(trace, rays, seed);

    let time = |f: &(dyn Fn(&Query) -> bool + Sync)| {
        let start = Instant::now();
        let count: usize = queries
            .par_chunks(CHUNK)
            .map(|c| c.iter().filter(|q| f(q)).count())
            .sum();
        (rays as f64 / start.elapsed().as_secs_f64(), count)
    };
    // Warm-up: page in the nodes and spin up the pool.
    time(&|q| bvh.any_hit(&q.ray, 0.0, f64::INFINITY));
    let (rate, hits) = time(&|q| bvh.closest_hit(&q.ray, 0.0, f64::INFINITY).is_some());
    out.closest_hit_per_s = rate;
    out.hit_fraction = hits as f64 / rays as f64;
    out.any_hit_per_s = time(&|q| bvh.any_hit(&q.ray, 0.0, f64::INFINITY)).0;
    let (rate, visible) = time(&|q| trace.visible(q.p, q.patch_p, q.q, q.patch_q));
    out.visible_per_s = rate;
    out.occluded_fraction = 1.0 - visible as f64 / rays as f64;
    out
}

/// The `rays` queries [`measure_throughput`] times (the same for any thread count); none for
/// an empty mesh.
pub fn sample_queries(trace: &TraceMesh, rays: usize, seed: u64) -> Vec<Query> {
    let bvh = trace.bvh();
    let n_patches = trace.patch_count() as u32;
    if n_patches == 0 {
        return Vec::new();
    }
    let chunks = rays.div_ceil(CHUNK);
    (0..chunks)
        .into_par_iter()
        .flat_map_iter(|c| {
            let mut rng = Pcg32::new(seed, c as u64);
            let len = CHUNK.min(rays - c * CHUNK);
            (0..len)
                .map(|_| {
                    let i = rng.below(n_patches);
                    let p = point_on_patch(trace, i, &mut rng);
                    let prim = trace.patch_prims(i).start;
                    let t = bvh.triangle(prim);
                    let n = (t[1] - t[0]).cross(t[2] - t[0]).normalize();
                    let (s, b) = orthonormal_basis(n);
                    let l = cosine_hemisphere(DVec2::new(rng.next_f64(), rng.next_f64()));
                    let dir = (l.x * s + l.y * b + l.z * n).normalize();
                    let ray = Ray::new(trace.offset_origin(p, n, dir), dir);
                    let j = rng.below(n_patches);
                    let q = point_on_patch(trace, j, &mut rng);
                    Query {
                        ray,
                        p,
                        patch_p: i,
                        q,
                        patch_q: j,
                    }
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// A Cornell-like box: five walls of a 5.5-unit cube open at `z = 5.5` (front faces inward),
/// a short (1.65) and a tall (3.3) block of 1.65 × 1.65 footprint turned by ∓17° (five faces
/// each, outward), every face a structured grid of quads no longer than `max_edge`.
/// About `189 / max_edge²` patches; one surface per face.
///
/// Precondition: `max_edge` finite and > 0.
pub fn cornell_like_box(max_edge: f64) -> Mesh {
    let mut b = GridBuilder::default();
    let s = 5.5;
    let o = DVec3::ZERO;
    // Walls: floor, ceiling, back, left, right; normals inward.
    b.quad(o, s * DVec3::Z, s * DVec3::X, DVec3::Y, max_edge);
    b.quad(
        s * DVec3::Y,
        s * DVec3::X,
        s * DVec3::Z,
        -DVec3::Y,
        max_edge,
    );
    b.quad(o, s * DVec3::X, s * DVec3::Y, DVec3::Z, max_edge);
    b.quad(o, s * DVec3::Y, s * DVec3::Z, DVec3::X, max_edge);
    b.quad(
        s * DVec3::X,
        s * DVec3::Z,
        s * DVec3::Y,
        -DVec3::X,
        max_edge,
    );
    let side = 1.65;
    for (centre, height, angle) in [
        (DVec3::new(3.9, 0.0, 3.9), side, -17f64.to_radians()),
        (DVec3::new(1.5, 0.0, 1.7), 2.0 * side, 17f64.to_radians()),
    ] {
        let ex = side * DVec3::new(angle.cos(), 0.0, angle.sin());
        let ez = side * DVec3::new(-angle.sin(), 0.0, angle.cos());
        let base = centre - 0.5 * ex - 0.5 * ez;
        let up = height * DVec3::Y;
        // Top, then the four sides; normals outward.
        b.quad(base + up, ex, ez, DVec3::Y, max_edge);
        b.quad(base, ex, up, -ez.normalize(), max_edge);
        b.quad(base + ez, ex, up, ez.normalize(), max_edge);
        b.quad(base, ez, up, -ex.normalize(), max_edge);
        b.quad(base + ex, ez, up, ex.normalize(), max_edge);
    }
    Mesh::new(b.vertices, b.patches, b.surfaces)
}

#[derive(Default)]
struct GridBuilder {
    vertices: Vec<DVec3>,
    patches: Vec<Patch>,
    surfaces: Vec<std::ops::Range<u32>>,
}

impl GridBuilder {
    /// The parallelogram `o + a e1 + b e2`, `a, b in [0, 1]`, as a grid of quads whose
    /// front faces `facing`.
    fn quad(&mut self, o: DVec3, e1: DVec3, e2: DVec3, facing: DVec3, max_edge: f64) {
        let (e1, e2) = if e1.cross(e2).dot(facing) >= 0.0 {
            (e1, e2)
        } else {
            (e2, e1)
        };
        let nu = (e1.length() / max_edge).ceil().max(1.0) as u32;
        let nv = (e2.length() / max_edge).ceil().max(1.0) as u32;
        let first_vertex = self.vertices.len() as u32;
        for j in 0..=nv {
            for i in 0..=nu {
                self.vertices
                    .push(o + (i as f64 / nu as f64) * e1 + (j as f64 / nv as f64) * e2);
            }
        }
        let surface = SurfaceId(self.surfaces.len() as u32);
        let first_patch = self.patches.len() as u32;
        let normal = e1.cross(e2).normalize();
        for j in 0..nv {
            for i in 0..nu {
                let v = |di: u32, dj: u32| first_vertex + (j + dj) * (nu + 1) + i + di;
                let corners = [v(0, 0), v(1, 0), v(1, 1), v(0, 1)];
                let p: Vec<DVec3> = corners.iter().map(|&c| self.vertices[c as usize]).collect();
                let area = 0.5
                    * ((p[1] - p[0]).cross(p[2] - p[0]).length()
                        + (p[2] - p[0]).cross(p[3] - p[0]).length());
                self.patches.push(Patch {
                    corners,
                    corner_count: 4,
                    surface,
                    area,
                    centroid: 0.25 * (p[0] + p[1] + p[2] + p[3]),
                    normal,
                });
            }
        }
        self.surfaces.push(first_patch..self.patches.len() as u32);
    }
}
