//! Camera-space manipulation: the orthographic camera-space model (eq 1, 2), view-parameter
//! estimation, blob detection, the camera-space region (Fig. 5), matching across cameras,
//! location (eq 3), start selection (Fig. 6) and marker identification.
//!
//! | file | what it holds |
//! |---|---|
//! | [`camera_model`] | [`ViewParams`]: C1..C6, b1..b8 (eq 2), projection (eq 1), Jacobians, line of sight |
//! | [`view_estimation`] | [`estimate_view`]: C from marker samples (linear start, Levenberg-Marquardt) |
//! | [`location`] | [`locate`], [`Triangulator`]: eq 3 over two or more cameras, outlier rejection |
//! | [`matching`] | [`match_spots`]: which blob in each camera is the same laser spot (assignment, 7x7 lattice) |
//! | [`start`] | [`select_start`]: start and direction pixels lifted onto a surface model (Fig. 6) |
//! | [`blob`] | [`BlobDetector`]: bright spots and markers in 8-bit frames, subpixel centroids |
//! | [`spot_fit`] | [`spot_fit::fit_gaussian_spot`]: a laser spot's centre by an elliptical Gaussian fit |
//! | [`region`] | [`CameraRegion`]: the user's camera-space polygon (Fig. 5) |
//! | [`markers`] | [`identify_markers`]: which blob is which tool marker |
//! | [`flattening`] | perspective correction of samples and spots for the orthographic model |

// Camera-space model, estimation, location, matching, start selection.
pub mod camera_model;
pub mod flattening;
pub mod location;
pub mod matching;
pub mod start;
pub mod view_estimation;

pub use camera_model::{ParamJacobian, ViewParams};
pub use flattening::{
    FlattenedView, FlatteningError, FlatteningOptions, Intrinsics, estimate_view_flattened,
    locate_flattened, locate_flattened_with,
};
pub use location::{
    Location, LocationError, LocationOptions, Triangulator, locate, locate_rejecting_outliers,
};
pub use matching::{
    MatchOptions, MatchReport, MatchedSpot, MatchingError, hungarian, lattice_coordinates,
    match_spots, match_spots_flattened,
};
pub use start::{StartError, StartSelection, lift_pixel, select_start};
pub use view_estimation::{
    MIN_VIEW_SAMPLES, ViewEstimate, ViewEstimationError, ViewEstimationOptions, ViewSample,
    estimate_view, linear_view_estimate, refine_view, view_from_affine,
};

// Image side: blob detection, the camera-space region (Fig. 5), marker identification.
pub mod blob;
pub mod markers;
pub mod region;
pub mod spot_fit;
#[cfg(test)]
mod synthetic;

pub use blob::{
    Blob, BlobDetector, BlobError, CentroidMethod, Detection, DetectorSettings, PixelBox,
    RejectReason, RejectedBlob, RejectionCounts, Threshold,
};
pub use markers::{
    IdentificationSettings, Marker, MarkerError, MarkerIdentification, MarkerLayout,
    MarkerObservation, ScaledOrthographicFit, fit_scaled_orthographic, identify_markers,
};
pub use region::{CameraRegion, RegionError};
