//! Geometry and rays: triangles, a BVH, closest-hit and any-hit queries, and the patch-level
//! view of them the form factors and the renderer use.
//!
//! Every query is exact where it matters for radiosity: the ray/triangle test is watertight
//! (Woop, Benthin & Wald 2013, [`triangle`]), so a ray through a shared edge or vertex of a
//! closed mesh always hits; box tests are conservative ([`bvh`]), so the BVH never loses a hit
//! the triangle test would find; and rays leave surfaces by [`offset_ray_origin`] or by
//! excluding their own patch ([`TraceMesh::visible`]), so they never hit where they start.
//!
//! [`TraceMesh`] wraps a [`Bvh`] over the fan triangles of a [`meshing::Mesh`]'s patches, in
//! patch order, with the triangle → patch map, and optionally each patch's [`Pane`]
//! ([`TraceMesh::with_panes`]): [`TraceMesh::transmittance`] and [`TraceMesh::passage`] walk
//! a segment's hits nearest first, multiplying `tau(theta)` of each clear pane and stopping at
//! anything else. A mesh without transmitting patches answers them by the boolean any-hit
//! query (1 or 0), at its cost. With the `bench` feature, [`queries`] samples
//! form-factor-like rays, the workload the `bench` subcommand times.

mod bvh;
pub mod grid;
#[cfg(feature = "bench")]
pub mod queries;
mod ray;
mod sphere;
mod tracer;
mod triangle;

use std::ops::Range;

use glam::DVec3;
use meshing::Mesh;

use crate::color::Rgb;
use crate::glazing::Pane;

pub use bvh::{Aabb, Bvh, MAX_COORDINATE};
pub use grid::Grid;
#[cfg(feature = "bench")]
pub use queries::{sample_queries, Query};
pub use ray::{offset_ray_origin, Hit, Ray, OFFSET_ULPS};
pub use sphere::Sphere;
pub use tracer::{Accel, Tracer, UnknownAccel};
pub use triangle::{intersect_triangle, PreparedRay, TriangleHit};

/// A BVH over the triangles of a patch mesh, with the triangle → patch map, and what each
/// patch does to a ray that meets it ([`Pane`]: opaque unless the scene's glazing says
/// otherwise).
#[derive(Clone, Debug)]
pub struct TraceMesh {
    bvh: Bvh,
    /// `patch_of[prim]`.
    patch_of: Vec<u32>,
    /// The triangles of patch `p` are `first_prim[p]..first_prim[p + 1]`.
    first_prim: Vec<u32>,
    /// Per patch, its pane and unit normal; None when no patch transmits (every query is then
    /// the boolean one, at no extra cost).
    glazing: Option<Glazing>,
}

/// The panes of a glazed mesh.
#[derive(Clone, Debug)]
struct Glazing {
    panes: Vec<Pane>,
    normals: Vec<DVec3>,
    /// Whether some pane is clear (see-through); without, transmittance is visibility.
    clear: bool,
}

/// What a segment passes ([`TraceMesh::passage`]), per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Passage {
    /// `prod_k tau_k(theta_k)` over the clear panes crossed: 1 unobstructed, 0 behind any
    /// opaque or diffusing patch.
    pub transmittance: Rgb,
    /// `sum_k prod_{m <= k} tau_m` over the panes whose front the light meets, the panes
    /// numbered from the segment's start: the weight of light travelling from the start that
    /// each pane passes on from its front, summed (the transmitted power of the energy
    /// balance: light arriving on a front is counted in that pane's irradiance, so what it
    /// passes on must not also count as absorbed there; light meeting a back side is not in
    /// any irradiance); 0 without panes or when blocked.
    pub transmitted: Rgb,
}

impl TraceMesh {
    /// Builds the BVH over every patch's fan triangles ([`meshing::Patch::triangles`]), patch
    /// by patch, so each patch's triangles are a contiguous range of primitive ids.
    pub fn new(mesh: &Mesh) -> TraceMesh {
        let mut triangles = Vec::with_capacity(mesh.patches.len() * 2);
        let mut patch_of = Vec::with_capacity(mesh.patches.len() * 2);
        let mut first_prim = Vec::with_capacity(mesh.patches.len() + 1);
        for (i, patch) in mesh.patches.iter().enumerate() {
            first_prim.push(triangles.len() as u32);
            for [a, b, c] in patch.triangles() {
                triangles.push([
                    mesh.vertices[a as usize],
                    mesh.vertices[b as usize],
                    mesh.vertices[c as usize],
                ]);
                patch_of.push(i as u32);
            }
        }
        first_prim.push(triangles.len() as u32);
        TraceMesh {
            bvh: Bvh::build(triangles),
            patch_of,
            first_prim,
            glazing: None,
        }
    }

    /// [`TraceMesh::new`] with each patch's pane (`panes[i]` for patch i, e.g. from
    /// [`crate::glazing::patch_panes`]); all opaque is [`TraceMesh::new`] exactly. The
    /// triangles of diffusing panes are one-sided ([`Bvh::set_one_sided`]): a pane and its
    /// back side ([`crate::scene::Scene::add_back_sides`]) are coincident, and a ray meets the
    /// face on its side.
    ///
    /// # Panics
    /// If `panes.len()` is not the number of patches.
    pub fn with_panes(mesh: &Mesh, panes: Vec<Pane>) -> TraceMesh {
        assert_eq!(panes.len(), mesh.patches.len(), "one pane per patch");
        let mut out = TraceMesh::new(mesh);
        // The two faces of a diffusing pane: coincident, facing opposite ways, each met from
        // its front only.
        let one_sided: Vec<u32> = (0..panes.len() as u32)
            .filter(|&i| panes[i as usize].is_diffusing())
            .flat_map(|i| out.patch_prims(i))
            .collect();
        out.bvh.set_one_sided(&one_sided);
        if panes.iter().any(|p| *p != Pane::Opaque) {
            out.glazing = Some(Glazing {
                clear: panes.iter().any(Pane::is_clear),
                normals: mesh.patches.iter().map(|p| p.normal).collect(),
                panes,
            });
        }
        out
    }

    /// Patch `i`'s pane (opaque for a mesh without glazing).
    pub fn pane(&self, i: u32) -> Pane {
        self.glazing
            .as_ref()
            .map_or(Pane::Opaque, |g| g.panes[i as usize])
    }

    /// Whether some patch is clear glass (rays pass through it).
    pub fn has_clear_glass(&self) -> bool {
        self.glazing.as_ref().is_some_and(|g| g.clear)
    }

    /// Whether some patch transmits (clear or diffusing).
    pub fn has_glazing(&self) -> bool {
        self.glazing.is_some()
    }

    /// `tau(theta)` of clear patch `patch` for a ray along unit `dir`, None for a patch that
    /// stops rays.
    pub fn pane_tau(&self, patch: u32, dir: DVec3) -> Option<Rgb> {
        let g = self.glazing.as_ref()?;
        let pane = &g.panes[patch as usize];
        pane.is_clear()
            .then(|| pane.tau(dir.dot(g.normals[patch as usize]).abs()))
    }

    /// The transmittance of the open segment from `p` (on patch `patch_p`) to `q` (on patch
    /// `patch_q`), per channel: 1 unobstructed, 0 behind any opaque (or diffusing) patch, the
    /// product of `tau(theta)` over the clear panes crossed otherwise (the same both ways). The
    /// segment conventions of [`TraceMesh::visible`]; without clear glass it is that boolean
    /// query (1 or 0), at its cost.
    pub fn transmittance(&self, p: DVec3, patch_p: u32, q: DVec3, patch_q: u32) -> Rgb {
        if !self.has_clear_glass() {
            return if self.visible(p, patch_p, q, patch_q) {
                Rgb::splat(1.0)
            } else {
                Rgb::ZERO
            };
        }
        self.passage(p, patch_p, q, patch_q).transmittance
    }

    /// [`TraceMesh::transmittance`] with the light the crossed panes pass on ([`Passage`]),
    /// for light travelling from `p` to `q`.
    pub fn passage(&self, p: DVec3, patch_p: u32, q: DVec3, patch_q: u32) -> Passage {
        let d = q - p;
        let dist = d.length();
        let eps = self.contact_eps();
        let open = Passage {
            transmittance: Rgb::splat(1.0),
            transmitted: Rgb::ZERO,
        };
        if dist <= 2.0 * eps {
            return open;
        }
        let ray = Ray::new(p, d / dist);
        self.ray_passage(&ray, eps, dist - eps, &[patch_p, patch_q])
    }

    /// [`TraceMesh::passage`] along `ray` for `t` in `(t_min, t_max)`, ignoring the patches in
    /// `skip`: hits are taken nearest first; a clear pane multiplies the weight by its `tau`
    /// and the search goes on past it (a pane crossed once is ignored after, so a ray through
    /// an edge between two of its triangles counts it once, and patches of one pane meeting at
    /// an edge within `contact` distance count once), anything else stops it.
    pub fn ray_passage(&self, ray: &Ray, t_min: f64, t_max: f64, skip: &[u32]) -> Passage {
        let mut out = Passage {
            transmittance: Rgb::splat(1.0),
            transmitted: Rgb::ZERO,
        };
        let Some(g) = &self.glazing else {
            let accept = |prim: u32| !skip.contains(&self.patch_of[prim as usize]);
            if self.bvh.any_hit_filtered(ray, t_min, t_max, accept) {
                out.transmittance = Rgb::ZERO;
            }
            return out;
        };
        let mut crossed: Vec<u32> = Vec::new();
        let mut last_t = f64::NEG_INFINITY;
        let mut lo = t_min;
        let eps = self.contact_eps();
        loop {
            let hit = self.bvh.closest_hit_filtered(ray, lo, t_max, |prim| {
                let patch = self.patch_of[prim as usize];
                !skip.contains(&patch) && !crossed.contains(&patch)
            });
            let Some(hit) = hit else {
                return out;
            };
            let j = self.patch_of[hit.prim as usize];
            let pane = &g.panes[j as usize];
            if !pane.is_clear() {
                out.transmittance = Rgb::ZERO;
                out.transmitted = Rgb::ZERO;
                return out;
            }
            crossed.push(j);
            // Two patches of one pane meeting at an edge: both hit at (nearly) one t.
            if hit.t - last_t > eps.max(1e-9 * hit.t.abs()) {
                let cos = ray.dir.dot(g.normals[j as usize]);
                out.transmittance = out.transmittance * pane.tau(cos.abs());
                if cos < 0.0 {
                    out.transmitted += out.transmittance;
                }
                last_t = hit.t;
            }
            lo = hit.t;
        }
    }

    /// The underlying BVH; its primitive ids are the ones [`TraceMesh::patch_of`] maps.
    pub fn bvh(&self) -> &Bvh {
        &self.bvh
    }

    /// The number of patches.
    pub fn patch_count(&self) -> usize {
        self.first_prim.len() - 1
    }

    /// The patch triangle `prim` belongs to.
    ///
    /// # Panics
    /// If `prim` is not a primitive id of this mesh.
    pub fn patch_of(&self, prim: u32) -> u32 {
        self.patch_of[prim as usize]
    }

    /// The primitive ids of `patch`'s triangles.
    ///
    /// # Panics
    /// If `patch >= self.patch_count()`.
    pub fn patch_prims(&self, patch: u32) -> Range<u32> {
        self.first_prim[patch as usize]..self.first_prim[patch as usize + 1]
    }

    /// The nearest hit with `t` in `(t_min, t_max)`; `hit.prim` maps to a patch by
    /// [`TraceMesh::patch_of`].
    pub fn closest_hit(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<Hit> {
        self.bvh.closest_hit(ray, t_min, t_max)
    }

    /// Whether anything is hit with `t` in `(t_min, t_max)`.
    pub fn any_hit(&self, ray: &Ray, t_min: f64, t_max: f64) -> bool {
        self.bvh.any_hit(ray, t_min, t_max)
    }

    /// [`TraceMesh::closest_hit`] ignoring the triangles of patch `skip` (the shooter's own).
    pub fn closest_hit_except(&self, ray: &Ray, t_min: f64, t_max: f64, skip: u32) -> Option<Hit> {
        let r = self.patch_prims(skip);
        self.bvh
            .closest_hit_filtered(ray, t_min, t_max, |p| !r.contains(&p))
    }

    /// [`TraceMesh::any_hit`] ignoring the triangles of the two patches in `skip` (which may
    /// be equal).
    pub fn any_hit_except(&self, ray: &Ray, t_min: f64, t_max: f64, skip: [u32; 2]) -> bool {
        self.bvh
            .any_hit_filtered(ray, t_min, t_max, self.outside(skip))
    }

    /// Accepts every primitive but the triangles of the two patches in `skip`.
    fn outside(&self, skip: [u32; 2]) -> impl Fn(u32) -> bool {
        let (a, b) = (self.patch_prims(skip[0]), self.patch_prims(skip[1]));
        move |p| !a.contains(&p) && !b.contains(&p)
    }

    /// Whether the open segment from `p` (on patch `patch_p`) to `q` (on patch `patch_q`)
    /// is free of other patches.
    ///
    /// The segment meets each (planar, convex) end patch's plane only at its end point, so
    /// ignoring the two end patches removes the self-intersections without any offset. Hits
    /// within `OFFSET_ULPS · ε · scale` of either end (rounding-level contact with a patch
    /// that meets an end patch at an edge) do not count. Coincident points are visible.
    pub fn visible(&self, p: DVec3, patch_p: u32, q: DVec3, patch_q: u32) -> bool {
        self.visible_by(p, patch_p, q, patch_q, |ray, t_min, t_max, skip| {
            self.any_hit_except(ray, t_min, t_max, skip)
        })
    }

    /// [`TraceMesh::visible`] with the any-hit query `occluded(ray, t_min, t_max, skip)` (over
    /// the BVH or another structure on the same primitives), `skip` the two end patches.
    fn visible_by(
        &self,
        p: DVec3,
        patch_p: u32,
        q: DVec3,
        patch_q: u32,
        occluded: impl FnOnce(&Ray, f64, f64, [u32; 2]) -> bool,
    ) -> bool {
        let d = q - p;
        let dist = d.length();
        let eps = self.contact_eps();
        if dist <= 2.0 * eps {
            return true;
        }
        let ray = Ray::new(p, d / dist);
        !occluded(&ray, eps, dist - eps, [patch_p, patch_q])
    }

    /// Distance within which a hit counts as rounding-level contact with a segment's end:
    /// `OFFSET_ULPS · ε · scale`.
    pub(crate) fn contact_eps(&self) -> f64 {
        OFFSET_ULPS * f64::EPSILON * self.bvh.error_scale()
    }

    /// [`offset_ray_origin`] with this scene's error scale.
    pub fn offset_origin(&self, p: DVec3, n: DVec3, dir: DVec3) -> DVec3 {
        offset_ray_origin(p, n, dir, self.bvh.error_scale())
    }
}
