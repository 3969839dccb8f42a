//! Jacobi iteration (gathering): every patch gathers from the previous iterate.
//!
//! `B_i <- (E_i + rho_i sum_{j != i} F_ij B_j) / (1 - rho_i F_ii)` for all i at once (Cohen &
//! Wallace 1993, ch. 5); the error contracts by about `rho F`'s spectral radius per sweep, so
//! `ln(10) / -ln(rho)` sweeps per decade in a closed enclosure of uniform reflectance (229 at
//! rho = 0.99). Rows are processed in parallel, each row's dot product sequential: the same bits
//! for any thread count. Each sweep reads every row once for all three channels, and measures
//! the exact residual of the iterate it starts from (`r = B_new - B` before the diagonal
//! correction); the solver returns that iterate, so the reported residual is the true one of
//! the returned vector, at the price of one sweep.
//!
//! | parameter | meaning | default | effect |
//! |---|---|---|---|
//! | `tolerance` | stop when `max_c ||r_c|| / ||E_c|| <= tolerance` | 1e-6 | error ~ tolerance * kappa |
//! | `max_iterations` | sweep cap | 10 000 | time; `converged = false` at the cap |
//! | `stagnation_window` | sweeps without a new smallest residual before giving up | 100 | |

use std::time::Instant;

use rayon::prelude::*;

use crate::problem::{Observer, Problem, Solution, SolveError, Solver};
use crate::util::Verdict;
use crate::util::{channel_norms, check_operator_finite, check_tolerance, relative, Monitor};
use crate::Rgb;

/// Parallel Jacobi sweeps with a relative-residual stopping rule.
#[derive(Clone, Copy, Debug)]
pub struct JacobiSolver {
    /// Relative residual to reach.
    pub tolerance: f64,
    /// Sweep cap.
    pub max_iterations: usize,
    /// Sweeps without a new smallest residual before reporting stagnation.
    pub stagnation_window: usize,
}

impl Default for JacobiSolver {
    fn default() -> Self {
        JacobiSolver {
            tolerance: 1e-6,
            max_iterations: 10_000,
            stagnation_window: 100,
        }
    }
}

impl Solver for JacobiSolver {
    fn name(&self) -> &'static str {
        "jacobi"
    }

    fn solve_observed(
        &self,
        problem: &Problem<'_>,
        observer: &mut dyn Observer,
    ) -> Result<Solution, SolveError> {
        let start = Instant::now();
        check_tolerance(self.tolerance)?;
        check_operator_finite(problem)?;
        let n = problem.len();
        let op = problem.operator;
        let e_norm = channel_norms(problem.emission);
        let diag: Vec<f64> = (0..n).into_par_iter().map(|i| op.diagonal(i)).collect();
        let mut b: Vec<Rgb> = problem.emission.to_vec();
        let mut monitor = Monitor::new(
            self.tolerance,
            self.max_iterations,
            self.stagnation_window,
            observer,
        );
        let mut k = 0;
        let mut fb = vec![Rgb::ZERO; n];
        let verdict = loop {
            // One pass: the residual of b and the next iterate.
            op.apply(&b, &mut fb);
            let sweep: Vec<(Rgb, Rgb)> = (0..n)
                .into_par_iter()
                .map(|i| {
                    let s = fb[i];
                    let rho = problem.reflectance[i];
                    let e = problem.emission[i];
                    let mut r = Rgb::ZERO;
                    let mut next = Rgb::ZERO;
                    for c in 0..3 {
                        r[c] = e[c] - b[i][c] + rho[c] * s[c];
                        next[c] =
                            (e[c] + rho[c] * (s[c] - diag[i] * b[i][c])) / (1.0 - rho[c] * diag[i]);
                    }
                    (r, next)
                })
                .collect();
            let r: Vec<Rgb> = sweep.iter().map(|x| x.0).collect();
            let residual = relative(channel_norms(&r), e_norm);
            let verdict = monitor.record(k, residual)?;
            if verdict != Verdict::Continue {
                break verdict;
            }
            for (bi, x) in b.iter_mut().zip(&sweep) {
                *bi = x.1;
            }
            k += 1;
        };
        Ok(monitor.into_solution(
            verdict,
            k,
            b,
            format!("jacobi: {k} sweeps (+1 to measure the final residual)"),
            start,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bench::uniform_enclosure;

    #[test]
    fn residual_contracts_at_the_theoretical_rate_on_a_uniform_enclosure() {
        // Equal areas, F_ij = 1/n: the error is the constant mode, contracted per sweep by
        // rho (1 - 1/n) / (1 - rho / n) (the diagonal term is solved for).
        let n = 50;
        let area = vec![1.0; n];
        let f = uniform_enclosure(&area);
        for rho in [0.5, 0.9, 0.99] {
            let r = vec![Rgb::splat(rho); n];
            let e = vec![Rgb::splat(1.0); n];
            let p = Problem::new(&f, &r, &e, &area).expect("problem");
            let s = JacobiSolver::default().solve(&p).expect("jacobi");
            let rate = rho * (1.0 - 1.0 / n as f64) / (1.0 - rho / n as f64);
            for w in s.history.windows(2).take(20) {
                let ratio = w[1] / w[0];
                assert!(
                    (ratio - rate).abs() < 1e-9,
                    "rho = {rho}: contraction {ratio} vs theory {rate}"
                );
            }
            assert!(s.converged);
        }
    }
}
