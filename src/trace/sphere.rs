//! Analytic spheres: the numerically stable ray/sphere test. The radiosity pass meshes their
//! inscribed tessellation instead ([`meshing::sphere`]).
//!
//! Intersection (Haines, Günther & Akenine-Möller 2019, "Precision improvements for ray/sphere
//! intersection", Ray Tracing Gems ch. 7): with `f = o - c` and unit `d`, the discriminant is
//! `r^2 - |f - (f.d) d|^2` (no cancellation of two large squares), and the roots are
//! `q = -(f.d) - sign(f.d) sqrt(disc)`, `t = (|f|^2 - r^2) / q` and `t = q` (no cancellation
//! in the near root). Error: a few ulp of `|f|` in `t` for any distance and radius, where the
//! textbook formula loses `(|f| / r)^2` ulp.

use glam::DVec3;

use super::Ray;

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
}

#[cfg(test)]
mod tests {
    use super::*;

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
