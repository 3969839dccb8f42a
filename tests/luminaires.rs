//! Luminaires from photometric files against closed forms: `E = I0 cos^2(theta) / d^2` from a
//! cosine distribution written as IES and as EULUMDAT, hand-interpolated values of an
//! asymmetric table, an aimed luminaire against the same file in a rotated scene, the flux
//! landing in a black room, the near field, units, and errors naming file and line.

use std::path::{Path, PathBuf};

use glam::{DMat3, DVec3};
use radiosity::light::{LightSource, Luminaires, Receiver};
use radiosity::pipeline::SolveOptions;
use radiosity::sampling::Pcg32;
use radiosity::scene::{self, Scene};

use crate::common;

fn sample(name: &str) -> String {
    format!("{}/data/luminaires/{name}", env!("CARGO_MANIFEST_DIR"))
}

/// Every sample file of `data/luminaires/`.
fn samples() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/luminaires");
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("data/luminaires")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()),
                Some("ies") | Some("ldt")
            )
        })
        .collect();
    out.sort();
    assert!(out.len() >= 10, "{out:?}");
    out
}

fn parse(text: &str) -> Scene {
    scene::parse_json(text, Path::new("test.json"), None).expect("a valid scene")
}

/// A photometric scene of one luminaire `entry` (JSON object) and `surfaces` (JSON array).
fn scene_with(entry: &str, surfaces: &str, extra: &str) -> String {
    format!(
        r#"{{"version": 1, "units": "photometric", {extra}
            "materials": {{"w": {{"reflectance": 0.5}}, "black": {{"reflectance": 0}}}},
            "surfaces": {surfaces},
            "luminaires": [{entry}]}}"#
    )
}

const FLOOR: &str = r#"[{"name": "floor", "material": "w",
    "polygon": [[-10,-10,0],[10,-10,0],[10,10,0],[-10,10,0]]}]"#;

fn at(point: DVec3, normal: DVec3) -> Receiver {
    Receiver {
        point,
        normal,
        geometric: normal,
        patch: None,
    }
}

/// The illuminance (photometric scalar, lx) the scene's luminaires give `r`, unoccluded.
fn lux(scene: &Scene, r: &Receiver) -> f64 {
    let source = Luminaires::new(&scene.luminaires, 0);
    let mut rng = Pcg32::new(1, 0);
    source
        .irradiance(r, 1, &mut |_| radiosity::light::seen(true), &mut rng)
        .value
        .luminance()
}

#[test]
fn a_cosine_file_gives_i0_cos2_over_d2_at_tabulated_angles() {
    // I = 1000 cos(gamma) cd, 2.5 m above a floor: E = I0 cos(g) cos(g) / d^2, d = h / cos(g).
    for file in ["cosine_c_rotational.ies", "cosine_isym1.ldt"] {
        let entry = format!(
            r#"{{"name": "cos", "file": {:?}, "position": [0.3, -0.2, 2.5]}}"#,
            sample(file)
        );
        let s = parse(&scene_with(&entry, FLOOR, ""));
        for step in 0..18 {
            let g = f64::from(step) * 5.0;
            for c in [0.0, 37.0, 90.0, 200.0] {
                let (g_r, c_r) = (g.to_radians(), f64::to_radians(c));
                let h = 2.5;
                let rho = h * g_r.tan();
                let p = DVec3::new(0.3 + rho * c_r.cos(), -0.2 + rho * c_r.sin(), 0.0);
                let d2 = h * h + rho * rho;
                let expect = 1000.0 * g_r.cos() * g_r.cos() / d2;
                let got = lux(&s, &at(p, DVec3::Z));
                assert!(
                    (got / expect - 1.0).abs() < 1e-6,
                    "{file} gamma {g} C {c}: {got} vs {expect}"
                );
            }
        }
    }
}

/// The numbers of an IES file after its `TILT=NONE` line (every sample here has one).
fn ies_numbers(path: &str) -> Vec<f64> {
    let text = std::fs::read_to_string(path).unwrap();
    let after = text.split("TILT=NONE").nth(1).expect("TILT=NONE");
    after
        .split(|c: char| c.is_whitespace() || c == ',')
        .filter(|t| !t.is_empty())
        .map(|t| t.parse().expect("a number"))
        .collect()
}

#[test]
fn direct_illuminance_between_table_angles_is_the_hand_interpolated_value() {
    // An asymmetric type C file (C 0..360): read its table here, independently of the
    // parser, interpolate bilinearly by hand, and compare E at points between table angles.
    let path = sample("asym_full.ies");
    let n = ies_numbers(&path);
    let (lamps, lumens, mult) = (n[0], n[1], n[2]);
    let (nv, nh, kind) = (n[3] as usize, n[4] as usize, n[5]);
    assert_eq!(kind, 1.0, "type C");
    // LM-63-2019: the second factor is the file generation type, not a multiplier.
    let revision_2019 = std::fs::read_to_string(&path)
        .unwrap()
        .starts_with("IES:LM-63-2019");
    let ballast = if revision_2019 { n[10] } else { n[10] * n[11] };
    let v = &n[13..13 + nv];
    let h = &n[13 + nv..13 + nv + nh];
    let cd = &n[13 + nv + nh..13 + nv + nh + nv * nh];
    let _ = (lamps, lumens);
    let table = |hi: usize, vi: usize| cd[hi * nv + vi] * mult * ballast;
    let hand = |c: f64, g: f64| -> f64 {
        let find = |a: &[f64], x: f64| {
            let j = a.iter().rposition(|&t| t <= x).unwrap().min(a.len() - 2);
            (j, (x - a[j]) / (a[j + 1] - a[j]))
        };
        let (i, u) = find(h, c);
        let (j, t) = find(v, g);
        (1.0 - u) * ((1.0 - t) * table(i, j) + t * table(i, j + 1))
            + u * ((1.0 - t) * table(i + 1, j) + t * table(i + 1, j + 1))
    };
    let entry = format!(r#"{{"name": "a", "file": {path:?}, "position": [0, 0, 3]}}"#);
    let s = parse(&scene_with(&entry, FLOOR, ""));
    let mut rng = Pcg32::new(7, 0);
    let gmax = v[nv - 1].min(80.0);
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let c = 359.0 * rng.next_f64();
        let g = gmax * rng.next_f64();
        let (g_r, c_r) = (g.to_radians(), c.to_radians());
        let rho = 3.0 * g_r.tan();
        let p = DVec3::new(rho * c_r.cos(), rho * c_r.sin(), 0.0);
        let d2 = 9.0 + rho * rho;
        let expect = hand(c, g) * g_r.cos() / d2;
        let got = lux(&s, &at(p, DVec3::Z));
        if expect > 1e-9 {
            worst = worst.max((got / expect - 1.0).abs());
        }
    }
    // The number to reach is 0.1%; the interpolation is the same bilinear one, so rounding.
    assert!(worst < 1e-9, "worst relative difference {worst}");
}

#[test]
fn an_aimed_luminaire_matches_the_same_file_in_a_rotated_scene() {
    let path = sample("asym_full.ies");
    let rot = DMat3::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 1.1);
    let (p, nadir, c0) = (
        DVec3::new(0.4, -0.3, 2.7),
        DVec3::new(0.2, 0.1, -1.0),
        DVec3::new(1.0, 0.4, 0.3),
    );
    let entry = |p: DVec3, nadir: DVec3, c0: DVec3| {
        format!(
            r#"{{"name": "a", "file": {path:?}, "position": {:?}, "nadir": {:?}, "c0": {:?}}}"#,
            p.to_array(),
            nadir.to_array(),
            c0.to_array()
        )
    };
    let plain = parse(&scene_with(&entry(p, nadir, c0), FLOOR, ""));
    let turned = parse(&scene_with(
        &entry(rot * p, rot * nadir, rot * c0),
        FLOOR,
        "",
    ));
    let mut rng = Pcg32::new(3, 0);
    let mut lit = 0;
    for _ in 0..300 {
        let x = DVec3::new(
            8.0 * rng.next_f64() - 4.0,
            8.0 * rng.next_f64() - 4.0,
            2.0 * rng.next_f64(),
        );
        let n = DVec3::new(rng.next_f64() - 0.5, rng.next_f64() - 0.5, 1.0).normalize();
        let a = lux(&plain, &at(x, n));
        let b = lux(&turned, &at(rot * x, rot * n));
        assert!((a - b).abs() <= 1e-9 * a.max(1e-6), "{x}: {a} vs {b}");
        lit += usize::from(a > 0.0);
    }
    assert!(lit > 100, "{lit} points lit");
}

/// A closed box `[-1.5, 2] x [-1, 1.7] x [0, 3]` of `material` around the luminaire(s),
/// meshed at 0.5.
fn black_box(material: &str) -> String {
    let f = |name: &str, pts: [[f64; 3]; 4]| {
        format!(r#"{{"name": "{name}", "material": "{material}", "polygon": {pts:?}}}"#)
    };
    let (x0, x1, y0, y1, z0, z1) = (-1.5, 2.0, -1.0, 1.7, 0.0, 3.0);
    let faces = [
        f(
            "floor",
            [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0]],
        ),
        f(
            "ceiling",
            [[x0, y0, z1], [x0, y1, z1], [x1, y1, z1], [x1, y0, z1]],
        ),
        f(
            "south",
            [[x0, y0, z0], [x0, y0, z1], [x1, y0, z1], [x1, y0, z0]],
        ),
        f(
            "north",
            [[x0, y1, z0], [x1, y1, z0], [x1, y1, z1], [x0, y1, z1]],
        ),
        f(
            "west",
            [[x0, y0, z0], [x0, y1, z0], [x0, y1, z1], [x0, y0, z1]],
        ),
        f(
            "east",
            [[x1, y0, z0], [x1, y0, z1], [x1, y1, z1], [x1, y1, z0]],
        ),
    ];
    format!("[{}]", faces.join(","))
}

#[test]
fn the_flux_landing_in_a_black_room_is_the_luminaires_flux() {
    // Every sample file, aimed obliquely inside a closed black box: the first shot's flux
    // arriving on the patches equals the flux the luminaire radiates (the file's integral).
    for file in samples() {
        let entry = format!(
            r#"{{"name": "l", "file": {:?}, "position": [0.2, 0.3, 1.9],
                 "nadir": [0.3, -0.2, -1], "c0": [0, 1, 0]}}"#,
            file.display().to_string()
        );
        let s = parse(&scene_with(
            &entry,
            &black_box("black"),
            r#""meshing": {"max_edge": 0.5},"#,
        ));
        let solved = common::solve(&s, &SolveOptions::default());
        let d = solved.direct.as_ref().expect("a first shot");
        let flux = s.luminaires[0].flux();
        assert!(flux > 0.0);
        assert!(
            (d.radiated[1] / flux - 1.0).abs() < 1e-12,
            "{}: radiated {:?} vs {flux}",
            file.display(),
            d.radiated
        );
        let rel = d.incident[1] / flux - 1.0;
        assert!(
            rel.abs() < 1e-9,
            "{}: arriving / radiated - 1 = {rel:e}",
            file.display()
        );
        // Black walls: nothing reflects, nothing escapes; the balance closes.
        assert!(solved.energy.relative_imbalance().abs() < 1e-9);
    }
}

#[test]
fn a_photometric_scene_in_millimetres_gives_the_same_lux_as_in_metres() {
    let path = sample("downlight_quadrant.ies");
    let metres = parse(&scene_with(
        &format!(r#"{{"name": "d", "file": {path:?}, "position": [0, 0, 2.5]}}"#),
        FLOOR,
        r#""length_unit": "m","#,
    ));
    let floor_mm = r#"[{"name": "floor", "material": "w",
        "polygon": [[-10000,-10000,0],[10000,-10000,0],[10000,10000,0],[-10000,10000,0]]}]"#;
    let mm = parse(&scene_with(
        &format!(r#"{{"name": "d", "file": {path:?}, "position": [0, 0, 2500]}}"#),
        floor_mm,
        r#""length_unit": "mm","#,
    ));
    for x in [0.0, 0.5, 1.3, 2.9] {
        let a = lux(&metres, &at(DVec3::new(x, 0.2, 0.0), DVec3::Z));
        let b = lux(&mm, &at(DVec3::new(1000.0 * x, 200.0, 0.0), DVec3::Z));
        assert!(
            a > 0.0 && (a / b - 1.0).abs() < 1e-12,
            "{x}: {a} lx vs {b} lx"
        );
    }
    // The flux in lm does not depend on the unit of length.
    let (fa, fb) = (metres.luminaires[0].flux_lm(), mm.luminaires[0].flux_lm());
    assert!((fa / fb - 1.0).abs() < 1e-12);
}

#[test]
fn the_near_field_grid_approaches_the_area_source() {
    // A 0.6 m x 0.6 m opening (given by "size") of the cosine file, receivers below it at
    // 0.5 to 5 opening sizes, straight below and off to the side: a 32 x 32 grid is the area
    // source's reference; the default 8 x 8 grid and the point source are measured against it.
    let path = sample("cosine_c_rotational.ies");
    let make = |near: &str| {
        parse(&scene_with(
            &format!(
                r#"{{"name": "d", "file": {path:?}, "position": [0, 0, 3], "size": [0.6, 0.6],
                     "near_field": {near}}}"#
            ),
            FLOOR,
            "",
        ))
    };
    let (point, grid8, grid32) = (make("false"), make("true"), make("32"));
    assert_eq!(grid8.luminaires[0].points.len(), 64);
    let err = |s: &Scene, d: f64| -> f64 {
        [0.0, 0.3, 0.9]
            .iter()
            .map(|&x| {
                let r = at(DVec3::new(x, 0.1, 3.0 - d), DVec3::Z);
                (lux(s, &r) / lux(&grid32, &r) - 1.0).abs()
            })
            .fold(0.0, f64::max)
    };
    // Five opening sizes away a point source is within about 1% (the five-times rule; 1.39%
    // measured at the worst of the three receivers, `radiosity bench --luminaires`).
    let far = err(&point, 3.0);
    assert!(far < 0.015, "point source at 5 sizes: {far}");
    // One opening size away the point source is off by a third (33.0% measured), the 8 x 8
    // grid by 0.29%.
    let (near_point, near_grid) = (err(&point, 0.6), err(&grid8, 0.6));
    assert!(near_point > 0.2, "point source at 1 size: {near_point}");
    assert!(near_grid < 0.004, "8 x 8 grid at 1 size: {near_grid}");
    // The grid conserves the flux.
    let (f0, f8) = (point.luminaires[0].flux(), grid8.luminaires[0].flux());
    assert!((f0 / f8 - 1.0).abs() < 1e-12);
}

#[test]
fn a_luminaire_room_solves_with_lux_in_the_report_and_summary() {
    let dir = common::tempdir();
    let text = scene_with(
        &format!(
            r#"{{"name": "down", "file": {:?}, "position": [0.25, 0.35, 2.9], "group": "A"}}"#,
            sample("downlight_quadrant.ies")
        ),
        &black_box("w"),
        r#""meshing": {"max_edge": 0.5}, "calculations": [{"name": "desk", "grid":
            {"polygon": [[-1,-0.5,0.8],[1.5,-0.5,0.8],[1.5,1.2,0.8],[-1,1.2,0.8]], "spacing": 0.5}}],"#,
    );
    let path = common::write(dir.path(), "room.json", &text);
    let out = dir.path().join("out");
    let run = common::run_cli(&[
        "solve",
        path.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("luminaires: 1 (1 files)"), "{stdout}");
    assert!(stdout.contains(" lx, U0"), "{stdout}");
    assert!(
        stdout.contains("power absorbed") && stdout.contains(" lm"),
        "{stdout}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("room.report.json")).unwrap())
            .unwrap();
    assert_eq!(report["units"]["irradiance"], "lx");
    assert_eq!(report["units"]["system"], "photometric");
    let l = &report["luminaires"]["list"][0];
    assert_eq!(l["group"], "A");
    let flux = l["flux_lm"].as_f64().unwrap();
    assert!(flux > 100.0, "{flux}");
    assert_eq!(report["calculations"][0]["unit"], "lx");
    assert!(report["patches"][0]["illuminance_y"].is_number());
    // Reflecting walls: the energy balance still closes.
    let imbalance = report["energy"]["relative_imbalance"].as_f64().unwrap();
    assert!(imbalance.abs() < 1e-3, "{imbalance}");
}

#[test]
fn bad_luminaires_are_refused_naming_the_luminaire_file_and_line() {
    let dir = common::tempdir();
    let cosine = sample("cosine_c_rotational.ies");
    let broken = common::write(
        dir.path(),
        "broken.ies",
        "IESNA:LM-63-2002\n[TEST] x\nTILT=NONE\n1 -1 1.0 19 1 7 2 0 0 0\n1 1 10\n",
    );
    let broken = broken.display().to_string();
    let cases: Vec<(String, &str, Vec<&str>)> = vec![
        (
            format!(
                r#"{{"version": 1, "materials": {{"w": {{"reflectance": 0.5}}}}, "surfaces": {FLOOR},
                    "luminaires": [{{"name": "x", "file": {cosine:?}, "position": [0,0,1]}}]}}"#
            ),
            "radiometric",
            vec!["luminaires[0] `x`", "\"units\": \"photometric\""],
        ),
        (
            scene_with(
                r#"{"name": "gone", "file": "nowhere.ies", "position": [0,0,1]}"#,
                FLOOR,
                "",
            ),
            "missing",
            vec!["`gone`", "nowhere.ies"],
        ),
        (
            scene_with(
                &format!(r#"{{"name": "b", "file": {broken:?}, "position": [0,0,1]}}"#),
                FLOOR,
                "",
            ),
            "malformed",
            vec!["broken.ies", "line 4", "photometric type"],
        ),
        (
            scene_with(
                &format!(
                    r#"{{"name": "p", "file": {cosine:?}, "position": [0,0,1], "nadir": [0,0,0]}}"#
                ),
                FLOOR,
                "",
            ),
            "nadir",
            vec!["`p`", "nadir"],
        ),
        (
            scene_with(
                &format!(
                    r#"{{"name": "q", "file": {cosine:?}, "position": [0,0,1], "near_field": true}}"#
                ),
                FLOOR,
                "",
            ),
            "opening",
            vec!["`q`", "luminous opening", "size"],
        ),
        (
            scene_with(
                &format!(
                    r#"{{"name": "m", "file": {cosine:?}, "position": [0,0,1], "maintenance_factor": 1.5}}"#
                ),
                FLOOR,
                "",
            ),
            "maintenance",
            vec!["`m`", "maintenance_factor"],
        ),
        (
            format!(
                r#"{{"version": 1, "units": "lux", "materials": {{"w": {{"reflectance": 0.5}}}}, "surfaces": {FLOOR}}}"#
            ),
            "units",
            vec!["units `lux`"],
        ),
    ];
    for (text, what, needles) in cases {
        let path = common::write(dir.path(), &format!("{what}.json"), &text);
        let run = common::run_cli(&[
            "solve",
            path.to_str().unwrap(),
            "--out",
            dir.path().join("o").to_str().unwrap(),
            "--quiet",
        ]);
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(!run.status.success(), "{what}: accepted");
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
        for n in needles {
            assert!(stderr.contains(n), "{what}: `{n}` not in {stderr}");
        }
    }
}

#[test]
fn a_luminaire_lights_calculation_points_as_its_closed_form() {
    // The cosine downlight over a black floor (nothing reflects): the calculation points'
    // values are the direct illuminance, I0 cos^4(gamma) / h^2.
    let h = 2.0;
    let pts: Vec<String> = (0..6)
        .map(|k| {
            let x = 0.4 * f64::from(k);
            format!(r#"{{"position": [{x}, 0, 0.001], "normal": [0, 0, 1]}}"#)
        })
        .collect();
    let text = format!(
        r#"{{"version": 1, "units": "photometric", "meshing": {{"max_edge": 2}},
            "materials": {{"black": {{"reflectance": 0}}}},
            "surfaces": [{{"name": "floor", "material": "black",
                "polygon": [[-10,-10,0],[10,-10,0],[10,10,0],[-10,10,0]]}}],
            "luminaires": [{{"name": "c", "file": {:?}, "position": [0, 0, {h}]}}],
            "calculations": [{{"name": "line", "points": [{}]}}]}}"#,
        sample("cosine_isym1.ldt"),
        pts.join(",")
    );
    let s = parse(&text);
    let solved = common::solve(&s, &SolveOptions::default());
    let results = radiosity::pipeline::calculation_stage(
        &s,
        &solved,
        &radiosity::calc::CalcOptions::default(),
        &radiosity::pipeline::NoProgress,
    );
    for (k, v) in results[0].values.iter().enumerate() {
        let x = 0.4 * k as f64;
        let d2 = (h - 0.001) * (h - 0.001) + x * x;
        let cos = (h - 0.001) / d2.sqrt();
        // Between table angles the interpolant is the chord of cos: within 0.1%.
        let expect = 1000.0 * cos * cos / d2;
        let got = v.value();
        assert!(
            (got / expect - 1.0).abs() < 1e-3,
            "x {x}: {got} vs {expect}"
        );
    }
}

#[test]
fn a_luminaire_lit_room_agrees_with_the_path_traced_reference() {
    // An aimed, asymmetric luminaire in a closed grey room: the calculation points (exact
    // direct light plus the gathered radiosity solution) against the independent path tracer,
    // which takes the luminaire's light at every vertex of its walks.
    let entry = format!(
        r#"{{"name": "a", "file": {:?}, "position": [0.2, 0.3, 2.6], "nadir": [0.2, 0.1, -1]}}"#,
        sample("asym_full.ies")
    );
    let points: Vec<(DVec3, DVec3)> = (0..8)
        .map(|k| {
            let x = -1.2 + 0.45 * f64::from(k);
            (DVec3::new(x, 0.2 + 0.1 * f64::from(k % 3), 0.75), DVec3::Z)
        })
        .chain([
            (DVec3::new(1.99, 0.4, 1.5), -DVec3::X),
            (DVec3::new(0.0, 1.69, 2.0), -DVec3::Y),
        ])
        .collect();
    let listed = common::points_json(&points);
    let text = scene_with(
        &entry,
        &black_box("w"),
        &format!(
            r#""meshing": {{"max_edge": 0.25}}, "calculations": [{{"name": "pts", "points": [{}]}}],"#,
            listed
        ),
    );
    let s = parse(&text);
    let solved = common::solve(&s, &SolveOptions::default());
    let calc = radiosity::pipeline::calculation_stage(
        &s,
        &solved,
        &radiosity::calc::CalcOptions::default(),
        &radiosity::pipeline::NoProgress,
    );
    let sources = radiosity::light::sources(&s, &solved.mesh, &solved.emission);
    let trace = radiosity::trace::TraceMesh::new(&solved.mesh);
    let reference = radiosity::reference::point_irradiance_reference_lit(
        &solved.mesh,
        &solved.reflectance,
        &solved.emission,
        &sources,
        &trace,
        &points,
        8192,
        11,
        &|_| {},
    )
    .expect("the reference");
    let mut worst: f64 = 0.0;
    for (k, ((h, se), v)) in reference.iter().zip(&calc[0].values).enumerate() {
        let (want, got) = (h.luminance(), v.value());
        let rel = got / want - 1.0;
        // The reference's own error stays below half the tolerance.
        assert!(
            se.luminance() < 0.01 * want,
            "point {k}: reference error {se:?} of {want}"
        );
        worst = worst.max(rel.abs());
        // Measured: 0.82% at worst (the reference within 0.55%).
        assert!(
            rel.abs() < 0.02,
            "point {k}: {got} lx vs reference {want} lx ({rel:+.4})"
        );
    }
    assert!(worst > 0.0);
}

#[test]
fn a_point_source_luminaire_close_to_what_it_lights_is_said() {
    // A 0.6 m opening 0.6 m above a calculation point: one opening size, a 33% error for a
    // point source. Said, naming the luminaire and the receiver; not said in the near field.
    let make = |near: &str| {
        parse(&scene_with(
            &format!(
                r#"{{"name": "close", "file": {:?}, "position": [0, 0, 0.6], "size": [0.6, 0.6]{near}}}"#,
                sample("cosine_c_rotational.ies")
            ),
            FLOOR,
            r#""meshing": {"max_edge": 5}, "calculations": [{"name": "probe", "points": [{"position": [0, 0, 0.001], "normal": [0, 0, 1]}]}],"#,
        ))
    };
    let point = make("");
    let solved = common::solve(&point, &SolveOptions::default());
    let said = radiosity::pipeline::lint(&point, &solved);
    assert!(
        said.iter().any(|w| w.contains("luminaire `close`")
            && w.contains("calculation `probe`")
            && w.contains("near_field")),
        "{said:?}"
    );
    let grid = make(r#", "near_field": true"#);
    let solved = common::solve(&grid, &SolveOptions::default());
    let said = radiosity::pipeline::lint(&grid, &solved);
    assert!(!said.iter().any(|w| w.contains("luminaire")), "{said:?}");
}
