//! Reciprocity `A_i F_ij = A_j F_ji`: measuring its violation (shooting and Krylov choose
//! their form by it).

use crate::operator::DenseMatrix;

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
