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
//!     "lamp":  {"reflectance": [0.0, 0.0, 0.0], "emission": [3.14159, 3.14159, 3.14159]}
//!   },
//!   "surfaces": [
//!     {"name": "floor", "material": "white", "polygon": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]},
//!     {"name": "steps", "material": "white", "faces": [[[0,0,0],[1,0,0],[1,0,1]]]},
//!     {"name": "blocks", "obj": "blocks.obj"}
//!   ],
//!   "meshing": {"max_edge": 0.05}
//! }
//! ```
//!
//! | key | meaning | default |
//! |---|---|---|
//! | `version` | must be 1 | 1 |
//! | `name` | scene name | file stem |
//! | `materials.<m>.reflectance` | diffuse rho per channel, each in [0, 1) | required |
//! | `materials.<m>.emission` | radiant exitance E per channel, W/m^2, >= 0 | `[0, 0, 0]` |
//! | `surfaces[].name` | unique surface name | required |
//! | `surfaces[].material` | a key of `materials`; required for `polygon`/`faces`, overrides the MTL for `obj` | none |
//! | `surfaces[].polygon` | one planar simple polygon, counter-clockwise seen from the front | — |
//! | `surfaces[].faces` | several such polygons forming one surface | — |
//! | `surfaces[].obj` | OBJ path relative to the JSON file; all its faces form this surface | — |
//! | `meshing.max_edge` | longest patch edge, scene units, finite and > 0 | none (caller decides) |
//! | `camera.position` | eye point, scene units | required in `camera` |
//! | `camera.look_at` | point the view centre passes through | required in `camera` |
//! | `camera.up` | up direction (not parallel to the view direction) | `[0, 1, 0]` |
//! | `camera.fov_deg` | vertical field of view, degrees, in (0, 180) | 40 |
//! | `camera.width`, `camera.height` | image size in pixels, each in 1..=16384 | 512, 512 |
//!
//! | `spheres[]` | render-only specular spheres `{"center", "radius", "mirror", "transmission", "ior"}` | none |
//!
//! Without `camera` the renderer picks a view of the whole scene (see `render::Camera::auto`).
//! `spheres` are read and validated by `render::extras` (the radiosity pass does not see them).
//!
//! Each surface has exactly one of `polygon`, `faces`, `obj`. Unknown keys are errors naming
//! the key. For `obj` without `material`, the OBJ's MTL materials are used; if its faces use
//! several, the surface is split into one surface per material, named `"<surface>/<mtl name>"`
//! in order of first use. OBJ rules (groups, default material, skipped zero-area faces) are in
//! the `obj` module doc; loading an `.obj` directly makes one surface per `g`/`o` group.
//!
//! Bad faces in JSON are errors; zero-area faces in OBJ files are skipped with a warning
//! (exporters emit them routinely). The errors are the variants of [`SceneError`].

mod error;
mod json;
mod obj;

pub use error::SceneError;

use std::path::{Path, PathBuf};

use meshing::Polygon;

use crate::color::Rgb;

/// A diffuse material.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Diffuse reflectance rho per channel, each in [0, 1).
    pub reflectance: Rgb,
    /// Emitted radiant exitance E per channel, W/m^2 (radiance L = E / pi), each >= 0.
    pub emission: Rgb,
}

/// A named surface: planar faces sharing one material.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    pub name: String,
    /// Index into [`Scene::materials`].
    pub material: usize,
    /// Validated faces, counter-clockwise seen from the front.
    pub faces: Vec<Polygon>,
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
    /// The file it was loaded from (None for the built-in scene).
    pub source: Option<PathBuf>,
    /// Recoverable oddities met while loading (skipped zero-area OBJ faces, ignored OBJ
    /// statements, default materials, unused materials), each naming file and line.
    pub warnings: Vec<String>,
}

impl Scene {
    /// The material of surface `s`.
    pub fn material_of(&self, s: usize) -> &Material {
        &self.materials[self.surfaces[s].material]
    }
}

/// Checks a material: reflectance finite and in [0, 1), emission finite and >= 0, per channel.
/// `kd_line`/`ke_line` locate the values in `path` when known (MTL files).
fn check_material(
    path: &Path,
    kd_line: Option<usize>,
    ke_line: Option<usize>,
    m: &Material,
) -> Result<(), SceneError> {
    if !m.reflectance.0.iter().all(|r| (0.0..1.0).contains(r)) {
        return Err(SceneError::InvalidReflectance {
            path: path.to_path_buf(),
            line: kd_line,
            material: m.name.clone(),
            reflectance: m.reflectance,
        });
    }
    if !m.emission.0.iter().all(|e| e.is_finite() && *e >= 0.0) {
        return Err(SceneError::InvalidEmission {
            path: path.to_path_buf(),
            line: ke_line,
            material: m.name.clone(),
            emission: m.emission,
        });
    }
    Ok(())
}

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
