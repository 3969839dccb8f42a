//! Rendering: final gathering against the closed form, Gouraud against gather on smooth
//! regions, the Cornell box in every mode, files, determinism and the command line.

use std::sync::OnceLock;

use glam::DVec3;
use radiosity::color::Rgb;
use radiosity::form_factor::closed_form::{element_to_parallel_rectangle, Rect};
use radiosity::pipeline::{NoProgress, SolveOptions, Solved};
use radiosity::render::{
    camera_for, Accel, Camera, Image, RenderMode, RenderOptions, Rendered, Renderer,
    SpecularSphere, Sphere,
};
use radiosity::sampling::Pcg32;
use radiosity::scene::{self, Scene};
use radiosity::trace::Ray;

use crate::common;

const E: f64 = 10.0;
const RHO: f64 = 0.5;

/// A 4 x 4 floor (y = 0, facing up, reflectance 0.5) under a 1 x 1 emitter at height 1
/// facing down (E = 10, reflectance `rho_lamp`), both meshed at `max_edge`.
fn plate_scene(rho_lamp: f64, max_edge: f64) -> (Scene, Solved) {
    let dir = common::tempdir();
    let text = format!(
        r#"{{"name": "plate",
  "materials": {{"floor": {{"reflectance": [{RHO}, {RHO}, {RHO}]}},
                 "lamp": {{"reflectance": [{rho_lamp}, {rho_lamp}, {rho_lamp}], "emission": [{E}, {E}, {E}]}}}},
  "surfaces": [
    {{"name": "floor", "material": "floor", "polygon": [[-2,0,-2],[-2,0,2],[2,0,2],[2,0,-2]]}},
    {{"name": "lamp", "material": "lamp", "polygon": [[-0.5,1,-0.5],[0.5,1,-0.5],[0.5,1,0.5],[-0.5,1,0.5]]}}
  ],
  "meshing": {{"max_edge": {max_edge}}},
  "camera": {{"position": [0, 3, -4], "look_at": [0, 0, 0], "fov_deg": 50, "width": 48, "height": 32}}
}}"#
    );
    let path = common::write(dir.path(), "plate.json", &text);
    let scene = common::load(&path);
    let solved = common::solve(&scene, &SolveOptions::default());
    (scene, solved)
}

/// `rho E F / pi` at floor point `(x, 0, z)`, F from Howell B-3 by superposition.
fn plate_exact(x: f64, z: f64) -> f64 {
    let r = Rect {
        x0: -0.5 - x,
        x1: 0.5 - x,
        y0: -0.5 - z,
        y1: 0.5 - z,
    };
    RHO * E * element_to_parallel_rectangle(r, 1.0) / std::f64::consts::PI
}

fn options(mode: RenderMode) -> RenderOptions {
    RenderOptions {
        mode,
        ..RenderOptions::default()
    }
}

/// Final gather of the plate: the radiance seen at floor points (under the lamp, at its edge,
/// far off axis) is `rho E F / pi` within 3 stated standard errors plus 1e-9 relative. The
/// lamp reflects nothing and the floor cannot see itself, so the indirect term is exactly 0;
/// the lamp is wholly visible, so the direct term is the exact kernel and the stated noise is
/// 0 too: what is checked is the kernel, the emitter bookkeeping and the noise statement.
#[test]
fn final_gather_of_a_plate_matches_the_closed_form() {
    let (scene, solved) = plate_scene(0.0, 0.25);
    let renderer =
        Renderer::new(&scene, &solved, options(RenderMode::Gather)).expect("valid options");
    let eye = DVec3::new(0.3, 0.7, -3.0);
    for (x, z) in [
        (0.0, 0.0),
        (0.1, -0.2),
        (0.5, 0.5),
        (-0.9, 0.3),
        (1.7, -1.2),
        (-1.95, 1.9),
    ] {
        let target = DVec3::new(x, 0.0, z);
        let ray = Ray::new(eye, (target - eye).normalize());
        let s = renderer.radiance(&ray, &mut Pcg32::new(1, 0));
        let exact = plate_exact(x, z);
        for c in 0..3 {
            let se = s.variance[c].sqrt();
            let err = (s.radiance[c] - exact).abs();
            assert!(
                err <= 3.0 * se + 1e-9 * exact,
                "floor point ({x}, {z}) channel {c}: gather {} vs rho E F / pi = {exact} \
                 (error {err:.3e}, stated std error {se:.3e})",
                s.radiance[c]
            );
        }
        assert!(s.gather_rays == 64 && s.shadow_rays > 0, "{s:?}");
    }
}

/// With a reflecting lamp the floor gathers light off the lamp's underside: the radiance is
/// `rho/pi (E F + H_indirect)`, with `H_indirect = rho_lamp * (light the lamp receives)`
/// interpolated. The lamp's reflection must show in the mean of many independent gathers, and
/// each gather's stated error must bound the spread of the gathers without overstating it by
/// more than 2x (the collapsed-strata variance of the stratified hemisphere rays is
/// conservative: measured 1.66x at 16 rays).
#[test]
fn stated_gather_noise_matches_the_observed_spread() {
    let (scene, solved) = plate_scene(0.6, 0.25);
    let opts = RenderOptions {
        gather_rays: 16,
        ..options(RenderMode::Gather)
    };
    let renderer = Renderer::new(&scene, &solved, opts).expect("valid options");
    let eye = DVec3::new(0.3, 0.7, -3.0);
    let target = DVec3::new(0.2, 0.0, 0.1);
    let ray = Ray::new(eye, (target - eye).normalize());
    let (mean, observed, stated) =
        red_spread((0..2000).map(|k| renderer.radiance(&ray, &mut Pcg32::new(7, k))));
    let direct = plate_exact(0.2, 0.1);
    assert!(
        mean > direct * 1.001,
        "the lamp's reflection must add light: mean {mean}, direct {direct}"
    );
    assert!(
        observed <= 1.05 * stated && stated <= 2.0 * observed,
        "observed spread {observed:.4e} vs stated std error {stated:.4e}"
    );
}

/// Penumbra: a black card at half height hides part of the lamp from a floor point, so only
/// the direct term is noisy (the floor sees no lit surface but the lamp, which reflects
/// nothing). Over 1000 gathers with 16 shadow rays the mean matches a 65,536-ray reference
/// within 4 standard errors of the mean (the per-surface estimator is unbiased), and the
/// stated error bounds the observed spread without overstating it by more than 2x (the
/// binomial formula is conservative for stratified rays).
#[test]
fn penumbra_direct_light_is_unbiased_with_an_honest_error() {
    let dir = common::tempdir();
    let text = r#"{"name": "penumbra",
  "materials": {"floor": {"reflectance": [0.5, 0.5, 0.5]},
                "black": {"reflectance": [0, 0, 0]},
                "lamp": {"reflectance": [0, 0, 0], "emission": [10, 10, 10]}},
  "surfaces": [
    {"name": "floor", "material": "floor", "polygon": [[-2,0,-2],[-2,0,2],[2,0,2],[2,0,-2]]},
    {"name": "lamp", "material": "lamp", "polygon": [[-0.5,1,-0.5],[0.5,1,-0.5],[0.5,1,0.5],[-0.5,1,0.5]]},
    {"name": "card", "material": "black", "polygon": [[-1,0.5,-1],[-1,0.5,1],[0,0.5,1],[0,0.5,-1]]}
  ],
  "meshing": {"max_edge": 0.25}
}"#;
    let scene = common::load(&common::write(dir.path(), "penumbra.json", text));
    let solved = common::solve(&scene, &SolveOptions::default());
    // (0.1, 0, 0) sees the lamp over the card's edge at x = 0 down to x = -0.1: a penumbra.
    let eye = DVec3::new(0.1, 0.4, -0.3);
    let ray = Ray::new(eye, (DVec3::new(0.1, 0.0, 0.0) - eye).normalize());
    let radiance = |shadow_rays: u32, seed: u64| {
        Renderer::new(
            &scene,
            &solved,
            RenderOptions {
                shadow_rays,
                gather_rays: 2,
                ..options(RenderMode::Gather)
            },
        )
        .unwrap()
        .radiance(&ray, &mut Pcg32::new(seed, 0))
    };
    let reference = radiance(1 << 16, 99).radiance[0];
    let unblocked = plate_exact(0.1, 0.0);
    assert!(
        reference > 0.2 * unblocked && reference < 0.8 * unblocked,
        "penumbra: {reference} of {unblocked}"
    );
    let runs = 1000;
    let (mean, observed, stated) = red_spread((0..runs).map(|k| radiance(16, k)));
    assert!(
        (mean - reference).abs() < 4.0 * observed / (runs as f64).sqrt() + 1e-3 * reference,
        "mean {mean} vs reference {reference} (spread {observed})"
    );
    assert!(
        observed <= 1.1 * stated && stated <= 2.0 * observed,
        "observed spread {observed:.4e} vs stated std error {stated:.4e}"
    );
}

/// The red channel over repeated samples: the mean, the observed spread (sample standard
/// deviation) and the stated standard error (root mean stated variance).
fn red_spread(samples: impl Iterator<Item = radiosity::render::Sample>) -> (f64, f64, f64) {
    let (mut n, mut sum, mut sum2, mut stated) = (0.0, 0.0, 0.0, 0.0);
    for s in samples {
        n += 1.0;
        sum += s.radiance[0];
        sum2 += s.radiance[0] * s.radiance[0];
        stated += s.variance[0];
    }
    let mean = sum / n;
    let observed = ((sum2 - n * mean * mean) / (n - 1.0)).sqrt();
    (mean, observed, (stated / n).sqrt())
}

fn cornell() -> &'static (Scene, Solved) {
    static CELL: OnceLock<(Scene, Solved)> = OnceLock::new();
    CELL.get_or_init(|| {
        let scene = scene::cornell_box();
        let solved = common::solve(
            &scene,
            &SolveOptions {
                max_edge: Some(40.0),
                ..SolveOptions::default()
            },
        );
        (scene, solved)
    })
}

fn render_cornell(mode: RenderMode, size: u32, gather_rays: u32) -> (Camera, Rendered) {
    let (scene, solved) = cornell();
    let camera = camera_for(scene, solved, Some(size), Some(size));
    let opts = RenderOptions {
        gather_rays,
        ..options(mode)
    };
    let r = Renderer::new(scene, solved, opts)
        .expect("valid options")
        .render(&camera, &NoProgress)
        .expect("renders");
    (camera, r)
}

fn pixel_of(camera: &Camera, p: [f64; 3]) -> (u32, u32) {
    let (x, y) = camera
        .project(DVec3::from_array(p))
        .unwrap_or_else(|| panic!("{p:?} is behind the camera"));
    (x as u32, y as u32)
}

/// On smoothly lit regions of the Cornell box (the back wall's centre and upper middle, the
/// floor in front of the blocks) Gouraud shading of the solution and the final gather agree
/// within 5% per channel (3x3-pixel means; the gather's stated noise there is far smaller).
/// The largest gap, 4.3% at the back wall's upper middle, is Gouraud's discretisation at
/// 40 mm patches: the gather there moves by 0.1% from 4,096 to 16,384 gather rays.
#[test]
fn gouraud_and_gather_agree_on_smooth_regions() {
    let (camera, gouraud) = render_cornell(RenderMode::Gouraud, 64, 1);
    let (_, gather) = render_cornell(RenderMode::Gather, 64, 256);
    for (name, p) in [
        ("back wall centre", [278.0, 274.0, 559.2]),
        ("back wall upper middle", [278.0, 430.0, 559.2]),
        ("floor front centre", [278.0, 0.0, 40.0]),
    ] {
        let (x, y) = pixel_of(&camera, p);
        let a = gouraud.image.mean_around(x, y, 1);
        let b = gather.image.mean_around(x, y, 1);
        let se = gather.std_error.get(x, y);
        for c in 0..3 {
            let rel = (a[c] - b[c]).abs() / b[c];
            assert!(
                rel < 0.05,
                "{name} pixel ({x}, {y}) channel {c}: gouraud {} vs gather {} ({:.2}% apart; \
                 gather std error {:.2e})",
                a[c],
                b[c],
                100.0 * rel,
                se[c]
            );
        }
    }
}

/// Every mode renders the Cornell box with finite, non-negative pixels and the right colours:
/// red wall pixels are redder than green, green wall pixels greener than red, the light is the
/// brightest thing in view, and the image's left side is red (the camera looks down +z).
#[test]
fn cornell_box_renders_in_every_mode() {
    for mode in RenderMode::ALL {
        let (camera, r) = render_cornell(mode, 48, 16);
        let img = &r.image;
        assert!(
            img.pixels()
                .iter()
                .flatten()
                .all(|v| v.is_finite() && *v >= 0.0),
            "{mode:?}: non-finite or negative pixel"
        );
        let (rx, ry) = pixel_of(&camera, [552.0, 274.0, 280.0]);
        let (gx, gy) = pixel_of(&camera, [0.0, 274.0, 280.0]);
        let red = img.mean_around(rx, ry, 1);
        let green = img.mean_around(gx, gy, 1);
        assert!(red[0] > 2.0 * red[1], "{mode:?}: red wall {red:?}");
        assert!(green[1] > 2.0 * green[0], "{mode:?}: green wall {green:?}");
        let (lx, ly) = pixel_of(&camera, [278.0, 548.3, 279.5]);
        let light = img.get(lx, ly)[0];
        let brightest = img.pixels().iter().map(|p| p[0]).fold(0.0, f64::max);
        assert!(
            light >= 0.99 * brightest,
            "{mode:?}: light pixel {light} vs brightest {brightest}"
        );
        assert!(
            rx < 24 && gx >= 24,
            "red wall on the left, green on the right"
        );
        assert!(r.stats.primary_rays == 48 * 48, "{:?}", r.stats);
        if matches!(mode, RenderMode::Patches | RenderMode::Gouraud) {
            assert_eq!(r.stats.rms_std_error, 0.0, "{mode:?} has no sampling noise");
        }
    }
}

/// Images are the same bits for one and for several threads.
#[test]
fn renders_do_not_depend_on_the_thread_count() {
    let render_with = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool")
            .install(|| render_cornell(RenderMode::Gather, 24, 8).1.image)
    };
    assert_eq!(render_with(1), render_with(3));
}

/// The uniform grid gives the BVH's images (same watertight hits): in every mode at most 0.5%
/// of the pixels differ at all (ties on shared edges may pick the neighbouring triangle).
#[test]
fn grid_and_bvh_render_the_same_images() {
    let (scene, solved) = cornell();
    let camera = camera_for(scene, solved, Some(40), Some(40));
    for mode in RenderMode::ALL {
        let render = |accel| {
            let opts = RenderOptions {
                accel,
                gather_rays: 8,
                ..options(mode)
            };
            Renderer::new(scene, solved, opts)
                .expect("valid options")
                .render(&camera, &NoProgress)
                .expect("renders")
        };
        let (a, b) = (render(Accel::Bvh), render(Accel::Grid));
        let differ: Vec<usize> = (0..a.image.pixels().len())
            .filter(|&k| a.image.pixels()[k] != b.image.pixels()[k])
            .collect();
        assert!(
            differ.len() * 200 <= a.image.pixels().len(),
            "{mode:?}: {} of {} pixels differ",
            differ.len(),
            a.image.pixels().len()
        );
        assert_eq!(a.stats.primary_rays, b.stats.primary_rays);
    }
}

/// PNG and PFM files read back: the PNG decodes to the image's 8-bit sRGB bytes, the PFM to
/// the radiance within f32 rounding.
#[test]
fn png_and_pfm_files_read_back() {
    let (_, r) = render_cornell(RenderMode::Gouraud, 20, 1);
    let dir = common::tempdir();
    let k = r.image.auto_exposure();
    let png_path = dir.path().join("c.png");
    r.image.write_png(&png_path, k).expect("writes the PNG");
    let decoder = png::Decoder::new(std::fs::File::open(&png_path).expect("PNG exists"));
    let mut reader = decoder.read_info().expect("PNG header");
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).expect("PNG data");
    assert_eq!((info.width, info.height), (20, 20));
    assert_eq!(&buf[..info.buffer_size()], r.image.to_srgb8(k).as_slice());
    let pfm_path = dir.path().join("c.pfm");
    r.image.write_pfm(&pfm_path).expect("writes the PFM");
    let back = Image::from_pfm(&std::fs::read(&pfm_path).unwrap()).expect("parses");
    for (a, b) in r.image.pixels().iter().zip(back.pixels()) {
        for c in 0..3 {
            assert!((a[c] - b[c]).abs() <= 1e-7 * a[c], "{a:?} vs {b:?}");
        }
    }
}

/// `render` writes NAME.png and NAME.pfm of the requested size; `solve` writes a default
/// PNG; bad image options fail before anything is written.
#[test]
fn cli_render_writes_images_and_rejects_bad_options() {
    let dir = common::tempdir();
    let out = dir.path().join("out");
    let o = common::run_cli(&[
        "render",
        "--max-edge",
        "80",
        "--rays",
        "256",
        "--width",
        "24",
        "--height",
        "16",
        "--gather-rays",
        "4",
        "--mode",
        "gather",
        "--accel",
        "grid",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("render gather: 24x16, grid"), "{stdout}");
    let pfm = Image::from_pfm(&std::fs::read(out.join("cornell_box.pfm")).unwrap()).unwrap();
    assert_eq!((pfm.width(), pfm.height()), (24, 16));
    assert!(out.join("cornell_box.png").exists());
    // The OpenEXR file holds the same f32 radiance as the PFM.
    let exr = exr::prelude::read_first_rgba_layer_from_file(
        out.join("cornell_box.exr"),
        |size, _| {
            (
                size.width(),
                vec![[0.0f32; 3]; size.width() * size.height()],
            )
        },
        |(w, buf): &mut (usize, Vec<[f32; 3]>),
         exr::prelude::Vec2(x, y),
         (r, g, b, _a): (f32, f32, f32, f32)| {
            buf[y * *w + x] = [r, g, b];
        },
    )
    .expect("the EXR reads back");
    let (w, exr_pixels) = &exr.layer_data.channel_data.pixels;
    assert_eq!((*w, exr_pixels.len()), (24, 24 * 16));
    for (k, p) in exr_pixels.iter().enumerate() {
        let want = pfm.pixels()[k].0.map(|v| v as f32);
        assert_eq!(*p, want, "pixel {k}");
    }

    let scene = common::write(
        dir.path(),
        "cube.json",
        &common::closed_cube_json([0.5; 3], [1.0; 3], 0.5),
    );
    let solve_out = dir.path().join("solve");
    let o = common::run_cli(&[
        "solve",
        scene.to_str().unwrap(),
        "--out",
        solve_out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(
        solve_out.join("closed_cube.png").exists(),
        "solve writes a default image"
    );

    let bad_out = dir.path().join("bad");
    for args in [
        vec!["--spp", "0"],
        vec!["--gather-rays", "0"],
        vec!["--width", "0"],
        vec!["--exposure", "-1"],
        vec!["--mode", "phong-ish"],
        vec!["--accel", "kd-tree"],
    ] {
        let mut all = vec![
            "render",
            scene.to_str().unwrap(),
            "--out",
            bad_out.to_str().unwrap(),
            "--quiet",
        ];
        all.extend(args.iter().copied());
        let o = common::run_cli(&all);
        assert!(!o.status.success(), "{args:?} should fail");
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
        assert!(!bad_out.exists(), "{args:?} wrote output");
    }
}

/// A Gouraud renderer of the 40 mm Cornell box with `spheres` in it (none: the plain box).
fn cornell_with(spheres: Vec<SpecularSphere>) -> Renderer<'static> {
    let (scene, solved) = cornell();
    Renderer::new(scene, solved, options(RenderMode::Gouraud))
        .expect("valid options")
        .with_spheres(spheres, 8, 1e-3)
        .expect("valid spheres")
}

fn ball(center: [f64; 3], radius: f64, mirror: f64, transmission: f64) -> SpecularSphere {
    SpecularSphere::new(
        Sphere {
            center: DVec3::from_array(center),
            radius,
        },
        mirror,
        transmission,
        1.5,
    )
}

fn close(a: Rgb, b: Rgb, rel: f64) -> bool {
    (0..3).all(|c| (a[c] - b[c]).abs() <= rel * b[c].abs().max(1e-12))
}

const EYE: [f64; 3] = [278.0, 273.0, -800.0];

/// A mirror sphere (k_r = 0.9) shows the red wall: the radiance along a camera ray that hits
/// its right side is 0.9 times the plain box's radiance along the mirror direction about the
/// analytic normal (computed here, not by the renderer), and that radiance is red.
#[test]
fn mirror_sphere_reflects_the_red_wall() {
    let c = DVec3::new(420.0, 150.0, 250.0);
    let r = 80.0;
    let n = DVec3::new(0.8, 0.0, -0.6);
    let p = c + r * n;
    let eye = DVec3::from_array(EYE);
    let d = (p - eye).normalize();
    let mirrored = d - 2.0 * d.dot(n) * n;
    let plain = cornell_with(Vec::new());
    let expected = plain
        .radiance(&Ray::new(p, mirrored), &mut Pcg32::new(1, 0))
        .radiance;
    assert!(
        expected[0] > 2.0 * expected[1],
        "the mirror direction sees red: {expected:?}"
    );
    let with = cornell_with(vec![ball(c.to_array(), r, 0.9, 0.0)]);
    let got = with
        .radiance(&Ray::new(eye, d), &mut Pcg32::new(1, 0))
        .radiance;
    let want = expected.map(|v| 0.9 * v);
    assert!(
        close(got, want, 1e-6),
        "mirror sphere: {got:?} vs 0.9 x {expected:?}"
    );
}

/// A glass sphere (k_t = 1, ior 1.5) bends a camera ray by the textbook deviation: entering
/// at incidence i it refracts to r = asin(sin i / 1.5), crosses a chord 2 R cos r, and leaves
/// turned by 2 (i - r) toward the centre; the radiance is the plain box's along that exit ray.
#[test]
fn glass_sphere_refracts_by_snells_law() {
    let c = DVec3::new(278.0, 200.0, 300.0);
    let radius = 90.0;
    let eye = DVec3::from_array(EYE);
    // Aim at impact parameter 0.6 R to the right of the centre.
    let axis = (c - eye).normalize();
    let side = axis.cross(DVec3::Y).normalize();
    let d = (c + 0.6 * radius * side - eye).normalize();
    let f = eye - c;
    let b = f.dot(d);
    let t1 = -b - (b * b - f.length_squared() + radius * radius).sqrt();
    let p1 = eye + t1 * d;
    let n1 = (p1 - c) / radius;
    let i = (-d.dot(n1)).acos();
    let r = (i.sin() / 1.5).asin();
    let e = {
        let m = -n1;
        (m - m.dot(d) * d).normalize()
    };
    let inside = (i - r).cos() * d + (i - r).sin() * e;
    let p2 = p1 + 2.0 * radius * r.cos() * inside;
    let out = (2.0 * (i - r)).cos() * d + (2.0 * (i - r)).sin() * e;
    assert!(
        (p2 - c).length() - radius < 1e-9,
        "exit point on the sphere"
    );
    let plain = cornell_with(Vec::new());
    let want = plain
        .radiance(&Ray::new(p2, out), &mut Pcg32::new(1, 0))
        .radiance;
    let with = cornell_with(vec![ball(c.to_array(), radius, 0.0, 1.0)]);
    let got = with
        .radiance(&Ray::new(eye, d), &mut Pcg32::new(1, 0))
        .radiance;
    assert!(
        want.iter().any(|&v| v > 0.0) && close(got, want, 1e-6),
        "glass sphere: {got:?} vs the exit ray's {want:?} (deviation {:.3} deg)",
        (2.0 * (i - r)).to_degrees()
    );
}

/// Total internal reflection: a ray inside a glass sphere meeting the surface past the critical
/// angle (impact parameter 0.9 R: incidence 64 deg > 41.8 deg) stays trapped (every bounce has
/// the same incidence) until the depth limit, so it sees black; along a radius it leaves
/// unbent and sees the plain box.
#[test]
fn total_internal_reflection_traps_grazing_rays() {
    // Clear of the blocks, so that the trapped path meets nothing but the sphere.
    let c = DVec3::new(150.0, 420.0, 150.0);
    let radius = 100.0;
    let with = cornell_with(vec![ball(c.to_array(), radius, 0.0, 1.0)]);
    let grazing = Ray::new(c + 0.9 * radius * DVec3::Y, DVec3::X);
    let trapped = with.radiance(&grazing, &mut Pcg32::new(1, 0)).radiance;
    assert_eq!(trapped, Rgb::BLACK, "trapped by total internal reflection");
    let plain = cornell_with(Vec::new());
    let unblocked = plain.radiance(&grazing, &mut Pcg32::new(1, 0)).radiance;
    assert!(
        unblocked[0] > 0.0,
        "without the sphere the ray sees the box: {unblocked:?}"
    );
    let radial = Ray::new(c, DVec3::new(0.0, 0.0, 1.0));
    let got = with.radiance(&radial, &mut Pcg32::new(1, 0)).radiance;
    let want = plain
        .radiance(
            &Ray::new(c + radius * DVec3::Z, DVec3::Z),
            &mut Pcg32::new(1, 0),
        )
        .radiance;
    assert!(
        want[0] > 0.0 && close(got, want, 1e-6),
        "radial ray: {got:?} vs {want:?}"
    );
    // Invalid spheres are errors, not panics.
    let (scene, solved) = cornell();
    assert!(Renderer::new(scene, solved, RenderOptions::default())
        .unwrap()
        .with_spheres(vec![ball([0.0; 3], 1.0, 0.7, 0.7)], 8, 1e-3)
        .is_err());
}

/// A full render of the box with a mirror and a glass sphere has finite pixels, and the
/// mirror sphere's right side is redder than its left.
#[test]
fn cornell_box_with_spheres_renders() {
    let (scene, solved) = cornell();
    let camera = camera_for(scene, solved, Some(48), Some(48));
    for mode in RenderMode::ALL {
        let r = Renderer::new(
            scene,
            solved,
            RenderOptions {
                gather_rays: 8,
                ..options(mode)
            },
        )
        .unwrap()
        .with_spheres(
            vec![
                ball([400.0, 100.0, 350.0], 100.0, 0.9, 0.0),
                ball([160.0, 100.0, 200.0], 90.0, 0.1, 0.9),
            ],
            8,
            1e-3,
        )
        .unwrap()
        .render(&camera, &NoProgress)
        .unwrap();
        assert!(
            r.image
                .pixels()
                .iter()
                .flatten()
                .all(|v| v.is_finite() && *v >= 0.0),
            "{mode:?}"
        );
    }
}

/// Scene-file spheres reach the renderer: a mirror sphere in a JSON scene renders, and a bad
/// sphere is an error naming the file before anything is written.
#[test]
fn cli_reads_spheres_from_the_scene_file() {
    let dir = common::tempdir();
    let scene = |spheres: &str| {
        format!(
            r#"{{"name": "ball",
  "materials": {{"w": {{"reflectance": [0.5, 0.5, 0.5]}},
                 "lamp": {{"reflectance": [0, 0, 0], "emission": [10, 10, 10]}}}},
  "surfaces": [
    {{"name": "floor", "material": "w", "polygon": [[-2,0,-2],[-2,0,2],[2,0,2],[2,0,-2]]}},
    {{"name": "lamp", "material": "lamp", "polygon": [[-0.5,1,-0.5],[0.5,1,-0.5],[0.5,1,0.5],[-0.5,1,0.5]]}}
  ],
  "meshing": {{"max_edge": 0.5}},
  "camera": {{"position": [0, 1, -4], "look_at": [0, 0.3, 0], "width": 32, "height": 24}},
  "spheres": [{spheres}]
}}"#
        )
    };
    let good = common::write(
        dir.path(),
        "ball.json",
        &scene(r#"{"center": [0, 0.3, 0], "radius": 0.3, "mirror": 0.9}"#),
    );
    let out = dir.path().join("out");
    let o = common::run_cli(&[
        "render",
        good.to_str().unwrap(),
        "--mode",
        "gouraud",
        "--rays",
        "64",
        "--out",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let img = Image::from_pfm(&std::fs::read(out.join("ball.pfm")).unwrap()).unwrap();
    // The same scene without the sphere renders differently.
    let plain_path = common::write(dir.path(), "plain.json", &scene(""));
    let plain_out = dir.path().join("plain");
    let o = common::run_cli(&[
        "render",
        plain_path.to_str().unwrap(),
        "--mode",
        "gouraud",
        "--rays",
        "64",
        "--out",
        plain_out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let plain = Image::from_pfm(&std::fs::read(plain_out.join("ball.pfm")).unwrap()).unwrap();
    assert_ne!(
        img.pixels(),
        plain.pixels(),
        "the sphere changes the picture"
    );

    let bad = common::write(
        dir.path(),
        "bad.json",
        &scene(r#"{"center": [0, 0.3, 0], "radius": -1}"#),
    );
    let bad_out = dir.path().join("bad");
    let o = common::run_cli(&[
        "render",
        bad.to_str().unwrap(),
        "--out",
        bad_out.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(!o.status.success());
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(
        stderr.contains("bad.json") && stderr.contains("radius"),
        "{stderr}"
    );
    assert!(!bad_out.exists(), "output written for a bad sphere");
}

/// Phong mode shades with interpolated vertex normals: across the edge between two facets of
/// a 16-sided prism (22.5 degrees apart, under the 30-degree crease angle, so they share
/// vertices) the gathered radiance jumps with flat normals and is continuous with Phong
/// normals. The prism is convex, the lamp reflects nothing and lies in front of both facets'
/// planes (no shadow-terminator occlusion), so both values are exact (direct light only). On
/// flat surfaces Phong mode equals gather mode.
#[test]
fn phong_normals_remove_facet_jumps() {
    let sides = 16;
    let ring: Vec<[f64; 2]> = (0..sides)
        .map(|k| {
            let a = std::f64::consts::TAU * f64::from(k) / f64::from(sides);
            [a.cos(), a.sin()]
        })
        .collect();
    let faces: Vec<String> = (0..sides as usize)
        .map(|k| {
            let (p, q) = (ring[k], ring[(k + 1) % sides as usize]);
            // Counter-clockwise seen from outside: bottom p, bottom q, top q, top p.
            format!(
                "[[{},0,{}],[{},2,{}],[{},2,{}],[{},0,{}]]",
                p[0], p[1], p[0], p[1], q[0], q[1], q[0], q[1]
            )
        })
        .collect();
    let text = format!(
        r#"{{"name": "prism",
  "materials": {{"w": {{"reflectance": [0.5, 0.5, 0.5]}},
                 "lamp": {{"reflectance": [0, 0, 0], "emission": [10, 10, 10]}}}},
  "surfaces": [
    {{"name": "prism", "material": "w", "faces": [{}]}},
    {{"name": "lamp", "material": "lamp", "polygon": [[2.53,3,1.25],[3.53,3,1.25],[3.53,3,2.25],[2.53,3,2.25]]}}
  ],
  "meshing": {{"max_edge": 0.5}}
}}"#,
        faces.join(", ")
    );
    let dir = common::tempdir();
    let scene = common::load(&common::write(dir.path(), "prism.json", &text));
    let solved = common::solve(&scene, &SolveOptions::default());
    let at = |mode: RenderMode, k: usize, s: f64| {
        let (p, q) = (ring[k], ring[(k + 1) % sides as usize]);
        let point = DVec3::new(p[0] + s * (q[0] - p[0]), 1.0, p[1] + s * (q[1] - p[1]));
        let v = DVec3::new(q[0], 0.0, q[1]);
        let origin = point + 3.0 * v.normalize();
        let r = Renderer::new(&scene, &solved, options(mode)).expect("valid options");
        r.radiance(
            &Ray::new(origin, (point - origin).normalize()),
            &mut Pcg32::new(1, 0),
        )
        .radiance[0]
    };
    // Facets 1 and 2 share the vertex column at ring[2]; sample just either side of it.
    for (mode, continuous) in [(RenderMode::Gather, false), (RenderMode::Phong, true)] {
        let (a, b) = (at(mode, 1, 0.999), at(mode, 2, 0.001));
        let jump = (a - b).abs() / (0.5 * (a + b));
        assert!(a > 0.0 && b > 0.0, "{mode:?}: lit facets {a} {b}");
        if continuous {
            assert!(
                jump < 2e-3,
                "{mode:?}: jump {jump:.4} across the facet edge ({a} vs {b})"
            );
        } else {
            assert!(
                jump > 0.02,
                "{mode:?}: flat normals should jump, got {jump:.4}"
            );
        }
    }
    // Flat surfaces: Phong and gather agree.
    let (plate_s, plate) = plate_scene(0.0, 0.25);
    let eye = DVec3::new(0.3, 0.7, -3.0);
    let ray = Ray::new(eye, (DVec3::new(0.4, 0.0, 0.2) - eye).normalize());
    let g = Renderer::new(&plate_s, &plate, options(RenderMode::Gather)).unwrap();
    let p = Renderer::new(&plate_s, &plate, options(RenderMode::Phong)).unwrap();
    let (lg, lp) = (
        g.radiance(&ray, &mut Pcg32::new(1, 0)).radiance[0],
        p.radiance(&ray, &mut Pcg32::new(1, 0)).radiance[0],
    );
    assert!(
        (lg - lp).abs() <= 1e-12 * lg,
        "flat: gather {lg} vs phong {lp}"
    );
}
