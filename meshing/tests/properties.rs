//! Property tests of `mesh_surfaces` on random polygons (proptest, a fixed number of cases from
//! a fixed seed, so every run checks the same polygons).
//!
//! Polygons: star-shaped (3..=12 vertices at sorted random angles and random radii about a
//! point), convex (the hull of 3..=12 random points), and arbitrary quads (four random points,
//! often non-convex or self-intersecting), each scaled by 1e-3..1e3 (log-uniform), rotated to a
//! random plane orientation, shifted, and in either winding. `Polygon::new` decides which are
//! valid: the others must come back as errors, never panics. Every valid polygon, meshed alone
//! at a random `max_edge` (from a twentieth of its diameter to more than its diameter, or
//! infinite), must give
//!
//! - patch areas summing to the polygon's area within [`AREA_TOLERANCE`] relative, both as the
//!   mesher reports them and recomputed from the patch corners (Newell's vector area);
//! - no patch edge longer than `max_edge`;
//! - no T-junction: no mesh vertex within [`T_TOLERANCE`] times the diameter of the interior
//!   of a patch edge, and the edges used by one patch only add up to the polygon's perimeter
//!   (the check `tests/meshing.rs` makes on real scenes);
//! - every patch planar in the polygon's plane and facing its front.

use std::cell::Cell;
use std::collections::HashMap;

use glam::{DQuat, DVec2, DVec3};
use meshing::{mesh_surfaces, Mesh, MeshOptions, Polygon, SurfaceFaces};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, TestCaseError, TestRng, TestRunner};

/// Patch areas must add up to the polygon's area within this, relative.
const AREA_TOLERANCE: f64 = 1e-12;

/// A vertex this close (relative to the diameter) to the inside of a patch edge is a T-junction.
const T_TOLERANCE: f64 = 1e-9;

/// Cases per class of polygon.
const CASES: u32 = 256;

/// A random polygon before validation: 2D vertices and where to put them.
#[derive(Clone, Debug)]
struct Placed {
    points: Vec<DVec2>,
    /// Scale factor, rotation (Euler angles, radians), offset in units of the scale.
    scale: f64,
    euler: (f64, f64, f64),
    offset: DVec3,
    reversed: bool,
    /// `max_edge` in units of the scaled diameter; None: infinite.
    max_edge: Option<f64>,
}

impl Placed {
    fn vertices(&self) -> Vec<DVec3> {
        let (a, b, c) = self.euler;
        let q = DQuat::from_euler(glam::EulerRot::ZXZ, a, b, c);
        let mut v: Vec<DVec3> = self
            .points
            .iter()
            .map(|p| q * DVec3::new(p.x, p.y, 0.0) * self.scale + self.offset * self.scale)
            .collect();
        if self.reversed {
            v.reverse();
        }
        v
    }
}

fn placement(points: impl Strategy<Value = Vec<DVec2>>) -> impl Strategy<Value = Placed> {
    let angle = -std::f64::consts::PI..std::f64::consts::PI;
    (
        points,
        -3.0..3.0f64,
        (angle.clone(), angle.clone(), angle),
        (-10.0..10.0f64, -10.0..10.0f64, -10.0..10.0f64),
        any::<bool>(),
        prop_oneof![1 => Just(None), 9 => (-3.0..0.2f64).prop_map(|e| Some(e.exp()))],
    )
        .prop_map(
            |(points, log_scale, euler, (x, y, z), reversed, max_edge)| Placed {
                points,
                scale: 10f64.powf(log_scale),
                euler,
                offset: DVec3::new(x, y, z),
                reversed,
                max_edge,
            },
        )
}

/// Star-shaped: vertices at sorted random angles about the origin, radii in [0.2, 1].
fn star() -> impl Strategy<Value = Vec<DVec2>> {
    proptest::collection::vec((0.0..std::f64::consts::TAU, 0.2..1.0f64), 3..=12).prop_map(
        |mut v| {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v.into_iter()
                .map(|(t, r)| DVec2::new(r * t.cos(), r * t.sin()))
                .collect()
        },
    )
}

/// Convex: the hull (Andrew's monotone chain, counter-clockwise) of 3..=12 random points.
fn convex() -> impl Strategy<Value = Vec<DVec2>> {
    proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 3..=12).prop_map(|v| {
        let mut p: Vec<DVec2> = v.into_iter().map(|(x, y)| DVec2::new(x, y)).collect();
        p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
        let mut hull: Vec<DVec2> = Vec::new();
        for pass in 0..2 {
            let start = hull.len();
            let points: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
                Box::new(p.iter())
            } else {
                Box::new(p.iter().rev())
            };
            for &q in points {
                while hull.len() >= start + 2
                    && (hull[hull.len() - 1] - hull[hull.len() - 2])
                        .perp_dot(q - hull[hull.len() - 2])
                        <= 0.0
                {
                    hull.pop();
                }
                hull.push(q);
            }
            hull.pop();
        }
        hull
    })
}

/// Any four points: convex and concave quads, bow ties, degenerate ones.
fn quad() -> impl Strategy<Value = Vec<DVec2>> {
    proptest::collection::vec((-1.0..1.0f64, -1.0..1.0f64), 4)
        .prop_map(|v| v.into_iter().map(|(x, y)| DVec2::new(x, y)).collect())
}

/// An undirected edge by the bits of its end points.
type EdgeKey = ([u64; 3], [u64; 3]);

fn key(p: DVec3) -> [u64; 3] {
    (p + DVec3::ZERO).to_array().map(f64::to_bits)
}

/// Newell's vector area of a closed loop.
fn vector_area(loop_: &[DVec3]) -> DVec3 {
    let o = loop_[0];
    let mut n = DVec3::ZERO;
    for k in 1..loop_.len() - 1 {
        n += (loop_[k] - o).cross(loop_[k + 1] - o);
    }
    0.5 * n
}

/// What one case measured.
struct Measured {
    area_error: f64,
}

/// Checks the mesh of one valid polygon; Err names the broken property.
fn check_mesh(p: &Polygon, mesh: &Mesh, max_edge: f64) -> Result<Measured, TestCaseError> {
    let area = p.area();
    let diameter = p.diameter();
    let reported: f64 = mesh.patches.iter().map(|q| q.area).sum();
    let loops: Vec<Vec<DVec3>> = mesh
        .patches
        .iter()
        .map(|q| {
            q.corners()
                .iter()
                .map(|&c| mesh.vertices[c as usize])
                .collect()
        })
        .collect();
    let mut recomputed = 0.0;
    for (l, q) in loops.iter().zip(&mesh.patches) {
        let n = vector_area(l);
        // Planar in the polygon's plane, facing its front.
        prop_assert!(
            n.dot(p.normal()) > 0.0,
            "patch {:?} faces away from the polygon's normal {}",
            l,
            p.normal()
        );
        for c in l {
            let d = (*c - p.vertices()[0]).dot(p.normal()).abs();
            prop_assert!(d <= 1e-9 * diameter, "corner {c} is {d} off the plane");
        }
        prop_assert!(
            q.normal.dot(p.normal()) > 1.0 - 1e-9,
            "patch normal {}",
            q.normal
        );
        recomputed += n.length();
        for k in 0..l.len() {
            let e = l[k].distance(l[(k + 1) % l.len()]);
            prop_assert!(
                e <= max_edge * (1.0 + 1e-12),
                "edge {e} longer than max_edge {max_edge}"
            );
        }
    }
    let area_error = ((reported - area).abs()).max((recomputed - area).abs()) / area;
    prop_assert!(
        area_error <= AREA_TOLERANCE,
        "patch areas {reported} (from corners {recomputed}) for a polygon of {area}: \
         relative error {area_error:e}"
    );

    // T-junctions: a mesh vertex strictly inside a patch edge.
    let tol = T_TOLERANCE * diameter;
    let mut edges: HashMap<EdgeKey, (u32, DVec3, DVec3)> = HashMap::new();
    for l in &loops {
        for k in 0..l.len() {
            let (a, b) = (l[k], l[(k + 1) % l.len()]);
            let (ka, kb) = (key(a), key(b));
            edges.entry((ka.min(kb), ka.max(kb))).or_insert((0, a, b)).0 += 1;
        }
    }
    for (_, a, b) in edges.values() {
        let d = *b - *a;
        let len = d.length();
        for v in &mesh.vertices {
            let t = (*v - *a).dot(d) / (len * len);
            let along = t * len;
            if along <= tol || along >= len - tol {
                continue;
            }
            let off = (*v - (*a + d * t)).length();
            prop_assert!(
                off > tol,
                "T-junction: vertex {v} lies {off:e} from the inside of edge {a} - {b}"
            );
        }
    }
    // The edges used once are the polygon's boundary.
    let boundary: f64 = edges
        .values()
        .filter(|(n, ..)| *n == 1)
        .map(|(_, a, b)| a.distance(*b))
        .sum();
    let perimeter = p.perimeter();
    prop_assert!(
        (boundary - perimeter).abs() <= 1e-9 * perimeter,
        "edges used once add up to {boundary}, the perimeter is {perimeter}"
    );
    for (n, a, b) in edges.values() {
        prop_assert!(*n <= 2, "edge {a} - {b} used by {n} patches");
    }
    Ok(Measured { area_error })
}

/// Runs `CASES` cases of polygons from `points`; returns (valid cases, worst area error).
fn run(class: &str, points: impl Strategy<Value = Vec<DVec2>>) -> (u32, f64) {
    let config = Config {
        cases: CASES,
        failure_persistence: None,
        ..Config::default()
    };
    let rng = TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let valid = Cell::new(0u32);
    let worst = Cell::new(0.0f64);
    let result = runner.run(&placement(points), |case| {
        // Invalid polygons come back as errors (a panic here fails the case).
        let Ok(p) = Polygon::new(case.vertices()) else {
            return Ok(());
        };
        let max_edge = case.max_edge.map_or(f64::INFINITY, |m| m * p.diameter());
        let options = MeshOptions {
            max_edge,
            ..MeshOptions::default()
        };
        let surfaces = [SurfaceFaces {
            faces: vec![p.clone()],
        }];
        let mesh = mesh_surfaces(&surfaces, &options)
            .map_err(|e| TestCaseError::fail(format!("mesh_surfaces failed: {e}")))?;
        let m = check_mesh(&p, &mesh, max_edge)?;
        valid.set(valid.get() + 1);
        worst.set(worst.get().max(m.area_error));
        Ok(())
    });
    if let Err(e) = result {
        panic!("{class}: {e}");
    }
    eprintln!(
        "{class}: {} of {CASES} cases valid, worst relative area error {:e}",
        valid.get(),
        worst.get()
    );
    (valid.get(), worst.get())
}

#[test]
fn star_shaped_polygons_mesh_to_their_area_without_t_junctions() {
    let (valid, _) = run("star-shaped", star());
    // Sorted angles make a simple polygon unless vertices nearly coincide: most are valid.
    assert!(valid >= CASES * 3 / 4, "only {valid} valid");
}

#[test]
fn convex_polygons_mesh_to_their_area_without_t_junctions() {
    let (valid, _) = run("convex", convex());
    assert!(valid >= CASES * 3 / 4, "only {valid} valid");
}

#[test]
fn random_quads_mesh_to_their_area_without_t_junctions() {
    // Four random points in a square make a simple quad a little over half the time.
    let (valid, _) = run("quad", quad());
    assert!(valid >= CASES / 3, "only {valid} valid");
}

#[test]
fn the_checks_reject_a_t_junction_and_pass_its_conforming_fix() {
    // The unit square: triangle (a, c, d) beside (a, b, m) and (b, c, m), m the middle of a-c,
    // which lies inside the first triangle's edge; then the four triangles about m.
    let square = Polygon::new(vec![
        DVec3::ZERO,
        DVec3::X,
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::Y,
    ])
    .unwrap();
    let vertices = vec![
        DVec3::ZERO,
        DVec3::X,
        DVec3::new(1.0, 1.0, 0.0),
        DVec3::Y,
        DVec3::new(0.5, 0.5, 0.0),
    ];
    let mesh = |tris: &[[u32; 3]]| {
        let patches: Vec<meshing::Patch> = tris
            .iter()
            .map(|t| {
                let p = t.map(|c| vertices[c as usize]);
                let n = (p[1] - p[0]).cross(p[2] - p[0]);
                meshing::Patch {
                    corners: [t[0], t[1], t[2], 0],
                    corner_count: 3,
                    surface: meshing::SurfaceId(0),
                    area: 0.5 * n.length(),
                    centroid: (p[0] + p[1] + p[2]) / 3.0,
                    normal: n.normalize(),
                }
            })
            .collect();
        let n = patches.len() as u32;
        let one_surface = std::iter::once(0..n).collect();
        Mesh::new(vertices.clone(), patches, one_surface)
    };
    let t_junction = mesh(&[[0, 2, 3], [0, 1, 4], [1, 2, 4]]);
    let e = check_mesh(&square, &t_junction, f64::INFINITY)
        .err()
        .expect("a T-junction is found");
    assert!(e.to_string().contains("T-junction"), "{e}");
    let conforming = mesh(&[[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]);
    let m = check_mesh(&square, &conforming, 1.0).expect("the fan about m conforms");
    assert!(m.area_error < 1e-15, "{}", m.area_error);
    // An edge over max_edge is found too.
    assert!(check_mesh(&square, &conforming, 0.9).is_err());
}
