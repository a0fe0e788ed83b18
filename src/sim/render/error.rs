//! Errors of the offscreen renderer: what was wrong, the value, and what is accepted.

use thiserror::Error;

/// Everything that can go wrong while setting up the renderer or rendering a frame.
///
/// Bad input (a broken mesh, a camera without pixels, a spot with a negative size) is refused
/// with one of these before anything reaches the GPU, so nothing panics.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum RenderError {
    /// No graphics adapter was found on any of the backends tried. Fix: install a driver; on a
    /// machine without GPU, Mesa's CPU renderers (`libegl-mesa0 libgl1-mesa-dri` for llvmpipe
    /// through GL, `mesa-vulkan-drivers libvulkan1` for lavapipe), or set `WGPU_BACKEND` to a
    /// backend that exists here (`gl`, `vulkan`).
    #[error(
        "no graphics adapter found on backends [{backends_tried}]{name_filter}; accepted: any \
         adapter, including CPU ones (Mesa llvmpipe through GL, lavapipe through Vulkan); \
         install one or set WGPU_BACKEND to a backend present on this machine"
    )]
    NoAdapter {
        /// The backends that were searched, as wgpu names them (e.g. `VULKAN, GL`), or `none`.
        backends_tried: String,
        /// `""`, or ` matching WGPU_ADAPTER_NAME="..."` when that filter was set.
        name_filter: String,
    },

    /// The adapter refused to create a device. Fix: try another backend with `WGPU_BACKEND`.
    #[error("adapter {adapter} refused to open a device: {reason}")]
    RequestDevice {
        /// Name and backend of the adapter.
        adapter: String,
        /// wgpu's reason.
        reason: String,
    },

    /// The adapter cannot render what the settings ask for (an MSAA count it lacks, a size over
    /// its limits). Fix: lower the setting named in the message.
    #[error("{what} = {value} is not supported by adapter {adapter}; accepted: {accepted}")]
    Unsupported {
        /// The setting, e.g. `MSAA samples` or `camera width_px`.
        what: String,
        /// Its value.
        value: String,
        /// The adapter.
        adapter: String,
        /// What this adapter accepts.
        accepted: String,
    },

    /// A mesh given to [`super::Renderer::upload_mesh`] is broken. Fix: the field named.
    #[error("render mesh {field} = {value} is invalid; accepted: {accepted}")]
    InvalidMesh {
        /// Which field (`positions_in_world_mm`, `normals`, `indices`, `albedo`, ...).
        field: &'static str,
        /// What was found.
        value: String,
        /// What would be accepted.
        accepted: &'static str,
    },

    /// A draw names a mesh that was never uploaded to this renderer. Fix: use the id that
    /// `upload_mesh` returned on the same renderer.
    #[error(
        "draw {draw_index} names mesh id {mesh_id}, but this renderer holds {mesh_count} meshes (ids 0..{mesh_count})"
    )]
    UnknownMesh {
        /// Position of the draw in the list.
        draw_index: usize,
        /// The id it names.
        mesh_id: usize,
        /// How many meshes were uploaded.
        mesh_count: usize,
    },

    /// A draw's `world_from_mesh` pose holds NaN or infinity. Fix: give a finite pose.
    #[error(
        "draw {draw_index} has a non-finite world_from_mesh pose {pose}; accepted: finite rotation and translation"
    )]
    InvalidPose {
        /// Position of the draw in the list.
        draw_index: usize,
        /// The pose as printed by nalgebra.
        pose: String,
    },

    /// The camera is unusable. Fix: the field named.
    #[error("pinhole camera {field} = {value} is invalid; accepted: {accepted}")]
    InvalidCamera {
        /// `width_px`, `height_px`, `focal_px` or `world_from_camera`.
        field: &'static str,
        /// What was found.
        value: String,
        /// What would be accepted.
        accepted: &'static str,
    },

    /// The camera's lens distortion is not one a real lens has (it folds the image, or
    /// cannot be inverted in the frame): fix the scene's `[camera.lens]`.
    #[error(
        "camera lens: {detail}; accepted: Brown-Conrady coefficients of a real lens (|k1| < about 0.5, |p1|, |p2| < 0.01) that grow monotonically to the frame's corners"
    )]
    InvalidLens {
        /// What is wrong.
        detail: String,
    },

    /// A laser spot is unusable. Fix: the field named.
    #[error("laser spot {index} {field} = {value} is invalid; accepted: {accepted}")]
    InvalidSpot {
        /// Position of the spot in the list.
        index: usize,
        /// `centre_in_world_mm`, `sigma_mm` or `intensity`.
        field: &'static str,
        /// What was found.
        value: String,
        /// What would be accepted.
        accepted: &'static str,
    },

    /// A render setting is out of range. Fix: the field named.
    #[error("render setting {field} = {value} is invalid; accepted: {accepted}")]
    InvalidSettings {
        /// The field of [`super::RenderSettings`].
        field: &'static str,
        /// What was found.
        value: String,
        /// What would be accepted.
        accepted: &'static str,
    },

    /// Sensor noise was asked with an unusable sigma. Fix: give a finite sigma >= 0.
    #[error(
        "sensor noise sigma_gray = {sigma_gray} is invalid; accepted: a finite value >= 0 (gray levels)"
    )]
    InvalidNoise {
        /// The sigma given.
        sigma_gray: f64,
    },

    /// The camera's sensor is unusable. Fix: the field named in the scene's `[camera.sensor]`.
    #[error("camera sensor {field} = {value} is invalid; accepted: {accepted}")]
    InvalidSensor {
        /// The field.
        field: &'static str,
        /// What was found.
        value: String,
        /// What would be accepted.
        accepted: &'static str,
    },

    /// The GPU reported an error while rendering or reading back (a driver fault, a lost
    /// device, memory exhausted). Fix: retry; if it persists, try another backend.
    #[error("GPU error during {stage} on adapter {adapter}: {message}")]
    Gpu {
        /// What the renderer was doing.
        stage: &'static str,
        /// The adapter.
        adapter: String,
        /// wgpu's message.
        message: String,
    },
}

impl From<crate::optics::OpticsError> for RenderError {
    fn from(error: crate::optics::OpticsError) -> Self {
        use crate::optics::OpticsError;
        match error {
            OpticsError::InvalidVignetting { value } => RenderError::InvalidCamera {
                field: "lens vignetting_exponent",
                value,
                accepted: "0 (none) ..= 8; 4 is natural vignetting (cos^4)",
            },
            OpticsError::InvalidLens { detail } => RenderError::InvalidLens { detail },
            OpticsError::InvalidSensor {
                field,
                value,
                accepted,
            } => RenderError::InvalidSensor {
                field,
                value,
                accepted,
            },
        }
    }
}
