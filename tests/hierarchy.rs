//! Hierarchical radiosity (`--formfactor hierarchical`, issue 12) against independent truth:
//! the closed uniform enclosure, the exact kernel of an area light at every exported vertex,
//! determinism across thread counts, and the bad input the method refuses.

use std::path::Path;

use glam::DVec3;
use radiosity::form_factor::analytic::point_to_polygon;
use radiosity::hierarchy::HierarchyOptions;
use radiosity::pipeline::{self, NoProgress, SolveOptions};
use radiosity::solvers::{SolverKind, SolverOptions};

use crate::common;

fn hierarchical(max_edge: f64, tolerance: f64) -> SolveOptions {
    SolveOptions {
        max_edge: Some(max_edge),
        solver: SolverKind::Jacobi,
        solver_options: SolverOptions {
            tolerance: 1e-12,
            ..SolverOptions::default()
        },
        hierarchy: Some(HierarchyOptions {
            link_tolerance: tolerance,
            min_area: None,
        }),
        ..SolveOptions::default()
    }
}

/// `data/scenes/lit_floor.json`: a 0.25-wide square light 0.4 above a black unit floor,
/// nothing else: the irradiance at any floor point is `E k(x, light)`, the exact
/// point-to-polygon kernel.
fn scene_path(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/scenes")
        .join(name)
}

fn light() -> [DVec3; 4] {
    [
        DVec3::new(0.375, 0.375, 0.4),
        DVec3::new(0.375, 0.625, 0.4),
        DVec3::new(0.625, 0.625, 0.4),
        DVec3::new(0.625, 0.375, 0.4),
    ]
}

#[test]
fn the_furnace_is_exact_through_the_hierarchy() {
    // Every wall emits 1 with rho = (0.9, 0.5, 0): B = E / (1 - rho) = (10, 2, 1) everywhere.
    let dir = common::tempdir();
    let path = common::write(
        dir.path(),
        "cube.json",
        &common::closed_cube_json([0.9, 0.5, 0.0], [1.0, 1.0, 1.0], 0.25),
    );
    let scene = common::load(&path);
    let solved = common::solve(&scene, &hierarchical(0.25, 0.01));
    let h = solved.hierarchy.as_ref().expect("a hierarchy summary");
    assert_eq!(
        h.closed_leaves, h.leaves,
        "every row of a closed cube is closed"
    );
    let expected = [10.0, 2.0, 1.0];
    for b in solved.radiosity.iter().chain(&solved.vertex_radiosity) {
        for c in 0..3 {
            assert!(
                (b[c] / expected[c] - 1.0).abs() < 1e-9,
                "B {b:?} against {expected:?}"
            );
        }
    }
}

#[test]
fn an_area_light_is_within_one_percent_at_every_vertex_from_coarse_to_fine() {
    let scene = common::load(&scene_path("lit_floor.json"));
    let light = light();
    // 16, 25, 64 and 100 emitter patches in the input mesh.
    for edge in [0.0625, 0.05, 0.035, 0.025] {
        let solved = common::solve(&scene, &hierarchical(edge, 0.01));
        let floor = solved.mesh.surface_patches[0].clone();
        let (mut worst_vertex, mut worst_leaf) = (0.0f64, 0.0f64);
        for i in floor {
            let p = &solved.mesh.patches[i as usize];
            for &c in p.corners() {
                let x = solved.mesh.vertices[c as usize];
                let exact = point_to_polygon(x, DVec3::Z, &light);
                worst_vertex =
                    worst_vertex.max((solved.vertex_irradiance[c as usize][0] / exact - 1.0).abs());
            }
            let exact = point_to_polygon(p.centroid, DVec3::Z, &light);
            worst_leaf = worst_leaf.max((solved.irradiance[i as usize][0] / exact - 1.0).abs());
        }
        assert!(
            worst_vertex < 0.01,
            "max edge {edge}: vertex error {worst_vertex}"
        );
        // A leaf holds its average, which its centroid's exact value matches to second order.
        assert!(
            worst_leaf < 0.015,
            "max edge {edge}: leaf error {worst_leaf}"
        );
        let h = solved.hierarchy.as_ref().expect("a hierarchy summary");
        assert!(h.leaves >= h.roots && h.links > 0);
        assert!(
            h.estimated_error <= 0.015,
            "stated error {}",
            h.estimated_error
        );
    }
}

#[test]
fn the_hierarchy_is_the_same_bits_on_one_thread_and_two() {
    let scene = common::load(&scene_path("lit_floor.json"));
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool")
            .install(|| common::solve(&scene, &hierarchical(0.0625, 0.01)))
    };
    let (one, two) = (run(1), run(2));
    assert_eq!(one.radiosity, two.radiosity);
    assert_eq!(one.vertex_irradiance, two.vertex_irradiance);
    assert_eq!(one.hierarchy, two.hierarchy);
}

#[test]
fn bad_hierarchy_options_and_glazing_are_refused_before_any_work() {
    let dir = common::tempdir();
    for (flag, value, says) in [
        (
            "--link-tolerance",
            "0",
            "--link-tolerance must lie in (0, 1)",
        ),
        (
            "--link-tolerance",
            "1",
            "--link-tolerance must lie in (0, 1)",
        ),
        ("--min-area", "0", "--min-area must be a positive area"),
        ("--min-area", "-2", "--min-area must be a positive area"),
    ] {
        let out = common::run_solve(dir.path(), &["--formfactor", "hierarchical", flag, value]);
        assert!(!out.status.success(), "{flag} {value} accepted");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(says), "{flag} {value}: {err}");
    }
    let window = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenes/window_room.json");
    let out = common::run_solve(
        dir.path(),
        &[window.to_str().unwrap(), "--formfactor", "hierarchical"],
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is glazing"), "{err}");
    let scene = common::load(&window);
    assert!(matches!(
        pipeline::solve_scene(&scene, &hierarchical(1.0, 0.01), &NoProgress),
        Err(pipeline::PipelineError::Hierarchy(_))
    ));
    let out = common::run_cli(&[
        "viewfactors",
        window.to_str().unwrap(),
        "--formfactor",
        "hierarchical",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("viewfactors needs rows"));
    // Nothing was written for the refused runs.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}

/// `radiosity solve` of the lit floor, hierarchical at input edge 0.0625 with `extra`
/// arguments; asserts success and returns the run's output and its report.
fn solve_lit_floor(extra: &[&str]) -> (std::process::Output, serde_json::Value) {
    let dir = common::tempdir();
    let scene = scene_path("lit_floor.json");
    let out_dir = dir.path().join("out");
    let mut args = vec![
        scene.to_str().unwrap(),
        "--formfactor",
        "hierarchical",
        "--max-edge",
        "0.0625",
    ];
    args.extend_from_slice(extra);
    let out = common::run_solve(&out_dir, &args);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report = serde_json::from_str(
        &std::fs::read_to_string(out_dir.join("lit_floor.report.json")).unwrap(),
    )
    .unwrap();
    (out, report)
}

#[test]
fn the_cli_writes_the_hierarchy_into_the_report() {
    let (out, report) = solve_lit_floor(&["--link-tolerance", "0.02"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("hierarchy:"), "{stdout}");
    assert!(
        stdout.contains("solver: jacobi"),
        "the hierarchy's default solver: {stdout}"
    );
    let h = &report["hierarchy"];
    for key in [
        "elements",
        "leaves",
        "links",
        "refinement_passes",
        "estimated_error",
    ] {
        assert!(h[key].is_number(), "hierarchy.{key} missing: {h}");
    }
    assert_eq!(report["form_factors"]["method"], "hierarchical");
    assert_eq!(
        h["leaves"], report["mesh"]["patches"],
        "the leaves are the output mesh"
    );
}

#[test]
fn a_refinement_over_the_patch_budget_stops_with_a_warning_and_the_best_solution() {
    // 272 input patches; refinement wants about a thousand leaves.
    let (out, report) = solve_lit_floor(&["--max-patches", "400"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("warning: hierarchical refinement stopped by the patch budget of 400 leaves"),
        "{err}"
    );
    let leaves = report["hierarchy"]["leaves"].as_u64().unwrap();
    assert!(leaves <= 400 && leaves > 272, "{leaves} leaves");
    assert!(report["hierarchy"]["stopped_by"].is_string());
}

#[test]
fn reflected_light_from_a_point_lit_wall_is_within_two_percent_at_every_point_for_any_seed() {
    // `data/scenes/lit_wall.json`: a wall (reflectance 0.8) lit by a cosine point light aimed
    // at it, and a black floor a metre away that the light does not reach: the floor's
    // irradiance is the wall's reflected light alone, through configuration factors of a few
    // percent.
    let scene = common::load(&scene_path("lit_wall.json"));
    for seed in [1, 7] {
        let mut options = SolveOptions {
            solver: SolverKind::Jacobi,
            hierarchy: Some(HierarchyOptions::default()),
            ..SolveOptions::default()
        };
        options.form_factor.seed = seed;
        let solved = common::solve(&scene, &options);
        // Every floor vertex clear of the floor's edges, thinned to 16.
        let mut points = Vec::new();
        let mut ours = Vec::new();
        let mut seen = std::collections::HashSet::new();
        for i in solved.mesh.surface_patches[0].clone() {
            for &c in solved.mesh.patches[i as usize].corners() {
                let x = solved.mesh.vertices[c as usize];
                let inside = x.x > 1.01 && x.x < 4.99 && x.y > 0.01 && x.y < 3.99;
                if inside && seen.insert(c) {
                    points.push((x, DVec3::Z));
                    ours.push(solved.vertex_irradiance[c as usize][0]);
                }
            }
        }
        let step = (points.len() / 16).max(1);
        let points: Vec<_> = points.into_iter().step_by(step).take(16).collect();
        let ours: Vec<f64> = ours.into_iter().step_by(step).take(16).collect();
        let trace = radiosity::trace::TraceMesh::new(&solved.mesh);
        let deltas: Vec<_> = radiosity::light::sources(&scene, &solved.mesh, &solved.emission)
            .into_iter()
            .filter(|s| !matches!(s, radiosity::light::Light::Emitters(_)))
            .collect();
        let reference = radiosity::reference::point_irradiance_reference_lit(
            &solved.mesh,
            &solved.reflectance,
            &solved.emission,
            &deltas,
            &trace,
            &points,
            3_000_000,
            9,
            &|_| {},
        )
        .expect("the reference runs");
        for ((p, o), (r, se)) in points.iter().zip(&ours).zip(&reference) {
            // The reference's own standard error (about 0.3%) widens the bound by 3 sigma.
            let bound = 0.02 * r[0] + 3.0 * se[0];
            assert!(
                (o - r[0]).abs() < bound,
                "seed {seed}, floor point {:?}: {o} against the path tracer's {} +- {}",
                p.0,
                r[0],
                se[0]
            );
        }
    }
}
