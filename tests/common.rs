//! Shared helpers for the integration tests.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use glam::DVec3;
use radiosity::meshing::{Mesh, Patch, SurfaceId};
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

/// `radiosity solve` into `out`, quietly, with 64 rays per patch and the `extra` arguments
/// (the scene file among them, or none for the built-in Cornell box).
pub fn run_solve(out: &Path, extra: &[&str]) -> Output {
    let out = out.to_str().expect("a UTF-8 path");
    let mut args = vec!["solve", "--out", out, "--quiet", "--rays", "64"];
    args.extend_from_slice(extra);
    run_cli(&args)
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
        r#"{{"version": 1, "name": "closed_cube",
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

/// A Cornell-like box: five walls of a 5.5-unit cube open at `z = 5.5` (front faces inward),
/// a short (1.65) and a tall (3.3) block of 1.65 × 1.65 footprint turned by ∓17° (five faces
/// each, outward), every face a structured grid of quads no longer than `max_edge`.
/// About `189 / max_edge²` patches; one surface per face.
///
/// Precondition: `max_edge` finite and > 0.
pub fn cornell_like_box(max_edge: f64) -> Mesh {
    let mut b = GridBuilder::default();
    let s = 5.5;
    let o = DVec3::ZERO;
    // Walls: floor, ceiling, back, left, right; normals inward.
    b.quad(o, s * DVec3::Z, s * DVec3::X, DVec3::Y, max_edge);
    b.quad(
        s * DVec3::Y,
        s * DVec3::X,
        s * DVec3::Z,
        -DVec3::Y,
        max_edge,
    );
    b.quad(o, s * DVec3::X, s * DVec3::Y, DVec3::Z, max_edge);
    b.quad(o, s * DVec3::Y, s * DVec3::Z, DVec3::X, max_edge);
    b.quad(
        s * DVec3::X,
        s * DVec3::Z,
        s * DVec3::Y,
        -DVec3::X,
        max_edge,
    );
    let side = 1.65;
    for (centre, height, angle) in [
        (DVec3::new(3.9, 0.0, 3.9), side, -17f64.to_radians()),
        (DVec3::new(1.5, 0.0, 1.7), 2.0 * side, 17f64.to_radians()),
    ] {
        let ex = side * DVec3::new(angle.cos(), 0.0, angle.sin());
        let ez = side * DVec3::new(-angle.sin(), 0.0, angle.cos());
        let base = centre - 0.5 * ex - 0.5 * ez;
        let up = height * DVec3::Y;
        // Top, then the four sides; normals outward.
        b.quad(base + up, ex, ez, DVec3::Y, max_edge);
        b.quad(base, ex, up, -ez.normalize(), max_edge);
        b.quad(base + ez, ex, up, ez.normalize(), max_edge);
        b.quad(base, ez, up, -ex.normalize(), max_edge);
        b.quad(base + ex, ez, up, ex.normalize(), max_edge);
    }
    Mesh::new(b.vertices, b.patches, b.surfaces)
}

#[derive(Default)]
struct GridBuilder {
    vertices: Vec<DVec3>,
    patches: Vec<Patch>,
    surfaces: Vec<std::ops::Range<u32>>,
}

impl GridBuilder {
    /// The parallelogram `o + a e1 + b e2`, `a, b in [0, 1]`, as a grid of quads whose
    /// front faces `facing`.
    fn quad(&mut self, o: DVec3, e1: DVec3, e2: DVec3, facing: DVec3, max_edge: f64) {
        let (e1, e2) = if e1.cross(e2).dot(facing) >= 0.0 {
            (e1, e2)
        } else {
            (e2, e1)
        };
        let nu = (e1.length() / max_edge).ceil().max(1.0) as u32;
        let nv = (e2.length() / max_edge).ceil().max(1.0) as u32;
        let first_vertex = self.vertices.len() as u32;
        for j in 0..=nv {
            for i in 0..=nu {
                self.vertices
                    .push(o + (i as f64 / nu as f64) * e1 + (j as f64 / nv as f64) * e2);
            }
        }
        let surface = SurfaceId(self.surfaces.len() as u32);
        let first_patch = self.patches.len() as u32;
        let normal = e1.cross(e2).normalize();
        for j in 0..nv {
            for i in 0..nu {
                let v = |di: u32, dj: u32| first_vertex + (j + dj) * (nu + 1) + i + di;
                let corners = [v(0, 0), v(1, 0), v(1, 1), v(0, 1)];
                let p: Vec<DVec3> = corners.iter().map(|&c| self.vertices[c as usize]).collect();
                let area = 0.5
                    * ((p[1] - p[0]).cross(p[2] - p[0]).length()
                        + (p[2] - p[0]).cross(p[3] - p[0]).length());
                self.patches.push(Patch {
                    corners,
                    corner_count: 4,
                    surface,
                    area,
                    centroid: 0.25 * (p[0] + p[1] + p[2] + p[3]),
                    normal,
                });
            }
        }
        self.surfaces.push(first_patch..self.patches.len() as u32);
    }
}

/// Calculation points `(position, normal)` as the comma-separated JSON objects of a
/// `calculations` entry's `points` list.
pub fn points_json(points: &[(DVec3, DVec3)]) -> String {
    points
        .iter()
        .map(|(p, n)| {
            format!(
                r#"{{"position": {:?}, "normal": {:?}}}"#,
                p.to_array(),
                n.to_array()
            )
        })
        .collect::<Vec<_>>()
        .join(",")
}
