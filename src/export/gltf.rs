//! glTF 2.0 (Khronos 2017): one mesh and one node per surface, named after it.
//!
//! Each primitive has `POSITION` (with the required accessor `min`/`max`), `NORMAL` (unit,
//! per vertex; vertices are split at creases), `COLOR_0` (float VEC3, display-linear
//! `clamp(exposure * B, 0, 1)`, shown as is through `KHR_materials_unlit`), and the
//! application attributes `_RADIOSITY` and `_IRRADIANCE` (float VEC3, W/m^2). Indices are the
//! patch triangle fans, `UNSIGNED_SHORT` when a surface has at most 65535 vertices (65535
//! itself is the primitive-restart value and is never used), `UNSIGNED_INT` otherwise.
//! Every accessor has its own tightly packed buffer view (so no `byteStride` is needed), each
//! view starts on a 4-byte boundary, and the GLB chunks are padded to 4 bytes (JSON with
//! spaces, BIN with zeros) as the specification requires. Units, attribute meanings, the
//! exposure and the caller's metadata are in `asset.extras`. Values are f32: relative rounding
//! error 2^-24.

use std::io::{self, Write};

use serde_json::{json, Value};

use super::geometry::{invalid, VertexExport};
use super::tone;

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_SHORT: u32 = 5123;
const UNSIGNED_INT: u32 = 5125;
const GLB_MAGIC: u32 = 0x4654_6C67;
const GLB_JSON: u32 = 0x4E4F_534A;
const GLB_BIN: u32 = 0x004E_4942;

/// The binary buffer and its views and accessors, as they are appended.
#[derive(Default)]
struct Buffers {
    bin: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Buffers {
    /// Starts a new buffer view on a 4-byte boundary and returns its byte offset.
    fn begin_view(&mut self) -> usize {
        while self.bin.len() % 4 != 0 {
            self.bin.push(0);
        }
        self.bin.len()
    }

    /// Closes the view begun at `start`, adds an accessor over it and returns the accessor index.
    fn end_view(&mut self, start: usize, target: u32, accessor: Value) -> usize {
        self.views.push(json!({
            "buffer": 0,
            "byteOffset": start,
            "byteLength": self.bin.len() - start,
            "target": target,
        }));
        let mut accessor = accessor;
        accessor["bufferView"] = json!(self.views.len() - 1);
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// Appends a float VEC3 vertex attribute, returning its accessor index.
    fn vec3(&mut self, values: impl Iterator<Item = [f32; 3]>, with_bounds: bool) -> usize {
        let start = self.begin_view();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        let mut count = 0usize;
        for v in values {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
                self.bin.extend_from_slice(&v[k].to_le_bytes());
            }
            count += 1;
        }
        let mut accessor = json!({
            "componentType": FLOAT,
            "count": count,
            "type": "VEC3",
        });
        if with_bounds {
            // f64::from keeps the exact f32 value, so the bounds equal the data bit for bit.
            accessor["min"] = json!(lo.map(f64::from));
            accessor["max"] = json!(hi.map(f64::from));
        }
        self.end_view(start, ARRAY_BUFFER, accessor)
    }
}

/// Builds the glTF JSON and its binary buffer. With `bin_uri` the buffer is external (a
/// `.gltf` + `.bin` pair); without it the buffer is the GLB's BIN chunk.
///
/// # Errors
/// `InvalidInput` for an inconsistent input (see [`VertexExport::validate`]).
pub fn build(input: &VertexExport<'_>, bin_uri: Option<&str>) -> io::Result<(Vec<u8>, Vec<u8>)> {
    input.validate()?;
    let mesh = input.mesh;
    let normals = input.vertex_normals();
    let mut buffers = Buffers::default();
    let mut meshes = Vec::new();
    let mut nodes = Vec::new();
    // local[v] is v's index in the surface last seen using it (stamp[v]); a vertex shared by
    // two surfaces, which the mesher never makes, would simply be duplicated.
    let mut local = vec![0u32; mesh.vertices.len()];
    let mut stamp = vec![u32::MAX; mesh.vertices.len()];
    let mut used: Vec<u32> = Vec::new();
    let mut indices: Vec<u32> = Vec::new();
    for (s, range) in mesh.surface_patches.iter().enumerate() {
        let patches = &mesh.patches[range.start as usize..range.end as usize];
        if patches.is_empty() {
            continue;
        }
        used.clear();
        indices.clear();
        for p in patches {
            for &c in p.corners() {
                if stamp[c as usize] != s as u32 {
                    stamp[c as usize] = s as u32;
                    local[c as usize] = used.len() as u32;
                    used.push(c);
                }
            }
            for t in p.triangles() {
                indices.extend(t.map(|c| local[c as usize]));
            }
        }
        let position = buffers.vec3(
            used.iter()
                .map(|&v| mesh.vertices[v as usize].as_vec3().to_array()),
            true,
        );
        let normal = buffers.vec3(used.iter().map(|&v| normals[v as usize]), false);
        let color = buffers.vec3(
            used.iter()
                .map(|&v| tone::display_linear(input.vertex_radiosity[v as usize], input.exposure)),
            false,
        );
        let radiosity = buffers.vec3(
            used.iter()
                .map(|&v| input.vertex_radiosity[v as usize].0.map(|x| x as f32)),
            false,
        );
        let irradiance = buffers.vec3(
            used.iter()
                .map(|&v| input.vertex_irradiance[v as usize].0.map(|x| x as f32)),
            false,
        );
        let start = buffers.begin_view();
        let short = used.len() <= usize::from(u16::MAX);
        if short {
            for &i in &indices {
                buffers.bin.extend_from_slice(&(i as u16).to_le_bytes());
            }
        } else {
            for &i in &indices {
                buffers.bin.extend_from_slice(&i.to_le_bytes());
            }
        }
        let index_accessor = buffers.end_view(
            start,
            ELEMENT_ARRAY_BUFFER,
            json!({
                "componentType": if short { UNSIGNED_SHORT } else { UNSIGNED_INT },
                "count": indices.len(),
                "type": "SCALAR",
            }),
        );
        let name = input.surface_name(s);
        meshes.push(json!({
            "name": name,
            "extras": { "surface_id": s },
            "primitives": [{
                "attributes": {
                    "POSITION": position,
                    "NORMAL": normal,
                    "COLOR_0": color,
                    "_RADIOSITY": radiosity,
                    "_IRRADIANCE": irradiance,
                },
                "indices": index_accessor,
                "material": 0,
            }],
        }));
        nodes.push(json!({ "name": name, "mesh": meshes.len() - 1 }));
    }
    // Pad the buffer to 4 bytes so the GLB BIN chunk and the declared byteLength agree.
    buffers.begin_view();

    let mut root = json!({
        "asset": {
            "version": "2.0",
            "generator": concat!("radiosity ", env!("CARGO_PKG_VERSION")),
            "extras": {
                "units": {
                    "length": "scene units (glTF reads them as metres)",
                    "radiosity": "W/m^2",
                    "irradiance": "W/m^2",
                },
                "attributes": {
                    "COLOR_0": "display-linear clamp(exposure * radiosity, 0, 1); \
                                PLY red/green/blue are its 8-bit sRGB encoding",
                    "NORMAL": "unit vertex normal (area-weighted over the patches around it)",
                    "_RADIOSITY": "radiosity B (radiant exitance) per vertex, W/m^2",
                    "_IRRADIANCE": "irradiance H per vertex, W/m^2",
                },
                "exposure": input.exposure,
                "metadata": input.metadata,
            },
        },
    });
    if !nodes.is_empty() {
        // An empty scene would need `"nodes": []`, which the Khronos validator rejects and the
        // `gltf` crate requires: a file without surfaces simply has no scene.
        root["scene"] = json!(0);
        root["scenes"] = json!([{
            "name": "radiosity",
            "nodes": (0..nodes.len()).collect::<Vec<_>>(),
        }]);
    }
    if !meshes.is_empty() {
        let mut buffer = json!({ "byteLength": buffers.bin.len() });
        if let Some(uri) = bin_uri {
            buffer["uri"] = json!(percent_encode(uri));
        }
        root["extensionsUsed"] = json!(["KHR_materials_unlit"]);
        root["materials"] = json!([{
            "name": "radiosity (unlit vertex colour)",
            "pbrMetallicRoughness": {
                "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                "metallicFactor": 0.0,
                "roughnessFactor": 1.0,
            },
            "extensions": { "KHR_materials_unlit": {} },
        }]);
        root["nodes"] = Value::Array(nodes);
        root["meshes"] = Value::Array(meshes);
        root["accessors"] = Value::Array(buffers.accessors);
        root["bufferViews"] = Value::Array(buffers.views);
        root["buffers"] = json!([buffer]);
    } else {
        buffers.bin.clear();
    }
    let json = serde_json::to_vec(&root).map_err(io::Error::other)?;
    Ok((json, buffers.bin))
}

/// Writes a binary glTF: the 12-byte header, the JSON chunk padded with spaces and, when
/// `bin` is not empty, the BIN chunk padded with zeros, each to a multiple of 4 bytes.
///
/// # Errors
/// `InvalidInput` when the file would exceed the format's 4 GiB limit, else the I/O error.
pub fn write_glb(w: &mut dyn Write, json: &[u8], bin: &[u8]) -> io::Result<()> {
    let pad = |n: usize| (4 - n % 4) % 4;
    let json_len = json.len() + pad(json.len());
    let bin_len = bin.len() + pad(bin.len());
    let total = 12 + 8 + json_len + if bin.is_empty() { 0 } else { 8 + bin_len };
    let as_u32 = |n: usize| {
        u32::try_from(n).map_err(|_| invalid(format!("GLB of {n} bytes exceeds the 4 GiB limit")))
    };
    let total = as_u32(total)?;
    w.write_all(&GLB_MAGIC.to_le_bytes())?;
    w.write_all(&2u32.to_le_bytes())?;
    w.write_all(&total.to_le_bytes())?;
    w.write_all(&as_u32(json_len)?.to_le_bytes())?;
    w.write_all(&GLB_JSON.to_le_bytes())?;
    w.write_all(json)?;
    w.write_all(&b"   "[..pad(json.len())])?;
    if !bin.is_empty() {
        w.write_all(&as_u32(bin_len)?.to_le_bytes())?;
        w.write_all(&GLB_BIN.to_le_bytes())?;
        w.write_all(bin)?;
        w.write_all(&[0u8; 3][..pad(bin.len())])?;
    }
    Ok(())
}

/// Percent-encodes a file name for a URI (RFC 3986: unreserved characters stay).
fn percent_encode(name: &str) -> String {
    let mut out = String::with_capacity(name.len());
    for b in name.bytes() {
        if b.is_ascii_alphanumeric() || b"-._~".contains(&b) {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}
