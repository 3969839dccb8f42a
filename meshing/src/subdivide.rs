use crate::mesh::{Mesh, MeshError, MeshOptions, SurfaceFaces};
pub(crate) fn mesh_surfaces(
    _surfaces: &[SurfaceFaces],
    _options: &MeshOptions,
) -> Result<Mesh, MeshError> {
    Ok(Mesh::default())
}
