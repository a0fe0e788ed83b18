//! tmp
pub mod camera_model;
pub mod location;
pub mod view_estimation;
