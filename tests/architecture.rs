//! The invariants ARCHITECTURE.md states about the shape of the code, checked on the source.
//!
//! Each test reads the crates' source files as text (no build of its own) and names the file
//! and line that breaks the rule, so that a change which breaks one says so in CI.

use std::path::{Path, PathBuf};

/// Every `.rs` file below `dir` (relative to the workspace root), sorted.
fn rust_files(dir: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    if root.is_file() {
        return vec![root];
    }
    let mut out = Vec::new();
    let mut stack = vec![root];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap_or_else(|e| panic!("{}: {e}", d.display())) {
            let path = entry.expect("directory entry").path();
            if path.is_dir() {
                stack.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                out.push(path);
            }
        }
    }
    out.sort();
    out
}

/// The code lines of a file before its `#[cfg(test)]` module (unit tests may print and use
/// what the library may not), with comments stripped, numbered from 1.
fn code_lines(path: &Path) -> Vec<(usize, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .enumerate()
        .take_while(|(_, l)| l.trim() != "#[cfg(test)]")
        .map(|(i, l)| (i + 1, l.split("//").next().unwrap_or("").to_string()))
        .collect()
}

/// `file:line: text` for every code line below `dir` containing one of `needles`, skipping
/// files whose path contains one of `skip`.
fn offenders(dir: &str, needles: &[&str], skip: &[&str]) -> Vec<String> {
    let mut out = Vec::new();
    for path in rust_files(dir) {
        let shown = path.display().to_string();
        if skip.iter().any(|s| shown.contains(s)) {
            continue;
        }
        for (n, line) in code_lines(&path) {
            if needles.iter().any(|needle| line.contains(needle)) {
                out.push(format!("{shown}:{n}: {}", line.trim()));
            }
        }
    }
    out
}

const PRINTING: &[&str] = &["println!", "eprintln!", "print!(", "eprint!(", "dbg!("];

#[test]
fn libraries_never_print() {
    for dir in ["src", "meshing/src", "solvers/src"] {
        // `tests.rs` files are unit-test modules (`#[cfg(test)] mod tests;`).
        let found = offenders(dir, PRINTING, &["/src/bin/", "/tests.rs"]);
        assert!(
            found.is_empty(),
            "library code prints (only the binary may):\n{}",
            found.join("\n")
        );
    }
}

#[test]
fn only_the_binary_uses_anyhow_clap_and_indicatif() {
    for dir in ["src", "meshing/src", "solvers/src"] {
        let found = offenders(dir, &["anyhow", "clap::", "indicatif"], &["/src/bin/"]);
        assert!(
            found.is_empty(),
            "library code uses the binary's dependencies:\n{}",
            found.join("\n")
        );
    }
}

#[test]
fn meshing_does_no_io_and_knows_no_colour() {
    let found = offenders(
        "meshing/src",
        &[
            "std::fs",
            "std::io",
            "File::",
            "Rgb",
            "reflectance",
            "emission",
        ],
        &[],
    );
    assert!(
        found.is_empty(),
        "meshing must stay geometry only:\n{}",
        found.join("\n")
    );
}

#[test]
fn solvers_know_nothing_of_geometry() {
    let found = offenders(
        "solvers/src",
        &["glam", "DVec3", "meshing::", "Polygon", "vertices"],
        &[],
    );
    assert!(
        found.is_empty(),
        "solvers must see only F, rho, E and areas:\n{}",
        found.join("\n")
    );
    let manifest =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("solvers/Cargo.toml"))
            .expect("solvers/Cargo.toml");
    for dep in ["glam", "radiosity-meshing", "tobj"] {
        assert!(
            !manifest.contains(dep),
            "solvers/Cargo.toml depends on {dep}"
        );
    }
}

#[test]
fn no_unsafe_code() {
    for dir in ["src", "meshing/src", "solvers/src"] {
        let found = offenders(dir, &["unsafe "], &[]);
        assert!(
            found.is_empty(),
            "unsafe code needs a proof and a benchmark (see DEVELOPERS.md):\n{}",
            found.join("\n")
        );
    }
}

#[test]
fn the_pipeline_never_asks_which_method_or_solver_it_runs() {
    let found = offenders(
        "src/pipeline.rs",
        &[
            "SolverKind::Lu",
            "SolverKind::Jacobi",
            "SolverKind::GaussSeidel",
            "SolverKind::Shooting",
            "SolverKind::Krylov",
            "FormFactorKind::",
            "ShootingSolver",
            "MonteCarlo",
            "MAX_EXACT_EMITTERS",
        ],
        &[],
    );
    assert!(
        found.is_empty(),
        "the pipeline branches on a method or solver kind (methods and solvers state their own \
         needs and error model):\n{}",
        found.join("\n")
    );
}

#[test]
fn pipeline_functions_stay_short() {
    // Stage functions read top to bottom; the longest may have 60 lines.
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("src/pipeline.rs");
    let lines = code_lines(&path);
    let mut open: Option<(usize, String, i64)> = None;
    let mut long = Vec::new();
    for (n, line) in &lines {
        let trimmed = line.trim_start();
        if open.is_none() && (trimmed.starts_with("pub fn ") || trimmed.starts_with("fn ")) {
            let name = trimmed
                .trim_start_matches("pub ")
                .trim_start_matches("fn ")
                .split(['(', '<'])
                .next()
                .unwrap_or("")
                .to_string();
            open = Some((*n, name, 0));
        }
        if let Some((start, name, depth)) = &mut open {
            *depth += line.matches('{').count() as i64 - line.matches('}').count() as i64;
            if *depth == 0 && line.contains('}') {
                if n - *start + 1 > 60 {
                    long.push(format!(
                        "{name}: {} lines from line {start}",
                        n - *start + 1
                    ));
                }
                open = None;
            }
        }
    }
    assert!(long.is_empty(), "{}", long.join("\n"));
}
