//! `radiosity batch` (issue 17): light scenes by superposition against direct solves of the
//! dimmed scene, finishes against direct solves of the changed reflectance, calculation points,
//! resume after SIGKILL, shards and their merge, bad manifests naming the entry, a failing job
//! recorded while the others go on, and the CSV summary.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use radiosity::batch::light_scenes::{solve_unit, LightScenes};
use radiosity::batch::manifest::Finish;
use radiosity::batch::{Manifest, Scheme, Settings};
use radiosity::color::Rgb;
use radiosity::pipeline::{self, NoProgress, Solved};
use radiosity::scene::Scene;
use serde_json::Value;

use crate::common;

/// Intensity of the box's point light, W/sr per channel.
const LIGHT_I: [f64; 3] = [0.3, 0.2, 0.1];
/// Exitance of the two ceiling panels, W/m² per channel, and their areas (0.375 x 1 each).
const E_A: [f64; 3] = [1.0, 0.8, 0.6];
const E_B: [f64; 3] = [0.5, 0.6, 0.9];
const PANEL_AREA: f64 = 0.375;

/// The unit box [0,1]^3, walls facing in: the ceiling is three strips, panel `a` (group "a",
/// material lamp_a), a plain strip, panel `b` (group "b", lamp_b); an isotropic point light in
/// no group inside; three calculation points and a small floor grid. Convex and empty, so
/// every wall sees the light unoccluded and all of its power, `4 pi I`, lands on the walls.
fn box_json() -> String {
    format!(
        r#"{{"version": 1, "name": "box",
 "materials": {{
   "wall": {{"reflectance": [0.6, 0.5, 0.4]}},
   "floor": {{"reflectance": 0.3}},
   "lamp_a": {{"reflectance": 0.2, "emission": [{}, {}, {}]}},
   "lamp_b": {{"reflectance": [0.1, 0.3, 0.2], "emission": [{}, {}, {}]}}
 }},
 "surfaces": [
   {{"name": "floor", "material": "floor", "polygon": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]}},
   {{"name": "panel a", "material": "lamp_a", "group": "a", "polygon": [[0,0,1],[0,1,1],[0.375,1,1],[0.375,0,1]]}},
   {{"name": "ceiling", "material": "wall", "polygon": [[0.375,0,1],[0.375,1,1],[0.625,1,1],[0.625,0,1]]}},
   {{"name": "panel b", "material": "lamp_b", "group": "b", "polygon": [[0.625,0,1],[0.625,1,1],[1,1,1],[1,0,1]]}},
   {{"name": "south", "material": "wall", "polygon": [[0,0,0],[0,0,1],[1,0,1],[1,0,0]]}},
   {{"name": "north", "material": "wall", "polygon": [[0,1,0],[1,1,0],[1,1,1],[0,1,1]]}},
   {{"name": "west", "material": "wall", "polygon": [[0,0,0],[0,1,0],[0,1,1],[0,0,1]]}},
   {{"name": "east", "material": "wall", "polygon": [[1,0,0],[1,0,1],[1,1,1],[1,1,0]]}}
 ],
 "lights": [{{"position": [0.4, 0.55, 0.45], "intensity": [{}, {}, {}]}}],
 "calculations": [
   {{"name": "pts", "points": [
     {{"position": [0.5, 0.5, 0.001], "normal": [0, 0, 1]}},
     {{"position": [0.2, 0.7, 0.3], "normal": [0, 0, 1]}},
     {{"position": [0.9, 0.3, 0.6], "normal": [-1, 0, 0]}}]}},
   {{"name": "floor grid", "grid": {{"polygon": [[0.1,0.1,0.01],[0.9,0.1,0.01],[0.9,0.9,0.01],[0.1,0.9,0.01]], "spacing": 0.4}}}}
 ]
}}"#,
        E_A[0], E_A[1], E_A[2], E_B[0], E_B[1], E_B[2], LIGHT_I[0], LIGHT_I[1], LIGHT_I[2]
    )
}

/// Writes the box scene and `manifest` (a JSON text naming it `box.json`) into `dir`; returns
/// the manifest's path.
fn write_box_manifest(dir: &Path, name: &str, manifest: &str) -> PathBuf {
    common::write(dir, "box.json", &box_json());
    common::write(dir, name, manifest)
}

fn load_manifest(path: &Path) -> Manifest {
    Manifest::load(path).unwrap_or_else(|e| panic!("loading {}: {e}", path.display()))
}

/// Every finish's group solutions of scene 0, settings `k`, through the batch's own unit.
fn unit_scenes(manifest: &Manifest, k: usize) -> Vec<LightScenes> {
    let entry = &manifest.scenes[0];
    let finishes: Vec<&Finish> = entry.finishes.iter().collect();
    let mut out: Vec<Option<LightScenes>> = (0..finishes.len()).map(|_| None).collect();
    solve_unit(
        &entry.scene,
        &entry.settings[k],
        &finishes,
        &mut |i, r, _| {
            out[i] = Some(r.unwrap_or_else(|e| panic!("finish {i}: {e}")));
        },
    )
    .unwrap_or_else(|e| panic!("the unit's shared stages: {e}"));
    out.into_iter()
        .map(|x| x.expect("every finish was reported"))
        .collect()
}

fn material(scene: &Scene, name: &str) -> usize {
    scene
        .materials
        .iter()
        .position(|m| m.name == name)
        .unwrap_or_else(|| panic!("material {name}"))
}

/// The scene as the scheme dims it, built by hand: each emitting material and point light
/// scaled by the level of its group (the box's panel materials each belong to one group).
fn dimmed(scene: &Scene, scheme: &Scheme) -> Scene {
    let mut s = scene.clone();
    for (m, g) in [("lamp_a", "a"), ("lamp_b", "b")] {
        let k = material(&s, m);
        s.materials[k].emission *= scheme.level(Some(g));
    }
    for (i, l) in s.lights.iter_mut().enumerate() {
        l.intensity *= scheme.level(scene.groups.light(i));
    }
    s
}

fn direct_solve(scene: &Scene, settings: &Settings) -> Solved {
    common::solve(scene, &settings.solve_options())
}

/// `max_{i,c} |a_ic - b_ic| / max_{i,c} |b_ic|`.
fn rel_diff(a: &[Rgb], b: &[Rgb]) -> f64 {
    assert_eq!(a.len(), b.len(), "patch counts differ");
    let scale = b
        .iter()
        .flat_map(|v| v.iter().map(|x| x.abs()))
        .fold(0.0, f64::max);
    assert!(scale > 0.0, "all zero");
    a.iter()
        .zip(b)
        .flat_map(|(x, y)| (0..3).map(move |c| (x[c] - y[c]).abs()))
        .fold(0.0, f64::max)
        / scale
}

fn rgb_rel(a: Rgb, b: Rgb) -> f64 {
    (0..3).map(|c| (a[c] - b[c]).abs()).fold(0.0, f64::max) / b.max_channel()
}

fn scheme<'a>(manifest: &'a Manifest, name: &str) -> &'a Scheme {
    manifest.scenes[0]
        .schemes
        .iter()
        .find(|s| s.name == name)
        .unwrap_or_else(|| panic!("scheme {name}"))
}

/// The manifest of the library tests: LU, 384 patches, schemes with the ungrouped point light
/// at 0.7 and at 0, and all on; the plain finish and one that changes wall and floor.
const LIB_MANIFEST: &str = r#"{"version": 1, "name": "superposition",
 "defaults": {"max_edge": 0.125, "rays": 200, "solver": "lu", "calc_tolerance": 0.02},
 "scenes": [{"id": "box", "file": "box.json",
   "finishes": [{"name": "base"},
                {"name": "light", "materials": {"wall": 0.8, "floor": [0.2, 0.4, 0.6]}}],
   "schemes": [{"name": "mix", "levels": {"a": 0.5, "b": 2}, "others": 0.7},
               {"name": "dark", "levels": {"a": 0.5, "b": 2}, "others": 0},
               {"name": "all-on"}]}]}"#;

#[test]
fn a_scheme_is_the_direct_solve_of_the_dimmed_scene_to_rounding() {
    let dir = common::tempdir();
    let manifest = load_manifest(&write_box_manifest(dir.path(), "m.json", LIB_MANIFEST));
    let entry = &manifest.scenes[0];
    let settings = &entry.settings[0];
    assert_eq!(settings.solver.to_string(), "lu");
    let scenes = unit_scenes(&manifest, 0);
    let base = &scenes[0];
    let groups: Vec<Option<&str>> = base.groups.iter().map(|g| g.group.as_deref()).collect();
    assert_eq!(groups, [Some("a"), Some("b"), None]);
    let all_on = base.combine(scheme(&manifest, "all-on")).0;
    for name in ["mix", "dark"] {
        let s = scheme(&manifest, name);
        let (combined, _) = base.combine(s);
        let direct = direct_solve(&dimmed(&entry.scene, s), settings);
        let db = rel_diff(&combined.radiosity, &direct.radiosity);
        let dh = rel_diff(&combined.irradiance, &direct.irradiance);
        let input = rgb_rel(combined.energy.input(), direct.energy.input());
        // Independent truth for the input: the panels' exitance times area times level, and
        // all of the point light's 4 pi I (closed box) times its level.
        let truth = Rgb::from_fn(|c| {
            PANEL_AREA * (E_A[c] * 0.5 + E_B[c] * 2.0)
                + 4.0 * std::f64::consts::PI * LIGHT_I[c] * s.others
        });
        let input_truth = rgb_rel(combined.energy.input(), truth);
        // The scheme matters: far from all-on (a test of nothing otherwise).
        let moved = rel_diff(&combined.radiosity, &all_on.radiosity);
        println!(
            "scheme {name}: {} patches, radiosity rel diff {db:.3e}, irradiance {dh:.3e}, \
             input {input:.3e} (vs closed form {input_truth:.3e}), from all-on {moved:.3}",
            direct.radiosity.len()
        );
        assert!(db <= 1e-9, "{name}: radiosity differs by {db:e}");
        assert!(dh <= 1e-9, "{name}: irradiance differs by {dh:e}");
        assert!(input <= 1e-9, "{name}: input power differs by {input:e}");
        assert!(
            input_truth <= 1e-9,
            "{name}: input {:?} vs {truth:?}",
            combined.energy.input()
        );
        assert!(moved > 0.05, "{name}: only {moved} from all-on");
        assert_eq!(combined.mesh.patches.len(), 384);
    }
}

#[test]
fn a_finish_is_the_direct_solve_with_the_changed_reflectance() {
    let dir = common::tempdir();
    let manifest = load_manifest(&write_box_manifest(dir.path(), "m.json", LIB_MANIFEST));
    let entry = &manifest.scenes[0];
    let settings = &entry.settings[0];
    let scenes = unit_scenes(&manifest, 0);
    let all_on = scheme(&manifest, "all-on");
    let mix = scheme(&manifest, "mix");
    let mut changed = entry.scene.clone();
    let wall = material(&changed, "wall");
    let floor = material(&changed, "floor");
    changed.materials[wall].reflectance = Rgb::splat(0.8);
    changed.materials[floor].reflectance = Rgb::new(0.2, 0.4, 0.6);
    for s in [all_on, mix] {
        let (light, _) = scenes[1].combine(s);
        let (base, _) = scenes[0].combine(s);
        let direct = direct_solve(&dimmed(&changed, s), settings);
        let d = rel_diff(&light.radiosity, &direct.radiosity);
        let input = rgb_rel(light.energy.input(), direct.energy.input());
        let absorbed = rgb_rel(light.energy.absorbed, direct.energy.absorbed);
        let moved = rel_diff(&base.radiosity, &light.radiosity);
        println!(
            "finish light, scheme {}: radiosity rel diff {d:.3e}, input {input:.3e}, absorbed \
             {absorbed:.3e}; the finish moves B by {moved:.3}",
            s.name
        );
        assert!(d <= 1e-9, "{}: radiosity differs by {d:e}", s.name);
        assert!(
            input <= 1e-9 && absorbed <= 1e-9,
            "{}: energy differs",
            s.name
        );
        assert!(moved > 0.05, "the finish changed B by only {moved}");
        assert_eq!(light.reflectance[0], direct.reflectance[0]);
    }
}

#[test]
fn calculation_points_of_the_sum_agree_with_a_gather_of_the_direct_solve() {
    let dir = common::tempdir();
    let manifest = load_manifest(&write_box_manifest(dir.path(), "m.json", LIB_MANIFEST));
    let entry = &manifest.scenes[0];
    let settings = &entry.settings[0];
    let scenes = unit_scenes(&manifest, 0);
    let mut worst: f64 = 0.0;
    let mut points = 0;
    for name in ["all-on", "mix"] {
        let s = scheme(&manifest, name);
        let (_, calcs) = scenes[0].combine(s);
        let scene = dimmed(&entry.scene, s);
        let direct = direct_solve(&scene, settings);
        let truth =
            pipeline::calculation_stage(&scene, &direct, &settings.calc_options(), &NoProgress);
        assert_eq!(calcs.len(), 2);
        assert_eq!(truth.len(), 2);
        for (k, (c, t)) in calcs.iter().zip(&truth).enumerate() {
            assert_eq!(c.values.len(), t.values.len());
            assert!(!c.values.is_empty());
            for (i, (a, b)) in c.values.iter().zip(&t.values).enumerate() {
                for ch in 0..3 {
                    let (x, y) = (a.irradiance[ch], b.irradiance[ch]);
                    let sigma = a.std_error[ch].hypot(b.std_error[ch]);
                    assert!(y > 0.01 && x > 0.01, "{name} calc {k} point {i}: {x} {y}");
                    // The stated errors are small enough for the comparison to mean something.
                    assert!(
                        sigma < 0.05 * y,
                        "{name} calc {k} point {i}: sigma {sigma} of {y}"
                    );
                    assert!(
                        (x - y).abs() <= 4.0 * sigma + 1e-9,
                        "{name} calc {k} point {i} channel {ch}: sum {x} vs direct {y} \
                         (combined sigma {sigma})"
                    );
                    worst = worst.max((x - y).abs() / sigma.max(1e-300));
                }
                points += 1;
            }
        }
    }
    println!("{points} points: worst |sum - direct| = {worst:.2} combined standard errors");
}

// ---------------------------------------------------------------------------------------------
// The binary.

fn batch_cli(args: &[&str]) -> Output {
    let mut all = vec!["batch"];
    all.extend_from_slice(args);
    common::run_cli(&all)
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// `radiosity batch MANIFEST --out OUT --quiet EXTRA...`, asserting success.
fn run_ok(manifest: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![path_str(manifest), "--out", path_str(out), "--quiet"];
    args.extend_from_slice(extra);
    let o = batch_cli(&args);
    assert!(
        o.status.success(),
        "batch {manifest:?} {extra:?}: {:?}\nstdout: {}\nstderr: {}",
        o.status,
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The lines of a `summary.jsonl`, each without its `timings`.
fn summary_lines(out: &Path) -> Vec<Value> {
    let path = out.join("summary.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    text.lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}"));
            v.as_object_mut().expect("a JSON object").remove("timings");
            v
        })
        .collect()
}

fn assert_same_lines(a: &[Value], b: &[Value], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: line counts");
    for (k, (x, y)) in a.iter().zip(b).enumerate() {
        assert_eq!(x, y, "{what}: line {k} differs");
    }
}

/// Every path under `dir` (recursively), directories included.
fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                stack.push(p.clone());
            }
            out.push(p);
        }
    }
    out
}

/// Whether a path below `root` passes through a name starting with a dot.
fn hidden_below(root: &Path, p: &Path) -> bool {
    p.strip_prefix(root).is_ok_and(|r| {
        r.components()
            .any(|c| c.as_os_str().to_string_lossy().starts_with('.'))
    })
}

/// The paths under `out/jobs` whose name starts with a dot (the temporary job folders).
fn hidden_under(out: &Path) -> Vec<PathBuf> {
    let jobs = out.join("jobs");
    walk(&jobs)
        .into_iter()
        .filter(|p| hidden_below(&jobs, p))
        .collect()
}

/// The `job.json` files of complete job folders (none inside a hidden temporary folder).
fn complete_jobs(out: &Path) -> usize {
    let jobs = out.join("jobs");
    walk(&jobs)
        .iter()
        .filter(|p| p.file_name().is_some_and(|n| n == "job.json"))
        .filter(|p| !hidden_below(&jobs, p))
        .count()
}

/// 50 jobs: two settings (seeds, meshes) of 25 schemes each.
const RESUME_MANIFEST: &str = r#"{"version": 1, "name": "resume",
 "defaults": {"max_edge": 0.25, "rays": 128, "solver": "lu", "calc_tolerance": 0.02},
 "scenes": [{"id": "box", "file": "box.json",
   "settings": [{"name": "s1", "seed": 1}, {"name": "s2", "seed": 2, "max_edge": 0.2}],
   "schemes": {"product": {"a": [0, 0.25, 0.5, 0.75, 1], "b": [0, 0.5, 1, 1.5, 2]}}}]}"#;

#[test]
fn a_run_killed_midway_and_resumed_gives_the_same_summary() {
    let dir = common::tempdir();
    let manifest = write_box_manifest(dir.path(), "m.json", RESUME_MANIFEST);
    let (a, b) = (dir.path().join("A"), dir.path().join("B"));
    // A runs its two (scene, settings) units at once, each on its share of the threads; B one
    // after the other on all of them: the values must not depend on it either.
    let t = Instant::now();
    run_ok(&manifest, &a, &["--jobs", "2"]);
    let full = t.elapsed();
    let lines_a = summary_lines(&a);
    assert_eq!(lines_a.len(), 50);
    assert!(lines_a.iter().all(|l| l["status"] == "ok"));

    let mut child = Command::new(env!("CARGO_BIN_EXE_radiosity"))
        .args([
            "batch",
            path_str(&manifest),
            "--out",
            path_str(&b),
            "--quiet",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("starting the batch");
    let deadline = Instant::now() + Duration::from_secs(60);
    loop {
        if let Some(status) = child.try_wait().expect("polling the batch") {
            panic!("the batch ended ({status}) before 5 job folders were seen");
        }
        if complete_jobs(&b) >= 5 {
            break;
        }
        assert!(Instant::now() < deadline, "not 5 job folders after 60 s");
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().expect("SIGKILL");
    let status = child.wait().expect("reaping the batch");
    assert!(!status.success(), "killed: {status}");
    let done_at_kill = complete_jobs(&b);
    let temporaries = hidden_under(&b)
        .iter()
        .filter(|p| p.is_dir() && p.to_string_lossy().contains(".tmp-"))
        .count();
    assert!(
        (5..50).contains(&done_at_kill),
        "the kill was not mid-way: {done_at_kill} of 50 jobs complete"
    );
    // The killed run's summary holds the lines appended as jobs finished: each a complete
    // job's (a job's folder is in place before its line is appended).
    let live = std::fs::read_to_string(b.join("summary.jsonl")).unwrap_or_default();
    let live_lines: Vec<serde_json::Value> = live
        .lines()
        .map(|l| serde_json::from_str(l).expect("each live line is whole JSON"))
        .collect();
    assert!(
        live_lines.len() <= done_at_kill && live_lines.len() + 2 >= done_at_kill,
        "{} live summary lines for {done_at_kill} complete jobs",
        live_lines.len()
    );
    for l in &live_lines {
        assert_eq!(l["status"], "ok", "{l}");
    }

    let stdout = run_ok(&manifest, &b, &["--resume"]);
    let skipped: usize = stdout
        .split(" skipped as complete")
        .next()
        .and_then(|s| s.rsplit(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no skipped count in: {stdout}"));
    println!(
        "full run {full:?}; killed with {done_at_kill} of 50 jobs complete and {temporaries} \
         hidden temporary folder(s); the resume skipped {skipped}"
    );
    assert_eq!(skipped, done_at_kill, "stdout: {stdout}");
    let left = hidden_under(&b);
    assert!(
        left.is_empty(),
        "temporaries left after the resume: {left:?}"
    );
    assert_eq!(complete_jobs(&b), 50);
    assert_same_lines(&lines_a, &summary_lines(&b), "A vs killed-and-resumed B");
}

/// 12 jobs: two finishes by six schemes, 100 patches.
const SHARD_MANIFEST: &str = r#"{"version": 1, "name": "shards",
 "defaults": {"max_edge": 0.25, "rays": 128, "solver": "lu", "calc_tolerance": 0.02},
 "scenes": [{"id": "box", "file": "box.json",
   "finishes": [{"name": "base"}, {"name": "light", "materials": {"wall": 0.8}}],
   "schemes": {"product": {"a": [0, 1], "b": [0.5, 1, 2]}}}]}"#;

fn failure(o: &Output) -> String {
    assert!(
        !o.status.success(),
        "expected a failure; stdout: {}",
        String::from_utf8_lossy(&o.stdout)
    );
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn shards_merged_equal_the_whole_run_and_bad_merges_are_refused() {
    let dir = common::tempdir();
    let manifest = write_box_manifest(dir.path(), "m.json", SHARD_MANIFEST);
    let whole = dir.path().join("whole");
    run_ok(&manifest, &whole, &[]);
    let lines = summary_lines(&whole);
    assert_eq!(lines.len(), 12);
    let shards: Vec<PathBuf> = (1..=3).map(|i| dir.path().join(format!("d{i}"))).collect();
    for (i, d) in shards.iter().enumerate() {
        let spec = format!("{}/3", i + 1);
        let out = run_ok(&manifest, d, &["--shard", &spec]);
        assert!(out.contains(&format!("4 job(s) of shard {spec}")), "{out}");
        // Job k is shard k % 3 + 1's.
        let mine = summary_lines(d);
        let indices: Vec<u64> = mine.iter().map(|l| l["index"].as_u64().unwrap()).collect();
        let expected: Vec<u64> = (0..12).filter(|k| k % 3 == i as u64).collect();
        assert_eq!(indices, expected, "shard {spec}");
    }
    let m = dir.path().join("m");
    let merge = |dirs: &[&Path], out: &Path| {
        let mut args = vec!["merge"];
        args.extend(dirs.iter().map(|d| path_str(d)));
        args.extend(["--out", path_str(out)]);
        batch_cli(&args)
    };
    let (d1, d2, d3) = (
        shards[0].as_path(),
        shards[1].as_path(),
        shards[2].as_path(),
    );
    let o = merge(&[d3, d1, d2], &m);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_same_lines(&lines, &summary_lines(&m), "merged vs whole");
    let csv_whole = std::fs::read_to_string(whole.join("summary.csv")).unwrap();
    let csv_merged = std::fs::read_to_string(m.join("summary.csv")).unwrap();
    assert_eq!(csv_whole.lines().count(), csv_merged.lines().count());

    // Two of three shards.
    let out = dir.path().join("m2");
    let err = failure(&merge(&[d1, d2], &out));
    assert!(err.contains("3/3") && err.contains("missing"), "{err}");
    assert!(!out.join("summary.jsonl").exists());
    // A shard twice.
    let out = dir.path().join("m3");
    let err = failure(&merge(&[d1, d2, d2, d3], &out));
    assert!(err.contains("2/3") && err.contains(path_str(d2)), "{err}");
    assert!(!out.join("summary.jsonl").exists());
    // Shard 3/3 of another manifest (another name: another fingerprint).
    let other = common::write(
        dir.path(),
        "other.json",
        &SHARD_MANIFEST.replace("\"shards\"", "\"other\""),
    );
    let x = dir.path().join("x3");
    run_ok(&other, &x, &["--shard", "3/3"]);
    let out = dir.path().join("m4");
    let err = failure(&merge(&[d1, d2, &x], &out));
    assert!(
        err.contains("another manifest") && err.contains(path_str(&x)),
        "{err}"
    );
    assert!(!out.join("summary.jsonl").exists());
}

#[test]
fn bad_input_fails_naming_the_entry_before_any_job() {
    let dir = common::tempdir();
    common::write(dir.path(), "box.json", &box_json());
    let scene = r#""file": "box.json""#;
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "unknown scene file",
            r#"{"version": 1, "scenes": [{"file": "nope.json"}]}"#.into(),
            vec!["scenes[0]", "nope.json"],
        ),
        (
            "unknown group",
            format!(
                r#"{{"version": 1, "scenes": [{{{scene}, "schemes": [{{"name": "x", "levels": {{"c": 1}}}}]}}]}}"#
            ),
            vec!["schemes[0] `x`", "group `c`", "`a`, `b`"],
        ),
        (
            "unknown material",
            format!(
                r#"{{"version": 1, "scenes": [{{{scene}, "finishes": [{{"name": "f", "materials": {{"marble": 0.5}}}}]}}]}}"#
            ),
            vec!["finishes[0] `f`", "material `marble`", "`wall`"],
        ),
        (
            "reflectance 1",
            format!(
                r#"{{"version": 1, "scenes": [{{{scene}, "finishes": [{{"name": "f", "materials": {{"wall": 1.0}}}}]}}]}}"#
            ),
            vec!["finishes[0] `f`", "material `wall`", "reflectance 1"],
        ),
        (
            "scheme name twice",
            format!(
                r#"{{"version": 1, "scenes": [{{{scene}, "schemes": [{{"name": "x"}}, {{"name": "x", "others": 0}}]}}]}}"#
            ),
            vec!["schemes", "name `x` is used twice"],
        ),
        (
            "job twice",
            format!(
                r#"{{"version": 1, "scenes": [{{{scene}, "schemes": [{{"name": "x"}}, {{"name": "y", "others": 0}}], "jobs": [{{"scheme": "x"}}, {{"scheme": "y"}}, {{"scheme": "x"}}]}}]}}"#
            ),
            vec!["job `box/default/scene/x`", "duplicate job id"],
        ),
        (
            "no version",
            format!(r#"{{"scenes": [{{{scene}}}]}}"#),
            vec!["version", "needs"],
        ),
        (
            "typo in settings",
            format!(
                r#"{{"version": 1, "scenes": [{{{scene}, "settings": [{{"max_egde": 0.2}}]}}]}}"#
            ),
            vec!["settings[0]", "max_egde"],
        ),
    ];
    for (k, (what, text, needles)) in cases.iter().enumerate() {
        let m = common::write(dir.path(), &format!("bad{k}.json"), text);
        let out = dir.path().join(format!("out{k}"));
        let err = failure(&batch_cli(&[
            path_str(&m),
            "--out",
            path_str(&out),
            "--quiet",
        ]));
        assert!(err.contains(&format!("bad{k}.json")), "{what}: {err}");
        for n in needles {
            assert!(err.contains(n), "{what}: `{n}` not in: {err}");
        }
        assert!(!out.join("jobs").exists(), "{what}: jobs/ was created");
    }

    let good = common::write(
        dir.path(),
        "good.json",
        &format!(
            r#"{{"version": 1, "defaults": {{"max_edge": 0.5, "rays": 32, "solver": "lu"}}, "scenes": [{{{scene}}}]}}"#
        ),
    );
    let out = dir.path().join("shard-out");
    for spec in ["3/2", "0/0"] {
        let err = failure(&batch_cli(&[
            path_str(&good),
            "--out",
            path_str(&out),
            "--shard",
            spec,
        ]));
        assert!(err.contains(&format!("shard `{spec}`")), "{err}");
        assert!(!out.exists(), "--shard {spec}: the folder was created");
    }

    // --out holding another manifest's results.
    let used = dir.path().join("used");
    run_ok(&good, &used, &[]);
    let before = (
        std::fs::read_to_string(used.join("summary.jsonl")).unwrap(),
        std::fs::read_to_string(used.join("batch.json")).unwrap(),
    );
    let other = common::write(
        dir.path(),
        "other.json",
        &format!(
            r#"{{"version": 1, "name": "other", "defaults": {{"max_edge": 0.5, "rays": 32}}, "scenes": [{{{scene}}}]}}"#
        ),
    );
    let err = failure(&batch_cli(&[
        path_str(&other),
        "--out",
        path_str(&used),
        "--quiet",
    ]));
    assert!(
        err.contains("another manifest") && err.contains(path_str(&used)),
        "{err}"
    );
    assert_eq!(
        (
            std::fs::read_to_string(used.join("summary.jsonl")).unwrap(),
            std::fs::read_to_string(used.join("batch.json")).unwrap(),
        ),
        before,
        "the other manifest's run changed the folder"
    );
}

#[test]
fn a_failing_job_is_recorded_and_the_others_complete() {
    let dir = common::tempdir();
    let manifest = write_box_manifest(
        dir.path(),
        "m.json",
        r#"{"version": 1, "name": "one-fails",
 "defaults": {"max_edge": 0.25, "rays": 64, "solver": "lu", "calc_tolerance": 0.02},
 "scenes": [{"id": "good", "file": "box.json"},
            {"id": "bad", "file": "box.json", "settings": [{"name": "tiny", "max_edge": 1e-5}]}]}"#,
    );
    let out = dir.path().join("out");
    let o = batch_cli(&[path_str(&manifest), "--out", path_str(&out), "--quiet"]);
    let err = failure(&o);
    assert!(err.contains("1 of 2 job(s) failed"), "{err}");
    let lines = summary_lines(&out);
    assert_eq!(lines.len(), 2);
    let (good, bad) = (&lines[0], &lines[1]);
    assert_eq!(good["job"], "good/default/scene/all");
    assert_eq!(good["status"], "ok");
    assert!(good["error"].is_null());
    // 16 patches on each of the floor and the four walls at max_edge 0.25; the ceiling's
    // strips 0.375, 0.25, 0.375 wide take 2, 1 and 2 columns of 4.
    assert_eq!(good["patches"], 100);
    let avg = good["calculations"][0]["avg"].as_f64().expect("pts avg");
    assert!(avg > 0.1, "avg {avg}");
    let input: Vec<f64> = good["energy"]["input"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for c in 0..3 {
        let truth = PANEL_AREA * (E_A[c] + E_B[c]) + 4.0 * std::f64::consts::PI * LIGHT_I[c];
        assert!((input[c] / truth - 1.0).abs() < 1e-9, "input {input:?}");
    }
    let folder = out.join(good["folder"].as_str().unwrap());
    assert!(folder.join("box.report.json").is_file());
    assert!(folder.join("box.pts.csv").is_file());
    assert_eq!(bad["job"], "bad/tiny/scene/all");
    assert_eq!(bad["status"], "failed");
    let e = bad["error"].as_str().expect("an error text");
    println!("the failed job's error: {e}");
    assert!(e.contains("patches") && e.contains("budget"), "{e}");
}

/// Splits one CSV row (RFC 4180 quoting).
fn csv_row(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut field = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                field.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut field)),
            _ => field.push(c),
        }
    }
    out.push(field);
    out
}

#[test]
fn the_csv_summary_has_a_row_per_job_and_the_calculation_columns() {
    let dir = common::tempdir();
    let manifest = write_box_manifest(dir.path(), "m.json", SHARD_MANIFEST);
    let out = dir.path().join("out");
    run_ok(&manifest, &out, &[]);
    let lines = summary_lines(&out);
    let text = std::fs::read_to_string(out.join("summary.csv")).unwrap();
    let rows: Vec<Vec<String>> = text.lines().map(csv_row).collect();
    assert_eq!(rows.len(), 1 + lines.len(), "{text}");
    assert_eq!(lines.len(), 12);
    let header = &rows[0];
    let mut expected: Vec<String> = [
        "job",
        "scene",
        "settings",
        "finish",
        "scheme",
        "status",
        "patches",
        "residual",
        "relative_imbalance",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for c in ["pts", "floor grid"] {
        for q in ["avg", "min", "max", "u0"] {
            expected.push(format!("{c}.{q}"));
        }
    }
    expected.extend(["seconds".to_string(), "error".to_string()]);
    assert_eq!(header, &expected);
    let col: BTreeMap<&str, usize> = header
        .iter()
        .enumerate()
        .map(|(k, h)| (h.as_str(), k))
        .collect();
    for (row, line) in rows[1..].iter().zip(&lines) {
        assert_eq!(row.len(), header.len(), "{row:?}");
        assert_eq!(row[col["job"]], line["job"].as_str().unwrap());
        assert_eq!(row[col["scheme"]], line["scheme"].as_str().unwrap());
        assert_eq!(row[col["status"]], "ok");
        assert_eq!(row[col["patches"]], "100");
        for (k, c) in ["pts", "floor grid"].iter().enumerate() {
            let calc = &line["calculations"][k];
            assert_eq!(calc["name"], *c);
            for q in ["avg", "min", "max", "u0"] {
                let v: f64 = row[col[format!("{c}.{q}").as_str()]]
                    .parse()
                    .unwrap_or_else(|e| panic!("{c}.{q} in {row:?}: {e}"));
                assert_eq!(v, calc[q].as_f64().unwrap(), "{c}.{q} of {}", line["job"]);
            }
        }
        assert!(row[col["seconds"]].parse::<f64>().unwrap() > 0.0);
        assert!(row[col["error"]].is_empty());
    }
    // The grid (spacing 0.4 over a 0.8 square) has several points, its average between its
    // min and max.
    let grid = &lines[0]["calculations"][1];
    println!("floor grid: {grid}");
    assert!(grid["points"].as_u64().unwrap() > 1, "{grid}");
    let (min, avg, max) = (
        grid["min"].as_f64().unwrap(),
        grid["avg"].as_f64().unwrap(),
        grid["max"].as_f64().unwrap(),
    );
    assert!(0.0 < min && min <= avg && avg <= max, "{grid}");
}
