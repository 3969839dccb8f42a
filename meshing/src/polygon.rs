//! Validated planar polygons.
//!
//! The normal is Newell's vector area `N = 1/2 sum_i v_i x v_(i+1)` (Newell 1972, see Sutherland,
//! Sproull & Schumacker 1974), exact for planar polygons and the least-squares-stable choice for
//! slightly non-planar ones; `|N|` is the area. The area centroid is the signed-area weighted mean
//! of the fan triangles' centroids. Triangulation is ear clipping (Meisters 1975, "Polygons have
//! ears") in the polygon's plane, preferring the best-shaped ear for small polygons.
//!
//! | constant | meaning | value |
//! |---|---|---|
//! | [`PLANARITY_TOLERANCE`] | max vertex distance from the best-fit plane, relative to the diameter | 1e-4 |
//! | `ZERO_AREA` | area below `ZERO_AREA * diameter^2` is degenerate | 1e-12 |
//! | `DUPLICATE` | consecutive vertices closer than `DUPLICATE * bbox diagonal` are merged | 1e-10 |
//!
//! Error: all quantities are computed in f64 relative to a vertex of the polygon, so their
//! relative error is a few ulps times the condition of the geometry (diameter^2 / area).
//! Validation costs O(n^2) for n vertices (pairwise edge tests; the diameter O(d^2) for d
//! distinct positions), triangulation O(n^2) to O(n^3).

use glam::{DVec2, DVec3};

/// Allowed distance of any vertex from the polygon's best-fit plane, relative to its diameter.
pub const PLANARITY_TOLERANCE: f64 = 1e-4;

/// Area below `ZERO_AREA * diameter^2` counts as zero.
const ZERO_AREA: f64 = 1e-12;

/// Consecutive vertices closer than this times the bounding-box diagonal are one vertex.
const DUPLICATE: f64 = 1e-10;

/// Orientation tests treat `|orient| <= ORIENT_EPS * diameter^2` as collinear.
const ORIENT_EPS: f64 = 1e-12;

/// Ear clipping compares all ears and keeps the best-shaped one up to this many vertices.
const BEST_EAR_MAX_VERTICES: usize = 64;

/// A simple (non-self-intersecting), planar polygon with non-zero area, possibly concave,
/// counter-clockwise seen from its front.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    vertices: Vec<DVec3>,
    normal: DVec3,
    area: f64,
    centroid: DVec3,
    diameter: f64,
    convex: bool,
}

/// Largest coordinate magnitude of a vertex: the ray tracer's f32 boxes handle no more (its
/// `MAX_COORDINATE` is this one), and products of coordinates stay far from f64 overflow.
pub const MAX_COORDINATE: f64 = 1e30;

/// Smallest polygon diameter: below it squared lengths (areas, orientation tests) approach the
/// f64 subnormal range and lose their digits.
pub const MIN_DIAMETER: f64 = 1e-30;

/// Why a list of points is not a valid polygon.
///
/// Vertex and edge indices refer to the list as given (edge `k` starts at vertex `k`).
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PolygonError {
    /// Fewer than 3 distinct vertices (after merging repeated consecutive vertices).
    #[error("a polygon needs at least 3 distinct vertices, got {count}")]
    TooFewVertices { count: usize },
    /// A coordinate is NaN or infinite.
    #[error("vertex {index} has a non-finite coordinate")]
    NonFinite { index: usize },
    /// A coordinate is finite but beyond [`MAX_COORDINATE`].
    #[error(
        "vertex {index} has a coordinate of {coordinate:e}, beyond the limit of {MAX_COORDINATE:e} \
         (the ray tracer's): give coordinates in a larger unit (length_unit says which)"
    )]
    OutOfRange { index: usize, coordinate: f64 },
    /// The polygon is smaller than [`MIN_DIAMETER`] across.
    #[error(
        "the polygon is {diameter:e} across, below the smallest size of {MIN_DIAMETER:e} the \
         geometry tests resolve: give coordinates in a smaller unit (length_unit says which)"
    )]
    TooSmall { diameter: f64 },
    /// The vertices are collinear (or the polygon folds onto itself with no net area).
    #[error(
        "the polygon has no area ({area:e} for a diameter of {diameter:e}): its vertices are \
         collinear"
    )]
    ZeroArea { area: f64, diameter: f64 },
    /// A vertex lies too far from the best-fit plane.
    #[error(
        "the polygon is not planar: a vertex lies {deviation:e} from the best-fit plane, over the \
         tolerance of {tolerance:e} (1e-4 of the diameter); split the face into triangles"
    )]
    NonPlanar { deviation: f64, tolerance: f64 },
    /// Two edges cross or touch; edge `k` runs from vertex `k` to the next.
    #[error(
        "the polygon intersects itself: edge {edge_a} and edge {edge_b} cross or touch (edge k \
         runs from vertex k to the next)"
    )]
    SelfIntersecting { edge_a: usize, edge_b: usize },
}

impl Polygon {
    /// The same polygon seen from behind: vertices in reverse order, normal negated (area,
    /// centroid, diameter and convexity unchanged).
    pub fn reversed(&self) -> Polygon {
        let mut vertices = self.vertices.clone();
        vertices.reverse();
        Polygon {
            vertices,
            normal: -self.normal,
            area: self.area,
            centroid: self.centroid,
            diameter: self.diameter,
            convex: self.convex,
        }
    }

    /// Validates a polygon: at least 3 distinct finite vertices, non-zero area, planar within
    /// [`PLANARITY_TOLERANCE`], and simple. Repeated consecutive vertices (and a closing repeat
    /// of the first) are dropped.
    ///
    /// # Errors
    /// The first violated condition, as a [`PolygonError`].
    pub fn new(vertices: Vec<DVec3>) -> Result<Polygon, PolygonError> {
        if vertices.len() < 3 {
            return Err(PolygonError::TooFewVertices {
                count: vertices.len(),
            });
        }
        if let Some(index) = vertices.iter().position(|v| !v.is_finite()) {
            return Err(PolygonError::NonFinite { index });
        }
        if let Some(index) = vertices
            .iter()
            .position(|v| v.abs().max_element() > MAX_COORDINATE)
        {
            return Err(PolygonError::OutOfRange {
                index,
                coordinate: vertices[index].abs().max_element(),
            });
        }
        // The bounding-box diagonal bounds the diameter within a factor sqrt(3).
        let (lo, hi) = vertices
            .iter()
            .fold((DVec3::MAX, DVec3::MIN), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        let extent = (hi - lo).length();
        if extent < MIN_DIAMETER {
            return Err(if extent == 0.0 {
                PolygonError::TooFewVertices { count: 1 }
            } else {
                PolygonError::TooSmall { diameter: extent }
            });
        }
        let (vertices, original) = dedup(vertices);
        let n = vertices.len();
        if n < 3 {
            return Err(PolygonError::TooFewVertices { count: n });
        }
        let diameter = diameter_of(&vertices);
        let o = vertices[0];
        let mut newell = DVec3::ZERO;
        for i in 0..n {
            newell += (vertices[i] - o).cross(vertices[(i + 1) % n] - o);
        }
        let area = 0.5 * newell.length();
        if area.is_nan() || area <= ZERO_AREA * diameter * diameter {
            // No net area: collinear vertices (degenerate), or a polygon that spans a plane
            // and folds onto itself (a symmetric bowtie), which crosses itself.
            return Err(match folded_crossing(&vertices, diameter) {
                Some((a, b)) => PolygonError::SelfIntersecting {
                    edge_a: original[a],
                    edge_b: original[b],
                },
                None => PolygonError::ZeroArea { area, diameter },
            });
        }
        let normal = newell / newell.length();

        // The plane with this normal that minimises the largest distance lies midway between
        // the extreme vertex offsets.
        let (lo, hi) = vertices.iter().fold((f64::MAX, f64::MIN), |(lo, hi), v| {
            let d = (*v - o).dot(normal);
            (lo.min(d), hi.max(d))
        });
        let deviation = 0.5 * (hi - lo);
        let tolerance = PLANARITY_TOLERANCE * diameter;
        if deviation > tolerance {
            return Err(PolygonError::NonPlanar {
                deviation,
                tolerance,
            });
        }

        let (u, v) = plane_basis(normal);
        let pts: Vec<DVec2> = vertices
            .iter()
            .map(|p| DVec2::new((*p - o).dot(u), (*p - o).dot(v)))
            .collect();
        let eps = ORIENT_EPS * diameter * diameter;
        if let Some((a, b)) = first_intersection(&pts, eps) {
            return Err(PolygonError::SelfIntersecting {
                edge_a: original[a],
                edge_b: original[b],
            });
        }

        let mut weighted = DVec3::ZERO;
        let mut total = 0.0;
        for i in 1..n - 1 {
            let (b, c) = (vertices[i] - o, vertices[i + 1] - o);
            let w = b.cross(c).dot(normal);
            weighted += w * (b + c);
            total += w;
        }
        let centroid = o + weighted / (3.0 * total);
        let convex = (0..n).all(|i| orient(pts[(i + n - 1) % n], pts[i], pts[(i + 1) % n]) >= -eps);
        Ok(Polygon {
            vertices,
            normal,
            area,
            centroid,
            diameter,
            convex,
        })
    }

    /// The distinct vertices, counter-clockwise about [`Polygon::normal`].
    pub fn vertices(&self) -> &[DVec3] {
        &self.vertices
    }

    /// Unit normal by the right-hand rule over the vertices (Newell's method).
    pub fn normal(&self) -> DVec3 {
        self.normal
    }

    /// Area (length of Newell's vector area).
    pub fn area(&self) -> f64 {
        self.area
    }

    /// Area centroid.
    pub fn centroid(&self) -> DVec3 {
        self.centroid
    }

    /// Largest distance between two vertices.
    pub fn diameter(&self) -> f64 {
        self.diameter
    }

    /// Whether no interior angle exceeds 180 degrees (straight angles allowed).
    pub fn is_convex(&self) -> bool {
        self.convex
    }

    /// Sum of the edge lengths.
    pub fn perimeter(&self) -> f64 {
        let n = self.vertices.len();
        (0..n)
            .map(|i| self.vertices[i].distance(self.vertices[(i + 1) % n]))
            .sum()
    }

    /// Longest edge length.
    pub fn longest_edge(&self) -> f64 {
        let n = self.vertices.len();
        (0..n)
            .map(|i| self.vertices[i].distance(self.vertices[(i + 1) % n]))
            .fold(0.0, f64::max)
    }

    /// Whether this is a quad whose four interior angles are all clearly below 180 degrees
    /// (sine of the turn above 1e-6), so a bilinear grid over it has convex cells.
    pub fn is_strictly_convex_quad(&self) -> bool {
        if self.vertices.len() != 4 {
            return false;
        }
        let v = &self.vertices;
        (0..4).all(|i| {
            let a = v[(i + 1) % 4] - v[i];
            let b = v[(i + 2) % 4] - v[(i + 1) % 4];
            a.cross(b).dot(self.normal) > 1e-6 * a.length() * b.length()
        })
    }

    /// The polygon projected to 2D coordinates in its plane (counter-clockwise), relative to the
    /// first vertex.
    pub(crate) fn projected(&self) -> Vec<DVec2> {
        let (u, v) = plane_basis(self.normal);
        let o = self.vertices[0];
        self.vertices
            .iter()
            .map(|p| DVec2::new((*p - o).dot(u), (*p - o).dot(v)))
            .collect()
    }

    /// Triangulates by ear clipping in the polygon's plane: `n - 2` triangles of indices into
    /// [`Polygon::vertices`], each counter-clockwise about the normal, covering the polygon
    /// exactly (concave polygons included).
    pub fn triangulate(&self) -> Vec<[usize; 3]> {
        let pts = self.projected();
        ear_clip(&pts, ORIENT_EPS * self.diameter * self.diameter)
    }
}

/// Drops consecutive repeats (and a closing repeat of the first vertex); also returns, per kept
/// vertex, its index in the input.
fn dedup(vertices: Vec<DVec3>) -> (Vec<DVec3>, Vec<usize>) {
    let (lo, hi) = vertices
        .iter()
        .fold((DVec3::MAX, DVec3::MIN), |(lo, hi), v| {
            (lo.min(*v), hi.max(*v))
        });
    let tol = DUPLICATE * (hi - lo).length();
    let mut kept: Vec<DVec3> = Vec::with_capacity(vertices.len());
    let mut original = Vec::with_capacity(vertices.len());
    for (i, v) in vertices.into_iter().enumerate() {
        if kept.last().is_some_and(|p| p.distance(v) <= tol) {
            continue;
        }
        kept.push(v);
        original.push(i);
    }
    while kept.len() > 1 && kept[kept.len() - 1].distance(kept[0]) <= tol {
        kept.pop();
        original.pop();
    }
    (kept, original)
}

/// For vertices with no net (Newell) area: the first two crossing edges in the plane the
/// vertices span, or None when they are collinear (within [`ZERO_AREA`] of the diameter
/// squared) or cross nowhere.
fn folded_crossing(v: &[DVec3], diameter: f64) -> Option<(usize, usize)> {
    let o = v[0];
    let far = v.iter().copied().max_by(|a, b| {
        (*a - o)
            .length_squared()
            .total_cmp(&(*b - o).length_squared())
    })?;
    let axis = (far - o).normalize_or_zero();
    let (side, spread) = v
        .iter()
        .map(|p| {
            let d = *p - o;
            (d - axis * d.dot(axis), (d - axis * d.dot(axis)).length())
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))?;
    if spread * diameter <= ZERO_AREA * diameter * diameter || axis == DVec3::ZERO {
        return None;
    }
    let normal = axis.cross(side / spread).normalize_or_zero();
    let (u, w) = plane_basis(normal);
    let pts: Vec<DVec2> = v
        .iter()
        .map(|p| DVec2::new((*p - o).dot(u), (*p - o).dot(w)))
        .collect();
    first_intersection(&pts, ORIENT_EPS * diameter * diameter)
}

/// Largest pairwise vertex distance, over the distinct positions (the same maximum, bit for
/// bit): O(d^2) for d distinct positions, so a face that lists a few points many times (an
/// OBJ `f 1 2 3 1 2 3 ...`) costs no more than its positions.
fn diameter_of(v: &[DVec3]) -> f64 {
    let mut seen = std::collections::HashSet::with_capacity(v.len());
    let v: Vec<DVec3> = v
        .iter()
        .filter(|p| seen.insert(p.to_array().map(f64::to_bits)))
        .copied()
        .collect();
    let mut d2: f64 = 0.0;
    for i in 0..v.len() {
        for j in i + 1..v.len() {
            d2 = d2.max(v[i].distance_squared(v[j]));
        }
    }
    d2.sqrt()
}

/// An orthonormal pair `(u, v)` with `u x v = n` (Duff et al. 2017), so counter-clockwise about
/// `n` stays counter-clockwise in `(u, v)` coordinates.
pub(crate) fn plane_basis(n: DVec3) -> (DVec3, DVec3) {
    let sign = 1.0f64.copysign(n.z);
    let a = -1.0 / (sign + n.z);
    let b = n.x * n.y * a;
    let u = DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
    (u, n.cross(u))
}

/// Twice the signed area of triangle `abc` (> 0 counter-clockwise).
fn orient(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    (b - a).perp_dot(c - a)
}

/// Whether `p`, within `eps` of the line `ab` (as `d = orient(a, b, p)`), lies on segment `ab`.
fn on_segment(a: DVec2, b: DVec2, p: DVec2, d: f64, eps: f64) -> bool {
    d.abs() <= eps && (p - a).dot(b - a) >= 0.0 && (p - b).dot(a - b) >= 0.0
}

/// Whether closed segments `p1p2` and `q1q2` share a point (touching counts).
fn segments_meet(p1: DVec2, p2: DVec2, q1: DVec2, q2: DVec2, eps: f64) -> bool {
    let d1 = orient(q1, q2, p1);
    let d2 = orient(q1, q2, p2);
    let d3 = orient(p1, p2, q1);
    let d4 = orient(p1, p2, q2);
    let straddle = |x: f64, y: f64| (x > eps && y < -eps) || (x < -eps && y > eps);
    if straddle(d1, d2) && straddle(d3, d4) {
        return true;
    }
    on_segment(q1, q2, p1, d1, eps)
        || on_segment(q1, q2, p2, d2, eps)
        || on_segment(p1, p2, q1, d3, eps)
        || on_segment(p1, p2, q2, d4, eps)
}

/// The first pair of edges (by index) that makes the polygon non-simple: non-adjacent edges
/// that meet, or adjacent edges that fold back onto each other.
fn first_intersection(p: &[DVec2], eps: f64) -> Option<(usize, usize)> {
    let n = p.len();
    let edge = |i: usize| (p[i], p[(i + 1) % n]);
    for i in 0..n {
        // Adjacent edges i and i+1 overlap when the turn at vertex i+1 is a full reversal.
        let (a, b, c) = (p[i], p[(i + 1) % n], p[(i + 2) % n]);
        if orient(a, b, c).abs() <= eps && (a - b).dot(c - b) > 0.0 {
            let j = (i + 1) % n;
            return Some((i.min(j), i.max(j)));
        }
    }
    for i in 0..n {
        let (a1, a2) = edge(i);
        let (lo, hi) = (a1.min(a2), a1.max(a2));
        for j in i + 2..n {
            if i == 0 && j == n - 1 {
                continue;
            }
            let (b1, b2) = edge(j);
            // Cheap bounding-box rejection before the orientation tests.
            let pad = 1e-9 * (hi - lo).max_element().max((b1 - b2).abs().max_element());
            if b1.max(b2).cmplt(lo - pad).any() || b1.min(b2).cmpgt(hi + pad).any() {
                continue;
            }
            if segments_meet(a1, a2, b1, b2, eps) {
                return Some((i, j));
            }
        }
    }
    None
}

/// Shape quality of a triangle in (0, 1]: `4 sqrt(3) area / sum of squared edges` (1 for
/// equilateral).
fn quality(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    let s = (b - a).length_squared() + (c - b).length_squared() + (a - c).length_squared();
    if s > 0.0 {
        2.0 * 3f64.sqrt() * orient(a, b, c) / s
    } else {
        0.0
    }
}

/// Ear clipping of a simple counter-clockwise polygon.
fn ear_clip(p: &[DVec2], eps: f64) -> Vec<[usize; 3]> {
    let n = p.len();
    let mut out = Vec::with_capacity(n.saturating_sub(2));
    let mut next: Vec<usize> = (0..n).map(|i| (i + 1) % n).collect();
    let mut prev: Vec<usize> = (0..n).map(|i| (i + n - 1) % n).collect();
    let mut remaining = n;
    let mut start = 0;
    let is_ear = |i: usize, prev: &[usize], next: &[usize]| -> bool {
        let (a, b, c) = (prev[i], i, next[i]);
        if orient(p[a], p[b], p[c]) <= eps {
            return false;
        }
        let mut j = next[c];
        while j != a {
            let q = p[j];
            if orient(p[a], p[b], q) >= -eps
                && orient(p[b], p[c], q) >= -eps
                && orient(p[c], p[a], q) >= -eps
            {
                return false;
            }
            j = next[j];
        }
        true
    };
    while remaining > 3 {
        let mut chosen = None;
        if remaining <= BEST_EAR_MAX_VERTICES {
            let mut best = f64::NEG_INFINITY;
            let mut i = start;
            for _ in 0..remaining {
                if is_ear(i, &prev, &next) {
                    let q = quality(p[prev[i]], p[i], p[next[i]]);
                    if q > best {
                        best = q;
                        chosen = Some(i);
                    }
                }
                i = next[i];
            }
        } else {
            let mut i = start;
            for _ in 0..remaining {
                if is_ear(i, &prev, &next) {
                    chosen = Some(i);
                    break;
                }
                i = next[i];
            }
        }
        // Rounding can hide every ear of a nearly degenerate polygon; clipping the most convex
        // vertex then still terminates and keeps the signed area.
        let i = chosen.unwrap_or_else(|| {
            let mut best = start;
            let mut best_turn = f64::NEG_INFINITY;
            let mut i = start;
            for _ in 0..remaining {
                let t = orient(p[prev[i]], p[i], p[next[i]]);
                if t > best_turn {
                    best_turn = t;
                    best = i;
                }
                i = next[i];
            }
            best
        });
        let (a, c) = (prev[i], next[i]);
        out.push([a, i, c]);
        next[a] = c;
        prev[c] = a;
        remaining -= 1;
        start = c;
    }
    let a = start;
    out.push([a, next[a], next[next[a]]]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn poly(pts: &[[f64; 3]]) -> Result<Polygon, PolygonError> {
        Polygon::new(pts.iter().map(|p| DVec3::from_array(*p)).collect())
    }

    fn l_shape() -> Vec<[f64; 3]> {
        vec![
            [0.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 2.0, 0.0],
            [0.0, 2.0, 0.0],
        ]
    }

    #[test]
    fn square_properties() {
        let p = poly(&[
            [0.0, 0.0, 1.0],
            [2.0, 0.0, 1.0],
            [2.0, 2.0, 1.0],
            [0.0, 2.0, 1.0],
        ])
        .unwrap();
        assert_eq!(p.vertices().len(), 4);
        assert!((p.area() - 4.0).abs() < 1e-15, "area {}", p.area());
        assert!(p.normal().abs_diff_eq(DVec3::Z, 1e-15), "{}", p.normal());
        assert!(p.centroid().abs_diff_eq(DVec3::new(1.0, 1.0, 1.0), 1e-15));
        assert!((p.diameter() - 8f64.sqrt()).abs() < 1e-15);
        assert!(p.is_convex() && p.is_strictly_convex_quad());
        assert!((p.perimeter() - 8.0).abs() < 1e-15);
    }

    #[test]
    fn clockwise_gives_back_normal() {
        let p = poly(&[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]).unwrap();
        assert!(p.normal().abs_diff_eq(-DVec3::Z, 1e-15), "{}", p.normal());
        assert!((p.area() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn l_shape_area_centroid_concavity() {
        // Union of three unit squares centred (0.5,0.5), (1.5,0.5), (0.5,1.5): centroid (5/6, 5/6).
        let p = poly(&l_shape()).unwrap();
        assert!((p.area() - 3.0).abs() < 1e-14);
        let c = p.centroid();
        assert!(
            c.abs_diff_eq(DVec3::new(5.0 / 6.0, 5.0 / 6.0, 0.0), 1e-14),
            "{c}"
        );
        assert!(!p.is_convex());
    }

    #[test]
    fn tilted_polygon_normal_and_area() {
        // A 3 x 2 rectangle in the plane x + y + z = 1, built from an orthonormal basis.
        let n = DVec3::ONE.normalize();
        let (u, v) = plane_basis(n);
        let o = n / 3f64.sqrt();
        let pts: Vec<DVec3> = [(0.0, 0.0), (3.0, 0.0), (3.0, 2.0), (0.0, 2.0)]
            .iter()
            .map(|(a, b)| o + *a * u + *b * v)
            .collect();
        let p = Polygon::new(pts).unwrap();
        assert!((p.area() - 6.0).abs() < 1e-13, "area {}", p.area());
        assert!(p.normal().abs_diff_eq(n, 1e-14), "{}", p.normal());
    }

    #[test]
    fn duplicates_are_dropped() {
        let p = poly(&[
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 0.0],
        ])
        .unwrap();
        assert_eq!(p.vertices().len(), 4);
    }

    #[test]
    fn error_too_few_vertices() {
        assert_eq!(
            poly(&[[0.0; 3], [1.0, 0.0, 0.0]]),
            Err(PolygonError::TooFewVertices { count: 2 })
        );
        assert_eq!(
            poly(&[[0.0; 3], [1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0; 3]]),
            Err(PolygonError::TooFewVertices { count: 2 })
        );
    }

    #[test]
    fn error_non_finite() {
        assert_eq!(
            poly(&[[0.0; 3], [1.0, 0.0, 0.0], [1.0, f64::NAN, 0.0]]),
            Err(PolygonError::NonFinite { index: 2 })
        );
        assert_eq!(
            poly(&[[0.0; 3], [f64::INFINITY, 0.0, 0.0], [1.0, 1.0, 0.0]]),
            Err(PolygonError::NonFinite { index: 1 })
        );
    }

    #[test]
    fn error_zero_area() {
        let r = poly(&[[0.0; 3], [1.0, 1.0, 1.0], [3.0, 3.0, 3.0]]);
        assert!(matches!(r, Err(PolygonError::ZeroArea { .. })), "{r:?}");
    }

    #[test]
    fn error_non_planar() {
        // A unit square with one corner lifted by 0.01: best-fit-plane deviation 0.0025.
        let r = poly(&[[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 0.01], [0.0, 1.0, 0.0]]);
        match r {
            Err(PolygonError::NonPlanar {
                deviation,
                tolerance,
            }) => {
                assert!(
                    (tolerance - 1e-4 * 2.0001f64.sqrt()).abs() < 1e-15,
                    "{tolerance}"
                );
                assert!((deviation - 0.0025).abs() < 0.0025 * 0.01, "{deviation}");
            }
            other => panic!("expected NonPlanar, got {other:?}"),
        }
        // Lifted by 1e-5 of the diameter: accepted.
        assert!(poly(&[[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 1e-5], [0.0, 1.0, 0.0]]).is_ok());
    }

    #[test]
    fn error_self_intersecting() {
        // Bow tie: edge 0 (0,0)-(1,1) crosses edge 2 (1,0)-(0,1).
        let r = poly(&[[0.0; 3], [1.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        assert!(
            matches!(
                r,
                Err(PolygonError::SelfIntersecting { .. }) | Err(PolygonError::ZeroArea { .. })
            ),
            "{r:?}"
        );
        // A bow tie with unequal lobes has net area, so the crossing is what is reported.
        let r = poly(&[[0.0; 3], [2.0, 2.0, 0.0], [2.0, 0.0, 0.0], [0.0, 1.0, 0.0]]);
        assert_eq!(
            r,
            Err(PolygonError::SelfIntersecting {
                edge_a: 0,
                edge_b: 2
            })
        );
        // A vertex touching a non-adjacent edge.
        let r = poly(&[
            [0.0, 0.0, 0.0],
            [4.0, 0.0, 0.0],
            [4.0, 4.0, 0.0],
            [2.0, 0.0, 0.0],
            [0.0, 4.0, 0.0],
        ]);
        assert!(
            matches!(r, Err(PolygonError::SelfIntersecting { .. })),
            "{r:?}"
        );
        // A spike folding back along its previous edge.
        let r = poly(&[[0.0; 3], [2.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]);
        assert!(
            matches!(r, Err(PolygonError::SelfIntersecting { .. })),
            "{r:?}"
        );
    }

    #[test]
    fn a_triangle_listed_many_times_is_self_intersecting_and_its_diameter_the_triangle_s() {
        // The fuzz regression `f 1 2 3 1 2 3 ...` of 32,700 corners (three positions): the
        // diameter is taken over the three distinct positions, not 5e8 pairs.
        let tri = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let many: Vec<DVec3> = (0..32_700).map(|k| tri[k % 3]).collect();
        assert_eq!(diameter_of(&many).to_bits(), 2f64.sqrt().to_bits());
        assert!(
            matches!(
                Polygon::new(many),
                Err(PolygonError::SelfIntersecting { .. })
            ),
            "a repeated loop touches itself"
        );
        // Distinct positions: the plain pairwise maximum.
        let square = [[0.0; 3], [3.0, 0.0, 0.0], [3.0, 4.0, 0.0], [0.0, 4.0, 0.0]];
        assert_eq!(poly(&square).unwrap().diameter(), 5.0);
    }

    #[test]
    fn error_messages_carry_numbers() {
        let e = PolygonError::NonPlanar {
            deviation: 0.5,
            tolerance: 0.25,
        };
        let s = e.to_string();
        assert!(s.contains("5e-1") && s.contains("2.5e-1"), "{s}");
    }

    fn check_triangulation(p: &Polygon) {
        let tris = p.triangulate();
        let n = p.vertices().len();
        assert_eq!(tris.len(), n - 2);
        let v = p.vertices();
        let mut sum = 0.0;
        for t in &tris {
            let c = (v[t[1]] - v[t[0]]).cross(v[t[2]] - v[t[0]]);
            let a = 0.5 * c.dot(p.normal());
            assert!(
                a > 0.0,
                "triangle {t:?} not counter-clockwise (signed area {a})"
            );
            sum += a;
        }
        assert!(
            (sum - p.area()).abs() <= 1e-12 * p.area(),
            "triangles sum to {sum}, polygon area {}",
            p.area()
        );
    }

    #[test]
    fn triangulates_concave_polygons() {
        check_triangulation(&poly(&l_shape()).unwrap());
        // U shape.
        let u = [
            [0.0, 0.0, 0.0],
            [3.0, 0.0, 0.0],
            [3.0, 3.0, 0.0],
            [2.0, 3.0, 0.0],
            [2.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
            [1.0, 3.0, 0.0],
            [0.0, 3.0, 0.0],
        ];
        check_triangulation(&poly(&u).unwrap());
        // A star with 40 points (80 vertices: past the best-ear limit) and a comb.
        let star: Vec<DVec3> = (0..80)
            .map(|k| {
                let t = k as f64 * std::f64::consts::PI / 40.0;
                let r = if k % 2 == 0 { 1.0 } else { 0.3 };
                DVec3::new(r * t.cos(), 0.0, -r * t.sin())
            })
            .collect();
        check_triangulation(&Polygon::new(star).unwrap());
        let mut comb = vec![DVec3::new(0.0, 0.0, 0.0), DVec3::new(20.0, 0.0, 0.0)];
        for k in (0..10).rev() {
            let x = 2.0 * k as f64;
            comb.push(DVec3::new(x + 2.0, 5.0, 0.0));
            comb.push(DVec3::new(x + 1.0, 5.0, 0.0));
            comb.push(DVec3::new(x + 1.0, 1.0, 0.0));
        }
        comb.pop();
        comb.push(DVec3::new(0.0, 5.0, 0.0));
        check_triangulation(&Polygon::new(comb).unwrap());
    }

    #[test]
    fn triangulates_collinear_vertices() {
        // A square with extra vertices in the middle of two edges.
        let p = poly(&[
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [2.0, 0.0, 0.0],
            [2.0, 2.0, 0.0],
            [1.0, 2.0, 0.0],
            [0.0, 2.0, 0.0],
        ])
        .unwrap();
        assert!(p.is_convex());
        check_triangulation(&p);
    }
}
