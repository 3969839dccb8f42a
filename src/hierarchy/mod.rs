//! Hierarchical radiosity: element quadtrees, error-priced links, refinement iterated with the
//! solve (Hanrahan, Salzman & Aupperle 1991).
//!
//! Each input patch (after imprinting) roots a quadtree of elements ([`element`]). Every pair
//! of input patches that can see each other starts with one link, priced by the oracle
//! ([`link`]: the exact point-to-polygon kernel and stratified shadow rays, with the error
//! the coefficient hides); refinement ([`refine`]) splits the links whose transferred
//! irradiance is uncertain by more than the tolerance relative to the receiver's irradiance,
//! emitter or not: the same oracle for every interaction, no emitter count, no ray count. Each
//! pass solves on the links ([`operator`]: pull, gather, push; the solvers crate sees only `y =
//! F x` over the leaves), then refines with the new radiosity, until a pass refines nothing.
//! The leaves are the output mesh: per-vertex values with hanging midpoints interpolated
//! ([`meshing::HangingVertex`]), the renderer and exports unchanged.
//!
//! Initial linking is all pairs of input patches (`s^2` for `s` input patches): the input mesh
//! is coarse by default (a fifth of the scene's diagonal), and volume clustering (Smits, Arvo &
//! Greenberg 1994; Sillion 1995), which removes that term, is not built.

pub mod element;
pub mod gather;
pub mod link;
pub mod operator;
pub mod refine;

use std::time::Instant;

use rayon::prelude::*;
use solvers::{FormFactorOperator, Rgb};

use crate::pipeline::{
    self, FormFactorSummary, Meshed, PipelineError, PostProcessed, Progress, SolveOptions, Solved,
};
use crate::scene::Scene;
use element::{Elements, Leaves};
use link::{Link, Oracle};
use operator::LinkOperator;
use refine::{Bounds, PassRecord};

/// The default `--link-tolerance`.
pub const DEFAULT_LINK_TOLERANCE: f64 = 0.01;
/// Refinement passes at most (each solves, then refines).
pub const MAX_PASSES: usize = 12;
/// Rays per input patch that decide whether its rows are closed (every ray meets a front).
const CLOSURE_RAYS: usize = 1024;

/// The knobs of the hierarchical method.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HierarchyOptions {
    /// `eps` in (0, 1): each link's irradiance error relative to its receiver's irradiance.
    pub link_tolerance: f64,
    /// The smallest element area, scene units²; None: `(diagonal / 256)^2`.
    pub min_area: Option<f64>,
}

impl Default for HierarchyOptions {
    fn default() -> Self {
        HierarchyOptions {
            link_tolerance: DEFAULT_LINK_TOLERANCE,
            min_area: None,
        }
    }
}

/// Why the hierarchical method refused a scene or its options.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum HierarchyError {
    #[error("--link-tolerance must lie in (0, 1), got {0}")]
    Tolerance(f64),
    #[error("--min-area must be a positive area in scene units², got {0}")]
    MinArea(f64),
    #[error(
        "surface '{surface}' is glazing: the hierarchical method does not model transmission \
         yet (use --formfactor montecarlo or analytic)"
    )]
    Glazing { surface: String },
    #[error(
        "the solver needs {needed} bytes of working memory for {leaves} leaves, over the memory \
         budget of {budget} bytes (use --solver jacobi or krylov, which apply the links)"
    )]
    SolverOverBudget {
        leaves: usize,
        needed: u64,
        budget: u64,
    },
}

/// What the hierarchy became (the report's `hierarchy` object).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct HierarchySummary {
    /// Input patches (quadtree roots).
    pub roots: usize,
    /// Elements of all quadtrees, roots included.
    pub elements: usize,
    /// Leaves: the output mesh's patches.
    pub leaves: usize,
    pub links: usize,
    /// Links of the all-pairs start.
    pub initial_links: usize,
    /// Passes that refined something.
    pub refinement_passes: usize,
    pub passes: Vec<PassRecord>,
    pub link_tolerance: f64,
    pub min_area: f64,
    /// The largest relative error over leaves of the irradiance the links deliver at the
    /// leaf's centroid against the exact point kernel, partial visibility counted in full
    /// ([`refine::LeafCheck::worst`]).
    pub estimated_error: f64,
    /// Leaves whose input patch saw every closure ray meet a front (their rows scaled to sum
    /// to one), and the largest `|row sum - 1|` among them before scaling: the transport's
    /// own closure error.
    pub closed_leaves: usize,
    pub closure_defect: f64,
    /// Which bound stopped refinement, if one did.
    pub stopped_by: Option<String>,
}

/// Checks the options before any work.
///
/// # Errors
/// [`HierarchyError::Tolerance`] or [`HierarchyError::MinArea`].
pub fn validate(options: &HierarchyOptions) -> Result<(), HierarchyError> {
    let t = options.link_tolerance;
    if !(t > 0.0 && t < 1.0) {
        return Err(HierarchyError::Tolerance(t));
    }
    if let Some(a) = options.min_area {
        if !(a > 0.0 && a.is_finite()) {
            return Err(HierarchyError::MinArea(a));
        }
    }
    Ok(())
}

/// The leaf-level system of one pass: the leaves, their mesh data, the link operator with
/// closed rows scaled, and the first shot on the leaves.
struct LeafSystem {
    leaves: Leaves,
    meshed: Meshed,
    operator: LinkOperator,
    shot: pipeline::FirstShot,
    closed_leaves: usize,
    closure_defect: f64,
}

/// Solves a scene hierarchically ([`pipeline::solve_scene`] with
/// [`SolveOptions::hierarchy`] set).
///
/// # Errors
/// [`PipelineError`] from meshing, the options ([`HierarchyError`]) or the solver.
pub fn solve_scene(
    scene: &Scene,
    options: &SolveOptions,
    hierarchy: &HierarchyOptions,
    progress: &dyn Progress,
) -> Result<Solved, PipelineError> {
    validate(hierarchy)?;
    let t_all = Instant::now();
    let mut timings = pipeline::Timings::default();
    let t = Instant::now();
    let roots = root_mesh(scene, options)?;
    refuse_glazing(scene, &roots)?;
    timings.mesh = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let trace = roots.trace();
    let diagonal = roots.max_edge * 5.0;
    let min_area = hierarchy.min_area.unwrap_or((diagonal / 256.0).powi(2));
    let bounds = Bounds {
        tolerance: hierarchy.link_tolerance,
        min_area,
        max_leaves: options.max_patches,
        max_links: link_budget(options),
    };
    let closed = closed_roots(&roots, &trace, options.form_factor.seed);
    let mut elements = Elements::new(&roots.mesh);
    let ray_grid = (
        ((options.form_factor.visibility_samples.max(1) as f64).sqrt() as usize).max(1),
        options.form_factor.seed,
    );
    let mut links = initial_links(&elements, &trace, ray_grid, progress);
    let initial = links.len();
    let mut passes = Vec::new();
    let mut stopped_by = None;
    let mut system;
    loop {
        system = leaf_system(scene, &elements, &links, &closed, roots.max_edge, options)?;
        let settled = passes
            .last()
            .is_some_and(|p: &PassRecord| p.refined == 0 && p.mesh_splits == 0);
        if settled || passes.len() >= MAX_PASSES || stopped_by.is_some() {
            break;
        }
        progress.begin(
            &format!(
                "hierarchy pass {}: solving, then refining links",
                passes.len() + 1
            ),
            1,
        );
        let (b, h) = pass_solution(&system, options)?;
        let (mut b, mut h) = (system.operator.pull(&b), system.operator.pull(&h));
        let (next, mut record) = refine::refine_pass(
            &mut elements,
            links,
            &mut b,
            &mut h,
            &bounds,
            &trace,
            ray_grid,
        );
        if record.refined == 0 {
            // The links are settled for this radiosity: refine the output mesh where its
            // values interpolate badly.
            let gather = gather::Gather::new(&elements, &next, &trace, ray_grid);
            let splits = output_splits(&gather, &system, &b, bounds.tolerance);
            record.mesh_splits = split_leaves(&mut elements, &system, splits, &bounds);
            record.leaves += 3 * record.mesh_splits;
        }
        progress.end();
        links = next;
        stopped_by = record.stopped_by.clone();
        passes.push(record);
    }
    if stopped_by.is_none() && passes.last().is_some_and(|p| p.refined + p.mesh_splits > 0) {
        stopped_by = Some(format!("the pass limit of {MAX_PASSES}"));
    }
    timings.form_factors = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let solver = options.solver.build(&options.solver_options);
    check_solver_budget(&system, options)?;
    let tolerance = options.solver_options.tolerance;
    let (solution, source, _) = pipeline::solve_coupled(
        &system.operator,
        &system.meshed,
        &system.shot,
        tolerance,
        |problem| pipeline::solve_stage(problem, solver.as_ref(), tolerance, progress),
    )?;
    system.shot.source = source;
    timings.solve = t.elapsed().as_secs_f64();

    let b_el = system.operator.pull(&solution.radiosity);
    let post = post_process(&system, &links, &solution.radiosity);
    let h_el = system.operator.pull(&post.irradiance);
    let estimated_error = refine::check_leaves(
        &elements,
        &links,
        &b_el,
        &h_el,
        hierarchy.link_tolerance,
        &vec![true; elements.len()],
    )
    .worst;
    let summary = HierarchySummary {
        roots: elements.roots,
        elements: elements.len(),
        leaves: system.leaves.order.len(),
        links: links.len(),
        initial_links: initial,
        refinement_passes: passes
            .iter()
            .filter(|p| p.refined + p.mesh_splits > 0)
            .count(),
        passes,
        link_tolerance: hierarchy.link_tolerance,
        min_area,
        estimated_error,
        closed_leaves: system.closed_leaves,
        closure_defect: system.closure_defect,
        stopped_by,
    };
    let vertex_gather = gather::Gather::new(&elements, &links, &trace, ray_grid).vertices(
        &system.leaves,
        &system.meshed.mesh,
        &b_el,
    );
    let LeafSystem { meshed, shot, .. } = system;
    let mut solved = pipeline::assemble(meshed, post, shot, solution, solver.name());
    at_vertices(&mut solved, &vertex_gather);
    solved.hierarchy = Some(summary);
    timings.total = t_all.elapsed().as_secs_f64();
    solved.timings = timings;
    Ok(solved)
}

/// The input patches: the scene meshed at `--max-edge`, else at a fifth of its diagonal
/// (coarse: refinement makes the rest).
fn root_mesh(scene: &Scene, options: &SolveOptions) -> Result<Meshed, PipelineError> {
    let max_edge = options
        .max_edge
        .unwrap_or_else(|| 5.0 * pipeline::default_max_edge(scene));
    // No grading toward contacts: refinement grades the elements where the links ask.
    let options = SolveOptions {
        max_edge: Some(max_edge),
        imprint: options.imprint.map(|i| meshing::ImprintOptions {
            grading_levels: 0,
            ..i
        }),
        ..options.clone()
    };
    pipeline::mesh_stage(scene, &options)
}

/// Glazing is not modelled by links: refused by name.
fn refuse_glazing(scene: &Scene, roots: &Meshed) -> Result<(), HierarchyError> {
    let glass = roots
        .panes
        .iter()
        .position(|p| p.is_clear() || p.is_diffusing());
    match glass {
        None => Ok(()),
        Some(i) => Err(HierarchyError::Glazing {
            surface: scene.surfaces[roots.mesh.patches[i].surface.0 as usize]
                .name
                .clone(),
        }),
    }
}

/// Links the memory budget holds, with the tree beside them (about 3x a link's bytes each).
fn link_budget(options: &SolveOptions) -> usize {
    let per_link = 3 * std::mem::size_of::<Link>() as u64;
    usize::try_from(pipeline::memory_budget(options) / per_link).unwrap_or(usize::MAX)
}

/// Per input patch: whether all of `CLOSURE_RAYS` cosine-distributed rays meet a front (the
/// Monte Carlo method's own test of a closed row, [`crate::form_factor::RowEstimate::closed`]).
fn closed_roots(roots: &Meshed, trace: &crate::trace::TraceMesh, seed: u64) -> Vec<bool> {
    use crate::form_factor::monte_carlo::{MonteCarlo, MonteCarloParams};
    use crate::form_factor::FormFactorMethod;
    let mc = MonteCarlo::new(
        &roots.mesh,
        trace,
        MonteCarloParams {
            rays_per_patch: CLOSURE_RAYS,
            seed,
        },
    );
    (0..roots.len())
        .into_par_iter()
        .map_init(
            || vec![0.0; roots.len()],
            |row, i| {
                row.fill(0.0);
                mc.row(i, row).closed
            },
        )
        .collect()
}

/// One link for every ordered pair of input patches that exchange light.
fn initial_links(
    elements: &Elements,
    trace: &crate::trace::TraceMesh,
    (k, seed): (usize, u64),
    progress: &dyn Progress,
) -> Vec<Link> {
    let n = elements.roots as u32;
    progress.begin("hierarchy: linking input patches", n as u64);
    let oracle = Oracle {
        elements,
        trace,
        k,
        seed,
    };
    let done = std::sync::atomic::AtomicU64::new(0);
    let links = (0..n)
        .into_par_iter()
        .flat_map_iter(|r| {
            let row: Vec<Link> = (0..n).filter_map(|s| oracle.link(r, s)).collect();
            progress.update(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
            row
        })
        .collect();
    progress.end();
    links
}

/// The leaves of the current hierarchy as a solvable system.
fn leaf_system(
    scene: &Scene,
    elements: &Elements,
    links: &[Link],
    closed: &[bool],
    max_edge: f64,
    options: &SolveOptions,
) -> Result<LeafSystem, PipelineError> {
    let leaves = elements.leaves();
    let meshed = Meshed::new(scene, elements.leaf_mesh(&leaves), max_edge)?;
    let mut operator = LinkOperator::new(elements, &leaves, links);
    let n = leaves.order.len();
    let mut sums = vec![Rgb::ZERO; n];
    operator.apply(&vec![Rgb::splat(1.0); n], &mut sums);
    let (mut closed_leaves, mut defect) = (0, 0.0f64);
    let scale = leaves
        .order
        .iter()
        .zip(&sums)
        .map(|(&e, s)| {
            let root = elements.elements[e as usize].root as usize;
            if closed[root] && s[0] > 0.0 {
                closed_leaves += 1;
                defect = defect.max((s[0] - 1.0).abs());
                1.0 / s[0]
            } else {
                1.0
            }
        })
        .collect();
    operator.set_scale(scale);
    let trace = meshed.trace();
    let shot = pipeline::first_shot_stage(scene, &meshed, &trace, options);
    Ok(LeafSystem {
        leaves,
        meshed,
        operator,
        shot,
        closed_leaves,
        closure_defect: defect,
    })
}

/// A pass's solution for refinement: Jacobi on the links to a relative residual of 1e-4
/// (refinement needs radiosity to the link tolerance, far coarser), with its irradiance
/// `F B + H_pt`.
fn pass_solution(
    system: &LeafSystem,
    options: &SolveOptions,
) -> Result<(Vec<Rgb>, Vec<Rgb>), PipelineError> {
    let jacobi = solvers::SolverKind::Jacobi.build(&solvers::SolverOptions {
        tolerance: options.solver_options.tolerance.max(1e-4),
        ..options.solver_options
    });
    let m = &system.meshed;
    let problem = solvers::Problem::new(
        &system.operator,
        &m.reflectance,
        &system.shot.source,
        &m.area,
    )?;
    let b = jacobi.solve(&problem)?.radiosity;
    let mut h = vec![Rgb::ZERO; b.len()];
    system.operator.apply(&b, &mut h);
    if let Some(d) = &system.shot.direct {
        for (hi, di) in h.iter_mut().zip(&d.irradiance) {
            *hi += *di;
        }
    }
    Ok((b, h))
}

/// Solvers that hold an n x n matrix (LU) are checked against the memory budget first.
fn check_solver_budget(system: &LeafSystem, options: &SolveOptions) -> Result<(), HierarchyError> {
    let n = system.leaves.order.len();
    let distinct = solvers::distinct_channels(&system.meshed.reflectance);
    let needed = options.solver.working_bytes(n, distinct) as u64;
    let budget = pipeline::memory_budget(options);
    if needed > budget {
        return Err(HierarchyError::SolverOverBudget {
            leaves: n,
            needed,
            budget,
        });
    }
    Ok(())
}

/// The leaves of `system` whose exported values interpolate badly
/// ([`gather::Gather::mesh_splits`], with `b` per element).
fn output_splits(
    gather: &gather::Gather<'_>,
    system: &LeafSystem,
    b: &[Rgb],
    tolerance: f64,
) -> Vec<u32> {
    let vertex = gather.vertices(&system.leaves, &system.meshed.mesh, b);
    gather.mesh_splits(&system.leaves, &system.meshed.mesh, &vertex, b, tolerance)
}

/// Splits `splits` within the area and leaf bounds; returns how many were split.
fn split_leaves(
    elements: &mut Elements,
    system: &LeafSystem,
    splits: Vec<u32>,
    bounds: &Bounds,
) -> usize {
    let mut leaves = system.leaves.order.len();
    let mut done = 0;
    for leaf in splits {
        if elements.elements[leaf as usize].area / 4.0 < bounds.min_area
            || leaves + 3 > bounds.max_leaves
        {
            continue;
        }
        elements.split(leaf);
        leaves += 3;
        done += 1;
    }
    done
}

/// The solved per-vertex values from the links' point gather `gather` ([`gather::Gather`]):
/// `H_v = gather_v + H_pt` (the first shot averaged to vertices as patch values are) and
/// `B_v = E + rho H_v` with the material of the vertex's surface.
fn at_vertices(solved: &mut Solved, gather: &[Rgb]) {
    let direct = solved
        .direct
        .as_ref()
        .map(|d| solved.mesh.vertex_average(&d.irradiance));
    for (v, g) in gather.iter().enumerate() {
        let Some(&p) = solved.mesh.patches_around(v as u32).first() else {
            continue;
        };
        let h = *g + direct.as_ref().map_or(Rgb::ZERO, |d| d[v]);
        let (e, rho) = (solved.emission[p as usize], solved.reflectance[p as usize]);
        solved.vertex_irradiance[v] = h;
        solved.vertex_radiosity[v] = e + rho * h;
    }
}

/// Irradiance `F B + H_pt`, the energy balance and the form-factor summary of the final
/// solution, each through the link operator (no row is formed).
fn post_process(system: &LeafSystem, links: &[Link], b: &[Rgb]) -> PostProcessed {
    let n = b.len();
    let op = &system.operator;
    let mut irradiance = vec![Rgb::ZERO; n];
    op.apply(b, &mut irradiance);
    let mut sums = vec![Rgb::ZERO; n];
    op.apply(&vec![Rgb::splat(1.0); n], &mut sums);
    let row_sums: Vec<f64> = sums.iter().map(|s| s[0]).collect();
    let mut energy = pipeline::energy_balance(&system.meshed, b, &irradiance, &row_sums);
    if let Some(d) = &system.shot.direct {
        pipeline::add_first_shot(&system.meshed, d, &mut irradiance, &mut energy);
    }
    let form_factors = FormFactorSummary {
        method: "hierarchical",
        rays_per_patch: None,
        max_entry_error: Some(links.iter().map(|l| l.error).fold(0.0, f64::max)),
        row_sum_min: Some(row_sums.iter().copied().fold(f64::INFINITY, f64::min)),
        row_sum_mean: Some(row_sums.iter().sum::<f64>() / n.max(1) as f64),
        row_sum_max: Some(row_sums.iter().copied().fold(0.0, f64::max)),
        rows_estimated: n,
        exact_emitters: true,
        storage: format!(
            "links ({} links over {} leaves, {:.1} per leaf)",
            op.links(),
            n,
            op.links() as f64 / n.max(1) as f64
        ),
        bytes: op.bytes(),
        precision: solvers::Precision::F64,
        reconciliation: None,
        dropped_all: false,
    };
    PostProcessed {
        vertex_irradiance: system.meshed.mesh.vertex_average(&irradiance),
        irradiance,
        radiosity_std_error: None,
        irradiance_std_error: None,
        energy,
        form_factors,
    }
}
