//! The JSON scene format, version 1 (see the [`super`] module doc for the contract).
//!
//! Parsing is two steps: serde with `deny_unknown_fields` checks syntax, types and keys and
//! gives line and column; then every value is validated (reflectance, emission, `max_edge`,
//! polygons, references to materials and OBJ files), naming the surface and material.

use std::fmt;
use std::path::{Path, PathBuf};

use glam::DVec3;
use meshing::Polygon;
use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;

use super::obj::{self, Naming};
use super::{
    check_material, check_unique_names, CameraSpec, Material, Optics, PointLight, Scene,
    SceneError, SpecularSphere, Surface,
};
use crate::calc::{CalcError, Calculation, GridSpec, Target, MAX_SCENE_POINTS};
use crate::color::Rgb;
use crate::glazing::GlazingKind;
use crate::trace::{Sphere, MAX_COORDINATE};
use meshing::sphere::{tessellate, MAX_SEGMENTS, MIN_SEGMENTS};

/// The only format version this code reads.
const VERSION: u64 = 1;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    version: Option<serde_json::Value>,
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    materials: MaterialList,
    #[serde(default)]
    surfaces: Vec<SurfaceFile>,
    #[serde(default)]
    meshing: Option<MeshingFile>,
    #[serde(default)]
    camera: Option<CameraFile>,
    #[serde(default)]
    lights: Vec<LightFile>,
    /// Render-only specular spheres (not part of the radiosity pass).
    #[serde(default)]
    spheres: Vec<SpecularSphereFile>,
    /// The length unit of coordinates (`"m"`, `"cm"`, `"mm"`, `"ft"`, `"in"`).
    #[serde(default)]
    length_unit: Option<String>,
    /// Calculation points and grids (virtual receivers).
    #[serde(default)]
    calculations: Vec<CalculationFile>,
    /// `"radiometric"` (default) or `"photometric"`.
    #[serde(default)]
    units: Option<String>,
    /// Luminaires from photometric files (photometric scenes).
    #[serde(default)]
    luminaires: Vec<super::luminaire::LuminaireFile>,
    /// The sun: a directional source at infinity.
    #[serde(default)]
    sun: Option<super::sun::SunFile>,
    /// The sky: a CIE sky at infinity with a ground outside the model.
    #[serde(default)]
    sky: Option<super::sky::SkyFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CalculationFile {
    name: String,
    #[serde(default)]
    points: Option<Vec<CalcPointFile>>,
    #[serde(default)]
    grid: Option<GridFile>,
    #[serde(default)]
    two_sided: bool,
    #[serde(default)]
    target: Option<TargetFile>,
    #[serde(default)]
    maintenance_factor: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CalcPointFile {
    position: [f64; 3],
    normal: [f64; 3],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    polygon: Vec<[f64; 3]>,
    spacing: Spacing,
    #[serde(default)]
    border: f64,
}

/// A grid spacing: a length, or `"auto"` (EN 12464-1).
#[derive(Deserialize)]
#[serde(untagged)]
enum Spacing {
    Length(f64),
    Rule(String),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetFile {
    #[serde(default)]
    avg: Option<f64>,
    #[serde(default)]
    min: Option<f64>,
    #[serde(default)]
    u0: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CameraFile {
    position: [f64; 3],
    look_at: [f64; 3],
    #[serde(default = "default_up")]
    up: [f64; 3],
    #[serde(default = "default_fov")]
    fov_deg: f64,
    #[serde(default = "default_side")]
    width: u32,
    #[serde(default = "default_side")]
    height: u32,
}

fn default_up() -> [f64; 3] {
    [0.0, 1.0, 0.0]
}

fn default_fov() -> f64 {
    40.0
}

fn default_side() -> u32 {
    512
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialFile {
    reflectance: Channels,
    #[serde(default)]
    emission: Rgb,
    #[serde(default)]
    mirror: Option<Channels>,
    #[serde(default)]
    transmission: Option<Channels>,
    #[serde(default)]
    ior: Option<f64>,
    #[serde(default)]
    specular: Option<Channels>,
    #[serde(default)]
    shininess: Option<f64>,
    #[serde(default)]
    glazing: Option<String>,
}

/// A per-channel coefficient written as one number (grey) or `[r, g, b]`.
#[derive(Deserialize)]
#[serde(untagged)]
enum Channels {
    Grey(f64),
    Rgb(Rgb),
}

impl Channels {
    fn rgb(self) -> Rgb {
        match self {
            Channels::Grey(v) => Rgb::splat(v),
            Channels::Rgb(c) => c,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct LightFile {
    position: [f64; 3],
    intensity: Channels,
    #[serde(default)]
    distribution: Option<String>,
    #[serde(default)]
    aim: Option<[f64; 3]>,
    #[serde(default)]
    group: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereFile {
    center: [f64; 3],
    radius: f64,
    #[serde(default = "default_segments")]
    segments: u32,
}

/// An entry of `spheres`: `mirror`, `transmission` and `specular` default to 0, `ior` and
/// `shininess` to [`Optics::default`]'s.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SpecularSphereFile {
    center: [f64; 3],
    radius: f64,
    #[serde(default)]
    mirror: f64,
    #[serde(default)]
    transmission: f64,
    #[serde(default)]
    ior: Option<f64>,
    #[serde(default)]
    specular: f64,
    #[serde(default)]
    shininess: Option<f64>,
}

fn default_segments() -> u32 {
    32
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SurfaceFile {
    name: String,
    material: Option<String>,
    polygon: Option<Vec<[f64; 3]>>,
    faces: Option<Vec<Vec<[f64; 3]>>>,
    obj: Option<String>,
    sphere: Option<SphereFile>,
    #[serde(default)]
    group: Option<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshingFile {
    max_edge: Option<f64>,
}

/// The `materials` object in file order; a repeated name is a syntax-level error.
#[derive(Default)]
struct MaterialList(Vec<(String, MaterialFile)>);

impl<'de> Deserialize<'de> for MaterialList {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MaterialList;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object mapping material names to materials")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<MaterialList, A::Error> {
                let mut out: Vec<(String, MaterialFile)> = Vec::new();
                while let Some(name) = map.next_key::<String>()? {
                    if out.iter().any(|(n, _)| *n == name) {
                        return Err(de::Error::custom(format!("duplicate material `{name}`")));
                    }
                    let m = map.next_value::<MaterialFile>()?;
                    out.push((name, m));
                }
                Ok(MaterialList(out))
            }
        }
        d.deserialize_map(V)
    }
}

/// Loads a JSON scene file; OBJ paths in it are relative to its directory.
pub(crate) fn load_json_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = obj::read_text(path).map_err(|error| SceneError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let dir = path.parent().unwrap_or(Path::new(""));
    let mut scene = parse_json_scene(&text, path, Some(dir))?;
    scene.source = Some(path.to_path_buf());
    Ok(scene)
}

/// Parses and validates JSON scene `text`. `path` names the file in errors; `dir` is the base
/// of relative `obj` paths (None: the current directory).
///
/// # Errors
/// Every [`SceneError`] a JSON scene can produce; see the module doc of [`super`].
pub(crate) fn parse_json_scene(
    text: &str,
    path: &Path,
    dir: Option<&Path>,
) -> Result<Scene, SceneError> {
    let file: SceneFile = serde_json::from_str(text).map_err(|e| json_error(path, &e))?;
    let p = || path.to_path_buf();

    if let Some(v) = &file.version {
        if v.as_u64() != Some(VERSION) {
            return Err(SceneError::UnsupportedVersion {
                path: p(),
                found: v.to_string(),
            });
        }
    }
    let max_edge = file.meshing.and_then(|m| m.max_edge);
    if let Some(e) = max_edge {
        if !(e.is_finite() && e > 0.0) {
            return Err(SceneError::InvalidMaxEdge {
                path: p(),
                max_edge: e,
            });
        }
    }

    let camera = match file.camera {
        None => None,
        Some(c) => {
            let spec = CameraSpec {
                position: DVec3::from_array(c.position),
                look_at: DVec3::from_array(c.look_at),
                up: DVec3::from_array(c.up),
                fov_deg: c.fov_deg,
                width: c.width,
                height: c.height,
            };
            if let Some(reason) = spec.problem() {
                return Err(SceneError::InvalidCamera { path: p(), reason });
            }
            Some(spec)
        }
    };

    let mut lights = Vec::with_capacity(file.lights.len());
    let mut light_groups = Vec::with_capacity(file.lights.len());
    for (index, l) in file.lights.into_iter().enumerate() {
        let bad = |reason: String| SceneError::InvalidLight {
            path: p(),
            index,
            reason,
        };
        let aim = match (l.distribution.as_deref(), l.aim) {
            (None | Some("isotropic"), None) => None,
            (Some("cosine"), Some(a)) => {
                let a = DVec3::from_array(a);
                let len = a.length();
                if !(a.is_finite() && len > 0.0 && len.is_finite()) {
                    return Err(bad(format!("aim {a} must be finite and non-zero")));
                }
                Some(a / len)
            }
            (Some("cosine"), None) => {
                return Err(bad("a cosine distribution needs `aim`".into()));
            }
            (None | Some("isotropic"), Some(_)) => {
                return Err(bad(
                    "`aim` is for a cosine distribution (\"distribution\": \"cosine\")".into(),
                ));
            }
            (Some(other), _) => {
                return Err(bad(format!(
                    "distribution `{other}` is not one of isotropic, cosine"
                )));
            }
        };
        if let Some(g) = &l.group {
            light_groups.push(Some(super::check_group(
                path,
                &format!("lights[{index}]"),
                g,
            )?));
        } else {
            light_groups.push(None);
        }
        let light = PointLight {
            position: DVec3::from_array(l.position),
            intensity: l.intensity.rgb(),
            aim,
        };
        if let Some(reason) = light.problem() {
            return Err(SceneError::InvalidLight {
                path: p(),
                index,
                reason,
            });
        }
        lights.push(light);
    }

    let mut materials = Vec::with_capacity(file.materials.0.len());
    for (name, m) in file.materials.0 {
        let defaults = Optics::default();
        let optics = Optics {
            mirror: m.mirror.map_or(defaults.mirror, Channels::rgb),
            transmission: m.transmission.map_or(defaults.transmission, Channels::rgb),
            ior: m.ior.unwrap_or(defaults.ior),
            specular: m.specular.map_or(defaults.specular, Channels::rgb),
            shininess: m.shininess.unwrap_or(defaults.shininess),
            glazing: match m.glazing.as_deref() {
                None => defaults.glazing,
                Some(g) => GlazingKind::parse(g).ok_or_else(|| SceneError::InvalidOptics {
                    path: p(),
                    material: name.clone(),
                    reason: format!(
                        "glazing \"{g}\" is not one of {}",
                        GlazingKind::NAMES.map(|n| format!("\"{n}\"")).join(", ")
                    ),
                })?,
            },
        };
        let m = Material {
            name,
            reflectance: m.reflectance.rgb(),
            emission: m.emission,
            optics,
        };
        check_material(path, None, None, &m)?;
        if let Some(reason) = m.optics.problem(m.reflectance) {
            return Err(SceneError::InvalidOptics {
                path: p(),
                material: m.name,
                reason,
            });
        }
        materials.push(m);
    }
    let declared = materials.len();

    if file.surfaces.is_empty() {
        return Err(SceneError::EmptyScene { path: p() });
    }
    let mut warnings = Vec::new();
    let mut surfaces = Vec::with_capacity(file.surfaces.len());
    let mut surface_groups: Vec<Option<String>> = Vec::with_capacity(file.surfaces.len());
    let mut pending_group: Option<String> = None;
    let mut sphere_faces = 0;
    for s in file.surfaces {
        // Every surface made from this entry (an OBJ's several) takes its group.
        let group = match &s.group {
            Some(g) => Some(super::check_group(
                path,
                &format!("surface `{}`", s.name),
                g,
            )?),
            None => None,
        };
        surface_groups.resize(surfaces.len(), pending_group.take());
        pending_group = group;
        let found: Vec<String> = [
            ("polygon", s.polygon.is_some()),
            ("faces", s.faces.is_some()),
            ("obj", s.obj.is_some()),
            ("sphere", s.sphere.is_some()),
        ]
        .iter()
        .filter(|(_, present)| *present)
        .map(|(k, _)| k.to_string())
        .collect();
        if found.len() != 1 {
            return Err(SceneError::Geometry {
                path: p(),
                surface: s.name,
                found,
            });
        }
        let material = match &s.material {
            Some(m) => Some(
                materials[..declared]
                    .iter()
                    .position(|x| x.name == *m)
                    .ok_or_else(|| SceneError::UnknownMaterial {
                        path: p(),
                        surface: s.name.clone(),
                        material: m.clone(),
                        known: materials[..declared]
                            .iter()
                            .map(|x| x.name.clone())
                            .collect(),
                    })?,
            ),
            None => None,
        };

        if let Some(obj_path) = &s.obj {
            let file = dir.unwrap_or(Path::new("")).join(obj_path);
            surfaces.extend(load_obj_surface(
                path,
                &s.name,
                &file,
                material,
                &mut materials,
                &mut warnings,
            )?);
            continue;
        }

        let Some(material) = material else {
            return Err(SceneError::MissingMaterial {
                path: p(),
                surface: s.name,
            });
        };
        if let Some(sphere) = s.sphere {
            surfaces.push(sphere_surface(
                path,
                s.name,
                material,
                &sphere,
                &mut sphere_faces,
            )?);
            continue;
        }
        let (polys, indexed) = match (s.polygon, s.faces) {
            (Some(poly), _) => (vec![poly], false),
            (None, Some(faces)) => (faces, true),
            (None, None) => (Vec::new(), true),
        };
        if polys.is_empty() {
            return Err(SceneError::EmptySurface {
                path: p(),
                surface: s.name,
            });
        }
        let mut faces = Vec::with_capacity(polys.len());
        for (k, poly) in polys.into_iter().enumerate() {
            let vertices = poly.into_iter().map(DVec3::from_array).collect();
            let face = Polygon::new(vertices).map_err(|error| SceneError::InvalidPolygon {
                path: p(),
                line: None,
                surface: s.name.clone(),
                face: indexed.then_some(k),
                error,
            })?;
            faces.push(face);
        }
        surfaces.push(Surface::new(s.name, material, faces));
    }
    surface_groups.resize(surfaces.len(), pending_group);
    check_unique_names(path, &surfaces)?;
    super::check_coordinates(path, &surfaces)?;

    if file.version.is_none() {
        warnings.push(format!(
            "{}: no \"version\" key; read as version {VERSION} (write \"version\": {VERSION} to say so)",
            path.display()
        ));
    }
    for (i, m) in materials[..declared].iter().enumerate() {
        if !surfaces.iter().any(|s| s.material == i) {
            warnings.push(format!(
                "{}: material `{}` is not used by any surface",
                path.display(),
                m.name
            ));
        }
    }

    let mut spheres = Vec::with_capacity(file.spheres.len());
    for (index, s) in file.spheres.into_iter().enumerate() {
        let defaults = Optics::default();
        let sphere = SpecularSphere {
            sphere: Sphere {
                center: DVec3::from_array(s.center),
                radius: s.radius,
            },
            optics: Optics {
                mirror: Rgb::splat(s.mirror),
                transmission: Rgb::splat(s.transmission),
                ior: s.ior.unwrap_or(defaults.ior),
                specular: Rgb::splat(s.specular),
                shininess: s.shininess.unwrap_or(defaults.shininess),
                glazing: defaults.glazing,
            },
        };
        sphere
            .check(index)
            .map_err(|error| SceneError::InvalidSpecularSphere { path: p(), error })?;
        spheres.push(sphere);
    }

    let metres_per_unit = match file.length_unit.as_deref() {
        None => 1.0,
        Some(u) => super::metres_per_unit(u).ok_or_else(|| SceneError::InvalidLengthUnit {
            path: p(),
            unit: u.to_string(),
        })?,
    };
    let calculations = calculations(path, file.calculations, metres_per_unit)?;
    let units = super::luminaire::units(path, file.units.as_deref())?;
    if units == super::Units::Photometric {
        // Intensities in cd with distances in scene units: I / r^2 is lx.
        let area = metres_per_unit * metres_per_unit;
        for l in &mut lights {
            l.intensity *= 1.0 / area;
        }
    }
    let luminaires =
        super::luminaire::luminaires(path, dir, file.luminaires, units, metres_per_unit)?;

    let sun = match file.sun {
        None => None,
        Some(f) => {
            let (sun, warning) = super::sun::sun(path, f)?;
            warnings.extend(warning);
            Some(sun)
        }
    };
    let sky = match file.sky {
        None => None,
        Some(f) => Some(super::sky::sky(path, f, sun.as_ref())?),
    };

    let mut scene = Scene {
        name: file.name.unwrap_or_else(|| obj::file_stem(path)),
        materials,
        surfaces,
        max_edge,
        camera,
        lights,
        luminaires,
        sun,
        sky,
        units,
        spheres,
        metres_per_unit,
        length_unit: file.length_unit,
        calculations,
        groups: super::SourceGroups {
            lights: light_groups,
            surfaces: surface_groups,
        },
        source: None,
        warnings,
    };
    scene.add_back_sides();
    let optics = super::optics_warnings(path, &scene);
    scene.warnings.extend(optics);
    Ok(scene)
}

/// The validated calculation objects of a scene file, in file order, names unique.
fn calculations(
    path: &Path,
    files: Vec<CalculationFile>,
    metres_per_unit: f64,
) -> Result<Vec<Calculation>, SceneError> {
    let mut out: Vec<Calculation> = Vec::with_capacity(files.len());
    let mut total = 0;
    for c in files {
        let err = |error: CalcError| SceneError::InvalidCalculation {
            path: path.to_path_buf(),
            name: c.name.clone(),
            error,
        };
        if out.iter().any(|o| o.name == c.name) || c.name.is_empty() {
            return Err(SceneError::CalculationName {
                path: path.to_path_buf(),
                name: c.name,
            });
        }
        let mut calc = match (&c.points, &c.grid) {
            (Some(points), None) => {
                let points: Vec<(DVec3, DVec3)> = points
                    .iter()
                    .map(|p| (DVec3::from_array(p.position), DVec3::from_array(p.normal)))
                    .collect();
                Calculation::from_points(c.name.clone(), &points).map_err(err)?
            }
            (None, Some(g)) => {
                let spacing = match &g.spacing {
                    Spacing::Length(s) => Some(*s),
                    Spacing::Rule(r) if r == "auto" => None,
                    Spacing::Rule(r) => {
                        return Err(SceneError::CalculationShape {
                            path: path.to_path_buf(),
                            name: c.name.clone(),
                            reason: format!(
                                "grid spacing `{r}` must be a length or \"auto\" (EN 12464-1)"
                            ),
                        })
                    }
                };
                let spec = GridSpec {
                    polygon: g.polygon.iter().map(|&v| DVec3::from_array(v)).collect(),
                    spacing,
                    border: g.border,
                };
                Calculation::from_grid(c.name.clone(), &spec, metres_per_unit).map_err(err)?
            }
            _ => {
                return Err(SceneError::CalculationShape {
                    path: path.to_path_buf(),
                    name: c.name.clone(),
                    reason: "needs exactly one of `points` and `grid`".into(),
                })
            }
        };
        if calc
            .points
            .iter()
            .any(|p| p.position.abs().max_element() > MAX_COORDINATE)
        {
            return Err(SceneError::CalculationShape {
                path: path.to_path_buf(),
                name: c.name.clone(),
                reason: format!(
                    "a point lies beyond the coordinate limit {MAX_COORDINATE:e} of the ray tracer"
                ),
            });
        }
        total += calc.points.len();
        if total > MAX_SCENE_POINTS {
            return Err(SceneError::CalculationShape {
                path: path.to_path_buf(),
                name: c.name.clone(),
                reason: format!(
                    "with this object the calculations of the scene hold {total} points, over \
                     the limit of {MAX_SCENE_POINTS} per scene"
                ),
            });
        }
        calc.two_sided = c.two_sided;
        if let Some(mf) = c.maintenance_factor {
            calc = calc.with_maintenance_factor(mf).map_err(err)?;
        }
        if let Some(t) = &c.target {
            let target = Target {
                avg: t.avg,
                min: t.min,
                u0: t.u0,
            };
            calc = calc.with_target(target).map_err(err)?;
        }
        out.push(calc);
    }
    Ok(out)
}

/// The surface of a JSON `sphere`: its tessellation ([`meshing::sphere::tessellate`]), each face
/// validated like any polygon. `faces` counts the faces of the scene's spheres so far, checked
/// against [`super::MAX_SPHERE_FACES`] before tessellating.
fn sphere_surface(
    path: &Path,
    name: String,
    material: usize,
    spec: &SphereFile,
    faces: &mut usize,
) -> Result<Surface, SceneError> {
    let err = |reason: String| SceneError::InvalidSphere {
        path: path.to_path_buf(),
        surface: name.clone(),
        reason,
    };
    let sphere = Sphere {
        center: DVec3::from_array(spec.center),
        radius: spec.radius,
    };
    if !sphere.center.is_finite() {
        return Err(err("center must be finite".into()));
    }
    if !(sphere.radius.is_finite() && sphere.radius > 0.0) {
        return Err(err(format!(
            "radius {} must be finite and > 0",
            sphere.radius
        )));
    }
    if sphere.center.abs().max_element() + sphere.radius > MAX_COORDINATE {
        return Err(err(format!(
            "it reaches beyond the coordinate limit {MAX_COORDINATE:e} of the ray tracer"
        )));
    }
    if !(MIN_SEGMENTS..=MAX_SEGMENTS).contains(&spec.segments) || spec.segments % 2 != 0 {
        return Err(err(format!(
            "segments {} must be even and within {MIN_SEGMENTS}..={MAX_SEGMENTS}",
            spec.segments
        )));
    }
    *faces += (spec.segments as usize).pow(2) / 2;
    if *faces > super::MAX_SPHERE_FACES {
        return Err(err(format!(
            "with this sphere the spheres of the scene tessellate into {} faces, over the \
             limit of {} (use fewer segments)",
            *faces,
            super::MAX_SPHERE_FACES
        )));
    }
    let mut faces = Vec::new();
    for (k, face) in tessellate(sphere.center, sphere.radius, spec.segments)
        .into_iter()
        .enumerate()
    {
        faces.push(
            Polygon::new(face).map_err(|error| SceneError::InvalidPolygon {
                path: path.to_path_buf(),
                line: None,
                surface: name.clone(),
                face: Some(k),
                error,
            })?,
        );
    }
    let mut surface = Surface::new(name, material, faces);
    surface.sphere = Some(sphere);
    Ok(surface)
}

/// The surfaces of a JSON surface's OBJ file; its errors are wrapped to name the JSON file and
/// the surface.
fn load_obj_surface(
    json: &Path,
    surface: &str,
    file: &Path,
    material: Option<usize>,
    materials: &mut Vec<Material>,
    warnings: &mut Vec<String>,
) -> Result<Vec<Surface>, SceneError> {
    let text = obj::read_text(file).map_err(|error| SceneError::MissingFile {
        path: json.to_path_buf(),
        line: None,
        surface: Some(surface.to_string()),
        kind: "OBJ",
        file: file.to_path_buf(),
        error,
    })?;
    let naming = Naming::Json { surface, material };
    let wrap = |inner: SceneError| SceneError::InObj {
        path: json.to_path_buf(),
        surface: surface.to_string(),
        inner: Box::new(inner),
    };
    let surfaces = obj::obj_surfaces(&text, file, naming, materials, warnings).map_err(wrap)?;
    if surfaces.is_empty() {
        return Err(SceneError::EmptySurface {
            path: json.to_path_buf(),
            surface: surface.to_string(),
        });
    }
    Ok(surfaces)
}

/// Classifies a serde_json error, keeping its line and column.
fn json_error(path: &Path, e: &serde_json::Error) -> SceneError {
    let (line, column) = (e.line(), e.column());
    let full = e.to_string();
    let suffix = format!(" at line {line} column {column}");
    let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
    let key = message
        .strip_prefix("unknown field `")
        .and_then(|rest| rest.find('`').map(|end| rest[..end].to_string()));
    let path: PathBuf = path.to_path_buf();
    match key {
        Some(key) => SceneError::UnknownKey {
            path,
            line,
            column,
            key,
            message,
        },
        None => SceneError::Json {
            path,
            line,
            column,
            message,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{SpecularError, DEFAULT_IOR, MAX_SPHERE_FACES};
    use meshing::PolygonError;

    fn parse(text: &str) -> Result<Scene, SceneError> {
        parse_json_scene(text, Path::new("s.json"), None)
    }

    const MATS: &str = r#""materials": {"w": {"reflectance": [0.5, 0.5, 0.5]}}"#;

    fn with_surfaces(surfaces: &str) -> String {
        format!(r#"{{ "version": 1, {MATS}, "surfaces": [{surfaces}] }}"#)
    }

    const FLOOR: &str =
        r#"{"name": "floor", "material": "w", "polygon": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]}"#;

    #[test]
    fn spheres_parse_with_defaults_and_are_validated() {
        let scene = |spheres: &str| {
            format!(r#"{{ {MATS}, "surfaces": [{FLOOR}], "spheres": [{spheres}] }}"#)
        };
        let s = parse(&scene(
            r#"{"center": [1, 2, 3], "radius": 0.5, "mirror": 0.8}"#,
        ))
        .unwrap();
        assert_eq!(s.spheres.len(), 1);
        let o = s.spheres[0].optics;
        assert_eq!(
            (o.mirror, o.transmission, o.ior, o.shininess),
            (
                Rgb::splat(0.8),
                Rgb::BLACK,
                DEFAULT_IOR,
                Optics::default().shininess
            )
        );
        assert!(parse(&with_surfaces(FLOOR)).unwrap().spheres.is_empty());
        let bad = r#"{"center": [0, 0, 0], "radius": 1, "mirror": 0.6, "transmission": 0.6}"#;
        assert!(matches!(
            parse(&scene(bad)),
            Err(SceneError::InvalidSpecularSphere {
                error: SpecularError::Coefficients { index: 0, .. },
                ..
            })
        ));
        assert!(matches!(
            parse(&scene(r#"{"centre": [0, 0, 0], "radius": 1}"#)),
            Err(SceneError::UnknownKey { line: 1, ref key, .. }) if key == "centre"
        ));
    }

    #[test]
    fn sphere_faces_and_calculation_points_have_a_scene_budget() {
        // Found by fuzzing's budget: a few hundred bytes asked for gigabytes.
        let sphere = |k: usize, segments: u32| {
            format!(
                r#"{{"name": "s{k}", "material": "w", "sphere": {{"center": [{k}, 0, 0], "radius": 0.25, "segments": {segments}}}}}"#
            )
        };
        // One sphere at the largest segments fits exactly, as do 1024 at the default 32.
        let s = parse(&with_surfaces(&sphere(0, 1024))).unwrap();
        assert_eq!(s.surfaces[0].faces.len(), MAX_SPHERE_FACES);
        let many: Vec<String> = (0..1024).map(|k| sphere(k, 32)).collect();
        let s = parse(&with_surfaces(&many.join(","))).unwrap();
        assert_eq!(s.surfaces.len(), 1024);
        // One more face is refused before tessellating, naming the sphere that overflows.
        let over = [sphere(0, 1024), sphere(1, 4)].join(",");
        match parse(&with_surfaces(&over)).unwrap_err() {
            SceneError::InvalidSphere {
                surface, reason, ..
            } => {
                assert_eq!(surface, "s1");
                assert!(reason.contains("524296 faces"), "{reason}");
            }
            other => panic!("expected InvalidSphere, got {other:?}"),
        }

        // Calculation grids of 1e6 points each: four fit, the fifth is refused by name.
        let grid = |k: usize| {
            format!(
                r#"{{"name": "g{k}", "grid": {{"polygon": [[0,0,0],[1000,0,0],[1000,1000,0],[0,1000,0]], "spacing": 1}}}}"#
            )
        };
        let scene = |n: usize| {
            let grids: Vec<String> = (0..n).map(grid).collect();
            format!(
                r#"{{ "version": 1, {MATS}, "surfaces": [{FLOOR}], "calculations": [{}] }}"#,
                grids.join(",")
            )
        };
        let s = parse(&scene(4)).unwrap();
        let points: usize = s.calculations.iter().map(|c| c.points.len()).sum();
        assert_eq!(points, MAX_SCENE_POINTS);
        match parse(&scene(5)).unwrap_err() {
            SceneError::CalculationShape { name, reason, .. } => {
                assert_eq!(name, "g4");
                assert!(reason.contains("5000000 points"), "{reason}");
            }
            other => panic!("expected CalculationShape, got {other:?}"),
        }
    }

    #[test]
    fn minimal_scene_loads() {
        let s = parse(&with_surfaces(FLOOR)).unwrap();
        assert_eq!(s.name, "s");
        assert_eq!(s.surfaces.len(), 1);
        assert_eq!(s.surfaces[0].faces.len(), 1);
        assert_eq!(s.materials[0].emission, Rgb::BLACK);
        assert!(s.warnings.is_empty(), "{:?}", s.warnings);
    }

    #[test]
    fn unknown_keys_name_the_key_and_position() {
        let text = with_surfaces(
            r#"{"name": "floor", "materal": "w", "polygon": [[0,0,0],[1,0,0],[1,1,0]]}"#,
        );
        match parse(&text).unwrap_err() {
            SceneError::UnknownKey {
                key, line, column, ..
            } => {
                assert_eq!(key, "materal");
                assert_eq!(line, 1);
                assert!(column > 0);
            }
            e => panic!("expected UnknownKey, got {e:?}"),
        }
        let text = r#"{"surfaces": [], "meshing": {"max_egde": 1}}"#;
        assert!(
            matches!(parse(text).unwrap_err(), SceneError::UnknownKey { key, .. } if key == "max_egde")
        );
    }

    #[test]
    fn huge_numbers_do_not_become_infinite_coordinates() {
        let text = with_surfaces(
            r#"{"name": "floor", "material": "w", "polygon": [[0,0,0],[1e999,0,0],[1,1,0]]}"#,
        );
        let e = parse(&text).unwrap_err();
        let ok = matches!(
            &e,
            SceneError::Json { line: 1, .. }
                | SceneError::InvalidPolygon {
                    error: PolygonError::NonFinite { .. },
                    ..
                }
        );
        assert!(ok, "1e999 must be rejected, got {e:?}");
    }

    #[test]
    fn duplicate_material_is_an_error_with_position() {
        let text = r#"{"materials": {"a": {"reflectance": [0,0,0]},
                        "a": {"reflectance": [0,0,0]}}, "surfaces": []}"#;
        match parse(text).unwrap_err() {
            SceneError::Json { line, message, .. } => {
                assert_eq!(line, 2);
                assert!(message.contains("duplicate material `a`"), "{message}");
            }
            e => panic!("expected Json, got {e:?}"),
        }
    }

    #[test]
    fn version_other_than_one_is_rejected() {
        for v in ["2", "\"1\"", "1.5", "0"] {
            let text = format!(r#"{{"version": {v}, {MATS}, "surfaces": [{FLOOR}]}}"#);
            match parse(&text) {
                Err(SceneError::UnsupportedVersion { found, .. }) => assert_eq!(found, v),
                r => panic!("version {v}: expected UnsupportedVersion, got {r:?}"),
            }
        }
        let text = format!(r#"{{"version": 1, {MATS}, "surfaces": [{FLOOR}]}}"#);
        assert!(parse(&text).is_ok());
    }

    #[test]
    fn faces_index_is_reported() {
        let text = with_surfaces(
            r#"{"name": "f", "material": "w", "faces": [[[0,0,0],[1,0,0],[1,1,0]],
                [[0,0,0],[1,0,0],[2,0,0]]]}"#,
        );
        let e = parse(&text).unwrap_err();
        assert!(
            matches!(&e, SceneError::InvalidPolygon { face: Some(1), surface, .. } if surface == "f"),
            "{e:?}"
        );
        assert!(e.to_string().contains("surface `f` face 1"), "{e}");
    }

    #[test]
    fn unused_materials_warn() {
        let text = format!(
            r#"{{"version": 1, "materials": {{"w": {{"reflectance": [0.5,0.5,0.5]}},
                "x": {{"reflectance": [0,0,0]}}}}, "surfaces": [{FLOOR}]}}"#
        );
        let s = parse(&text).unwrap();
        assert_eq!(s.warnings.len(), 1, "{:?}", s.warnings);
        assert!(s.warnings[0].contains("`x`"));
    }

    #[test]
    fn camera_is_optional_defaulted_and_validated() {
        assert_eq!(parse(&with_surfaces(FLOOR)).unwrap().camera, None);
        let cam = |c: &str| format!(r#"{{ {MATS}, "surfaces": [{FLOOR}], "camera": {c} }}"#);
        let s = parse(&cam(r#"{"position": [0, 0, 5], "look_at": [0, 0, 0]}"#)).unwrap();
        let c = s.camera.expect("camera");
        assert_eq!(
            (c.up, c.fov_deg, c.width, c.height),
            (DVec3::Y, 40.0, 512, 512)
        );
        for bad in [
            r#"{"position": [0, 0, 0], "look_at": [0, 0, 0]}"#,
            r#"{"position": [0, 5, 0], "look_at": [0, 0, 0]}"#,
            r#"{"position": [0, 0, 5], "look_at": [0, 0, 0], "fov_deg": 180}"#,
            r#"{"position": [0, 0, 5], "look_at": [0, 0, 0], "width": 0}"#,
        ] {
            assert!(
                matches!(parse(&cam(bad)), Err(SceneError::InvalidCamera { .. })),
                "{bad} must be rejected"
            );
        }
        assert!(matches!(
            parse(&cam(r#"{"position": [0, 0, 5], "look_at": [0, 0, 0], "fovy": 3}"#)),
            Err(SceneError::UnknownKey { key, .. }) if key == "fovy"
        ));
        let c = super::super::cornell_box()
            .camera
            .expect("the Cornell box has a camera");
        assert_eq!((c.width, c.height, c.fov_deg), (512, 512, 39.3));
    }
}
