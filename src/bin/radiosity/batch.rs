//! `radiosity batch`: a manifest's jobs into an output folder, sharded, resumable, on Slurm;
//! and `radiosity batch merge`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use clap::Args;

use radiosity::batch::{self, Manifest, RunOptions, Shard};

#[derive(Args, Debug)]
pub struct BatchArgs {
    /// The manifest (a JSON file, module radiosity::batch), or `merge DIR...` to merge the
    /// folders of a sharded run into --out.
    #[arg(required = true, num_args = 1..)]
    pub args: Vec<PathBuf>,
    /// Output folder (jobs/, summary.jsonl, summary.csv, batch.json).
    #[arg(long)]
    pub out: PathBuf,
    /// Scenes-and-settings units run at once, each on its share of the threads (default 1:
    /// one at a time on every thread).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub jobs: u32,
    /// Skip the jobs whose folders are complete; rerun failed and missing ones.
    #[arg(long)]
    pub resume: bool,
    /// Run every N-th job, starting with job I (1 <= I <= N).
    #[arg(long)]
    pub shard: Option<String>,
    /// Write DIR/batch.sbatch, a Slurm job array of --shards tasks (each `--shard I/N` into
    /// DIR/shard-I), and print how to submit and merge it; runs nothing.
    #[arg(long)]
    pub slurm: bool,
    /// --slurm: array tasks (shards).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=10000))]
    pub shards: u32,
    /// --slurm: CPUs per task.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub cpus_per_task: u32,
    /// --slurm: memory per task, in Slurm's notation (e.g. 4G).
    #[arg(long, default_value = "4G")]
    pub mem: String,
    /// --slurm: time limit per task, in Slurm's notation (e.g. 01:00:00).
    #[arg(long, default_value = "01:00:00")]
    pub time: String,
    /// --slurm: partition (default: the cluster's default).
    #[arg(long)]
    pub partition: Option<String>,
    /// No progress bar.
    #[arg(long, short)]
    pub quiet: bool,
}

/// How a batch ended.
pub enum BatchOutcome {
    /// Every job succeeded.
    Done,
    /// Some jobs' solvers stopped before their tolerance (outputs written).
    NotConverged(String),
}

struct JobBar {
    bar: Option<indicatif::ProgressBar>,
}

impl batch::BatchProgress for JobBar {
    fn jobs(&self, finished: usize, failed: usize, total: usize) {
        if let Some(b) = &self.bar {
            b.set_length(total as u64);
            b.set_position(finished as u64);
            b.set_message(if failed > 0 {
                format!("jobs ({failed} failed)")
            } else {
                "jobs".to_string()
            });
        }
    }
}

pub fn run_batch(args: &BatchArgs) -> Result<BatchOutcome> {
    if args.args[0] == Path::new("merge") {
        return run_merge(&args.args[1..], &args.out).map(|()| BatchOutcome::Done);
    }
    if args.args.len() > 1 {
        bail!(
            "batch takes one manifest (got {}); to merge shard folders: radiosity batch merge DIR... --out DIR",
            args.args.len()
        );
    }
    let shard: Shard = match &args.shard {
        Some(s) => s.parse().map_err(anyhow::Error::msg)?,
        None => Shard::ALL,
    };
    let manifest = Manifest::load(&args.args[0])?;
    if args.slurm {
        return write_slurm(args, &manifest).map(|()| BatchOutcome::Done);
    }
    let bar = (!args.quiet).then(|| {
        let b = indicatif::ProgressBar::new(0);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{msg:>16} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .expect("the template is valid")
            .progress_chars("=> "),
        );
        b
    });
    let progress = JobBar { bar };
    let options = RunOptions {
        out: args.out.clone(),
        resume: args.resume,
        shard,
        parallel: args.jobs as usize,
    };
    let summary = batch::run(&manifest, &options, &progress)?;
    if let Some(b) = &progress.bar {
        b.finish_and_clear();
    }
    println!(
        "batch {}: {} job(s){}: {} done, {} failed, {} skipped as complete ({} not converged); {} mesh and form-factor computation(s), {} group solve(s); {:.2} s",
        manifest.name,
        summary.jobs,
        if shard == Shard::ALL {
            String::new()
        } else {
            format!(" of shard {shard}")
        },
        summary.done,
        summary.failed,
        summary.skipped,
        summary.not_converged,
        summary.units,
        summary.group_solves,
        summary.seconds
    );
    let out = &args.out;
    println!(
        "summary: {}, {}",
        out.join(batch::run::SUMMARY_JSONL).display(),
        out.join(batch::run::SUMMARY_CSV).display()
    );
    if summary.failed > 0 {
        bail!(
            "{} of {} job(s) failed (their errors are in {}); the others are complete; rerun with --resume to retry the failed ones",
            summary.failed,
            summary.jobs,
            out.join(batch::run::SUMMARY_JSONL).display()
        );
    }
    if summary.not_converged > 0 {
        return Ok(BatchOutcome::NotConverged(format!(
            "{} job(s) stopped before the solver's tolerance (status not_converged in the summary; their outputs hold the best answer)",
            summary.not_converged
        )));
    }
    Ok(BatchOutcome::Done)
}

fn run_merge(dirs: &[PathBuf], out: &Path) -> Result<()> {
    let merged = batch::merge::merge(dirs, out)?;
    println!(
        "merged {} shard(s): {} job(s), {} failed; summary: {}, {}",
        merged.shards,
        merged.jobs,
        merged.failed,
        out.join(batch::run::SUMMARY_JSONL).display(),
        out.join(batch::run::SUMMARY_CSV).display()
    );
    if merged.failed > 0 {
        bail!("{} merged job(s) failed (see the summary)", merged.failed);
    }
    Ok(())
}

/// Quotes a word for a POSIX shell.
fn sh(s: &str) -> String {
    format!("'{}'", s.replace('\'', "'\\''"))
}

fn absolute(p: &Path) -> Result<PathBuf> {
    std::path::absolute(p).with_context(|| format!("resolving {}", p.display()))
}

/// Writes `DIR/batch.sbatch`: one array task per shard, each `radiosity batch MANIFEST --out
/// DIR/shard-I --shard I/N --resume --quiet` (so a requeued task resumes).
fn write_slurm(args: &BatchArgs, manifest: &Manifest) -> Result<()> {
    for (what, v) in [("--mem", &args.mem), ("--time", &args.time)] {
        if v.is_empty()
            || !v
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || ":-".contains(c))
        {
            bail!("{what} `{v}` is not in Slurm's notation (e.g. --mem 4G, --time 01:00:00)");
        }
    }
    if let Some(p) = &args.partition {
        if p.is_empty()
            || !p
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-".contains(c))
        {
            bail!("--partition `{p}` is not a partition name");
        }
    }
    let n = args.shards as usize;
    if n > manifest.jobs.len() {
        bail!(
            "--shards {n} is more than the manifest's {} job(s): some tasks would have nothing to do",
            manifest.jobs.len()
        );
    }
    let exe = std::env::current_exe().context("locating this program for the job script")?;
    let manifest_path = absolute(&manifest.path)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let out = absolute(&args.out)?;
    let out_s = out.display().to_string();
    let mut script = String::new();
    script.push_str("#!/bin/bash\n");
    script.push_str(&format!(
        "# Written by `radiosity batch --slurm` for the manifest {} ({} jobs, fingerprint {}).\n",
        manifest_path.display(),
        manifest.jobs.len(),
        manifest.fingerprint
    ));
    script.push_str(&format!(
        "# Submit: sbatch {}/batch.sbatch   Merge when done: {} batch merge {}/shard-* --out {}/merged\n",
        out_s,
        exe.display(),
        out_s,
        out_s
    ));
    script.push_str(&format!(
        "#SBATCH --job-name=radiosity-{}\n",
        batch_name(&manifest.name)
    ));
    script.push_str(&format!("#SBATCH --array=1-{n}\n"));
    script.push_str(&format!("#SBATCH --cpus-per-task={}\n", args.cpus_per_task));
    script.push_str(&format!("#SBATCH --mem={}\n", args.mem));
    script.push_str(&format!("#SBATCH --time={}\n", args.time));
    if let Some(p) = &args.partition {
        script.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    script.push_str("#SBATCH --ntasks=1\n");
    script.push_str(&format!("#SBATCH --output={out_s}/slurm-%A_%a.out\n"));
    script.push_str("set -euo pipefail\n");
    script.push_str(&format!(
        "export RAYON_NUM_THREADS=\"${{SLURM_CPUS_PER_TASK:-{}}}\"\n",
        args.cpus_per_task
    ));
    script.push_str(&format!(
        "exec {} batch {} --out {}/shard-\"$SLURM_ARRAY_TASK_ID\" --shard \"$SLURM_ARRAY_TASK_ID/{n}\" --resume --quiet\n",
        sh(&exe.display().to_string()),
        sh(&manifest_path.display().to_string()),
        sh(&out_s),
    ));
    let path = out.join("batch.sbatch");
    radiosity::export::write_atomic(&path, |w| w.write_all(script.as_bytes()))?;
    println!("wrote {} ({n} array tasks)", path.display());
    println!("submit: sbatch {}", path.display());
    println!(
        "merge when done: {} batch merge {}/shard-* --out {}/merged",
        exe.display(),
        out_s,
        out_s
    );
    Ok(())
}

fn batch_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "_-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .take(64)
        .collect()
}
