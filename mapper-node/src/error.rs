//! Why a transfer cannot be made.

use schemas::ModelError;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MapError {
    /// The `grid` parameter does not describe a usable grid.
    #[error("bad grid: {0}")]
    BadGrid(String),
    /// An obstacle rectangle that is not finite or has no extent.
    #[error("bad obstacle: {0}")]
    BadObstacle(String),
    /// The solid mesh is not usable (indices out of range, an inverted triangle, odd lengths).
    #[error("bad solid mesh: {0}")]
    BadMesh(String),
    /// A field whose length, components or mesh version does not fit.
    #[error("bad field: {0}")]
    BadField(String),
}

impl From<MapError> for ModelError {
    fn from(e: MapError) -> Self {
        match e {
            MapError::BadGrid(_) | MapError::BadObstacle(_) => {
                ModelError::BadParameter(e.to_string())
            }
            MapError::BadMesh(_) | MapError::BadField(_) => ModelError::BadValue(e.to_string()),
        }
    }
}
