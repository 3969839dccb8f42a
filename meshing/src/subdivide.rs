//! Uniform subdivision of surfaces into patches no longer than `max_edge`.
//!
//! Per surface, after welding vertices at exactly equal positions: if no face edge exceeds
//! `max_edge`, nor any diagonal that ear clipping adds to a face other than a triangle or a
//! strictly convex quad, the faces are the patches (triangles and strictly convex quads as they
//! are, other polygons ear-clipped); else if every face is a strictly convex quad, structured bilinear grids
//! whose counts agree across shared edges ([`crate::grid`]); else ear clipping and conforming
//! longest-edge bisection (Rivara 1984, [`crate::bisect`]), its triangles then paired into
//! convex quads across shared longest edges where coplanar ([`crate::pairing`]). Surfaces with several faces then have
//! their vertices split at creases ([`crate::crease`]).
//!
//! | option | meaning | default | effect |
//! |---|---|---|---|
//! | `max_edge` | longest patch edge | inf (no subdivision) | patches ~ area / max_edge^2 |
//! | `crease_angle_deg` | normals further apart do not share vertices | 30 | more vertices when smaller |
//! | `max_patches` | budget checked on the estimate before allocation | 2e6 | error when over |
//! | `imprint` | cut along contacts, hidden parts removed, grading ([`crate::imprint`]) | on | cut surfaces meshed from their triangulation |
//! | `grading_levels`, `grading_ratio` | smallest element `max_edge / 2^levels`, growth per layer | 2, 1.5 | more patches next to contacts |
//!
//! Surfaces that imprinting cut, partly hid or grades are meshed from its constrained Delaunay
//! triangulation by graded longest-edge bisection (see `local_size`); all others as below.
//!
//! Patch count estimate (checked before allocating): exact for grids
//! (`sum n_u n_v`); for bisected triangles `8 A / h^2 + 4 P / h + (n - 2)` per face of area `A`,
//! perimeter `P` and `n` vertices: a triangle whose longest edge is at most `h` and whose parent's
//! exceeded `h` has area at least about `h^2 / 8` for the shapes bisection produces, so the
//! estimate is an upper bound up to boundary effects (measured in the tests).
//! Patch geometry is exact for planar triangles and quads: area `|d1 x d2| / 2` from the
//! diagonals, centroid the area-weighted mean of the two triangle centroids, unit normal
//! `d1 x d2 / |d1 x d2|`.

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

use glam::DVec3;

use crate::bisect::{bisect, bisect_where_ids};
use crate::crease::split_creases;
use crate::grid::{segments, Layout};
use crate::imprint::{imprint, position_key, segment_distance3, CutSurface, ImprintSummary};
use crate::mesh::{Mesh, MeshError, MeshOptions, Patch, SurfaceFaces, SurfaceId};
use crate::pairing::pair_triangles;
use crate::polygon::Polygon;

/// A multiplicative hasher for integer keys (the std SipHash is needlessly slow here).
#[derive(Default, Clone, Copy)]
pub(crate) struct FastHasher(u64);

impl Hasher for FastHasher {
    fn finish(&self) -> u64 {
        let x = self.0;
        (x ^ (x >> 29)).wrapping_mul(0xbf58_476d_1ce4_e5b9) ^ (x >> 32)
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }

    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    }

    fn write_u32(&mut self, x: u32) {
        self.write_u64(u64::from(x));
    }
}

/// A hash map with [`FastHasher`].
pub(crate) type FastMap<K, V> = HashMap<K, V, BuildHasherDefault<FastHasher>>;

/// Default grading toward contact lines: elements next to a contact are refined down to
/// `max_edge / 2^levels` (see [`graded_size`]).
pub const DEFAULT_GRADING_LEVELS: u32 = 2;

/// Default growth of element size from one layer to the next away from a contact line (see
/// [`graded_size`]); chosen from the measured error-versus-patches curve of the README's
/// "Contacts" (`radiosity bench`).
pub const DEFAULT_GRADING_RATIO: f64 = 1.5;

/// Relative slack of the size tests, so that lattice triangles of exactly the target size are
/// not split by rounding.
const SIZE_SLACK: f64 = 1e-12;

/// How the mesh is graded toward contact lines: the smallest element is
/// `max_edge / 2^levels`, and sizes grow by `ratio` per layer.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Grading {
    pub levels: u32,
    pub ratio: f64,
}

/// The local element size at distance `d` from the nearest contact line: `(ratio - 1) d`,
/// clamped to `[max_edge / 2^levels, max_edge]`. An element whose size is `(ratio - 1)` times
/// its distance to the line makes a geometric grading: each layer away from the line is
/// `ratio` times as wide as the one before (the geometric meshes of the hp finite-element
/// literature, Babuska & Guo 1986, toward the singular lines of the solution).
pub(crate) fn graded_size(d: f64, max_edge: f64, grading: Grading) -> f64 {
    let h_min = max_edge / f64::from(1u32 << grading.levels.min(20));
    (d * (grading.ratio - 1.0)).clamp(h_min, max_edge)
}

/// The local element size of a cut surface's triangle: [`graded_size`] of its distance to the
/// nearest grading line, taken at its nearest corner (exact when the line does not cross the
/// triangle, which imprinting ensures: contact lines are mesh edges); `max_edge` without lines.
///
/// Cut surfaces are refined in two steps. First laxly ([`cut_needs_split`]): a triangle is split
/// while its longest edge exceeds `sqrt 2` sizes or its second-longest one size, so a lattice
/// square's two right triangles (legs `h`) pass and pair into that square, and a cut surface's
/// patches away from contacts are the `h` x `h` cells a structured grid would give. Then every
/// triangle left unpaired with an edge over its size is split again, until none is: every patch
/// edge is within the local size, as for uncut surfaces.
fn local_size(p: &[DVec3; 3], max_edge: f64, grading: Grading, lines: &[(DVec3, DVec3)]) -> f64 {
    if lines.is_empty() || grading.levels == 0 {
        return max_edge;
    }
    let d = lines
        .iter()
        .flat_map(|&(a, b)| p.iter().map(move |&q| segment_distance3(q, a, b)))
        .fold(f64::INFINITY, f64::min);
    graded_size(d, max_edge, grading)
}

/// `size^2` with the slack of the size tests.
fn sq(size: f64) -> f64 {
    size * size * (1.0 + SIZE_SLACK)
}

fn longest_sq(p: &[DVec3; 3]) -> f64 {
    (0..3)
        .map(|k| p[k].distance_squared(p[(k + 1) % 3]))
        .fold(0.0, f64::max)
}

/// The lax test of the module doc: longest edge over `sqrt 2` sizes or second-longest over one.
fn cut_needs_split(p: &[DVec3; 3], size: f64) -> bool {
    let mut l = [0usize, 1, 2].map(|k| p[k].distance_squared(p[(k + 1) % 3]));
    l.sort_by(f64::total_cmp);
    l[2] > 2.0 * sq(size) || l[1] > sq(size)
}

/// Strict passes after the first (unpaired triangles over the size split again); each halves
/// the offenders' edges, so a few suffice.
const MAX_STRICT_PASSES: usize = 8;

/// Upper estimate of the patches of a cut surface: its triangles, the lattice cells they will
/// be refined into, and the graded layers along its lines (`2^(levels+2) / (ratio - 1)`
/// triangles per
/// `max_edge` of line, a bound on the geometric layers' sum).
fn cut_estimate(cut: &CutSurface, h: f64, grading: Grading) -> f64 {
    let area: f64 = cut
        .tris
        .iter()
        .map(|t| {
            let p = t.map(|v| cut.verts[v as usize]);
            0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length()
        })
        .sum();
    let line: f64 = cut.grading.iter().map(|g| g.0.distance(g.1)).sum();
    let layers = f64::from(1u32 << (grading.levels.min(20) + 2)) / (grading.ratio - 1.0);
    cut.tris.len() as f64 + 4.0 * area / (h * h) + layers * (line / h + cut.grading.len() as f64)
}

/// Patch and vertex indices are u32; crease copies can multiply vertices, so the budget is capped
/// well below `u32::MAX`.
const INDEX_LIMIT: u64 = (u32::MAX / 8) as u64;

/// How a surface is subdivided.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Plan {
    /// No edge exceeds `max_edge` (nor a diagonal of ear clipping): faces are patches.
    AsIs,
    /// All faces are strictly convex quads: structured grids.
    Grid,
    /// Ear clipping and longest-edge bisection.
    Triangles,
    /// The cut triangulation of imprinting, refined by graded longest-edge bisection.
    Cut,
}

fn plan(surface: &SurfaceFaces, max_edge: f64) -> Plan {
    if surface.faces.iter().all(|f| fits_as_is(f, max_edge)) {
        Plan::AsIs
    } else if surface.faces.iter().all(Polygon::is_strictly_convex_quad) {
        Plan::Grid
    } else {
        Plan::Triangles
    }
}

fn is_patch_as_is(f: &Polygon) -> bool {
    f.vertices().len() == 3 || f.is_strictly_convex_quad()
}

/// Whether face `f` needs no subdivision at `max_edge`: no edge longer, and, when it is
/// ear-clipped (not a patch as it is), no diagonal of its triangles longer either.
fn fits_as_is(f: &Polygon, max_edge: f64) -> bool {
    if f.longest_edge() > max_edge {
        return false;
    }
    if is_patch_as_is(f) || f.diameter() <= max_edge {
        return true;
    }
    let v = f.vertices();
    f.triangulate()
        .iter()
        .all(|t| (0..3).all(|k| v[t[k]].distance(v[t[(k + 1) % 3]]) <= max_edge))
}

/// Estimated patches of one face under `plan` (see the module doc), as f64 to avoid overflow.
fn face_estimate(f: &Polygon, plan: Plan, h: f64) -> f64 {
    match plan {
        Plan::AsIs => {
            if is_patch_as_is(f) {
                1.0
            } else {
                (f.vertices().len() - 2) as f64
            }
        }
        Plan::Grid => {
            let v = f.vertices();
            let len = |a: usize, b: usize| v[a].distance(v[b]);
            let nu = segments(len(0, 1).max(len(3, 2)), h);
            let nv = segments(len(1, 2).max(len(0, 3)), h);
            nu as f64 * nv as f64
        }
        Plan::Triangles | Plan::Cut => {
            8.0 * f.area() / (h * h) + 4.0 * f.perimeter() / h + (f.vertices().len() - 2) as f64
        }
    }
}

fn to_count(x: f64) -> u64 {
    if x < 1.8e19 {
        x.ceil() as u64
    } else {
        u64::MAX
    }
}

/// Estimated patch count of [`mesh_surfaces`] for these surfaces and `max_edge` (before crease
/// splitting, which adds vertices, not patches). Exact when no subdivision is needed and for
/// single convex quads; for grids of several quads a lower bound (shared-edge counts can only
/// grow); for bisected triangles an upper bound up to boundary effects.
pub fn estimate_patch_count(surfaces: &[SurfaceFaces], max_edge: f64) -> u64 {
    let h = if max_edge > 0.0 {
        max_edge
    } else {
        f64::MIN_POSITIVE
    };
    let total: f64 = surfaces
        .iter()
        .map(|s| {
            let p = plan(s, h);
            s.faces.iter().map(|f| face_estimate(f, p, h)).sum::<f64>()
        })
        .sum();
    to_count(total)
}

/// Welds the vertices of a surface's faces at bitwise-equal positions (with `-0.0 == 0.0`).
fn weld(surface: &SurfaceFaces, verts: &mut Vec<DVec3>) -> Vec<Vec<u32>> {
    let mut index: HashMap<[u64; 3], u32, BuildHasherDefault<FastHasher>> = HashMap::default();
    surface
        .faces
        .iter()
        .map(|f| {
            f.vertices()
                .iter()
                .map(|p| {
                    *index.entry(position_key(*p)).or_insert_with(|| {
                        verts.push(*p);
                        verts.len() as u32 - 1
                    })
                })
                .collect()
        })
        .collect()
}

/// Ear-clipped triangles of face `f` with welded corner ids `ids`. Triangles of exactly zero
/// area (which only rounding in a nearly degenerate polygon can produce) are dropped, so every
/// patch has a normal.
fn face_triangles(f: &Polygon, ids: &[u32]) -> Vec<[u32; 3]> {
    let v = f.vertices();
    f.triangulate()
        .into_iter()
        .filter(|t| (v[t[1]] - v[t[0]]).cross(v[t[2]] - v[t[0]]) != DVec3::ZERO)
        .map(|t| t.map(|k| ids[k]))
        .collect()
}

/// Area, centroid and unit normal of a planar triangle (`n = 3`) or convex quad (`n = 4`)
/// with corners `p[..n]`.
fn patch_geometry(p: [DVec3; 4], n: u8) -> (f64, DVec3, DVec3) {
    if n == 3 {
        let c = (p[1] - p[0]).cross(p[2] - p[0]);
        let len = c.length();
        (0.5 * len, (p[0] + p[1] + p[2]) / 3.0, c / len)
    } else {
        let c = (p[2] - p[0]).cross(p[3] - p[1]);
        let len = c.length();
        let normal = c / len;
        let (d1, d2, d3) = (p[1] - p[0], p[2] - p[0], p[3] - p[0]);
        let a1 = d1.cross(d2).dot(normal);
        let a2 = d2.cross(d3).dot(normal);
        let centroid = p[0] + ((d1 + d2) * a1 + (d2 + d3) * a2) / (3.0 * (a1 + a2));
        (0.5 * len, centroid, normal)
    }
}

pub(crate) fn mesh_surfaces(
    surfaces: &[SurfaceFaces],
    options: &MeshOptions,
) -> Result<Mesh, MeshError> {
    let h = options.max_edge;
    if h.is_nan() || h <= 0.0 {
        return Err(MeshError::InvalidMaxEdge { max_edge: h });
    }
    let crease = options.crease_angle_deg;
    if !(0.0..=180.0).contains(&crease) {
        return Err(MeshError::InvalidCreaseAngle {
            crease_angle_deg: crease,
        });
    }
    let cos_crease = crease.to_radians().cos();
    let budget = (options.max_patches as u64).min(INDEX_LIMIT);
    let over = |estimated: u64| MeshError::TooManyPatches {
        max_edge: h,
        estimated,
        budget: budget as usize,
    };

    // The uniform estimate first: imprinting's boundary splits and lattice cost as much.
    let uniform = surfaces.iter().fold(0u64, |acc, s| {
        let p = plan(s, h);
        acc.saturating_add(to_count(
            s.faces.iter().map(|f| face_estimate(f, p, h)).sum(),
        ))
    });
    if uniform > budget {
        return Err(over(uniform));
    }
    let (cut_surfaces, summary) = match &options.imprint {
        Some(o) => {
            let imprinted = imprint(surfaces, o, h);
            (imprinted.surfaces, imprinted.summary)
        }
        None => (vec![None; surfaces.len()], ImprintSummary::default()),
    };
    let mut pieces = 0u64;
    for (si, cut) in cut_surfaces.iter().enumerate() {
        if let Some(cut) = cut {
            pieces += cut.tris.len() as u64;
            if pieces > budget {
                return Err(MeshError::TooManyPieces {
                    surface: si as u32,
                    pieces,
                    budget: budget as usize,
                });
            }
        }
    }
    let grading = Grading {
        levels: options.imprint.map_or(0, |o| o.grading_levels),
        ratio: options.imprint.map_or(2.0, |o| o.grading_ratio),
    };
    let plans: Vec<Plan> = surfaces
        .iter()
        .zip(&cut_surfaces)
        .map(|(s, c)| if c.is_some() { Plan::Cut } else { plan(s, h) })
        .collect();
    let estimates: Vec<u64> = surfaces
        .iter()
        .zip(&plans)
        .zip(&cut_surfaces)
        .map(|((s, &p), c)| match c {
            Some(cut) => to_count(cut_estimate(cut, h, grading)),
            None => to_count(s.faces.iter().map(|f| face_estimate(f, p, h)).sum()),
        })
        .collect();
    let mut remaining = estimates.iter().fold(0u64, |a, &b| a.saturating_add(b));
    if remaining > budget {
        return Err(over(remaining));
    }

    let mut vertices: Vec<DVec3> = Vec::new();
    let mut patches: Vec<Patch> = Vec::with_capacity(remaining as usize);
    let mut surface_patches = Vec::with_capacity(surfaces.len());
    let mut verts = Vec::new();
    let mut cells: Vec<([u32; 4], u8)> = Vec::new();
    for (si, surface) in surfaces.iter().enumerate() {
        remaining -= estimates[si];
        verts.clear();
        cells.clear();
        let ids = if plans[si] == Plan::Cut {
            Vec::new()
        } else {
            weld(surface, &mut verts)
        };
        let mut plan = plans[si];
        let mut layout = None;
        if plan == Plan::Grid {
            let quads = ids.iter().map(|q| [q[0], q[1], q[2], q[3]]).collect();
            let l = Layout::new(&verts, quads, h);
            // Chords that force a much finer grid than the faces need make triangles cheaper.
            if l.cell_count() <= estimates[si].saturating_mul(2).saturating_add(16) {
                layout = Some(l);
            } else {
                plan = Plan::Triangles;
            }
        }
        let exact_or_estimate = match (&layout, plan) {
            (Some(l), _) => l.cell_count(),
            (None, Plan::Triangles) if plans[si] == Plan::Grid => to_count(
                surface
                    .faces
                    .iter()
                    .map(|f| face_estimate(f, Plan::Triangles, h))
                    .sum(),
            ),
            _ => estimates[si],
        };
        let projected = (patches.len() as u64)
            .saturating_add(exact_or_estimate)
            .saturating_add(remaining);
        if projected > budget {
            return Err(over(projected));
        }
        match plan {
            Plan::AsIs => {
                for (f, fid) in surface.faces.iter().zip(&ids) {
                    if is_patch_as_is(f) {
                        let mut c = [0u32; 4];
                        c[..fid.len()].copy_from_slice(fid);
                        cells.push((c, fid.len() as u8));
                    } else {
                        cells.extend(
                            face_triangles(f, fid)
                                .into_iter()
                                .map(|[a, b, c]| ([a, b, c, 0], 3)),
                        );
                    }
                }
            }
            Plan::Grid => {
                let mut quads = Vec::new();
                if let Some(l) = &layout {
                    l.build(&mut verts, &mut quads);
                }
                cells.extend(quads.into_iter().map(|q| (q, 4)));
            }
            Plan::Triangles => {
                let tris: Vec<[u32; 3]> = surface
                    .faces
                    .iter()
                    .zip(&ids)
                    .flat_map(|(f, fid)| face_triangles(f, fid))
                    .collect();
                let limit = budget.saturating_sub(patches.len() as u64 + remaining);
                let refined = bisect(&mut verts, tris, h, limit).map_err(|count| {
                    over(
                        (patches.len() as u64)
                            .saturating_add(count)
                            .saturating_add(remaining),
                    )
                })?;
                cells.extend(pair_triangles(&verts, &refined));
            }
            Plan::Cut => {
                let Some(cut) = &cut_surfaces[si] else {
                    unreachable!("a cut plan has its cut surface")
                };
                verts.extend_from_slice(&cut.verts);
                let limit = budget.saturating_sub(patches.len() as u64 + remaining);
                let lines = &cut.grading;
                let mut tris = cut.tris.clone();
                // Triangles left unpaired with an edge over the local size are split in a
                // further pass (strictly), until every patch edge is within the size.
                let mut strict: std::collections::HashSet<[u32; 3]> = Default::default();
                let sorted = |t: &[u32; 3]| {
                    let mut k = *t;
                    k.sort_unstable();
                    k
                };
                for pass in 0.. {
                    let strict_ref = &strict;
                    tris = bisect_where_ids(&mut verts, tris, limit, &|t, p| {
                        let size = local_size(p, h, grading, lines);
                        cut_needs_split(p, size)
                            || (strict_ref.contains(&sorted(t)) && longest_sq(p) > sq(size))
                    })
                    .map_err(|count| {
                        over(
                            (patches.len() as u64)
                                .saturating_add(count)
                                .saturating_add(remaining),
                        )
                    })?;
                    let paired = pair_triangles(&verts, &tris);
                    let bad: std::collections::HashSet<[u32; 3]> = paired
                        .iter()
                        .filter(|&&(c, n)| {
                            n == 3 && {
                                let p = [c[0], c[1], c[2]].map(|v| verts[v as usize]);
                                longest_sq(&p) > sq(local_size(&p, h, grading, lines))
                            }
                        })
                        .map(|&(c, _)| sorted(&[c[0], c[1], c[2]]))
                        .collect();
                    if bad.is_empty() || pass >= MAX_STRICT_PASSES {
                        cells.extend(paired);
                        break;
                    }
                    strict = bad;
                }
            }
        }
        let geometry: Vec<(f64, DVec3, DVec3)> = cells
            .iter()
            .map(|&(c, n)| patch_geometry(c.map(|v| verts[v as usize]), n))
            .collect();
        if surface.faces.len() > 1 || plan == Plan::Cut {
            let normals: Vec<DVec3> = geometry.iter().map(|g| g.2).collect();
            split_creases(&mut verts, &mut cells, &normals, cos_crease);
        }
        let base = vertices.len() as u32;
        let first = patches.len() as u32;
        vertices.extend_from_slice(&verts);
        patches.extend(
            cells
                .iter()
                .zip(&geometry)
                .map(|(&(c, n), &(area, centroid, normal))| {
                    let mut corners = [0u32; 4];
                    for k in 0..n as usize {
                        corners[k] = base + c[k];
                    }
                    Patch {
                        corners,
                        corner_count: n,
                        surface: SurfaceId(si as u32),
                        area,
                        centroid,
                        normal,
                    }
                }),
        );
        surface_patches.push(first..patches.len() as u32);
    }
    let mut mesh = Mesh::new(vertices, patches, surface_patches);
    mesh.imprint = summary;
    Ok(mesh)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    fn poly(pts: &[[f64; 3]]) -> Polygon {
        Polygon::new(pts.iter().map(|p| DVec3::from_array(*p)).collect()).unwrap()
    }

    fn surface(faces: &[&[[f64; 3]]]) -> SurfaceFaces {
        SurfaceFaces {
            faces: faces.iter().map(|f| poly(f)).collect(),
        }
    }

    fn options(max_edge: f64) -> MeshOptions {
        MeshOptions {
            max_edge,
            ..MeshOptions::default()
        }
    }

    fn scaled(pts: &[[f64; 3]], s: f64, offset: [f64; 3]) -> Vec<[f64; 3]> {
        pts.iter()
            .map(|p| {
                [
                    p[0] * s + offset[0],
                    p[1] * s + offset[1],
                    p[2] * s + offset[2],
                ]
            })
            .collect()
    }

    const SQUARE: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    const RECT_1000: [[f64; 3]; 4] = [
        [0.0, 0.0, 0.0],
        [1000.0, 0.0, 0.0],
        [1000.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
    ];
    const L_SHAPE: [[f64; 3]; 6] = [
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [2.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 2.0, 0.0],
        [0.0, 2.0, 0.0],
    ];
    const U_SHAPE: [[f64; 3]; 8] = [
        [0.0, 0.0, 0.0],
        [3.0, 0.0, 0.0],
        [3.0, 3.0, 0.0],
        [2.0, 3.0, 0.0],
        [2.0, 1.0, 0.0],
        [1.0, 1.0, 0.0],
        [1.0, 3.0, 0.0],
        [0.0, 3.0, 0.0],
    ];

    fn patch_points(mesh: &Mesh, p: &Patch) -> Vec<DVec3> {
        p.corners()
            .iter()
            .map(|&c| mesh.vertices[c as usize])
            .collect()
    }

    /// Longest patch edge in the mesh.
    fn longest_patch_edge(mesh: &Mesh) -> f64 {
        mesh.patches
            .iter()
            .flat_map(|p| {
                let q = patch_points(mesh, p);
                (0..q.len()).map(move |k| q[k].distance(q[(k + 1) % q.len()]))
            })
            .fold(0.0, f64::max)
    }

    /// Checks that every edge is used once (boundary) or by two patches in opposite directions,
    /// and returns the total boundary length.
    fn boundary_length(mesh: &Mesh, what: &str) -> f64 {
        let mut directed: HashMap<(u32, u32), u32> = HashMap::new();
        for p in &mesh.patches {
            let c = p.corners();
            for k in 0..c.len() {
                *directed.entry((c[k], c[(k + 1) % c.len()])).or_default() += 1;
            }
        }
        let mut boundary = 0.0;
        for (&(a, b), &n) in &directed {
            assert_eq!(n, 1, "{what}: directed edge {a}->{b} used {n} times");
            if !directed.contains_key(&(b, a)) {
                boundary += mesh.vertices[a as usize].distance(mesh.vertices[b as usize]);
            }
        }
        boundary
    }

    /// Area conservation, edge bound, conformity, orientation and centroid for one face.
    fn check_face(pts: &[[f64; 3]], max_edge: f64, what: &str) -> Mesh {
        let s = surface(&[pts]);
        let f = &s.faces[0];
        let mesh = mesh_surfaces(std::slice::from_ref(&s), &options(max_edge)).unwrap();
        let area = mesh.total_area();
        assert!(
            (area - f.area()).abs() <= 1e-12 * f.area(),
            "{what}, max_edge {max_edge}: patch areas sum to {area}, polygon area {}",
            f.area()
        );
        let longest = longest_patch_edge(&mesh);
        assert!(
            longest <= max_edge * (1.0 + 1e-12),
            "{what}: longest patch edge {longest} > max_edge {max_edge}"
        );
        let b = boundary_length(&mesh, what);
        assert!(
            (b - f.perimeter()).abs() <= 1e-12 * f.perimeter(),
            "{what}, max_edge {max_edge}: boundary {b} vs perimeter {}",
            f.perimeter()
        );
        let mut moment = DVec3::ZERO;
        for p in &mesh.patches {
            assert!(
                p.normal.dot(f.normal()) > 1.0 - 1e-12,
                "{what}: patch normal {} vs face normal {}",
                p.normal,
                f.normal()
            );
            moment += p.area * (p.centroid - f.centroid());
        }
        let offset = moment / area;
        assert!(
            offset.length() <= 1e-11 * f.diameter(),
            "{what}: area centroid of patches off by {offset} (diameter {})",
            f.diameter()
        );
        assert_eq!(mesh.surface_patches, vec![0..mesh.patches.len() as u32]);
        mesh
    }

    /// A named polygon and the max_edge values to mesh it with.
    type Case = (&'static str, Vec<[f64; 3]>, Vec<f64>);

    #[test]
    fn area_edges_and_conformity_of_single_faces() {
        let km = scaled(&L_SHAPE, 1000.0, [5e3, -2e3, 1e3]);
        let mm = scaled(&U_SHAPE, 1e-3, [1e-3, 2e-3, 0.5]);
        let km_square = scaled(&SQUARE, 2000.0, [1e4, 1e4, 0.0]);
        let cases: Vec<Case> = vec![
            ("unit square", SQUARE.to_vec(), vec![1.0, 0.3, 0.1, 0.01]),
            (
                "1000:1 rectangle",
                RECT_1000.to_vec(),
                vec![1000.0, 7.0, 0.3],
            ),
            ("L shape", L_SHAPE.to_vec(), vec![1.5, 0.4, 0.05]),
            ("U shape", U_SHAPE.to_vec(), vec![1.0, 0.35, 0.07]),
            ("L shape, km", km, vec![900.0, 130.0]),
            ("U shape, mm", mm, vec![7e-4, 1.3e-4]),
            ("square, km", km_square, vec![100.0]),
            (
                "obtuse triangle",
                vec![[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.4, 0.3, 0.0]],
                vec![0.2],
            ),
            (
                "trapezoid",
                vec![
                    [0.0, 0.0, 0.0],
                    [4.0, 0.0, 0.0],
                    [3.0, 1.0, 1.0],
                    [1.0, 1.0, 1.0],
                ],
                vec![0.25],
            ),
        ];
        for (what, pts, edges) in &cases {
            for &h in edges {
                check_face(pts, h, what);
            }
        }
    }

    #[test]
    fn single_quads_become_grids_with_the_predicted_counts() {
        // 1000 x 1 at max_edge 0.3: ceil(1000 / 0.3) x ceil(1 / 0.3) = 3334 x 4 quads.
        let mesh = check_face(&RECT_1000, 0.3, "1000:1 rectangle");
        assert_eq!(mesh.patches.len(), 3334 * 4);
        assert!(mesh.patches.iter().all(|p| p.corner_count == 4));
        // Trapezoid: the longer of the opposite edges sets the count (4 / 0.5 = 8, by sqrt 2 / 0.5).
        let trap = [
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [3.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ];
        let mesh = check_face(&trap, 0.5, "trapezoid");
        assert_eq!(mesh.patches.len(), 8 * 3);
        assert_eq!(mesh.vertices.len(), 9 * 4);
        let s = [surface(&[&trap])];
        assert_eq!(estimate_patch_count(&s, 0.5), 24);
    }

    #[test]
    fn no_subdivision_at_infinite_max_edge() {
        let dart = [
            [0.0, 0.0, 0.0],
            [2.0, 1.0, 0.0],
            [0.0, 2.0, 0.0],
            [0.5, 1.0, 0.0],
        ];
        let pentagon: Vec<[f64; 3]> = (0..5)
            .map(|k| {
                let t = k as f64 * 2.0 * std::f64::consts::PI / 5.0;
                [t.cos(), t.sin(), 0.0]
            })
            .collect();
        for (what, pts, patches, corners) in [
            ("square", SQUARE.to_vec(), 1, 4),
            ("dart", dart.to_vec(), 2, 3),
            ("L shape", L_SHAPE.to_vec(), 4, 3),
            ("pentagon", pentagon, 3, 3),
        ] {
            let mesh = check_face(&pts, f64::INFINITY, what);
            assert_eq!(mesh.patches.len(), patches, "{what}");
            assert!(
                mesh.patches.iter().all(|p| p.corner_count == corners),
                "{what}"
            );
            assert_eq!(mesh.vertices.len(), pts.len(), "{what}: no new vertices");
        }
    }

    #[test]
    fn faces_sharing_an_edge_conform() {
        // Quads of different sizes sharing the edge x = 1: the shared edge gets one count.
        let a: &[[f64; 3]] = &[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let b: &[[f64; 3]] = &[
            [1.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, 0.3, 0.0],
            [1.0, 1.0, 0.0],
        ];
        // A triangle against a quad, folded by 10 degrees (below the crease angle).
        let (s10, c10) = 10f64.to_radians().sin_cos();
        let c: &[[f64; 3]] = &[
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        let d: &[[f64; 3]] = &[[0.0, 1.0, 0.0], [2.0, 1.0, 0.0], [1.0, 1.0 + c10, s10]];
        // An L shape and the square filling its notch, which meet along two edges.
        let notch: &[[f64; 3]] = &[
            [1.0, 1.0, 0.0],
            [2.0, 1.0, 0.0],
            [2.0, 2.0, 0.0],
            [1.0, 2.0, 0.0],
        ];
        for (what, faces, h) in [
            ("two quads", vec![a, b], 0.13),
            ("quad and folded triangle", vec![c, d], 0.21),
            ("L and notch", vec![&L_SHAPE[..], notch], 0.17),
        ] {
            let s = surface(&faces);
            let area: f64 = s.faces.iter().map(Polygon::area).sum();
            let mesh = mesh_surfaces(std::slice::from_ref(&s), &options(h)).unwrap();
            let welded = {
                let mut v = Vec::new();
                let ids = weld(&s, &mut v);
                let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
                for f in &ids {
                    for k in 0..f.len() {
                        let (x, y) = (f[k], f[(k + 1) % f.len()]);
                        *edges.entry((x.min(y), x.max(y))).or_default() += 1;
                    }
                }
                edges
                    .iter()
                    .filter(|(_, &n)| n == 1)
                    .map(|(&(x, y), _)| v[x as usize].distance(v[y as usize]))
                    .sum::<f64>()
            };
            let b = boundary_length(&mesh, what);
            assert!(
                (b - welded).abs() <= 1e-12 * welded,
                "{what}: mesh boundary {b}, outer boundary of the faces {welded}"
            );
            assert!((mesh.total_area() - area).abs() <= 1e-12 * area, "{what}");
            assert!(longest_patch_edge(&mesh) <= h * (1.0 + 1e-12), "{what}");
        }
    }

    fn unit_cube_faces() -> Vec<Vec<[f64; 3]>> {
        let c = |i: usize| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64];
        // Outward counter-clockwise faces by corner index (bit 0 = x, 1 = y, 2 = z).
        [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ]
        .iter()
        .map(|f| f.iter().map(|&i| c(i)).collect())
        .collect()
    }

    #[test]
    fn cube_as_one_surface_splits_at_creases() {
        let faces = unit_cube_faces();
        let refs: Vec<&[[f64; 3]]> = faces.iter().map(|f| &f[..]).collect();
        let s = surface(&refs);
        for (h, per_face, verts_per_face) in [(f64::INFINITY, 1, 4), (0.5, 4, 9), (0.3, 16, 25)] {
            let mesh = mesh_surfaces(std::slice::from_ref(&s), &options(h)).unwrap();
            assert_eq!(mesh.patches.len(), 6 * per_face, "max_edge {h}");
            assert_eq!(mesh.vertices.len(), 6 * verts_per_face, "max_edge {h}");
            let corners = mesh
                .vertices
                .iter()
                .filter(|v| v.to_array().iter().all(|x| *x == 0.0 || *x == 1.0))
                .count();
            assert_eq!(corners, 24, "max_edge {h}: 8 corners x 3 faces");
            for v in 0..mesh.vertices.len() as u32 {
                let around = mesh.patches_around(v);
                let n0 = mesh.patches[around[0] as usize].normal;
                for &p in around {
                    assert!(
                        mesh.patches[p as usize].normal.dot(n0) > 0.999,
                        "vertex {v}"
                    );
                }
            }
            assert!((mesh.total_area() - 6.0).abs() < 1e-12);
        }
        // As 12 triangles: still 24 corner vertices.
        let tris: Vec<Vec<[f64; 3]>> = faces
            .iter()
            .flat_map(|f| [vec![f[0], f[1], f[2]], vec![f[0], f[2], f[3]]])
            .collect();
        let refs: Vec<&[[f64; 3]]> = tris.iter().map(|f| &f[..]).collect();
        let mesh = mesh_surfaces(&[surface(&refs)], &options(f64::INFINITY)).unwrap();
        assert_eq!(mesh.patches.len(), 12);
        assert_eq!(mesh.vertices.len(), 24);
    }

    #[test]
    fn tessellated_sphere_stays_smooth() {
        // A UV sphere of 48 x 24 quads (triangles at the poles): neighbour normals differ by
        // 7.5 degrees, so no vertex splits at the default 30 degree crease angle.
        let (nu, nv) = (48, 24);
        let point = |i: usize, j: usize| {
            let phi = 2.0 * std::f64::consts::PI * (i % nu) as f64 / nu as f64;
            let theta = std::f64::consts::PI * j as f64 / nv as f64;
            [
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ]
        };
        let mut faces = Vec::new();
        for j in 0..nv {
            for i in 0..nu {
                let mut f = vec![
                    point(i, j),
                    point(i, j + 1),
                    point(i + 1, j + 1),
                    point(i + 1, j),
                ];
                if j == 0 {
                    f.remove(3);
                    f[0] = [0.0, 0.0, 1.0];
                } else if j == nv - 1 {
                    f.remove(1);
                    f[1] = [0.0, 0.0, -1.0];
                }
                faces.push(f);
            }
        }
        let refs: Vec<&[[f64; 3]]> = faces.iter().map(|f| &f[..]).collect();
        let s = surface(&refs);
        let mesh = mesh_surfaces(std::slice::from_ref(&s), &options(f64::INFINITY)).unwrap();
        let distinct = nu * (nv - 1) + 2;
        assert_eq!(
            mesh.vertices.len(),
            distinct,
            "no crease splits on a smooth sphere"
        );
        for p in &mesh.patches {
            assert!(p.normal.dot(p.centroid) > 0.0, "outward normals");
        }
        // Refining it (triangles, because the poles are triangles) keeps it smooth and closed.
        let mesh = mesh_surfaces(&[s], &options(0.05)).unwrap();
        assert_eq!(boundary_length(&mesh, "refined sphere"), 0.0);
    }

    fn min_angle(p: &[DVec3]) -> f64 {
        (0..3)
            .map(|k| {
                let (a, b, c) = (p[k], p[(k + 1) % 3], p[(k + 2) % 3]);
                (b - a).angle_between(c - a)
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn bisection_keeps_half_the_smallest_angle() {
        let triangles: [[[f64; 3]; 3]; 5] = [
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.866, 0.0]],
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [0.4, 0.3, 0.0]],
            [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [5.0, 0.3, 0.0]],
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.9, 2.0, 0.0]],
        ];
        for t in &triangles {
            let input = min_angle(&t.map(DVec3::from_array));
            for h in [0.3, 0.05] {
                let mesh = check_face(t, h, "triangle");
                let worst = mesh
                    .patches
                    .iter()
                    .map(|p| min_angle(&patch_points(&mesh, p)))
                    .fold(f64::INFINITY, f64::min);
                assert!(
                    worst >= 0.5 * input - 1e-12,
                    "{t:?} at max_edge {h}: smallest angle {worst} < half of {input}"
                );
            }
        }
    }

    #[test]
    fn estimate_bounds_the_real_count() {
        // Measured real / estimate: 0.15 to 0.8 for these shapes (1 for grids); the estimate
        // counts bisected triangles, of which pairing into quads keeps about half.
        let shapes: Vec<(&str, Vec<[f64; 3]>)> = vec![
            ("L shape", L_SHAPE.to_vec()),
            ("U shape", U_SHAPE.to_vec()),
            (
                "triangle",
                vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.2, 0.9, 0.0]],
            ),
            ("square", SQUARE.to_vec()),
        ];
        for (what, pts) in &shapes {
            for h in [0.5, 0.1, 0.02] {
                let s = [surface(&[pts])];
                let est = estimate_patch_count(&s, h) as f64;
                let real = mesh_surfaces(&s, &options(h)).unwrap().patches.len() as f64;
                assert!(
                    real <= est && est <= 12.0 * real,
                    "{what} at max_edge {h}: estimate {est}, real {real}"
                );
            }
        }
    }

    #[test]
    fn bisection_of_slivers_stops_at_the_budget() {
        // A 10 x 0.01 sliver: bisection keeps its 0.1 degree angles, so at max_edge 0.004 it
        // makes 354432 triangles against an estimate of 45002; the budget still holds.
        let s = [surface(&[&[
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [5.0, 0.01, 0.0],
        ]])];
        assert_eq!(estimate_patch_count(&s, 0.004), 45002);
        let opts = MeshOptions {
            max_edge: 0.004,
            max_patches: 50_000,
            ..MeshOptions::default()
        };
        let r = mesh_surfaces(&s, &opts);
        assert!(
            matches!(r, Err(MeshError::TooManyPatches { estimated, .. }) if estimated == 50_001),
            "{r:?}"
        );
    }

    #[test]
    fn budget_and_option_errors() {
        let s = [surface(&[&SQUARE])];
        let opts = MeshOptions {
            max_edge: 1e-9,
            crease_angle_deg: 30.0,
            max_patches: 1_000_000,
            imprint: None,
        };
        match mesh_surfaces(&s, &opts) {
            Err(MeshError::TooManyPatches {
                estimated, budget, ..
            }) => {
                assert_eq!(budget, 1_000_000);
                assert!(estimated >= 999_999_999_000_000_000, "{estimated}");
            }
            other => panic!("expected TooManyPatches, got {other:?}"),
        }
        let l = [surface(&[&L_SHAPE])];
        let r = mesh_surfaces(
            &l,
            &MeshOptions {
                max_edge: 1e-6,
                ..opts
            },
        );
        assert!(matches!(r, Err(MeshError::TooManyPatches { .. })), "{r:?}");
        for bad in [0.0, -1.0, f64::NAN, f64::NEG_INFINITY] {
            let r = mesh_surfaces(&s, &options(bad));
            assert!(
                matches!(r, Err(MeshError::InvalidMaxEdge { max_edge }) if max_edge.to_bits() == bad.to_bits()),
                "max_edge {bad}: {r:?}"
            );
        }
        for bad in [-1.0, 181.0, f64::NAN] {
            let r = mesh_surfaces(
                &s,
                &MeshOptions {
                    crease_angle_deg: bad,
                    ..MeshOptions::default()
                },
            );
            assert!(
                matches!(r, Err(MeshError::InvalidCreaseAngle { .. })),
                "crease angle {bad}: {r:?}"
            );
        }
    }

    fn no_creases(max_edge: f64) -> MeshOptions {
        MeshOptions {
            max_edge,
            crease_angle_deg: 180.0,
            ..MeshOptions::default()
        }
    }

    #[test]
    fn box_grids_agree_on_every_edge() {
        // A 2 x 1 x 0.5 box as one surface at max_edge 0.3: edge counts 7, 4 and 2 along x, y
        // and z, so 2 (7*4 + 7*2 + 4*2) = 100 quads, and the closed surface has no boundary.
        let faces: Vec<Vec<[f64; 3]>> = unit_cube_faces()
            .into_iter()
            .map(|f| {
                f.into_iter()
                    .map(|p| [2.0 * p[0], p[1], 0.5 * p[2]])
                    .collect()
            })
            .collect();
        let refs: Vec<&[[f64; 3]]> = faces.iter().map(|f| &f[..]).collect();
        let s = [surface(&refs)];
        assert_eq!(estimate_patch_count(&s, 0.3), 100);
        let mesh = mesh_surfaces(&s, &no_creases(0.3)).unwrap();
        assert_eq!(mesh.patches.len(), 100);
        assert!(mesh.patches.iter().all(|p| p.corner_count == 4));
        assert_eq!(boundary_length(&mesh, "box"), 0.0);
        // Euler characteristic of a sphere: V - E + F = 2, with E = 4 F / 2 for quads.
        assert_eq!(mesh.vertices.len() as i64 - 2 * 100 + 100, 2);
        assert!((mesh.total_area() - 2.0 * (2.0 + 1.0 + 0.5)).abs() < 1e-12);
    }

    #[test]
    fn chords_that_over_refine_fall_back_to_triangles() {
        // A quad with opposite edges 10 and 1, topped by a column of 20 unit squares: the
        // squares would inherit 100 divisions across a unit edge, so triangles are used instead.
        let mut faces: Vec<Vec<[f64; 3]>> = vec![vec![
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [10.0, 1.0, 0.0],
            [9.0, 1.0, 0.0],
        ]];
        for k in 1..=20 {
            let y = k as f64;
            faces.push(vec![
                [9.0, y, 0.0],
                [10.0, y, 0.0],
                [10.0, y + 1.0, 0.0],
                [9.0, y + 1.0, 0.0],
            ]);
        }
        let refs: Vec<&[[f64; 3]]> = faces.iter().map(|f| &f[..]).collect();
        let s = [surface(&refs)];
        let mesh = mesh_surfaces(&s, &options(0.1)).unwrap();
        // A grid makes quads only; bisection leaves triangles (some paired into quads).
        assert!(mesh.patches.iter().any(|p| p.corner_count == 3));
        let area = 5.5 + 20.0;
        assert!((mesh.total_area() - area).abs() < 1e-12 * area);
        assert!(longest_patch_edge(&mesh) <= 0.1 * (1.0 + 1e-12));
        let outline = 10.0 + 21.0 + 1.0 + 20.0 + 81f64.sqrt().hypot(1.0);
        let b = boundary_length(&mesh, "column");
        assert!(
            (b - outline).abs() < 1e-12 * outline,
            "boundary {b} vs {outline}"
        );
    }

    #[test]
    fn three_faces_on_one_edge_share_its_points() {
        // A fin: three triangles around the edge x in [0, 1] (a non-manifold edge).
        let faces: Vec<Vec<[f64; 3]>> = (0..3)
            .map(|k| {
                let t = k as f64 * 2.0 * std::f64::consts::PI / 3.0;
                vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.3, t.cos(), t.sin()]]
            })
            .collect();
        let refs: Vec<&[[f64; 3]]> = faces.iter().map(|f| &f[..]).collect();
        let mesh = mesh_surfaces(&[surface(&refs)], &no_creases(0.07)).unwrap();
        let on_edge = |p: &Patch| -> Vec<u32> {
            p.corners()
                .iter()
                .copied()
                .filter(|&c| {
                    let v = mesh.vertices[c as usize];
                    v.y == 0.0 && v.z == 0.0
                })
                .collect()
        };
        let mut per_face: Vec<std::collections::BTreeSet<u32>> = vec![Default::default(); 3];
        for p in &mesh.patches {
            let k = [0, 1, 2]
                .into_iter()
                .min_by(|&a, &b| {
                    let n = |k: usize| faces[k][2];
                    let d = |k: usize| p.centroid.distance(DVec3::from_array(n(k)));
                    d(a).total_cmp(&d(b))
                })
                .unwrap();
            per_face[k].extend(on_edge(p));
        }
        assert!(per_face[0].len() > 2, "the shared edge was split");
        assert_eq!(per_face[0], per_face[1]);
        assert_eq!(per_face[0], per_face[2]);
        let area = 3.0 * 0.5;
        assert!((mesh.total_area() - area).abs() < 1e-12 * area);
    }
}
