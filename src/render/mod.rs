//! Images of a solved scene: a pinhole [`Camera`], one primary ray per sample, and a shading
//! mode that turns the radiosity solution into radiance `L` (W/(m^2 sr)).
//!
//! Modes ([`RenderMode`]): `patches` (flat `B_i / pi`), `gouraud` (interpolated per-vertex
//! radiosity, Gouraud 1971) — both in [`gouraud`] — `gather` (default; final gathering,
//! Reichert 1992, with exact direct light, in [`gather`]) and `phong` (the gather shaded with
//! interpolated vertex normals, Phong 1975). A pixel is the mean of `spp`
//! samples: the pixel centre for `spp = 1`, else jittered stratified points (an `m x m` grid
//! with `m = ceil(sqrt(spp))`, strata visited in a fixed order, one uniform point in each).
//! The image is rendered in 16 x 16 tiles in parallel; every pixel's random stream is
//! `Pcg32::new(seed, pixel index)`, so images are the same bits for any thread count.
//!
//! | parameter | meaning | default | effect |
//! |---|---|---|---|
//! | `mode` | shading | `gather` | see above |
//! | `spp` | samples per pixel | 1 | anti-aliasing; noise of `gather` ~ spp^-1/2; time ~ spp |
//! | `gather_rays` | `gather`: hemisphere rays per sample | 64 | indirect noise ~ N^-1/2 |
//! | `shadow_rays` | `gather`: shadow rays per emitting surface and sample | 16 | penumbra noise |
//! | `seed` | seed of every pixel's stream | 1 | — |
//! | `accel` | `bvh` ([`crate::trace`]) or `grid` ([`crate::trace::grid`], 3D-DDA) for mesh and spheres | `bvh` | time only |
//! | `highlight` | lobe of point-light highlights: `blinn` or `phong` ([`shade`]) | `blinn` | — |
//!
//! On top of any mode, the second pass of the two-pass method ([`shade`]): materials with
//! `mirror`/`transmission` spawn a Whitted ray tree (reflection, Snell refraction, total
//! internal reflection), materials with `specular` get Blinn or Phong highlights from the
//! scene's point lights with shadow feelers, and the gather adds the point lights' direct light.
//! Scene sphere surfaces are met as analytic spheres and shaded from their tessellation;
//! render-only spheres ([`whitted`], [`sphere`]; scene key `spheres` in [`crate::scene::Scene::spheres`], the
//! CLI's `--sphere`/`--sphereflake`, or the `sphereflake` scene generator) have no diffuse part.
//! Shading normals for Phong mode come from [`normals`] (OBJ `vn` or crease-angle averages).
//! [`false_color`] draws luminance on a log scale with a legend; [`plan`] draws a calculation
//! grid's values as a false-colour plan with isolines. Images go out as PNG, PFM and
//! OpenEXR ([`image`]).
//!
//! The per-pixel standard error ([`Rendered::std_error`]) is the gather's own estimate (see
//! [`gather`]), combined over samples as `sqrt(sum_s var_s) / spp`; it does not include the
//! variation of the scene over the pixel footprint (aliasing). `patches` and `gouraud` have no
//! sampling noise.

pub mod camera;
pub mod false_color;
pub(crate) mod font;
pub mod gather;
pub mod gouraud;
pub mod image;
pub mod normals;
pub mod plan;
pub mod shade;
pub mod sphere;
#[cfg(feature = "bench")]
pub mod throughput;
pub mod whitted;

pub use camera::Camera;
pub use gouraud::SurfacePoint;
pub use image::{Image, PfmError};
pub use shade::{Highlight, TracedSphere};
pub use sphere::{sphereflake, sphereflake_scene, Sphere};
#[cfg(feature = "bench")]
pub use throughput::RayThroughput;
pub use whitted::{SpecularError, SpecularSphere};

use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use crate::color::Rgb;
use crate::light::Light;
use crate::pipeline::{Progress, Solved};
use crate::sampling::Pcg32;
use crate::scene::Scene;
pub use crate::trace::{Accel, UnknownAccel};
use crate::trace::{Ray, Tracer};

/// Side of the square tiles rendered in parallel, pixels.
pub const TILE: u32 = 16;

/// How visible points are shaded.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RenderMode {
    /// Flat patch radiosity.
    Patches,
    /// Per-vertex radiosity interpolated over each triangle.
    Gouraud,
    /// Final gathering with exact direct light.
    #[default]
    Gather,
    /// Final gathering with interpolated (Phong) vertex normals for shading.
    Phong,
}

impl RenderMode {
    pub const ALL: [RenderMode; 4] = [
        RenderMode::Patches,
        RenderMode::Gouraud,
        RenderMode::Gather,
        RenderMode::Phong,
    ];

    pub fn name(self) -> &'static str {
        match self {
            RenderMode::Patches => "patches",
            RenderMode::Gouraud => "gouraud",
            RenderMode::Gather => "gather",
            RenderMode::Phong => "phong",
        }
    }
}

/// A name that is not a [`RenderMode`].
#[derive(Debug, thiserror::Error)]
#[error("unknown render mode `{name}` (expected patches, gouraud, gather or phong)")]
pub struct UnknownRenderMode {
    pub name: String,
}

impl std::str::FromStr for RenderMode {
    type Err = UnknownRenderMode;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        RenderMode::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownRenderMode {
                name: s.to_string(),
            })
    }
}

/// Everything a render can be asked to do differently (see the module doc's table).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RenderOptions {
    pub mode: RenderMode,
    /// Acceleration structure (same images; a speed comparison).
    pub accel: Accel,
    pub spp: u32,
    pub gather_rays: u32,
    pub shadow_rays: u32,
    pub seed: u64,
    /// Highlight lobe of point lights on materials with `specular` ([`shade`]).
    pub highlight: Highlight,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            mode: RenderMode::Gather,
            accel: Accel::Bvh,
            spp: 1,
            gather_rays: 64,
            shadow_rays: 16,
            seed: 1,
            highlight: Highlight::Blinn,
        }
    }
}

impl RenderOptions {
    /// Checks the counts.
    ///
    /// # Errors
    /// [`RenderError::Zero`] when `spp`, `gather_rays` or `shadow_rays` is 0.
    pub fn check(&self) -> Result<(), RenderError> {
        for (v, what) in [
            (self.spp, "spp"),
            (self.gather_rays, "gather rays"),
            (self.shadow_rays, "shadow rays"),
        ] {
            if v == 0 {
                return Err(RenderError::Zero { what });
            }
        }
        Ok(())
    }
}

/// Why a render could not start.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("{what} must be at least 1")]
    Zero { what: &'static str },
    #[error("image size {width}x{height} must be within 1..={max} per side")]
    Size { width: u32, height: u32, max: u32 },
    #[error(
        "a {width}x{height} render needs about {needed} bytes ({BYTES_PER_PIXEL} per pixel), over the \
         memory budget of {budget} bytes (lower --width/--height or raise --memory-budget)"
    )]
    OverBudget {
        width: u32,
        height: u32,
        needed: u64,
        budget: u64,
    },
}

/// Peak bytes a render holds per pixel: the finished tiles (radiance and standard error,
/// 48), the assembled image and error images (48), and the largest writer's buffer (f32 RGB
/// for PFM/EXR, 12, plus slack for PNG rows and compression, 4).
pub const BYTES_PER_PIXEL: u64 = 112;

/// Checks a `width` x `height` render against a memory budget before any buffer is made.
///
/// # Errors
/// [`RenderError::OverBudget`] with the bytes it would need.
pub fn check_memory(width: u32, height: u32, budget: u64) -> Result<(), RenderError> {
    let needed = u64::from(width)
        .saturating_mul(u64::from(height))
        .saturating_mul(BYTES_PER_PIXEL);
    if needed > budget {
        return Err(RenderError::OverBudget {
            width,
            height,
            needed,
            budget,
        });
    }
    Ok(())
}

/// One sample's radiance, its estimated variance, and the secondary rays it cast.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Radiance `L` toward the ray's origin, W/(m^2 sr).
    pub radiance: Rgb,
    /// Estimated variance of `radiance`, (W/(m^2 sr))^2.
    pub variance: Rgb,
    pub shadow_rays: u64,
    pub gather_rays: u64,
}

/// What a render did.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderStats {
    pub options: RenderOptions,
    pub width: u32,
    pub height: u32,
    pub primary_rays: u64,
    pub shadow_rays: u64,
    pub gather_rays: u64,
    pub seconds: f64,
    /// Root mean square over pixels of the luminance standard error (the luminance of the
    /// channel errors, an upper bound), W/(m^2 sr).
    pub rms_std_error: f64,
    /// Mean pixel luminance, W/(m^2 sr).
    pub mean_luminance: f64,
}

impl RenderStats {
    /// `rms_std_error / mean_luminance` (0 for a black image).
    pub fn relative_std_error(&self) -> f64 {
        if self.mean_luminance > 0.0 {
            self.rms_std_error / self.mean_luminance
        } else {
            0.0
        }
    }

    /// Rays of all kinds per second.
    pub fn rays_per_second(&self) -> f64 {
        (self.primary_rays + self.shadow_rays + self.gather_rays) as f64 / self.seconds.max(1e-9)
    }

    /// One line for the terminal; `radiance_unit` names the unit of radiance (W/(m^2 sr), or
    /// cd/m^2 in photometric scenes).
    pub fn summary_line(&self, radiance_unit: &str) -> String {
        let o = &self.options;
        let knobs = match o.mode {
            RenderMode::Gather | RenderMode::Phong => format!(
                ", {} gather rays, {} shadow rays/emitting surface",
                o.gather_rays, o.shadow_rays
            ),
            _ => String::new(),
        };
        format!(
            "render {}: {}x{}, {}, {} spp{knobs}; {:.3} s, {:.3e} rays/s ({} primary, {} shadow, {} gather); \
             per-pixel noise: rms std error {:.3e} {radiance_unit} = {:.2}% of the mean luminance {:.3e} {radiance_unit}",
            o.mode.name(),
            self.width,
            self.height,
            o.accel.name(),
            o.spp,
            self.seconds,
            self.rays_per_second(),
            self.primary_rays,
            self.shadow_rays,
            self.gather_rays,
            self.rms_std_error,
            100.0 * self.relative_std_error(),
            self.mean_luminance
        )
    }
}

/// A rendered image, the standard error of each pixel (same units), and the statistics.
#[derive(Clone, Debug)]
pub struct Rendered {
    pub image: Image,
    pub std_error: Image,
    pub stats: RenderStats,
}

/// The camera for `scene`: the scene's own, else [`Camera::auto`] over the mesh bounds; the
/// image size from `width`/`height` when given (a lone one keeps the camera's aspect ratio).
pub fn camera_for(
    scene: &Scene,
    solved: &Solved,
    width: Option<u32>,
    height: Option<u32>,
) -> Camera {
    let base = match &scene.camera {
        Some(spec) => Camera::from_spec(spec),
        None => {
            let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
            for v in &solved.mesh.vertices {
                lo = lo.min(*v);
                hi = hi.max(*v);
            }
            if !(lo.is_finite() && hi.is_finite()) {
                (lo, hi) = (DVec3::ZERO, DVec3::ONE);
            }
            Camera::auto(lo, hi, 512, 512)
        }
    };
    let (w, h) = sized(base.width, base.height, width, height);
    base.with_size(w, h)
}

/// The image size [`camera_for`] gives, known before the scene is solved (for budget checks).
pub fn image_size(scene: &Scene, width: Option<u32>, height: Option<u32>) -> (u32, u32) {
    let (w, h) = match &scene.camera {
        Some(spec) => {
            let c = Camera::from_spec(spec);
            (c.width, c.height)
        }
        None => (512, 512),
    };
    sized(w, h, width, height)
}

/// `width` x `height` where given, the other side from the base's aspect ratio.
fn sized(base_w: u32, base_h: u32, width: Option<u32>, height: Option<u32>) -> (u32, u32) {
    let aspect = f64::from(base_w) / f64::from(base_h);
    match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, ((f64::from(w) / aspect).round() as u32).max(1)),
        (None, Some(h)) => (((f64::from(h) * aspect).round() as u32).max(1), h),
        (None, None) => (base_w, base_h),
    }
}

/// Shades a solved mesh.
pub struct Renderer<'a> {
    scene: &'a Scene,
    solved: &'a Solved,
    trace: Tracer,
    /// The scene's light sources ([`crate::light::sources`]), in the order the gather adds them.
    sources: Vec<Light<'a>>,
    options: RenderOptions,
    /// Unit per-vertex normals (Phong mode only).
    vertex_normals: Vec<[f64; 3]>,
    /// The material terms of each surface's material.
    surface_optics: Vec<crate::scene::Optics>,
    /// The primitive ids of each surface's triangles.
    surface_prims: Vec<std::ops::Range<u32>>,
    /// Per primitive: hidden from camera and specular rays (tessellates a sphere); empty when
    /// nothing is hidden.
    hidden_prims: Vec<bool>,
    /// The scene's sphere surfaces, then the render-only spheres.
    spheres: Vec<TracedSphere>,
    /// How many of `spheres` are render-only.
    render_only_spheres: usize,
    sphere_index: sphere::SphereIndex,
    max_depth: u32,
    min_weight: f64,
    /// Per patch, the diffuse exitance a face of a diffusing pane passes on from its twin,
    /// `kt H_twin` (W/m^2, from the solution); empty without diffusing glazing.
    pane_transmitted: Vec<Rgb>,
}

impl<'a> Renderer<'a> {
    /// A renderer over `solved`, the solution of `scene` (builds its own BVH).
    ///
    /// # Errors
    /// [`RenderError::Zero`] when `spp`, `gather_rays` or `shadow_rays` is 0.
    pub fn new(
        scene: &'a Scene,
        solved: &'a Solved,
        options: RenderOptions,
    ) -> Result<Renderer<'a>, RenderError> {
        options.check()?;
        let trace = Tracer::from_trace(
            crate::trace::TraceMesh::with_panes(
                &solved.mesh,
                crate::glazing::patch_panes(scene, &solved.mesh),
            ),
            options.accel,
        );
        let surface_prims: Vec<std::ops::Range<u32>> = solved
            .mesh
            .surface_patches
            .iter()
            .map(|r| {
                if r.is_empty() {
                    0..0
                } else {
                    trace.patch_prims(r.start).start..trace.patch_prims(r.end - 1).end
                }
            })
            .collect();
        let mut spheres = Vec::new();
        let mut hidden_prims = Vec::new();
        for (i, surface) in scene.surfaces.iter().enumerate() {
            let Some(sphere) = surface.sphere else {
                continue;
            };
            if hidden_prims.is_empty() {
                hidden_prims = vec![false; trace.mesh().bvh().len()];
            }
            for p in surface_prims[i].clone() {
                hidden_prims[p as usize] = true;
            }
            spheres.push(TracedSphere {
                sphere,
                optics: scene.material_of(i).optics,
                surface: Some(i as u32),
            });
        }
        let geometry: Vec<Sphere> = spheres.iter().map(|s| s.sphere).collect();
        Ok(Renderer {
            scene,
            solved,
            trace,
            sources: crate::light::sources(scene, &solved.mesh, &solved.emission),
            options,
            vertex_normals: if options.mode == RenderMode::Phong {
                normals::vertex_normals(scene, &solved.mesh)
            } else {
                Vec::new()
            },
            surface_optics: (0..scene.surfaces.len())
                .map(|i| scene.material_of(i).optics)
                .collect(),
            surface_prims,
            hidden_prims,
            sphere_index: sphere::SphereIndex::build(&geometry, options.accel),
            spheres,
            render_only_spheres: 0,
            max_depth: whitted::MAX_DEPTH,
            min_weight: whitted::MIN_WEIGHT,
            pane_transmitted: pane_transmitted(scene, solved),
        })
    }

    /// Adds specular spheres seen by the camera ([`whitted`]), with the ray tree's depth and
    /// weight cutoff.
    ///
    /// # Errors
    /// [`SpecularError`] for an invalid sphere.
    pub fn with_spheres(
        mut self,
        spheres: Vec<SpecularSphere>,
        max_depth: u32,
        min_weight: f64,
    ) -> Result<Renderer<'a>, SpecularError> {
        for (i, s) in spheres.iter().enumerate() {
            s.check(i)?;
        }
        self.spheres.retain(|s| s.surface.is_some());
        self.spheres
            .extend(spheres.iter().map(SpecularSphere::traced));
        self.render_only_spheres = spheres.len();
        // The targets at infinity of the sun and the sky must lie beyond these spheres too.
        for source in &mut self.sources {
            match source {
                crate::light::Light::Sun(sun) => *sun = sun.enclosing(&spheres),
                crate::light::Light::Sky(sky) => *sky = sky.enclosing(&spheres),
                _ => {}
            }
        }
        let geometry: Vec<Sphere> = self.spheres.iter().map(|s| s.sphere).collect();
        self.sphere_index = sphere::SphereIndex::build(&geometry, self.options.accel);
        self.max_depth = max_depth;
        self.min_weight = min_weight;
        Ok(self)
    }

    /// The ray queries the renderer uses.
    pub fn tracer(&self) -> &Tracer {
        &self.trace
    }

    /// Whether the camera sees the mesh only from behind: of a 32 x 32 grid of primary rays,
    /// some meet the mesh and none a front face (a camera outside a closed room, or normals
    /// reversed), so the image is black whatever the solution. Costs 1,024 rays.
    pub fn sees_only_back_faces(&self, camera: &Camera) -> bool {
        const GRID: u32 = 32;
        let (mut hits, mut front) = (0u32, 0u32);
        for j in 0..GRID {
            for i in 0..GRID {
                let x = (f64::from(i) + 0.5) / f64::from(GRID) * f64::from(camera.width);
                let y = (f64::from(j) + 0.5) / f64::from(GRID) * f64::from(camera.height);
                let ray = camera.ray(x, y);
                let hit = if self.hidden_prims.is_empty() {
                    self.trace.closest_hit(&ray, 0.0, f64::INFINITY)
                } else {
                    self.trace
                        .closest_hit_filtered(&ray, 0.0, f64::INFINITY, |p| {
                            !self.hidden_prims[p as usize]
                        })
                };
                if let Some(h) = hit {
                    hits += 1;
                    front += u32::from(h.front);
                }
            }
        }
        hits > 0 && front == 0
    }

    /// The radiance arriving along `ray` (from its first hit; 0 when it leaves the scene).
    pub fn radiance(&self, ray: &Ray, rng: &mut Pcg32) -> Sample {
        self.trace_tree(ray, rng, None, 0, 1.0)
    }

    /// One pixel: the mean radiance of `spp` samples and its standard error (both W/(m^2 sr)),
    /// and the rays cast (primary, shadow, gather).
    fn pixel(&self, camera: &Camera, x: u32, y: u32) -> (Rgb, Rgb, [u64; 3]) {
        let spp = self.options.spp;
        let index = u64::from(y) * u64::from(camera.width) + u64::from(x);
        let mut rng = Pcg32::new(self.options.seed, index);
        let m = (f64::from(spp).sqrt().ceil() as u32).max(1);
        let mut sum = Rgb::ZERO;
        let mut var = Rgb::ZERO;
        let mut rays = [0u64; 3];
        for s in 0..spp {
            let (dx, dy) = if spp == 1 {
                (0.5, 0.5)
            } else {
                let (sx, sy) = (s % m, (s / m) % m);
                (
                    (f64::from(sx) + rng.next_f64()) / f64::from(m),
                    (f64::from(sy) + rng.next_f64()) / f64::from(m),
                )
            };
            let ray = camera.ray(f64::from(x) + dx, f64::from(y) + dy);
            let sample = self.radiance(&ray, &mut rng);
            sum += sample.radiance;
            var += sample.variance;
            rays[0] += 1;
            rays[1] += sample.shadow_rays;
            rays[2] += sample.gather_rays;
        }
        let n = f64::from(spp);
        (sum / n, var.map(|v| v.sqrt() / n), rays)
    }

    /// Renders the image `camera` sees, tiles in parallel, reporting finished tiles.
    ///
    /// # Errors
    /// [`RenderError::Size`] for an empty or oversized image.
    pub fn render(
        &self,
        camera: &Camera,
        progress: &dyn Progress,
    ) -> Result<Rendered, RenderError> {
        let (w, h) = (camera.width, camera.height);
        let max = crate::scene::MAX_IMAGE_SIDE;
        if w == 0 || h == 0 || w > max || h > max {
            return Err(RenderError::Size {
                width: w,
                height: h,
                max,
            });
        }
        let t = Instant::now();
        let (tiles_x, tiles_y) = (w.div_ceil(TILE), h.div_ceil(TILE));
        let tiles = tiles_x * tiles_y;
        progress.begin("rendering tiles", u64::from(tiles));
        let done = AtomicU64::new(0);
        // (x0, y0, per pixel (radiance, standard error), rays)
        type Tile = (u32, u32, Vec<(Rgb, Rgb)>, [u64; 3]);
        let results: Vec<Tile> = (0..tiles)
            .into_par_iter()
            .map(|k| {
                let (x0, y0) = ((k % tiles_x) * TILE, (k / tiles_x) * TILE);
                let mut px = Vec::with_capacity((TILE * TILE) as usize);
                let mut rays = [0u64; 3];
                for y in y0..(y0 + TILE).min(h) {
                    for x in x0..(x0 + TILE).min(w) {
                        let (l, se, r) = self.pixel(camera, x, y);
                        px.push((l, se));
                        for i in 0..3 {
                            rays[i] += r[i];
                        }
                    }
                }
                progress.update(done.fetch_add(1, Ordering::Relaxed) + 1);
                (x0, y0, px, rays)
            })
            .collect();
        progress.end();
        let mut image = vec![Rgb::BLACK; w as usize * h as usize];
        let mut std_error = image.clone();
        let mut rays = [0u64; 3];
        for (x0, y0, px, r) in results {
            let tw = (x0 + TILE).min(w) - x0;
            for (k, (l, se)) in px.into_iter().enumerate() {
                let (x, y) = (x0 + k as u32 % tw, y0 + k as u32 / tw);
                let at = y as usize * w as usize + x as usize;
                image[at] = l;
                std_error[at] = se;
            }
            for i in 0..3 {
                rays[i] += r[i];
            }
        }
        let count = image.len() as f64;
        let mean_luminance = image.iter().map(|p| p.luminance()).sum::<f64>() / count;
        // The channels share their rays, so the luminance error is bounded by the luminance
        // of the channel errors (perfect correlation).
        let rms_std_error =
            (std_error.iter().map(|s| s.luminance().powi(2)).sum::<f64>() / count).sqrt();
        let stats = RenderStats {
            options: self.options,
            width: w,
            height: h,
            primary_rays: rays[0],
            shadow_rays: rays[1],
            gather_rays: rays[2],
            seconds: t.elapsed().as_secs_f64(),
            rms_std_error,
            mean_luminance,
        };
        Ok(Rendered {
            image: Image::from_pixels(w, h, image).expect("one value per pixel"),
            std_error: Image::from_pixels(w, h, std_error).expect("one value per pixel"),
            stats,
        })
    }
}

/// Renders `solved` as `scene`'s camera (resized to `width`/`height` when given) sees it.
///
/// # Errors
/// [`RenderError`] for zero counts or a bad image size.
pub fn render(
    scene: &Scene,
    solved: &Solved,
    options: &RenderOptions,
    width: Option<u32>,
    height: Option<u32>,
    progress: &dyn Progress,
) -> Result<Rendered, RenderError> {
    let camera = camera_for(scene, solved, width, height);
    Renderer::new(scene, solved, *options)?.render(&camera, progress)
}

/// Per patch, `kt H_twin` of the faces of diffusing panes (the light a face passes on from
/// its twin, which a gather at the face cannot see from its side); empty without them.
fn pane_transmitted(scene: &Scene, solved: &Solved) -> Vec<Rgb> {
    let faces = crate::glazing::diffusing_faces(scene, &solved.mesh);
    if faces.is_empty() {
        return Vec::new();
    }
    let mut out = vec![Rgb::ZERO; solved.mesh.patches.len()];
    for f in faces {
        out[f.front as usize] = f.kt * solved.irradiance[f.back as usize];
        out[f.back as usize] = f.kt * solved.irradiance[f.front as usize];
    }
    out
}
