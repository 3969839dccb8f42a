//! Regenerates `data/reference/cornell_floor_20mm.json`: the path-traced reference radiosity
//! of every floor patch of the built-in Cornell box meshed at `max_edge` 20 mm
//! (see `radiosity::reference`).
//!
//! `cargo run --release --example cornell_reference -- [samples_per_patch] [seed]`

use std::time::Instant;

use anyhow::Context;
use radiosity::reference::surface_reference;

const MAX_EDGE: f64 = 20.0;
const CREASE_DEG: f64 = 30.0;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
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
