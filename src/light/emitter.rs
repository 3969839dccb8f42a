//! The emitting surfaces of the mesh as a light source: Lambertian patches of constant
//! exitance `E_e` (W/m²), radiating `A_e E_e` each.
//!
//! Irradiance at a receiver `x` (normal `n`, [`Emitters`]' `add_irradiance`, the final
//! gather's direct term): `H = sum_S E_S F_S V_S` over emitting surfaces `S` (consecutive
//! emitter patches of one surface and one exitance), `F_S = sum_{e in S} F_{dx->e}` from the
//! exact point-to-polygon factor ([`point_to_polygon`]) and `V_S` the visible fraction of
//! `samples` shadow rays, spread over the patches in proportion to their factors (stratified:
//! ray `k` picks the patch at `(k + u) / samples` of the cumulative factor) to uniform points of
//! each. Exact when `S` is wholly visible or hidden; in penumbra the variance is the binomial
//! `(E_S F_S)^2 p (1 - p) / (valid - 1)` of the visible fraction `p` (conservative for
//! stratified rays; taken as exact for one ray). Points behind the receiver's plane do not
//! count.
//!
//! Points for next-event estimation ([`LightSource::sample`], the reference path tracer): an
//! emitter patch picked in proportion to its power `A_e max_c E_e`, then an area-uniform point
//! of it ([`PatchSampler::point`]), density `P(e) / A_e`.

use glam::{DVec2, DVec3};
use meshing::Mesh;

use super::{Irradiance, LightSample, LightSource, Receiver, Target};
use crate::color::Rgb;
use crate::form_factor::analytic::point_to_polygon;
use crate::sampling::{PatchSampler, Pcg32};

/// Whether a patch of exitance `emission` emits: any channel above 0.
pub fn is_emitter(emission: &Rgb) -> bool {
    emission.iter().any(|&e| e > 0.0)
}

/// The patches whose exitance [`is_emitter`], in order.
pub fn emitting_patches(emission: &[Rgb]) -> Vec<u32> {
    (0..emission.len() as u32)
        .filter(|&i| is_emitter(&emission[i as usize]))
        .collect()
}

/// One emitting patch.
#[derive(Clone, Debug)]
struct Emitter {
    patch: u32,
    /// The scene surface the patch meshes.
    surface: u32,
    sampler: PatchSampler,
    emission: Rgb,
    /// The mesh patch's area and unit normal.
    area: f64,
    normal: DVec3,
}

/// The emitting patches of a mesh (those with [`is_emitter`] exitance), in mesh order.
#[derive(Clone, Debug)]
pub struct Emitters {
    emitters: Vec<Emitter>,
    /// Cumulative power fractions `A_e max_c E_e / sum`, ending at 1.
    power_cdf: Vec<f64>,
    /// Per mesh patch: the probability that [`LightSource::sample`] picks it (0 for others).
    pick_probability: Vec<f64>,
}

impl Emitters {
    /// The emitting patches of `mesh`, `emission` per patch (finite, >= 0).
    pub fn new(mesh: &Mesh, emission: &[Rgb]) -> Emitters {
        let emitters: Vec<Emitter> = (0..mesh.patches.len())
            .filter(|&i| is_emitter(&emission[i]))
            .map(|i| {
                let p = &mesh.patches[i];
                Emitter {
                    patch: i as u32,
                    surface: p.surface.0,
                    sampler: PatchSampler::new(&mesh.patch_polygon(i)),
                    emission: emission[i],
                    area: p.area,
                    normal: p.normal,
                }
            })
            .collect();
        let mut power_cdf = Vec::with_capacity(emitters.len());
        let mut total = 0.0;
        let mut last_positive = None;
        for (k, e) in emitters.iter().enumerate() {
            let w = e.area * e.emission.iter().copied().fold(0.0, f64::max);
            if w > 0.0 {
                total += w;
                last_positive = Some(k);
            }
            power_cdf.push(total);
        }
        for c in &mut power_cdf {
            *c /= total;
        }
        if let Some(k) = last_positive {
            power_cdf[k..].fill(1.0);
        }
        let mut pick_probability = vec![0.0; mesh.patches.len()];
        for (k, e) in emitters.iter().enumerate() {
            let lo = if k == 0 { 0.0 } else { power_cdf[k - 1] };
            pick_probability[e.patch as usize] = power_cdf[k] - lo;
        }
        Emitters {
            emitters,
            power_cdf,
            pick_probability,
        }
    }

    /// Whether no patch emits.
    pub fn is_empty(&self) -> bool {
        self.emitters.is_empty()
    }

    /// The number of emitting patches.
    pub fn len(&self) -> usize {
        self.emitters.len()
    }

    /// The mesh patch of emitter `k`.
    pub fn patch(&self, k: usize) -> u32 {
        self.emitters[k].patch
    }

    /// An area-uniform point of emitter `k` from three draws of `rng`.
    pub fn point_random(&self, k: usize, rng: &mut Pcg32) -> DVec3 {
        self.emitters[k].sampler.point_random(rng)
    }

    /// The probability that [`LightSource::sample`] picks mesh patch `patch` (0 if it does not
    /// emit).
    pub fn pick_probability(&self, patch: u32) -> f64 {
        self.pick_probability[patch as usize]
    }
}

impl LightSource for Emitters {
    /// `sum_e A_e E_e`, in mesh order.
    fn power(&self) -> Rgb {
        let mut out = Rgb::ZERO;
        for e in &self.emitters {
            for (o, x) in out.0.iter_mut().zip(e.emission) {
                *o += e.area * x;
            }
        }
        out
    }

    /// A patch picked by `u.x` in proportion to its power, `u.x` rescaled inside its interval
    /// (so strata of `u` stay strata), then an area-uniform point of it.
    fn sample(&self, u: DVec2) -> Option<LightSample> {
        if !self.power_cdf.last().is_some_and(|&c| c == 1.0) {
            return None;
        }
        let cdf = &self.power_cdf;
        let k = cdf.partition_point(|&c| c <= u.x).min(cdf.len() - 1);
        let lo = if k == 0 { 0.0 } else { cdf[k - 1] };
        let p = cdf[k] - lo;
        let ux = ((u.x - lo) / p).clamp(0.0, 1.0 - f64::EPSILON);
        let e = &self.emitters[k];
        Some(LightSample {
            target: Target {
                element: k,
                point: e.sampler.point(DVec2::new(ux, u.y)),
                patch: Some(e.patch),
            },
            normal: Some(e.normal),
            radiant: e.emission,
            pdf: p / e.area,
        })
    }

    /// `sum_S E_S F_S V_S` with `samples` shadow rays per emitting surface (module doc).
    fn add_irradiance(
        &self,
        at: &Receiver,
        samples: u32,
        visible: &mut dyn FnMut(&Target) -> bool,
        rng: &mut Pcg32,
        out: &mut Irradiance,
    ) {
        let (x, n) = (at.point, at.normal);
        let mut cumulative: Vec<f64> = Vec::new();
        let mut first = 0;
        for group in self
            .emitters
            .chunk_by(|a, b| a.surface == b.surface && a.emission == b.emission)
        {
            let start = first;
            first += group.len();
            cumulative.clear();
            let mut total = 0.0;
            for em in group {
                if Some(em.patch) != at.patch {
                    total += point_to_polygon(x, n, em.sampler.corners()).max(0.0);
                }
                cumulative.push(total);
            }
            if total <= 0.0 {
                continue;
            }
            let (mut seen, mut valid) = (0u32, 0u32);
            for k in 0..samples {
                let u = (f64::from(k) + rng.next_f64()) / f64::from(samples) * total;
                let pick = cumulative.partition_point(|&c| c <= u).min(group.len() - 1);
                let em = &group[pick];
                let q = em.sampler.point_random(rng);
                if (q - x).dot(n) <= 0.0 {
                    continue;
                }
                valid += 1;
                out.shadow_rays += 1;
                let target = Target {
                    element: start + pick,
                    point: q,
                    patch: Some(em.patch),
                };
                if visible(&target) {
                    seen += 1;
                }
            }
            let p = if valid == 0 {
                1.0
            } else {
                f64::from(seen) / f64::from(valid)
            };
            let noise = if valid > 1 {
                p * (1.0 - p) / f64::from(valid - 1)
            } else {
                0.0
            };
            for c in 0..3 {
                let k = group[0].emission[c] * total;
                out.value[c] += k * p;
                out.variance[c] += k * k * noise;
            }
        }
    }
}
