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

const NONE: u32 = u32::MAX;

/// The triangles around each edge: two inline, more for non-manifold edges.
#[derive(Default)]
struct EdgeMap {
    two: FastMap<u64, [u32; 2]>,
    extra: FastMap<u64, Vec<u32>>,
}

fn edge_key(a: u32, b: u32) -> u64 {
    let (lo, hi) = if a < b { (a, b) } else { (b, a) };
    (u64::from(lo) << 32) | u64::from(hi)
}

impl EdgeMap {
    fn add(&mut self, e: u64, t: u32) {
        let slot = self.two.entry(e).or_insert([NONE, NONE]);
        if slot[0] == NONE {
            slot[0] = t;
        } else if slot[1] == NONE {
            slot[1] = t;
        } else {
            self.extra.entry(e).or_default().push(t);
        }
    }

    fn remove(&mut self, e: u64, t: u32) {
        let Some(slot) = self.two.get_mut(&e) else {
            return;
        };
        let freed = if slot[0] == t {
            slot[0] = NONE;
            Some(0)
        } else if slot[1] == t {
            slot[1] = NONE;
            Some(1)
        } else {
            None
        };
        match freed {
            Some(k) => {
                if let Some(more) = self.extra.get_mut(&e) {
                    slot[k] = more.pop().unwrap_or(NONE);
                    if more.is_empty() {
                        self.extra.remove(&e);
                    }
                }
                if slot[0] == NONE && slot[1] == NONE {
                    self.two.remove(&e);
                }
            }
            None => {
                if let Some(more) = self.extra.get_mut(&e) {
                    more.retain(|&x| x != t);
                    if more.is_empty() {
                        self.extra.remove(&e);
                    }
                }
            }
        }
    }

    /// The triangles on edge `e`, into `out` (cleared first).
    fn around(&self, e: u64, out: &mut Vec<u32>) {
        out.clear();
        if let Some(slot) = self.two.get(&e) {
            out.extend(slot.iter().copied().filter(|&t| t != NONE));
            if let Some(more) = self.extra.get(&e) {
                out.extend_from_slice(more);
            }
        }
    }
}

struct Bisector<'a> {
    verts: &'a mut Vec<DVec3>,
    tris: Vec<[u32; 3]>,
    alive: Vec<bool>,
    edges: EdgeMap,
    stack: Vec<u32>,
    scratch: Vec<u32>,
}

impl Bisector<'_> {
    /// The longest edge of triangle `t` as (local index k of edge `(t[k], t[k+1])`, key,
    /// squared length), ties broken by the larger key.
    fn longest(&self, t: u32) -> (usize, u64, f64) {
        let tri = self.tris[t as usize];
        let mut best = (0, 0, f64::NEG_INFINITY);
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            let l2 = self.verts[lo as usize].distance_squared(self.verts[hi as usize]);
            let key = edge_key(a, b);
            if l2 > best.2 || (l2 == best.2 && key > best.1) {
                best = (k, key, l2);
            }
        }
        best
    }

    fn push_triangle(&mut self, tri: [u32; 3]) {
        let t = self.tris.len() as u32;
        self.tris.push(tri);
        self.alive.push(true);
        for k in 0..3 {
            self.edges.add(edge_key(tri[k], tri[(k + 1) % 3]), t);
        }
        self.stack.push(t);
    }

    /// One LEPP step from `t`: bisects the terminal edge of its longest-edge path.
    fn refine(&mut self, mut t: u32) {
        let mut around = std::mem::take(&mut self.scratch);
        loop {
            let (_, e, _) = self.longest(t);
            self.edges.around(e, &mut around);
            let next = around
                .iter()
                .copied()
                .find(|&s| s != t && self.longest(s).1 != e);
            match next {
                Some(s) => t = s,
                None => {
                    self.bisect_edge(e, &around);
                    break;
                }
            }
        }
        self.scratch = around;
    }

    /// Bisects every triangle in `on_edge` (all of which have `e` as longest edge) at the
    /// midpoint of `e`.
    fn bisect_edge(&mut self, e: u64, on_edge: &[u32]) {
        let (a, b) = ((e >> 32) as usize, (e & 0xffff_ffff) as usize);
        let m = self.verts.len() as u32;
        self.verts.push((self.verts[a] + self.verts[b]) * 0.5);
        for &s in on_edge {
            let tri = self.tris[s as usize];
            self.alive[s as usize] = false;
            for k in 0..3 {
                self.edges.remove(edge_key(tri[k], tri[(k + 1) % 3]), s);
            }
            let k = (0..3)
                .find(|&k| edge_key(tri[k], tri[(k + 1) % 3]) == e)
                .unwrap_or(0);
            let (p, q, r) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
            self.push_triangle([p, m, r]);
            self.push_triangle([m, q, r]);
        }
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
    let n = tris.len();
    let mut b = Bisector {
        verts,
        tris: Vec::with_capacity(2 * n),
        alive: Vec::with_capacity(2 * n),
        edges: EdgeMap::default(),
        stack: Vec::new(),
        scratch: Vec::new(),
    };
    for tri in tris {
        b.push_triangle(tri);
    }
    while let Some(t) = b.stack.pop() {
        while b.alive[t as usize] && b.longest(t).2 > h2 {
            b.refine(t);
            // Each bisection kills k triangles and adds 2k, so (created - n) / 2 have died.
            let count = ((b.tris.len() + n) / 2) as u64;
            if count > limit {
                return Err(count);
            }
        }
    }
    Ok(b.tris
        .iter()
        .zip(&b.alive)
        .filter(|(_, &alive)| alive)
        .map(|(t, _)| *t)
        .collect())
}
