//! Calculation objects: the points and grids where a lighting designer reads illuminance.
//!
//! A [`Calculation`] (scene key `calculations`) is virtual: it blocks no light, is not meshed,
//! and receives light on its front side (the side its normal points to), or on both sides when
//! `two_sided`. Its values are computed at the points themselves, by a final gather from the
//! solved radiosity ([`gather`]), never read off patch averages.
//!
//! - `points`: explicit positions with their normals.
//! - `grid`: a planar polygon (counter-clockwise seen from the front, validated like a
//!   surface's face) covered by cells; the points sit at the cell centres that lie inside the
//!   polygon at least `border` from its edges, with the polygon's normal. The cell lattice is
//!   laid in the polygon's plane: axis `u` along its first edge, `v = n x u`, over the
//!   bounding rectangle of the polygon shrunk by `border`. With a numeric `spacing` the cells
//!   are squares of exactly that side, `ceil(extent / spacing)` per axis, centred on the
//!   rectangle; with `"spacing": "auto"` the cells follow EN 12464-1:2021 (section 5.2.3, and
//!   2011 Annex): the maximum cell size is `p = 0.2 * 5^log10(d)` metres with `d` the longer
//!   side of the rectangle (the shorter one when their ratio is 2 or more); the number of
//!   cells along `d` is `ceil(d / p)`, and the other side gets the whole number of cells
//!   nearest to its length over that size; both tile the rectangle exactly.
//!
//! Values are reported per point (RGB irradiance, its standard error, the direct/indirect
//! split) and summarised per object on one scalar: the Rec. 709 luminance weighting `Y =
//! 0.2126 R + 0.7152 G + 0.0722 B` of the irradiance (the value itself in a grey scene), times
//! the object's `maintenance_factor` (EN 12464-1's maintained illuminance `E_m = MF * E_new`).
//! [`Stats`] gives `min`, `avg` (arithmetic mean over the points), `max`, `U0 = min / avg` and
//! `min / max`; an optional [`Target`] is checked against them ([`Compliance`]).

pub mod gather;
pub mod output;

use glam::{DVec2, DVec3};
use meshing::Polygon;

use crate::color::Rgb;

pub use gather::{evaluate, CalcOptions, CalculationResult, PointValue};
pub use output::{Check, Compliance, Stats};

/// Most points one calculation object may have (a grid whose spacing would make more is an
/// error before anything is allocated).
pub const MAX_POINTS: usize = 1_000_000;

/// Most points the calculation objects of one scene may have together (a scene file of a few
/// hundred bytes must not allocate gigabytes).
pub const MAX_SCENE_POINTS: usize = 4 * MAX_POINTS;

/// The scalar that statistics and targets use: the Rec. 709 luminance weighting of an RGB
/// value ([`Rgb::luminance`]).
pub fn scalar(v: Rgb) -> f64 {
    v.luminance()
}

/// One calculation point: where, and which way its receiving side faces (unit normal).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CalcPoint {
    pub position: DVec3,
    pub normal: DVec3,
}

/// Targets of a calculation object (EN 12464-1 style): each given bound must hold for the
/// maintained values.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Target {
    /// Least average value `Ē` (the maintained illuminance `Ē_m`), scene units.
    pub avg: Option<f64>,
    /// Least minimum value.
    pub min: Option<f64>,
    /// Least uniformity `U0 = min / avg`.
    pub u0: Option<f64>,
}

/// How a grid's cells lie in its plane: cell `(i, j)` has its centre at
/// `origin + (i + 0.5) su u + (j + 0.5) sv v`.
#[derive(Clone, Debug, PartialEq)]
pub struct GridLayout {
    /// The corner of cell (0, 0), in the plane.
    pub origin: DVec3,
    /// Unit axes of the plane: `u` along the polygon's first edge, `v = n x u`.
    pub u: DVec3,
    pub v: DVec3,
    pub columns: usize,
    pub rows: usize,
    /// Cell sides along `u` and `v`, scene units (equal unless the spacing is automatic).
    pub spacing: [f64; 2],
    /// Per cell (row-major, `j * columns + i`): the index of its point, if it has one.
    pub cells: Vec<Option<u32>>,
    /// The polygon in plane coordinates relative to `origin` (scene units along `u`, `v`).
    pub outline: Vec<DVec2>,
    /// Whether the spacing came from EN 12464-1's rule.
    pub automatic: bool,
}

/// A validated calculation object.
#[derive(Clone, Debug, PartialEq)]
pub struct Calculation {
    /// Unique among the scene's calculation objects; names the output files.
    pub name: String,
    pub points: Vec<CalcPoint>,
    /// The lattice of a grid (None for explicit points).
    pub grid: Option<GridLayout>,
    /// Receive on both sides: the value is the sum of the two sides' irradiance.
    pub two_sided: bool,
    pub target: Option<Target>,
    /// Maintained over new values, in (0, 1].
    pub maintenance_factor: f64,
}

/// What a grid asks for, before it is laid out.
#[derive(Clone, Debug, PartialEq)]
pub struct GridSpec {
    pub polygon: Vec<DVec3>,
    /// Cell side in scene units, or None for EN 12464-1's automatic spacing.
    pub spacing: Option<f64>,
    /// Distance kept from the polygon's edges, scene units, >= 0.
    pub border: f64,
}

/// Why a calculation object is unusable (the scene loader adds the file and the name).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CalcError {
    #[error("point {index}: position must be finite")]
    Position { index: usize },
    #[error("point {index}: normal {normal:?} must be finite and non-zero")]
    Normal { index: usize, normal: [f64; 3] },
    #[error("it has no points")]
    Empty,
    #[error("grid polygon: {0}")]
    Polygon(meshing::PolygonError),
    #[error("grid spacing {0} must be finite and > 0")]
    Spacing(f64),
    #[error("grid border {0} must be finite and >= 0")]
    Border(f64),
    #[error("the border {border} leaves no area inside the grid polygon")]
    NoArea { border: f64 },
    #[error("grid spacing {spacing} would make {cells:.3e} cells, more than the limit of {limit} points per object", limit = MAX_POINTS)]
    TooManyPoints { spacing: f64, cells: f64 },
    #[error("maintenance_factor {0} must lie in (0, 1]")]
    MaintenanceFactor(f64),
    #[error("target {key} {value} must be finite and >= 0 ({hint})")]
    Target {
        key: &'static str,
        value: f64,
        hint: &'static str,
    },
}

impl Calculation {
    /// Validates explicit points: finite positions, finite non-zero normals (normalised here).
    ///
    /// # Errors
    /// [`CalcError::Position`], [`CalcError::Normal`] or [`CalcError::Empty`].
    pub fn from_points(name: String, points: &[(DVec3, DVec3)]) -> Result<Calculation, CalcError> {
        if points.is_empty() {
            return Err(CalcError::Empty);
        }
        let mut out = Vec::with_capacity(points.len());
        for (index, &(position, normal)) in points.iter().enumerate() {
            if !position.is_finite() {
                return Err(CalcError::Position { index });
            }
            let len = normal.length();
            if !(normal.is_finite() && len > 0.0 && len.is_finite()) {
                return Err(CalcError::Normal {
                    index,
                    normal: normal.to_array(),
                });
            }
            out.push(CalcPoint {
                position,
                normal: normal / len,
            });
        }
        Ok(Calculation {
            name,
            points: out,
            grid: None,
            two_sided: false,
            target: None,
            maintenance_factor: 1.0,
        })
    }

    /// Lays out a grid (module doc); `metres_per_unit` converts scene units to metres for the
    /// automatic spacing.
    ///
    /// # Errors
    /// A [`CalcError`] naming what is wrong with the polygon, spacing or border.
    pub fn from_grid(
        name: String,
        spec: &GridSpec,
        metres_per_unit: f64,
    ) -> Result<Calculation, CalcError> {
        let polygon = Polygon::new(spec.polygon.clone()).map_err(CalcError::Polygon)?;
        if let Some(s) = spec.spacing {
            if !(s.is_finite() && s > 0.0) {
                return Err(CalcError::Spacing(s));
            }
        }
        if !(spec.border.is_finite() && spec.border >= 0.0) {
            return Err(CalcError::Border(spec.border));
        }
        let v3 = polygon.vertices();
        let n = polygon.normal();
        let u = (v3[1] - v3[0]).normalize();
        let v = n.cross(u);
        let base = v3[0];
        let plane: Vec<DVec2> = v3
            .iter()
            .map(|&p| DVec2::new((p - base).dot(u), (p - base).dot(v)))
            .collect();
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for &p in &plane {
            lo = lo.min(p);
            hi = hi.max(p);
        }
        let (lo, hi) = (lo + spec.border, hi - spec.border);
        let extent = hi - lo;
        if !(extent.x > 0.0 && extent.y > 0.0) {
            return Err(CalcError::NoArea {
                border: spec.border,
            });
        }
        let (counts, spacing, origin2) = match spec.spacing {
            Some(s) => {
                let count = |e: f64| (e / s * (1.0 - 1e-12)).ceil().max(1.0);
                let (cu, cv) = (count(extent.x), count(extent.y));
                if cu * cv > MAX_POINTS as f64 {
                    return Err(CalcError::TooManyPoints {
                        spacing: s,
                        cells: cu * cv,
                    });
                }
                // Centred: the lattice overhangs the rectangle equally on both sides.
                let origin = lo - (DVec2::new(cu, cv) * s - extent) / 2.0;
                ((cu as usize, cv as usize), [s, s], origin)
            }
            None => {
                let (cu, cv) = automatic_cells(extent * metres_per_unit);
                if cu * cv > MAX_POINTS as f64 {
                    return Err(CalcError::TooManyPoints {
                        spacing: (extent.x / cu).max(extent.y / cv),
                        cells: cu * cv,
                    });
                }
                (
                    (cu as usize, cv as usize),
                    [extent.x / cu, extent.y / cv],
                    lo,
                )
            }
        };
        let outline: Vec<DVec2> = plane.iter().map(|&p| p - origin2).collect();
        let tolerance = 1e-9 * (extent.x + extent.y);
        let mut cells = vec![None; counts.0 * counts.1];
        let mut points = Vec::new();
        for j in 0..counts.1 {
            for i in 0..counts.0 {
                let c = DVec2::new((i as f64 + 0.5) * spacing[0], (j as f64 + 0.5) * spacing[1]);
                if !inside(&outline, c) || edge_distance(&outline, c) < spec.border - tolerance {
                    continue;
                }
                cells[j * counts.0 + i] = Some(points.len() as u32);
                let q = c + origin2;
                points.push(CalcPoint {
                    position: base + q.x * u + q.y * v,
                    normal: n,
                });
            }
        }
        if points.is_empty() {
            return Err(CalcError::NoArea {
                border: spec.border,
            });
        }
        Ok(Calculation {
            name,
            points,
            grid: Some(GridLayout {
                origin: base + origin2.x * u + origin2.y * v,
                u,
                v,
                columns: counts.0,
                rows: counts.1,
                spacing,
                cells,
                outline,
                automatic: spec.spacing.is_none(),
            }),
            two_sided: false,
            target: None,
            maintenance_factor: 1.0,
        })
    }

    /// Sets the maintenance factor, checked to lie in (0, 1].
    ///
    /// # Errors
    /// [`CalcError::MaintenanceFactor`].
    pub fn with_maintenance_factor(mut self, mf: f64) -> Result<Calculation, CalcError> {
        if !(mf > 0.0 && mf <= 1.0) {
            return Err(CalcError::MaintenanceFactor(mf));
        }
        self.maintenance_factor = mf;
        Ok(self)
    }

    /// Sets the target, each bound checked (finite, >= 0; `u0` at most 1).
    ///
    /// # Errors
    /// [`CalcError::Target`].
    pub fn with_target(mut self, target: Target) -> Result<Calculation, CalcError> {
        let check = |key, value: Option<f64>, max: f64, hint| match value {
            Some(x) if !(x.is_finite() && x >= 0.0 && x <= max) => Err(CalcError::Target {
                key,
                value: x,
                hint,
            }),
            _ => Ok(()),
        };
        check("avg", target.avg, f64::MAX, "an average in scene units")?;
        check("min", target.min, f64::MAX, "a minimum in scene units")?;
        check("u0", target.u0, 1.0, "a uniformity min/avg, at most 1")?;
        self.target = Some(target);
        Ok(self)
    }
}

/// EN 12464-1's cell counts for a rectangle of sides `sides` (metres): `p = 0.2 * 5^log10(d)`
/// with `d` the longer side, or the shorter one when the ratio is 2 or more; `ceil(d / p)` cells
/// along `d`, the nearest whole number of cells of that size along the other side (at least 1).
pub fn automatic_cells(sides: DVec2) -> (f64, f64) {
    let (long, short) = (sides.x.max(sides.y), sides.x.min(sides.y));
    let d = if long / short < 2.0 { long } else { short };
    let p = automatic_spacing(d);
    let along_d = (d / p * (1.0 - 1e-12)).ceil().max(1.0);
    let size = d / along_d;
    let other_side = if d == sides.x { sides.y } else { sides.x };
    let other = (other_side / size).round().max(1.0);
    if d == sides.x {
        (along_d, other)
    } else {
        (other, along_d)
    }
}

/// EN 12464-1's largest grid cell `p = 0.2 * 5^log10(d)` metres for a side `d` metres.
pub fn automatic_spacing(d: f64) -> f64 {
    0.2 * 5f64.powf(d.log10())
}

/// Whether `p` lies inside the simple polygon `poly` (even-odd rule).
fn inside(poly: &[DVec2], p: DVec2) -> bool {
    let mut inside = false;
    let n = poly.len();
    for k in 0..n {
        let (a, b) = (poly[k], poly[(k + 1) % n]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                inside = !inside;
            }
        }
    }
    inside
}

/// The distance from `p` to the nearest edge of `poly`.
fn edge_distance(poly: &[DVec2], p: DVec2) -> f64 {
    let n = poly.len();
    (0..n)
        .map(|k| {
            let (a, b) = (poly[k], poly[(k + 1) % n]);
            let ab = b - a;
            let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            (a + t * ab - p).length()
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(w: f64, h: f64, z: f64) -> Vec<DVec3> {
        vec![
            DVec3::new(0.0, 0.0, z),
            DVec3::new(w, 0.0, z),
            DVec3::new(w, h, z),
            DVec3::new(0.0, h, z),
        ]
    }

    #[test]
    fn a_grid_puts_points_at_cell_centres_inside_the_border() {
        let spec = GridSpec {
            polygon: rect(4.0, 3.0, 0.8),
            spacing: Some(0.5),
            border: 0.5,
        };
        let c = Calculation::from_grid("wp".into(), &spec, 1.0).unwrap();
        let g = c.grid.as_ref().unwrap();
        // 3 x 2 inside the border: 6 x 4 cells of 0.5 exactly.
        assert_eq!((g.columns, g.rows, g.spacing), (6, 4, [0.5, 0.5]));
        assert_eq!(c.points.len(), 24);
        assert_eq!(c.points[0].position, DVec3::new(0.75, 0.75, 0.8));
        assert_eq!(c.points[23].position, DVec3::new(3.25, 2.25, 0.8));
        assert!(c.points.iter().all(|p| p.normal == DVec3::Z));
        // A spacing that does not divide: 3 cells of 0.8 centred on 2.0 (overhang 0.2 each).
        let spec = GridSpec {
            polygon: rect(2.0, 0.8, 0.0),
            spacing: Some(0.8),
            border: 0.0,
        };
        let c = Calculation::from_grid("wp".into(), &spec, 1.0).unwrap();
        let xs: Vec<f64> = c.points.iter().map(|p| p.position.x).collect();
        assert_eq!(xs.len(), 3);
        for (x, want) in xs.iter().zip([0.2, 1.0, 1.8]) {
            assert!((x - want).abs() < 1e-12, "{xs:?}");
        }
    }

    #[test]
    fn an_l_shaped_grid_drops_cells_outside_and_near_the_edges() {
        // L: the 2 x 2 square minus its upper right 1 x 1 quarter.
        let l = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(2.0, 1.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(1.0, 2.0, 0.0),
            DVec3::new(0.0, 2.0, 0.0),
        ];
        let spec = GridSpec {
            polygon: l.clone(),
            spacing: Some(0.5),
            border: 0.0,
        };
        let c = Calculation::from_grid("l".into(), &spec, 1.0).unwrap();
        assert_eq!(
            c.points.len(),
            12,
            "16 cells minus the 4 of the missing quarter"
        );
        let g = c.grid.as_ref().unwrap();
        assert_eq!(g.cells.iter().filter(|c| c.is_some()).count(), 12);
        assert!(g.cells[3 * 4 + 3].is_none() && g.cells[0].is_some());
        // A border of 0.3 removes the cells whose centres are within 0.3 of an edge.
        let spec = GridSpec {
            border: 0.3,
            spacing: Some(0.2),
            ..spec
        };
        let c = Calculation::from_grid("l".into(), &spec, 1.0).unwrap();
        let poly: Vec<DVec2> = l.iter().map(|p| p.truncate()).collect();
        for p in &c.points {
            let q = p.position.truncate();
            assert!(
                inside(&poly, q) && edge_distance(&poly, q) >= 0.3 - 1e-9,
                "{q}"
            );
        }
        assert!(!c.points.is_empty());
    }

    #[test]
    fn automatic_spacing_follows_en_12464() {
        // p = 0.2 * 5^log10(d): 0.2 m at 1 m, 1 m at 10 m.
        assert!((automatic_spacing(1.0) - 0.2).abs() < 1e-15);
        assert!((automatic_spacing(10.0) - 1.0).abs() < 1e-12);
        // A 6 x 4 m room: d = 6, p = 0.2 * 5^0.778 = 0.7007, 9 cells of 0.667 along 6, then
        // round(4 / 0.667) = 6 along 4.
        assert_eq!(automatic_cells(DVec2::new(6.0, 4.0)), (9.0, 6.0));
        // A corridor 10 x 2 m (ratio 5): d = 2, p = 0.325, 7 cells along 2, round(10 / (2/7))
        // = 35 along 10.
        assert_eq!(automatic_cells(DVec2::new(2.0, 10.0)), (7.0, 35.0));
        // Scene units of millimetres: the same room at 6000 x 4000 gives the same cells.
        let spec = GridSpec {
            polygon: rect(6000.0, 4000.0, 0.0),
            spacing: None,
            border: 0.0,
        };
        let c = Calculation::from_grid("mm".into(), &spec, 1e-3).unwrap();
        let g = c.grid.unwrap();
        assert_eq!((g.columns, g.rows, g.automatic), (9, 6, true));
        assert!((g.spacing[0] - 6000.0 / 9.0).abs() < 1e-9);
    }

    #[test]
    fn bad_objects_are_refused_with_the_reason() {
        let grid = |spacing, border| GridSpec {
            polygon: rect(1.0, 1.0, 0.0),
            spacing,
            border,
        };
        let e = |s: &GridSpec| Calculation::from_grid("g".into(), s, 1.0).unwrap_err();
        assert_eq!(e(&grid(Some(0.0), 0.0)), CalcError::Spacing(0.0));
        assert!(e(&grid(Some(f64::NAN), 0.0)).to_string().contains("NaN"));
        assert_eq!(e(&grid(Some(0.1), -1.0)), CalcError::Border(-1.0));
        assert_eq!(e(&grid(Some(0.1), 0.5)), CalcError::NoArea { border: 0.5 });
        assert!(matches!(
            e(&grid(Some(1e-4), 0.0)),
            CalcError::TooManyPoints { .. }
        ));
        let bent = GridSpec {
            polygon: vec![DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.5), DVec3::Y],
            spacing: Some(0.1),
            border: 0.0,
        };
        assert!(matches!(e(&bent), CalcError::Polygon(_)));
        let p = |pos: DVec3, n: DVec3| Calculation::from_points("p".into(), &[(pos, n)]);
        assert_eq!(
            p(DVec3::ZERO, DVec3::ZERO).unwrap_err(),
            CalcError::Normal {
                index: 0,
                normal: [0.0; 3]
            }
        );
        assert_eq!(
            p(DVec3::splat(f64::INFINITY), DVec3::Z).unwrap_err(),
            CalcError::Position { index: 0 }
        );
        assert_eq!(
            Calculation::from_points("p".into(), &[]).unwrap_err(),
            CalcError::Empty
        );
        let ok = p(DVec3::ZERO, DVec3::new(0.0, 0.0, 2.0)).unwrap();
        assert_eq!(ok.points[0].normal, DVec3::Z);
        assert!(ok.clone().with_maintenance_factor(0.0).is_err());
        assert!(ok.clone().with_maintenance_factor(0.8).is_ok());
        let t = Target {
            u0: Some(1.5),
            ..Target::default()
        };
        assert!(ok.with_target(t).is_err());
    }
}
