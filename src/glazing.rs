//! Glazing: how a transmissive material (`transmission` k_t > 0) passes light in the radiosity
//! pass, the first shot, the gather and the reference path tracer.
//!
//! A pane is a planar surface of the mesh (one polygon, no thickness). Its kinds
//! ([`GlazingKind`], the material key `glazing`):
//!
//! - **clear** (the default when `transmission` > 0): see-through with the directional
//!   transmittance `tau(theta) = k_t g(theta) / g(0)`, `theta` the angle between the ray and the
//!   pane's normal (the same both ways through the pane), `g` the unpolarised transmittance of a
//!   non-absorbing parallel slab of index `ior` in air with incoherent inter-reflections between
//!   its two faces: per polarisation `T = (1 - R) / (1 + R)` (the sum of the series
//!   `(1 - R)^2 sum_k R^{2k}`), `R` the Fresnel reflectance of one face (Born & Wolf,
//!   *Principles of Optics*, 7th ed., section 1.5.3; the slab series e.g. Siegel & Howell,
//!   *Thermal Radiation Heat Transfer*, the "transmission through a slab" section), averaged
//!   over s and p. `k_t` is the normal transmittance; `ior` 1 gives `tau = k_t` at every angle.
//! - **cie171**: see-through with `tau(theta) = k_t P(cos theta) / P(1)`, `P(c) = -0.028378 +
//!   3.156075 c - 3.058376 c^2 - 1.428919 c^3 + 4.014235 c^4 - 1.775827 c^5` clamped at 0, the
//!   clear-glass polynomial of Tregenza & Sharples, *Daylight algorithms* (1993), algorithm
//!   2.34, that CIE 171:2006 uses for its glazed cases (`P(1) = 0.87881`, the absolute
//!   transmittance of their clear glass; here it is rescaled to `k_t`). The coefficients were
//!   taken from a public quotation of that algorithm, not from the printed CIE report.
//! - **diffusing**: a Lambertian transmitter (opal or frosted glass, a translucent sheet):
//!   irradiance H on one face leaves the other as diffuse exitance `k_t H`. The pane is a
//!   sheet with two faces: the scene gives it a back side (`Scene::add_back_sides`), meshed
//!   as the front's patches reversed, both faces one-sided in the ray tracer
//!   (`trace::Bvh::set_one_sided`) so each ray meets the face on its side, and both reflect
//!   `reflectance`. The coupling `B_front = E + rho H_front + k_t H_back` (and back) enters the
//!   solve through the source term, iterated to the solver's tolerance
//!   (`pipeline::solve_coupled`); direct light (sun, sky, points) stops at the pane and
//!   arrives on the far side only through its radiosity.
//! - **opaque**: the old two-pass behaviour: `transmission` acts only in renders.
//!
//! A clear pane reflects `reflectance` diffusely from its front (the back side is black, as for
//! every one-sided surface); a diffusing pane from both faces. Each absorbs the rest: per channel `k_d + k_t <= 1` is checked at load, and
//! `tau(theta) <= k_t`, so a pane never creates energy.

use crate::color::Rgb;

/// How a transmissive material passes light (the material key `glazing`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum GlazingKind {
    /// Fresnel slab transmittance of index `ior`, scaled to `k_t` at normal incidence.
    #[default]
    Clear,
    /// The CIE 171 / Tregenza & Sharples clear-glass polynomial, scaled to `k_t`.
    Cie171,
    /// A Lambertian transmitter.
    Diffusing,
    /// Opaque in the radiosity pass (transmission acts in renders only).
    Opaque,
}

impl GlazingKind {
    /// Every kind's scene-file name.
    pub const NAMES: [&'static str; 4] = ["clear", "cie171", "diffusing", "opaque"];

    /// Parses a scene-file name.
    pub fn parse(s: &str) -> Option<GlazingKind> {
        match s {
            "clear" => Some(GlazingKind::Clear),
            "cie171" => Some(GlazingKind::Cie171),
            "diffusing" => Some(GlazingKind::Diffusing),
            "opaque" => Some(GlazingKind::Opaque),
            _ => None,
        }
    }

    /// The scene-file name.
    pub fn name(self) -> &'static str {
        match self {
            GlazingKind::Clear => "clear",
            GlazingKind::Cie171 => "cie171",
            GlazingKind::Diffusing => "diffusing",
            GlazingKind::Opaque => "opaque",
        }
    }
}

/// The angular law of a see-through pane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AngularLaw {
    /// Fresnel slab of this index, relative to its normal value `g0`.
    Fresnel { ior: f64, g0: f64 },
    /// The CIE 171 polynomial relative to `P(1)`.
    Cie171,
}

/// What a patch does to a ray that meets it, for transport.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Pane {
    /// Stops the ray.
    Opaque,
    /// Passes it with `k_t` times the law's relative transmittance.
    Clear { kt: Rgb, law: AngularLaw },
    /// Stops direct rays; re-emits `k_t H` diffusely on its other side.
    Diffusing { kt: Rgb },
}

impl Pane {
    /// The pane of a material of transmittance `kt`, index `ior` and kind `kind`.
    pub fn new(kind: GlazingKind, kt: Rgb, ior: f64) -> Pane {
        if kt.is_black() {
            return Pane::Opaque;
        }
        match kind {
            GlazingKind::Clear => Pane::Clear {
                kt,
                law: AngularLaw::Fresnel {
                    ior,
                    g0: slab_transmittance(1.0, ior),
                },
            },
            GlazingKind::Cie171 => Pane::Clear {
                kt,
                law: AngularLaw::Cie171,
            },
            GlazingKind::Diffusing => Pane::Diffusing { kt },
            GlazingKind::Opaque => Pane::Opaque,
        }
    }

    /// Whether a ray passes through (clear glass).
    pub fn is_clear(&self) -> bool {
        matches!(self, Pane::Clear { .. })
    }

    /// Whether this is a face of a diffusing pane (one-sided, coupled to its twin).
    pub fn is_diffusing(&self) -> bool {
        matches!(self, Pane::Diffusing { .. })
    }

    /// The transmittance `k_t` a diffusing pane's face passes on diffusely to its twin; black
    /// for every other pane.
    pub fn diffuse_kt(&self) -> Rgb {
        match *self {
            Pane::Diffusing { kt } => kt,
            _ => Rgb::ZERO,
        }
    }

    /// `tau(theta)` per channel for `cos = |cos theta|` (0 for panes that are not clear).
    pub fn tau(&self, cos: f64) -> Rgb {
        match *self {
            Pane::Clear { kt, law } => kt * law.relative(cos),
            _ => Rgb::ZERO,
        }
    }

    /// The largest transmittance of a channel (`max_c k_t`), 0 for opaque panes.
    pub fn max_kt(&self) -> f64 {
        match self {
            Pane::Clear { kt, .. } | Pane::Diffusing { kt } => {
                kt.iter().copied().fold(0.0, f64::max)
            }
            Pane::Opaque => 0.0,
        }
    }
}

impl AngularLaw {
    /// `tau(theta) / tau(0)` for `cos = |cos theta|` in [0, 1].
    pub fn relative(&self, cos: f64) -> f64 {
        let c = cos.abs().min(1.0);
        match *self {
            AngularLaw::Fresnel { ior, g0 } => {
                if ior == 1.0 {
                    1.0
                } else {
                    slab_transmittance(c, ior) / g0
                }
            }
            AngularLaw::Cie171 => cie171_polynomial(c) / cie171_polynomial(1.0),
        }
    }
}

/// The unpolarised transmittance of a non-absorbing slab of index `n` in air at incidence
/// `cos theta = c`: per polarisation `(1 - R) / (1 + R)` with the Fresnel face reflectances
/// `R_s = ((c - n c_t) / (c + n c_t))^2`, `R_p = ((n c - c_t) / (n c + c_t))^2`,
/// `c_t = sqrt(1 - (1 - c^2) / n^2)` (Snell), averaged over s and p. 0 at grazing incidence.
pub fn slab_transmittance(c: f64, n: f64) -> f64 {
    let c = c.abs().min(1.0);
    if c <= 0.0 {
        return 0.0;
    }
    let ct = (1.0 - (1.0 - c * c) / (n * n)).max(0.0).sqrt();
    let rs = ((c - n * ct) / (c + n * ct)).powi(2);
    let rp = ((n * c - ct) / (n * c + ct)).powi(2);
    0.5 * ((1.0 - rs) / (1.0 + rs) + (1.0 - rp) / (1.0 + rp))
}

/// Tregenza & Sharples' clear-glass polynomial `P(c)` (module doc), clamped at 0.
pub fn cie171_polynomial(c: f64) -> f64 {
    let c = c.abs().min(1.0);
    let p = -0.028378
        + c * (3.156075 + c * (-3.058376 + c * (-1.428919 + c * (4.014235 + c * -1.775827))));
    p.max(0.0)
}

/// Each patch's pane, from its surface's material (`scene.material_of`).
pub fn patch_panes(scene: &crate::scene::Scene, mesh: &meshing::Mesh) -> Vec<Pane> {
    mesh.patches
        .iter()
        .map(|p| {
            let o = &scene.material_of(p.surface.0 as usize).optics;
            Pane::new(o.glazing, o.transmission, o.ior)
        })
        .collect()
}

/// The two faces of a diffusing pane's patch: `front` on the pane's surface, `back` the same
/// place on its back side ([`crate::scene::Scene::add_back_sides`]), and the pane's
/// transmittance `kt`. Each face passes `kt` times its irradiance on to the other as diffuse
/// exitance: `B_front = E + rho H_front + kt H_back`, `B_back = rho H_back + kt H_front`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaneFaces {
    pub front: u32,
    pub back: u32,
    pub kt: Rgb,
}

/// Every diffusing pane's patch pairs in `mesh` (made by [`crate::pipeline::mesh_surfaces_of`]:
/// a back side's patches follow its front's, one for one), in patch order of the fronts.
pub fn diffusing_faces(scene: &crate::scene::Scene, mesh: &meshing::Mesh) -> Vec<PaneFaces> {
    let mut out = Vec::new();
    for (b, surface) in scene.surfaces.iter().enumerate() {
        let Some(f) = surface.back_of else {
            continue;
        };
        let kt = scene.material_of(f).optics.transmission;
        let (fronts, backs) = (
            mesh.surface_patches[f].clone(),
            mesh.surface_patches[b].clone(),
        );
        debug_assert_eq!(fronts.len(), backs.len());
        out.extend(
            fronts
                .zip(backs)
                .map(|(front, back)| PaneFaces { front, back, kt }),
        );
    }
    out.sort_by_key(|p| p.front);
    out
}

/// The first surface of `scene` made of diffusing glazing that has no back side (a scene
/// whose materials changed after [`crate::scene::Scene::add_back_sides`] ran), if any.
pub fn missing_back_side(scene: &crate::scene::Scene) -> Option<&str> {
    (0..scene.surfaces.len())
        .find(|&s| {
            scene.surfaces[s].back_of.is_none()
                && scene.material_of(s).is_diffusing_pane()
                && scene.back_side(s).is_none()
        })
        .map(|s| scene.surfaces[s].name.as_str())
}

/// Each patch's pane for geometric view factors: diffusing panes keep their one-sided faces
/// (so a pane and its back side are seen from their own sides), everything else is opaque.
pub fn one_sided_panes(scene: &crate::scene::Scene, mesh: &meshing::Mesh) -> Vec<Pane> {
    patch_panes(scene, mesh)
        .into_iter()
        .map(|p| if p.is_diffusing() { p } else { Pane::Opaque })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slab_transmittance_at_normal_incidence_is_two_n_over_n_squared_plus_one() {
        // R = ((n-1)/(n+1))^2, (1-R)/(1+R) = 2n / (n^2 + 1).
        for n in [1.0, 1.33, 1.5, 2.4] {
            let g = slab_transmittance(1.0, n);
            let want = 2.0 * n / (n * n + 1.0);
            assert!((g - want).abs() < 1e-15, "{n}: {g} vs {want}");
        }
        // Brewster's angle: R_p = 0, so g = (1 + (1 - R_s)/(1 + R_s)) / 2.
        let n: f64 = 1.5;
        let theta_b = n.atan();
        let c = theta_b.cos();
        let ct = (1.0 - theta_b.sin().powi(2) / (n * n)).sqrt();
        let rs = ((c - n * ct) / (c + n * ct)).powi(2);
        let want = 0.5 * (1.0 + (1.0 - rs) / (1.0 + rs));
        assert!((slab_transmittance(c, n) - want).abs() < 1e-15);
        assert_eq!(slab_transmittance(0.0, n), 0.0);
        // Decreasing toward grazing incidence.
        let mut last = 1.0;
        for k in 0..=90 {
            let g = slab_transmittance((f64::from(k) * std::f64::consts::PI / 180.0).cos(), n);
            assert!(g <= last + 1e-15);
            last = g;
        }
    }

    #[test]
    fn panes_scale_to_their_normal_transmittance() {
        let kt = Rgb::splat(0.8);
        let clear = Pane::new(GlazingKind::Clear, kt, 1.5);
        assert!((clear.tau(1.0)[0] - 0.8).abs() < 1e-15);
        assert!(clear.tau(0.5)[0] < 0.8 && clear.tau(0.0)[0] == 0.0);
        let window = Pane::new(GlazingKind::Clear, kt, 1.0);
        assert_eq!(window.tau(0.1), kt);
        let cie = Pane::new(GlazingKind::Cie171, kt, 1.5);
        assert!((cie.tau(1.0)[0] - 0.8).abs() < 1e-15);
        assert!((cie171_polynomial(1.0) - 0.87881).abs() < 1e-12);
        assert_eq!(Pane::new(GlazingKind::Clear, Rgb::ZERO, 1.5), Pane::Opaque);
        assert!(!Pane::new(GlazingKind::Diffusing, kt, 1.5).is_clear());
        assert_eq!(Pane::new(GlazingKind::Opaque, kt, 1.5), Pane::Opaque);
        for name in GlazingKind::NAMES {
            assert_eq!(GlazingKind::parse(name).map(GlazingKind::name), Some(name));
        }
    }
}
