//! Meshing: validated planar polygons in, a conforming mesh of patches out.
//!
//! Owns the geometry of the discretisation and nothing else: it does no I/O and knows no colour.
//! A [`Polygon`] is checked once in its constructor (finite, simple, planar, non-degenerate);
//! everything downstream assumes those properties. [`mesh_surfaces`] first imprints
//! ([`imprint`]: surfaces cut where others meet them, parts no light reaches removed, the mesh
//! graded toward contacts), then subdivides every surface into patches no longer than
//! `max_edge` (or the graded size near contacts) — structured grids for single convex quads,
//! longest-edge bisection (Rivara 1984) for everything else, its triangles paired into quads
//! where they form coplanar convex ones — so that patches of one surface
//! share vertices and the mesh has no T-junctions inside a surface. [`sphere`] tessellates a
//! sphere into such polygons (inscribed, latitude-longitude).
//!
//! Key design decision: a [`Patch`] is the unit of the linear system (row `i` of F is patch `i`),
//! and a mesh vertex is shared only by patches of one surface whose normals lie within the crease
//! angle. Per-vertex values are then a plain area-weighted average over
//! [`Mesh::patches_around`], never across surfaces or creases. Hierarchical radiosity
//! (Hanrahan et al. 1991) will give each patch a quadtree of elements below it; patch ids,
//! the vertex array and the adjacency stay as they are.

mod bisect;
mod crease;
mod grid;
pub mod imprint;
mod mesh;
mod pairing;
mod polygon;
pub mod sphere;
mod subdivide;

pub use imprint::{HiddenPart, ImprintOptions, ImprintSummary, ImprintWarning};
pub use mesh::{
    mesh_surfaces, HangingVertex, Mesh, MeshError, MeshOptions, Patch, PatchId, SurfaceFaces,
    SurfaceId,
};
pub use polygon::{Polygon, PolygonError, MAX_COORDINATE, MIN_DIAMETER, PLANARITY_TOLERANCE};
pub use subdivide::{estimate_patch_count, DEFAULT_GRADING_LEVELS, DEFAULT_GRADING_RATIO};
