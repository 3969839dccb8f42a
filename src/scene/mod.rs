//! Scenes: materials and surfaces, loaded from a JSON scene file or an OBJ/MTL pair, and the
//! built-in Cornell box.
//!
//! Loading validates everything a later stage relies on (finite coordinates, planar simple
//! faces, reflectance in [0, 1), emission >= 0) and names the file, line and surface in every
//! error. Nothing here panics on bad input.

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

/// A loaded, validated scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub name: String,
    pub materials: Vec<Material>,
    pub surfaces: Vec<Surface>,
    /// `meshing.max_edge` from the scene file, in scene units, if it gives one.
    pub max_edge: Option<f64>,
    /// The file it was loaded from (None for the built-in scene).
    pub source: Option<PathBuf>,
}

impl Scene {
    /// The material of surface `s`.
    pub fn material_of(&self, s: usize) -> &Material {
        &self.materials[self.surfaces[s].material]
    }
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
