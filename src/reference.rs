//! Reference radiosity by Monte Carlo path tracing: an independent check of the
//! finite-element pipeline. It shares only the light sources ([`crate::light::Emitters`], its
//! next-event samples) and the ray tracer ([`RayScene`]) with the pipeline: no form factors, no
//! solver.
//!
//! For patch i the patch-average radiosity is `B_i = E_i + rho_i H̄_i`, with `H̄_i` the
//! irradiance averaged over the patch area. The irradiance at a point is estimated by a
//! diffuse random walk (Kajiya 1986, "The rendering equation"): from `x_0` on the patch,
//! `x_{k+1}` is the front-side surface hit along a cosine-weighted direction from `x_k`,
//! with throughput `T_0 = 1`, `T_{k+1} = T_k rho(x_{k+1})` per channel. At each `x_k` the
//! direct irradiance from the emitters is estimated twice and the two are combined by multiple
//! importance sampling with the power heuristic (Veach & Guibas 1995): next-event estimation
//! (an emitter point sampled by area, the emitter chosen in proportion to its power, a shadow
//! ray) and the emission `E` of an emitter that the cosine-weighted direction hits. The
//! weights sum to 1 for every emitter point, so nothing is counted twice, and the combination
//! stays finite where an emitter touches the receiver (a closed box), where area sampling alone
//! has infinite variance. A sky (when among the sources) is met by the walk's own directions:
//! one that escapes the scene adds `T_k pi L(w)` and ends the walk. After [`RR_DEPTH`] bounces the walk continues with probability
//! `q = min(max_c T_c, RR_MAX_SURVIVAL)` and `T /= q` (Russian roulette, Arvo & Kirk 1990):
//! unbiased. Back sides are black: a walk that hits one stops.
//!
//! The first vertex of each sample is stratified: the point on the patch, the first bounce
//! direction and the first emitter sample each come from an `m × m` jittered grid of the unit
//! square (`m = ⌊√N⌋`, the last two with independently shuffled strata); the remaining
//! `N - m²` samples are unstratified.
//!
//! Error: the estimator is unbiased; [`ReferenceEstimate::std_error`] is `rho_i s / √N` with `s`
//! the per-sample standard deviation. Stratification makes the true error smaller than this,
//! so it is conservative (two seeds on a Cornell-like box: RMS of the difference over its
//! standard error 0.83 rather than 1). Ray offsets ([`crate::trace::offset_ray_origin`]) bias the result by
//! a light leak of order `1e-13` of the scene size, negligible.
//!
//! | parameter | meaning | effect on error and time |
//! |---|---|---|
//! | `samples_per_patch` (N) | walks started per patch | error ∝ 1/√N, time ∝ N |
//! | `seed` | seed of the per-patch streams `Pcg32::new(seed, patch)` | none: same bits for any thread count |
//! | [`RR_DEPTH`] | bounces before Russian roulette (3) | variance vs. time; no bias |
//! | [`RR_MAX_SURVIVAL`] | cap on the survival probability (0.95) | ends every walk; no bias |

use std::sync::atomic::{AtomicUsize, Ordering};

use glam::{DVec2, DVec3};
use meshing::{Mesh, MeshError, MeshOptions};
use rayon::prelude::*;

use crate::color::Rgb;
use crate::light::{Emitters, Light, LightSource};
use crate::sampling::{cosine_hemisphere, orthonormal_basis, PatchSampler, Pcg32};
use crate::scene::Scene;
use crate::trace::{offset_ray_origin, Ray, TraceMesh, OFFSET_ULPS};

/// Bounces taken before Russian roulette starts.
pub const RR_DEPTH: usize = 3;
/// Cap on the survival probability of Russian roulette, so every walk ends even when
/// reflectance is 1.
pub const RR_MAX_SURVIVAL: f64 = 0.95;

/// The reference value of one patch.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReferenceEstimate {
    /// Patch-average radiosity per channel, W/m².
    pub radiosity: Rgb,
    /// Standard error of `radiosity` per channel (from the per-sample variance).
    pub std_error: Rgb,
}

/// Why a reference could not be computed.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ReferenceError {
    /// A per-patch array does not have one entry per patch of the mesh.
    #[error("{what} has {got} entries, but the mesh has {patches} patches")]
    LengthMismatch {
        what: &'static str,
        got: usize,
        patches: usize,
    },
    /// A requested patch index is not a patch of the mesh.
    #[error("patch {patch} requested, but the mesh has {patches} patches")]
    PatchOutOfRange { patch: u32, patches: usize },
    /// Zero samples per patch were requested.
    #[error("samples_per_patch must be at least 1")]
    NoSamples,
    /// A reflectance is outside [0, 1] or an emission negative or not finite.
    #[error("patch {patch}: {what} {value:?} is not physical (reflectance in [0, 1], emission finite and >= 0)")]
    NonPhysical {
        patch: usize,
        what: &'static str,
        value: Rgb,
    },
    /// The scene has no surface of the requested name.
    #[error("scene '{scene}' has no surface named '{surface}' (it has: {available})")]
    UnknownSurface {
        scene: String,
        surface: String,
        available: String,
    },
    /// The scene could not be meshed.
    #[error("meshing scene '{scene}': {source}")]
    Mesh { scene: String, source: MeshError },
}

/// The surface a ray hits first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceHit {
    /// Distance along the unit direction.
    pub t: f64,
    /// The patch hit.
    pub patch: u32,
    /// Whether the front side was hit.
    pub front: bool,
}

/// The ray queries the path tracer needs, over the patches of one mesh. Implemented by the BVH
/// of [`crate::trace`] and by [`BruteForceRays`], a linear scan used to check it.
pub trait RayScene: Sync {
    /// The first surface hit by the ray `origin + t dir`, `0 < t < t_max` (`dir` unit).
    fn closest_hit(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<SurfaceHit>;
    /// Whether any surface is hit by the ray with `0 < t < t_max`.
    fn occluded(&self, origin: DVec3, dir: DVec3, t_max: f64) -> bool;
    /// A bound on the absolute value of every coordinate (for ray offsets).
    fn error_scale(&self) -> f64;
    /// The transmittance of the ray for `0 < t < t_max`: 1 clear, 0 blocked, the product of
    /// `tau` over clear panes crossed ([`TraceMesh::ray_passage`]); by default 1 or 0 by
    /// [`RayScene::occluded`] (a scene without glazing).
    fn transmittance(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Rgb {
        if self.occluded(origin, dir, t_max) {
            Rgb::ZERO
        } else {
            Rgb::splat(1.0)
        }
    }
    /// `tau(theta)` of `patch` for a ray along `dir` when it is clear glass, else None.
    fn pane_tau(&self, _patch: u32, _dir: DVec3) -> Option<Rgb> {
        None
    }
    /// The transmittance `kt` that `patch` passes on diffusely to its twin face (a face of a
    /// diffusing pane), zero otherwise (by default: no diffusing glazing).
    fn diffuse_kt(&self, _patch: u32) -> Rgb {
        Rgb::ZERO
    }
}

impl RayScene for TraceMesh {
    fn closest_hit(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<SurfaceHit> {
        TraceMesh::closest_hit(self, &Ray::new(origin, dir), 0.0, t_max).map(|h| SurfaceHit {
            t: h.t,
            patch: self.patch_of(h.prim),
            front: h.front,
        })
    }

    fn occluded(&self, origin: DVec3, dir: DVec3, t_max: f64) -> bool {
        self.any_hit(&Ray::new(origin, dir), 0.0, t_max)
    }

    fn error_scale(&self) -> f64 {
        self.bvh().error_scale()
    }

    fn transmittance(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Rgb {
        if !self.has_clear_glass() {
            return if self.occluded(origin, dir, t_max) {
                Rgb::ZERO
            } else {
                Rgb::splat(1.0)
            };
        }
        self.ray_passage(&Ray::new(origin, dir), 0.0, t_max, &[])
            .transmittance
    }

    fn pane_tau(&self, patch: u32, dir: DVec3) -> Option<Rgb> {
        TraceMesh::pane_tau(self, patch, dir)
    }

    fn diffuse_kt(&self, patch: u32) -> Rgb {
        self.pane(patch).diffuse_kt()
    }
}

/// Ray queries by testing every triangle of every patch (Möller & Trumbore 1997): O(patches)
/// per ray, for small test scenes and for checking the BVH. Error: a relative rounding error of
/// a few ε in `t`; rays grazing an edge may pass between two triangles.
pub struct BruteForceRays<'a> {
    mesh: &'a Mesh,
    scale: f64,
}

impl<'a> BruteForceRays<'a> {
    /// Ray queries over the patches of `mesh`.
    pub fn new(mesh: &'a Mesh) -> Self {
        let scale = mesh
            .vertices
            .iter()
            .map(|v| v.abs().max_element())
            .fold(0.0, f64::max);
        BruteForceRays { mesh, scale }
    }

    fn first(&self, origin: DVec3, dir: DVec3, t_max: f64, any: bool) -> Option<SurfaceHit> {
        let mut best: Option<SurfaceHit> = None;
        let mut t_far = t_max;
        for (pi, p) in self.mesh.patches.iter().enumerate() {
            for [a, b, c] in p.triangles() {
                let v = &self.mesh.vertices;
                let (v0, v1, v2) = (v[a as usize], v[b as usize], v[c as usize]);
                if let Some(t) = moller_trumbore(origin, dir, v0, v1, v2, t_far) {
                    let front = dir.dot((v1 - v0).cross(v2 - v0)) < 0.0;
                    best = Some(SurfaceHit {
                        t,
                        patch: pi as u32,
                        front,
                    });
                    if any {
                        return best;
                    }
                    t_far = t;
                }
            }
        }
        best
    }
}

impl RayScene for BruteForceRays<'_> {
    fn closest_hit(&self, origin: DVec3, dir: DVec3, t_max: f64) -> Option<SurfaceHit> {
        self.first(origin, dir, t_max, false)
    }

    fn occluded(&self, origin: DVec3, dir: DVec3, t_max: f64) -> bool {
        self.first(origin, dir, t_max, true).is_some()
    }

    fn error_scale(&self) -> f64 {
        self.scale
    }
}

/// Ray parameter of the hit of `origin + t dir` with triangle `(v0, v1, v2)`, `0 < t < t_max`.
fn moller_trumbore(
    origin: DVec3,
    dir: DVec3,
    v0: DVec3,
    v1: DVec3,
    v2: DVec3,
    t_max: f64,
) -> Option<f64> {
    let e1 = v1 - v0;
    let e2 = v2 - v0;
    let p = dir.cross(e2);
    let det = e1.dot(p);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - v0;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(e1);
    let v = dir.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = e2.dot(q) * inv;
    (t > 0.0 && t < t_max).then_some(t)
}

/// Reference patch-average radiosity of each patch in `patches`, in that order, by path
/// tracing with `samples_per_patch` walks per patch (see the module docs).
///
/// `reflectance` and `emission` hold one entry per patch of `mesh`; `rays` answers ray queries
/// over the same mesh. `progress(done)` is called now and then with the number of patches
/// finished (from any thread). The result is the same bits for any thread count.
///
/// # Errors
/// [`ReferenceError`] for arrays of the wrong length, a patch index out of range, zero samples,
/// or a non-physical material.
#[allow(clippy::too_many_arguments)]
pub fn patch_radiosity_reference<R: RayScene + ?Sized>(
    mesh: &Mesh,
    reflectance: &[Rgb],
    emission: &[Rgb],
    rays: &R,
    patches: &[u32],
    samples_per_patch: usize,
    seed: u64,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<ReferenceEstimate>, ReferenceError> {
    let n = mesh.patches.len();
    for (what, got) in [
        ("reflectance", reflectance.len()),
        ("emission", emission.len()),
    ] {
        if got != n {
            return Err(ReferenceError::LengthMismatch {
                what,
                got,
                patches: n,
            });
        }
    }
    if let Some(&patch) = patches.iter().find(|&&p| p as usize >= n) {
        return Err(ReferenceError::PatchOutOfRange { patch, patches: n });
    }
    if samples_per_patch == 0 {
        return Err(ReferenceError::NoSamples);
    }
    for i in 0..n {
        let (r, e) = (reflectance[i], emission[i]);
        if r.iter().any(|x| !(0.0..=1.0).contains(x)) {
            return Err(ReferenceError::NonPhysical {
                patch: i,
                what: "reflectance",
                value: r,
            });
        }
        if e.iter().any(|x| !x.is_finite() || *x < 0.0) {
            return Err(ReferenceError::NonPhysical {
                patch: i,
                what: "emission",
                value: e,
            });
        }
    }

    let tracer = Tracer::new(mesh, reflectance, emission, &[], rays);
    let done = AtomicUsize::new(0);
    let out = patches
        .par_iter()
        .map(|&p| {
            let est = tracer.patch(p, emission[p as usize], samples_per_patch, seed);
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if d % 16 == 0 || d == patches.len() {
                progress(d);
            }
            est
        })
        .collect();
    Ok(out)
}

/// Reference irradiance at points off the mesh (calculation points): `walks` random walks
/// from each point `(position, unit normal)` (front side), the first direction and emitter
/// sample stratified as for patches. Returns `(irradiance, std_error)` per point, W/m² per
/// channel; the same bits for any thread count. Emitting surfaces only: for point lights and
/// luminaires see [`point_irradiance_reference_lit`].
///
/// # Errors
/// As [`patch_radiosity_reference`] for the arrays and materials; [`ReferenceError::NoSamples`]
/// for zero walks.
#[allow(clippy::too_many_arguments)]
pub fn point_irradiance_reference<R: RayScene + ?Sized>(
    mesh: &Mesh,
    reflectance: &[Rgb],
    emission: &[Rgb],
    rays: &R,
    points: &[(DVec3, DVec3)],
    walks: usize,
    seed: u64,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<(Rgb, Rgb)>, ReferenceError> {
    point_irradiance_reference_lit(
        mesh,
        reflectance,
        emission,
        &[],
        rays,
        points,
        walks,
        seed,
        progress,
    )
}

/// [`point_irradiance_reference`] with point sources too: the point lights and luminaires of
/// `deltas` (the non-emitter [`Light`]s of [`crate::light::sources`]) add their direct light
/// at every vertex of every walk, exactly (one shadow ray per point source), so the reference
/// covers scenes lit by them. A sky among them is met where a walk's cosine-weighted direction
/// escapes the scene (`pi L(w)` there): no sky sampling shared with the pipeline's estimator.
///
/// # Errors
/// As [`point_irradiance_reference`].
#[allow(clippy::too_many_arguments)]
pub fn point_irradiance_reference_lit<R: RayScene + ?Sized>(
    mesh: &Mesh,
    reflectance: &[Rgb],
    emission: &[Rgb],
    deltas: &[Light<'_>],
    rays: &R,
    points: &[(DVec3, DVec3)],
    walks: usize,
    seed: u64,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<Vec<(Rgb, Rgb)>, ReferenceError> {
    // The checks of the patch reference, on an empty patch list.
    patch_radiosity_reference(mesh, reflectance, emission, rays, &[], walks, seed, &|_| {})?;
    let deltas: Vec<Light<'_>> = deltas
        .iter()
        .filter(|l| !matches!(l, Light::Emitters(_)))
        .cloned()
        .collect();
    let tracer = Tracer::new(mesh, reflectance, emission, &deltas, rays);
    let done = AtomicUsize::new(0);
    Ok(points
        .par_iter()
        .enumerate()
        .map(|(k, &(x, n))| {
            let mut rng = Pcg32::new(seed ^ 0x7069_6e74, k as u64);
            let m = ((walks as f64).sqrt() as usize).max(1);
            let strata = m * m;
            let dir_strata = shuffled(strata, &mut rng);
            let light_strata = shuffled(strata, &mut rng);
            let mut acc = Welford::default();
            for w in 0..walks {
                let stratified = w < strata;
                let u_dir = jittered(stratified.then(|| dir_strata[w] as usize), m, &mut rng);
                let u_light = jittered(stratified.then(|| light_strata[w] as usize), m, &mut rng);
                acc.push(tracer.irradiance(x, n, u_dir, u_light, &mut rng));
            }
            let (mean, var) = acc.finish();
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            if d % 8 == 0 || d == points.len() {
                progress(d);
            }
            (mean, var.map(|v| (v / walks as f64).sqrt()))
        })
        .collect())
}

/// One patch of a [`ReferenceFile`], keyed by its centroid so that a check can match patches
/// whatever their order.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferencePatch {
    /// Area centroid of the patch, scene units.
    pub centroid: [f64; 3],
    /// Patch-average radiosity per channel, W/m².
    pub radiosity: Rgb,
    /// Standard error of `radiosity` per channel.
    pub std_error: Rgb,
}

/// A stored reference solution for the patches of one surface of a meshed scene
/// (`data/reference/*.json`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ReferenceFile {
    /// Scene name.
    pub scene: String,
    /// The surface whose patches are listed.
    pub surface: String,
    /// `max_edge` of the mesh, scene units.
    pub max_edge: f64,
    /// Crease angle of the mesh, degrees.
    pub crease_angle_deg: f64,
    /// Walks per patch.
    pub samples_per_patch: usize,
    /// Seed of the per-patch streams.
    pub seed: u64,
    /// The surface's patches in mesh order.
    pub patches: Vec<ReferencePatch>,
    /// How to regenerate the file.
    pub command: String,
}

/// Meshes `scene` as the pipeline does (`meshing::mesh_surfaces` with `max_edge`,
/// `crease_angle_deg` and the default patch budget) and computes the reference radiosity of
/// every patch of the surface named `surface` (see [`patch_radiosity_reference`]), tracing
/// rays with the BVH of [`crate::trace`]. `command` is stored as given.
///
/// # Errors
/// [`ReferenceError::UnknownSurface`], [`ReferenceError::Mesh`], or any error of
/// [`patch_radiosity_reference`].
#[allow(clippy::too_many_arguments)]
pub fn surface_reference(
    scene: &Scene,
    surface: &str,
    max_edge: f64,
    crease_angle_deg: f64,
    samples_per_patch: usize,
    seed: u64,
    command: &str,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<ReferenceFile, ReferenceError> {
    let s = scene
        .surfaces
        .iter()
        .position(|s| s.name == surface)
        .ok_or_else(|| ReferenceError::UnknownSurface {
            scene: scene.name.clone(),
            surface: surface.to_string(),
            available: scene
                .surfaces
                .iter()
                .map(|s| s.name.as_str())
                .collect::<Vec<_>>()
                .join(", "),
        })?;
    let options = MeshOptions {
        max_edge,
        crease_angle_deg,
        ..MeshOptions::default()
    };
    let mesh = crate::pipeline::mesh_surfaces_of(scene, &options).map_err(|source| {
        ReferenceError::Mesh {
            scene: scene.name.clone(),
            source,
        }
    })?;
    let (reflectance, emission) = crate::pipeline::patch_materials(scene, &mesh);
    // A mesh without this surface's range has no patches of it (meshing lists every surface).
    let patches: Vec<u32> = mesh
        .surface_patches
        .get(s)
        .cloned()
        .unwrap_or_default()
        .collect();
    let trace = TraceMesh::with_panes(&mesh, crate::glazing::patch_panes(scene, &mesh));
    let estimates = patch_radiosity_reference(
        &mesh,
        &reflectance,
        &emission,
        &trace,
        &patches,
        samples_per_patch,
        seed,
        progress,
    )?;
    Ok(ReferenceFile {
        scene: scene.name.clone(),
        surface: surface.to_string(),
        max_edge,
        crease_angle_deg,
        samples_per_patch,
        seed,
        patches: patches
            .iter()
            .zip(estimates)
            .map(|(&p, e)| ReferencePatch {
                centroid: mesh.patches[p as usize].centroid.to_array(),
                radiosity: e.radiosity,
                std_error: e.std_error,
            })
            .collect(),
        command: command.to_string(),
    })
}

struct Tracer<'a, R: ?Sized> {
    mesh: &'a Mesh,
    reflectance: &'a [Rgb],
    emission: &'a [Rgb],
    emitters: Emitters,
    /// Point sources (point lights, luminaires): their light arrives at every vertex of a
    /// walk by [`LightSource::arrivals`] behind one shadow ray each.
    deltas: &'a [Light<'a>],
    /// The sky among the sources: a walk whose direction escapes the scene gathers
    /// `pi L(w)` there (the cosine-weighted estimate of `∫ L cos dw`).
    sky: Option<crate::scene::Sky>,
    rays: &'a R,
    scale: f64,
}

impl<'a, R: RayScene + ?Sized> Tracer<'a, R> {
    fn new(
        mesh: &'a Mesh,
        reflectance: &'a [Rgb],
        emission: &'a [Rgb],
        deltas: &'a [Light<'a>],
        rays: &'a R,
    ) -> Self {
        Tracer {
            mesh,
            reflectance,
            emission,
            emitters: Emitters::new(mesh, emission),
            deltas,
            sky: deltas.iter().find_map(|l| match l {
                Light::Sky(s) => Some(s.sky.clone()),
                _ => None,
            }),
            rays,
            scale: rays.error_scale(),
        }
    }

    /// The direct irradiance of the point sources at `x` (unit normal `n`, front side):
    /// `sum_s I_s(w) cos(theta) / r^2 V_s`, exact per source.
    fn point_sources(&self, x: DVec3, n: DVec3) -> Rgb {
        let mut h = Rgb::ZERO;
        for a in self.deltas.iter().flat_map(|s| s.arrivals(x)) {
            let r2 = a.distance_squared;
            if r2 <= 0.0 || a.intensity.is_black() {
                continue;
            }
            let r = r2.sqrt();
            let w = a.offset / r;
            let cos = n.dot(w);
            if cos <= 0.0 {
                continue;
            }
            let origin = offset_ray_origin(x, n, w, self.scale);
            let t_max = (a.position - origin).dot(w);
            let seen = if t_max > 0.0 {
                self.rays.transmittance(origin, w, t_max)
            } else {
                Rgb::splat(1.0)
            };
            if seen.is_black() {
                continue;
            }
            h += a.intensity * seen * (cos / r2);
        }
        h
    }

    fn patch(&self, p: u32, emission: Rgb, samples: usize, seed: u64) -> ReferenceEstimate {
        let rho = self.reflectance[p as usize];
        let kt = self.rays.diffuse_kt(p);
        if (rho == Rgb::ZERO && kt.is_black())
            || (self.emitters.is_empty() && self.deltas.is_empty())
        {
            return ReferenceEstimate {
                radiosity: emission,
                std_error: Rgb::ZERO,
            };
        }
        let patch = &self.mesh.patches[p as usize];
        let sampler = PatchSampler::new(&self.mesh.patch_polygon(p as usize));
        let mut rng = Pcg32::new(seed, p as u64);
        let m = (samples as f64).sqrt() as usize;
        let m = if (m + 1) * (m + 1) <= samples {
            m + 1
        } else {
            m
        };
        let strata = m * m;
        let dir_strata = shuffled(strata, &mut rng);
        let light_strata = shuffled(strata, &mut rng);
        let mut acc = Welford::default();
        for k in 0..samples {
            let stratified = k < strata;
            let u_pos = jittered(stratified.then_some(k), m, &mut rng);
            let u_dir = jittered(stratified.then(|| dir_strata[k] as usize), m, &mut rng);
            let u_light = jittered(stratified.then(|| light_strata[k] as usize), m, &mut rng);
            let x = sampler.point(u_pos);
            let mut b = rho * self.irradiance(x, patch.normal, u_dir, u_light, &mut rng);
            if !kt.is_black() {
                // A diffusing pane's face also passes on kt of its twin's irradiance.
                let (u_dir, u_light) = (
                    DVec2::new(rng.next_f64(), rng.next_f64()),
                    DVec2::new(rng.next_f64(), rng.next_f64()),
                );
                b += kt * self.irradiance(x, -patch.normal, u_dir, u_light, &mut rng);
            }
            acc.push(b);
        }
        let (mean, var) = acc.finish();
        let mut est = ReferenceEstimate::default();
        for c in 0..3 {
            est.radiosity[c] = emission[c] + mean[c];
            est.std_error[c] = (var[c] / samples as f64).sqrt();
        }
        est
    }

    /// One sample of the irradiance at `x` (unit normal `n`, front side) by a random walk.
    fn irradiance(
        &self,
        mut x: DVec3,
        mut n: DVec3,
        mut u_dir: DVec2,
        mut u_light: DVec2,
        rng: &mut Pcg32,
    ) -> Rgb {
        let mut h = Rgb::ZERO;
        let mut t = Rgb::splat(1.0);
        let mut depth = 0;
        loop {
            let mut d = self.direct(x, n, u_light);
            if !self.deltas.is_empty() {
                d += self.point_sources(x, n);
            }
            for c in 0..3 {
                h[c] += t[c] * d[c];
            }
            if depth >= RR_DEPTH {
                let q = t.iter().copied().fold(0.0, f64::max).min(RR_MAX_SURVIVAL);
                if rng.next_f64() >= q {
                    break;
                }
                for tc in &mut t {
                    *tc /= q;
                }
            }
            let (tb, bb) = orthonormal_basis(n);
            let l = cosine_hemisphere(u_dir);
            let dir = (tb * l.x + bb * l.y + n * l.z).normalize();
            let origin = offset_ray_origin(x, n, dir, self.scale);
            let Some((hit, y, crossed)) = self.through_panes(origin, dir, &mut t, rng) else {
                // Escaped (through any panes on the way): the sky, weighted by what they let
                // through.
                if let Some(sky) = &self.sky {
                    h += t * sky.luminance(dir) * std::f64::consts::PI;
                }
                break;
            };
            if !hit.front {
                break;
            }
            let y_patch = &self.mesh.patches[hit.patch as usize];
            let p_pick = self.emitters.pick_probability(hit.patch);
            let cos_y = -y_patch.normal.dot(dir);
            if p_pick > 0.0 && cos_y > 0.0 {
                // Emission found by the cosine-weighted direction: estimate pi L = E, weighted
                // against the emitter sample that could have found the same point (at the
                // whole distance from x, panes crossed on the way included).
                let p_dir = dir.dot(n).max(0.0) / std::f64::consts::PI;
                let r2 = if crossed {
                    (y - x).length_squared()
                } else {
                    hit.t * hit.t
                };
                let p_light = p_pick / y_patch.area * r2 / cos_y;
                let w = power_heuristic(p_dir, p_light);
                let e = self.emission[hit.patch as usize];
                for c in 0..3 {
                    h[c] += t[c] * w * e[c];
                }
            }
            // A diffuse bounce: reflected into the face's hemisphere (rho), or, on a face of a
            // diffusing pane, passed on into the other one (kt), chosen with probability
            // `max rho / (max rho + max kt)`; the weight divides by it.
            let rho = self.reflectance[hit.patch as usize];
            let kt = self.rays.diffuse_kt(hit.patch);
            let mut normal = y_patch.normal;
            if kt.is_black() {
                t = t * rho;
            } else {
                let max = |c: Rgb| c.iter().copied().fold(0.0, f64::max);
                let p_r = max(rho) / (max(rho) + max(kt));
                if rng.next_f64() < p_r {
                    t = t * rho * (1.0 / p_r);
                } else {
                    t = t * kt * (1.0 / (1.0 - p_r));
                    normal = -normal;
                }
            }
            if t == Rgb::ZERO {
                break;
            }
            x = y;
            n = normal;
            depth += 1;
            u_dir = DVec2::new(rng.next_f64(), rng.next_f64());
            u_light = DVec2::new(rng.next_f64(), rng.next_f64());
        }
        h
    }

    /// The surface the walk's ray from `origin` along `dir` ends on, the point, and whether a
    /// pane was crossed on the way: at each
    /// clear pane met the ray is passed on (weight `tau / P_t`, probability `P_t = max tau /
    /// (max tau + max rho)`, rho 0 on the pane's black back) or ends there to be reflected
    /// (weight `1 / (1 - P_t)`, the caller multiplying by rho), the choice by `rng`; a diffuse
    /// transmission event is thus a straight continuation, independent of any form factor.
    fn through_panes(
        &self,
        mut origin: DVec3,
        dir: DVec3,
        t: &mut Rgb,
        rng: &mut Pcg32,
    ) -> Option<(SurfaceHit, DVec3, bool)> {
        let mut crossed = false;
        loop {
            let hit = self.rays.closest_hit(origin, dir, f64::INFINITY)?;
            let y = origin + hit.t * dir;
            let Some(tau) = self.rays.pane_tau(hit.patch, dir) else {
                return Some((hit, y, crossed));
            };
            let normal = self.mesh.patches[hit.patch as usize].normal;
            let rho = if hit.front {
                self.reflectance[hit.patch as usize]
            } else {
                Rgb::ZERO
            };
            let (pt, pr) = (
                tau.iter().copied().fold(0.0, f64::max),
                rho.iter().copied().fold(0.0, f64::max),
            );
            if pt <= 0.0 {
                return Some((hit, y, crossed));
            }
            let p_t = pt / (pt + pr);
            if rng.next_f64() >= p_t {
                *t *= 1.0 / (1.0 - p_t);
                return Some((hit, y, crossed));
            }
            *t = *t * tau * (1.0 / p_t);
            crossed = true;
            let side = if hit.front { -normal } else { normal };
            origin = offset_ray_origin(y, side, dir, self.scale);
        }
    }

    /// One sample of the direct irradiance at `x` (unit normal `n`) from an emitter point y:
    /// `E_j cos θ_x cos θ_y / (π r²) · V / pdf(y)`, `pdf(y) = P(j) / A_j`, times the MIS weight
    /// against the cosine-weighted direction.
    fn direct(&self, x: DVec3, n: DVec3, u: DVec2) -> Rgb {
        let Some(sample) = self.emitters.sample(u) else {
            return Rgb::ZERO;
        };
        let (y, e) = (sample.target.point, sample.radiant);
        let light_normal = sample.normal.unwrap_or(DVec3::ZERO);
        let d = y - x;
        let r2 = d.length_squared();
        if r2 <= 0.0 {
            return Rgb::ZERO;
        }
        let r = r2.sqrt();
        let w = d / r;
        let cos_x = n.dot(w);
        let cos_y = -light_normal.dot(w);
        if cos_x <= 0.0 || cos_y <= 0.0 {
            return Rgb::ZERO;
        }
        let origin = offset_ray_origin(x, n, w, self.scale);
        // Stop short of the emitter by more than the offset at both ends.
        let gap = 4.0 * OFFSET_ULPS * f64::EPSILON * self.scale.max(y.abs().max_element());
        let t_max = (y - origin).dot(w) - gap;
        let seen = if t_max > 0.0 {
            self.rays.transmittance(origin, w, t_max)
        } else {
            Rgb::splat(1.0)
        };
        if seen.is_black() {
            return Rgb::ZERO;
        }
        // `pdf = P(j) / A_j`: the area density, turned into a solid-angle density.
        let p_light = sample.pdf * r2 / cos_y;
        let p_dir = cos_x / std::f64::consts::PI;
        let g = power_heuristic(p_light, p_dir) * cos_x / (std::f64::consts::PI * p_light);
        Rgb::new(e[0] * g, e[1] * g, e[2] * g) * seen
    }
}

/// The power heuristic with exponent 2 (Veach 1997): the weight of the strategy with density
/// `a` against one with density `b`.
fn power_heuristic(a: f64, b: f64) -> f64 {
    let (a2, b2) = (a * a, b * b);
    if a2 + b2 > 0.0 {
        a2 / (a2 + b2)
    } else {
        0.0
    }
}

/// A uniform point of stratum `s` of the `m × m` grid on [0,1)², or of the whole square.
fn jittered(s: Option<usize>, m: usize, rng: &mut Pcg32) -> DVec2 {
    let j = DVec2::new(rng.next_f64(), rng.next_f64());
    match s {
        Some(s) => (DVec2::new((s % m) as f64, (s / m) as f64) + j) / m as f64,
        None => j,
    }
}

/// A random permutation of `0..n` (Fisher–Yates).
fn shuffled(n: usize, rng: &mut Pcg32) -> Vec<u32> {
    let mut p: Vec<u32> = (0..n as u32).collect();
    for i in (1..n).rev() {
        let j = rng.below(i as u32 + 1) as usize;
        p.swap(i, j);
    }
    p
}

/// Running mean and variance per channel (Welford 1962).
#[derive(Default)]
struct Welford {
    n: f64,
    mean: Rgb,
    m2: Rgb,
}

impl Welford {
    fn push(&mut self, x: Rgb) {
        self.n += 1.0;
        for ((xc, mean), m2) in x.iter().zip(&mut self.mean).zip(&mut self.m2) {
            let d = xc - *mean;
            *mean += d / self.n;
            *m2 += d * (xc - *mean);
        }
    }

    /// Mean and unbiased sample variance (0 for fewer than two samples).
    fn finish(&self) -> (Rgb, Rgb) {
        let var = if self.n > 1.0 {
            self.m2.map(|m2| m2 / (self.n - 1.0))
        } else {
            Rgb::ZERO
        };
        (self.mean, var)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use meshing::{Patch, SurfaceId};

    /// Appends the rectangle `origin + s eu + t ev`, `s, t` in [0,1], as an `nu × nv` grid of
    /// quads facing `eu × ev`, as surface `surface`.
    fn add_rect(
        mesh: &mut (Vec<DVec3>, Vec<Patch>, Vec<std::ops::Range<u32>>),
        origin: DVec3,
        eu: DVec3,
        ev: DVec3,
        (nu, nv): (u32, u32),
    ) {
        let (verts, patches, ranges) = mesh;
        let base = verts.len() as u32;
        for j in 0..=nv {
            for i in 0..=nu {
                verts.push(origin + eu * (i as f64 / nu as f64) + ev * (j as f64 / nv as f64));
            }
        }
        let first = patches.len() as u32;
        let id = |i: u32, j: u32| base + j * (nu + 1) + i;
        for j in 0..nv {
            for i in 0..nu {
                let corners = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
                let centroid = corners.iter().map(|&c| verts[c as usize]).sum::<DVec3>() / 4.0;
                patches.push(Patch {
                    corners,
                    corner_count: 4,
                    surface: SurfaceId(ranges.len() as u32),
                    area: eu.length() * ev.length() / (nu * nv) as f64,
                    centroid,
                    normal: eu.cross(ev).normalize(),
                });
            }
        }
        ranges.push(first..patches.len() as u32);
    }

    fn build(parts: &[(DVec3, DVec3, DVec3, (u32, u32))]) -> Mesh {
        let mut m = (Vec::new(), Vec::new(), Vec::new());
        for &(o, u, v, n) in parts {
            add_rect(&mut m, o, u, v, n);
        }
        Mesh::new(m.0, m.1, m.2)
    }

    /// The unit cube, every face facing inwards, `k × k` patches per face.
    fn inward_cube(k: u32) -> Mesh {
        let (o, x, y, z) = (DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::Z);
        build(&[
            (o, x, y, (k, k)),
            (z, y, x, (k, k)),
            (o, y, z, (k, k)),
            (x, z, y, (k, k)),
            (o, z, x, (k, k)),
            (y, x, z, (k, k)),
        ])
    }

    /// Howell's catalog C-11: directly opposed parallel rectangles `a × b` at distance `c`.
    fn parallel_rectangles(a: f64, b: f64, c: f64) -> f64 {
        let (x, y) = (a / c, b / c);
        let (x1, y1) = ((1.0 + x * x).sqrt(), (1.0 + y * y).sqrt());
        2.0 / (std::f64::consts::PI * x * y)
            * (((1.0 + x * x) * (1.0 + y * y) / (1.0 + x * x + y * y))
                .sqrt()
                .ln()
                + x * y1 * (x / y1).atan()
                + y * x1 * (y / x1).atan()
                - x * x.atan()
                - y * y.atan())
    }

    fn reference(
        mesh: &Mesh,
        rho: &[Rgb],
        e: &[Rgb],
        patches: &[u32],
        n: usize,
    ) -> Vec<ReferenceEstimate> {
        let rays = BruteForceRays::new(mesh);
        patch_radiosity_reference(mesh, rho, e, &rays, patches, n, 7, &|_| {})
            .expect("valid inputs")
    }

    fn assert_within_3_sigma(est: &ReferenceEstimate, expected: Rgb, what: &str) {
        for (c, x) in expected.iter().enumerate() {
            let (b, s) = (est.radiosity[c], est.std_error[c]);
            assert!(
                (b - x).abs() <= 3.0 * s + 1e-12 * x.abs(),
                "{what}, channel {c}: B = {b} ± {s}, expected {x}"
            );
        }
    }

    #[test]
    fn howell_c11_unit_squares() {
        let f = parallel_rectangles(1.0, 1.0, 1.0);
        assert!((f - 0.199825).abs() < 1e-6, "F = {f}");
    }

    #[test]
    fn closed_cube_gives_e_over_one_minus_rho() {
        let mesh = inward_cube(3);
        let n = mesh.patches.len();
        let rho = vec![Rgb::new(0.5, 0.9, 0.0); n];
        let e = vec![Rgb::new(1.0, 1.0, 1.0); n];
        let expected = Rgb::new(2.0, 10.0, 1.0);
        // A corner patch, the centre of a face, an edge patch of another face.
        let patches = [0, 4, 25];
        for (p, est) in patches
            .iter()
            .zip(reference(&mesh, &rho, &e, &patches, 4096))
        {
            assert_within_3_sigma(&est, expected, &format!("cube patch {p}"));
            for (c, x) in expected.iter().enumerate().take(2) {
                assert!(
                    est.std_error[c] > 0.0 && est.std_error[c] < 0.015 * x,
                    "patch {p} channel {c}: std error {} not a useful bound",
                    est.std_error[c]
                );
            }
            assert_eq!(est.std_error[2], 0.0, "black channel is exact");
        }
    }

    /// A black emitter above a diffuse receiver, parallel unit squares at unit distance: each
    /// quarter of the receiver sees the emitter with the whole square's factor (by symmetry),
    /// so `B = rho E F` with F from Howell C-11.
    #[test]
    fn single_bounce_between_parallel_squares() {
        let mesh = build(&[
            (DVec3::ZERO, DVec3::X, DVec3::Y, (2, 2)),
            (DVec3::Z, DVec3::Y, DVec3::X, (1, 1)),
        ]);
        let e_light = Rgb::new(1.0, 3.0, 0.5);
        let rho_recv = Rgb::new(0.5, 0.25, 1.0);
        let mut rho = vec![rho_recv; 5];
        rho[4] = Rgb::splat(0.0);
        let mut e = vec![Rgb::splat(0.0); 5];
        e[4] = e_light;
        let f = parallel_rectangles(1.0, 1.0, 1.0);
        let expected: Rgb = Rgb::from_fn(|c| rho_recv[c] * e_light[c] * f);
        let est = reference(&mesh, &rho, &e, &[0, 1, 2, 3, 4], 4096);
        for (p, est) in est.iter().take(4).enumerate() {
            assert_within_3_sigma(est, expected, &format!("receiver patch {p}, F = {f}"));
            assert!(
                est.std_error[0] < 0.01 * expected[0],
                "patch {p}: std error {:?} for B {:?}",
                est.std_error,
                est.radiosity
            );
        }
        assert_eq!(est[4].radiosity, e_light, "a black emitter's B is its E");
    }

    /// A black plate between the squares blocks every path.
    #[test]
    fn occluder_blocks_light() {
        let mesh = build(&[
            (DVec3::ZERO, DVec3::X, DVec3::Y, (1, 1)),
            (DVec3::Z, DVec3::Y, DVec3::X, (1, 1)),
            (
                DVec3::new(-5.0, -5.0, 0.5),
                DVec3::X * 11.0,
                DVec3::Y * 11.0,
                (1, 1),
            ),
        ]);
        let rho = [Rgb::splat(0.5), Rgb::splat(0.0), Rgb::splat(0.0)];
        let e = [Rgb::splat(0.0), Rgb::splat(1.0), Rgb::splat(0.0)];
        let est = reference(&mesh, &rho, &e, &[0], 256);
        assert_eq!(est[0].radiosity, Rgb::splat(0.0), "{est:?}");
    }

    #[test]
    fn same_bits_for_any_thread_count() {
        let mesh = inward_cube(2);
        let n = mesh.patches.len();
        let rho = vec![Rgb::new(0.6, 0.3, 0.8); n];
        let mut e = vec![Rgb::splat(0.0); n];
        e[5] = Rgb::new(1.0, 0.5, 2.0);
        let patches: Vec<u32> = (0..n as u32).collect();
        let run = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("thread pool")
                .install(|| reference(&mesh, &rho, &e, &patches, 64))
        };
        assert_eq!(run(1), run(3));
    }

    /// The BVH and the brute-force scan see the same scene: with the same random numbers the
    /// walks agree up to rounding in the hit distances.
    #[test]
    fn bvh_and_brute_force_agree() {
        let mesh = inward_cube(3);
        let n = mesh.patches.len();
        let rho = vec![Rgb::new(0.7, 0.4, 0.2); n];
        let mut e = vec![Rgb::splat(0.0); n];
        e[13] = Rgb::new(2.0, 1.0, 3.0);
        let patches = [0, 5, 20, 40];
        let brute = reference(&mesh, &rho, &e, &patches, 256);
        let bvh = patch_radiosity_reference(
            &mesh,
            &rho,
            &e,
            &TraceMesh::new(&mesh),
            &patches,
            256,
            7,
            &|_| {},
        )
        .expect("valid inputs");
        for ((p, a), b) in patches.iter().zip(&brute).zip(&bvh) {
            for c in 0..3 {
                let (x, y) = (a.radiosity[c], b.radiosity[c]);
                assert!(
                    (x - y).abs() <= 1e-9 * x.abs().max(1e-300),
                    "patch {p} channel {c}: brute force {x}, BVH {y}"
                );
            }
        }
    }

    #[test]
    fn bad_inputs_are_errors() {
        let mesh = inward_cube(1);
        let rays = BruteForceRays::new(&mesh);
        let ok = vec![Rgb::splat(0.5); 6];
        let run = |rho: &[Rgb], e: &[Rgb], patches: &[u32], n: usize| {
            patch_radiosity_reference(&mesh, rho, e, &rays, patches, n, 1, &|_| {})
        };
        assert_eq!(
            run(&ok[..5], &ok, &[0], 1),
            Err(ReferenceError::LengthMismatch {
                what: "reflectance",
                got: 5,
                patches: 6
            })
        );
        assert_eq!(
            run(&ok, &ok, &[6], 1),
            Err(ReferenceError::PatchOutOfRange {
                patch: 6,
                patches: 6
            })
        );
        assert_eq!(run(&ok, &ok, &[0], 0), Err(ReferenceError::NoSamples));
        let mut bad = ok.clone();
        bad[2] = Rgb::new(0.5, 1.5, 0.5);
        assert_eq!(
            run(&bad, &ok, &[0], 1),
            Err(ReferenceError::NonPhysical {
                patch: 2,
                what: "reflectance",
                value: Rgb::new(0.5, 1.5, 0.5)
            })
        );
        let mut bad = ok.clone();
        bad[3] = Rgb::new(f64::NAN, 0.0, 0.0);
        assert!(matches!(
            run(&ok, &bad, &[0], 1),
            Err(ReferenceError::NonPhysical {
                patch: 3,
                what: "emission",
                ..
            })
        ));
    }
}
