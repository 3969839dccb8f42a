//! Light scenes by superposition: factor once, solve once per lighting group, and any scheme
//! of group levels is a weighted sum of the group solutions.
//!
//! The radiosity system `(I - rho F) B = S` is linear in its source term, and
//! `S = E + rho H_pt` is a sum over sources. With `S_g` the source term of group `g` (its
//! emitting surfaces, point lights and luminaires; one more group for the ungrouped sources),
//! `B_g = (I - rho F)^-1 S_g` and a scheme with level `w_g` per group has
//! `B = sum_g w_g B_g` — exactly, not approximately: so are H, the per-vertex values, the first
//! shot, the energy balance and every calculation point's direct and indirect value (their
//! sampling is linear in B and in the sources). Errors combine as bounds:
//! - the relative residual of the sum is bounded by
//!   `max_c sum_g w_g ||r_g||_2 / ||sum_g w_g S_g||_2` (reported as a residual bound),
//! - standard errors add as `sum_g w_g sigma_g` (the group estimates share rays and streams,
//!   so they are taken as fully correlated: conservative).
//!
//! Reflectance variants (finishes) reuse the mesh, the BVH and F and solve again; with the LU
//! solver one factorisation per finish serves every group (multiple right-hand sides).
//! F is the scene's whatever the scheme: Monte Carlo's exact entries go toward every emitting
//! patch of the scene (as in a solve of the scene with everything on), so a scheme that turns
//! an emitting surface off still has the accurate entries toward it.

use std::time::Instant;

use solvers::{LuFactors, LuSolver, Problem, ResidualMeasure, Solution, SolverKind};

use crate::calc::{CalculationResult, PointValue};
use crate::color::Rgb;
use crate::form_factor::FormFactorMethod;
use crate::light::DirectLight;
use crate::pipeline::{self, EnergyBalance, Meshed, NoProgress, PipelineError, Solved};
use crate::scene::Scene;
use crate::trace::{Accel, TraceMesh, Tracer};

use super::manifest::{scene_groups, Finish, Scheme, Settings};

/// One group's solution on one finish.
pub struct GroupSolution {
    /// The group; None for the sources in no group.
    pub group: Option<String>,
    pub solved: Solved,
    /// Values at the scene's calculation objects from this group alone.
    pub calculations: Vec<CalculationResult>,
    /// `||S_g||_2` per channel: the source term's norm (for the combined residual bound).
    pub source_norm: Rgb,
    /// Seconds of this group's first shot and solve, and of its calculation points.
    pub solve_seconds: f64,
    pub calc_seconds: f64,
}

/// Every group's solution of one (scene, settings, finish).
pub struct LightScenes {
    /// The scene with the finish's reflectances.
    pub scene: Scene,
    pub groups: Vec<GroupSolution>,
    /// Seconds of the LU factorisation shared by the groups (0 for other solvers).
    pub factor_seconds: f64,
}

/// Seconds of the shared stages of one (scene, settings) unit.
#[derive(Clone, Copy, Debug, Default)]
pub struct SharedTimings {
    pub mesh: f64,
    pub form_factors: f64,
}

/// The scene with a finish's reflectances.
pub fn apply_finish(scene: &Scene, finish: &Finish) -> Scene {
    let mut out = scene.clone();
    for &(m, rho) in &finish.reflectance {
        out.materials[m].reflectance = rho;
    }
    out
}

/// The lighting groups of a scene in solve order: named groups sorted, then the ungrouped
/// sources (None) if any; a scene without sources has the one empty group None.
pub fn solve_groups(scene: &Scene) -> Vec<Option<String>> {
    let (named, ungrouped) = scene_groups(scene);
    let mut out: Vec<Option<String>> = named.into_iter().map(Some).collect();
    if ungrouped || out.is_empty() {
        out.push(None);
    }
    out
}

/// The scene with only the point lights and luminaires of `group`, and a mask of the surfaces
/// whose emission belongs to it.
fn restrict(scene: &Scene, group: Option<&str>) -> (Scene, Vec<bool>) {
    let mut out = scene.clone();
    let keep_light: Vec<bool> = (0..scene.lights.len())
        .map(|i| scene.groups.light(i) == group)
        .collect();
    out.lights = scene
        .lights
        .iter()
        .zip(&keep_light)
        .filter(|(_, k)| **k)
        .map(|(l, _)| *l)
        .collect();
    out.groups.lights = vec![group.map(str::to_string); out.lights.len()];
    out.luminaires.retain(|l| l.group.as_deref() == group);
    // The sun and the sky belong to no lighting group: they light the ungrouped sources'
    // solve alone.
    if group.is_some() {
        out.sun = None;
        out.sky = None;
    }
    let surfaces = (0..scene.surfaces.len())
        .map(|i| scene.groups.surface(i) == group)
        .collect();
    (out, surfaces)
}

/// The shared stages' outputs that every finish and group of a unit reads.
struct Unit<'a> {
    scene: &'a Scene,
    settings: &'a Settings,
    options: &'a pipeline::SolveOptions,
    meshed: &'a Meshed,
    trace: &'a TraceMesh,
    tracer: &'a Tracer,
    method: &'a dyn FormFactorMethod,
    transport: &'a pipeline::Transport<'a>,
    solver: &'a dyn solvers::Solver,
}

/// Runs the shared stages of one (scene, settings) unit — mesh, BVH, form factors — and then,
/// for each finish in `finishes`, every group's solve and calculation points, handing each
/// finish's [`LightScenes`] to `each` (with its index in `finishes`) before the next.
///
/// # Errors
/// [`PipelineError`] of the shared stages; a finish's own failure goes to `each`.
pub fn solve_unit(
    scene: &Scene,
    settings: &Settings,
    finishes: &[&Finish],
    each: &mut dyn FnMut(usize, Result<LightScenes, PipelineError>, SharedTimings),
) -> Result<SharedTimings, PipelineError> {
    solve_unit_for(scene, settings, finishes, &|_, _| true, each)
}

/// [`solve_unit`] solving only the groups `wanted(finish index, group)` asks for (the groups
/// some scheme of that finish lights; at least the first group is always solved, for the
/// mesh and the zero solution of an all-off scheme).
///
/// # Errors
/// As [`solve_unit`].
pub fn solve_unit_for(
    scene: &Scene,
    settings: &Settings,
    finishes: &[&Finish],
    wanted: &dyn Fn(usize, Option<&str>) -> bool,
    each: &mut dyn FnMut(usize, Result<LightScenes, PipelineError>, SharedTimings),
) -> Result<SharedTimings, PipelineError> {
    let options = settings.solve_options();
    let mut timings = SharedTimings::default();
    let t = Instant::now();
    let meshed = pipeline::mesh_stage(scene, &options)?;
    timings.mesh = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let trace = meshed.trace();
    // Every emitting patch of the scene, whichever group it is in: F is geometry, shared.
    let emitters = crate::light::emitting_patches(&meshed.emission);
    let method =
        crate::form_factor::make_method(&options.form_factor, &meshed.mesh, &trace, &emitters)?;
    let (storage, working) = pipeline::solver_storage(&meshed, &options);
    let transport = pipeline::transport_stage(
        method.as_ref(),
        storage,
        working,
        &meshed.area,
        &options,
        &NoProgress,
    )?;
    let solver = options.solver.build(&transport.solver_options(&options));
    let tracer = Tracer::from_trace(meshed.trace(), Accel::Bvh);
    timings.form_factors = t.elapsed().as_secs_f64();
    let unit = Unit {
        scene,
        settings,
        options: &options,
        meshed: &meshed,
        trace: &trace,
        tracer: &tracer,
        method: method.as_ref(),
        transport: &transport,
        solver: solver.as_ref(),
    };
    for (k, finish) in finishes.iter().enumerate() {
        each(k, unit.solve_finish(finish, &|g| wanted(k, g)), timings);
    }
    Ok(timings)
}

impl Unit<'_> {
    /// Every group's solution on one finish; with LU, one factorisation serves them all.
    fn solve_finish(
        &self,
        finish: &Finish,
        wanted: &dyn Fn(Option<&str>) -> bool,
    ) -> Result<LightScenes, PipelineError> {
        let scene_f = apply_finish(self.scene, finish);
        let (reflectance, _) = pipeline::patch_materials(&scene_f, &self.meshed.mesh);
        let t = Instant::now();
        // The one solver whose work splits into a part shared by every source term.
        let lu = if self.options.solver == SolverKind::Lu {
            let problem = Problem::new(
                &self.transport.factors,
                &reflectance,
                &self.meshed.emission,
                &self.meshed.area,
            )?;
            Some(
                LuSolver::default()
                    .factor(&problem)
                    .map_err(PipelineError::from)?,
            )
        } else {
            None
        };
        let factor_seconds = t.elapsed().as_secs_f64();
        let groups = solve_groups(&scene_f)
            .into_iter()
            .enumerate()
            .filter(|(k, g)| *k == 0 || wanted(g.as_deref()))
            .map(|(_, g)| self.solve_group(&scene_f, &reflectance, lu.as_ref(), g))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(LightScenes {
            scene: scene_f,
            groups,
            factor_seconds,
        })
    }

    /// One group's first shot, solve and calculation points on the finish `scene_f`.
    fn solve_group(
        &self,
        scene_f: &Scene,
        reflectance: &[Rgb],
        lu: Option<&LuFactors>,
        group: Option<String>,
    ) -> Result<GroupSolution, PipelineError> {
        let t = Instant::now();
        let meshed = self.meshed;
        let (scene_g, emits) = restrict(scene_f, group.as_deref());
        let emission: Vec<Rgb> = meshed
            .mesh
            .patches
            .iter()
            .zip(&meshed.emission)
            .map(|(p, e)| {
                if emits[p.surface.0 as usize] {
                    *e
                } else {
                    Rgb::ZERO
                }
            })
            .collect();
        let meshed_g = Meshed {
            mesh: meshed.mesh.clone(),
            max_edge: meshed.max_edge,
            reflectance: reflectance.to_vec(),
            emission,
            area: meshed.area.clone(),
            panes: meshed.panes.clone(),
            pane_faces: meshed.pane_faces.clone(),
        };
        let mut shot = pipeline::first_shot_stage(&scene_g, &meshed_g, self.trace, self.options);
        let tolerance = self.options.solver_options.tolerance;
        let (solution, source, coupling) = pipeline::solve_coupled(
            &self.transport.factors,
            &meshed_g,
            &shot,
            tolerance,
            |problem| match lu {
                Some(f) => LuSolver::default()
                    .solve_factored(f, problem)
                    .map_err(PipelineError::from),
                None => pipeline::solve_stage(problem, self.solver, tolerance, &NoProgress),
            },
        )?;
        shot.source = source;
        let source_norm =
            Rgb::from_fn(|c| shot.source.iter().map(|s| s[c] * s[c]).sum::<f64>().sqrt());
        let post = pipeline::post_process(&meshed_g, self.method, self.transport, &shot, &solution);
        let mut solved = pipeline::assemble(meshed_g, post, shot, solution, self.solver.name());
        solved.pane_coupling = coupling;
        let solve_seconds = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let calculations = if self.scene.calculations.is_empty() {
            Vec::new()
        } else {
            let sources = pipeline::calculation_sources(&scene_g, &solved);
            crate::calc::evaluate(
                &solved,
                self.tracer,
                &sources,
                &self.scene.calculations,
                &self.settings.calc_options(),
                &|_| {},
            )
        };
        Ok(GroupSolution {
            group,
            solved,
            calculations,
            source_norm,
            solve_seconds,
            calc_seconds: t.elapsed().as_secs_f64(),
        })
    }
}

impl LightScenes {
    /// The level of each solved group under `scheme`, in group order.
    pub fn weights(&self, scheme: &Scheme) -> Vec<f64> {
        self.groups
            .iter()
            .map(|g| scheme.level(g.group.as_deref()))
            .collect()
    }

    /// The solution and calculation values of `scheme`: the level-weighted sum of the group
    /// solutions (module doc: exact superposition, residual and standard errors as bounds).
    /// Every value, count and flag depends on the groups the scheme lights (level > 0) alone,
    /// so a scheme reads the same whichever other groups were solved beside it; a group the
    /// scheme lights must be among the solved ones.
    pub fn combine(&self, scheme: &Scheme) -> (Solved, Vec<CalculationResult>) {
        let base = &self.groups[0].solved;
        let lit: Vec<(&GroupSolution, f64)> = self
            .groups
            .iter()
            .zip(self.weights(scheme))
            .filter(|(_, w)| *w > 0.0)
            .collect();
        let n = base.radiosity.len();
        let pick = |f: &dyn Fn(&Solved) -> &[Rgb]| -> Vec<Rgb> {
            let mut out = vec![Rgb::ZERO; f(base).len()];
            for (g, w) in &lit {
                for (o, v) in out.iter_mut().zip(f(&g.solved)) {
                    *o += *v * *w;
                }
            }
            out
        };
        let optional = |f: &dyn Fn(&Solved) -> Option<&[Rgb]>| -> Option<Vec<Rgb>> {
            // Stated where every group states it (the method's error model is the unit's).
            self.groups
                .iter()
                .all(|g| f(&g.solved).is_some())
                .then(|| pick(&|s| f(s).unwrap_or_default()))
        };
        let radiosity = pick(&|s| &s.radiosity);
        let direct = lit.iter().any(|(g, _)| g.solved.direct.is_some()).then(|| {
            let mut d = DirectLight {
                irradiance: vec![Rgb::ZERO; n],
                std_error: vec![Rgb::ZERO; n],
                incident: Rgb::ZERO,
                radiated: Rgb::ZERO,
                shadow_rays: 0,
                transmitted: Rgb::ZERO,
            };
            for (g, w) in &lit {
                if let Some(s) = &g.solved.direct {
                    for i in 0..n {
                        d.irradiance[i] += s.irradiance[i] * *w;
                        d.std_error[i] += s.std_error[i] * *w;
                    }
                    d.incident += s.incident * *w;
                    d.radiated += s.radiated * *w;
                    d.transmitted += s.transmitted * *w;
                    d.shadow_rays += s.shadow_rays;
                }
            }
            d
        });
        let mut energy = EnergyBalance::default();
        for (g, w) in &lit {
            let e = &g.solved.energy;
            energy.emitted += e.emitted * *w;
            energy.absorbed += e.absorbed * *w;
            energy.escaped += e.escaped * *w;
            energy.reflected += e.reflected * *w;
            energy.unshot += e.unshot * *w;
            energy.point_lights += e.point_lights * *w;
            energy.transmitted += e.transmitted * *w;
            energy.direct_transmitted += e.direct_transmitted * *w;
            energy.diffusely_transmitted += e.diffusely_transmitted * *w;
        }
        // Residual bound: max_c sum_g w_g r_g ||S_g|| / ||sum_g w_g S_g||.
        let total_source = source_norm(&lit, n);
        let residual = (0..3)
            .map(|c| {
                let num: f64 = lit
                    .iter()
                    .map(|(g, w)| w * g.solved.solution.residual * g.source_norm[c])
                    .sum();
                if total_source[c] > 0.0 {
                    num / total_source[c]
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max);
        let power = (!lit.is_empty() && lit.iter().all(|(g, _)| g.solved.solution.power.is_some()))
            .then(|| {
                let mut p = solvers::PowerTotals::default();
                for (g, w) in &lit {
                    if let Some(q) = g.solved.solution.power {
                        p.emitted += q.emitted * *w;
                        p.absorbed += q.absorbed * *w;
                        p.escaped += q.escaped * *w;
                        p.unshot += q.unshot * *w;
                    }
                }
                p
            });
        let mut notes = vec![format!(
            "light scene by superposition: the level-weighted sum of {} lit group solution(s) ({}); the residual is the bound max_c sum_g w_g ||r_g|| / ||S||",
            lit.len(),
            lit.iter()
                .map(|(g, w)| format!("{} x {w}", g.group.as_deref().unwrap_or("(ungrouped)")))
                .collect::<Vec<_>>()
                .join(", ")
        )];
        if let Some((g, _)) = lit.first() {
            notes.extend(g.solved.solution.notes.iter().cloned());
        }
        let solution = Solution {
            radiosity: radiosity.clone(),
            iterations: lit
                .iter()
                .map(|(g, _)| g.solved.solution.iterations)
                .max()
                .unwrap_or(0),
            residual,
            residual_measure: ResidualMeasure::ResidualBound,
            converged: lit.iter().all(|(g, _)| g.solved.solution.converged),
            history: vec![residual],
            notes,
            elapsed: lit.iter().map(|(g, _)| g.solved.solution.elapsed).sum(),
            power,
        };
        let solved = Solved {
            mesh: base.mesh.clone(),
            max_edge: base.max_edge,
            reflectance: base.reflectance.clone(),
            emission: pick(&|s| &s.emission),
            vertex_radiosity: pick(&|s| &s.vertex_radiosity),
            vertex_irradiance: pick(&|s| &s.vertex_irradiance),
            irradiance: pick(&|s| &s.irradiance),
            radiosity_std_error: optional(&|s| s.radiosity_std_error.as_deref()),
            irradiance_std_error: optional(&|s| s.irradiance_std_error.as_deref()),
            radiosity,
            direct,
            form_factors: base.form_factors.clone(),
            solver_name: base.solver_name,
            solution,
            energy,
            timings: base.timings,
            pane_coupling: base.pane_coupling,
            hierarchy: None,
        };
        let base_calcs = &self.groups[0].calculations;
        let calculations = base_calcs
            .iter()
            .enumerate()
            .map(|(k, first)| {
                let values = (0..first.values.len())
                    .map(|i| {
                        let mut v = PointValue {
                            converged: true,
                            // Geometry: the same for every group.
                            enclosed: first.values[i].enclosed,
                            ..PointValue::default()
                        };
                        for (g, w) in &lit {
                            let p = &g.calculations[k].values[i];
                            v.irradiance += p.irradiance * *w;
                            v.std_error += p.std_error * *w;
                            v.direct += p.direct * *w;
                            v.direct_std_error += p.direct_std_error * *w;
                            v.indirect += p.indirect * *w;
                            v.indirect_std_error += p.indirect_std_error * *w;
                            v.rays += p.rays;
                            v.gather_rays = v.gather_rays.max(p.gather_rays);
                            v.shadow_rays = v.shadow_rays.max(p.shadow_rays);
                            v.converged &= p.converged;
                        }
                        v
                    })
                    .collect();
                CalculationResult {
                    values,
                    seconds: lit.iter().map(|(g, _)| g.calculations[k].seconds).sum(),
                }
            })
            .collect();
        (solved, calculations)
    }
}

/// `||sum_g w_g S_g||_2` per channel over the lit groups, the combined source term
/// `S_g = E_g + rho H_pt,g` recomputed exactly from each group's emission and first shot (the
/// denominator of the residual bound; the triangle inequality would loosen it the wrong way).
fn source_norm(lit: &[(&GroupSolution, f64)], n: usize) -> Rgb {
    let mut sq = Rgb::ZERO;
    for i in 0..n {
        let mut s = Rgb::ZERO;
        for (g, w) in lit {
            let e = g.solved.emission[i];
            let rho = g.solved.reflectance[i];
            let hpt = g
                .solved
                .direct
                .as_ref()
                .map_or(Rgb::ZERO, |d| d.irradiance[i]);
            s += (e + rho * hpt) * *w;
        }
        sq += s * s;
    }
    sq.map(f64::sqrt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::color::Rgb;
    use crate::scene::{PointLight, Sun};
    use glam::DVec3;

    #[test]
    fn the_sun_is_an_ungrouped_source_lit_by_the_ungrouped_solve_alone() {
        let mut scene = crate::scene::cornell_box();
        // The lamp's emission is ungrouped; a point light in group A; the sun in none.
        scene.lights.push(PointLight::isotropic(
            DVec3::new(278.0, 400.0, 279.0),
            Rgb::splat(1.0),
        ));
        scene.groups.lights = vec![Some("A".to_string())];
        scene.sun = Some(Sun::new(DVec3::new(0.1, 0.2, -1.0), Rgb::splat(1e3)));
        assert_eq!(solve_groups(&scene), vec![Some("A".to_string()), None]);
        let (a, _) = restrict(&scene, Some("A"));
        assert!(a.sun.is_none() && a.lights.len() == 1);
        let (ungrouped, _) = restrict(&scene, None);
        assert!(ungrouped.sun.is_some() && ungrouped.lights.is_empty());
        // A scene whose only ungrouped source is the sun still solves that group.
        for m in &mut scene.materials {
            m.emission = Rgb::ZERO;
        }
        assert_eq!(solve_groups(&scene), vec![Some("A".to_string()), None]);
        scene.sun = None;
        assert_eq!(solve_groups(&scene), vec![Some("A".to_string())]);
    }
}
