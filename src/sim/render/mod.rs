//! The twin's cameras: an offscreen wgpu renderer of perspective pinhole cameras (DESIGN 6).
//!
//! It draws what a real camera of the cell would see, as 8-bit gray frames (and RGB for
//! recordings): Lambert-shaded meshes (workpiece, table, arm, tool) under a fixed lamp, bright
//! markers, and the laser spots as Gaussian dots visible only where the camera sees the hit;
//! 4x MSAA; sensor noise added on the CPU from a seed. It runs on any adapter, CPU ones
//! included (Mesa llvmpipe through GL, lavapipe through Vulkan), respecting `WGPU_BACKEND`.
//! The planner never sees this module; it only gets the frames.
//!
//! Map:
//! - [`camera`] holds [`PinholeCamera`], its pixel convention and the one projection
//!   ([`PinholeCamera::project`]);
//! - [`mesh`] holds [`RenderMesh`] (plain data), [`MeshId`], [`Draw`] (a mesh at a pose);
//! - [`spot`] holds [`LaserSpot`] and says how spots are drawn;
//! - [`settings`] holds [`RenderSettings`] (lamp, background, clipping, spot colour);
//! - [`renderer`] holds [`Renderer`] (adapter, upload, render, readback) and [`Frame`];
//! - [`noise`] holds [`add_sensor_noise`] and [`with_sensor_noise`];
//! - [`error`] holds [`RenderError`].
//!
//! Shaders: `shaders/scene.wgsl`, `shaders/spot.wgsl` (validated by naga in `tests/render_shaders.rs`).

pub mod camera;
pub mod error;
pub mod mesh;
pub mod noise;
pub mod renderer;
pub mod settings;
pub mod spot;

pub use camera::PinholeCamera;
pub use error::RenderError;
pub use mesh::{Draw, MeshId, RenderMesh};
pub use noise::{add_sensor_noise, with_sensor_noise};
pub use renderer::{AdapterSummary, Frame, Renderer};
pub use settings::RenderSettings;
pub use spot::LaserSpot;
