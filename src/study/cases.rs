//! The analytic cases of the convergence study: scenes built in code and their exact answers.
//!
//! Every case is single-bounce or uniform, so its exact radiosity is a closed form
//! (`data/analytic/<case>.md` documents each one):
//!
//! | case | scene | exact answer |
//! |---|---|---|
//! | `cube` | unit cube, every wall `E = 1`, `rho = (0.9, 0.99, 0.999)` per channel | `B = E / (1 - rho)` |
//! | `sphere` | UV sphere of planar quads, a polar cap `E = 1`, `rho = (0.5, 0.9, 0.99)` | `B_i = E_i + rho E_avg / (1 - rho)` (the smooth sphere, where `F_ij = A_j / A`) |
//! | `parallel` | black unit emitter `E = 1` at height 1 over a unit receiver `rho = 0.5` | `B(x) = rho E F(x -> emitter)` (Howell B-3 by superposition) |
//! | `perpendicular` | black unit wall `E = 1` standing on the unit receiver's edge | `B(x) = rho E F(x -> wall)` (Howell's element to perpendicular rectangle, two corners) |
//! | `occluded` | `parallel` with a black square `[0.3, 0.7]^2` at height 0.5 between | `B(x) = rho E (F(x -> emitter) - F(x -> emitter ∩ shadow(x)))`, the blocker's shadow a rectangle |
//!
//! Patch truth is the patch average of the pointwise answer by tensor Gauss-Legendre on the
//! patch's bilinear map (`QUAD_POINTS` points per direction, composite and graded toward the
//! patch sides for the perpendicular case, where `B` has a `y ln y` term at the shared edge):
//! relative quadrature error below 1e-9 on the smooth cases and about 1e-7 at the shared edge,
//! far below every method's error. Vertex truth is the pointwise answer at the vertex.

use std::f64::consts::PI;

use glam::{DVec2, DVec3};
use meshing::{Mesh, Polygon};

use crate::color::Rgb;
use crate::form_factor::closed_form::{
    element_to_parallel_rectangle, element_to_perpendicular_rectangle, Rect,
};
use crate::scene::{Material, Scene, Surface};

/// Gauss-Legendre points per direction and sub-interval of the patch-average quadrature.
const QUAD_POINTS: usize = 8;

/// Reflectance of the receivers of the plate cases.
pub const PLATE_RHO: f64 = 0.5;
/// Reflectance per channel of the closed cube.
pub const CUBE_RHO: Rgb = Rgb::new(0.9, 0.99, 0.999);
/// Reflectance per channel of the integrating sphere.
pub const SPHERE_RHO: Rgb = Rgb::new(0.5, 0.9, 0.99);
/// Height of the occluder in the `occluded` case, and its extent in x and y.
pub const BLOCKER_Z: f64 = 0.5;
pub const BLOCKER_LO: f64 = 0.3;
pub const BLOCKER_HI: f64 = 0.7;

/// The analytic cases, by name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CaseId {
    Cube,
    Sphere,
    Parallel,
    Perpendicular,
    Occluded,
}

impl CaseId {
    /// Every case, in the order of the tables.
    pub const ALL: [CaseId; 5] = [
        CaseId::Cube,
        CaseId::Sphere,
        CaseId::Parallel,
        CaseId::Perpendicular,
        CaseId::Occluded,
    ];

    /// The command-line name.
    pub fn name(self) -> &'static str {
        match self {
            CaseId::Cube => "cube",
            CaseId::Sphere => "sphere",
            CaseId::Parallel => "parallel",
            CaseId::Perpendicular => "perpendicular",
            CaseId::Occluded => "occluded",
        }
    }

    /// One line on what the case is and what its exact answer is.
    pub fn description(self) -> &'static str {
        match self {
            CaseId::Cube => {
                "closed unit cube, E = 1, rho = (0.9, 0.99, 0.999): B = E / (1 - rho) everywhere"
            }
            CaseId::Sphere => {
                "UV sphere, polar cap E = 1, rho = (0.5, 0.9, 0.99): B_i = E_i + rho E_avg / (1 - rho)"
            }
            CaseId::Parallel => {
                "black emitter 1 above a receiver rho = 0.5: B(x) = rho E F(x -> emitter)"
            }
            CaseId::Perpendicular => {
                "black wall on the receiver's edge: B(x) = rho E F(x -> wall), singular at the edge"
            }
            CaseId::Occluded => {
                "parallel plates with a black blocker at half height: F to the unblocked remainder"
            }
        }
    }
}

impl std::fmt::Display for CaseId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for CaseId {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let lower = s.trim().to_ascii_lowercase();
        CaseId::ALL
            .into_iter()
            .find(|c| c.name() == lower)
            .ok_or_else(|| {
                format!(
                    "unknown study case '{s}' (expected cube, sphere, parallel, perpendicular or occluded)"
                )
            })
    }
}

/// One resolution of a case: the scene, the max edge to mesh each surface with, and which
/// surfaces the errors are measured on.
pub struct Instance {
    pub scene: Scene,
    /// `max_edge[s]`: longest patch edge on surface s. Emitters and blockers of the plate cases
    /// stay coarse (their radiosity is E exactly; only the receiver needs refining), which keeps
    /// the pair count linear in the receiver's patch count.
    pub max_edge: Vec<f64>,
    /// `measured[s]`: surface s enters the error norms.
    pub measured: Vec<bool>,
}

/// Longest edge of the emitter of the `parallel` and `perpendicular` cases (4 x 4 patches).
pub const EMITTER_EDGE: f64 = 0.25;
/// Coarsest edge of the emitter and blocker of the `occluded` case (refined with the receiver
/// down to this, so partially occluded pairs stay few).
pub const OCCLUDED_EDGE: f64 = 0.125;

/// The resolutions of a case: divisions of the unit edge of the refined surfaces, latitude
/// rings for the sphere.
pub fn levels(case: CaseId, quick: bool) -> Vec<usize> {
    match (case, quick) {
        // The cube's answer is the same at every level: the levels test closure and solvers.
        (CaseId::Cube, false) => vec![1, 2, 4],
        (CaseId::Cube, true) => vec![1, 2],
        // Latitude rings (longitude segments: twice as many; the cap: the first quarter).
        (CaseId::Sphere, false) => vec![4, 8, 12, 16],
        (CaseId::Sphere, true) => vec![4, 8],
        (CaseId::Occluded, true) => vec![2, 4, 8],
        // Level 32 for the hemicube only (see `study::grid`).
        (CaseId::Parallel, true) => vec![2, 4, 8, 16, 32],
        (_, false) => vec![4, 8, 16, 32],
        (_, true) => vec![2, 4, 8, 16],
    }
}

/// The scene of `case` at resolution `level` (see [`levels`]).
pub fn instance(case: CaseId, level: usize) -> Instance {
    let level = level.max(1);
    let h = 1.0 / level as f64;
    match case {
        CaseId::Cube => {
            let m = vec![material("wall", CUBE_RHO, Rgb::splat(1.0))];
            let surfaces = cube_quads()
                .into_iter()
                .map(|(name, quad)| surface(name, 0, vec![quad]))
                .collect();
            Instance {
                scene: scene("study_cube", m, surfaces),
                max_edge: vec![h; 6],
                measured: vec![true; 6],
            }
        }
        CaseId::Sphere => {
            let level = level.max(4);
            let (cap, rest) = uv_sphere(level, level * 2, level / 4);
            let m = vec![
                material("cap", SPHERE_RHO, Rgb::splat(1.0)),
                material("wall", SPHERE_RHO, Rgb::BLACK),
            ];
            Instance {
                scene: scene(
                    "study_sphere",
                    m,
                    vec![surface("cap", 0, cap), surface("wall", 1, rest)],
                ),
                // Facets are the patches: no subdivision.
                max_edge: vec![4.0; 2],
                measured: vec![true; 2],
            }
        }
        CaseId::Parallel | CaseId::Perpendicular | CaseId::Occluded => {
            let mut m = vec![
                material("receiver", Rgb::splat(PLATE_RHO), Rgb::BLACK),
                material("emitter", Rgb::BLACK, Rgb::splat(1.0)),
            ];
            let receiver = rect_xy(0.0, 1.0, 0.0, 1.0, 0.0, true);
            let emitter = if case == CaseId::Perpendicular {
                // The wall y = 0, x in [0, 1], z in [0, 1], facing +y.
                quad([
                    [0.0, 0.0, 0.0],
                    [0.0, 0.0, 1.0],
                    [1.0, 0.0, 1.0],
                    [1.0, 0.0, 0.0],
                ])
            } else {
                rect_xy(0.0, 1.0, 0.0, 1.0, 1.0, false)
            };
            let mut surfaces = vec![
                surface("receiver", 0, vec![receiver]),
                surface("emitter", 1, vec![emitter]),
            ];
            let mut max_edge = vec![h, EMITTER_EDGE];
            if case == CaseId::Occluded {
                m.push(material("black", Rgb::BLACK, Rgb::BLACK));
                let blocker = rect_xy(
                    BLOCKER_LO, BLOCKER_HI, BLOCKER_LO, BLOCKER_HI, BLOCKER_Z, false,
                );
                surfaces.push(surface("blocker", 2, vec![blocker]));
                max_edge = vec![h, h.max(OCCLUDED_EDGE), h.max(OCCLUDED_EDGE)];
            }
            let mut measured = vec![false; surfaces.len()];
            measured[0] = true;
            Instance {
                scene: scene(&format!("study_{}", case.name()), m, surfaces),
                max_edge,
                measured,
            }
        }
    }
}

/// Meshes every surface of `inst` at its own max edge and joins the meshes, surfaces in scene
/// order (so patch i of the result is row i of F, as everywhere).
///
/// # Errors
/// [`meshing::MeshError`] from any surface.
pub fn mesh_instance(inst: &Instance, crease_angle_deg: f64) -> Result<Mesh, meshing::MeshError> {
    let (mut vertices, mut patches, mut ranges) = (Vec::new(), Vec::new(), Vec::new());
    for (s, surf) in inst.scene.surfaces.iter().enumerate() {
        let part = meshing::mesh_surfaces(
            &[meshing::SurfaceFaces {
                faces: surf.faces.clone(),
            }],
            &meshing::MeshOptions {
                max_edge: inst.max_edge[s],
                crease_angle_deg,
                max_patches: crate::pipeline::DEFAULT_MAX_PATCHES,
                // Each surface is meshed alone here (its own max_edge), so there is nothing
                // to imprint; the analytic cases' surfaces meet edge to edge.
                imprint: None,
            },
        )?;
        let offset = vertices.len() as u32;
        let start = patches.len() as u32;
        vertices.extend_from_slice(&part.vertices);
        patches.extend(part.patches.into_iter().map(|mut p| {
            let used = p.corner_count as usize;
            for c in &mut p.corners[..used] {
                *c += offset;
            }
            p.surface = meshing::SurfaceId(s as u32);
            p
        }));
        ranges.push(start..patches.len() as u32);
    }
    Ok(Mesh::new(vertices, patches, ranges))
}

/// Exact radiosity (W/m^2) per patch or per vertex; `None` where nothing is measured.
pub type Truth = Vec<Option<Rgb>>;

/// Exact per-patch values (patch averages) and per-vertex values of `case` on `mesh`, per
/// channel; entries on unmeasured surfaces are `None`.
pub fn exact(case: CaseId, inst: &Instance, mesh: &Mesh) -> (Truth, Truth) {
    let measured = |s: u32| inst.measured.get(s as usize).copied().unwrap_or(false);
    let vertex_surface = |v: usize| {
        mesh.patches_around(v as u32)
            .first()
            .map(|&p| mesh.patches[p as usize].surface.0)
    };
    match case {
        CaseId::Cube => {
            let b = CUBE_RHO.map(|rho| 1.0 / (1.0 - rho));
            (
                vec![Some(b); mesh.patches.len()],
                (0..mesh.vertices.len())
                    .map(|v| vertex_surface(v).map(|_| b))
                    .collect(),
            )
        }
        CaseId::Sphere => {
            let emission: Vec<f64> = mesh
                .patches
                .iter()
                .map(|p| inst.scene.material_of(p.surface.0 as usize).emission.0[0])
                .collect();
            let total: f64 = mesh.patches.iter().map(|p| p.area).sum();
            let e_avg = mesh
                .patches
                .iter()
                .zip(&emission)
                .map(|(p, e)| p.area * e)
                .sum::<f64>()
                / total;
            let b = |e: f64| SPHERE_RHO.map(|rho| e + rho * e_avg / (1.0 - rho));
            let patches = emission.iter().map(|&e| Some(b(e))).collect();
            let vertices = (0..mesh.vertices.len())
                .map(|v| {
                    vertex_surface(v).map(|s| b(inst.scene.material_of(s as usize).emission.0[0]))
                })
                .collect();
            (patches, vertices)
        }
        CaseId::Parallel | CaseId::Perpendicular | CaseId::Occluded => {
            let f = |x: DVec3| PLATE_RHO * receiver_factor(case, x.x, x.y);
            let graded = case == CaseId::Perpendicular;
            let patches = mesh
                .patches
                .iter()
                .map(|p| {
                    measured(p.surface.0).then(|| {
                        let corners: Vec<DVec3> = p
                            .corners()
                            .iter()
                            .map(|&v| mesh.vertices[v as usize])
                            .collect();
                        Rgb::splat(patch_average(&corners, &f, graded))
                    })
                })
                .collect();
            let vertices = (0..mesh.vertices.len())
                .map(|v| {
                    vertex_surface(v)
                        .filter(|&s| measured(s))
                        .map(|_| Rgb::splat(f(mesh.vertices[v])))
                })
                .collect();
            (patches, vertices)
        }
    }
}

/// The form factor from the receiver point `(x, y, 0)` (normal +z) to the emitter of a plate
/// case, and for `occluded` to its part the blocker leaves visible.
pub fn receiver_factor(case: CaseId, x: f64, y: f64) -> f64 {
    let to = |r: Rect| {
        if r.x1 <= r.x0 || r.y1 <= r.y0 {
            0.0
        } else {
            element_to_parallel_rectangle(
                Rect {
                    x0: r.x0 - x,
                    x1: r.x1 - x,
                    y0: r.y0 - y,
                    y1: r.y1 - y,
                },
                1.0,
            )
        }
    };
    let emitter = Rect {
        x0: 0.0,
        x1: 1.0,
        y0: 0.0,
        y1: 1.0,
    };
    match case {
        CaseId::Perpendicular => {
            // Two corner-aligned parts of the wall, left and right of the point's foot.
            let part = |width: f64| {
                if width <= 0.0 {
                    0.0
                } else if y <= 0.0 {
                    // The limit on the shared edge: a quarter hemisphere per part.
                    0.25
                } else {
                    element_to_perpendicular_rectangle(width, 1.0, y)
                }
            };
            part(1.0 - x) + part(x)
        }
        CaseId::Occluded => {
            // The blocker's shadow on the emitter plane z = 1, seen from (x, y, 0): the blocker
            // scaled by 1 / BLOCKER_Z about the point, an axis-aligned rectangle.
            let s = 1.0 / BLOCKER_Z;
            let shadow = Rect {
                x0: (x + s * (BLOCKER_LO - x)).max(0.0),
                x1: (x + s * (BLOCKER_HI - x)).min(1.0),
                y0: (y + s * (BLOCKER_LO - y)).max(0.0),
                y1: (y + s * (BLOCKER_HI - y)).min(1.0),
            };
            to(emitter) - to(shadow)
        }
        _ => to(emitter),
    }
}

/// Composite rule on [0, 1]: `QUAD_POINTS` Gauss points on each interval between `breaks`.
fn composite(breaks: &[f64]) -> Vec<(f64, f64)> {
    let base = crate::form_factor::analytic::gauss_legendre01(QUAD_POINTS);
    let mut out = Vec::new();
    for w in breaks.windows(2) {
        let (a, b) = (w[0], w[1]);
        out.extend(base.iter().map(|&(t, wt)| (a + (b - a) * t, (b - a) * wt)));
    }
    out
}

/// The average of `f` over a planar patch (a triangle or a quad), by tensor Gauss-Legendre on
/// its bilinear map (triangles: the collapsed square); `graded` refines geometrically toward
/// every side of the parameter square, for integrands singular in their derivatives there.
fn patch_average(corners: &[DVec3], f: &dyn Fn(DVec3) -> f64, graded: bool) -> f64 {
    let breaks: Vec<f64> = if graded {
        vec![
            0.0,
            1.0 / 256.0,
            1.0 / 64.0,
            1.0 / 16.0,
            0.25,
            0.5,
            0.75,
            15.0 / 16.0,
            63.0 / 64.0,
            255.0 / 256.0,
            1.0,
        ]
    } else {
        vec![0.0, 0.5, 1.0]
    };
    let rule = composite(&breaks);
    let (p0, p1, p2, p3) = match corners {
        [a, b, c] => (*a, *b, *c, *c),
        [a, b, c, d] => (*a, *b, *c, *d),
        _ => return f64::NAN,
    };
    let (mut sum, mut area) = (0.0, 0.0);
    for &(u, wu) in &rule {
        for &(v, wv) in &rule {
            let p =
                (1.0 - u) * (1.0 - v) * p0 + u * (1.0 - v) * p1 + u * v * p2 + (1.0 - u) * v * p3;
            let du = (1.0 - v) * (p1 - p0) + v * (p2 - p3);
            let dv = (1.0 - u) * (p3 - p0) + u * (p2 - p1);
            let jac = du.cross(dv).length() * wu * wv;
            sum += jac * f(p);
            area += jac;
        }
    }
    sum / area
}

/// A diffuse material: `reflectance` per channel, `emission` in W/m^2.
fn material(name: &str, reflectance: Rgb, emission: Rgb) -> Material {
    Material::diffuse(name, reflectance, emission)
}

fn surface(name: &str, material: usize, faces: Vec<Polygon>) -> Surface {
    Surface::new(name, material, faces)
}

fn scene(name: &str, materials: Vec<Material>, surfaces: Vec<Surface>) -> Scene {
    Scene::new(name, materials, surfaces)
}

/// A polygon from hard-coded, valid points.
fn quad(points: [[f64; 3]; 4]) -> Polygon {
    Polygon::new(points.iter().map(|p| DVec3::from_array(*p)).collect())
        .expect("the study's hard-coded polygons are valid")
}

/// The rectangle `[x0, x1] x [y0, y1]` in the plane `z`, facing +z (`up`) or -z.
fn rect_xy(x0: f64, x1: f64, y0: f64, y1: f64, z: f64, up: bool) -> Polygon {
    let mut p = [[x0, y0, z], [x1, y0, z], [x1, y1, z], [x0, y1, z]];
    if !up {
        p.reverse();
    }
    quad(p)
}

/// The six walls of the unit cube, facing inward.
fn cube_quads() -> Vec<(&'static str, Polygon)> {
    vec![
        ("floor", rect_xy(0.0, 1.0, 0.0, 1.0, 0.0, true)),
        ("ceiling", rect_xy(0.0, 1.0, 0.0, 1.0, 1.0, false)),
        (
            "x0",
            quad([
                [0.0, 0.0, 0.0],
                [0.0, 1.0, 0.0],
                [0.0, 1.0, 1.0],
                [0.0, 0.0, 1.0],
            ]),
        ),
        (
            "x1",
            quad([
                [1.0, 0.0, 0.0],
                [1.0, 0.0, 1.0],
                [1.0, 1.0, 1.0],
                [1.0, 1.0, 0.0],
            ]),
        ),
        (
            "y0",
            quad([
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 1.0],
                [1.0, 0.0, 1.0],
                [1.0, 0.0, 0.0],
            ]),
        ),
        (
            "y1",
            quad([
                [0.0, 1.0, 0.0],
                [1.0, 1.0, 0.0],
                [1.0, 1.0, 1.0],
                [0.0, 1.0, 1.0],
            ]),
        ),
    ]
}

/// The unit sphere as `rings x segments` facets (triangles at the poles, planar isosceles
/// trapezoids elsewhere), facing inward; the first `cap_rings` rings from the +z pole apart.
fn uv_sphere(rings: usize, segments: usize, cap_rings: usize) -> (Vec<Polygon>, Vec<Polygon>) {
    let point = |i: usize, j: usize| {
        let theta = PI * i as f64 / rings as f64;
        let phi = 2.0 * PI * (j % segments) as f64 / segments as f64;
        let r = DVec2::new(phi.cos(), phi.sin()) * theta.sin();
        DVec3::new(r.x, r.y, theta.cos())
    };
    let (mut cap, mut rest) = (Vec::new(), Vec::new());
    for i in 0..rings {
        for j in 0..segments {
            let mut pts = vec![
                point(i, j),
                point(i + 1, j),
                point(i + 1, j + 1),
                point(i, j + 1),
            ];
            if i == 0 {
                pts.remove(3);
            } else if i + 1 == rings {
                pts.remove(1);
            }
            // Facing inward: the normal points to the centre.
            let centroid = pts.iter().copied().sum::<DVec3>() / pts.len() as f64;
            let mut polygon = Polygon::new(pts.clone()).expect("sphere facets are valid");
            if polygon.normal().dot(centroid) > 0.0 {
                pts.reverse();
                polygon = Polygon::new(pts).expect("sphere facets are valid");
            }
            if i < cap_rings {
                cap.push(polygon);
            } else {
                rest.push(polygon);
            }
        }
    }
    (cap, rest)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::form_factor::analytic::point_to_polygon;

    /// The pointwise truths against the independent contour-integral kernel.
    #[test]
    fn receiver_factors_match_the_point_kernel() {
        let n = DVec3::Z;
        let emitter: Vec<DVec3> = rect_xy(0.0, 1.0, 0.0, 1.0, 1.0, false).vertices().to_vec();
        let wall = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(1.0, 0.0, 1.0),
            DVec3::new(1.0, 0.0, 0.0),
        ];
        for &(x, y) in &[
            (0.5, 0.5),
            (0.1, 0.9),
            (0.95, 0.02),
            (0.0, 0.3),
            (0.3, 0.001),
        ] {
            let p = DVec3::new(x, y, 0.0);
            let want = point_to_polygon(p, n, &emitter);
            let got = receiver_factor(CaseId::Parallel, x, y);
            assert!(
                (got - want).abs() < 1e-12,
                "parallel at ({x}, {y}): {got} vs {want}"
            );
            let want = point_to_polygon(p, n, &wall);
            let got = receiver_factor(CaseId::Perpendicular, x, y);
            assert!(
                (got - want).abs() < 1e-12,
                "perpendicular at ({x}, {y}): {got} vs {want}"
            );
        }
    }

    #[test]
    fn the_occluded_factor_is_the_emitter_minus_the_shadow() {
        // At (0.1, 0.1) the shadow covers [0.5, 1] x [0.5, 1] of the emitter... scaled: the
        // blocker [0.3, 0.7] seen from 0.1 at half height lands on [0.5, 1.3] -> [0.5, 1].
        let shadow: Vec<DVec3> = rect_xy(0.5, 1.0, 0.5, 1.0, 1.0, false).vertices().to_vec();
        let emitter: Vec<DVec3> = rect_xy(0.0, 1.0, 0.0, 1.0, 1.0, false).vertices().to_vec();
        let p = DVec3::new(0.1, 0.1, 0.0);
        let want = point_to_polygon(p, DVec3::Z, &emitter) - point_to_polygon(p, DVec3::Z, &shadow);
        let got = receiver_factor(CaseId::Occluded, 0.1, 0.1);
        assert!((got - want).abs() < 1e-12, "{got} vs {want}");
    }

    #[test]
    fn patch_averages_are_exact_for_bilinear_integrands_and_converge_at_the_edge() {
        let sq = rect_xy(0.0, 0.5, 0.0, 0.25, 0.0, true).vertices().to_vec();
        let avg = patch_average(&sq, &|p| 1.0 + p.x * p.y + p.x * p.x, false);
        let want = 1.0 + 0.25 * 0.125 + 0.25 / 3.0;
        assert!((avg - want).abs() < 1e-14, "{avg} vs {want}");
        // The edge patch of the perpendicular case: graded against a much finer graded rule.
        let edge = rect_xy(0.25, 0.5, 0.0, 0.25, 0.0, true).vertices().to_vec();
        let f = |p: DVec3| receiver_factor(CaseId::Perpendicular, p.x, p.y);
        let coarse = patch_average(&edge, &f, true);
        let halves: f64 = [(0.0, 0.125), (0.125, 0.25)]
            .iter()
            .map(|&(y0, y1)| {
                let r = rect_xy(0.25, 0.5, y0, y1, 0.0, true).vertices().to_vec();
                patch_average(&r, &f, true)
            })
            .sum::<f64>()
            / 2.0;
        assert!(
            (coarse - halves).abs() < 1e-8 * coarse,
            "{coarse} vs {halves}"
        );
    }

    #[test]
    fn every_instance_meshes() {
        for case in CaseId::ALL {
            for level in levels(case, true) {
                let inst = instance(case, level);
                assert_eq!(inst.measured.len(), inst.scene.surfaces.len(), "{case}");
            }
        }
    }
}
