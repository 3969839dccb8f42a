//! The JSON report of a solve: per-patch values and how they were obtained.
//!
//! Key names are a public contract (README "Outputs"); add keys, never rename them. Every
//! number written is finite (serde_json would write NaN as null).

use serde_json::{json, Value};

use crate::pipeline::{Solved, Timings};
use crate::scene::{Scene, Units};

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
            if scene.units == Units::Photometric {
                entry["illuminance_y"] = json!(finite(solved.irradiance[i].luminance()));
                entry["luminance_y"] = json!(finite(
                    solved.radiosity[i].luminance() / std::f64::consts::PI
                ));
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
        "units": units_json(scene),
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
            "precision": ff.precision.name(),
            "unit_roundoff": ff.precision.unit_roundoff(),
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
    if !scene.luminaires.is_empty() {
        report["luminaires"] = luminaires_json(scene, solved);
    }
    if let Some(sun) = &scene.sun {
        report["sun"] = sun_json(sun);
    }
    if let Some(sky) = &scene.sky {
        report["sky"] = sky_json(sky);
    }
    if !e.transmitted.is_black() {
        // Glazing's terms, only where clear panes passed light on (other reports keep their
        // bytes): incident = reflected + transmitted + absorbed.
        report["energy"]["transmitted"] = json!(e.transmitted);
        report["energy"]["incident"] = json!(e.incident());
    }
    if !e.diffusely_transmitted.is_black() {
        report["energy"]["diffusely_transmitted"] = json!(e.diffusely_transmitted);
    }
    if let Some(c) = &solved.pane_coupling {
        report["pane_coupling"] = json!(c);
    }
    if let Some(h) = &solved.hierarchy {
        report["hierarchy"] = json!(h);
    }
    if !scene.calculations.is_empty() && scene.calculations.len() == calculations.len() {
        report["calculations"] = crate::calc::output::calculations_json(
            &scene.calculations,
            calculations,
            scene.units,
            crate::calc::output::Daylight::of(scene).as_ref(),
        );
    }
    report
}

/// The `units` key: what every number of the report and the exports is in.
fn units_json(scene: &Scene) -> Value {
    let u = scene.units;
    let mut v = json!({
        "system": u.name(),
        "length": scene.length_unit.as_deref().unwrap_or("scene units (m when not said)"),
        "radiosity": u.exitance(),
        "irradiance": u.irradiance(),
        "emission": u.exitance(),
        "intensity": u.intensity(),
        "power": format!("{} x (metres per scene unit)^-2: area in scene units^2 times {}", u.power(), u.exitance()),
    });
    if u == Units::Photometric {
        v["luminance"] = json!("cd/m^2 = radiosity / pi (Lambertian)");
        v["photometric_scalar"] =
            json!("Y = 0.2126 R + 0.7152 G + 0.0722 B (Rec. 709 weights), in lx for illuminance_y");
    }
    v
}

/// The `sky` key: its distribution, scale, the sun position it uses, its unobstructed
/// horizontal illuminance with the quadrature error, the ground and the first shot's rays.
fn sky_json(sky: &crate::scene::Sky) -> Value {
    let (kind, number) = match sky.kind {
        crate::scene::SkyKind::General(t) => ("cie_general", Some(t)),
        crate::scene::SkyKind::Overcast => ("cie_traditional_overcast", None),
        crate::scene::SkyKind::Uniform => ("uniform", None),
    };
    let mut v = json!({
        "kind": kind,
        "type": number,
        "name": sky.kind.name(),
        "zenith_luminance": sky.zenith_luminance,
        "horizontal_illuminance": sky.horizontal_illuminance(),
        "horizontal_illuminance_relative_error": finite(sky.integral_error() / sky.integral().max(f64::MIN_POSITIVE)),
        "ground_reflectance": sky.ground_reflectance,
        "ground_luminance": sky.ground_luminance(),
        "up": v3(sky.up),
        "north": v3(sky.north),
        "patch_rays": sky.patch_rays,
        "lit": sky.is_lit(),
    });
    if let Some((alt, az)) = sky.sun_position_deg() {
        v["sun_altitude_deg"] = json!(finite(alt));
        v["sun_azimuth_deg"] = json!(finite(az));
    }
    v
}

/// The `sun` key: the direction its light travels, its altitude and azimuth (degrees, from
/// north through east), `E_n`, whether it is lit, and what gave its position (with the
/// place, instant and SPA's zenith when computed).
fn sun_json(sun: &crate::scene::Sun) -> Value {
    let mut v = json!({
        "direction": v3(sun.direction),
        "altitude_deg": finite(sun.altitude_deg()),
        "azimuth_deg": finite(sun.azimuth_deg()),
        "illuminance": sun.illuminance,
        "lit": sun.is_lit(),
        "up": v3(sun.up),
        "north": v3(sun.north),
        "algorithm": sun.algorithm(),
    });
    if let Some((o, p)) = &sun.solar {
        v["position"] = json!({
            "date": format!("{:04}-{:02}-{:02}", o.year, o.month, o.day),
            "time": format!("{:02}:{:02}:{:02}", o.hour, o.minute, o.second),
            "utc_offset": o.utc_offset,
            "latitude": o.latitude,
            "longitude": o.longitude,
            "elevation_m": o.elevation,
            "pressure_mbar": o.pressure,
            "temperature_c": o.temperature,
            "delta_t_s": o.delta_t,
            "zenith_deg": finite(p.zenith),
            "azimuth_deg": finite(p.azimuth),
            "julian_day": finite(p.julian_day),
        });
    }
    v
}

/// The `luminaires` key: each luminaire's file, distribution and flux as placed.
fn luminaires_json(scene: &Scene, solved: &Solved) -> Value {
    let arriving = solved.direct.as_ref().map(|d| d.incident);
    let list: Vec<Value> = scene
        .luminaires
        .iter()
        .map(|l| {
            let p = &l.photometry;
            let d = p.declared;
            let file_flux = p.flux();
            json!({
                "name": l.name,
                "description": p.description,
                "photometric_type": p.kind.to_string(),
                "symmetry": format!("{:?}", p.symmetry),
                "position": v3(l.position),
                "nadir": v3(-l.frame[2]),
                "c0": v3(l.frame[0]),
                "group": l.group,
                "factor": l.factor,
                "color": l.color,
                "near_field_grid": l.near_field,
                "opening_m": l.opening_m,
                "points": l.points.len(),
                "flux_lm": finite(l.flux_lm()),
                "file": {
                    "path": l.file.display().to_string(),
                    "integrated_flux_lm": finite(file_flux),
                    "lamp_lumens": d.lamp_lumens,
                    "declared_luminaire_lumens": d.luminaire_lumens,
                    "light_output_ratio": d.light_output_ratio,
                    "integrated_over_declared": d.luminaire_lumens.map(|f| finite(file_flux / f)),
                    "integrated_over_lamp_lumens": d.lamp_lumens.map(|f| finite(file_flux / f)),
                    "peak_cd": finite(p.peak()),
                    "opening_m": {"shape": format!("{:?}", p.opening.shape), "length": p.opening.length,
                                  "width": p.opening.width, "height": p.opening.height},
                    "tilt_table": p.tilt.is_some(),
                },
            })
        })
        .collect();
    json!({
        "count": list.len(),
        "flux_lm": finite(scene.luminaires.iter().map(|l| l.flux_lm()).sum::<f64>()),
        "first_shot_arriving_all_sources": arriving,
        "list": list,
    })
}

/// Stages the report at `path` in `set`.
///
/// # Errors
/// The I/O error, with the path.
pub fn stage_report(
    set: &mut super::OutputSet,
    path: &std::path::Path,
    scene: &Scene,
    solved: &Solved,
    timings: &Timings,
    calculations: &[crate::calc::CalculationResult],
) -> std::io::Result<()> {
    let value = report_json(scene, solved, timings, calculations);
    set.stage(path, |w| {
        serde_json::to_writer_pretty(&mut *w, &value).map_err(std::io::Error::other)?;
        w.write_all(b"\n")
    })
}

/// Stages the geometry exports of a solution (`formats`) in `set`, into `dir` as `stem.*`,
/// with colours from one automatic exposure shared by every format; returns their paths.
///
/// # Errors
/// The I/O error of the first file that failed, with its path.
pub fn stage_solution(
    set: &mut super::OutputSet,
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
            "units": units_json(scene),
            "exposure": exposure,
            "form_factors": {"method": solved.form_factors.method, "rays_per_patch": solved.form_factors.rays_per_patch},
            "solver": {"name": solved.solver_name, "iterations": solved.solution.iterations,
                       "residual": finite(solved.solution.residual), "converged": solved.solution.converged},
        }),
    };
    super::stage_exports(set, dir, stem, formats, &input, ply_ascii)
}
