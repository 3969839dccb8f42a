//! Brightness-weighted refinement of links (BF refinement, Hanrahan, Salzman & Aupperle 1991),
//! with the tolerance held by every point's sum of link errors, not by each link alone.
//!
//! A leaf `i` gathers over the links of its ancestors and itself; the oracle's errors of those
//! links ([`super::link`]: `e_RS`, the transfer's variation over the two elements), weighted by
//! the sources' radiosity, bound the error of its irradiance: `err_i,c = sum B_S,c e_RS`. A
//! leaf is over the tolerance when `err_i,c > eps H_i,c` in some channel (`H_i` its irradiance
//! from the last solve, first shot included), and then every link `R <- S` above it with
//! `B_S,c e_RS > eps H_R,c / L_R` is refined (`L_R` the most links any leaf below R gathers):
//! the links that carry more than their share of the budget. The criterion weighs the
//! source's radiosity, not the receiver's reflectance, so black and dark receivers are
//! refined like any other (their irradiance is read too), and emitters pass the same test as
//! every other source. Refining splits the side the oracle names (the other when that one is
//! at the minimum area) and replaces the link by the four links of the children, each priced
//! again; rounds repeat until no link needs refining or both its ends are at the minimum area.

use rayon::prelude::*;
use solvers::Rgb;

use super::element::Elements;
use super::link::{ByReceiver, Link, Oracle, Side};
use crate::form_factor::analytic::point_to_polygon;
use crate::trace::TraceMesh;

/// The bounds of refinement.
#[derive(Clone, Copy, Debug)]
pub struct Bounds {
    /// `eps`: the relative tolerance of each link's transferred irradiance.
    pub tolerance: f64,
    /// Children smaller than this (scene units²) are never made.
    pub min_area: f64,
    /// Leaves at most (the patch budget).
    pub max_leaves: usize,
    /// Links at most (from the memory budget).
    pub max_links: usize,
}

/// What a pass of refinement did.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct PassRecord {
    /// Links refined (replaced by their children's links).
    pub refined: usize,
    /// Links at the pass's end.
    pub links: usize,
    /// Leaves at the pass's end.
    pub leaves: usize,
    /// Elements split for links.
    pub splits: usize,
    /// Leaves split for the output mesh (their exported values interpolated badly), after the
    /// links settled.
    pub mesh_splits: usize,
    /// Which bound stopped the pass early, if one did.
    pub stopped_by: Option<String>,
}

/// One pass over `links` with the radiosity `b` and irradiance `h` of every element (children
/// made here inherit their parent's); returns the new links and the pass's record.
pub fn refine_pass(
    elements: &mut Elements,
    links: Vec<Link>,
    b: &mut Vec<Rgb>,
    h: &mut Vec<Rgb>,
    bounds: &Bounds,
    trace: &TraceMesh,
    (k, seed): (usize, u64),
) -> (Vec<Link>, PassRecord) {
    let mut record = PassRecord::default();
    let mut leaves = elements.elements.iter().filter(|e| e.is_leaf()).count();
    let mut links = links;
    // Leaves whose chain of links changed since their last check (all, at a pass's start:
    // the radiosity changed); within a pass a checked leaf stays checked until then.
    let mut dirty = vec![true; elements.len()];
    loop {
        let check = check_leaves(elements, &links, b, h, bounds.tolerance, &dirty);
        let decisions: Vec<Option<Side>> = links
            .par_iter()
            .zip(&check.marked)
            .map(|(l, &marked)| {
                let (bs, hr) = (b[l.source as usize], h[l.receiver as usize]);
                let over = (0..3).any(|c| bs[c] * l.error > bounds.tolerance * hr[c]);
                if marked {
                    // An ancestor's link too coarse for a leaf below: push it to the children.
                    Some(Side::Receiver)
                } else if over {
                    decide(elements, l, bounds)
                } else {
                    None
                }
            })
            .collect();
        let mut accepted: Vec<Link> = Vec::with_capacity(links.len());
        let mut split = Vec::new();
        for (l, d) in links.into_iter().zip(decisions) {
            match d {
                Some(side) if record.stopped_by.is_none() => split.push((l, side)),
                _ => accepted.push(l),
            }
        }
        if split.is_empty() {
            links = accepted;
            break;
        }
        // Make the children (sequentially: element ids are the order of the splits).
        let mut pairs: Vec<(u32, u32)> = Vec::with_capacity(4 * split.len());
        let mut kept_back = Vec::new();
        for (l, side) in split {
            let e = match side {
                Side::Receiver => l.receiver,
                Side::Source => l.source,
            };
            if elements.elements[e as usize].is_leaf() {
                if leaves + 3 > bounds.max_leaves {
                    record.stopped_by = Some(format!(
                        "the patch budget of {} leaves (--max-patches)",
                        bounds.max_leaves
                    ));
                    kept_back.push(l);
                    continue;
                }
                if accepted.len() + pairs.len() + 4 > bounds.max_links {
                    record.stopped_by = Some(format!(
                        "the memory budget ({} links fit)",
                        bounds.max_links
                    ));
                    kept_back.push(l);
                    continue;
                }
                elements.split(e);
                leaves += 3;
                record.splits += 1;
                let (be, he) = (b[e as usize], h[e as usize]);
                b.extend([be; 4]);
                h.extend([he; 4]);
            }
            record.refined += 1;
            for c in elements.children(e) {
                pairs.push(match side {
                    Side::Receiver => (c, l.source),
                    Side::Source => (l.receiver, c),
                });
            }
        }
        accepted.extend(kept_back);
        let oracle = Oracle {
            elements,
            trace,
            k,
            seed,
        };
        let fresh: Vec<Link> = pairs
            .par_iter()
            .filter_map(|&(r, s)| oracle.link(r, s))
            .collect();
        dirty.clear();
        dirty.resize(elements.len(), false);
        for l in &fresh {
            dirty[l.receiver as usize] = true;
        }
        accepted.extend(fresh);
        links = accepted;
    }
    record.links = links.len();
    record.leaves = leaves;
    (links, record)
}

/// The check of every leaf against the tolerance, and the links it sends to refinement.
///
/// At leaf i's centroid `x_i` the links of i and its ancestors deliver `sum B_S F_RS`, where
/// the exact point kernel gives `sum B_S V_RS k(x_i, S)`: their difference `D_i` is the error
/// that the coarse coefficients make at the leaf (signed: the deviations of different links
/// cancel as the true row sum says they must), and each partly visible link adds the part of
/// its transfer a single visibility fraction misplaces, `B_S F_unoccluded min(V, 1 - V)`
/// (unsigned: a shadow boundary does not cancel). A leaf is over the tolerance when
/// `|D_i,c| + U_i,c > eps H_i,c` in some channel; then each of its links whose own part
/// exceeds `eps H_i,c / L_i` (`L_i` the links it gathers) is marked for refinement.
pub struct LeafCheck {
    /// Per link: whether some leaf marked it.
    pub marked: Vec<bool>,
    /// `max_i max_c (|D_i,c| + U_i,c) / H_i,c` over leaves and channels with irradiance.
    pub worst: f64,
}

/// Runs the [`LeafCheck`] with radiosity `b` and irradiance `h` per element, over the leaves
/// below (or at) an element marked in `dirty` (all of them when every element is).
pub fn check_leaves(
    elements: &Elements,
    links: &[Link],
    b: &[Rgb],
    h: &[Rgb],
    tolerance: f64,
    dirty: &[bool],
) -> LeafCheck {
    use std::sync::atomic::{AtomicBool, Ordering};
    let m = elements.len();
    let grouped = ByReceiver::new(m, links);
    let mut stale = dirty.to_vec();
    for e in 0..m {
        let p = elements.elements[e].parent;
        if p != super::element::NONE && stale[p as usize] {
            stale[e] = true;
        }
    }
    let marked: Vec<AtomicBool> = (0..links.len()).map(|_| AtomicBool::new(false)).collect();
    let worst = (0..m as u32)
        .into_par_iter()
        .filter(|&e| stale[e as usize] && elements.elements[e as usize].is_leaf())
        .map_init(Vec::new, |parts: &mut Vec<(u32, Rgb)>, leaf| {
            parts.clear();
            let x = elements.elements[leaf as usize].centroid;
            let n = elements.elements[leaf as usize].normal;
            let (mut signed, mut unsigned) = (Rgb::ZERO, Rgb::ZERO);
            let mut e = leaf;
            let mut own = true;
            while e != super::element::NONE {
                for &k in grouped.of(e) {
                    let l = &links[k as usize];
                    let (poly, count) = elements.polygon(l.source);
                    let at_point = point_to_polygon(x, n, &poly[..count]) * l.visibility;
                    let bs = b[l.source as usize];
                    let d = bs * (at_point - l.f);
                    let u = bs * (l.unoccluded * l.visibility.min(1.0 - l.visibility));
                    unsigned += u * u;
                    // The leaf's own links give its average, which its centroid need not
                    // match; the ancestors' links are checked.
                    if !own {
                        signed += d;
                        parts.push((k, d));
                    }
                }
                own = false;
                e = elements.elements[e as usize].parent;
            }
            let hl = h[leaf as usize];
            // Over the tolerance: push down the links that deviate most (at least half the
            // largest deviation in some channel); the rounds repeat until the leaf is within.
            if (0..3).any(|c| signed[c].abs() > tolerance * hl[c]) {
                let largest = parts.iter().fold(Rgb::ZERO, |m, (_, d)| {
                    Rgb::from_fn(|c| m[c].max(d[c].abs()))
                });
                for (k, d) in parts.iter() {
                    if (0..3).any(|c| {
                        signed[c].abs() > tolerance * hl[c] && d[c].abs() >= 0.5 * largest[c]
                    }) {
                        marked[*k as usize].store(true, Ordering::Relaxed);
                    }
                }
            }
            let total = Rgb::from_fn(|c| signed[c].abs() + unsigned[c].sqrt());
            (0..3)
                .filter(|&c| hl[c] > 0.0)
                .map(|c| total[c] / hl[c])
                .fold(0.0, f64::max)
        })
        .reduce(|| 0.0, f64::max);
    LeafCheck {
        marked: marked.into_iter().map(AtomicBool::into_inner).collect(),
        worst,
    }
}

/// Which side of marked link `l` to split (None: neither may be split).
fn decide(elements: &Elements, l: &Link, bounds: &Bounds) -> Option<Side> {
    let splittable = |e: u32| elements.elements[e as usize].area / 4.0 >= bounds.min_area;
    let (first, second) = match l.split {
        Side::Receiver => (Side::Receiver, Side::Source),
        Side::Source => (Side::Source, Side::Receiver),
    };
    let element = |s: Side| match s {
        Side::Receiver => l.receiver,
        Side::Source => l.source,
    };
    [first, second]
        .into_iter()
        .find(|&s| splittable(element(s)))
}
