//! Irradiance at points through the links: `H(x) = sum B_S V(x, S) k(x, S)` over the links of
//! the leaf holding `x` and its ancestors, with the exact point kernel `k` at `x`; `V(x, S)` is
//! the link's visibility fraction when it saw S whole or not at all, and otherwise the
//! fraction of `k x k` stratified shadow rays from `x` itself to S that arrive (a point in a
//! penumbra sees the part of the source that it sees, not the elements' average). Every leaf's chain of links covers every source once, so this is the
//! hierarchy's value at a point (first shot not included), used for the exported per-vertex
//! values and for the check of the output mesh ([`Gather::mesh_splits`]).

use rayon::prelude::*;
use solvers::Rgb;

use super::element::{Elements, Leaves, NONE};
use super::link::{ByReceiver, Link};
use crate::form_factor::analytic::point_to_polygon;
use crate::sampling::{PatchSampler, Pcg32};
use crate::trace::TraceMesh;

/// Links indexed by receiver, for gathers at points.
pub struct Gather<'a> {
    elements: &'a Elements,
    links: &'a [Link],
    trace: &'a TraceMesh,
    /// Shadow rays from a point to a partly visible source: `k x k`, seeded by `seed`.
    k: usize,
    seed: u64,
    grouped: ByReceiver,
}

impl<'a> Gather<'a> {
    pub fn new(
        elements: &'a Elements,
        links: &'a [Link],
        trace: &'a TraceMesh,
        (k, seed): (usize, u64),
    ) -> Gather<'a> {
        let grouped = ByReceiver::new(elements.len(), links);
        Gather {
            elements,
            links,
            trace,
            k: k.max(1),
            seed,
            grouped,
        }
    }

    /// The irradiance at `x` on leaf `leaf` with element radiosity `b`, as the limit from
    /// inside the leaf (`x` moved 1e-7 of the way to its centroid: a point on an edge shared
    /// with another surface sees it edge-on, where the kernel jumps).
    pub fn at(&self, x: glam::DVec3, leaf: u32, b: &[Rgb]) -> Rgb {
        let el = &self.elements.elements[leaf as usize];
        let (n, x) = (el.normal, x + (el.centroid - x) * 1e-7);
        let mut acc = Rgb::ZERO;
        let mut e = leaf;
        while e != NONE {
            for &k in self.grouped.of(e) {
                let l = &self.links[k as usize];
                let (poly, count) = self.elements.polygon(l.source);
                let f = point_to_polygon(x, n, &poly[..count]);
                if f == 0.0 {
                    continue;
                }
                let v = if l.visibility > 0.0 && l.visibility < 1.0 {
                    self.visibility(x, el.root, l.source, &poly[..count])
                } else {
                    l.visibility
                };
                acc += b[l.source as usize] * (f * v);
            }
            e = self.elements.elements[e as usize].parent;
        }
        acc
    }

    /// The fraction of `k x k` shadow rays from `x` (on input patch `root`) to stratified
    /// points of element `source` that arrive; seeded by the point and the source.
    fn visibility(&self, x: glam::DVec3, root: u32, source: u32, polygon: &[glam::DVec3]) -> f64 {
        let to_root = self.elements.elements[source as usize].root;
        let key = x.x.to_bits() ^ x.y.to_bits().rotate_left(21) ^ x.z.to_bits().rotate_left(42);
        let mut rng = Pcg32::new(self.seed ^ key, source as u64);
        let sampler = PatchSampler::new(polygon);
        let k = self.k;
        let mut clear = 0usize;
        for s in 0..k * k {
            let u = glam::DVec2::new(
                ((s % k) as f64 + rng.next_f64()) / k as f64,
                ((s / k) as f64 + rng.next_f64()) / k as f64,
            );
            if self.trace.visible(x, root, sampler.point(u), to_root) {
                clear += 1;
            }
        }
        clear as f64 / (k * k) as f64
    }

    /// Per vertex of the leaf mesh `mesh`: the mean of [`Gather::at`] over the leaves around
    /// it, then hanging midpoints interpolated along their coarse edges.
    pub fn vertices(&self, leaves: &Leaves, mesh: &meshing::Mesh, b: &[Rgb]) -> Vec<Rgb> {
        let mut values: Vec<Rgb> = (0..mesh.vertices.len() as u32)
            .into_par_iter()
            .map(|v| {
                let around = mesh.patches_around(v);
                let x = mesh.vertices[v as usize];
                let sum: Rgb = around
                    .iter()
                    .map(|&p| self.at(x, leaves.order[p as usize], b))
                    .sum();
                sum * (1.0 / around.len().max(1) as f64)
            })
            .collect();
        for h in &mesh.hanging {
            values[h.vertex as usize] = (values[h.a as usize] + values[h.b as usize]) * 0.5;
        }
        values
    }

    /// The leaves whose exported values interpolate badly: the mean of the leaf's corner values
    /// `vertex` (its Gouraud value at the centroid) differs from the gather at its centroid by
    /// more than `tolerance` of it in some channel. Splitting them refines the output mesh
    /// only (the children gather over the same links).
    pub fn mesh_splits(
        &self,
        leaves: &Leaves,
        mesh: &meshing::Mesh,
        vertex: &[Rgb],
        b: &[Rgb],
        tolerance: f64,
    ) -> Vec<u32> {
        (0..leaves.order.len())
            .into_par_iter()
            .filter_map(|i| {
                let leaf = leaves.order[i];
                let el = &self.elements.elements[leaf as usize];
                let corners = mesh.patches[i].corners();
                let interpolated: Rgb = corners.iter().map(|&c| vertex[c as usize]).sum::<Rgb>()
                    * (1.0 / corners.len() as f64);
                let point = self.at(el.centroid, leaf, b);
                (0..3)
                    .any(|c| (interpolated[c] - point[c]).abs() > tolerance * point[c])
                    .then_some(leaf)
            })
            .collect()
    }
}
