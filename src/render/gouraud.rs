//! Flat and Gouraud shading of a solved mesh: the radiosity solution displayed as it is.
//!
//! `patches`: `L = B_i / pi` over patch `i` (the piecewise-constant solution). `gouraud`
//! (Gouraud 1971): `L = ((1 - u - v) B_a + u B_b + v B_c) / pi` with `B_a, B_b, B_c` the
//! per-vertex radiosities (area-weighted over the patches around each vertex, never across
//! surfaces or creases) at the corners of the hit triangle and `(u, v)` the hit's barycentric
//! coordinates. Back sides are black. No sampling: no noise; the error is the mesh's
//! discretisation error (first order in the patch size for flat shading, smoother for Gouraud).

use std::f64::consts::PI;

use glam::DVec3;

use crate::color::Rgb;
use crate::pipeline::Solved;
use crate::trace::{Hit, Tracer};

/// Where a ray met the mesh, with what interpolation needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// The patch hit.
    pub patch: u32,
    /// The hit point, from the barycentric coordinates (on the triangle to rounding).
    pub point: DVec3,
    /// The ray hit the patch's front side.
    pub front: bool,
    /// The corner vertices of the hit triangle and their barycentric weights.
    pub corners: [u32; 3],
    pub weights: [f64; 3],
}

impl SurfacePoint {
    /// The surface point of `hit`, a hit of `trace` (built from `solved.mesh`).
    pub fn of_hit(solved: &Solved, trace: &Tracer, hit: &Hit) -> SurfacePoint {
        let patch = trace.patch_of(hit.prim);
        let p = &solved.mesh.patches[patch as usize];
        let k = (hit.prim - trace.patch_prims(patch).start) as usize;
        let corners = p
            .triangles()
            .nth(k)
            .expect("TraceMesh numbers each patch's fan triangles in order");
        let weights = [1.0 - hit.u - hit.v, hit.u, hit.v];
        let v = |i: usize| solved.mesh.vertices[corners[i] as usize];
        let point = weights[0] * v(0) + weights[1] * v(1) + weights[2] * v(2);
        SurfacePoint {
            patch,
            point,
            front: hit.front,
            corners,
            weights,
        }
    }

    /// The barycentric interpolation `sum_k w_k v_k` of per-vertex `values` (any per-vertex
    /// colour quantity, e.g. radiosity W/m^2) at this point.
    pub fn interpolate(&self, values: &[Rgb]) -> Rgb {
        self.corners
            .iter()
            .zip(&self.weights)
            .map(|(&c, &w)| values[c as usize] * w)
            .sum()
    }

    /// The barycentric interpolation of per-vertex `normals` at this point (not normalised).
    pub fn interpolate_normal(&self, normals: &[[f64; 3]]) -> DVec3 {
        self.corners
            .iter()
            .zip(&self.weights)
            .map(|(&c, &w)| DVec3::from_array(normals[c as usize]) * w)
            .sum()
    }
}

/// Flat-shaded radiance `B_i / pi`, W/(m^2 sr) (0 on back sides).
pub fn flat_radiance(solved: &Solved, sp: &SurfacePoint) -> Rgb {
    if !sp.front {
        return Rgb::BLACK;
    }
    solved.radiosity[sp.patch as usize] / PI
}

/// Gouraud-shaded radiance, W/(m^2 sr): interpolated per-vertex radiosity over pi, clamped at
/// 0 (0 on back sides).
pub fn gouraud_radiance(solved: &Solved, sp: &SurfacePoint) -> Rgb {
    if !sp.front {
        return Rgb::BLACK;
    }
    sp.interpolate(&solved.vertex_radiosity)
        .map(|b| b.max(0.0) / PI)
}
