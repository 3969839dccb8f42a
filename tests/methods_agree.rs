//! The three form-factor methods through the whole pipeline: surface view factors of a closed
//! cube against Howell's closed forms, and the Cornell box floor solved with each method.

use glam::DVec3;
use radiosity::form_factor::{FormFactorKind, FormFactorParams};
use radiosity::pipeline::SolveOptions;
use radiosity::scene;
use radiosity::trace::TraceMesh;
use radiosity::viewfactors::view_factors_quiet;

use crate::common;

/// Opposite faces of a cube (Howell C-11, unit squares at unit distance).
const OPPOSITE: f64 = 0.199_824_895_352_581_8;

#[test]
fn cube_view_factors_match_closed_forms_for_every_method() {
    let dir = common::tempdir();
    let path = common::write(
        dir.path(),
        "cube.json",
        &common::closed_cube_json([0.5; 3], [1.0; 3], 0.25),
    );
    let scene = common::load(&path);
    let adjacent = (1.0 - OPPOSITE) / 4.0;
    for (kind, max_edge, tol) in [
        // Exact kernel: every pair unoccluded, closure and reciprocity to quadrature accuracy.
        (FormFactorKind::Analytic, f64::INFINITY, 1e-9),
        (FormFactorKind::Analytic, 0.25, 1e-9),
        // Hemicube at the default resolution: a few tenths of a percent.
        (FormFactorKind::Hemicube, 0.25, 1e-2),
        // Monte Carlo, 4096 rays per patch over 16 patches per face: about 1e-3 standard error.
        (FormFactorKind::MonteCarlo, 0.25, 5e-3),
    ] {
        let params = FormFactorParams {
            kind,
            rays_per_patch: 4096,
            exact_emitters: false,
            ..Default::default()
        };
        let options = SolveOptions {
            max_edge: Some(max_edge),
            form_factor: params,
            ..SolveOptions::default()
        };
        let vf = view_factors_quiet(&scene, &options, &params).expect("view factors of the cube");
        for (a, row) in vf.matrix.iter().enumerate() {
            // Faces are listed floor, ceiling, x0, x1, y0, y1: pairs (0,1), (2,3), (4,5) face each other.
            for (b, &f) in row.iter().enumerate() {
                let exact = if a == b {
                    0.0
                } else if a / 2 == b / 2 {
                    OPPOSITE
                } else {
                    adjacent
                };
                assert!(
                    (f - exact).abs() <= tol,
                    "{kind} at {max_edge}: F[{a}][{b}] = {f}, exact {exact}"
                );
            }
            assert!(
                (vf.closure[a] - 1.0).abs() <= tol,
                "{kind}: closure {}",
                vf.closure[a]
            );
        }
        let recip_tol = if kind == FormFactorKind::Analytic {
            1e-12
        } else {
            3.0 * tol / OPPOSITE
        };
        assert!(
            vf.reciprocity_max_error <= recip_tol,
            "{kind}: reciprocity error {}",
            vf.reciprocity_max_error
        );
    }
}

#[test]
fn viewfactors_command_writes_json_and_csv() {
    let dir = common::tempdir();
    let path = common::write(
        dir.path(),
        "cube.json",
        &common::closed_cube_json([0.5; 3], [1.0; 3], 0.5),
    );
    let json = dir.path().join("vf.json");
    let csv = dir.path().join("vf.csv");
    let o = common::run_cli(&[
        "viewfactors",
        path.to_str().unwrap(),
        "--method",
        "analytic",
        "--json",
        json.to_str().unwrap(),
        "--csv",
        csv.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(
        o.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&json).unwrap()).unwrap();
    for key in [
        "surfaces",
        "areas",
        "matrix",
        "method",
        "closure",
        "reciprocity_max_error",
    ] {
        assert!(v.get(key).is_some(), "view-factor JSON lacks {key}");
    }
    assert_eq!(v["method"], "analytic");
    let f01 = v["matrix"][0][1].as_f64().unwrap();
    assert!((f01 - OPPOSITE).abs() < 1e-9, "floor to ceiling {f01}");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(text.lines().count(), 7, "header and six rows: {text}");
}

/// Floor radiosity of the Cornell box at ~60 mm patches by each method, compared away from the
/// blocks' shadow boundaries: on floor patches that are fully lit, i.e. whose corners (inset by
/// 5%) and centroid all see every corner and the centroid of every light patch.
#[test]
fn cornell_floor_agrees_across_methods() {
    let scene = scene::cornell_box();
    let floor = scene
        .surfaces
        .iter()
        .position(|s| s.name == "floor")
        .unwrap();
    let light = scene
        .surfaces
        .iter()
        .position(|s| s.name == "light")
        .unwrap();
    let solve = |kind: FormFactorKind| {
        let params = FormFactorParams {
            kind,
            rays_per_patch: 8192,
            ..Default::default()
        };
        common::solve(
            &scene,
            &SolveOptions {
                max_edge: Some(60.0),
                form_factor: params,
                ..SolveOptions::default()
            },
        )
    };
    let analytic = solve(FormFactorKind::Analytic);
    let mesh = &analytic.mesh;
    let trace = TraceMesh::new(mesh);
    let points = |i: usize| -> Vec<DVec3> {
        let p = &mesh.patches[i];
        let mut pts: Vec<DVec3> = p
            .corners()
            .iter()
            .map(|&c| mesh.vertices[c as usize] * 0.95 + p.centroid * 0.05)
            .collect();
        pts.push(p.centroid);
        pts
    };
    let lights: Vec<usize> = (0..mesh.patches.len())
        .filter(|&i| mesh.patches[i].surface.0 as usize == light)
        .collect();
    let fully_lit = |i: usize| {
        points(i).iter().all(|&p| {
            lights.iter().all(|&l| {
                points(l)
                    .iter()
                    .all(|&q| trace.visible(p, i as u32, q, l as u32))
            })
        })
    };
    let compared: Vec<usize> = (0..mesh.patches.len())
        .filter(|&i| mesh.patches[i].surface.0 as usize == floor && fully_lit(i))
        .collect();
    assert!(
        compared.len() >= 15,
        "only {} fully lit floor patches",
        compared.len()
    );
    for kind in [FormFactorKind::MonteCarlo, FormFactorKind::Hemicube] {
        let other = solve(kind);
        let mut worst = 0.0f64;
        for &i in &compared {
            assert_eq!(
                other.mesh.patches[i].centroid, mesh.patches[i].centroid,
                "meshes differ"
            );
            for c in 0..3 {
                let rel =
                    (other.radiosity[i][c] - analytic.radiosity[i][c]) / analytic.radiosity[i][c];
                worst = worst.max(rel.abs());
            }
        }
        eprintln!(
            "Cornell floor, {kind} vs analytic over {} fully lit patches: worst relative difference {worst:.4}",
            compared.len()
        );
        assert!(
            worst < 0.02,
            "{kind} vs analytic: worst relative difference {worst:.4} on the floor"
        );
    }
}
