//! A pinhole camera: pixel positions to primary rays.
//!
//! With orthonormal `(right, up, forward)` and `s = tan(fov / 2)` for the vertical field of
//! view, image point `(x, y)` (pixels, origin top left, `x` to the right, `y` down) looks along
//! `forward + s (2x/H - W/H) right + s (1 - 2y/H) up` (square pixels). Directions are exact to
//! a few ulp.
//!
//! | parameter | meaning | default |
//! |---|---|---|
//! | `position` | eye point | scene's, else [`Camera::auto`] |
//! | `look_at` | point on the view axis | scene's, else the bounding box centre |
//! | `up` | up direction (not parallel to the view) | `+y` |
//! | `fov_deg` | vertical field of view, degrees | 40 ([`AUTO_FOV_DEG`]) |
//! | `width`, `height` | image size, pixels | 512 x 512 |

use glam::DVec3;

use crate::scene::CameraSpec;
use crate::trace::Ray;

/// The vertical field of view of [`Camera::auto`], degrees.
pub const AUTO_FOV_DEG: f64 = 40.0;

/// A pinhole camera with its image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub position: DVec3,
    /// Unit view direction.
    pub forward: DVec3,
    /// Unit image-right direction, `forward x up`.
    pub right: DVec3,
    /// Unit image-up direction, orthogonal to `forward` and `right`.
    pub up: DVec3,
    /// `tan(fov_deg / 2)`.
    pub tan_half_fov: f64,
    pub width: u32,
    pub height: u32,
}

impl Camera {
    /// The camera of a validated [`CameraSpec`] (see [`CameraSpec::problem`]).
    pub fn from_spec(spec: &CameraSpec) -> Camera {
        let forward = (spec.look_at - spec.position).normalize();
        let right = forward.cross(spec.up).normalize();
        let up = right.cross(forward);
        Camera {
            position: spec.position,
            forward,
            right,
            up,
            tan_half_fov: (spec.fov_deg.to_radians() / 2.0).tan(),
            width: spec.width,
            height: spec.height,
        }
    }

    /// A view of the axis-aligned box `[lo, hi]`: looking along `+z` at its centre, `+y` up,
    /// [`AUTO_FOV_DEG`] vertical field of view, from far enough that the box's bounding sphere
    /// fits the narrower field of view (and in front of the box's `z = lo.z` face, where open
    /// boxes such as the Cornell box have their opening).
    pub fn auto(lo: DVec3, hi: DVec3, width: u32, height: u32) -> Camera {
        let centre = (lo + hi) / 2.0;
        let radius = ((hi - lo).length() / 2.0).max(f64::MIN_POSITIVE);
        let half = (AUTO_FOV_DEG.to_radians() / 2.0).tan();
        let aspect = f64::from(width.max(1)) / f64::from(height.max(1));
        let narrow = half.min(half * aspect).atan();
        let distance = (radius / narrow.sin()).max((hi.z - lo.z) / 2.0 + radius * 1e-3);
        Camera::from_spec(&CameraSpec {
            position: centre - distance * DVec3::Z,
            look_at: centre,
            up: DVec3::Y,
            fov_deg: AUTO_FOV_DEG,
            width,
            height,
        })
    }

    /// The same view at another image size (the vertical field of view is kept).
    pub fn with_size(mut self, width: u32, height: u32) -> Camera {
        self.width = width;
        self.height = height;
        self
    }

    /// The primary ray through image point `(x, y)` in pixels (pixel `(i, j)` covers
    /// `[i, i + 1) x [j, j + 1)`; its centre is `(i + 0.5, j + 0.5)`).
    pub fn ray(&self, x: f64, y: f64) -> Ray {
        let h = f64::from(self.height);
        let sx = self.tan_half_fov * (2.0 * x - f64::from(self.width)) / h;
        let sy = self.tan_half_fov * (1.0 - 2.0 * y / h);
        let dir = (self.forward + sx * self.right + sy * self.up).normalize();
        Ray::new(self.position, dir)
    }

    /// The image point `(x, y)` where `p` projects, if it is in front of the camera.
    pub fn project(&self, p: DVec3) -> Option<(f64, f64)> {
        let d = p - self.position;
        let z = d.dot(self.forward);
        if z <= 0.0 {
            return None;
        }
        let h = f64::from(self.height);
        let sx = d.dot(self.right) / (z * self.tan_half_fov);
        let sy = d.dot(self.up) / (z * self.tan_half_fov);
        Some(((sx * h + f64::from(self.width)) / 2.0, (1.0 - sy) * h / 2.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_and_projection_invert_each_other() {
        let cam = Camera::from_spec(&CameraSpec {
            position: DVec3::new(278.0, 273.0, -800.0),
            look_at: DVec3::new(278.0, 273.0, 0.0),
            up: DVec3::Y,
            fov_deg: 39.3,
            width: 640,
            height: 480,
        });
        let centre = cam.ray(320.0, 240.0);
        assert!((centre.dir - DVec3::Z).length() < 1e-15, "{}", centre.dir);
        // The top edge of the image is fov/2 above the axis.
        let top = cam.ray(320.0, 0.0);
        let angle = top.dir.angle_between(DVec3::Z).to_degrees();
        assert!((angle - 39.3 / 2.0).abs() < 1e-12, "{angle}");
        // Looking along +z with +y up, image right is -x (the Cornell box's red wall is left).
        assert!(cam.ray(639.0, 240.0).dir.x < 0.0);
        for (x, y) in [(0.5, 0.5), (100.25, 400.0), (639.5, 1.0)] {
            let r = cam.ray(x, y);
            let (px, py) = cam.project(r.at(1234.5)).expect("in front");
            assert!(
                (px - x).abs() < 1e-9 && (py - y).abs() < 1e-9,
                "({x}, {y}) -> ({px}, {py})"
            );
        }
    }

    #[test]
    fn auto_view_sees_the_whole_box() {
        let (lo, hi) = (DVec3::new(-1.0, 0.0, 2.0), DVec3::new(3.0, 1.0, 5.0));
        let cam = Camera::auto(lo, hi, 200, 100);
        for i in 0..8 {
            let corner = DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            );
            let (x, y) = cam.project(corner).expect("corner in front");
            assert!(
                (0.0..=200.0).contains(&x) && (0.0..=100.0).contains(&y),
                "{corner}: ({x}, {y})"
            );
        }
    }
}
