//! The link hierarchy as the solvers see it: `y = F x` over the leaves.
//!
//! With `x` a radiosity per leaf, [`LinkOperator::apply`] pulls it up the quadtrees (an
//! element's radiosity is the area-weighted mean of its children's), gathers over every
//! link (`G_R = sum_links F_RS B_S`), and pushes the gathered irradiance down (a leaf receives
//! what every ancestor gathered), then scales each closed leaf's row to sum to one: O(elements
//! plus links) per product (the push-pull of Hanrahan, Salzman & Aupperle 1991). The same
//! operator has rows on demand ([`LinkRows`]: leaf `i`'s row spreads each ancestor link's
//! `F_RS` over the leaves of S in proportion to their areas, O(n) per row) for the solvers
//! that need rows (Gauss-Seidel, LU, shooting).

use rayon::prelude::*;
use solvers::{FormFactorOperator, FormFactorRows, Rgb};

use super::element::{Elements, Leaves, NONE};
use super::link::{ByReceiver, Link};

/// Links grouped by receiver, and the tree structure that pull and push walk.
pub struct LinkRows {
    parent: Vec<u32>,
    first_child: Vec<u32>,
    area: Vec<f64>,
    leaf_of: Vec<u32>,
    order: Vec<u32>,
    range: Vec<std::ops::Range<u32>>,
    /// CSR by receiver element: `offsets[e]..offsets[e + 1]` index `sources` and `f`.
    offsets: Vec<u32>,
    sources: Vec<u32>,
    f: Vec<f64>,
    /// Per leaf: the factor its row is multiplied by (1, or `1 / row sum` for closed rows).
    scale: Vec<f64>,
}

/// [`LinkRows`] with the O(elements + links) product.
pub struct LinkOperator {
    rows: LinkRows,
}

impl LinkOperator {
    /// The operator of `links` over the leaves of `elements`, every row unscaled.
    pub fn new(elements: &Elements, leaves: &Leaves, links: &[Link]) -> LinkOperator {
        let m = elements.len();
        let grouped = ByReceiver::new(m, links);
        let offsets = grouped.offsets.clone();
        let mut sources: Vec<u32> = grouped
            .order
            .iter()
            .map(|&k| links[k as usize].source)
            .collect();
        let mut f: Vec<f64> = grouped.order.iter().map(|&k| links[k as usize].f).collect();
        // Each receiver's links in source order: products independent of the link order.
        for e in 0..m {
            let (a, b) = (offsets[e] as usize, offsets[e + 1] as usize);
            let mut pairs: Vec<(u32, f64)> = sources[a..b]
                .iter()
                .copied()
                .zip(f[a..b].iter().copied())
                .collect();
            pairs.sort_by_key(|p| p.0);
            for (k, (s, v)) in pairs.into_iter().enumerate() {
                sources[a + k] = s;
                f[a + k] = v;
            }
        }
        LinkOperator {
            rows: LinkRows {
                parent: elements.elements.iter().map(|e| e.parent).collect(),
                first_child: elements.elements.iter().map(|e| e.first_child).collect(),
                area: elements.elements.iter().map(|e| e.area).collect(),
                leaf_of: leaves.leaf_of.clone(),
                order: leaves.order.clone(),
                range: leaves.range.clone(),
                offsets,
                sources,
                f,
                scale: vec![1.0; leaves.order.len()],
            },
        }
    }

    /// Scales leaf rows: `scale[i]` multiplies row i.
    pub fn set_scale(&mut self, scale: Vec<f64>) {
        assert_eq!(scale.len(), self.rows.order.len());
        self.rows.scale = scale;
    }

    /// The number of links.
    pub fn links(&self) -> usize {
        self.rows.sources.len()
    }

    /// Bytes held by the links and the tree.
    pub fn bytes(&self) -> u64 {
        let r = &self.rows;
        (r.sources.len() * 12 + r.parent.len() * (4 + 4 + 8 + 4 + 8 + 4) + r.order.len() * 12)
            as u64
    }

    /// Per element: the radiosity pulled up from the leaves' `x`.
    pub fn pull(&self, x: &[Rgb]) -> Vec<Rgb> {
        let r = &self.rows;
        let mut b = vec![Rgb::ZERO; r.parent.len()];
        for e in (0..r.parent.len()).rev() {
            let leaf = r.leaf_of[e];
            if leaf != NONE {
                b[e] = x[leaf as usize];
            } else {
                let c = r.first_child[e] as usize;
                let mut acc = Rgb::ZERO;
                for (bk, ak) in b[c..c + 4].iter().zip(&r.area[c..c + 4]) {
                    acc += *bk * *ak;
                }
                b[e] = acc * (1.0 / r.area[e]);
            }
        }
        b
    }
}

impl FormFactorOperator for LinkOperator {
    fn len(&self) -> usize {
        self.rows.order.len()
    }

    fn apply(&self, x: &[Rgb], y: &mut [Rgb]) {
        let r = &self.rows;
        let b = self.pull(x);
        let gathered: Vec<Rgb> = (0..r.parent.len())
            .into_par_iter()
            .map(|e| {
                let (lo, hi) = (r.offsets[e] as usize, r.offsets[e + 1] as usize);
                let mut acc = [0.0; 3];
                for k in lo..hi {
                    let (f, s) = (r.f[k], &b[r.sources[k] as usize]);
                    acc[0] += f * s[0];
                    acc[1] += f * s[1];
                    acc[2] += f * s[2];
                }
                Rgb::from(acc)
            })
            .collect();
        // Push: parents precede children.
        let mut down = gathered;
        for e in 0..r.parent.len() {
            let p = r.parent[e];
            if p != NONE {
                let above = down[p as usize];
                down[e] += above;
            }
            let leaf = r.leaf_of[e];
            if leaf != NONE {
                y[leaf as usize] = down[e] * r.scale[leaf as usize];
            }
        }
    }

    fn diagonal(&self, _i: usize) -> f64 {
        0.0
    }

    fn rows(&self) -> Option<&dyn FormFactorRows> {
        Some(&self.rows)
    }
}

impl LinkRows {
    /// The links gathered by leaf `i` and its ancestors, as `(source element, F)`.
    fn ancestor_links(&self, i: usize) -> impl Iterator<Item = (u32, f64)> + '_ {
        let mut e = self.order[i];
        std::iter::from_fn(move || {
            if e == NONE {
                return None;
            }
            let (lo, hi) = (
                self.offsets[e as usize] as usize,
                self.offsets[e as usize + 1] as usize,
            );
            e = self.parent[e as usize];
            Some((lo..hi).map(|k| (self.sources[k], self.f[k])))
        })
        .flatten()
    }
}

impl FormFactorRows for LinkRows {
    fn len(&self) -> usize {
        self.order.len()
    }

    fn row_into(&self, i: usize, out: &mut [f64]) {
        out.fill(0.0);
        let scale = self.scale[i];
        for (s, f) in self.ancestor_links(i) {
            let w = scale * f / self.area[s as usize];
            for l in self.range[s as usize].clone() {
                out[l as usize] += w * self.area[self.order[l as usize] as usize];
            }
        }
    }

    fn diagonal(&self, _i: usize) -> f64 {
        0.0
    }

    fn row_sum(&self, i: usize) -> f64 {
        self.scale[i] * self.ancestor_links(i).map(|(_, f)| f).sum::<f64>()
    }

    fn gather(&self, i: usize, x: &[Rgb]) -> Rgb {
        let mut acc = Rgb::ZERO;
        for (s, f) in self.ancestor_links(i) {
            let mut b = Rgb::ZERO;
            for l in self.range[s as usize].clone() {
                b += x[l as usize] * self.area[self.order[l as usize] as usize];
            }
            acc += b * (f / self.area[s as usize]);
        }
        acc * self.scale[i]
    }
}
