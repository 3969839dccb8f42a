//! Analytic spheres: a numerically stable ray/sphere test and the sphereflake.
//!
//! Intersection (Haines, Günther & Akenine-Möller 2019, "Precision improvements for ray/sphere
//! intersection", Ray Tracing Gems ch. 7): with `f = o - c` and unit `d`, the discriminant is
//! `r^2 - |f - (f.d) d|^2` (no cancellation of two large squares), and the roots are
//! `q = -(f.d) - sign(f.d) sqrt(disc)`, `t = (|f|^2 - r^2) / q` and `t = q` (no cancellation
//! in the near root). Error: a few ulp of `|f|` in `t` for any distance and radius, where the
//! textbook formula loses `(|f| / r)^2` ulp.
//!
//! Sphereflake (Haines 1987, "A proposal for standard graphics environments", the SPD
//! `balls` scene): a sphere carrying 9 children of a third of its radius touching it — 6
//! around its equator and 3 above, tilted — recursively; level `L` has `(9^(L+1) - 1) / 8`
//! spheres (7381 at level 4).

use glam::DVec3;

use crate::sampling::orthonormal_basis;
use crate::trace::Ray;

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

/// The sphereflake of `level` (0: one sphere) on a base sphere at `center` with `radius`,
/// its "up" along `axis` (unit): `(9^(level+1) - 1) / 8` spheres, parents before children.
pub fn sphereflake(center: DVec3, radius: f64, axis: DVec3, level: u32) -> Vec<Sphere> {
    let mut out = Vec::new();
    grow(center, radius, axis.normalize(), level, &mut out);
    out
}

fn grow(center: DVec3, radius: f64, axis: DVec3, level: u32, out: &mut Vec<Sphere>) {
    out.push(Sphere { center, radius });
    if level == 0 {
        return;
    }
    let (t, b) = orthonormal_basis(axis);
    let child = radius / 3.0;
    // 6 children around the equator (elevation 0), 3 above at elevation 60 degrees, offset by
    // 30 degrees in azimuth: the SPD layout.
    let dirs = (0..6)
        .map(|k| (0.0f64, f64::from(k) * 60.0))
        .chain((0..3).map(|k| (60.0f64, 30.0 + f64::from(k) * 120.0)));
    for (elev, azim) in dirs {
        let (e, a) = (elev.to_radians(), azim.to_radians());
        let dir = (e.cos() * (a.cos() * t + a.sin() * b) + e.sin() * axis).normalize();
        grow(center + (radius + child) * dir, child, dir, level - 1, out);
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

    #[test]
    fn sphereflake_counts_and_tangency() {
        let flake = sphereflake(DVec3::ZERO, 1.0, DVec3::Z, 4);
        assert_eq!(flake.len(), 7381);
        let one = sphereflake(DVec3::ZERO, 1.0, DVec3::Z, 1);
        assert_eq!(one.len(), 10);
        for c in &one[1..] {
            let gap = (c.center - one[0].center).length() - (1.0 + c.radius);
            assert!(gap.abs() < 1e-12, "child touches its parent: gap {gap}");
        }
        for (i, a) in one[1..].iter().enumerate() {
            for b in &one[i + 2..] {
                let d = (a.center - b.center).length();
                assert!(
                    d >= a.radius + b.radius - 1e-12,
                    "siblings overlap: {a:?} {b:?}"
                );
            }
        }
    }
}
