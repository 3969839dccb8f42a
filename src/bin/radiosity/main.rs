//! The `radiosity` command line: a thin layer over [`radiosity::pipeline`].
//!
//! Exit codes: 0 done; 1 an error (bad input or option value, I/O, memory budget, a validation
//! FAIL), with a message on stderr; 2 a command line the argument parser refuses (clap: unknown
//! option, unparsable value); 3 (`solve`, `render`) the solver stopped before its tolerance
//! (iteration cap, stagnation): every output is written and holds the best answer it reached,
//! and stderr says how far it got and what to do; 130 / 143 ended by SIGINT / SIGTERM (its
//! temporary files removed, the outputs in place unchanged or all new: see
//! [`radiosity::export::output`]).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Args, CommandFactory, Parser, Subcommand};

use radiosity::export::{self, ExportFormat};
use radiosity::form_factor::{FormFactorKind, FormFactorParams};
use radiosity::pipeline::{self, Progress, SolveOptions};
use radiosity::render::{self, Accel, RenderMode, RenderOptions};
use radiosity::scene::{self, Scene};
use radiosity::solvers::{SolverKind, SolverOptions};

mod batch;
mod bench;
mod bench_batch;
mod bench_hierarchy;
mod bench_stages;
mod bench_sweep;
mod signals;

/// Finite-element radiosity: scene in, per-vertex radiosity out.
///
/// With no arguments, solves the built-in Cornell box and writes its outputs to out/.
#[derive(Parser, Debug)]
#[command(name = "radiosity", version, about, long_about = None, args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    /// Without a subcommand: `solve` with these arguments.
    #[command(flatten)]
    solve: SolveArgs,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Solve a scene (JSON scene file or OBJ; default: the built-in Cornell box).
    Solve(SolveArgs),
    /// Surface-to-surface view factors F_AB with closure and reciprocity checks.
    Viewfactors(ViewfactorArgs),
    /// Print benchmark tables: ray throughput, form-factor rows per second, solver speed against error.
    Bench(BenchArgs),
    /// Solve a scene and render it to NAME.png, NAME.pfm and NAME.exr (takes every option of
    /// solve too).
    Render(RenderArgs),
    /// Convergence study on analytic cases: error against patch count and time per method and
    /// solver, with fitted orders (see radiosity::study).
    Study(StudyArgs),
    /// Validation suites against published test cases with our own exact references:
    /// `validate cie171` (CIE 171:2006 electric-light cases 5.2-5.8); exits non-zero on a FAIL.
    Validate(ValidateArgs),
    /// Read photometric files (IES LM-63 .ies, EULUMDAT .ldt) and print what they hold: type,
    /// symmetry, angles, peak intensity, opening, and the integrated flux against the file's
    /// own lumens.
    Photometry(PhotometryArgs),
    /// Lighting-design batch runs from a manifest: many variants (lighting schemes, finishes,
    /// settings) of each scene, factored once; resumable, sharded, or on Slurm (`--slurm`);
    /// `batch merge DIR... --out M` merges shard folders.
    Batch(batch::BatchArgs),
    /// Write Haines' sphereflake benchmark scene (SPD "balls": 7381 spheres at level 4, three
    /// point lights) as a JSON scene file.
    Sphereflake(SphereflakeArgs),
}

#[derive(Args, Debug)]
struct SphereflakeArgs {
    /// Recursion level: (9^(level+1) - 1) / 8 spheres.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(0..=6))]
    level: u32,
    /// Write the scene here (default: standard output).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args, Debug, Clone)]
struct SolveArgs {
    /// Scene file (.json or .obj); omitted: the built-in Cornell box.
    scene: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Longest patch edge in scene units (overrides the scene's meshing.max_edge).
    #[arg(long, allow_negative_numbers = true)]
    max_edge: Option<f64>,
    #[command(flatten)]
    ff: FormFactorArgs,
    /// Solver: gauss-seidel, jacobi, lu, shooting, krylov (see radiosity::solvers' module docs);
    /// default gauss-seidel, and jacobi with --formfactor hierarchical (it applies the links
    /// without forming rows).
    #[arg(long)]
    solver: Option<SolverKind>,
    /// Stop at this true relative residual max_c ||E - (I - rho F) B|| / ||E|| (every solver;
    /// shooting stops on a rigorous bound of it).
    #[arg(long, default_value_t = 1e-6, allow_negative_numbers = true)]
    tolerance: f64,
    /// Iteration (sweep) cap for Jacobi, Gauss-Seidel and Krylov.
    #[arg(long, default_value_t = 10_000)]
    max_iterations: usize,
    /// Gauss-Seidel over-relaxation factor omega in (0, 2).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    omega: f64,
    /// Shooting: overshooting (Feda & Purgathofer 1992).
    #[arg(long)]
    overshoot: bool,
    /// Shooting on rows on demand: compute the true residual of the result (one more pass over
    /// every row, computed again); without it the residual reported is the rigorous bound
    /// shooting stopped on. With Monte Carlo factors it also shows their non-reciprocity: on
    /// rows on demand shooting solves the column form A_i F_ij / A_j, the residual is of the
    /// gathering form F_ij. (On a stored matrix the true residual is always computed.)
    #[arg(long)]
    true_residual: bool,
    /// Shooting on rows on demand: bytes of the cache of (sparse) form-factor rows, which keeps
    /// the rows shot most (0: three quarters of the budget left beside the solver).
    #[arg(long, default_value_t = 0)]
    row_cache: usize,
    /// Mesh surfaces as given: no cuts along contacts, hidden parts kept, no grading (for
    /// comparison; see the README's "Contacts").
    #[arg(long)]
    no_imprint: bool,
    /// Grading toward contact lines: elements next to a contact are refined down to
    /// max_edge / 2^LEVELS (0: cut, but no grading).
    #[arg(long, default_value_t = meshing::DEFAULT_GRADING_LEVELS,
          value_parser = clap::value_parser!(u32).range(0..=8))]
    grading_levels: u32,
    /// Grading: element size grows by this factor per layer away from a contact line, in
    /// (1, 4] (smaller: a wider band of fine elements).
    #[arg(long, default_value_t = meshing::DEFAULT_GRADING_RATIO, allow_negative_numbers = true)]
    grading_ratio: f64,
    /// Crease angle in degrees: per-vertex values are never averaged across sharper edges.
    #[arg(long, default_value_t = pipeline::DEFAULT_CREASE_DEG, allow_negative_numbers = true)]
    crease_deg: f64,
    /// Point lights' first shot: shadow rays per patch and light (penumbra noise ~ N^-1/2).
    #[arg(long, default_value_t = radiosity::light::DEFAULT_LIGHT_SAMPLES)]
    light_samples: u32,
    /// Calculation points: relative standard error each point's value is sampled to, in (0, 1).
    #[arg(long, default_value_t = radiosity::calc::gather::DEFAULT_TOLERANCE)]
    calc_tolerance: f64,
    /// Calculation points: cap on gather rays and on shadow rays per emitting surface, per point.
    #[arg(long, default_value_t = radiosity::calc::gather::DEFAULT_MAX_RAYS)]
    calc_max_rays: u32,
    /// Exports, comma-separated: ply, gltf, glb.
    #[arg(long, default_value = "ply", value_delimiter = ',')]
    export: Vec<ExportFormat>,
    /// Write PLY as ASCII instead of binary little-endian.
    #[arg(long)]
    ply_ascii: bool,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
}

/// Form-factor method options shared by `solve` and `viewfactors`.
#[derive(Args, Debug, Clone)]
struct FormFactorArgs {
    /// Form-factor method: montecarlo, hemicube, analytic (see radiosity::form_factor) or
    /// hierarchical (element quadtrees and error-priced links, see radiosity::hierarchy).
    #[arg(
        long = "formfactor",
        visible_alias = "method",
        default_value = "montecarlo",
        value_parser = parse_form_factor
    )]
    form_factor: FormFactorChoice,
    /// Hierarchical: each link's irradiance error relative to its receiver's, in (0, 1).
    #[arg(long, default_value_t = radiosity::hierarchy::DEFAULT_LINK_TOLERANCE)]
    link_tolerance: f64,
    /// Hierarchical: the smallest element area, scene units² (default: (diagonal / 256)²).
    #[arg(long, allow_negative_numbers = true)]
    min_area: Option<f64>,
    /// Monte Carlo rays per patch (standard error of each factor ~ N^-1/2).
    #[arg(long, default_value_t = 1024)]
    rays: usize,
    /// Seed of every random stream (results are the same bits for any thread count).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Hemicube resolution of the top face, pixels (even).
    #[arg(long, default_value_t = 256)]
    hemicube_res: usize,
    /// Analytic (and Monte Carlo's exact emitter entries): shadow rays per patch pair.
    #[arg(long, default_value_t = 16)]
    visibility_samples: usize,
    /// Monte Carlo: count rays toward emitters too, instead of exact emitter entries.
    #[arg(long)]
    pure_rays: bool,
    /// A sampling method's stored rows before the solve: closure (closed rows scaled to sum to
    /// one, exact entries kept), reciprocity (pairs combined by inverse-variance weights, then
    /// closure: reciprocal, less accurate on stratified rows) or off.
    #[arg(long, default_value = "closure")]
    reconcile: pipeline::Reconcile,
    /// Bytes the form-factor matrix, the solver's working memory and the render buffers may
    /// use, with an optional unit: 2G, 512M, 1.5GiB, 300000 (K/M/G/T are powers of 1024;
    /// default: 3/4 of available memory).
    #[arg(long, value_parser = parse_bytes)]
    memory_budget: Option<u64>,
    /// Store the form factors as a sparse (CSR) matrix, dropping entries below this value;
    /// no dense matrix is held (the report gives what was dropped).
    #[arg(long, allow_negative_numbers = true)]
    sparse_threshold: Option<f64>,
    /// How a stored matrix (dense or CSR) holds its entries: auto (f32 for montecarlo and hemicube,
    /// whose entry errors are far above f32's 6e-8 rounding; f64 for analytic), f32 or f64.
    #[arg(long, default_value = "auto", value_parser = parse_precision)]
    matrix_precision: MatrixPrecision,
    /// Patch budget: meshing refuses to make more (checked before allocating).
    #[arg(long, default_value_t = pipeline::DEFAULT_MAX_PATCHES)]
    max_patches: usize,
}

impl SolveArgs {
    /// `--solver`, else gauss-seidel (jacobi for the hierarchy, which has no stored rows).
    fn solver(&self) -> SolverKind {
        self.solver.unwrap_or(match self.ff.form_factor {
            FormFactorChoice::Hierarchical => SolverKind::Jacobi,
            FormFactorChoice::Rows(_) => SolverKind::GaussSeidel,
        })
    }
}

/// `--formfactor`: a method of rows, or the hierarchy.
#[derive(Clone, Copy, Debug, PartialEq)]
enum FormFactorChoice {
    Rows(FormFactorKind),
    Hierarchical,
}

fn parse_form_factor(s: &str) -> Result<FormFactorChoice, String> {
    if s.eq_ignore_ascii_case("hierarchical") {
        return Ok(FormFactorChoice::Hierarchical);
    }
    s.parse()
        .map(FormFactorChoice::Rows)
        .map_err(|e: String| e.replace(" or analytic)", ", analytic or hierarchical)"))
}

/// `--matrix-precision`: `None` for auto.
#[derive(Clone, Copy, Debug)]
struct MatrixPrecision(Option<radiosity::solvers::Precision>);

fn parse_precision(s: &str) -> Result<MatrixPrecision, String> {
    match s {
        "auto" => Ok(MatrixPrecision(None)),
        other => other
            .parse()
            .map(|p| MatrixPrecision(Some(p)))
            .map_err(|e: String| format!("{e}, or auto")),
    }
}

impl FormFactorArgs {
    fn params(&self) -> Result<FormFactorParams> {
        if self.rays == 0 {
            bail!("--rays must be at least 1");
        }
        if self.visibility_samples == 0 {
            bail!("--visibility-samples must be at least 1");
        }
        if !(self.link_tolerance > 0.0 && self.link_tolerance < 1.0) {
            bail!(
                "--link-tolerance must lie in (0, 1), got {}",
                self.link_tolerance
            );
        }
        if let Some(a) = self.min_area {
            if !(a > 0.0 && a.is_finite()) {
                bail!("--min-area must be a positive area in scene units², got {a}");
            }
        }
        Ok(FormFactorParams {
            kind: match self.form_factor {
                FormFactorChoice::Rows(kind) => kind,
                // The hierarchy reads the seed and visibility samples only.
                FormFactorChoice::Hierarchical => FormFactorKind::Analytic,
            },
            rays_per_patch: self.rays,
            seed: self.seed,
            hemicube_res: self.hemicube_res,
            visibility_samples: self.visibility_samples,
            exact_emitters: !self.pure_rays,
        })
    }

    /// The hierarchy's options when `--formfactor hierarchical`.
    fn hierarchy(&self) -> Option<radiosity::hierarchy::HierarchyOptions> {
        (self.form_factor == FormFactorChoice::Hierarchical).then_some(
            radiosity::hierarchy::HierarchyOptions {
                link_tolerance: self.link_tolerance,
                min_area: self.min_area,
            },
        )
    }
}

#[derive(Args, Debug)]
struct ViewfactorArgs {
    /// Scene file (.json or .obj).
    scene: PathBuf,
    /// Longest patch edge in scene units (default: the scene's, else no subdivision for the
    /// analytic method and a 25th of the scene's diagonal for the others).
    #[arg(long, allow_negative_numbers = true)]
    max_edge: Option<f64>,
    #[command(flatten)]
    ff: FormFactorArgs,
    /// Write the JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the matrix as CSV here.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args, Debug)]
struct BenchArgs {
    /// Smaller sizes, for a quick look.
    #[arg(long)]
    quick: bool,
    /// Only the contacts table (imprinting and grading against the floor next to the blocks).
    #[arg(long)]
    contacts: bool,
    /// Only the luminaires table (loading and first shot of 1 to 1000 luminaires).
    #[arg(long)]
    luminaires: bool,
    /// Only the batch tables (lighting schemes combined from group solves, reflectance
    /// variants on one F).
    #[arg(long)]
    batch: bool,
    /// Only the default job's stage table: where `cargo run --release`'s time goes.
    #[arg(long)]
    stages: bool,
    /// Only the Gauss-Seidel sweep table: one sweep over dense f64 and f32 storage against
    /// this machine's single-thread read bandwidth.
    #[arg(long)]
    sweeps: bool,
    /// Only the hierarchy table: uniform Monte Carlo, uniform analytic and hierarchical
    /// radiosity against the exact kernel of an area light, input meshes coarse to fine.
    #[arg(long)]
    hierarchy: bool,
}

#[derive(Args, Debug)]
struct StudyArgs {
    /// Cases: cube, sphere, parallel, perpendicular, occluded (default: all).
    cases: Vec<radiosity::study::CaseId>,
    /// Output directory for study.json, study.csv, study.md and the SVG plots.
    #[arg(long, default_value = "out/study")]
    out: PathBuf,
    /// The small grid (a few seconds; what the tests run).
    #[arg(long)]
    quick: bool,
    /// No per-run progress lines on stderr.
    #[arg(long, short)]
    quiet: bool,
}

#[derive(Args, Debug)]
struct PhotometryArgs {
    /// The files (.ies or .ldt).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Print JSON (one object per file, in an array) instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Args, Debug)]
struct ValidateArgs {
    /// The suite: cie171.
    suite: String,
    /// Output directory for SUITE.md, SUITE.csv and SUITE.json.
    #[arg(long, default_value = "out/validate")]
    out: PathBuf,
    /// Fewer reflectances in 5.8 (three of twelve).
    #[arg(long)]
    quick: bool,
}

#[derive(Args, Debug, Clone)]
struct RenderArgs {
    #[command(flatten)]
    solve: SolveArgs,
    #[command(flatten)]
    image: ImageArgs,
}

/// Image options of `render` (see radiosity::render's module doc).
#[derive(Args, Debug, Clone)]
struct ImageArgs {
    /// Render mode: patches (flat), gouraud (interpolated), gather (final gathering) or phong
    /// (gather with interpolated vertex normals).
    #[arg(long, default_value = "gather")]
    mode: RenderMode,
    /// Acceleration structure of the render's rays: bvh or grid (uniform grid, 3D-DDA).
    #[arg(long, default_value = "bvh")]
    accel: Accel,
    /// Image width in pixels (default: the scene camera's; alone, keeps its aspect ratio).
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels (default: the scene camera's; alone, keeps its aspect ratio).
    #[arg(long)]
    height: Option<u32>,
    /// Samples per pixel (1: the pixel centre; more: jittered strata).
    #[arg(long, default_value_t = 1)]
    spp: u32,
    /// gather: cosine-weighted hemisphere rays per sample (indirect noise ~ N^-1/2).
    #[arg(long, default_value_t = 64)]
    gather_rays: u32,
    /// gather: shadow rays per emitting surface and sample, spread over its patches by their
    /// exact factors (penumbra noise ~ N^-1/2; exact off the penumbrae).
    #[arg(long, default_value_t = 16)]
    shadow_rays: u32,
    /// Exposure k (display value = k * radiance); default: automatic, the 95th percentile of
    /// pixel luminance maps to 0.9.
    #[arg(long, allow_negative_numbers = true)]
    exposure: Option<f64>,
    /// Also time primary and shadow rays per second with the BVH and with the grid.
    #[arg(long)]
    ray_bench: bool,
    /// Also write NAME.false_color.png: log luminance on a blue-to-red scale with a legend.
    #[arg(long)]
    false_color: bool,
    /// A specular sphere "x,y,z,radius,mirror,transmission[,ior]" seen by the camera (not by
    /// the radiosity pass; see radiosity::render::whitted); repeatable.
    #[arg(long = "sphere", value_parser = parse_sphere)]
    spheres: Vec<render::SpecularSphere>,
    /// A mirror sphereflake "x,y,z,radius,level,mirror" standing on +y (7381 spheres at level 4).
    #[arg(long, value_parser = parse_sphereflake)]
    sphereflake: Option<Flake>,
    /// Ray-tree depth: specular bounces along a path.
    #[arg(long, default_value_t = render::whitted::MAX_DEPTH)]
    max_depth: u32,
    /// Ray-tree weight cutoff: a branch whose product of coefficients falls below it stops.
    #[arg(long, default_value_t = render::whitted::MIN_WEIGHT, allow_negative_numbers = true)]
    min_weight: f64,
    /// Highlight lobe of point lights on materials with `specular`: blinn or phong.
    #[arg(long, default_value = "blinn")]
    highlight: render::Highlight,
}

/// Parses "x,y,z,radius,mirror,transmission[,ior]".
fn parse_sphere(s: &str) -> std::result::Result<render::SpecularSphere, String> {
    let v = parse_numbers(s)?;
    if !(6..=7).contains(&v.len()) {
        return Err(format!(
            "expected x,y,z,radius,mirror,transmission[,ior], got {} numbers",
            v.len()
        ));
    }
    let sphere = render::SpecularSphere::new(
        render::Sphere {
            center: glam::DVec3::new(v[0], v[1], v[2]),
            radius: v[3],
        },
        v[4],
        v[5],
        v.get(6).copied().unwrap_or(radiosity::scene::DEFAULT_IOR),
    );
    sphere.check(0).map_err(|e| e.to_string())?;
    Ok(sphere)
}

/// The spheres of a `--sphereflake`.
#[derive(Clone, Debug)]
struct Flake(Vec<render::SpecularSphere>);

/// Parses "x,y,z,radius,level,mirror" into the sphereflake's spheres.
fn parse_sphereflake(s: &str) -> std::result::Result<Flake, String> {
    let v = parse_numbers(s)?;
    if v.len() != 6 || !(0.0..=6.0).contains(&v[4]) || v[4].fract() != 0.0 {
        return Err("expected x,y,z,radius,level,mirror with level an integer in 0..=6".into());
    }
    let flake = render::sphereflake(
        glam::DVec3::new(v[0], v[1], v[2]),
        v[3],
        glam::DVec3::Y,
        v[4] as u32,
    );
    flake
        .into_iter()
        .enumerate()
        .map(|(i, sphere)| {
            let s = render::SpecularSphere::new(sphere, v[5], 0.0, radiosity::scene::DEFAULT_IOR);
            s.check(i).map(|()| s).map_err(|e| e.to_string())
        })
        .collect::<std::result::Result<_, _>>()
        .map(Flake)
}

/// A byte count with an optional binary unit: `300000`, `64K`, `512M`, `2G`, `1.5GiB`, `1T`
/// (K/M/G/T and KiB/MiB/GiB/TiB and KB/MB/GB/TB all mean powers of 1024; `B` alone is bytes).
fn parse_bytes(s: &str) -> std::result::Result<u64, String> {
    let t = s.trim();
    let split = t
        .find(|c: char| !(c.is_ascii_digit() || c == '.'))
        .unwrap_or(t.len());
    let (number, unit) = t.split_at(split);
    let value: f64 = number
        .parse()
        .map_err(|_| format!("'{s}' is not a byte count (e.g. 2G, 512M, 300000)"))?;
    let power = match unit.trim().to_ascii_uppercase().as_str() {
        "" | "B" => 0,
        "K" | "KB" | "KIB" => 1,
        "M" | "MB" | "MIB" => 2,
        "G" | "GB" | "GIB" => 3,
        "T" | "TB" | "TIB" => 4,
        other => return Err(format!("'{s}': unknown unit '{other}' (use K, M, G or T)")),
    };
    let bytes = value * 1024f64.powi(power);
    if !(bytes >= 1.0 && bytes < u64::MAX as f64) {
        return Err(format!("'{s}' is not a byte count of at least 1 byte"));
    }
    Ok(bytes.floor() as u64)
}

fn parse_numbers(s: &str) -> std::result::Result<Vec<f64>, String> {
    s.split(',')
        .map(|x| {
            x.trim()
                .parse::<f64>()
                .map_err(|_| format!("`{x}` is not a number"))
        })
        .collect()
}

impl ImageArgs {
    /// What `solve` writes by default: a Gouraud image at the scene camera's size.
    fn solve_default() -> ImageArgs {
        ImageArgs {
            mode: RenderMode::Gouraud,
            accel: Accel::Bvh,
            width: None,
            height: None,
            spp: 1,
            gather_rays: 64,
            shadow_rays: 16,
            exposure: None,
            ray_bench: false,
            false_color: false,
            spheres: Vec::new(),
            sphereflake: None,
            max_depth: render::whitted::MAX_DEPTH,
            min_weight: render::whitted::MIN_WEIGHT,
            highlight: render::Highlight::Blinn,
        }
    }

    fn options(&self, seed: u64) -> Result<RenderOptions> {
        if let Some(k) = self.exposure {
            if !(k.is_finite() && k > 0.0) {
                bail!("--exposure must be a positive number, got {k}");
            }
        }
        let options = RenderOptions {
            mode: self.mode,
            accel: self.accel,
            spp: self.spp,
            gather_rays: self.gather_rays,
            shadow_rays: self.shadow_rays,
            seed,
            highlight: self.highlight,
        };
        options.check()?;
        if !(0.0..1.0).contains(&self.min_weight) {
            bail!("--min-weight must lie in [0, 1), got {}", self.min_weight);
        }
        for (v, what) in [(self.width, "--width"), (self.height, "--height")] {
            if let Some(v) = v {
                if v == 0 || v > radiosity::scene::MAX_IMAGE_SIDE {
                    bail!(
                        "{what} must be within 1..={}, got {v}",
                        radiosity::scene::MAX_IMAGE_SIDE
                    );
                }
            }
        }
        Ok(options)
    }
}

/// The exit code of a run whose solver stopped before its tolerance (outputs written).
const EXIT_NOT_CONVERGED: u8 = 3;

/// How a command that did its work ended.
enum Outcome {
    /// Done: exit 0.
    Done,
    /// The solver stopped before its tolerance; the outputs hold its best answer. The message
    /// says how far it got: exit [`EXIT_NOT_CONVERGED`].
    NotConverged(String),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = signals::install() {
        eprintln!("warning: no SIGINT/SIGTERM handler ({e}): an interrupted run may leave temporary files, which the next run removes");
    }
    let done = |r: Result<()>| r.map(|()| Outcome::Done);
    let result = match cli.command {
        None => mistyped_subcommand(cli.solve.scene.as_deref())
            .and_then(|()| run_solve(&cli.solve, &ImageArgs::solve_default())),
        Some(Command::Solve(args)) => run_solve(&args, &ImageArgs::solve_default()),
        Some(Command::Render(args)) => run_solve(&args.solve, &args.image),
        Some(Command::Viewfactors(args)) => done(run_viewfactors(&args)),
        Some(Command::Bench(args)) => done(if args.contacts {
            bench::contacts(args.quick)
        } else if args.luminaires {
            bench::luminaires(args.quick)
        } else if args.batch {
            bench_batch::run(args.quick)
        } else if args.stages {
            bench_stages::run(args.quick)
        } else if args.sweeps {
            bench_sweep::run(args.quick);
            Ok(())
        } else if args.hierarchy {
            bench_hierarchy::run(args.quick)
        } else {
            bench::run(args.quick)
        }),
        Some(Command::Study(args)) => done(run_study(&args)),
        Some(Command::Validate(args)) => done(run_validate(&args)),
        Some(Command::Photometry(args)) => done(run_photometry(&args)),
        Some(Command::Sphereflake(args)) => done(run_sphereflake(&args)),
        Some(Command::Batch(args)) => batch::run_batch(&args).map(|o| match o {
            batch::BatchOutcome::Done => Outcome::Done,
            batch::BatchOutcome::NotConverged(m) => Outcome::NotConverged(m),
        }),
    };
    match result {
        Ok(Outcome::Done) => ExitCode::SUCCESS,
        Ok(Outcome::NotConverged(message)) => {
            eprintln!("{message}");
            ExitCode::from(EXIT_NOT_CONVERGED)
        }
        Err(e) => {
            // An output refused because a signal is ending the run: the signal's thread
            // exits with its own code (130 / 143) and says so; this thread must not race it.
            signals::await_exit_if_interrupted();
            eprintln!("error: {}", error_text(&e));
            ExitCode::FAILURE
        }
    }
}

/// What stderr says when the solver stopped before its tolerance: how far it got (the residual
/// reached against the tolerance, the iterations against the cap), the solver's own notes
/// (why it stopped), that the outputs hold this answer, and what to do.
fn not_converged_message(args: &SolveArgs, solution: &radiosity::solvers::Solution) -> String {
    let solver = args.solver();
    let iterative = matches!(
        solver,
        SolverKind::Jacobi | SolverKind::GaussSeidel | SolverKind::Krylov
    );
    let at_cap = iterative && solution.iterations >= args.max_iterations;
    let mut text = format!(
        "not converged: {} stopped after {} {}{} at {} {:.3e}, above the tolerance {:.1e}",
        solver,
        solution.iterations,
        if solver == SolverKind::Shooting {
            "shots"
        } else {
            "iterations"
        },
        if iterative {
            format!(" of at most {} (--max-iterations)", args.max_iterations)
        } else {
            String::new()
        },
        solution.residual_measure.label(),
        solution.residual,
        args.tolerance
    );
    for note in &solution.notes {
        text.push_str(&format!("\n  solver note: {note}"));
    }
    text.push_str("\n  every output is written and holds this best answer; to converge, ");
    text.push_str(if at_cap {
        "raise --max-iterations"
    } else if iterative {
        "loosen --tolerance (the residual stopped decreasing)"
    } else {
        "use another solver"
    });
    text.push_str(", or use --solver lu (direct, no iteration cap) or --solver krylov");
    text
}

/// The error and its causes joined by ": ", each said once: a library error that already
/// quotes its source (so that it reads whole on its own) is not followed by that source again.
fn error_text(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut last = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !last.is_empty() && last.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
        last = text;
    }
    out
}

/// A scene argument that names no file, has no extension and is within two edits of a
/// subcommand (`radiosity rendr`) is a typo of that subcommand, not a scene.
fn mistyped_subcommand(scene: Option<&Path>) -> Result<()> {
    let Some(name) = scene.filter(|p| p.extension().is_none() && !p.exists()) else {
        return Ok(());
    };
    let name = name.to_string_lossy();
    let nearest = Cli::command()
        .get_subcommands()
        .map(|c| c.get_name().to_string())
        .map(|c| (edit_distance(&name, &c), c))
        .min();
    match nearest {
        Some((d, c)) if d <= 2 => bail!(
            "'{name}' is neither a scene file nor a subcommand; did you mean `radiosity {c}`?"
        ),
        _ => Ok(()),
    }
}

/// Levenshtein distance between two short strings (insertions, deletions, substitutions).
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != *cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

/// Progress bars on stderr (hidden with --quiet, or when stderr is not a terminal).
struct Bars {
    quiet: bool,
    bar: std::sync::Mutex<Option<indicatif::ProgressBar>>,
}

impl Progress for Bars {
    fn begin(&self, stage: &str, total: u64) {
        if self.quiet {
            return;
        }
        let bar = indicatif::ProgressBar::new(total);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg:>28} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .expect("the template is valid")
            .progress_chars("=> "),
        );
        bar.set_message(stage.to_string());
        *self.bar.lock().unwrap_or_else(|e| e.into_inner()) = Some(bar);
    }

    fn update(&self, done: u64) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            b.set_position(done);
        }
    }

    fn end(&self) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
            b.finish_and_clear();
        }
    }
}

/// Loads the scene (the built-in Cornell box without a path) and prints its warnings on
/// stderr (also with --quiet, which silences progress only; the report keeps them too).
fn load_scene(path: Option<&Path>) -> Result<Scene> {
    let scene = match path {
        None => scene::cornell_box(),
        // Scene errors name the file (and line, surface) themselves.
        Some(p) => scene::load(p)?,
    };
    for w in &scene.warnings {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

fn run_solve(args: &SolveArgs, image: &ImageArgs) -> Result<Outcome> {
    let render_options = image.options(args.ff.seed)?;
    let t_all = Instant::now();
    let t = Instant::now();
    let mut scene = load_scene(args.scene.as_deref())?;
    let load_s = t.elapsed().as_secs_f64();
    if !(args.tolerance > 0.0 && args.tolerance < 1.0) {
        bail!(
            "--tolerance must be a relative residual in (0, 1), got {}",
            args.tolerance
        );
    }
    if !(args.omega > 0.0 && args.omega < 2.0) {
        bail!("--omega must lie in (0, 2), got {}", args.omega);
    }
    let options = SolveOptions {
        max_edge: args.max_edge,
        max_patches: args.ff.max_patches,
        crease_angle_deg: args.crease_deg,
        form_factor: args.ff.params()?,
        solver: args.solver(),
        solver_options: SolverOptions {
            tolerance: args.tolerance,
            max_iterations: args.max_iterations,
            omega: args.omega,
            overshoot: args.overshoot,
            cache_bytes: args.row_cache,
            true_residual: args.true_residual,
            ..SolverOptions::default()
        },
        memory_budget: args.ff.memory_budget,
        sparse_threshold: args.ff.sparse_threshold,
        matrix_precision: args.ff.matrix_precision.0,
        light_samples: args.light_samples,
        reconcile: args.ff.reconcile,
        imprint: (!args.no_imprint).then_some(meshing::ImprintOptions {
            grading_levels: args.grading_levels,
            grading_ratio: args.grading_ratio,
            ..meshing::ImprintOptions::default()
        }),
        hierarchy: args.ff.hierarchy(),
    };
    if args.light_samples == 0 {
        bail!("--light-samples must be at least 1");
    }
    if !(args.grading_ratio > 1.0 && args.grading_ratio <= 4.0) {
        bail!(
            "--grading-ratio must lie in (1, 4], got {}",
            args.grading_ratio
        );
    }
    if !(args.calc_tolerance > 0.0 && args.calc_tolerance < 1.0) {
        bail!(
            "--calc-tolerance must be a relative error in (0, 1), got {}",
            args.calc_tolerance
        );
    }
    if args.calc_max_rays == 0 {
        bail!("--calc-max-rays must be at least 1");
    }
    if let Some(t) = options.sparse_threshold {
        if !(t >= 0.0 && t.is_finite()) {
            bail!("--sparse-threshold must be a finite number >= 0, got {t}");
        }
    }
    // The render's buffers are checked against the budget before any work starts.
    let (width, height) = render::image_size(&scene, image.width, image.height);
    render::check_memory(width, height, pipeline::memory_budget(&options))?;
    let stem = sanitize(&scene.name);
    prepare_out(args, image, &stem)?;
    let bars = Bars {
        quiet: args.quiet,
        bar: Default::default(),
    };
    let solved = pipeline::solve_scene(&scene, &options, &bars)
        .with_context(|| format!("solving scene '{}'", scene.name))?;
    for w in pipeline::lint(&scene, &solved) {
        eprintln!("warning: {w}");
        scene.warnings.push(w);
    }
    let calc_options = radiosity::calc::CalcOptions {
        tolerance: args.calc_tolerance,
        max_rays: args.calc_max_rays,
        seed: args.ff.seed,
    };
    let calculations = pipeline::calculation_stage(&scene, &solved, &calc_options, &bars);
    // The images are made in memory first, so that every output is written in one short step
    // at the end (and the solve's timings do not include the render's).
    let t = Instant::now();
    let rendered = run_render(&stem, &scene, &solved, image, &render_options, &bars)?;
    let render_s = t.elapsed().as_secs_f64();

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating output directory {}", args.out.display()))?;
    let t = Instant::now();
    let mut set = export::OutputSet::with_manifest(&args.out, &stem);
    let mut written = export::stage_solution(
        &mut set,
        &args.out,
        &stem,
        &scene,
        &solved,
        &args.export,
        args.ply_ascii,
    )?;
    let mut timings = solved.timings;
    timings.load = load_s;
    timings.export = t.elapsed().as_secs_f64();
    timings.total = t_all.elapsed().as_secs_f64() - render_s;
    let report_path = args.out.join(format!("{stem}.report.json"));
    written.extend(radiosity::calc::output::stage_outputs(
        &mut set,
        &args.out,
        &stem,
        &scene.calculations,
        &calculations,
        scene.length_unit.as_deref().unwrap_or("units"),
        scene.units,
        radiosity::calc::output::Daylight::of(&scene).as_ref(),
    )?);
    export::stage_report(
        &mut set,
        &report_path,
        &scene,
        &solved,
        &timings,
        &calculations,
    )?;
    written.extend(stage_images(&mut set, &args.out, &stem, &rendered)?);
    let committed = set.commit()?;
    say_removed(&committed);
    written.extend(committed.manifest);

    print_summary(&scene, &solved, &timings, &written, &report_path);
    let daylight = radiosity::calc::output::Daylight::of(&scene);
    for line in radiosity::calc::output::summary_lines(
        &scene.calculations,
        &calculations,
        scene.units,
        daylight.as_ref(),
    ) {
        println!("calculation {line}");
    }
    if !scene.calculations.is_empty() {
        if let Some(why) = radiosity::calc::output::Daylight::why_not(&scene) {
            println!("calculation {why}");
        }
    }
    println!("{}", rendered.line);
    Ok(if solved.solution.converged {
        Outcome::Done
    } else {
        Outcome::NotConverged(not_converged_message(args, &solved.solution))
    })
}

/// Checks before any work that the outputs can go where they should: `--out` a directory
/// (when it exists) in which no directory stands at an output's name and files can be
/// created; and removes the temporary files that dead runs left there.
fn prepare_out(args: &SolveArgs, image: &ImageArgs, stem: &str) -> Result<()> {
    if !args.out.exists() {
        return Ok(());
    }
    if !args.out.is_dir() {
        bail!("--out {} is not a directory", args.out.display());
    }
    remove_stale_temporaries(&args.out);
    let mut names = vec![format!("{stem}.report.json")];
    for f in &args.export {
        match f {
            ExportFormat::Ply => names.push(format!("{stem}.ply")),
            ExportFormat::Gltf => names.extend([format!("{stem}.gltf"), format!("{stem}.bin")]),
            ExportFormat::Glb => names.push(format!("{stem}.glb")),
        }
    }
    names.extend(["png", "pfm", "exr"].map(|e| format!("{stem}.{e}")));
    if image.false_color {
        names.push(format!("{stem}.false_color.png"));
    }
    names.push(format!("{stem}{}", export::output::MANIFEST_SUFFIX));
    for n in names {
        export::check_destination(&args.out.join(n))?;
    }
    Ok(())
}

/// Removes the temporary files that runs which ended without cleaning up (killed, crashed)
/// left in `dir`, and says so on stderr.
fn remove_stale_temporaries(dir: &Path) {
    let dir = if dir.as_os_str().is_empty() {
        Path::new(".")
    } else {
        dir
    };
    match export::tempfiles::remove_stale(dir) {
        Ok(removed) if !removed.is_empty() => eprintln!(
            "note: removed {} temporary file(s) that runs which did not finish left in {}: {}",
            removed.len(),
            dir.display(),
            file_names(&removed)
        ),
        Ok(_) => {}
        Err(e) => eprintln!(
            "warning: could not look for stale temporary files in {}: {e}",
            dir.display()
        ),
    }
}

/// Says on stderr what a commit removed: outputs of the previous run that this one does not
/// write, and an older version's temporary files.
fn say_removed(c: &export::Committed) {
    if !c.removed_outputs.is_empty() {
        eprintln!(
            "note: removed {} output(s) of the previous run that this run does not write \
             (listed in the previous {}): {}",
            c.removed_outputs.len(),
            c.manifest
                .as_deref()
                .and_then(Path::file_name)
                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
            file_names(&c.removed_outputs)
        );
    }
    if !c.removed_temporaries.is_empty() {
        eprintln!(
            "note: removed {} temporary file(s) that an interrupted run of an older version left: {}",
            c.removed_temporaries.len(),
            file_names(&c.removed_temporaries)
        );
    }
}

/// The file names of `paths`, comma-separated.
fn file_names(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| {
            p.file_name().map_or_else(
                || p.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            )
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A render in memory, before its files are written.
struct Rendered {
    image: render::Image,
    exposure: f64,
    false_color: Option<render::false_color::FalseColor>,
    /// The stats line printed after the summary.
    line: String,
}

/// Stages `out/stem.png`, `.pfm`, `.exr` (and `.false_color.png`) in `set`; returns the paths.
fn stage_images(
    set: &mut export::OutputSet,
    out: &Path,
    stem: &str,
    r: &Rendered,
) -> Result<Vec<PathBuf>> {
    let png = out.join(format!("{stem}.png"));
    set.stage(&png, |w| r.image.encode_png(w, r.exposure))?;
    let pfm = out.join(format!("{stem}.pfm"));
    set.stage(&pfm, |w| w.write_all(&r.image.pfm_bytes()))?;
    let exr = out.join(format!("{stem}.exr"));
    let exr_bytes = r
        .image
        .exr_bytes()
        .with_context(|| format!("encoding {}", exr.display()))?;
    set.stage(&exr, |w| w.write_all(&exr_bytes))?;
    let mut written = vec![png, pfm, exr];
    if let Some(fc) = &r.false_color {
        let path = out.join(format!("{stem}.false_color.png"));
        set.stage(&path, |w| {
            render::image::encode_png(w, fc.width, fc.height, &fc.rgb)
        })?;
        written.push(path);
    }
    Ok(written)
}

/// Renders `solved` in memory (the image, its exposure, the false-colour picture when asked)
/// with the stats line; [`stage_images`] writes the files.
fn run_render(
    stem: &str,
    scene: &Scene,
    solved: &pipeline::Solved,
    image: &ImageArgs,
    options: &RenderOptions,
    progress: &dyn Progress,
) -> Result<Rendered> {
    let camera = render::camera_for(scene, solved, image.width, image.height);
    let mut spheres = scene.spheres.clone();
    spheres.extend(image.spheres.iter().copied());
    spheres.extend(image.sphereflake.iter().flat_map(|f| f.0.iter().copied()));
    let renderer = render::Renderer::new(scene, solved, *options)?.with_spheres(
        spheres.clone(),
        image.max_depth,
        image.min_weight,
    )?;
    let rendered = renderer
        .render(&camera, progress)
        .with_context(|| format!("rendering scene '{}'", scene.name))?;
    if spheres.is_empty() && renderer.sees_only_back_faces(&camera) {
        eprintln!(
            "warning: the camera sees only the backs of surfaces (outside a closed room, or \
             normals reversed): {stem}.png is black whatever the solution"
        );
    }
    let exposure = image
        .exposure
        .unwrap_or_else(|| rendered.image.auto_exposure());
    let radiance_unit = match scene.units {
        radiosity::scene::Units::Radiometric => "W/(m^2 sr)",
        radiosity::scene::Units::Photometric => "cd/m^2",
    };
    let mut scale = String::new();
    let false_color = image.false_color.then(|| {
        let fc = render::false_color::false_color(&rendered.image);
        scale = format!(
            "; false colour: blue {:.3e} to red {:.3e} {radiance_unit}, log scale",
            fc.lo, fc.hi
        );
        fc
    });
    let mut line = format!(
        "{}; exposure {exposure:.4e}{scale}",
        rendered.stats.summary_line(radiance_unit)
    );
    if image.ray_bench {
        let camera = render::camera_for(scene, solved, image.width, image.height);
        for accel in [Accel::Bvh, Accel::Grid] {
            let renderer =
                render::Renderer::new(scene, solved, RenderOptions { accel, ..*options })?
                    .with_spheres(
                        spheres.clone(),
                        image.max_depth,
                        render::whitted::MIN_WEIGHT,
                    )?;
            let r = renderer.ray_throughput(&camera);
            line.push_str(&format!(
                "\nrays with {}: {:.3e} primary/s ({} rays), {:.3e} shadow/s ({} rays)",
                accel.name(),
                r.primary_per_s,
                r.primary,
                r.shadow_per_s,
                r.shadow
            ));
            let light = renderer.first_emitter_centroid().unwrap_or(camera.position);
            if let Some(r) = renderer.sphere_throughput(&camera, light) {
                line.push_str(&format!(
                    "\nrays against the {} spheres alone with {}: {:.3e} primary/s, {:.3e} shadow/s ({} shadow rays)",
                    spheres.len(),
                    accel.name(),
                    r.primary_per_s,
                    r.shadow_per_s,
                    r.shadow
                ));
            }
        }
    }
    Ok(Rendered {
        image: rendered.image,
        exposure,
        false_color,
        line,
    })
}

fn run_sphereflake(args: &SphereflakeArgs) -> Result<()> {
    let scene = render::sphereflake_scene(args.level);
    let text = serde_json::to_string_pretty(&scene).context("serialising the scene")? + "\n";
    match &args.out {
        Some(p) => {
            remove_stale_temporaries(p.parent().unwrap_or(Path::new(".")));
            export::write_atomic(p, |w| w.write_all(text.as_bytes()))?;
            println!(
                "wrote {} (sphereflake level {}: {} spheres, 3 point lights)",
                p.display(),
                args.level,
                (9u64.pow(args.level + 1) - 1) / 8
            );
        }
        None => std::io::Write::write_all(&mut std::io::stdout(), text.as_bytes())
            .context("writing to standard output")?,
    }
    Ok(())
}

fn run_viewfactors(args: &ViewfactorArgs) -> Result<()> {
    let scene = load_scene(Some(&args.scene))?;
    // Both destinations are checked before the work, and written together after it.
    for p in [&args.json, &args.csv].into_iter().flatten() {
        remove_stale_temporaries(p.parent().unwrap_or(Path::new(".")));
        export::check_destination(p)?;
    }
    let params = args.ff.params()?;
    if args.ff.hierarchy().is_some() {
        bail!(
            "viewfactors needs rows of F and --formfactor hierarchical has links between \
             elements, not rows between patches (use montecarlo, hemicube or analytic)"
        );
    }
    let options = SolveOptions {
        max_edge: args.max_edge,
        max_patches: args.ff.max_patches,
        form_factor: params,
        memory_budget: args.ff.memory_budget,
        reconcile: args.ff.reconcile,
        // View factors are of the surfaces as given (hidden parts included).
        imprint: None,
        ..SolveOptions::default()
    };
    let bars = Bars {
        quiet: args.quiet,
        bar: Default::default(),
    };
    let vf = radiosity::viewfactors::view_factors(&scene, &options, &params, &bars)
        .with_context(|| format!("computing view factors of '{}'", scene.name))?;
    let mut set = export::OutputSet::new();
    if let Some(p) = &args.json {
        let text = serde_json::to_string_pretty(&vf).context("serialising view factors")?;
        set.stage(p, |w| w.write_all(text.as_bytes()))?;
    }
    if let Some(p) = &args.csv {
        let text = vf.to_csv();
        set.stage(p, |w| w.write_all(text.as_bytes()))?;
    }
    set.commit()?;
    println!(
        "view factors of '{}' by {} over {} patches ({:.3} s)",
        scene.name, vf.method, vf.patches, vf.time_s
    );
    let width = vf
        .surfaces
        .iter()
        .map(|s| s.len())
        .max()
        .unwrap_or(4)
        .clamp(4, 24);
    print!("{:>width$}", "F_AB");
    for s in &vf.surfaces {
        print!(" {:>12.12}", s);
    }
    println!(" {:>12}", "closure");
    for (a, row) in vf.matrix.iter().enumerate() {
        print!("{:>width$.width$}", vf.surfaces[a]);
        for v in row {
            print!(" {v:>12.6e}");
        }
        println!(" {:>12.9}", vf.closure[a]);
    }
    println!(
        "largest relative reciprocity error: {:.3e}",
        vf.reciprocity_max_error
    );
    println!(
        "largest per-entry error estimate of the patch factors: {:.3e}",
        vf.max_patch_entry_error
    );
    Ok(())
}

fn run_validate(args: &ValidateArgs) -> Result<()> {
    use radiosity::validate::{self, cie171};
    if args.suite != "cie171" {
        bail!("unknown validation suite `{}` (known: cie171)", args.suite);
    }
    remove_stale_temporaries(&args.out);
    let t = Instant::now();
    let cases = cie171::run_all(args.quick).context("running the CIE 171 cases")?;
    let md = validate::to_markdown(
        "CIE 171:2006 test cases (electric light and daylight)",
        cie171::PREAMBLE,
        &cases,
    );
    let mut set = export::OutputSet::new();
    validate::stage_outputs(&mut set, &args.out, "cie171", &md, &cases)
        .with_context(|| format!("writing to {}", args.out.display()))?;
    let written = set.commit()?.written;
    println!(
        "| case | points | max abs error | mean abs error | usual (5% / 10%) | ours (1%) | time (s) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for c in &cases {
        let v = |p: bool| if p { "PASS" } else { "FAIL" };
        println!(
            "| {} | {} | {:.3}% | {:.3}% | {} | {} | {:.2} |",
            c.case,
            c.rows.len(),
            100.0 * c.max_abs_error,
            100.0 * c.mean_abs_error,
            v(c.usual_pass),
            v(c.tight_pass),
            c.seconds
        );
    }
    for w in &written {
        println!("wrote {}", w.display());
    }
    let failed: Vec<&str> = cases
        .iter()
        .filter(|c| !c.usual_pass)
        .map(|c| c.case.as_str())
        .collect();
    println!("total {:.1} s", t.elapsed().as_secs_f64());
    if !failed.is_empty() {
        bail!("CIE 171 verdict FAIL in case(s) {}", failed.join(", "));
    }
    Ok(())
}

fn run_study(args: &StudyArgs) -> Result<()> {
    use radiosity::study;
    remove_stale_temporaries(&args.out);
    let options = study::StudyOptions {
        cases: args.cases.clone(),
        quick: args.quick,
    };
    let result = study::run_study(&options, &mut |r| {
        if args.quiet {
            return;
        }
        eprintln!(
            "{:>13} level {:>2} {:>16} {:>12}: N {:>5}, {:>8.3} s, patch RMS {:.2e}, vertex RMS {:.2e}",
            r.case.name(),
            r.level,
            r.method,
            r.solver,
            r.patches,
            r.time_s,
            r.patch_rms,
            r.vertex_rms
        )
    })
    .context("running the convergence study")?;
    let mut set = export::OutputSet::with_manifest(&args.out, "study");
    study::stage_outputs(&mut set, &result, &args.out)
        .with_context(|| format!("writing the study to {}", args.out.display()))?;
    let committed = set.commit()?;
    say_removed(&committed);
    let mut written = committed.written;
    written.extend(committed.manifest);
    println!("{}", study::to_markdown(&result));
    for w in written {
        println!("wrote {}", w.display());
    }
    // A run of the grid that did not converge is data (marked in the tables), not a failure.
    let stopped = result.runs.iter().filter(|r| !r.converged).count();
    if stopped > 0 {
        eprintln!(
            "note: {stopped} of {} runs stopped before the solver tolerance (marked \"not converged\" in study.md, converged = false in study.json and study.csv)",
            result.runs.len()
        );
    }
    Ok(())
}

/// A file stem from a scene name: letters, digits, '-', '_' and '.' kept, the rest '_'.
fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "scene".into()
    } else {
        s
    }
}

/// `radiosity photometry FILE...`: each file read and described (text or JSON).
fn run_photometry(args: &PhotometryArgs) -> Result<()> {
    let mut out = Vec::with_capacity(args.files.len());
    for f in &args.files {
        let p = radiosity::photometry::load(f)?;
        let (phi, theta) = p.angles_deg();
        let d = p.declared;
        let o = p.opening;
        if args.json {
            out.push(serde_json::json!({
                "file": f.display().to_string(),
                "description": p.description,
                "photometric_type": p.kind.to_string(),
                "symmetry": format!("{:?}", p.symmetry),
                "azimuths_deg": [phi.first(), phi.last(), phi.len()],
                "polar_deg": [theta.first(), theta.last(), theta.len()],
                "peak_cd": p.peak(),
                "integrated_flux_lm": p.flux(),
                "lamp_lumens": d.lamp_lumens,
                "declared_luminaire_lumens": d.luminaire_lumens,
                "light_output_ratio": d.light_output_ratio,
                "opening_m": {"shape": format!("{:?}", o.shape), "length": o.length, "width": o.width, "height": o.height},
                "tilt_table": p.tilt.as_ref().map(|t| serde_json::json!({"geometry": t.geometry, "angles": t.angles, "factors": t.factors})),
            }));
            continue;
        }
        println!("{}", f.display());
        println!("  {}", p.description);
        println!(
            "  type {}, symmetry {:?}; {} azimuths {:.1}..{:.1} deg, {} polar angles {:.1}..{:.1} deg (after expansion)",
            p.kind,
            p.symmetry,
            phi.len(),
            phi.first().copied().unwrap_or(0.0),
            phi.last().copied().unwrap_or(0.0),
            theta.len(),
            theta.first().copied().unwrap_or(0.0),
            theta.last().copied().unwrap_or(0.0)
        );
        println!(
            "  peak {:.1} cd, integrated flux {:.2} lm (bilinear interpolant, exact)",
            p.peak(),
            p.flux()
        );
        match (d.luminaire_lumens, d.lamp_lumens) {
            (Some(l), _) => println!(
                "  declared {l:.2} lm (lamps {:.1} lm x LOR {:.4}): integrated / declared - 1 = {:+.3e}",
                d.lamp_lumens.unwrap_or(f64::NAN),
                d.light_output_ratio.unwrap_or(f64::NAN),
                p.flux() / l - 1.0
            ),
            (None, Some(lamp)) => println!(
                "  lamps {lamp:.1} lm: integrated / lamp lumens = {:.4} (the light output ratio the table implies)",
                p.flux() / lamp
            ),
            (None, None) => println!("  absolute photometry (no lamp lumens)"),
        }
        println!(
            "  luminous opening {:?} {:.4} x {:.4} x {:.4} m{}",
            o.shape,
            o.length,
            o.width,
            o.height,
            if p.tilt.is_some() { "; tilt table" } else { "" }
        );
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    }
    Ok(())
}

/// The summary's luminaires line: how many, their flux, and how far each file's integrated
/// flux is from what it declares.
fn luminaires_line(scene: &radiosity::scene::Scene) -> String {
    let total: f64 = scene.luminaires.iter().map(|l| l.flux_lm()).sum();
    let mut files: Vec<&std::path::Path> =
        scene.luminaires.iter().map(|l| l.file.as_path()).collect();
    files.sort();
    files.dedup();
    let mut checks = Vec::new();
    for f in &files {
        let Some(l) = scene.luminaires.iter().find(|l| l.file.as_path() == *f) else {
            continue;
        };
        let p = &l.photometry;
        let name = f.file_name().map_or_else(
            || f.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        match (p.declared.luminaire_lumens, p.declared.lamp_lumens) {
            (Some(d), _) => checks.push(format!(
                "{name}: {:.1} lm integrated vs {:.1} lm declared ({:+.2}%)",
                p.flux(),
                d,
                100.0 * (p.flux() / d - 1.0)
            )),
            (None, Some(lamp)) => checks.push(format!(
                "{name}: {:.1} lm integrated, {:.1} lamp lm (ratio {:.3})",
                p.flux(),
                lamp,
                p.flux() / lamp
            )),
            (None, None) => checks.push(format!(
                "{name}: {:.1} lm integrated (absolute photometry)",
                p.flux()
            )),
        }
    }
    format!(
        "luminaires: {} ({} files), {:.1} lm as placed; {}",
        scene.luminaires.len(),
        files.len(),
        total,
        checks.join("; ")
    )
}

fn print_summary(
    scene: &Scene,
    solved: &pipeline::Solved,
    t: &pipeline::Timings,
    written: &[PathBuf],
    report: &Path,
) {
    let e = &solved.energy;
    let sol = &solved.solution;
    println!(
        "scene {}: {} surfaces, {} patches, {} vertices (max edge {})",
        scene.name,
        scene.surfaces.len(),
        solved.mesh.patches.len(),
        solved.mesh.vertices.len(),
        solved.max_edge
    );
    println!(
        "{}",
        radiosity::contacts::summary_line(scene, &solved.mesh.imprint, solved.max_edge)
    );
    let ff = &solved.form_factors;
    let entry_error = ff
        .max_entry_error
        .map_or("not computed".to_string(), |e| format!("{e:.2e}"));
    let n = solved.mesh.patches.len();
    let over = if ff.rows_estimated < n {
        format!(" over the {} of {n} rows computed", ff.rows_estimated)
    } else {
        String::new()
    };
    let detail = match (ff.row_sum_min, ff.row_sum_mean, ff.row_sum_max) {
        (Some(lo), Some(mean), Some(hi)) => format!(
            "max entry error {entry_error}, row sums {lo:.4}..{hi:.4} (mean {mean:.4}){over}, {} {} bytes",
            ff.storage, ff.bytes
        ),
        _ => format!(
            "rows computed on demand (no matrix stored; max entry error and row sums {entry_error})"
        ),
    };
    println!(
        "form factors: {}{}{}, {detail}",
        ff.method,
        ff.rays_per_patch
            .map(|r| format!(" ({r} rays/patch)"))
            .unwrap_or_default(),
        if ff.exact_emitters {
            ", exact emitter entries"
        } else {
            ""
        },
    );
    if let Some(h) = &solved.hierarchy {
        if let Some(bound) = &h.stopped_by {
            eprintln!(
                "warning: hierarchical refinement stopped by {bound}: the solution is the best so \
                 far, and its estimated error ({:.2e}) may exceed the link tolerance",
                h.estimated_error
            );
        }
        println!(
            "hierarchy: {} input patches -> {} elements, {} leaves, {} links ({} at the start), \
             {} refinement passes, link tolerance {}, min area {:.4e}; estimated error {:.2e} at \
             leaf centroids; {} closed leaves (closure defect {:.2e}){}",
            h.roots,
            h.elements,
            h.leaves,
            h.links,
            h.initial_links,
            h.refinement_passes,
            h.link_tolerance,
            h.min_area,
            h.estimated_error,
            h.closed_leaves,
            h.closure_defect,
            h.stopped_by
                .as_ref()
                .map(|s| format!("; refinement stopped by {s}"))
                .unwrap_or_default()
        );
    }
    if let Some(r) = &ff.reconciliation {
        let reciprocity = if r.deviation_after.is_nan() {
            String::new()
        } else if r.deviation_before.is_nan() {
            format!(
                ", reciprocity deviation {:.2e} (pairs as computed)",
                r.deviation_after
            )
        } else {
            format!(
                ", reciprocity deviation {:.2e} -> {:.1e}",
                r.deviation_before, r.deviation_after
            )
        };
        println!(
            "reconciled ({}): closure restored on {} closed rows, {} open rows held at sum 1 \
             (max row-sum error {:.2e} -> {:.1e}{}){reciprocity}",
            r.mode,
            r.closed_rows,
            r.capped_rows,
            r.closure_before.max(r.closure_symmetrized),
            r.closure_after,
            if r.closure_converged() {
                ""
            } else {
                ", closure NOT reached"
            }
        );
    }
    let residual_kind = sol.residual_measure.label();
    println!(
        "solver: {}, {} iterations, {residual_kind} {:.2e}{}",
        solved.solver_name,
        sol.iterations,
        sol.residual,
        if sol.converged {
            ""
        } else {
            " (NOT converged: see stderr)"
        }
    );
    if let Some(c) = &solved.pane_coupling {
        println!(
            "diffusing glazing: both faces of the panes coupled by {} solves, last change {:.2e} of max B{}, estimated error {:.2e}{}",
            c.iterations,
            c.last_change,
            c.ratio
                .map_or_else(String::new, |q| format!(" (contraction {q:.3})")),
            c.estimated_error,
            if c.converged { "" } else { " (NOT converged: at the cap)" }
        );
    }
    // Photometric scenes print lumens (areas converted to m^2); radiometric ones keep scene
    // units^2 x W/m^2, which is W for metres.
    let (pw, area) = match scene.units {
        radiosity::scene::Units::Photometric => ("lm", scene.metres_per_unit.powi(2)),
        radiosity::scene::Units::Radiometric => ("W", 1.0),
    };
    let fmt3 = |v: radiosity::color::Rgb| {
        format!(
            "[{:.6e}, {:.6e}, {:.6e}]",
            v[0] * area,
            v[1] * area,
            v[2] * area
        )
    };
    if !scene.luminaires.is_empty() {
        println!("{}", luminaires_line(scene));
    }
    if let Some(sun) = &scene.sun {
        println!("{}", sun.summary(scene.units.irradiance()));
    }
    if let Some(sky) = &scene.sky {
        println!(
            "{}",
            sky.summary(scene.units.luminance(), scene.units.irradiance())
        );
    }
    println!("power emitted  {} {pw}", fmt3(e.emitted));
    if let Some(d) = &solved.direct {
        // The sun's share of `radiated` is what crosses the mesh's bounding box.
        let at_infinity = scene.sun.as_ref().is_some_and(|s| s.is_lit())
            || scene.sky.as_ref().is_some_and(|s| s.is_lit());
        let radiated = if at_infinity {
            "radiated, the sun's and sky's crossing the scene's bounding box"
        } else {
            "radiated"
        };
        println!(
            "point sources  {} {pw} arriving on patch fronts (of {} {pw} {radiated}; {} shadow rays)",
            fmt3(d.incident),
            fmt3(d.radiated),
            d.shadow_rays
        );
    }
    println!("power absorbed {} {pw}", fmt3(e.absorbed));
    println!("power escaped  {} {pw}", fmt3(e.escaped));
    if !e.transmitted.is_black() {
        let by = match (
            e.diffusely_transmitted.is_black(),
            e.transmitted == e.diffusely_transmitted,
        ) {
            (true, _) => "by clear panes from light meeting their fronts",
            (false, true) => "by diffusing panes, face to face",
            (false, false) => {
                "by clear panes from light meeting their fronts and diffusing panes face to face"
            }
        };
        println!(
            "power transmitted {} {pw} {by} (incident {} = reflected + transmitted + absorbed)",
            fmt3(e.transmitted),
            fmt3(e.incident())
        );
    }
    println!(
        "energy balance: (absorbed + escaped) / (emitted + point sources) - 1 = {:.2e}",
        e.relative_imbalance()
    );
    println!(
        "time: load {:.3} s, mesh {:.3} s, form factors {:.3} s, solve {:.3} s, export {:.3} s, total {:.3} s",
        t.load, t.mesh, t.form_factors, t.solve, t.export, t.total
    );
    for w in written {
        println!("wrote {}", w.display());
    }
    println!("wrote {}", report.display());
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn byte_counts_take_binary_units() {
        assert_eq!(parse_bytes("300000"), Ok(300_000));
        assert_eq!(parse_bytes("64K"), Ok(64 << 10));
        assert_eq!(parse_bytes("512M"), Ok(512 << 20));
        assert_eq!(parse_bytes("2G"), Ok(2 << 30));
        assert_eq!(parse_bytes("2gb"), Ok(2 << 30));
        assert_eq!(parse_bytes("1.5GiB"), Ok(3 << 29));
        assert_eq!(parse_bytes("1T"), Ok(1 << 40));
        assert_eq!(parse_bytes("10B"), Ok(10));
        for bad in ["", "G", "-1G", "2X", "0", "0.1", "1e3", "1.2.3M"] {
            assert!(parse_bytes(bad).is_err(), "{bad:?} accepted");
        }
    }

    #[test]
    fn edit_distance_counts_single_edits() {
        assert_eq!(edit_distance("render", "render"), 0);
        assert_eq!(edit_distance("rendr", "render"), 1);
        assert_eq!(edit_distance("sovle", "solve"), 2);
        assert_eq!(edit_distance("", "study"), 5);
        assert_eq!(edit_distance("bench", "study"), 5);
    }
}
