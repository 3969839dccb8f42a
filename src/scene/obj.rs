//! Wavefront OBJ/MTL reading: a small line-based parser of the subset radiosity needs.
//!
//! Read: `v x y z [w]`, `vn x y z` (normalised), `f v[/vt][/vn] ...` (1-based or negative
//! relative indices for both `v` and `vn`), `g`/`o` names, `usemtl`, `mtllib`; from MTL:
//! `newmtl`, `Kd` (reflectance), `Ke` (emitted exitance, W/m^2) and `Ks` (highlight
//! coefficient, `Optics::specular`), each with 1 (grey) or 3 values, and `Ns` (highlight
//! exponent, `Optics::shininess`). Face normals land in `Surface::normals`, one per corner of
//! each face. Everything else is ignored: texture coordinates (`vt` and the `vt` index of
//! corners), smoothing groups, free-form geometry, and in MTL `d`/`Tr` (dissolve), `Ni`
//! (index of refraction), `illum`, `Ka` and texture maps (the MTL illumination models do not
//! map onto radiosity's diffuse-plus-optics materials); statements that drop geometry (`l`,
//! `p`, curves) and unknown OBJ keywords come back as warnings.
//!
//! Why not `tobj`: it panics on valid one-value colours (`Kd 0.8`), does not report line numbers,
//! and accepts `nan` coordinates; every error here names the file and line. The integration
//! tests use `tobj` as an independent reader of the shipped files instead.
//!
//! | rule | behaviour |
//! |---|---|
//! | surface of a face | the latest `g` or `o` name; faces before any get the file stem (`"default"` for a bare `g`) |
//! | several `usemtl` in one surface | split into surfaces named `"<surface>/<mtl name>"` |
//! | face without `usemtl` | material `"default"` (reflectance 0.5, no emission), with a warning |
//! | degenerate face: 3 or more vertex references but fewer than 3 distinct vertices (`f 1 1 1`), or collinear vertices | skipped (its normals with it), with a warning naming the line; a surface left without faces is dropped with a warning |
//! | a face that crosses itself, also one folding onto itself with no net area (a symmetric bowtie) | error naming file and line (it is not degenerate: it has area, in two lobes) |
//! | face normals on its back side (`vn . N <= 0` at a corner, flipped winding) | normals dropped (face shaded flat), with a warning naming the line |
//! | non-planar face, NaN vertex, bad index, fewer than 3 vertex references (`f 1 2`) | error naming file and line |
//! | `vn` non-finite or of zero length, normal index out of range, normals on only some corners of a face | error naming file and line |
//! | `Ks` outside [0, 1], `Ns` outside [0, 1e5] (`Optics::problem`) | error naming the MTL file and line |

use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use glam::DVec3;
use meshing::{Polygon, PolygonError};

use super::{Material, Optics, Scene, SceneError, Surface};
use crate::color::Rgb;

/// Material given to OBJ faces that have no `usemtl`.
pub(crate) const DEFAULT_MATERIAL: &str = "default";
const DEFAULT_REFLECTANCE: f64 = 0.5;

/// Statements that carry nothing radiosity uses; skipped silently.
const IGNORED: &[&str] = &[
    "vt",
    "vp",
    "s",
    "mg",
    "lod",
    "usemap",
    "maplib",
    "shadow_obj",
    "trace_obj",
    "bevel",
    "c_interp",
    "d_interp",
    "cstype",
    "deg",
    "bmat",
    "step",
    "parm",
    "trim",
    "hole",
    "scrv",
    "sp",
    "end",
    "con",
    "ctech",
    "stech",
];
/// Statements that carry geometry we cannot use; skipped with a warning.
const DROPPED: &[&str] = &["l", "p", "curv", "curv2", "surf"];

/// One face as read, before validation.
struct RawFace {
    line: usize,
    group: usize,
    /// The `usemtl` name in force, with its line.
    material: Option<String>,
    vertices: Vec<DVec3>,
    /// Unit corner normals from `v//vn` or `v/vt/vn`, one per vertex, or None.
    normals: Option<Vec<DVec3>>,
}

/// An OBJ file as read: faces with resolved vertex positions.
struct ObjFile {
    path: PathBuf,
    groups: Vec<String>,
    faces: Vec<RawFace>,
    /// `mtllib` statements.
    mtllibs: Vec<MtlLib>,
    /// The line of the first `usemtl` of each name, to report unknown names.
    usemtl_lines: HashMap<String, usize>,
}

/// One `mtllib` statement: the MTL file names it gives, relative to the OBJ file.
struct MtlLib {
    /// Everything after `mtllib`, trimmed: the one file name when it holds spaces.
    whole: String,
    /// The whitespace-separated names.
    names: Vec<String>,
    line: usize,
}

/// Reads an MTL file named by `mtllib`, given as written (relative to the OBJ file).
pub(crate) type MtlReader<'a> = &'a dyn Fn(&str) -> std::io::Result<String>;

/// A material read from an MTL file.
#[derive(Clone, Debug)]
struct MtlMaterial {
    name: String,
    reflectance: Rgb,
    emission: Rgb,
    /// `Ks` and `Ns`; the other terms keep their defaults.
    optics: Optics,
    /// The file it came from, for naming clashes.
    file: PathBuf,
}

/// How the surfaces of an OBJ are named and coloured.
pub(crate) enum Naming<'a> {
    /// `load(x.obj)`: one surface per group/object.
    Direct,
    /// The `obj` of JSON surface `surface`: all faces belong to it; `material`, when given,
    /// overrides the MTL materials (and the MTL files are not read).
    Json {
        surface: &'a str,
        material: Option<usize>,
    },
}

/// Loads an OBJ file (and its MTL files) as a scene.
pub(crate) fn load_obj_scene(path: &Path) -> Result<Scene, SceneError> {
    let text = read_text(path).map_err(|error| SceneError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    obj_scene(&text, path, &mtl_files(path))
}

/// The reader of the MTL files beside the OBJ file `path`.
fn mtl_files(path: &Path) -> impl Fn(&str) -> std::io::Result<String> + '_ {
    move |name| read_text(&obj_dir(path).join(name))
}

/// An OBJ `text` as a scene (one surface per group), its MTL files read by `read_mtl`; `path`
/// names it in errors and warnings.
pub(crate) fn obj_scene(
    text: &str,
    path: &Path,
    read_mtl: MtlReader<'_>,
) -> Result<Scene, SceneError> {
    let mut materials = Vec::new();
    let mut warnings = Vec::new();
    let surfaces = obj_surfaces_with(
        text,
        path,
        Naming::Direct,
        &mut materials,
        &mut warnings,
        read_mtl,
    )?;
    if surfaces.is_empty() {
        return Err(SceneError::EmptyScene {
            path: path.to_path_buf(),
        });
    }
    super::check_unique_names(path, &surfaces)?;
    super::check_coordinates(path, &surfaces)?;
    Ok(Scene {
        source: Some(path.to_path_buf()),
        warnings,
        ..Scene::new(file_stem(path), materials, surfaces)
    })
}

/// Reads a file as text; invalid UTF-8 (Latin-1 comments of old exporters) becomes U+FFFD.
pub(crate) fn read_text(path: &Path) -> std::io::Result<String> {
    let bytes = std::fs::read(path)?;
    Ok(String::from_utf8_lossy(&bytes).into_owned())
}

pub(crate) fn file_stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| DEFAULT_MATERIAL.to_string())
}

/// Parses OBJ `text` (read from `path`, which locates its MTL files) into validated surfaces,
/// adding the materials they use to `materials`. Zero-area faces are skipped with a warning;
/// surfaces left without faces are dropped with a warning.
///
/// # Errors
/// Malformed statements, bad indices, non-finite vertices, invalid faces, missing or invalid
/// MTL files, all naming `path` (or the MTL file) and the line.
pub(crate) fn obj_surfaces(
    text: &str,
    path: &Path,
    naming: Naming<'_>,
    materials: &mut Vec<Material>,
    warnings: &mut Vec<String>,
) -> Result<Vec<Surface>, SceneError> {
    obj_surfaces_with(text, path, naming, materials, warnings, &mtl_files(path))
}

/// [`obj_surfaces`] with the MTL files read by `read_mtl`.
fn obj_surfaces_with(
    text: &str,
    path: &Path,
    naming: Naming<'_>,
    materials: &mut Vec<Material>,
    warnings: &mut Vec<String>,
    read_mtl: MtlReader<'_>,
) -> Result<Vec<Surface>, SceneError> {
    let obj = parse_obj(text, path, warnings)?;
    let fixed_material = match naming {
        Naming::Json {
            material: Some(m), ..
        } => Some(m),
        _ => None,
    };
    let mtl = if fixed_material.is_some() {
        Vec::new()
    } else {
        load_mtls(&obj, read_mtl, warnings)?
    };

    // Surface key of each face: (group, material name or None = the default material).
    let mut keys: Vec<(usize, Option<String>)> = Vec::new();
    let mut key_of_face = Vec::with_capacity(obj.faces.len());
    for f in &obj.faces {
        let group = match naming {
            Naming::Direct => f.group,
            Naming::Json { .. } => 0,
        };
        let mat = if fixed_material.is_some() {
            None
        } else {
            f.material.clone()
        };
        let key = (group, mat);
        let k = match keys.iter().position(|k| *k == key) {
            Some(k) => k,
            None => {
                keys.push(key);
                keys.len() - 1
            }
        };
        key_of_face.push(k);
    }

    // Scene material index of each key.
    let mut untextured_first_line = None;
    let mut key_material = Vec::with_capacity(keys.len());
    for (_, mat) in &keys {
        let index = match (fixed_material, mat) {
            (Some(m), _) => m,
            (None, Some(name)) => {
                let m = mtl.iter().find(|m| &m.name == name).ok_or_else(|| {
                    SceneError::UnknownMtlMaterial {
                        path: obj.path.clone(),
                        line: obj.usemtl_lines.get(name).copied().unwrap_or(0),
                        material: name.clone(),
                    }
                })?;
                intern_material(materials, m)
            }
            (None, None) => {
                untextured_first_line = obj
                    .faces
                    .iter()
                    .find(|f| f.material.is_none())
                    .map(|f| f.line);
                intern_material(
                    materials,
                    &MtlMaterial {
                        name: DEFAULT_MATERIAL.to_string(),
                        reflectance: Rgb::splat(DEFAULT_REFLECTANCE),
                        emission: Rgb::BLACK,
                        optics: Optics::default(),
                        file: PathBuf::new(),
                    },
                )
            }
        };
        key_material.push(index);
    }
    if let Some(line) = untextured_first_line {
        warnings.push(format!(
            "{}:{line}: faces without usemtl get material `{DEFAULT_MATERIAL}` \
             (reflectance {DEFAULT_REFLECTANCE}, no emission)",
            obj.path.display()
        ));
    }

    // Surface names: the group's, split by material when one group uses several.
    let names: Vec<String> = keys
        .iter()
        .map(|(g, mat)| {
            let base = match naming {
                Naming::Direct => obj.groups[*g].clone(),
                Naming::Json { surface, .. } => surface.to_string(),
            };
            let shared = keys.iter().filter(|(g2, _)| g2 == g).count() > 1;
            if shared {
                format!("{base}/{}", mat.as_deref().unwrap_or(DEFAULT_MATERIAL))
            } else {
                base
            }
        })
        .collect();

    let mut surfaces: Vec<Surface> = names
        .iter()
        .zip(&key_material)
        .map(|(name, &material)| Surface::new(name.clone(), material, Vec::new()))
        .collect();
    // Corner normals of each kept face, parallel to `faces` (a skipped face pushes neither).
    let mut normals: Vec<Vec<Option<Vec<DVec3>>>> = vec![Vec::new(); surfaces.len()];
    for (f, &k) in obj.faces.into_iter().zip(&key_of_face) {
        match Polygon::new(f.vertices.clone()) {
            Ok(p) => {
                let n = f.normals.and_then(|n| {
                    let n = corner_normals(&f.vertices, &n, &p);
                    if n.iter().all(|n| n.dot(p.normal()) > 0.0) {
                        Some(n)
                    } else {
                        warnings.push(format!(
                            "{}:{}: the normals of a face of surface `{}` point to its back \
                             side (flipped winding?); the face is shaded flat",
                            obj.path.display(),
                            f.line,
                            surfaces[k].name
                        ));
                        None
                    }
                });
                surfaces[k].faces.push(p);
                normals[k].push(n);
            }
            // Degenerate: collinear, or fewer than 3 distinct of its 3 or more vertices.
            Err(PolygonError::ZeroArea { .. }) | Err(PolygonError::TooFewVertices { .. })
                if f.vertices.len() >= 3 =>
            {
                warnings.push(format!(
                    "{}:{}: skipped a degenerate (zero-area) face of surface `{}`",
                    obj.path.display(),
                    f.line,
                    surfaces[k].name
                ))
            }
            Err(error) => {
                return Err(SceneError::InvalidPolygon {
                    path: obj.path.clone(),
                    line: Some(f.line),
                    surface: surfaces[k].name.clone(),
                    face: None,
                    error,
                })
            }
        }
    }
    for (s, n) in surfaces.iter_mut().zip(normals) {
        if n.iter().any(Option::is_some) {
            s.normals = n;
        }
    }
    surfaces.retain(|s| {
        if s.faces.is_empty() {
            warnings.push(format!(
                "{}: surface `{}` has no faces left and is dropped",
                obj.path.display(),
                s.name
            ));
        }
        !s.faces.is_empty()
    });
    Ok(surfaces)
}

/// The normals of `raw` corners (`raw_normals`, parallel to `raw`) at the vertices of `p`,
/// which [`Polygon::new`] made from `raw` by dropping repeated consecutive vertices: its
/// vertices are a subsequence of `raw`, bit for bit, matched here greedily in order.
fn corner_normals(raw: &[DVec3], raw_normals: &[DVec3], p: &Polygon) -> Vec<DVec3> {
    let mut next = 0;
    p.vertices()
        .iter()
        .map(|v| {
            let i = (next..raw.len())
                .find(|&i| raw[i] == *v)
                .unwrap_or(next.min(raw.len() - 1));
            next = i + 1;
            raw_normals[i]
        })
        .collect()
}

/// Adds `m` to `materials` unless an equal one (same name and values) is there; a different
/// material of the same name is added as `"<name> (<mtl file name>)"`.
fn intern_material(materials: &mut Vec<Material>, m: &MtlMaterial) -> usize {
    let candidate = |name: String| Material {
        optics: m.optics,
        ..Material::diffuse(name, m.reflectance, m.emission)
    };
    let mut wanted = candidate(m.name.clone());
    if let Some(i) = materials.iter().position(|x| x.name == wanted.name) {
        if materials[i] == wanted {
            return i;
        }
        let file = m
            .file
            .file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_default();
        wanted = candidate(format!("{} ({file})", m.name));
        if let Some(i) = materials.iter().position(|x| *x == wanted) {
            return i;
        }
    }
    materials.push(wanted);
    materials.len() - 1
}

fn syntax(path: &Path, line: usize, message: String) -> SceneError {
    SceneError::Syntax {
        path: path.to_path_buf(),
        line,
        message,
    }
}

fn parse_number(path: &Path, line: usize, token: &str) -> Result<f64, SceneError> {
    token
        .parse::<f64>()
        .map_err(|_| syntax(path, line, format!("`{}` is not a number", shorten(token))))
}

/// Keeps messages about junk input short.
fn shorten(s: &str) -> String {
    const MAX: usize = 24;
    if s.chars().count() <= MAX {
        s.to_string()
    } else {
        format!("{}...", s.chars().take(MAX).collect::<String>())
    }
}

/// Warns once per kind of skipped statement.
#[derive(Default)]
struct Skipped(BTreeMap<String, (usize, usize)>);

impl Skipped {
    fn add(&mut self, keyword: &str, line: usize) {
        self.0
            .entry(shorten(keyword))
            .and_modify(|(n, _)| *n += 1)
            .or_insert((1, line));
    }

    fn report(self, path: &Path, what: &str, warnings: &mut Vec<String>) {
        const MAX_KINDS: usize = 8;
        let kinds = self.0.len();
        for (keyword, (count, line)) in self.0.into_iter().take(MAX_KINDS) {
            warnings.push(format!(
                "{}:{line}: ignored {count} `{keyword}` statement(s) ({what})",
                path.display()
            ));
        }
        if kinds > MAX_KINDS {
            warnings.push(format!(
                "{}: ignored {} more kinds of unknown statements",
                path.display(),
                kinds - MAX_KINDS
            ));
        }
    }
}

fn parse_obj(text: &str, path: &Path, warnings: &mut Vec<String>) -> Result<ObjFile, SceneError> {
    let mut vertices: Vec<DVec3> = Vec::new();
    let mut normals: Vec<DVec3> = Vec::new();
    let mut obj = ObjFile {
        path: path.to_path_buf(),
        groups: vec![file_stem(path)],
        faces: Vec::new(),
        mtllibs: Vec::new(),
        usemtl_lines: HashMap::new(),
    };
    let mut group = 0;
    let mut material: Option<String> = None;
    let mut dropped = Skipped::default();
    let mut unknown = Skipped::default();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut tokens = content.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        let rest = || content.trim_start()[keyword.len()..].trim().to_string();
        match keyword {
            "v" => {
                let coords: Vec<&str> = tokens.collect();
                if coords.len() < 3 {
                    return Err(syntax(
                        path,
                        line,
                        format!("vertex needs 3 coordinates, got {}", coords.len()),
                    ));
                }
                let mut p = [0.0; 3];
                for (c, t) in p.iter_mut().zip(&coords) {
                    *c = parse_number(path, line, t)?;
                }
                if p.iter().any(|c| !c.is_finite()) {
                    return Err(SceneError::NonFiniteVertex {
                        path: path.to_path_buf(),
                        line,
                    });
                }
                vertices.push(DVec3::from_array(p));
            }
            "vn" => {
                let coords: Vec<&str> = tokens.collect();
                if coords.len() != 3 {
                    return Err(syntax(
                        path,
                        line,
                        format!("vertex normal needs 3 components, got {}", coords.len()),
                    ));
                }
                let mut n = [0.0; 3];
                for (c, t) in n.iter_mut().zip(&coords) {
                    *c = parse_number(path, line, t)?;
                }
                let unit =
                    DVec3::from_array(n)
                        .try_normalize()
                        .ok_or(SceneError::BadVertexNormal {
                            path: path.to_path_buf(),
                            line,
                            value: n,
                        })?;
                normals.push(unit);
            }
            "f" => {
                let mut face = Vec::new();
                let mut face_normals = Vec::new();
                let mut corners = 0;
                for t in tokens {
                    corners += 1;
                    let mut fields = t.split('/');
                    let first = fields.next().unwrap_or("");
                    let index: i64 = first.parse().map_err(|_| {
                        syntax(
                            path,
                            line,
                            format!("`{}` is not a vertex index", shorten(t)),
                        )
                    })?;
                    let k = resolve_index(index, vertices.len()).ok_or(SceneError::BadIndex {
                        path: path.to_path_buf(),
                        line,
                        index,
                        vertex_count: vertices.len(),
                    })?;
                    face.push(vertices[k]);
                    // `v`, `v/vt`, `v//vn`, `v/vt/vn`: the normal is the third field.
                    if let Some(field) = fields.nth(1).filter(|f| !f.is_empty()) {
                        let index: i64 = field.parse().map_err(|_| {
                            syntax(
                                path,
                                line,
                                format!("`{}` is not a normal index", shorten(t)),
                            )
                        })?;
                        let k = resolve_index(index, normals.len()).ok_or(
                            SceneError::BadNormalIndex {
                                path: path.to_path_buf(),
                                line,
                                index,
                                normal_count: normals.len(),
                            },
                        )?;
                        face_normals.push(normals[k]);
                    }
                }
                if !face_normals.is_empty() && face_normals.len() != corners {
                    return Err(SceneError::PartialFaceNormals {
                        path: path.to_path_buf(),
                        line,
                        with_normal: face_normals.len(),
                        corners,
                    });
                }
                if face.len() < 3 {
                    return Err(SceneError::TooFewFaceVertices {
                        path: path.to_path_buf(),
                        line,
                        count: face.len(),
                    });
                }
                obj.faces.push(RawFace {
                    line,
                    group,
                    material: material.clone(),
                    vertices: face,
                    normals: (!face_normals.is_empty()).then_some(face_normals),
                });
            }
            "g" | "o" => {
                let mut name = rest();
                if name.is_empty() {
                    name = DEFAULT_MATERIAL.to_string();
                }
                group = match obj.groups.iter().position(|g| *g == name) {
                    Some(g) => g,
                    None => {
                        obj.groups.push(name);
                        obj.groups.len() - 1
                    }
                };
            }
            "usemtl" => {
                let name = rest();
                if name.is_empty() {
                    return Err(syntax(path, line, "usemtl needs a material name".into()));
                }
                obj.usemtl_lines.entry(name.clone()).or_insert(line);
                material = Some(name);
            }
            "mtllib" => {
                let names: Vec<&str> = tokens.collect();
                if names.is_empty() {
                    return Err(syntax(path, line, "mtllib needs a file name".into()));
                }
                obj.mtllibs.push(MtlLib {
                    whole: rest(),
                    names: names.into_iter().map(str::to_string).collect(),
                    line,
                });
            }
            k if IGNORED.contains(&k) => {}
            k if DROPPED.contains(&k) => dropped.add(k, line),
            k => unknown.add(k, line),
        }
    }
    dropped.report(path, "not polygons", warnings);
    unknown.report(path, "unknown", warnings);
    Ok(obj)
}

/// The 0-based position of OBJ index `index` (1-based, or negative counting back from the
/// latest) among `count` items, if it is in range.
fn resolve_index(index: i64, count: usize) -> Option<usize> {
    if index > 0 {
        usize::try_from(index - 1).ok().filter(|&k| k < count)
    } else if index < 0 {
        usize::try_from(index.unsigned_abs())
            .ok()
            .and_then(|back| count.checked_sub(back))
    } else {
        None
    }
}

fn obj_dir(path: &Path) -> PathBuf {
    path.parent().map(Path::to_path_buf).unwrap_or_default()
}

/// Reads every `mtllib` of `obj` with `read_mtl`, first definition of a name winning.
fn load_mtls(
    obj: &ObjFile,
    read_mtl: MtlReader<'_>,
    warnings: &mut Vec<String>,
) -> Result<Vec<MtlMaterial>, SceneError> {
    let mut out: Vec<MtlMaterial> = Vec::new();
    let dir = obj_dir(&obj.path);
    for lib in &obj.mtllibs {
        // Names with spaces are common from some exporters: try the whole rest first.
        if lib.names.len() > 1 {
            if let Ok(text) = read_mtl(&lib.whole) {
                add_mtl(&mut out, &dir.join(&lib.whole), &text, warnings)?;
                continue;
            }
        }
        for name in &lib.names {
            let file = dir.join(name);
            let text = read_mtl(name).map_err(|error| SceneError::MissingFile {
                path: obj.path.clone(),
                line: Some(lib.line),
                surface: None,
                kind: "MTL",
                file: file.clone(),
                error,
            })?;
            add_mtl(&mut out, &file, &text, warnings)?;
        }
    }
    Ok(out)
}

/// Parses MTL `text` (of `file`) and adds its materials to `out`, skipping names already there
/// with a warning.
fn add_mtl(
    out: &mut Vec<MtlMaterial>,
    file: &Path,
    text: &str,
    warnings: &mut Vec<String>,
) -> Result<(), SceneError> {
    for m in parse_mtl(text, file, warnings)? {
        if out.iter().any(|o| o.name == m.name) {
            warnings.push(format!(
                "{}: material `{}` is defined again; the first definition is used",
                file.display(),
                m.name
            ));
        } else {
            out.push(m);
        }
    }
    Ok(())
}

/// Parses and validates an MTL file: `Kd` in [0, 1), `Ke` >= 0, all finite; `Ks` and `Ns` as
/// [`Optics::problem`] requires.
fn parse_mtl(
    text: &str,
    path: &Path,
    warnings: &mut Vec<String>,
) -> Result<Vec<MtlMaterial>, SceneError> {
    struct Pending {
        m: MtlMaterial,
        kd_line: Option<usize>,
        ke_line: Option<usize>,
        ks_line: Option<usize>,
        ns_line: Option<usize>,
        line: usize,
    }
    let mut out: Vec<Pending> = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let content = raw.split('#').next().unwrap_or("");
        let mut tokens = content.split_whitespace();
        let Some(keyword) = tokens.next() else {
            continue;
        };
        match keyword {
            "newmtl" => {
                let name = content.trim_start()[keyword.len()..].trim().to_string();
                if name.is_empty() {
                    return Err(syntax(path, line, "newmtl needs a material name".into()));
                }
                out.push(Pending {
                    m: MtlMaterial {
                        name,
                        reflectance: Rgb::BLACK,
                        emission: Rgb::BLACK,
                        optics: Optics::default(),
                        file: path.to_path_buf(),
                    },
                    kd_line: None,
                    ke_line: None,
                    ks_line: None,
                    ns_line: None,
                    line,
                });
            }
            "Kd" | "Ke" | "Ks" => {
                let Some(p) = out.last_mut() else {
                    return Err(syntax(path, line, format!("`{keyword}` before any newmtl")));
                };
                let values: Vec<&str> = tokens.collect();
                let colour = match values.as_slice() {
                    [v] => Rgb::splat(parse_number(path, line, v)?),
                    [r, g, b] => Rgb::new(
                        parse_number(path, line, r)?,
                        parse_number(path, line, g)?,
                        parse_number(path, line, b)?,
                    ),
                    _ => {
                        return Err(syntax(
                            path,
                            line,
                            format!(
                                "`{keyword}` needs 1 or 3 numbers (spectral and xyz colours are \
                                 not supported), got {} values",
                                values.len()
                            ),
                        ))
                    }
                };
                match keyword {
                    "Kd" => {
                        p.m.reflectance = colour;
                        p.kd_line = Some(line);
                    }
                    "Ke" => {
                        p.m.emission = colour;
                        p.ke_line = Some(line);
                    }
                    _ => {
                        p.m.optics.specular = colour;
                        p.ks_line = Some(line);
                    }
                }
            }
            "Ns" => {
                let Some(p) = out.last_mut() else {
                    return Err(syntax(path, line, "`Ns` before any newmtl".into()));
                };
                let values: Vec<&str> = tokens.collect();
                let [v] = values.as_slice() else {
                    return Err(syntax(
                        path,
                        line,
                        format!("`Ns` needs 1 number, got {} values", values.len()),
                    ));
                };
                p.m.optics.shininess = parse_number(path, line, v)?;
                p.ns_line = Some(line);
            }
            _ => {}
        }
    }
    let mut materials = Vec::with_capacity(out.len());
    for p in out {
        if p.kd_line.is_none() {
            warnings.push(format!(
                "{}:{}: material `{}` has no Kd; its reflectance is 0",
                path.display(),
                p.line,
                p.m.name
            ));
        }
        super::check_material(
            path,
            p.kd_line,
            p.ke_line,
            &Material::diffuse(p.m.name.clone(), p.m.reflectance, p.m.emission),
        )?;
        if let Some(reason) = p.m.optics.problem(p.m.reflectance) {
            // Only Ks and Ns are read, so the problem is one of theirs: Ks if it alone fails.
            let ks_alone = Optics {
                specular: p.m.optics.specular,
                ..Optics::default()
            };
            let line = if ks_alone.problem(p.m.reflectance).is_some() {
                p.ks_line
            } else {
                p.ns_line
            };
            return Err(SceneError::InvalidMtlOptics {
                path: path.to_path_buf(),
                line: line.unwrap_or(p.line),
                material: p.m.name,
                reason,
            });
        }
        materials.push(p.m);
    }
    Ok(materials)
}

#[cfg(test)]
mod tests {
    use super::*;

    type Parsed = (Vec<Surface>, Vec<Material>, Vec<String>);

    fn parse(text: &str) -> Result<Parsed, SceneError> {
        let mut materials = Vec::new();
        let mut warnings = Vec::new();
        let s = obj_surfaces(
            text,
            Path::new("/nonexistent/t.obj"),
            Naming::Direct,
            &mut materials,
            &mut warnings,
        )?;
        Ok((s, materials, warnings))
    }

    const SQUARE: &str = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n";

    #[test]
    fn groups_become_surfaces_and_negative_indices_resolve() {
        let text = format!(
            "{SQUARE}vn 0 0 1\nvn 0 0 1\nvn 0 0 1\ng a\nf 1 2 3\ng b\nf -4/1/1 -2//3 -1//-2\n\
             g a\nf 1 3 4\n"
        );
        let (s, m, w) = parse(&text).unwrap();
        let names: Vec<&str> = s.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["a", "b"], "surfaces {names:?}");
        assert_eq!(s[0].faces.len(), 2);
        assert_eq!(s[1].faces.len(), 1);
        assert_eq!(m.len(), 1, "one default material, got {m:?}");
        assert_eq!(m[0].reflectance, Rgb::splat(DEFAULT_REFLECTANCE));
        assert_eq!(w.len(), 1, "one warning about the default material: {w:?}");
    }

    #[test]
    fn faces_before_any_group_take_the_file_stem() {
        let (s, ..) = parse(&format!("{SQUARE}f 1 2 3 4\n")).unwrap();
        assert_eq!(s[0].name, "t");
    }

    #[test]
    fn bad_index_names_the_line() {
        for (face, index) in [("f 1 2 5", 5), ("f 0 1 2", 0), ("f 1 2 -5", -5)] {
            let e = parse(&format!("{SQUARE}\n{face}\n")).unwrap_err();
            match &e {
                SceneError::BadIndex {
                    line,
                    index: i,
                    vertex_count: 4,
                    ..
                } => {
                    assert_eq!((*line, *i), (6, index), "{face}: {e}");
                }
                other => panic!("{face}: expected BadIndex, got {other:?}"),
            }
            assert!(e.to_string().contains("t.obj:6:"), "{e}");
        }
    }

    #[test]
    fn nan_vertex_and_short_faces_are_errors_with_lines() {
        let e = parse("v 0 0 0\nv nan 1 0\n").unwrap_err();
        assert!(
            matches!(e, SceneError::NonFiniteVertex { line: 2, .. }),
            "{e:?}"
        );
        let e = parse("v 0 0 inf\n").unwrap_err();
        assert!(
            matches!(e, SceneError::NonFiniteVertex { line: 1, .. }),
            "{e:?}"
        );
        let e = parse(&format!("{SQUARE}f 1 2\n")).unwrap_err();
        assert!(
            matches!(
                e,
                SceneError::TooFewFaceVertices {
                    line: 5,
                    count: 2,
                    ..
                }
            ),
            "{e:?}"
        );
        let e = parse("v 0 0\n").unwrap_err();
        assert!(matches!(e, SceneError::Syntax { line: 1, .. }), "{e:?}");
        let e = parse("v 0 0 x\n").unwrap_err();
        assert!(matches!(e, SceneError::Syntax { line: 1, .. }), "{e:?}");
    }

    #[test]
    fn one_rule_for_degenerate_faces_and_errors_for_crossing_ones() {
        // Repeated vertices (`f 1 1 1`, `f 1 2 1`) and collinear ones are degenerate: skipped
        // with a warning naming the line; the surface keeps its good face.
        let text = format!("{SQUARE}v 2 0 0\ng a\nf 1 1 1\nf 1 2 1\nf 1 2 5\nf 1 2 3\n");
        let (s, _, w) = parse(&text).unwrap();
        assert_eq!(s[0].faces.len(), 1, "{w:?}");
        for line in [7, 8, 9] {
            assert!(
                w.iter()
                    .any(|w| w.contains(&format!("t.obj:{line}:")) && w.contains("degenerate")),
                "line {line}: {w:?}"
            );
        }
        // A symmetric bowtie has no net area but crosses itself: an error naming the line.
        let e = parse(&format!("{SQUARE}g b\nf 1 3 2 4\n")).unwrap_err();
        let msg = e.to_string();
        assert!(
            matches!(
                &e,
                SceneError::InvalidPolygon {
                    line: Some(6),
                    error: PolygonError::SelfIntersecting { .. },
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(
            msg.contains("t.obj:6") && msg.contains("intersects itself"),
            "{msg}"
        );
        // Two vertex references are malformed, not degenerate.
        assert!(parse(&format!("{SQUARE}g c\nf 1 2\n")).is_err());
    }

    #[test]
    fn zero_area_faces_are_skipped_with_a_warning() {
        let text = format!("{SQUARE}v 2 0 0\ng a\nf 1 2 5\nf 1 2 3\n");
        let (s, _, w) = parse(&text).unwrap();
        assert_eq!(s[0].faces.len(), 1);
        assert!(
            w.iter()
                .any(|w| w.contains("t.obj:7:") && w.contains("zero-area")),
            "{w:?}"
        );
    }

    #[test]
    fn non_planar_face_is_an_error_with_line() {
        let e = parse("v 0 0 0\nv 1 0 0\nv 1 1 0.5\nv 0 1 0\nf 1 2 3 4\n").unwrap_err();
        match &e {
            SceneError::InvalidPolygon {
                line: Some(5),
                surface,
                error: PolygonError::NonPlanar { .. },
                ..
            } => assert_eq!(surface, "t"),
            other => panic!("expected NonPlanar at line 5, got {other:?}"),
        }
    }

    #[test]
    fn mtl_one_value_colours_and_validation() {
        let mut w = Vec::new();
        let m = parse_mtl(
            "newmtl a\nKd 0.8\nKe 2\nnewmtl b\nKd 0.1 0.2 0.3\n",
            Path::new("m.mtl"),
            &mut w,
        )
        .unwrap();
        assert_eq!(m[0].reflectance, Rgb::splat(0.8));
        assert_eq!(m[0].emission, Rgb::splat(2.0));
        assert_eq!(m[1].reflectance, Rgb::new(0.1, 0.2, 0.3));
        assert!(w.is_empty(), "{w:?}");

        let cases = [
            ("newmtl a\nKd 1.0\n", 2, "reflectance"),
            ("newmtl a\nKd -0.1 0 0\n", 2, "reflectance"),
            ("newmtl a\nKd nan\n", 2, "reflectance"),
            ("newmtl a\nKd 0.5\nKe 0 -1 0\n", 3, "emission"),
            ("newmtl a\nKd 0.5\nKe inf\n", 3, "emission"),
            ("Kd 0.5\n", 1, "before any newmtl"),
            ("newmtl a\nKd 0.5 0.5\n", 2, "1 or 3"),
            ("newmtl a\nKd spectral x.rfl\n", 2, "1 or 3"),
        ];
        for (text, line, needle) in cases {
            let e = parse_mtl(text, Path::new("m.mtl"), &mut Vec::new()).unwrap_err();
            let msg = e.to_string();
            assert!(
                msg.contains(&format!("m.mtl:{line}:")) && msg.contains(needle),
                "{text:?}: {msg}"
            );
        }
    }

    #[test]
    fn vertex_normals_fill_surface_normals_aligned_with_faces() {
        // Face 1 (line 9) is zero-area and skipped; face 3 (line 11) repeats vertex 3, which
        // Polygon::new drops along with its normal; face 4 has no normals.
        let text = format!(
            "{SQUARE}v 2 0 0\nvn 0 0 2\nvn 0.6 0 0.8\nvn 0 0.6 0.8\n\
             f 1//1 2//1 5//1\nf 1//1 2//2 3//3\nf 1//-3 3//-2 3//-1 4//-1\nf 1 3 4\n"
        );
        let (s, _, w) = parse(&text).unwrap();
        assert_eq!(s[0].faces.len(), 3, "{w:?}");
        let n = &s[0].normals;
        assert_eq!(n.len(), 3, "one entry per kept face: {n:?}");
        let z = DVec3::Z;
        let (a, b) = (DVec3::new(0.6, 0.0, 0.8), DVec3::new(0.0, 0.6, 0.8));
        assert_eq!(n[0].as_deref(), Some(&[z, a, b][..]));
        assert_eq!(n[1].as_deref(), Some(&[z, a, b][..]));
        assert_eq!(n[2], None);
        assert!(w.iter().any(|w| w.contains("t.obj:9:")), "{w:?}");
    }

    #[test]
    fn normal_errors_name_the_line() {
        let head = format!("{SQUARE}vn 0 0 1\n");
        for (tail, needle) in [
            ("vn nan 0 1\n", "t.obj:6: vertex normal"),
            ("vn 0 0 0\n", "t.obj:6: vertex normal"),
            ("vn 0 1\n", "t.obj:6: vertex normal needs 3"),
            ("f 1//1 2//2 3//1\n", "t.obj:6: normal index 2"),
            ("f 1//1 2//-2 3//1\n", "t.obj:6: normal index -2"),
            ("f 1//0 2//1 3//1\n", "t.obj:6: normal index 0"),
            ("f 1//1 2 3//1\n", "t.obj:6: 2 of the face's 3 corners"),
            (
                "f 1//x 2//1 3//1\n",
                "t.obj:6: `1//x` is not a normal index",
            ),
        ] {
            let e = parse(&format!("{head}{tail}")).unwrap_err();
            assert!(e.to_string().contains(needle), "{tail:?}: {e}");
        }
        let e = parse(&format!("{head}f 1//1 2//1 3\n")).unwrap_err();
        assert!(
            matches!(
                e,
                SceneError::PartialFaceNormals {
                    line: 6,
                    with_normal: 2,
                    corners: 3,
                    ..
                }
            ),
            "{e:?}"
        );
    }

    #[test]
    fn back_facing_normals_are_dropped_with_a_warning() {
        let text = format!("{SQUARE}vn 0 0 1\nvn 0 0 -1\nf 1//1 2//1 3//2\nf 1//1 3//1 4//1\n");
        let (s, _, w) = parse(&text).unwrap();
        assert_eq!(s[0].faces.len(), 2);
        assert_eq!(s[0].normals[0], None);
        assert!(s[0].normals[1].is_some());
        assert!(
            w.iter()
                .any(|w| w.contains("t.obj:7:") && w.contains("back side")),
            "{w:?}"
        );
    }

    #[test]
    fn mtl_highlight_terms_and_their_errors() {
        let mut w = Vec::new();
        let m = parse_mtl(
            "newmtl a\nKd 0.5\nKs 0.25 0.5 1\nNs 96\nd 0.5\nNi 1.4\nillum 2\nnewmtl b\nKd 0.5\n",
            Path::new("m.mtl"),
            &mut w,
        )
        .unwrap();
        assert_eq!(m[0].optics.specular, Rgb::new(0.25, 0.5, 1.0));
        assert_eq!(m[0].optics.shininess, 96.0);
        assert_eq!(m[0].optics.ior, Optics::default().ior, "Ni is ignored");
        assert!(m[0].optics.mirror.is_black() && m[0].optics.transmission.is_black());
        assert_eq!(m[1].optics, Optics::default());
        for (text, line) in [
            ("newmtl a\nKd 0.5\nKs 1.5\nNs 10\n", 3),
            ("newmtl a\nKd 0.5\nNs 10\nKs 0 nan 0\n", 4),
            ("newmtl a\nKd 0.5\nKs 0.5\nNs -1\n", 4),
            ("newmtl a\nKd 0.5\nNs 1e6\n", 3),
        ] {
            let e = parse_mtl(text, Path::new("m.mtl"), &mut Vec::new()).unwrap_err();
            assert!(
                matches!(&e, SceneError::InvalidMtlOptics { line: l, .. } if *l == line)
                    && e.to_string()
                        .contains(&format!("m.mtl:{line}: material `a`")),
                "{text:?}: {e}"
            );
        }
        let e = parse_mtl("newmtl a\nNs 1 2\n", Path::new("m.mtl"), &mut Vec::new()).unwrap_err();
        assert!(e.to_string().contains("m.mtl:2:"), "{e}");
    }

    #[test]
    fn interning_reuses_equal_materials_and_renames_clashes() {
        let mut ms = Vec::new();
        let m = |r: f64| MtlMaterial {
            name: "w".into(),
            reflectance: Rgb::splat(r),
            emission: Rgb::BLACK,
            optics: Optics::default(),
            file: PathBuf::from("x/a.mtl"),
        };
        assert_eq!(intern_material(&mut ms, &m(0.5)), 0);
        assert_eq!(intern_material(&mut ms, &m(0.5)), 0);
        assert_eq!(intern_material(&mut ms, &m(0.4)), 1);
        assert_eq!(ms[1].name, "w (a.mtl)");
        assert_eq!(intern_material(&mut ms, &m(0.4)), 1);
        let shiny = MtlMaterial {
            optics: Optics {
                specular: Rgb::splat(0.5),
                ..Optics::default()
            },
            ..m(0.5)
        };
        let mut ms = Vec::new();
        assert_eq!(intern_material(&mut ms, &m(0.5)), 0);
        assert_eq!(intern_material(&mut ms, &shiny), 1, "optics differ: {ms:?}");
        assert_eq!(intern_material(&mut ms, &shiny), 1);
        assert_eq!(ms[1].optics.specular, Rgb::splat(0.5));
    }
}
