//! See tests.rs. The kept fuzz corpus and the regression inputs (`fuzz/corpus/<target>/`,
//! `fuzz/regressions/<target>/`) replayed on stable through the fuzz targets' own entry
//! points (`fuzz/src/lib.rs`): no input may panic, and accepted photometry must evaluate to
//! finite values within its bounds. The OBJ text entry point the targets use is checked
//! against the file loader.

use std::path::{Path, PathBuf};

use radiosity::scene::{self, SceneError};

#[path = "../fuzz/src/lib.rs"]
mod targets;

fn fuzz_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz")
}

/// The files of `dir`, sorted (none when it does not exist).
fn files(dir: &Path) -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = match std::fs::read_dir(dir) {
        Ok(entries) => entries
            .map(|e| e.expect("a readable corpus entry").path())
            .filter(|p| p.is_file())
            .collect(),
        Err(_) => Vec::new(),
    };
    out.sort();
    out
}

#[test]
fn every_kept_fuzz_input_loads_or_fails_cleanly() {
    let root = fuzz_dir();
    let mut failures = Vec::new();
    for target in targets::TARGETS {
        let corpus = files(&root.join("corpus").join(target));
        let regressions = files(&root.join("regressions").join(target));
        assert!(
            corpus.len() >= 5,
            "fuzz/corpus/{target} holds {} files",
            corpus.len()
        );
        let (mut ok, mut err) = (0, 0);
        for file in corpus.iter().chain(&regressions) {
            let data = std::fs::read(file).unwrap();
            match std::panic::catch_unwind(|| targets::run(target, &data)) {
                Ok(Some(true)) => ok += 1,
                Ok(Some(false)) => err += 1,
                Ok(None) => panic!("unknown target {target}"),
                Err(_) => failures.push(format!("{target}: {}", file.display())),
            }
        }
        // The corpus reaches both outcomes: inputs that load and inputs that are refused.
        assert!(
            ok > 0 && err > 0,
            "{target}: {ok} inputs loaded and {err} refused"
        );
    }
    assert!(failures.is_empty(), "inputs that panic: {failures:#?}");
}

#[test]
fn obj_text_entry_point_matches_the_file_loader() {
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    for path in [
        data.join("cornell_box.obj"),
        data.join("scenes/closed_cube.obj"),
    ] {
        let dir = path.parent().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let parsed = scene::parse_obj(&text, &path, &|name| {
            std::fs::read_to_string(dir.join(name)).ok()
        })
        .unwrap();
        let loaded = scene::load(&path).unwrap();
        assert_eq!(parsed, loaded, "{}", path.display());
        // The MTL was read through the callback: no face fell back to the default material.
        assert!(!parsed.surfaces.is_empty() && !parsed.materials.is_empty());
        assert!(
            parsed.materials.iter().all(|m| m.name != "default"),
            "{:?}",
            parsed.materials
        );
    }
}

#[test]
fn obj_text_entry_point_reads_mtllib_names_with_spaces_whole_first() {
    let obj = "mtllib my lamp.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl lamp\nf 1 2 3\n";
    let mtl = "newmtl lamp\nKd 0.25\nKe 4\n";
    let whole = |name: &str| (name == "my lamp.mtl").then(|| mtl.to_string());
    let s = scene::parse_obj(obj, Path::new("x/t.obj"), &whole).unwrap();
    assert_eq!(s.materials.len(), 1);
    assert_eq!(s.materials[0].name, "lamp");
    assert_eq!(s.materials[0].emission.0, [4.0; 3]);
    assert_eq!(s.materials[0].reflectance.0, [0.25; 3]);
    // Without the whole name the words are files of their own: the first is missing.
    let e = scene::parse_obj(obj, Path::new("x/t.obj"), &|_| None).unwrap_err();
    match &e {
        SceneError::MissingFile { line, file, .. } => {
            assert_eq!(*line, Some(1));
            assert_eq!(file, &Path::new("x").join("my"));
        }
        other => panic!("expected MissingFile, got {other:?}"),
    }
}
