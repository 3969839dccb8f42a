//! Path-traced references of the built-in Cornell box floor (see `radiosity::reference`).
//!
//! ```text
//! cargo run --release --example cornell_reference -- [samples_per_patch] [seed]
//! cargo run --release --example cornell_reference -- contacts [walks] [seed]
//! ```
//!
//! The first form (the default) regenerates `data/reference/cornell_floor_20mm.json`: the
//! reference radiosity of every floor patch of the box meshed at `max_edge` 20 mm.
//!
//! `contacts` regenerates `data/reference/cornell_floor_contacts.json`: the reference
//! irradiance at points of the floor (`y = 0`, normal `+y`) next to the blocks, the measure of
//! issue 11 (`tests/contacts.rs` reads it). In front of each vertical face of `short_block` and
//! `tall_block`, at 25%, 50% and 75% of the face's bottom edge, points at 2, 5, 10, 20 and
//! 30 mm along the face's outward horizontal normal; a point is dropped (and listed with the
//! reason) when it lies outside the floor, inside a block's footprint, or within 2 mm of the
//! bottom edge of another block face or of the floor's boundary (the walls). Beside them the
//! "open" points: a 50 mm lattice offset 25 mm from the floor's corner, each point at least
//! 60 mm from both footprints and 25 mm from the floor's boundary, and seeing the whole light:
//! shadow rays to a 65 x 65 lattice (3 mm spacing) over the light grown by 20 mm on every side
//! all unoccluded. The blocks' shadows on the light's plane are convex and far larger than the
//! spacing, with corners of tens of degrees: one that reached into the light would cover a
//! wedge of the 20 mm margin wide enough to hold a lattice point.
//!
//! The path tracer traces the scene's geometry, so the mesh is coarse (`max_edge` 1000 mm:
//! every face one patch or a few). Its patches carry only the surfaces' reflectance and
//! emission, uniform per surface, so the mesh changes neither the expectation nor the sampling
//! densities of the estimate: next-event estimation picks an emitter patch in proportion to
//! its power and samples it by area, which is the same density over the light however it is
//! divided (checked: at the 16 points it shares with `data/reference/cornell_floor_points.json`,
//! traced on the 20 mm mesh, the two agree to an RMS of 0.8 combined standard errors).
//!
//! Walks are chosen per point, since points in a block's shadow need a hundred times more than
//! lit ones: a pilot of 2^16 walks estimates the green relative standard error, and the point
//! then gets the least power of two of walks (at least `walks`, default 2^18, at most 2^24)
//! that brings it to 80% of 0.3%, each run with its own seed (the rule is stored in the file
//! as `walks_rule`, each point's walks and seed beside it). About 1.8 x 10^8 walks, four
//! CPU-minutes: two minutes on two idle cores.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::{bail, Context};
use glam::{DVec2, DVec3};
use radiosity::color::Rgb;
use radiosity::pipeline::{self, SolveOptions};
use radiosity::reference::{point_irradiance_reference, surface_reference};
use radiosity::scene::Scene;
use radiosity::trace::{offset_ray_origin, Ray, TraceMesh};
use rayon::prelude::*;

const MAX_EDGE: f64 = 20.0;
const CREASE_DEG: f64 = 30.0;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1).peekable();
    if args.peek().map(String::as_str) == Some("contacts") {
        args.next();
        return contacts(args);
    }
    floor_patches(args)
}

/// The default mode: the reference radiosity of every floor patch at 20 mm.
fn floor_patches(mut args: impl Iterator<Item = String>) -> anyhow::Result<()> {
    let samples: usize = match args.next() {
        Some(a) => a
            .parse()
            .with_context(|| format!("samples_per_patch '{a}'"))?,
        None => 65_536,
    };
    let seed: u64 = match args.next() {
        Some(a) => a.parse().with_context(|| format!("seed '{a}'"))?,
        None => 1,
    };
    let command = format!("cargo run --release --example cornell_reference -- {samples} {seed}");
    let scene = radiosity::scene::cornell_box();
    let start = Instant::now();
    let progress = |done: usize| {
        if done % 64 == 0 {
            eprint!("\r{done} floor patches done");
        }
    };
    let reference = surface_reference(
        &scene, "floor", MAX_EDGE, CREASE_DEG, samples, seed, &command, &progress,
    )
    .context("computing the Cornell box floor reference")?;
    let seconds = start.elapsed().as_secs_f64();
    eprintln!();

    let n = reference.patches.len() as f64;
    let mut mean = [0.0; 3];
    let mut noise = [0.0; 3];
    for p in &reference.patches {
        for c in 0..3 {
            mean[c] += p.radiosity[c] / n;
            noise[c] += p.std_error[c] * p.std_error[c] / n;
        }
    }
    let mut relative: Vec<f64> = reference
        .patches
        .iter()
        .filter(|p| p.radiosity[1] > 0.0)
        .map(|p| p.std_error[1] / p.radiosity[1])
        .collect();
    relative.sort_by(f64::total_cmp);
    println!(
        "{} floor patches, {samples} samples each, seed {seed}: {seconds:.1} s",
        reference.patches.len()
    );
    println!("floor mean radiosity {mean:?} W/m^2");
    for c in 0..3 {
        println!(
            "channel {c}: RMS standard error {:.3e} = {:.4}% of the floor mean",
            noise[c].sqrt(),
            100.0 * noise[c].sqrt() / mean[c]
        );
    }
    if !relative.is_empty() {
        println!(
            "green channel, lit patches: per-patch relative standard error median {:.4}%, 95th percentile {:.4}%, max {:.4}%",
            100.0 * relative[relative.len() / 2],
            100.0 * relative[relative.len() * 95 / 100],
            100.0 * relative[relative.len() - 1]
        );
    }

    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("data/reference/cornell_floor_20mm.json");
    let json = serde_json::to_string(&reference).context("serialising the reference")?;
    std::fs::write(&path, json).with_context(|| format!("writing {}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}

/// Distances of the contact points from their face, mm.
const DISTANCES: [f64; 5] = [2.0, 5.0, 10.0, 20.0, 30.0];
/// Positions of the contact points along their face's bottom edge, as fractions of it.
const ALONG: [f64; 3] = [0.25, 0.5, 0.75];
/// The blocks whose faces the contact points are in front of.
const BLOCKS: [&str; 2] = ["short_block", "tall_block"];
/// A contact point closer than this to another face or to the floor's boundary is dropped, mm.
const MIN_CLEARANCE: f64 = 2.0;
/// The open points' lattice: spacing and offset from the origin, mm.
const OPEN_SPACING: f64 = 50.0;
const OPEN_OFFSET: f64 = 25.0;
/// An open point's least distance from both block footprints and from the floor's boundary, mm.
const OPEN_BLOCK_CLEARANCE: f64 = 60.0;
const OPEN_WALL_CLEARANCE: f64 = 25.0;
/// The light as the visibility test sees it: grown by this margin (mm) on every side, sampled
/// by this many shadow rays along each side.
const LIGHT_MARGIN: f64 = 20.0;
const LIGHT_LATTICE: usize = 65;
/// The reference mesh: every face one patch or a few (the path tracer needs only geometry).
const COARSE_MAX_EDGE: f64 = 1000.0;
/// The least walks per point by default; the pilot's walks; the most walks per point.
const DEFAULT_WALKS: usize = 1 << 18;
const PILOT_WALKS: usize = 1 << 16;
const MAX_WALKS: usize = 1 << 24;
/// The relative standard error (green) each point's walks are chosen for, and the fraction of
/// it the pilot aims at (its estimate of the error is itself noisy).
const TARGET_RELATIVE_STD_ERROR: f64 = 3e-3;
const SAFETY: f64 = 0.8;
const OUTPUT: &str = "data/reference/cornell_floor_contacts.json";

/// The bottom edge of a vertical block face, in floor coordinates `(x, z)`, mm.
struct Foot {
    block: &'static str,
    /// Index of the face in the block's `faces` of `data/cornell_box.json`.
    face: usize,
    a: DVec2,
    b: DVec2,
    /// Unit outward horizontal normal of the face.
    outward: DVec2,
}

/// A point next to a block face and its reference.
#[derive(serde::Serialize)]
struct ContactPoint {
    block: &'static str,
    face: usize,
    /// Position of the foot of the point along the face's bottom edge, as a fraction of it
    /// (from the first of the face's two floor vertices in the face's order).
    along: f64,
    /// Distance from the face, mm.
    distance: f64,
    position: [f64; 3],
    /// Reference irradiance, W/m² per channel, and its standard error.
    irradiance: Rgb,
    std_error: Rgb,
    /// Walks and seed of this point's estimate (see [`adaptive_reference`]).
    walks: usize,
    seed: u64,
}

/// A point of the open floor (it sees the whole light) and its reference.
#[derive(serde::Serialize)]
struct OpenPoint {
    position: [f64; 3],
    /// Distance from the nearer block footprint, mm.
    block_clearance: f64,
    irradiance: Rgb,
    std_error: Rgb,
    walks: usize,
    seed: u64,
}

/// A candidate contact point left out, and why.
#[derive(serde::Serialize)]
struct Dropped {
    block: &'static str,
    face: usize,
    along: f64,
    distance: f64,
    position: [f64; 3],
    reason: String,
}

/// `data/reference/cornell_floor_contacts.json`.
#[derive(serde::Serialize)]
struct ContactsFile {
    scene: String,
    description: &'static str,
    command: String,
    /// The least walks per point, the seed of the run, and how each point's walks were chosen.
    min_walks: usize,
    seed: u64,
    walks_rule: String,
    /// `max_edge` of the mesh the path tracer traced, mm.
    mesh_max_edge: f64,
    /// The unit normal of every point (the floor's).
    normal: [f64; 3],
    /// The largest relative standard error of the green channel over all points.
    max_relative_std_error_green: f64,
    contacts: Vec<ContactPoint>,
    open: Vec<OpenPoint>,
    dropped: Vec<Dropped>,
}

/// The `contacts` mode (see the module docs).
fn contacts(mut args: impl Iterator<Item = String>) -> anyhow::Result<()> {
    let walks: usize = match args.next() {
        Some(a) => a.parse().with_context(|| format!("walks '{a}'"))?,
        None => DEFAULT_WALKS,
    };
    let seed: u64 = match args.next() {
        Some(a) => a.parse().with_context(|| format!("seed '{a}'"))?,
        None => 1,
    };
    let command =
        format!("cargo run --release --example cornell_reference -- contacts {walks} {seed}");
    let scene = radiosity::scene::cornell_box();
    let floor = floor_outline(&scene)?;
    let feet = block_feet(&scene)?;
    let footprints: Vec<(&str, Vec<DVec2>)> = BLOCKS
        .iter()
        .map(|&b| (b, footprint(feet.iter().filter(|f| f.block == b))))
        .collect();
    let on_floor = |p: DVec2| DVec3::new(p.x, 0.0, p.y);

    let mut candidates = Vec::new();
    let mut dropped = Vec::new();
    for (k, f) in feet.iter().enumerate() {
        for &along in &ALONG {
            for &distance in &DISTANCES {
                let p = f.a + along * (f.b - f.a) + distance * f.outward;
                let mut reason = None;
                if !inside(&floor, p) {
                    reason = Some("outside the floor".to_string());
                } else if let Some((b, _)) = footprints.iter().find(|(_, fp)| inside(fp, p)) {
                    reason = Some(format!("inside the footprint of {b}"));
                } else if let Some(g) = feet
                    .iter()
                    .enumerate()
                    .find(|&(j, g)| j != k && segment_distance(g.a, g.b, p) < MIN_CLEARANCE)
                {
                    reason = Some(format!(
                        "within {MIN_CLEARANCE} mm of {} face {}",
                        g.1.block, g.1.face
                    ));
                } else if boundary_distance(&floor, p) < MIN_CLEARANCE {
                    reason = Some(format!("within {MIN_CLEARANCE} mm of the floor's boundary"));
                }
                match reason {
                    Some(reason) => dropped.push(Dropped {
                        block: f.block,
                        face: f.face,
                        along,
                        distance,
                        position: on_floor(p).to_array(),
                        reason,
                    }),
                    None => candidates.push((f, along, distance, p)),
                }
            }
        }
    }

    let meshed = pipeline::mesh_stage(
        &scene,
        &SolveOptions {
            max_edge: Some(COARSE_MAX_EDGE),
            ..SolveOptions::default()
        },
    )
    .context("meshing the Cornell box for the path tracer")?;
    let trace = TraceMesh::new(&meshed.mesh);
    let light = light_lattice(&scene)?;

    let mut open = Vec::new();
    let (lo, hi) = floor
        .iter()
        .fold((DVec2::INFINITY, DVec2::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let mut x = lo.x + OPEN_OFFSET;
    while x <= hi.x {
        let mut z = lo.y + OPEN_OFFSET;
        while z <= hi.y {
            let p = DVec2::new(x, z);
            let clearance = footprints
                .iter()
                .map(|(_, fp)| {
                    if inside(fp, p) {
                        0.0
                    } else {
                        boundary_distance(fp, p)
                    }
                })
                .fold(f64::INFINITY, f64::min);
            if inside(&floor, p)
                && boundary_distance(&floor, p) >= OPEN_WALL_CLEARANCE
                && clearance >= OPEN_BLOCK_CLEARANCE
                && sees_all(&trace, on_floor(p), &light)
            {
                open.push((p, clearance));
            }
            z += OPEN_SPACING;
        }
        x += OPEN_SPACING;
    }

    let points: Vec<DVec3> = candidates
        .iter()
        .map(|c| c.3)
        .chain(open.iter().map(|o| o.0))
        .map(on_floor)
        .collect();
    eprintln!(
        "{} contact points ({} dropped), {} open points, at least {walks} walks each",
        candidates.len(),
        dropped.len(),
        open.len()
    );
    let start = Instant::now();
    let total = points.len();
    let done = AtomicUsize::new(0);
    let estimates = points
        .par_iter()
        .enumerate()
        .map(|(i, &x)| {
            let out = adaptive_reference(&meshed, &trace, x, walks, seed, i);
            let d = done.fetch_add(1, Ordering::Relaxed) + 1;
            eprint!("\r{d} of {total} points done");
            out
        })
        .collect::<anyhow::Result<Vec<Estimate>>>()?;
    let seconds = start.elapsed().as_secs_f64();
    eprintln!();

    let relative = |e: &Estimate| e.std_error[1] / e.irradiance[1];
    let worst = estimates.iter().map(relative).fold(0.0, f64::max);
    let walks_total: usize = estimates.iter().map(|e| e.walks).sum();
    let (contact_est, open_est) = estimates.split_at(candidates.len());
    let file = ContactsFile {
        scene: scene.name.clone(),
        description: "Path-traced reference irradiance (W/m^2 per channel, radiosity::reference::point_irradiance_reference) at floor points (y = 0, normal +y) of the built-in Cornell box: `contacts` in front of each vertical face of the two blocks at 25/50/75% of its bottom edge and 2, 5, 10, 20, 30 mm from it along its outward normal; `open` on a 50 mm lattice at least 60 mm from both footprints and 25 mm from the walls, seeing the whole light; `dropped` the candidate contact points left out. See examples/cornell_reference.rs.",
        command,
        min_walks: walks,
        seed,
        walks_rule: format!(
            "a pilot of {PILOT_WALKS} walks (seed {seed} * 2^24 + 16 i for point i) estimates the green relative standard error r; the point then gets the least power of two of walks N >= max(min_walks, {PILOT_WALKS} (r / {:.4})^2), at most {MAX_WALKS}, with seed {seed} * 2^24 + 16 i + 1; a run still over {TARGET_RELATIVE_STD_ERROR} is repeated with 4 N walks and the next seed (its estimate replaces the previous)",
            SAFETY * TARGET_RELATIVE_STD_ERROR
        ),
        mesh_max_edge: COARSE_MAX_EDGE,
        normal: [0.0, 1.0, 0.0],
        max_relative_std_error_green: worst,
        contacts: candidates
            .iter()
            .zip(contact_est)
            .map(|(&(f, along, distance, p), e)| ContactPoint {
                block: f.block,
                face: f.face,
                along,
                distance,
                position: on_floor(p).to_array(),
                irradiance: e.irradiance,
                std_error: e.std_error,
                walks: e.walks,
                seed: e.seed,
            })
            .collect(),
        open: open
            .iter()
            .zip(open_est)
            .map(|(&(p, block_clearance), e)| OpenPoint {
                position: on_floor(p).to_array(),
                block_clearance,
                irradiance: e.irradiance,
                std_error: e.std_error,
                walks: e.walks,
                seed: e.seed,
            })
            .collect(),
        dropped,
    };
    println!(
        "{total} points, {walks_total} walks ({} to {} per point), seed {seed}: {seconds:.1} s; green relative standard error at most {:.4}%",
        estimates.iter().map(|e| e.walks).min().unwrap_or(0),
        estimates.iter().map(|e| e.walks).max().unwrap_or(0),
        100.0 * worst
    );
    if worst > TARGET_RELATIVE_STD_ERROR {
        eprintln!(
            "warning: a point's relative standard error {:.4}% exceeds the {:.1}% the tests assume: use more walks",
            100.0 * worst,
            100.0 * TARGET_RELATIVE_STD_ERROR
        );
    }
    for d in &file.dropped {
        println!(
            "dropped {} face {} at {:.0}%, {} mm: {}",
            d.block,
            d.face,
            100.0 * d.along,
            d.distance,
            d.reason
        );
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(OUTPUT);
    let json = serde_json::to_string_pretty(&file).context("serialising the reference")?;
    std::fs::write(&path, json + "\n").with_context(|| format!("writing {}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}

/// One point's reference.
struct Estimate {
    irradiance: Rgb,
    std_error: Rgb,
    walks: usize,
    seed: u64,
}

/// The reference irradiance at the floor point `x` (point `index` of the run) with walks
/// chosen for [`TARGET_RELATIVE_STD_ERROR`] (green) from a pilot run: see `walks_rule` in
/// [`contacts`]. Every run has its own seed, so the estimate kept is independent of the
/// decisions that chose its walks (no selection bias).
fn adaptive_reference(
    meshed: &pipeline::Meshed,
    trace: &TraceMesh,
    x: DVec3,
    min_walks: usize,
    seed: u64,
    index: usize,
) -> anyhow::Result<Estimate> {
    let base = (seed << 24).wrapping_add(16 * index as u64);
    let run = |walks: usize, seed: u64| -> anyhow::Result<Estimate> {
        let out = point_irradiance_reference(
            &meshed.mesh,
            &meshed.reflectance,
            &meshed.emission,
            trace,
            &[(x, DVec3::Y)],
            walks,
            seed,
            &|_| {},
        )
        .with_context(|| format!("path tracing the floor point {x}"))?;
        let (irradiance, std_error) = out[0];
        Ok(Estimate {
            irradiance,
            std_error,
            walks,
            seed,
        })
    };
    let relative = |e: &Estimate| e.std_error[1] / e.irradiance[1];
    let pilot = run(PILOT_WALKS, base)?;
    let wanted =
        PILOT_WALKS as f64 * (relative(&pilot) / (SAFETY * TARGET_RELATIVE_STD_ERROR)).powi(2);
    let mut walks = min_walks.max(1);
    while (walks as f64) < wanted && walks < MAX_WALKS {
        walks *= 2;
    }
    let mut attempt = 1;
    loop {
        let e = run(walks, base + attempt)?;
        if relative(&e) <= TARGET_RELATIVE_STD_ERROR || walks >= MAX_WALKS || attempt == 15 {
            return Ok(e);
        }
        walks = (4 * walks).min(MAX_WALKS);
        attempt += 1;
    }
}

/// The floor's outline in `(x, z)`.
fn floor_outline(scene: &Scene) -> anyhow::Result<Vec<DVec2>> {
    let Some(floor) = scene.surfaces.iter().find(|s| s.name == "floor") else {
        bail!("the scene has no surface named 'floor'");
    };
    let [face] = floor.faces.as_slice() else {
        bail!("the floor has {} faces, expected one", floor.faces.len());
    };
    if face.vertices().iter().any(|v| v.y != 0.0) {
        bail!("the floor does not lie in y = 0");
    }
    Ok(face
        .vertices()
        .iter()
        .map(|v| DVec2::new(v.x, v.z))
        .collect())
}

/// The bottom edges of the blocks' vertical faces, in face order.
fn block_feet(scene: &Scene) -> anyhow::Result<Vec<Foot>> {
    let mut feet = Vec::new();
    for block in BLOCKS {
        let Some(s) = scene.surfaces.iter().find(|s| s.name == block) else {
            bail!("the scene has no surface named '{block}'");
        };
        let first = feet.len();
        for (face, poly) in s.faces.iter().enumerate() {
            let n = poly.normal();
            if n.y.abs() > 1e-9 {
                continue;
            }
            let bottom: Vec<DVec2> = poly
                .vertices()
                .iter()
                .filter(|v| v.y == 0.0)
                .map(|v| DVec2::new(v.x, v.z))
                .collect();
            let [a, b] = bottom[..] else {
                bail!(
                    "{block} face {face} has {} vertices on the floor, expected 2",
                    bottom.len()
                );
            };
            feet.push(Foot {
                block,
                face,
                a,
                b,
                outward: DVec2::new(n.x, n.z).normalize(),
            });
        }
        // The front of a face is outward: its normal points away from the footprint's centre.
        let centre = feet[first..].iter().map(|f| f.a + f.b).sum::<DVec2>()
            / (2 * (feet.len() - first)).max(1) as f64;
        if let Some(f) = feet[first..]
            .iter()
            .find(|f| (0.5 * (f.a + f.b) - centre).dot(f.outward) <= 0.0)
        {
            bail!("{block} face {} faces into the block", f.face);
        }
    }
    Ok(feet)
}

/// A block's footprint: the bottom edges' end points in angular order about their mean (the
/// blocks are convex prisms).
fn footprint<'a>(feet: impl Iterator<Item = &'a Foot>) -> Vec<DVec2> {
    let mut pts: Vec<DVec2> = Vec::new();
    for f in feet {
        for p in [f.a, f.b] {
            if !pts.contains(&p) {
                pts.push(p);
            }
        }
    }
    let c = pts.iter().sum::<DVec2>() / pts.len().max(1) as f64;
    pts.sort_by(|p, q| {
        let (a, b) = (*p - c, *q - c);
        a.y.atan2(a.x).total_cmp(&b.y.atan2(b.x))
    });
    pts
}

/// Even-odd point-in-polygon.
fn inside(poly: &[DVec2], p: DVec2) -> bool {
    let mut c = false;
    for k in 0..poly.len() {
        let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
        if (a.y > p.y) != (b.y > p.y) {
            let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
            if p.x < x {
                c = !c;
            }
        }
    }
    c
}

/// Distance from `p` to the segment `ab`.
fn segment_distance(a: DVec2, b: DVec2, p: DVec2) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
    (a + t * ab - p).length()
}

/// Distance from `p` to the boundary of `poly`.
fn boundary_distance(poly: &[DVec2], p: DVec2) -> f64 {
    (0..poly.len())
        .map(|k| segment_distance(poly[k], poly[(k + 1) % poly.len()], p))
        .fold(f64::INFINITY, f64::min)
}

/// Shadow-ray targets over the light grown by [`LIGHT_MARGIN`], just below its plane.
fn light_lattice(scene: &Scene) -> anyhow::Result<Vec<DVec3>> {
    let Some(light) = scene.surfaces.iter().find(|s| s.name == "light") else {
        bail!("the scene has no surface named 'light'");
    };
    let verts: Vec<DVec3> = light
        .faces
        .iter()
        .flat_map(|f| f.vertices().iter().copied())
        .collect();
    let y = verts.first().map_or(0.0, |v| v.y);
    if verts.iter().any(|v| v.y != y) || light.faces.iter().any(|f| f.normal().y > -0.999_999) {
        bail!("the light is not a horizontal surface facing down");
    }
    let (lo, hi) = verts
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let (lo, hi) = (lo - LIGHT_MARGIN, hi + LIGHT_MARGIN);
    let step = |k: usize| k as f64 / (LIGHT_LATTICE - 1) as f64;
    let mut out = Vec::with_capacity(LIGHT_LATTICE * LIGHT_LATTICE);
    for i in 0..LIGHT_LATTICE {
        for j in 0..LIGHT_LATTICE {
            out.push(DVec3::new(
                lo.x + step(i) * (hi.x - lo.x),
                y - 0.1,
                lo.z + step(j) * (hi.z - lo.z),
            ));
        }
    }
    Ok(out)
}

/// Whether every target is visible from the floor point `p`.
fn sees_all(trace: &TraceMesh, p: DVec3, targets: &[DVec3]) -> bool {
    let scale = trace.bvh().error_scale();
    targets.iter().all(|&q| {
        let dir = (q - p).normalize();
        let origin = offset_ray_origin(p, DVec3::Y, dir, scale);
        !trace.any_hit(&Ray::new(origin, dir), 0.0, (q - origin).length())
    })
}
