//! The pipeline: scene → mesh → BVH → form factors → first shot → solve → per-vertex radiosity.
//!
//! Each stage is one small function taking and returning plain data:
//!
//! | stage | function | gives |
//! |---|---|---|
//! | mesh | [`mesh_stage`] | [`Meshed`]: the mesh, per-patch reflectance, emission, area |
//! | trace | [`TraceMesh::new`] | the BVH over the patch triangles |
//! | transport | [`form_factor::make_method`], [`transport_stage`] | [`Transport`]: F held as the solver wants it ([`Factors`]) |
//! | first shot | [`first_shot_stage`] | [`FirstShot`]: the point lights' direct light and the source term |
//! | solve | [`solve_stage`] | [`Solution`] |
//! | post-process | [`post_process`] | [`Solved`]: irradiance, energy balance, errors, vertex values |
//!
//! [`solve_scene`] strings them together and times them; `viewfactors`, `study` and `bench`
//! call the same stages. The pipeline never asks which method or solver it runs: methods state
//! their own error model and summary ([`FormFactorMethod`]), solvers their storage
//! ([`Solver::storage`]) and power bookkeeping ([`Solution::power`]).

use std::time::Instant;

use meshing::{Mesh, MeshOptions, SurfaceFaces};
use solvers::{
    CsrOperator, DenseMatrix, FormFactorOperator, FormFactorRows, Observer, Problem,
    Reconciliation, Solution, Solver, SolverKind, SolverOptions, Storage,
};

use crate::color::Rgb;
use crate::form_factor::{self, FormFactorMethod, FormFactorParams, OnDemandRows, RowEstimate};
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
    /// How a stored matrix (dense or CSR) holds its entries; None: as the method warrants
    /// ([`FormFactorMethod::stored_precision`]: f32 for Monte Carlo and the hemicube, f64 for
    /// the analytic kernel).
    pub matrix_precision: Option<solvers::Precision>,
    /// Shadow rays per patch and point light for the lights' first shot ([`crate::light`]).
    pub light_samples: u32,
    /// What to do to a sampling method's stored rows before the solve
    /// ([`solvers::reciprocity`]); default [`Reconcile::Closure`].
    pub reconcile: Reconcile,
    /// Imprinting before meshing ([`meshing::imprint`]): surfaces cut along contacts, hidden
    /// parts removed, the mesh graded toward contacts; `None` (`--no-imprint`) meshes surfaces
    /// as given.
    pub imprint: Option<meshing::ImprintOptions>,
    /// Solve hierarchically ([`crate::hierarchy`]: element quadtrees and error-priced links in
    /// place of a form-factor method's rows); None: the method of `form_factor`.
    pub hierarchy: Option<crate::hierarchy::HierarchyOptions>,
}

impl Default for SolveOptions {
    fn default() -> Self {
        SolveOptions {
            max_edge: None,
            max_patches: DEFAULT_MAX_PATCHES,
            crease_angle_deg: DEFAULT_CREASE_DEG,
            form_factor: FormFactorParams::default(),
            solver: SolverKind::default(),
            solver_options: SolverOptions::default(),
            memory_budget: None,
            sparse_threshold: None,
            matrix_precision: None,
            light_samples: crate::light::DEFAULT_LIGHT_SAMPLES,
            reconcile: Reconcile::default(),
            imprint: Some(meshing::ImprintOptions::default()),
            hierarchy: None,
        }
    }
}

/// What is done to a sampling method's stored rows before any solver sees them (see
/// [`solvers::reciprocity`]). Every solver solves the same stored system whichever is chosen
/// (shooting reads columns of a matrix that is not reciprocal). Rows that saw through clear
/// glass ([`form_factor::RowEstimate::transport`]) are never closed nor capped at a sum of
/// one: they hold transport factors that sum to more ([`row_kind`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Reconcile {
    /// Rows as computed.
    Off,
    /// Closed rows scaled to sum to one, exact entries kept (the ratio estimator; pairs
    /// untouched, so each row keeps its own stratified estimate).
    #[default]
    Closure,
    /// Each pair's two estimates combined by inverse-variance weights, then closure by a
    /// symmetric scaling: reciprocal to rounding. Costs accuracy on stratified rows (the
    /// combination adds the partner rows' independent noise to a row's well-stratified sum;
    /// measured in the README).
    Reciprocity,
}

impl std::str::FromStr for Reconcile {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s.to_ascii_lowercase().as_str() {
            "off" | "none" => Ok(Reconcile::Off),
            "closure" => Ok(Reconcile::Closure),
            "reciprocity" | "reciprocal" => Ok(Reconcile::Reciprocity),
            _ => Err(format!(
                "unknown reconciliation '{s}' (expected off, closure or reciprocity)"
            )),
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
    #[error("meshing scene '{scene}', surface '{surface}': {source}")]
    MeshSurface {
        scene: String,
        surface: String,
        source: Box<meshing::MeshError>,
    },
    #[error("scene '{scene}' has no patches to solve")]
    Empty { scene: String },
    #[error(
        "scene '{scene}': surface '{surface}' is diffusing glazing without a back side (its material \
         changed after loading: call Scene::add_back_sides)"
    )]
    MissingBackSide { scene: String, surface: String },
    #[error(
        "the dense form-factor matrix for {patches} patches ({matrix} bytes) and the solver's working memory \
         ({working} bytes) need {needed} bytes, over the memory budget of {budget} bytes; about {fits} patches \
         fit (raise --max-edge or --memory-budget, or use --solver shooting, which needs no matrix)"
    )]
    OverBudget {
        patches: usize,
        matrix: u64,
        working: u64,
        needed: u64,
        budget: u64,
        fits: usize,
    },
    #[error("{0}")]
    SparseOverBudget(#[from] solvers::SparseOverBudget),
    #[error("form factors: {0}")]
    FormFactor(#[from] crate::form_factor::hemicube::HemicubeError),
    #[error("solving: {0}")]
    Solve(#[from] solvers::SolveError),
    #[error("problem: {0}")]
    Problem(#[from] solvers::ProblemError),
    #[error("hierarchical radiosity: {0}")]
    Hierarchy(#[from] crate::hierarchy::HierarchyError),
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
    /// Rays cast per patch, for methods that count rays.
    pub rays_per_patch: Option<usize>,
    /// Largest per-entry error estimate over all rows (see [`RowEstimate::error`]); rows on
    /// demand: over the rows the solver asked for (None when it asked for none).
    pub max_entry_error: Option<f64>,
    /// Smallest, mean and largest row sum (rows on demand: over the rows the solver asked for,
    /// as the method computed them; None when it asked for none).
    pub row_sum_min: Option<f64>,
    pub row_sum_mean: Option<f64>,
    pub row_sum_max: Option<f64>,
    /// How many rows the entry error and row sums cover (all n when F is stored).
    pub rows_estimated: usize,
    /// Whether entries toward emitters came from the exact kernel (Monte Carlo's option).
    pub exact_emitters: bool,
    /// "dense", "sparse (...)" with its drop threshold and what was dropped, or "on-demand".
    pub storage: String,
    /// Bytes held by the stored matrix (0 for rows on demand).
    pub bytes: u64,
    /// How the entries are held ([`Factors::precision`]): f32 rounds each entry to within
    /// `precision.unit_roundoff()` (6e-8) of itself, relative.
    pub precision: solvers::Precision,
    /// What reconciling the stored sampled rows did; None when they were used as computed
    /// (deterministic methods, rows on demand, `--no-reconcile`).
    pub reconciliation: Option<Reconciliation>,
    /// `--sparse-threshold` dropped every entry: no light passes between patches.
    pub dropped_all: bool,
}

/// Power bookkeeping of a solution, per channel, in W (scene units² × W/m²).
///
/// With clear glazing: the power arriving on the patches' fronts, `incident = sum_i A_i H_i`
/// (first shot included), is `reflected + transmitted + absorbed`, where `transmitted` is what
/// the panes passed on of the light that met their fronts (each pane's `H` counts that light,
/// and where it lands it counts again); light meeting a pane's back side is in no irradiance
/// (the back is black) and what the pane passes on of it arrives as ordinary incident light.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EnergyBalance {
    /// `sum_i A_i E_i`.
    pub emitted: Rgb,
    /// `sum_i A_i (1 - rho_i) H_i - transmitted`, with H the irradiance the solution
    /// satisfies.
    pub absorbed: Rgb,
    /// `sum_i A_i B_i (1 - sum_j F_ij) + transmitted_rows`: power that leaves the scene or
    /// hits back sides (a row seeing glass sums above one by what lands through panes; adding
    /// what the panes passed on restores the power that went out of it).
    pub escaped: Rgb,
    /// `sum_i A_i rho_i H_i`.
    pub reflected: Rgb,
    /// Power not yet passed on (progressive shooting stopped at its tolerance); 0 otherwise.
    pub unshot: Rgb,
    /// `sum_i A_i H_pt_i`: the power of the point lights, luminaires and sun arriving on
    /// patch fronts (the first shot), W.
    pub point_lights: Rgb,
    /// The power clear panes passed on from light meeting their fronts: `sum_i A_i B_i t_i`
    /// over the rows (`t_i`, [`crate::form_factor::RowEstimate::transmitted`]) plus the first
    /// shot's ([`crate::light::DirectLight::transmitted`]), and what diffusing panes passed on
    /// ([`EnergyBalance::diffusely_transmitted`]); 0 without glazing.
    pub transmitted: Rgb,
    /// The first shot's part of `transmitted`.
    pub direct_transmitted: Rgb,
    /// The diffusing panes' part of `transmitted`: `sum_i A_i kt_i H_i` over both faces of
    /// every diffusing pane (what each face passes on to its twin's radiosity; not absorbed).
    pub diffusely_transmitted: Rgb,
}

impl EnergyBalance {
    /// The power put into the scene: `emitted + point_lights` less what the panes passed on
    /// of the first shot (counted in `point_lights` twice: at the pane and where it lands).
    pub fn input(&self) -> Rgb {
        self.emitted + self.point_lights - self.direct_transmitted
    }

    /// `sum_i A_i H_i`: the power arriving on patch fronts, every pane's share included.
    pub fn incident(&self) -> Rgb {
        self.absorbed + self.reflected + self.transmitted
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
    pub reflectance: Vec<Rgb>,
    pub emission: Vec<Rgb>,
    pub radiosity: Vec<Rgb>,
    pub irradiance: Vec<Rgb>,
    /// Standard error of each patch's radiosity from the method's own error model
    /// ([`FormFactorMethod::radiosity_std_error`]: Monte Carlo's gather sampling error
    /// `rho_i sqrt((sum_j F_ij B_j² - H_i²) / N)`), when the method samples and F is stored.
    pub radiosity_std_error: Option<Vec<Rgb>>,
    /// Standard error of each patch's irradiance H: the same gather error with reflectance 1
    /// (so black receivers state theirs), with the first shot's in quadrature.
    pub irradiance_std_error: Option<Vec<Rgb>>,
    /// Per mesh vertex: area-weighted averages of the patches around it.
    pub vertex_radiosity: Vec<Rgb>,
    pub vertex_irradiance: Vec<Rgb>,
    /// The point lights' first shot (None without lights); `irradiance` includes it.
    pub direct: Option<crate::light::DirectLight>,
    pub form_factors: FormFactorSummary,
    pub solver_name: &'static str,
    pub solution: Solution,
    pub energy: EnergyBalance,
    pub timings: Timings,
    /// How the faces of diffusing panes were coupled ([`solve_coupled`]); None without them.
    pub pane_coupling: Option<PaneCoupling>,
    /// What the element hierarchy became, when the scene was solved hierarchically.
    pub hierarchy: Option<crate::hierarchy::HierarchySummary>,
}

/// Values at the scene's calculation points and grids ([`crate::calc`]): a final gather at
/// each point from the solved radiosity, with every light source of the scene.
pub fn calculation_stage(
    scene: &Scene,
    solved: &Solved,
    options: &crate::calc::CalcOptions,
    progress: &dyn Progress,
) -> Vec<crate::calc::CalculationResult> {
    if scene.calculations.is_empty() {
        return Vec::new();
    }
    let total: usize = scene.calculations.iter().map(|c| c.points.len()).sum();
    progress.begin("calculation points", total as u64);
    let trace = crate::trace::Tracer::from_trace(
        TraceMesh::with_panes(
            &solved.mesh,
            crate::glazing::patch_panes(scene, &solved.mesh),
        ),
        crate::trace::Accel::Bvh,
    );
    let sources = calculation_sources(scene, solved);
    let out = crate::calc::evaluate(
        solved,
        &trace,
        &sources,
        &scene.calculations,
        options,
        &|done| progress.update(done),
    );
    progress.end();
    out
}

/// The light sources of calculation points: the scene's ([`crate::light::sources`]) and the
/// faces of diffusing panes as secondary sources ([`crate::light::pane_sources`]).
pub fn calculation_sources<'a>(scene: &'a Scene, solved: &Solved) -> Vec<crate::light::Light<'a>> {
    let sources = crate::light::sources(scene, &solved.mesh, &solved.emission);
    crate::light::pane_sources(
        sources,
        &crate::glazing::diffusing_faces(scene, &solved.mesh),
        &solved.mesh,
        &solved.radiosity,
        &solved.emission,
    )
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

/// The patch mesh of `scene`'s surfaces: every surface but the back sides of diffusing panes
/// meshed by [`meshing::mesh_surfaces`] (imprinted), then each back side made from its
/// front's patches ([`meshing::Mesh::with_back_sides`]). Every mesh of a scene's surfaces is
/// made here.
///
/// # Errors
/// [`meshing::MeshError`] from the mesher; [`meshing::MeshError::TooManyPatches`] when the
/// back sides take the patch count over `options.max_patches`.
pub fn mesh_surfaces_of(scene: &Scene, options: &MeshOptions) -> Result<Mesh, meshing::MeshError> {
    let surfaces: Vec<SurfaceFaces> = scene
        .surfaces
        .iter()
        .map(|s| SurfaceFaces {
            faces: if s.back_of.is_some() {
                Vec::new()
            } else {
                s.faces.clone()
            },
        })
        .collect();
    let mesh = meshing::mesh_surfaces(&surfaces, options)?;
    let pairs: Vec<(usize, usize)> = (0..scene.surfaces.len())
        .filter_map(|b| scene.surfaces[b].back_of.map(|f| (b, f)))
        .collect();
    let mesh = mesh.with_back_sides(&pairs);
    if mesh.patches.len() > options.max_patches {
        return Err(meshing::MeshError::TooManyPatches {
            max_edge: options.max_edge,
            estimated: mesh.patches.len() as u64,
            budget: options.max_patches,
        });
    }
    Ok(mesh)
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
    let mesh_options = MeshOptions {
        max_edge,
        crease_angle_deg: options.crease_angle_deg,
        max_patches: options.max_patches,
        imprint: options.imprint,
    };
    let mesh = mesh_surfaces_of(scene, &mesh_options).map_err(|source| match source {
        meshing::MeshError::TooManyPieces { surface, .. } => PipelineError::MeshSurface {
            scene: scene.name.clone(),
            surface: scene
                .surfaces
                .get(surface as usize)
                .map_or_else(|| format!("#{surface}"), |s| s.name.clone()),
            source: Box::new(source),
        },
        _ => PipelineError::Mesh {
            scene: scene.name.clone(),
            source,
        },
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

/// Per-patch reflectance and emission from the scene's materials (the back side of a
/// diffusing pane emits nothing: an emitting pane emits from its front).
pub fn patch_materials(scene: &Scene, mesh: &Mesh) -> (Vec<Rgb>, Vec<Rgb>) {
    mesh.patches
        .iter()
        .map(|p| {
            let s = p.surface.0 as usize;
            let m = scene.material_of(s);
            let emission = if scene.surfaces[s].back_of.is_some() {
                Rgb::ZERO
            } else {
                m.emission
            };
            (m.reflectance, emission)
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
/// (4 GiB when unknown). It bounds the large allocations the budget checks count (F, the
/// solver's working memory, render buffers); the quarter left covers the O(n) rest (mesh, BVH,
/// per-patch vectors, exports).
pub fn memory_budget(options: &SolveOptions) -> u64 {
    options
        .memory_budget
        .unwrap_or_else(|| available_memory().map(|m| m / 4 * 3).unwrap_or(4 << 30))
}

/// Checks that a dense n x n f64 matrix and `working` more bytes (the solver's, e.g. LU's
/// factors) fit the budget, before allocating either.
///
/// # Errors
/// [`PipelineError::OverBudget`], saying about how many patches would fit (both terms grow
/// as n², so the count scales by the square root of budget over need).
pub fn check_dense_budget(
    n: usize,
    precision: solvers::Precision,
    working: u64,
    budget: u64,
) -> Result<(), PipelineError> {
    let matrix = (n as u64)
        .saturating_mul(n as u64)
        .saturating_mul(precision.bytes() as u64);
    let needed = matrix.saturating_add(working);
    if needed > budget {
        let fits = (n as f64 * (budget as f64 / needed as f64).sqrt()).floor() as usize;
        return Err(PipelineError::OverBudget {
            patches: n,
            matrix,
            working,
            needed,
            budget,
            fits,
        });
    }
    Ok(())
}

/// The mesh stage's output: the mesh and the per-patch data of the linear system.
pub struct Meshed {
    pub mesh: Mesh,
    /// The longest patch edge the mesh was made with, scene units.
    pub max_edge: f64,
    /// Per patch, from the scene's materials.
    pub reflectance: Vec<Rgb>,
    pub emission: Vec<Rgb>,
    /// Patch areas, scene units².
    pub area: Vec<f64>,
    /// Per patch, what it does to rays ([`crate::glazing::Pane`]: clear panes are see-through).
    pub panes: Vec<crate::glazing::Pane>,
    /// The two faces of every diffusing pane's patches ([`crate::glazing::diffusing_faces`]),
    /// coupled in the solve by [`solve_coupled`]; empty without diffusing glazing.
    pub pane_faces: Vec<crate::glazing::PaneFaces>,
}

impl Meshed {
    /// Per-patch data of `mesh` (made from `scene`'s surfaces) at `max_edge`.
    ///
    /// # Errors
    /// [`PipelineError::Empty`] when the mesh has no patches;
    /// [`PipelineError::MissingBackSide`] when a diffusing pane has no back side.
    pub fn new(scene: &Scene, mesh: Mesh, max_edge: f64) -> Result<Meshed, PipelineError> {
        if mesh.patches.is_empty() {
            return Err(PipelineError::Empty {
                scene: scene.name.clone(),
            });
        }
        if let Some(surface) = crate::glazing::missing_back_side(scene) {
            return Err(PipelineError::MissingBackSide {
                scene: scene.name.clone(),
                surface: surface.to_string(),
            });
        }
        let (reflectance, emission) = patch_materials(scene, &mesh);
        let area = mesh.patches.iter().map(|p| p.area).collect();
        let panes = crate::glazing::patch_panes(scene, &mesh);
        let pane_faces = crate::glazing::diffusing_faces(scene, &mesh);
        Ok(Meshed {
            mesh,
            max_edge,
            reflectance,
            emission,
            area,
            panes,
            pane_faces,
        })
    }

    /// The BVH over the mesh with each patch's pane ([`TraceMesh::with_panes`]).
    pub fn trace(&self) -> TraceMesh {
        TraceMesh::with_panes(&self.mesh, self.panes.clone())
    }

    /// The number of patches.
    pub fn len(&self) -> usize {
        self.area.len()
    }

    /// Whether there are no patches (never, for a [`Meshed`] built by [`Meshed::new`]).
    pub fn is_empty(&self) -> bool {
        self.area.is_empty()
    }
}

/// Meshes the scene at the options' `max_edge` (see [`mesh_scene`]).
///
/// # Errors
/// As [`mesh_scene`], and [`PipelineError::Empty`] for a scene without patches.
pub fn mesh_stage(scene: &Scene, options: &SolveOptions) -> Result<Meshed, PipelineError> {
    let (mesh, max_edge) = mesh_scene(scene, options)?;
    Meshed::new(scene, mesh, max_edge)
}

/// F as held for the solve.
pub enum Factors<'m> {
    /// The dense n x n matrix of f64 entries.
    Dense(DenseMatrix),
    /// The dense n x n matrix of f32 entries (half the memory and bandwidth; see
    /// [`solvers::Precision::F32`] for what the rounding costs).
    DenseF32(DenseMatrix<f32>),
    /// CSR with entries below `threshold` dropped (`--sparse-threshold`).
    Sparse { csr: CsrOperator, threshold: f64 },
    /// Rows computed by the method when asked (O(n) memory).
    OnDemand(OnDemandRows<'m>),
}

impl Factors<'_> {
    /// Row access to F, whichever way it is held.
    pub fn rows(&self) -> &dyn FormFactorRows {
        match self {
            Factors::Dense(m) => m,
            Factors::DenseF32(m) => m,
            Factors::Sparse { csr, .. } => csr,
            Factors::OnDemand(rows) => rows,
        }
    }

    /// "dense", "sparse (...)" with its threshold and what it dropped, or "on-demand".
    pub fn description(&self) -> String {
        match self {
            Factors::Dense(_) => "dense (f64)".to_string(),
            Factors::DenseF32(_) => format!(
                "dense (f32: entries rounded to {:.1e} relative)",
                solvers::Precision::F32.unit_roundoff()
            ),
            Factors::Sparse { csr, threshold } => format!(
                "sparse ({}, drop threshold {threshold:e}: {} entries kept, {} dropped, largest dropped row mass {:.3e})",
                csr.precision(),
                csr.nnz(),
                csr.dropped(),
                csr.max_dropped_row_mass()
            ),
            Factors::OnDemand(_) => "on-demand".to_string(),
        }
    }

    /// How the entries are held: stored matrices (dense or CSR) in f64 or f32; rows on
    /// demand in f64.
    pub fn precision(&self) -> solvers::Precision {
        match self {
            Factors::Dense(_) | Factors::OnDemand(_) => solvers::Precision::F64,
            Factors::DenseF32(_) => solvers::Precision::F32,
            Factors::Sparse { csr, .. } => csr.precision(),
        }
    }

    /// Bytes the stored factors hold (0 for rows on demand).
    pub fn bytes(&self) -> u64 {
        match self {
            Factors::Dense(m) => m.bytes() as u64,
            Factors::DenseF32(m) => m.bytes() as u64,
            Factors::Sparse { csr, .. } => csr.bytes() as u64,
            Factors::OnDemand(_) => 0,
        }
    }
}

/// `Factors` is F itself to the solvers: every call goes to the matrix or method it holds.
impl FormFactorRows for Factors<'_> {
    fn len(&self) -> usize {
        self.rows().len()
    }

    fn row_into(&self, i: usize, out: &mut [f64]) {
        self.rows().row_into(i, out)
    }

    fn dense(&self) -> Option<solvers::DenseRef<'_>> {
        self.rows().dense()
    }

    fn sparse(&self) -> Option<&CsrOperator> {
        self.rows().sparse()
    }

    fn row_sum(&self, i: usize) -> f64 {
        self.rows().row_sum(i)
    }

    fn is_stored(&self) -> bool {
        self.rows().is_stored()
    }

    fn diagonal(&self, i: usize) -> f64 {
        self.rows().diagonal(i)
    }

    fn gather(&self, i: usize, x: &[Rgb]) -> Rgb {
        self.rows().gather(i, x)
    }
}

/// The transport stage's output: F and what the method said about each stored row.
pub struct Transport<'m> {
    pub factors: Factors<'m>,
    /// Per-row estimates of the stored rows, dense or CSR (before dropping and reconciling);
    /// empty for rows on demand.
    pub estimates: Vec<RowEstimate>,
    /// What reconciling a sampling method's stored rows did (reciprocity and closure, see
    /// [`solvers::reciprocity`]); None when the rows were used as computed.
    pub reconciliation: Option<Reconciliation>,
    /// Why F is held on demand although the solver could have used it stored (the matrix did
    /// not fit the budget); None otherwise.
    pub on_demand_reason: Option<String>,
    /// The memory budget the stage decided with, bytes.
    pub budget: u64,
}

impl Transport<'_> {
    /// The solver options to build the solver with: when rows are on demand and no cache size
    /// was given, a row cache of three quarters of the budget left beside the solver's working
    /// memory (the last quarter covers the O(n) rest: mesh, BVH, per-patch vectors).
    pub fn solver_options(&self, options: &SolveOptions) -> SolverOptions {
        let mut solver_options = options.solver_options;
        if matches!(self.factors, Factors::OnDemand(_)) && solver_options.cache_bytes == 0 {
            let n = FormFactorRows::len(&self.factors) as u64;
            let working = options.solver.working_bytes(n as usize, 3) as u64;
            let spare = self.budget.saturating_sub(working);
            solver_options.cache_bytes = usize::try_from(spare / 4 * 3).unwrap_or(usize::MAX);
        }
        solver_options
    }
}

/// Computes F with `method`, held as `storage` asks: rows on demand, or stored (CSR when
/// `options.sparse_threshold` is set, else a dense matrix checked against the memory budget
/// together with the `working` bytes the solve will need beside it), or stored when it fits
/// and on demand beyond ([`Storage::WithinBudget`], the reason kept in
/// [`Transport::on_demand_reason`]). Stored rows of a sampling method are then reconciled
/// (reciprocal, and closed where the method saw them closed) unless `options.reconcile` is off;
/// `area` holds the patch areas.
///
/// # Errors
/// [`PipelineError::OverBudget`] before a dense matrix that does not fit is allocated.
pub fn transport_stage<'m>(
    method: &'m dyn FormFactorMethod,
    storage: Storage,
    working: u64,
    area: &[f64],
    options: &SolveOptions,
    progress: &dyn Progress,
) -> Result<Transport<'m>, PipelineError> {
    let n = method.len();
    // Read once: the available memory may change while the run goes on.
    let budget = memory_budget(options);
    let precision = options
        .matrix_precision
        .unwrap_or_else(|| method.stored_precision());
    let (storage, on_demand_reason) = match (storage, options.sparse_threshold) {
        (Storage::WithinBudget, None) => match check_dense_budget(n, precision, working, budget) {
            Ok(()) => (Storage::Stored, None),
            Err(_) => (
                Storage::OnDemand,
                Some(format!(
                    "rows on demand: the {} x {} {precision} matrix ({} bytes) and the solver's \
                         working memory ({working} bytes) exceed the memory budget ({} bytes)",
                    n,
                    n,
                    (n as u64)
                        .saturating_mul(n as u64)
                        .saturating_mul(precision.bytes() as u64),
                    budget
                )),
            ),
        },
        (Storage::WithinBudget, Some(_)) => (Storage::Stored, None),
        (s, _) => (s, None),
    };
    let mut transport = match (storage, options.sparse_threshold) {
        (Storage::OnDemand, _) | (Storage::WithinBudget, _) => Transport {
            factors: Factors::OnDemand(on_demand_rows(method, options.reconcile)),
            estimates: Vec::new(),
            reconciliation: None,
            on_demand_reason,
            budget,
        },
        (Storage::Stored, Some(threshold)) => {
            sparse_transport(method, threshold, precision, budget, working, progress)?
        }
        (Storage::Stored, None) => {
            check_dense_budget(n, precision, working, budget)?;
            dense_transport(method, precision, budget, progress)
        }
    };
    if let Some(weights) = method.transfer_weights() {
        reconcile(&mut transport, options.reconcile, area, &weights, progress);
    }
    Ok(transport)
}

/// Every row of F in a dense matrix of `precision` entries (checked against the budget by the
/// caller).
fn dense_transport<'m>(
    method: &'m dyn FormFactorMethod,
    precision: solvers::Precision,
    budget: u64,
    progress: &dyn Progress,
) -> Transport<'m> {
    progress.begin("form factors", method.len() as u64);
    let update = |d: usize| progress.update(d as u64);
    let (factors, estimates) = match precision {
        solvers::Precision::F64 => {
            let (m, e) = form_factor::compute_dense(method, &update);
            (Factors::Dense(m), e)
        }
        solvers::Precision::F32 => {
            let (m, e) = form_factor::compute_dense(method, &update);
            (Factors::DenseF32(m), e)
        }
    };
    progress.end();
    Transport {
        factors,
        estimates,
        reconciliation: None,
        on_demand_reason: None,
        budget,
    }
}

/// Rows on demand, closed as stored rows are under `--reconcile closure` (a row-local
/// operation; the pairwise modes need both rows of a pair and do not apply).
fn on_demand_rows(method: &dyn FormFactorMethod, reconcile: Reconcile) -> OnDemandRows<'_> {
    match (reconcile, method.transfer_weights()) {
        (Reconcile::Closure, Some(w)) => OnDemandRows::new(method).with_closure(w.exact_columns),
        _ => OnDemandRows::new(method),
    }
}

/// CSR rows with entries below `threshold` dropped, computed in parallel within `budget`
/// bytes less the solver's `working` bytes.
///
/// # Errors
/// [`PipelineError::SparseOverBudget`] before the matrix would exceed the budget.
fn sparse_transport<'m>(
    method: &'m dyn FormFactorMethod,
    threshold: f64,
    precision: solvers::Precision,
    budget: u64,
    working: u64,
    progress: &dyn Progress,
) -> Result<Transport<'m>, PipelineError> {
    let n = method.len();
    progress.begin("form factors (sparse rows)", n as u64);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let estimates: Vec<std::sync::OnceLock<RowEstimate>> =
        (0..n).map(|_| std::sync::OnceLock::new()).collect();
    let room = usize::try_from(budget.saturating_sub(working)).unwrap_or(usize::MAX);
    let csr = CsrOperator::from_rows_within(n, threshold, precision, room, &|i, out| {
        let _ = estimates[i].set(method.row(i, out));
        let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
        if d % 64 == 0 {
            progress.update(d as u64);
        }
    });
    progress.end();
    let csr = csr?;
    Ok(Transport {
        factors: Factors::Sparse { csr, threshold },
        estimates: estimates
            .into_iter()
            .map(|e| e.into_inner().unwrap_or_default())
            .collect(),
        reconciliation: None,
        on_demand_reason: None,
        budget,
    })
}

/// What reconciliation may do to a row's sum: a row that saw through clear glass holds
/// transport factors (its sum is `1 +` what the panes passed on), so it is never closed nor
/// capped at one ([`solvers::RowKind::Transport`]).
pub(crate) fn row_kind(e: &crate::form_factor::RowEstimate) -> solvers::RowKind {
    if e.transport {
        solvers::RowKind::Transport
    } else {
        e.closed.into()
    }
}

/// Reconciles stored sampled rows as `mode` says (see [`solvers::reciprocity`]); rows on
/// demand are left as computed.
fn reconcile(
    transport: &mut Transport<'_>,
    mode: Reconcile,
    area: &[f64],
    weights: &solvers::TransferWeights,
    progress: &dyn Progress,
) {
    let closed: Vec<solvers::RowKind> = transport.estimates.iter().map(row_kind).collect();
    let exact = &weights.exact_columns;
    progress.begin("reconciling form factors", 1);
    transport.reconciliation = match (mode, &mut transport.factors) {
        (Reconcile::Off, _) | (_, Factors::OnDemand(_)) => None,
        (Reconcile::Closure, Factors::Dense(m)) => {
            let mut r = solvers::restore_row_closure(m, exact, &closed);
            r.deviation_after = solvers::reciprocity_deviation(m, area);
            Some(r)
        }
        (Reconcile::Closure, Factors::DenseF32(m)) => {
            let mut r = solvers::restore_row_closure(m, exact, &closed);
            r.deviation_after = solvers::reciprocity_deviation(m, area);
            Some(r)
        }
        (Reconcile::Closure, Factors::Sparse { csr, .. }) => {
            Some(solvers::restore_row_closure(csr, exact, &closed))
        }
        (Reconcile::Reciprocity, Factors::Dense(m)) => {
            Some(solvers::reconcile_dense(m, area, weights, &closed))
        }
        (Reconcile::Reciprocity, Factors::DenseF32(m)) => {
            Some(solvers::reconcile_dense(m, area, weights, &closed))
        }
        (Reconcile::Reciprocity, Factors::Sparse { csr, .. }) => {
            let (reconciled, report) = solvers::reconcile_csr(csr, area, weights, &closed);
            *csr = reconciled;
            Some(report)
        }
    };
    progress.end();
}

/// The first-shot stage's output: the direct light of the sources that are not emission (the
/// point lights) and the source term of the solve, `E + rho H_pt`.
pub struct FirstShot {
    /// None when no source has a first shot.
    pub direct: Option<crate::light::DirectLight>,
    pub source: Vec<Rgb>,
}

/// Light sources other than the emitting surfaces: their direct irradiance, reflected once,
/// joins the emission as the source term of the solve (the first shot; see
/// [`crate::light::LightSource::first_shot`]).
pub fn first_shot_stage(
    scene: &Scene,
    meshed: &Meshed,
    trace: &TraceMesh,
    options: &SolveOptions,
) -> FirstShot {
    let sources = crate::light::sources(scene, &meshed.mesh, &meshed.emission);
    let direct = crate::light::first_shot(
        &sources,
        &meshed.mesh,
        trace,
        options.light_samples,
        options.form_factor.seed,
    );
    let source = match &direct {
        None => meshed.emission.clone(),
        Some(d) => (0..meshed.len())
            .map(|i| {
                Rgb::from_fn(|c| {
                    meshed.emission[i][c] + meshed.reflectance[i][c] * d.irradiance[i][c]
                })
            })
            .collect(),
    };
    FirstShot { direct, source }
}

/// Runs `solver` on `problem`, showing progress in decades of the residual.
///
/// # Errors
/// [`PipelineError::Solve`] for singular or non-finite systems and divergence.
pub fn solve_stage(
    problem: &Problem<'_>,
    solver: &dyn Solver,
    tolerance: f64,
    progress: &dyn Progress,
) -> Result<Solution, PipelineError> {
    let mut observer = ProgressObserver {
        progress,
        tolerance,
    };
    progress.begin(
        &format!("solving with {} (decades of residual)", solver.name()),
        1000,
    );
    let solution = solver.solve_observed(problem, &mut observer);
    progress.end();
    Ok(solution?)
}

/// How the two faces of diffusing panes were coupled in [`solve_coupled`].
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct PaneCoupling {
    /// Solves run (outer iterations).
    pub iterations: usize,
    /// `max |B_k - B_(k-1)| / max |B_k|` over patches and channels, the last iteration's.
    pub last_change: f64,
    /// The contraction ratio of the last two changes (None before three solves).
    pub ratio: Option<f64>,
    /// Relative error of B left by stopping: `last_change * q / (1 - q)` with `q` the ratio
    /// (the remaining geometric tail), or `last_change` when it is at the solver's tolerance
    /// (the inner solves' own noise).
    pub estimated_error: f64,
    /// Whether the stopping rule was met within [`MAX_COUPLING_ITERATIONS`].
    pub converged: bool,
}

/// The cap of [`solve_coupled`]'s outer iterations.
pub const MAX_COUPLING_ITERATIONS: usize = 100;

/// Solves `B = S + rho F B` and, with diffusing panes ([`Meshed::pane_faces`]), the coupled
/// system `B_i = S_i + rho_i H_i + kt_i H_twin(i)` on both faces of each pane, `H = F B + H_pt`,
/// by an outer fixed-point iteration on the source term: `S^(k) = S + K P H^(k-1)` with `K P`
/// passing each face's irradiance on to its twin, and each `B^(k)` a full solve by `solve`
/// (the solver, or a factorisation reused). The iteration is the Neumann series of the
/// transmission coupling, contracting by the share of light a pane passes on that comes back
/// to it (< `max kt`); it stops when the change in B is below `tolerance` relative to B, or
/// when the geometric tail `change * q / (1 - q)` is ([`PaneCoupling`]). Without panes: one
/// solve of `shot.source`.
///
/// Returns the solution (its `residual` the true relative residual of the coupled system,
/// `max_c ||S(B) - (I - rho F) B||_2 / ||S(B)||_2`, iterations and history summed over the
/// solves, no solver power bookkeeping: the source changed under it), the final source term
/// `S(B)` (for post-processing), and the coupling's record.
///
/// # Errors
/// What `solve` or [`Problem::new`] return.
pub fn solve_coupled(
    operator: &dyn FormFactorOperator,
    meshed: &Meshed,
    shot: &FirstShot,
    tolerance: f64,
    mut solve: impl FnMut(&Problem<'_>) -> Result<Solution, PipelineError>,
) -> Result<(Solution, Vec<Rgb>, Option<PaneCoupling>), PipelineError> {
    if meshed.pane_faces.is_empty() {
        let problem = Problem::new(operator, &meshed.reflectance, &shot.source, &meshed.area)?;
        return Ok((solve(&problem)?, shot.source.clone(), None));
    }
    let direct = |i: u32| {
        shot.direct
            .as_ref()
            .map_or(Rgb::ZERO, |d| d.irradiance[i as usize])
    };
    let mut source = coupled_source(shot, &meshed.pane_faces, &direct);
    let mut fb = vec![Rgb::ZERO; meshed.len()];
    let mut previous: Option<Vec<Rgb>> = None;
    let mut changes: Vec<f64> = Vec::new();
    let (mut iterations, mut history, mut elapsed) = (0, Vec::new(), std::time::Duration::ZERO);
    let mut inner_converged = true;
    loop {
        let problem = Problem::new(operator, &meshed.reflectance, &source, &meshed.area)?;
        let mut solution = solve(&problem)?;
        iterations += solution.iterations;
        history.extend_from_slice(&solution.history);
        elapsed += solution.elapsed;
        inner_converged &= solution.converged;
        operator.apply(&solution.radiosity, &mut fb);
        let next = coupled_source(shot, &meshed.pane_faces, &|i| fb[i as usize] + direct(i));
        let change = previous
            .as_ref()
            .map(|p| relative_change(p, &solution.radiosity));
        changes.extend(change);
        let (record, done) = coupling_record(&changes, change, tolerance);
        if done || record.iterations >= MAX_COUPLING_ITERATIONS {
            let residual = coupled_residual(&next, &solution.radiosity, &meshed.reflectance, &fb);
            solution.iterations = iterations;
            solution.history = history;
            solution.elapsed = elapsed;
            solution.converged = inner_converged;
            return Ok((
                finish_coupled(solution, &record, residual),
                next,
                Some(record),
            ));
        }
        previous = Some(solution.radiosity);
        source = next;
    }
}

/// The coupled solve's solution: its note, the coupled residual (a true residual), converged
/// only if the coupling is, no solver power bookkeeping.
fn finish_coupled(mut solution: Solution, record: &PaneCoupling, residual: f64) -> Solution {
    solution.notes.push(format!(
        "diffusing glazing: the panes' two faces coupled by {} solves (last change {:.2e} of \
         max B, estimated error {:.2e}{}); residual of the coupled system {residual:.2e}",
        record.iterations,
        record.last_change,
        record.estimated_error,
        if record.converged {
            ""
        } else {
            ", NOT converged: at the cap"
        },
    ));
    solution.converged &= record.converged;
    solution.residual = residual;
    solution.residual_measure = solvers::ResidualMeasure::TrueResidual;
    solution.power = None;
    solution
}

/// `S + K P h`: the base source `shot.source` plus what each pane face passes on of its
/// twin's irradiance `h`.
fn coupled_source(
    shot: &FirstShot,
    faces: &[crate::glazing::PaneFaces],
    h: &dyn Fn(u32) -> Rgb,
) -> Vec<Rgb> {
    let mut out = shot.source.clone();
    for f in faces {
        out[f.back as usize] += f.kt * h(f.front);
        out[f.front as usize] += f.kt * h(f.back);
    }
    out
}

/// `max |a - b| / max |b|` over patches and channels (0 when b is 0).
fn relative_change(a: &[Rgb], b: &[Rgb]) -> f64 {
    let scale = b.iter().flat_map(|x| x.iter().copied()).fold(0.0, f64::max);
    let d = a
        .iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |c| (x[c] - y[c]).abs()))
        .fold(0.0, f64::max);
    if scale > 0.0 {
        d / scale
    } else {
        0.0
    }
}

/// The coupling's record after the changes so far (`change` the last, None after the first
/// solve) and whether it stops: the change at `tolerance`, or its geometric tail below it.
fn coupling_record(changes: &[f64], change: Option<f64>, tolerance: f64) -> (PaneCoupling, bool) {
    let k = changes.len();
    let ratio = (k >= 2 && changes[k - 2] > 0.0).then(|| changes[k - 1] / changes[k - 2]);
    let (done, estimated_error) = match (change, ratio) {
        (None, _) => (false, f64::INFINITY),
        (Some(c), _) if c <= tolerance => (true, c),
        (Some(c), Some(q)) if q < 1.0 => {
            let tail = c * q / (1.0 - q);
            (tail <= tolerance, tail)
        }
        (Some(c), _) => (false, c),
    };
    let record = PaneCoupling {
        iterations: k + 1,
        last_change: change.unwrap_or(0.0),
        ratio,
        estimated_error,
        converged: done,
    };
    (record, done)
}

/// The true relative residual of the coupled system at B: `max_c ||S(B) - B + rho F B||_2 /
/// ||S(B)||_2`, with `source = S(B)` and `fb = F B`.
fn coupled_residual(source: &[Rgb], b: &[Rgb], rho: &[Rgb], fb: &[Rgb]) -> f64 {
    (0..3)
        .map(|c| {
            let (mut r2, mut s2) = (0.0, 0.0);
            for i in 0..b.len() {
                let r = source[i][c] - b[i][c] + rho[i][c] * fb[i][c];
                r2 += r * r;
                s2 += source[i][c] * source[i][c];
            }
            if s2 > 0.0 {
                (r2 / s2).sqrt()
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max)
}

/// What makes a solved run produce nothing useful or less than it seems, in words for the
/// summary and the report: a scene with no light source (no emitting surface, no point light:
/// every radiosity is zero), a `--sparse-threshold` that dropped every form factor, and what
/// imprinting could not resolve cleanly
/// ([`crate::contacts::warnings`]). Empty when the run is meaningful.
pub fn lint(scene: &Scene, solved: &Solved) -> Vec<String> {
    let mut said = crate::contacts::warnings(scene, &solved.mesh.imprint);
    let emitted = solved.energy.emitted.iter().sum::<f64>();
    let lights = solved
        .direct
        .as_ref()
        .map_or(0.0, |d| d.radiated.iter().sum::<f64>());
    if solved.form_factors.dropped_all {
        said.push(
            "--sparse-threshold dropped every form factor: no light passes between patches, so \
             every value is the emission and the point sources' direct light alone (lower the \
             threshold)"
                .to_string(),
        );
    }
    said.extend(near_field_warnings(scene, solved));
    if emitted <= 0.0 && lights <= 0.0 {
        said.push(
            "the scene has no light source (no surface emits, no point light, luminaire or sun \
             above the horizon): every radiosity and irradiance is zero"
                .to_string(),
        );
    }
    said
}

/// Luminaires modelled as point sources (no `near_field`) with a luminous opening, lighting a
/// calculation point, or a patch centre with at least a tenth of their peak intensity, closer
/// than [`NEAR_FIELD_RULE`] opening sizes: there a
/// point source is off by more than about 1% (`radiosity bench --luminaires`: 1.4% at 5
/// sizes, 33% at 1), so the warning names the nearest receiver and suggests `near_field`.
fn near_field_warnings(scene: &Scene, solved: &Solved) -> Vec<String> {
    let mut out = Vec::new();
    for l in &scene.luminaires {
        let size = l.opening_m / scene.metres_per_unit;
        if l.near_field.is_some() || size <= 0.0 {
            continue;
        }
        // The nearest receiver the luminaire lights, in opening sizes: any calculation point
        // it lights, patches only where it sends at least a tenth of its peak intensity (the
        // top of a wall beside a downlight gets little light, and the error is a share of it).
        let peak = l.factor / l.area_scale * l.photometry.peak();
        let lit = |x: glam::DVec3, floor: f64| {
            let d = x - l.position;
            let r = d.length();
            (r > 0.0 && l.intensity(d / r) > floor).then_some(r / size)
        };
        let mut nearest: Option<(f64, String)> = None;
        let mut keep = |r: Option<f64>, what: &dyn Fn() -> String| {
            if let Some(r) = r {
                if r < NEAR_FIELD_RULE && nearest.as_ref().is_none_or(|n| r < n.0) {
                    nearest = Some((r, what()));
                }
            }
        };
        for c in &scene.calculations {
            for p in &c.points {
                let facing = (l.position - p.position).dot(p.normal) > 0.0 || c.two_sided;
                keep(lit(p.position, 0.0).filter(|_| facing), &|| {
                    format!("a point of calculation `{}`", c.name)
                });
            }
        }
        for p in &solved.mesh.patches {
            let facing = (l.position - p.centroid).dot(p.normal) > 0.0;
            keep(lit(p.centroid, 0.1 * peak).filter(|_| facing), &|| {
                format!("a patch of `{}`", scene.surfaces[p.surface.0 as usize].name)
            });
        }
        if let Some((r, what)) = nearest {
            out.push(format!(
                "luminaire `{}` lights {what} {r:.2} opening sizes away ({:.3} m opening): a \
                 point source is off by more than 1% closer than {NEAR_FIELD_RULE} sizes (33% at \
                 1 size); say \"near_field\": true for it",
                l.name, l.opening_m
            ));
        }
    }
    out
}

/// Receivers closer than this many opening sizes are in a luminaire's near field (the
/// five-times rule of photometry).
pub const NEAR_FIELD_RULE: f64 = 5.0;

/// How the chosen solver wants F held, and the working memory it needs beside F (bytes).
pub fn solver_storage(meshed: &Meshed, options: &SolveOptions) -> (Storage, u64) {
    let distinct = solvers::distinct_channels(&meshed.reflectance);
    let working = options.solver.working_bytes(meshed.len(), distinct) as u64;
    let storage = options.solver.build(&options.solver_options).storage();
    (storage, working)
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
    if let Some(hierarchy) = &options.hierarchy {
        return crate::hierarchy::solve_scene(scene, options, hierarchy, progress);
    }
    let t_all = Instant::now();
    let mut timings = Timings::default();
    let t = Instant::now();
    let meshed = mesh_stage(scene, options)?;
    timings.mesh = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let trace = meshed.trace();
    let emitters = crate::light::emitting_patches(&meshed.emission);
    let method = form_factor::make_method(&options.form_factor, &meshed.mesh, &trace, &emitters)?;
    let (storage, working) = solver_storage(&meshed, options);
    let transport = transport_stage(
        method.as_ref(),
        storage,
        working,
        &meshed.area,
        options,
        progress,
    )?;
    let solver = options.solver.build(&transport.solver_options(options));
    timings.form_factors = t.elapsed().as_secs_f64();

    let t = Instant::now();
    let mut shot = first_shot_stage(scene, &meshed, &trace, options);
    let tolerance = options.solver_options.tolerance;
    let (solution, source, coupling) =
        solve_coupled(&transport.factors, &meshed, &shot, tolerance, |problem| {
            solve_stage(problem, solver.as_ref(), tolerance, progress)
        })?;
    shot.source = source;
    timings.solve = t.elapsed().as_secs_f64();

    let post = post_process(&meshed, method.as_ref(), &transport, &shot, &solution);
    let solver_name = solver.name();
    // F and the method borrow the mesh, which the result takes.
    drop(transport);
    drop(method);
    let mut solved = assemble(meshed, post, shot, solution, solver_name);
    solved.pane_coupling = coupling;
    timings.total = t_all.elapsed().as_secs_f64();
    solved.timings = timings;
    Ok(solved)
}

/// A [`Solved`] from the stages' outputs (timings zero: the caller sets them).
pub fn assemble(
    meshed: Meshed,
    post: PostProcessed,
    shot: FirstShot,
    solution: Solution,
    solver_name: &'static str,
) -> Solved {
    Solved {
        radiosity: solution.radiosity.clone(),
        irradiance: post.irradiance,
        radiosity_std_error: post.radiosity_std_error,
        irradiance_std_error: post.irradiance_std_error,
        vertex_radiosity: meshed.mesh.vertex_average(&solution.radiosity),
        vertex_irradiance: post.vertex_irradiance,
        direct: shot.direct,
        form_factors: post.form_factors,
        solver_name,
        energy: post.energy,
        solution,
        timings: Timings::default(),
        pane_coupling: None,
        hierarchy: None,
        mesh: meshed.mesh,
        max_edge: meshed.max_edge,
        reflectance: meshed.reflectance,
        emission: meshed.emission,
    }
}

/// What post-processing derives from a solution.
pub struct PostProcessed {
    /// `H = F B + H_pt`, W/m².
    pub irradiance: Vec<Rgb>,
    pub vertex_irradiance: Vec<Rgb>,
    pub radiosity_std_error: Option<Vec<Rgb>>,
    pub irradiance_std_error: Option<Vec<Rgb>>,
    pub energy: EnergyBalance,
    pub form_factors: FormFactorSummary,
}

/// Irradiance, energy balance, the method's error model and the form-factor summary of a
/// solution.
pub fn post_process(
    meshed: &Meshed,
    method: &dyn FormFactorMethod,
    transport: &Transport<'_>,
    shot: &FirstShot,
    solution: &Solution,
) -> PostProcessed {
    let rows = transport.factors.rows();
    let b = &solution.radiosity;
    let (mut irradiance, mut energy, row_sums) = match solution.power {
        // Rows on demand are expensive: use the solver's own bookkeeping when it kept one.
        Some(power) if !rows.is_stored() => {
            let h = implied_irradiance(rows, b, &meshed.reflectance, &shot.source);
            let e = EnergyBalance {
                emitted: total_power(&meshed.area, &meshed.emission, |_| Rgb::splat(1.0)),
                absorbed: power.absorbed,
                escaped: power.escaped,
                reflected: total_power(&meshed.area, &h, |i| meshed.reflectance[i]),
                unshot: power.unshot,
                ..EnergyBalance::default()
            };
            (h, e, None)
        }
        _ => {
            let (h, sums) = gather_irradiance(rows, b);
            let e = energy_balance(meshed, b, &h, &sums);
            (h, e, Some(sums))
        }
    };
    if let Some(d) = &shot.direct {
        add_first_shot(meshed, d, &mut irradiance, &mut energy);
    }
    add_transmitted(&meshed.area, b, &transport.estimates, &mut energy);
    energy.transmitted += energy.diffusely_transmitted;
    let (radiosity_std_error, irradiance_std_error) = std_errors(meshed, method, rows, b, shot);
    PostProcessed {
        vertex_irradiance: meshed.mesh.vertex_average(&irradiance),
        irradiance,
        radiosity_std_error,
        irradiance_std_error,
        energy,
        form_factors: summarize(method, transport, row_sums.as_deref()),
    }
}

/// The method's standard errors of B and of H where it samples and F is stored: the gather's
/// error of H (reflectance 1, so black receivers state theirs too) with the first shot's in
/// quadrature, and B's, rho times the gather's.
#[allow(clippy::type_complexity)]
fn std_errors(
    meshed: &Meshed,
    method: &dyn FormFactorMethod,
    rows: &dyn FormFactorRows,
    b: &[Rgb],
    shot: &FirstShot,
) -> (Option<Vec<Rgb>>, Option<Vec<Rgb>>) {
    if !rows.is_stored() {
        return (None, None);
    }
    let Some(gather) = method.radiosity_std_error(rows, b, &vec![Rgb::splat(1.0); b.len()]) else {
        return (None, None);
    };
    let radiosity = gather
        .iter()
        .zip(&meshed.reflectance)
        .map(|(s, r)| Rgb::from_fn(|c| r[c] * s[c]))
        .collect();
    let irradiance = match &shot.direct {
        Some(d) => gather
            .iter()
            .zip(&d.std_error)
            .map(|(a, b)| Rgb::from_fn(|c| a[c].hypot(b[c])))
            .collect(),
        None => gather,
    };
    (Some(radiosity), Some(irradiance))
}

/// `H = F B + H_pt`: the first shot's power arrives, a `(1 - rho)` share is absorbed at once
/// and the rest is reflected (already inside B).
pub(crate) fn add_first_shot(
    meshed: &Meshed,
    direct: &crate::light::DirectLight,
    irradiance: &mut [Rgb],
    energy: &mut EnergyBalance,
) {
    for (i, total) in irradiance.iter_mut().enumerate() {
        let (a, rho, kt) = (
            meshed.area[i],
            meshed.reflectance[i],
            meshed.panes[i].diffuse_kt(),
        );
        for c in 0..3 {
            let h = direct.irradiance[i][c];
            total[c] += h;
            energy.absorbed[c] += a * (1.0 - rho[c] - kt[c]) * h;
            energy.reflected[c] += a * rho[c] * h;
            energy.diffusely_transmitted[c] += a * kt[c] * h;
        }
    }
    energy.point_lights = direct.incident;
    energy.direct_transmitted = direct.transmitted;
}

/// What clear panes passed on ([`EnergyBalance::transmitted`]): the rows' `sum_i A_i B_i t_i`
/// (over the rows with an estimate) moves from absorbed to escaped, the first shot's
/// (already in `direct_transmitted`) from absorbed alone. Nothing changes without glass.
fn add_transmitted(
    area: &[f64],
    b: &[Rgb],
    estimates: &[form_factor::RowEstimate],
    energy: &mut EnergyBalance,
) {
    let rows: Rgb = Rgb::from_fn(|c| {
        estimates
            .iter()
            .enumerate()
            .filter(|(_, e)| e.transmitted > 0.0)
            .map(|(i, e)| area[i] * b[i][c] * e.transmitted)
            .sum()
    });
    if rows.is_black() && energy.direct_transmitted.is_black() {
        return;
    }
    let clear = rows + energy.direct_transmitted;
    energy.transmitted += clear;
    energy.absorbed -= clear;
    energy.escaped += rows;
}

/// `sum_i A_i w_i x_i` per channel, in patch order.
fn total_power(area: &[f64], x: &[Rgb], w: impl Fn(usize) -> Rgb) -> Rgb {
    Rgb::from_fn(|c| (0..area.len()).map(|i| area[i] * w(i)[c] * x[i][c]).sum())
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

/// `H_i = sum_j F_ij B_j` and the row sums of F, each stored dense row read once (CSR and rows
/// on demand through the operator's own gather and row sum).
fn gather_irradiance(rows: &dyn FormFactorRows, b: &[Rgb]) -> (Vec<Rgb>, Vec<f64>) {
    use rayon::prelude::*;
    (0..b.len())
        .into_par_iter()
        .map_init(Vec::new, |buffer, i| {
            if rows.dense().is_some() {
                let row = rows.row_view(i, buffer);
                (row.dot(b), row.sum())
            } else {
                (rows.gather(i, b), rows.row_sum(i))
            }
        })
        .unzip()
}

/// Irradiance implied by a solution of `B = S + rho H`: `(B_i - S_i) / rho_i` where
/// `rho_i > 0`, and the gather `sum_j F_ij B_j` from the patch's row for channels with
/// `rho_i = 0`, where B carries no trace of it.
fn implied_irradiance(rows: &dyn FormFactorRows, b: &[Rgb], rho: &[Rgb], s: &[Rgb]) -> Vec<Rgb> {
    use rayon::prelude::*;
    (0..b.len())
        .into_par_iter()
        .map(|i| {
            let mut h = Rgb::ZERO;
            let mut gather = None;
            for c in 0..3 {
                if rho[i][c] > 0.0 {
                    h[c] = ((b[i][c] - s[i][c]) / rho[i][c]).max(0.0);
                } else {
                    h[c] = gather.get_or_insert_with(|| rows.gather(i, b))[c];
                }
            }
            h
        })
        .collect()
}

pub(crate) fn energy_balance(
    meshed: &Meshed,
    b: &[Rgb],
    h: &[Rgb],
    row_sums: &[f64],
) -> EnergyBalance {
    let (area, rho, e) = (&meshed.area, &meshed.reflectance, &meshed.emission);
    let mut out = EnergyBalance::default();
    for i in 0..area.len() {
        let kt = meshed.panes[i].diffuse_kt();
        for c in 0..3 {
            out.emitted[c] += area[i] * e[i][c];
            out.absorbed[c] += area[i] * (1.0 - rho[i][c] - kt[c]) * h[i][c];
            out.diffusely_transmitted[c] += area[i] * kt[c] * h[i][c];
            out.reflected[c] += area[i] * rho[i][c] * h[i][c];
            out.escaped[c] += area[i] * b[i][c] * (1.0 - row_sums[i]);
        }
    }
    out
}

fn summarize(
    method: &dyn FormFactorMethod,
    transport: &Transport<'_>,
    row_sums: Option<&[f64]>,
) -> FormFactorSummary {
    // Rows on demand: the estimates of the rows the solver asked for.
    let asked: Option<Vec<RowEstimate>> = match &transport.factors {
        Factors::OnDemand(rows) => Some(rows.estimates().into_iter().flatten().collect()),
        _ => None,
    };
    let estimates = asked.as_deref().unwrap_or(&transport.estimates);
    let asked_sums: Option<Vec<f64>> = asked
        .as_ref()
        .filter(|a| !a.is_empty())
        .map(|a| a.iter().map(|e| e.row_sum).collect());
    let row_sums = row_sums.or(asked_sums.as_deref());
    let n = row_sums.map_or(1, |s| s.len().max(1)) as f64;
    FormFactorSummary {
        method: method.name(),
        rays_per_patch: method.rays_per_patch(),
        max_entry_error: (!estimates.is_empty())
            .then(|| estimates.iter().map(|e| e.error).fold(0.0, f64::max)),
        row_sum_min: row_sums.map(|s| s.iter().copied().fold(f64::INFINITY, f64::min)),
        row_sum_mean: row_sums.map(|s| s.iter().sum::<f64>() / n),
        row_sum_max: row_sums.map(|s| s.iter().copied().fold(0.0, f64::max)),
        rows_estimated: row_sums.map_or(0, |s| s.len()),
        exact_emitters: method.exact_emitter_entries(),
        storage: match &transport.on_demand_reason {
            Some(reason) => format!("{} ({reason})", transport.factors.description()),
            None => transport.factors.description(),
        },
        bytes: transport.factors.bytes(),
        precision: transport.factors.precision(),
        reconciliation: transport.reconciliation,
        dropped_all: matches!(&transport.factors,
            Factors::Sparse { csr, .. } if csr.nnz() == 0 && csr.dropped() > 0),
    }
}
