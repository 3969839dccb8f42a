use super::{Scene, SceneError};
use std::path::Path;
pub(crate) fn load_obj_scene(path: &Path) -> Result<Scene, SceneError> {
    Err(SceneError::UnknownFormat {
        path: path.to_path_buf(),
    })
}
