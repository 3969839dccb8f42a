//! The pipeline: scene → mesh → BVH → form factors → solve → per-vertex radiosity.
//!
//! Each stage is one call; [`solve_scene`] strings them together and times them. The binary and
//! the tests drive the same function, so what the tests check is what users run.

use std::time::Instant;

use meshing::{Mesh, MeshOptions, SurfaceFaces};
use solvers::{
    DenseMatrix, FormFactorOperator, Observer, Problem, ShootingSolver, Solution, Solver,
    SolverKind, SolverOptions,
};

use crate::form_factor::{
    self, FormFactorKind, FormFactorMethod, FormFactorParams, OnDemandRows, RowEstimate,
};
use crate::scene::Scene;
use crate::trace::TraceMesh;

/// Default crease angle in degrees: faces meeting at a sharper angle keep separate vertices.
pub const DEFAULT_CREASE_DEG: f64 = 30.0;
/// Default patch budget.
pub const DEFAULT_MAX_PATCHES: usize = 200_000;

/// Everything a solve can be asked to do differently.
#[derive(Clone, Debug)]
pub struct SolveOptions {
    /// Longest patch edge in scene units; overrides the scene's `meshing.max_edge`. With neither,
    /// a 25th of the scene's bounding-box diagonal.
    pub max_edge: Option<f64>,
    /// Patch budget, checked before meshing allocates.
    pub max_patches: usize,
    /// Crease angle for per-vertex averaging, degrees.
    pub crease_angle_deg: f64,
    /// Form-factor method and its parameters (rays, seed, hemicube resolution, ...).
    pub form_factor: FormFactorParams,
    /// Which solver.
    pub solver: SolverKind,
    /// Its stopping rule and knobs (tolerance, iteration cap, SOR omega, ...).
    pub solver_options: SolverOptions,
    /// Bytes the form-factor matrix may take; None: three quarters of the available memory.
    pub memory_budget: Option<u64>,
    /// Store F as CSR, dropping entries below this (no dense matrix is ever held); None: dense.
    pub sparse_threshold: Option<f64>,
    /// Shadow rays per patch and point light for the lights' first shot ([`crate::light`]).
    pub light_samples: u32,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            max_edge: None,
            max_patches: DEFAULT_MAX_PATCHES,
            crease_angle_deg: DEFAULT_CREASE_DEG,
            form_factor: FormFactorParams::default(),
            solver: SolverKind::GaussSeidel,
            solver_options: SolverOptions::default(),
            memory_budget: None,
            sparse_threshold: None,
            light_samples: crate::light::DEFAULT_LIGHT_SAMPLES,
        }
    }
}

/// Why a pipeline run failed.
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("meshing scene '{scene}': {source}")]
    Mesh {
        scene: String,
        source: meshing::MeshError,
    },
    #[error("scene '{scene}' has no patches to solve")]
    Empty { scene: String },
    #[error(
        "the dense form-factor matrix for {patches} patches needs {needed} bytes, over the memory budget of \
         {budget} bytes; at most {fits} patches fit (raise --max-edge, or use --solver shooting, which needs no matrix)"
    )]
    OverBudget {
        patches: usize,
        needed: u64,
        budget: u64,
        fits: usize,
    },
    #[error("form factors: {0}")]
    FormFactor(#[from] crate::form_factor::hemicube::HemicubeError),
    #[error("solving: {0}")]
    Solve(#[from] solvers::SolveError),
    #[error("problem: {0}")]
    Problem(#[from] solvers::ProblemError),
}

/// Seconds spent in each stage.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct Timings {
    pub load: f64,
    pub mesh: f64,
    pub form_factors: f64,
    pub solve: f64,
    pub export: f64,
    pub total: f64,
}

/// What the form-factor stage did.
#[derive(Clone, Debug, PartialEq)]
pub struct FormFactorSummary {
    pub method: &'static str,
    pub rays_per_patch: Option<usize>,
    /// Largest per-entry error estimate over all rows (see [`RowEstimate::error`]).
    pub max_entry_error: f64,
    /// Smallest, mean and largest row sum (None when rows were computed on demand).
    pub row_sum_min: Option<f64>,
    pub row_sum_mean: Option<f64>,
    pub row_sum_max: Option<f64>,
    /// Monte Carlo: whether entries toward emitters came from the exact kernel.
    pub exact_emitters: bool,
    /// "dense", "sparse (...)" with its drop threshold and what was dropped, or "on-demand".
    pub storage: String,
    /// Bytes held by the stored matrix (0 for rows on demand).
    pub bytes: u64,
}

/// Power bookkeeping of a solution, per channel, in W (scene units² × W/m²).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyBalance {
    /// `sum_i A_i E_i`.
    pub emitted: [f64; 3],
    /// `sum_i A_i (1 - rho_i) H_i`, with H the irradiance the solution satisfies.
    pub absorbed: [f64; 3],
    /// `sum_i A_i B_i (1 - sum_j F_ij)`: power that leaves the scene or hits back sides.
    pub escaped: [f64; 3],
    /// `sum_i A_i rho_i H_i`.
    pub reflected: [f64; 3],
    /// Power not yet shot (progressive shooting stopped at its tolerance); 0 for other solvers.
    pub unshot: [f64; 3],
    /// `sum_i A_i H_pt_i`: point-light power arriving on patch fronts (the first shot), W.
    pub point_lights: [f64; 3],
}

impl EnergyBalance {
    /// The power put into the scene: `emitted + point_lights`.
    pub fn input(&self) -> [f64; 3] {
        std::array::from_fn(|c| self.emitted[c] + self.point_lights[c])
    }

    /// `|input - absorbed - escaped - unshot| / input`, the largest over channels with input
    /// ([`EnergyBalance::input`]: emission plus the point lights' first shot).
    pub fn relative_imbalance(&self) -> f64 {
        let input = self.input();
        (0..3)
            .filter(|&c| input[c] > 0.0)
            .map(|c| ((self.absorbed[c] + self.escaped[c] + self.unshot[c]) / input[c] - 1.0).abs())
            .fold(0.0, f64::max)
    }
}

/// A solved scene: the mesh, per-patch and per-vertex values, and how they were obtained.
pub struct Solved {
    pub mesh: Mesh,
    pub max_edge: f64,
    /// Per patch: reflectance, emission, radiosity B and irradiance H (W/m²).
    pub reflectance: Vec<[f64; 3]>,
    pub emission: Vec<[f64; 3]>,
    pub radiosity: Vec<[f64; 3]>,
    pub irradiance: Vec<[f64; 3]>,
    /// Monte Carlo standard error of each patch's radiosity (first order: the gather's sampling
    /// error `rho_i sqrt((sum_j F_ij B_j² - H_i²) / N)`), when the factors are Monte Carlo.
    pub radiosity_std_error: Option<Vec<[f64; 3]>>,
    /// Per mesh vertex: area-weighted averages of the patches around it.
    pub vertex_radiosity: Vec<[f64; 3]>,
    pub vertex_irradiance: Vec<[f64; 3]>,
    /// The point lights' first shot (None without lights); `irradiance` includes it.
    pub direct: Option<crate::light::DirectLight>,
    pub form_factors: FormFactorSummary,
    pub solver_name: &'static str,
    pub solution: Solution,
    pub energy: EnergyBalance,
    pub timings: Timings,
}

/// Reports progress of the long stages; the binary shows bars, tests pass [`NoProgress`].
pub trait Progress: Sync {
    /// A stage with `total` steps begins.
    fn begin(&self, stage: &str, total: u64);
    /// `done` steps of the current stage are complete.
    fn update(&self, done: u64);
    /// The current stage is over.
    fn end(&self);
}

/// Progress that goes nowhere.
pub struct NoProgress;

impl Progress for NoProgress {
    fn begin(&self, _stage: &str, _total: u64) {}
    fn update(&self, _done: u64) {}
    fn end(&self) {}
}

/// The mesh of a scene at `max_edge` (see [`SolveOptions::max_edge`]).
///
/// # Errors
/// [`PipelineError::Mesh`] for a bad `max_edge` or a patch count over the budget.
pub fn mesh_scene(scene: &Scene, options: &SolveOptions) -> Result<(Mesh, f64), PipelineError> {
    let max_edge = options
        .max_edge
        .or(scene.max_edge)
        .unwrap_or_else(|| default_max_edge(scene));
    let surfaces: Vec<SurfaceFaces> = scene
        .surfaces
        .iter()
        .map(|s| SurfaceFaces {
            faces: s.faces.clone(),
        })
        .collect();
    let mesh_options = MeshOptions {
        max_edge,
        crease_angle_deg: options.crease_angle_deg,
        max_patches: options.max_patches,
    };
    let mesh =
        meshing::mesh_surfaces(&surfaces, &mesh_options).map_err(|source| PipelineError::Mesh {
            scene: scene.name.clone(),
            source,
        })?;
    Ok((mesh, max_edge))
}

/// A 25th of the diagonal of the scene's bounding box.
pub fn default_max_edge(scene: &Scene) -> f64 {
    let mut lo = glam::DVec3::splat(f64::INFINITY);
    let mut hi = glam::DVec3::splat(f64::NEG_INFINITY);
    for f in scene.surfaces.iter().flat_map(|s| &s.faces) {
        for &v in f.vertices() {
            lo = lo.min(v);
            hi = hi.max(v);
        }
    }
    let d = (hi - lo).length();
    if d.is_finite() && d > 0.0 {
        d / 25.0
    } else {
        1.0
    }
}

/// Per-patch reflectance and emission from the scene's materials.
pub fn patch_materials(scene: &Scene, mesh: &Mesh) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
    mesh.patches
        .iter()
        .map(|p| {
            let m = scene.material_of(p.surface.0 as usize);
            (m.reflectance.0, m.emission.0)
        })
        .unzip()
}

/// Bytes of available memory (MemAvailable on Linux), if known.
pub fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// The memory budget in force: the option, or three quarters of the available memory
/// (4 GiB when unknown).
pub fn memory_budget(options: &SolveOptions) -> u64 {
    options
        .memory_budget
        .unwrap_or_else(|| available_memory().map(|m| m / 4 * 3).unwrap_or(4 << 30))
}

/// Checks that a dense n x n f64 matrix fits the budget, before allocating it.
///
/// # Errors
/// [`PipelineError::OverBudget`], saying how many patches would fit.
pub fn check_dense_budget(n: usize, budget: u64) -> Result<(), PipelineError> {
    let needed = (n as u64).saturating_mul(n as u64).saturating_mul(8);
    if needed > budget {
        let fits = ((budget / 8) as f64).sqrt().floor() as usize;
        return Err(PipelineError::OverBudget {
            patches: n,
            needed,
            budget,
            fits,
        });
    }
    Ok(())
}

/// Solves a loaded scene end to end.
///
/// # Errors
/// [`PipelineError`] from meshing, the memory budget or the solver.
pub fn solve_scene(
    scene: &Scene,
    options: &SolveOptions,
    progress: &dyn Progress,
) -> Result<Solved, PipelineError> {
    let t_all = Instant::now();
    let mut timings = Timings::default();

    let t = Instant::now();
    let (mesh, max_edge) = mesh_scene(scene, options)?;
    timings.mesh = t.elapsed().as_secs_f64();
    let n = mesh.patches.len();
    if n == 0 {
        return Err(PipelineError::Empty {
            scene: scene.name.clone(),
        });
    }
    let (reflectance, emission) = patch_materials(scene, &mesh);
    let area: Vec<f64> = mesh.patches.iter().map(|p| p.area).collect();

    let t = Instant::now();
    let trace = TraceMesh::new(&mesh);
    let emitters = crate::light::emitting_patches(&emission);
    let method = form_factor::make_method(&options.form_factor, &mesh, &trace, &emitters)?;
    let on_demand = options.solver == SolverKind::Shooting;
    let (stored, estimates) = if on_demand {
        (None, Vec::new())
    } else if let Some(threshold) = options.sparse_threshold {
        progress.begin("form factors (sparse rows)", n as u64);
        let done = std::sync::atomic::AtomicUsize::new(0);
        let csr = solvers::CsrOperator::from_rows(n, threshold, &|i, out| {
            method.row(i, out);
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            if d % 64 == 0 {
                progress.update(d as u64);
            }
        });
        progress.end();
        (Some(Stored::Sparse { csr, threshold }), Vec::new())
    } else {
        check_dense_budget(n, memory_budget(options))?;
        progress.begin("form factors", n as u64);
        let (m, e) = form_factor::compute_dense(method.as_ref(), &|d| progress.update(d as u64));
        progress.end();
        (Some(Stored::Dense(m)), e)
    };
    timings.form_factors = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let rows = OnDemandRows::new(method.as_ref());
    let operator: &dyn FormFactorOperator = match &stored {
        Some(Stored::Dense(m)) => m,
        Some(Stored::Sparse { csr, .. }) => csr,
        None => &rows,
    };
    // Point lights: their direct irradiance, reflected once, joins the emission as the source
    // term of the solve (the first shot).
    let direct = (!scene.lights.is_empty()).then(|| {
        crate::light::direct_irradiance(
            &mesh,
            &trace,
            &scene.lights,
            options.light_samples,
            options.form_factor.seed,
        )
    });
    let source: Vec<[f64; 3]> = match &direct {
        None => emission.clone(),
        Some(d) => (0..n)
            .map(|i| {
                std::array::from_fn(|c| emission[i][c] + reflectance[i][c] * d.irradiance[i][c])
            })
            .collect(),
    };
    let problem = Problem::new(operator, &reflectance, &source, &area)?;
    let tolerance = options.solver_options.tolerance;
    let mut observer = ProgressObserver {
        progress,
        tolerance,
    };
    let (solution, solver_name, shooting) = if on_demand {
        progress.begin("shooting (decades of unshot power)", 1000);
        let shooter = ShootingSolver {
            tolerance,
            max_shots: options.solver_options.max_shots,
            cache_bytes: options.solver_options.cache_bytes,
            overshoot: options.solver_options.overshoot,
            // The true residual costs one more pass over every row (computed again on
            // demand); without it the unshot fraction, the stopping rule, is reported as such.
            true_residual: options.solver_options.true_residual,
        };
        let (s, r) = shooter.solve_with_report(&problem, &mut observer)?;
        (s, shooter.name(), Some(r))
    } else {
        progress.begin("solving (decades of residual)", 1000);
        let solver = options.solver.build(&options.solver_options);
        (
            solver.solve_observed(&problem, &mut observer)?,
            options.solver.name(),
            None,
        )
    };
    progress.end();
    timings.solve = t.elapsed().as_secs_f64();

    let radiosity = solution.radiosity.clone();
    let (mut irradiance, mut energy, row_sums) = match (&stored, &shooting) {
        (Some(_), _) => {
            let (h, sums) = gather_irradiance(operator, &radiosity);
            let e = energy_balance(&area, &reflectance, &emission, &radiosity, &h, &sums);
            (h, e, Some(sums))
        }
        (None, Some(report)) => {
            // The shooter saw the source E + rho H_pt as its emission: its irradiance is the
            // gathered part alone, and its "emitted" power includes the reflected first shot.
            let h = shooting_irradiance(operator, &radiosity, &reflectance, &source);
            let e = EnergyBalance {
                emitted: std::array::from_fn(|c| (0..n).map(|i| area[i] * emission[i][c]).sum()),
                absorbed: report.absorbed,
                escaped: report.escaped,
                reflected: std::array::from_fn(|c| {
                    (0..n).map(|i| area[i] * reflectance[i][c] * h[i][c]).sum()
                }),
                unshot: report.unshot,
                point_lights: [0.0; 3],
            };
            (h, e, None)
        }
        (None, None) => unreachable!("rows on demand are used only by shooting"),
    };
    if let Some(d) = &direct {
        // H = F B + H_pt; the first shot's power arrives, a (1 - rho) share is absorbed at once
        // and the rest is reflected (already inside B).
        for i in 0..n {
            for c in 0..3 {
                let h = d.irradiance[i][c];
                irradiance[i][c] += h;
                energy.absorbed[c] += area[i] * (1.0 - reflectance[i][c]) * h;
                energy.reflected[c] += area[i] * reflectance[i][c] * h;
            }
        }
        energy.point_lights = d.incident;
    }
    let radiosity_std_error = match (&stored, options.form_factor.kind) {
        (Some(_), FormFactorKind::MonteCarlo) => {
            let mut exact = vec![false; n];
            if options.form_factor.exact_emitters
                && emitters.len() <= form_factor::MAX_EXACT_EMITTERS
            {
                for &e in &emitters {
                    exact[e as usize] = true;
                }
            }
            Some(monte_carlo_std_error(
                operator,
                &radiosity,
                &reflectance,
                &exact,
                options.form_factor.rays_per_patch,
            ))
        }
        _ => None,
    };
    let vertex_radiosity = mesh.vertex_average(&radiosity);
    let vertex_irradiance = mesh.vertex_average(&irradiance);
    let form_factors = summarize(
        emitters.len(),
        method.as_ref(),
        &estimates,
        row_sums.as_deref(),
        stored.as_ref(),
        options,
    );
    timings.total = t_all.elapsed().as_secs_f64();
    drop(method);
    Ok(Solved {
        mesh,
        max_edge,
        reflectance,
        emission,
        radiosity,
        irradiance,
        radiosity_std_error,
        vertex_radiosity,
        vertex_irradiance,
        direct,
        form_factors,
        solver_name,
        solution,
        energy,
        timings,
    })
}

struct ProgressObserver<'a> {
    progress: &'a dyn Progress,
    tolerance: f64,
}

impl Observer for ProgressObserver<'_> {
    fn on_iteration(&mut self, _iteration: usize, residual: f64) -> solvers::Control {
        // Progress in decades of the residual from 1 down to the tolerance.
        let decades = (-self.tolerance.log10()).max(1e-9);
        let done = if residual > 0.0 {
            (-residual.log10() / decades).clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.progress.update((done * 1000.0) as u64);
        solvers::Control::Continue
    }
}

/// The stored form-factor matrix.
enum Stored {
    Dense(DenseMatrix),
    /// Entries below `threshold` dropped (`--sparse-threshold`).
    Sparse {
        csr: solvers::CsrOperator,
        threshold: f64,
    },
}

/// `H_i = sum_j F_ij B_j` and the row sums of F.
fn gather_irradiance(op: &dyn FormFactorOperator, b: &[[f64; 3]]) -> (Vec<[f64; 3]>, Vec<f64>) {
    use rayon::prelude::*;
    (0..b.len())
        .into_par_iter()
        .map(|i| match op.as_dense() {
            Some(m) => (m.gather(i, b), m.row(i).iter().sum::<f64>()),
            None => {
                let mut row = vec![0.0; b.len()];
                op.row_into(i, &mut row);
                (op.gather(i, b), row.iter().sum::<f64>())
            }
        })
        .unzip()
}

/// Irradiance of a shooting solution: `(B_i - E_i) / rho_i` where `rho_i > 0` (the irradiance
/// the solved system implies), and the gather `sum_j F_ij B_j` from the patch's row for
/// channels with `rho_i = 0`, where B carries no trace of it.
fn shooting_irradiance(
    op: &dyn FormFactorOperator,
    b: &[[f64; 3]],
    rho: &[[f64; 3]],
    e: &[[f64; 3]],
) -> Vec<[f64; 3]> {
    use rayon::prelude::*;
    (0..b.len())
        .into_par_iter()
        .map_init(Vec::new, |row, i| {
            let mut h = [0.0; 3];
            let mut gather = None;
            for c in 0..3 {
                if rho[i][c] > 0.0 {
                    h[c] = ((b[i][c] - e[i][c]) / rho[i][c]).max(0.0);
                } else {
                    let g = gather.get_or_insert_with(|| {
                        row.resize(b.len(), 0.0);
                        op.row_into(i, row);
                        let mut acc = [0.0; 3];
                        for (f, bj) in row.iter().zip(b) {
                            for k in 0..3 {
                                acc[k] += f * bj[k];
                            }
                        }
                        acc
                    });
                    h[c] = g[c];
                }
            }
            h
        })
        .collect()
}

/// First-order standard error of each patch's radiosity from the Monte Carlo gather: per ray
/// the gathered value is `B_j` with probability `F_ij`, so `Var = sum_j F_ij B_j^2 - H^2` over
/// the ray-counted entries (`exact[j]` marks entries computed by the exact kernel, which carry
/// no sampling noise of the rays), and `se(B_i) = rho_i sqrt(Var / N)`.
fn monte_carlo_std_error(
    op: &dyn FormFactorOperator,
    b: &[[f64; 3]],
    rho: &[[f64; 3]],
    exact: &[bool],
    rays: usize,
) -> Vec<[f64; 3]> {
    use rayon::prelude::*;
    (0..b.len())
        .into_par_iter()
        .map_init(Vec::new, |buffer, i| {
            let row: &[f64] = match op.as_dense() {
                Some(m) => m.row(i),
                None => {
                    buffer.resize(b.len(), 0.0);
                    op.row_into(i, buffer);
                    buffer
                }
            };
            let mut first = [0.0; 3];
            let mut second = [0.0; 3];
            for (j, (f, bj)) in row.iter().zip(b).enumerate() {
                if *f == 0.0 || exact.get(j).copied().unwrap_or(false) {
                    continue;
                }
                for c in 0..3 {
                    first[c] += f * bj[c];
                    second[c] += f * bj[c] * bj[c];
                }
            }
            std::array::from_fn(|c| {
                rho[i][c] * ((second[c] - first[c] * first[c]).max(0.0) / rays as f64).sqrt()
            })
        })
        .collect()
}

fn energy_balance(
    area: &[f64],
    rho: &[[f64; 3]],
    e: &[[f64; 3]],
    b: &[[f64; 3]],
    h: &[[f64; 3]],
    row_sums: &[f64],
) -> EnergyBalance {
    let mut out = EnergyBalance::default();
    for i in 0..area.len() {
        for c in 0..3 {
            out.emitted[c] += area[i] * e[i][c];
            out.absorbed[c] += area[i] * (1.0 - rho[i][c]) * h[i][c];
            out.reflected[c] += area[i] * rho[i][c] * h[i][c];
            out.escaped[c] += area[i] * b[i][c] * (1.0 - row_sums[i]);
        }
    }
    out
}

fn summarize(
    emitters: usize,
    method: &dyn FormFactorMethod,
    estimates: &[RowEstimate],
    row_sums: Option<&[f64]>,
    stored: Option<&Stored>,
    options: &SolveOptions,
) -> FormFactorSummary {
    let sums = row_sums.unwrap_or(&[]);
    let n = sums.len().max(1) as f64;
    FormFactorSummary {
        method: method.name(),
        rays_per_patch: (options.form_factor.kind == FormFactorKind::MonteCarlo)
            .then_some(options.form_factor.rays_per_patch),
        max_entry_error: estimates.iter().map(|e| e.error).fold(0.0, f64::max),
        row_sum_min: row_sums.map(|s| s.iter().copied().fold(f64::INFINITY, f64::min)),
        row_sum_mean: row_sums.map(|s| s.iter().sum::<f64>() / n),
        row_sum_max: row_sums.map(|s| s.iter().copied().fold(0.0, f64::max)),
        exact_emitters: options.form_factor.kind == FormFactorKind::MonteCarlo
            && options.form_factor.exact_emitters
            && emitters <= form_factor::MAX_EXACT_EMITTERS,
        storage: match stored {
            Some(Stored::Dense(_)) => "dense".to_string(),
            Some(Stored::Sparse { csr, threshold }) => format!(
                "sparse (drop threshold {threshold:e}: {} entries kept, {} dropped, largest dropped row mass {:.3e})",
                csr.nnz(),
                csr.dropped(),
                csr.max_dropped_row_mass()
            ),
            None => "on-demand".to_string(),
        },
        bytes: match stored {
            Some(Stored::Dense(m)) => m.bytes() as u64,
            Some(Stored::Sparse { csr, .. }) => csr.bytes() as u64,
            None => 0,
        },
    }
}
