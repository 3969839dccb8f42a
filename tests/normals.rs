//! OBJ vertex normals (`vn`) and MTL highlight terms: parse errors name file and line, file
//! normals reach the mesh vertices interpolated exactly (corners to 1e-12), Phong renders with
//! them are smooth where flat and crease-angle shading jump, and `Ks`/`Ns` land in the
//! material's optics.

use std::f64::consts::TAU;

use glam::DVec3;
use radiosity::color::Rgb;
use radiosity::meshing::Mesh;
use radiosity::pipeline::{SolveOptions, Solved};
use radiosity::render::normals::vertex_normals;
use radiosity::render::{RenderMode, RenderOptions, Renderer};
use radiosity::sampling::Pcg32;
use radiosity::scene::{self, Scene, SceneError};
use radiosity::trace::Ray;

use crate::common;

/// Sides of the tube.
const SIDES: usize = 8;

/// The ring of the tube: unit circle points in the xz plane, `(cos a, sin a)`.
fn ring() -> Vec<[f64; 2]> {
    (0..SIDES)
        .map(|k| {
            let a = TAU * k as f64 / SIDES as f64;
            [a.cos(), a.sin()]
        })
        .collect()
}

/// An open 8-sided tube of radius 1 (inscribed in the unit cylinder about the y axis, y in
/// [0, 2]) with the cylinder's exact normals `(cos a, 0, sin a)` at its corners when `vn`,
/// material `w` (Kd 0.5), and a 1 x 1 lamp at y = 3 facing down (material `lamp`, Ke 10),
/// as an OBJ (groups `tube` and `lamp`) and its MTL.
fn tube_obj(vn: bool) -> (String, String) {
    let ring = ring();
    let mut obj = String::from("mtllib tube.mtl\ng tube\nusemtl w\n");
    for [x, z] in &ring {
        obj += &format!("v {x} 0 {z}\nv {x} 2 {z}\n");
        if vn {
            obj += &format!("vn {x} 0 {z}\n");
        }
    }
    for k in 0..SIDES {
        let l = (k + 1) % SIDES;
        // Counter-clockwise seen from outside: bottom p, top p, top q, bottom q.
        let (bp, tp, tq, bq) = (2 * k + 1, 2 * k + 2, 2 * l + 2, 2 * l + 1);
        if vn {
            let (np, nq) = (k + 1, l + 1);
            obj += &format!("f {bp}//{np} {tp}//{np} {tq}//{nq} {bq}//{nq}\n");
        } else {
            obj += &format!("f {bp} {tp} {tq} {bq}\n");
        }
    }
    obj += "g lamp\nusemtl lamp\nv 2.53 3 1.25\nv 3.53 3 1.25\nv 3.53 3 2.25\nv 2.53 3 2.25\n\
            f -4 -3 -2 -1\n";
    let mtl = "newmtl w\nKd 0.5\nnewmtl lamp\nKd 0\nKe 10\n".to_string();
    (obj, mtl)
}

/// Loads the tube scene from a fresh directory.
fn tube_scene(vn: bool) -> Scene {
    let dir = common::tempdir();
    let (obj, mtl) = tube_obj(vn);
    common::write(dir.path(), "tube.mtl", &mtl);
    common::load(&common::write(dir.path(), "tube.obj", &obj))
}

/// Meshes a scene's surfaces as the pipeline does.
fn mesh(scene: &Scene, max_edge: f64, crease_angle_deg: f64) -> Mesh {
    let options = SolveOptions {
        max_edge: Some(max_edge),
        crease_angle_deg,
        ..SolveOptions::default()
    };
    radiosity::pipeline::mesh_scene(scene, &options)
        .expect("meshing")
        .0
}

fn load_err(path: &std::path::Path) -> SceneError {
    match scene::load(path) {
        Ok(_) => panic!("{} loaded, expected an error", path.display()),
        Err(e) => e,
    }
}

/// Every normal error names the OBJ file and line, loaded directly and through a JSON `obj`
/// surface (where the JSON error wraps the OBJ one).
#[test]
fn normal_errors_name_file_and_line() {
    let dir = common::tempdir();
    let head = "v 0 0 0\nv 1 0 0\nv 1 1 0\nvn 0 0 1\n";
    let cases = [
        ("vn inf 0 1\n", "vertex normal"),
        ("vn 0 0 0\n", "vertex normal"),
        ("f 1//1 2//2 3//1\n", "normal index 2 is out of range"),
        ("f 1//-2 2//1 3//1\n", "normal index -2 is out of range"),
        ("f 1/1/1 2/1 3/1/1\n", "2 of the face's 3 corners"),
    ];
    for (k, (tail, needle)) in cases.iter().enumerate() {
        let name = format!("bad{k}.obj");
        let path = common::write(dir.path(), &name, &format!("{head}{tail}"));
        let e = load_err(&path);
        let msg = e.to_string();
        assert!(
            msg.contains(&format!("{name}:5:")) && msg.contains(needle),
            "{tail:?}: {msg}"
        );
        let json = common::write(
            dir.path(),
            &format!("bad{k}.json"),
            &format!(
                r#"{{"materials": {{"m": {{"reflectance": [0.5, 0.5, 0.5]}}}},
  "surfaces": [{{"name": "s", "material": "m", "obj": "{name}"}}]}}"#
            ),
        );
        let e = load_err(&json);
        let inner = e.innermost().to_string();
        assert!(
            e.to_string().contains(&format!("bad{k}.json"))
                && inner.contains(&format!("{name}:5:"))
                && inner.contains(needle),
            "{tail:?} via JSON: {e}"
        );
    }
    let e = load_err(&common::write(
        dir.path(),
        "partial.obj",
        &format!("{head}f 1//1 2 3\n"),
    ));
    assert!(
        matches!(
            e,
            SceneError::PartialFaceNormals {
                line: 5,
                with_normal: 1,
                corners: 3,
                ..
            }
        ),
        "{e:?}"
    );
}

/// A face whose normals point to its back side loads without them, with a warning naming
/// the line; faces keep their normals aligned past a skipped zero-area face; JSON `obj`
/// surfaces carry the normals too.
#[test]
fn flipped_and_skipped_faces_keep_normals_aligned() {
    let dir = common::tempdir();
    let text = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nvn 0 0 1\nvn 0.6 0 0.8\n\
                f 1//1 2//1 5//1\nf 1//1 2//1 3//1\nf 1//2 3//2 4//-2\nf 3//1 2//1 1//1\n";
    let obj = common::write(dir.path(), "t.obj", text);
    let s = common::load(&obj);
    let surface = &s.surfaces[0];
    assert_eq!(
        surface.faces.len(),
        3,
        "zero-area face 8 skipped: {:?}",
        s.warnings
    );
    let n = &surface.normals;
    assert_eq!(n.len(), 3, "one entry per face: {n:?}");
    assert_eq!(n[0].as_deref(), Some(&[DVec3::Z; 3][..]));
    let tilted = DVec3::new(0.6, 0.0, 0.8);
    assert_eq!(n[1].as_deref(), Some(&[tilted, tilted, DVec3::Z][..]));
    assert_eq!(
        n[2], None,
        "face 11 winds clockwise: its +z normals are behind it"
    );
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("t.obj:11:") && w.contains("back side")),
        "{:?}",
        s.warnings
    );
    assert!(
        s.warnings.iter().any(|w| w.contains("t.obj:8:")),
        "{:?}",
        s.warnings
    );
    let json = common::write(
        dir.path(),
        "t.json",
        r#"{"materials": {"m": {"reflectance": [0.5, 0.5, 0.5]}},
  "surfaces": [{"name": "s", "material": "m", "obj": "t.obj"}]}"#,
    );
    let j = common::load(&json);
    assert_eq!(j.surfaces[0].faces, surface.faces);
    assert_eq!(j.surfaces[0].normals, surface.normals);
}

/// MTL `Ks` and `Ns` become `optics.specular` and `optics.shininess`; `d`, `Ni`, `illum`
/// change nothing; a `Ks` above 1 is an error naming the MTL file and line.
#[test]
fn mtl_highlight_terms_land_in_optics() {
    let dir = common::tempdir();
    let obj = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nusemtl shiny\nf 1 2 3\n";
    common::write(
        dir.path(),
        "m.mtl",
        "newmtl shiny\nKd 0.4 0.5 0.6\nKs 0.3\nNs 250\nd 0.5\nNi 1.33\nillum 2\n",
    );
    let s = common::load(&common::write(dir.path(), "a.obj", obj));
    let m = &s.materials[s.surfaces[0].material];
    assert_eq!(m.optics.specular, Rgb::splat(0.3));
    assert_eq!(m.optics.shininess, 250.0);
    let defaults = scene::Optics::default();
    assert_eq!(
        (m.optics.mirror, m.optics.transmission, m.optics.ior),
        (defaults.mirror, defaults.transmission, defaults.ior),
        "d, Ni and illum are ignored"
    );
    assert_eq!(m.reflectance, Rgb::new(0.4, 0.5, 0.6));

    common::write(
        dir.path(),
        "bad.mtl",
        "newmtl shiny\nKd 0.5\nNs 20\nKs 1.5 0.5 0.5\n",
    );
    let e = load_err(&common::write(
        dir.path(),
        "b.obj",
        &obj.replace("m.mtl", "bad.mtl"),
    ));
    let msg = e.to_string();
    assert!(
        matches!(e, SceneError::InvalidMtlOptics { line: 4, .. })
            && msg.contains("bad.mtl:4:")
            && msg.contains("shiny")
            && msg.contains("specular"),
        "{msg}"
    );
}

/// The chord of facet `k` nearest to `p` (in xz) and the parameter `s` of `p` along it.
fn on_tube(p: DVec3) -> (usize, f64) {
    let ring = ring();
    let xz = glam::DVec2::new(p.x, p.z);
    (0..SIDES)
        .map(|k| {
            let a = glam::DVec2::from_array(ring[k]);
            let b = glam::DVec2::from_array(ring[(k + 1) % SIDES]);
            let s = ((xz - a).dot(b - a) / (b - a).length_squared()).clamp(0.0, 1.0);
            (k, s, (a + s * (b - a)).distance(xz))
        })
        .min_by(|x, y| x.2.total_cmp(&y.2))
        .map(|(k, s, _)| (k, s))
        .expect("8 facets")
}

/// At every mesh vertex of the tube the shading normal is the file normals interpolated:
/// `normalize((1 - s) n_p + s n_q)` at parameter `s` along the facet's chord from corner `p`
/// to `q` (the fan interpolation of a quad whose corner normals depend only on the column), so
/// the cylinder's exact normal `(cos a, 0, sin a)` at the corners, to 1e-12. With a crease
/// angle of 0 every facet has its own vertices, so crease-angle normals would be the flat facet
/// normals; the file normals win. Without `vn`, the same mesh gives those flat normals.
#[test]
fn file_normals_are_interpolated_at_mesh_vertices() {
    let ring = ring();
    let n = |k: usize| DVec3::new(ring[k % SIDES][0], 0.0, ring[k % SIDES][1]);
    for vn in [true, false] {
        let scene = tube_scene(vn);
        assert_eq!(scene.surfaces[0].name, "tube");
        assert_eq!(scene.surfaces[0].normals.len(), if vn { SIDES } else { 0 });
        let mesh = mesh(&scene, 0.3, 0.0);
        let normals = vertex_normals(&scene, &mesh);
        let tube = mesh.surface_patches[0].clone();
        let mut checked = 0;
        let mut corners = 0;
        let mut worst: f64 = 0.0;
        for v in 0..mesh.vertices.len() as u32 {
            let around = mesh.patches_around(v);
            if around.is_empty() || !around.iter().all(|p| tube.contains(p)) {
                continue;
            }
            let p = mesh.vertices[v as usize];
            let got = DVec3::from_array(normals[v as usize]);
            let (k, s) = on_tube(p);
            let expected = if vn {
                ((1.0 - s) * n(k) + s * n(k + 1)).normalize()
            } else {
                mesh.patches[around[0] as usize].normal
            };
            let err = (got - expected).length();
            worst = worst.max(err);
            assert!(
                err <= 1e-12,
                "vn {vn}: vertex {v} at {p} (facet {k}, s {s}): got {got}, expected {expected}"
            );
            if vn && !(1e-12..=1.0 - 1e-12).contains(&s) {
                let a = TAU * (k as f64 + s.round()) / SIDES as f64;
                let exact = DVec3::new(a.cos(), 0.0, a.sin());
                assert!(
                    (got - exact).length() <= 1e-12,
                    "corner at {p}: {got} vs the cylinder's {exact}"
                );
                corners += 1;
            }
            checked += 1;
        }
        // Each facet has its own vertices (crease angle 0), at least its 4 corners and a few
        // columns of subdivision vertices (chord 0.77, height 2, max_edge 0.3).
        assert!(
            checked >= 8 * 4 * 8,
            "vn {vn}: only {checked} vertices checked"
        );
        if vn {
            assert!(
                corners >= 8 * 2 * 8,
                "only {corners} vertices on facet sides"
            );
        }
        eprintln!("vn {vn}: {checked} vertices, worst error {worst:.2e}");
    }
}

/// A non-convex (L-shaped) face with distinct corner normals: mean value interpolation gives
/// the corner normals exactly at mesh vertices on the corners and the normalised linear
/// interpolation at vertices on the edges, to 1e-12; inside, unit normals on the front side.
#[test]
fn non_convex_face_normals_are_exact_at_corners_and_linear_on_edges() {
    let dir = common::tempdir();
    let corners = [[0., 0.], [2., 0.], [2., 1.], [1., 1.], [1., 2.], [0., 2.]];
    let tilt = [
        [0.3, 0.0],
        [-0.2, 0.1],
        [0.0, 0.4],
        [0.5, -0.5],
        [-0.1, -0.3],
        [0.2, 0.2],
    ];
    let mut text = String::new();
    for [x, y] in corners {
        text += &format!("v {x} {y} 0\n");
    }
    for [a, b] in tilt {
        text += &format!("vn {a} {b} 1\n");
    }
    text += "f 1//1 2//2 3//3 4//4 5//5 6//6\n";
    let scene = common::load(&common::write(dir.path(), "ell.obj", &text));
    let mesh = mesh(&scene, 0.25, 30.0);
    let normals = vertex_normals(&scene, &mesh);
    let corner = |i: usize| DVec3::new(corners[i % 6][0], corners[i % 6][1], 0.0);
    let file_normal = |i: usize| DVec3::new(tilt[i % 6][0], tilt[i % 6][1], 1.0).normalize();
    let (mut at_corners, mut on_edges, mut inside) = (0, 0, 0);
    for (v, p) in mesh.vertices.iter().enumerate() {
        let got = DVec3::from_array(normals[v]);
        let edge = (0..6).find_map(|i| {
            let (a, b) = (corner(i), corner(i + 1));
            let t = (*p - a).dot(b - a) / (b - a).length_squared();
            let off = (a + t * (b - a)).distance(*p);
            ((0.0..=1.0).contains(&t) && off <= 1e-12).then_some((i, t))
        });
        match edge {
            Some((i, t)) => {
                let expected = ((1.0 - t) * file_normal(i) + t * file_normal(i + 1)).normalize();
                assert!(
                    (got - expected).length() <= 1e-12,
                    "vertex at {p} (edge {i}, t {t}): {got} vs {expected}"
                );
                if t == 0.0 || t == 1.0 {
                    at_corners += 1;
                } else {
                    on_edges += 1;
                }
            }
            None => {
                assert!(
                    (got.length() - 1.0).abs() <= 1e-12 && got.z > 0.0,
                    "vertex at {p}: {got}"
                );
                inside += 1;
            }
        }
    }
    assert!(
        at_corners >= 6 && on_edges >= 24 && inside >= 10,
        "corners {at_corners}, edge vertices {on_edges}, inner {inside}"
    );
}

/// Phong mode with file normals is continuous across the edge between two facets of the
/// tube (45 degrees apart, split by a crease angle of 0), where gather mode and Phong mode with
/// crease-angle normals (the same tube without `vn`) jump. The tube is convex, the lamp
/// reflects nothing and lies in front of both facets' planes, so the values are direct light
/// only, without noise.
#[test]
fn phong_with_file_normals_is_smooth_across_facets() {
    let ring = ring();
    let options = SolveOptions {
        max_edge: Some(0.5),
        crease_angle_deg: 0.0,
        ..SolveOptions::default()
    };
    let at = |scene: &Scene, solved: &Solved, mode: RenderMode, k: usize, s: f64| {
        let (p, q) = (ring[k], ring[(k + 1) % SIDES]);
        let point = DVec3::new(p[0] + s * (q[0] - p[0]), 1.0, p[1] + s * (q[1] - p[1]));
        let origin = point + 3.0 * DVec3::new(q[0], 0.0, q[1]);
        let r = Renderer::new(
            scene,
            solved,
            RenderOptions {
                mode,
                ..RenderOptions::default()
            },
        )
        .expect("valid options");
        r.radiance(
            &Ray::new(origin, (point - origin).normalize()),
            &mut Pcg32::new(1, 0),
        )
        .radiance[0]
    };
    let (with_vn, without_vn) = (tube_scene(true), tube_scene(false));
    let (solved_vn, solved_flat) = (
        common::solve(&with_vn, &options),
        common::solve(&without_vn, &options),
    );
    // Facets 0 and 1 share the column at ring[1]; sample just either side of it.
    for (scene, solved, mode, smooth) in [
        (&with_vn, &solved_vn, RenderMode::Phong, true),
        (&with_vn, &solved_vn, RenderMode::Gather, false),
        (&without_vn, &solved_flat, RenderMode::Phong, false),
    ] {
        let (a, b) = (
            at(scene, solved, mode, 0, 0.999),
            at(scene, solved, mode, 1, 0.001),
        );
        let jump = (a - b).abs() / (0.5 * (a + b));
        let vn = !scene.surfaces[0].normals.is_empty();
        eprintln!("{mode:?}, vn {vn}: {a} vs {b}, jump {jump:.2e}");
        assert!(a > 0.0 && b > 0.0, "{mode:?}, vn {vn}: lit facets {a} {b}");
        if smooth {
            assert!(
                jump < 2e-3,
                "{mode:?}, vn {vn}: jump {jump:.4} across the facet edge ({a} vs {b})"
            );
        } else {
            assert!(
                jump > 0.05,
                "{mode:?}, vn {vn}: flat normals should jump, got {jump:.4}"
            );
        }
    }
}
