//! The patch mesh: vertices, patches and vertex-to-patch adjacency.

use glam::DVec3;

use crate::imprint::{ImprintOptions, ImprintSummary};
use crate::polygon::Polygon;

/// Index of a patch: row `i` of the form-factor matrix, entry `i` of the solution.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct PatchId(pub u32);

/// Index of a surface in the order the scene lists them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct SurfaceId(pub u32);

/// A planar convex patch: a triangle or a quad, counter-clockwise seen from its front.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Patch {
    /// Corner vertex indices into [`Mesh::vertices`]; the first `corner_count` are used.
    pub corners: [u32; 4],
    /// 3 (triangle) or 4 (quad).
    pub corner_count: u8,
    /// The surface this patch subdivides.
    pub surface: SurfaceId,
    /// Area in scene units squared.
    pub area: f64,
    /// Area centroid.
    pub centroid: DVec3,
    /// Unit front normal (right-hand rule over the corners).
    pub normal: DVec3,
}

impl Patch {
    /// The used corner indices.
    pub fn corners(&self) -> &[u32] {
        &self.corners[..self.corner_count as usize]
    }

    /// The patch as a fan of triangles `(c0, c1, c2)`, `(c0, c2, c3)`, counter-clockwise.
    pub fn triangles(&self) -> impl Iterator<Item = [u32; 3]> + '_ {
        let c = self.corners;
        (1..self.corner_count as usize - 1).map(move |k| [c[0], c[k], c[k + 1]])
    }
}

/// The faces of one scene surface (one JSON `polygon`, or all faces of an OBJ group).
#[derive(Clone, Debug)]
pub struct SurfaceFaces {
    /// Validated planar faces; faces that share vertex positions are meshed conformingly.
    pub faces: Vec<Polygon>,
}

/// Parameters of [`mesh_surfaces`].
#[derive(Clone, Copy, Debug)]
pub struct MeshOptions {
    /// Longest allowed patch edge, in scene units; must be > 0. Infinity means no subdivision
    /// (faces become patches, polygons other than triangles and convex quads triangulated).
    pub max_edge: f64,
    /// Faces of one surface meeting at a dihedral angle above this (degrees) do not share
    /// vertices, so per-vertex values are never averaged across the crease.
    pub crease_angle_deg: f64,
    /// Upper bound on the patch count, checked on an estimate before any allocation.
    pub max_patches: usize,
    /// Cut surfaces where others meet them, remove hidden parts and grade the mesh toward
    /// contacts ([`crate::imprint`]); `None` meshes every surface as given.
    pub imprint: Option<ImprintOptions>,
}

impl Default for MeshOptions {
    fn default() -> Self {
        MeshOptions {
            max_edge: f64::INFINITY,
            crease_angle_deg: 30.0,
            max_patches: 2_000_000,
            imprint: Some(ImprintOptions::default()),
        }
    }
}

/// Why a mesh could not be made.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// `max_edge` is zero, negative or NaN.
    #[error("max_edge must be a length > 0 (or infinite for no subdivision), got {max_edge}")]
    InvalidMaxEdge { max_edge: f64 },
    /// `crease_angle_deg` is outside [0, 180] or NaN.
    #[error("the crease angle must be between 0 and 180 degrees, got {crease_angle_deg}")]
    InvalidCreaseAngle { crease_angle_deg: f64 },
    /// The requested subdivision would exceed the patch budget.
    #[error(
        "max_edge {max_edge} would make about {estimated} patches, over the budget of {budget} \
         (raise --max-patches or max_edge)"
    )]
    TooManyPatches {
        max_edge: f64,
        estimated: u64,
        budget: usize,
    },
    /// Imprinting cut one surface into more triangles than the patch budget allows.
    #[error(
        "imprinting cuts it into {pieces} triangles where other surfaces meet it, over the patch \
         budget of {budget} (raise --max-patches, or mesh surfaces as given with --no-imprint)"
    )]
    TooManyPieces {
        surface: u32,
        pieces: u64,
        budget: usize,
    },
}

/// A conforming patch mesh of all surfaces of a scene.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Vertex positions; a vertex belongs to exactly one surface and one smoothing group.
    pub vertices: Vec<DVec3>,
    /// The patches, grouped by surface in scene order.
    pub patches: Vec<Patch>,
    /// For each surface, the range of its patches in `patches`.
    pub surface_patches: Vec<std::ops::Range<u32>>,
    /// CSR offsets of the vertex-to-patch adjacency (`vertices.len() + 1` entries).
    vertex_patch_offsets: Vec<u32>,
    /// CSR column indices of the vertex-to-patch adjacency.
    vertex_patch_indices: Vec<u32>,
    /// What imprinting did (contacts cut, hidden area, warnings); default when it did not run.
    pub imprint: ImprintSummary,
    /// Vertices that lie on an edge of a coarser patch without being its corner (a
    /// hierarchical mesh's T-junctions), in the order their values are interpolated; empty for
    /// a conforming mesh. [`Mesh::vertex_average`] gives each the mean of its edge's two ends,
    /// so per-vertex values are continuous across the coarse edge.
    pub hanging: Vec<HangingVertex>,
}

/// A vertex at the midpoint of the edge `(a, b)` of a coarser patch that does not have it as a
/// corner: its per-vertex value is `(value(a) + value(b)) / 2`. `a` or `b` may be hanging
/// vertices themselves, listed earlier.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HangingVertex {
    pub vertex: u32,
    pub a: u32,
    pub b: u32,
}

impl Mesh {
    /// Assembles a mesh and its vertex-to-patch adjacency.
    pub fn new(
        vertices: Vec<DVec3>,
        patches: Vec<Patch>,
        surface_patches: Vec<std::ops::Range<u32>>,
    ) -> Mesh {
        let mut counts = vec![0u32; vertices.len() + 1];
        for p in &patches {
            for &c in p.corners() {
                counts[c as usize + 1] += 1;
            }
        }
        for i in 1..counts.len() {
            counts[i] += counts[i - 1];
        }
        let mut fill = counts.clone();
        let mut indices = vec![0u32; *counts.last().unwrap_or(&0) as usize];
        for (pi, p) in patches.iter().enumerate() {
            for &c in p.corners() {
                indices[fill[c as usize] as usize] = pi as u32;
                fill[c as usize] += 1;
            }
        }
        Mesh {
            vertices,
            patches,
            surface_patches,
            vertex_patch_offsets: counts,
            vertex_patch_indices: indices,
            imprint: ImprintSummary::default(),
            hanging: Vec::new(),
        }
    }

    /// The patches that have vertex `v` as a corner, in increasing order.
    pub fn patches_around(&self, v: u32) -> &[u32] {
        let a = self.vertex_patch_offsets[v as usize] as usize;
        let b = self.vertex_patch_offsets[v as usize + 1] as usize;
        &self.vertex_patch_indices[a..b]
    }

    /// Per-vertex values: the area-weighted average of `patch_values` over the patches around
    /// each vertex (which never straddle surfaces or creases). A vertex with no patch gets 0.
    /// A hanging vertex ([`Mesh::hanging`]) then takes the mean of its coarse edge's two ends,
    /// in list order, so the values interpolate linearly along every coarse edge (no shading
    /// crack at T-junctions).
    ///
    /// Generic over any value that is `K` numbers (`[f64; K]`, or a channel type such as the
    /// solvers' `Rgb` that converts to and from one).
    pub fn vertex_average<const K: usize, T>(&self, patch_values: &[T]) -> Vec<T>
    where
        T: Copy + Into<[f64; K]> + From<[f64; K]>,
    {
        assert_eq!(patch_values.len(), self.patches.len());
        let mut out: Vec<T> = (0..self.vertices.len() as u32)
            .map(|v| {
                let mut acc = [0.0; K];
                let mut w = 0.0;
                for &p in self.patches_around(v) {
                    let a = self.patches[p as usize].area;
                    let value: [f64; K] = patch_values[p as usize].into();
                    w += a;
                    for k in 0..K {
                        acc[k] += a * value[k];
                    }
                }
                if w > 0.0 {
                    for x in &mut acc {
                        *x /= w;
                    }
                }
                T::from(acc)
            })
            .collect();
        for h in &self.hanging {
            let a: [f64; K] = out[h.a as usize].into();
            let b: [f64; K] = out[h.b as usize].into();
            out[h.vertex as usize] = T::from(std::array::from_fn(|k| 0.5 * (a[k] + b[k])));
        }
        out
    }

    /// The corner positions of patch `i`, in order (counter-clockwise from the front).
    ///
    /// # Panics
    /// If `i` is not a patch index.
    pub fn patch_polygon(&self, i: usize) -> Vec<DVec3> {
        self.patches[i]
            .corners()
            .iter()
            .map(|&c| self.vertices[c as usize])
            .collect()
    }

    /// The patch triangle of surface `surface` that holds point `p`: the patch index, the
    /// triangle's vertices (as [`Patch::triangles`] gives them) and `p`'s barycentric
    /// coordinates in it, for interpolating per-vertex values at a point as a Gouraud viewer
    /// does (`sum_k w_k v_k`). `p` is projected onto each triangle's plane; it is held when it
    /// lies within `tol` (scene units) of the triangle's plane and inside or on its edges
    /// (barycentric coordinates >= -1e-12). A linear scan over the surface's patches.
    pub fn locate(
        &self,
        surface: usize,
        p: DVec3,
        tol: f64,
    ) -> Option<(usize, [u32; 3], [f64; 3])> {
        let range = self.surface_patches.get(surface)?.clone();
        for i in range {
            let patch = &self.patches[i as usize];
            for t in patch.triangles() {
                let [a, b, c] = t.map(|v| self.vertices[v as usize]);
                let n = (b - a).cross(c - a);
                let twice = n.length();
                if twice == 0.0 {
                    continue;
                }
                let unit = n / twice;
                if (p - a).dot(unit).abs() > tol {
                    continue;
                }
                let w = [
                    (c - b).cross(p - b).dot(unit) / twice,
                    (a - c).cross(p - c).dot(unit) / twice,
                    (b - a).cross(p - a).dot(unit) / twice,
                ];
                if w.iter().all(|&x| x >= -1e-12) {
                    return Some((i as usize, t, w));
                }
            }
        }
        None
    }

    /// Total area of all patches.
    pub fn total_area(&self) -> f64 {
        self.patches.iter().map(|p| p.area).sum()
    }

    /// This mesh with the patches of each back surface `back` made from those of surface
    /// `front`, for every `(back, front)` in `pairs`: patch for patch in the front's order,
    /// corners reversed (so the normal is negated), on new vertices at the same positions (a
    /// vertex belongs to one surface), same area and centroid. Two-sided surfaces (diffusing
    /// panes) are meshed this way after imprinting, which would see a coplanar back-to-back
    /// pair as hiding each other. Each back surface must have no patches of its own; patches
    /// stay grouped by surface in surface order (later surfaces' patch indices shift).
    ///
    /// # Panics
    /// If a surface index is out of range or a back surface already has patches.
    pub fn with_back_sides(self, pairs: &[(usize, usize)]) -> Mesh {
        if pairs.is_empty() {
            return self;
        }
        let Mesh {
            mut vertices,
            patches,
            surface_patches,
            imprint,
            ..
        } = self;
        let mut front_of = vec![None; surface_patches.len()];
        for &(back, front) in pairs {
            assert!(
                surface_patches[back].is_empty(),
                "back surface {back} already has patches"
            );
            front_of[back] = Some(front);
        }
        let mut out = Vec::with_capacity(patches.len());
        let mut ranges = Vec::with_capacity(surface_patches.len());
        let mut copy = std::collections::HashMap::new();
        for (s, range) in surface_patches.iter().enumerate() {
            let start = out.len() as u32;
            match front_of[s] {
                None => out.extend_from_slice(&patches[range.start as usize..range.end as usize]),
                Some(front) => {
                    copy.clear();
                    let r = surface_patches[front].clone();
                    for p in &patches[r.start as usize..r.end as usize] {
                        let mut q = *p;
                        let n = p.corner_count as usize;
                        for k in 0..n {
                            let c = p.corners[n - 1 - k];
                            q.corners[k] = *copy.entry(c).or_insert_with(|| {
                                vertices.push(vertices[c as usize]);
                                (vertices.len() - 1) as u32
                            });
                        }
                        q.surface = SurfaceId(s as u32);
                        q.normal = -p.normal;
                        out.push(q);
                    }
                }
            }
            ranges.push(start..out.len() as u32);
        }
        let mut mesh = Mesh::new(vertices, out, ranges);
        mesh.imprint = imprint;
        mesh
    }
}

/// Meshes every surface into patches no longer than `options.max_edge`.
///
/// # Errors
/// [`MeshError::InvalidMaxEdge`] for a non-positive or NaN `max_edge`;
/// [`MeshError::InvalidCreaseAngle`] for a crease angle outside [0, 180] degrees;
/// [`MeshError::TooManyPatches`] when the estimate exceeds `options.max_patches` (checked
/// before allocating).
pub fn mesh_surfaces(surfaces: &[SurfaceFaces], options: &MeshOptions) -> Result<Mesh, MeshError> {
    crate::subdivide::mesh_surfaces(surfaces, options)
}
