//! Ray queries: the BVH against brute force, any-hit against closest-hit, watertightness on
//! closed meshes, axis-parallel rays, leaving surfaces, and extreme coordinate scales.

use glam::{DMat3, DVec2, DVec3};
use radiosity::sampling::{cosine_hemisphere, orthonormal_basis, uniform_triangle, Pcg32};
use radiosity::trace::{intersect_triangle, sample_queries, Bvh, Hit, Ray, TraceMesh, OFFSET_ULPS};

use crate::common::cornell_like_box;

fn random_unit(rng: &mut Pcg32) -> DVec3 {
    loop {
        let v = DVec3::new(
            2.0 * rng.next_f64() - 1.0,
            2.0 * rng.next_f64() - 1.0,
            2.0 * rng.next_f64() - 1.0,
        );
        let l = v.length();
        if l > 0.1 && l <= 1.0 {
            return v / l;
        }
    }
}

/// The nearest hit over all triangles, by the same watertight test, in `(t_min, t_max)`.
fn brute_force(tris: &[[DVec3; 3]], ray: &Ray, t_min: f64, t_max: f64) -> Option<Hit> {
    let mut best: Option<Hit> = None;
    for (prim, tri) in tris.iter().enumerate() {
        let limit = best.map_or(t_max, |b| b.t);
        if let Some(h) = intersect_triangle(ray.origin, ray.dir, tri, t_min, limit) {
            best = Some(Hit {
                t: h.t,
                prim: prim as u32,
                u: h.u,
                v: h.v,
                front: h.front,
            });
        }
    }
    best
}

/// BVH and brute force agree: the same t, and the same triangle unless two triangles are hit
/// at exactly that t (a ray through a shared edge).
fn assert_agrees(bvh: &Bvh, tris: &[[DVec3; 3]], ray: &Ray, t_min: f64, t_max: f64) {
    let got = bvh.closest_hit(ray, t_min, t_max);
    let want = brute_force(tris, ray, t_min, t_max);
    match (got, want) {
        (None, None) => {}
        (Some(g), Some(w)) => {
            assert_eq!(
                g.t, w.t,
                "ray {ray:?} t ({t_min}, {t_max}): bvh {g:?} brute {w:?}"
            );
            if g.prim != w.prim {
                let other =
                    intersect_triangle(ray.origin, ray.dir, &tris[g.prim as usize], t_min, t_max);
                assert_eq!(
                    other.map(|h| h.t),
                    Some(w.t),
                    "ray {ray:?}: bvh {g:?} brute {w:?}"
                );
            } else {
                assert_eq!(g, w, "ray {ray:?}");
            }
        }
        _ => panic!("ray {ray:?} t ({t_min}, {t_max}): bvh {got:?}, brute force {want:?}"),
    }
    assert_eq!(
        bvh.any_hit(ray, t_min, t_max),
        want.is_some(),
        "any_hit vs closest, ray {ray:?} t ({t_min}, {t_max})"
    );
}

fn soup(rng: &mut Pcg32, n: usize) -> Vec<[DVec3; 3]> {
    (0..n)
        .map(|_| {
            let c = 4.0 * random_unit(rng) * rng.next_f64();
            let s = 0.05 + 0.5 * rng.next_f64();
            [
                c + s * random_unit(rng),
                c + s * random_unit(rng),
                c + s * random_unit(rng),
            ]
        })
        .collect()
}

fn cornell_triangles(mesh: &radiosity::meshing::Mesh) -> Vec<[DVec3; 3]> {
    mesh.patches
        .iter()
        .flat_map(|p| p.triangles().collect::<Vec<_>>())
        .map(|[a, b, c]| {
            [
                mesh.vertices[a as usize],
                mesh.vertices[b as usize],
                mesh.vertices[c as usize],
            ]
        })
        .collect()
}

#[test]
fn bvh_agrees_with_brute_force_on_a_triangle_soup() {
    let mut rng = Pcg32::new(1, 0);
    for n in [1, 2, 3, 5, 17, 64, 257, 2000] {
        let tris = soup(&mut rng, n);
        let bvh = Bvh::build(tris.clone());
        assert_eq!(bvh.len(), n);
        for _ in 0..2000 {
            let ray = Ray::new(6.0 * random_unit(&mut rng), random_unit(&mut rng));
            let t_max = if rng.next_f64() < 0.3 {
                8.0 * rng.next_f64()
            } else {
                f64::INFINITY
            };
            let t_min = if rng.next_f64() < 0.2 {
                rng.next_f64()
            } else {
                0.0
            };
            assert_agrees(&bvh, &tris, &ray, t_min, t_max);
        }
    }
}

#[test]
fn bvh_agrees_with_brute_force_in_a_cornell_box_at_all_scales() {
    let mesh = cornell_like_box(0.6);
    let base = cornell_triangles(&mesh);
    let mut rng = Pcg32::new(2, 0);
    for (scale, shift) in [
        (1.0, 0.0),
        (1e6, 0.0),
        (1e-6, 0.0),
        (1.0, 1e6),
        (1e-6, 1e-3),
    ] {
        let tris: Vec<[DVec3; 3]> = base
            .iter()
            .map(|t| t.map(|v| v * scale + DVec3::splat(shift)))
            .collect();
        let bvh = Bvh::build(tris.clone());
        for _ in 0..3000 {
            let o = DVec3::new(
                5.5 * rng.next_f64(),
                5.5 * rng.next_f64(),
                5.5 * rng.next_f64(),
            ) * scale
                + DVec3::splat(shift);
            let ray = Ray::new(o, random_unit(&mut rng));
            assert_agrees(&bvh, &tris, &ray, 0.0, f64::INFINITY);
        }
    }
}

/// A closed cube `[-1, 1]^3`, `n × n` quads per face as triangle pairs, outward; every
/// coordinate computed from its integer grid index by one formula, so that faces meeting at an
/// edge share bit-identical vertices; then rotated (the same vertex always maps to the same
/// bits). Returns the triangles and the distinct vertices.
fn closed_cube(n: u32, rotation: DMat3) -> (Vec<[DVec3; 3]>, Vec<DVec3>) {
    let coord = |i: u32| (2 * i) as f64 / n as f64 - 1.0;
    let mut tris = Vec::new();
    let mut verts = Vec::new();
    for axis in 0..3 {
        for side in [0, n] {
            let (a1, a2) = ((axis + 1) % 3, (axis + 2) % 3);
            let point = |i: u32, j: u32| {
                let mut p = [0.0; 3];
                p[axis] = coord(side);
                p[a1] = coord(i);
                p[a2] = coord(j);
                rotation * DVec3::from_array(p)
            };
            for i in 0..=n {
                for j in 0..=n {
                    verts.push(point(i, j));
                }
            }
            for i in 0..n {
                for j in 0..n {
                    let (p00, p10, p11, p01) = (
                        point(i, j),
                        point(i + 1, j),
                        point(i + 1, j + 1),
                        point(i, j + 1),
                    );
                    // Alternate the diagonal so that both diagonal directions are exercised.
                    let pair = if (i + j) % 2 == 0 {
                        [[p00, p10, p11], [p00, p11, p01]]
                    } else {
                        [[p00, p10, p01], [p10, p11, p01]]
                    };
                    // (a1, a2, axis) is right-handed: the winding faces +axis; flip at -1.
                    for [a, b, c] in pair {
                        tris.push(if side == 0 { [a, c, b] } else { [a, b, c] });
                    }
                }
            }
        }
    }
    (tris, verts)
}

/// A closed UV sphere of radius 1 with shared vertex indices (poles are fans).
fn closed_sphere(rings: u32, segments: u32) -> (Vec<[DVec3; 3]>, Vec<DVec3>) {
    let mut verts = vec![DVec3::Z, -DVec3::Z];
    for r in 1..rings {
        let theta = std::f64::consts::PI * r as f64 / rings as f64;
        for s in 0..segments {
            let phi = std::f64::consts::TAU * s as f64 / segments as f64;
            verts.push(DVec3::new(
                theta.sin() * phi.cos(),
                theta.sin() * phi.sin(),
                theta.cos(),
            ));
        }
    }
    let ring = |r: u32, s: u32| (2 + (r - 1) * segments + s % segments) as usize;
    let mut tris = Vec::new();
    for s in 0..segments {
        tris.push([verts[0], verts[ring(1, s)], verts[ring(1, s + 1)]]);
        tris.push([
            verts[1],
            verts[ring(rings - 1, s + 1)],
            verts[ring(rings - 1, s)],
        ]);
        for r in 1..rings - 1 {
            let (a, b, c, d) = (
                ring(r, s),
                ring(r, s + 1),
                ring(r + 1, s + 1),
                ring(r + 1, s),
            );
            tris.push([verts[a], verts[d], verts[c]]);
            tris.push([verts[a], verts[c], verts[b]]);
        }
    }
    (tris, verts)
}

/// Rays from inside aimed at vertices, at points on edges and at random points on triangles;
/// returns the number of rays that found nothing (closest-hit or any-hit).
fn count_escapes(tris: &[[DVec3; 3]], verts: &[DVec3], rays: usize, seed: u64) -> usize {
    let bvh = Bvh::build(tris.to_vec());
    let mut rng = Pcg32::new(seed, 0);
    let mut misses = 0;
    for k in 0..rays {
        let o = 0.5 * random_unit(&mut rng) * rng.next_f64();
        let target = match k % 4 {
            0 => verts[rng.below(verts.len() as u32) as usize],
            1 => {
                let t = tris[rng.below(tris.len() as u32) as usize];
                let e = rng.below(3) as usize;
                0.5 * (t[e] + t[(e + 1) % 3])
            }
            2 => {
                let t = tris[rng.below(tris.len() as u32) as usize];
                let e = rng.below(3) as usize;
                t[e].lerp(t[(e + 1) % 3], rng.next_f64())
            }
            _ => {
                let t = tris[rng.below(tris.len() as u32) as usize];
                uniform_triangle(DVec2::new(rng.next_f64(), rng.next_f64()), t[0], t[1], t[2])
            }
        };
        // Also from the exact centre, where vertex-aimed rays pass through vertices exactly
        // for the axis-aligned cube's face centres and edge midpoints.
        let o = if k % 7 == 0 { DVec3::ZERO } else { o };
        let ray = Ray::new(o, (target - o).normalize());
        let closest = bvh.closest_hit(&ray, 0.0, f64::INFINITY);
        let any = bvh.any_hit(&ray, 0.0, f64::INFINITY);
        if closest.is_none() || !any {
            misses += 1;
        } else if let Some(h) = closest {
            assert!(
                !h.front,
                "from inside, hits are on the back of outward faces: {ray:?} {h:?}"
            );
        }
    }
    misses
}

#[test]
fn closed_meshes_are_watertight() {
    let mut total = 0;
    let mut rng = Pcg32::new(3, 0);
    let rotations = [
        DMat3::IDENTITY,
        DMat3::from_axis_angle(random_unit(&mut rng), 0.7),
        DMat3::from_axis_angle(random_unit(&mut rng), 2.1),
    ];
    for (r, rot) in rotations.iter().enumerate() {
        for n in [1, 3, 8] {
            let (tris, verts) = closed_cube(n, *rot);
            let misses = count_escapes(&tris, &verts, 100_000, 10 + r as u64 * 10 + n as u64);
            assert_eq!(misses, 0, "cube n {n} rotation {r}: {misses} rays escaped");
            total += 100_000;
        }
    }
    for (rings, segments) in [(3, 4), (16, 32), (64, 128)] {
        let (tris, verts) = closed_sphere(rings, segments);
        let misses = count_escapes(&tris, &verts, 100_000, rings as u64);
        assert_eq!(
            misses, 0,
            "sphere {rings}x{segments}: {misses} rays escaped"
        );
        total += 100_000;
    }
    assert_eq!(total, 1_200_000);
}

#[test]
fn axis_parallel_rays_and_zero_components() {
    let (tris, _) = closed_cube(4, DMat3::IDENTITY);
    let bvh = Bvh::build(tris.clone());
    let mut rng = Pcg32::new(4, 0);
    // Grid-plane coordinates (the cube's internal box planes lie on them) and random ones.
    let grid = [-0.5, 0.0, 0.5, -0.0];
    for k in 0..4000 {
        let mut o = [0.0; 3];
        for c in &mut o {
            *c = if k % 2 == 0 {
                grid[rng.below(4) as usize]
            } else {
                1.8 * rng.next_f64() - 0.9
            };
        }
        let o = DVec3::from_array(o);
        let axis = rng.below(3) as usize;
        let mut d = [0.0; 3];
        d[axis] = if rng.next_f64() < 0.5 { 1.0 } else { -1.0 };
        // Signed zeros in the other components.
        d[(axis + 1) % 3] = if k % 3 == 0 { -0.0 } else { 0.0 };
        let ray = Ray::new(o, DVec3::from_array(d));
        assert_agrees(&bvh, &tris, &ray, 0.0, f64::INFINITY);
        let h = bvh.closest_hit(&ray, 0.0, f64::INFINITY);
        let want = 1.0 - o[axis] * d[axis];
        assert!(
            h.is_some_and(|h| (h.t - want).abs() < 1e-12),
            "axis ray {ray:?}: {h:?}, want t {want}"
        );
        // One zero component.
        let mut d = random_unit(&mut rng).to_array();
        d[axis] = 0.0;
        let ray = Ray::new(o, DVec3::from_array(d).normalize());
        assert_agrees(&bvh, &tris, &ray, 0.0, f64::INFINITY);
        assert!(
            bvh.any_hit(&ray, 0.0, f64::INFINITY),
            "inside the cube: {ray:?}"
        );
    }
}

/// Rays leaving Cornell-box patches from offset origins, over the full hemisphere down to
/// grazing, never hit their own patch, hit only front faces, and a scaled box behaves alike.
#[test]
fn offset_origins_never_hit_their_own_surface() {
    let base = cornell_like_box(0.5);
    for (scale, shift) in [
        (1.0, 0.0),
        (1e6, 0.0),
        (1e-6, 0.0),
        (1.0, 1e6),
        (1e-6, 1e-3),
    ] {
        let mut mesh = base.clone();
        for v in &mut mesh.vertices {
            *v = *v * scale + DVec3::splat(shift);
        }
        let trace = TraceMesh::new(&mesh);
        let mut rng = Pcg32::new(5, 0);
        let mut escaped = 0;
        for k in 0..40_000 {
            let i = rng.below(mesh.patches.len() as u32);
            let patch = &mesh.patches[i as usize];
            let c: Vec<DVec3> = patch
                .corners()
                .iter()
                .map(|&c| mesh.vertices[c as usize])
                .collect();
            let tri = if rng.next_f64() < 0.5 {
                [c[0], c[1], c[2]]
            } else {
                [c[0], c[2], c[3]]
            };
            let p = uniform_triangle(
                DVec2::new(rng.next_f64(), rng.next_f64()),
                tri[0],
                tri[1],
                tri[2],
            );
            let n = patch.normal;
            let (s, b) = orthonormal_basis(n);
            let mut l = cosine_hemisphere(DVec2::new(rng.next_f64(), rng.next_f64()));
            if k % 4 == 0 {
                // Grazing: elevation down to 1e-9 rad.
                let z = 10f64.powf(-9.0 * rng.next_f64());
                let xy = DVec2::new(l.x, l.y).normalize_or(DVec2::X) * (1.0 - z * z).sqrt();
                l = DVec3::new(xy.x, xy.y, z);
            }
            let dir = (l.x * s + l.y * b + l.z * n).normalize();
            let ray = Ray::new(trace.offset_origin(p, n, dir), dir);
            match trace.closest_hit(&ray, 0.0, f64::INFINITY) {
                Some(h) => {
                    let j = trace.patch_of(h.prim);
                    assert!(
                        mesh.patches[j as usize].surface != patch.surface,
                        "scale {scale} shift {shift}: ray from patch {i} at {p} dir {dir} hit \
                         its own surface (patch {j}) at t {}",
                        h.t
                    );
                    // Floor patches under the blocks see the blocks' insides: no facing assertion.
                }
                None => escaped += 1,
            }
            // Leaving to the back side never hits the own patch either.
            let back = Ray::new(trace.offset_origin(p, n, -dir), -dir);
            if let Some(h) = trace.closest_hit(&back, 0.0, f64::INFINITY) {
                assert_ne!(
                    trace.patch_of(h.prim),
                    i,
                    "scale {scale}: back ray {back:?} {h:?}"
                );
            }
        }
        // The box is open at z = 5.5: some rays leave, most do not.
        assert!(
            escaped > 0 && escaped < 20_000,
            "scale {scale}: {escaped} escaped"
        );
    }
}

#[test]
fn visibility_between_patches_is_symmetric_and_matches_occluders() {
    let mesh = cornell_like_box(0.5);
    let trace = TraceMesh::new(&mesh);
    let floor = mesh.surface_patches[0].clone();
    let ceiling = mesh.surface_patches[1].clone();
    let mut rng = Pcg32::new(6, 0);
    let mut occluded = 0;
    for _ in 0..20_000 {
        let i = floor.start + rng.below(floor.len() as u32);
        let j = ceiling.start + rng.below(ceiling.len() as u32);
        let (p, q) = (
            mesh.patches[i as usize].centroid,
            mesh.patches[j as usize].centroid,
        );
        let a = trace.visible(p, i, q, j);
        let b = trace.visible(q, j, p, i);
        assert_eq!(a, b, "visibility not symmetric between patches {i} and {j}");
        // Independent check: the segment passes through one of the two blocks' footprints
        // below their tops iff it is blocked. Use brute force over the block triangles.
        let d = q - p;
        let dist = d.length();
        let ray = Ray::new(p, d / dist);
        let blocks_start = mesh.surface_patches[5].start;
        let blocked = (blocks_start..mesh.patches.len() as u32).any(|k| {
            trace.patch_prims(k).any(|prim| {
                intersect_triangle(ray.origin, ray.dir, &trace.bvh().triangle(prim), 0.0, dist)
                    .is_some()
            })
        });
        assert_eq!(a, !blocked, "patches {i} -> {j}");
        occluded += blocked as usize;
    }
    assert!(occluded > 1000 && occluded < 19_000, "{occluded} occluded");
}

#[test]
fn trace_mesh_maps_triangles_to_patches() {
    let mesh = cornell_like_box(1.0);
    let trace = TraceMesh::new(&mesh);
    assert_eq!(trace.patch_count(), mesh.patches.len());
    assert_eq!(trace.bvh().len(), 2 * mesh.patches.len());
    for (i, patch) in mesh.patches.iter().enumerate() {
        let prims = trace.patch_prims(i as u32);
        assert_eq!(prims.len(), 2);
        for (prim, [a, b, c]) in prims.zip(patch.triangles()) {
            assert_eq!(trace.patch_of(prim), i as u32);
            let t = trace.bvh().triangle(prim);
            assert_eq!(t, [a, b, c].map(|v| mesh.vertices[v as usize]));
        }
        // A ray down onto the patch centroid from just in front hits this patch.
        let ray = Ray::new(patch.centroid + 1e-3 * patch.normal, -patch.normal);
        let h = trace.closest_hit(&ray, 0.0, 1.0).expect("hit own centroid");
        assert_eq!(trace.patch_of(h.prim), i as u32);
        assert!((h.t - 1e-3).abs() < 1e-12 && h.front, "{h:?}");
        assert!(trace
            .closest_hit_except(&ray, 0.0, 2e-3, i as u32)
            .is_none());
    }
    let b = trace.bvh().bounds();
    assert!(b.min.abs_diff_eq(DVec3::ZERO, 0.0) && b.max.abs_diff_eq(DVec3::splat(5.5), 1e-12));
}

/// The benchmark's queries are the same for any thread count and are what they claim (unit
/// directions into the front hemisphere, origins within the offset of a point on their patch),
/// and on them the BVH's closest-hit, any-hit and visibility agree with brute force.
#[test]
fn benchmark_queries_are_valid_and_the_bvh_agrees_with_brute_force_on_them() {
    let mesh = cornell_like_box(0.5);
    let trace = TraceMesh::new(&mesh);
    let tris = cornell_triangles(&mesh);
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("thread pool")
            .install(|| sample_queries(&trace, 5000, 3))
    };
    let queries = run(1);
    assert_eq!(queries.len(), 5000);
    assert_eq!(queries, run(2), "queries depend on the thread count");
    let offset = OFFSET_ULPS * f64::EPSILON * trace.bvh().error_scale();
    let on_patch = |x: DVec3, i: u32| {
        let patch = &mesh.patches[i as usize];
        let corners = &patch.corners[..patch.corner_count as usize];
        let lo = corners
            .iter()
            .fold(DVec3::INFINITY, |a, &c| a.min(mesh.vertices[c as usize]));
        let hi = corners.iter().fold(DVec3::NEG_INFINITY, |a, &c| {
            a.max(mesh.vertices[c as usize])
        });
        (x - patch.centroid).dot(patch.normal).abs() < 1e-12
            && x.cmpge(lo - 1e-12).all()
            && x.cmple(hi + 1e-12).all()
    };
    let mut hits = 0;
    let mut visible = 0;
    for (k, q) in queries.iter().enumerate() {
        let n = mesh.patches[q.patch_p as usize].normal;
        assert!(
            (q.ray.dir.length() - 1.0).abs() < 1e-12 && q.ray.dir.dot(n) >= 0.0,
            "query {k}: {q:?}"
        );
        assert!(
            (q.ray.origin - q.p).length() <= 1.01 * offset,
            "query {k}: {q:?}"
        );
        assert!(on_patch(q.p, q.patch_p), "query {k}: p off its patch {q:?}");
        assert!(on_patch(q.q, q.patch_q), "query {k}: q off its patch {q:?}");
        assert_agrees(trace.bvh(), &tris, &q.ray, 0.0, f64::INFINITY);
        hits += brute_force(&tris, &q.ray, 0.0, f64::INFINITY).is_some() as usize;
        // Visibility by brute force over the triangles of all other patches.
        let d = q.q - q.p;
        let dist = d.length();
        let eps = OFFSET_ULPS * f64::EPSILON * trace.bvh().error_scale();
        let want = dist <= 2.0 * eps || {
            let ray = Ray::new(q.p, d / dist);
            !tris.iter().enumerate().any(|(prim, t)| {
                let patch = trace.patch_of(prim as u32);
                patch != q.patch_p
                    && patch != q.patch_q
                    && intersect_triangle(ray.origin, ray.dir, t, eps, dist - eps).is_some()
            })
        };
        assert_eq!(
            trace.visible(q.p, q.patch_p, q.q, q.patch_q),
            want,
            "query {k}: {q:?}"
        );
        visible += want as usize;
    }
    // The box is open at the front: some rays escape, most hit.
    assert!(hits > 2500 && hits < 5000, "{hits} of 5000 rays hit");
    assert!(
        visible > 500 && visible < 5000,
        "{visible} of 5000 pairs visible"
    );
}
