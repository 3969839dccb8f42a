//! Reciprocity `A_i F_ij = A_j F_ji`: measuring its violation and enforcing it.
//!
//! Enforcement replaces both transfer estimates `t_ij = A_i F_ij` and `t_ji = A_j F_ji` by their
//! mean (the minimum-variance combination of two equally noisy estimates, as in Monte Carlo
//! form factors). Effect on closure: the area-weighted total `sum_i A_i sum_j F_ij` is preserved
//! exactly, but a single row sum moves by `sum_j (t_ji - t_ij) / (2 A_i)`; a small patch beside
//! a large one can end up with a row sum slightly above 1. The report states both.

use crate::operator::DenseMatrix;

/// What [`enforce_reciprocity`] did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReciprocityReport {
    /// [`reciprocity_deviation`] before enforcement.
    pub deviation_before: f64,
    /// The largest row sum afterwards.
    pub max_row_sum_after: f64,
    /// The largest change of a row sum, `max_i |sum_j F'_ij - sum_j F_ij|`.
    pub max_row_sum_change: f64,
}

/// `max_{i<j} |A_i F_ij - A_j F_ji| / max(A_i F_ij, A_j F_ji)`, over pairs whose larger transfer
/// exceeds `1e-12` of the largest transfer (smaller pairs are rounding noise and carry no
/// power); 0 for a reciprocal matrix.
///
/// # Panics
/// If `area.len()` differs from the matrix size.
pub fn reciprocity_deviation(matrix: &DenseMatrix, area: &[f64]) -> f64 {
    let n = matrix.len();
    assert_eq!(area.len(), n, "reciprocity_deviation: area length");
    let mut t_max = 0.0f64;
    for i in 0..n {
        for &f in matrix.row(i) {
            t_max = t_max.max((area[i] * f).abs());
        }
    }
    let floor = 1e-12 * t_max;
    let mut worst = 0.0f64;
    // 64 x 64 tiles keep the transposed reads in cache.
    const TILE: usize = 64;
    for i0 in (0..n).step_by(TILE) {
        for j0 in (i0..n).step_by(TILE) {
            for i in i0..(i0 + TILE).min(n) {
                let row = matrix.row(i);
                for j in j0.max(i + 1)..(j0 + TILE).min(n) {
                    let a = area[i] * row[j];
                    let b = area[j] * matrix.get(j, i);
                    let scale = a.abs().max(b.abs());
                    if !(a.is_finite() && b.is_finite()) {
                        return f64::INFINITY;
                    }
                    if scale > floor {
                        worst = worst.max((a - b).abs() / scale);
                    }
                }
            }
        }
    }
    worst
}

/// Makes F reciprocal by averaging the two transfer estimates of every pair (see the module
/// docs for the effect on closure); the diagonal is untouched.
///
/// # Panics
/// If `area.len()` differs from the matrix size.
pub fn enforce_reciprocity(matrix: &mut DenseMatrix, area: &[f64]) -> ReciprocityReport {
    let n = matrix.len();
    assert_eq!(area.len(), n, "enforce_reciprocity: area length");
    let deviation_before = reciprocity_deviation(matrix, area);
    let sums_before: Vec<f64> = (0..n).map(|i| matrix.row(i).iter().sum()).collect();
    for i in 0..n {
        for j in i + 1..n {
            let t = 0.5 * (area[i] * matrix.get(i, j) + area[j] * matrix.get(j, i));
            matrix.row_mut(i)[j] = t / area[i];
            matrix.row_mut(j)[i] = t / area[j];
        }
    }
    let mut max_row_sum_after = f64::NEG_INFINITY;
    let mut max_row_sum_change = 0.0f64;
    for (i, before) in sums_before.iter().enumerate() {
        let after: f64 = matrix.row(i).iter().sum();
        max_row_sum_after = max_row_sum_after.max(after);
        max_row_sum_change = max_row_sum_change.max((after - before).abs());
    }
    ReciprocityReport {
        deviation_before,
        max_row_sum_after: if n == 0 { 0.0 } else { max_row_sum_after },
        max_row_sum_change,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averaging_makes_a_noisy_matrix_reciprocal_and_keeps_total_closure() {
        let area = [1.0, 2.0, 0.5];
        let mut m =
            DenseMatrix::from_row_major(3, vec![0.0, 0.5, 0.3, 0.2, 0.0, 0.1, 0.9, 0.05, 0.0]);
        let total = |m: &DenseMatrix| -> f64 {
            (0..3).map(|i| area[i] * m.row(i).iter().sum::<f64>()).sum()
        };
        let before = total(&m);
        let report = enforce_reciprocity(&mut m, &area);
        assert!(report.deviation_before > 0.1, "{report:?}");
        let after = reciprocity_deviation(&m, &area);
        assert!(after < 1e-15, "deviation after enforcement {after}");
        assert!(
            (total(&m) - before).abs() < 1e-14,
            "total closure {before} -> {}",
            total(&m)
        );
        // Pair (0, 1): t = (1 * 0.5 + 2 * 0.2) / 2 = 0.45.
        assert!((m.get(0, 1) - 0.45).abs() < 1e-15 && (m.get(1, 0) - 0.225).abs() < 1e-15);
    }
}
