//! The form-factor matrix F as a linear operator, with optional row access.
//!
//! Every solver sees F through [`FormFactorOperator`]: `y = F x` per channel, and the diagonal.
//! Operators that have rows (a stored dense matrix, CSR, rows computed on demand) implement
//! [`FormFactorRows`] and get [`FormFactorOperator`] from it, applying F row by row (rows in
//! parallel, each row's sum sequential, so the result does not depend on the thread count). An
//! operator without rows (a link hierarchy) implements [`FormFactorOperator`] directly, and the
//! solvers that need single rows (Gauss-Seidel, LU, shooting) refuse it with
//! [`crate::SolveError::Unsupported`].

use rayon::prelude::*;

use crate::Rgb;

/// `F` as a linear operator on per-patch channel vectors (`F_ij`: fraction of the power leaving
/// patch i that arrives at patch j). Implementations must be deterministic: the same bits for
/// any thread count.
pub trait FormFactorOperator: Sync {
    /// The number of patches n.
    fn len(&self) -> usize;

    /// Whether there are no patches.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// `y = F x`, per channel (`x` and `y` of length n).
    fn apply(&self, x: &[Rgb], y: &mut [Rgb]);

    /// The diagonal entry `F_ii` (zero for planar patches).
    fn diagonal(&self, i: usize) -> f64;

    /// Row access, for the solvers and post-processing that need single rows; `None` when F
    /// exists only as an operator.
    fn rows(&self) -> Option<&dyn FormFactorRows>;
}

/// Row access to the n x n form-factor matrix F.
pub trait FormFactorRows: Sync {
    /// The number of patches n.
    fn len(&self) -> usize;

    /// Whether there are no patches.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes row i of F into `out` (length n).
    fn row_into(&self, i: usize, out: &mut [f64]);

    /// The stored dense matrix, when there is one (direct solvers use it without copying).
    fn as_dense(&self) -> Option<&DenseMatrix> {
        None
    }

    /// Whether rows are held in memory (cheap to read again) rather than computed on demand.
    fn is_stored(&self) -> bool {
        true
    }

    /// The diagonal entry `F_ii`. The default calls [`Self::row_into`].
    fn diagonal(&self, i: usize) -> f64 {
        let mut row = vec![0.0; self.len()];
        self.row_into(i, &mut row);
        row[i]
    }

    /// `sum_j F_ij x_j` for three channels at once. The default calls [`Self::row_into`].
    fn gather(&self, i: usize, x: &[Rgb]) -> Rgb {
        let mut row = vec![0.0; self.len()];
        self.row_into(i, &mut row);
        dot_row(&row, x)
    }
}

/// Every row source is an operator: `y_i` = [`FormFactorRows::gather`] of row i, rows in
/// parallel.
impl<T: FormFactorRows> FormFactorOperator for T {
    fn len(&self) -> usize {
        FormFactorRows::len(self)
    }

    fn apply(&self, x: &[Rgb], y: &mut [Rgb]) {
        y.par_iter_mut()
            .enumerate()
            .for_each(|(i, yi)| *yi = self.gather(i, x));
    }

    fn diagonal(&self, i: usize) -> f64 {
        FormFactorRows::diagonal(self, i)
    }

    fn rows(&self) -> Option<&dyn FormFactorRows> {
        Some(self)
    }
}

/// `sum_j row_j x_j` per channel, summed in index order.
pub fn dot_row(row: &[f64], x: &[Rgb]) -> Rgb {
    let mut acc = [0.0; 3];
    for (f, xj) in row.iter().zip(x) {
        acc[0] += f * xj[0];
        acc[1] += f * xj[1];
        acc[2] += f * xj[2];
    }
    Rgb(acc)
}

/// A dense row-major n x n matrix of f64 form factors.
#[derive(Clone, Debug, PartialEq)]
pub struct DenseMatrix {
    n: usize,
    data: Vec<f64>,
}

impl DenseMatrix {
    /// An n x n matrix of zeros.
    pub fn zeros(n: usize) -> DenseMatrix {
        DenseMatrix {
            n,
            data: vec![0.0; n * n],
        }
    }

    /// Wraps row-major data of length n*n.
    ///
    /// # Panics
    /// If `data.len() != n * n`.
    pub fn from_row_major(n: usize, data: Vec<f64>) -> DenseMatrix {
        assert_eq!(
            data.len(),
            n * n,
            "DenseMatrix::from_row_major: {} entries for n = {n}",
            data.len()
        );
        DenseMatrix { n, data }
    }

    /// The number of patches n.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no patches.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// Row i.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.n..(i + 1) * self.n]
    }

    /// Row i, mutable.
    pub fn row_mut(&mut self, i: usize) -> &mut [f64] {
        &mut self.data[i * self.n..(i + 1) * self.n]
    }

    /// All rows, mutable, for parallel filling.
    pub fn rows_mut(&mut self) -> std::slice::ChunksExactMut<'_, f64> {
        self.data.chunks_exact_mut(self.n.max(1))
    }

    /// The row-major entries, mutable (for parallel filling with `par_chunks_mut(n)`).
    pub fn as_mut_slice(&mut self) -> &mut [f64] {
        &mut self.data
    }

    /// The row-major entries.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// Entry (i, j).
    pub fn get(&self, i: usize, j: usize) -> f64 {
        self.data[i * self.n + j]
    }

    /// Bytes held by the entries.
    pub fn bytes(&self) -> usize {
        self.data.len() * std::mem::size_of::<f64>()
    }
}

impl FormFactorRows for DenseMatrix {
    fn len(&self) -> usize {
        self.n
    }

    fn row_into(&self, i: usize, out: &mut [f64]) {
        out.copy_from_slice(self.row(i));
    }

    fn as_dense(&self) -> Option<&DenseMatrix> {
        Some(self)
    }

    fn diagonal(&self, i: usize) -> f64 {
        self.get(i, i)
    }

    fn gather(&self, i: usize, x: &[Rgb]) -> Rgb {
        dot_row(self.row(i), x)
    }
}
