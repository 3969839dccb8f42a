//! Row access to the form-factor matrix F.

/// Row access to the n x n form-factor matrix F (`F_ij`: fraction of the power leaving patch i
/// that arrives at patch j). Implementations must be deterministic: the same row every call.
pub trait FormFactorOperator: Sync {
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

    /// The diagonal entry `F_ii` (zero for planar patches). The default calls
    /// [`Self::row_into`].
    fn diagonal(&self, i: usize) -> f64 {
        let mut row = vec![0.0; self.len()];
        self.row_into(i, &mut row);
        row[i]
    }

    /// `sum_j F_ij x_j` for three channels at once. The default calls [`Self::row_into`].
    fn gather(&self, i: usize, x: &[[f64; 3]]) -> [f64; 3] {
        let mut row = vec![0.0; self.len()];
        self.row_into(i, &mut row);
        let mut acc = [0.0; 3];
        for (f, xj) in row.iter().zip(x) {
            for c in 0..3 {
                acc[c] += f * xj[c];
            }
        }
        acc
    }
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

impl FormFactorOperator for DenseMatrix {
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

    fn gather(&self, i: usize, x: &[[f64; 3]]) -> [f64; 3] {
        let mut acc = [0.0; 3];
        for (f, xj) in self.row(i).iter().zip(x) {
            acc[0] += f * xj[0];
            acc[1] += f * xj[1];
            acc[2] += f * xj[2];
        }
        acc
    }
}
