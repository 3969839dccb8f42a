//! Exports: per-vertex radiosity as PLY (and later glTF), the JSON report; all written
//! atomically (temporary file in the target directory, then rename).

pub mod geometry;
pub mod gltf;
pub mod ply;
pub mod report;
pub mod tone;

pub use geometry::{write_exports, ExportFormat, UnknownExportFormat, VertexExport};
pub use report::{report_json, write_report, write_solution};

use std::io::Write;
use std::path::Path;

/// Writes a file atomically: the bytes go to `PATH.tmp` beside it, are flushed and synced,
/// and the temporary file is renamed over `path`. A failure leaves no partial file behind.
///
/// # Errors
/// The I/O error, with the path in its message.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
) -> std::io::Result<()> {
    let mut tmp_name = path.as_os_str().to_owned();
    tmp_name.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp_name);
    let result = (|| {
        let file = std::fs::File::create(&tmp)?;
        let mut w = std::io::BufWriter::new(file);
        write(&mut w)?;
        let file = w.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(|e| std::io::Error::new(e.kind(), format!("writing {}: {e}", path.display())))
}
