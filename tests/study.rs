//! The quick convergence study (`radiosity study --quick`): every output is written and parses,
//! and the fitted orders fall in the bands the theory gives (see `radiosity::study`). Results
//! are the same bits for any thread count (seeded per patch), so the measured orders are fixed
//! numbers; the bands leave room for a changed seed or a changed method default.

use std::sync::OnceLock;

use radiosity::study::{self, CaseId, Fit, Run, Study, StudyOptions, ERROR_FLOOR};

use crate::common;

fn quick() -> &'static Study {
    static STUDY: OnceLock<Study> = OnceLock::new();
    STUDY.get_or_init(|| {
        study::run_study(
            &StudyOptions {
                cases: Vec::new(),
                quick: true,
            },
            &mut |_| {},
        )
        .unwrap_or_else(|e| panic!("the quick study failed: {e}"))
    })
}

fn runs<'a>(s: &'a Study, case: CaseId, method: &str) -> Vec<&'a Run> {
    s.runs
        .iter()
        .filter(|r| r.case == case && r.method == method)
        .collect()
}

fn fit<'a>(s: &'a Study, case: CaseId, method: &str, metric: &str, against: &str) -> &'a Fit {
    s.fit(case, method, "gauss-seidel", metric, against)
        .unwrap_or_else(|| panic!("no fit of {metric} against {against} for {case} {method}"))
}

fn assert_band(f: &Fit, lo: f64, hi: f64) {
    assert!(
        !f.at_floor && f.slope >= lo && f.slope <= hi,
        "{} {} ({}): order of {} against {} is {:.3} (r2 {:.3}, {} points, floor {}), expected in [{lo}, {hi}]",
        f.case,
        f.method,
        f.solver,
        f.metric,
        f.against,
        f.slope,
        f.r2,
        f.points,
        f.at_floor
    );
}

#[test]
fn every_output_file_is_written_and_parses() {
    let s = quick();
    let dir = common::tempdir();
    let written = study::write_outputs(s, dir.path()).expect("writing the study");
    let names: Vec<String> = written
        .iter()
        .map(|p| {
            p.file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    for want in ["study.json", "study.csv", "study.md"] {
        assert!(
            names.iter().any(|n| n == want),
            "{want} missing from {names:?}"
        );
    }
    for case in CaseId::ALL {
        for against in ["patches", "time"] {
            let want = format!("{case}-error-vs-{against}.svg");
            assert!(names.contains(&want), "{want} missing from {names:?}");
        }
    }

    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("study.json")).expect("reading study.json"),
    )
    .expect("study.json parses");
    let runs = json["runs"].as_array().expect("study.json has runs");
    assert_eq!(runs.len(), s.runs.len());
    assert!(runs.iter().all(|r| r["patch_rms"].as_f64().is_some()));
    assert_eq!(json["fits"].as_array().map(|f| f.len()), Some(s.fits.len()));

    let csv = std::fs::read_to_string(dir.path().join("study.csv")).expect("reading study.csv");
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .unwrap_or_else(|| panic!("column {name} missing from {header:?}"))
    };
    let (c_case, c_err) = (col("case"), col("patch_rms"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), s.runs.len());
    for (row, run) in rows.iter().zip(&s.runs) {
        assert_eq!(row.len(), header.len(), "row {row:?}");
        assert_eq!(row[c_case], run.case.name());
        let e: f64 = row[c_err].parse().expect("patch_rms is a number");
        assert!(
            (e - run.patch_rms).abs() <= 1e-5 * run.patch_rms.abs() + 1e-300,
            "{e} vs {}",
            run.patch_rms
        );
    }

    let md = std::fs::read_to_string(dir.path().join("study.md")).expect("reading study.md");
    for case in CaseId::ALL {
        assert!(md.contains(&format!("### {case}:")), "no table for {case}");
    }
    assert_eq!(md, study::to_markdown(s));

    for name in names.iter().filter(|n| n.ends_with(".svg")) {
        let svg = std::fs::read_to_string(dir.path().join(name)).expect("reading a plot");
        assert!(
            svg.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\"")
                && svg.trim_end().ends_with("</svg>"),
            "{name} is not an SVG document"
        );
        assert_eq!(svg.matches("<svg").count(), svg.matches("</svg>").count());
        assert!(svg.contains("<polyline"), "{name} has no lines");
        assert!(
            !svg.contains("NaN") && !svg.contains("inf"),
            "{name} has non-finite coordinates"
        );
    }
}

/// Exact-kernel methods are exact per patch on single-bounce unoccluded plates (the patch
/// value is the patch average); per vertex they converge as O(h) = O(N^-1/2) (one-sided
/// averages at the boundary and, for the perpendicular plates, at the singular edge).
#[test]
fn exact_kernels_are_exact_per_patch_and_first_order_per_vertex() {
    let s = quick();
    for case in [CaseId::Parallel, CaseId::Perpendicular] {
        for method in ["analytic", "mc-exact-1024"] {
            for r in runs(s, case, method) {
                assert!(
                    r.patch_max <= ERROR_FLOOR,
                    "{case} {method} level {}: patch max error {:.3e}",
                    r.level,
                    r.patch_max
                );
            }
            assert_band(fit(s, case, method, "vertex_rms", "patches"), -0.85, -0.4);
        }
    }
    // Parallel plates: the largest vertex error is at the corners, O(h).
    assert_band(
        fit(s, CaseId::Parallel, "analytic", "vertex_max", "patches"),
        -0.6,
        -0.35,
    );
}

/// The hemicube samples the kernel at the patch centroid: against patch averages its error
/// is the midpoint rule's, O(h^2) = O(N^-1), once receivers are out of the near field (where
/// the exact polygon factor is used, hence the small errors on the coarse meshes) and while
/// the pixels resolve the emitter (at 64 pixels the error stalls: reported in the table).
#[test]
fn hemicube_patch_error_is_second_order_on_the_finest_meshes() {
    let s = quick();
    {
        let method = "hemicube-256";
        let mut rs = runs(s, CaseId::Parallel, method);
        rs.retain(|r| r.solver == "gauss-seidel");
        rs.sort_by_key(|r| r.measured_patches);
        let [.., a, b] = rs.as_slice() else {
            panic!("too few hemicube runs: {}", rs.len())
        };
        let order = (b.patch_rms / a.patch_rms).ln()
            / (b.measured_patches as f64 / a.measured_patches as f64).ln();
        assert!(
            (-1.2..=-0.8).contains(&order),
            "{method}: local order {order:.3} between N = {} ({:.3e}) and N = {} ({:.3e})",
            a.measured_patches,
            a.patch_rms,
            b.measured_patches,
            b.patch_rms
        );
    }
}

/// Pure ray casting: error ~ rays^-1/2 at a fixed mesh, and no convergence in the mesh (every
/// patch keeps its rays, so its noise stays): the stall is reported, not hidden.
#[test]
fn monte_carlo_converges_in_rays_and_stalls_in_the_mesh() {
    let s = quick();
    for case in [CaseId::Parallel, CaseId::Perpendicular, CaseId::Occluded] {
        for f in s.fits.iter().filter(|f| {
            f.case == case
                && f.against == "rays"
                && f.metric == "patch_rms"
                && f.method == "mc-pure"
                && f.level >= Some(4)
        }) {
            assert_band(f, -0.65, -0.35);
        }
        for rays in [256, 1024, 4096] {
            let m = format!("mc-pure-{rays}");
            assert_band(fit(s, case, &m, "patch_rms", "patches"), -0.4, 0.3);
        }
    }
}

/// The smooth sphere's answer is approached as O(N^-1) by the exact kernel (the facets'
/// F_ij -> A_j / A as the tessellation refines).
#[test]
fn sphere_converges_to_the_smooth_answer() {
    let s = quick();
    assert_band(
        fit(s, CaseId::Sphere, "analytic", "patch_rms", "patches"),
        -1.3,
        -0.8,
    );
}

/// Occlusion: the exact kernel times 16 shadow rays converges, at a lower order than the
/// unoccluded plates (partially blocked pairs carry visibility noise).
#[test]
fn occluded_plates_converge() {
    let s = quick();
    assert_band(
        fit(s, CaseId::Occluded, "analytic", "patch_rms", "patches"),
        -1.2,
        -0.3,
    );
    assert_band(
        fit(s, CaseId::Occluded, "analytic", "vertex_rms", "patches"),
        -1.2,
        -0.4,
    );
}

/// The cube with rho up to 0.999: exact closure (analytic kernel; pure ray casting in a
/// watertight box) gives B = E / (1 - rho) with every solver; the hemicube's row sums are
/// not 1, and 1 / (1 - rho) = 1000 amplifies that (reported in the table).
#[test]
fn the_closed_cube_is_uniform_with_every_solver() {
    let s = quick();
    for method in ["analytic", "mc-pure-1024"] {
        let rs = runs(s, CaseId::Cube, method);
        let solvers: Vec<&str> = rs.iter().map(|r| r.solver).collect();
        for want in ["gauss-seidel", "lu", "shooting", "krylov"] {
            assert!(
                solvers.contains(&want),
                "{method}: no {want} run in {solvers:?}"
            );
        }
        for r in rs {
            assert!(
                r.converged && r.patch_max < 1e-6,
                "cube {method} {} level {}: patch max error {:.3e}, converged {}",
                r.solver,
                r.level,
                r.patch_max,
                r.converged
            );
        }
    }
}

/// Solvers agree on every run of the same matrix.
#[test]
fn solvers_agree_on_every_run() {
    let s = quick();
    for r in s.runs.iter().filter(|r| r.solver == "lu") {
        let gs = s
            .runs
            .iter()
            .find(|g| {
                g.case == r.case
                    && g.level == r.level
                    && g.method == r.method
                    && g.solver == "gauss-seidel"
            })
            .expect("a Gauss-Seidel run beside every LU run");
        assert!(
            (gs.patch_max - r.patch_max).abs() <= 1e-6 * (1.0 + r.patch_max),
            "{} {} level {}: LU {:.6e} vs Gauss-Seidel {:.6e}",
            r.case,
            r.method,
            r.level,
            r.patch_max,
            gs.patch_max
        );
    }
}
