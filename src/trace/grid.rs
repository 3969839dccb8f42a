//! A uniform grid over the triangles of a [`Bvh`], traversed by 3D-DDA (Amanatides & Woo 1987,
//! "A fast voxel traversal algorithm for ray tracing"): the alternative acceleration structure
//! of `--accel grid`, for comparison with the BVH.
//!
//! Each triangle is listed in every cell its bounding box (padded by [`PAD`] of the grid
//! diagonal) overlaps; a ray visits the cells it crosses in order of `t`, testing their
//! triangles with the same watertight test as the BVH ([`PreparedRay`], the ray sheared once per
//! query), and stops when
//! the nearest hit so far lies before the exit of the current cell. The answers are the BVH's:
//! every hit point lies in a visited cell (the padding absorbs rounding at cell faces). No
//! mailboxing: a triangle spanning several cells may be tested more than once.
//!
//! | parameter | meaning | default | effect |
//! |---|---|---|---|
//! | `DENSITY` | target triangles per cell: cells = `N / DENSITY` over the box | 0.5 | time |
//! | `MAX_RES` | cells per axis at most | 256 | memory |

use glam::DVec3;

use super::{Bvh, Hit, PreparedRay, Ray};

/// Target triangles per cell.
pub const DENSITY: f64 = 0.5;
/// Largest number of cells per axis.
pub const MAX_RES: usize = 256;
/// Padding of triangle boxes, as a fraction of the grid diagonal.
pub const PAD: f64 = 1e-9;

/// A uniform grid of item lists over axis-aligned boxes (the traversal core, shared by the
/// triangle [`Grid`] and the sphere grid of [`crate::render::sphere`]).
#[derive(Clone, Debug)]
pub struct CellGrid {
    lo: DVec3,
    hi: DVec3,
    res: [usize; 3],
    cell: DVec3,
    /// Cell `c`'s items are `items[start[c]..start[c + 1]]` (CSR).
    start: Vec<u32>,
    items: Vec<u32>,
}

/// A uniform grid of triangle lists.
#[derive(Clone, Debug)]
pub struct Grid {
    triangles: Vec<[DVec3; 3]>,
    /// Per primitive, one-sided ([`Bvh::set_one_sided`]); empty when none is.
    one_sided: Vec<bool>,
    cells: CellGrid,
}

impl Grid {
    /// Builds the grid over `bvh`'s triangles; primitive ids are the BVH's.
    pub fn build(bvh: &Bvh) -> Grid {
        let n = bvh.len();
        let triangles: Vec<[DVec3; 3]> = (0..n as u32).map(|p| bvh.triangle(p)).collect();
        let boxes: Vec<(DVec3, DVec3)> = triangles
            .iter()
            .map(|t| (t[0].min(t[1]).min(t[2]), t[0].max(t[1]).max(t[2])))
            .collect();
        let one_sided: Vec<bool> = (0..n as u32).map(|p| bvh.is_one_sided(p)).collect();
        Grid {
            triangles,
            one_sided: if one_sided.contains(&true) {
                one_sided
            } else {
                Vec::new()
            },
            cells: CellGrid::build(&boxes),
        }
    }

    /// Whether a hit on primitive `p` from the side `front` counts (one-sided triangles are
    /// met from their front only).
    fn counts(&self, p: u32, front: bool) -> bool {
        front || self.one_sided.is_empty() || !self.one_sided[p as usize]
    }

    /// Cells per axis.
    pub fn resolution(&self) -> [usize; 3] {
        self.cells.res
    }

    /// Triangle references stored (a triangle counts once per cell it is listed in).
    pub fn references(&self) -> usize {
        self.cells.items.len()
    }

    /// The nearest hit with `t` in `(t_min, t_max)` among the triangles `accept` admits.
    pub fn closest_hit_filtered(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        accept: impl Fn(u32) -> bool,
    ) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut limit = t_max;
        let prepared = PreparedRay::new(ray.origin, ray.dir);
        self.cells
            .walk(ray, t_min.max(0.0), t_max, |items, t_exit| {
                for &p in items {
                    if !accept(p) {
                        continue;
                    }
                    let tri = &self.triangles[p as usize];
                    if let Some(h) = prepared
                        .intersect(tri, t_min, limit)
                        .filter(|h| self.counts(p, h.front))
                    {
                        limit = h.t;
                        best = Some(Hit {
                            t: h.t,
                            prim: p,
                            u: h.u,
                            v: h.v,
                            front: h.front,
                        });
                    }
                }
                // Stop once the nearest hit lies before this cell's exit.
                best.is_some_and(|b| b.t <= t_exit)
            });
        best
    }

    /// Whether any triangle `accept` admits is hit with `t` in `(t_min, t_max)`.
    pub fn any_hit_filtered(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        accept: impl Fn(u32) -> bool,
    ) -> bool {
        let mut found = false;
        let prepared = PreparedRay::new(ray.origin, ray.dir);
        self.cells.walk(ray, t_min.max(0.0), t_max, |items, _| {
            found = items.iter().any(|&p| {
                accept(p)
                    && prepared
                        .intersect(&self.triangles[p as usize], t_min, t_max)
                        .is_some_and(|h| self.counts(p, h.front))
            });
            found
        });
        found
    }
}

impl CellGrid {
    /// Builds the grid over item boxes `(lo, hi)`; item ids are indices into `boxes`.
    pub fn build(boxes: &[(DVec3, DVec3)]) -> CellGrid {
        let n = boxes.len();
        let (mut blo, mut bhi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for (a, b) in boxes {
            blo = blo.min(*a);
            bhi = bhi.max(*b);
        }
        let (lo, hi) = if n == 0 || !(blo.is_finite() && bhi.is_finite()) {
            (DVec3::ZERO, DVec3::ONE)
        } else {
            let pad = ((bhi - blo).length() * 1e-6).max(1e-300);
            (blo - DVec3::splat(pad), bhi + DVec3::splat(pad))
        };
        let extent = hi - lo;
        let volume = extent.x * extent.y * extent.z;
        let k = ((n as f64 / DENSITY) / volume).cbrt();
        let res =
            [extent.x, extent.y, extent.z].map(|e| ((e * k).ceil() as usize).clamp(1, MAX_RES));
        let cell = extent / DVec3::new(res[0] as f64, res[1] as f64, res[2] as f64);
        let pad = extent.length() * PAD;
        let cells = res[0] * res[1] * res[2];
        let idx = |p: DVec3, a: usize| {
            (((p[a] - lo[a]) / cell[a]).floor().max(0.0) as usize).min(res[a] - 1)
        };
        let each = |(blo, bhi): &(DVec3, DVec3), f: &mut dyn FnMut(usize)| {
            let (a, b) = (*blo - DVec3::splat(pad), *bhi + DVec3::splat(pad));
            for z in idx(a, 2)..=idx(b, 2) {
                for y in idx(a, 1)..=idx(b, 1) {
                    for x in idx(a, 0)..=idx(b, 0) {
                        f((z * res[1] + y) * res[0] + x);
                    }
                }
            }
        };
        let mut count = vec![0u32; cells + 1];
        for b in boxes {
            each(b, &mut |c| count[c + 1] += 1);
        }
        for c in 0..cells {
            count[c + 1] += count[c];
        }
        let mut fill = count.clone();
        let mut items = vec![0u32; count[cells] as usize];
        for (p, b) in boxes.iter().enumerate() {
            each(b, &mut |c| {
                items[fill[c] as usize] = p as u32;
                fill[c] += 1;
            });
        }
        CellGrid {
            lo,
            hi,
            res,
            cell,
            start: count,
            items,
        }
    }

    /// Cells per axis.
    pub fn resolution(&self) -> [usize; 3] {
        self.res
    }

    /// Visits the cells `ray` crosses within `[t_min, t_max]` in order, calling `visit(items,
    /// t_exit)` until it returns true.
    pub fn walk(
        &self,
        ray: &Ray,
        t_min: f64,
        t_max: f64,
        mut visit: impl FnMut(&[u32], f64) -> bool,
    ) {
        if self.items.is_empty()
            || t_min >= t_max
            || t_min.is_nan()
            || t_max.is_nan()
            || !ray.dir.is_finite()
        {
            return;
        }
        // Clip to the grid box (slab test).
        let inv = DVec3::ONE / ray.dir;
        let t0s = (self.lo - ray.origin) * inv;
        let t1s = (self.hi - ray.origin) * inv;
        let near = t0s.min(t1s);
        let far = t0s.max(t1s);
        let enter = near.max_element().max(t_min);
        let exit = far.min_element().min(t_max);
        if enter > exit || enter.is_nan() || exit.is_nan() {
            return;
        }
        let p = ray.at(enter);
        let mut cell = [0usize; 3];
        let mut step = [0isize; 3];
        let mut t_next = [f64::INFINITY; 3];
        let mut t_delta = [f64::INFINITY; 3];
        for a in 0..3 {
            let c = ((p[a] - self.lo[a]) / self.cell[a]).floor();
            cell[a] = (c.max(0.0) as usize).min(self.res[a] - 1);
            let d = ray.dir[a];
            if d > 0.0 {
                step[a] = 1;
                let edge = self.lo[a] + (cell[a] + 1) as f64 * self.cell[a];
                t_next[a] = (edge - ray.origin[a]) * inv[a];
                t_delta[a] = self.cell[a] * inv[a];
            } else if d < 0.0 {
                step[a] = -1;
                let edge = self.lo[a] + cell[a] as f64 * self.cell[a];
                t_next[a] = (edge - ray.origin[a]) * inv[a];
                t_delta[a] = -self.cell[a] * inv[a];
            }
        }
        loop {
            let c = (cell[2] * self.res[1] + cell[1]) * self.res[0] + cell[0];
            let items = &self.items[self.start[c] as usize..self.start[c + 1] as usize];
            let a = if t_next[0] < t_next[1] {
                if t_next[0] < t_next[2] {
                    0
                } else {
                    2
                }
            } else if t_next[1] < t_next[2] {
                1
            } else {
                2
            };
            let t_exit = t_next[a].min(exit);
            if !items.is_empty() && visit(items, t_exit) {
                return;
            }
            if t_next[a] > exit {
                return;
            }
            let next = cell[a] as isize + step[a];
            if next < 0 || next >= self.res[a] as isize {
                return;
            }
            cell[a] = next as usize;
            t_next[a] += t_delta[a];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    /// Random rays through a cloud of random triangles: the grid finds exactly the BVH's
    /// closest hits and any-hit answers.
    #[test]
    fn grid_answers_are_the_bvh_answers() {
        let mut rng = Pcg32::new(3, 0);
        let mut pt = |s: f64| {
            DVec3::new(rng.next_f64(), rng.next_f64(), rng.next_f64()) * s - DVec3::splat(s / 2.0)
        };
        let triangles: Vec<[DVec3; 3]> = (0..500)
            .map(|_| {
                let c = pt(10.0);
                [c + pt(1.5), c + pt(1.5), c + pt(1.5)]
            })
            .collect();
        let bvh = Bvh::build(triangles);
        let grid = Grid::build(&bvh);
        assert!(
            grid.resolution().iter().all(|&r| r > 1),
            "{:?}",
            grid.resolution()
        );
        let mut hits = 0;
        for k in 0..4000 {
            let mut r = Pcg32::new(4, k);
            let o = DVec3::new(r.next_f64(), r.next_f64(), r.next_f64()) * 16.0 - DVec3::splat(8.0);
            let d = DVec3::new(r.next_f64(), r.next_f64(), r.next_f64()) * 2.0 - DVec3::ONE;
            if d.length() < 1e-3 {
                continue;
            }
            let ray = Ray::new(o, d.normalize());
            let a = bvh.closest_hit(&ray, 0.0, f64::INFINITY);
            let b = grid.closest_hit_filtered(&ray, 0.0, f64::INFINITY, |_| true);
            assert_eq!(
                a.map(|h| (h.prim, h.t)),
                b.map(|h| (h.prim, h.t)),
                "ray {k}: {ray:?}"
            );
            hits += usize::from(a.is_some());
            let t_max = 3.0;
            assert_eq!(
                bvh.any_hit(&ray, 0.0, t_max),
                grid.any_hit_filtered(&ray, 0.0, t_max, |_| true),
                "any-hit of ray {k}"
            );
        }
        assert!(hits > 500, "too few hits ({hits}) to mean anything");
    }
}
