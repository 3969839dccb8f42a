//! `Rgb`: three linear channels of one quantity (reflectance, W/m², W/sr, ...), kept apart from
//! points and directions by type. The radiosity equation is solved per channel, so the solvers
//! own the type; the `radiosity` crate re-exports it as `radiosity::color::Rgb`.

use std::ops::{Add, AddAssign, Div, Index, IndexMut, Mul, MulAssign, Sub, SubAssign};

/// A linear RGB triple: reflectance, or a radiometric quantity per channel (W/m^2, W/sr, ...).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(transparent)]
pub struct Rgb(pub [f64; 3]);

impl Rgb {
    /// All channels zero.
    pub const ZERO: Rgb = Rgb([0.0; 3]);
    /// All channels zero, in colour contexts.
    pub const BLACK: Rgb = Rgb::ZERO;

    pub const fn new(r: f64, g: f64, b: f64) -> Rgb {
        Rgb([r, g, b])
    }

    pub const fn splat(v: f64) -> Rgb {
        Rgb([v; 3])
    }

    /// The largest channel.
    pub fn max_channel(self) -> f64 {
        self.0[0].max(self.0[1]).max(self.0[2])
    }

    /// The mean of the channels.
    pub fn mean(self) -> f64 {
        (self.0[0] + self.0[1] + self.0[2]) / 3.0
    }

    /// Photometric luminance weights (Rec. 709) applied to the channels.
    pub fn luminance(self) -> f64 {
        0.2126 * self.0[0] + 0.7152 * self.0[1] + 0.0722 * self.0[2]
    }

    pub fn is_black(self) -> bool {
        self.0 == [0.0; 3]
    }

    /// Builds each channel from its index.
    pub fn from_fn(f: impl FnMut(usize) -> f64) -> Rgb {
        Rgb(std::array::from_fn(f))
    }

    /// The channels, in order.
    pub fn iter(&self) -> std::slice::Iter<'_, f64> {
        self.0.iter()
    }

    /// The channels, in order, mutable.
    pub fn iter_mut(&mut self) -> std::slice::IterMut<'_, f64> {
        self.0.iter_mut()
    }

    /// Whether every channel is finite.
    pub fn is_finite(self) -> bool {
        self.0.iter().all(|v| v.is_finite())
    }

    pub fn map(self, f: impl Fn(f64) -> f64) -> Rgb {
        Rgb([f(self.0[0]), f(self.0[1]), f(self.0[2])])
    }
}

impl Add for Rgb {
    type Output = Rgb;
    fn add(self, o: Rgb) -> Rgb {
        Rgb([self.0[0] + o.0[0], self.0[1] + o.0[1], self.0[2] + o.0[2]])
    }
}

impl AddAssign for Rgb {
    fn add_assign(&mut self, o: Rgb) {
        *self = *self + o;
    }
}

impl Sub for Rgb {
    type Output = Rgb;
    fn sub(self, o: Rgb) -> Rgb {
        Rgb([self.0[0] - o.0[0], self.0[1] - o.0[1], self.0[2] - o.0[2]])
    }
}

/// Channel-wise product (reflectance times radiosity).
impl Mul for Rgb {
    type Output = Rgb;
    fn mul(self, o: Rgb) -> Rgb {
        Rgb([self.0[0] * o.0[0], self.0[1] * o.0[1], self.0[2] * o.0[2]])
    }
}

impl Mul<f64> for Rgb {
    type Output = Rgb;
    fn mul(self, s: f64) -> Rgb {
        self.map(|x| x * s)
    }
}

impl MulAssign<f64> for Rgb {
    fn mul_assign(&mut self, s: f64) {
        *self = *self * s;
    }
}

impl Div<f64> for Rgb {
    type Output = Rgb;
    fn div(self, s: f64) -> Rgb {
        self.map(|x| x / s)
    }
}

impl Index<usize> for Rgb {
    type Output = f64;
    fn index(&self, c: usize) -> &f64 {
        &self.0[c]
    }
}

impl IndexMut<usize> for Rgb {
    fn index_mut(&mut self, c: usize) -> &mut f64 {
        &mut self.0[c]
    }
}

impl SubAssign for Rgb {
    fn sub_assign(&mut self, o: Rgb) {
        *self = *self - o;
    }
}

impl From<[f64; 3]> for Rgb {
    fn from(v: [f64; 3]) -> Rgb {
        Rgb(v)
    }
}

impl From<Rgb> for [f64; 3] {
    fn from(v: Rgb) -> [f64; 3] {
        v.0
    }
}

/// Channel-wise sums, in iteration order.
impl std::iter::Sum for Rgb {
    fn sum<I: Iterator<Item = Rgb>>(iter: I) -> Rgb {
        iter.fold(Rgb::ZERO, |a, b| a + b)
    }
}

impl<'a> IntoIterator for &'a Rgb {
    type Item = &'a f64;
    type IntoIter = std::slice::Iter<'a, f64>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

impl IntoIterator for Rgb {
    type Item = f64;
    type IntoIter = std::array::IntoIter<f64, 3>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.into_iter()
    }
}

impl<'a> IntoIterator for &'a mut Rgb {
    type Item = &'a mut f64;
    type IntoIter = std::slice::IterMut<'a, f64>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter_mut()
    }
}
