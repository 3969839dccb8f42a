//! Stanford PLY (Turk 1994): one vertex per mesh vertex, quads stay quads.
//!
//! Vertex properties, in order (the names are a contract cited by the report and README):
//! `float x, y, z` (scene units), optional `float nx, ny, nz` (unit normal),
//! `float radiosity_r, radiosity_g, radiosity_b` and `float irradiance_r, irradiance_g,
//! irradiance_b` (W/m^2), `uchar red, green, blue` (8-bit sRGB of exposure * radiosity, see
//! [`super::tone`]). Faces: `list uchar int vertex_indices`, optional per-face
//! `float radiosity_r, radiosity_g, radiosity_b` (the patch's own value) and `int surface_id`.
//! Values are stored as f32: relative rounding error 2^-24.
//!
//! | option | meaning | default |
//! | --- | --- | --- |
//! | `ascii` | `format ascii 1.0` instead of `binary_little_endian 1.0` | false |
//! | `normals` | write `nx, ny, nz` | true |
//! | `face_radiosity` | per-face `radiosity_r/g/b` | true |
//! | `face_surface_id` | per-face `surface_id` (names in header comments) | true |

use std::fmt::Write as _;
use std::io::{self, Write};

use super::geometry::VertexExport;
use super::tone;

/// What [`write_ply`] writes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PlyOptions {
    /// ASCII instead of binary little-endian.
    pub ascii: bool,
    /// Per-vertex `nx, ny, nz`.
    pub normals: bool,
    /// Per-face `radiosity_r, radiosity_g, radiosity_b`.
    pub face_radiosity: bool,
    /// Per-face `surface_id`.
    pub face_surface_id: bool,
}

impl Default for PlyOptions {
    fn default() -> Self {
        PlyOptions {
            ascii: false,
            normals: true,
            face_radiosity: true,
            face_surface_id: true,
        }
    }
}

/// Flush threshold of the row buffer: big writes, bounded memory.
const CHUNK: usize = 1 << 16;

/// Writes `input` as PLY to `w`.
///
/// # Errors
/// `InvalidInput` for an inconsistent input (see [`VertexExport::validate`]), else the I/O
/// error of `w`.
pub fn write_ply(
    w: &mut dyn Write,
    input: &VertexExport<'_>,
    options: &PlyOptions,
) -> io::Result<()> {
    input.validate()?;
    let mesh = input.mesh;
    w.write_all(header(input, options).as_bytes())?;
    let normals = if options.normals {
        input.vertex_normals()
    } else {
        Vec::new()
    };
    if options.ascii {
        let mut s = String::with_capacity(CHUNK + 1024);
        for (v, p) in mesh.vertices.iter().enumerate() {
            let mut fields: [f32; 12] = [0.0; 12];
            let n = vertex_floats(input, &normals, v, p, &mut fields);
            for (k, x) in fields[..n].iter().enumerate() {
                if k > 0 {
                    s.push(' ');
                }
                push_f32(&mut s, *x);
            }
            let c = tone::to_srgb8(input.vertex_radiosity[v], input.exposure);
            let _ = writeln!(s, " {} {} {}", c[0], c[1], c[2]);
            if s.len() >= CHUNK {
                w.write_all(s.as_bytes())?;
                s.clear();
            }
        }
        for (i, p) in mesh.patches.iter().enumerate() {
            let _ = write!(s, "{}", p.corner_count);
            for c in p.corners() {
                let _ = write!(s, " {c}");
            }
            if options.face_radiosity {
                for x in input.patch_radiosity[i] {
                    s.push(' ');
                    push_f32(&mut s, x as f32);
                }
            }
            if options.face_surface_id {
                let _ = write!(s, " {}", p.surface.0 as i32);
            }
            s.push('\n');
            if s.len() >= CHUNK {
                w.write_all(s.as_bytes())?;
                s.clear();
            }
        }
        w.write_all(s.as_bytes())?;
    } else {
        let mut buf: Vec<u8> = Vec::with_capacity(CHUNK + 256);
        for (v, p) in mesh.vertices.iter().enumerate() {
            let mut fields: [f32; 12] = [0.0; 12];
            let n = vertex_floats(input, &normals, v, p, &mut fields);
            for x in &fields[..n] {
                buf.extend_from_slice(&x.to_le_bytes());
            }
            buf.extend_from_slice(&tone::to_srgb8(input.vertex_radiosity[v], input.exposure));
            if buf.len() >= CHUNK {
                w.write_all(&buf)?;
                buf.clear();
            }
        }
        for (i, p) in mesh.patches.iter().enumerate() {
            buf.push(p.corner_count);
            for &c in p.corners() {
                // validate() bounds vertex indices by i32::MAX, PLY's `int`.
                buf.extend_from_slice(&(c as i32).to_le_bytes());
            }
            if options.face_radiosity {
                for x in input.patch_radiosity[i] {
                    buf.extend_from_slice(&(x as f32).to_le_bytes());
                }
            }
            if options.face_surface_id {
                buf.extend_from_slice(&(p.surface.0 as i32).to_le_bytes());
            }
            if buf.len() >= CHUNK {
                w.write_all(&buf)?;
                buf.clear();
            }
        }
        w.write_all(&buf)?;
    }
    Ok(())
}

/// Fills the float properties of vertex `v` in header order; returns how many.
fn vertex_floats(
    input: &VertexExport<'_>,
    normals: &[[f32; 3]],
    v: usize,
    p: &glam::DVec3,
    out: &mut [f32; 12],
) -> usize {
    let mut n = 0;
    let mut push = |x: f32| {
        out[n] = x;
        n += 1;
    };
    p.as_vec3().to_array().into_iter().for_each(&mut push);
    if let Some(nrm) = normals.get(v) {
        nrm.iter().copied().for_each(&mut push);
    }
    input.vertex_radiosity[v]
        .iter()
        .for_each(|&x| push(x as f32));
    input.vertex_irradiance[v]
        .iter()
        .for_each(|&x| push(x as f32));
    n
}

/// Appends `x` in a form that parses back to the same f32: plain decimals for moderate
/// magnitudes, scientific notation otherwise (so 1e-30 does not print 30 zeros).
fn push_f32(s: &mut String, x: f32) {
    let a = x.abs();
    if a == 0.0 || (1e-4..1e7).contains(&a) {
        let _ = write!(s, "{x}");
    } else {
        let _ = write!(s, "{x:e}");
    }
}

/// The header, with units and surface names as comments (one line each, control characters
/// replaced by spaces).
fn header(input: &VertexExport<'_>, options: &PlyOptions) -> String {
    let mesh = input.mesh;
    let mut h = String::new();
    h.push_str("ply\n");
    h.push_str(if options.ascii {
        "format ascii 1.0\n"
    } else {
        "format binary_little_endian 1.0\n"
    });
    let _ = writeln!(
        h,
        "comment radiosity {} per-vertex solution",
        env!("CARGO_PKG_VERSION")
    );
    h.push_str("comment x y z: position in scene units; nx ny nz: unit normal\n");
    h.push_str("comment radiosity_r/g/b: radiosity B (radiant exitance) in W/m^2\n");
    h.push_str("comment irradiance_r/g/b: irradiance H (incident flux density) in W/m^2\n");
    let _ = writeln!(
        h,
        "comment red green blue: 8-bit sRGB (IEC 61966-2-1) of clamp({} * radiosity, 0, 1)",
        input.exposure
    );
    h.push_str("comment face radiosity_r/g/b: the patch's radiosity in W/m^2\n");
    for s in 0..mesh.surface_patches.len() {
        let name: String = input
            .surface_name(s)
            .chars()
            .map(|c| if c.is_control() { ' ' } else { c })
            .collect();
        let _ = writeln!(h, "comment surface_id {s}: {name}");
    }
    let _ = writeln!(h, "element vertex {}", mesh.vertices.len());
    let mut props: Vec<&str> = vec!["x", "y", "z"];
    if options.normals {
        props.extend(["nx", "ny", "nz"]);
    }
    props.extend(["radiosity_r", "radiosity_g", "radiosity_b"]);
    props.extend(["irradiance_r", "irradiance_g", "irradiance_b"]);
    for p in props {
        let _ = writeln!(h, "property float {p}");
    }
    for c in ["red", "green", "blue"] {
        let _ = writeln!(h, "property uchar {c}");
    }
    let _ = writeln!(h, "element face {}", mesh.patches.len());
    h.push_str("property list uchar int vertex_indices\n");
    if options.face_radiosity {
        for c in ["r", "g", "b"] {
            let _ = writeln!(h, "property float radiosity_{c}");
        }
    }
    if options.face_surface_id {
        h.push_str("property int surface_id\n");
    }
    h.push_str("end_header\n");
    h
}
