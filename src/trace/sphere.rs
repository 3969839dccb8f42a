//! Analytic spheres: the numerically stable ray/sphere test, and the tessellation the radiosity
//! pass meshes in their place.
//!
//! Intersection (Haines, Günther & Akenine-Möller 2019, "Precision improvements for ray/sphere
//! intersection", Ray Tracing Gems ch. 7): with `f = o - c` and unit `d`, the discriminant is
//! `r^2 - |f - (f.d) d|^2` (no cancellation of two large squares), and the roots are
//! `q = -(f.d) - sign(f.d) sqrt(disc)`, `t = (|f|^2 - r^2) / q` and `t = q` (no cancellation
//! in the near root). Error: a few ulp of `|f|` in `t` for any distance and radius, where the
//! textbook formula loses `(|f| / r)^2` ulp.
//!
//! Tessellation ([`Sphere::tessellate`]): a latitude-longitude polyhedron inscribed in the
//! sphere, `segments` around and `segments / 2` bands from pole to pole (planar isosceles
//! trapezoids, triangles at the poles), counter-clockwise seen from outside. Inscribed, so every
//! point of the sphere lies outside it and a ray leaving the sphere's surface into the outer
//! hemisphere never meets its own facets. Its area falls short of `4 pi r^2` by a relative
//! `~ 5 pi^2 / (6 segments^2)` (0.80% at the default 32; [`Sphere::tessellated_area`] is exact).

use glam::DVec3;

use super::Ray;

/// Fewest segments around a tessellated sphere.
pub const MIN_SEGMENTS: u32 = 4;
/// Most segments around a tessellated sphere.
pub const MAX_SEGMENTS: u32 = 1024;

/// A sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sphere {
    pub center: DVec3,
    pub radius: f64,
}

impl Sphere {
    /// The two ray parameters where `ray` (unit direction) meets the sphere, near first, or
    /// None when it misses (a tangent ray counts as a double root).
    pub fn roots(&self, ray: &Ray) -> Option<(f64, f64)> {
        let f = ray.origin - self.center;
        let fd = f.dot(ray.dir);
        let perp = f - fd * ray.dir;
        let r2 = self.radius * self.radius;
        let disc = r2 - perp.length_squared();
        if disc < 0.0 || disc.is_nan() {
            return None;
        }
        let q = -fd - disc.sqrt().copysign(fd);
        let c = f.length_squared() - r2;
        if q == 0.0 {
            // Origin at the centre-tangent degenerate case: f.d = 0 and disc = 0.
            return Some((0.0, 0.0));
        }
        let (a, b) = (c / q, q);
        Some(if a <= b { (a, b) } else { (b, a) })
    }

    /// The nearest ray parameter in `(t_min, t_max)` where `ray` meets the sphere.
    pub fn intersect(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let (a, b) = self.roots(ray)?;
        [a, b].into_iter().find(|&t| t > t_min && t < t_max)
    }

    /// The outward unit normal at point `p` of the sphere.
    pub fn normal(&self, p: DVec3) -> DVec3 {
        (p - self.center) / self.radius
    }

    /// The point at polar angle `theta` from +z and azimuth `phi`.
    fn at(&self, theta: f64, phi: f64) -> DVec3 {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        self.center + self.radius * DVec3::new(st * cp, st * sp, ct)
    }

    /// The inscribed latitude-longitude polyhedron (see the module doc): `segments` (even,
    /// within [`MIN_SEGMENTS`]..=[`MAX_SEGMENTS`], clamped and rounded up to even) faces around,
    /// `segments / 2` bands; faces counter-clockwise seen from outside, vertices on the sphere.
    pub fn tessellate(&self, segments: u32) -> Vec<Vec<DVec3>> {
        let around = segments
            .clamp(MIN_SEGMENTS, MAX_SEGMENTS)
            .next_multiple_of(2);
        let bands = around / 2;
        let theta = |k: u32| std::f64::consts::PI * f64::from(k) / f64::from(bands);
        let phi = |k: u32| std::f64::consts::TAU * f64::from(k % around) / f64::from(around);
        let mut faces = Vec::with_capacity((around * bands) as usize);
        for b in 0..bands {
            let (t0, t1) = (theta(b), theta(b + 1));
            for a in 0..around {
                let (p0, p1) = (phi(a), phi(a + 1));
                // Seen from outside with +z up, increasing phi runs counter-clockwise and
                // increasing theta runs down: (t0,p0) -> (t1,p0) -> (t1,p1) -> (t0,p1).
                let face = if b == 0 {
                    vec![self.at(0.0, 0.0), self.at(t1, p0), self.at(t1, p1)]
                } else if b == bands - 1 {
                    vec![
                        self.at(t0, p0),
                        self.at(std::f64::consts::PI, 0.0),
                        self.at(t0, p1),
                    ]
                } else {
                    vec![
                        self.at(t0, p0),
                        self.at(t1, p0),
                        self.at(t1, p1),
                        self.at(t0, p1),
                    ]
                };
                faces.push(face);
            }
        }
        faces
    }

    /// The exact area of [`Sphere::tessellate`]`(segments)`.
    pub fn tessellated_area(&self, segments: u32) -> f64 {
        self.tessellate(segments)
            .iter()
            .map(|f| {
                (1..f.len() - 1)
                    .map(|k| 0.5 * (f[k] - f[0]).cross(f[k + 1] - f[0]).length())
                    .sum::<f64>()
            })
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tessellation_is_inscribed_outward_and_closed() {
        let s = Sphere {
            center: DVec3::new(1.0, -2.0, 0.5),
            radius: 0.7,
        };
        for segments in [4, 9, 32, 64] {
            let faces = s.tessellate(segments);
            let around = segments.next_multiple_of(2);
            assert_eq!(faces.len() as u32, around * around / 2);
            let mut volume = 0.0;
            for f in &faces {
                for v in f {
                    assert!(((*v - s.center).length() - s.radius).abs() < 1e-14);
                }
                let n = (f[1] - f[0]).cross(f[2] - f[0]);
                let c = f.iter().copied().sum::<DVec3>() / f.len() as f64;
                assert!(n.dot(c - s.center) > 0.0, "faces point outward");
                if f.len() == 4 {
                    let off = (f[3] - f[0]).dot(n.normalize());
                    assert!(off.abs() < 1e-14, "planar quad: {off}");
                }
                for k in 1..f.len() - 1 {
                    volume +=
                        (f[0] - s.center).dot((f[k] - s.center).cross(f[k + 1] - s.center)) / 6.0;
                }
            }
            // Closed and consistently wound: the signed volume is that of the polyhedron,
            // a little below the sphere's.
            let ball = 4.0 / 3.0 * std::f64::consts::PI * s.radius.powi(3);
            assert!(
                volume > 0.0 && volume < ball,
                "{segments}: {volume} vs {ball}"
            );
            let deficit = 1.0 - s.tessellated_area(segments) / (4.0 * std::f64::consts::PI * 0.49);
            let predicted = 5.0 * std::f64::consts::PI.powi(2) / (6.0 * f64::from(around).powi(2));
            if around >= 32 {
                assert!(
                    (deficit / predicted - 1.0).abs() < 0.03,
                    "{segments}: area deficit {deficit} vs ~{predicted}"
                );
            }
        }
    }

    #[test]
    fn far_small_spheres_are_hit_accurately() {
        // A sphere of radius 1 at distance 1e7: the textbook discriminant b^2 - c loses all
        // digits (1e14 - (1e14 - 1)); the stable one keeps t to ~1e-9 relative.
        let s = Sphere {
            center: DVec3::new(0.0, 0.0, 1e7),
            radius: 1.0,
        };
        let ray = Ray::new(DVec3::new(0.5, 0.0, 0.0), DVec3::Z);
        let (a, b) = s.roots(&ray).expect("hits");
        let h = (1.0f64 - 0.25).sqrt();
        assert!(
            (a - (1e7 - h)).abs() < 1e-8 && (b - (1e7 + h)).abs() < 1e-8,
            "{a} {b}"
        );
        // From inside: one root behind, one ahead.
        let inside = Ray::new(s.center, DVec3::X);
        assert_eq!(s.intersect(&inside, 0.0, f64::INFINITY), Some(1.0));
        assert!(s
            .roots(&Ray::new(DVec3::new(1.5, 0.0, 0.0), DVec3::Z))
            .is_none());
    }
}
