//! Light sources behind one small interface, [`LightSource`]: sample a point of the source,
//! give the irradiance arriving at a receiving point with its visibility, give the total power.
//! The final gather and the highlights (`render`), the first shot of the radiosity pass
//! ([`direct_irradiance`]) and the reference path tracer (`reference`) read light through it,
//! so a new kind of source is one new file here.
//!
//! - [`point`]: isotropic point lights (`I` W/sr at a point): `H = I cos(theta) / r^2` behind one
//!   shadow ray; the first shot of the radiosity pass.
//! - [`luminaire`]: luminaires from photometric files (a tabulated `I(w)` in cd at a point, or
//!   a grid of points over the opening in the near field): `E = I(w) cos(theta) / r^2` behind
//!   one shadow ray per point; their first shot takes the flux through each patch exactly.
//! - [`sun`]: the sun, a directional source at infinity (`E_n` normal illuminance along the
//!   direction `d` its light travels): `E = E_n max(0, n . (-d))` behind one shadow ray toward a
//!   target beyond the scene's bounding sphere along `-d`; its first shot takes the stratified
//!   visible fraction of each patch.
//! - [`emitter`]: the emitting patches of the mesh (Lambertian, constant exitance `E` per patch):
//!   `H = sum_S E_S F_S V_S` from exact point-to-polygon factors, with shadow rays spread over a
//!   surface's patches by those factors, or points sampled by power for next-event estimation.
//!
//! Visibility is the caller's: a source asks `visible(target)` for each shadow ray it wants and
//! gets its transmittance per channel (`Rgb`: 1 seen, 0 hidden, the product of `tau(theta)`
//! over the clear panes crossed, [`crate::trace::TraceMesh::transmittance`]), which it
//! multiplies into the light; so the caller decides what occludes (mesh, glazing, render-only
//! spheres) and may cache or count rays ([`seen`] turns a boolean answer into one). A
//! target on a patch (`Target::patch`) is a point of an emitting surface; a target off the mesh
//! is a point source, whose shadow feeler callers share between the gather and the highlights.
//! A source at infinity (the sun) is a point source too: its target is a point beyond the
//! scene's bounding sphere along the ray, so every segment test sees what the ray sees.
//!
//! [`Light`] is the closed set of kinds and [`sources`] the scene's sources in the order their
//! light adds up; the gather, the highlights and the first shot iterate it. A new kind of
//! source is one new file here, one [`Light`] variant and its line in [`sources`].

pub mod emitter;
pub mod luminaire;
pub mod point;
pub mod sky;
pub mod sun;
#[cfg(test)]
pub(crate) mod test_meshes;

use glam::{DVec2, DVec3};
use meshing::Mesh;

use crate::color::Rgb;
use crate::sampling::Pcg32;
use crate::scene::{Scene, Sun};
use crate::trace::TraceMesh;

pub use emitter::{emitting_patches, is_emitter, Emitters};
pub use luminaire::Luminaires;
pub use point::{
    direct_irradiance, patch_solid_angle, triangle_solid_angle, Arrival, DirectLight, PointLights,
    DEFAULT_LIGHT_SAMPLES,
};
pub use sky::SkyLight;
pub use sun::SunLight;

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
    pub value: Rgb,
    /// Variance of `value` (0 where it is exact).
    pub variance: Rgb,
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
    pub radiant: Rgb,
    /// The probability of the element times the area density of the point on it (1/m²), or
    /// the element's probability alone for a point light (a delta in position).
    pub pdf: f64,
}

/// A kind of light source. Required: [`LightSource::power`], [`LightSource::sample`] and
/// [`LightSource::add_irradiance`]; the rest has defaults.
pub trait LightSource {
    /// The power the source radiates, W per channel.
    fn power(&self) -> Rgb;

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
        visible: &mut dyn FnMut(&Target) -> Rgb,
        rng: &mut Pcg32,
        out: &mut Irradiance,
    );

    /// The irradiance the source alone gives receiver `at` ([`LightSource::add_irradiance`]).
    fn irradiance(
        &self,
        at: &Receiver,
        samples: u32,
        visible: &mut dyn FnMut(&Target) -> Rgb,
        rng: &mut Pcg32,
    ) -> Irradiance {
        let mut out = Irradiance::default();
        self.add_irradiance(at, samples, visible, rng, &mut out);
        out
    }

    /// A cheaper estimate of the same irradiance for receivers whose light is averaged over
    /// many of them (the second level of a near-field gather): by default
    /// [`LightSource::add_irradiance`]; a source whose exact part is costly per receiver (the
    /// emitters' point-to-polygon factors) samples points instead. Unbiased; its variance is
    /// added to `out`.
    fn add_sampled_irradiance(
        &self,
        at: &Receiver,
        samples: u32,
        visible: &mut dyn FnMut(&Target) -> Rgb,
        rng: &mut Pcg32,
        out: &mut Irradiance,
    ) {
        self.add_irradiance(at, samples, visible, rng, out)
    }

    /// Whether the source radiates nothing.
    fn is_dark(&self) -> bool {
        self.power().iter().all(|&p| p <= 0.0)
    }

    /// The direct irradiance the source gives every patch of `mesh` in the radiosity pass (its
    /// first shot), for a source whose light is not already part of the emission `E`; `None`
    /// for emitting surfaces, whose light the solve carries itself.
    fn first_shot(
        &self,
        _mesh: &Mesh,
        _trace: &TraceMesh,
        _samples: u32,
        _seed: u64,
    ) -> Option<DirectLight> {
        None
    }

    /// The directions light arrives from at `x` as from points (delta sources), for specular
    /// highlights; none for area sources (their highlights would need a glossy integral, which
    /// the two-pass model leaves out).
    fn arrivals(&self, _x: DVec3) -> Vec<Arrival> {
        Vec::new()
    }
}

/// The scene's bounds as sources at infinity see them: the centre `c` and radius `R` of a
/// sphere around the mesh and the render-only spheres, and the mesh's axis-aligned extents.
/// A shadow ray from `x` toward direction `w` at infinity ends at `x + L w`,
/// `L = |x - c| + 2 R` (at least 1), outside the sphere, so the segment meets exactly what
/// the ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Infinity {
    pub(crate) centre: DVec3,
    radius: f64,
    /// The mesh's axis-aligned bounding box extents `(Δx, Δy, Δz)`.
    extent: DVec3,
}

impl Infinity {
    /// The bounds of `mesh` and `spheres`.
    pub(crate) fn new(mesh: &Mesh, spheres: &[crate::scene::SpecularSphere]) -> Infinity {
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for v in &mesh.vertices {
            (lo, hi) = (lo.min(*v), hi.max(*v));
        }
        let extent = if lo.x <= hi.x { hi - lo } else { DVec3::ZERO };
        for s in spheres {
            let r = DVec3::splat(s.sphere.radius);
            (lo, hi) = (lo.min(s.sphere.center - r), hi.max(s.sphere.center + r));
        }
        let (centre, radius) = if lo.x <= hi.x {
            ((lo + hi) * 0.5, (hi - lo).length() * 0.5)
        } else {
            (DVec3::ZERO, 0.0)
        };
        Infinity {
            centre,
            radius,
            extent,
        }
    }

    /// The same bounds grown to enclose `spheres` as well.
    pub(crate) fn enclosing(&self, spheres: &[crate::scene::SpecularSphere]) -> Infinity {
        let r = DVec3::splat(self.radius);
        let (mut lo, mut hi) = (self.centre - r, self.centre + r);
        for s in spheres {
            let r = DVec3::splat(s.sphere.radius);
            (lo, hi) = (lo.min(s.sphere.center - r), hi.max(s.sphere.center + r));
        }
        Infinity {
            centre: (lo + hi) * 0.5,
            radius: (hi - lo).length() * 0.5,
            extent: self.extent,
        }
    }

    /// The point standing for direction `w` (unit) at infinity seen from `x`: `x + L w`.
    pub(crate) fn beyond(&self, x: DVec3, w: DVec3) -> DVec3 {
        x + w * ((x - self.centre).length() + 2.0 * self.radius).max(1.0)
    }

    /// The area of the mesh's bounding box projected along unit `d`:
    /// `|d_x| Δy Δz + |d_y| Δx Δz + |d_z| Δx Δy`.
    pub(crate) fn projected_area(&self, d: DVec3) -> f64 {
        let (d, e) = (d.abs(), self.extent);
        d.x * e.y * e.z + d.y * e.x * e.z + d.z * e.x * e.y
    }

    /// The mesh's bounding box faces as (outward unit normal, area).
    pub(crate) fn box_faces(&self) -> [(DVec3, f64); 6] {
        let e = self.extent;
        let (ax, ay, az) = (e.y * e.z, e.x * e.z, e.x * e.y);
        [
            (DVec3::X, ax),
            (-DVec3::X, ax),
            (DVec3::Y, ay),
            (-DVec3::Y, ay),
            (DVec3::Z, az),
            (-DVec3::Z, az),
        ]
    }
}

/// The closed set of light-source kinds; each variant is one file of this module. Targets off
/// the mesh (point sources) are keyed by their element index for the shadow feelers that the
/// renderer's gather and highlights share, so a second delta kind must number its elements
/// after the point lights'.
#[derive(Clone, Debug)]
pub enum Light<'a> {
    /// The emitting patches of the mesh ([`emitter`]).
    Emitters(Emitters),
    /// The scene's point lights ([`point`]).
    Points(PointLights<'a>),
    /// The scene's luminaires ([`luminaire`]); their point sources are numbered after the
    /// point lights.
    Luminaires(Luminaires<'a>),
    /// The sun ([`sun`]), a directional source at infinity; one delta element, numbered after
    /// the luminaires' points.
    Sun(SunLight),
    /// The sky ([`sky`]), a luminance distribution at infinity; its targets carry
    /// [`sky::SKY_ELEMENT`], not a delta index.
    Sky(SkyLight),
    /// The faces of diffusing panes as secondary sources of their solved radiosity less
    /// emission (calculation points only, [`pane_sources`]): a small bright pane lighting a
    /// room is sampled by its exact kernel instead of found by gather rays, which then count
    /// nothing where they meet it.
    Panes(Emitters),
}

/// `sources` with the faces of diffusing panes ([`crate::glazing::diffusing_faces`]) added as
/// a [`Light::Panes`] source of exitance `B - E` per face (`radiosity`, `emission` per patch):
/// for gathers at calculation points, which must then count nothing for rays meeting those
/// faces ([`Light::samples_radiosity_of`]). Unchanged without diffusing panes.
pub fn pane_sources<'a>(
    mut sources: Vec<Light<'a>>,
    faces: &[crate::glazing::PaneFaces],
    mesh: &Mesh,
    radiosity: &[Rgb],
    emission: &[Rgb],
) -> Vec<Light<'a>> {
    if faces.is_empty() {
        return sources;
    }
    let mut exitance = vec![Rgb::ZERO; mesh.patches.len()];
    for f in faces {
        for i in [f.front as usize, f.back as usize] {
            exitance[i] = Rgb::from_fn(|c| (radiosity[i][c] - emission[i][c]).max(0.0));
        }
    }
    let panes = Emitters::new(mesh, &exitance);
    if !panes.is_empty() {
        sources.push(Light::Panes(panes));
    }
    sources
}

/// The sources of a scene meshed into `mesh` with per-patch `emission`, in the order their
/// light adds up: the emitting surfaces, the point lights, the luminaires, the sun, the sky.
/// Kinds the scene does not have are left out, and so are a sun that is off ([`Sun::is_lit`])
/// and a dark sky.
pub fn sources<'a>(scene: &'a Scene, mesh: &Mesh, emission: &[Rgb]) -> Vec<Light<'a>> {
    let mut out = Vec::new();
    let emitters = Emitters::new(mesh, emission);
    if !emitters.is_empty() {
        out.push(Light::Emitters(emitters));
    }
    if !scene.lights.is_empty() {
        out.push(Light::Points(PointLights::new(&scene.lights)));
    }
    if !scene.luminaires.is_empty() {
        out.push(Light::Luminaires(Luminaires::new(
            &scene.luminaires,
            scene.lights.len(),
        )));
    }
    if let Some(sun) = scene.sun.as_ref().filter(|s| s.is_lit()) {
        let element = delta_sources(scene) - 1;
        out.push(Light::Sun(SunLight::new(
            sun,
            mesh,
            &scene.spheres,
            element,
        )));
    }
    if let Some(sky) = scene.sky.as_ref().filter(|s| s.is_lit()) {
        out.push(Light::Sky(SkyLight::new(sky, mesh, &scene.spheres)));
    }
    out
}

/// Adds the light of point sources seen from `at` (their [`Arrival`]s) to `out`:
/// `I cos(theta) / r^2` behind one shadow ray each, for every source that sends light toward
/// the receiver's front (exact: no variance). Shared by point lights and luminaires.
pub(crate) fn add_arrivals(
    arrivals: impl Iterator<Item = Arrival>,
    at: &Receiver,
    visible: &mut dyn FnMut(&Target) -> Rgb,
    out: &mut Irradiance,
) {
    for a in arrivals {
        let (d, r2) = (a.offset, a.distance_squared);
        let cos = at.normal.dot(d) / r2.sqrt();
        if cos.is_nan() || cos <= 0.0 || d.dot(at.geometric) <= 0.0 || a.intensity.is_black() {
            continue;
        }
        out.shadow_rays += 1;
        let target = Target {
            element: a.index,
            point: a.position,
            patch: None,
        };
        let seen = visible(&target);
        if !seen.is_black() {
            out.value += a.intensity * seen * (cos / r2);
        }
    }
}

/// The transmittance of a boolean shadow ray: 1 per channel when it is clear, 0 when blocked
/// (what a visibility callback without glazing returns).
pub fn seen(clear: bool) -> Rgb {
    if clear {
        Rgb::splat(1.0)
    } else {
        Rgb::ZERO
    }
}

/// The element `u` in [0, 1) picks in proportion to `weights` (>= 0), and its probability;
/// None when every weight is 0.
pub(crate) fn pick_by_weight(weights: &[f64], u: f64) -> Option<(usize, f64)> {
    let total: f64 = weights.iter().sum();
    if total.is_nan() || total <= 0.0 {
        return None;
    }
    let mut acc = 0.0;
    let mut pick = weights.len() - 1;
    for (k, w) in weights.iter().enumerate() {
        acc += w;
        if u * total < acc {
            pick = k;
            break;
        }
    }
    Some((pick, weights[pick] / total))
}

/// The number of delta sources of a scene: its point lights, then the point sources of its
/// luminaires, then its sun when it is lit; the shadow feelers of a hit are keyed
/// `0..delta_sources(scene)`.
pub fn delta_sources(scene: &Scene) -> usize {
    scene.lights.len()
        + scene
            .luminaires
            .iter()
            .map(|l| l.points.len())
            .sum::<usize>()
        + usize::from(scene.sun.as_ref().is_some_and(Sun::is_lit))
}

/// The first shot of every source that has one ([`LightSource::first_shot`]), summed per
/// patch (standard errors in quadrature); `None` when no source has one.
pub fn first_shot(
    sources: &[Light<'_>],
    mesh: &Mesh,
    trace: &TraceMesh,
    samples: u32,
    seed: u64,
) -> Option<DirectLight> {
    sources
        .iter()
        .filter_map(|s| s.first_shot(mesh, trace, samples, seed))
        .reduce(|a, b| a.plus(&b))
}

impl Light<'_> {
    /// Whether this source samples patch `patch`'s radiosity (less emission) directly, so a
    /// gather ray meeting it must count nothing ([`Light::Panes`]).
    pub fn samples_radiosity_of(&self, patch: u32) -> bool {
        matches!(self, Light::Panes(p) if p.pick_probability(patch) > 0.0)
    }

    fn source(&self) -> &dyn LightSource {
        match self {
            Light::Emitters(e) | Light::Panes(e) => e,
            Light::Points(p) => p,
            Light::Luminaires(l) => l,
            Light::Sun(s) => s,
            Light::Sky(s) => s,
        }
    }
}

/// Every call goes to the variant's source.
impl LightSource for Light<'_> {
    fn power(&self) -> Rgb {
        self.source().power()
    }

    fn sample(&self, u: DVec2) -> Option<LightSample> {
        self.source().sample(u)
    }

    fn add_irradiance(
        &self,
        at: &Receiver,
        samples: u32,
        visible: &mut dyn FnMut(&Target) -> Rgb,
        rng: &mut Pcg32,
        out: &mut Irradiance,
    ) {
        self.source().add_irradiance(at, samples, visible, rng, out)
    }

    fn add_sampled_irradiance(
        &self,
        at: &Receiver,
        samples: u32,
        visible: &mut dyn FnMut(&Target) -> Rgb,
        rng: &mut Pcg32,
        out: &mut Irradiance,
    ) {
        self.source()
            .add_sampled_irradiance(at, samples, visible, rng, out)
    }

    fn first_shot(
        &self,
        mesh: &Mesh,
        trace: &TraceMesh,
        samples: u32,
        seed: u64,
    ) -> Option<DirectLight> {
        self.source().first_shot(mesh, trace, samples, seed)
    }

    fn arrivals(&self, x: DVec3) -> Vec<Arrival> {
        self.source().arrivals(x)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::form_factor::closed_form::element_to_parallel_rectangle_corner;
    use crate::scene::PointLight;
    use meshing::{mesh_surfaces, MeshOptions, Polygon, SurfaceFaces};
    use std::f64::consts::PI;

    fn receiver(point: DVec3, normal: DVec3) -> Receiver {
        Receiver {
            point,
            normal,
            geometric: normal,
            patch: None,
        }
    }

    #[test]
    fn point_light_gives_i_cos_over_d_squared() {
        let lights = [PointLight::isotropic(
            DVec3::new(0.0, 0.0, 3.0),
            Rgb::new(2.0, 4.0, 0.0),
        )];
        let source = PointLights::new(&lights);
        let mut rng = Pcg32::new(1, 0);
        let at = receiver(DVec3::X, DVec3::Z);
        let h = source.irradiance(&at, 1, &mut |_| seen(true), &mut rng);
        // d = (-1, 0, 3): cos = 3 / sqrt(10), d^2 = 10.
        let cos = 3.0 / 10f64.sqrt();
        for c in 0..3 {
            let expected = lights[0].intensity.0[c] * cos / 10.0;
            assert!((h.value[c] - expected).abs() <= 1e-15 * expected, "{h:?}");
        }
        assert_eq!((h.variance, h.shadow_rays), (Rgb::splat(0.0), 1));
        // Hidden, or seen from behind: nothing arrives.
        let dark = source.irradiance(&at, 1, &mut |_| seen(false), &mut rng);
        assert_eq!(dark.value, Rgb::splat(0.0));
        let behind = source.irradiance(
            &receiver(DVec3::X, -DVec3::Z),
            1,
            &mut |_| seen(true),
            &mut rng,
        );
        assert_eq!((behind.value, behind.shadow_rays), (Rgb::splat(0.0), 0));
        // Power 4 pi I; a sample is the light itself, picked with probability 1.
        assert_eq!(source.power(), Rgb::new(8.0 * PI, 16.0 * PI, 0.0));
        let s = source.sample(DVec2::new(0.3, 0.6)).expect("a bright light");
        assert_eq!(
            (s.target.point, s.pdf, s.radiant),
            (lights[0].position, 1.0, Rgb::new(2.0, 4.0, 0.0))
        );
        assert!(!source.is_dark() && PointLights::new(&[]).is_dark());
    }

    #[test]
    fn a_cosine_point_light_gives_i_cos_cos_over_d_squared_and_an_exact_first_shot() {
        // I(w) = I0 cos(theta) about -z, 1 above the centre of a 2 x 2 floor facing up.
        let i0 = 3.0;
        let lights = [PointLight {
            position: DVec3::new(0.0, 0.0, 1.0),
            intensity: Rgb::splat(i0),
            aim: Some(-DVec3::Z),
        }];
        let source = PointLights::new(&lights);
        assert_eq!(source.power(), Rgb::splat(PI * i0));
        let mut rng = Pcg32::new(1, 0);
        let (x, y) = (0.5, 0.3);
        let h = source.irradiance(
            &receiver(DVec3::new(x, y, 0.0), DVec3::Z),
            1,
            &mut |_| seen(true),
            &mut rng,
        );
        let d2: f64 = 1.0 + x * x + y * y;
        let expected = i0 / (d2 * d2);
        assert!((h.value[0] - expected).abs() <= 1e-14 * expected, "{h:?}");
        // Above the aim's plane nothing is radiated.
        let up = source.irradiance(
            &receiver(DVec3::new(0.0, 0.0, 2.0), -DVec3::Z),
            1,
            &mut |_| seen(true),
            &mut rng,
        );
        assert_eq!(up.value, Rgb::ZERO);
        // The first shot: the power arriving on the floor is I0 pi F(P -> floor), Howell B-3 by
        // four corner rectangles, exact for every patch (no occluder).
        let floor = Polygon::new(vec![
            DVec3::new(-1.0, -1.0, 0.0),
            DVec3::new(1.0, -1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(-1.0, 1.0, 0.0),
        ])
        .unwrap();
        let options = MeshOptions {
            max_edge: 0.5,
            ..MeshOptions::default()
        };
        let mesh = mesh_surfaces(&[SurfaceFaces { faces: vec![floor] }], &options).unwrap();
        let trace = TraceMesh::new(&mesh);
        let shot = direct_irradiance(&mesh, &trace, &lights, 4, 1);
        let f = 4.0 * element_to_parallel_rectangle_corner(1.0, 1.0, 1.0);
        let want = i0 * PI * f;
        assert!(
            (shot.incident[0] - want).abs() <= 1e-12 * want,
            "{} vs {want}",
            shot.incident[0]
        );
        assert!(shot.std_error.iter().all(|e| *e == Rgb::ZERO));
        assert_eq!(shot.radiated, Rgb::splat(PI * i0));
    }

    /// A 2 x 2 square at height `c` facing down (-z), meshed into 4 x 4 patches.
    fn emitting_square(c: f64) -> meshing::Mesh {
        let square = Polygon::new(vec![
            DVec3::new(-1.0, -1.0, c),
            DVec3::new(-1.0, 1.0, c),
            DVec3::new(1.0, 1.0, c),
            DVec3::new(1.0, -1.0, c),
        ])
        .expect("a valid square");
        let options = MeshOptions {
            max_edge: 0.5,
            ..MeshOptions::default()
        };
        mesh_surfaces(
            &[SurfaceFaces {
                faces: vec![square],
            }],
            &options,
        )
        .expect("meshing")
    }

    #[test]
    fn emitting_square_on_its_axis_matches_howell() {
        let c = 1.5;
        let mesh = emitting_square(c);
        assert_eq!(mesh.patches.len(), 16);
        let e = Rgb::new(2.0, 1.0, 0.5);
        let emitters = Emitters::new(&mesh, &vec![e; 16]);
        // Howell B-3 by superposition of four corner rectangles 1 x 1 at distance c.
        let f = 4.0 * element_to_parallel_rectangle_corner(1.0, 1.0, c);
        let mut rng = Pcg32::new(3, 0);
        let at = receiver(DVec3::ZERO, DVec3::Z);
        let h = emitters.irradiance(&at, 16, &mut |t| seen(t.patch.is_some()), &mut rng);
        for (ch, (&got, &e)) in h.value.iter().zip(&e).enumerate() {
            let expected = e * f;
            assert!(
                (got - expected).abs() <= 1e-12 * expected,
                "channel {ch}: {got} vs E F = {expected} (F = {f})"
            );
        }
        // Wholly visible: exact, no variance; 16 rays, every one in front.
        assert_eq!((h.variance, h.shadow_rays), (Rgb::splat(0.0), 16));
        // Every other ray blocked.
        let mut k = 0;
        let half = emitters.irradiance(
            &at,
            16,
            &mut |_| {
                k += 1;
                seen(k % 2 == 0)
            },
            &mut rng,
        );
        // The kernel-weighted fraction of the visible half of the rays: about a half, with
        // a variance near the alternating bound (E F)^2 / (2 S) = (E F)^2 / 32.
        let p = half.value[0] / (e[0] * f);
        assert!((0.4..0.6).contains(&p), "{half:?}");
        let var = half.variance[0] / (e[0] * f).powi(2);
        assert!((0.5 / 32.0..2.0 / 32.0).contains(&var), "{half:?}");
    }

    #[test]
    fn the_sampled_estimate_of_an_emitter_is_unbiased_with_its_stated_error() {
        let c = 1.5;
        let mesh = emitting_square(c);
        let e = Rgb::new(2.0, 1.0, 0.5);
        let emitters = Emitters::new(&mesh, &vec![e; 16]);
        let f = 4.0 * element_to_parallel_rectangle_corner(1.0, 1.0, c);
        let at = receiver(DVec3::ZERO, DVec3::Z);
        let mut rng = Pcg32::new(9, 0);
        let h = {
            let mut out = Irradiance::default();
            emitters.add_sampled_irradiance(&at, 4096, &mut |_| seen(true), &mut rng, &mut out);
            out
        };
        let se = h.variance[0].sqrt();
        assert!(se > 0.0 && se < 0.01 * e[0] * f, "{h:?}");
        assert!(
            (h.value[0] - e[0] * f).abs() <= 4.0 * se,
            "{h:?} vs {}",
            e[0] * f
        );
        assert_eq!(h.shadow_rays, 4096);
    }

    #[test]
    fn emitter_power_and_samples() {
        let mesh = emitting_square(1.0);
        let n = mesh.patches.len();
        let mut emission = vec![Rgb::splat(0.0); n];
        for (i, e) in emission.iter_mut().enumerate().skip(1) {
            *e = Rgb::new(i as f64, 0.5, 0.0);
        }
        let emitters = Emitters::new(&mesh, &emission);
        assert_eq!(emitters.len(), n - 1);
        assert_eq!(
            emitting_patches(&emission),
            (1..n as u32).collect::<Vec<_>>()
        );
        // Total power: sum A_i E_i exactly, in mesh order.
        let mut expected = Rgb::splat(0.0);
        for (p, e) in mesh
            .patches
            .iter()
            .zip(&emission)
            .filter(|(_, e)| is_emitter(e))
        {
            for c in 0..3 {
                expected[c] += p.area * e[c];
            }
        }
        assert_eq!(emitters.power(), expected);
        assert!((expected[1] - 0.5 * 4.0 * 15.0 / 16.0).abs() < 1e-12);
        // Pick probabilities by power A_i max_c E_i sum to 1; samples lie on their patch with
        // density P(i) / A_i.
        let total: f64 = (0..n as u32).map(|i| emitters.pick_probability(i)).sum();
        assert!((total - 1.0).abs() < 1e-15 && emitters.pick_probability(0) == 0.0);
        for k in 0..64 {
            let u = DVec2::new((k as f64 + 0.5) / 64.0, 0.37);
            let s = emitters.sample(u).expect("emitters");
            let j = s.target.patch.expect("a patch") as usize;
            let p = &mesh.patches[j];
            assert!((s.target.point - p.centroid).abs().max_element() <= 0.25 + 1e-12);
            assert!((s.target.point.z - 1.0).abs() < 1e-15);
            let pdf = emitters.pick_probability(j as u32) / p.area;
            assert_eq!(
                (s.pdf, s.radiant, s.normal),
                (pdf, emission[j], Some(p.normal))
            );
        }
        assert!(Emitters::new(&mesh, &vec![Rgb::splat(0.0); n])
            .sample(DVec2::ZERO)
            .is_none());
    }

    #[test]
    fn the_scene_sources_come_in_order_and_their_first_shots_sum() {
        let mut scene = crate::scene::cornell_box();
        let mesh = mesh_surfaces(
            &scene
                .surfaces
                .iter()
                .map(|s| SurfaceFaces {
                    faces: s.faces.clone(),
                })
                .collect::<Vec<_>>(),
            &MeshOptions {
                max_edge: 150.0,
                ..MeshOptions::default()
            },
        )
        .expect("mesh");
        let trace = TraceMesh::new(&mesh);
        let emission: Vec<Rgb> = mesh
            .patches
            .iter()
            .map(|p| scene.material_of(p.surface.0 as usize).emission)
            .collect();
        // The Cornell box has an emitting lamp and no point light: no first shot.
        let only_lamp = sources(&scene, &mesh, &emission);
        assert!(matches!(only_lamp.as_slice(), [Light::Emitters(_)]));
        assert_eq!(first_shot(&only_lamp, &mesh, &trace, 4, 1), None);
        let lamp_power: Rgb = emission
            .iter()
            .zip(&mesh.patches)
            .map(|(e, p)| *e * p.area)
            .sum();
        let rel = |a: Rgb, b: Rgb| {
            (0..3)
                .map(|c| ((a[c] - b[c]) / b[c]).abs())
                .fold(0.0, f64::max)
        };
        assert!(rel(only_lamp[0].power(), lamp_power) < 1e-12);

        scene.lights.push(PointLight::isotropic(
            DVec3::new(278.0, 400.0, 279.0),
            Rgb::new(1e3, 2e3, 0.0),
        ));
        let both = sources(&scene, &mesh, &emission);
        assert!(matches!(
            both.as_slice(),
            [Light::Emitters(_), Light::Points(_)]
        ));
        assert_eq!(both[1].power(), Rgb::new(4e3 * PI, 8e3 * PI, 0.0));
        let shot = first_shot(&both, &mesh, &trace, 4, 1).expect("point lights shoot first");
        assert_eq!(
            Some(shot.clone()),
            crate::light::direct_irradiance(&mesh, &trace, &scene.lights, 4, 1).into()
        );
        // Two first shots add: irradiance and power double, standard errors grow by sqrt 2.
        let twice = shot.plus(&shot);
        for i in 0..mesh.patches.len() {
            for c in 0..3 {
                assert_eq!(twice.irradiance[i][c], 2.0 * shot.irradiance[i][c]);
                let se = std::f64::consts::SQRT_2 * shot.std_error[i][c];
                assert!((twice.std_error[i][c] - se).abs() <= 1e-15 * se.max(1e-300));
            }
        }
        assert_eq!(twice.incident, shot.incident * 2.0);
        assert_eq!(twice.shadow_rays, 2 * shot.shadow_rays);
        // Highlights see the point light, not the lamp.
        let x = DVec3::new(100.0, 0.0, 100.0);
        assert!(both[0].arrivals(x).is_empty());
        assert_eq!(both[1].arrivals(x).len(), 1);
    }
}
