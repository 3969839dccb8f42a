//! Render-only spheres and the two vector laws of Whitted's (1980) ray tree: the mirror
//! direction `d - 2 (d.n) n` ([`reflect`]) and Snell's law `eta_1 sin(theta_1) =
//! eta_2 sin(theta_2)` with total internal reflection past the critical angle ([`refract`]).
//! The ray tree itself, shared by these spheres and by mirror and glass materials on any
//! surface, is [`super::shade`] (the second pass of the two-pass method of Wallace, Cohen &
//! Greenberg 1987).
//!
//! A [`SpecularSphere`] (scene key `spheres`, `--sphere`, `--sphereflake`) has no diffuse part:
//! `L = k_r L(R) + k_t L(T) + L_s` with `k_r + k_t <= 1` and an optional highlight `L_s` of the
//! point lights. It is not part of the radiosity pass (it neither occludes nor reflects light
//! there, nor in the gather's emitter shadow rays and hemisphere rays); it changes what the
//! camera sees and shadows point lights in the gather and in highlights. Spheres are found
//! through [`super::sphere::SphereIndex`] (a BVH or a grid).
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `mirror` (`k_r`) | share of radiance reflected | — |
//! | `transmission` (`k_t`) | share refracted | — |
//! | `ior` | index of refraction inside | 1.5 |
//! | `specular` (`k_s`), `shininess` (`n_s`) | highlight of point lights | 0, 32 |
//! | `max_depth` | specular bounces along a path | [`MAX_DEPTH`] |
//! | `min_weight` | weight below which a branch stops | [`MIN_WEIGHT`] |

use glam::DVec3;

/// Default ray-tree depth.
pub const MAX_DEPTH: u32 = 8;
/// Default weight cutoff.
pub const MIN_WEIGHT: f64 = 1e-3;

pub use crate::scene::{SpecularError, SpecularSphere};

impl SpecularSphere {
    /// The sphere as the renderer traces it: no diffuse part.
    pub fn traced(&self) -> super::TracedSphere {
        super::TracedSphere {
            sphere: self.sphere,
            optics: self.optics,
            surface: None,
        }
    }
}

/// The mirror direction of unit `d` about unit normal `n`.
pub fn reflect(d: DVec3, n: DVec3) -> DVec3 {
    d - 2.0 * d.dot(n) * n
}

/// The refracted direction of unit `d` through a surface with unit normal `n` facing the
/// incoming side (`d.n < 0`), `eta = eta_incident / eta_transmitted`; None past the critical
/// angle (total internal reflection). Exact to a few ulp.
pub fn refract(d: DVec3, n: DVec3, eta: f64) -> Option<DVec3> {
    let cos_i = -d.dot(n);
    let sin2_t = eta * eta * (1.0 - cos_i * cos_i).max(0.0);
    if sin2_t > 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    Some((eta * d + (eta * cos_i - cos_t) * n).normalize())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trace::Sphere;

    #[test]
    fn snell_and_total_internal_reflection() {
        let n = DVec3::Z;
        for deg in [0.0f64, 10.0, 30.0, 60.0, 89.0] {
            let a = deg.to_radians();
            let d = DVec3::new(a.sin(), 0.0, -a.cos());
            let t = refract(d, n, 1.0 / 1.5).expect("air to glass never reflects totally");
            let sin_t = t.x;
            assert!((a.sin() - 1.5 * sin_t).abs() < 1e-14, "Snell at {deg} deg");
            assert!(t.z < 0.0 && (t.length() - 1.0).abs() < 1e-14);
            let r = reflect(d, n);
            assert!((r - DVec3::new(d.x, 0.0, -d.z)).length() < 1e-15);
        }
        // Glass to air: critical angle asin(1/1.5) = 41.81 deg.
        let crit = (1.0f64 / 1.5).asin().to_degrees();
        let at = |deg: f64| {
            let a = deg.to_radians();
            refract(DVec3::new(a.sin(), 0.0, -a.cos()), n, 1.5)
        };
        assert!(at(crit - 0.01).is_some());
        assert!(
            at(crit + 0.01).is_none(),
            "total internal reflection past {crit} deg"
        );
    }

    #[test]
    fn coefficients_are_checked() {
        let s = |mirror, transmission, ior| {
            SpecularSphere::new(
                Sphere {
                    center: DVec3::ZERO,
                    radius: 1.0,
                },
                mirror,
                transmission,
                ior,
            )
        };
        assert_eq!(s(0.5, 0.5, 1.5).check(0), Ok(()));
        assert!(matches!(
            s(0.6, 0.5, 1.5).check(3),
            Err(SpecularError::Coefficients { index: 3, .. })
        ));
        assert!(matches!(
            s(0.0, 1.0, 0.9).check(0),
            Err(SpecularError::Ior { .. })
        ));
        assert!(matches!(
            s(-0.1, 0.0, 1.5).check(0),
            Err(SpecularError::Coefficients { .. })
        ));
    }
}
