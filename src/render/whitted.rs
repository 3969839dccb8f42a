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

use super::sphere::Sphere;

/// Default ray-tree depth.
pub const MAX_DEPTH: u32 = 8;
/// Default weight cutoff.
pub const MIN_WEIGHT: f64 = 1e-3;

/// A purely specular sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpecularSphere {
    pub sphere: Sphere,
    /// `k_r`.
    pub mirror: f64,
    /// `k_t`.
    pub transmission: f64,
    pub ior: f64,
    /// Highlight coefficient `k_s` of point lights, in [0, 1].
    pub specular: f64,
    /// Highlight exponent `n_s`, in [0, `scene::MAX_SHININESS`].
    pub shininess: f64,
}

impl SpecularSphere {
    /// A sphere with mirror `k_r`, transmission `k_t` and index `ior`, without highlights.
    pub fn new(sphere: Sphere, mirror: f64, transmission: f64, ior: f64) -> SpecularSphere {
        SpecularSphere {
            sphere,
            mirror,
            transmission,
            ior,
            specular: 0.0,
            shininess: crate::scene::Optics::default().shininess,
        }
    }
}

/// Why a specular sphere is invalid.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SpecularError {
    #[error("sphere {index}: radius {radius} must be finite and > 0, centre finite")]
    Geometry { index: usize, radius: f64 },
    #[error("sphere {index}: mirror {mirror} and transmission {transmission} must be >= 0 with a sum <= 1")]
    Coefficients {
        index: usize,
        mirror: f64,
        transmission: f64,
    },
    #[error("sphere {index}: ior {ior} must be finite and >= 1")]
    Ior { index: usize, ior: f64 },
    #[error("sphere {index}: specular {specular} must be in [0, 1] and shininess {shininess} in [0, {max}]", max = crate::scene::MAX_SHININESS)]
    Highlight {
        index: usize,
        specular: f64,
        shininess: f64,
    },
}

impl SpecularSphere {
    /// The sphere as the renderer traces it: no diffuse part, grey coefficients.
    pub fn traced(&self) -> super::TracedSphere {
        super::TracedSphere {
            sphere: self.sphere,
            optics: crate::scene::Optics {
                mirror: crate::color::Rgb::splat(self.mirror),
                transmission: crate::color::Rgb::splat(self.transmission),
                ior: self.ior,
                specular: crate::color::Rgb::splat(self.specular),
                shininess: self.shininess,
            },
            surface: None,
        }
    }

    /// Checks the sphere as the `index`-th of a list.
    ///
    /// # Errors
    /// [`SpecularError`] naming the value at fault.
    pub fn check(&self, index: usize) -> Result<(), SpecularError> {
        let s = &self.sphere;
        if !(s.center.is_finite() && s.radius.is_finite() && s.radius > 0.0) {
            return Err(SpecularError::Geometry {
                index,
                radius: s.radius,
            });
        }
        let (kr, kt) = (self.mirror, self.transmission);
        if !(kr >= 0.0 && kt >= 0.0 && kr + kt <= 1.0) {
            return Err(SpecularError::Coefficients {
                index,
                mirror: kr,
                transmission: kt,
            });
        }
        if !(self.ior.is_finite() && self.ior >= 1.0) {
            return Err(SpecularError::Ior {
                index,
                ior: self.ior,
            });
        }
        if !((0.0..=1.0).contains(&self.specular)
            && (0.0..=crate::scene::MAX_SHININESS).contains(&self.shininess))
        {
            return Err(SpecularError::Highlight {
                index,
                specular: self.specular,
                shininess: self.shininess,
            });
        }
        Ok(())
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
