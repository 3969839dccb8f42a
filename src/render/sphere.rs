//! Sphere scenes for the renderer: the sphereflake and the sphere index (BVH or grid); the
//! sphere itself and its ray test are [`crate::trace::Sphere`].
//!
//! Sphereflake (Haines 1987, "A proposal for standard graphics environments", the SPD
//! `balls` scene): a sphere carrying 9 children of a third of its radius touching it — 6
//! around its equator and 3 above, tilted — recursively; level `L` has `(9^(L+1) - 1) / 8`
//! spheres (7381 at level 4).

use glam::DVec3;

use crate::sampling::orthonormal_basis;
use crate::trace::grid::CellGrid;
pub use crate::trace::Sphere;
use crate::trace::{Accel, Ray};

/// The sphereflake of `level` (0: one sphere) on a base sphere at `center` with `radius`,
/// its "up" along `axis` (unit): `(9^(level+1) - 1) / 8` spheres, parents before children.
pub fn sphereflake(center: DVec3, radius: f64, axis: DVec3, level: u32) -> Vec<Sphere> {
    let mut out = Vec::new();
    grow(center, radius, axis.normalize(), level, &mut out);
    out
}

fn grow(center: DVec3, radius: f64, axis: DVec3, level: u32, out: &mut Vec<Sphere>) {
    out.push(Sphere { center, radius });
    if level == 0 {
        return;
    }
    let (t, b) = orthonormal_basis(axis);
    let child = radius / 3.0;
    // 6 children around the equator (elevation 0), 3 above at elevation 60 degrees, offset by
    // 30 degrees in azimuth: the SPD layout.
    let dirs = (0..6)
        .map(|k| (0.0f64, f64::from(k) * 60.0))
        .chain((0..3).map(|k| (60.0f64, 30.0 + f64::from(k) * 120.0)));
    for (elev, azim) in dirs {
        let (e, a) = (elev.to_radians(), azim.to_radians());
        let dir = (e.cos() * (a.cos() * t + a.sin() * b) + e.sin() * axis).normalize();
        grow(center + (radius + child) * dir, child, dir, level - 1, out);
    }
}

/// Haines' (1987) SPD `balls` scene as a JSON scene file (format version 1), in our axes (+y
/// up): the sphereflake of `level` on a base sphere of radius 0.5 at the origin, standing on a
/// 12 x 12 diffuse floor (reflectance 0.6) at y = -0.5, under the SPD's three point lights
/// (intensity 4 W/sr each), seen from the SPD's eye (2.1, 1.7, -1.3) with a 45 degree field of
/// view. The flake's spheres are render-only (`spheres`: mirror 0.5, specular 0.5, shininess 3,
/// the SPD's `f .. 0.5 0.5 3.0827` surface); the floor is the radiosity pass, lit by the lights'
/// first shot.
pub fn sphereflake_scene(level: u32) -> serde_json::Value {
    let flake = sphereflake(DVec3::ZERO, 0.5, DVec3::Y, level);
    let spheres: Vec<serde_json::Value> = flake
        .iter()
        .map(|s| {
            serde_json::json!({
                "center": s.center.to_array(),
                "radius": s.radius,
                "mirror": 0.5,
                "specular": 0.5,
                "shininess": 3.0827,
            })
        })
        .collect();
    let y = -0.5;
    serde_json::json!({
        "version": 1,
        "name": format!("sphereflake_{level}"),
        "materials": {"floor": {"reflectance": [0.6, 0.6, 0.6]}},
        "surfaces": [{
            "name": "floor",
            "material": "floor",
            "polygon": [[-6.0, y, -6.0], [-6.0, y, 6.0], [6.0, y, 6.0], [6.0, y, -6.0]],
        }],
        "meshing": {"max_edge": 0.25},
        "lights": [
            {"position": [4.0, 2.0, -3.0], "intensity": 4.0},
            {"position": [1.0, 4.0, 4.0], "intensity": 4.0},
            {"position": [-3.0, 5.0, -1.0], "intensity": 4.0},
        ],
        "camera": {
            "position": [2.1, 1.7, -1.3],
            "look_at": [0.0, 0.0, 0.0],
            "up": [0.0, 1.0, 0.0],
            "fov_deg": 45.0,
            "width": 512,
            "height": 512,
        },
        "spheres": spheres,
    })
}

/// A bounding volume hierarchy over spheres (median splits on the longest axis of the centres,
/// up to [`LEAF_SIZE`] spheres per leaf): closest-hit queries in `O(log n)` for sphereflakes.
#[derive(Clone, Debug, Default)]
pub struct SphereBvh {
    nodes: Vec<SphereNode>,
    /// Sphere indices, leaf by leaf.
    order: Vec<u32>,
}

/// Spheres per leaf at most.
pub const LEAF_SIZE: usize = 4;

#[derive(Clone, Copy, Debug)]
struct SphereNode {
    lo: DVec3,
    hi: DVec3,
    /// Leaf: `order[start..start + count]`; inner (count 0): children `self + 1` and `start`.
    start: u32,
    count: u32,
}

impl SphereBvh {
    /// Builds the hierarchy over `spheres` (indices refer to that slice).
    pub fn build(spheres: &[Sphere]) -> SphereBvh {
        let mut bvh = SphereBvh {
            nodes: Vec::with_capacity(2 * spheres.len() / LEAF_SIZE + 1),
            order: (0..spheres.len() as u32).collect(),
        };
        if !spheres.is_empty() {
            let n = spheres.len();
            bvh.split(spheres, 0, n);
        }
        bvh
    }

    fn split(&mut self, spheres: &[Sphere], start: usize, end: usize) -> usize {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        let (mut clo, mut chi) = (lo, hi);
        for &k in &self.order[start..end] {
            let s = &spheres[k as usize];
            lo = lo.min(s.center - DVec3::splat(s.radius));
            hi = hi.max(s.center + DVec3::splat(s.radius));
            clo = clo.min(s.center);
            chi = chi.max(s.center);
        }
        let at = self.nodes.len();
        self.nodes.push(SphereNode {
            lo,
            hi,
            start: start as u32,
            count: (end - start) as u32,
        });
        if end - start <= LEAF_SIZE {
            return at;
        }
        let e = chi - clo;
        let axis = if e.x >= e.y && e.x >= e.z {
            0
        } else if e.y >= e.z {
            1
        } else {
            2
        };
        let mid = (start + end) / 2;
        self.order[start..end].select_nth_unstable_by(mid - start, |a, b| {
            spheres[*a as usize].center[axis].total_cmp(&spheres[*b as usize].center[axis])
        });
        self.split(spheres, start, mid);
        let right = self.split(spheres, mid, end);
        self.nodes[at].start = right as u32;
        self.nodes[at].count = 0;
        at
    }

    /// The nearest `(sphere, t)` with `t < t_max`, where `hit(k, limit)` gives sphere `k`'s
    /// accepted ray parameter below `limit` (the caller decides which roots count).
    pub fn closest(
        &self,
        ray: &Ray,
        t_max: f64,
        mut hit: impl FnMut(usize, f64) -> Option<f64>,
    ) -> Option<(usize, f64)> {
        if self.nodes.is_empty() {
            return None;
        }
        let inv = DVec3::ONE / ray.dir;
        let mut best: Option<(usize, f64)> = None;
        // Median splits halve the sphere count per level: depth <= log2(n) + 1 < 64.
        let mut stack = [0usize; 64];
        let mut top = 1;
        while top > 0 {
            top -= 1;
            let i = stack[top];
            let node = self.nodes[i];
            let limit = best.map_or(t_max, |b| b.1);
            let t0 = (node.lo - ray.origin) * inv;
            let t1 = (node.hi - ray.origin) * inv;
            let near = t0.min(t1).max_element();
            let far = t0.max(t1).min_element();
            // NaN (a zero direction component on a slab face) is treated as overlap.
            if near > far.min(limit) || far < 0.0 {
                continue;
            }
            if node.count > 0 {
                let leaf = &self.order[node.start as usize..(node.start + node.count) as usize];
                for &k in leaf {
                    let limit = best.map_or(t_max, |b| b.1);
                    if let Some(t) = hit(k as usize, limit) {
                        best = Some((k as usize, t));
                    }
                }
            } else {
                stack[top] = node.start as usize;
                stack[top + 1] = i + 1;
                top += 2;
            }
        }
        best
    }
}

/// The sphere index of the renderer: a [`SphereBvh`] or a uniform grid over the spheres'
/// boxes (`--accel`).
#[derive(Clone, Debug)]
pub enum SphereIndex {
    Bvh(SphereBvh),
    Grid(CellGrid),
}

impl Default for SphereIndex {
    fn default() -> Self {
        SphereIndex::Bvh(SphereBvh::default())
    }
}

impl SphereIndex {
    /// Builds the structure `accel` names over `spheres`.
    pub fn build(spheres: &[Sphere], accel: Accel) -> SphereIndex {
        match accel {
            Accel::Bvh => SphereIndex::Bvh(SphereBvh::build(spheres)),
            Accel::Grid => {
                let boxes: Vec<(DVec3, DVec3)> = spheres
                    .iter()
                    .map(|s| {
                        let r = DVec3::splat(s.radius);
                        (s.center - r, s.center + r)
                    })
                    .collect();
                SphereIndex::Grid(CellGrid::build(&boxes))
            }
        }
    }

    /// As [`SphereBvh::closest`].
    pub fn closest(
        &self,
        ray: &Ray,
        t_max: f64,
        mut hit: impl FnMut(usize, f64) -> Option<f64>,
    ) -> Option<(usize, f64)> {
        match self {
            SphereIndex::Bvh(b) => b.closest(ray, t_max, hit),
            SphereIndex::Grid(g) => {
                let mut best: Option<(usize, f64)> = None;
                g.walk(ray, 0.0, t_max, |items, t_exit| {
                    for &k in items {
                        let limit = best.map_or(t_max, |b| b.1);
                        if let Some(t) = hit(k as usize, limit) {
                            best = Some((k as usize, t));
                        }
                    }
                    best.is_some_and(|b| b.1 <= t_exit)
                });
                best
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_bvh_finds_the_brute_force_nearest_hit() {
        let flake = sphereflake(DVec3::ZERO, 1.0, DVec3::Z, 2);
        let bvh = SphereBvh::build(&flake);
        let grid = SphereIndex::build(&flake, Accel::Grid);
        let mut hits = 0;
        for k in 0..3000 {
            let mut r = crate::sampling::Pcg32::new(9, k);
            let mut u = || 2.0 * r.next_f64() - 1.0;
            let o = DVec3::new(u(), u(), u()) * 4.0;
            let d = DVec3::new(u(), u(), u());
            if d.length() < 1e-3 {
                continue;
            }
            let ray = Ray::new(o, d.normalize());
            let brute = flake
                .iter()
                .enumerate()
                .filter_map(|(i, s)| s.intersect(&ray, 0.0, f64::INFINITY).map(|t| (i, t)))
                .min_by(|a, b| a.1.total_cmp(&b.1));
            let fast = bvh.closest(&ray, f64::INFINITY, |i, limit| {
                flake[i].intersect(&ray, 0.0, limit)
            });
            assert_eq!(brute, fast, "ray {k}");
            let gridded = grid.closest(&ray, f64::INFINITY, |i, limit| {
                flake[i].intersect(&ray, 0.0, limit)
            });
            assert_eq!(brute, gridded, "grid, ray {k}");
            hits += usize::from(brute.is_some());
        }
        assert!(hits > 100, "only {hits} hits");
    }

    #[test]
    fn sphereflake_counts_and_tangency() {
        let flake = sphereflake(DVec3::ZERO, 1.0, DVec3::Z, 4);
        assert_eq!(flake.len(), 7381);
        let one = sphereflake(DVec3::ZERO, 1.0, DVec3::Z, 1);
        assert_eq!(one.len(), 10);
        for c in &one[1..] {
            let gap = (c.center - one[0].center).length() - (1.0 + c.radius);
            assert!(gap.abs() < 1e-12, "child touches its parent: gap {gap}");
        }
        for (i, a) in one[1..].iter().enumerate() {
            for b in &one[i + 2..] {
                let d = (a.center - b.center).length();
                assert!(
                    d >= a.radius + b.radius - 1e-12,
                    "siblings overlap: {a:?} {b:?}"
                );
            }
        }
    }
}
