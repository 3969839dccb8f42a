//! Final gathering (Reichert 1992; Lischinski, Tampieri & Greenberg 1993): the radiosity
//! solution lights the visible points, which are shaded afresh with exact direct light.
//!
//! At a visible point `x` on patch `i` (front side, normal `n`):
//! `L(x) = E_i / pi + rho_i / pi * (H_direct(x) + H_indirect(x))` with
//! - `H_direct = sum_S E_S F_S V_S` over emitting surfaces `S` (one material each):
//!   `F_S = sum_{e in S} F_{dx->e}` from the exact point-to-polygon factor
//!   ([`point_to_polygon`]) of each emitter patch `e`, and `V_S` the visible fraction of
//!   `shadow_rays` shadow rays per surface, spread over its patches in proportion to their
//!   factors (stratified: ray `k` picks the patch at `(k + u) / S` of the cumulative factor)
//!   to uniform points of each. Its expectation is `sum_e E F_e V_e` with `V_e` the patch's
//!   visible area fraction; exact when the surface is wholly visible or wholly hidden (every
//!   pixel off the penumbrae); in penumbra, the binomial noise of `V_S` plus the variation of
//!   the kernel over each patch (first order in the emitter patch size over the distance).
//!   Rays go where the kernel is, and their number does not grow with the emitter's patch
//!   count.
//! - plus `sum_l I_l cos(theta_l) / r_l^2 V_l` of the point lights, one shadow ray each
//!   (exact: a point light casts hard shadows);
//! - `H_indirect = (1/N) sum_k (B(y_k) - E(y_k))` over `N = gather_rays` cosine-weighted rays,
//!   stratified (one jittered point in each of `rows x cols = N` cells of the unit square,
//!   mapped by Malley's method: pdf `cos / pi`, so each ray's irradiance estimate is `pi L = B`), `B(y)` the Gouraud
//!   interpolated radiosity where ray `k` lands, minus that patch's emission (counted in the
//!   direct term); 0 on back sides and for rays that leave the scene.
//!
//! Noise: the standard error of `L(x)` is `rho_i / pi * sqrt(V_B + sum_S (E_S F_S)^2
//! p_S (1 - p_S) / (S - 1))` with `V_B` the collapsed-strata variance of the mean of the
//! gathered values ([`stratified_mean`]; the spread of pairs of neighbouring strata),
//! `p_S` the visible fraction and `S = shadow_rays` (the binomial formula of independent
//! rays, conservative for the stratified ones; the direct term is taken as exact for
//! `S = 1`); measured (`cargo run --release --example render_noise`): the default Cornell box
//! render (256 x 256, 64 gather rays, 16 shadow rays, 1 spp) has an actual rms per-pixel
//! standard error (two seeds) of 2.67% of the mean luminance, against a stated 3.45% (the
//! stratification took it from 4.28%, stated 4.46%, at the same cost); over 2000 repeated
//! gathers of a plate the stated error bounds the observed spread at 1.66x it (16 rays), and in
//! a penumbra the mean of 1000 gathers matches a 65,536-ray reference with the stated error
//! bounding the spread (tests/render.rs). Bias: the interpolated radiosity's discretisation
//! error enters only the indirect term, one bounce removed.
//!
//! Phong mode (Phong 1975) runs the same gather with the shading normal interpolated from the
//! per-vertex normals ([`super::normals`]: OBJ `vn` normals, else area-weighted patch normals
//! around each vertex, split at creases) in place of the patch normal.
//!
//! | parameter | meaning | default | effect |
//! |---|---|---|---|
//! | `gather_rays` | cosine-weighted rays per visible point | 64 | indirect noise ~ N^-1/2; time ~ N |
//! | `shadow_rays` | shadow rays per emitting surface | 16 | penumbra noise ~ S^-1/2; time ~ S x emitting surfaces |

use std::f64::consts::PI;

use glam::{DVec2, DVec3};

use super::gouraud::SurfacePoint;
use super::{RenderOptions, Sample};
use crate::form_factor::analytic::point_to_polygon;
use crate::pipeline::Solved;
use crate::sampling::{cosine_hemisphere, orthonormal_basis, uniform_triangle, Pcg32};
use crate::scene::PointLight;
use crate::trace::{Ray, Tracer};

/// An emitting patch, ready for sampling.
#[derive(Clone, Debug)]
pub(crate) struct Emitter {
    pub patch: u32,
    /// The scene surface the patch meshes (emitters of one surface are contiguous and share
    /// one material).
    pub surface: u32,
    pub corners: Vec<DVec3>,
    pub emission: [f64; 3],
    /// Fan triangles `(c0, c_k, c_k+1)` and their cumulative area fractions.
    pub cumulative: Vec<f64>,
}

impl Emitter {
    /// The emitting patches of `solved` (any channel of emission > 0).
    pub fn all(solved: &Solved) -> Vec<Emitter> {
        let mesh = &solved.mesh;
        (0..mesh.patches.len())
            .filter(|&i| solved.emission[i].iter().any(|&e| e > 0.0))
            .map(|i| {
                let corners = mesh.patch_polygon(i);
                let areas: Vec<f64> = (1..corners.len() - 1)
                    .map(|k| {
                        0.5 * (corners[k] - corners[0])
                            .cross(corners[k + 1] - corners[0])
                            .length()
                    })
                    .collect();
                let total: f64 = areas.iter().sum();
                let mut acc = 0.0;
                let cumulative = areas
                    .iter()
                    .map(|a| {
                        acc += a;
                        acc / total
                    })
                    .collect();
                Emitter {
                    patch: i as u32,
                    surface: mesh.patches[i].surface.0,
                    corners,
                    emission: solved.emission[i],
                    cumulative,
                }
            })
            .collect()
    }

    /// A uniform point of the patch.
    pub fn sample(&self, rng: &mut Pcg32) -> DVec3 {
        let pick = rng.next_f64();
        let k = self
            .cumulative
            .iter()
            .position(|&c| pick < c)
            .unwrap_or(self.cumulative.len() - 1);
        let u = DVec2::new(rng.next_f64(), rng.next_f64());
        uniform_triangle(u, self.corners[0], self.corners[k + 1], self.corners[k + 2])
    }
}

/// The final-gather radiance at surface point `sp` (seen from a primary ray), with its
/// estimated variance and the rays it cast.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gather(
    solved: &Solved,
    trace: &Tracer,
    emitters: &[Emitter],
    lights: &[PointLight],
    sees_light: &dyn Fn(usize) -> bool,
    options: &RenderOptions,
    sp: &SurfacePoint,
    shading_normal: Option<DVec3>,
    rng: &mut Pcg32,
) -> Sample {
    let (gather_rays, shadow_rays) = (options.gather_rays, options.shadow_rays);
    let mut out = Sample::default();
    if !sp.front {
        return out;
    }
    let i = sp.patch as usize;
    let rho = solved.reflectance[i];
    let e_i = solved.emission[i];
    out.radiance = e_i.map(|e| e / PI);
    if rho.iter().all(|&r| r <= 0.0) {
        return out;
    }
    // The geometric normal places ray origins; the shading normal (Phong mode) weighs light.
    let geometric = solved.mesh.patches[i].normal;
    let n = shading_normal.unwrap_or(geometric);
    let x = sp.point;

    let mut h_direct = [0.0; 3];
    let mut var_direct = [0.0; 3];
    let mut cumulative: Vec<f64> = Vec::new();
    // One emitting surface at a time: its patches' exact factors, and S shadow rays spread
    // over them in proportion to those factors (stratified), to uniform points of each.
    for group in emitters.chunk_by(|a, b| a.surface == b.surface && a.emission == b.emission) {
        cumulative.clear();
        let mut total = 0.0;
        for em in group {
            if em.patch != sp.patch {
                total += point_to_polygon(x, n, &em.corners).max(0.0);
            }
            cumulative.push(total);
        }
        if total <= 0.0 {
            continue;
        }
        let (mut visible, mut valid) = (0u32, 0u32);
        for k in 0..shadow_rays {
            let u = (f64::from(k) + rng.next_f64()) / f64::from(shadow_rays) * total;
            let pick = cumulative.partition_point(|&c| c <= u).min(group.len() - 1);
            let em = &group[pick];
            let q = em.sample(rng);
            // Points behind x's tangent plane carry no weight in F: they do not count.
            if (q - x).dot(n) <= 0.0 {
                continue;
            }
            valid += 1;
            out.shadow_rays += 1;
            if trace.visible(x, sp.patch, q, em.patch) {
                visible += 1;
            }
        }
        let p = if valid == 0 {
            1.0
        } else {
            f64::from(visible) / f64::from(valid)
        };
        let noise = if valid > 1 {
            p * (1.0 - p) / f64::from(valid - 1)
        } else {
            0.0
        };
        for c in 0..3 {
            let k = group[0].emission[c] * total;
            h_direct[c] += k * p;
            var_direct[c] += k * k * noise;
        }
    }

    // Point lights: exact irradiance I cos / r^2 behind one shadow ray (a hard shadow; the
    // caller's `sees_light(index)` casts it, decides what occludes and counts the ray).
    for (index, light) in lights.iter().enumerate() {
        let d = light.position - x;
        let r2 = d.length_squared();
        let cos = n.dot(d) / r2.sqrt();
        if cos.is_nan() || cos <= 0.0 || d.dot(geometric) <= 0.0 {
            continue;
        }
        if sees_light(index) {
            for (h, i) in h_direct.iter_mut().zip(light.intensity.0) {
                *h += i * cos / r2;
            }
        }
    }

    let (t, b) = orthonormal_basis(n);
    let (rows, cols) = strata(gather_rays);
    let mut values = vec![[0.0; 3]; gather_rays as usize];
    for (k, value) in values.iter_mut().enumerate() {
        let (row, col) = (k as u32 / cols, k as u32 % cols);
        let u = DVec2::new(
            (f64::from(col) + rng.next_f64()) / f64::from(cols),
            (f64::from(row) + rng.next_f64()) / f64::from(rows),
        );
        let local = cosine_hemisphere(u);
        let dir = (local.x * t + local.y * b + local.z * n).normalize();
        let ray = Ray::new(trace.offset_origin(x, geometric, dir), dir);
        out.gather_rays += 1;
        let Some(hit) = trace.closest_hit_except(&ray, 0.0, f64::INFINITY, sp.patch) else {
            continue;
        };
        let y = SurfacePoint::of_hit(solved, trace, &hit);
        if !y.front {
            continue;
        }
        let b_y = y.interpolate(&solved.vertex_radiosity);
        let e_y = solved.emission[y.patch as usize];
        *value = std::array::from_fn(|c| (b_y[c] - e_y[c]).max(0.0));
    }
    let (mean, var_mean) = stratified_mean(&values, cols);
    for c in 0..3 {
        let k = rho[c] / PI;
        out.radiance[c] += k * (h_direct[c] + mean[c]);
        out.variance[c] = k * k * (var_direct[c] + var_mean[c]);
    }
    out
}

/// The `rows x cols` strata of `n` hemisphere rays: `rows` the largest divisor of `n` not
/// above `sqrt(n)` (8 x 8 for 64; a prime `n` gives one row of `n`).
fn strata(n: u32) -> (u32, u32) {
    let n = n.max(1);
    let rows = (1..=f64::from(n).sqrt() as u32)
        .rev()
        .find(|r| n % r == 0)
        .unwrap_or(1);
    (rows, n / rows)
}

/// The mean of one value per stratum (row-major, `cols` per row) and the variance of that
/// mean by collapsed strata (Cochran 1977, section 5A.12): neighbouring strata of a row are
/// grouped in pairs (a triple closes an odd row), and `Var(mean) = (1/N^2) sum_groups
/// g/(g-1) sum_{h in group} (v_h - vbar_group)^2`. Conservative: the spread between
/// neighbouring strata's means adds to it. 0 for a single value.
fn stratified_mean(values: &[[f64; 3]], cols: u32) -> ([f64; 3], [f64; 3]) {
    let n = values.len();
    let mut mean = [0.0; 3];
    for v in values {
        for c in 0..3 {
            mean[c] += v[c] / n as f64;
        }
    }
    let mut var = [0.0; 3];
    if n < 2 {
        return (mean, var);
    }
    let cols = cols as usize;
    for row in values.chunks(cols) {
        let mut start = 0;
        while start < row.len() {
            // Pairs, with the last three together when the row is odd (a row of 1 joins
            // nothing and only happens for n = 1).
            let left = row.len() - start;
            let g = if left == 3 { 3 } else { 2.min(left) };
            let group = &row[start..start + g];
            start += g;
            if g < 2 {
                continue;
            }
            for c in 0..3 {
                let m = group.iter().map(|v| v[c]).sum::<f64>() / g as f64;
                let ss: f64 = group.iter().map(|v| (v[c] - m).powi(2)).sum();
                var[c] += ss * g as f64 / (g as f64 - 1.0);
            }
        }
    }
    (mean, var.map(|v| v / (n * n) as f64))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strata_and_collapsed_strata_variance() {
        assert_eq!(strata(64), (8, 8));
        assert_eq!(strata(12), (3, 4));
        assert_eq!(strata(13), (1, 13));
        assert_eq!(strata(1), (1, 1));
        // Pairs (1, 3) and (5, 7): each contributes (a - b)^2 = 4, so Var(mean) = 8 / 16.
        let v = |x: &[f64]| x.iter().map(|&a| [a, 2.0 * a, 0.0]).collect::<Vec<_>>();
        let (mean, var) = stratified_mean(&v(&[1.0, 3.0, 5.0, 7.0]), 4);
        assert_eq!((mean[0], var[0], var[1], var[2]), (4.0, 0.5, 2.0, 0.0));
        // An odd row closes with a triple: (1, 2, 6) has mean 3 and sum of squares 14, times
        // 3/2, over 3^2.
        let (mean, var) = stratified_mean(&v(&[1.0, 2.0, 6.0]), 3);
        assert!((mean[0] - 3.0).abs() < 1e-15 && (var[0] - 21.0 / 9.0).abs() < 1e-14);
        // Constant values: no variance; one value: none stated.
        assert_eq!(stratified_mean(&v(&[2.0; 6]), 3).1, [0.0; 3]);
        assert_eq!(stratified_mean(&v(&[5.0]), 1), ([5.0, 10.0, 0.0], [0.0; 3]));
    }
}
