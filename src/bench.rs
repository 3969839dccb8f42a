//! The `bench` subcommand: speed against error on the built-in Cornell box.
//!
//! Three tables, each at about 1k, 4k and 16k patches (`--quick`: 1k and 4k):
//! - ray queries: BVH build time, closest-hit and any-hit rays per second (form-factor-like rays:
//!   origins on random patches, cosine-weighted directions);
//! - form factors: rows per second of every method beside its error on a fixed sample of rows,
//!   against the analytic kernel with 256 visibility rays per pair (the best reference we have
//!   under occlusion): the RMS relative error of the gathered irradiance `sum_j F_ij B_j` for the
//!   scene's solved radiosity B (what the solution feels), and the mean L1 row error
//!   `sum_j |F_ij - F_ij^ref|` (what a view-factor user feels);
//! - solvers: time, iterations, final residual and working memory to reach residual 1e-6 on the
//!   Monte Carlo matrix of the scene.
//!
//! Timings are wall-clock on however many threads rayon has; run on an otherwise idle machine.

use std::time::Instant;

use anyhow::{Context, Result};

use crate::form_factor::{self, FormFactorKind, FormFactorMethod, FormFactorParams};
use crate::pipeline::{self, SolveOptions};
use crate::scene;
use crate::trace::{measure_throughput, TraceMesh};
use solvers::{Problem, SolverKind};

/// Rows sampled for the form-factor error column.
const SAMPLE_ROWS: usize = 48;

/// Prints the benchmark tables to stdout.
///
/// # Errors
/// Any pipeline error on the built-in scene.
pub fn run(quick: bool) -> Result<()> {
    let scene = scene::cornell_box();
    // max_edge in mm for about 1k, 4k and 16k patches of the Cornell box.
    let sizes: &[f64] = if quick {
        &[58.0, 29.0]
    } else {
        &[58.0, 29.0, 14.5]
    };
    println!(
        "Cornell box benchmarks on {} threads",
        rayon::current_num_threads()
    );

    println!("\n## Ray queries (BVH, f64 watertight triangles)\n");
    println!("| max_edge mm | patches | triangles | BVH build s | closest-hit Mrays/s | any-hit Mrays/s |");
    println!("|---:|---:|---:|---:|---:|---:|");
    let mut meshes = Vec::new();
    for &max_edge in sizes {
        let options = SolveOptions {
            max_edge: Some(max_edge),
            ..SolveOptions::default()
        };
        let (mesh, _) =
            pipeline::mesh_scene(&scene, &options).context("meshing the Cornell box")?;
        let trace = TraceMesh::new(&mesh);
        let t = measure_throughput(&trace, if quick { 1 << 20 } else { 1 << 22 }, 7);
        println!(
            "| {max_edge} | {} | {} | {:.4} | {:.2} | {:.2} |",
            mesh.patches.len(),
            t.triangles,
            t.build_seconds,
            t.closest_hit_per_s / 1e6,
            t.any_hit_per_s / 1e6
        );
        meshes.push((max_edge, mesh, trace));
    }

    println!("\n## Form factors: speed against error\n");
    println!(
        "Errors over {SAMPLE_ROWS} sampled rows against the analytic kernel with 256 visibility rays per pair: \
         RMS relative error of the gathered irradiance sum_j F_ij B_j (B: the scene's default solution), and \
         mean L1 row error sum_j |F_ij - F_ij^ref|."
    );
    println!();
    println!(
        "| method | parameters | patches | rows/s | full matrix s (est.) | gather RMS rel. error | mean L1 row error | \
         max entry error estimate |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|");
    for (max_edge, mesh, trace) in &meshes {
        let n = mesh.patches.len();
        let sample: Vec<usize> = (0..SAMPLE_ROWS).map(|k| (k * 7919 + 13) % n).collect();
        let emitters = emitting_patches(&scene, mesh);
        let reference = FormFactorParams {
            kind: FormFactorKind::Analytic,
            visibility_samples: 256,
            ..FormFactorParams::default()
        };
        let reference = form_factor::make_method(&reference, mesh, trace, &emitters)?;
        let ref_rows = rows(reference.as_ref(), &sample, n);
        let b = pipeline::solve_scene(
            &scene,
            &SolveOptions {
                max_edge: Some(*max_edge),
                ..SolveOptions::default()
            },
            &pipeline::NoProgress,
        )?
        .radiosity;
        let gather = |row: &[f64]| -> [f64; 3] {
            let mut g = [0.0; 3];
            for (f, bj) in row.iter().zip(&b) {
                for c in 0..3 {
                    g[c] += f * bj[c];
                }
            }
            g
        };
        let ref_gather: Vec<[f64; 3]> = ref_rows.iter().map(|r| gather(r)).collect();
        let mut configs = vec![
            (
                "montecarlo",
                "256 rays",
                FormFactorParams {
                    rays_per_patch: 256,
                    ..FormFactorParams::default()
                },
            ),
            ("montecarlo", "1024 rays", FormFactorParams::default()),
            (
                "montecarlo",
                "1024 rays, pure rays",
                FormFactorParams {
                    exact_emitters: false,
                    ..FormFactorParams::default()
                },
            ),
            (
                "montecarlo",
                "4096 rays",
                FormFactorParams {
                    rays_per_patch: 4096,
                    ..FormFactorParams::default()
                },
            ),
            (
                "hemicube",
                "res 128",
                FormFactorParams {
                    kind: FormFactorKind::Hemicube,
                    hemicube_res: 128,
                    ..FormFactorParams::default()
                },
            ),
            (
                "hemicube",
                "res 256",
                FormFactorParams {
                    kind: FormFactorKind::Hemicube,
                    ..FormFactorParams::default()
                },
            ),
            (
                "analytic",
                "16 vis rays",
                FormFactorParams {
                    kind: FormFactorKind::Analytic,
                    ..FormFactorParams::default()
                },
            ),
        ];
        if quick {
            configs.retain(|c| c.1 != "4096 rays" && c.1 != "res 128");
        }
        for (name, label, params) in configs {
            let method = form_factor::make_method(&params, mesh, trace, &emitters)?;
            let start = Instant::now();
            let (got, max_err) = rows_with_error(method.as_ref(), &sample, n);
            let secs = start.elapsed().as_secs_f64();
            let rows_per_s = sample.len() as f64 / secs;
            let l1: f64 = got
                .iter()
                .zip(&ref_rows)
                .map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>())
                .sum::<f64>()
                / sample.len() as f64;
            let (mut sq, mut count) = (0.0, 0usize);
            for (row, g_ref) in got.iter().zip(&ref_gather) {
                let g = gather(row);
                for c in 0..3 {
                    if g_ref[c] > 0.0 {
                        sq += ((g[c] - g_ref[c]) / g_ref[c]).powi(2);
                        count += 1;
                    }
                }
            }
            let gather_rms = (sq / count.max(1) as f64).sqrt();
            println!(
                "| {name} | {label} | {n} | {rows_per_s:.0} | {:.1} | {gather_rms:.3e} | {l1:.3e} | {max_err:.2e} |",
                n as f64 / rows_per_s
            );
        }
    }

    println!(
        "\n## Solvers on the Cornell box (Monte Carlo factors, 1024 rays), to residual 1e-6\n"
    );
    println!("| solver | patches | seconds | iterations | residual | converged | working bytes | F bytes |");
    println!("|---|---:|---:|---:|---:|---|---:|---:|");
    for (_, mesh, trace) in &meshes {
        let n = mesh.patches.len();
        let emitters = emitting_patches(&scene, mesh);
        let method =
            form_factor::make_method(&FormFactorParams::default(), mesh, trace, &emitters)?;
        let (f, _) = form_factor::compute_dense(method.as_ref(), &|_| {});
        let (reflectance, emission) = pipeline::patch_materials(&scene, mesh);
        let area: Vec<f64> = mesh.patches.iter().map(|p| p.area).collect();
        let problem = Problem::new(&f, &reflectance, &emission, &area)?;
        let kinds: Vec<SolverKind> = SolverKind::ALL
            .into_iter()
            .filter(|k| !(*k == SolverKind::Lu && n > 10_000))
            .collect();
        for row in solvers::bench_solvers(&problem, &kinds, 1e-6) {
            println!(
                "| {} | {} | {:.3} | {} | {:.2e} | {} | {} | {} |",
                row.solver,
                row.n,
                row.seconds,
                row.iterations,
                row.residual,
                row.converged,
                row.bytes,
                f.bytes()
            );
        }
    }
    Ok(())
}

fn rows(method: &dyn FormFactorMethod, sample: &[usize], n: usize) -> Vec<Vec<f64>> {
    rows_with_error(method, sample, n).0
}

fn rows_with_error(
    method: &dyn FormFactorMethod,
    sample: &[usize],
    n: usize,
) -> (Vec<Vec<f64>>, f64) {
    use rayon::prelude::*;
    let out: Vec<(Vec<f64>, f64)> = sample
        .par_iter()
        .map(|&i| {
            let mut row = vec![0.0; n];
            let e = method.row(i, &mut row);
            (row, e.error)
        })
        .collect();
    let max_err = out.iter().map(|r| r.1).fold(0.0, f64::max);
    (out.into_iter().map(|r| r.0).collect(), max_err)
}

fn emitting_patches(scene: &crate::scene::Scene, mesh: &meshing::Mesh) -> Vec<u32> {
    let (_, emission) = pipeline::patch_materials(scene, mesh);
    (0..mesh.patches.len() as u32)
        .filter(|&i| emission[i as usize].iter().any(|&e| e > 0.0))
        .collect()
}
