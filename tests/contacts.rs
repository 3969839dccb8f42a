//! Issue 11, measured: the Cornell box floor next to the blocks, where a floor mesh that ignores
//! the block footprints leaks light (patches straddle the contact lines and are averaged into
//! vertices with patches under the blocks).
//!
//! The truth is `data/reference/cornell_floor_contacts.json` (regenerate with
//! `cargo run --release --example cornell_reference -- contacts`): the path-traced irradiance
//! (`radiosity::reference::point_irradiance_reference`, relative standard error at most 0.3% in
//! green) at floor points 2, 5, 10, 20 and 30 mm in front of every vertical block face, at 25,
//! 50 and 75% of its bottom edge ("contact points"), and at "open" points of a 50 mm lattice
//! that see the whole light, at least 60 mm from both blocks.
//!
//! The value compared is what a PLY viewer shows: the exported per-vertex irradiance H
//! (`Solved::vertex_irradiance`, the PLY's `irradiance_r/g/b`) interpolated barycentrically
//! over the floor patch triangle (`Patch::triangles`) that holds the point (Gouraud). The error
//! is relative, per channel; a check holds when the RMS over the points of *every* channel is
//! within its bound. Each test prints a table per distance and per face, with the containing
//! patch's own H beside it (the piecewise-constant reading, before vertex averaging) and the
//! green error against the open floor's mean irradiance (which tells a large relative error in
//! a shadow, where H is a few percent of the lit floor's, from a large error).
//!
//! The footprint check reads the mesh the pipeline exports (`Solved::mesh`) in f64: the PLY's
//! f32 coordinates (about 3e-5 mm at 500 mm) could not show an overlap of 1e-9 of a patch.
//!
//! Without imprinting (`--no-imprint`) these fail: 25% RMS next to the blocks, 181 floor patches
//! overlapping the footprints. `cargo test --release --test tests contacts -- --nocapture`
//! prints the tables; `radiosity bench` prints the error against the patch count for each
//! grading.

use std::sync::OnceLock;

use glam::{DVec2, DVec3};
use radiosity::color::Rgb;
use radiosity::form_factor::{FormFactorKind, FormFactorParams};
use radiosity::meshing::Mesh;
use radiosity::pipeline::{SolveOptions, Solved};
use radiosity::scene::{self, Scene};

use crate::common;

/// The issue's bounds: RMS relative error next to the blocks, and on the open floor with the
/// hemicube.
const CONTACT_RMS: f64 = 0.03;
const OPEN_RMS: f64 = 0.02;
/// The reference's own relative standard error (green), as the example chose its walks.
const REFERENCE_STD_ERROR: f64 = 3e-3;
/// Overlap of a floor patch with a footprint, and the floor's area, relative.
const AREA_TOLERANCE: f64 = 1e-9;
/// The blocks standing on the floor.
const BLOCKS: [&str; 2] = ["short_block", "tall_block"];

/// One reference point.
struct RefPoint {
    /// `block face k`, or `open`.
    label: String,
    /// Distance from the face, mm (contact points).
    distance: Option<f64>,
    position: DVec3,
    irradiance: Rgb,
    std_error: Rgb,
}

/// The stored reference: contact points, open points, and the open points' mean green
/// irradiance (W/m²).
fn reference() -> (Vec<RefPoint>, Vec<RefPoint>, f64) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/reference/cornell_floor_contacts.json"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let json: serde_json::Value = serde_json::from_str(&text).expect("reference JSON");
    let v3 = |v: &serde_json::Value, what: &str| -> [f64; 3] {
        std::array::from_fn(|c| {
            v[what][c]
                .as_f64()
                .unwrap_or_else(|| panic!("{what} in {v}"))
        })
    };
    let read = |key: &str| -> Vec<RefPoint> {
        json[key]
            .as_array()
            .unwrap_or_else(|| panic!("no '{key}' in {path}"))
            .iter()
            .map(|p| RefPoint {
                label: match p["block"].as_str() {
                    Some(b) => format!("{b} face {}", p["face"]),
                    None => "open".to_string(),
                },
                distance: p["distance"].as_f64(),
                position: DVec3::from_array(v3(p, "position")),
                irradiance: Rgb::from(v3(p, "irradiance")),
                std_error: Rgb::from(v3(p, "std_error")),
            })
            .collect()
    };
    let (contacts, open) = (read("contacts"), read("open"));
    assert!(
        contacts.len() >= 100 && open.len() >= 10,
        "{} contact and {} open points in {path}",
        contacts.len(),
        open.len()
    );
    for p in contacts.iter().chain(&open) {
        let r = p.std_error[1] / p.irradiance[1];
        assert!(
            p.position.y == 0.0 && r <= REFERENCE_STD_ERROR,
            "{} at {}: a floor point with relative standard error {r:.2e}",
            p.label,
            p.position
        );
    }
    let scale = open.iter().map(|p| p.irradiance[1]).sum::<f64>() / open.len() as f64;
    (contacts, open, scale)
}

/// The default Cornell box solved as the pipeline does (Monte Carlo factors), once for the
/// module.
fn default_solution() -> &'static (Scene, Solved) {
    static SOLVED: OnceLock<(Scene, Solved)> = OnceLock::new();
    SOLVED.get_or_init(|| {
        let scene = scene::cornell_box();
        let solved = common::solve(&scene, &SolveOptions::default());
        (scene, solved)
    })
}

fn floor_surface(scene: &Scene) -> usize {
    scene
        .surfaces
        .iter()
        .position(|s| s.name == "floor")
        .expect("the Cornell box has a floor")
}

fn xz(v: DVec3) -> DVec2 {
    DVec2::new(v.x, v.z)
}

/// Twice the signed area of the triangle `abc` in the plane.
fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    (b - a).perp_dot(c - a)
}

/// The floor patch triangle holding the floor point `p`: the patch index, the triangle's
/// vertices and `p`'s barycentric coordinates in it.
fn locate(mesh: &Mesh, floor: usize, p: DVec2) -> Option<(usize, [u32; 3], [f64; 3])> {
    for i in mesh.surface_patches[floor].clone() {
        let patch = &mesh.patches[i as usize];
        for t in patch.triangles() {
            let [a, b, c] = t.map(|v| xz(mesh.vertices[v as usize]));
            let area = orient(a, b, c);
            if area == 0.0 {
                continue;
            }
            let bary = [
                orient(p, b, c) / area,
                orient(a, p, c) / area,
                orient(a, b, p) / area,
            ];
            if bary.iter().all(|&l| l >= -1e-12) {
                return Some((i as usize, t, bary));
            }
        }
    }
    None
}

/// Relative errors of one point: the interpolated vertex value and the containing patch's own.
struct Compared<'a> {
    point: &'a RefPoint,
    vertex: [f64; 3],
    patch: [f64; 3],
    /// The interpolated green value's error, W/m².
    absolute_green: f64,
}

/// Compares the solution's floor with every reference point.
fn compare<'a>(scene: &Scene, solved: &Solved, points: &'a [RefPoint]) -> Vec<Compared<'a>> {
    let floor = floor_surface(scene);
    points
        .iter()
        .map(|point| {
            let (patch, tri, bary) = locate(&solved.mesh, floor, xz(point.position))
                .unwrap_or_else(|| {
                    panic!(
                        "{} at {}: no floor patch holds the point",
                        point.label, point.position
                    )
                });
            let h = &solved.vertex_irradiance;
            let rel = |got: Rgb| -> [f64; 3] {
                std::array::from_fn(|c| (got[c] - point.irradiance[c]) / point.irradiance[c])
            };
            let interpolated =
                Rgb::from_fn(|c| (0..3).map(|k| bary[k] * h[tri[k] as usize][c]).sum::<f64>());
            Compared {
                point,
                vertex: rel(interpolated),
                patch: rel(solved.irradiance[patch]),
                absolute_green: interpolated[1] - point.irradiance[1],
            }
        })
        .collect()
}

/// Per channel RMS of the relative errors.
fn rms(errors: &[[f64; 3]]) -> [f64; 3] {
    let n = errors.len().max(1) as f64;
    std::array::from_fn(|c| (errors.iter().map(|e| e[c] * e[c]).sum::<f64>() / n).sqrt())
}

/// Prints one line of the table: count, RMS per channel, largest |error| of any channel, mean
/// (green), the patch value's RMS (green), and the RMS of the green error in W/m² over `scale`.
fn row(label: &str, rows: &[&Compared], scale: f64) {
    let vertex: Vec<[f64; 3]> = rows.iter().map(|r| r.vertex).collect();
    let patch: Vec<[f64; 3]> = rows.iter().map(|r| r.patch).collect();
    let [r, g, b] = rms(&vertex);
    let max = vertex.iter().flatten().map(|e| e.abs()).fold(0.0, f64::max);
    let mean = vertex.iter().map(|e| e[1]).sum::<f64>() / vertex.len().max(1) as f64;
    let absolute = (rows.iter().map(|r| r.absolute_green.powi(2)).sum::<f64>()
        / rows.len().max(1) as f64)
        .sqrt();
    eprintln!(
        "{label:>18} {:>4} {:>7.2}% {:>7.2}% {:>7.2}% {:>8.2}% {:>+8.2}% {:>10.2}% {:>10.2}%",
        rows.len(),
        100.0 * r,
        100.0 * g,
        100.0 * b,
        100.0 * max,
        100.0 * mean,
        100.0 * rms(&patch)[1],
        100.0 * absolute / scale
    );
}

/// Prints the table of `compared` (per distance for contact points, then per block and face,
/// then all) and returns the per-channel RMS over all of them. `scale` (W/m², green) is the
/// open floor's mean reference irradiance: the last column is the error against it, which
/// tells a large relative error in a shadow (small irradiance) from a large error.
fn table(title: &str, compared: &[Compared], scale: f64) -> [f64; 3] {
    eprintln!(
        "{title}: relative error of the vertex-interpolated irradiance against the reference"
    );
    eprintln!(
        "{:>18} {:>4} {:>8} {:>8} {:>8} {:>9} {:>9} {:>11} {:>11}",
        "points", "n", "RMS r", "RMS g", "RMS b", "max |e|", "mean g", "patch RMS g", "RMS g/open"
    );
    let mut distances: Vec<f64> = compared.iter().filter_map(|c| c.point.distance).collect();
    distances.sort_by(f64::total_cmp);
    distances.dedup();
    for d in &distances {
        let rows: Vec<&Compared> = compared
            .iter()
            .filter(|c| c.point.distance == Some(*d))
            .collect();
        row(&format!("{d} mm"), &rows, scale);
    }
    if !distances.is_empty() {
        let mut labels: Vec<&str> = compared.iter().map(|c| c.point.label.as_str()).collect();
        labels.dedup();
        for block in BLOCKS {
            for label in labels.iter().filter(|l| l.starts_with(block)) {
                let rows: Vec<&Compared> = compared
                    .iter()
                    .filter(|c| c.point.label == *label)
                    .collect();
                row(&label.replace("_block", ""), &rows, scale);
            }
            let rows: Vec<&Compared> = compared
                .iter()
                .filter(|c| c.point.label.starts_with(block))
                .collect();
            row(block, &rows, scale);
        }
    }
    let all: Vec<&Compared> = compared.iter().collect();
    row("all", &all, scale);
    let worst = compared
        .iter()
        .max_by(|a, b| a.vertex[1].abs().total_cmp(&b.vertex[1].abs()));
    if let Some(w) = worst {
        eprintln!(
            "worst (green): {} at {:?} mm, {}: {:+.2}% (its patch {:+.2}%)",
            w.point.label,
            w.point.distance,
            w.point.position,
            100.0 * w.vertex[1],
            100.0 * w.patch[1]
        );
    }
    rms(&compared.iter().map(|c| c.vertex).collect::<Vec<_>>())
}

fn assert_rms(what: &str, rms: [f64; 3], bound: f64) {
    assert!(
        rms.iter().all(|&e| e <= bound),
        "{what}: RMS relative error per channel {:.2}% / {:.2}% / {:.2}% (r/g/b), bound {:.0}%",
        100.0 * rms[0],
        100.0 * rms[1],
        100.0 * rms[2],
        100.0 * bound
    );
}

/// Default settings (Monte Carlo factors, 20 mm patches): within 3% RMS next to the blocks.
#[test]
fn floor_next_to_the_blocks_matches_the_reference() {
    let (contacts, open, scale) = reference();
    let (scene, solved) = default_solution();
    let rms = table(
        "Cornell box, default settings, contact points",
        &compare(scene, solved, &contacts),
        scale,
    );
    table(
        "Cornell box, default settings, open points (not asserted)",
        &compare(scene, solved, &open),
        scale,
    );
    assert_rms(
        "default settings, 2-30 mm from the blocks",
        rms,
        CONTACT_RMS,
    );
}

/// `--formfactor hemicube`: within 3% RMS next to the blocks, within 2% on the open floor.
#[test]
fn hemicube_floor_next_to_the_blocks_and_in_the_open_matches_the_reference() {
    let (contacts, open, scale) = reference();
    let scene = scene::cornell_box();
    let solved = common::solve(
        &scene,
        &SolveOptions {
            form_factor: FormFactorParams {
                kind: FormFactorKind::Hemicube,
                ..FormFactorParams::default()
            },
            ..SolveOptions::default()
        },
    );
    let near = table(
        "Cornell box, hemicube, contact points",
        &compare(&scene, &solved, &contacts),
        scale,
    );
    let far = table(
        "Cornell box, hemicube, open points",
        &compare(&scene, &solved, &open),
        scale,
    );
    assert_rms("hemicube, 2-30 mm from the blocks", near, CONTACT_RMS);
    assert_rms("hemicube, open floor", far, OPEN_RMS);
}

/// The stored reference agrees with the older, independent one of `examples/calc_points.rs`
/// (`data/reference/cornell_floor_points.json`: 2^21 walks per point on the 20 mm mesh, another
/// seed) at the points both hold (the middle of each block face at 2 and 10 mm): the
/// difference within its combined standard error.
#[test]
fn reference_agrees_with_the_calc_points_reference() {
    let (contacts, open, _) = reference();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/data/reference/cornell_floor_points.json"
    );
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    let json: serde_json::Value = serde_json::from_str(&text).expect("reference JSON");
    let key = |x: f64, z: f64| [(x * 1e6).round() as i64, (z * 1e6).round() as i64];
    let mut other = std::collections::HashMap::new();
    for p in json["points"].as_array().expect("points") {
        let f = |i: usize, j: usize| p[i][j].as_f64().expect("a number");
        let (h, se) = (Rgb::from_fn(|c| f(1, c)), Rgb::from_fn(|c| f(2, c)));
        other.insert(key(f(0, 0), f(0, 1)), (h, se));
    }
    let (mut n, mut sum_sq, mut worst) = (0usize, 0.0, 0.0f64);
    for p in contacts.iter().chain(&open) {
        let Some((h, se)) = other.get(&key(p.position.x, p.position.z)) else {
            continue;
        };
        for c in 0..3 {
            let z = (p.irradiance[c] - h[c]) / p.std_error[c].hypot(se[c]);
            assert!(
                z.abs() <= 4.0,
                "{} at {}, channel {c}: {} here, {} in {path} (z = {z:.2})",
                p.label,
                p.position,
                p.irradiance[c],
                h[c]
            );
            sum_sq += z * z;
            worst = worst.max(z.abs());
            n += 1;
        }
    }
    let rms_z = (sum_sq / n.max(1) as f64).sqrt();
    eprintln!("{n} values shared with {path}: RMS z {rms_z:.2}, worst {worst:.2}");
    assert!(n >= 48, "only {n} values shared with {path}");
    assert!(rms_z <= 1.5, "RMS z {rms_z:.2} over {n} values");
}

/// Signed area of a polygon in the plane (counter-clockwise positive).
fn signed_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    0.5 * (0..n)
        .map(|k| poly[k].perp_dot(poly[(k + 1) % n]))
        .sum::<f64>()
}

/// The polygon counter-clockwise in the `(x, z)` plane.
fn ccw(mut poly: Vec<DVec2>) -> Vec<DVec2> {
    if signed_area(&poly) < 0.0 {
        poly.reverse();
    }
    poly
}

/// `subject` clipped to the convex counter-clockwise polygon `clip` (Sutherland & Hodgman
/// 1974).
fn clip_convex(subject: &[DVec2], clip: &[DVec2]) -> Vec<DVec2> {
    let mut out = subject.to_vec();
    for k in 0..clip.len() {
        let (a, b) = (clip[k], clip[(k + 1) % clip.len()]);
        let input = std::mem::take(&mut out);
        let side = |p: DVec2| orient(a, b, p);
        for i in 0..input.len() {
            let (p, q) = (input[i], input[(i + 1) % input.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                out.push(p + (q - p) * (sp / (sp - sq)));
            }
        }
        if out.is_empty() {
            break;
        }
    }
    out
}

/// A block's footprint on the floor, counter-clockwise in `(x, z)`: the end points of its
/// vertical faces' bottom edges (the vertices at `y = 0`) in angular order about their mean
/// (the blocks are convex prisms).
fn footprint(scene: &Scene, block: &str) -> Vec<DVec2> {
    let s = scene
        .surfaces
        .iter()
        .find(|s| s.name == block)
        .unwrap_or_else(|| panic!("no surface {block}"));
    let mut pts: Vec<DVec2> = Vec::new();
    for face in &s.faces {
        if face.normal().y.abs() > 1e-9 {
            continue;
        }
        let bottom: Vec<DVec2> = face
            .vertices()
            .iter()
            .filter(|v| v.y == 0.0)
            .map(|&v| xz(v))
            .collect();
        assert_eq!(
            bottom.len(),
            2,
            "{block}: a vertical face with bottom edge {bottom:?}"
        );
        for p in bottom {
            if !pts.contains(&p) {
                pts.push(p);
            }
        }
    }
    let c = pts.iter().sum::<DVec2>() / pts.len() as f64;
    pts.sort_by(|p, q| {
        let (a, b) = (*p - c, *q - c);
        a.y.atan2(a.x).total_cmp(&b.y.atan2(b.x))
    });
    assert_eq!(pts.len(), 4, "{block}: footprint {pts:?}");
    ccw(pts)
}

/// The floor's outline, counter-clockwise in `(x, z)`.
fn floor_outline(scene: &Scene) -> Vec<DVec2> {
    let faces = &scene.surfaces[floor_surface(scene)].faces;
    assert_eq!(faces.len(), 1, "the Cornell box floor is one polygon");
    ccw(faces[0].vertices().iter().map(|&v| xz(v)).collect())
}

/// How the floor patches of a mesh of the Cornell box sit against the block footprints.
struct FootprintCheck {
    patches: usize,
    /// Patches overlapping a footprint by more than [`AREA_TOLERANCE`] of their area, the
    /// overlap area in all, and the worst patch with the fraction of its area covered.
    overlapping: usize,
    overlap_area: f64,
    worst: (usize, f64),
    /// Floor patch area from the patch polygons and from `Patch::area`, and the floor minus
    /// the footprints, mm².
    total: f64,
    stored: f64,
    expected: f64,
}

impl FootprintCheck {
    /// Checks the patches of surface `floor` of `mesh` against the footprints of the built-in
    /// Cornell box (its floor outline and its blocks' bottom edges).
    fn new(mesh: &Mesh, floor: usize) -> FootprintCheck {
        let scene = scene::cornell_box();
        let footprints: Vec<Vec<DVec2>> = BLOCKS.iter().map(|&b| footprint(&scene, b)).collect();
        let expected = signed_area(&floor_outline(&scene))
            - footprints.iter().map(|f| signed_area(f)).sum::<f64>();
        let mut check = FootprintCheck {
            patches: mesh.surface_patches[floor].len(),
            overlapping: 0,
            overlap_area: 0.0,
            worst: (0, 0.0),
            total: 0.0,
            stored: 0.0,
            expected,
        };
        for i in mesh.surface_patches[floor].clone() {
            let i = i as usize;
            let poly = ccw(mesh.patch_polygon(i).iter().map(|&v| xz(v)).collect());
            let area = signed_area(&poly);
            check.total += area;
            check.stored += mesh.patches[i].area;
            let overlap: f64 = footprints
                .iter()
                .map(|f| signed_area(&clip_convex(&poly, f)).max(0.0))
                .sum();
            if overlap > AREA_TOLERANCE * area {
                check.overlapping += 1;
                check.overlap_area += overlap;
                if overlap / area > check.worst.1 {
                    check.worst = (i, overlap / area);
                }
            }
        }
        check
    }

    fn area_error(&self) -> f64 {
        (self.total - self.expected) / self.expected
    }

    fn print(&self, what: &str) {
        eprintln!(
            "{what}: {} floor patches, {} overlap a footprint ({:.1} mm² in all; the worst, patch {}, by {:.1}% of its area)",
            self.patches,
            self.overlapping,
            self.overlap_area,
            self.worst.0,
            100.0 * self.worst.1
        );
        eprintln!(
            "{what}: floor patch area {:.6} mm² (stored {:.6}), floor minus footprints {:.6} mm²: relative difference {:.3e}",
            self.total,
            self.stored,
            self.expected,
            self.area_error()
        );
    }

    fn assert_clear(&self, what: &str) {
        assert_eq!(
            self.overlapping, 0,
            "{what}: {} floor patches overlap a block footprint by more than {AREA_TOLERANCE:e} of their area (worst: patch {}, {:.3e})",
            self.overlapping, self.worst.0, self.worst.1
        );
        assert!(
            self.area_error().abs() <= AREA_TOLERANCE,
            "{what}: floor patch area {} mm², floor minus footprints {} mm²: relative difference {:.3e}",
            self.total,
            self.expected,
            self.area_error()
        );
        assert!(
            ((self.stored - self.total) / self.expected).abs() <= AREA_TOLERANCE,
            "{what}: stored patch areas {} mm² against {} mm² from the patch polygons",
            self.stored,
            self.total
        );
    }
}

/// No floor patch of the default solution overlaps a block footprint, and the floor's patches
/// cover the floor minus the footprints exactly.
#[test]
fn floor_patches_leave_out_the_block_footprints() {
    let (scene, solved) = default_solution();
    let check = FootprintCheck::new(&solved.mesh, floor_surface(scene));
    check.print("default mesh");
    check.assert_clear("default mesh");
}

/// The footprint check can fail: without imprinting, floor patches straddle the footprints.
#[test]
fn without_imprinting_floor_patches_straddle_the_footprints() {
    let scene = scene::cornell_box();
    let (mesh, _) = radiosity::pipeline::mesh_scene(
        &scene,
        &SolveOptions {
            imprint: None,
            ..SolveOptions::default()
        },
    )
    .expect("the Cornell box meshes");
    let check = FootprintCheck::new(&mesh, floor_surface(&scene));
    check.print("--no-imprint mesh");
    assert!(check.overlapping > 100, "{} overlapping", check.overlapping);
    assert!(check.area_error() > 0.2, "{}", check.area_error());
}
