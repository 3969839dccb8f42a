//! Shading normals for Phong mode (Phong 1975): one unit normal per mesh vertex, interpolated
//! over each triangle by the renderer.
//!
//! A vertex's normal is the area-weighted mean of the normals of the patches around it. Meshing
//! shares a vertex only within one surface and one smoothing group (faces meeting at more than
//! the crease angle keep separate vertices), so these are crease-angle vertex normals: smooth
//! across a tessellated curve, sharp at a box edge. Error: for a surface tessellating a smooth
//! one, the mean of facet normals differs from the true normal by O(h^2) in the facet size h.

use glam::DVec3;
use meshing::Mesh;

use crate::scene::Scene;

/// The unit shading normal of every vertex of `mesh` (the mesh of `scene`).
pub fn vertex_normals(scene: &Scene, mesh: &Mesh) -> Vec<[f64; 3]> {
    let _ = scene;
    let normals: Vec<[f64; 3]> = mesh.patches.iter().map(|p| p.normal.to_array()).collect();
    mesh.vertex_average(&normals)
        .into_iter()
        .map(|n| DVec3::from_array(n).normalize_or_zero().to_array())
        .collect()
}
