//! Light sources behind one small interface, [`LightSource`]: sample a point of the source,
//! give the irradiance arriving at a receiving point with its visibility, give the total power.
//! The final gather and the highlights (`render`), the first shot of the radiosity pass
//! ([`direct_irradiance`]) and the reference path tracer (`reference`) read light through it,
//! so a new kind of source is one new file here.
//!
//! - [`point`]: isotropic point lights (`I` W/sr at a point): `H = I cos(theta) / r^2` behind one
//!   shadow ray; the first shot of the radiosity pass.
//! - [`emitter`]: the emitting patches of the mesh (Lambertian, constant exitance `E` per patch):
//!   `H = sum_S E_S F_S V_S` from exact point-to-polygon factors, with shadow rays spread over a
//!   surface's patches by those factors, or points sampled by power for next-event estimation.
//!
//! Visibility is the caller's: a source asks `visible(target)` for each shadow ray it wants, so
//! the caller decides what occludes (mesh, render-only spheres) and may cache or count rays.

pub mod emitter;
pub mod point;

use glam::{DVec2, DVec3};

use crate::sampling::Pcg32;

pub use emitter::{emitting_patches, is_emitter, Emitters};
pub use point::{
    direct_irradiance, patch_solid_angle, triangle_solid_angle, DirectLight, PointLights,
    DEFAULT_LIGHT_SAMPLES,
};

/// A point that receives light, on the front side of its surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Receiver {
    pub point: DVec3,
    /// Unit normal that weighs the light (the shading normal).
    pub normal: DVec3,
    /// Unit geometric normal: light from behind its plane does not arrive.
    pub geometric: DVec3,
    /// The patch the point is on (it does not light itself), if any.
    pub patch: Option<u32>,
}

/// The end of one shadow ray: a point of a source.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Target {
    /// The element of the source: the light's index, or the emitter's index.
    pub element: usize,
    pub point: DVec3,
    /// The patch the point is on (None for a point light).
    pub patch: Option<u32>,
}

/// An irradiance estimate at a receiver, W/m² per channel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Irradiance {
    pub value: [f64; 3],
    /// Variance of `value` (0 where it is exact).
    pub variance: [f64; 3],
    /// Shadow rays asked for.
    pub shadow_rays: u64,
}

/// A point of a source sampled for next-event estimation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LightSample {
    /// The point, and the element and patch it belongs to.
    pub target: Target,
    /// Unit normal of the emitting surface (None for a point light).
    pub normal: Option<DVec3>,
    /// Exitance `E` of an emitting surface (W/m²), or intensity `I` of a point light (W/sr).
    pub radiant: [f64; 3],
    /// The probability of the element times the area density of the point on it (1/m²), or
    /// the element's probability alone for a point light (a delta in position).
    pub pdf: f64,
}

/// A kind of light source. Required: [`LightSource::power`], [`LightSource::sample`] and
/// [`LightSource::add_irradiance`]; the rest has defaults.
pub trait LightSource {
    /// The power the source radiates, W per channel.
    fn power(&self) -> [f64; 3];

    /// A point of the source for `u` in [0,1)^2 (strata of `u` stay strata), None for a source
    /// without power.
    fn sample(&self, u: DVec2) -> Option<LightSample>;

    /// Adds the irradiance the source gives receiver `at` to `out` (value, variance and rays,
    /// term by term, so sums over several sources keep their order), with `samples` shadow
    /// rays per element where an estimate needs them; `visible(target)` answers each ray.
    fn add_irradiance(
        &self,
        at: &Receiver,
        samples: u32,
        visible: &mut dyn FnMut(&Target) -> bool,
        rng: &mut Pcg32,
        out: &mut Irradiance,
    );

    /// The irradiance the source alone gives receiver `at` ([`LightSource::add_irradiance`]).
    fn irradiance(
        &self,
        at: &Receiver,
        samples: u32,
        visible: &mut dyn FnMut(&Target) -> bool,
        rng: &mut Pcg32,
    ) -> Irradiance {
        let mut out = Irradiance::default();
        self.add_irradiance(at, samples, visible, rng, &mut out);
        out
    }

    /// Whether the source radiates nothing.
    fn is_dark(&self) -> bool {
        self.power().iter().all(|&p| p <= 0.0)
    }
}
