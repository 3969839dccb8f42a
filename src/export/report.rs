//! The JSON report of a solve: per-patch values and how they were obtained.
//!
//! Key names are a public contract (README "Outputs"); add keys, never rename them. Every
//! number written is finite (serde_json would write NaN as null).

use serde_json::{json, Value};

use crate::pipeline::{Solved, Timings};
use crate::scene::Scene;

fn finite(x: f64) -> f64 {
    if x.is_finite() {
        x
    } else {
        0.0
    }
}

fn v3(v: glam::DVec3) -> Value {
    json!([v.x, v.y, v.z])
}

/// The report's `mesh.imprint`: what imprinting cut, hid (per surface) and graded.
fn imprint_json(scene: &Scene, m: &meshing::ImprintSummary) -> Value {
    json!({
        "enabled": m.enabled,
        "tolerance": m.tolerance,
        "contacts": m.contacts,
        "cuts": m.cuts,
        "cut_length": m.cut_length,
        "cut_surfaces": m.cut_surfaces,
        "graded_lines": m.graded_lines,
        "graded_length": m.graded_length,
        "grading_levels": m.grading_levels,
        "grading_ratio": m.grading_ratio,
        "hidden_area": m.hidden_area(),
        "hidden": m.hidden.iter().map(|h| json!({
            "surface": crate::contacts::surface_name(scene, h.surface),
            "area": h.area,
            "reason": if h.covered { "covered" } else { "enclosed" },
        })).collect::<Vec<_>>(),
        "warnings": crate::contacts::warnings(scene, m),
    })
}

/// The report as a JSON value; `calculations` holds the values of the scene's calculation
/// objects (empty when it has none), reported under the key `calculations`.
pub fn report_json(
    scene: &Scene,
    solved: &Solved,
    timings: &Timings,
    calculations: &[crate::calc::CalculationResult],
) -> Value {
    let patches: Vec<Value> = solved
        .mesh
        .patches
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let mut entry = json!({
                "surface": scene.surfaces[p.surface.0 as usize].name,
                "centroid": v3(p.centroid),
                "normal": v3(p.normal),
                "area": p.area,
                "reflectance": solved.reflectance[i],
                "emission": solved.emission[i],
                "radiosity": solved.radiosity[i].map(finite),
                "irradiance": solved.irradiance[i].map(finite),
            });
            if let Some(se) = &solved.radiosity_std_error {
                entry["radiosity_std_error"] = json!(se[i].map(finite));
            }
            if let Some(se) = &solved.irradiance_std_error {
                entry["irradiance_std_error"] = json!(se[i].map(finite));
            }
            if let Some(d) = &solved.direct {
                entry["point_light_irradiance"] = json!(d.irradiance[i].map(finite));
                entry["point_light_irradiance_std_error"] = json!(d.std_error[i].map(finite));
            }
            entry
        })
        .collect();
    let ff = &solved.form_factors;
    let sol = &solved.solution;
    let e = &solved.energy;
    let mut report = json!({
        "scene": scene.name,
        "source": scene.source.as_ref().map(|p| p.display().to_string()),
        "warnings": scene.warnings,
        "units": {"length": "scene units", "radiosity": "W/m^2", "irradiance": "W/m^2", "emission": "W/m^2",
                  "power": "W (for scene units of metres; scene-unit^2 x W/m^2 otherwise)"},
        "mesh": {"patches": solved.mesh.patches.len(), "vertices": solved.mesh.vertices.len(),
                 "max_edge": solved.max_edge, "surfaces": scene.surfaces.len(),
                 "imprint": imprint_json(scene, &solved.mesh.imprint)},
        "patches": patches,
        "form_factors": {
            "method": ff.method,
            "rays_per_patch": ff.rays_per_patch,
            "exact_emitter_entries": ff.exact_emitters,
            "max_entry_error": ff.max_entry_error.map(finite),
            "row_sum": {"min": ff.row_sum_min.map(finite), "mean": ff.row_sum_mean.map(finite),
                        "max": ff.row_sum_max.map(finite)},
            "rows_estimated": ff.rows_estimated,
            "storage": ff.storage,
            "bytes": ff.bytes,
            "reconciliation": ff.reconciliation.map(|r| json!({
                "mode": r.mode,
                "reciprocity_deviation_before": finite(r.deviation_before),
                "reciprocity_deviation_after": finite(r.deviation_after),
                "closed_rows": r.closed_rows,
                "closure_error_before": finite(r.closure_before),
                "closure_error_symmetrized": finite(r.closure_symmetrized),
                "closure_error_after": finite(r.closure_after),
                "closure_iterations": r.closure_iterations,
                "capped_open_rows": r.capped_rows,
                "max_scale_change": finite(r.max_scale_change),
            })),
        },
        "solver": {
            "name": solved.solver_name,
            "iterations": sol.iterations,
            "residual": finite(sol.residual),
            "converged": sol.converged,
            "residual_history": sol.history.iter().copied().map(finite).collect::<Vec<_>>(),
            "notes": sol.notes,
        },
        "energy": {
            "emitted": e.emitted, "absorbed": e.absorbed, "escaped": e.escaped, "reflected": e.reflected,
            "unshot": e.unshot, "point_lights_incident": e.point_lights,
            "point_lights_radiated": solved.direct.as_ref().map(|d| d.radiated),
            "relative_imbalance": finite(e.relative_imbalance()),
        },
        "timings_s": {"load": timings.load, "mesh": timings.mesh, "form_factors": timings.form_factors,
                      "solve": timings.solve, "export": timings.export, "total": timings.total},
    });
    if !scene.calculations.is_empty() && scene.calculations.len() == calculations.len() {
        report["calculations"] =
            crate::calc::output::calculations_json(&scene.calculations, calculations);
    }
    report
}

/// Writes the report atomically.
///
/// # Errors
/// The I/O error, with the path.
pub fn write_report(
    path: &std::path::Path,
    scene: &Scene,
    solved: &Solved,
    timings: &Timings,
    calculations: &[crate::calc::CalculationResult],
) -> std::io::Result<()> {
    let value = report_json(scene, solved, timings, calculations);
    super::write_atomic(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &value).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Writes the geometry exports of a solution (`formats`) into `dir` as `stem.*`, with colours
/// from one automatic exposure shared by every format.
///
/// # Errors
/// The I/O error of the first file that failed, with its path.
pub fn write_solution(
    dir: &std::path::Path,
    stem: &str,
    scene: &Scene,
    solved: &Solved,
    formats: &[super::ExportFormat],
    ply_ascii: bool,
) -> std::io::Result<Vec<std::path::PathBuf>> {
    let names: Vec<String> = scene.surfaces.iter().map(|s| s.name.clone()).collect();
    let weights: Vec<f64> = solved.mesh.patches.iter().map(|p| p.area).collect();
    let exposure = super::tone::auto_exposure(&solved.radiosity, &weights);
    let input = super::VertexExport {
        mesh: &solved.mesh,
        surface_names: &names,
        vertex_radiosity: &solved.vertex_radiosity,
        vertex_irradiance: &solved.vertex_irradiance,
        patch_radiosity: &solved.radiosity,
        exposure,
        metadata: json!({
            "scene": scene.name,
            "units": {"radiosity": "W/m^2", "irradiance": "W/m^2", "length": "scene units"},
            "exposure": exposure,
            "form_factors": {"method": solved.form_factors.method, "rays_per_patch": solved.form_factors.rays_per_patch},
            "solver": {"name": solved.solver_name, "iterations": solved.solution.iterations,
                       "residual": finite(solved.solution.residual), "converged": solved.solution.converged},
        }),
    };
    super::write_exports(dir, stem, formats, &input, ply_ascii)
}
