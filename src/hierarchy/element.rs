//! The element hierarchy: one quadtree per input patch (Hanrahan, Salzman & Aupperle 1991).
//!
//! A triangle splits at its edge midpoints into four similar triangles; a quad splits at its
//! edge midpoints and its vertex centroid into four quads. Every child keeps the parent's
//! plane, normal, surface and root patch, so each element is a planar convex polygon
//! counter-clockwise seen from its front, exactly covering its parent. Vertices are shared:
//! the midpoint of an edge is keyed by the edge's two vertex ids, so two neighbours split
//! along a common edge share its midpoint (within a surface and smoothing group, as the input
//! mesh shares corners), and the leaves form a mesh whose only non-conformities are hanging
//! midpoints on the edges of coarser leaves ([`meshing::HangingVertex`]).

use std::collections::HashMap;

use glam::DVec3;
use meshing::{HangingVertex, Mesh, Patch};

/// "No element": a leaf's `first_child`, a root's `parent`.
pub const NONE: u32 = u32::MAX;

/// One node of a patch's quadtree.
#[derive(Clone, Copy, Debug)]
pub struct Element {
    /// Corner vertex ids into [`Elements::vertices`]; the first `corner_count` are used.
    pub corners: [u32; 4],
    /// 3 or 4.
    pub corner_count: u8,
    /// 0 for a root (an input patch), parent's + 1 below.
    pub level: u8,
    /// The input patch this element subdivides: its row in the input mesh and its id in the
    /// input mesh's [`crate::trace::TraceMesh`].
    pub root: u32,
    /// The parent element, [`NONE`] for a root.
    pub parent: u32,
    /// The first of the four children (`first_child..first_child + 4`), [`NONE`] for a leaf.
    pub first_child: u32,
    /// Area, scene units².
    pub area: f64,
    /// Area centroid.
    pub centroid: DVec3,
    /// Unit front normal (the root's).
    pub normal: DVec3,
}

impl Element {
    /// Whether the element has no children.
    pub fn is_leaf(&self) -> bool {
        self.first_child == NONE
    }

    /// The used corner ids.
    pub fn corners(&self) -> &[u32] {
        &self.corners[..self.corner_count as usize]
    }
}

/// Every element of every quadtree, roots first (element `i < roots` is patch `i` of the input
/// mesh); children are appended after their parents, so parents always precede children.
pub struct Elements {
    pub vertices: Vec<DVec3>,
    pub elements: Vec<Element>,
    /// The number of roots (input patches).
    pub roots: usize,
    /// The input mesh's surface ranges over roots.
    surface_roots: Vec<std::ops::Range<u32>>,
    /// Surface of each root.
    root_surface: Vec<meshing::SurfaceId>,
    /// Midpoint vertex of each split edge, keyed by its sorted vertex ids.
    midpoints: HashMap<(u32, u32), u32>,
    imprint: meshing::ImprintSummary,
}

/// The area and area centroid of a planar convex polygon (a fan from its first corner).
fn area_centroid(p: &[DVec3]) -> (f64, DVec3) {
    let (mut area, mut c) = (0.0, DVec3::ZERO);
    for k in 1..p.len() - 1 {
        let a = 0.5 * (p[k] - p[0]).cross(p[k + 1] - p[0]).length();
        area += a;
        c += a * (p[0] + p[k] + p[k + 1]) / 3.0;
    }
    (area, if area > 0.0 { c / area } else { p[0] })
}

impl Elements {
    /// One root per patch of `mesh` (the input mesh after imprinting).
    pub fn new(mesh: &Mesh) -> Elements {
        let elements = mesh
            .patches
            .iter()
            .enumerate()
            .map(|(i, p)| Element {
                corners: p.corners,
                corner_count: p.corner_count,
                level: 0,
                root: i as u32,
                parent: NONE,
                first_child: NONE,
                area: p.area,
                centroid: p.centroid,
                normal: p.normal,
            })
            .collect();
        Elements {
            vertices: mesh.vertices.clone(),
            elements,
            roots: mesh.patches.len(),
            surface_roots: mesh.surface_patches.clone(),
            root_surface: mesh.patches.iter().map(|p| p.surface).collect(),
            midpoints: HashMap::new(),
            imprint: mesh.imprint.clone(),
        }
    }

    /// The number of elements.
    pub fn len(&self) -> usize {
        self.elements.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.elements.is_empty()
    }

    /// The corner positions of element `e`, and how many are used.
    pub fn polygon(&self, e: u32) -> ([DVec3; 4], usize) {
        let el = &self.elements[e as usize];
        let mut p = [DVec3::ZERO; 4];
        for (k, &c) in el.corners().iter().enumerate() {
            p[k] = self.vertices[c as usize];
        }
        (p, el.corner_count as usize)
    }

    /// The midpoint vertex of the edge `(a, b)`, made on first use.
    fn midpoint(&mut self, a: u32, b: u32) -> u32 {
        let key = (a.min(b), a.max(b));
        if let Some(&m) = self.midpoints.get(&key) {
            return m;
        }
        let m = self.vertices.len() as u32;
        self.vertices
            .push(0.5 * (self.vertices[a as usize] + self.vertices[b as usize]));
        self.midpoints.insert(key, m);
        m
    }

    /// Splits leaf `e` into four children and returns the first; an element that already has
    /// children returns them.
    pub fn split(&mut self, e: u32) -> u32 {
        let parent = self.elements[e as usize];
        if !parent.is_leaf() {
            return parent.first_child;
        }
        let c = parent.corners;
        let children: Vec<Vec<u32>> = if parent.corner_count == 3 {
            let (ab, bc, ca) = (
                self.midpoint(c[0], c[1]),
                self.midpoint(c[1], c[2]),
                self.midpoint(c[2], c[0]),
            );
            vec![
                vec![c[0], ab, ca],
                vec![ab, c[1], bc],
                vec![ca, bc, c[2]],
                vec![ab, bc, ca],
            ]
        } else {
            let (ab, bc, cd, da) = (
                self.midpoint(c[0], c[1]),
                self.midpoint(c[1], c[2]),
                self.midpoint(c[2], c[3]),
                self.midpoint(c[3], c[0]),
            );
            // The centre belongs to this quad alone: no key.
            let m = self.vertices.len() as u32;
            let centre = c.iter().map(|&v| self.vertices[v as usize]).sum::<DVec3>() / 4.0;
            self.vertices.push(centre);
            vec![
                vec![c[0], ab, m, da],
                vec![ab, c[1], bc, m],
                vec![m, bc, c[2], cd],
                vec![da, m, cd, c[3]],
            ]
        };
        let first = self.elements.len() as u32;
        for ids in children {
            let pts: Vec<DVec3> = ids.iter().map(|&v| self.vertices[v as usize]).collect();
            let (area, centroid) = area_centroid(&pts);
            let mut corners = [0u32; 4];
            corners[..ids.len()].copy_from_slice(&ids);
            self.elements.push(Element {
                corners,
                corner_count: ids.len() as u8,
                level: parent.level + 1,
                root: parent.root,
                parent: e,
                first_child: NONE,
                area,
                centroid,
                normal: parent.normal,
            });
        }
        self.elements[e as usize].first_child = first;
        first
    }

    /// The children of `e` (empty for a leaf).
    pub fn children(&self, e: u32) -> std::ops::Range<u32> {
        let f = self.elements[e as usize].first_child;
        if f == NONE {
            f..f
        } else {
            f..f + 4
        }
    }

    /// The leaves in mesh order (roots in input order, each quadtree depth first), and each
    /// element's range of leaf positions in that order (its leaves are contiguous).
    pub fn leaves(&self) -> Leaves {
        let mut order = Vec::new();
        let mut range = vec![0u32..0u32; self.elements.len()];
        let mut leaf_of = vec![NONE; self.elements.len()];
        let mut stack: Vec<(u32, bool)> = Vec::new();
        for root in 0..self.roots as u32 {
            stack.push((root, false));
            while let Some((e, done)) = stack.pop() {
                if done {
                    let kids = self.children(e);
                    range[e as usize] =
                        range[kids.start as usize].start..range[kids.end as usize - 1].end;
                    continue;
                }
                if self.elements[e as usize].is_leaf() {
                    let at = order.len() as u32;
                    leaf_of[e as usize] = at;
                    range[e as usize] = at..at + 1;
                    order.push(e);
                } else {
                    stack.push((e, true));
                    for c in self.children(e).rev() {
                        stack.push((c, false));
                    }
                }
            }
        }
        Leaves {
            order,
            range,
            leaf_of,
        }
    }

    /// The leaves as a patch mesh (patch `k` is leaf `leaves.order[k]`), grouped by surface as
    /// the input mesh was, with the hanging midpoints on coarse leaves' edges listed for
    /// interpolation ([`Mesh::vertex_average`]). Vertices no leaf uses (none: every split
    /// vertex is a child's corner) would get the value 0.
    pub fn leaf_mesh(&self, leaves: &Leaves) -> Mesh {
        let patches: Vec<Patch> = leaves
            .order
            .iter()
            .map(|&e| {
                let el = &self.elements[e as usize];
                Patch {
                    corners: el.corners,
                    corner_count: el.corner_count,
                    surface: self.root_surface[el.root as usize],
                    area: el.area,
                    centroid: el.centroid,
                    normal: el.normal,
                }
            })
            .collect();
        let ranges = self
            .surface_roots
            .iter()
            .map(|r| {
                if r.is_empty() {
                    let at = if (r.start as usize) < self.roots {
                        leaves.range[r.start as usize].start
                    } else {
                        leaves.order.len() as u32
                    };
                    at..at
                } else {
                    leaves.range[r.start as usize].start..leaves.range[r.end as usize - 1].end
                }
            })
            .collect();
        let mut mesh = Mesh::new(self.vertices.clone(), patches, ranges);
        mesh.imprint = self.imprint.clone();
        mesh.hanging = self.hanging_vertices(leaves);
        mesh
    }

    /// Midpoints of leaf edges (a neighbour split there, this leaf did not), coarsest first.
    fn hanging_vertices(&self, leaves: &Leaves) -> Vec<HangingVertex> {
        let mut out = Vec::new();
        let mut seen = std::collections::HashSet::new();
        let mut stack = Vec::new();
        for &e in &leaves.order {
            let el = &self.elements[e as usize];
            let c = el.corners();
            for k in 0..c.len() {
                stack.push((c[k], c[(k + 1) % c.len()]));
                while let Some((a, b)) = stack.pop() {
                    if let Some(&m) = self.midpoints.get(&(a.min(b), a.max(b))) {
                        if seen.insert(m) {
                            out.push(HangingVertex { vertex: m, a, b });
                        }
                        stack.push((a, m));
                        stack.push((m, b));
                    }
                }
            }
        }
        out
    }
}

/// The leaves of an [`Elements`] in mesh order.
pub struct Leaves {
    /// Leaf element ids in mesh order.
    pub order: Vec<u32>,
    /// Per element: the positions (in `order`) of its leaves.
    pub range: Vec<std::ops::Range<u32>>,
    /// Per element: its position in `order`, [`NONE`] for interior elements.
    pub leaf_of: Vec<u32>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn square_and_triangle() -> Mesh {
        let v = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(2.0, 0.5, 0.0),
        ];
        let quad = Patch {
            corners: [0, 1, 2, 3],
            corner_count: 4,
            surface: meshing::SurfaceId(0),
            area: 1.0,
            centroid: DVec3::new(0.5, 0.5, 0.0),
            normal: DVec3::Z,
        };
        let tri = Patch {
            corners: [1, 4, 2, 0],
            corner_count: 3,
            surface: meshing::SurfaceId(0),
            area: 0.5,
            centroid: DVec3::new(4.0 / 3.0, 0.5, 0.0),
            normal: DVec3::Z,
        };
        Mesh::new(v, vec![quad, tri], std::iter::once(0..2).collect())
    }

    #[test]
    fn children_tile_their_parent_and_neighbours_share_midpoints() {
        let mut el = Elements::new(&square_and_triangle());
        let q = el.split(0);
        let t = el.split(1);
        for (parent, first) in [(0u32, q), (1, t)] {
            let sum: f64 = (first..first + 4)
                .map(|c| el.elements[c as usize].area)
                .sum();
            assert!((sum - el.elements[parent as usize].area).abs() < 1e-15);
        }
        // The shared edge (1, 2) has one midpoint used by both sides.
        let mid = el.midpoints[&(1, 2)];
        let users = el
            .elements
            .iter()
            .filter(|e| e.is_leaf() && e.corners().contains(&mid))
            .count();
        assert_eq!(
            users, 5,
            "two quad children and three triangle children meet there"
        );
        let leaves = el.leaves();
        let mesh = el.leaf_mesh(&leaves);
        assert_eq!(mesh.patches.len(), 8);
        assert!(mesh.hanging.is_empty());
    }

    #[test]
    fn a_coarse_leaf_beside_a_split_one_interpolates_the_hanging_midpoint() {
        let mut el = Elements::new(&square_and_triangle());
        el.split(0);
        let leaves = el.leaves();
        let mesh = el.leaf_mesh(&leaves);
        let mid = el.midpoints[&(1, 2)];
        assert_eq!(
            mesh.hanging,
            vec![HangingVertex {
                vertex: mid,
                a: 2,
                b: 1
            }]
        );
        // Values 0 on the quad's children, 1 on the triangle: the hanging midpoint gets the
        // mean of its edge's ends, not the quad children's 0.
        let values: Vec<[f64; 1]> = leaves
            .order
            .iter()
            .map(|&e| {
                [if el.elements[e as usize].root == 1 {
                    1.0
                } else {
                    0.0
                }]
            })
            .collect();
        let v = mesh.vertex_average(&values);
        assert!((v[mid as usize][0] - 0.5 * (v[1][0] + v[2][0])).abs() < 1e-15);
        assert!(v[mid as usize][0] > 0.0);
        // Leaf ranges: the root quad holds leaves 0..4, the triangle leaf 4.
        assert_eq!(leaves.range[0], 0..4);
        assert_eq!(leaves.range[1], 4..5);
    }
}
