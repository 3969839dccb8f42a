//! Tone mapping: radiosity (W/m^2; PLY colours, glTF `COLOR_0`) or radiance (W/(m^2 sr); PNG
//! images) to display colour, one curve for all three so that they agree.
//!
//! Display-linear `d = clamp(k * B, 0, 1)` per channel with exposure `k` (per the input's unit); 8-bit colour is
//! `round(255 * srgb(d))` with the sRGB transfer function of IEC 61966-2-1 (1999):
//! `srgb(d) = 12.92 d` for `d <= 0.0031308`, else `1.055 d^(1/2.4) - 0.055`.
//! [`auto_exposure`] picks `k` so that the area-weighted 95th percentile of luminance
//! (Rec. 709 weights, ITU-R BT.709) maps to 0.9: bright emitters saturate, the rest keeps detail.
//!
//! | parameter | meaning | default |
//! | --- | --- | --- |
//! | `PERCENTILE` | weighted quantile of luminance pinned to `TARGET` | 0.95 |
//! | `TARGET` | display-linear value the quantile maps to | 0.9 |
//!
//! Error: [`srgb_encode`] is exact to f64 rounding; [`to_srgb8`] quantises to within 0.5/255.

use crate::color::Rgb;

/// The weighted luminance quantile that [`auto_exposure`] pins to [`TARGET`].
pub const PERCENTILE: f64 = 0.95;
/// The display-linear value the quantile maps to.
pub const TARGET: f64 = 0.9;

/// The exposure `k` that maps the `weights`-weighted 95th percentile of the luminance
/// ([`Rgb::luminance`]) of `values` (radiosity W/m^2 or radiance W/(m^2 sr); `k` is per that
/// unit) to display-linear 0.9.
///
/// Weights are typically patch or vertex areas; non-finite or negative weights count as 0, and
/// if no weight is positive every value counts equally. Non-finite or negative luminances are
/// ignored. When the percentile is 0 (mostly black scene) the largest luminance is used
/// instead; when everything is black (or `values` is empty) the exposure is 1. `weights` shorter
/// than `values` leaves the extra values with weight 0.
pub fn auto_exposure(values: &[Rgb], weights: &[f64]) -> f64 {
    let clean_weight = |w: Option<&f64>| match w {
        Some(&w) if w.is_finite() && w > 0.0 => w,
        _ => 0.0,
    };
    let uniform = !values
        .iter()
        .enumerate()
        .any(|(i, _)| clean_weight(weights.get(i)) > 0.0);
    let mut samples: Vec<(f64, f64)> = values
        .iter()
        .enumerate()
        .filter_map(|(i, v)| {
            let l = v.luminance();
            let w = if uniform {
                1.0
            } else {
                clean_weight(weights.get(i))
            };
            (l.is_finite() && l >= 0.0 && w > 0.0).then_some((l, w))
        })
        .collect();
    if samples.is_empty() {
        return 1.0;
    }
    samples.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = samples.iter().map(|s| s.1).sum();
    let threshold = PERCENTILE * total;
    let mut acc = 0.0;
    let mut quantile = samples[samples.len() - 1].0;
    for &(l, w) in &samples {
        acc += w;
        if acc >= threshold {
            quantile = l;
            break;
        }
    }
    if quantile <= 0.0 {
        quantile = samples[samples.len() - 1].0;
    }
    if quantile > 0.0 && quantile.is_finite() {
        TARGET / quantile
    } else {
        1.0
    }
}

/// The sRGB transfer function (IEC 61966-2-1) of a display-linear value, clamped to `[0, 1]`
/// first; NaN maps to 0.
pub fn srgb_encode(linear: f64) -> f64 {
    let x = if linear.is_nan() {
        0.0
    } else {
        linear.clamp(0.0, 1.0)
    };
    if x <= 0.003_130_8 {
        12.92 * x
    } else if x >= 1.0 {
        // 1.055 - 0.055 rounds to 1 - 2^-53; white must encode to exactly 1.
        1.0
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// The inverse of [`srgb_encode`] on `[0, 1]` (input clamped; NaN maps to 0).
pub fn srgb_decode(encoded: f64) -> f64 {
    let x = if encoded.is_nan() {
        0.0
    } else {
        encoded.clamp(0.0, 1.0)
    };
    if x <= 0.040_45 {
        x / 12.92
    } else {
        ((x + 0.055) / 1.055).powf(2.4)
    }
}

/// Display-linear colour `clamp(exposure * rgb, 0, 1)` as f32 (NaN maps to 0): glTF `COLOR_0`.
pub fn display_linear(rgb: Rgb, exposure: f64) -> [f32; 3] {
    rgb.0.map(|c| {
        let d = exposure * c;
        if d.is_nan() {
            0.0
        } else {
            d.clamp(0.0, 1.0) as f32
        }
    })
}

/// 8-bit sRGB colour of `exposure * rgb`: `round(255 * srgb_encode(d))` where `d` is
/// [`display_linear`] (so PLY colours are exactly the 8-bit encoding of glTF `COLOR_0`).
pub fn to_srgb8(rgb: Rgb, exposure: f64) -> [u8; 3] {
    display_linear(rgb, exposure).map(|d| (255.0 * srgb_encode(f64::from(d))).round() as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trips_and_hits_the_standard_points() {
        // The two branches meet at 0.0031308 (continuity to ~1e-7 per the standard's constants).
        let lo = 12.92 * 0.003_130_8;
        let hi = 1.055 * 0.003_130_8f64.powf(1.0 / 2.4) - 0.055;
        assert!((lo - hi).abs() < 1e-6, "branches differ by {}", lo - hi);
        assert_eq!(srgb_encode(0.0), 0.0);
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-15);
        // Middle grey 0.18 encodes to about 0.4614 (118/255).
        assert!(
            (srgb_encode(0.18) - 0.461_356).abs() < 1e-5,
            "{}",
            srgb_encode(0.18)
        );
        for i in 0..=1000 {
            let x = f64::from(i) / 1000.0;
            let y = srgb_decode(srgb_encode(x));
            assert!((x - y).abs() < 1e-12, "round trip of {x} gave {y}");
        }
        assert_eq!(srgb_encode(f64::NAN), 0.0);
        assert_eq!(srgb_encode(2.0), 1.0);
    }

    #[test]
    fn to_srgb8_quantises_the_display_linear_value() {
        assert_eq!(to_srgb8(Rgb::new(0.0, 1.0, 1e9), 1.0), [0, 255, 255]);
        assert_eq!(to_srgb8(Rgb::new(0.09, 0.0, -1.0), 2.0), [118, 0, 0]);
        assert_eq!(
            display_linear(Rgb::new(0.25, f64::NAN, 3.0), 2.0),
            [0.5, 0.0, 1.0]
        );
    }

    #[test]
    fn auto_exposure_pins_the_weighted_percentile() {
        // 100 grey values 1..=100 with equal weight: the 95th percentile is 95.
        let values: Vec<Rgb> = (1..=100).map(|i| Rgb::splat(f64::from(i))).collect();
        let k = auto_exposure(&values, &[1.0; 100]);
        assert!((k - 0.9 / 95.0).abs() < 1e-15, "k = {k}");
        // Weight concentrated on the dim half moves the percentile down: 95% of the total
        // weight 5000.5 is reached at the 48th value (48 * 100 = 4800 >= 4750.475).
        let weights: Vec<f64> = (1..=100)
            .map(|i| if i <= 50 { 100.0 } else { 0.01 })
            .collect();
        let k = auto_exposure(&values, &weights);
        assert!((k - 0.9 / 48.0).abs() < 1e-15, "k = {k}");
        // All-zero weights fall back to uniform weights.
        assert!((auto_exposure(&values, &[0.0; 100]) - 0.9 / 95.0).abs() < 1e-15);
        // Mostly black with one light: the light's luminance is used.
        let mut sparse = vec![Rgb::BLACK; 99];
        sparse.push(Rgb::new(10.0, 10.0, 10.0));
        assert!((auto_exposure(&sparse, &[1.0; 100]) - 0.09).abs() < 1e-12);
        // All black, or nothing: exposure 1, never inf or NaN.
        assert_eq!(auto_exposure(&[Rgb::BLACK; 4], &[1.0; 4]), 1.0);
        assert_eq!(auto_exposure(&[], &[]), 1.0);
        assert_eq!(auto_exposure(&[Rgb::splat(f64::NAN)], &[1.0]), 1.0);
    }
}
