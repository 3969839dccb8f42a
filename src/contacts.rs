//! What imprinting did (`meshing::imprint`), in words naming the scene's surfaces: the
//! summary's contacts line and the warnings of the summary and the report.

use crate::scene::Scene;

/// The scene's name of surface `s` ("?" for an id the scene does not have).
pub fn surface_name(scene: &Scene, s: meshing::SurfaceId) -> &str {
    scene
        .surfaces
        .get(s.0 as usize)
        .map_or("?", |x| x.name.as_str())
}

/// One line on what imprinting did, for the summary: the contacts cut, the area hidden (per
/// surface) and the grading.
pub fn summary_line(scene: &Scene, summary: &meshing::ImprintSummary, max_edge: f64) -> String {
    if !summary.enabled {
        return "contacts: not imprinted (--no-imprint): surfaces meshed as given".to_string();
    }
    let mut line = format!(
        "contacts: {} surface pairs touch; {} cut lines ({:.4} units) into {} surfaces",
        summary.contacts, summary.cuts, summary.cut_length, summary.cut_surfaces
    );
    if summary.hidden.is_empty() {
        line.push_str("; nothing hidden");
    } else {
        let parts: Vec<String> = summary
            .hidden
            .iter()
            .map(|h| {
                format!(
                    "{} {:.6} {}",
                    surface_name(scene, h.surface),
                    h.area,
                    if h.covered { "covered" } else { "enclosed" }
                )
            })
            .collect();
        line.push_str(&format!(
            "; hidden {:.6} units^2 ({})",
            summary.hidden_area(),
            parts.join(", ")
        ));
    }
    if summary.graded_lines > 0 && summary.grading_levels > 0 {
        line.push_str(&format!(
            "; graded toward {} contacts ({:.4} units of line) down to {:.4}, ratio {}",
            summary.graded_lines,
            summary.graded_length,
            max_edge / f64::from(1u32 << summary.grading_levels.min(20)),
            summary.grading_ratio
        ));
    }
    line
}

/// What imprinting could not resolve cleanly, naming the surfaces: point-only contacts,
/// duplicated coplanar surfaces, slivers thinner than the tolerance, and emitting surfaces
/// with hidden parts (their light there never leaves).
pub fn warnings(scene: &Scene, summary: &meshing::ImprintSummary) -> Vec<String> {
    let mut said: Vec<String> = summary
        .warnings
        .iter()
        .map(|w| warning_text(scene, summary, w))
        .collect();
    said.extend(hidden_emitters(scene, summary));
    said
}

/// One imprinting warning in words.
fn warning_text(
    scene: &Scene,
    summary: &meshing::ImprintSummary,
    w: &meshing::ImprintWarning,
) -> String {
    use meshing::ImprintWarning as W;
    match w {
        W::PointContact { a, b, point } => format!(
            "surfaces '{}' and '{}' touch only at a point ({:.6}, {:.6}, {:.6}): nothing \
                 to cut there (the mesh is graded toward the point)",
            surface_name(scene, *a),
            surface_name(scene, *b),
            point.x,
            point.y,
            point.z
        ),
        W::BackToBack { a, b } => format!(
            "surfaces '{}' and '{}' lie back to back (coplanar, facing opposite ways) and \
                 overlap: the overlap is hidden on both",
            surface_name(scene, *a),
            surface_name(scene, *b)
        ),
        W::CoplanarOverlap { a, b } => format!(
            "surfaces '{}' and '{}' overlap coplanar and face the same way (a duplicated \
                 surface?): both are meshed and both receive the same light",
            surface_name(scene, *a),
            surface_name(scene, *b)
        ),
        W::Sliver {
            surface,
            width,
            area,
        } => format!(
            "surface '{}': a contact cut leaves a sliver {width:.3e} wide (area {area:.3e}), \
                 thinner than the contact tolerance {:.3e}; move the surfaces together or apart",
            surface_name(scene, *surface),
            summary.tolerance
        ),
    }
}

/// Emitting surfaces with hidden parts: their light there never leaves.
fn hidden_emitters(scene: &Scene, summary: &meshing::ImprintSummary) -> Vec<String> {
    let mut said = Vec::new();
    for h in &summary.hidden {
        let Some(surface) = scene.surfaces.get(h.surface.0 as usize) else {
            continue;
        };
        let emits = scene
            .materials
            .get(surface.material)
            .is_some_and(|m| m.emission.iter().any(|&e| e > 0.0));
        if emits {
            said.push(format!(
                "surface '{}' emits and {:.6} units^2 of it is hidden ({}): that light never \
                 leaves and is not in the solve",
                surface.name,
                h.area,
                if h.covered {
                    "covered by a touching surface"
                } else {
                    "enclosed by the surfaces it touches"
                }
            ));
        }
    }
    said
}
