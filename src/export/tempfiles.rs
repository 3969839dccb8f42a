//! The program's temporary files: how they are named, the registry of the live ones, and how
//! a later run finds the stale ones of a run that died.
//!
//! Every temporary file is `DIR/.FILE.radiosity-tmp-PID-N` beside its destination `DIR/FILE`:
//! hidden, in the destination's directory (so the final rename stays on one filesystem and is
//! atomic), with the process id `PID` of the run that made it and a counter `N` within that
//! run. While it exists it is listed in one process-wide registry (a `Mutex`, no signal-unsafe
//! code: the library installs no handler), so that the binary's SIGINT/SIGTERM handler can
//! remove every live one with [`abandon_all`]. A later run removes the files of this pattern
//! whose process is gone ([`remove_stale`]).
//!
//! Creating a temporary file, renaming a set of them into place ([`super::output::OutputSet`])
//! and abandoning all take the registry's lock, so a signal that arrives during a commit waits
//! until its renames are done, and a commit or a new temporary file after an abandon is refused:
//! a run ended by a signal leaves all of its outputs renamed or none.

use std::fs::File;
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard};
use std::time::Duration;

/// What every temporary file name carries between the destination's name and the process id.
pub const MARKER: &str = ".radiosity-tmp-";

/// Where process ids cannot be checked (no `/proc`), a temporary file is stale once it is this
/// old (its modification time).
pub const STALE_AGE: Duration = Duration::from_secs(3600);

/// The live temporary files of one process.
#[derive(Debug, Default)]
struct Registry {
    live: Vec<PathBuf>,
    /// Set by [`abandon_all`]: no temporary file is created or renamed afterwards.
    abandoned: bool,
}

impl Registry {
    const fn new() -> Registry {
        Registry {
            live: Vec::new(),
            abandoned: false,
        }
    }

    fn unregister(&mut self, temp: &Path) {
        if let Some(k) = self.live.iter().position(|p| p == temp) {
            self.live.swap_remove(k);
        }
    }

    fn refuse_if_abandoned(&self) -> io::Result<()> {
        if self.abandoned {
            return Err(io::Error::new(
                io::ErrorKind::Interrupted,
                "the run is being interrupted: no output is written",
            ));
        }
        Ok(())
    }

    /// Removes every live temporary file and refuses any later one; returns those removed.
    fn abandon(&mut self) -> Vec<PathBuf> {
        self.abandoned = true;
        let mut removed = Vec::new();
        for p in self.live.drain(..) {
            if std::fs::remove_file(&p).is_ok() {
                removed.push(p);
            }
        }
        removed
    }
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry::new());
static COUNTER: AtomicU64 = AtomicU64::new(0);

/// The registry, also after a panic elsewhere (its data stay valid: each change is one push
/// or one removal).
fn registry() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

/// A new temporary name for `dest`: `.FILE.radiosity-tmp-PID-N` in `dest`'s directory.
///
/// # Errors
/// `InvalidInput` when `dest` has no file name (`/`, `..`).
pub fn temp_path_for(dest: &Path) -> io::Result<PathBuf> {
    let name = dest
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, "the path names no file"))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let mut temp = std::ffi::OsString::from(".");
    temp.push(name);
    temp.push(format!("{MARKER}{}-{n}", std::process::id()));
    Ok(dest.with_file_name(temp))
}

/// The process id in a temporary file name of this module's pattern, None for any other name.
pub fn temp_name_pid(name: &str) -> Option<u32> {
    if !name.starts_with('.') {
        return None;
    }
    let at = name.rfind(MARKER)?;
    let (pid, n) = name[at + MARKER.len()..].split_once('-')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if at < 2 || !digits(pid) || !digits(n) {
        return None;
    }
    pid.parse().ok()
}

/// Creates the temporary file `temp` (which must not exist) and registers it, under the lock.
///
/// # Errors
/// `Interrupted` after [`abandon_all`]; the I/O error of the creation.
pub(crate) fn create(temp: &Path) -> io::Result<File> {
    let mut r = registry();
    r.refuse_if_abandoned()?;
    let file = File::options().write(true).create_new(true).open(temp)?;
    r.live.push(temp.to_path_buf());
    Ok(file)
}

/// Removes the temporary file `temp` and forgets it.
pub(crate) fn discard(temp: &Path) {
    let mut r = registry();
    let _ = std::fs::remove_file(temp);
    r.unregister(temp);
}

/// A rename of [`commit`] that failed: how many of the set were already in place.
#[derive(Debug)]
pub(crate) struct CommitError {
    pub renamed: usize,
    pub error: io::Error,
}

/// Renames every `(temp, dest)` pair in order under the lock, then runs `after` (still under
/// it); a temporary file not renamed is removed. Every destination is checked first, so a
/// directory in the way fails before the first rename.
pub(crate) fn commit<T>(
    pairs: &[(PathBuf, PathBuf)],
    after: impl FnOnce() -> T,
) -> Result<T, CommitError> {
    let mut r = registry();
    let checked = r.refuse_if_abandoned().and_then(|()| {
        pairs
            .iter()
            .try_for_each(|(_, dest)| super::output::check_not_directory(dest))
    });
    // The old files stay open across the renames, so that replacing one only changes a
    // directory entry and freeing a large old file's blocks waits until every rename is done:
    // this keeps the window in which a crash leaves new outputs beside old ones to microseconds.
    #[cfg(unix)]
    let old: Vec<File> = pairs
        .iter()
        .filter_map(|(_, dest)| File::open(dest).ok())
        .collect();
    let mut renamed = 0;
    let result = checked.and_then(|()| {
        for (temp, dest) in pairs {
            std::fs::rename(temp, dest).map_err(|e| {
                io::Error::new(e.kind(), format!("renaming into {}: {e}", dest.display()))
            })?;
            r.unregister(temp);
            renamed += 1;
        }
        Ok(())
    });
    #[cfg(unix)]
    drop(old);
    match result {
        Ok(()) => Ok(after()),
        Err(error) => {
            for (temp, _) in &pairs[renamed..] {
                let _ = std::fs::remove_file(temp);
                r.unregister(temp);
            }
            Err(CommitError { renamed, error })
        }
    }
}

/// The temporary files this process has open now (created, not yet renamed or removed).
pub fn live() -> Vec<PathBuf> {
    registry().live.clone()
}

/// Removes every live temporary file of this process and refuses any new one or any commit
/// from now on; returns the files removed. For a signal handler that then ends the process.
pub fn abandon_all() -> Vec<PathBuf> {
    registry().abandon()
}

/// Whether process `pid` runs, from `/proc`; None where there is no `/proc`.
pub(crate) fn process_alive(pid: u32) -> Option<bool> {
    let proc = Path::new("/proc");
    if !proc.join("self").exists() {
        return None;
    }
    Some(proc.join(pid.to_string()).exists())
}

/// Removes from `dir` the temporary files of this module's pattern that a dead run left: those
/// whose process is not alive (`/proc/PID`), or where process ids cannot be checked, those
/// older than [`STALE_AGE`]. This process's own files and anything that is not a regular file
/// are left alone. Returns the files removed (none for a missing `dir`).
///
/// # Errors
/// The error of reading `dir`; a file that cannot be removed is skipped.
pub fn remove_stale(dir: &Path) -> io::Result<Vec<PathBuf>> {
    let entries = match std::fs::read_dir(dir) {
        Ok(e) => e,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    let own = std::process::id();
    let mut removed = Vec::new();
    for entry in entries.filter_map(Result::ok) {
        let name = entry.file_name();
        let Some(pid) = name.to_str().and_then(temp_name_pid) else {
            continue;
        };
        let Ok(meta) = entry.path().symlink_metadata() else {
            continue;
        };
        if pid == own || !meta.is_file() {
            continue;
        }
        let stale = match process_alive(pid) {
            Some(alive) => !alive,
            None => meta
                .modified()
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age > STALE_AGE),
        };
        if stale && std::fs::remove_file(entry.path()).is_ok() {
            removed.push(entry.path());
        }
    }
    removed.sort();
    Ok(removed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temp_names_carry_the_destination_and_the_pid() {
        let temp = temp_path_for(Path::new("out/box.report.json")).unwrap();
        let name = temp.file_name().unwrap().to_str().unwrap();
        assert_eq!(temp.parent(), Some(Path::new("out")));
        let prefix = format!(".box.report.json{MARKER}{}-", std::process::id());
        assert!(name.starts_with(&prefix), "{name}");
        assert_eq!(temp_name_pid(name), Some(std::process::id()));
        let other = temp_path_for(Path::new("out/box.report.json")).unwrap();
        assert_ne!(
            temp, other,
            "two temporary names for one destination differ"
        );
        assert!(temp_path_for(Path::new("/")).is_err());
    }

    #[test]
    fn only_the_pattern_parses() {
        assert_eq!(temp_name_pid(".a.png.radiosity-tmp-123-4"), Some(123));
        for name in [
            "a.png.radiosity-tmp-123-4",
            ".a.png.radiosity-tmp-123",
            ".a.png.radiosity-tmp--4",
            ".a.png.radiosity-tmp-12x-4",
            ".a.png.radiosity-tmp-123-4x",
            ".radiosity-tmp-123-4",
            "a.png.tmp",
            ".hidden",
        ] {
            assert_eq!(temp_name_pid(name), None, "{name}");
        }
    }

    #[test]
    fn a_private_registry_abandons_its_files_and_refuses_new_ones() {
        let dir = tempfile::tempdir().unwrap();
        let mut r = Registry::new();
        let a = dir.path().join("a");
        std::fs::write(&a, b"x").unwrap();
        r.live.push(a.clone());
        r.live.push(dir.path().join("gone"));
        assert_eq!(
            r.abandon(),
            vec![a.clone()],
            "the missing file is not listed"
        );
        assert!(!a.exists());
        assert!(r.live.is_empty());
        let e = r.refuse_if_abandoned().unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::Interrupted);
    }

    #[test]
    fn stale_files_of_dead_processes_are_removed_and_live_ones_kept() {
        let dir = tempfile::tempdir().unwrap();
        // A pid above Linux's limit (2^22) is never alive.
        let dead = dir.path().join(format!(".x.ply{MARKER}4999999-0"));
        let own = dir
            .path()
            .join(format!(".x.ply{MARKER}{}-7", std::process::id()));
        let user = dir.path().join("x.ply.radiosity-tmp-4999999-0");
        let sub = dir.path().join(format!(".d{MARKER}4999999-1"));
        for f in [&dead, &own, &user] {
            std::fs::write(f, b"partial").unwrap();
        }
        std::fs::create_dir(&sub).unwrap();
        let removed = remove_stale(dir.path()).unwrap();
        if process_alive(1).is_some() {
            assert_eq!(removed, vec![dead.clone()]);
            assert!(!dead.exists());
        } else {
            assert!(removed.is_empty(), "young files are kept: {removed:?}");
        }
        assert!(own.exists() && user.exists() && sub.is_dir());
        assert_eq!(
            remove_stale(&dir.path().join("missing")).unwrap(),
            Vec::<PathBuf>::new()
        );
    }

    #[test]
    fn created_files_are_registered_until_discarded() {
        let dir = tempfile::tempdir().unwrap();
        let temp = temp_path_for(&dir.path().join("f.csv")).unwrap();
        drop(create(&temp).unwrap());
        assert!(live().contains(&temp));
        assert!(
            create(&temp).is_err(),
            "an existing temporary file is not reused"
        );
        discard(&temp);
        assert!(!temp.exists());
        assert!(!live().contains(&temp));
    }
}
