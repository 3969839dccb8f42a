//! Surface-to-surface view factors, for users who need the factors themselves.
//!
//! `F_AB = sum_{i in A} A_i sum_{j in B} F_ij / A_A`: the patch factors of any
//! [`FormFactorMethod`](crate::form_factor::FormFactorMethod) aggregated over the patches of each surface. Reported with their own
//! evidence: closure (row sums; 1 in a closed scene) and the largest relative reciprocity error
//! `|A_A F_AB - A_B F_BA| / max(A_A F_AB, A_B F_BA)`.

use serde::Serialize;

use crate::form_factor::{self, FormFactorParams};
use crate::pipeline::{self, NoProgress, PipelineError, Progress, SolveOptions};
use crate::scene::Scene;
use crate::trace::TraceMesh;
use solvers::Storage;

/// Surface-to-surface view factors and their checks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewFactors {
    pub surfaces: Vec<String>,
    /// Surface areas, scene units².
    pub areas: Vec<f64>,
    /// `matrix[a][b] = F_AB`.
    pub matrix: Vec<Vec<f64>>,
    pub method: String,
    /// `closure[a] = sum_b F_AB`.
    pub closure: Vec<f64>,
    /// Largest relative reciprocity error over surface pairs with a non-zero factor.
    pub reciprocity_max_error: f64,
    /// Patches the surfaces were meshed into.
    pub patches: usize,
    /// Largest per-entry error estimate of the patch factors (see `RowEstimate::error`).
    pub max_patch_entry_error: f64,
    /// Seconds spent computing the factors.
    pub time_s: f64,
    /// What making a sampling method's patch factors reciprocal and closed did before the
    /// surface sums (None: used as computed); `reciprocity_max_error` and `closure` above are
    /// of the reconciled factors.
    pub reconciliation: Option<solvers::Reconciliation>,
}

/// Computes the view factors between the surfaces of `scene`.
///
/// Patches are made at `options.max_edge`, else the scene's `meshing.max_edge`; with neither,
/// a method exact for whole polygons ([`form_factor::FormFactorKind::exact_for_whole_polygons`])
/// takes every polygon whole, and other methods the pipeline's default.
///
/// # Errors
/// [`PipelineError`] from meshing or the memory budget.
pub fn view_factors(
    scene: &Scene,
    options: &SolveOptions,
    params: &FormFactorParams,
    progress: &dyn Progress,
) -> Result<ViewFactors, PipelineError> {
    let options = SolveOptions {
        max_edge: options.max_edge.or(scene.max_edge).or_else(|| {
            params
                .kind
                .exact_for_whole_polygons()
                .then_some(f64::INFINITY)
        }),
        // Surface factors sum every patch entry: none may be dropped.
        sparse_threshold: None,
        ..options.clone()
    };
    let meshed = pipeline::mesh_stage(scene, &options)?;
    let (mesh, n) = (&meshed.mesh, meshed.len());
    let t = std::time::Instant::now();
    // Geometric view factors: glass is opaque here, but a diffusing pane and its back side
    // are each seen from their own side.
    let trace = TraceMesh::with_panes(mesh, crate::glazing::one_sided_panes(scene, mesh));
    // Pure geometry: no emitters, so no entry is treated apart.
    let method = form_factor::make_method(params, mesh, &trace, &[])?;
    let transport = pipeline::transport_stage(
        method.as_ref(),
        Storage::Stored,
        0,
        &meshed.area,
        &options,
        progress,
    )?;
    let f = transport.factors.rows();
    let estimates = &transport.estimates;
    let time_s = t.elapsed().as_secs_f64();
    let mut row = vec![0.0; n];

    let s = scene.surfaces.len();
    let mut areas = vec![0.0; s];
    let mut power = vec![vec![0.0; s]; s];
    for (i, p) in mesh.patches.iter().enumerate() {
        let a = p.surface.0 as usize;
        areas[a] += p.area;
        f.row_into(i, &mut row);
        for (j, q) in mesh.patches.iter().enumerate() {
            if row[j] != 0.0 {
                power[a][q.surface.0 as usize] += p.area * row[j];
            }
        }
    }
    let matrix: Vec<Vec<f64>> = (0..s)
        .map(|a| (0..s).map(|b| power[a][b] / areas[a]).collect())
        .collect();
    let closure = matrix.iter().map(|r| r.iter().sum()).collect();
    let mut reciprocity_max_error: f64 = 0.0;
    for (a, row) in power.iter().enumerate() {
        for (b, &x) in row.iter().enumerate().skip(a + 1) {
            let y = power[b][a];
            let m = x.max(y);
            if m > 0.0 {
                reciprocity_max_error = reciprocity_max_error.max((x - y).abs() / m);
            }
        }
    }
    Ok(ViewFactors {
        surfaces: scene.surfaces.iter().map(|s| s.name.clone()).collect(),
        areas,
        matrix,
        method: method.name().to_string(),
        closure,
        reciprocity_max_error,
        patches: n,
        max_patch_entry_error: estimates.iter().map(|e| e.error).fold(0.0, f64::max),
        reconciliation: transport.reconciliation,
        time_s,
    })
}

/// [`view_factors`] without progress.
///
/// # Errors
/// As [`view_factors`].
pub fn view_factors_quiet(
    scene: &Scene,
    options: &SolveOptions,
    params: &FormFactorParams,
) -> Result<ViewFactors, PipelineError> {
    view_factors(scene, options, params, &NoProgress)
}

impl ViewFactors {
    /// The matrix as CSV: a header of surface names, then one row per surface.
    pub fn to_csv(&self) -> String {
        let quote = |s: &str| format!("\"{}\"", s.replace('"', "\"\""));
        let mut out = String::from("from\\to");
        for name in &self.surfaces {
            out.push(',');
            out.push_str(&quote(name));
        }
        out.push_str(",closure\n");
        for (a, row) in self.matrix.iter().enumerate() {
            out.push_str(&quote(&self.surfaces[a]));
            for v in row {
                out.push_str(&format!(",{v:.12e}"));
            }
            out.push_str(&format!(",{:.12e}\n", self.closure[a]));
        }
        out
    }
}
