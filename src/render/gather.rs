//! Final gathering (Reichert 1992; Lischinski, Tampieri & Greenberg 1993): the radiosity
//! solution lights the visible points, which are shaded afresh with exact direct light.
//!
//! At a visible point `x` on patch `i` (front side, normal `n`):
//! `L(x) = E_i / pi + rho_i / pi * (H_direct(x) + H_indirect(x))` with
//! - `H_direct` the irradiance of the light sources ([`crate::light`]): first
//!   `sum_S E_S F_S V_S` over emitting surfaces `S` (one material each, [`Emitters`]):
//!   `F_S = sum_{e in S} F_{dx->e}` from the exact point-to-polygon factor
//!   (`form_factor::analytic::point_to_polygon`) of each emitter patch `e`, and `V_S` the visible fraction of
//!   `shadow_rays` shadow rays per surface, spread over its patches in proportion to their
//!   factors (stratified: ray `k` picks the patch at `(k + u) / S` of the cumulative factor)
//!   to uniform points of each. Its expectation is `sum_e E F_e V_e` with `V_e` the patch's
//!   visible area fraction; exact when the surface is wholly visible or wholly hidden (every
//!   pixel off the penumbrae); in penumbra, the sampling noise of `V_S` plus the variation of
//!   the kernel over each patch (first order in the emitter patch size over the distance).
//!   Rays go where the kernel is, and their number does not grow with the emitter's patch
//!   count.
//! - plus `sum_l I_l cos(theta_l) / r_l^2 V_l` of the point lights ([`PointLights`]), one
//!   shadow ray each (exact: a point light casts hard shadows);
//! - `H_indirect = (1/N) sum_k (B(y_k) - E(y_k))` over `N = gather_rays` cosine-weighted rays,
//!   stratified (one jittered point in each of `rows x cols = N` cells of the unit square,
//!   mapped by Malley's method: pdf `cos / pi`, so each ray's irradiance estimate is `pi L = B`), `B(y)` the Gouraud
//!   interpolated radiosity where ray `k` lands, minus that patch's emission (counted in the
//!   direct term); 0 on back sides, for rays that leave the scene, and on the faces of
//!   diffusing panes when a source samples them ([`crate::light::Light::Panes`], calculation
//!   points only). A ray meeting a clear
//!   pane ([`crate::glazing`]) goes on through it with weight `tau(theta)` and adds what it
//!   meets beyond, weighted, as the form factors do.
//!
//! Noise: the standard error of `L(x)` is `rho_i / pi * sqrt(V_B + sum_S (E_S F_S)^2
//! Var(p_S))` with `V_B` the collapsed-strata variance of the mean of the gathered values
//! ([`stratified_mean`]; the spread of pairs of neighbouring strata), `p_S` the visible
//! fraction of the `S = shadow_rays` stratified rays and `Var(p_S)` its successive-difference
//! variance (`light::emitter`; the direct term is taken as exact for `S = 1`); measured (`cargo run --release --example render_noise`): the default Cornell box
//! render (256 x 256, 64 gather rays, 16 shadow rays, 1 spp) has an actual rms per-pixel
//! standard error (two seeds) of 2.67% of the mean luminance, against a stated 3.44% (the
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
use crate::color::Rgb;
use crate::light::{Irradiance, Light, LightSource, Receiver, Target};
use crate::pipeline::Solved;
use crate::sampling::{cosine_hemisphere, orthonormal_basis, Pcg32};
use crate::trace::{Ray, Tracer};

/// The final-gather radiance at surface point `sp` (seen from a primary ray), with its
/// estimated variance and the rays it cast.
#[allow(clippy::too_many_arguments)]
pub(crate) fn gather(
    solved: &Solved,
    trace: &Tracer,
    sources: &[Light<'_>],
    sees_light: &dyn Fn(usize, DVec3) -> Rgb,
    options: &RenderOptions,
    sp: &SurfacePoint,
    shading_normal: Option<DVec3>,
    rng: &mut Pcg32,
) -> Sample {
    let mut out = Sample::default();
    if !sp.front {
        return out;
    }
    let i = sp.patch as usize;
    let rho = solved.reflectance[i];
    let e_i = solved.emission[i];
    out.radiance = e_i / PI;
    if rho.iter().all(|&r| r <= 0.0) {
        return out;
    }
    // The geometric normal places ray origins; the shading normal (Phong mode) weighs light.
    let geometric = solved.mesh.patches[i].normal;
    let at = Receiver {
        point: sp.point,
        normal: shading_normal.unwrap_or(geometric),
        geometric,
        patch: Some(sp.patch),
    };
    // Point sources: the caller's `sees_light(element, position)` decides what occludes and counts its
    // feelers once per hit (the highlights share them).
    let g = gather_irradiance(
        solved,
        trace,
        sources,
        &at,
        options.gather_rays,
        options.shadow_rays,
        None,
        false,
        &mut |q| sees_light(q.element, q.point),
        rng,
    );
    out.shadow_rays += g.direct.shadow_rays;
    out.gather_rays += g.gather_rays;
    let k = rho / PI;
    out.radiance += k * (g.direct.value + g.indirect);
    out.variance = k * k * (g.direct.variance + g.indirect_variance);
    out
}

/// What a gather ray sees past clear panes, starting at its hit `hit`: while the patch hit is
/// a clear pane (either side), the ray goes on with its weight times the pane's `tau(theta)`,
/// and each front it meets next adds the weight times its interpolated `B - E` (the same
/// transport as the form factors'; 0 when `hit` is not a clear pane).
fn beyond_panes(solved: &Solved, trace: &Tracer, ray: &Ray, hit: &crate::trace::Hit) -> Rgb {
    let mesh = trace.mesh();
    let (mut w, mut out) = (Rgb::splat(1.0), Rgb::ZERO);
    let mut current = *hit;
    let mut crossed: Vec<u32> = Vec::new();
    loop {
        let j = mesh.patch_of(current.prim);
        let Some(tau) = mesh.pane_tau(j, ray.dir) else {
            return out;
        };
        w = w * tau;
        crossed.push(j);
        let next = trace.closest_hit_filtered(ray, current.t, f64::INFINITY, |p| {
            !crossed.contains(&mesh.patch_of(p))
        });
        let Some(next) = next else {
            return out;
        };
        let y = SurfacePoint::of_hit(solved, trace, &next);
        if y.front {
            let b = y.interpolate(&solved.vertex_radiosity) - solved.emission[y.patch as usize];
            out += w * b.map(|v| v.max(0.0));
        }
        current = next;
    }
}

/// Where the interpolated radiosity is too coarse to read: a gather ray that lands closer than
/// `factor` times the size `sqrt(A_j)` of the patch it hits reads, instead of the interpolated
/// `B - E` there, a second gather at the hit point: `rho_j (H_direct(y) + H_indirect(y))` with
/// `shadow_rays` per emitting surface and `gather_rays` rays reading the interpolated solution
/// (a two-level final gather, Lischinski, Tampieri & Greenberg 1993). Near a contact (a point
/// beside a block) this removes the discretisation error of the patches it sees at close range.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct NearField {
    pub factor: f64,
    pub gather_rays: u32,
    pub shadow_rays: u32,
    /// Levels of second gathers (1: the second gather reads the interpolated solution).
    pub depth: u32,
}

/// The irradiance a receiving point gathers, split as the light arrives.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(crate) struct Gathered {
    /// From the light sources, with its variance; `shadow_rays` counts the rays cast against
    /// the mesh toward emitting surfaces (point-source feelers are the caller's).
    pub direct: Irradiance,
    /// From the solved radiosity less emission, W/m², and the variance of that mean.
    pub indirect: Rgb,
    pub indirect_variance: Rgb,
    pub gather_rays: u64,
    /// Gather rays that met a back side (a receiver inside a solid sees mostly back sides).
    pub back_hits: u64,
}

/// The irradiance at receiver `at` (module doc): the direct term of every source in turn with
/// `shadow_rays` rays per emitting surface, and the indirect term from `gather_rays`
/// stratified cosine-weighted rays reading the Gouraud-interpolated radiosity less emission.
/// A receiver on a patch (`at.patch`) casts from the patch without offset (its own patch is
/// skipped); a receiver off the mesh (a calculation point) casts from an origin offset along
/// `at.geometric`. `sees_point(target)` answers shadow rays toward point sources (off the mesh).
#[allow(clippy::too_many_arguments)]
pub(crate) fn gather_irradiance(
    solved: &Solved,
    trace: &Tracer,
    sources: &[Light<'_>],
    at: &Receiver,
    gather_rays: u32,
    shadow_rays: u32,
    near: Option<NearField>,
    second: bool,
    sees_point: &mut dyn FnMut(&Target) -> Rgb,
    rng: &mut Pcg32,
) -> Gathered {
    let (x, n, geometric) = (at.point, at.normal, at.geometric);
    // The light sources in turn (`light::sources`: the emitting surfaces, then the point
    // lights), adding up in one estimate. A target on a patch is a point of an emitting
    // surface: a shadow ray against the mesh, cast and counted here (S per surface). A target
    // off the mesh is a point source, answered by `sees_point`.
    let mut direct = Irradiance::default();
    let mut cast = 0;
    for source in sources {
        // A second-level receiver of a near-field gather (`second`) takes the sources' cheaper
        // sampled estimate: its value is one of many averaged by the level above.
        let add = if second {
            Light::add_sampled_irradiance
        } else {
            Light::add_irradiance
        };
        add(
            source,
            at,
            shadow_rays,
            &mut |q| match (q.patch, at.patch) {
                (Some(patch), Some(own)) => {
                    cast += 1;
                    trace.transmittance(x, own, q.point, patch)
                }
                (Some(patch), None) => {
                    cast += 1;
                    let origin = trace.offset_origin(x, geometric, q.point - x);
                    trace.transmittance_to_patch(origin, q.point, patch)
                }
                (None, _) => sees_point(q),
            },
            rng,
            &mut direct,
        );
    }
    direct.shadow_rays = cast;

    let (t, b) = orthonormal_basis(n);
    let (rows, cols) = strata(gather_rays);
    // Per ray, the radiosity it gathers less emission, W/m^2 (an irradiance estimate).
    let mut values = vec![Rgb::ZERO; gather_rays as usize];
    let mut cast = 0;
    let mut back_hits = 0;
    for (k, value) in values.iter_mut().enumerate() {
        let (row, col) = (k as u32 / cols, k as u32 % cols);
        let u = DVec2::new(
            (f64::from(col) + rng.next_f64()) / f64::from(cols),
            (f64::from(row) + rng.next_f64()) / f64::from(rows),
        );
        let local = cosine_hemisphere(u);
        let dir = (local.x * t + local.y * b + local.z * n).normalize();
        let ray = Ray::new(trace.offset_origin(x, geometric, dir), dir);
        cast += 1;
        let hit = match at.patch {
            Some(own) => trace.closest_hit_except(&ray, 0.0, f64::INFINITY, own),
            None => trace.closest_hit(&ray, 0.0, f64::INFINITY),
        };
        let Some(hit) = hit else {
            continue;
        };
        let y = SurfacePoint::of_hit(solved, trace, &hit);
        let glass = trace.mesh().has_clear_glass();
        if !y.front {
            if glass && trace.mesh().pane(y.patch).is_clear() {
                *value = beyond_panes(solved, trace, &ray, &hit);
            } else {
                back_hits += 1;
            }
            continue;
        }
        let j = y.patch as usize;
        if sources.iter().any(|s| s.samples_radiosity_of(y.patch)) {
            continue; // a diffusing pane's face, sampled as a source (`light::pane_sources`)
        }
        if let Some(nf) = near {
            if hit.t < nf.factor * solved.mesh.patches[j].area.sqrt() {
                let rho = solved.reflectance[j];
                if rho.iter().all(|&r| r <= 0.0) {
                    continue;
                }
                let normal = solved.mesh.patches[j].normal;
                let at_y = Receiver {
                    point: y.point,
                    normal,
                    geometric: normal,
                    patch: Some(y.patch),
                };
                let second = gather_irradiance(
                    solved,
                    trace,
                    sources,
                    &at_y,
                    nf.gather_rays,
                    nf.shadow_rays,
                    (nf.depth > 1).then_some(NearField {
                        depth: nf.depth - 1,
                        ..nf
                    }),
                    true,
                    &mut |q| {
                        trace.transmittance_from(
                            trace.offset_origin(y.point, normal, q.point - y.point),
                            q.point,
                        )
                    },
                    rng,
                );
                cast += second.gather_rays + second.direct.shadow_rays;
                *value = rho * (second.direct.value + second.indirect);
                continue;
            }
        }
        let b_y = y.interpolate(&solved.vertex_radiosity);
        let e_y = solved.emission[j];
        *value = (b_y - e_y).map(|v| v.max(0.0));
        if glass {
            *value += beyond_panes(solved, trace, &ray, &hit);
        }
    }
    let (mean, var_mean) = stratified_mean(&values, cols);
    Gathered {
        direct,
        indirect: mean,
        indirect_variance: var_mean,
        gather_rays: cast,
        back_hits,
    }
}

/// The `rows x cols` strata of `n` hemisphere rays: `rows` the largest divisor of `n` not
/// above `sqrt(n)` (8 x 8 for 64; a prime `n` gives one row of `n`).
pub(crate) fn strata(n: u32) -> (u32, u32) {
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
pub(crate) fn stratified_mean(values: &[Rgb], cols: u32) -> (Rgb, Rgb) {
    let n = values.len();
    let mut mean = Rgb::ZERO;
    for &v in values {
        mean += v / n as f64;
    }
    let mut var = Rgb::ZERO;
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
            let m = group.iter().copied().sum::<Rgb>() / g as f64;
            let ss: Rgb = group.iter().map(|&v| (v - m).map(|d| d.powi(2))).sum();
            var += ss * g as f64 / (g as f64 - 1.0);
        }
    }
    (mean, var / (n * n) as f64)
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
        let v = |x: &[f64]| {
            x.iter()
                .map(|&a| Rgb::new(a, 2.0 * a, 0.0))
                .collect::<Vec<_>>()
        };
        let (mean, var) = stratified_mean(&v(&[1.0, 3.0, 5.0, 7.0]), 4);
        assert_eq!((mean[0], var[0], var[1], var[2]), (4.0, 0.5, 2.0, 0.0));
        // An odd row closes with a triple: (1, 2, 6) has mean 3 and sum of squares 14, times
        // 3/2, over 3^2.
        let (mean, var) = stratified_mean(&v(&[1.0, 2.0, 6.0]), 3);
        assert!((mean[0] - 3.0).abs() < 1e-15 && (var[0] - 21.0 / 9.0).abs() < 1e-14);
        // Constant values: no variance; one value: none stated.
        assert_eq!(stratified_mean(&v(&[2.0; 6]), 3).1, Rgb::ZERO);
        assert_eq!(
            stratified_mean(&v(&[5.0]), 1),
            (Rgb::new(5.0, 10.0, 0.0), Rgb::ZERO)
        );
    }
}
