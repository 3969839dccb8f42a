//! `bench --hierarchy`: speed against error of the uniform methods and the hierarchy on a case
//! with exact truth.
//!
//! A 0.25-wide square light 0.4 above a black unit floor, nothing else: the irradiance at a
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

/// The lit floor (also in `tests/hierarchy.rs`).
pub const LIT_FLOOR: &str = r#"{"version": 1, "name": "lit_floor",
  "materials": {"black": {"reflectance": [0, 0, 0]},
                "light": {"reflectance": [0, 0, 0], "emission": [1, 1, 1]}},
  "surfaces": [
    {"name": "floor", "material": "black", "polygon": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]},
    {"name": "light", "material": "light",
     "polygon": [[0.375,0.375,0.4],[0.375,0.625,0.4],[0.625,0.625,0.4],[0.625,0.375,0.4]]}
  ]}"#;

/// The table; `quick` leaves out the 400-emitter-patch mesh.
pub fn run(quick: bool) -> Result<()> {
    let scene =
        radiosity::scene::parse_json(LIT_FLOOR, std::path::Path::new("lit_floor.json"), None)?;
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
