//! `radiosity bench --batch`: what factoring once and solving many buys in batch runs.
//!
//! 1. Lighting schemes of one room (`data/batch/room8.json`: 8 luminaires in 8 groups, a
//!    10,000-point work-plane grid; `--quick`: about 1,000 points and 100 schemes): the group
//!    solves once, then schemes combined (library only), and whole batch runs whose job
//!    folders hold the summary line only or the calculation files too; with one scheme checked
//!    against a direct solve of that scheme.
//! 2. Reflectance variants of the Cornell box (`data/cornell_box.obj`): one cold solve, then a
//!    batch of 100 finishes (`--quick`: 10) that computes F once.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use serde_json::{json, Value};

use radiosity::batch::light_scenes::{self, LightScenes};
use radiosity::batch::{self, Manifest, RunOptions, Settings, Shard};
use radiosity::calc::output::Stats;
use radiosity::pipeline::{self, NoProgress};

/// A small deterministic generator for the schemes' levels (SplitMix64).
struct Mix(u64);

impl Mix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    fn level(&mut self) -> f64 {
        [0.0, 0.25, 0.5, 0.75, 1.0][(self.next() % 5) as usize]
    }
}

fn temp_dir(name: &str) -> Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("radiosity-bench-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    Ok(dir)
}

fn data(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

/// The room scene with absolute luminaire paths and a work-plane grid at `spacing`, written
/// into `dir`.
fn room_scene(dir: &Path, spacing: f64) -> Result<PathBuf> {
    let source = data("data/batch/room8.json");
    let text = std::fs::read_to_string(&source)
        .with_context(|| format!("reading {}", source.display()))?;
    let mut v: Value = serde_json::from_str(&text)?;
    for l in v["luminaires"].as_array_mut().into_iter().flatten() {
        let file = l["file"].as_str().unwrap_or("").to_string();
        l["file"] = json!(source
            .parent()
            .unwrap_or(Path::new(""))
            .join(file)
            .display()
            .to_string());
    }
    v["calculations"][0]["grid"]["spacing"] = json!(spacing);
    let path = dir.join("room8.json");
    std::fs::write(&path, serde_json::to_string(&v)?)?;
    Ok(path)
}

/// Writes `text` to `path` as a manifest and runs all of it into `out` (emptied first).
fn run_manifest(path: &Path, text: &str, out: &Path) -> Result<batch::RunSummary> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    let manifest = Manifest::load(path)?;
    let _ = std::fs::remove_dir_all(out);
    Ok(batch::run(
        &manifest,
        &RunOptions {
            out: out.to_path_buf(),
            resume: false,
            shard: Shard::ALL,
            parallel: 1,
        },
        &batch::run::Silent,
    )?)
}

pub fn run(quick: bool) -> Result<()> {
    println!(
        "Batch runs on {} threads: factor once, solve once per lighting group, combine schemes\n",
        rayon::current_num_threads()
    );
    schemes(quick)?;
    println!();
    finishes(quick)
}

fn schemes(quick: bool) -> Result<()> {
    let (spacing, count) = if quick { (0.16, 100) } else { (0.05, 1000) };
    let dir = temp_dir("schemes")?;
    let scene_path = room_scene(&dir, spacing)?;
    let scene = radiosity::scene::load(&scene_path)?;
    let points: usize = scene.calculations.iter().map(|c| c.points.len()).sum();
    let mut settings = Settings::default_named("bench");
    settings.calc_tolerance = 0.01;
    let finish = batch::manifest::Finish {
        name: "scene".into(),
        reflectance: Vec::new(),
    };
    println!(
        "Lighting schemes: data/batch/room8.json (6 m x 6 m x 2.8 m, 8 downlights in 8 groups), \
         a {points}-point work-plane grid, calculation tolerance 1%, {count} schemes of random \
         levels in {{0, 0.25, 0.5, 0.75, 1}}\n"
    );
    let t = Instant::now();
    let mut found: Option<LightScenes> = None;
    let shared = light_scenes::solve_unit(&scene, &settings, &[&finish], &mut |_, r, _| {
        found = r.ok();
    })?;
    let group_total = t.elapsed().as_secs_f64();
    let scenes = found.context("the group solves failed")?;
    let solve: f64 = scenes.groups.iter().map(|g| g.solve_seconds).sum();
    let calc: f64 = scenes.groups.iter().map(|g| g.calc_seconds).sum();
    let mut mix = Mix(17);
    let groups: Vec<String> = scenes
        .groups
        .iter()
        .filter_map(|g| g.group.clone())
        .collect();
    let list: Vec<batch::Scheme> = (0..count)
        .map(|k| batch::Scheme {
            name: format!("s{k}"),
            levels: groups.iter().map(|g| (g.clone(), mix.level())).collect(),
            others: 1.0,
        })
        .collect();
    let t = Instant::now();
    let mut checksum = 0.0;
    for s in &list {
        let (solved, calcs) = scenes.combine(s);
        let stats = Stats::of_result(&scene.calculations[0], &calcs[0]);
        checksum += stats.avg + solved.radiosity[0][1];
    }
    let combine = t.elapsed().as_secs_f64();
    println!("| stage | seconds | per scheme (ms) | schemes/s |");
    println!("|---|---:|---:|---:|");
    println!(
        "| mesh + form factors ({} patches) | {:.2} | | |",
        scenes.groups[0].solved.mesh.patches.len(),
        shared.mesh + shared.form_factors
    );
    println!(
        "| 8 group solves: first shot + solve {solve:.2} s, {points} calculation points {calc:.2} s | {group_total:.2} | | |"
    );
    println!(
        "| {count} schemes combined (B, H, per-vertex values, points, statistics; library) | {combine:.3} | {:.3} | {:.0} |",
        1e3 * combine / count as f64,
        count as f64 / combine
    );

    // Whole batch runs: job folders with the summary line only, then with calculation files.
    for (label, outputs) in [
        ("summary line only", json!([])),
        ("CSV + plan PNG per job", json!(["calculations"])),
    ] {
        let schemes: Vec<Value> = list
            .iter()
            .map(|s| json!({"name": s.name, "levels": s.levels}))
            .collect();
        let manifest_text = serde_json::to_string(&json!({
            "version": 1,
            "name": "bench-schemes",
            "defaults": {"calc_tolerance": 0.01, "outputs": outputs},
            "scenes": [{"id": "room8", "file": scene_path.display().to_string(), "schemes": schemes}],
        }))?;
        let out = dir.join("out");
        let summary = run_manifest(&dir.join("manifest.json"), &manifest_text, &out)?;
        let after = summary.seconds - summary.shared_seconds;
        println!(
            "| batch run, {count} jobs, {label}: {:.2} s in all, shared work {:.2} s, after it | {after:.3} | {:.3} | {:.0} |",
            summary.seconds,
            summary.shared_seconds,
            1e3 * after / count as f64,
            count as f64 / after
        );
        let _ = std::fs::remove_dir_all(&out);
    }

    // One scheme against a direct solve of that scheme (luminaire multipliers scaled).
    let check = &list[1];
    let (combined, combined_calcs) = scenes.combine(check);
    let mut direct_scene = scene.clone();
    for l in &mut direct_scene.luminaires {
        l.factor *= check.level(l.group.as_deref());
    }
    let options = settings.solve_options();
    let direct = pipeline::solve_scene(&direct_scene, &options, &NoProgress)?;
    let direct_calcs = pipeline::calculation_stage(
        &direct_scene,
        &direct,
        &settings.calc_options(),
        &NoProgress,
    );
    let a = Stats::of_result(&scene.calculations[0], &combined_calcs[0]);
    let b = Stats::of_result(&scene.calculations[0], &direct_calcs[0]);
    let max_b = direct
        .radiosity
        .iter()
        .map(|x| x.max_channel())
        .fold(0.0, f64::max);
    let diff_b = combined
        .radiosity
        .iter()
        .zip(&direct.radiosity)
        .map(|(x, y)| (0..3).map(|c| (x[c] - y[c]).abs()).fold(0.0, f64::max))
        .fold(0.0, f64::max);
    println!(
        "\nCheck, scheme {} against a direct solve of it (luminaire multipliers scaled): \
         work-plane average {:.3} lx combined vs {:.3} lx direct, {:.1e} relative apart \
         ({:.1} of their combined standard errors {:.4} and {:.4} lx; each point stops \
         sampling at 1% of its own value, per group in the batch, for the whole scheme in the \
         direct solve); patch radiosity {:.1e} of the largest apart. Checksum {checksum:.6e}.",
        check.name,
        a.avg,
        b.avg,
        (a.avg - b.avg).abs() / b.avg.max(f64::MIN_POSITIVE),
        (a.avg - b.avg).abs()
            / a.avg_std_error
                .hypot(b.avg_std_error)
                .max(f64::MIN_POSITIVE),
        a.avg_std_error,
        b.avg_std_error,
        diff_b / max_b.max(f64::MIN_POSITIVE)
    );
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}

fn finishes(quick: bool) -> Result<()> {
    let count = if quick { 10 } else { 100 };
    let dir = temp_dir("finishes")?;
    let scene_path = data("data/cornell_box.obj");
    let scene = radiosity::scene::load(&scene_path)?;
    println!(
        "Reflectance variants: the Cornell box (data/cornell_box.obj), finishes of random \
         white, red and green reflectances ({count}; a fifth as many for LU, which factors each \
         anew), one scheme, summary lines only\n"
    );
    println!("| solver | patches | finishes | cold solve: mesh + F + solve (s) | warm solve, mean (s) | batch (s) | batch / (cold + finishes x warm) | F computed |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    let mut mix = Mix(5);
    // LU factors every finish anew (its reflectance is in the matrix): a fifth as many.
    for (solver, count) in [("gauss-seidel", count), ("lu", (count / 5).max(2))] {
        let mut settings = Settings::default_named("bench");
        settings.solver = solver.parse().map_err(anyhow::Error::msg)?;
        let options = settings.solve_options();
        let t = Instant::now();
        let cold = pipeline::solve_scene(&scene, &options, &NoProgress)?;
        let cold_s = t.elapsed().as_secs_f64();
        let finishes: Vec<Value> = (0..count)
            .map(|k| {
                let mut r = || 0.2 + 0.7 * (mix.next() % 1000) as f64 / 1000.0;
                json!({"name": format!("f{k}"), "materials": {
                    "white": r(), "red": [r(), 0.1, 0.1], "green": [0.1, r(), 0.1]}})
            })
            .collect();
        let manifest_text = serde_json::to_string(&json!({
            "version": 1,
            "name": "bench-finishes",
            "defaults": {"solver": solver, "outputs": []},
            "scenes": [{"id": "cornell", "file": scene_path.display().to_string(), "finishes": finishes}],
        }))?;
        let out = dir.join(format!("out-{solver}"));
        let summary = run_manifest(
            &dir.join(format!("manifest-{solver}.json")),
            &manifest_text,
            &out,
        )?;
        let lines = std::fs::read_to_string(out.join(batch::run::SUMMARY_JSONL))?;
        let warm: Vec<f64> = lines
            .lines()
            .filter_map(|l| serde_json::from_str::<Value>(l).ok())
            .filter_map(|l| l["timings"]["solve"].as_f64())
            .collect();
        let warm_mean = warm.iter().sum::<f64>() / warm.len().max(1) as f64;
        println!(
            "| {solver} | {} | {count} | {cold_s:.3} | {warm_mean:.4} | {:.2} | {:.2} | {} |",
            cold.mesh.patches.len(),
            summary.seconds,
            summary.seconds / (cold_s + count as f64 * warm_mean),
            summary.units
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
