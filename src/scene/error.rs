use std::path::PathBuf;

/// Why a scene could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{}: unknown scene format (expected a .json scene file or an .obj file)", path.display())]
    UnknownFormat { path: PathBuf },
}
