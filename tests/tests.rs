//! The integration tests: one binary, one module per concern.

// Shared helpers: building scenes and running the pipeline in a temporary directory.
mod common;

// Scene files: every error in the README's list exits cleanly with a message naming the culprit.
mod scene_errors;
// Meshing of real scenes: conformity, areas, creases.
mod meshing;
// Ray queries: watertightness on closed meshes, agreement of closest-hit and any-hit.
mod trace;
// Closed cube: B = E / (1 - rho) per channel, from JSON and from OBJ.
mod closed_cube;
// The Cornell box: the independent path-traced reference.
mod cornell;
// The Cornell box solved by the pipeline against that reference, and its energy balance.
mod cornell_solution;
// Form factors against closed forms (Howell's catalog), reciprocity, closure, occlusion.
mod form_factors;
// The three form-factor methods agree through the whole pipeline.
mod methods_agree;
// Solvers agree with each other and survive the hard cases.
mod solvers;
// Exports read back by independent readers.
mod export;
// The command line: outputs, exit codes, no partial files.
mod cli;
// Outputs of a run all or none: failures while writing, random SIGINT/SIGTERM/SIGKILL, manifests.
mod interrupts;
// Rendering: final gather against the closed form, Gouraud against gather, every mode, files.
mod render;
// OBJ vertex normals and MTL highlight terms: errors with lines, exact interpolation, Phong.
mod normals;
// Two-pass extras: point lights, highlights, mirrors, glass, sphere surfaces.
mod two_pass;
// Convergence studies on analytic cases: outputs written, orders in their bands.
mod study;
// The shape of the code: what ARCHITECTURE.md says each crate does and does not do.
mod architecture;
// Calculation points and grids: values at the point, stated errors, CIE 171 cases, contract.
mod calc;
// Issue 11 measured: the floor next to the blocks against a path-traced reference, footprints.
mod contacts;
// Luminaires from IES and EULUMDAT files against closed forms; units; the near field.
mod luminaires;
// The kept fuzz corpus and regression inputs replayed: no panic, finite photometry.
mod fuzz_corpus;
// The sun (issue 16): exact direct light and shadows, first shot, solar position, bad input.
mod sun;
// Glazing in transport (issue 16 item 3): clear windows, energy balance, reciprocity, bad input.
mod glazing;
// Batch runs (issue 17): superposition against direct solves, resume, shards, merge, errors.
mod batch;
// The sky (issue 16): CIE skies against closed forms through openings, the ground, daylight factors.
mod sky;
// Hierarchical radiosity (issue 12): the furnace, an area light at points, reciprocity, bad input.
mod hierarchy;
