//! The sun (scene key `sun`, `light::sun`): a horizontal floor under an open sky gets exactly
//! `E_n sin(altitude)`, an overhang's shadow has its closed-form area, points in and out of
//! the shadow get `E_n cos` or 0, a closed box stays dark, a sunlit room with a roof opening
//! agrees with the path-traced reference, the solar position through the scene key, bad input
//! named by key, and the sun below the horizon warned about and off.

use std::path::Path;

use glam::DVec3;
use radiosity::calc::CalcOptions;
use radiosity::light::{self, Light, LightSource};
use radiosity::pipeline::{self, NoProgress, SolveOptions};
use radiosity::scene::{self, Scene, SceneError};

use crate::common;

fn parse(text: &str) -> Result<Scene, SceneError> {
    scene::parse_json(text, Path::new("sun.json"), None)
}

/// A JSON quad surface.
fn quad(name: &str, material: &str, c: [[f64; 3]; 4]) -> String {
    format!(r#"{{"name": "{name}", "material": "{material}", "polygon": {c:?}}}"#)
}

/// A scene of `surfaces` (JSON objects), materials `w` (0.5) and `black`, and `extra` keys.
fn scene_text(surfaces: &[String], sun: &str, extra: &str) -> String {
    format!(
        r#"{{"version": 1, "materials": {{"w": {{"reflectance": 0.5}}, "black": {{"reflectance": 0}}}},
            "surfaces": [{}], "sun": {sun} {extra}}}"#,
        surfaces.join(",")
    )
}

/// Calculation points facing up at `points`, as a `calculations` entry.
fn calc_points(points: &[DVec3]) -> String {
    if points.is_empty() {
        return String::new();
    }
    let up: Vec<(DVec3, DVec3)> = points.iter().map(|&p| (p, DVec3::Z)).collect();
    format!(
        r#", "calculations": [{{"name": "pts", "points": [{}]}}]"#,
        common::points_json(&up)
    )
}

fn calc(s: &Scene, solved: &pipeline::Solved) -> Vec<radiosity::calc::CalculationResult> {
    pipeline::calculation_stage(s, solved, &CalcOptions::default(), &NoProgress)
}

const FLOOR: [[f64; 3]; 4] = [
    [-2.0, -2.0, 0.0],
    [2.0, -2.0, 0.0],
    [2.0, 2.0, 0.0],
    [-2.0, 2.0, 0.0],
];

#[test]
fn an_unobstructed_floor_gets_e_n_sin_altitude_at_every_point_and_patch() {
    // Light travelling along (0.3, -0.5, -0.8) / |.|: sin(altitude) = 0.8 / |d|.
    let (dx, dy, dz) = (0.3f64, -0.5f64, -0.8f64);
    let sin_alt = -dz / (dx * dx + dy * dy + dz * dz).sqrt();
    let e_n = [90_000.0, 80_000.0, 70_000.0];
    let points: Vec<DVec3> = (0..7)
        .map(|k| {
            DVec3::new(
                -1.8 + 0.6 * f64::from(k),
                0.37 * f64::from(k % 3) - 0.4,
                0.0,
            )
        })
        .collect();
    let text = scene_text(
        &[quad("floor", "w", FLOOR)],
        &format!(r#"{{"direction": [{dx}, {dy}, {dz}], "illuminance": {e_n:?}}}"#),
        &format!(
            r#", "meshing": {{"max_edge": 0.5}}{}"#,
            calc_points(&points)
        ),
    );
    let s = parse(&text).expect("a sunlit floor");
    let solved = common::solve(&s, &SolveOptions::default());
    let d = solved.direct.as_ref().expect("the sun shoots first");
    for i in 0..solved.mesh.patches.len() {
        for (c, e) in e_n.iter().enumerate() {
            let want = e * sin_alt;
            assert!(
                (d.irradiance[i][c] - want).abs() <= 1e-12 * want,
                "patch {i}: {:?} vs {want}",
                d.irradiance[i]
            );
            // Nothing else to see: the solved H is the first shot.
            assert!((solved.irradiance[i][c] - want).abs() <= 1e-12 * want);
        }
        assert_eq!(d.std_error[i], radiosity::color::Rgb::ZERO);
    }
    // All of the sun crossing the (flat) bounding box arrives, and is the balance's input.
    let area = 16.0;
    assert!((d.incident[0] / (e_n[0] * sin_alt * area) - 1.0).abs() < 1e-12);
    assert!((d.radiated[0] / d.incident[0] - 1.0).abs() < 1e-12);
    assert_eq!(solved.energy.point_lights, d.incident);
    assert!(solved.energy.relative_imbalance() < 1e-9);
    let results = calc(&s, &solved);
    for v in &results[0].values {
        for (c, e) in e_n.iter().enumerate() {
            let want = e * sin_alt;
            assert!(
                (v.irradiance[c] - want).abs() <= 1e-12 * want,
                "{:?} vs {want}",
                v.irradiance
            );
        }
    }
}

/// A 4 x 4 black floor under a 1 x 1 black square tilted by `tilt` about the x axis at height
/// 1.5, lit along `d`.
fn overhang_scene(d: DVec3, tilt_deg: f64, points: &[DVec3], max_edge: f64) -> String {
    let (s, c) = tilt_deg.to_radians().sin_cos();
    // Corners (±0.5, ±0.5) rotated about x, facing down (clockwise seen from above).
    let corner = |x: f64, y: f64| [x, y * c, 1.5 + y * s];
    let square = [
        corner(-0.5, -0.5),
        corner(-0.5, 0.5),
        corner(0.5, 0.5),
        corner(0.5, -0.5),
    ];
    scene_text(
        &[
            quad("floor", "black", FLOOR),
            quad("overhang", "black", square),
        ],
        &format!(
            r#"{{"direction": {:?}, "illuminance": 1000}}"#,
            d.to_array()
        ),
        &format!(
            r#", "meshing": {{"max_edge": {max_edge}}}{}"#,
            calc_points(points)
        ),
    )
}

#[test]
fn the_shadow_of_an_overhang_has_its_closed_form_area_within_the_stated_error() {
    // The shadow of a planar square of area A and unit normal m, cast along d onto the floor,
    // has area A |m . d| / |d_z| (parallel projection), wholly on the floor here.
    let d = DVec3::new(0.35, 0.2, -1.0).normalize();
    let tilt = 30f64;
    let m = DVec3::new(0.0, -tilt.to_radians().sin(), tilt.to_radians().cos());
    let closed = m.dot(d).abs() / d.z.abs();
    let s = parse(&overhang_scene(d, tilt, &[], 0.25)).expect("the overhang scene");
    let options = SolveOptions {
        light_samples: 64,
        ..SolveOptions::default()
    };
    let solved = common::solve(&s, &options);
    let shot = solved.direct.as_ref().expect("a first shot");
    let full = 1000.0 * -d.z;
    let floor = solved.mesh.surface_patches[0].clone();
    let (mut lit, mut var, mut penumbra) = (0.0, 0.0, 0);
    for i in floor.map(|i| i as usize) {
        let a = solved.mesh.patches[i].area;
        lit += a * shot.irradiance[i][0];
        var += (a * shot.std_error[i][0]).powi(2);
        penumbra += usize::from(shot.std_error[i][0] > 0.0);
    }
    let shadow = 16.0 - lit / full;
    let stated = var.sqrt() / full;
    // Measured (64 rays per patch): shadow 0.96484 vs 0.96603 (difference 1.2e-3), stated
    // error 1.14e-2, 17 patches in penumbra.
    assert!(
        penumbra > 10 && stated > 0.0 && stated < 0.02,
        "{stated} {penumbra}"
    );
    assert!(
        (shadow - closed).abs() <= 3.0 * stated,
        "shadow {shadow} vs closed form {closed} (stated error {stated})"
    );
}

#[test]
fn points_in_and_out_of_the_shadow_get_nothing_or_e_n_cos_exactly() {
    // A level square (tilt 0): its shadow is the square shifted by 1.5 (d_x, d_y) / -d_z.
    let d = DVec3::new(0.35, 0.2, -1.0).normalize();
    let shift = DVec3::new(d.x, d.y, 0.0) * (1.5 / -d.z);
    let inside: Vec<DVec3> = [(-0.4, -0.4), (0.0, 0.0), (0.4, 0.3), (-0.3, 0.45)]
        .iter()
        .map(|&(x, y)| DVec3::new(x, y, 0.0) + shift)
        .collect();
    let outside: Vec<DVec3> = [(-1.5, -1.5), (0.9, 0.0), (0.0, -0.9), (1.8, 1.8)]
        .iter()
        .map(|&(x, y)| DVec3::new(x, y, 0.0) + shift)
        .collect();
    let all: Vec<DVec3> = inside.iter().chain(&outside).copied().collect();
    let s = parse(&overhang_scene(d, 0.0, &all, 0.5)).expect("the overhang scene");
    let solved = common::solve(&s, &SolveOptions::default());
    let results = calc(&s, &solved);
    let full = 1000.0 * -d.z;
    for (k, v) in results[0].values.iter().enumerate() {
        let got = v.irradiance[0];
        if k < inside.len() {
            assert_eq!(got, 0.0, "point {:?} in the shadow", all[k]);
        } else {
            assert!(
                (got - full).abs() <= 1e-12 * full,
                "point {:?}: {got} vs {full}",
                all[k]
            );
        }
    }
}

#[test]
fn a_sun_outside_a_closed_box_lights_nothing_inside() {
    let dir = common::tempdir();
    let box_json = common::closed_cube_json([0.5, 0.5, 0.5], [0.0, 0.0, 0.0], 0.25);
    let mut v: serde_json::Value = serde_json::from_str(&box_json).expect("the cube's JSON");
    v["sun"] = serde_json::json!({"direction": [0.2, 0.3, -0.9], "illuminance": 1e5});
    v["calculations"] = serde_json::json!([{"name": "in", "points": [
        {"position": [0.5, 0.5, 0.2], "normal": [0, 0, 1]},
        {"position": [0.3, 0.6, 0.5], "normal": [-0.2, 0.3, 0.9]}]}]);
    let path = common::write(dir.path(), "cube.json", &v.to_string());
    let s = common::load(&path);
    let solved = common::solve(&s, &SolveOptions::default());
    let sources = light::sources(&s, &solved.mesh, &solved.emission);
    let sun = sources
        .iter()
        .find(|l| matches!(l, Light::Sun(_)))
        .expect("a lit sun");
    // Its power crosses the box (|d_x| + |d_y| + |d_z|) / |d| times E_n; none gets in.
    let d = DVec3::new(0.2, 0.3, -0.9);
    let crossing = 1e5 * (0.2 + 0.3 + 0.9) / d.length();
    assert!((sun.power()[0] / crossing - 1.0).abs() < 1e-12);
    let shot = solved.direct.as_ref().expect("a first shot");
    assert_eq!(shot.incident, radiosity::color::Rgb::ZERO);
    assert!(shot.shadow_rays > 0);
    assert!(solved.irradiance.iter().all(|h| h.max_channel() == 0.0));
    assert!(solved.radiosity.iter().all(|b| b.max_channel() == 0.0));
    for v in &calc(&s, &solved)[0].values {
        assert_eq!(v.value(), 0.0);
    }
}

/// A 4 x 4 x 3 room (inward faces) whose roof is four quads around a square hole
/// `[1.5, 2.5]^2`, walls 0.5 and floor 0.5.
fn roof_light_room() -> Vec<String> {
    let (w, h) = (4.0, 3.0);
    let (a, b) = (1.5, 2.5);
    vec![
        quad(
            "floor",
            "w",
            [[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, w, 0.0], [0.0, w, 0.0]],
        ),
        quad(
            "south",
            "w",
            [[0.0, 0.0, 0.0], [0.0, 0.0, h], [w, 0.0, h], [w, 0.0, 0.0]],
        ),
        quad(
            "north",
            "w",
            [[0.0, w, 0.0], [w, w, 0.0], [w, w, h], [0.0, w, h]],
        ),
        quad(
            "west",
            "w",
            [[0.0, 0.0, 0.0], [0.0, w, 0.0], [0.0, w, h], [0.0, 0.0, h]],
        ),
        quad(
            "east",
            "w",
            [[w, 0.0, 0.0], [w, 0.0, h], [w, w, h], [w, w, 0.0]],
        ),
        quad(
            "roof south",
            "w",
            [[0.0, 0.0, h], [0.0, a, h], [w, a, h], [w, 0.0, h]],
        ),
        quad(
            "roof north",
            "w",
            [[0.0, b, h], [0.0, w, h], [w, w, h], [w, b, h]],
        ),
        quad(
            "roof west",
            "w",
            [[0.0, a, h], [0.0, b, h], [a, b, h], [a, a, h]],
        ),
        quad(
            "roof east",
            "w",
            [[b, a, h], [b, b, h], [w, b, h], [w, a, h]],
        ),
    ]
}

#[test]
fn a_sunlit_room_with_a_roof_opening_agrees_with_the_path_traced_reference() {
    // The sun through the opening lands on the floor and the east wall's foot; calculation
    // points in the sun patch, in the shade, and on the walls, against the independent path
    // tracer (which takes the sun's arrival at every vertex of its walks).
    let d = DVec3::new(0.25, 0.15, -1.0).normalize();
    let points: Vec<(DVec3, DVec3)> = vec![
        (DVec3::new(2.6, 2.3, 0.0), DVec3::Z),
        (DVec3::new(2.9, 2.6, 0.0), DVec3::Z),
        (DVec3::new(1.0, 1.0, 0.0), DVec3::Z),
        (DVec3::new(3.5, 0.5, 0.0), DVec3::Z),
        (DVec3::new(0.4, 3.2, 0.75), DVec3::Z),
        (DVec3::new(2.0, 2.0, 0.8), DVec3::Z),
        (DVec3::new(3.999, 2.0, 1.5), -DVec3::X),
        (DVec3::new(2.0, 0.001, 1.0), DVec3::Y),
        (DVec3::new(2.0, 1.0, 2.999), -DVec3::Z),
    ];
    let listed = common::points_json(&points);
    let text = scene_text(
        &roof_light_room(),
        &format!(
            r#"{{"direction": {:?}, "illuminance": 1000}}"#,
            d.to_array()
        ),
        &format!(
            r#", "meshing": {{"max_edge": 0.25}}, "calculations": [{{"name": "pts", "points": [{}]}}]"#,
            listed
        ),
    );
    let s = parse(&text).expect("the room");
    let solved = common::solve(&s, &SolveOptions::default());
    // The sun's power through the opening: E_n |d_z| times the hole's 1 m², all of it on
    // patch fronts (the floor and walls face it).
    let shot = solved.direct.as_ref().expect("a first shot");
    let through = 1000.0 * -d.z;
    // The spot is the hole shifted by 3 (d_x, d_y) / -d_z, wholly on the floor: 1 m² lit.
    let var: f64 = (0..solved.mesh.patches.len())
        .map(|i| (solved.mesh.patches[i].area * shot.std_error[i][0]).powi(2))
        .sum();
    let stated = var.sqrt();
    // Measured: 971.3 vs 960.0, stated error 16.7 (the independent-sample bound).
    assert!(stated > 0.0 && stated < 0.03 * through, "{stated}");
    assert!(
        (shot.incident[0] - through).abs() <= 3.0 * stated,
        "{:?} vs {through} (stated error {stated})",
        shot.incident
    );
    // An open room of Monte Carlo rows: the balance closes to the rows' sampling error
    // (measured 2.0e-3).
    let imbalance = solved.energy.relative_imbalance();
    assert!(imbalance < 5e-3, "{imbalance}");
    let calc = calc(&s, &solved);
    let sources = light::sources(&s, &solved.mesh, &solved.emission);
    let trace = radiosity::trace::TraceMesh::new(&solved.mesh);
    let reference = radiosity::reference::point_irradiance_reference_lit(
        &solved.mesh,
        &solved.reflectance,
        &solved.emission,
        &sources,
        &trace,
        &points,
        262_144,
        5,
        &|_| {},
    )
    .expect("the reference");
    // Measured (262144 walks): the sunlit points within 0.01%, the shaded ones (lit by the
    // floor's sun spot alone, the reference's error 1.3% there) within 2.9%, at most 2.7 of
    // the two stated errors combined.
    let mut worst: f64 = 0.0;
    for (k, ((h, se), v)) in reference.iter().zip(&calc[0].values).enumerate() {
        let (want, got) = (h[0], v.irradiance[0]);
        assert!(
            se[0] < 0.015 * want,
            "point {k}: reference error {se:?} of {want}"
        );
        // Both errors stated, 4 sigma of them together, plus 1% for the radiosity solution's
        // discretisation (piecewise constant B across the spot's edges).
        let sigma = se[0].hypot(v.std_error[0]);
        let tolerance = 4.0 * sigma + 0.01 * want;
        worst = worst.max((got - want).abs() / sigma);
        assert!(
            (got - want).abs() <= tolerance,
            "point {k} {:?}: {got} vs reference {want} ± {} (calc ± {})",
            points[k].0,
            se[0],
            v.std_error[0]
        );
    }
    assert!(worst > 0.0);
}

#[test]
fn the_sun_from_place_and_time_is_nrel_spas_and_the_report_says_so() {
    // Reda & Andreas (2004)'s example: topocentric zenith 50.11162°, azimuth 194.34024°.
    let sun = r#"{"latitude": 39.742476, "longitude": -105.1786, "date": "2003-10-17",
        "time": "12:30:30", "utc_offset": -7, "elevation": 1830.14, "pressure": 820,
        "temperature": 11, "delta_t": 67, "illuminance": 800, "north": [0, 1, 0]}"#;
    let s = parse(&scene_text(&[quad("floor", "w", FLOOR)], sun, "")).expect("a sun");
    let sun = s.sun.as_ref().expect("the sun");
    assert!((sun.altitude_deg() - (90.0 - 50.11162)).abs() < 1e-5);
    assert!((sun.azimuth_deg() - 194.34024).abs() < 1e-5);
    // Azimuth 194° is a little west of south: the light travels north and a little east.
    assert!(sun.direction.y > 0.0 && sun.direction.x > 0.0 && sun.direction.z < 0.0);
    // The same sun with north along +x (east = north x up = -y).
    let turned = parse(&scene_text(
        &[quad("floor", "w", FLOOR)],
        r#"{"latitude": 39.742476, "longitude": -105.1786, "date": "2003-10-17",
        "time": "12:30:30", "utc_offset": -7, "elevation": 1830.14, "pressure": 820,
        "temperature": 11, "delta_t": 67, "illuminance": 800, "north": [1, 0, 0]}"#,
        "",
    ))
    .expect("a sun");
    let t = turned.sun.as_ref().expect("the sun").direction;
    let want = DVec3::new(sun.direction.y, -sun.direction.x, sun.direction.z);
    assert!((t - want).length() < 1e-12, "{t} vs {want}");
    // The report's `sun` key.
    let solved = common::solve(&s, &SolveOptions::default());
    let report = radiosity::export::report::report_json(&s, &solved, &solved.timings, &[]);
    let r = &report["sun"];
    assert!(
        (r["altitude_deg"].as_f64().unwrap() - 39.88838).abs() < 1e-5,
        "{r}"
    );
    assert!((r["position"]["zenith_deg"].as_f64().unwrap() - 50.11162).abs() < 1e-5);
    assert!(r["algorithm"].as_str().unwrap().contains("NREL SPA"));
    assert_eq!(r["illuminance"], serde_json::json!([800.0, 800.0, 800.0]));
    assert_eq!(r["lit"], true);
}

#[test]
fn bad_suns_are_refused_naming_the_key() {
    let place = r#""latitude": 48, "longitude": 11, "date": "2024-06-21", "time": "12:00",
        "utc_offset": 2, "illuminance": 1000"#;
    let cases: Vec<(String, &str)> = vec![
        (
            r#"{"direction": [0, 0, 0], "illuminance": 1}"#.into(),
            "direction",
        ),
        (
            r#"{"direction": [1e308, 1e308, -1e308], "illuminance": 1}"#.into(),
            "direction",
        ),
        (
            r#"{"direction": [0, 0, -1], "illuminance": -1}"#.into(),
            "illuminance",
        ),
        (
            r#"{"direction": [0, 0, -1], "illuminance": [1, -2, 3]}"#.into(),
            "illuminance",
        ),
        (
            r#"{"direction": [0, 0, -1], "illuminance": 1e300}"#.into(),
            "illuminance",
        ),
        (
            r#"{"direction": [0, 0, -1], "illuminance": 1, "latitude": 3}"#.into(),
            "latitude",
        ),
        (
            r#"{"direction": [0, 0, -1], "illuminance": 1, "up": [0, 0, 0]}"#.into(),
            "up",
        ),
        (
            r#"{"direction": [0, 0, -1], "illuminance": 1, "north": [0, 0, 2]}"#.into(),
            "north",
        ),
        (
            format!(
                "{{{}}}",
                place.replace(r#""latitude": 48"#, r#""latitude": 91"#)
            ),
            "latitude",
        ),
        (
            format!(
                "{{{}}}",
                place.replace(r#""longitude": 11"#, r#""longitude": -181"#)
            ),
            "longitude",
        ),
        (
            format!("{{{}}}", place.replace("2024-06-21", "2023-02-29")),
            "date",
        ),
        (
            format!("{{{}}}", place.replace("2024-06-21", "21/06/2024")),
            "date",
        ),
        (format!("{{{}}}", place.replace("12:00", "25:00")), "time"),
        (
            format!("{{{}}}", place.replace("12:00", "12:00:75")),
            "time",
        ),
        (
            format!(
                "{{{}}}",
                place.replace(r#""utc_offset": 2"#, r#""utc_offset": 120"#)
            ),
            "utc_offset",
        ),
        (
            format!("{{{}}}", place.replace(r#""utc_offset": 2, "#, "")),
            "utc_offset",
        ),
        (
            format!("{{{}}}", place.replace(r#""date": "2024-06-21", "#, "")),
            "date",
        ),
        (format!("{{{}, \"pressure\": 0}}", place), "pressure"),
    ];
    for (sun, key) in cases {
        let text = scene_text(&[quad("floor", "w", FLOOR)], &sun, "");
        match parse(&text) {
            Err(e @ SceneError::InvalidSun { .. }) => {
                let SceneError::InvalidSun { key: k, .. } = &e else {
                    unreachable!()
                };
                assert_eq!(k, key, "{sun}: {e}");
                assert!(e.to_string().contains(&format!("sun.{key}")), "{e}");
            }
            other => panic!("{sun}: expected an error naming sun.{key}, got {other:?}"),
        }
    }
    // An unknown key is a syntax-level error naming it.
    let text = scene_text(
        &[quad("floor", "w", FLOOR)],
        r#"{"direction": [0, 0, -1], "illuminance": 1, "azimuth": 3}"#,
        "",
    );
    let e = parse(&text).expect_err("an unknown key");
    assert!(e.to_string().contains("azimuth"), "{e}");
}

#[test]
fn a_sun_below_the_horizon_is_warned_about_and_off() {
    let floor = [quad("floor", "w", FLOOR)];
    let night = [
        r#"{"direction": [0.1, 0, 1], "illuminance": 1000}"#,
        r#"{"direction": [1, 0, 0], "illuminance": 1000}"#,
        // Munich at midnight in summer.
        r#"{"latitude": 48.14, "longitude": 11.58, "date": "2024-06-21", "time": "00:30",
            "utc_offset": 2, "illuminance": 1000}"#,
    ];
    for sun in night {
        let s = parse(&scene_text(&floor, sun, "")).expect("a scene with a sun at night");
        let warned: Vec<&String> = s
            .warnings
            .iter()
            .filter(|w| w.contains("below the horizon"))
            .collect();
        assert_eq!(warned.len(), 1, "{sun}: {:?}", s.warnings);
        let sun = s.sun.as_ref().expect("kept, off");
        assert!(!sun.is_lit());
        assert_eq!(light::delta_sources(&s), 0);
        let solved = common::solve(&s, &SolveOptions::default());
        let sources = light::sources(&s, &solved.mesh, &solved.emission);
        assert!(sources.is_empty());
        assert!(solved.direct.is_none());
        assert!(pipeline::lint(&s, &solved)
            .iter()
            .any(|w| w.contains("no light source")));
    }
    // The same place at noon: up, lit, one delta source.
    let noon = parse(&scene_text(
        &floor,
        r#"{"latitude": 48.14, "longitude": 11.58, "date": "2024-06-21", "time": "13:30",
            "utc_offset": 2, "illuminance": 1000}"#,
        "",
    ))
    .expect("noon");
    assert!(noon.warnings.iter().all(|w| !w.contains("horizon")));
    // Solar elevation at Munich's solstice noon: 90 - 48.14 + 23.44 = 65.3° (within 0.5°).
    let alt = noon.sun.as_ref().expect("a sun").altitude_deg();
    assert!((alt - 65.3).abs() < 0.5, "{alt}");
    assert_eq!(light::delta_sources(&noon), 1);
}

#[test]
fn the_sample_scene_solves_renders_and_its_summary_names_the_sun() {
    let dir = common::tempdir();
    let scene = format!(
        "{}/data/scenes/sunlit_room.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let out = dir.path().join("out");
    let run = common::run_cli(&[
        "render",
        &scene,
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--mode",
        "phong",
        "--width",
        "48",
        "--height",
        "36",
    ]);
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(stdout.contains("sun: light travels"), "{stdout}");
    assert!(stdout.contains("NREL SPA"), "{stdout}");
    let report: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("sunlit_room.report.json")).expect("the report"),
    )
    .expect("JSON");
    assert_eq!(report["sun"]["lit"], true);
    assert!(report["sun"]["altitude_deg"].as_f64().unwrap() > 0.0);
    assert!(out.join("sunlit_room.png").exists());
}

#[test]
fn the_render_gathers_the_sun_and_its_highlight_behind_the_shared_feeler() {
    use radiosity::render::{Highlight, RenderMode, RenderOptions, Renderer};
    use radiosity::sampling::Pcg32;
    use radiosity::trace::Ray;
    use std::f64::consts::PI;
    // A lone shiny floor (rho 0.5, k_s 0.3, n_s 40): at x, the gather's diffuse part is
    // rho / pi E_n cos and Phong's highlight seen from the mirror direction adds
    // k_s (n + 2) / (2 pi) E_n cos.
    let d = DVec3::new(0.3, -0.2, -0.9).normalize();
    let l = -d;
    let e_n = 1000.0;
    let x = DVec3::new(0.4, -0.3, 0.0);
    let text = |extra: &str| {
        format!(
            r#"{{"version": 1, "materials": {{"shiny": {{"reflectance": 0.5, "specular": 0.3,
                "shininess": 40}}, "black": {{"reflectance": 0}}}},
                "surfaces": [{}{extra}], "meshing": {{"max_edge": 1}},
                "sun": {{"direction": {:?}, "illuminance": {e_n}}}}}"#,
            quad("floor", "shiny", FLOOR),
            d.to_array()
        )
    };
    let mirror = DVec3::new(-l.x, -l.y, l.z);
    let eye = x + 2.0 * mirror;
    let ray = Ray::new(eye, (x - eye).normalize());
    let options = RenderOptions {
        mode: RenderMode::Gather,
        highlight: Highlight::Phong,
        gather_rays: 4,
        ..RenderOptions::default()
    };
    let s = parse(&text("")).expect("a shiny floor");
    let solved = common::solve(&s, &SolveOptions::default());
    let r = Renderer::new(&s, &solved, options).expect("a renderer");
    let got = r.radiance(&ray, &mut Pcg32::new(1, 0));
    let cos = l.z;
    let want = 0.5 / PI * e_n * cos + 0.3 * (40.0 + 2.0) / (2.0 * PI) * e_n * cos;
    assert!(
        (got.radiance[0] / want - 1.0).abs() < 1e-9,
        "{} vs {want}",
        got.radiance[0]
    );
    // A black card on the way to the sun (0.2 square at height 0.5 over x along -d) takes
    // both the diffuse part and the highlight away: one feeler, shared.
    let c = x + l * (0.5 / l.z);
    let card = format!(
        ", {}",
        quad(
            "card",
            "black",
            [
                [c.x - 0.1, c.y - 0.1, c.z],
                [c.x - 0.1, c.y + 0.1, c.z],
                [c.x + 0.1, c.y + 0.1, c.z],
                [c.x + 0.1, c.y - 0.1, c.z],
            ]
        )
    );
    let s = parse(&text(&card)).expect("a shaded floor");
    let solved = common::solve(&s, &SolveOptions::default());
    let r = Renderer::new(&s, &solved, options).expect("a renderer");
    let got = r.radiance(&ray, &mut Pcg32::new(1, 0));
    assert_eq!(got.radiance[0], 0.0, "{got:?}");
}

#[test]
fn a_photometric_scene_in_millimetres_gets_the_same_lux() {
    // E_n is an illuminance (per m²): no length scaling, whatever the unit of coordinates.
    let floor_mm = FLOOR.map(|v| v.map(|c| c * 1000.0));
    for (unit, floor, z) in [("m", FLOOR, 0.0), ("mm", floor_mm, 0.0)] {
        let text = format!(
            r#"{{"version": 1, "units": "photometric", "length_unit": "{unit}",
                "materials": {{"black": {{"reflectance": 0}}}},
                "surfaces": [{}], "meshing": {{"max_edge": {}}},
                "sun": {{"direction": [0, 0.6, -0.8], "illuminance": 100000}}
                {}}}"#,
            quad("floor", "black", floor),
            if unit == "m" { 1.0 } else { 1000.0 },
            calc_points(&[DVec3::new(0.1, 0.2, z)])
        );
        let s = parse(&text).expect("a photometric floor");
        let solved = common::solve(&s, &SolveOptions::default());
        let v = calc(&s, &solved)[0].values[0].value();
        assert!((v - 80_000.0).abs() <= 1e-9 * 80_000.0, "{unit}: {v} lx");
        let d = solved.direct.as_ref().expect("a first shot");
        assert!((d.irradiance[0][1] - 80_000.0).abs() <= 1e-9 * 80_000.0);
    }
}
