//! Values at calculation points: a final gather at the point itself (Reichert 1992), the same
//! estimator the renderer shades with ([`crate::render::gather`]), on a receiver off the mesh.
//!
//! At point `x` with unit normal `n` the irradiance is `H(x) = H_direct(x) + H_indirect(x)`:
//! - `H_direct`: every light source of the scene ([`crate::light::sources`]). Emitting surfaces
//!   give `sum_S E_S F_S V_S` with `F_S` the exact point-to-polygon factor of each of their
//!   patches and `V_S` the visible fraction of [`CalcOptions::shadow_rays`] stratified shadow
//!   rays spread over the surface by factor: exact where a surface is wholly visible or wholly
//!   hidden, the successive-difference variance `(E_S F_S)^2 Var(p)` in penumbra. Point lights give
//!   `I cos / r^2` behind one shadow ray each (exact). The faces of diffusing panes are
//!   secondary sources of their solved `B - E`, per patch, sampled the same way
//!   ([`crate::light::Light::Panes`], [`crate::pipeline::calculation_sources`]).
//! - `H_indirect`: `(1/N) sum_k (B(y_k) - E(y_k))` over [`CalcOptions::gather_rays`] `N`
//!   cosine-weighted rays, stratified, `B(y)` the Gouraud-interpolated radiosity where ray `k`
//!   lands (0 on a diffusing pane's face: its light is in `H_direct`); its variance by
//!   collapsed strata.
//!
//! The stated standard error is `sqrt(Var_direct + Var_indirect)` per channel: the sampling
//! noise of this point's estimate. What it does not include is the discretisation and
//! form-factor error of the solved radiosity the indirect term reads, which enters one bounce
//! removed (the report's `radiosity_std_error` bounds its Monte Carlo part). A two-sided
//! point gathers both sides and adds them (variances add).
//!
//! Every point has its own random stream `Pcg32::new(seed, k)` (`k` its index over all objects
//! in order), so the values do not depend on the thread count.
//!
//! Each point is sampled adaptively ([`CalcOptions`]): rounds of `N` gather rays and `S`
//! shadow rays per emitting surface, quadrupling the total of the noisier term (every round's
//! rays pooled), until the
//! stated standard error of the point's value is at most `tolerance` times the value, or both
//! counts reach `max_rays` (the point is then reported `converged: false`). A fully lit point
//! stops at once when its indirect term is smooth; a penumbra point takes more shadow rays.
//!
//! | parameter | meaning | default | effect |
//! |---|---|---|---|
//! | `tolerance` | relative standard error of each point's value | 2.5e-3 | time ~ tolerance^-2 where noise dominates |
//! | `max_rays` | cap on gather rays and on shadow rays per surface, per point | 65536 | bounds the time of a penumbra or dark point |

use glam::DVec3;
use rayon::prelude::*;

use super::{scalar, CalcPoint, Calculation};
use crate::color::Rgb;
use crate::light::{Light, Receiver};
use crate::pipeline::Solved;
use crate::render::gather::{gather_irradiance, NearField};
use crate::sampling::Pcg32;
use crate::trace::Tracer;

/// Where a gather ray reads a second gather instead of the interpolated radiosity: a hit
/// within 2 patch sizes of the point, 2 gather rays and 2 shadow rays per emitting surface at
/// the hit, two levels deep. Measured on the Cornell box floor (`cargo run --release --example
/// calc_points`, defaults): the points 2-25 mm from the blocks read 0.57% RMS (1.50% max)
/// against 1.96% (7.9%) without it; the clear points 0.28% (0.94%).
const NEAR_FIELD: NearField = NearField {
    factor: 2.0,
    gather_rays: 2,
    shadow_rays: 2,
    depth: 2,
};

/// Default relative standard error each point is sampled to.
pub const DEFAULT_TOLERANCE: f64 = 2.5e-3;
/// Gather rays and shadow rays a point starts with.
pub const START_GATHER_RAYS: u32 = 256;
pub const START_SHADOW_RAYS: u32 = 256;
/// Default cap on either count per point (and side).
pub const DEFAULT_MAX_RAYS: u32 = 65_536;

/// How calculation points are evaluated: each point is sampled until the standard error of
/// its value is at most `tolerance` times the value, or both ray counts reach `max_rays`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalcOptions {
    /// Relative standard error to reach, in (0, 1).
    pub tolerance: f64,
    /// Cap on gather rays and on shadow rays per emitting surface, per point and side.
    pub max_rays: u32,
    pub seed: u64,
}

impl Default for CalcOptions {
    fn default() -> CalcOptions {
        CalcOptions {
            tolerance: DEFAULT_TOLERANCE,
            max_rays: DEFAULT_MAX_RAYS,
            seed: 1,
        }
    }
}

/// The value at one calculation point, W/m² per channel (the scene's units of exitance).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PointValue {
    pub irradiance: Rgb,
    /// Standard error of `irradiance` (sampling noise, module doc).
    pub std_error: Rgb,
    /// From the light sources, with its standard error.
    pub direct: Rgb,
    pub direct_std_error: Rgb,
    /// Reflected by the scene's surfaces, with its standard error.
    pub indirect: Rgb,
    pub indirect_std_error: Rgb,
    /// Rays cast (gather, and shadow rays toward emitting surfaces and point lights), over
    /// every round of sampling.
    pub rays: u64,
    /// Gather rays and shadow rays per emitting surface over every round (per side).
    pub gather_rays: u32,
    pub shadow_rays: u32,
    /// Whether the stated error met the tolerance (false: stopped at the cap).
    pub converged: bool,
    /// Most gather rays met back sides: the point lies inside a solid (under a block, in a
    /// wall). Such points are reported but left out of the statistics.
    pub enclosed: bool,
}

impl PointValue {
    /// The Rec. 709 scalar of the irradiance ([`super::scalar`]).
    pub fn value(&self) -> f64 {
        scalar(self.irradiance)
    }

    /// The standard error of [`PointValue::value`]: the channels' errors weighted alike (their
    /// noise comes from the same rays, so they are taken as fully correlated: conservative).
    pub fn value_std_error(&self) -> f64 {
        scalar(self.std_error)
    }
}

/// One object's values, in the order of its points.
#[derive(Clone, Debug, PartialEq)]
pub struct CalculationResult {
    pub values: Vec<PointValue>,
    /// Wall time of the object's points, seconds.
    pub seconds: f64,
}

/// One term's estimate pooled over rounds: each round's mean weighted by its ray count, so
/// the pooled mean is the mean of all rays and its variance `sum n_r^2 var_r / (sum n_r)^2`.
#[derive(Clone, Copy, Debug, Default)]
struct Pooled {
    rays: f64,
    sum: Rgb,
    variance: Rgb,
}

impl Pooled {
    fn add(&mut self, rays: u32, mean: Rgb, variance: Rgb) {
        let n = f64::from(rays);
        self.rays += n;
        self.sum += mean * n;
        self.variance += variance * (n * n);
    }

    fn mean(&self) -> Rgb {
        if self.rays > 0.0 {
            self.sum / self.rays
        } else {
            Rgb::ZERO
        }
    }

    fn variance(&self) -> Rgb {
        if self.rays > 0.0 {
            self.variance / (self.rays * self.rays)
        } else {
            Rgb::ZERO
        }
    }
}

/// One side of a point, sampled until its value's standard error is at most `tolerance`
/// times the value: a first round of [`START_GATHER_RAYS`] and [`START_SHADOW_RAYS`], then
/// rounds that add three times the rays so far to the term with the larger variance (its
/// total quadruples, its error halves; up to `max_rays`), every round's rays pooled.
fn one_side(
    solved: &Solved,
    trace: &Tracer,
    sources: &[Light<'_>],
    position: DVec3,
    normal: DVec3,
    options: &CalcOptions,
    rng: &mut Pcg32,
) -> PointValue {
    let cap = options.max_rays.max(1);
    let at = Receiver {
        point: position,
        normal,
        geometric: normal,
        patch: None,
    };
    let (mut direct, mut indirect) = (Pooled::default(), Pooled::default());
    let (mut gather, mut shadow) = (START_GATHER_RAYS.min(cap), START_SHADOW_RAYS.min(cap));
    let (mut total_gather, mut total_shadow) = (0u32, 0u32);
    let (mut rays, mut enclosed) = (0u64, false);
    loop {
        let mut feelers = 0u64;
        let g = gather_irradiance(
            solved,
            trace,
            sources,
            &at,
            gather,
            shadow,
            Some(NEAR_FIELD),
            false,
            &mut |q| {
                feelers += 1;
                let origin = trace.offset_origin(position, normal, q.point - position);
                trace.transmittance_from(origin, q.point)
            },
            rng,
        );
        rays += g.gather_rays + g.direct.shadow_rays + feelers;
        if shadow > 0 {
            direct.add(shadow, g.direct.value, g.direct.variance);
            total_shadow += shadow;
        }
        if gather > 0 {
            if total_gather == 0 {
                enclosed = 2 * g.back_hits > g.gather_rays;
            }
            indirect.add(gather, g.indirect, g.indirect_variance);
            total_gather += gather;
        }
        let sqrt = |v: Rgb| v.map(|x| x.max(0.0).sqrt());
        let (var_d, var_i) = (direct.variance(), indirect.variance());
        let mut v = PointValue {
            irradiance: direct.mean() + indirect.mean(),
            std_error: sqrt(var_d + var_i),
            direct: direct.mean(),
            direct_std_error: sqrt(var_d),
            indirect: indirect.mean(),
            indirect_std_error: sqrt(var_i),
            rays,
            gather_rays: total_gather,
            shadow_rays: total_shadow,
            converged: false,
            enclosed,
        };
        if v.value_std_error() <= options.tolerance * v.value() {
            v.converged = true;
            return v;
        }
        let more = |total: u32| total.saturating_mul(3).min(cap - total);
        (gather, shadow) = (0, 0);
        let direct_heavier = scalar(var_d) > scalar(var_i);
        if direct_heavier && total_shadow < cap {
            shadow = more(total_shadow);
        } else if total_gather < cap {
            gather = more(total_gather);
        } else if total_shadow < cap {
            shadow = more(total_shadow);
        } else {
            return v;
        }
    }
}

/// The value at one point of an object (both sides when `two_sided`).
pub fn point_value(
    solved: &Solved,
    trace: &Tracer,
    sources: &[Light<'_>],
    point: &CalcPoint,
    two_sided: bool,
    options: &CalcOptions,
    rng: &mut Pcg32,
) -> PointValue {
    let front = one_side(
        solved,
        trace,
        sources,
        point.position,
        point.normal,
        options,
        rng,
    );
    if !two_sided {
        return front;
    }
    let back = one_side(
        solved,
        trace,
        sources,
        point.position,
        -point.normal,
        options,
        rng,
    );
    let quad = |a: Rgb, b: Rgb| (a * a + b * b).map(f64::sqrt);
    PointValue {
        irradiance: front.irradiance + back.irradiance,
        std_error: quad(front.std_error, back.std_error),
        direct: front.direct + back.direct,
        direct_std_error: quad(front.direct_std_error, back.direct_std_error),
        indirect: front.indirect + back.indirect,
        indirect_std_error: quad(front.indirect_std_error, back.indirect_std_error),
        rays: front.rays + back.rays,
        gather_rays: front.gather_rays.max(back.gather_rays),
        shadow_rays: front.shadow_rays.max(back.shadow_rays),
        converged: front.converged && back.converged,
        enclosed: front.enclosed && back.enclosed,
    }
}

/// The values of every object of `calculations` on the solved scene, with `sources` its light
/// sources and `trace` a tracer over `solved.mesh`. Points run in parallel; `done(k)` is called
/// with the number of points finished (for progress).
pub fn evaluate(
    solved: &Solved,
    trace: &Tracer,
    sources: &[Light<'_>],
    calculations: &[Calculation],
    options: &CalcOptions,
    done: &(dyn Fn(u64) + Sync),
) -> Vec<CalculationResult> {
    let finished = std::sync::atomic::AtomicU64::new(0);
    let mut first = 0u64;
    let mut out = Vec::with_capacity(calculations.len());
    for calc in calculations {
        let start = std::time::Instant::now();
        let base = first;
        let values: Vec<PointValue> = calc
            .points
            .par_iter()
            .enumerate()
            .map(|(k, p)| {
                let mut rng = Pcg32::new(options.seed, base + k as u64);
                let v = point_value(solved, trace, sources, p, calc.two_sided, options, &mut rng);
                let n = finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
                if n % 64 == 0 {
                    done(n);
                }
                v
            })
            .collect();
        first += calc.points.len() as u64;
        out.push(CalculationResult {
            values,
            seconds: start.elapsed().as_secs_f64(),
        });
    }
    done(first);
    out
}
