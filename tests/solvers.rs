//! See tests.rs. Solvers through the library's re-export: every `--solver` name solves the
//! six-face cube (opposite faces F = 0.199825, Howell's catalog C-11; adjacent faces share
//! the rest of the closed row), whose answer is `B = E / (1 - rho)` for uniform emission.

use radiosity::solvers::{bench_solvers, DenseMatrix, Problem, Rgb, SolverKind, SolverOptions};

fn cube() -> DenseMatrix {
    let opposite = 0.199825;
    let adjacent = (1.0 - opposite) / 4.0;
    let pair = [1, 0, 3, 2, 5, 4];
    let mut f = DenseMatrix::zeros(6);
    for (i, &partner) in pair.iter().enumerate() {
        for j in 0..6 {
            f.row_mut(i)[j] = if i == j {
                0.0
            } else if partner == j {
                opposite
            } else {
                adjacent
            };
        }
    }
    f
}

#[test]
fn every_solver_name_solves_the_closed_cube() {
    let f = cube();
    let rho = vec![Rgb::new(0.9, 0.5, 0.0); 6];
    let e = vec![Rgb::new(1.0, 2.0, 3.0); 6];
    let area = vec![1.0; 6];
    let p = Problem::new(&f, &rho, &e, &area).expect("problem");
    for name in ["lu", "jacobi", "gauss-seidel", "shooting", "krylov"] {
        let kind: SolverKind = name.parse().expect("solver name");
        let s = kind
            .build(&SolverOptions {
                tolerance: 1e-13,
                ..SolverOptions::default()
            })
            .solve(&p)
            .expect("solve");
        for b in &s.radiosity {
            let want = [10.0, 4.0, 3.0];
            for c in 0..3 {
                assert!(
                    (b[c] - want[c]).abs() <= 1e-10 * want[c],
                    "{name}: channel {c}: {} vs {}",
                    b[c],
                    want[c]
                );
            }
        }
        assert!(s.converged, "{name}: {:?}", s.notes);
    }
    let rows = bench_solvers(&p, &SolverKind::ALL, 1e-6);
    assert_eq!(rows.len(), 5);
    // Shooting's tolerance bounds the unshot power fraction (summed over channels), not the
    // per-channel residual; here that leaves the residual within 10x of it.
    for r in &rows {
        let limit = if r.solver == SolverKind::Shooting {
            1e-5
        } else {
            1e-6
        };
        assert!(r.converged && r.residual <= limit, "{r:?}");
    }
}
