//! Model files on disk: the envelope is `carebridge_har::modelfile`; this adds reading and
//! writing files.

use crate::error::{io_err, DatasetError, Result};
pub use carebridge_har::modelfile::*;
use std::path::Path;

/// Reading and writing model files.
pub trait ModelFileIo: Sized {
    /// Write as JSON.
    fn save(&self, path: &Path) -> Result<()>;
    /// Read and check a model file (JSON, or xz-compressed JSON).
    fn load(path: &Path) -> Result<Self>;
}

impl ModelFileIo for ModelFile {
    fn save(&self, path: &Path) -> Result<()> {
        let text = self.to_json().map_err(|reason| DatasetError::Model {
            path: path.display().to_string(),
            reason,
        })?;
        std::fs::write(path, text).map_err(io_err(path))
    }

    fn load(path: &Path) -> Result<Self> {
        let bytes = std::fs::read(path).map_err(io_err(path))?;
        Self::from_bytes(&bytes).map_err(|reason| DatasetError::Model {
            path: path.display().to_string(),
            reason,
        })
    }
}
