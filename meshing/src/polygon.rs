//! Validated planar polygons.
use glam::DVec3;

/// Allowed distance of any vertex from the polygon's best-fit plane, relative to its diameter.
pub const PLANARITY_TOLERANCE: f64 = 1e-4;

/// A simple (non-self-intersecting), planar polygon with non-zero area, possibly concave,
/// counter-clockwise seen from its front.
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    vertices: Vec<DVec3>,
    normal: DVec3,
    area: f64,
}

/// Why a list of points is not a valid polygon.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PolygonError {
    #[error("a polygon needs at least 3 vertices, got {count}")]
    TooFewVertices { count: usize },
    #[error("vertex {index} has a non-finite coordinate")]
    NonFinite { index: usize },
}
