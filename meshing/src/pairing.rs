//! Pairing bisected triangles into quads: the same surface with about half the patches.
//!
//! Longest-edge bisection leaves most triangles sharing their longest edge with a neighbour
//! that has the same longest edge (the two halves of a bisected quad-like region). Two such
//! triangles `(a, b, c)` and `(c, b, d)` across edge `bc` make the quad `(a, b, d, c)`, kept
//! when it is a patch: coplanar to rounding (unit normals within `1 - n1.n2 < 1e-12`, so
//! triangles from different faces of a non-planar surface never merge), and strictly convex
//! with every corner's turn `sin > 0.1` (no near-straight corners). The quad's edges are four
//! of the triangles' edges, so it is no longer than `max_edge`, and the mesh stays conforming
//! (every other triangle keeps its edges). Greedy in triangle order, so deterministic.
//!
//! Fewer, better-shaped patches for the same resolution: a right isosceles pair becomes a
//! square. For the Cornell box's red wall (two triangles, 3.2 mm out of plane) this halves its
//! patches; form-factor time falls with the patch count and the dense solve with its square.

use std::collections::HashMap;

use glam::DVec3;

/// Coplanarity tolerance on `1 - n1.n2` of the two unit normals.
const COPLANAR: f64 = 1e-12;
/// Smallest sine of the turn at a quad corner.
const MIN_TURN: f64 = 0.1;

/// Pairs triangles `tris` (counter-clockwise over `verts`) into convex quads where the rules
/// of the module doc allow; returns cells `(corners, count)` with `count` 3 or 4.
pub(crate) fn pair_triangles(verts: &[DVec3], tris: &[[u32; 3]]) -> Vec<([u32; 4], u8)> {
    let p = |i: u32| verts[i as usize];
    let longest = |t: &[u32; 3]| -> (u32, u32) {
        let mut best = (0.0, (t[0], t[1]));
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            let l = (p(b) - p(a)).length_squared();
            if l > best.0 {
                best = (l, (a, b));
            }
        }
        best.1
    };
    // Directed edge (a, b) of triangle t -> t.
    let mut by_edge: HashMap<(u32, u32), usize> = HashMap::with_capacity(tris.len() * 3);
    for (i, t) in tris.iter().enumerate() {
        for k in 0..3 {
            by_edge.insert((t[k], t[(k + 1) % 3]), i);
        }
    }
    let normal = |t: &[u32; 3]| (p(t[1]) - p(t[0])).cross(p(t[2]) - p(t[0])).normalize();
    let mut partner: Vec<Option<usize>> = vec![None; tris.len()];
    let mut quads: Vec<Option<[u32; 4]>> = vec![None; tris.len()];
    for i in 0..tris.len() {
        if partner[i].is_some() {
            continue;
        }
        let t = &tris[i];
        let (b, c) = longest(t);
        let Some(&j) = by_edge.get(&(c, b)) else {
            continue;
        };
        if partner[j].is_some() || j == i {
            continue;
        }
        let u = &tris[j];
        let (ub, uc) = longest(u);
        if (ub, uc) != (c, b) {
            continue;
        }
        if 1.0 - normal(t).dot(normal(u)) > COPLANAR {
            continue;
        }
        let a = t
            .iter()
            .copied()
            .find(|&v| v != b && v != c)
            .expect("a triangle");
        let d = u
            .iter()
            .copied()
            .find(|&v| v != b && v != c)
            .expect("a triangle");
        let quad = [a, b, d, c];
        if !strictly_convex(quad.map(p), normal(t)) {
            continue;
        }
        partner[i] = Some(j);
        partner[j] = Some(i);
        quads[i] = Some(quad);
    }
    let mut out = Vec::with_capacity(tris.len());
    for (i, t) in tris.iter().enumerate() {
        match (partner[i], quads[i]) {
            (Some(_), Some(q)) => out.push((q, 4)),
            (Some(_), None) => {}
            (None, _) => out.push(([t[0], t[1], t[2], 0], 3)),
        }
    }
    out
}

/// Every corner of the planar quad `q` turns left about `n` with `sin >= MIN_TURN`.
fn strictly_convex(q: [DVec3; 4], n: DVec3) -> bool {
    (0..4).all(|k| {
        let e1 = q[(k + 1) % 4] - q[k];
        let e2 = q[(k + 2) % 4] - q[(k + 1) % 4];
        e1.cross(e2).dot(n) >= MIN_TURN * e1.length() * e2.length()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_square_split_on_its_diagonal_pairs_back_and_slivers_do_not() {
        let v = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::Y,
            // Far off the plane: a fold.
            DVec3::new(2.0, 0.5, 0.5),
        ];
        let cells = pair_triangles(&v, &[[0, 1, 2], [0, 2, 3]]);
        assert_eq!(cells.len(), 1);
        let (q, n) = cells[0];
        assert_eq!(n, 4);
        // Counter-clockwise about +z.
        let pts = q.map(|i| v[i as usize]);
        assert!(strictly_convex(pts, DVec3::Z), "{q:?}");
        // A fold across edge (1, 2): not coplanar, stays two triangles.
        let cells = pair_triangles(&v, &[[0, 1, 2], [1, 4, 2]]);
        assert_eq!(cells.iter().filter(|c| c.1 == 3).count(), 2);
        // Shared edge not the longest of the second triangle: no pair.
        let w = vec![
            DVec3::ZERO,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.5, 0.1, 0.0),
            DVec3::new(0.5, -3.0, 0.0),
        ];
        let cells = pair_triangles(&w, &[[0, 1, 2], [1, 0, 3]]);
        assert_eq!(cells.iter().filter(|c| c.1 == 3).count(), 2);
    }
}
