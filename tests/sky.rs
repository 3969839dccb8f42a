//! The sky (scene key `sky`, `light::sky`): an unobstructed horizontal point gets the sky's
//! `E_h` for every CIE sky type; a point under a roof opening or beside a facade opening gets
//! `pi L` times its configuration factor (Howell's closed forms), the ground through a facade
//! opening `rho_g E_h` times its factor; the first shot brings `pi L A` through an opening; a
//! skylit room agrees with the path-traced reference; daylight factors; bad input named by key.

use std::f64::consts::PI;
use std::path::Path;

use glam::DVec3;
use radiosity::calc::CalcOptions;
use radiosity::form_factor::closed_form::{
    element_to_parallel_rectangle, element_to_perpendicular_rectangle, Rect,
};
use radiosity::light;
use radiosity::pipeline::{self, NoProgress, SolveOptions};
use radiosity::scene::{self, Scene, SceneError};

use crate::common;

fn parse(text: &str) -> Result<Scene, SceneError> {
    scene::parse_json(text, Path::new("sky.json"), None)
}

fn quad(name: &str, material: &str, c: [[f64; 3]; 4]) -> String {
    format!(r#"{{"name": "{name}", "material": "{material}", "polygon": {c:?}}}"#)
}

/// Calculation points `(position, normal)` as a `calculations` entry.
fn calc_points(points: &[(DVec3, DVec3)]) -> String {
    let listed = common::points_json(points);
    format!(
        r#", "calculations": [{{"name": "pts", "points": [{}]}}]"#,
        listed
    )
}

fn scene_text(surfaces: &[String], sky: &str, extra: &str) -> String {
    format!(
        r#"{{"version": 1, "materials": {{"w": {{"reflectance": 0.5}}, "black": {{"reflectance": 0}}}},
            "surfaces": [{}], "sky": {sky} {extra}}}"#,
        surfaces.join(",")
    )
}

fn values(s: &Scene) -> (pipeline::Solved, Vec<radiosity::calc::CalculationResult>) {
    let solved = common::solve(s, &SolveOptions::default());
    let calc = pipeline::calculation_stage(s, &solved, &CalcOptions::default(), &NoProgress);
    (solved, calc)
}

/// `got` within 1% of `exact` and within 4 of its stated standard errors (plus rounding).
fn assert_close(got: f64, se: f64, exact: f64, what: &str) {
    let err = (got - exact).abs();
    assert!(
        err <= 0.01 * exact.abs() + 1e-9 && err <= 4.0 * se + 1e-9 * exact.abs().max(1.0),
        "{what}: {got} vs exact {exact} (stated error {se}, off by {:.2} of them, {:.3}%)",
        err / se.max(f64::MIN_POSITIVE),
        100.0 * err / exact.abs().max(f64::MIN_POSITIVE)
    );
}

const FLOOR: [[f64; 3]; 4] = [
    [-2.0, -2.0, 0.0],
    [2.0, -2.0, 0.0],
    [2.0, 2.0, 0.0],
    [-2.0, 2.0, 0.0],
];

#[test]
fn every_sky_type_gives_an_unobstructed_horizontal_point_its_horizontal_illuminance() {
    // A point on a black floor sees the whole upper hemisphere: E = E_h, whatever the
    // distribution (the sky scaled to E_h = 10000; the sun at altitude 35°, azimuth 200°).
    let mut kinds: Vec<String> = (1..=15).map(|t| t.to_string()).collect();
    kinds.push("\"overcast\"".into());
    kinds.push("\"uniform\"".into());
    let mut worst: f64 = 0.0;
    for kind in &kinds {
        let sky = format!(
            r#"{{"type": {kind}, "horizontal_illuminance": 10000, "sun_altitude": 35, "sun_azimuth": 200}}"#
        );
        let text = scene_text(
            &[quad("floor", "black", FLOOR)],
            &sky,
            &calc_points(&[
                (DVec3::new(0.0, 0.0, 0.0), DVec3::Z),
                (DVec3::new(1.5, -1.0, 0.0), DVec3::Z),
            ]),
        );
        let s = parse(&text).unwrap_or_else(|e| panic!("type {kind}: {e}"));
        let e_h = s.sky.as_ref().expect("a sky").horizontal_illuminance()[0];
        assert!((e_h - 10000.0).abs() < 1e-8, "type {kind}: E_h {e_h}");
        let (_, calc) = values(&s);
        for v in &calc[0].values {
            assert_close(
                v.value(),
                v.value_std_error(),
                10000.0,
                &format!("type {kind}"),
            );
            worst = worst.max((v.value() / 10000.0 - 1.0).abs());
        }
    }
    // Measured: worst 0.0x%.
    assert!(worst < 0.01, "{worst}");
}

/// A black room `[0, 4] x [0, 4] x [0, 3]` whose ceiling has the opening `[1, 2.5] x [1.5, 2.5]`.
fn roof_opening_room() -> Vec<String> {
    let (w, h) = (4.0, 3.0);
    vec![
        quad(
            "floor",
            "black",
            [[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, w, 0.0], [0.0, w, 0.0]],
        ),
        quad(
            "south",
            "black",
            [[0.0, 0.0, 0.0], [0.0, 0.0, h], [w, 0.0, h], [w, 0.0, 0.0]],
        ),
        quad(
            "north",
            "black",
            [[0.0, w, 0.0], [w, w, 0.0], [w, w, h], [0.0, w, h]],
        ),
        quad(
            "west",
            "black",
            [[0.0, 0.0, 0.0], [0.0, w, 0.0], [0.0, w, h], [0.0, 0.0, h]],
        ),
        quad(
            "east",
            "black",
            [[w, 0.0, 0.0], [w, 0.0, h], [w, w, h], [w, w, 0.0]],
        ),
        quad(
            "roof south",
            "black",
            [[0.0, 0.0, h], [0.0, 1.5, h], [w, 1.5, h], [w, 0.0, h]],
        ),
        quad(
            "roof north",
            "black",
            [[0.0, 2.5, h], [0.0, w, h], [w, w, h], [w, 2.5, h]],
        ),
        quad(
            "roof west",
            "black",
            [[0.0, 1.5, h], [0.0, 2.5, h], [1.0, 2.5, h], [1.0, 1.5, h]],
        ),
        quad(
            "roof east",
            "black",
            [[2.5, 1.5, h], [2.5, 2.5, h], [w, 2.5, h], [w, 1.5, h]],
        ),
    ]
}

#[test]
fn a_point_under_a_roof_opening_gets_pi_l_times_its_configuration_factor() {
    // Uniform sky L = 1000: E = pi L F(point -> opening), Howell B-3 by superposition.
    let points: Vec<(DVec3, DVec3)> = [(1.75, 2.0), (0.5, 0.5), (3.5, 3.0), (2.0, 1.0)]
        .iter()
        .map(|&(x, y)| (DVec3::new(x, y, 0.0), DVec3::Z))
        .collect();
    let text = scene_text(
        &roof_opening_room(),
        r#"{"type": "uniform", "zenith_luminance": 1000, "patch_rays": 65536}"#,
        &format!(
            r#", "meshing": {{"max_edge": 1.0}}{}"#,
            calc_points(&points)
        ),
    );
    let s = parse(&text).expect("the room");
    let (solved, calc) = values(&s);
    for ((p, _), v) in points.iter().zip(&calc[0].values) {
        let r = Rect {
            x0: 1.0 - p.x,
            x1: 2.5 - p.x,
            y0: 1.5 - p.y,
            y1: 2.5 - p.y,
        };
        let exact = PI * 1000.0 * element_to_parallel_rectangle(r, 3.0);
        assert_close(v.value(), v.value_std_error(), exact, &format!("{p}"));
    }
    // The first shot brings exactly pi L A through the opening (1.5 m²) onto patch fronts.
    let shot = solved.direct.as_ref().expect("a first shot");
    let var: f64 = (0..solved.mesh.patches.len())
        .map(|i| (solved.mesh.patches[i].area * shot.std_error[i][0]).powi(2))
        .sum();
    let through = PI * 1000.0 * 1.5;
    assert_close(
        shot.incident[0],
        var.sqrt(),
        through,
        "first shot through the opening",
    );
    // A black room absorbs it all: nothing escapes back out.
    assert!((solved.energy.absorbed[0] - shot.incident[0]).abs() < 1e-9 * through);
}

/// `F` from a horizontal element at the origin (normal +z) to the vertical rectangle
/// `x in [x0, x1]`, `z in [z0, z1]` (`z >= 0`, heights along the normal) in the plane at
/// distance `d`, by superposition of Howell's corner-aligned perpendicular rectangles.
fn perpendicular(x0: f64, x1: f64, z0: f64, z1: f64, d: f64) -> f64 {
    let g = |w: f64, h: f64| {
        if w == 0.0 || h <= 0.0 {
            0.0
        } else {
            w.signum() * element_to_perpendicular_rectangle(w.abs(), h, d)
        }
    };
    g(x1, z1) - g(x0, z1) - g(x1, z0) + g(x0, z0)
}

#[test]
fn beside_a_facade_opening_the_floor_sees_sky_and_the_ceiling_sees_ground() {
    // A black room with the opening x in [1, 3], z in [0.5, 2.0] in its wall y = 0; uniform
    // sky L = 1000 with ground reflectance 0.3 (ground luminance 0.3 L). Floor points see only
    // sky through it (pi L F); ceiling points facing down see only ground (pi 0.3 L F).
    let (w, h) = (4.0, 3.0);
    let surfaces = vec![
        quad(
            "floor",
            "black",
            [[0.0, 0.0, 0.0], [w, 0.0, 0.0], [w, w, 0.0], [0.0, w, 0.0]],
        ),
        quad(
            "ceiling",
            "black",
            [[0.0, 0.0, h], [0.0, w, h], [w, w, h], [w, 0.0, h]],
        ),
        quad(
            "north",
            "black",
            [[0.0, w, 0.0], [w, w, 0.0], [w, w, h], [0.0, w, h]],
        ),
        quad(
            "west",
            "black",
            [[0.0, 0.0, 0.0], [0.0, w, 0.0], [0.0, w, h], [0.0, 0.0, h]],
        ),
        quad(
            "east",
            "black",
            [[w, 0.0, 0.0], [w, 0.0, h], [w, w, h], [w, w, 0.0]],
        ),
        quad(
            "sill",
            "black",
            [
                [0.0, 0.0, 0.0],
                [0.0, 0.0, 0.5],
                [w, 0.0, 0.5],
                [w, 0.0, 0.0],
            ],
        ),
        quad(
            "lintel",
            "black",
            [[0.0, 0.0, 2.0], [0.0, 0.0, h], [w, 0.0, h], [w, 0.0, 2.0]],
        ),
        quad(
            "jamb west",
            "black",
            [
                [0.0, 0.0, 0.5],
                [0.0, 0.0, 2.0],
                [1.0, 0.0, 2.0],
                [1.0, 0.0, 0.5],
            ],
        ),
        quad(
            "jamb east",
            "black",
            [
                [3.0, 0.0, 0.5],
                [3.0, 0.0, 2.0],
                [w, 0.0, 2.0],
                [w, 0.0, 0.5],
            ],
        ),
    ];
    let floor_points = [(2.0, 1.0), (1.0, 2.5), (3.5, 0.5)];
    let ceiling_points = [(2.0, 1.5), (0.5, 3.0)];
    let mut points: Vec<(DVec3, DVec3)> = floor_points
        .iter()
        .map(|&(x, y)| (DVec3::new(x, y, 0.0), DVec3::Z))
        .collect();
    points.extend(
        ceiling_points
            .iter()
            .map(|&(x, y)| (DVec3::new(x, y, h), -DVec3::Z)),
    );
    let text = scene_text(
        &surfaces,
        r#"{"type": "uniform", "zenith_luminance": 1000, "ground_reflectance": 0.3}"#,
        &format!(
            r#", "meshing": {{"max_edge": 1.0}}{}"#,
            calc_points(&points)
        ),
    );
    let s = parse(&text).expect("the room");
    let (_, calc) = values(&s);
    let v = &calc[0].values;
    for (k, &(x, y)) in floor_points.iter().enumerate() {
        let exact = PI * 1000.0 * perpendicular(1.0 - x, 3.0 - x, 0.5, 2.0, y);
        assert_close(
            v[k].value(),
            v[k].value_std_error(),
            exact,
            &format!("floor ({x}, {y})"),
        );
    }
    for (k, &(x, y)) in ceiling_points.iter().enumerate() {
        // Heights below the ceiling: [h - 2.0, h - 0.5].
        let exact = PI * 0.3 * 1000.0 * perpendicular(1.0 - x, 3.0 - x, h - 2.0, h - 0.5, y);
        let got = &v[floor_points.len() + k];
        assert_close(
            got.value(),
            got.value_std_error(),
            exact,
            &format!("ceiling ({x}, {y})"),
        );
    }
}

#[test]
fn a_skylit_room_agrees_with_the_path_traced_reference_and_gives_daylight_factors() {
    // Reflecting walls: the interreflected light through the pipeline against the independent
    // path tracer, which meets the sky only where its walks escape through the opening.
    let mut surfaces = roof_opening_room();
    for s in &mut surfaces {
        *s = s.replace("\"black\"", "\"w\"");
    }
    let points: Vec<(DVec3, DVec3)> = vec![
        (DVec3::new(1.75, 2.0, 0.0), DVec3::Z),
        (DVec3::new(0.5, 0.5, 0.0), DVec3::Z),
        (DVec3::new(3.999, 2.0, 1.5), -DVec3::X),
        (DVec3::new(2.0, 1.0, 2.999), -DVec3::Z),
        (DVec3::new(2.0, 0.001, 1.0), DVec3::Y),
    ];
    let text = scene_text(
        &surfaces,
        r#"{"type": "overcast", "horizontal_illuminance": 10000}"#,
        &format!(
            r#", "meshing": {{"max_edge": 0.25}}{}"#,
            calc_points(&points)
        ),
    );
    let s = parse(&text).expect("the room");
    let (solved, calc) = values(&s);
    let sources = light::sources(&s, &solved.mesh, &solved.emission);
    let tracer = radiosity::trace::TraceMesh::new(&solved.mesh);
    let reference = radiosity::reference::point_irradiance_reference_lit(
        &solved.mesh,
        &solved.reflectance,
        &solved.emission,
        &sources,
        &tracer,
        &points,
        1 << 16,
        11,
        &|_| {},
    )
    .expect("the reference");
    let mut worst: f64 = 0.0;
    for (k, ((r, rse), v)) in reference.iter().zip(&calc[0].values).enumerate() {
        let (got, want) = (v.value(), radiosity::calc::scalar(*r));
        let se = (v.value_std_error().powi(2) + radiosity::calc::scalar(*rse).powi(2)).sqrt();
        let off = (got - want).abs();
        worst = worst.max(off / want);
        // The pipeline's indirect term carries the radiosity discretisation (max_edge 0.25):
        // within 2% or 4 combined standard errors.
        assert!(
            off <= 0.02 * want || off <= 4.0 * se,
            "point {k} {:?}: {got} vs reference {want} ± {se}",
            points[k].0
        );
    }
    assert!(worst < 0.03, "{worst}");
    // Daylight factors: 100 E / E_out, E_out = 10000.
    let d = radiosity::calc::output::Daylight::of(&s).expect("a sky-lit scene");
    assert!((d.outdoor - 10000.0).abs() < 1e-8 && d.overcast);
    for ((df, dse), v) in d
        .factors(&s.calculations[0], &calc[0])
        .iter()
        .zip(&calc[0].values)
    {
        assert!(
            (df - v.value() / 100.0).abs() < 1e-12
                && (dse - v.value_std_error() / 100.0).abs() < 1e-12
        );
    }
    // A sun as well: no daylight factors, and the reason.
    let mut sunny = s.clone();
    sunny.sun = Some(scene::Sun::new(
        DVec3::new(0.2, 0.1, -1.0),
        radiosity::color::Rgb::splat(5e4),
    ));
    assert!(radiosity::calc::output::Daylight::of(&sunny).is_none());
    assert!(radiosity::calc::output::Daylight::why_not(&sunny).is_some());
}

#[test]
fn bad_skies_are_named_by_key() {
    let floor = [quad("floor", "w", FLOOR)];
    let cases: &[(&str, &str)] = &[
        (r#"{"type": 0, "zenith_luminance": 1}"#, "sky.type"),
        (r#"{"type": 16, "zenith_luminance": 1}"#, "sky.type"),
        (r#"{"type": 2.5, "zenith_luminance": 1}"#, "sky.type"),
        (r#"{"type": "cloudy", "zenith_luminance": 1}"#, "sky.type"),
        (
            r#"{"type": 1, "zenith_luminance": -1}"#,
            "sky.zenith_luminance",
        ),
        (
            r#"{"type": 1, "zenith_luminance": [1, 1e300, 1]}"#,
            "sky.zenith_luminance",
        ),
        (
            r#"{"type": 1, "horizontal_illuminance": -5}"#,
            "sky.horizontal_illuminance",
        ),
        (r#"{"type": 1}"#, "sky.zenith_luminance"),
        (
            r#"{"type": 1, "zenith_luminance": 1, "horizontal_illuminance": 1}"#,
            "sky.horizontal_illuminance",
        ),
        (r#"{"type": 12, "zenith_luminance": 1}"#, "sky.type"),
        (
            r#"{"type": 12, "zenith_luminance": 1, "sun_altitude": -5, "sun_azimuth": 0}"#,
            "sky.sun_altitude",
        ),
        (
            r#"{"type": 12, "zenith_luminance": 1, "sun_altitude": 30}"#,
            "sky.sun_azimuth",
        ),
        (
            r#"{"type": 1, "zenith_luminance": 1, "ground_reflectance": 1}"#,
            "sky.ground_reflectance",
        ),
        (
            r#"{"type": 1, "zenith_luminance": 1, "ground_reflectance": -0.1}"#,
            "sky.ground_reflectance",
        ),
        (
            r#"{"type": 1, "zenith_luminance": 1, "patch_rays": 0}"#,
            "sky.patch_rays",
        ),
        (
            r#"{"type": 1, "zenith_luminance": 1, "up": [0, 0, 0]}"#,
            "sky.up",
        ),
        (
            r#"{"type": 1, "zenith_luminance": 1, "north": [0, 0, 1]}"#,
            "sky.north",
        ),
    ];
    for (sky, key) in cases {
        let err = parse(&scene_text(&floor, sky, ""))
            .expect_err(sky)
            .to_string();
        assert!(
            err.contains(key) && err.contains("sky.json"),
            "{sky}: {err}"
        );
    }
    // An unknown key is refused by name.
    let err = parse(&scene_text(
        &floor,
        r#"{"type": 1, "zenith_luminance": 1, "turbidity": 3}"#,
        "",
    ))
    .expect_err("unknown key")
    .to_string();
    assert!(err.contains("turbidity"), "{err}");
    // A sky that depends on the sun takes the scene's sun; below the horizon it is an error.
    let text = format!(
        r#"{{"version": 1, "materials": {{"w": {{"reflectance": 0.5}}}}, "surfaces": [{}],
            "sun": {{"direction": [0, 0.5, 1], "illuminance": 1000}},
            "sky": {{"type": 12, "zenith_luminance": 1}}}}"#,
        floor[0]
    );
    let err = parse(&text).expect_err("sun below the horizon").to_string();
    assert!(
        err.contains("sky.type") && err.contains("below the horizon"),
        "{err}"
    );
    // The sky's own sun position in a scene with a sun is refused.
    let text = text.replace("[0, 0.5, 1]", "[0, 0.5, -1]").replace(
        r#""zenith_luminance": 1}"#,
        r#""zenith_luminance": 1, "sun_altitude": 30, "sun_azimuth": 10}"#,
    );
    let err = parse(&text).expect_err("two suns").to_string();
    assert!(err.contains("sky.sun_altitude"), "{err}");
}
