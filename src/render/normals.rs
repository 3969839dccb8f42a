//! Shading normals for Phong mode (Phong 1975): one unit normal per mesh vertex, interpolated
//! over each triangle by the renderer.
//!
//! Each patch gives a value at each of its corners and a vertex's normal is the area-weighted
//! mean of the values of the patches around it, normalised. A patch meshed from a face with
//! corner normals (OBJ `vn`, [`crate::scene::Surface::normals`]) gives the face's corner
//! normals interpolated at the corner's position, normalised: barycentric over the fan
//! triangle `(0, k, k+1)` holding the point for a convex face, mean value coordinates
//! (Floater 2003, "Mean value coordinates"; in the form of Hormann & Floater 2006) for a
//! non-convex one. Both are exact at the face's corners and linear along its edges, so faces
//! sharing corner normals give the same value on their shared edge. Any other patch gives its
//! own normal: meshing shares a vertex only within one surface and one smoothing group (faces
//! meeting at more than the crease angle keep separate vertices), so these are crease-angle
//! vertex normals, smooth across a tessellated curve and sharp at a box edge.
//!
//! Meshing does not record which face a patch came from; it is found by a ray from `delta`
//! above the patch centroid along `-N`, over `t` in `(0, 2 delta)`, against a BVH of the ear-clipped
//! triangles of the surface's faces that face the same side, trying the offsets of
//! [`LOCATE_OFFSETS`] in turn. Cost: for each surface with normals, ear clipping (O(n^2) per
//! n-gon) and a BVH build O(F log F) over its F faces, then one ray O(log F) per patch and
//! O(n) per patch corner for the interpolation; surfaces without normals cost one pass over
//! their patches, as before.
//!
//! Error: barycentric and mean value weights are exact to a few ulps times the conditioning
//! of the point (face diameter over its distance to the nearest edge). Points within
//! [`CORNER_SNAP`] of a corner take its normal exactly, points within the angle [`EDGE_SNAP`]
//! of an edge take the linear interpolation along it (a weight error below `EDGE_SNAP`). For a
//! surface tessellating a smooth one without normals, the mean of facet normals differs from
//! the true normal by O(h^2) in the facet size h.
//!
//! | constant | meaning | value |
//! |---|---|---|
//! | [`LOCATE_OFFSETS`] | ray offsets `delta` tried in turn, relative to the surface's bounding-box diagonal | 1e-9, 1e-6, 1e-4 (the last covers the 1e-4 planarity tolerance of faces) |
//! | [`CORNER_SNAP`] | distance to a corner, relative to the face diameter, treated as 0 | 1e-12 |
//! | [`EDGE_SNAP`] | sine of the angle an edge subtends below which a point is on it | 1e-10 |

use glam::{DVec2, DVec3};
use meshing::{Mesh, Polygon};

use crate::sampling::orthonormal_basis;
use crate::scene::{Scene, Surface};
use crate::trace::{Bvh, Ray, OFFSET_ULPS};

/// Offsets of the face-locating ray above the patch centroid, relative to the surface's
/// bounding-box diagonal, tried in turn until one hits.
pub const LOCATE_OFFSETS: [f64; 3] = [1e-9, 1e-6, 1e-4];

/// Distance to a face corner, relative to the face diameter, below which a point is the corner.
pub const CORNER_SNAP: f64 = 1e-12;

/// Sine of the angle under which a point sees a face edge (from outside the edge's ends) below
/// which the point is on the edge.
pub const EDGE_SNAP: f64 = 1e-10;

/// The unit shading normal of every vertex of `mesh` (the mesh of `scene`); zero for a vertex
/// no patch uses.
pub fn vertex_normals(scene: &Scene, mesh: &Mesh) -> Vec<[f64; 3]> {
    // Each patch's shading normal at each of its corners, where its face has normals.
    let mut corner_normals: Vec<Option<[DVec3; 4]>> = vec![None; mesh.patches.len()];
    for range in &mesh.surface_patches {
        let Some(first) = mesh
            .patches
            .get(range.start as usize)
            .filter(|_| !range.is_empty())
        else {
            continue;
        };
        let Some(surface) = scene.surfaces.get(first.surface.0 as usize) else {
            continue;
        };
        if !surface.normals.iter().any(Option::is_some) {
            continue;
        }
        let locator = FaceLocator::new(surface);
        for p in range.clone() {
            let patch = &mesh.patches[p as usize];
            let Some(f) = locator.face_of(patch.centroid, patch.normal) else {
                continue;
            };
            let Some(Some(normals)) = surface.normals.get(f) else {
                continue;
            };
            let face = &surface.faces[f];
            let interpolant = Interpolant::new(face, normals);
            let mut out = [DVec3::ZERO; 4];
            for (o, &v) in out.iter_mut().zip(patch.corners()) {
                *o = interpolant.at(mesh.vertices[v as usize]);
            }
            corner_normals[p as usize] = Some(out);
        }
    }
    (0..mesh.vertices.len() as u32)
        .map(|v| {
            let mut sum = DVec3::ZERO;
            for &p in mesh.patches_around(v) {
                let patch = &mesh.patches[p as usize];
                let n = corner_normals[p as usize]
                    .and_then(|c| patch.corners().iter().position(|&x| x == v).map(|k| c[k]))
                    .unwrap_or(patch.normal);
                sum += patch.area * n;
            }
            sum.normalize_or_zero().to_array()
        })
        .collect()
}

/// Finds the face of a surface a patch was meshed from.
struct FaceLocator<'a> {
    surface: &'a Surface,
    bvh: Bvh,
    /// The face of each BVH triangle.
    face_of: Vec<u32>,
    /// The surface's bounding-box diagonal.
    scale: f64,
    /// The least offset that clears the intersection test's rounding.
    floor: f64,
}

impl<'a> FaceLocator<'a> {
    fn new(surface: &'a Surface) -> FaceLocator<'a> {
        let mut triangles = Vec::new();
        let mut face_of = Vec::new();
        for (f, face) in surface.faces.iter().enumerate() {
            let v = face.vertices();
            for [a, b, c] in face.triangulate() {
                triangles.push([v[a], v[b], v[c]]);
                face_of.push(f as u32);
            }
        }
        let bvh = Bvh::build(triangles);
        let bounds = bvh.bounds();
        let scale = if bvh.is_empty() {
            0.0
        } else {
            (bounds.max - bounds.min).length()
        };
        let floor = OFFSET_ULPS * f64::EPSILON * bvh.error_scale();
        FaceLocator {
            surface,
            bvh,
            face_of,
            scale,
            floor,
        }
    }

    /// The face under `centroid` (a point of a patch with unit normal `normal`), if any.
    fn face_of(&self, centroid: DVec3, normal: DVec3) -> Option<usize> {
        let same_side = |prim: u32| {
            self.surface.faces[self.face_of[prim as usize] as usize]
                .normal()
                .dot(normal)
                > 0.0
        };
        LOCATE_OFFSETS.iter().find_map(|rel| {
            let delta = rel * self.scale + self.floor;
            let ray = Ray::new(centroid + delta * normal, -normal);
            self.bvh
                .closest_hit_filtered(&ray, 0.0, 2.0 * delta, same_side)
                .map(|hit| self.face_of[hit.prim as usize] as usize)
        })
    }
}

/// The corner normals of one face, interpolated over it.
struct Interpolant<'a> {
    face: &'a Polygon,
    normals: &'a [DVec3],
    /// The face's corners in its plane, relative to corner 0.
    corners: Vec<DVec2>,
    basis: (DVec3, DVec3),
}

impl<'a> Interpolant<'a> {
    /// Precondition: `normals` has one entry per vertex of `face`.
    fn new(face: &'a Polygon, normals: &'a [DVec3]) -> Interpolant<'a> {
        let basis = orthonormal_basis(face.normal());
        let o = face.vertices()[0];
        let corners = face
            .vertices()
            .iter()
            .map(|p| DVec2::new((*p - o).dot(basis.0), (*p - o).dot(basis.1)))
            .collect();
        Interpolant {
            face,
            normals,
            corners,
            basis,
        }
    }

    /// The unit interpolated normal at `x` (a point of the face, projected onto its plane);
    /// the face normal where the interpolated vector vanishes.
    fn at(&self, x: DVec3) -> DVec3 {
        let d = x - self.face.vertices()[0];
        let x = DVec2::new(d.dot(self.basis.0), d.dot(self.basis.1));
        let tol = CORNER_SNAP * self.face.diameter();
        let weights = if self.face.is_convex() {
            fan_weights(&self.corners, x, tol)
        } else {
            None
        }
        .or_else(|| mean_value_weights(&self.corners, x, tol));
        weights
            .and_then(|w| {
                w.iter()
                    .zip(self.normals)
                    .map(|(w, n)| *w * *n)
                    .sum::<DVec3>()
                    .try_normalize()
            })
            .unwrap_or(self.face.normal())
    }
}

/// The weight on corner `i` alone, if `x` is within `tol` of it.
fn corner_weights(corners: &[DVec2], x: DVec2, tol: f64) -> Option<Vec<f64>> {
    let i = corners.iter().position(|c| c.distance(x) <= tol)?;
    let mut w = vec![0.0; corners.len()];
    w[i] = 1.0;
    Some(w)
}

/// Barycentric weights of `x` in the fan triangle `(0, k, k+1)` of a convex polygon that holds
/// it best (largest least weight, so points on a diagonal or just outside are handled); None
/// if every fan triangle is degenerate.
fn fan_weights(corners: &[DVec2], x: DVec2, tol: f64) -> Option<Vec<f64>> {
    if let Some(w) = corner_weights(corners, x, tol) {
        return Some(w);
    }
    let p0 = corners[0];
    let mut best: Option<(f64, usize, [f64; 3])> = None;
    for k in 1..corners.len() - 1 {
        let (pk, pl) = (corners[k], corners[k + 1]);
        let area = (pk - p0).perp_dot(pl - p0);
        if area <= 0.0 {
            continue;
        }
        let b = [
            (pk - x).perp_dot(pl - x) / area,
            (x - p0).perp_dot(pl - p0) / area,
            (pk - p0).perp_dot(x - p0) / area,
        ];
        let least = b[0].min(b[1]).min(b[2]);
        if best.is_none_or(|(l, ..)| least > l) {
            best = Some((least, k, b));
        }
    }
    let (_, k, b) = best?;
    let mut w = vec![0.0; corners.len()];
    w[0] = b[0];
    w[k] = b[1];
    w[k + 1] = b[2];
    Some(w)
}

/// Mean value coordinates of `x` with respect to the polygon `corners` (Floater 2003), as
/// `w_i = (tan(a_(i-1) / 2) + tan(a_i / 2)) / r_i` normalised, `a_i` the signed angle corner
/// `i` and `i + 1` subtend at `x`, `tan(a_i / 2) = (r_i r_(i+1) - D_i) / A_i` (Hormann &
/// Floater 2006). Well defined off the boundary of any simple polygon; on it, the corner or
/// the linear interpolation along the edge. None if the weights do not sum to a finite
/// non-zero value.
fn mean_value_weights(corners: &[DVec2], x: DVec2, tol: f64) -> Option<Vec<f64>> {
    if let Some(w) = corner_weights(corners, x, tol) {
        return Some(w);
    }
    let n = corners.len();
    let s: Vec<DVec2> = corners.iter().map(|c| *c - x).collect();
    let r: Vec<f64> = s.iter().map(|s| s.length()).collect();
    let mut tan_half = vec![0.0; n];
    for i in 0..n {
        let j = (i + 1) % n;
        let area = s[i].perp_dot(s[j]);
        let dot = s[i].dot(s[j]);
        let rr = r[i] * r[j];
        if area.abs() <= EDGE_SNAP * rr {
            if dot < 0.0 {
                // On edge i: linear along it.
                let mut w = vec![0.0; n];
                w[i] = r[j] / (r[i] + r[j]);
                w[j] = r[i] / (r[i] + r[j]);
                return Some(w);
            }
            // On the edge's line beyond its ends: the angle is (nearly) 0.
            tan_half[i] = area / (2.0 * rr);
        } else {
            tan_half[i] = (rr - dot) / area;
        }
    }
    let mut w: Vec<f64> = (0..n)
        .map(|i| (tan_half[(i + n - 1) % n] + tan_half[i]) / r[i])
        .collect();
    let total: f64 = w.iter().sum();
    if !(total.is_finite() && total != 0.0) {
        return None;
    }
    for w in &mut w {
        *w /= total;
    }
    Some(w)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sampling::Pcg32;

    /// An L-shaped hexagon (non-convex at corner 3) of side 2 with a 1 x 1 notch.
    fn ell() -> Vec<DVec2> {
        [[0., 0.], [2., 0.], [2., 1.], [1., 1.], [1., 2.], [0., 2.]]
            .iter()
            .map(|p| DVec2::from_array(*p))
            .collect()
    }

    fn inside_ell(p: DVec2) -> bool {
        (0.0..2.0).contains(&p.x) && (0.0..2.0).contains(&p.y) && !(p.x > 1.0 && p.y > 1.0)
    }

    /// Linear precision (Floater 2003): mean value weights sum to 1 and reproduce the point,
    /// inside a non-convex polygon, on its edges and at its corners.
    #[test]
    fn mean_value_coordinates_have_linear_precision() {
        let c = ell();
        let mut rng = Pcg32::new(7, 0);
        let mut points = vec![
            DVec2::new(1.0, 0.5),
            DVec2::new(0.5, 1.5),
            DVec2::new(1.0, 1.0),
            DVec2::new(1.5, 1.0),
            DVec2::new(1.0, 1.5),
            DVec2::new(0.0, 0.7),
        ];
        while points.len() < 200 {
            let p = DVec2::new(2.0 * rng.next_f64(), 2.0 * rng.next_f64());
            if inside_ell(p) {
                points.push(p);
            }
        }
        for x in points {
            let w = mean_value_weights(&c, x, 1e-12).expect("inside");
            let sum: f64 = w.iter().sum();
            let back: DVec2 = w.iter().zip(&c).map(|(w, c)| *w * *c).sum();
            assert!((sum - 1.0).abs() < 1e-12, "x {x}: weights {w:?} sum {sum}");
            assert!(
                back.distance(x) < 1e-12,
                "x {x}: reproduced {back}, weights {w:?}"
            );
        }
        // On edge 3 (from (1,1) to (1,2)) only its ends have weight.
        let w = mean_value_weights(&c, DVec2::new(1.0, 1.25), 1e-12).unwrap();
        assert_eq!(w, vec![0.0, 0.0, 0.0, 0.75, 0.25, 0.0]);
    }

    /// Fan barycentrics on a convex pentagon: exact at corners, reproduce the point inside.
    #[test]
    fn fan_weights_reproduce_points_of_a_convex_polygon() {
        let c: Vec<DVec2> = (0..5)
            .map(|k| {
                let a = std::f64::consts::TAU * f64::from(k) / 5.0;
                DVec2::new(a.cos(), a.sin())
            })
            .collect();
        for (i, corner) in c.iter().enumerate() {
            let w = fan_weights(&c, *corner, 1e-12).unwrap();
            assert_eq!(w[i], 1.0, "corner {i}: {w:?}");
        }
        let mut rng = Pcg32::new(3, 0);
        for _ in 0..100 {
            let x = DVec2::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5);
            let w = fan_weights(&c, x, 1e-12).unwrap();
            let back: DVec2 = w.iter().zip(&c).map(|(w, c)| *w * *c).sum();
            assert!(w.iter().all(|w| *w >= -1e-15), "x {x}: {w:?}");
            assert!(back.distance(x) < 1e-14, "x {x}: reproduced {back}");
        }
    }
}
