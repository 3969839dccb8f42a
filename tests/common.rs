//! Shared helpers for the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use radiosity::pipeline::{self, NoProgress, SolveOptions, Solved};
use radiosity::scene::{self, Scene};

/// A fresh temporary directory, removed when dropped.
pub fn tempdir() -> tempfile::TempDir {
    tempfile::tempdir().expect("a temporary directory")
}

/// Writes `text` to `dir/name` and returns the path.
pub fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).expect("writing a fixture");
    p
}

/// Loads a scene file, panicking with the error (tests only).
pub fn load(path: &Path) -> Scene {
    scene::load(path).unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
}

/// Runs the whole pipeline.
pub fn solve(scene: &Scene, options: &SolveOptions) -> Solved {
    pipeline::solve_scene(scene, options, &NoProgress)
        .unwrap_or_else(|e| panic!("solving {}: {e}", scene.name))
}

/// Runs the `radiosity` binary with `args`.
pub fn run_cli(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_radiosity"))
        .args(args)
        .output()
        .expect("running the radiosity binary")
}

/// The unit cube [0,1]^3 as six quads with inward normals, every wall with `reflectance` and
/// `emission`, as a JSON scene file.
pub fn closed_cube_json(reflectance: [f64; 3], emission: [f64; 3], max_edge: f64) -> String {
    let faces = cube_faces();
    let surfaces: Vec<String> = faces
        .iter()
        .map(|(name, quad)| {
            let pts: Vec<String> = quad
                .iter()
                .map(|p| format!("[{}, {}, {}]", p[0], p[1], p[2]))
                .collect();
            format!(
                r#"{{"name": "{name}", "material": "wall", "polygon": [{}]}}"#,
                pts.join(", ")
            )
        })
        .collect();
    format!(
        r#"{{"name": "closed_cube",
  "materials": {{"wall": {{"reflectance": [{}, {}, {}], "emission": [{}, {}, {}]}}}},
  "surfaces": [{}],
  "meshing": {{"max_edge": {max_edge}}}}}"#,
        reflectance[0],
        reflectance[1],
        reflectance[2],
        emission[0],
        emission[1],
        emission[2],
        surfaces.join(",\n    ")
    )
}

/// The same cube as an OBJ (one group per wall) and its MTL.
pub fn closed_cube_obj(reflectance: [f64; 3], emission: [f64; 3]) -> (String, String) {
    let mut obj = String::from("mtllib cube.mtl\n");
    let mut k = 1;
    for (name, quad) in cube_faces() {
        obj += &format!("g {name}\nusemtl wall\n");
        for p in quad {
            obj += &format!("v {} {} {}\n", p[0], p[1], p[2]);
        }
        obj += &format!("f {} {} {} {}\n", k, k + 1, k + 2, k + 3);
        k += 4;
    }
    let mtl = format!(
        "newmtl wall\nKd {} {} {}\nKe {} {} {}\n",
        reflectance[0], reflectance[1], reflectance[2], emission[0], emission[1], emission[2]
    );
    (obj, mtl)
}

/// The six walls of the unit cube, counter-clockwise seen from inside.
pub fn cube_faces() -> Vec<(&'static str, [[f64; 3]; 4])> {
    vec![
        (
            "floor",
            [[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]],
        ),
        (
            "ceiling",
            [[0., 0., 1.], [0., 1., 1.], [1., 1., 1.], [1., 0., 1.]],
        ),
        (
            "x0",
            [[0., 0., 0.], [0., 1., 0.], [0., 1., 1.], [0., 0., 1.]],
        ),
        (
            "x1",
            [[1., 0., 0.], [1., 0., 1.], [1., 1., 1.], [1., 1., 0.]],
        ),
        (
            "y0",
            [[0., 0., 0.], [0., 0., 1.], [1., 0., 1.], [1., 0., 0.]],
        ),
        (
            "y1",
            [[0., 1., 0.], [1., 1., 0.], [1., 1., 1.], [0., 1., 1.]],
        ),
    ]
}
