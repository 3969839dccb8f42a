//! Luminous intensity distributions of luminaires, read from photometric files: IES LM-63
//! ([`ies`]) and EULUMDAT ([`eulumdat`]), both our own parsers.
//!
//! A [`Photometry`] is a table of luminous intensity `I` (cd) over a spherical coordinate
//! system of the luminaire: a polar angle `theta` from a pole and an azimuth `phi` about it.
//! [`PhotometricType`] says which (IES LM-63-2019 §3.3; EULUMDAT is always type C):
//!
//! | type | pole | `phi = 0` | `phi = 90°` | the file's angles |
//! |---|---|---|---|---|
//! | C | nadir `-z` | `+x` (C0, the luminaire's length) | `+y` (C90) | `C = phi`, `gamma = theta` |
//! | B | `+y` (the luminaire's width) | `-z` (the beam) | `+x` | `H = phi`, `V = 90° - theta` |
//! | A | `+x` (the luminaire's length) | `-z` (the beam) | `-y` | `H = phi`, `V = 90° - theta` |
//!
//! in the luminaire frame `x` (C0), `y` (C90), `z` (up; nadir `-z`), so that every type's main
//! direction (`gamma = 0`, or `H = V = 0`) is the luminaire's nadir, which the scene aims.
//! The direction of `(phi, theta)` is `cos(theta) pole + sin(theta) (cos(phi) e0 + sin(phi) e90)`.
//!
//! **Interpolation** is bilinear in `(phi, theta)` between tabulated angles: continuous, exact at
//! the tabulated points, zero outside the tabulated polar range (and, for types A and B, outside
//! the tabulated azimuths). Files with symmetry are expanded to the whole range first
//! ([`Symmetry`]).
//!
//! **Flux** is the integral of the interpolant, in closed form: per azimuth column the polar
//! antiderivative `G_k(theta) = int_0^theta I_k(t) sin(t) dt` of the piecewise-linear `I_k` is
//! exact (`[-(a + s (t - t0)) cos t + s sin t]`), and in `phi` the interpolant is linear, so
//! `Phi = int G(phi, pi) dphi` is exact by the trapezoid rule (to rounding).
//!
//! **Flux through a polygon** ([`Photometry::flux_through`]): by Green's theorem in the
//! `(phi, theta)` plane, `int_Omega I dOmega = | oint_{dOmega} G(phi, theta) dphi |`, where the
//! boundary is the polygon's edges seen from the source (great-circle arcs), and `G` is taken to
//! vanish at the pole the polygon contains (`G - G(phi, pi)` for the opposite pole). Each edge
//! is split where it crosses a tabulated azimuth plane or polar cone (where the integrand's
//! derivatives jump) and each piece integrated by adaptive Gauss-Kronrod (7-15) to an absolute
//! tolerance of [`FLUX_TOLERANCE`] times the luminaire's flux. So the flux through a patch is
//! the exact integral of the interpolated distribution to that tolerance, and the fluxes
//! through the patches of a closed room add up to the luminaire's flux.

pub mod eulumdat;
pub mod ies;

use std::f64::consts::PI;
use std::path::{Path, PathBuf};

use glam::DVec3;

/// Absolute tolerance of [`Photometry::flux_through`] per edge piece, relative to the
/// luminaire's total flux.
pub const FLUX_TOLERANCE: f64 = 1e-13;

/// Largest intensity a table may hold, cd: six orders of magnitude above the brightest
/// searchlights (~1e9 cd), and small enough that every integral of the table stays finite in
/// f64 (a file of 1e308 cd gave a NaN flux).
pub const MAX_CANDELA: f64 = 1e15;

/// Smallest step between successive tabulated angles, degrees: far below any measured table,
/// and wide enough that the closed-form cell integrals do not overflow (a step of 1e-300
/// degrees divides a jump in intensity by 1e-302 radians).
pub const MIN_ANGLE_STEP_DEG: f64 = 1e-3;

/// The photometric coordinate system of a table (see the module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PhotometricType {
    /// Vertical angle `gamma` from nadir, C planes about the vertical axis (interior and road
    /// luminaires; every EULUMDAT file).
    C,
    /// Horizontal angle `H` about the luminaire's width axis, vertical angle `V` from the
    /// beam's plane (floodlights).
    B,
    /// Horizontal angle `H` about the luminaire's length axis, vertical angle `V` (automotive).
    A,
}

impl PhotometricType {
    /// `(pole, e0, e90)` in the luminaire frame (module doc).
    pub fn axes(self) -> (DVec3, DVec3, DVec3) {
        match self {
            PhotometricType::C => (-DVec3::Z, DVec3::X, DVec3::Y),
            PhotometricType::B => (DVec3::Y, -DVec3::Z, DVec3::X),
            PhotometricType::A => (DVec3::X, -DVec3::Z, -DVec3::Y),
        }
    }

    /// The polar angle `theta` (degrees) of the file's vertical angle: `gamma` for type C,
    /// `90 - V` for types A and B.
    pub fn theta_of_vertical(self, vertical_deg: f64) -> f64 {
        match self {
            PhotometricType::C => vertical_deg,
            PhotometricType::A | PhotometricType::B => 90.0 - vertical_deg,
        }
    }

    fn name(self) -> &'static str {
        match self {
            PhotometricType::C => "C",
            PhotometricType::B => "B",
            PhotometricType::A => "A",
        }
    }
}

impl std::fmt::Display for PhotometricType {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Which part of the distribution a file tabulates; the rest follows by symmetry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Symmetry {
    /// Every azimuth is given (type C: 0..360; types A and B: the tabulated range, zero
    /// elsewhere).
    None,
    /// Rotationally symmetric: one azimuth (type C only; EULUMDAT Isym 1).
    Rotational,
    /// Type C, symmetric about the C0-C180 plane: C0..C180 given, `I(C) = I(360 - C)`
    /// (EULUMDAT Isym 2).
    AboutC0C180,
    /// Type C, symmetric about the C90-C270 plane: C90..C270 given, `I(C) = I(180 - C)`
    /// (EULUMDAT Isym 3).
    AboutC90C270,
    /// Type C, symmetric about both planes: C0..C90 given (EULUMDAT Isym 4).
    Quadrant,
    /// Types A and B, symmetric about `H = 0`: `H` from 0 given, `I(-H) = I(H)`.
    Lateral,
}

impl Symmetry {
    /// The symmetry an IES LM-63 file implies by its horizontal angles (LM-63-2019 §3.16):
    /// type C: one angle → rotational, last 90 → quadrant, last 180 → about C0-C180, first 90
    /// and last 270 → about C90-C270, otherwise (0..360) none; types A and B: first 0 →
    /// lateral, otherwise (-90.. or -180..) none.
    pub fn of_ies_angles(kind: PhotometricType, horizontal: &[f64]) -> Symmetry {
        let (first, last) = match (horizontal.first(), horizontal.last()) {
            (Some(&f), Some(&l)) => (f, l),
            _ => return Symmetry::None,
        };
        match kind {
            PhotometricType::C => {
                if horizontal.len() == 1 {
                    Symmetry::Rotational
                } else if first == 0.0 && last == 90.0 {
                    Symmetry::Quadrant
                } else if first == 0.0 && last == 180.0 {
                    Symmetry::AboutC0C180
                } else if first == 90.0 && last == 270.0 {
                    Symmetry::AboutC90C270
                } else {
                    Symmetry::None
                }
            }
            PhotometricType::A | PhotometricType::B => {
                if first == 0.0 && horizontal.len() > 1 {
                    Symmetry::Lateral
                } else {
                    Symmetry::None
                }
            }
        }
    }
}

/// The shape of a luminous opening (IES LM-63-2019 Annex D; EULUMDAT's luminous area).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OpeningShape {
    /// No size given: a point.
    Point,
    /// A rectangle `length` (along C0) by `width` (along C90), with luminous sides of `height`
    /// when that is > 0.
    Rectangle,
    /// An ellipse (a circle when `length == width`) of diameters `length` and `width`, a
    /// vertical cylinder of that section when `height > 0`.
    Ellipse,
    /// A sphere or spheroid of diameters `length`, `width`, `height`.
    Sphere,
    /// A horizontal cylinder along C0 (`length`) of diameter `width` (= `height`).
    CylinderAlongLength,
    /// A horizontal cylinder along C90 (`width`) of diameter `length` (= `height`).
    CylinderAlongWidth,
}

/// The luminous opening of a luminaire, metres, in the luminaire frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LuminousOpening {
    pub shape: OpeningShape,
    /// Along C0 (`x`), m.
    pub length: f64,
    /// Along C90 (`y`), m.
    pub width: f64,
    /// Vertical (`z`), m.
    pub height: f64,
}

impl LuminousOpening {
    /// A point: no size.
    pub const POINT: LuminousOpening = LuminousOpening {
        shape: OpeningShape::Point,
        length: 0.0,
        width: 0.0,
        height: 0.0,
    };

    /// The largest dimension, m (0 for a point).
    pub fn largest(&self) -> f64 {
        self.length.max(self.width).max(self.height)
    }
}

/// A multiplying factor of intensity as a function of the lamp's tilt (IES `TILT=INCLUDE`).
#[derive(Clone, Debug, PartialEq)]
pub struct TiltTable {
    /// LM-63 lamp-to-luminaire geometry: 1 vertical base-up or base-down, 2 horizontal with the
    /// tilt in the C0-C180 plane, 3 horizontal with the tilt in the C90-C270 plane.
    pub geometry: u32,
    /// Tilt angles, degrees, ascending.
    pub angles: Vec<f64>,
    /// Multiplying factors at those angles.
    pub factors: Vec<f64>,
}

impl TiltTable {
    /// The factor at tilt angle `deg`, linear between tabulated angles and held constant beyond
    /// them.
    pub fn factor(&self, deg: f64) -> f64 {
        interpolate_clamped(&self.angles, &self.factors, deg)
    }
}

/// What a file says about its flux, beside its table.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct DeclaredFlux {
    /// The lamps' rated flux, lm (None for absolute photometry, IES lumens -1).
    pub lamp_lumens: Option<f64>,
    /// The luminaire's flux the file declares, lm: lamp lumens times the light output ratio
    /// (EULUMDAT), or None when the file does not say (IES gives no output ratio).
    pub luminaire_lumens: Option<f64>,
    /// The light output ratio the file states, in [0, 1] (EULUMDAT), if any.
    pub light_output_ratio: Option<f64>,
}

/// Why a table cannot be a distribution (the parsers add file and line).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TableError {
    #[error("{which} angles must be strictly ascending ({prev} then {next})")]
    NotAscending {
        which: &'static str,
        prev: f64,
        next: f64,
    },
    #[error("{which} angle {angle} is outside [{min}, {max}]")]
    AngleRange {
        which: &'static str,
        angle: f64,
        min: f64,
        max: f64,
    },
    #[error("no {which} angles")]
    Empty { which: &'static str },
    #[error("{which} angles {prev} and {next} are closer than {min} degrees", min = MIN_ANGLE_STEP_DEG)]
    AngleStep {
        which: &'static str,
        prev: f64,
        next: f64,
    },
    #[error("{got} candela values for {horizontal} x {vertical} angles")]
    Shape {
        got: usize,
        horizontal: usize,
        vertical: usize,
    },
    #[error("candela value {value} (horizontal {horizontal}, vertical {vertical}) must be finite and in [0, {max:e}]", max = MAX_CANDELA)]
    Candela {
        value: f64,
        horizontal: f64,
        vertical: f64,
    },
    #[error("horizontal angles {first}..{last} do not fit symmetry {symmetry:?} of type {kind}")]
    Symmetry {
        kind: PhotometricType,
        symmetry: Symmetry,
        first: f64,
        last: f64,
    },
}

/// A photometric file that cannot be read, naming the file, the line and the field.
#[derive(Debug, thiserror::Error)]
pub enum PhotometryError {
    #[error("{}: cannot read: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: line {line}: {field}: {reason}", path.display())]
    Field {
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// The field as the format names it (e.g. `number of vertical angles`, `Isym`).
        field: String,
        reason: String,
    },
    #[error("{}: not a photometric file: {reason}", path.display())]
    Format { path: PathBuf, reason: String },
}

/// A luminous intensity distribution (see the module doc), in candela.
#[derive(Clone, Debug, PartialEq)]
pub struct Photometry {
    pub kind: PhotometricType,
    /// The symmetry the file declared or implied.
    pub symmetry: Symmetry,
    /// Azimuths after expansion, radians ascending (type C: 0..=2 pi, the last column a copy
    /// of the first).
    phi: Vec<f64>,
    /// Polar angles, radians ascending within [0, pi].
    theta: Vec<f64>,
    /// `I` in cd, azimuth-major: `candela[k * theta.len() + j]`.
    candela: Vec<f64>,
    /// `G_k(theta_j) = int_0^theta_j I_k(t) sin t dt`, same layout.
    cumulative: Vec<f64>,
    /// Type C: azimuths wrap around (the table covers 0..=2 pi).
    periodic: bool,
    /// The integral of the interpolant over the sphere, lm.
    flux: f64,
    /// What the file says about flux.
    pub declared: DeclaredFlux,
    pub opening: LuminousOpening,
    /// The lamp tilt table (IES `TILT=INCLUDE`).
    pub tilt: Option<TiltTable>,
    /// The file's own description (IES `[LUMINAIRE]`/`[LUMCAT]`, EULUMDAT's name), for reports.
    pub description: String,
}

impl Photometry {
    /// A distribution from a file's table: `horizontal` and `vertical` angles in degrees as the
    /// file gives them (type C: `C` and `gamma`; A and B: `H` and `V`), `candela[h][v]` the
    /// absolute intensity (cd, multipliers already applied) for each horizontal angle, and the
    /// `symmetry` that expands the given azimuths to the whole range.
    ///
    /// # Errors
    /// Angles not strictly ascending or out of range, a table of the wrong shape, negative or
    /// non-finite candela, azimuths that do not fit the symmetry.
    pub fn from_table(
        kind: PhotometricType,
        symmetry: Symmetry,
        horizontal: &[f64],
        vertical: &[f64],
        candela: &[Vec<f64>],
    ) -> Result<Photometry, TableError> {
        check_ascending("vertical", vertical)?;
        check_ascending("horizontal", horizontal)?;
        let (vmin, vmax) = match kind {
            PhotometricType::C => (0.0, 180.0),
            _ => (-90.0, 90.0),
        };
        for &v in vertical {
            if !(vmin..=vmax).contains(&v) {
                return Err(TableError::AngleRange {
                    which: "vertical",
                    angle: v,
                    min: vmin,
                    max: vmax,
                });
            }
        }
        let (hmin, hmax) = match kind {
            PhotometricType::C => (0.0, 360.0),
            _ => (-180.0, 180.0),
        };
        for &h in horizontal {
            if !(hmin..=hmax).contains(&h) {
                return Err(TableError::AngleRange {
                    which: "horizontal",
                    angle: h,
                    min: hmin,
                    max: hmax,
                });
            }
        }
        if candela.len() != horizontal.len() || candela.iter().any(|c| c.len() != vertical.len()) {
            return Err(TableError::Shape {
                got: candela.iter().map(Vec::len).sum(),
                horizontal: horizontal.len(),
                vertical: vertical.len(),
            });
        }
        for (h, row) in horizontal.iter().zip(candela) {
            for (v, &value) in vertical.iter().zip(row) {
                if !(value.is_finite() && (0.0..=MAX_CANDELA).contains(&value)) {
                    return Err(TableError::Candela {
                        value,
                        horizontal: *h,
                        vertical: *v,
                    });
                }
            }
        }
        let columns = expand(kind, symmetry, horizontal, candela)?;
        // Polar angles ascending: type C as given, A and B reversed (theta = 90 - V).
        let mut theta: Vec<f64> = vertical
            .iter()
            .map(|&v| kind.theta_of_vertical(v).to_radians())
            .collect();
        let reversed = kind != PhotometricType::C;
        if reversed {
            theta.reverse();
        }
        let phi: Vec<f64> = columns.iter().map(|c| c.0.to_radians()).collect();
        let mut table = Vec::with_capacity(phi.len() * theta.len());
        for (_, col) in &columns {
            if reversed {
                table.extend(col.iter().rev());
            } else {
                table.extend(col.iter());
            }
        }
        let nt = theta.len();
        let mut cumulative = vec![0.0; table.len()];
        for k in 0..phi.len() {
            let col = &table[k * nt..(k + 1) * nt];
            let out = &mut cumulative[k * nt..(k + 1) * nt];
            for j in 1..nt {
                out[j] = out[j - 1]
                    + cell_integral(theta[j - 1], theta[j], col[j - 1], col[j], theta[j]);
            }
        }
        let mut p = Photometry {
            kind,
            symmetry,
            phi,
            theta,
            candela: table,
            cumulative,
            periodic: kind == PhotometricType::C,
            flux: 0.0,
            declared: DeclaredFlux::default(),
            opening: LuminousOpening::POINT,
            tilt: None,
            description: String::new(),
        };
        p.flux = p.integrate_sphere();
        Ok(p)
    }

    /// The integral of the interpolated intensity over the sphere, lm (exact to rounding).
    pub fn flux(&self) -> f64 {
        self.flux
    }

    /// The largest tabulated intensity, cd.
    pub fn peak(&self) -> f64 {
        self.candela.iter().copied().fold(0.0, f64::max)
    }

    /// The distribution with every intensity times `factor` (>= 0).
    pub fn scaled(&self, factor: f64) -> Photometry {
        let mut p = self.clone();
        p.candela.iter_mut().for_each(|c| *c *= factor);
        p.cumulative.iter_mut().for_each(|c| *c *= factor);
        p.flux *= factor;
        p
    }

    /// Tabulated azimuths (degrees, after symmetry expansion) and polar angles (degrees).
    pub fn angles_deg(&self) -> (Vec<f64>, Vec<f64>) {
        (
            self.phi.iter().map(|a| a.to_degrees()).collect(),
            self.theta.iter().map(|a| a.to_degrees()).collect(),
        )
    }

    /// `(phi, theta)` (radians; `phi` in [0, 2 pi) for type C, (-pi, pi] otherwise) of unit
    /// direction `w` in the luminaire frame.
    pub fn angles_of(&self, w: DVec3) -> (f64, f64) {
        let (pole, e0, e90) = self.kind.axes();
        let (x, y) = (w.dot(e0), w.dot(e90));
        let theta = x.hypot(y).atan2(w.dot(pole));
        (self.wrap(y.atan2(x)), theta)
    }

    fn wrap(&self, phi: f64) -> f64 {
        if self.periodic && phi < 0.0 {
            phi + 2.0 * PI
        } else {
            phi
        }
    }

    /// The unit direction (luminaire frame) of `(phi, theta)`, radians.
    pub fn direction(&self, phi: f64, theta: f64) -> DVec3 {
        let (pole, e0, e90) = self.kind.axes();
        pole * theta.cos() + (e0 * phi.cos() + e90 * phi.sin()) * theta.sin()
    }

    /// Luminous intensity toward unit direction `w` of the luminaire frame, cd (bilinear
    /// interpolation, module doc).
    pub fn intensity(&self, w: DVec3) -> f64 {
        let (phi, theta) = self.angles_of(w);
        self.intensity_at(phi, theta)
    }

    /// Luminous intensity at `(phi, theta)`, radians.
    pub fn intensity_at(&self, phi: f64, theta: f64) -> f64 {
        let nt = self.theta.len();
        let Some((j, t)) = cell(&self.theta, theta) else {
            return 0.0;
        };
        let column = |k: usize| {
            let c = &self.candela[k * nt..(k + 1) * nt];
            if t == 0.0 || j + 1 == nt {
                c[j]
            } else {
                c[j] + t * (c[j + 1] - c[j])
            }
        };
        self.blend_azimuth(phi, column)
    }

    /// `G(phi, theta) = int_0^theta I(phi, t) sin t dt` of the interpolant (cd·sr per rad of
    /// azimuth).
    fn polar_integral(&self, phi: f64, theta: f64) -> f64 {
        let nt = self.theta.len();
        let column = |k: usize| -> f64 {
            let c = &self.candela[k * nt..(k + 1) * nt];
            let g = &self.cumulative[k * nt..(k + 1) * nt];
            if theta <= self.theta[0] {
                0.0
            } else if theta >= self.theta[nt - 1] {
                g[nt - 1]
            } else {
                let j = match self.theta.partition_point(|&a| a <= theta) {
                    0 => 0,
                    p => p - 1,
                };
                g[j] + cell_integral(self.theta[j], self.theta[j + 1], c[j], c[j + 1], theta)
            }
        };
        self.blend_azimuth(phi, column)
    }

    /// Linear interpolation in azimuth of `column(k)`; 0 outside the tabulated azimuths of a
    /// non-periodic table.
    fn blend_azimuth(&self, phi: f64, column: impl Fn(usize) -> f64) -> f64 {
        if self.phi.len() == 1 {
            return column(0);
        }
        match cell(&self.phi, phi) {
            None => 0.0,
            Some((k, u)) if u == 0.0 || k + 1 == self.phi.len() => column(k),
            Some((k, u)) => (1.0 - u) * column(k) + u * column(k + 1),
        }
    }

    fn integrate_sphere(&self) -> f64 {
        let top = |k: usize| self.cumulative[(k + 1) * self.theta.len() - 1];
        if self.phi.len() == 1 {
            return 2.0 * PI * top(0);
        }
        (1..self.phi.len())
            .map(|k| 0.5 * (self.phi[k] - self.phi[k - 1]) * (top(k - 1) + top(k)))
            .sum()
    }

    /// The flux (lm) the distribution sends through convex polygon `corners`, given relative
    /// to the source in the luminaire frame: `int_Omega I dOmega` over the solid angle the
    /// polygon subtends, both sides alike (the caller keeps only front sides), exact for the
    /// interpolated distribution to [`FLUX_TOLERANCE`] per edge piece (module doc).
    pub fn flux_through(&self, corners: &[DVec3]) -> f64 {
        if corners.len() < 3 || self.flux <= 0.0 {
            return 0.0;
        }
        let (pole, _, _) = self.kind.axes();
        // Which pole's form of G: the one vanishing at a pole the polygon holds, else the one
        // nearer the polygon (less cancellation).
        let top = if ray_hits_convex(corners, pole) {
            false
        } else if ray_hits_convex(corners, -pole) {
            true
        } else {
            let mean: DVec3 = corners.iter().map(|c| c.normalize_or_zero()).sum();
            mean.dot(pole) < 0.0
        };
        let tol = FLUX_TOLERANCE * self.flux;
        let n = corners.len();
        let total: f64 = (0..n)
            .map(|e| {
                let (a, b) = (corners[e], corners[(e + 1) % n]);
                self.edge_integral(a, b, top, tol)
            })
            .sum();
        total.abs()
    }

    /// `int_a^b G dphi` along the arc from `a` to `b` (the segment seen from the origin).
    fn edge_integral(&self, a: DVec3, b: DVec3, top: bool, tol: f64) -> f64 {
        let (pole, e0, e90) = self.kind.axes();
        let d = b - a;
        let mut cuts = vec![0.0, 1.0];
        // Azimuth planes through the pole (where G's azimuth slope jumps).
        for &p in &self.phi {
            let n = e90 * p.cos() - e0 * p.sin();
            let (na, nd) = (n.dot(a), n.dot(d));
            if nd != 0.0 {
                cuts.push(-na / nd);
            }
        }
        // Polar cones (where I's polar slope jumps): (P.p)^2 = c^2 |p|^2 with sign(P.p) = sign(c).
        for &t in &self.theta {
            let c = t.cos();
            if c.abs() >= 1.0 - 1e-15 {
                continue;
            }
            let (pa, pd) = (pole.dot(a), pole.dot(d));
            let qa = pa * pa - c * c * a.length_squared();
            let qb = 2.0 * (pa * pd - c * c * a.dot(d));
            let qc = pd * pd - c * c * d.length_squared();
            for s in quadratic_roots(qc, qb, qa) {
                if (pa + s * pd) * c >= 0.0 {
                    cuts.push(s);
                }
            }
        }
        cuts.retain(|s| (0.0..=1.0).contains(s));
        cuts.sort_by(f64::total_cmp);
        cuts.dedup_by(|x, y| (*x - *y).abs() < 1e-15);
        let integrand = |s: f64| -> f64 {
            let p = a + d * s;
            let (x, y) = (p.dot(e0), p.dot(e90));
            let r2 = x * x + y * y;
            if r2 <= 1e-300 * p.length_squared() {
                return 0.0;
            }
            let (dx, dy) = (d.dot(e0), d.dot(e90));
            let dphi = (x * dy - y * dx) / r2;
            let phi = self.wrap(y.atan2(x));
            let theta = r2.sqrt().atan2(p.dot(pole));
            let mut g = self.polar_integral(phi, theta);
            if top {
                g -= self.polar_integral(phi, PI);
            }
            g * dphi
        };
        cuts.windows(2)
            .map(|w| adaptive_kronrod(&integrand, w[0], w[1], tol, 24))
            .sum()
    }
}

/// `int_{t0}^{t} (i0 + s (u - t0)) sin u du` with `s = (i1 - i0) / (t1 - t0)`.
fn cell_integral(t0: f64, t1: f64, i0: f64, i1: f64, t: f64) -> f64 {
    let s = if t1 > t0 { (i1 - i0) / (t1 - t0) } else { 0.0 };
    let f = |u: f64| -(i0 + s * (u - t0)) * u.cos() + s * u.sin();
    f(t) - f(t0)
}

/// The cell `[a_j, a_j+1]` of ascending `angles` holding `x` and the fraction in it; `None`
/// outside `[a_0, a_last]` (a single angle holds only itself... and is treated as everywhere by
/// callers that need it).
fn cell(angles: &[f64], x: f64) -> Option<(usize, f64)> {
    let n = angles.len();
    if n == 1 {
        return Some((0, 0.0));
    }
    if !(x >= angles[0] && x <= angles[n - 1]) {
        return None;
    }
    let j = angles.partition_point(|&a| a <= x).clamp(1, n - 1) - 1;
    let t = (x - angles[j]) / (angles[j + 1] - angles[j]);
    Some((j, t.clamp(0.0, 1.0)))
}

fn interpolate_clamped(xs: &[f64], ys: &[f64], x: f64) -> f64 {
    match xs.len() {
        0 => 1.0,
        1 => ys[0],
        n => {
            if x <= xs[0] {
                ys[0]
            } else if x >= xs[n - 1] {
                ys[n - 1]
            } else {
                let j = xs.partition_point(|&a| a <= x) - 1;
                let t = (x - xs[j]) / (xs[j + 1] - xs[j]);
                ys[j] + t * (ys[j + 1] - ys[j])
            }
        }
    }
}

fn check_ascending(which: &'static str, a: &[f64]) -> Result<(), TableError> {
    if a.is_empty() {
        return Err(TableError::Empty { which });
    }
    for w in a.windows(2) {
        if w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater) {
            return Err(TableError::NotAscending {
                which,
                prev: w[0],
                next: w[1],
            });
        }
    }
    for &x in a {
        if !x.is_finite() {
            return Err(TableError::NotAscending {
                which,
                prev: x,
                next: x,
            });
        }
    }
    for w in a.windows(2) {
        if w[1] - w[0] < MIN_ANGLE_STEP_DEG {
            return Err(TableError::AngleStep {
                which,
                prev: w[0],
                next: w[1],
            });
        }
    }
    Ok(())
}

/// The columns `(phi degrees, candela per vertical angle)` of the whole range from the given
/// ones and the symmetry.
fn expand(
    kind: PhotometricType,
    symmetry: Symmetry,
    h: &[f64],
    candela: &[Vec<f64>],
) -> Result<Vec<(f64, Vec<f64>)>, TableError> {
    let (first, last) = (h[0], h[h.len() - 1]);
    let bad = || TableError::Symmetry {
        kind,
        symmetry,
        first,
        last,
    };
    let given: Vec<(f64, Vec<f64>)> = h.iter().copied().zip(candela.iter().cloned()).collect();
    // Mirror `cols` (ascending, ending at `about`) across azimuth `about`: phi -> 2 about - phi.
    let mirror = |cols: &[(f64, Vec<f64>)], about: f64| -> Vec<(f64, Vec<f64>)> {
        let mut out = cols.to_vec();
        for (p, c) in cols.iter().rev().skip(1) {
            out.push((2.0 * about - p, c.clone()));
        }
        out
    };
    let c_only = |ok: bool| {
        if kind == PhotometricType::C && ok {
            Ok(())
        } else {
            Err(bad())
        }
    };
    let cols = match symmetry {
        Symmetry::Rotational => {
            c_only(h.len() == 1)?;
            vec![(0.0, candela[0].clone()), (360.0, candela[0].clone())]
        }
        Symmetry::Quadrant => {
            c_only(first == 0.0 && last == 90.0)?;
            mirror(&mirror(&given, 90.0), 180.0)
        }
        Symmetry::AboutC0C180 => {
            c_only(first == 0.0 && last == 180.0)?;
            mirror(&given, 180.0)
        }
        Symmetry::AboutC90C270 => {
            c_only(first == 90.0 && last == 270.0)?;
            // C90..C270 given; C270..C450 mirrors C90..C270 about 270, then rotate into 0..360.
            let full = mirror(&given, 270.0);
            let mut out: Vec<(f64, Vec<f64>)> = full
                .into_iter()
                .map(|(p, c)| (if p >= 360.0 { p - 360.0 } else { p }, c))
                .collect();
            out.sort_by(|a, b| a.0.total_cmp(&b.0));
            out.dedup_by(|a, b| a.0 == b.0);
            let c0 = out[0].1.clone();
            out.push((360.0, c0));
            out
        }
        Symmetry::Lateral => {
            if kind == PhotometricType::C || first != 0.0 {
                return Err(bad());
            }
            let mut out: Vec<(f64, Vec<f64>)> = given
                .iter()
                .skip(1)
                .rev()
                .map(|(p, c)| (-p, c.clone()))
                .collect();
            out.extend(given);
            out
        }
        Symmetry::None => {
            if kind == PhotometricType::C {
                if first != 0.0 || h.len() < 2 {
                    return Err(bad());
                }
                let mut out = given;
                if last < 360.0 {
                    let c0 = out[0].1.clone();
                    out.push((360.0, c0));
                }
                out
            } else {
                given
            }
        }
    };
    Ok(cols)
}

/// Real roots of `a s^2 + b s + c = 0` (one for a linear equation), stably.
fn quadratic_roots(a: f64, b: f64, c: f64) -> Vec<f64> {
    if a == 0.0 {
        return if b != 0.0 { vec![-c / b] } else { Vec::new() };
    }
    let disc = b * b - 4.0 * a * c;
    if disc < 0.0 {
        return Vec::new();
    }
    let q = -0.5 * (b + b.signum() * disc.sqrt());
    let mut r = vec![q / a];
    if q != 0.0 {
        r.push(c / q);
    }
    r
}

/// Whether the ray from the origin along `dir` meets convex polygon `corners` (boundary
/// included).
fn ray_hits_convex(corners: &[DVec3], dir: DVec3) -> bool {
    let n = corners.len();
    let mut normal = DVec3::ZERO;
    for i in 0..n {
        normal += corners[i].cross(corners[(i + 1) % n]);
    }
    let denom = dir.dot(normal);
    if denom == 0.0 {
        return false;
    }
    let t = corners[0].dot(normal) / denom;
    if t <= 0.0 {
        return false;
    }
    let q = dir * t;
    let scale = corners
        .iter()
        .map(|c| c.length_squared())
        .fold(0.0, f64::max);
    let eps = 1e-12 * scale;
    let mut sign = 0.0;
    for i in 0..n {
        let (a, b) = (corners[i], corners[(i + 1) % n]);
        let s = (b - a).cross(q - a).dot(normal);
        if s.abs() <= eps * normal.length() {
            continue;
        }
        if sign == 0.0 {
            sign = s.signum();
        } else if s.signum() != sign {
            return false;
        }
    }
    true
}

/// Gauss-Kronrod 7-15 on `[a, b]` ([`crate::form_factor::analytic::gk15`]), bisected until
/// the two rules agree within `tol` (scaled by the interval's share of `[0, 1]`) or `depth`
/// runs out.
fn adaptive_kronrod(f: &dyn Fn(f64) -> f64, a: f64, b: f64, tol: f64, depth: u32) -> f64 {
    let (k15, err) = crate::form_factor::analytic::gk15(f, a, b);
    if err <= tol * (b - a).max(1e-3) || depth == 0 || b - a < 1e-14 {
        return k15;
    }
    let m = 0.5 * (a + b);
    adaptive_kronrod(f, a, m, tol, depth - 1) + adaptive_kronrod(f, m, b, tol, depth - 1)
}

/// The lines of `text`, ended by CR LF, LF or a lone CR (no empty line after a final ending):
/// photometric files come with all three.
pub(crate) fn split_lines(text: &str) -> Vec<&str> {
    let bytes = text.as_bytes();
    let mut lines = Vec::new();
    let (mut start, mut i) = (0, 0);
    while i < bytes.len() {
        match bytes[i] {
            b'\n' => {
                lines.push(&text[start..i]);
                i += 1;
                start = i;
            }
            b'\r' => {
                lines.push(&text[start..i]);
                i += if bytes.get(i + 1) == Some(&b'\n') {
                    2
                } else {
                    1
                };
                start = i;
            }
            _ => i += 1,
        }
    }
    if start < bytes.len() {
        lines.push(&text[start..]);
    }
    lines
}

/// Reads a photometric file: IES LM-63 (`.ies`, or text starting `IESNA` / holding `TILT=`)
/// or EULUMDAT (`.ldt`).
///
/// # Errors
/// [`PhotometryError`] naming the file, the line and the field.
pub fn load(path: &Path) -> Result<Photometry, PhotometryError> {
    let bytes = std::fs::read(path).map_err(|error| PhotometryError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    // Photometric files are ASCII or Latin-1 in the wild: read bytes as Latin-1.
    let text: String = bytes.iter().map(|&b| b as char).collect();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    match ext.as_deref() {
        Some("ies") => ies::parse(&text, path),
        Some("ldt") => eulumdat::parse(&text, path),
        _ if text.trim_start().starts_with("IESNA") || text.contains("TILT=") => {
            ies::parse(&text, path)
        }
        _ => Err(PhotometryError::Format {
            path: path.to_path_buf(),
            reason: "expected an IES LM-63 file (.ies) or a EULUMDAT file (.ldt)".into(),
        }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `I = I0 cos(gamma)` for gamma <= 90, tabulated every `step` degrees, rotationally
    /// symmetric.
    fn cosine(step: f64) -> Photometry {
        let n = (90.0 / step).round() as usize;
        let v: Vec<f64> = (0..=n).map(|j| j as f64 * step).collect();
        let c: Vec<f64> = v.iter().map(|g| 1000.0 * g.to_radians().cos()).collect();
        Photometry::from_table(PhotometricType::C, Symmetry::Rotational, &[0.0], &v, &[c]).unwrap()
    }

    #[test]
    fn intensities_and_angle_steps_that_would_overflow_are_refused() {
        // Found by fuzzing: 1e308 cd (finite) gave a NaN flux.
        let v = [0.0, 45.0, 90.0];
        let table = |peak: f64| [vec![peak, 0.5 * peak, 0.0]];
        let e = Photometry::from_table(
            PhotometricType::C,
            Symmetry::Rotational,
            &[0.0],
            &v,
            &table(1e308),
        )
        .unwrap_err();
        assert!(
            matches!(e, TableError::Candela { value, .. } if value == 1e308),
            "{e}"
        );
        // The largest allowed intensity integrates to a finite flux, MAX_CANDELA times the
        // flux of the same shape at 1 cd (the flux is linear in the table).
        let p = Photometry::from_table(
            PhotometricType::C,
            Symmetry::Rotational,
            &[0.0],
            &v,
            &table(MAX_CANDELA),
        )
        .unwrap();
        let q = Photometry::from_table(
            PhotometricType::C,
            Symmetry::Rotational,
            &[0.0],
            &v,
            &table(1.0),
        )
        .unwrap();
        assert!(p.flux().is_finite());
        assert!(
            (p.flux() / (MAX_CANDELA * q.flux()) - 1.0).abs() < 1e-14,
            "{}",
            p.flux()
        );
        // Steps below MIN_ANGLE_STEP_DEG (a jump over 1e-300 degrees made s = dI / dtheta
        // infinite) are refused, at the step itself.
        let e = Photometry::from_table(
            PhotometricType::C,
            Symmetry::Rotational,
            &[0.0],
            &[0.0, 1e-300, 90.0],
            &[vec![1000.0, 0.0, 0.0]],
        )
        .unwrap_err();
        assert_eq!(
            e,
            TableError::AngleStep {
                which: "vertical",
                prev: 0.0,
                next: 1e-300
            }
        );
        let ok = [0.0, MIN_ANGLE_STEP_DEG, 90.0];
        let p = Photometry::from_table(
            PhotometricType::C,
            Symmetry::Rotational,
            &[0.0],
            &ok,
            &[vec![1000.0, 0.0, 0.0]],
        )
        .unwrap();
        assert!(p.flux().is_finite() && p.flux() > 0.0);
    }

    #[test]
    fn flux_of_the_interpolant_is_exact() {
        // Constant 1 cd over the sphere: 4 pi.
        let v: Vec<f64> = (0..=18).map(|j| j as f64 * 10.0).collect();
        let h: Vec<f64> = (0..=4).map(|k| k as f64 * 22.5).collect();
        let c = vec![vec![1.0; v.len()]; h.len()];
        let p = Photometry::from_table(PhotometricType::C, Symmetry::Quadrant, &h, &v, &c).unwrap();
        assert!((p.flux() - 4.0 * PI).abs() < 1e-13, "{}", p.flux());
        // Cosine lobe: pi I0 in the limit; the piecewise-linear interpolant at 1 degree steps
        // is below the chord by ~ step^2/12 relative.
        let p = cosine(1.0);
        let rel = p.flux() / (PI * 1000.0) - 1.0;
        assert!(rel < 0.0 && rel > -1e-4, "{rel}");
    }

    #[test]
    fn intensity_is_exact_at_table_points_and_linear_between() {
        let v = [0.0, 30.0, 60.0, 90.0];
        let h = [0.0, 90.0, 180.0, 270.0, 360.0];
        let c: Vec<Vec<f64>> = h
            .iter()
            .map(|&hh| v.iter().map(|&vv| 100.0 + hh + vv).collect())
            .collect();
        let p = Photometry::from_table(PhotometricType::C, Symmetry::None, &h, &v, &c).unwrap();
        for (k, &hh) in h.iter().enumerate() {
            // (At gamma = 0 every C plane is the same direction: skip the pole.)
            for (j, &vv) in v.iter().enumerate().skip(1) {
                let w = p.direction(hh.to_radians(), vv.to_radians());
                let i = p.intensity(w);
                assert!((i - c[k][j]).abs() < 1e-9, "{hh} {vv}: {i}");
            }
        }
        // Bilinear midway: the mean of four corners.
        let i = p.intensity_at(45f64.to_radians(), 15f64.to_radians());
        assert!((i - (100.0 + 45.0 + 15.0)).abs() < 1e-9, "{i}");
        // Beyond the tabulated gamma range: dark.
        assert_eq!(p.intensity_at(0.0, 100f64.to_radians()), 0.0);
    }

    #[test]
    fn symmetries_expand_to_the_same_distribution() {
        let v = [0.0, 45.0, 90.0, 135.0, 180.0];
        let f = |c: f64, g: f64| {
            10.0 + 3.0 * c.to_radians().cos().powi(2) + g / 10.0 + (c.to_radians().sin()).abs()
        };
        let all: Vec<f64> = (0..=8).map(|k| k as f64 * 45.0).collect();
        let table = |h: &[f64]| -> Vec<Vec<f64>> {
            h.iter()
                .map(|&c| v.iter().map(|&g| f(c, g)).collect())
                .collect()
        };
        let full =
            Photometry::from_table(PhotometricType::C, Symmetry::None, &all, &v, &table(&all))
                .unwrap();
        let q = [0.0, 45.0, 90.0];
        let quad =
            Photometry::from_table(PhotometricType::C, Symmetry::Quadrant, &q, &v, &table(&q))
                .unwrap();
        let half = [0.0, 45.0, 90.0, 135.0, 180.0];
        let bil = Photometry::from_table(
            PhotometricType::C,
            Symmetry::AboutC0C180,
            &half,
            &v,
            &table(&half),
        )
        .unwrap();
        let side = [90.0, 135.0, 180.0, 225.0, 270.0];
        let b90 = Photometry::from_table(
            PhotometricType::C,
            Symmetry::AboutC90C270,
            &side,
            &v,
            &table(&side),
        )
        .unwrap();
        for p in [&quad, &bil, &b90] {
            assert!((p.flux() - full.flux()).abs() < 1e-12 * full.flux());
            for c in [0.0, 30.0, 100.0, 200.0, 300.0, 359.0] {
                for g in [0.0, 20.0, 90.0, 170.0] {
                    let (a, b) = (
                        p.intensity_at(f64::to_radians(c), f64::to_radians(g)),
                        full.intensity_at(f64::to_radians(c), f64::to_radians(g)),
                    );
                    assert!((a - b).abs() < 1e-9, "{c} {g}: {a} vs {b}");
                }
            }
        }
    }

    #[test]
    fn flux_through_a_closed_box_is_the_total() {
        // A cosine downlight and an asymmetric one inside an off-centre box: the six faces'
        // fluxes add to the distribution's flux.
        let lo = DVec3::new(-1.3, -0.7, -2.1);
        let hi = DVec3::new(0.9, 1.6, 0.4);
        let box_faces = |lo: DVec3, hi: DVec3| -> Vec<Vec<DVec3>> {
            let c = |x: bool, y: bool, z: bool| {
                DVec3::new(
                    if x { hi.x } else { lo.x },
                    if y { hi.y } else { lo.y },
                    if z { hi.z } else { lo.z },
                )
            };
            let f = false;
            let t = true;
            vec![
                vec![c(f, f, f), c(t, f, f), c(t, t, f), c(f, t, f)],
                vec![c(f, f, t), c(f, t, t), c(t, t, t), c(t, f, t)],
                vec![c(f, f, f), c(f, t, f), c(f, t, t), c(f, f, t)],
                vec![c(t, f, f), c(t, f, t), c(t, t, t), c(t, t, f)],
                vec![c(f, f, f), c(f, f, t), c(t, f, t), c(t, f, f)],
                vec![c(f, t, f), c(t, t, f), c(t, t, t), c(f, t, t)],
            ]
        };
        let v: Vec<f64> = (0..=36).map(|j| j as f64 * 5.0).collect();
        let h: Vec<f64> = (0..=12).map(|k| k as f64 * 30.0).collect();
        let c: Vec<Vec<f64>> = h
            .iter()
            .map(|&hh| {
                v.iter()
                    .map(|&g| {
                        (500.0 * g.to_radians().cos().max(0.0) + 40.0 + hh / 9.0)
                            * (1.0 + 0.2 * (g / 40.0).sin())
                    })
                    .collect()
            })
            .collect();
        let asym = Photometry::from_table(PhotometricType::C, Symmetry::None, &h, &v, &c).unwrap();
        for p in [cosine(5.0), asym] {
            let faces = box_faces(lo, hi);
            let total: f64 = faces.iter().map(|f| p.flux_through(f)).sum();
            assert!(
                (total / p.flux() - 1.0).abs() < 1e-10,
                "{total} vs {}",
                p.flux()
            );
            // Split the floor into 4 x 4 pieces: they add to the floor's flux.
            let floor = &faces[0];
            let whole = p.flux_through(floor);
            let mut parts = 0.0;
            for i in 0..4 {
                for j in 0..4 {
                    let at = |u: f64, w: f64| {
                        DVec3::new(lo.x + (hi.x - lo.x) * u, lo.y + (hi.y - lo.y) * w, lo.z)
                    };
                    let (u0, u1, w0, w1) = (
                        i as f64 / 4.0,
                        (i + 1) as f64 / 4.0,
                        j as f64 / 4.0,
                        (j + 1) as f64 / 4.0,
                    );
                    parts += p.flux_through(&[at(u0, w0), at(u1, w0), at(u1, w1), at(u0, w1)]);
                }
            }
            assert!((parts / whole - 1.0).abs() < 1e-10, "{parts} vs {whole}");
        }
    }

    #[test]
    fn flux_through_a_small_patch_is_intensity_times_solid_angle() {
        // A 1 mm square 2 m below a cosine source at 30 degrees off nadir.
        let p = cosine(1.0);
        let d = 2.0;
        let x = d * 30f64.to_radians().tan();
        let h = 0.0005;
        let sq = [
            DVec3::new(x - h, -h, -d),
            DVec3::new(x + h, -h, -d),
            DVec3::new(x + h, h, -d),
            DVec3::new(x - h, h, -d),
        ];
        let w = DVec3::new(x, 0.0, -d).normalize();
        let r2 = x * x + d * d;
        let expect = p.intensity(w) * (4.0 * h * h) * (d / r2.sqrt()) / r2;
        let got = p.flux_through(&sq);
        assert!((got / expect - 1.0).abs() < 1e-6, "{got} vs {expect}");
    }

    #[test]
    fn type_b_axes_put_the_beam_at_nadir() {
        let v = [-90.0, -45.0, 0.0, 45.0, 90.0];
        let h = [0.0, 45.0, 90.0];
        let c: Vec<Vec<f64>> = h
            .iter()
            .map(|&hh| v.iter().map(|&vv| 1000.0 - 5.0 * hh - 2.0 * vv).collect())
            .collect();
        let p = Photometry::from_table(PhotometricType::B, Symmetry::Lateral, &h, &v, &c).unwrap();
        assert!((p.intensity(-DVec3::Z) - 1000.0).abs() < 1e-9);
        // H = 45, V = 0: toward +x and down; H = -45 mirrors it.
        let w = DVec3::new(1.0, 0.0, -1.0).normalize();
        assert!((p.intensity(w) - 775.0).abs() < 1e-9, "{}", p.intensity(w));
        let w = DVec3::new(-1.0, 0.0, -1.0).normalize();
        assert!((p.intensity(w) - 775.0).abs() < 1e-9);
        // V = 45 at H = 0: toward +y (the pole) and down.
        let w = DVec3::new(0.0, 1.0, -1.0).normalize();
        assert!((p.intensity(w) - 910.0).abs() < 1e-9, "{}", p.intensity(w));
        // Behind (H = 180): outside the table, dark.
        assert_eq!(p.intensity(DVec3::Z), 0.0);
    }
}
