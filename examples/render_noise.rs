//! The gather's per-pixel noise, measured against what it states: renders the built-in
//! Cornell box (default solve, 256 x 256, default render options) with two render seeds and
//! prints the RMS luminance difference over sqrt(2) (the actual per-pixel standard error)
//! beside the renderer's stated RMS standard error, both in % of the mean luminance.
//!
//! `cargo run --release --example render_noise [size]`

use radiosity::pipeline::{solve_scene, NoProgress, SolveOptions};
use radiosity::render::{camera_for, RenderOptions, Renderer};

fn main() {
    let size: u32 = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(256);
    let scene = radiosity::scene::cornell_box();
    let solved = solve_scene(&scene, &SolveOptions::default(), &NoProgress).expect("solves");
    let camera = camera_for(&scene, &solved, Some(size), Some(size));
    let render = |seed| {
        let options = RenderOptions {
            seed,
            ..RenderOptions::default()
        };
        Renderer::new(&scene, &solved, options)
            .expect("valid options")
            .render(&camera, &NoProgress)
            .expect("renders")
    };
    let (a, b) = (render(11), render(12));
    let n = a.image.pixels().len() as f64;
    let diff2: f64 = a
        .image
        .pixels()
        .iter()
        .zip(b.image.pixels())
        .map(|(x, y)| (x.luminance() - y.luminance()).powi(2))
        .sum();
    let actual = (diff2 / n / 2.0).sqrt();
    let mean = 0.5 * (a.stats.mean_luminance + b.stats.mean_luminance);
    println!(
        "{size}x{size}: actual rms per-pixel std error {actual:.3e} W/(m^2 sr) ({:.2}% of the mean \
         luminance), stated {:.3e} ({:.2}%): stated / actual = {:.2}",
        100.0 * actual / mean,
        a.stats.rms_std_error,
        100.0 * a.stats.rms_std_error / mean,
        a.stats.rms_std_error / actual
    );
}
