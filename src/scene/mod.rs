//! Scenes: materials and surfaces, loaded from a JSON scene file or an OBJ/MTL pair, and the
//! built-in Cornell box.
//!
//! Loading validates everything a later stage relies on (finite coordinates, planar simple
//! faces, reflectance in [0, 1), emission >= 0) and names the file, line and surface in every
//! error. Nothing here panics on bad input; recoverable oddities land in [`Scene::warnings`].
//!
//! # JSON scene format, version 1 (a public contract: only additions, never changes)
//!
//! ```json
//! {
//!   "version": 1,
//!   "name": "two_plates",
//!   "materials": {
//!     "white": {"reflectance": [0.75, 0.75, 0.75]},
//!     "lamp":  {"reflectance": [0.0, 0.0, 0.0], "emission": [3.14159, 3.14159, 3.14159]},
//!     "glass": {"reflectance": [0, 0, 0], "mirror": 0.05, "transmission": 0.9, "ior": 1.5},
//!     "shiny": {"reflectance": [0.5, 0.1, 0.1], "specular": 0.3, "shininess": 60}
//!   },
//!   "surfaces": [
//!     {"name": "floor", "material": "white", "polygon": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]},
//!     {"name": "steps", "material": "white", "faces": [[[0,0,0],[1,0,0],[1,0,1]]]},
//!     {"name": "blocks", "obj": "blocks.obj"},
//!     {"name": "ball", "material": "glass", "sphere": {"center": [0.5, 0.5, 0.2], "radius": 0.1}}
//!   ],
//!   "lights": [{"position": [0.5, 0.5, 0.9], "intensity": [2, 2, 2]}],
//!   "meshing": {"max_edge": 0.05}
//! }
//! ```
//!
//! | key | meaning | default |
//! |---|---|---|
//! | `version` | must be 1 | 1 |
//! | `name` | scene name | file stem |
//! | `units` | `"radiometric"` (W/m², W/sr, W) or `"photometric"` (lm/m² exitance, cd, lx, lm; [`luminaire`]) | `"radiometric"` |
//! | `materials.<m>.reflectance` | diffuse rho (k_d), a number (grey) or `[r, g, b]`, each in [0, 1) | required |
//! | `materials.<m>.emission` | exitance E per channel, W/m^2 (photometric: lm/m^2), >= 0 | `[0, 0, 0]` |
//! | `materials.<m>.mirror` | mirror reflectance k_r, a number or `[r, g, b]`, in [0, 1] (second pass only) | 0 |
//! | `materials.<m>.transmission` | transmittance k_t at normal incidence, a number or `[r, g, b]`, in [0, 1]: glass in renders (second pass) and, unless `glazing` is `"opaque"`, in transport (radiosity pass, first shot, gather; [`crate::glazing`]); grey for clear kinds | 0 |
//! | `materials.<m>.ior` | index of refraction behind the front side (renders), and of the clear pane's slab (Fresnel transmittance), finite and >= 1 | 1.5 |
//! | `materials.<m>.glazing` | how `transmission` passes light in transport: `"clear"` (Fresnel slab of index `ior`, see-through), `"cie171"` (the CIE 171 / Tregenza & Sharples clear-glass polynomial, see-through), `"diffusing"` (a two-sided Lambertian transmitter: each face passes `transmission` of its irradiance on to the other as diffuse exitance; the surface gets a back side `"NAME (back)"`, [`Scene::add_back_sides`]; may be tinted), `"opaque"` (render only) | `"clear"` |
//! | `materials.<m>.specular` | highlight coefficient k_s of point lights, a number or `[r, g, b]`, in [0, 1] | 0 |
//! | `materials.<m>.shininess` | highlight exponent n_s, in [0, 1e5] | 32 |
//! | `surfaces[].name` | unique surface name | required |
//! | `surfaces[].material` | a key of `materials`; required for `polygon`/`faces`/`sphere`, overrides the MTL for `obj` | none |
//! | `surfaces[].polygon` | one planar simple polygon, counter-clockwise seen from the front | — |
//! | `surfaces[].faces` | several such polygons forming one surface | — |
//! | `surfaces[].obj` | OBJ path relative to the JSON file; all its faces form this surface | — |
//! | `surfaces[].group` | the lighting group of the surface's emission (batch light scenes, `crate::batch`) | none |
//! | `surfaces[].sphere` | `{"center", "radius", "segments"}`: an analytic sphere for rays, tessellated (`segments` around, even, 4..=1024; `segments^2 / 2` faces, at most [`MAX_SPHERE_FACES`] for all spheres of a scene) for the radiosity pass | segments 32 |
//! | `lights[]` | point lights `{"position", "intensity", "distribution", "aim"}`, intensity W/sr (photometric: cd) per channel (a number or `[r, g, b]`), >= 0; `distribution` `"isotropic"` (default) or `"cosine"` (`I cos(theta)` about the unit-length-normalised `aim`, required for it), `group` (its lighting group, `crate::batch`) | none |
//! | `luminaires[]` | photometric scenes: `{"name", "file" (.ies or .ldt, relative to the scene file), "position", "nadir" ([0,0,-1]), "c0" ([1,0,0]), "multiplier" (1), "flux" (lm, rescales the file), "maintenance_factor" (1), "group", "near_field" (false, true or n), "size" ([length, width] m), "color" ([1,1,1], normalised to luminance 1), "tilt" (degrees, for TILT tables)}`; see [`luminaire`] | none |
//! | `sun` | a directional source at infinity: `{"direction" (the way the light travels), "illuminance" (E_n on a plane perpendicular to the rays, W/m² or lx, a number or [r, g, b])}`, or `{"latitude", "longitude", "date": "YYYY-MM-DD", "time": "HH:MM[:SS]", "utc_offset" (hours), "illuminance"}` with optional `elevation`, `pressure`, `temperature`, `delta_t`, `north` ([0,1,0]), `up` ([0,0,1]) (NREL SPA, Reda & Andreas 2004); see [`sun`]. Below the horizon: a warning, and the sun is off | none |
//! | `sky` | a sky at infinity with a ground outside the model: `{"type": 1-15 | "overcast" | "uniform", "zenith_luminance" or "horizontal_illuminance" (a number or [r, g, b]), "sun_altitude", "sun_azimuth" (types that need the sun, without a scene `sun`), "ground_reflectance" (0.2), "up", "north", "patch_rays" (256)}`; see [`sky`] | none |
//! | `meshing.max_edge` | longest patch edge, scene units, finite and > 0 | none (caller decides) |
//! | `camera.position` | eye point, scene units | required in `camera` |
//! | `camera.look_at` | point the view centre passes through | required in `camera` |
//! | `camera.up` | up direction (not parallel to the view direction) | `[0, 1, 0]` |
//! | `camera.fov_deg` | vertical field of view, degrees, in (0, 180) | 40 |
//! | `camera.width`, `camera.height` | image size in pixels, each in 1..=16384 | 512, 512 |
//! | `spheres[]` | render-only spheres `{"center", "radius", "mirror", "transmission", "ior", "specular", "shininess"}` (no diffuse part) | none |
//! | `length_unit` | the unit of coordinates: `m`, `cm`, `mm`, `ft`, `in` (used by automatic grid spacing) | `m` |
//! | `calculations[]` | virtual receivers (`crate::calc`): `{"name", "points": [{"position", "normal"}]}` or `{"name", "grid": {"polygon", "spacing": L or "auto", "border"}}`, with optional `two_sided`, `target: {"avg", "min", "u0"}`, `maintenance_factor` in (0, 1]; at most `calc::MAX_POINTS` points each and `calc::MAX_SCENE_POINTS` together | none |
//!
//! Per channel, `reflectance + mirror + transmission <= 1` is checked at load ([`Optics`]);
//! the radiosity pass sees `reflectance` and, for glazing, `transmission` (clear panes are
//! see-through with `tau(theta)`, [`crate::glazing`]; mirrors are diffuse there). Point lights light the radiosity pass as a first shot (`crate::light`) and make
//! highlights in renders. Without `camera` the renderer picks a view of the whole scene (see
//! `render::Camera::auto`). `spheres` are read and validated with the rest of the file into
//! [`Scene::spheres`] (the radiosity pass does not see them; they shadow point lights in gather
//! renders).
//!
//! Each surface has exactly one of `polygon`, `faces`, `obj`, `sphere`. Unknown keys are errors
//! naming the key. For `obj` without `material`, the OBJ's MTL materials are used; if its faces
//! use several, the surface is split into one surface per material, named
//! `"<surface>/<mtl name>"` in order of first use. OBJ rules (groups, default material, skipped
//! zero-area faces, `vn` normals for Phong shading, MTL `Ks`/`Ns` as `specular`/`shininess`) are
//! in the `obj` module doc; loading an `.obj` directly makes one surface per `g`/`o` group.
//!
//! Bad faces in JSON are errors; zero-area faces in OBJ files are skipped with a warning
//! (exporters emit them routinely). The errors are the variants of [`SceneError`].

mod error;
mod json;
pub mod luminaire;
mod obj;
pub mod sky;
pub mod spa;
pub mod sun;

pub use error::SceneError;
pub use luminaire::{Luminaire, Units};
pub use sky::{Sky, SkyKind};
pub use sun::Sun;

use std::path::{Path, PathBuf};

use meshing::Polygon;

use crate::color::Rgb;
use crate::glazing::GlazingKind;

/// A material: the diffuse part the radiosity pass solves for, and the view-dependent
/// [`Optics`] the ray-traced second pass adds.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Diffuse reflectance rho (k_d) per channel, each in [0, 1).
    pub reflectance: Rgb,
    /// Emitted radiant exitance E per channel, W/m^2 (radiance L = E / pi), each >= 0.
    pub emission: Rgb,
    /// Mirror, transmission and highlight terms (none for a purely diffuse material).
    pub optics: Optics,
}

impl Material {
    /// Whether this is diffusing glazing in transport (`glazing` diffusing, `transmission` >
    /// 0): a two-sided Lambertian transmitter ([`crate::glazing`]).
    pub fn is_diffusing_pane(&self) -> bool {
        self.optics.glazing == GlazingKind::Diffusing && !self.optics.transmission.is_black()
    }

    /// A purely diffuse material.
    pub fn diffuse(name: impl Into<String>, reflectance: Rgb, emission: Rgb) -> Material {
        Material {
            name: name.into(),
            reflectance,
            emission,
            optics: Optics::default(),
        }
    }
}

/// The view-dependent terms of a material, seen only by the ray-traced second pass of the
/// two-pass method (Wallace, Cohen & Greenberg 1987): the radiosity pass treats every surface
/// as diffuse with `reflectance` and opaque, so light that a mirror or a window would redirect
/// is absent from the solution (no caustics, no light through glass).
///
/// Radiance leaving a front-side hit toward the eye: `L = L_d + k_r L(R) + k_t L(T) + L_s`,
/// `R = u - 2 (u.N) N`, `T` by Snell's law, `L_s` the highlight of each point light (see
/// `render::shade`). `k_d + k_r + k_t <= 1` per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Optics {
    /// Mirror reflectance k_r per channel (`mirror`), >= 0.
    pub mirror: Rgb,
    /// Transmittance k_t per channel (`transmission`), >= 0.
    pub transmission: Rgb,
    /// Index of refraction behind the front side (`ior`), finite and >= 1: a transmissive
    /// surface is the boundary of a medium on its back side (model a glass solid as a closed
    /// outward-facing surface; `ior` 1 makes a see-through window).
    pub ior: f64,
    /// Highlight coefficient k_s per channel (`specular`), in [0, 1].
    pub specular: Rgb,
    /// Highlight exponent n_s (`shininess`), in [0, MAX_SHININESS].
    pub shininess: f64,
    /// How `transmission` passes light in the radiosity pass (`glazing`, [`crate::glazing`]).
    pub glazing: GlazingKind,
}

/// Index of refraction when none is given (materials, spheres, `--sphere`): glass.
pub const DEFAULT_IOR: f64 = 1.5;

/// Largest highlight exponent a material may ask for.
pub const MAX_SHININESS: f64 = 1e5;

impl Default for Optics {
    fn default() -> Self {
        Optics {
            mirror: Rgb::BLACK,
            transmission: Rgb::BLACK,
            ior: DEFAULT_IOR,
            specular: Rgb::BLACK,
            shininess: 32.0,
            glazing: GlazingKind::Clear,
        }
    }
}

impl Optics {
    /// Whether a ray hitting this material spawns a reflected or transmitted ray.
    pub fn is_specular(&self) -> bool {
        !(self.mirror.is_black() && self.specular_transmission().is_black())
    }

    /// The transmittance the renderer's second pass refracts through: `transmission`, except
    /// for diffusing glazing, which scatters what it passes on diffusely (the radiosity of the
    /// pane's far side carries it, [`crate::glazing`]) and is black here.
    pub fn specular_transmission(&self) -> Rgb {
        if self.glazing == GlazingKind::Diffusing {
            Rgb::BLACK
        } else {
            self.transmission
        }
    }

    /// Whether point lights make highlights on it.
    pub fn has_highlight(&self) -> bool {
        !self.specular.is_black()
    }

    /// Why these terms are unusable beside diffuse reflectance `kd`, or None.
    pub fn problem(&self, kd: Rgb) -> Option<String> {
        let ok = |c: Rgb, hi: f64| c.iter().all(|v| (0.0..=hi).contains(v));
        if !ok(self.mirror, 1.0) || !ok(self.transmission, 1.0) {
            return Some(format!(
                "mirror {:?} and transmission {:?} must be in [0, 1] per channel",
                self.mirror.0, self.transmission.0
            ));
        }
        for c in 0..3 {
            let sum = kd[c] + self.mirror[c] + self.transmission[c];
            if sum > 1.0 + 1e-12 {
                return Some(format!(
                    "reflectance + mirror + transmission is {sum} in channel {c} (k_d {} + k_r {} + k_t {}); \
                     it must not exceed 1",
                    kd[c], self.mirror[c], self.transmission[c]
                ));
            }
        }
        if !(self.ior.is_finite() && self.ior >= 1.0) {
            return Some(format!("ior {} must be finite and >= 1", self.ior));
        }
        let t = self.transmission;
        if matches!(self.glazing, GlazingKind::Clear | GlazingKind::Cie171)
            && !(t[0] == t[1] && t[1] == t[2])
        {
            return Some(format!(
                "transmission {:?} of clear glazing (glazing \"{}\") must be grey (the same in every \
                 channel): the radiosity pass's form factors carry one transmittance; use \
                 \"glazing\": \"opaque\" for render-only tinted glass",
                t.0,
                self.glazing.name()
            ));
        }
        if !ok(self.specular, 1.0) {
            return Some(format!(
                "specular {:?} must be in [0, 1] per channel",
                self.specular.0
            ));
        }
        if !(0.0..=MAX_SHININESS).contains(&self.shininess) {
            return Some(format!(
                "shininess {} must be in [0, {MAX_SHININESS}]",
                self.shininess
            ));
        }
        None
    }
}

/// A render-only specular sphere (scene key `spheres`, `--sphere`, `--sphereflake`): no diffuse
/// part, grey [`Optics`] with `k_r + k_t <= 1`; traced by `render::whitted`, not part of the
/// radiosity pass.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpecularSphere {
    pub sphere: crate::trace::Sphere,
    pub optics: Optics,
}

impl SpecularSphere {
    /// A sphere with mirror `k_r`, transmission `k_t` and index `ior`, without highlights.
    pub fn new(
        sphere: crate::trace::Sphere,
        mirror: f64,
        transmission: f64,
        ior: f64,
    ) -> SpecularSphere {
        SpecularSphere {
            sphere,
            optics: Optics {
                mirror: Rgb::splat(mirror),
                transmission: Rgb::splat(transmission),
                ior,
                ..Optics::default()
            },
        }
    }

    /// Checks the sphere as the `index`-th of a list.
    ///
    /// # Errors
    /// [`SpecularError`] naming the value at fault.
    pub fn check(&self, index: usize) -> Result<(), SpecularError> {
        let (s, o) = (&self.sphere, &self.optics);
        if !(s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0) {
            return Err(SpecularError::Geometry {
                index,
                radius: s.radius,
            });
        }
        for c in 0..3 {
            let (kr, kt) = (o.mirror[c], o.transmission[c]);
            if !(kr >= 0.0 && kt >= 0.0 && kr + kt <= 1.0) {
                return Err(SpecularError::Coefficients {
                    index,
                    mirror: kr,
                    transmission: kt,
                });
            }
        }
        if !(o.ior.is_finite() && o.ior >= 1.0) {
            return Err(SpecularError::Ior { index, ior: o.ior });
        }
        for c in 0..3 {
            if !((0.0..=1.0).contains(&o.specular[c])
                && (0.0..=MAX_SHININESS).contains(&o.shininess))
            {
                return Err(SpecularError::Highlight {
                    index,
                    specular: o.specular[c],
                    shininess: o.shininess,
                });
            }
        }
        Ok(())
    }
}

/// Why a specular sphere is invalid.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SpecularError {
    #[error("sphere {index}: radius {radius} must be finite and > 0, centre finite")]
    Geometry { index: usize, radius: f64 },
    #[error("sphere {index}: mirror {mirror} and transmission {transmission} must be >= 0 with a sum <= 1")]
    Coefficients {
        index: usize,
        mirror: f64,
        transmission: f64,
    },
    #[error("sphere {index}: ior {ior} must be finite and >= 1")]
    Ior { index: usize, ior: f64 },
    #[error("sphere {index}: specular {specular} must be in [0, 1] and shininess {shininess} in [0, {max}]", max = MAX_SHININESS)]
    Highlight {
        index: usize,
        specular: f64,
        shininess: f64,
    },
}

/// A point light (scene key `lights`): radiant intensity `I` per channel, W/sr, so the
/// irradiance at distance `r` on a surface tilted by `theta` is `I(w) cos(theta) / r^2`, with
/// `I(w) = I` for an isotropic light and `I(w) = I max(0, w . aim)` for a cosine (Lambertian)
/// point source aimed along `aim` (CIE 171:2006 case 5.2). It lights the radiosity pass as a
/// first shot (`crate::light`) and makes highlights in renders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointLight {
    pub position: glam::DVec3,
    /// Radiant intensity per channel, W/sr, each finite and >= 0 (the peak, along `aim`, for
    /// a cosine source).
    pub intensity: Rgb,
    /// The unit axis of a cosine distribution; None for an isotropic light.
    pub aim: Option<glam::DVec3>,
}

impl PointLight {
    /// An isotropic light.
    pub fn isotropic(position: glam::DVec3, intensity: Rgb) -> PointLight {
        PointLight {
            position,
            intensity,
            aim: None,
        }
    }

    /// Why this light is unusable, or None.
    pub fn problem(&self) -> Option<String> {
        if !self.position.is_finite() {
            return Some("position must be finite".into());
        }
        if !self.intensity.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return Some(format!(
                "intensity {:?} must be finite and >= 0 per channel",
                self.intensity.0
            ));
        }
        if self.intensity.iter().any(|v| *v > MAX_EMISSION) {
            return Some(format!(
                "intensity {:?} exceeds {MAX_EMISSION:e} per channel: the solve would overflow \
                 f64; give it in a larger unit",
                self.intensity.0
            ));
        }
        if let Some(a) = self.aim {
            if !(a.is_finite() && (a.length() - 1.0).abs() < 1e-9) {
                return Some(format!("aim {a} must be a finite unit vector"));
            }
        }
        None
    }

    /// The fraction of the peak intensity radiated along unit direction `w`: 1 for an
    /// isotropic light, `max(0, w . aim)` for a cosine source.
    pub fn distribution(&self, w: glam::DVec3) -> f64 {
        match self.aim {
            None => 1.0,
            Some(a) => w.dot(a).max(0.0),
        }
    }

    /// Total radiant power per channel, W: `4 pi I` (isotropic) or `pi I` (cosine).
    pub fn power(&self) -> Rgb {
        let solid = match self.aim {
            None => 4.0 * std::f64::consts::PI,
            Some(_) => std::f64::consts::PI,
        };
        self.intensity * solid
    }
}

/// A named surface: planar faces sharing one material.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    pub name: String,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// Validated faces, counter-clockwise seen from the front.
    pub faces: Vec<Polygon>,
    /// Per-corner shading normals of each face (OBJ `vn`): empty, or one entry per face, None
    /// for a face without them. Unit length.
    pub normals: Vec<Option<Vec<glam::DVec3>>>,
    /// The analytic sphere these faces tessellate (scene key `sphere`): the renderer's rays
    /// meet the sphere itself, the radiosity pass its tessellation.
    pub sphere: Option<crate::trace::Sphere>,
    /// Set on the back side of a diffusing pane ([`Scene::add_back_sides`]): the index of the
    /// front surface it mirrors. Its patches are the front's patches reversed (made after
    /// imprinting, which never sees this surface), with the front's material and no emission.
    pub back_of: Option<usize>,
}

impl Surface {
    /// A surface of plain faces (no normals, no sphere).
    pub fn new(name: impl Into<String>, material: usize, faces: Vec<Polygon>) -> Surface {
        Surface {
            name: name.into(),
            material,
            faces,
            normals: Vec::new(),
            sphere: None,
            back_of: None,
        }
    }
}

/// A pinhole camera from the scene file: validated (finite, distinct position and look-at, up
/// not parallel to the view direction, field of view in (0, 180) degrees, size 1..=16384).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraSpec {
    pub position: glam::DVec3,
    pub look_at: glam::DVec3,
    pub up: glam::DVec3,
    /// Vertical field of view, degrees.
    pub fov_deg: f64,
    pub width: u32,
    pub height: u32,
}

/// Largest image side a scene file may ask for.
pub const MAX_IMAGE_SIDE: u32 = 16384;

/// Most faces the `sphere` surfaces of one scene may tessellate into together: one sphere at
/// the largest `segments` (1024 around, 512 bands), or 1024 at the default 32 (a scene file
/// of a few hundred bytes must not allocate gigabytes; no more patches than this fit the
/// default patch budget of the command line anyway).
pub const MAX_SPHERE_FACES: usize = 524_288;

impl CameraSpec {
    /// Why this camera is unusable, or None.
    pub fn problem(&self) -> Option<String> {
        let finite = [self.position, self.look_at, self.up]
            .iter()
            .all(|v| v.is_finite());
        if !finite || !self.fov_deg.is_finite() {
            return Some("position, look_at, up and fov_deg must be finite".into());
        }
        let dir = self.look_at - self.position;
        if dir.length() == 0.0 {
            return Some("position and look_at coincide".into());
        }
        if self.up.cross(dir).length() <= 1e-12 * self.up.length() * dir.length() {
            return Some("up is zero or parallel to the view direction".into());
        }
        if !(self.fov_deg > 0.0 && self.fov_deg < 180.0) {
            return Some(format!("fov_deg {} must lie in (0, 180)", self.fov_deg));
        }
        if !(1..=MAX_IMAGE_SIDE).contains(&self.width)
            || !(1..=MAX_IMAGE_SIDE).contains(&self.height)
        {
            return Some(format!(
                "image size {}x{} must be within 1..={MAX_IMAGE_SIDE} per side",
                self.width, self.height
            ));
        }
        None
    }
}

/// Lighting groups (the "light scenes" of batch runs, `crate::batch`): the group of each point
/// light and of each surface's emission, None for a source in no group. Either vector may be
/// shorter than `lights` or `surfaces` (built-in and OBJ scenes have none): a missing entry is
/// None.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SourceGroups {
    /// Per [`Scene::lights`] entry.
    pub lights: Vec<Option<String>>,
    /// Per [`Scene::surfaces`] entry.
    pub surfaces: Vec<Option<String>>,
}

impl SourceGroups {
    /// The group of point light `i`.
    pub fn light(&self, i: usize) -> Option<&str> {
        self.lights.get(i).and_then(|g| g.as_deref())
    }

    /// The group of surface `i`'s emission.
    pub fn surface(&self, i: usize) -> Option<&str> {
        self.surfaces.get(i).and_then(|g| g.as_deref())
    }
}

/// Longest lighting-group name.
pub const MAX_GROUP_NAME: usize = 128;

/// A `group` value checked: non-empty, at most [`MAX_GROUP_NAME`] characters, no control
/// characters (it names folders and CSV columns of batch runs).
pub(crate) fn check_group(path: &Path, owner: &str, group: &str) -> Result<String, SceneError> {
    let reason = if group.trim().is_empty() {
        Some("is empty")
    } else if group.chars().count() > MAX_GROUP_NAME {
        Some("is longer than 128 characters")
    } else if group.chars().any(char::is_control) {
        Some("holds a control character")
    } else {
        None
    };
    match reason {
        Some(r) => Err(SceneError::InvalidGroup {
            path: path.to_path_buf(),
            owner: owner.to_string(),
            group: group.to_string(),
            reason: r.to_string(),
        }),
        None => Ok(group.to_string()),
    }
}

/// A loaded, validated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub name: String,
    pub materials: Vec<Material>,
    pub surfaces: Vec<Surface>,
    /// `meshing.max_edge` from the scene file, in scene units, if it gives one.
    pub max_edge: Option<f64>,
    /// The `camera` of the scene file, if it gives one (validated).
    pub camera: Option<CameraSpec>,
    /// Point lights (scene key `lights`), validated; intensities per scene unit² (divided by
    /// `metres_per_unit^2` in photometric scenes, so `I / r^2` is lx).
    pub lights: Vec<PointLight>,
    /// Luminaires (scene key `luminaires`, photometric scenes only), validated.
    pub luminaires: Vec<Luminaire>,
    /// The sun (scene key `sun`, [`sun`]), validated; present but off ([`Sun::is_lit`]) when
    /// below the horizon.
    pub sun: Option<Sun>,
    /// The sky (scene key `sky`, [`sky`]), validated.
    pub sky: Option<Sky>,
    /// The system of units (scene key `units`).
    pub units: Units,
    /// Render-only specular spheres (scene key `spheres`, JSON only), validated.
    pub spheres: Vec<SpecularSphere>,
    /// Metres per scene unit (scene key `length_unit`; 1 when not given).
    pub metres_per_unit: f64,
    /// The scene key `length_unit` as given (None when the file does not say).
    pub length_unit: Option<String>,
    /// Calculation points and grids (scene key `calculations`, JSON only), validated.
    pub calculations: Vec<crate::calc::Calculation>,
    /// The lighting groups of point lights and emitting surfaces (scene keys `lights[].group`,
    /// `surfaces[].group`; luminaires carry theirs in [`Luminaire::group`]).
    pub groups: SourceGroups,
    /// The file it was loaded from (None for the built-in scene).
    pub source: Option<PathBuf>,
    /// Recoverable oddities met while loading (skipped zero-area OBJ faces, ignored OBJ
    /// statements, default materials, unused materials), each naming file and line.
    pub warnings: Vec<String>,
}

impl Scene {
    /// A scene of `materials` and `surfaces` and nothing else (no camera, lights, spheres or
    /// calculations; metres; no source file, no warnings).
    ///
    /// Diffusing panes get their back sides ([`Scene::add_back_sides`]).
    pub fn new(name: impl Into<String>, materials: Vec<Material>, surfaces: Vec<Surface>) -> Scene {
        let mut scene = Scene {
            name: name.into(),
            materials,
            surfaces,
            max_edge: None,
            camera: None,
            lights: Vec::new(),
            luminaires: Vec::new(),
            sun: None,
            sky: None,
            units: Units::Radiometric,
            spheres: Vec::new(),
            metres_per_unit: 1.0,
            length_unit: None,
            calculations: Vec::new(),
            groups: SourceGroups::default(),
            source: None,
            warnings: Vec::new(),
        };
        scene.add_back_sides();
        scene
    }

    /// The material of surface `s`.
    pub fn material_of(&self, s: usize) -> &Material {
        &self.materials[self.surfaces[s].material]
    }

    /// Appends the back side of every surface whose material is diffusing glazing in
    /// transport ([`crate::glazing::GlazingKind::Diffusing`] with `transmission` > 0) and has
    /// none yet: a surface named `"NAME (back)"` (or `"NAME (back 2)"`, ... when taken) with
    /// [`Surface::back_of`] set, the front's material and faces reversed. A diffusing pane is
    /// a sheet with two faces, each reflecting `reflectance` and passing `transmission` of its
    /// irradiance on to the other ([`crate::glazing`]); every other surface has one face and a
    /// black back. The loaders call it, and so does [`Scene::new`]; call it again after
    /// changing materials. Back sides always follow the surfaces they mirror.
    pub fn add_back_sides(&mut self) {
        let fronts: Vec<usize> = (0..self.surfaces.len())
            .filter(|&s| {
                let surface = &self.surfaces[s];
                surface.back_of.is_none()
                    && self.material_of(s).is_diffusing_pane()
                    && !self.surfaces.iter().any(|b| b.back_of == Some(s))
            })
            .collect();
        for s in fronts {
            let front = &self.surfaces[s];
            let mut name = format!("{} (back)", front.name);
            let mut k = 2;
            while self.surfaces.iter().any(|o| o.name == name) {
                name = format!("{} (back {k})", front.name);
                k += 1;
            }
            let faces = front.faces.iter().map(Polygon::reversed).collect();
            let mut back = Surface::new(name, front.material, faces);
            back.back_of = Some(s);
            self.surfaces.push(back);
        }
    }

    /// The back side of surface `s` ([`Scene::add_back_sides`]), if it has one.
    pub fn back_side(&self, s: usize) -> Option<usize> {
        self.surfaces.iter().position(|b| b.back_of == Some(s))
    }
}

/// Metres per unit for the scene key `length_unit`: `m`, `cm`, `mm`, `ft`, `in`.
pub fn metres_per_unit(unit: &str) -> Option<f64> {
    Some(match unit {
        "m" => 1.0,
        "cm" => 0.01,
        "mm" => 0.001,
        "ft" => 0.3048,
        "in" => 0.0254,
        _ => return None,
    })
}

/// Checks a material: reflectance finite and in [0, 1), emission finite and >= 0, per channel.
/// `kd_line`/`ke_line` locate the values in `path` when known (MTL files).
fn check_material(
    path: &Path,
    kd_line: Option<usize>,
    ke_line: Option<usize>,
    m: &Material,
) -> Result<(), SceneError> {
    if !m.reflectance.iter().all(|r| (0.0..1.0).contains(r)) {
        return Err(SceneError::InvalidReflectance {
            path: path.to_path_buf(),
            line: kd_line,
            material: m.name.clone(),
            reflectance: m.reflectance,
        });
    }
    if !m.emission.iter().all(|e| e.is_finite() && *e >= 0.0) {
        return Err(SceneError::InvalidEmission {
            path: path.to_path_buf(),
            line: ke_line,
            material: m.name.clone(),
            emission: m.emission,
        });
    }
    if m.emission.iter().any(|e| *e > MAX_EMISSION) {
        return Err(SceneError::EmissionTooLarge {
            path: path.to_path_buf(),
            line: ke_line,
            material: m.name.clone(),
            emission: m.emission,
            limit: MAX_EMISSION,
        });
    }
    Ok(())
}

/// Whether `faces` close up: every edge (by exact end points) is shared by exactly two faces.
fn is_closed(faces: &[Polygon]) -> bool {
    let key = |v: glam::DVec3| v.to_array().map(f64::to_bits);
    let mut edges: std::collections::HashMap<([u64; 3], [u64; 3]), u32> =
        std::collections::HashMap::new();
    for f in faces {
        let v = f.vertices();
        for k in 0..v.len() {
            let (a, b) = (key(v[k]), key(v[(k + 1) % v.len()]));
            *edges
                .entry(if a < b { (a, b) } else { (b, a) })
                .or_default() += 1;
        }
    }
    !edges.is_empty() && edges.values().all(|&n| n == 2)
}

/// Warns about refracting (`ior` other than 1) transmissive materials whose surfaces (spheres
/// aside) do not close up together: a ray entering one never meets the back side that would
/// let it out (see [`Optics`]).
fn optics_warnings(path: &Path, scene: &Scene) -> Vec<String> {
    let mut out = Vec::new();
    for (m, material) in scene.materials.iter().enumerate() {
        let o = &material.optics;
        if o.specular_transmission().is_black() || o.ior == 1.0 {
            continue;
        }
        let surfaces: Vec<&Surface> = scene
            .surfaces
            .iter()
            .filter(|s| s.material == m && s.sphere.is_none())
            .collect();
        if surfaces.is_empty() {
            continue;
        }
        let faces: Vec<Polygon> = surfaces.iter().flat_map(|s| s.faces.clone()).collect();
        if is_closed(&faces) {
            continue;
        }
        let names: Vec<String> = surfaces.iter().map(|s| format!("`{}`", s.name)).collect();
        out.push(format!(
            "{}: material `{}` is transmissive with ior {} but its surfaces ({}) do not close up: \
             rays refract into a medium they never leave; use ior 1 for a thin window, or a \
             closed outward-facing surface for a solid",
            path.display(),
            material.name,
            o.ior,
            names.join(", ")
        ));
    }
    out
}

/// Fails on the first vertex beyond the ray tracer's coordinate limit.
fn check_coordinates(path: &Path, surfaces: &[Surface]) -> Result<(), SceneError> {
    // Coordinates beyond the tracer's limit are refused by `Polygon::new` itself; here faces
    // are checked against the scene's own size: what the ray offsets can resolve.
    let (lo, hi) = surfaces
        .iter()
        .flat_map(|s| s.faces.iter().flat_map(|f| f.vertices()))
        .fold((glam::DVec3::MAX, glam::DVec3::MIN), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let scene = (hi - lo).length();
    for s in surfaces {
        for f in &s.faces {
            let ratio = f.diameter() / scene;
            if ratio < MIN_RELATIVE_SIZE {
                return Err(SceneError::TooSmallForScene {
                    path: path.to_path_buf(),
                    surface: s.name.clone(),
                    diameter: f.diameter(),
                    scene,
                    ratio,
                    limit: MIN_RELATIVE_SIZE,
                });
            }
        }
    }
    Ok(())
}

/// The largest emission (and point-light intensity) per channel: radiosity reaches
/// `E / (1 - rho)` (up to 1e3 E here), and its squared norms over millions of patches stay
/// far below f64's 1.8e308.
pub const MAX_EMISSION: f64 = 1e100;

/// The smallest face, as a share of the scene's bounding-box diagonal, that loading accepts:
/// ray origins are offset by a few 1e-14 of the scene's size.
pub const MIN_RELATIVE_SIZE: f64 = 1e-12;

/// Fails on the first surface name that occurs twice.
fn check_unique_names(path: &Path, surfaces: &[Surface]) -> Result<(), SceneError> {
    let mut seen = std::collections::HashSet::new();
    for s in surfaces {
        if !seen.insert(s.name.as_str()) {
            return Err(SceneError::DuplicateSurface {
                path: path.to_path_buf(),
                surface: s.name.clone(),
            });
        }
    }
    Ok(())
}

/// The JSON of the built-in Cornell box (`data/cornell_box.json`).
pub const CORNELL_BOX_JSON: &str = include_str!("../../data/cornell_box.json");

/// The built-in classic Cornell box (published geometry in millimetres, with both blocks).
pub fn cornell_box() -> Scene {
    json::parse_json_scene(
        CORNELL_BOX_JSON,
        Path::new("<built-in cornell_box.json>"),
        None,
    )
    .expect("the built-in Cornell box is valid (tested)")
}

/// Loads a scene from a `.json` scene file or an `.obj` file (by extension).
///
/// # Errors
/// [`SceneError`] naming the file, line/column and surface at fault.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    match path
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .as_deref()
    {
        Some("json") => json::load_json_scene(path),
        Some("obj") => obj::load_obj_scene(path),
        _ => Err(SceneError::UnknownFormat {
            path: path.to_path_buf(),
        }),
    }
}

/// Parses a JSON scene from `text`: `path` names it in errors, `dir` is the base of relative
/// `obj` and luminaire `file` paths (None: the current directory).
///
/// # Errors
/// [`SceneError`] as [`load`] gives for a file.
pub fn parse_json(text: &str, path: &Path, dir: Option<&Path>) -> Result<Scene, SceneError> {
    json::parse_json_scene(text, path, dir)
}

/// Parses an OBJ scene from `obj_text` as [`load`] reads an `.obj` file (one surface per
/// `g`/`o` group): `path` names it in errors and warnings, and `mtl` gives the text of each
/// `mtllib` file by its name as the OBJ writes it (relative to the OBJ file; None: missing,
/// which is an error naming the `mtllib` line).
///
/// # Errors
/// [`SceneError`] as [`load`] gives for a file.
pub fn parse_obj(
    obj_text: &str,
    path: &Path,
    mtl: &dyn Fn(&str) -> Option<String>,
) -> Result<Scene, SceneError> {
    let read = |name: &str| {
        mtl(name).ok_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::NotFound, "no MTL text of this name")
        })
    };
    obj::obj_scene(obj_text, path, &read)
}
