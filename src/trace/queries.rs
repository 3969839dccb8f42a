//! Form-factor-like ray queries, the workload of the `bench` subcommand's ray table, of the
//! `trace_rays` example and of the BVH tests (feature `bench`).
//!
//! Rays: a uniformly chosen patch, a uniform point on it (triangle chosen by area), a
//! cosine-weighted direction about its normal ([`crate::sampling::cosine_hemisphere`]), the
//! origin offset by [`super::offset_ray_origin`]; visibility queries join that point to a
//! uniform point on a second uniformly chosen patch ([`TraceMesh::visible`]). Queries are
//! generated in parallel chunks seeded per chunk, so they are the same for any thread count.
//!
//! | parameter | meaning | effect |
//! |---|---|---|
//! | `rays` | queries | more: steadier timing |
//! | `seed` | ray generator seed | which rays |

use glam::{DVec2, DVec3};
use rayon::prelude::*;

use super::{Ray, TraceMesh};
use crate::sampling::{cosine_hemisphere, orthonormal_basis, PatchSampler, Pcg32};

/// Queries per parallel work item (and per seeded stream).
const CHUNK: usize = 4096;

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

/// `rays` queries on `trace` (the same for any thread count); none for an empty mesh.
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
