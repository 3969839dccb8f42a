//! The batch manifest: scenes and their variants, validated and expanded into jobs before any
//! job starts.
//!
//! A job is one (scene, settings, finish, scheme) combination with the id
//! `SCENE/SETTINGS/FINISH/SCHEME`. Jobs are numbered in manifest order (scenes in file order;
//! per scene settings, then finishes, then schemes, the last varying fastest; or the scene's
//! explicit `jobs` list in its order), and that order is the order of `summary.jsonl`.

use std::collections::{BTreeMap, BTreeSet, HashSet};
use std::path::{Path, PathBuf};

use serde::Deserialize;
use serde_json::Value;

use crate::color::Rgb;
use crate::export::ExportFormat;
use crate::form_factor::FormFactorKind;
use crate::scene::Scene;
use solvers::SolverKind;

/// The manifest format version this program reads.
pub const MANIFEST_VERSION: u64 = 1;
/// Most jobs one manifest may expand to.
pub const MAX_JOBS: usize = 1_000_000;
/// Longest name of a scene id, settings, finish or scheme (each is a folder name).
pub const MAX_NAME: usize = 96;
/// Largest dimming level (a factor on a group's sources; levels above 1 boost).
pub const MAX_LEVEL: f64 = 1e6;

/// Why a manifest cannot run; every variant names the manifest and the entry.
#[derive(Debug, thiserror::Error)]
pub enum ManifestError {
    #[error("{}: cannot read the manifest: {error}", path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}:{line}:{column}: {message}", path.display())]
    Syntax {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    #[error("{}: unsupported manifest version {found} (this program reads version 1)", path.display())]
    Version { path: PathBuf, found: u64 },
    #[error("{}: {entry}: {reason}", path.display())]
    Entry {
        path: PathBuf,
        entry: String,
        reason: String,
    },
    #[error("{}: {entry}: scene {}: {error}", path.display(), scene.display())]
    Scene {
        path: PathBuf,
        entry: String,
        scene: PathBuf,
        error: Box<crate::scene::SceneError>,
    },
}

/// Solve settings of one variant (manifest `settings[]`; every key optional, defaults those of
/// `radiosity solve`).
#[derive(Clone, Debug, PartialEq)]
pub struct Settings {
    pub name: String,
    pub max_edge: Option<f64>,
    pub form_factor: FormFactorKind,
    pub rays: usize,
    pub seed: u64,
    pub hemicube_res: usize,
    pub visibility_samples: usize,
    pub solver: SolverKind,
    pub tolerance: f64,
    pub max_iterations: usize,
    pub light_samples: u32,
    pub calc_tolerance: f64,
    pub calc_max_rays: u32,
    pub imprint: bool,
    pub export: Vec<ExportFormat>,
    /// Write `NAME.report.json` into the job folder.
    pub report: bool,
    /// Write the calculation outputs (`NAME.CALC.csv`, grid plans `NAME.CALC.png`).
    pub calculation_files: bool,
    /// Bytes F and the solver's working memory may take (manifest `memory_budget`); None:
    /// three quarters of the available memory, shared by the units run at once.
    pub memory_budget: Option<u64>,
}

impl Settings {
    /// The pipeline options these settings give.
    pub fn solve_options(&self) -> crate::pipeline::SolveOptions {
        use crate::pipeline::SolveOptions;
        let defaults = SolveOptions::default();
        SolveOptions {
            max_edge: self.max_edge,
            form_factor: crate::form_factor::FormFactorParams {
                kind: self.form_factor,
                rays_per_patch: self.rays,
                seed: self.seed,
                hemicube_res: self.hemicube_res,
                visibility_samples: self.visibility_samples,
                exact_emitters: true,
            },
            solver: self.solver,
            solver_options: solvers::SolverOptions {
                tolerance: self.tolerance,
                max_iterations: self.max_iterations,
                ..solvers::SolverOptions::default()
            },
            light_samples: self.light_samples,
            memory_budget: self.memory_budget,
            imprint: self.imprint.then(meshing::ImprintOptions::default),
            ..defaults
        }
    }

    /// The calculation options these settings give.
    pub fn calc_options(&self) -> crate::calc::CalcOptions {
        crate::calc::CalcOptions {
            tolerance: self.calc_tolerance,
            max_rays: self.calc_max_rays,
            seed: self.seed,
        }
    }
}

/// A reflectance set (manifest `finishes[]`): materials whose diffuse reflectance changes.
#[derive(Clone, Debug, PartialEq)]
pub struct Finish {
    pub name: String,
    /// (material index, new reflectance), validated in [0, 1) with `mirror + transmission`.
    pub reflectance: Vec<(usize, Rgb)>,
}

/// A lighting scheme (manifest `schemes`): a level per lighting group.
#[derive(Clone, Debug, PartialEq)]
pub struct Scheme {
    pub name: String,
    /// Level of each named group; groups not named take `others`.
    pub levels: BTreeMap<String, f64>,
    /// Level of every group not in `levels`, ungrouped sources included.
    pub others: f64,
}

impl Scheme {
    /// The level of a group (None: the ungrouped sources).
    pub fn level(&self, group: Option<&str>) -> f64 {
        group
            .and_then(|g| self.levels.get(g).copied())
            .unwrap_or(self.others)
    }
}

/// One scene of the manifest with its variants.
#[derive(Clone, Debug)]
pub struct SceneEntry {
    pub id: String,
    /// The scene file resolved against the manifest's folder.
    pub file: PathBuf,
    /// The scene file as the manifest writes it (summary lines carry this, so that they do
    /// not depend on where the manifest was run from).
    pub file_as_written: String,
    pub scene: Scene,
    pub settings: Vec<Settings>,
    pub finishes: Vec<Finish>,
    pub schemes: Vec<Scheme>,
    /// (settings, finish, scheme) indices of the jobs, in order.
    pub jobs: Vec<(usize, usize, usize)>,
}

/// One job: indices into the manifest.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Job {
    /// `SCENE/SETTINGS/FINISH/SCHEME`.
    pub id: String,
    /// Position in manifest order (0-based).
    pub index: usize,
    pub scene: usize,
    pub settings: usize,
    pub finish: usize,
    pub scheme: usize,
}

/// A validated manifest.
#[derive(Clone, Debug)]
pub struct Manifest {
    pub path: PathBuf,
    pub name: String,
    pub scenes: Vec<SceneEntry>,
    pub jobs: Vec<Job>,
    /// FNV-1a 64 of the manifest text and every scene file's bytes, in hex: results in an
    /// output folder belong to the manifest whose fingerprint they carry.
    pub fingerprint: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    version: Option<u64>,
    name: Option<String>,
    #[serde(default)]
    defaults: Option<Value>,
    scenes: Vec<SceneFile>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    id: Option<String>,
    file: String,
    #[serde(default)]
    settings: Option<Vec<Value>>,
    #[serde(default)]
    finishes: Option<Vec<FinishFile>>,
    #[serde(default)]
    schemes: Option<Value>,
    #[serde(default)]
    jobs: Option<Vec<JobFile>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SettingsFile {
    name: Option<String>,
    max_edge: Option<f64>,
    formfactor: Option<String>,
    rays: Option<usize>,
    seed: Option<u64>,
    hemicube_res: Option<usize>,
    visibility_samples: Option<usize>,
    solver: Option<String>,
    tolerance: Option<f64>,
    max_iterations: Option<usize>,
    light_samples: Option<u32>,
    calc_tolerance: Option<f64>,
    calc_max_rays: Option<u32>,
    imprint: Option<bool>,
    export: Option<Vec<String>>,
    outputs: Option<Vec<String>>,
    memory_budget: Option<u64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FinishFile {
    name: String,
    #[serde(default)]
    materials: BTreeMap<String, Channels>,
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Channels {
    Grey(f64),
    Rgb([f64; 3]),
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SchemeFile {
    name: String,
    #[serde(default)]
    levels: BTreeMap<String, f64>,
    others: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ProductFile {
    product: BTreeMap<String, Vec<f64>>,
    others: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct JobFile {
    settings: Option<String>,
    finish: Option<String>,
    scheme: Option<String>,
}

/// FNV-1a, 64 bits (stable across platforms and Rust versions, unlike `DefaultHasher`).
pub(crate) struct Fnv(u64);

impl Fnv {
    pub(crate) fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }

    pub(crate) fn write(&mut self, bytes: &[u8]) {
        for b in bytes {
            self.0 ^= u64::from(*b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }

    pub(crate) fn hex(&self) -> String {
        format!("{:016x}", self.0)
    }
}

/// Whether `name` may name a job part: 1..=[`MAX_NAME`] characters of `A-Z a-z 0-9 . _ - = , +`,
/// not starting with a dot.
pub fn valid_name(name: &str) -> bool {
    !name.is_empty()
        && name.len() <= MAX_NAME
        && !name.starts_with('.')
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "._-=,+".contains(c))
}

fn file_stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "scene".to_string(), |s| s.to_string_lossy().into_owned())
}

/// A level as a short decimal for product scheme names (`0.5`, `1`, `0.333`).
fn level_text(v: f64) -> String {
    let s = format!("{v:.6}");
    s.trim_end_matches('0').trim_end_matches('.').to_string()
}

impl Manifest {
    /// Reads and validates `path`: its syntax, every scene file (loaded in full), every name,
    /// group, material and level, and the job ids, before any job runs.
    ///
    /// # Errors
    /// [`ManifestError`] naming the manifest and the entry.
    pub fn load(path: &Path) -> Result<Manifest, ManifestError> {
        let text = std::fs::read_to_string(path).map_err(|error| ManifestError::Io {
            path: path.to_path_buf(),
            error,
        })?;
        Manifest::parse(&text, path)
    }

    /// [`Manifest::load`] of a text; scene files are resolved against `path`'s folder.
    ///
    /// # Errors
    /// As [`Manifest::load`].
    pub fn parse(text: &str, path: &Path) -> Result<Manifest, ManifestError> {
        let p = || path.to_path_buf();
        let entry_err = |entry: String, reason: String| ManifestError::Entry {
            path: p(),
            entry,
            reason,
        };
        let file: ManifestFile = serde_json::from_str(text).map_err(|e| ManifestError::Syntax {
            path: p(),
            line: e.line(),
            column: e.column(),
            message: e.to_string(),
        })?;
        match file.version {
            Some(MANIFEST_VERSION) => {}
            Some(found) => return Err(ManifestError::Version { path: p(), found }),
            None => {
                return Err(entry_err(
                    "version".into(),
                    format!("the manifest needs \"version\": {MANIFEST_VERSION}"),
                ))
            }
        }
        if file.scenes.is_empty() {
            return Err(entry_err("scenes".into(), "lists no scene".into()));
        }
        let defaults = match &file.defaults {
            Some(v) => settings_from(v, None, "defaults", &entry_err)?,
            None => Settings::default_named("default"),
        };
        let dir = path.parent().unwrap_or(Path::new(""));
        let mut fingerprint = Fnv::new();
        fingerprint.write(text.as_bytes());
        let mut scenes = Vec::with_capacity(file.scenes.len());
        let mut jobs = Vec::new();
        let mut ids = HashSet::new();
        for (k, s) in file.scenes.into_iter().enumerate() {
            let file_path = dir.join(&s.file);
            let id = s.id.clone().unwrap_or_else(|| file_stem(&file_path));
            let at = format!("scenes[{k}] `{id}`");
            if !valid_name(&id) {
                return Err(entry_err(
                    at,
                    "the id must be 1 to 96 characters of A-Z a-z 0-9 . _ - = , + (not starting with a dot); give \"id\"".into(),
                ));
            }
            if !ids.insert(id.clone()) {
                return Err(entry_err(at, format!("scene id `{id}` is used twice")));
            }
            let bytes = std::fs::read(&file_path).map_err(|error| ManifestError::Scene {
                path: p(),
                entry: at.clone(),
                scene: file_path.clone(),
                error: Box::new(crate::scene::SceneError::Io {
                    path: file_path.clone(),
                    error,
                }),
            })?;
            fingerprint.write(&bytes);
            let scene = crate::scene::load(&file_path).map_err(|error| ManifestError::Scene {
                path: p(),
                entry: at.clone(),
                scene: file_path.clone(),
                error: Box::new(error),
            })?;
            let written = s.file.clone();
            let mut entry = scene_entry(s, id, file_path, scene, &defaults, &at, &entry_err)?;
            entry.file_as_written = written;
            for &(a, b, c) in &entry.jobs {
                let job_id = format!(
                    "{}/{}/{}/{}",
                    entry.id, entry.settings[a].name, entry.finishes[b].name, entry.schemes[c].name
                );
                jobs.push(Job {
                    id: job_id,
                    index: jobs.len(),
                    scene: scenes.len(),
                    settings: a,
                    finish: b,
                    scheme: c,
                });
                if jobs.len() > MAX_JOBS {
                    return Err(entry_err(
                        at,
                        format!("the manifest expands to more than {MAX_JOBS} jobs"),
                    ));
                }
            }
            scenes.push(entry);
        }
        let mut seen = HashSet::with_capacity(jobs.len());
        for j in &jobs {
            if !seen.insert(j.id.as_str()) {
                return Err(entry_err(
                    format!("job `{}`", j.id),
                    "duplicate job id (the same settings, finish and scheme twice)".into(),
                ));
            }
        }
        Ok(Manifest {
            path: p(),
            name: file.name.unwrap_or_else(|| file_stem(path)),
            scenes,
            jobs,
            fingerprint: fingerprint.hex(),
        })
    }
}

impl Settings {
    /// `radiosity solve`'s defaults under `name`.
    pub fn default_named(name: &str) -> Settings {
        let ff = crate::form_factor::FormFactorParams::default();
        let so = solvers::SolverOptions::default();
        Settings {
            name: name.to_string(),
            max_edge: None,
            form_factor: ff.kind,
            rays: ff.rays_per_patch,
            seed: ff.seed,
            hemicube_res: ff.hemicube_res,
            visibility_samples: ff.visibility_samples,
            solver: SolverKind::default(),
            tolerance: so.tolerance,
            max_iterations: so.max_iterations,
            light_samples: crate::light::DEFAULT_LIGHT_SAMPLES,
            calc_tolerance: crate::calc::gather::DEFAULT_TOLERANCE,
            calc_max_rays: crate::calc::gather::DEFAULT_MAX_RAYS,
            imprint: true,
            export: Vec::new(),
            report: true,
            calculation_files: true,
            memory_budget: None,
        }
    }
}

type EntryErr<'a> = dyn Fn(String, String) -> ManifestError + 'a;

/// Settings from a JSON object over `base` (the manifest's `defaults`, or the built-in ones).
fn settings_from(
    v: &Value,
    base: Option<&Settings>,
    at: &str,
    err: &EntryErr<'_>,
) -> Result<Settings, ManifestError> {
    let f: SettingsFile =
        serde_json::from_value(v.clone()).map_err(|e| err(at.into(), e.to_string()))?;
    let mut s = base
        .cloned()
        .unwrap_or_else(|| Settings::default_named("default"));
    if let Some(n) = f.name {
        s.name = n;
    }
    let bad = |reason: String| err(at.to_string(), reason);
    if let Some(e) = f.max_edge {
        if !(e > 0.0 && e.is_finite()) {
            return Err(bad(format!(
                "max_edge must be a finite length > 0, got {e}"
            )));
        }
        s.max_edge = Some(e);
    }
    if let Some(m) = f.formfactor {
        s.form_factor = m
            .parse()
            .map_err(|e: String| bad(format!("formfactor: {e}")))?;
    }
    if let Some(r) = f.rays {
        if r == 0 {
            return Err(bad("rays must be at least 1".into()));
        }
        s.rays = r;
    }
    if let Some(seed) = f.seed {
        s.seed = seed;
    }
    if let Some(h) = f.hemicube_res {
        s.hemicube_res = h;
    }
    if let Some(v) = f.visibility_samples {
        if v == 0 {
            return Err(bad("visibility_samples must be at least 1".into()));
        }
        s.visibility_samples = v;
    }
    if let Some(name) = f.solver {
        s.solver = name
            .parse()
            .map_err(|e: solvers::UnknownSolver| bad(format!("solver: {e}")))?;
    }
    if let Some(t) = f.tolerance {
        if !(t > 0.0 && t < 1.0) {
            return Err(bad(format!("tolerance must lie in (0, 1), got {t}")));
        }
        s.tolerance = t;
    }
    if let Some(m) = f.max_iterations {
        if m == 0 {
            return Err(bad("max_iterations must be at least 1".into()));
        }
        s.max_iterations = m;
    }
    if let Some(l) = f.light_samples {
        if l == 0 {
            return Err(bad("light_samples must be at least 1".into()));
        }
        s.light_samples = l;
    }
    if let Some(t) = f.calc_tolerance {
        if !(t > 0.0 && t < 1.0) {
            return Err(bad(format!("calc_tolerance must lie in (0, 1), got {t}")));
        }
        s.calc_tolerance = t;
    }
    if let Some(r) = f.calc_max_rays {
        if r == 0 {
            return Err(bad("calc_max_rays must be at least 1".into()));
        }
        s.calc_max_rays = r;
    }
    if let Some(i) = f.imprint {
        s.imprint = i;
    }
    if let Some(list) = f.export {
        let mut out = Vec::new();
        for name in list {
            let format = ExportFormat::ALL
                .into_iter()
                .find(|f| f.name() == name)
                .ok_or_else(|| bad(format!("export `{name}` is not one of ply, gltf, glb")))?;
            if !out.contains(&format) {
                out.push(format);
            }
        }
        s.export = out;
    }
    if let Some(b) = f.memory_budget {
        if b == 0 {
            return Err(bad("memory_budget must be a number of bytes > 0".into()));
        }
        s.memory_budget = Some(b);
    }
    if let Some(list) = f.outputs {
        s.report = false;
        s.calculation_files = false;
        for name in list {
            match name.as_str() {
                "report" => s.report = true,
                "calculations" => s.calculation_files = true,
                _ => {
                    return Err(bad(format!(
                        "outputs `{name}` is not one of report, calculations"
                    )))
                }
            }
        }
    }
    if s.form_factor == FormFactorKind::Hemicube && (s.hemicube_res < 2 || s.hemicube_res % 2 != 0)
    {
        return Err(bad(format!(
            "hemicube_res must be an even number >= 2, got {}",
            s.hemicube_res
        )));
    }
    Ok(s)
}

/// Every lighting group of a scene (luminaires, point lights, emitting surfaces), sorted, and
/// whether some source is in no group.
pub fn scene_groups(scene: &Scene) -> (BTreeSet<String>, bool) {
    let mut groups = BTreeSet::new();
    let mut ungrouped = false;
    let mut add = |g: Option<&str>| match g {
        Some(g) => {
            groups.insert(g.to_string());
        }
        None => ungrouped = true,
    };
    for (i, _) in scene.lights.iter().enumerate() {
        add(scene.groups.light(i));
    }
    for l in &scene.luminaires {
        add(l.group.as_deref());
    }
    if scene.sun.as_ref().is_some_and(|s| s.is_lit())
        || scene.sky.as_ref().is_some_and(|s| s.is_lit())
    {
        add(None);
    }
    // Back sides of diffusing panes emit nothing (their fronts carry the group).
    for (i, s) in scene.surfaces.iter().enumerate() {
        if s.back_of.is_none() && scene.materials[s.material].emission.max_channel() > 0.0 {
            add(scene.groups.surface(i));
        }
    }
    (groups, ungrouped)
}

fn scene_entry(
    s: SceneFile,
    id: String,
    file: PathBuf,
    scene: Scene,
    defaults: &Settings,
    at: &str,
    err: &EntryErr<'_>,
) -> Result<SceneEntry, ManifestError> {
    // Settings.
    let settings = match &s.settings {
        None => vec![defaults.clone()],
        Some(list) if list.is_empty() => {
            return Err(err(format!("{at}: settings"), "is an empty list".into()))
        }
        Some(list) => {
            let mut out: Vec<Settings> = Vec::with_capacity(list.len());
            for (k, v) in list.iter().enumerate() {
                let here = format!("{at}: settings[{k}]");
                let mut set = settings_from(v, Some(defaults), &here, err)?;
                if v.get("name").is_none() {
                    if list.len() > 1 {
                        return Err(err(here, "needs a \"name\" (there are several)".into()));
                    }
                    set.name = defaults.name.clone();
                }
                out.push(set);
            }
            out
        }
    };
    check_names(
        settings.iter().map(|x| x.name.as_str()),
        &format!("{at}: settings"),
        err,
    )?;

    // Finishes.
    let finishes = match s.finishes {
        None => vec![Finish {
            name: "scene".into(),
            reflectance: Vec::new(),
        }],
        Some(list) if list.is_empty() => {
            return Err(err(format!("{at}: finishes"), "is an empty list".into()))
        }
        Some(list) => {
            let mut out = Vec::with_capacity(list.len());
            for (k, f) in list.into_iter().enumerate() {
                let here = format!("{at}: finishes[{k}] `{}`", f.name);
                let mut reflectance = Vec::new();
                for (m, value) in f.materials {
                    let Some(index) = scene.materials.iter().position(|x| x.name == m) else {
                        return Err(err(
                            here,
                            format!(
                                "material `{m}` is not in the scene (it has {})",
                                scene
                                    .materials
                                    .iter()
                                    .map(|x| format!("`{}`", x.name))
                                    .collect::<Vec<_>>()
                                    .join(", ")
                            ),
                        ));
                    };
                    let rho = match value {
                        Channels::Grey(v) => Rgb::splat(v),
                        Channels::Rgb(c) => Rgb::new(c[0], c[1], c[2]),
                    };
                    let optics = &scene.materials[index].optics;
                    for c in 0..3 {
                        if !(0.0..1.0).contains(&rho[c]) {
                            return Err(err(
                                here,
                                format!("material `{m}`: reflectance {} is outside [0, 1)", rho[c]),
                            ));
                        }
                        if rho[c] + optics.mirror[c] + optics.transmission[c] > 1.0 + 1e-12 {
                            return Err(err(
                                here,
                                format!(
                                    "material `{m}`: reflectance {} + mirror + transmission exceeds 1",
                                    rho[c]
                                ),
                            ));
                        }
                    }
                    reflectance.push((index, rho));
                }
                out.push(Finish {
                    name: f.name,
                    reflectance,
                });
            }
            out
        }
    };
    check_names(
        finishes.iter().map(|x| x.name.as_str()),
        &format!("{at}: finishes"),
        err,
    )?;

    // Schemes.
    let (groups, _) = scene_groups(&scene);
    let known = || {
        if groups.is_empty() {
            "the scene has no lighting groups".to_string()
        } else {
            format!(
                "its groups are {}",
                groups
                    .iter()
                    .map(|g| format!("`{g}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    };
    let check_level = |here: &str, what: &str, v: f64| {
        if !(0.0..=MAX_LEVEL).contains(&v) {
            Err(err(
                here.to_string(),
                format!("{what}: level {v} must be a number in [0, {MAX_LEVEL}]"),
            ))
        } else {
            Ok(())
        }
    };
    let schemes = match s.schemes {
        None => vec![Scheme {
            name: "all".into(),
            levels: BTreeMap::new(),
            others: 1.0,
        }],
        Some(Value::Array(list)) => {
            if list.is_empty() {
                return Err(err(format!("{at}: schemes"), "is an empty list".into()));
            }
            let mut out = Vec::with_capacity(list.len());
            for (k, v) in list.into_iter().enumerate() {
                let here = format!("{at}: schemes[{k}]");
                let f: SchemeFile =
                    serde_json::from_value(v).map_err(|e| err(here.clone(), e.to_string()))?;
                let here = format!("{here} `{}`", f.name);
                for (g, &v) in &f.levels {
                    if !groups.contains(g) {
                        return Err(err(
                            here,
                            format!("group `{g}` is not in the scene ({})", known()),
                        ));
                    }
                    check_level(&here, &format!("group `{g}`"), v)?;
                }
                let others = f.others.unwrap_or(1.0);
                check_level(&here, "others", others)?;
                out.push(Scheme {
                    name: f.name,
                    levels: f.levels,
                    others,
                });
            }
            out
        }
        Some(v @ Value::Object(_)) => {
            let here = format!("{at}: schemes");
            let f: ProductFile =
                serde_json::from_value(v).map_err(|e| err(here.clone(), format!("{e} (schemes is a list of schemes or {{\"product\": {{GROUP: [LEVELS]}}}})")))?;
            if f.product.is_empty() {
                return Err(err(here, "product names no group".into()));
            }
            let others = f.others.unwrap_or(1.0);
            check_level(&here, "others", others)?;
            let mut combos: Vec<Vec<(String, f64)>> = vec![Vec::new()];
            for (g, levels) in &f.product {
                if !groups.contains(g) {
                    return Err(err(
                        here,
                        format!("group `{g}` is not in the scene ({})", known()),
                    ));
                }
                if levels.is_empty() {
                    return Err(err(here, format!("group `{g}` has no levels")));
                }
                for &v in levels {
                    check_level(&here, &format!("group `{g}`"), v)?;
                }
                if combos.len().saturating_mul(levels.len()) > MAX_JOBS {
                    return Err(err(here, format!("the product exceeds {MAX_JOBS} schemes")));
                }
                combos = combos
                    .into_iter()
                    .flat_map(|c| {
                        levels.iter().map(move |&v| {
                            let mut c = c.clone();
                            c.push((g.clone(), v));
                            c
                        })
                    })
                    .collect();
            }
            combos
                .into_iter()
                .map(|c| {
                    let name = c
                        .iter()
                        .map(|(g, v)| {
                            let g: String = g
                                .chars()
                                .map(|ch| {
                                    if ch.is_ascii_alphanumeric() || "._-+".contains(ch) {
                                        ch
                                    } else {
                                        '_'
                                    }
                                })
                                .collect();
                            format!("{g}={}", level_text(*v))
                        })
                        .collect::<Vec<_>>()
                        .join(",");
                    Scheme {
                        name,
                        levels: c.into_iter().collect(),
                        others,
                    }
                })
                .collect()
        }
        Some(_) => {
            return Err(err(
                format!("{at}: schemes"),
                "must be a list of schemes or {\"product\": {GROUP: [LEVELS]}}".into(),
            ))
        }
    };
    check_names(
        schemes.iter().map(|x| x.name.as_str()),
        &format!("{at}: schemes"),
        err,
    )?;

    // Jobs: the product, or the explicit list.
    let jobs = match s.jobs {
        None => {
            let n = settings.len() * finishes.len() * schemes.len();
            if n > MAX_JOBS {
                return Err(err(
                    at.to_string(),
                    format!("expands to {n} jobs, more than {MAX_JOBS}"),
                ));
            }
            let mut out = Vec::with_capacity(n);
            for a in 0..settings.len() {
                for b in 0..finishes.len() {
                    for c in 0..schemes.len() {
                        out.push((a, b, c));
                    }
                }
            }
            out
        }
        Some(list) => {
            if list.is_empty() {
                return Err(err(format!("{at}: jobs"), "is an empty list".into()));
            }
            let find = |what: &str, name: &Option<String>, names: Vec<&str>, k: usize| match name {
                None if names.len() == 1 => Ok(0),
                None => Err(err(
                    format!("{at}: jobs[{k}]"),
                    format!("needs \"{what}\" (the scene has several)"),
                )),
                Some(n) => names.iter().position(|x| x == n).ok_or_else(|| {
                    err(
                        format!("{at}: jobs[{k}]"),
                        format!("{what} `{n}` is not defined for this scene"),
                    )
                }),
            };
            let mut out = Vec::with_capacity(list.len());
            for (k, j) in list.iter().enumerate() {
                out.push((
                    find(
                        "settings",
                        &j.settings,
                        settings.iter().map(|x| x.name.as_str()).collect(),
                        k,
                    )?,
                    find(
                        "finish",
                        &j.finish,
                        finishes.iter().map(|x| x.name.as_str()).collect(),
                        k,
                    )?,
                    find(
                        "scheme",
                        &j.scheme,
                        schemes.iter().map(|x| x.name.as_str()).collect(),
                        k,
                    )?,
                ));
            }
            out
        }
    };
    Ok(SceneEntry {
        id,
        file,
        file_as_written: String::new(),
        scene,
        settings,
        finishes,
        schemes,
        jobs,
    })
}

/// Each name valid and used once.
fn check_names<'a>(
    names: impl Iterator<Item = &'a str>,
    at: &str,
    err: &EntryErr<'_>,
) -> Result<(), ManifestError> {
    let mut seen = HashSet::new();
    for n in names {
        if !valid_name(n) {
            return Err(err(
                at.to_string(),
                format!("name `{n}` must be 1 to 96 characters of A-Z a-z 0-9 . _ - = , + (not starting with a dot)"),
            ));
        }
        if !seen.insert(n) {
            return Err(err(at.to_string(), format!("name `{n}` is used twice")));
        }
    }
    Ok(())
}

/// Which jobs shard `I/N` runs: every N-th, starting with job `I - 1` (1-based shards).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;

    fn from_str(s: &str) -> Result<Shard, String> {
        let bad = || format!("shard `{s}` must be I/N with 1 <= I <= N (e.g. 2/4)");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (index, count): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if count == 0 || index == 0 || index > count {
            return Err(bad());
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// The whole batch.
    pub const ALL: Shard = Shard { index: 1, count: 1 };

    /// Whether job number `k` (0-based, manifest order) is this shard's.
    pub fn holds(&self, k: usize) -> bool {
        k % self.count == self.index - 1
    }
}
