//! Colour: re-exports [`Rgb`], the three linear channels every radiometric quantity is carried in.

pub use solvers::Rgb;
