//! Geometry and rays: triangles, a BVH, closest-hit and any-hit queries.
