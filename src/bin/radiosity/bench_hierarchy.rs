//! `bench --hierarchy`: speed against error of the uniform methods and the hierarchy on a case
//! with exact truth.
//!
//! `data/scenes/lit_floor.json`: a 0.25-wide square light 0.4 above a black unit floor, nothing else: the irradiance at a
//! floor point `x` is `E k(x, light)` with `k` the exact point-to-polygon kernel. The input
//! mesh goes from coarse to fine (16 to 400 emitter patches); each method's exported
//! per-vertex irradiance on the floor is compared with the kernel at the vertex. Uniform
//! Monte Carlo takes exact emitter entries up to `MAX_EXACT_EMITTERS` emitter patches and
//! counts rays above, which the table shows; the analytic method is all pairs (n^2 exact
//! kernels), run on the coarse meshes only; the hierarchy links all pairs of input patches at
//! the start (no clustering yet), which is what its time grows with.

use std::time::Instant;

use anyhow::Result;
use glam::DVec3;
use radiosity::form_factor::analytic::point_to_polygon;
use radiosity::form_factor::{FormFactorKind, FormFactorParams};
use radiosity::hierarchy::HierarchyOptions;
use radiosity::pipeline::{self, NoProgress, SolveOptions};
use radiosity::solvers::SolverKind;

/// Both tables; `quick` leaves out the 400-emitter-patch mesh and the finer settings.
pub fn run(quick: bool) -> Result<()> {
    area_light(quick)?;
    lit_wall()?;
    cornell(quick)
}

/// `data/scenes/lit_wall.json`: the reflected light of a point-lit wall on a black floor the
/// light does not reach (configuration factors of a few percent), at 16 floor vertices of
/// each solution against the path tracer (2^20 walks per point, its standard error printed),
/// for the uniform default and the hierarchy at two seeds each.
fn lit_wall() -> Result<()> {
    let scene = radiosity::scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenes/lit_wall.json"),
    )?;
    println!(
        "\n## Reflected light of a point-lit wall on a black floor, against the path tracer\n"
    );
    println!("| method | seed | unknowns | time (s) | max error | RMS error | reference std error (mean) |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for method in ["montecarlo", "hierarchical"] {
        for seed in [1, 2] {
            let mut options = SolveOptions::default();
            options.form_factor.seed = seed;
            if method == "hierarchical" {
                options.solver = SolverKind::Jacobi;
                options.hierarchy = Some(HierarchyOptions::default());
            }
            let t = Instant::now();
            let solved = pipeline::solve_scene(&scene, &options, &NoProgress)?;
            let seconds = t.elapsed().as_secs_f64();
            let mut seen = std::collections::HashSet::new();
            let mut at: Vec<((DVec3, DVec3), f64)> = Vec::new();
            for i in solved.mesh.surface_patches[0].clone() {
                for &c in solved.mesh.patches[i as usize].corners() {
                    let x = solved.mesh.vertices[c as usize];
                    let inside = x.x > 1.01 && x.x < 4.99 && x.y > 0.01 && x.y < 3.99;
                    if inside && seen.insert(c) {
                        at.push(((x, DVec3::Z), solved.vertex_irradiance[c as usize][0]));
                    }
                }
            }
            let step = (at.len() / 16).max(1);
            let at: Vec<_> = at.into_iter().step_by(step).take(16).collect();
            let points: Vec<(DVec3, DVec3)> = at.iter().map(|a| a.0).collect();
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
                1 << 20,
                9,
                &|_| {},
            )?;
            let errors: Vec<f64> = at
                .iter()
                .zip(&reference)
                .map(|(a, (r, _))| a.1 / r[0] - 1.0)
                .collect();
            let se = reference.iter().map(|(r, e)| e[0] / r[0]).sum::<f64>()
                / reference.len().max(1) as f64;
            let max = errors.iter().map(|e| e.abs()).fold(0.0, f64::max);
            let rms =
                (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt();
            println!(
                "| {method} | {seed} | {} | {seconds:.2} | {:.2}% | {:.2}% | {:.2}% |",
                solved.mesh.patches.len(),
                100.0 * max,
                100.0 * rms,
                100.0 * se
            );
        }
    }
    Ok(())
}

/// The Cornell box floor: the exported per-vertex irradiance, interpolated as a Gouraud viewer
/// does at the 121 points of `data/reference/cornell_floor_points.json` (the path tracer at
/// 2^21 walks per point: 97 clear of the blocks, 24 within 2-25 mm of them), luminance.
fn cornell(quick: bool) -> Result<()> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/reference/cornell_floor_points.json");
    let reference: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path)?)?;
    let clear = reference["clear"].as_u64().unwrap_or(0) as usize;
    let points: Vec<([f64; 2], f64)> = reference["points"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|p| {
                    let xz = [
                        p[0][0].as_f64().unwrap_or(0.0),
                        p[0][1].as_f64().unwrap_or(0.0),
                    ];
                    let h = radiosity::solvers::Rgb::from([
                        p[1][0].as_f64().unwrap_or(0.0),
                        p[1][1].as_f64().unwrap_or(0.0),
                        p[1][2].as_f64().unwrap_or(0.0),
                    ]);
                    (xz, h.luminance())
                })
                .collect()
        })
        .unwrap_or_default();
    let scene = radiosity::scene::cornell_box();
    let floor = scene
        .surfaces
        .iter()
        .position(|s| s.name == "floor")
        .ok_or_else(|| anyhow::anyhow!("the Cornell box has no floor"))?;
    println!(
        "\n## The Cornell box floor: exported per-vertex irradiance against the path tracer\n"
    );
    println!(
        "{clear} clear points and {} near points (2-25 mm from the blocks); luminance; the reference's standard error is below 0.1%.\n",
        points.len() - clear
    );
    println!("| method | setting | unknowns | links | time (s) | RMS clear | max clear (at x, z) | RMS near | max near |");
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut settings: Vec<(&str, String, SolveOptions)> = vec![(
        "montecarlo",
        "default (the main job)".to_string(),
        SolveOptions::default(),
    )];
    let tolerances: &[f64] = if quick { &[0.05] } else { &[0.05, 0.02, 0.01] };
    for &t in tolerances {
        settings.push((
            "hierarchical",
            format!("--link-tolerance {t}"),
            SolveOptions {
                solver: SolverKind::Jacobi,
                hierarchy: Some(HierarchyOptions {
                    link_tolerance: t,
                    min_area: None,
                }),
                ..SolveOptions::default()
            },
        ));
    }
    if !quick {
        settings.push((
            "montecarlo",
            "--max-edge 13 --sparse-threshold 0".to_string(),
            SolveOptions {
                max_edge: Some(13.0),
                sparse_threshold: Some(0.0),
                ..SolveOptions::default()
            },
        ));
    }
    for (method, setting, options) in settings {
        let t = Instant::now();
        let solved = pipeline::solve_scene(&scene, &options, &NoProgress)?;
        let seconds = t.elapsed().as_secs_f64();
        let errors: Vec<f64> = points
            .iter()
            .map(|(xz, truth)| {
                let p = DVec3::new(xz[0], 0.0, xz[1]);
                let value = solved
                    .mesh
                    .locate(floor, p, 1e-6)
                    .map_or(f64::NAN, |(_, tri, w)| {
                        (0..3)
                            .map(|k| w[k] * solved.vertex_irradiance[tri[k] as usize].luminance())
                            .sum::<f64>()
                    });
                value / truth - 1.0
            })
            .collect();
        let stats = |e: &[f64]| {
            let rms = (e.iter().map(|x| x * x).sum::<f64>() / e.len().max(1) as f64).sqrt();
            let max = e.iter().map(|x| x.abs()).fold(0.0, f64::max);
            (100.0 * rms, 100.0 * max)
        };
        let (rc, mc) = stats(&errors[..clear]);
        let at = (0..clear)
            .max_by(|&a, &b| errors[a].abs().total_cmp(&errors[b].abs()))
            .map_or([0.0; 2], |k| points[k].0);
        let (rn, mn) = stats(&errors[clear..]);
        let (unknowns, links) = match &solved.hierarchy {
            Some(h) => (h.leaves, h.links.to_string()),
            None => (solved.mesh.patches.len(), "—".to_string()),
        };
        println!(
            "| {method} | {setting} | {unknowns} | {links} | {seconds:.1} | {rc:.2}% | {mc:.2}% ({}, {}) | {rn:.2}% | {mn:.2}% |",
            at[0], at[1]
        );
    }
    Ok(())
}

/// The area light over a black floor.
fn area_light(quick: bool) -> Result<()> {
    let scene = radiosity::scene::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenes/lit_floor.json"),
    )?;
    let light = [
        DVec3::new(0.375, 0.375, 0.4),
        DVec3::new(0.375, 0.625, 0.4),
        DVec3::new(0.625, 0.625, 0.4),
        DVec3::new(0.625, 0.375, 0.4),
    ];
    println!(
        "## Speed against error: an area light over a black floor (exact kernel at every vertex)\n"
    );
    println!(
        "| input max edge | emitter patches | method | unknowns | links | time (s) | max vertex error | RMS vertex error | note |"
    );
    println!("|---:|---:|---|---:|---:|---:|---:|---:|---|");
    let edges: &[f64] = if quick {
        &[0.0625, 0.025]
    } else {
        &[0.0625, 0.025, 0.0125]
    };
    for &edge in edges {
        for method in ["montecarlo", "analytic", "hierarchical"] {
            if method == "analytic" && edge < 0.05 {
                continue;
            }
            let mut options = SolveOptions {
                max_edge: Some(edge),
                ..SolveOptions::default()
            };
            match method {
                "hierarchical" => {
                    options.solver = SolverKind::Jacobi;
                    options.hierarchy = Some(HierarchyOptions::default());
                }
                "analytic" => {
                    options.form_factor = FormFactorParams {
                        kind: FormFactorKind::Analytic,
                        ..FormFactorParams::default()
                    }
                }
                _ => {}
            }
            let t = Instant::now();
            let solved = pipeline::solve_scene(&scene, &options, &NoProgress)?;
            let seconds = t.elapsed().as_secs_f64();
            let (mut worst, mut sum2, mut count) = (0.0f64, 0.0, 0usize);
            let mut seen = vec![false; solved.mesh.vertices.len()];
            for i in solved.mesh.surface_patches[0].clone() {
                for &c in solved.mesh.patches[i as usize].corners() {
                    if std::mem::replace(&mut seen[c as usize], true) {
                        continue;
                    }
                    let x = solved.mesh.vertices[c as usize];
                    let exact = point_to_polygon(x, DVec3::Z, &light);
                    let e = solved.vertex_irradiance[c as usize][0] / exact - 1.0;
                    worst = worst.max(e.abs());
                    sum2 += e * e;
                    count += 1;
                }
            }
            // The input mesh's emitter patches: the light's side over the max edge, squared.
            let emitters = ((0.25 / edge).round() as usize).pow(2);
            let (unknowns, links, note) = match &solved.hierarchy {
                Some(h) => (
                    h.leaves,
                    h.links.to_string(),
                    format!(
                        "{} input patches, {} passes, stated error {:.2}%",
                        h.roots,
                        h.refinement_passes,
                        100.0 * h.estimated_error
                    ),
                ),
                None => (
                    solved.mesh.patches.len(),
                    "—".to_string(),
                    if method == "montecarlo" && !solved.form_factors.exact_emitters {
                        "rays counted toward the light (over MAX_EXACT_EMITTERS)".to_string()
                    } else if method == "montecarlo" {
                        "exact emitter entries".to_string()
                    } else {
                        String::new()
                    },
                ),
            };
            println!(
                "| {edge} | {emitters} | {method} | {unknowns} | {links} | {seconds:.2} | {:.3}% | {:.3}% | {note} |",
                100.0 * worst,
                100.0 * (sum2 / count.max(1) as f64).sqrt()
            );
        }
    }
    Ok(())
}
