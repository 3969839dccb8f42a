//! Analytic spheres: a numerically stable ray/sphere test and the sphereflake.
//!
//! Intersection (Haines, Günther & Akenine-Möller 2019, "Precision improvements for ray/sphere
//! intersection", Ray Tracing Gems ch. 7): with `f = o - c` and unit `d`, the discriminant is
//! `r^2 - |f - (f.d) d|^2` (no cancellation of two large squares), and the roots are
//! `q = -(f.d) - sign(f.d) sqrt(disc)`, `t = (|f|^2 - r^2) / q` and `t = q` (no cancellation
//! in the near root). Error: a few ulp of `|f|` in `t` for any distance and radius, where the
//! textbook formula loses `(|f| / r)^2` ulp.
//!
//! Sphereflake (Haines 1987, "A proposal for standard graphics environments", the SPD
//! `balls` scene): a sphere carrying 9 children of a third of its radius touching it — 6
//! around its equator and 3 above, tilted — recursively; level `L` has `(9^(L+1) - 1) / 8`
//! spheres (7381 at level 4).

use glam::DVec3;

use super::grid::CellGrid;
use super::Accel;
use crate::sampling::orthonormal_basis;
use crate::trace::Ray;

/// A sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub center: DVec3,
    pub radius: f64,
}

impl Sphere {
    /// The two ray parameters where `ray` (unit direction) meets the sphere, near first, or
    /// None when it misses (a tangent ray counts as a double root).
    pub fn roots(&self, ray: &Ray) -> Option<(f64, f64)> {
        let f = ray.origin - self.center;
        let fd = f.dot(ray.dir);
        let perp = f - fd * ray.dir;
        let r2 = self.radius * self.radius;
        let disc = r2 - perp.length_squared();
        if disc < 0.0 || disc.is_nan() {
            return None;
        }
        let q = -fd - disc.sqrt().copysign(fd);
        let c = f.length_squared() - r2;
        if q == 0.0 {
            // Origin at the centre-tangent degenerate case: f.d = 0 and disc = 0.
            return Some((0.0, 0.0));
        }
        let (a, b) = (c / q, q);
        Some(if a <= b { (a, b) } else { (b, a) })
    }

    /// The nearest ray parameter in `(t_min, t_max)` where `ray` meets the sphere.
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let (a, b) = self.roots(ray)?;
        [a, b].into_iter().find(|&t| t > t_min && t < t_max)
    }

    /// The outward unit normal at point `p` of the sphere.
    pub fn normal(&self, p: DVec3) -> DVec3 {
        (p - self.center) / self.radius
    }
}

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
    fn far_small_spheres_are_hit_accurately() {
        // A sphere of radius 1 at distance 1e7: the textbook discriminant b^2 - c loses all
        // digits (1e14 - (1e14 - 1)); the stable one keeps t to ~1e-9 relative.
        let s = Sphere {
            center: DVec3::new(0.0, 0.0, 1e7),
            radius: 1.0,
        };
        let ray = Ray::new(DVec3::new(0.5, 0.0, 0.0), DVec3::Z);
        let (a, b) = s.roots(&ray).expect("hits");
        let h = (1.0f64 - 0.25).sqrt();
        assert!(
            (a - (1e7 - h)).abs() < 1e-8 && (b - (1e7 + h)).abs() < 1e-8,
            "{a} {b}"
        );
        // From inside: one root behind, one ahead.
        let inside = Ray::new(s.center, DVec3::X);
        assert_eq!(s.intersect(&inside, 0.0, f64::INFINITY), Some(1.0));
        assert!(s
            .roots(&Ray::new(DVec3::new(1.5, 0.0, 0.0), DVec3::Z))
            .is_none());
    }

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
