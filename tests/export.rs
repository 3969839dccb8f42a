//! Geometry exports read back by independent readers: PLY by `ply-rs-bw`, glTF and GLB by the
//! `gltf` crate. Expected values come from the input arrays and an independent sRGB formula,
//! never from the writers' own helpers.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use glam::DVec3;
use radiosity::color::Rgb;
use radiosity::export::{write_exports, ExportFormat, VertexExport};
use radiosity::meshing::{Mesh, Patch, SurfaceId};

/// A hand-built mesh: surface 0 "floor" (two quads and a triangle in z = 0, facing +z) and
/// surface 1 "tilted wall" (a quad and a triangle in a plane with normal (0, -1, 1)/sqrt 2).
fn small_mesh() -> Mesh {
    let v = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
    let vertices = vec![
        v(0.0, 0.0, 0.0),
        v(1.0, 0.0, 0.0),
        v(2.0, 0.0, 0.0),
        v(0.0, 1.0, 0.0),
        v(1.0, 1.0, 0.0),
        v(2.0, 1.0, 0.0),
        v(3.0, 0.5, 0.0),
        // Surface 1 has its own vertices, even where positions coincide with surface 0.
        v(0.0, 2.0, 0.0),
        v(1.0, 2.0, 0.0),
        v(1.0, 3.0, 1.0),
        v(0.0, 3.0, 1.0),
        v(2.0, 2.0, 0.0),
    ];
    let corners: [(&[u32], u32); 5] = [
        (&[0, 1, 4, 3], 0),
        (&[1, 2, 5, 4], 0),
        (&[2, 6, 5], 0),
        (&[7, 8, 9, 10], 1),
        (&[8, 11, 9], 1),
    ];
    let patches = corners
        .iter()
        .map(|&(c, s)| patch(&vertices, c, s))
        .collect();
    Mesh::new(vertices, patches, vec![0..3, 3..5])
}

/// A patch with area, centroid and normal computed by Newell's method from its corners.
fn patch(vertices: &[DVec3], c: &[u32], surface: u32) -> Patch {
    let p: Vec<DVec3> = c.iter().map(|&i| vertices[i as usize]).collect();
    let mut twice_area = DVec3::ZERO;
    for k in 0..p.len() {
        twice_area += p[k].cross(p[(k + 1) % p.len()]);
    }
    let mut corners = [0; 4];
    corners[..c.len()].copy_from_slice(c);
    Patch {
        corners,
        corner_count: c.len() as u8,
        surface: SurfaceId(surface),
        area: twice_area.length() / 2.0,
        centroid: p.iter().copied().sum::<DVec3>() / p.len() as f64,
        normal: twice_area.normalize(),
    }
}

/// A grid of `n x n` unit quads in z = 0: `(n + 1)^2` vertices, one surface.
fn grid_mesh(n: u32) -> Mesh {
    let mut vertices = Vec::new();
    for j in 0..=n {
        for i in 0..=n {
            vertices.push(DVec3::new(f64::from(i), f64::from(j), 0.0));
        }
    }
    let id = |i: u32, j: u32| j * (n + 1) + i;
    let mut patches = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let c = [id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)];
            patches.push(patch(&vertices, &c, 0));
        }
    }
    let np = patches.len() as u32;
    let surfaces: Vec<std::ops::Range<u32>> = std::iter::once(0..np).collect();
    Mesh::new(vertices, patches, surfaces)
}

/// Arbitrary but varied values: some saturate at exposure 0.7, some fall in the linear sRGB
/// segment, one channel is exactly 0.
fn values(n: usize, seed: f64) -> Vec<Rgb> {
    (0..n)
        .map(|i| {
            let x = i as f64 + seed;
            Rgb::new(
                0.05 + 0.37 * x,
                (2.0 - 0.1 * x).abs() * 0.3,
                if i % 4 == 0 { 0.0 } else { 0.001 * x },
            )
        })
        .collect()
}

/// Owned arrays behind a [`VertexExport`].
struct Fixture {
    mesh: Mesh,
    names: Vec<String>,
    vertex_radiosity: Vec<Rgb>,
    vertex_irradiance: Vec<Rgb>,
    patch_radiosity: Vec<Rgb>,
    exposure: f64,
}

impl Fixture {
    fn new(mesh: Mesh) -> Fixture {
        let nv = mesh.vertices.len();
        let np = mesh.patches.len();
        Fixture {
            names: vec!["floor".to_string(), "tilted wall".to_string()],
            vertex_radiosity: values(nv, 0.0),
            vertex_irradiance: values(nv, 0.5).iter().map(|v| v.map(|x| 3.0 * x)).collect(),
            patch_radiosity: values(np, 0.25),
            exposure: 0.7,
            mesh,
        }
    }

    fn input(&self) -> VertexExport<'_> {
        VertexExport {
            mesh: &self.mesh,
            surface_names: &self.names,
            vertex_radiosity: &self.vertex_radiosity,
            vertex_irradiance: &self.vertex_irradiance,
            patch_radiosity: &self.patch_radiosity,
            exposure: self.exposure,
            metadata: serde_json::json!({ "solver": "test", "form_factor_rays": 128 }),
        }
    }
}

/// IEC 61966-2-1 encoding, written out independently of the library.
fn srgb(linear: f64) -> f64 {
    let x = linear.clamp(0.0, 1.0);
    if x <= 0.0031308 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

fn expected_srgb8(rgb: Rgb, exposure: f64) -> [u8; 3] {
    rgb.0.map(|c| (255.0 * srgb(exposure * c)).round() as u8)
}

fn f32s(v: Rgb) -> [f32; 3] {
    v.0.map(|x| x as f32)
}

/// The list of file names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// A directory under the build's target dir that `.ci/validate-exports` can check afterwards.
fn check_dir(sub: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("export-check")
        .join(sub);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

mod ply {
    use super::*;
    use ply_rs_bw::parser::Parser;
    use ply_rs_bw::ply::{DefaultElement, Property};

    fn float(e: &DefaultElement, name: &str) -> f32 {
        match e.get(name) {
            Some(Property::Float(x)) => *x,
            other => panic!("property {name}: expected float, got {other:?}"),
        }
    }

    fn uchar(e: &DefaultElement, name: &str) -> u8 {
        match e.get(name) {
            Some(Property::UChar(x)) => *x,
            other => panic!("property {name}: expected uchar, got {other:?}"),
        }
    }

    /// Reads a PLY back and checks every value against the input.
    fn check(path: &Path, f: &Fixture) {
        let mut file = std::fs::File::open(path).unwrap();
        let ply = Parser::<DefaultElement>::new()
            .read_ply(&mut file)
            .unwrap_or_else(|e| panic!("{} does not parse: {e}", path.display()));
        let mesh = &f.mesh;
        let vertex_def = &ply.header.elements["vertex"];
        let names: Vec<&str> = vertex_def.properties.keys().map(String::as_str).collect();
        assert_eq!(
            names,
            [
                "x",
                "y",
                "z",
                "nx",
                "ny",
                "nz",
                "radiosity_r",
                "radiosity_g",
                "radiosity_b",
                "irradiance_r",
                "irradiance_g",
                "irradiance_b",
                "red",
                "green",
                "blue"
            ],
            "vertex property names are a contract"
        );
        assert!(
            ply.header.comments.iter().any(|c| c.contains("W/m^2")),
            "header comments state units: {:?}",
            ply.header.comments
        );
        assert!(
            ply.header
                .comments
                .iter()
                .any(|c| c.contains("surface_id 1: tilted wall")),
            "header names surfaces: {:?}",
            ply.header.comments
        );
        let vertices = &ply.payload["vertex"];
        assert_eq!(vertices.len(), mesh.vertices.len());
        for (i, e) in vertices.iter().enumerate() {
            let p = mesh.vertices[i].as_vec3().to_array();
            assert_eq!(
                [float(e, "x"), float(e, "y"), float(e, "z")],
                p,
                "vertex {i}"
            );
            let surface = mesh.patches[mesh.patches_around(i as u32)[0] as usize].normal;
            let n = [float(e, "nx"), float(e, "ny"), float(e, "nz")];
            for k in 0..3 {
                assert!(
                    (f64::from(n[k]) - surface[k]).abs() < 1e-7,
                    "vertex {i} normal {n:?} vs planar surface normal {surface}"
                );
            }
            let b = [
                float(e, "radiosity_r"),
                float(e, "radiosity_g"),
                float(e, "radiosity_b"),
            ];
            assert_eq!(b, f32s(f.vertex_radiosity[i]), "radiosity of vertex {i}");
            let h = [
                float(e, "irradiance_r"),
                float(e, "irradiance_g"),
                float(e, "irradiance_b"),
            ];
            assert_eq!(h, f32s(f.vertex_irradiance[i]), "irradiance of vertex {i}");
            let c = [uchar(e, "red"), uchar(e, "green"), uchar(e, "blue")];
            assert_eq!(
                c,
                expected_srgb8(f.vertex_radiosity[i], f.exposure),
                "colour of vertex {i} with B = {:?}",
                f.vertex_radiosity[i]
            );
        }
        let faces = &ply.payload["face"];
        assert_eq!(faces.len(), mesh.patches.len());
        for (i, (e, p)) in faces.iter().zip(&mesh.patches).enumerate() {
            let want: Vec<i32> = p.corners().iter().map(|&c| c as i32).collect();
            match e.get("vertex_indices") {
                Some(Property::ListInt(got)) => assert_eq!(got, &want, "face {i}"),
                other => panic!("face {i}: vertex_indices is {other:?}"),
            }
            let b = [
                float(e, "radiosity_r"),
                float(e, "radiosity_g"),
                float(e, "radiosity_b"),
            ];
            assert_eq!(b, f32s(f.patch_radiosity[i]), "radiosity of face {i}");
            assert_eq!(
                e.get("surface_id"),
                Some(&Property::Int(p.surface.0 as i32)),
                "face {i}"
            );
        }
    }

    #[test]
    fn binary_and_ascii_read_back_exactly() {
        let f = Fixture::new(small_mesh());
        for ascii in [false, true] {
            let dir = check_dir(if ascii { "ply-ascii" } else { "ply-binary" });
            let written = write_exports(&dir, "small", &[ExportFormat::Ply], &f.input(), ascii)
                .expect("export");
            assert_eq!(written, [dir.join("small.ply")]);
            let head = std::fs::read(&written[0]).unwrap();
            let format = if ascii {
                &b"ply\nformat ascii 1.0\n"[..]
            } else {
                &b"ply\nformat binary_little_endian 1.0\n"[..]
            };
            assert!(head.starts_with(format), "ascii = {ascii}");
            check(&written[0], &f);
            assert_eq!(listing(&dir), ["small.ply"], "no temporary file left");
        }
    }

    #[test]
    fn extreme_values_survive_ascii() {
        let mut f = Fixture::new(small_mesh());
        f.vertex_radiosity[1] = Rgb::new(1e-30, 3.0e12, 1.0 / 3.0);
        f.vertex_irradiance[2] = Rgb::new(f64::from(f32::MAX), 1e-40, 0.1);
        let dir = check_dir("ply-extreme");
        let path = &write_exports(&dir, "x", &[ExportFormat::Ply], &f.input(), true).unwrap()[0];
        check(path, &f);
    }
}

mod gltf_files {
    use super::*;
    use gltf::mesh::Semantic;

    /// The vertex colours of a PLY export of `f`, read back by `ply-rs-bw`.
    fn ply_colours(f: &Fixture) -> Vec<[u8; 3]> {
        let tmp = tempfile::tempdir().unwrap();
        let path =
            &write_exports(tmp.path(), "c", &[ExportFormat::Ply], &f.input(), false).unwrap()[0];
        let mut file = std::fs::File::open(path).unwrap();
        let ply = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new()
            .read_ply(&mut file)
            .unwrap();
        ply.payload["vertex"]
            .iter()
            .map(|e| {
                ["red", "green", "blue"].map(|c| match e.get(c) {
                    Some(ply_rs_bw::ply::Property::UChar(x)) => *x,
                    other => panic!("{c}: {other:?}"),
                })
            })
            .collect()
    }

    /// Reads a float VEC3 accessor by hand from the imported buffers.
    fn vec3s(accessor: gltf::Accessor<'_>, buffers: &[gltf::buffer::Data]) -> Vec<[f32; 3]> {
        gltf::accessor::Iter::<[f32; 3]>::new(accessor, |b| Some(&buffers[b.index()].0[..]))
            .expect("accessor data")
            .collect()
    }

    /// The raw glTF JSON: the file itself, or the GLB's JSON chunk after checking the layout.
    fn raw_json(path: &Path) -> serde_json::Value {
        let bytes = std::fs::read(path).unwrap();
        if path.extension().unwrap() == "gltf" {
            return serde_json::from_slice(&bytes).unwrap();
        }
        let u32_at = |o: usize| u32::from_le_bytes(bytes[o..o + 4].try_into().unwrap()) as usize;
        assert_eq!(&bytes[..4], b"glTF");
        assert_eq!(u32_at(4), 2, "GLB version");
        assert_eq!(
            u32_at(8),
            bytes.len(),
            "GLB header length is the file length"
        );
        let json_len = u32_at(12);
        assert_eq!(u32_at(16), 0x4E4F_534A, "first chunk is JSON");
        assert_eq!(json_len % 4, 0, "JSON chunk padded to 4 bytes");
        let json: serde_json::Value = serde_json::from_slice(&bytes[20..20 + json_len]).unwrap();
        let bin_at = 20 + json_len;
        if json.get("buffers").is_none() {
            assert_eq!(bin_at, bytes.len(), "no buffer, no BIN chunk");
            return json;
        }
        let bin_len = u32_at(bin_at);
        assert_eq!(bin_len % 4, 0, "BIN chunk padded to 4 bytes");
        assert_eq!(u32_at(bin_at + 4), 0x004E_4942, "second chunk is BIN");
        assert_eq!(
            bin_at + 8 + bin_len,
            bytes.len(),
            "nothing after the BIN chunk"
        );
        let declared = json["buffers"][0]["byteLength"].as_u64().unwrap() as usize;
        assert!(
            declared <= bin_len && bin_len - declared < 4,
            "buffer byteLength {declared} vs BIN chunk {bin_len}"
        );
        json
    }

    /// Loads a glTF or GLB and checks every surface against the input and against
    /// `ply_colours`, the red/green/blue read back from a PLY of the same input.
    fn check(path: &Path, f: &Fixture, ply_colours: &[[u8; 3]]) {
        let (doc, buffers, _) =
            gltf::import(path).unwrap_or_else(|e| panic!("{} does not load: {e}", path.display()));
        let mesh = &f.mesh;
        let json = raw_json(path);
        let extras = &json["asset"]["extras"];
        assert_eq!(extras["units"]["radiosity"], "W/m^2");
        assert_eq!(extras["metadata"]["form_factor_rays"], 128);
        assert_eq!(extras["exposure"], f.exposure);
        assert_eq!(
            json["extensionsUsed"],
            serde_json::json!(["KHR_materials_unlit"])
        );

        let scene = doc.default_scene().expect("default scene");
        let nodes: Vec<_> = scene.nodes().collect();
        assert_eq!(
            nodes.len(),
            mesh.surface_patches.len(),
            "one node per surface"
        );
        for (s, node) in nodes.iter().enumerate() {
            let gmesh = node.mesh().expect("node has a mesh");
            assert_eq!(node.name(), Some(f.names[s].as_str()));
            assert_eq!(gmesh.name(), Some(f.names[s].as_str()));
            let prims: Vec<_> = gmesh.primitives().collect();
            assert_eq!(prims.len(), 1);
            let prim = &prims[0];
            assert!(prim.material().unlit(), "surface {s}: unlit material");

            // The surface's own vertices, by exact f32 position (unique within a surface).
            let range = mesh.surface_patches[s].clone();
            let patches = &mesh.patches[range.start as usize..range.end as usize];
            let mut global: HashMap<[u32; 3], u32> = HashMap::new();
            for p in patches {
                for &c in p.corners() {
                    let key = mesh.vertices[c as usize]
                        .as_vec3()
                        .to_array()
                        .map(f32::to_bits);
                    global.insert(key, c);
                }
            }
            let position = prim.get(&Semantic::Positions).expect("POSITION");
            let positions = vec3s(position.clone(), &buffers);
            assert_eq!(positions.len(), global.len(), "surface {s}: vertex count");
            let ids: Vec<u32> = positions
                .iter()
                .map(|p| global[&p.map(f32::to_bits)])
                .collect();

            let raw = &json["accessors"][position.index()];
            for k in 0..3 {
                let lo = positions.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min);
                let hi = positions
                    .iter()
                    .map(|p| p[k])
                    .fold(f32::NEG_INFINITY, f32::max);
                assert_eq!(
                    raw["min"][k].as_f64(),
                    Some(f64::from(lo)),
                    "surface {s} min"
                );
                assert_eq!(
                    raw["max"][k].as_f64(),
                    Some(f64::from(hi)),
                    "surface {s} max"
                );
            }

            let normals = vec3s(prim.get(&Semantic::Normals).expect("NORMAL"), &buffers);
            let colors = vec3s(prim.get(&Semantic::Colors(0)).expect("COLOR_0"), &buffers);
            let radiosity = vec3s(
                prim.get(&Semantic::Extras("RADIOSITY".into()))
                    .expect("_RADIOSITY"),
                &buffers,
            );
            let irradiance = vec3s(
                prim.get(&Semantic::Extras("IRRADIANCE".into()))
                    .expect("_IRRADIANCE"),
                &buffers,
            );
            for (l, &v) in ids.iter().enumerate() {
                let v = v as usize;
                let n = patches[0].normal;
                for k in 0..3 {
                    assert!((f64::from(normals[l][k]) - n[k]).abs() < 1e-7, "normal {l}");
                }
                assert_eq!(
                    radiosity[l],
                    f32s(f.vertex_radiosity[v]),
                    "_RADIOSITY of {v}"
                );
                assert_eq!(
                    irradiance[l],
                    f32s(f.vertex_irradiance[v]),
                    "_IRRADIANCE of {v}"
                );
                let want8 = ply_colours[v];
                for k in 0..3 {
                    let linear = (f.exposure * f.vertex_radiosity[v][k]).clamp(0.0, 1.0);
                    let c = f64::from(colors[l][k]);
                    assert!(
                        (c - linear).abs() <= 1e-7,
                        "COLOR_0 of vertex {v}[{k}] = {c}, want {linear}"
                    );
                    // The PLY colour is this colour's 8-bit sRGB encoding.
                    let enc = 255.0 * srgb(c);
                    assert!(
                        (enc - f64::from(want8[k])).abs() <= 0.5 + 1e-4,
                        "COLOR_0 {c} encodes to {enc}, PLY has {}",
                        want8[k]
                    );
                }
            }

            let indices: Vec<u32> = prim
                .reader(|b| Some(&buffers[b.index()].0[..]))
                .read_indices()
                .expect("indices")
                .into_u32()
                .collect();
            let want: Vec<u32> = patches
                .iter()
                .flat_map(|p| p.triangles())
                .flatten()
                .collect();
            let got: Vec<u32> = indices.iter().map(|&i| ids[i as usize]).collect();
            assert_eq!(got, want, "surface {s}: triangle fans of the patches");
        }
    }

    #[test]
    fn gltf_and_glb_load_with_the_gltf_crate() {
        let f = Fixture::new(small_mesh());
        let dir = check_dir("gltf");
        // A stem with a space exercises the percent-encoded buffer URI.
        let written = write_exports(
            &dir,
            "small scene",
            &[ExportFormat::Gltf, ExportFormat::Glb, ExportFormat::Gltf],
            &f.input(),
            false,
        )
        .expect("export");
        assert_eq!(
            written,
            [
                dir.join("small scene.gltf"),
                dir.join("small scene.bin"),
                dir.join("small scene.glb")
            ]
        );
        assert_eq!(
            listing(&dir),
            ["small scene.bin", "small scene.glb", "small scene.gltf"],
            "no temporary file left"
        );
        let colours = ply_colours(&f);
        check(&written[0], &f, &colours);
        check(&written[2], &f, &colours);
        let json = raw_json(&written[0]);
        assert_eq!(json["buffers"][0]["uri"], "small%20scene.bin");
        // Small surfaces use 16-bit indices.
        let (doc, _, _) = gltf::import(&written[2]).unwrap();
        for m in doc.meshes() {
            let idx = m.primitives().next().unwrap().indices().unwrap();
            assert_eq!(idx.data_type(), gltf::accessor::DataType::U16);
        }
    }

    #[test]
    fn a_surface_over_65535_vertices_uses_32_bit_indices() {
        // 256 x 256 quads: 66049 vertices, so 16-bit indices (65535 is reserved) cannot do.
        let mut f = Fixture::new(grid_mesh(256));
        f.names.truncate(1);
        let dir = check_dir("gltf-large");
        let written = write_exports(&dir, "grid", &[ExportFormat::Glb], &f.input(), false).unwrap();
        check(&written[0], &f, &ply_colours(&f));
        let (doc, _, _) = gltf::import(&written[0]).unwrap();
        let idx = doc.meshes().next().unwrap().primitives().next().unwrap();
        assert_eq!(
            idx.indices().unwrap().data_type(),
            gltf::accessor::DataType::U32
        );
    }

    #[test]
    fn an_empty_mesh_is_still_a_valid_file() {
        let f = Fixture::new(Mesh::new(Vec::new(), Vec::new(), Vec::new()));
        let dir = check_dir("gltf-empty");
        let written = write_exports(
            &dir,
            "empty",
            &[ExportFormat::Gltf, ExportFormat::Glb],
            &f.input(),
            false,
        )
        .unwrap();
        for path in [&written[0], &written[2]] {
            let (doc, _, _) = gltf::import(path).unwrap();
            assert_eq!(doc.meshes().count(), 0, "{}", path.display());
            raw_json(path);
        }
    }
}

mod errors {
    use super::*;

    #[test]
    fn a_missing_directory_fails_cleanly() {
        let f = Fixture::new(small_mesh());
        let tmp = tempfile::tempdir().unwrap();
        let missing = tmp.path().join("no").join("such");
        for format in ExportFormat::ALL {
            let err = write_exports(&missing, "s", &[format], &f.input(), false)
                .expect_err("writing into a missing directory");
            assert_eq!(err.kind(), std::io::ErrorKind::NotFound, "{format}: {err}");
            assert!(
                err.to_string().contains("no/such"),
                "{format}: message names the path: {err}"
            );
        }
        assert!(!tmp.path().join("no").exists(), "nothing created");
    }

    #[test]
    fn inconsistent_input_is_an_error_and_writes_nothing() {
        let tmp = tempfile::tempdir().unwrap();
        let mut f = Fixture::new(small_mesh());
        f.vertex_radiosity.pop();
        let err = write_exports(tmp.path(), "s", &ExportFormat::ALL, &f.input(), false)
            .expect_err("short vertex_radiosity");
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidInput);
        assert!(err.to_string().contains("vertex_radiosity"), "{err}");

        let mut f = Fixture::new(small_mesh());
        f.patch_radiosity[2][1] = f64::NAN;
        let err = write_exports(tmp.path(), "s", &ExportFormat::ALL, &f.input(), false)
            .expect_err("NaN radiosity");
        assert!(err.to_string().contains("patch_radiosity[2]"), "{err}");

        let mut f = Fixture::new(small_mesh());
        f.mesh.patches[0].corners[1] = 99;
        let err = write_exports(tmp.path(), "s", &ExportFormat::ALL, &f.input(), false)
            .expect_err("vertex index out of range");
        assert!(err.to_string().contains("vertex 99"), "{err}");
        assert!(listing(tmp.path()).is_empty(), "{:?}", listing(tmp.path()));
    }

    #[test]
    fn format_lists_parse() {
        use ExportFormat::*;
        assert_eq!(
            ExportFormat::parse_list("gltf,glb,ply"),
            Ok(vec![Gltf, Glb, Ply])
        );
        assert_eq!(
            ExportFormat::parse_list(" PLY , gltf,,ply "),
            Ok(vec![Ply, Gltf])
        );
        assert_eq!(ExportFormat::parse_list(""), Ok(vec![]));
        let err = ExportFormat::parse_list("ply,obj").unwrap_err();
        assert_eq!(err.name, "obj");
        assert!(err.to_string().contains("ply, gltf or glb"), "{err}");
        assert_eq!("GLB".parse::<ExportFormat>(), Ok(Glb));
    }
}

mod cornell {
    use super::*;
    use radiosity::export::tone;
    use radiosity::meshing::{mesh_surfaces, MeshOptions, SurfaceFaces};

    /// The built-in Cornell box meshed for real (structured grids and bisected triangles),
    /// with a smooth made-up radiosity: every format agrees on counts and values, and the
    /// files land in `export-check/cornell` for `.ci/validate-exports`.
    #[test]
    fn the_cornell_box_exports_consistently_in_every_format() {
        let scene = radiosity::scene::cornell_box();
        let faces: Vec<SurfaceFaces> = scene
            .surfaces
            .iter()
            .map(|s| SurfaceFaces {
                faces: s.faces.clone(),
            })
            .collect();
        let options = MeshOptions {
            max_edge: 120.0,
            ..MeshOptions::default()
        };
        let mesh = mesh_surfaces(&faces, &options).expect("Cornell box meshes");
        let patch_radiosity: Vec<Rgb> = mesh
            .patches
            .iter()
            .map(|p| {
                let c = p.centroid / 550.0;
                Rgb::new(1.0 + c.x, 2.0 + c.y * c.z, 0.5 + 3.0 * c.z * c.z)
            })
            .collect();
        let vertex_radiosity = mesh.vertex_average(&patch_radiosity);
        let vertex_irradiance: Vec<Rgb> = vertex_radiosity
            .iter()
            .map(|v| v.map(|x| 2.0 * x))
            .collect();
        let areas: Vec<f64> = mesh.patches.iter().map(|p| p.area).collect();
        let exposure = tone::auto_exposure(&patch_radiosity, &areas);
        let names: Vec<String> = scene.surfaces.iter().map(|s| s.name.clone()).collect();
        let input = VertexExport {
            mesh: &mesh,
            surface_names: &names,
            vertex_radiosity: &vertex_radiosity,
            vertex_irradiance: &vertex_irradiance,
            patch_radiosity: &patch_radiosity,
            exposure,
            metadata: serde_json::json!({ "scene": scene.name }),
        };
        let dir = check_dir("cornell");
        let written = write_exports(&dir, "cornell", &ExportFormat::ALL, &input, false).unwrap();
        assert_eq!(written.len(), 4, "{written:?}");

        let mut file = std::fs::File::open(&written[0]).unwrap();
        let ply = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new()
            .read_ply(&mut file)
            .unwrap();
        assert_eq!(ply.payload["vertex"].len(), mesh.vertices.len());
        assert_eq!(ply.payload["face"].len(), mesh.patches.len());

        let triangles: usize = mesh
            .patches
            .iter()
            .map(|p| p.corner_count as usize - 2)
            .sum();
        for path in [&written[1], &written[3]] {
            let (doc, buffers, _) = gltf::import(path).unwrap();
            assert_eq!(
                doc.meshes().count(),
                scene.surfaces.len(),
                "{}",
                path.display()
            );
            let (mut nv, mut nt) = (0, 0);
            let mut sum = [0.0f64; 3];
            for m in doc.meshes() {
                let prim = m.primitives().next().unwrap();
                let reader = prim.reader(|b| Some(&buffers[b.index()].0[..]));
                nv += reader.read_positions().unwrap().len();
                nt += reader.read_indices().unwrap().into_u32().len() / 3;
                let radiosity = prim
                    .get(&gltf::mesh::Semantic::Extras("RADIOSITY".into()))
                    .unwrap();
                let it = gltf::accessor::Iter::<[f32; 3]>::new(radiosity, |b| {
                    Some(&buffers[b.index()].0[..])
                })
                .unwrap();
                for v in it {
                    for k in 0..3 {
                        sum[k] += f64::from(v[k]);
                    }
                }
            }
            assert_eq!(nv, mesh.vertices.len(), "{}: vertices", path.display());
            assert_eq!(nt, triangles, "{}: triangles", path.display());
            for k in 0..3 {
                let want: f64 = vertex_radiosity.iter().map(|v| v[k]).sum();
                assert!(
                    (sum[k] - want).abs() <= 1e-6 * want,
                    "{}: sum of _RADIOSITY[{k}] {} vs {want}",
                    path.display(),
                    sum[k]
                );
            }
        }
    }
}
