//! Conforming longest-edge bisection of a triangulation.
//!
//! Every triangle whose longest edge exceeds `max_edge` is refined by Rivara's longest-edge
//! propagation path (Rivara 1984; LEPP form, Rivara 1997): from the triangle, step to the
//! neighbour across the longest edge while that neighbour's own longest edge is longer; the last
//! edge reached is the longest edge of every triangle sharing it, and all of them are bisected
//! there at once. The mesh is therefore conforming after every step, and every split is a
//! longest-edge bisection, so no angle falls below half the smallest initial angle
//! (Rosenberg & Stenger 1975). Ties between equal lengths are broken by the vertex indices,
//! which makes the path strictly increasing and the result deterministic.
//!
//! | parameter | meaning | effect |
//! |---|---|---|
//! | `max_edge` | longest allowed edge | patch count grows as area / max_edge^2 |
//!
//! Cost: O(final triangle count) hash-map operations (LEPP paths are short on average).
//! Midpoints are `(a + b) / 2`, exact up to one rounding per coordinate.

use glam::DVec3;

use crate::subdivide::FastMap;

/// No neighbour: a boundary edge.
const NONE: u32 = u32::MAX;

/// A half-edge: edge `k` (from corner `k` to corner `k + 1`) of triangle `t`, as `t << 2 | k`.
fn half(t: u32, k: usize) -> u32 {
    (t << 2) | k as u32
}

fn tri_of(h: u32) -> u32 {
    h >> 2
}

fn side_of(h: u32) -> usize {
    (h & 3) as usize
}

struct Bisector<'a> {
    verts: &'a mut Vec<DVec3>,
    tris: Vec<[u32; 3]>,
    /// Per triangle side, the next half-edge around the same edge: the twin for an interior
    /// edge, a cycle through all of them for an edge of three or more triangles, [`NONE`] on
    /// the boundary.
    next: Vec<[u32; 3]>,
    stack: Vec<u32>,
    ring: Vec<u32>,
}

impl Bisector<'_> {
    fn next_of(&self, h: u32) -> u32 {
        self.next[tri_of(h) as usize][side_of(h)]
    }

    fn set_next(&mut self, h: u32, to: u32) {
        self.next[tri_of(h) as usize][side_of(h)] = to;
    }

    /// The side of triangle `t` with the longest edge; ties broken by the larger vertex pair,
    /// so all triangles on an edge rank it the same.
    fn longest(&self, t: u32) -> (usize, f64) {
        let tri = self.tris[t as usize];
        let mut best = (0, f64::NEG_INFINITY, 0u64);
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            let l2 = self.verts[lo as usize].distance_squared(self.verts[hi as usize]);
            let key = (u64::from(lo) << 32) | u64::from(hi);
            if l2 > best.1 || (l2 == best.1 && key > best.2) {
                best = (k, l2, key);
            }
        }
        (best.0, best.1)
    }

    /// The half-edges around the edge of `h`, starting with `h`, into `self.ring`.
    fn collect_ring(&mut self, h: u32) {
        self.ring.clear();
        self.ring.push(h);
        let mut g = self.next_of(h);
        while g != NONE && g != h {
            self.ring.push(g);
            g = self.next_of(g);
        }
    }

    /// One LEPP step from `t`: bisects the terminal edge of its longest-edge path.
    fn refine(&mut self, mut t: u32) {
        loop {
            let (k, _) = self.longest(t);
            self.collect_ring(half(t, k));
            let step = self.ring[1..]
                .iter()
                .copied()
                .find(|&g| self.longest(tri_of(g)).0 != side_of(g));
            match step {
                Some(g) => t = tri_of(g),
                None => {
                    self.bisect_ring();
                    return;
                }
            }
        }
    }

    /// In the ring of half-edge `old` (whose successor was `after`), makes `new` take its
    /// place; returns the successor `new` must get.
    fn replace_in_ring(&mut self, old: u32, after: u32, new: u32) -> u32 {
        if after == NONE {
            return NONE;
        }
        let mut g = after;
        while self.next_of(g) != old {
            g = self.next_of(g);
        }
        self.set_next(g, new);
        after
    }

    /// Bisects every triangle around the edge in `self.ring` (the longest edge of each) at its
    /// midpoint: triangle `[p, q, r]` split on `pq` becomes `[p, m, r]` (in its slot) and
    /// `[m, q, r]` (appended).
    fn bisect_ring(&mut self) {
        let ring = std::mem::take(&mut self.ring);
        let h0 = ring[0];
        let t0 = self.tris[tri_of(h0) as usize];
        let a = t0[side_of(h0)];
        let b = t0[(side_of(h0) + 1) % 3];
        let m = self.verts.len() as u32;
        self.verts
            .push((self.verts[a as usize] + self.verts[b as usize]) * 0.5);
        // The children's halves of the split edge, grouped by the endpoint they touch.
        let mut at_a = Vec::with_capacity(ring.len());
        let mut at_b = Vec::with_capacity(ring.len());
        for &h in &ring {
            let t = tri_of(h);
            let k = side_of(h);
            let [p, q, r] = [0, 1, 2].map(|i| self.tris[t as usize][(k + i) % 3]);
            let saved = self.next[t as usize];
            let u = self.tris.len() as u32;
            // [m, q, r]: side 1 (q -> r) takes over the old side k + 1.
            self.tris.push([m, q, r]);
            self.next.push([NONE; 3]);
            let qr = self.replace_in_ring(half(t, (k + 1) % 3), saved[(k + 1) % 3], half(u, 1));
            // [p, m, r]: side 2 (r -> p) takes over the old side k + 2.
            let rp = self.replace_in_ring(half(t, (k + 2) % 3), saved[(k + 2) % 3], half(t, 2));
            self.tris[t as usize] = [p, m, r];
            // Sides 1 of [p, m, r] and 2 of [m, q, r] are the shared median m - r.
            self.next[t as usize] = [NONE, half(u, 2), rp];
            self.next[u as usize] = [NONE, qr, half(t, 1)];
            if p == a {
                at_a.push(half(t, 0));
                at_b.push(half(u, 0));
            } else {
                at_b.push(half(t, 0));
                at_a.push(half(u, 0));
            }
            self.stack.push(u);
        }
        for group in [at_a, at_b] {
            if group.len() > 1 {
                for i in 0..group.len() {
                    self.set_next(group[i], group[(i + 1) % group.len()]);
                }
            }
        }
        self.ring = ring;
    }
}

/// Refines `tris` (counter-clockwise triangles over `verts`) until no edge is longer than
/// `max_edge`, appending the new midpoint vertices to `verts`. Triangles that share an edge
/// (by vertex index) stay conforming. Orientation is preserved.
///
/// # Errors
/// The triangle count reached, as soon as it exceeds `limit` (memory stays O(limit)).
pub(crate) fn bisect(
    verts: &mut Vec<DVec3>,
    tris: Vec<[u32; 3]>,
    max_edge: f64,
    limit: u64,
) -> Result<Vec<[u32; 3]>, u64> {
    let h2 = max_edge * max_edge;
    bisect_where(verts, tris, limit, &|p: &[DVec3; 3]| {
        (0..3).any(|k| p[k].distance_squared(p[(k + 1) % 3]) > h2)
    })
}

/// Refines `tris` as [`bisect`] does, for as long as `needs_split` holds for a triangle's
/// corners (a size field: it must become false once edges are short enough, or refinement
/// runs to `limit`).
///
/// # Errors
/// The triangle count reached, as soon as it exceeds `limit`.
pub(crate) fn bisect_where(
    verts: &mut Vec<DVec3>,
    tris: Vec<[u32; 3]>,
    limit: u64,
    needs_split: &dyn Fn(&[DVec3; 3]) -> bool,
) -> Result<Vec<[u32; 3]>, u64> {
    bisect_where_ids(verts, tris, limit, &|_, p| needs_split(p))
}

/// [`bisect_where`] with the triangle's vertex ids passed to the test as well.
///
/// # Errors
/// The triangle count reached, as soon as it exceeds `limit`.
pub(crate) fn bisect_where_ids(
    verts: &mut Vec<DVec3>,
    tris: Vec<[u32; 3]>,
    limit: u64,
    needs_split: &dyn Fn(&[u32; 3], &[DVec3; 3]) -> bool,
) -> Result<Vec<[u32; 3]>, u64> {
    let n = tris.len();
    // Rings of the initial edges, from a map over undirected edges.
    let mut next = vec![[NONE; 3]; n];
    let mut first: FastMap<u64, (u32, u32)> = FastMap::default();
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let key = (u64::from(a.min(b)) << 32) | u64::from(a.max(b));
            let h = half(t as u32, k);
            match first.get_mut(&key) {
                None => {
                    first.insert(key, (h, h));
                }
                Some((head, last)) => {
                    // Append h to the ring head -> ... -> last -> head.
                    next[tri_of(*last) as usize][side_of(*last)] = h;
                    next[t][k] = *head;
                    *last = h;
                }
            }
        }
    }
    let mut b = Bisector {
        verts,
        tris,
        next,
        stack: (0..n as u32).collect(),
        ring: Vec::new(),
    };
    while let Some(t) = b.stack.pop() {
        while {
            let tri = b.tris[t as usize];
            needs_split(&tri, &tri.map(|v| b.verts[v as usize]))
        } {
            b.refine(t);
            if b.tris.len() as u64 > limit {
                return Err(b.tris.len() as u64);
            }
        }
    }
    Ok(b.tris)
}
