//! Merging the output folders of a sharded batch (`radiosity batch merge DIR... --out M`):
//! every shard of one manifest present once, every job present once with a result.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use serde_json::{json, Value};

use super::run::{write_summary_files, BatchError, JOB_FILE, STATE_FILE};

/// What a merge found.
#[derive(Clone, Debug, PartialEq)]
pub struct Merged {
    pub jobs: usize,
    pub failed: usize,
    pub shards: usize,
}

fn folder_err(path: &Path, reason: String) -> BatchError {
    BatchError::Folder {
        path: path.to_path_buf(),
        reason,
    }
}

/// Merges the shards' folders `dirs` into `out` (`summary.jsonl`, `summary.csv` and a
/// `batch.json` saying where each job's folder is).
///
/// # Errors
/// A folder that is not a batch folder, folders of different manifests, a shard given twice
/// or missing, a job in two folders or without a result: each named, nothing written.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged, BatchError> {
    if dirs.is_empty() {
        return Err(folder_err(out, "no shard folders given to merge".into()));
    }
    let mut fingerprint: Option<(String, PathBuf)> = None;
    let mut shards: BTreeMap<usize, PathBuf> = BTreeMap::new();
    let mut count: Option<usize> = None;
    let mut total: usize = 0;
    let mut owner: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut lines: Vec<Value> = Vec::new();
    let out_real = out.canonicalize().ok();
    for dir in dirs {
        if out_real.is_some() && out_real == dir.canonicalize().ok() {
            return Err(folder_err(
                out,
                "--out must not be one of the shard folders".into(),
            ));
        }
        let state = dir.join(STATE_FILE);
        let text = std::fs::read_to_string(&state).map_err(|e| {
            folder_err(
                dir,
                format!("is not a batch output folder (no readable {STATE_FILE}: {e})"),
            )
        })?;
        let v: Value = serde_json::from_str(&text)
            .map_err(|e| folder_err(&state, format!("is not a batch state file ({e})")))?;
        let fp = v["fingerprint"].as_str().unwrap_or("").to_string();
        match &fingerprint {
            None => fingerprint = Some((fp.clone(), dir.clone())),
            Some((f, first)) if *f != fp => {
                return Err(folder_err(
                    dir,
                    format!(
                        "holds another manifest's results (fingerprint {fp}) than {} ({f})",
                        first.display()
                    ),
                ))
            }
            _ => {}
        }
        let shard: super::manifest::Shard = v["shard"]
            .as_str()
            .unwrap_or("")
            .parse()
            .map_err(|e: String| folder_err(&state, e))?;
        match count {
            None => count = Some(shard.count),
            Some(n) if n != shard.count => {
                return Err(folder_err(
                    dir,
                    format!("is shard {shard}, but other folders are shards of {n}"),
                ))
            }
            _ => {}
        }
        if let Some(other) = shards.insert(shard.index, dir.clone()) {
            return Err(folder_err(
                dir,
                format!("is shard {shard}, and so is {}", other.display()),
            ));
        }
        total = v["jobs_total"].as_u64().unwrap_or(0) as usize;
        for id in v["jobs"].as_array().into_iter().flatten() {
            let id = id.as_str().unwrap_or("").to_string();
            if let Some(first) = owner.insert(id.clone(), dir.clone()) {
                return Err(folder_err(
                    dir,
                    format!("job `{id}` is also in {}", first.display()),
                ));
            }
            let mut path = dir.join("jobs");
            for part in id.split('/') {
                path.push(part);
            }
            let line = std::fs::read_to_string(path.join(JOB_FILE))
                .ok()
                .and_then(|t| serde_json::from_str::<Value>(&t).ok())
                .filter(|l| l["job"].as_str() == Some(id.as_str()))
                .ok_or_else(|| {
                    folder_err(
                        dir,
                        format!("job `{id}` has no result (run this shard again with --resume)"),
                    )
                })?;
            lines.push(line);
        }
    }
    let n = count.unwrap_or(1);
    let missing: Vec<String> = (1..=n)
        .filter(|i| !shards.contains_key(i))
        .map(|i| format!("{i}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(folder_err(
            out,
            format!("shard(s) {} missing from the merge", missing.join(", ")),
        ));
    }
    if owner.len() != total {
        return Err(folder_err(
            out,
            format!(
                "the shards hold {} jobs, the manifest has {total}",
                owner.len()
            ),
        ));
    }
    lines.sort_by_key(|l| l["index"].as_u64().unwrap_or(u64::MAX));
    let indices: BTreeSet<u64> = lines.iter().filter_map(|l| l["index"].as_u64()).collect();
    if indices.len() != total {
        return Err(folder_err(out, "job indices repeat or are missing".into()));
    }
    std::fs::create_dir_all(out).map_err(|error| BatchError::Io {
        path: out.to_path_buf(),
        error,
    })?;
    write_summary_files(out, &lines)?;
    let failed = lines
        .iter()
        .filter(|l| l["status"].as_str() == Some("failed"))
        .count();
    let folders: BTreeMap<String, String> = owner
        .iter()
        .map(|(id, d)| (id.clone(), d.display().to_string()))
        .collect();
    let state = out.join(STATE_FILE);
    let text = serde_json::to_string_pretty(&json!({
        "program": "radiosity",
        "version": env!("CARGO_PKG_VERSION"),
        "merged": true,
        "fingerprint": fingerprint.map(|f| f.0),
        "shards": shards.values().map(|d| d.display().to_string()).collect::<Vec<_>>(),
        "jobs_total": total,
        "job_folders": folders,
    }))
    .map_err(|e| BatchError::Io {
        path: state.clone(),
        error: std::io::Error::other(e),
    })?;
    crate::export::write_atomic(&state, |w| writeln!(w, "{text}")).map_err(|error| {
        BatchError::Io {
            path: state.clone(),
            error,
        }
    })?;
    Ok(Merged {
        jobs: total,
        failed,
        shards: n,
    })
}
