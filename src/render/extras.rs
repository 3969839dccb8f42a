//! Render-only additions a JSON scene file may carry: the top-level `spheres` list of specular
//! spheres ([`super::whitted`]). The scene loader accepts the key; this module reads and
//! validates it (each entry `{"center": [x, y, z], "radius": r, "mirror": k_r,
//! "transmission": k_t, "ior": n, "specular": k_s, "shininess": n_s}`; `mirror`,
//! `transmission` and `specular` default to 0, `ior` to 1.5, `shininess` to 32; unknown keys
//! are errors).

use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::Deserialize;

use super::sphere::Sphere;
use super::whitted::{SpecularError, SpecularSphere};

/// Why the render-only part of a scene file is unusable.
#[derive(Debug, thiserror::Error)]
pub enum ExtrasError {
    #[error("{}: cannot read the file: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}:{line}:{column}: {message}", path.display())]
    Json {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{}: spheres: {error}", path.display())]
    Sphere { path: PathBuf, error: SpecularError },
}

#[derive(Deserialize)]
struct File {
    #[serde(default)]
    spheres: Vec<SphereFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SphereFile {
    center: [f64; 3],
    radius: f64,
    #[serde(default)]
    mirror: f64,
    #[serde(default)]
    transmission: f64,
    #[serde(default = "default_ior")]
    ior: f64,
    #[serde(default)]
    specular: f64,
    #[serde(default = "default_shininess")]
    shininess: f64,
}

fn default_shininess() -> f64 {
    crate::scene::Optics::default().shininess
}

fn default_ior() -> f64 {
    1.5
}

/// The specular spheres of JSON scene `text` (`path` names it in errors).
///
/// # Errors
/// [`ExtrasError::Json`] with line and column, or [`ExtrasError::Sphere`] naming the sphere.
pub fn parse_spheres(text: &str, path: &Path) -> Result<Vec<SpecularSphere>, ExtrasError> {
    let file: File = serde_json::from_str(text).map_err(|e| ExtrasError::Json {
        path: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    })?;
    file.spheres
        .into_iter()
        .enumerate()
        .map(|(i, s)| {
            let sphere = SpecularSphere {
                sphere: Sphere {
                    center: DVec3::from_array(s.center),
                    radius: s.radius,
                },
                mirror: s.mirror,
                transmission: s.transmission,
                ior: s.ior,
                specular: s.specular,
                shininess: s.shininess,
            };
            sphere.check(i).map_err(|error| ExtrasError::Sphere {
                path: path.to_path_buf(),
                error,
            })?;
            Ok(sphere)
        })
        .collect()
}

/// The specular spheres of the JSON scene file at `path` (none for other formats).
///
/// # Errors
/// As [`parse_spheres`], or [`ExtrasError::Io`].
pub fn load_spheres(path: &Path) -> Result<Vec<SpecularSphere>, ExtrasError> {
    let is_json = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    if !is_json {
        return Ok(Vec::new());
    }
    let text = std::fs::read_to_string(path).map_err(|error| ExtrasError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    parse_spheres(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spheres_parse_with_defaults_and_are_validated() {
        let p = Path::new("s.json");
        let s = parse_spheres(
            r#"{"surfaces": [], "spheres": [{"center": [1, 2, 3], "radius": 0.5, "mirror": 0.8}]}"#,
            p,
        )
        .unwrap();
        assert_eq!(s.len(), 1);
        assert_eq!((s[0].mirror, s[0].transmission, s[0].ior), (0.8, 0.0, 1.5));
        assert!(parse_spheres(r#"{"surfaces": []}"#, p).unwrap().is_empty());
        assert!(matches!(
            parse_spheres(
                r#"{"spheres": [{"center": [0, 0, 0], "radius": 1, "mirror": 0.6, "transmission": 0.6}]}"#,
                p
            ),
            Err(ExtrasError::Sphere {
                error: SpecularError::Coefficients { index: 0, .. },
                ..
            })
        ));
        assert!(matches!(
            parse_spheres(r#"{"spheres": [{"centre": [0, 0, 0], "radius": 1}]}"#, p),
            Err(ExtrasError::Json { line: 1, .. })
        ));
    }
}
