//! Glazing in transport (issue 16 item 3, `radiosity::glazing`): a clear window lets exactly
//! `tau(theta)` of the sun through to points and patches, the panes' transmitted power closes
//! the energy balance, transport factors through glass keep reciprocity and are the kernel
//! times `tau`, a glazed room agrees with the path tracer, scenes without glazing keep their
//! bits, and bad glazing input is refused naming the material and the key. Diffusing panes: a
//! black box under a frosted roof gets exactly `kt pi L` from the roof's back face, energy
//! closes and every solver agrees with two-way coupling, a room behind a diffusing window
//! agrees with the path tracer, and back sides are named, one-sided and emit nothing.

use std::path::Path;

use glam::DVec3;
use radiosity::calc::CalcOptions;
use radiosity::form_factor::closed_form::{element_to_parallel_rectangle, Rect};
use radiosity::form_factor::{self, FormFactorKind, FormFactorParams};
use radiosity::glazing::{self, GlazingKind, Pane};
use radiosity::light;
use radiosity::pipeline::{self, NoProgress, Reconcile, SolveOptions};
use radiosity::scene::{self, Scene, SceneError};
use radiosity::trace::TraceMesh;
use solvers::SolverKind;

use crate::common;

fn parse(text: &str) -> Result<Scene, SceneError> {
    scene::parse_json(text, Path::new("glazing.json"), None)
}

/// The unpolarised Fresnel transmittance of a non-absorbing slab (written out again here, from
/// Born & Wolf's amplitude coefficients, as the tests' independent truth): per polarisation
/// `(1 - R) / (1 + R)`, averaged.
fn slab(c: f64, n: f64) -> f64 {
    let s = (1.0 - c * c).sqrt();
    let t = (s / n).asin();
    let i = c.acos();
    if i == 0.0 {
        let r = ((n - 1.0) / (n + 1.0)).powi(2);
        return (1.0 - r) / (1.0 + r);
    }
    // Fresnel's sine and tangent laws.
    let rs = ((i - t).sin() / (i + t).sin()).powi(2);
    let rp = ((i - t).tan() / (i + t).tan()).powi(2);
    0.5 * ((1.0 - rs) / (1.0 + rs) + (1.0 - rp) / (1.0 + rp))
}

/// A 4 x 4 x 3 closed room (walls facing in) whose south wall (y = 0) has a 2 x 1 window
/// (x 1..3, z 1..2) of material `glass`; `outward` turns the pane's front to the outside.
fn window_room(wall: &str, glass: &str, outward: bool, extra: &str) -> String {
    let q = |name: &str, m: &str, c: [[f64; 3]; 4]| {
        format!(r#"{{"name": "{name}", "material": "{m}", "polygon": {c:?}}}"#)
    };
    let pane = if outward {
        [
            [1.0, 0.0, 1.0],
            [3.0, 0.0, 1.0],
            [3.0, 0.0, 2.0],
            [1.0, 0.0, 2.0],
        ]
    } else {
        [
            [1.0, 0.0, 1.0],
            [1.0, 0.0, 2.0],
            [3.0, 0.0, 2.0],
            [3.0, 0.0, 1.0],
        ]
    };
    let surfaces = [
        q(
            "floor",
            "wall",
            [[0., 0., 0.], [4., 0., 0.], [4., 4., 0.], [0., 4., 0.]],
        ),
        q(
            "ceiling",
            "wall",
            [[0., 0., 3.], [0., 4., 3.], [4., 4., 3.], [4., 0., 3.]],
        ),
        q(
            "north",
            "wall",
            [[0., 4., 0.], [4., 4., 0.], [4., 4., 3.], [0., 4., 3.]],
        ),
        q(
            "west",
            "wall",
            [[0., 0., 0.], [0., 4., 0.], [0., 4., 3.], [0., 0., 3.]],
        ),
        q(
            "east",
            "wall",
            [[4., 0., 0.], [4., 0., 3.], [4., 4., 3.], [4., 4., 0.]],
        ),
        q(
            "south left",
            "wall",
            [[0., 0., 0.], [0., 0., 3.], [1., 0., 3.], [1., 0., 0.]],
        ),
        q(
            "south right",
            "wall",
            [[3., 0., 0.], [3., 0., 3.], [4., 0., 3.], [4., 0., 0.]],
        ),
        q(
            "sill",
            "wall",
            [[1., 0., 0.], [1., 0., 1.], [3., 0., 1.], [3., 0., 0.]],
        ),
        q(
            "lintel",
            "wall",
            [[1., 0., 2.], [1., 0., 3.], [3., 0., 3.], [3., 0., 2.]],
        ),
        q("window", "glass", pane),
    ];
    let mut surfaces = surfaces.to_vec();
    if extra.contains("\"lights\"") {
        // With a light outside: a ground in front of the window, seen through it.
        surfaces.push(q(
            "ground",
            "wall",
            [[-2., -6., 0.], [6., -6., 0.], [6., 0., 0.], [-2., 0., 0.]],
        ));
    }
    format!(
        r#"{{"version": 1, "materials": {{"wall": {wall}, "glass": {glass}}},
            "surfaces": [{}], "meshing": {{"max_edge": 0.5}} {extra}}}"#,
        surfaces.join(",")
    )
}

const SUN: [f64; 3] = [0.2, 0.7, -0.5];

fn sun_key(e: f64) -> String {
    format!(r#", "sun": {{"direction": {SUN:?}, "illuminance": {e}}}"#)
}

fn calc(s: &Scene, solved: &pipeline::Solved) -> Vec<radiosity::calc::CalculationResult> {
    pipeline::calculation_stage(s, solved, &CalcOptions::default(), &NoProgress)
}

#[test]
fn a_clear_window_lets_exactly_tau_theta_of_the_sun_through() {
    let d = DVec3::from_array(SUN).normalize();
    // Points on the black floor: in the spot (the window's centre along d) and in the shade.
    let centre = DVec3::new(2.0, 0.0, 1.5);
    let lit = centre + d * (-centre.z / d.z);
    let shade = DVec3::new(0.5, 3.5, 0.0);
    let points = format!(
        r#", "calculations": [{{"name": "pts", "points": [{{"position": {:?}, "normal": [0, 0, 1]}},
            {{"position": {:?}, "normal": [0, 0, 1]}}]}}]"#,
        lit.to_array(),
        shade.to_array()
    );
    let (kt, n) = (0.8, 1.5);
    for (law, expected_tau) in [
        ("clear", kt * slab(d.y, n) / slab(1.0, n)),
        ("cie171", kt * glazing::cie171_polynomial(d.y) / 0.87881),
    ] {
        let glass = format!(
            r#"{{"reflectance": 0, "transmission": {kt}, "ior": {n}, "glazing": "{law}"}}"#
        );
        let text = window_room(
            r#"{"reflectance": 0}"#,
            &glass,
            true,
            &format!("{}{points}", sun_key(1000.0)),
        );
        let s = parse(&text).expect("the room");
        let solved = common::solve(&s, &SolveOptions::default());
        let values = &calc(&s, &solved)[0].values;
        // E = E_n tau(theta) cos(theta'): theta from the pane's normal (y), theta' the floor's.
        let want = 1000.0 * expected_tau * -d.z;
        let got = values[0].irradiance[0];
        assert!((got - want).abs() <= 1e-12 * want, "{law}: {got} vs {want}");
        assert_eq!(values[1].irradiance[0], 0.0, "{law}: the shade");
        // The panes' front meets the sun: the first shot's power through the aperture,
        // E_n cos(theta) A_win tau, lands on the floor; all of the aperture's E_n cos(theta)
        // A_win is absorbed (the pane's 1 - tau and the floor's tau: the interior is black).
        let shot = solved.direct.as_ref().expect("a first shot");
        let aperture = 1000.0 * d.y * 2.0;
        let e = &solved.energy;
        assert!(
            (e.absorbed[0] - aperture).abs() <= 1e-9 * aperture,
            "{law}: absorbed {:?} vs {aperture}",
            e.absorbed
        );
        assert_eq!(e.transmitted, shot.transmitted);
        // What the pane passed on is what the floor received (measured 0.67% low, clear:
        // 1250.73 against 1259.16; the stratified estimate of the spot's edge patches).
        let through = aperture * expected_tau;
        assert!(
            (e.transmitted[0] - through).abs() <= 0.01 * through,
            "{law}: transmitted {:?} vs {through}",
            e.transmitted
        );
        let incident = e.absorbed + e.reflected + e.transmitted;
        assert!((e.incident()[0] - incident[0]).abs() <= 1e-12 * incident[0]);
        assert!((shot.incident[0] - (aperture + e.transmitted[0])).abs() <= 1e-9 * aperture);
        assert!(e.relative_imbalance() < 1e-12, "{e:?}");
    }
}

#[test]
fn the_energy_balance_closes_in_a_reflective_room_with_a_window() {
    // Light inside meets the pane's front and leaves through it: the rows' transmitted power.
    let text = window_room(
        r#"{"reflectance": 0.6}"#,
        r#"{"reflectance": 0.1, "transmission": 0.8, "ior": 1.5}"#,
        false,
        &sun_key(1000.0),
    );
    let s = parse(&text).expect("the room");
    let options = SolveOptions {
        solver: SolverKind::Lu,
        reconcile: Reconcile::Reciprocity,
        ..SolveOptions::default()
    };
    let solved = common::solve(&s, &options);
    let e = &solved.energy;
    // Measured: 0 (the report prints 0.0; LU and reciprocal rows).
    assert!(e.relative_imbalance() < 1e-9, "{e:?}");
    assert!(e.transmitted[0] > 0.0 && e.direct_transmitted == light_zero());
    assert!(e.absorbed[0] > 0.0 && e.escaped[0] > 0.0);
    // Reflected + transmitted + absorbed = incident = sum_i A_i H_i.
    let incident: f64 = (0..solved.mesh.patches.len())
        .map(|i| solved.mesh.patches[i].area * solved.irradiance[i][0])
        .sum();
    let sum = e.absorbed[0] + e.reflected[0] + e.transmitted[0];
    assert!(
        (sum - incident).abs() <= 1e-9 * incident,
        "{sum} vs {incident}"
    );
    // The sun's power entering (the pane's back meets it: nothing double counted) is
    // absorbed inside or leaves through the window again.
    let input = e.input()[0];
    assert!(((e.absorbed[0] + e.escaped[0]) / input - 1.0).abs() < 1e-9);
}

fn light_zero() -> radiosity::color::Rgb {
    radiosity::color::Rgb::ZERO
}

/// Two parallel unit squares 1 apart with a pane of clear glass (ior 1: `tau = k_t` at every
/// angle) halfway between, all faces toward each other except the pane's (either way).
fn plates_with_pane(kt: f64) -> (meshing::Mesh, Vec<Pane>) {
    use meshing::{mesh_surfaces, MeshOptions, Polygon, SurfaceFaces};
    let square = |z: f64, up: bool| {
        let mut c = vec![
            DVec3::new(0.0, 0.0, z),
            DVec3::new(1.0, 0.0, z),
            DVec3::new(1.0, 1.0, z),
            DVec3::new(0.0, 1.0, z),
        ];
        if !up {
            c.reverse();
        }
        SurfaceFaces {
            faces: vec![Polygon::new(c).expect("a square")],
        }
    };
    // A pane larger than the plates, so every line between them crosses it.
    let pane = SurfaceFaces {
        faces: vec![Polygon::new(vec![
            DVec3::new(-2.0, -2.0, 0.5),
            DVec3::new(3.0, -2.0, 0.5),
            DVec3::new(3.0, 3.0, 0.5),
            DVec3::new(-2.0, 3.0, 0.5),
        ])
        .expect("the pane")],
    };
    let mesh = mesh_surfaces(
        &[square(0.0, true), square(1.0, false), pane],
        &MeshOptions {
            max_edge: 10.0,
            imprint: None,
            ..MeshOptions::default()
        },
    )
    .expect("mesh");
    let panes = mesh
        .patches
        .iter()
        .map(|p| {
            if p.surface.0 == 2 {
                Pane::new(GlazingKind::Clear, radiosity::color::Rgb::splat(kt), 1.0)
            } else {
                Pane::Opaque
            }
        })
        .collect();
    (mesh, panes)
}

#[test]
fn transport_factors_through_a_pane_are_tau_times_the_kernel_and_reciprocal() {
    let kt = 0.7;
    let (mesh, panes) = plates_with_pane(kt);
    let trace = TraceMesh::with_panes(&mesh, panes);
    let howell = form_factor::closed_form::parallel_rectangles_aligned(1.0, 1.0, 1.0);
    let (a, b) = (0usize, 1usize);
    assert_eq!(
        (mesh.patches[a].surface.0, mesh.patches[b].surface.0),
        (0, 1)
    );
    let n = mesh.patches.len();
    // The analytic kernel behind transmittance-weighted shadow rays: k_t F exactly, both ways.
    let analytic = form_factor::make_method(
        &FormFactorParams {
            kind: FormFactorKind::Analytic,
            ..FormFactorParams::default()
        },
        &mesh,
        &trace,
        &[],
    )
    .expect("analytic");
    let (mut ra, mut rb) = (vec![0.0; n], vec![0.0; n]);
    let ea = analytic.row(a, &mut ra);
    let eb = analytic.row(b, &mut rb);
    assert!(
        (ra[b] - kt * howell).abs() <= 1e-9,
        "{} vs {}",
        ra[b],
        kt * howell
    );
    let (area_a, area_b) = (mesh.patches[a].area, mesh.patches[b].area);
    assert!((area_a * ra[b] - area_b * rb[a]).abs() <= 1e-15);
    // The pane's front faces up: light from plate b (above) meets it, and what it passes on is
    // k_t F(b -> a); light from a meets its black back (in no irradiance, nothing counted).
    assert!(ea.transport && eb.transport && ea.transmitted == 0.0);
    assert!((eb.transmitted - kt * howell).abs() <= 1e-9, "{eb:?}");
    // Monte Carlo: each ray from b meets the pane's front (counted for it), goes on with tau.
    let mc = form_factor::make_method(
        &FormFactorParams {
            kind: FormFactorKind::MonteCarlo,
            rays_per_patch: 65_536,
            exact_emitters: false,
            ..FormFactorParams::default()
        },
        &mesh,
        &trace,
        &[],
    )
    .expect("montecarlo");
    let mut row = vec![0.0; n];
    let est = mc.row(b, &mut row);
    let pane: f64 = (2..n).map(|j| row[j]).sum();
    // Most rays from b meet the (5 x 5) pane 0.5 below (measured 0.967).
    assert!(pane > 0.9 && pane < 1.0, "{pane}");
    let se = (kt * howell * (1.0 - kt * howell) / 65_536.0).sqrt();
    assert!(
        (row[a] - kt * howell).abs() <= 4.0 * se,
        "{} vs {} ± {se}",
        row[a],
        kt * howell
    );
    assert!(est.transport && !est.closed && est.row_sum > 1.0);
    // The sum counts the pane's hits and again what lands through it; every ray meeting the
    // pane passes on k_t.
    assert!((est.row_sum - (pane + row[a])).abs() < 1e-12);
    assert!((est.transmitted - kt * pane).abs() < 1e-12, "{est:?}");
    // Reconciliation leaves a transport row's sum alone and makes the pair reciprocal.
    let mut dense = solvers::DenseMatrix::zeros(n);
    for i in 0..n {
        let mut r = vec![0.0; n];
        mc.row(i, &mut r);
        dense.row_mut(i).copy_from_slice(&r);
    }
    let kinds = vec![solvers::RowKind::Transport; n];
    let area: Vec<f64> = mesh.patches.iter().map(|p| p.area).collect();
    let weights = mc.transfer_weights().expect("weights");
    let report = solvers::reconcile_dense(&mut dense, &area, &weights, &kinds);
    assert!(report.deviation_after < 1e-14, "{report:?}");
    let sum_b: f64 = dense.row(b).iter().sum();
    assert!(sum_b > 1.0 + 0.5 * kt * howell, "{sum_b}");
}

#[test]
fn a_room_with_a_window_and_a_light_outside_agrees_with_the_path_tracer() {
    // A point light outside the window above a ground seen through it; a reflective interior,
    // a reflecting pane. Points see the ground through the window (the gather and the form
    // factors through glass) and the light through it (the shadow rays' transmittance).
    // Patches of 0.25: at 0.5 the piecewise-constant ground seen through the window is 2.9%
    // low at point 5 (measured), at 0.25 every point is within 0.6%; 1% besides both stated
    // errors (measured: every point within 0.6%, the one looking out through the window at
    // the ground 0.15%).
    window_room_against_the_path_tracer(
        r#"{"reflectance": 0.1, "transmission": 0.8, "ior": 1.5}"#,
        DVec3::new(2.0, 3.0, 2.999),
        -DVec3::Z,
        3,
        0.01,
    );
}

/// The 4 x 4 x 3 window room (reflectance 0.5) with a point light outside above a ground, its
/// window of material `glass`: seven points (six inside, the last at `last`, `last_normal`)
/// from the calculation stage against the path tracer (65,536 walks, `seed`), within 4
/// combined standard errors plus `band` of the reference.
fn window_room_against_the_path_tracer(
    glass: &str,
    last: DVec3,
    last_normal: DVec3,
    seed: u64,
    band: f64,
) {
    let points: Vec<(DVec3, DVec3)> = vec![
        (DVec3::new(2.0, 1.5, 0.0), DVec3::Z),
        (DVec3::new(1.0, 3.0, 0.0), DVec3::Z),
        (DVec3::new(2.0, 3.999, 1.5), -DVec3::Y),
        (DVec3::new(2.0, 2.0, 2.999), -DVec3::Z),
        (DVec3::new(0.001, 1.0, 1.0), DVec3::X),
        (DVec3::new(2.0, 0.5, 1.5), -DVec3::Y),
        (last, last_normal),
    ];
    let text = window_room(
        r#"{"reflectance": 0.5}"#,
        glass,
        false,
        &format!(
            r#", "lights": [{{"position": [2.0, -1.0, 2.5], "intensity": 40}}],
                "calculations": [{{"name": "pts", "points": [{}]}}]"#,
            common::points_json(&points)
        ),
    );
    let s = parse(&text).expect("the room");
    let options = SolveOptions {
        max_edge: Some(0.25),
        ..SolveOptions::default()
    };
    let solved = common::solve(&s, &options);
    let values = &calc(&s, &solved)[0].values;
    let sources = light::sources(&s, &solved.mesh, &solved.emission);
    let trace = TraceMesh::with_panes(&solved.mesh, glazing::patch_panes(&s, &solved.mesh));
    let reference = radiosity::reference::point_irradiance_reference_lit(
        &solved.mesh,
        &solved.reflectance,
        &solved.emission,
        &sources,
        &trace,
        &points,
        65_536,
        seed,
        &|_| {},
    )
    .expect("the reference");
    for (k, ((h, se), v)) in reference.iter().zip(values).enumerate() {
        let (want, got) = (h[0], v.irradiance[0]);
        assert!(
            want > 0.0 && se[0] < 0.02 * want,
            "point {k}: {want} ± {se:?}"
        );
        let sigma = se[0].hypot(v.std_error[0]);
        assert!(
            (got - want).abs() <= 4.0 * sigma + band * want,
            "point {k}: {got} vs reference {want} ± {} (calc ± {})",
            se[0],
            v.std_error[0]
        );
    }
}

#[test]
fn scenes_without_transport_glazing_keep_their_bits() {
    // An opaque-glazed transmissive material is the old render-only glass: the same solution,
    // bit for bit, as the material without transmission; the trace's transmittance is its
    // visibility.
    let solve = |glass: &str| {
        let s = parse(&window_room(
            r#"{"reflectance": 0.5}"#,
            glass,
            false,
            &sun_key(500.0),
        ))
        .expect("room");
        common::solve(&s, &SolveOptions::default())
    };
    let plain = solve(r#"{"reflectance": 0.1}"#);
    let opaque = solve(r#"{"reflectance": 0.1, "transmission": 0.8, "glazing": "opaque"}"#);
    assert_eq!(plain.radiosity, opaque.radiosity);
    assert_eq!(plain.energy, opaque.energy);
    let clear = solve(r#"{"reflectance": 0.1, "transmission": 0.8}"#);
    assert!(clear.energy.point_lights[0] > 2.0 * plain.energy.point_lights[0]);
    let trace = TraceMesh::new(&plain.mesh);
    let (p, q) = (DVec3::new(2.0, 2.0, 0.0), DVec3::new(2.0, -5.0, 1.5));
    assert!(!trace.has_glazing());
    assert_eq!(trace.transmittance(p, 0, q, 0), light::seen(false));
}

#[test]
fn bad_glazing_is_refused_naming_the_material_and_the_key() {
    let room = |glass: &str| parse(&window_room(r#"{"reflectance": 0.5}"#, glass, false, ""));
    for (glass, key) in [
        (
            r#"{"reflectance": 0.3, "transmission": 0.8}"#,
            "reflectance + mirror + transmission",
        ),
        (
            r#"{"reflectance": 0.1, "transmission": 0.8, "ior": 0.9}"#,
            "ior",
        ),
        (
            r#"{"reflectance": 0.1, "transmission": 0.8, "glazing": "frosted"}"#,
            "glazing",
        ),
        (
            r#"{"reflectance": 0.1, "transmission": [0.8, 0.7, 0.6]}"#,
            "grey",
        ),
    ] {
        let e = room(glass).expect_err(glass);
        let text = e.to_string();
        assert!(
            matches!(&e, SceneError::InvalidOptics { material, .. } if material == "glass"),
            "{glass}: {e:?}"
        );
        assert!(
            text.contains(key) && text.contains("glass"),
            "{glass}: {text}"
        );
    }
    // Tinted glass is fine where transport does not see it.
    room(r#"{"reflectance": 0.1, "transmission": [0.8, 0.7, 0.6], "glazing": "opaque"}"#)
        .expect("render-only tinted glass");
    // The hemicube cannot see through panes; diffusing glazing is not in the solve yet.
    let s = room(r#"{"reflectance": 0.1, "transmission": 0.8}"#).expect("room");
    let options = SolveOptions {
        form_factor: FormFactorParams {
            kind: FormFactorKind::Hemicube,
            ..FormFactorParams::default()
        },
        ..SolveOptions::default()
    };
    let e = pipeline::solve_scene(&s, &options, &NoProgress)
        .err()
        .expect("refused");
    assert!(
        e.to_string().contains("cannot see through clear glazing"),
        "{e}"
    );
    // A diffusing pane's material changed after loading, without its back side: refused
    // naming the surface (the loaders and Scene::new add back sides).
    let mut s = room(r#"{"reflectance": 0.1, "transmission": 0.8}"#).expect("room");
    s.materials[1].optics.glazing = GlazingKind::Diffusing;
    let e = pipeline::solve_scene(&s, &SolveOptions::default(), &NoProgress)
        .err()
        .expect("refused");
    assert!(
        e.to_string().contains("'window'") && e.to_string().contains("back side"),
        "{e}"
    );
    s.add_back_sides();
    assert_eq!(
        s.surfaces.last().map(|b| b.name.as_str()),
        Some("window (back)")
    );
    common::solve(&s, &SolveOptions::default());
}

#[test]
fn the_sample_window_room_solves_with_light_through_its_window() {
    let s = scene::load(Path::new("data/scenes/window_room.json")).expect("the sample");
    let solved = common::solve(&s, &SolveOptions::default());
    assert!(solved.energy.point_lights[0] > 0.0);
    let values = &calc(&s, &solved)[0].values;
    let best = values.iter().map(|v| v.irradiance[0]).fold(0.0, f64::max);
    // The sun spot on the work plane: E_n tau(theta) cos(theta') and some interreflection.
    let d = DVec3::new(0.25, 0.75, -0.6).normalize();
    let spot = 80_000.0 * 0.85 * glazing::cie171_polynomial(d.y) / 0.87881 * -d.z;
    assert!(best > spot && best < 1.1 * spot, "{best} vs {spot}");
}

/// A closed black 2 x 2 x 2 box (walls facing in) whose roof is the pane `roof` (material
/// `opal`), front up, under a uniform sky of luminance 1000 cd/m^2, with calculation points
/// on the floor at (1, 1) and (0.5, 0.5).
fn frosted_box(opal: &str, max_edge: f64) -> Scene {
    let text = format!(
        r#"{{"version": 1, "name": "frosted box", "units": "photometric", "length_unit": "m",
            "meshing": {{"max_edge": {max_edge}}},
            "materials": {{"black": {{"reflectance": 0.0}}, "opal": {opal}}},
            "surfaces": [
              {{"name": "floor", "material": "black", "polygon": [[0,0,0],[2,0,0],[2,2,0],[0,2,0]]}},
              {{"name": "s", "material": "black", "polygon": [[0,0,0],[0,0,2],[2,0,2],[2,0,0]]}},
              {{"name": "n", "material": "black", "polygon": [[0,2,0],[2,2,0],[2,2,2],[0,2,2]]}},
              {{"name": "w", "material": "black", "polygon": [[0,0,0],[0,2,0],[0,2,2],[0,0,2]]}},
              {{"name": "e", "material": "black", "polygon": [[2,0,0],[2,0,2],[2,2,2],[2,2,0]]}},
              {{"name": "roof", "material": "opal", "polygon": [[0,0,2],[2,0,2],[2,2,2],[0,2,2]]}}],
            "sky": {{"type": "uniform", "zenith_luminance": 1000}},
            "calculations": [{{"name": "floor points", "points": [
              {{"position": [1, 1, 0], "normal": [0, 0, 1]}},
              {{"position": [0.5, 0.5, 0], "normal": [0, 0, 1]}}]}}]}}"#
    );
    parse(&text).expect("the frosted box")
}

#[test]
fn a_frosted_roof_passes_exactly_kt_pi_l_into_a_black_box() {
    // The roof's top sees the sky alone: H = pi L. Its back face sees black walls (H_back = 0),
    // so B_back = kt pi L and B_top = rho pi L; a floor point receives B_back F(point -> roof),
    // F by Howell B-3 (four corner rectangles). Direct sky light stops at the pane.
    let (kt, rho, l) = (0.5, 0.2, 1000.0);
    let s = frosted_box(
        &format!(r#"{{"reflectance": {rho}, "transmission": {kt}, "glazing": "diffusing"}}"#),
        0.25,
    );
    assert_eq!(s.surfaces.len(), 7);
    assert_eq!(s.surfaces[6].name, "roof (back)");
    assert_eq!(s.surfaces[6].back_of, Some(5));
    let pi = std::f64::consts::PI;
    let f = |x: f64, y: f64| {
        element_to_parallel_rectangle(
            Rect {
                x0: -x,
                x1: 2.0 - x,
                y0: -y,
                y1: 2.0 - y,
            },
            2.0,
        )
    };
    let want = [kt * pi * l * f(1.0, 1.0), kt * pi * l * f(0.5, 0.5)];
    for kind in [
        FormFactorKind::MonteCarlo,
        FormFactorKind::Analytic,
        FormFactorKind::Hemicube,
    ] {
        let options = SolveOptions {
            form_factor: FormFactorParams {
                kind,
                ..FormFactorParams::default()
            },
            ..SolveOptions::default()
        };
        let solved = common::solve(&s, &options);
        let coupling = solved.pane_coupling.expect("coupled");
        assert!(coupling.converged, "{kind:?}: {coupling:?}");
        // Each face of the roof: B = rho H + kt H_twin, to rounding.
        let (front, back) = (
            solved.mesh.surface_patches[5].clone(),
            solved.mesh.surface_patches[6].clone(),
        );
        assert_eq!(front.len(), back.len());
        let mut h_top = 0.0;
        for (i, j) in front.clone().zip(back) {
            let (i, j) = (i as usize, j as usize);
            let b_back = kt * solved.irradiance[i][0] + rho * solved.irradiance[j][0];
            assert!(
                (solved.radiosity[j][0] - b_back).abs() <= 1e-9 * b_back,
                "{kind:?}"
            );
            assert!(
                solved.irradiance[j][0].abs() < 1e-9,
                "{kind:?}: black walls"
            );
            assert_eq!(solved.emission[j][0], 0.0);
            h_top += solved.irradiance[i][0] / front.len() as f64;
        }
        // The sky's first shot on the top, 256 stratified rays per patch.
        assert!((h_top / (pi * l) - 1.0).abs() < 2e-3, "{kind:?}: {h_top}");
        // The points sample the uniform back face by the exact kernel (a secondary source,
        // `light::Light::Panes`): exact up to the top's first shot, which is exact here (every
        // stratified ray of an open horizontal patch sees the uniform sky).
        let values = &calc(&s, &solved)[0].values;
        for (v, want) in values.iter().zip(want) {
            let got = v.irradiance[0];
            assert!(
                (got - want).abs() <= 1e-9 * want,
                "{kind:?}: {got} ± {} vs {want}",
                v.std_error[0]
            );
        }
    }
}

#[test]
fn diffusing_panes_conserve_energy_and_every_solver_agrees() {
    // A diffusing window between a reflective room (sun and a light outside) and a ground:
    // both faces see reflecting surfaces, so light crosses the pane back and forth and the
    // coupling contracts (ratio > 0). Analytic factors are reciprocal: the balance closes to
    // rounding; every solver reaches the same B.
    let text = window_room(
        r#"{"reflectance": 0.6}"#,
        r#"{"reflectance": 0.15, "transmission": 0.7, "glazing": "diffusing"}"#,
        false,
        &format!(
            r#"{}, "lights": [{{"position": [2.0, -1.0, 2.5], "intensity": 40}}]"#,
            sun_key(1000.0)
        ),
    );
    let s = parse(&text).expect("the room");
    let solve = |solver: SolverKind| {
        let options = SolveOptions {
            solver,
            form_factor: FormFactorParams {
                kind: FormFactorKind::Analytic,
                ..FormFactorParams::default()
            },
            ..SolveOptions::default()
        };
        common::solve(&s, &options)
    };
    let lu = solve(SolverKind::Lu);
    let e = &lu.energy;
    let c = lu.pane_coupling.expect("coupled");
    // The balance closes to the coupling's stated error (the last solve's source carried the
    // previous iterate's transmitted light). Measured: 2.4e-8 against a stated 1.1e-7 after
    // 4 solves (contraction 0.005).
    assert!(
        e.relative_imbalance() <= c.estimated_error,
        "{:e} vs {c:?}: {e:?}",
        e.relative_imbalance()
    );
    assert!(e.diffusely_transmitted[0] > 0.02 * e.input()[0], "{e:?}");
    let incident: f64 = (0..lu.mesh.patches.len())
        .map(|i| lu.mesh.patches[i].area * lu.irradiance[i][0])
        .sum();
    let sum = e.absorbed[0] + e.reflected[0] + e.transmitted[0];
    assert!(
        (sum - incident).abs() <= 1e-9 * incident,
        "{sum} vs {incident}"
    );
    assert!(c.converged && c.iterations >= 3, "{c:?}");
    assert!(c.ratio.is_some_and(|q| q > 0.0 && q < 0.7), "{c:?}");
    assert!(lu.solution.residual < 1e-6, "{}", lu.solution.residual);
    let max_b = lu.radiosity.iter().map(|b| b[0]).fold(0.0, f64::max);
    for kind in [
        SolverKind::GaussSeidel,
        SolverKind::Jacobi,
        SolverKind::Shooting,
        SolverKind::Krylov,
    ] {
        let other = solve(kind);
        let d = other
            .radiosity
            .iter()
            .zip(&lu.radiosity)
            .map(|(a, b)| (a[0] - b[0]).abs())
            .fold(0.0, f64::max);
        assert!(d <= 2e-5 * max_b, "{kind:?}: {d} of {max_b}");
        assert!(other.solution.converged, "{kind:?}");
    }
}

#[test]
fn a_room_behind_a_diffusing_window_agrees_with_the_path_tracer() {
    // The clear-window room above with a diffusing pane: the light outside and the ground
    // reach the room only through the pane's back face; the path tracer passes on kt at each
    // pane face it meets (a diffuse transmission event), independent of the coupled solve.
    // The last point is outside, on the ground. Measured: every point within 1.2% (at most
    // 2.4 of the path tracer's standard errors, about 1.3% here: light enters only by walks
    // that find the pane).
    window_room_against_the_path_tracer(
        r#"{"reflectance": 0.1, "transmission": 0.8, "glazing": "diffusing"}"#,
        DVec3::new(2.0, -0.5, 0.0),
        DVec3::Z,
        5,
        0.02,
    );
}

#[test]
fn back_sides_are_named_apart_emit_nothing_and_are_met_from_their_side() {
    // An emitting diffusing panel (a luminous ceiling) beside a surface already named like
    // its back side: the back gets the next free name and no emission; rays meet the face on
    // their side; the renderer does not refract through diffusing glass.
    let text = r#"{"version": 1,
        "materials": {"panel": {"reflectance": 0.2, "transmission": 0.5, "emission": [10, 10, 10],
                                "glazing": "diffusing"},
                      "white": {"reflectance": 0.5}},
        "surfaces": [
          {"name": "panel", "material": "panel", "polygon": [[0,0,1],[0,1,1],[1,1,1],[1,0,1]]},
          {"name": "panel (back)", "material": "white", "polygon": [[0,0,0],[1,0,0],[1,1,0],[0,1,0]]}],
        "meshing": {"max_edge": 0.5}}"#;
    let s = parse(text).expect("the panel");
    // Batch lighting groups: the back side emits nothing, so a grouped panel adds no
    // ungrouped source.
    let grouped = parse(&text.replace(
        r#""name": "panel", "material": "panel","#,
        r#""name": "panel", "material": "panel", "group": "luminous ceiling","#,
    ))
    .expect("the grouped panel");
    let (groups, ungrouped) = radiosity::batch::manifest::scene_groups(&grouped);
    assert_eq!(groups.into_iter().collect::<Vec<_>>(), ["luminous ceiling"]);
    assert!(!ungrouped);
    assert_eq!(s.surfaces.len(), 3);
    assert_eq!(s.surfaces[2].name, "panel (back 2)");
    assert_eq!(s.surfaces[2].back_of, Some(0));
    assert!(!s.materials[0].optics.is_specular());
    let solved = common::solve(&s, &SolveOptions::default());
    let (front, back) = (
        solved.mesh.surface_patches[0].clone(),
        solved.mesh.surface_patches[2].clone(),
    );
    assert_eq!(front.len(), 4);
    assert_eq!(back.len(), 4);
    for (i, j) in front.zip(back) {
        let (p, q) = (
            &solved.mesh.patches[i as usize],
            &solved.mesh.patches[j as usize],
        );
        assert!((p.normal + q.normal).length() < 1e-12);
        assert!((p.centroid - q.centroid).length() < 1e-12 && p.area == q.area);
        assert_eq!(solved.emission[i as usize][0], 10.0);
        assert_eq!(solved.emission[j as usize][0], 0.0);
        // The panel faces down to the floor; its back side sees nothing above: H_back = 0, so
        // B_back = kt H_front.
        assert!(solved.irradiance[j as usize][0].abs() < 1e-12);
        let b_back = 0.5 * solved.irradiance[i as usize][0];
        assert!((solved.radiosity[j as usize][0] - b_back).abs() <= 1e-9 * b_back);
    }
    let trace = TraceMesh::with_panes(&solved.mesh, glazing::patch_panes(&s, &solved.mesh));
    let ray = |z: f64, dz: f64| {
        let hit = trace
            .closest_hit(
                &radiosity::trace::Ray::new(DVec3::new(0.3, 0.3, z), DVec3::new(0.0, 0.0, dz)),
                0.0,
                10.0,
            )
            .expect("a hit");
        (
            solved.mesh.patches[trace.patch_of(hit.prim) as usize]
                .surface
                .0,
            hit.front,
        )
    };
    assert_eq!(
        ray(2.0, -1.0),
        (2, true),
        "from above: the panel's back side"
    );
    assert_eq!(ray(0.5, 1.0), (0, true), "from below: its front");
    assert_eq!(ray(-1.0, 1.0), (1, false), "the floor's back first");
}
