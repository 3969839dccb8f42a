//! See tests.rs.

/// The exact kernel (`form_factor::analytic`) against the closed forms of `form_factor::closed_form`.
mod analytic {
    use glam::DVec3;
    use radiosity::form_factor::analytic::{
        area_times_form_factor, point_to_polygon, polygon_area, polygon_to_polygon,
        polygon_to_polygon_mc,
    };
    use radiosity::form_factor::closed_form::{
        coaxial_disks, element_to_parallel_disk, element_to_parallel_rectangle,
        element_to_parallel_rectangle_corner, element_to_perpendicular_rectangle,
        parallel_rectangles, parallel_rectangles_aligned, perpendicular_rectangles_shared_edge,
        Rect,
    };

    const TOL: f64 = 1e-10;

    /// The rectangle `[x0, x1] x [y0, y1]` at height `z`, facing `+z` (`up`) or `-z`.
    fn rect(r: Rect, z: f64, up: bool) -> Vec<DVec3> {
        let mut v = vec![
            DVec3::new(r.x0, r.y0, z),
            DVec3::new(r.x1, r.y0, z),
            DVec3::new(r.x1, r.y1, z),
            DVec3::new(r.x0, r.y1, z),
        ];
        if !up {
            v.reverse();
        }
        v
    }

    fn r(x0: f64, x1: f64, y0: f64, y1: f64) -> Rect {
        Rect { x0, x1, y0, y1 }
    }

    fn rel(x: f64, truth: f64) -> f64 {
        ((x - truth) / truth).abs()
    }

    /// Scales and moves a polygon (form factors are invariant under similarity).
    fn similar(p: &[DVec3], scale: f64, shift: DVec3) -> Vec<DVec3> {
        p.iter().map(|v| *v * scale + shift).collect()
    }

    fn check(name: &str, a: &[DVec3], b: &[DVec3], truth: f64, tol: f64) -> f64 {
        let (f, err) = polygon_to_polygon(a, b, TOL);
        let e = rel(f, truth);
        assert!(
            e <= tol,
            "{name}: kernel {f:e} (est. error {err:e}) vs closed form {truth:e}: rel {e:e}\n\
             a = {a:?}\nb = {b:?}"
        );
        e
    }

    #[test]
    fn aligned_parallel_rectangles_hard_cases() {
        // (a, b, c): unit, near (0.001 of the size), far (1000 sizes), elongated 1000:1.
        let cases = [
            (1.0, 1.0, 1.0),
            (1.0, 2.0, 0.5),
            (1.0, 1.0, 1e-3),
            (1.0, 2.0, 1e-3),
            (1.0, 1.0, 1e3),
            (2.0, 1.0, 1e3),
            (1000.0, 1.0, 1.0),
            (1000.0, 1.0, 1e-3),
            (1000.0, 1.0, 1e3),
        ];
        for (a, b, c) in cases {
            let truth = parallel_rectangles_aligned(a, b, c);
            let lo = rect(r(0.0, a, 0.0, b), 0.0, true);
            let hi = rect(r(0.0, a, 0.0, b), c, false);
            let e = check(&format!("aligned {a}x{b} at {c}"), &lo, &hi, truth, 1e-9);
            // The same pair in millimetres and in kilometres, far from the origin.
            for (scale, shift) in [(1e-3, DVec3::new(0.2, -0.1, 0.3)), (1e3, DVec3::splat(1e6))] {
                check(
                    &format!("aligned {a}x{b} at {c}, scaled {scale}"),
                    &similar(&lo, scale, shift),
                    &similar(&hi, scale, shift),
                    truth,
                    1e-9,
                );
            }
            eprintln!("aligned {a} x {b} at {c}: F = {truth:.12e}, rel error {e:.1e}");
        }
    }

    #[test]
    fn offset_parallel_rectangles_ehlert_smith() {
        // r1 at z = 0, r2 at z = c: overlapping, disjoint, nested, far off-axis.
        let cases = [
            (r(0.0, 1.0, 0.0, 1.0), r(0.5, 1.5, 0.25, 2.0), 1.0),
            (r(0.0, 1.0, 0.0, 1.0), r(2.0, 3.0, -1.0, 0.5), 0.5),
            (r(0.0, 3.0, 0.0, 2.0), r(1.0, 1.5, 0.5, 0.75), 0.1),
            (r(0.0, 1.0, 0.0, 1.0), r(0.5, 1.5, 0.5, 1.5), 1e-3),
            (r(0.0, 1.0, 0.0, 1.0), r(5.0, 6.0, 4.0, 5.0), 2.0),
        ];
        for (r1, r2, c) in cases {
            let truth = parallel_rectangles(r1, r2, c);
            let e = check(
                &format!("offset {r1:?} {r2:?} at {c}"),
                &rect(r1, 0.0, true),
                &rect(r2, c, false),
                truth,
                1e-9,
            );
            eprintln!("offset {r1:?} -> {r2:?} at {c}: F = {truth:.12e}, rel error {e:.1e}");
        }
    }

    #[test]
    fn ehlert_smith_with_zero_offset_is_the_aligned_formula() {
        for (a, b, c) in [
            (1.0, 1.0, 1.0),
            (1.0, 3.0, 0.2),
            (2.0, 0.5, 5.0),
            (1.0, 1.0, 1e-3),
        ] {
            let general = parallel_rectangles(r(0.0, a, 0.0, b), r(0.0, a, 0.0, b), c);
            let aligned = parallel_rectangles_aligned(a, b, c);
            let e = rel(general, aligned);
            assert!(
                e <= 1e-12,
                "{a}x{b} at {c}: {general:e} vs {aligned:e}, rel {e:e}"
            );
        }
        // Far apart the general formula cancels (as documented) but still agrees to 1e-6.
        let (g, al) = (
            parallel_rectangles(r(0.0, 1.0, 0.0, 1.0), r(0.0, 1.0, 0.0, 1.0), 100.0),
            parallel_rectangles_aligned(1.0, 1.0, 100.0),
        );
        assert!(rel(g, al) <= 1e-6, "{g:e} vs {al:e}");
    }

    #[test]
    fn aligned_series_and_closed_form_agree_at_the_switch() {
        // Just either side of X^2 + Y^2 = 0.05 (series below, closed form above), against the
        // general formula (accurate to ~1e-12 at this distance), and the far-field limit
        // A / (pi c^2).
        for x2y2 in [0.0499, 0.0501] {
            let c = (2.0f64 / x2y2).sqrt();
            let aligned = parallel_rectangles_aligned(1.0, 1.0, c);
            let general = parallel_rectangles(r(0.0, 1.0, 0.0, 1.0), r(0.0, 1.0, 0.0, 1.0), c);
            assert!(
                rel(aligned, general) <= 1e-11,
                "c = {c}: {aligned:e} vs {general:e}"
            );
        }
        let far = parallel_rectangles_aligned(1.0, 1.0, 1e6);
        assert!(
            rel(far, 1.0 / (std::f64::consts::PI * 1e12)) <= 1e-11,
            "{far:e}"
        );
    }

    /// From the rectangle of width `w` (in z = 0, facing +z, x in [0, w]) to the one of height
    /// `h` (in x = 0, facing +x), sharing the edge of length `l` along y.
    fn perpendicular_pair(l: f64, w: f64, h: f64) -> (Vec<DVec3>, Vec<DVec3>) {
        let a = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(w, 0.0, 0.0),
            DVec3::new(w, l, 0.0),
            DVec3::new(0.0, l, 0.0),
        ];
        let b = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.0, l, 0.0),
            DVec3::new(0.0, l, h),
            DVec3::new(0.0, 0.0, h),
        ];
        (a, b)
    }

    #[test]
    fn perpendicular_rectangles_sharing_an_edge() {
        let cases = [
            (1.0, 1.0, 1.0),
            (1.0, 0.5, 2.0),
            (2.0, 1.0, 0.1),
            (1.0, 1e-3, 1.0),
            (1.0, 1.0, 1e-3),
            (1000.0, 1.0, 1.0),
            (1.0, 1000.0, 1.0),
            (1.0, 1.0, 1000.0),
        ];
        for (l, w, h) in cases {
            let truth = perpendicular_rectangles_shared_edge(l, w, h);
            let (a, b) = perpendicular_pair(l, w, h);
            let e = check(
                &format!("perpendicular l={l} w={w} h={h}"),
                &a,
                &b,
                truth,
                1e-9,
            );
            for (scale, shift) in [(1e-3, DVec3::splat(0.1)), (1e3, DVec3::new(1e6, -2e6, 5e5))] {
                check(
                    &format!("perpendicular l={l} w={w} h={h}, scaled {scale}"),
                    &similar(&a, scale, shift),
                    &similar(&b, scale, shift),
                    truth,
                    1e-9,
                );
            }
            eprintln!("perpendicular l={l} w={w} h={h}: F = {truth:.12e}, rel error {e:.1e}");
        }
    }

    #[test]
    fn front_side_clipping_of_crossing_plates() {
        // b (in x = 0.5, facing +x) crosses a's plane (z = 0) and a crosses b's: only a's
        // part x > 0.5 and b's part z > 0 see each other, a shared-edge pair of 0.5 x 1 and
        // 1 x 1: A_a F_ab = 0.5 F(l = 1, w = 0.5, h = 1).
        let a = rect(r(0.0, 1.0, 0.0, 1.0), 0.0, true);
        let b = vec![
            DVec3::new(0.5, 0.0, -1.0),
            DVec3::new(0.5, 1.0, -1.0),
            DVec3::new(0.5, 1.0, 1.0),
            DVec3::new(0.5, 0.0, 1.0),
        ];
        let truth = 0.5 * perpendicular_rectangles_shared_edge(1.0, 0.5, 1.0);
        check("crossing plates", &a, &b, truth, 1e-9);
        // Facing away, and coplanar: zero.
        let away = rect(r(0.0, 1.0, 0.0, 1.0), 1.0, true);
        assert_eq!(polygon_to_polygon(&a, &away, TOL).0, 0.0);
        let beside = rect(r(2.0, 3.0, 0.0, 1.0), 0.0, true);
        assert_eq!(polygon_to_polygon(&a, &beside, TOL).0, 0.0);
        assert_eq!(polygon_to_polygon(&a, &a, TOL).0, 0.0);
    }

    /// A reproducible generator of test geometry (SplitMix64 over a counter).
    fn uniform(state: &mut u64) -> f64 {
        *state = state.wrapping_add(0x9E3779B97F4A7C15);
        (radiosity::sampling::splitmix64(*state) >> 11) as f64 / (1u64 << 53) as f64
    }

    #[test]
    fn reciprocity_to_rounding() {
        let mut s = 17u64;
        let mut checked = 0;
        for _ in 0..40 {
            // A random triangle and a random quad (planar: a parallelogram).
            let mut p = || {
                DVec3::new(
                    uniform(&mut s) * 4.0 - 2.0,
                    uniform(&mut s) * 4.0 - 2.0,
                    uniform(&mut s) * 4.0 - 2.0,
                )
            };
            let a = vec![p(), p(), p()];
            let (o, u, v) = (p(), p() * 0.5, p() * 0.5);
            let b = vec![o, o + u, o + u + v, o + v];
            let (fab, _) = polygon_to_polygon(&a, &b, TOL);
            let (fba, _) = polygon_to_polygon(&b, &a, TOL);
            let (x, y) = (polygon_area(&a) * fab, polygon_area(&b) * fba);
            assert!(
                (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
                "A_a F_ab = {x:e} vs A_b F_ba = {y:e}\na = {a:?}\nb = {b:?}"
            );
            assert_eq!(
                area_times_form_factor(&a, &b, TOL),
                area_times_form_factor(&b, &a, TOL)
            );
            checked += usize::from(x > 0.0);
        }
        assert!(
            checked >= 10,
            "only {checked} of 40 random pairs see each other"
        );
    }

    #[test]
    fn closure_of_the_unit_cube() {
        // The six inward-facing faces of [0,1]^3.
        let c = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        let faces = [
            vec![c(0., 0., 0.), c(1., 0., 0.), c(1., 1., 0.), c(0., 1., 0.)], // z = 0, +z
            vec![c(0., 0., 1.), c(0., 1., 1.), c(1., 1., 1.), c(1., 0., 1.)], // z = 1, -z
            vec![c(0., 0., 0.), c(0., 1., 0.), c(0., 1., 1.), c(0., 0., 1.)], // x = 0, +x
            vec![c(1., 0., 0.), c(1., 0., 1.), c(1., 1., 1.), c(1., 1., 0.)], // x = 1, -x
            vec![c(0., 0., 0.), c(0., 0., 1.), c(1., 0., 1.), c(1., 0., 0.)], // y = 0, +y
            vec![c(0., 1., 0.), c(1., 1., 0.), c(1., 1., 1.), c(0., 1., 1.)], // y = 1, -y
        ];
        let opposite = parallel_rectangles_aligned(1.0, 1.0, 1.0);
        let adjacent = perpendicular_rectangles_shared_edge(1.0, 1.0, 1.0);
        for (i, a) in faces.iter().enumerate() {
            let mut sum = 0.0;
            for (j, b) in faces.iter().enumerate() {
                let (f, _) = polygon_to_polygon(a, b, TOL);
                let truth = match (i == j, i / 2 == j / 2) {
                    (true, _) => 0.0,
                    (false, true) => opposite,
                    (false, false) => adjacent,
                };
                assert!(
                    (f - truth).abs() <= 1e-9 * truth.max(1e-300) || (truth == 0.0 && f == 0.0),
                    "F[{i}][{j}] = {f:e}, closed form {truth:e}"
                );
                sum += f;
            }
            assert!((sum - 1.0).abs() <= 1e-9, "face {i}: sum_j F = {sum:.15}");
        }
        // The closed forms themselves close the cube.
        let total = opposite + 4.0 * adjacent;
        assert!((total - 1.0).abs() <= 1e-14, "closed forms: {total:.16}");
    }

    #[test]
    fn point_to_polygon_against_differential_closed_forms() {
        let x = DVec3::ZERO;
        // Corner-aligned parallel rectangles, including far and thin.
        for (a, b, c) in [
            (1.0, 2.0, 1.5),
            (1.0, 1.0, 1e-3),
            (1.0, 1.0, 1e3),
            (1e3, 1.0, 1.0),
        ] {
            let truth = element_to_parallel_rectangle_corner(a, b, c);
            let f = point_to_polygon(x, DVec3::Z, &rect(r(0.0, a, 0.0, b), c, false));
            assert!(
                rel(f, truth) <= 1e-12,
                "corner {a}x{b} at {c}: {f:e} vs {truth:e}"
            );
        }
        // Arbitrary position by superposition, including a rectangle straddling the axis.
        for (rr, c) in [
            (r(-0.5, 1.0, -2.0, 0.3), 0.7),
            (r(1.0, 2.0, 3.0, 5.0), 1.0),
            (r(-1.0, 1.0, -1.0, 1.0), 1e-3),
        ] {
            let truth = element_to_parallel_rectangle(rr, c);
            let f = point_to_polygon(x, DVec3::Z, &rect(rr, c, false));
            assert!(rel(f, truth) <= 1e-12, "{rr:?} at {c}: {f:e} vs {truth:e}");
        }
        // Perpendicular rectangle in y = d facing -y, x in [0, w], z in [0, h]; and the same
        // rectangle extended below the tangent plane (clipped away).
        for (w, h, d) in [(1.0, 1.0, 1.0), (2.0, 0.5, 0.3), (1.0, 3.0, 1e-3)] {
            let truth = element_to_perpendicular_rectangle(w, h, d);
            for z0 in [0.0, -1.0] {
                let p = vec![
                    DVec3::new(w, d, z0),
                    DVec3::new(w, d, h),
                    DVec3::new(0.0, d, h),
                    DVec3::new(0.0, d, z0),
                ];
                let f = point_to_polygon(x, DVec3::Z, &p);
                assert!(
                    rel(f, truth) <= 1e-12,
                    "perpendicular {w} {h} {d} from z {z0}: {f:e} vs {truth:e}"
                );
            }
        }
        // Behind the polygon, or in its plane: zero.
        assert_eq!(
            point_to_polygon(x, DVec3::Z, &rect(r(0.0, 1.0, 0.0, 1.0), 1.0, true)),
            0.0
        );
        assert_eq!(
            point_to_polygon(x, DVec3::Z, &rect(r(1.0, 2.0, 0.0, 1.0), 0.0, true)),
            0.0
        );
    }

    /// A regular n-gon of radius `r` at height `h`, facing down, centred on the z axis.
    fn ngon(n: usize, radius: f64, h: f64) -> Vec<DVec3> {
        (0..n)
            .map(|k| {
                let t = -2.0 * std::f64::consts::PI * k as f64 / n as f64;
                DVec3::new(radius * t.cos(), radius * t.sin(), h)
            })
            .collect()
    }

    #[test]
    fn disks_by_polygons_and_by_radial_integration() {
        // Element to disk (offset on and off the rim): regular n-gons have an error series in
        // 1/n^2; Richardson over n, 2n, 4n removes the first two terms.
        for (radius, h, offset) in [
            (1.0, 1.0, 0.0),
            (1.0, 0.5, 0.5),
            (0.5, 1.0, 2.0),
            (1.0, 2.0, 1.0),
        ] {
            let truth = element_to_parallel_disk(radius, h, offset);
            let x = DVec3::new(offset, 0.0, 0.0);
            let f = |n: usize| point_to_polygon(x, DVec3::Z, &ngon(n, radius, h));
            let (f1, f2, f4) = (f(512), f(1024), f(2048));
            let r1 = (4.0 * f2 - f1) / 3.0;
            let r2 = (4.0 * f4 - f2) / 3.0;
            let extrapolated = (16.0 * r2 - r1) / 15.0;
            assert!(
                rel(extrapolated, truth) <= 1e-10,
                "disk r={radius} h={h} offset={offset}: {extrapolated:e} vs {truth:e}"
            );
        }
        // On axis: r^2 / (h^2 + r^2).
        assert!(rel(element_to_parallel_disk(2.0, 3.0, 0.0), 4.0 / 13.0) <= 1e-15);
        // Disk to disk: (1 / pi r1^2) int_0^r1 F_element(rho) 2 pi rho d rho by composite Gauss
        // (the integrand is smooth for h > 0).
        for (r1, r2, h) in [
            (1.0, 1.0, 1.0),
            (0.5, 2.0, 0.3),
            (3.0, 1.0, 2.0),
            (1.0, 1.0, 1e3),
        ] {
            let truth = coaxial_disks(r1, r2, h);
            let nodes = [
                (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
                (-0.538_469_310_105_683, 0.478_628_670_499_366_5),
                (0.0, 0.568_888_888_888_888_9),
                (0.538_469_310_105_683, 0.478_628_670_499_366_5),
                (0.906_179_845_938_664, 0.236_926_885_056_189_1),
            ];
            let pieces = 400;
            let mut s = 0.0;
            for k in 0..pieces {
                let (lo, hi) = (
                    r1 * k as f64 / pieces as f64,
                    r1 * (k + 1) as f64 / pieces as f64,
                );
                for (x, w) in nodes {
                    let rho = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x;
                    s += 0.5 * (hi - lo) * w * element_to_parallel_disk(r2, h, rho) * 2.0 * rho;
                }
            }
            let f = s / (r1 * r1);
            assert!(
                rel(f, truth) <= 1e-10,
                "disks {r1} {r2} {h}: radial {f:e} vs closed {truth:e}"
            );
        }
    }

    #[test]
    fn monte_carlo_pair_within_three_standard_errors_and_rate() {
        let a = rect(r(0.0, 1.0, 0.0, 2.0), 0.0, true);
        let b = rect(r(0.5, 1.5, 0.0, 1.0), 0.7, false);
        let truth = parallel_rectangles(r(0.0, 1.0, 0.0, 2.0), r(0.5, 1.5, 0.0, 1.0), 0.7);
        let mut points = Vec::new();
        for (k, n) in [1_000usize, 3_000, 10_000, 30_000, 100_000]
            .into_iter()
            .enumerate()
        {
            let (f, se) = polygon_to_polygon_mc(&a, &b, n, 42 + k as u64);
            assert!(
                (f - truth).abs() <= 3.0 * se,
                "N = {n}: MC {f:.6} +- {se:.2e} vs closed form {truth:.6}"
            );
            points.push(((n as f64).ln(), se.ln()));
        }
        let m = points.len() as f64;
        let (mx, my) = (
            points.iter().map(|p| p.0).sum::<f64>() / m,
            points.iter().map(|p| p.1).sum::<f64>() / m,
        );
        let slope = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>()
            / points.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
        assert!(
            (slope + 0.5).abs() <= 0.1,
            "standard error ~ N^{slope:.3}, expected N^-0.5"
        );
    }
}
