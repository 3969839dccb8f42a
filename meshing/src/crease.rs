//! Crease splitting: a vertex is shared only by patches whose normals agree.
//!
//! Around each vertex the incident patches are clustered greedily in patch order: a patch joins
//! the first cluster whose first patch's normal is within the crease angle `theta` of its own
//! (`n_a . n_b >= cos theta`), else it starts a new cluster. The first cluster keeps the vertex;
//! every other cluster gets a copy at the same position. Smoothing groups as in Gouraud (1971).
//!
//! | parameter | meaning | default | effect |
//! |---|---|---|---|
//! | `crease_angle_deg` | largest normal angle averaged across at a vertex | 30 | smaller splits more vertices |
//!
//! Cost: O(sum over vertices of incident patches x clusters), linear for meshes of bounded valence.

use glam::DVec3;

/// Splits vertices of `cells` (each `(corners, corner_count)`, indices into `verts`) whose
/// incident cell normals differ by more than the angle with cosine `cos_crease`, appending the
/// copies to `verts` and rewriting the corners.
pub(crate) fn split_creases(
    verts: &mut Vec<DVec3>,
    cells: &mut [([u32; 4], u8)],
    normals: &[DVec3],
    cos_crease: f64,
) {
    let nv = verts.len();
    let mut offsets = vec![0u32; nv + 1];
    for (c, n) in cells.iter() {
        for &v in &c[..*n as usize] {
            offsets[v as usize + 1] += 1;
        }
    }
    for i in 0..nv {
        offsets[i + 1] += offsets[i];
    }
    let mut fill = offsets.clone();
    // (cell, corner slot) pairs around each vertex.
    let mut around = vec![(0u32, 0u8); offsets[nv] as usize];
    for (ci, (c, n)) in cells.iter().enumerate() {
        for (slot, &v) in c[..*n as usize].iter().enumerate() {
            around[fill[v as usize] as usize] = (ci as u32, slot as u8);
            fill[v as usize] += 1;
        }
    }
    let mut seeds: Vec<(DVec3, u32)> = Vec::new();
    for v in 0..nv {
        let incident = &around[offsets[v] as usize..offsets[v + 1] as usize];
        let Some(&(first, _)) = incident.first() else {
            continue;
        };
        let n0 = normals[first as usize];
        if incident
            .iter()
            .all(|&(c, _)| normals[c as usize].dot(n0) >= cos_crease)
        {
            continue;
        }
        seeds.clear();
        seeds.push((n0, v as u32));
        for &(c, slot) in &incident[1..] {
            let n = normals[c as usize];
            let target = match seeds.iter().find(|(s, _)| s.dot(n) >= cos_crease) {
                Some(&(_, id)) => id,
                None => {
                    let id = verts.len() as u32;
                    verts.push(verts[v]);
                    seeds.push((n, id));
                    id
                }
            };
            cells[c as usize].0[slot as usize] = target;
        }
    }
}
