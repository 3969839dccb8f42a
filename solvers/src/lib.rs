//! Linear solvers for the radiosity equation `(I - diag(rho) F) B = E`, per RGB channel.
//!
//! Knows nothing of geometry: a problem is a [`FormFactorOperator`] (dense rows, sparse rows or
//! rows computed on demand), per-patch reflectance, emission and area. Every solver sits behind
//! the one [`Solver`] trait and returns a [`Solution`] that states its own error (final
//! relative residual and its history); running into the iteration cap is a result
//! (`converged: false`), not an error.
//!
//! Key design decision: the operator is row access, not a stored matrix (as faer's `LinOp`),
//! so progressive shooting runs in O(n) memory on rows computed on demand, while dense
//! solvers ask the operator for its stored matrix when it has one.

mod operator;
mod problem;

pub use operator::{DenseMatrix, FormFactorOperator};
pub use problem::{
    Control, NoObserver, Observer, Problem, ProblemError, Solution, SolveError, Solver,
};
