//! The inscribed latitude-longitude tessellation of a sphere, the surface the radiosity pass
//! meshes in place of an analytic sphere (the ray tracer meets the sphere itself).
//!
//! [`tessellate`]: a polyhedron inscribed in the sphere, `segments` around and `segments / 2`
//! bands from pole to pole (planar isosceles trapezoids, triangles at the poles),
//! counter-clockwise seen from outside. Inscribed, so every point of the sphere lies outside it
//! and a ray leaving the sphere's surface into the outer hemisphere never meets its own facets.
//! Its area falls short of `4 pi r^2` by a relative `~ 5 pi^2 / (6 segments^2)` (0.80% at 32;
//! [`tessellated_area`] is exact).

use glam::DVec3;

/// Fewest segments around a tessellated sphere.
pub const MIN_SEGMENTS: u32 = 4;
/// Most segments around a tessellated sphere.
pub const MAX_SEGMENTS: u32 = 1024;

/// The inscribed latitude-longitude polyhedron of the sphere `center`, `radius` (see the module
/// doc): `segments` (even, within [`MIN_SEGMENTS`]..=[`MAX_SEGMENTS`], clamped and rounded up
/// to even) faces around, `segments / 2` bands; faces counter-clockwise seen from outside,
/// vertices on the sphere.
pub fn tessellate(center: DVec3, radius: f64, segments: u32) -> Vec<Vec<DVec3>> {
    // The point at polar angle `theta` from +z and azimuth `phi`.
    let at = |theta: f64, phi: f64| {
        let (st, ct) = theta.sin_cos();
        let (sp, cp) = phi.sin_cos();
        center + radius * DVec3::new(st * cp, st * sp, ct)
    };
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
                vec![at(0.0, 0.0), at(t1, p0), at(t1, p1)]
            } else if b == bands - 1 {
                vec![at(t0, p0), at(std::f64::consts::PI, 0.0), at(t0, p1)]
            } else {
                vec![at(t0, p0), at(t1, p0), at(t1, p1), at(t0, p1)]
            };
            faces.push(face);
        }
    }
    faces
}

/// The exact area of [`tessellate`]`(center, radius, segments)`.
pub fn tessellated_area(center: DVec3, radius: f64, segments: u32) -> f64 {
    tessellate(center, radius, segments)
        .iter()
        .map(|f| {
            (1..f.len() - 1)
                .map(|k| 0.5 * (f[k] - f[0]).cross(f[k + 1] - f[0]).length())
                .sum::<f64>()
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tessellation_is_inscribed_outward_and_closed() {
        let (center, radius) = (DVec3::new(1.0, -2.0, 0.5), 0.7);
        for segments in [4, 9, 32, 64] {
            let faces = tessellate(center, radius, segments);
            let around = segments.next_multiple_of(2);
            assert_eq!(faces.len() as u32, around * around / 2);
            let mut volume = 0.0;
            for f in &faces {
                for v in f {
                    assert!(((*v - center).length() - radius).abs() < 1e-14);
                }
                let n = (f[1] - f[0]).cross(f[2] - f[0]);
                let c = f.iter().copied().sum::<DVec3>() / f.len() as f64;
                assert!(n.dot(c - center) > 0.0, "faces point outward");
                if f.len() == 4 {
                    let off = (f[3] - f[0]).dot(n.normalize());
                    assert!(off.abs() < 1e-14, "planar quad: {off}");
                }
                for k in 1..f.len() - 1 {
                    volume += (f[0] - center).dot((f[k] - center).cross(f[k + 1] - center)) / 6.0;
                }
            }
            // Closed and consistently wound: the signed volume is that of the polyhedron,
            // a little below the sphere's.
            let ball = 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
            assert!(
                volume > 0.0 && volume < ball,
                "{segments}: {volume} vs {ball}"
            );
            let deficit = 1.0
                - tessellated_area(center, radius, segments) / (4.0 * std::f64::consts::PI * 0.49);
            let predicted = 5.0 * std::f64::consts::PI.powi(2) / (6.0 * f64::from(around).powi(2));
            if around >= 32 {
                assert!(
                    (deficit / predicted - 1.0).abs() < 0.03,
                    "{segments}: area deficit {deficit} vs ~{predicted}"
                );
            }
        }
    }
}
