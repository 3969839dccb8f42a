//! Links between elements and the oracle that prices them.
//!
//! A link `R <- S` says that receiver element R gathers `F_RS B_S` from source element S
//! (`F_RS`: the fraction of the power leaving R diffusely that reaches S; by reciprocity the
//! irradiance S gives R per unit radiosity). Its coefficient is the exact point-to-polygon
//! kernel ([`point_to_polygon`], Lambert/Baum et al. 1989) averaged over four quadrature points
//! of the smaller of the two toward the whole of the larger (through reciprocity when S is
//! the smaller), so the link and its reverse are reciprocal to rounding, times a visibility
//! fraction from `k x k` stratified shadow rays between the two (Wallace, Elmquist & Haines
//! 1989). Close pairs (gap below the larger radius, where the
//! kernel's log singularity at shared edges defeats point sampling) take the exact
//! polygon-to-polygon kernel instead ([`polygon_to_polygon`]).
//!
//! The oracle's error of a link is the variation of the transfer over the two elements that
//! one coefficient hides: `V max(spread_R, spread_S) + F_unoccluded min(V, 1 - V)`, where
//! `spread_R` is the range of the point kernel toward S over R's quadrature points, centroid
//! and corners, `spread_S` that of R's kernel seen from S's (scaled to F_RS), and the
//! visibility term the part of a
//! partly blocked transfer that a single fraction misplaces. It is the error of the
//! irradiance at a point of R, per unit source radiosity, not only of R's average.

use glam::DVec3;

use super::element::Elements;
use crate::form_factor::analytic::{point_to_polygon, polygon_to_polygon};
use crate::sampling::{paired_strata, PatchSampler, Pcg32};
use crate::trace::TraceMesh;

/// Links grouped by receiver element: `links[order[k]]` for `k` in
/// `offsets[e]..offsets[e + 1]` are the links element `e` gathers over, in their order in
/// `links`.
pub struct ByReceiver {
    pub offsets: Vec<u32>,
    pub order: Vec<u32>,
}

impl ByReceiver {
    /// Groups `links` over `elements` receivers (a counting sort).
    pub fn new(elements: usize, links: &[Link]) -> ByReceiver {
        let mut offsets = vec![0u32; elements + 1];
        for l in links {
            offsets[l.receiver as usize + 1] += 1;
        }
        for e in 0..elements {
            offsets[e + 1] += offsets[e];
        }
        let mut fill = offsets.clone();
        let mut order = vec![0u32; links.len()];
        for (k, l) in links.iter().enumerate() {
            order[fill[l.receiver as usize] as usize] = k as u32;
            fill[l.receiver as usize] += 1;
        }
        ByReceiver { offsets, order }
    }

    /// The indices (into the grouped links) of the links element `e` gathers over.
    pub fn of(&self, e: u32) -> &[u32] {
        &self.order[self.offsets[e as usize] as usize..self.offsets[e as usize + 1] as usize]
    }
}

/// Which element of a link the oracle would split to lower its error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Receiver,
    Source,
}

/// One link `receiver <- source`.
#[derive(Clone, Copy, Debug)]
pub struct Link {
    pub receiver: u32,
    pub source: u32,
    /// `F_RS`, visibility included.
    pub f: f64,
    /// `F_RS` without occlusion.
    pub unoccluded: f64,
    /// The visible fraction of the shadow rays.
    pub visibility: f64,
    /// The oracle's error of `F_RS` at a point of R (see the module docs).
    pub error: f64,
    /// The side whose split lowers the error most.
    pub split: Side,
}

/// The four quadrature points of an element and their weights (area fractions): the area
/// centroids of the four children a split would make.
fn quadrature(p: &[DVec3]) -> [(DVec3, f64); 4] {
    if p.len() == 3 {
        let (ab, bc, ca) = (
            0.5 * (p[0] + p[1]),
            0.5 * (p[1] + p[2]),
            0.5 * (p[2] + p[0]),
        );
        [
            ((p[0] + ab + ca) / 3.0, 0.25),
            ((ab + p[1] + bc) / 3.0, 0.25),
            ((ca + bc + p[2]) / 3.0, 0.25),
            ((ab + bc + ca) / 3.0, 0.25),
        ]
    } else {
        let (ab, bc, cd, da) = (
            0.5 * (p[0] + p[1]),
            0.5 * (p[1] + p[2]),
            0.5 * (p[2] + p[3]),
            0.5 * (p[3] + p[0]),
        );
        let m = 0.25 * (p[0] + p[1] + p[2] + p[3]);
        let quads = [
            [p[0], ab, m, da],
            [ab, p[1], bc, m],
            [m, bc, p[2], cd],
            [da, m, cd, p[3]],
        ];
        let mut out = [(DVec3::ZERO, 0.0); 4];
        let mut total = 0.0;
        for (k, q) in quads.iter().enumerate() {
            let (mut a, mut c) = (0.0, DVec3::ZERO);
            for t in 1..3 {
                let at = 0.5 * (q[t] - q[0]).cross(q[t + 1] - q[0]).length();
                a += at;
                c += at * (q[0] + q[t] + q[t + 1]) / 3.0;
            }
            out[k] = (if a > 0.0 { c / a } else { m }, a);
            total += a;
        }
        for o in &mut out {
            o.1 /= total;
        }
        out
    }
}

/// The mean of the point kernel over the quadrature points of `from` (normal `n`) toward
/// the polygon `to`, and its range over those points, `from`'s centroid and its corners (where
/// the transfer a single coefficient spreads evenly differs most: four symmetric quadrature
/// points alone see no variation across a face opposite a parallel one).
fn kernel_stats(from: &[DVec3], n: DVec3, to: &[DVec3]) -> (f64, f64) {
    let (mut mean, mut lo, mut hi) = (0.0, f64::INFINITY, 0.0f64);
    let mut centroid = DVec3::ZERO;
    for (x, w) in quadrature(from) {
        let k = point_to_polygon(x, n, to);
        mean += w * k;
        centroid += w * x;
        lo = lo.min(k);
        hi = hi.max(k);
    }
    for &x in from.iter().chain(std::iter::once(&centroid)) {
        let k = point_to_polygon(x, n, to);
        lo = lo.min(k);
        hi = hi.max(k);
    }
    (mean, hi - lo)
}

/// Whether every corner of `q` is on or behind the plane of `p` (centroid `c`, normal `n`).
fn behind(q: &[DVec3], c: DVec3, n: DVec3, scale: f64) -> bool {
    q.iter().all(|&v| n.dot(v - c) <= 1e-12 * scale)
}

/// Gap between bounding spheres (about vertex centroids) over the larger radius.
fn separation(a: &[DVec3], b: &[DVec3]) -> f64 {
    let sphere = |p: &[DVec3]| {
        let c = p.iter().copied().sum::<DVec3>() / p.len() as f64;
        let r = p.iter().map(|v| (*v - c).length()).fold(0.0, f64::max);
        (c, r)
    };
    let (ca, ra) = sphere(a);
    let (cb, rb) = sphere(b);
    ((ca - cb).length() - ra - rb) / ra.max(rb)
}

/// What the oracle needs besides the two elements.
pub struct Oracle<'a> {
    pub elements: &'a Elements,
    /// The input mesh's BVH (element roots are its patch ids).
    pub trace: &'a TraceMesh,
    /// Shadow rays per link side: `k x k`.
    pub k: usize,
    pub seed: u64,
}

impl Oracle<'_> {
    /// The link `r <- s`, or None when the two exchange nothing (same input patch, behind
    /// each other, or a zero kernel).
    pub fn link(&self, r: u32, s: u32) -> Option<Link> {
        let el = self.elements;
        let (er, es) = (&el.elements[r as usize], &el.elements[s as usize]);
        if er.root == es.root {
            return None;
        }
        let (pr, nr) = el.polygon(r);
        let (ps, ns) = el.polygon(s);
        let (pr, ps) = (&pr[..nr], &ps[..ns]);
        let scale = (er.area + es.area).sqrt();
        if behind(ps, er.centroid, er.normal, scale) || behind(pr, es.centroid, es.normal, scale) {
            return None;
        }
        let (f_r, spread_r) = kernel_stats(pr, er.normal, ps);
        let (f_s, spread_s) = kernel_stats(ps, es.normal, pr);
        let ratio = es.area / er.area;
        let (f_s, spread_s) = (f_s * ratio, spread_s * ratio);
        // The estimate that samples the smaller element and integrates exactly over the larger.
        let sampled = if er.area <= es.area { f_r } else { f_s };
        let close = separation(pr, ps) < 1.0;
        let unoccluded = if close {
            polygon_to_polygon(pr, ps, 1e-7).0
        } else {
            sampled
        };
        if unoccluded <= 0.0 {
            return None;
        }
        let v = self.visibility(r, s, pr, ps);
        let kernel = spread_r.max(spread_s);
        let partial = unoccluded * v.min(1.0 - v);
        let split = if partial > v * kernel {
            if er.area >= es.area {
                Side::Receiver
            } else {
                Side::Source
            }
        } else if spread_r >= spread_s {
            Side::Receiver
        } else {
            Side::Source
        };
        Some(Link {
            receiver: r,
            source: s,
            f: unoccluded * v,
            unoccluded,
            visibility: v,
            error: v * kernel + partial,
            split,
        })
    }

    /// The fraction of `k x k` segments between stratified points of the two elements that no
    /// other patch blocks; the same rays for `r <- s` and `s <- r` (seeded by the unordered
    /// pair, end points in a fixed order), so a link and its reverse see the same fraction.
    fn visibility(&self, r: u32, s: u32, pr: &[DVec3], ps: &[DVec3]) -> f64 {
        let el = self.elements;
        let (lo, hi) = (r.min(s), r.max(s));
        let (plo, phi) = if r == lo { (pr, ps) } else { (ps, pr) };
        let (root_lo, root_hi) = (el.elements[lo as usize].root, el.elements[hi as usize].root);
        let mut rng = Pcg32::new(self.seed, ((lo as u64) << 32) | hi as u64);
        let k = self.k.max(1);
        let rays = k * k;
        let (s_lo, s_hi) = (PatchSampler::new(plo), PatchSampler::new(phi));
        let mut clear = 0usize;
        for (u, w) in paired_strata(k, &mut rng) {
            if self
                .trace
                .visible(s_lo.point(u), root_lo, s_hi.point(w), root_hi)
            {
                clear += 1;
            }
        }
        clear as f64 / rays as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::form_factor::closed_form;

    #[test]
    fn quadrature_weights_are_area_fractions_and_sum_to_one() {
        let quad = [
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(3.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        let q = quadrature(&quad);
        let sum: f64 = q.iter().map(|(_, w)| w).sum();
        assert!((sum - 1.0).abs() < 1e-15);
        // The weighted mean of the points is the area centroid (exact for linear functions).
        let c: DVec3 = q.iter().map(|(p, w)| *p * *w).sum();
        let t1 = 0.5 * (quad[1] - quad[0]).cross(quad[2] - quad[0]).length();
        let t2 = 0.5 * (quad[2] - quad[0]).cross(quad[3] - quad[0]).length();
        let centroid = (t1 * (quad[0] + quad[1] + quad[2]) + t2 * (quad[0] + quad[2] + quad[3]))
            / (3.0 * (t1 + t2));
        assert!((c - centroid).length() < 1e-14);
    }

    #[test]
    fn parallel_squares_get_the_closed_form_within_the_stated_error() {
        // Two unit squares one apart, facing: F = 0.19982 (Howell C-11).
        let a = [
            DVec3::ZERO,
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        let b: Vec<DVec3> = a.iter().rev().map(|p| *p + DVec3::Z).collect();
        let (f_r, spread_r) = kernel_stats(&a, DVec3::Z, &b);
        let (f_s, spread_s) = kernel_stats(&b, -DVec3::Z, &a);
        let exact = closed_form::parallel_rectangles_aligned(1.0, 1.0, 1.0);
        let f = 0.5 * (f_r + f_s);
        let error = spread_r.max(spread_s).max((f_r - f_s).abs());
        assert!((f - exact).abs() <= error, "{f} vs {exact}, error {error}");
        // Four points of a smooth kernel: a few percent, and a stated error that says so.
        assert!((f - exact).abs() < 0.05 * exact, "{f} vs {exact}");
        // The error is the kernel's variation across a face (0.24 at a centre, 0.14 at a
        // corner): what a single coefficient misplaces at a point, below the value itself.
        assert!(
            error > 0.05 * exact && error < exact,
            "stated error {error}"
        );
    }

    #[test]
    fn a_link_and_its_reverse_are_reciprocal() {
        // A floor, a wall sharing its edge (a close pair: the exact polygon kernel) and a
        // small ceiling tile far above (sampled on the smaller element).
        let v = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
            DVec3::new(0.4, 0.4, 2.0),
            DVec3::new(0.4, 0.6, 2.0),
            DVec3::new(0.6, 0.6, 2.0),
            DVec3::new(0.6, 0.4, 2.0),
        ];
        let patch = |corners: [u32; 4], surface: u32, normal: DVec3| {
            let p: Vec<DVec3> = corners.iter().map(|&c| v[c as usize]).collect();
            let area = (p[1] - p[0]).cross(p[3] - p[0]).length();
            meshing::Patch {
                corners,
                corner_count: 4,
                surface: meshing::SurfaceId(surface),
                area,
                centroid: p.iter().copied().sum::<DVec3>() / 4.0,
                normal,
            }
        };
        let patches = vec![
            patch([0, 1, 2, 3], 0, DVec3::Z),
            patch([0, 3, 5, 4], 1, DVec3::X),
            patch([6, 7, 8, 9], 2, -DVec3::Z),
        ];
        let mesh = meshing::Mesh::new(v.clone(), patches, vec![0..1, 1..2, 2..3]);
        let trace = TraceMesh::new(&mesh);
        let elements = Elements::new(&mesh);
        let oracle = Oracle {
            elements: &elements,
            trace: &trace,
            k: 4,
            seed: 7,
        };
        for (r, s) in [(0u32, 1u32), (0, 2), (1, 2)] {
            let (a, b) = (oracle.link(r, s).unwrap(), oracle.link(s, r).unwrap());
            let (ar, as_) = (mesh.patches[r as usize].area, mesh.patches[s as usize].area);
            assert!(
                (ar * a.f - as_ * b.f).abs() <= 1e-12 * ar * a.f,
                "{r} <- {s}: {} against {}",
                ar * a.f,
                as_ * b.f
            );
        }
        // The floor and the wall sharing an edge: the exact value, 0.20004 (Howell C-14).
        let f = oracle.link(0, 1).unwrap().f;
        let exact = closed_form::perpendicular_rectangles_shared_edge(1.0, 1.0, 1.0);
        assert!((f - exact).abs() < 1e-6, "{f} vs {exact}");
    }
}
