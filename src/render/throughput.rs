//! Ray rates of a [`Renderer`] (feature `bench`): the `bench` subcommand's render-ray table
//! and `render --ray-bench`. Rates are rays over the wall clock of a parallel pass on the
//! current rayon pool; the ray counts are deterministic (seeded per pixel).

use std::time::Instant;

use glam::DVec3;
use rayon::prelude::*;

use super::{Accel, Camera, Renderer, SurfacePoint};
use crate::light::{Emitters, Light};
use crate::sampling::Pcg32;
use crate::trace::Ray;

/// Primary and shadow ray rates of one acceleration structure ([`Renderer::ray_throughput`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayThroughput {
    pub accel: Accel,
    pub primary: u64,
    pub primary_per_s: f64,
    pub shadow: u64,
    pub shadow_per_s: f64,
}

impl<'a> Renderer<'a> {
    /// Times the two ray kinds of a render separately: one closest-hit primary ray per pixel
    /// centre, then one shadow ray (any-hit, [`crate::trace::Tracer::visible`]) from each front-side hit to
    /// a uniform point of a uniformly chosen emitter patch. Rates use the wall clock of the
    /// parallel passes (all threads).
    pub fn ray_throughput(&self, camera: &Camera) -> RayThroughput {
        let (w, h) = (camera.width, camera.height);
        let t = Instant::now();
        let hits: Vec<Option<SurfacePoint>> = (0..w * h)
            .into_par_iter()
            .map(|k| {
                let ray = camera.ray(f64::from(k % w) + 0.5, f64::from(k / w) + 0.5);
                self.trace
                    .closest_hit(&ray, 0.0, f64::INFINITY)
                    .map(|hit| SurfacePoint::of_hit(self.solved, &self.trace, &hit))
            })
            .collect();
        let primary_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let shadow: u64 = match self.emitters() {
            None => 0,
            Some(emitters) => hits
                .par_iter()
                .enumerate()
                .map(|(k, sp)| {
                    let Some(sp) = sp.filter(|sp| sp.front) else {
                        return 0;
                    };
                    let mut rng = Pcg32::new(self.options.seed, k as u64);
                    let k = rng.below(emitters.len() as u32) as usize;
                    let q = emitters.point_random(k, &mut rng);
                    let e = emitters.patch(k);
                    let _ = std::hint::black_box(self.trace.visible(sp.point, sp.patch, q, e));
                    1
                })
                .sum(),
        };
        let shadow_s = t.elapsed().as_secs_f64();
        let primary = u64::from(w) * u64::from(h);
        RayThroughput {
            accel: self.options.accel,
            primary,
            primary_per_s: primary as f64 / primary_s.max(1e-9),
            shadow,
            shadow_per_s: shadow as f64 / shadow_s.max(1e-9),
        }
    }
}

impl Renderer<'_> {
    /// Times rays against the specular spheres alone (the sphereflake benchmark): one
    /// closest-hit primary ray per pixel centre, then from each sphere hit one shadow ray
    /// toward `light` (nearest-hit query bounded by the light's distance). None without
    /// spheres.
    pub fn sphere_throughput(&self, camera: &Camera, light: DVec3) -> Option<RayThroughput> {
        if self.spheres.is_empty() {
            return None;
        }
        let (w, h) = (camera.width, camera.height);
        let nearest = |ray: &Ray, t_max: f64| {
            self.sphere_index.closest(ray, t_max, |k, limit| {
                self.spheres[k].sphere.intersect(ray, 0.0, limit)
            })
        };
        let t = Instant::now();
        let hits: Vec<Option<(usize, DVec3)>> = (0..w * h)
            .into_par_iter()
            .map(|k| {
                let ray = camera.ray(f64::from(k % w) + 0.5, f64::from(k / w) + 0.5);
                nearest(&ray, f64::INFINITY).map(|(s, t)| (s, ray.at(t)))
            })
            .collect();
        let primary_s = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let shadow: u64 = hits
            .par_iter()
            .map(|hit| {
                let Some((k, p)) = *hit else { return 0 };
                let s = &self.spheres[k].sphere;
                let to = light - p;
                let dist = to.length();
                if dist == 0.0 {
                    return 0;
                }
                let dir = to / dist;
                let scale = s.center.abs().max_element() + s.radius;
                let origin = crate::trace::offset_ray_origin(p, s.normal(p), dir, scale);
                let _ = std::hint::black_box(nearest(&Ray::new(origin, dir), dist));
                1
            })
            .sum();
        let shadow_s = t.elapsed().as_secs_f64();
        let primary = u64::from(w) * u64::from(h);
        Some(RayThroughput {
            accel: self.options.accel,
            primary,
            primary_per_s: primary as f64 / primary_s.max(1e-9),
            shadow,
            shadow_per_s: shadow as f64 / shadow_s.max(1e-9),
        })
    }

    /// The centroid of the first emitting patch (a light position for benchmarks), if any.
    pub fn first_emitter_centroid(&self) -> Option<DVec3> {
        self.emitters()
            .map(|e| self.solved.mesh.patches[e.patch(0) as usize].centroid)
    }

    /// The emitting patches among the sources, if the scene has any.
    fn emitters(&self) -> Option<&Emitters> {
        self.sources.iter().find_map(|s| match s {
            Light::Emitters(e) => Some(e),
            Light::Points(_)
            | Light::Luminaires(_)
            | Light::Sun(_)
            | Light::Sky(_)
            | Light::Panes(_) => None,
        })
    }
}
