use super::{Scene, SceneError};
use std::path::Path;
pub(crate) fn parse_json_scene(
    _text: &str,
    path: &Path,
    _dir: Option<&Path>,
) -> Result<Scene, SceneError> {
    Err(SceneError::UnknownFormat {
        path: path.to_path_buf(),
    })
}
pub(crate) fn load_json_scene(path: &Path) -> Result<Scene, SceneError> {
    Err(SceneError::UnknownFormat {
        path: path.to_path_buf(),
    })
}
