//! Lighting-design batch runs: many variants of one geometry from a manifest.
pub mod light_scenes;
pub mod manifest;

pub use light_scenes::{LightScenes, GroupSolution};
pub use manifest::{Job, Manifest, ManifestError, Scheme, Settings, Shard};
pub mod merge;
pub mod run;
pub use run::{run, BatchError, BatchProgress, RunOptions, RunSummary};
