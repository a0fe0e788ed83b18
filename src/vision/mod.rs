//! Camera-space manipulation: the orthographic camera-space model (eq 1, 2), view-parameter
//! estimation, blob detection, the camera-space region (Fig. 5), matching across cameras,
//! location (eq 3), start selection (Fig. 6) and marker identification.

// Image side: blob detection, the camera-space region (Fig. 5), marker identification.
pub mod blob;
pub mod markers;
pub mod region;
#[cfg(test)]
mod synthetic;

pub use blob::{
    Blob, BlobDetector, BlobError, Detection, DetectorSettings, PixelBox, RejectReason,
    RejectedBlob, RejectionCounts, Threshold,
};
pub use markers::{
    IdentificationSettings, Marker, MarkerError, MarkerIdentification, MarkerLayout,
    MarkerObservation, identify_markers,
};
pub use region::{CameraRegion, RegionError};
