//! What each fuzz target does with one input, shared by the libFuzzer targets
//! (`fuzz/fuzz_targets/*.rs`) and the stable replay of the kept corpus in the test suite
//! (`tests/fuzz_corpus.rs`, which includes this file as a module).
//!
//! Every function takes the raw input bytes and panics on a finding: the loaders must return
//! `Ok` or `Err` for any input, and a distribution they accept must give finite, non-negative
//! intensities no larger than its peak, a finite non-negative flux, and fluxes through polygons
//! that do not exceed it.

use std::path::Path;

use glam::DVec3;
use radiosity::photometry::{self, Photometry, PhotometryError};
use radiosity::scene::{self, Scene, SceneError};

/// The fuzz targets, by name (the names of `fuzz/corpus/<target>/`).
pub const TARGETS: [&str; 5] = ["scene_json", "obj", "mtl", "ies", "ldt"];

/// Runs target `name` on `data`: whether the loader accepted it, None for an unknown name.
pub fn run(name: &str, data: &[u8]) -> Option<bool> {
    Some(match name {
        "scene_json" => scene_json(data).is_ok(),
        "obj" => obj(data).is_ok(),
        "mtl" => mtl(data).is_ok(),
        "ies" => ies(data).is_ok(),
        "ldt" => ldt(data).is_ok(),
        _ => return None,
    })
}

/// The byte that separates the OBJ text from the MTL text in an `obj` input.
pub const MTL_SEPARATOR: u8 = 0xFF;

/// `scene::parse_json` on the input as UTF-8 (invalid sequences become U+FFFD). Relative
/// `obj` and luminaire files resolve against the current directory.
pub fn scene_json(data: &[u8]) -> Result<Scene, SceneError> {
    let text = String::from_utf8_lossy(data);
    scene::parse_json(&text, Path::new("fuzz.json"), None)
}

/// `scene::parse_obj` on the input split at the first [`MTL_SEPARATOR`]: the OBJ text before
/// it, and after it the text every `mtllib` of the OBJ reads (no separator: every `mtllib` is
/// missing). Both as UTF-8 with invalid sequences replaced, as the file loader reads them.
pub fn obj(data: &[u8]) -> Result<Scene, SceneError> {
    let (obj, mtl) = match data.iter().position(|&b| b == MTL_SEPARATOR) {
        Some(k) => (&data[..k], Some(&data[k + 1..])),
        None => (data, None),
    };
    let obj = String::from_utf8_lossy(obj);
    let mtl = mtl.map(|m| String::from_utf8_lossy(m).into_owned());
    scene::parse_obj(&obj, Path::new("fuzz.obj"), &|_| mtl.clone())
}

/// The MTL parser alone: the input is the MTL file of a fixed one-triangle OBJ that names it
/// and uses no material, so every material of the input is parsed and validated and none
/// needs to match a face.
pub fn mtl(data: &[u8]) -> Result<Scene, SceneError> {
    const OBJ: &str = "mtllib fuzz.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n";
    let mtl = String::from_utf8_lossy(data).into_owned();
    scene::parse_obj(OBJ, Path::new("fuzz.obj"), &|name| {
        (name == "fuzz.mtl").then(|| mtl.clone())
    })
}

/// The input bytes as Latin-1 characters, as `photometry::load` reads a file.
fn latin1(data: &[u8]) -> String {
    data.iter().map(|&b| b as char).collect()
}

/// `photometry::ies::parse`, then [`check_photometry`] on what it accepts.
pub fn ies(data: &[u8]) -> Result<Photometry, PhotometryError> {
    let p = photometry::ies::parse(&latin1(data), Path::new("fuzz.ies"))?;
    check_photometry(&p);
    Ok(p)
}

/// `photometry::eulumdat::parse`, then [`check_photometry`] on what it accepts.
pub fn ldt(data: &[u8]) -> Result<Photometry, PhotometryError> {
    let p = photometry::eulumdat::parse(&latin1(data), Path::new("fuzz.ldt"))?;
    check_photometry(&p);
    Ok(p)
}

/// Relative slack of the bounds below: the flux through a polygon is integrated to
/// `photometry::FLUX_TOLERANCE` of the flux per edge piece, far inside it.
const SLACK: f64 = 1e-9;

/// Panics unless `p` evaluates sanely: `intensity` along the poles, the axes, diagonals and
/// grazing directions finite, >= 0 and <= the peak (bilinear interpolation of non-negative
/// values stays within them); `flux` finite and >= 0; `flux_through` a small quad on the nadir,
/// one off to the side and one across the horizon finite, >= 0 and <= the flux; the three
/// faces of a box around the source that the axes pierce, with their opposites, adding up to
/// the flux.
pub fn check_photometry(p: &Photometry) {
    let peak = p.peak();
    assert!(peak.is_finite() && peak >= 0.0, "peak {peak}");
    let flux = p.flux();
    assert!(flux.is_finite() && flux >= 0.0, "flux {flux}");
    let mut directions = vec![
        DVec3::X,
        -DVec3::X,
        DVec3::Y,
        -DVec3::Y,
        DVec3::Z,
        -DVec3::Z,
        DVec3::new(1.0, 1.0, -1.0),
        DVec3::new(-1.0, 0.5, 0.25),
        DVec3::new(0.3, -0.7, 0.1),
        DVec3::new(1.0, 1e-12, -1e-9),
        DVec3::new(-1.0, -1e-15, 0.0),
        DVec3::new(1e-12, 0.0, -1.0),
    ];
    for w in &mut directions {
        *w = w.normalize();
    }
    for w in directions {
        let i = p.intensity(w);
        assert!(
            i.is_finite() && i >= 0.0 && i <= peak * (1.0 + SLACK),
            "intensity {i} toward {w} (peak {peak})"
        );
    }
    let quad = |centre: DVec3, u: DVec3, v: DVec3| {
        vec![
            centre - u - v,
            centre + u - v,
            centre + u + v,
            centre - u + v,
        ]
    };
    let quads = [
        quad(DVec3::new(0.0, 0.0, -1.0), 0.25 * DVec3::X, 0.25 * DVec3::Y),
        quad(DVec3::new(1.0, 0.5, -0.5), 0.2 * DVec3::Y, 0.3 * DVec3::Z),
        quad(DVec3::new(0.0, -2.0, 0.0), 0.5 * DVec3::X, 0.5 * DVec3::Z),
    ];
    for q in &quads {
        let f = p.flux_through(q);
        assert!(
            f.is_finite() && f >= 0.0 && f <= flux * (1.0 + SLACK),
            "flux {f} through {q:?} (total {flux})"
        );
    }
    // The cube [-1, 1]^3 around the source: its six faces take the whole flux.
    let mut cube = 0.0;
    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
        let u = axis.any_orthonormal_vector();
        let v = axis.cross(u);
        cube += p.flux_through(&quad(axis, u, v)) + p.flux_through(&quad(-axis, u, v));
    }
    assert!(
        cube.is_finite() && (cube - flux).abs() <= 1e-6 * flux + 1e-300,
        "the faces of a cube around the source take {cube} of the flux {flux}"
    );
}
