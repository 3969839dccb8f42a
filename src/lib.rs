//! radiosity: finite-element lighting.
//!
//! The pipeline, as data: [`scene`] (JSON or OBJ in, validated surfaces out) →
//! [`meshing`] (patches) → [`trace`] (a BVH over the patches) → [`form_factor`] (rows of F by
//! Monte Carlo ray casting, the hemicube or the analytic kernel) → [`solvers`] (B from
//! `(I - diag(rho) F) B = E`) → [`export`] (per-vertex radiosity to PLY/glTF, the JSON report).
//! [`pipeline`] strings the stages together; the binary is a thin CLI over it. Light comes
//! from [`light`] sources: emitting surfaces, point lights and luminaires read by
//! [`photometry`] (IES LM-63, EULUMDAT).

pub mod batch;
pub mod calc;
pub mod color;
pub mod contacts;
pub mod export;
pub mod form_factor;
pub mod glazing;
pub mod hierarchy;
pub mod light;
pub mod photometry;
pub mod pipeline;
pub mod reference;
pub mod render;
pub mod sampling;
pub mod scene;
pub mod study;
pub mod trace;
pub mod validate;
pub mod viewfactors;

pub use meshing;
pub use solvers;
