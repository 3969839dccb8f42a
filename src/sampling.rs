//! Reproducible random numbers and the sample warps the Monte Carlo methods share.
//!
//! Every estimator seeds one [`Pcg32`] per unit of work (per patch row, per pixel) from the
//! user's seed and the unit's index, so results are the same bits for any thread count.

use glam::{DVec2, DVec3};

/// PCG32 (O'Neill 2014, "PCG: a family of simple fast space-efficient statistically good
/// algorithms for random number generation"), XSH-RR output on a 64-bit LCG.
#[derive(Clone, Debug)]
pub struct Pcg32 {
    state: u64,
    inc: u64,
}

impl Pcg32 {
    const MULT: u64 = 6364136223846793005;

    /// A generator for `stream` (e.g. a patch index) under the user's `seed`.
    pub fn new(seed: u64, stream: u64) -> Pcg32 {
        let mut rng = Pcg32 {
            state: 0,
            inc: (stream << 1) | 1,
        };
        rng.next_u32();
        rng.state = rng.state.wrapping_add(splitmix64(seed));
        rng.next_u32();
        rng
    }

    pub fn next_u32(&mut self) -> u32 {
        let old = self.state;
        self.state = old.wrapping_mul(Self::MULT).wrapping_add(self.inc);
        let xorshifted = (((old >> 18) ^ old) >> 27) as u32;
        let rot = (old >> 59) as u32;
        xorshifted.rotate_right(rot)
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn next_f64(&mut self) -> f64 {
        let hi = (self.next_u32() as u64) << 21;
        let lo = (self.next_u32() >> 11) as u64;
        ((hi | lo) as f64) * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform integer in [0, n), n > 0 (Lemire's nearly-divisionless method without the
    /// rejection step's bias: the bias is below 2^-32 * n, negligible for our n).
    pub fn below(&mut self, n: u32) -> u32 {
        ((self.next_u32() as u64 * n as u64) >> 32) as u32
    }
}

/// SplitMix64 finaliser (Steele et al. 2014), to decorrelate nearby seeds.
pub fn splitmix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E3779B97F4A7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D049BB133111EB);
    x ^ (x >> 31)
}

/// An orthonormal basis `(t, b)` completing unit `n` (Duff et al. 2017, "Building an
/// orthonormal basis, revisited"); `(t, b, n)` is right-handed.
pub fn orthonormal_basis(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    (
        DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x),
        DVec3::new(b, sign + n.y * n.y * a, -n.y),
    )
}

/// Cosine-weighted direction about +z from `u` in [0,1)^2 (Malley's method: concentric disk
/// of Shirley & Chiu 1997, lifted to the hemisphere); pdf = cos(theta) / pi.
pub fn cosine_hemisphere(u: DVec2) -> DVec3 {
    let d = concentric_disk(u);
    let z = (1.0 - d.length_squared()).max(0.0).sqrt();
    DVec3::new(d.x, d.y, z)
}

/// Area-preserving map of the unit square onto the unit disk (Shirley & Chiu 1997).
pub fn concentric_disk(u: DVec2) -> DVec2 {
    let o = 2.0 * u - DVec2::ONE;
    if o.x == 0.0 && o.y == 0.0 {
        return DVec2::ZERO;
    }
    let (r, theta) = if o.x.abs() > o.y.abs() {
        (o.x, std::f64::consts::FRAC_PI_4 * (o.y / o.x))
    } else {
        (
            o.y,
            std::f64::consts::FRAC_PI_2 - std::f64::consts::FRAC_PI_4 * (o.x / o.y),
        )
    };
    r * DVec2::new(theta.cos(), theta.sin())
}

/// Uniform point on triangle `(a, b, c)` from `u` in [0,1)^2 (the square-root warp, which keeps
/// stratification of `u` as strata of equal area).
pub fn uniform_triangle(u: DVec2, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let s = u.x.sqrt();
    let b0 = 1.0 - s;
    let b1 = u.y * s;
    a * b0 + b * b1 + c * (1.0 - b0 - b1)
}

/// `k x k` jittered strata of the unit square paired through a random permutation: the pair
/// `(u_s, u_perm[s])` for each stratum `s`, so both ends of a bundle of shadow rays are
/// stratified (Wallace, Elmquist & Haines 1989). Draws the permutation, then per pair the
/// two jitters of `u_s` and the two of `u_perm[s]`, in that order.
pub fn paired_strata(k: usize, rng: &mut Pcg32) -> Vec<(DVec2, DVec2)> {
    let n = k * k;
    let mut perm: Vec<usize> = (0..n).collect();
    for s in (1..n).rev() {
        perm.swap(s, rng.below(s as u32 + 1) as usize);
    }
    let mut stratum = |s: usize| {
        DVec2::new(
            ((s % k) as f64 + rng.next_f64()) / k as f64,
            ((s / k) as f64 + rng.next_f64()) / k as f64,
        )
    };
    perm.iter()
        .enumerate()
        .map(|(s, &t)| {
            let a = stratum(s);
            (a, stratum(t))
        })
        .collect()
}

/// Points of a convex patch (planar, corners in order), the one point-on-patch sampler of the
/// crate: the fan triangles `(c_0, c_k, c_k+1)` with their cumulative area fractions.
///
/// [`PatchSampler::point`] is area-uniform and keeps strata: `u.x` picks a triangle by area and
/// is rescaled inside it, so strata of `u` map to strata of equal area. [`PatchSampler::point_in`]
/// with [`PatchSampler::triangle_at`] draws the triangle from a number of its own.
/// [`PatchSampler::point_with_density`] is the bilinear map of a quad with its Jacobian.
#[derive(Clone, Debug)]
pub struct PatchSampler {
    corners: Vec<DVec3>,
    /// Cumulative area fraction of each fan triangle, the last exactly 1 (NaN for a patch of
    /// zero area).
    cumulative: Vec<f64>,
    area: f64,
}

impl PatchSampler {
    /// The sampler of the convex polygon `corners` (at least 3).
    pub fn new(corners: &[DVec3]) -> PatchSampler {
        let areas: Vec<f64> = (1..corners.len() - 1)
            .map(|k| {
                0.5 * (corners[k] - corners[0])
                    .cross(corners[k + 1] - corners[0])
                    .length()
            })
            .collect();
        let area: f64 = areas.iter().sum();
        let mut acc = 0.0;
        let cumulative = areas
            .iter()
            .map(|a| {
                acc += a;
                acc / area
            })
            .collect();
        PatchSampler {
            corners: corners.to_vec(),
            cumulative,
            area,
        }
    }

    /// The corners, in order.
    pub fn corners(&self) -> &[DVec3] {
        &self.corners
    }

    /// The area (sum of the fan triangles' areas).
    pub fn area(&self) -> f64 {
        self.area
    }

    /// The fan triangle that `pick` in [0, 1) falls in, by area.
    pub fn triangle_at(&self, pick: f64) -> usize {
        self.cumulative
            .partition_point(|&c| c <= pick)
            .min(self.cumulative.len() - 1)
    }

    /// The uniform point of fan triangle `k` for `u` in [0,1)^2 ([`uniform_triangle`]).
    pub fn point_in(&self, k: usize, u: DVec2) -> DVec3 {
        uniform_triangle(u, self.corners[0], self.corners[k + 1], self.corners[k + 2])
    }

    /// The area-uniform point for `u` in [0,1)^2: `u.x` picks the fan triangle and is rescaled
    /// to [0, 1) inside its interval, so strata of `u` stay strata of equal area.
    pub fn point(&self, u: DVec2) -> DVec3 {
        if self.cumulative.len() == 1 {
            return self.point_in(0, u);
        }
        let k = self.triangle_at(u.x);
        let lo = if k == 0 { 0.0 } else { self.cumulative[k - 1] };
        let width = self.cumulative[k] - lo;
        let ux = if width > 0.0 {
            ((u.x - lo) / width).clamp(0.0, 1.0 - f64::EPSILON)
        } else {
            0.0
        };
        self.point_in(k, DVec2::new(ux, u.y))
    }

    /// An area-uniform point from three draws of `rng`: the triangle, then the point in it.
    pub fn point_random(&self, rng: &mut Pcg32) -> DVec3 {
        let k = self.triangle_at(rng.next_f64());
        self.point_in(k, DVec2::new(rng.next_f64(), rng.next_f64()))
    }

    /// A point for `u` in [0,1)^2 with its area density up to a constant factor of the patch:
    /// a quad's bilinear map with its Jacobian `|dp/du x dp/dv|` (so a jittered grid of `u`
    /// stays a grid of the quad), an area-uniform point (density 1) otherwise.
    pub fn point_with_density(&self, u: DVec2) -> (DVec3, f64) {
        if let [a, b, c, d] = self.corners[..] {
            let (u, v) = (u.x, u.y);
            let p = (1.0 - u) * (1.0 - v) * a + u * (1.0 - v) * b + u * v * c + (1.0 - u) * v * d;
            let du = (1.0 - v) * (b - a) + v * (c - d);
            let dv = (1.0 - u) * (d - a) + u * (c - b);
            (p, du.cross(dv).length())
        } else {
            (self.point(u), 1.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_right_handed() {
        for n in [
            DVec3::Z,
            -DVec3::Z,
            DVec3::X,
            DVec3::new(0.3, -0.4, 0.866).normalize(),
        ] {
            let (t, b) = orthonormal_basis(n);
            assert!((t.length() - 1.0).abs() < 1e-12 && (b.length() - 1.0).abs() < 1e-12);
            assert!(t.dot(n).abs() < 1e-12 && b.dot(n).abs() < 1e-12 && t.dot(b).abs() < 1e-12);
            assert!((t.cross(b) - n).length() < 1e-12, "n = {n}");
        }
    }

    #[test]
    fn cosine_hemisphere_mean_cosine_is_two_thirds() {
        // E[cos theta] under pdf cos/pi is 2/3.
        let mut rng = Pcg32::new(7, 0);
        let n = 200_000;
        let mean: f64 = (0..n)
            .map(|_| cosine_hemisphere(DVec2::new(rng.next_f64(), rng.next_f64())).z)
            .sum::<f64>()
            / n as f64;
        assert!((mean - 2.0 / 3.0).abs() < 3e-3, "mean cos {mean}");
    }

    #[test]
    fn streams_differ_and_repeat() {
        let a: Vec<u32> = (0..4)
            .map({
                let mut r = Pcg32::new(1, 0);
                move |_| r.next_u32()
            })
            .collect();
        let b: Vec<u32> = (0..4)
            .map({
                let mut r = Pcg32::new(1, 1);
                move |_| r.next_u32()
            })
            .collect();
        let a2: Vec<u32> = (0..4)
            .map({
                let mut r = Pcg32::new(1, 0);
                move |_| r.next_u32()
            })
            .collect();
        assert_ne!(a, b);
        assert_eq!(a, a2);
    }

    #[test]
    fn patch_sampler_is_area_uniform_and_keeps_strata() {
        // A quad whose fan triangles have areas 1 and 3 (total 4).
        let q = [
            DVec3::ZERO,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 2.0, 0.0),
            DVec3::new(-2.0, 2.0, 0.0),
        ];
        let s = PatchSampler::new(&q);
        assert_eq!(s.area(), 4.0);
        assert_eq!((s.triangle_at(0.2499), s.triangle_at(0.25)), (0, 1));
        // The first quarter of u.x covers the first triangle, the rest the second.
        let in_first = |p: DVec3| p.x >= 0.0 && p.y <= 2.0 * p.x + 1e-12;
        assert!(in_first(s.point(DVec2::new(0.2, 0.7))));
        assert!(!in_first(s.point(DVec2::new(0.3, 0.7))));
        // The mean of stratified points is the area centroid.
        let centroid = (1.0 * (q[0] + q[1] + q[2]) + 3.0 * (q[0] + q[2] + q[3])) / 12.0;
        let m = 64;
        let mut mean = DVec3::ZERO;
        for i in 0..m {
            for j in 0..m {
                let u = DVec2::new((i as f64 + 0.5) / m as f64, (j as f64 + 0.5) / m as f64);
                mean += s.point(u) / (m * m) as f64;
            }
        }
        assert!((mean - centroid).length() < 1e-3, "{mean} vs {centroid}");
        // A triangle passes u through unchanged.
        let t = PatchSampler::new(&q[..3]);
        let u = DVec2::new(1.0 - 0.5 * f64::EPSILON, 0.5);
        assert_eq!(t.point(u), uniform_triangle(u, q[0], q[1], q[2]));
    }

    #[test]
    fn bilinear_density_integrates_to_the_area() {
        // A trapezoid: the mean of the Jacobian over the unit square is its area, 2.
        let q = [
            DVec3::ZERO,
            DVec3::new(3.0, 0.0, 0.0),
            DVec3::new(2.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
        ];
        let s = PatchSampler::new(&q);
        let m = 32;
        let mut mean = 0.0;
        for i in 0..m {
            for j in 0..m {
                let u = DVec2::new((i as f64 + 0.5) / m as f64, (j as f64 + 0.5) / m as f64);
                mean += s.point_with_density(u).1 / (m * m) as f64;
            }
        }
        assert!((mean - 2.0).abs() < 1e-12, "{mean}");
    }
}
