//! The ray tree of the second pass (Whitted 1980; the two-pass method of Wallace, Cohen &
//! Greenberg 1987): what a camera ray sees at its first hit, and the specular rays it spawns.
//!
//! At a hit on a surface with material terms ([`crate::scene::Optics`]) the radiance toward the
//! eye is
//!
//! ```text
//! L = L_d + L_s + k_r L(R) + k_t L(T)
//! ```
//!
//! - `L_d`, the diffuse part, from the radiosity solution by the render mode (patches, Gouraud,
//!   or the final gather with exact direct light from emitters and point lights);
//! - `L_s = sum_l f_s I_l cos(theta_l) / r_l^2 V_l`, the highlights of the point lights, with one
//!   shadow feeler each (`V_l` in {0, 1}) and the energy-normalised lobe `f_s`: Blinn (1977)
//!   `k_s (n_s + 8) / (8 pi) (N.H)^n_s` (default) or Phong (1975) `k_s (n_s + 2) / (2 pi)
//!   (R_l.V)^n_s`, W/(m^2 sr) per W/sr of intensity;
//! - `k_r L(R)` and `k_t L(T)`, the mirror direction `R = u - 2 (u.N) N` and the refracted one by
//!   Snell's law (`eta_1 sin(theta_1) = eta_2 sin(theta_2)`; past the critical angle the
//!   transmitted share is reflected too: total internal reflection).
//!
//! A transmissive surface is the boundary of a medium of index `ior` on its back side, so a ray
//! hitting a back side is inside that medium: there `L_d = L_s = 0` (back sides are black) and
//! only the specular terms remain; a back-side hit on an opaque surface is black.
//!
//! The tree stops at `max_depth` specular bounces or when a branch's weight (the product of
//! the largest channel of the coefficients along it) falls below `min_weight`; a stopped branch
//! contributes 0, a bias below `min_weight` times the radiance it would have seen.
//!
//! Spheres: a scene `sphere` surface is met by the renderer's rays as the analytic sphere (its
//! tessellation is hidden from camera and specular rays) and shaded from the solution of the
//! tessellation at the radial projection of the hit (the patch and barycentric weights there),
//! with the analytic normal. Render-only spheres (the `spheres` key, `--sphere`, the
//! sphereflake) have no diffuse part. The radiosity pass and the gather's emitter shadow rays
//! and hemisphere rays see the mesh alone (tessellated spheres included); the shadow feelers
//! toward point lights (highlights and the gather's point-light term) test the render-only
//! spheres too, so these cast hard shadows of point lights in gather and phong renders, but
//! not in the solution (patches and Gouraud modes, indirect light).

use std::f64::consts::PI;

use glam::DVec3;

use super::gouraud::{self, SurfacePoint};
use super::whitted::{reflect, refract};
use super::{gather, RenderMode, Renderer, Sample};
use crate::color::Rgb;
use crate::light::LightSource;
use crate::sampling::Pcg32;
use crate::scene::Optics;
use crate::trace::{offset_ray_origin, Hit, Ray, Sphere};

/// The highlight lobe.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Highlight {
    /// Blinn (1977): `(N.H)^n` with the half vector `H`.
    #[default]
    Blinn,
    /// Phong (1975): `(R.V)^n` with the mirrored light direction `R`.
    Phong,
}

impl Highlight {
    pub fn name(self) -> &'static str {
        match self {
            Highlight::Blinn => "blinn",
            Highlight::Phong => "phong",
        }
    }

    /// The lobe's value `f_s / k_s` (1/sr) for unit shading normal `n`, unit direction to the
    /// eye `v` and to the light `l`, exponent `shininess`: normalised so that the reflected
    /// fraction at normal incidence is about 1 for any exponent.
    pub fn lobe(self, n: DVec3, v: DVec3, l: DVec3, shininess: f64) -> f64 {
        match self {
            Highlight::Blinn => {
                let h = (v + l).normalize_or_zero();
                let c = n.dot(h).max(0.0);
                (shininess + 8.0) / (8.0 * PI) * c.powf(shininess)
            }
            Highlight::Phong => {
                let r = 2.0 * n.dot(l) * n - l;
                let c = r.dot(v).max(0.0);
                (shininess + 2.0) / (2.0 * PI) * c.powf(shininess)
            }
        }
    }
}

/// A name that is not a [`Highlight`].
#[derive(Debug, thiserror::Error)]
#[error("unknown highlight model `{name}` (expected blinn or phong)")]
pub struct UnknownHighlight {
    pub name: String,
}

impl std::str::FromStr for Highlight {
    type Err = UnknownHighlight;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        [Highlight::Blinn, Highlight::Phong]
            .into_iter()
            .find(|h| h.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownHighlight {
                name: s.to_string(),
            })
    }
}

/// A sphere the renderer's rays meet analytically.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracedSphere {
    pub sphere: Sphere,
    pub optics: Optics,
    /// The scene surface tessellating it in the radiosity pass (its diffuse part is read from
    /// there); None for a render-only, purely specular sphere.
    pub surface: Option<u32>,
}

/// The shadow feelers toward the point lights from one hit, each cast at most once; targets
/// that are not delta sources (the sky's directions) are cast every time and counted.
struct Feelers {
    seen: std::cell::RefCell<Vec<Option<Rgb>>>,
    uncached: std::cell::Cell<u64>,
}

impl Feelers {
    fn new(lights: usize) -> Feelers {
        Feelers {
            seen: std::cell::RefCell::new(vec![None; lights]),
            uncached: std::cell::Cell::new(0),
        }
    }

    /// Light `i`'s transmittance (1 seen, 0 hidden, `tau` products through clear glass), from
    /// `cast` the first time it is asked for (every time for an index beyond the delta
    /// sources: the sky's directions).
    fn get(&self, i: usize, cast: impl FnOnce() -> Rgb) -> Rgb {
        if i >= self.seen.borrow().len() {
            self.uncached.set(self.uncached.get() + 1);
            return cast();
        }
        if let Some(v) = self.seen.borrow()[i] {
            return v;
        }
        let v = cast();
        self.seen.borrow_mut()[i] = Some(v);
        v
    }

    /// The feelers cast.
    fn cast(&self) -> u64 {
        self.seen.borrow().iter().filter(|v| v.is_some()).count() as u64 + self.uncached.get()
    }
}

/// What a hit offers the shading: where it is, which way it faces, and its material.
struct Shading {
    point: DVec3,
    /// Outward geometric normal (patch or sphere normal), unit.
    geometric: DVec3,
    /// Outward shading normal (Phong mode: interpolated), unit.
    normal: DVec3,
    /// The ray arrived at the front (outer) side.
    front: bool,
    /// Where the radiosity solution is read (None: no diffuse part).
    diffuse: Option<SurfacePoint>,
    optics: Optics,
    /// The sphere hit, if any, for the self-intersection rule of its spawned rays.
    sphere: Option<usize>,
    /// Bounds the coordinates for ray-origin offsets.
    scale: f64,
}

impl Renderer<'_> {
    /// The radiance along `ray` at ray-tree `depth` with branch `weight`; `from` is the sphere
    /// the ray leaves and whether it travels inside it.
    pub(super) fn trace_tree(
        &self,
        ray: &Ray,
        rng: &mut Pcg32,
        from: Option<(usize, bool)>,
        depth: u32,
        weight: f64,
    ) -> Sample {
        let hit = self.camera_hit(ray);
        let t_mesh = hit.map_or(f64::INFINITY, |h| h.t);
        let nearest = self.sphere_index.closest(ray, t_mesh, |k, limit| {
            let s = &self.spheres[k].sphere;
            match from {
                // Leaving a convex sphere from outside: it cannot be hit again.
                Some((j, false)) if j == k => None,
                // Inside it: the far root is the exit (the near one is where the ray starts).
                Some((j, true)) if j == k => {
                    s.roots(ray).map(|r| r.1).filter(|&t| t > 0.0 && t < limit)
                }
                _ => s.intersect(ray, 0.0, limit),
            }
        });
        let shading = match (nearest, hit) {
            (Some((k, t)), _) => self.sphere_shading(ray, k, t),
            (None, Some(hit)) => self.mesh_shading(&hit),
            (None, None) => return Sample::default(),
        };
        self.shade(ray, &shading, rng, depth, weight)
    }

    /// The nearest mesh hit a camera or specular ray sees: tessellated spheres are hidden
    /// (their analytic sphere stands in for them).
    fn camera_hit(&self, ray: &Ray) -> Option<Hit> {
        if self.hidden_prims.is_empty() {
            self.trace.closest_hit(ray, 0.0, f64::INFINITY)
        } else {
            self.trace
                .closest_hit_filtered(ray, 0.0, f64::INFINITY, |p| !self.hidden_prims[p as usize])
        }
    }

    fn mesh_shading(&self, hit: &Hit) -> Shading {
        let sp = SurfacePoint::of_hit(self.solved, &self.trace, hit);
        let patch = &self.solved.mesh.patches[sp.patch as usize];
        let geometric = patch.normal;
        let normal = match self.options.mode {
            RenderMode::Phong => sp
                .interpolate_normal(&self.vertex_normals)
                .try_normalize()
                .filter(|n| n.dot(geometric) > 0.0)
                .unwrap_or(geometric),
            _ => geometric,
        };
        Shading {
            point: sp.point,
            geometric,
            normal,
            front: sp.front,
            diffuse: Some(sp),
            optics: self.surface_optics[patch.surface.0 as usize],
            sphere: None,
            scale: self.trace.mesh().bvh().error_scale(),
        }
    }

    fn sphere_shading(&self, ray: &Ray, k: usize, t: f64) -> Shading {
        let s = &self.spheres[k];
        let point = ray.at(t);
        let outward = s.sphere.normal(point).normalize();
        let front = ray.dir.dot(outward) < 0.0;
        let diffuse = s.surface.and_then(|surface| {
            // The radial projection of the hit onto the tessellation: the patch and weights
            // where the solution is read; the point and normal stay the sphere's.
            let range = &self.surface_prims[surface as usize];
            let radial = Ray::new(s.sphere.center, outward);
            let hit =
                self.trace
                    .mesh()
                    .bvh()
                    .closest_hit_filtered(&radial, 0.0, f64::INFINITY, |p| range.contains(&p))?;
            let mut sp = SurfacePoint::of_hit(self.solved, &self.trace, &hit);
            sp.point = point;
            sp.front = front;
            Some(sp)
        });
        Shading {
            point,
            geometric: outward,
            normal: outward,
            front,
            diffuse,
            optics: s.optics,
            sphere: Some(k),
            scale: s.sphere.center.abs().max_element() + s.sphere.radius,
        }
    }

    /// `L = L_d + L_s + k_r L(R) + k_t L(T)` at a hit (see the module doc).
    fn shade(&self, ray: &Ray, sh: &Shading, rng: &mut Pcg32, depth: u32, weight: f64) -> Sample {
        let mut out = Sample::default();
        if sh.front {
            // One shadow feeler per point light at this hit, shared by the gather's direct
            // term and the highlights.
            let deltas = crate::light::delta_sources(self.scene);
            let feelers = Feelers::new(deltas);
            if let Some(sp) = &sh.diffuse {
                out = self.diffuse(sp, sh, rng, &feelers);
            }
            if sh.optics.has_highlight() && deltas > 0 {
                out.radiance += self.highlights(ray, sh, &feelers);
            }
            out.shadow_rays += feelers.cast();
        }
        let transmissive = !sh.optics.specular_transmission().is_black();
        if !sh.optics.is_specular() || (!sh.front && !transmissive) || depth >= self.max_depth {
            return out;
        }
        // The normal facing the incoming side, and the index ratio across the boundary.
        let n = if sh.front {
            sh.geometric
        } else {
            -sh.geometric
        };
        let eta = if sh.front {
            1.0 / sh.optics.ior
        } else {
            sh.optics.ior
        };
        let reflected = reflect(ray.dir, n);
        let (kr, kt) = (sh.optics.mirror, sh.optics.specular_transmission());
        // (coefficients, direction, travels inside the sphere afterwards)
        let mut branches: Vec<(Rgb, DVec3, bool)> = Vec::with_capacity(2);
        match refract(ray.dir, n, eta) {
            Some(dir) => {
                branches.push((kr, reflected, !sh.front));
                branches.push((kt, dir, sh.front));
            }
            // Total internal reflection: the transmitted share is reflected as well.
            None => branches.push((kr + kt, reflected, !sh.front)),
        }
        for (coef, dir, inside) in branches {
            let w = coef.max_channel();
            if w <= 0.0 || weight * w < self.min_weight {
                continue;
            }
            let origin = offset_ray_origin(sh.point, sh.geometric, dir, sh.scale);
            let sub = self.trace_tree(
                &Ray::new(origin, dir),
                rng,
                sh.sphere.map(|k| (k, inside)),
                depth + 1,
                weight * w,
            );
            out.radiance += coef * sub.radiance;
            out.variance += coef * coef * sub.variance;
            out.shadow_rays += sub.shadow_rays;
            out.gather_rays += sub.gather_rays;
        }
        out
    }

    /// The diffuse part `L_d` by the render mode.
    fn diffuse(
        &self,
        sp: &SurfacePoint,
        sh: &Shading,
        rng: &mut Pcg32,
        feelers: &Feelers,
    ) -> Sample {
        match self.options.mode {
            RenderMode::Patches => Sample {
                radiance: gouraud::flat_radiance(self.solved, sp),
                ..Sample::default()
            },
            RenderMode::Gouraud => Sample {
                radiance: gouraud::gouraud_radiance(self.solved, sp),
                ..Sample::default()
            },
            RenderMode::Gather | RenderMode::Phong => {
                let normal = (sh.sphere.is_some() || self.options.mode == RenderMode::Phong)
                    .then_some(sh.normal);
                let mut out = gather::gather(
                    self.solved,
                    &self.trace,
                    &self.sources,
                    &|i, at| self.sees_light(sh, i, at, feelers),
                    &self.options,
                    sp,
                    normal,
                    rng,
                );
                // A face of a diffusing pane also shows what it passes on from its twin (the
                // solution's, piecewise constant: the gather sees only its own side).
                if let Some(t) = self.pane_transmitted.get(sp.patch as usize) {
                    out.radiance += *t * (1.0 / std::f64::consts::PI);
                }
                out
            }
        }
    }

    /// Whether the hit point of `sh` sees point source `i` (a point light or a luminaire's
    /// point, at `at`), cast once per hit ([`Feelers`]).
    fn sees_light(&self, sh: &Shading, i: usize, at: DVec3, feelers: &Feelers) -> Rgb {
        feelers.get(i, || self.sees(sh, at))
    }

    /// How much of `target` (a point light) the hit point of `sh` sees: a shadow feeler
    /// against the mesh (its own patch excluded; through clear glass with its `tau`) and the
    /// render-only spheres (its own sphere excluded; sphere surfaces shadow through their
    /// tessellation, as in the radiosity pass).
    fn sees(&self, sh: &Shading, target: DVec3) -> Rgb {
        let mesh_clear = match &sh.diffuse {
            Some(sp) => self
                .trace
                .transmittance(sh.point, sp.patch, target, sp.patch),
            None => {
                let dir = (target - sh.point).normalize_or_zero();
                self.trace.transmittance_from(
                    offset_ray_origin(sh.point, sh.geometric, dir, sh.scale),
                    target,
                )
            }
        };
        if mesh_clear.is_black() || self.render_only_spheres == 0 {
            return mesh_clear;
        }
        let d = target - sh.point;
        let dist = d.length();
        if dist == 0.0 {
            return mesh_clear;
        }
        let dir = d / dist;
        let ray = Ray::new(
            offset_ray_origin(sh.point, sh.geometric, dir, sh.scale),
            dir,
        );
        self.sphere_index
            .closest(&ray, dist, |k, limit| {
                let s = &self.spheres[k];
                if s.surface.is_some() || sh.sphere == Some(k) {
                    return None;
                }
                s.sphere.intersect(&ray, 0.0, limit)
            })
            .map_or(mesh_clear, |_| Rgb::ZERO)
    }

    /// `L_s` (W/(m^2 sr)): every point source's highlight (point lights, luminaires) behind
    /// its shadow feeler.
    fn highlights(&self, ray: &Ray, sh: &Shading, feelers: &Feelers) -> Rgb {
        let mut out = Rgb::ZERO;
        let v = -ray.dir;
        for a in self.sources.iter().flat_map(|s| s.arrivals(sh.point)) {
            let (i, d, r2) = (a.index, a.offset, a.distance_squared);
            if r2 == 0.0 {
                continue;
            }
            let l = d / r2.sqrt();
            let cos = sh.normal.dot(l);
            if cos <= 0.0 || sh.geometric.dot(l) <= 0.0 {
                continue;
            }
            let lobe = self
                .options
                .highlight
                .lobe(sh.normal, v, l, sh.optics.shininess);
            if lobe <= 0.0 {
                continue;
            }
            let seen = self.sees_light(sh, i, a.position, feelers);
            if seen.is_black() {
                continue;
            }
            out += sh.optics.specular * lobe * a.intensity * seen * cos / r2;
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lobes_are_energy_normalised_and_peak_at_the_mirror_direction() {
        // Integrate the lobe times cos(theta_v) over the hemisphere at normal incidence: the
        // normalisation makes it about 1 (exactly 1 for Phong's (n + 2) / (2 pi) at normal
        // incidence; Blinn's (n + 8) / (8 pi) is the usual approximation, within a few %).
        let n = DVec3::Z;
        let l = DVec3::Z;
        for shininess in [1.0, 10.0, 100.0] {
            for model in [Highlight::Blinn, Highlight::Phong] {
                let steps = 2000;
                let mut sum = 0.0;
                for i in 0..steps {
                    let theta = (f64::from(i) + 0.5) / f64::from(steps) * PI / 2.0;
                    let v = DVec3::new(theta.sin(), 0.0, theta.cos());
                    sum += model.lobe(n, v, l, shininess)
                        * theta.cos()
                        * theta.sin()
                        * 2.0
                        * PI
                        * (PI / 2.0 / f64::from(steps));
                }
                let tol = if model == Highlight::Phong { 1e-4 } else { 0.1 };
                assert!(
                    (sum - 1.0).abs() < tol,
                    "{model:?} n={shininess}: albedo {sum}"
                );
            }
        }
        // Off-normal light: both peak where the eye sits in the mirror direction.
        let l = DVec3::new(0.6, 0.0, 0.8);
        let mirror = DVec3::new(-0.6, 0.0, 0.8);
        for model in [Highlight::Blinn, Highlight::Phong] {
            let peak = model.lobe(n, mirror, l, 50.0);
            let off = model.lobe(n, DVec3::new(-0.3, 0.2, 0.93).normalize(), l, 50.0);
            assert!(peak > 2.0 * off, "{model:?}: {peak} vs {off}");
        }
    }
}
