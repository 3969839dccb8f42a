//! The Cornell box: the stored path-traced reference (`data/reference/cornell_floor_20mm.json`)
//! is the one the current code and scene produce.

use radiosity::reference::{surface_reference, ReferenceFile};

const REFERENCE_JSON: &str = include_str!("../data/reference/cornell_floor_20mm.json");

fn stored_reference() -> ReferenceFile {
    serde_json::from_str(REFERENCE_JSON).expect("data/reference/cornell_floor_20mm.json parses")
}

/// The stored file lists every floor patch of the 20 mm mesh once, with finite, non-negative
/// radiosity, and is precise enough to judge a 0.5% RMS agreement: the RMS standard error over
/// the floor is below 0.5% of the floor mean, and below 1% of the patch's own value on every
/// patch lit above half the mean (penumbrae near the blocks are the noisiest).
#[test]
fn stored_reference_is_complete_and_precise() {
    let stored = stored_reference();
    assert_eq!(
        (stored.scene.as_str(), stored.surface.as_str()),
        ("cornell_box", "floor")
    );
    assert_eq!(stored.max_edge, 20.0);
    // Recomputing with one sample per patch gives the same mesh: compare centroids in order.
    let fresh = surface_reference(
        &radiosity::scene::cornell_box(),
        "floor",
        stored.max_edge,
        stored.crease_angle_deg,
        1,
        stored.seed,
        "",
        &|_| {},
    )
    .expect("the built-in Cornell box meshes");
    assert_eq!(
        fresh.patches.len(),
        stored.patches.len(),
        "floor patch count"
    );
    for (i, (a, b)) in fresh.patches.iter().zip(&stored.patches).enumerate() {
        let d = (0..3)
            .map(|k| (a.centroid[k] - b.centroid[k]).abs())
            .fold(0.0, f64::max);
        assert!(
            d < 1e-6,
            "patch {i}: centroid {:?} now, {:?} stored",
            a.centroid,
            b.centroid
        );
    }
    let n = stored.patches.len() as f64;
    for c in 0..3 {
        let mean = stored.patches.iter().map(|p| p.radiosity[c]).sum::<f64>() / n;
        let rms_se = (stored
            .patches
            .iter()
            .map(|p| p.std_error[c] * p.std_error[c])
            .sum::<f64>()
            / n)
            .sqrt();
        assert!(
            rms_se < 5e-3 * mean,
            "channel {c}: RMS standard error {rms_se} for floor mean {mean}"
        );
        for (i, p) in stored.patches.iter().enumerate() {
            assert!(
                p.radiosity[c].is_finite() && p.radiosity[c] >= 0.0 && p.std_error[c] >= 0.0,
                "patch {i} channel {c}: {p:?}"
            );
            if p.radiosity[c] > 0.5 * mean {
                assert!(
                    p.std_error[c] < 1e-2 * p.radiosity[c],
                    "patch {i} channel {c}: relative standard error {} of {p:?}",
                    p.std_error[c] / p.radiosity[c]
                );
            }
        }
    }
}

/// A fresh run with another seed and few samples agrees with the stored values within four
/// combined standard errors on patches lit above a fifth of the floor mean (on darker patches
/// 256 walks may see no light at all, and a zero sample variance says nothing): the file is
/// not stale.
#[test]
fn stored_reference_matches_a_fresh_run() {
    let stored = stored_reference();
    let fresh = surface_reference(
        &radiosity::scene::cornell_box(),
        "floor",
        stored.max_edge,
        stored.crease_angle_deg,
        256,
        stored.seed + 1000,
        "",
        &|_| {},
    )
    .expect("the built-in Cornell box meshes");
    let n = stored.patches.len() as f64;
    let mean: [f64; 3] =
        std::array::from_fn(|c| stored.patches.iter().map(|p| p.radiosity[c]).sum::<f64>() / n);
    // Every 13th patch: a spread over the floor.
    let mut checked = 0;
    let mut z2 = 0.0;
    for (i, (a, b)) in fresh.patches.iter().zip(&stored.patches).enumerate() {
        if i % 13 != 0 {
            continue;
        }
        for (c, m) in mean.iter().enumerate() {
            if b.radiosity[c] < 0.2 * m {
                continue;
            }
            let s = (a.std_error[c].powi(2) + b.std_error[c].powi(2)).sqrt();
            let d = (a.radiosity[c] - b.radiosity[c]).abs();
            assert!(
                d <= 4.0 * s + 1e-12,
                "patch {i} channel {c}: fresh {} ± {}, stored {} ± {}",
                a.radiosity[c],
                a.std_error[c],
                b.radiosity[c],
                b.std_error[c]
            );
            if s > 0.0 {
                z2 += (d / s).powi(2);
                checked += 1;
            }
        }
    }
    assert!(checked >= 100, "only {checked} lit channels compared");
    // The standard errors are honest or conservative: RMS z not above 1.5.
    let rms_z = (z2 / checked as f64).sqrt();
    assert!(rms_z < 1.5, "RMS z {rms_z} over {checked} channels");
}
