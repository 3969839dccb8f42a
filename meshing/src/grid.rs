//! Structured grids over convex quads, conforming across shared edges.
//!
//! A quad `P0 P1 P2 P3` becomes `n_u x n_v` cells of the bilinear map
//! `P(u, v) = (1-u)(1-v) P0 + u(1-v) P1 + uv P2 + (1-u)v P3` (affine in each variable, so a
//! planar quad gives planar cells). A `u`-edge of a cell is `du ((1-v)(P1-P0) + v(P2-P3))`, no
//! longer than `du max(|P1-P0|, |P2-P3|)`, so `n_u = ceil(max(|P1-P0|, |P2-P3|) / max_edge)`
//! bounds every cell edge by `max_edge`. Neighbouring quads conform when a shared edge gets the
//! same count on both sides: counts live on "chords" (classes of edges linked by being opposite
//! sides of a quad or by being shared), found by union-find (Tarjan 1975), each taking the
//! largest count among its edges. Shared-edge points are created once per edge, so they are
//! shared by index, not by position.
//!
//! Error: grid points are exact affine combinations of the corners up to a few roundings.
//! Cost: O(cells) after O(quads) union-find.

use glam::DVec3;

use crate::subdivide::FastMap;

fn find(parent: &mut [u32], mut x: u32) -> u32 {
    while parent[x as usize] != x {
        let p = parent[x as usize];
        parent[x as usize] = parent[p as usize];
        x = p;
    }
    x
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra != rb {
        parent[ra.max(rb) as usize] = ra.min(rb);
    }
}

/// Segment count for a length: `ceil(len / max_edge)`, at least 1, saturating.
pub(crate) fn segments(len: f64, max_edge: f64) -> u64 {
    let n = (len / max_edge).ceil();
    if n >= 1.0 {
        if n < 1e18 {
            n as u64
        } else {
            1_000_000_000_000_000_000
        }
    } else {
        1
    }
}

/// The chord layout of a set of quads: per quad `(n_u, n_v)` and its four edge indices.
pub(crate) struct Layout {
    quads: Vec<[u32; 4]>,
    edges: Vec<(u32, u32)>,
    quad_edges: Vec<[u32; 4]>,
    counts: Vec<u64>,
}

impl Layout {
    /// Builds the chords of `quads` (welded corner indices into `verts`) for `max_edge`.
    pub(crate) fn new(verts: &[DVec3], quads: Vec<[u32; 4]>, max_edge: f64) -> Layout {
        let mut index: FastMap<u64, u32> = FastMap::default();
        let mut edges = Vec::new();
        let mut quad_edges = Vec::with_capacity(quads.len());
        for q in &quads {
            let mut qe = [0u32; 4];
            for (s, e) in qe.iter_mut().enumerate() {
                let (a, b) = (q[s], q[(s + 1) % 4]);
                let (lo, hi) = if a < b { (a, b) } else { (b, a) };
                let key = (u64::from(lo) << 32) | u64::from(hi);
                *e = *index.entry(key).or_insert_with(|| {
                    edges.push((lo, hi));
                    edges.len() as u32 - 1
                });
            }
            quad_edges.push(qe);
        }
        let mut parent: Vec<u32> = (0..edges.len() as u32).collect();
        for qe in &quad_edges {
            union(&mut parent, qe[0], qe[2]);
            union(&mut parent, qe[1], qe[3]);
        }
        let mut class_count = vec![1u64; edges.len()];
        for (e, &(a, b)) in edges.iter().enumerate() {
            let n = segments(verts[a as usize].distance(verts[b as usize]), max_edge);
            let r = find(&mut parent, e as u32) as usize;
            class_count[r] = class_count[r].max(n);
        }
        let counts = (0..edges.len() as u32)
            .map(|e| class_count[find(&mut parent, e) as usize])
            .collect();
        Layout {
            quads,
            edges,
            quad_edges,
            counts,
        }
    }

    /// Total cell count (saturating).
    pub(crate) fn cell_count(&self) -> u64 {
        self.quad_edges
            .iter()
            .map(|qe| self.counts[qe[0] as usize].saturating_mul(self.counts[qe[1] as usize]))
            .fold(0u64, u64::saturating_add)
    }

    /// Emits the cells (counter-clockwise like their quads), appending grid points to `verts`.
    /// Call only after checking [`Layout::cell_count`] against the budget.
    pub(crate) fn build(&self, verts: &mut Vec<DVec3>, cells: &mut Vec<[u32; 4]>) {
        // Interior points of every edge, from its lower to its higher vertex index.
        let mut edge_start = Vec::with_capacity(self.edges.len());
        for (e, &(lo, hi)) in self.edges.iter().enumerate() {
            let n = self.counts[e];
            edge_start.push(verts.len() as u32);
            let (a, b) = (verts[lo as usize], verts[hi as usize]);
            for k in 1..n {
                let t = k as f64 / n as f64;
                verts.push(a + (b - a) * t);
            }
        }
        let mut grid: Vec<u32> = Vec::new();
        for (q, qe) in self.quads.iter().zip(&self.quad_edges) {
            let nu = self.counts[qe[0] as usize] as usize;
            let nv = self.counts[qe[1] as usize] as usize;
            let w = nu + 1;
            grid.clear();
            grid.resize(w * (nv + 1), u32::MAX);
            let at = |i: usize, j: usize| j * w + i;
            // Side s runs from corner s to corner s+1 through these grid positions.
            let side = |s: usize, t: usize| match s {
                0 => at(t, 0),
                1 => at(nu, t),
                2 => at(nu - t, nv),
                _ => at(0, nv - t),
            };
            let side_len = [nu, nv, nu, nv];
            for s in 0..4 {
                grid[side(s, 0)] = q[s];
                let e = qe[s] as usize;
                let n = side_len[s];
                let forward = self.edges[e].0 == q[s];
                for t in 1..n {
                    let k = if forward { t } else { n - t };
                    grid[side(s, t)] = edge_start[e] + k as u32 - 1;
                }
            }
            let p = q.map(|c| verts[c as usize]);
            for j in 1..nv {
                let v = j as f64 / nv as f64;
                for i in 1..nu {
                    let u = i as f64 / nu as f64;
                    let x = p[0]
                        + (p[1] - p[0]) * (u * (1.0 - v))
                        + (p[2] - p[0]) * (u * v)
                        + (p[3] - p[0]) * ((1.0 - u) * v);
                    grid[at(i, j)] = verts.len() as u32;
                    verts.push(x);
                }
            }
            for j in 0..nv {
                for i in 0..nu {
                    cells.push([
                        grid[at(i, j)],
                        grid[at(i + 1, j)],
                        grid[at(i + 1, j + 1)],
                        grid[at(i, j + 1)],
                    ]);
                }
            }
        }
    }
}
