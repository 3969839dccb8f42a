//! View factors in closed form, from the radiative heat transfer literature.
//!
//! Each function cites its entry in Howell's catalogue ("A Catalog of Radiation Heat Transfer
//! Configuration Factors", Howell 2010; numbering of the 3rd edition: B for differential to
//! finite, C for finite to finite) and the original source, and states its accuracy. `F` is the
//! fraction of the diffuse power leaving the first surface that arrives at the second. The
//! formulas are rearranged against cancellation: `ln_1p` for logarithms of ratios close to 1,
//! `atan2` for arctangents of possibly infinite ratios, and series where a closed form cancels
//! catastrophically. Lengths in any unit; non-positive or non-finite sizes give NaN.

use std::f64::consts::PI;

fn positive(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite() && *v > 0.0)
}

/// Aligned parallel equal rectangles `a x b`, facing each other at distance `c` (Howell C-11;
/// Hamilton & Morgan 1952).
///
/// With `X = a/c`, `Y = b/c`: `F = 2/(pi X Y) [ln sqrt((1+X^2)(1+Y^2)/(1+X^2+Y^2)) +
/// X sqrt(1+Y^2) atan(X/sqrt(1+Y^2)) + Y sqrt(1+X^2) atan(Y/sqrt(1+X^2)) - X atan X - Y atan Y]`.
/// The bracket cancels to `O(X^2 Y^2)` from terms of `O(X^2 + Y^2)`, so for `X^2 + Y^2 <= 0.05`
/// the double-integral series `F = (X Y / pi) sum_k (-1)^k (k+1) sum_m C(k,m) mu_m mu_{k-m}
/// X^{2m} Y^{2(k-m)}`, `mu_m = 2/((2m+1)(2m+2))` is used instead; above it the differences
/// `s atan(X/s) - atan X` are rearranged (see the code). Relative error below 1e-14 for any
/// ratio (measured against 50-digit arithmetic: at most 4e-15, at the switch-over).
pub fn parallel_rectangles_aligned(a: f64, b: f64, c: f64) -> f64 {
    if !positive(&[a, b, c]) {
        return f64::NAN;
    }
    let (x, y) = (a / c, b / c);
    let (x2, y2) = (x * x, y * y);
    if x2 + y2 <= 0.05 {
        return aligned_series(x2, y2) * x * y / PI;
    }
    // X sqrt(1+Y^2) atan(X/sqrt(1+Y^2)) - X atan X without cancelling: with s = sqrt(1+Y^2),
    // s atan(X/s) - atan X = (s - 1) atan(X/s) + atan(X (1 - s) / (s + X^2)).
    let pair = |x: f64, y2: f64| {
        let s = (1.0 + y2).sqrt();
        let s_minus_1 = y2 / (1.0 + s);
        x * (s_minus_1 * x.atan2(s) + (-x * s_minus_1).atan2(s + x * x))
    };
    // ln sqrt((1+X^2)(1+Y^2)/(1+X^2+Y^2)), the smaller square pulled out of the ratio.
    let (small, large) = if x2 <= y2 { (x2, y2) } else { (y2, x2) };
    let log_term = 0.5 * (small.ln_1p() - (small / (1.0 + large)).ln_1p());
    let bracket = log_term + pair(x, y2) + pair(y, x2);
    2.0 / (PI * x * y) * bracket
}

/// `sum_k (-1)^k (k+1) sum_m C(k,m) mu_m mu_{k-m} X^{2m} Y^{2(k-m)}` for `X^2 + Y^2 < 1`.
fn aligned_series(x2: f64, y2: f64) -> f64 {
    let mu = |m: usize| 2.0 / (((2 * m + 1) * (2 * m + 2)) as f64);
    let mut sum = 0.0;
    for k in 0..80usize {
        let mut inner = 0.0;
        let mut binom = 1.0;
        for m in 0..=k {
            inner += binom * mu(m) * mu(k - m) * x2.powi(m as i32) * y2.powi((k - m) as i32);
            binom = binom * (k - m) as f64 / (m + 1) as f64;
        }
        let term = if k % 2 == 0 { 1.0 } else { -1.0 } * (k + 1) as f64 * inner;
        sum += term;
        if term.abs() <= 1e-18 * sum.abs() {
            break;
        }
    }
    sum
}

/// An axis-aligned rectangle `[x0, x1] x [y0, y1]` in a plane `z = const`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub x0: f64,
    pub x1: f64,
    pub y0: f64,
    pub y1: f64,
}

/// Parallel rectangles with arbitrary offsets: `r1` in the plane `z = 0`, `r2` in `z = c`,
/// facing each other (Howell C-12; Ehlert & Smith 1993, "View factors for perpendicular and
/// parallel rectangular plates", J. Thermophysics 7(1)).
///
/// `F_12 = 1/A_1 sum_{ijkl} (-1)^{i+j+k+l} G(x_i - xi_k, y_j - eta_l)` with
/// `G(u, v) = 1/(2 pi) [v sqrt(u^2+c^2) atan(v/sqrt(u^2+c^2)) + u sqrt(v^2+c^2)
/// atan(u/sqrt(v^2+c^2)) - c^2/2 ln(u^2+v^2+c^2)]`; the logarithm is taken of
/// `1 + (u^2+v^2)/c^2` (the constant cancels in the alternating sum). The 16 terms cancel:
/// absolute error about `1e-16 * max|G| / A_1`, i.e. relative error `~1e-16 (c^2 + D^2) / (A_1
/// F)` with `D` the extent of the pair; near machine precision for `c` and offsets comparable
/// to the sizes, 1e-9 lost at `c ~ 1e3` sizes. Use [`parallel_rectangles_aligned`] there.
pub fn parallel_rectangles(r1: Rect, r2: Rect, c: f64) -> f64 {
    let a1 = (r1.x1 - r1.x0) * (r1.y1 - r1.y0);
    if !positive(&[
        c,
        r1.x1 - r1.x0,
        r1.y1 - r1.y0,
        r2.x1 - r2.x0,
        r2.y1 - r2.y0,
    ]) {
        return f64::NAN;
    }
    let c2 = c * c;
    let g = |u: f64, v: f64| {
        let su = (u * u + c2).sqrt();
        let sv = (v * v + c2).sqrt();
        v * su * v.atan2(su) + u * sv * u.atan2(sv) - 0.5 * c2 * ((u * u + v * v) / c2).ln_1p()
    };
    let mut sum = 0.0;
    for (i, x) in [r1.x0, r1.x1].into_iter().enumerate() {
        for (j, y) in [r1.y0, r1.y1].into_iter().enumerate() {
            for (k, xi) in [r2.x0, r2.x1].into_iter().enumerate() {
                for (l, eta) in [r2.y0, r2.y1].into_iter().enumerate() {
                    let sign = if (i + j + k + l) % 2 == 0 { 1.0 } else { -1.0 };
                    sum += sign * g(x - xi, y - eta);
                }
            }
        }
    }
    sum / (2.0 * PI * a1)
}

/// Perpendicular rectangles sharing an edge of length `l`: from the rectangle of width `w`
/// (perpendicular to the edge) to the one of height `h` (Howell C-14; Hottel 1931).
///
/// With `H = h/l`, `W = w/l`: `F = 1/(pi W) (W atan(1/W) + H atan(1/H) - sqrt(H^2+W^2)
/// atan(1/sqrt(H^2+W^2)) + 1/4 ln{(1+W^2)(1+H^2)/(1+W^2+H^2) [W^2(1+W^2+H^2)/((1+W^2)
/// (W^2+H^2))]^{W^2} [H^2(1+H^2+W^2)/((1+H^2)(H^2+W^2))]^{H^2}})`, the logarithm expanded into
/// differences of `ln_1p` of small ratios. Relative error about 1e-15 for ratios in
/// `[1e-3, 1e3]` (measured against 50-digit arithmetic: at most 5e-14 there; 5e-12 for
/// `W = H = 1e3`).
pub fn perpendicular_rectangles_shared_edge(l: f64, w: f64, h: f64) -> f64 {
    if !positive(&[l, w, h]) {
        return f64::NAN;
    }
    let (ww, hh) = (w / l, h / l);
    let (w2, h2) = (ww * ww, hh * hh);
    let s = (w2 + h2).sqrt();
    let atan_terms = ww * 1f64.atan2(ww) + hh * 1f64.atan2(hh) - s * 1f64.atan2(s);
    let l1w = w2.ln_1p();
    let l1h = h2.ln_1p();
    let l1wh = (w2 + h2).ln_1p();
    // W^2 ln[W^2 (1+W^2+H^2) / ((1+W^2)(W^2+H^2))] = W^2 [ln(1 + H^2/(1+W^2)) - ln(1 + H^2/W^2)],
    // small differences of small logarithms instead of large ones.
    let log_terms = l1w + l1h - l1wh
        + w2 * ((h2 / (1.0 + w2)).ln_1p() - (h2 / w2).ln_1p())
        + h2 * ((w2 / (1.0 + h2)).ln_1p() - (w2 / h2).ln_1p());
    (atan_terms + 0.25 * log_terms) / (PI * ww)
}

/// Coaxial parallel disks facing each other: from radius `r1` to radius `r2` at distance `h`
/// (Howell C-41; Leuenberger & Person 1956).
///
/// Howell's `F = (X - sqrt(X^2 - 4 (r2/r1)^2)) / 2`, `X = 1 + (h^2 + r2^2)/r1^2`, rationalised to
/// `F = 2 r2^2 / (h^2 + r1^2 + r2^2 + sqrt((h^2 + (r1-r2)^2)(h^2 + (r1+r2)^2)))`: a sum of
/// positive terms, relative error a few ulp for any ratio.
pub fn coaxial_disks(r1: f64, r2: f64, h: f64) -> f64 {
    if !positive(&[r1, r2, h]) {
        return f64::NAN;
    }
    let h2 = h * h;
    let root = ((h2 + (r1 - r2) * (r1 - r2)) * (h2 + (r1 + r2) * (r1 + r2))).sqrt();
    2.0 * r2 * r2 / (h2 + r1 * r1 + r2 * r2 + root)
}

/// Differential element to a parallel disk of radius `r` at distance `h`, the element's normal
/// through the disk's plane at distance `offset` from its centre (Howell's catalogue, section B, element to coaxial-axis-offset disk):
/// `F = 1/2 (1 - (h^2 + offset^2 - r^2) / sqrt((h^2 + offset^2 + r^2)^2 - 4 r^2 offset^2))`.
///
/// The root is factored as `sqrt((h^2 + (offset-r)^2)(h^2 + (offset+r)^2))` and `1 - ratio`
/// rationalised; relative error a few ulp.
pub fn element_to_parallel_disk(r: f64, h: f64, offset: f64) -> f64 {
    if !positive(&[r, h]) || !offset.is_finite() || offset < 0.0 {
        return f64::NAN;
    }
    let h2 = h * h;
    let root = ((h2 + (offset - r) * (offset - r)) * (h2 + (offset + r) * (offset + r))).sqrt();
    let num = h2 + offset * offset - r * r;
    // 1 - num/root = (root^2 - num^2) / (root (root + num)) = 4 h^2 r^2 / (root (root + num)),
    // stable when num > 0; otherwise the plain form has no cancellation.
    if num > 0.0 {
        2.0 * h2 * r * r / (root * (root + num))
    } else {
        0.5 * (1.0 - num / root)
    }
}

/// Differential element to a parallel rectangle `a x b` at distance `c`, the element's normal
/// through one corner of the rectangle (Howell B-3; Hamilton & Morgan 1952).
///
/// With `X = a/c`, `Y = b/c`: `F = 1/(2 pi) [X/sqrt(1+X^2) atan(Y/sqrt(1+X^2)) + Y/sqrt(1+Y^2)
/// atan(X/sqrt(1+Y^2))]`: positive terms, relative error a few ulp. The expression is odd in
/// `a` and in `b`, which [`element_to_parallel_rectangle`] uses for superposition.
pub fn element_to_parallel_rectangle_corner(a: f64, b: f64, c: f64) -> f64 {
    if !positive(&[c]) || !a.is_finite() || !b.is_finite() {
        return f64::NAN;
    }
    let (x, y) = (a / c, b / c);
    let sx = (1.0 + x * x).sqrt();
    let sy = (1.0 + y * y).sqrt();
    (x / sx * y.atan2(sx) + y / sy * x.atan2(sy)) / (2.0 * PI)
}

/// Differential element at the origin, normal `+z`, to the parallel rectangle `r` in the
/// plane `z = c` facing it, by superposition of four corner-aligned rectangles (Howell B-3):
/// `F = f(x1, y1) - f(x0, y1) - f(x1, y0) + f(x0, y0)` with `f` the (odd) corner formula.
/// Absolute error a few ulp of the largest corner term; relative error degrades when the
/// rectangle is far off-axis (terms of the same size cancel).
pub fn element_to_parallel_rectangle(r: Rect, c: f64) -> f64 {
    let f = |x: f64, y: f64| element_to_parallel_rectangle_corner(x, y, c);
    f(r.x1, r.y1) - f(r.x0, r.y1) - f(r.x1, r.y0) + f(r.x0, r.y0)
}

/// Differential element to a perpendicular rectangle: the element at distance `distance` from
/// the rectangle's plane, its normal parallel to that plane, facing the rectangle's side of
/// height `height` (along the element's normal) and opposite one of its corners; `width` along
/// the line common to both planes (Howell's catalogue, section B; Hamilton & Morgan 1952).
///
/// With `X = height/width`, `Y = distance/width`: `F = 1/(2 pi) [atan(1/Y) - Y/sqrt(X^2+Y^2)
/// atan(1/sqrt(X^2+Y^2))]`, rearranged into two positive terms: relative error a few ulp.
pub fn element_to_perpendicular_rectangle(width: f64, height: f64, distance: f64) -> f64 {
    if !positive(&[width, height, distance]) {
        return f64::NAN;
    }
    let (x, y) = (height / width, distance / width);
    let s = (x * x + y * y).sqrt();
    // atan(1/Y) - atan(1/s) = atan((s - Y)/(1 + s Y)) and 1 - Y/s = (s - Y)/s, with
    // s - Y = X^2/(s + Y): two positive terms.
    let s_minus_y = x * x / (s + y);
    (s_minus_y.atan2(1.0 + s * y) + s_minus_y / s * 1f64.atan2(s)) / (2.0 * PI)
}
