//! The pipeline: scene → mesh → BVH → form factors → solve → outputs.
